"""The beam model itself: structure, the closed slit as an intact hinge, the slit laws, caching,
imperfections, scenes and drawing."""

import math
from pathlib import Path

import numpy as np
import pytest

from test_beam_support import beam_diagram, critical_strains, problem_of
from slitcont import ContinuationSettings
from slitcont.beam import (Imperfection, Slit, beam_layout, beam_model, beam_params, beam_shape,
                           crack_integrals, proportional_counts, strip_law, tada_bending_factor,
                           tada_tension_factor)
from slitcont.continuation import continuation
from slitcont.problem import compile_cache_info
from slitcont.scene import SceneError, load_scene
from slitcont.switching import switch_branch

MODELS = Path(__file__).resolve().parents[1] / "models"
T = 0.125


def _closed_buckled_points(problem, user, eps_max=0.058):
    """User points on the x_m > 0 buckled branch, every slit held closed (mode ())."""
    st = ContinuationSettings(p_min=0.001, p_max=eps_max, ds=0.002, ds_max=0.005, user_params=user,
                              detect_events=False)
    triv = continuation(problem, np.zeros(problem.n), 0.001, st, mode=(),
                        stop=lambda s: s.kind == "branch_point")
    br = switch_branch(triv, triv.select("branch_point")[0], st)
    return {round(s.param, 9): s for s in br.special_points
            if s.kind in ("user", "endpoint") and s.outputs["x_m"] > 0 and s.param in user}


@pytest.mark.parametrize("law, shear", [("fibre", True), ("pivot", True), ("fibre", False)])
def test_closed_slit_is_exactly_the_intact_hinge(law, shear):
    plain = problem_of(beam_model(t=T, segments=40, shear=shear))
    slit_model = beam_model(t=T, segments=40, slits=[Slit("right", 0.0, 0.6)], slit_law=law,
                            shear=shear)
    slit = problem_of(slit_model)
    user = (0.048, 0.052, 0.056) if shear else (0.056, 0.06, 0.064)
    a, b = (_closed_buckled_points(pr, user, eps_max=user[-1] + 0.002) for pr in (plain, slit))
    assert len(a) == len(b) == 3
    for e in user:
        pa, pb = a[e], b[e]
        assert abs(pa.outputs["x_m"] - pb.outputs["x_m"]) < 1e-10
        assert abs(pa.outputs["axial_force"] - pb.outputs["axial_force"]) < 1e-10
        assert abs(pa.energy - pb.energy) < 1e-12
    # and the energies agree as functions: slit coordinates at 0 and psi at the mean rotation
    names = slit.coord_names
    e = user[1]
    q_plain = a[e].state
    q = np.zeros(slit.n)
    for i, n in enumerate(plain.coord_names):
        q[names.index(n)] = q_plain[i]
    j = slit_model.layout.slit_nodes[0]
    if shear:
        psi = 0.5 * (q[names.index(f"phi_{j - 1}")] + q[names.index(f"phi_{j}")])
    else:  # the chord angles of the segments below and above the node
        pts = slit_model.shape(q, e)["points"]       # ..., node j-1, R1, R2 (= R1), node j+1, ...
        ang = lambda d: np.arctan2(-d[0], d[1])      # noqa: E731
        psi = 0.5 * (ang(pts[j] - pts[j - 1]) + ang(pts[j + 2] - pts[j + 1]))
    q[names.index(f"psi_{j}")] = psi
    assert abs(slit.energy(q, e) - plain.energy(q_plain, e)) < 1e-14


def test_straight_state_is_an_equilibrium_and_hessian_is_banded():
    model = beam_model(t=T, segments=80, slits=[Slit("right", 0.1, 0.8), Slit("left", -0.3, 0.5)])
    pr = problem_of(model)
    uni = list(pr.unilateral)
    free = [i for i in range(pr.n) if i not in uni]
    for eps in (0.0, 0.02, 0.07):
        F = pr.residual(np.zeros(pr.n), eps)
        assert np.max(np.abs(F[free])) < 1e-12
        # closed slits, compressive contact: lambda_k = e_k P > 0 (zero without load)
        assert np.all(F[uni] > 0) if eps > 0 else np.max(np.abs(F[uni])) < 1e-15
    H = pr.hessian(np.zeros(pr.n), 0.03).tocoo()
    assert np.max(np.abs(H.row - H.col)) <= 2 + model.layout.strips[0] + 4
    assert H.nnz < 12 * pr.n


