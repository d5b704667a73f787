"""Pictures of a transition graph (``transitions.png`` of ``slitcont run``; the files are written by
:func:`slitcont.pipeline.write`).

States are drawn as horizontal bars over their stable strain range, one level
per state (ordered by ``x_m``), labelled at their centre (beside the bar where
arrows cross it); transitions are
vertical arrows at the switching strain from the source's level to the
target's, labelled with the strain (or, where there is no free place next to
the arrow, a number and a legend row): increasing strain ("up") red and solid,
decreasing ("down") blue and dashed, each shifted slightly to its side of the
switching strain so that an up and a down transition at one strain stay
apart. Continuous transitions (no jump) are drawn thinner; a protocol choice
(symmetric pitchfork) is marked with a star. The multistability band colours
each strain interval by the number of stable states.

Uses matplotlib's object API (``matplotlib.figure.Figure``): importing this
module selects no backend and opens no window.
"""

from __future__ import annotations

import logging
from functools import partial

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .plot import _clashes, _decimals, _Extents, _fixed_texts, _gap, _layout, _outside, _place_on_draw
from .transition_graph import TransitionGraph

__all__ = ["plot_transition_graph", "plot_multistability_band", "transitions_figure",
           "diagram_with_band", "BAND_COLORS", "DRIVE_STYLES"]

log = logging.getLogger("slitcont")

#: Fill colour of the band by number of stable states (the last one for more).
BAND_COLORS = ["white", "0.90", "#9ecae1", "#fdae6b", "#e6550d", "#a63603"]
#: Arrow styles of up and down transitions.
DRIVE_STYLES = {"up": dict(color="tab:red", ls="-"), "down": dict(color="tab:blue", ls="--")}
_DIR_COLORS = {"left": "tab:blue", "right": "tab:red", "none": "0.4"}
_COUNT_NAMES = {0: "none", 1: "monostable", 2: "bistable", 3: "tristable", 4: "quadstable"}


def _levels(tg: TransitionGraph) -> dict[int, int]:
    """One level per state, ordered by x_m at the middle of its range (ties by id)."""
    mid = {s.id: s.x_m_at(0.5 * (s.lo + s.hi)) for s in tg.states}
    order = sorted(tg.states, key=lambda s: (mid[s.id], s.id))
    return {s.id: k for k, s in enumerate(order)}


