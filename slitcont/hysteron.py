"""Hysteron transition graphs: what a slow compression and decompression protocol does.

A :class:`TransitionGraph` has the *stable states* of a bifurcation graph as
nodes and the snapping (or smooth) transitions between them under increasing
(``"up"``) or decreasing (``"down"``) strain as directed edges.

Stable states
    A stable state is a connected, stable and admissible run of the segments
    of a :class:`~slitcont.graph.BifurcationGraph`. Runs of consecutive
    segments are joined through a node when the state continues there with the
    same buckling direction and the same set of open slits (for instance
    through a start point traced in both directions). A state has one mode:
    where the open-slit set changes without a jump (the smooth opening of the
    truss at ``kappa_theta = 3 kappa_alpha``) the two sides are two states,
    ``rb`` and ``rs``, joined by a *continuous* transition in each direction
    (``continuous=True``, no jump in ``x_m``). Its direction is the sign of
    the observable (``x_m``) where it is largest in magnitude: ``left``,
    ``right``, or ``none`` when it vanishes along the whole state.

Labels (see ``docs/transitions.md``)
    One slit: ``flat`` (direction none, slit closed), ``lb``/``rb`` (left or
    right buckled, slit closed), ``ls``/``rs`` (slit open, "snapped"),
    ``fs`` (direction none, slit open). Several slits: ``flat`` when nothing is
    buckled or open, otherwise ``<d>:<bits>`` with ``d`` one of ``l``, ``r``,
    ``f`` and one character per slit in the order of the problem's unilateral
    coordinates, ``1`` open and ``0`` closed (``r:10``: right, slit 0 open).
    No slits: ``flat``, ``l``, ``r``. Repeated labels get ``.2``, ``.3``...
    in the order of the states' lower strain.

Transitions
    From every end of a stable state that is not an edge of the strain window,
    the strain is moved just past the end (by ``delta``), the end state is
    perturbed along its unstable direction (the eigenvector of the smallest
    eigenvalue of the Hessian on the free coordinates, both signs, at folds,
    branch points and interior stability losses; the opening direction of the
    slit, with the free coordinates' linear response, where a closed slit's
    contact torque changes sign; none where an open slit closes) and relaxed
    by energy descent with ``theta >= 0`` (:func:`relax`: CasADi's IPOPT with
    the exact Hessian and the unilateral coordinates as bounds, then a Newton
    polish in the identified mode). The result is checked to be a stable
    admissible equilibrium and identified with the stable state it lies on
    (same open set, strain inside the state's range, and the same state after
    tracking it to a stored point of that state). When the two signs of the
    perturbation land in different states (a symmetric pitchfork) both are
    edges, marked ``protocol_choice=True``.

JSON: ``{"schema": "slitcont.transition-graph", "version": 1, ...}``; the JSON
Schema is ``slitcont/schemas/transition-graph.schema.json``.
"""

from __future__ import annotations

import logging
import math
from typing import Callable, Sequence

import numpy as np
import scipy.sparse as sps

from ._linalg import FactorizationError, factor, lowest_modes
from .explore import Exploration
from .graph import BifurcationGraph
from .relax import IPOPT_OPTIONS, RelaxResult, _free, _track, relax
from .settings import ContinuationSettings
from .states import END_KINDS, INSTABILITIES, StableState, _build_states, _StateData, state_label
from .transition_graph import (DRIVES, SCHEMA_NAME, SCHEMA_VERSION, SimulationResult, Transition,
                               TransitionGraph, TransitionGraphFormatError, load_schema, multistability)

__all__ = ["TransitionGraph", "StableState", "Transition", "SimulationResult", "RelaxResult",
           "TransitionGraphFormatError", "transition_graph", "relax", "state_label", "load_schema",
           "SCHEMA_NAME", "SCHEMA_VERSION", "DRIVES", "INSTABILITIES", "END_KINDS", "PerturbationError",
           "multistability"]

log = logging.getLogger("slitcont")


