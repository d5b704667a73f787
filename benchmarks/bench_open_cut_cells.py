"""The open cut in finite-strain cells against the open cut measured on the beams (docs/continuum.md).

Run from the repository root with

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 nice python benchmarks/bench_open_cut_cells.py [--quick]

A cell (:func:`slitcont.continuum.cells.open_cut_cell`) is a strip of the beam's width t with one right
cut at mid-length, 4 t long (8 t for the length effect), its ends rigid and turned by -+ rotation / 2
(the cell is mirror-symmetric about the cut's line, as the beam about its mid-height), the top held
laterally, loaded by a fixed compressive force P (units of E t, unit depth). Along paths of increasing
end rotation at P = 0.030, 0.035, 0.040 and at the beam's own P at the middle of its rotation range
(:func:`slitcont.continuum.cells.open_cut_response`): the moment M at the cut and the rotation
concentrated there. The fit ``rotation = (M - e P) / K`` over the fully open states (every pair of the
cut open) in the beam's rotation range gives K / Tada's (``t / (72 pi int_0^s a F_M^2 da)``) and e / t; M /
(P t) at the middle of the range is read off each path. The beam's numbers are those of
``bench_rod_vs_continuum.py opencrack`` (``benchmarks/results/rod_vs_continuum.json`` when present).

Sections: the cells at s = 0.4, 0.6, 0.8, 0.95 (density 8); the mesh error (s = 0.6, density 12); the
procedure's error (the bonded cell, whose rotation at the cut should be zero); the length effect
(s = 0.6, a cell 8 t long, rows 2 t either side of the cut as on the beam).

Writes ``benchmarks/results/open_cut_cells.json`` and prints the tables of docs/continuum.md, "The open
cut in cells".
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results" / "open_cut_cells.json"
BEAM_RESULTS = ROOT / "benchmarks" / "results" / "rod_vs_continuum.json"
T = 0.125
FORCES = (0.030, 0.035, 0.040)

#: The beam's open cut (docs/continuum.md, "The open cut, measured on the beams"): the rotation range
#: compared, K / Tada's, e / t, M / (P t) at the middle rotation (continuum, rod).
BEAM = {0.4: {"range": (0.055, 0.198), "K_over_tada": 1.31, "e_over_t": 0.230, "M_over_Pt_mid": 0.391,
              "rod_M_over_Pt_mid": 0.358},
        0.6: {"range": (0.138, 0.484), "K_over_tada": 1.48, "e_over_t": 0.303, "M_over_Pt_mid": 0.464,
              "rod_M_over_Pt_mid": 0.422},
        0.8: {"range": (0.345, 0.866), "K_over_tada": 1.28, "e_over_t": 0.404, "M_over_Pt_mid": 0.480,
              "rod_M_over_Pt_mid": 0.435},
        0.95: {"range": (0.853, 1.052), "K_over_tada": None, "e_over_t": None, "M_over_Pt_mid": 0.443,
               "rod_M_over_Pt_mid": 0.422}}


def _cpu() -> float:
    return time.process_time()


def beam_reference() -> dict:
    """The beam's table, with the exact ranges, M / (P t) at the middle rotation and the beam's P there
    from the stored samples when the results file holds them."""
    ref = {s: dict(v) for s, v in BEAM.items()}
    try:
        rows = json.loads(BEAM_RESULTS.read_text())["opencrack"]["rows"]
    except (OSError, KeyError, ValueError):
        return ref
    for row in rows:
        s = row["s"]
        if s not in ref:
            continue
        lo, hi = row["continuum_fit"]["rotation_range"]
        d = sorted((r["rotation"], r["P"], r["M"]) for r in row["continuum"])
        rot, P, M = (np.array(v) for v in zip(*d))
        mid = 0.5 * (lo + hi)
        inside = (rot >= lo) & (rot <= hi)
        ref[s].update({"range": (float(lo), float(hi)), "P_mid": float(np.interp(mid, rot, P)),
                       "samples": [{"rotation": float(a), "P": float(b), "M": float(c) / T}
                                   for a, b, c in zip(rot[inside], P[inside], M[inside])],
                       "M_over_Pt_mid_samples": float(np.interp(mid, rot, M / (P * T))),
                       "P_range": (float(P[(rot >= lo) & (rot <= hi)].min()), float(P[(rot >= lo) & (rot <= hi)].max()))})
    return ref


def tada_K(s: float) -> float:
    """Tada's open-crack stiffness in units of E t^2 (unit depth): ``1 / (72 pi int_0^s a F_M^2 da)``."""
    from slitcont.beam import crack_integrals

    return 1.0 / (72 * math.pi * crack_integrals(0.0, s)[0])


