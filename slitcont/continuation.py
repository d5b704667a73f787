"""Continuation of equilibrium branches: pseudo-arclength (Keller) and natural parameter.

The equations continued are ``F(q, p) = 0`` restricted to the free coordinates
of one mode (closed unilateral coordinates held at 0), with ``x = (q_free, p)``.

Pseudo-arclength (:class:`PALC`) solves, from a point ``x_a`` with unit tangent
``t_a``, the bordered system

    F(x) = 0,    <t_a, x - x_a>_W - s = 0,

by Newton's method on ``M = [[F_q, F_p], [(W t_a)^T]]``, where
``<a, b>_W = (1 - w) a_q.b_q / n + w a_p b_p`` and ``w = settings.param_weight``.

One factorisation per point
---------------------------
Every Newton iterate factorises the free Hessian ``H = F_q`` once
(:func:`slitcont._linalg.factor`, symmetric ``L D L^T`` for an energy) and
solves ``M`` by block elimination (``w = H^{-1} F_p``, Schur complement
``delta``, iterative refinement). At the converged point the same factorisation
gives, with no further factorisation:

- the tangent ``t = (-w, 1) / delta`` (normalised; it keeps the direction of
  travel since ``(W t_a).t > 0``),
- the sign of ``det M = det(H) delta`` (the branch-point test function),
- the inertia of ``H`` (the number of unstable directions),
- null vectors for branch switching and the minimally augmented test function.

Events and verdicts
-------------------
Test functions are :class:`slitcont.events.Event` objects: folds (``t_p``),
branch points (sign of ``det M``), double branch points (the inertia changes by
two with no sign change), unilateral events (the multiplier of a closed
coordinate, the value of an open one), user values, window edges, physical
bounds and the problem's own test functions. Each crossing is located on the
arc between two accepted steps (Brent or bisection on the corrector's step
``s``) to ``settings.location_tol`` in ``p``.

A located branch point is accepted only if it is *verified*: the branch is
continuous across the final bracket (the corrected points at its ends are
closer than a few times its width, in the weighted norm: a scale-free test that
a step did not jump to a neighbouring branch), the inertia changes by an odd
number (the kernel dimension), and the minimally augmented test function
``g = -1 / (phi^T H^{-1} phi)`` changes sign across the step and is small at the
point relative to its values at the step's ends. A crossing that fails is a
branch jump: the step is retried shorter. After every step the engine checks
that the number of unstable directions changed only by the kernel dimensions
of the folds and branch points located in it; otherwise the step is retried
shorter, and if that cannot cure it the branch ends with status
``INCONSISTENT`` (never a silent diagram).

References
----------
Keller, H. B. (1977), Numerical solution of bifurcation and nonlinear
eigenvalue problems. Allgower, E. L. & Georg, K., Numerical Continuation
Methods (1990). Govaerts, W. (2000), Numerical Methods for Bifurcations of
Dynamical Equilibria, SIAM (minimally augmented systems, bordered solvers).
Doedel, E. et al., AUTO-07p manual.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np
import scipy.optimize as so

from ._linalg import Bordered, FactorizationError, factor, null_vector
from ._modes import ModeSystem
from .branch import Branch, ContinuationError, LocationStatus, SpecialPoint, Status
from .events import Event, EventKind
from .problem import ProblemError
from .settings import ContinuationSettings
from .stability import Stability, cone_stability, cone_stable, from_count

__all__ = ["PALC", "Natural", "continuation", "cone_stable", "cone_stability", "build_events"]

log = logging.getLogger("slitcont")


@dataclass
class _Point:
    """A converged point with what the engine needs about it."""

    x: np.ndarray          # (nf + 1,) free coordinates and parameter
    F_full: np.ndarray     # full residual (multipliers of closed coordinates)
    h: np.ndarray          # reduced Hessian nonzeros
    fp: np.ndarray         # dF/dp on the free coordinates
    fact: object           # the factorisation of H at x (None if H could not be factorised)
    iterations: int
    bordered: Bordered | None = None
    tangent: np.ndarray | None = None
    det_sign: int = 0
    singular: bool = False   # a start on a fold or branch point: its inertia is undefined

    @property
    def negative(self) -> int | None:
        """Negative eigenvalues of the reduced Hessian (None: unknown or not symmetric)."""
        if self.fact is None:
            return None
        return self.fact.negative


# ----------------------------------------------------------------------------- algorithms
def _newton_ok(it: int, last_dx: float, r: np.ndarray, st: ContinuationSettings,
               roundoff: bool = False) -> bool:
    """Newton has converged: the residual and the last update below ``newton_tol``.

    With ``roundoff`` (the pseudo-arclength corrector) also when the residual is at round-off (a
    thousand times below the tolerance) whatever the update: near a branch point the bordered
    matrix is nearly singular and amplifies round-off in the update along its kernel, which no
    iteration removes. Not at fixed parameter: there a tiny residual near a fold is no solution.
    """
    r_max = float(np.max(np.abs(r), initial=0.0))
    return it > 0 and r_max <= st.newton_tol and (
        last_dx <= st.newton_tol or (roundoff and r_max <= 1e-3 * st.newton_tol))


@dataclass(frozen=True)
class PALC:
    """Keller's pseudo-arclength continuation: passes folds, detects folds and branch points."""

    name: str = "palc"
    passes_folds = True

    def correct(self, sys: ModeSystem, x_a, t_a, s, st: ContinuationSettings, x0=None,
                value_only: bool = False) -> _Point | None:
        """Newton on ``F = 0, t_a^T W (x - x_a) = s`` from ``x0`` (default the predictor
        ``x_a + s t_a``). ``value_only``: the converged point is not factorised (``fact`` None;
        a trial of an event's location needs its state and residual only)."""
        wt = sys.weights * t_a
        x = x_a + s * t_a if x0 is None else np.array(x0, dtype=float)
        last_dx = math.inf
        sym = sys.problem.is_gradient
        for it in range(st.max_newton_iterations + 1):
            F, h, fp, Ff = sys.linearize(x)
            N = float(wt @ (x - x_a)) - s
            r = np.append(F, N)
            if not np.all(np.isfinite(r)):
                return None
            if value_only and _newton_ok(it, last_dx, r, st, roundoff=True):
                return _Point(x, Ff, h, fp, None, it)
            try:
                fact = sys.factor_hessian(h, sym)
                bd = Bordered.build(fact, fp, wt[:-1], wt[-1])
            except FactorizationError:
                # H exactly singular at this iterate (e.g. a step that lands on a fold): the
                # bordered matrix is regular there, so solve it directly this once
                fact, bd = None, None
            if _newton_ok(it, last_dx, r, st, roundoff=True):
                return _Point(x, Ff, h, fp, fact, it, bd)
            if it == st.max_newton_iterations:
                return None
            try:
                if bd is not None:
                    du, dp = bd.solve(-F, -N)
                    dx = np.append(du, dp)
                else:
                    dx = factor(sys.bordered(h, fp, wt)).solve(-r)
            except FactorizationError:
                return None
            if not np.all(np.isfinite(dx)):
                return None
            new_dx = float(np.max(np.abs(dx)))
            if it >= 2 and new_dx > 4 * last_dx:
                return None  # diverging
            x = x + dx
            last_dx = new_dx
        return None

    def finish(self, sys: ModeSystem, pt: _Point, t_ref) -> bool:
        """Tangent and determinant sign at a converged point, from its factorisation."""
        wt = sys.weights * t_ref
        if pt.bordered is None:
            try:
                lu = factor(sys.bordered(pt.h, pt.fp, wt))
            except FactorizationError:
                return False
            e = np.zeros(sys.nf + 1)
            e[-1] = 1.0
            t = lu.solve(e)
            pt.det_sign = lu.det_sign()
        else:
            bd = pt.bordered
            if bd.delta == 0:
                return False
            t = np.append(-bd.w, 1.0) / bd.delta
            pt.det_sign = bd.det_sign()
        nt = sys.norm(t)
        if not (np.isfinite(nt) and nt > 0):
            return False
        pt.tangent = t / nt
        return True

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

    def correct(self, sys: ModeSystem, x_a, t_a, s, st: ContinuationSettings, x0=None) -> _Point | None:
        direction = 1.0 if t_a[-1] >= 0 else -1.0
        if abs(t_a[-1]) < 1e-12:
            return None
        dudp = t_a[:-1] / t_a[-1]
        dp = direction * s
        x = np.append(x_a[:-1] + dp * dudp, x_a[-1] + dp)
        last_dx = math.inf
        sym = sys.problem.is_gradient
        for it in range(st.max_newton_iterations + 1):
            F, h, fp, Ff = sys.linearize(x)
            if not np.all(np.isfinite(F)):
                return None
            try:
                fact = sys.factor_hessian(h, sym)
            except FactorizationError:
                return None
            if _newton_ok(it, last_dx, F, st):
                return _Point(x, Ff, h, fp, fact, it)
            if it == st.max_newton_iterations:
                return None
            du = fact.solve(-F)
            if not np.all(np.isfinite(du)):
                return None
            new_dx = float(np.max(np.abs(du), initial=0.0))
            if it >= 2 and new_dx > 4 * last_dx:
                return None
            x = x.copy()
            x[:-1] += du
            last_dx = new_dx
        return None

    def finish(self, sys: ModeSystem, pt: _Point, t_ref) -> bool:
        if pt.fact is None:
            return False
        dudp = -pt.fact.solve(pt.fp)
        t = np.append(dudp, 1.0)
        t = t / sys.norm(t)
        if t_ref is not None and t_ref[-1] < 0:
            t = -t
        pt.tangent = t
        pt.det_sign = pt.fact.det_sign()
        return True

    def location_scale(self, sys: ModeSystem) -> float:
        return 1.0


