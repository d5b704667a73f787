"""The paper's claims (models/fig*.toml, [[expect]]) with the rod's section and slit options changed.

Run from the repository root with

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 PYTHONPATH=tests python benchmarks/bench_paper_rods.py

Each claim's beam (its ``claim_scene``: the slits it removes) is analysed by the protocol analysis at the scene's
resolution with the default rod (Hooke's section, the scenes' own setting), with ``model.material =
"neo-hookean"`` and ``model.slit_sliding = true``, and with that rod's continuum slit law read at each slit's
closing force (``model.slit_law = "continuum"``, ``model.slit_force = "closing"``: the rod closest to the
continuum tier, docs/continuum.md). For
each the claim's qualitative checks (regime, the sequence of slit events, the number of stable states at the
stated strains) are evaluated as ``tests/test_paper_scenes.py`` does; the strains are printed, not checked (the
scenes' numbers are the Hookean rod's). Writes ``benchmarks/results/paper_rods.json``.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
RESULTS = ROOT / "benchmarks" / "results" / "paper_rods.json"
VARIANTS = {"hookean": [], "neo-hookean, sliding": ["model.material=neo-hookean", "model.slit_sliding=true"],
            "continuum law, closing force": ["model.material=neo-hookean", "model.slit_sliding=true",
                                             "model.slit_law=continuum", "model.slit_force=closing"]}


def qualitative(claim, got) -> dict:
    """Which of the claim's qualitative checks hold (None: the claim makes none of that kind)."""
    out = {"complete": got["complete"] and not got["failures"]}
    out["regime"] = None if claim.regime is None else got["regime"] == claim.regime
    if claim.transitions is not None:
        want = [{"drive": t.drive, "open": sorted(t.open), "close": sorted(t.close), "smooth": t.smooth}
                for t in claim.transitions]
        have = [{k: e[k] for k in ("drive", "open", "close", "smooth")} for e in got["events"]]
        out["sequence"] = have == want
    else:
        out["sequence"] = None
    out["stable_counts"] = None if not claim.stable_at else all(got["counts"].get(e) == n for e, n in claim.stable_at)
    return out


def main() -> int:
    from test_paper_scenes import SCENES, facts

    from slitcont.pipeline import analyse
    from slitcont.scene import load_scene

    rows = []
    for path in SCENES:
        for index, claim in enumerate(load_scene(path).expect):
            row = {"scene": path.stem, "claim": claim.claim, "reproduced_in_scene": claim.reproduced}
            for name, sets in VARIANTS.items():
                scene = load_scene(path, overrides=sets).claim_scene(index)
                c0 = time.process_time()
                got = facts(analyse(scene, "protocol"), claim)
                row[name] = {"checks": qualitative(claim, got), "regime": got["regime"], "strains": got["strains"],
                             "cpu_s": time.process_time() - c0}
            rows.append(row)
            print(f"{path.stem}[{index}]: " + "; ".join(
                f"{name} {row[name]['regime']} {row[name]['checks']} eps_o {row[name]['strains']['eps_o']} eps_c "
                f"{row[name]['strains']['eps_c']}" for name in VARIANTS), flush=True)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({"rows": rows}, indent=1, default=float))
    names = list(VARIANTS)
    print("| scene [claim] | the scene's verdict (Hooke) | " + " | ".join(f"{n}: regime, checks" for n in names)
          + " | eps_o, eps_c (" + " -> ".join(names) + ") |\n|" + " --- |" * (3 + len(names)))
    f = lambda x: "—" if x is None else f"{x:.4f}"  # noqa: E731
    for r in rows:
        def cell(v):
            bad = [k for k, ok in v["checks"].items() if ok is False]
            return f"{v['regime']}, {'all hold' if not bad else 'fails: ' + ', '.join(bad)}"
        strains = " -> ".join(f"{f(r[n]['strains']['eps_o'])}, {f(r[n]['strains']['eps_c'])}" for n in names)
        print(f"| {r['scene']} | {'reproduced' if r['reproduced_in_scene'] else 'not reproduced'} | "
              + " | ".join(cell(r[n]) for n in names) + f" | {strains} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
