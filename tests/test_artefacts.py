"""Partly open slits, discretisation slivers and smooth continuations in the transition graph.

* A fibre-law slit opens strip by strip: a state reports per slit the fraction of its strips
  open (``open_fraction``); a partly open state is never called closed.
* Between two strip openings the 8-strip section has a *sliver* (t = 0.125, right slit at z = 0,
  s = 0.75: half the strips open, stable over 3.8e-4 in strain). Refining the strips removes it
  (16 strips: none), so it is flagged ``artefact`` and not counted as a stable state.
* Where a state ends at a node at which another stable state begins, it continues into it: a
  continuous edge without relaxation (s = 0.95: the partly open right state becomes the open
  one; relaxing from that end had landed in the left-buckled state, a jump that does not happen).
"""

from __future__ import annotations

import pytest

from slitcont.pipeline import analyse
from slitcont.scene import load_scene
from slitcont.transition_graph import TransitionGraph

COMMON = ["model.segments=40", "protocol.branches=right", "protocol.eps_max=0.08"]


def _walk(*overrides):
    return analyse(load_scene("models/beam_s06.toml", overrides=COMMON + list(overrides)), "protocol")


@pytest.fixture(scope="module")
def s075():
    return _walk("model.slits.0.s=0.75")


def test_the_sliver_is_flagged_and_not_counted(s075):
    tg = s075.transitions
    assert s075.failures == []
    flagged = [s for s in tg.states if s.artefact]
    # half the strips open at every point: partly open throughout, so ``rp``, not a second ``rb``
    assert [s.label for s in flagged] == ["rp"]
    sliver = flagged[0]
    assert sliver.hi - sliver.lo == pytest.approx(3.79e-4, rel=0.05)
    assert sliver.open_fraction == [[0.5, 0.5]] and sliver.partly_open == [0]
    assert "resolution" in sliver.artefact and "next to rb" in sliver.artefact
    # the walk still passes through it: rb -> rp -> rs on the way up
    up = [(tg.label(t.source), tg.label(t.target)) for t in tg.transitions if t.drive == "up"
          and t.instability == "slit_opening"]
    assert up == [("rb", "rp"), ("rp", "rs")]
    # not counted: at most rb, rs (and flat below eps_b) on the right branch
    assert tg.multistability["max"] == 2
    assert all(sliver.id not in p["states"] for p in tg.multistability["profile"])
    text = tg.summary()
    assert "ARTEFACT (resolution)" in text and "quadstable" not in text and "tristable" not in text


def test_partly_open_states_report_their_fraction(s075):
    tg = s075.transitions
    rb, rs = tg.state("rb"), tg.state("rs")
    assert rb.open_fraction[0][0] == 0.0 and 0.0 < rb.open_fraction[0][1] < 1.0
    assert rs.open_fraction == [[1.0, 1.0]] and rs.partly_open == []
    assert rb.open_text() == f"0:0-{rb.open_fraction[0][1]:.2g}" and rs.open_text() == "0"


def test_flags_and_fractions_survive_the_json_round_trip(s075):
    tg = s075.transitions
    back = TransitionGraph.from_json(tg.to_json())
    assert [(s.open_fraction, s.artefact) for s in back.states] == [(s.open_fraction, s.artefact) for s in tg.states]
    assert back.to_json() == tg.to_json()


def test_more_strips_remove_the_sliver():
    res = _walk("model.slits.0.s=0.75", "model.strips=16")
    tg = res.transitions
    assert res.failures == [] and not any(s.artefact for s in tg.states)
    assert sorted(s.label for s in tg.states) == ["flat", "rb", "rs"]
    (snap,) = [t for t in tg.transitions if t.drive == "up" and t.instability == "slit_opening"]
    assert (tg.label(snap.source), tg.label(snap.target), snap.continuous) == ("rb", "rs", False)


def test_a_smooth_opening_is_a_continuous_edge_in_the_full_graph():
    sc = load_scene("models/beam_s06.toml", overrides=["model.segments=40", "model.slits.0.s=0.95",
                                                       "protocol.eps_max=0.07"])
    tg = analyse(sc, "full").transitions
    rs = tg.state("rs")
    into = [t for t in tg.transitions if t.target == rs.id and t.drive == "up"]
    assert len(into) == 1 and into[0].continuous and into[0].relaxation == {}
    src = tg.states[into[0].source]
    assert src.direction == "right" and src.partly_open == [0]
    assert into[0].eps == pytest.approx(src.hi, abs=0) and abs(into[0].x_m_after - into[0].x_m_before) < 1e-12
    # no jump to the left-buckled state from there
    assert not [t for t in tg.transitions if t.source == src.id and tg.states[t.target].direction == "left"]
