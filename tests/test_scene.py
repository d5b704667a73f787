"""Tests of the scene layer: the TOML format, its validation, overrides, round trips."""

from __future__ import annotations

import copy
import json
import math
import re
from pathlib import Path

import pytest
from hypothesis import given, settings as hsettings, strategies as st

from slitcont.scene import (BeamSpec, ImperfectionSpec, Protocol, Scene, SceneError, SlitSpec,
                            TrussSpec, load_scene)
from slitcont.settings import ContinuationSettings, SettingsError
from slitcont.geometry import SLIT_S_MIN_WHY as S_WHY

MODELS = Path(__file__).resolve().parent.parent / "models"
KS = ("allowed 0.001 <= ks <= 1000 (the solver's tolerances are absolute, in units where ks = 1; "
      "only kappa/ks matters, so rescale)")
KAPPA_WHY = ("stiffer, the open branch's inadmissible continuation folds within 1e-9 of the buckling "
             "point; the hinge is rigid already (the opening falls as 1/kappa)")
SEG = ("allowed an integer 4 <= segments <= 1000 (eps_b is converged to 3e-6 at 1000; finer costs "
       "minutes and buys nothing)")
EPS_MAX = "allowed 0 < eps_max < 1 (at eps = 1 the clamps meet)"

TRUSS_TOML = """\
name = "truss"
description = "Slit-truss model of the paper's Fig. 3 (ks = 1, lH = 0.125, kappa_alpha = 0.048, kappa_theta = 3 kappa_alpha)"
[model]
kind = "truss"
ks = 1.0
lH = 0.125
kappa_alpha = 0.048
kappa_theta = 0.144
side = "right"
[protocol]
eps_max = 0.1
[numerics]
ds_max = 0.005
"""


def truss() -> dict:
    return {"name": "t", "model": {"kind": "truss"}, "protocol": {"eps_max": 0.1}}


def beam() -> dict:
    return {
        "name": "b",
        "model": {"kind": "beam", "t": 0.125,
                  "slits": [{"side": "right", "z": 0.0, "s": 0.5},
                            {"side": "left", "z": 0.25, "s": 0.75}]},
        "protocol": {"eps_max": 0.08},
    }


def with_(data: dict, path: str, value) -> dict:
    """A deep copy of ``data`` with the dotted ``path`` (ints index lists) set to ``value``."""
    data = copy.deepcopy(data)
    parts = path.split(".")
    node = data
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return data


def without(data: dict, path: str) -> dict:
    data = copy.deepcopy(data)
    parts = path.split(".")
    node = data
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node[p]
    del node[parts[-1]]
    return data


def raises(match: str):
    return pytest.raises(SceneError, match=re.escape(match))


# ---------------------------------------------------------------------------
# The catalogue and the reference example
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("path", sorted(MODELS.glob("*.toml")), ids=lambda p: p.name)
def test_every_catalogue_scene_loads(path):
    scene = load_scene(path)
    assert scene.name
    assert Scene.from_dict(scene.to_dict()) == scene
    assert isinstance(scene.settings(), ContinuationSettings)


def test_catalogue_has_the_three_truss_scenes():
    names = {p.name for p in MODELS.glob("*.toml")}
    assert {"truss.toml", "truss_snapping.toml", "truss_deep_hysteresis.toml"} <= names
    expected = {"truss.toml": ("truss", 0.144), "truss_snapping.toml": ("truss-snapping", 0.03),
                "truss_deep_hysteresis.toml": ("truss-deep-hysteresis", 0.01)}
    for file, (name, kt) in expected.items():
        s = load_scene(MODELS / file)
        assert s.name == name
        assert s.model == TrussSpec(ks=1.0, lH=0.125, kappa_alpha=0.048, kappa_theta=kt, side="right")
        assert s.protocol == Protocol(eps_max=0.1)


def test_truss_example(tmp_path):
    f = tmp_path / "truss.toml"
    f.write_text(TRUSS_TOML)
    s = load_scene(f)
    assert s.name == "truss"
    assert s.description.startswith("Slit-truss model")
    assert s.model == TrussSpec(1.0, 0.125, 0.048, 0.144, "right")
    assert s.protocol == Protocol(eps_max=0.1, eps_min=0.0, direction="up")
    assert s.numerics == {"ds_max": 0.005}
    assert load_scene(str(f)) == s


def test_truss_defaults_are_the_papers():
    s = Scene.from_dict(truss())
    m = s.model
    assert (m.ks, m.lH, m.kappa_alpha, m.side) == (1.0, 0.125, 0.048, "right")
    assert m.kappa_theta == pytest.approx(3 * 0.048)
    assert s.description == ""
    assert s.numerics == {}
    assert s.protocol == Protocol(eps_max=0.1, eps_min=0.0, direction="up")


def test_kappa_theta_default_follows_kappa_alpha():
    s = Scene.from_dict(with_(truss(), "model.kappa_alpha", 0.01))
    assert s.model.kappa_theta == pytest.approx(0.03)


