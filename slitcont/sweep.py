"""Sweeps: one protocol analysis per point of a grid of scene values, into a SQLite store.

``slitcont sweep SCENE --grid model.slits.0.z=-0.5:0.5:41 --grid model.slits.1.z=-0.5:0.5:41
--out DIR`` (or :func:`run_sweep`) moves the scene to each grid point (as ``--set`` would),
runs the protocol analysis (:func:`slitcont.pipeline.protocol_analysis`), classifies the
buckled branch (:func:`slitcont.regimes.classify`) and stores one record per point in
``DIR/sweep.sqlite`` (:mod:`slitcont.store`).

Grid and records
----------------
An axis ``KEY=LO:HI:N`` takes ``N`` equally spaced values from ``LO`` to ``HI`` (both
included), each rounded to 12 decimals so that symmetric grids hold exactly opposite values
(``-0.475`` and ``0.475``). A grid point's key is its flat C-order index (``point``) and its
index per axis (``i0, i1, ...``). A point whose scene is rejected -- a slit on a clamp
(``|z| = 0.5``), two slits on one side at one height -- gets ``status = "invalid"`` and
the scene's one-line reason in ``message``; nothing is computed there. The columns are
listed in :func:`record_columns` and ``docs/sweeps.md``.

The mesh of a sweep
-------------------
The compiled problem of a beam depends on its *structure* (segments per interval between
the clamps, mid-length and the slits; which node carries which slit). A sweep over slit
heights keeps the structure fixed within each *ordering* of the breakpoints (the clamps,
mid-length and the slits, with coincidences: a slit at mid-length, a right and a left slit
at one height): every interval between consecutive breakpoints gets the same number of
segments, ``N/k`` for ``k`` intervals (the remainder of ``N`` given symmetrically from both
ends, so that a layout and its top-bottom mirror have mirrored meshes). The segments of an
interval are uniform; their length varies with the slit heights (at most ``k/(2N)`` of the
beam: 0.025 for two slits and ``N = 80``, as a uniform ``N = 40`` grid; the opening strain
of a single slit is then within 1e-4 of the converged value, docs/beam.md). Within an
ordering the problem is compiled once per worker and moved to each point with
:meth:`~slitcont.problem.EnergyProblem.with_params`; ``mesh = "proportional"`` gives
every point the proportional grid of ``slitcont run`` instead (a compilation per point,
for checks). A scene of another model kind (the truss) is built per point (its structure
does not depend on the swept values; the compile cache serves it).

Executors
---------
``executor = "process"`` (default): a local process pool on all cores (spawned workers,
single-threaded BLAS); ``"serial"``: in this process; ``"dask"`` with ``scheduler =
ADDRESS``: a Dask distributed cluster (``distributed.Client(ADDRESS).get_executor()``);
or any :class:`concurrent.futures.Executor`. The driver process alone writes the store,
one transaction per record, in the order results arrive; a record does not depend on the
executor, the worker or the completion order (the timing columns aside, see
:meth:`slitcont.store.SweepStore.records`).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import json
import logging
import math
import os
import signal
import socket
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Literal, Mapping, Sequence

__all__ = ["Axis", "SweepSpec", "SweepSummary", "run_sweep", "evaluate_point", "record_columns", "parse_axis",
           "structure_counts", "EXECUTORS", "MESHES", "STATUSES", "GridError"]

log = logging.getLogger("slitcont")

EXECUTORS = ("process", "serial", "dask")
MESHES = ("classes", "proportional")
BRANCHES = ("right", "left", "both")
#: A record's status: computed without failure, computed with failures (listed), rejected by
#: the scene (nothing computed), an exception in the worker (its type and message), or stopped
#: after the per-point time limit (run-dependent).
STATUSES = ("ok", "failed", "invalid", "error", "timeout")
MAX_POINTS = 1_000_000


class GridError(ValueError):
    """A malformed grid axis or sweep option (the message names it and what is allowed)."""


# ----------------------------------------------------------------------------- the grid
@dataclass(frozen=True)
class Axis:
    """One grid axis: ``n`` values of the scene key ``key`` from ``lo`` to ``hi``.

    Attributes
    ----------
    key
        A dotted scene key (``model.slits.0.z``), as for ``--set``.
    lo, hi
        First and last value (``lo <= hi``; ``lo == hi`` only with ``n == 1``).
    n
        Number of values, ``1 <= n <= 10000``.
    """

    key: str
    lo: float
    hi: float
    n: int

    def __post_init__(self) -> None:
        if not isinstance(self.key, str) or not self.key.strip() or any(not p for p in self.key.split(".")):
            raise GridError(f"grid key {self.key!r} is invalid: allowed a dotted scene key such as model.slits.0.z")
        for name in ("lo", "hi"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise GridError(f"grid {self.key}: {name} = {v!r} is invalid: allowed a finite number")
            object.__setattr__(self, name, float(v))
        if isinstance(self.n, bool) or not isinstance(self.n, int) or not 1 <= self.n <= 10000:
            raise GridError(f"grid {self.key}: n = {self.n!r} is invalid: allowed an integer 1 <= n <= 10000")
        if self.n == 1 and self.lo != self.hi or self.n > 1 and not self.lo < self.hi:
            raise GridError(f"grid {self.key}: {self.lo:g}:{self.hi:g}:{self.n} is invalid: allowed lo < hi "
                            "(or lo == hi with n = 1)")

    @property
    def values(self) -> tuple[float, ...]:
        """The values, rounded to 12 decimals (symmetric grids hold exactly opposite values)."""
        if self.n == 1:
            return (self.lo,)
        return tuple(round(self.lo + (self.hi - self.lo) * k / (self.n - 1), 12) + 0.0 for k in range(self.n))

    def to_dict(self) -> dict[str, Any]:
        return {"key": self.key, "lo": self.lo, "hi": self.hi, "n": self.n}


def parse_axis(text: str) -> Axis:
    """An :class:`Axis` from ``KEY=LO:HI:N`` (``--grid``); raises :class:`GridError`."""
    key, sep, rng = str(text).partition("=")
    parts = rng.split(":")
    allowed = "allowed KEY=LO:HI:N, e.g. model.slits.0.z=-0.5:0.5:41"
    if not sep or len(parts) != 3 or not key.strip():
        raise GridError(f"--grid {text!r} is invalid: {allowed}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
        n = int(parts[2])
    except ValueError:
        raise GridError(f"--grid {text!r} is invalid: {allowed}") from None
    return Axis(key.strip(), lo, hi, n)


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep computes (stored in the sweep's store; a resumed sweep must match it).

    Attributes
    ----------
    scene
        The scene as a dict (:meth:`slitcont.scene.Scene.to_dict`), before the grid's values.
    axes
        The grid axes (their product is the grid).
    branches
        Which buckled branches the protocol follows: ``"right"`` (default; the paper's maps are
        of the right-buckled branch), ``"left"`` or ``"both"`` (then ``regime_left`` too).
    count_at
        Strains at which the stable states visited are counted (``n_stable_0``, ...); default
        the window's ends.
    mesh
        ``"classes"`` (one structure per ordering of the breakpoints, module docstring) or
        ``"proportional"``.
    """

    scene: Mapping[str, Any]
    axes: tuple[Axis, ...]
    branches: str = "right"
    count_at: tuple[float, ...] | None = None
    mesh: str = "classes"

    def __post_init__(self) -> None:
        axes = tuple(self.axes)
        if not axes or not all(isinstance(a, Axis) for a in axes):
            raise GridError("a sweep needs at least one Axis")
        keys = [a.key for a in axes]
        if len(set(keys)) != len(keys):
            raise GridError(f"grid keys {keys} repeat a key: allowed each key once")
        object.__setattr__(self, "axes", axes)
        n = 1
        for a in axes:
            n *= a.n
        if n > MAX_POINTS:
            raise GridError(f"the grid has {n} points: allowed at most {MAX_POINTS}")
        if self.branches not in BRANCHES:
            raise GridError(f"branches = {self.branches!r} is invalid: allowed {', '.join(map(repr, BRANCHES))}")
        if self.mesh not in MESHES:
            raise GridError(f"mesh = {self.mesh!r} is invalid: allowed {', '.join(map(repr, MESHES))}")
        scene = json.loads(json.dumps(dict(self.scene)))
        object.__setattr__(self, "scene", scene)
        proto = scene.get("protocol", {})
        lo, hi = float(proto.get("eps_min", 0.0)), float(proto.get("eps_max", 0.0))
        at = (lo, hi) if self.count_at is None else tuple(float(v) for v in self.count_at)
        for v in at:
            if not (math.isfinite(v) and lo <= v <= hi):
                raise GridError(f"count_at {v!r} is invalid: allowed strains in the window [{lo:g}, {hi:g}]")
        object.__setattr__(self, "count_at", at)
        for a in axes:
            _check_key(scene, a.key)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.n for a in self.axes)

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def n_slits(self) -> int:
        return len(self.scene.get("model", {}).get("slits", []) or [])

    def points(self) -> Iterator[tuple[int, tuple[int, ...], tuple[float, ...]]]:
        """``(point, indices, values)`` of every grid point, in C order."""
        vals = [a.values for a in self.axes]
        for point in range(self.size):
            idx, rest = [], point
            for n in reversed(self.shape):
                idx.append(rest % n)
                rest //= n
            idx = tuple(reversed(idx))
            yield point, idx, tuple(v[i] for v, i in zip(vals, idx))

    def overrides(self, values: Sequence[float]) -> tuple[str, ...]:
        """The ``key=value`` overrides of one grid point."""
        return tuple(f"{a.key}={v!r}" for a, v in zip(self.axes, values))

    def to_dict(self) -> dict[str, Any]:
        return {"scene": self.scene, "axes": [a.to_dict() for a in self.axes], "branches": self.branches,
                "count_at": list(self.count_at), "mesh": self.mesh}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "SweepSpec":
        return cls(scene=d["scene"], axes=tuple(Axis(**a) for a in d["axes"]), branches=d["branches"],
                   count_at=tuple(d["count_at"]), mesh=d["mesh"])


