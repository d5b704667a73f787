"""The single-slit continuum beam explored through its pair-by-pair opening (coarse mesh): every branch
checked (residuals, complementarity at every admissible point, stability verdicts), the snap read
off the graph, and the faces' tangential sliding on the snapped states against the element size.
Full resolution in benchmarks/bench_continuum.py."""

from __future__ import annotations

import numpy as np
import pytest

from slitcont import ContinuationSettings
from slitcont.beam import Imperfection, Slit
from slitcont.continuum.analysis import slit_strains
from slitcont.continuum.model import continuum_model
from slitcont.explore import explore
from slitcont.graph import BifurcationGraph
from slitcont.invariants import branch_violations

_TANGENT = "tangents are not unit vectors"


def check_continuum_branch(br) -> None:
    """:func:`slitcont.invariants.check_branch`, with two readings of the engine's own:

    - the tangents' norm weighs the mode's free coordinates (checked here in that norm whatever
      ``invariants`` does: on a closed mode with many contact pairs the two norms differ by 0.5 %);
    - at a located slit event the changing pair's multiplier (or gap) is zero to the location
      tolerance, its sign the location error's, and the engine does not judge admissibility by it
      (``invariants`` does): there it is checked to be at round-off instead; the branch that starts
      there carries that location error in its first point's residual.
    """
    events = {s.index: s.coordinate for s in br.special_points if s.kind in ("slit_opening", "slit_closing")}
    prob = br.problem
    uni = list(prob.unilateral)
    bad = []
    for b in branch_violations(br):
        if b.startswith(_TANGENT):
            continue
        if b.startswith("row 0 ") and ": residual " in b and getattr(br, "origin", "") in ("slit_opening",
                                                                                           "slit_closing"):
            # a branch started at an event: the pair that changed mode carries the event's location
            # error (its multiplier ~1e-11), the rest solves to the Newton tolerance
            F = prob.residual(br.state[0], br.param[0])
            others = np.setdiff1d(np.arange(prob.n), uni)
            assert np.max(np.abs(F[others])) < 1e-11 and np.max(np.abs(F[list(br.mode)])) < 1e-9, b
            continue
        head, _, tail = b.partition(" is marked admissible but violates complementarity at ")
        if tail and head.startswith("row "):
            row = int(head.split()[1])
            if row in events and tail == f"[{events[row]}]":
                j = events[row]
                value = br.state[row, j] if j in br.mode else br.problem.residual(br.state[row], br.param[row])[j]
                assert abs(value) < 1e-9, (row, value)
                continue
        bad.append(b)
    assert not bad, f"{br!r}: {bad}"
    st = br.settings
    closed = [i for i in prob.unilateral if i not in br.mode]
    nf = prob.n - len(closed)
    wq, wp = (1 - st.param_weight) / nf, st.param_weight
    norms = np.sqrt(wq * np.sum(br.tangent[:, :-1] ** 2, axis=1) + wp * br.tangent[:, -1] ** 2)
    assert np.max(np.abs(norms - 1)) < 1e-10


@pytest.fixture(scope="module")
def explored():
    model = continuum_model(0.125, [Slit("right", 0.0, 0.6)], density=2, imperfection=Imperfection("force", 1e-5))
    P = model.problem()
    st = ContinuationSettings(p_min=0.001, p_max=0.064, ds=0.004, ds_max=0.008, trace_inadmissible=False)
    ex = explore(P, np.zeros(P.n), 0.001, st, max_branches=200)
    return model, ex, BifurcationGraph.from_exploration(ex)


def test_every_branch_satisfies_the_invariants(explored):
    """Residual, complementarity (open gaps >= 0, closed pairs' contact forces >= 0) at every admissible
    point, three-way stability consistent with the unstable counts, located events."""
    model, ex, _ = explored
    assert not ex.failures, ex.failures
    assert len(ex.branches) > 2 * len(model.unilateral) - 4      # about two half-branches per pair
    for br in ex.branches:
        check_continuum_branch(br)
        uni = list(br.problem.unilateral)
        ok = br.admissible.copy()
        ok[[s.index for s in br.special_points if s.kind in ("slit_opening", "slit_closing")]] = False
        opened = [uni.index(i) for i in br.mode]
        closed = [k for k in range(len(uni)) if uni[k] not in br.mode]
        gaps = br.state[:, uni]
        assert np.all(gaps[ok][:, opened] >= -1e-9 * 0.1)
        assert np.all(br.multipliers[ok][:, closed] >= -1e-9 * 1e-3)


def test_the_slit_snaps_open_and_closed(explored):
    """The mouth opens first, a few pairs open smoothly, then the stable path ends (the snap) before the
    slit is fully open; the fully open branch folds lower (hysteresis)."""
    model, _, g = explored
    r = slit_strains(g)
    assert r.regime == "snap", r
    assert r.pairs == len(model.unilateral)
    assert 0 < r.pairs_open_at_o < r.pairs
    assert 0.05 < r.eps_first < r.eps_o < 0.062
    assert r.eps_c < r.eps_o and r.eps_c > 0.04
    assert r.x_m_after > 1.5 * r.x_m_before          # the jump to the open branch
    crit = g.critical_strains()
    assert any(abs(e - r.eps_o) < 1e-9 for e in crit["eps_o"] + crit["eps_c"])
    assert any(abs(e - r.eps_c) < 1e-9 for e in crit["eps_c"])


