"""The continuum tier: the slit beam as a 2D finite-strain hyperelastic body.

Geometry, units, conventions (those of the rod, :mod:`slitcont.beam`)
---------------------------------------------------------------------
Length ``L = 1`` along ``y``, width ``t`` along ``x``, unit depth, ``E = 1``.
Reference body ``-t/2 <= X <= t/2``, ``0 <= Y <= 1``; clamped at ``Y = 0`` and
at ``Y = 1`` where it is held at height ``1 - eps`` (``eps > 0`` compression,
the continuation parameter). The energy is divided by ``E t L``, so forces are
in units of ``EA = E t`` (the rod's), and ``axial_force = dE/deps`` is the
compressive end force.

Coordinates
-----------
Every node of the mesh (:mod:`slitcont.continuum.mesh`) not on a clamp carries
two coordinates: the displacement ``(u_x, u_y)`` from the homogeneously
compressed state, ``x = X + u_x``, ``y = (1 - eps) Y + u_y`` (so ``q = 0`` is the
undeformed body at ``eps = 0``; both clamps hold ``u = 0``). A node on the
*upper face* of a cut is instead described relative to its lower partner ``a``:

    x_b = x_a + tau_b e_t + g_b e_n,

with ``e_t`` the lower face's unit tangent at ``a`` (a difference of the
positions of ``a``'s neighbours on the face, oriented along ``+x`` in the
reference) and ``e_n`` its normal into the upper body. Its coordinates are the
tangential sliding ``tau_b`` and the normal gap ``g_b >= 0``, a unilateral
coordinate of the engine whose multiplier ``dE/dg_b >= 0`` is the compressive
contact force of the pair (frictionless contact with exact complementarity,
no penalty). Closed (``g = tau = 0``) the cut is the intact body. The gaps of
one cut form one slit (``unilateral_groups``). Node-to-node pairing assumes the
faces slide little along each other: the outputs record the sliding at the
mouth, ``sliding_c``, to check it.

Imperfections (as the rod): ``"force"``, a lateral force ``F`` (units of ``EA``,
``+`` towards ``+x``) on the mid-height centre node; ``"indenter"``, a rigid
obstacle at lateral position ``x_in`` acting on the mid-height edge node of the
side away from the buckling direction: ``u_x = x_in + sign * gamma`` with
``gamma >= 0`` a unilateral coordinate (``sign = sign(magnitude)``, needs
``magnitude * x_in > 0``).

Outputs
-------
``x_m`` (lateral displacement of the mid-height centre; the mean of both
copies where a cut passes through it), ``axial_force`` (= ``dE_dp``, units of
``EA``), per slit ``c``: ``theta_c`` (opening angle, radians: the angle from
the lower face's chord to the upper face's chord, each from the cut's inner end
to the mouth, positive when the mouth opens, for either side), ``mouth_opening_c``
(the normal gap at the mouth pair, units of ``L``) and ``sliding_c`` (the
tangential sliding at the mouth pair).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping, Sequence

import numpy as np
import sympy as sp

from ..beam import Imperfection, Slit
from ..geometry import WIDTH
from . import elements as fe
from .material import Material, moduli, plane_stress_stretch, point_density, point_fields
from .mesh import BeamMesh, hole_mesh, structured_mesh

__all__ = ["ContinuumModel", "continuum_model", "model_from_spec", "DENSITY"]

#: Default mesh density (elements across the width far from the tips).
DENSITY = 8


@dataclass(frozen=True)
class DofLayout:
    """Where every node's two coordinates are (``-1``: clamped)."""

    index: np.ndarray          # (n_nodes, 2) coordinate index of (u_x, u_y) or (tau, g); -1 clamped
    partner: np.ndarray        # (n_nodes,) lower partner of an upper-face node, else -1
    face_slot: np.ndarray      # (n_nodes, 2): (slit, pair) of an upper-face node, else -1
    names: tuple[str, ...]
    indenter: int              # coordinate index of gamma_in, or -1


