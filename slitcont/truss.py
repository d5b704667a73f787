"""The slit-truss model (paper Fig. 3): a Bellini truss with a slit triplet.

Geometry (dimensionless, spring rest length ``l0 = 1``)::

            T = (0, 2(1 - eps))        pinned
            |
            |  spring (rest 1, stiffness ks)
            |
    H ----- R2                        R2 = (x, y_m + lH sin(theta/2))
      \\ theta                         H  = (x - lH cos(theta/2), y_m)
    H ----- R1                        R1 = (x, y_m - lH sin(theta/2))
            |
            |  spring
            |
            B = (0, 0)                 pinned

shown for ``side="right"`` (slit cut from the right, ligament and pivot ``H``
on the left); ``side="left"`` is its mirror image ``x -> -x``. ``y_m = 1 - eps``
is the mid-height. The truss is top-down symmetric, so two coordinates remain:
``x``, the lateral position of the midpoint of ``R1`` and ``R2`` (the midpoint
deflection ``x_m``), and ``theta >= 0``, the opening angle at ``H`` between the
two rigid bars ``R1-H`` and ``H-R2`` (length ``lH`` each). ``theta = 0`` is the
closed slit (``R1 = R2``).

Energy::

    E = ks/2 (|R1 - B| - 1)^2 + ks/2 (|T - R2| - 1)^2
        + kappa_theta/2 theta^2
        + kappa_alpha/2 (alpha_1 - pi/2)^2 + kappa_alpha/2 (alpha_2 - pi/2)^2

with ``alpha_i`` the angle between the spring and the bar at ``R_i`` (``pi/2``
at rest). The closed slit is admissible while ``lambda = dE/dtheta >= 0``
(see docs/design.md, "Complementarity: the slit law").

For ``side="right"`` the right-buckled closed branch (``x > 0``) is the one
on which ``lambda`` crosses zero (at ``eps_o``): buckling towards the cut side
puts the cut side of the mid-section in tension, as in the beam.
"""

from __future__ import annotations

import functools
import math
import numbers
from typing import Literal

import numpy as np
import sympy as sp

from .mechanics import angle_between, bar_end, point, spring, torsional_hinge
from .model import Model

__all__ = [
    "truss_model",
    "truss_joints",
    "truss_symbols",
    "L0",
    "KS",
    "LH",
    "KAPPA_ALPHA",
    "KAPPA_THETA_RATIO",
    "KAPPA_THETA",
    "SIDES",
]

#: Rest length of each spring (the unit of length).
L0 = 1.0
#: Paper default: axial spring stiffness (the unit of stiffness).
KS = 1.0
#: Paper default: length of each rigid bar of the slit triplet.
LH = 0.125
#: Paper default: torsional stiffness of the hinges R1 and R2.
KAPPA_ALPHA = 0.048
#: Paper default: ``kappa_theta = KAPPA_THETA_RATIO * kappa_alpha``.
KAPPA_THETA_RATIO = 3.0
#: Paper default: torsional stiffness of the centre hinge H (``3 * 0.048``).
KAPPA_THETA = KAPPA_THETA_RATIO * KAPPA_ALPHA
#: The allowed values of ``side`` (the edge the slit is cut from).
SIDES = ("right", "left")

Side = Literal["right", "left"]

_JOINTS = ("B", "R1", "H", "R2", "T")


def truss_symbols() -> dict[str, sp.Symbol]:
    """The sympy symbols of the truss model, by name.

    Returns
    -------
    dict
        ``"x"``, ``"theta"`` (coordinates), ``"eps"`` (continuation parameter),
        ``"ks"``, ``"lH"``, ``"kappa_alpha"``, ``"kappa_theta"`` (fixed
        parameters). The coordinates and ``eps`` are real, ``ks`` and ``lH``
        positive, the torsional stiffnesses nonnegative (the ranges
        :func:`truss_model` accepts); sympy symbols with equal names and
        assumptions are equal, so repeated calls return equal symbols.
    """
    return {
        "x": sp.Symbol("x", real=True),
        "theta": sp.Symbol("theta", real=True),
        "eps": sp.Symbol("eps", real=True),
        "ks": sp.Symbol("k_s", positive=True),
        "lH": sp.Symbol("l_H", positive=True),
        "kappa_alpha": sp.Symbol("kappa_alpha", nonnegative=True),
        "kappa_theta": sp.Symbol("kappa_theta", nonnegative=True),
    }


def _check_side(side) -> None:
    if side not in SIDES:
        raise ValueError(f"side = {side!r} is invalid: allowed 'right' or 'left'")


