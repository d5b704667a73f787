"""Hysteron transition graphs: states, transitions, protocols, multistability, JSON.

Truss reference values come from tests/reference_truss.py (plain scipy root finding on the
energy, no continuation engine); the textbook cases (von Mises truss under dead load, the
supercritical pitchfork) have closed forms derived in the tests and in docs/transitions.md.
"""

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import jsonschema
import networkx as nx
import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq

import reference_truss as ref
from slitcont import ContinuationSettings, EnergyProblem
from slitcont.continuation import cone_stable
from slitcont.hysteron import (TransitionGraph, TransitionGraphFormatError, load_schema, multistability,
                               relax, state_label, transition_graph, StableState)
from slitcont.scene import load_scene
from slitcont.truss import truss_model

SETTINGS = ContinuationSettings(p_min=0.0, p_max=0.1, ds=0.002, ds_max=0.005)
TOL = 1e-8


def truss_graph(kappa_theta):
    problem = truss_model(kappa_theta=kappa_theta).problem()
    return transition_graph(problem, (0.0, 0.1), SETTINGS), problem


@pytest.fixture(scope="module")
def snapping():
    tg, problem = truss_graph(0.03)
    assert tg.failures == []
    return tg, problem


@pytest.fixture(scope="module")
def smooth():
    tg, problem = truss_graph(0.144)
    assert tg.failures == []
    return tg, problem


@pytest.fixture(scope="module")
def truss_refs():
    return {"eps_b": ref.eps_b(), "eps_o": ref.opening_strain(kappa_theta=0.03),
            "eps_c": ref.open_fold(kappa_theta=0.03).eps_c,
            "eps_c_deep": ref.open_fold(kappa_theta=0.01).eps_c}


def edge_set(tg):
    return {(tg.label(t.source), tg.label(t.target), t.drive) for t in tg.transitions}


def the_edge(tg, a, b, drive):
    found = tg.edges(a, b, drive)
    assert len(found) == 1, (a, b, drive, found)
    return found[0]


# ----------------------------------------------------------------------------- the snapping truss
def test_snapping_truss_states(snapping, truss_refs):
    tg, _ = snapping
    r = truss_refs
    assert sorted(s.label for s in tg.states) == ["flat", "lb", "rb", "rs"]
    expect = {"flat": ("none", [], 0.0, r["eps_b"]), "lb": ("left", [], r["eps_b"], 0.1),
              "rb": ("right", [], r["eps_b"], r["eps_o"]), "rs": ("right", [0], r["eps_c"], 0.1)}
    for label, (direction, open_slits, lo, hi) in expect.items():
        s = tg.state(label)
        assert s.direction == direction and s.open_slits == open_slits
        assert abs(s.lo - lo) < TOL and abs(s.hi - hi) < TOL, (label, s.stable_range)
    assert tg.state("rb").ends["hi"]["kind"] == "slit_opening"
    assert tg.state("rs").ends["lo"]["kind"] == "fold"


def test_snapping_truss_transitions(snapping, truss_refs):
    tg, _ = snapping
    r = truss_refs
    assert edge_set(tg) == {("flat", "lb", "up"), ("flat", "rb", "up"), ("rb", "rs", "up"),
                            ("rs", "rb", "down"), ("lb", "flat", "down"), ("rb", "flat", "down")}
    assert len(tg.transitions) == 6
    for a, b, drive, eps, kind in [("flat", "lb", "up", r["eps_b"], "branch_point"),
                                   ("flat", "rb", "up", r["eps_b"], "branch_point"),
                                   ("rb", "rs", "up", r["eps_o"], "slit_opening"),
                                   ("rs", "rb", "down", r["eps_c"], "fold"),
                                   ("lb", "flat", "down", r["eps_b"], "branch_point"),
                                   ("rb", "flat", "down", r["eps_b"], "branch_point")]:
        t = the_edge(tg, a, b, drive)
        assert abs(t.eps - eps) < TOL, (a, b, t.eps, eps)
        assert t.instability == kind
    # the symmetric pitchfork: both outcomes, marked as the protocol's choice, no jump
    for b in ("lb", "rb"):
        t = the_edge(tg, "flat", b, "up")
        assert t.protocol_choice and t.continuous
    # the snaps jump
    snap_up, snap_down = the_edge(tg, "rb", "rs", "up"), the_edge(tg, "rs", "rb", "down")
    assert not snap_up.continuous and not snap_down.continuous
    assert not snap_up.protocol_choice and not snap_down.protocol_choice
    assert abs(snap_up.x_m_before - 0.125) < 1e-8 and snap_up.x_m_after > 0.2
    assert snap_down.x_m_after < snap_down.x_m_before