def _layout(mesh: BeamMesh, indenter_node: int) -> DofLayout:
    n = mesh.n_nodes
    clamped = np.zeros(n, bool)
    clamped[mesh.bottom] = clamped[mesh.top] = True
    partner = -np.ones(n, np.int64)
    slot = -np.ones((n, 2), np.int64)
    for c, f in enumerate(mesh.faces):
        partner[f.upper] = f.lower
        slot[f.upper, 0] = c
        slot[f.upper, 1] = np.arange(len(f.upper))
    index = -np.ones((n, 2), np.int64)
    names = []
    k = 0
    # coordinates row by row along the beam (by height, then across; a cut's upper copy right after
    # its lower one): the Hessian of the long, narrow strip is then banded with a bandwidth of a few
    # rows of nodes, which the engine's banded Cholesky factorises in O(n bw^2)
    for i in np.lexsort((partner >= 0, mesh.X[:, 0], mesh.X[:, 1])):
        if clamped[i]:
            continue
        index[i] = (k, k + 1)
        k += 2
        if partner[i] >= 0:
            c, j = slot[i]
            names += [f"tau_{c}_{j}", f"gap_{c}_{j}"]
        elif i == indenter_node:
            names += ["gamma_in", f"uy_{i}"]
        else:
            names += [f"ux_{i}", f"uy_{i}"]
    return DofLayout(index=index, partner=partner, face_slot=slot, names=tuple(names),
                     indenter=int(index[indenter_node, 0]) if indenter_node >= 0 else -1)


# ----------------------------------------------------------------------------- symbolic elements
def _face_displacement(ua, tau, gap, prev, nxt, c, dX, flag):
    """Displacement of a node given by ``(tau, gap)`` relative to ``a`` (module docstring)."""
    Tx = dX + c[0] * prev[0] + c[1] * ua[0] + c[2] * nxt[0]
    Ty = c[0] * prev[1] + c[1] * ua[1] + c[2] * nxt[1]
    nrm = sp.sqrt(Tx ** 2 + Ty ** 2)
    ex, ey = Tx / nrm, Ty / nrm
    return (ua[0] + flag * (tau * ex - gap * ey), ua[1] + flag * (tau * ey + gap * ex))


@functools.lru_cache(maxsize=16)
def _symbolic_groups(kind: str, material: Material):
    """The bulk and cut element definitions (sympy), built once per element type and material."""
    nn = fe.NODES_PER_ELEMENT[kind]
    ng = len(fe.reference_rule(kind)[1])
    eps = sp.Symbol("eps", real=True)
    G = [[(sp.Symbol(f"G{g}_{a}_x", real=True), sp.Symbol(f"G{g}_{a}_y", real=True)) for a in range(nn)]
         for g in range(ng)]
    w = [sp.Symbol(f"w{g}", real=True) for g in range(ng)]
    gpar = [s for Gg in G for ga in Gg for s in ga] + w
    P = fe.projection_matrix(kind)
    dens, fields, local, lsol = point_density(material)
    # bulk: 2 dofs per node, each with a scale and offset (the indenter's gamma)
    U = [(sp.Symbol(f"ux{a}", real=True), sp.Symbol(f"uy{a}", real=True)) for a in range(nn)]
    so = [(sp.Symbol(f"s{a}", real=True), sp.Symbol(f"o{a}", real=True)) for a in range(nn)]
    disp = [(s_ * u[0] + o_, u[1]) for u, (s_, o_) in zip(U, so)]
    bulk = dict(density=dens, fields=fields, local=local, local_solution=lsol,
                points=list(zip(w, point_fields(disp, G, eps, material, P))),
                dofs=[s for u in U for s in u], params=gpar + [s for pair in so for s in pair])
    # cut: 8 dofs per node (u_a, tau, gap, previous and next stencil nodes), mapped node by node to
    # the node's displacement (a NodeMap: the quadrature stays the bulk's, affine in the displacements)
    names = ("ux", "uy", "tau", "gap", "px", "py", "nx", "ny")
    pnames = ("f", "cp", "cs", "cn", "dX", "s", "o", "sp", "op", "sn", "on")
    x = [sp.Symbol(nm, real=True) for nm in names]
    cpar = [sp.Symbol(nm, real=True) for nm in pnames]
    f_, cp, cs, cn, dX, s_, o_, sp_, op_, sn_, on_ = cpar
    ua = (s_ * x[0] + o_, x[1])
    prev = (sp_ * x[4] + op_, x[5])
    nxt = (sn_ * x[6] + on_, x[7])
    node_map = dict(inputs=tuple(x), params=tuple(cpar),
                    outputs=_face_displacement(ua, x[2], x[3], prev, nxt, (cp, cs, cn), dX, f_))
    D = [[sp.Symbol(f"{nm}{a}", real=True) for nm in names] for a in range(nn)]
    npar = [[sp.Symbol(f"{nm}{a}", real=True) for nm in pnames] for a in range(nn)]
    V = [(sp.Symbol(f"vx{a}", real=True), sp.Symbol(f"vy{a}", real=True)) for a in range(nn)]
    cut = dict(density=dens, fields=fields, local=local, local_solution=lsol,
               points=list(zip(w, point_fields(V, G, eps, material, P))),
               dofs=[s for d in D for s in d], params=gpar + [s for row in npar for s in row],
               node_map=node_map, node_values=[s for v in V for s in v])
    return eps, bulk, cut


