"""Benchmark: the paper's three dual-slit regime maps (its Fig. 4 B-D) as sweeps.

Run from the repository root with

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_sweep.py

The default is the target: the right-right, left-right and left-left maps of t = 0.125,
s = 0.75 (models/beam_dual_s2rl.toml with the sides set) on 41 x 41 grids of both slit
heights over [-0.5, 0.5] (5043 grid points, of which 597 put a slit on a clamp or two slits at
one height, on one side or cutting through together, and are stored as invalid: 4446 beams), right-buckled branch, a local process
pool on all cores; target: under 10 minutes on a 2-core machine. ``--n 11`` is a quick
version; ``--maps lr`` one map.

It reports, per map: wall time, time per computed beam (wall and worker-busy), compilations,
the statuses; and where a beam's time goes: a profile of ``--profile-beams`` beams of the
left-right map run in this process, grouped by what the engine does (continuation steps,
event location, relaxation at snaps, stability tests, probing continuations, assembly). With
``--scaling K`` it runs the first K computed points of the left-right map on a Dask
``LocalCluster`` with 1 and with 2 workers and reports the speed-up.

The results go to ``out/benchmarks/sweep.json`` and the stores to ``out/benchmarks/sweep/``
(``out/`` is not tracked by git); ``--write-results`` also writes the reference kept in the
repository, ``benchmarks/results/sweep.json``. The machine's load average is recorded at the
start and the end: on a shared machine it decides the wall times; so is the host's own speed
(``_host.host_speed``: the machines differ by 4-5 x from one day to another).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import platform
import pstats
import shutil
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

from _host import host_speed  # noqa: E402
from slitcont.scene import load_scene  # noqa: E402
from slitcont.store import SweepStore  # noqa: E402
from slitcont.sweep import SweepSpec, evaluate_point, parse_axis, run_sweep  # noqa: E402

SCENE = ROOT / "models" / "beam_dual_s2rl.toml"
MAPS = {  # name -> overrides of the scene (slit 0 right, slit 1 left)
    "rr": ['model.slits.1.side="right"'],
    "lr": [],
    "ll": ['model.slits.0.side="left"'],
}
TRACKED_RESULTS = HERE / "results" / "sweep.json"
LOCAL = ROOT / "out" / "benchmarks"
TARGET_SECONDS = 600.0

#: How the profile is grouped: (group, functions whose cumulative time it is; the first match counts).
GROUPS = (
    ("the protocol analysis (all of it)", ("quasistatic.py:protocol_analysis",)),
    ("relaxation at a snap (constrained descent, IPOPT)", ("relax.py:relax",)),
    ("probing the continuations through an end", ("quasistatic.py:probe",)),
    ("event and branch point location", ("continuation.py:_locate",)),
    ("stability tests (cone test)", ("stability.py:cone_stability",)),
    ("continuation (predictor-corrector steps)", ("continuation.py:continuation",)),
    ("assembling the document (state identification)", ("quasistatic.py:_assemble",)),
    ("classification", ("regimes.py:describe",)),
    ("  of which: Newton corrector", ("continuation.py:correct",)),
    ("  of which: Hessian factorisations", ("_modes.py:factor_hessian",)),
    ("  of which: CasADi function evaluations", ("problem.py:__call__",)),
)


def _spec(name: str, n: int, branches: str = "right") -> SweepSpec:
    scene = load_scene(SCENE, overrides=MAPS[name])
    grid = (parse_axis(f"model.slits.0.z=-0.5:0.5:{n}"), parse_axis(f"model.slits.1.z=-0.5:0.5:{n}"))
    return SweepSpec(scene.to_dict(), grid, branches=branches)


def _run_map(name: str, n: int, workers: int | None, out: Path) -> dict:
    spec = _spec(name, n)
    target = out / name
    shutil.rmtree(target, ignore_errors=True)
    s = run_sweep(spec, target, executor="process", workers=workers, progress="auto", timeout=600)
    with SweepStore.open(target) as store:
        recs = store.records(deterministic=False)
    comp = [r for r in recs if r["status"] in ("ok", "failed", "error", "timeout") and r["seconds"] is not None]
    analysis = sorted(r["seconds"] for r in comp)
    builds_new = [r["seconds_build"] for r in comp if r["compiled"]]
    builds_reused = [r["seconds_build"] for r in comp if not r["compiled"]]
    labels: dict[str, int] = {}
    for r in recs:
        if r["regime"] is not None:
            labels[r["regime"]] = labels.get(r["regime"], 0) + 1
    return {
        "map": name, "grid": f"{n} x {n}", "points": s.points, "computed_beams": len(comp),
        "statuses": s.statuses, "regimes": labels, "wall_s": s.wall, "executor": s.executor,
        "wall_per_grid_point_s": s.wall / s.points, "wall_per_beam_s": s.wall / max(len(comp), 1),
        "busy_s": s.busy, "analysis_mean_s": sum(analysis) / max(len(analysis), 1),
        "analysis_median_s": analysis[len(analysis) // 2] if analysis else None,
        "analysis_max_s": analysis[-1] if analysis else None,
        "compilations": s.compiled, "compile_mean_s": sum(builds_new) / max(len(builds_new), 1),
        "with_params_mean_s": sum(builds_reused) / max(len(builds_reused), 1),
    }


def _profile(n_beams: int) -> dict:
    """Profile ``n_beams`` computed beams of the left-right map in this process (after compiling)."""
    spec = _spec("lr", 11)
    points = [p for p in spec.points() if all(abs(v) < 0.5 for v in p[2])]
    step = max(1, len(points) // max(n_beams, 1))
    chosen = points[::step][:n_beams]
    d = spec.to_dict()
    for p in chosen:  # compile every structure first: the profile is of the analyses
        evaluate_point(d, *p)
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    for p in chosen:
        evaluate_point(d, *p)
    prof.disable()
    total = time.perf_counter() - t0
    st = pstats.Stats(prof)
    cum: dict[str, float] = {}
    for (file, line, fn), (_, _, _, ct, _) in st.stats.items():
        key = f"{Path(file).name}:{fn}"
        cum[key] = max(cum.get(key, 0.0), ct)
    groups = {}
    for group, keys in GROUPS:
        groups[group] = sum(cum.get(k, 0.0) for k in keys)
    # nesting: continuation includes location and stability; relaxation includes its own stability test
    inner = groups["event and branch point location"] + groups["stability tests (cone test)"]
    return {"beams": len(chosen), "seconds": total, "per_beam_s": total / max(len(chosen), 1),
            "cumulative_s": groups, "continuation_without_location_and_stability_s":
                groups["continuation (predictor-corrector steps)"] - inner,
            "note": "cumulative times; continuation includes location and stability tests, relaxation "
                    "includes its landing's stability test, probes include their one continuation step"}


def _scaling(k: int) -> dict:
    from distributed import LocalCluster

    spec = _spec("lr", 41)
    points = [p for p in spec.points() if all(abs(v) < 0.5 for v in p[2]) and abs(p[2][0] - p[2][1]) > 1e-9]
    chosen = points[:: max(1, len(points) // k)][:k]
    d = spec.to_dict()
    out = {}
    import concurrent.futures as cf

    for workers in (1, 2):
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                          silence_logs=40) as cluster:
            from distributed import Client

            with Client(cluster) as client:
                ex = client.get_executor(pure=False)
                list(ex.map(lambda _: None, range(workers)))  # workers up
                t0 = time.perf_counter()
                futs = [ex.submit(evaluate_point, d, *p) for p in chosen]
                recs = [f.result() for f in cf.as_completed(futs)]
                wall = time.perf_counter() - t0
        out[f"workers_{workers}"] = {"beams": len(chosen), "wall_s": wall, "per_beam_s": wall / len(chosen),
                                     "compilations": sum(r["compiled"] for r in recs),
                                     "busy_s": sum((r["seconds"] or 0) + (r["seconds_build"] or 0) for r in recs)}
    out["speedup_2_over_1"] = out["workers_1"]["wall_s"] / out["workers_2"]["wall_s"]
    return out


# ----------------------------------------------------------------------------- agreement with the paper
#: The lines and patches of the maps where the paper states a boundary: (name, overrides, grid, branches).
AGREEMENT_SWEEPS = (
    ("A_right_line", [], ["model.slits.0.z=0:0.3:31", "model.slits.1.z=0:0:1"]),
    ("C_left_line_zr0", [], ["model.slits.0.z=0:0:1", "model.slits.1.z=0:0.49:50"]),
    ("B_left_line_zr035", [], ["model.slits.0.z=0.35:0.35:1", "model.slits.1.z=0.2:0.49:30"]),
    ("D_ll_corner", ['model.slits.0.side=left', "model.slits.0.z=-0.45"],
     ["model.slits.0.z=-0.49:-0.35:8", "model.slits.1.z=0.35:0.49:8"]),
    ("B_left_line_zr035_emax015", ["protocol.eps_max=0.15"],
     ["model.slits.0.z=0.35:0.35:1", "model.slits.1.z=0.2:0.49:30"]),
)


def _line(store_dir: Path, axis: int) -> list[tuple[float, str]]:
    with SweepStore.open(store_dir) as store:
        return [(r[f"x{axis}"], r["regime"]) for r in store.records() if r["status"] == "ok"]


def _boundary(line, inside: set[str], outside: set[str]) -> dict:
    """Where a line leaves ``inside`` for ``outside``: the midpoint of the last inside and first
    outside point (with half the step as its uncertainty)."""
    pts = sorted(line)
    for (z0, a), (z1, b) in zip(pts, pts[1:]):
        if a in inside and b in outside:
            return {"z": 0.5 * (z0 + z1), "plus_minus": 0.5 * (z1 - z0), "between": [z0, a, z1, b]}
    return {"z": None, "plus_minus": None, "between": None}


def agreement(out: Path, workers: int | None) -> dict:
    """Run (or resume) the agreement sweeps and measure where the model puts the paper's boundaries."""
    for name, sets, grids in AGREEMENT_SWEEPS:
        scene = load_scene(SCENE, overrides=sets)
        spec = SweepSpec(scene.to_dict(), tuple(parse_axis(g) for g in grids), branches="right")
        run_sweep(spec, out / name, executor="process", workers=workers, resume=True, progress="auto", timeout=300)
    rows = []
    a = _boundary(_line(out / "A_right_line", 0), {"S1r"}, {"S0"})
    rows.append({"claim": "a right slit snaps only for |z_r| < 0.19 (left slit at z = 0, closed)",
                 "paper": 0.19, "slitcont": a["z"], "plus_minus": a["plus_minus"], "between": a["between"]})
    for key, title in (("B_left_line_zr035", "eps_max = 0.1"), ("B_left_line_zr035_emax015", "eps_max = 0.15")):
        b = _boundary(_line(out / key, 1), {"S0"}, {"S1l*", "S2l*,r", "S2rl", "S2r,l"})
        rows.append({"claim": f"left slits stay closed on the right branch for |z_l| < 0.265 (z_r = 0.35, {title})",
                     "paper": 0.265, "slitcont": b["z"], "plus_minus": b["plus_minus"], "between": b["between"]})
    c = _line(out / "C_left_line_zr0", 1)
    c1 = _boundary(c, {"S1r"}, {"S2r,l", "S2rl"})
    c2 = _boundary(c, {"S2r,l", "S1r"}, {"S2rl"})
    rows.append({"claim": "S2rl for |z_l| > 0.23 (z_r = 0)", "paper": 0.23, "slitcont": c2["z"],
                 "plus_minus": c2["plus_minus"], "between": c2["between"]})
    rows.append({"claim": "S1r gives way to S2r,l (z_r = 0; the paper: 'intermediate |z_l|', no value)",
                 "paper": None, "slitcont": c1["z"], "plus_minus": c1["plus_minus"], "between": c1["between"]})
    with SweepStore.open(out / "D_ll_corner") as store:
        corner = [(r["x0"], r["x1"], r["regime"]) for r in store.records() if r["status"] == "ok"]
    s2ll = [(z0, z1) for z0, z1, lab in corner if lab == "S2ll"]
    rows.append({"claim": "S2ll only where both left slits are near the clamps (the paper's corner; its "
                          "example z_l = -0.475, 0.475)", "paper": None,
                 "slitcont": {"S2ll_points": s2ll, "labels": sorted({lab for _, _, lab in corner}),
                              "smallest_|z|_with_S2ll": min((min(abs(a_), abs(b_)) for a_, b_ in s2ll), default=None)},
                 "plus_minus": 0.01, "between": None})
    for r in rows:
        if isinstance(r["paper"], float) and isinstance(r["slitcont"], float):
            r["difference"] = r["slitcont"] - r["paper"]
    return {"rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=41, help="grid points per axis (default 41, the target)")
    ap.add_argument("--maps", default="rr,lr,ll", help="which maps, comma-separated (rr, lr, ll)")
    ap.add_argument("--workers", type=int, default=None, help="process pool size (default all cores)")
    ap.add_argument("--profile-beams", type=int, default=6, help="beams profiled in this process (0: none)")
    ap.add_argument("--scaling", type=int, default=0, metavar="K",
                    help="also time K beams on a Dask LocalCluster with 1 and 2 workers")
    ap.add_argument("--agreement", action="store_true",
                    help="only the sweeps that measure the paper's stated boundaries (lines and the S2ll corner)")
    ap.add_argument("--json", type=Path, default=None, help="where to write the results (default out/benchmarks/)")
    ap.add_argument("--write-results", action="store_true", help=f"also write {TRACKED_RESULTS.relative_to(ROOT)}")
    args = ap.parse_args(argv)
    names = [m.strip() for m in args.maps.split(",") if m.strip()]
    bad = [m for m in names if m not in MAPS]
    if bad:
        ap.error(f"--maps {args.maps!r}: unknown {bad}; allowed rr, lr, ll")
    if args.agreement:
        res = agreement(LOCAL / "agreement", args.workers)
        target = args.json or LOCAL / "agreement.json"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(json.dumps(res, indent=1))
        for r in res["rows"]:
            print(json.dumps(r))
        if args.write_results:
            (HERE / "results" / "agreement.json").write_text(json.dumps(res, indent=1))
        print(f"wrote {target}")
        return 0
    args.json = args.json or LOCAL / "sweep.json"
    result = {"machine": {"platform": platform.platform(), "python": platform.python_version(),
                          "cpus": os.cpu_count(), "load_average_start": os.getloadavg(),
                          "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"), "host_speed": host_speed()},
              "target_s": TARGET_SECONDS, "maps": []}
    t0 = time.perf_counter()
    for name in names:
        row = _run_map(name, args.n, args.workers, LOCAL / "sweep")
        result["maps"].append(row)
        print(json.dumps(row), flush=True)
    total = time.perf_counter() - t0
    beams = sum(r["computed_beams"] for r in result["maps"])
    result["total_wall_s"] = total
    result["total_beams"] = beams
    # the target's 41 x 41 x 3 at the measured rate (computed beams per wall second)
    full = {"rr": 1521 - 39, "lr": 1521, "ll": 1521 - 39}  # 39 x 39 off the clamps; rr, ll less the diagonal
    if beams:
        rate = total / beams
        result["extrapolated_41x41x3_s"] = rate * sum(full.values())
        result["meets_target"] = result["extrapolated_41x41x3_s"] < TARGET_SECONDS
    if args.profile_beams:
        result["profile"] = _profile(args.profile_beams)
        print(json.dumps(result["profile"]), flush=True)
    if args.scaling:
        result["scaling"] = _scaling(args.scaling)
        print(json.dumps(result["scaling"]), flush=True)
    result["machine"]["load_average_end"] = os.getloadavg()
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=1))
    if args.write_results:
        TRACKED_RESULTS.write_text(json.dumps(result, indent=1))
    print(f"wrote {args.json}" + (f" and {TRACKED_RESULTS}" if args.write_results else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
