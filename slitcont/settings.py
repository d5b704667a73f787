"""Continuation settings: one frozen dataclass that validates itself."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Literal

__all__ = ["ContinuationSettings", "SettingsError"]


class SettingsError(ValueError):
    """A settings field has a value outside its allowed range."""


def _require(ok: bool, name: str, value, allowed: str) -> None:
    if not ok:
        raise SettingsError(f"ContinuationSettings.{name} = {value!r} is invalid: allowed {allowed}")


@dataclass(frozen=True)
class ContinuationSettings:
    """Settings of a continuation run (pseudo-arclength or natural parameter).

    Steps are measured in the weighted norm
    ``||(du, dp)||^2 = (1 - param_weight) * |du|^2 / n + param_weight * dp^2``
    (``n`` the number of free coordinates), so a step means the same for a coarse
    and a fine discretisation of one problem.

    Attributes
    ----------
    ds, ds_min, ds_max
        Initial, minimum and maximum step (arclength, or parameter step for the
        natural algorithm). ``0 < ds_min <= ds <= ds_max``; the default ``ds`` is
        0.01 clamped into ``[ds_min, ds_max]``.
    p_min, p_max
        The parameter window; the branch stops exactly on its edges.
    max_steps
        Maximum number of accepted steps.
    newton_tol
        Newton converges when the residual's max-norm and the update's max-norm
        are below it.
    max_newton_iterations, target_newton_iterations
        Newton gives up after ``max_newton_iterations``; the step grows when it
        converged in fewer than ``target_newton_iterations`` and shrinks when it
        needed more.
    max_angle
        Largest angle (radians) between successive tangents; a larger turn
        rejects the step and halves it.
    direction
        +1 or -1: the sign of the parameter's change at the first step.
    grow, shrink
        Step multipliers after fast and after slow convergence.
    location_tol
        Special points (folds, branch points, events, user values) are located
        to this tolerance in the parameter.
    detect_folds, detect_branch_points, detect_events
        Which test functions are monitored.
    user_params
        Parameter values at which an exact point is recorded (AUTO's user zeros).
    param_weight
        Weight of the parameter in the arclength norm, in (0, 1).
    trace_inadmissible
        Continue a branch past the point where it leaves the admissible set
        (an open unilateral coordinate below zero or a closed one with negative
        multiplier), marking the points inadmissible; otherwise stop there.
    admissibility_tol
        Tolerance of the complementarity checks (``theta >= -tol``,
        ``lambda >= -tol``).
    max_branches
        How many branches the explorer (:func:`~slitcont.explore.explore`) traces before it
        stops and says how many half-branches it left; a beam with many slits has many
        modes of open strips, so its full landscape may need more.
    """

    ds: float | None = None
    ds_min: float = 1e-7
    ds_max: float = 0.05
    p_min: float = -math.inf
    p_max: float = math.inf
    max_steps: int = 2000
    newton_tol: float = 1e-10
    max_newton_iterations: int = 12
    target_newton_iterations: int = 3
    max_angle: float = 0.35
    direction: Literal[1, -1] = 1
    grow: float = 1.5
    shrink: float = 0.5
    location_tol: float = 1e-10
    detect_folds: bool = True
    detect_branch_points: bool = True
    detect_events: bool = True
    user_params: tuple[float, ...] = field(default=())
    param_weight: float = 0.5
    trace_inadmissible: bool = True
    admissibility_tol: float = 1e-9
    max_branches: int = 64

    def __post_init__(self) -> None:
        if self.ds is None:  # default initial step: 0.01, kept inside [ds_min, ds_max]
            lo = self.ds_min if isinstance(self.ds_min, (int, float)) else 0.0
            hi = self.ds_max if isinstance(self.ds_max, (int, float)) else 0.01
            object.__setattr__(self, "ds", min(max(0.01, lo), hi))
        for name in ("ds", "ds_min", "ds_max", "newton_tol", "location_tol", "max_angle",
                     "admissibility_tol"):
            v = getattr(self, name)
            _require(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, name, v,
                     "a finite number > 0")
        _require(self.ds_min <= self.ds <= self.ds_max, "ds", self.ds,
                 f"ds_min ({self.ds_min}) <= ds <= ds_max ({self.ds_max})")
        _require(self.max_angle < math.pi, "max_angle", self.max_angle, "0 < max_angle < pi")
        for name in ("p_min", "p_max"):
            v = getattr(self, name)
            _require(isinstance(v, (int, float)) and not math.isnan(v), name, v, "a number")
        _require(self.p_min < self.p_max, "p_min", self.p_min, f"p_min < p_max ({self.p_max})")
        for name in ("max_steps", "max_newton_iterations", "target_newton_iterations", "max_branches"):
            v = getattr(self, name)
            _require(isinstance(v, int) and not isinstance(v, bool) and v >= 1, name, v,
                     "an integer >= 1")
        _require(self.target_newton_iterations <= self.max_newton_iterations,
                 "target_newton_iterations", self.target_newton_iterations,
                 f"<= max_newton_iterations ({self.max_newton_iterations})")
        _require(self.direction in (1, -1), "direction", self.direction, "1 or -1")
        _require(self.grow >= 1, "grow", self.grow, ">= 1")
        _require(0 < self.shrink < 1, "shrink", self.shrink, "0 < shrink < 1")
        _require(0 < self.param_weight < 1, "param_weight", self.param_weight, "0 < param_weight < 1")
        try:
            ups = tuple(float(v) for v in self.user_params)
        except (TypeError, ValueError):
            raise SettingsError(f"ContinuationSettings.user_params = {self.user_params!r} is invalid: "
                                "allowed a sequence of finite numbers") from None
        _require(all(math.isfinite(v) for v in ups), "user_params", self.user_params,
                 "a sequence of finite numbers")
        object.__setattr__(self, "user_params", ups)

    def replace(self, **changes) -> "ContinuationSettings":
        """A copy with some fields changed (validated again)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise SettingsError(f"unknown ContinuationSettings field(s): {sorted(unknown)}; "
                                f"allowed: {[f.name for f in fields(self)]}")
        return replace(self, **changes)

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in fields(cls)]