# ----------------------------------------------------------------------------- start
def _initial_point(sys: ModeSystem, x0, st: ContinuationSettings, accept_as_is: bool) -> _Point | None:
    """Newton at fixed ``p`` from ``x0`` (or accept ``x0`` when it already solves F = 0).

    A start that solves the equations to ``newton_tol`` where the Jacobian is
    singular (a branch point, a fold) is accepted as it is: Newton cannot
    improve it there.
    """
    x = x0.copy()
    last_dx = math.inf
    sym = sys.problem.is_gradient
    for it in range(st.max_newton_iterations + 1):
        F, h, fp, Ff = sys.linearize(x)
        if not np.all(np.isfinite(F)):
            return None
        res = float(np.max(np.abs(F))) if len(F) else 0.0
        try:
            fact = sys.factor_hessian(h, sym)
        except FactorizationError:
            fact = None
        if res == 0.0 or (accept_as_is and res <= 100 * st.newton_tol) or _newton_ok(it, last_dx, F, st):
            return _Point(x, Ff, h, fp, fact, it)
        if it == st.max_newton_iterations:
            return None
        if fact is None:
            return _Point(x, Ff, h, fp, None, it) if res <= st.newton_tol else None
        du = fact.solve(-F)
        if not np.all(np.isfinite(du)):
            return None
        last_dx = float(np.max(np.abs(du))) if len(du) else 0.0
        x = x.copy()
        x[:-1] += du
    return None


def _initial_tangent(sys: ModeSystem, pt: _Point, direction: int) -> np.ndarray | None:
    """Tangent ``(-F_q^{-1} F_p, 1)`` normalised, oriented so that ``sign t_p = direction``."""
    if pt.fact is None:
        return None
    dudp = -pt.fact.solve(pt.fp)
    if not np.all(np.isfinite(dudp)):
        return None
    t = np.append(dudp, 1.0)
    t = t / sys.norm(t)
    return t * direction


# ----------------------------------------------------------------------------- stability
def point_stability(sys: ModeSystem, pt: _Point) -> Stability:
    """Three-way stability at a regular point of a mode, from the point's own factorisation."""
    prob = sys.problem
    if prob.is_gradient:
        if pt.fact is None:
            return Stability("unstable", None, "singular Hessian")
        neg = pt.fact.negative
        return from_count(neg, pt.fact.inertia_note)
    if prob.stability == "jacobian":
        return _jacobian_stability(sys, pt)
    return Stability("unknown", None, "a residual problem without a stability rule")


def _jacobian_stability(sys: ModeSystem, pt: _Point) -> Stability:
    from ._linalg import DENSE_LIMIT

    J = sys.hessian(pt.h)
    if J.shape[0] > 4 * DENSE_LIMIT:
        return Stability("unknown", None, f"eigenvalues of a {J.shape[0]}-dimensional non-symmetric Jacobian "
                         f"are not computed above {4 * DENSE_LIMIT}")
    n = int(np.count_nonzero(np.linalg.eigvals(J.toarray()).real < 0))
    return from_count(n)


def unstable_count(sys: ModeSystem, h_values) -> int:
    """Unstable directions at a point of a mode (-1: unknown). Kept for callers outside the engine."""
    try:
        fact = sys.factor_hessian(h_values, sys.problem.is_gradient)
    except FactorizationError:
        return -1
    st = point_stability(sys, _Point(np.zeros(1), np.zeros(0), h_values, np.zeros(0), fact, 0))
    return -1 if st.unstable is None else st.unstable


# ----------------------------------------------------------------------------- events
def _test_function(sys: ModeSystem, pt: _Point, phi: np.ndarray, psi: np.ndarray) -> float | None:
    """The minimally augmented singularity test function ``g = -1 / (psi^T H^{-1} phi)``."""
    if pt.fact is None:
        return 0.0
    try:
        y = pt.fact.solve(phi)
    except (FactorizationError, ValueError):
        return None
    d = float(psi @ y)
    if not np.isfinite(d):
        return None
    return -1.0 / d if d != 0 else math.inf


