"""Continuation in two parameters: curves of folds, branch points and unilateral events.

A critical point of the one-parameter problem ``F(q, p; mu) = 0`` (``p`` the
continuation parameter, ``mu`` one of the fixed parameters) is continued in
``mu`` by the pseudo-arclength engine, applied to an augmented system in the
unknowns ``Y = (q_free, p)``:

- **singular points** (folds; branch points that persist by symmetry, such as
  the pitchfork of a straight beam), by Govaerts' minimally augmented system

      F(q, p; mu) = 0,   g(q, p; mu) = 0,   [[F_q, b], [c^T, 0]] [v; g] = [0; 1],

  with ``g_z = -w^T (F_q)_z v`` (``w`` from the transposed system), exact from
  CasADi. ``b`` and ``c`` are the left and right null vectors at the start,
  refreshed every ``refresh`` steps;
- **unilateral events** (a closed coordinate ``i`` with ``lambda_i = F_i = 0``:
  where the branches of two modes meet) by ``F_free = 0, F_i = 0``.

Codimension-two points are zeros of test functions along the curves, located
like every special point (to ``location_tol``):

- on a fold curve, each open unilateral coordinate ``q_i`` (``open:NAME``): the
  fold meets the event where ``q_i`` opens, i.e. the boundary between a smooth
  opening (a kink) and snapping; and the normal-form coefficient
  ``a = w^T F_qq[v, v]`` (``quadratic``): a zero is a **cusp**;
- on an event curve, ``dp/dq_i`` of the neighbouring mode's branch at the event
  (``open_slope``): positive, the coordinate opens smoothly as ``p`` grows;
  negative, the open branch leaves backwards (snapping); zero, the open branch
  folds at the event (the same codimension-two point).

References
----------
Govaerts, W. (2000), Numerical Methods for Bifurcations of Dynamical
Equilibria, SIAM, ch. 4 (minimally augmented systems); Kuznetsov, Y. A.,
Elements of Applied Bifurcation Theory, sec. 10.2 (fold curves, cusps).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ._linalg import factor, null_vector
from ._modes import ModeSystem
from .branch import Branch, SpecialPoint
from .continuation import PALC, continuation
from .problem import ProblemError
from .settings import ContinuationSettings

__all__ = ["CriticalCurve", "Codim2Point", "fold_curve", "event_curve", "critical_curve"]


class _Augmented:
    """An augmented system as a :class:`slitcont.interface.Problem` (a residual problem)."""

    is_gradient = False
    stability = "unknown"
    supports_parametric = False
    unilateral: tuple[int, ...] = ()
    unilateral_groups: tuple[int, ...] = ()
    bounds: dict = {}
    output_bounds: dict = {}
    test_names: tuple[str, ...] = ()

    def __init__(self, problem, mode, param_name: str, q0, p0, param_weight: float):
        if param_name not in problem.param_names:
            raise ProblemError(f"{param_name!r} is not a fixed parameter of the problem; parameters: "
                               f"{', '.join(problem.param_names)}")
        self.base = problem
        self.j = problem.param_names.index(param_name)
        self.k = problem.param_values
        self.sys = ModeSystem(problem, mode, param_weight)
        self.par = problem.parametric()
        self.n = self.sys.nf + 1
        self.coord_names = tuple(problem.coord_names[i] for i in self.sys.free) + (problem.param_name,)
        self.param_name = param_name
        self.param_names = ()
        self.output_names = ("eps",) + tuple(problem.output_names)
        self.hess_rows = self.sys.b_indices
        self.hess_colptr = self.sys.b_indptr
        self.key = f"augmented:{problem.key}:{param_name}:{tuple(mode)}"
        cs = np.asarray(problem.coordinate_scale)[self.sys.free]
        rs = np.asarray(problem.residual_scale)[self.sys.free]
        self.coordinate_scale = np.append(cs, 1.0)
        self.residual_scale = np.append(rs, 1.0)

    # the problem interface -------------------------------------------------------------
    def _k(self, mu):
        k = self.k.copy()
        k[self.j] = mu
        return k

    def split(self, Y):
        return self.sys.embed(np.asarray(Y[:-1], float)), float(Y[-1])

    def check_state(self, q, name="u0"):
        a = np.asarray(q, dtype=float)
        if a.shape != (self.n,) or not np.all(np.isfinite(a)):
            raise ProblemError(f"{name} must be {self.n} finite numbers")
        return a

    check_param = staticmethod(lambda p, name="p0": float(p))

    def energy(self, Y, mu) -> float:
        return float("nan")

    def test_values(self, Y, mu) -> np.ndarray:
        return np.zeros(0)

    def energy_function(self):
        return None

    def parametric(self):
        raise ProblemError("an augmented system has no parametric derivatives")

    @property
    def param_values(self) -> np.ndarray:
        return np.zeros(0)

    def output_vector(self, Y, mu) -> np.ndarray:
        q, p = self.split(Y)
        base = self.base.with_params(**{self.param_name: mu}).output_vector(q, p) \
            if self.base.output_names else np.zeros(0)
        return np.concatenate([[p], base])

    def outputs(self, Y, mu) -> dict:
        return dict(zip(self.output_names, self.output_vector(Y, mu).tolist()))

    def residual(self, Y, mu) -> np.ndarray:
        return self.linearization(Y, mu)[0]


class _SingularSystem(_Augmented):
    """Folds and symmetric branch points: ``F = 0`` and ``g = 0`` (minimally augmented)."""

    def __init__(self, problem, mode, param_name, q0, p0, param_weight, detect_cusps: bool = True):
        super().__init__(problem, mode, param_name, q0, p0, param_weight)
        self.reset_bordering(q0, p0, problem.param_values[self.j])
        self.open_coords = [i for i in problem.unilateral if i in self.sys.open]
        self.test_names = tuple(f"open:{problem.coord_names[i]}" for i in self.open_coords) + \
            (("quadratic",) if detect_cusps else ())

    def reset_bordering(self, q, p, mu):
        F, h, fp = self.base.linearization_at(q, p, self._k(mu))
        sys = self.sys
        H = sys.hessian(h if sys.all_kept else h[sys.keep])
        self.c = null_vector(H)
        self.b = self.c if self.base.is_gradient else null_vector(H, transpose=True)

    def _solve(self, q, p, mu):
        k = self._k(mu)
        sys = self.sys
        F, Hv, Fp = self.base.linearization_at(q, p, k)
        h = Hv if sys.all_kept else Hv[sys.keep]
        M = sys.bordered(h, self.b, np.append(self.c, 0.0))
        lu = factor(M)
        e = np.zeros(sys.nf + 1)
        e[-1] = 1.0
        vg = lu.solve(e)
        wg = lu.solve(e, trans="T")
        return k, F, h, Fp, vg[:-1], vg[-1], wg[:-1]

    def linearization(self, Y, mu):
        q, p = self.split(Y)
        sys = self.sys
        k, F, h, Fp, v, g, w = self._solve(q, p, mu)
        n = self.base.n
        grad = self.par.bilinear_gradient(q, p, k, sys.embed(w), sys.embed(v))[0]
        g_u, g_p, g_mu = -grad[:n][sys.free], -grad[n], -grad[n + 1 + self.j]
        Fk = self.par.F_k(q, p, k)[0].reshape(len(self.base.param_names), n).T  # column-major n x m
        Phi = np.append(F[sys.free], g)
        data = sys.bordered_data(h, Fp[sys.free], np.append(g_u, g_p))
        dmu = np.append(Fk[sys.free, self.j], g_mu)
        return Phi, data, dmu

    def test_values(self, Y, mu) -> np.ndarray:
        q, p = self.split(Y)
        out = [q[i] for i in self.open_coords]
        if "quadratic" in self.test_names:
            k, F, h, Fp, v, g, w = self._solve(q, p, mu)
            vv = np.append(self.sys.embed(v), 0.0)
            d2 = self.base.second_derivative_at(q, p, k, vv, vv)
            scale = np.linalg.norm(v) ** 2 * np.linalg.norm(w)
            out.append(float(self.sys.embed(w) @ d2) / max(scale, 1e-300))
        return np.array(out, dtype=float)


class _EventSystem(_Augmented):
    """A closed unilateral coordinate at zero multiplier: ``F_free = 0, F_i = 0``."""

    def __init__(self, problem, mode, param_name, q0, p0, param_weight, coordinate: int):
        if coordinate in mode or coordinate not in problem.unilateral:
            raise ProblemError(f"coordinate {coordinate} must be a closed unilateral coordinate of the mode")
        super().__init__(problem, mode, param_name, q0, p0, param_weight)
        self.i = coordinate
        rows, colptr = problem.hess_rows, problem.hess_colptr
        cols = np.repeat(np.arange(problem.n), np.diff(colptr))
        pos = -np.ones(problem.n, dtype=np.int64)
        pos[self.sys.free] = np.arange(self.sys.nf)
        sel = np.flatnonzero((rows == coordinate) & (pos[cols] >= 0))
        self.row_pos, self.row_cols = sel, pos[cols[sel]]
        self.open_sys = ModeSystem(problem, tuple(sorted(set(mode) | {coordinate})), param_weight)
        self.open_index = int(np.flatnonzero(self.open_sys.free == coordinate)[0])
        self.test_names = (f"open_slope:{problem.coord_names[coordinate]}",)

    def linearization(self, Y, mu):
        q, p = self.split(Y)
        k = self._k(mu)
        sys = self.sys
        F, Hv, Fp = self.base.linearization_at(q, p, k)
        h = Hv if sys.all_kept else Hv[sys.keep]
        row = np.zeros(sys.nf + 1)
        row[self.row_cols] = Hv[self.row_pos]
        row[-1] = Fp[self.i]
        Fk = self.par.F_k(q, p, k)[0].reshape(len(self.base.param_names), self.base.n).T
        Phi = np.append(F[sys.free], F[self.i])
        data = sys.bordered_data(h, Fp[sys.free], row)
        dmu = np.append(Fk[sys.free, self.j], Fk[self.i, self.j])
        return Phi, data, dmu

    def test_values(self, Y, mu) -> np.ndarray:
        """``dp/dq_i`` of the open mode's branch through the event point (tangent with ``dq_i = 1``)."""
        q, p = self.split(Y)
        osys = self.open_sys
        F, Hv, Fp = self.base.linearization_at(q, p, self._k(mu))
        h = Hv if osys.all_kept else Hv[osys.keep]
        row = np.zeros(osys.nf + 1)
        row[self.open_index] = 1.0
        e = np.zeros(osys.nf + 1)
        e[-1] = 1.0
        tau = factor(osys.bordered(h, Fp[osys.free], row)).solve(e)
        return np.array([tau[-1]])


