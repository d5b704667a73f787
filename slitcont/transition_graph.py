"""The hysteron transition graph as a document: stable states, transitions, protocols, JSON.

A :class:`TransitionGraph` has the stable states (:class:`slitcont.states.StableState`)
as nodes and the snapping (or smooth) transitions between them under increasing
(``"up"``) or decreasing (``"down"``) strain as directed edges. It computes
nothing: :func:`slitcont.hysteron.transition_graph` (from a bifurcation graph) and
:func:`slitcont.quasistatic.protocol_analysis` (only what a slow protocol visits)
build it. :meth:`TransitionGraph.simulate` walks a quasi-static protocol through it.

JSON: ``{"schema": "slitcont.transition-graph", "version": 1, ...}``; the JSON
Schema is ``slitcont/schemas/transition-graph.schema.json``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ._jsonio import check_transitions, dump_json, read_json, transitions_nullable
from .states import StableState

__all__ = ["TransitionGraph", "Transition", "SimulationResult", "TransitionGraphFormatError", "multistability",
           "load_schema", "SCHEMA_NAME", "SCHEMA_VERSION", "DRIVES"]


SCHEMA_NAME = "slitcont.transition-graph"


SCHEMA_VERSION = 1


DRIVES = ("up", "down")


class TransitionGraphFormatError(ValueError):
    """A transition-graph JSON document is malformed, of another schema or of another version."""


@dataclass
class Transition:
    """A directed edge: under ``drive`` the state ``source`` becomes ``target`` at strain ``eps``.

    Attributes
    ----------
    source, target
        State ids (``"from"`` and ``"to"`` in JSON).
    drive
        ``"up"`` (increasing strain) or ``"down"``.
    eps
        The switching strain: the end of the source state's stable range.
    instability
        What ends the source state there (one of :data:`INSTABILITIES`).
    protocol_choice
        True when the outcome depends on the sign of the perturbation (a
        symmetric pitchfork): the protocol (or an imperfection) picks one of
        the edges leaving this end.
    continuous
        True when the target state starts where the source ends (no jump: a
        supercritical pitchfork, a smooth slit opening or closing).
    x_m_before, x_m_after
        The observable of source and target at ``eps``.
    relaxation
        How the landing was obtained and checked: ``eps`` (the strain of the
        relaxation, ``eps +- delta``), ``sign`` of the perturbation (0: none),
        ``state`` (the relaxed coordinates), ``residual`` (max ``|dE/dq|`` on
        the free coordinates), ``complementarity`` (max ``|theta lambda|``),
        ``min_torque`` (min multiplier of a closed slit, or None),
        ``min_opening`` (min opening of an open slit, or None), ``stable`` (cone
        condition), ``energy_drop``, ``iterations``, ``status`` (IPOPT's) and
        ``match_distance`` (to the stored state it was identified with).
    """

    source: int
    target: int
    drive: str
    eps: float
    instability: str
    protocol_choice: bool = False
    continuous: bool = False
    x_m_before: float = 0.0
    x_m_after: float = 0.0
    relaxation: dict[str, Any] = field(default_factory=dict)


@dataclass
class SimulationResult:
    """What a quasi-static protocol does (:meth:`TransitionGraph.simulate`).

    Attributes
    ----------
    turning_points
        The strains the protocol visits, in order.
    path
        The stays in one state: ``{"state", "label", "drive", "eps_start", "eps_end"}``.
    switches
        The transitions taken: ``{"eps", "from", "to", "from_label", "to_label",
        "drive", "instability", "continuous", "protocol_choice"}``.
    eps, x_m
        The curve a quasi-static experiment records (a jump is two points at one strain).
    state
        The state id of each curve point.
    complete
        False when the path stopped early (``message`` says why).
    """

    turning_points: list[float]
    path: list[dict[str, Any]]
    switches: list[dict[str, Any]]
    eps: np.ndarray
    x_m: np.ndarray
    state: np.ndarray
    complete: bool = True
    message: str = ""

    @property
    def labels(self) -> list[str]:
        """Labels of the states visited, in order (repeats collapsed)."""
        out: list[str] = []
        for p in self.path:
            if not out or out[-1] != p["label"]:
                out.append(p["label"])
        return out

    @property
    def switching_strains(self) -> list[float]:
        return [s["eps"] for s in self.switches]

    @property
    def hysteresis_area(self) -> float:
        """Signed area ``-closed integral of x_m d eps`` of the recorded curve (trapezoids).

        Zero for a reversible cycle; positive when the up branch lies above
        the down branch (slit-snapping loops of a right-buckled beam).
        """
        e, x = self.eps, self.x_m
        return float(-np.sum(0.5 * (x[1:] + x[:-1]) * np.diff(e)))


def _label_legend(labels: Sequence[str]) -> str:
    """One line explaining the state labels present (``docs/transitions.md``, *Labels*)."""
    base = [lab.split(".")[0] for lab in labels]
    if any(":" in b for b in base):
        return ("state: l/r/f = buckled left/right/not, then one character per slit: 0 closed, 1 open, "
                "p partly open throughout; .2, .3 = another state of that name")
    if any(b in ("lb", "rb", "ls", "rs", "lp", "rp", "fs", "fp") for b in base):
        return ("state: l/r/f = buckled left/right/not; b slit closed, s open, p partly open throughout; "
                ".2, .3 = another state of that name")
    return ""


@dataclass
class TransitionGraph:
    """Stable states and the transitions between them under quasi-static strain driving.

    Build with :func:`transition_graph`; load with :meth:`from_json`.

    Attributes
    ----------
    states, transitions
        Nodes (:class:`StableState`) and directed edges (:class:`Transition`).
    eps_range
        The strain window ``[lo, hi]``.
    param, observable
        Names of the driving parameter and of the observable (``x_m``).
    unilateral
        Names of the unilateral coordinates (``open_slits`` index this list).
    scene
        The scene (a dict) or None.
    multistability
        ``{"profile": [{"lo", "hi", "count", "states"}], "bistable", "tristable",
        "quadstable", "multistable"}``: the number of stable states on each
        strain interval, and the intervals with exactly 2, 3, 4 and at least 2.
    method
        How transitions were computed (``delta``, ``perturbation``, relaxation).
    failures
        Ends whose transition could not be computed or identified.
    """

    states: list[StableState]
    transitions: list[Transition]
    eps_range: list[float]
    param: str = "eps"
    observable: str = "x_m"
    unilateral: list[str] = field(default_factory=list)
    scene: dict | None = None
    multistability: dict[str, Any] = field(default_factory=dict)
    method: dict[str, Any] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    # ------------------------------------------------------------------ queries
    def state(self, key: int | str) -> StableState:
        """A state by id or label."""
        for s in self.states:
            if s.id == key or s.label == key:
                return s
        raise KeyError(f"no state {key!r}; states: {', '.join(s.label for s in self.states)}")

    def edges(self, source: int | str | None = None, target: int | str | None = None,
              drive: str | None = None) -> list[Transition]:
        """The transitions filtered by source, target (id or label) and drive."""
        src = self.state(source).id if source is not None else None
        dst = self.state(target).id if target is not None else None
        return [t for t in self.transitions if (src is None or t.source == src) and
                (dst is None or t.target == dst) and (drive is None or t.drive == drive)]

    def label(self, state_id: int) -> str:
        return self.state(state_id).label

    def stable_states_at(self, eps: float) -> list[StableState]:
        """The states stable at ``eps`` (closed ranges)."""
        return [s for s in self.states if s.contains(eps)]

    def count_at(self, eps: float) -> int:
        """Number of stable admissible states at ``eps`` (at an interval's end: both sides' states)."""
        return len(self.stable_states_at(eps))

    def intervals(self, count: int) -> list[list[float]]:
        """Strain intervals on which exactly ``count`` states are stable."""
        return [[p["lo"], p["hi"]] for p in self.multistability.get("profile", []) if p["count"] == count]

    def summary(self) -> str:
        """A table of states and transitions."""
        width = max([6] + [len(s.open_text()) for s in self.states])
        rows = [f"{'state':<8} {'dir':<6} {'open':<{width}} {'stable range':<30}"]
        for s in self.states:
            rows.append(f"{s.label:<8} {s.direction:<6} {s.open_text():<{width}} "
                        f"[{s.lo:.10f}, {s.hi:.10f}]  ends: {s.ends['lo']['kind']} / {s.ends['hi']['kind']}"
                        + ("  ARTEFACT (resolution)" if s.artefact else ""))
        if any(s.partly_open for s in self.states):
            rows.append("open: slit indices; k:a-b = slit k partly open, fraction a to b of its strips")
        legend = _label_legend([s.label for s in self.states])
        if legend:
            rows.append(legend)
        rows.append("")
        rows.append(f"{'from':<8} {'to':<8} {'drive':<5} {'eps':>14}  instability")
        for t in self.transitions:
            note = []
            if t.continuous:
                note.append("continuous")
            if t.protocol_choice:
                note.append("protocol choice")
            rows.append(f"{self.label(t.source):<8} {self.label(t.target):<8} {t.drive:<5} {t.eps:>14.10f}  "
                        f"{t.instability} {' '.join(note)}")
        rows.append("")
        names = {2: "bistable", 3: "tristable", 4: "quadstable"}
        by_count: dict[int, list[list[float]]] = {}
        for p in self.multistability.get("profile", []):
            if p["count"] >= 2:
                iv = by_count.setdefault(p["count"], [])
                if iv and iv[-1][1] == p["lo"]:
                    iv[-1][1] = p["hi"]
                else:
                    iv.append([p["lo"], p["hi"]])
        for n in sorted(by_count):
            rows.append(f"{names.get(n, f'{n}-stable')}: " +
                        ", ".join(f"({a:.10f}, {b:.10f})" for a, b in by_count[n]))
        for s in self.states:
            if s.artefact:
                rows.append(f"{s.label}: {s.artefact}; not counted above")
        return "\n".join(rows)

    # ------------------------------------------------------------------ protocols
    def simulate(self, protocol: str | Sequence[float] = "cycle", start: int | str | None = None,
                 prefer: Sequence[str] | Callable[[list[Transition]], Transition] = ("right", "none", "left"),
                 max_switches: int = 1000) -> SimulationResult:
        """Walk a quasi-static protocol through the graph.

        Parameters
        ----------
        protocol
            ``"up"`` (``lo -> hi`` of the window), ``"down"`` (``hi -> lo``,
            starting in the state the up sweep ends in unless ``start`` is
            given), ``"cycle"`` (``lo -> hi -> lo``) or a list of turning
            points ``[e0, e1, ...]`` (the first is the starting strain).
        start
            The starting state (id or label); default: the state stable at the
            starting strain with the smallest ``|x_m|`` there (the rest state).
        prefer
            At a protocol choice (several edges from one end): a callable that
            picks one of the edges, or a sequence of target labels and/or
            directions in order of preference (default: right, then none,
            then left, as if an imperfection pushed the beam to the right).
        max_switches
            Safety limit.

        Returns
        -------
        SimulationResult
        """
        lo, hi = self.eps_range
        if isinstance(protocol, str):
            if protocol == "up":
                points = [lo, hi]
            elif protocol == "down":
                points = [hi, lo]
                if start is None:
                    up = self.simulate("up", prefer=prefer, max_switches=max_switches)
                    start = int(up.state[-1])
            elif protocol == "cycle":
                points = [lo, hi, lo]
            else:
                raise ValueError(f"protocol = {protocol!r}; allowed 'up', 'down', 'cycle' or a list of "
                                 "turning points")
        else:
            try:
                points = [float(v) for v in protocol]
            except (TypeError, ValueError):
                raise ValueError(f"protocol = {protocol!r} is not a list of numbers") from None
            if len(points) < 2:
                raise ValueError("a protocol needs at least two turning points")
        tol = 1e-9 * max(1.0, hi - lo)
        for v in points:
            if not (lo - tol <= v <= hi + tol) or not math.isfinite(v):
                raise ValueError(f"turning point {v} lies outside the window [{lo}, {hi}]")
        if start is None:
            here = self.stable_states_at(points[0])
            if not here:
                raise ValueError(f"no stable state at the starting strain {points[0]}")
            cur = min(here, key=lambda s: (abs(s.x_m_at(points[0])), s.id))
        else:
            cur = self.state(start)
            if not cur.contains(points[0], tol):
                raise ValueError(f"state {cur.label} is not stable at the starting strain {points[0]} "
                                 f"(stable on [{cur.lo}, {cur.hi}])")
        E, X, S = [], [], []
        path, switches = [], []
        complete, message = True, ""

        def record(s: StableState, e0: float, e1: float):
            ce = np.asarray(s.curve_eps)
            inside = ce[(ce > min(e0, e1)) & (ce < max(e0, e1))]
            pts = np.concatenate([[e0], inside if e1 >= e0 else inside[::-1], [e1]])
            E.extend(pts.tolist())
            X.extend(np.interp(pts, ce, s.curve_x_m).tolist())
            S.extend([s.id] * len(pts))

        e = points[0]
        n_sw = 0
        for target in points[1:]:
            up = target >= e
            drive = "up" if up else "down"
            while True:
                end = min(cur.hi, target) if up else max(cur.lo, target)
                record(cur, e, end)
                path.append({"state": cur.id, "label": cur.label, "drive": drive, "eps_start": e,
                             "eps_end": end})
                e = end
                if (up and e >= target - tol) or (not up and e <= target + tol):
                    e = target
                    break
                out = [t for t in self.transitions if t.source == cur.id and t.drive == drive]
                if not out:
                    complete, message = False, (f"state {cur.label} ends at eps = {e:.10g} ({drive}) "
                                                f"with no transition")
                    break
                t = self._choose(out, prefer) if len(out) > 1 else out[0]
                nxt = self.state(t.target)
                switches.append({"eps": t.eps, "from": cur.id, "to": nxt.id, "from_label": cur.label,
                                 "to_label": nxt.label, "drive": drive, "instability": t.instability,
                                 "continuous": t.continuous, "protocol_choice": len(out) > 1})
                cur = nxt
                e = min(max(t.eps, cur.lo), cur.hi)
                n_sw += 1
                if n_sw > max_switches:
                    complete, message = False, f"more than {max_switches} transitions"
                    break
            if not complete:
                break
        return SimulationResult(turning_points=points, path=path, switches=switches, eps=np.array(E),
                                x_m=np.array(X), state=np.array(S, dtype=int), complete=complete,
                                message=message)

    def _choose(self, edges: list[Transition], prefer) -> Transition:
        if callable(prefer):
            return prefer(edges)
        order = list(prefer)

        def rank(t: Transition):
            s = self.state(t.target)
            for k, key in enumerate(order):
                if key == s.label or key == s.direction:
                    return (k, t.target)
            return (len(order), t.target)

        return min(edges, key=rank)

    # ------------------------------------------------------------------ export
    def to_networkx(self):
        """A networkx MultiDiGraph: nodes = state ids (state fields), edges = transitions."""
        import networkx as nx

        g = nx.MultiDiGraph()
        for s in self.states:
            g.add_node(s.id, label=s.label, direction=s.direction, open_slits=list(s.open_slits),
                       stable_range=list(s.stable_range), ends=s.ends)
        for k, t in enumerate(self.transitions):
            g.add_edge(t.source, t.target, key=k, drive=t.drive, eps=t.eps, instability=t.instability,
                       protocol_choice=t.protocol_choice, continuous=t.continuous,
                       x_m_before=t.x_m_before, x_m_after=t.x_m_after)
        return g

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA_NAME, "version": SCHEMA_VERSION, "scene": self.scene, "param": self.param,
            "observable": self.observable, "unilateral": list(self.unilateral),
            "eps_range": list(self.eps_range),
            "states": [{"id": s.id, "label": s.label, "direction": s.direction,
                        "open_slits": list(s.open_slits), "stable_range": list(s.stable_range),
                        "ends": s.ends,
                        "curve": {"eps": s.curve_eps, "x_m": s.curve_x_m, "theta": s.curve_theta},
                        "open_fraction": s.open_fraction, "artefact": s.artefact}
                       for s in self.states],
            "transitions": [{"from": t.source, "to": t.target, "drive": t.drive, "eps": t.eps,
                             "instability": t.instability, "protocol_choice": t.protocol_choice,
                             "continuous": t.continuous, "x_m_before": t.x_m_before,
                             "x_m_after": t.x_m_after, "relaxation": t.relaxation}
                            for t in self.transitions],
            "multistability": self.multistability, "method": self.method, "failures": list(self.failures),
        }

    def to_json(self, path: str | Path | None = None, indent: int | None = None) -> str:
        """JSON text (written to ``path`` when given); floats at full precision.

        Only what :meth:`from_json` reads back is written (checked as :meth:`from_dict` checks
        it): a non-finite number where the schema has no ``null``, or an inconsistent graph,
        raises :class:`TransitionGraphFormatError`.
        """
        text = dump_json(self.to_dict(), what="the transition graph", error=TransitionGraphFormatError,
                         check=TransitionGraph.from_dict, nullable=transitions_nullable, indent=indent)
        if path is not None:
            Path(path).write_text(text)
        return text

    @classmethod
    def from_dict(cls, data: Any, validate: bool = True) -> "TransitionGraph":
        """Build from a parsed ``transitions.json``; raises :class:`TransitionGraphFormatError`."""
        if not isinstance(data, dict):
            raise TransitionGraphFormatError("a transition graph is a JSON object, got "
                                             f"{type(data).__name__}")
        if data.get("schema") != SCHEMA_NAME:
            raise TransitionGraphFormatError(f"schema is {data.get('schema')!r}; expected {SCHEMA_NAME!r}")
        if data.get("version") != SCHEMA_VERSION:
            raise TransitionGraphFormatError(f"version is {data.get('version')!r}; this slitcont reads "
                                             f"version {SCHEMA_VERSION}")
        if validate:
            _validate(data)
        check_transitions(data, TransitionGraphFormatError)
        try:
            states = [StableState(id=s["id"], label=s["label"], direction=s["direction"],
                                  open_slits=list(s["open_slits"]), stable_range=list(s["stable_range"]),
                                  ends=s["ends"], curve_eps=list(s["curve"]["eps"]),
                                  curve_x_m=list(s["curve"]["x_m"]),
                                  curve_theta=[list(r) for r in s["curve"]["theta"]],
                                  open_fraction=[list(f) for f in s.get("open_fraction", [])],
                                  artefact=s.get("artefact", ""))
                      for s in data["states"]]
            transitions = [Transition(source=t["from"], target=t["to"], drive=t["drive"], eps=t["eps"],
                                      instability=t["instability"], protocol_choice=t["protocol_choice"],
                                      continuous=t["continuous"], x_m_before=t["x_m_before"],
                                      x_m_after=t["x_m_after"], relaxation=t["relaxation"])
                           for t in data["transitions"]]
        except (TypeError, KeyError) as err:
            raise TransitionGraphFormatError(f"malformed state or transition: missing or bad {err}") from None
        ids = [s.id for s in states]
        if len(set(ids)) != len(ids):
            raise TransitionGraphFormatError(f"state ids are not unique: {ids}")
        for s in states:
            if s.stable_range[0] > s.stable_range[1]:
                raise TransitionGraphFormatError(f"state {s.id} ({s.label}) has stable_range "
                                                 f"{s.stable_range} with lo > hi")
            if len(s.curve_eps) != len(s.curve_x_m) or len(s.curve_eps) != len(s.curve_theta):
                raise TransitionGraphFormatError(f"state {s.id} ({s.label}): curve arrays differ in length")
        for k, t in enumerate(transitions):
            if t.source not in ids or t.target not in ids:
                raise TransitionGraphFormatError(f"transition {k} goes from {t.source} to {t.target}, which "
                                                 f"are not all state ids ({ids})")
        return cls(states=states, transitions=transitions, eps_range=list(data["eps_range"]),
                   param=data["param"], observable=data["observable"],
                   unilateral=list(data["unilateral"]), scene=data.get("scene"),
                   multistability=data["multistability"], method=data["method"],
                   failures=list(data["failures"]))

    @classmethod
    def from_json(cls, text_or_path: str | Path) -> "TransitionGraph":
        """Load from JSON text (a string starting with ``{``) or a file path."""
        return cls.from_dict(read_json(text_or_path, TransitionGraphFormatError))


def load_schema() -> dict:
    """The JSON Schema of transitions.json."""
    text = resources.files("slitcont").joinpath("schemas/transition-graph.schema.json").read_text()
    return json.loads(text)


def _validate(data: dict) -> None:
    import jsonschema

    try:
        jsonschema.validate(data, load_schema())
    except jsonschema.ValidationError as err:
        where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        raise TransitionGraphFormatError(f"transition graph does not match its schema at {where}: "
                                         f"{err.message}") from None


def multistability(states: Sequence[StableState], eps_range: Sequence[float],
                   tol: float | None = None) -> dict[str, Any]:
    """The number of stable states on each strain interval.

    The strain window is cut at every end of a stable range (ends closer than
    ``tol`` are one cut); on each open interval between cuts the count is the
    number of states whose range covers it. States flagged as artefacts
    (``state.artefact``, discretisation slivers) are not counted. Adjacent intervals with the same
    set of states are merged.

    Returns
    -------
    dict
        ``profile``: ``[{"lo", "hi", "count", "states"}]`` covering the window;
        ``bistable``, ``tristable``, ``quadstable``: intervals with exactly 2,
        3, 4 states (adjacent ones merged); ``multistable``: with at least 2;
        ``max``: the largest count.
    """
    lo, hi = float(eps_range[0]), float(eps_range[1])
    if tol is None:
        tol = 1e-9 * max(hi - lo, 1e-300)
    states = [s for s in states if not s.artefact]  # discretisation slivers are not counted
    cuts = sorted({lo, hi} | {v for s in states for v in s.stable_range if lo < v < hi})
    merged: list[float] = []
    for c in cuts:
        if merged and c - merged[-1] <= tol:
            continue
        merged.append(c)
    if merged[-1] != hi:
        merged[-1] = hi
    profile: list[dict[str, Any]] = []
    for a, b in zip(merged[:-1], merged[1:]):
        ids = [s.id for s in states if s.lo <= a + tol and s.hi >= b - tol]
        if profile and profile[-1]["states"] == ids:
            profile[-1]["hi"] = b
        else:
            profile.append({"lo": a, "hi": b, "count": len(ids), "states": ids})

    def by_count(pred):
        out: list[list[float]] = []
        for p in profile:
            if pred(p["count"]):
                if out and out[-1][1] == p["lo"]:
                    out[-1][1] = p["hi"]
                else:
                    out.append([p["lo"], p["hi"]])
        return out

    return {"profile": profile, "bistable": by_count(lambda c: c == 2),
            "tristable": by_count(lambda c: c == 3), "quadstable": by_count(lambda c: c == 4),
            "multistable": by_count(lambda c: c >= 2), "max": max((p["count"] for p in profile), default=0)}
