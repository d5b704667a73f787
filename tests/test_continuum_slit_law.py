"""The continuum slit law (``slit_law = "continuum"``): the fibre law's strips with the open cut's stiffness
computed by the continuum tier's finite-strain cells.

- :func:`slitcont.beam.cut_moment`, the rod's moment at an open cut, against its closed forms (one strip,
  no force, the scaling in ``(K, P)``);
- :data:`slitcont.beam.CONTINUUM_SLIT_TABLE` and its interpolation, the depths, forces and widths it is valid
  for, the ligament form of the strips' stiffening, and one of its entries recomputed from a cell;
- the beam: its strips are the fibre law's times the factors at its buckling force (with Hooke's section the
  compiled problem is the fibre law's); the closed slit is exactly the intact hinge; a left slit is the mirror
  image of a right one; the snap strains converge at second order in N.
"""

import math

import numpy as np
import pytest

from test_beam_support import problem_of
from slitcont.beam import (CONTINUUM_FORCES, CONTINUUM_SLIT_TABLE, Slit, beam_model, beam_params, continuum_slit_beta,
                           continuum_strip_factors, continuum_widths, cut_moment, ligament_weights,
                           slit_reference_force, strip_law)
from slitcont.scene import Scene, SceneError

T = 0.125
NH = "neo-hookean"


# ----------------------------------------------------------------------------- the rod's open cut
def test_cut_moment_of_one_strip_is_the_pivots_closed_form():
    for th, P, e, K in ((0.8, 0.03, 0.2, 0.05), (1.2, 0.05, 0.45, 0.001), (0.01, 0.02, 0.1, 0.3)):
        assert cut_moment(th, P, [(e, K)]) == pytest.approx(K * th + P * e * math.cos(th / 2), rel=1e-12)


def test_cut_moment_without_force_is_the_strips_in_series():
    law = strip_law(1.0, 0.6)
    series = 1.0 / sum(1.0 / K for _, K in law)
    assert cut_moment(0.3, 0.0, law) == pytest.approx(series * 0.3, rel=1e-10)
    # jointly linear in (K, P): the fit in cells uses M / P at the force 1
    assert cut_moment(0.3, 0.04, law, 1.5) == pytest.approx(0.04 * cut_moment(0.3, 1.0, law, 1.5 / 0.04), rel=1e-10)
    # opening starts at the first strip's pivot, just inside the kern: M / P -> e_1
    assert cut_moment(1e-9, 0.03, law) / 0.03 == pytest.approx(law[0][0], rel=1e-6)
    assert 1 / 6 < law[0][0] < 0.19
    with pytest.raises(ValueError, match="theta >= 0 and P >= 0"):
        cut_moment(-0.1, 0.03, law)


