"""The protocol walk where several unilateral coordinates cross their zero at one strain.

Two slits mirrored top-down open their strips in pairs, each strip with its mirror image at one
strain. Switching one strip alone is inadmissible (its mirror image's multiplier turns negative),
so the walk relaxes just past the event; when the multipliers there are still below the
relaxation's tolerance the relaxation comes back in the mode the walk left, and the walk used to
stop there. The walk now switches every coordinate that violates its constraint just past the end
together (``_Walker.switched_together``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from slitcont.problem import EnergyProblem
from slitcont.quasistatic import protocol_analysis
from slitcont.scene import load_scene
from slitcont.sweep import SweepSpec, evaluate_point, parse_axis


def _pair(slope: float) -> EnergyProblem:
    """A free coordinate and two unilateral ones, symmetric, whose multipliers ``slope (1 - p)``
    vanish together at ``p = 1``; one opening alone pushes the other's multiplier negative."""
    x, a, b, p = sp.symbols("x a b p")
    E = x ** 2 / 2 - p * x / 10 + (a ** 2 + b ** 2) / 2 + a * b / 2 + slope * (1 - p) * (a + b) + (a ** 4 + b ** 4) / 4
    return EnergyProblem.from_sympy(E, [x, a, b], p, unilateral=[a, b], outputs={"x_m": x + a - b})


@pytest.mark.parametrize("slope", [1.0, 1e-4])
def test_a_pair_crossing_together_opens_together(slope):
    # slope 1e-4: just past the event (delta = 2e-6) the multipliers are -2e-10, inside the
    # relaxation's tolerance (1e-9); slope 1: outside it, the relaxation alone finds the pair
    res = protocol_analysis(_pair(slope), (0.0, 2.0), branches="right")
    assert res.failures == []
    got = [(s["from"], s["to"], s["drive"], s["instability"], s["continuous"]) for s in res.switches[0]]
    assert got == [("r:00", "r:11", "up", "slit_opening", True), ("r:11", "r:00", "down", "slit_opening", True)]
    np.testing.assert_allclose([s["eps"] for s in res.switches[0]], [1.0, 1.0], rtol=0, atol=1e-9)
    assert [s.label for s in res.states] == ["r:00", "r:11"]


def _left_left(z0: float, z1: float) -> dict:
    """The left-left map's grid point ``(z0, z1)``, analysed as the sweep does (structured mesh,
    right-buckled branch)."""
    scene = load_scene(Path(__file__).resolve().parents[1] / "models" / "beam_dual_s2rl.toml",
                       overrides=['model.slits.0.side="left"'])
    spec = SweepSpec(scene.to_dict(), (parse_axis(f"model.slits.0.z={z0}:{z0}:1"),
                                       parse_axis(f"model.slits.1.z={z1}:{z1}:1")))
    return evaluate_point(spec.to_dict(), 0, (0, 0), (z0, z1))


#: Measured (2026-12, the right-buckled branch): the pitchfork, then both slits' last strips at one
#: strain, up and down.
EPS_B = 0.04590453708695613
EPS_OPEN = 0.09154614972401531
EPS_CLOSE = 0.09154614972399787


@pytest.fixture(scope="module")
def mirrored_pair():
    return [_left_left(-0.375, 0.375), _left_left(0.375, -0.375)]


def test_left_left_mirrored_pair_completes(mirrored_pair):
    for rec in mirrored_pair:
        assert rec["status"] == "ok", rec["message"]
        assert json.loads(rec["failures_json"]) == []
        assert rec["regime"] == "S2ll*"            # both left slits open smoothly, together
        assert rec["eps_b"] == pytest.approx(EPS_B, abs=1e-6)
        for c in (0, 1):
            assert rec[f"opening_{c}"] == rec[f"closing_{c}"] == "smooth"
            assert rec[f"eps_o_{c}"] == pytest.approx(EPS_OPEN, abs=1e-6)
            assert rec[f"eps_c_{c}"] == pytest.approx(EPS_CLOSE, abs=1e-6)
        (walk,) = json.loads(rec["switches_json"])
        got = [(s["from"], s["to"], s["drive"], s["instability"], s["continuous"]) for s in walk["switches"]]
        assert got == [("flat", "r:00", "up", "branch_point", True), ("r:00", "r:11", "up", "slit_opening", True),
                       ("r:11", "r:00", "down", "slit_opening", True), ("r:00", "flat", "down", "branch_point", True)]
        np.testing.assert_allclose([s["eps"] for s in walk["switches"]], [EPS_B, EPS_OPEN, EPS_CLOSE, EPS_B],
                                   rtol=0, atol=1e-6)


def test_left_left_mirrored_pair_is_mirror_symmetric(mirrored_pair):
    a, b = ([s["eps"] for s in json.loads(r["switches_json"])[0]["switches"]] for r in mirrored_pair)
    assert len(a) == len(b) == 4
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    assert mirrored_pair[0]["regime"] == mirrored_pair[1]["regime"]
