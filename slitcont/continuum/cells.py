"""Cells of the continuum tier: a strip with one cut, loaded at its end, for section laws of the rod.

The cell is the continuum beam of width ``W`` (default 0.25: a strip of length ``4 W``), cut at
mid-length from the right edge to depth ``s W``; its bottom edge clamped, its top edge free and
loaded by the consistent nodal forces of an end traction: a compressive force ``P``, a moment
``M`` (linear axial stress, tension on the cut side ``+x`` positive) and a shear force ``Q``
along ``+x`` (parabolic shear stress). The cut's pairs are in frictionless unilateral contact,
solved by an active set on the continuum's own ``(tau, gap)`` coordinates. The loads are tiny
(``SCALE``): the response is the small-strain one.

:func:`sliding_compliance` is the extra lateral displacement of the end per unit shear of the cut
strip over the intact one, with the moment at the cut held at zero: the compliance of the closed
frictionless cut in shear (its faces slide, the ligament takes the whole shear force), which the
rod's ``slit_sliding`` uses. Units: ``E = 1``, unit depth; the compliance ``E delta / Q`` is
dimensionless and independent of ``W``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import sympy as sp

__all__ = ["CutStrip", "cut_strip", "end_response", "sliding_compliance", "SCALE"]

#: Load scale: end rotations ~1e-5, finite-strain terms ~1e-10 of the response.
SCALE = 1e-7


@dataclass(frozen=True)
class CutStrip:
    """A compiled cell: the model, its problem with end-load parameters, the top nodes (by ``x``)."""

    model: object
    problem: object
    top: np.ndarray
    x_top: np.ndarray
    width: float


def cut_strip(s: float, density: int = 8, width: float = 0.25) -> CutStrip:
    """The cell with a right cut of depth ``s`` (``s = 0``: the intact strip); see the module docstring."""
    from ..assembly import AssembledProblem, ElementGroup
    from ..beam import Slit
    from .model import _layout, _problem, _symbolic_groups, continuum_model

    T = float(width)
    m0 = continuum_model(T, [Slit("right", 0.0, s)] if s > 0 else [], density=density)
    top = m0.mesh.top
    mesh = dataclasses.replace(m0.mesh, top=np.zeros(0, np.int64))        # the top end is free
    lay = _layout(mesh, -1)
    uni = sorted(int(lay.index[b, 1]) for f in mesh.faces for b in f.upper)
    model = dataclasses.replace(m0, mesh=mesh, layout=lay, unilateral=tuple(uni),
                                unilateral_groups=tuple(0 for _ in uni))
    base = _problem(model)
    xs = mesh.X[top, 0]
    order = np.argsort(xs)
    top, xs = top[order], xs[order]
    fP, fM, fQ = np.zeros(len(top)), np.zeros(len(top)), np.zeros(len(top))
    g, gw = np.polynomial.legendre.leggauss(4)
    for e in range(0, len(top) - 1, 2):   # consistent nodal forces on the quadratic top edges
        a, b = xs[e], xs[e + 2]
        for gi, wi in zip(g, gw):
            x = (a + b) / 2 + (b - a) / 2 * gi
            for k, N in enumerate((gi * (gi - 1) / 2, 1 - gi ** 2, gi * (gi + 1) / 2)):
                jac = wi * (b - a) / 2 * N
                fP[e + k] += jac * (-1.0 / T)
                fM[e + k] += jac * (12 * x / T ** 3)
                fQ[e + k] += jac * (1.5 / T * (1 - 4 * x * x / T ** 2))
    Ps, Ms, Qs, u, w, wp, wm, wq = (sp.Symbol(n, real=True) for n in
                                    ("P_end", "M_end", "Q_end", "u", "w", "wp", "wm", "wq"))
    # the continuum's energy is per E W (its forces in units of E W): the loads enter divided by W
    load = ElementGroup("end_load", -((Ps * wp + Ms * wm) * u + Qs * wq * w) / T, (u, w),
                        np.c_[lay.index[top, 1], lay.index[top, 0]], (wp, wm, wq), np.c_[fP, fM, fQ])
    eps = _symbolic_groups(mesh.kind, model.material)[0]
    P = AssembledProblem.from_elements(list(base.groups) + [load], base.n, eps,
                                       params={Ps: 0.0, Ms: 0.0, Qs: 0.0}, coord_names=base.coord_names,
                                       unilateral=base.unilateral, coordinate_scale=base.coordinate_scale,
                                       residual_scale=base.residual_scale)
    return CutStrip(model, P, top, xs, T)


def end_response(cell: CutStrip, P: float, M: float, Q: float = 0.0, bonded: bool = False,
                 max_sets: int = 50):
    """``(rotation, lateral displacement, closed pairs)`` of the top end under ``P, M, Q``.

    ``P`` in units of ``E W`` (compression positive), ``M`` of ``E W^2``, ``Q`` of ``E W``; the
    rotation (slope of the axial displacements across the top edge) is per ``SCALE``, the lateral
    displacement (mean over the top edge's nodes) per ``SCALE W``. The contact is solved by an
    active set: a closed pair opens when its force pulls, an open one closes when it penetrates.
    ``bonded``: the cut's faces are glued (gap and sliding held at zero), the intact strip on the
    same mesh.
    """
    from .statics import equilibrium

    T = cell.width
    Pl = cell.problem.with_params(P_end=SCALE * P * T, M_end=SCALE * M * T ** 2, Q_end=SCALE * Q * T)
    uni = list(Pl.unilateral)
    index = cell.model.layout.index
    glued = sorted(int(index[b, 0]) for f in cell.model.mesh.faces for b in f.upper) if bonded else []
    closed, q = set(uni), None
    for _ in range(max_sets):
        q = equilibrium(Pl, 0.0, q0=q, held=sorted(closed) + glued, tol=1e-13).q
        if bonded:
            break
        F = Pl.residual(q, 0.0)
        new = {i for i in uni if (i in closed and F[i] >= 0) or (i not in closed and q[i] < 0)}
        if new == closed:
            break
        closed = new
    else:
        raise RuntimeError(f"the contact active set of the cut strip did not settle in {max_sets} sets")
    rotation = np.polyfit(cell.x_top, q[index[cell.top, 1]], 1)[0] / SCALE
    lateral = float(np.mean(q[index[cell.top, 0]])) / (SCALE * T)
    return float(rotation), lateral, closed


def sliding_compliance(s: float, density: int = 8, width: float = 0.25) -> dict:
    """The closed cut's compliance in shear, ``E delta / Q`` (dimensionless; module docstring).

    Loads: ``P = 1`` (keeps the cut closed), ``Q = 1`` and ``M = Q L_top`` (``L_top = 2 W``, the
    cut to the loaded end), so the moment at the cut is zero; the frictionless cut against the
    same mesh with its faces bonded. Returns ``{"s", "compliance", "extra_rotation" (per unit Q,
    the coupling the rod leaves out), "closed", "pairs"}``.
    """
    if not 0 < s < 1:
        raise ValueError(f"s = {s!r} is invalid: allowed 0 < s < 1")
    cell = cut_strip(s, density, width)
    lever = 0.5 / width                  # the cut (y = 1/2) to the top end (y = 1), in W
    r0, d0, _ = end_response(cell, 1.0, lever, 1.0, bonded=True)
    r1, d1, closed = end_response(cell, 1.0, lever, 1.0)
    # the end's extra lateral displacement less what the extra rotation at the cut carries up to it
    delta = (d1 - d0) + (r1 - r0) * lever
    return {"s": float(s), "compliance": float(delta), "extra_rotation": float(r1 - r0),
            "closed": len(closed), "pairs": len(cell.problem.unilateral)}
