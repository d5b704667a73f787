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

:func:`open_cut_cell` and :func:`open_cut_response` are the open cut at finite strain: a strip of
the beam's width (4 widths long by default) cut at mid-length, its two ends rigid and turned by
prescribed rotations, the top held laterally and loaded by a fixed compressive force; along paths
of increasing end rotation they give the moment at the cut and the rotation concentrated there
(``docs/continuum.md``, "The open cut in cells").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import sympy as sp

__all__ = ["CutStrip", "cut_strip", "end_response", "sliding_compliance", "SCALE", "OpenCutCell", "open_cut_cell",
           "open_cut_response", "open_cut_stiffness_factor", "fit_strip_factors"]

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
    if bonded:
        closed = set(uni)
        q = equilibrium(Pl, 0.0, held=sorted(closed) + glued, tol=1e-13).q
    else:
        eq, closed = _contact_equilibrium(Pl, None, set(uni), (), 1e-13, max_sets)
        q = eq.q
    rotation = np.polyfit(cell.x_top, q[index[cell.top, 1]], 1)[0] / SCALE
    lateral = float(np.mean(q[index[cell.top, 0]])) / (SCALE * T)
    return float(rotation), lateral, closed


def _contact_equilibrium(problem, q0, closed: set, held: Sequence[int], tol: float, max_sets: int):
    """``(Equilibrium, closed pairs)`` at ``eps = 0`` with the cut's pairs in exact frictionless contact,
    by an active set from ``closed``: a closed pair opens when its force pulls, an open one closes when
    it penetrates; the coordinates ``held`` stay fixed throughout. Raises :class:`StaticsError` when
    the set does not settle in ``max_sets`` sets."""
    from .statics import StaticsError, equilibrium

    uni = problem.unilateral
    for _ in range(max_sets):
        eq = equilibrium(problem, 0.0, q0=q0, held=sorted(set(held) | closed), tol=tol)
        q0 = eq.q
        F = problem.residual(q0, 0.0)
        new = {i for i in uni if (i in closed and F[i] >= 0) or (i not in closed and q0[i] < 0)}
        if new == closed:
            return eq, closed
        closed = new
    raise StaticsError(f"the contact active set of the cut strip did not settle in {max_sets} sets")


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


# ----------------------------------------------------------------------------- the open cut at finite strain
@dataclass(frozen=True)
class OpenCutCell:
    """A compiled finite-strain cell of one cut (:func:`open_cut_cell`).

    The model is built in units of the cell's length (its width ``t = width / length``); every
    quantity the cell reports is scale-free: forces per ``E W`` (unit depth), moments per
    ``E W^2``, lengths per ``W``, rotations in radians.
    """

    model: object
    problem: object
    s: float
    side: str
    density: int
    width: float
    length: float
    t: float                        # the model's width (units of the cell's length)
    coords: tuple[int, int, int]    # the top end's (lateral, axial, rotation) coordinates
    glued: tuple[int, ...]          # the cut's sliding and gap coordinates (held together: bonded)
    top: np.ndarray                 # the top end's nodes
    bottom: np.ndarray              # the bottom end's nodes
    centre: int                     # the centre line's node at the cut (lower copy)

    @property
    def sign(self) -> int:
        return 1 if self.side == "right" else -1


def _check_int(name: str, v, lo: int) -> int:
    if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= lo):
        raise ValueError(f"{name} = {v!r} is invalid: allowed an integer {name} >= {lo}")
    return int(v)


def _check_real(name: str, v, lo: float, hi: float, what: str) -> float:
    ok = isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool) and np.isfinite(v)
    if not (ok and lo < float(v) < hi):
        raise ValueError(f"{name} = {v!r} is invalid: allowed {what}")
    return float(v)