# ----------------------------------------------------------------------------- the table
def test_table_is_interpolated_through_its_entries_and_refuses_inputs_outside_it():
    forces = CONTINUUM_FORCES
    for s, betas in CONTINUUM_SLIT_TABLE:
        for P, b in zip(forces, betas):
            if b is not None:
                assert continuum_slit_beta(s, P) == pytest.approx(b, rel=1e-12)
    # linear between forces, monotone cubic between depths (within the neighbours)
    s0, b0 = CONTINUUM_SLIT_TABLE[2]
    assert continuum_slit_beta(s0, 0.5 * (forces[3] + forces[4])) == pytest.approx(0.5 * (b0[3] + b0[4]), rel=1e-12)
    (sa, ba), (sb, bb) = CONTINUUM_SLIT_TABLE[3], CONTINUUM_SLIT_TABLE[4]
    mid = continuum_slit_beta(0.5 * (sa + sb), 0.03)
    assert min(ba[3], bb[3]) <= mid <= max(ba[3], bb[3])
    lo, hi = CONTINUUM_SLIT_TABLE[0][0], CONTINUUM_SLIT_TABLE[-1][0]
    with pytest.raises(ValueError, match=f"allowed {lo:g} <= s <= {hi:g}"):
        continuum_slit_beta(lo - 0.05, 0.03)
    with pytest.raises(ValueError, match="allowed 0.005 <= P <= 0.08"):
        continuum_slit_beta(0.6, 0.1)
    with pytest.raises(ValueError, match=r"slits\[0\]\.s = 0\.1 is out of range with slit_law = 'continuum'"):
        beam_model(t=T, segments=20, slits=[Slit("right", 0.0, 0.1)], slit_law="continuum")
    base = {"name": "m", "model": {"kind": "beam", "t": T, "segments": 20, "slit_law": "continuum",
                                   "slits": [{"side": "right", "z": 0.0, "s": 0.1}]}, "protocol": {"eps_max": 0.07}}
    with pytest.raises(SceneError, match=r"model\.slits\[0\]\.s = 0\.1 is out of range with model\.slit_law = "
                                         r"\"continuum\": allowed 0\.2 <= s <= 0\.95"):
        Scene.from_dict(base)
    # the width: the beam's buckling force must be one the cells measured
    t_lo, t_hi = continuum_widths(True, NH)
    assert slit_reference_force(t_hi, material=NH) == pytest.approx(forces[-1], rel=1e-9)
    assert 0.15 < t_hi < 0.16 and 0.035 < t_lo < 0.04
    with pytest.raises(SceneError, match=r"model\.t = 0\.16 is out of range with model\.slit_law = \"continuum\": "
                                         r"allowed 0\.0389 <= t <= 0\.1526"):
        Scene.from_dict(base, ["model.t=0.16", "model.slits.0.s=0.6", "model.material=neo-hookean"])
    with pytest.raises(ValueError, match=r"t = 0\.16 is out of range with slit_law = 'continuum'"):
        beam_model(t=0.16, segments=20, slits=[Slit("right", 0.0, 0.6)], slit_law="continuum", material=NH)


def test_the_strips_stiffen_with_the_force_and_towards_the_tip():
    """The ligament form: every strip is Tada's at P -> 0 and stiffens in proportion to the mean compressive
    stress of the ligament behind it, the most near the cut's tip."""
    w = ligament_weights(0.8)
    assert w[0] == pytest.approx(1 / 0.95) and w[-1] == pytest.approx(1 / 0.25)
    for s in (0.4, 0.6, 0.8):
        lo, hi = continuum_strip_factors(s, 0.005), continuum_strip_factors(s, 0.05)
        assert np.all(np.diff(hi) > 0) and np.all(hi > lo) and np.all(lo < 1.35) and hi[-1] > 1.5
    law = strip_law(T, 0.6, "continuum", force=0.04)
    fibre = strip_law(T, 0.6)
    assert [e for e, _ in law] == [e for e, _ in fibre]
    assert np.allclose([K for _, K in law], np.array([K for _, K in fibre]) * continuum_strip_factors(0.6, 0.04),
                       rtol=1e-14)
    with pytest.raises(ValueError, match="needs the force"):
        strip_law(T, 0.6, "continuum")


@pytest.fixture(scope="module")
def cell_06():
    from slitcont.continuum.cells import open_cut_cell

    return open_cut_cell(0.6, density=8)


def test_a_cell_recomputes_a_table_entry(cell_06):
    from slitcont.continuum.cells import open_cut_stiffness_factor

    r = open_cut_stiffness_factor(cell_06, 0.03)
    row = dict(CONTINUUM_SLIT_TABLE)[0.6]
    assert r["beta"] == pytest.approx(row[CONTINUUM_FORCES.index(0.03)], abs=2e-3)
    assert r["beta_max_residual"] < 0.01 and r["states"] >= 20
    # the cell's cut is not Tada's (the test can fail): the fibre law's strips miss its moment by far more
    law = strip_law(1.0, 0.6)
    miss = max(abs(cut_moment(a, 1.0, law, 1.0 / 0.03) - m) for a, m in r["samples"])
    assert miss > 5 * r["beta_max_residual"]


