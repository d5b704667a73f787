"""The paper's beams (models/fig*.toml): every claim a scene's [[expect]] states is checked.

Each scene is one beam of the paper (Figs. 2, 5, 6), and each ``[[expect]]`` entry one claim:
the paper's statement, whether the model reproduces it and the model's own result (slit events
on a branch, their strains, the number of stable states at given strains, the regime label).
Here the claim's beam is analysed (the protocol analysis: up to eps_max and back) and the
model's result compared with what the scene states; a claim marked ``reproduced = false``
states what the model gives instead, and that is what is checked.

Resolution: the scenes state their numbers at N = 80; the tests run N = 40, which moves the
strains by less than 1e-4 (measured on every scene: at most 8e-5) and changes no event, so the
claims' default tolerance (1e-4) covers it. ``SLITCONT_FULL=1`` runs the scenes as written.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np
import pytest

from slitcont.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]
SCENES = sorted((ROOT / "models").glob("fig*.toml"))
FULL = os.environ.get("SLITCONT_FULL", "") not in ("", "0")
COARSE = () if FULL else ("model.segments=40",)


def _claims():
    out = []
    for path in SCENES:
        for i, _ in enumerate(load_scene(path).expect):
            out.append(pytest.param(path.stem, i, id=f"{path.stem}[{i}]"))
    return out


@functools.lru_cache(maxsize=None)
def analysed(stem: str, index: int):
    """The protocol analysis of claim ``index``'s beam (cached per distinct beam and protocol)."""
    scene = load_scene(ROOT / "models" / f"{stem}.toml", overrides=COARSE)
    variant = scene.claim_scene(index)
    return scene.expect[index], _run(_key(variant))


def _key(scene) -> str:
    """The beam and protocol (not the name): the same beam in two scenes is analysed once."""
    import json

    d = scene.to_dict()
    d["name"], d["description"] = "paper beam", ""
    return json.dumps(d, sort_keys=True)


@functools.lru_cache(maxsize=None)
def _run(key: str):
    import json

    from slitcont.pipeline import analyse
    from slitcont.scene import Scene

    return analyse(Scene.from_dict(json.loads(key)), "protocol")


def facts(result, claim) -> dict:
    """The model's result in the terms of a claim: events, strains, counts, regime."""
    from slitcont.regimes import classify

    regime = classify(result.transitions, claim.branch)
    drives = {t.drive for t in claim.transitions} if claim.transitions else {"up", "down"}
    events = [{"drive": e.drive, "open": list(e.opened), "close": list(e.closed), "smooth": not e.snap,
               "to": e.direction_after, "eps": e.eps}
              for e in regime.events if e.drive in drives and (e.opened or e.closed or
                                                                 e.direction_before != e.direction_after)]
    strains = {"eps_b": regime.eps_b, "eps_o": regime.eps_o, "eps_c": regime.eps_c}
    counts = {e: result.transitions.count_at(e) for e, _ in claim.stable_at}
    return {"regime": regime.label, "complete": regime.complete, "message": regime.message, "events": events,
            "strains": strains, "counts": counts, "failures": list(result.failures)}


def test_the_scenes_exist_and_state_claims():
    names = {p.stem for p in SCENES}
    assert {"fig2b_s02", "fig2c_s06", "fig2d_s08", "fig5i_s2rl", "fig5ii_s2ll", "fig5iii_quadstable",
            "fig5iv_sequential", "fig6a_three_slits", "fig6a_six_slits", "fig6b_right_to_left"} <= names
    for p in SCENES:
        s = load_scene(p)
        assert s.expect, p.name
        assert s.description.strip(), p.name
        for c in s.expect:
            # a claim's numbers and its verdict agree (the scene format checks it; here as a number)
            assert c.paper_agrees() in (None, c.reproduced), (p.name, c.claim)
            if not c.reproduced:
                assert c.note.strip(), (p.name, c.claim)


