"""The paper's dual-slit regimes (its Fig. 4): classify() on constructed walks and on real beams.

The constructed transition graphs have the states and transitions of each regime as the paper
describes it (right-buckled branch, eps_b = 0.046); the real beams are the paper's Fig. 5 layouts
(t = 0.125, s = 0.75), moved from models/beam_dual_s2rl.toml with overrides.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from slitcont.regimes import PAPER_LABELS, classify, describe
from slitcont.states import StableState
from slitcont.transition_graph import Transition, TransitionGraph

MODELS = Path(__file__).resolve().parents[1] / "models"
EPS_B, LO, HI = 0.046, 0.001, 0.1


def _graph(sides, states, edges, strips: int = 0):
    """states: name -> (direction, open slits, lo, hi, x_m at lo, x_m at hi[, theta at lo, theta at hi]);
    edges: (source, target, drive, eps, continuous[, instability])."""
    names = list(states)
    built = []
    for k, name in enumerate(names):
        d, open_, lo, hi, x0, x1, *th = states[name]
        theta = [list(th[0]), list(th[1])] if th else []
        built.append(StableState(id=k, label=name, direction=d, open_slits=list(open_), stable_range=[lo, hi],
                                 ends={"lo": {"kind": "window", "eps": lo, "node": None, "x_m": x0},
                                       "hi": {"kind": "window", "eps": hi, "node": None, "x_m": x1}},
                                 curve_eps=[lo, hi], curve_x_m=[x0, x1], curve_theta=theta))
    trans = []
    for e in edges:
        src, dst, drive, eps, cont, *kind = e
        trans.append(Transition(source=names.index(src), target=names.index(dst), drive=drive, eps=eps,
                                instability=kind[0] if kind else ("branch_point" if cont else "fold"),
                                continuous=cont, protocol_choice=src == "flat" and drive == "up"))
    scene = {"model": {"kind": "beam", "slits": [{"side": s, "z": 0.0, "s": 0.75} for s in sides]}}
    uni = [f"g_{c}_{k}" for c in range(len(sides)) for k in range(strips)]
    return TransitionGraph(states=built, transitions=trans, eps_range=[LO, HI], unilateral=uni, scene=scene)


def _buckling(extra_states, extra_edges, sides=("right", "left"), strips=0):
    """flat -> r:00 (and l:00) at eps_b, back down the same way, plus the regime's own states."""
    states = {"flat": ("none", [], LO, EPS_B, 0.0, 0.0), "l:00": ("left", [], EPS_B, HI, 0.0, -0.2)}
    states.update(extra_states)
    edges = [("flat", "r:00", "up", EPS_B, True), ("flat", "l:00", "up", EPS_B, True),
             ("r:00", "flat", "down", EPS_B, True), ("l:00", "flat", "down", EPS_B, True)] + list(extra_edges)
    return _graph(sides, states, edges, strips)


def _r00(hi):
    return {"r:00": ("right", [], EPS_B, hi, 0.0, 0.08 * (hi - EPS_B) / 0.01)}


