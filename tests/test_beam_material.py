"""The rod's neo-Hookean section (``material = "neo-hookean"``) against independent references.

- the closed form of :func:`slitcont.beam.buckling_strain` is the root of its condition, reduces to
  Hooke's root for ``material = "hookean"`` and tends to Euler as ``t -> 0``;
- the discrete rod's onset (the engine's branch point) converges to it at second order;
- the buckled rod converges at second order to ``solve_bvp`` on the same continuous rod, whose
  constitutive law is written out in tests/reference_elastica.py;
- the closed slit is exactly the intact hinge, and a left slit is the mirror image of a right one,
  with this material too (tests/test_beam_model.py runs both with Hooke's law).
"""

import math

import numpy as np
import pytest

import reference_elastica as ref
from test_beam_support import problem_of, rate
from slitcont import ContinuationSettings
from slitcont.beam import Slit, axial_energy, beam_model, bending_factor, buckling_strain
from slitcont.continuation import continuation
from slitcont.scene import SceneError, Scene
from slitcont.switching import switch_branch

T = 0.125
NH = "neo-hookean"


def test_section_law_expands_to_hookes_law():
    e = np.array([-1e-4, 1e-4])
    # second order: e^2/2 and 1, first corrections from the cubic terms
    assert np.allclose(axial_energy(e, NH), e ** 2 / 2 - e ** 3 / 3, rtol=0, atol=1e-15)
    lam = 1 + e
    assert np.allclose(bending_factor(lam, NH), 1 - 3 * e, rtol=0, atol=1e-6)
    # compressive force (1/lam^2 - lam)/3 = -dW/de: 5 % above Hooke's at 5 % compression
    d = 1e-6
    f = -(axial_energy(-0.05 + d, NH) - axial_energy(-0.05 - d, NH)) / (2 * d)
    assert f == pytest.approx((1 / 0.95 ** 2 - 0.95) / 3, rel=1e-9)
    assert 1.04 < f / 0.05 < 1.06
    assert axial_energy(0.1) == pytest.approx(0.005) and bending_factor(0.9) == 1


def test_closed_form_is_the_root_and_tends_to_euler():
    inv_ga = 2 * (1 + 0.49) / (5 / 6)
    for t in (0.03, 0.125, 0.15):
        eb = buckling_strain(t, material=NH)
        lam = 1 - eb
        P = (1 / lam ** 2 - lam) / 3
        euler = math.pi ** 2 * t ** 2 / 3
        assert abs(euler * bending_factor(lam, NH) - P * lam - P * P * inv_ga) < 1e-15
    # Hooke's law: the quadratic's root, unchanged
    e = buckling_strain(T, material="hookean")
    assert abs(e * (1 - e) + inv_ga * e * e - math.pi ** 2 * T ** 2 / 3) < 1e-15
    # the correction to Euler is O(t^2) relative: halving t quarters it
    rel = [buckling_strain(t, material=NH) / (math.pi ** 2 * t ** 2 / 3) - 1 for t in (0.02, 0.01)]
    assert rel[0] < rel[1] < 0
    assert rel[0] / rel[1] == pytest.approx(4, rel=0.01)
    # neither shear nor the material: Euler
    assert buckling_strain(T, extensible=False, material=NH) == math.pi ** 2 * T ** 2 / 3
    with pytest.raises(ValueError, match="material = 'rubber' is invalid: allowed 'hookean', 'neo-hookean'"):
        buckling_strain(T, material="rubber")


def _buckled(N, user=(0.06,), slits=()):
    model = beam_model(t=T, segments=N, material=NH, slits=slits)
    pr = problem_of(model)
    st = ContinuationSettings(p_min=0.0, p_max=max(user), ds=0.002, ds_max=0.005, user_params=user)
    trivial = continuation(pr, np.zeros(pr.n), 0.0, st, stop=lambda s: s.kind == "branch_point")
    bp = trivial.select("branch_point")[0]
    br = switch_branch(trivial, bp, st)
    pts = {round(s.param, 9): s.outputs for s in br.special_points
           if s.kind in ("user", "endpoint") and s.outputs["x_m"] > 0}
    return bp.param, pts


