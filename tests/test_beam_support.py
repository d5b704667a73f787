"""Helpers shared by the beam tests and ``benchmarks/bench_beam.py`` (no tests here).

- :func:`beam_diagram`: the full diagram of a beam (``explore`` from the
  straight state at eps = 0), problems compiled once per structure and moved to
  new parameter values with ``with_params``;
- :func:`critical_strains`: ``eps_b`` and the ends of the stable paths of a
  buckled side: ``eps_o`` (where the stable path that leaves the pitchfork on
  that side ends as the strain rises: a fold or a snapping slit event) and
  ``eps_c`` (where the stable path from the top of the window ends as the
  strain falls);
- :func:`solve_at_xm`: an equilibrium at a prescribed mid-length deflection
  (Newton on ``F = 0, x_m = x*`` with ``eps`` unknown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from slitcont import ContinuationSettings
from slitcont.beam import beam_model, beam_params
from slitcont.explore import explore
from slitcont.graph import BifurcationGraph

_PROBLEMS: dict = {}


def problem_of(model):
    """The compiled problem of ``model``: compiled once per structure, then ``with_params``."""
    key = model.layout.structure()
    base = _PROBLEMS.get(key)
    if base is None:
        base = _PROBLEMS[key] = model.problem()
    return base.with_params(**beam_params(model.layout))


def beam_settings(t: float = 0.125, eps_max: float | None = None, **kw) -> ContinuationSettings:
    """Settings for a beam diagram; strains scale with t^2."""
    scale = (t / 0.125) ** 2
    # p_min > 0: at eps = 0 (no load) every strip's multiplier vanishes and the engine's cone
    # test refuses more than 14 degenerate constraints at one point (docs/engine.md, "Limits met by the models")
    base = dict(p_min=0.001 * scale, p_max=0.1 * scale if eps_max is None else eps_max, ds=0.002 * scale,
                ds_max=0.005 * scale, trace_inadmissible=False)
    base.update(kw)
    return ContinuationSettings(**base)


@dataclass
class Diagram:
    model: object
    problem: object
    exploration: object
    graph: BifurcationGraph


def beam_diagram(settings: ContinuationSettings | None = None, max_branches: int = 200, **model_kw):
    """Explore a beam from the straight state at eps = p_min (default settings: :func:`beam_settings`).

    ``q = 0`` is the straight, uniformly compressed state: an equilibrium at every eps.
    """
    model = beam_model(**model_kw)
    problem = problem_of(model)
    st = settings if settings is not None else beam_settings(model.layout.t)
    ex = explore(problem, np.zeros(problem.n), st.p_min, st, max_branches=max_branches)
    return Diagram(model, problem, ex, BifurcationGraph.from_exploration(ex))


# ----------------------------------------------------------------------------- critical strains
def _ok(b, i) -> bool:
    return bool(b.stable[i] and b.admissible[i])


def follow_stable(graph: BifurcationGraph, node: int, direction: int, sign: int = 1):
    """End node of the stable admissible path leaving ``node`` with eps moving in ``direction``.

    Only segments whose first step lies on the side ``sign * x_m > 0`` are taken.
    """
    eps = {p.id: p.eps for p in graph.points}
    came = None
    for _ in range(10_000):
        step = None
        for b in graph.branches:
            if b is came or len(b.eps) < 2:
                continue
            for orient, here, there in ((1, b.start, b.end), (-1, b.end, b.start)):
                if here != node:
                    continue
                idx = list(range(len(b.eps)))[::orient]
                j = idx[1]
                if not _ok(b, j) or (b.eps[j] - eps[node]) * direction <= 0 or sign * b.x_m[j] <= 0:
                    continue
                if all(_ok(b, k) for k in idx[1:-1]):
                    step = (b, there)
                    break
            if step:
                break
        if step is None:
            break
        came, node = step
    return next(p for p in graph.points if p.id == node)


@dataclass
class Critical:
    eps_b: float
    eps_o: float | None
    eps_c: float | None
    opening: object
    closing: object

    @property
    def snaps(self) -> bool:
        """Hysteretic: the stable path from below ends before the window's top."""
        return self.eps_o is not None and self.eps_c is not None and self.eps_c < self.eps_o


def critical_strains(graph: BifurcationGraph, sign: int = 1) -> Critical:
    """``eps_b``; the end of the stable path up from the pitchfork on side ``sign`` (``eps_o``)
    and the end of the stable path down from the top of the window on that side (``eps_c``).

    Without hysteresis (a smooth opening) the path up reaches the window's top
    and ``eps_o``, ``eps_c`` are None.
    """
    bps = [p for p in graph.points if p.kind == "branch_point" and abs(p.x_m) < 1e-9]
    bp = min(bps, key=lambda p: p.eps)
    up = follow_stable(graph, bp.id, +1, sign)
    if up.kind == "endpoint":
        return Critical(bp.eps, None, None, up, None)
    tops = [p for p in graph.points if p.kind == "endpoint" and p.stable and p.admissible
            and sign * p.x_m > 0 and p.eps >= up.eps]
    top = max(tops, key=lambda p: (round(p.eps, 9), sign * p.x_m))
    down = follow_stable(graph, top.id, -1, sign)
    return Critical(bp.eps, up.eps, down.eps, up, down)


# ----------------------------------------------------------------------------- fixed x_m
def solve_at_xm(problem, q0, eps0, x_target: float, output: str = "x_m", tol: float = 1e-13,
                max_iter: int = 30):
    """Solve ``F(q, eps) = 0`` with ``x_m(q) = x_target`` (the mid node's lateral coordinate ``u``).

    Newton on the bordered system ``[[H, F_p], [e^T, 0]]`` until the update is below ``tol``
    (the residual then is at round-off level); returns ``(q, eps)``.
    """
    names = problem.coord_names
    mids = [i for i, n in enumerate(names) if n.startswith("u_")]
    q, eps = np.array(q0, float), float(eps0)
    # x_m of an unslit beam is the mid node's u: find it by perturbation
    base = problem.outputs(q, eps)[output]
    k = None
    for i in mids:
        dq = np.zeros_like(q)
        dq[i] = 1e-3
        if abs(problem.outputs(q + dq, eps)[output] - base - 1e-3) < 1e-9:
            k = i
            break
    if k is None:
        raise ValueError("x_m is not a single coordinate of this problem")
    n = problem.n
    for _ in range(max_iter):
        F, h, fp = problem.linearization(q, eps)
        H = sps.csc_matrix((h, problem.hess_rows, problem.hess_colptr), shape=(n, n))
        e = sps.csc_matrix(([1.0], ([0], [k])), shape=(1, n))
        A = sps.bmat([[H, sps.csc_matrix(fp.reshape(-1, 1))], [e, None]], format="csc")
        r = np.append(F, q[k] - x_target)
        d = spla.spsolve(A, -r)
        q = q + d[:n]
        eps = eps + d[n]
        if np.max(np.abs(d)) < tol and np.max(np.abs(r)) < 1e-8:
            return q, eps
    raise RuntimeError(f"solve_at_xm did not converge (residual {np.max(np.abs(r)):.3g})")


def rate(ns, errors) -> float:
    """Observed convergence rate: minus the slope of log|error| against log N."""
    return -float(np.polyfit(np.log(np.asarray(ns, float)), np.log(np.abs(np.asarray(errors))), 1)[0])


def relative(a: float, b: float) -> float:
    return abs(a - b) / abs(b) if b else math.inf
