"""Branch switching at simple branch points, and tangents of a neighbouring mode.

At a simple branch point ``x* = (q*, p*)`` of ``G(x) = F_free(q, p)`` the
kernel of ``G'(x*) = [F_q, F_p]`` is two-dimensional, spanned by the known
tangent ``t0`` and ``v = (phi, 0)`` (``phi`` the null vector of ``F_q``,
made orthogonal to ``t0``). With ``psi`` the left null vector of ``F_q``, the
tangents of the branches through ``x*`` are the directions ``a t0 + b v`` that
solve the algebraic branching equation (Keller 1977; Govaerts 2000, sec. 6.1)

    psi . G''(x*)[a t0 + b v, a t0 + b v] = 0,

a quadratic form ``[a, b] M [a, b]^T = 0`` with two real root directions at a
simple branch point: one is ``t0``, the other the bifurcating branch.
"""

from __future__ import annotations

import numpy as np

from ._linalg import FactorizationError, factor, null_vector
from ._modes import ModeSystem
from .branch import Branch, ContinuationError, SpecialPoint
from .settings import ContinuationSettings

__all__ = ["switch_branch", "bifurcating_tangent", "mode_tangent", "BranchSwitchError"]


class BranchSwitchError(ContinuationError):
    """The point is not a simple branch point (no second real root of the branching equation)."""


def _second(problem, sys: ModeSystem, q, p, a, b) -> np.ndarray:
    """``G''(x)[a, b]`` on the free equations, with ``a, b`` in free coordinates + parameter."""
    out = problem.second_derivative(q, p, sys.embed_tangent(a), sys.embed_tangent(b))
    return out[sys.free]


def bifurcating_tangent(problem, mode, point: SpecialPoint, param_weight: float = 0.5) -> np.ndarray:
    """Unit tangent (full coordinates + parameter) of the branch crossing the known one at ``point``.

    Raises
    ------
    BranchSwitchError
        If the branching equation has no second real root (not a simple branch point).
    """
    if point.status != "converged":
        raise BranchSwitchError(f"the branch point at p = {point.param:.12g} was not located (status "
                                f"{point.status}): switching from a guess would start a branch from a "
                                "point that is not on the diagram")
    if point.kernel_dim > 1:
        raise BranchSwitchError(f"the branch point at p = {point.param:.12g} has a kernel of dimension "
                                f"{point.kernel_dim} (a multiple branch point): switching at it is not "
                                "supported (the algebraic branching equation is a system of "
                                f"{point.kernel_dim} quadratics)")
    sys = ModeSystem(problem, mode, param_weight)
    q, p = point.state, point.param
    t0 = sys.restrict_tangent(point.tangent)
    t0 = t0 / sys.norm(t0)
    F, h, fp, _ = sys.linearize(sys.pack(q, p))
    H = sys.hessian(h)
    phi = null_vector(H)
    psi = phi if problem.is_gradient else null_vector(H, transpose=True)
    v = np.append(phi, 0.0)
    v = v - sys.dot(v, t0) * t0
    nv = sys.norm(v)
    if nv < 1e-8:
        # the known branch is tangent to the null vector: a pitchfork's vertex reached along its
        # bifurcating branch. The kernel's other direction is the crossing branch (y, 1) with
        # H y = -F_p, y orthogonal to phi (bordered solve)
        n = len(phi)
        B = np.zeros((n + 1, n + 1)) if n <= 400 else None
        try:
            if B is not None:
                B[:n, :n] = H.toarray() if hasattr(H, "toarray") else H
                B[:n, n] = phi
                B[n, :n] = psi
                y = np.linalg.solve(B, np.append(-fp, 0.0))[:n]
            else:
                import scipy.sparse as sps
                Bs = sps.bmat([[sps.csc_matrix(H), sps.csc_matrix(phi.reshape(n, 1))],
                               [sps.csc_matrix(psi.reshape(1, n)), None]], format="csc")
                y = factor(Bs).solve(np.append(-fp, 0.0))[:n]
        except (np.linalg.LinAlgError, FactorizationError) as err:
            raise BranchSwitchError(f"at p = {p:.12g} the null vector is parallel to the tangent and the "
                                    f"crossing branch's direction cannot be solved ({err})") from None
        v = np.append(y, 1.0)
        v = v - sys.dot(v, t0) * t0
        nv = sys.norm(v)
        if nv < 1e-8:
            raise BranchSwitchError(f"at the branch point p = {p:.12g} the null vector is parallel to the "
                                    "tangent: this looks like a fold, not a branch point")
    v = v / nv
    a11 = float(psi @ _second(problem, sys, q, p, t0, t0))
    a12 = float(psi @ _second(problem, sys, q, p, t0, v))
    a22 = float(psi @ _second(problem, sys, q, p, v, v))
    M = np.array([[a11, a12], [a12, a22]])
    mu, Q = np.linalg.eigh(M)
    scale = max(abs(mu).max(), 1e-300)
    if mu[0] * mu[1] > 0 and min(abs(mu)) > 1e-8 * scale:
        raise BranchSwitchError(f"at p = {p:.12g} the algebraic branching equation has no real root "
                                f"besides the tangent (coefficients {a11:.3g}, {a12:.3g}, {a22:.3g}): "
                                "not a simple branch point")
    if min(abs(mu)) <= 1e-8 * scale:
        # degenerate form: one root direction doubled; take the kernel of M
        cands = [Q[:, int(np.argmin(abs(mu)))]]
    else:
        r0, r1 = np.sqrt(abs(mu[1])), np.sqrt(abs(mu[0]))
        cands = [Q @ np.array([r0, r1]), Q @ np.array([r0, -r1])]
    cands = [c / np.linalg.norm(c) for c in cands]
    # the root farthest from the known tangent (coefficient vector (1, 0))
    coef = min(cands, key=lambda c: abs(c[0]))
    if abs(coef[0]) > 0.999:
        raise BranchSwitchError(f"at p = {p:.12g} both roots of the branching equation are along the "
                                "known branch: no second branch found")
    t_new = coef[0] * t0 + coef[1] * v
    t_new = t_new / sys.norm(t_new)
    return sys.embed_tangent(t_new)


