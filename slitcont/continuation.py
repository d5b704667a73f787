"""Continuation of equilibrium branches: pseudo-arclength (Keller) and natural parameter.

The equations continued are ``F(q, p) = 0`` restricted to the free coordinates
of one mode (closed unilateral coordinates held at 0), with ``x = (q_free, p)``.

Pseudo-arclength (:class:`PALC`) solves, from a point ``x_a`` with unit tangent
``t_a``, the bordered system

    F(x) = 0,    <t_a, x - x_a>_W - s = 0,

by Newton's method on the matrix ``[[F_q, F_p], [(W t_a)^T]]`` (sparse LU), where
``<a, b>_W = (1 - w) a_q.b_q / n + w a_p b_p`` and ``w = settings.param_weight``.
The tangent at the new point solves ``[[F_q, F_p], [(W t_a)^T]] t = e_{n+1}``
(normalised), which keeps the direction of travel.

Test functions are monitored between accepted steps and every sign change is
located on the arc between the two points by root finding on the corrector's
step ``s`` (Brent's method for smooth test functions, bisection on the sign of
the determinant for branch points), to ``settings.location_tol`` in ``p``:

- fold: the parameter component ``t_p`` of the tangent;
- branch point: ``sign det [[F_q, F_p], [t^T]]``;
- ``slit_opening`` / ``slit_closing``: for a closed unilateral coordinate its
  multiplier ``lambda_i = dE/dq_i``, for an open one the coordinate itself;
- user values of ``p`` and the edges of the parameter window;
- the physical bounds of coordinates and outputs, and any test functions the
  problem defines (``problem.test_names`` / ``problem.test_values(q, p)``: e.g.
  the codimension-two conditions along a curve of folds).

References
----------
Keller, H. B. (1977), Numerical solution of bifurcation and nonlinear
eigenvalue problems. Allgower, E. L. & Georg, K., Numerical Continuation
Methods (1990). Doedel, E. et al., AUTO-07p manual.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import scipy.optimize as so

from ._linalg import factor, inertia, null_vector
from ._modes import ModeSystem
from .branch import Branch, ContinuationError, SpecialPoint, Status
from .problem import ProblemError
from .settings import ContinuationSettings

__all__ = ["PALC", "Natural", "continuation", "cone_stable"]

log = logging.getLogger("slitcont")


@dataclass
class _Point:
    """A converged point with what the engine needs about it."""

    x: np.ndarray          # (nf + 1,) free coordinates and parameter
    F_full: np.ndarray     # full residual (multipliers of closed coordinates)
    h: np.ndarray          # reduced Hessian nonzeros
    fp: np.ndarray         # dF/dp on the free coordinates
    lu: object             # factorisation of the corrector's matrix at x
    iterations: int
    tangent: np.ndarray | None = None
    det_sign: int = 0


# ----------------------------------------------------------------------------- algorithms
@dataclass(frozen=True)
class PALC:
    """Keller's pseudo-arclength continuation: passes folds, detects folds and branch points."""

    name: str = "palc"
    passes_folds = True

    def correct(self, sys: ModeSystem, x_a, t_a, s, st: ContinuationSettings) -> _Point | None:
        wt = sys.weights * t_a
        x = x_a + s * t_a
        last_dx = math.inf
        for it in range(st.max_newton_iterations + 1):
            F, h, fp, Ff = sys.linearize(x)
            N = float(wt @ (x - x_a)) - s
            r = np.append(F, N)
            if not np.all(np.isfinite(r)):
                return None
            B = sys.bordered(h, fp, wt)
            try:
                lu = factor(B)
            except (RuntimeError, ValueError, np.linalg.LinAlgError):
                return None
            if it > 0 and last_dx <= st.newton_tol and np.max(np.abs(r)) <= st.newton_tol:
                return _Point(x, Ff, h, fp, lu, it)
            if it == st.max_newton_iterations:
                return None
            dx = lu.solve(-r)
            if not np.all(np.isfinite(dx)):
                return None
            new_dx = float(np.max(np.abs(dx)))
            if it >= 2 and new_dx > 4 * last_dx:
                return None  # diverging
            x = x + dx
            last_dx = new_dx
        return None

    def tangent(self, sys: ModeSystem, pt: _Point, t_ref) -> np.ndarray:
        e = np.zeros(sys.nf + 1)
        e[-1] = 1.0
        t = pt.lu.solve(e)
        return t / sys.norm(t)

    def det_sign(self, pt: _Point) -> int:
        return pt.lu.det_sign()

    def location_scale(self, sys: ModeSystem) -> float:
        """|dp| <= |ds| * scale."""
        return 1.0 / math.sqrt(sys.w_p)


