"""The continuum beam: scene kind, buckling of the unslit beam, contact complementarity, symmetries,
and a continuation through the first slit opening (small meshes; full resolution in
benchmarks/bench_continuum.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from slitcont import ContinuationSettings
from slitcont.beam import Imperfection, Slit, buckling_strain
from slitcont.continuation import continuation
from slitcont.continuum.model import continuum_model
from slitcont.continuum.statics import ImperfectBifurcation, critical_strain, equilibrium
from slitcont.scene import SceneError, Scene, load_scene

MODELS = Path(__file__).resolve().parents[1] / "models"


def test_scene_kind_builds_and_errors_name_the_key():
    scene = load_scene(MODELS / "continuum_s06.toml")
    assert Scene.from_dict(scene.to_dict()) == scene
    model = scene.build_model()
    assert model.name == "continuum" and len(set(model.unilateral_groups)) == 1
    base = scene.to_dict()
    with pytest.raises(SceneError, match=r"model\.density = 1 is out of range: allowed an integer density >= 2"):
        Scene.from_dict(base, ["model.density=1"])
    with pytest.raises(SceneError, match=r"model\.plane = \"plate\" is not one of the choices"):
        Scene.from_dict(base, ["model.plane=plate"])
    with pytest.raises(SceneError, match=r"model\.slits\[0\]\.s = 0\.6 is out of range with model\.hole = 0\.7"):
        Scene.from_dict(base, ["model.hole=0.7"])
    with pytest.raises(SceneError, match=r"model\.slits\[0\]\.z = 0\.5 is out of range: allowed -0\.5 < z < 0\.5"):
        Scene.from_dict(base, ["model.slits.0.z=0.5"])


@pytest.fixture(scope="module")
def unslit_eps_b():
    out = {}
    for d in (4, 6, 8):
        P = continuum_model(0.125, [], density=d).problem()
        out[d] = critical_strain(P, 0.045, 0.055)
    return out


def test_unslit_buckling_converges_and_differs_from_the_rod(unslit_eps_b):
    e = unslit_eps_b
    # monotone convergence from above (a displacement method is too stiff); successive changes shrink
    assert e[4] > e[6] > e[8]
    assert abs(e[6] - e[8]) < abs(e[4] - e[6])
    # the Hookean rod with Timoshenko shear (kappa = 5/6, nu = 0.49) is 8-10 % lower; with the
    # continuum's own rubber in the current section (material = "neo-hookean", the same shear) it
    # agrees to the mesh error: the difference is the section's material law (docs/continuum.md)
    rod = buckling_strain(0.125)
    assert 0.07 < e[8] / rod - 1 < 0.11, (e[8], rod)
    rod_nh = buckling_strain(0.125, material="neo-hookean")
    assert abs(rod_nh / e[8] - 1) < 1e-3, (e[8], rod_nh)
    euler = math.pi ** 2 * 0.125 ** 2 / 3
    assert 0.96 < e[8] / euler < 0.99


def test_thin_beam_tends_to_euler():
    P = continuum_model(0.03, [], density=4).problem()
    euler = math.pi ** 2 * 0.03 ** 2 / 3
    e = critical_strain(P, 0.9 * euler, 1.05 * euler)
    assert abs(e / euler - 1) < 2e-3, e / euler


@pytest.fixture(scope="module")
def slit_pair():
    right = continuum_model(0.125, [Slit("right", 0.2, 0.6)], density=3)
    left = continuum_model(0.125, [Slit("left", 0.2, 0.6)], density=3)
    return right, left


def test_closed_cut_is_in_compressive_contact(slit_pair):
    model = slit_pair[0]
    P = model.problem()
    eq = equilibrium(P, 0.02)
    assert np.all(eq.multipliers > 0)               # every closed pair pushes: admissible
    # the straight state is left-right symmetric although the cut is on one side (x_m = 0)
    assert abs(P.outputs(eq.q, 0.02)["x_m"]) < 1e-7     # Newton stops at max |F| = 1e-11
    assert abs(P.outputs(eq.q, 0.02)["theta_0"]) < 1e-12   # closed: the faces coincide


def _node_map(src, dst, mirror: str) -> np.ndarray:
    """``perm[i]``: the node of ``dst`` at the mirror image of ``src``'s node ``i``. The left-right
    mirror (``"x"``) keeps each face (lower stays lower); the top-down mirror (``"y"``) swaps them."""
    up_s = {int(v) for f in src.mesh.faces for v in f.upper}
    lo_s = {int(v) for f in src.mesh.faces for v in f.lower}
    up_d = {int(v) for f in dst.mesh.faces for v in f.upper}
    X = src.mesh.X * [-1, 1] if mirror == "x" else np.c_[src.mesh.X[:, 0], 1 - src.mesh.X[:, 1]]
    key = {(round(a, 12), round(b, 12), i in up_d): i for i, (a, b) in enumerate(dst.mesh.X)}
    upper = (lambda i: i in up_s) if mirror == "x" else (lambda i: i in lo_s)
    return np.array([key[(round(a, 12), round(b, 12), upper(i))] for i, (a, b) in enumerate(X)])


def _mirrored_state(src, dst, q, eps, mirror: str) -> np.ndarray:
    """A state of ``src`` carried to ``dst`` through positions: exact for any state."""
    x = src.positions(q, eps)
    perm = _node_map(src, dst, mirror)
    xd = np.empty_like(x)
    xd[perm] = x * [-1, 1] if mirror == "x" else np.c_[x[:, 0], (1 - eps) - x[:, 1]]
    qd = dst.state_from_positions(xd, eps)
    assert np.max(np.abs(dst.positions(qd, eps) - xd)) < 1e-15
    return qd


def _inertia(P, q, eps) -> int:
    return int(np.sum(np.linalg.eigvalsh(P.hessian(q, eps).toarray()) < 0))


@pytest.fixture(scope="module")
def open_state():
    """An open equilibrium (every pair of the cut open: gaps 7e-4 .. 8e-3) of a right slit at z = 0.2,
    pulled right by a lateral force at small compression, with the models it is mirrored into."""
    F = 1e-2
    models = {"right": continuum_model(0.125, [Slit("right", 0.2, 0.6)], density=3,
                                       imperfection=Imperfection("force", F)),
              "left": continuum_model(0.125, [Slit("left", 0.2, 0.6)], density=3,
                                      imperfection=Imperfection("force", -F)),
              "down": continuum_model(0.125, [Slit("right", -0.2, 0.6)], density=3,
                                      imperfection=Imperfection("force", F))}
    P = models["right"].problem()
    eq = equilibrium(P, 0.002, held=())
    assert np.all(eq.q[list(P.unilateral)] > 5e-4)
    return models, eq


@pytest.mark.parametrize("target, mirror", [("left", "x"), ("down", "y")])
def test_mirror_symmetries_of_an_open_state(open_state, target, mirror):
    """Left-right (x -> -x, a left slit, the force reversed) and top-down (z -> -z) images of an open
    equilibrium are equilibria of the mirrored beams with the same energy, inertia and outputs
    (x_m -> -x_m left-right). The gap and sliding coordinates are measured on the lower face, which
    the top-down mirror swaps with the upper one: they change by the faces' relative rotation."""
    models, eq = open_state
    src, dst = models["right"], models[target]
    Ps, Pd = src.problem(), dst.problem()
    qd = _mirrored_state(src, dst, eq.q, eq.eps, mirror)
    assert abs(Pd.energy(qd, eq.eps) - Ps.energy(eq.q, eq.eps)) < 1e-15
    assert np.max(np.abs(Pd.residual(qd, eq.eps))) < 1e-11          # an equilibrium there too
    assert np.all(qd[list(Pd.unilateral)] > 5e-4)                     # and open
    assert _inertia(Pd, qd, eq.eps) == _inertia(Ps, eq.q, eq.eps)
    os_, od = Ps.outputs(eq.q, eq.eps), Pd.outputs(qd, eq.eps)
    assert od["x_m"] == pytest.approx((-1 if mirror == "x" else 1) * os_["x_m"], abs=1e-15)
    assert od["theta_0"] == pytest.approx(os_["theta_0"], rel=1e-12)
    assert od["axial_force"] == pytest.approx(os_["axial_force"], rel=1e-11)
    if mirror == "x":
        assert od["mouth_opening_0"] == pytest.approx(os_["mouth_opening_0"], rel=1e-12)
        assert od["sliding_0"] == pytest.approx(-os_["sliding_0"], rel=1e-12)


