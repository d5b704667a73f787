"""Physical ranges: a branch ends exactly where a coordinate or an output leaves its bounds."""

import numpy as np
import pytest
import sympy as sp

from slitcont import ContinuationSettings, EnergyProblem, ProblemError, Status, continuation
from slitcont.deflation import find_solutions

x, p = sp.symbols("x p")


def test_branch_stops_on_a_coordinate_bound():
    prob = EnergyProblem.from_sympy(x**2 / 2 - p * x, [x], p, bounds={x: (-1.0, 0.6)})  # x = p
    br = continuation(prob, [0.0], 0.0, ContinuationSettings(p_min=-2, p_max=2))
    assert br.status is Status.STATE_BOUND
    assert abs(br.state[-1, 0] - 0.6) < 1e-10 and br.special_points[-1].info["end"] == "bound:x"


def test_branch_stops_on_an_output_bound():
    prob = EnergyProblem.from_sympy(x**2 / 2 - p * x, [x], p, outputs={"y": x**2},
                                    bounds={"y": (-1.0, 0.25)})
    br = continuation(prob, [0.0], 0.0, ContinuationSettings(p_min=-2, p_max=2))
    assert br.status is Status.STATE_BOUND
    assert abs(br.outputs["y"][-1] - 0.25) < 1e-10 and br.special_points[-1].info["end"] == "bound:y"


def test_deflation_ignores_solutions_outside_the_bounds():
    prob = EnergyProblem.from_sympy((x**2 - 1) ** 2 / 4, [x], p, bounds={x: (-2.0, 0.5)})
    found = sorted(float(s.state[0]) for s in find_solutions(prob, 0.0, [np.array([0.3])]).solutions)
    np.testing.assert_allclose(found, [-1.0, 0.0], atol=1e-10)  # +1 is outside


def test_bad_bounds_are_rejected():
    with pytest.raises(ProblemError, match="neither a coordinate"):
        EnergyProblem.from_sympy(x**2, [x], p, bounds={"nope": (0, 1)})
    with pytest.raises(ProblemError, match="lo < hi"):
        EnergyProblem.from_sympy(x**2, [x], p, bounds={x: (1, 0)})
