"""Critical strains as functions of a second parameter, with the codimension-two points.

:func:`critical_curves` explores the one-parameter diagram at one value of the
varied parameter, takes its critical points -- the branch point of the closed
branch (``eps_b``), the slit openings (``eps_o``) and the folds of open branches
(``eps_c``; inadmissible ones too, since they may become admissible as the
parameter changes) -- and continues each in the varied parameter with
:mod:`slitcont.twoparam`. JSON: ``{"schema": "slitcont.critical-curves",
"version": 1, ...}`` (``slitcont/schemas/critical-curves.schema.json``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ._jsonio import check_critical, critical_nullable, dump_json, read_json
from .explore import explore
from .twoparam import CriticalCurve, critical_curve

__all__ = ["CriticalCurves", "critical_curves", "critical_sweep", "CriticalFormatError"]

SCHEMA_NAME = "slitcont.critical-curves"
SCHEMA_VERSION = 1


class CriticalFormatError(ValueError):
    """A critical-curves JSON document is malformed or of another schema/version."""


@dataclass
class CriticalCurves:
    """The critical-strain curves of a scene and the codimension-two points on them."""

    varied: str
    scene_key: str | None
    value_range: tuple[float, float]
    curves: list[dict]
    codim2: list[dict]
    scene: dict | None = None
    failures: list[str] = field(default_factory=list)
    crossings: list[dict] = field(default_factory=list)

    def curve(self, label: str) -> dict:
        found = [c for c in self.curves if c["label"] == label]
        if not found:
            raise KeyError(f"no curve {label!r}; curves: {', '.join(c['label'] for c in self.curves)}")
        return found[0]

    def to_dict(self) -> dict:
        return {"schema": SCHEMA_NAME, "version": SCHEMA_VERSION, "scene": self.scene,
                "varied": self.varied, "scene_key": self.scene_key, "range": list(self.value_range),
                "curves": self.curves, "codim2": self.codim2, "crossings": self.crossings,
                "failures": self.failures}

    def to_json(self, path=None) -> str:
        """JSON text (written to ``path`` when given); only what :meth:`from_json` reads back.

        The document is checked as :meth:`from_dict` checks it (schema and consistency): a
        non-finite number or mismatched curve arrays raise :class:`CriticalFormatError`.
        """
        text = dump_json(self.to_dict(), what="the critical curves", error=CriticalFormatError,
                         check=CriticalCurves.from_dict, nullable=critical_nullable)
        if path is not None:
            Path(path).write_text(text)
        return text

    @classmethod
    def from_dict(cls, data) -> "CriticalCurves":
        import jsonschema

        if not isinstance(data, dict) or data.get("schema") != SCHEMA_NAME:
            raise CriticalFormatError(f"not a {SCHEMA_NAME} document")
        if data.get("version") != SCHEMA_VERSION:
            raise CriticalFormatError(f"version is {data.get('version')!r}; this slitcont reads version "
                                      f"{SCHEMA_VERSION}")
        schema = json.loads(resources.files("slitcont").joinpath(
            "schemas/critical-curves.schema.json").read_text())
        try:
            jsonschema.validate(data, schema)
        except jsonschema.ValidationError as err:
            where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
            raise CriticalFormatError(f"critical curves do not match their schema at {where}: "
                                      f"{err.message}") from None
        check_critical(data, CriticalFormatError)
        return cls(varied=data["varied"], scene_key=data["scene_key"], value_range=tuple(data["range"]),
                   curves=data["curves"], codim2=data["codim2"], scene=data["scene"],
                   failures=list(data["failures"]), crossings=data["crossings"])

    @classmethod
    def from_json(cls, text_or_path) -> "CriticalCurves":
        """Load from JSON text (a string starting with ``{``) or a file path."""
        return cls.from_dict(read_json(text_or_path, CriticalFormatError))


def _dedupe_points(points, tol=1e-7):
    out = []
    for sp_, mode in points:
        if any(o.kind == sp_.kind and abs(o.param - sp_.param) <= tol and
               np.max(np.abs(o.state - sp_.state)) <= 1e-6 for o, _ in out):
            continue
        out.append((sp_, mode))
    return out


def critical_curves(scene, varied_key: str, value_range: tuple[float, float],
                    settings=None) -> CriticalCurves:
    """Trace eps_b, eps_o and eps_c of a scene against the fixed parameter set by ``varied_key``.

    Parameters
    ----------
    scene
        A :class:`slitcont.scene.Scene` (or anything with ``build_model()``,
        ``settings()`` and ``to_dict()``).
    varied_key
        The dotted scene key, e.g. ``"model.kappa_theta"``. Keys the model compiles as
        one parameter (``Model.scene_keys``) are continued; any other numeric key (e.g.
        ``model.slits.0.s`` of a beam, which sets several compiled constants) falls
        back to :func:`critical_sweep`.
    value_range
        ``(lo, hi)`` of the varied parameter.
    settings
        Continuation settings for the one-parameter diagram and the curves (default
        ``scene.settings()``); ``max_steps`` bounds each curve.
    """
    lo, hi = (float(v) for v in value_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"--vary range {lo}:{hi} is invalid: allowed lo < hi, both finite")
    model = scene.build_model()
    if varied_key not in model.scene_keys:
        return critical_sweep(scene, varied_key, (lo, hi))
    name = model.scene_keys[varied_key]
    problem = model.problem()
    current = problem.params[name]
    start = min(max(current, lo), hi)
    if start != current:
        problem = problem.with_params(**{name: start})
    st = settings if settings is not None else scene.settings()
    ex = explore(problem, np.zeros(problem.n), st.p_min, st)
    points = []
    for br in ex.branches:
        for sp_ in br.special_points:
            if sp_.kind == "branch_point" and sp_.admissible and not br.mode:
                points.append((sp_, br.mode))
            elif sp_.kind == "slit_opening" and sp_.admissible:
                points.append((sp_, br.mode))
            elif sp_.kind == "fold" and br.mode:
                points.append((sp_, br.mode))
    points = _dedupe_points(points)
    curves: list[CriticalCurve] = []
    failures = list(ex.failures)
    for sp_, mode in points:
        try:
            curves.append(critical_curve(problem, sp_, mode, name, (lo, hi), st))
        except (ValueError, RuntimeError, np.linalg.LinAlgError) as err:
            failures.append(f"the curve of the {sp_.kind} at eps = {sp_.param:.10g} failed: {err}")
    codim2: list[dict] = []
    for k, c in enumerate(curves):
        for p in c.codim2:
            if p.kind == "fold_of_curve":
                continue
            if any(d["kind"] == p.kind and abs(d["value"] - p.value) < 1e-7 for d in codim2):
                continue
            codim2.append({"kind": p.kind, "value": p.value, "eps": p.eps, "curve": k,
                           "label": c.label, "status": p.status})
    out = []
    for c in curves:
        d = c.to_dict()
        d.pop("mode")
        d["open_slits"] = [list(problem.unilateral).index(i) for i in c.mode]
        if c.coordinate is not None:
            d["coordinate"] = list(problem.unilateral).index(c.coordinate)
        out.append(d)
    return CriticalCurves(varied=name, scene_key=varied_key, value_range=(lo, hi), curves=out,
                          codim2=codim2, scene=scene.to_dict(), failures=failures,
                          crossings=_crossings(out, curves))


def _crossings(curves: list[dict], objects: list[CriticalCurve]) -> list[dict]:
    """Where two admissible critical-strain curves cross (e.g. eps_c = eps_b: below it the open
    state survives unloading past the buckling strain), bracketed between curve points and
    located by Brent's method on the exactly solved difference (to 1e-12 in the parameter)."""
    from scipy.optimize import brentq

    out = []
    for a in range(len(curves)):
        for b in range(a + 1, len(curves)):
            ca, cb = curves[a], curves[b]
            va, ea = np.asarray(ca["values"]), np.asarray(ca["eps"])
            vb, eb = np.asarray(cb["values"]), np.asarray(cb["eps"])
            order = np.argsort(vb)
            if len(vb) < 2 or np.any(np.diff(vb[order]) <= 0):
                continue
            d = ea - np.interp(va, vb[order], eb[order], left=np.nan, right=np.nan)
            for i in range(len(d) - 1):
                if not (np.isfinite(d[i]) and np.isfinite(d[i + 1])) or d[i] * d[i + 1] > 0 or d[i] == d[i + 1]:
                    continue
                if not (ca["admissible"][i] and ca["admissible"][i + 1]):
                    continue
                oa, ob = objects[a], objects[b]
                diff = lambda mu: oa.solve_at(mu) - ob.solve_at(mu)  # noqa: E731
                try:
                    v = float(brentq(diff, va[i], va[i + 1], xtol=1e-12))
                    e = oa.solve_at(v)
                    status = "converged" if math.isfinite(e) else "interpolated"
                except (ValueError, RuntimeError):
                    status = "interpolated"
                if status == "interpolated":
                    # the exact solves failed: the crossing of the two polylines, flagged as such
                    w = d[i] / (d[i] - d[i + 1])
                    v = float(va[i] + w * (va[i + 1] - va[i]))
                    e = float(ea[i] + w * (ea[i + 1] - ea[i]))
                out.append({"kind": "crossing", "labels": [ca["label"], cb["label"]], "value": v,
                            "eps": float(e), "status": status, "bracket": [float(va[i]), float(va[i + 1])]})
    return out


def _strains_at(scene, key: str, value: float, failures: list[str] | None = None) -> dict[str, list[float]]:
    """The critical strains of the scene with ``key = value``; the graph's failures (and any
    critical point located only as a guess) are appended to ``failures``."""
    from .pipeline import bifurcation_graph

    s = type(scene).from_dict(scene.to_dict(), overrides=[f"{key}={value!r}"])
    g = bifurcation_graph(s, deflation=False)
    strains = g.critical_strains()
    if failures is not None:
        failures.extend(f"{key} = {value:.10g}: {f}" for f in g.failures)
        failures.extend(f"{key} = {value:.10g}: {u['label']} at eps ~ {u['eps']:.10g} was not located "
                        "(a guess, left out)" for u in strains.get("unlocated", []))
    return strains


def critical_sweep(scene, varied_key: str, value_range: tuple[float, float], samples: int = 9,
                   bisections: int = 10, crossing_tol: float = 1e-7) -> CriticalCurves:
    """Critical strains against a scene key by one-parameter diagrams at ``samples`` values.

    For keys that are not one compiled parameter (a slit's depth or position in the beam,
    which set several derived constants). At each value: eps_b (the first branch point),
    eps_o (the last opening before snapping, or the smooth opening) and eps_c (the lowest
    fold of an open branch). Where snapping appears or disappears between samples, the
    boundary (``fold_meets_event``) is bisected ``bisections`` times and reported with status
    ``guess`` and its remaining bracket, since a sweep does not locate it exactly (eps_o - eps_c
    vanishes there without changing sign); every diagram of the bisection is a point of the
    curves, so eps_c starts within the bracket of where snapping begins. Where eps_c crosses
    eps_b (below it the open state survives unloading past buckling), the crossing is located
    by Brent's method on ``eps_c - eps_b`` to ``crossing_tol`` in the key (status
    ``converged``), or, if a diagram inside the bracket has no eps_c, reported as the crossing
    of the sampled polylines (status ``interpolated``).
    """
    from scipy.optimize import brentq

    lo, hi = value_range
    values = np.linspace(lo, hi, samples)
    failures: list[str] = []
    rows: dict[float, dict] = {}

    def at(v: float) -> dict:
        v = float(v)
        if v not in rows:
            rows[v] = _strains_at(scene, varied_key, v, failures)
        return rows[v]

    def snaps(r):
        return bool(r["eps_c"])

    picks = (("eps_b", lambda r: r["eps_b"][0] if r["eps_b"] else None),
             ("eps_o", lambda r: max(r["eps_o"]) if r["eps_o"] else None),
             ("eps_c", lambda r: min(r["eps_c"]) if r["eps_c"] else None))
    sampled = [at(v) for v in values]
    codim2 = []
    for k in range(samples - 1):
        a, b = float(values[k]), float(values[k + 1])
        if snaps(sampled[k]) == snaps(sampled[k + 1]):
            continue
        sa = snaps(sampled[k])
        for _ in range(bisections):
            mid = 0.5 * (a + b)
            if snaps(at(mid)) == sa:
                a = mid
            else:
                b = mid
        r = at(0.5 * (a + b))
        e = max(r["eps_o"]) if r["eps_o"] else float("nan")
        codim2.append({"kind": "fold_meets_event", "value": 0.5 * (a + b), "eps": e, "curve": 1,
                       "label": "eps_o", "status": "guess", "bracket": [a, b]})
    crossings = []
    for k in range(samples - 1):
        a, b = float(values[k]), float(values[k + 1])
        ra, rb = sampled[k], sampled[k + 1]
        if not (snaps(ra) and snaps(rb) and ra["eps_b"] and rb["eps_b"]):
            continue
        da, db = min(ra["eps_c"]) - ra["eps_b"][0], min(rb["eps_c"]) - rb["eps_b"][0]
        if da * db > 0 or da == db:
            continue

        def gap(v):
            r = at(v)
            if not (r["eps_c"] and r["eps_b"]):
                raise ValueError(f"no eps_c or eps_b at {varied_key} = {v:.10g}")
            return min(r["eps_c"]) - r["eps_b"][0]

        try:
            v = float(brentq(gap, a, b, xtol=crossing_tol))
            e, status = at(v)["eps_b"][0], "converged"
        except (ValueError, RuntimeError):
            w = da / (da - db)
            v = a + w * (b - a)
            e = ra["eps_b"][0] + w * (rb["eps_b"][0] - ra["eps_b"][0])
            status = "interpolated"
        crossings.append({"kind": "crossing", "labels": ["eps_b", "eps_c"], "value": v, "eps": float(e),
                          "status": status, "bracket": [a, b]})
    order = sorted(rows)
    curves = []
    for label, pick in picks:
        pts = [(v, pick(rows[v])) for v in order if pick(rows[v]) is not None]
        curves.append({"kind": "sweep", "label": label, "varied": varied_key,
                       "values": [v for v, _ in pts], "eps": [float(e) for _, e in pts],
                       "open_slits": [], "coordinate": None, "status": "sweep",
                       "message": f"{samples} one-parameter diagrams and {len(rows) - samples} more "
                                  "locating the snapping onset and the crossings",
                       "admissible": [True] * len(pts), "codim2": []})
    return CriticalCurves(varied=varied_key, scene_key=varied_key, value_range=(lo, hi), curves=curves,
                          codim2=codim2, scene=scene.to_dict(), failures=failures, crossings=crossings)