def test_ints_are_stored_as_floats():
    s = Scene.from_dict(with_(with_(truss(), "model.ks", 2), "protocol.eps_min", -0))
    assert type(s.model.ks) is float and s.model.ks == 2.0
    assert type(s.protocol.eps_max) is float
    assert type(s.protocol.eps_min) is float
    b = Scene.from_dict(with_(beam(), "model.slits.0.z", 0))
    assert type(b.model.slits[0].z) is float


# ---------------------------------------------------------------------------
# Top level
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("data, message", [
    (without(truss(), "name"), "name is missing: allowed a non-empty string"),
    (with_(truss(), "name", ""), 'name = "" is empty: allowed a non-empty string'),
    (with_(truss(), "name", "   "), 'name = "   " is empty: allowed a non-empty string'),
    (with_(truss(), "name", 3), "name = 3 is not a string: allowed a non-empty string"),
    (with_(truss(), "description", 1.5), "description = 1.5 is not a string: allowed a string"),
    (with_(truss(), "extra", 1),
     "extra is not a known key: allowed name, description, model, protocol, numerics"),
    (without(truss(), "model"), 'model is missing: allowed a table with kind = "truss" | "beam"'),
    (with_(truss(), "model", 3), "model = 3 is not a table"),
    (without(truss(), "protocol"), "protocol is missing: allowed a table with 0 < eps_max < 1"),
    (with_(truss(), "protocol", "fast"), 'protocol = "fast" is not a table'),
    (with_(truss(), "numerics", [1]), "numerics = [1] is not a table"),
])
def test_top_level_errors(data, message):
    with raises(message):
        Scene.from_dict(data)


def test_scene_error_is_a_value_error():
    assert issubclass(SceneError, ValueError)
    with pytest.raises(ValueError):
        Scene.from_dict(without(truss(), "name"))


def test_data_must_be_a_table():
    with raises("is not a table"):
        Scene.from_dict([1, 2])


def test_from_dict_does_not_modify_its_input():
    data = beam()
    before = copy.deepcopy(data)
    Scene.from_dict(data, ["model.slits.0.s=0.4", "numerics.ds_max=0.001"])
    assert data == before


# ---------------------------------------------------------------------------
# [model], kind = "truss"
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("data, message", [
    (without(truss(), "model.kind"), 'model.kind is missing: allowed "truss" | "beam"'),
    (with_(truss(), "model.kind", "plate"),
     'model.kind = "plate" is not one of the choices: allowed "truss" | "beam"'),
    (with_(truss(), "model.kind", 1), 'model.kind = 1 is not one of the choices: allowed "truss" | "beam"'),
    (with_(truss(), "model.kapa_alpha", 0.1),
     "model.kapa_alpha is not a known key: allowed ks, lH, kappa_alpha, kappa_theta, side"),
    (with_(truss(), "model.slits", []),
     "model.slits is not a known key: allowed ks, lH, kappa_alpha, kappa_theta, side"),
    (with_(truss(), "model.ks", 0.0), "model.ks = 0.0 is out of range: " + KS),
    (with_(truss(), "model.ks", -1), "model.ks = -1 is out of range: " + KS),
    (with_(truss(), "model.ks", math.inf), "model.ks = inf is not a finite number: " + KS),
    (with_(truss(), "model.ks", math.nan), "model.ks = nan is not a finite number: " + KS),
    (with_(truss(), "model.ks", True), "model.ks = true is not a number: " + KS),
    (with_(truss(), "model.ks", "1"), 'model.ks = "1" is not a number: ' + KS),
    (with_(truss(), "model.lH", 0), "model.lH = 0 is out of range: allowed 0 < lH < 1"),
    (with_(truss(), "model.lH", 1.0), "model.lH = 1.0 is out of range: allowed 0 < lH < 1"),
    (with_(truss(), "model.lH", False), "model.lH = false is not a number: allowed 0 < lH < 1"),
    (with_(truss(), "model.kappa_alpha", -0.001),
     "model.kappa_alpha = -0.001 is out of range: allowed 0 <= kappa_alpha <= 1e+08 ks = 1e+08 ("
     + KAPPA_WHY + ")"),
    (with_(truss(), "model.kappa_alpha", math.inf),
     "model.kappa_alpha = inf is not a finite number: allowed 0 <= kappa_alpha <= 1e+08 ks = 1e+08 ("
     + KAPPA_WHY + ")"),
    (with_(truss(), "model.kappa_theta", -0.5),
     "model.kappa_theta = -0.5 is out of range: allowed 0 <= kappa_theta <= 1e+08 ks = 1e+08 ("
     + KAPPA_WHY + ")"),
    (with_(truss(), "model.kappa_theta", 2e8),
     "model.kappa_theta = 200000000.0 is out of range: allowed 0 <= kappa_theta <= 1e+08 ks = 1e+08 ("
     + KAPPA_WHY + ")"),
    (with_(truss(), "model.side", "up"),
     'model.side = "up" is not one of the choices: allowed "right" | "left"'),
])
def test_truss_errors(data, message):
    with raises(message):
        Scene.from_dict(data)