class PerturbationError(RuntimeError):
    """The direction to perturb an end state along could not be computed (a singular or
    non-factorisable Hessian, a mode search that did not converge)."""


def _perturbations(problem, q, eps, mode, kind, coordinate, amplitude, tol):
    """Starting points ``(sign, q0)`` for the relaxation at ``eps`` from end state ``q``.

    Sparse throughout: the opening direction's linear response is one solve with the free
    Hessian's factorisation, the unstable direction its lowest mode (shift-invert Lanczos).
    Raises :class:`PerturbationError` when either cannot be computed.
    """
    free = _free(problem, mode)
    uni = list(problem.unilateral)
    H = sps.csc_matrix(problem.hessian(q, eps))
    F = problem.residual(q, eps)
    scale = amplitude * max(1.0, float(np.max(np.abs(q))) if len(q) else 1.0)
    starts = []
    slit_kinds = ("slit_opening", "slit_closing", "admissibility_loss")
    closed_neg = [i for i in uni if i not in mode and F[i] < tol]
    if kind in slit_kinds:
        i = uni[coordinate] if coordinate is not None else None
        opening = [i] if (i is not None and i not in mode) else ([] if i is not None else closed_neg)
        if opening:
            v = np.zeros(problem.n)
            v[opening] = 1.0
            if len(free):
                Hff = H[free][:, free]
                try:
                    v[free] = -factor(Hff, symmetric=True).solve(H[free][:, opening] @ np.ones(len(opening)))
                except FactorizationError as err:
                    raise PerturbationError(f"the free Hessian at eps = {eps:.10g} cannot be factorised for "
                                            f"the opening direction ({err})") from None
            v /= np.max(np.abs(v))
            starts.append((1, q + scale * v))
        else:  # an open slit closes: start on the bound
            q0 = q.copy()
            q0[[j for j in uni if j in mode and q0[j] <= tol]] = 0.0
            starts.append((0, q0))
        return starts
    if len(free) == 0:
        return [(0, q.copy())]
    try:
        _, V = lowest_modes(H[free][:, free], k=1)
    except FactorizationError as err:
        raise PerturbationError(f"no unstable direction at eps = {eps:.10g}: {err}") from None
    v = np.zeros(problem.n)
    v[free] = V[:, 0]
    k = int(np.argmax(np.abs(v)))
    v = v / v[k]  # unit max-norm, largest component positive: a deterministic sign
    for sgn in (1, -1):
        q0 = q + sgn * scale * v
        q0[[j for j in uni if j not in mode]] = 0.0
        starts.append((sgn, q0))
    return starts