def build_events(sys: ModeSystem, alg, st: ContinuationSettings) -> list[Event]:
    """The events of one continuation run (see :mod:`slitcont.events`)."""
    prob = sys.problem
    ev: list[Event] = []
    if st.detect_folds and alg.passes_folds:
        ev.append(Event("fold", EventKind.FOLD, lambda pt: float(pt.tangent[-1])))
    if st.detect_branch_points:
        ev.append(Event("branch_point", EventKind.BRANCH_POINT, lambda pt: float(pt.det_sign),
                        locator="bisection", validator=_validate_branch_point))
        if prob.is_gradient:
            ev.append(Event("double_branch_point", EventKind.DOUBLE_BRANCH_POINT,
                            lambda pt: float(pt.negative) if pt.negative is not None else math.nan,
                            crossing="even_change", locator="bisection", validator=_validate_double))
    if st.detect_events and len(sys.uni):
        for k, i in enumerate(sys.uni):
            ev.append(Event(f"unilateral:{int(i)}", EventKind.UNILATERAL,
                            (lambda kk: lambda pt: float(sys.event_values(sys.split(pt.x)[0], pt.F_full)[kk]))(k),
                            coordinate=int(i)))
    for j, pu in enumerate(st.user_params):
        ev.append(Event(f"user:{j}", EventKind.USER, (lambda v: lambda pt: float(pt.x[-1]) - v)(pu),
                        target=float(pu)))
    ev.append(Event("p_max", EventKind.WINDOW, lambda pt: float(pt.x[-1]) - st.p_max, crossing="rising",
                    terminal=True, target=st.p_max, label="p_max"))
    ev.append(Event("p_min", EventKind.WINDOW, lambda pt: float(pt.x[-1]) - st.p_min, crossing="falling",
                    terminal=True, target=st.p_min, label="p_min"))
    for i, (lo, hi) in prob.bounds.items():
        name = prob.coord_names[i]
        ev.append(Event(f"bound:{name}:max", EventKind.BOUND,
                        (lambda ii, v: lambda pt: float(sys.split(pt.x)[0][ii]) - v)(i, hi), crossing="rising",
                        terminal=True, coordinate=i, label=f"bound:{name}"))
        ev.append(Event(f"bound:{name}:min", EventKind.BOUND,
                        (lambda ii, v: lambda pt: float(sys.split(pt.x)[0][ii]) - v)(i, lo), crossing="falling",
                        terminal=True, coordinate=i, label=f"bound:{name}"))
    for k, (lo, hi) in prob.output_bounds.items():
        name = prob.output_names[k]

        def out(kk, v):
            return lambda pt: float(prob.output_vector(*sys.split(pt.x))[kk]) - v
        ev.append(Event(f"bound:{name}:max", EventKind.BOUND, out(k, hi), crossing="rising", terminal=True,
                        label=f"bound:{name}"))
        ev.append(Event(f"bound:{name}:min", EventKind.BOUND, out(k, lo), crossing="falling", terminal=True,
                        label=f"bound:{name}"))
    for k, tname in enumerate(prob.test_names):
        ev.append(Event(f"test:{k}", EventKind.TEST,
                        (lambda kk: lambda pt: float(prob.test_values(*sys.split(pt.x))[kk]))(k), label=tname))
    return ev


# ----------------------------------------------------------------------------- location
class _Stepper:
    """Correct from ``x_a`` along ``t_a`` with step ``s`` and finish the point (cached).

    With ``hermite`` (locating a regular event inside a step already taken) the corrector starts
    from the cubic Hermite interpolation of the step's ends and tangents instead of the tangent
    predictor: its error is fourth order in the step, and Newton needs fewer iterations. The point
    it converges to is the same, to the corrector's tolerance. Not near a branch point (a known
    one or one being located): there the interpolant between two branches' points can lead Newton
    onto the other branch (measured: Brent on the test function then failed and bisection took
    over, 27 trials instead of 6)."""

    def __init__(self, sys, alg, st, start: _Point, t_a):
        self.sys, self.alg, self.st, self.start, self.x_a, self.t_a = sys, alg, st, start, start.x, t_a
        self.cache: dict[float, _Point | None] = {0.0: start}
        self.trials: dict[float, _Point] = {}            # value-only corrector results (:meth:`value`)
        self.end: tuple[float, _Point] | None = None    # the step taken: (s, its point)

    def _guess(self, s: float):
        if self.end is None or not isinstance(self.alg, PALC):
            return None
        s_b, b = self.end
        if not (0.0 < s < s_b) or b.tangent is None:
            return None
        t_b = b.tangent if self.sys.dot(b.tangent, self.t_a) >= 0.0 else -b.tangent
        w = s / s_b
        h00, h10, h01, h11 = 2 * w ** 3 - 3 * w ** 2 + 1, w ** 3 - 2 * w ** 2 + w, 3 * w ** 2 - 2 * w ** 3, w ** 3 - w ** 2
        return h00 * self.x_a + h10 * s_b * self.t_a + h01 * b.x + h11 * s_b * t_b

    def __call__(self, s: float, hermite: bool = False) -> _Point | None:
        if s in self.cache:
            return self.cache[s]
        trial = self.trials.pop(s, None)
        if trial is not None:       # a location's trial, converged: factorise it as the point it is
            pt = self._complete(trial)
        else:
            pt = self.alg.correct(self.sys, self.x_a, self.t_a, s, self.st,
                                  x0=self._guess(s) if hermite else None)
            if pt is not None and not self.alg.finish(self.sys, pt, self.t_a):
                pt = None
        self.cache[s] = pt
        if self.end is None and pt is not None:
            self.end = (s, pt)
        return pt

    def value(self, s: float, hermite: bool = False) -> _Point | None:
        """The corrected point at ``s`` for an event's value only: state and residual, not factorised
        (PALC; other algorithms and cached points as :meth:`__call__`)."""
        if s in self.cache or s in self.trials:
            return self.cache[s] if s in self.cache else self.trials[s]
        if not isinstance(self.alg, PALC) or self.end is None:
            return self(s, hermite)
        pt = self.alg.correct(self.sys, self.x_a, self.t_a, s, self.st,
                              x0=self._guess(s) if hermite else None, value_only=True)
        if pt is None:
            self.cache[s] = None
        else:
            self.trials[s] = pt
        return pt

    def _complete(self, pt: _Point) -> _Point | None:
        """A value-only trial made a point: the factorisation at its state, its tangent."""
        sys = self.sys
        wt = sys.weights * self.t_a
        try:
            pt.fact = sys.factor_hessian(pt.h, sys.problem.is_gradient)
            pt.bordered = Bordered.build(pt.fact, pt.fp, wt[:-1], wt[-1])
        except FactorizationError:
            pt.fact, pt.bordered = None, None
        return pt if self.alg.finish(sys, pt, self.t_a) else None


@dataclass
class _Located:
    """A located crossing: the point, its step, the bracket ends and whether it converged."""

    event: Event
    s: float
    point: _Point
    converged: bool
    lo: _Point | None = None
    hi: _Point | None = None
    info: dict = field(default_factory=dict)
    kernel: int = 0
    n_before: int | None = None
    n_after: int | None = None


def _locate(event: Event, stepper: _Stepper, s_b: float, g_a: float, g_b: float, scale: float,
            st: ContinuationSettings) -> _Located | None:
    """Locate the crossing of ``event`` on ``(0, s_b)``; a branch point gets the branch's tangent
    (:func:`_branch_tangent_at`)."""
    loc = _locate_crossing(event, stepper, s_b, g_a, g_b, scale, st)
    if loc is not None and event.kind in (EventKind.BRANCH_POINT, EventKind.DOUBLE_BRANCH_POINT):
        tangent = _branch_tangent_at(stepper, loc.s, s_b)
        if tangent is not None:
            loc.point = replace(loc.point, tangent=tangent)
    return loc


def _branch_tangent_at(stepper: _Stepper, s: float, s_b: float) -> np.ndarray | None:
    """The tangent of the branch being traced at its located branch point (arclength ``s`` of the
    step ``(0, s_b)``), interpolated between the step's regular ends.

    At a simple branch point ``[H F_p]`` has a two-dimensional kernel, so the bordered system that
    gives a point's tangent is singular there: solved at the located point it returns a mixture of
    the branch's tangent and the null vector (on a 2D beam, whose straight state moves with the
    strain, it was the null vector: cos 5e-4 with the tangents either side), which branch
    switching then takes for the known branch and retraces it."""
    sys = stepper.sys
    t_a = stepper.t_a
    end = stepper(s_b)
    if end is None or end.tangent is None or t_a is None or s_b == 0.0:
        return None
    t_b = end.tangent if sys.dot(end.tangent, t_a) >= 0.0 else -end.tangent
    w = min(max(s / s_b, 0.0), 1.0)
    t = (1.0 - w) * t_a + w * t_b
    n = sys.norm(t)
    return t / n if n > 0.0 and np.all(np.isfinite(t)) else None