@pytest.mark.parametrize("stem, index", _claims())
def test_claim(stem, index):
    claim, result = analysed(stem, index)
    got = facts(result, claim)
    assert got["failures"] == [], got["failures"]
    assert got["complete"], got["message"]
    if claim.regime is not None:
        assert got["regime"] == claim.regime, got
    if claim.transitions is not None:
        want = [{"drive": t.drive, "open": sorted(t.open), "close": sorted(t.close), "smooth": t.smooth}
                for t in claim.transitions]
        have = [{k: e[k] for k in ("drive", "open", "close", "smooth")} for e in got["events"]]
        assert have == want, got["events"]
        for t, e in zip(claim.transitions, got["events"]):
            if t.to is not None:
                assert e["to"] == t.to, (t, e)
            if t.eps is not None:
                assert abs(e["eps"] - t.eps) <= claim.tolerance, (t, e)
    for eps, count in claim.stable_at:
        assert got["counts"][eps] == count, (eps, got["counts"])
    for name, value in claim.strains:
        assert got["strains"][name] is not None, (name, got["strains"])
        assert abs(got["strains"][name] - value) <= claim.tolerance, (name, got["strains"][name], value)


def test_s2rl_opens_like_a_single_slit_and_closes_much_lower():
    """Fig. 5A: eps_o as for a single right slit (within 3 %), eps_c lowered by more than 25 %."""
    _, dual = analysed("fig5i_s2rl", 0)
    _, single = analysed("fig5i_s2rl", 1)
    from slitcont.regimes import classify

    d, s = classify(dual.transitions), classify(single.transitions)
    assert abs(d.eps_o - s.eps_o) <= 0.03 * s.eps_o
    assert d.eps_c < 0.75 * s.eps_c
    assert d.hysteresis > 2.5 * s.hysteresis


def test_s2ll_opens_below_a_single_central_slit():
    """Fig. 5B: the S2ll opening strain is lower than that of a single right slit at z_r = 0."""
    from slitcont.regimes import classify

    _, s2ll = analysed("fig5ii_s2ll", 0)
    _, single = analysed("fig5ii_s2ll", 3)
    assert classify(s2ll.transitions).eps_o < classify(single.transitions).eps_o - 1e-3


def test_quadstable_branches_are_mirror_images():
    """Fig. 5C: the point-symmetric layout gives the same strains on both branches (to 1e-8)."""
    from slitcont.regimes import classify

    _, res = analysed("fig5iii_quadstable", 1)
    r, l_ = classify(res.transitions, "right"), classify(res.transitions, "left")
    assert r.label == l_.label == "S1r"
    np.testing.assert_allclose([r.eps_o, r.eps_c], [l_.eps_o, l_.eps_c], rtol=0, atol=1e-8)


def _follow_to_its_end(problem, q, e0: float, step: float = 2.5e-4, lowest: float = -0.05, jump: float = 0.01):
    """Follow an equilibrium down from ``e0`` (Newton with complementarity, ``slitcont.interop``'s
    march) until it ends: a step that fails or jumps in ``x_m`` by more than ``jump``; the end is then
    bisected to 1e-6. Returns ``(eps_end, x_m just above it)``."""
    from slitcont.interop import InteropError, _march

    names = list(problem.output_names)

    def xm(q_, e_):
        return float(problem.output_vector(q_, e_)[names.index("x_m")])

    def advance(q_, a, b):
        try:
            qn = _march(problem, q_, a, b, strains=(), n_sub=2)
        except InteropError:
            return None
        return qn if abs(xm(qn, b) - xm(q_, a)) <= jump else None

    e = e0
    while e > lowest:
        qn = advance(q, e, e - step)
        if qn is None:
            lo, hi = e - step, e
            while hi - lo > 1e-6:
                mid = 0.5 * (lo + hi)
                qm = advance(q, hi, mid)
                if qm is None:
                    lo = mid
                else:
                    q, hi = qm, mid
            return hi, xm(q, hi)
        q, e = qn, e - step
    return None, xm(q, e)


