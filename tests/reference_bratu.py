"""Independent reference: the discrete Bratu problem (tests/test_bratu.py, benchmarks/bench_bratu.py).

Energy ``E(u; lam) = sum_{i=0}^{n} (u_{i+1} - u_i)^2 / (2h) - lam h sum_{i=1}^{n} e^{u_i}``,
``u_0 = u_{n+1} = 0``, ``h = 1/(n+1)``: its gradient is ``-h`` times the
finite-difference Bratu equations, its Hessian ``K/h - lam h diag(e^u)`` (the
lower branch is an energy minimum). :func:`fold_reference` solves the extended
system ``F = 0, H v = 0, |v|^2 = 1`` of the discrete fold by Newton's method with
hand-derived sparse derivatives (no slitcont code), from the continuous fold.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla
import sympy as sp
from scipy.optimize import brentq

LAM_C = 3.513830719125161   # fold of the continuous problem

__all__ = ["LAM_C", "bratu_energy", "continuous_fold", "fold_reference"]


def bratu_energy(n: int):
    """``(E, coords, lam)`` as sympy objects."""
    h = sp.Rational(1, n + 1)
    u = sp.symbols(f"u1:{n + 1}")
    lam = sp.Symbol("lam")
    uu = (0, *u, 0)
    E = sp.Add(*[(uu[i + 1] - uu[i]) ** 2 for i in range(n + 1)]) / (2 * h) \
        - lam * h * sp.Add(*[sp.exp(ui) for ui in u])
    return E, u, lam


def continuous_fold() -> tuple[float, float]:
    """``(lam_c, theta_c)``: ``(theta/4) tanh(theta/4) = 1``, ``lam = theta^2 / (2 cosh^2(theta/4))``."""
    t4 = brentq(lambda s: s * math.tanh(s) - 1.0, 0.5, 2.0, xtol=1e-16, rtol=1e-15)
    theta = 4 * t4
    return theta ** 2 / (2 * math.cosh(theta / 4) ** 2), theta


def fold_reference(n: int, tol: float = 1e-14, maxit: int = 40, floor: float = 1e-9):
    """``(lam_fold, u_fold, v)`` of the discrete problem, by Newton on the extended system.

    Converged when a step is below ``tol`` (relative), or, once the steps are below ``floor`` (relative), when
    a step no longer halves the last one: Newton has reached the round-off of a system whose condition grows
    like n^2 (at n = 5000 the steps stall above 1e-14)."""
    h = 1.0 / (n + 1)
    K = sps.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csr") / h
    lam_c, th = continuous_fold()
    xg = np.arange(1, n + 1) * h
    u = -2 * np.log(np.cosh((xg - 0.5) * th / 2) / math.cosh(th / 4))
    v = -2 * ((xg - 0.5) / 2 * np.tanh((xg - 0.5) * th / 2) - np.tanh(th / 4) / 4)
    z = np.concatenate([u, v / np.linalg.norm(v), [lam_c]])
    # u_i and v_i interleaved, lam last: the extended Jacobian is then banded but for its last row and column,
    # and LU in that order fills far less than COLAMD's on the block form (n = 2e4: 7 s and 1.2 GB, against
    # 40 iterations of minutes); at n = 1e5 its row interchanges still spread the border (23 GB)
    order = np.r_[np.column_stack([np.arange(n), n + np.arange(n)]).ravel(), 2 * n]
    last = np.inf
    for _ in range(maxit):
        u, v, lv = z[:n], z[n:2 * n], z[-1]
        e = np.exp(u)
        Hm = K - sps.diags(lv * h * e)
        G = np.concatenate([K @ u - lv * h * e, Hm @ v, [v @ v - 1]])
        J = sps.bmat([[Hm, None, sps.csr_matrix((-h * e)[:, None])],
                      [sps.diags(-lv * h * e * v), Hm, sps.csr_matrix((-h * e * v)[:, None])],
                      [None, sps.csr_matrix(2 * v[None, :]), None]], format="csc")
        dz = np.empty_like(z)
        dz[order] = spla.spsolve(J[order][:, order].tocsc(), -G[order], permc_spec="NATURAL")
        z = z + dz
        step = np.max(np.abs(dz)) / max(1.0, np.max(np.abs(z)))
        if step <= tol or (step <= floor and step > 0.5 * last):
            break
        last = step
    else:
        raise RuntimeError("Newton on the extended Bratu fold system did not converge")
    return z[-1], z[:n], z[n:2 * n]
