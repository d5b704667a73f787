"""The command line: help, a run on the catalogue's truss, and clear errors on bad scenes."""

import json
import subprocess
import sys
from pathlib import Path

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
    # the table: its header counts its rows; the start is called the start, never "-0.000000"
    count, rows = _table_rows(out)
    assert count == len(rows) == 4
    assert rows[0].split()[:4] == ["0", "start", "0.0000000000", "0.000000"], rows[0]
    assert [r.split()[1] for r in rows[1:]] == ["branch_point", "fold", "slit_opening"]
    assert "-0.000000" not in out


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
    out = capsys.readouterr().out
    assert "tristable" not in out
    count, rows = _table_rows(out)
    assert count == len(rows) and rows[0].split()[1] == "start"


# ----------------------------------------------------------------------------- a CLI a newcomer can trust
import re  # noqa: E402

from slitcont.cli import CRITICAL_OUTPUTS, RUN_OUTPUTS, build_parser  # noqa: E402

OUT_ALLOWED = "allowed a writable directory, existing or to be created"


def _table_rows(out: str) -> tuple[int, list[str]]:
    """The header's count and the rows of the point table."""
    lines = out.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("scene "))
    count = int(re.search(r": (\d+) points listed", lines[head]).group(1))
    start = next(i for i, line in enumerate(lines) if line.startswith(" id  kind"))
    end = next(i for i, line in enumerate(lines) if line.startswith("state "))
    return count, lines[start + 1:end]


