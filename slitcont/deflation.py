"""Deflation: find solutions Newton's method would not, and the branches no path reaches.

Deflated Newton (Farrell, Beentjes & Birkisson 2016) solves ``M(q) F(q) = 0``
with the deflation operator

    M(q) = prod_j ( 1 / ||q - r_j||^power + shift ),

over the known solutions ``r_j`` at the same parameter, so Newton cannot
converge to them again. Its step is the undeflated Newton step ``d`` scaled:
with ``g = grad log M``, the deflated step is ``d / (1 - g.d)`` (the
Sherman-Morrison form of the deflated Jacobian ``M F_q + F (grad M)^T``).

In a problem with unilateral coordinates each *mode* (set of open ones) is a
smooth system; :func:`find_solutions` searches the modes of its guesses first
and widens to modes that differ by one coordinate only from modes that gave
new solutions (no blind enumeration of all 2^k modes), up to a budget; it says
which modes it searched.

:func:`deflated_continuation` steps the parameter over a grid. At each value
the solutions on the branches already traced are deflated, new ones are sought
from the previous value's solutions and from seeded guesses, and every new
solution starts a branch traced both ways (with :func:`~slitcont.explore.explore`,
so branch points and mode events on it are followed too).

References
----------
Farrell, P. E., Beentjes, C. H. L. & Birkisson, A. (2016), The computation of
disconnected bifurcation diagrams, arXiv:1603.00809; Farrell, Birkisson & Funke
(2015), Deflation techniques for finding distinct solutions of nonlinear PDEs,
SIAM J. Sci. Comput. 37, A2026.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

import numpy as np

from ._linalg import FactorizationError, factor
from ._modes import ModeSystem
from .explore import Exploration, explore
from .settings import ContinuationSettings, SettingsError

__all__ = ["DeflationSettings", "Solution", "SolutionSet", "deflated_newton", "find_solutions",
           "deflated_continuation", "solutions_on_branches"]

log = logging.getLogger("slitcont")


@dataclass(frozen=True)
class DeflationSettings:
    """Settings of deflated Newton and of the mode search.

    Attributes
    ----------
    power, shift
        The deflation operator's power ``p`` and shift ``sigma`` (defaults 2 and 1).
    tol
        Newton converges when the max-norm of the residual and of the step are below it.
    max_iterations
        Newton iterations per attempt.
    max_solutions_per_guess
        How many distinct solutions one guess may yield (each found one is deflated
        and Newton restarts from the same guess).
    max_norm
        A Newton iterate larger than this is taken as divergence to infinity.
    duplicate_tol
        Two solutions closer than this (max-norm of the state) are one point; a new
        solution this close to a traced branch is on that branch.
    max_modes
        Budget of modes the search may visit.
    open_guess
        Value given to a closed unilateral coordinate when a guess is moved into a
        mode where that coordinate is open.
    """

    power: float = 2.0
    shift: float = 1.0
    tol: float = 1e-10
    max_iterations: int = 60
    max_solutions_per_guess: int = 6
    max_norm: float = 1e6
    duplicate_tol: float = 1e-6
    max_modes: int = 64
    open_guess: float = 0.1

    def __post_init__(self):
        for name in ("power", "tol", "max_norm", "duplicate_tol", "open_guess"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise SettingsError(f"DeflationSettings.{name} = {v!r} is invalid: allowed a finite number > 0")
        if not (isinstance(self.shift, (int, float)) and math.isfinite(self.shift) and self.shift >= 0):
            raise SettingsError(f"DeflationSettings.shift = {self.shift!r} is invalid: allowed a finite "
                                "number >= 0")
        for name in ("max_iterations", "max_solutions_per_guess", "max_modes"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
                raise SettingsError(f"DeflationSettings.{name} = {v!r} is invalid: allowed an integer >= 1")


@dataclass
class Solution:
    """An equilibrium at one parameter value, in one mode."""

    state: np.ndarray
    param: float
    mode: tuple[int, ...]
    admissible: bool
    residual: float


@dataclass
class SolutionSet:
    """What :func:`find_solutions` found and where it looked."""

    solutions: list[Solution]
    modes_searched: list[tuple[int, ...]]
    budget_exhausted: bool = False

    def admissible(self) -> list[Solution]:
        return [s for s in self.solutions if s.admissible]


def _log_deflation_gradient(u: np.ndarray, known: Sequence[np.ndarray], power: float,
                            shift: float) -> np.ndarray:
    """``grad log M(u)`` for ``M = prod_j (||u - r_j||^-power + shift)``."""
    g = np.zeros_like(u)
    for r in known:
        e = u - r
        d2 = float(e @ e)
        if d2 == 0.0:
            return np.full_like(u, np.inf)
        # -power d^(-power-2) / (d^-power + shift), written without d^-power (overflows near r_j)
        g += (-power / (d2 * (1.0 + shift * d2 ** (0.5 * power)))) * e
    return g


def deflated_newton(sys: ModeSystem, q_guess: np.ndarray, p: float, known: Sequence[np.ndarray],
                    settings: DeflationSettings = DeflationSettings()) -> np.ndarray | None:
    """Newton on ``M(q) F_free(q, p) = 0`` in the mode of ``sys``; the full state, or None.

    ``known`` are full coordinate vectors; distances are taken on the free
    coordinates of the mode (closed ones are 0 here).
    """
    u = q_guess[sys.free].astype(float).copy()
    known_free = [r[sys.free] for r in known]
    x = np.append(u, p)
    for _ in range(settings.max_iterations):
        F, h, fp, Ff = sys.linearize(x)
        if not np.all(np.isfinite(F)):
            return None
        if len(F) == 0:
            return sys.embed(x[:-1])
        try:
            d = -factor(sys.hessian(h), symmetric=sys.problem.is_gradient).solve(F)
        except FactorizationError:
            return None
        if not np.all(np.isfinite(d)):
            return None
        g = _log_deflation_gradient(x[:-1], known_free, settings.power, settings.shift) \
            if known_free else None
        if g is not None:
            if not np.all(np.isfinite(g)):
                return None  # sitting on a known solution
            denom = 1.0 - float(g @ d)
            if abs(denom) < 1e-14:
                return None
            d = d / denom
        x = x.copy()
        x[:-1] += d
        if np.max(np.abs(x[:-1]), initial=0.0) > settings.max_norm:
            return None
        step = float(np.max(np.abs(d)))
        if step <= settings.tol:
            F2 = sys.linearize(x)[0]
            if np.max(np.abs(F2), initial=0.0) <= max(settings.tol, 1e-12):
                return sys.embed(x[:-1])
    return None


def _neighbours(mode: tuple[int, ...], uni: Sequence[int]) -> list[tuple[int, ...]]:
    out = []
    for i in uni:
        m = set(mode) ^ {i}
        out.append(tuple(sorted(m)))
    return out


def _mode_of(q: np.ndarray, uni: Sequence[int]) -> tuple[int, ...]:
    return tuple(i for i in uni if q[i] > 0)


def _into_mode(q: np.ndarray, mode: tuple[int, ...], uni: Sequence[int], open_guess: float) -> np.ndarray:
    g = np.array(q, dtype=float)
    for i in uni:
        if i in mode:
            if g[i] <= 0:
                g[i] = open_guess
        else:
            g[i] = 0.0
    return g


def _within_bounds(problem, q: np.ndarray, p: float) -> bool:
    """Inside the problem's physical range (coordinate and output bounds)."""
    if any(not lo <= q[i] <= hi for i, (lo, hi) in getattr(problem, "bounds", {}).items()):
        return False
    ob = getattr(problem, "output_bounds", {})
    if ob:
        y = problem.output_vector(q, p)
        return all(lo <= y[k] <= hi for k, (lo, hi) in ob.items())
    return True


