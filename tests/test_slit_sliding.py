"""The closed cut's sliding: the continuum's cells, the independent 2D reference, the rod's option.

- the continuum tier's buckling strain off mid-height falls with the cut's depth because its
  frictionless faces slide: with the faces bonded it is the intact beam's;
- the cut's compliance in shear from the continuum's cells (slitcont.continuum.cells) agrees with
  the independent bilinear code (tests/reference_slit_section.py), and the rod's table
  (slitcont.beam.SLIDING_TABLE) is what the cells compute;
- the rod with ``slit_sliding`` keeps the mid-height slit's buckling strain (no shear force there in
  the first mode) and lowers it off mid-height to the continuum's.
"""

import math

import numpy as np
import pytest

from reference_slit_section import SlitSection
from test_beam_support import problem_of
from slitcont import ContinuationSettings
from slitcont.beam import SLIDING_TABLE, Slit, beam_model, sliding_compliance
from slitcont.continuation import continuation
from slitcont.scene import Scene, SceneError

T = 0.125
NH = "neo-hookean"


@pytest.fixture(scope="module")
def cells():
    from slitcont.continuum.cells import sliding_compliance as cell

    return {s: cell(s, density=8) for s in (0.6, 0.95)}


def test_table_is_what_the_cells_compute(cells):
    table = dict(SLIDING_TABLE)
    for s, r in cells.items():
        assert r["compliance"] == pytest.approx(table[s], rel=1e-5)
        assert r["closed"] == r["pairs"]                # the cut stays closed: it slides
        assert abs(r["extra_rotation"]) < 1e-4 * r["compliance"]


def test_cells_agree_with_the_independent_reference(cells):
    for s, r in cells.items():
        sec = SlitSection(cut=s, cells=40, half_length=2.0)
        lever = 2.0                                   # the cut to the loaded end, in W: no moment at the cut
        a = sec.lateral(10.0, lever, 1.0, bonded=True, penalty=1e7)
        b = sec.lateral(10.0, lever, 1.0, bonded=False, penalty=1e7)
        assert b[2].all()                             # closed
        ref = (b[0] - a[0]) + (b[1] - a[1]) * lever
        # both converge from below (1.513 and 9.48 at 40 cells; 1.522 and 9.58 at density 8)
        assert abs(r["compliance"] / ref - 1) < 0.02, (s, r["compliance"], ref)


def test_compliance_interpolates_and_has_its_limits():
    for s, f in SLIDING_TABLE:
        assert sliding_compliance(s) == pytest.approx(f, rel=1e-12)
    xs = np.linspace(0.02, 0.98, 97)
    fs = [sliding_compliance(x) for x in xs]
    assert all(b > a for a, b in zip(fs, fs[1:]))
    # below the table: s^4 (the parabolic shear stress vanishes at the edge); the table itself goes so
    assert sliding_compliance(0.01) == pytest.approx(SLIDING_TABLE[0][1] / 16, rel=1e-12)
    f1, f2 = dict(SLIDING_TABLE)[0.05], dict(SLIDING_TABLE)[0.1]
    assert 3.5 < math.log(f2 / f1) / math.log(2) < 4.6
    with pytest.raises(ValueError, match=r"s = 0.99 is out of range for the sliding compliance: allowed 0 < s <= 0.98"):
        sliding_compliance(0.99)


def _eps_b(model):
    pr = problem_of(model)
    st = ContinuationSettings(p_min=0.03, p_max=0.06, ds=0.002, ds_max=0.005)
    tr = continuation(pr, np.zeros(pr.n), 0.03, st, mode=(), stop=lambda s: s.kind == "branch_point")
    return tr.select("branch_point")[0].param


def test_rod_keeps_mid_height_and_slides_off_it():
    def rod(z, sliding):
        return beam_model(t=T, segments=40, slits=[Slit("right", z, 0.8)], material=NH, slit_sliding=sliding)

    # z = 0: the first mode's shear force vanishes at mid-height
    assert abs(_eps_b(rod(0.0, True)) - _eps_b(rod(0.0, False))) < 1e-9
    # z = -0.2: the sliding lowers eps_b by 4 %
    drop = _eps_b(rod(-0.2, True)) / _eps_b(rod(-0.2, False)) - 1
    assert -0.05 < drop < -0.03, drop


