"""Element assembly: one element energy, compiled once, mapped over a connectivity table.

A large energy is a sum of many copies of a few small ones: the elements of a
finite-element mesh, the cells of a finite-difference grid. Writing it as one
sympy expression costs time and memory that grow faster than the problem (a
sympy sum of 1e5 terms takes minutes to build and to hash). Here each *group*
of identical elements is written once::

    E(q; p, k) = sum_groups sum_e  W_g(U_e; c_e, p, k),     U_e = q[conn_e] (+ prescribed values)

``W_g`` is a sympy expression in the element's ``m`` degrees of freedom
``U_e``, its own constants ``c_e`` (nodal reference coordinates, quadrature
weights...), the continuation parameter ``p`` and the global fixed
parameters ``k``. It is compiled once to CasADi functions of one element
(energy, gradient, dense Hessian, parameter derivative, second derivative
along two directions), mapped over all elements in one call, and the global
gradient and sparse Hessian are scattered by index arrays computed once per
connectivity (``numpy.bincount``): the cost of an evaluation is linear in the
number of elements and no global symbolic expression is ever formed.

Prescribed degrees of freedom (boundary conditions) have ``conn = -1`` and the
value ``a + b p`` (arrays ``prescribed[..., 0]`` and ``prescribed[..., 1]``),
so a parameter that moves a boundary (the end-shortening strain of a clamped
beam) needs nothing in the element energy.

The structure key of an assembled problem is the hash of the element energies'
``srepr`` (small: one element) and of the connectivity arrays: a cache hit
costs a few milliseconds at any size.
"""

from __future__ import annotations

import collections
import hashlib
import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import casadi as ca
import numpy as np
import scipy.sparse as sps
import sympy as sp

from . import codegen
from ._translate import to_casadi
from .problem import ProblemError, _Buffered, _check_scale, _expression_hash

__all__ = ["ElementGroup", "QuadratureGroup", "NodeMap", "AssembledProblem", "assembly_cache_info",
           "clear_assembly_cache", "codegen_cache_dir"]

log = logging.getLogger("slitcont")


@dataclass(frozen=True, eq=False)
class ElementGroup:
    """One kind of element, mapped over a connectivity table.

    Attributes
    ----------
    name
        A short name (``"bulk"``, ``"cut"``), used in messages.
    energy
        The element energy ``W(U; c, p, k)``, a sympy expression.
    dofs
        The element's degrees of freedom ``U`` (sympy symbols, ``m`` of them).
    connectivity
        ``(n_el, m)`` integers: the global coordinate of each element dof, or
        ``-1`` where the dof is prescribed.
    element_params
        Symbols of the per-element constants ``c`` (may be empty).
    element_values
        ``(n_el, len(element_params))`` values of ``c``.
    prescribed
        ``(n_el, m, 2)``: a prescribed dof takes the value ``a + b p`` with
        ``(a, b) = prescribed[e, j]`` (read only where ``connectivity == -1``);
        default all zero.
    """

    name: str
    energy: sp.Expr
    dofs: tuple[sp.Symbol, ...]
    connectivity: np.ndarray
    element_params: tuple[sp.Symbol, ...] = ()
    element_values: np.ndarray | None = None
    prescribed: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "dofs", tuple(self.dofs))
        object.__setattr__(self, "element_params", tuple(self.element_params))
        conn = np.asarray(self.connectivity)
        if conn.ndim != 2 or conn.shape[1] != len(self.dofs) or conn.shape[0] < 1:
            raise ProblemError(f"ElementGroup {self.name!r}: connectivity has shape {conn.shape}; allowed "
                               f"(n_elements >= 1, {len(self.dofs)}) (one column per element dof)")
        if not np.issubdtype(conn.dtype, np.integer):
            raise ProblemError(f"ElementGroup {self.name!r}: connectivity must hold integers, got {conn.dtype}")
        object.__setattr__(self, "connectivity", np.ascontiguousarray(conn, dtype=np.int64))
        n_el = conn.shape[0]
        npar = len(self.element_params)
        vals = np.zeros((n_el, npar)) if self.element_values is None else \
            np.asarray(self.element_values, dtype=float)
        if vals.shape != (n_el, npar):
            raise ProblemError(f"ElementGroup {self.name!r}: element_values has shape {vals.shape}; "
                               f"allowed ({n_el}, {npar})")
        if not np.all(np.isfinite(vals)):
            raise ProblemError(f"ElementGroup {self.name!r}: element_values has non-finite entries")
        object.__setattr__(self, "element_values", np.ascontiguousarray(vals))
        pres = np.zeros((n_el, len(self.dofs), 2)) if self.prescribed is None else \
            np.asarray(self.prescribed, dtype=float)
        if pres.shape != (n_el, len(self.dofs), 2):
            raise ProblemError(f"ElementGroup {self.name!r}: prescribed has shape {pres.shape}; allowed "
                               f"({n_el}, {len(self.dofs)}, 2)")
        if not np.all(np.isfinite(pres)):
            raise ProblemError(f"ElementGroup {self.name!r}: prescribed has non-finite entries")
        pres = np.where((conn < 0)[..., None], pres, 0.0)
        object.__setattr__(self, "prescribed", pres)

    @property
    def n_elements(self) -> int:
        return int(self.connectivity.shape[0])


# ----------------------------------------------------------------------------- compiled elements
@dataclass
class _ElementFunctions:
    """The compiled functions of one element energy (shared by every problem using it)."""

    m: int
    all: ca.Function          # (U, c, p, k) -> (W, g, H, g_p)
    grad: ca.Function         # (U, c, p, k) -> (W, g)
    d2: ca.Function           # (U, c, p, k, v, w) -> D2g[v, w], v, w in R^(m+1)
    compile_seconds: float
    maps: dict = field(default_factory=dict)   # n_el -> mapped, buffered functions
    key: str = ""                              # the structure key (names the compiled maps)

    def eval_all(self, U, c, p, k, n_el: int, explicit_dp: bool = False):
        """``(W_e, g_e, H_e, g_p,e)`` of every element, flat (element-major; H column-major blocks);
        with ``explicit_dp`` also ``sum_e dW_e/dp`` at fixed dofs, None here (not among the compiled
        outputs: :meth:`eval_dp` computes it)."""
        out = _mapped(self, "all", n_el)(U, c, p, k)
        return (*out, None) if explicit_dp else out

    def eval_grad(self, U, c, p, k, n_el: int):
        """``(W_e, g_e)`` of every element, flat."""
        return _mapped(self, "grad", n_el)(U, c, p, k)

    def eval_d2(self, U, c, p, k, V, W, n_el: int):
        return _mapped(self, "d2", n_el)(U, c, p, k, V, W)[0]

    def eval_dp(self, U, c, p, k, n_el: int) -> float:
        """``sum_e dW_e/dp`` at fixed element dofs (the explicit dependence, exact from CasADi)."""
        f = self.maps.get(("dp", n_el))
        if f is None:
            Us, cs, ps, ks = (ca.SX.sym("U", self.grad.size1_in(0)), ca.SX.sym("c", self.grad.size1_in(1)),
                              ca.SX.sym("p"), ca.SX.sym("k", self.grad.size1_in(3)))
            W = self.grad(Us, cs, ps, ks)[0]
            base = ca.Function("dp", [Us, cs, ps, ks], [ca.densify(ca.jacobian(W, ps))])
            mapped = _map(base, n_el)
            if self.key and n_el >= COMPILE_MIN_ELEMENTS:
                mapped = _compiled(mapped, f"{self.key}|dp|{n_el}")
            f = self.maps[("dp", n_el)] = _Buffered(mapped)
        return float(np.sum(f(U, c, p, k)[0]))

    def grad_function(self) -> ca.Function:
        return self.grad


_ELEMENTS: dict[str, _ElementFunctions] = {}
_ASSEMBLIES: dict[str, "_Assembly"] = {}
_STATS = {"hits": 0, "misses": 0}


def assembly_cache_info() -> dict:
    """Numbers of compiled element energies and of assembly index sets held, and hits/misses."""
    return {"elements": len(_ELEMENTS), "assemblies": len(_ASSEMBLIES), **_STATS}


