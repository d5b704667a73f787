"""The extremes of the slits themselves, each against a limit, a symmetry or a reference.

Complements ``tests/test_extremes.py`` (widths, clamps, steps) and ``tests/test_limits.py``
(hinge stiffness, vanishing slits). Every case gives a checked result or a clear status, never a
crash or a silent wrong answer. Beams are ``models/beam_s06.toml`` (t = 0.125, fibre law, 8 strips)
at N = 40 segments unless stated; walks are protocol analyses.

* Deep slits s = 0.98, 0.999: the snap that opens the slit happens at the s = 0.95 strain (deep
  cuts snap at an eps_o that does not depend on s, docs/beam.md) and lands 7 of 8 strips open;
  the last strip, whose pivot sits at e_8 -> t/2 (0.9996 t/2 at s = 0.999), then opens smoothly,
  later the deeper the cut: at 0.0571, 0.0749, 0.1012 for s = 0.95, 0.98, 0.999. So in the
  default window (eps_max = 0.1) the s = 0.999 beam ends 7/8 open (reported by
  ``open_fraction``, not flagged as an artefact); with eps_max = 0.12 every deep slit ends fully
  open, in the state ``rs``.
* Ten alternating slits (z = -0.45 ... 0.45, right at -0.45, s = 0.6): the layout is its own
  image under the half-turn x -> -x, z -> -z, so the left branch is the right one's image
  (slit k <-> 9 - k); both walks reach eps_max and come back; the slits that open are those on
  the tension side of the first buckling mode (right slits at |z| < 1/4, left ones beyond).
* N = 1000 segments (the allowed maximum): runs (~20 s), reports its stages, and eps_b is the
  N = 160 one corrected by the rod's c/N^2 with c within 2-4 (measured 2.97; 2.8 in docs).
* Truss with kappa_theta = 1e-8: the free hinge (kappa_theta = 0) to O(kappa_theta): the same
  states, switches and strains (kappa-independent), the open state at rest 4.9e-7 from the free
  hinge's stress-free state 2 lH / (1 + lH^2), linearly in kappa_theta.
* Every branch of a full analysis of the s = 0.98 beam satisfies ``slitcont.invariants``, the
  inertia recomputed from the Hessian, and the graph's degrees.
"""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
import reference_truss as ref

from slitcont.beam import buckling_strain, strip_law
from slitcont.invariants import branch_violations
from slitcont.pipeline import analyse
from slitcont.scene import SceneError, load_scene

BEAM = "models/beam_s06.toml"
TRUSS = "models/truss.toml"
N = 40
T = 0.125


def _scene(*overrides, path=BEAM):
    return load_scene(path, overrides=[f"model.segments={N}", "protocol.branches=right", *overrides])


def _walk(*overrides, path=BEAM):
    return analyse(_scene(*overrides, path=path), "protocol")


def _switches(res, walk=None):
    walks = res.protocol.switches if walk is None else [res.protocol.switches[walk]]
    return [(s["from"], s["to"], s["drive"], s["instability"], s["continuous"], s["eps"]) for w in walks for s in w]


def _state(res, label):
    (st,) = [s for s in res.transitions.states if s.label == label]
    return st


# ----------------------------------------------------------------------------- deep slits
DEEP = (0.95, 0.98, 0.999)
DEEP_MAX = 0.12  # above the s = 0.999 beam's full opening (0.1012)


@pytest.fixture(scope="module")
def deep():
    return {s: _walk(f"model.slits.0.s={s}", f"protocol.eps_max={DEEP_MAX}") for s in DEEP}


def _snap_open(res):
    """The up snaps that open strips and land in a real (not artefact) state: (eps, target)."""
    return [(e, _state(res, b)) for a, b, d, kind, cont, e in _switches(res)
            if d == "up" and kind == "slit_opening" and not cont and not _state(res, b).artefact]


def _full_opening(res):
    (e,) = [e for a, b, d, kind, cont, e in _switches(res) if d == "up" and b == "rs"]
    return e


