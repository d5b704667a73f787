"""The command line: ``slitcont run SCENE.toml --out DIR``, ``slitcont critical``, ``slitcont sweep`` and
``slitcont map``.

Everything that can be checked before the computation is checked first, and fast: the
arguments, the scene (parsed and validated without importing sympy, CasADi or scipy) and the
output directory. A bad input ends in one line on stderr, ``slitcont: error: ...``, and exit
code 2; a numerical failure in exit code 3.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import os
import sys
import tempfile
import time
from pathlib import Path

from ._outputs import AUTO_DEFLATION_LIMIT, OUTPUTS

__all__ = ["main", "build_parser", "OutputError", "EXIT_BAD_INPUT", "EXIT_NUMERICAL_FAILURE", "RUN_OUTPUTS",
           "PROTOCOL_OUTPUTS", "CRITICAL_OUTPUTS", "SWEEP_OUTPUTS", "MAP_OUTPUTS"]

log = logging.getLogger("slitcont.cli")

EXIT_BAD_INPUT = 2
EXIT_NUMERICAL_FAILURE = 3
EXIT_INTERNAL_ERROR = 4
EXIT_INTERRUPTED = 130

#: The files ``slitcont run`` writes (full and protocol analysis) and the deflation limit: the
#: pipeline's (``slitcont._outputs``, a module without imports, so ``--help`` stays fast).
RUN_OUTPUTS = OUTPUTS["full"]
PROTOCOL_OUTPUTS = OUTPUTS["protocol"]
#: What ``slitcont critical`` writes into ``--out``.
CRITICAL_OUTPUTS = (
    ("critical.json", "the critical-strain curves and the codimension-two points "
                      "(schema slitcont/schemas/critical-curves.schema.json)"),
    ("critical.png", "the curves against the varied parameter"),
)


class OutputError(ValueError):
    """The output directory cannot be used (an existing file, a path under a file, not writable)."""


# ----------------------------------------------------------------------------- checks before the run
_OUT_ALLOWED = "allowed a writable directory, existing or to be created"


def _check_out(text: str, names) -> Path:
    """What can be said about ``--out`` without touching the file system (before the scene is
    read): not an existing file, not under a file, no directory where an output file goes."""
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise OutputError(f'--out = "{text}" is an existing file: {_OUT_ALLOWED}')
    parent = out
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise OutputError(f'--out = "{text}" lies under the file "{parent}": {_OUT_ALLOWED}')
    for name in names:
        target = out / name
        if target.exists() and not target.is_file():
            raise OutputError(f'--out = "{text}": {target} exists and is not a file, so it cannot be '
                              f"written: {_OUT_ALLOWED}")
    return out


def _prepare_out(text: str, names) -> Path:
    """Create the output directory and check that the files ``names`` can be written there.

    Raises :class:`OutputError` naming ``--out`` and what is wrong.
    """
    out = _check_out(text, names)
    allowed = _OUT_ALLOWED
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".slitcont-write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputError(f'--out = "{text}" is not writable ({err.strerror or err}): {allowed}') from None
    return out


# ----------------------------------------------------------------------------- progress
class _Stages:
    """A tqdm bar over the analysis stages (on stderr), with each stage's time logged.

    The engine reports no progress inside a stage yet; the bar says which stage runs and
    for how long.
    """

    def __init__(self, names, mode: str = "auto"):
        from tqdm import tqdm
        from tqdm.contrib.logging import logging_redirect_tqdm

        disable = {"on": False, "off": True}.get(mode)  # None: only on a terminal
        self.names = list(names)
        self.bar = tqdm(total=len(self.names), file=sys.stderr, disable=disable, leave=False,
                        bar_format="{desc} | stage {n_fmt}/{total_fmt} | {elapsed} elapsed")
        self._redirect = contextlib.ExitStack()
        if not self.bar.disable:  # log lines (-v) above the bar, not through it
            self._redirect.enter_context(logging_redirect_tqdm())
        self.times: dict[str, float] = {}

    @contextlib.contextmanager
    def __call__(self, name: str):
        self.bar.set_description_str(name)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.times[name] = time.perf_counter() - t0
            log.info("%s: %.2f s", name, self.times[name])
            self.bar.update(1)
            self.bar.refresh()  # every stage's end is shown, however fast (tqdm throttles updates)

    def close(self) -> None:
        self._redirect.close()
        self.bar.close()


@contextlib.contextmanager
def _no_stage(name: str):
    yield


# ----------------------------------------------------------------------------- the report
def _fixed(x: float, digits: int) -> str:
    """``x`` with ``digits`` decimals, never ``-0.000000``."""
    text = f"{x:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def _start_point(graph):
    """The node of the rest state the continuation started from, or None."""
    for p in graph.points:
        if p.kind == "endpoint" and p.end == "start":
            return p
    starts = [b for b in graph.branches if b.origin == "start" and b.eps]
    if not starts:
        return None
    first = min(starts, key=lambda b: b.eps[0])
    return next((p for p in graph.points if p.id == first.start), None)


def _open_text(graph, open_coordinates) -> str:
    """The slits open at a point: ``0`` slit 0 open, ``0:0.38`` slit 0 partly open (that fraction of
    its contact coordinates, a fibre slit's strips), ``-`` none; the strips themselves are detail."""
    from .states import open_fractions, open_text

    groups = graph.slits or [[i] for i in range(len(graph.unilateral))]
    return open_text(open_fractions([open_coordinates], groups))


def _strip_of(graph, coordinate) -> str:
    """``strip 3/8 of slit 0`` for a contact coordinate of a slit of several, else ``""``."""
    for k, members in enumerate(graph.slits or []):
        if coordinate in members and len(members) > 1:
            return f"strip {list(members).index(coordinate) + 1}/{len(members)} of slit {k}"
    return ""


def _table(graph) -> tuple[str, int]:
    """The point table and its number of rows (the start, then special points by strain).

    Window ends (``p_max``/``p_min`` endpoints) are left out; a branch that ended anywhere
    else (a failure) is listed with how it ended. The open column speaks of slits
    (:func:`_open_text`); a slit event of one strip says which.
    """
    rows = [f"{'id':>3}  {'kind':<13} {'eps':>14} {'x_m':>11}  {'open':<8} {'stable':<6} note"]
    start = _start_point(graph)

    def row(p, kind, open_slits, note):
        if not p.admissible:
            note = (note + " inadmissible").strip()
        if p.kind in ("slit_opening", "slit_closing") and p.coordinate is not None:
            note = ", ".join(t for t in (note, _strip_of(graph, p.coordinate)) if t)
        return (f"{p.id:>3}  {kind:<13} {_fixed(p.eps, 10):>14} {_fixed(p.x_m, 6):>11}  "
                f"{_open_text(graph, open_slits):<8} {str(p.stable):<6} {note}")

    shown = []
    if start is not None:
        mode = next((b.open_slits for b in graph.branches if b.origin == "start" and b.start == start.id),
                    start.open_slits)
        also = "" if start.kind == "endpoint" else f"; also a {start.kind} node"
        shown.append(row(start, "start", mode, f"rest state at eps_min{also}"))
    for p in sorted(graph.points, key=lambda p: p.eps):
        if p is start or (p.kind == "endpoint" and p.end in ("p_max", "p_min", "start")):
            continue
        note = p.continuation or (f"branch ended: {p.end}" if p.kind == "endpoint" else "")
        shown.append(row(p, p.kind, p.open_slits, note))
    if any(len(m) > 1 for m in (graph.slits or [])):  # the legend above the header: the rows are points
        rows.insert(0, "open: slit indices; k:f = slit k partly open, fraction f of its strips")
    return "\n".join(rows + shown), len(shown)


def _print_warnings(scene) -> None:
    for w in scene.warnings():
        print(f"slitcont: warning: {w}", file=sys.stderr)


def _cmd_run(args) -> int:
    from .scene import load_scene

    analysis = args.analysis
    if analysis is None:  # the scene's choice: read it without the heavy imports
        analysis = "full"
    outputs = PROTOCOL_OUTPUTS if analysis == "protocol" else RUN_OUTPUTS
    names = [n for n, _ in outputs if n != "diagram_panels.png" or args.panels]
    _check_out(args.out, names)  # fast, before the scene (a beam's start check imports sympy)
    scene = load_scene(args.scene, overrides=args.set or ())
    if args.analysis is None and scene.protocol.analysis != analysis:
        analysis = scene.protocol.analysis
        outputs = PROTOCOL_OUTPUTS if analysis == "protocol" else RUN_OUTPUTS
        names = [n for n, _ in outputs if n != "diagram_panels.png" or args.panels]
        _check_out(args.out, names)
    out = _prepare_out(args.out, names)  # created only for a valid scene
    _print_warnings(scene)
    deflation = "off" if args.no_deflation else args.deflation
    from .pipeline import reads_closing_force

    closing = reads_closing_force(scene.model)
    stages = (["build the model", "compile the problem"] + (["closing-force fixed point"] if closing else [])
              + (["continuation", "bifurcation graph", "transition graph", "pictures"] if analysis == "full" else
                 ([] if closing else ["protocol analysis"]) + ["pictures"]))
    stage = _Stages(stages, args.progress)
    try:
        from . import pipeline

        result = pipeline.analyse(scene, analysis, deflation=deflation, grid=args.deflation_grid,
                                  branches=args.branches, stage=stage)
        pipeline.write(result, out, dpi=args.dpi, panels=args.panels, hide_inadmissible=args.hide_inadmissible,
                       stage=stage)
    finally:
        stage.close()
    tg = result.transitions
    if analysis == "full":
        graph = result.graph
        if "deflation_skipped" in graph.discovery:
            print("note: " + graph.discovery["deflation_skipped"])
        table, n_rows = _table(graph)
        print(f"scene {scene.name}: {n_rows} points listed (the start and the special points; the "
              f"branch ends at the window's edges are in bifurcation.json), {len(graph.branches)} branch "
              f"segments, modes searched: {len(graph.modes_searched)}, found by {graph.discovery['method']}")
        print(table)
    else:
        print(f"scene {scene.name}: protocol analysis (slow compression to eps_max and back, "
              f"{scene.protocol.branches if args.branches is None else args.branches} branch(es)): "
              f"{len(tg.states)} states visited, {len(tg.transitions)} transitions, "
              f"{result.protocol.seconds:.2f} s")
        for walk, switches in zip(result.protocol.curves, result.protocol.switches):
            path = " -> ".join([switches[0]["from"]] + [f"{s['to']} ({s['drive']} {s['eps']:.6f})"
                                                        for s in switches]) if switches else "no transition"
            print(f"  {walk['branch']}: {path}")
    print(tg.summary())
    fixed = tg.method.get("slit_force")
    if fixed:
        forces = ", ".join(f"slit {c} at {'the buckling force' if f is None else f'{f:.6f} EA'}"
                           for c, f in enumerate(fixed["forces"]))
        print(f"the continuum slit law read at each slit's closing force: {forces} ({len(fixed['runs'])} "
              f"protocol analyses, {'converged' if fixed['converged'] else 'NOT converged'})")
    written = [str(out / n) for n in names]
    print(f"wrote {', '.join(written[:-1])} and {written[-1]}")
    if result.failures:
        print("numerical failures (the results may be incomplete there):", file=sys.stderr)
        for f in result.failures:
            print("  " + f, file=sys.stderr)
        return EXIT_NUMERICAL_FAILURE
    return 0


def _parse_vary(text: str):
    from .scene import SceneError

    key, sep, rng = text.partition("=")
    lo, sep2, hi = rng.partition(":")
    try:
        if not (sep and sep2 and key.strip()):
            raise ValueError
        lo, hi = float(lo), float(hi)
    except ValueError:
        raise SceneError(f"--vary {text!r} is invalid: allowed KEY=LO:HI, e.g. "
                         "model.kappa_theta=0.005:0.2") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):  # before any heavy import
        raise SceneError(f"--vary range {lo!r}:{hi!r} is invalid: allowed lo < hi, both finite")
    return key.strip(), (lo, hi)