# ----------------------------------------------------------------------------- the model
@dataclass(frozen=True)
class ContinuumModel:
    """A slit beam as a 2D finite-strain body (module docstring).

    Build with :func:`continuum_model`. ``problem()`` compiles it (element functions
    cached by structure); ``shape(q, eps)`` gives the deformed mesh.

    Attributes
    ----------
    name
        ``"continuum"``.
    t, slits, hole, density, material, imperfection
        The inputs of :func:`continuum_model`.
    mesh
        The :class:`~slitcont.continuum.mesh.BeamMesh`.
    layout
        Where each node's coordinates are.
    coord_names, unilateral, unilateral_groups
        Coordinate names; indices of the gaps (and ``gamma_in``); per unilateral
        coordinate its slit (the indenter after the slits).
    labels
        TeX labels of the outputs.
    """

    t: float
    slits: tuple[Slit, ...]
    hole: float
    density: int
    material: Material
    imperfection: Imperfection | None
    mesh: BeamMesh
    layout: DofLayout
    unilateral: tuple[int, ...]
    unilateral_groups: tuple[int, ...]
    labels: Mapping[str, str] = field(default_factory=dict)
    name: str = "continuum"
    scene_keys: Mapping[str, str] = field(default_factory=dict)

    @property
    def coord_names(self) -> tuple[str, ...]:
        return self.layout.names

    @property
    def n(self) -> int:
        return len(self.layout.names)

    # ------------------------------------------------------------------ compile
    def problem(self):
        """The :class:`~slitcont.assembly.AssembledProblem` (element functions compiled once per structure)."""
        return _problem(self)

    # ------------------------------------------------------------------ geometry of a state
    def positions(self, q, eps: float) -> np.ndarray:
        """``(n_nodes, 2)`` deformed node positions at state ``q`` and strain ``eps``."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise ValueError(f"q has shape {q.shape}; this model has {self.n} coordinates")
        lay, X = self.layout, self.mesh.X
        qe = np.append(q, 0.0)
        u = qe[lay.index]                        # (n_nodes, 2), clamped -> 0
        if lay.indenter >= 0:
            node = int(np.flatnonzero(lay.index[:, 0] == lay.indenter)[0])
            sign = 1.0 if self.imperfection.magnitude > 0 else -1.0
            u[node, 0] = self.imperfection.x_in + sign * q[lay.indenter]
        x = np.c_[X[:, 0] + u[:, 0], (1.0 - eps) * X[:, 1] + u[:, 1]]
        for f in self.mesh.faces:
            tau, gap = u[f.upper, 0], u[f.upper, 1]
            T = np.einsum("ki,kid->kd", f.coefficients, x[f.stencil])
            T /= np.linalg.norm(T, axis=1)[:, None]
            nrm = np.c_[-T[:, 1], T[:, 0]]
            x[f.upper] = x[f.lower] + tau[:, None] * T + gap[:, None] * nrm
        return x

    def state_from_positions(self, x, eps: float) -> np.ndarray:
        """The coordinates ``q`` whose :meth:`positions` at strain ``eps`` are ``x`` (its inverse).

        Regular nodes: ``u = x - (X, (1 - eps) Y)``; an upper-face node: its sliding and gap
        ``(x_b - x_a) . (e_t, e_n)`` on the lower face's tangent frame at its partner ``a``
        (from the positions of the stencil nodes, as in :meth:`positions`). Used to carry a
        state to a mirrored model (the symmetry tests). Clamped nodes must sit at their clamp.
        """
        x = np.asarray(x, dtype=float)
        lay, X = self.layout, self.mesh.X
        if x.shape != X.shape:
            raise ValueError(f"x has shape {x.shape}; this mesh has {X.shape[0]} nodes")
        u = np.c_[x[:, 0] - X[:, 0], x[:, 1] - (1.0 - eps) * X[:, 1]]
        if lay.indenter >= 0:
            node = int(np.flatnonzero(lay.index[:, 0] == lay.indenter)[0])
            sign = 1.0 if self.imperfection.magnitude > 0 else -1.0
            u[node, 0] = (u[node, 0] - self.imperfection.x_in) * sign
        for f in self.mesh.faces:
            T = np.einsum("ki,kid->kd", f.coefficients, x[f.stencil])
            T /= np.linalg.norm(T, axis=1)[:, None]
            nrm = np.c_[-T[:, 1], T[:, 0]]
            d = x[f.upper] - x[f.lower]
            u[f.upper, 0] = np.einsum("kd,kd->k", d, T)
            u[f.upper, 1] = np.einsum("kd,kd->k", d, nrm)
        q = np.zeros(self.n)
        free = lay.index >= 0
        q[lay.index[free]] = u[free]
        return q

    def shape(self, q, eps: float) -> dict:
        """The deformed body: ``"x"`` node positions, ``"elements"``, ``"kind"``, ``"faces"``, ``"t"``."""
        return {"x": self.positions(q, eps), "elements": self.mesh.elements, "kind": self.mesh.kind,
                "faces": self.mesh.faces, "t": self.t, "boundary": self.mesh.boundary}

    def deformation_gradients(self, q, eps: float) -> np.ndarray:
        """``(n_el, n_g, 2, 2)`` in-plane deformation gradients at the quadrature points."""
        x = self.positions(q, eps)
        G, _ = fe.element_constants(self.mesh.kind, self.mesh.X[self.mesh.elements])
        return np.einsum("eai,egaj->egij", x[self.mesh.elements], G)

    def energy_density(self, q, eps: float) -> np.ndarray:
        """``(n_el,)`` mean strain-energy density of each element (units of ``E``)."""
        from .material import energy_density

        F = self.deformation_gradients(q, eps)
        _, w = fe.element_constants(self.mesh.kind, self.mesh.X[self.mesh.elements])
        Fn = ((F[..., 0, 0], F[..., 0, 1]), (F[..., 1, 0], F[..., 1, 1]))
        W = energy_density(Fn, self.material) if self.material.plane == "stress" else \
            energy_density(Fn, self.material, Jbar=F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0])
        return np.sum(W * w, axis=1) / np.sum(w, axis=1)

    def principal_stretch(self, q, eps: float) -> np.ndarray:
        """``(n_el,)`` largest in-plane principal stretch over each element's quadrature points."""
        F = self.deformation_gradients(q, eps)
        C = np.einsum("egki,egkj->egij", F, F)
        tr = C[..., 0, 0] + C[..., 1, 1]
        det = C[..., 0, 0] * C[..., 1, 1] - C[..., 0, 1] ** 2
        lam2 = tr / 2 + np.sqrt(np.maximum(tr ** 2 / 4 - det, 0.0))
        return np.sqrt(lam2).max(axis=1)

    def plane_stress_residual(self, q, eps: float) -> float:
        """Largest ``|tau_33| / mu`` left by the unrolled Newton steps at the quadrature points."""
        if self.material.plane != "stress" or self.material.law != "neo-hookean":
            return 0.0
        F = self.deformation_gradients(q, eps)
        I1 = np.einsum("egij,egij->eg", F, F)
        J2 = F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]
        mu, K = moduli(self.material)
        _, r = plane_stress_stretch(I1, J2, mu, K)
        return float(np.max(np.abs(r)))

    def sliding(self, q, eps: float) -> list[float]:
        """Per slit the largest tangential sliding ``|tau|`` of its face pairs (units of ``L``)."""
        q = np.asarray(q, dtype=float)
        qe = np.append(q, 0.0)
        return [float(np.max(np.abs(qe[self.layout.index[f.upper, 0]]))) for f in self.mesh.faces]

    def smallest_face_element(self) -> list[float]:
        """Per slit the smallest element size along its face (the sliding scale of node-to-node contact)."""
        out = []
        for f in self.mesh.faces:
            xs = np.sort(self.mesh.X[np.r_[f.lower, [f.tip] if f.tip >= 0 else []].astype(int), 0])
            step = 2 if self.mesh.kind == "Q9" else 1     # quadratic: an element spans two node gaps
            out.append(float(np.min(xs[step:] - xs[:-step])) if len(xs) > step else float(np.ptp(xs)))
        return out