CASES = {
    "S0": _buckling({**_r00(HI)}, []),
    "S1r": _buckling({**_r00(0.055), "r:10": ("right", [0], 0.047, HI, 0.10, 0.2)},
                     [("r:00", "r:10", "up", 0.055, False, "slit_opening"), ("r:10", "r:00", "down", 0.047, False)]),
    "S2rr": _buckling({**_r00(0.055), "r:11": ("right", [0, 1], 0.045, HI, 0.11, 0.2)},
                      [("r:00", "r:11", "up", 0.055, False, "slit_opening"), ("r:11", "r:00", "down", 0.0465, False)],
                      sides=("right", "right")),
    "S2rl": _buckling({**_r00(0.053), "r:11": ("right", [0, 1], 0.033, HI, 0.10, 0.25)},
                      [("r:00", "r:11", "up", 0.053, False, "slit_opening"), ("r:11", "flat", "down", 0.033, False)]),
    "S2r,l": _buckling({**_r00(0.054), "r:10": ("right", [0], 0.0464, 0.067, 0.1, 0.15),
                        "r:11": ("right", [0, 1], 0.062, HI, 0.17, 0.22)},
                       [("r:00", "r:10", "up", 0.054, False, "slit_opening"),
                        ("r:10", "r:11", "up", 0.067, False, "slit_opening"),
                        ("r:11", "r:10", "down", 0.062, False), ("r:10", "r:00", "down", 0.0464, False)]),
    "S1l*": _buckling({**_r00(0.08), "r:01": ("right", [1], 0.08, HI, 0.27, 0.3)},
                      [("r:00", "r:01", "up", 0.08, True, "slit_opening"),
                       ("r:01", "r:00", "down", 0.08, True, "slit_closing")]),
    "S2l*,r": _buckling({**_r00(0.06), "r:01": ("right", [1], 0.06, 0.07, 0.12, 0.14),
                         "r:11": ("right", [0, 1], 0.065, HI, 0.2, 0.25)},
                        [("r:00", "r:01", "up", 0.06, True, "slit_opening"),
                         ("r:01", "r:11", "up", 0.07, False, "slit_opening"),
                         ("r:11", "r:01", "down", 0.065, False), ("r:01", "r:00", "down", 0.06, True, "slit_closing")]),
    # two left slits (2 strips each): both snap open from r:00; on the way down the open state folds into
    # a state with some strips still open (r:pp, same set of open slits), which snaps shut at 0.0479
    "S2ll": _buckling({"r:00": ("right", [], EPS_B, 0.0532, 0.0, 0.05, [0, 0, 0, 0], [0, 0, 0, 0]),
                       "r:pp": ("right", [], 0.0479, 0.0490, 0.13, 0.135, [0.01, 0, 0.01, 0], [0.01, 0, 0.01, 0]),
                       "r:11": ("right", [0, 1], 0.0490, HI, 0.135, 0.2, [0.1, 0.1, 0.1, 0.1], [0.2] * 4)},
                      [("r:00", "r:11", "up", 0.0532, False, "slit_opening"),
                       ("r:11", "r:pp", "down", 0.0490, False), ("r:pp", "r:00", "down", 0.0479, False)],
                      sides=("left", "left"), strips=2),
}


@pytest.mark.parametrize("label", PAPER_LABELS)
def test_every_paper_label_on_a_constructed_walk(label):
    regime = classify(CASES[label])
    assert regime.label == label and str(regime) == label
    assert regime.in_paper and regime.complete and regime.branch == "right"
    assert regime.eps_b == pytest.approx(EPS_B)
    assert regime.directions == ("none", "right", "none")


def test_the_events_and_roles_behind_the_labels():
    s1r = classify(CASES["S1r"])
    assert [(e.drive, e.opened, e.closed, e.snap) for e in s1r.events] == [("up", (0,), (), True),
                                                                           ("down", (), (0,), True)]
    assert s1r.eps_o == 0.055 and s1r.eps_c == 0.047 and s1r.hysteresis == pytest.approx(0.008)
    # x_m after (r:10 interpolated at 0.055) minus before (r:00's end)
    assert s1r.events[0].jump == pytest.approx(0.10 + 0.1 * 0.008 / 0.053 - 0.072)
    assert not s1r.slits[1].opens and s1r.slits[1].eps_o is None
    seq = classify(CASES["S2r,l"])
    right, left = seq.slits
    assert (right.eps_o, right.eps_c, right.order) == (0.054, 0.0464, 0)
    assert (left.eps_o, left.eps_c, left.order) == (0.067, 0.062, 1)
    assert seq.closing_reverses_opening is True
    coop = classify(CASES["S2rl"])
    assert coop.slits[0].order == coop.slits[1].order == 0 and coop.closing_reverses_opening is None
    assert coop.eps_c == 0.033 and coop.events[-1].direction_after == "none"
    smooth = classify(CASES["S1l*"])
    assert not smooth.snaps and smooth.eps_o is None and smooth.hysteresis is None
    assert smooth.slits[1].opening == "smooth" and smooth.slits[1].eps_o == 0.08
    trig = classify(CASES["S2l*,r"])
    assert [r.opening for r in trig.slits] == ["snap", "smooth"] and trig.eps_o == 0.07


def test_a_slit_closing_through_a_partly_open_state_is_shut_by_the_jump_that_follows():
    ll = classify(CASES["S2ll"])
    down = ll.down
    assert len(down) == 1 and down[0].closed == (0, 1) and down[0].snap
    assert (down[0].eps, down[0].eps_end) == (0.0490, 0.0479)
    assert ll.slits[0].eps_c == ll.slits[1].eps_c == 0.0479 and ll.eps_c == 0.0479
    assert ll.hysteresis == pytest.approx(0.0532 - 0.0479)