def open_cut_cell(s: float, density: int = 8, width: float = 0.125, length: float | None = None,
                  side: str = "right") -> OpenCutCell:
    """A strip of width ``width`` and length ``length`` (default ``4 width``) cut at mid-length.

    The cut runs from the ``side`` edge to depth ``s width``; its faces are the continuum's
    ``(tau, gap)`` pairs in frictionless unilateral contact (exact complementarity). Both ends are
    rigid (the cell's length is the unit of the model): the bottom edge's nodes follow
    ``(X cos phi_b, X sin phi_b)`` (its centre fixed, its rotation ``phi_b`` prescribed), the top
    edge's ``(a + X cos phi_t, 1 + v + X sin phi_t)`` with three coordinates: the lateral
    displacement ``a`` (an element constant plus a coordinate, held or free), the axial
    displacement ``v`` (free, loaded by the compressive force ``P_end`` through the potential
    ``P_end v``) and ``phi_t`` (an element constant plus a coordinate held at zero: the rotation is
    prescribed, and that coordinate's residual is the end moment). The intact cell is this cell
    with its faces bonded (:func:`open_cut_response`, ``bonded=True``).

    Raises
    ------
    ValueError
        For an input out of range (the message names it and the allowed range).
    """
    from ..assembly import AssembledProblem, ElementGroup, QuadratureGroup
    from ..beam import Slit
    from . import elements as fe
    from .material import point_fields
    from .model import _outputs, _problem, _symbolic_groups, continuum_model

    s = _check_real("s", s, 0.0, 1.0, "0 < s < 1 (the cut's depth, a fraction of the width)")
    density = _check_int("density", density, 2)
    width = _check_real("width", width, 0.0, np.inf, "width > 0")
    length = 4 * width if length is None else _check_real("length", length, 2 * width, np.inf,
                                                          f"length > 2 width = {2 * width:g}")
    if side not in ("right", "left"):
        raise ValueError(f"side = {side!r} is invalid: allowed 'right' or 'left'")
    T = width / length
    model = continuum_model(T, [Slit(side, 0.0, s)], density=density)
    mesh, lay = model.mesh, model.layout
    base = _problem(model)
    eps, bulk, _ = _symbolic_groups(mesh.kind, model.material)
    nn = fe.NODES_PER_ELEMENT[mesh.kind]
    ng = len(fe.reference_rule(mesh.kind)[1])
    ft, fb = np.zeros(mesh.n_nodes), np.zeros(mesh.n_nodes)
    ft[mesh.top], fb[mesh.bottom] = 1.0, 1.0
    in_cut = (lay.partner >= 0)[mesh.elements].any(axis=1)
    at_end = ((ft + fb)[mesh.elements] > 0).any(axis=1)
    if (in_cut & at_end).any():
        raise ValueError(f"length = {length!r} is too short: the cut's elements reach an end")
    eb = np.flatnonzero(~in_cut)
    n0 = base.n
    ia, iv, ip = n0, n0 + 1, n0 + 2
    groups = []
    for g in base.groups:
        if g.name == "bulk":
            keep = np.flatnonzero(~at_end[eb])
            groups.append(dataclasses.replace(g, connectivity=g.connectivity[keep],
                                              element_values=g.element_values[keep], prescribed=g.prescribed[keep]))
        else:
            groups.append(g)
    # the elements touching an end: the end nodes' displacements are the rigid motions (nonlinear in the
    # rotation coordinate), the other nodes' their coordinates
    A, V, PHI = (sp.Symbol(n, real=True) for n in ("a_rigid", "v_rigid", "phi_rigid"))
    A0, PT, PB, P_end = (sp.Symbol(n, real=True) for n in ("a_end", "phi_top", "phi_bottom", "P_end"))
    G = [[(sp.Symbol(f"G{g}_{a}_x", real=True), sp.Symbol(f"G{g}_{a}_y", real=True)) for a in range(nn)]
         for g in range(ng)]
    w = [sp.Symbol(f"w{g}", real=True) for g in range(ng)]
    U = [(sp.Symbol(f"ux{a}", real=True), sp.Symbol(f"uy{a}", real=True)) for a in range(nn)]
    fl = [tuple(sp.Symbol(f"{n}{a}", real=True) for n in ("top", "bot", "Xend")) for a in range(nn)]
    th = PT + PHI
    disp = [(u[0] + f * (A0 + A + X * (sp.cos(th) - 1)) + h * X * (sp.cos(PB) - 1),
             u[1] + f * (V + X * sp.sin(th)) + h * X * sp.sin(PB)) for u, (f, h, X) in zip(U, fl)]
    points = list(zip(w, point_fields(disp, G, eps, model.material, fe.projection_matrix(mesh.kind))))
    ee = np.flatnonzero(at_end)
    nodes = mesh.elements[ee]
    Gv, wv = fe.element_constants(mesh.kind, mesh.X[nodes])
    vals = np.concatenate([Gv.reshape(len(ee), -1), wv / T,
                           np.stack([ft[nodes], fb[nodes], mesh.X[nodes, 0]], axis=2).reshape(len(ee), -1),
                           np.zeros((len(ee), 3))], axis=1)
    conn = np.concatenate([lay.index[nodes].reshape(len(ee), -1), np.tile([ia, iv, ip], (len(ee), 1))], axis=1)
    gpar = [sym for Gg in G for ga in Gg for sym in ga] + w + [sym for tr in fl for sym in tr] + [A0, PT, PB]
    groups.append(QuadratureGroup.create("rigid_ends", bulk["density"], bulk["fields"], points,
                                         [sym for u in U for sym in u] + [A, V, PHI], conn, gpar, vals,
                                         local=bulk["local"], local_solution=bulk["local_solution"]))
    groups.append(ElementGroup("end_force", P_end * V, (V,), np.array([[iv]])))
    outputs, ocoords = _outputs(model, eps)
    problem = AssembledProblem.from_elements(
        groups, n0 + 3, eps, params={P_end: 0.0},
        coord_names=tuple(base.coord_names) + ("a_rigid", "v_rigid", "phi_rigid"),
        unilateral=base.unilateral, unilateral_groups=model.unilateral_groups, outputs=outputs,
        output_coords=ocoords, coordinate_scale=np.r_[base.coordinate_scale, 0.1, 0.1, 0.1],
        residual_scale=np.r_[base.residual_scale, 1e-3, 1e-3, 1e-3], structure_key=("open_cut_cell", mesh.kind),
        dE_dp_aliases=("axial_force",))
    glued = tuple(sorted(int(i) for f in mesh.faces for b in f.upper for i in lay.index[b]))
    return OpenCutCell(model=model, problem=problem, s=s, side=side, density=density, width=width, length=length,
                       t=T, coords=(ia, iv, ip), glued=glued, top=np.asarray(mesh.top),
                       bottom=np.asarray(mesh.bottom), centre=int(mesh.centre[0]))


