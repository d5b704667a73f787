"""Problems: a symbolic energy compiled once to CasADi functions.

An :class:`EnergyProblem` holds the compiled functions of an energy
``E(q; p, k)`` -- coordinates ``q`` (n), continuation parameter ``p``, fixed
parameters ``k`` -- and the current values of ``k``. It provides the residual
``F = dE/dq``, its Jacobian (the sparse, symmetric Hessian ``d2E/dq2``), the
parameter derivative ``dF/dp``, named outputs and the second derivative of
``F`` needed for branch switching. Compiled functions are cached by the
structure of the energy, so a new parameter value never recompiles.
"""

from __future__ import annotations

import hashlib
import logging
import math
import tempfile
import threading
import time
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import casadi as ca
import numpy as np
import scipy.sparse as sps
import sympy as sp

from ._translate import TranslationError, to_casadi

__all__ = ["EnergyProblem", "ResidualProblem", "ProblemError", "TranslationError", "compile_cache_info",
           "clear_compile_cache"]

log = logging.getLogger("slitcont")


class ProblemError(ValueError):
    """Bad input to a problem: wrong shapes, non-finite values, unknown names."""


class _Buffered:
    """Fast evaluation of a CasADi function through its zero-copy buffer (~3 us a call).

    The buffer (its argument and result arrays) is per thread: problems and their ``with_params``
    clones share their compiled functions, and two threads evaluating one at once (a Dask worker's
    tasks) would otherwise overwrite each other's arguments and results."""

    def __init__(self, f: ca.Function):
        self.function = f
        self._local = threading.local()

    def _buffers(self):
        tl = self._local.__dict__
        if "trigger" not in tl:
            f = self.function
            buf, trigger = f.buffer()
            args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
            res = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
            for i, a in enumerate(args):
                buf.set_arg(i, memoryview(a))
            for i, r in enumerate(res):
                buf.set_res(i, memoryview(r))
            tl.update(buf=buf, trigger=trigger, args=args, res=res)
        return tl["args"], tl["res"], tl["trigger"]

    def __call__(self, *args) -> list[np.ndarray]:
        dst_args, res, trigger = self._buffers()
        for dst, src in zip(dst_args, args):
            dst[...] = src
        trigger()
        return [r.copy() for r in res]


@dataclass(frozen=True)
class _Compiled:
    """The CasADi functions of one energy structure (shared by all parameter values)."""

    n: int
    n_params: int
    output_names: tuple[str, ...]
    energy: ca.Function
    residual: ca.Function
    hessian: ca.Function
    dresidual_dp: ca.Function
    newton: ca.Function
    outputs: ca.Function
    second_derivative: ca.Function
    hess_rows: np.ndarray
    hess_colptr: np.ndarray
    compile_seconds: float
    extras: dict = field(default_factory=dict)  # functions compiled on first use


class _Parametric:
    """Derivatives in the fixed parameters ``k``, for continuation in two parameters.

    ``F_k(q, p, k)``: the dense ``n x m`` Jacobian of the residual in ``k``;
    ``bilinear_gradient(q, p, k, w, v)``: the gradient of ``w^T F_q(q, p, k) v``
    with respect to ``(q, p, k)`` (length ``n + 1 + m``), which gives the
    derivatives of the minimally augmented system's test function.
    """

    def __init__(self, c: _Compiled):
        n, m = c.n, c.n_params
        q, p, k = ca.SX.sym("q", n), ca.SX.sym("p"), ca.SX.sym("k", m)
        w, v = ca.SX.sym("w", n), ca.SX.sym("v", n)
        F = c.residual(q, p, k)
        Fq = ca.jacobian(F, q)
        s = ca.dot(w, ca.mtimes(Fq, v))
        z = ca.vertcat(q, p, k)
        self.F_k = _Buffered(ca.Function("F_k", [q, p, k], [ca.densify(ca.jacobian(F, k))]))
        self.bilinear_gradient = _Buffered(ca.Function("bilinear_gradient", [q, p, k, w, v],
                                                       [ca.densify(ca.gradient(s, z))]))
        self.n, self.m = n, m


_CACHE: dict[str, _Compiled] = {}
_CACHE_STATS = {"hits": 0, "misses": 0}


def compile_cache_info() -> dict:
    """Number of compiled structures held, and the cache's hits and misses."""
    return {"size": len(_CACHE), **_CACHE_STATS}


def clear_compile_cache() -> None:
    _CACHE.clear()
    _CACHE_STATS.update(hits=0, misses=0)