def test_tada_factors_and_strip_law():
    assert abs(float(tada_bending_factor(0.0)) - 1.122) < 1e-12
    assert abs(float(tada_tension_factor(0.0)) - 1.122) < 1e-12
    # Tada's bending compliance c(s) = 72 pi / (E W^2) int_0^s a F(a)^2 da (docs/beam.md), by a
    # trapezoid rule on the formula as written there; Dimarogonas' polynomial fit within 6 %
    def F(a):
        x = math.pi * a / 2
        return math.sqrt(math.tan(x) / x) * (0.923 + 0.199 * (1 - math.sin(x)) ** 4) / math.cos(x)
    for s in (0.2, 0.5, 0.9):
        a = np.linspace(1e-9, s, 20001)
        trap = np.trapezoid(a * np.array([F(v) for v in a]) ** 2, a)
        assert abs(crack_integrals(0.0, s)[0] / trap - 1) < 1e-6
    for s in (0.2, 0.5):
        dim = 6 * math.pi * s ** 2 * (0.6384 - 1.035 * s + 3.7201 * s ** 2 - 5.1773 * s ** 3
                                      + 7.553 * s ** 4 - 7.332 * s ** 5 + 2.4909 * s ** 6)
        assert abs(6 * math.pi * crack_integrals(0.0, s)[0] / dim - 1) < 0.06
    for s in (0.3, 0.6, 0.95):
        strips = strip_law(T, s, "fibre", 8)
        (e_p, K_p), = strip_law(T, s, "pivot")
        assert abs(e_p - T / 6) < 1e-15
        # the strips' compliances add up to the pivot's (Tada's of the whole cut)
        assert abs(sum(1 / K for _, K in strips) * K_p - 1) < 1e-10
        es = [e for e, _ in strips]
        assert T / 6 < es[0] < es[-1] < T / 2 and all(np.diff(es) > 0)  # kern -> ligament
        # the open crack's compliance matrix is Tada's: coupling sum e/K = 12 pi / W * int a F_M F_N
        i_mm, i_mn, i_nn = crack_integrals(0.0, s)
        assert abs(sum(e / K for e, K in strips) / (12 * math.pi * i_mn) - 1) < 1e-10


def test_strip_multiplier_is_the_eccentricity_criterion():
    model = beam_model(t=T, segments=40, slits=[Slit("right", 0.0, 0.6)])
    pr = problem_of(model)
    pts = _closed_buckled_points(pr, (0.048, 0.05))
    law = strip_law(T, 0.6, "fibre", model.layout.strips[0])
    idx = model.slit_coordinates(0)
    for p in pts.values():
        lam = pr.residual(p.state, p.param)[idx]
        P, M = p.outputs["axial_force"], p.outputs["moment_0"]
        assert np.max(np.abs(lam - np.array([e * P - M for e, _ in law]))) < 1e-12
        assert M > 0 and np.all(lam > 0)  # closed, compressive contact before opening


def test_left_slit_is_the_mirror_image_of_a_right_slit():
    r = beam_model(t=T, segments=40, slits=[Slit("right", 0.1, 0.7)])
    left = beam_model(t=T, segments=40, slits=[Slit("left", 0.1, 0.7)])
    pr, pl = problem_of(r), problem_of(left)
    rng = np.random.default_rng(0)
    q = 0.02 * rng.standard_normal(pr.n)
    names = pr.coord_names
    for i in r.slit_coordinates(0):
        q[i] = abs(q[i])
    mirror = q.copy()
    for i, n in enumerate(names):
        if n.startswith(("u_", "phi_", "psi_")):
            mirror[i] = -q[i]
    assert abs(pr.energy(q, 0.05) - pl.energy(mirror, 0.05)) < 1e-14


def test_grid_places_nodes_at_mid_and_slits_and_sweeps_do_not_recompile():
    lay = beam_layout(t=T, segments=80, slits=[Slit("right", 0.13, 0.6)])
    S = lay.node_arclength
    assert abs(S[lay.mid_node] - 0.5) < 1e-15 and abs(S[lay.slit_nodes[0]] - 0.63) < 1e-15
    assert sum(lay.counts) == 80 and proportional_counts(80, [0.5, 0.13, 0.37]) == (40, 10, 30)
    base = beam_model(t=T, segments=80, slits=[Slit("right", 0.13, 0.6)])
    pr = base.problem()
    before = compile_cache_info()
    for z in (0.11, 0.15, 0.18):
        for s in (0.4, 0.8):
            m = beam_model(t=T, segments=80, slits=[Slit("right", z, s)], counts=base.layout.counts)
            assert m.layout.structure() == base.layout.structure()
            moved = pr.with_params(**beam_params(m.layout))
            F = moved.residual(np.zeros(pr.n), 0.03)
            assert np.max(np.abs(np.delete(F, list(pr.unilateral)))) < 1e-12
            m.problem()  # the same structure: a cache hit
    after = compile_cache_info()
    assert after["misses"] == before["misses"] and after["hits"] == before["hits"] + 6