def fit(samples, lo: float, hi: float, s: float) -> dict:
    """``rotation = (M - e P) / K`` over the fully open samples with ``lo <= rotation <= hi``."""
    d = np.array([(r["M"], r["P"], r["rotation"]) for r in samples
                  if lo <= r["rotation"] <= hi and r["closed"] == 0])
    out = {"points": int(len(d)), "range": [lo, hi]}
    if len(d) < 3 or np.ptp(d[:, 0]) == 0:
        return out
    A = np.c_[d[:, 0], -d[:, 1]]
    if np.ptp(d[:, 1]) == 0:      # one force: the line's slope and intercept
        (a, c), *_ = np.linalg.lstsq(np.c_[d[:, 0], np.ones(len(d))], d[:, 2], rcond=None)
        b = -c / d[0, 1]
        res = np.c_[d[:, 0], np.ones(len(d))] @ [a, c] - d[:, 2]
    else:
        (a, b), *_ = np.linalg.lstsq(A, d[:, 2], rcond=None)
        res = A @ [a, b] - d[:, 2]
    K = 1 / a
    out.update({"K": float(K), "K_over_tada": float(K / tada_K(s)), "e_over_t": float(b / a),
                "max_residual": float(np.max(np.abs(res)))})
    return out


def _interp(states, r: float):
    """M on one path at the rotation at the cut ``r`` (fully open states only; None outside)."""
    st = [x for x in states if x["closed"] == 0]
    rot = np.array([x["rotation"] for x in st])
    if len(rot) < 2 or not rot.min() <= r <= rot.max():
        return None
    o = np.argsort(rot)
    return float(np.interp(r, rot[o], np.array([x["M"] for x in st])[o]))


def at_rotation(samples, r: float, key: str = "M"):
    """``key / P`` on one path, interpolated at the rotation at the cut ``r`` (None outside the path)."""
    rot = np.array([x["rotation"] for x in samples])
    if len(rot) < 2 or not rot.min() <= r <= rot.max():
        return None
    o = np.argsort(rot)
    return float(np.interp(r, rot[o], np.array([x[key] / x["P"] for x in samples])[o]))


def run_cell(s: float, forces, density: int = 8, length: float = 4.0, hi: float = 1.0, step: float = 0.025,
             bonded_at: float | None = 0.035, log=print) -> dict:
    from slitcont.continuum.cells import open_cut_cell, open_cut_response

    t0 = _cpu()
    cell = open_cut_cell(s, density=density, width=T, length=length * T)
    out = {"s": s, "density": density, "length_over_t": length, "coordinates": cell.problem.n,
           "pairs": len(cell.problem.unilateral), "compile_cpu_s": _cpu() - t0, "paths": {}}
    rots = np.arange(step, 2.5 + 1e-9, step)
    until = hi * 1.08 + 0.02
    for P in forces:
        t1 = _cpu()
        path = open_cut_response(cell, P, rots, until=until, max_step=step)
        out["paths"][f"{P:.4f}"] = {"P": P, "states": path, "cpu_s": _cpu() - t1}
        last = path[-1] if path else {}
        log(f"  s = {s}, density {density}, {length:g} t, P = {P:.4f}: {len(path)} states, end rotation up to "
            f"{last.get('rotation_end', float('nan')):.3f}, at the cut {last.get('rotation', float('nan')):.3f}, "
            f"closed pairs at the end {last.get('closed')}, {_cpu() - t1:.1f} s", flush=True)
    if bonded_at is not None:
        t1 = _cpu()
        top = max(max((r["rotation_end"] for r in p["states"]), default=0.0) for p in out["paths"].values())
        path = open_cut_response(cell, bonded_at, rots[rots <= top + 1e-9], bonded=True, max_step=step)
        out["bonded"] = {"P": bonded_at, "states": path, "cpu_s": _cpu() - t1}
        log(f"  s = {s}: bonded at P = {bonded_at}: largest |rotation at the cut| "
            f"{max(abs(r['rotation']) for r in path):.4f} (end rotations up to {top:.3f}), {_cpu() - t1:.1f} s",
            flush=True)
    out["cpu_s"] = _cpu() - t0
    return out