def clear_assembly_cache() -> None:
    _ELEMENTS.clear()
    _ASSEMBLIES.clear()
    _STATS.update(hits=0, misses=0)


def _element_key(group: ElementGroup, param: sp.Symbol, gsyms: Sequence[sp.Symbol]) -> str:
    text = "|".join([_expression_hash(group.energy), ",".join(map(str, group.dofs)),
                     ",".join(map(str, group.element_params)), str(param), ",".join(map(str, gsyms))])
    return hashlib.sha256(text.encode()).hexdigest()


def _compile_element(group: ElementGroup, param: sp.Symbol, gsyms: Sequence[sp.Symbol],
                     key: str = "") -> _ElementFunctions:
    t0 = time.perf_counter()
    m, nc, nk = len(group.dofs), len(group.element_params), len(gsyms)
    U, c, p, k = ca.SX.sym("U", m), ca.SX.sym("c", nc), ca.SX.sym("p"), ca.SX.sym("k", nk)
    table = {s: U[i] for i, s in enumerate(group.dofs)}
    table.update({s: c[i] for i, s in enumerate(group.element_params)})
    table[param] = p
    table.update({s: k[i] for i, s in enumerate(gsyms)})
    known = set(table)
    extra = group.energy.free_symbols - known
    if extra:
        raise ProblemError(f"ElementGroup {group.name!r}: the element energy depends on symbol(s) "
                           f"{sorted(map(str, extra))} that are neither its dofs, its element_params, the "
                           f"parameter {param} nor global parameters ({', '.join(map(str, gsyms)) or 'none'})")
    W = to_casadi(group.energy, table)
    H, g = ca.hessian(W, U)
    H, g = ca.densify(H), ca.densify(g)
    gp = ca.densify(ca.jacobian(g, p))
    x = ca.vertcat(U, p)
    v, w = ca.SX.sym("v", m + 1), ca.SX.sym("w", m + 1)
    d2 = ca.densify(ca.jtimes(ca.mtimes(ca.horzcat(H, gp), v), x, w))
    ins = [U, c, p, k]
    W = ca.densify(W)
    fa = ca.Function(f"{group.name}_all", ins, [W, g, H, gp])
    fg = ca.Function(f"{group.name}_grad", ins, [W, g])
    f2 = ca.Function(f"{group.name}_d2", ins + [v, w], [d2])
    return _ElementFunctions(m=m, all=fa, grad=fg, d2=f2, compile_seconds=time.perf_counter() - t0, key=key)


def _map(f: ca.Function, n_el: int) -> ca.Function:
    """``f`` over ``n_el`` elements: U and c stacked column-wise, p and k shared (not repeated)."""
    return f.map(f"{f.name()}_map", "serial", n_el, [2, 3], [])


#: Element counts from which a mapped element function is compiled to C (the loop over the
#: elements included; measured on 1D Bratu, 1000 two-node elements: 0.68 ms a call in CasADi's
#: VM, 0.57 ms mapping a compiled element, 0.09 ms compiled with the loop, after 0.25 s of gcc
#: once per machine, cached on disk). Below it the VM's map is used (nothing to wait for).
COMPILE_MIN_ELEMENTS = 64


def _mapped(fun, which: str, n_el: int) -> _Buffered:
    key = (which, n_el)
    f = fun.maps.get(key)
    if f is None:
        mapped = _map(getattr(fun, which), n_el)
        if fun.key and n_el >= COMPILE_MIN_ELEMENTS:
            mapped = _compiled(mapped, f"{fun.key}|{which}|{n_el}")
        f = fun.maps[key] = _Buffered(mapped)
    return f


# ----------------------------------------------------------------------------- quadrature groups
@dataclass(frozen=True, eq=False)
class QuadratureGroup(ElementGroup):
    """Elements whose energy is a weighted sum of one point energy: finite elements.

    ``W_e(U; c, p, k) = sum_g w_g(c) D(z_g(U; c, p); k)``, with

    - ``density`` ``D(z; k)``: a sympy expression in the ``fields`` symbols ``z``
      (e.g. the four entries of a deformation gradient) and the global parameters;
      optionally with ``local`` unknowns ``l`` (e.g. an out-of-plane stretch) that make
      ``D`` stationary, ``dD/dl = 0``, given as ``local_solution`` expressions
      ``l*(z)`` (e.g. a few unrolled Newton steps). The point derivatives are then
      those of the condensed density, ``dD/dz`` and
      ``D_zz - D_zl D_ll^-1 D_lz`` at ``l = l*(z)`` (exact where ``l*`` is the root);
    - ``points``: per quadrature point ``(w_g, z_g)``, sympy expressions of the
      element's dofs, its element parameters and ``p`` (the weight of the element
      parameters only).

    Evaluation: the field maps and their Jacobians per element and the point
    derivatives at every point come from small compiled functions (C, when a
    compiler is found, cached on disk; else CasADi's VM); the element gradient
    ``sum_g w_g B_g^T dD`` and Hessian ``sum_g w_g B_g^T D_zz B_g`` (plus the
    curvature of a nonlinear field map, ``sum_g w_g d2(dD . z_g)/dU2``) are numpy
    contractions. No element-level symbolic Hessian is formed, so compilation takes
    seconds and the cost of an evaluation is a few floating point operations per
    entry of the element matrices. Construct with :meth:`create`; ``energy`` is None.
    """

    density: sp.Expr | None = None
    fields: tuple[sp.Symbol, ...] = ()
    points: tuple = ()
    local: tuple[sp.Symbol, ...] = ()
    local_solution: tuple = ()
    node_map: "NodeMap | None" = None
    node_values: tuple[sp.Symbol, ...] = ()

    @classmethod
    def create(cls, name: str, density: sp.Expr, fields: Sequence[sp.Symbol], points: Sequence,
               dofs: Sequence[sp.Symbol], connectivity, element_params: Sequence[sp.Symbol] = (),
               element_values=None, prescribed=None, *, local: Sequence[sp.Symbol] = (),
               local_solution: Sequence = (), node_map: "NodeMap | None" = None,
               node_values: Sequence[sp.Symbol] = ()) -> "QuadratureGroup":
        """A quadrature group (class docstring); ``points`` is a sequence of ``(w_g, z_g)``.

        With a ``node_map`` (:class:`NodeMap`), the points are written in the ``node_values``
        (``n_out`` per node, node-major), which the map computes node by node from the element
        dofs (``dofs``: ``k_in`` per node, node-major) and the per-node map parameters (the last
        ``nodes * k_par`` element parameters, node-major).
        """
        pts = tuple((sp.sympify(w), tuple(sp.sympify(z) for z in zs)) for w, zs in points)
        if not pts:
            raise ProblemError(f"QuadratureGroup {name!r}: points is empty; allowed >= 1 (w_g, z_g) pairs")
        k = len(tuple(fields))
        for i, (_, zs) in enumerate(pts):
            if len(zs) != k:
                raise ProblemError(f"QuadratureGroup {name!r}: points[{i}] has {len(zs)} field values; "
                                   f"allowed {k} (one per field symbol)")
        if len(tuple(local)) != len(tuple(local_solution)):
            raise ProblemError(f"QuadratureGroup {name!r}: local has {len(tuple(local))} symbols and "
                               f"local_solution {len(tuple(local_solution))} expressions; allowed equal counts")
        node_values = tuple(node_values)
        if node_map is not None:
            nodes, rest = divmod(len(tuple(dofs)), len(node_map.inputs))
            if rest or nodes < 1 or len(node_values) != nodes * len(node_map.outputs) or \
                    len(tuple(element_params)) < nodes * len(node_map.params):
                raise ProblemError(f"QuadratureGroup {name!r}: with a node map of {len(node_map.inputs)} "
                                   f"inputs, {len(node_map.params)} parameters and {len(node_map.outputs)} "
                                   f"outputs per node, {len(tuple(dofs))} dofs, {len(node_values)} node values "
                                   f"and {len(tuple(element_params))} element parameters do not fit: allowed "
                                   "dofs = nodes * inputs, node_values = nodes * outputs, element_params "
                                   "ending in nodes * parameters")
        elif node_values:
            raise ProblemError(f"QuadratureGroup {name!r}: node_values without a node_map")
        return cls(name, None, tuple(dofs), connectivity, tuple(element_params), element_values, prescribed,
                   density=sp.sympify(density), fields=tuple(fields), points=pts, local=tuple(local),
                   local_solution=tuple(sp.sympify(e) for e in local_solution), node_map=node_map,
                   node_values=node_values)

    @property
    def point_params(self) -> tuple[sp.Symbol, ...]:
        """The element parameters the points use (all of them without a node map)."""
        if self.node_map is None:
            return self.element_params
        nodes = len(self.dofs) // len(self.node_map.inputs)
        return self.element_params[:len(self.element_params) - nodes * len(self.node_map.params)]


