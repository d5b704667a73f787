"""Figures in the paper's style: stable solid, unstable dashed, inadmissible faint, events marked.

Uses matplotlib's object API (``matplotlib.figure.Figure``): importing this
module selects no backend and opens no window.
"""

from __future__ import annotations

from functools import singledispatch

import numpy as np
from matplotlib.figure import Figure

from .branch import Branch
from .graph import BifurcationGraph

__all__ = ["plot_diagram", "plot_critical", "plot_constrained_free", "plot_protocol", "new_axes", "MARKERS"]

MARKERS = {
    "branch_point": dict(marker="o", color="k", label=r"branch point ($\varepsilon_b$)"),
    "slit_opening": dict(marker="s", color="tab:red", label=r"slit opening ($\varepsilon_o$)"),
    "slit_closing": dict(marker="D", color="tab:purple", label="slit closing"),
    "fold": dict(marker="^", color="tab:green", label=r"fold ($\varepsilon_c$ when a slit is open)"),
}
_MODE_COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink",
                "tab:olive", "tab:cyan"]


def new_axes(figsize=(6.4, 4.4)):
    """A figure and axes not tied to any pyplot state."""
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def _runs(mask: np.ndarray, admissible: np.ndarray | None = None):
    """Index ranges [i, j] (inclusive) over which ``mask`` is constant, overlapping by one point
    so the line is continuous -- except that an admissible run never reaches into an
    inadmissible point (the boundary is itself a located point of the branch)."""
    out, start = [], 0
    for i in range(1, len(mask)):
        if mask[i] != mask[start]:
            end = i
            if admissible is not None and admissible[start] and not admissible[i]:
                end = i - 1
            if end > start or admissible is None or not admissible[start]:
                out.append((start, end, mask[start]))
            start = i
    out.append((start, len(mask) - 1, mask[start]))
    return [r for r in out if r[1] > r[0] or len(mask) == 1]


@singledispatch
def plot_diagram(obj, ax=None, **kwargs):
    """Draw a bifurcation diagram (x_m against eps) of a graph or a branch; returns the axes."""
    raise TypeError(f"plot_diagram draws a BifurcationGraph or a Branch, not {type(obj).__name__}")


@plot_diagram.register
def _(graph: BifurcationGraph, ax=None, show_inadmissible: bool = True, label_points: bool = True,
      title: str | None = None, legend: bool = True):
    if ax is None:
        _, ax = new_axes()
    pattern = {b.id: graph.slit_pattern(b.open_slits) for b in graph.branches}
    partial = {b.id: _partly_open(graph, b.open_slits) for b in graph.branches}
    modes = sorted({(pattern[b.id], partial[b.id]) for b in graph.branches},
                   key=lambda m: (len(m[0]), m[0], len(m[1]), m[1]))
    color = {m: _MODE_COLORS[k % len(_MODE_COLORS)] for k, m in enumerate(modes)}
    seen_labels = set()
    for b in graph.branches:
        pat, part = pattern[b.id], partial[b.id]
        eps, xm = np.asarray(b.eps), np.asarray(b.x_m, dtype=float)
        key = (np.asarray(b.stable) & np.asarray(b.admissible)) * 1 + np.asarray(b.admissible) * 2
        for i, j, k in _runs(key, np.asarray(b.admissible)):
            sl = slice(i, j + 1)
            admissible, stable = k >= 2, k == 3
            if not admissible and not show_inadmissible:
                continue
            mode_name = ("closed, " if graph.unilateral else "") if not pat else \
                ("slit " if len(pat) == 1 else "slits ") + ",".join(map(str, pat)) + " open, "
            if part:  # some strips of a slit open, not all: never drawn as closed
                mode_name = (mode_name.replace("closed, ", "") if not pat else mode_name) + \
                    ("slit " if len(part) == 1 else "slits ") + ",".join(map(str, part)) + " partly open, "
            label = None
            if admissible:
                label = f"{mode_name}{'stable' if stable else 'unstable'}"
            elif "inadmissible" not in seen_labels:
                label = "inadmissible"
            if label in seen_labels:
                label = None
            if label:
                seen_labels.add(label if admissible else "inadmissible")
            ax.plot(eps[sl], xm[sl], color=color[(pat, part)],
                    ls="-" if stable else "--", lw=2.0 if admissible else 1.0,
                    alpha=1.0 if admissible else 0.3, label=label)
    changes = _pattern_changes(graph, pattern)
    for kind, style in MARKERS.items():
        # an event whose open branch is inadmissible on both sides is only a contact point, and
        # one inside a slit (a fibre of a partly open slit) changes no slit's state: not marked
        pts = [p for p in graph.points if p.kind == kind and (p.admissible or show_inadmissible)
               and not (kind.startswith("slit_") and not _marks_slit_event(p, changes))]
        if not pts:
            continue
        ax.plot([p.eps for p in pts], [p.x_m for p in pts], ls="none", ms=6, zorder=5,
                mfc="white", mec=style["color"], marker=style["marker"], label=style["label"])
        if label_points:
            for p in pts:
                ax.annotate(f"{p.eps:.4f}", (p.eps, p.x_m), textcoords="offset points", xytext=(4, 4),
                            fontsize=7, color=style["color"])
    ax.set_xlabel(r"$\varepsilon$" if graph.param == "eps" else graph.param)
    ax.set_ylabel(r"$x_m$" if graph.observable == "x_m" else graph.observable)
    ax.axhline(0.0, color="0.85", lw=0.6, zorder=0)
    if title:
        ax.set_title(title)
    if legend:
        ax.legend(fontsize=7, loc="best", frameon=False)
    return ax