def _end_problem(cell: OpenCutCell, P: float, phi_top: float, phi_bottom: float, a0: float = 0.0):
    """The cell's problem at end force ``P`` and prescribed end rotations (and lateral offset ``a0``)."""
    g = next(g for g in cell.problem.groups if g.name == "rigid_ends")
    vals = g.element_values.copy()
    vals[:, -3:] = (a0, phi_top, phi_bottom)
    return cell.problem.with_params(P_end=P).with_element_values("rigid_ends", vals)


def _end_values(problem) -> tuple[float, float, float]:
    g = next(g for g in problem.groups if g.name == "rigid_ends")
    return tuple(float(v) for v in g.element_values[0, -3:])


def _positions(cell: OpenCutCell, problem, q) -> np.ndarray:
    """Deformed node positions (units of the cell's length), the ends' nodes included."""
    ia, iv, ip = cell.coords
    a0, pt, pb = _end_values(problem)
    x = cell.model.positions(q[:ia], 0.0)
    X = cell.model.mesh.X
    th = pt + q[ip]
    x[cell.top, 0] = a0 + q[ia] + X[cell.top, 0] * np.cos(th)
    x[cell.top, 1] = 1.0 + q[iv] + X[cell.top, 0] * np.sin(th)
    x[cell.bottom, 0] = X[cell.bottom, 0] * np.cos(pb)
    x[cell.bottom, 1] = X[cell.bottom, 0] * np.sin(pb)
    return x


def _section_rotation(x, X, nodes) -> float:
    """Rotation of a row of nodes, initially along ``x``: the angle of its least-squares line."""
    d = x[nodes] - x[nodes].mean(axis=0)
    _, _, vt = np.linalg.svd(d, full_matrices=False)
    e = vt[0] if vt[0] @ (X[nodes[-1]] - X[nodes[0]]) > 0 else -vt[0]
    return float(np.arctan2(e[1], e[0]))