def _locate_crossing(event: Event, stepper: _Stepper, s_b: float, g_a: float, g_b: float, scale: float,
                     st: ContinuationSettings) -> _Located | None:
    """Locate the crossing of ``event`` on ``(0, s_b)``."""
    xtol = st.location_tol / scale
    if event.target is not None:
        loc = _locate_target(event, stepper, s_b, st)
        if loc is not None:
            return loc
    if event.kind is EventKind.BRANCH_POINT:
        loc = _locate_by_test_function(event, stepper, s_b, xtol)
        if loc is not None:
            return loc
    if event.locator == "bisection":
        lo, hi = 0.0, s_b
        pt_lo, pt_hi = stepper(0.0), stepper(s_b)
        for _ in range(200):
            if (hi - lo) <= xtol:
                break
            mid = 0.5 * (lo + hi)
            pm = stepper(mid)
            if pm is None:
                return _Located(event, mid, pt_hi, False, pt_lo, pt_hi)
            if event.value(pm) == g_a:
                lo, pt_lo = mid, pm
            else:
                hi, pt_hi = mid, pm
        s = 0.5 * (lo + hi)
        pt = stepper(s)
        if pt is None:
            return _Located(event, hi, pt_hi, False, pt_lo, pt_hi)
        return _Located(event, s, pt, True, pt_lo, pt_hi)

    hermite = event.kind in (EventKind.UNILATERAL, EventKind.FOLD, EventKind.USER, EventKind.WINDOW,
                             EventKind.BOUND)

    # an event read off the state and residual needs no factorisation at a trial
    value_only = event.kind in (EventKind.UNILATERAL, EventKind.USER, EventKind.WINDOW, EventKind.BOUND)

    def g(s):
        if s == 0.0:
            return g_a
        pt = stepper.value(s, hermite) if value_only else stepper(s, hermite)
        if pt is None:
            raise _LocationFailed(s)
        return event.value(pt)

    try:
        s = so.brentq(g, 0.0, s_b, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=200)
    except (_LocationFailed, ValueError, RuntimeError) as err:
        # a value at round-off against the other end's (as at a start on the window's edge that is
        # also the event, where the re-solved step end has the other sign): the zero is that end
        for s_end, g_end, g_other in ((0.0, g_a, g_b), (s_b, g_b, g_a)):
            if abs(g_end) <= 1e-9 * abs(g_other):
                pt = stepper(s_end)
                if pt is not None:
                    return _Located(event, s_end, pt, True, info={"location": "at the step's end"})
        log.info("location of %s failed (%s): the step's end is kept as a guess", event.name, err)
        pt = stepper(s_b)
        return _Located(event, s_b, pt, False, info={"location": f"failed: {err}"}) if pt is not None else None
    pt = stepper(s)
    if pt is None:
        return None
    if event.target is not None:
        exact = _at_parameter(stepper.sys, stepper.alg, pt, float(event.target), st)
        if exact is not None:
            pt = exact
        return _Located(event, s, pt, True)
    # Brent converges to a sign change; a zero must also be small against the step's values
    gs = _safe_value(event, pt)
    if gs is None or abs(gs) > 1e-6 * max(abs(g_a), abs(g_b)):
        return _Located(event, s, pt, False,
                        info={"location": f"the monitored value jumps across the bracket ({g_a:.3e} -> "
                                          f"{gs if gs is None else f'{gs:.3e}'} -> {g_b:.3e}): not a zero"})
    return _Located(event, s, pt, True)


def _locate_by_test_function(event: Event, stepper: _Stepper, s_b: float, xtol: float) -> _Located | None:
    """A branch point located by Brent on the minimally augmented test function
    ``g(s) = -1 / (phi^T H(s)^{-1} phi)`` (``phi`` the null-vector estimate at the step's end),
    which is smooth along the arc and changes sign with the crossing eigenvalue; a handful of
    corrector calls where bisection on the determinant's sign needs some thirty. None when ``g``
    does not bracket the crossing (then the caller bisects)."""
    sys = stepper.sys
    a, b = stepper(0.0), stepper(s_b)
    if a is None or b is None or a.fact is None or b.fact is None:
        return None
    try:
        phi = null_vector(sys.hessian(b.h), fact=b.fact)
        psi = phi if sys.problem.is_gradient else null_vector(sys.hessian(b.h), transpose=True)
    except FactorizationError:
        return None

    def g(s):
        pt = stepper(s)
        if pt is None:
            raise _LocationFailed(s)
        v = _test_function(sys, pt, phi, psi)
        if v is None or not math.isfinite(v):
            raise _LocationFailed(s)
        return v

    try:
        ga, gb = g(0.0), g(s_b)
        if not ga * gb < 0:
            return None
        s = so.brentq(g, 0.0, s_b, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=100)
    except (_LocationFailed, ValueError, RuntimeError):
        return None
    lo_s, hi_s = max(0.0, s - xtol), min(s_b, s + xtol)
    lo, hi, pt = stepper(lo_s), stepper(hi_s), stepper(s)
    if lo is None or hi is None or pt is None:
        return None
    # the bracket must also bracket the determinant's sign change (else g's zero is another one)
    if event.value(lo) == event.value(hi):
        return None
    loc = _Located(event, s, pt, True, lo, hi)
    loc.info["s_lo"], loc.info["s_hi"] = lo_s, hi_s
    return loc


def _at_parameter(sys: ModeSystem, alg, pt: _Point, p: float, st) -> _Point | None:
    """The point of the branch at exactly ``p`` (Newton at fixed p from a nearby located point)."""
    x = pt.x.copy()
    x[-1] = p
    exact = _initial_point(sys, x, st, accept_as_is=False)
    if exact is None:
        return None
    if alg.passes_folds and exact.fact is not None:
        try:
            exact.bordered = Bordered.build(exact.fact, exact.fp, (sys.weights * pt.tangent)[:-1],
                                            (sys.weights * pt.tangent)[-1])
        except FactorizationError:
            exact.bordered = None
    if not alg.finish(sys, exact, pt.tangent):
        return None
    exact.iterations = pt.iterations
    return exact