@pytest.mark.parametrize("key, value", [("kappa_alpha", 1e-4), ("kappa_theta", 0), ("side", "left"),
                                        ("lH", 0.999), ("ks", 1e-3), ("ks", 1e3),
                                        ("kappa_theta", 1e8)])
def test_truss_boundary_values_accepted(key, value):
    s = Scene.from_dict(with_(truss(), f"model.{key}", value))
    assert getattr(s.model, key) == value


def test_truss_spec_validates_itself():
    with raises("TrussSpec.ks = -1.0 is out of range: " + KS):
        TrussSpec(ks=-1.0)
    assert TrussSpec().kappa_theta == pytest.approx(0.144)
    assert TrussSpec(ks=2).ks == 2.0 and type(TrussSpec(ks=2).ks) is float


# ---------------------------------------------------------------------------
# [model], kind = "beam"
# ---------------------------------------------------------------------------

def test_beam_defaults():
    s = Scene.from_dict({"name": "b", "model": {"kind": "beam"}, "protocol": {"eps_max": 0.1}})
    assert s.model == BeamSpec(t=0.125, segments=80, shear=True, slit_law="fibre", slits=(),
                               imperfection=None)


@pytest.mark.parametrize("t, shear", [(0.125, True), (0.05, True), (0.049, False), (0.01, False)])
def test_shear_default_follows_t(t, shear):
    s = Scene.from_dict(with_(beam(), "model.t", t))
    assert s.model.shear is shear


def test_shear_explicit_overrides_default():
    assert Scene.from_dict(with_(beam(), "model.shear", False)).model.shear is False
    assert Scene.from_dict(with_(with_(beam(), "model.t", 0.01), "model.shear", True)).model.shear is True


def test_beam_slits_parsed():
    s = Scene.from_dict(beam())
    assert s.model.slits == (SlitSpec("right", 0.0, 0.5), SlitSpec("left", 0.25, 0.75))


@pytest.mark.parametrize("data, message", [
    (with_(beam(), "model.ks", 1.0),
     "model.ks is not a known key: allowed t, segments, shear, slit_law, strips, material, slit_sliding, slit_force, slits, imperfection"),
    (with_(beam(), "model.t", 0.5), "model.t = 0.5 is out of range: allowed 0 < t < 0.5"),
    (with_(beam(), "model.t", 0), "model.t = 0 is out of range: allowed 0 < t < 0.5"),
    (with_(beam(), "model.t", "thick"), 'model.t = "thick" is not a number: allowed 0 < t < 0.5'),
    (with_(beam(), "model.segments", 3),
     "model.segments = 3 is out of range: " + SEG),
    (with_(beam(), "model.segments", 80.0),
     "model.segments = 80.0 is not an integer: " + SEG),
    (with_(beam(), "model.segments", True),
     "model.segments = true is not an integer: " + SEG),
    (with_(beam(), "model.shear", 1), "model.shear = 1 is not a boolean: allowed true | false"),
    (with_(beam(), "model.slit_law", "kern"),
     'model.slit_law = "kern" is not one of the choices: allowed "fibre" | "pivot"'),
    (with_(beam(), "model.slits", {"side": "right"}),
     "model.slits = {side = \"right\"} is not an array of tables: allowed [[model.slits]] entries "
     "with keys side, z, s"),
    (with_(beam(), "model.slits.1", 7), "model.slits[1] = 7 is not a table: allowed a table with keys side, z, s"),
    (with_(beam(), "model.slits.0.s", 1.2), "model.slits[0].s = 1.2 is out of range: allowed 0.01 <= s < 1 (" + S_WHY + ")"),
    (with_(beam(), "model.slits.1.s", 0.0), "model.slits[1].s = 0.0 is out of range: allowed 0.01 <= s < 1 (" + S_WHY + ")"),
    (with_(beam(), "model.slits.1.z", 0.6),
     "model.slits[1].z = 0.6 is out of range: allowed -0.5 < z < 0.5"),
    (with_(beam(), "model.slits.1.z", -0.51),
     "model.slits[1].z = -0.51 is out of range: allowed -0.5 < z < 0.5"),
    (with_(beam(), "model.slits.0.side", "top"),
     'model.slits[0].side = "top" is not one of the choices: allowed "right" | "left"'),
    (without(beam(), "model.slits.0.side"), 'model.slits[0].side is missing: allowed "right" | "left"'),
    (without(beam(), "model.slits.1.z"), "model.slits[1].z is missing: allowed -0.5 < z < 0.5"),
    (without(beam(), "model.slits.1.s"), "model.slits[1].s is missing: allowed 0.01 <= s < 1 (" + S_WHY + ")"),
    (with_(beam(), "model.slits.0.depth", 0.5),
     "model.slits[0].depth is not a known key: allowed side, z, s"),
])
def test_beam_errors(data, message):
    with raises(message):
        Scene.from_dict(data)


