"""Property-based tests: the beam's symmetries and the engine's invariants over random slit layouts.

Random valid beams on ``models/beam_s06.toml`` (the rod tier: fibre law, 8 strips, shear): 1-3
slits, each right or left, at a height ``z`` with a depth ``s`` in 0.3-0.95 (a right and a left slit
may share a height, leaving a ligament), a width ``t`` in 0.08-0.16 and ``N`` = 20, 22 or 24
segments; the window is ``[0.001, 1.8 eps_b(t)]`` (continuum buckling strain), wide enough for the
openings of central slits. Every beam is analysed as it is and as its three images, each with a
protocol analysis of both buckled branches (``protocol.branches = "both"``):

* mirror ``x -> -x``: every slit's side flipped. The right branch of one is the left branch of the
  other, ``x_m -> -x_m``, labels ``r <-> l``, the same regime (``slitcont.regimes.classify``).
* top-down ``y -> 1 - y`` (the beam is clamped at both ends): every ``z -> -z``. Same branches,
  same ``x_m``, same labels and regimes; the grid is the reflected one (asserted: the segments per
  interval come out reversed).
* point reflection: both at once.

Each symmetry is checked twice per beam (the beam and its image, and the two other images, which
are images of each other): the switches of every walk (from, to, drive, instability, continuous,
protocol choice, and the strain of every branch point, opening, closing and fold), the regime's
slit events, the states (direction, open slits, stable range, artefact flag, ``x_m`` at both ends),
``x_m`` before and after every transition, the multistability profile, and the equilibria
themselves: at the middle point of every branch computed, Newton (to a residual of 1e-14) in the
same mode at the same strain, from the image's nearest stored point, must give the image ``x_m``
and the same energy.

Tolerances, against what was measured on these beams (the discretisations of a beam and its
images are the same up to the order of the coordinates, so they agree to round-off and to the
engine's location tolerance):

* strains 1e-8: measured at most 3e-12 (a branch point is located to ``location_tol`` = 1e-10;
  mirror images with the same ``z``, 2e-14);
* stored ``x_m`` of located points 1e-6 (measured 9e-14; a stored point is converged to
  ``newton_tol`` only, which leaves ``x_m`` 1.5e-7 from the polished value next to a branch point);
* polished equilibria: ``x_m`` 1e-9 (measured 7e-15), energy 1e-13 (measured 3e-17, in E t L).

A different grid moves the strains by 1e-4 (below), so no broken symmetry hides in these.

**Heights anywhere** (``z = (k + d)/N``, integer ``k``, ``|d| <= 1/2``; ``z = 0`` exactly in the middle
cell; ``N`` even, so that mid-length is a node of the uniform grid). Halfway between two nodes the
segments per interval between the clamps, the mid-length node and the slits are a tie of two
remainders of 1/2; ``slitcont.beam.proportional_counts`` breaks it the same way for ``z`` and ``-z``
(the counts of the image are the reversed counts). It did not: at ``t = 0.12``, ``N = 20``, a right and a
left slit of depth 0.6 at ``z = 0.175, 0.35`` got (10, 4, 3, 3) segments and the image (3, 4, 3, 10),
and the cooperative opening strains 0.075881 of the two differed by 9.4e-4 (1.2 %); at ``z = 0.075,
0.3`` by 2.2e-4. Both are explicit examples below.

**Depths up to 0.95.** Deeper slits open strip by strip; the protocol analysis identified a landing on
a partly open branch with the closed state in one image only. ``N = 22``, ``t = 0.11754733416360591``,
a right slit ``z = 0.08871719748524703``, ``s = 0.8549192610693039`` and a left slit ``z =
-0.1377042712805478``, ``s = 0.8836192133954366``: on the left branch the landing at eps = 0.0612222 (7
of the 8 strips of slit 1 open, ``x_m = -0.1197``) was merged into the closed state (``x_m = -0.0924``
there), giving ``l:00.2`` on [0.0408488, 0.0648526] whose curve alternated between the two branches,
while the image got ``l:00`` [0.0408488, 0.0648526] and ``l:00.2`` [0.058907, 0.0612222] apart, as the
equilibria are. (``slitcont.quasistatic._same_state`` tracked the landing in the mode of the nearest
stored leg, 3 open strips, and Newton converged onto the closed branch; it now refuses to track
across openings that differ by more than the opening resolution.) An explicit example below.

Invariants, at every point of every branch the protocol analysis computes (each continuation it
runs is recorded: the walk's legs and its one-step probes of candidate continuations):
:func:`slitcont.invariants.branch_violations` (residual on the free coordinates, closed
coordinates at 0, complementarity at admissible points, three-way stability consistent with the
unstable count, the count changing only across located folds and branch points, located special
points), and the unstable count and stability against an independent dense eigen-decomposition of
the Hessian on the mode's free coordinates (Jacobi scaled) at every point where its smallest
eigenvalue is clear of zero (above 1e-10, a thousand times the decomposition's round-off; 9.8e-9
was measured one step before a branch point). The others (measured: |eigenvalue| 1e-16 - 3e-13,
about a tenth of the points, most of them the one-step probes) must be located folds or branch
points or starts on one, and not marked stable.

Cost: each image is a new structure (the sides and slit nodes decide it): 0.7 s to build and
compile on one core, 0.5-2 s to analyse, 0.3 s to check. One test runs all checks so that the four
analyses of a beam serve all of them: 4 explicit beams and 6 drawn ones.
"""

