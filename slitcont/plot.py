"""Figures in the paper's style: stable solid, unstable dashed, inadmissible faint, events marked.

Uses matplotlib's object API (``matplotlib.figure.Figure``): importing this
module selects no backend and opens no window.
"""

from __future__ import annotations

from functools import partial, singledispatch

import numpy as np
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from matplotlib.transforms import Bbox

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


# Bifurcation diagrams of graphs: the zoom inset around the snapping, collision-free point
# labels (a number and a legend row where a value would collide), inadmissible points with
# their own marker, and x_m = 0 branches that coincide drawn a few points apart.
INADMISSIBLE_POINT = dict(marker="x", color="0.45", label="inadmissible fold / event (not realised)")
_FLAT_LANE_PT = 2.5        # coinciding x_m = 0 branches: this far apart (points)
_LINK_IN = (0.45, 0.18)    # points closer than this (inches, in eps and x_m) compete for label room
_LABEL_FONT = 7.0
_LABEL_RADII = (3.5, 9.0, 16.0)
_LABEL_DIRECTIONS = ((1, 1), (1, -1), (-1, 1), (-1, -1), (1, 0), (-1, 0), (0, 1), (0, -1))


@plot_diagram.register
def _(graph: BifurcationGraph, ax=None, show_inadmissible: bool = True, label_points: bool = True,
      title: str | None = None, legend: bool = True, inset: bool | None = None):
    """Stable solid, unstable dashed, inadmissible faint; events marked and labelled with their
    strain. ``inset`` (default: when events crowd) adds a zoomed inset around the snapping
    region, where those events are labelled. A label that would overlap another text, a
    marker, the inset or leave the axes becomes a number, listed with its value in the legend.
    Inadmissible folds and events get a grey cross, never the marker of a real one; x_m = 0
    branches that coincide are drawn a few points apart. The legend is outside the axes, on the
    right; a figure holding only ``ax`` is widened for it."""
    if ax is None:
        _, ax = new_axes()
    fig = ax.figure
    if not hasattr(fig.canvas, "get_renderer"):  # a renderer kept between the layout passes
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
    alone = len(fig.axes) == 1
    lanes = _flat_lanes(graph, show_inadmissible)
    _draw_branches(ax, graph, show_inadmissible, lanes, legend=True)
    real, bad = _marked_points(graph, show_inadmissible)
    _draw_points(ax, real, bad, legend=True)
    ax.set_xlabel(r"$\varepsilon$" if graph.param == "eps" else graph.param)
    ax.set_ylabel(r"$x_m$" if graph.observable == "x_m" else graph.observable)
    if not lanes:
        ax.axhline(0.0, color="0.85", lw=0.6, zorder=0)
    if title:
        ax.set_title(title)
    if any(lane for lane in lanes.values()):
        ax.plot([], [], ls="none", label=rf"coinciding $x_m = 0$ branches: drawn {_FLAT_LANE_PT:g} pt apart")
    _keep_zero_visible(ax, lanes)
    if legend:
        _diagram_legend(ax, [], widen=fig.get_size_inches()[0] if alone else None)
    region = None if inset is False else _zoom_region(ax, real, bad, force=bool(inset))
    ins = None
    if region is not None:
        ins = ax.inset_axes(_inset_rect(ax, region, real + bad))
        _draw_branches(ins, graph, show_inadmissible, lanes, legend=False)
        _draw_points(ins, real, bad, legend=False)
        ins.set_xlim(region[0], region[1])
        ins.set_ylim(region[2], region[3])
        ins.ticklabel_format(useOffset=False)
        ins.xaxis.set_major_locator(MaxNLocator(3))
        ins.yaxis.set_major_locator(MaxNLocator(4))
        ins.tick_params(labelsize=6, length=2, pad=1.5)
        ins.set_gid("zoom-inset")
        ax.indicate_inset_zoom(ins, edgecolor="0.35", lw=0.7)
    if label_points:
        _label_points(ax, ins, region, real, legend)
    return ax


