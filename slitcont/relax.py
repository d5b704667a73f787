"""Relaxation: constrained energy descent to a stable equilibrium, and the engine's fixed-strain Newton.

:func:`relax` is how an instability ends: from a state that has lost stability
(or admissibility) the strain is held and the energy is minimised with the
unilateral coordinates ``q_i >= 0`` -- CasADi's IPOPT with the exact Hessian
and the unilateral coordinates as bounds, or (problems that ask for it with
``relaxation_method = "newton"``: the assembled continuum, whose energy as one
CasADi expression is slow to differentiate) a projected Newton descent on the
problem's own compiled gradient and sparse Hessian -- then the result is polished by
Newton's method in the identified mode (closed coordinates exactly 0) and
checked: residual, complementarity, and the three-way cone stability of
:mod:`slitcont.stability`.

:func:`newton_in_mode` is the engine's Newton at fixed strain in one mode (one
symmetric factorisation per iteration), used by the polish, by :func:`track`
(following an equilibrium to another strain) and by the analyses.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.sparse as sps

from ._linalg import FactorizationError, factor
from ._modes import free_hessian as _free_hessian
from .stability import cone_stability

__all__ = ["RelaxResult", "relax", "newton_in_mode", "track", "IPOPT_OPTIONS", "RELAX_METHODS"]

#: The minimisers of :func:`relax`.
RELAX_METHODS = ("ipopt", "newton")

log = logging.getLogger("slitcont")


@dataclass
class RelaxResult:
    """Outcome of :func:`relax`: an energy minimum with its checks.

    Attributes
    ----------
    q
        Relaxed coordinates (closed unilateral coordinates exactly 0).
    mode
        Open unilateral coordinates (problem indices).
    residual
        Max ``|dE/dq_i|`` over the free coordinates.
    complementarity
        Max ``|q_i dE/dq_i|`` over the unilateral coordinates.
    min_torque, min_opening
        Smallest multiplier of a closed and smallest value of an open
        unilateral coordinate (None if there is none).
    admissible, stable
        Complementarity within tolerance; ``stable``: a strict minimum on the critical cone,
        verified (:func:`slitcont.stability.cone_stability`).
    stability, stability_reason
        The three-way verdict (``"stable"``, ``"unstable"``, ``"unknown"``) and why: an
        unknown verdict is never taken as stable (``ok`` is False) and says so.
    energy, energy_drop
        Energy at the result and decrease from the starting point.
    iterations, status
        IPOPT's iteration count and return status.
    """

    q: np.ndarray
    mode: tuple[int, ...]
    residual: float
    complementarity: float
    min_torque: float | None
    min_opening: float | None
    admissible: bool
    stable: bool
    energy: float
    energy_drop: float
    iterations: int
    status: str
    stability: str = "stable"
    stability_reason: str = ""

    @property
    def ok(self) -> bool:
        """A stable admissible equilibrium."""
        return self.admissible and self.stable


_SOLVERS: dict[tuple, Any] = {}


#: IPOPT options of :func:`relax` (documented in docs/transitions.md).
IPOPT_OPTIONS = {
    "ipopt.tol": 1e-12,
    "ipopt.acceptable_tol": 1e-10,
    "ipopt.max_iter": 3000,
    "ipopt.hessian_approximation": "exact",
    # keep theta >= 0 exactly (IPOPT relaxes bounds by 1e-8 by default)
    "ipopt.bound_relax_factor": 0.0,
    # start where we put the state: a small barrier parameter and no push away from the bounds
    # (the default mu_init = 0.1 and bound_push = 0.01 would first open every closed slit)
    "ipopt.mu_init": 1e-9,
    "ipopt.bound_push": 1e-12,
    "ipopt.bound_frac": 1e-12,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
}


def _solver(problem):
    import casadi as ca

    key = (problem.key, problem.n)
    s = _SOLVERS.get(key)
    if s is None:
        fE = problem.functions["energy"]
        # an SX energy is inlined into an SX NLP: IPOPT's derivatives are then SX functions, about
        # 2x faster per landing on the rod than through an MX call node (measured, same iterates)
        sym = ca.SX if fE.is_a("SXFunction") else ca.MX
        x = sym.sym("q", problem.n)
        par = sym.sym("pk", 1 + len(problem.param_values))
        nlp = {"x": x, "p": par, "f": fE(x, par[0], par[1:])}
        s = ca.nlpsol("slitcont_relax", "ipopt", nlp, dict(IPOPT_OPTIONS))
        _SOLVERS[key] = s
    return s


def _descent(problem, q0, eps: float, *, gtol: float = 1e-10, max_iter: int = 2000) -> tuple[np.ndarray, dict]:
    """Projected Newton descent on ``E(q)`` at fixed ``eps`` with ``q_i >= 0`` on the unilateral coordinates.

    Bertsekas' projected Newton method on the problem's gradient and sparse Hessian: a bound
    coordinate whose gradient pushes into the bound is held (the epsilon-active set), the others take
    the Newton step of the Hessian shifted by ``mu diag|H|`` until it is positive definite (the
    factorisation's inertia; the shift adapts like Levenberg-Marquardt, so every step is a descent
    step, as IPOPT's inertia correction makes it), projected onto the bounds and cut back until the
    energy decreases (Armijo); a step into a non-finite energy (an inverted element) is cut back too.
    At a stationary point with negative curvature in the free coordinates it steps along the lowest
    mode, downhill, so it does not stop on a saddle it started from. Returns ``(q, stats)``."""
    from ._linalg import lowest_modes

    uni = np.array(sorted(problem.unilateral), dtype=np.int64)
    n = problem.n
    q = np.array(q0, dtype=float)
    if len(uni):
        q[uni] = np.maximum(q[uni], 0.0)
    E = problem.energy(q, eps)
    if not math.isfinite(E):
        return q, {"iter_count": 0, "return_status": "non-finite energy at the start"}
    mu, status, it, escapes = 0.0, "maximum iterations", 0, 0
    is_uni = np.zeros(n, dtype=bool)
    is_uni[uni] = True
    for it in range(1, max_iter + 1):
        g = problem.residual(q, eps)
        if not np.all(np.isfinite(g)):
            status = "non-finite gradient"
            break
        # the projected gradient's step and the epsilon-active set
        w = np.abs(g)
        if len(uni):
            w[uni] = np.abs(q[uni] - np.maximum(q[uni] - g[uni], 0.0))
        pg = float(np.max(w)) if n else 0.0
        act_eps = min(1e-8, pg)
        active = is_uni & (q <= act_eps) & (g > 0)
        free = np.flatnonzero(~active)
        if len(free) == 0:
            status = "converged"
            break
        H = _free_hessian(problem, q, eps, free)
        gf = g[free]
        if float(np.max(np.abs(gf))) <= gtol:
            # stationary in the free coordinates: a minimum there, or a saddle to step off
            try:
                f0 = factor(_csc(H), symmetric=True)
                neg = f0.negative
            except FactorizationError:
                f0, neg = None, None
            if neg == 0 or escapes >= 20:
                status = "converged"
                break
            try:
                lam, V = lowest_modes(H, 1, fact=f0)
            except (FactorizationError, RuntimeError, ValueError):
                status = "converged (the lowest mode of a stationary point could not be computed)"
                break
            if lam[0] >= 0:
                status = "converged"
                break
            escapes += 1
            v = np.zeros(n)
            v[free] = V[:, 0]
            if float(g @ v) > 0:
                v = -v
            scale = 1e-3 * (1.0 + float(np.max(np.abs(q))))
            moved = False
            for a in scale * 0.5 ** np.arange(30):
                qn = q + a * v
                if len(uni):
                    qn[uni] = np.maximum(qn[uni], 0.0)
                En = problem.energy(qn, eps)
                if math.isfinite(En) and En < E:
                    q, E, moved = qn, En, True
                    break
            if not moved:
                status = "converged (no descent along the negative-curvature mode)"
                break
            continue
        D = np.abs(H.diagonal())
        D = np.where(D > 0, D, float(np.max(D)) if np.any(D > 0) else 1.0)
        Dm = sps.diags(D)
        fac = None
        for _ in range(60):
            try:
                fac = factor(sps.csc_matrix(H + mu * Dm) if mu > 0 else _csc(H), symmetric=True)
                if fac.negative == 0:
                    break
            except FactorizationError:
                pass
            fac = None
            mu = max(4.0 * mu, 1e-8)
        if fac is None:
            status = "no positive definite shift of the Hessian"
            break
        d = np.zeros(n)
        d[free] = -fac.solve(gf)
        if not np.all(np.isfinite(d)):
            status = "non-finite Newton step"
            break
        accepted = False
        alpha = 1.0
        for _ in range(40):
            qn = q + alpha * d
            if len(uni):
                qn[uni] = np.maximum(qn[uni], 0.0)
            En = problem.energy(qn, eps)
            dec = float(g @ (qn - q))
            if math.isfinite(En) and (En <= E + 1e-4 * min(dec, 0.0) or
                                      # below the energy's round-off: accept a step that lowers the gradient
                                      (abs(En - E) <= 1e-13 * (1.0 + abs(E)) and
                                       float(np.max(np.abs(problem.residual(qn, eps)[free]))) <
                                       float(np.max(np.abs(gf))))):
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            mu = max(16.0 * mu, 1e-6)
            if mu > 1e12:
                status = "the line search failed"
                break
            continue
        q, E = qn, En
        mu = mu / 4.0 if alpha == 1.0 else mu * 2.0
        if mu < 1e-12:
            mu = 0.0
    return q, {"iter_count": it, "return_status": f"newton descent: {status}"}


def _free(problem, mode) -> np.ndarray:
    closed = set(problem.unilateral) - set(mode)
    return np.array([i for i in range(problem.n) if i not in closed], dtype=np.int64)


def _csc(H) -> sps.csc_matrix:
    """``H`` as a CSC matrix, itself when it is one (a copy would lose its shared pattern)."""
    return H if type(H) is sps.csc_matrix else sps.csc_matrix(H)


def _solve(H, rhs):
    return factor(_csc(H), symmetric=True).solve(rhs)


def _newton(problem, q, eps, mode, tol: float = 1e-11, max_iter: int = 40,
            max_step: float | None = None) -> tuple[np.ndarray, bool]:
    """Newton's method on ``dE/dq_free = 0`` at fixed ``eps`` in ``mode`` (closed coordinates 0)."""
    free = _free(problem, mode)
    q = np.array(q, dtype=float)
    q[[i for i in problem.unilateral if i not in mode]] = 0.0
    if len(free) == 0:
        return q, True
    last = math.inf
    for _ in range(max_iter):
        F = problem.residual(q, eps)[free]
        if not np.all(np.isfinite(F)):
            return q, False
        r = float(np.max(np.abs(F)))
        if r <= tol and last <= 1e-8 * (1.0 + float(np.max(np.abs(q)))):
            return q, True
        H = _free_hessian(problem, q, eps, free)
        try:
            dq = _solve(H, -F)
        except FactorizationError:
            return q, False
        if not np.all(np.isfinite(dq)):
            return q, False
        step = float(np.max(np.abs(dq)))
        if max_step is not None and step > max_step:
            dq *= max_step / step
            step = max_step
        q[free] += dq
        last = step
        if r <= tol * 1e-3:
            return q, True
    F = problem.residual(q, eps)[free]
    return q, bool(np.max(np.abs(F)) <= 10 * tol)


def _checks(problem, q, eps, mode, tol: float) -> dict[str, Any]:
    F = problem.residual(q, eps)
    free = _free(problem, mode)
    uni = list(problem.unilateral)
    closed = [i for i in uni if i not in mode]
    opened = [i for i in uni if i in mode]
    res = float(np.max(np.abs(F[free]))) if len(free) else 0.0
    comp = float(max((abs(q[i] * F[i]) for i in uni), default=0.0))
    min_t = float(min(F[i] for i in closed)) if closed else None
    min_o = float(min(q[i] for i in opened)) if opened else None
    admissible = (min_t is None or min_t >= -tol) and (min_o is None or min_o >= -tol)
    return {"residual": res, "complementarity": comp, "min_torque": min_t, "min_opening": min_o,
            "admissible": bool(admissible)}


def relax(problem, q0, eps: float, *, tol: float = 1e-9, max_rounds: int = 4,
          method: str | None = None) -> RelaxResult:
    """Energy descent from ``q0`` at strain ``eps`` with the unilateral coordinates ``>= 0``.

    IPOPT (interior point, exact Hessian of the compiled energy, the
    unilateral coordinates as bounds ``q_i >= 0``; options
    :data:`IPOPT_OPTIONS`) finds a local minimum; its inertia correction makes
    every step a descent step, so it lands in a minimum reachable downhill from
    ``q0``. ``method = "newton"`` does the same with :func:`_descent` (projected Newton with an
    inertia-controlled shift, on the problem's compiled gradient and Hessian; the status says
    ``"newton descent: ..."``). IPOPT finds stationary points: where it stops on an admissible
    saddle (measured: started on a top-down symmetric beam's saddle, perturbed along a mode that
    moves no output), the Newton descent goes on from there, stepping off along the lowest mode
    (the status says both). The mode is then identified (a unilateral coordinate is closed
    when its multiplier ``dE/dq_i`` exceeds ``tol``) and the point polished by
    Newton's method in that mode, so closed coordinates are exactly 0 and the
    residual is at round-off; a polished point that violates complementarity
    switches that coordinate's mode and is polished again.

    Parameters
    ----------
    problem
        The compiled problem.
    q0
        Starting coordinates (unilateral ones are clipped to ``>= 0``).
    eps
        The strain (continuation parameter) held fixed.
    tol
        Tolerance of the complementarity checks.
    max_rounds
        Mode corrections of the polish.
    method
        ``"ipopt"`` or ``"newton"`` (:func:`_descent`, the problem's own gradient and Hessian);
        default the problem's ``relaxation_method`` (``"ipopt"`` if it has none).

    Returns
    -------
    RelaxResult
    """
    q0 = problem.check_state(q0, "q0").copy()
    uni = list(problem.unilateral)
    q0[uni] = np.maximum(q0[uni], 0.0)
    method = method or getattr(problem, "relaxation_method", "ipopt")
    if method not in RELAX_METHODS:
        raise ValueError(f"method = {method!r} is invalid: allowed {', '.join(map(repr, RELAX_METHODS))}")
    res = _relax_once(problem, q0, eps, tol, max_rounds, method)
    if method == "ipopt" and res.admissible and res.stability == "unstable":
        # IPOPT finds stationary points: from a start on a symmetric saddle (a beam of two slits
        # mirrored top-down, perturbed along a mode that moves no output) it can stop on it. The
        # Newton descent steps off a saddle along its lowest mode, downhill.
        more = _relax_once(problem, res.q, eps, tol, max_rounds, "newton")
        if more.stable:
            return replace(more, energy_drop=res.energy_drop + more.energy_drop,
                           iterations=res.iterations + more.iterations,
                           status=f"IPOPT stopped on a saddle ({res.status}); from it {more.status}")
    return res


def _relax_once(problem, q0, eps: float, tol: float, max_rounds: int, method: str) -> RelaxResult:
    uni = list(problem.unilateral)
    if method == "newton":
        q, stats = _descent(problem, q0, eps)
    else:
        s = _solver(problem)
        lbx = np.full(problem.n, -np.inf)
        lbx[uni] = 0.0
        sol = s(x0=q0, p=np.concatenate([[eps], problem.param_values]), lbx=lbx, ubx=np.inf)
        stats = s.stats()
        q = np.asarray(sol["x"], dtype=float).ravel()
    F = problem.residual(q, eps)
    mode = tuple(i for i in uni if not (F[i] > tol and q[i] <= math.sqrt(tol)))
    for _ in range(max_rounds):
        qp, ok = _newton(problem, q, eps, mode)
        chk = _checks(problem, qp, eps, mode, tol)
        if not ok:
            break
        if chk["admissible"]:
            q = qp
            break
        Fp = problem.residual(qp, eps)
        new = set(mode)
        for i in uni:
            if i in mode and qp[i] < -tol:
                new.discard(i)
            elif i not in mode and Fp[i] < -tol:
                new.add(i)
        new_mode = tuple(sorted(new))
        if new_mode == mode:
            break
        mode = new_mode
    q = np.array(q)
    q[[i for i in uni if i not in mode]] = 0.0
    chk = _checks(problem, q, eps, mode, tol)
    if chk["admissible"] and chk["residual"] <= 1e-8:
        verdict = cone_stability(problem, q, eps, mode, tol=tol)
    else:
        verdict = None
    stable = verdict is not None and verdict.verdict == "stable"
    e0, e1 = problem.energy(q0, eps), problem.energy(q, eps)
    return RelaxResult(q=q, mode=mode, residual=chk["residual"],
                       complementarity=chk["complementarity"], min_torque=chk["min_torque"],
                       min_opening=chk["min_opening"], admissible=chk["admissible"], stable=stable,
                       energy=e1, energy_drop=e0 - e1, iterations=int(stats.get("iter_count", -1)),
                       status=str(stats.get("return_status", "")),
                       stability=verdict.verdict if verdict is not None else "unstable",
                       stability_reason=verdict.reason if verdict is not None else
                       "not an admissible equilibrium")


def _track(problem, q, eps_from, eps_to, mode, anchor) -> np.ndarray | None:
    """Follow an equilibrium in ``mode`` from ``eps_from`` to ``eps_to`` by natural continuation.

    Steps grow geometrically in the distance from ``anchor`` (the strain where
    the state was born, where branches leave like square roots).
    """
    if eps_to == eps_from:
        return q
    d0, d1 = eps_from - anchor, eps_to - anchor
    if d0 != 0 and d1 / d0 > 1:  # moving away from the anchor
        ts = [d0]
        while abs(ts[-1]) * 2 < abs(d1):
            ts.append(ts[-1] * 2)
        targets = [anchor + t for t in ts[1:]] + [eps_to]
    else:
        targets = list(np.linspace(eps_from, eps_to, 9)[1:])
    prev_q, prev_e = None, None
    cur_q, cur_e = np.array(q, float), eps_from
    i, tries = 0, 0
    while i < len(targets):
        e = targets[i]
        if e == cur_e:  # a target repeated, or a halved step at round-off: already there
            i += 1
            continue
        guess = cur_q if prev_q is None else cur_q + (cur_q - prev_q) * (e - cur_e) / (cur_e - prev_e)
        qn, ok = _newton(problem, guess, e, mode, max_step=0.1 * (1 + float(np.max(np.abs(cur_q)))))
        if not ok:
            tries += 1
            if tries > 12:
                return None
            targets.insert(i, 0.5 * (cur_e + e))
            continue
        prev_q, prev_e, cur_q, cur_e = cur_q, cur_e, qn, e
        i += 1
    return cur_q


#: Public names of the shared Newton and tracking.
newton_in_mode = _newton
track = _track