def _tau(model, q):
    """Sliding ``tau`` of every pair of the slit (the upper node's tangential offset on the lower face)."""
    f = model.mesh.faces[0]
    return np.append(q, 0.0)[model.layout.index[f.upper, 0]]


def test_sliding_of_the_faces(explored):
    """Node-to-node contact needs the faces to slide little where they touch: on every stable admissible
    state the pairs in contact slide far less than the smallest element along the face, and so does the
    pair that opens or closes at each event. An open pair's tau is no contact sliding but the geometry of
    the opening (about -r theta^2 / 2 at distance r from the tip): on the snapped (fully open) branch it
    stays below an element up to x_m ~ 0.11, above the snap's landing."""
    model, ex, g = explored
    h = model.smallest_face_element()[0]
    uni = list(model.problem().unilateral)
    gap_of = [int(model.layout.index[b, 1]) for b in model.mesh.faces[0].upper]
    contact = events = 0.0
    for br in ex.branches:
        closed = np.array([j not in br.mode for j in gap_of])
        for i in np.flatnonzero(br.stable & br.admissible):
            tau = np.abs(_tau(model, br.state[i]))
            if closed.any():
                contact = max(contact, tau[closed].max())
        for sp_ in br.special_points:
            if sp_.kind in ("slit_opening", "slit_closing"):
                events = max(events, abs(_tau(model, sp_.state)[gap_of.index(sp_.coordinate)]))
    assert contact < 0.05 * h, (contact, h)
    assert events < 0.2 * h, (events, h)
    r = slit_strains(g)
    full = [(b, i) for b in ex.branches if len(b.mode) == len(uni) for i in np.flatnonzero(b.stable)]
    assert full
    f = model.mesh.faces[0]
    rm = model.mesh.X[f.upper[f.mouth], 0] - model.mesh.X[f.tip, 0]      # mouth to tip
    rel = [b.outputs["sliding_0"][i] / (-rm * b.outputs["theta_0"][i] ** 2 / 2) - 1 for b, i in full]
    below = [b.outputs["x_m"][i] for b, i in full if np.abs(_tau(model, b.state[i])).max() < h]
    print(f"sliding: in contact {contact / h:.3g} h, at events {events / h:.3g} h; fully open: tau_mouth / "
          f"(-r theta^2/2) - 1 in [{min(rel):.3f}, {max(rel):.3f}], |tau| < h up to x_m = "
          f"{max(below, default=float('nan')):.4f} (snap landing {r.x_m_after:.4f}); h = {h:.4g}")
    assert max(abs(v) for v in rel) < 0.25


# ------------------------------------------------------------------ the symmetric beam's pitchfork
@pytest.fixture(scope="module")
def symmetric():
    """No imperfection: the straight state (which moves with the strain, Poisson) has a pitchfork."""
    model = continuum_model(0.125, [Slit("right", 0.0, 0.6)], density=2)
    P = model.problem()
    st = ContinuationSettings(p_min=0.001, p_max=0.053, ds=0.004, ds_max=0.008, trace_inadmissible=False)
    return model, explore(P, np.zeros(P.n), 0.001, st)


def test_the_symmetric_beam_is_explored_past_its_pitchfork(symmetric):
    """Branch switching at the located branch point follows both buckled branches, mirror images of
    each other while the cut is closed. Before, the tangent stored at the branch point came from the
    (there singular) bordered system: it was the null vector (cos 5e-4 with the tangents either side),
    switching took it for the known branch and retraced the straight one."""
    model, ex = symmetric
    assert not ex.failures, ex.failures
    straight = ex.branches[0]
    (bp,) = [s for s in straight.special_points if s.kind == "branch_point"]
    assert bp.status == "converged" and 0.0503 < bp.param < 0.0506   # density 2: 0.050444
    for j in (bp.index - 1, bp.index + 1):
        t = straight.tangent[j]
        assert abs(bp.tangent @ t) / np.linalg.norm(bp.tangent) / np.linalg.norm(t) > 0.9999
    buckled = [b for b in ex.branches[1:] if b.origin == "branch_point"]
    assert len(buckled) == 2, [(b.origin, b.param[[0, -1]]) for b in ex.branches]
    for b in buckled:
        check_continuum_branch(b)
    right, left = sorted(buckled, key=lambda b: -b.outputs["x_m"][-1])
    assert right.outputs["x_m"][-1] > 0.02 and left.outputs["x_m"][-1] < -0.02
    # the mirror: x_m(eps) of one is minus the other's, at the strains of the left branch
    order = np.argsort(right.param)
    e = left.param[(left.param > bp.param + 1e-4) & (left.param < right.param.max())]
    assert len(e) >= 3
    xr = np.interp(e, right.param[order], right.outputs["x_m"][order])
    xl = np.interp(e, np.sort(left.param), left.outputs["x_m"][np.argsort(left.param)])
    assert np.max(np.abs(xr + xl)) < 2e-3 * np.max(np.abs(xr))