def test_snapping_truss_tristable_exactly_between_eps_c_and_eps_o(snapping, truss_refs):
    tg, _ = snapping
    r = truss_refs
    (tri,) = tg.multistability["tristable"]
    assert abs(tri[0] - r["eps_c"]) < TOL and abs(tri[1] - r["eps_o"]) < TOL
    bi = tg.multistability["bistable"]
    assert len(bi) == 2
    assert abs(bi[0][0] - r["eps_b"]) < TOL and abs(bi[0][1] - r["eps_c"]) < TOL
    assert abs(bi[1][0] - r["eps_o"]) < TOL and bi[1][1] == 0.1
    assert tg.multistability["quadstable"] == [] and tg.multistability["max"] == 3
    for eps, n in [(0.03, 1), (0.051, 2), (0.055, 3), (0.07, 2)]:
        assert tg.count_at(eps) == n
    # the profile covers the window without gaps
    prof = tg.multistability["profile"]
    assert prof[0]["lo"] == 0.0 and prof[-1]["hi"] == 0.1
    assert all(a["hi"] == b["lo"] for a, b in zip(prof[:-1], prof[1:]))


def test_deep_hysteresis_snaps_back_to_flat(truss_refs):
    """kappa_theta = 0.01: eps_c < eps_b, so the open state closes straight into the flat one."""
    tg, _ = truss_graph(0.01)
    r = truss_refs
    assert tg.failures == []
    t = the_edge(tg, "rs", "flat", "down")
    assert abs(t.eps - r["eps_c_deep"]) < TOL and t.instability == "fold"
    assert not tg.edges("rs", "rb")
    (tri,) = tg.multistability["tristable"]
    assert abs(tri[0] - r["eps_b"]) < TOL and abs(tri[1] - 0.0585072651) < 1e-9
    assert abs(tg.multistability["bistable"][0][0] - r["eps_c_deep"]) < TOL
    cyc = tg.simulate("cycle")
    assert cyc.labels == ["flat", "rb", "rs", "flat"]


# ----------------------------------------------------------------------------- the smooth opening
def test_smooth_opening_has_no_snap(smooth):
    """kappa_theta = 3 kappa_alpha: rb and rs are two states joined by continuous transitions."""
    tg, _ = smooth
    assert sorted(s.label for s in tg.states) == ["flat", "lb", "rb", "rs"]
    rb, rs = tg.state("rb"), tg.state("rs")
    assert abs(rb.hi - 0.0585072651) < 1e-9 and rs.lo == rb.hi
    up, down = the_edge(tg, "rb", "rs", "up"), the_edge(tg, "rs", "rb", "down")
    assert up.continuous and down.continuous and up.eps == down.eps == rb.hi
    assert not [t for t in tg.transitions if not t.continuous]
    assert tg.multistability["tristable"] == []
    assert tg.multistability["max"] == 2


def test_zero_hysteresis_cycle(smooth):
    tg, _ = smooth
    cyc = tg.simulate("cycle")
    assert cyc.complete and cyc.labels == ["flat", "rb", "rs", "rb", "flat"]
    assert abs(cyc.hysteresis_area) < 1e-12
    up_sw = [s["eps"] for s in cyc.switches if s["drive"] == "up"]
    down_sw = [s["eps"] for s in cyc.switches if s["drive"] == "down"]
    assert up_sw == down_sw[::-1]