def _name(s: sp.Symbol) -> str:
    """``str(s)`` of a validated symbol, without sympy's printer for a plain Symbol (its name; the
    printer costs 30 us a call, seconds of a large model's cache hit)."""
    return s.name if type(s) is sp.Symbol else str(s)


def _as_symbol(s, what: str) -> sp.Symbol:
    if not isinstance(s, sp.Symbol):
        raise ProblemError(f"{what} must be a sympy Symbol, got {s!r} ({type(s).__name__})")
    return s


_KEY_MEMO: dict[int, tuple[object, str]] = {}  # id(expression) -> (expression, its srepr hash)
_KEY_MEMO_SIZE = 256


def _expression_hash(expr) -> str:
    """sha256 of ``srepr(expr)``, memoised on the expression object (a cache hit costs no srepr).

    The memo holds the expression itself, so its id cannot be reused while it is in the memo.
    """
    hit = _KEY_MEMO.get(id(expr))
    if hit is not None and hit[0] is expr:
        return hit[1]
    h = hashlib.sha256(sp.srepr(expr).encode()).hexdigest()
    if len(_KEY_MEMO) >= _KEY_MEMO_SIZE:
        _KEY_MEMO.pop(next(iter(_KEY_MEMO)))
    _KEY_MEMO[id(expr)] = (expr, h)
    return h


def _structure_key(energy, coords, param, pnames, unilateral, outputs, jit, structure_key=None) -> str:
    """The cache key of a compiled energy.

    With ``structure_key`` (given by the model, e.g. a beam's layout) nothing is hashed but that
    key and the names; otherwise the energy's ``srepr`` is hashed once per expression object.
    """
    body = repr(structure_key) if structure_key is not None else _expression_hash(energy)
    outs = ";".join(f"{k}={repr(structure_key) if structure_key is not None else _expression_hash(v)}"
                    for k, v in outputs.items())
    text = "|".join([body, ",".join(map(_name, coords)), _name(param), ",".join(pnames),
                     ",".join(map(str, unilateral)), outs, str(jit)])
    return hashlib.sha256(text.encode()).hexdigest()


def _compile(energy, coords, param, psyms, outputs: Mapping[str, sp.Expr], jit: bool,
             residuals=None) -> _Compiled:
    """Compile an energy (``residuals`` None) or a residual vector (``energy`` None) from sympy."""
    t0 = time.perf_counter()
    n, m = len(coords), len(psyms)
    q = ca.SX.sym("q", n)
    p = ca.SX.sym("p")
    k = ca.SX.sym("k", m)
    table = {s: q[i] for i, s in enumerate(coords)}
    table[param] = p
    table.update({s: k[i] for i, s in enumerate(psyms)})
    outs = [to_casadi(v, table) for v in outputs.values()]
    y = ca.vertcat(*outs) if outs else ca.SX(0, 1)
    if residuals is None:
        return _compile_expressions(to_casadi(energy, table), None, q, p, k, y, tuple(outputs), jit, t0)
    g = ca.vertcat(*[to_casadi(r, table) for r in residuals])
    return _compile_expressions(None, g, q, p, k, y, tuple(outputs), jit, t0)


def _compile_expressions(E, g, q, p, k, y, output_names, jit: bool, t0: float) -> _Compiled:
    """The named CasADi functions of an energy ``E`` (or, with ``E`` None, residuals ``g``).

    ``q, p, k`` are the symbolic inputs (SX or MX), ``y`` the outputs' vector expression.
    """
    n = q.size1()
    zero = ca.SX if isinstance(q, ca.SX) else ca.MX
    # vectors are densified: the zero-copy buffers hold structural nonzeros only
    if E is not None:
        g = ca.densify(ca.gradient(E, q))
    else:
        E = zero(float("nan"))
        g = ca.densify(g)
    H = ca.jacobian(g, q)
    gp = ca.densify(ca.jacobian(g, p))
    # second derivative of G(x) = F(q, p), x = (q, p): D2G(x)[v, w]
    x = ca.vertcat(q, p)
    v = zero.sym("v", n + 1)
    w = zero.sym("w", n + 1)
    Jv = ca.mtimes(ca.horzcat(H, gp), v)
    d2 = ca.densify(ca.jtimes(Jv, x, w))
    opts = {}
    if jit:
        opts = {"jit": True, "compiler": "shell", "jit_cleanup": True,
                "jit_options": {"flags": ["-O2"], "verbose": False, "directory": tempfile.gettempdir(),
                                "cleanup": True}}
    ins, inames = [q, p, k], ["q", "p", "k"]
    # JIT only where the time goes (the Newton linearisation and the residual); the others are
    # called a few times per branch and their C compilation would cost more than it saves
    fE = ca.Function("energy", ins, [ca.densify(E)], inames, ["E"])
    fg = ca.Function("residual", ins, [g], inames, ["F"], opts)
    fH = ca.Function("hessian", ins, [H], inames, ["H"])
    fgp = ca.Function("dresidual_dp", ins, [gp], inames, ["F_p"])
    fN = ca.Function("newton", ins, [g, H, gp], inames, ["F", "H", "F_p"], opts)
    fo = ca.Function("outputs", ins, [ca.densify(y)], inames, ["y"])
    f2 = ca.Function("second_derivative", ins + [v, w], [d2], inames + ["v", "w"], ["D2F"])
    spH = H.sparsity()
    return _Compiled(n=n, n_params=k.size1(), output_names=tuple(output_names), energy=fE, residual=fg,
                     hessian=fH, dresidual_dp=fgp, newton=fN, outputs=fo, second_derivative=f2,
                     hess_rows=np.asarray(spH.row(), dtype=np.int64),
                     hess_colptr=np.asarray(spH.colind(), dtype=np.int64),
                     compile_seconds=time.perf_counter() - t0)