@pytest.mark.parametrize("stem, slits", [("fig6a_three_slits", [0, 1, 2]), ("fig6a_six_slits", [0, 2, 4])])
def test_the_snapped_state_survives_into_tension(stem, slits):
    """Fig. 6A: eps_c < 0. The protocol analysis ends at eps = 0.001; the right-snapped state found there
    is followed below zero (the model's closed straight state is inadmissible in tension, so the
    protocol analysis cannot start there) to where it ends."""
    from slitcont.interop import _march

    claim, res = analysed(stem, 0)
    tg, problem = res.transitions, res.problem
    snap = next(t for t in tg.transitions if t.drive == "up" and sorted(tg.state(t.target).open_slits) == slits)
    state = tg.state(snap.target)
    assert state.ends["lo"]["kind"] == "window" and state.lo == pytest.approx(0.001)
    q = _march(problem, np.asarray(snap.relaxation["state"], float), snap.relaxation["eps"], 0.001, state, n_sub=1)
    eps_c, xm = _follow_to_its_end(problem, q, 0.001)
    assert eps_c is not None and -0.003 < eps_c < -0.001, eps_c    # measured: -0.00163 (N = 40), both beams
    assert xm > 0.1                                               # still the snapped beam just above it


def test_six_slits_right_branch_is_the_three_slit_beam():
    """Closed slits are intact sections: until the second set opens, the six-slit beam's right branch is the
    three-slit beam's (same eps_b and eps_o to 1e-9)."""
    from slitcont.regimes import classify

    _, three = analysed("fig6a_three_slits", 0)
    _, six = analysed("fig6a_six_slits", 1)
    a, b = classify(three.transitions), classify(six.transitions)
    assert abs(a.eps_b - b.eps_b) < 1e-9 and abs(a.eps_o - b.eps_o) < 1e-9


# ----------------------------------------------------------------------------- the [[expect]] format
def _scene(**claim):
    base = {"name": "x", "model": {"kind": "beam", "t": 0.125, "segments": 20,
                                   "slits": [{"side": "right", "z": 0.0, "s": 0.6},
                                             {"side": "left", "z": 0.45, "s": 0.75}]},
            "protocol": {"eps_min": 0.001, "eps_max": 0.1}}
    if claim:
        base["expect"] = [claim]
    return base


def test_expect_round_trips_and_defaults():
    from slitcont.scene import Scene

    s = Scene.from_dict(_scene(claim="c", reproduced=True, transitions=[{"drive": "up", "open": [0, 1]}],
                               stable_at=[{"eps": 0.05, "count": 3}], strains={"eps_o": 0.05}))
    c = s.expect[0]
    assert c.branch == "right" and c.tolerance == 1e-4 and c.paper_tolerance == 0.03
    assert c.transitions[0].open == (0, 1) and c.transitions[0].smooth is False and c.transitions[0].to is None
    assert Scene.from_dict(s.to_dict()) == s
    assert "expect" not in Scene.from_dict(_scene()).to_dict()
    assert hash(s) == hash(Scene.from_dict(_scene()))     # claims are not part of the hash