from __future__ import annotations

import functools
from unittest import mock

import numpy as np
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

from slitcont import quasistatic
from slitcont.beam import buckling_strain
from slitcont.invariants import branch_violations
from slitcont.pipeline import analyse
from slitcont.regimes import classify
from slitcont.relax import newton_in_mode
from slitcont.scene import load_scene

BEAM = "models/beam_s06.toml"
SEGMENTS = (20, 22, 24)
T_RANGE = (0.08, 0.16)
S_RANGE = (0.3, 0.95)
CELL_OFFSET = 0.5      # |d| of z = (k + d)/N: anywhere in the cell
WINDOW = 1.8           # eps_max / eps_b(t)
TOL_EPS = 1e-8         # switching strains, stable ranges (measured: <= 3e-12)
TOL_XM_STORED = 1e-6   # x_m of stored located points: state ends, before and after jumps (measured: <= 9e-14)
POLISH = 1e-14         # residual to which the compared equilibria are polished
TOL_XM = 1e-9          # x_m of polished image equilibria (measured: <= 7e-15)
TOL_ENERGY = 1e-13     # their energies, units E t L (measured: <= 3e-17)
REGULAR = 1e-10        # smallest |eigenvalue| of the Jacobi-scaled Hessian at a point where inertia is compared
EXAMPLES = 6

# A beam: (segments, t, ((side, z, s), ...)), hashable, so that each analysis runs once.
Spec = tuple


# ----------------------------------------------------------------------------- the beams
@st.composite
def beams(draw) -> Spec:
    n = draw(st.sampled_from(SEGMENTS))
    t = draw(st.floats(*T_RANGE))
    k_max = n // 2 - 1  # the cell next to a clamp
    count = draw(st.integers(1, 3))
    cells = draw(st.lists(st.integers(-k_max, k_max), min_size=count, max_size=count))
    slits = []
    for k in sorted(set(cells)):
        d = 0.0 if k == 0 else draw(st.floats(-CELL_OFFSET, CELL_OFFSET))
        z = (k + d) / n
        if cells.count(k) == 1:
            slits.append((draw(st.sampled_from(["right", "left"])), z, draw(st.floats(*S_RANGE))))
        else:
            # a right and a left slit at one height: their depths leave a ligament (s_r + s_l < 1)
            s_r = draw(st.floats(S_RANGE[0], 0.6))
            s_l = draw(st.floats(S_RANGE[0], 0.95 - s_r))
            slits += [("right", z, s_r), ("left", z, s_l)]
    order = draw(st.permutations(range(len(slits))))
    return n, t, tuple(slits[i] for i in order)