def _check_bounds(bounds, coords, output_names=()) -> tuple[dict, dict]:
    """Split bounds into coordinate bounds {index: (lo, hi)} and output bounds {index: (lo, hi)}."""
    on_coords, on_outputs = {}, {}
    names = list(output_names)
    for s, rng in (bounds or {}).items():
        if isinstance(s, str) and s in names:
            where, key = on_outputs, names.index(s)
        elif isinstance(s, str):
            raise ProblemError(f"bounds names {s!r}, which is neither a coordinate "
                               f"({', '.join(map(str, coords))}) nor an output ({', '.join(names) or 'none'})")
        else:
            s = _as_symbol(s, "each key of bounds (a coordinate symbol or an output name)")
            if s not in coords:
                raise ProblemError(f"bounds names {s}, which is neither a coordinate "
                                   f"({', '.join(map(str, coords))}) nor an output ({', '.join(names)})")
            where, key = on_coords, list(coords).index(s)
        try:
            lo, hi = (float(v) for v in rng)
        except (TypeError, ValueError):
            raise ProblemError(f"bounds[{s}] = {rng!r} is invalid: allowed a pair (lo, hi)") from None
        if not lo < hi:
            raise ProblemError(f"bounds[{s}] = ({lo}, {hi}) is invalid: allowed lo < hi")
        where[key] = (lo, hi)
    return on_coords, on_outputs


def _check_groups(groups, k: int) -> tuple[int, ...]:
    if groups is None:
        return tuple(range(k))
    try:
        g = tuple(int(v) for v in groups)
    except (TypeError, ValueError):
        raise ProblemError(f"unilateral_groups = {groups!r} is invalid: allowed {k} slit indices") from None
    if len(g) != k or any(v < 0 for v in g):
        raise ProblemError(f"unilateral_groups = {groups!r} is invalid: allowed {k} slit indices >= 0, one "
                           "per unilateral coordinate")
    return g


def _scale_law(value, n: int, name: str, param_symbols: Sequence[sp.Symbol]):
    """``value`` as ``k -> (n,) scale``: numbers, or sympy expressions of the fixed parameters
    (a hinge's opening scales as moment / stiffness). None when every entry is a number."""
    if value is None or isinstance(value, (int, float, np.ndarray)):
        return None
    try:
        entries = list(value)
    except TypeError:
        return None
    same = (name, len(entries), tuple(map(id, entries)), tuple(map(id, param_symbols)))
    hit = _SCALE_BY_IDENTITY.get(same)
    if hit is not None:   # the same expression objects again (a model's cache hit): no sympy at all
        return hit[1]
    if not any(isinstance(v, sp.Basic) and v.free_symbols for v in entries):
        return None
    if len(entries) != n:
        raise ProblemError(f"{name} has {len(entries)} entries: allowed one per coordinate ({n})")
    exprs = [sp.sympify(v) for v in entries]
    extra = set().union(*(e.free_symbols for e in exprs)) - set(param_symbols)
    if extra:
        raise ProblemError(f"{name} depends on {sorted(map(str, extra))}: allowed numbers or expressions "
                           f"of the fixed parameters ({', '.join(map(str, param_symbols)) or 'none'})")
    used = sorted(set().union(*(e.free_symbols for e in exprs)), key=str)
    where = [list(param_symbols).index(u) for u in used]
    key = (tuple(map(str, used)), tuple(sp.srepr(e) for e in exprs))
    f = _SCALE_LAWS.get(key)
    if f is None:   # lambdify of the few symbols used (over every fixed parameter: 0.7 s for a beam)
        f = _SCALE_LAWS[key] = sp.lambdify(used, exprs, modules="math")
    law = lambda k: _check_scale([float(v) for v in f(*(k[i] for i in where))], n, name)  # noqa: E731
    if len(_SCALE_BY_IDENTITY) >= _KEY_MEMO_SIZE:
        _SCALE_BY_IDENTITY.pop(next(iter(_SCALE_BY_IDENTITY)))
    # the entries and symbols are held with the law, so their ids cannot be reused while it is kept
    _SCALE_BY_IDENTITY[same] = ((entries, tuple(param_symbols)), law)
    return law