def test_a_cache_hit_rebuilds_no_scale_law_and_its_scales_follow_the_parameters():
    """A second model of one structure reuses the strips' scale expressions and the problem's scale
    law by identity (no sympy on a hit), and the scales still follow the strips' stiffnesses."""
    from slitcont import problem as problem_module

    one = beam_model(t=T, segments=40, slits=[Slit("right", 0.0, 0.6)])
    p1 = one.problem()
    laws = len(problem_module._SCALE_BY_IDENTITY)
    two = beam_model(t=T, segments=40, slits=[Slit("right", 0.0, 0.05)], counts=one.layout.counts)
    assert all(two.coordinate_scale[u] is e for u, e in one.coordinate_scale.items())
    p2 = two.problem()
    assert len(problem_module._SCALE_BY_IDENTITY) == laws
    assert p2._scale_laws[0] is p1._scale_laws[0]
    K = beam_params(two.layout)
    expected = [1 / max(1.0, K[f"K_{str(u).split('_')[1]}_{str(u).split('_')[2]}"])
                for u in (two.coords[i] for i in p2.unilateral)]
    np.testing.assert_allclose(p2.coordinate_scale[list(p2.unilateral)], expected, rtol=1e-15)
    assert max(expected) < 1.0       # the shallow slit's strips are stiff: K > 1
    np.testing.assert_array_equal(p1.coordinate_scale[list(p1.unilateral)], 1.0)


@pytest.mark.parametrize("imperfection, sign", [
    (Imperfection("force", 1e-4), 1), (Imperfection("force", -1e-4), -1),
    (Imperfection("offset", 0.002), 1), (Imperfection("indenter", -1.0, -0.005), -1)])
def test_an_imperfection_selects_the_buckling_direction(imperfection, sign):
    d = beam_diagram(t=T, segments=40, imperfection=imperfection)
    assert d.exploration.failures == []
    # no pitchfork: the branch from the straight-ish state bends one way only
    assert not [p for p in d.graph.points if p.kind == "branch_point" and p.eps < 0.06
                and p.admissible]
    states = d.graph.stable_states_at(0.06)
    assert len(states) == 1 and sign * states[0][1] > 0.05


def test_indenter_releases_the_beam_where_it_buckles_away():
    d = beam_diagram(t=T, segments=40, imperfection=Imperfection("indenter", 1.0, 0.01))
    ev = [p for p in d.graph.points if p.kind == "slit_opening" and p.admissible]
    assert len(ev) == 1
    # contact lost at the buckled branch's x_m = x_in: just above eps_b (pi^2 x_in^2 / 4 above it)
    assert 0.0459 < ev[0].eps < 0.0459 + 2 * math.pi ** 2 * 0.01 ** 2 / 4


def test_invalid_arguments_are_named():
    with pytest.raises(ValueError, match="Slit.z = 0.5 is invalid"):
        Slit("right", 0.5, 0.5)
    with pytest.raises(ValueError, match="slit_law = 'hinge' is invalid"):
        beam_model(slit_law="hinge")
    with pytest.raises(ValueError, match="magnitude \\* x_in > 0"):
        Imperfection("indenter", 1.0, 0.0)
    with pytest.raises(ValueError, match="counts"):
        beam_model(slits=[Slit("right", 0.1, 0.5)], counts=(40, 40))


