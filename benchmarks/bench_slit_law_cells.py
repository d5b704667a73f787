"""The continuum slit law: the rod's strip stiffness factor computed from finite-strain cells.

Run from the repository root with

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 nice python benchmarks/bench_slit_law_cells.py [--quick] [--workers 2]
        [--held-out | --shear]

For each cut depth s of the table and each compressive force P of the grid, one cell
(:func:`slitcont.continuum.cells.open_cut_cell`, density 8, 4 widths long, mirror-symmetric) is traced
at P from rest through the cut's opening (:func:`slitcont.continuum.cells.open_cut_stiffness_factor`),
and the factor kappa on the rod's fibre-law strips that reproduces its moment at the cut (the rod's exact
pivot geometry, :func:`slitcont.beam.cut_moment`) is fitted, once as one factor on every strip and once in
the ligament form kappa_k = 1 + beta P / (1 - a_k). beta at every (s, P) of the grid, for the depths whose
fits reproduce the cell (TABLE_MAX_RESIDUAL), is :data:`slitcont.beam.CONTINUUM_SLIT_TABLE`. ``--refit``
refits the table from the samples stored in the results file, without solving a cell. ``--held-out``
computes the cells at the depths the table holds out (0.75, 0.85) and compares their beta with the
table's interpolation (``benchmarks/results/slit_law_cells_held_out.json``). ``--shear`` traces cells whose cut
carries a shear (the end rotation split unevenly) against the symmetric one
(``benchmarks/results/slit_law_cells_shear.json``).

Writes ``benchmarks/results/slit_law_cells.json`` and prints the table (docs/beam.md, "The continuum
slit law").
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results" / "slit_law_cells.json"
#: The cut depths of the table (0.75 and 0.85 are held out: their cells test the interpolation in s, and 0.75
#: is the dual-slit beams' depth).
S_VALUES = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
#: The forces of the grid (units of E W): the beams' open cuts at t = 0.05-0.15 carry 0.007-0.08.
FORCES = (0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.065, 0.08)


def run_s(s: float, forces, density: int = 8) -> dict:
    from slitcont.continuum.cells import open_cut_cell, open_cut_stiffness_factor

    t0 = time.process_time()
    cell = open_cut_cell(s, density=density)
    rows, failures = [], []
    for P in forces:
        t1 = time.process_time()
        try:
            r = open_cut_stiffness_factor(cell, P)
        except RuntimeError as err:
            failures.append({"P": P, "error": str(err)})
            print(f"  s = {s}, P = {P}: {err}", flush=True)
            continue
        r["cpu_s"] = time.process_time() - t1
        rows.append(r)
        print(f"  s = {s}, P = {P:.3f}: kappa {r['factor']:.4f} (max |dM| / (P W) {r['factor_max_residual']:.4f}), "
              f"beta {r['beta']:.3f} ({r['beta_max_residual']:.4f}), "
              f"{r['states']} states, rotation {r['rotation_range'][1]:.3f}, {r['cpu_s']:.1f} s", flush=True)
    return {"s": s, "density": density, "rows": rows, "failures": failures, "cpu_s": time.process_time() - t0}


#: A row enters the table when its path reached this many opened states, a depth when its rows reproduce the
#: cell's moment to TABLE_MAX_RESIDUAL (M / (P W)): the fibre law's kinematics then describes the cell (at
#: s = 0.1 it does not: 0.036-0.063).
MIN_STATES, TABLE_MAX_RESIDUAL = 5, 0.04


def refit(run: dict) -> None:
    """Both fits of every row again from its stored samples (in place)."""
    from slitcont.continuum.cells import fit_strip_factors

    for r in run["rows"]:
        r.update(fit_strip_factors(run["s"], r["P"], r["samples"]))


def tabulate(rec: dict) -> None:
    """The table of ``rec["runs"]`` (in place): per depth, beta at every force of the grid (``None`` where the
    cell's cut did not open in MIN_STATES states)."""
    table = []
    for run in rec["runs"]:
        ok = {r["P"]: r for r in run["rows"] if r["states"] >= MIN_STATES}
        run["max_residual"] = max((r["beta_max_residual"] for r in ok.values()), default=None)
        if ok and run["max_residual"] <= TABLE_MAX_RESIDUAL:
            table.append((run["s"], *(round(ok[P]["beta"], 4) if P in ok else None for P in rec["forces"])))
    rec["table"] = table


def report(rec: dict) -> None:
    forces = rec["forces"]
    print("\n| s | uniform factor at P = " + ", ".join(f"{P:g}" for P in forces) + " | its max |dM| / (P W) | "
          "beta at the same P | its max |dM| / (P W) | in the table |")
    print("| --- | --- | --- | --- | --- | --- |")
    in_table = {row[0] for row in rec["table"]}
    for run in rec["runs"]:
        ks = {r["P"]: r for r in run["rows"] if r["states"] >= MIN_STATES}
        fac = ", ".join(f"{ks[P]['factor']:.3f}" if P in ks else "-" for P in forces)
        bet = ", ".join(f"{ks[P]['beta']:.2f}" if P in ks else "-" for P in forces)
        uni = max((r["factor_max_residual"] for r in ks.values()), default=float("nan"))
        print(f"| {run['s']} | {fac} | {uni:.4f} | {bet} | {run['max_residual'] or float('nan'):.4f} | "
              f"{'yes' if run['s'] in in_table else 'no'} |")
    print("\nCONTINUUM_SLIT_TABLE = (")
    for row in rec["table"]:
        print(f"    ({row[0]}, (" + ", ".join("None" if v is None else f"{v:g}" for v in row[1:]) + ")),")
    print(")")


#: The depths the table holds out, and where their cells' comparison with its interpolation is kept.
HELD_OUT = (0.75, 0.85)
HELD_OUT_RESULTS = ROOT / "benchmarks" / "results" / "slit_law_cells_held_out.json"


def held_out(args) -> int:
    """Cells at the held-out depths: their beta against the table's interpolation in s
    (:func:`slitcont.beam.continuum_slit_beta`), per force (docs/beam.md, *The continuum slit law*)."""
    from slitcont.beam import continuum_slit_beta

    out = args.out if args.out != RESULTS else HELD_OUT_RESULTS
    wall = time.time()
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        runs = list(ex.map(run_s, HELD_OUT, [FORCES] * len(HELD_OUT)))
    rows = []
    print("\n| s | P | the cell's beta | its max |dM| / (P W) | the table's interpolation | cell / table - 1 |")
    print("| --- | --- | --- | --- | --- | --- |")
    for run in runs:
        for r in run["rows"]:
            if r["states"] < MIN_STATES:
                continue
            table = continuum_slit_beta(run["s"], r["P"])
            rows.append({"s": run["s"], "P": r["P"], "beta": r["beta"], "residual": r["beta_max_residual"],
                         "table": table, "states": r["states"]})
            print(f"| {run['s']} | {r['P']:g} | {r['beta']:.2f} | {r['beta_max_residual']:.3f} | {table:.2f} | "
                  f"{100 * (r['beta'] / table - 1):+.1f} % |")
    rec = {"date": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), "forces": list(FORCES), "rows": rows,
           "failures": [f for run in runs for f in run["failures"]],
           "cpu_s": sum(r["cpu_s"] for r in runs), "wall_s": time.time() - wall}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rec, indent=1))
    print(f"\nwrote {out} ({rec['cpu_s']:.0f} CPU s, {rec['wall_s']:.0f} s wall)")
    return 0


