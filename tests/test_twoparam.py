"""Two-parameter continuation: fold curves (cusp normal form, truss), event curves, codim-2 points."""

import json

import jsonschema
import numpy as np
import pytest
import sympy as sp

import reference_truss as ref
from slitcont import ContinuationSettings, EnergyProblem, continuation, explore
from slitcont.cli import main
from slitcont.critical import CriticalCurves, CriticalFormatError, critical_curves
from slitcont.scene import load_scene
from slitcont.truss import truss_model
from slitcont.twoparam import event_curve, fold_curve

x, mu, lam = sp.symbols("x mu lam")


def test_cusp_fold_curve_and_cusp_at_origin():
    """F = mu + lam x - x^3: folds at mu = +-2 (lam/3)^(3/2), meeting in a cusp at the origin."""
    prob = EnergyProblem.from_sympy(-mu * x - lam * x**2 / 2 + x**4 / 4, [x], mu, {lam: 1.0})
    br = continuation(prob, [-1.2], -1.0, ContinuationSettings(p_min=-1, p_max=1, ds=0.02))
    fold = br.select("fold")[0]
    assert abs(abs(fold.param) - 2 / (3 * np.sqrt(3))) < 1e-10
    c = fold_curve(prob, fold, (), "lam", (-0.5, 1.5))
    on = c.values >= 0
    assert on.sum() > 20
    np.testing.assert_allclose(np.abs(c.eps[on]), 2 * (c.values[on] / 3) ** 1.5, atol=1e-8, rtol=0)
    # both fold branches are traced (through the cusp), with the sign of mu changing
    assert c.eps.min() < -0.1 and c.eps.max() > 0.1
    (cusp,) = [p for p in c.codim2 if p.kind == "cusp"]
    assert abs(cusp.value) < 1e-8 and abs(cusp.eps) < 1e-8 and abs(cusp.state[0]) < 1e-6
    assert any(p.kind == "fold_of_curve" and abs(p.value) < 1e-8 for p in c.codim2)


@pytest.fixture(scope="module")
def truss_points():
    prob = truss_model(kappa_theta=0.03).problem()
    ex = explore(prob, np.zeros(2), 0.0, ContinuationSettings(p_min=0, p_max=0.1, ds_max=0.005))
    pts = {}
    for b in ex.branches:
        for s in b.special_points:
            if s.admissible and s.kind in ("fold", "slit_opening", "branch_point"):
                pts.setdefault(s.kind, (s, b.mode))
    return prob, pts


def test_truss_fold_curve_codim2_matches_reference(truss_points):
    prob, pts = truss_points
    fold, mode = pts["fold"]
    c = fold_curve(prob, fold, mode, "kappa_theta", (0.005, 0.2), label="eps_c")
    (pt,) = [p for p in c.codim2 if p.kind == "fold_meets_event"]
    assert abs(pt.value - ref.hysteresis_onset().kappa_theta_o) < 1e-8
    assert abs(pt.eps - 0.0585072651) < 1e-9
    # every curve point is a fold of the open branch (independent reference solve)
    for k in range(0, len(c.values), 12):
        if c.admissible[k]:
            assert abs(c.eps[k] - ref.open_fold(kappa_theta=float(c.values[k])).eps_c) < 1e-9
    assert abs(c.solve_at(0.03) - 0.0520512845) < 1e-9
    # admissible below the onset, inadmissible (theta < 0 at the fold) above it
    assert np.all(c.admissible[c.values < pt.value - 1e-4])
    assert not np.any(c.admissible[c.values > pt.value + 1e-4])


def test_truss_event_and_buckling_curves_are_flat(truss_points):
    prob, pts = truss_points
    ev, mode = pts["slit_opening"]
    c = event_curve(prob, ev, mode, "kappa_theta", (0.005, 0.2))
    assert c.values.min() == pytest.approx(0.005) and c.values.max() == pytest.approx(0.2)
    np.testing.assert_allclose(c.eps, 0.05850726514, atol=1e-9)  # eps_o independent of kappa_theta
    (pt,) = [p for p in c.codim2 if p.kind == "fold_meets_event"]
    assert abs(pt.value - ref.hysteresis_onset().kappa_theta_o) < 1e-8
    bp, mode = pts["branch_point"]
    b = fold_curve(prob, bp, mode, "kappa_theta", (0.005, 0.2), kind="branch_point")
    np.testing.assert_allclose(b.eps, ref.eps_b(), atol=1e-9)
    a = fold_curve(prob, bp, mode, "kappa_alpha", (0.01, 0.1), kind="branch_point")
    np.testing.assert_allclose(a.eps, (1 - np.sqrt(1 - 4 * a.values)) / 2, atol=1e-9)