def plot_transition_graph(tg: TransitionGraph, ax=None, title: str | None = None,
                          label_strains: bool = True):
    """Draw the states (bars over their stable range) and transitions (arrows); returns the axes.

    Every text of the panel is placed so that it overlaps no other text, no state box, no arrow
    and no bar, and stays inside the axes: a state's name sits at the middle of its bar, or
    beside it on its level where arrows cross it; a transition's strain is written along its
    arrow (on its side first), nearer its own arrow than any other; where no such place is
    free, the arrow gets a number and the legend (outside the axes, right) a row
    ``(n) source -> target, drive, eps``. The labels are placed again, same texts, each time
    the figure is drawn (after its final layout).

    Parameters
    ----------
    tg
        The transition graph.
    ax
        Axes to draw on (a new figure's otherwise).
    title
        Axes title.
    label_strains
        Write the switching strain beside each arrow.
    """
    if ax is None:
        fig = Figure(figsize=(6.4, 3.6), layout="constrained")
        ax = fig.add_subplot()
    fig = ax.figure
    if not hasattr(fig.canvas, "get_renderer"):  # a renderer for the placement passes
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
    lv = _levels(tg)
    lo, hi = tg.eps_range
    span = hi - lo
    names = {s.id: s.label for s in tg.states}
    boxes, bars = [], []
    for s in tg.states:
        y = lv[s.id]
        c = _DIR_COLORS.get(s.direction, "0.4")
        if s.artefact:  # a discretisation sliver: grey, dotted, named as such
            c = "0.55"
        bars.append(ax.plot([s.lo, s.hi], [y, y], color=c, lw=7, alpha=0.35 if not s.open_slits else 0.6,
                            solid_capstyle="butt", ls=":" if s.artefact else "-")[0])
        box = ax.annotate(s.label + (" (artefact)" if s.artefact else ""), (0.5 * (s.lo + s.hi), y),
                          xytext=(0, 0), textcoords="offset points", ha="center", va="center", fontsize=9,
                          bbox=dict(boxstyle="round,pad=0.25", fc="white", ec=c, lw=1.0,
                                    ls=":" if s.artefact else "-"), zorder=6, annotation_clip=False)
        box._is_point_label = True  # placed here, not a fixed text
        box._state = s
        box.set_gid(f"state:{s.id}")
        boxes.append(box)
    off = 0.006 * span
    seen: dict[tuple, int] = {}
    arrows = []
    for t in tg.transitions:
        st = DRIVE_STYLES[t.drive]
        x = t.eps + (off if t.drive == "up" else -off)
        key = (round(t.eps / span, 9), t.drive)
        k = seen.get(key, 0)
        seen[key] = k + 1
        x += (1 if t.drive == "up" else -1) * k * 0.5 * off
        y0, y1 = lv[t.source], lv[t.target]
        ax.annotate("", xy=(x, y1), xytext=(x, y0), zorder=4,
                    arrowprops=dict(arrowstyle="-|>", color=st["color"], ls=st["ls"],
                                    lw=0.9 if t.continuous else 1.6, shrinkA=6, shrinkB=6,
                                    mutation_scale=10))
        arrows.append((t, x, y0, y1))
    ax.set_yticks(range(len(tg.states)))
    ax.set_yticklabels([s.label for s in sorted(tg.states, key=lambda s: lv[s.id])])
    ax.set_ylim(-0.7, len(tg.states) - 0.3)
    ax.set_xlim(lo - 0.02 * span, hi + 0.02 * span)
    ax.set_xlabel(r"$\varepsilon$" if tg.param == "eps" else tg.param)
    ax.set_ylabel("stable state")
    handles = [Line2D([], [], lw=1.6, **DRIVE_STYLES["up"], label="up (increasing strain)"),
               Line2D([], [], lw=1.6, **DRIVE_STYLES["down"], label="down (decreasing strain)"),
               Line2D([], [], lw=0.9, color="0.3", label="thin: continuous (no jump)")]
    if any(t.protocol_choice for t in tg.transitions):
        handles.append(Line2D([], [], ls="none", marker="*", color="0.3", label="* protocol choice"))
    if title:
        ax.set_title(title)
    digits = _decimals([t for t, *_ in arrows])
    labels = []
    for i, (t, x, y0, y1) in enumerate(arrows):
        if not label_strains:
            break
        text = f"{t.eps:.{digits}f}" + ("*" if t.protocol_choice else "")
        ann = ax.annotate(text, (x, 0.5 * (y0 + y1)), xytext=(0, 0), textcoords="offset points",
                          fontsize=6.5, color=DRIVE_STYLES[t.drive]["color"], zorder=6, annotation_clip=False)
        ann._is_point_label = True
        ann._strain_text = text
        ann._transition = i
        ann.set_gid(f"transition:{i}")
        labels.append(ann)
    state = dict(boxes=boxes, bars=bars, arrows=arrows, labels=labels, numbered={}, handles=handles,
                 names=names, digits=digits)
    ax._transition_labels = state
    _transition_legend(ax, state)
    _number_crowded(ax)
    _place_on_draw(ax, "transition labels", partial(_replace, ax))
    return ax