@dataclass
class Codim2Point:
    """A codimension-two point on a critical curve.

    kind: ``cusp``, ``fold_meets_event`` (the fold of an open branch reaches the
    event where the coordinate opens: snapping begins or ends), ``fold_of_curve``
    (the curve turns back in the varied parameter).
    """

    kind: str
    value: float
    eps: float
    state: list[float]
    curve: int = -1
    status: str = "converged"


@dataclass
class CriticalCurve:
    """A critical strain traced as a function of a second parameter.

    Attributes
    ----------
    kind
        ``fold``, ``branch_point`` or ``slit_event``.
    label
        ``eps_b`` (branch point of the closed branch), ``eps_o`` (slit opening),
        ``eps_c`` (fold of an open branch) or ``fold``.
    varied
        Name of the varied parameter.
    values, eps
        The varied parameter and the critical strain along the curve.
    states
        Full coordinate vectors along the curve.
    mode, coordinate
        The mode of the branch the point lies on, and (events) the coordinate that opens.
    codim2
        Codimension-two points found on the curve.
    status, message
        How the continuation of the curve ended.
    """

    kind: str
    label: str
    varied: str
    values: np.ndarray
    eps: np.ndarray
    states: np.ndarray
    mode: tuple[int, ...]
    coordinate: int | None
    codim2: list[Codim2Point] = field(default_factory=list)
    status: str = ""
    message: str = ""
    admissible: np.ndarray | None = None

    def solve_at(self, value: float) -> float:
        """The critical strain at ``value``, solved exactly (Newton on the augmented system at fixed
        ``value``, from the curve interpolated there); NaN outside the curve or without convergence."""
        from .continuation import _initial_point

        aug = getattr(self, "_aug", None)
        v = self.values
        idx = [i for i in range(len(v) - 1) if (v[i] - value) * (v[i + 1] - value) <= 0 and v[i] != v[i + 1]]
        if aug is None or not idx:
            return float("nan")
        i = idx[0]
        w = (value - v[i]) / (v[i + 1] - v[i])
        q = (1 - w) * self.states[i] + w * self.states[i + 1]
        p = (1 - w) * self.eps[i] + w * self.eps[i + 1]
        if isinstance(aug, _SingularSystem):
            aug.reset_bordering(q, p, value)
        sys = ModeSystem(aug, (), 0.5)
        pt = _initial_point(sys, np.append(np.append(q[aug.sys.free], p), value),
                            ContinuationSettings(newton_tol=1e-12), accept_as_is=False)
        return float(pt.x[-2]) if pt is not None else float("nan")

    def at(self, value: float) -> list[float]:
        """Critical strains on the curve at a value of the varied parameter (interpolated)."""
        v, e = self.values, self.eps
        out = []
        for i in range(len(v) - 1):
            if (v[i] - value) * (v[i + 1] - value) <= 0 and v[i] != v[i + 1]:
                w = (value - v[i]) / (v[i + 1] - v[i])
                out.append(float((1 - w) * e[i] + w * e[i + 1]))
        return out

    def to_dict(self) -> dict:
        return {"kind": self.kind, "label": self.label, "varied": self.varied,
                "values": self.values.tolist(), "eps": self.eps.tolist(), "mode": list(self.mode),
                "coordinate": self.coordinate, "status": self.status, "message": self.message,
                "admissible": [bool(a) for a in self.admissible] if self.admissible is not None else None,
                "codim2": [dict(c.__dict__) for c in self.codim2]}