def _cmd_critical(args) -> int:
    from .scene import SceneError, load_scene

    key, rng = _parse_vary(args.vary)
    names = [n for n, _ in CRITICAL_OUTPUTS]
    _check_out(args.out, names)
    scene = load_scene(args.scene, overrides=args.set or ())
    out = _prepare_out(args.out, names)
    _print_warnings(scene)
    stage = _Stages(["critical curves", "picture"], args.progress)
    try:
        with stage("critical curves"):
            from .critical import critical_curves

            try:
                result = critical_curves(scene, key, rng)
            except ValueError as err:
                raise SceneError(str(err)) from None
        with stage("picture"):
            from .plot import new_axes, plot_critical

            result.to_json(out / "critical.json")
            fig, ax = new_axes()
            plot_critical(result, ax=ax, title=f"{scene.name}: critical strains against {key}")
            fig.savefig(out / "critical.png", dpi=args.dpi)
    finally:
        stage.close()
    for c in result.curves:
        ok = [e for e, a in zip(c["eps"], c["admissible"]) if a]
        span = f"{min(ok):.6g} .. {max(ok):.6g}" if ok else "inadmissible throughout"
        print(f"{c['label']:<7} {c['kind']:<13} eps over the range: {span}  ({c['status']})")
    for d in result.codim2:
        print(f"codimension two: {d['kind']} at {result.varied} = {d['value']:.12g}, eps = {d['eps']:.10f}")
    for d in result.crossings:
        near = "=" if d["status"] == "converged" else "~"
        print(f"crossing: {' = '.join(d['labels'])} at {result.varied} {near} {d['value']:.8g}, "
              f"eps {near} {d['eps']:.8f} ({d['status']}; bracket {d['bracket'][0]:.6g} .. {d['bracket'][1]:.6g})")
    print(f"wrote {out / 'critical.json'} and {out / 'critical.png'}")
    if result.failures:
        for f in result.failures:
            print("  " + f, file=sys.stderr)
        return EXIT_NUMERICAL_FAILURE
    return 0