def _mode_styles(graph: BifurcationGraph):
    pattern = {b.id: graph.slit_pattern(b.open_slits) for b in graph.branches}
    partial = {b.id: _partly_open(graph, b.open_slits) for b in graph.branches}
    modes = sorted({(pattern[b.id], partial[b.id]) for b in graph.branches},
                   key=lambda m: (len(m[0]), m[0], len(m[1]), m[1]))
    color = {m: _MODE_COLORS[k % len(_MODE_COLORS)] for k, m in enumerate(modes)}
    return pattern, partial, color


def _flat_lanes(graph: BifurcationGraph, show_inadmissible: bool) -> dict[int, int]:
    """Branches with x_m = 0 throughout, each with its lane: 0 on the axis, then +1, -1, +2, ...
    for a branch whose strain range overlaps one already in that lane (e.g. the antisymmetric
    mode's branches on top of the unstable straight state)."""
    flat = []
    for b in graph.branches:
        xm = np.asarray(b.x_m, dtype=float)
        if len(xm) and np.all(np.abs(xm) <= 1e-9) and (show_inadmissible or np.any(b.admissible)):
            flat.append(b)
    taken: dict[int, list[tuple[float, float]]] = {}
    lanes = {}
    for b in flat:
        lo, hi = float(np.min(b.eps)), float(np.max(b.eps))
        for lane in (0, 1, -1, 2, -2, 3, -3):
            if all(min(hi, h) - max(lo, l) <= 1e-12 for l, h in taken.get(lane, [])):
                break
        taken.setdefault(lane, []).append((lo, hi))
        lanes[b.id] = lane
    return lanes


def _draw_branches(ax, graph: BifurcationGraph, show_inadmissible: bool, lanes: dict[int, int], legend: bool):
    from matplotlib.transforms import ScaledTranslation

    pattern, partial, color = _mode_styles(graph)
    seen_labels = set()
    for b in graph.branches:
        pat, part = pattern[b.id], partial[b.id]
        eps, xm = np.asarray(b.eps), np.asarray(b.x_m, dtype=float)
        lane = lanes.get(b.id, 0)
        transform = ax.transData if not lane else ax.transData + ScaledTranslation(
            0.0, lane * _FLAT_LANE_PT / 72.0, ax.figure.dpi_scale_trans)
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
            if label in seen_labels or not legend:
                label = None
            if label:
                seen_labels.add(label if admissible else "inadmissible")
            ax.plot(eps[sl], xm[sl], color=color[(pat, part)], transform=transform,
                    ls="-" if stable else "--", lw=(2.0 if admissible else 1.0) * (0.75 if lane else 1.0),
                    alpha=1.0 if admissible else 0.3, label=label)


def _marked_points(graph: BifurcationGraph, show_inadmissible: bool):
    """The marked points, real (admissible) and inadmissible, in a fixed order (strain, x_m).
    An event whose open branch is inadmissible on both sides is only a contact point, and one
    inside a slit (a fibre of a partly open slit) changes no slit's state: neither is marked."""
    pattern = {b.id: graph.slit_pattern(b.open_slits) for b in graph.branches}
    changes = _pattern_changes(graph, pattern)
    real, bad = [], []
    for p in graph.points:
        if p.kind not in MARKERS or (p.kind.startswith("slit_") and not _marks_slit_event(p, changes)):
            continue
        if p.admissible:
            real.append(p)
        elif show_inadmissible:
            bad.append(p)
    order = lambda p: (p.eps, p.x_m, p.id)  # noqa: E731
    return sorted(real, key=order), sorted(bad, key=order)


