"""A mechanical model: a symbolic energy, its coordinates and what to record.

Models know nothing of continuation. They hand a sympy energy to
:class:`slitcont.problem.EnergyProblem`, the layer below.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import sympy as sp

__all__ = ["Model"]


@dataclass(frozen=True)
class Model:
    """A symbolic energy ``E(q; p, params)``.

    Attributes
    ----------
    name
        Short name (``"truss"``, ``"beam"``).
    energy
        The potential energy, a sympy expression.
    coords
        The generalised coordinates ``q`` (sympy symbols), in order.
    param
        The continuation parameter (for the slit models the end-shortening
        strain ``eps``, positive in compression).
    params
        Fixed parameters with their values (symbol -> float).
    unilateral
        Coordinates constrained to ``>= 0`` (slit opening angles).
    outputs
        Named observables recorded at every point (e.g. ``"x_m"``), sympy
        expressions of ``coords``, ``param`` and ``params``.
    labels
        TeX labels of symbols and outputs, for plots.
    bounds
        Physical range of coordinates (symbol -> (lo, hi)) or outputs (name -> (lo, hi));
        branches end where they leave it.
    scene_keys
        Scene keys (dotted, e.g. ``"model.kappa_theta"``) -> names of the fixed
        parameters they set: the parameters a two-parameter continuation may vary.
    unilateral_groups
        For each unilateral coordinate, the index of the physical slit it belongs
        to (a fibre slit law has several contact coordinates per slit); None: each
        coordinate is its own slit.
    coordinate_scale, residual_scale
        Typical magnitudes of some coordinates and of their residuals (a number or a sympy
        expression of the fixed parameters; the others 1): the engine's tolerances are relative
        to them (an opening ``q_i`` within ``admissibility_tol * coordinate_scale_i`` of 0 is
        closed).
    structure_key
        What the symbolic energy's structure depends on (e.g. a beam's layout), or None: the
        compiled problem is cached by it, so a cache hit hashes no expression.
    """

    name: str
    energy: sp.Expr
    coords: tuple[sp.Symbol, ...]
    param: sp.Symbol
    params: Mapping[sp.Symbol, float] = field(default_factory=dict)
    unilateral: tuple[sp.Symbol, ...] = ()
    outputs: Mapping[str, sp.Expr] = field(default_factory=dict)
    labels: Mapping[str, str] = field(default_factory=dict)
    bounds: Mapping[sp.Symbol | str, tuple[float, float]] = field(default_factory=dict)
    scene_keys: Mapping[str, str] = field(default_factory=dict)
    unilateral_groups: tuple[int, ...] | None = None
    structure_key: object = None
    coordinate_scale: Mapping[sp.Symbol, object] = field(default_factory=dict)
    residual_scale: Mapping[sp.Symbol, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "coords", tuple(self.coords))
        object.__setattr__(self, "unilateral", tuple(self.unilateral))
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))
        object.__setattr__(self, "outputs", MappingProxyType(dict(self.outputs)))
        object.__setattr__(self, "labels", MappingProxyType(dict(self.labels)))
        object.__setattr__(self, "bounds", MappingProxyType(dict(self.bounds)))
        object.__setattr__(self, "scene_keys", MappingProxyType(dict(self.scene_keys)))

    def latex(self) -> str:
        """The energy as LaTeX."""
        return sp.latex(self.energy)

    def problem(self, **options):
        """Compile to an :class:`~slitcont.problem.EnergyProblem` (cached by structure)."""
        from .problem import EnergyProblem

        return EnergyProblem.from_sympy(self.energy, self.coords, self.param, params=dict(self.params),
                                        unilateral=self.unilateral, outputs=dict(self.outputs),
                                        bounds=dict(self.bounds),
                                        unilateral_groups=self.unilateral_groups,
                                        structure_key=self.structure_key,
                                        coordinate_scale=self._scales(self.coordinate_scale),
                                        residual_scale=self._scales(self.residual_scale), **options)

    def _scales(self, given: Mapping) -> list | None:
        if not given:
            return None
        unknown = set(given) - set(self.coords)
        if unknown:
            raise ValueError(f"scales given for {sorted(map(str, unknown))}, which are not coordinates")
        return [given.get(c, 1.0) for c in self.coords]
