"""Limits of the slit truss's hinge stiffness, each against what the limit must give.

* Stiff hinge (kappa_theta -> infinity): the opening strain eps_o does not depend on kappa_theta
  (the contact moment vanishes at theta = 0 whatever the stiffness: the closed-form reference),
  the opening is smooth both ways, and the open angle falls as 1/kappa_theta (kappa_theta * theta
  converges). Up to 1e8 ks this needs the engine's tolerances on theta to follow its scale
  (moment / kappa_theta, the truss's coordinate scale): with absolute tolerances an opening of
  1e-9 rad was taken for round-off and the open branch ran on below eps_o with theta < 0.
* Free hinge (kappa_theta = 0): besides the straight rest state the truss has a second
  stress-free configuration, open, with both springs at rest length and both side hinges at
  their rest angle: x = sin(theta/2) = 2 lH / (1 + lH^2) (from |R1 - B| = 1 and bar _|_ spring).
* Free side hinges (kappa_alpha = 0): the straight truss buckles at eps_b = 0, the rest state
  itself; a scene says so instead of starting a continuation on a branch point.
"""

from __future__ import annotations

import numpy as np
import pytest

import reference_truss as ref
from slitcont.pipeline import bifurcation_graph
from slitcont.quasistatic import protocol_analysis
from slitcont.scene import SceneError, load_scene
from slitcont.truss import truss_model

STIFF = (1e2, 1e4, 1e6, 1e8)
EPS_PROBE = 0.08  # on the open branch, above eps_o


@pytest.fixture(scope="module")
def truss_problem():
    return truss_model(kappa_alpha=0.048, kappa_theta=0.03).problem()


@pytest.fixture(scope="module")
def stiff_walks(truss_problem):
    sc = load_scene("models/truss_snapping.toml")
    out = {}
    for k in STIFF:
        res = protocol_analysis(truss_problem.with_params(kappa_theta=k), (sc.protocol.eps_min, sc.protocol.eps_max),
                                sc.settings(), branches="right")
        out[k] = res
    return out


def test_with_params_follows_the_angle_scale(truss_problem):
    i = truss_problem.coord_names.index("theta")
    for k, expected in ((0.0, 1.0), (0.5, 1.0), (1e6, 1e-6)):
        assert truss_problem.with_params(kappa_theta=k).coordinate_scale[i] == pytest.approx(expected, rel=1e-15)


@pytest.mark.parametrize("kappa", STIFF)
def test_stiff_hinge_opens_smoothly_at_the_closed_form_strain(stiff_walks, kappa):
    res = stiff_walks[kappa]
    assert res.failures == []
    eps_o = ref.opening_strain(kappa_alpha=0.048, kappa_theta=kappa)
    walk = [(s["from"], s["to"], s["drive"], s["instability"], s["continuous"]) for s in res.switches[0]]
    assert walk == [("flat", "rb", "up", "branch_point", True), ("rb", "rs", "up", "slit_opening", True),
                    ("rs", "rb", "down", "slit_opening", True), ("rb", "flat", "down", "branch_point", True)]
    for s in res.switches[0][1:3]:
        assert s["eps"] == pytest.approx(eps_o, abs=1e-8)
    assert res.switches[0][0]["eps"] == pytest.approx(ref.eps_b(0.048), abs=1e-10)
    rs = next(st for st in res.states if st.label == "rs")
    assert rs.stable_range[0] == pytest.approx(eps_o, abs=1e-8), "no open state below eps_o"


def test_stiff_hinge_angle_falls_as_one_over_kappa(stiff_walks):
    moment = []
    for k in STIFF:
        rs = next(st for st in stiff_walks[k].states if st.label == "rs")
        theta = float(np.ravel(rs.theta_at(EPS_PROBE))[0])
        assert theta > 0
        moment.append(k * theta)
    # kappa theta -> the rigid truss's contact moment; the correction is O(1/kappa)
    for a, b, k in zip(moment[1:], moment[2:], STIFF[1:]):
        assert abs(a / b - 1) < 50 / k
    assert abs(moment[-2] / moment[-1] - 1) < 1e-5


def test_free_hinge_has_a_second_stress_free_state():
    sc = load_scene("models/truss_snapping.toml", overrides=["model.kappa_theta=0"])
    # the open state is disconnected from the rest state: deflation (on two strains) finds it
    graph = bifurcation_graph(sc, grid=2)
    lH = sc.model.lH
    x_expected = 2 * lH / (1 + lH ** 2)
    stable = {b: x for b, x in graph.stable_states_at(0.0)}
    open_at_rest = [(b, x) for b, x in stable.items() if next(s for s in graph.branches if s.id == b).open_slits]
    closed_at_rest = [(b, x) for b, x in stable.items() if not next(s for s in graph.branches if s.id == b).open_slits]
    assert len(open_at_rest) == 1 and open_at_rest[0][1] == pytest.approx(x_expected, abs=1e-8)
    assert len(closed_at_rest) == 1 and closed_at_rest[0][1] == pytest.approx(0.0, abs=1e-12)


