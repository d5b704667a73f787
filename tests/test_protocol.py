"""The protocol analysis computes exactly the walk a slow compression and decompression takes.

For every scene here the protocol analysis's transitions (up and down, each buckling branch)
equal the corresponding walk (`TransitionGraph.simulate("cycle")`) of the full transition
graph: the same states, in the same order, at the same switching strains (to 1e-8).
"""

from __future__ import annotations

import numpy as np
import pytest

from slitcont.hysteron import transition_graph
from slitcont.quasistatic import protocol_analysis
from slitcont.scene import load_scene

SCENES = ["truss", "truss_snapping", "truss_deep_hysteresis", "beam_unslit", "beam_s02", "beam_s06", "beam_s08",
          "beam_dual_s2rl"]


@pytest.fixture(scope="module", params=SCENES)
def both(request):
    sc = load_scene(f"models/{request.param}.toml")
    problem = sc.build_model().problem()
    window = (sc.protocol.eps_min, sc.protocol.eps_max)
    res = protocol_analysis(problem, window, sc.settings(), branches="both", scene=sc.to_dict())
    return request.param, res, transition_graph(sc)


def walk(switches):
    return [(s["from"], s["to"], s["drive"], s["instability"], s["continuous"]) for s in switches]


def test_protocol_equals_the_full_walk(both):
    name, res, full = both
    assert res.failures == [], res.failures
    for side, switches in zip(("right", "left"), res.switches):
        sim = full.simulate("cycle", prefer=(side, "none"))
        assert sim.complete, sim.message
        expected = [(s["from_label"], s["to_label"], s["drive"], s["instability"], s["continuous"])
                    for s in sim.switches]
        assert walk(switches) == expected, (name, side)
        got = [s["eps"] for s in switches]
        np.testing.assert_allclose(got, sim.switching_strains, rtol=0, atol=1e-8, err_msg=f"{name} {side}")


def test_visited_states_are_states_of_the_full_graph(both):
    name, res, full = both
    labels = {s.label: s for s in full.states}
    for s in res.states:
        assert s.label in labels, (name, s.label)
        ref = labels[s.label]
        # visited ranges lie inside the full ranges; ends the walk reached are the full graph's ends
        assert ref.lo - 1e-8 <= s.lo and s.hi <= ref.hi + 1e-8, (name, s.label, s.stable_range, ref.stable_range)
        for side in ("lo", "hi"):
            if s.ends[side]["kind"] != "unvisited":
                assert s.ends[side]["kind"] == ref.ends[side]["kind"], (name, s.label, side)
                assert abs(s.ends[side]["eps"] - ref.ends[side]["eps"]) <= 1e-8
    assert res.graph.method["analysis"] == "protocol" and res.graph.method["restricted"] is True


def test_the_recorded_curve(both):
    name, res, full = both
    for curve in res.curves:
        e = np.asarray(curve["eps"])
        # up to the top of the window, then down to its bottom
        top = int(np.argmax(e))
        assert np.all(np.diff(e[:top + 1]) >= -1e-12) and np.all(np.diff(e[top:]) <= 1e-12)
        assert e[0] == pytest.approx(full.eps_range[0]) and e[top] == pytest.approx(full.eps_range[1])
        assert e[-1] == pytest.approx(full.eps_range[0])
        assert len(curve["x_m"]) == len(e) == len(curve["state"])


def test_the_document_round_trips(both):
    from slitcont.transition_graph import TransitionGraph

    name, res, full = both
    text = res.graph.to_json()
    again = TransitionGraph.from_json(text)
    assert again.to_json() == text


def test_bad_input():
    sc = load_scene("models/truss.toml")
    problem = sc.build_model().problem()
    with pytest.raises(ValueError, match="branches = 'up' is invalid"):
        protocol_analysis(problem, (0.0, 0.1), branches="up")
    with pytest.raises(ValueError, match="eps_range"):
        protocol_analysis(problem, (0.1, 0.0))