_SCALE_LAWS: dict = {}
#: (name, n, ids of the entries, ids of the parameter symbols) -> (the objects, the law)
_SCALE_BY_IDENTITY: dict = {}


def _check_scale(value, n: int, name: str) -> np.ndarray:
    """A positive ``(n,)`` scale array from a number or a sequence (default ones)."""
    if value is None:
        return np.ones(n)
    try:
        a = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise ProblemError(f"{name} = {value!r} is invalid: allowed a positive number or {n} positive "
                           "numbers") from None
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ProblemError(f"{name} is invalid: allowed finite numbers > 0 (one per coordinate)")
    return a


class EnergyProblem:
    """A gradient system ``F(q, p) = dE/dq = 0`` compiled from a symbolic energy.

    Build with :meth:`from_sympy` (a sympy energy) or :meth:`from_casadi` (a
    CasADi function). The Jacobian ``dF/dq`` is the Hessian of ``E``:
    symmetric, so stability of an equilibrium follows from its inertia (an
    energy minimum has a positive definite Hessian). Implements
    :class:`slitcont.interface.Problem`.

    Attributes
    ----------
    n : int
        Number of coordinates.
    coord_names, param_name, param_names : names of coordinates, parameter, fixed parameters.
    unilateral : tuple[int, ...]
        Indices of the coordinates constrained to ``q_i >= 0``.
    output_names : tuple[str, ...]
        Names of the recorded outputs.
    is_gradient : bool
        Always True here: the Jacobian is a Hessian.
    coordinate_scale, residual_scale : (n,) arrays
        Typical magnitudes of coordinates and residuals (default ones), see
        :mod:`slitcont.interface`.
    """

    is_gradient = True
    stability = "energy"
    supports_parametric = True
    test_names: tuple[str, ...] = ()

    def __init__(self, compiled: _Compiled, coord_names, param_name, param_names, param_values,
                 unilateral, key: str):
        self._c = compiled
        self.key = key
        self.n = compiled.n
        self.coord_names = tuple(coord_names)
        self.param_name = param_name
        self.param_names = tuple(param_names)
        self._k = np.asarray(param_values, dtype=float)
        self.unilateral = tuple(unilateral)
        self.output_names = compiled.output_names
        self._fast_newton = _Buffered(compiled.newton)
        self._fast_residual = _Buffered(compiled.residual)
        self._fast_outputs = _Buffered(compiled.outputs)
        self._fast_energy = _Buffered(compiled.energy)
        self.hess_rows = compiled.hess_rows
        self.hess_colptr = compiled.hess_colptr
        self.bounds: dict[int, tuple[float, float]] = {}
        self.output_bounds: dict[int, tuple[float, float]] = {}
        self.unilateral_groups: tuple[int, ...] = tuple(range(len(self.unilateral)))
        self.coordinate_scale = np.ones(self.n)
        self.residual_scale = np.ones(self.n)
        self._scale_laws = (None, None)

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_sympy(cls, energy, coords: Sequence[sp.Symbol], param: sp.Symbol,
                   params: Mapping[sp.Symbol, float] | None = None,
                   unilateral: Sequence[sp.Symbol] = (), outputs: Mapping[str, sp.Expr] | None = None,
                   jit: bool = False, bounds: Mapping[sp.Symbol, tuple[float, float]] | None = None,
                   unilateral_groups: Sequence[int] | None = None, structure_key=None,
                   coordinate_scale=None, residual_scale=None, codegen: bool = False) -> "EnergyProblem":
        """Compile ``energy`` (a sympy expression) into a problem.

        Parameters
        ----------
        energy
            ``E(q; p, k)``, a sympy expression.
        coords
            The coordinates ``q``, distinct sympy symbols.
        param
            The continuation parameter ``p``.
        params
            Fixed parameters ``k``: a mapping symbol -> value. Values are CasADi
            inputs: :meth:`with_params` changes them without recompiling.
        unilateral
            Coordinates constrained to be ``>= 0`` (with multiplier ``dE/dq_i >= 0``).
        outputs
            Named observables (sympy expressions) recorded at every point.
        jit
            Generate C code and compile it just in time (needs a C compiler).
        bounds
            Physical range of coordinates (symbol -> (lo, hi)) or of outputs
            (output name -> (lo, hi)): a branch ends where it leaves it (e.g. an
            opening angle below pi, where the faces would pass through each
            other); deflation ignores solutions outside.
        unilateral_groups
            For each unilateral coordinate (in the order of ``unilateral``), the
            index of the physical slit it belongs to; default: one slit each.
        structure_key
            A hashable key that determines the energy's structure (the model's
            layout). With it a cache hit neither hashes nor validates the
            expression; without it the expression's ``srepr`` is hashed (once per
            expression object).
        coordinate_scale, residual_scale
            Typical magnitudes (a number or one per coordinate; default 1). An entry may be a
            sympy expression of the fixed parameters (re-evaluated by :meth:`with_params`): a
            hinge of stiffness ``kappa`` opens by about ``moment / kappa``.
        codegen
            Evaluate the Newton linearisation and the residual as C code compiled once per
            structure and machine (:mod:`slitcont.codegen`; several times faster, one compilation
            of seconds to minutes): for problems evaluated many times (sweeps).
        """
        energy = sp.sympify(energy)
        if not isinstance(energy, sp.Expr):
            raise ProblemError(f"energy must be a sympy expression, got {type(energy).__name__}")
        prob = cls(*cls._prepare(energy, coords, param, params, unilateral, outputs, jit,
                                 structure_key=structure_key))
        psyms = [_as_symbol(k, "each key of params") for k in (params or {})]
        prob._scale_laws = (_scale_law(coordinate_scale, prob.n, "coordinate_scale", psyms),
                            _scale_law(residual_scale, prob.n, "residual_scale", psyms))
        if prob._scale_laws[0] is not None:
            coordinate_scale = prob._scale_laws[0](prob._k)
        if prob._scale_laws[1] is not None:
            residual_scale = prob._scale_laws[1](prob._k)
        prob._finish(bounds, coords, unilateral_groups, coordinate_scale, residual_scale)
        if codegen:
            prob.use_codegen()
        return prob

    def use_codegen(self) -> "EnergyProblem":
        """Evaluate the hot functions (Newton linearisation, residual) as compiled C code (cached per
        structure; :mod:`slitcont.codegen`). Returns the problem itself."""
        from .codegen import compiled

        fast = self._c.extras.get("codegen")
        if fast is None:
            fast = self._c.extras["codegen"] = (compiled(self._c.newton, self.key),
                                                compiled(self._c.residual, self.key))
        self._fast_newton = _Buffered(fast[0])
        self._fast_residual = _Buffered(fast[1])
        return self

    def _finish(self, bounds, coords, unilateral_groups, coordinate_scale, residual_scale) -> None:
        self.bounds, self.output_bounds = _check_bounds(bounds, coords, self.output_names)
        self.unilateral_groups = _check_groups(unilateral_groups, len(self.unilateral))
        self.coordinate_scale = _check_scale(coordinate_scale, self.n, "coordinate_scale")
        self.residual_scale = _check_scale(residual_scale, self.n, "residual_scale")

    @classmethod
    def from_casadi(cls, energy: ca.Function, structure_key, *, coord_names: Sequence[str] | None = None,
                    param_name: str = "p", params: Mapping[str, float] | None = None,
                    unilateral: Sequence[int] = (), outputs: ca.Function | None = None,
                    output_names: Sequence[str] = (), bounds=None, unilateral_groups=None,
                    coordinate_scale=None, residual_scale=None) -> "EnergyProblem":
        """A problem from a CasADi energy function ``E(q, p, k)`` (scalar).

        Parameters
        ----------
        energy
            A :class:`casadi.Function` with inputs ``q`` (n), ``p`` (1), ``k`` (m)
            and one scalar output.
        structure_key
            A hashable key naming the function's structure (equal keys share the
            compiled derivatives).
        coord_names, param_name
            Names (default ``q0, q1, ...`` and ``"p"``).
        params
            Fixed parameters by name -> value, in the order of ``k``.
        unilateral
            Indices of the coordinates constrained to ``>= 0``.
        outputs, output_names
            Optional function ``y(q, p, k)`` (a vector) and the names of its entries.
        bounds, unilateral_groups, coordinate_scale, residual_scale
            As for :meth:`from_sympy` (bounds keyed by coordinate index or output name).
        """
        if not isinstance(energy, ca.Function):
            raise ProblemError(f"energy must be a casadi.Function, got {type(energy).__name__}")
        if energy.n_in() != 3 or energy.n_out() != 1 or energy.size_out(0) != (1, 1):
            raise ProblemError("energy must have three inputs (q, p, k) and one scalar output, got "
                               f"{energy.n_in()} inputs and output sizes "
                               f"{[energy.size_out(i) for i in range(energy.n_out())]}")
        n = energy.size1_in(0)
        params = dict(params or {})
        if energy.size1_in(2) * energy.size2_in(2) != len(params):
            raise ProblemError(f"energy takes {energy.nnz_in(2)} fixed parameters, params gives {len(params)}")
        names = list(coord_names) if coord_names is not None else [f"q{i}" for i in range(n)]
        if len(names) != n:
            raise ProblemError(f"coord_names has {len(names)} names for {n} coordinates")
        out_names = tuple(output_names)
        if outputs is not None and outputs.nnz_out(0) != len(out_names):
            raise ProblemError(f"outputs has {outputs.nnz_out(0)} entries, output_names {len(out_names)}")
        uni = sorted(int(i) for i in unilateral)
        if any(not 0 <= i < n for i in uni) or len(set(uni)) != len(uni):
            raise ProblemError(f"unilateral = {list(unilateral)} is invalid: allowed distinct indices 0..{n - 1}")
        key = hashlib.sha256(("casadi|" + repr(structure_key) + "|" + ",".join(names) + "|" + param_name +
                              "|" + ",".join(params) + "|" + ",".join(map(str, uni)) + "|" +
                              ",".join(out_names)).encode()).hexdigest()
        compiled = _CACHE.get(key)
        if compiled is None:
            _CACHE_STATS["misses"] += 1
            t0 = time.perf_counter()
            sx = energy.is_a("SXFunction")
            sym = ca.SX.sym if sx else ca.MX.sym
            q, p, k = sym("q", n), sym("p"), sym("k", len(params))
            E = energy(q, p, k)
            y = outputs(q, p, k) if outputs is not None else (ca.SX(0, 1) if sx else ca.MX(0, 1))
            compiled = _compile_expressions(E, None, q, p, k, y, out_names, jit=False, t0=t0)
            _CACHE[key] = compiled
        else:
            _CACHE_STATS["hits"] += 1
        for name, v in params.items():
            EnergyProblem.check_param(v, f"params[{name}]")
        prob = cls(compiled, names, param_name, list(params), [float(v) for v in params.values()], uni, key)
        on_coords = {}
        for s, rng in (bounds or {}).items():
            if isinstance(s, str):
                if s not in out_names:
                    raise ProblemError(f"bounds names {s!r}, which is not an output ({', '.join(out_names)})")
                prob.output_bounds[out_names.index(s)] = tuple(float(v) for v in rng)
            else:
                on_coords[int(s)] = tuple(float(v) for v in rng)
        prob.bounds = on_coords
        prob.unilateral_groups = _check_groups(unilateral_groups, len(uni))
        prob.coordinate_scale = _check_scale(coordinate_scale, n, "coordinate_scale")
        prob.residual_scale = _check_scale(residual_scale, n, "residual_scale")
        return prob

    @staticmethod
    def _prepare(energy, coords, param, params, unilateral, outputs, jit, extra_exprs=(), tag="",
                 structure_key=None):
        """Validate the inputs, compile (or fetch from the cache); the constructor's arguments.

        The names and values are always checked; the expressions' symbols only when compiling (a
        cache hit with a model's ``structure_key`` does not walk the expression).
        """
        coords = [_as_symbol(c, "each coordinate") for c in coords]
        if not coords:
            raise ProblemError("coords must name at least one coordinate")
        if len(set(coords)) != len(coords):
            raise ProblemError(f"coords has repeated symbols: {coords}")
        param = _as_symbol(param, "param")
        if param in coords:
            raise ProblemError(f"param {param} is also a coordinate")
        params = dict(params or {})
        psyms = [_as_symbol(s, "each key of params") for s in params]
        clash = set(psyms) & (set(coords) | {param})
        if clash:
            raise ProblemError(f"fixed parameter(s) {sorted(map(str, clash))} are also coordinates or "
                               "the continuation parameter")
        values = []
        for s in psyms:
            try:
                v = float(params[s])
            except (TypeError, ValueError):
                raise ProblemError(f"params[{s}] = {params[s]!r} is not a number") from None
            if not math.isfinite(v):
                raise ProblemError(f"params[{s}] = {v} is not finite")
            values.append(v)
        outputs = {name: sp.sympify(ex) for name, ex in (outputs or {}).items()}
        index = {c: i for i, c in enumerate(coords)}
        uni = []
        for s in unilateral:
            s = _as_symbol(s, "each unilateral coordinate")
            if s not in index:
                raise ProblemError(f"unilateral coordinate {s} is not one of coords "
                                   f"({', '.join(map(str, coords))})")
            uni.append(index[s])
        if len(set(uni)) != len(uni):
            raise ProblemError("unilateral has repeated coordinates")
        key = _structure_key(energy, coords, param, [_name(s) for s in psyms], uni, outputs, jit,
                             structure_key) + tag
        key = hashlib.sha256(key.encode()).hexdigest()
        compiled = _CACHE.get(key)
        if compiled is None:
            _CACHE_STATS["misses"] += 1
            known = set(coords) | {param} | set(psyms)
            extra = set(energy.free_symbols) - known
            for ex in list(outputs.values()) + list(extra_exprs):
                extra |= set(ex.free_symbols) - known
            if extra:
                raise ProblemError(f"the expressions depend on symbol(s) {sorted(map(str, extra))} that are "
                                   f"neither coordinates ({', '.join(map(str, coords))}), the parameter "
                                   f"({param}) nor fixed parameters ({', '.join(map(str, psyms)) or 'none'})")
            compiled = _compile(None if extra_exprs else energy, coords, param, psyms, outputs, jit,
                                residuals=list(extra_exprs) or None)
            _CACHE[key] = compiled
            log.info("compiled a problem with %d coordinates in %.3f s", len(coords),
                     compiled.compile_seconds)
        else:
            _CACHE_STATS["hits"] += 1
        return (compiled, [_name(c) for c in coords], _name(param), [_name(s) for s in psyms], values,
                sorted(uni), key)

    def with_params(self, **values: float) -> "EnergyProblem":
        """The same problem with some fixed parameters changed (no recompilation)."""
        k = self._k.copy()
        for name, v in values.items():
            if name not in self.param_names:
                raise ProblemError(f"unknown parameter {name!r}; known: {', '.join(self.param_names)}")
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise ProblemError(f"parameter {name} = {v!r} is not a number") from None
            if not math.isfinite(fv):
                raise ProblemError(f"parameter {name} = {fv} is not finite")
            k[self.param_names.index(name)] = fv
        clone = object.__new__(type(self))
        clone.__dict__.update(self.__dict__)
        clone._k = k
        cs_law, rs_law = self._scale_laws
        if cs_law is not None:
            clone.coordinate_scale = cs_law(k)
        if rs_law is not None:
            clone.residual_scale = rs_law(k)
        return clone

    @property
    def params(self) -> dict[str, float]:
        """Current values of the fixed parameters."""
        return dict(zip(self.param_names, self._k.tolist()))

    @property
    def param_values(self) -> np.ndarray:
        """The fixed parameters as the vector ``k`` the compiled functions take (order: param_names)."""
        return self._k.copy()

    @property
    def compile_seconds(self) -> float:
        return self._c.compile_seconds

    @property
    def functions(self) -> dict[str, ca.Function]:
        """The compiled CasADi functions, by name (inputs ``q``, ``p``, ``k``)."""
        c = self._c
        return {f.name(): f for f in (c.energy, c.residual, c.hessian, c.dresidual_dp, c.newton,
                                      c.outputs, c.second_derivative)}

    # ----------------------------------------------------------------- checks
    def check_state(self, q, name: str = "u0") -> np.ndarray:
        """``q`` as a float array of shape (n,), or a ProblemError naming ``name``."""
        try:
            a = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise ProblemError(f"{name} must be an array of {self.n} numbers, got {q!r}") from None
        if a.ndim == 0 and self.n == 1:
            a = a.reshape(1)
        if a.shape != (self.n,):
            raise ProblemError(f"{name} has shape {a.shape}; expected ({self.n},) for coordinates "
                               f"{', '.join(self.coord_names)}")
        if not np.all(np.isfinite(a)):
            raise ProblemError(f"{name} has non-finite entries at {np.flatnonzero(~np.isfinite(a)).tolist()}")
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
    def energy(self, q, p) -> float:
        return float(self._fast_energy(q, p, self._k)[0][0])

    def residual(self, q, p) -> np.ndarray:
        """``F(q, p) = dE/dq``."""
        return self._fast_residual(q, p, self._k)[0]

    def hessian_values(self, q, p) -> np.ndarray:
        """Nonzeros of the Hessian in CSC order of (``hess_rows``, ``hess_colptr``)."""
        return self._fast_newton(q, p, self._k)[1]

    def hessian(self, q, p) -> sps.csc_matrix:
        """The sparse Hessian ``d2E/dq2`` (CSC)."""
        return sps.csc_matrix((self.hessian_values(q, p), self.hess_rows, self.hess_colptr),
                              shape=(self.n, self.n))

    def dresidual_dp(self, q, p) -> np.ndarray:
        return self._fast_newton(q, p, self._k)[2]

    def linearization(self, q, p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(F, Hessian nonzeros, dF/dp)`` in one CasADi call."""
        return tuple(self._fast_newton(q, p, self._k))

    def outputs(self, q, p) -> dict[str, float]:
        vals = self._fast_outputs(q, p, self._k)[0]
        return dict(zip(self.output_names, vals.tolist()))

    def output_vector(self, q, p) -> np.ndarray:
        return self._fast_outputs(q, p, self._k)[0]

    def test_values(self, q, p) -> np.ndarray:
        """Values of the problem's own test functions (none for an energy problem)."""
        return np.zeros(0)

    def energy_function(self) -> ca.Function:
        """The compiled energy ``E(q, p, k)`` as a CasADi function (for constrained minimisation)."""
        return self._c.energy

    def parametric(self) -> "_Parametric":
        """Derivatives with respect to the fixed parameters (compiled on first use, then cached)."""
        par = self._c.extras.get("parametric")
        if par is None:
            par = self._c.extras["parametric"] = _Parametric(self._c)
        return par

    def linearization_at(self, q, p, k) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(F, Hessian nonzeros, dF/dp)`` with the fixed parameters ``k`` given explicitly."""
        return tuple(self._fast_newton(q, p, k))

    def second_derivative(self, q, p, v, w) -> np.ndarray:
        """``D^2 F(q, p)[v, w]`` with ``v, w`` in R^(n+1) (last entry the parameter direction)."""
        out = self._c.second_derivative(q, p, self._k, v, w)
        return np.asarray(out).ravel()

    def second_derivative_at(self, q, p, k, v, w) -> np.ndarray:
        """``D^2 F(q, p; k)[v, w]`` with the fixed parameters ``k`` given explicitly."""
        return np.asarray(self._c.second_derivative(q, p, k, v, w)).ravel()

    def __repr__(self) -> str:
        return (f"EnergyProblem(n={self.n}, param={self.param_name!r}, params={self.params}, "
                f"unilateral={[self.coord_names[i] for i in self.unilateral]})")


class ResidualProblem(EnergyProblem):
    """A system ``F(q, p) = 0`` given by its residuals, with no energy.

    The Jacobian ``F_q`` is sparse and in general not symmetric. Unilateral
    coordinates work as for energies: a closed coordinate ``q_i = 0`` drops the
    equation ``F_i = 0`` and is admissible while ``F_i >= 0`` (a nonlinear
    complementarity problem when every coordinate is unilateral).

    Stability is not defined by the equations alone. With ``stability="unknown"``
    (default) every point reports ``n_unstable = -1`` and ``stable = False``;
    with ``stability="jacobian"`` it is that of the flow ``dq/dt = -F(q, p)``:
    ``n_unstable`` counts the eigenvalues of ``F_q`` with negative real part.
    """

    is_gradient = False

    def __init__(self, *args, stability: str = "unknown", **kw):
        super().__init__(*args, **kw)
        self.stability = stability

    @classmethod
    def from_sympy(cls, residuals, coords, param, params=None, unilateral=(), outputs=None,
                   jit: bool = False, stability: str = "unknown") -> "ResidualProblem":
        """Compile residuals ``F(q; p, k)`` (a sequence of sympy expressions, one per coordinate)."""
        if stability not in ("unknown", "jacobian"):
            raise ProblemError(f"stability = {stability!r} is invalid: allowed 'unknown' or 'jacobian'")
        residuals = [sp.sympify(r) for r in residuals]
        coords = list(coords)
        if len(residuals) != len(coords):
            raise ProblemError(f"{len(residuals)} residuals for {len(coords)} coordinates: one residual "
                               "per coordinate is needed")
        base = EnergyProblem._prepare(sp.Integer(0), coords, param, params, unilateral, outputs, jit,
                                      extra_exprs=residuals, tag="residual:" + "|".join(
                                          _expression_hash(r) for r in residuals))
        prob = cls(*base, stability=stability)
        return prob

    def energy(self, q, p) -> float:
        """NaN: a residual problem has no energy."""
        return float("nan")

    def energy_function(self) -> None:
        """None: a residual problem has no energy to minimise."""
        return None
