"""The command line: ``slitcont run SCENE.toml --out DIR``."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

__all__ = ["main", "run_scene"]

EXIT_BAD_INPUT = 2
EXIT_NUMERICAL_FAILURE = 3


AUTO_DEFLATION_LIMIT = 4  # unilateral coordinates; above it the mode search costs minutes


def run_scene(scene, deflation: str | bool = "auto", grid: int = 21):
    """The bifurcation graph of a scene: every branch reachable from the rest state at eps_min,
    plus (with deflation) those deflated continuation discovers on ``grid`` strains.

    ``deflation``: "on"/True, "off"/False, or "auto" (on when the model has at most
    ``AUTO_DEFLATION_LIMIT`` unilateral coordinates; the skip is recorded in
    ``graph.discovery["deflation_skipped"]``). Returns ``(graph, exploration)``.
    """
    from .graph import BifurcationGraph, discover

    skipped = None
    if deflation == "auto":
        n_uni = len(scene.build_model().unilateral)
        deflation = n_uni <= AUTO_DEFLATION_LIMIT
        if not deflation:
            skipped = (f"deflation skipped: {n_uni} unilateral coordinates > {AUTO_DEFLATION_LIMIT} "
                       "(its mode search would take minutes); use --deflation on to run it")
    ex, discovery, scene_dict = discover(scene, deflation=deflation in (True, "on"), grid=grid)
    if skipped:
        discovery["deflation_skipped"] = skipped
    return BifurcationGraph.from_exploration(ex, scene=scene_dict, discovery=discovery), ex


def _table(graph) -> str:
    rows = [f"{'id':>3}  {'kind':<13} {'eps':>14} {'x_m':>11}  {'open':<6} {'stable':<6} note"]
    order = sorted(graph.points, key=lambda p: (p.kind == "endpoint", p.eps))
    for p in order:
        if p.kind == "endpoint" and p.end not in ("start",):
            continue
        note = p.continuation or (p.end or "")
        if not p.admissible:
            note = (note + " inadmissible").strip()
        rows.append(f"{p.id:>3}  {p.kind:<13} {p.eps:>14.10f} {p.x_m:>11.6f}  "
                    f"{','.join(map(str, p.open_slits)) or '-':<6} {str(p.stable):<6} {note}")
    return "\n".join(rows)


def _cmd_run(args) -> int:
    from .plot import plot_diagram, new_axes
    from .scene import load_scene

    from .hysteron_plot import write_transition_outputs

    scene = load_scene(args.scene, overrides=args.set or ())
    graph, ex = run_scene(scene, deflation="off" if args.no_deflation else args.deflation,
                          grid=args.deflation_grid)
    if "deflation_skipped" in graph.discovery:
        print("note: " + graph.discovery["deflation_skipped"])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    graph.to_json(out / "bifurcation.json")
    fig, ax = new_axes()
    plot_diagram(graph, ax=ax, show_inadmissible=not args.hide_inadmissible,
                 title=f"{scene.name}: bifurcation diagram")
    fig.savefig(out / "diagram.png", dpi=args.dpi)
    if args.panels:
        from .plot import plot_constrained_free

        plot_constrained_free(graph).savefig(out / "diagram_panels.png", dpi=args.dpi)
    tg = write_transition_outputs(ex.problem, graph, ex, scene.to_dict(), out, dpi=args.dpi)
    print(f"scene {scene.name}: {len(graph.points)} points, {len(graph.branches)} branch segments, "
          f"modes searched {graph.modes_searched}, found by {graph.discovery['method']}")
    print(_table(graph))
    print(tg.summary())
    print(f"wrote {out / 'bifurcation.json'}, {out / 'diagram.png'}, {out / 'transitions.json'} and "
          f"{out / 'transitions.png'}")
    graph.failures.extend(f for f in tg.failures if f not in graph.failures)
    if graph.failures:
        print("numerical failures (the diagram may be incomplete there):", file=sys.stderr)
        for f in graph.failures:
            print("  " + f, file=sys.stderr)
        return EXIT_NUMERICAL_FAILURE
    return 0


def _parse_vary(text: str):
    from .scene import SceneError

    key, sep, rng = text.partition("=")
    lo, sep2, hi = rng.partition(":")
    try:
        if not (sep and sep2):
            raise ValueError
        return key.strip(), (float(lo), float(hi))
    except ValueError:
        raise SceneError(f"--vary {text!r} is invalid: allowed KEY=LO:HI, e.g. "
                         "model.kappa_theta=0.005:0.2") from None


def _cmd_critical(args) -> int:
    from .critical import critical_curves
    from .plot import new_axes, plot_critical
    from .scene import SceneError, load_scene

    key, rng = _parse_vary(args.vary)
    scene = load_scene(args.scene, overrides=args.set or ())
    try:
        result = critical_curves(scene, key, rng)
    except ValueError as err:
        raise SceneError(str(err)) from None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result.to_json(out / "critical.json")
    fig, ax = new_axes()
    plot_critical(result, ax=ax, title=f"{scene.name}: critical strains against {key}")
    fig.savefig(out / "critical.png", dpi=args.dpi)
    for c in result.curves:
        ok = [e for e, a in zip(c["eps"], c["admissible"]) if a]
        span = f"{min(ok):.6g} .. {max(ok):.6g}" if ok else "inadmissible throughout"
        print(f"{c['label']:<7} {c['kind']:<13} eps over the range: {span}  ({c['status']})")
    for d in result.codim2:
        print(f"codimension two: {d['kind']} at {result.varied} = {d['value']:.12g}, eps = {d['eps']:.10f}")
    for d in result.crossings:
        print(f"crossing: {' = '.join(d['labels'])} at {result.varied} ~ {d['value']:.8g}, eps ~ {d['eps']:.8f}")
    print(f"wrote {out / 'critical.json'} and {out / 'critical.png'}")
    if result.failures:
        for f in result.failures:
            print("  " + f, file=sys.stderr)
        return EXIT_NUMERICAL_FAILURE
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="slitcont", description="Bifurcation analysis of elastic beams with slits.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="compute a scene's bifurcation diagram",
                         description="Compute every branch reachable from the rest state of a scene "
                                     "and write DIR/bifurcation.json and DIR/diagram.png.")
    run.add_argument("scene", help="scene file (TOML), e.g. models/truss.toml")
    run.add_argument("--out", required=True, help="output directory (created if missing)")
    run.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="override a scene value, e.g. --set model.kappa_theta=0.03 (repeatable)")
    run.add_argument("--hide-inadmissible", action="store_true",
                     help="leave inadmissible branch parts out of the picture")
    run.add_argument("--dpi", type=int, default=150, help="resolution of the pictures")
    run.add_argument("--panels", action="store_true",
                     help="also write diagram_panels.png: closed, free and combined solutions "
                          "(the paper's Fig. 3 B-D)")
    run.add_argument("--deflation", choices=("auto", "on", "off"), default="auto",
                     help="look for branches no path from the rest state reaches (default auto: on "
                          f"for models with at most {AUTO_DEFLATION_LIMIT} unilateral coordinates)")
    run.add_argument("--no-deflation", action="store_true", help="the same as --deflation off")
    run.add_argument("--deflation-grid", type=int, default=21, metavar="N",
                     help="number of strains at which deflation looks for new branches (default 21)")
    run.set_defaults(func=_cmd_run)
    crit = sub.add_parser("critical", help="trace the critical strains against a second parameter",
                          description="Continue eps_b, eps_o and eps_c of a scene in a second parameter "
                                      "and locate the codimension-two points (where snapping begins, "
                                      "cusps); write DIR/critical.json and DIR/critical.png.")
    crit.add_argument("scene", help="scene file (TOML)")
    crit.add_argument("--vary", required=True, metavar="KEY=LO:HI",
                      help="the scene key to vary and its range, e.g. model.kappa_theta=0.005:0.2")
    crit.add_argument("--out", required=True, help="output directory")
    crit.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scene value")
    crit.add_argument("--dpi", type=int, default=150)
    crit.set_defaults(func=_cmd_critical)
    return parser


def main(argv=None) -> int:
    from .branch import ContinuationError
    from .graph import GraphFormatError
    from .problem import ProblemError
    from .scene import SceneError
    from .settings import SettingsError

    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except (SceneError, SettingsError, ProblemError, GraphFormatError) as err:
        print(f"slitcont: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ContinuationError as err:
        print(f"slitcont: numerical failure: {err}", file=sys.stderr)
        return EXIT_NUMERICAL_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
