"""The extremes of the beam scene, each against a limit or a symmetry, or refused with the reason.

Every case either gives a result checked against a reference (the continuum buckling strain
``slitcont.beam.buckling_strain``, a mirror image, the symmetric beam, the single-slit beam) or
a clear status (a ``SceneError`` naming the key and what is allowed, a warning from
``Scene.warnings()``); none may crash or give a silent wrong answer. All walks are protocol
analyses of ``models/beam_s06.toml`` (t = 0.125, right slit at z = 0, s = 0.6) or
``models/beam_dual_s2rl.toml`` at N = 40 segments, right branch unless stated.

* Width t = 0.01 ... 0.3: eps_b is the continuum one within the rod's discretisation error
  (about 2.8/N^2 low); thin beams refuse the default eps_min with the fix in the message, wide
  ones warn that eps_max = 0.1 is below buckling.
* A slit next to a clamp (z = +-0.49): the clamp's moment has the opposite sign to the
  mid-length one, so the right slit opens on the left-buckled branch and stays shut on the
  right one; z -> -z gives the same strains.
* A left and a right slit at the same z: on the right branch the left slit is compressed and
  stays shut, so the walk is the single right slit's; on the left branch it is its mirror.
* eps_max up to 0.3, N = 4, tiny and huge step limits, a 1e-9 force imperfection, a left slit.
"""

from __future__ import annotations

import numpy as np
import pytest

from slitcont.beam import buckling_strain
from slitcont.pipeline import analyse
from slitcont.scene import SceneError, load_scene

N = 40
COMMON = [f"model.segments={N}", "protocol.branches=right"]
BEAM = "models/beam_s06.toml"
DUAL = "models/beam_dual_s2rl.toml"
DISCRETE = 4.0 / N ** 2  # bound on the rod's relative eps_b error (measured ~2.8/N^2: 1.5e-3 - 2.1e-3 here)


def _scene(*overrides, path=BEAM):
    return load_scene(path, overrides=COMMON + list(overrides))


def _walk(*overrides, path=BEAM):
    return analyse(_scene(*overrides, path=path), "protocol")


def _switches(res):
    """(from, to, drive, instability, continuous, eps) of every branch's walk, in order."""
    return [(s["from"], s["to"], s["drive"], s["instability"], s["continuous"], s["eps"])
            for walk in res.protocol.switches for s in walk]


def _strains(res):
    return [s[-1] for s in _switches(res)]


def _eps_b(res):
    return [s[-1] for s in _switches(res) if s[3] == "branch_point"][0]


def _states(res, direction):
    return [s for s in res.transitions.states if s.direction == direction]


@pytest.fixture(scope="module")
def base():
    return _walk()


# ----------------------------------------------------------------------------- width t
@pytest.fixture(scope="module")
def widths():
    return {0.01: _walk("model.t=0.01", "protocol.eps_min=0.0001"),
            0.02: _walk("model.t=0.02", "protocol.eps_min=0.0006"),
            0.25: _walk("model.t=0.25", "protocol.eps_max=0.3"),
            0.3: _walk("model.t=0.3", "protocol.eps_max=0.3")}


@pytest.mark.parametrize("t, eps_min", [(0.01, "0.0001"), (0.02, "0.0006")])
def test_a_thin_beam_refuses_the_default_start_with_the_fix(t, eps_min):
    with pytest.raises(SceneError, match=rf"protocol.eps_min = 0.001 is out of range: allowed eps_min <= .*"
                                         rf"half the buckling strain .* with t = {t}: .*; "
                                         rf"use protocol.eps_min = {eps_min}$"):
        _scene(f"model.t={t}")


@pytest.mark.parametrize("t", [0.25, 0.3])
def test_a_wide_beam_warns_that_the_default_window_does_not_buckle(t):
    sc = _scene(f"model.t={t}")
    (w,) = sc.warnings()
    assert w.startswith("protocol.eps_max = 0.1 is below the buckling strain of the straight beam")
    res = analyse(sc, "protocol")
    assert res.failures == []
    assert [(s.label, s.lo, s.hi) for s in res.transitions.states] == [("flat", 0.001, 0.1)]
    assert buckling_strain(t) > 0.1