#: ``--shear``: the cells with shear at the cut (depth, force), the end rotation's splits (0.5: no shear; a
#: split and its mirror image 1 - split carry opposite shears) and the rotations at the cut compared.
SHEAR_CELLS = ((0.6, 0.04), (0.9, 0.04), (0.95, 0.03))
SHEAR_SPLITS = (0.5, 0.42, 0.58)
SHEAR_ROTATIONS = (0.1, 0.2, 0.4, 0.6)
SHEAR_RESULTS = ROOT / "benchmarks" / "results" / "slit_law_cells_shear.json"


def _shear_cell(s: float, P: float) -> dict:
    from slitcont.continuum.cells import open_cut_cell, open_cut_response

    cell = open_cut_cell(s, density=8)
    out = {"s": s, "P": P, "splits": {}}
    for split in SHEAR_SPLITS:
        path = open_cut_response(cell, P, np.arange(0.025, 3.0, 0.025), split=split, max_step=0.025, until=0.8)
        closed = [r for r in path if r["closed"] == r["pairs"] and abs(r["H_over_P"]) > 1e-3]
        opened = [r for r in path if r["rotation"] > 5e-3]
        th = np.array([r["rotation"] for r in opened])
        o = np.argsort(th)

        def at(key, a, th=th, o=o, opened=opened):
            return float(np.interp(a, th[o], np.array([r[key] for r in opened])[o]))

        rows = []
        for a in SHEAR_ROTATIONS:
            if not th.size or th.max() < a:
                continue
            h = at("H_over_P", a)
            rows.append({"rotation": a, "H_over_P": h, "M_mid_over_PW": at("M_mid", a) / P,
                         "M_lower_over_PW": at("M", a) / P,
                         "slide_compliance": at("slide", a) / (h * P) if abs(h) > 1e-3 else None})
        out["splits"][str(split)] = {
            "closed_slide_compliance": closed[-1]["slide"] / (closed[-1]["H_over_P"] * P) if closed else None,
            "rows": rows}
    return out


