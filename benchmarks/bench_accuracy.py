"""The speed/accuracy trade of the beam model, measured (docs/accuracy.md).

Run from the repository root with

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MPLBACKEND=Agg python benchmarks/bench_accuracy.py [--quick | --full]

For the paper's single-slit beam (``models/beam_s06.toml``: t = 0.125, right slit at z = 0,
depth s = 0.6; ``--full`` adds s = 0.95) it measures the error of eps_b, eps_o, eps_c (the
protocol analysis's walk on the right-buckled branch, :func:`slitcont.regimes.classify`) and of
x_m at fixed strains (exact points of the walk, ``numerics.user_params``; up: 0.048 closed,
0.07 and 0.09 open; down: 0.053, inside the hysteresis loop) against a fine reference, for

- the number of segments N (fibre law, 8 strips),
- the number of contact strips (N = 80),
- the slit law (the pivot law against N),
- the tolerances (newton_tol, location_tol) and the largest step ds_max,
- the truss (``models/truss_snapping.toml``), the crudest tier,
- the presets ``fast``, ``balanced``, ``accurate`` (the scene key ``preset``),

with the time (wall and CPU) of the model build (sympy), of the compilation (CasADi) and of the
protocol and the full analysis after compilation, and the peak memory (``ru_maxrss``) of the
process. Every configuration runs in a fresh child process (its build and compilation are cold,
its memory its own); the protocol analysis is timed on its second run (the first includes
CasADi's lazy set-up), except where ``repeat = 1``. A child stopped by ``--timeout`` during the
full analysis still returns its protocol analysis.

``--quick`` (the default: s = 0.6, N up to 160, strips up to 16, the reference N = 320 with 32
strips) measured 3.3 minutes of CPU (6.4 minutes wall on a shared 2-core machine). ``--full``
adds N = 320, 32 strips, s = 0.95 and the issue's reference, N = 640 with 32 strips (about 2
minutes per depth); ``--reference N,STRIPS`` sets another.

The results go to ``out/benchmarks/accuracy[_quick].json`` (``out/`` is not tracked by git), or
with ``--write-results`` to the reference kept in the repository,
``benchmarks/results/accuracy[_quick].json``; rows finished so far are kept in a ``.partial.json``
next to it, and ``--reuse JSON`` takes identical configurations from an earlier file
(``--rerun TEXT`` runs those whose name contains TEXT again). ``--figure`` draws the Pareto plot
(error against CPU time) into ``docs/figures/accuracy_pareto.png`` (tracked); ``--plot-only
JSON`` draws it from a results file. A markdown table is printed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

BEAM_SCENE = ROOT / "models" / "beam_s06.toml"
TRUSS_SCENE = ROOT / "models" / "truss_snapping.toml"
LOCAL = ROOT / "out" / "benchmarks"
FIGURE = ROOT / "docs" / "figures" / "accuracy_pareto.png"
#: x_m is read at these strains: (drive, eps). Up: closed buckled (0.048), open (0.07, 0.09);
#: down: open inside the hysteresis loop (0.053; s = 0.6: eps_c = 0.0512 < 0.053 < eps_o = 0.0549).
XM_POINTS = (("up", 0.048), ("up", 0.07), ("up", 0.09), ("down", 0.053))
#: Tolerance tiers: (newton_tol, location_tol).
TOLERANCES = {"tight": (1e-10, 1e-10), "medium": (1e-8, 1e-7), "loose": (1e-6, 1e-5)}


# ----------------------------------------------------------------------------- one configuration
def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # kB on Linux


def _xm_at(curve: dict, drive: str, eps: float) -> float | None:
    """x_m of the walk's exact point at ``eps`` on the way ``drive`` (a user point of the walk)."""
    e, x = curve["eps"], curve["x_m"]
    hits = [i for i, v in enumerate(e) if abs(v - eps) <= 1e-12]
    if not hits:
        return None
    # the walk goes up to eps_max and then down: the first hit is on the way up, the last down
    i = hits[0] if drive == "up" else hits[-1]
    if drive == "down" and len(hits) < 2:
        return None
    return float(x[i])