@pytest.mark.parametrize("t", [0.01, 0.02, 0.25, 0.3])
def test_every_width_is_accepted_and_buckles_at_the_continuum_strain(widths, t):
    res = widths[t]
    assert res.failures == []
    assert res.scene.warnings() == ()
    assert 0 < 1 - _eps_b(res) / buckling_strain(t) < DISCRETE


@pytest.mark.parametrize("t", [0.02, 0.25, 0.3])
def test_every_width_snaps_open_and_comes_back(widths, t):
    res = widths[t]
    eps_b = _eps_b(res)
    sw = _switches(res)
    assert sw[0][:4] == ("flat", "rb", "up", "branch_point") and sw[-1][:4] == ("rb", "flat", "down", "branch_point")
    assert sw[0][-1] == sw[-1][-1]
    opening = [s for s in sw if s[3] == "slit_opening" and s[2] == "up"]
    assert opening and all(eps_b < s[-1] < res.scene.protocol.eps_max for s in opening)
    # the walk ends fully open and comes back: its final state on the way up is rs
    assert opening[-1][1] == "rs"
    assert any(s.label == "rs" and s.hi == pytest.approx(res.scene.protocol.eps_max) for s in res.transitions.states)


# ----------------------------------------------------------------------------- slit next to a clamp
@pytest.fixture(scope="module")
def clamp_slits():
    return {z: _walk(f"model.slits.0.z={z}", "protocol.branches=both") for z in (0.49, -0.49)}


def test_a_slit_next_to_a_clamp_opens_on_the_other_branch(clamp_slits):
    for z, res in clamp_slits.items():
        assert res.failures == []
        assert 0 < 1 - _eps_b(res) / buckling_strain(0.125) < DISCRETE
        # the clamp's moment opposes the mid-length one: the right slit is compressed on the right branch
        assert [s.label for s in _states(res, "right")] == ["rb"]
        assert _states(res, "right")[0].hi == pytest.approx(0.1)
        assert sorted(s.label for s in _states(res, "left")) == ["lb", "ls"]
        assert any(s[3] == "slit_opening" and (s[0], s[1]) == ("lb", "ls") for s in _switches(res))


def test_a_slit_next_to_a_clamp_is_mirror_symmetric_in_z(clamp_slits):
    a, b = _switches(clamp_slits[0.49]), _switches(clamp_slits[-0.49])
    assert [s[:5] for s in a] == [s[:5] for s in b]
    assert np.allclose([s[-1] for s in a], [s[-1] for s in b], rtol=0, atol=1e-6)


@pytest.mark.parametrize("z", [0.5, -0.5])
def test_a_slit_at_the_clamp_is_refused(z):
    with pytest.raises(SceneError, match=rf"model.slits\[0\].z = {z} is out of range: allowed -0.5 < z < 0.5"):
        _scene(f"model.slits.0.z={z}")


# ----------------------------------------------------------------------------- two slits at one height
S_PAIR = 0.4  # each slit's depth; the two cuts leave a ligament of 0.2 t


@pytest.fixture(scope="module")
def pair():
    dual = _walk("model.slits.1.z=0.0", f"model.slits.0.s={S_PAIR}", f"model.slits.1.s={S_PAIR}",
                 "protocol.branches=both", path=DUAL)
    single = _walk(f"model.slits.0.s={S_PAIR}")
    return dual, single


def test_a_left_and_a_right_slit_at_one_height_open_one_per_branch(pair):
    dual, single = pair
    assert dual.failures == [] and single.failures == []
    sw = _switches(dual)
    right = [s for s in sw if s[0].startswith("r") or s[1].startswith("r")]
    left = [s for s in sw if s[0].startswith("l") or s[1].startswith("l")]
    # right branch: only the right slit (0) opens, the compressed left one stays shut -- the single slit's walk
    assert [s[1] for s in right if s[3] == "slit_opening"] == ["r:10"]
    assert [s[1] for s in left if s[3] == "slit_opening"] == ["l:01"]
    assert np.allclose([s[-1] for s in right], _strains(single), rtol=0, atol=1e-8)
    # left branch: the mirror image
    assert [s[2:5] for s in left] == [s[2:5] for s in right]
    assert np.allclose([s[-1] for s in left], [s[-1] for s in right], rtol=0, atol=1e-8)