@dataclass(frozen=True, eq=False)
class NodeMap:
    """A change of variables applied node by node: ``v_a = y(x_a; c_a)``.

    For elements some of whose nodes are described by other coordinates than their
    displacements (the upper face of a cut, given by a sliding and a gap relative to its
    partner on the lower face). The element energy is written in the node values ``v``
    (for finite elements, the nodal displacements, on which the deformation gradient depends
    linearly); its derivatives in the element dofs follow by the chain rule per node,

        g_x = J^T g_v,   H_xx = J^T H_vv J + sum_i (g_v)_i d2y_i/dx2   (J = dy/dx, block diagonal),

    so only the small map ``y`` (``k_in`` inputs, ``n_out`` outputs) is nonlinear and the
    quadrature keeps its precomputed affine field maps.

    Attributes
    ----------
    inputs
        ``k_in`` symbols of one node's dofs.
    params
        ``k_par`` symbols of one node's constants.
    outputs
        ``n_out`` sympy expressions of ``inputs`` and ``params``: the node's values.
    """

    inputs: tuple[sp.Symbol, ...]
    params: tuple[sp.Symbol, ...]
    outputs: tuple[sp.Expr, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "params", tuple(self.params))
        object.__setattr__(self, "outputs", tuple(sp.sympify(e) for e in self.outputs))
        extra = set().union(*(e.free_symbols for e in self.outputs)) - set(self.inputs) - set(self.params)
        if extra:
            raise ProblemError(f"NodeMap: the outputs depend on symbol(s) {sorted(map(str, extra))} that are "
                               "neither inputs nor params")


def _dag_hash(exprs, memo: dict) -> list[str]:
    """sha256 of each expression's structure, each shared subexpression hashed once.

    ``srepr`` prints a tree: unrolled Newton steps reuse their previous iterate several
    times, so the printed tree grows exponentially with the steps while the DAG does not.
    Stable across processes (no Python ``hash``).
    """
    out = []
    for root in exprs:
        stack = [root]
        while stack:
            e = stack[-1]
            if id(e) in memo:
                stack.pop()
                continue
            todo = [a for a in e.args if id(a) not in memo]
            if todo:
                stack.extend(todo)
                continue
            stack.pop()
            if e.args:
                text = type(e).__name__ + "(" + ",".join(memo[id(a)][1] for a in e.args) + ")"
            else:
                text = sp.srepr(e)
            memo[id(e)] = (e, hashlib.sha256(text.encode()).hexdigest())
        out.append(memo[id(root)][1])
    return out


def _quad_key(group: QuadratureGroup, param: sp.Symbol, gsyms: Sequence[sp.Symbol]) -> str:
    hit = _QUAD_KEYS.get(id(group))
    if hit is not None and hit[0] is group and hit[1] == (str(param), tuple(map(str, gsyms))):
        return hit[2]
    memo: dict = {}
    exprs = [group.density, *group.local_solution, *(e for w, zs in group.points for e in (w, *zs))]
    parts = ["quadrature", ",".join(map(str, group.fields)), ",".join(map(str, group.local)),
             ",".join(map(str, group.dofs)), ",".join(map(str, group.element_params)), str(param),
             ",".join(map(str, gsyms)), str(len(group.points)), *_dag_hash(exprs, memo)]
    if group.node_map is not None:
        nm = group.node_map
        parts += ["node_map", ",".join(map(str, nm.inputs)), ",".join(map(str, nm.params)),
                  ",".join(map(str, group.node_values)), *_dag_hash(nm.outputs, memo)]
    key = hashlib.sha256("|".join(parts).encode()).hexdigest()
    if len(_QUAD_KEYS) > 256:
        _QUAD_KEYS.pop(next(iter(_QUAD_KEYS)))
    _QUAD_KEYS[id(group)] = (group, (str(param), tuple(map(str, gsyms))), key)
    return key


_QUAD_KEYS: dict = {}
#: Compiler flags of the point densities (-O3: 40 % faster than -O2 on the plane-stress density, measured).
_CFLAGS = ("-O3",)
#: Points per call of the mapped point function.
_POINT_CHUNK = 16384


def _compiled(f: ca.Function, key: str) -> ca.Function:
    """``f`` as C code compiled by the system's C compiler (cached on disk by ``key`` under
    ``elements/``), or ``f`` itself: :func:`slitcont.codegen.compiled` with the densities' flags."""
    return codegen.compiled(f, key, folder="elements", flags=_CFLAGS)


#: Where compiled element code is kept (``$SLITCONT_CACHE_DIR`` or ``~/.cache/slitcont``).
codegen_cache_dir = codegen.cache_dir


class _Composites:
    """What a compiled group derives from its composite functions ``(grad, d2)``
    (``self._composites()``), mapped over ``n_el`` elements and cached in ``self.maps``."""

    def eval_d2(self, U, c, p, k, V, W, n_el: int):
        key = ("d2", n_el)
        f = self.maps.get(key)
        if f is None:
            f = self.maps[key] = _Buffered(_map(self._composites()[1], n_el))
        return f(U, c, p, k, V, W)[0]

    def grad_function(self) -> ca.Function:
        return self._composites()[0]