def _measure(cell: OpenCutCell, problem, q, F, P: float, window: float) -> dict:
    """The cell's section quantities at the cut from the top end's reactions (exact statics)."""
    from ..beam import bending_factor

    ia, iv, ip = cell.coords
    a0, pt, pb = _end_values(problem)
    sg, T = cell.sign, cell.t
    x = _positions(cell, problem, q)
    X = cell.model.mesh.X
    fx, fy, m = float(F[ia]), -P, float(F[ip])     # the top end's forces on the body: lateral, axial, moment
    c = (a0 + q[ia], 1.0 + q[iv])                  # the top end's centre (its rotation's pivot)

    def moment(xx, yy):       # about the point (xx, yy), tension on +x positive
        return m + (c[0] - xx) * fy - (c[1] - yy) * fx

    xc = x[cell.centre]
    M = moment(*xc)
    # where the cut passes the centre line its two copies there slide apart under shear: the moment about
    # their midpoint is the one that does not take the slide's lever P * slide / 2
    lo_up = cell.model.mesh.centre
    d = x[lo_up[1]] - x[lo_up[0]] if lo_up[1] >= 0 else np.zeros(2)
    M_mid = moment(*(xc + d / 2))
    # rotation at the cut: the jump of the section rotation between the rows at 1/2 -+ window less the
    # bending between them along the centre line, int M / (EI b(1 - N)) dS over its rest length S (the
    # convention of bending_factor; N the section's normal force); the beam's procedure takes b(1 - P) and
    # integrates over the current height y: "rotation_y"
    ys = np.round(X[:, 1], 12)
    levels = np.unique(ys)
    lo, hi = levels[np.argmin(np.abs(levels - (0.5 - window)))], levels[np.argmin(np.abs(levels - (0.5 + window)))]
    inner = levels[(levels >= lo) & (levels <= hi) & (np.abs(levels - 0.5) > 1e-12)]
    cY, cp, phis = [], [], []
    for Y in inner:
        row = np.flatnonzero(ys == Y)
        row = row[np.argsort(X[row, 0])]
        cY.append(Y)
        cp.append(x[row[int(np.argmin(np.abs(X[row, 0])))]])
        phis.append(_section_rotation(x, X, row))
    jump = phis[-1] - phis[0]
    cY, cp, phis = np.r_[cY, 0.5], np.vstack([cp, xc]), np.r_[phis, np.interp(0.5, cY, phis)]
    o = np.argsort(cY)
    cY, cp, phis = cY[o], cp[o], phis[o]
    Ys = np.linspace(cY[0], cY[-1], 1601)
    px, py, ph = (np.interp(Ys, cY, v) for v in (cp[:, 0], cp[:, 1], phis))
    Mv = np.array([moment(a, b) for a, b in zip(px, py)])
    N = P * np.cos(ph) + fx * np.sin(ph)           # the section's normal force (it tilts by phi)
    EI = T ** 2 / 12
    crack = jump - float(np.trapezoid(Mv / (EI * bending_factor(1 - N, "neo-hookean")), Ys))
    crack_y = jump - float(np.trapezoid(Mv / (EI * bending_factor(1 - P, "neo-hookean")), py))
    return {"P": P, "M": sg * M / T, "M_mid": sg * M_mid / T, "slide": sg * float(d[0]) / T,
            "rotation": sg * crack, "rotation_y": sg * crack_y,
            "rotation_end": sg * (pt + q[ip] - pb), "rows_jump": sg * jump, "H_over_P": sg * fx / P,
            "end_moment": sg * moment(*c) / T, "lateral": sg * (a0 + q[ia]) / T, "shortening": -q[iv] / T,
            "centre_lateral": sg * xc[0] / T}


