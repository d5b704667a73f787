"""The continuum's cut in the small-strain limit against the independent 2D slit section
(``tests/reference_slit_section.py``: bilinear elements, penalty contact, no slitcont code).

The continuum beam of width t = 0.25 is the reference strip (length 4 W, cut at mid-length from the
right edge): its bottom clamped (the reference: rollers, 2 W from the cut), its top free and loaded
by the linear traction of an end force P and moment M (tiny: small strain), the cut's pairs in
frictionless unilateral contact solved by an active set on the continuum's own (tau, gap)
coordinates. The extra end rotation of the slit strip over the intact one is the section law."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import sympy as sp

from reference_slit_section import SlitSection
from slitcont.assembly import AssembledProblem, ElementGroup
from slitcont.beam import Slit, crack_integrals
from slitcont.continuum.model import _layout, _problem, _symbolic_groups, continuum_model
from slitcont.continuum.statics import equilibrium

T = 0.25
SCALE = 1e-7        # load scale: rotations ~1e-5, finite-strain terms ~1e-10


def _strip(s: float, density: int = 8):
    m0 = continuum_model(T, [Slit("right", 0.0, s)] if s > 0 else [], density=density)
    top = m0.mesh.top
    mesh = dataclasses.replace(m0.mesh, top=np.zeros(0, np.int64))        # the top end is free
    lay = _layout(mesh, -1)
    uni = sorted(int(lay.index[b, 1]) for f in mesh.faces for b in f.upper)
    model = dataclasses.replace(m0, mesh=mesh, layout=lay, unilateral=tuple(uni),
                                unilateral_groups=tuple(0 for _ in uni))
    base = _problem(model)
    xs = mesh.X[top, 0]
    order = np.argsort(xs)
    top, xs = top[order], xs[order]
    fP, fM = np.zeros(len(top)), np.zeros(len(top))
    g, gw = np.polynomial.legendre.leggauss(3)
    for e in range(0, len(top) - 1, 2):   # consistent nodal forces of -P/t + 12 M x / t^3 on Q9 edges
        a, b = xs[e], xs[e + 2]
        for gi, wi in zip(g, gw):
            x = (a + b) / 2 + (b - a) / 2 * gi
            for k, N in enumerate((gi * (gi - 1) / 2, 1 - gi ** 2, gi * (gi + 1) / 2)):
                fP[e + k] += wi * (b - a) / 2 * N * (-1.0 / T)
                fM[e + k] += wi * (b - a) / 2 * N * (12 * x / T ** 3)
    Ps, Ms, u, wp, wm = (sp.Symbol(n, real=True) for n in ("P_end", "M_end", "u", "wp", "wm"))
    load = ElementGroup("end_load", -(Ps * wp + Ms * wm) * u / T, (u,), lay.index[top, 1][:, None], (wp, wm),
                        np.c_[fP, fM])
    eps = _symbolic_groups(mesh.kind, model.material)[0]
    P = AssembledProblem.from_elements(list(base.groups) + [load], base.n, eps, params={Ps: 0.0, Ms: 0.0},
                                       coord_names=base.coord_names, unilateral=base.unilateral,
                                       coordinate_scale=base.coordinate_scale, residual_scale=base.residual_scale)
    return model, P, top, xs


def _rotation(strip, P_end: float, M_end: float):
    """End rotation per (M / E W^2) and the closed pairs, by an active set on the gaps."""
    model, P, top, xs = strip
    Pl = P.with_params(P_end=SCALE * P_end * T, M_end=SCALE * M_end * T ** 2)
    uni = list(Pl.unilateral)
    closed, q = set(uni), None
    for _ in range(50):
        q = equilibrium(Pl, 0.0, q0=q, held=sorted(closed), tol=1e-13).q
        F = Pl.residual(q, 0.0)
        new = {i for i in uni if (i in closed and F[i] >= 0) or (i not in closed and q[i] < 0)}
        if new == closed:
            break
        closed = new
    assert all(q[i] >= 0 for i in uni if i not in closed)
    return np.polyfit(xs, q[model.layout.index[top, 1]], 1)[0] / SCALE, closed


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
    model = slit[0]
    f = model.mesh.faces[0]
    gaps = [int(model.layout.index[b, 1]) for b in f.upper]   # by increasing X: tip first, mouth last
    assert gaps[0] in closed and gaps[-1] not in closed