def _imperfect(model):
    with pytest.raises(ImperfectBifurcation) as info:
        critical_strain(model.problem(), 0.045, 0.056)
    return info.value


def test_an_off_mid_slit_makes_the_bifurcation_imperfect_with_the_mirror_symmetries():
    """Off mid-height the frictionless cut bends the straight state (the clamps' boundary layer
    shears it): x_m != 0 before buckling, x_m * lambda constant, no zero of the eigenvalue on one
    branch. Top-down mirrored slits give the same bifurcation; a left slit the opposite direction."""
    up, down, left = (continuum_model(0.125, [Slit(side, z, 0.6)], density=3)
                      for side, z in (("right", 0.2), ("right", -0.2), ("left", 0.2)))
    i_up, i_down, i_left = _imperfect(up), _imperfect(down), _imperfect(left)
    assert 0.045 < i_up.estimate < 0.056 and i_up.bracket[0] < i_up.estimate < i_up.bracket[1]
    assert i_up.eigenvalues[0] > 0 > i_up.eigenvalues[1]
    assert i_down.estimate == pytest.approx(i_up.estimate, rel=1e-6)   # the meshes mirror each other
    assert i_left.estimate == pytest.approx(i_up.estimate, rel=1e-6)
    assert i_up.imperfection[0] != 0
    assert i_down.imperfection[0] == pytest.approx(i_up.imperfection[0], rel=1e-4)
    assert i_left.imperfection[0] == pytest.approx(-i_up.imperfection[0], rel=1e-4)
    # x_m lambda stays constant while lambda falls (a perfect bifurcation's would fall with it)
    assert i_up.imperfection[1] == pytest.approx(i_up.imperfection[0], rel=0.5)
    # the straight state really bends: x_m grows as the eigenvalue falls
    P = up.problem()
    x1, x2 = (P.outputs(equilibrium(P, e).q, e)["x_m"] for e in (0.01, 0.04))
    assert 1e-14 < abs(x1) < abs(x2) and x1 * x2 > 0
    # imperfect="estimate" returns the estimate
    assert critical_strain(P, 0.045, 0.056, imperfect="estimate") == pytest.approx(i_up.estimate, rel=1e-12)