@dataclass(frozen=True)
class Natural:
    """Natural-parameter continuation: steps in ``p``, Newton at fixed ``p``.

    Cannot pass folds (the Jacobian ``F_q`` is singular there): a branch that
    reaches one ends with status ``MIN_STEP``. Branch points are detected from
    the sign of ``det F_q``.
    """

    name: str = "natural"
    passes_folds = False

    def correct(self, sys: ModeSystem, x_a, t_a, s, st: ContinuationSettings) -> _Point | None:
        direction = 1.0 if t_a[-1] >= 0 else -1.0
        if abs(t_a[-1]) < 1e-12:
            return None
        dudp = t_a[:-1] / t_a[-1]
        dp = direction * s
        x = np.append(x_a[:-1] + dp * dudp, x_a[-1] + dp)
        last_dx = math.inf
        for it in range(st.max_newton_iterations + 1):
            F, h, fp, Ff = sys.linearize(x)
            if not np.all(np.isfinite(F)):
                return None
            try:
                lu = factor(sys.hessian(h))
            except (RuntimeError, ValueError, np.linalg.LinAlgError):
                return None
            if it > 0 and last_dx <= st.newton_tol and np.max(np.abs(F)) <= st.newton_tol:
                return _Point(x, Ff, h, fp, lu, it)
            if it == st.max_newton_iterations:
                return None
            du = lu.solve(-F)
            if not np.all(np.isfinite(du)):
                return None
            new_dx = float(np.max(np.abs(du)))
            if it >= 2 and new_dx > 4 * last_dx:
                return None
            x = x.copy()
            x[:-1] += du
            last_dx = new_dx
        return None

    def tangent(self, sys: ModeSystem, pt: _Point, t_ref) -> np.ndarray:
        dudp = -pt.lu.solve(pt.fp)
        t = np.append(dudp, 1.0)
        t = t / sys.norm(t)
        if t_ref is not None and t_ref[-1] < 0:
            t = -t
        return t

    def det_sign(self, pt: _Point) -> int:
        return pt.lu.det_sign()

    def location_scale(self, sys: ModeSystem) -> float:
        return 1.0


# ----------------------------------------------------------------------------- helpers
def _initial_point(sys: ModeSystem, x0, st: ContinuationSettings, accept_as_is: bool) -> _Point | None:
    """Newton at fixed ``p`` from ``x0`` (or accept ``x0`` when it already solves F = 0).

    A start that solves the equations to ``newton_tol`` where the Jacobian is
    singular (a branch point, a fold) is accepted as it is: Newton cannot
    improve it there.
    """
    x = x0.copy()
    last_dx = math.inf
    for it in range(st.max_newton_iterations + 1):
        F, h, fp, Ff = sys.linearize(x)
        if not np.all(np.isfinite(F)):
            return None
        res = float(np.max(np.abs(F))) if len(F) else 0.0
        if res == 0.0 or (accept_as_is and res <= 100 * st.newton_tol) or (
                it > 0 and res <= st.newton_tol and last_dx <= st.newton_tol):
            return _Point(x, Ff, h, fp, None, it)
        if it == st.max_newton_iterations:
            return None
        try:
            lu = factor(sys.hessian(h))
            du = lu.solve(-F)
        except (RuntimeError, ValueError, np.linalg.LinAlgError):
            return _Point(x, Ff, h, fp, None, it) if res <= st.newton_tol else None
        if not np.all(np.isfinite(du)):
            return None
        last_dx = float(np.max(np.abs(du))) if len(du) else 0.0
        x = x.copy()
        x[:-1] += du
    return None


def _initial_tangent(sys: ModeSystem, pt: _Point, direction: int) -> np.ndarray | None:
    """Tangent ``(-F_q^{-1} F_p, 1)`` normalised, oriented so that ``sign t_p = direction``."""
    try:
        lu = factor(sys.hessian(pt.h))
        dudp = -lu.solve(pt.fp)
    except (RuntimeError, ValueError, np.linalg.LinAlgError):
        return None
    if not np.all(np.isfinite(dudp)):
        return None
    t = np.append(dudp, 1.0)
    t = t / sys.norm(t)
    return t * direction