def _number_crowded(ax):
    """Numbers (and legend rows) for the transitions whose strain finds no free place in the
    figure's current layout; the layout is redone after the legend grows."""
    state = ax._transition_labels
    labels = state["labels"]
    relayout = True
    for _ in range(4):
        if relayout:
            _layout(ax.figure)
        renderer = ax.figure._get_renderer()
        failed = _place_transition_labels(ax, state, renderer, final=False)
        if not failed or set(failed) <= set(state["numbered"]):
            break  # placed, or only numbers left without a free place: they take the least crowded one
        for i in failed:
            state["numbered"].setdefault(i, len(state["numbered"]) + 1)
        for i, n in state["numbered"].items():
            labels[[a._transition for a in labels].index(i)].set_text(f"({n})")
        before = ax.get_legend().get_window_extent(renderer).width
        _transition_legend(ax, state)
        # a legend no wider than before leaves the axes where they are (it sits outside, right)
        relayout = ax.get_legend().get_window_extent(renderer).width > before + 0.5


_STATE_PAD_PT = 2.0     # state boxes and labels keep this far from bars, arrows and each other
_ARROW_HALF_PT = 2.5    # an arrow's shaft and head as an obstacle: this far either side
_ALONG = (0.5, 0.35, 0.65, 0.2, 0.8)   # places along an arrow, fraction from its source
_SIDE_PT = (2.0, 7.0)   # distances of a label from its arrow
_NUMBER_SIDE_PT = (2.0, 7.0, 12.0, 17.0)   # and of a number (more places, finer along the arrow)
_NUMBER_ALONG = (0.5, 0.35, 0.65, 0.2, 0.8, 0.1, 0.9, 0.0, 1.0)
_LABEL_ROOM_PT = 12.0   # a state's box keeps this far beside arrows where it can (room for labels)


def _transition_legend(ax, state):
    """Drive styles, then one row per numbered transition; outside the axes, right."""
    handles = list(state["handles"])
    arrows, names, digits = state["arrows"], state["names"], state["digits"]
    for i, n in sorted(state["numbered"].items(), key=lambda kv: kv[1]):
        t = arrows[i][0]
        handles.append(Line2D([], [], lw=1.6 if not t.continuous else 0.9, **DRIVE_STYLES[t.drive],
                              label=f"({n}) {names[t.source]} \u2192 {names[t.target]}, {t.drive}, "
                                    r"$\varepsilon$" + f" = {t.eps:.{digits}f}" + ("*" if t.protocol_choice else "")))
    if ax.get_legend() is not None:
        ax.get_legend().remove()
    ax.legend(handles=handles, fontsize=6.5, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              borderaxespad=0.0)