def mirror(spec: Spec) -> Spec:
    n, t, slits = spec
    return n, t, tuple(({"right": "left", "left": "right"}[a], z, s) for a, z, s in slits)


def top_down(spec: Spec) -> Spec:
    n, t, slits = spec
    return n, t, tuple((a, -z + 0.0, s) for a, z, s in slits)


def point_reflection(spec: Spec) -> Spec:
    return mirror(top_down(spec))


def scene(spec: Spec):
    n, t, slits = spec
    table = ", ".join(f'{{side = "{a}", z = {z!r}, s = {s!r}}}' for a, z, s in slits)
    return load_scene(BEAM, overrides=[f"model.segments={n}", f"model.t={t!r}", f"model.slits=[{table}]",
                                       "protocol.branches=both",
                                       f"protocol.eps_max={round(WINDOW * buckling_strain(t), 6)!r}"])


# ----------------------------------------------------------------------------- one analysis
def _inertia(problem, br) -> tuple[list[str], int, int]:
    """The branch's unstable count and stability against a dense eigen-decomposition of the Hessian
    on its mode's free coordinates: ``(violations, points compared, points next to a singular one)``."""
    uni = list(problem.unilateral)
    free = np.array([i for i in range(problem.n) if i not in uni or i in br.mode], dtype=int)
    bad, compared, singular = [], 0, 0
    for k in range(len(br)):
        H = problem.hessian(br.state[k], br.param[k]).toarray()[np.ix_(free, free)]
        d = 1.0 / np.sqrt(np.abs(np.diag(H)))
        w = np.linalg.eigvalsh(H * d[:, None] * d[None, :])
        if np.min(np.abs(w)) <= REGULAR:
            # a singular point: a located fold or branch point, or the start of a branch leaving one;
            # never a strict minimum
            singular += 1
            at = {s.kind for s in br.special_points if s.index == k}
            if br.stable[k] or not (at & {"fold", "branch_point"} or k == 0):
                bad.append(f"{br!r} row {k} (eps = {br.param[k]:.10g}): a singular Hessian (smallest "
                           f"|eigenvalue| {np.min(np.abs(w)):.1e}) at {sorted(at) or 'a regular point'}, "
                           f"stability {br.stability[k]}")
            continue
        compared += 1
        neg = int(np.count_nonzero(w < 0))
        if br.n_unstable[k] != neg or bool(br.stable[k]) != (neg == 0):
            bad.append(f"{br!r} row {k} (eps = {br.param[k]:.10g}): n_unstable {br.n_unstable[k]}, stable "
                       f"{bool(br.stable[k])}, but {neg} negative eigenvalue(s) (smallest {w[0]:.3e})")
    return bad, compared, singular


@functools.cache
def walk(spec: Spec):
    """The protocol analysis of a beam and the invariant report of every branch it computed."""
    recorded = []
    run = quasistatic.continuation

    def recording(*args, **kwargs):
        br = run(*args, **kwargs)
        recorded.append(br)
        return br

    with mock.patch.object(quasistatic, "continuation", recording):
        res = analyse(scene(spec), "protocol")
    violations, compared, singular, points, legs = [], 0, 0, 0, []
    names, xm = list(res.problem.coord_names), list(res.problem.output_names).index("x_m")
    for br in recorded:
        if len(br) == 0:
            continue  # a probe whose start did not converge: no point to check
        points += len(br)
        legs.append((frozenset(names[i] for i in br.mode), br.param.copy(), br.state.copy(),
                     np.array([res.problem.output_vector(br.state[k], br.param[k])[xm] for k in range(len(br))]),
                     br.energy.copy()))
        violations += [f"{br!r}: {v}" for v in branch_violations(br)]
        bad, c, s = _inertia(res.problem, br)
        violations += bad
        compared, singular = compared + c, singular + s
    return res, {"violations": violations, "branches": len(recorded), "points": points, "compared": compared,
                 "singular": singular, "legs": legs}