# ----------------------------------------------------------------------------- protocols
def test_simulate_protocols(snapping, truss_refs):
    tg, _ = snapping
    r = truss_refs
    up = tg.simulate("up")
    assert up.labels == ["flat", "rb", "rs"] and up.complete
    assert np.allclose(up.switching_strains, [r["eps_b"], r["eps_o"]], atol=TOL)
    left = tg.simulate("up", prefer=("left",))
    assert left.labels == ["flat", "lb"]
    cyc = tg.simulate("cycle")
    assert cyc.labels == ["flat", "rb", "rs", "rb", "flat"]
    assert np.allclose(cyc.switching_strains, [r["eps_b"], r["eps_o"], r["eps_c"], r["eps_b"]], atol=TOL)
    assert all(s["protocol_choice"] == (s["instability"] == "branch_point" and s["drive"] == "up")
               for s in cyc.switches)
    # the recorded x_m(eps) curve: a hysteresis loop between eps_c and eps_o
    e, x = cyc.eps, cyc.x_m
    k_top = int(np.argmax(e))
    mid = 0.5 * (r["eps_c"] + r["eps_o"])
    x_up = np.interp(mid, e[:k_top + 1], x[:k_top + 1])
    x_down = np.interp(mid, e[k_top:][::-1], x[k_top:][::-1])
    assert x_down - x_up > 0.05  # on the way down the beam is still snapped open
    jumps = np.flatnonzero((np.diff(e) == 0) & (np.abs(np.diff(x)) > 1e-3))
    assert len(jumps) == 2  # the two snaps
    assert cyc.hysteresis_area > 1e-4
    # turning points inside the window: going back before eps_o stays closed, beyond it snaps
    p = tg.simulate([0.0, 0.057, 0.0])
    assert p.labels == ["flat", "rb", "flat"] and abs(p.hysteresis_area) < 1e-12
    p = tg.simulate([0.0, 0.06, 0.055, 0.07, 0.0])
    assert p.labels == ["flat", "rb", "rs", "rb", "flat"]
    assert len(p.switches) == 4
    down = tg.simulate("down")
    assert down.labels == ["rs", "rb", "flat"]
    with pytest.raises(ValueError, match="outside the window"):
        tg.simulate([0.0, 0.2])
    with pytest.raises(ValueError, match="not stable at the starting strain"):
        tg.simulate("up", start="rs")


# ----------------------------------------------------------------------------- textbook cases
def von_mises_problem(k=1.0, a=1.0, h=0.2):
    """Two bars (axial stiffness k) from (+-a, 0) to the apex (0, y); dead load P downward."""
    y, P, ks, aa, hh = sp.symbols("y P k a h", real=True)
    L, L0 = sp.sqrt(aa ** 2 + y ** 2), sp.sqrt(aa ** 2 + hh ** 2)
    energy = 2 * ks / 2 * (L - L0) ** 2 + P * y
    return EnergyProblem.from_sympy(energy, [y], P, params={ks: k, aa: a, hh: h})


def von_mises_snap_load(k, a, h):
    """P(y) = 2 k y (L0 / L(y) - 1); dP/dy = 0 at L^3 = L0 a^2, so
    P_snap = 2 k a ((1 + (h/a)^2)^(1/3) - 1)^(3/2)  (shallow: 2 k h^3 / (3 sqrt(3) a^2))."""
    return 2 * k * a * ((1 + (h / a) ** 2) ** (1 / 3) - 1) ** 1.5