@pytest.mark.parametrize("s", DEEP)
def test_a_deep_slit_ends_fully_open(deep, s):
    res = deep[s]
    assert res.failures == [] and res.scene.warnings() == ()
    top = [st for st in res.transitions.states if st.contains(DEEP_MAX) and st.direction == "right"]
    assert [st.label for st in top] == ["rs"]
    (rs,) = top
    assert rs.open_slits == [0] and np.allclose(rs.open_fraction, [[1.0, 1.0]], rtol=0, atol=0)
    assert not rs.artefact and rs.hi == pytest.approx(DEEP_MAX)
    # it is reached by a transition of the graph, from a real state, and left again on the way down
    into = [t for t in res.transitions.transitions if t.target == rs.id and t.drive == "up"]
    assert [t.instability for t in into] == ["slit_opening"]
    assert not next(st for st in res.transitions.states if st.id == into[0].source).artefact
    assert any(t.source == rs.id and t.drive == "down" for t in res.transitions.transitions)
    sw = _switches(res)
    assert sw[0][:4] == ("flat", sw[0][1], "up", "branch_point") and sw[-1][1] == "flat"


@pytest.mark.parametrize("s", DEEP[1:])
def test_a_deep_slit_snaps_open_where_the_s095_one_does(deep, s):
    """Deep cuts snap at an eps_o that does not depend on s; the snap lands 7 of 8 strips open."""
    ((e95, _),) = _snap_open(deep[0.95])
    ((eps_o, target),) = _snap_open(deep[s])
    assert abs(eps_o / e95 - 1) < 2e-3  # measured 4e-4 (s = 0.98) and 5e-4 (0.999)
    assert np.min(target.open_fraction) >= 7 / 8 and target.open_slits == [] and target.label == "rp"
    assert target.contains(eps_o) and target.lo < eps_o


def test_deep_slits_snap_later_and_open_fully_later_the_deeper_the_cut(deep):
    snaps = [_snap_open(deep[s])[0][0] for s in DEEP]
    full = [_full_opening(deep[s]) for s in DEEP]
    assert snaps == sorted(snaps)  # measured 0.055036, 0.055059, 0.055065
    assert full == sorted(full) and snaps[-1] < full[0]  # measured 0.0571, 0.0749, 0.1012
    # the last strip's pivot approaches the far edge t/2 as s -> 1: the full opening moves up with it
    e_last = [strip_law(T, s)[-1][0] for s in DEEP]
    assert e_last == sorted(e_last) and 0.999 * T / 2 < e_last[-1] < T / 2


def test_the_deepest_slit_is_seven_eighths_open_at_the_default_window_end(deep):
    """At s = 0.999 the full opening (0.1012) lies above eps_max = 0.1: the state there is partly
    open, and says so (the earlier report's "never fully opens" was the default window)."""
    res = deep[0.999]
    assert 0.1 < _full_opening(res) < 0.105
    (st,) = [st for st in res.transitions.states if st.contains(0.1) and st.direction == "right"]
    assert np.allclose(st.open_fraction, [[7 / 8, 7 / 8]], rtol=0, atol=1e-12) and not st.artefact
    assert st.open_slits == [] and st.hi == pytest.approx(_full_opening(res))
    # named partly open, never as a second closed state (it was ``rb.3``)
    assert st.label == "rp" and "rp" in res.transitions.summary()


# ----------------------------------------------------------------------------- ten alternating slits
TEN_Z = [round(-0.45 + 0.1 * k, 2) for k in range(10)]
TEN_SIDES = ["right" if k % 2 == 0 else "left" for k in range(10)]


@pytest.fixture(scope="module")
def ten():
    slits = ", ".join(f'{{side = "{sd}", z = {z}, s = 0.6}}' for sd, z in zip(TEN_SIDES, TEN_Z))
    return _walk(f"model.slits=[{slits}]", "protocol.branches=both")