def _check_key(scene: Mapping[str, Any], key: str) -> None:
    """The grid key must name a number of the scene (so a typo fails before anything runs)."""
    import re

    node: Any = scene
    here = ""
    for part in re.sub(r"\[(\d+)\]", r".\1", key).split("."):
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node, here = node[int(part)], f"{here}[{part}]"
        elif isinstance(node, Mapping) and part in node:
            node, here = node[part], f"{here}.{part}" if here else part
        else:
            raise GridError(f"grid key {key!r}: the scene has no {part!r} at {here or 'the top'}: allowed a key "
                            "that names a number of the scene, e.g. model.slits.0.z")
    if isinstance(node, bool) or not isinstance(node, (int, float)):
        raise GridError(f"grid key {key!r} names {node!r}, not a number: allowed a numeric scene value")


# ----------------------------------------------------------------------------- records
def record_columns(spec: SweepSpec) -> list[tuple[str, str, bool]]:
    """The store's columns after ``point``: ``(name, sql type, deterministic)``.

    ``i<k>``/``x<k>`` index and value along axis ``k``; ``status``, ``message``;
    ``regime`` (label, :func:`slitcont.regimes.classify` of the followed branch; the right one
    unless ``branches = "left"``), ``in_paper`` (1 if one of the paper's eight),
    ``regime_left`` (with ``branches = "both"``); ``eps_b``; ``eps_o``/``eps_c`` (first snap open,
    last snap shut) and ``hysteresis`` (their difference); per slit ``c``: ``eps_o_<c>``,
    ``eps_c_<c>``, ``opening_<c>``/``closing_<c>`` (``snap``/``smooth``); ``n_stable_<j>`` at
    ``count_at[j]``; ``n_states``, ``n_transitions``; JSON: ``counts_json`` (segments per
    interval), ``regime_json`` (the whole :class:`~slitcont.regimes.Regime`), ``regime_left_json``
    (the left branch's, with ``branches = "both"``), ``switches_json``
    (the walks' transitions), ``failures_json``; run-dependent: ``seconds`` (the analysis),
    ``seconds_build`` (model and problem: compilation or ``with_params``), ``compiled`` (1 if this
    point compiled its structure), ``worker`` (host:pid).
    """
    cols: list[tuple[str, str, bool]] = []
    for k in range(len(spec.axes)):
        cols += [(f"i{k}", "INTEGER", True), (f"x{k}", "REAL", True)]
    cols += [("status", "TEXT", True), ("message", "TEXT", True), ("regime", "TEXT", True),
             ("in_paper", "INTEGER", True), ("regime_left", "TEXT", True), ("eps_b", "REAL", True),
             ("eps_o", "REAL", True), ("eps_c", "REAL", True), ("hysteresis", "REAL", True)]
    for c in range(spec.n_slits):
        cols += [(f"eps_o_{c}", "REAL", True), (f"eps_c_{c}", "REAL", True), (f"opening_{c}", "TEXT", True),
                 (f"closing_{c}", "TEXT", True)]
    cols += [(f"n_stable_{j}", "INTEGER", True) for j in range(len(spec.count_at))]
    cols += [("n_states", "INTEGER", True), ("n_transitions", "INTEGER", True), ("counts_json", "TEXT", True),
             ("regime_json", "TEXT", True), ("regime_left_json", "TEXT", True), ("switches_json", "TEXT", True),
             ("failures_json", "TEXT", True),
             ("seconds", "REAL", False), ("seconds_build", "REAL", False), ("compiled", "INTEGER", False),
             ("worker", "TEXT", False)]
    return cols