@dataclass
class _QuadFunctions(_Composites):
    """The compiled pieces of a quadrature group (class docstring of :class:`QuadratureGroup`)."""

    m: int
    n_points: int
    n_fields: int
    nonlinear: bool
    affine: bool
    fields: ca.Function       # (U, c, p) -> (w (n_g), z (k n_g), dz/dU (k n_g x m), dz/dp (k n_g))
    point: ca.Function        # (z, k) -> (D, dD/dz, condensed d2D/dz2)
    curvature: ca.Function | None   # (U, c, p, L) -> (d2(L.z)/dU2, d/dp d(L.z)/dU)
    build: object             # () -> (grad, d2) composite SX functions, built on first use
    compile_seconds: float
    maps: dict = field(default_factory=dict)
    _composite: tuple | None = None

    # ------------------------------------------------------------------ pieces
    def _raw_fields(self, U, c, p, n_el):
        f = _mapped_fields(self, "fields", n_el)
        w, z, J, zp = f(U, c, p)
        k, ng, m = self.n_fields, self.n_points, self.m
        # column-major element blocks: z (k ng) as (ng, k) rows; J (k ng, m) column-major
        return (w.reshape(n_el, ng), z.reshape(n_el, ng, k),
                np.ascontiguousarray(J.reshape(n_el, m, ng, k).transpose(0, 2, 3, 1)), zp.reshape(n_el, ng, k))

    def _fields(self, U, c, p, n_el):
        """``(w, z, dz/dU, dz/dp)`` per element and point; affine maps evaluated once per mesh."""
        if not self.affine:
            return self._raw_fields(U, c, p, n_el)
        base = c.base if c.base is not None else c
        key = ("affine", base.__array_interface__["data"][0], c.size, n_el)
        hit = self.maps.get(key)
        if hit is None or hit[0] is not base:
            w, z0, J, zp = self._raw_fields(np.zeros(n_el * self.m), c, 0.0, n_el)
            hit = self.maps[key] = (base, w, z0, J, zp)
        _, w, z0, J, zp = hit
        z = z0 + zp * p + np.einsum("egkm,em->egk", J, np.asarray(U).reshape(n_el, self.m))
        return w, z, J, zp

    def _point(self, z, k_glob, n_pts):
        """The point derivatives at ``n_pts`` points, in chunks of :data:`_POINT_CHUNK` (one map for all sizes)."""
        kf = self.n_fields
        z = np.asarray(z).reshape(n_pts, kf)
        D, dD, A = np.empty(n_pts), np.empty((n_pts, kf)), np.empty((n_pts, kf, kf))
        for a in range(0, n_pts, _POINT_CHUNK):
            b = min(a + _POINT_CHUNK, n_pts)
            size = b - a
            f = self.maps.get(("point", size))
            if f is None:
                f = self.maps[("point", size)] = _Buffered(self.point.map("point_map", "serial", size, [1], []))
            Dc, dDc, Ac = f(z[a:b].ravel(), k_glob)
            D[a:b] = Dc
            dD[a:b] = dDc.reshape(size, kf)
            A[a:b] = Ac.reshape(size, kf, kf)
        return D, dD, A

    # ------------------------------------------------------------------ protocol of the element holders
    def eval_grad(self, U, c, p, k, n_el: int):
        ng, kf, m = self.n_points, self.n_fields, self.m
        w, z, J, _ = self._fields(U, c, p, n_el)
        D, dD, _ = self._point(z, k, n_el * ng)
        D = D.reshape(n_el, ng)
        We = np.sum(w * D, axis=1)
        wdD = (w[:, :, None] * dD.reshape(n_el, ng, kf)).reshape(n_el, 1, ng * kf)
        ge = np.matmul(wdD, J.reshape(n_el, ng * kf, m))
        return We, ge.ravel()

    def eval_all(self, U, c, p, k, n_el: int, explicit_dp: bool = False):
        ng, kf, m = self.n_points, self.n_fields, self.m
        w, z, J, zp = self._fields(U, c, p, n_el)
        D, dD, A = self._point(z, k, n_el * ng)
        D = D.reshape(n_el, ng)
        dD = dD.reshape(n_el, ng, kf)
        A = A.reshape(n_el, ng, kf, kf)
        We = np.sum(w * D, axis=1)
        if explicit_dp:
            dWp = float(np.einsum("eg,egk,egk->", w, dD, zp.reshape(dD.shape)))
        Jf = J.reshape(n_el, ng * kf, m)                        # batched matrix products (BLAS-free, fast)
        wdD = (w[:, :, None] * dD).reshape(n_el, 1, ng * kf)
        ge = np.matmul(wdD, Jf)[:, 0]
        AJ = np.matmul(A * w[:, :, None, None], J).reshape(n_el, ng * kf, m)   # (e, g k, m)
        He = np.matmul(Jf.transpose(0, 2, 1), AJ)
        gpe = np.matmul(zp.reshape(n_el, 1, ng * kf), AJ)[:, 0]
        if self.nonlinear:
            L = (w[:, :, None] * dD).ravel()
            Hc, Hcp = _mapped_curv(self, n_el)(U, c, p, L)
            He = He + Hc.reshape(n_el, m, m)
            gpe = gpe + Hcp.reshape(n_el, m)
        if explicit_dp:
            return We, ge.ravel(), He.ravel(), gpe.ravel(), dWp
        return We, ge.ravel(), He.ravel(), gpe.ravel()

    def eval_dp(self, U, c, p, k, n_el: int) -> float:
        w, z, _, zp = self._fields(U, c, p, n_el)
        _, dD, _ = self._point(z, k, n_el * self.n_points)
        return float(np.einsum("eg,egk,egk->", w, dD.reshape(zp.shape), zp))

    def _composites(self):
        if self._composite is None:
            self._composite = self.build()
        return self._composite


@dataclass
class _MappedQuadFunctions(_Composites):
    """A quadrature group behind a node map (:class:`NodeMap`): the inner quadrature evaluated on
    the node values, its derivatives carried to the element dofs by the chain rule per node."""

    m: int
    inner: _QuadFunctions
    node: ca.Function         # (x, c) -> (y, dy/dx, d2y/dx2 stacked per output)
    value: ca.Function        # (x, c) -> y
    nodes: int
    k_in: int
    k_par: int
    n_out: int
    n_point_params: int
    compile_seconds: float
    maps: dict = field(default_factory=dict)
    _composite: tuple | None = None

    def _split(self, c, n_el: int):
        """``(point parameters, node parameters)``, contiguous, kept per element-value array."""
        base = c.base if c.base is not None else c
        key = ("split", base.__array_interface__["data"][0], c.size, n_el)
        hit = self.maps.get(key)
        if hit is None or hit[0] is not base:
            c2 = np.asarray(c).reshape(n_el, -1)
            hit = self.maps[key] = (base, np.ascontiguousarray(c2[:, :self.n_point_params]).ravel(),
                                    np.ascontiguousarray(c2[:, self.n_point_params:]).ravel())
        return hit[1], hit[2]

    def _map(self, which: str, n_nodes: int) -> _Buffered:
        key = (which, n_nodes)
        f = self.maps.get(key)
        if f is None:
            f = self.maps[key] = _Buffered(getattr(self, which).map(f"{which}_map", "serial", n_nodes, [], []))
        return f

    def _nodes(self, U, cn, n_el: int, curvature: bool = True):
        """Node values ``(n_el, nodes, n_out)``, Jacobians ``(.., n_out, k_in)``, curvatures ``(.., n_out, k_in, k_in)``."""
        N, ki, no = n_el * self.nodes, self.k_in, self.n_out
        if not curvature:
            (y,) = self._map("value", N)(U, cn)
            return y.reshape(n_el, self.nodes, no), None, None
        y, J, K = self._map("node", N)(U, cn)
        J = J.reshape(N, ki, no).transpose(0, 2, 1)                 # column-major blocks
        K = K.reshape(N, ki, no, ki).transpose(0, 2, 3, 1)
        return (y.reshape(n_el, self.nodes, no), J.reshape(n_el, self.nodes, no, ki),
                K.reshape(n_el, self.nodes, no, ki, ki))

    def eval_grad(self, U, c, p, k, n_el: int):
        ci, cn = self._split(c, n_el)
        V, J, _ = self._nodes(U, cn, n_el)
        We, gv = self.inner.eval_grad(V.ravel(), ci, p, k, n_el)
        gu = np.einsum("eai,eaix->eax", gv.reshape(V.shape), J)
        return We, gu.ravel()

    def eval_all(self, U, c, p, k, n_el: int, explicit_dp: bool = False):
        ci, cn = self._split(c, n_el)
        V, J, K = self._nodes(U, cn, n_el)
        a, no = self.nodes, self.n_out
        We, gv, Hv, gpv, *dWp = self.inner.eval_all(V.ravel(), ci, p, k, n_el, explicit_dp)
        gv = gv.reshape(n_el, a, no)
        Hv = Hv.reshape(n_el, a, no, a, no)
        HJ = np.einsum("eaibj,ebjz->eaibz", Hv, J, optimize=True)
        Hu = np.einsum("eaiy,eaibz->eaybz", J, HJ, optimize=True)
        curv = np.einsum("eai,eaiyz->eayz", gv, K)
        idx = np.arange(a)
        Hu[:, idx, :, idx, :] += curv.transpose(1, 0, 2, 3)
        gu = np.einsum("eai,eaix->eax", gv, J)
        gpu = np.einsum("eai,eaix->eax", gpv.reshape(n_el, a, no), J)
        return (We, gu.ravel(), Hu.ravel(), gpu.ravel(), *dWp)

    def eval_dp(self, U, c, p, k, n_el: int) -> float:
        ci, cn = self._split(c, n_el)
        V, _, _ = self._nodes(U, cn, n_el, curvature=False)
        return self.inner.eval_dp(V.ravel(), ci, p, k, n_el)

    def _composites(self):
        """The element energy as one SX expression of the element dofs (third derivatives, IPOPT)."""
        if self._composite is None:
            inner_grad = self.inner.grad_function()
            m, nc = self.m, inner_grad.size1_in(1) + self.nodes * self.k_par
            nk = inner_grad.size1_in(3)
            Ue, ce, pe, ke = ca.SX.sym("U", m), ca.SX.sym("c", nc), ca.SX.sym("p"), ca.SX.sym("k", nk)
            npp = self.n_point_params
            V = ca.vertcat(*[self.value(Ue[a * self.k_in:(a + 1) * self.k_in],
                                        ce[npp + a * self.k_par:npp + (a + 1) * self.k_par])
                             for a in range(self.nodes)])
            We = inner_grad(V, ce[:npp], pe, ke)[0]
            ge = ca.gradient(We, Ue)
            He = ca.jacobian(ge, Ue)
            gpe = ca.jacobian(ge, pe)
            x = ca.vertcat(Ue, pe)
            v, wv = ca.SX.sym("v", m + 1), ca.SX.sym("w", m + 1)
            d2 = ca.densify(ca.jtimes(ca.mtimes(ca.horzcat(He, gpe), v), x, wv))
            fg = ca.Function("mapped_grad", [Ue, ce, pe, ke], [ca.densify(We), ca.densify(ge)])
            f2 = ca.Function("mapped_d2", [Ue, ce, pe, ke, v, wv], [d2])
            self._composite = (fg, f2)
        return self._composite


