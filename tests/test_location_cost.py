"""What locating an event costs, and that the cheaper ways give the same points.

- A parameter target (a user value, the window's edge) is the branch's point at exactly that
  parameter: Newton at fixed p from the step's Hermite interpolant, without Brent's trials.
- A location's trials for events read off the state (slit events, targets, bounds) are not
  factorised; the located point is (its tangent and stability as any other point's).
- An assembled problem keeps the energy, residual and dE/dp of its last linearisations: asked at
  the same (q, p) it returns what a fresh evaluation returns.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from bratu_models import bratu1d_elements, bratu2d_elements
from slitcont import ContinuationSettings, continuation
from slitcont.beam import Slit, beam_model, beam_params

modes = importlib.import_module("slitcont._modes")


class _Counter:
    """Counts the engine's linearisations and factorisations of H (monkeypatched ModeSystem)."""

    def __init__(self, monkeypatch):
        self.lin = self.fact = 0
        lin, fact = modes.ModeSystem.linearize, modes.ModeSystem.factor_hessian

        def counted_lin(sys_, *a, **k):
            self.lin += 1
            return lin(sys_, *a, **k)

        def counted_fact(sys_, *a, **k):
            self.fact += 1
            return fact(sys_, *a, **k)

        monkeypatch.setattr(modes.ModeSystem, "linearize", counted_lin)
        monkeypatch.setattr(modes.ModeSystem, "factor_hessian", counted_fact)


def _bratu1d_residual(u, lam):
    n = len(u)
    h = 1.0 / (n + 1)
    K = sps.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csc") / h
    return K, K @ u - lam * h * np.exp(u)


def test_a_target_is_the_branch_at_exactly_its_parameter():
    """User values on both sides of the fold: each point at p = target to the bit, solving the
    discrete Bratu equations (an independent Newton from it moves it by round-off only)."""
    n = 60
    prob = bratu1d_elements(n)
    st = ContinuationSettings(p_min=0.0, p_max=4.0, ds=0.05, ds_max=0.2, user_params=(1.0, 3.0))
    br = continuation(prob, np.zeros(n), 0.0, st, stop=lambda s: s.kind == "user" and float(np.max(s.state)) > 1.3)
    users = [s for s in br.special_points if s.kind == "user"]
    assert [s.param for s in users] == [1.0, 3.0, 3.0]           # 3 below and above the fold
    for s in users:
        assert s.status.value == "converged"
        u = np.asarray(s.state, dtype=float)
        K, F = _bratu1d_residual(u, s.param)
        assert np.max(np.abs(F)) < 1e-10
        J = K - sps.diags(s.param / (n + 1) * np.exp(u))
        du = spla.spsolve(J.tocsc(), -F)
        assert np.max(np.abs(du)) < 1e-10
    lower, upper = users[1], users[2]
    assert np.max(upper.state) > 2 * np.max(lower.state)         # two states, not one twice
    assert upper.stable is False and lower.stable is True


def test_a_target_without_its_newton_falls_back_to_bracketing(monkeypatch):
    """Where Newton at fixed p from the interpolant is refused (forced here; at a fold it is nearly
    singular), Brent's bracketing locates the target as before: the same points to 1e-10, at the
    cost of its trials."""
    n = 30
    prob = bratu1d_elements(n)
    st = ContinuationSettings(p_min=0.0, p_max=4.0, ds=0.05, ds_max=0.2, user_params=(3.0,))

    def run():
        br = continuation(prob, np.zeros(n), 0.0, st,
                          stop=lambda s: s.kind == "user" and float(np.max(s.state)) > 1.3)
        return [s for s in br.special_points if s.kind == "user"]

    with monkeypatch.context() as mp:
        counter = _Counter(mp)
        direct = run()
        lin_direct = counter.lin
    cont = importlib.import_module("slitcont.continuation")
    monkeypatch.setattr(cont, "_locate_target", lambda *a, **k: None)
    with monkeypatch.context() as mp:
        counter = _Counter(mp)
        bracketed = run()
        lin_bracketed = counter.lin
    assert len(direct) == len(bracketed) == 2
    assert lin_direct + 8 <= lin_bracketed        # two targets; measured 135 against 150
    for a, b in zip(direct, bracketed):
        assert a.param == b.param == 3.0
        np.testing.assert_allclose(a.state, b.state, atol=1e-10, rtol=0)