# ----------------------------------------------------------------------------- sweep, map
#: What ``slitcont sweep`` writes into ``--out``.
SWEEP_OUTPUTS = (
    ("sweep.sqlite", "one record per grid point (inputs, regime, eps_b, eps_o and eps_c of each slit, "
                     "stable states counted, status, failures, timing); schema in docs/sweeps.md"),
    ("sweep.csv / sweep.parquet", "with --export csv|parquet: the records as a table"),
)
#: What ``slitcont map`` writes (``slitcont.maps.MAP_FILES``, kept here for ``--help``).
MAP_OUTPUTS = (
    ("regimes.png", "the regime of each grid point, coloured, with the boundaries between regimes"),
    ("eps_o.png", "the first strain at which a slit snaps open"),
    ("eps_c.png", "the last strain at which a slit snaps shut"),
    ("hysteresis.png", "eps_o - eps_c, the width of the outermost hysteresis loop"),
)


def _cmd_sweep(args) -> int:
    from .scene import SceneError, load_scene
    from .store import STORE_NAME, StoreError
    from .sweep import GridError, SweepSpec, parse_axis

    try:
        if args.export is not None:
            if args.scene is not None or args.grid:
                raise GridError("--export reads an existing sweep: give --out DIR only (no SCENE, no --grid)")
            from .store import SweepStore

            with SweepStore.open(args.out) as store:
                target = store.export(args.export)
            print(f"wrote {target} ({args.export}, from {Path(args.out) / STORE_NAME})")
            return 0
        if args.scene is None or not args.grid:
            raise GridError("a sweep needs SCENE and at least one --grid KEY=LO:HI:N (or --export with --out)")
        axes = tuple(parse_axis(g) for g in args.grid)
        if args.workers is not None and args.workers < 1:
            raise GridError(f"--workers {args.workers} is invalid: allowed an integer >= 1")
        if args.timeout is not None and not (args.timeout >= 0 and math.isfinite(args.timeout)):
            raise GridError(f"--timeout {args.timeout} is invalid: allowed seconds >= 0 (0: no limit)")
        if args.serial and args.scheduler:
            raise GridError("--serial and --scheduler exclude each other: allowed one executor")
        _check_out(args.out, [STORE_NAME])
        store_path = Path(args.out) / STORE_NAME
        if store_path.exists() and not args.resume:
            raise StoreError(f"{store_path} exists: resume it with --resume, or give another --out")
        scene = load_scene(args.scene, overrides=args.set or ())
        spec = SweepSpec(scene.to_dict(), axes, branches=args.branches,
                         count_at=tuple(args.count_at) if args.count_at else None, mesh=args.mesh)
        _prepare_out(args.out, [STORE_NAME])
    except (GridError, StoreError) as err:
        raise SceneError(str(err)) from None
    _print_warnings(scene)
    from .sweep import run_sweep

    executor = "serial" if args.serial else ("dask" if args.scheduler else "process")
    try:
        summary = run_sweep(spec, args.out, executor=executor, workers=args.workers, scheduler=args.scheduler,
                            resume=args.resume, progress=args.progress, timeout=args.timeout or None)
    except (GridError, StoreError) as err:
        raise SceneError(str(err)) from None
    counts = ", ".join(f"{k} {v}" for k, v in sorted(summary.statuses.items()))
    print(f"sweep {scene.name}: {summary.points} grid points, {summary.skipped} already stored, "
          f"{summary.computed} computed in {summary.wall:.1f} s on {summary.executor} "
          f"({summary.per_beam:.2f} s per point, {summary.busy:.1f} s busy, {summary.compiled} compilations); "
          f"records: {counts}")
    print(f"wrote {summary.store}")
    bad = sum(summary.statuses.get(k, 0) for k in ("failed", "error", "timeout"))
    if bad:
        print(f"numerical failures at {bad} grid points (status failed/error/timeout; their messages are in the "
              f"store's message and failures_json columns)", file=sys.stderr)
        return EXIT_NUMERICAL_FAILURE
    return 0


