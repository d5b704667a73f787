"""Trace every branch reachable from a starting point: branch switching and mode switching.

Starting from one equilibrium, :func:`explore` continues its branch, switches
at every admissible simple branch point, and at every admissible event of a
unilateral coordinate (a closed one whose multiplier reaches 0, an open one
that reaches 0) continues the neighbouring mode's branch through the event
point in both directions. Each mode's branch is also traced past the point
where it leaves the admissible set (marked inadmissible), as the paper's
Fig. 3 B-D draws it, unless ``settings.trace_inadmissible`` is off.

The engine knows only "coordinates with a sign constraint": nothing here is
specific to slits.
"""

from __future__ import annotations

import itertools
import logging
from collections import deque
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ._linalg import FactorizationError
from .branch import Branch, SpecialPoint
from .continuation import continuation
from .settings import ContinuationSettings
from .switching import BranchSwitchError, bifurcating_tangent, join_halves, mode_tangent

__all__ = ["explore", "Exploration", "SWITCH_KINDS"]

log = logging.getLogger("slitcont")

SWITCH_KINDS = ("branch_point", "slit_opening", "slit_closing")


@dataclass
class _Node:
    mode: tuple[int, ...]
    q: np.ndarray
    p: float
    tangents: list[np.ndarray] = field(default_factory=list)


@dataclass
class Exploration:
    """The branches found by :func:`explore`.

    Attributes
    ----------
    branches
        One :class:`~slitcont.branch.Branch` per traced half-branch, each in one mode.
    modes_searched
        The modes whose branches were continued.
    failures
        Messages of branch switches or continuations that failed (never dropped
        silently: the diagram may be incomplete where they happened).
    problem, settings
        What was explored, with which settings.
    """

    branches: list[Branch]
    modes_searched: list[tuple[int, ...]]
    failures: list[str]
    problem: object
    settings: ContinuationSettings


class _Registry:
    """Half-branches already traced, keyed by (mode, point, direction).

    Two points are one when every coordinate agrees to ``tol_q`` times its scale (the problem's
    ``coordinate_scale``) and the parameter to ``tol_p``; a direction is already covered when it
    makes an angle below ~11 degrees with a traced one, the angle measured on the scaled
    coordinates (so units do not decide it).
    """

    def __init__(self, tol_q: float, tol_p: float, scale: np.ndarray | None = None):
        self.nodes: list[_Node] = []
        self.tol_q, self.tol_p = tol_q, tol_p
        self.scale = scale

    def find(self, mode, q, p) -> _Node | None:
        tol = self.tol_q if self.scale is None else self.tol_q * self.scale
        for node in self.nodes:
            if node.mode == mode and abs(node.p - p) <= self.tol_p and np.all(np.abs(node.q - q) <= tol):
                return node
        return None

    def get(self, mode, q, p) -> _Node:
        node = self.find(mode, q, p)
        if node is None:
            node = _Node(mode, np.asarray(q, float).copy(), float(p))
            self.nodes.append(node)
        return node

    def _unit(self, t: np.ndarray) -> np.ndarray:
        u = np.asarray(t, float).copy()
        if self.scale is not None:
            u[:-1] = u[:-1] / self.scale
        return u / np.linalg.norm(u)

    def covered(self, node: _Node, t: np.ndarray) -> bool:
        u = self._unit(t)
        return any(float(u @ self._unit(s)) > 0.98 for s in node.tangents)

    @staticmethod
    def mark(node: _Node, t: np.ndarray) -> None:
        node.tangents.append(np.asarray(t, float).copy())


@dataclass
class _Task:
    q: np.ndarray
    p: float
    mode: tuple[int, ...]
    tangent: np.ndarray | None
    direction: int
    origin: str