def _draw_points(ax, real, bad, legend: bool):
    for kind, style in MARKERS.items():
        pts = [p for p in real if p.kind == kind]
        if pts:
            ax.plot([p.eps for p in pts], [p.x_m for p in pts], ls="none", ms=6, zorder=5, mfc="white",
                    mec=style["color"], marker=style["marker"], label=style["label"] if legend else None,
                    gid=f"points:{kind}")
    if bad:
        ax.plot([p.eps for p in bad], [p.x_m for p in bad], ls="none", ms=5, mew=1.0, zorder=4,
                color=INADMISSIBLE_POINT["color"], marker=INADMISSIBLE_POINT["marker"],
                label=INADMISSIBLE_POINT["label"] if legend else None, gid="points:inadmissible")


def _keep_zero_visible(ax, lanes):
    """x_m = 0 branches (and their lanes) at least 8 pt inside the axes, never on a spine."""
    if not lanes:
        return
    ax.autoscale_view()
    lo, hi = ax.get_ylim()
    height_pt = ax.get_window_extent().height * 72.0 / ax.figure.dpi or 200.0
    room = (hi - lo) * (8.0 + _FLAT_LANE_PT * max(abs(v) for v in lanes.values())) / height_pt
    ax.set_ylim(min(lo, -room), max(hi, room))


def _diagram_legend(ax, table, widen: float | None = None):
    """Line and marker styles, then one row per numbered point; outside the axes, right. With
    ``widen`` (the figure's own width, inches), the figure is made that much wider than the legend."""
    from matplotlib.lines import Line2D

    handles, labels = ax.get_legend_handles_labels()
    for n, p in table:
        style = MARKERS[p.kind]
        handles.append(Line2D([], [], ls="none", ms=5, mfc="white", mec=style["color"], marker=style["marker"]))
        labels.append(f"({n}) {p.kind.replace('_', ' ')}, " + r"$\varepsilon$" + f" = {p.eps:.5f}")
    if ax.get_legend() is not None:
        ax.get_legend().remove()
    leg = ax.legend(handles, labels, fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                    borderaxespad=0.0)
    if widen:
        fig = ax.figure
        leg._widen = widen
        width = leg.get_window_extent(fig._get_renderer()).width / fig.dpi
        fig.set_size_inches(widen + width + 0.15, fig.get_size_inches()[1])
    return leg


def _inches(ax, x, y):
    xy = ax.transData.transform(np.column_stack([np.atleast_1d(x), np.atleast_1d(y)]))
    return xy / ax.figure.dpi


def _zoom_region(ax, real, bad=(), force: bool = False):
    """The data box around a group of marked points whose labels compete for room (closer than
    _LINK_IN inches in both directions, chained): the group with the most snaps, else the
    largest; padded, and grown to show inadmissible points at its edge whole. None if no two
    points compete (or the box would not be magnified)."""
    if not real:
        return None
    xy = _inches(ax, [p.eps for p in real], [p.x_m for p in real])
    n = len(real)
    parent = list(range(n))

    def root(i):
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if abs(xy[i, 0] - xy[j, 0]) < _LINK_IN[0] and abs(xy[i, 1] - xy[j, 1]) < _LINK_IN[1]:
                parent[root(j)] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(i)
    def rank(g):  # the snapping first, then the larger group, then the tighter one
        spread = float(np.ptp(xy[g, 0]) + np.ptp(xy[g, 1]))
        return (-sum(real[i].continuation == "snap" for i in g), -len(g), spread, g[0])

    best = min(groups.values(), key=rank)
    if len(best) < 2:
        if not force:
            return None
        best = list(range(n))
    e = np.array([real[i].eps for i in best])
    x = np.array([real[i].x_m for i in best])
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    we = max(e.max() - e.min(), 0.02 * (x1 - x0))
    wx = max(x.max() - x.min(), 0.04 * (y1 - y0))
    box = (e.min() - 0.35 * we, e.max() + 0.35 * we, x.min() - 0.25 * wx, x.max() + 0.25 * wx)
    if not force and (box[1] - box[0] > 0.4 * (x1 - x0) and box[3] - box[2] > 0.4 * (y1 - y0)):
        return None
    near = [p for p in bad if box[0] - 0.2 * we <= p.eps <= box[1] + 0.2 * we and
            box[2] - 0.2 * wx <= p.x_m <= box[3] + 0.2 * wx]  # shown whole, not cut by the frame
    for p in near:
        box = (min(box[0], p.eps - 0.1 * we), max(box[1], p.eps + 0.1 * we),
               min(box[2], p.x_m - 0.1 * wx), max(box[3], p.x_m + 0.1 * wx))
    return box