def _locate_target(event: Event, stepper: _Stepper, s_b: float, st: ContinuationSettings) -> _Located | None:
    """The crossing of ``p = event.target`` on ``(0, s_b)`` without bracketing: the parameter is
    known, so the branch's point there is Newton at fixed ``p`` from the step's cubic Hermite
    interpolant at the ``p`` it reaches the target (a cubic's root, no corrector). Its arclength
    is that point's own, ``t_a^T W (x - x_a)``. None (Brent takes over) for natural continuation,
    when the fixed-``p`` Newton fails (a target at a fold) or lands off the step (another branch).
    """
    sys, target = stepper.sys, float(event.target)
    if stepper.end is None or not isinstance(stepper.alg, PALC) or stepper.t_a is None:
        return None
    s_full, b = stepper.end
    p_a, p_b = float(stepper.x_a[-1]), float(b.x[-1])
    if not 0.0 < s_b <= s_full or b.tangent is None or (p_a - target) * (p_b - target) > 0.0:
        return None

    def p_at(s: float) -> float:
        return float(stepper._guess(s)[-1]) if 0.0 < s < s_full else (p_a if s <= 0.0 else p_b)

    lo, hi = 0.0, s_b
    if (p_at(lo) - target) * (p_at(hi) - target) > 0.0:
        return None
    s_guess = lo if p_at(lo) == target else hi if p_at(hi) == target else so.brentq(
        lambda s: p_at(s) - target, lo, hi, xtol=1e-15 * max(s_full, 1e-300), maxiter=100)
    x0 = stepper._guess(s_guess) if 0.0 < s_guess < s_full else (stepper.x_a if s_guess <= 0.0 else b.x).copy()
    x0[-1] = target
    t_b = b.tangent if sys.dot(b.tangent, stepper.t_a) >= 0.0 else -b.tangent
    w = s_guess / s_full
    tangent = (1.0 - w) * stepper.t_a + w * t_b
    tangent = tangent / sys.norm(tangent)
    guess = _Point(x0, np.zeros(0), np.zeros(0), np.zeros(0), None, 0, tangent=tangent)
    exact = _at_parameter(sys, stepper.alg, guess, target, st)
    if exact is None:
        return None
    s_exact = float((sys.weights * stepper.t_a) @ (exact.x - stepper.x_a))
    if not (-1e-12 * s_full <= s_exact <= s_b + 1e-12 * s_full) or \
            sys.norm(exact.x - x0) > 0.1 * s_full + 1e3 * st.newton_tol:
        return None
    s_exact = min(max(s_exact, 0.0), s_b)
    stepper.cache.setdefault(s_exact, exact)
    return _Located(event, s_exact, exact, True)


class _LocationFailed(Exception):
    pass


def _continuous(sys: ModeSystem, a: _Point, b: _Point, ds: float, st: ContinuationSettings) -> bool:
    """The corrected points at the two ends of a bracket of width ``ds`` lie on one branch."""
    return sys.norm(b.x - a.x) <= 10.0 * ds + 1e3 * st.newton_tol


def _validate_branch_point(loc: _Located, cur: _Point, new: _Point, sys: ModeSystem,
                           st: ContinuationSettings) -> tuple[bool, str]:
    """A located sign change of det M is a branch point (module docstring), or a branch jump."""
    lo, hi, pt = loc.lo or cur, loc.hi or new, loc.point
    width = abs((loc.info.get("s_hi", 0.0)) - loc.info.get("s_lo", 0.0))
    gap = sys.norm(hi.x - lo.x)
    continuous = _continuous(sys, lo, hi, max(width, st.location_tol), st)
    n_lo, n_hi = lo.negative, hi.negative
    even = n_lo is not None and n_hi is not None and abs(n_hi - n_lo) % 2 == 0
    if (not continuous or even) and _pitchfork_vertex(cur, new, gap, sys):
        # approached along a pitchfork's bifurcating branch, the branch point is also this branch's
        # turning point in p (the parabola's vertex, where its inertia does not change and where the
        # corrector lands on either branch); the point is placed on the branch's located turning
        # point (see _place_vertices)
        loc.point = min((lo, hi), key=lambda q_: abs(q_.tangent[-1]))
        loc.kernel, loc.n_before, loc.n_after = 1, cur.negative, new.negative
        loc.info["vertex"] = f"a pitchfork approached along its bifurcating branch (gap {gap:.2e})"
        return True, ""
    if not continuous:
        return False, (f"the branch is not continuous across the bracket (gap {gap:.3e} in "
                       "the weighted norm): the step jumped to a neighbouring branch")
    if n_lo is not None and n_hi is not None:
        d = abs(n_hi - n_lo)
        if d % 2 == 0:
            return False, f"the inertia changes by {d} across the bracket (a branch point changes it by an odd number)"
        loc.kernel, loc.n_before, loc.n_after = d, n_lo, n_hi
    else:
        loc.kernel = 1
        loc.info["inertia"] = "unknown at the bracket ends"
    # the minimally augmented test function: small at the point, sign change across the step
    if pt.fact is not None:
        J = sys.hessian(pt.h)
        try:
            phi = null_vector(J, fact=pt.fact)
            psi = phi if sys.problem.is_gradient else null_vector(J, transpose=True)
        except FactorizationError as err:
            return False, f"no null vector at the located point ({err})"
        ga, gb, gm = (_test_function(sys, q, phi, psi) for q in (cur, new, pt))
        if None not in (ga, gb, gm):
            loc.info["test_function"] = [ga, gm, gb]
            big = max(abs(ga), abs(gb))
            if not (ga * gb < 0 and abs(gm) <= 1e-3 * big):
                return False, (f"the minimally augmented test function does not vanish there "
                               f"(g = {ga:.3e}, {gm:.3e}, {gb:.3e} at the step's start, the point, its end)")
    return True, ""


def _place_vertices(located: list[_Located]) -> None:
    """A pitchfork's vertex is this branch's turning point: where its fold was located in the same
    step (Brent on t_p along the branch), not where bisection saw the determinant flip (the
    corrector changes branches there, somewhere near the vertex)."""
    folds = [loc for loc in located if loc.event.kind is EventKind.FOLD]
    for loc in [v for v in located if "vertex" in v.info]:
        if not folds:
            loc.converged = False  # the bisection's flip is only near the vertex
            loc.info["location"] = "a pitchfork's vertex without a located turning point"
            continue
        # t_p jumps there by construction (the corrector changes branches), which is why Brent's
        # zero check called the fold a guess; its location along this branch is the vertex's
        f = min(folds, key=lambda f_: abs(f_.s - loc.s))
        loc.point, loc.s = f.point, f.s
        located.remove(f)
        folds.remove(f)


def _pitchfork_vertex(cur: _Point, new: _Point, gap: float, sys: ModeSystem) -> bool:
    """The step crossed a pitchfork along its bifurcating branch: the branch turns in p there (a
    sign change of t_p), keeps its inertia (both halves of a pitchfork's parabola are alike), and
    the bracket's two ends lie on two branches that meet (their gap is far below the step)."""
    if cur.tangent is None or new.tangent is None or cur.tangent[-1] * new.tangent[-1] >= 0:
        return False
    if cur.negative is None or cur.negative != new.negative:
        return False
    return gap <= 0.05 * sys.norm(new.x - cur.x)


def _validate_double(loc: _Located, cur: _Point, new: _Point, sys: ModeSystem,
                     st: ContinuationSettings) -> tuple[bool, str]:
    """A located even change of the inertia at one place: a double branch point (kernel 2k)."""
    lo, hi = loc.lo or cur, loc.hi or new
    if not _continuous(sys, lo, hi, st.location_tol, st):
        return False, "the branch is not continuous across the bracket (a branch jump)"
    if lo.negative is None or hi.negative is None:
        return False, "inertia unknown"
    d = abs(hi.negative - lo.negative)
    if d == 0 or d % 2:
        return False, f"the inertia changes by {d} there"
    loc.kernel, loc.n_before, loc.n_after = d, lo.negative, hi.negative
    return True, ""