# ----------------------------------------------------------------------------- comparisons
_SWAP = {"right": "left", "left": "right", "none": "none"}


def _label(label: str, flip: bool) -> str:
    if flip and label[:1] in ("r", "l"):
        return {"r": "l", "l": "r"}[label[0]] + label[1:]
    return label


def _walks(res) -> dict[str, list[dict]]:
    return {c["branch"]: sw for c, sw in zip(res.protocol.curves, res.protocol.switches)}


def assert_images(a: Spec, b: Spec, flip: bool) -> None:
    """``b`` is the image of ``a`` under a symmetry that flips x (``flip``) or keeps it."""
    (ra, _), (rb, _) = walk(a), walk(b)
    assert ra.failures == [] and rb.failures == []
    sign = -1.0 if flip else 1.0
    # the grids are images of each other (mirror: the same; top-down: reversed)
    la, lb = ra.model.layout, rb.model.layout
    same_z = all(za == zb for (_, za, _), (_, zb, _) in zip(a[2], b[2]))
    assert lb.counts == (la.counts if same_z else la.counts[::-1])
    wa, wb = _walks(ra), _walks(rb)
    assert set(wa) == set(wb) == {"right", "left"}
    for branch, seq in wa.items():
        other = wb[_SWAP[branch] if flip else branch]
        # every walk buckles: it leaves the straight state at a branch point on the way up
        assert (seq[0]["from"], seq[0]["drive"], seq[0]["instability"]) == ("flat", "up", "branch_point"), seq
        assert [(_label(s["from"], flip), _label(s["to"], flip), s["drive"], s["instability"], s["continuous"],
                 s["protocol_choice"]) for s in seq] == \
               [(s["from"], s["to"], s["drive"], s["instability"], s["continuous"], s["protocol_choice"])
                for s in other]
        assert np.max(np.abs([s["eps"] - o["eps"] for s, o in zip(seq, other)])) <= TOL_EPS
        # the regime (the paper's labels) and its slit events
        ga, gb = classify(ra, branch), classify(rb, _SWAP[branch] if flip else branch)
        assert ga.label == gb.label and ga.label is not None
        assert [(e.drive, e.opened, e.closed, e.snap) for e in ga.events] == \
               [(e.drive, e.opened, e.closed, e.snap) for e in gb.events]
        assert all(abs(x.eps - y.eps) <= TOL_EPS for x, y in zip(ga.events, gb.events))
    # the states: direction (mirrored), open slits, stable range, x_m at its ends
    def key(s, swap=False):
        return (_SWAP[s.direction] if swap else s.direction, tuple(s.open_slits), round(s.lo, 6), round(s.hi, 6))

    sa = sorted(ra.transitions.states, key=lambda s: key(s, flip))
    sb = sorted(rb.transitions.states, key=key)
    assert len(sa) == len(sb)
    for x, y in zip(sa, sb):
        assert (_SWAP[x.direction] if flip else x.direction, x.open_slits) == (y.direction, y.open_slits)
        assert abs(x.lo - y.lo) <= TOL_EPS and abs(x.hi - y.hi) <= TOL_EPS
        assert bool(x.artefact) == bool(y.artefact)  # the reason names the neighbour, by its label
        # x_m at the ends (located points; inside, assert_equilibria_are_images compares equilibria)
        assert abs(sign * x.curve_x_m[0] - y.curve_x_m[0]) <= TOL_XM_STORED
        assert abs(sign * x.curve_x_m[-1] - y.curve_x_m[-1]) <= TOL_XM_STORED
    # the jumps: x_m before and after every transition
    ta = sorted(((t.drive, t.instability, round(t.eps, 6), sign * t.x_m_before, sign * t.x_m_after)
                 for t in ra.transitions.transitions), key=lambda r: r[:3] + (round(r[3], 4),))
    tb = sorted(((t.drive, t.instability, round(t.eps, 6), t.x_m_before, t.x_m_after)
                 for t in rb.transitions.transitions), key=lambda r: r[:3] + (round(r[3], 4),))
    assert [r[:3] for r in ta] == [r[:3] for r in tb]
    dx = np.abs(np.array([r[3:] for r in ta]) - np.array([r[3:] for r in tb]))
    assert np.max(dx) <= TOL_XM_STORED
    # the multistability profile
    pa, pb = ra.transitions.multistability["profile"], rb.transitions.multistability["profile"]
    assert [p["count"] for p in pa] == [p["count"] for p in pb]
    assert np.allclose([[p["lo"], p["hi"]] for p in pa], [[p["lo"], p["hi"]] for p in pb], rtol=0, atol=TOL_EPS)


