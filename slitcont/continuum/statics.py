"""Static solves on a compiled problem, without continuation (sparse Newton and eigenvalues).

Used by the verification tests and by anyone who wants a single equilibrium or a
buckling strain quickly: :func:`equilibrium` (Newton at fixed strain with a set of
unilateral coordinates held closed) and :func:`critical_strain` (where the smallest
eigenvalue of the Hessian restricted to the free coordinates changes sign along
the equilibria of a fixed mode).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

__all__ = ["Equilibrium", "equilibrium", "smallest_eigenvalue", "critical_strain", "StaticsError",
           "ImperfectBifurcation"]

log = logging.getLogger("slitcont")


class StaticsError(RuntimeError):
    """Newton did not converge (the message says where and how far)."""


@dataclass(frozen=True)
class Equilibrium:
    """An equilibrium ``F(q, eps) = 0`` on the free coordinates.

    Attributes
    ----------
    q
        The state (closed unilateral coordinates at 0).
    eps
        The strain.
    residual
        ``max |F|`` on the free coordinates.
    multipliers
        ``dE/dq`` of the held coordinates (contact forces of closed gaps: ``>= 0`` admissible).
    iterations
        Newton iterations.
    """

    q: np.ndarray
    eps: float
    residual: float
    multipliers: np.ndarray
    iterations: int


def _free(problem, held) -> np.ndarray:
    mask = np.ones(problem.n, bool)
    mask[list(held)] = False
    return np.flatnonzero(mask)


def equilibrium(problem, eps: float, q0=None, held=None, tol: float = 1e-11, max_iterations: int = 30) -> Equilibrium:
    """Newton's method at fixed ``eps`` with the coordinates ``held`` fixed at 0.

    Parameters
    ----------
    problem
        A gradient problem (:class:`slitcont.interface.Problem`).
    eps
        The strain.
    q0
        Start (default zeros).
    held
        Indices held at 0 (default: every unilateral coordinate, i.e. every slit closed).
    tol
        On ``max |F|`` over the free coordinates (units of the residual).

    Raises
    ------
    StaticsError
        If Newton does not reach ``tol`` within ``max_iterations``.
    """
    held = tuple(problem.unilateral) if held is None else tuple(held)
    free = _free(problem, held)
    q = np.zeros(problem.n) if q0 is None else np.array(q0, dtype=float)
    q[list(held)] = 0.0
    r = np.inf
    for it in range(max_iterations + 1):
        F = problem.residual(q, eps)
        r = float(np.max(np.abs(F[free]))) if free.size else 0.0
        if r <= tol:
            return Equilibrium(q, float(eps), r, F[list(held)], it)
        if not np.isfinite(r):
            raise StaticsError(f"Newton at eps = {eps} reached a non-finite residual after {it} iterations "
                               "(an exactly singular Hessian on the way)")
        H = problem.hessian(q, eps).tocsc()[free][:, free]
        try:
            lu = spla.splu(H.tocsc())
        except RuntimeError as err:   # SuperLU: "Factor is exactly singular"
            raise StaticsError(f"Newton at eps = {eps}: the Hessian is singular at iteration {it} ({err})") \
                from None
        q[free] -= lu.solve(F[free])
    raise StaticsError(f"Newton at eps = {eps} did not converge: max |F| = {r:.3g} > {tol:g} after "
                       f"{max_iterations} iterations")


def smallest_eigenvalue(problem, eq: Equilibrium, held=None, k: int = 1) -> np.ndarray:
    """The ``k`` algebraically smallest eigenvalues of the Hessian on the free coordinates (shift-invert)."""
    held = tuple(problem.unilateral) if held is None else tuple(held)
    free = _free(problem, held)
    H = problem.hessian(eq.q, eq.eps).tocsc()[free][:, free]
    scale = float(abs(H).max())
    vals = spla.eigsh(H.tocsc(), k=k, sigma=-1e-3 * scale, which="LM", return_eigenvectors=False)
    return np.sort(vals)


class ImperfectBifurcation(StaticsError):
    """The smallest eigenvalue has no zero on one branch: the bifurcation is imperfect.

    Attributes: ``estimate`` (the secant root of the eigenvalue between the nearly straight states
    either side, which lie on two branches), ``bracket`` (those states' strains), ``eigenvalues``
    (there) and ``imperfection`` (the lowest mode's amplitude times the eigenvalue at both ends,
    constant for an imperfect bifurcation, falling with the eigenvalue for a perfect one)."""

    def __init__(self, message: str, estimate: float, bracket, eigenvalues, imperfection):
        super().__init__(message)
        self.estimate = float(estimate)
        self.bracket, self.eigenvalues, self.imperfection = tuple(bracket), tuple(eigenvalues), tuple(imperfection)


class _Trial(Exception):
    """Newton failed at a trial strain of the root finder, or left the bracket's branch."""


def critical_strain(problem, lo: float, hi: float, q0=None, held=None, xtol: float = 1e-12, *,
                    march: int = 6, imperfect: str = "raise") -> float:
    """The strain in ``[lo, hi]`` where the free Hessian's smallest eigenvalue vanishes.

    Follows the equilibria of the mode (``held`` closed) from ``lo`` by Newton on ``march`` equal
    steps (halved where Newton fails), each started from the secant extrapolation of the last
    two, and locates the first sign change of the smallest eigenvalue by regula falsi (Illinois),
    each trial started from the interpolation of the bracket's end states (a trial where Newton
    fails, or whose eigenvalue leaves the bracket's range, is replaced by bisection; a bracket
    closed to ``xtol`` around a trial that failed there is the singular root itself).

    A slit off mid-height makes the continuum's straight state bend slightly (measured on the
    default mesh, ``s = 0.6``: ``x_m = 1.4e-8`` at ``eps = 0.01`` for ``z = -0.2``, ``-2.4e-11`` for
    ``z = 0.1``; 0 to round-off at ``z = 0``): the clamps' boundary layer shears the frictionless
    cut and the bifurcation is imperfect. The lowest mode's amplitude ``a`` then grows like
    ``1/lambda`` (``a lambda`` stays constant; for a perfect bifurcation it falls with ``lambda``),
    the nearly straight states either side of the sign change lie on two different branches, and
    no strain has a zero eigenvalue on one of them (measured at ``z = -0.2, s = 0.6``: the stable
    branch's eigenvalue has a positive minimum at its knee, ``eps = 0.049315``; the unstable one
    ends at a fold near ``0.049322``). This is detected from ``a lambda`` at ``lo``
    and at the bracket (within a factor 2, and ``a`` above ``1e-9`` of the state): with
    ``imperfect = "raise"`` (default) :class:`ImperfectBifurcation` is raised with an estimate,
    the root of the quadratic through the eigenvalues of the last three marched states (the two
    branches' eigenvalues outside the gap between them follow one smooth curve); ``"estimate"``
    returns it (logged).

    Raises
    ------
    StaticsError
        If Newton fails at ``lo``, the eigenvalue does not change sign on the branch followed
        (the message lists the values), or regula falsi does not close the bracket.
    ImperfectBifurcation
        With ``imperfect = "raise"``, as above.
    """
    if imperfect not in ("raise", "estimate"):
        raise ValueError(f"imperfect = {imperfect!r} is invalid: allowed 'raise', 'estimate'")
    if not (lo < hi):
        raise ValueError(f"the bracket [{lo}, {hi}] is invalid: allowed lo < hi")
    if not (isinstance(march, int) and march >= 1):
        raise ValueError(f"march = {march!r} is invalid: allowed an integer >= 1")
    free = _free(problem, tuple(problem.unilateral) if held is None else tuple(held))

    def solve(e, q_start, amplitude=False):
        eq = equilibrium(problem, e, q_start, held)
        lam = float(smallest_eigenvalue(problem, eq, held)[0])
        if not amplitude:
            return eq, lam
        # the buckling mode's amplitude: the lateral displacement of the mid-height centre where the
        # problem has it (the projection on the lowest mode also holds the compression's part on a
        # mesh without mirror symmetry), else that projection
        outputs = problem.outputs(eq.q, e)
        if "x_m" in outputs:
            amp = float(outputs["x_m"])
        else:
            amp = float(_lowest_mode(problem, eq, held)[1] @ eq.q[free])
        return eq, lam, amp * lam, abs(amp) / max(float(np.max(np.abs(eq.q))), 1e-300)

    eq0, lam0, imp0, rel0 = solve(lo, None if q0 is None else np.array(q0, dtype=float), amplitude=True)
    es, lams, qs, imps = [lo], [lam0], [eq0.q], [imp0]
    step, e = (hi - lo) / march, lo
    while e < hi and not (len(lams) > 1 and lams[-1] * lams[-2] <= 0):
        e_next = min(e + step, hi)
        guess = qs[-1] if len(qs) < 2 else qs[-1] + (qs[-1] - qs[-2]) * (e_next - e) / (e - es[-2])
        try:
            eq, lam, imp, _ = solve(e_next, guess, amplitude=True)
        except StaticsError:
            step /= 2
            if step < 1e-6 * (hi - lo):
                break        # the branch ends here (a fold, or Newton cannot follow it)
            continue
        es.append(e_next)
        lams.append(lam)
        qs.append(eq.q)
        imps.append(imp)
        e = e_next
    if not (len(lams) > 1 and lams[-1] * lams[-2] <= 0):
        raise StaticsError(f"the smallest eigenvalue does not change sign on the branch followed over [{lo}, "
                           f"{es[-1]}]: " + ", ".join(f"{x:.6g}: {v:.3g}" for x, v in zip(es, lams)))
    a, b, l_a, l_b = es[-2], es[-1], lams[-2], lams[-1]
    if rel0 > 1e-9 and imp0 != 0 and 0.5 <= imps[-2] / imp0 <= 2.0:
        estimate = float(b - l_b * (b - a) / (l_b - l_a))
        pts, vals = es[-3:], lams[-3:]
        if len(es) < 3:    # a third nearly straight state, below the bracket
            try:
                pts, vals = [a - (b - a) / 2] + pts, [solve(a - (b - a) / 2, qs[0])[1]] + vals
            except StaticsError:
                pass
        if len(pts) == 3:  # the quadratic through the three (its root in the bracket)
            roots = np.roots(np.polyfit(np.array(pts) - a, vals, 2)) + a
            inside = [float(r.real) for r in roots if abs(r.imag) == 0 and a < r.real < b]
            if len(inside) == 1:
                estimate = inside[0]
        what = (f"an imperfect bifurcation: the lowest mode's amplitude times the eigenvalue is {imp0:.3g} at "
                f"eps = {lo} and {imps[-2]:.3g} at {a:.12g}; the eigenvalue changes sign between the nearly "
                f"straight states at {a:.12g} ({l_a:.3g}) and {b:.12g} ({l_b:.3g}), which lie on two branches; "
                f"interpolated, it vanishes at {estimate:.12g}")
        if imperfect == "estimate":
            log.info("critical_strain: %s", what)
            return estimate
        raise ImperfectBifurcation(what + " (imperfect='estimate' returns it)", estimate, (a, b), (l_a, l_b),
                                   (imp0, imps[-2]))
    return _regula_falsi(solve, (a, qs[-2], l_a), (b, qs[-1], l_b), xtol)


def _lowest_mode(problem, eq: Equilibrium, held) -> tuple[float, np.ndarray]:
    held = tuple(problem.unilateral) if held is None else tuple(held)
    free = _free(problem, held)
    H = problem.hessian(eq.q, eq.eps).tocsc()[free][:, free]
    scale = float(abs(H).max())
    vals, vecs = spla.eigsh(H.tocsc(), k=1, sigma=-1e-3 * scale, which="LM")
    return float(vals[0]), vecs[:, 0]


def _regula_falsi(solve, lower, upper, xtol: float) -> float:
    """The zero of the smallest eigenvalue between two equilibria of opposite eigenvalue signs
    (``(eps, q, eigenvalue)``, ``lower`` at the smaller strain); see :func:`critical_strain`."""
    (a, q_a, l_a), (b, q_b, l_b) = lower, upper
    f_a, f_b = l_a, l_b            # regula falsi's values (Illinois: a stale end's is halved)
    stale, failed = 0, None        # stale -1: a moved last, +1: b moved last
    for _ in range(200):
        if b - a <= xtol:
            if failed is not None:
                log.info("critical_strain: Newton failed at eps = %.15g inside the final bracket (%.15g, %.15g): "
                         "the singular root itself", failed, a, b)
            return float(b - l_b * (b - a) / (l_b - l_a))
        x = b - f_b * (b - a) / (f_b - f_a)
        if failed is not None or not (a < x < b):
            x = 0.5 * (a + b)
        if not (a < x < b):
            return float(x)  # the bracket is at round-off
        w = (x - a) / (b - a)
        try:
            eq, lam = solve(x, (1 - w) * q_a + w * q_b)
            if not (min(l_a, l_b) - abs(l_b - l_a) <= lam <= max(l_a, l_b) + abs(l_b - l_a)):
                raise _Trial
        except (StaticsError, _Trial):
            # bisect from here on; the failed point stays inside the bracket until it closes on it
            failed = x
            if x - a <= b - x:
                x_try = 0.5 * (a + x)
            else:
                x_try = 0.5 * (x + b)
            try:
                w2 = (x_try - a) / (b - a)
                eq, lam = solve(x_try, (1 - w2) * q_a + w2 * q_b)
                x = x_try
            except StaticsError:
                raise StaticsError(f"critical_strain: Newton fails at eps = {x!r} and {x_try!r} inside the bracket "
                                   f"({a!r}, {b!r})") from None
        if lam == 0.0:
            return float(x)
        if lam * l_a > 0:
            a, q_a, l_a, f_a = x, eq.q, lam, lam
            if stale == -1:
                f_b /= 2
            stale = -1
        else:
            b, q_b, l_b, f_b = x, eq.q, lam, lam
            if stale == 1:
                f_a /= 2
            stale = 1
    raise StaticsError(f"critical_strain: the bracket ({a!r}, {b!r}) did not close to {xtol} in 200 trials")


def hessian_free(problem, q, eps, held=()) -> sps.csc_matrix:
    """The Hessian restricted to the coordinates not in ``held``."""
    free = _free(problem, held)
    return problem.hessian(q, eps).tocsc()[free][:, free]
