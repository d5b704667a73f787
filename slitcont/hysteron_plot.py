"""Pictures of a transition graph (``transitions.png`` of ``slitcont run``; the files are written by
:func:`slitcont.pipeline.write`).

States are drawn as horizontal bars over their stable strain range, one level
per state (ordered by ``x_m``), labelled at their centre; transitions are
vertical arrows at the switching strain from the source's level to the
target's, labelled with the strain: increasing strain ("up") red and solid,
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

from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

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
    lv = _levels(tg)
    lo, hi = tg.eps_range
    span = hi - lo
    for s in tg.states:
        y = lv[s.id]
        c = _DIR_COLORS.get(s.direction, "0.4")
        if s.artefact:  # a discretisation sliver: grey, dotted, named as such
            c = "0.55"
        ax.plot([s.lo, s.hi], [y, y], color=c, lw=7, alpha=0.35 if not s.open_slits else 0.6,
                solid_capstyle="butt", ls=":" if s.artefact else "-")
        ax.annotate(s.label + (" (artefact)" if s.artefact else ""), (0.5 * (s.lo + s.hi), y), ha="center",
                    va="center", fontsize=9, bbox=dict(boxstyle="round,pad=0.25", fc="white", ec=c, lw=1.0,
                                                       ls=":" if s.artefact else "-"), zorder=6)
    off = 0.006 * span
    seen: dict[tuple, int] = {}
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
        if label_strains:
            text = f"{t.eps:.4f}" + ("*" if t.protocol_choice else "")
            ax.annotate(text, (x, 0.5 * (y0 + y1)), textcoords="offset points",
                        xytext=(3 if t.drive == "up" else -3, 0), ha="left" if t.drive == "up" else "right",
                        va="center", fontsize=6.5, color=st["color"], rotation=90)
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
    ax.legend(handles=handles, fontsize=6.5, loc="best", frameon=False)
    if title:
        ax.set_title(title)
    return ax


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
    return fig