def _polish(problem, q, eps: float, mode) -> tuple[np.ndarray, str]:
    """Newton in ``mode`` to :data:`POLISH`: ``"polished"``; ``"singular"`` at a point with a zero
    eigenvalue (a leg of three points whose middle is a located fold: Newton cannot reach 1e-14
    there, or reaches one of two equilibria ~1e-7 apart in x_m; no comparison to 1e-9), or where it
    cannot get there from a stored point already at 1e-12 in its free residual; ``"failed"``
    otherwise."""
    free = [i for i in range(problem.n) if i not in problem.unilateral or i in mode]
    qp, ok = newton_in_mode(problem, q, eps, mode, tol=POLISH)
    if not ok:
        return q, "singular" if np.max(np.abs(problem.residual(q, eps)[free])) <= 1e-12 else "failed"
    # at a fold two equilibria lie within ~sqrt(residual) of each other: polishing may reach either
    w = np.abs(np.linalg.eigvalsh(problem.hessian(qp, eps).toarray()[np.ix_(free, free)]))
    return qp, "singular" if w.min() <= 1e-9 * w.max() else "polished"


def assert_equilibria_are_images(a: Spec, b: Spec, flip: bool) -> None:
    """Every branch ``a``'s analysis computed has its image among ``b``'s equilibria: at the middle
    point of each branch of three points or more, Newton in the same mode at the same strain, started
    from ``b``'s nearest stored point, gives ``x_m -> -x_m`` (``flip``) or ``x_m`` and the same energy.
    (Stored curves cannot be compared point by point: round-off can make two images' continuations
    step differently, and interpolating x_m between different points differs by up to 1e-4.)"""
    (ra, pa), (rb, pb) = walk(a), walk(b)
    prob = rb.problem
    index = {n: i for i, n in enumerate(prob.coord_names)}
    index_a = {n: i for i, n in enumerate(ra.problem.coord_names)}
    xm_a = list(ra.problem.output_names).index("x_m")
    xm = list(prob.output_names).index("x_m")
    sign = -1.0 if flip else 1.0
    compared = 0
    for mode, eps, q, x, energy in pa["legs"]:
        if len(eps) < 3:
            continue
        others = [leg for leg in pb["legs"] if leg[0] == mode]
        assert others, f"no branch of {b} in the mode {sorted(mode)}"
        mode_b = tuple(sorted(index[n] for n in mode))
        for k in (len(eps) // 2,):
            # both equilibria polished to round-off: the stored ones are converged to the engine's
            # newton_tol, which near a branch point leaves x_m uncertain by ~1e-7
            qa, how = _polish(ra.problem, q[k], float(eps[k]), tuple(sorted(index_a[n] for n in mode)))
            assert how != "failed", f"Newton failed at eps = {eps[k]:.10g} in {a}, mode {sorted(mode)}"
            if how == "singular":
                continue
            target = sign * ra.problem.output_vector(qa, float(eps[k]))[xm_a]
            # the nearest stored point of the image in the (eps, x_m) plane
            _, leg, j = min((10 * abs(o[1][i] - eps[k]) + abs(o[3][i] - target), n, i)
                            for n, o in enumerate(others) for i in range(len(o[1])))
            qb, how = _polish(prob, others[leg][2][j], float(eps[k]), mode_b)
            assert how != "failed", f"Newton failed at eps = {eps[k]:.10g} in {b}, mode {sorted(mode)}"
            if how == "singular":
                continue
            xb = prob.output_vector(qb, float(eps[k]))[xm]
            assert abs(xb - target) <= TOL_XM, (a, b, float(eps[k]), sorted(mode), float(target), float(xb))
            ea, eb = ra.problem.energy(qa, float(eps[k])), prob.energy(qb, float(eps[k]))
            assert abs(ea - eb) <= TOL_ENERGY, (a, b, float(eps[k]), ea, eb)
            compared += 1
    assert compared >= 4


# ----------------------------------------------------------------------------- the test
def assert_invariants(spec: Spec) -> None:
    res, report = walk(spec)
    assert res.failures == [], spec
    assert report["violations"] == [], (spec, report["violations"])
    # not vacuous: the walks computed branches, and most of their points were compared with the
    # eigenvalues (the others are folds, branch points and starts on them)
    assert report["branches"] >= 10 and report["compared"] >= 0.75 * report["points"], (spec, report["points"],
                                                                                        report["compared"])


# one test for all four checks: each beam costs four compilations and four analyses, shared by them
@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
          phases=[Phase.explicit, Phase.generate], suppress_health_check=[HealthCheck.too_slow])