# ----------------------------------------------------------------------------- recording
class _Recorder:
    """Accumulates the struct of arrays of a branch."""

    def __init__(self, sys: ModeSystem):
        self.sys = sys
        self.rows: list[tuple] = []

    def add(self, pt: _Point, step: float, st: ContinuationSettings, stability: Stability | None = None,
            at_event: int | None = None) -> int:
        sys = self.sys
        q, p = sys.split(pt.x)
        prob = sys.problem
        stab = stability if stability is not None else point_stability(sys, pt)
        n_unst = -1 if stab.unstable is None else stab.unstable
        adm = sys.admissible(q, pt.F_full, st.admissibility_tol, at_event)
        self.rows.append((p, q, prob.energy(q, p), n_unst, adm, sys.multipliers(pt.F_full),
                          pt.iterations, step, prob.output_vector(q, p), sys.embed_tangent(pt.tangent),
                          stab.verdict))
        return len(self.rows) - 1

    def n_unstable(self, i: int) -> int:
        return self.rows[i][3]

    def build(self, special, status: Status, message: str, problem, settings, algorithm,
              notes=()) -> Branch:
        r = self.rows
        n = self.sys.problem.n
        nu = len(self.sys.uni)
        col = lambda k: [row[k] for row in r]  # noqa: E731
        outs = np.array(col(8)).reshape(len(r), -1) if r else np.zeros((0, len(problem.output_names)))
        n_unstable = np.array(col(3), dtype=int)
        stability = np.array(col(10), dtype="<U8") if r else np.zeros(0, dtype="<U8")
        return Branch(
            param=np.array(col(0), dtype=float),
            state=np.array(col(1), dtype=float).reshape(len(r), n),
            energy=np.array(col(2), dtype=float),
            n_unstable=n_unstable,
            stable=stability == "stable",
            admissible=np.array(col(4), dtype=bool),
            multipliers=np.array(col(5), dtype=float).reshape(len(r), nu),
            newton_iterations=np.array(col(6), dtype=int),
            step=np.array(col(7), dtype=float),
            outputs={name: outs[:, k].copy() for k, name in enumerate(problem.output_names)},
            tangent=np.array(col(9), dtype=float).reshape(len(r), n + 1),
            mode=self.sys.mode, special_points=special, status=status, message=message,
            stability=stability, notes=list(notes), problem=problem, settings=settings, algorithm=algorithm)


_KIND = {EventKind.FOLD: "fold", EventKind.BRANCH_POINT: "branch_point",
         EventKind.DOUBLE_BRANCH_POINT: "branch_point", EventKind.USER: "user", EventKind.TEST: "user",
         EventKind.WINDOW: "endpoint", EventKind.BOUND: "endpoint"}


def _special_from(loc: _Located, sys: ModeSystem, index: int, bracket, n_unstable: tuple[int, int],
                  st: ContinuationSettings) -> SpecialPoint:
    ev, pt = loc.event, loc.point
    q, p = sys.split(pt.x)
    prob = sys.problem
    coordinate = ev.coordinate if ev.kind is EventKind.UNILATERAL else None
    if ev.kind is EventKind.UNILATERAL:
        kind = "slit_closing" if coordinate in sys.open else "slit_opening"
    else:
        kind = _KIND[ev.kind]
    kernel = loc.kernel if kind == "branch_point" else (1 if kind == "fold" else 0)
    if kind in ("fold", "branch_point"):
        lo = min(n_unstable) if min(n_unstable) >= 0 else None
        stability = Stability("unstable", lo, f"singular Hessian ({'fold' if kind == 'fold' else 'branch point'})")
    elif kind in ("slit_opening", "slit_closing") and prob.is_gradient:
        stability = cone_stability(prob, q, p, sys.mode, tol=max(1e-8, 1e3 * st.newton_tol))
    else:
        stability = point_stability(sys, pt)
    info = {"monitor": ev.name, **loc.info}
    if ev.kind is EventKind.TEST:
        info["test"] = ev.label
    if ev.kind is EventKind.DOUBLE_BRANCH_POINT:
        info["multiplicity"] = kernel
    return SpecialPoint(kind=kind, param=p, state=q, tangent=sys.embed_tangent(pt.tangent), index=index,
                        bracket=bracket, status=LocationStatus.CONVERGED if loc.converged else LocationStatus.GUESS,
                        kernel_dim=kernel, n_unstable=n_unstable, coordinate=coordinate,
                        stability=stability, admissible=sys.admissible(q, pt.F_full, st.admissibility_tol,
                                                                       coordinate),
                        energy=prob.energy(q, p), outputs=prob.outputs(q, p), info=info)


def _endpoint(sys, rec: _Recorder, i: int, problem, end: str) -> SpecialPoint:
    r = rec.rows[i]
    verdict = r[10]
    stab = Stability(verdict, None if r[3] < 0 else r[3], "")
    return SpecialPoint(kind="endpoint", param=r[0], state=r[1], tangent=r[9], index=i, bracket=(r[0], r[0]),
                        n_unstable=(r[3], r[3]), stability=stab, admissible=r[4], energy=r[2],
                        outputs=dict(zip(problem.output_names, r[8].tolist())), info={"end": end})