def _mapped_fields(fun: _QuadFunctions, which: str, n_el: int) -> _Buffered:
    key = (which, n_el)
    f = fun.maps.get(key)
    if f is None:
        f = fun.maps[key] = _Buffered(fun.fields.map("fields_map", "serial", n_el, [2], []))
    return f


def _mapped_curv(fun: _QuadFunctions, n_el: int) -> _Buffered:
    key = ("curv", n_el)
    f = fun.maps.get(key)
    if f is None:
        f = fun.maps[key] = _Buffered(fun.curvature.map("curv_map", "serial", n_el, [2], []))
    return f


def _compile_quadrature(group: QuadratureGroup, param: sp.Symbol, gsyms: Sequence[sp.Symbol], key: str):
    """The compiled pieces of a quadrature group (with a node map: :class:`_MappedQuadFunctions`)."""
    if group.node_map is None:
        return _compile_points(group, group.dofs, group.element_params, param, gsyms, key)
    t0 = time.perf_counter()
    inner = _compile_points(group, group.node_values, group.point_params, param, gsyms, key)
    nm = group.node_map
    k_in, k_par, n_out = len(nm.inputs), len(nm.params), len(nm.outputs)
    x, cn = ca.SX.sym("x", k_in), ca.SX.sym("c", k_par)
    tab = {s: x[i] for i, s in enumerate(nm.inputs)}
    tab.update({s: cn[i] for i, s in enumerate(nm.params)})
    y = ca.vertcat(*[to_casadi(e, tab) for e in nm.outputs])
    J = ca.jacobian(y, x)
    K = ca.vertcat(*[ca.hessian(y[i], x)[0] for i in range(n_out)])
    f_node = ca.Function("node_map", [x, cn], [ca.densify(y), ca.densify(J), ca.densify(K)])
    f_value = ca.Function("node_value", [x, cn], [ca.densify(y)])
    inner.compile_seconds += time.perf_counter() - t0
    return _MappedQuadFunctions(m=len(group.dofs), inner=inner, node=f_node, value=f_value,
                                nodes=len(group.dofs) // k_in, k_in=k_in, k_par=k_par, n_out=n_out,
                                n_point_params=len(group.point_params), compile_seconds=inner.compile_seconds)


def _compile_points(group: QuadratureGroup, dofs, element_params, param: sp.Symbol, gsyms: Sequence[sp.Symbol],
                    key: str) -> _QuadFunctions:
    t0 = time.perf_counter()
    m, nc, nk = len(dofs), len(element_params), len(gsyms)
    kf, ng, nl = len(group.fields), len(group.points), len(group.local)
    U, c, p, k = ca.SX.sym("U", m), ca.SX.sym("c", nc), ca.SX.sym("p"), ca.SX.sym("k", nk)
    table = {s: U[i] for i, s in enumerate(dofs)}
    table.update({s: c[i] for i, s in enumerate(element_params)})
    table[param] = p
    known = set(table) | set(gsyms)
    for w, zs in group.points:
        extra = set().union(*(e.free_symbols for e in (w, *zs))) - known
        if extra:
            raise ProblemError(f"QuadratureGroup {group.name!r}: a point depends on symbol(s) "
                               f"{sorted(map(str, extra))} that are neither its dofs, its element_params, "
                               f"the parameter {param} nor global parameters")
    table.update({s: k[i] for i, s in enumerate(gsyms)})
    ws = ca.vertcat(*[to_casadi(w, table) for w, _ in group.points])
    zs = ca.vertcat(*[to_casadi(z, table) for _, zz in group.points for z in zz])
    J = ca.jacobian(zs, U)
    zp = ca.jacobian(zs, p)
    nonlinear = bool(ca.depends_on(J, U))
    affine = not nonlinear and not ca.depends_on(ca.vertcat(ca.vec(J), zp), ca.vertcat(U, p))
    f_fields = ca.Function("fields", [U, c, p], [ca.densify(ws), ca.densify(zs), ca.densify(J), ca.densify(zp)])
    # the point density, condensed over its local unknowns
    z, kk, lsym = ca.SX.sym("z", kf), ca.SX.sym("k", nk), ca.SX.sym("l", nl)
    ptab = {s: z[i] for i, s in enumerate(group.fields)}
    ptab.update({s: kk[i] for i, s in enumerate(gsyms)})
    extra = group.density.free_symbols - set(ptab) - set(group.local)
    if extra:
        raise ProblemError(f"QuadratureGroup {group.name!r}: the density depends on symbol(s) "
                           f"{sorted(map(str, extra))} that are neither fields, local unknowns nor global "
                           "parameters")
    if nl:
        lstar = ca.vertcat(*[to_casadi(e, ptab) for e in group.local_solution])
        ptab.update({s: lsym[i] for i, s in enumerate(group.local)})
        Dzl = to_casadi(group.density, ptab)
        x = ca.vertcat(z, lsym)
        Hx, gx = ca.hessian(Dzl, x)
        Azz, Azl, All = Hx[:kf, :kf], Hx[:kf, kf:], Hx[kf:, kf:]
        A = Azz - ca.mtimes(Azl, ca.solve(All, Azl.T))
        outs = [Dzl, gx[:kf], A]
        outs = ca.substitute(outs, [lsym], [lstar])
        Dfull = ca.substitute(Dzl, lsym, lstar)
    else:
        Dfull = to_casadi(group.density, ptab)
        A, g = ca.hessian(Dfull, z)
        outs = [Dfull, g, A]
    f_point = ca.Function("point", [z, kk], [ca.densify(o) for o in outs])
    f_curv = None
    if nonlinear:
        L = ca.SX.sym("L", kf * ng)
        Hc, gc = ca.hessian(ca.dot(L, zs), U)
        f_curv = ca.Function("curv", [U, c, p, L], [ca.densify(Hc), ca.densify(ca.jacobian(gc, p))])
    # only the point density is compiled to C: it runs at every quadrature point of every element
    # and compiles in about a second; an affine field map is evaluated once per mesh, and a
    # nonlinear one (a few elements along a cut) is cheap in the VM but slow to compile
    f_point = _compiled(f_point, key)
    dens = ca.Function("density", [z, kk], [Dfull])

    def build():
        """The element energy as one SX expression (energy function, third derivatives)."""
        Ue, ce, pe, ke = ca.SX.sym("U", m), ca.SX.sym("c", nc), ca.SX.sym("p"), ca.SX.sym("k", nk)
        tab = {s: Ue[i] for i, s in enumerate(dofs)}
        tab.update({s: ce[i] for i, s in enumerate(element_params)})
        tab[param] = pe
        tab.update({s: ke[i] for i, s in enumerate(gsyms)})
        We = 0
        for w, zz in group.points:
            We = We + to_casadi(w, tab) * dens(ca.vertcat(*[to_casadi(e, tab) for e in zz]), ke)
        ge = ca.gradient(We, Ue)
        He = ca.jacobian(ge, Ue)
        gpe = ca.jacobian(ge, pe)
        x = ca.vertcat(Ue, pe)
        v, wv = ca.SX.sym("v", m + 1), ca.SX.sym("w", m + 1)
        d2 = ca.densify(ca.jtimes(ca.mtimes(ca.horzcat(He, gpe), v), x, wv))
        fg = ca.Function(f"{group.name}_grad", [Ue, ce, pe, ke], [ca.densify(We), ca.densify(ge)])
        f2 = ca.Function(f"{group.name}_d2", [Ue, ce, pe, ke, v, wv], [d2])
        return fg, f2

    return _QuadFunctions(m=m, n_points=ng, n_fields=kf, nonlinear=nonlinear, affine=affine, fields=f_fields, point=f_point,
                          curvature=f_curv, build=build, compile_seconds=time.perf_counter() - t0)


