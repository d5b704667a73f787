"""The unslit beam against independent references (tests/reference_elastica.py).

- inextensible, unshearable: the exact clamped-clamped elastica, error at fixed
  x_m decays as N^-2 (the inextensible limit of the always-extensible model is
  taken by Richardson extrapolation in 1/EA: EA = 1000 and 2000, error
  O(EA^-2) ~ 1e-9);
- extensible (and shearable): scipy's solve_bvp on the Reissner rod, 1e-4 at N = 160;
- onset: the engine's branch point equals the discrete linear eigenvalue (a
  hand-assembled quadratic form) and tends to the continuum values.
"""

import math

import numpy as np
import pytest

import reference_elastica as ref
from test_beam_support import beam_diagram, critical_strains, problem_of, rate, solve_at_xm
from slitcont import ContinuationSettings
from slitcont.beam import beam_model, buckling_strain
from slitcont.continuation import continuation
from slitcont.switching import switch_branch

T = 0.125


def _mode_guess(model, x_star):
    """Nodes on the shape x = x* (1 - cos 2 pi s)/2 with inextensible segments."""
    lay = model.layout
    S = lay.node_arclength
    names = [str(c) for c in model.coords]
    x = x_star * (1 - np.cos(2 * np.pi * S)) / 2
    dy = np.sqrt(np.diff(S) ** 2 - np.diff(x) ** 2)
    y = np.concatenate([[0.0], np.cumsum(dy)])
    eps0 = 1 - y[-1]
    q = np.zeros(len(names))
    for j in range(1, lay.segments):
        q[names.index(f"u_{j}")] = x[j]
        q[names.index(f"v_{j}")] = y[j] - (1 - eps0) * S[j]
    return q, eps0


def _inextensible_eps(N, x_star):
    model = beam_model(t=T, segments=N, shear=False)
    base = problem_of(model)
    vals = []
    for EA in (1e3, 2e3):
        q0, e0 = _mode_guess(model, x_star)
        vals.append(solve_at_xm(base.with_params(EA=EA), q0, e0, x_star)[1])
    return 2 * vals[1] - vals[0]


@pytest.mark.parametrize("x_star", [0.1, 0.25])
def test_inextensible_elastica_second_order(x_star):
    exact = ref.elastica_eps_at_xm(x_star)
    Ns = (10, 20, 40, 80, 160)
    errors = [_inextensible_eps(N, x_star) - exact for N in Ns]
    assert abs(rate(Ns, errors) - 2.0) < 0.2, errors
    assert abs(errors[-1]) < 2e-5 * (1 + 10 * x_star)
    # the discrete rod is stiffer in no direction: it undershoots eps at fixed x_m
    assert all(e < 0 for e in errors)


def _buckled_branch(N, shear, user):
    model = beam_model(t=T, segments=N, shear=shear)
    pr = problem_of(model)
    st = ContinuationSettings(p_min=0.0, p_max=max(user), ds=0.002, ds_max=0.005, user_params=user)
    trivial = continuation(pr, np.zeros(pr.n), 0.0, st, stop=lambda s: s.kind == "branch_point")
    bp = trivial.select("branch_point")[0]
    return bp, switch_branch(trivial, bp, st)


@pytest.mark.parametrize("shear", [False, True])
def test_extensible_rod_matches_solve_bvp(shear):
    user = (0.07, 0.1)
    refs = {e: ref.rod_bvp(e, T, shear) for e in user}
    _, br = _buckled_branch(160, shear, user)
    got = {}
    for s in br.special_points:
        if s.kind in ("user", "endpoint") and s.outputs["x_m"] > 0:
            got[round(s.param, 9)] = s.outputs
    for e in user:
        assert abs(got[e]["x_m"] - refs[e]["x_m"]) < 1e-4
        assert abs(got[e]["axial_force"] - refs[e]["P"]) < 1e-4 * refs[e]["P"] * 10
    # and it converges at second order towards the BVP
    errs = []
    for N in (40, 80):
        _, b = _buckled_branch(N, shear, user)
        x = [s.outputs["x_m"] for s in b.special_points if s.kind in ("user", "endpoint")
             and round(s.param, 9) == 0.07 and s.outputs["x_m"] > 0][0]
        errs.append(x - refs[0.07]["x_m"])
    errs.append(got[0.07]["x_m"] - refs[0.07]["x_m"])
    assert abs(rate((40, 80, 160), errs) - 2.0) < 0.2


@pytest.mark.parametrize("shear", [False, True])
def test_onset_is_the_discrete_linear_eigenvalue(shear):
    for N in (20, 40, 80):
        bp, _ = _buckled_branch(N, shear, (0.06,))
        assert abs(bp.param - ref.discrete_onset(N, T, shear)) < 1e-9


def test_onset_tends_to_the_continuum_values():
    # extensible, with and without shear: second-order convergence to the continuum root
    for shear in (False, True):
        cont = ref.continuum_onset(T, shear)
        assert abs(cont - buckling_strain(T, shear)) < 1e-12
        Ns = (40, 80, 160, 320)
        errs = [ref.discrete_onset(N, T, shear) - cont for N in Ns]
        assert abs(rate(Ns, errs) - 2.0) < 0.1
        assert abs(errs[-1]) < 1e-5
    # extensible without shear: eps (1 - eps) = pi^2 t^2 / 3
    e = buckling_strain(T, shear=False)
    assert abs(e * (1 - e) - math.pi ** 2 * T ** 2 / 3) < 1e-14
    # inextensible (EA -> oo): the critical load EA eps_b tends to Euler's 4 pi^2 EI, i.e.
    # eps_b -> pi^2 t^2 / 3 in units of the default EA
    euler = math.pi ** 2 * T ** 2 / 3
    for EA in (1e3, 1e4):
        d = ref.discrete_onset(320, T, False, EA=EA) * EA
        assert abs(d / euler - 1) < 1e-4 + 2 * euler / EA
    assert abs(buckling_strain(T, extensible=False) - euler) < 1e-15
    # the shear correction is the root of e (1 - e) + (EA/GA) e^2 = pi^2 t^2 / 3 (experiment: 0.046)
    eb = buckling_strain(T, shear=True)
    assert abs(eb - 0.046) < 0.001


def test_pitchfork_gives_both_buckled_branches_as_mirror_images():
    d = beam_diagram(t=T, segments=40, settings=None)
    assert d.exploration.failures == []
    bps = sorted([p for p in d.graph.points if p.kind == "branch_point"], key=lambda p: p.eps)
    bp = bps[0]
    assert abs(bp.eps - ref.discrete_onset(40, T, True)) < 1e-9
    assert d.graph.degree(bp.id) == 4
    c_right, c_left = critical_strains(d.graph, +1), critical_strains(d.graph, -1)
    assert c_right.opening.kind == c_left.opening.kind == "endpoint"  # stable to the window's top
    assert abs(c_right.opening.x_m + c_left.opening.x_m) < 1e-8
    for eps in (0.05, 0.07, 0.09):
        xs = sorted(x for _, x in d.graph.stable_states_at(eps))
        assert len(xs) == 2 and abs(xs[0] + xs[1]) < 1e-3 * abs(xs[1])