def test_von_mises_truss_fold_only():
    k, a, h = 1.0, 1.0, 0.2
    p_snap = von_mises_snap_load(k, a, h)
    assert abs(p_snap - 2 * k * h ** 3 / (3 * math.sqrt(3) * a ** 2)) < 0.03 * p_snap  # shallow limit
    problem = von_mises_problem(k, a, h)
    tg = transition_graph(problem, (-0.005, 0.005), u0=[h])
    assert tg.failures == []
    assert [(s.label, s.direction) for s in tg.states] == [("r", "right"), ("l", "left")]
    upright, inverted = tg.state("r"), tg.state("l")
    assert abs(upright.hi - p_snap) < 1e-10 and upright.lo == -0.005
    assert abs(inverted.lo + p_snap) < 1e-10 and inverted.hi == 0.005
    assert edge_set(tg) == {("r", "l", "up"), ("l", "r", "down")}
    snap, back = the_edge(tg, "r", "l", "up"), the_edge(tg, "l", "r", "down")
    assert snap.instability == back.instability == "fold"
    assert abs(snap.eps - p_snap) < 1e-10 and abs(back.eps + p_snap) < 1e-10
    (bi,) = tg.multistability["bistable"]
    assert abs(bi[0] + p_snap) < 1e-10 and abs(bi[1] - p_snap) < 1e-10
    # the landing state is the inverted root of P(y) = P past the snap load
    L0 = math.hypot(a, h)
    load = lambda y, P: 2 * k * y * (L0 / math.hypot(a, y) - 1) - P  # noqa: E731
    P_r = snap.relaxation["eps"]
    y_inv = brentq(load, -2 * h, -h / math.sqrt(3), args=(P_r,), xtol=1e-15)
    assert abs(snap.relaxation["state"][0] - y_inv) < 1e-10
    cyc = tg.simulate("cycle")
    assert cyc.labels == ["r", "l", "r"] and cyc.hysteresis_area != 0


def test_pitchfork_normal_form_zero_hysteresis():
    """E = x^4/4 - p x^2/2: flat for p < 0, x = +-sqrt(p) for p > 0, no hysteresis."""
    x, p = sp.symbols("x p", real=True)
    problem = EnergyProblem.from_sympy(x ** 4 / 4 - p * x ** 2 / 2, [x], p)
    tg = transition_graph(problem, (-0.5, 0.5))
    assert tg.failures == []
    assert sorted(s.label for s in tg.states) == ["flat", "l", "r"]
    assert edge_set(tg) == {("flat", "l", "up"), ("flat", "r", "up"), ("l", "flat", "down"),
                            ("r", "flat", "down")}
    for t in tg.transitions:
        assert abs(t.eps) < 1e-9 and t.instability == "branch_point" and t.continuous
        assert t.protocol_choice == (t.drive == "up")
        q = t.relaxation["state"][0]
        pr = t.relaxation["eps"]
        expect = 0.0 if t.drive == "down" else math.copysign(math.sqrt(pr), q)
        assert abs(q - expect) < 1e-9
    assert tg.multistability["bistable"] == [[tg.state("l").lo, 0.5]]
    for prefer, path in [(("right",), ["flat", "r", "flat"]), (("left",), ["flat", "l", "flat"])]:
        cyc = tg.simulate("cycle", prefer=prefer)
        assert cyc.labels == path and abs(cyc.hysteresis_area) < 1e-12


# ----------------------------------------------------------------------------- landing
def test_landing_is_deterministic_and_a_true_stable_equilibrium(snapping):
    tg, problem = snapping
    again, _ = truss_graph(0.03)
    assert [t.relaxation for t in again.transitions] == [t.relaxation for t in tg.transitions]
    assert again.to_json() == tg.to_json()
    uni = list(problem.unilateral)
    for t in tg.transitions:
        rl = t.relaxation
        q, eps = np.asarray(rl["state"]), rl["eps"]
        assert abs(abs(eps - t.eps) - tg.method["delta"]) < 1e-15
        target = tg.state(t.target)
        mode = tuple(uni[i] for i in target.open_slits)
        F = problem.residual(q, eps)
        free = [i for i in range(problem.n) if i not in uni or i in mode]
        assert np.max(np.abs(F[free])) < 1e-10                   # equilibrium on the free coordinates
        for i in uni:                                            # complementarity
            assert q[i] >= 0 and abs(q[i] * F[i]) < 1e-12
            if i not in mode:
                assert q[i] == 0.0 and F[i] > 0                  # closed: compressive contact
        H = problem.hessian(q, eps).toarray()[np.ix_(free, free)]
        assert np.min(np.linalg.eigvalsh(H)) > 0                 # positive reduced Hessian
        assert cone_stable(problem, q, eps, mode) and rl["stable"]
        assert rl["residual"] < 1e-10 and rl["complementarity"] < 1e-12
        assert target.contains(eps)