def _is_real_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _check_number(name: str, value, *, low: float, low_strict: bool,
                  high: float | None = None) -> float:
    """``value`` as a float, or a ``ValueError`` naming ``name``, the value and the range."""
    lo = "(" if low_strict else "["
    allowed = f"a finite number in {lo}{low:g}, {high:g})" if high is not None else \
        f"a finite number {'>' if low_strict else '>='} {low:g}"
    if not _is_real_number(value) or not math.isfinite(float(value)):
        raise ValueError(f"{name} = {value!r} is invalid: allowed {allowed}")
    v = float(value)
    if (v <= low if low_strict else v < low) or (high is not None and v >= high):
        raise ValueError(f"{name} = {value!r} is invalid: allowed {allowed}")
    return v


def _joints_symbolic(x, theta, eps, lH, side: Side) -> dict[str, sp.Matrix]:
    """Joint positions as sympy column vectors (see the module docstring).

    ``R1`` is placed on the line ``X = x`` below mid-height; the bar ``R1 -> H``
    points towards the ligament side, tilted up by ``theta/2``; the bar
    ``H -> R2`` is its mirror image in the mid-height line.
    """
    y_m = 1 - eps
    half = theta / 2
    B = point((0, 0))
    T = point((0, 2 * (1 - eps)))
    R1 = point((x, y_m - lH * sp.sin(half)))
    if side == "right":
        # ligament (and H) on the left: bar R1 -> H points left (angle pi - theta/2)
        H = bar_end(R1, lH, sp.pi - half)
        R2 = bar_end(H, lH, half)
    else:
        # mirror image: H on the right
        H = bar_end(R1, lH, half)
        R2 = bar_end(H, lH, sp.pi - half)
    return {"B": B, "R1": R1, "H": H, "R2": R2, "T": T}


def _hinge_angles(j: dict[str, sp.Matrix], side: Side) -> tuple[sp.Expr, sp.Expr]:
    """The spring-bar angles ``alpha_1`` (at R1) and ``alpha_2`` (at R2).

    Each is the signed angle between the bar (towards H) and the spring
    (towards the pinned end), ordered so that it is ``+pi/2`` at rest, far from
    the ``atan2`` cut at ``+-pi``. Mirroring reverses orientation, hence the
    swapped order for ``side="left"``; the two sides' energies are then exact
    mirror images.
    """
    bar1, spring1 = j["H"] - j["R1"], j["B"] - j["R1"]
    bar2, spring2 = j["H"] - j["R2"], j["T"] - j["R2"]
    if side == "right":
        return angle_between(bar1, spring1), angle_between(spring2, bar2)
    return angle_between(spring1, bar1), angle_between(bar2, spring2)


def _energy(s: dict[str, sp.Symbol], side: Side) -> sp.Expr:
    """The truss energy in terms of the symbols ``s`` (parameters left symbolic)."""
    j = _joints_symbolic(s["x"], s["theta"], s["eps"], s["lH"], side)
    alpha_1, alpha_2 = _hinge_angles(j, side)
    rest = sp.pi / 2
    return (spring(j["B"], j["R1"], 1, s["ks"])
            + spring(j["R2"], j["T"], 1, s["ks"])
            + torsional_hinge(s["theta"], 0, s["kappa_theta"])
            + torsional_hinge(alpha_1, rest, s["kappa_alpha"])
            + torsional_hinge(alpha_2, rest, s["kappa_alpha"]))


def _labels() -> dict[str, str]:
    return {
        "eps": r"\varepsilon",
        "x": r"x",
        "x_m": r"x_m",
        "theta": r"\theta",
        "k_s": r"k_s",
        "l_H": r"l_H",
        "kappa_alpha": r"\kappa_\alpha",
        "kappa_theta": r"\kappa_\theta",
    }