# ----------------------------------------------------------------------------- the driver
def continuation(problem, u0, p0, settings: ContinuationSettings | None = None, algorithm=None, *,
                 mode: Sequence[int] | None = None, tangent=None, throw: bool = True,
                 stop: Callable[[SpecialPoint], bool] | None = None,
                 start_kind: str | None = None, known: Sequence[SpecialPoint] = (),
                 known_radius: float = 1e-3) -> Branch:
    """Continue the branch of equilibria through ``(u0, p0)``.

    Parameters
    ----------
    problem
        A :class:`slitcont.interface.Problem` (an :class:`~slitcont.problem.EnergyProblem`,
        an assembled problem, ...).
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
    known, known_radius
        Points already located (e.g. a pitchfork left earlier along its crossing branch): when the
        branch passes within ``known_radius`` of one (weighted norm, relative to ``1 + |x|``) it
        ends there (status ``KNOWN_POINT``), its last row the known point itself. Approached along
        its bifurcating branch, a pitchfork is a turning point in ``p`` where the corrector cannot
        tell the two branches apart; the known point is exact.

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
        cs = np.asarray(problem.coordinate_scale)
        for i in uni:  # a located event leaves a closing coordinate at round-off, not exactly 0
            if i not in mode and abs(q0[i]) <= 1e3 * st.admissibility_tol * cs[i]:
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
    notes: list[str] = []

    def finish(status: Status, message: str, rec, special) -> Branch:
        br = rec.build(special, status, message, problem, st, alg, notes)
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
    # det sign at the start: from the bordered matrix (PALC) or H (natural)
    start_det_known = True
    try:
        if alg.passes_folds:
            if pt0.fact is not None:
                pt0.bordered = Bordered.build(pt0.fact, pt0.fp, (sys.weights * t0)[:-1], (sys.weights * t0)[-1])
                pt0.det_sign = pt0.bordered.det_sign()
            else:
                pt0.det_sign = factor(sys.bordered(pt0.h, pt0.fp, sys.weights * t0)).det_sign()
        elif pt0.fact is not None:
            pt0.det_sign = pt0.fact.det_sign()
        else:
            start_det_known = False
    except FactorizationError:
        start_det_known = False
    start_stab = point_stability(sys, pt0)
    if t_given is not None and start_kind in ("branch_point", "fold"):
        start_stab = Stability("unstable", start_stab.unstable, f"singular Hessian ({start_kind})") \
            if start_stab.verdict != "unknown" else start_stab
    i0 = rec.add(pt0, 0.0, st, start_stab)
    special = [SpecialPoint(kind="endpoint", param=p0, state=sys.embed(pt0.x[:-1]),
                            tangent=sys.embed_tangent(t0), index=i0, bracket=(p0, p0),
                            n_unstable=(rec.n_unstable(i0),) * 2, stability=start_stab,
                            admissible=rec.rows[i0][4], energy=rec.rows[i0][2],
                            outputs=problem.outputs(sys.embed(pt0.x[:-1]), p0),
                            info={"end": "start"})]
    events = build_events(sys, alg, st)
    known_pts = []
    for k, kp in enumerate(known):
        xk = sys.pack(np.asarray(kp.state, dtype=float), float(kp.param))
        known_pts.append((kp, xk))
        events.append(Event(f"known:{k}", EventKind.KNOWN,
                            (lambda x_: lambda pt: sys.dot(pt.tangent, x_ - pt.x))(xk), crossing="falling",
                            terminal=True, label=f"known:{k}"))
    values_prev: dict[str, float | None] = {e.name: _safe_value(e, pt0) for e in events}
    # At a start on a special point (given tangent) some monitors are ill-defined: the sign of
    # det at a branch point, the inertia at a singular point, and the unilateral value that is
    # exactly 0 at its own event.
    singular_start = t_given is not None and start_kind in ("branch_point", "fold")
    pt0.singular = singular_start
    if not start_det_known or (t_given is not None and start_kind == "branch_point"):
        values_prev["branch_point"] = None
        if not start_det_known and start_kind != "branch_point":
            notes.append(f"the determinant is singular at the start p = {p0:.12g}: a branch point "
                         "inside the first step cannot be detected; branch points are monitored from "
                         "the first step on")
    if singular_start or pt0.fact is None:
        values_prev["double_branch_point"] = None
    for e in events:
        if e.kind is EventKind.UNILATERAL and t_given is not None:
            k = list(sys.uni).index(e.coordinate)
            if abs(values_prev[e.name]) <= 1e3 * st.admissibility_tol * sys.event_scale[k]:
                values_prev[e.name] = None
    # the bifurcating tangent of a pitchfork has t_p = 0 up to the branching equation's accuracy (on
    # the 2D beam 2.5e-5 of the unit tangent, of either sign): the fold test's sign at such a start is
    # round-off, and taking it located a "fold" at the start's own vertex; the first step decides it
    vertex_tol = 1e-4 if start_kind == "branch_point" else 1e-8
    if t_given is not None and abs(values_prev.get("fold") or 1.0) <= vertex_tol:
        values_prev["fold"] = None
    # the run-time verdict check needs every event that changes the inertia to be monitored
    check_inertia = st.detect_branch_points and (st.detect_folds or not alg.passes_folds)
    if problem.is_gradient and not check_inertia:
        notes.append("the unstable count is not checked against located folds and branch points: "
                     "their detection is off")
    scale = alg.location_scale(sys)
    cur, ds, steps = pt0, st.ds, 0
    status, message = Status.MAX_STEPS, Status.MAX_STEPS.message
    violation: str | None = None
    while True:
        if steps >= st.max_steps:
            status = Status.MAX_STEPS
            message = f"{status.message} ({st.max_steps}) at p = {cur.x[-1]:.12g}"
            break
        stepper = _Stepper(sys, alg, st, cur, cur.tangent)
        new = stepper(ds)
        rejected = ""
        located: list[_Located] = []
        if new is not None:
            cosang = sys.dot(new.tangent, cur.tangent)
            dist = sys.norm(new.x - cur.x)
            # PALC's step is arclength: a corrected point much farther away jumped branches
            if alg.passes_folds and dist > 2.0 * ds + 1e-14:
                rejected = "the corrector landed far from the predictor (a branch jump)"
            elif cosang < math.cos(st.max_angle):
                rejected = "the tangent turned too fast"
        reached = None
        if new is not None and not rejected:
            values_new = {e.name: _safe_value(e, new) for e in events}
            # a terminal event (a known point reached, a window edge, a bound) ends the branch: the
            # step is cut at the first one, and the other events are looked for before it only
            step_end, s_end = new, ds
            first_terminal = None
            for e in events:
                if not e.terminal:
                    continue
                a, b = values_prev.get(e.name), values_new[e.name]
                if a is None or b is None or not e.crossed(a, b):
                    continue
                loc = _locate(e, stepper, ds, a, b, scale, st)
                if loc is None:
                    continue
                if e.kind is EventKind.KNOWN:
                    kp, xk = known_pts[int(e.name.split(":")[1])]
                    if sys.norm(xk - loc.point.x) > known_radius * (1.0 + sys.norm(xk)):
                        continue  # passed it at a distance: not reached
                    if reached is None or loc.s < reached[0].s:
                        reached = (loc, kp, xk)
                elif first_terminal is None or loc.s < first_terminal.s:
                    first_terminal = loc
            if reached is not None and first_terminal is not None and first_terminal.s < reached[0].s:
                reached = None
            if reached is not None:
                step_end, s_end = reached[0].point, reached[0].s
            elif first_terminal is not None:
                located.append(first_terminal)
                step_end, s_end = first_terminal.point, first_terminal.s
            if step_end is not new:
                values_new = {e.name: _safe_value(e, step_end) for e in events}
            for e in events:
                if e.terminal:
                    continue
                a, b = values_prev.get(e.name), values_new[e.name]
                if a is None or b is None:
                    continue
                if not e.crossed(a, b):
                    # a slit event exactly where a terminal event cut the step (at zero load every
                    # multiplier vanishes on the window's edge): it is there, not beyond
                    if step_end is not new and e.kind is EventKind.UNILATERAL:
                        k = list(sys.uni).index(e.coordinate)
                        zero = 1e3 * st.admissibility_tol * sys.event_scale[k]
                        if abs(b) <= zero < abs(a):
                            located.append(_Located(e, s_end, step_end, True))
                    continue
                loc = _locate(e, stepper, s_end, a, b, scale, st)
                if loc is None:
                    continue
                if e.locator == "bisection" and "s_lo" not in loc.info:
                    loc.info["s_lo"], loc.info["s_hi"] = _bracket_steps(stepper, loc)
                if e.validator is not None and loc.converged:
                    ok, why = e.validator(loc, cur, step_end, sys, st)
                    if not ok:
                        if e.kind is EventKind.DOUBLE_BRANCH_POINT and "branch jump" not in why:
                            continue  # the even change is explained by simple events in this step
                        rejected = f"{e.name} at p ~ {float(loc.point.x[-1]):.12g} rejected: {why}"
                        break
                elif e.validator is not None:
                    # the corrector failed inside the bracket: the edge of a Newton basin between two
                    # branches, not a located branch point; retry the step shorter
                    rejected = (f"{e.name} near p ~ {float(loc.point.x[-1]):.12g}: the corrector failed "
                                "inside the bracket (a branch jump)")
                    break
                located.append(loc)
            _place_vertices(located)
            if not rejected and check_inertia:
                rejected = _check_inertia(cur, step_end, located, sys)
                if rejected and ds * st.shrink < st.ds_min:
                    # the step cannot be shortened further: keep it, and say so on the branch
                    violation = f"{rejected} (p = {cur.x[-1]:.12g} .. {new.x[-1]:.12g})"
                    notes.append(violation)
                    rejected = ""
        if new is None or rejected:
            ds *= st.shrink
            if ds < st.ds_min:
                status = Status.MIN_STEP
                why = rejected or f"|q| = {np.linalg.norm(cur.x[:-1]):.6g}, mode {sys.mode}"
                message = f"{status.message}; last point p = {cur.x[-1]:.12g}, {why}"
                break
            if rejected:
                log.debug("step rejected: %s", rejected)
            continue
        steps += 1
        if reached is not None:
            loc_k, kp, xk = reached
            new = loc_k.point
            # a fold (or branch point) located at the known point itself is that point: a pitchfork
            # approached along its bifurcating branch is a turning point in p, located a round-off
            # before the known point's own crossing (measured: a dual-slit rod, 4e-9 in the weighted
            # norm); taken as a fold it ended the protocol's walk there instead of on the known point
            located = [loc for loc in located if loc.s <= loc_k.s and not (
                loc.event.kind in (EventKind.FOLD, EventKind.BRANCH_POINT) and
                sys.norm(xk - loc.point.x) <= known_radius * (1.0 + sys.norm(xk)))]
        stop_now = None
        i_prev = len(rec.rows) - 1
        p_a, p_b = float(cur.x[-1]), float(new.x[-1])
        located.sort(key=lambda loc: (loc.s, loc.event.terminal))  # at one place, the event before the end
        n_new = point_stability(sys, new)
        for loc in located:
            p_s = float(loc.point.x[-1])  # at a fold the arc's extreme parameter lies between the steps
            nb = loc.n_before if loc.n_before is not None else rec.n_unstable(i_prev)
            na = loc.n_after if loc.n_after is not None else (n_new.unstable if n_new.unstable is not None else -1)
            if loc.event.kind is EventKind.FOLD:
                nb, na = rec.n_unstable(i_prev), (n_new.unstable if n_new.unstable is not None else -1)
            stab = None
            if loc.event.kind in (EventKind.FOLD, EventKind.BRANCH_POINT, EventKind.DOUBLE_BRANCH_POINT):
                stab = Stability("unstable", min(nb, na) if min(nb, na) >= 0 else None, "singular Hessian")
            if loc.s == 0.0 and loc.point is cur:
                # located at the step's start (its value there at round-off against the step's end):
                # the event is at the point already recorded, not a second point with step 0
                idx = i_prev
            else:
                idx = rec.add(loc.point, loc.s, st, stab,
                              loc.event.coordinate if loc.event.kind is EventKind.UNILATERAL else None)
            sp_ = _special_from(loc, sys, idx, (min(p_a, p_b, p_s), max(p_a, p_b, p_s)), (nb, na), st)
            if loc.event.kind is EventKind.WINDOW:
                sp_.info["end"] = loc.event.name
                special.append(sp_)
                stop_now = (Status.PARAM_BOUND, f"{Status.PARAM_BOUND.message} at p = {sp_.param:.12g}")
                break
            if loc.event.kind is EventKind.BOUND:
                coord = loc.event.label.split(":", 1)[1]
                sp_.info["end"] = loc.event.label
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
        if stop_now is None and reached is not None:
            # end on the known point itself: its located state, not the corrector's approach to it
            loc_k, kp, _ = reached
            idx = rec.add(loc_k.point, loc_k.s, st)
            q_k = np.asarray(kp.state, dtype=float)
            F_k = problem.residual(q_k, float(kp.param))
            r = list(rec.rows[idx])
            r[0], r[1], r[2] = float(kp.param), q_k, problem.energy(q_k, float(kp.param))
            r[3], r[10] = min(kp.n_unstable) if min(kp.n_unstable) >= 0 else -1, "unstable"
            r[5], r[8] = sys.multipliers(F_k), problem.output_vector(q_k, float(kp.param))
            rec.rows[idx] = tuple(r)
            # the known point as it was located (its tangent is that of the branch it was located on)
            sp_k = SpecialPoint(kind=kp.kind, param=float(kp.param), state=q_k, tangent=np.asarray(kp.tangent),
                index=idx, bracket=(float(kp.param), float(kp.param)),
                status=kp.status, kernel_dim=kp.kernel_dim, n_unstable=tuple(kp.n_unstable),
                stability=kp.stability, admissible=kp.admissible, energy=kp.energy, outputs=dict(kp.outputs),
                info={**kp.info, "reached": "a point located before (known)", "monitor": loc_k.event.name})
            special.append(sp_k)
            stop_now = (Status.KNOWN_POINT, f"{Status.KNOWN_POINT.message} ({kp.kind} at p = {kp.param:.12g}, "
                        "reached as a known point)")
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
        rec.add(new, ds, st, n_new)
        # closed loop: back at the start, moving the same way
        if steps > 3 and sys.norm(new.x - pt0.x) < 0.5 * ds and sys.dot(new.tangent, t0) > 0.9:
            status = Status.CLOSED_LOOP
            message = f"{status.message} after {steps} steps"
            break
        if new.iterations < st.target_newton_iterations:
            ds = min(ds * st.grow, st.ds_max)
        elif new.iterations > st.target_newton_iterations:
            ds = max(ds * max(st.shrink, st.target_newton_iterations / new.iterations), st.ds_min)
        values_prev = values_new
        cur = new
    last_i = len(rec.rows) - 1
    if special[-1].index != last_i or special[-1].kind != "endpoint":
        if status not in (Status.PARAM_BOUND, Status.KNOWN_POINT, Status.INADMISSIBLE, Status.STATE_BOUND):
            special.append(_endpoint(sys, rec, last_i, problem, status.name.lower()))
    if violation is not None and status.success:
        message = f"{Status.INCONSISTENT.message}: {violation}; the branch ended: {message}"
        status = Status.INCONSISTENT
    return finish(status, message, rec, special)


def _safe_value(e: Event, pt: _Point) -> float | None:
    try:
        v = e.value(pt)
    except (FactorizationError, ValueError, ZeroDivisionError):
        return None
    return v if v is not None and math.isfinite(v) else None


def _bracket_steps(stepper: _Stepper, loc: _Located) -> tuple[float, float]:
    """The corrector steps of a bisection's bracket ends (for the continuity test)."""
    inv = {id(v): s for s, v in stepper.cache.items() if v is not None}
    return inv.get(id(loc.lo), 0.0), inv.get(id(loc.hi), 0.0)


