"""Rules of a beam's geometry shared by the scene format and the models (stated once).

Light to import: no sympy, no CasADi.
"""

from __future__ import annotations

__all__ = ["SLIT_Z", "SLIT_S", "SLIT_S_MIN", "SLIT_S_MIN_WHY", "SIDES", "WIDTH"]

#: A slit's height from mid-length: strictly between the clamps, ``-0.5 < z < 0.5``.
SLIT_Z = (-0.5, 0.5)
#: A slit's depth as a fraction of the width: ``0 < s < 1`` (a cut through the whole beam
#: would split it).
SLIT_S = (0.0, 1.0)
#: The shallowest slit a scene accepts. Shallower, the fibre law's edge strip is stiffer than
#: ~600 EA L (its compliance falls as s^2): its opening, about its contact force over that
#: stiffness, sinks below what the solver resolves, the relaxations of its eight nearly
#: coincident strips stop converging, and the beam is the unslit one to within the model's
#: error anyway (at s = 0.01-0.05 the slit opens smoothly and the states are the unslit beam's
#: lb and rb; tests/test_limits.py).
SLIT_S_MIN = 0.01
SLIT_S_MIN_WHY = ("a shallower cut is the intact section to within what the rod resolves; "
                  "remove the slit for the unslit beam")
#: The deepest slit whose faces may slide (``slit_sliding``): the end of the continuum cells'
#: table of the closed cut's shear compliance (``slitcont.beam.SLIDING_TABLE``).
SLIDING_S_MAX = 0.98
#: The edges a slit is cut from.
SIDES = ("right", "left")
#: The beam's width ``t`` (units of its length): ``0 < t < 0.5``.
WIDTH = (0.0, 0.5)