def cone_stable(problem, q, p, mode, tol: float = 1e-8) -> bool | None:
    """Stability of an equilibrium with sign constraints, degenerate points included.

    The critical cone at ``q`` is ``{v : v_S = 0, v_D >= 0}`` where ``S`` are
    the closed coordinates with a positive multiplier (strongly active) and
    ``D`` the degenerate ones (closed with ``|lambda_i| <= tol``, or open with
    ``|q_i| <= tol``). The point is a strict minimum when ``v^T H v > 0`` on
    the cone: ``H`` on the free set ``F`` is positive definite and the Schur
    complement on ``D`` is strictly copositive. With a single degenerate
    coordinate this equals positive definiteness of ``H`` on ``F + D``; with
    several it does not (copositivity is checked by Kaplan's criterion:
    no principal submatrix has a positive eigenvector with eigenvalue <= 0).
    A positive definite Schur complement is accepted at once; with more than 14
    degenerate coordinates and an indefinite one the answer is None (unknown).
    """
    if not problem.is_gradient:
        raise ValueError("cone_stable needs an energy: a residual problem has no Hessian")
    n = problem.n
    uni = list(problem.unilateral)
    F = problem.residual(q, p)
    H = problem.hessian(q, p).toarray()
    scale = max(1.0, float(np.max(np.abs(H)))) if n else 1.0
    degenerate, strongly = [], []
    for i in uni:
        if i in mode:
            if abs(q[i]) <= tol:
                degenerate.append(i)
        else:
            (degenerate if abs(F[i]) <= tol else strongly).append(i)
    free = [i for i in range(n) if i not in uni or (i in mode and i not in degenerate)]
    Hff = H[np.ix_(free, free)]
    if free and np.min(np.linalg.eigvalsh(Hff)) <= 1e-12 * scale:
        return False
    if not degenerate:
        return True
    Hfd = H[np.ix_(free, degenerate)]
    S = H[np.ix_(degenerate, degenerate)] - (Hfd.T @ np.linalg.solve(Hff, Hfd) if free else 0.0)
    if np.min(np.linalg.eigvalsh(S)) > 1e-12 * scale:
        return True  # positive definite implies strictly copositive
    if len(degenerate) > 14:
        return None  # unknown: the exact copositivity test enumerates 2^k principal submatrices
    return _strictly_copositive(S, 1e-12 * scale)


def _strictly_copositive(S: np.ndarray, tol: float) -> bool:
    from itertools import combinations
    k = S.shape[0]
    for size in range(1, k + 1):
        for idx in combinations(range(k), size):
            w, V = np.linalg.eigh(S[np.ix_(idx, idx)])
            for lam, v in zip(w, V.T):
                if lam <= tol and (np.all(v > 1e-12) or np.all(v < -1e-12)):
                    return False
    return True


# ----------------------------------------------------------------------------- the driver
class _Recorder:
    """Accumulates the struct of arrays of a branch."""

    def __init__(self, sys: ModeSystem):
        self.sys = sys
        self.rows: list[tuple] = []

    def add(self, pt: _Point, step: float, st: ContinuationSettings) -> int:
        sys = self.sys
        q, p = sys.split(pt.x)
        prob = sys.problem
        n_unst = unstable_count(sys, pt.h)
        adm = sys.admissible(q, pt.F_full, st.admissibility_tol)
        self.rows.append((p, q, prob.energy(q, p), n_unst, adm, sys.multipliers(pt.F_full),
                          pt.iterations, step, prob.output_vector(q, p), sys.embed_tangent(pt.tangent)))
        return len(self.rows) - 1

    def n_unstable(self, i: int) -> int:
        return self.rows[i][3]

    def build(self, special, status: Status, message: str, problem, settings, algorithm) -> Branch:
        r = self.rows
        n = self.sys.problem.n
        nu = len(self.sys.uni)
        col = lambda k: [row[k] for row in r]  # noqa: E731
        outs = np.array(col(8)).reshape(len(r), -1) if r else np.zeros((0, 0))
        n_unstable = np.array(col(3), dtype=int)
        return Branch(
            param=np.array(col(0), dtype=float),
            state=np.array(col(1), dtype=float).reshape(len(r), n),
            energy=np.array(col(2), dtype=float),
            n_unstable=n_unstable,
            stable=n_unstable == 0,
            admissible=np.array(col(4), dtype=bool),
            multipliers=np.array(col(5), dtype=float).reshape(len(r), nu),
            newton_iterations=np.array(col(6), dtype=int),
            step=np.array(col(7), dtype=float),
            outputs={name: outs[:, k].copy() for k, name in enumerate(problem.output_names)},
            tangent=np.array(col(9), dtype=float).reshape(len(r), n + 1),
            mode=self.sys.mode, special_points=special, status=status, message=message,
            problem=problem, settings=settings, algorithm=algorithm)