def _empty_record(spec: SweepSpec, point: int, idx, values) -> dict[str, Any]:
    rec: dict[str, Any] = {name: None for name, _, _ in record_columns(spec)}
    rec["point"] = point
    for k, (i, v) in enumerate(zip(idx, values)):
        rec[f"i{k}"], rec[f"x{k}"] = int(i), float(v)
    rec["compiled"] = 0
    rec["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return rec


# ----------------------------------------------------------------------------- one point (in a worker)
#: Compiled problems of this process, by structure (built once per worker, then moved with with_params).
_PROBLEMS: dict[Any, Any] = {}
#: At most this many of them on the proportional mesh (each beam its own structure there); the oldest goes.
_PROPORTIONAL_KEEP = 8


def structure_counts(n_intervals: int, segments: int) -> tuple[int, ...]:
    """Segments per interval of a sweep's mesh: ``segments`` shared equally by ``n_intervals``
    intervals, the remainder given one by one to the outermost intervals, alternating between
    the ends (an odd remainder's last one to the middle interval when there is one), so that a
    layout and its mirror image get mirrored counts unless both the remainder is odd and the
    number of intervals even.

    Raises
    ------
    ValueError
        When there are fewer segments than intervals.
    """
    k, n = int(n_intervals), int(segments)
    if k < 1 or n < k:
        raise ValueError(f"segments = {n} is too few for {k} intervals: allowed segments >= {k}")
    base, r = divmod(n, k)
    counts = [base] * k
    order = []                       # outermost first, alternating ends: 0, k-1, 1, k-2, ...
    lo, hi = 0, k - 1
    while lo <= hi:
        order += [lo] if lo == hi else [lo, hi]
        lo, hi = lo + 1, hi - 1
    if r % 2 == 1 and k % 2 == 1:    # the odd one to the middle interval keeps the counts symmetric
        counts[k // 2] += 1
        order.remove(k // 2)
        r -= 1
    for j in order[:r]:
        counts[j] += 1
    return tuple(counts)


def _forget_other_mid_node(lay) -> None:
    """Work around the beam model's caches, keyed by ``BeamLayout.structure()``: that key leaves out
    the mid-length node, so a layout whose structure equals an earlier one's but whose mid-length
    node differs (possible when a slit sits at mid-length) would get the earlier problem's outputs
    (``x_m`` at the wrong node), from the symbolic-energy cache and from the compile cache. When
    this process built that structure with another mid-length node, both caches are emptied (the
    problems this module holds stay valid; the next compilations take seconds)."""
    from . import beam as _beam
    from .problem import clear_compile_cache

    known = getattr(_beam, "_LAYOUTS", {}).get(lay.structure())
    if known is not None and known.mid_node != lay.mid_node:
        log.info("sweep: structure %s seen with mid-length node %d, now %d: the beam caches are emptied",
                 lay.counts, known.mid_node, lay.mid_node)
        _beam._LAYOUTS.pop(lay.structure(), None)
        _beam._energy_cached.cache_clear()
        clear_compile_cache()


def _beam_problem(spec_model, mesh: str):
    """``(problem, layout, compiled)`` of a beam spec, compiled at most once per structure here."""
    from .beam import Imperfection, Slit, beam_layout, beam_model, beam_params

    slits = [Slit(sl.side, sl.z, sl.s) for sl in spec_model.slits]
    imp = None
    if spec_model.imperfection is not None:
        i = spec_model.imperfection
        imp = Imperfection(i.kind, i.magnitude, i.x_in)
    kw = dict(t=spec_model.t, segments=spec_model.segments, slits=slits, shear=spec_model.shear,
              slit_law=spec_model.slit_law, imperfection=imp, strips=spec_model.strips,
              material=spec_model.material, slit_sliding=spec_model.slit_sliding)
    natural = beam_layout(**kw)
    counts = None if mesh == "proportional" else structure_counts(len(natural.counts), spec_model.segments)
    lay = natural if counts is None else beam_layout(**kw, counts=counts)
    # the mid-length node (where x_m is measured) is part of what a compiled problem means: with a slit
    # at mid-length two orderings can share counts and slit nodes but not the mid node
    key = (mesh, lay.structure(), lay.mid_node, lay.slit_law, lay.fibre_strips)
    base = _PROBLEMS.get(key)
    if base is not None:
        return base.with_params(**beam_params(lay)), lay, False
    _forget_other_mid_node(lay)
    problem = beam_model(**kw, counts=counts).problem()
    proportional = [k for k in _PROBLEMS if k[0] == "proportional"] if mesh == "proportional" else []
    if len(proportional) >= _PROPORTIONAL_KEEP:   # only the proportional mesh's own count
        _PROBLEMS.pop(proportional[0])
    _PROBLEMS[key] = problem
    return problem, lay, True


class _PointTimeout(BaseException):
    """The per-point time limit passed (a BaseException, so that no ``except Exception`` of the
    engine swallows it)."""


@contextlib.contextmanager
def _time_limit(seconds: float | None):
    """Raise :class:`_PointTimeout` in this thread after ``seconds`` (SIGALRM: only in a process's
    main thread, as in a process pool's worker or a serial sweep; elsewhere, e.g. a Dask worker's
    thread, no limit).

    Compiled code may catch the exception (CasADi turns it into a failed IPOPT solve): the alarm
    then fires again every half second, and a block that ends after the limit, however it ends,
    raises :class:`_PointTimeout`.
    """
    if not seconds or threading.current_thread() is not threading.main_thread() or \
            not hasattr(signal, "setitimer"):
        yield
        return
    expired = []

    def alarm(signum, frame):
        expired.append(True)
        raise _PointTimeout()

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, float(seconds), 0.5)
    try:
        yield
    except BaseException:
        if expired:
            raise _PointTimeout() from None
        raise
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)
    if expired:
        raise _PointTimeout()


def evaluate_point(spec_dict: Mapping[str, Any], point: int, idx: Sequence[int], values: Sequence[float],
                   timeout: float | None = None) -> dict[str, Any]:
    """The record of one grid point (runs in a worker; never raises for a bad point).

    Parameters
    ----------
    spec_dict
        :meth:`SweepSpec.to_dict`.
    point, idx, values
        The grid point: flat index, index per axis, values.
    timeout
        Seconds after which the point is given up (``status = "timeout"``; see
        :func:`_time_limit` for where the limit applies); None: no limit.

    Returns
    -------
    dict
        One value per column of :func:`record_columns` and ``point``.
    """
    spec = SweepSpec.from_dict(spec_dict)
    rec = _empty_record(spec, point, idx, values)
    t0 = time.perf_counter()
    try:
        with _time_limit(timeout):
            _evaluate(spec, values, rec, t0)
    except _PointTimeout:
        fresh = _empty_record(spec, point, idx, values)  # nothing half-computed is kept
        fresh.update(status="timeout", message=f"stopped after the time limit of {timeout:g} s per point",
                     failures_json="[]", counts_json=rec["counts_json"], compiled=rec["compiled"],
                     seconds_build=rec["seconds_build"], seconds=time.perf_counter() - t0)
        rec = fresh
    return rec


def _evaluate(spec: SweepSpec, values, rec: dict[str, Any], t0: float) -> None:
    try:
        from .scene import BeamSpec, Scene, SceneError

        try:
            scene = Scene.from_dict(spec.scene, spec.overrides(values))
            if isinstance(scene.model, BeamSpec):
                problem, layout, compiled = _beam_problem(scene.model, spec.mesh)
                counts = layout.counts
            else:
                from . import pipeline

                _, problem = pipeline.build(scene)
                layout, counts, compiled = None, None, False
        except (SceneError, ValueError) as err:
            rec.update(status="invalid", message=str(err).splitlines()[0], failures_json="[]")
            rec["seconds_build"] = time.perf_counter() - t0
            return
        rec["counts_json"] = json.dumps(list(counts)) if counts is not None else None
        rec["compiled"] = int(compiled)
        t1 = time.perf_counter()
        rec["seconds_build"] = t1 - t0
        _analyse(spec, scene, problem, rec, layout)
        rec["seconds"] = time.perf_counter() - t1
    except Exception as err:  # noqa: BLE001 - recorded, the sweep goes on (status "error")
        log.debug("sweep point %d: %s", rec["point"], traceback.format_exc())
        rec.update(status="error", message=f"{type(err).__name__}: {err}".splitlines()[0])
        rec["failures_json"] = rec["failures_json"] or "[]"


def _analyse(spec: SweepSpec, scene, problem, rec: dict[str, Any], layout=None) -> None:
    from . import pipeline
    from .regimes import classify

    if pipeline.reads_closing_force(scene.model):
        res, problem, _ = pipeline.closing_forces(layout, problem, scene.settings(), branches=spec.branches,
                                                  scene_dict=scene.to_dict())
    else:
        res = pipeline.protocol_analysis(problem, scene.settings(), branches=spec.branches,
                                         scene_dict=scene.to_dict())
    g = res.graph
    primary = "left" if spec.branches == "left" else "right"
    regime = classify(res, primary)
    failures = list(res.failures)
    if not regime.complete:
        failures.append(f"the {primary} walk is incomplete: {regime.message}")
    rec["status"] = "ok" if not failures else "failed"
    rec["message"] = failures[0].splitlines()[0] if failures else ""
    rec["regime"] = regime.label
    rec["in_paper"] = int(regime.in_paper)
    if spec.branches == "both":
        left = classify(res, "left")
        rec["regime_left"], rec["regime_left_json"] = left.label, json.dumps(left.to_dict())
    rec["eps_b"], rec["eps_o"], rec["eps_c"], rec["hysteresis"] = (regime.eps_b, regime.eps_o, regime.eps_c,
                                                                   regime.hysteresis)
    for role in regime.slits:
        c = role.slit
        rec[f"eps_o_{c}"], rec[f"eps_c_{c}"] = role.eps_o, role.eps_c
        rec[f"opening_{c}"], rec[f"closing_{c}"] = role.opening, role.closing
    for j, e in enumerate(spec.count_at):
        rec[f"n_stable_{j}"] = g.count_at(e)
    rec["n_states"], rec["n_transitions"] = len(g.states), len(g.transitions)
    rec["regime_json"] = json.dumps(regime.to_dict())
    rec["switches_json"] = json.dumps([{"branch": c["branch"], "switches": s}
                                       for c, s in zip(res.curves, res.switches)])
    rec["failures_json"] = json.dumps(failures)


# ----------------------------------------------------------------------------- the driver
@dataclass(frozen=True)
class SweepSummary:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    store
        Path of the store.
    points
        Number of grid points.
    skipped
        Points already in the store (``resume``), not redone.
    computed
        Points computed by this call.
    statuses
        Records per status, over the whole store.
    wall
        Seconds of this call.
    busy
        Sum over the computed points of ``seconds + seconds_build`` (the workers' busy time).
    compiled
        Points of this call that compiled a structure.
    executor
        Which executor ran them.
    """

    store: Path
    points: int
    skipped: int
    computed: int
    statuses: dict[str, int]
    wall: float
    busy: float
    compiled: int
    executor: str

    @property
    def per_beam(self) -> float:
        """Wall seconds per computed point."""
        return self.wall / self.computed if self.computed else math.nan


@dataclass
class _Progress:
    total: int
    mode: str
    bar: Any = field(default=None)

    def __enter__(self):
        from tqdm import tqdm

        disable = {"on": False, "off": True}.get(self.mode)
        self.bar = tqdm(total=self.total, file=sys.stderr, disable=disable, unit="beam", desc="sweep",
                        dynamic_ncols=True, smoothing=0.05)
        return self

    def update(self, status: str) -> None:
        self.bar.update(1)

    def __exit__(self, *exc):
        self.bar.close()


def _executor(executor, workers: int | None, scheduler: str | None):
    """``(executor, owned, name)``."""
    if isinstance(executor, cf.Executor):
        return executor, False, type(executor).__name__
    if executor == "serial":
        return None, False, "serial"
    if executor == "process":
        import multiprocessing as mp

        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")  # inherited by the spawned workers
        n = workers or os.cpu_count() or 1
        return cf.ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn")), True, f"process x{n}"
    if executor == "dask":
        if not scheduler:
            raise GridError("executor = 'dask' needs scheduler = ADDRESS (e.g. tcp://127.0.0.1:8786)")
        try:
            from distributed import Client
        except ImportError:
            raise GridError("the Dask executor needs dask.distributed: pip install 'slitcont[sweep]'") from None
        client = Client(scheduler)
        return _DaskExecutor(client), True, f"dask {scheduler}"
    raise GridError(f"executor = {executor!r} is invalid: allowed {', '.join(map(repr, EXECUTORS))} or a "
                    "concurrent.futures.Executor")


class _DaskExecutor(cf.Executor):
    """A client's concurrent.futures executor that closes the client on shutdown."""

    def __init__(self, client):
        self._client = client
        self._inner = client.get_executor(pure=False)

    def submit(self, fn, /, *args, **kwargs):
        return self._inner.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False):
        self._inner.shutdown(wait=wait)
        self._client.close()


def run_sweep(spec: SweepSpec, out: str | Path, *, executor: str | cf.Executor = "process",
              workers: int | None = None, scheduler: str | None = None, resume: bool = False,
              progress: Literal["auto", "on", "off"] = "auto", timeout: float | None = None) -> SweepSummary:
    """Run (or resume) a sweep into ``out/sweep.sqlite``.

    Parameters
    ----------
    spec
        The sweep.
    out
        The sweep directory (created).
    executor
        ``"process"`` (a local process pool of ``workers`` processes, default all cores),
        ``"serial"``, ``"dask"`` (with ``scheduler``) or a :class:`concurrent.futures.Executor`
        (left running).
    workers
        Size of the process pool.
    scheduler
        Address of a Dask scheduler (``executor = "dask"``).
    resume
        Continue the sweep stored in ``out`` (it must be the same spec): finished points are not
        redone. Without it, an existing store is an error.
    progress
        A tqdm bar (rate and ETA) on stderr: ``"auto"`` on a terminal.
    timeout
        Seconds after which a point is given up and stored with ``status = "timeout"`` (in a
        process pool's workers and serially; a Dask worker runs tasks in threads, where no limit
        applies). None: no limit. A timeout depends on the machine: such records are
        run-dependent.

    Returns
    -------
    SweepSummary

    Raises
    ------
    slitcont.store.StoreError
        An existing store without ``resume``, or a store of another sweep.
    GridError
        A bad executor choice.
    """
    from .store import STORE_NAME, StoreError, SweepStore, check_same_sweep

    out = Path(out)
    columns = record_columns(spec)
    path = out / STORE_NAME
    if path.exists():
        if not resume:
            raise StoreError(f"{path} exists: resume it (--resume) or give another --out")
        store = SweepStore.open(path)
        try:
            check_same_sweep(store, spec.to_dict(), columns)
        except StoreError:
            store.close()
            raise
    else:
        out.mkdir(parents=True, exist_ok=True)
        store = SweepStore.create(path, spec.to_dict(), columns)
    t0 = time.perf_counter()
    done = store.done()
    todo = [p for p in spec.points() if p[0] not in done]
    spec_dict = spec.to_dict()
    busy, compiled = 0.0, 0
    ex, owned, name = _executor(executor, workers, scheduler) if todo else (None, False, str(executor))
    log.info("sweep: %d points, %d stored, %d to compute (%s)", spec.size, len(done), len(todo), name)
    try:
        with _Progress(len(todo), progress) as bar:
            if ex is None:
                for p in todo:
                    rec = evaluate_point(spec_dict, *p, timeout=timeout)
                    store.write(rec)
                    busy += (rec["seconds"] or 0.0) + (rec["seconds_build"] or 0.0)
                    compiled += rec["compiled"] or 0
                    bar.update(rec["status"])
            else:
                futures = [ex.submit(evaluate_point, spec_dict, *p, timeout) for p in todo]
                try:
                    for fut in cf.as_completed(futures):
                        rec = fut.result()
                        store.write(rec)
                        busy += (rec["seconds"] or 0.0) + (rec["seconds_build"] or 0.0)
                        compiled += rec["compiled"] or 0
                        bar.update(rec["status"])
                except BaseException:
                    for f in futures:
                        f.cancel()
                    raise
    finally:
        if owned and ex is not None:
            ex.shutdown(wait=False, cancel_futures=True)
        statuses: dict[str, int] = {}
        for (s,) in store._con.execute("SELECT status FROM points"):
            statuses[s] = statuses.get(s, 0) + 1
        store.close()
    return SweepSummary(store=path, points=spec.size, skipped=len(done), computed=len(todo), statuses=statuses,
                        wall=time.perf_counter() - t0, busy=busy, compiled=compiled, executor=name)
