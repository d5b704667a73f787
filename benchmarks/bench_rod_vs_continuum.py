"""The rod (slitcont.beam) against the 2D continuum (slitcont.continuum): single right slits and the unslit beam.

Run from the repository root with

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 nice python benchmarks/bench_rod_vs_continuum.py [SECTIONS]

Sections (default: ``unslit slits``):

``unslit``
    eps_b of the straight clamped beam at ``--thicknesses`` (default 0.05, 0.1, 0.125, 0.15): the continuum's
    (smallest eigenvalue of the straight state, :func:`slitcont.continuum.statics.critical_strain`, mesh
    ``--unslit-density``, default 8) against the rod's closed form with and without its Timoshenko shear
    correction (:func:`slitcont.beam.buckling_strain`), with Hooke's and with the neo-Hookean section, and
    Euler pi^2 t^2 / 3; the continuum's width at mid-height at eps_b (Poisson widening of the section).
``slits``
    Single right slit, t = 0.125, z in ``--z`` (default 0), s in ``--s-values`` (default 0.4, 0.6, 0.8, 0.95).
    Continuum: the full bifurcation graph (continuation from the rest state, no deflation) of
    ``models/continuum_s06_rb.toml`` (buckled right by 1e-5 EA) at ``--density`` (default 4), read by
    :func:`slitcont.continuum.analysis.slit_strains`; its eps_b from the symmetric beam's straight state
    (every pair closed) on the same mesh. Rod: the full graph of ``models/beam_s06.toml`` (N = 80), fibre law
    with 8 strips and pivot law (Hooke's section), and the fibre law with the neo-Hookean section
    (``model.material = "neo-hookean"``), read by the same function (eps_b: the graph's pitchfork).
    ``--reuse-continuum`` takes the continuum's rows from the results file (same z, s, density) and
    computes only the rods (also for ``thickness`` and ``dual``).
``protocol``
    The continuum's snap strains at ``--protocol-density`` (default 8, the scene's default mesh) by the
    protocol analysis (a slow compression and decompression), whose transitions are the graph walks'
    eps_o and eps_c (tests/test_continuum_protocol.py).
``offmid``
    eps_b of the single slits off mid-height (``--z``, ``--s-values``) on the continuum's default mesh
    (``--protocol-density``), with the cut frictionless and bonded, against the rods' eps_b of ``slits``.
``thickness``
    The single right slit (z = 0, s = 0.6) at the widths ``--slit-thicknesses`` (default 0.05, 0.1, 0.15): eps_b and
    the protocol analysis's eps_o, eps_c of the continuum (``--density``) and of the rods; windows scaled by t^2.
``dual``
    Twelve dual-slit points of the left-right map (``DUAL_POINTS``, t = 0.125, s = 0.75) at the rod's regime
    boundaries: the right branch's regime and each slit's eps_o, eps_c by the protocol analysis, the continuum
    (``--density``) against the Hookean rod and the neo-Hookean rods with sliding (fibre and continuum law).
``opencrack``
    The open slit's law on the beams (z = 0, ``--s-values``, the continuum at ``--protocol-density``): along the
    open branch, the cut's section force and moment and the rotation concentrated at the cut, for the continuum
    and the neo-Hookean rod by the same procedure; each model's open-crack stiffness against Tada's and its force
    line; the straight strip's axial force against the rod's (the clamps' restraint).
``matrix``
    The single right slits at z in ``MATRIX_Z`` (0, 0.1, -0.2) and s in ``MATRIX_S`` (0.4-0.95, with 0.5, 0.7
    and 0.9 that the continuum slit law's table holds out), t = 0.125: the continuum on its default mesh
    (``--protocol-density``) against the rods of ``MATRIX_RODS``: eps_b (the symmetric beam's straight state,
    every slit closed), the right branch's regime (``slitcont.regimes.classify``, and eps_c above or below
    eps_b) and eps_o, eps_c by the protocol analysis, points on ``--workers`` processes.
``rodspeed``
    The rod's protocol analysis (``models/beam_s06.toml``, N = 80, both branches, up and down, after
    compilation, best of ``--repeats`` CPU times, default 5, the rods in turn) for the rods of ``RODSPEED_RODS``
    (the fibre law with Hooke's and with the neo-Hookean section, the continuum slit law with the neo-Hookean
    section, without and with sliding), and their ratios to Hooke's fibre law.

Writes ``benchmarks/results/rod_vs_continuum.json`` (each section's key replaced, the others kept) and prints
the tables of docs/continuum.md, "The rod against the continuum".
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "rod_vs_continuum.json"
SCENE_RB = ROOT / "models" / "continuum_s06_rb.toml"
SCENE_SYM = ROOT / "models" / "continuum_s06.toml"
SCENE_ROD = ROOT / "models" / "beam_s06.toml"
#: The accuracy targets of a rod as accurate as the continuum: |rod / continuum - 1| for eps_o and eps_c, and for eps_b
TARGET_OC, TARGET_B = 0.01, 0.005
#: The rods compared: (slit law, section material, slit sliding)
ROD_VARIANTS = (("fibre", "hookean", False), ("pivot", "hookean", False), ("fibre", "neo-hookean", False),
                ("fibre", "neo-hookean", True))
ROD_LABELS = {"rod_fibre": "rod, fibre law", "rod_pivot": "rod, pivot law",
              "rod_fibre_nh": "rod, fibre law, neo-Hookean",
              "rod_fibre_nh_sliding": "rod, fibre law, neo-Hookean, sliding"}


def _variant_name(law: str, material: str, sliding: bool = False) -> str:
    return "rod_" + law + ("" if material == "hookean" else "_nh") + ("_sliding" if sliding else "")


def _cpu() -> float:
    return time.process_time()


def _rel(a, b):
    return None if a is None or b is None else a / b - 1.0


def _regime(r: dict) -> str:
    """kink / snap, and for a snap whether eps_c is above or below eps_b (the paper's two scenarios)."""
    if r["regime"] != "snap" or r["eps_c"] is None or r["eps_b"] is None:
        return r["regime"]
    return "snap, eps_c > eps_b" if r["eps_c"] > r["eps_b"] else "snap, eps_c < eps_b"


# ----------------------------------------------------------------------------- unslit
def section_unslit(args) -> dict:
    from slitcont.beam import buckling_strain
    from slitcont.continuum.model import continuum_model
    from slitcont.continuum.statics import critical_strain, equilibrium

    rows = []
    stored = {}
    if args.reuse_continuum and RESULTS.exists():
        stored = {(r["t"], r["density"]): r for r in json.loads(RESULTS.read_text()).get("unslit", {}).get("rows", [])}
    for t in args.thicknesses:
        if (t, args.unslit_density) in stored:
            row = dict(stored[(t, args.unslit_density)])
            row["rod_neo_hookean"] = buckling_strain(t, material="neo-hookean")
            row["rod_neo_hookean_over_continuum"] = row["rod_neo_hookean"] / row["continuum"] - 1.0
            rows.append(row)
            print(f"t = {t:5.3f}: continuum {row['continuum']:.6f} (stored), rod neo-Hookean "
                  f"{row['rod_neo_hookean']:.6f} ({100 * row['rod_neo_hookean_over_continuum']:+.2f} %)", flush=True)
            continue
        c0 = _cpu()
        euler = np.pi ** 2 * t ** 2 / 3
        m = continuum_model(t, [], density=args.unslit_density)
        P = m.problem()
        eb = critical_strain(P, 0.85 * euler, 1.02 * euler)
        eq = equilibrium(P, eb)
        x = m.positions(eq.q, eq.eps)
        mid = np.abs(m.mesh.X[:, 1] - 0.5) < 1e-12
        width = float(np.ptp(x[mid, 0])) / t
        rod, rod0 = buckling_strain(t), buckling_strain(t, shear=False)
        row = {"t": t, "density": args.unslit_density, "n": P.n, "continuum": eb, "rod_shear": rod,
               "rod_no_shear": rod0, "euler": euler, "rod_over_continuum": rod / eb - 1.0,
               "rod_shear_correction": rod / rod0 - 1.0, "continuum_over_euler": eb / euler - 1.0,
               "width_at_eps_b": width, "cpu_s": _cpu() - c0}
        row["rod_neo_hookean"] = buckling_strain(t, material="neo-hookean")
        row["rod_neo_hookean_over_continuum"] = row["rod_neo_hookean"] / eb - 1.0
        rows.append(row)
        print(f"t = {t:5.3f}: rod neo-Hookean {row['rod_neo_hookean']:.6f} "
              f"({100 * row['rod_neo_hookean_over_continuum']:+.2f} %)", flush=True)
        print(f"t = {t:5.3f}: continuum {eb:.6f}, rod {rod:.6f} ({100 * row['rod_over_continuum']:+.2f} %), "
              f"rod shear correction {100 * row['rod_shear_correction']:+.2f} %, continuum / Euler "
              f"{100 * row['continuum_over_euler']:+.2f} %, width {width:.4f} t", flush=True)
    return {"rows": rows}


# ----------------------------------------------------------------------------- slits
def _graph_strains(scene, deflation=False) -> tuple[dict, float, int]:
    from slitcont.continuum.analysis import slit_strains
    from slitcont.pipeline import bifurcation_graph

    c0 = _cpu()
    g = bifurcation_graph(scene, deflation=deflation)
    r = slit_strains(g, side="right").to_dict()
    # x_m where the mouth first opens: the closed (intact) beam's post-buckling state
    r["x_m_first"] = next((x for e, x, _ in r["up_path"] if r["eps_first"] is not None and e == r["eps_first"]),
                          None)
    r.pop("up_path", None)
    r.pop("down_path", None)
    r["graph_failures"] = list(g.failures)[:5]
    return r, _cpu() - c0, len(g.branches)


def _stored_continuum(args, section: str, key) -> dict:
    """``--reuse-continuum``: the continuum's rows of ``section`` in the results file (same density), by ``key(row)``."""
    if not (args.reuse_continuum and RESULTS.exists()):
        return {}
    old = json.loads(RESULTS.read_text()).get(section, {})
    if old.get("density") != args.density:
        return {}
    return {key(r): r["continuum"] for r in old.get("rows", []) if "continuum" in r}


def section_slits(args) -> dict:
    from slitcont.continuum.statics import critical_strain
    from slitcont.scene import load_scene

    rows = []
    stored = _stored_continuum(args, "slits", lambda r: (r["z"], r["s"]))
    for z, s in [(z, s) for z in args.z for s in args.s_values]:
        sets = [f"model.slits.0.s={s}", f"model.slits.0.z={z}"]
        if (z, s) in stored:
            rc = stored[(z, s)]
            eb, nb = rc["eps_b"], rc["segments"]
        else:  # the continuum
            cont_sets = sets + [f"model.density={args.density}"]
            c0 = _cpu()
            sym = load_scene(SCENE_SYM, cont_sets).build_model().problem()
            eb = critical_strain(sym, 0.045, 0.055)
            eb_cpu = _cpu() - c0
            rc, cpu, nb = _graph_strains(load_scene(SCENE_RB, cont_sets))
            rc["eps_b"] = eb
            rc.update({"cpu_s": cpu + eb_cpu, "segments": nb, "density": args.density})
            rc["regime_full"] = _regime(rc)
        row = {"s": s, "z": z, "continuum": rc}
        print(f"z = {z:+.2f} s = {s:4.2f} continuum d{args.density}: eps_b {eb:.6f} first {rc['eps_first']} eps_o {rc['eps_o']} "
              f"eps_c {rc['eps_c']} {rc['regime_full']} ({rc['pairs_open_at_o']}/{rc['pairs']} pairs), "
              f"{nb} segments, {rc['cpu_s']:.0f} s CPU" + (" (stored)" if (z, s) in stored else ""), flush=True)
        for law, material, sliding in ROD_VARIANTS:
            rr, cpu, nb = _graph_strains(load_scene(SCENE_ROD, sets + [f"model.slit_law={law}", "model.segments=80",
                                                                       f"model.material={material}",
                                                                       f"model.slit_sliding={str(sliding).lower()}"]))
            rr.update({"cpu_s": cpu, "segments": nb})
            rr["regime_full"] = _regime(rr)
            rr["relative"] = {k: _rel(rr[k], rc[k]) for k in ("eps_b", "eps_first", "eps_o", "eps_c")}
            rr["over_eps_b"] = {k: (rr[k] / rr["eps_b"] if rr[k] is not None and rr["eps_b"] else None)
                                for k in ("eps_first", "eps_o", "eps_c")}
            rr["meets"] = {
                "eps_b": rr["relative"]["eps_b"] is not None and abs(rr["relative"]["eps_b"]) <= TARGET_B,
                "eps_o": rr["relative"]["eps_o"] is not None and abs(rr["relative"]["eps_o"]) <= TARGET_OC,
                "eps_c": (rr["eps_c"] is None and rc["eps_c"] is None) or
                         (rr["relative"]["eps_c"] is not None and abs(rr["relative"]["eps_c"]) <= TARGET_OC),
                "regime": rr["regime_full"] == rc["regime_full"]}
            name = _variant_name(law, material, sliding)
            row[name] = rr
            rel = rr["relative"]
            f = lambda v: "—" if v is None else f"{100 * v:+.2f} %"  # noqa: E731
            print(f"z = {z:+.2f} s = {s:4.2f} {name}: eps_b {rr['eps_b']} eps_o {rr['eps_o']} eps_c {rr['eps_c']} "
                  f"{rr['regime_full']}; vs continuum eps_b {f(rel['eps_b'])}, eps_o {f(rel['eps_o'])}, "
                  f"eps_c {f(rel['eps_c'])}; {rr['cpu_s']:.0f} s CPU", flush=True)
        rc["over_eps_b"] = {k: (rc[k] / rc["eps_b"] if rc[k] is not None else None)
                            for k in ("eps_first", "eps_o", "eps_c")}
        rows.append(row)
    return {"rows": rows, "t": 0.125, "density": args.density}


# ----------------------------------------------------------------------------- eps_b off mid-height
def _critical(critical_strain, P, held=None, bracket=(0.045, 0.055), record=None):
    """critical_strain on ``bracket``; an imperfect bifurcation (a slit off mid-height, frictionless) gives its
    estimate (``critical_strain(..., imperfect="estimate")``), and ``record`` (a dict) gets
    ``imperfect`` and the imperfection (x_m times the eigenvalue at the bracket's lower end)."""
    from slitcont.continuum.statics import ImperfectBifurcation

    try:
        e = critical_strain(P, *bracket, held=held)
        if record is not None:
            record.update(imperfect=False)
        return e
    except ImperfectBifurcation as err:
        if record is not None:
            record.update(imperfect=True, imperfection=err.imperfection[0], bracket=list(err.bracket))
        return err.estimate


def section_offmid(args) -> dict:
    """eps_b of single slits off mid-height on the continuum's default mesh (``--protocol-density``), with the
    cut frictionless (the model) and bonded (its faces tied: the intact beam on the same mesh), against the
    rods (closed forms and graphs as in ``slits``)."""
    from slitcont.continuum.statics import critical_strain
    from slitcont.scene import load_scene

    rows = []
    stored = {(r["z"], r["s"]): r for r in json.loads(RESULTS.read_text()).get("slits", {}).get("rows", [])} \
        if RESULTS.exists() else {}
    for z, s in [(z, s) for z in args.z for s in args.s_values]:
        sets = [f"model.slits.0.s={s}", f"model.slits.0.z={z}"]
        c0 = _cpu()
        m = load_scene(SCENE_SYM, sets + [f"model.density={args.protocol_density}"]).build_model()
        P = m.problem()
        taus = tuple(sorted(int(m.layout.index[b, 0]) for f in m.mesh.faces for b in f.upper))
        how, how_bonded = {}, {}
        fric = _critical(critical_strain, P, record=how)
        bonded = _critical(critical_strain, P, held=tuple(P.unilateral) + taus, record=how_bonded)
        row = {"z": z, "s": s, "density": args.protocol_density, "continuum": fric, "continuum_bonded": bonded,
               "continuum_bifurcation": how, "continuum_bonded_bifurcation": how_bonded, "cpu_s": _cpu() - c0}
        old = stored.get((z, s), {})
        for name in ROD_LABELS:
            if name in old:
                row[name] = old[name]["eps_b"]
                row[name + "_relative"] = old[name]["eps_b"] / fric - 1.0
        rows.append(row)
        print(f"z = {z:+.2f} s = {s:4.2f} continuum d{args.protocol_density}: eps_b {fric:.6f} "
              f"({'imperfect, x_m lambda %.2e' % how['imperfection'] if how['imperfect'] else 'perfect'}; bonded "
              f"{bonded:.6f}, {'imperfect' if how_bonded['imperfect'] else 'perfect'}); "
              + ", ".join(f"{n} {100 * row[n + '_relative']:+.2f} %" for n in ROD_LABELS if n in row), flush=True)
    return {"rows": rows}


# ----------------------------------------------------------------------------- other widths
def _protocol_strains(scene) -> dict:
    """eps_o and eps_c of the right branch by the protocol analysis (the first up and down snaps)."""
    from slitcont.pipeline import build, closing_forces, reads_closing_force
    from slitcont.quasistatic import protocol_analysis

    c0, w0 = _cpu(), time.perf_counter()
    model, P = build(scene)
    st = scene.settings()
    if reads_closing_force(scene.model):
        res, P, _ = closing_forces(model.layout, P, st, branches="right")
    else:
        res = protocol_analysis(P, (st.p_min, st.p_max), st, branches="right")
    sw = res.switches[0]
    up = [x for x in sw if x["drive"] == "up" and not x["continuous"]]
    down = [x for x in sw if x["drive"] == "down" and not x["continuous"]]
    return {"eps_o": up[0]["eps"] if up else None, "eps_c": down[0]["eps"] if down else None,
            "switches": sw, "failures": list(res.failures), "n": P.n, "cpu_s": _cpu() - c0,
            "wall_s": time.perf_counter() - w0}


def section_thickness(args) -> dict:
    """Single right slit, z = 0, s = 0.6 at the widths ``--slit-thicknesses``: eps_b, eps_o, eps_c of the
    continuum (density ``--density``, the protocol analysis) against the rods; windows and steps scaled by
    (t / 0.125)^2 (eps_b ~ t^2), the imperfection by (t / 0.125)^3."""
    from slitcont.beam import buckling_strain
    from slitcont.continuum.statics import critical_strain
    from slitcont.scene import load_scene

    rows = []
    stored = _stored_continuum(args, "thickness", lambda r: r["t"])
    for t in args.slit_thicknesses:
        k = (t / 0.125) ** 2
        common = [f"model.t={t}", "model.slits.0.s=0.6", "model.slits.0.z=0.0", f"protocol.eps_max={0.07 * k:.6g}",
                  f"protocol.eps_min={0.001 * k:.6g}", f"numerics.ds={0.002 * k:.6g}", f"numerics.ds_max={0.005 * k:.6g}"]
        cont_sets = common + [f"model.density={args.density}", f"model.imperfection.magnitude={1e-5 * k ** 1.5:.6g}"]
        if t in stored:
            rc = stored[t]
            eb = rc["eps_b"]
        else:
            sym = load_scene(SCENE_SYM, [f"model.t={t}", f"model.density={args.density}"]).build_model().problem()
            eb = _critical(critical_strain, sym, bracket=(0.9 * 0.0502 * k, 1.1 * 0.0502 * k))
            rc = _protocol_strains(load_scene(SCENE_RB, cont_sets))
            rc["eps_b"] = eb
        row = {"t": t, "s": 0.6, "z": 0.0, "continuum": rc}
        print(f"t = {t}: continuum d{args.density} ({rc['n']} unknowns): eps_b {eb:.6f} eps_o {rc['eps_o']} eps_c {rc['eps_c']} "
              f"{rc['failures']} {rc['cpu_s']:.0f} s CPU", flush=True)
        for name, extra in (("rod_fibre", []), ("rod_fibre_nh", ["model.material=neo-hookean"]),
                            ("rod_continuum_nh", ["model.material=neo-hookean", "model.slit_law=continuum"]),
                            ("rod_continuum_nh_closing", ["model.material=neo-hookean", "model.slit_law=continuum",
                                                          "model.slit_force=closing"])):
            rod_sets = common + extra
            rr = _protocol_strains(load_scene(SCENE_ROD, rod_sets))
            rr["eps_b"] = buckling_strain(t, material="neo-hookean" if extra else "hookean")
            rr["relative"] = {q: _rel(rr[q], rc[q]) for q in ("eps_b", "eps_o", "eps_c")}
            row[name] = rr
            print(f"t = {t}: {name}: eps_b {rr['eps_b']:.6f} eps_o {rr['eps_o']} eps_c {rr['eps_c']}; d "
                  + ", ".join(f"{q} {100 * v:+.2f} %" for q, v in rr["relative"].items() if v is not None), flush=True)
        rows.append(row)
    return {"rows": rows, "density": args.density}


# ----------------------------------------------------------------------------- dual slits
#: Dual-slit points of the left-right map (t = 0.125, s = 0.75; right slit z_r, left slit z_l), placed at the
#: rod's regime boundaries (docs/sweeps.md: a right slit snaps for |z_r| < 0.175, S2rl for z_l > 0.225, S2r,l
#: from 0.165, left slits open on the right branch for z_l > 0.395 at z_r = 0.35)
DUAL_POINTS = ((0.0, 0.45), (0.0, 0.3), (0.0, 0.2), (0.0, 0.1), (0.1, -0.3), (0.15, 0.0), (0.2, 0.0),
               (0.25, 0.45), (0.35, 0.3), (0.35, 0.45), (-0.1, 0.2), (0.05, -0.05))


def _dual_row(kind_sets: dict, z_r: float, z_l: float) -> dict:
    from slitcont.pipeline import analyse
    from slitcont.regimes import classify
    from slitcont.scene import Scene

    base = {"name": "dual", "model": {**kind_sets, "t": 0.125, "slits": [{"side": "right", "z": z_r, "s": 0.75},
                                                                          {"side": "left", "z": z_l, "s": 0.75}]},
            "protocol": {"eps_min": 0.001, "eps_max": 0.09, "direction": "cycle", "analysis": "protocol",
                         "branches": "right"},
            "numerics": {"ds": 0.002, "ds_max": 0.005, "trace_inadmissible": False}}
    c0 = _cpu()
    res = analyse(Scene.from_dict(base))
    reg = classify(res, "right")
    roles = {r.side: r for r in reg.slits}
    return {"regime": reg.label, "eps_o": {k: v.eps_o for k, v in roles.items()},
            "eps_c": {k: v.eps_c for k, v in roles.items()}, "failures": [str(f) for f in res.failures][:3],
            "cpu_s": _cpu() - c0}


def section_dual(args) -> dict:
    """The dual-slit points :data:`DUAL_POINTS`: the right branch's regime (``slitcont.regimes.classify``) and
    each slit's eps_o, eps_c, by the protocol analysis, of the continuum (``--density``) and of the rods."""
    variants = {"continuum": {"kind": "continuum", "density": args.density, "imperfection": {"kind": "force",
                                                                                          "magnitude": 1e-5}},
                "rod_fibre": {"kind": "beam", "segments": 80},
                "rod_fibre_nh_sliding": {"kind": "beam", "segments": 80, "material": "neo-hookean",
                                         "slit_sliding": True},
                "rod_continuum_nh_sliding": {"kind": "beam", "segments": 80, "material": "neo-hookean",
                                             "slit_sliding": True, "slit_law": "continuum"},
                "rod_continuum_nh_sliding_closing": {"kind": "beam", "segments": 80, "material": "neo-hookean",
                                                     "slit_sliding": True, "slit_law": "continuum",
                                                     "slit_force": "closing"}}
    rows = []
    stored = _stored_continuum(args, "dual", lambda r: (r["z_r"], r["z_l"]))
    for z_r, z_l in DUAL_POINTS:
        row = {"z_r": z_r, "z_l": z_l}
        for name, kind in variants.items():
            if name == "continuum" and (z_r, z_l) in stored:
                row[name] = stored[(z_r, z_l)]
                continue
            try:
                row[name] = _dual_row(kind, z_r, z_l)
            except Exception as err:  # a failed point is a result of the benchmark, reported
                row[name] = {"regime": None, "error": f"{type(err).__name__}: {err}"}
        c = row["continuum"]
        for name in (n for n in variants if n != "continuum"):
            r = row[name]
            if "eps_o" in r and "eps_o" in c:
                r["relative"] = {f"{q}_{side}": _rel(r[q].get(side), c[q].get(side))
                                 for q in ("eps_o", "eps_c") for side in ("right", "left")}
                r["same_regime"] = r["regime"] == c["regime"]
        rows.append(row)
        print(f"(z_r, z_l) = ({z_r}, {z_l}): " + "; ".join(
            f"{n} {row[n].get('regime')} o {row[n].get('eps_o')} c {row[n].get('eps_c')} {row[n].get('error', '')}"
            for n in variants), flush=True)
    return {"rows": rows, "density": args.density}


# ----------------------------------------------------------------------------- the matrix
#: The single slits of the matrix (t = 0.125, one right slit): heights and depths.
MATRIX_Z = (0.0, 0.1, -0.2)
MATRIX_S = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
#: The rods of the matrix (model keys over ``models/beam_s06.toml``'s, N = 80).
MATRIX_RODS = {"rod_fibre": {"kind": "beam", "segments": 80},
               "rod_continuum": {"kind": "beam", "segments": 80, "slit_law": "continuum"},
               "rod_fibre_nh_sliding": {"kind": "beam", "segments": 80, "material": "neo-hookean",
                                        "slit_sliding": True},
               "rod_continuum_nh": {"kind": "beam", "segments": 80, "slit_law": "continuum",
                                    "material": "neo-hookean"},
               "rod_continuum_nh_sliding": {"kind": "beam", "segments": 80, "slit_law": "continuum",
                                            "material": "neo-hookean", "slit_sliding": True},
               "rod_continuum_nh_sliding_closing": {"kind": "beam", "segments": 80, "slit_law": "continuum",
                                                    "material": "neo-hookean", "slit_sliding": True,
                                                    "slit_force": "closing"}}


def _single_scene(model: dict, z: float, s: float, symmetric: bool = False):
    from slitcont.scene import Scene

    imp = {} if symmetric else {"imperfection": {"kind": "force", "magnitude": 1e-5}}
    return Scene.from_dict({"name": "single", "model": {"t": 0.125, **model, **imp,
                                                        "slits": [{"side": "right", "z": z, "s": s}]},
                            "protocol": {"eps_min": 0.001, "eps_max": 0.07, "direction": "cycle",
                                         "analysis": "protocol", "branches": "right"},
                            "numerics": {"ds": 0.002, "ds_max": 0.005, "trace_inadmissible": False}})


def _single_row(model: dict, z: float, s: float) -> dict:
    """eps_b (the symmetric beam's straight state, every slit closed), and from the protocol analysis's walk on
    the right branch: eps_o, where the walk leaves the closed buckled state ``rb`` going up, and eps_c, where it
    returns to it going down; the regime: ``snap`` (that first switch a jump) or ``kink`` (continuous), and for a
    snap whether eps_c is above or below eps_b, or ``closed``. A state with some of the cut's contacts still
    closed (``rp``) counts as open here: the continuum's deepest cuts keep the pair next to the tip in contact
    long after they snap (docs/continuum.md). The regime classifier's label is kept beside it."""
    from slitcont.continuum.statics import critical_strain
    from slitcont.pipeline import analyse
    from slitcont.regimes import classify

    c0 = _cpu()
    sym = _single_scene(model, z, s, symmetric=True).build_model().problem()
    rec = {}
    eb = _critical(critical_strain, sym, bracket=(0.040, 0.056), record=rec)
    eb_cpu = _cpu() - c0
    c1 = _cpu()
    res = analyse(_single_scene(model, z, s))
    sw = res.protocol.switches[0]
    up = next((x for x in sw if x["drive"] == "up" and x["from"] == "rb"), None)
    down = next((x for x in sw if x["drive"] == "down" and x["to"] == "rb"), None)
    eo = None if up is None else up["eps"]
    ec = None if down is None else down["eps"]
    if up is None:
        regime = "closed"
    elif up["continuous"]:
        regime = "kink"
    else:
        regime = "snap, " + ("eps_c > eps_b" if ec is not None and ec > eb else "eps_c < eps_b")
    return {"eps_b": eb, "eps_b_imperfect": rec.get("imperfect"), "eps_o": eo, "eps_c": ec, "regime": regime,
            "label": classify(res, "right").label, "switches": [
                {k: x.get(k) for k in ("drive", "eps", "continuous", "from", "to")} for x in sw],
            "failures": [str(f) for f in res.failures][:3], "cpu_s_eps_b": eb_cpu, "cpu_s": _cpu() - c1}


def _matrix_point(job):
    name, model, z, s = job
    try:
        return name, z, s, _single_row(model, z, s)
    except Exception as err:  # a failed point is a result of the benchmark, reported
        return name, z, s, {"regime": None, "error": f"{type(err).__name__}: {err}"}


def section_matrix(args) -> dict:
    """The single slits ``MATRIX_Z`` x ``MATRIX_S`` (t = 0.125): the continuum on its default mesh
    (``--protocol-density``) against the rods ``MATRIX_RODS``, each by :func:`_single_row`, on
    ``--workers`` processes. The continuum law's table holds s = 0.5, 0.7, 0.9 out, and its cells are
    at mid-height only (z = 0.1, -0.2 held out)."""
    from concurrent.futures import ProcessPoolExecutor

    stored = {}
    if args.reuse_continuum and RESULTS.exists():   # the matrix's continuum is on --protocol-density
        old = json.loads(RESULTS.read_text()).get("matrix", {})
        if old.get("density") == args.protocol_density:
            stored = {(r["z"], r["s"]): r["continuum"] for r in old.get("rows", []) if "continuum" in r}
    cont = {"kind": "continuum", "density": args.protocol_density}
    jobs = [("continuum", cont, z, s) for z in args.z for s in args.s_values if (z, s) not in stored]
    jobs += [(name, m, z, s) for z in args.z for s in args.s_values for name, m in MATRIX_RODS.items()]
    out: dict = {}
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        for name, z, s, r in ex.map(_matrix_point, jobs):
            out.setdefault((z, s), {})[name] = r
            print(f"z = {z:+.2f} s = {s:4.2f} {name}: eps_b {r.get('eps_b')} eps_o {r.get('eps_o')} eps_c "
                  f"{r.get('eps_c')} {r.get('regime')} {r.get('error', '')} ({r.get('cpu_s', 0):.0f} s)", flush=True)
    rows = []
    for z in args.z:
        for s in args.s_values:
            row = {"z": z, "s": s, **out.get((z, s), {})}
            if (z, s) in stored:
                row["continuum"] = stored[(z, s)]
            c = row["continuum"]
            for name in MATRIX_RODS:
                r = row[name]
                if "error" in r or "error" in c:
                    continue
                r["relative"] = {k: _rel(r[k], c[k]) for k in ("eps_b", "eps_o", "eps_c")}
                r["same_regime"] = r["regime"] == c["regime"]
                r["meets"] = (r["same_regime"] and abs(r["relative"]["eps_b"]) <= TARGET_B and all(
                    (r[k] is None and c[k] is None) or (r["relative"][k] is not None and abs(r["relative"][k])
                                                        <= TARGET_OC) for k in ("eps_o", "eps_c")))
            rows.append(row)
    return {"rows": rows, "density": args.protocol_density, "t": 0.125}


def matrix_table(sec: dict) -> str:
    f = lambda v: "—" if v is None else f"{100 * v:+.2f}"  # noqa: E731
    lines = ["| z | s | continuum: eps_b, eps_o, eps_c, regime | " + " | ".join(
        f"{n}: d eps_b, d eps_o, d eps_c (%), regime" for n in MATRIX_RODS) + " |",
        "| --- | --- | --- | " + " | ".join("---" for _ in MATRIX_RODS) + " |"]
    for row in sec["rows"]:
        c = row["continuum"]
        cells = [f"{row['z']:g}", f"{row['s']:g}",
                 "error" if "error" in c else ", ".join("—" if c[k] is None else f"{c[k]:.5f}"
                                                        for k in ("eps_b", "eps_o", "eps_c")) + f", {c['regime']}"]
        for n in MATRIX_RODS:
            r = row[n]
            if "relative" not in r:
                cells.append(r.get("error", "—")[:60])
                continue
            rel = r["relative"]
            mark = "" if r["same_regime"] else f" ({r['regime']})"
            cells.append(f"{f(rel['eps_b'])}, {f(rel['eps_o'])}, {f(rel['eps_c'])}"
                         + (" ok" if r["meets"] else "") + mark)
        lines.append("| " + " | ".join(cells) + " |")
    n = {name: sum(1 for r in sec["rows"] if r[name].get("meets")) for name in MATRIX_RODS}
    lines.append("\nwithin the targets (eps_b 0.5 %, eps_o and eps_c 1 %, same regime): "
                 + ", ".join(f"{k} {v} of {len(sec['rows'])}" for k, v in n.items()))
    return "\n".join(lines)


# ----------------------------------------------------------------------------- rod speed
#: The rods timed by ``rodspeed``: name -> scene settings over ``models/beam_s06.toml`` (the fibre law with Hooke's
#: section is the reference of the ratios).
RODSPEED_RODS = {"hookean": [], "neo-hookean": ["model.material=neo-hookean"],
                 "continuum_nh": ["model.material=neo-hookean", "model.slit_law=continuum"],
                 "continuum_nh_sliding": ["model.material=neo-hookean", "model.slit_law=continuum",
                                          "model.slit_sliding=true"]}


def section_rodspeed(args) -> dict:
    from slitcont.pipeline import build
    from slitcont.quasistatic import protocol_analysis
    from slitcont.scene import load_scene

    rows = []
    for s in args.s_values:
        row = {"s": s, "z": args.z[0]}
        scenes = {}
        for name, sets in RODSPEED_RODS.items():
            sc = load_scene(SCENE_ROD, [f"model.slits.0.s={s}", f"model.slits.0.z={args.z[0]}", *sets])
            _, P = build(sc)
            scenes[name] = (sc.settings(), P)
            row[name] = {"cpu_s": float("inf"), "factorisations": None}
        # the rods in turn, repeated: a drift of the machine's speed falls on all of them alike
        for _ in range(args.repeats):
            for name, (st, P) in scenes.items():
                c0 = _cpu()
                res = protocol_analysis(P, (st.p_min, st.p_max), st, branches="both")
                row[name]["cpu_s"] = min(row[name]["cpu_s"], _cpu() - c0)
                row[name]["failures"] = list(res.failures)
        for name in RODSPEED_RODS:
            row[name]["ratio"] = row[name]["cpu_s"] / row["hookean"]["cpu_s"]
        row["ratio"] = row["neo-hookean"]["ratio"]
        rows.append(row)
        print(f"s = {s:4.2f}: rod protocol (both branches), best of {args.repeats}: " + ", ".join(
            f"{n} {row[n]['cpu_s']:.2f} s ({row[n]['ratio']:.2f} x)" for n in RODSPEED_RODS), flush=True)
    return {"rows": rows, "repeats": args.repeats}


# ----------------------------------------------------------------------------- protocol
def section_protocol(args) -> dict:
    from slitcont.scene import load_scene

    rows = []
    for s in args.s_values:
        sc = load_scene(SCENE_RB, [f"model.slits.0.s={s}", f"model.slits.0.z={args.z[0]}",
                                   f"model.density={args.protocol_density}"])
        row = {"s": s, "z": args.z[0], "density": args.protocol_density, **_protocol_strains(sc)}
        rows.append(row)
        print(f"s = {s:4.2f} continuum protocol d{args.protocol_density}: eps_o {row['eps_o']} eps_c {row['eps_c']} "
              f"({len(row['switches'])} switches, failures {row['failures']}); {row['cpu_s']:.0f} s CPU, {row['wall_s']:.0f} s wall",
              flush=True)
    return {"rows": rows}


# ----------------------------------------------------------------------------- the open crack's law, measured
def _clamp_forces(model, q, eps: float, h: float = 1e-7) -> np.ndarray:
    """``(n_top, 2)`` forces of the top clamp on the continuum body at state ``q`` (virtual work: the energy's
    central difference in each top node's position, over the elements that touch the top)."""
    from slitcont.continuum import elements as fe
    from slitcont.continuum.material import energy_density

    mesh = model.mesh
    el = mesh.elements[np.isin(mesh.elements, mesh.top).any(axis=1)]
    G, w = fe.element_constants(mesh.kind, mesh.X[el])

    def energy(x):
        F = np.einsum("eai,egaj->egij", x[el], G)
        return float(np.sum(energy_density(((F[..., 0, 0], F[..., 0, 1]), (F[..., 1, 0], F[..., 1, 1])),
                                           model.material) * w)) / model.t

    x = model.positions(q, eps)
    f = np.zeros((len(mesh.top), 2))
    for k, node in enumerate(mesh.top):
        for d in range(2):
            xp, xm = x.copy(), x.copy()
            xp[node, d] += h
            xm[node, d] -= h
            f[k, d] = (energy(xp) - energy(xm)) / (2 * h)
    return f


def _crack_rotation(y, phi, x, moment, lam: float, t: float, window: float) -> float:
    """The rotation concentrated at the cut: the jump of the section rotation ``phi`` between the points at
    ``1/2 -+ window`` less the intact bending between them, ``int M(y) / (EI b(lam)) dy`` (``moment(y, x)`` the
    section moment about the centre line's point ``(x, y)``)."""
    from slitcont.beam import bending_factor

    o = np.argsort(y)
    y, phi, x = np.asarray(y)[o], np.asarray(phi)[o], np.asarray(x)[o]
    lo, hi = int(np.argmin(np.abs(y - (0.5 - window)))), int(np.argmin(np.abs(y - (0.5 + window))))
    ys = np.linspace(y[lo], y[hi], 801)
    kappa = np.array([moment(v, np.interp(v, y, x)) for v in ys]) / (t ** 2 / 12 * bending_factor(lam, "neo-hookean"))
    return float(phi[hi] - phi[lo] - np.trapezoid(kappa, ys))


def _open_branch_states(scene, n_open: int):
    """(eps, x_m, axial force, state[, moment_0, strips]) of the points of the right-buckled branches with every
    contact coordinate of the slit open (``n_open`` of them), from the full graph."""
    from slitcont.pipeline import bifurcation_graph

    g = bifurcation_graph(scene, deflation=False)
    pts = []
    for b in g.branches:
        if len(b.open_slits) < n_open or np.mean(b.x_m) <= 0:
            continue
        for i in range(len(b.eps)):
            pts.append({"eps": b.eps[i], "x_m": b.x_m[i], "P": b.outputs["axial_force"][i], "q": np.asarray(b.state[i]),
                        "moment": b.outputs.get("moment_0", [None] * len(b.eps))[i], "strips": b.theta[i]})
    pts.sort(key=lambda p: p["x_m"])
    return pts


def fit_open_crack(row: dict, t: float = 0.125) -> dict:
    """Fit ``rotation = (M - e P) / K`` to each model's samples of ``row`` on the rotations both reach (the
    procedure's error grows with the rotation, so the models are compared over the same range); adds
    ``{model}_fit`` and ``rod_procedure_error`` (largest ``|rotation - strips' rotation|`` of the rod there)."""
    samples = {name: row[name] for name in ("continuum", "rod_fibre_nh")}
    lo = max(min(r["rotation"] for r in v) for v in samples.values())
    hi = min(max(r["rotation"] for r in v) for v in samples.values())
    for name, rs in samples.items():
        d = np.array([(r["M"], r["P"], r["rotation"]) for r in rs if lo <= r["rotation"] <= hi])
        fit = {"rotation_range": [float(lo), float(hi)], "points": int(len(d))}
        if len(d) >= 3:
            A = np.c_[d[:, 0], -d[:, 1]]
            (a, b), *_ = np.linalg.lstsq(A, d[:, 2], rcond=None)
            fit.update({"K": 1 / a, "K_over_tada": 1 / a / row["tada_K"], "e_over_t": b / a / t,
                        "max_residual": float(np.max(np.abs(A @ [a, b] - d[:, 2])))})
        row[f"{name}_fit"] = fit
    inside = [abs(r["rotation"] - r["strips_rotation"]) for r in samples["rod_fibre_nh"] if lo <= r["rotation"] <= hi]
    row["rod_procedure_error"] = float(max(inside)) if inside else None
    return row


def section_opencrack(args) -> dict:
    """The open slit's law measured on the beams themselves (single right slit, z = 0, ``--s-values``): along the
    open branch, the section force P and moment M at the cut (the continuum's from the top clamp's reactions,
    exact statics; the rod's its own) and the rotation concentrated at the cut (:func:`_crack_rotation`, the same
    procedure for both; for the rod it recovers its own strips' rotation). A fit ``rotation = (M - e P) / K`` gives
    each model's open-crack stiffness K (against Tada's ``t / (72 pi int a F_M^2)``) and force line ``e``.
    Also the straight strip's axial force against the rod's at equal eps (the clamps' restraint)."""
    import math

    from slitcont.beam import beam_shape, crack_integrals
    from slitcont.continuum.model import continuum_model
    from slitcont.continuum.statics import equilibrium
    from slitcont.scene import load_scene

    t = 0.125
    out = {"rows": [], "density": args.protocol_density, "window_over_t": 2.0}
    window = 2.0 * t
    for s in args.s_values:
        row = {"s": s, "tada_K": t / (72 * math.pi * crack_integrals(0.0, s)[0])}
        cm = load_scene(SCENE_RB, [f"model.slits.0.s={s}", f"model.density={args.protocol_density}"])
        model = cm.build_model()
        X = model.mesh.X
        rows = {Y: np.flatnonzero(np.abs(X[:, 1] - Y) < 1e-9) for Y in sorted(set(np.round(X[:, 1], 9)))
                if abs(Y - 0.5) > 1e-9}
        centre = int(np.argmin(np.hypot(X[:, 0], X[:, 1] - 0.5)))
        top = model.mesh.top
        samples = []
        for p in _open_branch_states(cm, len(model.mesh.faces[0].upper)):
            x = model.positions(p["q"], p["eps"])
            f = _clamp_forces(model, p["q"], p["eps"])
            P = -float(f[:, 1].sum())

            def moment(yy, xx, x=x, f=f, top=top):
                return float(np.sum((x[top, 0] - xx) * f[:, 1] - (x[top, 1] - yy) * f[:, 0]))

            ys, phis, xs = [], [], []
            for idx in rows.values():
                idx = idx[np.argsort(X[idx, 0])]
                c = idx[int(np.argmin(np.abs(X[idx, 0])))]
                ys.append(x[c, 1])
                xs.append(x[c, 0])
                phis.append(math.atan(np.polyfit(x[idx, 0], x[idx, 1], 1)[0]))
            rot = _crack_rotation(ys, phis, xs, moment, 1 - P, t, window)
            samples.append({"eps": p["eps"], "x_m": p["x_m"], "P": P, "M": moment(x[centre, 1], x[centre, 0]),
                            "rotation": rot})
        row["continuum"] = samples
        rm = load_scene(SCENE_ROD, [f"model.slits.0.s={s}", "model.material=neo-hookean"])
        rod = rm.build_model()
        samples = []
        for p in _open_branch_states(rm, rod.layout.strips[0]):
            sh = beam_shape(rod.layout, p["q"], p["eps"])
            pts, rots = np.asarray(sh["points"]), np.asarray(sh["rotation"])
            k0 = sh["slits"][0]["index"]
            keep = [k for k in range(len(pts) - 1) if k != k0]
            mids = np.array([(pts[k] + pts[k + 1]) / 2 for k in keep])
            xc, P, M = pts[k0][0], p["P"], p["moment"]
            rot = _crack_rotation(mids[:, 1], rots[keep], mids[:, 0],
                                  lambda yy, xx, M=M, P=P, xc=xc: M + P * (xx - xc), 1 - P, t, window)
            samples.append({"eps": p["eps"], "x_m": p["x_m"], "P": P, "M": M, "rotation": rot,
                            "strips_rotation": float(np.sum(p["strips"]))})
        row["rod_fibre_nh"] = samples
        fit_open_crack(row, t)
        out["rows"].append(row)
        c, r = row["continuum_fit"], row["rod_fibre_nh_fit"]
        print(f"s = {s}: open crack on rotations {c['rotation_range'][0]:.3f}-{c['rotation_range'][1]:.3f} "
              f"({c['points']} and {r['points']} points): K / Tada continuum {c.get('K_over_tada', float('nan')):.3f} "
              f"(e {c.get('e_over_t', float('nan')):.4f} t), rod {r.get('K_over_tada', float('nan')):.3f} "
              f"(e {r.get('e_over_t', float('nan')):.4f} t); the procedure on the rod: max |rotation - strips| "
              f"{row['rod_procedure_error']}", flush=True)
    clamps = []
    for eps in (0.01, 0.03, 0.05):
        m = continuum_model(t, [], density=args.protocol_density)
        P = m.problem()
        lam = 1 - eps
        clamps.append({"eps": eps, "continuum": float(P.dE_dp(equilibrium(P, eps).q, eps)),
                       "rod_nh": (1 / lam ** 2 - lam) / 3})
    out["straight_axial_force"] = clamps
    print("straight strip, axial force continuum / rod:", [round(c["continuum"] / c["rod_nh"], 5) for c in clamps])
    return out


# ----------------------------------------------------------------------------- tables
def b_eff(eps_b: float, euler: float) -> float:
    """The coefficient b of ``eps + b eps^2 = pi^2 t^2 / 3`` that a buckling strain implies: the rod's law has
    ``b = EA/GA_s - 1`` (2.576 at nu = 0.49, kappa = 5/6)."""
    return (euler - eps_b) / eps_b ** 2


def tables(rec: dict) -> str:
    f = lambda v, d=5: "—" if v is None else f"{v:.{d}f}"  # noqa: E731
    pc = lambda v: "—" if v is None else f"{100 * v:+.2f} %"  # noqa: E731
    out = []
    if "matrix" in rec:
        out += [matrix_table(rec["matrix"]), ""]
    if "unslit" in rec:
        out += ["| t | Euler | continuum eps_b | rod (Timoshenko) | rod / continuum - 1 | rod without shear / Euler - 1 | "
                "rod's shear correction | rod / Euler - 1 | continuum / Euler - 1 | b (rod) | b (continuum) | "
                "continuum width at eps_b | rod, neo-Hookean section | its / continuum - 1 |", "|" + " --- |" * 14]
        for r in rec["unslit"]["rows"]:
            nh = r.get("rod_neo_hookean")
            out.append(f"| {r['t']} | {f(r['euler'], 6)} | {f(r['continuum'], 6)} | {f(r['rod_shear'], 6)} | "
                       f"{pc(r['rod_over_continuum'])} | {pc(r['rod_no_shear'] / r['euler'] - 1)} | "
                       f"{pc(r['rod_shear_correction'])} | {pc(r['rod_shear'] / r['euler'] - 1)} | "
                       f"{pc(r['continuum_over_euler'])} | {f(b_eff(r['rod_shear'], r['euler']), 3)} | "
                       f"{f(b_eff(r['continuum'], r['euler']), 3)} | {r['width_at_eps_b']:.4f} t | {f(nh, 6)} | "
                       f"{pc(_rel(nh, r['continuum']))} |")
        out.append("")
    if "slits" in rec:
        d = rec["slits"]["density"]
        out += ["| z | s | model | eps_b | first opening | eps_o | eps_c | regime | x_m at eps_o | eps_o / eps_b | "
                "(eps_first - eps_b) / x_m^2 at the first opening | (eps_o - eps_b) / x_m^2 | d eps_b | d eps_first | "
                "d eps_o | d eps_c |", "|" + " --- |" * 16]
        for row in rec["slits"]["rows"]:
            for name in ("continuum",) + tuple(ROD_LABELS):
                if name not in row:
                    continue
                r = row[name]
                rel = r.get("relative", {})
                ob = (r["eps_o"] / r["eps_b"]) if r["eps_o"] and r["eps_b"] else None
                xm = r.get("x_m_before")
                cx = (r["eps_o"] - r["eps_b"]) / xm ** 2 if r["eps_o"] and r["eps_b"] and xm else None
                xf = r.get("x_m_first")
                cf = (r["eps_first"] - r["eps_b"]) / xf ** 2 if r["eps_first"] and r["eps_b"] and xf else None
                label = f"continuum (density {d})" if name == "continuum" else ROD_LABELS[name]
                head = f"| {row['z']:g} | {row['s']} " if name == "continuum" else "| | "
                out.append(f"{head}| {label} | {f(r['eps_b'])} | "
                           f"{f(r['eps_first'])} | {f(r['eps_o'])} | {f(r['eps_c'])} | {r['regime_full']} | "
                           f"{f(xm, 4)} | {f(ob, 4)} | {f(cf, 3)} | {f(cx, 3)} | {pc(rel.get('eps_b'))} | "
                           f"{pc(rel.get('eps_first'))} | {pc(rel.get('eps_o'))} | {pc(rel.get('eps_c'))} |")
        out.append("")
    if "protocol" in rec:
        rods = {(row["z"], row["s"]): row for row in rec.get("slits", {}).get("rows", [])}
        out += ["| s | density | unknowns | eps_o (protocol) | eps_c (protocol) | rod fibre: d eps_o | d eps_c | "
                "rod pivot: d eps_o | d eps_c | rod fibre, neo-Hookean: d eps_o | d eps_c | "
                "and sliding: d eps_o | d eps_c | CPU (s) |", "|" + " --- |" * 14]
        for r in rec["protocol"]["rows"]:
            row = rods.get((r["z"], r["s"]), {})
            cells = ""
            for name in ROD_LABELS:
                v = row.get(name, {})
                cells += f"{pc(_rel(v.get('eps_o'), r['eps_o']))} | {pc(_rel(v.get('eps_c'), r['eps_c']))} | "
            out.append(f"| {r['s']} | {r['density']} | {r['n']} | {f(r['eps_o'], 6)} | {f(r['eps_c'], 6)} | "
                       f"{cells}{r['cpu_s']:.0f} |")
        out.append("")
    if "thickness" in rec:
        names = [n for n in ("rod_fibre", "rod_fibre_nh", "rod_continuum_nh") if n in rec["thickness"]["rows"][0]]
        labels = {"rod_fibre": "rod fibre", "rod_fibre_nh": "rod fibre, neo-Hookean",
                  "rod_continuum_nh": "rod continuum law, neo-Hookean"}
        out += ["| t | continuum eps_b | eps_o | eps_c | " + " | ".join(f"{labels[n]}: d eps_b | d eps_o | d eps_c"
                                                                     for n in names) + " |",
                "|" + " --- |" * (4 + 3 * len(names))]
        for r in rec["thickness"]["rows"]:
            c = r["continuum"]
            cells = " | ".join(pc(r[n]["relative"][q]) for n in names for q in ("eps_b", "eps_o", "eps_c"))
            out.append(f"| {r['t']} | {f(c['eps_b'], 6)} | {f(c['eps_o'], 6)} | {f(c['eps_c'], 6)} | {cells} |")
        out.append("")
    if "dual" in rec:
        rods = [n for n in ("rod_fibre_nh_sliding", "rod_continuum_nh_sliding") if n in rec["dual"]["rows"][0]]
        labels = {"rod_fibre_nh_sliding": "rod fibre, neo-Hookean, sliding",
                  "rod_continuum_nh_sliding": "rod continuum law, neo-Hookean, sliding"}
        out += ["| (z_r, z_l) | continuum regime | eps_o (r, l) | eps_c (r, l) | rod fibre | "
                + " | ".join(f"{labels[n]} | its d eps_o (r, l) | d eps_c (r, l)" for n in rods) + " |",
                "|" + " --- |" * (5 + 3 * len(rods))]
        for r in rec["dual"]["rows"]:
            c, a = r["continuum"], r["rod_fibre"]
            two = lambda d: "—" if not d else f"{f(d.get('right'))}, {f(d.get('left'))}"  # noqa: E731
            cells = []
            for n in rods:
                b = r[n]
                rel = b.get("relative", {})
                cells.append(f"{b.get('regime')} | {pc(rel.get('eps_o_right'))}, {pc(rel.get('eps_o_left'))} | "
                             f"{pc(rel.get('eps_c_right'))}, {pc(rel.get('eps_c_left'))}")
            out.append(f"| ({r['z_r']}, {r['z_l']}) | {c.get('regime') or c.get('error')} | {two(c.get('eps_o'))} | "
                       f"{two(c.get('eps_c'))} | {a.get('regime')} | " + " | ".join(cells) + " |")
        n_same = {n: sum(1 for r in rec["dual"]["rows"] if r[n].get("same_regime")) for n in rods}
        out.append("\nsame regime as the continuum: " + ", ".join(f"{labels[n]} {v} of {len(rec['dual']['rows'])}"
                                                                 for n, v in n_same.items()))
        out.append("")
    if "offmid" in rec:
        out += ["| z | s | continuum eps_b (frictionless cut) | bonded cut | "
                + " | ".join(f"{ROD_LABELS[n]}: d eps_b" for n in ROD_LABELS) + " |", "|" + " --- |" * (4 + len(ROD_LABELS))]
        for r in rec["offmid"]["rows"]:
            out.append(f"| {r['z']:g} | {r['s']} | {f(r['continuum'], 6)} | {f(r['continuum_bonded'], 6)} | "
                       + " | ".join(pc(r.get(n + "_relative")) for n in ROD_LABELS) + " |")
        out.append("")
    if "rodspeed" in rec:
        names = [n for n in RODSPEED_RODS if n in rec["rodspeed"]["rows"][0]]
        out += ["| s | " + " | ".join(f"{n}: protocol CPU (s), ratio to Hooke's fibre law" for n in names) + " |",
                "|" + " --- |" * (1 + len(names))]
        for r in rec["rodspeed"]["rows"]:
            out.append(f"| {r['s']} | " + " | ".join(f"{r[n]['cpu_s']:.2f}, {r[n]['cpu_s'] / r['hookean']['cpu_s']:.2f}"
                                                   for n in names) + " |")
    return "\n".join(out)


SECTIONS = {"unslit": section_unslit, "slits": section_slits, "protocol": section_protocol,
            "rodspeed": section_rodspeed, "offmid": section_offmid, "thickness": section_thickness,
            "dual": section_dual, "opencrack": section_opencrack, "matrix": section_matrix}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sections", nargs="*", default=["unslit", "slits"], choices=sorted(SECTIONS) + ["table"])
    ap.add_argument("--thicknesses", type=float, nargs="+", default=[0.05, 0.1, 0.125, 0.15])
    ap.add_argument("--unslit-density", type=int, default=8)
    ap.add_argument("--s-values", type=float, nargs="+", default=[0.4, 0.6, 0.8, 0.95])
    ap.add_argument("--z", type=float, nargs="+", default=[0.0], help="slit heights (protocol: the first)")
    ap.add_argument("--density", type=int, default=4)
    ap.add_argument("--protocol-density", type=int, default=8)
    ap.add_argument("--slit-thicknesses", type=float, nargs="+", default=[0.05, 0.1, 0.15])
    ap.add_argument("--repeats", type=int, default=5, help="rodspeed: the best of this many runs")
    ap.add_argument("--workers", type=int, default=2, help="matrix: processes")
    ap.add_argument("--reuse-continuum", action="store_true",
                    help="slits, thickness, dual: the continuum's rows from the results file (same point and "
                         "density), compute only the rods")
    args = ap.parse_args(argv)
    import slitcont

    old = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    rec = {"machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                       "cpus": os.cpu_count(), "python": platform.python_version(),
                       "slitcont": getattr(slitcont, "__version__", "?"), "load_average_at_start": os.getloadavg()},
           "commit": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                                    text=True).stdout.strip()}
    for name in args.sections:
        if name == "table":
            continue
        t0 = time.perf_counter()
        rec[name] = SECTIONS[name](args)
        rec[name]["wall_s"] = time.perf_counter() - t0
        old.update(rec)
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(json.dumps(old, indent=1, default=float))
    print(tables(old))
    print(f"wrote {RESULTS}" if len(args.sections) > (1 if "table" in args.sections else 0) else "")
    return 0


if __name__ == "__main__":
    sys.exit(main())