def test_a_cut_with_shear_keeps_its_moment_about_the_faces_midpoint_and_slides_more_open(cell_06):
    """The end rotation split 0.42 / 0.58 with the top held: the cut carries a shear H (opposite in the mirror
    pair), its faces slide, and M about the lower face takes the slide's lever. About the faces' midpoint the
    moment at equal rotation is the symmetric cell's (to 0.2 %), the mirror pair's equal (5e-4, interpolated at
    one rotation from paths sampled apart); the slide per
    unit shear grows once the cut is open (measured 2.38 closed, 2.73 at 0.2 rad)."""
    import numpy as np

    from slitcont.continuum.cells import open_cut_response

    rots = np.arange(0.025, 1.0, 0.025)
    paths = {sp: open_cut_response(cell_06, 0.04, rots, split=sp, until=0.25) for sp in (0.5, 0.42, 0.58)}

    def at(path, key, a=0.2):
        th = np.array([r["rotation"] for r in path])
        o = np.argsort(th)
        return float(np.interp(a, th[o], np.array([r[key] for r in path])[o]))

    sym, lo, hi = (paths[sp] for sp in (0.5, 0.42, 0.58))
    assert abs(at(sym, "H_over_P")) < 1e-4 and abs(at(sym, "slide")) < 1e-4
    assert at(lo, "H_over_P") == pytest.approx(-at(hi, "H_over_P"), rel=1e-3) and abs(at(lo, "H_over_P")) > 0.04
    assert at(lo, "M_mid") == pytest.approx(at(hi, "M_mid"), rel=5e-4)
    assert at(lo, "M_mid") == pytest.approx(at(sym, "M"), rel=2e-3)
    assert abs(at(lo, "M") / at(sym, "M") - 1) > 5e-3         # about the lower face the lever shows
    closed = [r for r in lo if r["closed"] == r["pairs"] and abs(r["H_over_P"]) > 1e-3][-1]   # before it opens
    c_closed = closed["slide"] / (closed["H_over_P"] * 0.04)
    c_open = at(lo, "slide") / (at(lo, "H_over_P") * 0.04)
    assert c_closed == pytest.approx(2.38, abs=0.02) and c_open > 1.1 * c_closed


def test_a_cell_recomputes_an_entry_of_the_depths_added_to_the_table():
    """s = 0.9 was held out until its cells joined the table: one of them recomputes its entry."""
    from slitcont.continuum.cells import open_cut_cell, open_cut_stiffness_factor

    r = open_cut_stiffness_factor(open_cut_cell(0.9, density=8), 0.03)
    assert r["beta"] == pytest.approx(dict(CONTINUUM_SLIT_TABLE)[0.9][CONTINUUM_FORCES.index(0.03)], abs=2e-3)
    assert r["beta_max_residual"] < 0.02


# ----------------------------------------------------------------------------- the energy
def test_the_beam_takes_the_strips_at_its_buckling_force():
    slits = [Slit("right", 0.1, 0.6)]
    for material in ("hookean", NH):
        cont = beam_model(t=T, segments=40, slits=slits, slit_law="continuum", material=material)
        fibre = beam_model(t=T, segments=40, slits=slits, material=material)
        pc, pf = beam_params(cont.layout), beam_params(fibre.layout)
        P = slit_reference_force(T, material=material)
        k = continuum_strip_factors(0.6, P)
        for i in range(8):
            assert pc[f"K_0_{i}"] == pytest.approx(pf[f"K_0_{i}"] * k[i], rel=1e-14)
            assert pc[f"e_0_{i}"] == pf[f"e_0_{i}"]
    assert slit_reference_force(T) == pytest.approx(0.0459623, abs=1e-7)      # Hooke's: eps_b
    assert slit_reference_force(T, material=NH) == pytest.approx(0.0528077, abs=1e-7)
    # with Hooke's section the energy is the fibre law's (one compiled problem); with the neo-Hookean section
    # the strips drop the section's stretch factor, whose place the cells' stiffening takes
    hc = beam_model(t=T, segments=40, slits=slits, slit_law="continuum")
    assert hc.layout.structure() == beam_model(t=T, segments=40, slits=slits).layout.structure()
    nc = beam_model(t=T, segments=40, slits=slits, slit_law="continuum", material=NH)
    pr = problem_of(nc)
    q = _random_state(pr, nc)
    names = list(pr.coord_names)
    par = beam_params(nc.layout)
    strips = sum(0.5 * par[f"K_0_{i}"] * q[names.index(f"g_0_{i}")] ** 2 for i in range(8))
    zero = pr.with_params(**{f"K_0_{i}": 0.0 for i in range(8)})
    assert pr.energy(q, 0.05) - zero.energy(q, 0.05) == pytest.approx(strips, rel=1e-10)