def truss_model(ks: float = KS, lH: float = LH, kappa_alpha: float = KAPPA_ALPHA,
                kappa_theta: float | None = None, side: Side = "right") -> Model:
    """The slit-truss model as a :class:`~slitcont.model.Model`.

    Parameters
    ----------
    ks
        Axial stiffness of the two springs (``> 0``; paper: 1).
    lH
        Length of each rigid bar of the slit triplet, in units of the spring
        rest length (``0 < lH < 1``; paper: 0.125).
    kappa_alpha
        Torsional stiffness of the hinges R1 and R2 (rest angle ``pi/2``;
        ``>= 0``; paper: 0.048).
    kappa_theta
        Torsional stiffness of the centre hinge H (rest angle 0; ``>= 0``).
        ``None`` means ``3 * kappa_alpha`` (the paper's choice).
    side
        ``"right"``: slit cut from the right edge, pivot H on the left;
        ``"left"``: the mirror image.

    Returns
    -------
    Model
        ``name="truss"``, ``coords=(x, theta)``, ``param=eps``,
        ``params={ks, l_H, kappa_alpha, kappa_theta: value}`` (kept symbolic
        in the energy, so a compiled problem can change them without
        recompiling), ``unilateral=(theta,)``, ``outputs={"x_m": x, "alpha": alpha_1}`` (the
        spring-bar angle at R1, equal to that at R2 by top-down symmetry; rest pi/2) and
        ``bounds`` 0 < alpha < pi, -pi < theta < pi (the truss's physical range).

    Raises
    ------
    ValueError
        If a stiffness is not a finite number ``>= 0`` (``ks > 0``), ``lH`` is
        not in ``(0, 1)`` or ``side`` is not ``"right"``/``"left"``; the
        message names the argument, its value and the allowed range.

    Notes
    -----
    ``eps`` is the end-shortening strain, positive in compression:
    ``T = (0, 2 (1 - eps))``. On the closed branch (``theta = 0``) the straight
    state buckles in a pitchfork at
    ``eps_b = (1 - sqrt(1 - 4 kappa_alpha / ks)) / 2``; on the buckled branch
    towards the cut side (``x > 0`` for ``side="right"``) the contact
    multiplier ``dE/dtheta`` crosses zero at the opening strain ``eps_o``,
    independent of ``kappa_theta``.

    References
    ----------
    Bellini, P. X. (1972), "The concept of snap-buckling illustrated by a
    simple model", Int. J. Non-Linear Mech. 7, 643-650; the slit-beams paper,
    Fig. 3 and Supplemental Information.
    """
    _check_side(side)
    ks = _check_number("ks", ks, low=0.0, low_strict=True)
    lH = _check_number("lH", lH, low=0.0, low_strict=True, high=1.0)
    kappa_alpha = _check_number("kappa_alpha", kappa_alpha, low=0.0, low_strict=False)
    if kappa_theta is None:
        kappa_theta = KAPPA_THETA_RATIO * kappa_alpha
    kappa_theta = _check_number("kappa_theta", kappa_theta, low=0.0, low_strict=False)

    s = truss_symbols()
    alpha_1, _ = _hinge_angles(_joints_symbolic(s["x"], s["theta"], s["eps"], s["lH"], side), side)
    return Model(
        name="truss",
        energy=_energy(s, side),
        coords=(s["x"], s["theta"]),
        param=s["eps"],
        params={s["ks"]: ks, s["lH"]: lH, s["kappa_alpha"]: kappa_alpha,
                s["kappa_theta"]: kappa_theta},
        unilateral=(s["theta"],),
        outputs={"x_m": s["x"], "alpha": alpha_1},
        labels=_labels(),
        # physical range: the bars fold onto each other at theta = pi, and a spring folds onto its
        # bar at alpha = 0 or pi (beyond, the truss passes through itself; atan2's cut is at pi)
        bounds={s["theta"]: (-math.pi, math.pi), "alpha": (0.0, math.pi)},
        scene_keys={f"model.{key}": s[key].name for key in ("ks", "lH", "kappa_alpha", "kappa_theta")},
        structure_key=("truss", side),
        # an open slit's angle is about moment / kappa_theta: the tolerances on it follow that scale
        # (a stiff hinge's opening of 1e-9 rad is an opening, not round-off)
        coordinate_scale={s["theta"]: s["ks"] / sp.Max(s["ks"], s["kappa_theta"])},
    )


@functools.lru_cache(maxsize=None)
def _joints_function(side: Side):
    s = truss_symbols()
    j = _joints_symbolic(s["x"], s["theta"], s["eps"], s["lH"], side)
    exprs = [list(j[name]) for name in _JOINTS]
    return sp.lambdify((s["x"], s["theta"], s["eps"], s["lH"]), exprs, modules="numpy")


def truss_joints(x: float, theta: float, eps: float, lH: float = LH,
                 side: Side = "right") -> dict[str, np.ndarray]:
    """Positions of the five joints, for drawing.

    Parameters
    ----------
    x
        Lateral position of the midpoint of R1 and R2 (``x_m``).
    theta
        Opening angle at H (radians; ``0`` = closed).
    eps
        End-shortening strain (positive in compression).
    lH
        Bar length (``0 < lH < 1``).
    side
        ``"right"`` or ``"left"`` (see :func:`truss_model`).

    Returns
    -------
    dict
        ``"B", "R1", "H", "R2", "T"`` -> ``numpy`` arrays of shape ``(2,)``
        (same geometry as the energy of :func:`truss_model`).
    """
    _check_side(side)
    lH = _check_number("lH", lH, low=0.0, low_strict=True, high=1.0)
    values = _joints_function(side)(float(x), float(theta), float(eps), lH)
    return {name: np.array(v, dtype=float).reshape(2) for name, v in zip(_JOINTS, values)}


def model_from_spec(spec) -> Model:
    """The truss of a scene's ``[model]`` table (a validated :class:`slitcont.scene.TrussSpec`)."""
    return truss_model(ks=spec.ks, lH=spec.lH, kappa_alpha=spec.kappa_alpha,
                       kappa_theta=spec.kappa_theta, side=spec.side)
