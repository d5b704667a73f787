"""Slits as hysterons: the export of one buckling branch to the hysteron t-graph data model.

The beams are the paper's (models/fig*.toml, N = 40 as in tests/test_paper_scenes.py). The
export is checked on its own (states, flips and their order, switching fields) and against the
``hysteron-tgraphs`` package (2.0.0, Python >= 3.12) in a Python 3.12 environment: its ``Graph``
takes our transitions, its design inequalities of our graph are consistent, our switching fields
satisfy them, and its ``make_graph`` rebuilds our transitions from our switching fields.

The 3.12 environment: ``SLITCONT_HYSTERON_PYTHON`` (an interpreter with hysteron_tgraphs), else
the venv ``~/.cache/slitcont/hysteron-tgraphs-py312`` if it exists; with
``SLITCONT_BUILD_HYSTERON_VENV=1`` the test builds that venv (a Python 3.12 from PATH or pyenv,
``pip install hysteron_tgraphs==2.0.0 networkx``; about 2 minutes, once). Without one the test is
skipped and says why.
"""

from __future__ import annotations

import functools
import glob
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from slitcont.interop import HysteronGraph, hysteron_graph
from slitcont.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]
VENV = Path.home() / ".cache" / "slitcont" / "hysteron-tgraphs-py312"


@functools.lru_cache(maxsize=None)
def analysed(stem: str):
    from slitcont.pipeline import analyse

    scene = load_scene(ROOT / "models" / f"{stem}.toml", overrides=["model.segments=40", "protocol.branches=right"])
    return analyse(scene, "protocol")


@functools.lru_cache(maxsize=None)
def exported(stem: str, with_problem: bool = True) -> HysteronGraph:
    res = analysed(stem)
    return hysteron_graph(res.transitions, "right", problem=res.problem if with_problem else None)


def test_s2rl_snap_flips_the_right_slit_then_the_left():
    hg = exported("fig5i_s2rl")
    assert set(hg.states) == {(0, 0), (1, 1)}
    assert {"flat", "r:00"} <= set(hg.states[(0, 0)].labels)       # buckling is no hysteron
    up, down = hg.transition((0, 0), "up"), hg.transition((1, 1), "down")
    assert up.flipped == (0, 1) and up.order == "flow", up           # both metrics of the descent path agree
    assert up.final_state == (1, 1) and up.direction == "right"
    assert abs(up.eps - 0.0532366) < 1e-6                            # N = 40 (N = 80: 0.0533116)
    assert sorted(down.flipped) == [0, 1] and down.final_state == (0, 0)
    # the closing snap's order depends on the descent path's metric (measured: the coordinate metric closes
    # the left slit first, the Hessian-diagonal metric the right one); it is reported, not chosen
    assert down.order in ("flow", "ambiguous")
    assert abs(down.eps - 0.0328912) < 1e-6
    # switching fields: the critical slit's, fixed by each end of the stable range; the others unknown
    assert hg.states[(0, 0)].switching_fields == (up.eps, None)
    fields = hg.states[(1, 1)].switching_fields
    assert fields[down.flipped[0]] == down.eps and fields[down.flipped[1]] is None
    assert hg.states[(1, 1)].stable_range[0] == pytest.approx(down.eps, abs=1e-12)


def test_without_the_problem_the_order_is_unresolved_and_says_so():
    hg = exported("fig5i_s2rl", with_problem=False)
    up = hg.transition((0, 0), "up")
    assert up.order == "unresolved" and up.flipped == (0, 1)
    assert any("unresolved (no problem given)" in n for n in hg.notes)


def test_sequential_beam_is_four_single_flips_with_its_switching_fields():
    hg = exported("fig5iv_sequential")
    got = [(t.state, t.flipped, t.drive, t.order) for t in hg.transitions]
    assert got == [((0, 0), (0,), "up", "single"), ((1, 0), (1,), "up", "single"),
                   ((1, 1), (1,), "down", "single"), ((1, 0), (0,), "down", "single")]
    eps = {(t.state, t.drive): t.eps for t in hg.transitions}
    # state 10 is stable between the closing of slit 0 and the opening of slit 1 (N = 40)
    assert hg.states[(1, 0)].switching_fields == (eps[((1, 0), "down")], eps[((1, 0), "up")])
    assert eps[((1, 0), "down")] == pytest.approx(0.0554409, abs=1e-6)
    assert eps[((1, 0), "up")] == pytest.approx(0.0856689, abs=1e-6)
    assert hg.states[(1, 1)].switching_fields[1] == eps[((1, 1), "down")]


def test_document_round_trip():
    hg = exported("fig5i_s2rl")
    d = hg.to_dict()
    assert json.loads(json.dumps(d)) == d
    again = HysteronGraph.from_dict(d)
    assert again.to_dict() == d
    assert d["transitions"][0]["direction"] == 1 and d["transitions"][1]["direction"] == -1


def test_bad_branch():
    with pytest.raises(ValueError, match="branch = 'up' is invalid"):
        hysteron_graph(analysed("fig5i_s2rl").transitions, "up")