def _curve_settings(settings: ContinuationSettings | None, lo: float, hi: float) -> ContinuationSettings:
    st = settings if settings is not None else ContinuationSettings()
    span = hi - lo
    return st.replace(p_min=lo, p_max=hi, detect_branch_points=False, detect_events=False,
                      user_params=(), ds=min(max(0.02 * span, st.ds_min), 0.05 * span),
                      ds_max=0.05 * span, trace_inadmissible=True)


def _trace(aug, Y0, mu0, st, refresh: int) -> list[Branch]:
    """Both directions from (Y0, mu0), the bordering vectors refreshed every ``refresh`` steps."""
    halves = []
    for direction in (1, -1):
        pieces, Y, mu, tangent = [], Y0.copy(), mu0, None
        if isinstance(aug, _SingularSystem):
            aug.reset_bordering(*aug.split(Y0), mu0)
        while True:
            run = st.replace(direction=direction, max_steps=refresh)
            br = continuation(aug, Y, mu, run, PALC(), tangent=tangent, throw=False,
                              start_kind=None)
            pieces.append(br)
            if br.status.name != "MAX_STEPS" or sum(len(b) for b in pieces) > st.max_steps:
                break
            Y, mu, tangent = br.state[-1].copy(), float(br.param[-1]), br.tangent[-1].copy()
            if isinstance(aug, _SingularSystem):
                aug.reset_bordering(*aug.split(Y), mu)
        halves.append(pieces)
    return halves