def _inset_rect(ax, region, points):
    """The inset's place (axes fraction): the largest of a few sizes, and on a grid of places the
    first, for which the inset with its tick labels covers no line and no marker, never the box it
    zooms into; if none is free, the least covered place of the smallest size."""
    fig = ax.figure
    bb = ax.get_window_extent()
    wi, hi = bb.width / fig.dpi, bb.height / fig.dpi
    left, bottom = 0.45 / wi, 0.28 / hi          # room for the inset's tick labels
    to_axes = ax.transAxes.inverted()
    samples = []
    for line in ax.get_lines():
        data = line.get_xydata()
        if len(data) < 2 or line.get_linestyle() == "None":
            continue
        d = to_axes.transform(line.get_transform().transform(data))
        for a, b_ in zip(d[:-1], d[1:]):
            k = max(int(np.hypot(*(b_ - a)) / 0.004), 1)
            samples.append(a + np.linspace(0.0, 1.0, k, endpoint=False)[:, None] * (b_ - a))
    samples = np.vstack(samples + [np.zeros((0, 2))])
    marks = to_axes.transform(ax.transData.transform([(p.eps, p.x_m) for p in points])) if points \
        else np.zeros((0, 2))
    r = to_axes.transform(ax.transData.transform([(region[0], region[2]), (region[1], region[3])]))
    centre = r.mean(axis=0)

    def inside(q, x0, y0, w, h):
        return int(np.sum((q[:, 0] > x0) & (q[:, 0] < x0 + w) & (q[:, 1] > y0) & (q[:, 1] < y0 + h)))

    best = None
    for size, (w, h) in enumerate([(0.58, 0.54), (0.52, 0.5), (0.46, 0.46), (0.42, 0.42), (0.38, 0.38),
                                   (0.34, 0.34)]):
        for x0 in np.arange(0.01, 1.0 - w, 0.02):
            for y0 in np.arange(0.015, 1.0 - h, 0.02):
                overlap = min(x0 + w, r[1, 0]) + 0.01 > max(x0, r[0, 0]) and \
                    min(y0 + h, r[1, 1]) + 0.01 > max(y0, r[0, 1])
                m = inside(marks, x0 - 0.02, y0 - 0.02, w + 0.04, h + 0.04)
                score = (bool(overlap), m, inside(samples, x0, y0, w, h), size,
                         round(float(np.hypot(x0 + w / 2 - centre[0], y0 + h / 2 - centre[1])), 6))
                if best is None or score < best[0]:
                    best = (score, (x0 + left, y0 + bottom, w - left - 0.01, h - bottom - 0.01))
        if best[0][:3] == (False, 0, 0):
            break
    return best[1]


def _decimals(points) -> int:
    """Four decimals, more while two different strains would print alike."""
    d = 4
    while d < 7 and any(f"{p.eps:.{d}f}" == f"{q.eps:.{d}f}" and abs(p.eps - q.eps) > 1e-12
                        for i, p in enumerate(points) for q in points[i + 1:]):
        d += 1
    return d


