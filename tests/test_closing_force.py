"""The continuum slit law read at each slit's closing force (``model.slit_force = "closing"``).

- the model: ``beam_params(lay, slit_forces)`` reads the law's table at the given force (None: the
  buckling force), and refuses a force outside the cells' range, a wrong count or another law;
- the scene: the key, its allowed values, refused with another slit law;
- the fixed point (:func:`slitcont.pipeline.closing_forces`): it converges, its force is the one the
  last analysis carries where the slit closes, the open cut then carries less than at buckling and
  closes at a lower strain, eps_o hardly moves; a slit that never closes keeps the buckling force;
  too few runs is a reported failure; the record reaches the transition graph's JSON; a sweep
  point gives the same strains as the pipeline.
"""

import json
from pathlib import Path

import pytest

from slitcont import pipeline
from slitcont.beam import (CONTINUUM_FORCES, Slit, beam_layout, beam_params, continuum_strip_factors,
                           slit_reference_force, strip_law)
from slitcont.scene import Scene, SceneError
from slitcont.transition_graph import TransitionGraph

T, N, NH = 0.125, 40, "neo-hookean"


def _scene(z: float, s: float, force: str = "closing", **model) -> Scene:
    return Scene.from_dict({
        "name": "closing", "model": {"kind": "beam", "t": T, "segments": N, "material": NH, "slit_sliding": True,
                                     "slit_law": "continuum", "slit_force": force, **model,
                                     "imperfection": {"kind": "force", "magnitude": 1e-5},
                                     "slits": [{"side": "right", "z": z, "s": s}]},
        "protocol": {"eps_min": 0.001, "eps_max": 0.07, "direction": "cycle", "analysis": "protocol",
                     "branches": "right"},
        "numerics": {"ds": 0.002, "ds_max": 0.005, "trace_inadmissible": False}})


def _strains(res) -> tuple[float | None, float | None]:
    sw = res.protocol.switches[0]
    up = next((x for x in sw if x["drive"] == "up" and x["from"] == "rb"), None)
    down = next((x for x in sw if x["drive"] == "down" and x["to"] == "rb"), None)
    return (None if up is None else up["eps"]), (None if down is None else down["eps"])


# ----------------------------------------------------------------------------- the model
def test_beam_params_reads_the_table_at_the_given_force():
    lay = beam_layout(t=T, segments=N, slits=[Slit("right", 0.0, 0.6)], slit_law="continuum", material=NH)
    fibre = strip_law(T, 0.6, "fibre")
    at = beam_params(lay, slit_forces=[0.03])
    factors = continuum_strip_factors(0.6, 0.03)
    for k, (_, K) in enumerate(fibre):
        assert at[f"K_0_{k}"] == pytest.approx(K * factors[k], rel=1e-12)
    default = beam_params(lay)
    assert beam_params(lay, slit_forces=[None]) == default
    P_b = slit_reference_force(T, True, NH)
    assert beam_params(lay, slit_forces=[P_b]) == pytest.approx(default, rel=1e-14)
    assert at["K_0_7"] < default["K_0_7"]          # a lower force, a softer cut
    with pytest.raises(ValueError, match=r"slit_forces\[0\] = 0.1 is out of range: allowed 0.005 <= force <= 0.08"):
        beam_params(lay, slit_forces=[0.1])
    with pytest.raises(ValueError, match="one per slit"):
        beam_params(lay, slit_forces=[0.03, 0.03])
    fib = beam_layout(t=T, segments=N, slits=[Slit("right", 0.0, 0.6)])
    with pytest.raises(ValueError, match="only with the continuum slit law"):
        beam_params(fib, slit_forces=[0.03])


def test_the_scene_key_and_its_refusals():
    assert _scene(0.0, 0.6, "buckling").model.slit_force == "buckling"
    sc = _scene(0.0, 0.6)
    assert sc.model.slit_force == "closing" and sc.to_dict()["model"]["slit_force"] == "closing"
    assert Scene.from_dict(sc.to_dict()).model == sc.model
    with pytest.raises(SceneError, match=r'model\.slit_force = "opening" is not one of'):
        _scene(0.0, 0.6, "opening")
    with pytest.raises(SceneError, match=r'model\.slit_force = "closing" is invalid with model\.slit_law = "fibre": '
                                         r'allowed only with model\.slit_law = "continuum"'):
        _scene(0.0, 0.6, slit_law="fibre")


# ----------------------------------------------------------------------------- the fixed point
@pytest.fixture(scope="module")
def both_s06():
    buck = pipeline.analyse(_scene(0.0, 0.6, "buckling"))
    clos = pipeline.analyse(_scene(0.0, 0.6))
    return buck, clos


def test_the_fixed_point_converges_to_the_force_of_the_closing(both_s06):
    buck, clos = both_s06
    assert buck.failures == [] and clos.failures == []
    rec = clos.protocol.graph.method["slit_force"]
    assert rec["converged"] and 2 <= len(rec["runs"]) <= 4
    P = rec["forces"][0]
    last = rec["runs"][-1]
    assert last["forces"] == [P]
    # a fixed point: the analysis at P closes the slit at the force P
    assert abs(last["closing_forces"][0] - P) <= pipeline.CLOSING_FORCE_TOL
    # the first run is the buckling-force law, and its closing force is the one the switch reports
    assert rec["runs"][0]["forces"] == [None]
    down = next(x for x in buck.protocol.switches[0] if x["drive"] == "down" and x["to"] == "rb")
    assert rec["runs"][0]["closing_forces"][0] == pytest.approx(down["outputs"]["axial_force"], rel=1e-12)
    # the open cut carries less than at buckling (measured: 0.79 P_b at s = 0.6), closes lower
    P_b = slit_reference_force(T, True, NH)
    assert 0.70 * P_b < P < 0.88 * P_b and CONTINUUM_FORCES[0] <= P
    eo_b, ec_b = _strains(buck)
    eo_c, ec_c = _strains(clos)
    assert ec_c < ec_b - 2e-4
    assert abs(eo_c / eo_b - 1) < 0.01
    # the returned problem is the one at the fixed point's forces
    assert clos.problem.params["K_0_7"] == pytest.approx(
        beam_params(clos.model.layout, slit_forces=[P])["K_0_7"], rel=1e-14)