def test_a_walk_on_the_bounds_is_reused_as_it_is_and_others_are_refused():
    """beam_s06: the left walk (buckled left, the slit never opens) stays on its bounds, the right one (the
    slit snaps open) does not. Reused, the left walk gives the same document as walking it again; a walk off
    the bounds, another window or a branch choice the analysis does not make is refused, naming it."""
    sc = load_scene("models/beam_s06.toml")
    problem = sc.build_model().problem()
    window, st = (sc.protocol.eps_min, sc.protocol.eps_max), sc.settings()
    first = protocol_analysis(problem, window, st, branches="both")
    kept = first.walks_on_bounds()
    assert sorted(kept) == ["left"] and set(first.walks) == {"right", "left"}
    again = protocol_analysis(problem, window, st, branches="both", reuse=kept)
    assert again.walks["left"] is kept["left"] and again.walks["right"] is not first.walks["right"]
    assert again.graph.to_json() == first.graph.to_json()
    assert again.curves == first.curves and again.switches == first.switches
    with pytest.raises(ValueError, match=r"reuse\['right'\] is not a complete walk on the unilateral bounds"):
        protocol_analysis(problem, window, st, branches="both", reuse={"right": first.walks["right"]})
    with pytest.raises(ValueError, match=r"reuse\['left'\]: this analysis walks 'right' only"):
        protocol_analysis(problem, window, st, branches="right", reuse=kept)
    with pytest.raises(ValueError, match=r"reuse\['left'\] was walked over another window"):
        protocol_analysis(problem, (window[0], 0.09), st, branches="both", reuse=kept)


def test_the_walk_down_a_bifurcating_branch_ends_on_its_pitchfork():
    """A dual-slit rod of the left-right map (z_r = 0.05, z_l = 0.075, the sweep's fixed segment counts): coming
    down the right-buckled branch the walk reaches the pitchfork it left on the way up, a turning point in eps
    seen from that branch. The engine used to locate it as a fold a round-off before the known point and the
    walk stopped there ("the tangent turned too fast"); it ends on the known branch point."""
    from slitcont.beam import Slit, beam_model

    model = beam_model(t=0.125, segments=80, slits=[Slit("right", 0.05, 0.75), Slit("left", 0.075, 0.75)],
                       counts=(20, 20, 20, 20))
    sc = load_scene("models/beam_dual_s2rl.toml")
    res = protocol_analysis(model.problem(), (0.001, 0.1), sc.settings(), branches="right")
    assert res.failures == []
    switches = res.switches[0]
    up = [s for s in switches if s["drive"] == "up" and s["instability"] == "branch_point"]
    down = [s for s in switches if s["drive"] == "down" and s["instability"] == "branch_point"]
    assert len(up) == len(down) == 1 and down[0]["continuous"]
    assert down[0]["eps"] == up[0]["eps"]           # the known point itself
    assert abs(up[0]["eps"] - 0.0458815466) < 1e-9
    assert [s["instability"] for s in switches if s["drive"] == "down"] == ["fold", "branch_point"]


def test_a_snap_from_a_symmetric_saddle_lands_on_a_minimum():
    """Two right slits mirrored top-down (z = -+0.025, the right-right map's sweep counts): coming down
    with both open the beam loses stability at a symmetric branch point (eps = 0.0586919829) whose
    mode moves no output. IPOPT, started on the saddle perturbed along that mode, stopped on the
    saddle; the relaxation goes on by the Newton descent, which steps off it, and the walk
    continues (it used to stop: "the relaxation did not reach a stable admissible equilibrium")."""
    from slitcont.beam import Slit, beam_model

    model = beam_model(t=0.125, segments=80, slits=[Slit("right", -0.025, 0.75), Slit("right", 0.025, 0.75)],
                       counts=(20, 20, 20, 20))
    sc = load_scene("models/beam_dual_s2rl.toml")
    res = protocol_analysis(model.problem(), (0.001, 0.1), sc.settings(), branches="right")
    assert res.failures == []
    down = [s for s in res.switches[0] if s["drive"] == "down"]
    bp = [s for s in down if s["instability"] == "branch_point" and not s["continuous"]]
    assert len(bp) == 1 and abs(bp[0]["eps"] - 0.0586919829) < 1e-9
    landing = [t for t in res.graph.transitions if t.drive == "down" and abs(t.eps - bp[0]["eps"]) < 1e-12]
    assert landing and "IPOPT stopped on a saddle" in landing[0].relaxation["status"]
    assert landing[0].relaxation["stable"]