def test_a_sliver_of_one_open_set_is_part_of_the_snap():
    # a first jump opens only some strips (r:pp has no slit fully open), the second opens both slits
    g = _buckling({**_r00(0.05331), "r:pp": ("right", [], 0.05331, 0.05335, 0.08, 0.081),
                   "r:11": ("right", [0, 1], 0.033, HI, 0.2, 0.25)},
                  [("r:00", "r:pp", "up", 0.05331, False, "slit_opening"),
                   ("r:pp", "r:11", "up", 0.05335, False, "slit_opening"), ("r:11", "flat", "down", 0.033, False)])
    r = classify(g)
    assert r.label == "S2rl" and len(r.up) == 1
    assert (r.up[0].eps, r.up[0].eps_end) == (0.05331, 0.05335)
    before = 0.08 * (0.05331 - EPS_B) / 0.01                      # r:00 at its end
    after = 0.2 + 0.05 * (0.05335 - 0.033) / (HI - 0.033)         # r:11 where the sliver ends
    assert r.up[0].jump == pytest.approx((0.08 - before) + (after - 0.081))


def test_labels_beyond_the_papers_follow_its_convention():
    smooth_right = _buckling({**_r00(0.07), "r:10": ("right", [0], 0.07, HI, 0.15, 0.2)},
                             [("r:00", "r:10", "up", 0.07, True, "slit_opening"),
                              ("r:10", "r:00", "down", 0.07, True, "slit_closing")])
    r = classify(smooth_right)
    assert r.label == "S1r*" and not r.in_paper
    three = _graph(("right", "left", "left"),
                   {"flat": ("none", [], LO, EPS_B, 0.0, 0.0), "r:000": ("right", [], EPS_B, 0.055, 0.0, 0.07),
                    "r:100": ("right", [0], 0.047, 0.07, 0.1, 0.12), "r:111": ("right", [0, 1, 2], 0.02, HI, 0.2, 0.3)},
                   [("flat", "r:000", "up", EPS_B, True), ("r:000", "r:100", "up", 0.055, False),
                    ("r:100", "r:111", "up", 0.07, False), ("r:111", "flat", "down", 0.02, False),
                    ("r:000", "flat", "down", EPS_B, True)])
    r3 = classify(three)
    assert r3.label == "S3r,ll" and not r3.in_paper and r3.slits[2].order == 1


def test_the_left_branch_is_labelled_as_its_mirror_image():
    # the paper's quadstable beam: each branch snaps through its own slit
    g = _graph(("right", "left"),
               {"flat": ("none", [], LO, EPS_B, 0.0, 0.0), "r:00": ("right", [], EPS_B, 0.0557, 0.0, 0.07),
                "l:00": ("left", [], EPS_B, 0.0557, 0.0, -0.07), "r:10": ("right", [0], 0.048, HI, 0.15, 0.2),
                "l:01": ("left", [1], 0.048, HI, -0.15, -0.2)},
               [("flat", "r:00", "up", EPS_B, True), ("flat", "l:00", "up", EPS_B, True),
                ("r:00", "r:10", "up", 0.0557, False), ("l:00", "l:01", "up", 0.0557, False),
                ("r:10", "r:00", "down", 0.048, False), ("l:01", "l:00", "down", 0.048, False),
                ("r:00", "flat", "down", EPS_B, True), ("l:00", "flat", "down", EPS_B, True)])
    right, left = classify(g, "right"), classify(g, "left")
    assert right.label == left.label == "S1r"
    assert right.slits[0].opens and not right.slits[1].opens
    assert left.slits[1].opens and left.slits[1].side == "left" and left.sides == ("right", "left")
    assert classify(CASES["S1r"], "left").label == "S0"


def test_an_incomplete_walk_has_no_label():
    g = _graph(("right", "left"), {"flat": ("none", [], LO, EPS_B, 0.0, 0.0),
                                   "r:00": ("right", [], EPS_B, 0.06, 0.0, 0.07)},
               [("flat", "r:00", "up", EPS_B, True)])
    r = describe(g)
    assert r.label is None and not r.complete and "no transition" in r.message and str(r) == "incomplete"
    # a graph of the right branch only has no left-buckled walk to name
    only_right = _graph(("right", "left"), {"flat": ("none", [], LO, EPS_B, 0.0, 0.0),
                                            "r:00": ("right", [], EPS_B, HI, 0.0, 0.1)},
                        [("flat", "r:00", "up", EPS_B, True), ("r:00", "flat", "down", EPS_B, True)])
    assert classify(only_right).label == "S0"
    left = classify(only_right, "left")
    assert left.label is None and "no left-buckled branch" in left.message


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="branch = 'up' is invalid"):
        classify(CASES["S0"], "up")
    with pytest.raises(ValueError, match="not a transition graph"):
        classify([1, 2])
    with pytest.raises(ValueError, match="sides = "):
        classify(CASES["S0"], sides=("right",))