def _monitors(sys: ModeSystem, alg, pt: _Point, st: ContinuationSettings) -> dict[str, float]:
    q, p = sys.split(pt.x)
    m: dict[str, float] = {}
    if st.detect_folds and alg.passes_folds:
        m["fold"] = float(pt.tangent[-1])
    if st.detect_branch_points:
        m["branch_point"] = float(pt.det_sign)
    if st.detect_events and len(sys.uni):
        for k, v in enumerate(sys.event_values(q, pt.F_full)):
            m[f"event:{k}"] = float(v)
    for j, pu in enumerate(st.user_params):
        m[f"user:{j}"] = p - pu
    m["p_max"] = p - st.p_max
    m["p_min"] = p - st.p_min
    for i, (lo, hi) in getattr(sys.problem, "bounds", {}).items():
        m[f"q_max:{i}"] = q[i] - hi
        m[f"q_min:{i}"] = q[i] - lo
    ob = getattr(sys.problem, "output_bounds", {})
    if ob:
        y = sys.problem.output_vector(q, p)
        for k, (lo, hi) in ob.items():
            m[f"y_max:{k}"] = y[k] - hi
            m[f"y_min:{k}"] = y[k] - lo
    if getattr(sys.problem, "test_names", ()):
        for k, v in enumerate(sys.problem.test_values(q, p)):
            m[f"test:{k}"] = float(v)
    return m


def _monitor_value(name: str, sys: ModeSystem, alg, pt: _Point, st) -> float:
    q, p = sys.split(pt.x)
    if name == "fold":
        return float(pt.tangent[-1])
    if name == "branch_point":
        return float(pt.det_sign)
    if name.startswith("event:"):
        return float(sys.event_values(q, pt.F_full)[int(name[6:])])
    if name.startswith("user:"):
        return p - st.user_params[int(name[5:])]
    if name == "p_max":
        return p - st.p_max
    if name.startswith("q_max:") or name.startswith("q_min:"):
        i = int(name[6:])
        lo, hi = sys.problem.bounds[i]
        return q[i] - (hi if name.startswith("q_max") else lo)
    if name.startswith("test:"):
        return float(sys.problem.test_values(q, p)[int(name[5:])])
    if name.startswith("y_max:") or name.startswith("y_min:"):
        k = int(name[6:])
        lo, hi = sys.problem.output_bounds[k]
        return float(sys.problem.output_vector(q, p)[k]) - (hi if name.startswith("y_max") else lo)
    return p - st.p_min


def _crossed(name: str, a: float, b: float) -> bool:
    if name == "p_max" or name.startswith("q_max:") or name.startswith("y_max:"):
        return a <= 0 < b
    if name == "p_min" or name.startswith("q_min:") or name.startswith("y_min:"):
        return a >= 0 > b
    return a * b < 0


class _Stepper:
    """Correct from ``x_a`` along ``t_a`` with step ``s`` and evaluate the point (cached)."""

    def __init__(self, sys, alg, st, x_a, t_a):
        self.sys, self.alg, self.st, self.x_a, self.t_a = sys, alg, st, x_a, t_a
        self.cache: dict[float, _Point | None] = {}

    def __call__(self, s: float) -> _Point | None:
        if s in self.cache:
            return self.cache[s]
        pt = self.alg.correct(self.sys, self.x_a, self.t_a, s, self.st)
        if pt is not None:
            pt.tangent = self.alg.tangent(self.sys, pt, self.t_a)
            pt.det_sign = self.alg.det_sign(pt)
        self.cache[s] = pt
        return pt


def _locate(name, stepper: _Stepper, s_b: float, g_a: float, g_b: float, scale: float,
            st: ContinuationSettings):
    """Locate the zero of monitor ``name`` on (0, s_b); returns (s, point, converged)."""
    sys, alg = stepper.sys, stepper.alg
    xtol = st.location_tol / scale

    if name == "branch_point":
        lo, hi = 0.0, s_b
        pt_hi = stepper(s_b)
        for _ in range(80):
            if (hi - lo) <= xtol:
                break
            mid = 0.5 * (lo + hi)
            pm = stepper(mid)
            if pm is None:
                return mid, pt_hi, False
            if pm.det_sign == g_a:
                lo = mid
            else:
                hi, pt_hi = mid, pm
        s = 0.5 * (lo + hi)
        pt = stepper(s)
        return s, pt if pt is not None else pt_hi, pt is not None

    def g(s):
        if s == 0.0:
            return g_a
        pt = stepper(s)
        if pt is None:
            raise _LocationFailed(s)
        return _monitor_value(name, sys, alg, pt, st)

    try:
        s = so.brentq(g, 0.0, s_b, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=200)
    except (_LocationFailed, ValueError, RuntimeError):
        return 0.5 * s_b, stepper(s_b), False
    pt = stepper(s)
    if pt is not None and (name.startswith("user:") or name in ("p_max", "p_min")):
        target = {"p_max": st.p_max, "p_min": st.p_min}.get(name)
        if target is None:
            target = st.user_params[int(name[5:])]
        exact = _at_parameter(sys, alg, pt, float(target), st)
        if exact is not None:
            pt = exact
    return s, pt, pt is not None


