"""Symbolic primitives of planar mechanics: points, springs, hinges and bars.

Models assemble their potential energy from these small pieces instead of
typing one long formula, so that every term can be read (and tested) on its
own. Everything here is plain sympy built from smooth functions only
(``sqrt``, ``sin``, ``cos``, ``atan2``), which the CasADi translator
(:mod:`slitcont._translate`) supports; nothing non-smooth such as ``Abs`` or
``sign`` is produced.

Conventions
-----------
* Points and vectors are 2D, given as anything of length 2 (tuple, list,
  ``sympy.Matrix``); results are ``sympy.Matrix`` column vectors ``(x, y)``.
* Angles are in radians, measured counter-clockwise (from the ``+x`` axis for
  directions, from the first vector to the second for angles between vectors).
* Lengths and stiffnesses are in the model's units (the slit models are
  dimensionless: lengths in units of ``l0``, energies in units of ``ks l0^2``).
"""

from __future__ import annotations

from typing import Sequence, Union

import sympy as sp

__all__ = [
    "point",
    "distance",
    "spring",
    "torsional_hinge",
    "cross",
    "dot",
    "angle_between",
    "bar_end",
]

PointLike = Union[sp.Matrix, Sequence[sp.Expr]]

_HALF = sp.Rational(1, 2)


def point(p: PointLike) -> sp.Matrix:
    """A 2D point (or vector) as a ``2 x 1`` sympy column matrix.

    Parameters
    ----------
    p
        Two coordinates ``(x, y)``: a tuple, list or sympy Matrix.

    Returns
    -------
    sympy.Matrix
        The column vector ``[x, y]^T``.

    Raises
    ------
    ValueError
        If ``p`` does not have exactly two components.
    """
    m = sp.Matrix(p)
    if m.shape not in ((2, 1), (1, 2)):
        raise ValueError(f"a 2D point needs exactly 2 components, got shape {m.shape}: {p!r}")
    return m.reshape(2, 1)


def cross(a: PointLike, b: PointLike) -> sp.Expr:
    """The scalar 2D cross product ``a_x b_y - a_y b_x``.

    Positive when ``b`` lies counter-clockwise of ``a`` (within half a turn).
    """
    a, b = point(a), point(b)
    return a[0] * b[1] - a[1] * b[0]


def dot(a: PointLike, b: PointLike) -> sp.Expr:
    """The dot product ``a_x b_x + a_y b_y``."""
    a, b = point(a), point(b)
    return a[0] * b[0] + a[1] * b[1]


def distance(p1: PointLike, p2: PointLike) -> sp.Expr:
    """The Euclidean distance ``|p2 - p1|`` (a ``sqrt``, smooth away from ``p1 = p2``)."""
    d = point(p2) - point(p1)
    return sp.sqrt(d[0] ** 2 + d[1] ** 2)


def spring(p1: PointLike, p2: PointLike, rest_length: sp.Expr, k: sp.Expr) -> sp.Expr:
    """Energy of a linear (axial) spring between two points.

    Parameters
    ----------
    p1, p2
        The end points of the spring.
    rest_length
        The unstretched length ``l`` (length units, ``> 0``).
    k
        Axial stiffness (energy per length squared, ``>= 0``).

    Returns
    -------
    sympy.Expr
        ``k/2 (|p2 - p1| - l)^2``: zero at the rest length, equal for stretching
        and compression.
    """
    return _HALF * k * (distance(p1, p2) - rest_length) ** 2


def torsional_hinge(angle: sp.Expr, rest_angle: sp.Expr, k: sp.Expr) -> sp.Expr:
    """Energy of a linear torsional spring.

    Parameters
    ----------
    angle
        The hinge angle (radians).
    rest_angle
        The angle at which the hinge carries no moment (radians).
    k
        Torsional stiffness (energy per radian squared, ``>= 0``).

    Returns
    -------
    sympy.Expr
        ``k/2 (angle - rest_angle)^2``.
    """
    return _HALF * k * (angle - rest_angle) ** 2


def angle_between(a: PointLike, b: PointLike) -> sp.Expr:
    """The signed angle from vector ``a`` to vector ``b``.

    Parameters
    ----------
    a, b
        Two non-zero 2D vectors.

    Returns
    -------
    sympy.Expr
        ``atan2(a x b, a . b)`` in ``(-pi, pi]``: positive when ``b`` is reached
        from ``a`` by a counter-clockwise rotation of less than half a turn.

    Notes
    -----
    The expression is smooth (analytic) wherever ``a`` and ``b`` are non-zero
    and not antiparallel; at ``b = -a`` it jumps from ``pi`` to ``-pi``. Choose
    the order of ``a`` and ``b`` so that the configurations of interest stay
    well away from that cut (e.g. rest angle ``pi/2``, not ``pi``). It does not
    depend on the lengths of ``a`` and ``b``.
    """
    return sp.atan2(cross(a, b), dot(a, b))


def bar_end(start: PointLike, length: sp.Expr, angle: sp.Expr) -> sp.Matrix:
    """The far end of a rigid bar.

    Parameters
    ----------
    start
        The start point of the bar.
    length
        The bar length (length units, ``> 0``).
    angle
        The direction of the bar, counter-clockwise from the ``+x`` axis
        (radians).

    Returns
    -------
    sympy.Matrix
        ``start + length (cos(angle), sin(angle))``.
    """
    return point(start) + length * sp.Matrix([sp.cos(angle), sp.sin(angle)])
