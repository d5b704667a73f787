"""Drawings of the slit beam's shape, in the style of the paper's snapshots.

Uses matplotlib's object API (``matplotlib.figure.Figure``): importing this
module selects no backend and opens no window.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Rectangle

from .beam import BeamLayout, BeamModel, beam_shape

__all__ = ["plot_shape", "shape_outline", "new_shape_axes"]


def new_shape_axes(n: int = 1, figsize=None):
    """A figure with ``n`` side-by-side axes for beam snapshots, not tied to pyplot."""
    fig = Figure(figsize=figsize or (1.6 * n + 0.4, 4.2), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    return fig, list(axes)


def _n(rot):
    return np.stack([np.cos(rot), np.sin(rot)], axis=-1)


def shape_outline(layout: BeamLayout, q, eps: float, params: dict | None = None) -> dict:
    """The beam's outline polygon (with the slits cut in) and its centre line.

    Returns
    -------
    dict
        ``"polygon"``: (M, 2) vertices, counter-clockwise: up the right edge,
        down the left edge, with a notch at every slit (both faces drawn at
        their own rotation, so an open slit shows as a wedge); ``"centre"``:
        the centre-line points; ``"shape"``: the :func:`~slitcont.beam.beam_shape`
        dict.
    """
    shp = beam_shape(layout, q, eps, params)
    t = layout.t
    pts, rot = shp["points"], shp["rotation"]
    n = _n(rot)
    faces: dict[int, list[dict]] = {}
    for sl in shp["slits"]:
        faces.setdefault(sl["index"], []).append(sl)
    right, left = [], []
    i = 0
    while i < len(pts):
        P, m = pts[i], n[i]
        if i in faces:
            P2, m2 = pts[i + 1], n[i + 1]
            sides = {sl["side"]: sl for sl in faces[i]}
            for edge, sgn, out in (("right", 1.0, right), ("left", -1.0, left)):
                out.append(P + sgn * t / 2 * m)
                if edge in sides:
                    depth = t / 2 - sides[edge]["s"] * t
                    out.append(P + sgn * depth * m)
                    out.append(P2 + sgn * depth * m2)
                out.append(P2 + sgn * t / 2 * m2)
            i += 2
            continue
        right.append(P + t / 2 * m)
        left.append(P - t / 2 * m)
        i += 1
    poly = np.array(right + left[::-1])
    return {"polygon": poly, "centre": pts, "shape": shp}


def plot_shape(model, q, eps: float, ax=None, params: dict | None = None, *, color: str = "0.8",
               edgecolor: str = "k", show_centre: bool = False, show_clamps: bool = True,
               title: str | None = None, xlim: tuple[float, float] | None = None):
    """Draw the beam at state ``q`` and strain ``eps``, slits open or closed, as the paper's snapshots.

    Parameters
    ----------
    model
        A :class:`~slitcont.beam.BeamModel` (or its :class:`~slitcont.beam.BeamLayout`).
    q
        Coordinates (``model.coords`` order), e.g. a graph point's ``state``.
    eps
        End-shortening strain (the top clamp is at height ``1 - eps``).
    ax
        Axes to draw into (default: a new figure's).
    params
        Parameter values by name overriding the model's (e.g. after ``with_params``).
    color, edgecolor
        Fill and outline colours of the beam.
    show_centre
        Also draw the centre line.
    show_clamps
        Draw the clamps as hatched blocks.
    title
        Axes title (default ``eps = ...``).
    xlim
        Lateral limits (default: symmetric, fitting the beam).

    Returns
    -------
    matplotlib.axes.Axes
    """
    layout = model.layout if isinstance(model, BeamModel) else model
    if not isinstance(layout, BeamLayout):
        raise TypeError(f"plot_shape draws a BeamModel or BeamLayout, not {type(model).__name__}")
    if ax is None:
        fig = Figure(figsize=(1.8, 4.2), layout="constrained")
        ax = fig.add_subplot()
    out = shape_outline(layout, q, eps, params)
    poly = out["polygon"]
    ax.add_patch(Polygon(poly, closed=True, facecolor=color, edgecolor=edgecolor, lw=0.8, zorder=2))
    if show_centre:
        c = out["centre"]
        ax.plot(c[:, 0], c[:, 1], color="tab:blue", lw=0.6, zorder=3)
    t = layout.t
    top = 1.0 - eps
    if show_clamps:
        w, h = 2.2 * t, 0.06
        for y0 in (-h, top):
            ax.add_patch(Rectangle((-w / 2, y0), w, h, facecolor="white", edgecolor="k", hatch="////",
                                   lw=0.8, zorder=1))
    span = max(np.max(np.abs(poly[:, 0])), 1.1 * t) * 1.15
    ax.set_xlim(*(xlim if xlim is not None else (-span, span)))
    ax.set_ylim(-0.08, top + 0.08)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_visible(False)
    ax.set_title(title if title is not None else rf"$\varepsilon = {eps:.4f}$", fontsize=8)
    return ax