# ----------------------------------------------------------------------------- index sets
@dataclass
class _GroupIndex:
    """Where one group's element entries go in the global vectors and the CSC Hessian."""

    conn: np.ndarray          # (n_el, m) with -1 -> n (a zero slot of the extended vector)
    g_take: np.ndarray        # flat indices into (n_el * m) of entries on free dofs
    g_rows: np.ndarray        # their global rows
    h_take: np.ndarray        # flat indices into the mapped Hessian's nonzeros (n_el * m * m)
    h_pos: np.ndarray         # their positions in the global CSC data
    has_slope: bool           # some prescribed dof moves with p


@dataclass
class _Assembly:
    n: int
    rows: np.ndarray
    colptr: np.ndarray
    nnz: int
    groups: list[_GroupIndex]
    build_seconds: float


def _index_key(groups: Sequence[ElementGroup], n: int) -> str:
    h = hashlib.sha256(str(n).encode())
    for g in groups:
        h.update(g.name.encode())
        h.update(g.connectivity.tobytes())
        h.update(np.ascontiguousarray(g.prescribed[..., 1] != 0).tobytes())
    return h.hexdigest()


def _sorted_unique(a: np.ndarray) -> np.ndarray:
    """``np.unique`` of integers by sorting (numpy's hash-based unique is much slower on 1e6 keys)."""
    a = np.sort(a, kind="stable")
    if a.size == 0:
        return a
    return a[np.r_[True, a[1:] != a[:-1]]]


def _build_index(groups: Sequence[ElementGroup], n: int) -> _Assembly:
    t0 = time.perf_counter()
    keys, per = [], []
    for g in groups:
        conn = g.connectivity
        n_el, m = conn.shape
        free = conn >= 0
        e_idx, i_idx = np.nonzero(free)
        g_take = e_idx * m + i_idx
        g_rows = conn[e_idx, i_idx]
        # Hessian entries (e, i, j) with both dofs free; flat index in the mapped output is
        # e*m*m + j*m + i (column-major blocks of m columns per element)
        pair = free[:, :, None] & free[:, None, :]
        e2, i2, j2 = np.nonzero(pair)
        h_take = e2 * m * m + j2 * m + i2
        r, cidx = conn[e2, i2], conn[e2, j2]
        lin = cidx * n + r
        keys.append(lin)
        per.append((conn, g_take, g_rows, h_take, lin, bool(np.any(g.prescribed[..., 1] != 0))))
    # every diagonal entry is in the pattern (the engine factors and shifts the Hessian)
    allk = _sorted_unique(np.concatenate([*keys, np.arange(n, dtype=np.int64) * (n + 1)]))
    cols = allk // n
    rows = allk % n
    colptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=n))]).astype(np.int64)
    out = []
    for conn, g_take, g_rows, h_take, lin, slope in per:
        pos = np.searchsorted(allk, lin)
        ext = np.where(conn >= 0, conn, n)
        out.append(_GroupIndex(conn=ext, g_take=g_take, g_rows=g_rows, h_take=h_take, h_pos=pos,
                               has_slope=slope))
    return _Assembly(n=n, rows=rows.astype(np.int64), colptr=colptr, nnz=len(allk), groups=out,
                     build_seconds=time.perf_counter() - t0)