@pytest.mark.parametrize("claim, message", [
    ({"reproduced": True, "strains": {"eps_o": 0.05}}, "expect[0].claim is missing"),
    ({"claim": "c", "strains": {"eps_o": 0.05}}, "expect[0].reproduced is missing"),
    ({"claim": "c", "reproduced": False, "strains": {"eps_o": 0.05}}, "expect[0].note is missing"),
    ({"claim": "c", "reproduced": True}, "expect[0] checks nothing"),
    ({"claim": "c", "reproduced": True, "regime": "S2lr"}, 'expect[0].regime = "S2lr" is not one of the choices: allowed "S0" |'),
    ({"claim": "c", "reproduced": True, "branch": "up", "regime": "S0"}, 'expect[0].branch = "up" is not one of'),
    ({"claim": "c", "reproduced": True, "transitions": [{"drive": "up", "open": [2]}]},
     "expect[0].transitions[0].open[0] = 2 is out of range: allowed an array of distinct integers 0 <= i <= 1"),
    ({"claim": "c", "reproduced": True, "transitions": [{"drive": "up", "open": [0], "close": [0]}]},
     "repeats slit 0"),
    ({"claim": "c", "reproduced": True, "transitions": [{"drive": "up"}]}, "expect[0].transitions[0] = {drive = \"up\"} states no change"),
    ({"claim": "c", "reproduced": True, "transitions": [{"drive": "sideways", "open": [0]}]},
     'expect[0].transitions[0].drive = "sideways" is not one of the choices: allowed "up" | "down"'),
    ({"claim": "c", "reproduced": True, "transitions": [{"drive": "up", "open": [0], "snap": True}]},
     "expect[0].transitions[0].snap is not a known key: allowed drive, open, close, smooth, to, eps"),
    ({"claim": "c", "reproduced": True, "stable_at": [{"eps": 0.05}]}, "expect[0].stable_at[0].count is missing"),
    ({"claim": "c", "reproduced": True, "stable_at": [{"eps": 0.05, "count": -1}]},
     "expect[0].stable_at[0].count = -1 is out of range"),
    ({"claim": "c", "reproduced": True, "strains": {"eps_x": 0.05}}, "expect[0].strains.eps_x is not a known key: allowed eps_b, eps_o, eps_c"),
    ({"claim": "c", "reproduced": True, "strains": {"eps_o": 0.05}, "paper": {"eps_c": 0.05}},
     "expect[0].paper.eps_c has no model value"),
    ({"claim": "c", "reproduced": True, "strains": {"eps_o": 0.0549}, "paper": {"eps_o": 0.0585}},
     "expect[0].reproduced = true contradicts expect[0].paper.eps_o = 0.0585: the model's eps_o = 0.0549 differs by 6.15 %"),
    ({"claim": "c", "reproduced": False, "note": "n", "strains": {"eps_o": 0.058}, "paper": {"eps_o": 0.0585}},
     "expect[0].reproduced = false contradicts expect[0].paper"),
    ({"claim": "c", "reproduced": True, "regime": "S0", "without_slits": [3]}, "expect[0].without_slits[0] = 3 is out of range"),
    ({"claim": "c", "reproduced": True, "regime": "S0", "set": ["model.t=0.9"]},
     "expect[0] (set = [\"model.t=0.9\"], without_slits = []) makes an invalid scene: model.t = 0.9 is out of range"),
    ({"claim": "c", "reproduced": True, "regime": "S0", "set": ["expect.0.claim=d"]}, "expect[0].set[0] = \"expect.0.claim=d\" overrides the expectations"),
    ({"claim": "c", "reproduced": True, "regime": "S0", "tolerance": 0}, "expect[0].tolerance = 0 is out of range"),
    ({"claim": "c", "reproduced": True, "regime": "S0", "reproduce": True}, "expect[0].reproduce is not a known key"),
])
def test_expect_errors_name_the_key_and_what_is_allowed(claim, message):
    from slitcont.scene import Scene, SceneError

    with pytest.raises(SceneError) as err:
        Scene.from_dict(_scene(**claim))
    assert message in str(err.value), str(err.value)


def test_without_slits_indexes_the_remaining_slits():
    from slitcont.scene import Scene, SceneError

    s = Scene.from_dict(_scene(claim="c", reproduced=True, without_slits=[0],
                               transitions=[{"drive": "up", "open": [0]}]))
    v = s.claim_scene(0)
    assert [sl.side for sl in v.model.slits] == ["left"] and v.expect == ()
    with pytest.raises(SceneError, match="expect.0..transitions.0..open.0. = 1 is out of range"):
        Scene.from_dict(_scene(claim="c", reproduced=True, without_slits=[0],
                               transitions=[{"drive": "up", "open": [1]}]))