def _cmd_map(args) -> int:
    from .scene import SceneError
    from .store import STORE_NAME, StoreError

    names = [n for n, _ in MAP_OUTPUTS]
    try:
        source = Path(args.sweep)
        if not (source / STORE_NAME).is_file() and not (source.is_file() and source.suffix == ".sqlite"):
            raise StoreError(f'"{args.sweep}": no sweep store there (slitcont sweep writes DIR/{STORE_NAME})')
        out = args.out if args.out is not None else str(source if source.is_dir() else source.parent)
        _check_out(out, names)
        from .maps import sweep_grid

        grid = sweep_grid(source)
        out_dir = _prepare_out(out, names)
    except (StoreError, ValueError) as err:
        raise SceneError(str(err)) from None
    from .maps import write_maps

    written = write_maps(grid, out_dir, dpi=args.dpi)
    print(f"wrote {', '.join(map(str, written))}")
    return 0


# ----------------------------------------------------------------------------- the parser
def _files_text(outputs) -> str:
    width = max(len(n) for n, _ in outputs)
    return "\n".join(f"  {n:<{width}}  {what}" for n, what in outputs)


_EXIT_TEXT = ("exit codes: 0 done; 2 bad input (scene, --set, --out: one line on stderr, before any "
              "computation); 3 numerical failure (listed on stderr with where it happened; the files are "
              "written when the analysis finished); 4 internal error (a bug: one line, -v for the traceback)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``slitcont`` (``run``, ``critical``, ``sweep``, ``map``)."""
    from . import __version__

    verbose = argparse.ArgumentParser(add_help=False)
    verbose.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                         help="log what each stage does and how long it takes")
    parser = argparse.ArgumentParser(
        prog="slitcont", description="Bifurcation analysis of elastic beams with slits.",
        epilog=_EXIT_TEXT, parents=[verbose])
    parser.add_argument("--version", action="version", version=f"slitcont {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{run,critical,sweep,map}")
    fmt = argparse.RawDescriptionHelpFormatter
    run = sub.add_parser(
        "run", help="compute a scene's bifurcation diagram and transition graph", parents=[verbose],
        formatter_class=fmt,
        description="Compute every branch of a scene in its strain window (continuation from the "
                    "rest state, branch and mode switching, deflation for branches no path "
                    "reaches) and the hysteron transition graph. Files written into DIR:\n\n"
                    + _files_text(RUN_OUTPUTS),
        epilog=_EXIT_TEXT)
    run.add_argument("scene", help="scene file (TOML, format in docs/scenes.md), e.g. models/truss.toml")
    run.add_argument("--out", required=True, metavar="DIR",
                     help="output directory (created if missing; checked before the computation)")
    run.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="override a scene value, e.g. --set model.kappa_theta=0.03 (repeatable)")
    run.add_argument("--hide-inadmissible", action="store_true",
                     help="leave inadmissible branch parts out of diagram.png")
    run.add_argument("--dpi", type=int, default=150,
                     help="resolution of the PNG pictures in dots per inch (default 150)")
    run.add_argument("--panels", action="store_true",
                     help="also write diagram_panels.png: closed, free and combined solutions "
                          "(the paper's Fig. 3 B-D)")
    run.add_argument("--deflation", choices=("auto", "on", "off"), default="auto",
                     help="look for branches no path from the rest state reaches (default auto: on "
                          f"for models with at most {AUTO_DEFLATION_LIMIT} unilateral coordinates)")
    run.add_argument("--no-deflation", action="store_true", help="the same as --deflation off")
    run.add_argument("--deflation-grid", type=int, default=21, metavar="N",
                     help="number of strains at which deflation looks for new branches (default 21)")
    run.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                     help="a progress bar over the stages on stderr (default auto: when stderr is "
                          "a terminal)")
    run.add_argument("--analysis", choices=("full", "protocol"), default=None,
                     help="full: every branch in the window (the files above); protocol: only what a "
                          "slow compression and decompression visits, much faster (writes "
                          + ", ".join(n for n, _ in PROTOCOL_OUTPUTS) + "); default: the scene's "
                          "protocol.analysis")
    run.add_argument("--branches", choices=("both", "right", "left"), default=None,
                     help="with --analysis protocol: the buckling branch to follow at a symmetric "
                          "pitchfork (default: the scene's protocol.branches)")
    run.set_defaults(func=_cmd_run)
    crit = sub.add_parser(
        "critical", help="trace the critical strains against a second parameter", parents=[verbose],
        formatter_class=fmt,
        description="Continue eps_b, eps_o and eps_c of a scene in a second parameter and locate "
                    "the codimension-two points (where snapping begins, cusps). Files written "
                    "into DIR:\n\n" + _files_text(CRITICAL_OUTPUTS),
        epilog=_EXIT_TEXT)
    crit.add_argument("scene", help="scene file (TOML)")
    crit.add_argument("--vary", required=True, metavar="KEY=LO:HI",
                      help="the scene key to vary and its range, e.g. model.kappa_theta=0.005:0.2")
    crit.add_argument("--out", required=True, metavar="DIR",
                      help="output directory (created if missing; checked before the computation)")
    crit.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scene value")
    crit.add_argument("--dpi", type=int, default=150,
                      help="resolution of the PNG picture in dots per inch (default 150)")
    crit.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                      help="a progress bar over the stages on stderr (default auto: when stderr is "
                           "a terminal)")
    crit.set_defaults(func=_cmd_critical)
    sweep = sub.add_parser(
        "sweep", help="one protocol analysis per point of a grid of scene values, into a SQLite store",
        parents=[verbose], formatter_class=fmt,
        description="Move the scene to every point of the grid (as --set would), run the protocol "
                    "analysis there, classify the buckled branch (the paper's regimes S0, S1r, S2rl, ...) "
                    "and store one record per point, each in its own transaction: a killed sweep resumes "
                    "with --resume without redoing or losing a finished point. Points where the scene "
                    "rejects the layout (a slit on a clamp, two slits on one side at one height) are "
                    "stored with status invalid. Files written into DIR:\n\n" + _files_text(SWEEP_OUTPUTS),
        epilog=_EXIT_TEXT.replace("3 numerical failure", "3 numerical failure at some grid points"))
    sweep.add_argument("scene", nargs="?", default=None, help="scene file (TOML); not with --export")
    sweep.add_argument("--grid", action="append", metavar="KEY=LO:HI:N",
                       help="an axis of the grid: N values of the scene key from LO to HI, e.g. "
                            "model.slits.0.z=-0.5:0.5:41 (repeatable; the grid is their product)")
    sweep.add_argument("--out", required=True, metavar="DIR", help="the sweep directory (DIR/sweep.sqlite)")
    sweep.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scene value first")
    sweep.add_argument("--branches", choices=("right", "left", "both"), default="right",
                       help="buckled branch(es) the protocol follows (default right: the paper's maps)")
    sweep.add_argument("--count-at", type=float, nargs="+", metavar="EPS",
                       help="strains at which the stable states visited are counted (default the window's ends)")
    sweep.add_argument("--mesh", choices=("classes", "proportional"), default="classes",
                       help="classes (default): one compiled structure per ordering of the slits and "
                            "mid-length, reused with new parameters; proportional: the run command's grid at "
                            "every point (a compilation per point)")
    sweep.add_argument("--workers", type=int, default=None, metavar="N",
                       help="processes of the local pool (default all cores)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", default=None,
                       help="run on a Dask distributed cluster, e.g. tcp://127.0.0.1:8786")
    sweep.add_argument("--serial", action="store_true", help="run in this process, one point after another")
    sweep.add_argument("--resume", action="store_true",
                       help="continue the sweep stored in DIR (same scene, grid and options)")
    sweep.add_argument("--timeout", type=float, default=600.0, metavar="SECONDS",
                       help="give a grid point up after this long (status timeout; default 600, 0: no limit; "
                            "not on a Dask cluster, whose workers run tasks in threads)")
    sweep.add_argument("--export", choices=("csv", "parquet"), default=None,
                       help="write DIR/sweep.csv or DIR/sweep.parquet from the store (no SCENE)")
    sweep.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                       help="a progress bar with rate and ETA on stderr (default auto: on a terminal)")
    sweep.set_defaults(func=_cmd_sweep)
    smap = sub.add_parser(
        "map", help="draw the regime map and the eps_o, eps_c and hysteresis maps of a two-axis sweep",
        parents=[verbose], formatter_class=fmt,
        description="Read DIR/sweep.sqlite (a sweep over two keys) and draw its maps. Files written "
                    "(into DIR unless --out):\n\n" + _files_text(MAP_OUTPUTS), epilog=_EXIT_TEXT)
    smap.add_argument("sweep", metavar="DIR", help="a sweep directory (or its sweep.sqlite)")
    smap.add_argument("--out", default=None, metavar="DIR", help="where to write the pictures (default DIR)")
    smap.add_argument("--dpi", type=int, default=150, help="resolution of the PNG pictures (default 150)")
    smap.set_defaults(func=_cmd_map)
    return parser


