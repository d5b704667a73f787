"""The fibre slit law against a 2D plane-stress contact solution of the slit section.

``tests/reference_slit_section.py`` solves the cut strip by finite elements with
frictionless unilateral contact on the cut faces (no slitcont code). The extra
end rotation of the slit is the section law the beam's ``slit_law = "fibre"``
models by Tada's compliances (docs/beam.md, "The slit section in 2D").
"""

import functools
import math

import numpy as np
import pytest

from reference_slit_section import SlitSection
from slitcont.beam import crack_integrals, strip_law

CELLS = 40   # 40 cells across the width: the open-crack compliance within 1 % of Tada's


@functools.lru_cache(maxsize=None)
def section(cut, hole=0.0):
    return SlitSection(cut, hole, cells=CELLS)


@functools.lru_cache(maxsize=None)
def extra_rotation(cut, P, M, hole=0.0):
    """Rotation of the slit strip minus that of the intact strip (per E W^2)."""
    return section(cut, hole).rotation(P, M)[0] - section(0.0).rotation(P, M)[0]


def line_spring(s, P, M, strips=400):
    """The fibre law's extra rotation (W = 1): sum of the open strips' rotations."""
    return sum(max(0.0, M - e * P) / K for e, K in strip_law(1.0, s, "fibre", strips))


@pytest.mark.parametrize("s", [0.3, 0.6])
def test_open_crack_compliance_is_tadas(s):
    """Pure moment (the cut side in tension, no contact): 72 pi int_0^s a F_M^2 da per unit moment."""
    fem = extra_rotation(s, 0.0, 1.0)
    tada = 72 * math.pi * crack_integrals(0.0, s)[0]
    assert abs(fem / tada - 1) < 0.015, (fem, tada)


def test_crack_stays_closed_below_the_kern_and_opens_above():
    """Under compression the cut is fully in contact (the intact strip) until M/P = W/6."""
    rot, closed = section(0.6).rotation(1.0, 0.15)
    assert closed.all()
    assert abs(extra_rotation(0.6, 1.0, 0.15)) < 1e-5    # the contact penalty: 1.4e-7
    rot, closed = section(0.6).rotation(1.0, 0.2)
    assert not closed.all() and closed.any()      # open at the mouth, closed near the tip
    assert not closed[-1] and closed[0]             # pairs run from the tip to the mouth


@pytest.mark.parametrize("e", [0.25, 0.3, 0.35, 0.45])
def test_crack_closure_matches_the_fibre_law(e):
    """The partially closed crack: the line-spring law is 0-25 % stiffer than the 2D solution
    (measured 1.18, 1.16, 1.15, 1.04 at e = 0.25, 0.3, 0.35, 0.45 W)."""
    ratio = extra_rotation(0.6, 1.0, e) / line_spring(0.6, 1.0, e)
    assert 1.0 < ratio < 1.25, ratio