def test_relax_reaches_the_open_state_from_the_closed_one_past_eps_o():
    problem = truss_model(kappa_theta=0.03).problem()
    res = relax(problem, [0.125, 0.0], 0.06)
    assert res.ok and res.mode == (1,) and res.q[1] > 0.1 and res.energy_drop > 0
    res = relax(problem, [0.1, 0.3], 0.04)  # below eps_c the open state does not exist: closes, flat
    assert res.ok and res.mode == () and res.q[1] == 0.0 and abs(res.q[0]) < 1e-8


def test_graph_without_exploration_gives_the_same_graph(snapping):
    """From bifurcation.json alone (observable and theta per point, node states) the same edges."""
    from slitcont.explore import explore
    from slitcont.graph import BifurcationGraph

    tg, problem = snapping
    ex = explore(problem, np.zeros(2), 0.0, SETTINGS)
    graph = BifurcationGraph.from_json(BifurcationGraph.from_exploration(ex).to_json())
    alone = transition_graph(problem, (0.0, 0.1), graph=graph)
    assert alone.failures == [] and alone.method["full_states"] is False
    key = lambda g: [(g.label(t.source), g.label(t.target), t.drive, t.eps, t.continuous)  # noqa: E731
                     for t in g.transitions]
    assert key(alone) == key(tg)
    assert alone.multistability == tg.multistability


def test_relax_lands_where_the_overdamped_dynamics_lands():
    """IPOPT's descent and a projected gradient flow (explicit Euler, theta clipped at 0) from the
    same perturbed states just past the truss's two snaps reach the same minimum."""
    problem = truss_model(kappa_theta=0.03).problem()
    fold = ref.open_fold(kappa_theta=0.03)

    def flow(q, eps, h=0.2, n=80_000):
        q = np.array(q, dtype=float)
        for _ in range(n):
            q -= h * problem.residual(q, eps)
            q[1] = max(q[1], 0.0)
        return q

    for q0, eps in [([0.125, 1e-3], ref.opening_strain(kappa_theta=0.03) + 1e-7),
                    ([fold.x - 2e-3, fold.theta], fold.eps_c - 1e-7)]:
        res = relax(problem, q0, eps)
        assert res.ok
        assert np.max(np.abs(flow(q0, eps) - res.q)) < 1e-10


# ----------------------------------------------------------------------------- scenes, export
def test_scene_input_and_networkx():
    scene = load_scene("models/truss_snapping.toml")
    tg = transition_graph(scene)
    assert tg.scene == scene.to_dict() and tg.eps_range == [0.0, 0.1]
    assert sorted(s.label for s in tg.states) == ["flat", "lb", "rb", "rs"]
    g = tg.to_networkx()
    assert isinstance(g, nx.MultiDiGraph)
    assert g.number_of_nodes() == 4 and g.number_of_edges() == 6
    rb, rs = tg.state("rb").id, tg.state("rs").id
    assert [d["drive"] for d in g.get_edge_data(rb, rs).values()] == ["up"]
    assert g.nodes[rs]["label"] == "rs"