def _place_transition_labels(ax, state, renderer, final: bool = True) -> list[int]:
    """Place the state boxes, then the transition labels (in the order of the transitions);
    returns the transitions whose strain found no free place. With ``final`` a label (or a
    number) without a free place takes the least crowded one."""
    fig = ax.figure
    s = fig.dpi / 72.0
    extent = _Extents(renderer)
    frame = ax.get_window_extent(renderer).padded(-s)
    pad = _STATE_PAD_PT * s
    to_px = ax.transData.transform
    obstacles = [tuple(b.padded(pad).extents) for b in _fixed_texts(fig, renderer)
                 if b.overlaps(ax.get_window_extent(renderer).padded(4 * s))]
    bar_boxes = []
    half = 0.5 * 7.0 * s
    for line in state["bars"]:
        (xa, ya), (xb, _) = to_px(line.get_xydata())
        bar_boxes.append((min(xa, xb), ya - half, max(xa, xb), ya + half))
    arrow_boxes, shafts = [], []
    for t, x, y0, y1 in state["arrows"]:
        (px, pa), (_, pb) = to_px([(x, y0), (x, y1)])
        a, b = min(pa, pb) + 6 * s, max(pa, pb) - 6 * s    # shrinkA, shrinkB
        arrow_boxes.append((px - _ARROW_HALF_PT * s, a, px + _ARROW_HALF_PT * s, b))
        shafts.append(np.column_stack([np.full(25, px), np.linspace(a, b, 25)]))
    # state names: the middle of the bar, along it, then beside it on its level
    placed = []
    for box in state["boxes"]:
        st = box._state
        (xa, _), (xb, _) = to_px([(st.lo, 0.0), (st.hi, 0.0)])
        xc = 0.5 * (xa + xb)
        box.set_position((0.0, 0.0))
        box.set_ha("center")
        w = _box_extent(box, renderer).width
        on = [(xc, "center")]
        if xb - xa > w + 2 * pad:
            on += [(xa + f * (xb - xa), "center") for f in (0.3, 0.7, 0.15, 0.85)]
        beside = [(xb + pad + k * 6 * s, "left") for k in range(12)]
        beside += [(xa - pad - k * 6 * s, "right") for k in range(12)]
        best = None
        # on the bar, then beside it; first with room for the arrows' labels, then without
        for cands, room in ((on, _LABEL_ROOM_PT * s), (on, 0.0), (beside, _LABEL_ROOM_PT * s), (beside, 0.0)):
            near = [(a[0] - room, a[1], a[2] + room, a[3]) for a in arrow_boxes]
            for x, ha in cands:
                box.set_position(((x - xc) / s, 0.0))
                box.set_ha(ha)
                e = _box_extent(box, renderer).padded(pad).extents
                score = (_outside(e, frame), _clashes(e, near + placed + obstacles))
                if best is None or score < best[0]:
                    best = (score, box.get_position(), ha)
                if score[:2] == (False, 0):
                    break
            if best[0][:2] == (False, 0):
                break
        box.set_position(best[1])
        box.set_ha(best[2])
        placed.append(tuple(_box_extent(box, renderer).padded(pad).extents))
    blocked = obstacles + placed + bar_boxes + arrow_boxes
    failed = []
    for ann in state["labels"]:
        i = ann._transition
        t, x, y0, y1 = state["arrows"][i]
        numbered = i in state["numbered"]
        (px, pa), (_, pb) = to_px([(x, y0), (x, y1)])
        own = shafts[i]
        others = np.vstack([shafts[j] for j, a in enumerate(state["arrows"]) if j != i and a[0].drive == t.drive]
                           + [np.zeros((0, 2))])  # arrows of its colour
        side = 1 if t.drive == "up" else -1
        best = forced = None
        for sd in (side, -side):
            for rotation in (90, 0):
                for d in _NUMBER_SIDE_PT if numbered else _SIDE_PT:
                    for f in _NUMBER_ALONG if numbered else _ALONG:
                        yy = pa + f * (pb - pa)
                        ann.set_rotation(rotation)
                        ann.set_ha("left" if sd > 0 else "right")
                        ann.set_va("center")
                        offset = (sd * (d + _ARROW_HALF_PT), (yy - 0.5 * (pa + pb)) / s)
                        ann.set_position(offset)
                        e = extent(ann, offset, s)
                        score = (_outside(e, frame), _clashes(e, blocked))
                        if forced is None or score < forced[0]:
                            forced = (score, rotation, ann.get_position(), ann.get_ha())
                        if score != (False, 0):
                            continue
                        # nearer its own arrow than any other of its colour, and no arrow between
                        # the two, so it cannot be read as another's
                        if np.any(_gap(e, others) < _gap(e, own).min() + 1.5 * s) or _between(e, px, i, arrow_boxes):
                            if best is None and numbered:
                                best = (rotation, ann.get_position(), ann.get_ha())
                            continue
                        best = (rotation, ann.get_position(), ann.get_ha())
                        break
                    else:
                        continue
                    break
                else:
                    continue
                break
            else:
                continue
            break
        if best is None:
            if not numbered:
                failed.append(i)
                if not final:
                    continue
            best = forced[1:]
        ann.set_rotation(best[0])
        ann.set_position(best[1])
        ann.set_ha(best[2])
        ann.set_va("center")
        blocked.append(tuple(ann.get_window_extent(renderer).padded(s).extents))
    return failed