def test_the_record_reaches_the_transition_graph_json(both_s06, tmp_path: Path):
    _, clos = both_s06
    path = tmp_path / "transitions.json"
    clos.transitions.to_json(path)
    back = TransitionGraph.from_json(path)
    assert back.method["slit_force"]["forces"] == clos.protocol.graph.method["slit_force"]["forces"]


def test_the_walk_on_which_no_slit_opens_is_walked_once():
    """Both branches of the symmetric beam: the left walk never opens the right slit, so the fixed point's later
    runs take the first run's; the result is the one of walking it every time."""
    d = _scene(0.0, 0.6).to_dict()
    del d["model"]["imperfection"]
    d["protocol"]["branches"] = "both"
    sc = Scene.from_dict(d)
    model, problem = pipeline.build(sc)
    st = sc.settings()
    res, _, rec = pipeline.closing_forces(model.layout, problem, st, branches="both")
    ref, _, rec_ref = pipeline.closing_forces(model.layout, problem, st, branches="both", reuse_walks=False)
    assert rec["reused_walks"] == ["left"] and rec_ref["reused_walks"] == []
    assert len(rec["runs"]) >= 2 and rec["forces"] == rec_ref["forces"] and rec["runs"] == rec_ref["runs"]
    docs = [json.loads(r.graph.to_json()) for r in (res, ref)]
    for doc in docs:           # the records differ in what they say was reused, and only there
        doc["method"]["slit_force"].pop("reused_walks")
    assert res.switches == ref.switches and docs[0] == docs[1]
    assert res.walks["left"] is not ref.walks["left"]


def test_a_slit_that_never_closes_keeps_the_buckling_force():
    res = pipeline.analyse(_scene(-0.2, 0.6))
    rec = res.protocol.graph.method["slit_force"]
    assert res.failures == [] and rec["forces"] == [None] and len(rec["runs"]) == 1 and rec["converged"]


def test_too_few_runs_is_a_reported_failure(monkeypatch):
    monkeypatch.setattr(pipeline, "CLOSING_FORCE_RUNS", 1)
    res = pipeline.analyse(_scene(0.0, 0.6))
    assert any("did not converge in 1 protocol analyses" in f for f in res.failures)
    assert res.protocol.graph.method["slit_force"]["converged"] is False


def test_a_sweep_point_takes_the_closing_force(both_s06):
    from slitcont.sweep import SweepSpec, evaluate_point, parse_axis

    _, clos = both_s06
    spec = SweepSpec(_scene(0.0, 0.6).to_dict(), (parse_axis("model.slits.0.z=0:0:1"),), mesh="proportional")
    rec = evaluate_point(spec.to_dict(), 0, (0,), (0.0,))
    assert rec["status"] == "ok", rec["message"]
    eo, ec = _strains(clos)
    assert rec["eps_o"] == pytest.approx(eo, abs=1e-9) and rec["eps_c"] == pytest.approx(ec, abs=1e-9)


def test_the_full_analysis_runs_at_the_fixed_points_forces(both_s06):
    _, clos = both_s06
    full = pipeline.analyse(_scene(0.0, 0.6), "full")
    assert full.analysis == "full" and full.failures == []
    rec = full.transitions.method["slit_force"]
    assert rec["forces"] == clos.protocol.graph.method["slit_force"]["forces"]
    assert full.problem.params == clos.problem.params
    # the full transition graph's closing of the right slit is the protocol's, to 1e-8
    _, ec = _strains(clos)
    closes = [t.eps for t in full.transitions.transitions if t.drive == "down"
              and full.transitions.state(t.source).open_slits and not full.transitions.state(t.target).open_slits]
    assert any(abs(e - ec) < 1e-8 for e in closes), (closes, ec)


def test_a_failed_analysis_stops_the_fixed_point_visibly(monkeypatch):
    real = pipeline.protocol_analysis

    def failing(*args, **kw):
        res = real(*args, **kw)
        res.failures.append("a walk stopped (injected)")
        return res

    monkeypatch.setattr(pipeline, "protocol_analysis", failing)
    res = pipeline.analyse(_scene(0.0, 0.6))
    rec = res.protocol.graph.method["slit_force"]
    assert rec["converged"] is False and len(rec["runs"]) == 1
    assert any("stopped at its protocol analysis 1, which failed" in f for f in res.failures)


def test_the_cli_says_where_the_law_was_read(tmp_path, capsys):
    from slitcont.cli import main

    sets = ["model.segments=40", "model.material=neo-hookean", "model.slit_sliding=true", "model.slit_law=continuum",
            "model.slit_force=closing", "protocol.eps_max=0.07", "protocol.branches=right"]
    args = ["run", str(Path(__file__).resolve().parents[1] / "models" / "beam_s06.toml"), "--analysis", "protocol",
            "--out", str(tmp_path)]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    out = capsys.readouterr().out
    graph = TransitionGraph.from_json(tmp_path / "transitions.json")
    P = graph.method["slit_force"]["forces"][0]
    assert f"the continuum slit law read at each slit's closing force: slit 0 at {P:.6f} EA" in out
    assert "converged" in out and "NOT converged" not in out
