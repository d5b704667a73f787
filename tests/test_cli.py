"""The command line: help, a run on the catalogue's truss, and clear errors on bad scenes."""

import json
import subprocess
import sys

import pytest

from slitcont.cli import main
from slitcont.graph import BifurcationGraph


def test_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    assert "run" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        main(["run", "--help"])
    out = capsys.readouterr().out
    assert e.value.code == 0 and "--set" in out and "--out" in out


def test_run_truss(tmp_path, capsys):
    code = main(["run", "models/truss_snapping.toml", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    g = BifurcationGraph.from_json(tmp_path / "bifurcation.json")
    assert (tmp_path / "diagram.png").stat().st_size > 10_000
    assert abs(g.select("slit_opening")[0].eps - 0.0585072651) < 1e-9
    assert "slit_opening" in out and "0.0585072651" in out and "snap" in out


def test_set_override(tmp_path, capsys):
    code = main(["run", "models/truss.toml", "--out", str(tmp_path), "--set", "model.kappa_theta=0.03"])
    assert code == 0
    data = json.loads((tmp_path / "bifurcation.json").read_text())
    assert data["scene"]["model"]["kappa_theta"] == 0.03
    (fold,) = [p for p in data["points"] if p["kind"] == "fold" and p["admissible"]]
    assert abs(fold["eps"] - 0.0520512845) < 1e-9


@pytest.mark.parametrize("override, message", [
    ("model.kappa_theta=-1", "model.kappa_theta = -1"),
    ("protocol.eps_max=0", "protocol.eps_max"),
    ("model.kapa=1", "model.kapa is not a known key"),
    ("model.side=up", "model.side"),
    ("numerics.ds_min=-1", "numerics.ds_min"),
])
def test_bad_input_exit_code_and_message(tmp_path, capsys, override, message):
    code = main(["run", "models/truss.toml", "--out", str(tmp_path), "--set", override])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and "Traceback" not in err


def test_missing_scene_file(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path)]) == 2
    assert "nope.toml" in capsys.readouterr().err


def test_console_script_entry_point(tmp_path):
    r = subprocess.run([sys.executable, "-m", "slitcont.cli", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "slitcont" in r.stdout


def test_run_writes_transitions_and_panels(tmp_path, capsys):
    code = main(["run", "models/truss_snapping.toml", "--out", str(tmp_path), "--panels"])
    out = capsys.readouterr().out
    assert code == 0
    for name in ("bifurcation.json", "diagram.png", "diagram_panels.png", "transitions.json",
                 "transitions.png"):
        assert (tmp_path / name).stat().st_size > 1000, name
    t = json.loads((tmp_path / "transitions.json").read_text())
    assert t["schema"] == "slitcont.transition-graph"
    assert sorted(s["label"] for s in t["states"]) == ["flat", "lb", "rb", "rs"]
    assert "tristable: (0.0520512845, 0.0585072651)" in out
    g = json.loads((tmp_path / "bifurcation.json").read_text())
    assert g["discovery"]["method"] == "continuation+deflation"


def test_run_without_deflation(tmp_path, capsys):
    assert main(["run", "models/truss_snapping.toml", "--out", str(tmp_path), "--no-deflation"]) == 0
    g = json.loads((tmp_path / "bifurcation.json").read_text())
    assert g["discovery"] == {"method": "continuation"}
    assert all(b["origin"] != "deflation" for b in g["branches"])


def test_run_beam_smooth_opening_s02(tmp_path, capsys):
    """The paper's s = 0.2 beam opens smoothly (a kink): rb <-> rs continuous both ways, no snap,
    never tristable, and every transition found (exit 0: no numerical failure)."""
    assert main(["run", "models/beam_s02.toml", "--out", str(tmp_path), "--set", "model.segments=40"]) == 0
    t = json.loads((tmp_path / "transitions.json").read_text())
    labels = {s["id"]: s["label"] for s in t["states"]}
    between = [(labels[e["from"]], labels[e["to"]], e["drive"]) for e in t["transitions"]
               if {labels[e["from"]], labels[e["to"]]} == {"rb", "rs"}]
    assert sorted(between) == [("rb", "rs", "up"), ("rs", "rb", "down")]
    assert all(e["instability"] == "slit_opening" for e in t["transitions"]
               if {labels[e["from"]], labels[e["to"]]} == {"rb", "rs"})
    assert "tristable" not in capsys.readouterr().out
