"""The one driver: scene -> model -> problem -> analysis -> documents -> files.

Every entry point (the CLI, the Python API, the sweeps, the notebooks) goes
through here, with the same defaults:

- :func:`build`: the scene's model (through the model registry) and its compiled
  problem (compiled once per structure, then moved to the scene's parameters);
- :func:`full_analysis`: every branch in the strain window -- continuation from
  the rest state with branch and mode switching (:func:`slitcont.explore.explore`)
  and, for models with few unilateral coordinates, deflated continuation for
  branches no path reaches -- the bifurcation graph, and the transition graph
  built from it (:func:`slitcont.hysteron.transition_graph`);
- :func:`protocol_analysis`: only what a slow compression and decompression
  visits (:func:`slitcont.quasistatic.protocol_analysis`);
- :func:`analyse`: the scene's analysis (``protocol.analysis``, or as asked),
  returning a :class:`Result` of documents only;
- :func:`write`: the documents as files and pictures.

The results modules (:mod:`slitcont.graph`, :mod:`slitcont.transition_graph`,
:mod:`slitcont.critical`) compute nothing; the views (:mod:`slitcont.plot`,
:mod:`slitcont.hysteron_plot`) only draw.
"""

from __future__ import annotations

import contextlib
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal

import numpy as np

# the deflation limit and each analysis's files: in a module without imports, read by the CLI too
from ._outputs import AUTO_DEFLATION_LIMIT, OUTPUTS

__all__ = ["ANALYSES", "AUTO_DEFLATION_LIMIT", "Result", "build", "full_analysis", "protocol_analysis",
           "closing_forces", "reads_closing_force", "analyse", "write", "outputs_of", "discover", "bifurcation_graph"]

log = logging.getLogger("slitcont")

ANALYSES = ("full", "protocol")


def outputs_of(analysis: str, panels: bool = False) -> list[str]:
    """The file names :func:`write` produces for ``analysis``."""
    return [n for n, _ in OUTPUTS[analysis] if n != "diagram_panels.png" or panels]


@contextlib.contextmanager
def _no_stage(name: str):
    yield


@dataclass
class Result:
    """The documents of one analysed scene.

    Attributes
    ----------
    scene
        The :class:`slitcont.scene.Scene`.
    analysis
        ``"full"`` or ``"protocol"``.
    model, problem
        The model and its compiled problem.
    transitions
        The :class:`~slitcont.transition_graph.TransitionGraph` (restricted to what was visited
        for the protocol analysis).
    graph, exploration
        The bifurcation graph and the exploration behind it (full analysis only).
    protocol
        The :class:`~slitcont.quasistatic.ProtocolResult` (protocol analysis only).
    failures
        Everything that failed, from every stage (never dropped).
    timings
        Seconds per stage.
    """

    scene: Any
    analysis: str
    model: Any
    problem: Any
    transitions: Any
    graph: Any = None
    exploration: Any = None
    protocol: Any = None
    failures: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)


def build(scene, stage: Callable | None = None):
    """``(model, problem)`` of a scene: the model from the registry, its problem compiled (or
    taken from the compile cache and moved to the scene's parameters)."""
    stage = stage or _no_stage
    with stage("build the model"):
        model = scene.build_model()
    with stage("compile the problem"):
        problem = model.problem()
    return model, problem


def discover(problem, settings, *, deflation: bool | Any = True, grid: int = 21, seeds=None, u0=None):
    """Every branch in the settings' window: ``(Exploration, discovery record)``.

    Continuation from the rest state (``u0``, default zeros) at ``p_min`` with branch and mode
    switching; with ``deflation`` (True or :class:`~slitcont.deflation.DeflationSettings`) also
    the branches deflated continuation discovers on ``grid`` strains (``seeds``: guesses,
    default the rest state; the point reflection of every known solution is always tried).
    """
    from .deflation import DeflationSettings, deflated_continuation
    from .explore import explore

    lo, hi = settings.p_min, settings.p_max
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise ValueError(f"the strain window [{lo}, {hi}] must be finite: give settings with p_min and p_max")
    if not (isinstance(grid, int) and grid >= 1):
        raise ValueError(f"grid = {grid!r} is invalid: allowed an integer >= 1 (strains searched by deflation)")
    rest = np.zeros(problem.n) if u0 is None else problem.check_state(u0, "u0")
    ex = explore(problem, rest, lo, settings)
    discovery: dict = {"method": "continuation"}
    if deflation:
        dset = deflation if isinstance(deflation, DeflationSettings) else DeflationSettings()
        uni = list(problem.unilateral)
        grid_values = np.linspace(lo, hi, grid + 1)[1:]
        dc = deflated_continuation(problem, grid_values, seeds if seeds is not None else [rest], settings, dset,
                                   known=ex, reflect=True)
        ex = dc.exploration
        discovery = {"method": "continuation+deflation", "grid": dc.grid,
                     "deflation": {k: getattr(dset, k) for k in dset.__dataclass_fields__},
                     "modes_searched": [[uni.index(i) for i in m] for m in dc.modes_searched],
                     "discoveries": [{"eps": s.param, "open_slits": [uni.index(i) for i in s.mode],
                                      "state": s.state.tolist(), "admissible": s.admissible}
                                     for s in dc.discoveries]}
    return ex, discovery


