"""The slit law in the engine: unilateral coordinates, mode events, admissibility, cone stability.

Closed-form toys (one unilateral coordinate theta, multiplier lambda = dE/dtheta):

- smooth:  E = theta^2/2 - p theta. Closed: lambda = -p (admissible for p <= 0);
  open: theta = p (admissible for p >= 0). The slit opens smoothly at p = 0.
- snap:    E = -theta^2/2 + theta^4/4 - p theta. Closed: lambda = -p; open:
  p = theta^3 - theta, which leaves theta = 0 backwards (dp/dtheta = -1) and
  folds at theta = 1/sqrt(3), p = -2/(3 sqrt 3). At p = 0 the closed state has
  no admissible continuation: it snaps to the open branch above the fold.
"""

import math

import numpy as np
import pytest
import sympy as sp

from slitcont import ContinuationSettings, EnergyProblem
from slitcont.continuation import cone_stable, continuation
from slitcont.explore import explore
from slitcont.graph import BifurcationGraph

th, p, x = sp.symbols("theta p x")
FOLD = -2 / (3 * math.sqrt(3))


def smooth_problem():
    return EnergyProblem.from_sympy(th**2 / 2 - p * th, [th], p, unilateral=[th])


def snap_problem():
    # a second, bilateral coordinate x coupled weakly so that the modes have free coordinates
    E = -th**2 / 2 + th**4 / 4 - p * th + (x - th / 10) ** 2 / 2
    return EnergyProblem.from_sympy(E, [x, th], p, unilateral=[th], outputs={"x_m": th})


def test_smooth_opening_located_and_classified():
    st = ContinuationSettings(p_min=-1, p_max=1, ds=0.05)
    ex = explore(smooth_problem(), [0.0], -1.0, st)
    assert ex.failures == []
    assert sorted(ex.modes_searched) == [(), (0,)]
    g = BifurcationGraph.from_exploration(ex, observable="theta")
    ev = [q for q in g.points if q.kind in ("slit_opening", "slit_closing")]
    assert len(ev) == 1
    assert ev[0].kind == "slit_opening" and ev[0].continuation == "smooth"
    assert abs(ev[0].eps) < 1e-10
    assert g.degree(ev[0].id) == 4
    # open branch is theta = p on its admissible part
    for b in g.branches:
        if b.open_slits == [0]:
            e, t = np.array(b.eps), np.array(b.theta)[:, 0]
            assert np.max(np.abs(t - e)) < 1e-9


def test_snap_opening_fold_and_stability():
    st = ContinuationSettings(p_min=-1, p_max=0.5, ds=0.02, ds_max=0.05)
    ex = explore(snap_problem(), [0.0, 0.0], -1.0, st)
    assert ex.failures == []
    g = BifurcationGraph.from_exploration(ex)
    (ev,) = [q for q in g.points if q.kind in ("slit_opening", "slit_closing")]
    assert ev.kind == "slit_opening" and ev.continuation == "snap"
    assert abs(ev.eps) < 1e-10
    assert ev.stable is False  # open direction is energy-decreasing there
    folds = g.select("fold")
    adm_folds = [f for f in folds if f.admissible]
    assert len(adm_folds) == 1
    assert abs(adm_folds[0].eps - FOLD) < 1e-10
    assert abs(adm_folds[0].state[1] - 1 / math.sqrt(3)) < 1e-5
    # stable above the fold on the open branch (theta > 1/sqrt 3), unstable below
    for b in g.branches:
        if b.open_slits != [0]:
            continue
        t = np.array(b.theta)[:, 0]
        st_ = np.array(b.stable)
        inner = (t > 1 / math.sqrt(3) + 1e-3)
        assert np.all(st_[inner])
        assert not np.any(st_[(t < 1 / math.sqrt(3) - 1e-3) & (t > -1 / math.sqrt(3) + 1e-3)])
    # bistable between the fold and the opening: closed state and open state
    assert len(g.stable_states_at(-0.2)) == 2
    assert len(g.stable_states_at(0.2)) == 1


def test_complementarity_at_every_admissible_point():
    st = ContinuationSettings(p_min=-1, p_max=0.5, ds=0.02, ds_max=0.05)
    ex = explore(snap_problem(), [0.0, 0.0], -1.0, st)
    tol = 1e-8
    n_checked = 0
    for br in ex.branches:
        theta = br.state[:, 1]
        lam = br.multipliers[:, 0]
        adm = br.admissible
        assert np.all(theta[adm] >= -tol)
        assert np.all(lam[adm] >= -tol)
        assert np.all(np.abs(theta[adm] * lam[adm]) <= tol)
        # and inadmissible points really violate it
        assert np.all((theta[~adm] < -1e-9) | (lam[~adm] < -1e-9))
        n_checked += adm.sum()
    assert n_checked > 50


def test_trace_inadmissible_off_stops_at_event():
    st = ContinuationSettings(p_min=-1, p_max=1, ds=0.05, trace_inadmissible=False)
    br = continuation(smooth_problem(), [0.0], -1.0, st)
    assert br.status.name == "INADMISSIBLE"
    assert abs(br.param[-1]) < 1e-10
    assert br.special_points[-1].kind == "slit_opening"


def test_negative_unilateral_start_is_rejected():
    with pytest.raises(ValueError, match="negative unilateral"):
        continuation(smooth_problem(), [-0.1], 0.0)