def _identify(problem, res: RelaxResult, eps, anchor, states: list[_StateData], uni, tol_eps, obs,
              pattern=tuple):
    """The state ``res`` lies on, or ``(None, reason)``."""
    raw = tuple(uni.index(i) for i in res.mode)
    open_slits = list(pattern(raw))
    cands = []
    for d in states:
        s = d.state
        if sorted(s.open_slits) != open_slits or not s.contains(eps, tol_eps):
            continue
        x_i = s.x_m_at(eps)
        xm_r = _observable(problem, res.q, eps, obs)
        dist = abs(x_i - xm_r) + float(np.sum(np.abs(s.theta_at(eps) - res.q[uni]))) if uni else \
            abs(x_i - xm_r)
        cands.append((dist, d))
    cands.sort(key=lambda c: c[0])
    if not cands:
        return None, float("nan"), f"no stable state with open slits {open_slits} contains eps = {eps:.10g}"
    for dist, d in cands:
        s = d.state
        e = np.asarray(s.curve_eps)
        reg = np.flatnonzero(d.regular)
        # Track to the state's nearest regular point, in that point's own strip mode (a landing
        # that the relaxation closed to tolerance still lies on a partly open state), and else to
        # the nearest point in the landing's own mode (a node in that mode when the state has no
        # regular point there). A state of nodes only (two special points within one step) is
        # tracked to its nodes, nearest first.
        if len(reg) == 0:
            tries = [int(j) for j in np.argsort(np.abs(e - eps), kind="stable")]
        else:
            tries = [int(reg[np.argmin(np.abs(e[reg] - eps))])]
        same = [j for j in reg if d.raw and d.raw[j] == raw]
        if not same:
            # the landing's mode may hold only nodes of the state (contact pairs that open within
            # a step of the state's end: the 2D beam's rb at density 8 before its snap); a node is
            # a located, converged point, compared like any other
            same = [j for j in range(len(e)) if d.raw and d.raw[j] == raw]
        if same:
            tries.append(int(same[int(np.argmin(np.abs(e[same] - eps)))]))
        for j in dict.fromkeys(tries):
            mode_j = tuple(uni[i] for i in d.raw[j]) if d.raw else tuple(res.mode)
            q0 = res.q.copy()
            for i in uni:
                if i not in mode_j:
                    q0[i] = 0.0
            qt = _track(problem, q0, eps, float(e[j]), mode_j, anchor)
            if qt is None:
                continue
            if d.q is not None:
                ref = d.q[j]
                gap = float(np.max(np.abs(qt - ref)))
                scale = 1.0 + float(np.max(np.abs(ref)))
            else:
                ref = np.concatenate([[s.curve_x_m[j]], d.theta[j]])
                got = np.concatenate([[_observable(problem, qt, e[j], obs)], qt[uni]])
                gap = float(np.max(np.abs(got - ref)))
                scale = 1.0 + float(np.max(np.abs(ref)))
            if gap <= 1e-6 * scale:
                return d, gap, ""
    return None, float("nan"), (f"the relaxed state at eps = {eps:.10g} (open {open_slits}) matches none "
                                f"of the {len(cands)} candidate state(s)")


def _continuations(d: _StateData, side: str, data: list[_StateData], tol_eps: float) -> list[_StateData]:
    """The states that continue ``d`` beyond its ``side`` end without a jump: their opposite end
    is at the same graph node, or at the same strain (within ``tol_eps``) with the same
    coordinates (to 1e-8 relative)."""
    end, other = d.state.ends[side], "lo" if side == "hi" else "hi"
    q_end = d.end_q[side]
    out = []
    for t in data:
        if t is d:
            continue
        e = t.state.ends[other]
        if end["node"] is not None and e["node"] == end["node"]:
            out.append(t)
            continue
        qt = t.end_q[other]
        if q_end is None or qt is None or abs(e["eps"] - end["eps"]) > tol_eps:
            continue
        scale = 1.0 + float(np.max(np.abs(q_end)))
        if float(np.max(np.abs(qt - q_end))) <= 1e-8 * scale:
            out.append(t)
    return out


def _observable(problem, q, eps, name: str) -> float:
    """The graph's observable (an output or a coordinate) at ``(q, eps)``."""
    if name in problem.output_names:
        return float(problem.output_vector(q, eps)[list(problem.output_names).index(name)])
    if name in problem.coord_names:
        return float(q[list(problem.coord_names).index(name)])
    raise ValueError(f"the observable {name!r} is neither an output ({', '.join(problem.output_names)}) nor a "
                     "coordinate of the problem")