def open_cut_response(cell: OpenCutCell, P: float, rotations, *, bonded: bool = False, lateral: str = "held",
                      split: float = 0.5, window: float = 2.0, ramp_from: float | None = None,
                      ramp_rotation: float | None = None, ramp_steps: int = 10,
                      max_step: float = 0.05, until: float | None = None, tol: float = 1e-12, max_sets: int = 60,
                      stability: bool = False, bisections: int = 6) -> list[dict]:
    """The cell at the compressive end force ``P`` (units of ``E W``) along prescribed end rotations.

    ``rotations`` (radians, in the cut's opening sense; negative closes it) are the top end's
    rotation relative to the bottom's; the top takes ``split`` of it and the bottom ``split - 1``
    (default ``split = 0.5``: the ends turn by ``+-1/2`` of it and the cell is mirror-symmetric
    about the cut's line, as the beam is about its mid-height: the cut sits where the centre line
    is parallel to the cell's axis and the moment is largest). They are traced in the order given,
    from the unloaded cell at rotation 0 (in steps of at most ``max_step``, each started from the
    last two states; a step where Newton fails is halved, ``bisections`` times at most). With
    ``ramp_from``, the rotation ``ramp_rotation`` (default: the first one) is reached at the force
    ``ramp_from``, and the force and rotation then move to ``P`` and the first rotation along a
    straight line in ``ramp_steps`` steps: a long cell whose path at ``P`` from rotation 0 has a fold
    (it snaps open) reaches its open states so. The axial force is exactly
    ``P``. ``lateral = "held"``: the top's lateral displacement is held at zero (no sway; its
    reaction ``H`` enters the moment at the cut, zero by symmetry for ``split = 1/2``); ``"free"``:
    no lateral force. ``until``: stop after the first state whose ``rotation`` (at the cut) exceeds
    it. ``bonded``: the faces glued (the intact strip on the same mesh). The contact
    is solved exactly by an active set on the cut's gap coordinates, as in :func:`end_response`.

    Each state: ``P``, ``M`` (the moment at the cut about the centre line's point there, units of
    ``E W^2``, tension on the cut side positive; from the top end's reactions), ``rotation``
    (concentrated at the cut: the jump of the section rotation between the rows ``window`` widths
    below and above the cut, the ends for ``window = 2`` on a cell ``4 W`` long, less the bending
    between them, ``int M / (EI b(1 - N)) dS`` along the centre line's rest length, ``b`` the
    neo-Hookean factor of :func:`slitcont.beam.bending_factor`, ``N`` the section's normal force),
    ``rotation_y`` (the same with ``b(1 - P)`` over the current height: the beam's procedure),
    ``rotation_end``, ``rows_jump``, ``end_moment`` (about the top's centre), ``H_over_P``,
    ``lateral`` and ``shortening`` of the top and ``centre_lateral`` (per ``W``), ``slide`` (where the cut
    passes the centre line: its upper copy's lateral offset from the lower, per ``W``, towards the cut side
    positive; 0 elsewhere) and ``M_mid`` (the moment about the midpoint of the two copies: ``M`` is about
    the lower one, which under shear differs by the slide's lever ``P slide / 2``), ``closed`` (pairs
    in contact), ``pairs``, ``mouth_gap`` (per ``W``), ``theta`` (the faces' opening angle) and, with
    ``stability``, ``lowest_eigenvalue`` of the Hessian on the free coordinates. A rotation that
    Newton cannot reach ends the list (logged).
    """
    import logging

    from .statics import StaticsError, equilibrium, smallest_eigenvalue

    P = _check_real("P", P, 0.0, np.inf, "P > 0 (the compressive end force, units of E W)")
    if ramp_from is not None:
        ramp_from = _check_real("ramp_from", ramp_from, 0.0, np.inf, "ramp_from > 0 or None")
    if lateral not in ("free", "held"):
        raise ValueError(f"lateral = {lateral!r} is invalid: allowed 'free' or 'held'")
    split = _check_real("split", split, -1e-300, 1.0 + 1e-12, "0 <= split <= 1")
    window = _check_real("window", window, 0.0, np.inf, "window > 0 (widths)")
    max_step = _check_real("max_step", max_step, 0.0, np.inf, "max_step > 0 (radians)")
    rotations = np.asarray(rotations, dtype=float)
    if rotations.ndim != 1 or rotations.size < 1 or not np.all(np.isfinite(rotations)):
        raise ValueError(f"rotations = {rotations!r} is invalid: allowed a non-empty sequence of finite rotations")
    ia, _, ip = cell.coords
    uni = list(cell.problem.unilateral)
    fixed = [ip] + ([ia] if lateral == "held" else []) + (list(cell.glued) if bonded else [])
    log = logging.getLogger("slitcont")
    state = {"closed": set(uni), "hist": [], "last": None}

    def solve(r, force, q):
        pb = _end_problem(cell, force, cell.sign * split * r, -cell.sign * (1 - split) * r)
        if bonded:
            return pb, equilibrium(pb, 0.0, q0=q, held=sorted(fixed), tol=tol), state["closed"], sorted(fixed)
        eq, closed = _contact_equilibrium(pb, q, state["closed"], fixed, tol, max_sets)
        return pb, eq, closed, sorted(set(fixed) | closed)

    def guess(v):
        hist = state["hist"]
        if len(hist) >= 2 and hist[-1][0] != hist[-2][0]:
            (v1, q1), (v2, q2) = hist[-2], hist[-1]
            return q2 + (q2 - q1) * (v - v2) / (v2 - v1)
        return hist[-1][1].copy() if hist else None

    def march(start, end, step, at):
        """From the state at ``start`` to ``end`` of one scalar (the rotation or the force), ``at(v)`` the
        ``(rotation, force)`` there; False if Newton cannot reach ``end``."""
        n = max(1, int(np.ceil(abs(end - start) / step - 1e-9)))
        for v in np.linspace(start, end, n + 1)[1:]:
            v0, depth, targets = state["hist"][-1][0] if state["hist"] else start, 0, [float(v)]
            while targets:
                vt = targets[-1]
                try:
                    res = solve(*at(vt), guess(vt))
                except StaticsError as err:
                    depth += 1
                    if depth > bisections:
                        log.info("open_cut_response: s = %g, P = %g: not reached %g (%s)", cell.s, P, vt, err)
                        return False
                    targets.append(0.5 * (v0 + vt))
                    continue
                state["closed"], state["last"] = res[2], res
                state["hist"].append((vt, res[1].q))
                v0 = vt
                targets.pop()
        return True

    out = []
    r_now = 0.0
    if ramp_from is not None:
        r_ramp = float(rotations[0]) if ramp_rotation is None else float(ramp_rotation)
        if not march(0.0, r_ramp, max_step, lambda v: (v, ramp_from)):
            return out
        state["hist"] = [(0.0, state["hist"][-1][1])]      # the ramp's own variable, 0 -> 1
        r1 = float(rotations[0])
        if not march(0.0, 1.0, 1.0 / ramp_steps,
                     lambda v: (r_ramp + v * (r1 - r_ramp), ramp_from + v * (P - ramp_from))):
            return out
        state["hist"] = [(float(rotations[0]), state["hist"][-1][1])]
        r_now = float(rotations[0])
    for r in rotations:
        if (r != r_now or state["last"] is None) and not march(r_now, float(r), max_step, lambda v: (v, P)):
            break
        r_now = float(r)
        pb, eq, closed, held = state["last"]
        q = eq.q
        row = _measure(cell, pb, q, pb.residual(q, 0.0), P, window * cell.t)
        outs = pb.outputs(q, 0.0)
        f = cell.model.mesh.faces[0]
        row.update({"closed": 0 if bonded else len(closed), "pairs": len(uni),
                    "mouth_gap": float(q[cell.model.layout.index[f.upper[f.mouth], 1]]) / cell.t,
                    "theta": float(outs["theta_0"]), "axial_force": float(outs["axial_force"])})
        if stability:
            row["lowest_eigenvalue"] = float(smallest_eigenvalue(pb, eq, held=held)[0])
        out.append(row)
        if until is not None and row["rotation"] > until:
            break
    return out