def test_the_mid_height_slit_buckles_at_a_perfect_bifurcation():
    P = continuum_model(0.125, [Slit("right", 0.0, 0.6)], density=3).problem()
    e = critical_strain(P, 0.045, 0.056)       # no ImperfectBifurcation: x_m is 0 to round-off
    assert abs(P.outputs(equilibrium(P, 0.04).q, 0.04)["x_m"]) < 1e-13
    assert 0.045 < e < 0.056
    with pytest.raises(ValueError, match="imperfect = 'knee' is invalid: allowed 'raise', 'estimate'"):
        critical_strain(P, 0.045, 0.056, imperfect="knee")
    with pytest.raises(ValueError, match=r"the bracket \[0.05, 0.04\] is invalid"):
        critical_strain(P, 0.05, 0.04)


def test_continuation_reaches_the_first_opening_with_complementarity():
    """Right-buckled (a small force towards +x): the mouth pair opens first, where its contact
    force vanishes; every point before it is admissible and stable with compressive contact."""
    model = continuum_model(0.125, [Slit("right", 0.0, 0.6)], density=3,
                            imperfection=Imperfection("force", 1e-5))
    P = model.problem()
    st = ContinuationSettings(p_min=0.001, p_max=0.07, ds=0.004, ds_max=0.006, trace_inadmissible=False)
    br = continuation(P, np.zeros(P.n), 0.001, st, mode=(), throw=False,
                      stop=lambda s: s.kind == "slit_opening")
    ev = [s for s in br.special_points if s.kind == "slit_opening"]
    assert ev, br.message
    sp = ev[0]
    mouth = int(model.layout.index[model.mesh.faces[0].upper[model.mesh.faces[0].mouth], 1])
    assert sp.coordinate == mouth if hasattr(sp, "coordinate") else True
    lam = P.residual(sp.state, sp.param)[mouth]
    assert abs(lam) < 1e-9
    assert 0.045 < sp.param < 0.06 and sp.outputs["x_m"] > 0
    before = br.param < sp.param - 1e-9
    assert np.all(br.admissible[before]) and np.all(br.stable[before])
    assert np.all(br.multipliers[before] >= -1e-12)


def test_coordinates_run_by_rows_so_the_hessian_is_banded(slit_pair):
    """The mesh's coordinates are numbered by height, then across, a cut's upper copy after its lower
    one: the Hessian's half-bandwidth is a few rows of nodes (not the node count, as in mesh order),
    and the engine factorises it by banded Cholesky in that order where it is positive definite."""
    import scipy.sparse as sps

    from slitcont._linalg import factor

    model = slit_pair[0]
    lay = model.layout
    free = [i for i in range(len(lay.index)) if lay.index[i, 0] >= 0]
    first = lay.index[free, 0]
    order = np.argsort(first)
    height = model.mesh.X[np.asarray(free)[order], 1]
    assert np.all(np.diff(height) >= 0)     # by rows
    P = model.problem()
    q = np.zeros(P.n)
    H = sps.csc_matrix(P.hessian(q, 0.001))
    cols = np.repeat(np.arange(P.n), np.diff(H.indptr))
    row = np.count_nonzero(np.isclose(model.mesh.X[:, 1], 0.5)) * 2   # coordinates of one row of nodes
    bw = int(np.max(np.abs(H.indices - cols)))
    assert bw <= 5 * row < P.n / 4, (bw, row, P.n)
    closed = [i for i in range(P.n) if i not in P.unilateral]
    f = factor(H[closed][:, closed].tocsc(), symmetric=True)
    assert f._kind in ("ldl", "band", "ordered band") and f.negative == 0   # QDLDL; the band without it


def test_continuation_is_bit_identical_when_repeated(slit_pair):
    """The banded factorisation keeps no state between runs: the same input gives the same bits."""
    model = slit_pair[0]
    P = model.problem()
    st = ContinuationSettings(p_min=0.001, p_max=0.06, ds=0.004, ds_max=0.008, trace_inadmissible=False)
    a = continuation(P, np.zeros(P.n), 0.001, st, throw=False)
    b = continuation(P, np.zeros(P.n), 0.001, st, throw=False)
    assert len(a) > 5
    for name in ("param", "state", "tangent", "n_unstable", "multipliers"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