def _mirror_label(label):
    d, _, rest = label.partition(":")
    bits, dot, n = rest.partition(".")
    return {"r": "l", "l": "r"}[d] + ":" + bits[::-1] + dot + n


def test_ten_slits_make_a_layout_that_is_its_own_half_turn(ten):
    sl = [(s.side, s.z, s.s) for s in ten.scene.model.slits]
    assert len(sl) == 10
    flip = {"right": "left", "left": "right"}
    assert sorted((flip[sd], -z, s) for sd, z, s in sl) == sorted(sl)


def test_ten_slits_reach_eps_max_on_both_branches_and_come_back(ten):
    assert ten.failures == []
    eps_max = ten.scene.protocol.eps_max
    assert [c["branch"] for c in ten.protocol.curves] == ["right", "left"]
    for i, curve in enumerate(ten.protocol.curves):
        assert max(curve["eps"]) == pytest.approx(eps_max, abs=1e-12)
        sw = _switches(ten, i)
        assert sw[0][:4] == ("flat", sw[0][1], "up", "branch_point") and sw[-1][1] == "flat"
        last_up = [s for s in sw if s[2] == "up"][-1]
        top = _state(ten, last_up[1])
        assert top.hi == pytest.approx(eps_max) and top.ends["hi"]["kind"] == "window"
        assert top.open_slits and not top.artefact


def test_ten_slits_open_on_the_tension_side_of_the_buckling_mode(ten):
    """Right-buckled, the first mode's curvature opens the right edge for |z| < 1/4 and the left one
    beyond; the two slits at the inflection points z = +-1/4 carry no moment and stay shut."""
    expected = [k for k, (sd, z) in enumerate(zip(TEN_SIDES, TEN_Z))
                if abs(abs(z) - 0.25) > 1e-9 and (sd == "right") == (abs(z) < 0.25)]
    assert expected == [1, 4, 6, 9]
    top = _state(ten, [s for s in _switches(ten, 0) if s[2] == "up"][-1][1])
    assert top.direction == "right" and top.open_slits == expected


def test_ten_slits_left_branch_is_the_half_turn_of_the_right_one(ten):
    right, left = _switches(ten, 0), _switches(ten, 1)
    assert [(_mirror_label(a) if a != "flat" else a, _mirror_label(b) if b != "flat" else b, *r)
            for a, b, *r in (s[:5] for s in right)] == [s[:5] for s in left]
    assert np.allclose([s[-1] for s in right], [s[-1] for s in left], rtol=0, atol=1e-9)
    for r in [s for s in ten.transitions.states if s.direction == "right"]:
        lft = _state(ten, _mirror_label(r.label))
        assert lft.open_slits == sorted(9 - k for k in r.open_slits)
        assert (lft.lo, lft.hi) == pytest.approx((r.lo, r.hi), abs=1e-9)
        # the located ends exactly; inside, the two walks store points up to 1.3e-6 apart in eps, so
        # the interpolated curves agree to their sampling error (measured 4.5e-7)
        for end in ("lo", "hi"):
            assert lft.ends[end]["x_m"] == pytest.approx(-r.ends[end]["x_m"], abs=1e-9)
        for eps in r.curve_eps[1:-1]:
            assert r.x_m_at(eps) > 0 and lft.x_m_at(eps) == pytest.approx(-r.x_m_at(eps), abs=2e-6)


# ----------------------------------------------------------------------------- N = 1000
@pytest.fixture(scope="module")
def fine():
    """Protocol walks up to eps_max = 0.05 (past eps_b, below the first strip opening 0.051) at
    N = 160 and 1000, with the stages the CLI's progress bar shows."""
    out = {}
    for n in (160, 1000):
        stages = []

        @contextlib.contextmanager
        def stage(name, stages=stages):
            stages.append(name)
            yield

        res = analyse(_scene(f"model.segments={n}", "protocol.eps_max=0.05"), "protocol", stage=stage)
        out[n] = (res, stages)
    return out