# ----------------------------------------------------------------------------- building
def _indenter_node(mesh: BeamMesh, imperfection: Imperfection | None) -> int:
    if imperfection is None or imperfection.kind != "indenter":
        return -1
    return mesh.left_mid if imperfection.magnitude > 0 else mesh.right_mid


def continuum_model(t: float = 0.125, slits: Sequence[Slit] = (), *, hole: float = 0.0,
                    density: int = DENSITY, material: Material | None = None,
                    imperfection: Imperfection | None = None) -> ContinuumModel:
    """The clamped-clamped slit beam as a 2D finite-element body.

    Parameters
    ----------
    t
        Width (units of ``L``), ``0 < t < 0.5``.
    slits
        :class:`slitcont.beam.Slit` objects (side, height ``z``, depth ``s``).
    hole
        Stop-hole diameter as a fraction of the width (``0``: a plain cut, structured
        Q9 mesh; ``> 0``: every cut ends on a hole whose far edge is at depth ``s``,
        unstructured T6 mesh by gmsh); needs ``hole < s``.
    density
        Elements across the width far from the tips (the accuracy knob), an integer >= 2.
    material
        The :class:`~slitcont.continuum.material.Material` (default: compressible
        neo-Hookean, ``nu = 0.49``, plane stress: the paper's FEM).
    imperfection
        ``Imperfection("force", F)`` or ``Imperfection("indenter", sign, x_in)``, or None.

    Raises
    ------
    ValueError
        For an argument out of range (the message names it and the allowed range).
    """
    if not (isinstance(t, (int, float)) and WIDTH[0] < float(t) < WIDTH[1]):
        raise ValueError(f"t = {t!r} is invalid: allowed {WIDTH[0]:g} < t < {WIDTH[1]:g}")
    if not (isinstance(density, (int, np.integer)) and not isinstance(density, bool) and density >= 2):
        raise ValueError(f"density = {density!r} is invalid: allowed an integer density >= 2")
    if not (isinstance(hole, (int, float)) and 0.0 <= float(hole) < 1.0):
        raise ValueError(f"hole = {hole!r} is invalid: allowed 0 <= hole < 1 (a fraction of the width)")
    slits = tuple(slits)
    for i, sl in enumerate(slits):
        if not isinstance(sl, Slit):
            raise ValueError(f"slits[{i}] = {sl!r} is not a Slit")
        if hole > 0 and not sl.s - hole > 0.02:
            raise ValueError(f"slits[{i}].s = {sl.s!r} with hole = {hole!r}: the hole's far edge is at depth s, "
                             "so the straight cut has length s - hole: allowed s > hole + 0.02")
    if imperfection is not None and imperfection.kind == "offset":
        raise ValueError("imperfection kind 'offset' is not available for the continuum: allowed 'force' "
                         "or 'indenter'")
    material = material or Material()
    mesh = hole_mesh(float(t), slits, float(hole), int(density)) if hole > 0 else \
        structured_mesh(float(t), slits, int(density))
    ind = _indenter_node(mesh, imperfection)
    lay = _layout(mesh, ind)
    uni = [int(lay.index[f.upper, 1][j]) for f in mesh.faces for j in range(len(f.upper))]
    groups = [c for c, f in enumerate(mesh.faces) for _ in range(len(f.upper))]
    if lay.indenter >= 0:
        uni.append(lay.indenter)
        groups.append(len(mesh.faces))
    order = np.argsort(uni)
    labels = {"eps": r"\varepsilon", "x_m": r"x_m", "axial_force": r"P/EA"}
    for c in range(len(slits)):
        labels[f"theta_{c}"] = rf"\theta_{{{c}}}"
        labels[f"mouth_opening_{c}"] = rf"\delta_{{{c}}}/L"
        labels[f"sliding_{c}"] = rf"\tau_{{{c}}}/L"
    return ContinuumModel(t=float(t), slits=slits, hole=float(hole), density=int(density), material=material,
                          imperfection=imperfection, mesh=mesh, layout=lay,
                          unilateral=tuple(int(uni[i]) for i in order),
                          unilateral_groups=tuple(int(groups[i]) for i in order),
                          labels=MappingProxyType(labels))