def _random_state(problem, model, seed=1):
    q = 0.02 * np.random.default_rng(seed).standard_normal(problem.n)
    for c in range(len(model.layout.slits)):
        for i in model.slit_coordinates(c):
            q[i] = abs(q[i])
    return q


def test_closed_slit_is_exactly_the_intact_hinge():
    from slitcont import ContinuationSettings
    from slitcont.continuation import continuation
    from slitcont.switching import switch_branch

    def buckled(slits):
        pr = problem_of(beam_model(t=T, segments=40, material=NH, slits=slits, slit_law="continuum"))
        st = ContinuationSettings(p_min=0.0, p_max=0.056, ds=0.002, ds_max=0.005, user_params=(0.052, 0.056))
        trivial = continuation(pr, np.zeros(pr.n), 0.0, st, stop=lambda s: s.kind == "branch_point")
        bp = trivial.select("branch_point")[0]
        br = switch_branch(trivial, bp, st)
        return bp.param, {round(s.param, 9): s.outputs for s in br.special_points
                          if s.kind in ("user", "endpoint") and s.outputs["x_m"] > 0}

    a, b = buckled([]), buckled([Slit("right", 0.0, 0.6)])
    assert abs(a[0] - b[0]) < 1e-10
    for e in (0.052, 0.056):
        assert abs(a[1][e]["x_m"] - b[1][e]["x_m"]) < 1e-10
        assert abs(a[1][e]["axial_force"] - b[1][e]["axial_force"]) < 1e-10


def test_left_slit_is_the_mirror_image_of_a_right_slit():
    r = beam_model(t=T, segments=40, slits=[Slit("right", 0.1, 0.7)], material=NH, slit_law="continuum")
    left = beam_model(t=T, segments=40, slits=[Slit("left", 0.1, 0.7)], material=NH, slit_law="continuum")
    pr, pl = problem_of(r), problem_of(left)
    q = _random_state(pr, r)
    mirror = np.array([-v if n.startswith(("u_", "phi_", "psi_")) else v for v, n in zip(q, pr.coord_names)])
    assert abs(pr.energy(q, 0.05) - pl.energy(mirror, 0.05)) < 1e-14
    fibre = problem_of(beam_model(t=T, segments=40, slits=[Slit("right", 0.1, 0.7)], material=NH))
    assert abs(fibre.energy(q, 0.05) - pr.energy(q, 0.05)) > 1e-6


def _snap_strains(N, extra=()):
    from pathlib import Path

    from slitcont.pipeline import build
    from slitcont.quasistatic import protocol_analysis
    from slitcont.scene import load_scene

    scene = load_scene(Path(__file__).resolve().parents[1] / "models" / "beam_s06.toml",
                       [f"model.material={NH}", f"model.segments={N}", "model.slit_law=continuum", *extra])
    _, P = build(scene)
    st = scene.settings()
    res = protocol_analysis(P, (st.p_min, st.p_max), st, branches="right")
    assert not res.failures
    snaps = [x for x in res.switches[0] if not x["continuous"]]
    return ([x["eps"] for x in snaps if x["drive"] == "up"][0],
            [x["eps"] for x in snaps if x["drive"] == "down"][0])


def test_snap_strains_converge_at_second_order():
    (o40, c40), (o80, c80), (o160, c160) = (_snap_strains(N) for N in (40, 80, 160))
    for a, b, c in ((o40, o80, o160), (c40, c80, c160)):
        assert math.log2((a - b) / (b - c)) > 1.5, (a, b, c)
    # the stiffer open cut closes later on the way down than the fibre law's (0.0510781 at N = 80)
    assert c80 > 0.0510781 + 1e-3
