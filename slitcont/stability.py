"""Three-way stability of equilibria with sign constraints: stable, unstable(count), unknown(reason).

A verdict is a :class:`Stability`; the engine never turns an unknown into a
boolean. For a gradient problem an equilibrium ``q`` of mode ``M`` (open
unilateral coordinates) is a strict local minimum of the energy on the
admissible set exactly when ``v^T H v > 0`` for every nonzero ``v`` of the
critical cone

    C = {v : v_S = 0, v_D >= 0},

``S`` the strongly active coordinates (closed, with a positive multiplier) and
``D`` the degenerate ones (closed with a multiplier within tolerance of zero,
or open with a value within tolerance of zero). With ``F`` the remaining free
coordinates this holds iff ``H_FF`` is positive definite (its inertia, from
one sparse symmetric factorisation) and the Schur complement

    S_D = H_DD - H_DF H_FF^{-1} H_FD

(``|D|`` sparse solves with that factorisation) is strictly copositive.
Copositivity (co-NP-hard in general) is decided by sufficient and necessary
tests first (positive definite; non-negative off-diagonal; Z-matrix, for which
copositive means positive semidefinite; a non-positive diagonal entry) and
otherwise by simplicial partition of the standard simplex (Bundfuss & Dur
2008) with a budget of simplices: a vertex with ``v^T S v <= 0`` disproves it,
a simplex whose vertex matrix ``V^T S V`` is entrywise positive is settled;
when the budget runs out the verdict is *unknown*, with that reason.

Tolerances are relative: a multiplier is degenerate when ``|lambda_i| <= tol
* residual_scale_i``, an opening when ``|q_i| <= tol * coordinate_scale_i``,
and curvature is compared with the Hessian's diagonal (the Jacobi-scaled
matrix), so a stiff coordinate does not hide a soft one.

References
----------
Bundfuss, S. & Dur, M. (2008), Algorithmic copositivity detection by simplicial
partition, Linear Algebra Appl. 428, 1511-1523. Cottle, R. W., Pang, J.-S. &
Stone, R. E., The Linear Complementarity Problem, sec. 3.8 (copositive matrices).
Kaplan, W. (2000), A test for copositive matrices, Linear Algebra Appl. 313, 203-206.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sps

from ._linalg import DENSE_LIMIT, FactorizationError, factor
from ._modes import hessian_columns, restrict_values

__all__ = ["Stability", "STABLE", "cone_stability", "cone_stable", "strictly_copositive", "from_count",
           "COPOSITIVITY_BUDGET"]

Verdict = Literal["stable", "unstable", "unknown"]

#: Simplices the copositivity test may examine before it answers "unknown".
COPOSITIVITY_BUDGET = 20000

#: A curvature at most this against the Hessian's diagonal (the Jacobi-scaled matrix's eigenvalue)
#: is zero: not a strict minimum.
SINGULAR_TOL = 1e-12


@dataclass(frozen=True)
class Stability:
    """A stability verdict.

    Attributes
    ----------
    verdict
        ``"stable"`` (a strict local energy minimum on the admissible set),
        ``"unstable"`` or ``"unknown"``.
    unstable
        Number of unstable directions when known (0 when stable; a lower bound
        on the cone for an unstable degenerate point), else None.
    reason
        Why: how the verdict was reached, or why it could not be.
    """

    verdict: Verdict
    unstable: int | None = None
    reason: str = ""

    def __post_init__(self) -> None:
        if self.verdict not in ("stable", "unstable", "unknown"):
            raise ValueError(f"Stability.verdict = {self.verdict!r}; allowed 'stable', 'unstable', 'unknown'")

    @property
    def stable(self) -> bool | None:
        """True, False, or None when unknown (never a guess)."""
        return {"stable": True, "unstable": False, "unknown": None}[self.verdict]

    def __bool__(self) -> bool:  # pragma: no cover - guard
        raise TypeError("a Stability verdict has three values; use .verdict or .stable, not bool()")

    def to_dict(self) -> dict:
        return {"verdict": self.verdict, "unstable": self.unstable, "reason": self.reason}


STABLE = Stability("stable", 0, "positive definite Hessian")


def from_count(n_negative: int | None, note: str = "") -> Stability:
    """The verdict at a regular point from the number of negative Hessian eigenvalues (None: unknown)."""
    if n_negative is None:
        return Stability("unknown", None, note or "inertia unknown")
    if n_negative == 0:
        return STABLE
    return Stability("unstable", int(n_negative), f"{n_negative} negative Hessian eigenvalue(s)")


# ----------------------------------------------------------------------------- copositivity
def strictly_copositive(S: np.ndarray, tol: float = 0.0, budget: int = COPOSITIVITY_BUDGET
                        ) -> tuple[bool | None, str]:
    """Whether ``v^T S v > 0`` for all ``v >= 0, v != 0`` (module docstring).

    The matrix is split into the connected components of the graph of its nonzero off-diagonal
    entries (``S`` is strictly copositive iff every block is); each block is decided by, in order:
    a non-positive diagonal entry (no); positive definite (yes); non-negative off-diagonal (yes);
    its Z-part ``diag + negative off-diagonal`` positive definite (yes: the positive entries only
    add); a Z-matrix that is not positive definite (no); the Z-part's Perron vector ``u >= 0`` with
    ``u^T S u <= 0`` (no); a projected-gradient search on the simplex finding ``v^T S v <= 0`` (no);
    and finally simplicial partition with ``budget`` simplices (yes, no, or undecided).

    Returns ``(answer, how)``; ``answer`` None when undecided.
    """
    S = np.asarray(S, dtype=float)
    S = 0.5 * (S + S.T)
    k = S.shape[0]
    if k == 0:
        return True, "no degenerate direction"
    diag = np.diag(S)
    if np.any(diag <= tol):
        i = int(np.argmin(diag))
        return False, f"degenerate direction {i} has curvature {diag[i]:.3e} <= 0"
    off = S - np.diag(diag)
    from scipy.sparse.csgraph import connected_components

    n_comp, labels = connected_components(sps.csr_matrix(off != 0), directed=False)
    hows = []
    for c in range(n_comp):
        idx = np.flatnonzero(labels == c)
        ok, how = _copositive_block(S[np.ix_(idx, idx)], tol, budget)
        if ok is not True:
            return ok, (how if n_comp == 1 else f"block of {len(idx)} of {n_comp}: {how}")
        hows.append(how)
    return True, hows[0] if n_comp == 1 else f"{n_comp} independent blocks, each strictly copositive"


def _copositive_block(S: np.ndarray, tol: float, budget: int) -> tuple[bool | None, str]:
    k = S.shape[0]
    if k == 1:
        return bool(S[0, 0] > tol), "one direction"
    diag = np.diag(S)
    off = S - np.diag(diag)
    if np.all(off >= 0):
        return True, "non-negative off-diagonal, positive diagonal"
    w = np.linalg.eigvalsh(S)
    if w[0] > tol:
        return True, "positive definite"
    Z = np.diag(diag) + np.minimum(off, 0.0)
    wz, Vz = np.linalg.eigh(Z)
    if wz[0] > tol:
        return True, "its Z-part (diagonal and negative entries) is positive definite"
    if np.all(off <= 0):
        # a Z-matrix is copositive iff positive semidefinite; strictly iff positive definite
        return False, f"Z-matrix with eigenvalue {w[0]:.3e} <= 0"
    u = np.abs(Vz[:, 0])  # Perron vector of the Z-part (non-negative)
    u /= u.sum()
    if float(u @ S @ u) <= tol:
        return False, "the Z-part's Perron vector has non-positive curvature"
    v = _simplex_descent(S, u)
    if float(v @ S @ v) <= tol:
        return False, "projected-gradient descent on the simplex reached non-positive curvature"
    # simplicial partition: each simplex is a (k, k) matrix of vertex columns (on the simplex)
    count = 0
    heap = [(0.0, 0, np.eye(k))]
    tie = 1
    while heap:
        _, _, Vx = heapq.heappop(heap)
        count += 1
        if count > budget:
            return None, f"copositivity undecided after {budget} simplices (k = {k})"
        G = Vx.T @ S @ Vx
        d = np.diag(G)
        if np.any(d <= tol):
            return False, "a vertex of the simplicial partition has non-positive curvature"
        offg = G - np.diag(d)
        if np.all(offg >= 0):
            continue
        i, j = np.unravel_index(int(np.argmin(offg)), offg.shape)  # bisect the most negative edge
        mid = 0.5 * (Vx[:, i] + Vx[:, j])
        mid /= mid.sum()
        if float(mid @ S @ mid) <= tol:
            return False, "a point of the simplicial partition has non-positive curvature"
        A, B = Vx.copy(), Vx.copy()
        A[:, i] = mid
        B[:, j] = mid
        for child in (A, B):
            heapq.heappush(heap, (float(np.min(child.T @ S @ child)), tie, child))
            tie += 1
    return True, f"simplicial partition ({count} simplices)"


def _simplex_descent(S: np.ndarray, v0: np.ndarray, iterations: int = 500) -> np.ndarray:
    """A local minimiser of ``v^T S v`` on the standard simplex (projected gradient, fixed step)."""
    v = v0.copy()
    step = 0.5 / max(float(np.max(np.abs(np.linalg.eigvalsh(S)))), 1e-300)
    for _ in range(iterations):
        v_new = _project_simplex(v - step * 2 * (S @ v))
        if np.max(np.abs(v_new - v)) <= 1e-14:
            break
        v = v_new
    return v


def _project_simplex(y: np.ndarray) -> np.ndarray:
    """Euclidean projection onto ``{v >= 0, sum v = 1}`` (sort-based)."""
    u = np.sort(y)[::-1]
    css = np.cumsum(u) - 1.0
    r = np.nonzero(u - css / (np.arange(len(y)) + 1) > 0)[0][-1]
    return np.maximum(y - css[r] / (r + 1.0), 0.0)


# ----------------------------------------------------------------------------- the cone test
def _split(problem, q, F, mode, tol: float):
    uni = list(problem.unilateral)
    cs = np.asarray(problem.coordinate_scale)
    rs = np.asarray(problem.residual_scale)
    degenerate, strongly = [], []
    mode = set(mode)
    for i in uni:
        if i in mode:
            if abs(q[i]) <= tol * cs[i]:
                degenerate.append(i)
        elif abs(F[i]) <= tol * rs[i]:
            degenerate.append(i)
        else:
            strongly.append(i)
    degen = set(degenerate)
    closed = set(uni) - mode
    free = [i for i in range(problem.n) if i not in closed and i not in degen]
    return free, degenerate


def cone_stability(problem, q, p, mode, tol: float = 1e-8, budget: int = COPOSITIVITY_BUDGET) -> Stability:
    """Three-way stability at an equilibrium with sign constraints (module docstring).

    Parameters
    ----------
    problem
        A gradient problem (:class:`slitcont.interface.Problem`).
    q, p
        The equilibrium and the parameter.
    mode
        Indices of the open unilateral coordinates.
    tol
        Relative tolerance of degenerate multipliers and openings (times the
        problem's residual and coordinate scales).
    budget
        Simplices the copositivity test may use.
    """
    if not problem.is_gradient:
        return Stability("unknown", None, "a residual problem has no energy (stability is not defined)")
    q = np.asarray(q, dtype=float)
    F, Hv, _ = problem.linearization(q, p)
    free, degen = _split(problem, q, F, mode, tol)
    if not free and not degen:
        return STABLE
    # the blocks gathered from H's nonzeros by precomputed indices (sparse fancy indexing cost
    # 0.6 ms a block on the rod, most of a slit event's verdict)
    Hff = restrict_values(problem, Hv, free) if free else None
    if free:
        try:
            fact = factor(Hff, symmetric=True)
        except FactorizationError:
            return Stability("unstable", None, "the Hessian on the free coordinates is singular")
        neg = fact.negative
        if neg is None:
            return Stability("unknown", None, fact.inertia_note)
        if neg > 0:
            return Stability("unstable", neg, f"{neg} negative eigenvalue(s) on the free coordinates")
        # positive semidefinite with a (numerically) zero eigenvalue is not a strict minimum; the
        # test is on the Jacobi-scaled matrix D^-1/2 H D^-1/2 (unit diagonal), so a stiff coordinate
        # (a hinge of stiffness 1e6) does not hide a soft one's curvature
        if len(free) <= DENSE_LIMIT:
            lam = _lowest_scaled_eigenvalue(Hff.toarray())
            if lam <= SINGULAR_TOL:
                return Stability("unstable", 0, f"singular Hessian on the free coordinates (lowest "
                                                f"eigenvalue {lam:.3e} relative to its diagonal)")
    if not degen:
        return STABLE
    Hcols = hessian_columns(problem, Hv, degen)
    Hdd = Hcols[degen]
    if free:
        Hfd = Hcols[free]
        S = Hdd - Hfd.T @ fact.solve(Hfd)
    else:
        S = Hdd
    # copositivity is invariant under a positive diagonal scaling: decide it on S scaled to a unit
    # diagonal; a diagonal entry that is not positive against H_DD's own is a direction of zero or
    # negative curvature on the cone
    ref = np.maximum(np.abs(np.diag(Hdd)), np.finfo(float).tiny)
    d = np.diag(S)
    if np.any(d <= SINGULAR_TOL * ref):
        i = int(np.argmin(d / ref))
        ok, how = False, f"degenerate direction {i} has curvature {d[i]:.3e} <= 0 (against {ref[i]:.3e})"
    else:
        r = 1.0 / np.sqrt(d)
        ok, how = strictly_copositive(S * np.outer(r, r), SINGULAR_TOL, budget)
    if ok is None:
        return Stability("unknown", None, f"{len(degen)} degenerate constraint(s): {how}")
    if ok:
        return Stability("stable", 0, f"cone condition on {len(degen)} degenerate constraint(s): {how}")
    return Stability("unstable", 0, f"cone condition fails on {len(degen)} degenerate constraint(s): {how}")


def _lowest_scaled_eigenvalue(H: np.ndarray) -> float:
    """The lowest eigenvalue of ``D^-1/2 H D^-1/2``, ``D = |diag H|`` (a zero diagonal left unscaled)."""
    d = np.abs(np.diag(H))
    d = np.where(d > 0, d, 1.0)
    r = 1.0 / np.sqrt(d)
    return float(np.linalg.eigvalsh(H * np.outer(r, r))[0])


def cone_stable(problem, q, p, mode, tol: float = 1e-8) -> bool | None:
    """``cone_stability(...).stable``: True, False, or None when unknown (never guessed)."""
    return cone_stability(problem, q, p, mode, tol).stable