def _eps_b(res):
    (e,) = {round(s[-1], 12) for s in _switches(res) if s[3] == "branch_point"}
    return e


def test_a_thousand_segments_run_and_report_their_stages(fine):
    res, stages = fine[1000]
    assert res.failures == []
    (note,) = res.scene.warnings()   # the set-up time is announced before anything is computed
    assert note.startswith("model.segments = 1000 is fine but slow to set up: building and compiling the "
                           "model takes about 17 s of one core")
    assert res.problem.n > 3 * 1000
    assert stages == ["build the model", "compile the problem", "protocol analysis"]
    assert set(res.timings) == set(stages) and all(t > 0 for t in res.timings.values())
    assert [s[:5] for s in _switches(res)] == [("flat", "rb", "up", "branch_point", True),
                                             ("rb", "flat", "down", "branch_point", True)]


def test_more_than_a_thousand_segments_are_refused_with_the_reason():
    with pytest.raises(SceneError, match=r"model.segments = 1001 is out of range: allowed an integer "
                                         r"4 <= segments <= 1000 \(eps_b is converged to 3e-6 at 1000"):
        _scene("model.segments=1001")


def test_a_thousand_segments_converge_as_the_rods_second_order(fine, deep):
    e40, e160, e1000 = _eps_b(deep[0.95]), _eps_b(fine[160][0]), _eps_b(fine[1000][0])
    assert e40 < e160 < e1000 < buckling_strain(T)
    # eps_b(N) = eps_b (1 - c/N^2): c from N = 160 and 1000 (measured 2.97; docs: ~2.8)
    c = (1 - e160 / e1000) / (1 / 160 ** 2 - 1 / 1000 ** 2)
    assert 2.0 < c < 4.0
    # the Richardson limit of N = 40 and 160 is the continuum buckling strain (measured 7.6e-8 apart),
    # and N = 1000 lies below both by its own c/N^2 (measured 2.9e-6 and 3.0e-6)
    limit = e160 + (e160 - e40) / 15
    assert abs(1 - limit / buckling_strain(T)) < 5e-7
    assert 0 < 1 - e1000 / limit < 4.0 / 1000 ** 2
    assert 0 < 1 - e1000 / buckling_strain(T) < 4.0 / 1000 ** 2


# ----------------------------------------------------------------------------- nearly free slit hinge
@pytest.fixture(scope="module")
def hinges():
    return {k: analyse(load_scene(TRUSS, overrides=[f"model.kappa_theta={k}"]), "protocol")
            for k in ("0", "1e-8", "1e-6")}


def test_a_nearly_free_hinge_has_the_free_hinges_states_and_strains(hinges):
    free, soft = hinges["0"], hinges["1e-8"]
    assert free.failures == [] and soft.failures == []
    assert [s[:5] for s in _switches(soft)] == [s[:5] for s in _switches(free)]
    # eps_b (closed slit) and eps_o (zero contact moment at theta = 0) do not depend on kappa_theta
    assert np.allclose([s[-1] for s in _switches(soft)], [s[-1] for s in _switches(free)], rtol=0, atol=1e-12)
    (eps_o,) = [s[-1] for s in _switches(soft) if s[3] == "slit_opening"]
    assert eps_o == pytest.approx(ref.opening_strain(kappa_alpha=0.048, kappa_theta=1e-8), abs=1e-8)
    assert [s[-1] for s in _switches(soft) if s[3] == "branch_point"] == pytest.approx([ref.eps_b(0.048)] * 3,
                                                                                       abs=1e-10)
    key = [(s.label, s.open_slits, s.ends["lo"]["kind"], s.ends["hi"]["kind"]) for s in soft.transitions.states]
    assert key == [(s.label, s.open_slits, s.ends["lo"]["kind"], s.ends["hi"]["kind"])
                   for s in free.transitions.states]
    for a, b in zip(soft.transitions.states, free.transitions.states):
        assert (a.lo, a.hi) == pytest.approx((b.lo, b.hi), abs=1e-12)
    # the free hinge never recloses: the snapped state stays stable down to the rest strain
    assert _state(soft, "rs").lo == 0.0 and _state(soft, "rs").ends["lo"]["kind"] == "window"