def _bad_input_errors() -> tuple[type, ...]:
    """The exception types that mean bad input (exit 2).

    Only modules already imported can have raised theirs, so none is imported here: a scene
    error stays fast.
    """
    from .scene import SceneError
    from .settings import SettingsError

    out = [SceneError, SettingsError, OutputError]
    mod = sys.modules.get("slitcont.problem")
    if mod is not None:
        out.append(mod.ProblemError)
    return tuple(out)


def _numerical_errors() -> tuple[type, ...]:
    """A failed continuation, and a result document that cannot be written (the CLI reads no
    documents, so a format error here is a computed result JSON cannot hold)."""
    out = []
    for module, name in (("slitcont.branch", "ContinuationError"), ("slitcont.graph", "GraphFormatError"),
                         ("slitcont.hysteron", "TransitionGraphFormatError"),
                         ("slitcont.critical", "CriticalFormatError")):
        mod = sys.modules.get(module)
        if mod is not None:
            out.append(getattr(mod, name))
    return tuple(out)


def main(argv=None) -> int:
    """Run the command line; returns the exit code (0, 2 bad input, 3 numerical failure)."""
    args = build_parser().parse_args(argv)
    verbose = getattr(args, "verbose", False)  # -v before or after the subcommand
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("slitcont: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as err:  # noqa: BLE001 - sorted into the documented exit codes, else re-raised
        if isinstance(err, _bad_input_errors()):
            print(f"slitcont: error: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if isinstance(err, _numerical_errors()):
            print(f"slitcont: numerical failure: {err}", file=sys.stderr)
            return EXIT_NUMERICAL_FAILURE
        if verbose:
            raise
        where = _where(err)
        if isinstance(err, _arithmetic_errors()):
            print(f"slitcont: numerical failure in {where}: {type(err).__name__}: {err}", file=sys.stderr)
            return EXIT_NUMERICAL_FAILURE
        print(f"slitcont: internal error in {where}: {type(err).__name__}: {err} (a bug: run again with -v "
              "for the traceback and report it with the scene)", file=sys.stderr)
        return EXIT_INTERNAL_ERROR


def _arithmetic_errors() -> tuple[type, ...]:
    """Floating-point trouble (overflow, a singular matrix) that escaped the engine's own checks."""
    import numpy as np

    out = [ArithmeticError, np.linalg.LinAlgError]
    mod = sys.modules.get("slitcont._linalg")
    if mod is not None:
        out.append(mod.FactorizationError)
    return tuple(out)


def _where(err: BaseException) -> str:
    """``module.py:line (function)`` of the innermost frame inside slitcont, else the innermost."""
    import traceback

    frames = traceback.extract_tb(err.__traceback__)
    ours = [f for f in frames if f"{os.sep}slitcont{os.sep}" in f.filename]
    f = (ours or frames)[-1]
    path = f.filename.split(f"{os.sep}slitcont{os.sep}")[-1]
    return f"slitcont/{path}:{f.lineno} ({f.name})"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