def fit_strip_factors(s: float, P: float, samples, strips: int | None = None) -> dict:
    """The rod's fibre-law strips fitted to an open cut's moment ``samples`` ``[(rotation, M / (P W))]`` at ``P``.

    Two fits of the strips (``strip_law(W, s)``) by least squares in ``M / (P W)``, each with the rod's exact
    pivot geometry (:func:`slitcont.beam.cut_moment`): ``factor``, one factor on every strip's stiffness;
    and ``beta``, the ligament form ``kappa_k = 1 + beta P / (1 - a_k)`` (``a_k`` the strip's mid-depth per
    ``W``): each strip stiffened in proportion to the mean compressive stress ``P / (1 - a_k)`` of the
    ligament behind it, Tada's strips at ``P -> 0``. Returns both with their largest and rms residuals.
    """
    from scipy.optimize import minimize_scalar

    from ..beam import STRIPS, cut_moment, ligament_weights, strip_law

    law = strip_law(1.0, s, "fibre", STRIPS if strips is None else strips)
    w = ligament_weights(s, len(law))
    th, m = (np.array(v, dtype=float) for v in zip(*samples))

    def misfit(kappas):
        scaled = [(e, K * k) for (e, K), k in zip(law, kappas)]
        # cut_moment is linear in (K, P) jointly: M / P is the moment at the force 1 with K / P
        return np.array([cut_moment(a, 1.0, scaled, 1.0 / P) for a in th]) - m

    out = {"P": float(P), "states": int(len(th))}
    for name, kappas, x0 in (("factor", lambda x: np.full(len(law), x), 1.3),
                             ("beta", lambda x: 1.0 + x * P * w, 8.0)):
        best = minimize_scalar(lambda x: float(np.sum(misfit(kappas(x)) ** 2)), bracket=(0.5 * x0, x0), tol=1e-10)
        res = misfit(kappas(best.x))
        out[name] = float(best.x)
        out[f"{name}_max_residual"] = float(np.max(np.abs(res)))
        out[f"{name}_rms_residual"] = float(np.sqrt(np.mean(res ** 2)))
    return out