def test_free_side_hinges_are_refused_with_the_reason():
    with pytest.raises(SceneError, match=r"model.kappa_alpha = 0.0 is out of range for a protocol: allowed "
                                         r"kappa_alpha > 0 \(without it the straight truss buckles at eps_b = 0"):
        load_scene("models/truss.toml", overrides=["model.kappa_alpha=0"])


# ----------------------------------------------------------------------------- vanishing slit
SHALLOW = (0.01, 0.02, 0.04)
X_PROBE = 0.09  # on the buckled branch, past the shallow slit's opening (~0.0503)


@pytest.fixture(scope="module")
def shallow_walks():
    """Protocol analyses (right branch, N = 40) of the unslit beam and of shallow right slits at z = 0."""
    from slitcont.pipeline import analyse

    common = ["model.segments=40", "protocol.branches=right"]
    unslit = analyse(load_scene("models/beam_unslit.toml", overrides=common), "protocol")
    slit = {s: analyse(load_scene("models/beam_s06.toml", overrides=common + [f"model.slits.0.s={s}"]), "protocol")
            for s in SHALLOW}
    return unslit, slit


def _x_m(result, eps):
    (st,) = [s for s in result.transitions.states if s.direction == "right" and s.contains(eps)]
    return st.x_m_at(eps)


@pytest.mark.parametrize("s", SHALLOW)
def test_shallow_slit_opens_smoothly_with_the_unslit_states(shallow_walks, s):
    unslit, slit = shallow_walks
    res = slit[s]
    assert res.failures == []
    tg = res.transitions
    assert sorted(st.label for st in tg.states) == ["flat", "rb", "rs"]
    assert not any(st.artefact for st in tg.states)
    assert tg.multistability["max"] == 1  # one stable state at every strain (the unslit beam's)
    opening = [t for t in tg.transitions if t.instability == "slit_opening"]
    assert opening and all(t.continuous for t in opening), "a vanishing slit opens without a jump"
    eps_b = [t.eps for t in unslit.transitions.transitions if t.instability == "branch_point"][0]
    assert [t.eps for t in tg.transitions if t.instability == "branch_point"][0] == pytest.approx(eps_b, abs=1e-10)


def test_shallow_slit_converges_to_the_unslit_beam(shallow_walks):
    unslit, slit = shallow_walks
    x0 = _x_m(unslit, X_PROBE)
    gaps = [abs(_x_m(slit[s], X_PROBE) - x0) / x0 for s in SHALLOW]
    assert gaps[0] < 2e-3
    # the open cut's compliance grows as s^2 (Tada's F_M ~ 1.12 near the edge): halving s divides the
    # difference by about four
    for a, b in zip(gaps, gaps[1:]):
        assert 2.5 < b / a < 5.5, gaps


def test_a_slit_shallower_than_the_resolution_is_refused_with_the_reason():
    with pytest.raises(SceneError, match=r"model.slits\[0\].s = 1e-06 is out of range: allowed 0.01 <= s < 1 "
                                         r"\(a shallower cut is the intact section to within what the rod resolves; "
                                         r"remove the slit for the unslit beam\)"):
        load_scene("models/beam_s06.toml", overrides=["model.slits.0.s=1e-6"])


def test_weak_side_hinges_keep_the_short_straight_state_and_every_landing():
    """kappa_alpha = 1e-4: the straight truss buckles at the closed-form eps_b(kappa_alpha) ~ 1e-4,
    within the continuation's first step. The straight state is stable on [0, eps_b] although its
    segment has only its two end nodes (the rest state and the branch point), and the buckled states
    return to it continuously on unloading. Before, the state was dropped (a segment of two
    degenerate nodes had no stable run) and every downward landing was a numerical failure; the
    slit event at the rest state, on the window's edge, was a failed location."""
    from slitcont.pipeline import analyse

    res = analyse(load_scene("models/truss.toml", overrides=["model.kappa_alpha=1e-4"]), "full")
    assert res.failures == []
    tg = res.transitions
    eps_b = ref.eps_b(kappa_alpha=1e-4)
    label = {s.id: s.label for s in tg.states}
    (flat,) = [s for s in tg.states if s.label == "flat"]
    assert flat.stable_range[0] == 0.0 and flat.stable_range[1] == pytest.approx(eps_b, abs=1e-10)
    down = {(label[t.source], label[t.target], t.continuous) for t in tg.transitions
            if t.drive == "down" and t.eps < 2 * eps_b}
    assert down == {("rb", "flat", True), ("lb", "flat", True)}