@pytest.mark.parametrize("c, expected", [(2.0, True), (-2.0, False), (0.5, True), (-0.5, True)])
def test_cone_condition_two_degenerate(c, expected):
    """At theta = 0, p = 0 both multipliers vanish; H = [[1, c], [c, 1]].

    The critical cone is the nonnegative quadrant: stable iff H is strictly
    copositive, i.e. c > -1. For c = 2 H is indefinite (the free Hessian
    says unstable) yet the constrained point is a strict minimum.
    """
    a, b = sp.symbols("a b")
    E = (a**2 + b**2) / 2 + c * a * b - p * (a + b)
    prob = EnergyProblem.from_sympy(E, [a, b], p, unilateral=[a, b])
    assert cone_stable(prob, np.zeros(2), 0.0, mode=()) is expected
    # away from degeneracy (p < 0: strongly active) the closed point is always stable
    assert cone_stable(prob, np.zeros(2), -0.1, mode=()) is True
    indefinite = np.min(np.linalg.eigvalsh([[1, c], [c, 1]])) < 0
    assert indefinite == (abs(c) > 1)


def test_cone_condition_single_degenerate_equals_enlarged_hessian():
    """One degenerate coordinate: the cone is a half-space, so the test is H on F + D."""
    a = sp.symbols("a")
    for coupling, expected in ((0.5, True), (1.5, False)):
        E = x**2 / 2 + a**2 / 2 + coupling * x * a - p * a
        prob = EnergyProblem.from_sympy(E, [x, a], p, unilateral=[a])
        assert cone_stable(prob, np.zeros(2), 0.0, mode=()) is expected


def test_no_inadmissible_half_branch_when_not_tracing():
    """With trace_inadmissible off, the opened mode's half-branch that leaves the admissible set
    at once (theta < 0 below the event) ends after one step instead of running to the window edge."""
    st = ContinuationSettings(p_min=-1, p_max=1, ds=0.05, trace_inadmissible=False)
    ex = explore(smooth_problem(), [0.0], -1.0, st)
    assert all(b.admissible.all() for b in ex.branches)
    assert sum(len(b) for b in ex.branches) < 45
    opened = [b for b in ex.branches if b.mode == (0,) and len(b) > 1]
    assert len(opened) == 1 and abs(opened[0].param[-1] - 1.0) < 1e-12


def test_many_degenerate_constraints_do_not_raise():
    """At zero load every contact multiplier of a 15-fibre slit vanishes: stability there uses the
    copositivity test on the Schur complement, which scales (no enumeration of 2^15 subsets)."""
    ts = sp.symbols("t0:15")
    prob = EnergyProblem.from_sympy(sum(t**2 / 2 - p * t for t in ts), list(ts), p, unilateral=list(ts))
    assert cone_stable(prob, np.zeros(15), 0.0, mode=()) is True
    ex = explore(prob, np.zeros(15), -1.0, ContinuationSettings(p_min=-1, p_max=1, ds=0.05))
    # all 15 open at p = 0 and none alone: the branch with all of them open (t_i = p) is followed,
    # and the failure says that the other 2^14 subsets were not tried
    (note,) = ex.failures
    assert note.startswith("slit_opening at p = ") and ("15 unilateral coordinates switch at once" in note)
    every = [br for br in ex.branches if len(br.mode) == 15]
    assert every and all(np.allclose(br.state[k], br.param[k]) for br in every for k in range(len(br)))
    assert max(br.param.max() for br in every) == pytest.approx(1.0)
    # an indefinite Schur complement with a positive coupling is still strictly copositive (the
    # positive entry only adds curvature on the cone); with a negative one of 3 it is not
    E_ind = sum(t**2 / 2 for t in ts) + 3 * ts[0] * ts[1] - p * sum(ts)
    prob2 = EnergyProblem.from_sympy(E_ind, list(ts), p, unilateral=list(ts))
    assert cone_stable(prob2, np.zeros(15), 0.0, mode=()) is True
    E_neg = sum(t**2 / 2 for t in ts) - 3 * ts[0] * ts[1] - p * sum(ts)
    prob3 = EnergyProblem.from_sympy(E_neg, list(ts), p, unilateral=list(ts))
    assert cone_stable(prob3, np.zeros(15), 0.0, mode=()) is False


@pytest.mark.parametrize("c", [0.0, 0.5])
def test_two_coordinates_that_open_at_one_parameter_open_together(c):
    """Two unilateral coordinates loaded alike, E = (a^2 + b^2)/2 + c a b - p (a + b) + x^2/2
    (a, b >= 0; c < 1): both multipliers -p vanish at p = 0, and neither opens alone (the other's
    multiplier (c - 1) p would be negative). The event of one coordinate is the other's too, so the
    explorer switches both: the admissible open branch is a = b = p / (1 + c), stable."""
    a, b = sp.symbols("a b")
    E = (a**2 + b**2) / 2 + c * a * b - p * (a + b) + x**2 / 2
    prob = EnergyProblem.from_sympy(E, [x, a, b], p, unilateral=[a, b])
    ex = explore(prob, [0.0, 0.0, 0.0], -1.0, ContinuationSettings(p_min=-1, p_max=1, ds=0.05,
                                                                   trace_inadmissible=False))
    assert ex.failures == []
    both = [br for br in ex.branches if br.mode == (1, 2)]
    assert both, f"modes searched: {ex.modes_searched}"
    ok = [(br, k) for br in both for k in range(len(br)) if br.admissible[k] and br.param[k] > 1e-3]
    assert ok and max(br.param[k] for br, k in ok) == pytest.approx(1.0)
    for br, k in ok:
        np.testing.assert_allclose(br.state[k, 1:], br.param[k] / (1 + c), rtol=1e-9)
        assert br.stable[k]
    # the single openings leave the admissible set at once: nothing admissible beyond p = 0
    for br in ex.branches:
        if len(br.mode) == 1:
            assert not any(br.admissible[k] and br.param[k] > 1e-6 for k in range(len(br)))