@pytest.fixture(scope="module")
def buckled():
    return {N: _buckled(N, user=(0.06, 0.07)) for N in (40, 80, 160)}


def test_onset_converges_to_the_closed_form(buckled):
    cont = buckling_strain(T, material=NH)
    Ns = sorted(buckled)
    errs = [buckled[N][0] - cont for N in Ns]
    assert all(e < 0 for e in errs)
    assert abs(rate(Ns, errs) - 2.0) < 0.1, errs
    assert abs(errs[-1]) < 1e-5


def test_buckled_rod_matches_solve_bvp(buckled):
    refs = {e: ref.rod_bvp(e, T, True, material=NH) for e in (0.06, 0.07)}
    got = buckled[160][1]
    for e, r in refs.items():
        assert abs(got[e]["x_m"] - r["x_m"]) < 1e-4
        assert abs(got[e]["axial_force"] - r["P"]) < 1e-5
    errs = [buckled[N][1][0.07]["x_m"] - refs[0.07]["x_m"] for N in (40, 80, 160)]
    assert abs(rate((40, 80, 160), errs) - 2.0) < 0.2, errs
    # the BVP's own law is not Hooke's: the Hookean rod carries a 13 % smaller force
    hooke = ref.rod_bvp(0.07, T, True)
    assert 0.11 < refs[0.07]["P"] / hooke["P"] - 1 < 0.15, (refs[0.07]["P"], hooke["P"])


def test_post_buckling_rise_is_slower_than_the_elastica(buckled):
    """(eps - eps_b) / x_m^2: the inextensible elastica's pi^2/4 = 2.467 for Hooke's law (2.50 with
    extension and shear at t = 0.125); the neo-Hookean section's centre line stretches when it
    bends at a given force (bending_factor falls with the stretch), so the end shortens less."""
    eb, pts = buckled[160]
    c = (0.06 - eb) / pts[0.06]["x_m"] ** 2
    assert 2.0 < c < 2.15, c


def test_closed_slit_is_exactly_the_intact_hinge():
    a = _buckled(40, user=(0.052, 0.056))
    b = _buckled(40, user=(0.052, 0.056), slits=[Slit("right", 0.0, 0.6)])
    assert abs(a[0] - b[0]) < 1e-10
    for e in (0.052, 0.056):
        assert abs(a[1][e]["x_m"] - b[1][e]["x_m"]) < 1e-10
        assert abs(a[1][e]["axial_force"] - b[1][e]["axial_force"]) < 1e-10


def test_left_slit_is_the_mirror_image_of_a_right_slit():
    r = beam_model(t=T, segments=40, slits=[Slit("right", 0.1, 0.7)], material=NH)
    left = beam_model(t=T, segments=40, slits=[Slit("left", 0.1, 0.7)], material=NH)
    pr, pl = problem_of(r), problem_of(left)
    q = 0.02 * np.random.default_rng(1).standard_normal(pr.n)
    for i in r.slit_coordinates(0):
        q[i] = abs(q[i])
    mirror = np.array([-v if n.startswith(("u_", "phi_", "psi_")) else v
                       for v, n in zip(q, pr.coord_names)])
    assert abs(pr.energy(q, 0.05) - pl.energy(mirror, 0.05)) < 1e-14
    # and the material changes the energy (the test can fail)
    hooke = problem_of(beam_model(t=T, segments=40, slits=[Slit("right", 0.1, 0.7)]))
    assert abs(hooke.energy(q, 0.05) - pr.energy(q, 0.05)) > 1e-6