@pytest.fixture(scope="module")
def slit_rod():
    model = beam_model(t=0.125, segments=24, slits=[Slit("right", 0.0, 0.6)])
    return model.problem().with_params(**beam_params(model.layout))


def test_location_trials_are_not_factorised(slit_rod, monkeypatch):
    """The right-buckled rod opens its strips one by one; each opening is located by Brent's trials,
    which are not factorised: at least one factorisation fewer than linearisations per opening
    (with factorised trials: one fewer in all). The openings are the same points as with
    factorised trials, and each is a full point (tangent, stability)."""
    from slitcont import switch_branch
    st = ContinuationSettings(p_min=0.001, p_max=0.07, ds=0.002, ds_max=0.005)
    br = continuation(slit_rod, np.zeros(slit_rod.n), 0.001, st)
    bp = [s for s in br.special_points if s.kind == "branch_point"]
    assert len(bp) == 1
    with monkeypatch.context() as mp:
        counter = _Counter(mp)
        side = switch_branch(br, bp[0], st)
    openings = [s for s in side.special_points if s.kind == "slit_opening"]
    assert len(openings) >= 4, "the buckled rod opens its strips"
    assert counter.lin - counter.fact >= len(openings)
    for s in openings:
        assert s.status.value == "converged"
        assert s.tangent is not None and np.all(np.isfinite(s.tangent))
        assert s.stable in (True, False)
    cont = importlib.import_module("slitcont.continuation")
    monkeypatch.setattr(cont._Stepper, "value", lambda self, s, hermite=False: self(s, hermite))
    factorised = [s for s in switch_branch(br, bp[0], st).special_points if s.kind == "slit_opening"]
    assert len(factorised) == len(openings)
    for a, b in zip(openings, factorised):
        assert abs(a.param - b.param) < 1e-12
        assert a.stable == b.stable


def test_assembled_memo_returns_fresh_values():
    """Energy, residual and dE/dp after a linearisation at (q, p) equal a fresh problem's, to
    round-off; at another p or after with_params they are recomputed, not recalled."""
    prob = bratu2d_elements(12)
    fresh = bratu2d_elements(12).with_params()            # a clone: its own (empty) memory
    rng = np.random.default_rng(5)
    q = rng.uniform(0.0, 1.0, prob.n)
    F, _, _ = prob.linearization(q, 4.0)
    assert prob._recall(q, 4.0) is not None
    assert prob._recall(q, 4.5) is None
    assert prob.energy(q, 4.0) == pytest.approx(fresh.energy(q, 4.0), rel=1e-14, abs=1e-14)
    np.testing.assert_allclose(prob.residual(q, 4.0), fresh.residual(q, 4.0), rtol=1e-13, atol=1e-14)
    np.testing.assert_array_equal(prob.residual(q, 4.0), F)
    assert prob.dE_dp(q, 4.0) == pytest.approx(fresh.dE_dp(q, 4.0), rel=1e-13)
    # what the energy's p-derivative is (E = sum |grad u|^2/2 - lam exp(u) ...): a difference quotient
    d = (fresh.energy(q, 4.0 + 1e-6) - fresh.energy(q, 4.0 - 1e-6)) / 2e-6
    assert prob.dE_dp(q, 4.0) == pytest.approx(d, rel=1e-7)
    q2 = q.copy()
    q2[3] += 1e-12                                         # one bit of state off: not recalled
    assert prob._recall(q2, 4.0) is None
    assert prob.energy(q2, 4.0) == pytest.approx(fresh.energy(q2, 4.0), rel=1e-14)
    other = prob.with_params()
    assert other._recall(q, 4.0) is None
