"""The slit section in 2D: the fibre law and the paper's stop hole against plane-stress contact FE.

Run from the repository root with

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 PYTHONPATH=.:tests python benchmarks/bench_slit_section.py

(about 3 minutes). Recorded in docs/beam.md ("The slit section in 2D"); results in
``benchmarks/results/slit_section.json``. Four studies:

1. the open crack under pure moment against Tada's compliance, 20/40/80 cells across;
2. the extra rotation of the section under a unit compression at eccentricity
   ``e = M/P`` (units of W): the fibre (line-spring) law, the 2D crack, the 2D cut
   ending in the specimens' stop hole (diameter 0.2 W, far edge at depth s);
3. the beam (t = 0.125, N = 80, right slit at z = 0) with strips read off the
   2D hole law (the slope breaks of its extra rotation; its linear part, the
   closed hole's bilateral compliance, left out): eps_o, eps_c;
4. the single-pivot law with the pivot moved towards the ligament, s = 0.95: the
   closing strain a section rotating about a point at that offset allows.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parent / "tests"))

from reference_slit_section import SlitSection  # noqa: E402
from test_beam_support import beam_settings, critical_strains  # noqa: E402
from slitcont.beam import Slit, beam_model, beam_params, crack_integrals, strip_law  # noqa: E402
from slitcont.explore import explore  # noqa: E402
from slitcont.graph import BifurcationGraph  # noqa: E402

T = 0.125
HOLE = 0.2                                   # 2 mm in a 10 mm wide beam
ECC = np.round(np.arange(0.0, 0.5001, 0.025), 4)


def line_spring(s, e, strips=400):
    return sum(max(0.0, e - ek) / K for ek, K in strip_law(1.0, s, "fibre", strips))


def study_open_crack():
    rows = []
    for cells in (20, 40, 80):
        intact = SlitSection(0.0, cells=cells).rotation(0.0, 1.0)[0]
        for s in (0.3, 0.6, 0.8):
            fem = SlitSection(s, cells=cells).rotation(0.0, 1.0)[0] - intact
            tada = 72 * math.pi * crack_integrals(0.0, s)[0]
            rows.append(dict(cells=cells, s=s, fem=fem, tada=tada, ratio=fem / tada))
            print(f"  cells {cells:3d}  s {s:.2f}  FE {fem:9.4f}  Tada {tada:9.4f}  ratio {fem / tada:.4f}")
    return rows


def study_closure(cells=40):
    intact_section = SlitSection(0.0, cells=cells)
    intact = np.array([intact_section.rotation(1.0, e)[0] for e in ECC])
    out = {"e": ECC.tolist()}
    for s in (0.6, 0.8, 0.95):
        crack = SlitSection(s, cells=cells)
        holed = SlitSection(s - HOLE, HOLE, cells=cells)
        out[str(s)] = dict(
            line_spring=[line_spring(s, e) for e in ECC],
            crack=(np.array([crack.rotation(1.0, e)[0] for e in ECC]) - intact).tolist(),
            hole=(np.array([holed.rotation(1.0, e)[0] for e in ECC]) - intact).tolist())
        r = out[str(s)]
        print(f"  s = {s}:   e/W   line-spring   2D crack   2D cut + hole")
        for k, e in enumerate(ECC):
            print(f"         {e:5.3f}  {r['line_spring'][k]:10.4f}  {r['crack'][k]:9.4f}  {r['hole'][k]:9.4f}")
    return out


def hole_strips(extra, t=T):
    """Strips (pivot, stiffness; beam units) at the slope breaks of a sampled extra rotation."""
    th = np.asarray(extra)
    slope = np.diff(th) / np.diff(ECC)
    out = []
    for k in range(1, slope.size):
        c = slope[k] - slope[k - 1]
        if c > 1e-6:
            out.append((ECC[k] * t, t / c))
    return out


def beam_critical(strips, s):
    model = beam_model(t=T, segments=80, slits=[Slit("right", 0.0, s)], strips=len(strips))
    values = beam_params(model.layout)
    for k, (e, K) in enumerate(strips):
        values[f"e_0_{k}"], values[f"K_0_{k}"] = e, K
    problem = model.problem().with_params(**values)
    st = beam_settings(T)
    ex = explore(problem, np.zeros(problem.n), st.p_min, st)
    return critical_strains(BifurcationGraph.from_exploration(ex))


def study_hole_beam(closure):
    rows = []
    for s in (0.6, 0.8, 0.95):
        c = beam_critical(hole_strips(closure[str(s)]["hole"]), s)
        rows.append(dict(s=s, eps_o=c.eps_o, eps_c=c.eps_c))
        print(f"  s {s:.2f}  eps_o {c.eps_o:.5f}  eps_c {c.eps_c:.5f}  eps_c/eps_o {c.eps_c / c.eps_o:.3f}")
    return rows


def study_pivot_offset():
    rows = []
    for offset in (1 / 6, 0.25, 0.3, 0.47, 0.5):
        model = beam_model(t=T, segments=80, slits=[Slit("right", 0.0, 0.95)], slit_law="pivot",
                           pivot_offset=offset * T)
        problem = model.problem()
        st = beam_settings(T)
        c = critical_strains(BifurcationGraph.from_exploration(
            explore(problem, np.zeros(problem.n), st.p_min, st)))
        rows.append(dict(offset=offset, eps_o=c.eps_o, eps_c=c.eps_c))
        print(f"  pivot {offset:.3f} t  eps_o {c.eps_o:.5f}  eps_c {c.eps_c:.5f}")
    return rows


def main():
    t0 = time.time()
    print("1. open crack, pure moment: extra rotation per unit moment (E W^2)")
    res = {"open_crack": study_open_crack()}
    print("2. extra rotation under unit compression at eccentricity e (40 cells across)")
    res["closure"] = study_closure()
    print("3. beam with the 2D hole law (t = 0.125, N = 80)")
    res["hole_beam"] = study_hole_beam(res["closure"])
    print("4. pivot law, s = 0.95: the pivot offset against eps_c")
    res["pivot_offset"] = study_pivot_offset()
    res["seconds"] = time.time() - t0
    out = HERE / "results" / "slit_section.json"
    out.write_text(json.dumps(res, indent=1))
    print(f"written {out} ({res['seconds']:.0f} s)")


if __name__ == "__main__":
    main()