def _partly_open(graph: BifurcationGraph, open_coordinates) -> tuple[int, ...]:
    """The slits of which some contact coordinates (strips) are open, but not all."""
    s = set(open_coordinates)
    return tuple(k for k, members in enumerate(graph.slits or []) if len(members) > 1
                 and s & set(members) and not set(members) <= s)


def _marks_slit_event(p, changes: set[int]) -> bool:
    """A snap, or a smooth event at which a slit's state changes (not one fibre of several)."""
    return p.continuation == "snap" or (p.continuation == "smooth" and p.id in changes)


def _pattern_changes(graph: BifurcationGraph, pattern: dict[int, tuple]) -> set[int]:
    """Nodes where the segments that meet have different slit patterns."""
    seen: dict[int, set] = {}
    for b in graph.branches:
        for node in (b.start, b.end):
            seen.setdefault(node, set()).add(pattern[b.id])
    return {n for n, pats in seen.items() if len(pats) > 1}


@plot_diagram.register
def _(branch: Branch, ax=None, observable: str | None = None, show_inadmissible: bool = True):
    if ax is None:
        _, ax = new_axes()
    name = observable or (branch.problem.output_names[0] if branch.outputs else
                          branch.problem.coord_names[0])
    y = branch[name]
    key = (branch.stable & branch.admissible) * 1 + branch.admissible * 2
    for i, j, k in _runs(key):
        if k < 2 and not show_inadmissible:
            continue
        ax.plot(branch.param[i:j + 1], y[i:j + 1], "k", ls="-" if k == 3 else "--",
                alpha=1.0 if k >= 2 else 0.3)
    for kind, style in MARKERS.items():
        pts = branch.select(kind)
        if pts:
            ax.plot([p.param for p in pts], [y[p.index] for p in pts], ls="none", marker=style["marker"],
                    mfc="white", mec=style["color"], label=style["label"])
    ax.set_xlabel(branch.problem.param_name)
    ax.set_ylabel(name)
    return ax


_CURVE_STYLE = {"eps_b": ("k", r"$\varepsilon_b$ (buckling)"), "eps_o": ("tab:red", r"$\varepsilon_o$ (opening)"),
                "eps_c": ("tab:green", r"$\varepsilon_c$ (closing: fold of the open branch)")}


