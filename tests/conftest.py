"""Test configuration: single-threaded BLAS (small sparse solves are much slower threaded here)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")


import pytest  # noqa: E402
import sympy as sp  # noqa: E402

from slitcont.problem import EnergyProblem  # noqa: E402

_x, _p = sp.symbols("x p")


@pytest.fixture(scope="module")
def fold_problem():
    """F = x^2 - p (E = x^3/3 - p x): a fold at p = 0."""
    return EnergyProblem.from_sympy(_x ** 3 / 3 - _p * _x, [_x], _p)


@pytest.fixture(scope="module")
def pitchfork():
    """F = -p x + x^3 (E = -p x^2/2 + x^4/4): a pitchfork at p = 0."""
    return EnergyProblem.from_sympy(-_p * _x ** 2 / 2 + _x ** 4 / 4, [_x], _p)