def _problem(model: ContinuumModel):
    from ..assembly import AssembledProblem, ElementGroup, NodeMap, QuadratureGroup

    mesh, lay = model.mesh, model.layout
    eps, bulk, cut = _symbolic_groups(mesh.kind, model.material)
    G, w = fe.element_constants(mesh.kind, mesh.X[mesh.elements])
    w = w / model.t                      # energies in units of E t L
    n_el, nn = mesh.elements.shape
    gvals = np.concatenate([G.reshape(n_el, -1), w], axis=1)
    is_upper = lay.partner >= 0
    in_cut = is_upper[mesh.elements].any(axis=1)
    sign = 0.0
    if lay.indenter >= 0:
        sign = 1.0 if model.imperfection.magnitude > 0 else -1.0
    ind_node = int(np.flatnonzero(lay.index[:, 0] == lay.indenter)[0]) if lay.indenter >= 0 else -1

    def scale_offset(nodes):
        s_ = np.ones(nodes.shape)
        o_ = np.zeros(nodes.shape)
        if ind_node >= 0:
            s_[nodes == ind_node] = sign
            o_[nodes == ind_node] = model.imperfection.x_in
        return s_, o_

    groups = []
    eb = np.flatnonzero(~in_cut)
    if eb.size:
        nodes = mesh.elements[eb]
        conn = lay.index[nodes].reshape(len(eb), 2 * nn)
        s_, o_ = scale_offset(nodes)
        vals = np.concatenate([gvals[eb], np.stack([s_, o_], axis=2).reshape(len(eb), -1)], axis=1)
        groups.append(QuadratureGroup.create("bulk", bulk["density"], bulk["fields"], bulk["points"],
                                             bulk["dofs"], conn, bulk["params"], vals, local=bulk["local"],
                                             local_solution=bulk["local_solution"]))
    ec = np.flatnonzero(in_cut)
    if ec.size:
        pair_of = {}
        for f in mesh.faces:
            for j, b in enumerate(f.upper):
                pair_of[int(b)] = (f, j)
        conn = -np.ones((len(ec), nn, 8), np.int64)
        par = np.zeros((len(ec), nn, 11))
        for r, e in enumerate(ec):
            for a, node in enumerate(mesh.elements[e]):
                node = int(node)
                if node in pair_of:
                    f, j = pair_of[node]
                    lo = int(f.lower[j])
                    prev, _, nxt = (int(v) for v in f.stencil[j])
                    conn[r, a, 0:2] = lay.index[lo]
                    conn[r, a, 2:4] = lay.index[node]
                    conn[r, a, 4:6] = lay.index[prev]
                    conn[r, a, 6:8] = lay.index[nxt]
                    c = f.coefficients[j]
                    dX = float(c @ mesh.X[f.stencil[j], 0])
                    so = [1.0, 0.0] * 3
                    for k, nd in enumerate((lo, prev, nxt)):
                        if nd == ind_node:
                            so[2 * k:2 * k + 2] = [sign, model.imperfection.x_in]
                    par[r, a] = [1.0, c[0], c[1], c[2], dX, *so]
                else:
                    conn[r, a, 0:2] = lay.index[node]
                    s1, o1 = (sign, model.imperfection.x_in) if node == ind_node else (1.0, 0.0)
                    par[r, a] = [0.0, 0.0, 0.0, 0.0, 1.0, s1, o1, 1.0, 0.0, 1.0, 0.0]
        vals = np.concatenate([gvals[ec], par.reshape(len(ec), -1)], axis=1)
        groups.append(QuadratureGroup.create("cut", cut["density"], cut["fields"], cut["points"], cut["dofs"],
                                             conn.reshape(len(ec), -1), cut["params"], vals,
                                             local=cut["local"], local_solution=cut["local_solution"],
                                             node_map=NodeMap(**cut["node_map"]),
                                             node_values=cut["node_values"]))
    params = {}
    imp = model.imperfection
    centre, centre_up = mesh.centre
    if imp is not None and imp.kind == "force":
        F_in, u = sp.Symbol("F_in", real=True), sp.Symbol("u", real=True)
        groups.append(ElementGroup("lateral_force", -F_in * u, (u,), lay.index[[centre], 0][:, None]))
        params[F_in] = float(imp.magnitude)
    outputs, ocoords = _outputs(model, eps)
    n = len(lay.names)
    scale = np.full(n, 0.1)
    return AssembledProblem.from_elements(
        groups, n, eps, params=params, coord_names=lay.names, unilateral=model.unilateral,
        unilateral_groups=model.unilateral_groups, outputs=outputs, output_coords=ocoords,
        coordinate_scale=scale, residual_scale=np.full(n, 1e-3),
        structure_key=("continuum", mesh.kind, model.material), dE_dp_aliases=("axial_force",))


