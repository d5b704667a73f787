"""Benchmark: the protocol analysis's speed targets, with the host's speed beside them.

Run from the repository root with

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_protocol.py

The targets (docs/engine.md, *The protocol analysis's targets, and the host*), each after compilation
(the scene built and compiled, and analysed once, which pays CasADi's and IPOPT's lazy set-up):

- the single-slit rod, ``models/beam_s06.toml`` (N = 80, both branches, up and down): the protocol
  analysis under 0.3 s;
- the dual-slit rod, ``models/beam_dual_s2rl.toml`` (N = 80, both branches): under 0.6 s;
- the full analysis of ``models/beam_s06.toml``: under 5 s.

Each is timed ``--repeats`` times (``slitcont.pipeline.analyse``, wall and CPU of this process); the
best and the median are reported, with the host's speed (``_host.host_speed``: a fixed Python loop
and a fixed sparse factorisation) measured before and after, so that a figure from another day's
host can be compared. ``--laws`` adds the single-slit scene with the rod's other sections and slit laws
(:data:`LAWS`), ``--scenes`` other scenes (protocol analysis, no target).

The results go to ``out/benchmarks/protocol.json`` (``out/`` is not tracked by git), or with
``--write-results`` also to ``benchmarks/results/protocol.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

from _host import host_speed  # noqa: E402

#: (name, scene file, analysis, target in seconds of wall time after compilation)
CASES = (("single slit, protocol", "models/beam_s06.toml", "protocol", 0.3),
         ("dual slit, protocol", "models/beam_dual_s2rl.toml", "protocol", 0.6),
         ("single slit, full", "models/beam_s06.toml", "full", 5.0))
#: ``--laws``: the single-slit scene with the rod's other sections and slit laws (name, ``--set`` overrides).
LAWS = (("neo-Hookean section", ["model.material=neo-hookean"]),
        ("neo-Hookean section, sliding", ["model.material=neo-hookean", "model.slit_sliding=true"]),
        ("continuum law, neo-Hookean, sliding", ["model.material=neo-hookean", "model.slit_sliding=true",
                                                 "model.slit_law=continuum"]),
        ("the same, closing force", ["model.material=neo-hookean", "model.slit_sliding=true",
                                     "model.slit_law=continuum", "model.slit_force=closing"]))
LOCAL = ROOT / "out" / "benchmarks" / "protocol.json"
TRACKED = HERE / "results" / "protocol.json"


def _time_case(path: Path, analysis: str, repeats: int, sets=()) -> dict:
    from slitcont.pipeline import analyse
    from slitcont.scene import load_scene

    scene = load_scene(path, list(sets))
    w0, c0 = time.perf_counter(), time.process_time()
    first = analyse(scene, analysis)
    cold = {"wall_s": time.perf_counter() - w0, "cpu_s": time.process_time() - c0}
    walls, cpus = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        res = analyse(scene, analysis)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    if res.failures or first.failures:
        raise RuntimeError(f"{path.name} ({analysis}) failed: {res.failures or first.failures}")
    return {"first_run": cold, "wall_s": walls, "cpu_s": cpus, "best_wall_s": min(walls),
            "median_wall_s": statistics.median(walls), "best_cpu_s": min(cpus),
            "states": len(res.transitions.states), "transitions": len(res.transitions.transitions)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7, help="timed runs per case after the first (default 7)")
    ap.add_argument("--scenes", nargs="*", default=[], type=Path,
                    help="further scenes to time (protocol analysis, no target)")
    ap.add_argument("--laws", action="store_true", help="also the single-slit scene with the rod's other laws")
    ap.add_argument("--write-results", action="store_true", help=f"also write {TRACKED.relative_to(ROOT)}")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats} is invalid: allowed >= 1")
    missing = [str(p) for p in args.scenes if not p.is_file()]
    if missing:
        ap.error(f"--scenes: no such file: {', '.join(missing)}")
    cases = [(n, ROOT / f, a, t, ()) for n, f, a, t in CASES]
    if args.laws:
        cases += [(f"single slit, {n}", ROOT / CASES[0][1], "protocol", None, sets) for n, sets in LAWS]
    cases += [(f"{p.stem}, protocol", p.resolve(), "protocol", None, ()) for p in args.scenes]
    host_before = host_speed()
    rows = []
    for name, path, analysis, target, sets in cases:
        r = _time_case(path, analysis, args.repeats, sets)
        scene = str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)
        r.update(name=name, sets=list(sets), scene=scene, analysis=analysis, target_s=target,
                 meets_target=None if target is None else r["best_wall_s"] < target)
        rows.append(r)
        verdict = "" if target is None else f"  target < {target:g} s: {'PASS' if r['meets_target'] else 'FAIL'}"
        print(f"{name:44s} best {r['best_wall_s']:.3f} s, median {r['median_wall_s']:.3f} s wall "
              f"(CPU best {r['best_cpu_s']:.3f} s; the first run, with build and compilation, "
              f"{r['first_run']['wall_s']:.2f} s){verdict}",
              flush=True)
    host_after = host_speed()
    print(f"host: Python loop {host_before['python_loop_s']:.3f} / {host_after['python_loop_s']:.3f} s, "
          f"sparse LU {1e3 * host_before['sparse_lu_s']:.1f} / {1e3 * host_after['sparse_lu_s']:.1f} ms "
          "(before / after)")
    result = {"date": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), "repeats": args.repeats,
              "machine": {"platform": platform.platform(), "python": platform.python_version()},
              "host_before": host_before, "host_after": host_after, "rows": rows}
    LOCAL.parent.mkdir(parents=True, exist_ok=True)
    LOCAL.write_text(json.dumps(result, indent=1))
    if args.write_results:
        TRACKED.write_text(json.dumps(result, indent=1))
    print(f"wrote {LOCAL}" + (f" and {TRACKED}" if args.write_results else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