def _between(e, px, i, arrow_boxes) -> bool:
    """Whether an arrow other than the ``i``-th (at ``px``) runs between it and the box ``e``
    at the box's height."""
    lo, hi = (px, e[0]) if e[0] >= px else (e[2], px)
    return any(j != i and lo < 0.5 * (a[0] + a[2]) < hi and a[1] < e[3] and e[1] < a[3]
               for j, a in enumerate(arrow_boxes))


def _box_extent(box, renderer):
    """Window extent of a state's name with its box (the patch itself is only updated when drawn)."""
    pad = box.get_bbox_patch().get_boxstyle().pad * box.get_fontsize() + box.get_bbox_patch().get_linewidth()
    return box.get_window_extent(renderer).padded(pad * box.figure.dpi / 72.0)


def _replace(ax, renderer) -> None:
    """Place the transition panel's state boxes and labels again (at draw time)."""
    state = getattr(ax, "_transition_labels", None)
    if state:
        _place_transition_labels(ax, state, renderer, final=True)


def plot_multistability_band(tg: TransitionGraph, ax=None, text: bool = True):
    """The number of stable states per strain interval as a coloured band; returns the axes."""
    if ax is None:
        fig = Figure(figsize=(6.4, 0.9), layout="constrained")
        ax = fig.add_subplot()
    lo, hi = tg.eps_range
    span = hi - lo
    counts = set()
    for p in tg.multistability.get("profile", []):
        n = p["count"]
        counts.add(n)
        ax.axvspan(p["lo"], p["hi"], color=BAND_COLORS[min(n, len(BAND_COLORS) - 1)], lw=0)
        if text and p["hi"] - p["lo"] > 0.025 * span:
            ax.text(0.5 * (p["lo"] + p["hi"]), 0.5, str(n), ha="center", va="center", fontsize=8)
    for p in tg.multistability.get("profile", [])[1:]:
        ax.axvline(p["lo"], color="0.5", lw=0.5)
    ax.set_yticks([])
    ax.set_ylim(0, 1)
    ax.set_xlim(lo - 0.02 * span, hi + 0.02 * span)
    ax.set_ylabel("# stable", fontsize=7, rotation=0, ha="right", va="center")
    ax.set_xlabel(r"$\varepsilon$" if tg.param == "eps" else tg.param)
    handles = [Patch(fc=BAND_COLORS[min(n, len(BAND_COLORS) - 1)], ec="0.5", lw=0.5,
                     label=_COUNT_NAMES.get(n, f"{n}-stable")) for n in sorted(counts)]
    ax.legend(handles=handles, fontsize=6.5, loc="upper left", bbox_to_anchor=(1.0, 1.1), frameon=False)
    return ax


def diagram_with_band(graph, tg: TransitionGraph, figsize=(6.4, 5.2), title: str | None = None) -> Figure:
    """The bifurcation diagram with the multistability band under it (shared strain axis)."""
    from .plot import plot_diagram

    fig = Figure(figsize=figsize, layout="constrained")
    ax, band = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [5, 0.6]})
    plot_diagram(graph, ax=ax, title=title)
    ax.set_xlabel("")
    plot_multistability_band(tg, ax=band)
    return fig


def transitions_figure(tg: TransitionGraph, graph=None, title: str | None = None) -> Figure:
    """``transitions.png``: (the diagram,) the transition graph and the multistability band."""
    fig = Figure(figsize=(7.0, 8.2 if graph is not None else 5.0), layout="constrained")
    ratios = ([4.0] if graph is not None else []) + [3.0, 0.55]
    axes = fig.subplots(len(ratios), 1, sharex=True, gridspec_kw={"height_ratios": ratios})
    k = 0
    if graph is not None:
        from .plot import plot_diagram

        plot_diagram(graph, ax=axes[0], title=title)
        axes[0].set_xlabel("")
        k = 1
    plot_transition_graph(tg, ax=axes[k], title=None if graph is not None else title)
    axes[k].set_xlabel("")
    plot_multistability_band(tg, ax=axes[k + 1])
    _number_crowded(axes[k])  # again in the figure's final layout
    return fig