def test_json_round_trip_and_schema(snapping, tmp_path):
    tg, _ = snapping
    path = tmp_path / "transitions.json"
    tg.to_json(path)
    data = json.loads(path.read_text())
    jsonschema.validate(data, load_schema())
    assert data["schema"] == "slitcont.transition-graph" and data["version"] == 1
    assert {"id", "label", "direction", "open_slits", "stable_range"} <= set(data["states"][0])
    assert {"from", "to", "drive", "eps", "instability"} <= set(data["transitions"][0])
    assert data["multistability"]["tristable"] == tg.multistability["tristable"]
    again = TransitionGraph.from_json(path)
    assert again == tg
    assert again.to_json() == tg.to_json()
    assert again.simulate("cycle").labels == tg.simulate("cycle").labels


@pytest.mark.parametrize("corrupt, message", [
    (lambda d: d.update(schema="slitcont.bifurcation-graph"), "schema is 'slitcont.bifurcation-graph'"),
    (lambda d: d.update(version=2), "version is 2; this slitcont reads version 1"),
    (lambda d: d.pop("states"), "'states' is a required property"),
    (lambda d: d["states"][0].update(direction="up"), "states/0/direction"),
    (lambda d: d["states"][1].update(stable_range="wide"), "states/1/stable_range"),
    (lambda d: d["transitions"][0].update(drive="sideways"), "transitions/0/drive"),
    (lambda d: d["transitions"][0].update(to=99), "which are not all state ids"),
    (lambda d: d["states"][1].update(id=0), "state ids are not unique"),
    (lambda d: d["states"][0].update(stable_range=[0.05, 0.01]), "lo > hi"),
])
def test_corrupted_input_is_rejected(snapping, corrupt, message):
    tg, _ = snapping
    data = copy.deepcopy(json.loads(tg.to_json()))
    corrupt(data)
    with pytest.raises(TransitionGraphFormatError, match=message.replace("(", r"\(")):
        TransitionGraph.from_dict(data)


def test_unreadable_input_is_rejected(tmp_path):
    assert issubclass(TransitionGraphFormatError, ValueError)
    with pytest.raises(TransitionGraphFormatError, match="not valid JSON"):
        TransitionGraph.from_json('{"schema": ')
    with pytest.raises(TransitionGraphFormatError, match="cannot read"):
        TransitionGraph.from_json(tmp_path / "missing.json")
    with pytest.raises(TransitionGraphFormatError, match="is a JSON object"):
        TransitionGraph.from_dict([1, 2])


def test_outputs_and_pictures(snapping, tmp_path):
    from slitcont import pipeline
    from slitcont.hysteron_plot import diagram_with_band, plot_transition_graph

    scene = load_scene("models/truss_snapping.toml")
    result = pipeline.analyse(scene, "full")
    graph, tg = result.graph, result.transitions
    written = pipeline.write(result, tmp_path / "out")
    assert [p.name for p in written] == pipeline.outputs_of("full")
    assert (tmp_path / "out" / "transitions.png").stat().st_size > 10_000
    assert TransitionGraph.from_json(tmp_path / "out" / "transitions.json") == tg
    assert edge_set(tg) == edge_set(snapping[0])
    fig = diagram_with_band(graph, tg)
    assert len(fig.axes) == 2
    ax = plot_transition_graph(tg)
    assert [t.get_text() for t in ax.get_yticklabels()] == ["lb", "flat", "rb", "rs"]


