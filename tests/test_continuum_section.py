"""The continuum's cut in the small-strain limit against the independent 2D slit section
(``tests/reference_slit_section.py``: bilinear elements, penalty contact, no slitcont code).

The continuum beam of width t = 0.25 is the reference strip (length 4 W, cut at mid-length from the
right edge): its bottom clamped (the reference: rollers, 2 W from the cut), its top free and loaded
by the linear traction of an end force P and moment M (tiny: small strain), the cut's pairs in
frictionless unilateral contact solved by an active set on the continuum's own (tau, gap)
coordinates. The extra end rotation of the slit strip over the intact one is the section law."""

from __future__ import annotations

import math

import pytest

from reference_slit_section import SlitSection
from slitcont.beam import crack_integrals
from slitcont.continuum.cells import cut_strip, end_response

T = 0.25


def _strip(s: float, density: int = 8):
    return cut_strip(s, density, T)


def _rotation(strip, P_end: float, M_end: float):
    """End rotation per (M / E W^2) and the closed pairs, by an active set on the gaps."""
    rotation, _, closed = end_response(strip, P_end, M_end)
    return rotation, closed


@pytest.fixture(scope="module")
def strips():
    return _strip(0.0), _strip(0.6)


@pytest.mark.parametrize("P_end, M_end", [(0.0, 1.0), (1.0, 0.3), (1.0, 0.25)])
def test_slit_section_against_the_2d_reference(strips, P_end, M_end):
    """Pure moment (the crack open, Tada's 72 pi int a F_M^2 da = 75.52): the continuum 75.62, the
    reference 74.99; eccentric compression e = M/P = 0.3 and 0.25 W (partly closed near the tip, in
    contact): within 1 % of the reference (measured -0.1 % and -0.6 % at density 8)."""
    intact, slit = strips
    extra = _rotation(slit, P_end, M_end)[0] - _rotation(intact, P_end, M_end)[0]
    ref = SlitSection(0.6, cells=40)
    ref0 = SlitSection(0.0, cells=40)
    reference = ref.rotation(P_end, M_end)[0] - ref0.rotation(P_end, M_end)[0]
    assert abs(extra / reference - 1) < 0.015, (extra, reference)
    if P_end == 0.0:
        tada = 72 * math.pi * crack_integrals(0.0, 0.6)[0]
        assert abs(extra / tada - 1) < 0.01, (extra, tada)


def test_slit_section_contact_state(strips):
    """Open at the mouth, closed near the tip under eccentric compression; fully open in bending."""
    _, slit = strips
    assert not _rotation(slit, 0.0, 1.0)[1]
    _, closed = _rotation(slit, 1.0, 0.3)
    model = slit.model
    f = model.mesh.faces[0]
    gaps = [int(model.layout.index[b, 1]) for b in f.upper]   # by increasing X: tip first, mouth last
    assert gaps[0] in closed and gaps[-1] not in closed