def summarise(run: dict, ref: dict) -> dict:
    s = run["s"]
    lo, hi = ref["range"]
    mid = 0.5 * (lo + hi)
    paths = run["paths"]
    fixed = [p for k, p in paths.items() if any(abs(p["P"] - f) < 1e-12 for f in FORCES)]
    pooled = [r for p in fixed for r in p["states"]]
    summ = {"s": s, "density": run["density"], "length_over_t": run["length_over_t"], "range": [lo, hi],
            "fit": fit(pooled, lo, hi, s), "per_force": {}}
    for key, p in paths.items():
        st = p["states"]
        inside = [r for r in st if lo <= r["rotation"] <= hi]
        summ["per_force"][key] = {
            "P": p["P"], "fit": fit(st, lo, hi, s), "M_over_Pt_mid": at_rotation(st, mid),
            "closed_in_range": max((r["closed"] for r in inside), default=None),
            "first_fully_open_rotation": min((r["rotation"] for r in st if r["closed"] == 0), default=None),
            "max_rotation": max((r["rotation"] for r in st), default=None),
            "max_H_over_P": max((abs(r["H_over_P"]) for r in st), default=None),
            "rotation_y_minus_rotation": max((abs(r["rotation_y"] - r["rotation"]) for r in inside), default=None),
            # a snap inside one step shows as a jump of the rotation at the cut against the end rotation
            "max_rotation_rate": max((abs((b["rotation"] - a["rotation"]) / (b["rotation_end"] - a["rotation_end"]))
                                      for a, b in zip(st, st[1:])), default=None)}
    # the beam's own path: at each of the beam's samples (its P and rotation at the cut) the cell's M,
    # interpolated between the cell's paths (quadratic in P through the nearest three), then the fit
    if ref.get("samples"):
        forces = sorted(p["P"] for p in paths.values())
        pts = []
        for smp in ref["samples"]:
            Ms = [(p["P"], _interp(p["states"], smp["rotation"])) for p in paths.values()]
            Ms = sorted((f, m) for f, m in Ms if m is not None)
            if len(Ms) < 3 or not Ms[0][0] - 1e-9 <= smp["P"] <= Ms[-1][0] + 1e-9:
                continue
            near = sorted(Ms, key=lambda fm: abs(fm[0] - smp["P"]))[:3]
            c = np.polyfit([f for f, _ in near], [m for _, m in near], 2)
            pts.append({"rotation": smp["rotation"], "P": smp["P"], "M": float(np.polyval(c, smp["P"])),
                        "M_beam": smp["M"], "closed": 0})
        summ["beam_path"] = {"forces": forces, "points": len(pts), "fit": fit(pts, lo, hi, s),
                             "M_ratio": [float(min(q["M"] / q["M_beam"] for q in pts)),
                                         float(max(q["M"] / q["M_beam"] for q in pts))] if pts else None,
                             "M_ratio_mean": float(np.mean([q["M"] / q["M_beam"] for q in pts])) if pts else None}
    if "bonded" in run:
        b = run["bonded"]["states"]
        summ["bonded_max_abs_rotation"] = max(abs(r["rotation"]) for r in b)
        summ["bonded_max_abs_rotation_y"] = max(abs(r["rotation_y"]) for r in b)
        # the other measure: end rotation less the bonded cell's at the same P and M at the cut
        key = f"{run['bonded']['P']:.4f}"
        if key in paths:
            Mb = np.array([r["M"] for r in b])
            Rb = np.array([r["rotation_end"] for r in b])
            diffs = []
            for r in paths[key]["states"]:
                if lo <= r["rotation"] <= hi and Mb.min() <= r["M"] <= Mb.max():
                    diffs.append(r["rotation_end"] - float(np.interp(r["M"], Mb, Rb)) - r["rotation"])
            summ["end_minus_bonded_less_rotation"] = [float(min(diffs)), float(max(diffs))] if diffs else None
    return summ