def test_two_slits_on_one_side_at_one_z_rejected():
    data = with_(beam(), "model.slits.1", {"side": "right", "z": 0, "s": 0.3})
    with raises('model.slits[1] = {side = "right", z = 0.0, s = 0.3} duplicates model.slits[0]: '
                'two slits on side "right" at z = 0.0; allowed at most one slit per side and z'):
        Scene.from_dict(data)


def test_slits_at_one_z_on_opposite_sides_accepted():
    data = with_(beam(), "model.slits.1", {"side": "left", "z": 0.0, "s": 0.3})
    assert len(Scene.from_dict(data).model.slits) == 2


def test_beam_with_no_slits_accepted():
    assert Scene.from_dict(without(beam(), "model.slits")).model.slits == ()


@pytest.mark.parametrize("imp, expected", [
    ({"kind": "force", "magnitude": 1e-4}, ImperfectionSpec("force", 1e-4)),
    ({"kind": "offset", "magnitude": -0.001}, ImperfectionSpec("offset", -0.001, None)),
    ({"kind": "indenter", "magnitude": 0.01, "x_in": 0.02}, ImperfectionSpec("indenter", 0.01, 0.02)),
    ({"kind": "indenter", "magnitude": -1, "x_in": -0.125}, ImperfectionSpec("indenter", -1.0, -0.125)),
])
def test_imperfection_accepted(imp, expected):
    s = Scene.from_dict(with_(beam(), "model.imperfection", imp))
    assert s.model.imperfection == expected
    assert Scene.from_dict(s.to_dict()) == s


@pytest.mark.parametrize("imp, message", [
    ({"magnitude": 1.0}, 'model.imperfection.kind is missing: allowed "force" | "offset" | "indenter"'),
    ({"kind": "push", "magnitude": 1.0},
     'model.imperfection.kind = "push" is not one of the choices: allowed "force" | "offset" | "indenter"'),
    ({"kind": "force"}, "model.imperfection.magnitude is missing: allowed a finite number"),
    ({"kind": "force", "magnitude": math.inf},
     "model.imperfection.magnitude = inf is not a finite number: allowed a finite number"),
    ({"kind": "force", "magnitude": "big"},
     'model.imperfection.magnitude = "big" is not a number: allowed a finite number'),
    ({"kind": "force", "magnitude": 1.0, "x_in": 0.1},
     'model.imperfection.x_in = 0.1 is not allowed with kind = "force": allowed only with kind = "indenter"'),
    ({"kind": "indenter", "magnitude": 1.0, "x_in": math.nan},
     "model.imperfection.x_in = nan is not a finite number: allowed a finite number"),
    ({"kind": "force", "magnitude": 1.0, "where": 0},
     "model.imperfection.where is not a known key: allowed kind, magnitude, x_in"),
    (3, "model.imperfection = 3 is not a table: allowed a table with keys kind, magnitude, x_in"),
])
def test_imperfection_errors(imp, message):
    with raises(message):
        Scene.from_dict(with_(beam(), "model.imperfection", imp))


def test_beam_spec_validates_itself():
    with raises("SlitSpec.s = 1.5 is out of range: allowed 0.01 <= s < 1 (" + S_WHY + ")"):
        SlitSpec("right", 0.0, 1.5)
    with raises("BeamSpec.slits[1] = "):
        BeamSpec(slits=(SlitSpec("left", 0.1, 0.5), SlitSpec("left", 0.1, 0.6)))
    b = BeamSpec(slits=[SlitSpec("left", 0, 0.5)])
    assert b.slits == (SlitSpec("left", 0.0, 0.5),) and isinstance(b.slits, tuple)


def test_build_model_beam():
    m = Scene.from_dict(beam()).build_model()
    assert m.name == "beam"
    assert len(m.unilateral) >= 2  # at least one unilateral pair per slit
    values = {str(s): v for s, v in m.params.items()}
    assert abs(values["EI"] / values["EA"] - 0.125**2 / 12) < 1e-15  # EI/EA = t^2/12 for t = 0.125


# ---------------------------------------------------------------------------
# Hypothesis: the slit ranges
# ---------------------------------------------------------------------------

inside_s = st.floats(min_value=0.0, max_value=1.0, exclude_min=True, exclude_max=True)
inside_z = st.floats(min_value=-0.5, max_value=0.5, exclude_min=True, exclude_max=True)
outside_s = st.one_of(st.floats(max_value=0.01, exclude_max=True), st.floats(min_value=1.0))
inside_depth = st.floats(min_value=0.01, max_value=1.0, exclude_max=True)  # SLIT_S_MIN <= s < 1
outside_z = st.one_of(st.floats(max_value=-0.5),
                      st.floats(min_value=0.5))


@given(s=inside_depth, z=inside_z, side=st.sampled_from(["right", "left"]))
def test_any_slit_inside_the_ranges_validates(s, z, side):
    data = with_(beam(), "model.slits", [{"side": side, "z": z, "s": s}])
    scene = Scene.from_dict(data)
    assert scene.model.slits == (SlitSpec(side, z, s),)
    assert Scene.from_dict(json.loads(json.dumps(scene.to_dict()))) == scene


