"""The finite-strain cell of the open cut (slitcont.continuum.cells.open_cut_cell / open_cut_response)."""

from __future__ import annotations

import math

import pytest

from slitcont.beam import crack_integrals
from slitcont.continuum.cells import (
    cut_strip,
    end_response,
    open_cut_cell,
    open_cut_response,
)

S = 0.6
DENSITY = 4


@pytest.fixture(scope="module")
def right():
    return open_cut_cell(S, density=DENSITY)


@pytest.fixture(scope="module")
def left():
    return open_cut_cell(S, density=DENSITY, side="left")


@pytest.fixture(scope="module")
def finite(right):
    """The right cell at the beam's force, through the opening of the cut."""
    return open_cut_response(right, 0.035, [0.3, 0.6])


def test_tiny_load_matches_small_strain_compliance(right):
    """At a tiny load (M / (P W) ~ 1e4: the force's lever ``e P`` negligible) the cell's crack compliance
    (rotation at the cut per moment there) is the small-strain one of ``end_response`` on the same
    geometry (a strip 4 W long, the cut at mid-length, its top free under a linear end stress), by both
    measures: the end rotation less the bonded cell's at the same moment (measured: 0.005 % apart), and
    the rows' procedure (here the rigid ends: -0.6 %)."""
    P, r = 1e-10, [1e-4]
    cut = open_cut_response(right, P, r, max_step=1.0)[0]
    bonded = open_cut_response(right, P, r, bonded=True, max_step=1.0)[0]
    assert cut["closed"] == 0
    rows = cut["rotation"] / cut["M"]
    ends = (cut["rotation_end"] - bonded["rotation_end"] * cut["M"] / bonded["M"]) / cut["M"]
    strip = cut_strip(S, DENSITY, 0.25)
    r1, _, closed = end_response(strip, 0.0, 1.0)
    r0, _, _ = end_response(strip, 0.0, 1.0, bonded=True)
    small = r1 - r0
    assert not closed
    assert ends == pytest.approx(small, rel=2e-3)
    assert rows == pytest.approx(small, rel=0.012)
    tada = 72 * math.pi * crack_integrals(0.0, S)[0]
    assert 0.9 < small / tada < 1.1


def test_intact_cell_has_no_rotation_at_the_cut(right):
    """The bonded cell: the rows' procedure finds no rotation at the cut, at a tiny load and at the beam's."""
    tiny = open_cut_response(right, 1e-10, [1e-4], bonded=True, max_step=1.0)[0]
    assert abs(tiny["rotation"]) < 0.01 * tiny["rotation_end"]
    big = open_cut_response(right, 0.035, [0.3, 0.6], bonded=True)
    assert [abs(b["rotation"]) < 0.006 for b in big] == [True, True]
    assert all(b["closed"] == 0 for b in big)


def test_open_at_the_beams_rotation_and_statics(finite):
    """At P = 0.035 the cut opens as the ends turn; the axial force is P, the symmetric cell has no lateral
    reaction, and the rotation concentrated at the cut grows with the moment."""
    a, b = finite
    assert b["closed"] == 0 and b["rotation"] > 0.2
    assert a["closed"] > 0
    for x in finite:
        assert x["axial_force"] == pytest.approx(0.035, rel=1e-9)
        assert abs(x["H_over_P"]) < 1e-4
    assert b["M"] > a["M"] > 0 and b["rotation"] > a["rotation"]
    assert 0.3 < b["M"] / b["P"] < 0.7


def test_left_cut_is_the_mirror_image(left, finite):
    mirrored = open_cut_response(left, 0.035, [0.3, 0.6])
    assert len(mirrored) == len(finite)
    for m, r in zip(mirrored, finite):
        assert m["closed"] == r["closed"]
        for key in ("M", "rotation", "rotation_end", "mouth_gap", "centre_lateral"):
            assert m[key] == pytest.approx(r[key], rel=1e-6, abs=1e-9), key


@pytest.mark.parametrize("kwargs, field", [({"s": 0.0}, "s"), ({"s": 1.0}, "s"), ({"s": 1.5}, "s"),
                                           ({"s": 0.6, "density": 0}, "density"),
                                           ({"s": 0.6, "density": 1}, "density"),
                                           ({"s": 0.6, "length": 0.2}, "length"),
                                           ({"s": 0.6, "side": "up"}, "side")])
def test_bad_cell_input(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field} = .* is invalid: allowed"):
        open_cut_cell(**kwargs)


@pytest.mark.parametrize("P", [0.0, -0.01, float("nan")])
def test_bad_force(right, P):
    with pytest.raises(ValueError, match=r"^P = .* is invalid: allowed P > 0"):
        open_cut_response(right, P, [0.1])


def test_descending_path_after_a_ramp_finds_the_same_states(right, finite):
    """Reaching the open cut by a ramp of the force at a large rotation and then turning back finds the
    states of the path traced upwards from rest (the 4 W cell has one equilibrium per rotation)."""
    down = open_cut_response(right, 0.035, [0.6, 0.3], ramp_from=0.01, ramp_steps=5)
    for d, u in zip(down, finite[::-1]):
        assert d["closed"] == u["closed"]
        assert d["M"] == pytest.approx(u["M"], rel=1e-8)
        assert d["rotation"] == pytest.approx(u["rotation"], rel=1e-7, abs=1e-10)