def _at_parameter(sys: ModeSystem, alg, pt: _Point, p: float, st) -> _Point | None:
    """The point of the branch at exactly ``p`` (Newton at fixed p from a nearby located point)."""
    x = pt.x.copy()
    x[-1] = p
    exact = _initial_point(sys, x, st, accept_as_is=False)
    if exact is None:
        return None
    B = sys.bordered(exact.h, exact.fp, sys.weights * pt.tangent) if alg.passes_folds else \
        sys.hessian(exact.h)
    try:
        exact.lu = factor(B)
    except (RuntimeError, ValueError, np.linalg.LinAlgError):
        return None
    exact.tangent = alg.tangent(sys, exact, pt.tangent)
    exact.det_sign = alg.det_sign(exact)
    exact.iterations = pt.iterations
    return exact


class _LocationFailed(Exception):
    pass


_KIND_OF_MONITOR = {"fold": "fold", "branch_point": "branch_point", "p_max": "endpoint",
                    "p_min": "endpoint", "q_max": "endpoint", "q_min": "endpoint",
                    "y_max": "endpoint", "y_min": "endpoint"}


def _special_from(name: str, sys: ModeSystem, pt: _Point, index: int, bracket, converged: bool,
                  n_unstable: tuple[int, int], st: ContinuationSettings) -> SpecialPoint:
    q, p = sys.split(pt.x)
    prob = sys.problem
    coordinate = None
    if name.startswith("event:"):
        coordinate = int(sys.uni[int(name[6:])])
        kind = "slit_closing" if coordinate in sys.open else "slit_opening"
    elif name.startswith("user:"):
        kind = "user"
    elif name.startswith("test:"):
        kind = "user"  # a zero of a test function the problem defines (see info["test"])
    else:
        kind = _KIND_OF_MONITOR[name.split(":")[0]]
    kernel = 1 if kind in ("fold", "branch_point") else 0
    if kind in ("fold", "branch_point"):
        stable = False
    elif not prob.is_gradient:
        stable = unstable_count(sys, pt.h) == 0
    elif kind in ("slit_opening", "slit_closing"):
        stable = cone_stable(prob, q, p, sys.mode, tol=max(1e-8, 1e3 * st.newton_tol))
    else:
        stable = inertia(sys.hessian(pt.h)) == 0
    return SpecialPoint(kind=kind, param=p, state=q, tangent=sys.embed_tangent(pt.tangent), index=index,
                        bracket=bracket, status="converged" if converged else "guess",
                        kernel_dim=kernel, n_unstable=n_unstable, coordinate=coordinate,
                        stable=stable, admissible=sys.admissible(q, pt.F_full, st.admissibility_tol),
                        energy=prob.energy(q, p), outputs=prob.outputs(q, p),
                        info={"monitor": name, **({"test": prob.test_names[int(name[5:])]}
                                                  if name.startswith("test:") else {})})