def test_scene_key_is_validated_and_reaches_the_model():
    base = {"name": "m", "model": {"kind": "beam", "t": 0.125, "segments": 20,
                                   "slits": [{"side": "right", "z": 0.0, "s": 0.6}]},
            "protocol": {"eps_max": 0.07}}
    with pytest.raises(SceneError, match=r"model\.material = \"rubber\" is not one of the choices"):
        Scene.from_dict(base, ["model.material=rubber"])
    sc = Scene.from_dict(base, ["model.material=neo-hookean"])
    assert sc.model.material == NH and sc.build_model().layout.material == NH
    assert sc.model.buckling_strain() == buckling_strain(0.125, material=NH)
    assert Scene.from_dict(base).model.material == "hookean"
    # a different energy: a different compiled structure
    assert sc.build_model().structure_key != Scene.from_dict(base).build_model().structure_key


def _snap_strains(N):
    from pathlib import Path

    from slitcont.pipeline import build
    from slitcont.quasistatic import protocol_analysis
    from slitcont.scene import load_scene

    scene = load_scene(Path(__file__).resolve().parents[1] / "models" / "beam_s06.toml",
                       [f"model.material={NH}", f"model.segments={N}"])
    _, P = build(scene)
    st = scene.settings()
    res = protocol_analysis(P, (st.p_min, st.p_max), st, branches="right")
    assert not res.failures
    snaps = [x for x in res.switches[0] if not x["continuous"]]
    up = [x["eps"] for x in snaps if x["drive"] == "up"]
    down = [x["eps"] for x in snaps if x["drive"] == "down"]
    return up[0], down[0]


def test_open_slit_converges_at_second_order():
    """The snap open (eps_o) and the fold of the open branch (eps_c) converge at second order in N.

    The strips' stiffness factor follows the stretch of one width of beam around the slit. When it
    followed the two adjacent segments, the open slit's crack energy pulled them towards tension
    with a force concentrated on 2/N of the beam, and eps_c diverged: 0.0509312, 0.0508322,
    0.0505529 at N = 40, 80, 160 (differences growing 2.8 x per halving).
    """
    (o40, c40), (o80, c80), (o160, c160) = (_snap_strains(N) for N in (40, 80, 160))
    for a, b, c in ((o40, o80, o160), (c40, c80, c160)):
        assert math.log2((a - b) / (b - c)) > 1.5
    assert c80 == pytest.approx(0.0510781, abs=2e-7)
    assert o80 == pytest.approx(0.0567588, abs=2e-7)
    # the window is about one width, whatever N
    from slitcont.beam import crack_window
    assert [crack_window(T, N) for N in (40, 80, 160, 320)] == [3, 5, 10, 20]


def test_slit_by_the_clamp_reports_the_clamps_reaction():
    """A slit whose window reaches the top segment (z = 0.45, N = 40): its crack energy follows that segment's
    stretch, so it is part of the top clamp's reaction; on an open state the reported axial force is the energy's
    derivative in eps at equilibrium (the reaction by virtual work)."""
    from slitcont.pipeline import bifurcation_graph

    scene = Scene.from_dict({"name": "clamp-slit", "model": {
        "kind": "beam", "t": T, "segments": 40, "material": NH, "slits": [{"side": "right", "z": 0.45, "s": 0.6}],
        "imperfection": {"kind": "force", "magnitude": -1e-5}},
        "protocol": {"eps_min": 0.001, "eps_max": 0.1},
        "numerics": {"ds": 0.002, "ds_max": 0.005, "trace_inadmissible": False}})
    model = scene.build_model()
    assert model.layout.crack_window == 3 and model.layout.slit_nodes == (38,)
    graph = bifurcation_graph(scene, deflation=False)
    opened = [(b.eps[i], b.state[i], b.outputs["axial_force"][i]) for b in graph.branches if b.open_slits
              for i in range(len(b.eps)) if b.admissible[i] and max(b.theta[i]) > 1e-3]
    assert opened, "the slit by the clamp never opened in the window"
    P = problem_of(model)
    for eps, q, force in opened[:: max(1, len(opened) // 4)]:
        q = np.asarray(q)
        h = 1e-6
        dE = (P.energy(q, eps + h) - P.energy(q, eps - h)) / (2 * h)
        assert force == pytest.approx(dE, rel=1e-6, abs=1e-9)