def _solves_mode(problem, sys: ModeSystem, r: np.ndarray, p: float, tol: float = 1e-8) -> bool:
    if len(sys.closed_idx) and np.max(np.abs(r[sys.closed_idx])) > tol:
        return False
    F = problem.residual(r, p)
    return bool(np.max(np.abs(F[sys.free]), initial=0.0) <= tol)


def find_solutions(problem, p: float, guesses: Iterable, known: Sequence[np.ndarray] = (),
                   settings: DeflationSettings = DeflationSettings(), modes=None,
                   param_weight: float = 0.5, admissibility_tol: float = 1e-9) -> SolutionSet:
    """All solutions deflated Newton finds at parameter ``p`` from ``guesses``.

    Parameters
    ----------
    guesses
        Full state vectors, or ``(state, mode)`` pairs.
    known
        Solutions already known at ``p`` (full states): deflated, not returned.
    modes
        The modes to search; default: the modes of the guesses and of the known
        solutions, widened one coordinate at a time from every mode that gave a
        new solution, until a layer gives none or ``settings.max_modes`` is reached.
    """
    uni = list(problem.unilateral)
    pairs = []
    for g in guesses:
        if isinstance(g, tuple) and len(g) == 2 and not np.isscalar(g[1]):
            q, m = g
            pairs.append((problem.check_state(q, "guess"), tuple(sorted(m)) if m is not None else None))
        else:
            q = problem.check_state(g, "guess")
            pairs.append((q, None))
    if not pairs:
        raise ValueError("find_solutions needs at least one guess")
    pts = [np.asarray(r, dtype=float) for r in known]
    found: list[Solution] = []
    fixed_modes = modes is not None
    layer = [tuple(sorted(m)) for m in modes] if fixed_modes else []
    if not fixed_modes:
        for q, m in pairs:
            mm = m if m is not None else _mode_of(q, uni)
            if mm not in layer:
                layer.append(mm)
        for r in pts:
            mm = _mode_of(r, uni)
            if mm not in layer:
                layer.append(mm)
    searched: list[tuple[int, ...]] = []
    exhausted = False
    systems: dict[tuple[int, ...], ModeSystem] = {}
    while layer:
        productive = []
        for mode in layer:
            if len(searched) >= settings.max_modes:
                exhausted = True
                break
            searched.append(mode)
            sys = systems.setdefault(mode, ModeSystem(problem, mode, param_weight))
            n_before = len(found)
            # deflate only the known points that solve this mode's equations (others cannot
            # attract Newton here, and deflating them would only distort the iteration)
            local = [r for r in pts if _solves_mode(problem, sys, r, p)]
            for q, _ in pairs:
                guess = _into_mode(q, mode, uni, settings.open_guess)
                for _ in range(settings.max_solutions_per_guess):
                    sol = deflated_newton(sys, guess, p, local, settings)
                    if sol is None:
                        break
                    if any(np.max(np.abs(sol - r)) <= settings.duplicate_tol for r in pts):
                        break  # converged onto a known point anyway (deflation too weak)
                    if not _within_bounds(problem, sol, p):
                        pts.append(sol)  # outside the physical range: deflate it, do not report it
                        local.append(sol)
                        continue
                    F = problem.residual(sol, p)
                    adm = sys.admissible(sol, F, admissibility_tol)
                    found.append(Solution(sol, p, mode, adm, float(np.max(np.abs(F[sys.free]),
                                                                          initial=0.0))))
                    pts.append(sol)
                    local.append(sol)
            if len(found) > n_before:
                productive.append(mode)
        if exhausted or fixed_modes:
            break
        nxt = []
        for mode in productive:
            for nb in _neighbours(mode, uni):
                if nb not in searched and nb not in nxt:
                    nxt.append(nb)
        layer = nxt
    return SolutionSet(found, searched, exhausted)


