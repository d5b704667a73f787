"""Maps of a two-axis sweep: regimes with their boundaries, opening and closing strains, hysteresis.

The paper's Fig. 4 B-D are regime maps of dual-slit beams over the two slit heights. From a
sweep store (:mod:`slitcont.store`) of two axes, :func:`plot_regime_map` colours each grid
cell by its regime label (the paper's eight in fixed colours, any other label in a colour of
its own, rejected layouts blank, failed points black) and draws the boundaries between cells
of different labels; :func:`plot_quantity_map` draws one numeric column (``eps_o``,
``eps_c``, ``hysteresis``, ...) with a colour bar, cells without a value blank.
:func:`write_maps` writes ``regimes.png``, ``eps_o.png``, ``eps_c.png`` and
``hysteresis.png`` (``slitcont map DIR``).

Uses matplotlib's object API (``matplotlib.figure.Figure``); importing this module selects
no backend and draws nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

__all__ = ["SweepGrid", "sweep_grid", "plot_regime_map", "plot_quantity_map", "write_maps", "REGIME_COLOURS",
           "MAP_FILES", "QUANTITIES"]

#: Colours of the paper's eight regimes.
REGIME_COLOURS = {"S0": "#d0d0d0", "S1r": "#4c72b0", "S2rr": "#64b5cd", "S2rl": "#c44e52", "S2r,l": "#dd8452",
                  "S1l*": "#55a868", "S2l*,r": "#8172b3", "S2ll": "#937860"}
_OTHER_COLOURS = ("#da8bc3", "#ccb974", "#8c8c8c", "#17becf", "#bcbd22", "#e377c2")
_FAILED = "#000000"
#: The numeric maps :func:`write_maps` draws (column, file, colour-bar label).
QUANTITIES = (("eps_o", "eps_o.png", r"$\varepsilon_o$ (first snap open)"),
              ("eps_c", "eps_c.png", r"$\varepsilon_c$ (last snap shut)"),
              ("hysteresis", "hysteresis.png", r"$\varepsilon_o - \varepsilon_c$"))
#: The files :func:`write_maps` writes.
MAP_FILES = ("regimes.png",) + tuple(f for _, f, _ in QUANTITIES)


@dataclass(frozen=True)
class SweepGrid:
    """A two-axis sweep as arrays (first axis along x, second along y).

    Attributes
    ----------
    keys
        The two axes' scene keys.
    x, y
        Their values.
    status, regime
        ``(len(x), len(y))`` arrays of strings (None where a point is missing).
    values
        Numeric columns as float arrays (NaN where missing).
    name
        The scene's name.
    slits
        The scene's slits (``side``, ``z``, ``s``), for the axis labels.
    """

    keys: tuple[str, str]
    x: np.ndarray
    y: np.ndarray
    status: np.ndarray
    regime: np.ndarray
    values: dict[str, np.ndarray]
    name: str = ""
    slits: tuple = ()


def sweep_grid(source) -> SweepGrid:
    """The :class:`SweepGrid` of a sweep directory, store file or open :class:`~slitcont.store.SweepStore`.

    Raises
    ------
    ValueError
        If the sweep does not have exactly two axes.
    """
    from .store import SweepStore

    store = source if isinstance(source, SweepStore) else SweepStore.open(source)
    try:
        spec, recs = store.spec, store.records(deterministic=True, parse_json=False)
        numeric = [n for n, typ, det in store.columns if typ == "REAL" and det and not n[1:].isdigit()]
    finally:
        if store is not source:
            store.close()
    axes = spec["axes"]
    if len(axes) != 2:
        raise ValueError(f"a map needs a sweep of two axes; this one has {len(axes)} ({', '.join(a['key'] for a in axes)})")
    from .sweep import Axis

    xs = np.array(Axis(**axes[0]).values)
    ys = np.array(Axis(**axes[1]).values)
    shape = (len(xs), len(ys))
    status = np.full(shape, None, dtype=object)
    regime = np.full(shape, None, dtype=object)
    values = {k: np.full(shape, np.nan) for k in numeric}
    for r in recs:
        i, j = r["i0"], r["i1"]
        status[i, j], regime[i, j] = r["status"], r["regime"]
        for k in numeric:
            v = r.get(k)
            if v is not None:
                values[k][i, j] = float(v)
    return SweepGrid(keys=(axes[0]["key"], axes[1]["key"]), x=xs, y=ys, status=status, regime=regime,
                     values=values, name=str(spec.get("scene", {}).get("name", "")),
                     slits=tuple(spec.get("scene", {}).get("model", {}).get("slits", []) or ()))


def _edges(v: np.ndarray) -> np.ndarray:
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def _axis_label(key: str, scene_slits: Sequence[dict] | None = None) -> str:
    parts = key.split(".")
    if len(parts) == 4 and parts[:2] == ["model", "slits"] and parts[2].isdigit():
        c = int(parts[2])
        side = scene_slits[c]["side"] if scene_slits and c < len(scene_slits) else ""
        return f"{parts[3]} of slit {c}" + (f" ({side})" if side else "")
    return key


def _new_axes(ax, figsize=(5.6, 4.8)):
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def plot_regime_map(source, ax=None, *, title: str | None = None, boundaries: bool = True, legend: bool = True):
    """The regime map of a two-axis sweep (module docstring); returns the Axes.

    Parameters
    ----------
    source
        A sweep directory, store file, :class:`~slitcont.store.SweepStore` or :class:`SweepGrid`.
    ax
        Axes to draw into (default: a new Figure's).
    title
        Default: the scene's name.
    boundaries
        Draw the lines between cells of different labels.
    legend
        A legend of the labels present (with their number of cells).
    """
    g = source if isinstance(source, SweepGrid) else sweep_grid(source)
    fig, ax = _new_axes(ax)
    labels = sorted({str(v) for v in g.regime.ravel() if v is not None},
                    key=lambda s: (list(REGIME_COLOURS).index(s) if s in REGIME_COLOURS else 99, s))
    colours, extra = {}, iter(_OTHER_COLOURS * 10)
    for lab in labels:
        colours[lab] = REGIME_COLOURS.get(lab) or next(extra)
    cats = ["(invalid)", "(failed)"] + labels
    code = np.zeros(g.regime.shape, dtype=float)
    for (i, j), lab in np.ndenumerate(g.regime):
        st = g.status[i, j]
        if st is None or st == "invalid":
            code[i, j] = np.nan
        elif st in ("failed", "error") or lab is None:
            code[i, j] = 1
        else:
            code[i, j] = cats.index(str(lab))
    cmap = ListedColormap(["#ffffff", _FAILED] + [colours[lab] for lab in labels])
    xe, ye = _edges(g.x), _edges(g.y)
    ax.pcolormesh(xe, ye, np.ma.masked_invalid(code).T, cmap=cmap, vmin=-0.5, vmax=len(cats) - 0.5)
    if boundaries:
        segs = []
        key = np.where(np.isnan(code), -1, code)
        for i in range(len(g.x)):
            for j in range(len(g.y)):
                if key[i, j] < 0:
                    continue
                if i + 1 < len(g.x) and key[i + 1, j] >= 0 and key[i + 1, j] != key[i, j]:
                    segs.append([(xe[i + 1], ye[j]), (xe[i + 1], ye[j + 1])])
                if j + 1 < len(g.y) and key[i, j + 1] >= 0 and key[i, j + 1] != key[i, j]:
                    segs.append([(xe[i], ye[j + 1]), (xe[i + 1], ye[j + 1])])
        if segs:
            from matplotlib.collections import LineCollection

            ax.add_collection(LineCollection(segs, colors="k", linewidths=1.0))
    if legend:
        from matplotlib.patches import Patch

        counts = {lab: int(np.sum(g.regime == lab)) for lab in labels}
        handles = [Patch(facecolor=colours[lab], edgecolor="k", label=f"{lab} ({counts[lab]})") for lab in labels]
        n_failed = int(np.sum(code == 1))
        if n_failed:
            handles.append(Patch(facecolor=_FAILED, label=f"failed ({n_failed})"))
        ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    ax.set_xlabel(_axis_label(g.keys[0], g.slits))
    ax.set_ylabel(_axis_label(g.keys[1], g.slits))
    ax.set_aspect("equal")
    ax.set_title(title if title is not None else f"{g.name}: regimes of the right-buckled branch")
    return ax


def plot_quantity_map(source, column: str, ax=None, *, label: str | None = None, title: str | None = None,
                      cmap: str = "viridis"):
    """A numeric column of a two-axis sweep as a coloured map with a colour bar; returns the Axes.

    Raises
    ------
    ValueError
        If the sweep has no such numeric column.
    """
    g = source if isinstance(source, SweepGrid) else sweep_grid(source)
    if column not in g.values:
        raise ValueError(f"column {column!r} is not a numeric column of the sweep: allowed "
                         f"{', '.join(sorted(g.values))}")
    fig, ax = _new_axes(ax)
    data = np.ma.masked_invalid(g.values[column]).T
    mesh = ax.pcolormesh(_edges(g.x), _edges(g.y), data, cmap=cmap)
    fig.colorbar(mesh, ax=ax, label=label or column)
    ax.set_xlabel(_axis_label(g.keys[0], g.slits))
    ax.set_ylabel(_axis_label(g.keys[1], g.slits))
    ax.set_aspect("equal")
    ax.set_title(title if title is not None else f"{g.name}: {column}")
    return ax


def write_maps(source, out: str | Path | None = None, *, dpi: int = 150) -> list[Path]:
    """Write :data:`MAP_FILES` for a two-axis sweep into ``out`` (default the sweep's directory)."""
    from .store import SweepStore

    if isinstance(source, SweepGrid):
        g = source
        base = Path(out) if out is not None else Path(".")
    else:
        path = source.path if isinstance(source, SweepStore) else Path(source)
        g = sweep_grid(source)
        base = Path(out) if out is not None else (path if path.is_dir() else path.parent)
    base.mkdir(parents=True, exist_ok=True)
    written = []
    ax = plot_regime_map(g)
    ax.figure.savefig(base / "regimes.png", dpi=dpi, bbox_inches="tight")
    written.append(base / "regimes.png")
    for column, name, label in QUANTITIES:
        ax = plot_quantity_map(g, column, label=label)
        ax.figure.savefig(base / name, dpi=dpi, bbox_inches="tight")
        written.append(base / name)
    return written