@given(s=outside_s)
def test_any_slit_depth_outside_is_rejected(s):
    data = with_(beam(), "model.slits.1.s", s)
    with pytest.raises(SceneError, match=r"^model\.slits\[1\]\.s = .* allowed 0\.01 <= s < 1 \(a shallower cut .*\)$"):
        Scene.from_dict(data)


@given(z=outside_z)
def test_any_slit_position_outside_is_rejected(z):
    data = with_(beam(), "model.slits.0.z", z)
    with pytest.raises(SceneError, match=r"^model\.slits\[0\]\.z = .* allowed -0\.5 < z < 0\.5$"):
        Scene.from_dict(data)


@given(ks=st.floats(min_value=1e-3, max_value=1e3), lH=inside_s,
       ka=st.floats(min_value=1e-6, max_value=10.0), kt=st.one_of(st.none(), st.floats(0.0, 10.0)),
       eps_max=st.floats(min_value=1e-6, max_value=1.0, exclude_max=True))
def test_truss_round_trip_property(ks, lH, ka, kt, eps_max):
    model = {"kind": "truss", "ks": ks, "lH": lH, "kappa_alpha": ka}
    if kt is not None:
        model["kappa_theta"] = kt
    s = Scene.from_dict({"name": "x", "model": model, "protocol": {"eps_max": eps_max}})
    assert Scene.from_dict(s.to_dict()) == s
    assert Scene.from_dict(json.loads(json.dumps(s.to_dict()))) == s


@hsettings(max_examples=50)
@given(x=st.floats(allow_nan=False))
def test_override_value_parses_any_float_repr(x):
    overrides = ["model.imperfection.kind=force", f"model.imperfection.magnitude={x!r}"]
    if math.isfinite(x) and 0 < abs(x) <= 16 * 0.125 ** 3:
        assert Scene.from_dict(beam(), overrides).model.imperfection.magnitude == x
    elif math.isfinite(x):  # a force must be small against the width (BeamSpec)
        with raises(f"model.imperfection.magnitude = {x!r} is out of range: allowed "):
            Scene.from_dict(beam(), overrides)
    else:  # inf and -inf are TOML floats too; they parse, then fail validation
        with raises(f"model.imperfection.magnitude = {x!r} is not a finite number"):
            Scene.from_dict(beam(), overrides)


# ---------------------------------------------------------------------------
# [protocol]
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("protocol, message", [
    ({}, "protocol.eps_max is missing: allowed 0 < eps_max < 1"),
    ({"eps_max": 0}, "protocol.eps_max = 0 is out of range: " + EPS_MAX),
    ({"eps_max": -0.1}, "protocol.eps_max = -0.1 is out of range: " + EPS_MAX),
    ({"eps_max": 1.0}, "protocol.eps_max = 1.0 is out of range: " + EPS_MAX),
    ({"eps_max": 1e300}, "protocol.eps_max = 1e+300 is out of range: " + EPS_MAX),
    ({"eps_max": math.inf}, "protocol.eps_max = inf is not a finite number: " + EPS_MAX),
    ({"eps_max": 0.1, "eps_min": 0.1},
     "protocol.eps_min = 0.1 is out of range: allowed -1 < eps_min < eps_max (0.1)"),
    ({"eps_max": 0.1, "eps_min": 0.2},
     "protocol.eps_min = 0.2 is out of range: allowed -1 < eps_min < eps_max (0.1)"),
    ({"eps_max": 0.1, "eps_min": -1},
     "protocol.eps_min = -1 is out of range: allowed -1 < eps_min < eps_max (0.1)"),
    ({"eps_max": 0.1, "eps_min": -math.inf},
     "protocol.eps_min = -inf is not a finite number: allowed -1 < eps_min < eps_max (0.1)"),
    ({"eps_max": 0.1, "direction": "sideways"},
     'protocol.direction = "sideways" is not one of the choices: allowed "up" | "down" | "cycle"'),
    ({"eps_max": 0.1, "eps": 0.2}, "protocol.eps is not a known key: allowed eps_max, eps_min, direction"),
])
def test_protocol_errors(protocol, message):
    with raises(message):
        Scene.from_dict(with_(truss(), "protocol", protocol))


@pytest.mark.parametrize("direction", ["up", "down", "cycle"])
def test_protocol_accepted(direction):
    p = Scene.from_dict(with_(truss(), "protocol", {"eps_max": 0.08, "eps_min": -0.02,
                                                    "direction": direction})).protocol
    assert p == Protocol(eps_max=0.08, eps_min=-0.02, direction=direction)


def test_protocol_validates_itself():
    with raises("Protocol.eps_min = 0.5 is out of range: allowed -1 < eps_min < eps_max (0.1)"):
        Protocol(eps_max=0.1, eps_min=0.5)


# ---------------------------------------------------------------------------
# [numerics] and Scene.settings()
# ---------------------------------------------------------------------------