def bifurcation_graph(problem_or_scene, eps_range=None, settings=None, *, deflation=True, grid: int = 21,
                      seeds=None, u0=None, observable: str | None = None):
    """The complete bifurcation graph in a strain window: continuation plus deflated discovery.

    ``problem_or_scene``: a compiled problem or a :class:`slitcont.scene.Scene` (its window and
    numerics then set the settings); ``eps_range`` replaces the window; ``deflation`` False: only
    the branches reachable from the rest state. The graph's ``exploration`` attribute holds the
    branches with full states (not serialised).
    """
    from .graph import BifurcationGraph
    from .scene import Scene
    from .settings import ContinuationSettings

    scene_dict = None
    if isinstance(problem_or_scene, Scene):
        _, problem = build(problem_or_scene)
        base = settings if settings is not None else problem_or_scene.settings()
        scene_dict = problem_or_scene.to_dict()
    else:
        problem = problem_or_scene
        base = settings if settings is not None else ContinuationSettings()
    if eps_range is not None:
        lo, hi = (float(v) for v in eps_range)
        base = base.replace(p_min=lo, p_max=hi)
    ex, discovery = discover(problem, base, deflation=deflation, grid=grid, seeds=seeds, u0=u0)
    graph = BifurcationGraph.from_exploration(ex, observable=observable, scene=scene_dict, discovery=discovery)
    graph.exploration = ex
    return graph


def _deflation_choice(problem, deflation) -> tuple[bool, str | None]:
    if deflation == "auto":
        n_uni = len(problem.unilateral)
        if n_uni <= AUTO_DEFLATION_LIMIT:
            return True, None
        return False, (f"deflation skipped: {n_uni} unilateral coordinates > {AUTO_DEFLATION_LIMIT} "
                       "(its mode search would take minutes); use --deflation on to run it")
    return deflation in (True, "on"), None


def full_analysis(problem, settings, *, deflation: str | bool = "auto", grid: int = 21, scene_dict=None,
                  stage: Callable | None = None, u0=None, seeds=None, observable: str | None = None):
    """``(BifurcationGraph, Exploration, TransitionGraph)``: every branch in the window, its graph and
    the transition graph built from them."""
    from .graph import BifurcationGraph
    from .hysteron import transition_graph

    stage = stage or _no_stage
    on, skipped = _deflation_choice(problem, deflation)
    with stage("continuation and deflation" if on else "continuation"):
        ex, discovery = discover(problem, settings, deflation=on, grid=grid, seeds=seeds, u0=u0)
    if skipped:
        discovery["deflation_skipped"] = skipped
    with stage("bifurcation graph"):
        graph = BifurcationGraph.from_exploration(ex, observable=observable, scene=scene_dict,
                                                  discovery=discovery)
    with stage("transition graph"):
        tg = transition_graph(problem, (settings.p_min, settings.p_max), settings, graph=graph,
                              exploration=ex, scene=scene_dict)
    return graph, ex, tg


def protocol_analysis(problem, settings, *, branches: str = "both", scene_dict=None,
                      stage: Callable | None = None, u0=None, reuse=None):
    """The :class:`~slitcont.quasistatic.ProtocolResult` of a slow compression and decompression over
    the settings' window (``reuse``: walks of an earlier one, as for
    :func:`slitcont.quasistatic.protocol_analysis`)."""
    from .quasistatic import protocol_analysis as _protocol

    stage = stage or _no_stage
    with stage("protocol analysis"):
        return _protocol(problem, (settings.p_min, settings.p_max), settings, branches=branches,
                         scene=scene_dict, u0=u0, reuse=reuse)


def reads_closing_force(model_spec) -> bool:
    """Whether a scene's model reads the continuum slit law at each slit's closing force
    (``model.slit_force = "closing"``: the analysis is :func:`closing_forces`'s fixed point)."""
    return getattr(model_spec, "slit_force", "buckling") == "closing"


#: The closing-force fixed point (:func:`closing_forces`): at most this many protocol analyses, and
#: converged when every slit's force changes by at most ``CLOSING_FORCE_TOL`` (units of ``EA``).
CLOSING_FORCE_RUNS = 6
CLOSING_FORCE_TOL = 1e-4