def explore(problem, u0, p0, settings: ContinuationSettings | None = None, *, mode=None,
            algorithm=None, max_branches: int | None = None, both_directions: bool | None = None,
            known: Sequence[Branch] = ()) -> Exploration:
    """Continue from ``(u0, p0)`` and from every admissible branch point and mode event met.

    Parameters
    ----------
    problem
        The compiled problem.
    u0, p0
        A starting equilibrium (corrected by Newton at fixed ``p0``).
    settings
        Continuation settings; ``p_min``/``p_max`` bound the window.
    mode
        Open unilateral coordinates at the start (default: those with ``u0_i > 0``).
    max_branches
        Safety limit on the number of half-branches (default ``settings.max_branches``, 64);
        reaching it is reported in ``failures``.
    both_directions
        Trace the starting branch both ways (default: unless ``p0`` is on an
        edge of the window).
    known
        Branches traced before (e.g. by an earlier exploration): their special
        points and half-branches count as traced, so they are not followed again.
    """
    st = settings if settings is not None else ContinuationSettings()
    if max_branches is None:
        max_branches = st.max_branches
    elif not (isinstance(max_branches, int) and not isinstance(max_branches, bool) and max_branches >= 1):
        raise ValueError(f"max_branches = {max_branches!r} is invalid: allowed an integer >= 1")
    span = (st.p_max - st.p_min) if np.isfinite(st.p_max - st.p_min) else 1.0
    registry = _Registry(tol_q=1e-6, tol_p=1e-7 * max(1.0, span),
                         scale=np.asarray(problem.coordinate_scale, dtype=float))
    q0 = problem.check_state(u0, "u0")
    p0 = problem.check_param(p0, "p0")
    if mode is None:
        mode = tuple(i for i in problem.unilateral if q0[i] > 0)
    mode = tuple(sorted(mode))
    if both_directions is None:
        both_directions = st.p_min < p0 < st.p_max
    directions = (st.direction, -st.direction) if both_directions else (
        (1,) if p0 <= st.p_min else (-1,) if p0 >= st.p_max else (st.direction,))
    queue: deque[_Task] = deque(_Task(q0, p0, mode, None, d, "start") for d in directions)
    branches: list[Branch] = []
    failures: list[str] = []
    modes: list[tuple[int, ...]] = []

    def stop(sp_: SpecialPoint) -> bool:
        if sp_.kind not in SWITCH_KINDS:
            return False
        node = registry.find(current_mode[0], sp_.state, sp_.param)
        return node is not None and registry.covered(node, -sp_.tangent)

    for br in known:
        for sp_ in br.special_points:
            if sp_.kind in SWITCH_KINDS or sp_.info.get("end") == "start":
                node = registry.get(br.mode, sp_.state, sp_.param)
                if sp_.index > 0:
                    registry.mark(node, -sp_.tangent)
                if sp_.index < len(br) - 1:
                    registry.mark(node, sp_.tangent)
    current_mode = [mode]
    while queue:
        task = queue.popleft()
        if len(branches) >= max_branches:
            failures.append(f"max_branches = {max_branches} reached; {len(queue) + 1} half-branches "
                            "were not traced (raise it: the scene's numerics.max_branches, e.g. "
                            f"--set numerics.max_branches={4 * max_branches}; or follow only what a slow "
                            "loading visits: --analysis protocol)")
            break
        if task.tangent is not None:
            node = registry.get(task.mode, task.q, task.p)
            if registry.covered(node, task.tangent):
                continue
            registry.mark(node, task.tangent)
            edge = registry.tol_p
            if (task.p <= st.p_min + edge and task.tangent[-1] < 0) or \
                    (task.p >= st.p_max - edge and task.tangent[-1] > 0):
                continue  # this half-branch leaves the window at once
        current_mode[0] = task.mode
        if task.mode not in modes:
            modes.append(task.mode)
        run_settings = st.replace(direction=task.direction)
        br = continuation(problem, task.q, task.p, run_settings, algorithm, mode=task.mode,
                          tangent=task.tangent, throw=False, stop=stop,
                          start_kind=task.origin if task.tangent is not None else None)
        br.origin = task.origin  # type: ignore[attr-defined]
        if not br.success:
            failures.append(f"branch from {task.origin} at p = {task.p:.10g} in mode {task.mode}: "
                            f"{br.message}")
        if len(br) == 0:
            continue
        branches.append(br)
        for sp_ in br.special_points:
            if sp_.kind not in SWITCH_KINDS:
                continue
            node = registry.get(task.mode, sp_.state, sp_.param)
            registry.mark(node, -sp_.tangent)
            if sp_.index != len(br) - 1:
                registry.mark(node, sp_.tangent)
            if not sp_.admissible:
                continue
            _spawn(problem, task.mode, sp_, st, registry, queue, failures, _simultaneous(br, sp_))
    starts = [b for b in branches if getattr(b, "origin", "") == "start"]
    if len(starts) == 2:  # traced both ways from a regular point: one branch through it
        first, second = starts
        joined = join_halves(second, first, None)
        joined.origin = "start"  # type: ignore[attr-defined]
        branches = [joined] + [b for b in branches if b is not first and b is not second]
    return Exploration(branches=branches, modes_searched=modes, failures=failures, problem=problem,
                       settings=st)