def test_run_help_lists_every_file_and_the_options(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "--help"])
    out = capsys.readouterr().out
    assert e.value.code == 0
    for name, _ in RUN_OUTPUTS:
        assert re.search(rf"^  {re.escape(name)} +\S", out, flags=re.M), name
    assert [n for n, _ in RUN_OUTPUTS] == ["bifurcation.json", "diagram.png", "transitions.json",
                                           "transitions.png", "diagram_panels.png"]
    assert "diagram_panels.png  with --panels only" in out
    assert "--dpi DPI" in out and "resolution of the PNG pictures in dots per inch (default 150)" in \
        " ".join(out.split())
    assert "exit codes: 0 done; 2 bad input" in " ".join(out.split())
    with pytest.raises(SystemExit):
        main(["critical", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for name, _ in CRITICAL_OUTPUTS:
        assert name in out
    assert "dots per inch" in out


def test_version(capsys):
    from slitcont import __version__

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out == f"slitcont {__version__}\n"


@pytest.mark.parametrize("argv", [
    ["-v", "run", "S", "--out", "O"], ["run", "S", "-v", "--out", "O"], ["run", "S", "--out", "O", "--verbose"],
    ["critical", "S", "--vary", "a=1:2", "--out", "O", "-v"], ["-v", "critical", "S", "--vary", "a=1:2", "--out", "O"],
])
def test_verbose_before_or_after_the_command(argv):
    assert build_parser().parse_args(argv).verbose is True
    assert getattr(build_parser().parse_args([a for a in argv if a not in ("-v", "--verbose")]),
                   "verbose", False) is False


def test_verbose_after_the_command_runs(tmp_path, capsys):
    assert main(["run", "models/truss.toml", "--out", str(tmp_path / "f"), "-v", "--set", "model.ks=0"]) == 2
    assert "model.ks = 0 is out of range" in capsys.readouterr().err


def _bad_out_cases(tmp_path, picture):
    f = tmp_path / "a_file.txt"
    f.write_text("x")
    busy = tmp_path / "busy"
    for name in ("diagram.png", "critical.png"):  # a directory where a picture goes
        (busy / name).mkdir(parents=True, exist_ok=True)
    return [
        (f, f'--out = "{f}" is an existing file: {OUT_ALLOWED}'),
        (f / "sub" / "dir", f'--out = "{f / "sub" / "dir"}" lies under the file "{f}": {OUT_ALLOWED}'),
        (Path("/proc/slitcont-cannot-be-here/out"),
         f'--out = "/proc/slitcont-cannot-be-here/out" is not writable (No such file or directory): '
         f"{OUT_ALLOWED}"),
        (busy, f'--out = "{busy}": {busy / picture} exists and is not a file, so it cannot be '
               f"written: {OUT_ALLOWED}"),
    ]


@pytest.mark.parametrize("argv, picture", [
    (["run", "models/truss.toml"], "diagram.png"),
    (["critical", "models/truss.toml", "--vary", "model.kappa_theta=0.01:0.2"], "critical.png"),
])
def test_bad_out_is_one_line_before_the_computation(tmp_path, capsys, argv, picture):
    for out, message in _bad_out_cases(tmp_path, picture):
        assert main(argv + ["--out", str(out)]) == 2, out
        err = capsys.readouterr().err
        assert err == f"slitcont: error: {message}\n"


def _fresh_process(argv) -> list[str]:
    """Run main in a new interpreter; return its exit code and which heavy modules it imported."""
    code = ("import sys; from slitcont.cli import main; c = main(%r); "
            "print(c, *[m for m in ('sympy', 'casadi', 'scipy', 'matplotlib') if m in sys.modules])" % argv)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    return r.stdout.split(), r.stderr


@pytest.mark.parametrize("argv, heavy", [
    (["run", "models/truss.toml", "--set", "model.kappa_theta=1e300"], []),
    (["run", "models/beam_s06.toml", "--set", "model.slits.0.s=1.2"], []),
    (["run", "models/beam_s06.toml", "--set", "protocol.eps_max=1e300"], []),
    (["critical", "models/truss.toml", "--vary", "model.kappa_theta=1:0"], []),
    (["run", "models/truss.toml", "--out-of-order"], None),
])
def test_a_scene_error_comes_before_sympy_and_casadi(tmp_path, argv, heavy):
    """Parsed and validated before the heavy imports: the error takes the interpreter's start-up
    (0.3 s on an idle machine; 3.6-15 s before, with sympy and CasADi imported first)."""
    if heavy is None:  # an argparse error: exit 2 from argparse itself
        r = subprocess.run([sys.executable, "-m", "slitcont.cli"] + argv + ["--out", str(tmp_path)],
                           capture_output=True, text=True)
        assert r.returncode == 2 and "unrecognized arguments: --out-of-order" in r.stderr
        return
    out, err = _fresh_process(argv + ["--out", str(tmp_path / "o")])
    assert out == ["2"] + heavy, (out, err)
    assert err.startswith("slitcont: error: ") and err.count("\n") == 1 and "Traceback" not in err


def test_bad_out_on_a_beam_comes_before_any_heavy_import(tmp_path):
    f = tmp_path / "f"
    f.write_text("")
    out, err = _fresh_process(["run", "models/beam_s06.toml", "--out", str(f)])
    assert out == ["2"], out  # checked before the scene, whose start check imports the beam (sympy)
    assert err == f'slitcont: error: --out = "{f}" is an existing file: {OUT_ALLOWED}\n'
    out, err = _fresh_process(["run", "models/beam_s06.toml", "--out", str(tmp_path / "new"),
                               "--set", "model.t=0.01"])
    assert out[0] == "2" and "casadi" not in out, out  # the start check needs the beam's sympy only
    assert not (tmp_path / "new").exists()  # a bad scene leaves no output directory behind


def test_a_thin_beam_is_told_to_lower_eps_min(tmp_path, capsys):
    assert main(["run", "models/beam_unslit.toml", "--set", "model.t=0.01", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == ("slitcont: error: models/beam_unslit.toml: protocol.eps_min = 0.001 is out of range: "
                   "allowed eps_min <= 0.000164 (half the buckling strain 0.000329 of the straight beam "
                   "with t = 0.01: the continuation starts from the straight state, which is unstable "
                   "beyond it); use protocol.eps_min = 0.0001\n")
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_package_imports_stay_lazy_and_names_stay_functions():
    code = ("import sys, slitcont.scene; heavy = [m for m in ('sympy', 'casadi') if m in sys.modules]; "
            "import slitcont.explore, slitcont.continuation; "
            "from slitcont import explore, continuation, BifurcationGraph, __all__; import slitcont; "
            "print(heavy, callable(explore) and not isinstance(explore, type(sys)), "
            "slitcont.continuation is continuation, all(hasattr(slitcont, n) for n in __all__))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.split() == ["[]", "True", "True", "True"], r.stderr


def test_coarse_beam_warns_shows_progress_and_counts_its_rows(tmp_path, capsys):
    code = main(["run", "models/beam_unslit.toml", "--set", "model.segments=4", "--deflation", "off",
                 "--progress", "on", "--out", str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 0
    assert captured.err.startswith(
        "slitcont: warning: model.segments = 4 is coarse: eps_b comes out about 17 % low (the error falls "
        "as 2.8/N^2: 0.7 % at N = 20, 0.05 % at 80); use segments >= 20\n")
    bar = captured.err.replace("\r", "\n")
    for stage in ("build the model", "compile the problem", "continuation", "transition graph", "pictures"):
        assert f"{stage} | stage" in bar, stage
    assert "stage 6/6" in bar
    count, rows = _table_rows(captured.out)
    assert count == len(rows) == 4
    assert rows[0].split()[:3] == ["0", "start", "0.0010000000"] and "rest state at eps_min" in rows[0]
    assert "-0.000000" not in captured.out


def test_a_result_json_cannot_hold_is_a_numerical_failure(tmp_path, capsys, monkeypatch):
    """The writers refuse what the readers would refuse; the CLI reports it as exit 3, in one line."""
    import slitcont.cli as cli
    from slitcont.graph import GraphFormatError

    class Graph:
        discovery = {"method": "continuation"}

        def to_json(self, path):
            raise GraphFormatError("cannot write the bifurcation graph: points[1].eps is nan: JSON has no "
                                   "such number and null is not allowed there")

    import slitcont.pipeline as pipeline

    class Result:
        analysis, graph, failures = "full", Graph(), []

    monkeypatch.setattr(pipeline, "analyse", lambda *a, **k: Result())
    monkeypatch.setattr(pipeline, "write", lambda result, *a, **k: result.graph.to_json("x"))
    assert main(["run", "models/truss.toml", "--out", str(tmp_path)]) == 3
    assert capsys.readouterr().err == ("slitcont: numerical failure: cannot write the bifurcation graph: "
                                       "points[1].eps is nan: JSON has no such number and null is not "
                                       "allowed there\n")


@pytest.mark.parametrize("error, code, text", [
    (ZeroDivisionError("float division by zero"), 3, "numerical failure in slitcont/cli.py:"),
    (KeyError("branch"), 4, "internal error in slitcont/cli.py:"),
])
def test_an_escaped_exception_is_one_line_with_where_it_happened(tmp_path, capsys, monkeypatch, error, code, text):
    """A failure the engine did not catch: exit 3 (arithmetic) or 4 (a bug), one line naming the
    innermost file, line and function inside slitcont (here the CLI's call into the replaced
    analysis), no traceback; -v re-raises it."""
    import slitcont.pipeline as pipeline

    def broken(*args, **kwargs):
        raise error

    monkeypatch.setattr(pipeline, "analyse", broken)
    assert main(["run", "models/truss.toml", "--out", str(tmp_path)]) == code
    err = capsys.readouterr().err
    assert text in err and "(_cmd_run)" in err and type(error).__name__ in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    with pytest.raises(type(error)):
        main(["-v", "run", "models/truss.toml", "--out", str(tmp_path)])


def test_the_point_table_speaks_of_slits_not_strips(tmp_path, capsys):
    """The open column lists slits (``0`` open, ``0:0.38`` partly open, ``-`` closed), never the
    eight strip indices of a fibre-law slit; a slit event of one strip says which strip it is."""
    assert main(["run", "models/beam_s06.toml", "--out", str(tmp_path), "--set", "model.segments=20"]) in (0, 3)
    out = capsys.readouterr().out
    count, rows = _table_rows(out)
    assert count == len(rows)
    opens = [r.split()[4] for r in rows]
    assert all(re.fullmatch(r"-|0|0:0\.\d+", o) for o in opens), opens
    events = [r for r in rows if "slit_opening" in r]
    assert events and all(re.search(r"strip [1-8]/8 of slit 0", r) for r in events), events
    assert "open: slit indices; k:f = slit k partly open" in out