def _label_points(ax, ins, region, real, legend: bool):
    """Place every real point's strain next to it (in the inset when it lies in the zoomed box)
    so that no label overlaps another text, a marker or the inset, or leaves its axes; where
    none of the candidate places is free, the label is a number listed in the legend. The
    layout is redone after the legend grows, until nothing changes. The labels are placed again
    (same texts) each time the figure is drawn, after its final layout: a figure of several
    axes filled later keeps them apart too."""
    fig = ax.figure
    numbered: dict[int, int] = {}
    state = dict(ins=ins, region=region, real=real, digits=_decimals(real), numbered=numbered)
    relayout = True
    for _ in range(5):
        if relayout:
            _layout(fig)
        renderer = fig._get_renderer()
        for a in getattr(ax, "_point_labels", []):
            a.remove()
        ax._point_labels = []
        failed = _place_groups(ax, state, renderer, existing=None)
        if not failed:
            break
        for p in sorted(failed, key=lambda p: (p.eps, p.x_m, p.id)):
            numbered.setdefault(p.id, len(numbered) + 1)
        if legend:  # a legend no wider than before leaves the layout as it is
            by_id = {p.id: p for p in real}
            before = ax.get_legend().get_window_extent(renderer).width
            _diagram_legend(ax, [(n, by_id[i]) for i, n in sorted(numbered.items(), key=lambda t: t[1])],
                            widen=getattr(ax.get_legend(), "_widen", None))
            relayout = ax.get_legend().get_window_extent(renderer).width > before + 0.5
    ax._point_label_state = state
    _place_on_draw(ax, "point labels", partial(_relabel, ax))
    return ax._point_labels


def _place_groups(ax, state, renderer, existing):
    """Labels of the main axes (points outside the zoomed box; the inset and that box kept free),
    then of the inset. New annotations (``existing`` None) or the given ones moved."""
    ins, region, real = state["ins"], state["region"], state["real"]

    def zoomed(p):
        return region is not None and region[0] <= p.eps <= region[1] and region[2] <= p.x_m <= region[3]

    texts = _fixed_texts(ax.figure, renderer)
    blocked = []
    if ins is not None:  # the inset and the box it zooms into (labelled in the inset)
        corners = ax.transData.transform([(region[0], region[2]), (region[1], region[3])])
        pad = 2.0 * ax.figure.dpi / 72.0
        blocked = [ins.get_tightbbox(renderer).padded(pad), Bbox(corners).padded(pad)]
    groups = [(ax, [p for p in real if not zoomed(p)], blocked)]
    if ins is not None:
        groups.append((ins, [p for p in real if zoomed(p)], []))
    failed = []
    for axes, pts, obstacles in groups:
        if existing is not None:
            pts = [p for p in pts if p.id in existing]
        anns, fails = _place(axes, pts, renderer, obstacles + texts, state["digits"], state["numbered"],
                             existing)
        if existing is None:
            ax._point_labels += anns
        texts += [a.get_window_extent(renderer) for a in anns]
        failed += fails
    return failed


class _PlaceOnDraw(Artist):
    """Calls ``place(renderer)`` first whenever the figure is drawn, after its layout: labels are
    placed again where the final positions are known (a saved PNG matches what was checked)."""

    def __init__(self, place, role: str):
        super().__init__()
        self._place, self.role = place, role
        self.set_in_layout(False)
        self.set_zorder(-100)

    def draw(self, renderer):
        if self.get_visible():
            self._place(renderer)


def _place_on_draw(ax, role: str, place) -> None:
    """Add one :class:`_PlaceOnDraw` of ``role`` to the axes (a second call adds none)."""
    if not any(isinstance(a, _PlaceOnDraw) and a.role == role for a in ax.get_children()):
        ax.add_artist(_PlaceOnDraw(place, role))


def _relabel(ax, renderer) -> None:
    """Move the diagram's point labels to free places (at draw time)."""
    if getattr(ax, "_point_labels", None):
        existing = {a._point_id: a for a in ax._point_labels}
        _place_groups(ax, ax._point_label_state, renderer, existing)


def _layout(fig):
    """The figure's final positions (its layout engine's pass, or a draw without output)."""
    engine = fig.get_layout_engine()
    if engine is not None:
        engine.execute(fig)
    else:
        fig.draw_without_rendering()


