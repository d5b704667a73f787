"""A clamped-clamped discrete elastica under an axial load P (EI = L = 1).

Discretisation (staggered, second order):

- N rigid links of length h = 1/N; link i (i = 1..N) spans s in [(i-1)h, ih] and
  has angle phi_i, its value at the link midpoint s_i = (i - 1/2) h.
- Interior hinges between links i and i+1 (distance h between midpoints) store
  EI/h (phi_{i+1} - phi_i)^2 / 2.
- Clamps: phi = 0 at the walls s = 0 and s = 1, half a cell (h/2) from the first
  and last midpoints, so the wall hinges have stiffness EI/(h/2) and store
  2 EI/h phi_1^2 / 2 and 2 EI/h phi_N^2 / 2 (the "half cell").
- The load does work P (1 - sum_i h cos phi_i) (end shortening), so the energy is
  E = U - P (1 - sum_i h cos phi_i).
- Zero lateral end displacement, sum_i h sin phi_i = 0, is satisfied exactly by
  eliminating the last angle: phi_N = -asin(sum_{i<N} sin phi_i), cos phi_N =
  sqrt(1 - (sum_{i<N} sin phi_i)^2) (valid for |phi_N| < pi/2). The coordinates
  are phi_1..phi_{N-1}; E(-phi) = E(phi), so the buckling is a pitchfork.

Linearised at phi = 0 in the reduced coordinates phi = T r, T = [I; -1^T]:
E ~ r^T (K_r - P G_r) r / 2 with K_r = T^T K T, K = EI/h tridiag(-1, 2, -1) with
3 in the two corner entries, and G_r = h T^T T. The smallest eigenvalue of
K_r v = P G_r v (scipy.linalg.eigh) has the mode phi_i = sin(2 pi (i - 1/2) h),
whose eigenvalue is 4 N^2 sin^2(pi/N) = 4 pi^2 (1 - pi^2/(3 N^2) + ...): second
order convergence to the clamped-clamped Euler load 4 pi^2.

Post-buckling (exact elastica): with alpha the largest angle (at the inflection
points s = 1/4, 3/4), P / (4 pi^2) = (2 K(k) / pi)^2, k = sin(alpha / 2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla
import sympy as sp
from scipy.special import ellipk

from slitcont.branch import Status
from slitcont.continuation import PALC, continuation
from slitcont.problem import EnergyProblem
from slitcont.settings import ContinuationSettings
from slitcont.switching import switch_branch

SIZES = (20, 40, 80)


def elastica_energy(N: int):
    h = sp.Rational(1, N)
    phi = sp.symbols(f"phi1:{N}")
    P = sp.Symbol("P")
    S = sp.Add(*[sp.sin(f) for f in phi])
    ang = [*phi, -sp.asin(S)]
    U = sp.Add(*[(ang[i + 1] - ang[i]) ** 2 for i in range(N - 1)]) / (2 * h) \
        + 2 * (ang[0] ** 2 + ang[-1] ** 2) / (2 * h)
    shortening = 1 - h * (sp.Add(*[sp.cos(f) for f in phi]) + sp.sqrt(1 - S ** 2))
    return U - P * shortening, phi, P


def all_angles(r: np.ndarray) -> np.ndarray:
    """The N link angles from the N-1 coordinates."""
    return np.append(r, -np.arcsin(np.sum(np.sin(r))))


def linearised(N: int):
    """``(K_r, G_r)`` of the reduced coordinates, by hand (not from the engine)."""
    h = 1.0 / N
    d = np.full(N, 2.0)
    d[0] = d[-1] = 3.0
    K = (np.diag(d) - np.diag(np.ones(N - 1), 1) - np.diag(np.ones(N - 1), -1)) / h
    T = np.vstack([np.eye(N - 1), -np.ones((1, N - 1))])
    return T.T @ K @ T, h * T.T @ T


def eig_load(N: int):
    K_r, G_r = linearised(N)
    w, V = sla.eigh(K_r, G_r)
    return w, V


def closed_form_load(N: int) -> float:
    return 4 * N ** 2 * math.sin(math.pi / N) ** 2


@pytest.fixture(scope="module")
def straight():
    out = {}
    for N in SIZES:
        E, phi, P = elastica_energy(N)
        prob = EnergyProblem.from_sympy(E, phi, P)
        st = ContinuationSettings(p_min=0.0, p_max=45.0, ds=0.5, ds_max=2.0)
        br = continuation(prob, np.zeros(N - 1), 30.0, st, PALC())
        out[N] = (prob, br)
    return out


@pytest.fixture(scope="module")
def buckled(straight):
    out = {}
    for N in SIZES:
        prob, br = straight[N]
        bp = br.select("branch_point")[0]
        Pc = bp.param
        st = ContinuationSettings(p_min=0.0, p_max=1.05 * Pc, user_params=(1.02 * Pc,))
        out[N] = switch_branch(br, bp, st)
    return out


@pytest.mark.parametrize("N", SIZES)
def test_linearisation_matches_engine_hessian(straight, N):
    prob, _ = straight[N]
    K_r, G_r = linearised(N)
    z = np.zeros(N - 1)
    for P in (0.0, 10.0, 39.0):
        np.testing.assert_allclose(prob.hessian(z, P).toarray(), K_r - P * G_r, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(prob.residual(z, 17.0), 0.0)


@pytest.mark.parametrize("N", SIZES)
def test_smallest_eigenvalue_is_closed_form(N):
    w, V = eig_load(N)
    assert w[0] == pytest.approx(closed_form_load(N), rel=1e-12)
    assert w[1] > 1.9 * w[0], "simple eigenvalue, well separated"
    phi = all_angles(V[:, 0])      # linear: phi_N = -sum
    mode = np.sin(2 * np.pi * (np.arange(1, N + 1) - 0.5) / N)
    assert abs(abs(phi @ mode) / (np.linalg.norm(phi) * np.linalg.norm(mode)) - 1) < 1e-10


@pytest.mark.parametrize("N", SIZES)
def test_branch_point_on_straight_branch_is_smallest_eigenvalue(straight, N):
    prob, br = straight[N]
    assert br.status is Status.PARAM_BOUND
    assert np.all(br.state == 0.0)
    bps = br.select("branch_point")
    assert len(bps) == 1, "only the first buckling load below P = 45"
    w, _ = eig_load(N)
    assert abs(bps[0].param - w[0]) <= 1e-9
    assert bps[0].n_unstable == (0, 1)
    assert np.all(br.n_unstable[br.param < w[0] - 1e-6] == 0)
    assert np.all(br.n_unstable[br.param > w[0] + 1e-6] == 1)


def test_branch_point_converges_to_euler_load_at_second_order(straight):
    Ns = np.array(SIZES, dtype=float)
    err = np.array([4 * math.pi ** 2 - straight[N][1].select("branch_point")[0].param for N in SIZES])
    assert np.all(err > 0)
    ratios = err[:-1] / err[1:]
    assert np.all((ratios > 3.7) & (ratios < 4.3)), ratios
    rate = np.polyfit(np.log(Ns), np.log(err), 1)[0]
    assert rate == pytest.approx(-2.0, abs=0.05)
    # leading term of the error: 4 pi^4 / (3 N^2)
    assert err[-1] == pytest.approx(4 * math.pi ** 4 / (3 * 80 ** 2), rel=2e-3)


@pytest.mark.parametrize("N", SIZES)
def test_switch_gives_mirror_image_buckled_branches(straight, buckled, N):
    prob, br = straight[N]
    sw = buckled[N]
    assert sw.status is Status.PARAM_BOUND, sw.message
    bp = br.select("branch_point")[0]
    # passes through the branch point, where the state is straight
    i_bp = [s.index for s in sw.special_points if s.kind == "branch_point"]
    assert len(i_bp) == 1
    assert sw.param[i_bp[0]] == bp.param and np.all(sw.state[i_bp[0]] == 0.0)
    # two mirror images at the same load: at the user value and at the window edge
    users = sw.select("user")
    assert len(users) == 2
    ends = [s for s in sw.special_points if s.kind == "endpoint"]
    assert len(ends) == 2
    for a, b in (users, ends):
        assert abs(a.param - b.param) <= 1e-12 * a.param
        np.testing.assert_allclose(a.state, -b.state, rtol=0, atol=1e-8)
        assert np.max(np.abs(a.state)) > 0.2
        assert a.index < i_bp[0] < b.index
    assert abs(ends[0].param - 1.05 * bp.param) <= 1e-9
    # the buckled branch is stable (supercritical) and leaves along the eigenmode
    assert np.all(sw.n_unstable[np.abs(sw.state).max(axis=1) > 1e-3] == 0)
    w, V = eig_load(N)
    t = sw.special_points[[s.kind for s in sw.special_points].index("branch_point")].tangent[:-1]
    assert abs(abs(t @ V[:, 0]) / (np.linalg.norm(t) * np.linalg.norm(V[:, 0])) - 1) < 1e-6


@pytest.mark.parametrize("N", SIZES)
def test_buckled_states_satisfy_constraint_and_elastica(buckled, N):
    sw = buckled[N]
    h = 1.0 / N
    for u in buckled[N].select("user"):
        phi = all_angles(u.state)
        assert abs(np.sum(h * np.sin(phi))) < 1e-14          # no lateral end displacement
        assert 1 - np.sum(h * np.cos(phi)) > 0               # the column shortens
        np.testing.assert_allclose(phi, -phi[::-1], rtol=0, atol=1e-7)  # deflection symmetric about s = 1/2
        # exact elastica: P / Pc = (2 K(k) / pi)^2, k = sin(alpha/2); alpha sampled at midpoints
        alpha = np.max(np.abs(phi))
        ratio = (2 * ellipk(math.sin(alpha / 2) ** 2) / math.pi) ** 2
        Pc = [s for s in sw.special_points if s.kind == "branch_point"][0].param
        assert u.param / Pc == pytest.approx(ratio, abs=0.05 * (u.param / Pc - 1) * (20 / N) ** 2)
