"""Slits as hysterons: one buckling branch of a transition graph as a hysteron t-graph.

A slit beam on one buckling branch behaves as a set of interacting *hysterons*
(bistable elements with a state 0 or 1 and switching fields): each slit is a
hysteron, closed (0) or open (1), the strain ``eps`` is the driving field. This
module gives that view of a :class:`slitcont.transition_graph.TransitionGraph`:

- :func:`hysteron_graph`: the branch as a :class:`HysteronGraph` -- states as 0/1
  tuples (one per slit, in the scene's order), transitions as the *sequence* of
  flipped slits, the switching fields each state's stable range fixes -- with
  :meth:`HysteronGraph.to_tgraph` and :meth:`HysteronGraph.tgraph_switching_fields`
  for the data model of the ``hysteron-tgraphs`` package (Teunisse & van Hecke
  2025), imported only when those are called;
- :func:`flip_order`: the order in which the slits flip during a snap, from the
  energy-descent path (below).

The branch
----------
A transition graph holds both buckling branches. The branch ``"right"`` is what
a slow compression and decompression does when the beam buckles to the right
(the walk :meth:`TransitionGraph.simulate` takes with that preference at the
pitchfork, cut into slit events by :func:`slitcont.regimes.describe`): its
states and transitions, including states of the other direction the walk
reaches by a snap. Buckling itself is no hysteron: the straight state and
the closed buckled state have the same slit pattern and are one hysteron state,
and a transition that changes no slit (the pitchfork, a strip of a slit snapping
on its own, a reversal) is internal to a hysteron state. States of the walk with
the same pattern are merged into one hysteron state (their labels are kept); the
hysteron model cannot tell them apart.

Switching fields
----------------
In the general hysteron model each state ``S`` has one switching field per
hysteron: ``U+_i(S)`` for a closed slit (it opens when the drive exceeds it),
``U-_i(S)`` for an open one. A state is stable for ``max U-(S) < eps < min U+(S)``;
the walk gives that range, so it fixes the field of the slit that flips first at
each end (the *critical* hysteron) to the strain of that end. The other slits'
fields are not observable along a quasi-static walk (they lie beyond the state's
existence) and are ``None``.

The order of the flips
----------------------
A snap that changes several slits is an avalanche: one slit becomes unstable,
and the change of curvature its flip produces destabilises the next. The order is
computed, not assumed: :func:`flip_order` follows the energy-descent path from the
state where the walk loses stability (the strain held just past the end) by
implicit gradient-flow steps (minimising movements: each step minimises
``E(q) + |q - q_k|^2 / (2 h)`` with the slit openings ``>= 0``), and records the
order in which the slit patterns change; a step in which two slits change is
repeated with a smaller ``h``. The path depends on the metric of the flow (here
the model's coordinates); :func:`flip_order` therefore repeats the flow with a
second metric (the diagonal of the Hessian) and reports the order as
``"ambiguous"`` where the two disagree. The state where the walk loses stability
is reached by marching the relaxation (:func:`slitcont.relax.relax`) along the
walk's states from the rest state, checked against the states' curves.

References
----------
Teunisse, M. H. & van Hecke, M. (2025), Transition graphs of interacting hysterons:
structure, design, organisation and statistics, R. Soc. Open Sci.; the package
``hysteron-tgraphs`` 2.0.0 (PyPI).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

__all__ = ["HysteronState", "HysteronTransition", "HysteronGraph", "hysteron_graph", "flip_order", "FlipOrder",
           "InteropError", "BRANCHES"]

log = logging.getLogger("slitcont")

#: The buckling branches a walk can take.
BRANCHES = ("right", "left")


class InteropError(ValueError):
    """The transition graph cannot be expressed as a hysteron t-graph (the message says why)."""


def _pattern_of(open_slits, n: int) -> tuple[int, ...]:
    on = set(open_slits)
    return tuple(1 if i in on else 0 for i in range(n))


# ----------------------------------------------------------------------------- the hysteron graph
@dataclass(frozen=True)
class HysteronState:
    """A hysteron state: a slit pattern on the branch.

    Attributes
    ----------
    state
        The pattern, one entry per slit: 0 closed, 1 open.
    labels
        The transition graph's states merged into it.
    stable_range
        ``(lo, hi)``: the union of their stable ranges as visited by the walk.
    switching_fields
        Per slit, ``U+`` (closed slit) or ``U-`` (open slit) where the walk fixes it (the
        critical slit at each end of the range), else None.
    """

    state: tuple[int, ...]
    labels: tuple[str, ...]
    stable_range: tuple[float, float]
    switching_fields: tuple[float | None, ...]


@dataclass(frozen=True)
class HysteronTransition:
    """A hysteron transition: from ``state``, under ``drive``, the slits ``flipped`` in order.

    Attributes
    ----------
    state
        The source pattern.
    flipped
        The slits in the order they flip (the first is the critical one).
    drive
        ``"up"`` (``direction = +1`` in hysteron-tgraphs: the critical slit opens) or ``"down"``.
    eps
        The switching strain.
    smooth
        A continuous transition (no jump).
    order
        How the order was found: ``"single"`` (one slit), ``"flow"`` (the descent path, two
        metrics agree), ``"ambiguous"`` (they disagree; the first metric's order is given),
        ``"unresolved"`` (not computed: no problem given, or the path failed; ascending
        slit index given).
    source, target
        Labels of the transition graph's states.
    direction
        Buckling direction of the target.
    """

    state: tuple[int, ...]
    flipped: tuple[int, ...]
    drive: str
    eps: float
    smooth: bool
    order: str
    source: str
    target: str
    direction: str

    @property
    def final_state(self) -> tuple[int, ...]:
        s = list(self.state)
        for i in self.flipped:
            s[i] = 1 - s[i]
        return tuple(s)


@dataclass
class HysteronGraph:
    """One buckling branch of a transition graph as a hysteron t-graph.

    Attributes
    ----------
    n
        Number of hysterons (slits).
    slits
        A name per slit (``"right z=0 s=0.75"``), in the scene's order.
    branch
        ``"right"`` or ``"left"``.
    eps_range
        The strain window of the walk.
    states
        Pattern -> :class:`HysteronState`.
    transitions
        The :class:`HysteronTransition` s, in the order of the walk.
    notes
        What was merged or could not be resolved (never dropped silently).
    """

    n: int
    slits: list[str]
    branch: str
    eps_range: tuple[float, float]
    states: dict[tuple[int, ...], HysteronState]
    transitions: list[HysteronTransition]
    notes: list[str] = field(default_factory=list)

    def transition(self, state: Sequence[int], drive: str) -> HysteronTransition | None:
        """The transition leaving ``state`` under ``drive``, or None."""
        state = tuple(int(s) for s in state)
        for t in self.transitions:
            if t.state == state and t.drive == drive:
                return t
        return None

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "HysteronGraph":
        """The inverse of :meth:`to_dict`."""
        states = {}
        for s in d["states"]:
            st = HysteronState(state=tuple(int(v) for v in s["state"]), labels=tuple(s["labels"]),
                               stable_range=(float(s["stable_range"][0]), float(s["stable_range"][1])),
                               switching_fields=tuple(None if f is None else float(f) for f in s["switching_fields"]))
            states[st.state] = st
        transitions = [HysteronTransition(state=tuple(int(v) for v in t["state"]),
                                          flipped=tuple(int(v) for v in t["flipped"]), drive=t["drive"],
                                          eps=float(t["eps"]), smooth=bool(t["smooth"]), order=t["order"],
                                          source=t["from"], target=t["to"], direction=t["buckling"])
                       for t in d["transitions"]]
        return cls(n=int(d["n"]), slits=list(d["slits"]), branch=d["branch"],
                   eps_range=(float(d["eps_range"][0]), float(d["eps_range"][1])), states=states,
                   transitions=transitions, notes=list(d["notes"]))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able document: hysterons, states with switching fields, transitions."""
        return {"n": self.n, "slits": list(self.slits), "branch": self.branch, "eps_range": list(self.eps_range),
                "states": [{"state": list(s.state), "labels": list(s.labels), "stable_range": list(s.stable_range),
                            "switching_fields": list(s.switching_fields)} for s in self.states.values()],
                "transitions": [{"state": list(t.state), "flipped": list(t.flipped), "drive": t.drive,
                                 "direction": 1 if t.drive == "up" else -1, "eps": t.eps, "smooth": t.smooth,
                                 "order": t.order, "from": t.source, "to": t.target,
                                 "buckling": t.direction} for t in self.transitions],
                "notes": list(self.notes)}

    # ------------------------------------------------------------------ hysteron-tgraphs
    def to_tgraph(self):
        """The transitions as a ``hysteron_tgraphs.model.Graph`` (imports the package).

        Each transition is added as ``Graph.add(state, flipped)``; the package derives its
        direction from the critical slit's state (``+1``: it opens).

        Raises
        ------
        ImportError
            If ``hysteron_tgraphs`` (Python >= 3.12) is not installed.
        """
        from hysteron_tgraphs.model import Graph

        g = Graph(self.n)
        for t in self.transitions:
            g.add(t.state, t.flipped)
        return g

    def tgraph_switching_fields(self, margin: float | None = None):
        """A ``hysteron_tgraphs.model.SwitchingFields`` that realises this graph (imports the package).

        The fields the walk fixes (:attr:`HysteronState.switching_fields`) are used as they
        are; every other field gets a placeholder consistent with the graph: a closed slit's
        ``U+`` just above the state's upper end (``hi + (i + 1) margin``), an open slit's ``U-``
        just below its lower end; for a state an avalanche passes through, the next slit to
        flip just beyond the avalanche's strain (so it is unstable there) and the others just
        inside it; a state the walk never visits is stable over the whole window. With these,
        the package's ``make_graph`` gives back this graph's transitions (tested). ``margin``
        defaults to ``1e-3`` times the window.
        """
        from hysteron_tgraphs.model import SwitchingFields

        return _realise(self, margin, SwitchingFields)


def _slit_names(graph, n: int) -> list[str]:
    model = (graph.scene or {}).get("model") or {}
    out = []
    for i in range(n):
        try:
            sl = model["slits"][i]
            out.append(f"{sl['side']} z={sl['z']:g} s={sl['s']:g}")
        except (KeyError, IndexError, TypeError):
            out.append(f"slit {i}")
    return out


def hysteron_graph(graph, branch: str = "right", *, problem=None, dt0: float | None = None) -> HysteronGraph:
    """One buckling branch of ``graph`` as a hysteron t-graph (module docstring).

    Parameters
    ----------
    graph
        A :class:`~slitcont.transition_graph.TransitionGraph` (full, or restricted to what a
        protocol visited), a :class:`~slitcont.quasistatic.ProtocolResult` or a pipeline result.
    branch
        ``"right"`` or ``"left"``.
    problem
        The compiled problem of the graph's beam. With it, the order of the flips of every
        snap that changes several slits is computed (:func:`flip_order`); without it such a
        transition's order is ``"unresolved"`` (ascending slit index).
    dt0
        First step of the descent path (default: :func:`flip_order`'s).

    Returns
    -------
    HysteronGraph
        The transitions are the walk's slit events (:func:`slitcont.regimes.describe`: a chain
        of jumps through strip slivers is one event, its strain where the walk leaves the old
        set of open slits).

    Raises
    ------
    InteropError
        If the walk is incomplete, or two transitions leave one hysteron state under the same
        drive (the hysteron model allows one).
    """
    from .regimes import _graph_of, describe

    if branch not in BRANCHES:
        raise ValueError(f"branch = {branch!r} is invalid: allowed {', '.join(map(repr, BRANCHES))}")
    graph = _graph_of(graph)
    regime = describe(graph, branch)
    if not regime.complete:
        raise InteropError(f"the {branch} walk is incomplete: {regime.message}")
    n = len(regime.sides)
    sim = graph.simulate("cycle", prefer=(branch, "none"))
    lo_w, hi_w = (float(v) for v in graph.eps_range)
    tol = 1e-9 * (hi_w - lo_w)
    # the walk's switch where each event changes the set of open slits (where its flips happen)
    where: list[int] = []
    k0 = 0
    for ev in regime.events:
        k = next((j for j in range(k0, len(sim.switches)) if sim.switches[j]["drive"] == ev.drive
                  and sim.switches[j]["eps"] >= (ev.eps - tol if ev.drive == "up" else -math.inf)
                  and sim.switches[j]["eps"] <= (ev.eps + tol if ev.drive == "down" else math.inf)
                  and tuple(graph.state(sim.switches[j]["to"]).open_slits) == tuple(ev.after)), None)
        if k is None:
            raise InteropError(f"the {ev.drive} event at eps = {ev.eps:.10g} is not on the walk")
        where.append(k)
        k0 = k
    groups: dict[tuple[int, ...], list] = {}
    for p in sim.path:
        s_ = graph.state(p["state"])
        members = groups.setdefault(_pattern_of(s_.open_slits, n), [])
        if s_ not in members:
            members.append(s_)
    notes = []
    for pat, members in groups.items():
        if len(members) > 1:
            notes.append(f"states {', '.join(m.label for m in members)} have the slit pattern "
                         f"{''.join(map(str, pat))} and are one hysteron state")
    orders: dict[int, FlipOrder] = {}
    multi = [(ev, k) for ev, k in zip(regime.events, where) if len(ev.opened) + len(ev.closed) > 1 and ev.snap]
    if multi and problem is not None:
        try:
            orders = _walk_orders(problem, graph, sim, [(k, _pattern_of(ev.after, n)) for ev, k in multi], n, dt0)
        except InteropError as err:
            notes.append(f"flip orders not computed: {err}")
    transitions = []
    seen: dict[tuple[tuple[int, ...], str], HysteronTransition] = {}
    for ev, k in zip(regime.events, where):
        flips = tuple(sorted(ev.opened + ev.closed))
        if not flips:
            continue    # a jump that kept the set of open slits: internal to a hysteron state
        if len(flips) == 1:
            order, how = flips, "single"
        elif not ev.snap:
            order, how = flips, "unresolved"
            notes.append(f"{ev.drive} at eps = {ev.eps:.10g}: a smooth transition flips slits {list(flips)} together")
        elif k in orders and orders[k].sequence:
            fo = orders[k]
            order, how = fo.sequence, fo.status
            if fo.status != "flow":
                notes.append(f"{ev.drive} at eps = {ev.eps:.10g}: {fo.message}")
        else:
            order, how = flips, "unresolved"
            why = orders[k].message if k in orders else "no problem given"
            notes.append(f"{ev.drive} at eps = {ev.eps:.10g}: order of slits {list(flips)} unresolved ({why})")
        sw = sim.switches[k]
        t = HysteronTransition(state=_pattern_of(ev.before, n), flipped=tuple(order), drive=ev.drive, eps=ev.eps,
                               smooth=not ev.snap, order=how, source=graph.label(sim.switches[k]["from"]),
                               target=graph.label(sw["to"]), direction=ev.direction_after)
        key = (t.state, t.drive)
        if key in seen:
            if seen[key].flipped == t.flipped and abs(seen[key].eps - t.eps) <= tol:
                continue
            raise InteropError(f"two {t.drive} transitions leave the hysteron state {''.join(map(str, t.state))}: "
                               f"at eps = {seen[key].eps:.10g} and {t.eps:.10g}; the hysteron model allows one")
        seen[key] = t
        transitions.append(t)
    states = {}
    for pat, members in groups.items():
        fields: list[float | None] = [None] * n
        for drive in ("up", "down"):
            t = seen.get((pat, drive))
            if t is not None:
                fields[t.flipped[0]] = t.eps
        states[pat] = HysteronState(state=pat, labels=tuple(m.label for m in members),
                                    stable_range=(min(m.lo for m in members), max(m.hi for m in members)),
                                    switching_fields=tuple(fields))
    return HysteronGraph(n=n, slits=_slit_names(graph, n), branch=branch, eps_range=(lo_w, hi_w), states=states,
                         transitions=transitions, notes=notes)


def _realise(hg: HysteronGraph, margin: float | None, factory):
    """Switching fields for hysteron-tgraphs: the known ones, placeholders consistent with the graph."""
    import itertools

    lo_w, hi_w = hg.eps_range
    d = (1e-3 * (hi_w - lo_w)) if margin is None else float(margin)
    sf = factory(hg.n)
    fixed: dict[tuple[int, ...], list[float]] = {}
    for pat in itertools.product([0, 1], repeat=hg.n):   # unvisited: stable over the whole window
        fixed[pat] = [hi_w + (i + 1) * d if s == 0 else lo_w - (i + 1) * d for i, s in enumerate(pat)]
    for pat, st in hg.states.items():
        lo, hi = st.stable_range
        row = [hi + (i + 1) * d if s == 0 else lo - (i + 1) * d for i, s in enumerate(pat)]
        for i, f in enumerate(st.switching_fields):
            if f is not None:
                row[i] = f
        fixed[pat] = row
    for t in hg.transitions:   # states an avalanche passes through
        s = list(t.state)
        for lam, k in enumerate(t.flipped):
            s[k] = 1 - s[k]
            if lam + 1 == len(t.flipped):
                break
            nxt = t.flipped[lam + 1]
            pat = tuple(s)
            if pat in hg.states:
                continue
            row = [t.eps + (i + 1) * d if v == 0 else t.eps - (i + 1) * d for i, v in enumerate(pat)]
            row[nxt] = t.eps - d if pat[nxt] == 0 else t.eps + d
            fixed[pat] = row
    for pat, row in fixed.items():
        sf[pat] = row
    return sf


# ----------------------------------------------------------------------------- the order of the flips
@dataclass(frozen=True)
class FlipOrder:
    """The order in which slits flip along a descent path (:func:`flip_order`).

    Attributes
    ----------
    sequence
        The slits in the order their pattern changes (a slit that flips twice appears twice).
    status
        ``"flow"`` (both metrics give it), ``"ambiguous"`` (they disagree; the first metric's
        sequence), ``"failed"`` (the path did not reach the expected pattern; ``sequence`` empty).
    final
        The pattern the path ends in.
    message
        What was found.
    """

    sequence: tuple[int, ...]
    status: str
    final: tuple[int, ...]
    message: str = ""


_FLOW_SOLVERS: dict = {}


def _flow_solver(problem):
    import casadi as ca

    from .relax import IPOPT_OPTIONS

    key = (problem.key, problem.n)
    s = _FLOW_SOLVERS.get(key)
    if s is None:
        fE = problem.functions["energy"]
        x = ca.MX.sym("q", problem.n)
        npar = len(problem.param_values)
        par = ca.MX.sym("pk", 1 + npar + 2 * problem.n + 1)
        eps, pv = par[0], par[1:1 + npar]
        q0 = par[1 + npar:1 + npar + problem.n]
        w = par[1 + npar + problem.n:1 + npar + 2 * problem.n]
        h = par[-1]
        f = fE(x, eps, pv) + ca.sum1(w * (x - q0) ** 2) / (2 * h)
        opts = dict(IPOPT_OPTIONS)
        opts["ipopt.max_iter"] = 500
        opts["expand"] = True   # scalar expressions: several times faster per evaluation than the MX graph
        s = ca.nlpsol("slitcont_flow", "ipopt", {"x": x, "p": par, "f": f}, opts)
        _FLOW_SOLVERS[key] = s
    return s


def _slit_pattern(q, groups: Sequence[Sequence[int]], tol: float) -> tuple[int, ...]:
    """A slit is open when every one of its strips is (the convention of the transition graph)."""
    return tuple(1 if all(q[i] > tol for i in g) else 0 for g in groups)


def _flow(problem, q, eps, groups, target, weights, dt0, max_steps, tol):
    s = _flow_solver(problem)
    uni = list(problem.unilateral)
    lbx = np.full(problem.n, -np.inf)
    lbx[uni] = 0.0
    pv = np.asarray(problem.param_values, dtype=float)
    q = np.array(q, dtype=float)
    pat = _slit_pattern(q, groups, tol)
    seq: list[int] = []
    h = dt0
    stall = 0
    for _ in range(max_steps):
        sol = s(x0=q, p=np.concatenate([[eps], pv, q, weights, [h]]), lbx=lbx, ubx=np.inf)
        qn = np.asarray(sol["x"], dtype=float).ravel()
        pn = _slit_pattern(qn, groups, tol)
        changed = [i for i in range(len(groups)) if pn[i] != pat[i]]
        if len(changed) > 1 and h > dt0 * 1e-6:
            h *= 0.25
            continue
        move = float(np.max(np.abs(qn - q)))
        q = qn
        if changed:
            seq.extend(sorted(changed))   # one change per step unless h reached its floor
            pat = pn
            stall = 0
        g = problem.residual(q, eps)
        free = [i for i in range(problem.n) if not (i in set(uni) and q[i] <= tol and g[i] >= 0)]
        if pat == target and float(np.max(np.abs(g[free]))) < 1e-8:
            return tuple(seq), pat, q
        stall = stall + 1 if move < 1e-12 else 0
        if stall > 20:
            break
        h *= 4.0 if not changed else 2.0
    return tuple(seq), pat, q


def flip_order(problem, q, eps: float, target: Sequence[int], groups: Sequence[Sequence[int]] | None = None,
               *, dt0: float = 1e-3, max_steps: int = 400, tol: float = 1e-10) -> FlipOrder:
    """The order in which the slits flip on the descent path from ``q`` at strain ``eps``.

    Parameters
    ----------
    problem
        The compiled problem (an energy).
    q
        Where the path starts: the state that has just lost stability (its strain moved just
        past the end of its stable range) -- not an equilibrium at ``eps``.
    eps
        The strain, held fixed.
    target
        The slit pattern the transition lands in (0/1 per slit); the path must end there.
    groups
        For each slit, its unilateral coordinates (problem indices); default from
        ``problem.unilateral_groups``.
    dt0
        First step of the flow (it grows by 4 after a step in which no slit flips and by 2
        after one that flips a slit, and is cut by 4 when a step flips more than one).
    max_steps, tol
        Step limit; a strip is open when its opening exceeds ``tol``.

    Returns
    -------
    FlipOrder

    Notes
    -----
    Implicit (backward Euler) steps of the gradient flow ``W dq/dt = -grad E`` restricted to
    ``q_strip >= 0``: ``q_{k+1} = argmin E(q) + (q - q_k)^T W (q - q_k) / (2 h)`` (IPOPT,
    exact Hessian). Twice: ``W = I`` and ``W = diag(H)`` (the Hessian's diagonal at ``q``,
    floored at 1e-8 of its largest entry); status ``"ambiguous"`` when the sequences differ.
    """
    uni = list(problem.unilateral)
    if groups is None:
        gid = list(problem.unilateral_groups)
        groups = [[uni[k] for k, g in enumerate(gid) if g == c] for c in range(max(gid) + 1)] if gid else []
    groups = [list(g) for g in groups]
    target = tuple(int(v) for v in target)
    if len(target) > len(groups):
        raise ValueError(f"target has {len(target)} slits; the problem has {len(groups)} slit groups")
    groups = groups[:len(target)]
    q = problem.check_state(q, "q").copy()
    q[uni] = np.maximum(q[uni], 0.0)
    H = problem.hessian(q, eps)
    diag = np.abs(np.asarray(H.diagonal() if hasattr(H, "diagonal") else np.diag(H), dtype=float)).ravel()
    diag = np.maximum(diag, 1e-8 * float(np.max(diag)))
    results = []
    for w in (np.ones(problem.n), diag / float(np.mean(diag))):
        results.append(_flow(problem, q, eps, groups, target, w, dt0, max_steps, tol))
    (s1, p1, _), (s2, p2, _) = results
    if p1 != target:
        return FlipOrder((), "failed", p1, f"the descent path ends in {''.join(map(str, p1))}, not "
                                           f"{''.join(map(str, target))}")
    if p2 != target or s1 != s2:
        return FlipOrder(s1, "ambiguous", p1, f"the coordinate metric gives {list(s1)}, the Hessian-diagonal "
                                              f"metric {list(s2) if p2 == target else 'another landing'}")
    return FlipOrder(s1, "flow", p1, f"both metrics give {list(s1)}")


def _march(problem, q, e0: float, e1: float, state=None, n_sub: int = 4, tol: float = 1e-10, strains=()):
    """Follow an equilibrium from ``(q, e0)`` to ``e1`` through ``strains`` (default: those stored
    on ``state``, a :class:`~slitcont.states.StableState`), each step cut in ``n_sub``.

    Newton's method in the current mode (closed strips exactly 0), with the mode corrected
    wherever a step violates complementarity (an open strip goes negative: it closes; a closed
    strip's multiplier goes negative: it opens); a step that fails is halved.
    """
    from .relax import newton_in_mode

    uni = list(problem.unilateral)
    g = problem.residual(q, e0)
    mode = {i for i in uni if q[i] > tol or (abs(q[i]) <= tol and g[i] < -1e-9)}
    stored = state.curve_eps if state is not None else strains
    pts = sorted((e for e in stored if min(e0, e1) < e < max(e0, e1)), reverse=bool(e1 < e0))
    label = state.label if state is not None else "the equilibrium"
    targets, last = [], e0
    for e in pts + [e1]:
        targets.extend(last + (e - last) * k / n_sub for k in range(1, n_sub + 1))
        last = e
    cur_q, cur_e, prev = np.array(q, float), e0, None
    i = tries = 0
    while i < len(targets):
        e = targets[i]
        guess = cur_q if prev is None or prev[1] == cur_e else cur_q + (cur_q - prev[0]) * (e - cur_e) / (cur_e - prev[1])
        ok, qn = False, guess
        m = set(mode)
        for _ in range(8):
            qn, ok = newton_in_mode(problem, guess, e, tuple(sorted(m)))
            if not ok:
                break
            gn = problem.residual(qn, e)
            close = {j for j in m if qn[j] < -tol}
            open_ = {j for j in uni if j not in m and gn[j] < -1e-9}
            if not close and not open_:
                break
            m = (m - close) | open_
            ok = False
        if not ok:
            tries += 1
            if tries > 30:
                raise InteropError(f"following {label} from eps = {cur_e:.10g} to {e:.10g} failed")
            targets.insert(i, 0.5 * (cur_e + e))
            continue
        prev, cur_q, cur_e, mode = (cur_q, cur_e), qn, e, m
        i += 1
    return cur_q

def _walk_orders(problem, graph, sim, wanted_list, n, dt0) -> dict[int, FlipOrder]:
    """The flip orders of the multi-slit snaps of a walk: march the relaxation along it."""
    from .relax import newton_in_mode, relax

    uni = list(problem.unilateral)
    gid = list(problem.unilateral_groups)
    groups = [[uni[k] for k, g in enumerate(gid) if g == c] for c in range(n)]
    obs = list(problem.output_names).index(graph.observable) if graph.observable in problem.output_names else None
    lo_w, hi_w = (float(v) for v in graph.eps_range)
    delta = 1e-6 * (hi_w - lo_w)
    wanted = dict(wanted_list)
    last = max(wanted)
    q, ok = newton_in_mode(problem, np.zeros(problem.n), lo_w, ())
    if not ok:
        raise InteropError(f"no rest state at eps = {lo_w:.10g}")
    e = lo_w
    out: dict[int, FlipOrder] = {}
    for k, sw in enumerate(sim.switches):
        if k > last:
            break
        a, b = graph.state(sw["from"]), graph.state(sw["to"])
        d = 1 if sw["drive"] == "up" else -1
        e_end = float(sw["eps"]) - d * delta
        q = _march(problem, q, e, e_end, a)
        if obs is not None:
            xm = float(problem.output_vector(q, e_end)[obs])
            ref = a.x_m_at(e_end)
            if abs(xm - ref) > 2e-3 * max(1.0, abs(ref)) + 1e-3:
                raise InteropError(f"the march left {a.label}: x_m = {xm:.6g} at eps = {e_end:.10g}, the state has "
                                   f"{ref:.6g}")
        e_past = float(sw["eps"]) + d * delta
        if k in wanted:
            out[k] = flip_order(problem, q, e_past, wanted[k], groups, dt0=dt0 or 1e-3)
        if sw["continuous"]:
            e = float(sw["eps"])
            if a.direction == "none" and b.direction != "none":
                # leave the straight state along the buckling mode, to the side of the target
                q, e = _leave_straight(problem, q, e, b, obs)
            continue
        rel = next((t.relaxation for t in graph.edges(a.id, b.id, sw["drive"])
                    if abs(t.eps - float(sw["eps"])) <= 1e-9 and t.relaxation.get("state")), None)
        if rel is None:
            r = relax(problem, q, e_past)
            if not r.ok:
                raise InteropError(f"no landing after {a.label} at eps = {sw['eps']:.10g}")
            q, e = r.q, e_past
        else:
            q, e = np.asarray(rel["state"], dtype=float), float(rel["eps"])
    return out


def _leave_straight(problem, q, eps_b: float, target, obs):
    """A point on the buckled state ``target`` just past the pitchfork at ``eps_b``."""
    from .relax import relax

    e = min(target.hi, eps_b + 1e-3 * max(abs(eps_b), 1e-3))
    H = problem.hessian(q, e)
    H = H.toarray() if hasattr(H, "toarray") else np.asarray(H)
    w, v = np.linalg.eigh(H)
    mode = v[:, 0]
    best = None
    for sgn in (1.0, -1.0):
        r = relax(problem, q + sgn * 1e-3 * mode / max(1e-300, float(np.max(np.abs(mode)))), e)
        if r.ok and obs is not None:
            xm = float(problem.output_vector(r.q, e)[obs])
            if (xm > 0) == (target.direction == "right"):
                best = r.q
                break
    if best is None:
        raise InteropError(f"could not leave the straight state towards {target.label} at eps = {e:.10g}")
    return best, e