def _fixed_texts(fig, renderer):
    """Window extents of the figure's texts that are not point labels (titles, tick labels, legend)."""
    from matplotlib.text import Text

    out = []
    for t in fig.findobj(Text):
        if t.get_visible() and t.get_text() and not getattr(t, "_is_point_label", False):
            out.append(t.get_window_extent(renderer))
    return out


class _Extents:
    """Window extents ``(x0, y0, x1, y1)`` of "offset points" annotations at trial offsets: the text's
    extent at offset 0 is measured once per (text, rotation, alignment) and shifted (a text's
    layout does not depend on where it sits; measuring it at every trial spot was most of the
    picture time). One per placement pass (the axes' limits and the figure's size are fixed there)."""

    def __init__(self, renderer):
        self.renderer = renderer
        self._base: dict = {}

    def __call__(self, ann, offset, pad: float = 0.0) -> np.ndarray:
        key = (id(ann), ann.get_text(), ann.get_rotation(), ann.get_ha(), ann.get_va())
        base = self._base.get(key)
        if base is None:
            was = ann.get_position()
            ann.set_position((0.0, 0.0))
            base = self._base[key] = np.array(ann.get_window_extent(self.renderer).extents)
            ann.set_position(was)
        k = ann.figure.dpi / 72.0
        dx, dy = offset[0] * k, offset[1] * k
        return base + np.array([dx - pad, dy - pad, dx + pad, dy + pad])


def _gap(e, q):
    """Distances from the points ``q`` (pixels, shape (n, 2)) to the box ``e`` (x0, y0, x1, y1)."""
    dx = np.maximum(np.maximum(e[0] - q[:, 0], q[:, 0] - e[2]), 0.0)
    dy = np.maximum(np.maximum(e[1] - q[:, 1], q[:, 1] - e[3]), 0.0)
    return np.hypot(dx, dy)


def _clashes(e, boxes) -> int:
    """How many of ``boxes`` (x0, y0, x1, y1) the box ``e`` overlaps."""
    return sum(e[0] < c[2] and c[0] < e[2] and e[1] < c[3] and c[1] < e[3] for c in boxes)


def _outside(e, frame) -> bool:
    """Whether the box ``e`` reaches beyond the ``frame`` (a Bbox)."""
    return not (frame.x0 <= e[0] and e[2] <= frame.x1 and frame.y0 <= e[1] and e[3] <= frame.y1)