def open_cut_stiffness_factor(cell: OpenCutCell, P: float, *, strips: int | None = None, min_rotation: float = 5e-3,
                              max_rotation: float = 1.25, max_lever: float = 0.65, step: float = 0.025) -> dict:
    """The stiffening of the rod's fibre-law strips that gives the cell's open cut at the force ``P``.

    The cell is traced at ``P`` (units of ``E W``) by :func:`open_cut_response` until the rotation at
    the cut passes ``max_rotation`` or ``M / (P W)`` passes ``max_lever``; the states where the cut
    has opened (rotation above ``min_rotation``, radians) are fitted by :func:`fit_strip_factors`. The
    default ``max_lever`` covers the open cuts of the paper's beams (``M / (P W)`` up to 0.56-0.60 along
    their open branches, s = 0.4-0.95).

    Returns the fits of :func:`fit_strip_factors` (``factor``, ``beta`` and their residuals in
    ``M / (P W)``), ``states`` (the number fitted), their ``rotation_range`` and ``lever_range``
    (``M / (P W)``) and the ``samples`` ``(rotation, M / (P W))``. Raises :class:`RuntimeError` when
    fewer than 4 opened states are reached.
    """
    from scipy.optimize import brentq

    from ..beam import STRIPS, cut_moment, strip_law

    P = _check_real("P", P, 0.0, np.inf, "P > 0 (the compressive end force, units of E W)")
    strips = STRIPS if strips is None else _check_int("strips", strips, 1)
    law = strip_law(1.0, cell.s, "fibre", strips)
    rots = np.arange(step, 3.0 + 1e-9, step)
    # stop where the rod's strips at a factor 0.9 would pass max_lever: the cell's cut is stiffer
    until = max_rotation
    if cut_moment(max_rotation, 1.0, law, 0.9 / P) > max_lever:
        until = brentq(lambda a: cut_moment(a, 1.0, law, 0.9 / P) - max_lever, 1e-9, max_rotation)
    path = open_cut_response(cell, P, rots, max_step=step, until=until)
    rows = [(r["rotation"], r["M"] / P) for r in path if min_rotation < r["rotation"] <= max_rotation
            and r["M"] / P <= max_lever]
    if len(rows) < 4:
        raise RuntimeError(f"open_cut_stiffness_factor: s = {cell.s}, P = {P}: only {len(rows)} opened states "
                           f"reached (of {len(path)} traced)")
    out = fit_strip_factors(cell.s, P, rows, strips)
    th, m = (np.array(v) for v in zip(*rows))
    out.update({"rotation_range": [float(th.min()), float(th.max())], "lever_range": [float(m.min()), float(m.max())],
                "samples": [[float(a), float(b)] for a, b in rows]})
    return out