# a right and a left slit at mid-length: on the right branch the deep right one snaps open, on the
# left branch the shallow left one opens (its walk is not the mirror of the right branch's)
@example(spec=(20, 0.12, (("right", 0.0, 0.6), ("left", 0.0, 0.3))))
# three slits: a snap, then a smooth opening and closing of a third slit on the left branch
@example(spec=(24, 0.12, (("right", 0.0, 0.7), ("left", 3.2 / 24, 0.6), ("right", -8.1 / 24, 0.5))))
# halfway between grid nodes: the segment allocation of the images used to differ (1.2 % in eps_o)
@example(spec=(20, 0.12, (("right", 0.175, 0.6), ("left", 0.35, 0.6))))
# deep slits opening strip by strip: a landing used to be merged into the closed state in one image
@example(spec=(22, 0.11754733416360591, (("right", 0.08871719748524703, 0.8549192610693039),
                                         ("left", -0.1377042712805478, 0.8836192133954366))))
# three left slits: a slit closing whose value was at round-off at the start of a step was located
# there and recorded as a second point with step 0 (a branch of two identical points)
@example(spec=(22, 0.09403608607556596, (("left", 0.46015817590091507, 0.752),
                                         ("left", 0.06437682477658363, 0.6492440377874262),
                                         ("left", -0.09103601335104217, 0.38))))
@given(spec=beams())
def test_a_beam_and_its_three_images(spec):
    images = {"mirror": mirror(spec), "top_down": top_down(spec), "point_reflection": point_reflection(spec)}
    for s in (spec, *images.values()):
        assert_invariants(s)
    # each symmetry twice: the beam and its image, and the other two images (images of each other)
    for name, pair in (("mirror", (spec, images["mirror"])),
                       ("mirror", (images["top_down"], images["point_reflection"])),
                       ("top_down", (spec, images["top_down"])),
                       ("top_down", (images["mirror"], images["point_reflection"])),
                       ("point_reflection", (spec, images["point_reflection"])),
                       ("point_reflection", (images["mirror"], images["top_down"]))):
        flip = name != "top_down"
        assert_images(*pair, flip)
        assert_equilibria_are_images(*pair, flip)