def test_numerics_accepted_and_normalised():
    numerics = {"ds": 0.001, "ds_min": 1e-8, "ds_max": 0.01, "max_steps": 500, "newton_tol": 1e-12,
                "detect_folds": False, "user_params": [0.05, 1], "grow": 2, "direction": -1}
    s = Scene.from_dict(with_(truss(), "numerics", numerics))
    assert s.numerics["user_params"] == [0.05, 1.0]
    assert type(s.numerics["grow"]) is float
    cs = s.settings()
    assert cs.ds == 0.001 and cs.ds_min == 1e-8 and cs.ds_max == 0.01
    assert cs.max_steps == 500 and cs.newton_tol == 1e-12 and cs.detect_folds is False
    assert cs.user_params == (0.05, 1.0) and cs.grow == 2.0 and cs.direction == -1


def test_settings_window_from_protocol():
    s = Scene.from_dict(with_(truss(), "protocol", {"eps_max": 0.08, "eps_min": 0.01}))
    cs = s.settings()
    assert (cs.p_min, cs.p_max) == (0.01, 0.08)
    assert cs == ContinuationSettings(p_min=0.01, p_max=0.08)


def test_settings_clamps_unset_ds_into_the_step_bounds(tmp_path):
    f = tmp_path / "truss.toml"
    f.write_text(TRUSS_TOML)
    cs = load_scene(f).settings()
    assert cs.ds_max == 0.005 and cs.ds == 0.005
    cs = Scene.from_dict(with_(truss(), "numerics", {"ds_min": 0.02, "ds_max": 0.04})).settings()
    assert cs.ds == 0.02


def test_settings_extras():
    s = Scene.from_dict(with_(truss(), "numerics", {"ds_max": 0.005, "max_steps": 100}))
    cs = s.settings(max_steps=7, ds_max=0.001)
    assert cs.max_steps == 7 and cs.ds_max == 0.001 and cs.ds == 0.001
    assert cs.p_max == 0.1
    assert s.settings(p_max=0.5).p_max == 0.5
    with pytest.raises(SettingsError, match="unknown ContinuationSettings field"):
        s.settings(dss=0.1)
    with pytest.raises(SettingsError, match="max_steps"):
        s.settings(max_steps=0)


@pytest.mark.parametrize("numerics, message", [
    ({"dss": 0.1}, "numerics.dss is not a known key: allowed ds, ds_min, ds_max, max_steps, newton_tol"),
    ({"p_min": 0.0}, "numerics.p_min is not a known key (the parameter window is set by "
                     "protocol.eps_min and protocol.eps_max): allowed ds, ds_min, ds_max, max_steps"),
    ({"p_max": 0.2}, "numerics.p_max is not a known key"),
    ({"ds": -0.1}, "numerics.ds = -0.1 is invalid: allowed a finite number > 0"),
    ({"ds": 0.1}, "numerics.ds = 0.1 is invalid: allowed ds_min (1e-07) <= ds <= ds_max (0.05)"),
    ({"ds_max": math.inf}, "numerics.ds_max = inf is not a finite number: allowed a finite number"),
    ({"ds": True}, "numerics.ds = true is not a number: allowed a finite number"),
    ({"max_steps": 0}, "numerics.max_steps = 0 is invalid: allowed an integer >= 1"),
    ({"max_steps": 10.0}, "numerics.max_steps = 10.0 is not an integer: allowed an integer"),
    ({"detect_folds": 1}, "numerics.detect_folds = 1 is not a boolean: allowed true | false"),
    ({"user_params": 0.05}, "numerics.user_params = 0.05 is not an array: allowed an array of finite numbers"),
    ({"user_params": [0.05, "a"]},
     'numerics.user_params[1] = "a" is not a number: allowed a finite number'),
    ({"direction": 2}, "numerics.direction = 2 is invalid: allowed 1 or -1"),
    ({"shrink": 1.5}, "numerics.shrink = 1.5 is invalid: allowed 0 < shrink < 1"),
    ({"ds_min": 0.1, "ds_max": 0.005}, "numerics.ds_min = 0.1 is invalid: allowed ds_min (0.1) <= ds_max (0.005)"),
    ({"ds_max": 1e-8}, "numerics.ds_max = 1e-08 is invalid: allowed ds_min (1e-07) <= ds_max (1e-08)"),
])
def test_numerics_errors(numerics, message):
    with raises(message):
        Scene.from_dict(with_(truss(), "numerics", numerics))


def test_numerics_unknown_key_lists_all_allowed_but_window():
    with pytest.raises(SceneError) as info:
        Scene.from_dict(with_(truss(), "numerics", {"foo": 1}))
    allowed = str(info.value).split("allowed ", 1)[1].split(", ")
    expected = [n for n in ContinuationSettings.field_names() if n not in ("p_min", "p_max")]
    assert allowed == expected


# ---------------------------------------------------------------------------
# Overrides
# ---------------------------------------------------------------------------

