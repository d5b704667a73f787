"""The scene key ``preset``: its validation, explicit keys winning over it, its round trip."""

from __future__ import annotations

import copy
import re
from pathlib import Path

import pytest

from slitcont.scene import PRESETS, Scene, SceneError, load_scene, preset_values

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
CHOICES = 'allowed "fast" | "balanced" | "accurate"'


def beam(**top) -> dict:
    """A beam scene that sets none of the keys a preset sets."""
    return {"name": "b", "model": {"kind": "beam", "t": 0.125, "slits": [{"side": "right", "z": 0.0, "s": 0.6}]},
            "protocol": {"eps_max": 0.1, "eps_min": 0.001}, **top}


def raises(match: str):
    return pytest.raises(SceneError, match="^" + re.escape(match) + "$")


# ---------------------------------------------------------------------------
# What each preset sets
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name, segments, strips, newton_tol, location_tol", [
    ("fast", 20, 6, 1e-10, 1e-10),
    ("balanced", 80, 8, 1e-10, 1e-10),
    ("accurate", 160, 32, 1e-10, 1e-10),
])
def test_a_preset_fills_the_keys_the_scene_does_not_set(name, segments, strips, newton_tol, location_tol):
    s = Scene.from_dict(beam(preset=name))
    assert s.preset == name
    assert (s.model.segments, s.model.strips) == (segments, strips)
    assert s.numerics == {"newton_tol": newton_tol, "location_tol": location_tol}
    st = s.settings()
    assert (st.newton_tol, st.location_tol) == (newton_tol, location_tol)
    # what it does not set keeps the scene's value or the default
    assert (s.model.t, s.model.slit_law, s.model.shear) == (0.125, "fibre", True)
    assert st.ds_max == 0.05 and st.max_steps == 2000


def test_without_a_preset_the_defaults_are_unchanged():
    s = Scene.from_dict(beam())
    assert s.preset is None
    assert (s.model.segments, s.model.strips) == (80, 8)
    assert s.numerics == {}
    assert "preset" not in s.to_dict()


def test_the_presets_order_speed_against_accuracy():
    seg = [PRESETS[p]["model"]["segments"] for p in ("fast", "balanced", "accurate")]
    strips = [PRESETS[p]["model"]["strips"] for p in ("fast", "balanced", "accurate")]
    assert seg == sorted(seg) and len(set(seg)) == 3
    assert strips == sorted(strips)
    # more than 4 unilateral coordinates (strips of the one slit): the full analysis's automatic
    # deflation stays off (at 4 strips it took minutes)
    from slitcont.pipeline import AUTO_DEFLATION_LIMIT

    assert min(strips) > AUTO_DEFLATION_LIMIT
    # looser tolerances lost an event of the full analysis (docs/accuracy.md): none is looser
    for p in PRESETS.values():
        assert p["numerics"]["newton_tol"] <= 1e-10 and p["numerics"]["location_tol"] <= 1e-10


def test_preset_values_is_a_copy():
    v = preset_values("fast")
    v["model"]["segments"] = 999
    assert PRESETS["fast"]["model"]["segments"] == 20
    assert Scene.from_dict(beam(preset="fast")).model.segments == 20


# ---------------------------------------------------------------------------
# Explicit keys win
# ---------------------------------------------------------------------------

def test_explicit_model_keys_win():
    data = beam(preset="accurate")
    data["model"]["segments"] = 40
    s = Scene.from_dict(data)
    assert (s.model.segments, s.model.strips) == (40, 32)
    data["model"]["strips"] = 2
    assert Scene.from_dict(data).model.strips == 2


def test_explicit_numerics_win_and_the_rest_is_kept():
    data = beam(preset="fast", numerics={"newton_tol": 1e-11, "ds_max": 0.005})
    s = Scene.from_dict(data)
    assert s.numerics == {"newton_tol": 1e-11, "location_tol": 1e-10, "ds_max": 0.005}


def test_an_override_sets_the_preset_and_the_file_keys_win():
    # beam_s06.toml sets segments = 80 itself: the preset gives only strips and tolerances
    s = load_scene(MODELS / "beam_s06.toml", ["preset=accurate"])
    assert (s.model.segments, s.model.strips) == (80, 32)
    assert s.numerics["newton_tol"] == 1e-10 and s.numerics["ds_max"] == 0.005
    # an override of a preset key wins over the preset too
    s = load_scene(MODELS / "beam_s06.toml", ["preset=fast", "model.strips=16"])
    assert (s.model.segments, s.model.strips, s.numerics["location_tol"]) == (80, 16, 1e-10)


