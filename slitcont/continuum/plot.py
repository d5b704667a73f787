"""Drawing a continuum state: the deformed body coloured by strain-energy density, slits open or closed.

Uses matplotlib's object API: importing this module selects no backend.
"""

from __future__ import annotations

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

__all__ = ["plot_shape", "FIELDS"]

#: What :func:`plot_shape` can colour the elements by.
FIELDS = ("energy", "stretch")

# corner nodes of each element type, in boundary order
_CORNERS = {"Q9": (0, 4, 1, 5, 2, 6, 3, 7), "T6": (0, 3, 1, 4, 2, 5)}


def plot_shape(model, q, eps: float, ax=None, *, field: str = "energy", cmap: str = "viridis",
               title: str | None = None, colorbar: bool = False):
    """Draw the deformed body at state ``q`` and strain ``eps``.

    Parameters
    ----------
    model
        A :class:`~slitcont.continuum.model.ContinuumModel`.
    q, eps
        The state (``model.coord_names`` order) and the strain.
    field
        ``"energy"`` (strain-energy density per element, units of ``E``) or ``"stretch"``
        (largest in-plane principal stretch).
    Returns
    -------
    matplotlib.axes.Axes
    """
    if field not in FIELDS:
        raise ValueError(f"field = {field!r} is invalid: allowed {', '.join(map(repr, FIELDS))}")
    if ax is None:
        ax = Figure(figsize=(1.8, 4.2), layout="constrained").add_subplot()
    x = model.positions(q, eps)
    el = model.mesh.elements[:, list(_CORNERS[model.mesh.kind])]
    values = model.energy_density(q, eps) if field == "energy" else model.principal_stretch(q, eps)
    pc = PolyCollection(x[el], array=values, cmap=cmap, edgecolors="face", linewidths=0.2)
    ax.add_collection(pc)
    for f in model.mesh.faces:     # the cut faces: open slits show as a gap between the two lines
        for nodes in (f.lower, f.upper):
            pts = x[np.r_[[f.tip] if f.tip >= 0 and model.slits else [], nodes].astype(int)]
            ax.plot(pts[:, 0], pts[:, 1], color="k", lw=0.5)
    if colorbar:
        ax.figure.colorbar(pc, ax=ax, shrink=0.6)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_title(title if title is not None else f"eps = {eps:.4f}", fontsize=8)
    ax.set_xticks([])
    return ax