def _assemble(aug, halves, kind, label, varied, mode, coordinate) -> CriticalCurve:
    vals, eps, states, specials = [], [], [], []
    minus, plus = halves[1], halves[0]
    # how each half ended (the intermediate pieces end by design after `refresh` steps)
    status = [h[-1].status.name for h in halves if h]
    messages = [h[-1].message for h in halves if h]
    ordered = [(b, True) for b in reversed(minus)] + [(b, False) for b in plus]
    for n_piece, (b, rev) in enumerate(ordered):
        sl = slice(None, None, -1) if rev else slice(None)
        if n_piece > 0:  # consecutive pieces share their junction point: keep it once
            sl = slice(len(b) - 2, None, -1) if rev else slice(1, None)
        vals.append(b.param[sl])
        eps.append(b.state[sl][:, -1])
        states.append(np.array([aug.split(Y)[0] for Y in b.state[sl]]))
        specials.extend(b.special_points)
    values = np.concatenate(vals) if vals else np.zeros(0)
    all_states = np.concatenate(states)
    all_eps = np.concatenate(eps)
    curve = CriticalCurve(kind=kind, label=label, varied=varied, values=values,
                          eps=all_eps, states=all_states, mode=tuple(mode),
                          coordinate=coordinate, status=",".join(sorted(set(status))),
                          message="; ".join(messages))
    # complementarity of the point of the one-parameter problem at each curve point
    adm = []
    for q, e, mu in zip(all_states, all_eps, values):
        F = aug.base.linearization_at(q, e, aug._k(mu))[0]
        adm.append(aug.sys.admissible(q, F, 1e-9))
    curve.admissible = np.array(adm, dtype=bool)
    curve._aug = aug  # for solve_at (not serialised)
    seen = []
    for sp_ in specials:
        kind2 = None
        test = sp_.info.get("test", "")
        if sp_.kind == "user" and test == "quadratic":
            kind2 = "cusp"
        elif sp_.kind == "user" and (test.startswith("open:") or test.startswith("open_slope:")):
            kind2 = "fold_meets_event"
        elif sp_.kind == "fold":
            kind2 = "fold_of_curve"
        if kind2 is None:
            continue
        q, p = aug.split(sp_.state)
        key = (kind2, round(sp_.param, 9))
        if key in seen:
            continue
        seen.append(key)
        curve.codim2.append(Codim2Point(kind=kind2, value=float(sp_.param), eps=p, state=q.tolist(),
                                        status=sp_.status))
    return curve


