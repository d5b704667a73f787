"""The protocol analysis: only what a slow compression and decompression visits.

Most questions about a beam are: what does a slow compression and
decompression do? :func:`protocol_analysis` answers exactly that, without the
full landscape:

1. start at the rest state at ``eps_min`` and follow the stable state up by
   continuation (the engine, with its events);
2. at its end decide what the beam does there:

   - a *fold* (or a branch point or a slit event after which no stable
     admissible state continues nearby): the beam snaps. The strain is moved
     just past the end and the energy is minimised with the unilateral
     coordinates ``>= 0`` (:func:`slitcont.relax.relax`); the landing is
     identified and followed on;
   - a *branch point*: the stable continuations through it (the bifurcating
     branch's two halves and the continued branch, each oriented along the
     drive) are tried; one stable: the beam follows it without a jump; two (a
     symmetric pitchfork): the scene's choice ``branches = "right" | "left"``
     picks by the sign of ``x_m``, ``"both"`` walks both; none: the beam snaps
     (relaxation along the null vector, towards the chosen side);
   - a *slit event* (a closed coordinate's multiplier reaches zero, or an open
     coordinate closes): if the neighbouring mode continues along the drive,
     admissible and stable, the slit opens or closes smoothly (a continuous
     transition, no relaxation); otherwise the beam snaps. Where several
     coordinates cross their zero at that strain (a strip and its mirror image in
     a beam mirrored top-down) the relaxation just past it may come back in the
     mode it left, inadmissible there by less than its tolerance: then every
     coordinate violating its constraint there switches with the event's own,
     smoothly if that mode continues stable, else by relaxing from it;

3. at ``eps_max`` reverse and go down to ``eps_min`` the same way.

The result is a :class:`ProtocolResult`: the states visited (as a
:class:`slitcont.transition_graph.TransitionGraph` restricted to what was
visited, marked ``method["restricted"] = True``; a state's ``stable_range`` is
what the walk saw of it, and an end the walk never reached is ``"unvisited"``),
the transitions with their switching strains and kinds, and the curve ``x_m(eps)``
an experiment would record.

States are told apart by their buckling direction and the physical slits that
are open (a slit of several contact strips is open once all of them are): the
strips of one slit opening one after another are one state, as in
:mod:`slitcont.states`.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Literal, Sequence

import numpy as np

from ._linalg import FactorizationError
from .branch import Branch, SpecialPoint
from .continuation import continuation
from .relax import RelaxResult, newton_in_mode, relax, track
from .settings import ContinuationSettings
from .stability import cone_stability
from .switching import BranchSwitchError, bifurcating_tangent, mode_tangent
from .transition_graph import Transition, TransitionGraph, multistability

__all__ = ["protocol_analysis", "ProtocolResult", "BRANCH_CHOICES"]

log = logging.getLogger("slitcont")

#: Which buckling branch a protocol follows at a symmetric pitchfork.
BRANCH_CHOICES = ("right", "left", "both")
_SNAP_KINDS = ("fold", "branch_point", "slit_opening", "slit_closing")


# ----------------------------------------------------------------------------- data
@dataclass
class _Leg:
    """A stable piece of the walk in one mode, in the order of the drive."""

    mode: tuple[int, ...]
    drive: str
    eps: np.ndarray
    q: np.ndarray
    xm: np.ndarray
    theta: np.ndarray
    start: str                    # how it began: "start", "continuous", "landing", "reverse"
    end: str = ""                 # how it ended: fold, branch_point, slit_opening, ..., window
    end_eps: float = math.nan
    end_name: str = ""            # the end as the bifurcation graph names it (slit events by strain)
    state: int = -1               # index into the walk's states


@dataclass
class _Switch:
    eps: float
    source: int                   # leg index
    target: int
    drive: str
    kind: str
    continuous: bool
    protocol_choice: bool = False
    relaxation: dict = field(default_factory=dict)


@dataclass
class ProtocolResult:
    """What a slow compression and decompression does (see the module docstring).

    Attributes
    ----------
    graph
        The :class:`~slitcont.transition_graph.TransitionGraph` of the visited states and
        transitions (``graph.method["analysis"] == "protocol"``, ``restricted`` True).
    curves
        Per walk (one per branch choice), the curve an experiment records:
        ``{"branch": "right", "eps": [...], "x_m": [...], "state": [...]}`` (a jump is two
        points at one strain).
    switches
        Per walk, the transitions taken in order: ``{"eps", "from", "to", "drive",
        "instability", "continuous", "protocol_choice", "outputs"}`` with state labels;
        ``outputs`` are the problem's outputs on the source state where it is left.
    failures
        What could not be computed (never dropped silently).
    seconds
        Wall time of the analysis (after compilation).
    walks
        The walks themselves, by branch choice (``"right"``, ``"left"``), for
        ``protocol_analysis(..., reuse=...)``; :meth:`walks_on_bounds` says which may be reused.
    """

    graph: TransitionGraph
    curves: list[dict[str, Any]]
    switches: list[list[dict[str, Any]]]
    failures: list[str]
    seconds: float = 0.0
    walks: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def walks_on_bounds(self) -> dict[str, Any]:
        """The walks, by branch choice, on which every unilateral coordinate stayed on its bound: every
        leg in the mode with all of them closed, none ended by a unilateral event, no landing relaxed
        (so no state off the bounds was ever evaluated), and the walk complete. Such a walk is the same
        for any change of the problem's parameters that alters the energy only by terms vanishing,
        with their first and second derivatives in the other coordinates, where the unilateral
        coordinates are zero (a slit law's open stiffness)."""
        return {side: w for side, w in self.walks.items() if w.on_bounds}

    @property
    def states(self):
        return self.graph.states

    @property
    def transitions(self):
        return self.graph.transitions


# ----------------------------------------------------------------------------- the walk
class _WalkFailed(RuntimeError):
    pass


class _Walker:
    """One quasi-static walk up and down the window (one choice at symmetric pitchforks)."""

    def __init__(self, problem, st: ContinuationSettings, lo: float, hi: float, side: str,
                 observable: str, delta: float, failures: list[str]):
        self.problem, self.st, self.lo, self.hi, self.side = problem, st, lo, hi, side
        self.observable, self.delta, self.failures = observable, delta, failures
        self.uni = list(problem.unilateral)
        self.legs: list[_Leg] = []
        self.switches: list[_Switch] = []
        self.branch_points: list[tuple[SpecialPoint, tuple[int, ...]]] = []  # located from a crossing branch
        self.landed_at: list[tuple[float, tuple[int, ...]]] = []  # landings pulled back to their strain
        self.past_own_event = False   # the last landing went on past an event of its own mode
        self.stopped: str | None = None  # why the walk stopped before its end (None: it is complete)
        self.rest: np.ndarray | None = None  # the rest state at eps_min it started from
        names = list(problem.output_names)
        if observable in names:
            self._obs = lambda q, e: float(problem.output_vector(q, e)[names.index(observable)])
        elif observable in problem.coord_names:
            j = list(problem.coord_names).index(observable)
            self._obs = lambda q, e: float(q[j])
        else:
            raise ValueError(f"the observable {observable!r} is neither an output ({', '.join(names)}) nor a "
                             "coordinate of the problem")

    def xm(self, q, eps) -> float:
        return self._obs(q, eps)

    @property
    def side_sign(self) -> int:
        return -1 if self.side == "left" else 1

    @property
    def on_bounds(self) -> bool:
        """Complete, and every unilateral coordinate on its bound all along (see
        :meth:`ProtocolResult.walks_on_bounds`)."""
        return (self.stopped is None and bool(self.legs)
                and all(not leg.mode and leg.end not in ("slit_opening", "slit_closing") for leg in self.legs)
                and all(not sw.relaxation for sw in self.switches))

    # ------------------------------------------------------------------ one leg
    def follow(self, q, eps, mode, drive: str, start: str, tangent=None,
               start_kind: str | None = None) -> tuple[_Leg, Branch, SpecialPoint | None]:
        """Continue the stable state through ``(q, eps)`` along the drive until something happens."""
        d = 1 if drive == "up" else -1
        st = self.st.replace(direction=d, trace_inadmissible=False)
        # pitchforks this walk left along their crossing branch: coming back along a bifurcating branch
        # the leg ends on them (exactly located from the crossing side)
        known = [bp for bp, m in self.branch_points if m == tuple(mode) and
                 float(np.max(np.abs(bp.state - q))) > 1e-9 * (1.0 + float(np.max(np.abs(q))))]
        br = continuation(self.problem, q, eps, st, mode=mode, tangent=tangent, throw=False,
                          stop=lambda sp_: sp_.kind in _SNAP_KINDS, start_kind=start_kind, known=known)
        if len(br) == 0:
            raise _WalkFailed(f"{drive} from eps = {eps:.10g} in mode {self._slits(mode)}: {br.message}")
        last = br.special_points[-1] if br.special_points[-1].index == len(br) - 1 else None
        edge = self.lo if drive == "down" else self.hi
        if br.status.name == "PARAM_BOUND":
            end = "window"
        elif last is not None and abs(float(br.param[-1]) - edge) <= 1e-9 * (self.hi - self.lo):
            # an event located on the window's edge (at zero load every multiplier vanishes): the
            # protocol turns there, the event is not crossed
            end = "window"
        elif br.status.name in ("KNOWN_POINT", "INADMISSIBLE") and last is not None and last.kind in _SNAP_KINDS:
            end = last.kind
        else:
            raise _WalkFailed(f"{drive} from eps = {eps:.10g} in mode {self._slits(mode)}: the branch ended "
                              f"without a located instability ({br.message})")
        # the followed state is stable and admissible up to its end (the end may be singular)
        k = len(br) - 1
        inner = ~(br.stable & br.admissible)
        inner[0] = inner[-1] = False
        if np.any(inner):
            k = int(np.flatnonzero(inner)[0])
            raise _WalkFailed(f"{drive} from eps = {eps:.10g}: the state is not stable/admissible at eps = "
                              f"{br.param[k]:.10g} before any located instability ({br.stability[k]})")
        leg = _Leg(mode=tuple(br.mode), drive=drive, eps=br.param.copy(), q=br.state.copy(),
                   xm=np.array([self.xm(br.state[i], br.param[i]) for i in range(len(br))]),
                   theta=br.state[:, self.uni].copy() if self.uni else np.zeros((len(br), 0)),
                   start=start, end=end, end_eps=float(br.param[-1]))
        if end == "branch_point" and last is not None and "reached" not in last.info and \
                "vertex" not in last.info:
            self.branch_points.append((last, leg.mode))
        self.legs.append(leg)
        return leg, br, last

    def _slits(self, mode) -> list[int]:
        return [self.uni.index(i) for i in mode]

    # ------------------------------------------------------------------ continuations through an end
    def candidates(self, leg: _Leg, sp_: SpecialPoint | None) -> list[tuple[tuple[int, ...], np.ndarray, str]]:
        """``(mode, tangent, start_kind)`` of the continuations through the end point, along the drive."""
        d = 1 if leg.drive == "up" else -1
        q, p = leg.q[-1], leg.end_eps
        out = []
        if leg.end == "branch_point" and sp_ is not None:
            # the four half-branches through a simple branch point; those along the drive (or
            # vertical, a pitchfork's bifurcating halves) are the candidates
            tangents = [sp_.tangent, -sp_.tangent]
            try:
                tb = bifurcating_tangent(self.problem, leg.mode, sp_, self.st.param_weight)
                tangents += [tb, -tb]
            except (BranchSwitchError, FactorizationError) as err:
                self.failures.append(f"branch point at eps = {p:.10g}: {err}")
            for t in tangents:
                if abs(t[-1]) > 1e-9 * np.linalg.norm(t) and t[-1] * d < 0:
                    continue  # a half that leaves against the drive
                out.append((leg.mode, t, "branch_point"))
        elif leg.end in ("slit_opening", "slit_closing") and sp_ is not None:
            i = sp_.coordinate
            new = tuple(sorted(set(leg.mode) ^ {i}))
            try:
                t = mode_tangent(self.problem, new, q, p, self.st.param_weight)
            except FactorizationError as err:
                self.failures.append(f"{leg.end} at eps = {p:.10g}: no tangent of the neighbouring mode ({err})")
                return []
            out.append((new, t if t[-1] * d >= 0 else -t, None))
        return out

    def probe(self, leg: _Leg, mode, tangent, start_kind) -> float | None:
        """``x_m`` one step along a candidate continuation if it is stable and admissible there."""
        d = 1 if leg.drive == "up" else -1
        q = leg.q[-1].copy()
        for i in self.uni:
            if i not in mode:
                q[i] = 0.0
        st = self.st.replace(direction=d, trace_inadmissible=False, max_steps=1,
                             ds=min(self.st.ds, self.st.ds_max))
        br = continuation(self.problem, q, leg.end_eps, st, mode=mode, tangent=tangent, throw=False,
                          start_kind=start_kind)
        if len(br) < 2 or not (br.admissible[1] and br.stable[1]) or (br.param[1] - leg.end_eps) * d <= 0:
            return None
        return self.xm(br.state[1], br.param[1])

    # ------------------------------------------------------------------ a snap
    def relax_past(self, leg: _Leg, sp_: SpecialPoint | None) -> tuple[RelaxResult, float]:
        """Relax just past the end: the relaxation at ``eps_r`` (``delta`` past the end along the drive)
        and ``eps_r``; :meth:`pull_back` makes it the landing."""
        from .hysteron import _perturbations  # the hysteron builder's starting points

        d = 1 if leg.drive == "up" else -1
        p_end = leg.end_eps
        eps_r = p_end + d * self.delta
        q0 = leg.q[-1].copy()
        if leg.end == "slit_opening" and sp_ is not None and sp_.coordinate not in leg.mode:
            q0 = _perturbations(self.problem, q0, eps_r, leg.mode, leg.end, self.uni.index(sp_.coordinate),
                                1e-3, 1e-12)[0][1]
        elif leg.end == "branch_point":
            starts = _perturbations(self.problem, q0, eps_r, leg.mode, "branch_point", None, 1e-3, 1e-12)
            q0 = max(starts, key=lambda s_: self.side_sign * self.xm(s_[1], eps_r))[1]
        res = relax(self.problem, q0, eps_r)
        if not res.ok:
            raise _WalkFailed(f"{leg.drive} at eps = {p_end:.10g} ({leg.end}): the relaxation did not reach a "
                              f"stable admissible equilibrium ({res.status}, residual {res.residual:.2e}, "
                              f"stability {res.stability}: {res.stability_reason})")
        return res, eps_r

    def switched_together(self, leg: _Leg, sp_: SpecialPoint | None, res: RelaxResult,
                          eps_r: float) -> tuple[int, ...]:
        """The unilateral coordinates that switch at the end together, when the relaxation came back.

        A relaxation just past a slit event that comes back in the mode the leg left, with the
        event's own coordinate violating its constraint there (a closed coordinate's multiplier
        ``dE/dq_i < 0``, an open one ``q_i < 0``, by less than the relaxation's tolerance: the
        constraint is only ``delta`` past its zero), has not left the mode the engine just said
        ends there. Then every coordinate that violates its constraint at ``eps_r`` crossed its
        zero between the end and ``eps_r``, at the end's strain within ``delta``: those (the
        event's own and, say, its mirror image in a beam mirrored top-down) switch together.
        Violations below ``1e-3`` of the event's own are round-off and left alone. Empty when the
        relaxation did not come back so."""
        if leg.end not in ("slit_opening", "slit_closing") or sp_ is None or sp_.coordinate is None or \
                tuple(res.mode) != tuple(leg.mode):
            return ()
        F = self.problem.residual(res.q, eps_r)
        g = {j: float(res.q[j]) if j in leg.mode else float(F[j]) for j in self.uni}
        own = g[sp_.coordinate]
        if not own < 0:
            return ()
        return tuple(j for j in self.uni if g[j] < 0 and g[j] <= 1e-3 * own)

    def relax_switched(self, leg: _Leg, mode: tuple[int, ...], res: RelaxResult,
                       eps_r: float) -> RelaxResult | None:
        """The landing at ``eps_r`` once the coordinates of :meth:`switched_together` are switched: the
        relaxation from the relaxed state with them switched (opened ones started ``1e-3`` of the
        state's largest coordinate open, closed ones on the bound). None when it does not reach a
        stable admissible equilibrium or comes back in the mode the leg left again."""
        q0 = res.q.copy()
        scale = 1e-3 * max(1.0, float(np.max(np.abs(q0))))
        for j in self.uni:
            if j in mode and j not in leg.mode:
                q0[j] = max(q0[j], scale)
            elif j not in mode:
                q0[j] = 0.0
        qn, ok = newton_in_mode(self.problem, q0, eps_r, mode)
        again = relax(self.problem, qn if ok else q0, eps_r)
        if not again.ok or tuple(again.mode) == tuple(leg.mode):
            return None
        return again

    def pull_back(self, leg: _Leg, res: RelaxResult, eps_r: float
                  ) -> tuple[np.ndarray, tuple[int, ...], RelaxResult, float]:
        """The landing ``(q, mode, res, eps)``: pulled back to the switching strain when it exists there."""
        p_end = leg.end_eps
        # pulled back to the switching strain, unless the walk landed there in that mode before: then
        # the pulled-back state sits on an event of its own mode (a strip that opens exactly there),
        # its leg ends where it starts and the walk would land there again forever; it goes on from
        # the relaxed state just past the end instead
        again = any(abs(e - p_end) <= 1e-12 * (self.hi - self.lo) and m == tuple(res.mode)
                    for e, m in self.landed_at)
        self.past_own_event = again
        if not again:
            qe, ok = newton_in_mode(self.problem, res.q, p_end, res.mode)
            if ok and cone_stability(self.problem, qe, p_end, res.mode).verdict == "stable":
                self.landed_at.append((p_end, tuple(res.mode)))
                return qe, tuple(res.mode), res, p_end
        return res.q, tuple(res.mode), res, eps_r

    # ------------------------------------------------------------------ the protocol
    def run(self, q0) -> None:
        q, ok = newton_in_mode(self.problem, q0, self.lo, ())
        if not ok:
            raise _WalkFailed(f"no equilibrium of the rest state at eps_min = {self.lo:.10g}")
        self.rest = q.copy()
        leg, br, sp_ = self.follow(q, self.lo, (), "up", "start")
        span = self.hi - self.lo
        entered: list[tuple[float, tuple[int, ...]]] = []  # modes entered without a jump at this strain
        for _ in range(100000):
            here = len(self.legs) - 1
            if entered and abs(leg.end_eps - entered[-1][0]) > 1e-12 * span:
                entered.clear()
            if leg.end == "window":
                if leg.drive == "down":
                    return
                # reverse at the top of the window: the same state, followed down
                leg, br, sp_ = self.follow(leg.q[-1], leg.end_eps, leg.mode, "down", "reverse")
                self.switches.append(_Switch(leg.eps[0], here, len(self.legs) - 1, "down", "reverse", True))
                continue
            stable_next = []
            for mode, t, kind in self.candidates(leg, sp_):
                if any(m == tuple(mode) for _, m in entered):
                    # entered here already and left again at once: several contacts are degenerate
                    # at this strain (the strips of a vanishing slit open together), and switching
                    # them one at a time cycles; the relaxation below finds the mode they share
                    continue
                x = self.probe(leg, mode, t, kind)
                if x is not None:
                    stable_next.append((mode, t, kind, x))
            relaxed = None
            if not stable_next:
                # no stable continuation switching one coordinate: the beam snaps, unless the
                # relaxation comes back in the mode it left (inadmissible just past the end: several
                # coordinates cross their zero at this strain, a mirrored pair's strips); then they
                # switch together, smoothly if that mode continues stable, else by a relaxation
                res, eps_r = self.relax_past(leg, sp_)
                together = self.switched_together(leg, sp_, res, eps_r)
                if len(together) > 1:
                    mode = tuple(sorted(set(leg.mode) ^ set(together)))
                    log.debug("protocol walk: at eps = %.10g the relaxation came back in the mode it left; "
                              "coordinates %s switch together", leg.end_eps, self._slits(together))
                    if not any(m == mode for _, m in entered):
                        try:
                            t = mode_tangent(self.problem, mode, leg.q[-1], leg.end_eps, self.st.param_weight)
                        except FactorizationError as err:  # no smooth switch to try: the relaxation decides
                            log.debug("protocol walk: no tangent of the mode switching %s together (%s)",
                                      self._slits(together), err)
                        else:
                            d = 1 if leg.drive == "up" else -1
                            t = t if t[-1] * d >= 0 else -t
                            x = self.probe(leg, mode, t, None)
                            if x is not None:
                                stable_next.append((mode, t, None, x))
                    if not stable_next:
                        # a snap of the pair; where that relaxation comes back too, the landing is the
                        # first one's, as before
                        res = self.relax_switched(leg, mode, res, eps_r) or res
                relaxed = (res, eps_r)
            if stable_next:
                choice = len(stable_next) > 1
                mode, t, kind, _ = max(stable_next, key=lambda c: self.side_sign * c[3])
                entered.append((leg.end_eps, tuple(leg.mode)))
                entered.append((leg.end_eps, tuple(mode)))
                prev, prev_sp = leg, sp_
                leg, br, sp_ = self.follow(prev.q[-1], prev.end_eps, mode, prev.drive, "continuous", t, kind)
                prev.end_name = _event_name(prev, prev_sp, smooth=True)
                self.switches.append(_Switch(prev.end_eps, here, len(self.legs) - 1, prev.drive,
                                             prev.end_name, True, choice))
                continue
            # no stable continuation: the beam snaps
            ql, ml, res, pl = self.pull_back(leg, *relaxed)
            prev, prev_sp = leg, sp_
            leg, br, sp_ = self.follow(ql, pl, ml, prev.drive, "landing")
            # a landing at the switching strain itself that did not move the state is no jump
            scale = 1.0 + float(np.max(np.abs(prev.q[-1])))
            moved = float(np.max(np.abs(ql - prev.q[-1])))
            # (or, going on just past an event of the landing's own mode, by no more than that step
            # moves it: measured 1.2e-6 there, against 0.68 for the snap that follows)
            no_jump = (pl == prev.end_eps and moved <= 1e-8 * scale) or (self.past_own_event and
                                                                         moved <= 1e-4 * scale)
            prev.end_name = _event_name(prev, prev_sp, smooth=no_jump)
            self.switches.append(_Switch(prev.end_eps, here, len(self.legs) - 1, prev.drive,
                                         prev.end_name, no_jump, relaxation=_relaxation_record(res, pl)))
        raise _WalkFailed("more than 100000 legs")


def _event_name(leg: _Leg, sp_: SpecialPoint | None, smooth: bool) -> str:
    """The end's kind as the bifurcation graph names slit events: for increasing strain
    (``slit_opening`` where the closed admissible half lies at lower strain)."""
    if leg.end not in ("slit_opening", "slit_closing") or sp_ is None:
        return leg.end
    up = leg.drive == "up"
    if sp_.coordinate not in leg.mode:    # a closed coordinate's contact force vanished
        return "slit_opening" if up else "slit_closing"
    return "slit_closing" if smooth == up else "slit_opening"  # an open coordinate reached zero


def _relaxation_record(res: RelaxResult, eps: float) -> dict:
    return {"eps": eps, "sign": 0, "residual": res.residual, "complementarity": res.complementarity,
            "min_torque": res.min_torque, "min_opening": res.min_opening, "stable": res.stable,
            "stability": res.stability, "energy_drop": res.energy_drop, "iterations": res.iterations,
            "status": res.status, "state": res.q.tolist(), "match_distance": None}


# ----------------------------------------------------------------------------- states from legs
def _direction(xm: np.ndarray, tol: float) -> str:
    k = int(np.argmax(np.abs(xm)))
    if abs(xm[k]) <= tol:
        return "none"
    return "right" if xm[k] > 0 else "left"


@dataclass
class _State:
    key: tuple                    # (direction, slit pattern)
    legs: list[tuple[int, int]]   # (walk, leg)


#: Openings below this fraction of a state's largest are "about to open or close" (a strip near
#: its own event), not a different state.
OPENING_RESOLUTION = 1e-3


def _compatible_openings(problem, qa, mode_a, qb, mode_b) -> bool:
    """Whether two points can lie on one state as far as their openings say: a coordinate open in one
    and closed in the other must be nearly closed in the one where it is open (below
    :data:`OPENING_RESOLUTION` of that point's largest opening). Tracking a point into the other's
    mode would otherwise close (or open) real openings and pull it onto another branch."""
    uni = list(problem.unilateral)
    if not uni:
        return True
    for q, mine, other in ((qa, mode_a, mode_b), (qb, mode_b, mode_a)):
        extra = [i for i in mine if i not in other]
        if not extra:
            continue
        largest = max(float(np.max(np.abs(q[uni]))), 0.0)
        if largest > 0 and float(np.max(q[extra])) > OPENING_RESOLUTION * largest:
            return False
    return True


def _same_state(problem, walk: _Walker, leg: _Leg, cand_legs: list[_Leg], tol_eps: float) -> bool:
    """Whether ``leg`` starts on the state made of ``cand_legs``: track its first point to the nearest
    stored point of theirs (in that point's mode) and compare the coordinates."""
    # a leg that starts where another ended (a branch point) is identified by its own first point
    j0 = 1 if leg.start == "continuous" and len(leg.eps) > 1 else 0
    e0, q0 = float(leg.eps[j0]), leg.q[j0]
    best = None
    for c in cand_legs:
        lo, hi = float(np.min(c.eps)), float(np.max(c.eps))
        if not (lo - tol_eps <= e0 <= hi + tol_eps):
            continue
        j = int(np.argmin(np.abs(c.eps - e0)))
        if best is None or abs(c.eps[j] - e0) < abs(best[0].eps[best[1]] - e0):
            best = (c, j)
    if best is None:
        return False
    c, j = best
    if not _compatible_openings(problem, q0, leg.mode, c.q[j], c.mode):
        return False
    qt = track(problem, q0, e0, float(c.eps[j]), c.mode, e0) if c.eps[j] != e0 else q0
    if qt is None:
        return False
    ref = c.q[j]
    return float(np.max(np.abs(qt - ref))) <= 1e-6 * (1.0 + float(np.max(np.abs(ref))))


def _assemble(problem, walks: list[_Walker], lo: float, hi: float, pattern: Callable, n_slits: int,
              direction_tol: float, label_fn, slit_groups: list[list[int]]
              ) -> tuple[list, list[Transition], list[list[int]]]:
    """States (``StableState``), transitions and, per walk, each leg's state id."""
    from .states import StableState, assign_labels, open_fractions

    uni = list(problem.unilateral)
    span = hi - lo
    tol_eps = 1e-9 * span
    states: list[_State] = []
    leg_state: list[list[int]] = []
    for w, walk in enumerate(walks):
        ids = []
        for k, leg in enumerate(walk.legs):
            # a leg that starts where another ended (a branch point, a smooth event) shares that point:
            # its direction is that of its own points
            own = leg.xm[1:] if leg.start == "continuous" and len(leg.xm) > 1 else leg.xm
            key = (_direction(own, direction_tol), tuple(pattern(tuple(uni.index(i) for i in leg.mode))))
            sid = None
            into = [s_ for s_ in walk.switches if s_.target == k]
            if into and into[0].continuous:
                prev = ids[into[0].source]
                if states[prev].key == key or into[0].kind == "reverse":
                    sid = prev
            if sid is None:
                for i, s_ in enumerate(states):
                    if s_.key == key and _same_state(problem, walk, leg, [walks[a].legs[b] for a, b in s_.legs],
                                                     tol_eps):
                        sid = i
                        break
            if sid is None:
                states.append(_State(key, []))
                sid = len(states) - 1
            states[sid].legs.append((w, k))
            ids.append(sid)
        leg_state.append(ids)
    # the documents' states, ordered by their lower strain
    built = []
    for s_ in states:
        legs = [walks[a].legs[b] for a, b in s_.legs]
        eps = np.concatenate([lg.eps for lg in legs])
        order = np.argsort(eps, kind="stable")
        eps = eps[order]
        xm = np.concatenate([lg.xm for lg in legs])[order]
        th = np.concatenate([lg.theta for lg in legs])[order]
        keep = np.concatenate([[True], np.diff(eps) > 0])
        eps, xm, th = eps[keep], xm[keep], th[keep]
        direction = s_.key[0]

        def end_of(side: str) -> dict:
            e = float(eps[0] if side == "lo" else eps[-1])
            x = float(xm[0] if side == "lo" else xm[-1])
            if (side == "lo" and e <= lo + 1e-7 * span) or (side == "hi" and e >= hi - 1e-7 * span):
                return {"kind": "window", "eps": e, "node": None, "x_m": x}
            drive = "down" if side == "lo" else "up"
            for lg in legs:  # a leg of the state that ended there, driven that way
                if lg.drive == drive and lg.end not in ("window",) and abs(lg.end_eps - e) <= tol_eps:
                    kind = lg.end_name or lg.end
                    return {"kind": kind if kind in _SNAP_KINDS else "stability_loss", "eps": e, "node": None,
                            "x_m": x}
            return {"kind": "unvisited", "eps": e, "node": None, "x_m": x}

        modes = [tuple(uni.index(i) for i in lg.mode) for lg in legs for _ in range(len(lg.eps))]
        modes = [modes[i] for i in order]
        modes = [m for m, k in zip(modes, keep) if k]
        built.append(StableState(id=-1, label="", direction=direction, open_slits=list(s_.key[1]),
                                 stable_range=[float(eps[0]), float(eps[-1])],
                                 ends={"lo": end_of("lo"), "hi": end_of("hi")}, curve_eps=eps.tolist(),
                                 curve_x_m=xm.tolist(), curve_theta=th.tolist(),
                                 open_fraction=open_fractions(modes, slit_groups)))
    order = sorted(range(len(built)), key=lambda i: (built[i].lo, built[i].hi, built[i].x_m_at(built[i].lo)))
    new_id = {old: new for new, old in enumerate(order)}
    out_states = []
    for new, old in enumerate(order):
        built[old].id = new
        out_states.append(built[old])
    assign_labels(out_states, n_slits, label_fn)
    leg_state = [[new_id[i] for i in ids] for ids in leg_state]
    transitions: list[Transition] = []
    seen = set()
    for w, walk in enumerate(walks):
        for sw in walk.switches:
            a, b = leg_state[w][sw.source], leg_state[w][sw.target]
            if a == b:
                continue  # a continuation within one state (a strip of a partly open slit, a reversal)
            key = (a, b, sw.drive, round(sw.eps / max(tol_eps, 1e-300)))
            if key in seen:
                continue
            seen.add(key)
            transitions.append(Transition(
                source=a, target=b, drive=sw.drive, eps=float(sw.eps), instability=sw.kind,
                protocol_choice=sw.protocol_choice, continuous=sw.continuous,
                x_m_before=float(walk.legs[sw.source].xm[-1]), x_m_after=float(walk.legs[sw.target].xm[0]),
                relaxation=sw.relaxation))
    transitions.sort(key=lambda t: (t.eps, t.drive, t.source, t.target))
    return out_states, transitions, leg_state


# ----------------------------------------------------------------------------- the analysis
def _end_outputs(problem, leg: _Leg) -> dict[str, float]:
    """The problem's outputs on the last point of a leg: the source state where a switch leaves it."""
    if not len(leg.eps):
        return {}
    return {k: float(v) for k, v in problem.outputs(leg.q[-1], float(leg.eps[-1])).items()}


def protocol_analysis(problem, eps_range: Sequence[float], settings: ContinuationSettings | None = None, *,
                      branches: Literal["right", "left", "both"] = "right", u0=None, scene: dict | None = None,
                      slit_groups: Sequence[Sequence[int]] | None = None, observable: str = "x_m",
                      delta: float | None = None, direction_tol: float = 1e-8,
                      label_fn: Callable[[str, list[int], int], str] | None = None,
                      reuse: dict[str, Any] | None = None) -> ProtocolResult:
    """What a slow compression from ``eps_min`` to ``eps_max`` and back does (module docstring).

    Parameters
    ----------
    problem
        A gradient problem (:class:`slitcont.interface.Problem`) whose unilateral coordinates
        are the slits' (grouped by ``problem.unilateral_groups``).
    eps_range
        ``(eps_min, eps_max)``.
    settings
        Continuation settings (the window is set to ``eps_range``); default
        ``ds = span/50``, ``ds_max = span/20``.
    branches
        At a symmetric pitchfork: follow the right (``x_m > 0``) or left branch, or ``"both"``
        (two walks, merged into one document).
    u0
        The rest state at ``eps_min`` (default zeros, corrected by Newton).
    scene
        The scene as a dict, stored in the document.
    slit_groups
        For each physical slit, its unilateral coordinates (indices into ``problem.unilateral``);
        default from ``problem.unilateral_groups``.
    observable
        The output (or coordinate) recorded as ``x_m``.
    delta
        How far past an end the strain is moved before relaxing (default ``1e-6 * span``).
    direction_tol, label_fn
        As for :func:`slitcont.hysteron.transition_graph`.
    reuse
        Walks of an earlier analysis, by branch choice (from its
        :meth:`ProtocolResult.walks_on_bounds`), taken as they are instead of walking again: the
        caller's statement that the problem differs from that analysis's only by parameters those
        walks do not see (the window, settings, observable and rest state must be the same, and
        each walk must be on its bounds; checked).
    """
    t0 = time.perf_counter()
    if branches not in BRANCH_CHOICES:
        raise ValueError(f"branches = {branches!r} is invalid: allowed {', '.join(map(repr, BRANCH_CHOICES))}")
    if not problem.is_gradient:
        raise ValueError("the protocol analysis needs an energy (a gradient problem): relaxation is energy descent")
    lo, hi = (float(v) for v in eps_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"eps_range = {eps_range!r} is invalid: allowed finite eps_min < eps_max")
    span = hi - lo
    st = settings if settings is not None else ContinuationSettings(ds=span / 50, ds_min=min(1e-7, span / 1e4),
                                                                   ds_max=span / 20)
    st = st.replace(p_min=lo, p_max=hi)
    delta = 1e-6 * span if delta is None else float(delta)
    uni = list(problem.unilateral)
    if slit_groups is None:
        groups = list(problem.unilateral_groups)
        slit_groups = [[k for k, g in enumerate(groups) if g == c] for c in range(max(groups) + 1)] if groups \
            else []
    slit_groups = [list(g) for g in slit_groups]

    def pattern(raw: tuple[int, ...]) -> tuple[int, ...]:
        s_ = set(raw)
        return tuple(k for k, members in enumerate(slit_groups) if members and set(members) <= s_)

    q0 = np.zeros(problem.n) if u0 is None else problem.check_state(u0, "u0")
    failures: list[str] = []
    walks = []
    sides = ("right", "left") if branches == "both" else (branches,)
    reuse = dict(reuse or {})
    rest = newton_in_mode(problem, q0, lo, ())[0] if reuse else None   # the rest state the walks start from
    for side, old in reuse.items():
        if side not in sides:
            raise ValueError(f"reuse[{side!r}]: this analysis walks {', '.join(map(repr, sides))} only")
        if not getattr(old, "on_bounds", False):
            raise ValueError(f"reuse[{side!r}] is not a complete walk on the unilateral bounds: it may depend on "
                             "the parameters that changed, so it is walked again, not reused")
        if (old.lo, old.hi, old.st, old.observable, old.delta) != (lo, hi, st, observable, delta) or \
                float(np.max(np.abs(old.rest - rest))) > 1e-10 * (1.0 + float(np.max(np.abs(rest)))):
            raise ValueError(f"reuse[{side!r}] was walked over another window, settings, observable or rest state")
    for side in sides:
        if side in reuse:
            walks.append(reuse[side])
            continue
        walk = _Walker(problem, st, lo, hi, side, observable, delta, failures)
        try:
            walk.run(q0)
        except (_WalkFailed, FactorizationError) as err:
            walk.stopped = str(err)
            failures.append(f"the {side} walk stopped: {err}")
        walks.append(walk)
    n_slits = len(slit_groups) if slit_groups else len(uni)
    groups = slit_groups or [[i] for i in range(len(uni))]
    states, transitions, leg_state = _assemble(problem, walks, lo, hi, pattern, n_slits, direction_tol, label_fn,
                                               groups)
    curves, switch_lists = [], []
    for w, walk in enumerate(walks):
        E, X, S = [], [], []
        for k, leg in enumerate(walk.legs):
            E.extend(leg.eps.tolist())
            X.extend(leg.xm.tolist())
            S.extend([leg_state[w][k]] * len(leg.eps))
        curves.append({"branch": walk.side, "eps": E, "x_m": X, "state": S})
        switch_lists.append([
            {"eps": sw.eps, "from": states[leg_state[w][sw.source]].label, "to": states[leg_state[w][sw.target]].label,
             "drive": sw.drive, "instability": sw.kind, "continuous": sw.continuous,
             "protocol_choice": sw.protocol_choice, "outputs": _end_outputs(problem, walk.legs[sw.source])}
            for sw in walk.switches if leg_state[w][sw.source] != leg_state[w][sw.target]])
    for f in failures:
        log.warning("protocol analysis: %s", f)
    graph = TransitionGraph(states=states, transitions=transitions, eps_range=[lo, hi], param=problem.param_name,
                            observable=observable, unilateral=[problem.coord_names[i] for i in uni], scene=scene,
                            multistability=multistability(states, (lo, hi)),
                            method={"analysis": "protocol", "restricted": True, "branches": branches,
                                    "relaxation": "ipopt", "delta": delta, "direction_tol": direction_tol},
                            failures=list(failures))
    return ProtocolResult(graph=graph, curves=curves, switches=switch_lists, failures=failures,
                          seconds=time.perf_counter() - t0, walks={w.side: w for w in walks})
