"""Inputs that used to get through validation: every scene field has a physical range, stated
once (slitcont.scene, docs/scenes.md); a start the straight state cannot take is refused with
the fix; a valid but coarse scene is warned about, with a measured error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from slitcont import scene as sc
from slitcont.scene import BeamSpec, Scene, SceneError, TrussSpec, load_scene

ROOT = Path(__file__).resolve().parent.parent
KAPPA_WHY = sc.TRUSS_KAPPA_WHY  # the text is pinned in tests/test_scene.py


def truss(**model) -> dict:
    return {"name": "t", "model": {"kind": "truss", **model}, "protocol": {"eps_max": 0.1}}


def beam(**model) -> dict:
    return {"name": "b", "model": {"kind": "beam", **model},
            "protocol": {"eps_max": 0.1, "eps_min": 0.001}}


def message(data, overrides=()) -> str:
    with pytest.raises(SceneError) as info:
        Scene.from_dict(data, overrides)
    return str(info.value)


# ----------------------------------------------------------------------------- the strain window
@pytest.mark.parametrize("protocol, expected", [
    ({"eps_max": 1e300},
     "protocol.eps_max = 1e+300 is out of range: allowed 0 < eps_max < 1 (at eps = 1 the clamps meet)"),
    ({"eps_max": 1.0},
     "protocol.eps_max = 1.0 is out of range: allowed 0 < eps_max < 1 (at eps = 1 the clamps meet)"),
    ({"eps_max": 0.1, "eps_min": -1.5},
     "protocol.eps_min = -1.5 is out of range: allowed -1 < eps_min < eps_max (0.1)"),
    ({"eps_max": 0.1, "eps_min": -1e300},
     "protocol.eps_min = -1e+300 is out of range: allowed -1 < eps_min < eps_max (0.1)"),
])
def test_the_strain_window_is_bounded(protocol, expected):
    assert message({**truss(), "protocol": protocol}) == expected


def test_the_strain_window_near_its_bounds_is_accepted():
    s = Scene.from_dict({**truss(), "protocol": {"eps_max": 0.999, "eps_min": -0.999}})
    assert (s.protocol.eps_min, s.protocol.eps_max) == (-0.999, 0.999)


# ----------------------------------------------------------------------------- the truss's stiffnesses
@pytest.mark.parametrize("key, value, expected", [
    ("kappa_theta", 1e300, "model.kappa_theta = 1e+300 is out of range: allowed 0 <= kappa_theta <= "
                           f"1e+08 ks = 1e+08 ({KAPPA_WHY})"),
    ("kappa_theta", 1.5e8, "model.kappa_theta = 150000000.0 is out of range: allowed 0 <= kappa_theta <= "
                           f"1e+08 ks = 1e+08 ({KAPPA_WHY})"),
    ("kappa_alpha", 2e8, "model.kappa_alpha = 200000000.0 is out of range: allowed 0 <= kappa_alpha <= "
                         f"1e+08 ks = 1e+08 ({KAPPA_WHY})"),
    ("ks", 1e-9, "model.ks = 1e-09 is out of range: allowed 0.001 <= ks <= 1000 (the solver's "
                 "tolerances are absolute, in units where ks = 1; only kappa/ks matters, so rescale)"),
    ("ks", 1e4, "model.ks = 10000.0 is out of range: allowed 0.001 <= ks <= 1000 (the solver's "
                "tolerances are absolute, in units where ks = 1; only kappa/ks matters, so rescale)"),
])
def test_truss_stiffnesses_are_bounded(key, value, expected):
    assert message(truss(**{key: value})) == expected


def test_the_kappa_bound_scales_with_ks():
    assert Scene.from_dict(truss(ks=2.0, kappa_theta=2e8)).model.kappa_theta == 2e8
    assert message(truss(ks=2.0, kappa_theta=2.5e8)).startswith(
        "model.kappa_theta = 250000000.0 is out of range: allowed 0 <= kappa_theta <= 1e+08 ks = 2e+08 (")
    # the nearly rigid hinge of the issue is a valid scene (the closed truss's limit)
    assert Scene.from_dict(truss(), ["model.kappa_theta=1e8"]).model.kappa_theta == 1e8


def test_the_default_kappa_theta_respects_the_bound():
    assert message(truss(kappa_alpha=5e7)) == (
        "model.kappa_theta = 150000000.0 (the default, 3 kappa_alpha) is out of range: allowed "
        f"0 <= kappa_theta <= 1e+08 ks = 1e+08 ({KAPPA_WHY}); set kappa_theta")
    assert Scene.from_dict(truss(kappa_alpha=5e7, kappa_theta=1.0)).model.kappa_theta == 1.0


# ----------------------------------------------------------------------------- the beam
SEG = ("allowed an integer 4 <= segments <= 1000 (eps_b is converged to 3e-6 at 1000; finer costs "
       "minutes and buys nothing)")
STRIPS = ("allowed an integer 1 <= strips <= 64 (eps_o is converged to 0.02 % at 32 strips; each strip "
          "costs located events)")


@pytest.mark.parametrize("key, value, expected", [
    ("segments", 2000, f"model.segments = 2000 is out of range: {SEG}"),
    ("segments", 1001, f"model.segments = 1001 is out of range: {SEG}"),
    ("segments", 3, f"model.segments = 3 is out of range: {SEG}"),
    ("strips", 65, f"model.strips = 65 is out of range: {STRIPS}"),
    ("strips", 0, f"model.strips = 0 is out of range: {STRIPS}"),
])
def test_beam_resolution_is_bounded(key, value, expected):
    assert message(beam(**{key: value})) == expected


@pytest.mark.parametrize("key, value", [("segments", 4), ("segments", 1000), ("strips", 1), ("strips", 64)])
def test_beam_resolution_bounds_are_inclusive(key, value):
    assert getattr(Scene.from_dict(beam(**{key: value})).model, key) == value


@pytest.mark.parametrize("imp, expected", [
    ({"kind": "force", "magnitude": 0.1},
     "model.imperfection.magnitude = 0.1 is out of range: allowed 0 < |magnitude| <= 16 t^3 = 0.03125 "
     "(the force deflects the unloaded beam by F L^3/(192 EI) = F/(16 t^2), at most t)"),
    ({"kind": "force", "magnitude": -0.04},
     "model.imperfection.magnitude = -0.04 is out of range: allowed 0 < |magnitude| <= 16 t^3 = 0.03125 "
     "(the force deflects the unloaded beam by F L^3/(192 EI) = F/(16 t^2), at most t)"),
    ({"kind": "offset", "magnitude": 0.2},
     "model.imperfection.magnitude = 0.2 is out of range: allowed 0 < |magnitude| <= t = 0.125 "
     "(an imperfection is small against the width)"),
    ({"kind": "force", "magnitude": 0},
     "model.imperfection.magnitude = 0 is out of range: allowed magnitude != 0 (its sign selects the "
     "buckling direction; for no imperfection leave the imperfection table out)"),
    ({"kind": "indenter", "magnitude": 1.0},
     "model.imperfection.x_in is missing: allowed x_in > 0 with magnitude > 0 (the indenter must "
     "pre-deflect the beam towards the side of magnitude's sign)"),
    ({"kind": "indenter", "magnitude": 1.0, "x_in": 0.0},
     "model.imperfection.x_in = 0.0 is out of range: allowed x_in > 0 with magnitude > 0 (the indenter "
     "must pre-deflect the beam towards the side of magnitude's sign)"),
    ({"kind": "indenter", "magnitude": -1.0, "x_in": 0.01},
     "model.imperfection.x_in = 0.01 is out of range: allowed x_in < 0 with magnitude < 0 (the indenter "
     "must pre-deflect the beam towards the side of magnitude's sign)"),
    ({"kind": "indenter", "magnitude": 1.0, "x_in": 0.2},
     "model.imperfection.x_in = 0.2 is out of range: allowed 0 < |x_in| <= t = 0.125 (the indenter "
     "pre-deflects the beam by at most its width)"),
])
def test_imperfections_are_small_against_the_width(imp, expected):
    assert message(beam(imperfection=imp)) == expected


def test_the_imperfection_bounds_follow_t():
    t = 0.05
    limit = 16 * t ** 3  # 0.002
    ok = Scene.from_dict(beam(t=t, imperfection={"kind": "force", "magnitude": limit}))
    assert ok.model.imperfection.magnitude == limit
    assert message(beam(t=t, imperfection={"kind": "force", "magnitude": 0.0021})).startswith(
        "model.imperfection.magnitude = 0.0021 is out of range: allowed 0 < |magnitude| <= 16 t^3 = 0.002 (")
    tiny = Scene.from_dict(beam(imperfection={"kind": "force", "magnitude": 1e-9}))  # the extremes suite's
    assert tiny.model.imperfection.magnitude == 1e-9


def test_the_model_accepts_every_indenter_the_scene_accepts():
    s = Scene.from_dict(beam(segments=8, imperfection={"kind": "indenter", "magnitude": -1.0, "x_in": -0.01}))
    model = s.build_model()
    assert "gamma_in" in [str(u) for u in model.unilateral]


# ----------------------------------------------------------------------------- the straight start
def test_a_thin_beam_cannot_start_above_its_buckling_strain():
    """The issue's t = 0.01 with the catalogue's eps_min = 0.001: said so, with the fix."""
    assert message(beam(t=0.01)) == (
        "protocol.eps_min = 0.001 is out of range: allowed eps_min <= 0.000165 (half the buckling strain "
        "0.000329 of the straight beam with t = 0.01: the continuation starts from the straight state, "
        "which is unstable beyond it); use protocol.eps_min = 0.0001")
    fixed = Scene.from_dict(beam(t=0.01), ["protocol.eps_min=0.0001"])
    assert fixed.protocol.eps_min == 1e-4


def test_the_start_check_names_the_file_and_the_cli_override(tmp_path):
    with pytest.raises(SceneError) as info:
        load_scene(ROOT / "models" / "beam_unslit.toml", ["model.t=0.01"])
    assert str(info.value).startswith(f"{ROOT / 'models' / 'beam_unslit.toml'}: protocol.eps_min = 0.001 "
                                      "is out of range: allowed eps_min <= 0.000164")  # shear = true in the file


@pytest.mark.parametrize("t", [0.005, 0.01, 0.02, 0.03, 0.125, 0.3])
def test_the_suggested_eps_min_is_accepted(t):
    eps_b = BeamSpec(t=t).buckling_strain()
    too_high = 0.6 * eps_b
    text = message({**beam(t=t), "protocol": {"eps_max": 0.5, "eps_min": too_high}})
    suggested = float(text.rsplit("use protocol.eps_min = ", 1)[1])
    assert 0 < suggested <= 0.5 * eps_b and suggested > 0.05 * eps_b
    Scene.from_dict({**beam(t=t), "protocol": {"eps_max": 0.5, "eps_min": suggested}})


def test_the_truss_start():
    assert message({**truss(), "protocol": {"eps_max": 0.1, "eps_min": 0.03}}) == (
        "protocol.eps_min = 0.03 is out of range: allowed eps_min <= 0.0253 (half the buckling strain "
        "0.0506 of the straight truss with kappa_alpha/ks = 0.048: the continuation starts from the "
        "straight state, which is unstable beyond it); use protocol.eps_min = 0.02")
    # no buckling (kappa_alpha >= ks/4): no limit; free side hinges (eps_b = 0, the rest state is a
    # branch point): refused with the reason (tests/test_limits.py has the message)
    assert Scene.from_dict({**truss(kappa_alpha=0.3), "protocol": {"eps_max": 0.5, "eps_min": 0.4}})
    assert message(truss(kappa_alpha=0.0)).startswith(
        "model.kappa_alpha = 0.0 is out of range for a protocol: allowed kappa_alpha > 0")


def test_buckling_strains():
    assert TrussSpec().buckling_strain() == pytest.approx(0.0505558989, abs=1e-10)
    assert TrussSpec(kappa_alpha=0.25).buckling_strain() is None
    from slitcont.beam import buckling_strain

    assert BeamSpec().buckling_strain() == buckling_strain(0.125, shear=True)
    assert BeamSpec(t=0.03).buckling_strain() == buckling_strain(0.03, shear=False)


def test_direct_construction_checks_the_start_too():
    with pytest.raises(SceneError, match=r"^protocol\.eps_min = 0\.001 is out of range"):
        Scene(name="x", description="", model=BeamSpec(t=0.01), protocol=sc.Protocol(eps_max=0.1, eps_min=0.001))


# ----------------------------------------------------------------------------- warnings
def test_a_coarse_beam_is_warned_about():
    s = Scene.from_dict(beam(segments=4))
    assert s.warnings() == (
        "model.segments = 4 is coarse: eps_b comes out about 17 % low (the error falls as 2.8/N^2: "
        "0.7 % at N = 20, 0.05 % at 80); use segments >= 20",)
    assert Scene.from_dict(beam(segments=10)).warnings()[0].startswith(
        "model.segments = 10 is coarse: eps_b comes out about 2.8 % low")
    assert Scene.from_dict(beam(segments=20)).warnings() == ()
    assert Scene.from_dict(beam(segments=399)).warnings() == ()
    (slow,) = Scene.from_dict(beam(segments=400)).warnings()
    assert slow.startswith("model.segments = 400 is fine but slow to set up: building and compiling the model "
                           "takes about 7 s of one core")


def test_the_warned_error_is_the_measured_one():
    """The discrete buckling strain (the straight state's Hessian turns singular) against the
    continuum root: the warning's 2.78/N^2 is within 10 % of it at N = 4, 6, 10, 16."""
    from scipy.optimize import brentq

    from slitcont.beam import beam_model, buckling_strain

    ref = buckling_strain(0.125)
    for n in (4, 6, 10, 16):
        prob = beam_model(t=0.125, segments=n).problem()
        q = np.zeros(prob.n)
        eps_b = brentq(lambda e: np.linalg.eigvalsh(prob.hessian(q, e).toarray())[0], 1e-4, 2 * ref,
                       xtol=1e-14)
        measured = 100 * (1 - eps_b / ref)
        assert abs(measured - 100 * 2.78 / n ** 2) < 0.1 * measured, (n, measured)


def test_coarse_strips_and_an_empty_window_are_warned_about():
    slit = [{"side": "right", "z": 0.0, "s": 0.6}]
    assert Scene.from_dict(beam(strips=2, slits=slit)).warnings() == (
        "model.strips = 2 is coarse: with 2 strips the fibre law's eps_o is 4-5 % high (1-2 % with 4, "
        "0.3-0.7 % with the default 8; docs/beam.md); use strips >= 4",)
    assert Scene.from_dict(beam(strips=2, slits=slit, slit_law="pivot")).warnings() == ()
    assert Scene.from_dict(beam(strips=2)).warnings() == ()  # no slit, no strips
    low = Scene.from_dict({**beam(), "protocol": {"eps_max": 0.03, "eps_min": 0.001}})
    assert low.warnings() == ("protocol.eps_max = 0.03 is below the buckling strain of the straight beam "
                              "(0.046): the window holds only the straight state",)


@pytest.mark.parametrize("path", sorted((ROOT / "models").glob("*.toml")), ids=lambda p: p.name)
def test_the_catalogue_is_valid_and_not_warned_about(path):
    assert load_scene(path).warnings() == ()


# ----------------------------------------------------------------------------- stated once
def test_the_docs_state_the_ranges_of_the_code():
    doc = (ROOT / "docs" / "scenes.md").read_text()
    lo, hi = sc.TRUSS_KS
    assert f"`{lo:g} <= ks <= {hi:g}`" in doc
    assert f"`0 <= kappa_theta <= {sc.TRUSS_KAPPA_RATIO:.0e} ks`".replace("e+0", "e") in doc
    assert f"`{sc.SEGMENTS[0]} <= segments <= {sc.SEGMENTS[1]}`; a warning below {sc.SEGMENTS_ADVISED}" in doc
    assert f"`{sc.STRIPS[0]} <= strips <= {sc.STRIPS[1]}`" in doc
    assert f"a warning below {sc.STRIPS_ADVISED} for a fibre-law beam" in doc
    assert f"`0 < eps_max < {sc.STRAIN[1]:g}`" in doc and f"`{sc.STRAIN[0]:g} < eps_min < eps_max`" in doc
    assert "`eps_min <= eps_b / 2` (`START_FRACTION`)" in doc and sc.START_FRACTION == 0.5
    assert math.isclose(sc.TRUSS_KAPPA_RATIO, 1e8)


def test_max_branches_is_a_numerics_key_with_a_range():
    """The explorer's limit is reachable from a scene (the failure it raises names it)."""
    import numpy as np

    from slitcont.explore import explore
    from slitcont.scene import SceneError, load_scene
    from slitcont.settings import SettingsError

    sc = load_scene("models/truss_snapping.toml", overrides=["numerics.max_branches=2"])
    st = sc.settings()
    assert st.max_branches == 2
    with pytest.raises(SceneError, match=r"numerics\.max_branches = 0 is invalid: allowed an integer >= 1"):
        load_scene("models/truss_snapping.toml", overrides=["numerics.max_branches=0"])
    with pytest.raises(SceneError, match=r"numerics\.max_branches.*not an integer"):
        load_scene("models/truss_snapping.toml", overrides=["numerics.max_branches=2.5"])
    with pytest.raises(SettingsError, match="max_branches"):
        st.replace(max_branches=True)
    problem = sc.build_model().problem()
    ex = explore(problem, np.zeros(problem.n), st.p_min, st)
    (msg,) = [f for f in ex.failures if "max_branches" in f]
    assert msg.startswith("max_branches = 2 reached") and "--set numerics.max_branches=8" in msg \
        and "--analysis protocol" in msg
    assert len(ex.branches) == 2
    with pytest.raises(ValueError, match="max_branches = 0 is invalid"):
        explore(problem, np.zeros(problem.n), st.p_min, st, max_branches=0)
