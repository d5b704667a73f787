"""Slit-snapping regimes: what the slits of a beam do on one buckled branch.

A slow compression from the rest state to ``eps_max`` and back visits a sequence
of stable states (:meth:`slitcont.transition_graph.TransitionGraph.simulate`).
Each state has a buckling direction and a set of open slits. :func:`describe`
reduces that walk to its *slit events*, :func:`classify` names the result with
the paper's labels.

Slit events
-----------
The walk is cut where its set of open slits changes. A *slit event* is the
stretch of the walk from the last state with the old set to the first state
with the new one: one transition, or a chain of transitions through states with
the old set (a fibre-law slit opens strip by strip, and a jump that opens only
some strips of a slit lands in a state whose set of *open slits* is unchanged,
a sliver such as ``r:pp``; the chain through it is one event). An event has

- ``drive``: ``"up"`` (increasing strain) or ``"down"``;
- ``eps``: the strain where the walk leaves the old set (the end of the stable
  range of the last state with it), ``eps_end``: where the new set is reached
  (equal to ``eps`` unless the chain passes a sliver);
- ``opened``, ``closed``: the slits that open, close;
- ``snap``: True when any transition of the chain is a jump (not continuous),
  ``jump``: the summed ``|x_m|`` change of its jumps; False/0 for a smooth
  (continuous) opening or closing.

Labels (the right-buckled branch; the paper's Fig. 4 and its text)
------------------------------------------------------------------
From the *up* events of the walk on the branch (the openings, in order):

- ``S`` followed by the number of distinct slits that open at some strain of
  the up walk; ``S0`` when none opens;
- then one group per up event that opens slits, groups joined by ``,``
  (*sequential*: a stable state with only the earlier slits open lies between
  them); within a group the sides of the slits opened together (``r`` before
  ``l``; *together* or *cooperative*: one jump opens them, no stable state in
  between); a ``*`` after a group that opens smoothly (no jump).

The paper's eight labels are then, for two slits:

============ ============================================================
``S0``       no slit opens
``S1r``      one right slit snaps open (the other slit stays closed)
``S2rr``     both right slits snap open in one event
``S2rl``     a right and a left slit snap open in one event (cooperative)
``S2r,l``    the right slit snaps open, later (higher strain) the left
``S1l*``     one left slit opens smoothly, nothing snaps
``S2l*,r``   the left slit opens smoothly, later the right slit snaps open
``S2ll``     both left slits snap open in one event
============ ============================================================

A walk of any other kind gets the label the same rules give (``S1r*``: a right
slit that opens smoothly; ``S3rll``; ...), with :attr:`Regime.in_paper`
False. The closings on the way down are in :attr:`Regime.events` and per slit in
:attr:`Regime.slits` (``eps_c``, smooth or snapping); the label does not use them
(the paper's labels name the openings: in its S2r,l the slits close in reverse
order, in its S2rl together).

For ``branch="left"`` the walk follows the left-buckled branch and the label is
that of the mirror image (each slit's side swapped), so that one label means
one behaviour whichever way the beam buckles: the paper's quadstable beam
(z_r = 0.05, z_l = -0.05) is ``S1r`` on both branches. The slits' own sides are
kept in :attr:`Regime.sides`.

References
----------
B. Durà Faulí, L. Kwakernaak, M. van Hecke, *Slit-snapping and multistability in
buckled beams with partial cuts*: the dual-slit section and the caption of Fig. 4.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Sequence

__all__ = ["classify", "describe", "Regime", "SlitEvent", "SlitRole", "PAPER_LABELS", "BRANCHES"]

#: The paper's eight dual-slit regimes of the right-buckled branch (its Fig. 4 B-D).
PAPER_LABELS = ("S0", "S1r", "S2rr", "S2rl", "S2r,l", "S1l*", "S2l*,r", "S2ll")
#: The branches :func:`classify` can follow.
BRANCHES = ("right", "left")

_MIRROR = {"right": "left", "left": "right"}
_LETTER = {"right": "r", "left": "l"}


@dataclass(frozen=True)
class SlitEvent:
    """A change of the set of open slits along the walk (module docstring).

    Attributes
    ----------
    drive
        ``"up"`` or ``"down"``.
    eps, eps_end
        Strain where the walk leaves the old set of open slits, and where it reaches the new one.
    opened, closed
        The slits (indices into the model's slits) that open and that close.
    snap
        True when the event contains a jump; False for a smooth (continuous) event.
    jump
        Sum of ``|x_m after - x_m before|`` over the event's jumps (0 when smooth).
    before, after
        The sets of open slits before and after.
    direction_before, direction_after
        Buckling direction (``"right"``, ``"left"``, ``"none"``) before and after.
    instability
        What ended the state the event starts from (``fold``, ``slit_opening``, ...).
    """

    drive: str
    eps: float
    eps_end: float
    opened: tuple[int, ...]
    closed: tuple[int, ...]
    snap: bool
    jump: float
    before: tuple[int, ...]
    after: tuple[int, ...]
    direction_before: str
    direction_after: str
    instability: str

    def to_dict(self) -> dict[str, Any]:
        return {"drive": self.drive, "eps": self.eps, "eps_end": self.eps_end, "opened": list(self.opened),
                "closed": list(self.closed), "snap": self.snap, "jump": self.jump, "before": list(self.before),
                "after": list(self.after), "direction_before": self.direction_before,
                "direction_after": self.direction_after, "instability": self.instability}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "SlitEvent":
        return cls(drive=d["drive"], eps=float(d["eps"]), eps_end=float(d["eps_end"]),
                   opened=tuple(d["opened"]), closed=tuple(d["closed"]), snap=bool(d["snap"]),
                   jump=float(d["jump"]), before=tuple(d["before"]), after=tuple(d["after"]),
                   direction_before=d["direction_before"], direction_after=d["direction_after"],
                   instability=d["instability"])


@dataclass(frozen=True)
class SlitRole:
    """What one slit does on the branch.

    Attributes
    ----------
    slit
        Its index.
    side
        ``"right"`` or ``"left"`` (the physical side, not mirrored).
    opens
        Whether it opens on the way up.
    eps_o
        The strain of its first opening on the way up: where the walk leaves the last state in
        which it is not open (the event's ``eps``; None if it never opens).
    opening
        ``"snap"`` or ``"smooth"`` (None if it never opens).
    order
        Index of the up event that first opens it among the opening events (0 first; None).
    eps_c
        The strain of its last closing on the way down: where it is shut (the event's
        ``eps_end``: a slit that closes through a state with some of its strips still open is
        shut by the jump that follows); None when it never closes (still open at ``eps_min``)
        or never opened.
    closing
        ``"snap"`` or ``"smooth"`` (None).
    open_at_end
        Whether it is still open at the end of the walk (``eps_min``).
    """

    slit: int
    side: str
    opens: bool
    eps_o: float | None
    opening: str | None
    order: int | None
    eps_c: float | None
    closing: str | None
    open_at_end: bool

    def to_dict(self) -> dict[str, Any]:
        return {"slit": self.slit, "side": self.side, "opens": self.opens, "eps_o": self.eps_o,
                "opening": self.opening, "order": self.order, "eps_c": self.eps_c, "closing": self.closing,
                "open_at_end": self.open_at_end}


@dataclass(frozen=True)
class Regime:
    """The slit-snapping regime of one buckled branch (:func:`classify`).

    Attributes
    ----------
    label
        The label (module docstring); None when the walk is incomplete.
    in_paper
        Whether ``label`` is one of :data:`PAPER_LABELS`.
    branch
        The branch followed (``"right"`` or ``"left"``).
    sides
        Each slit's physical side.
    events
        The slit events in walk order (up, then down).
    slits
        One :class:`SlitRole` per slit.
    eps_b
        The strain at which the walk leaves the straight state (None if it never does).
    directions
        The buckling directions the walk passes through, in order (repeats collapsed).
    complete
        False when the walk stopped early (``message`` says why); the label is then None.
    message
        Why the walk is incomplete ("" otherwise).
    """

    label: str | None
    in_paper: bool
    branch: str
    sides: tuple[str, ...]
    events: tuple[SlitEvent, ...]
    slits: tuple[SlitRole, ...]
    eps_b: float | None
    directions: tuple[str, ...]
    complete: bool = True
    message: str = ""

    def __str__(self) -> str:
        return self.label if self.label is not None else "incomplete"

    @property
    def up(self) -> tuple[SlitEvent, ...]:
        """The events on the way up."""
        return tuple(e for e in self.events if e.drive == "up")

    @property
    def down(self) -> tuple[SlitEvent, ...]:
        """The events on the way down."""
        return tuple(e for e in self.events if e.drive == "down")

    @property
    def snaps(self) -> bool:
        """Whether any slit event snaps."""
        return any(e.snap for e in self.events)

    @property
    def eps_o(self) -> float | None:
        """The first strain at which a slit snaps open on the way up (None without such a snap)."""
        ups = [e.eps for e in self.up if e.snap and e.opened]
        return min(ups) if ups else None

    @property
    def eps_c(self) -> float | None:
        """The lowest strain at which a slit snaps shut on the way down (the outermost loop's
        closing, the events' ``eps_end``; None without such a snap)."""
        downs = [e.eps_end for e in self.down if e.snap and e.closed]
        return min(downs) if downs else None

    @property
    def hysteresis(self) -> float | None:
        """Width ``eps_o - eps_c`` of the outermost hysteresis loop (None without a snap each way)."""
        o, c = self.eps_o, self.eps_c
        return None if o is None or c is None else o - c

    @property
    def closing_reverses_opening(self) -> bool | None:
        """Whether the slits close in the reverse order of their opening (None unless several
        slits open in separate events and all of them close)."""
        roles = [r for r in self.slits if r.opens]
        if len({r.order for r in roles}) < 2 or any(r.eps_c is None for r in roles):
            return None
        by_open = sorted(roles, key=lambda r: (r.order, r.slit))
        return all(a.eps_c <= b.eps_c for a, b in zip(by_open, by_open[1:])) and \
            any(a.eps_c < b.eps_c for a, b in zip(by_open, by_open[1:]))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-able)."""
        return {"label": self.label, "in_paper": self.in_paper, "branch": self.branch, "sides": list(self.sides),
                "events": [e.to_dict() for e in self.events], "slits": [r.to_dict() for r in self.slits],
                "eps_b": self.eps_b, "directions": list(self.directions), "complete": self.complete,
                "message": self.message}


# ----------------------------------------------------------------------------- the walk
def _graph_of(transitions):
    """The TransitionGraph of a TransitionGraph, a ProtocolResult or a pipeline Result."""
    from .transition_graph import TransitionGraph

    if isinstance(transitions, TransitionGraph):
        return transitions
    for attr in ("graph", "transitions"):
        g = getattr(transitions, attr, None)
        if isinstance(g, TransitionGraph):
            return g
    raise ValueError(f"transitions = {type(transitions).__name__} is not a transition graph: allowed a "
                     "TransitionGraph, a ProtocolResult or a pipeline Result")


def _sides_of(graph, n_slits: int, sides: Sequence[str] | None) -> tuple[str, ...]:
    if sides is not None:
        sides = tuple(sides)
        if len(sides) != n_slits or any(s not in _MIRROR for s in sides):
            raise ValueError(f"sides = {sides!r} is invalid: allowed one of 'right'/'left' per slit "
                             f"({n_slits} slits)")
        return sides
    scene = graph.scene or {}
    model = scene.get("model", {}) if isinstance(scene, dict) else {}
    slits = model.get("slits") if isinstance(model, dict) else None
    if isinstance(slits, list) and len(slits) == n_slits and all(isinstance(s, dict) and s.get("side") in _MIRROR
                                                                  for s in slits):
        return tuple(s["side"] for s in slits)
    if n_slits == 0:
        return ()
    raise ValueError("the slits' sides are unknown: the graph carries no scene with model.slits; give "
                     "sides=('right', 'left', ...)")


def _n_slits(graph) -> int:
    scene = graph.scene or {}
    model = scene.get("model", {}) if isinstance(scene, dict) else {}
    slits = model.get("slits") if isinstance(model, dict) else None
    if isinstance(slits, list):
        return len(slits)
    top = max((max(s.open_slits) for s in graph.states if s.open_slits), default=-1)
    return top + 1


def describe(transitions, branch: Literal["right", "left"] = "right", *, sides: Sequence[str] | None = None,
             n_slits: int | None = None) -> Regime:
    """The slit events of a slow compression and decompression on one buckled branch.

    Parameters
    ----------
    transitions
        A :class:`~slitcont.transition_graph.TransitionGraph` (full or restricted to what a
        protocol visited), a :class:`~slitcont.quasistatic.ProtocolResult` or a pipeline
        ``Result``.
    branch
        The buckling branch taken at the symmetric pitchfork (``"right"``: ``x_m > 0``).
    sides
        Each slit's side; default from the graph's scene (``model.slits``).
    n_slits
        Number of slits; default from the scene (else the highest open slit index + 1).

    Returns
    -------
    Regime
        With ``label`` (:func:`classify` returns the same object).

    Raises
    ------
    ValueError
        For a ``branch`` other than ``"right"``/``"left"``, or unknown sides.
    """
    if branch not in BRANCHES:
        raise ValueError(f"branch = {branch!r} is invalid: allowed {', '.join(map(repr, BRANCHES))}")
    graph = _graph_of(transitions)
    n = _n_slits(graph) if n_slits is None else int(n_slits)
    sides = _sides_of(graph, n, sides)
    sim = graph.simulate("cycle", prefer=(branch, "none"))
    states = {s.id: s for s in graph.states}
    first = states[sim.path[0]["state"]] if sim.path else None
    events: list[SlitEvent] = []
    eps_b = None
    directions: list[str] = [first.direction] if first is not None else []
    chain: list[dict] = []     # transitions since the walk left the current set of open slits
    cur_set = tuple(first.open_slits) if first is not None else ()
    strips = _strips_of(graph, n)

    def partly_open(state, eps: float, slits) -> bool:
        """Whether some strip of ``slits`` is open in ``state`` at ``eps`` (False without strip data)."""
        idx = [j for k in slits for j in strips.get(k, ())]
        if not idx or not state.curve_theta:
            return False
        th = state.theta_at(eps)
        return bool(any(th[j] > 0.0 for j in idx if j < len(th)))

    def jump_of(c: dict) -> float:
        return abs(states[c["to"]].x_m_at(c["eps"]) - states[c["from"]].x_m_at(c["eps"]))

    switches = sim.switches
    i = 0
    while i < len(switches):
        sw = switches[i]
        a, b = states[sw["from"]], states[sw["to"]]
        if eps_b is None and a.direction == "none" and not a.open_slits and b.direction != "none" \
                and sw["drive"] == "up":
            eps_b = float(sw["eps"])
        if not directions or directions[-1] != b.direction:
            directions.append(b.direction)
        if chain and chain[0]["drive"] != sw["drive"]:
            # the protocol turned after a jump that kept the set of open slits: a snap of its own
            events.append(_event(chain, cur_set, cur_set, states, jump_of))
            chain = []
        chain.append(sw)
        new_set = tuple(b.open_slits)
        i += 1
        if new_set == cur_set:
            if all(c["continuous"] for c in chain):
                chain = []  # a smooth change within one set (a branch point): no slit event
            continue        # else a jump into a sliver of the same set: the event goes on
        closed = sorted(set(cur_set) - set(new_set))
        # a slit that closes through a state where some of its strips are still open is shut by the
        # jumps that follow (in the same direction, with the same set of open slits)
        while closed and i < len(switches) and switches[i]["drive"] == sw["drive"] and \
                tuple(states[switches[i]["to"]].open_slits) == new_set and not switches[i]["continuous"] and \
                partly_open(states[switches[i]["from"]], switches[i]["eps"], closed):
            chain.append(switches[i])
            if directions[-1] != states[switches[i]["to"]].direction:
                directions.append(states[switches[i]["to"]].direction)
            i += 1
        events.append(_event(chain, cur_set, new_set, states, jump_of))
        chain = []
        cur_set = new_set
    if chain and not all(c["continuous"] for c in chain):
        events.append(_event(chain, cur_set, cur_set, states, jump_of))
    end_set = set(cur_set)
    roles = _roles(events, sides, n, end_set)
    complete, message = sim.complete, sim.message
    other = _MIRROR[branch]
    if complete and other in directions and branch not in directions:
        # the graph holds only the other branch (a protocol of one branch, or an imperfection)
        complete, message = False, (f"the walk buckles {other}: the graph has no {branch}-buckled branch "
                                    f"reached from the straight state")
    label = _label(events, sides, branch) if complete else None
    return Regime(label=label, in_paper=label in PAPER_LABELS, branch=branch, sides=sides, events=tuple(events),
                  slits=roles, eps_b=eps_b, directions=tuple(directions), complete=complete, message=message)


def classify(transitions, branch: Literal["right", "left"] = "right", **kw) -> Regime:
    """The regime of a beam's buckled branch: the paper's label and the description behind it.

    ``str(classify(g))`` is the label (``"S2rl"``); the returned :class:`Regime` also holds the
    slit events and each slit's role. Same arguments as :func:`describe`; the labels are
    defined in the module docstring.

    Examples
    --------
    >>> regime = classify(protocol_result)            # doctest: +SKIP
    >>> regime.label, regime.slits[1].eps_o          # doctest: +SKIP
    ('S2rl', 0.0533...)
    """
    return describe(transitions, branch, **kw)


def _event(chain: list[dict], before, after, states, jump_of) -> SlitEvent:
    jumps = [jump_of(c) for c in chain if not c["continuous"]]
    return SlitEvent(drive=chain[0]["drive"], eps=float(chain[0]["eps"]), eps_end=float(chain[-1]["eps"]),
                     opened=tuple(sorted(set(after) - set(before))), closed=tuple(sorted(set(before) - set(after))),
                     snap=bool(jumps), jump=float(sum(jumps)), before=tuple(before), after=tuple(after),
                     direction_before=states[chain[0]["from"]].direction,
                     direction_after=states[chain[-1]["to"]].direction, instability=str(chain[0]["instability"]))


def _strips_of(graph, n: int) -> dict[int, list[int]]:
    """Slit -> indices of its strips among the graph's unilateral coordinates (names ``g_<slit>_<strip>``)."""
    out: dict[int, list[int]] = {}
    for j, name in enumerate(graph.unilateral or ()):
        parts = str(name).split("_")
        if len(parts) == 3 and parts[0] == "g" and parts[1].isdigit() and int(parts[1]) < n:
            out.setdefault(int(parts[1]), []).append(j)
    return out


def _roles(events: Sequence[SlitEvent], sides, n: int, end_set: set) -> tuple[SlitRole, ...]:
    opening_events = [e for e in events if e.drive == "up" and e.opened]
    roles = []
    for k in range(n):
        ups = [(j, e) for j, e in enumerate(opening_events) if k in e.opened]
        downs = [e for e in events if e.drive == "down" and k in e.closed]
        first = ups[0] if ups else None
        last = downs[-1] if downs else None
        roles.append(SlitRole(
            slit=k, side=sides[k] if k < len(sides) else "right", opens=first is not None,
            eps_o=first[1].eps if first else None, opening=("snap" if first[1].snap else "smooth") if first else None,
            order=first[0] if first else None, eps_c=last.eps_end if last else None,
            closing=("snap" if last.snap else "smooth") if last else None, open_at_end=k in end_set))
    return tuple(roles)


def _label(events: Sequence[SlitEvent], sides, branch: str) -> str:
    letters = {k: _LETTER[_MIRROR[s] if branch == "left" else s] for k, s in enumerate(sides)}
    seen: set[int] = set()
    groups = []
    for e in events:
        if e.drive != "up":
            continue
        new = [k for k in e.opened if k not in seen]
        if not new:
            continue
        seen.update(new)
        text = "".join(sorted((letters[k] for k in new), key=lambda c: (c != "r", c)))
        groups.append(text + ("" if e.snap else "*"))
    return f"S{len(seen)}" + ",".join(groups)