# ----------------------------------------------------------------------------- window, resolution, steps
def test_a_long_window_changes_nothing_below_the_old_end(base):
    res = _walk("protocol.eps_max=0.3")
    assert res.failures == [] and base.failures == []
    assert [s[:5] for s in _switches(res)] == [s[:5] for s in _switches(base)]
    assert np.allclose(_strains(res), _strains(base), rtol=0, atol=1e-10)
    (rs,) = [s for s in res.transitions.states if s.label == "rs"]
    assert rs.hi == pytest.approx(0.3) and np.isfinite(rs.x_m_at(0.3))
    assert abs(rs.x_m_at(0.3)) > abs(rs.x_m_at(0.1)) > 0  # it keeps deflecting under compression


def test_four_segments_warn_and_buckle_as_low_as_the_warning_says():
    sc = _scene("model.segments=4")
    (w,) = sc.warnings()
    assert w.startswith("model.segments = 4 is coarse: eps_b comes out about 17 % low")
    res = analyse(sc, "protocol")
    assert res.failures == []
    low = 1 - _eps_b(res) / buckling_strain(0.125)
    assert 0.15 < low < 0.19
    assert [s[:4] for s in _switches(res)][0] == ("flat", "rb", "up", "branch_point")
    assert any(s.label == "rs" for s in res.transitions.states)


def test_a_step_limit_below_the_scene_step_is_refused_with_the_key():
    with pytest.raises(SceneError, match=r"numerics.ds = 0.002 is invalid: allowed ds_min \(1e-07\) <= ds <= "
                                         r"ds_max \(0.0001\)"):
        _scene("numerics.ds_max=1e-4")


def test_tiny_and_huge_steps_switch_at_the_same_strains(base):
    window = "protocol.eps_max=0.06"  # above every event of the walk (the last is the snap at 0.0548)
    tiny = _walk("numerics.ds_max=1e-4", "numerics.ds=1e-4", window)
    huge = _walk("numerics.ds_max=0.05", window)
    assert tiny.failures == [] and huge.failures == []
    assert [s[:5] for s in _switches(tiny)] == [s[:5] for s in _switches(huge)] == [s[:5] for s in _switches(base)]
    assert np.allclose(_strains(tiny), _strains(huge), rtol=0, atol=1e-6)
    assert np.allclose(_strains(huge), _strains(base), rtol=0, atol=1e-6)


# ----------------------------------------------------------------------------- imperfection, mirror
def test_a_tiny_force_imperfection_is_the_symmetric_beams_right_branch(base):
    res = _walk("model.imperfection.kind=force", "model.imperfection.magnitude=1e-9")
    assert res.failures == []
    sw = _switches(res)
    # no pitchfork: the beam starts on the right branch, then snaps open and folds back as the symmetric one
    assert not any(s[3] == "branch_point" for s in sw)
    ref = {(s[0], s[1], s[2], s[3]): s[-1] for s in _switches(base) if s[3] != "branch_point"}
    assert {(s[0], s[1], s[2], s[3]) for s in sw} == set(ref)
    for s in sw:
        assert s[-1] == pytest.approx(ref[s[:4]], abs=1e-4)
    assert all(s.direction == "right" for s in res.transitions.states)


def test_a_left_slit_walks_left_as_the_right_slit_walks_right(base):
    res = _walk("model.slits.0.side=left", "protocol.branches=left")
    assert res.failures == []
    mirror = {"flat": "flat", "rb": "lb", "rs": "ls"}
    assert [s[:5] for s in _switches(res)] == [(mirror[a], mirror[b], *r) for a, b, *r in
                                              (s[:5] for s in _switches(base))]
    assert np.allclose(_strains(res), _strains(base), rtol=0, atol=1e-8)
    for label in ("rb", "rs"):
        (r,) = [s for s in base.transitions.states if s.label == label]
        (l,) = [s for s in res.transitions.states if s.label == mirror[label]]
        assert (l.lo, l.hi) == pytest.approx((r.lo, r.hi), abs=1e-8)
        for eps in np.linspace(r.lo, r.hi, 7)[1:-1]:
            assert r.x_m_at(eps) > 0
            assert l.x_m_at(eps) == pytest.approx(-r.x_m_at(eps), abs=1e-8)