def solutions_on_branches(branches, p: float, settings: ContinuationSettings,
                          failures: list[str] | None = None) -> list[np.ndarray]:
    """The states where the traced branches cross parameter ``p`` (refined by Newton at fixed p).

    A crossing where Newton does not converge is left out (its interpolated state is not a
    solution, and deflating it would distort the search); it is reported in ``failures``.
    """
    from .continuation import _initial_point

    out = []
    for br in branches:
        if len(br) < 2:
            continue
        d = br.param - p
        idx = np.flatnonzero((d[:-1] * d[1:] <= 0) & (d[:-1] != d[1:]))
        if len(idx) == 0:
            continue
        sys = ModeSystem(br.problem, br.mode, settings.param_weight)
        for i in idx:
            w = (p - br.param[i]) / (br.param[i + 1] - br.param[i])
            q = (1 - w) * br.state[i] + w * br.state[i + 1]
            pt = _initial_point(sys, sys.pack(q, p), settings, accept_as_is=False)
            if pt is None:
                if failures is not None:
                    failures.append(f"deflation at p = {p:.10g}: Newton did not converge on the traced branch "
                                    f"of mode {br.mode} there; that crossing is not deflated")
                continue
            out.append(sys.embed(pt.x[:-1]))
    return out


@dataclass
class DeflatedContinuation:
    """Result of :func:`deflated_continuation`: the branches it started, and where it looked."""

    exploration: Exploration
    discoveries: list[Solution] = field(default_factory=list)
    modes_searched: list[tuple[int, ...]] = field(default_factory=list)
    grid: list[float] = field(default_factory=list)


