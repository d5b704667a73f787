"""Export a continuum state to VTK/XDMF (ParaView) through meshio."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["export_state"]

_CELL = {"Q9": "quad9", "T6": "triangle6"}


def export_state(model, q, eps: float, path) -> Path:
    """Write the deformed mesh with displacement, energy density and principal stretch.

    ``path``'s suffix chooses the format (``.vtu``, ``.xdmf``, ...). Points are the deformed
    positions (``z = 0``); ``displacement`` per node, ``energy_density`` (units of ``E``) and
    ``principal_stretch`` per element. Needs meshio, and h5py for XDMF
    (``pip install 'slitcont[continuum]'``).
    """
    import meshio

    x = model.positions(q, eps)
    X = model.mesh.X
    mesh = meshio.Mesh(np.c_[x, np.zeros(len(x))], [(_CELL[model.mesh.kind], model.mesh.elements)],
                       point_data={"displacement": np.c_[x - X, np.zeros(len(x))]},
                       cell_data={"energy_density": [model.energy_density(q, eps)],
                                  "principal_stretch": [model.principal_stretch(q, eps)]})
    p = Path(path)
    meshio.write(p, mesh)
    return p