def test_overrides_on_a_file(tmp_path):
    f = tmp_path / "truss.toml"
    f.write_text(TRUSS_TOML)
    s = load_scene(f, ["model.kappa_theta=0.03", "protocol.eps_max=0.08", "numerics.ds_max=0.001",
                       "model.side=left", 'name="renamed"'])
    assert s.model.kappa_theta == 0.03
    assert s.model.side == "left"
    assert s.protocol.eps_max == 0.08
    assert s.numerics == {"ds_max": 0.001}
    assert s.name == "renamed"


def test_overrides_types():
    s = Scene.from_dict(beam(), ["model.slits.0.s=0.4", "model.slits[1].z=-0.25", "model.shear=false",
                                 'model.slit_law="pivot"', "model.segments=40", "protocol.direction=cycle",
                                 " numerics.user_params = [0.05, 0.06] "])
    assert s.model.slits[0].s == 0.4
    assert s.model.slits[1].z == -0.25
    assert s.model.shear is False
    assert s.model.slit_law == "pivot"
    assert s.model.segments == 40
    assert s.protocol.direction == "cycle"
    assert s.numerics["user_params"] == [0.05, 0.06]


def test_override_creates_missing_tables():
    s = Scene.from_dict(beam(), ["numerics.ds_max=0.002", "model.imperfection.kind=offset",
                                 "model.imperfection.magnitude=1e-3"])
    assert s.numerics == {"ds_max": 0.002}
    assert s.model.imperfection == ImperfectionSpec("offset", 1e-3)


def test_override_value_is_toml():
    # an int stays an int (segments must be an integer); a quoted number stays a string
    with raises('model.ks = "1.0" is not a number'):
        Scene.from_dict(truss(), ['model.ks="1.0"'])
    assert Scene.from_dict(truss(), ["model.ks=2"]).model.ks == 2.0


def test_overrides_are_validated():
    with raises("model.slits[0].s = 1.2 is out of range: allowed 0.01 <= s < 1 (" + S_WHY + ")"):
        Scene.from_dict(beam(), ["model.slits.0.s=1.2"])
    with raises("model.kapa_theta is not a known key"):
        Scene.from_dict(truss(), ["model.kapa_theta=0.1"])


def test_overrides_accept_a_single_string():
    assert Scene.from_dict(truss(), "model.ks=3").model.ks == 3.0


@pytest.mark.parametrize("override, message", [
    ("model.ks", 'override "model.ks" is malformed: allowed "key=value"'),
    ("model.ks=", 'override "model.ks=" has no value'),
    ("=0.1", 'override "=0.1" has a malformed key ""'),
    ("model..ks=0.1", 'override "model..ks=0.1" has a malformed key "model..ks"'),
    ("model.slits.5.s=0.4",
     'override "model.slits.5.s=0.4": index 5 is out of range for model.slits (2 entries): allowed 0 .. 1'),
    ("model.slits.x.s=0.4",
     'override "model.slits.x.s=0.4": model.slits is an array and "x" is not an index: allowed 0 .. 1'),
    ("model.t.x=0.4", 'override "model.t.x=0.4": model.t = 0.125 is not a table or an array, so it has '
                      'no key "x"'),
    ("model.slits.0.s.deep=1", 'override "model.slits.0.s.deep=1": model.slits[0].s = 0.5 is not a table'),
])
def test_malformed_overrides(override, message):
    with raises(message):
        Scene.from_dict(beam(), [override])


def test_malformed_override_in_load_scene_names_file_and_override(tmp_path):
    f = tmp_path / "truss.toml"
    f.write_text(TRUSS_TOML)
    with raises(f'{f}: override "model.ks.x=1": model.ks = 1.0 is not a table'):
        load_scene(f, ["model.ks.x=1"])


def test_override_empty_array_index():
    with raises("index 0 is out of range for model.slits (0 entries): allowed none (the array is empty)"):
        Scene.from_dict(with_(beam(), "model.slits", []), ["model.slits.0.s=0.5"])


# ---------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------

def test_missing_file(tmp_path):
    f = tmp_path / "nope.toml"
    with raises(f"{f}: scene file not found"):
        load_scene(f)


