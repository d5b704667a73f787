"""The engine at scale: cost per step, bice, setup, 2D Bratu.

Run from the repository root with

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/bench_engine.py [--quick]

Parts (``--parts a,b,c,d``; default all):

(a) **Cost per step** against ``Newton iterations x one sparse factorisation of H``
    at the same ``n``, measured in the same run: ``ratio = wall / (N_newton * t_LU)``,
    ``t_LU`` the median time of ``scipy.sparse.linalg.splu(H)`` (SuperLU, COLAMD, the
    engine's own factoriser) of the Hessian at the branch's last point, ``N_newton`` the
    recorded Newton iterations of the accepted points (``branch.newton_iterations``).
    Everything else the engine does (tangents, monitors, inertia, locating, rejected
    steps, bookkeeping) is in the ratio. Target: ratio <= 3. Cases: 1D Bratu
    (``tests/bratu_models.bratu1d_elements``, from lam = 0 round the fold to lam = 3 on
    the upper branch), 2D Bratu (``bratu2d_elements``, round the fold to lam = 6 on
    the upper branch), and the rod (``slitcont.beam.beam_model(t=0.125, segments=N)``,
    the straight branch over eps in [0.001, 0.07], through the Euler branch point).
(b) **Bratu 1D against bice 0.4.6** (``pip install bice==0.4.6`` or ``pip install -e
    ".[bench]"``; skipped with a message when bice is missing): n = 100, 1000, 1e4, from
    lam = 0 round the fold back to lam <= 3, both in one fresh process per n: setup +
    continuation (cold: element compile for slitcont, operator build for bice; sympy's
    own lazy imports, 0.1-0.2 s once per process, are finished first and recorded as
    ``sympy_import_s``, as bice's imports are not timed either) and
    continuation alone (best of 5 runs, alternating slitcont and bice so that a drifting
    machine load affects both alike). Targets (n = 1000): setup +
    continuation >= 5x faster than bice, continuation alone >= 8x; n = 100 >= 15x;
    n = 1e4 >= 5x; slitcont's fold error <= 1e-12.
(c) **Setup** (sympy -> compiled problem), each in a fresh process (a cache miss),
    then again in the same process (a cache hit): 1D Bratu through the sympy-sum path
    (``EnergyProblem.from_sympy`` of ``tests/reference_bratu.bratu_energy``) and
    through element assembly, 2D Bratu by element assembly at 1e4 and 1e5 unknowns, and
    the rod (``models/beam_s06.toml`` at N segments: the scene's model and its problem,
    ``slitcont.pipeline.build``). Targets: n = 1e4 1D and 1e5 2D under 5 s; a cache hit
    under 50 ms.
(d) **2D Bratu 100 x 100 through the fold**: the wall time of (a)'s run (target < 5 s).

Every case runs in its own subprocess with a time limit (``--timeout``, seconds) and
an address-space limit (``--mem-gb``), so a dense n x n allocation or a run that
would take an hour is reported (``TIMEOUT``, ``MemoryError``) instead of hanging the
machine. Results are printed as tables and written as JSON to
``$TMPDIR/slitcont-bench/engine.json`` (untracked), or to
``benchmarks/results/engine.json`` with ``--write-results``.

Options: ``--quick`` (a one-minute version: small sizes, no repeats), ``--bratu1d
1000,10000``, ``--bratu2d 50,100``, ``--rod 80,160``, ``--bice-sizes 100,1000``,
``--setup-1d 1000,10000``, ``--setup-2d 100,317``, ``--setup-beam 80,1000``, ``--engine PATH`` (run against the
slitcont package under PATH, e.g. an export of another commit), ``--profile CASE``
(run one case under cProfile in this process and print where the time goes; CASE is
``bratu1d:10000``, ``bratu2d:100`` or ``rod:640``).

The bice problem (``_bice_problem``) follows bice's own examples: a ``bice.Equation``
with ``rhs`` and an analytic sparse ``jacobian``, a ``bice.Problem`` with the
continuation parameter ``(equation, "lam")``, ``PseudoArclengthContinuation``,
``settings.neigs = 1`` (the eigenvalue nearest 0 by ARPACK shift-invert: the
stability count) and ``settings.always_locate_bifurcations = True`` (bice's fold
location: bisection on that eigenvalue). It solves the *same* discrete equations
as slitcont (the 3-point Laplacian, ``u = 0`` at ``x = 0, 1``; bice's
``FiniteDifferencesEquation`` with findiff 0.16 builds a 5-point fourth-order
Laplacian for ``approx_order=2``, a different discrete problem). Same Newton
tolerance (1e-10; bice measures the 2-norm of the update, slitcont the max-norm of
update and residual), same growth/shrink rule (x1.5 below 3 iterations, x0.5 above),
at most 12 iterations. What differs: bice's arclength is Euclidean in ``(u, lam)``,
slitcont's is ``0.5 |du|^2 / n + 0.5 dlam^2``, so bice's steps are scaled by
``sqrt(2 n)`` (equal steps where ``u`` dominates, as past the fold); bice's predictor
is the secant, slitcont's the tangent (one more solve per point); bice's
``dF/dlam`` is a finite difference; bice's fold is located to |eigenvalue| < 1e-5 or a
bisection interval of 1e-4 steps, slitcont's to 1e-10 in lam (both errors are
reported); bice cannot stop at lam = 3 exactly, it stops at the first point below.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

TARGET_RATIO = 3.0

# ----------------------------------------------------------------------------- problems


def _paths(engine: str | None) -> None:
    for p in (str(ROOT / "tests"), engine or str(ROOT)):
        if p not in sys.path:
            sys.path.insert(0, p)


#: The 1D fold reference's sparse LU of its extended system (state, null vector, lam) fills far more than
#: the engine's: 7 s and 1.2 GB at n = 2e4, 300 s and 23 GB at n = 1e5 (over the cases' address-space
#: limit): above this size no reference is computed and the row says so.
REFERENCE_1D_MAX = 20000


def _no_reference(n: int) -> float:
    raise RuntimeError(f"no reference above n = {REFERENCE_1D_MAX} (its sparse LU needs 23 GB at n = 1e5); "
                       f"n = {n}")


def _fold_ref_1d(n: int) -> tuple[float, float]:
    """``(lam_fold, tol)``: ``reference_bratu.fold_reference`` and the step bound it stops at.

    Its stopping test (a step below 1e-14 of max |z| over state, null vector and lam) cannot be met
    at n >= 5000 (the extended system's condition grows like n^2); it then stops where the steps,
    already below 1e-9, no longer halve: Newton converges quadratically, so lam is at round-off.
    """
    from reference_bratu import fold_reference
    return float(fold_reference(n)[0]), 1e-9


def _bratu1d_settings(n: int):
    from slitcont import ContinuationSettings
    return ContinuationSettings(p_min=0.0, p_max=4.0, ds=0.05, ds_max=0.2, user_params=(3.0,))


def _case_problem(kind: str, size: int):
    """``(problem, u0, p0, settings, stop, reference_fold)`` for a case; the reference is lazy."""
    import numpy as np
    if kind == "bratu1d":
        from bratu_models import bratu1d_elements
        prob = bratu1d_elements(size)
        return (prob, np.zeros(size), 0.0, _bratu1d_settings(size),
                lambda s: s.kind == "user" and float(np.max(s.state)) > 1.3,   # fold u_max = 1.187
                lambda: _fold_ref_1d(size)[0] if size <= REFERENCE_1D_MAX else _no_reference(size))
    if kind == "bratu2d":
        from bratu_models import bratu2d_elements
        from reference_bratu2d import fold_reference
        from slitcont import ContinuationSettings
        prob = bratu2d_elements(size)
        st = ContinuationSettings(p_min=0.0, p_max=8.0, ds=0.05, ds_max=0.2, user_params=(6.0,))
        return (prob, np.zeros(size * size), 0.0, st,
                lambda s: s.kind == "user" and float(np.max(s.state)) > 1.5,   # fold u_max = 1.39
                lambda: fold_reference(size).lam)
    if kind == "rod":
        from slitcont import ContinuationSettings
        from slitcont.beam import beam_model, beam_params
        model = beam_model(t=0.125, segments=size)
        prob = model.problem().with_params(**beam_params(model.layout))
        st = ContinuationSettings(p_min=0.001, p_max=0.07, ds=0.002, ds_max=0.005, trace_inadmissible=False)
        return prob, np.zeros(prob.n), 0.001, st, None, None
    raise ValueError(f"unknown case kind {kind!r}")


def _count_steps(br) -> int:
    """Accepted steps: points minus the start and the inserted (located) special points."""
    return len(br.param) - len(br.special_points)


def _time_lu(H, budget: float = 2.0, at_least: int = 3) -> tuple[float, int]:
    import scipy.sparse.linalg as spla
    H = H.tocsc()
    times = []
    t_end = time.perf_counter() + budget
    while len(times) < at_least or (time.perf_counter() < t_end and len(times) < 15):
        t0 = time.perf_counter()
        lu = spla.splu(H)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), int(lu.L.nnz + lu.U.nnz)


def _time_call(f, budget: float = 1.0, at_least: int = 3) -> float:
    times = []
    t_end = time.perf_counter() + budget
    while len(times) < at_least or (time.perf_counter() < t_end and len(times) < 50):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def case_step(kind: str, size: int, repeats: int = 1) -> dict:
    """Part (a): one continuation run, timed, with its per-iteration floor measured on its own H."""
    import numpy as np
    from slitcont import PALC, continuation
    row: dict = {"kind": kind, "size": size}
    t0 = time.perf_counter()
    prob, u0, p0, st, stop, ref = _case_problem(kind, size)
    row["setup_s"] = time.perf_counter() - t0
    row["n"] = int(prob.n)
    walls = []
    br = None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        br = continuation(prob, u0, p0, st, PALC(), stop=stop, throw=False)
        walls.append(time.perf_counter() - t0)
    row.update(wall_s=min(walls), walls_s=walls, status=br.status.name, message=br.message,
               points=len(br.param), steps=_count_steps(br),
               newton_iterations=int(np.sum(br.newton_iterations)),
               special_points=[(s.kind, float(s.param)) for s in br.special_points])
    last = br
    if kind == "rod":  # the straight branch, then the buckled one switched at its first branch point
        bps = br.select("branch_point")
        if bps:
            from slitcont import switch_branch
            t0 = time.perf_counter()
            try:
                sw = switch_branch(br, bps[0], throw=False)
            except Exception as exc:  # noqa: BLE001 - reported, the straight branch still counts
                row["switch_error"] = f"{type(exc).__name__}: {exc}"
            else:
                row["switch_s"] = time.perf_counter() - t0
                row["wall_s"] += row["switch_s"]
                row["steps"] += _count_steps(sw)
                row["newton_iterations"] += int(np.sum(sw.newton_iterations))
                row["switched_status"] = sw.status.name
                row["switched_special_points"] = [(s.kind, float(s.param)) for s in sw.special_points]
                last = sw
    q, p = last.state[-1], float(last.param[-1])
    H = prob.hessian(q, p)
    row["hessian_nnz"] = int(H.nnz)
    row["lu_s"], row["lu_nnz"] = _time_lu(H)
    row["linearization_s"] = _time_call(lambda: prob.linearization(q, p))
    row["floor_s"] = row["newton_iterations"] * row["lu_s"]
    row["ratio"] = row["wall_s"] / row["floor_s"]
    row["ms_per_step"] = 1e3 * row["wall_s"] / max(row["steps"], 1)
    folds = br.select("fold")
    if folds:
        row["fold"] = float(folds[0].param)
        if ref is not None:
            t0 = time.perf_counter()
            try:
                row["fold_ref"] = float(ref())
            except Exception as exc:  # noqa: BLE001 - the timing row is kept, the reference failure reported
                row["reference_error"] = f"{type(exc).__name__}: {exc}"
            else:
                row["reference_s"] = time.perf_counter() - t0
                row["fold_err"] = abs(row["fold"] - row["fold_ref"])
    bps = br.select("branch_point")
    if bps:
        row["branch_points"] = [float(b.param) for b in bps]
    return row


# ----------------------------------------------------------------------------- bice


def _bice_problem(n: int):
    """1D Bratu in bice: the same discrete equations as slitcont's (3-point Laplacian)."""
    import numpy as np
    import scipy.sparse as sps
    from bice import Equation, Problem

    h = 1.0 / (n + 1)
    lap = sps.diags([np.ones(n - 1), -2.0 * np.ones(n), np.ones(n - 1)], [-1, 0, 1], format="csr") / h ** 2

    class BratuEquation(Equation):
        def __init__(self):
            super().__init__(shape=(n,))
            self.u = np.zeros(n)
            self.lam = 0.0

        def rhs(self, u):
            return lap @ u + self.lam * np.exp(u)

        def jacobian(self, u):
            return lap + sps.diags(self.lam * np.exp(u))

    class Bratu(Problem):
        def __init__(self):
            super().__init__()
            self.bratu = BratuEquation()
            self.add_equation(self.bratu)
            self.continuation_parameter = (self.bratu, "lam")

    prob = Bratu()
    prob.settings.neigs = 1
    prob.settings.always_locate_bifurcations = True
    stp = prob.continuation_stepper
    scale = math.sqrt(2 * n)            # slitcont's norm divides |du|^2 by n and weights both halves 0.5
    stp.ds, stp.ds_max, stp.ds_min = 0.05 * scale, 0.2 * scale, 1e-7 * scale
    stp.convergence_tolerance = 1e-10
    stp.max_newton_iterations = 12
    stp.ndesired_newton_steps = 3
    stp.ds_increase_factor = 1.5
    stp.ds_decrease_factor = 0.5
    return prob


def _bice_run(prob, lam_end: float = 3.0, max_steps: int = 5000) -> tuple[int, float]:
    steps, pmax, passed = 0, -math.inf, False
    sink = io.StringIO()
    while steps < max_steps:
        with contextlib.redirect_stdout(sink):
            prob.continuation_step()
        steps += 1
        p = prob.get_continuation_parameter()
        passed = passed or p < pmax
        pmax = max(pmax, p)
        if passed and p <= lam_end:
            break
    return steps, pmax


def case_bice(n: int, repeats: int = 3) -> dict:
    try:
        import bice
    except ImportError:
        return {"n": n, "skipped": "bice is not installed (pip install bice==0.4.6, or pip install -e '.[bench]')"}
    row: dict = {"n": n, "bice_version": getattr(bice, "__version__", "?")}
    t0 = time.perf_counter()
    prob = _bice_problem(n)
    row["setup_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    steps, pmax = _bice_run(prob)
    row["cont_first_s"] = time.perf_counter() - t0
    row["total_s"] = row["setup_s"] + row["cont_first_s"]
    walls = [row["cont_first_s"]]
    for _ in range(repeats - 1):
        p2 = _bice_problem(n)
        t0 = time.perf_counter()
        _bice_run(p2)
        walls.append(time.perf_counter() - t0)
    row["cont_s"] = min(walls)
    p3 = _bice_problem(n)           # the same run without eigenvalues: no stability, no fold location
    p3.settings.neigs = 0
    p3.settings.always_locate_bifurcations = False
    t0 = time.perf_counter()
    row["steps_noeig"] = _bice_run(p3)[0]
    row["cont_noeig_s"] = time.perf_counter() - t0
    bifs = prob.bifurcation_diagram.active_branch.bifurcations()
    ref, row["reference_tol"] = _fold_ref_1d(n)
    row.update(steps=steps, end_param=prob.get_continuation_parameter(), max_param=pmax,
               fold=[float(b.p) for b in bifs], fold_ref=ref)
    row["fold_err"] = min((abs(f - ref) for f in row["fold"]), default=None)
    row["max_param_err"] = abs(pmax - ref)
    return row


def _finish_sympy_imports() -> float:
    """Seconds sympy takes to finish importing: its first ``Add`` imports ``sympy.tensor`` and
    ``sympy.combinatorics`` (0.1-0.2 s, once per process). That is import time, like bice's
    ``import bice``, and is excluded from both sides' setup; the row records it."""
    import sympy as sp
    t0 = time.perf_counter()
    a, b = sp.symbols("_warm_a _warm_b")
    _ = (b - a) ** 2 / 2 - sp.exp(a)
    return time.perf_counter() - t0


def case_slit_vs_bice(n: int, repeats: int = 3) -> dict:
    """slitcont's side of (b): cold setup (element compile) + continuation, then continuation alone."""
    import numpy as np
    from slitcont import PALC, continuation
    from bratu_models import bratu1d_elements
    row: dict = {"n": n, "sympy_import_s": _finish_sympy_imports()}
    t0 = time.perf_counter()
    prob = bratu1d_elements(n)
    row["setup_s"] = time.perf_counter() - t0
    stop = lambda s: s.kind == "user" and float(np.max(s.state)) > 1.3  # noqa: E731
    st = _bratu1d_settings(n)
    t0 = time.perf_counter()
    br = continuation(prob, np.zeros(n), 0.0, st, PALC(), stop=stop, throw=False)
    row["cont_first_s"] = time.perf_counter() - t0
    row["total_s"] = row["setup_s"] + row["cont_first_s"]
    walls = [row["cont_first_s"]]
    for _ in range(repeats - 1):
        t0 = time.perf_counter()
        continuation(prob, np.zeros(n), 0.0, st, PALC(), stop=stop, throw=False)
        walls.append(time.perf_counter() - t0)
    row["cont_s"] = min(walls)
    folds = br.select("fold")
    ref, row["reference_tol"] = _fold_ref_1d(n)
    row.update(status=br.status.name, steps=_count_steps(br), newton_iterations=int(np.sum(br.newton_iterations)),
               end_param=float(br.param[-1]), fold=float(folds[0].param) if folds else None, fold_ref=ref)
    row["fold_err"] = abs(row["fold"] - ref) if folds else None
    return row


def case_pair(n: int, repeats: int = 3) -> dict:
    """Part (b) in one process: cold setup + continuation of each, then both continued alternately.

    Alternating the repeats (slitcont, bice, slitcont, bice, ...) and keeping each one's
    best makes the ratio robust to a machine whose load drifts during the run.
    """
    import numpy as np
    from slitcont import PALC, continuation
    from bratu_models import bratu1d_elements
    try:
        import bice  # noqa: F401
    except ImportError:
        bice = None
    stop = lambda s: s.kind == "user" and float(np.max(s.state)) > 1.3  # noqa: E731
    st = _bratu1d_settings(n)
    S: dict = {"n": n, "sympy_import_s": _finish_sympy_imports()}
    t0 = time.perf_counter()
    prob = bratu1d_elements(n)
    S["setup_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    br = continuation(prob, np.zeros(n), 0.0, st, PALC(), stop=stop, throw=False)
    S["cont_first_s"] = time.perf_counter() - t0
    S["total_s"] = S["setup_s"] + S["cont_first_s"]
    B: dict = {"n": n}
    if bice is None:
        B["skipped"] = "bice is not installed (pip install bice==0.4.6, or pip install -e '.[bench]')"
    else:
        t0 = time.perf_counter()
        bp = _bice_problem(n)
        B["setup_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        B["steps"], B["max_param"] = _bice_run(bp)
        B["cont_first_s"] = time.perf_counter() - t0
        B["total_s"] = B["setup_s"] + B["cont_first_s"]
        B["end_param"] = bp.get_continuation_parameter()
        B["fold"] = [float(b.p) for b in bp.bifurcation_diagram.active_branch.bifurcations()]
    sw, bw, bnw = [S["cont_first_s"]], [B.get("cont_first_s", math.inf)], []
    for _ in range(repeats - 1):
        t0 = time.perf_counter()
        continuation(prob, np.zeros(n), 0.0, st, PALC(), stop=stop, throw=False)
        sw.append(time.perf_counter() - t0)
        if bice is not None:
            bp2 = _bice_problem(n)
            t0 = time.perf_counter()
            _bice_run(bp2)
            bw.append(time.perf_counter() - t0)
    if bice is not None:
        bp3 = _bice_problem(n)
        bp3.settings.neigs = 0
        bp3.settings.always_locate_bifurcations = False
        t0 = time.perf_counter()
        B["steps_noeig"] = _bice_run(bp3)[0]
        bnw.append(time.perf_counter() - t0)
        B["cont_noeig_s"] = min(bnw)
        B["cont_s"], B["cont_walls_s"] = min(bw), bw
    S["cont_s"], S["cont_walls_s"] = min(sw), sw
    ref, tol = _fold_ref_1d(n)
    folds = br.select("fold")
    S.update(status=br.status.name, steps=_count_steps(br), newton_iterations=int(np.sum(br.newton_iterations)),
             end_param=float(br.param[-1]), fold=float(folds[0].param) if folds else None, fold_ref=ref,
             reference_tol=tol)
    S["fold_err"] = abs(S["fold"] - ref) if folds else None
    if bice is not None:
        B["fold_ref"] = ref
        B["fold_err"] = min((abs(f - ref) for f in B["fold"]), default=None)
    return {"slitcont": S, "bice": B}


# ----------------------------------------------------------------------------- setup


def case_setup(path: str, size: int) -> dict:
    """Part (c): a cache miss (fresh process) and a hit (the same build again)."""
    row: dict = {"path": path, "size": size}
    if path == "sympy1d":
        from reference_bratu import bratu_energy
        from slitcont.problem import EnergyProblem
        t0 = time.perf_counter()
        E, u, lam = bratu_energy(size)
        row["sympy_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        prob = EnergyProblem.from_sympy(E, u, lam)
        row["compile_s"] = time.perf_counter() - t0
        row["miss_s"] = row["sympy_s"] + row["compile_s"]
        t0 = time.perf_counter()
        EnergyProblem.from_sympy(E, u, lam)
        row["hit_same_expr_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        E2, u2, lam2 = bratu_energy(size)
        EnergyProblem.from_sympy(E2, u2, lam2)
        row["hit_s"] = time.perf_counter() - t0     # what a user re-running the script pays
    elif path in ("elements1d", "elements2d"):
        from bratu_models import bratu1d_elements, bratu2d_elements
        build = bratu1d_elements if path == "elements1d" else bratu2d_elements
        t0 = time.perf_counter()
        prob = build(size)
        row["miss_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        build(size)
        row["hit_s"] = time.perf_counter() - t0
    elif path == "beam":
        import tomllib
        from slitcont.pipeline import build
        from slitcont.scene import Scene
        raw = tomllib.loads((ROOT / "models" / "beam_s06.toml").read_text())
        raw["model"]["segments"] = int(size)
        t0 = time.perf_counter()
        _, prob = build(Scene.from_dict(raw))
        row["miss_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        build(Scene.from_dict(raw))
        row["hit_s"] = time.perf_counter() - t0
    else:
        raise ValueError(path)
    row["n"] = int(prob.n)
    return row


# ----------------------------------------------------------------------------- runner


def _worker(spec: dict) -> dict:
    _paths(spec.get("engine"))
    if spec.get("mem_gb"):
        lim = int(spec["mem_gb"] * 2 ** 30)
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
    import slitcont
    fn = {"step": case_step, "bice": case_bice, "slit_vs_bice": case_slit_vs_bice, "pair": case_pair,
          "setup": case_setup}[spec["case"]]
    out = fn(**spec["args"])
    out["slitcont_file"] = slitcont.__file__
    return out


def run_case(spec: dict, timeout: float) -> dict:
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    t0 = time.perf_counter()
    try:
        cp = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(spec)],
                            capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {**spec["args"], "error": f"TIMEOUT after {timeout:.0f} s", "elapsed_s": time.perf_counter() - t0}
    lines = [ln for ln in cp.stdout.splitlines() if ln.startswith("RESULT ")]
    if cp.returncode != 0 or not lines:
        tail = (cp.stderr or cp.stdout).strip().splitlines()[-3:]
        return {**spec["args"], "error": " | ".join(tail) or f"exit {cp.returncode}",
                "elapsed_s": time.perf_counter() - t0}
    out = json.loads(lines[-1][len("RESULT "):])
    out["elapsed_s"] = time.perf_counter() - t0
    return out


def _fmt(x, spec=".3g", width=9) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return f"{'-':>{width}}"
    return f"{x:>{width}{spec}}"


def _sizes(text: str) -> list[int]:
    """``"1000,1e4"`` -> ``[1000, 10000]``; ``"none"`` -> ``[]``."""
    return [int(float(s)) for s in text.split(",") if s.strip() and s.strip().lower() != "none"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a one-minute version")
    ap.add_argument("--parts", default="a,b,c,d")
    ap.add_argument("--bratu1d", default=None)
    ap.add_argument("--bratu2d", default=None)
    ap.add_argument("--rod", default=None)
    ap.add_argument("--bice-sizes", default=None)
    ap.add_argument("--bice-only", default=None, help="sizes at which to run bice's side of (b) only")
    ap.add_argument("--setup-1d", default=None)
    ap.add_argument("--setup-2d", default=None)
    ap.add_argument("--setup-sympy", default=None)
    ap.add_argument("--setup-beam", default=None)
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per case")
    ap.add_argument("--mem-gb", type=float, default=12.0, help="address-space limit per case")
    ap.add_argument("--engine", default=None, help="directory holding the slitcont package to measure")
    ap.add_argument("--write-results", action="store_true", help="write benchmarks/results/engine.json")
    ap.add_argument("--out", default=None, help="JSON output path")
    ap.add_argument("--profile", default=None, help="CASE: bratu1d:N, bratu2d:N or rod:N, under cProfile")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.worker:
        out = _worker(json.loads(args.worker))
        print("RESULT " + json.dumps(out, default=float))
        return 0
    if args.profile:
        return profile(args.profile, args.engine, args.out)

    q = args.quick
    b1 = _sizes(args.bratu1d or ("1000" if q else "1000,10000,100000"))
    b2 = _sizes(args.bratu2d or ("20" if q else "50,100,200,300"))
    rods = _sizes(args.rod or ("80" if q else "80,160,320,640,1280"))
    bs = _sizes(args.bice_sizes or ("100,1000" if q else "100,1000,10000"))
    s1 = _sizes(args.setup_1d or ("1000,10000" if q else "1000,10000,100000"))
    s2 = _sizes(args.setup_2d or ("100" if q else "100,317"))
    ssy = _sizes(args.setup_sympy or ("200" if q else "1000,10000"))
    sb = _sizes(args.setup_beam or ("80" if q else "80,320,1000"))
    reps = 1 if q else 3
    parts = set(args.parts.split(","))
    common = {"engine": args.engine, "mem_gb": args.mem_gb}
    results: dict = {"benchmark": "engine", "timestamp": time.strftime("%Y-%m-%dT%H:%M:%S"),
                     "environment": _environment(args.engine), "argv": sys.argv[1:]}

    out = Path(args.out) if args.out else (HERE / "results" / "engine.json" if args.write_results
                                           else Path(tempfile.gettempdir()) / "slitcont-bench" / "engine.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_suffix(".partial.jsonl")
    partial.write_text("")

    def go(case, **kw):
        r = run_case({"case": case, "args": kw, **common}, args.timeout)
        print("   ", case, kw, "->", "ERROR " + r["error"] if "error" in r else f"{r['elapsed_s']:.1f} s", flush=True)
        with open(partial, "a") as f:     # every case as it ends, so an interrupted run keeps its numbers
            f.write(json.dumps({"case": case, **r}, default=float) + "\n")
        return r

    if "a" in parts or "d" in parts:
        print("(a) cost per step", flush=True)
        cases = [("bratu1d", n) for n in b1] + [("bratu2d", n) for n in b2] + [("rod", N) for N in rods]
        if "a" not in parts:
            cases = [("bratu2d", 100)]
        results["step"] = [go("step", kind=k, size=s) for k, s in cases]
    if "b" in parts:
        print("(b) against bice", flush=True)
        results["bice"] = []
        for n in bs:
            r_reps = (5 if not q else 2) if n <= 1000 else 1
            r = go("pair", n=n, repeats=r_reps)
            results["bice"].append(r if "error" not in r else {"slitcont": r, "bice": {"n": n, "error": r["error"]}})
        for n in _sizes(args.bice_only or "none"):   # bice alone (slitcont's side measured elsewhere)
            results["bice"].append({"slitcont": {"n": n, "skipped": "not run (--bice-only)"},
                                    "bice": go("bice", n=n, repeats=1)})
    if "c" in parts:
        print("(c) setup", flush=True)
        results["setup"] = ([go("setup", path="sympy1d", size=n) for n in ssy]
                            + [go("setup", path="elements1d", size=n) for n in s1]
                            + [go("setup", path="elements2d", size=n) for n in s2]
                            + [go("setup", path="beam", size=n) for n in sb])
    report(results)
    out.write_text(json.dumps(results, indent=2, default=float))
    print(f"\nwrote {out}")
    return 0


def _environment(engine) -> dict:
    import numpy
    import scipy
    env = {"python": platform.python_version(), "numpy": numpy.__version__, "scipy": scipy.__version__,
           "machine": platform.machine(), "processor": platform.processor(), "cpu_count": os.cpu_count(),
           "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"), "engine": engine or str(ROOT),
           "load_average_at_start": os.getloadavg()}
    try:
        env["git_head"] = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                         capture_output=True, text=True).stdout.strip()
        env["git_dirty_engine"] = bool(subprocess.run(
            ["git", "-C", str(ROOT), "status", "--porcelain", "slitcont"], capture_output=True,
            text=True).stdout.strip())
    except OSError:
        pass
    try:
        import casadi
        env["casadi"] = casadi.__version__
    except ImportError:
        pass
    return env


def report(res: dict) -> None:
    if res.get("step"):
        print("\n(a) per step vs Newton iterations x one sparse LU of H (ratio = wall / (N_newton t_LU); target <= 3)")
        head = (f"{'case':>8} {'size':>6} {'n':>7} {'setup s':>8} {'wall s':>9} {'steps':>5} {'Newton':>6} "
                f"{'ms/step':>8} {'t_LU ms':>8} {'t_lin ms':>8} {'ratio':>7} {'fold err':>9}  status")
        print(head)
        print("-" * len(head))
        for r in res["step"]:
            if "error" in r:
                print(f"{r['kind']:>8} {r['size']:>6}  FAILED: {r['error'][:150]}")
                continue
            print(f"{r['kind']:>8} {r['size']:>6} {r['n']:>7} {_fmt(r['setup_s'], '.3f', 8)} "
                  f"{_fmt(r['wall_s'], '.3f')} {r['steps']:>5} {r['newton_iterations']:>6} "
                  f"{_fmt(r['ms_per_step'], '.2f', 8)} {_fmt(1e3 * r['lu_s'], '.3f', 8)} "
                  f"{_fmt(1e3 * r['linearization_s'], '.3f', 8)} {_fmt(r['ratio'], '.1f', 7)} "
                  f"{_fmt(r.get('fold_err'), '.1e')}  {r['status']}"
                  + ("  PASS" if r["ratio"] <= TARGET_RATIO else "  FAIL"))
        d = [r for r in res["step"] if r.get("kind") == "bratu2d" and r.get("size") == 100]
        if d:
            r = d[0]
            print(f"\n(d) 2D Bratu 100 x 100 through the fold: "
                  + (f"{r['wall_s']:.2f} s (target < 5 s: {'PASS' if r['wall_s'] < 5 else 'FAIL'}), "
                     f"fold error {r.get('fold_err', float('nan')):.1e}" if "error" not in r else r["error"]))
    if res.get("bice"):
        print("\n(b) Bratu 1D, lam = 0 round the fold back to lam <= 3: slitcont vs bice 0.4.6, same run")
        head = (f"{'n':>6} {'':>8} {'setup s':>8} {'cont s':>8} {'total s':>8} {'steps':>5} "
                f"{'fold err':>9} {'speed-up total':>14} {'speed-up cont':>13}")
        print(head)
        print("-" * len(head))
        targets = {100: (15, 15), 1000: (5, 8), 10000: (5, 5)}
        for pair in res["bice"]:
            s, b = pair["slitcont"], pair["bice"]
            n = s.get("n", b.get("n"))
            for name, r in (("slitcont", s), ("bice", b)):
                if "error" in r or "skipped" in r:
                    print(f"{n:>6} {name:>8}  {r.get('error') or r.get('skipped')}")
                    continue
                line = (f"{n:>6} {name:>8} {_fmt(r['setup_s'], '.3f', 8)} {_fmt(r['cont_s'], '.3f', 8)} "
                        f"{_fmt(r['total_s'], '.3f', 8)} {r['steps']:>5} {_fmt(r.get('fold_err'), '.1e')}")
                if name == "bice" and all(k in s for k in ("total_s", "cont_s")):
                    st, sc = b["total_s"] / s["total_s"], b["cont_s"] / s["cont_s"]
                    tt, tc = targets.get(n, (5, 5))
                    line += (f" {st:>11.2f}x {'ok' if st >= tt else '--'} {sc:>10.2f}x {'ok' if sc >= tc else '--'}"
                             f"   (targets {tt}x, {tc}x)")
                if name == "bice" and "cont_noeig_s" in r:
                    line += f"\n{'':>15} bice without eigenvalues (no stability, no fold): {r['cont_noeig_s']:.3f} s"
                    if "cont_s" in s:
                        line += f" ({r['cont_noeig_s'] / s['cont_s']:.2f}x slitcont's continuation)"
                print(line)
        print("speed-up = bice time / slitcont time; 'cont': the best of repeats run alternately in one process; "
              "'total': cold setup + first continuation")
    if res.get("setup"):
        print("\n(c) setup: sympy -> compiled problem (fresh process = miss), then the same build again (hit)")
        head = f"{'path':>11} {'size':>7} {'n':>7} {'miss s':>8} {'hit ms':>8}  targets"
        print(head)
        print("-" * len(head))
        for r in res["setup"]:
            if "error" in r:
                print(f"{r['path']:>11} {r['size']:>7}  FAILED: {r['error'][:150]}")
                continue
            extra = ""
            if r["path"] == "sympy1d":
                extra = (f"(sympy sum {r['sympy_s']:.2f} s + from_sympy {r['compile_s']:.2f} s; hit on the same "
                         f"expression {1e3 * r['hit_same_expr_s']:.0f} ms)")
            big = (r["path"].endswith("1d") and r["n"] >= 10000) or (r["path"] == "elements2d" and r["n"] >= 100000)
            verdict = ""
            if big:
                verdict = f"miss < 5 s {'PASS' if r['miss_s'] < 5 else 'FAIL'}; "
            verdict += f"hit < 50 ms {'PASS' if r['hit_s'] < 0.05 else 'FAIL'}"
            print(f"{r['path']:>11} {r['size']:>7} {r['n']:>7} {_fmt(r['miss_s'], '.3f', 8)} "
                  f"{_fmt(1e3 * r['hit_s'], '.1f', 8)}  {verdict} {extra}")


def profile(spec: str, engine: str | None, out: str | None) -> int:
    """Run one case of (a) under cProfile and print the functions that take the time."""
    import cProfile
    import pstats
    _paths(engine)
    kind, size = spec.split(":")
    size = int(float(size))
    import numpy as np
    from slitcont import PALC, continuation
    t0 = time.perf_counter()
    prob, u0, p0, st, stop, ref = _case_problem(kind, size)
    setup = time.perf_counter() - t0
    pr = cProfile.Profile()
    t0 = time.perf_counter()
    pr.enable()
    brs = [continuation(prob, u0, p0, st, PALC(), stop=stop, throw=False)]
    if kind == "rod" and brs[0].select("branch_point"):
        from slitcont import switch_branch
        brs.append(switch_branch(brs[0], brs[0].select("branch_point")[0], throw=False))
    pr.disable()
    wall = time.perf_counter() - t0
    print(f"{kind} {size} (n = {prob.n}): {wall:.2f} s under cProfile, {sum(map(_count_steps, brs))} steps, "
          f"{sum(int(np.sum(b.newton_iterations)) for b in brs)} Newton iterations, "
          f"status {[b.status.name for b in brs]}")
    path = Path(out) if out else Path(tempfile.gettempdir()) / "slitcont-bench" / f"profile_{kind}_{size}.prof"
    path.parent.mkdir(parents=True, exist_ok=True)
    pr.dump_stats(str(path))
    last = brs[-1]
    q, p = last.state[-1], float(last.param[-1])
    lu_s, lu_nnz = _time_lu(prob.hessian(q, p))
    its = sum(int(np.sum(b.newton_iterations)) for b in brs)
    row = {"kind": kind, "size": size, "n": int(prob.n), "setup_s": setup, "wall_s_under_cprofile": wall,
           "steps": sum(map(_count_steps, brs)), "newton_iterations": its, "lu_s": lu_s, "lu_nnz": lu_nnz,
           "linearization_s": _time_call(lambda: prob.linearization(q, p)), "ratio": wall / (its * lu_s),
           "status": [b.status.name for b in brs]}
    folds = brs[0].select("fold")
    if folds and ref is not None:
        row["fold"] = float(folds[0].param)
        try:
            row["fold_err"] = abs(row["fold"] - float(ref()))
        except Exception as exc:  # noqa: BLE001
            row["reference_error"] = f"{type(exc).__name__}: {exc}"
    path.with_suffix(".json").write_text(json.dumps(row, indent=2, default=float))
    print(f"setup {setup:.3f} s; t_LU(H) {1e3 * lu_s:.3f} ms; ratio wall / (N_newton t_LU) = {row['ratio']:.1f}"
          + (f"; fold error {row['fold_err']:.1e}" if "fold_err" in row else ""))
    s = io.StringIO()
    ps = pstats.Stats(pr, stream=s).strip_dirs()
    ps.sort_stats("tottime").print_stats(18)
    ps.sort_stats("cumulative").print_stats(30)
    print(s.getvalue())
    print(f"profile written to {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