def test_nothing_at_import_and_layers():
    code = ("import sys, slitcont.hysteron; print('matplotlib' in sys.modules); "
            "import slitcont.hysteron_plot; print('matplotlib.pyplot' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
    import slitcont.hysteron as h
    src = Path(h.__file__).read_text()
    for higher in ("from .plot", "from .cli", "from .hysteron_plot", "import matplotlib", "from .scene"):
        assert higher not in src


# ----------------------------------------------------------------------------- labels, counting
def test_label_scheme():
    assert [state_label(d, o, 1) for d, o in [("none", []), ("left", []), ("right", []),
                                              ("right", [0]), ("left", [0]), ("none", [0])]] == \
        ["flat", "lb", "rb", "rs", "ls", "fs"]
    assert state_label("right", [0], 2) == "r:10"
    assert state_label("left", [1], 2) == "l:01"
    assert state_label("right", [], 2) == "r:00"
    assert state_label("none", [], 3) == "flat"
    assert state_label("none", [0, 2], 3) == "f:101"
    assert [state_label(d, [], 0) for d in ("none", "left", "right")] == ["flat", "l", "r"]
    with pytest.raises(ValueError, match="direction"):
        state_label("up", [], 1)


def test_multistability_counting():
    def st(i, lo, hi):
        return StableState(id=i, label=f"s{i}", direction="none", open_slits=[], stable_range=[lo, hi],
                           ends={}, curve_eps=[lo, hi], curve_x_m=[0, 0], curve_theta=[[], []])

    m = multistability([st(0, 0, 4), st(1, 1, 5), st(2, 2, 3), st(3, 2.5, 2.8), st(4, 4, 5)], (0, 5))
    assert [(p["lo"], p["hi"], p["count"]) for p in m["profile"]] == \
        [(0, 1, 1), (1, 2, 2), (2, 2.5, 3), (2.5, 2.8, 4), (2.8, 3, 3), (3, 4, 2), (4, 5, 2)]
    assert m["quadstable"] == [[2.5, 2.8]]
    assert m["tristable"] == [[2, 2.5], [2.8, 3]]
    assert m["bistable"] == [[1, 2], [3, 5]]
    assert m["multistable"] == [[1, 5]] and m["max"] == 4


def test_fibres_of_one_slit_make_one_state_until_the_slit_is_fully_open():
    """Two contact coordinates a, b of ONE slit: a opens at p = 0 (smoothly), b at p = 1.

    E = a^2/2 - p a + b^2/2 - (p - 1) b + x^2/2. Counted per coordinate there would be three
    states (closed, a open, a and b open); per physical slit there are two: closed or partly
    open for p < 1, fully open above, joined by a continuous opening at p = 1.
    """
    import sympy as sp

    from slitcont import EnergyProblem
    from slitcont.hysteron import transition_graph

    a, b, xx, pp = sp.symbols("a b x p")
    E = a**2 / 2 - pp * a + b**2 / 2 - (pp - 1) * b + xx**2 / 2
    grouped = EnergyProblem.from_sympy(E, [xx, a, b], pp, unilateral=[a, b], unilateral_groups=[0, 0],
                                       outputs={"x_m": xx})
    tg = transition_graph(grouped, (-1.0, 2.0))
    assert tg.failures == []
    assert sorted(s.open_slits for s in tg.states) == [[], [0]]
    lo, hi = sorted(tg.states, key=lambda s: s.lo)
    assert abs(lo.hi - 1.0) < 1e-9 and abs(hi.lo - 1.0) < 1e-9
    ungrouped = EnergyProblem.from_sympy(E, [xx, a, b], pp, unilateral=[a, b], outputs={"x_m": xx})
    assert len(transition_graph(ungrouped, (-1.0, 2.0)).states) == 3


# ------------------------------------------------------------------ labels of partly open states
def test_labels_tell_partly_open_from_closed_and_open():
    from slitcont.states import StableState, assign_labels, partly_open_throughout, state_label

    def st(direction, open_slits, fraction):
        return StableState(id=0, label="", direction=direction, open_slits=open_slits, stable_range=[0.0, 1.0],
                           ends={}, open_fraction=fraction)

    closed_then_partly = st("right", [], [[0.0, 0.625]])   # the buckled state before a snap
    partly = st("right", [], [[0.875, 0.875]])             # 7 of 8 strips open everywhere
    fully = st("right", [0], [[1.0, 1.0]])
    assert partly_open_throughout(closed_then_partly) == [] and partly_open_throughout(partly) == [0]
    assert partly_open_throughout(fully) == []
    states = [closed_then_partly, partly, fully, st("right", [], [[0.0, 0.0]])]
    assign_labels(states, 1)
    assert [s.label for s in states] == ["rb", "rp", "rs", "rb.2"]
    two = [st("right", [1], [[0.5, 0.75], [1.0, 1.0]]), st("left", [], [[0.0, 0.5], [0.25, 0.25]]),
           st("none", [], [[0.1, 0.2], [0.0, 0.0]]), st("none", [], [[0.0, 0.0], [0.0, 0.0]])]
    assign_labels(two, 2)
    assert [s.label for s in two] == ["r:p1", "l:0p", "f:p0", "flat"]
    assert state_label("left", [], 1, [0]) == "lp" and state_label("none", [], 1, [0]) == "fp"
    assert state_label("right", [0], 1, [0]) == "rs"  # a fully open slit is open, whatever else is said
    # a label_fn replaces the scheme and keeps its three-argument form
    assign_labels(states, 1, lambda d, o, n: f"{d}{len(o)}")
    assert [s.label for s in states] == ["right0", "right0.2", "right1", "right0.3"]


# ------------------------------------------------------------------ identification of a landing
def test_a_landing_in_a_mode_held_only_by_nodes_is_identified(monkeypatch):
    """A landing whose set of open strips the state holds only at nodes (strips that open within a
    step of the state's end; on the 2D beam at density 8 two down landings were "numerical
    failures" for this): the landing is tracked to the nearest node in its own mode, not only to the
    nearest regular point in another mode, from which the track fails across the strip events."""
    from types import SimpleNamespace

    import slitcont.hysteron as hy
    from slitcont.pipeline import analyse
    from slitcont.scene import load_scene

    res = analyse(load_scene("models/beam_s06.toml", overrides=["model.segments=20"]), "full")
    graph, problem = res.graph, res.problem
    st = res.scene.settings()
    data = hy._build_states(graph, res.exploration, (st.p_min, st.p_max), 1e-8, None)
    (rb,) = [d for d in data if d.state.label == "rb"]
    modes = [m for m in dict.fromkeys(rb.raw) if m]
    assert len(modes) >= 3   # the buckled state opens strip by strip
    mode = modes[-1]
    at = [j for j, m in enumerate(rb.raw) if m == mode]
    rb.regular = rb.regular.copy()
    rb.regular[at] = False   # the landing's mode now holds only nodes of the state
    j = at[len(at) // 2]
    eps = float(rb.state.curve_eps[j])
    uni = list(problem.unilateral)
    landing = SimpleNamespace(q=rb.q[j].copy(), mode=tuple(uni[i] for i in mode))
    tracked = []
    track = hy._track

    def recording(problem_, q0, e0, e1, mode_, anchor):
        # as on the 2D beam: the track from the nearest regular point, across strip events in
        # another mode, does not converge
        tracked.append((e1, tuple(mode_)))
        return track(problem_, q0, e0, e1, mode_, anchor) if tuple(mode_) == landing.mode else None

    monkeypatch.setattr(hy, "_track", recording)
    found, gap, why = hy._identify(problem, landing, eps, eps, [rb], uni, 1e-9, graph.observable,
                                   pattern=graph.slit_pattern)
    assert found is rb and gap < 1e-9, why
    assert tracked[0][1] != landing.mode and tracked[-1] == (eps, landing.mode)   # through its own node


def test_tracking_over_a_round_off_interval_repeats_no_target(snapping):
    """Tracking to the next float: the natural continuation's targets repeat the start, and the secant
    predictor used to divide by a zero step (NaN guesses, met in the left-left map). Now a target
    equal to the current strain is skipped, and the state returned solves the equations there."""
    import warnings

    from slitcont.relax import newton_in_mode, track

    _, problem = snapping
    e0 = 0.02
    q0, ok = newton_in_mode(problem, np.zeros(problem.n), e0, ())
    assert ok
    e1 = float(np.nextafter(e0, 1.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")       # a division by zero would raise here
        q1 = track(problem, q0, e0, e1, (), e0 + 0.01)   # towards the anchor: equal steps
    free = [i for i in range(problem.n) if i not in problem.unilateral]
    assert q1 is not None and np.max(np.abs(problem.residual(q1, e1)[free])) < 1e-9
