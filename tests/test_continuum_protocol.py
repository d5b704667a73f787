"""The protocol analysis (a slow compression and decompression) on the continuum beam with one slit, coarse
mesh: it runs end to end (the relaxations are the projected Newton descent of :mod:`slitcont.relax`), and its
two transitions are the slit's snap open and snap closed of the full analysis's graph, read off by
:func:`slitcont.continuum.analysis.slit_strains` (the walk up from the rest state and down from the fully open
state)."""

from __future__ import annotations

import numpy as np
import pytest

from slitcont import ContinuationSettings
from slitcont.beam import Imperfection, Slit
from slitcont.continuum.analysis import slit_strains
from slitcont.continuum.model import continuum_model
from slitcont.explore import explore
from slitcont.graph import BifurcationGraph
from slitcont.quasistatic import protocol_analysis
from slitcont.relax import relax


@pytest.fixture(scope="module")
def beam():
    model = continuum_model(0.125, [Slit("right", 0.0, 0.6)], density=2, imperfection=Imperfection("force", 1e-5))
    P = model.problem()
    st = ContinuationSettings(p_min=0.001, p_max=0.064, ds=0.004, ds_max=0.008, trace_inadmissible=False)
    protocol = protocol_analysis(P, (0.001, 0.064), st, branches="right")
    ex = explore(P, np.zeros(P.n), 0.001, st, max_branches=200)
    return model, P, protocol, BifurcationGraph.from_exploration(ex)


def test_the_protocol_runs_end_to_end(beam):
    _, _, protocol, _ = beam
    assert not protocol.failures, protocol.failures
    curve = protocol.curves[0]
    assert min(curve["eps"]) == pytest.approx(0.001) and max(curve["eps"]) == pytest.approx(0.064)
    assert [s["drive"] for s in protocol.switches[0]] == ["up", "down"]
    assert not any(s["continuous"] for s in protocol.switches[0])           # two snaps


def test_the_snaps_are_the_graph_walks(beam):
    """Snap open where the stable path up from the rest state ends (a pair's opening past which the next set
    of open pairs is unstable), snap closed at the fully open branch's fold, to the location tolerance."""
    _, _, protocol, graph = beam
    r = slit_strains(graph)
    assert r.regime == "snap", r
    up, down = protocol.switches[0]
    assert up["eps"] == pytest.approx(r.eps_o, abs=1e-8)
    assert up["instability"] == "slit_opening"
    assert down["eps"] == pytest.approx(r.eps_c, abs=1e-8)
    assert down["instability"] == "fold"
    # the relaxations land on stable admissible equilibria, the snap open onto the fully open slit
    rel = [t.relaxation for t in protocol.graph.transitions]
    assert all(x is not None and x["stable"] and x["residual"] < 1e-9 for x in rel), rel
    assert all(x["status"].startswith("newton descent: converged") for x in rel)


def test_the_relaxation_lands_where_the_graph_has_a_stable_state(beam):
    """From the last stable state before the snap open, moved just past it, the descent lands on the fully open
    slit, the graph's stable state there (x_m to 1e-3: the graph interpolates linearly between its recorded
    points), and a descent from that minimum stays in it."""
    _, P, protocol, graph = beam
    r = slit_strains(graph)
    up = next(t for t in protocol.graph.transitions if t.drive == "up")
    landed = np.asarray(up.relaxation["state"])
    assert sum(landed[i] > 0 for i in P.unilateral) == r.pairs
    x_m = float(P.output_vector(landed, up.relaxation["eps"])[list(P.output_names).index("x_m")])
    assert x_m == pytest.approx(r.x_m_after, rel=1e-3)
    assert x_m > 1.5 * r.x_m_before
    # the recorded state is the relaxation's, at the switching strain moved on by the protocol's delta
    res = relax(P, landed, up.relaxation["eps"] + protocol.graph.method["delta"])
    assert res.ok and res.energy_drop >= -1e-14 and np.max(np.abs(res.q - landed)) < 1e-8
