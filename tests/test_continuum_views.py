"""The continuum's views: a state exported through meshio (VTK, XDMF) and drawn by plot_shape."""

from __future__ import annotations

import meshio
import numpy as np
import pytest

from slitcont.beam import Slit
from slitcont.continuum.export import export_state
from slitcont.continuum.model import continuum_model
from slitcont.continuum.plot import plot_shape
from slitcont.continuum.statics import equilibrium


EPS = 0.02


@pytest.fixture(scope="module")
def straight():
    """A right slit (s = 0.6), density 2, the compressed straight state at eps = 0.02 with every
    pair of the cut closed (held), and the same state with the cut's upper face lifted by 1e-3."""
    model = continuum_model(0.125, [Slit("right", 0.0, 0.6)], density=2)
    P = model.problem()
    eq = equilibrium(P, EPS, held=list(P.unilateral))
    q_open = eq.q.copy()
    q_open[list(P.unilateral)] = 1e-3        # the gaps (the faces' normal separation)
    return model, eq.q, q_open


@pytest.mark.parametrize("suffix", [".vtu", ".xdmf"])
def test_export_round_trip(straight, tmp_path, suffix):
    model, q, _ = straight
    path = export_state(model, q, EPS, tmp_path / f"state{suffix}")
    m = meshio.read(path)
    x = model.positions(q, EPS)
    np.testing.assert_allclose(m.points[:, :2], x, atol=1e-12)
    np.testing.assert_allclose(m.point_data["displacement"][:, :2], x - model.mesh.X, atol=1e-12)
    assert m.cells[0].type == {"Q9": "quad9", "T6": "triangle6"}[model.mesh.kind]
    np.testing.assert_array_equal(m.cells[0].data, model.mesh.elements)
    np.testing.assert_allclose(m.cell_data["energy_density"][0], model.energy_density(q, EPS), rtol=1e-12)
    np.testing.assert_allclose(m.cell_data["principal_stretch"][0], model.principal_stretch(q, EPS),
                               rtol=1e-12)


def test_the_largest_stretch_of_the_compressed_strip_is_its_widening(straight):
    """Away from the clamps the straight state is uniaxial: the largest principal stretch is the
    lateral one, the width of the deformed mid-height row over t."""
    model, q, _ = straight
    x, X = model.positions(q, EPS), model.mesh.X
    y_row = X[np.argmin(np.abs(X[:, 1] - 0.25)), 1]        # the node row nearest y = 0.25
    row = np.flatnonzero(np.abs(X[:, 1] - y_row) < 1e-12)
    assert len(row) >= 3 and abs(y_row - 0.25) < 0.05
    widening = (x[row, 0].max() - x[row, 0].min()) / (X[row, 0].max() - X[row, 0].min())
    assert widening > 1.0 + 0.3 * EPS                  # nu = 0.49: about 1 + 0.49 eps
    centres = X[model.mesh.elements].mean(axis=1)
    mid = np.flatnonzero(np.abs(centres[:, 1] - y_row) < 0.05)
    np.testing.assert_allclose(model.principal_stretch(q, EPS)[mid], widening, rtol=2e-3)


def test_plot_shape_draws_the_state(straight):
    model, q, q_open = straight
    ax = plot_shape(model, q, EPS)
    coll = ax.collections[0]
    np.testing.assert_allclose(coll.get_array(), model.energy_density(q, EPS))
    ax = plot_shape(model, q, EPS, field="stretch")
    np.testing.assert_allclose(ax.collections[0].get_array(), model.principal_stretch(q, EPS))
    # the cut's two faces: drawn on each other when closed, apart when the gaps open
    for state, apart in ((q, False), (q_open, True)):
        ax = plot_shape(model, state, EPS)
        lines = [ln.get_xydata() for ln in ax.lines]
        assert len(lines) == 2 * len(model.mesh.faces)
        lower, upper = lines[0], lines[1]
        gap = np.max(np.linalg.norm(upper[1:] - lower[1:], axis=1))   # past the shared tip
        assert (gap > 5e-4) if apart else (gap < 1e-12), gap


def test_plot_shape_refuses_an_unknown_field(straight):
    model, q, _ = straight
    with pytest.raises(ValueError, match=r"field = 'strain' is invalid: allowed 'energy', 'stretch'"):
        plot_shape(model, q, EPS, field="strain")