def deflated_continuation(problem, p_values: Sequence[float], seeds: Callable[[float], list] | Sequence,
                          settings: ContinuationSettings | None = None,
                          deflation: DeflationSettings = DeflationSettings(),
                          known: Exploration | None = None, reflect: bool = True) -> DeflatedContinuation:
    """Discover branches over a parameter grid by deflation; trace each new one both ways.

    Parameters
    ----------
    p_values
        The grid of parameter values (inside the settings' window).
    seeds
        Guesses tried at every grid value besides the previous value's solutions:
        a list of states (or ``(state, mode)`` pairs), or a function of ``p`` returning one.
    known
        Branches already traced (e.g. from the rest state); their solutions are deflated.
    reflect
        Also try the point reflection ``-q`` of every known solution (unilateral
        coordinates kept at ``|q_i|``): the mirrored state of a symmetric structure.
    """
    st = settings if settings is not None else ContinuationSettings()
    branches = list(known.branches) if known is not None else []
    modes = list(known.modes_searched) if known is not None else []
    failures = list(known.failures) if known is not None else []
    discoveries: list[Solution] = []
    previous: list = []
    for p in p_values:
        p = float(p)
        on_branches = solutions_on_branches(branches, p, st, failures)
        seed_list = list(seeds(p)) if callable(seeds) else list(seeds)
        guesses = previous + seed_list + [r.copy() for r in on_branches]
        if reflect:
            uni = list(problem.unilateral)
            for r in on_branches:
                m = -r
                m[uni] = np.abs(r[uni])
                guesses.append(m)
        if not guesses:
            continue
        res = find_solutions(problem, p, guesses, known=on_branches, settings=deflation,
                             param_weight=st.param_weight, admissibility_tol=st.admissibility_tol)
        for m in res.modes_searched:
            if m not in modes:
                modes.append(m)
        if res.budget_exhausted:
            failures.append(f"deflation at p = {p:.10g}: mode budget max_modes = {deflation.max_modes} "
                            "exhausted; other modes were not searched")
        added_here: list = []
        for sol in res.solutions:
            # a solution within duplicate_tol of a branch traced at this p belongs to it
            crossings = solutions_on_branches(added_here, p, st) if added_here else []
            if any(np.max(np.abs(sol.state - r)) <= 100 * deflation.duplicate_tol for r in crossings):
                continue
            discoveries.append(sol)
            ex = explore(problem, sol.state, p, st, mode=sol.mode, known=branches)
            failures.extend(ex.failures)
            for m in ex.modes_searched:
                if m not in modes:
                    modes.append(m)
            for br in ex.branches:
                br.origin = "deflation"  # type: ignore[attr-defined]
            branches.extend(ex.branches)
            added_here.extend(ex.branches)
        previous = [(s.state, s.mode) for s in res.solutions] + [(r, None) for r in on_branches]
    exploration = Exploration(branches=branches, modes_searched=modes, failures=failures,
                              problem=problem, settings=st)
    return DeflatedContinuation(exploration, discoveries, modes, [float(v) for v in p_values])
