"""The critical strains of a single slit read off a bifurcation graph, for a slit of many contact pairs.

A cut of the continuum is many node pairs in unilateral contact. Its opening is progressive: the
mouth pair's contact force vanishes first (``eps_first``), then the pairs open one after the
other, each a slit event of the engine, and the branch of each set of open pairs is short. The
paper's strains are then properties of *paths* through the graph, not of single events:

``eps_b``
    The first admissible branch point of the straight (closed) branch (symmetric beams only; an
    imperfect beam has none).
``eps_o``
    Follow the stable admissible states upward in strain from the rest state, taking at the
    pitchfork the branch on the slit's side (``x_m > 0`` for a right slit). If the path ends
    (a fold, or an event past which no stable admissible state continues upward) before the slit
    is fully open, the beam **snaps** there: ``eps_o`` is that end. If the last pair opens on the
    path without such an end, the slit opens fully without a fold: a **kink** in ``x_m(eps)``,
    and ``eps_o`` is where the last pair opens. If neither happens in the window: no opening
    transition (``"closed"``: no pair opens; ``"partial"``: some pairs open).
``eps_c``
    Follow the stable admissible states downward from the most open stable state at the top of
    the window (the fully open slit; near a stop hole the innermost pairs may stay shut). If that path ends (a fold of the open branch, or an event past which no stable state
    continues downward) the beam snaps closed there: ``eps_c``. If it rejoins the upward path
    (a kink), the opening is reversible and ``eps_c`` is None.

The regime is ``"kink"``, ``"snap"`` (the paper's two snapping scenarios are ``eps_c > eps_b``
and ``eps_c < eps_b``), ``"partial"`` or ``"closed"``; ``"incomplete"`` when the upward path stops
at a node that is neither a fold nor a slit event (e.g. a branch point whose switch failed).
"""

from __future__ import annotations

from dataclasses import dataclass, field


__all__ = ["SlitStrains", "slit_strains"]


@dataclass(frozen=True)
class SlitStrains:
    """The critical strains of one slit (module docstring); None where there is none.

    Attributes
    ----------
    eps_b, eps_first, eps_o, eps_c
        Buckling, first (mouth) opening, opening transition, closing transition.
    regime
        ``"snap"``, ``"kink"``, ``"partial"``, ``"closed"`` or ``"incomplete"``.
    x_m_before, x_m_after
        ``x_m`` at ``eps_o`` on the upward path and on the stable state with the most open pairs
        at (just above) ``eps_o`` (the landing of a snap).
    pairs, pairs_open_at_o
        Contact pairs of the slit, and how many are open at the end of the upward path.
    up_path, down_path
        ``(eps, x_m, open pairs)`` of the nodes of the two paths.
    """

    eps_b: float | None
    eps_first: float | None
    eps_o: float | None
    eps_c: float | None
    regime: str
    x_m_before: float | None = None
    x_m_after: float | None = None
    pairs: int = 0
    pairs_open_at_o: int = 0
    up_path: list = field(default_factory=list)
    down_path: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


_SINGULAR = ("fold", "branch_point")


def _stable_segment(graph, b) -> bool:
    """Every point stable and admissible, but for an end node that is singular (a fold, a branch
    point: the Hessian is singular there)."""
    kinds = {p.id: p.kind for p in graph.points}
    ok = [s and a for s, a in zip(b.stable, b.admissible)]
    if kinds.get(b.start) in _SINGULAR:
        ok[0] = bool(b.admissible[0])
    if kinds.get(b.end) in _SINGULAR:
        ok[-1] = bool(b.admissible[-1])
    return all(ok)


def _leaving(graph, node: int, came: int | None, upward: bool):
    """Stable admissible segments leaving ``node`` towards higher (``upward``) or lower strain."""
    out = []
    for b in graph.branches:
        if b.id == came or len(b.eps) < 2 or not _stable_segment(graph, b):
            continue
        for end, nxt in ((b.start, 1), (b.end, -2)):
            if end != node:
                continue
            e0 = b.eps[0] if nxt == 1 else b.eps[-1]
            step = b.eps[nxt] - e0
            if (step > 0) == upward and step != 0:
                out.append((b, nxt == 1))
    return out


def _walk(graph, node: int, upward: bool, pick, limit: int = 10000):
    """The chain of nodes from ``node`` along stable admissible segments in one strain direction."""
    path, came = [node], None
    seen = {node}
    for _ in range(limit):
        cands = _leaving(graph, path[-1], came, upward)
        if not cands:
            break
        b, forward = pick(cands)
        nxt = b.end if forward else b.start
        came = b.id
        if nxt in seen:
            path.append(nxt)
            break
        seen.add(nxt)
        path.append(nxt)
    return path