def fold_curve(problem, point: SpecialPoint, mode, varied: str, value_range: tuple[float, float],
               settings: ContinuationSettings | None = None, *, label: str = "fold",
               kind: Literal["fold", "branch_point"] = "fold", refresh: int = 25,
               detect_cusps: bool = True) -> CriticalCurve:
    """Continue a fold (or a symmetric branch point) of ``problem`` in the fixed parameter ``varied``.

    ``point`` is a located fold or branch point of a branch in ``mode`` at the
    problem's current parameter values; the curve is traced both ways over
    ``value_range`` of ``varied``.
    """
    lo, hi = (float(v) for v in value_range)
    mu0 = float(problem.params[varied]) if varied in problem.param_names else None
    if mu0 is None:
        raise ProblemError(f"{varied!r} is not a fixed parameter; parameters: {', '.join(problem.param_names)}")
    if not lo <= mu0 <= hi:
        raise ProblemError(f"the current {varied} = {mu0} is outside the range [{lo}, {hi}]")
    st = _curve_settings(settings, lo, hi)
    aug = _SingularSystem(problem, mode, varied, point.state, point.param, st.param_weight, detect_cusps)
    Y0 = np.append(point.state[aug.sys.free], point.param)
    halves = _trace(aug, Y0, mu0, st, refresh)
    curve = _assemble(aug, halves, kind, label, varied, mode, None)
    for c in curve.codim2:
        c.curve = -1
    return curve


def event_curve(problem, point: SpecialPoint, mode, varied: str, value_range: tuple[float, float],
                settings: ContinuationSettings | None = None, *, label: str = "eps_o",
                refresh: int = 50) -> CriticalCurve:
    """Continue a unilateral event (closed coordinate with zero multiplier) in ``varied``.

    ``point`` is a ``slit_opening`` of a branch in ``mode`` (where the coordinate
    ``point.coordinate`` is closed).
    """
    lo, hi = (float(v) for v in value_range)
    if varied not in problem.param_names:
        raise ProblemError(f"{varied!r} is not a fixed parameter; parameters: {', '.join(problem.param_names)}")
    mu0 = float(problem.params[varied])
    if not lo <= mu0 <= hi:
        raise ProblemError(f"the current {varied} = {mu0} is outside the range [{lo}, {hi}]")
    st = _curve_settings(settings, lo, hi)
    aug = _EventSystem(problem, mode, varied, point.state, point.param, st.param_weight, point.coordinate)
    Y0 = np.append(point.state[aug.sys.free], point.param)
    halves = _trace(aug, Y0, mu0, st, refresh)
    return _assemble(aug, halves, "slit_event", label, varied, mode, point.coordinate)


def critical_curve(problem, point: SpecialPoint, mode, varied, value_range, settings=None, **kw):
    """The curve of a special point's kind: :func:`fold_curve` or :func:`event_curve`."""
    if point.kind in ("fold", "branch_point"):
        label = kw.pop("label", "eps_b" if point.kind == "branch_point" else
                       ("eps_c" if mode else "fold"))
        return fold_curve(problem, point, mode, varied, value_range, settings, label=label,
                          kind=point.kind, **kw)
    if point.kind == "slit_opening":
        return event_curve(problem, point, mode, varied, value_range, settings, **kw)
    raise ValueError(f"no critical curve for a {point.kind} (allowed: fold, branch_point, slit_opening)")