def test_critical_curves_and_crossing():
    res = critical_curves(load_scene("models/truss.toml"), "model.kappa_theta", (0.005, 0.2))
    assert res.failures == []
    assert sorted(c["label"] for c in res.curves) == ["eps_b", "eps_c", "eps_o"]
    (onset,) = [d for d in res.codim2 if d["kind"] == "fold_meets_event"]
    assert abs(onset["value"] - 0.1051964407) < 1e-8
    (cross,) = res.crossings
    assert sorted(cross["labels"]) == ["eps_b", "eps_c"]
    assert abs(cross["value"] - ref.hysteresis_onset().kappa_theta_b) < 1e-9
    again = CriticalCurves.from_json(res.to_json())
    assert again.to_dict() == json.loads(res.to_json())
    with pytest.raises(CriticalFormatError, match="version"):
        CriticalCurves.from_dict({**res.to_dict(), "version": 9})
    with pytest.raises(CriticalFormatError, match="codim2/0/kind"):
        CriticalCurves.from_dict({**res.to_dict(), "codim2": [{**res.codim2[0], "kind": "odd"}]})
    with pytest.raises(CriticalFormatError, match="not valid JSON"):
        CriticalCurves.from_json("{ broken")
    with pytest.raises(CriticalFormatError, match="cannot read"):
        CriticalCurves.from_json("/nonexistent/critical.json")


def test_cli_critical(tmp_path, capsys):
    assert main(["critical", "models/truss.toml", "--vary", "model.kappa_theta=0.005:0.2",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "fold_meets_event at kappa_theta = 0.1051964407" in out
    data = json.loads((tmp_path / "critical.json").read_text())
    from pathlib import Path
    schema = json.loads(Path("slitcont/schemas/critical-curves.schema.json").read_text())
    jsonschema.validate(data, schema)
    assert (tmp_path / "critical.png").stat().st_size > 10_000


@pytest.mark.parametrize("vary, message", [
    ("model.kappa_theta=0.2", "KEY=LO:HI"),
    ("model.side=0:1", "model.side"),
    ("model.kappa_theta=0.3:0.1", "lo < hi"),
])
def test_cli_critical_bad_input(tmp_path, capsys, vary, message):
    assert main(["critical", "models/truss.toml", "--vary", vary, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


def test_sweep_fallback_brackets_the_continuation_result():
    """critical_sweep (for keys that are not one compiled parameter) on the truss: the bisected
    snapping onset's bracket holds the exact two-parameter value, and the sampled strains agree."""
    from slitcont.critical import critical_sweep

    res = critical_sweep(load_scene("models/truss.toml"), "model.kappa_theta", (0.01, 0.19),
                         samples=5, bisections=9)
    (c2,) = res.codim2
    assert c2["status"] == "guess"
    a, b = c2["bracket"]
    onset = ref.hysteresis_onset().kappa_theta_o
    assert b - a < 4e-4 and a - 1e-5 <= onset <= b + 1e-5
    eps_c = res.curve("eps_c")
    for v, e in zip(eps_c["values"], eps_c["eps"]):
        assert abs(e - ref.open_fold(kappa_theta=v).eps_c) < 1e-9
    np.testing.assert_allclose(res.curve("eps_o")["eps"], 0.0585072651, atol=1e-9)
    # the curves carry the bisection's diagrams: eps_c starts inside the onset's bracket
    assert a <= max(eps_c["values"]) <= b + 1e-12 or a <= min(eps_c["values"]) <= b + 1e-12
    # eps_c = eps_b, located by Brent on the sampled diagrams: the two-parameter value
    (cross,) = res.crossings
    assert cross["labels"] == ["eps_b", "eps_c"] and cross["status"] == "converged"
    assert abs(cross["value"] - ref.hysteresis_onset().kappa_theta_b) < 1e-6
    lo, hi = cross["bracket"]
    assert lo < cross["value"] < hi
    CriticalCurves.from_json(res.to_json())  # schema-valid


def test_beam_snapping_onset_in_slit_depth_by_sweep(tmp_path, capsys):
    """Beam, t = 0.125, right slit at z = 0 (N = 40 for speed): snapping begins near s ~ 0.4
    (paper: s >~ 0.4); eps_b does not depend on s; `slitcont critical` takes the beam key."""
    assert main(["critical", "models/beam_s06.toml", "--vary", "model.slits.0.s=0.2:0.8",
                 "--set", "model.segments=40", "--out", str(tmp_path)]) == 0
    res = CriticalCurves.from_json(tmp_path / "critical.json")
    (onset,) = res.codim2
    assert 0.3 < onset["value"] < 0.5 and onset["status"] == "guess"
    eps_b = res.curve("eps_b")["eps"]
    assert max(eps_b) - min(eps_b) < 1e-9 and abs(eps_b[0] - 0.0459) < 1e-3
    # no fold before snapping, and eps_c starts where snapping does (within the bisection bracket)
    assert onset["bracket"][0] < min(res.curve("eps_c")["values"]) <= onset["bracket"][1]