def plot_critical(curves, ax=None, title: str | None = None):
    """Critical strains against the varied parameter: admissible solid, inadmissible faint;
    codimension-two points marked with their value."""
    if ax is None:
        _, ax = new_axes()
    labelled = set()
    for c in curves.curves:
        color, name = _CURVE_STYLE.get(c["label"], ("tab:blue", c["label"]))
        v, e = np.asarray(c["values"]), np.asarray(c["eps"])
        adm = np.asarray(c["admissible"] if c["admissible"] is not None else [True] * len(v))
        order = np.arange(len(v))
        for i, j, ok in _runs(adm):
            sl = order[i:j + 1]
            ax.plot(v[sl], e[sl], color=color, lw=2 if ok else 1, alpha=1 if ok else 0.3,
                    ls="-" if ok else "--", label=name if ok and c["label"] not in labelled else None)
            if ok:
                labelled.add(c["label"])
    for d in curves.codim2 + curves.crossings:
        ax.plot([d["value"]], [d["eps"]], "o" if d["kind"] != "crossing" else "x", mfc="white",
                mec="k", color="k", ms=7, zorder=5)
        what = d["kind"].replace("_", " ") if d["kind"] != "crossing" else " = ".join(d["labels"])
        ax.annotate(f"{what}\n{curves.varied} = {d['value']:.6g}", (d["value"], d["eps"]),
                    textcoords="offset points", xytext=(6, -18), fontsize=7)
    ax.set_xlabel(curves.varied)
    ax.set_ylabel(r"critical strain $\varepsilon$")
    if title:
        ax.set_title(title)
    ax.legend(fontsize=7, frameon=False)
    return ax


def plot_constrained_free(graph: BifurcationGraph, figsize=(12.0, 3.8)):
    """The paper's Fig. 3 B-D: (B) the closed solutions (every slit held shut), their part with a
    tensile torque (inadmissible) in green; (C) the free solutions (every slit free), their part
    with theta < 0 in red; (D) the admissible solutions of the slit law combined.

    Returns the figure.
    """
    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(1, 3, sharex=True, sharey=True)
    n_slits = len(graph.unilateral)
    all_open = list(range(n_slits))
    panels = [("B: closed ($\\theta = 0$)", [], "tab:green"), ("C: free ($\\theta$ unconstrained)", all_open,
              "tab:red"), ("D: slit law (admissible)", None, None)]
    for ax, (title, mode, bad_color) in zip(axes, panels):
        for b in graph.branches:
            if mode is not None and b.open_slits != mode:
                continue
            eps, xm = np.asarray(b.eps), np.asarray(b.x_m, dtype=float)
            adm, stab = np.asarray(b.admissible), np.asarray(b.stable)
            for i, j, k in _runs(adm * 2 + stab, adm):
                sl = slice(i, j + 1)
                ok, st = k >= 2, k % 2 == 1
                if mode is None and not ok:
                    continue
                color = "k" if ok else bad_color
                ax.plot(eps[sl], xm[sl], color=color, ls="-" if st else "--", lw=1.8)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(r"$\varepsilon$")
        ax.axhline(0.0, color="0.85", lw=0.6, zorder=0)
    axes[0].set_ylabel(r"$x_m$")
    return fig


_WALK_STYLE = {"right": "tab:red", "left": "tab:blue", "both": "k"}


def plot_protocol(doc: dict, ax=None, title: str | None = None, figsize=(6.4, 4.4)):
    """The curves ``x_m(eps)`` a slow compression and decompression records (a protocol analysis's
    ``protocol.json`` document): compression solid, decompression dashed, a jump drawn as a
    thin vertical line, each switch labelled with the states. Returns the figure."""
    if ax is None:
        fig, ax = new_axes(figsize)
    else:
        fig = ax.figure
    for curve in doc["curves"]:
        e, x = np.asarray(curve["eps"], dtype=float), np.asarray(curve["x_m"], dtype=float)
        if len(e) == 0:
            continue
        top = int(np.argmax(e))
        color = _WALK_STYLE.get(curve["branch"], "k")
        ax.plot(e[:top + 1], x[:top + 1], color=color, lw=1.6,
                label=f"{curve['branch']} branch, compression")
        ax.plot(e[top:], x[top:], color=color, lw=1.2, ls="--", label=f"{curve['branch']} branch, decompression")
    for walk in doc["switches"]:
        for sw in walk:
            if sw["continuous"]:
                continue
            ax.axvline(sw["eps"], color="0.6", lw=0.6, ls=":", zorder=0)
            ax.annotate(f"{sw['from']}$\\to${sw['to']}", (sw["eps"], ax.get_ylim()[1]), fontsize=7,
                        rotation=90, va="top", ha="right")
    ax.set_xlabel(r"$\varepsilon$")
    ax.set_ylabel(r"$x_m$")
    if title:
        ax.set_title(title)
    ax.legend(fontsize=7, frameon=False)
    return fig