def test_energy_with_the_faces_held_is_the_rod_without_sliding():
    a = beam_model(t=T, segments=40, slits=[Slit("right", 0.1, 0.7)], slit_sliding=True, material=NH)
    b = beam_model(t=T, segments=40, slits=[Slit("right", 0.1, 0.7)], material=NH)
    pa, pb = problem_of(a), problem_of(b)
    names = pa.coord_names
    rng = np.random.default_rng(3)
    qb = 0.02 * rng.standard_normal(pb.n)
    for i in b.slit_coordinates(0):
        qb[i] = abs(qb[i])
    qa = np.zeros(pa.n)
    for i, n in enumerate(pb.coord_names):
        qa[names.index(n)] = qb[i]
    assert abs(pa.energy(qa, 0.05) - pb.energy(qb, 0.05)) < 1e-14
    j = a.layout.slit_nodes[0]
    qa[names.index(f"w_{j}")] = 1e-3                   # a sliding costs energy
    assert pa.energy(qa, 0.05) != pb.energy(qb, 0.05)
    # mirror: a left slit sliding is the mirror image
    left = problem_of(beam_model(t=T, segments=40, slits=[Slit("left", 0.1, 0.7)], slit_sliding=True,
                                 material=NH))
    mirror = np.array([-v if n.startswith(("u_", "phi_", "psi_", "w_")) else v for v, n in zip(qa, names)])
    assert abs(pa.energy(qa, 0.05) - left.energy(mirror, 0.05)) < 1e-14


@pytest.fixture(scope="module")
def continuum_off_mid():
    from slitcont.continuum.model import continuum_model
    from slitcont.continuum.statics import critical_strain

    m = continuum_model(T, [Slit("right", -0.2, 0.8)], density=4)
    P = m.problem()
    taus = tuple(sorted(int(m.layout.index[b, 0]) for f in m.mesh.faces for b in f.upper))
    # frictionless off mid-height the bifurcation is imperfect (the straight state bends slightly,
    # docs/continuum.md): its estimate; bonded, the intact beam's perfect one
    return (critical_strain(P, 0.045, 0.055, imperfect="estimate"),
            critical_strain(P, 0.045, 0.055, held=tuple(P.unilateral) + taus),
            critical_strain(continuum_model(T, [Slit("right", 0.0, 0.8)], density=4).problem(), 0.045, 0.055))


def test_continuum_buckling_off_mid_height_is_the_sliding(continuum_off_mid):
    sliding, bonded, mid = continuum_off_mid
    assert bonded == pytest.approx(mid, rel=1e-3)     # bonded faces: the intact beam (4e-4: the grading moves)
    assert sliding / bonded - 1 < -0.035              # frictionless: 4 % lower (0.04814 against 0.05021)
    rod = _eps_b(beam_model(t=T, segments=80, slits=[Slit("right", -0.2, 0.8)], material=NH, slit_sliding=True))
    assert abs(rod / sliding - 1) < 0.005, (rod, sliding)


def test_scene_key():
    base = {"name": "m", "model": {"kind": "beam", "t": 0.125, "segments": 20,
                                   "slits": [{"side": "right", "z": 0.1, "s": 0.99}]},
            "protocol": {"eps_max": 0.07}}
    with pytest.raises(SceneError, match=r"model\.slits\[0\]\.s = 0\.99 is out of range with model\.slit_sliding = "
                                         r"true: allowed s <= 0\.98"):
        Scene.from_dict(base, ["model.slit_sliding=true"])
    with pytest.raises(SceneError, match=r"model\.slit_sliding = \"yes\" is not a boolean"):
        Scene.from_dict(base, ["model.slit_sliding=yes"])
    sc = Scene.from_dict(base, ["model.slit_sliding=true", "model.slits.0.s=0.9"])
    assert sc.build_model().layout.slit_sliding is True
    assert Scene.from_dict(base).model.slit_sliding is False