def transition_graph(problem_or_scene, eps_range: Sequence[float] | None = None,
                     settings: ContinuationSettings | None = None, *,
                     graph: BifurcationGraph | None = None, exploration: Exploration | None = None,
                     u0=None, p0: float | None = None, scene: dict | None = None,
                     delta: float | None = None, perturbation: float = 1e-3,
                     label_fn: Callable[[str, list[int], int], str] | None = None,
                     direction_tol: float = 1e-8) -> TransitionGraph:
    """The hysteron transition graph of a problem (or scene) over a strain window.

    Parameters
    ----------
    problem_or_scene
        An :class:`~slitcont.problem.EnergyProblem`, or a scene (anything
        with ``build_model()`` and ``settings()``, e.g.
        :class:`slitcont.scene.Scene`): its problem, settings, window and
        ``to_dict()`` are used.
    eps_range
        ``(lo, hi)``, the strain window. Default: the scene's protocol, the
        exploration's settings, or ``settings.p_min/p_max``.
    settings
        Continuation settings for the exploration (``p_min``/``p_max`` are set
        to ``eps_range``). Default: ``ds = span/50``, ``ds_max = span/20``.
    graph, exploration
        A bifurcation graph and/or the exploration it came from. Neither: the
        problem is explored from ``(u0, p0)``; only the exploration: the graph
        is built from it. With an exploration the full coordinate vectors of
        every point are known (used to identify landings); from a graph alone
        the observable and the unilateral coordinates are.
    u0, p0
        Starting equilibrium of the exploration (default: zeros at ``lo``).
    scene
        The scene as a dict, stored in the JSON (default: the scene's, or the graph's).
    delta
        How far past an end the strain is moved before relaxing (default
        ``1e-6 * span``).
    perturbation
        Size of the perturbation along the unstable direction, relative to
        ``max(1, |q|)``.
    label_fn
        ``(direction, open_slits, n_slits) -> label``, replacing :func:`state_label`.
    direction_tol
        ``|x_m|`` below which a state has direction ``"none"``.

    Returns
    -------
    TransitionGraph
    """
    if hasattr(problem_or_scene, "build_model") and hasattr(problem_or_scene, "settings"):
        sc = problem_or_scene
        problem = sc.build_model().problem()
        if settings is None:
            settings = sc.settings()
        if eps_range is None:
            eps_range = (sc.protocol.eps_min, sc.protocol.eps_max)
        if scene is None:
            scene = sc.to_dict()
    else:
        problem = problem_or_scene
    if eps_range is None:
        src = exploration.settings if exploration is not None else settings
        if src is None or not (math.isfinite(src.p_min) and math.isfinite(src.p_max)):
            raise ValueError("eps_range is needed (no scene, and the settings' window is not finite)")
        eps_range = (src.p_min, src.p_max)
    lo, hi = (float(v) for v in eps_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"eps_range = {eps_range!r}: need finite lo < hi")
    span = hi - lo
    if exploration is None and graph is None:
        st = settings if settings is not None else ContinuationSettings(
            ds=span / 50, ds_min=min(1e-7, span / 1e4), ds_max=span / 20)
        st = st.replace(p_min=lo, p_max=hi)
        q0 = np.zeros(problem.n) if u0 is None else u0
        from .explore import explore  # the convenience path; the pipeline hands an exploration

        exploration = explore(problem, q0, lo if p0 is None else p0, st)
    if graph is None:
        graph = BifurcationGraph.from_exploration(exploration, scene=scene)
    if scene is None:
        scene = graph.scene
    delta = 1e-6 * span if delta is None else float(delta)
    uni = list(problem.unilateral)
    data = _build_states(graph, exploration, (lo, hi), direction_tol, label_fn)
    states = [d.state for d in data]
    failures = [f"exploration: {f}" for f in graph.failures]
    transitions: list[Transition] = []
    nodes = {p.id: p for p in graph.points}
    tol_eps = 1e-9 * span
    for d in data:
        s = d.state
        for side in ("lo", "hi"):
            end = s.ends[side]
            kind = end["kind"]
            if kind == "window":
                continue
            drive = "up" if side == "hi" else "down"
            if kind == "endpoint":
                failures.append(f"state {s.label} ends at eps = {end['eps']:.10g} where its branch stopped "
                                "(not an instability): no transition computed")
                continue
            if kind == "stability_unknown":
                failures.append(f"state {s.label}: beyond eps = {end['eps']:.10g} its stability is unknown "
                                "(not decided, see the bifurcation graph's stability reasons): the state may "
                                "extend further; no transition computed")
                continue
            q_end = d.end_q[side]
            if q_end is None:
                failures.append(f"state {s.label}: the coordinates at its {side} end are unknown (graph "
                                "without exploration): no transition computed")
                continue
            eps_end = float(end["eps"])
            joined = [] if kind == "branch_point" else _continuations(d, side, data, tol_eps)
            if joined:
                # the state continues smoothly into another one here (a slit opening or closing
                # without a jump): no instability, no relaxation, a continuous edge
                for t in joined:
                    transitions.append(Transition(
                        source=s.id, target=t.state.id, drive=drive, eps=eps_end, instability=kind,
                        protocol_choice=len(joined) > 1, continuous=True, x_m_before=float(end["x_m"]),
                        x_m_after=float(t.state.ends["lo" if side == "hi" else "hi"]["x_m"])))
                continue
            eps_r = eps_end + (delta if drive == "up" else -delta)
            mode = tuple(uni[i] for i in d.end_raw.get(side, tuple(s.open_slits)))
            coordinate = nodes[end["node"]].coordinate if end["node"] is not None else None
            outcomes: dict[int, tuple[int, RelaxResult, float]] = {}
            try:
                starts = _perturbations(problem, q_end, eps_r, mode, kind, coordinate, perturbation, 1e-12)
            except PerturbationError as err:
                failures.append(f"state {s.label}, {drive} at eps = {eps_end:.10g}: {err}")
                starts = []
            for sgn, q0 in starts:
                res = relax(problem, q0, eps_r)
                if not res.ok:
                    failures.append(f"state {s.label}, {drive} at eps = {eps_end:.10g} (sign {sgn}): "
                                    f"relaxation ended in a point that is not a stable admissible "
                                    f"equilibrium ({res.status}, residual {res.residual:.2e}, stability "
                                    f"{res.stability}: {res.stability_reason})")
                    continue
                hit, gap, why = _identify(problem, res, eps_r, eps_end, data, uni, tol_eps,
                                          graph.observable, pattern=graph.slit_pattern)
                if hit is None:
                    failures.append(f"state {s.label}, {drive} at eps = {eps_end:.10g} (sign {sgn}): {why}")
                    continue
                if hit.state.id == s.id:
                    failures.append(f"state {s.label}, {drive} at eps = {eps_end:.10g}: relaxed back "
                                    "into itself")
                    continue
                outcomes.setdefault(hit.state.id, (sgn, res, gap))
            choice = len(outcomes) > 1
            for tid, (sgn, res, gap) in sorted(outcomes.items()):
                tgt = states[tid]
                before = end["x_m"]
                after = tgt.x_m_at(eps_end)
                jump = abs(after - before) + float(np.sum(np.abs(tgt.theta_at(eps_end) -
                                                                  s.theta_at(eps_end))))
                scale = 1.0 + max(abs(before), abs(after))
                continuous = bool(tgt.contains(eps_end, tol_eps + 1e-12) and jump <= 1e-6 * scale)
                transitions.append(Transition(
                    source=s.id, target=tid, drive=drive, eps=eps_end, instability=kind,
                    protocol_choice=choice, continuous=continuous, x_m_before=float(before),
                    x_m_after=float(after),
                    relaxation={"eps": eps_r, "sign": sgn, "state": res.q.tolist(),
                                "residual": res.residual, "complementarity": res.complementarity,
                                "min_torque": res.min_torque, "min_opening": res.min_opening,
                                "stable": res.stable, "energy_drop": res.energy_drop,
                                "iterations": res.iterations, "status": res.status,
                                "match_distance": gap}))
    transitions.sort(key=lambda t: (t.eps, t.drive, t.source, t.target))
    for f in failures:
        log.warning("transition graph: %s", f)
    method = {"relaxation": "ipopt", "delta": delta, "perturbation": perturbation,
              "ipopt_tol": IPOPT_OPTIONS["ipopt.tol"], "direction_tol": direction_tol,
              "full_states": bool(exploration is not None)}
    return TransitionGraph(states=states, transitions=transitions, eps_range=[lo, hi],
                           param=graph.param, observable=graph.observable,
                           unilateral=list(graph.unilateral), scene=scene,
                           multistability=multistability(states, (lo, hi)), method=method,
                           failures=failures)