def shear(args) -> int:
    """The open cut with shear (docs/continuum.md, *Single slits on the default mesh, every rod*): the end
    rotation split unevenly, the top held laterally, so the cut carries a shear H; the moment about the
    faces' midpoint at equal rotation against the symmetric cell's, and the faces' slide per unit shear
    (``E slide / H``, per W) open against closed."""
    wall = time.time()
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        cells = list(ex.map(_shear_cell, *zip(*SHEAR_CELLS)))
    print("\n| s | P | split | rotation | H / P | M / (P W) about the faces' midpoint (about the lower face) | "
          "E slide / H, open (closed) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for c in cells:
        for split, rec in c["splits"].items():
            for r in rec["rows"]:
                comp = "-" if r["slide_compliance"] is None or rec["closed_slide_compliance"] is None else \
                    f"{r['slide_compliance']:.2f} ({rec['closed_slide_compliance']:.2f})"
                print(f"| {c['s']} | {c['P']} | {split} | {r['rotation']} | {r['H_over_P']:+.4f} | "
                      f"{r['M_mid_over_PW']:.4f} ({r['M_lower_over_PW']:.4f}) | {comp} |")
    rec = {"date": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), "cells": cells, "wall_s": time.time() - wall}
    SHEAR_RESULTS.write_text(json.dumps(rec, indent=1))
    print(f"\nwrote {SHEAR_RESULTS} ({rec['wall_s']:.0f} s wall)")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="s = 0.6 at three forces")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--refit", action="store_true", help="refit the table from the cells stored in --out")
    ap.add_argument("--held-out", action="store_true",
                    help=f"the held-out depths {HELD_OUT} instead, each against the table's interpolation "
                         f"(written to {HELD_OUT_RESULTS.relative_to(ROOT)} unless --out is given)")
    ap.add_argument("--shear", action="store_true",
                    help=f"the open cut with shear instead (written to {SHEAR_RESULTS.relative_to(ROOT)})")
    args = ap.parse_args(argv)
    if args.shear:
        return shear(args)
    if args.held_out:
        return held_out(args)
    s_values, forces = ((0.6,), (0.02, 0.035, 0.05)) if args.quick else (S_VALUES, FORCES)
    if args.refit:
        rec = json.loads(args.out.read_text())
        for run in rec["runs"]:
            refit(run)
        tabulate(rec)
        report(rec)
        args.out.write_text(json.dumps(rec, indent=1))
        return 0
    wall = time.time()
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        runs = list(ex.map(run_s, s_values, [forces] * len(s_values)))
    rec = {"machine": {"platform": platform.platform(), "python": platform.python_version(),
                       "cpus": os.cpu_count(), "threads": os.environ.get("OMP_NUM_THREADS")},
           "date": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), "forces": list(forces),
           "runs": runs, "cpu_s": sum(r["cpu_s"] for r in runs), "wall_s": time.time() - wall}
    tabulate(rec)
    report(rec)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rec, indent=1))
    print(f"\nwrote {args.out} ({rec['cpu_s']:.0f} CPU s, {rec['wall_s']:.0f} s wall)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