def test_a_bad_numerics_table_is_reported_with_a_preset():
    with pytest.raises(SceneError, match=r"^numerics = \[1\] is not a table"):
        Scene.from_dict(beam(preset="fast", numerics=[1]))


# ---------------------------------------------------------------------------
# Validation: one line naming the key and the allowed values
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("value, message", [
    ("quick", f'preset = "quick" is not one of the choices: {CHOICES}'),
    ("Fast", f'preset = "Fast" is not one of the choices: {CHOICES}'),
    (3, f"preset = 3 is not one of the choices: {CHOICES}"),
    (True, f"preset = true is not one of the choices: {CHOICES}"),
    ({"segments": 20}, f"preset = {{segments = 20}} is not one of the choices: {CHOICES}"),
])
def test_a_bad_preset_is_one_line_naming_the_key(value, message):
    with raises(message):
        Scene.from_dict(beam(preset=value))


def test_a_preset_needs_a_beam():
    data = {"name": "t", "model": {"kind": "truss"}, "protocol": {"eps_max": 0.1}, "preset": "fast"}
    with raises('preset = "fast" is not allowed with model.kind = "truss": allowed only with model.kind = '
                '"beam" (a preset sets a beam\'s segments, strips and tolerances; its errors are measured '
                'on the beam); leave preset out'):
        Scene.from_dict(data)


def test_load_scene_prefixes_the_path():
    with pytest.raises(SceneError, match=r"beam_s06\.toml: preset = \"slow\" is not one of the choices"):
        load_scene(MODELS / "beam_s06.toml", ["preset=slow"])


def test_direct_construction_checks_the_preset():
    s = Scene.from_dict(beam())
    with raises(f'preset = "medium" is not one of the choices: {CHOICES}'):
        Scene(s.name, s.description, s.model, s.protocol, s.numerics, preset="medium")
    assert Scene(s.name, s.description, s.model, s.protocol, s.numerics, preset="fast").model.segments == 80


def test_preset_values_refuses_an_unknown_name():
    with raises(f'preset = "turbo" is not one of the choices: {CHOICES}'):
        preset_values("turbo")


# ---------------------------------------------------------------------------
# Round trip
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(PRESETS))
def test_round_trip(name):
    data = beam(preset=name, numerics={"ds_max": 0.005})
    data["model"]["strips"] = 16
    original = copy.deepcopy(data)
    s = Scene.from_dict(data)
    assert data == original                       # the input is not modified
    d = s.to_dict()
    assert d["preset"] == name
    assert d["model"]["strips"] == 16 and d["model"]["segments"] == PRESETS[name]["model"]["segments"]
    back = Scene.from_dict(d)
    assert back == s and hash(back) == hash(s)
    assert back.numerics == s.numerics and back.settings() == s.settings()


def test_the_preset_is_part_of_equality():
    a = Scene.from_dict(beam(preset="balanced"))
    b = Scene.from_dict(beam(numerics=PRESETS["balanced"]["numerics"]))
    assert (a.model, a.numerics) == (b.model, b.numerics)
    assert a != b


def test_a_claim_scene_keeps_the_preset():
    data = beam(preset="fast", expect=[{"claim": "c", "reproduced": True, "strains": {"eps_b": 0.0456},
                                         "set": ["protocol.eps_max=0.08"]}])
    s = Scene.from_dict(data)
    v = s.claim_scene(0)
    assert v.preset == "fast" and v.protocol.eps_max == 0.08 and v.model.segments == 20


# ---------------------------------------------------------------------------
# The documentation states the presets as they are
# ---------------------------------------------------------------------------

def test_docs_scenes_lists_each_preset_as_defined():
    text = (ROOT / "docs" / "scenes.md").read_text()
    for name, v in PRESETS.items():
        row = (f"| `{name}` | {v['model']['segments']} | {v['model']['strips']} | "
               f"{v['numerics']['newton_tol']:g} | {v['numerics']['location_tol']:g} |")
        assert row in text, row
