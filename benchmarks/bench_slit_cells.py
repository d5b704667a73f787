"""The closed cut's shear compliance from the continuum's cells: the rod's SLIDING_TABLE, its mesh error, the reference.

Run from the repository root with

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 PYTHONPATH=tests python benchmarks/bench_slit_cells.py [--check]

For each depth of ``slitcont.beam.SLIDING_TABLE`` computes ``E delta / Q`` by
:func:`slitcont.continuum.cells.sliding_compliance` (density 8, the table's mesh) and prints the table as
Python (to paste into ``slitcont/beam.py`` when the cells change) with its difference to the stored one;
at s = 0.2, 0.6, 0.95 also density 12 (the mesh error) and the independent bilinear code of
``tests/reference_slit_section.py`` at 40 and 80 cells. ``--check`` exits non-zero if the table differs
from the cells by more than 1e-5. Writes ``benchmarks/results/slit_cells.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
RESULTS = ROOT / "benchmarks" / "results" / "slit_cells.json"


def reference(s: float, cells: int) -> float:
    from reference_slit_section import SlitSection

    sec = SlitSection(cut=s, cells=cells, half_length=2.0)
    lever = 2.0
    a = sec.lateral(10.0, lever, 1.0, bonded=True, penalty=1e7)
    b = sec.lateral(10.0, lever, 1.0, bonded=False, penalty=1e7)
    return (b[0] - a[0]) + (b[1] - a[1]) * lever


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    from slitcont.beam import SLIDING_TABLE
    from slitcont.continuum.cells import sliding_compliance

    rows, worst = [], 0.0
    for s, stored in SLIDING_TABLE:
        t0 = time.process_time()
        r = sliding_compliance(s, density=8)
        r["stored"] = stored
        r["cpu_s"] = time.process_time() - t0
        worst = max(worst, abs(r["compliance"] / stored - 1))
        if s in (0.2, 0.6, 0.95):
            r["density_12"] = sliding_compliance(s, density=12)["compliance"]
            r["reference_40"] = reference(s, 40)
            r["reference_80"] = reference(s, 80)
        rows.append(r)
        extra = "" if "density_12" not in r else (
            f"; density 12 {r['density_12']:.6g} ({100 * (r['density_12'] / r['compliance'] - 1):+.2f} %), reference "
            f"40 cells {r['reference_40']:.6g}, 80 cells {r['reference_80']:.6g} "
            f"({100 * (r['compliance'] / r['reference_80'] - 1):+.2f} %)")
        print(f"s = {s:4.2f}: E delta / Q = {r['compliance']:.6g} (stored {stored:.6g}){extra}", flush=True)
    print("SLIDING_TABLE = (\n" + ",\n".join(f"    ({r['s']:g}, {r['compliance']:.6g})" for r in rows) + ",\n)")
    print(f"largest difference to the stored table: {worst:.2e}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({"rows": rows}, indent=1, default=float))
    return 1 if args.check and worst > 1e-5 else 0


if __name__ == "__main__":
    sys.exit(main())