def _place(axes, pts, renderer, obstacles, digits, numbered, existing=None):
    """Greedy placement in the points' order; returns the annotations and the points that found no
    free place (a numbered label, or one of ``existing`` -- annotations by point id, moved rather
    than made -- takes the least crowded place instead)."""
    fig = axes.figure
    frame = axes.get_window_extent().padded(-fig.dpi / 72.0)
    xlim, ylim = sorted(axes.get_xlim()), sorted(axes.get_ylim())
    shown = [p for p in pts if xlim[0] <= p.eps <= xlim[1] and ylim[0] <= p.x_m <= ylim[1]]
    s = fig.dpi / 72.0
    margin = (1.0 if existing is None else 0.4) * s  # placed with room to spare, kept while free
    marker_boxes, centres = [], []
    for line in axes.get_lines():
        if line.get_linestyle() != "None" or line.get_marker() in (None, "None", ""):
            continue
        r = 0.5 * line.get_markersize() * s + 1.0
        for x, y in axes.transData.transform(line.get_xydata()):
            marker_boxes.append((x - r, y - r, x + r, y + r))
            centres.append((x, y))
    centres = np.array(centres + [(np.inf, np.inf)])

    gap = _gap
    line_px = []
    for line in axes.get_lines():
        if line.get_linestyle() == "None" or len(line.get_xydata()) < 2:
            continue
        d = line.get_transform().transform(line.get_xydata())
        for a, b in zip(d[:-1], d[1:]):
            k = max(int(np.hypot(*(b - a)) / (2.0 * s)), 1)
            t = np.linspace(0.0, 1.0, k, endpoint=False)[:, None]
            line_px.append(a + t * (b - a))
    line_px = np.vstack(line_px + [np.zeros((0, 2))])
    boxes = [tuple(b.extents) for b in obstacles] + marker_boxes
    anns, failed = [], []
    extent = _Extents(renderer)
    for p in shown:
        style = MARKERS[p.kind]
        text = f"({numbered[p.id]})" if p.id in numbered else f"{p.eps:.{digits}f}"
        if existing is not None:
            ann = existing[p.id]
        else:
            ann = axes.annotate(text, (p.eps, p.x_m), xytext=(0, 0), textcoords="offset points",
                                fontsize=_LABEL_FONT, color=style["color"], zorder=6, annotation_clip=False)
            ann._is_point_label = True
            ann._point_id = p.id
            ann.set_gid(f"label:{p.kind}:{p.id}")
        best = forced = None
        own = axes.transData.transform([(p.eps, p.x_m)])
        # markers next to each other are told apart by colour, not by where their labels are
        others = centres[np.hypot(*(centres - own).T) > 10.0 * s]
        if existing is not None:  # drawn again: a label still free and nearest its point stays
            e = ann.get_window_extent(renderer).padded(margin).extents
            if (frame.x0 <= e[0] and e[2] <= frame.x1 and frame.y0 <= e[1] and e[3] <= frame.y1
                    and not _clashes(e, boxes)
                    and not np.any(gap(e, others) < gap(e, own)[0] + 3.0 * s)):
                boxes.append(tuple(e))
                anns.append(ann)
                continue
        for ring, r in enumerate(_LABEL_RADII):
            for dx, dy in _LABEL_DIRECTIONS:
                f = 1.0 if dx and dy else 1.4
                ann.set_position((f * r * dx, f * r * dy))
                ann.set_ha({1: "left", -1: "right", 0: "center"}[dx])
                ann.set_va({1: "bottom", -1: "top", 0: "center"}[dy])
                e = extent(ann, (f * r * dx, f * r * dy), margin)
                clashes = _clashes(e, boxes)
                outside = _outside(e, frame)
                if forced is None or (outside, clashes) < forced[0]:
                    forced = ((outside, clashes), ann.get_position(), ann.get_ha(), ann.get_va())
                if outside or clashes:
                    continue
                hits = 2 * int(np.sum((line_px[:, 0] > e[0]) & (line_px[:, 0] < e[2]) & (line_px[:, 1] > e[1]) &
                                      (line_px[:, 1] < e[3]))) + 4 * ring  # near, and off the lines
                # nearer its own marker than any other's, so it cannot be read as another point's
                if np.any(gap(e, others) < gap(e, own)[0] + 3.0 * s):
                    if existing is None:
                        continue
                    hits += 12
                if best is None or hits < best[0]:
                    best = (hits, ann.get_position(), ann.get_ha(), ann.get_va())
                if hits == 4 * ring:
                    break
            if best is not None and best[0] <= 4 * ring:
                break
        if best is None and p.id not in numbered and existing is None:
            failed.append(p)
            ann.remove()
            continue
        best = best or (None,) + forced[1:]  # a number with no free place: the least crowded one
        ann.set_position(best[1])
        ann.set_ha(best[2])
        ann.set_va(best[3])
        boxes.append(tuple(ann.get_window_extent(renderer).padded(margin).extents))
        anns.append(ann)
    return anns, failed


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
        lo, hi = curves.value_range
        right = d["value"] > lo + 0.6 * (hi - lo)   # near the right edge: the text to the left
        ax.annotate(f"{what}\n{curves.varied} = {d['value']:.6g}", (d["value"], d["eps"]),
                    textcoords="offset points", xytext=(-6 if right else 6, -18),
                    ha="right" if right else "left", fontsize=7)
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