def _check_inertia(cur: _Point, new: _Point, located: list[_Located], sys: ModeSystem) -> str:
    """'' if the unstable count changed only by the located folds and branch points, else why not.

    A fold changes the count by one (either way); a branch point by the change measured across its
    bracket (its kernel dimension). Counts that are unknown are not checked.
    """
    if not sys.problem.is_gradient or cur.singular:
        return ""
    a, b = cur.negative, new.negative
    if a is None or b is None:
        return ""
    rest = b - a
    free = 0  # located events whose change is not known: each may account for its kernel
    for loc in located:
        if loc.event.kind is EventKind.FOLD:
            free += 1
        elif loc.event.kind in (EventKind.BRANCH_POINT, EventKind.DOUBLE_BRANCH_POINT):
            if loc.n_before is not None and loc.n_after is not None:
                rest -= loc.n_after - loc.n_before
            else:
                free += max(loc.kernel, 1)
    # at a pitchfork's vertex the branch also turns in p without changing its inertia
    vertex = any("vertex" in loc.info for loc in located)
    if abs(rest) <= free and (vertex or (free - abs(rest)) % 2 == 0):
        return ""
    n_bp = sum(1 for loc in located if loc.event.kind in (EventKind.BRANCH_POINT, EventKind.DOUBLE_BRANCH_POINT))
    n_f = sum(1 for loc in located if loc.event.kind is EventKind.FOLD)
    return (f"the unstable count changed from {a} to {b} with {n_f} fold(s) and {n_bp} branch point(s) "
            "located in the step")