def test_a_nearly_free_hinge_rests_open_within_o_kappa_of_the_free_one(hinges):
    lH = 0.125
    x_free = 2 * lH / (1 + lH ** 2)  # the free hinge's second stress-free state (tests/test_limits.py)
    x = {k: _state(res, "rs").ends["lo"]["x_m"] for k, res in hinges.items()}
    assert x["0"] == pytest.approx(x_free, abs=1e-12)
    # linear response: x(kappa) = x_free - 49.1 kappa (measured 4.91e-7 at 1e-8, 4.91e-5 at 1e-6)
    slopes = [(x_free - x[k]) / float(k) for k in ("1e-8", "1e-6")]
    assert 40 < slopes[0] < 60 and abs(slopes[1] / slopes[0] - 1) < 1e-2
    assert 0 < x_free - x["1e-8"] < 1e-6


# ----------------------------------------------------------------------------- invariants of a full analysis
@pytest.fixture(scope="module")
def deep_full():
    return analyse(_scene("model.slits.0.s=0.98"), "full")


def test_every_branch_of_a_deep_slit_satisfies_the_invariants(deep_full):
    assert deep_full.failures == []
    branches = deep_full.exploration.branches
    assert len(branches) > 10
    for br in branches:
        assert branch_violations(br) == [], br


def test_every_stability_verdict_is_the_hessians_inertia(deep_full):
    """n_unstable is the number of negative eigenvalues of the Hessian on the mode's free
    coordinates; ``stable`` means none and an admissible point. Rows where the smallest scaled
    eigenvalue is below 1e-8 (at singular points) are not decided by the inertia and are skipped."""
    prob = deep_full.problem
    checked = skipped = 0
    for br in deep_full.exploration.branches:
        closed = [i for i in prob.unilateral if i not in br.mode]
        free = np.array([i for i in range(prob.n) if i not in closed])
        for i in range(len(br)):
            H = prob.hessian(br.state[i], br.param[i]).toarray()[np.ix_(free, free)]
            d = 1 / np.sqrt(np.abs(np.diag(H)))
            w = np.linalg.eigvalsh(H * d[:, None] * d[None, :])
            if np.min(np.abs(w)) < 1e-8:
                skipped += 1
                continue
            checked += 1
            assert br.n_unstable[i] >= 0 and br.n_unstable[i] == np.count_nonzero(w < 0), (br, i)
            if br.stable[i]:
                assert br.admissible[i] and np.all(w > 0)
    assert checked > 100 and skipped < checked / 10  # measured 157 checked (65 unstable), 10 skipped


def test_the_graph_of_a_deep_slit_has_the_degrees_of_its_nodes(deep_full):
    g = deep_full.graph
    lo, hi = deep_full.scene.protocol.eps_min, deep_full.scene.protocol.eps_max
    # trace_inadmissible is off: of the four half-branches at a slit event the two admissible remain
    expected = {"branch_point": 4, "fold": 2, "slit_opening": 2, "slit_closing": 2, "endpoint": 1}
    kinds = {p.kind for p in g.points}
    assert {"branch_point", "fold", "slit_opening", "endpoint"} <= kinds <= set(expected)
    by_id = {p.id: p for p in g.points}
    for p in g.points:
        deg = expected[p.kind]
        if p.kind != "endpoint" and min(abs(p.eps - lo), abs(p.eps - hi)) < 1e-9:
            deg //= 2
        assert g.degree(p.id) == deg, p
    for b in g.branches:
        assert abs(b.eps[0] - by_id[b.start].eps) < 1e-12 and abs(b.eps[-1] - by_id[b.end].eps) < 1e-12
        assert len(set(b.n_unstable[1:-1])) <= 1, "stability changes inside a segment"