def beam_procedure(run: dict) -> dict:
    """The run with each state's rotation at the cut taken by the beam's own procedure (``rotation_y``:
    ``b(1 - P)``, integrated over the current height)."""
    def swap(states):
        return [dict(r, rotation=r["rotation_y"]) for r in states]
    out = dict(run, paths={k: dict(p, states=swap(p["states"])) for k, p in run["paths"].items()})
    if "bonded" in run:
        out["bonded"] = dict(run["bonded"], states=swap(run["bonded"]["states"]))
    return out


def summaries_of(rec: dict, ref: dict) -> None:
    """(Re)compute every summary of ``rec`` from its stored runs."""
    rec["cells"] = [summarise(r, ref[r["s"]]) for r in rec["runs"]]
    rec["cells_beam_procedure"] = [summarise(beam_procedure(r), ref[r["s"]]) for r in rec["runs"]]
    if "mesh" in rec:
        rec["mesh"]["summary"] = summarise(rec["mesh"]["run"], ref[0.6])
    if "length" in rec:
        for k in ("8t", "4t"):
            rec["length"][f"summary_{k}"] = summarise(rec["length"][f"run_{k}"], ref[0.6])


def _g(v, fmt="{:.3f}"):
    return "-" if v is None else fmt.format(v)


def _k(f: dict) -> str:
    K = f.get("K_over_tada")
    return "-" if K is None else ("(hinge)" if K < 0 else f"{K:.2f}")