def run_config(cfg: dict, report=None) -> dict:
    """Build, compile and analyse one configuration; the measurements as plain data.

    ``report(partial)`` is called with the measurements so far before the full analysis (a
    child killed by its time limit during it still returns its protocol analysis)."""
    t0 = time.perf_counter()
    from slitcont import pipeline
    from slitcont.regimes import classify
    from slitcont.scene import load_scene

    out: dict = {"config": cfg, "import_s": time.perf_counter() - t0, "rss_import_mb": _rss_mb()}
    user = sorted({e for _, e in XM_POINTS})
    over = ["protocol.branches=right", "protocol.direction=cycle",
            f"numerics.user_params=[{', '.join(repr(e) for e in user)}]"]
    if cfg["tier"] == "truss":
        path = TRUSS_SCENE
    else:
        path = BEAM_SCENE
        over.append(f"model.slits.0.s={cfg['s']!r}")
        if cfg.get("preset"):
            # the preset decides segments, strips and tolerances: the file's explicit keys are removed
            over.append(f'preset="{cfg["preset"]}"')
        else:
            over += [f'model.slit_law="{cfg["law"]}"', f"model.segments={cfg['N']}",
                     f"model.strips={cfg['strips']}"]
    if cfg.get("tol"):
        nt, lt = TOLERANCES[cfg["tol"]]
        over += [f"numerics.newton_tol={nt!r}", f"numerics.location_tol={lt!r}"]
    if cfg.get("ds_max"):
        over += [f"numerics.ds_max={cfg['ds_max']!r}", f"numerics.ds={min(0.002, cfg['ds_max'])!r}"]
    if cfg.get("preset"):
        import tomllib

        raw = tomllib.loads(path.read_text())
        for k in ("segments", "strips"):
            raw["model"].pop(k, None)
        for k in ("newton_tol", "location_tol"):
            raw.get("numerics", {}).pop(k, None)
        from slitcont.scene import Scene

        scene = Scene.from_dict(raw, over)
    else:
        scene = load_scene(path, over)
    out["scene"] = {"model": scene.model.to_dict(), "numerics": scene.numerics,
                    "preset": getattr(scene, "preset", None)}
    t0, c0 = time.perf_counter(), time.process_time()
    model = scene.build_model()
    out["build_s"], out["build_cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    t0, c0 = time.perf_counter(), time.process_time()
    problem = model.problem()
    out["compile_s"], out["compile_cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    out["n"], out["unilateral"] = int(problem.n), len(problem.unilateral)
    out["rss_compiled_mb"] = _rss_mb()
    st = scene.settings()
    d = scene.to_dict()
    times, cpu = [], []
    for _ in range(cfg.get("repeat", 2)):
        t0, c0 = time.perf_counter(), time.process_time()
        res = pipeline.protocol_analysis(problem, st, branches="right", scene_dict=d)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    out["protocol_s"], out["protocol_runs_s"] = times[-1], times
    out["protocol_cpu_s"], out["protocol_runs_cpu_s"] = cpu[-1], cpu
    out["rss_protocol_mb"] = _rss_mb()
    sides = (scene.model.side,) if cfg["tier"] == "truss" else None
    reg = classify(res.graph, "right", sides=sides)
    out.update(eps_b=reg.eps_b, eps_o=reg.eps_o, eps_c=reg.eps_c, label=reg.label,
               failures=list(res.failures))
    curve = next(c for c in res.curves if c["branch"] == "right")
    out["x_m"] = {f"{dr}@{e}": _xm_at(curve, dr, e) for dr, e in XM_POINTS}
    out["rss_peak_mb"] = _rss_mb()
    if cfg.get("full"):
        if report is not None:
            report(dict(out, full_s=None, full_status="not finished"))
        t0, c0 = time.perf_counter(), time.process_time()
        graph, ex, tg = pipeline.full_analysis(problem, st, scene_dict=d)
        out["full_s"], out["full_cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
        out["full_branches"] = len(ex.branches)
        out["full_failures"] = list(graph.failures)
        out["rss_full_mb"] = _rss_mb()
        out["full_status"] = "ok"
    out["rss_peak_mb"] = _rss_mb()
    return out


def run_child(cfg: dict, timeout: float) -> dict:
    """:func:`run_config` in a fresh Python process (cold build, its own peak memory)."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, __file__, "--child", json.dumps(cfg)], capture_output=True,
                           text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired as err:
        text = err.stdout.decode() if isinstance(err.stdout, bytes) else (err.stdout or "")
        lines = [ln for ln in text.splitlines() if ln.startswith("{")]
        if not lines:
            return {"config": cfg, "status": "timeout", "timeout_s": timeout}
        r = json.loads(lines[-1])   # the protocol analysis finished; the full analysis did not
        r["status"], r["full_status"], r["process_wall_s"] = "ok", f"timeout after {timeout:.0f} s", timeout
        return r
    wall = time.perf_counter() - t0
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        return {"config": cfg, "status": "error", "stderr": p.stderr[-2000:], "wall_s": wall}
    r = json.loads(lines[-1])
    r["status"], r["process_wall_s"] = "ok", wall
    return r


# ----------------------------------------------------------------------------- the grid
def beam(name, N=80, strips=8, law="fibre", s=0.6, **kw) -> dict:
    return {"name": name, "tier": "beam", "N": N, "strips": strips if law == "fibre" else 1, "law": law,
            "s": s, **kw}


def grid(full: bool, reference: tuple[int, int], s_values) -> list[dict]:
    Ns = (10, 20, 40, 80, 160, 320) if full else (10, 20, 40, 80, 160)
    strips = (1, 2, 4, 8, 16, 32) if full else (1, 2, 4, 8, 16)
    cfgs = []
    for s in s_values:
        tag = f"s={s}"
        first = s == s_values[0]   # the second depth: the sweeps, full analyses only against N
        cfgs.append(beam(f"reference {tag}", N=reference[0], strips=reference[1], s=s, group="reference",
                         repeat=1, full=False))
        for N in Ns:
            cfgs.append(beam(f"fibre N={N} strips=8 {tag}", N=N, s=s, group="N", full=N <= 160 or full))
        for k in strips:
            if k != 8:
                # with at most 4 unilateral coordinates the full analysis runs deflation (its "auto"):
                # 50 s at 1 strip, 2 minutes at 2, more than 4 minutes at 4 (stopped), so it is left
                # out at 4, and at 1 and 2 in --quick
                cfgs.append(beam(f"fibre N=80 strips={k} {tag}", strips=k, s=s, group="strips",
                                 full=first and k != 4 and (full or k > 8)))
        for N in Ns[1:]:
            cfgs.append(beam(f"pivot N={N} {tag}", N=N, law="pivot", s=s, group="law",
                             full=first and (N == 80 or full)))
        if first:
            for tol in ("medium", "loose"):
                cfgs.append(beam(f"fibre N=80 strips=8 tol={tol} {tag}", s=s, tol=tol, group="tolerance"))
            for ds in (0.0025, 0.01, 0.02):
                cfgs.append(beam(f"fibre N=80 strips=8 ds_max={ds} {tag}", s=s, ds_max=ds, group="step"))
        for preset in ("fast", "balanced", "accurate"):
            cfgs.append({"name": f"preset {preset} {tag}", "tier": "beam", "preset": preset, "s": s,
                         "group": "preset", "full": s == 0.6})
        if not full:
            break   # --quick: s = 0.6 only
    cfgs.append({"name": "truss (truss_snapping.toml)", "tier": "truss", "group": "truss", "full": True})
    return cfgs


# ----------------------------------------------------------------------------- errors and table
def add_errors(rows: list[dict]) -> None:
    """Relative errors against the reference of the same s (the truss against s = 0.6's)."""
    refs = {r["config"]["s"]: r for r in rows if r["config"].get("group") == "reference" and r["status"] == "ok"}
    for r in rows:
        if r["status"] != "ok":
            continue
        ref = refs.get(r["config"].get("s", 0.6))
        if ref is None:
            continue
        err = {}
        for k in ("eps_b", "eps_o", "eps_c"):
            a, b = r.get(k), ref.get(k)
            err[k] = None if a is None or b is None else abs(a - b) / abs(b)
        xs = []
        for k, b in ref["x_m"].items():
            a = r["x_m"].get(k)
            if a is not None and b is not None and r["config"]["tier"] == "beam":
                xs.append(abs(a - b) / abs(b))
        err["x_m"] = max(xs) if xs else None
        vals = [v for v in err.values() if v is not None]
        err["max"] = max(vals) if len(vals) == 4 or r["config"]["tier"] == "truss" else None
        r["error"] = err


def _pct(v) -> str:
    if v is None:
        return "—"
    if v == 0:
        return "0"
    return f"{100 * v:.2g} %" if v >= 1e-4 else f"{100 * v:.1e} %"


def _sec(v) -> str:
    return "—" if v is None else (f"{v:.2f} s" if v < 10 else f"{v:.0f} s")


def _cpu(r: dict, stage: str) -> float | None:
    """CPU seconds of a stage (the wall time where no CPU time was recorded)."""
    v = r.get(f"{stage}_cpu_s")
    return r.get(f"{stage}_s") if v is None else v


def _full_cell(r: dict) -> str:
    if r.get("full_s") is not None:
        return _sec(_cpu(r, "full"))
    return r.get("full_status") or "—"


def table(rows: list[dict]) -> str:
    head = ("| configuration | n | eps_b err | eps_o err | eps_c err | x_m err (max) | build | compile | "
            "protocol | full | peak RSS |\n"
            "| (times: CPU seconds, one core) | | | | | | sympy | CasADi | after compilation | | |")
    first, second = head.split("\n")
    lines = [first, "| " + " | ".join(["---"] * 11) + " |", second]
    for r in rows:
        c = r["config"]
        if r["status"] != "ok":
            lines.append(f"| {c['name']} | {r['status']} |" + " |" * 9)
            continue
        e = r.get("error", {})
        if c.get("group") == "reference":
            errs = ["(reference)"] * 4
        else:
            errs = [_pct(e.get(k)) for k in ("eps_b", "eps_o", "eps_c", "x_m")]
        lines.append(f"| {c['name']} | {r['n']} | " + " | ".join(errs) + f" | {_sec(_cpu(r, 'build'))} | "
                     f"{_sec(_cpu(r, 'compile'))} | {_sec(_cpu(r, 'protocol'))} | {_full_cell(r)} | "
                     f"{r['rss_peak_mb']:.0f} MB |")
    return "\n".join(lines)


def _quantities(r: dict) -> dict:
    q = {k: r.get(k) for k in ("eps_b", "eps_o", "eps_c")}
    q.update({f"x_m {k}": v for k, v in r["x_m"].items()})
    return q


def convergence(rows: list[dict]) -> dict:
    """How converged the reference is: observed orders in N (8 strips: N = 80, 160, 320) and in the
    strips (N = 80: 8, 16, 32), and the error they imply for the finest run of each sweep
    (Richardson: ``|q_h - q_h/2| / (2^p - 1)``), relative to the reference value."""
    out: dict = {}
    for s in sorted({r["config"].get("s") for r in rows if r["config"].get("group") == "reference"}):
        ok = {r["config"]["name"]: r for r in rows if r["status"] == "ok" and r["config"].get("s") == s}
        ref = next((r for r in ok.values() if r["config"].get("group") == "reference"), None)
        if ref is None:
            continue
        res: dict = {"reference": _quantities(ref)}
        for label, names in (("segments", [f"fibre N={n} strips=8 s={s}" for n in (80, 160, 320)]),
                             ("strips", [f"fibre N=80 strips={k} s={s}" if k != 8 else f"fibre N=80 strips=8 s={s}"
                                         for k in (8, 16, 32)])):
            if not all(n in ok for n in names):
                continue
            qs = [_quantities(ok[n]) for n in names]
            est = {}
            for k, v in res["reference"].items():
                a, b, c = (q.get(k) for q in qs)
                if None in (a, b, c, v) or b == c or a == b:
                    est[k] = None
                    continue
                ratio = abs(a - b) / abs(b - c)
                p = math.log2(ratio) if ratio > 1 else None
                err = abs(b - c) / (2 ** p - 1) if p else None
                est[k] = {"order": p, "finest_error": None if err is None else err / abs(v)}
            res[label] = est
        out[str(s)] = res
    return out


def convergence_table(conv: dict) -> str:
    lines = ["| s | quantity | reference value | order in N | error of N = 320 (est.) | order in strips | "
             "error of 32 strips (est.) |", "| " + " | ".join(["---"] * 7) + " |"]
    for s, res in conv.items():
        for k, v in res["reference"].items():
            if v is None:
                continue
            cells = []
            for label in ("segments", "strips"):
                e = res.get(label, {}).get(k)
                cells += ["—", "—"] if not e else [f"{e['order']:.2f}" if e["order"] else "—", _pct(e["finest_error"])]
            lines.append(f"| {s} | {k} | {v:.6g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- Pareto plot
def pareto_figure(rows: list[dict], path: Path) -> None:
    """Error against CPU time at s = 0.6: the strains (top) and x_m (bottom), against the protocol
    analysis's time (left) and a new beam's (build + compile + protocol, right)."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    fig = Figure(figsize=(8.0, 6.4), layout="constrained")
    axes = fig.subplots(2, 2, sharey="row", sharex="col")
    styles = {"N": ("o-", "tab:blue", "fibre, 8 strips: N"), "strips": ("s-", "tab:green", "fibre, N = 80: strips"),
              "law": ("^-", "tab:orange", "pivot law: N"), "tolerance": ("v", "tab:purple", "N = 80, looser tolerances"),
              "step": ("D", "tab:brown", "N = 80, other ds_max"), "preset": ("*", "k", "presets"),
              "truss": ("X", "tab:red", "truss")}
    order = {"N": "N", "law": "N", "strips": "strips"}

    def err(r, which):
        e = r.get("error", {})
        if which == "x_m":
            return e.get("x_m")
        vals = [e.get(k) for k in ("eps_b", "eps_o", "eps_c")]
        return max(vals) if None not in vals else None

    for i, which in enumerate(("strains", "x_m")):
        for j, key in enumerate(("protocol", "total")):
            ax = axes[i, j]
            for group, (marker, color, label) in styles.items():
                pts = []
                for r in rows:
                    c = r["config"]
                    if c.get("group") != group or r["status"] != "ok" or c.get("s", 0.6) != 0.6:
                        continue
                    e = err(r, which)
                    if e is None:
                        continue
                    t = _cpu(r, "protocol") if key == "protocol" else \
                        _cpu(r, "build") + _cpu(r, "compile") + _cpu(r, "protocol")
                    name = c.get("preset") or (str(c.get(order[group])) if group in order else "")
                    pts.append((t, max(e, 1e-6), name, c.get(order.get(group, "N"), 0)))
                if not pts:
                    continue
                pts.sort(key=lambda p: p[3])
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker, color=color, label=label,
                        ms=10 if group == "preset" else 5, lw=1)
                for t, e, name, _ in pts:
                    if name:
                        ax.annotate(name, (t, e), textcoords="offset points", xytext=(3, 3), fontsize=6,
                                    color=color)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(ScalarFormatter())
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.grid(True, which="major", lw=0.3)
            if i == 1:
                ax.set_xlabel("CPU s, protocol analysis after compilation" if key == "protocol" else
                              "CPU s, build + compile + protocol (a new beam)")
        axes[i, 0].set_ylabel("largest relative error of eps_b, eps_o, eps_c" if which == "strains" else
                              "largest relative error of x_m")
    handles: dict = {}
    for ax in (axes[0, 1], axes[1, 1]):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    axes[1, 1].legend(list(handles.values()), list(handles), fontsize=6, frameon=False, loc="upper right")
    fig.suptitle("beam t = 0.125, right slit z = 0, s = 0.6, against N = 640, 32 strips (one core)", fontsize=9)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150)


# ----------------------------------------------------------------------------- main
def machine() -> dict:
    import casadi
    import numpy as np

    m = {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version(),
         "numpy": np.__version__, "casadi": casadi.__version__,
         "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS")}
    try:
        with open("/proc/cpuinfo") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        m["cpu_model"] = names[0] if names else None
    except OSError:
        pass
    return m


def _commit() -> dict:
    """The commit measured, and whether the library's files differ from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "slitcont"], cwd=ROOT, capture_output=True,
                               text=True).stdout.split("\n")
        return {"head": head, "slitcont_modified": sorted(ln[3:] for ln in dirty if ln.strip())}
    except OSError:
        return {}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="the small grid (default; ~10 min on one core)")
    mode.add_argument("--full", action="store_true", help="the large grid (N = 320, 32 strips, s = 0.95)")
    ap.add_argument("--reference", default=None, help="N,STRIPS of the reference (quick 320,32; full 640,32)")
    ap.add_argument("--reference-timeout", type=float, default=1800.0)
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per configuration")
    ap.add_argument("--only", default=None, help="run only configurations whose name contains this")
    ap.add_argument("--groups", default=None,
                    help="run only these groups (comma-separated: N, strips, law, tolerance, step, preset, truss)")
    ap.add_argument("--reuse", action="append", default=[], metavar="JSON",
                    help="take the rows of identical configurations from this results file (repeatable)")
    ap.add_argument("--rerun", action="append", default=[], metavar="TEXT",
                    help="with --reuse: run again the configurations whose name contains TEXT (repeatable)")
    ap.add_argument("--write-results", action="store_true",
                    help="write the tracked benchmarks/results/accuracy[_quick].json")
    ap.add_argument("--figure", action="store_true", help="draw docs/figures/accuracy_pareto.png")
    ap.add_argument("--plot-only", default=None, metavar="JSON", help="only draw the figure from a results file")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child is not None:
        def report(partial):
            print(json.dumps(partial, default=float), flush=True)

        report(run_config(json.loads(a.child), report))
        return 0
    if a.plot_only:
        rows = json.loads(Path(a.plot_only).read_text())["rows"]
        add_errors(rows)
        pareto_figure(rows, FIGURE)
        print("wrote", FIGURE)
        return 0
    full = a.full
    ref = tuple(int(v) for v in (a.reference or ("640,32" if full else "320,32")).split(","))
    cfgs = grid(full, ref, (0.6, 0.95))
    if a.only:
        cfgs = [c for c in cfgs if a.only in c["name"] or c.get("group") == "reference"]
    if a.groups:
        keep = set(a.groups.split(",")) | {"reference"}
        cfgs = [c for c in cfgs if c.get("group") in keep]
    reused: dict[str, dict] = {}
    for p in a.reuse:
        for r in json.loads(Path(p).read_text())["rows"]:
            if r.get("status") == "ok":
                reused[json.dumps(r["config"], sort_keys=True)] = r
    t_start = time.perf_counter()
    load0 = os.getloadavg()
    rows = []
    if a.write_results:
        path = HERE / "results" / ("accuracy.json" if full else "accuracy_quick.json")
    else:
        path = LOCAL / ("accuracy.json" if full else "accuracy_quick.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".partial.json")
    for cfg in cfgs:
        timeout = a.reference_timeout if cfg.get("group") == "reference" else a.timeout
        key = json.dumps(cfg, sort_keys=True)
        again = any(t in cfg["name"] for t in a.rerun)
        r = dict(reused[key], reused=True) if key in reused and not again else run_child(cfg, timeout)
        rows.append(r)
        if r["status"] == "ok":
            print(f"{cfg['name']}: n = {r['n']}, eps_b {r['eps_b']}, eps_o {r['eps_o']}, eps_c {r['eps_c']}, "
                  f"build {r['build_s']:.2f} s, compile {r['compile_s']:.2f} s, protocol {r['protocol_s']:.2f} s"
                  + (f", full {r['full_s']:.2f} s" if r.get("full_s") else f", full {r.get('full_status')}") + f", {r['rss_peak_mb']:.0f} MB",
                  flush=True)
        else:
            print(f"{cfg['name']}: {r['status']} {r.get('stderr', '')[-600:]}", flush=True)
        partial.write_text(json.dumps({"rows": rows}, default=float))   # a stopped run keeps its rows
    add_errors(rows)
    conv = convergence(rows)
    result = {"benchmark": "accuracy", "mode": "full" if full else "quick", "reference": list(ref),
              "scene": str(BEAM_SCENE.relative_to(ROOT)), "xm_points": [list(p) for p in XM_POINTS],
              "tolerances": TOLERANCES, "machine": machine(), "commit": _commit(), "loadavg_start": load0,
              "loadavg_end": os.getloadavg(), "wall_s": time.perf_counter() - t_start, "convergence": conv,
              "rows": rows}
    path.write_text(json.dumps(result, indent=1, default=float))
    partial.unlink(missing_ok=True)
    print()
    print(table(rows))
    print()
    print(convergence_table(conv))
    print()
    print(f"total {result['wall_s']:.0f} s; wrote {path}")
    if a.figure:
        pareto_figure(rows, FIGURE)
        print("wrote", FIGURE)
    return 0


if __name__ == "__main__":
    sys.exit(main())
