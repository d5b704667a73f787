"""Engine controls: step control, failure statuses, input validation, determinism."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
import sympy as sp

from slitcont.branch import ContinuationError, Status
from slitcont.continuation import PALC, Natural, continuation
from slitcont.problem import EnergyProblem, ProblemError
from slitcont.settings import ContinuationSettings, SettingsError

x, y, p, k = sp.symbols("x y p k")


@pytest.fixture(scope="module")
def two_d():
    """Two coupled coordinates with a fixed parameter k, folds and a branch point."""
    E = (-p * x ** 2 / 2 + x ** 4 / 4 + k * x * y ** 2 + (1 - p) * y ** 2 / 2 + y ** 4 / 4
         - 0.05 * x)
    return EnergyProblem.from_sympy(E, [x, y], p, params={k: 0.3})


def _regular_steps(br) -> int:
    """Accepted continuation steps: rows after the start that are not located special points."""
    located = sum("monitor" in s.info for s in br.special_points)
    return len(br) - 1 - located


# --------------------------------------------------------------------------- step control
def test_steps_grow_when_ds_max_shrinks(fold_problem):
    """With a lenient Newton target the step grows to ds_max, which then sets the step count."""
    counts = []
    for ds_max in (0.1, 0.05, 0.025):
        st = ContinuationSettings(ds=ds_max / 2, ds_max=ds_max, p_min=-0.5, p_max=1.0, direction=-1,
                                  target_newton_iterations=5)
        br = continuation(fold_problem, [1.0], 1.0, st, PALC())
        assert br.status is Status.PARAM_BOUND
        assert br.state[-1, 0] == pytest.approx(-1.0, abs=1e-9), "the same arc: x from 1 to -1"
        assert len(br.select("fold")) == 1
        assert np.all(br.step <= ds_max * (1 + 1e-12))
        assert br.step.max() == ds_max
        counts.append(_regular_steps(br))
    assert counts[0] < counts[1] < counts[2], counts
    # the step is bounded by ds_max, so halving it at least about doubles the count
    assert counts[1] >= 1.8 * counts[0] and counts[2] >= 1.8 * counts[1], counts


def test_step_never_below_ds_min_on_success(fold_problem):
    st = ContinuationSettings(ds=0.01, ds_min=1e-4, ds_max=0.05, p_min=-0.5, p_max=1.0, direction=-1)
    br = continuation(fold_problem, [1.0], 1.0, st, PALC())
    regular = [i for i in range(1, len(br)) if i not in {s.index for s in br.special_points}]
    assert np.all(br.step[regular] >= 1e-4)


def test_natural_at_fold_reports_min_step(fold_problem):
    st = ContinuationSettings(p_min=-0.5, p_max=1.0, direction=-1)
    br = continuation(fold_problem, [1.0], 1.0, st, Natural(), throw=False)
    assert br.status is Status.MIN_STEP and not br.success
    assert br.special_points[-1].kind == "endpoint" and br.special_points[-1].index == len(br) - 1
    with pytest.raises(ContinuationError, match=r"ds_min.*last point p = ") as info:
        continuation(fold_problem, [1.0], 1.0, st, Natural(), throw=True)
    err = info.value
    assert err.branch is not None and err.branch.status is Status.MIN_STEP
    m = re.search(r"last point p = ([-0-9.e+]+)", str(err))
    assert float(m.group(1)) == pytest.approx(err.branch.param[-1], rel=1e-11)
    assert 0 < err.branch.param[-1] < 0.1
    np.testing.assert_array_equal(err.branch.state, br.state)


@pytest.mark.parametrize("slope", [0.5, 2.0, 3.0, 10.0])
@pytest.mark.parametrize("alg", [PALC(), Natural()], ids=["palc", "natural"])
def test_steep_regular_branch_is_followed(alg, slope):
    """E = x^2/2 - s p x: the straight branch x = s p has no fold; both algorithms follow it.

    (Natural's step is a parameter step: accepting it must not compare the weighted
    arclength of the step with ds, which a steep branch always exceeds.)"""
    prob = EnergyProblem.from_sympy(x ** 2 / 2 - slope * p * x, [x], p)
    br = continuation(prob, [0.0], 0.0, ContinuationSettings(p_min=-1.0, p_max=1.0), alg, throw=False)
    assert br.status is Status.PARAM_BOUND, br.message
    assert br.param[-1] == pytest.approx(1.0, abs=1e-10)
    np.testing.assert_allclose(br.state[:, 0], slope * br.param, rtol=0, atol=1e-9)


def test_max_steps(fold_problem):
    st = ContinuationSettings(p_min=-0.5, p_max=1.0, direction=-1, max_steps=5)
    for alg in (PALC(), Natural()):
        br = continuation(fold_problem, [1.0], 1.0, st, alg, throw=True)   # a success: no raise
        assert br.status is Status.MAX_STEPS and br.success
        assert _regular_steps(br) == 5
        assert "(5)" in br.message and "at p = " in br.message
        assert br.special_points[-1].kind == "endpoint"
        assert br.special_points[-1].info["end"] == "max_steps"


def test_start_failed(fold_problem):
    """x^2 = p has no real solution for p < 0."""
    br = continuation(fold_problem, [0.5], -1.0, ContinuationSettings(), throw=False)
    assert br.status is Status.START_FAILED and len(br) == 0
    assert "p = -1" in br.message
    with pytest.raises(ContinuationError, match="starting point") as info:
        continuation(fold_problem, [0.5], -1.0, ContinuationSettings())
    assert info.value.branch is not None and info.value.branch.status is Status.START_FAILED


def test_start_exactly_at_a_singular_solution(pitchfork):
    """u0 = 0 solves F = 0 exactly at p = 0, where F_q = 0: SINGULAR_START, not a Newton failure."""
    np.testing.assert_array_equal(pitchfork.residual([0.0], 0.0), [0.0])
    br = continuation(pitchfork, [0.0], 0.0, ContinuationSettings(p_min=-1, p_max=1), throw=False)
    assert br.status is Status.SINGULAR_START, br.message


def test_start_at_a_singular_solution_with_tangent(pitchfork):
    """With a tangent the start is accepted as is (its bordered matrix is exactly singular here:
    the engine must not trip over the singular factorisation, warnings included)."""
    br = continuation(pitchfork, [0.0], 0.0, ContinuationSettings(p_min=-1, p_max=1), tangent=[0.0, 1.0])
    assert br.status is Status.PARAM_BOUND and br.param[-1] == pytest.approx(1.0, abs=1e-10)


# --------------------------------------------------------------------------- bad input
def test_bad_initial_state(fold_problem):
    st = ContinuationSettings(p_min=-1.0, p_max=1.0)
    with pytest.raises(ProblemError, match=r"u0 has shape \(2,\); expected \(1,\)"):
        continuation(fold_problem, [1.0, 2.0], 0.5, st)
    with pytest.raises(ProblemError, match=r"u0 has shape \(1, 1\)"):
        continuation(fold_problem, [[1.0]], 0.5, st)
    with pytest.raises(ProblemError, match=r"u0 has non-finite entries at \[0\]"):
        continuation(fold_problem, [float("nan")], 0.5, st)
    with pytest.raises(ProblemError, match=r"u0 has non-finite"):
        continuation(fold_problem, [math.inf], 0.5, st)
    with pytest.raises(ProblemError, match=r"u0 must be an array"):
        continuation(fold_problem, ["a"], 0.5, st)


def test_bad_initial_parameter(fold_problem):
    st = ContinuationSettings(p_min=-1.0, p_max=1.0)
    with pytest.raises(ProblemError, match=r"p0 = 2(\.0)? is outside the parameter window \[p_min, p_max\]"):
        continuation(fold_problem, [1.0], 2.0, st)
    with pytest.raises(ProblemError, match=r"p0 = -1\.5 is outside"):
        continuation(fold_problem, [1.0], -1.5, st)
    with pytest.raises(ProblemError, match=r"p0 = nan is not finite"):
        continuation(fold_problem, [1.0], float("nan"), st)
    with pytest.raises(ProblemError, match=r"p0 must be a number"):
        continuation(fold_problem, [1.0], "zero", st)


def test_bad_engine_arguments(fold_problem):
    with pytest.raises(ProblemError, match="settings must be a ContinuationSettings"):
        continuation(fold_problem, [1.0], 1.0, {"ds": 0.1})
    with pytest.raises(ProblemError, match="algorithm must be PALC"):
        continuation(fold_problem, [1.0], 1.0, ContinuationSettings(), "palc")
    with pytest.raises(ProblemError, match=r"tangent must be 2 finite numbers"):
        continuation(fold_problem, [1.0], 1.0, ContinuationSettings(), tangent=[1.0])
    with pytest.raises(ProblemError, match="tangent is zero"):
        continuation(fold_problem, [1.0], 1.0, ContinuationSettings(), tangent=[0.0, 0.0])


@pytest.mark.parametrize("changes, field", [
    ({"ds": 0.1, "ds_max": 0.05}, "ds"),
    ({"ds": 1e-8}, "ds"),
    ({"p_min": 1.0, "p_max": 1.0}, "p_min"),
    ({"p_min": 2.0, "p_max": 1.0}, "p_min"),
    ({"newton_tol": -1e-10}, "newton_tol"),
    ({"newton_tol": 0.0}, "newton_tol"),
    ({"location_tol": -1e-3}, "location_tol"),
    ({"admissibility_tol": -1.0}, "admissibility_tol"),
    ({"ds_min": -1e-7}, "ds_min"),
    ({"ds_max": math.inf}, "ds_max"),
    ({"direction": 0}, "direction"),
    ({"direction": 2}, "direction"),
    ({"max_steps": 0}, "max_steps"),
    ({"max_steps": 10.5}, "max_steps"),
    ({"max_newton_iterations": 2}, "target_newton_iterations"),
    ({"max_angle": 4.0}, "max_angle"),
    ({"shrink": 1.0}, "shrink"),
    ({"grow": 0.5}, "grow"),
    ({"param_weight": 1.0}, "param_weight"),
    ({"user_params": (0.1, float("nan"))}, "user_params"),
    ({"user_params": "abc"}, "user_params"),
    ({"p_max": float("nan")}, "p_max"),
])
def test_inconsistent_settings_name_the_field(changes, field):
    with pytest.raises(SettingsError, match=rf"ContinuationSettings\.{field} = "):
        ContinuationSettings(**changes)
    with pytest.raises(SettingsError, match=rf"ContinuationSettings\.{field} = "):
        ContinuationSettings().replace(**changes)


def test_settings_are_frozen_and_replace_validates():
    st = ContinuationSettings(user_params=[0.3, 1])
    assert st.user_params == (0.3, 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        st.ds = 0.2
    with pytest.raises(SettingsError, match=r"unknown ContinuationSettings field\(s\): \['dss'\]"):
        st.replace(dss=0.1)
    assert st.replace(ds_max=0.2).ds_max == 0.2 and st.ds_max == 0.05
    assert isinstance(SettingsError("x"), ValueError)


def test_problem_construction_errors():
    with pytest.raises(ProblemError, match="unknown parameter 'zz'; known: k"):
        EnergyProblem.from_sympy(k * x ** 2, [x], p, params={k: 1.0}).with_params(zz=1.0)
    base = EnergyProblem.from_sympy(k * x ** 2 + p * x, [x], p, params={k: 1.0})
    with pytest.raises(ProblemError, match=r"parameter k = inf is not finite"):
        base.with_params(k=math.inf)
    with pytest.raises(ProblemError, match=r"parameter k = 'a' is not a number"):
        base.with_params(k="a")
    with pytest.raises(ProblemError, match=r"each coordinate must be a sympy Symbol, got x \+ 1"):
        EnergyProblem.from_sympy(x ** 2, [x + 1], p)
    with pytest.raises(ProblemError, match=r"each coordinate must be a sympy Symbol.*'x'.*str"):
        EnergyProblem.from_sympy(x ** 2, ["x"], p)
    with pytest.raises(ProblemError, match=r"param must be a sympy Symbol"):
        EnergyProblem.from_sympy(x ** 2, [x], 2 * p)
    with pytest.raises(ProblemError, match=r"unilateral coordinate y is not one of coords \(x\)"):
        EnergyProblem.from_sympy(x ** 2 + p * y, [x], p, unilateral=[y], params={y: 1.0})
    with pytest.raises(ProblemError, match="each unilateral coordinate must be a sympy Symbol"):
        EnergyProblem.from_sympy(x ** 2, [x], p, unilateral=[0])
    with pytest.raises(ProblemError, match="param x is also a coordinate"):
        EnergyProblem.from_sympy(x ** 2, [x], x)
    with pytest.raises(ProblemError, match="coords has repeated symbols"):
        EnergyProblem.from_sympy(x ** 2, [x, x], p)
    with pytest.raises(ProblemError, match="coords must name at least one coordinate"):
        EnergyProblem.from_sympy(p ** 2, [], p)
    with pytest.raises(ProblemError, match=r"fixed parameter\(s\) \['x'\] are also coordinates"):
        EnergyProblem.from_sympy(x ** 2, [x], p, params={x: 1.0})
    with pytest.raises(ProblemError, match=r"params\[k\] = nan is not finite"):
        EnergyProblem.from_sympy(k * x ** 2, [x], p, params={k: float("nan")})
    with pytest.raises(ProblemError, match="energy must be a sympy expression"):
        EnergyProblem.from_sympy(sp.Eq(x, 1), [x], p)
    assert issubclass(ProblemError, ValueError)


# --------------------------------------------------------------------------- determinism
def _assert_identical(a, b):
    for name in ("param", "state", "energy", "n_unstable", "stable", "admissible", "multipliers",
                 "newton_iterations", "step", "tangent"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.status is b.status and a.message == b.message
    assert len(a.special_points) == len(b.special_points)
    for s, t in zip(a.special_points, b.special_points):
        assert (s.kind, s.index, s.param, s.bracket, s.n_unstable) == (t.kind, t.index, t.param, t.bracket,
                                                                       t.n_unstable)
        assert np.array_equal(s.state, t.state) and np.array_equal(s.tangent, t.tangent)


@pytest.mark.parametrize("alg", [PALC(), Natural()], ids=["palc", "natural"])
def test_determinism_bit_identical(two_d, alg):
    st = ContinuationSettings(p_min=-1.0, p_max=2.5, user_params=(0.5, 1.5))
    u0 = np.array([0.3, 0.0])
    first = continuation(two_d, u0, -1.0, st, alg, throw=False)
    second = continuation(two_d, u0.copy(), -1.0, st, alg, throw=False)
    _assert_identical(first, second)
    # a problem rebuilt from the same energy (a cache hit) gives the same bits too
    E = (-p * x ** 2 / 2 + x ** 4 / 4 + k * x * y ** 2 + (1 - p) * y ** 2 / 2 + y ** 4 / 4 - 0.05 * x)
    again = EnergyProblem.from_sympy(E, [x, y], p, params={k: 0.3})
    third = continuation(again, u0, -1.0, st, alg, throw=False)
    _assert_identical(first, third)
    assert len(first) > 20 and len(first.select("user")) >= 1