# ----------------------------------------------------------------------------- the problem
class AssembledProblem:
    """A gradient system whose energy is a sum of element energies (module docstring).

    Build with :meth:`from_elements`. Implements :class:`slitcont.interface.Problem`
    (without derivatives in the fixed parameters: ``supports_parametric`` is False).
    """

    is_gradient = True
    stability = "energy"
    supports_parametric = False
    #: :func:`slitcont.relax.relax` minimises with its projected Newton descent on the compiled gradient
    #: and sparse Hessian: IPOPT on :meth:`energy_function` (the element maps as one MX expression,
    #: differentiated twice by CasADi) took 60-70 s per relaxation on the continuum at density 4.
    relaxation_method = "newton"
    test_names: tuple[str, ...] = ()

    @classmethod
    def from_elements(cls, groups: Sequence[ElementGroup], n: int, param: sp.Symbol, *,
                      params: Mapping[sp.Symbol, float] | None = None,
                      coord_names: Sequence[str] | None = None, unilateral: Sequence[int] = (),
                      unilateral_groups: Sequence[int] | None = None,
                      outputs: Mapping[str, sp.Expr] | None = None,
                      output_coords: Mapping[sp.Symbol, int] | None = None,
                      bounds: Mapping | None = None, coordinate_scale=None, residual_scale=None,
                      structure_key=None, dE_dp_aliases: Sequence[str] = ()) -> "AssembledProblem":
        """Assemble a problem from element groups.

        Parameters
        ----------
        groups
            The :class:`ElementGroup` s; their connectivities index ``0..n-1``.
        n
            Number of global coordinates.
        param
            The continuation parameter's symbol (it may appear in element energies).
        params
            Global fixed parameters (symbol -> value), shared by all elements.
        coord_names
            Names of the coordinates (default ``q0, q1, ...``).
        unilateral, unilateral_groups
            Indices of the coordinates constrained to ``>= 0`` and, per unilateral
            coordinate, its group (physical slit).
        outputs, output_coords
            Named observables: sympy expressions in a few symbols, each mapped to a
            global coordinate index by ``output_coords`` (they may also use ``param``
            and the global parameters). The output ``"dE_dp"`` (the generalised force
            conjugate to ``p``, e.g. the end force of a compressed beam) is always added.
        bounds
            Physical ranges: coordinate index -> (lo, hi), output name -> (lo, hi).
        coordinate_scale, residual_scale
            Typical magnitudes (a number or one per coordinate).
        structure_key
            Optional extra key (the model's), combined with the element and index hashes.
        dE_dp_aliases
            Further output names recorded with the value of ``dE_dp`` (e.g. ``"axial_force"``
            for a beam whose parameter is its end shortening).
        """
        t0 = time.perf_counter()
        groups = list(groups)
        if not groups:
            raise ProblemError("from_elements needs at least one ElementGroup")
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise ProblemError(f"n = {n!r} is invalid: allowed an integer >= 1")
        n = int(n)
        for g in groups:
            if not isinstance(g, ElementGroup):
                raise ProblemError(f"groups must hold ElementGroup objects, got {type(g).__name__}")
            if g.connectivity.max() >= n or g.connectivity.min() < -1:
                raise ProblemError(f"ElementGroup {g.name!r}: connectivity entries must lie in -1..{n - 1}, "
                                   f"got {g.connectivity.min()}..{g.connectivity.max()}")
        if not isinstance(param, sp.Symbol):
            raise ProblemError(f"param must be a sympy Symbol, got {param!r}")
        params = dict(params or {})
        gsyms = list(params)
        values = []
        for s in gsyms:
            if not isinstance(s, sp.Symbol):
                raise ProblemError(f"each key of params must be a sympy Symbol, got {s!r}")
            values.append(cls.check_param(params[s], f"params[{s}]"))
        used = np.zeros(n, dtype=bool)
        for g in groups:
            c = g.connectivity[g.connectivity >= 0]
            used[c] = True
        if not used.all():
            missing = np.flatnonzero(~used)[:8].tolist()
            raise ProblemError(f"coordinate(s) {missing} appear in no element: the energy does not depend "
                               "on them (the Hessian would be singular)")
        self = object.__new__(cls)
        self.n = n
        self.coord_names = tuple(coord_names) if coord_names is not None else tuple(f"q{i}" for i in range(n))
        if len(self.coord_names) != n:
            raise ProblemError(f"coord_names has {len(self.coord_names)} names for {n} coordinates")
        self.param_name = str(param)
        self.param_names = tuple(str(s) for s in gsyms)
        self._k = np.asarray(values, dtype=float)
        self.groups = groups
        self._prescribes = tuple(bool(np.any(g.prescribed)) for g in groups)
        # compiled element functions (cached by the element energy)
        self._funs = []
        for g in groups:
            quad = isinstance(g, QuadratureGroup)
            key = _quad_key(g, param, gsyms) if quad else _element_key(g, param, gsyms)
            f = _ELEMENTS.get(key)
            if f is None:
                _STATS["misses"] += 1
                f = _ELEMENTS[key] = (_compile_quadrature(g, param, gsyms, key) if quad
                                      else _compile_element(g, param, gsyms, key))
                log.info("compiled element %r (%d dofs) in %.3f s", g.name, f.m, f.compile_seconds)
            else:
                _STATS["hits"] += 1
            self._funs.append(f)
        ikey = _index_key(groups, n)
        asm = _ASSEMBLIES.get(ikey)
        if asm is None:
            asm = _ASSEMBLIES[ikey] = _build_index(groups, n)
        self._asm = asm
        self.hess_rows, self.hess_colptr = asm.rows, asm.colptr
        uni = sorted(int(i) for i in unilateral)
        if any(not 0 <= i < n for i in uni) or len(set(uni)) != len(uni):
            raise ProblemError(f"unilateral = {list(unilateral)} is invalid: allowed distinct indices 0..{n - 1}")
        self.unilateral = tuple(uni)
        if unilateral_groups is None:
            self.unilateral_groups = tuple(range(len(uni)))
        else:
            ug = tuple(int(v) for v in unilateral_groups)
            if len(ug) != len(uni) or any(v < 0 for v in ug):
                raise ProblemError(f"unilateral_groups = {unilateral_groups!r} is invalid: allowed "
                                   f"{len(uni)} group indices >= 0")
            self.unilateral_groups = ug
        # outputs: a small sympy-compiled function of the coordinates they use
        outputs = {k: sp.sympify(v) for k, v in (outputs or {}).items()}
        if "dE_dp" in outputs:
            raise ProblemError("output name 'dE_dp' is reserved (the generalised force, always recorded)")
        output_coords = dict(output_coords or {})
        osyms = list(output_coords)
        for s, i in output_coords.items():
            if not isinstance(s, sp.Symbol) or not 0 <= int(i) < n:
                raise ProblemError(f"output_coords[{s}] = {i!r} is invalid: allowed a coordinate index 0..{n - 1}")
        self._out_idx = np.array([int(output_coords[s]) for s in osyms], dtype=np.int64)
        qo, p_, k_ = ca.SX.sym("qo", len(osyms)), ca.SX.sym("p"), ca.SX.sym("k", len(gsyms))
        table = {s: qo[i] for i, s in enumerate(osyms)}
        table[param] = p_
        table.update({s: k_[i] for i, s in enumerate(gsyms)})
        for name, ex in outputs.items():
            extra = ex.free_symbols - set(table)
            if extra:
                raise ProblemError(f"output {name!r} depends on symbol(s) {sorted(map(str, extra))} that are "
                                   "not in output_coords, the parameter or the global parameters")
        ys = [to_casadi(ex, table) for ex in outputs.values()]
        self._fast_outputs = _Buffered(ca.Function("outputs", [qo, p_, k_],
                                                   [ca.densify(ca.vertcat(*ys)) if ys else ca.SX(0, 1)]))
        aliases = tuple(str(a) for a in dE_dp_aliases)
        clash = [a for a in aliases if a in outputs or a == "dE_dp" or aliases.count(a) > 1]
        if clash:
            raise ProblemError(f"dE_dp_aliases {clash} clash with other output names: allowed new, distinct names")
        self._n_aliases = len(aliases)
        self.output_names = tuple(outputs) + ("dE_dp",) + aliases
        self.bounds, self.output_bounds = {}, {}
        for s, rng in (bounds or {}).items():
            try:
                lo, hi = (float(v) for v in rng)
            except (TypeError, ValueError):
                raise ProblemError(f"bounds[{s!r}] = {rng!r} is invalid: allowed a pair (lo, hi)") from None
            if not lo < hi:
                raise ProblemError(f"bounds[{s!r}] = ({lo}, {hi}) is invalid: allowed lo < hi")
            if isinstance(s, str):
                if s not in self.output_names:
                    raise ProblemError(f"bounds names {s!r}, which is not an output "
                                       f"({', '.join(self.output_names)})")
                self.output_bounds[self.output_names.index(s)] = (lo, hi)
            else:
                if not 0 <= int(s) < n:
                    raise ProblemError(f"bounds key {s!r} is not a coordinate index 0..{n - 1}")
                self.bounds[int(s)] = (lo, hi)
        self.coordinate_scale = _check_scale(coordinate_scale, n, "coordinate_scale")
        self.residual_scale = _check_scale(residual_scale, n, "residual_scale")
        text = "|".join([ikey, *((_quad_key(g, param, gsyms) if isinstance(g, QuadratureGroup) else
                                 _element_key(g, param, gsyms)) for g in groups), ",".join(map(str, uni)),
                         ",".join(_expression_hash(v) for v in outputs.values()), repr(structure_key)])
        self.key = hashlib.sha256(text.encode()).hexdigest()
        self.setup_seconds = time.perf_counter() - t0
        return self

    # ----------------------------------------------------------------- parameters and checks
    @property
    def params(self) -> dict[str, float]:
        return dict(zip(self.param_names, self._k.tolist()))

    @property
    def param_values(self) -> np.ndarray:
        return self._k.copy()

    def with_params(self, **values: float) -> "AssembledProblem":
        """The same problem with some global parameters changed (no recompilation)."""
        k = self._k.copy()
        for name, v in values.items():
            if name not in self.param_names:
                raise ProblemError(f"unknown parameter {name!r}; known: {', '.join(self.param_names) or 'none'}")
            k[self.param_names.index(name)] = self.check_param(v, f"parameter {name}")
        clone = object.__new__(type(self))
        clone.__dict__.update(self.__dict__)
        clone._memo = None   # its values are of other parameters
        clone._k = k
        return clone

    def with_element_values(self, group: str, values) -> "AssembledProblem":
        """The same problem with one group's per-element constants replaced (no recompilation)."""
        names = [g.name for g in self.groups]
        if group not in names:
            raise ProblemError(f"unknown element group {group!r}; groups: {', '.join(names)}")
        j = names.index(group)
        g = self.groups[j]
        new = replace(g, element_values=values)
        clone = object.__new__(type(self))
        clone.__dict__.update(self.__dict__)
        clone._memo = None   # its values are of other parameters
        clone.groups = list(self.groups)
        clone.groups[j] = new
        return clone

    def check_state(self, q, name: str = "u0") -> np.ndarray:
        try:
            a = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise ProblemError(f"{name} must be an array of {self.n} numbers, got {type(q).__name__}") from None
        if a.shape != (self.n,):
            raise ProblemError(f"{name} has shape {a.shape}; expected ({self.n},)")
        if not np.all(np.isfinite(a)):
            raise ProblemError(f"{name} has non-finite entries at {np.flatnonzero(~np.isfinite(a))[:8].tolist()}")
        return a

    @staticmethod
    def check_param(p, name: str = "p0") -> float:
        try:
            v = float(p)
        except (TypeError, ValueError):
            raise ProblemError(f"{name} must be a number, got {p!r}") from None
        if not math.isfinite(v):
            raise ProblemError(f"{name} = {v} is not finite")
        return v

    # ----------------------------------------------------------------- evaluation
    def _element_inputs(self, j: int, q, p):
        g, idx = self.groups[j], self._asm.groups[j]
        qe = np.append(np.asarray(q, dtype=float), 0.0)
        U = qe[idx.conn]
        if self._prescribes[j]:
            U += g.prescribed[..., 0] + p * g.prescribed[..., 1]
        return U.ravel(), g.element_values.ravel(), p, self._k

    def linearization(self, q, p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(F, Hessian nonzeros in CSC order, dF/dp)``: one mapped call per group.

        The same element evaluations give the energy, ``F`` and the parts of ``dE/dp``; they are
        kept for the last few ``(q, p)`` (:meth:`_recall`), so that recording a converged point
        (its energy and outputs, at the state of the corrector's last linearisation) evaluates
        no element again.
        """
        n = self.n
        F = np.zeros(n)
        Fp = np.zeros(n)
        H = np.zeros(self._asm.nnz)
        W, dEp = 0.0, []
        for j, (g, idx, fun) in enumerate(zip(self.groups, self._asm.groups, self._funs)):
            n_el, m = g.connectivity.shape
            We, ge, He, gpe, dWp = fun.eval_all(*self._element_inputs(j, q, p), n_el, explicit_dp=True)
            W += float(np.sum(We))
            F += np.bincount(idx.g_rows, weights=ge[idx.g_take], minlength=n)
            H += np.bincount(idx.h_pos, weights=He[idx.h_take], minlength=self._asm.nnz)
            slope = g.prescribed[..., 1]
            dEp.append((float(np.sum(ge.reshape(n_el, m) * slope)) if np.any(slope) else 0.0, dWp))
            if idx.has_slope:
                gpe = gpe + np.einsum("eji,ej->ei", He.reshape(n_el, m, m), slope).ravel()
            Fp += np.bincount(idx.g_rows, weights=gpe[idx.g_take], minlength=n)
        self._remember(q, p, W, F, tuple(dEp))
        return F, H, Fp

    #: How many linearisations :meth:`_recall` keeps.
    MEMO_SIZE = 8

    def _remember(self, q, p, W: float, F: np.ndarray, dEp: tuple) -> None:
        memo = self.__dict__.get("_memo")
        if memo is None:
            memo = self._memo = collections.deque(maxlen=self.MEMO_SIZE)
        memo.append((np.array(q, dtype=float), float(p), W, F.copy(), dEp))

    def _recall(self, q, p):
        """``(energy, F, dE/dp parts)`` of an earlier linearisation at exactly ``(q, p)``, or None."""
        memo = self.__dict__.get("_memo")
        if not memo:
            return None
        q = np.asarray(q, dtype=float)
        p = float(p)
        for entry in reversed(tuple(memo)):
            if entry[1] == p and entry[0].shape == q.shape and np.array_equal(entry[0], q):
                return entry[2:]
        return None

    def energy(self, q, p) -> float:
        hit = self._recall(q, p)
        if hit is not None:
            return hit[0]
        total = 0.0
        for j, (g, fun) in enumerate(zip(self.groups, self._funs)):
            W, _ = fun.eval_grad(*self._element_inputs(j, q, p), g.n_elements)
            total += float(np.sum(W))
        return total

    def residual(self, q, p) -> np.ndarray:
        hit = self._recall(q, p)
        if hit is not None:
            return hit[1].copy()
        F = np.zeros(self.n)
        for j, (g, idx, fun) in enumerate(zip(self.groups, self._asm.groups, self._funs)):
            _, ge = fun.eval_grad(*self._element_inputs(j, q, p), g.n_elements)
            F += np.bincount(idx.g_rows, weights=ge[idx.g_take], minlength=self.n)
        return F

    def hessian_values(self, q, p) -> np.ndarray:
        return self.linearization(q, p)[1]

    def hessian(self, q, p) -> sps.csc_matrix:
        return sps.csc_matrix((self.hessian_values(q, p), self.hess_rows, self.hess_colptr),
                              shape=(self.n, self.n))

    def dresidual_dp(self, q, p) -> np.ndarray:
        return self.linearization(q, p)[2]

    def dE_dp(self, q, p) -> float:
        """The total derivative ``dE/dp`` at fixed ``q`` (prescribed dofs moving with ``p`` included)."""
        hit = self._recall(q, p)
        total = 0.0
        for j, (g, fun) in enumerate(zip(self.groups, self._funs)):
            n_el, m = g.connectivity.shape
            if hit is not None:      # the prescribed dofs' part from the remembered gradient
                from_slope, explicit = hit[2][j]
                if explicit is None:
                    explicit = fun.eval_dp(*self._element_inputs(j, q, p), n_el)
                total += from_slope + explicit
                continue
            args = self._element_inputs(j, q, p)
            slope = g.prescribed[..., 1]
            if not np.any(slope):          # only the explicit dependence (one evaluation, no gradient)
                total += fun.eval_dp(*args, n_el)
                continue
            _, ge = fun.eval_grad(*args, n_el)
            total += float(np.sum(ge.reshape(n_el, m) * slope))
            total += fun.eval_dp(*args, n_el)
        return total

    def outputs(self, q, p) -> dict[str, float]:
        return dict(zip(self.output_names, self.output_vector(q, p).tolist()))

    def output_vector(self, q, p) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        y = self._fast_outputs(q[self._out_idx], p, self._k)[0]
        return np.append(y, [self.dE_dp(q, p)] * (1 + getattr(self, "_n_aliases", 0)))

    def second_derivative(self, q, p, v, w) -> np.ndarray:
        """``D^2 F(q, p)[v, w]`` (``v, w`` of length ``n + 1``), assembled from the elements."""
        v = np.asarray(v, dtype=float)
        w = np.asarray(w, dtype=float)
        out = np.zeros(self.n)
        for j, (g, idx, fun) in enumerate(zip(self.groups, self._asm.groups, self._funs)):
            n_el, m = g.connectivity.shape
            U, c, p_, k = self._element_inputs(j, q, p)
            slope = g.prescribed[..., 1]
            ve = np.append(v[:-1], 0.0)[idx.conn] + v[-1] * slope
            we = np.append(w[:-1], 0.0)[idx.conn] + w[-1] * slope
            V = np.concatenate([ve, np.full((n_el, 1), v[-1])], axis=1).ravel()
            Wd = np.concatenate([we, np.full((n_el, 1), w[-1])], axis=1).ravel()
            d2 = fun.eval_d2(U, c, p_, k, V, Wd, n_el)
            out += np.bincount(idx.g_rows, weights=d2[idx.g_take], minlength=self.n)
        return out

    def test_values(self, q, p) -> np.ndarray:
        return np.zeros(0)

    def parametric(self):
        raise ProblemError("an assembled problem has no derivatives in its fixed parameters "
                           "(supports_parametric is False): two-parameter continuation needs a problem "
                           "from EnergyProblem.from_sympy")

    @property
    def functions(self) -> dict[str, ca.Function]:
        """``{"energy": energy_function()}``, the one compiled function an assembled problem has in
        the form of :attr:`slitcont.problem.EnergyProblem.functions` (for callers that read it there)."""
        return {"energy": self.energy_function()}

    def energy_function(self) -> ca.Function:
        """The energy ``E(q, p, k)`` as a CasADi MX function (element maps inside; for IPOPT)."""
        f = getattr(self, "_energy_fn", None)
        if f is not None:
            return f
        q, p, k = ca.MX.sym("q", self.n), ca.MX.sym("p"), ca.MX.sym("k", len(self.param_names))
        qe = ca.vertcat(q, ca.MX(1, 1))
        total = 0
        for g, idx, fun in zip(self.groups, self._asm.groups, self._funs):
            n_el, m = g.connectivity.shape
            flat = idx.conn.ravel()  # element-major
            Uall = ca.reshape(qe[flat.tolist()], m, n_el)
            Uall = Uall + ca.DM(g.prescribed[..., 0].T) + p * ca.DM(g.prescribed[..., 1].T)
            Wm = _map(fun.grad_function(), n_el)(Uall, ca.DM(g.element_values.T), p, k)[0]
            total = total + ca.sum2(Wm)
        self._energy_fn = ca.Function("energy", [q, p, k], [total])
        return self._energy_fn

    def __repr__(self) -> str:
        return (f"AssembledProblem(n={self.n}, groups={[(g.name, g.n_elements) for g in self.groups]}, "
                f"param={self.param_name!r})")