def test_scenes_build_the_beam():
    for name in ("beam_unslit", "beam_s02", "beam_s06", "beam_s08"):
        sc = load_scene(MODELS / f"{name}.toml")
        m = sc.build_model()
        assert m.name == "beam" and m.layout.t == 0.125 and m.layout.shear
        assert m.layout.slit_law == "fibre"
        assert len(m.layout.slits) == (0 if name == "beam_unslit" else 1)
        assert sc.settings().p_min > 0 and not sc.settings().trace_inadmissible
    # one rule for a slit's height, stated once (slitcont.geometry): the scene and the model agree
    with pytest.raises(SceneError, match=r"model\.slits\[0\]\.z = 0\.5 is out of range: allowed -0\.5 < z < 0\.5"):
        load_scene(MODELS / "beam_s06.toml", overrides=["model.slits.0.z=0.5"])
    with pytest.raises(ValueError, match=r"Slit\.z = 0\.5 is invalid: allowed -0\.5 < z < 0\.5"):
        Slit("right", 0.5, 0.6)
    sc = load_scene(MODELS / "beam_s06.toml", overrides=["model.slit_law=\"pivot\"",
                                                         "model.segments=24"])
    m = sc.build_model()
    assert m.layout.strips == (1,) and m.layout.segments == 24


def test_shape_and_plot():
    from slitcont.beam_plot import plot_shape, shape_outline

    d = beam_diagram(t=T, segments=40, slits=[Slit("right", 0.0, 0.8)], slit_law="pivot")
    c = critical_strains(d.graph)
    q, eps = np.array(c.closing.state), c.closing.eps   # the open branch's fold
    shp = beam_shape(d.model.layout, q, eps)
    xm = d.problem.outputs(q, eps)["x_m"]
    sl = shp["slits"][0]
    assert abs(0.5 * (sl["lower"][0] + sl["upper"][0]) - xm) < 1e-14
    assert sl["theta"] > 0.1 and sl["upper"][1] > sl["lower"][1]   # open: the faces separate
    assert abs(shp["points"][-1][1] - (1 - eps)) < 1e-15
    poly = shape_outline(d.model.layout, q, eps)["polygon"]
    # both edges, both faces of the slit and its notch (two vertices on the cut edge)
    assert poly.shape == (2 * (d.model.layout.segments + 2) + 2, 2)
    ax = plot_shape(d.model, q, eps)
    assert ax.figure is not None and len(ax.patches) == 3


def test_docs_example_runs_and_gives_the_documented_closing_strain(capsys):
    text = (Path(__file__).resolve().parents[1] / "docs" / "beam.md").read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    env: dict = {}
    exec(compile(code, "docs/beam.md", "exec"), env)
    assert capsys.readouterr().out.strip() == "eps_c = 0.05122"
    assert env["ex"].failures == [] and env["ax"].patches


def test_pivot_law_opens_where_the_thrust_line_passes_the_pivot():
    """At z = 0 the closed beam's mid-section moment is P x_m / 2 (the first mode's
    inflection points sit at x_m / 2): the pivot opens exactly at x_m = 2 l_H."""
    for lh in (T / 6, 0.283 * T):
        d = beam_diagram(t=T, segments=40, slits=[Slit("right", 0.0, 0.6)], slit_law="pivot",
                         pivot_offset=lh)
        (ev,) = [p for p in d.graph.points if p.kind == "slit_opening" and p.admissible
                 and not p.open_slits]
        assert abs(ev.x_m - 2 * lh) < 1e-10


def test_segment_counts_of_the_mirrored_layout_are_the_mirrored_counts():
    """z -> -z reverses the intervals between the clamps, the mid-length and the slits; the
    segment counts must reverse with them, or a beam and its top-down image are discretised
    differently (found at N = 20: z = (0.075, 0.3) gave (10, 1, 5, 4) but its image (4, 4, 2, 10),
    and the opening strains of the two differed by 2e-4; z = (0.175, 0.35): 1.2 %)."""
    def lengths(zs):
        return np.diff(sorted([0.0, 0.5, 1.0] + [0.5 + z for z in zs]))

    assert proportional_counts(20, lengths([0.075, 0.3])) == (10, 1, 5, 4)
    assert proportional_counts(20, lengths([-0.075, -0.3])) == (4, 5, 1, 10)
    assert proportional_counts(20, lengths([0.175, 0.35])) == (10, 4, 3, 3)
    assert proportional_counts(20, lengths([-0.175, -0.35])) == (3, 3, 4, 10)
    rng = np.random.default_rng(7)
    for _ in range(3000):   # heights on a 1/40 grid (ties everywhere), some off by round-off
        zs = np.round(rng.uniform(-0.45, 0.45, rng.integers(1, 4)) * 40) / 40 + rng.choice([0, 1e-17], 3)[:1]
        ls = lengths(zs)
        ls = ls[ls > 0]
        n = int(rng.choice([20, 22, 24, 40, 80]))
        c = proportional_counts(n, ls)
        assert sum(c) == n and min(c) >= 1
        assert proportional_counts(n, ls[::-1]) == c[::-1]
