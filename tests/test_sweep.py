"""Sweeps into the SQLite store: the same records whatever the executor, a killed sweep resumed,
the left-right map's symmetries, the store's readers and the maps.

The beam is the dual-slit scene (right slit 0, left slit 1) made cheap: 16 segments, 2 strips per
slit, strains up to 0.07, both depths 0.45 (the physics is coarse, the bookkeeping the same; at the
scene's 0.75 the grid's diagonal, a right and a left cut at one height, would sever the beam and
is refused). The 5 x 5 grid of both
heights over [-0.5, 0.5] puts 16 points on a clamp (status invalid) and computes 9.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from slitcont.scene import load_scene
from slitcont.store import StoreError, SweepStore, read_sweep
from slitcont.sweep import GridError, SweepSpec, parse_axis, run_sweep, structure_counts

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "models" / "beam_dual_s2rl.toml"
CHEAP = ["model.segments=16", "model.strips=2", "protocol.eps_max=0.07", "model.slits.0.s=0.45", "model.slits.1.s=0.45"]
GRID = ["model.slits.0.z=-0.5:0.5:5", "model.slits.1.z=-0.5:0.5:5"]


def _spec(branches="both"):
    scene = load_scene(SCENE, overrides=CHEAP)
    return SweepSpec(scene.to_dict(), tuple(parse_axis(g) for g in GRID), branches=branches)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    summary = run_sweep(_spec(), out, executor="serial", progress="off")
    with SweepStore.open(out) as store:
        return out, summary, store.records()


def test_the_serial_sweep(reference):
    out, summary, recs = reference
    assert summary.points == 25 and summary.computed == 25 and summary.skipped == 0
    assert summary.statuses == {"invalid": 16, "ok": 9}
    invalid = [r for r in recs if r["status"] == "invalid"]
    assert all("is out of range: allowed -0.5 < z < 0.5" in r["message"] for r in invalid)
    assert all(r["regime"] is None and r["eps_b"] is None for r in invalid)
    ok = {(r["x0"], r["x1"]): r for r in recs if r["status"] == "ok"}
    assert set(ok) == {(a, b) for a in (-0.25, 0.0, 0.25) for b in (-0.25, 0.0, 0.25)}
    # both slits at mid-length (opposite sides): the right slit snaps alone, as a single slit
    mid = ok[(0.0, 0.0)]
    assert mid["regime"] == "S1r" and mid["regime_left"] == "S1r" and mid["in_paper"] == 1
    assert 0.045 < mid["eps_b"] < 0.047 and mid["eps_o"] > mid["eps_b"] and mid["eps_c"] < mid["eps_o"]
    assert mid["eps_o_0"] == mid["eps_o"] and mid["eps_o_1"] is None and mid["opening_0"] == "snap"
    assert mid["hysteresis"] == pytest.approx(mid["eps_o"] - mid["eps_c"])
    # counted among the visited states: at eps_min the straight state; at eps_max each branch's open state
    assert mid["n_stable_0"] == 1 and mid["n_stable_1"] == 2
    assert mid["counts_json"] == [8, 8] and mid["regime_json"]["label"] == "S1r"
    # every computed point: a mesh of equal intervals (16 segments shared by the intervals)
    for r in ok.values():
        assert sum(r["counts_json"]) == 16 and max(r["counts_json"]) - min(r["counts_json"]) <= 1


def _ordering(a: float, b: float) -> tuple:
    """The breakpoint ordering (clamps, mid-length, right slit at a, left slit at b) with coincidences."""
    pts: dict[float, set] = {}
    for z, what in ((0.0, "mid"), (a, "r"), (b, "l")):
        pts.setdefault(z, set()).add(what)
    return tuple(tuple(sorted(pts[z])) for z in sorted(pts))


def test_a_compiled_problem_per_structure_never_per_point(reference):
    out, summary, recs = reference
    ok = [r for r in recs if r["status"] == "ok"]
    structures = {_ordering(r["x0"], r["x1"]) for r in ok}
    assert len(structures) == len(ok) == 9  # on this coarse grid every point has its own ordering
    # serial: one process, each ordering compiled once (or not at all if an earlier test compiled it)
    with SweepStore.open(out) as store:
        compiled = sum(r["compiled"] for r in store.records(deterministic=False))
    assert compiled <= len(structures)
    assert summary.compiled == compiled
    # a finer line reuses them: 7 heights of the left slit above mid-length, one ordering, one compilation
    scene = load_scene(SCENE, overrides=CHEAP)
    line = SweepSpec(scene.to_dict(), (parse_axis("model.slits.0.z=-0.2:-0.2:1"),
                                       parse_axis("model.slits.1.z=0.1:0.4:7")), branches="right")
    s = run_sweep(line, out.parent / "line", executor="serial", progress="off")
    assert s.computed == 7 and s.compiled <= 1 and s.statuses == {"ok": 7}


def _deterministic(out):
    with SweepStore.open(out) as store:
        return store.records()


def test_the_process_pool_gives_the_same_records(reference, tmp_path):
    summary = run_sweep(_spec(), tmp_path, executor="process", workers=2, progress="off")
    assert summary.executor == "process x2" and summary.computed == 25
    assert _deterministic(tmp_path) == reference[2]
    with SweepStore.open(tmp_path) as store:
        full = store.records(deterministic=False)
    assert len({r["worker"] for r in full if r["status"] == "ok"}) >= 1
    assert sum(r["compiled"] for r in full) <= 2 * len({_ordering(r["x0"], r["x1"]) for r in full
                                                        if r["status"] == "ok"})


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::ResourceWarning", "ignore::UserWarning")
def test_a_dask_local_cluster_gives_the_same_records(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster:
        summary = run_sweep(_spec(), tmp_path, executor="dask", scheduler=cluster.scheduler_address,
                            progress="off")
    assert summary.executor.startswith("dask tcp://") and summary.computed == 25
    assert _deterministic(tmp_path) == reference[2]


def _cli(*args):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    return [sys.executable, "-m", "slitcont.cli", *args], env


def test_a_sweep_killed_halfway_resumes_to_the_same_store(reference, tmp_path):
    out = tmp_path / "killed"
    sets = [a for s in CHEAP for a in ("--set", s)]
    grids = [a for g in GRID for a in ("--grid", g)]
    cmd, env = _cli("sweep", str(SCENE), *sets, *grids, "--branches", "both", "--serial", "--progress", "off",
                    "--out", str(out))
    log = (tmp_path / "stderr.txt").open("wb")
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=log)
    db = out / "sweep.sqlite"
    deadline = time.monotonic() + 240
    n = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if db.exists():
            try:
                with sqlite3.connect(db, timeout=5) as con:
                    n = con.execute("SELECT COUNT(*) FROM points").fetchone()[0]
            except sqlite3.OperationalError:
                n = 0  # the tables are being created
            if n >= 13:  # past the middle of the grid (point 12 is both slits at mid-length)
                break
        time.sleep(0.05)
    assert proc.poll() is None, (tmp_path / "stderr.txt").read_text()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    log.close()
    assert proc.returncode == -signal.SIGKILL
    with SweepStore.open(out) as store:
        before = store.done()
        assert 13 <= len(before) < 25
        assert all(r["status"] in ("ok", "invalid") for r in store.records())  # no half-written record
    with sqlite3.connect(db) as con:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    # without --resume an existing store is refused, in one line, before anything runs
    cmd2, _ = _cli("sweep", str(SCENE), *sets, *grids, "--branches", "both", "--serial", "--out", str(out))
    again = subprocess.run(cmd2, env=env, capture_output=True, text=True)
    assert again.returncode == 2 and "exists: resume it with --resume" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    summary = run_sweep(_spec(), out, executor="serial", resume=True, progress="off")
    assert summary.skipped == len(before) and summary.computed == 25 - len(before)
    assert _deterministic(out) == reference[2]
    # resuming a finished sweep computes nothing
    assert run_sweep(_spec(), out, executor="serial", resume=True, progress="off").computed == 0


def test_resume_refuses_another_sweep(reference, tmp_path):
    out = reference[0]
    with pytest.raises(StoreError, match="exists: resume it"):
        run_sweep(_spec(), out, executor="serial", progress="off")
    with pytest.raises(StoreError, match="spec differs at branches"):
        run_sweep(_spec("right"), out, executor="serial", resume=True, progress="off")


def test_the_left_right_map_is_point_symmetric(reference):
    """Rotating the beam by 180 degrees in its plane (x -> -x, z -> -z) turns a right slit at z_r into
    a left slit at -z_r and the right-buckled branch into the left-buckled one: the right branch at
    (z_r, z_l) = (a, b) is the left branch at (-b, -a), label for label and strain for strain. The
    top-bottom flip (z -> -z) keeps the sides and the branch: (a, b) and (-a, -b) are one beam."""
    recs = {(r["x0"], r["x1"]): r for r in reference[2] if r["status"] == "ok"}
    assert len(recs) == 9
    for (a, b), r in recs.items():
        image = recs[(-b + 0.0, -a + 0.0)]
        assert r["regime"] == image["regime_left"], (a, b)
        left = image["regime_left_json"]
        assert len(r["regime_json"]["events"]) == len(left["events"])
        for mine, theirs in zip(r["regime_json"]["events"], left["events"]):
            # the image's slit 0 is the original's slit 1 and the other way round
            assert sorted(1 - k for k in mine["opened"]) == theirs["opened"], (a, b)
            assert sorted(1 - k for k in mine["closed"]) == theirs["closed"], (a, b)
            assert abs(mine["eps"] - theirs["eps"]) < 1e-8 and mine["snap"] == theirs["snap"], (a, b)
        flipped = recs[(-a + 0.0, -b + 0.0)]
        assert r["regime"] == flipped["regime"] and r["regime_left"] == flipped["regime_left"]
        for key in ("eps_b", "eps_o", "eps_c", "eps_o_0", "eps_c_0", "eps_o_1", "eps_c_1"):
            if r[key] is None:
                assert flipped[key] is None, (a, b, key)
            else:
                assert abs(r[key] - flipped[key]) < 1e-8, (a, b, key)
    # the layout is not symmetric under swapping the heights: the map is not mirror-symmetric
    assert {r["regime"] for r in recs.values()} != {"S1r"}


def test_the_readers_and_exports(reference, tmp_path):
    pd = pytest.importorskip("pandas")
    out = reference[0]
    df = read_sweep(out)
    assert len(df) == 25 and df.index.name == "point"
    assert {"model.slits.0.z", "model.slits.1.z", "regime", "eps_o_0", "seconds", "worker"} <= set(df.columns)
    assert df.loc[12, "regime"] == "S1r" and df.loc[12, "model.slits.0.z"] == 0.0
    assert "seconds" not in read_sweep(out, deterministic=True).columns
    with SweepStore.open(out) as store:
        csv = store.export("csv", tmp_path / "s.csv")
        back = pd.read_csv(csv, index_col="point")
        assert back.loc[12, "regime"] == "S1r" and len(back) == 25
        pytest.importorskip("pyarrow")
        pq = store.export("parquet", tmp_path / "s.parquet")
        again = pd.read_parquet(pq)
        assert again.loc[12, "eps_o"] == df.loc[12, "eps_o"]
        with pytest.raises(StoreError, match="export format 'xlsx' is invalid"):
            store.export("xlsx")


def test_the_maps_draw_the_regimes(reference, tmp_path):
    from slitcont.cli import main
    from slitcont.maps import MAP_FILES, plot_regime_map, sweep_grid

    g = sweep_grid(reference[0])
    assert g.regime.shape == (5, 5) and g.regime[2, 2] == "S1r" and g.status[0, 0] == "invalid"
    ax = plot_regime_map(g)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    n_s1r = int(sum(1 for lab in g.regime.ravel() if lab == "S1r"))
    assert n_s1r >= 1 and f"S1r ({n_s1r})" in labels  # each label with its number of cells
    assert all(lab.split()[0] in set(g.regime.ravel()) for lab in labels)
    assert main(["map", str(reference[0]), "--out", str(tmp_path), "--dpi", "50"]) == 0
    assert all((tmp_path / f).stat().st_size > 1000 for f in MAP_FILES)


def test_bad_grids_and_options_are_named(tmp_path):
    with pytest.raises(GridError, match="allowed KEY=LO:HI:N"):
        parse_axis("model.slits.0.z=0:1")
    with pytest.raises(GridError, match="n = 0 is invalid"):
        parse_axis("model.slits.0.z=0:1:0")
    with pytest.raises(GridError, match="allowed lo < hi"):
        parse_axis("model.slits.0.z=1:0:3")
    scene = load_scene(SCENE, overrides=CHEAP).to_dict()
    with pytest.raises(GridError, match="the scene has no 'zz' at model.slits\\[0\\]"):
        SweepSpec(scene, (parse_axis("model.slits.0.zz=0:0.1:2"),))
    with pytest.raises(GridError, match="names 'right', not a number"):
        SweepSpec(scene, (parse_axis("model.slits.0.side=0:0.1:2"),))
    with pytest.raises(GridError, match="count_at 0.5 is invalid"):
        SweepSpec(scene, (parse_axis("model.slits.0.z=0:0.1:2"),), count_at=(0.5,))
    with pytest.raises(GridError, match="branches = 'up' is invalid"):
        SweepSpec(scene, (parse_axis("model.slits.0.z=0:0.1:2"),), branches="up")
    assert parse_axis("model.slits.0.z=-0.5:0.5:41").values[1] == -0.475
    assert parse_axis("model.slits.0.z=-0.5:0.5:41").values[39] == 0.475


def test_two_slits_on_one_side_at_one_height_is_a_status(tmp_path):
    scene = load_scene(SCENE, overrides=CHEAP + ['model.slits.1.side="right"'])
    spec = SweepSpec(scene.to_dict(), (parse_axis("model.slits.0.z=0.2:0.2:1"),
                                       parse_axis("model.slits.1.z=0.2:0.2:1")))
    run_sweep(spec, tmp_path, executor="serial", progress="off")
    (rec,) = _deterministic(tmp_path)
    assert rec["status"] == "invalid" and 'two slits on side "right" at z = 0.2' in rec["message"]


def test_a_point_over_its_time_limit_is_a_status(tmp_path):
    spec = SweepSpec(load_scene(SCENE, overrides=CHEAP).to_dict(), (parse_axis("model.slits.0.z=0.1:0.1:1"),
                                                                    parse_axis("model.slits.1.z=0.3:0.3:1")))
    s = run_sweep(spec, tmp_path, executor="serial", progress="off", timeout=0.01)
    (rec,) = _deterministic(tmp_path)
    assert s.statuses == {"timeout": 1} and rec["regime"] is None and rec["eps_b"] is None
    assert rec["message"] == "stopped after the time limit of 0.01 s per point"


def test_the_mesh_of_a_sweep():
    assert structure_counts(4, 80) == (20, 20, 20, 20)
    assert structure_counts(3, 80) == (27, 26, 27)     # symmetric: a layout and its mirror image
    assert structure_counts(5, 22) == (5, 4, 4, 4, 5)
    for k in range(1, 9):
        for n in (16, 40, 80, 81):
            c = structure_counts(k, n)
            assert sum(c) == n and max(c) - min(c) <= 1
            if not (n % k % 2 == 1 and k % 2 == 0):  # mirrored unless an odd remainder over even k
                assert c == c[::-1], (k, n, c)
    with pytest.raises(ValueError, match="too few"):
        structure_counts(5, 4)


def test_the_command_line_fails_fast_in_one_line(tmp_path, capsys):
    from slitcont.cli import EXIT_BAD_INPUT, main

    cases = [(["sweep", str(SCENE), "--grid", "model.slits.0.z=0:1", "--out", str(tmp_path / "a")],
              "--grid 'model.slits.0.z=0:1' is invalid: allowed KEY=LO:HI:N"),
             (["sweep", str(SCENE), "--grid", "model.slits.0.q=0:0.1:2", "--out", str(tmp_path / "b")],
              "the scene has no 'q' at model.slits[0]"),
             (["sweep", "--grid", "model.slits.0.z=0:0.1:2", "--out", str(tmp_path / "c")], "a sweep needs SCENE"),
             (["sweep", "--export", "csv", "--out", str(tmp_path / "d")], "no sweep store there"),
             (["sweep", str(SCENE), "--grid", "model.slits.0.z=0:0.1:2", "--workers", "0", "--out", str(tmp_path)],
              "--workers 0 is invalid"),
             (["map", str(tmp_path / "e")], "no sweep store there")]
    for argv, text in cases:
        assert main(argv) == EXIT_BAD_INPUT, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith("slitcont: error: ") and text in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "a").exists()  # nothing is created for a bad command


def test_the_proportional_mesh_keeps_its_own_few_problems(monkeypatch):
    """The proportional mesh keeps at most ``_PROPORTIONAL_KEEP`` compiled problems, dropping its oldest,
    whatever the structured mesh keeps (once the structured mesh's problems filled the dict, adding a
    proportional one raised StopIteration)."""
    from slitcont import sweep

    keep = sweep._PROPORTIONAL_KEEP
    scene = load_scene(ROOT / "models" / "beam_s06.toml", ["model.segments=16"])
    cache = {("classes", k): None for k in range(keep)}
    monkeypatch.setattr(sweep, "_PROBLEMS", cache)
    problem, layout, compiled = sweep._beam_problem(scene.model, "proportional")   # the classes' filled it
    assert compiled and problem.n > 0 and sum(layout.counts) == 16
    for k in range(keep - 1):
        cache[("proportional", "older", k)] = None
    oldest = next(k for k in cache if k[0] == "proportional")
    scene2 = load_scene(ROOT / "models" / "beam_s06.toml",
                        ["model.segments=16", "model.slits.0.z=0.2"])
    sweep._beam_problem(scene2.model, "proportional")
    kept = [k for k in cache if k[0] == "proportional"]
    assert len(kept) == keep and oldest not in kept
    assert sum(1 for k in cache if k[0] == "classes") == keep