def _closing_switch_forces(res, n_slits: int) -> list[float | None]:
    """Per slit, the compressive force on the state it leaves where that slit closes going down (from
    fully open to not fully open, or from partly open to shut): the first such switch over the walks
    in order (None: the slit never closes)."""
    by_label = {st.label: st for st in res.graph.states}

    def closes(src, tgt, c):
        if c in src.open_slits and c not in tgt.open_slits:
            return True
        return bool(src.open_fraction and tgt.open_fraction and src.open_fraction[c][1] > 0
                    and tgt.open_fraction[c][1] == 0)

    out: list[float | None] = [None] * n_slits
    for walk in res.switches:
        for sw in walk:
            if sw["drive"] != "down":
                continue
            src, tgt = by_label[sw["from"]], by_label[sw["to"]]
            for c in range(n_slits):
                if out[c] is None and closes(src, tgt, c):
                    out[c] = float(sw["outputs"]["axial_force"])
    return out


def closing_forces(layout, problem, settings, *, branches: str = "both", scene_dict=None,
                   stage: Callable | None = None, reuse_walks: bool = True):
    """The continuum slit law read at each slit's closing force: ``(ProtocolResult, problem, record)``.

    ``layout`` is the beam's :class:`~slitcont.beam.BeamLayout` and ``problem`` its compiled problem.

    A fixed point of protocol analyses (``model.slit_force = "closing"``, docs/beam.md): the first at
    the beam's buckling force; each next one with every slit's law read at the compressive force the
    last one carried on the open state where that slit closes going down (a slit that never closes
    keeps the buckling force). After two runs a slit's force is updated by the secant of
    ``f(P) - P`` (the map contracts by 0.02-0.35 per run on the measured beams, so the secant lands
    next to the fixed point). Converged when no force changes by more than
    :data:`CLOSING_FORCE_TOL`; the returned analysis and problem are the last run's, at the forces
    it was run with. ``record``: ``{"slit_force": "closing", "forces", "runs", "converged"}``, the
    forces of every run. A force outside the cells' range or no convergence in
    :data:`CLOSING_FORCE_RUNS` runs is a failure of the returned analysis (it is not clamped).

    A walk of the first run on which no slit ever opened (``walks_on_bounds``: every strip closed all
    along, no landing) is the same at any forces (a closed slit is the intact hinge, whatever its
    law's stiffness), so with ``reuse_walks`` the next runs take it as it is instead of walking it
    again (``record["reused_walks"]``: their branch choices).
    """
    from .beam import CONTINUUM_FORCES, beam_params

    n = len(layout.slits)
    P: list[float | None] = [None] * n
    runs: list[dict[str, Any]] = []
    prev = None          # (P, f) of the run before, for the secant
    prob = problem
    kept: dict = {}      # the first run's walks on which no slit opened
    while True:
        res = protocol_analysis(prob, settings, branches=branches, scene_dict=scene_dict, stage=stage, reuse=kept)
        if reuse_walks and not runs:
            kept = res.walks_on_bounds()
        f = _closing_switch_forces(res, n)
        runs.append({"forces": list(P), "closing_forces": list(f)})
        converged = all((a is None and b is None) or (a is not None and b is not None
                                                      and abs(a - b) <= CLOSING_FORCE_TOL)
                        for a, b in zip(P, f))
        if converged:
            break
        if res.failures:
            res.failures.append(f"the closing-force fixed point stopped at its protocol analysis {len(runs)}, "
                                f"which failed (forces of that analysis: {P})")
            break
        if len(runs) >= CLOSING_FORCE_RUNS:
            res.failures.append(f"the closing-force fixed point did not converge in {CLOSING_FORCE_RUNS} "
                                f"protocol analyses (forces of the last: {P}, closing forces: {f})")
            break
        new: list[float | None] = []
        for c in range(n):
            x = f[c]
            if x is not None and P[c] is not None and prev is not None and prev[0][c] is not None \
                    and prev[1][c] is not None:
                g0, g1 = prev[1][c] - prev[0][c], f[c] - P[c]
                if g1 != g0:
                    sec = P[c] - g1 * (P[c] - prev[0][c]) / (g1 - g0)
                    lo, hi = sorted((P[c], f[c]))
                    # the secant where it stays near the last step (else the plain update)
                    if lo - abs(hi - lo) <= sec <= hi + abs(hi - lo):
                        x = sec
            new.append(x)
        bad = [(c, x) for c, x in enumerate(new)
               if x is not None and not CONTINUUM_FORCES[0] <= x <= CONTINUUM_FORCES[-1]]
        if bad:
            c, x = bad[0]
            res.failures.append(f"slit {c}'s closing force {x:.6g} EA is outside the continuum cells' forces "
                                f"[{CONTINUUM_FORCES[0]:g}, {CONTINUUM_FORCES[-1]:g}]: its law cannot be read there "
                                "(the analysis is the last run's, at the forces it was run with)")
            break
        prev = (P, f)
        P = new
        prob = problem.with_params(**beam_params(layout, slit_forces=P))
    record = {"slit_force": "closing", "forces": list(P), "runs": runs, "converged": converged,
              "reused_walks": sorted(kept) if len(runs) > 1 else []}
    res.graph.method["slit_force"] = record
    return res, prob, record