def slit_strains(graph, slit: int = 0, side: str = "right", eps_b_graph=None) -> SlitStrains:
    """The critical strains of slit ``slit`` (its index among the physical slits) from ``graph``.

    Parameters
    ----------
    graph
        A :class:`~slitcont.graph.BifurcationGraph` of the beam (symmetric or imperfect).
    side
        The slit's side: its opening side of the pitchfork has ``x_m > 0`` (right) or ``< 0``.
    eps_b_graph
        Optionally the graph of the symmetric beam, for ``eps_b`` when ``graph`` is imperfect.
    """
    pts = {p.id: p for p in graph.points}
    groups = graph.slits or [[i] for i in range(len(graph.unilateral))]
    members = set(groups[slit])
    sign = 1.0 if side == "right" else -1.0

    def n_open(p):
        return len(members & set(p.open_slits))

    def eps_b_of(g):
        if g is None:
            return None
        bps = sorted(p.eps for p in g.points if p.kind == "branch_point" and p.admissible
                     and p.status == "converged" and not (members & set(p.open_slits)))
        return bps[0] if bps else None

    eps_b = eps_b_of(graph)
    if eps_b is None:
        eps_b = eps_b_of(eps_b_graph)
    start = next((p for p in graph.points if p.kind == "endpoint" and p.end == "start"), None)
    if start is None:
        start = min(graph.points, key=lambda p: p.eps)

    def node_open(node, b, forward):
        """Open pairs of this slit on the segment ``b`` at ``node``."""
        return len(members & set(b.open_slits))

    def pick_up(cands):
        # at the pitchfork: the slit's side; else the only (or the most open) continuation
        return max(cands, key=lambda c: (sign * (c[0].x_m[1] if c[1] else c[0].x_m[-2]),
                                         len(members & set(c[0].open_slits))))

    up = _walk(graph, start.id, True, pick_up)
    # the open pairs along the path: from the segments between its nodes
    seg_open = []
    for a, b in zip(up[:-1], up[1:]):
        segs = [s for s in graph.branches if {s.start, s.end} == {a, b} and _stable_segment(graph, s)]
        seg_open.append(max((len(members & set(s.open_slits)) for s in segs), default=0))
    k = len(members)
    first = next((pts[up[i]].eps for i, n in enumerate(seg_open) if n > 0), None)
    full = next((i for i, n in enumerate(seg_open) if n == k), None)
    top = pts[up[-1]]
    window_top = max(p.eps for p in graph.points)
    at_top = top.eps >= window_top - 1e-9
    up_path = [(pts[n].eps, pts[n].x_m, seg_open[i - 1] if i else 0) for i, n in enumerate(up)]
    eps_o = eps_c = x_before = x_after = None
    opened = seg_open[-1] if seg_open else 0
    if full is not None:
        regime, eps_o = "kink", pts[up[full]].eps
        x_before = pts[up[full]].x_m
        opened = k
    elif not at_top and top.kind not in ("fold", "slit_opening", "slit_closing"):
        regime = "incomplete"          # the path stops where no branch was traced (a failed switch)
    elif not at_top:
        regime, eps_o, x_before = "snap", top.eps, top.x_m
        above = [(len(members & set(next(s for s in graph.branches if s.id == b).open_slits)), sign * x, x)
                 for b, x in graph.stable_states_at(top.eps + 1e-7)]
        above = [a for a in above if a[0] > opened]
        if above:
            x_after = max(above)[2]
    else:
        regime = "partial" if opened else "closed"
    # downward from the most open stable state at the top of the window (the snapped branch; all
    # pairs open, or those that open at all: near a stop hole the innermost pairs may stay shut)
    down_path = []
    tops = [p for p in graph.points if p.eps >= window_top - 1e-9 and p.kind == "endpoint"]
    open_tops = []
    for p in tops:
        segs = [s for s in graph.branches if p.id in (s.start, s.end) and _stable_segment(graph, s)
                and members & set(s.open_slits)]
        if segs:
            open_tops.append((max(len(members & set(s.open_slits)) for s in segs), sign * p.x_m, p))
    if open_tops and regime in ("snap", "kink"):
        p0 = max(open_tops, key=lambda t: (t[0], t[1]))[2]

        def pick_down(cands):
            return max(cands, key=lambda c: (len(members & set(c[0].open_slits)),
                                             sign * (c[0].x_m[1] if c[1] else c[0].x_m[-2])))

        down = _walk(graph, p0.id, False, pick_down)
        down_path = [(pts[n].eps, pts[n].x_m) for n in down]
        end = pts[down[-1]]
        rejoined = any(n in up for n in down)
        if not rejoined and end.eps > min(p.eps for p in graph.points) + 1e-9:
            eps_c = end.eps
    return SlitStrains(eps_b=eps_b, eps_first=first, eps_o=eps_o, eps_c=eps_c, regime=regime,
                       x_m_before=x_before, x_m_after=x_after, pairs=k, pairs_open_at_o=opened,
                       up_path=up_path, down_path=down_path)