def continuation(problem, u0, p0, settings: ContinuationSettings | None = None, algorithm=None, *,
                 mode: Sequence[int] | None = None, tangent=None, throw: bool = True,
                 stop: Callable[[SpecialPoint], bool] | None = None,
                 start_kind: str | None = None) -> Branch:
    """Continue the branch of equilibria through ``(u0, p0)``.

    Parameters
    ----------
    problem
        An :class:`~slitcont.problem.EnergyProblem` (or any problem with the same
        evaluation interface).
    u0, p0
        Starting state (all coordinates) and parameter. ``u0`` is corrected by
        Newton's method at fixed ``p0`` unless ``tangent`` is given and ``u0``
        already solves the equations (a start at a special point).
    settings
        :class:`~slitcont.settings.ContinuationSettings` (defaults if None).
    algorithm
        :class:`PALC` (default) or :class:`Natural`.
    mode
        Indices of the open unilateral coordinates. Default: those with
        ``u0_i > 0``. Closed ones are held at 0.
    tangent
        Initial tangent ``(dq, dp)`` of length ``n + 1`` (full coordinates);
        default ``(-F_q^{-1} F_p, 1)`` oriented by ``settings.direction``.
    throw
        Raise :class:`~slitcont.branch.ContinuationError` when the branch ends in
        failure (its ``branch`` attribute holds what was computed); with
        ``throw=False`` return the branch, its ``status`` telling what happened.
    stop
        Optional predicate on located special points; the branch ends at the
        first one for which it returns True (status ``KNOWN_POINT``).
    start_kind
        With ``tangent``: the kind of special point the branch starts on
        (``"branch_point"`` suppresses the determinant's sign there, which is
        undefined at a branch point).

    Returns
    -------
    Branch
        The points from ``(u0, p0)`` on, special points located and inserted.
    """
    st = settings if settings is not None else ContinuationSettings()
    if not isinstance(st, ContinuationSettings):
        raise ProblemError(f"settings must be a ContinuationSettings, got {type(st).__name__}")
    alg = algorithm if algorithm is not None else PALC()
    if not isinstance(alg, (PALC, Natural)):
        raise ProblemError(f"algorithm must be PALC() or Natural(), got {alg!r}")
    q0 = problem.check_state(u0, "u0")
    p0 = problem.check_param(p0, "p0")
    edge_tol = 1e3 * st.location_tol  # a point located on an edge may sit a round-off outside it
    if st.p_min - edge_tol <= p0 < st.p_min or st.p_max < p0 <= st.p_max + edge_tol:
        p0 = min(max(p0, st.p_min), st.p_max)
    if not (st.p_min <= p0 <= st.p_max):
        raise ProblemError(f"p0 = {p0} is outside the parameter window [p_min, p_max] = "
                           f"[{st.p_min}, {st.p_max}]")
    uni = tuple(problem.unilateral)
    if mode is None:
        negative = [problem.coord_names[i] for i in uni if q0[i] < 0]
        if negative:
            raise ProblemError(f"u0 has negative unilateral coordinate(s) {negative}; they must be >= 0 "
                               "(pass mode= to continue an inadmissible open branch)")
        mode = tuple(i for i in uni if q0[i] > 0)
    else:
        mode = tuple(sorted(int(i) for i in mode))
        bad = [i for i in mode if i not in uni]
        if bad:
            raise ProblemError(f"mode lists coordinate index(es) {bad} that are not unilateral "
                               f"(unilateral: {list(uni)})")
        q0 = q0.copy()
        for i in uni:  # a located event leaves a closing coordinate at round-off, not exactly 0
            if i not in mode and abs(q0[i]) <= 1e3 * st.admissibility_tol:
                q0[i] = 0.0
        nonzero = [problem.coord_names[i] for i in uni if i not in mode and q0[i] != 0]
        if nonzero:
            raise ProblemError(f"u0 has nonzero closed coordinate(s) {nonzero}: closed coordinates are 0")
    sys = ModeSystem(problem, mode, st.param_weight)
    x0 = sys.pack(q0, p0)
    t_given = None
    if tangent is not None:
        t_full = np.asarray(tangent, dtype=float)
        if t_full.shape != (problem.n + 1,) or not np.all(np.isfinite(t_full)):
            raise ProblemError(f"tangent must be {problem.n + 1} finite numbers (dq, dp), got shape "
                               f"{t_full.shape}")
        t_given = sys.restrict_tangent(t_full)
        if sys.norm(t_given) == 0:
            raise ProblemError("tangent is zero on the free coordinates of the mode")
        t_given = t_given / sys.norm(t_given)

    def finish(status: Status, message: str, rec, special) -> Branch:
        br = rec.build(special, status, message, problem, st, alg)
        log.info("branch ended: %s", message)
        if throw and not status.success:
            raise ContinuationError(message, br)
        return br

    rec = _Recorder(sys)
    pt0 = _initial_point(sys, x0, st, accept_as_is=t_given is not None)
    if pt0 is None:
        br = rec.build([], Status.START_FAILED,
                       f"{Status.START_FAILED.message} (p = {p0:.12g}, mode {mode})", problem, st, alg)
        if throw:
            raise ContinuationError(br.message, br)
        return br
    t0 = t_given if t_given is not None else _initial_tangent(sys, pt0, st.direction)
    if t0 is None:
        br = rec.build([], Status.SINGULAR_START,
                       f"{Status.SINGULAR_START.message} (p = {p0:.12g})", problem, st, alg)
        if throw:
            raise ContinuationError(br.message, br)
        return br
    pt0.tangent = t0
    # det sign at the start (PALC: bordered with the tangent row)
    try:
        if alg.passes_folds:
            B = sys.bordered(pt0.h, pt0.fp, sys.weights * t0)
            pt0.det_sign = factor(B).det_sign()
        else:
            pt0.det_sign = factor(sys.hessian(pt0.h)).det_sign()
    except (RuntimeError, ValueError, np.linalg.LinAlgError):
        pt0.det_sign = 0
    i0 = rec.add(pt0, 0.0, st)
    special = [SpecialPoint(kind="endpoint", param=p0, state=sys.embed(pt0.x[:-1]),
                            tangent=sys.embed_tangent(t0), index=i0, bracket=(p0, p0),
                            n_unstable=(rec.n_unstable(i0),) * 2, stable=rec.n_unstable(i0) == 0,
                            admissible=rec.rows[i0][4], energy=rec.rows[i0][2],
                            outputs=problem.outputs(sys.embed(pt0.x[:-1]), p0),
                            info={"end": "start"})]
    # At a start on a special point (given tangent) some monitors are ill-defined: the sign of
    # det at a branch point, and the unilateral value that is exactly 0 at its own event.
    mon_prev = _monitors(sys, alg, pt0, st)
    if t_given is not None:
        if start_kind == "branch_point":
            mon_prev.pop("branch_point", None)
        for name in [k for k in mon_prev if k.startswith("event:")]:
            if abs(mon_prev[name]) <= 1e3 * st.admissibility_tol:
                mon_prev.pop(name)
        if abs(mon_prev.get("fold", 1.0)) <= 1e-8:  # e.g. the bifurcating tangent of a pitchfork
            mon_prev.pop("fold")
    scale = alg.location_scale(sys)
    cur, ds, steps = pt0, st.ds, 0
    status, message = Status.MAX_STEPS, Status.MAX_STEPS.message
    while True:
        if steps >= st.max_steps:
            status = Status.MAX_STEPS
            message = f"{status.message} ({st.max_steps}) at p = {cur.x[-1]:.12g}"
            break
        stepper = _Stepper(sys, alg, st, cur.x, cur.tangent)
        new = stepper(ds)
        jumped_branch = False
        if new is not None:
            cosang = sys.dot(new.tangent, cur.tangent)
            dist = sys.norm(new.x - cur.x)
            # PALC's step is arclength: a corrected point much farther away jumped branches
            jumped = alg.passes_folds and dist > 2.0 * ds + 1e-14
            if cosang < math.cos(st.max_angle) or jumped:
                new = None
        events = []
        if new is not None:
            mon_new = _monitors(sys, alg, new, st)
            if mon_prev is not None:
                for name, b in mon_new.items():
                    a = mon_prev.get(name)
                    if a is not None and _crossed(name, a, b):
                        s, pt, ok = _locate(name, stepper, ds, a, b, scale, st)
                        if pt is not None:
                            events.append((s, name, pt, ok))
            events.sort(key=lambda e: e[0])
            jac_scale = max(float(np.max(np.abs(cur.h), initial=0.0)),
                            float(np.max(np.abs(new.h), initial=0.0)))
            # det changed sign but the Jacobian is regular where the sign change was bisected to:
            # the corrector jumped to a neighbouring branch (a narrow imperfect pitchfork)
            jumped_branch = any(name == "branch_point" and
                                not _singular_at(sys, pt, 100 * st.location_tol, jac_scale)
                                for _, name, pt, _ in events)
            if jumped_branch:
                new = None
        if new is None:
            ds *= st.shrink
            if ds < st.ds_min:
                status = Status.MIN_STEP
                why = ("the corrector kept jumping to a neighbouring branch" if jumped_branch else
                       f"|q| = {np.linalg.norm(cur.x[:-1]):.6g}, mode {sys.mode}")
                message = f"{status.message}; last point p = {cur.x[-1]:.12g}, {why}"
                break
            continue
        steps += 1
        stop_now = None
        i_prev = len(rec.rows) - 1
        p_a, p_b = float(cur.x[-1]), float(new.x[-1])
        for s, name, pt, ok in events:
            idx = rec.add(pt, s, st)
            p_s = float(pt.x[-1])  # at a fold the arc's extreme parameter lies between the steps
            sp_ = _special_from(name, sys, pt, idx, (min(p_a, p_b, p_s), max(p_a, p_b, p_s)), ok,
                                (rec.n_unstable(i_prev), unstable_count(sys, new.h)), st)
            if name in ("p_max", "p_min"):
                sp_.info["end"] = name
                special.append(sp_)
                stop_now = (Status.PARAM_BOUND, f"{Status.PARAM_BOUND.message} at p = {sp_.param:.12g}")
                break
            if name[:6] in ("q_max:", "q_min:", "y_max:", "y_min:"):
                coord = (problem.coord_names if name[0] == "q" else problem.output_names)[int(name[6:])]
                sp_.info["end"] = f"bound:{coord}"
                special.append(sp_)
                stop_now = (Status.STATE_BOUND, f"{Status.STATE_BOUND.message}: {coord} reached its "
                            f"bound at p = {sp_.param:.12g}")
                break
            special.append(sp_)
            if sp_.kind in ("slit_opening", "slit_closing") and not st.trace_inadmissible:
                q_b, _ = sys.split(new.x)
                if rec.rows[i_prev][4] and not sys.admissible(q_b, new.F_full, st.admissibility_tol):
                    stop_now = (Status.INADMISSIBLE, f"{Status.INADMISSIBLE.message} at "
                                f"{sp_.kind} of {problem.coord_names[sp_.coordinate]}, p = {sp_.param:.12g}")
                    break
            if stop is not None and stop(sp_):
                stop_now = (Status.KNOWN_POINT, f"{Status.KNOWN_POINT.message} ({sp_.kind} at p = "
                            f"{sp_.param:.12g})")
                break
        if stop_now is None and not st.trace_inadmissible and rec.rows[i_prev][4]:
            q_b, _ = sys.split(new.x)
            if not sys.admissible(q_b, new.F_full, st.admissibility_tol):
                # left the admissible set without a located event: at a start on an event point
                # the coordinate that is 0 there is not monitored in the first step
                stop_now = (Status.INADMISSIBLE, f"{Status.INADMISSIBLE.message} right after "
                            f"p = {cur.x[-1]:.12g}")
        if stop_now is not None:
            status, message = stop_now
            break
        rec.add(new, ds, st)
        # closed loop: back at the start, moving the same way
        if steps > 3 and sys.norm(new.x - pt0.x) < 0.5 * ds and sys.dot(new.tangent, t0) > 0.9:
            status = Status.CLOSED_LOOP
            message = f"{status.message} after {steps} steps"
            break
        if new.iterations < st.target_newton_iterations:
            ds = min(ds * st.grow, st.ds_max)
        elif new.iterations > st.target_newton_iterations:
            ds = max(ds * max(st.shrink, st.target_newton_iterations / new.iterations), st.ds_min)
        mon_prev = mon_new
        cur = new
    last_i = len(rec.rows) - 1
    if special[-1].index != last_i or special[-1].kind != "endpoint":
        q_l, p_l = sys.split(cur.x) if status not in (Status.PARAM_BOUND, Status.KNOWN_POINT,
                                                      Status.INADMISSIBLE, Status.STATE_BOUND) \
            else (None, None)
        if q_l is not None:
            r = rec.rows[last_i]
            special.append(SpecialPoint(kind="endpoint", param=r[0], state=r[1], tangent=r[9],
                                        index=last_i, bracket=(r[0], r[0]),
                                        n_unstable=(r[3], r[3]), stable=r[3] == 0, admissible=r[4],
                                        energy=r[2], outputs=dict(zip(problem.output_names,
                                                                      r[8].tolist())),
                                        info={"end": status.name.lower()}))
    return finish(status, message, rec, special)