def test_toml_syntax_error_names_file_and_tomllib_message(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text('name = "x"\n[model\nkind = "truss"\n')
    with pytest.raises(SceneError, match=re.escape(f"{f}: invalid TOML: ") + r".*line 2"):
        load_scene(f)


def test_directory_is_not_a_scene(tmp_path):
    with raises(f"{tmp_path}: cannot read the scene file"):
        load_scene(tmp_path)


def test_validation_error_from_file_names_file_and_key(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(TRUSS_TOML.replace("lH = 0.125", "lH = 1.5"))
    with raises(f"{f}: model.lH = 1.5 is out of range: allowed 0 < lH < 1"):
        load_scene(f)


def test_beam_scene_file(tmp_path):
    f = tmp_path / "beam.toml"
    f.write_text("""\
name = "dual"
[model]
kind = "beam"
t = 0.125
segments = 40
slit_law = "pivot"
[[model.slits]]
side = "right"
z = 0.0
s = 0.75
[[model.slits]]
side = "left"
z = 0.45
s = 0.75
[model.imperfection]
kind = "indenter"
magnitude = 0.001
x_in = 0.01
[protocol]
eps_max = 0.1
direction = "cycle"
""")
    s = load_scene(f)
    assert s.model == BeamSpec(t=0.125, segments=40, shear=True, slit_law="pivot",
                               slits=(SlitSpec("right", 0.0, 0.75), SlitSpec("left", 0.45, 0.75)),
                               imperfection=ImperfectionSpec("indenter", 0.001, 0.01))
    assert s.protocol.direction == "cycle"


# ---------------------------------------------------------------------------
# Round trip and the dataclasses
# ---------------------------------------------------------------------------

def test_round_trip_json():
    data = with_(beam(), "model.imperfection", {"kind": "indenter", "magnitude": 0.01, "x_in": 0.01})
    data["numerics"] = {"ds_max": 0.01, "user_params": [0.05], "detect_events": False}
    data["description"] = "two slits"
    s = Scene.from_dict(data)
    d = s.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert Scene.from_dict(d) == s
    assert Scene.from_dict(json.loads(json.dumps(d))) == s
    assert d["model"]["shear"] is True and d["model"]["imperfection"]["x_in"] == 0.01


def test_to_dict_is_complete_and_a_copy():
    s = Scene.from_dict(with_(truss(), "numerics", {"user_params": [0.05]}))
    d = s.to_dict()
    assert d == {"name": "t", "description": "",
                 "model": {"kind": "truss", "ks": 1.0, "lH": 0.125, "kappa_alpha": 0.048,
                           "kappa_theta": s.model.kappa_theta, "side": "right"},
                 "protocol": {"eps_max": 0.1, "eps_min": 0.0, "direction": "up", "analysis": "full",
                              "branches": "both"},
                 "numerics": {"user_params": [0.05]}}
    d["numerics"]["user_params"].append(1.0)
    assert s.numerics == {"user_params": [0.05]}


def test_scenes_are_frozen_and_hashable():
    s = Scene.from_dict(beam())
    with pytest.raises(AttributeError):
        s.name = "other"
    with pytest.raises(AttributeError):
        s.model.t = 0.2
    assert hash(s) == hash(Scene.from_dict(beam()))


def test_scene_constructed_directly_is_validated():
    s = Scene("x", "", TrussSpec(), Protocol(eps_max=0.1), {"ds_max": 0.005})
    assert s == Scene.from_dict({"name": "x", "model": {"kind": "truss", "kappa_theta": 3 * 0.048},
                                 "protocol": {"eps_max": 0.1}, "numerics": {"ds_max": 0.005}})
    with raises("numerics.p_max is not a known key"):
        Scene("x", "", TrussSpec(), Protocol(eps_max=0.1), {"p_max": 1.0})
    with raises('name = "" is empty'):
        Scene("", "", TrussSpec(), Protocol(eps_max=0.1))
    with raises("model = 3 is not a model spec"):
        Scene("x", "", 3, Protocol(eps_max=0.1))


def test_docs_examples_load():
    """Every TOML example in docs/scenes.md is a valid scene (examples cannot rot)."""
    import tomllib

    doc = (MODELS.parent / "docs" / "scenes.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", doc, re.S)
    assert len(blocks) >= 2
    catalogue = [tomllib.loads(p.read_text()) for p in sorted(MODELS.glob("fig*.toml"))]
    for block in blocks:
        data = tomllib.loads(block)
        if set(data) == {"expect"}:
            # a fragment of [[expect]] claims: each one is a claim of a catalogue scene, verbatim
            for claim in data["expect"]:
                assert any(claim in d.get("expect", []) for d in catalogue), claim["claim"]
            continue
        assert Scene.from_dict(data).name


def test_beam_strips_key():
    s = Scene.from_dict(with_(beam(), "model.strips", 4))
    assert s.model.strips == 4 and Scene.from_dict(s.to_dict()) == s
    assert len(s.build_model().unilateral) == 2 * 4  # two slits of 4 strips
    with raises("model.strips = 0 is out of range"):
        Scene.from_dict(with_(beam(), "model.strips", 0))


def test_a_right_and_a_left_cut_at_one_height_must_not_sever_the_beam():
    data = with_(beam(), "model.slits.1.z", 0.0)  # right s = 0.5 at z = 0, now also a left cut there
    with raises("model.slits[1].s = 0.5 is out of range: allowed s < 0.5 (the left cut at z = 0.0 meets "
                "model.slits[0], a right cut of depth 0.5 at the same height: together they would sever the beam)"):
        Scene.from_dict(with_(data, "model.slits.1.s", 0.5))
    ok = Scene.from_dict(with_(data, "model.slits.1.s", 0.49))
    assert [(sl.side, sl.z, sl.s) for sl in ok.model.slits] == [("right", 0.0, 0.5), ("left", 0.0, 0.49)]
