"""Stable states of a bifurcation graph: connected, stable, admissible runs of its segments.

A stable state is a connected, stable and admissible run of the segments of a
:class:`~slitcont.graph.BifurcationGraph`. Runs of consecutive segments are
joined through a node when the state continues there with the same buckling
direction and the same set of open slits. A state has one slit pattern: where
the open-slit set changes without a jump (the smooth opening of the truss at
``kappa_theta = 3 kappa_alpha``) the two sides are two states, joined by a
continuous transition. Its direction is the sign of the observable (``x_m``)
where it is largest in magnitude: ``left``, ``right``, or ``none`` when it
vanishes along the whole state. Labels: :func:`state_label` (docs/transitions.md); a slit
open in part over the whole state is told apart from a closed one (``rp``, ``r:p0``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from .graph import BifurcationGraph, GraphBranch

if TYPE_CHECKING:  # pragma: no cover
    from .explore import Exploration

__all__ = ["StableState", "state_label", "partly_open_throughout", "assign_labels", "END_KINDS", "INSTABILITIES",
           "build_states", "open_fractions", "open_text", "mark_artefacts", "SLIVER_WIDTH"]


#: Kinds of the end of a stable state (``window``: the edge of the strain window).
END_KINDS = ("window", "fold", "branch_point", "slit_opening", "slit_closing", "stability_loss",
             "admissibility_loss", "endpoint", "stability_unknown", "unvisited")


#: Kinds of instability a transition starts from (an end kind other than ``window``).
INSTABILITIES = tuple(k for k in END_KINDS if k != "window")


_DIRECTIONS = ("left", "right", "none")


_SINGLE_SLIT = {("none", False): "flat", ("left", False): "lb", ("right", False): "rb",
                ("none", True): "fs", ("left", True): "ls", ("right", True): "rs"}


@dataclass
class StableState:
    """A node of the transition graph: one connected stable admissible state.

    Attributes
    ----------
    id
        Index of the state (0, 1, ...), in the order of ``stable_range[0]``.
    label
        Readable name (module docstring; ``docs/transitions.md``).
    direction
        ``"left"``, ``"right"`` or ``"none"``: the sign of the observable.
    open_slits
        Open slits, as indices into the problem's unilateral coordinates.
    stable_range
        ``[lo, hi]``: the strains over which the state is stable and admissible.
    ends
        ``{"lo": end, "hi": end}``, each ``{"kind", "eps", "node", "x_m"}``:
        what happens at that end (one of :data:`END_KINDS`), where, and the
        bifurcation-graph node there (or None).
    curve_eps, curve_x_m, curve_theta
        The state's points (ascending strain): strain, observable and the
        unilateral coordinates (one list per point).
    open_fraction
        Per physical slit ``[min, max]`` over the state of the fraction of its
        contact coordinates (a fibre-law slit's strips) that are open: ``[1, 1]``
        fully open, ``[0, 0]`` closed, anything else partly open. Empty when
        not known (a document written before it existed).
    artefact
        Empty for a physical state; otherwise why it is taken for an artefact
        of the discretisation (:func:`mark_artefacts`): it is then left out of
        the multistability counts, and the CLI, the JSON and the plots say so.
    """

    id: int
    label: str
    direction: str
    open_slits: list[int]
    stable_range: list[float]
    ends: dict[str, dict[str, Any]]
    curve_eps: list[float] = field(default_factory=list)
    curve_x_m: list[float] = field(default_factory=list)
    curve_theta: list[list[float]] = field(default_factory=list)
    open_fraction: list[list[float]] = field(default_factory=list)
    artefact: str = ""

    @property
    def partly_open(self) -> list[int]:
        """The slits that are partly open somewhere on the state (0 < fraction < 1)."""
        return [k for k, (a, b) in enumerate(self.open_fraction) if not (a == b and a in (0.0, 1.0))]

    def open_text(self) -> str:
        """The slits as the CLI prints them: ``0`` open, ``0:0.38-0.5`` partly open (the
        fraction's range over the state), ``-`` none; comma separated."""
        if not self.open_fraction:
            return ",".join(map(str, self.open_slits)) or "-"
        return open_text(self.open_fraction)

    @property
    def lo(self) -> float:
        return self.stable_range[0]

    @property
    def hi(self) -> float:
        return self.stable_range[1]

    def contains(self, eps: float, tol: float = 0.0) -> bool:
        """Whether ``eps`` lies in the stable range (widened by ``tol``)."""
        return self.lo - tol <= eps <= self.hi + tol

    def x_m_at(self, eps: float) -> float:
        """The observable at ``eps`` (linear interpolation, clamped to the range)."""
        return float(np.interp(eps, self.curve_eps, self.curve_x_m))

    def theta_at(self, eps: float) -> np.ndarray:
        """The unilateral coordinates at ``eps`` (linear interpolation, clamped)."""
        th = np.asarray(self.curve_theta, dtype=float).reshape(len(self.curve_eps), -1)
        return np.array([np.interp(eps, self.curve_eps, th[:, j]) for j in range(th.shape[1])])


def state_label(direction: str, open_slits: Sequence[int], n_slits: int,
                partly_open: Sequence[int] = ()) -> str:
    """The label of a state (scheme in ``docs/transitions.md``, *Labels*).

    Parameters
    ----------
    direction
        ``"left"``, ``"right"`` or ``"none"``.
    open_slits
        The physical slits fully open on the state (indices).
    n_slits
        Number of physical slits of the problem.
    partly_open
        The slits open in part over the whole state (some but not all of their contact
        coordinates open at every point: :func:`partly_open_throughout`); they get ``p``.
    """
    if direction not in _DIRECTIONS:
        raise ValueError(f"direction = {direction!r}; allowed {', '.join(_DIRECTIONS)}")
    open_set, part = set(open_slits), set(partly_open) - set(open_slits)
    if n_slits == 0:
        return {"none": "flat", "left": "l", "right": "r"}[direction]
    if n_slits == 1:
        if 0 in part:
            return {"none": "fp", "left": "lp", "right": "rp"}[direction]
        return _SINGLE_SLIT[(direction, 0 in open_set)]
    if direction == "none" and not open_set and not part:
        return "flat"
    bits = "".join("1" if i in open_set else "p" if i in part else "0" for i in range(n_slits))
    return f"{direction[0] if direction != 'none' else 'f'}:{bits}"


def partly_open_throughout(state: StableState) -> list[int]:
    """The slits of ``state`` that are open in part at every one of its points: some of their
    contact coordinates (a fibre-law slit's strips, a cut's node pairs) open everywhere on the
    state, not all of them anywhere (``open_fraction`` min > 0, max < 1). A slit that is closed
    somewhere on the state (the buckled state before a snap, whose slit opens gradually from its
    edge) is not: it keeps the closed letter."""
    return [k for k, (a, b) in enumerate(state.open_fraction) if a > 0.0 and b < 1.0]


def assign_labels(states: Sequence[StableState], n_slits: int, label_fn=None) -> None:
    """Label ``states`` in place and flag the discretisation's slivers (:func:`mark_artefacts`).

    The label is :func:`state_label`, or ``label_fn(direction, open_slits, n_slits)``. A label that
    repeats gets ``.2``, ``.3``, ...: the physical states first, in their order, then the slivers, so
    a beam's real state keeps the bare name (``rp``) whatever slivers lie below it (``rp.2``)."""
    slivers = _slivers(states, SLIVER_WIDTH)
    counts: dict[str, int] = {}
    for s in [s for s in states if id(s) not in slivers] + [s for s in states if id(s) in slivers]:
        base = label_fn(s.direction, s.open_slits, n_slits) if label_fn else \
            state_label(s.direction, s.open_slits, n_slits, partly_open_throughout(s))
        counts[base] = counts.get(base, 0) + 1
        s.label = base if counts[base] == 1 else f"{base}.{counts[base]}"
    _write_artefacts(slivers, SLIVER_WIDTH)


@dataclass
class _Run:
    eps: np.ndarray
    xm: np.ndarray
    theta: np.ndarray
    q: np.ndarray | None
    regular: np.ndarray
    open_slits: tuple[int, ...]
    node_lo: int | None
    node_hi: int | None
    next_lo: str | None   # "unstable" / "inadmissible" beyond an interior end
    next_hi: str | None
    direction: str = "none"
    raw: tuple[int, ...] = ()  # open unilateral coordinates (open_slits becomes the slit pattern)


def _segment_states(graph: BifurcationGraph, ex: Exploration | None) -> list[np.ndarray | None]:
    """Full coordinate arrays of each graph segment.

    Graph version 2 stores them (``GraphBranch.state``); for a version-1 graph they are taken
    from the exploration through the segment's ``source`` slice, or None when neither is there.
    """
    out: list[np.ndarray | None] = []
    for seg in graph.branches:
        if seg.state:
            out.append(np.asarray(seg.state, dtype=float))
        elif ex is not None and seg.source is not None:
            br = ex.branches[seg.source["branch"]]
            out.append(br.state[seg.source["start_index"]:seg.source["end_index"] + 1].copy())
        else:
            out.append(None)
    return out


def _runs_of(seg: GraphBranch, qs: np.ndarray | None) -> list[_Run]:
    m = len(seg.eps)
    st = np.asarray(seg.stable, dtype=bool)
    ad = np.asarray(seg.admissible, dtype=bool)
    good = st & ad
    if m > 2:  # node points are degenerate: they belong to the run next to them
        good[0] = ad[0] and good[1]
        good[-1] = ad[-1] and good[-2]
    elif m == 2:
        # only the two nodes (a special point located within the first step): stability changes
        # only at nodes, so the segment between is stable when either end is strictly stable
        # (stable at a singular or degenerate node needs a positive definite cone Hessian, which
        # persists into the neighbourhood); e.g. the straight truss from eps = 0 to a branch
        # point at eps_b = 1e-4 (kappa_alpha = 1e-4), located in the first step
        good[:] = bool(np.all(ad) and np.any(good))
    runs = []
    i = 0
    while i < m:
        if not good[i]:
            i += 1
            continue
        j = i
        while j + 1 < m and good[j + 1]:
            j += 1
        if j > i:
            eps = np.asarray(seg.eps[i:j + 1], dtype=float)
            if eps[-1] != eps[0]:
                xm = np.asarray(seg.x_m[i:j + 1], dtype=float)
                th = np.asarray(seg.theta[i:j + 1], dtype=float).reshape(j - i + 1, -1)
                q = qs[i:j + 1] if qs is not None else None
                regular = np.ones(j - i + 1, dtype=bool)
                n0 = seg.start if i == 0 else None
                n1 = seg.end if j == m - 1 else None
                if n0 is not None:
                    regular[0] = False
                if n1 is not None:
                    regular[-1] = False

                def beyond(k):
                    if k < 0 or k >= m:
                        return None
                    if not ad[k]:
                        return "inadmissible"
                    return "unknown" if seg.stability[k] == "unknown" else "unstable"

                nx0, nx1 = beyond(i - 1), beyond(j + 1)
                if eps[-1] < eps[0]:
                    eps, xm, th = eps[::-1], xm[::-1], th[::-1]
                    q = q[::-1] if q is not None else None
                    regular = regular[::-1]
                    n0, n1, nx0, nx1 = n1, n0, nx1, nx0
                runs.append(_Run(eps=eps, xm=xm, theta=th, q=q, regular=regular,
                                 open_slits=tuple(seg.open_slits), node_lo=n0, node_hi=n1,
                                 next_lo=nx0, next_hi=nx1))
        i = j + 1
    return runs


def _direction(xm: np.ndarray, tol: float) -> str:
    k = int(np.argmax(np.abs(xm)))
    if abs(xm[k]) <= tol:
        return "none"
    return "right" if xm[k] > 0 else "left"


class _UnionFind:
    def __init__(self, n):
        self.p = list(range(n))

    def find(self, a):
        while self.p[a] != a:
            self.p[a] = self.p[self.p[a]]
            a = self.p[a]
        return a

    def union(self, a, b):
        self.p[self.find(a)] = self.find(b)


@dataclass
class _StateData:
    """A state with its numerical arrays (full states when known), used while building."""

    state: StableState
    q: np.ndarray | None
    regular: np.ndarray
    theta: np.ndarray
    end_q: dict[str, np.ndarray | None]
    raw: list[tuple[int, ...]] = field(default_factory=list)  # open coordinates per point
    end_raw: dict[str, tuple[int, ...]] = field(default_factory=dict)


def _build_states(graph: BifurcationGraph, ex, window, dir_tol, label_fn) -> list[_StateData]:
    qs = _segment_states(graph, ex)
    runs: list[_Run] = []
    for seg, q in zip(graph.branches, qs):
        runs.extend(_runs_of(seg, q))
    for r in runs:
        r.direction = _direction(r.xm, dir_tol)
        # states are told apart by the physical slits that are open (all their contact fibres),
        # not by every fibre: a slit that opens gradually from its edge stays one state
        r.raw = tuple(r.open_slits)
        r.open_slits = graph.slit_pattern(r.raw)
    uf = _UnionFind(len(runs))
    at_node: dict[int, list[tuple[int, int]]] = {}
    for k, r in enumerate(runs):
        if r.node_lo is not None:
            at_node.setdefault(r.node_lo, []).append((k, +1))
        if r.node_hi is not None:
            at_node.setdefault(r.node_hi, []).append((k, -1))
    for members in at_node.values():
        below = [k for k, s in members if s == -1]
        above = [k for k, s in members if s == +1]
        for a in below:
            for b in above:
                ra, rb = runs[a], runs[b]
                if ra.open_slits == rb.open_slits and ra.direction == rb.direction:
                    uf.union(a, b)
    groups: dict[int, list[int]] = {}
    for k in range(len(runs)):
        groups.setdefault(uf.find(k), []).append(k)
    nodes = {p.id: p for p in graph.points}
    lo_w, hi_w = window
    span = hi_w - lo_w
    edge_tol = 1e-7 * span
    n_slits = len(graph.slits) if graph.slits else len(graph.unilateral)
    slit_groups = graph.slits or [[i] for i in range(len(graph.unilateral))]
    out: list[_StateData] = []
    for members in groups.values():
        rs = sorted((runs[k] for k in members), key=lambda r: r.eps[0])
        eps = np.concatenate([r.eps for r in rs])
        xm = np.concatenate([r.xm for r in rs])
        th = np.concatenate([r.theta for r in rs])
        reg = np.concatenate([r.regular for r in rs])
        raw = [r.raw for r in rs for _ in range(len(r.eps))]
        full = None if any(r.q is None for r in rs) else np.concatenate([r.q for r in rs])
        order = np.argsort(eps, kind="stable")
        eps, xm, th, reg = eps[order], xm[order], th[order], reg[order]
        raw = [raw[i] for i in order]
        full = full[order] if full is not None else None
        keep = np.concatenate([[True], np.diff(eps) > 0])
        eps, xm, th, reg = eps[keep], xm[keep], th[keep], reg[keep]
        raw = [m for m, k in zip(raw, keep) if k]
        full = full[keep] if full is not None else None
        first, last = rs[0], max(rs, key=lambda r: r.eps[-1])

        def end_info(r: _Run, side: str):
            node = r.node_lo if side == "lo" else r.node_hi
            e = float(r.eps[0] if side == "lo" else r.eps[-1])
            x = float(r.xm[0] if side == "lo" else r.xm[-1])
            if (side == "lo" and e <= lo_w + edge_tol) or (side == "hi" and e >= hi_w - edge_tol):
                kind = "window"
            elif node is not None:
                kind = nodes[node].kind
            else:
                nxt = r.next_lo if side == "lo" else r.next_hi
                kind = {"inadmissible": "admissibility_loss", "unknown": "stability_unknown"}.get(
                    nxt, "stability_loss")
            if node is not None:
                qe = np.asarray(nodes[node].state, dtype=float)
            elif r.q is not None:
                qe = (r.q[0] if side == "lo" else r.q[-1]).copy()
            else:
                qe = None
            return {"kind": kind, "eps": e, "node": node, "x_m": x}, qe

        lo_end, q_lo = end_info(first, "lo")
        hi_end, q_hi = end_info(last, "hi")
        direction = _direction(xm, dir_tol)
        st = StableState(id=-1, label="", direction=direction, open_slits=list(first.open_slits),
                         stable_range=[float(eps[0]), float(eps[-1])],
                         ends={"lo": lo_end, "hi": hi_end}, curve_eps=eps.tolist(),
                         curve_x_m=xm.tolist(), curve_theta=th.tolist(),
                         open_fraction=open_fractions(raw, slit_groups))
        out.append(_StateData(state=st, q=full, regular=reg, theta=th, end_q={"lo": q_lo, "hi": q_hi},
                              raw=raw, end_raw={"lo": first.raw, "hi": last.raw}))
    out.sort(key=lambda d: (d.state.lo, d.state.hi, d.state.x_m_at(0.5 * (d.state.lo + d.state.hi))))
    for k, d in enumerate(out):
        d.state.id = k
    assign_labels([d.state for d in out], n_slits, label_fn)
    return out


build_states = _build_states


#: Strain width below which a partly open state next to a state with the same open slits is
#: taken for an artefact of the contact discretisation (a sliver between two strip openings of a
#: fibre-law slit): set to the measured resolution of the default 8-strip section, whose strip
#: count moves a slit's opening strain by up to 3.6e-4 between 8 and 32 strips (docs/beam.md),
#: and whose slivers narrow with more strips (docs/transitions.md, *Artefacts*).
SLIVER_WIDTH = 1e-3


def open_text(fraction: Sequence[Sequence[float]]) -> str:
    """Per slit ``[min, max]`` open fractions (:func:`open_fractions`) as the CLI prints them: ``0``
    open, ``0:0.38`` or ``0:0.38-0.5`` partly open, a closed slit left out, ``-`` none open."""
    out = []
    for k, (a, b) in enumerate(fraction):
        if a == b == 1.0:
            out.append(str(k))
        elif b > 0.0:
            out.append(f"{k}:{a:.2g}" if a == b else f"{k}:{a:.2g}-{b:.2g}")
    return ",".join(out) or "-"


def open_fractions(modes: Sequence[Sequence[int]], slit_groups: Sequence[Sequence[int]]) -> list[list[float]]:
    """Per slit ``[min, max]`` of the fraction of its coordinates open over the points.

    ``modes``: the open unilateral coordinates (indices) at each point; ``slit_groups``: the
    coordinates of each physical slit.
    """
    out = []
    for members in slit_groups:
        if not members:
            out.append([0.0, 0.0])
            continue
        m = set(members)
        fr = [len(m & set(mode)) / len(m) for mode in modes] or [0.0]
        out.append([float(min(fr)), float(max(fr))])
    return out


def mark_artefacts(states: Sequence[StableState], width: float = SLIVER_WIDTH) -> None:
    """Flag discretisation slivers (``state.artefact``), in place.

    A state is a sliver when a slit is partly open on it, another state with the same direction
    and the same fully open slits overlaps or touches its stable range, and its own stable range
    is shorter than ``width`` in strain. Such a state exists between two strip openings of a
    fibre-law slit; refining the strips narrows it (it has no counterpart in the slit's
    continuous limit), so it is reported with this flag instead of as physics.
    """
    _write_artefacts(_slivers(states, width), width)


def _slivers(states: Sequence[StableState], width: float) -> dict[int, tuple[StableState, StableState]]:
    """``{id(sliver): (sliver, its twin)}`` by the rule of :func:`mark_artefacts`."""
    out = {}
    for s in states:
        if not s.partly_open or s.hi - s.lo >= width:
            continue
        twins = [t for t in states if t is not s and t.direction == s.direction
                 and list(t.open_slits) == list(s.open_slits) and t.lo <= s.hi + width and t.hi >= s.lo - width
                 and t.hi - t.lo > s.hi - s.lo]
        if twins:
            out[id(s)] = (s, twins[0])
    return out


def _write_artefacts(slivers: dict, width: float) -> None:
    for s, twin in slivers.values():
        s.artefact = (f"resolution: partly open ({s.open_text()}) and stable over {s.hi - s.lo:.2g} in strain "
                      f"only (< {width:g}), next to {twin.label} with the same open slits: a sliver "
                      "between two contact openings of the discretised slit (its strips or node pairs)")