def _outputs(model: ContinuumModel, eps: sp.Symbol):
    """Output expressions (sympy) and the coordinates they use."""
    mesh, lay = model.mesh, model.layout
    syms: dict[int, sp.Symbol] = {}

    def coord(i: int):
        if i < 0:
            return sp.Integer(0)
        if i not in syms:
            syms[i] = sp.Symbol(f"q{i}", real=True)
        return syms[i]

    ind_node = int(np.flatnonzero(lay.index[:, 0] == lay.indenter)[0]) if lay.indenter >= 0 else -1

    def disp(node: int):
        ux, uy = coord(int(lay.index[node, 0])), coord(int(lay.index[node, 1]))
        if node == ind_node:
            sign = 1 if model.imperfection.magnitude > 0 else -1
            ux = model.imperfection.x_in + sign * ux
        return ux, uy

    face_of = {int(b): (f, j) for f in mesh.faces for j, b in enumerate(f.upper)}

    def displacement(node: int):
        if node not in face_of:
            return disp(node)
        f, j = face_of[node]
        prev, _, nxt = (int(v) for v in f.stencil[j])
        c = f.coefficients[j]
        dX = float(c @ mesh.X[f.stencil[j], 0])
        tau, gap = coord(int(lay.index[node, 0])), coord(int(lay.index[node, 1]))
        return _face_displacement(disp(int(f.lower[j])), tau, gap, disp(prev), disp(nxt),
                                  tuple(sp.Float(v) for v in c), sp.Float(dX), 1)

    def position(node: int):
        ux, uy = displacement(node)
        X, Y = mesh.X[node]
        return sp.Float(X) + ux, (1 - eps) * sp.Float(Y) + uy

    centre, centre_up = mesh.centre
    xm = displacement(centre)[0]
    if centre_up >= 0:
        xm = (xm + displacement(centre_up)[0]) / 2
    outputs = {"x_m": xm}
    for c, (sl, f) in enumerate(zip(model.slits, mesh.faces)):
        m_lo, m_up = int(f.lower[f.mouth]), int(f.upper[f.mouth])
        e_lo = f.tip if f.tip >= 0 else int(f.lower[f.end])
        e_up = f.tip if f.tip >= 0 else int(f.upper[f.end])
        (ax, ay), (bx, by) = position(m_lo), position(e_lo)
        (cx, cy), (dx, dy) = position(m_up), position(e_up)
        lx, ly = ax - bx, ay - by
        ux_, uy_ = cx - dx, cy - dy
        sgn = 1 if sl.side == "right" else -1
        outputs[f"theta_{c}"] = sgn * sp.atan2(lx * uy_ - ly * ux_, lx * ux_ + ly * uy_)
        outputs[f"mouth_opening_{c}"] = coord(int(lay.index[m_up, 1]))
        outputs[f"sliding_{c}"] = coord(int(lay.index[m_up, 0]))
    return outputs, {s: i for i, s in syms.items()}


def model_from_spec(spec) -> ContinuumModel:
    """The model of a scene's ``[model]`` table (a validated :class:`~slitcont.continuum.spec.ContinuumSpec`).

    Raises :class:`slitcont.scene.SceneError` naming the key path when the model rejects a value.
    """
    from ..scene import SceneError, _fmt

    slits = []
    for i, sl in enumerate(spec.slits):
        try:
            slits.append(Slit(sl.side, sl.z, sl.s))
        except ValueError as err:
            raise SceneError(f"model.slits[{i}] = {_fmt(sl.to_dict())}: {err}") from None
    imperfection = None
    if spec.imperfection is not None:
        imp = spec.imperfection
        try:
            imperfection = Imperfection(imp.kind, imp.magnitude, imp.x_in)
        except ValueError as err:
            raise SceneError(f"model.imperfection = {_fmt(imp.to_dict())}: {err}") from None
    try:
        material = Material(law=spec.law, nu=spec.nu, plane=spec.plane)
        return continuum_model(spec.t, slits, hole=spec.hole, density=spec.density, material=material,
                               imperfection=imperfection)
    except ValueError as err:
        raise SceneError(f"model: {err}") from None