def _singular_at(sys: ModeSystem, pt: _Point, rel_tol: float, scale: float) -> bool:
    """Whether the reduced Jacobian at a located branch point is (numerically) singular.

    Its smallest singular value, from the null vector's residual ``|J v|``, relative to
    ``scale`` (the largest Jacobian entry at the two steps that bracket the point). A genuine branch point located to 1e-10 in p gives 1e-10 or less; the
    edge of a Newton basin between two nearby branches gives the width of the gap between them
    (5e-7 for a beam with a 1e-5 EA lateral force).
    """
    J = sys.hessian(pt.h)
    if J.shape[0] == 0:
        return True
    v = null_vector(J)
    return float(np.linalg.norm(J @ v)) <= rel_tol * (scale or 1.0)


def unstable_count(sys: ModeSystem, h_values) -> int:
    """Unstable directions at a point of a mode: negative eigenvalues of the reduced Hessian.

    For residual problems (no energy): eigenvalues of ``F_q`` with negative real part
    (the flow ``dq/dt = -F``) when the problem says so, else -1 (unknown).
    """
    prob = sys.problem
    J = sys.hessian(h_values)
    if prob.is_gradient:
        return inertia(J)
    if getattr(prob, "stability", "unknown") == "jacobian":
        return int(np.count_nonzero(np.linalg.eigvals(J.toarray()).real < 0))
    return -1
