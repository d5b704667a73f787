"""The 1D Bratu problem u'' + lam e^u = 0, u(0) = u(1) = 0, as a discrete energy.

    E(u; lam) = sum_{i=0}^{n} (u_{i+1} - u_i)^2 / (2h) - lam h sum_{i=1}^{n} e^{u_i},
    u_0 = u_{n+1} = 0,  h = 1/(n+1).

Its gradient is ``F_i = -h [(u_{i+1} - 2u_i + u_{i-1})/h^2 + lam e^{u_i}]`` (the
finite-difference Bratu equations times ``-h``) and its Hessian
``K/h - lam h diag(e^u)``. Sign: at ``lam = 0`` the Hessian is ``K/h``, positive
definite, so the lower branch (from ``u = 0``) is an energy *minimum*
(``n_unstable = 0``) up to the fold; past the fold the upper branch is a saddle
with one unstable direction.

References are independent of the engine: (a) the fold of the discrete
problem from the extended system ``F = 0, H v = 0, |v| = 1`` solved by Newton's
method with sympy-derived (lambdified) derivatives and, for larger ``n``, with
hand-derived sparse derivatives; (b) the continuous fold from the closed form
``u = -2 ln(cosh((x - 1/2) theta/2) / cosh(theta/4))``, ``lam = theta^2 / (2 cosh^2(theta/4))``
with ``(theta/4) tanh(theta/4) = 1`` at the fold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sps
import scipy.sparse.linalg as spla
import sympy as sp

from reference_bratu import LAM_C, bratu_energy, continuous_fold, fold_reference
from slitcont.branch import Status
from slitcont.continuation import PALC, continuation
from slitcont.problem import EnergyProblem
from slitcont.settings import ContinuationSettings

SIZES = (50, 100, 200, 400)


def fold_guess(n: int):
    """The continuous fold sampled at the grid: ``(u, v, lam)`` with ``v = du/dtheta`` normalised."""
    lam_c, th = continuous_fold()
    xg = np.arange(1, n + 1) / (n + 1)
    u = -2 * np.log(np.cosh((xg - 0.5) * th / 2) / math.cosh(th / 4))
    v = -2 * ((xg - 0.5) / 2 * np.tanh((xg - 0.5) * th / 2) - np.tanh(th / 4) / 4)
    return u, v / np.linalg.norm(v), lam_c


def newton(G, J, z, tol=1e-14, maxit=40):
    for _ in range(maxit):
        Jz = J(z)
        dz = spla.spsolve(Jz.tocsc(), -G(z)) if sps.issparse(Jz) else np.linalg.solve(Jz, -G(z))
        z = z + dz
        if np.max(np.abs(dz)) <= tol * max(1.0, np.max(np.abs(z))):
            break
    else:
        raise AssertionError("Newton on the extended system did not converge")
    assert np.max(np.abs(G(z))) < 1e-11
    return z


def fold_sympy(n: int):
    """Fold of the discrete problem: extended system with sympy-lambdified derivatives."""
    E, u, lam = bratu_energy(n)
    v = sp.symbols(f"v1:{n + 1}")
    g = sp.Matrix([sp.diff(E, ui) for ui in u])
    H = g.jacobian(u)
    Hv = H * sp.Matrix(v)
    G = sp.Matrix.vstack(g, Hv, sp.Matrix([sum(vi ** 2 for vi in v) - 1]))
    Z = (*u, *v, lam)
    JG = G.jacobian(Z)
    fG = sp.lambdify([Z], G, modules="numpy")
    fJ = sp.lambdify([Z], JG, modules="numpy")
    u0, v0, l0 = fold_guess(n)
    z = newton(lambda z: np.asarray(fG(z), dtype=float).ravel(), lambda z: np.asarray(fJ(z), dtype=float),
               np.concatenate([u0, v0, [l0]]))
    return z[-1], z[:n], z[n:2 * n]


def fold_numpy(n: int):
    """The same fold with hand-derived sparse derivatives (``reference_bratu.fold_reference``,
    the benchmark's reference), its extended-system residual checked."""
    lam_f, u, v = fold_reference(n)
    h = 1.0 / (n + 1)
    K = sps.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csr") / h
    e = np.exp(u)
    G = np.concatenate([K @ u - lam_f * h * e, K @ v - lam_f * h * e * v, [v @ v - 1]])
    assert np.max(np.abs(G)) < 1e-11
    return lam_f, u, v


def _run(n: int):
    E, u, lam = bratu_energy(n)
    prob = EnergyProblem.from_sympy(E, u, lam)
    st = ContinuationSettings(p_min=0.0, p_max=4.0, ds=0.05, ds_max=0.2, user_params=(1.0,))
    br = continuation(prob, np.zeros(n), 0.0, st, PALC(),
                      stop=lambda s: s.kind == "user" and not s.stable)
    return prob, br


@pytest.fixture(scope="module")
def branches():
    return {n: _run(n) for n in SIZES}


def test_continuous_fold_constant():
    lam_c, theta = continuous_fold()
    assert lam_c == pytest.approx(LAM_C, abs=2e-15)
    assert theta == pytest.approx(4.798714560, abs=1e-8)


def test_energy_sign_and_gradient():
    """F is -h times the finite-difference Bratu operator; H(0) = K/h is positive definite."""
    n = 6
    E, u, lam = bratu_energy(n)
    prob = EnergyProblem.from_sympy(E, u, lam)
    h = 1 / (n + 1)
    rng = np.random.default_rng(11)
    q = rng.uniform(-1, 1, n)
    lv = 2.3
    uu = np.concatenate([[0], q, [0]])
    ref = -h * ((uu[2:] - 2 * uu[1:-1] + uu[:-2]) / h ** 2 + lv * np.exp(q))
    np.testing.assert_allclose(prob.residual(q, lv), ref, rtol=1e-13, atol=1e-13)
    assert np.min(np.linalg.eigvalsh(prob.hessian(np.zeros(n), 0.0).toarray())) > 0


def test_branch_shape(branches):
    for n, (prob, br) in branches.items():
        assert br.status is Status.KNOWN_POINT, br.message
        folds = br.select("fold")
        assert len(folds) == 1
        assert not br.select("branch_point")
        users = br.select("user")
        assert len(users) == 2
        assert users[0].index < folds[0].index < users[1].index
        assert abs(users[1].param - 1.0) <= 1e-10 and users[1].index == len(br) - 1
        # upper branch at lam = 1 has a much larger solution than the lower one
        assert np.max(users[1].state) > 5 * np.max(users[0].state)


@pytest.mark.parametrize("n", [50, 100])
def test_fold_matches_sympy_extended_system(branches, n):
    lam_ref, u_ref, v_ref = fold_sympy(n)
    fold = branches[n][1].select("fold")[0]
    assert abs(fold.param - lam_ref) <= 1e-9
    np.testing.assert_allclose(fold.state, u_ref, rtol=0, atol=1e-7)
    # the located tangent is along the null vector
    t = fold.tangent[:-1] / np.linalg.norm(fold.tangent[:-1])
    assert abs(abs(t @ v_ref) - 1) < 1e-7
    # the hand-derived sparse solve agrees with the sympy one
    lam_np, u_np, _ = fold_numpy(n)
    assert lam_np == pytest.approx(lam_ref, abs=1e-13)
    np.testing.assert_allclose(u_np, u_ref, rtol=0, atol=1e-11)


@pytest.mark.parametrize("n", SIZES)
def test_fold_matches_numpy_extended_system(branches, n):
    lam_ref, u_ref, _ = fold_numpy(n)
    fold = branches[n][1].select("fold")[0]
    assert abs(fold.param - lam_ref) <= 1e-9
    np.testing.assert_allclose(fold.state, u_ref, rtol=0, atol=1e-7)


def test_fold_converges_at_second_order(branches):
    hs = np.array([1.0 / (n + 1) for n in SIZES])
    lam_f = np.array([branches[n][1].select("fold")[0].param for n in SIZES])
    err = np.abs(lam_f - LAM_C)
    assert np.all(lam_f < LAM_C), "the discrete fold lies below the continuous one"
    assert np.all(np.diff(err) < 0)
    rate = np.polyfit(np.log(hs), np.log(err), 1)[0]
    assert rate == pytest.approx(2.0, abs=0.1)
    assert err[-1] < 2e-5


def test_stability_lower_and_upper(branches):
    for n, (prob, br) in branches.items():
        i_f = br.select("fold")[0].index
        assert np.all(br.n_unstable[:i_f] == 0), "lower branch is an energy minimum"
        assert np.all(br.n_unstable[i_f + 1:] == 1), "upper branch has one unstable direction"
        assert br.select("fold")[0].n_unstable == (0, 1)
        # the lower branch at lam = 1 is the minimiser of the energy: lower energy than the upper
        u_lo, u_hi = br.select("user")
        assert u_lo.energy < u_hi.energy
        assert u_lo.stable and not u_hi.stable