def table(summaries, ref) -> str:
    """The cells against the beam: fits (pooled over P = 0.030-0.040, at the beam's P, and on the beam's
    own (P, rotation) samples), the cell's M over the beam's there, M / (P t) at the middle rotation."""
    lines = ["| s | cell, P = 0.030-0.040 pooled: K / Tada's, e / t | cell at the beam's P: K / Tada's, e / t | "
             "cell on the beam's (P, rotation): K / Tada's, e / t | M cell / M beam there | beam: K / Tada's, "
             "e / t | M / (P t) at the middle rotation: cell at P = 0.030, 0.035, 0.040 | cell at the beam's P | "
             "beam | rod |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for sm in summaries:
        s, r, f, pf = sm["s"], ref[sm["s"]], sm["fit"], sm["per_force"]
        fixed = [pf[k]["M_over_Pt_mid"] for k in pf if any(abs(pf[k]["P"] - x) < 1e-12 for x in FORCES)]
        own = [pf[k] for k in pf if "P_mid" in r and abs(pf[k]["P"] - round(r["P_mid"], 4)) < 1e-12]
        bp = sm.get("beam_path", {})
        bf = bp.get("fit", {})
        ratio = "-" if not bp.get("M_ratio") else "{:.3f}-{:.3f}".format(*bp["M_ratio"])
        of = own[0]["fit"] if own else {}
        lines.append(f"| {s} | {_k(f)}, {_g(f.get('e_over_t'))} | {_k(of)}, {_g(of.get('e_over_t'))} "
                     f"(P = {own[0]['P'] if own else '-'}) | {_k(bf)}, {_g(bf.get('e_over_t'))} | {ratio} | "
                     f"{_g(r.get('K_over_tada'), '{:.2f}')}, {_g(r.get('e_over_t'))} | "
                     f"{', '.join(_g(v) for v in fixed)} | {_g(own[0]['M_over_Pt_mid']) if own else '-'} | "
                     f"{_g(r.get('M_over_Pt_mid'))} | {_g(r.get('rod_M_over_Pt_mid'))} |")
    return "\n".join(lines)


def study_table(rec: dict) -> str:
    """Per force: K / Tada's, e / t, M / (P t) at the middle rotation, for the mesh and length studies."""
    lines = ["| cell | P | K / Tada's | e / t | M / (P t) at the middle rotation | fit residual |",
             "| --- | --- | --- | --- | --- | --- |"]
    rows = []
    base = next((x for x in rec.get("cells", []) if x["s"] == 0.6), None)
    if base:
        rows.append(("s = 0.6, density 8, 4 t", base))
    if "mesh" in rec:
        rows.append(("s = 0.6, density 12, 4 t", rec["mesh"]["summary"]))
    if "length" in rec:
        rows += [("s = 0.6, density 8, 4 t", rec["length"]["summary_4t"]),
                 ("s = 0.6, density 8, 8 t", rec["length"]["summary_8t"])]
    for name, sm in rows:
        for v in sm["per_force"].values():
            f = v["fit"]
            lines.append(f"| {name} | {v['P']:.4f} | {_k(f)} | {_g(f.get('e_over_t'))} | {_g(v['M_over_Pt_mid'])} | "
                         f"{_g(f.get('max_residual'), '{:.4f}')} |")
    return "\n".join(lines)


def _forces(r: dict) -> list[float]:
    """P = 0.030, 0.035, 0.040 and the beam's P at the middle rotation and at both ends of its range."""
    extra = [round(r[k], 4) for k in ("P_mid",) if k in r] + [round(v, 4) for v in r.get("P_range", ())]
    return sorted(set(FORCES) | {v for v in extra if all(abs(v - f) > 1e-4 for f in FORCES)})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--s-values", type=float, nargs="+", default=[0.4, 0.6, 0.8, 0.95])
    ap.add_argument("--quick", action="store_true", help="s = 0.6 only, no mesh or length study")
    ap.add_argument("--no-mesh", action="store_true")
    ap.add_argument("--no-length", action="store_true")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--resummarise", action="store_true",
                    help="recompute the summaries and tables from the runs stored in --out (no cell is solved)")
    args = ap.parse_args(argv)
    if args.resummarise:
        rec = json.loads(args.out.read_text())
        ref = beam_reference()
        summaries_of(rec, ref)
        print(table(rec["cells"], ref))
        print("\nthe beam's procedure on the cells:\n" + table(rec["cells_beam_procedure"], ref))
        print("\n" + study_table(rec))
        args.out.write_text(json.dumps(rec, indent=1, default=float))
        return 0
    t0 = _cpu()
    wall = time.time()
    ref = beam_reference()
    rec = {"machine": {"platform": platform.platform(), "python": platform.python_version(),
                       "processor": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                       "threads": os.environ.get("OMP_NUM_THREADS")},
           "date": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), "beam": {str(k): v for k, v in ref.items()}}
    try:
        rec["commit"] = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                                       check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        rec["commit"] = None
    s_values = [0.6] if args.quick else args.s_values
    runs, summaries = [], []
    for s in s_values:
        r = ref[s]
        run = run_cell(s, _forces(r), hi=r["range"][1])
        runs.append(run)
        summaries.append(summarise(run, r))
        sm = summaries[-1]
        print(f"s = {s}: K / Tada {sm['fit'].get('K_over_tada')}, e / t {sm['fit'].get('e_over_t')} "
              f"({sm['fit']['points']} points); M / (P t) mid: "
              + ", ".join(f"{v['P']:.4f}: {v['M_over_Pt_mid']}" for v in sm["per_force"].values()), flush=True)
    rec["cells"] = summaries
    rec["runs"] = runs
    if not args.quick and not args.no_mesh:
        r = ref[0.6]
        run = run_cell(0.6, _forces(r), density=12, hi=r["range"][1], bonded_at=None)
        rec["mesh"] = {"run": run, "summary": summarise(run, r)}
        f12, f8 = rec["mesh"]["summary"]["fit"], next(x for x in summaries if x["s"] == 0.6)["fit"]
        print(f"mesh, s = 0.6: density 12 K / Tada {f12.get('K_over_tada')}, e / t {f12.get('e_over_t')}; density 8 "
              f"{f8.get('K_over_tada')}, {f8.get('e_over_t')}", flush=True)
    if not args.quick and not args.no_length:
        r = ref[0.6]
        run = run_cell(0.6, LENGTH_FORCES, length=8.0, hi=r["range"][1], bonded_at=None)
        short = run_cell(0.6, LENGTH_FORCES, length=4.0, hi=r["range"][1], bonded_at=None)
        rec["length"] = {"run_8t": run, "run_4t": short, "summary_8t": summarise(run, r),
                         "summary_4t": summarise(short, r)}
    rec["cpu_s"] = _cpu() - t0
    rec["wall_s"] = time.time() - wall
    summaries_of(rec, ref)
    print()
    print(table(rec["cells"], ref))
    print("\nthe beam's procedure on the cells:\n" + table(rec["cells_beam_procedure"], ref))
    print("\n" + study_table(rec))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rec, indent=1, default=float))
    print(f"\nwrote {args.out} ({rec['cpu_s']:.0f} CPU s)")
    return 0


#: Forces of the length study (a cell 8 t long at the beam's forces has a fold: it snaps open).
LENGTH_FORCES = (0.015, 0.020)

if __name__ == "__main__":
    raise SystemExit(main())