def test_the_regime_round_trips_as_plain_data():
    import json

    from slitcont.regimes import SlitEvent

    r = classify(CASES["S2r,l"])
    d = json.loads(json.dumps(r.to_dict()))
    assert d["label"] == "S2r,l" and [SlitEvent.from_dict(e) for e in d["events"]] == list(r.events)


# ----------------------------------------------------------------------------- real beams (Fig. 5)
FIG5 = {  # (slit 0, slit 1) as (side, z); what the paper labels it
    "i": ((("right", 0.0), ("left", 0.45)), "S2rl"),
    "ii": ((("left", -0.475), ("left", 0.475)), "S2ll"),
    "iii": ((("right", 0.05), ("left", -0.05)), "S1r"),
    "iv": ((("right", -0.1), ("left", 0.2)), "S2r,l"),
}
#: The catalogue's scenes of these beams (models/fig5*.toml), where they exist.
FIG5_SCENES = {"i": "fig5i_s2rl", "ii": "fig5ii_s2ll", "iii": "fig5iii_quadstable", "iv": "fig5iv_sequential"}


def _fig5_scene(name):
    from slitcont.scene import load_scene

    slits = FIG5[name][0]
    sets = [f"model.slits.{c}.{k}={v!r}" if k == "z" else f'model.slits.{c}.side="{v}"'
            for c, (side, z) in enumerate(slits) for k, v in (("side", side), ("z", z))]
    return load_scene(MODELS / "beam_dual_s2rl.toml", overrides=sets)


@pytest.mark.parametrize("name", list(FIG5))
def test_the_fig5_beams_are_the_catalogues(name):
    """The beams classified here are the catalogue's Fig. 5 scenes (same model, window and numerics)."""
    from slitcont.scene import load_scene

    path = MODELS / f"{FIG5_SCENES[name]}.toml"
    if not path.exists():
        pytest.skip(f"{path.name} is not in the catalogue")
    ours, theirs = _fig5_scene(name), load_scene(path)
    assert ours.model == theirs.model
    assert (ours.protocol.eps_min, ours.protocol.eps_max) == (theirs.protocol.eps_min, theirs.protocol.eps_max)
    assert ours.settings() == theirs.settings()


@pytest.fixture(scope="module")
def fig5():
    from slitcont import pipeline

    out = {}
    for name in FIG5:
        scene = _fig5_scene(name)
        _, problem = pipeline.build(scene)
        # both branches only where the left one is asserted on (the quadstable beam)
        out[name] = pipeline.protocol_analysis(problem, scene.settings(), branches="both" if name == "iii" else
                                               "right", scene_dict=scene.to_dict())
    return out


@pytest.mark.parametrize("name", list(FIG5))
def test_the_papers_fig5_beams_are_in_their_regimes(fig5, name):
    res = fig5[name]
    assert res.failures == []
    regime = classify(res)
    assert regime.label == FIG5[name][1], regime.to_dict()
    # every beam buckles at the closed beam's eps_b (N = 80: 0.04594)
    assert regime.eps_b == pytest.approx(0.04594, abs=2e-5)


def test_fig5_numbers(fig5):
    i = classify(fig5["i"])
    # cooperative: one snap opens both slits at the single slit's eps_o; the closing strain drops far below
    assert i.eps_o == pytest.approx(0.05331, abs=1e-4) and i.eps_c == pytest.approx(0.03289, abs=1e-4)
    iv = classify(fig5["iv"])
    right, left = iv.slits
    assert right.order == 0 and left.order == 1 and left.eps_o > right.eps_o + 0.005
    assert iv.closing_reverses_opening is True  # left closes first, then right
    # quadstable (iii): each branch snaps through its own slit, with the same strains (point symmetry)
    r, lft = classify(fig5["iii"], "right"), classify(fig5["iii"], "left")
    assert r.label == lft.label == "S1r" and not r.slits[1].opens and not lft.slits[0].opens
    assert lft.eps_o == pytest.approx(r.eps_o, abs=1e-8) and lft.eps_c == pytest.approx(r.eps_c, abs=1e-8)
    # (ii): two left slits snap together on the right-buckled branch
    ii = classify(fig5["ii"])
    assert ii.up[0].opened == (0, 1) and ii.slits[0].side == ii.slits[1].side == "left"