def mode_tangent(problem, mode, q, p, param_weight: float = 0.5) -> np.ndarray:
    """Unit tangent (full coordinates + parameter) of the branch of ``mode`` through ``(q, p)``.

    The kernel of ``[F_q, F_p]`` restricted to the mode: ``(-F_q^{-1} F_p, 1)``,
    or ``(phi, 0)`` where ``F_q`` is singular (a fold of that mode).
    """
    sys = ModeSystem(problem, mode, param_weight)
    F, h, fp, _ = sys.linearize(sys.pack(q, p))
    H = sys.hessian(h)
    try:
        lu = factor(H, symmetric=problem.is_gradient)
        dq = -lu.solve(fp)
        ok = np.all(np.isfinite(dq))
    except FactorizationError:
        ok = False
    if ok:
        t = np.append(dq, 1.0)
        # near-singular F_q gives a huge dq: the kernel is then (phi, 0) to working accuracy
    else:
        t = np.append(null_vector(H), 0.0)
    t = t / sys.norm(t)
    return sys.embed_tangent(t)


def switch_branch(branch: Branch, point: SpecialPoint, settings: ContinuationSettings | None = None,
                  throw: bool = True) -> Branch:
    """Continue the branch bifurcating at ``point`` (a simple branch point of ``branch``), both ways.

    Returns one branch through the branch point: its first half is the
    continuation along ``-t`` reversed, then the branch point, then the
    continuation along ``+t`` (``t`` from the algebraic branching equation).
    """
    from .continuation import continuation

    if point.kind != "branch_point":
        raise BranchSwitchError(f"switch_branch needs a branch_point, got a {point.kind} at "
                                f"p = {point.param:.12g}")
    st = settings if settings is not None else branch.settings
    problem = branch.problem
    t = bifurcating_tangent(problem, branch.mode, point, st.param_weight)
    halves = [continuation(problem, point.state, point.param, st, branch.algorithm, mode=branch.mode,
                           tangent=sgn * t, throw=throw, start_kind="branch_point")
              for sgn in (-1.0, 1.0)]
    return join_halves(halves[0], halves[1], point)


def join_halves(minus: Branch, plus: Branch, point: SpecialPoint | None) -> Branch:
    """One branch from two halves that start at the same point: ``reversed(minus) + plus``.

    ``point`` is recorded as a special point at the junction (a branch point); with
    None the junction is a regular point and carries none.
    """
    m = len(minus)
    rev = slice(None, None, -1)

    def cat(a, b):
        return np.concatenate([a[rev], b[1:]], axis=0)

    special: list[SpecialPoint] = []
    for sp_ in reversed(minus.special_points):
        if sp_.index == 0:
            continue
        q = SpecialPoint(**{**sp_.__dict__})
        q.index = m - 1 - sp_.index
        q.tangent = -sp_.tangent
        q.n_unstable = sp_.n_unstable[::-1]
        special.append(q)
    if point is not None:
        bp = SpecialPoint(**{**point.__dict__})
        bp.index = m - 1
        bp.tangent = plus.tangent[0].copy()
        if m > 1 and len(plus) > 1:  # stability on the new branch, on either side of the point
            bp.n_unstable = (int(minus.n_unstable[1]), int(plus.n_unstable[1]))
        bp.info = {**point.info, "switched": True}
        special.append(bp)
    for sp_ in plus.special_points:
        if sp_.index == 0:
            continue
        q = SpecialPoint(**{**sp_.__dict__})
        q.index = m - 1 + sp_.index
        special.append(q)
    status = plus.status if not minus.status.success or plus.status.success is False else plus.status
    if not minus.status.success:
        status = minus.status
    message = f"-t half: {minus.message}; +t half: {plus.message}"
    return Branch(param=cat(minus.param, plus.param), state=cat(minus.state, plus.state),
                  energy=cat(minus.energy, plus.energy), n_unstable=cat(minus.n_unstable, plus.n_unstable),
                  stable=cat(minus.stable, plus.stable), stability=cat(minus.stability, plus.stability),
                  notes=[*(f"-t half: {n}" for n in minus.notes), *(f"+t half: {n}" for n in plus.notes)],
                  admissible=cat(minus.admissible, plus.admissible),
                  multipliers=cat(minus.multipliers, plus.multipliers),
                  newton_iterations=cat(minus.newton_iterations, plus.newton_iterations),
                  step=cat(minus.step, plus.step),
                  outputs={k: cat(minus.outputs[k], plus.outputs[k]) for k in plus.outputs},
                  tangent=np.concatenate([-minus.tangent[rev], plus.tangent[1:]], axis=0),
                  mode=plus.mode, special_points=special, status=status, message=message,
                  problem=plus.problem, settings=plus.settings, algorithm=plus.algorithm)