# ----------------------------------------------------------------------------- against hysteron-tgraphs
CHECK = r'''
import json, sys
from hysteron_tgraphs.model import Graph, make_design_inequalities, make_graph
from hysteron_tgraphs.graph_analysis import remove_goe
from slitcont.interop import HysteronGraph

out = {}
for name, doc in json.load(open(sys.argv[1])).items():
    hg = HysteronGraph.from_dict(doc)
    g = hg.to_tgraph()                       # the package's Graph takes our transitions
    ours = {(t.state, 1 if t.drive == "up" else -1): t.flipped for t in hg.transitions}
    theirs = {key: g[key].flipped for key in g}
    order = make_design_inequalities(g)      # its analysis of our t-graph
    sf = hg.tgraph_switching_fields()
    violated = [[[int(v) for v in a], int(i), [int(v) for v in b], int(j)] for ((a, i), (b, j)) in order.get()
                if not sf[a][i] > sf[b][j]]
    rebuilt = make_graph(sf)                 # the t-graph our switching fields define
    kept = remove_goe(g)
    out[name] = {"accepted": {str(k): list(v) for k, v in theirs.items()} == {str(k): list(v) for k, v in ours.items()},
                 "valid": bool(order.valid), "n_inequalities": int(order.num_ineqs), "violated": violated,
                 "rebuilt": {str(k): ([int(v) for v in rebuilt[k].flipped] if rebuilt[k] is not None else None)
                             for k in ours},
                 "ours": {str(k): list(v) for k, v in ours.items()},
                 "kept": sorted(str(k) for k in kept)}
print(json.dumps(out))
'''


def _hysteron_python() -> tuple[str | None, str]:
    """An interpreter with hysteron_tgraphs, or None and why not."""
    env = os.environ.get("SLITCONT_HYSTERON_PYTHON")
    if env:
        return env, ""
    py = VENV / "bin" / "python"
    if py.exists():
        return str(py), ""
    found = shutil.which("python3.12") or next(iter(sorted(glob.glob(
        os.path.expanduser("~/.pyenv/versions/3.1[2-9]*/bin/python")))), None)
    if found is None:
        return None, "no Python >= 3.12 found (hysteron-tgraphs 2.0.0 needs it); set SLITCONT_HYSTERON_PYTHON"
    if os.environ.get("SLITCONT_BUILD_HYSTERON_VENV", "") in ("", "0"):
        return None, (f"no environment with hysteron-tgraphs: {VENV} does not exist; found {found}: run with "
                      "SLITCONT_BUILD_HYSTERON_VENV=1 to build it (about 2 minutes, once), or set "
                      "SLITCONT_HYSTERON_PYTHON")
    try:
        subprocess.run([found, "-m", "venv", str(VENV)], check=True, capture_output=True, text=True, timeout=300)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "hysteron_tgraphs==2.0.0", "networkx>=3.3"],
                       check=True, capture_output=True, text=True, timeout=1200)
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired, OSError) as err:
        shutil.rmtree(VENV, ignore_errors=True)
        tail = (getattr(err, "stderr", "") or str(err))[-500:]
        return None, f"building the hysteron-tgraphs venv with {found} failed: {tail}"
    return str(py), ""


@pytest.mark.skipif(sys.version_info >= (3, 12), reason="checked in-process below")
def test_hysteron_tgraphs_accepts_our_graphs(tmp_path):
    python, why = _hysteron_python()
    if python is None:
        pytest.skip(why)
    # the S2ll snaps flip two slits too; their order is not computed here (cost), so it is "unresolved"
    docs = {name: exported(name, name != "fig5ii_s2ll").to_dict() for name in ("fig5i_s2rl", "fig5iv_sequential",
                                                                               "fig2c_s06", "fig5ii_s2ll")}
    (tmp_path / "graphs.json").write_text(json.dumps(docs))
    (tmp_path / "check.py").write_text(CHECK)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([python, str(tmp_path / "check.py"), str(tmp_path / "graphs.json")], capture_output=True,
                          text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)
    for name, r in result.items():
        assert r["accepted"], (name, r)
        assert r["valid"] and r["n_inequalities"] > 0, (name, r)
        assert r["violated"] == [], (name, r["violated"])
        assert r["rebuilt"] == r["ours"], (name, r)
        assert r["kept"] == sorted(r["ours"]), (name, r)   # every state of the walk is reachable from 0...0
    assert result["fig5i_s2rl"]["ours"] == {"((0, 0), 1)": [0, 1], "((1, 1), -1)": list(
        exported("fig5i_s2rl").transition((1, 1), "down").flipped)}


@pytest.mark.skipif(sys.version_info < (3, 12), reason="hysteron-tgraphs 2.0.0 needs Python >= 3.12: checked "
                                                       "in a 3.12 environment by test_hysteron_tgraphs_accepts_our_graphs")
def test_hysteron_tgraphs_in_process():
    pytest.importorskip("hysteron_tgraphs", reason="hysteron-tgraphs is not installed (pip install hysteron_tgraphs)")
    from hysteron_tgraphs.model import make_design_inequalities, make_graph

    hg = exported("fig5i_s2rl")
    g = hg.to_tgraph()
    order = make_design_inequalities(g)
    assert order.valid
    rebuilt = make_graph(hg.tgraph_switching_fields())
    for t in hg.transitions:
        key = (t.state, 1 if t.drive == "up" else -1)
        assert rebuilt[key].flipped == t.flipped