#: Most other unilateral coordinates switched together with an event's own (2^k modes are tried).
MAX_SIMULTANEOUS = 4


def _simultaneous(br: Branch, sp_: SpecialPoint) -> tuple[int, ...]:
    """The other unilateral coordinates whose own event lies at the slit event ``sp_`` too.

    Coordinate j's event value (its opening if open, its multiplier if closed) is zero there
    against its values at the neighbouring points of the branch (below 1e-6 of them, the test a
    located zero passes): as when a symmetric beam loads two slits alike, so that they open at
    one strain and neither opens alone."""
    if sp_.kind not in ("slit_opening", "slit_closing") or len(br) < 2:
        return ()
    k = sp_.index
    near = [j for j in (k - 1, k + 1) if 0 <= j < len(br)]
    out = []
    problem = br.problem
    for c, j in enumerate(problem.unilateral):
        if j == sp_.coordinate:
            continue
        vals = br.state[:, j] if j in br.mode else br.multipliers[:, c]
        ref = max(abs(float(vals[m])) for m in near)
        if ref > 0 and abs(float(vals[k])) <= 1e-6 * ref:
            out.append(j)
    return tuple(out)


def _spawn(problem, mode, sp_: SpecialPoint, st, registry: _Registry, queue, failures,
           simultaneous: tuple[int, ...] = ()) -> None:
    """Queue the half-branches that leave special point ``sp_`` and are not yet traced.

    At a slit event whose point is also the event of the coordinates ``simultaneous``, the
    modes with every subset of those switched as well are tried (at most
    :data:`MAX_SIMULTANEOUS` of them; beyond, the event's own switch and all of them together, and
    a failure says that the other subsets were not tried)."""
    if sp_.status != "converged":
        failures.append(f"{sp_.kind} at p ~ {sp_.param:.10g} (mode {mode}) was not located (a guess): "
                        "the branches that leave it are not followed")
        return
    if sp_.kind == "branch_point":
        try:
            t = bifurcating_tangent(problem, mode, sp_, st.param_weight)
        except (BranchSwitchError, FactorizationError) as err:
            failures.append(f"branch switching at p = {sp_.param:.10g} (mode {mode}) failed: {err}")
            return
        targets = [(mode, t)]
        origin = "branch_point"
    else:
        i = sp_.coordinate
        base = set(mode) | {i} if sp_.kind == "slit_opening" else set(mode) - {i}
        if len(simultaneous) > MAX_SIMULTANEOUS:
            note = (f"{sp_.kind} at p = {sp_.param:.10g} (mode {mode}): {len(simultaneous) + 1} unilateral "
                    f"coordinates switch at once (more than {MAX_SIMULTANEOUS + 1}); only the event's own "
                    "switch and all of them together are followed")
            if note not in failures:
                failures.append(note)
            subsets = [(), tuple(simultaneous)]
        else:
            subsets = [extra for r in range(len(simultaneous) + 1)
                       for extra in itertools.combinations(simultaneous, r)]
        modes = [tuple(sorted(base.symmetric_difference(extra))) for extra in subsets]
        targets = []
        for new_mode in modes:
            try:
                targets.append((new_mode, mode_tangent(problem, new_mode, sp_.state, sp_.param,
                                                       st.param_weight)))
            except FactorizationError as err:
                failures.append(f"no tangent of mode {new_mode} at the {sp_.kind} p = {sp_.param:.10g}: {err}")
        origin = sp_.kind
    for new_mode, t in targets:
        q = sp_.state.copy()
        for i in problem.unilateral:  # the state as it is in the new mode
            if i not in new_mode:
                q[i] = 0.0
        node = registry.get(new_mode, q, sp_.param)
        for sgn in (1.0, -1.0):
            if not registry.covered(node, sgn * t):
                queue.append(_Task(q, sp_.param, new_mode, sgn * t,
                                   1 if sgn * t[-1] >= 0 else -1, origin))