def analyse(scene, analysis: Literal["full", "protocol"] | None = None, *, deflation: str | bool = "auto",
            grid: int = 21, branches: str | None = None, stage: Callable | None = None) -> Result:
    """Analyse a scene: its ``protocol.analysis`` (or ``analysis``) on its window and settings."""
    analysis = analysis or scene.protocol.analysis
    if analysis not in ANALYSES:
        raise ValueError(f"analysis = {analysis!r} is invalid: allowed {', '.join(map(repr, ANALYSES))}")
    timings: dict[str, float] = {}
    outer = stage or _no_stage

    @contextlib.contextmanager
    def timed(name: str):
        t0 = time.perf_counter()
        with outer(name):
            yield
        timings[name] = time.perf_counter() - t0

    model, problem = build(scene, timed)
    settings = scene.settings()
    closing = reads_closing_force(scene.model)
    if closing:
        with timed("closing-force fixed point"):
            res, problem, record = closing_forces(model.layout, problem, settings,
                                                  branches=branches or scene.protocol.branches,
                                                  scene_dict=scene.to_dict())
        if analysis == "protocol":
            return Result(scene, "protocol", model, problem, res.graph, protocol=res, failures=list(res.failures),
                          timings=timings)
        if res.failures:   # the full analysis at forces that are not the fixed point would be silently wrong
            return Result(scene, "protocol", model, problem, res.graph, protocol=res,
                          failures=list(res.failures) + ["the full analysis was not run: the closing-force "
                                                         "fixed point failed"], timings=timings)
    if analysis == "full":
        graph, ex, tg = full_analysis(problem, settings, deflation=deflation, grid=grid,
                                      scene_dict=scene.to_dict(), stage=timed)
        failures = list(graph.failures) + [f for f in tg.failures if f not in graph.failures]
        if closing:
            tg.method["slit_force"] = record
        return Result(scene, "full", model, problem, tg, graph=graph, exploration=ex, failures=failures,
                      timings=timings)
    res = protocol_analysis(problem, settings, branches=branches or scene.protocol.branches,
                            scene_dict=scene.to_dict(), stage=timed)
    return Result(scene, "protocol", model, problem, res.graph, protocol=res, failures=list(res.failures),
                  timings=timings)


def write(result: Result, out: str | Path, *, dpi: int = 150, panels: bool = False,
          hide_inadmissible: bool = False, stage: Callable | None = None) -> list[Path]:
    """Write the documents and pictures of ``result`` into ``out`` (see :data:`OUTPUTS`)."""
    from .hysteron_plot import transitions_figure
    from .plot import new_axes, plot_diagram

    stage = stage or _no_stage
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    name = result.scene.name
    written = []
    with stage("pictures"):
        if result.analysis == "full":
            result.graph.to_json(out / "bifurcation.json")
            fig, ax = new_axes()
            plot_diagram(result.graph, ax=ax, show_inadmissible=not hide_inadmissible,
                         title=f"{name}: bifurcation diagram")
            fig.savefig(out / "diagram.png", dpi=dpi)
            written += [out / "bifurcation.json", out / "diagram.png"]
        result.transitions.to_json(out / "transitions.json")
        transitions_figure(result.transitions, graph=result.graph,
                           title=f"{name}: states and transitions").savefig(out / "transitions.png", dpi=dpi)
        written += [out / "transitions.json", out / "transitions.png"]
        if result.analysis == "full" and panels:
            from .plot import plot_constrained_free

            plot_constrained_free(result.graph).savefig(out / "diagram_panels.png", dpi=dpi)
            written.append(out / "diagram_panels.png")
        if result.analysis == "protocol":
            from .plot import plot_protocol

            doc = protocol_document(result)
            (out / "protocol.json").write_text(json.dumps(doc))
            plot_protocol(doc, title=f"{name}: slow compression and decompression").savefig(
                out / "protocol.png", dpi=dpi)
            written += [out / "protocol.json", out / "protocol.png"]
    return written


PROTOCOL_SCHEMA = "slitcont.protocol-curves"


def protocol_document(result: Result) -> dict:
    """The protocol analysis's curves and switches as a JSON document."""
    from ._jsonio import plain

    res = result.protocol
    return plain({"schema": PROTOCOL_SCHEMA, "version": 1, "scene": result.scene.to_dict(),
                  "eps_range": res.graph.eps_range, "observable": res.graph.observable,
                  "curves": res.curves, "switches": res.switches, "failures": res.failures,
                  "labels": {s.id: s.label for s in res.graph.states}})
