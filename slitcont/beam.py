"""The multi-hinge beam: a clamped-clamped discrete Reissner rod with slits.

Geometry and units
------------------
Dimensionless: the beam's length ``L = 1``, Young's modulus ``E = 1``, unit
depth. The beam has width ``t`` (so ``EA = t``, ``EI = t^3/12``) and is
clamped at ``(0, 0)`` and ``(0, 1 - eps)``; ``eps`` is the end-shortening
strain, positive in compression (the continuation parameter). The energy is
divided by ``EA L``: energies are in units of ``E t L`` (the truss's ``ks l0^2``),
forces in units of ``EA`` and moments in units of ``EA L``, so the normalised
stiffnesses are ``EA = 1``, ``EI = t^2/12`` and ``GA_s = kappa_s / (2 (1 + nu))``
(Timoshenko, ``kappa_s = 5/6``, ``nu = 0.49`` for the paper's rubber).

The rod (Reissner 1972; Simo & Vu-Quoc 1986), discretised in ``N`` segments
on a piecewise-uniform grid with a node at mid-length and at every slit:

- node ``j`` (``j = 0..N``, rest arclength ``S_j``) at
  ``r_j = (u_j, (1 - eps) S_j + v_j)``; the clamped end nodes are fixed
  (``u = v = 0``), so the clamps hold exactly and ``q = 0`` is the straight,
  uniformly compressed state at every ``eps``;
- segment ``i`` (rest length ``D_i``, chord ``d_i`` from its start to its end
  point) has a section rotation ``phi_i`` (a coordinate with shear; the chord
  angle ``atan2(-d_x, d_y)`` without), tangent ``t = (-sin phi, cos phi)`` and
  normal ``n = (cos phi, sin phi)``; axial strain ``e_i = d_i.t / D_i - 1``
  and shear strain ``g_i = d_i.n / D_i`` (without shear ``e_i = |d_i|/D_i - 1``)
  store ``D_i/2 (EA e_i^2 + GA_s g_i^2)``;
- interior node ``j`` is a hinge ``EI / h_j (phi_j - phi_{j-1})^2 / 2`` with
  ``h_j = (D_{j-1} + D_j)/2``; the clamps are half-cell hinges
  ``EI/(D/2) phi^2 / 2`` (rotation 0 at the walls). The scheme is second order
  in the segment length.

Slits
-----
A slit ``Slit(side, z, s)`` cuts a fraction ``s`` of the width from the
``side`` edge at height ``z`` (from mid-length), i.e. at arclength
``z + 1/2``, where the grid has a node. At a slit node the section splits into
a lower face (the end of the lower segment, centre ``R1 = r_j``) and an upper
face (centre ``R2``); a face rotation ``psi`` (a coordinate) carries the two
half-hinges ``2 EI/h ((psi - T/2 - phi_{j-1})^2 + (phi_j - psi - T/2)^2) / 2``,
where ``T = +-Theta`` (``+`` for a right slit) is the crack's relative rotation.
The crack is a set of *strips* (unilateral coordinates ``g_k >= 0``): strip
``k`` opens by rotating the upper face about a pivot on the ligament side at
distance ``e_k`` from the centre line, with stiffness ``K_k``::

    Theta = sum_k g_k,   A = sum_k e_k g_k,
    R2 = R1 + 2 A sin(Theta/2)/Theta * t(psi),     E_crack = sum_k K_k g_k^2 / 2

(for one strip this is exactly the truss's R1-H-R2 triplet: ``R1, R2`` at
``-+ e sin(Theta/2)`` along the section's tangent from the pivot line).
Closed (all ``g_k = 0``) the slit *is* the intact hinge (``psi`` relaxes to
the mean rotation, the energy and every equilibrium are those of the unslit
beam). The multiplier of strip ``k`` is ``lambda_k = dE/dg_k = e_k P - M``
(right slit; ``P`` compression, ``M`` the moment, tension on the cut side
positive): closed admissible while the section force's eccentricity ``M/P``
is below ``e_k`` (docs/design.md sign convention, ``lambda >= 0`` closed).

Three opening laws (``slit_law``):

``"fibre"`` (default)
    ``n`` strips over the cut depth ``[0, s]`` (in units of ``t``): strip
    ``k`` spans ``[a_{k-1}, a_k]`` and reproduces the crack-compliance
    increment of an edge crack growing through it (Tada, Paris & Irwin,
    edge-cracked strip in bending ``F_M`` and tension ``F_N``)::

        1/K_k = 72 pi / t * int a F_M(a)^2 da,
        e_k   = t/6 * int a F_M F_N da / int a F_M^2 da,

    so that with strips ``1..m`` open the crack's ``(M, N)`` compliance is
    Tada's for depth ``a_m``, and strip ``k`` is closed exactly while the
    stress intensity factor of a crack reaching it is negative (smooth crack
    closure). ``e_1 -> t/6`` (the kern) at the edge and grows with depth: the
    slit opens progressively from the edge; when the whole cut is open the
    section rotates about the ligament with the full Tada compliance.
``"continuum"``
    The fibre law's strips with the stiffness of the open cut at finite strain, computed by the
    continuum tier's cells: strip ``k`` gets ``K_k (1 + beta P / (1 - a_k))`` (``a_k`` its mid-depth
    per ``t``, ``P`` the beam's buckling force :func:`slit_reference_force`, ``beta(s, P)`` from
    :data:`CONTINUUM_SLIT_TABLE`): the ligament behind a strip, compressed by ``P / (1 - a_k)``,
    stiffens it (:func:`continuum_strip_factors`). Constants of the beam: the energy is the fibre
    law's (without the neo-Hookean section's stretch factor on the strips, whose place the cells'
    stiffening takes). Valid for ``0.2 <= s <= 0.95`` and the widths whose buckling force the cells
    cover (:func:`continuum_widths`).
``"pivot"``
    One strip: the single-pivot triplet, pivot offset ``l_H`` (default the
    kern ``t/6``) and stiffness ``1/K = 72 pi / t * int_0^s a F_M^2 da``
    (Tada's bending compliance of the whole cut).

The section's material (``material``): ``"hookean"`` (the default) is the linear law above in
the reference section; ``"neo-hookean"`` stretches a segment by the uniaxial neo-Hookean law
(:func:`axial_energy`) and scales every hinge and strip stiffness by the incremental bending
factor of the current section (:func:`bending_factor`; a hinge at the mean stretch of the
segments it joins, a slit's strips at the mean stretch over one width of beam around the slit,
:func:`crack_window`), the continuum tier's rubber. ``slit_sliding`` lets each slit's faces
slide along the cut (a coordinate ``w_j``, ``R2 += w_j n(psi)``, energy ``w_j^2 / (2 t f(s))``
with ``f`` the closed cut's shear compliance from the continuum's cells,
:func:`sliding_compliance`); without it a closed slit is exactly the intact hinge.

Imperfections (select the buckling direction): a lateral force at mid-length
(``"force"``, in units of ``EA``, ``+`` pushes towards ``+x``), a stress-free
lateral offset of the first buckling mode (``"offset"``, the mid-length
amplitude, in units of ``L``), or a rigid indenter at mid-length
(``"indenter"``: the mid-length point stays on the side ``sign(magnitude)`` of
``x_in``; needs ``magnitude * x_in > 0``, the beam pre-deflected to ``x_in``
as in the paper's experiments).

Everything here is symbolic model building (sympy) plus small numeric helpers
(the Tada integrals, the beam's shape for drawing); the model knows nothing of
continuation.

References
----------
Reissner, E. (1972), On one-dimensional finite-strain beam theory: the plane
problem, ZAMP 23, 795-804. Simo, J. C. & Vu-Quoc, L. (1986), Comput. Methods
Appl. Mech. Eng. 58, 79-116. Tada, H., Paris, P. C. & Irwin, G. R. (2000), The
Stress Analysis of Cracks Handbook, 3rd ed., ASME, pp. 52-54 (edge-cracked
strip: tension and pure bending). Rice, J. R. & Levy, N. (1972), The
part-through surface crack in an elastic plate, J. Appl. Mech. 39, 185-194
(line-spring model). Timoshenko, S. P. & Gere, J. M. (1961), Theory of Elastic
Stability, sec. 2.7 (shear correction).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
import sympy as sp

from .geometry import SLIDING_S_MAX, SLIT_S, SLIT_Z
from .model import Model

__all__ = [
    "Slit",
    "Imperfection",
    "BeamLayout",
    "BeamModel",
    "beam_model",
    "beam_layout",
    "beam_params",
    "beam_shape",
    "proportional_counts",
    "tada_bending_factor",
    "tada_tension_factor",
    "crack_integrals",
    "strip_law",
    "cut_moment",
    "shear_stiffness",
    "buckling_strain",
    "NU",
    "SHEAR_FACTOR",
    "SLIT_LAWS",
    "STRIPS",
    "MATERIALS",
    "SLIDING_TABLE",
    "sliding_compliance",
    "axial_energy",
    "bending_factor",
    "compressive_force",
    "crack_window",
    "CONTINUUM_SLIT_TABLE",
    "CONTINUUM_FORCES",
    "continuum_slit_beta",
    "continuum_strip_factors",
    "ligament_weights",
    "slit_reference_force",
    "continuum_widths",
]

#: Poisson ratio of the paper's rubber (FEM: nu = 0.49).
NU = 0.49
#: Timoshenko shear factor of a rectangular section.
SHEAR_FACTOR = 5.0 / 6.0
#: The slit laws.
SLIT_LAWS = ("fibre", "pivot", "continuum")
#: Default number of strips of the fibre law.
STRIPS = 8
#: The section materials: Hooke's law in the reference section, or the incompressible neo-Hookean
#: solid in the current section (the continuum tier's rubber).
MATERIALS = ("hookean", "neo-hookean")
#: The closed frictionless cut's compliance in shear, ``E delta / Q`` against the cut depth ``s``:
#: computed once by the continuum tier (:func:`slitcont.continuum.cells.sliding_compliance`,
#: density 8, a strip of length 4 W, the faces bonded against frictionless; regenerate with
#: ``python benchmarks/bench_slit_cells.py``; ``tests/test_slit_sliding.py`` recomputes entries).
#: Mesh error: +6.5 %, +1.6 %, +2.5 % at s = 0.2, 0.6, 0.95 to density 12 (docs/continuum.md).
SLIDING_TABLE = (
    (0.02, 9.81092e-07),
    (0.05, 7.69301e-05),
    (0.1, 0.0016147),
    (0.15, 0.00861254),
    (0.2, 0.0269266),
    (0.25, 0.0646288),
    (0.3, 0.128129),
    (0.35, 0.227329),
    (0.4, 0.368181),
    (0.45, 0.558954),
    (0.5, 0.808947),
    (0.55, 1.12835),
    (0.6, 1.52222),
    (0.65, 2.00451),
    (0.7, 2.58954),
    (0.75, 3.31855),
    (0.8, 4.21298),
    (0.85, 5.38404),
    (0.9, 6.99446),
    (0.95, 9.57951),
    (0.98, 12.4522),
)
#: The continuum slit law's ligament stiffening ``beta``: rows ``(s, (beta at each force of
#: CONTINUUM_FORCES))``, ``None`` where the cell's cut did not open; strip ``k`` of the fibre law gets the
#: stiffness ``K_k (1 + beta P / (1 - a_k))`` (:func:`continuum_strip_factors`). Computed once by the
#: continuum tier (``python benchmarks/bench_slit_law_cells.py``): at each s and force a finite-strain cell
#: of the cut (density 8, 4 widths long, its ends turned -+ 1/2 the rotation) is traced through the cut's
#: opening and beta fitted to its moment at the cut with the rod's own pivot geometry
#: (:func:`slitcont.continuum.cells.open_cut_stiffness_factor`; residual at most 0.037 P W at s = 0.2,
#: 0.023 at s >= 0.3). s = 0.75 and 0.85 are held out (their cells test the interpolation in s), and so is
#: every slit off mid-height; at s = 0.1 the fibre law's kinematics does not describe the cell (residual
#: 0.06 P W), so the table starts at 0.2 (docs/beam.md, *The continuum slit law*).
CONTINUUM_SLIT_TABLE = (
    (0.2, (None, 24.0937, 14.4753, 10.4208, 7.9096, 6.1685, 4.2063, 2.9033)),
    (0.3, (None, 12.0391, 9.1789, 7.8869, 6.9863, 6.2726, 5.3815, 4.6682)),
    (0.4, (9.0568, 8.259, 7.6776, 7.1498, 6.7776, 6.384, 5.8104, 5.3004)),
    (0.5, (7.6025, 8.0651, 7.905, 7.5869, 7.2858, 6.9247, 6.2831, 6.2246)),
    (0.6, (8.2341, 8.7734, 8.549, 8.2804, 7.8462, 7.2305, 7.124, 7.8219)),
    (0.7, (11.4167, 10.7751, 10.0767, 9.1448, 7.9864, 7.8065, 8.61, 10.0281)),
    (0.8, (15.1594, 13.5821, 11.1884, 10.1346, 9.7144, 9.5235, 10.6531, 9.9094)),
    (0.9, (21.0077, 15.8653, 13.6766, 12.878, 12.064, 11.2415, 10.3011, 10.0082)),
    (0.95, (25.089, 19.92, 15.2367, 12.9629, 11.4265, 10.5225, 9.8637, 9.8124)),
)
#: The compressive forces of the cells (units of ``E W``, i.e. ``EA``); the law's reference force must lie
#: between the first and the last.
CONTINUUM_FORCES = (0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.065, 0.08)
#: The largest sliding stiffness ``1 / (t E delta / Q)`` used (units ``EA / L``): a shallower
#: cut's sliding (compliance below 1e-6 L / EA: s below about 0.03 at t = 0.125) is that of this
#: stiffness, a difference below 1e-6 L / EA in a beam whose shear compliance is 3.6 L / EA.
SLIDING_STIFFNESS_MAX = 1e6
#: Coefficients of ``2 sin(x/2)/x`` (Taylor, even powers of x): error < 3e-8 for |x| < 2.
_SINC = (1.0, -1.0 / 24.0, 1.0 / 1920.0, -1.0 / 322560.0, 1.0 / 92897280.0)

Side = Literal["right", "left"]
SlitLaw = Literal["fibre", "pivot", "continuum"]
Material = Literal["hookean", "neo-hookean"]


# ----------------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class Slit:
    """One slit.

    Attributes
    ----------
    side
        The cut edge, ``"right"`` (``+x``) or ``"left"``.
    z
        Height from mid-length, ``-0.5 < z < 0.5`` (length units, ``L = 1``; the clamps are at
        ``+-0.5``; the rule is :data:`slitcont.geometry.SLIT_Z`).
    s
        Depth of the cut as a fraction of the width, ``0 < s < 1``.
    """

    side: Side
    z: float
    s: float

    def __post_init__(self) -> None:
        if self.side not in ("right", "left"):
            raise ValueError(f"Slit.side = {self.side!r} is invalid: allowed 'right' or 'left'")
        for name, (lo, hi) in (("z", SLIT_Z), ("s", SLIT_S)):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) \
                    or not lo < v < hi:
                raise ValueError(f"Slit.{name} = {v!r} is invalid: allowed {lo:g} < {name} < {hi:g}")
            object.__setattr__(self, name, float(v))

    @property
    def sign(self) -> int:
        """+1 for a right slit (opens under tension on the +x edge), -1 for a left one."""
        return 1 if self.side == "right" else -1


@dataclass(frozen=True)
class Imperfection:
    """A symmetry-breaking imperfection (see the module docstring).

    Attributes
    ----------
    kind
        ``"force"``, ``"offset"`` or ``"indenter"``.
    magnitude
        Force (units of ``EA``), offset amplitude (units of ``L``); for the
        indenter only its sign counts (the side the beam is kept on).
    x_in
        Indenter position (units of ``L``); only for ``"indenter"``.
    """

    kind: Literal["force", "offset", "indenter"]
    magnitude: float
    x_in: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("force", "offset", "indenter"):
            raise ValueError(f"Imperfection.kind = {self.kind!r} is invalid: allowed 'force', 'offset', "
                             "'indenter'")
        if not math.isfinite(float(self.magnitude)):
            raise ValueError(f"Imperfection.magnitude = {self.magnitude!r} is not finite")
        if self.kind == "indenter":
            x_in = 0.0 if self.x_in is None else float(self.x_in)
            if not math.isfinite(x_in) or x_in * float(self.magnitude) <= 0:
                raise ValueError(
                    f"indenter with magnitude = {self.magnitude!r}, x_in = {self.x_in!r}: the rigid "
                    "indenter must pre-deflect the beam (magnitude * x_in > 0, e.g. magnitude = 1, "
                    "x_in = 0.0125 keeps x_m >= 0.0125); at x_in = 0 it touches the straight beam "
                    "with zero force for every eps, which selects no direction")
            object.__setattr__(self, "x_in", x_in)
        elif self.x_in is not None:
            raise ValueError(f"Imperfection.x_in is only allowed with kind='indenter', got {self.x_in!r}")


# ----------------------------------------------------------------------------- Tada
def tada_bending_factor(a):
    """Geometry factor ``F_M(a)`` of an edge crack (depth ``a W``) in a strip under pure bending.

    ``K_I = sigma_M sqrt(pi a W) F_M(a)``, ``sigma_M = 6 M / W^2``; better than
    0.5 % for any ``a`` (Tada, Paris & Irwin, p. 54). ``F_M(0) = 1.122``.
    """
    a = np.asarray(a, dtype=float)
    x = np.pi * a / 2
    root = np.sqrt(np.where(x > 0, np.tan(x) / np.where(x > 0, x, 1.0), 1.0))
    return root * (0.923 + 0.199 * (1 - np.sin(x)) ** 4) / np.cos(x)


def tada_tension_factor(a):
    """Geometry factor ``F_N(a)`` of an edge crack in a strip under tension (``sigma = N / W``).

    Better than 0.5 % for any ``a`` (Tada, Paris & Irwin, p. 52). ``F_N(0) = 1.122``.
    """
    a = np.asarray(a, dtype=float)
    x = np.pi * a / 2
    root = np.sqrt(np.where(x > 0, np.tan(x) / np.where(x > 0, x, 1.0), 1.0))
    return root * (0.752 + 2.02 * a + 0.37 * (1 - np.sin(x)) ** 3) / np.cos(x)


@functools.lru_cache(maxsize=4096)
def crack_integrals(a0: float, a1: float) -> tuple[float, float, float]:
    """``(int a F_M^2, int a F_M F_N, int a F_N^2)`` over ``[a0, a1]`` (crack depth / width).

    Tada's compliances of an edge crack of depth ``a W`` per unit depth
    (plane stress, ``E = 1``) are ``c_MM = 72 pi / W^2 I_MM``,
    ``c_MN = 12 pi / W I_MN``, ``c_NN = 2 pi I_NN`` (rotation per moment,
    opening per force) for ``[a0, a1] = [0, a]``.
    """
    from scipy.integrate import quad

    if not 0 <= a0 <= a1 < 1:
        raise ValueError(f"crack_integrals needs 0 <= a0 <= a1 < 1, got {a0}, {a1}")
    fm = lambda a: float(tada_bending_factor(a))  # noqa: E731
    fn = lambda a: float(tada_tension_factor(a))  # noqa: E731
    opts = dict(epsabs=0.0, epsrel=1e-12, limit=200)
    return (quad(lambda a: a * fm(a) ** 2, a0, a1, **opts)[0],
            quad(lambda a: a * fm(a) * fn(a), a0, a1, **opts)[0],
            quad(lambda a: a * fn(a) ** 2, a0, a1, **opts)[0])


def strip_law(t: float, s: float, law: SlitLaw = "fibre", strips: int = STRIPS,
              pivot_offset: float | None = None, force: float | None = None) -> list[tuple[float, float]]:
    """Pivot offsets and stiffnesses ``[(e_k, K_k)]`` of a slit's strips (normalised units).

    Parameters
    ----------
    t
        Beam width (units of ``L``).
    s
        Cut depth as a fraction of ``t``.
    law
        ``"fibre"`` (``strips`` strips of equal depth over ``[0, s]``), ``"continuum"`` (the same
        strips, their stiffnesses times :func:`continuum_strip_factors` at ``force``) or
        ``"pivot"`` (one strip).
    strips
        Number of strips of the fibre law.
    pivot_offset
        Pivot offset ``l_H`` of the pivot law (units of ``L``); default ``t/6``.
    force
        The continuum law's compressive force (units of ``EA``; required by it, unused otherwise).

    Returns
    -------
    list of (float, float)
        ``e_k`` (distance of strip ``k``'s pivot from the centre line towards
        the ligament, units of ``L``) and ``K_k`` (its rotational stiffness,
        units of ``EA L``), ordered from the cut edge inwards.
    """
    if law not in SLIT_LAWS:
        raise ValueError(f"slit_law = {law!r} is invalid: allowed {', '.join(map(repr, SLIT_LAWS))}")
    if law == "pivot":
        i_mm = crack_integrals(0.0, float(s))[0]
        e = t / 6.0 if pivot_offset is None else float(pivot_offset)
        return [(e, t / (72.0 * math.pi * i_mm))]
    if int(strips) < 1:
        raise ValueError(f"strips = {strips!r} is invalid: allowed an integer >= 1")
    edges = np.linspace(0.0, float(s), int(strips) + 1)
    out = []
    for a0, a1 in zip(edges[:-1], edges[1:]):
        i_mm, i_mn, _ = crack_integrals(float(a0), float(a1))
        out.append((t / 6.0 * i_mn / i_mm, t / (72.0 * math.pi * i_mm)))
    if law == "continuum":
        if force is None:
            raise ValueError("slit_law = 'continuum' needs the force its strips are taken at (force=, units of EA)")
        out = [(e, K * float(k)) for (e, K), k in zip(out, continuum_strip_factors(s, force, int(strips)))]
    return out


def cut_moment(theta: float, P: float, strips: Sequence[tuple[float, float]], factor: float = 1.0) -> float:
    """The moment an open slit of the rod carries at crack rotation ``theta`` under the force ``P``.

    The rod's crack (module docstring) between two faces turned by ``-+ theta/2`` from the line of a
    compressive force ``P`` through both face centres (the symmetric cell of
    :func:`slitcont.continuum.cells.open_cut_response`): the strips ``[(e_k, K_k)]`` (of
    :func:`strip_law`, stiffnesses times ``factor``) share ``theta = sum g_k``, each open one at
    ``K_k g_k + P s(theta) e_k = nu`` (``s(x) = 2 sin(x/2)/x``), closed where ``nu < P s e_k``;
    ``M = nu + P A s'(theta)`` with ``A = sum e_k g_k``: the exact pivot geometry, whose lever falls
    as ``cos(theta/2)`` for one strip. Consistent units (``M`` in ``K`` times radians, ``P e``);
    ``theta >= 0`` radians, ``P >= 0``. Returns ``M`` about the lower face's centre, tension on the
    cut side positive.
    """
    from scipy.optimize import brentq

    theta, P = float(theta), float(P)
    if not (math.isfinite(theta) and theta >= 0 and math.isfinite(P) and P >= 0):
        raise ValueError(f"cut_moment needs theta >= 0 and P >= 0, got theta = {theta!r}, P = {P!r}")
    e = np.array([a for a, _ in strips], dtype=float)
    K = float(factor) * np.array([b for _, b in strips], dtype=float)
    if theta < 1e-12:
        return float(P * e.min())
    sinc = 2 * math.sin(theta / 2) / theta
    dsinc = (theta * math.cos(theta / 2) - 2 * math.sin(theta / 2)) / theta ** 2
    lo = P * sinc * e.min()
    nu = brentq(lambda v: np.maximum(0.0, (v - P * sinc * e) / K).sum() - theta, lo,
                lo + 2.0 * theta * K.sum() + P * sinc * np.ptp(e) + 1e-300, xtol=1e-15, rtol=1e-14)
    g = np.maximum(0.0, (nu - P * sinc * e) / K)
    return float(nu + P * float(e @ g) * dsinc)


def shear_stiffness(nu: float = NU, shear_factor: float = SHEAR_FACTOR) -> float:
    """Normalised shear stiffness ``GA_s / EA = kappa_s / (2 (1 + nu))``."""
    return shear_factor / (2.0 * (1.0 + nu))


def axial_energy(e, material: Material = "hookean"):
    """Stretching energy per unit rest length of a section at axial strain ``e`` (units of ``EA``).

    ``"hookean"``: ``e^2 / 2``. ``"neo-hookean"``: the section as incompressible neo-Hookean fibres
    in uniaxial stress (plane stress, both transverse stretches ``lambda^-1/2``),
    ``(lambda^2/2 + 1/lambda - 3/2) / 3`` with ``lambda = 1 + e`` and ``mu = EA / 3``; its
    compressive force ``(1/lambda^2 - lambda) / 3`` is ``e + 2 e^2 + ...`` (5 % above Hooke's at
    ``e = -0.05``). Works on numbers, arrays and sympy expressions.
    """
    if material == "hookean":
        return e ** 2 / 2
    lam = 1 + e
    return (lam ** 2 / 2 + 1 / lam - sp.Rational(3, 2) if isinstance(lam, sp.Basic)
            else lam ** 2 / 2 + 1 / lam - 1.5) / 3


def compressive_force(eps: float, material: Material = "hookean") -> float:
    """The section's compressive force at the uniform compressive strain ``eps`` (units of ``EA``).

    Minus the derivative of :func:`axial_energy` at the strain ``-eps``: ``eps`` for Hooke's law,
    ``(1/lambda^2 - lambda) / 3`` with ``lambda = 1 - eps`` for the neo-Hookean section.
    """
    if material == "hookean":
        return float(eps)
    lam = 1.0 - float(eps)
    return (1.0 / lam ** 2 - lam) / 3.0


def bending_factor(lam, material: Material = "hookean"):
    """Incremental bending stiffness of a section at axial stretch ``lam``, over ``EI``.

    ``"hookean"``: 1. ``"neo-hookean"``: ``(1/lam + 2/lam^4) / 3``, Biot's incremental modulus of
    the uniaxially stressed incompressible neo-Hookean solid, ``mu (lam^2 + 2/lam)``, times the
    current section's second moment ``I lam^-2`` (both transverse stretches ``lam^-1/2``), per
    unit rest length of a curvature per unit rest length (a factor ``1/lam``). ``1 - 3 (lam - 1)
    + ...``: compression stiffens the section (+16.5 % at ``lam = 0.95``), and bending at a
    given axial force stretches the centre line.
    """
    if material == "hookean":
        return 1
    return (1 / lam + 2 / lam ** 4) / 3


def sliding_compliance(s: float) -> float:
    """The closed frictionless cut's compliance in shear, ``E delta / Q`` (dimensionless, unit depth).

    The relative sliding ``delta`` of the sections on either side of a cut of depth ``s`` (fraction
    of the width) per shear force ``Q`` carried across it, over the intact section's, with no
    moment at the cut: interpolated (monotone cubic in ``log s, log f``) in :data:`SLIDING_TABLE`,
    ``f ~ s^4`` below its first entry (the table's own slope there is 4.4-4.8: the parabolic shear
    stress vanishes at the edge). The rod's
    sliding stiffness is ``1 / (t f)`` in units of ``EA / L``.
    """
    s = float(s)
    lo, hi = SLIDING_TABLE[0], SLIDING_TABLE[-1]
    if not 0 < s <= hi[0]:
        raise ValueError(f"s = {s!r} is out of range for the sliding compliance: allowed 0 < s <= {hi[0]}")
    if s < lo[0]:
        return lo[1] * (s / lo[0]) ** 4
    return float(np.exp(_sliding_interpolant()(math.log(s))))


@functools.lru_cache(maxsize=1)
def _sliding_interpolant():
    from scipy.interpolate import PchipInterpolator

    x = np.log([r[0] for r in SLIDING_TABLE])
    y = np.log([r[1] for r in SLIDING_TABLE])
    return PchipInterpolator(x, y)


def ligament_weights(s: float, strips: int = STRIPS) -> np.ndarray:
    """``1 / (1 - a_k)`` of the fibre law's equal strips over ``[0, s]``, ``a_k`` each strip's mid-depth (per ``t``).

    The mean compressive stress of the ligament behind strip ``k`` is ``P / ((1 - a_k) t)``: the
    continuum slit law stiffens each strip in proportion to it (:func:`continuum_strip_factors`).
    """
    edges = np.linspace(0.0, float(s), int(strips) + 1)
    return 1.0 / (1.0 - 0.5 * (edges[1:] + edges[:-1]))


def continuum_slit_beta(s: float, P: float) -> float:
    """The continuum slit law's ligament stiffening ``beta`` at cut depth ``s`` and compressive force ``P``.

    :data:`CONTINUUM_SLIT_TABLE` interpolated linearly in ``P`` (a force where a depth's cut did not open
    takes the next force's value) and by a monotone cubic in ``s``. Raises :class:`ValueError` for ``s``
    outside the table or ``P`` outside the cells' forces :data:`CONTINUUM_FORCES`.
    """
    s, P = float(s), float(P)
    lo, hi = CONTINUUM_SLIT_TABLE[0][0], CONTINUUM_SLIT_TABLE[-1][0]
    if not lo <= s <= hi:
        raise ValueError(f"s = {s!r} is out of range for the continuum slit law: allowed {lo:g} <= s <= {hi:g}")
    p0, p1 = CONTINUUM_FORCES[0], CONTINUUM_FORCES[-1]
    if not p0 <= P <= p1:
        raise ValueError(f"P = {P!r} is out of range for the continuum slit law: allowed {p0:g} <= P <= {p1:g} "
                         "(units of EA, the forces of the continuum cells)")
    from scipy.interpolate import PchipInterpolator

    depths, grid = _continuum_grid()
    at_P = [float(np.interp(P, CONTINUUM_FORCES, row)) for row in grid]
    return float(PchipInterpolator(depths, at_P)(s))


def continuum_strip_factors(s: float, P: float, strips: int = STRIPS) -> np.ndarray:
    """The factors ``1 + beta(s, P) P / (1 - a_k)`` on the fibre law's strip stiffnesses (the continuum law).

    ``P`` is the compressive force the cut's law is taken at (units of ``EA``; the beam uses its
    buckling force, :func:`slit_reference_force`). At ``P -> 0`` every factor is 1: Tada's small-strain
    compliance, the fibre law.
    """
    return 1.0 + continuum_slit_beta(s, P) * float(P) * ligament_weights(s, strips)


def slit_reference_force(t: float, shear: bool = True, material: Material = "hookean", nu: float = NU,
                         shear_factor: float = SHEAR_FACTOR) -> float:
    """The compressive force of the straight rod at its buckling strain (units of ``EA``).

    The force the section law gives at :func:`buckling_strain`: the force a slit carries when it opens
    (the continuum slit law's reference force; docs/beam.md).
    """
    return compressive_force(buckling_strain(t, shear=shear, nu=nu, shear_factor=shear_factor,
                                             material=material), material)


@functools.lru_cache(maxsize=16)
def continuum_widths(shear: bool = True, material: Material = "hookean", nu: float = NU,
                     shear_factor: float = SHEAR_FACTOR) -> tuple[float, float]:
    """The widths ``(t_min, t_max)`` the continuum slit law holds for: those whose reference force
    (:func:`slit_reference_force`) lies within the cells' forces :data:`CONTINUUM_FORCES`."""
    from scipy.optimize import brentq

    def width(force):
        return float(brentq(lambda t: slit_reference_force(t, shear, material, nu, shear_factor) - force,
                            1e-3, 0.2, xtol=1e-12))

    return width(CONTINUUM_FORCES[0]), width(CONTINUUM_FORCES[-1])


@functools.lru_cache(maxsize=1)
def _continuum_grid():
    """The table's depths and its beta grid, a missing entry filled from the next force's."""
    depths = np.array([row[0] for row in CONTINUUM_SLIT_TABLE], dtype=float)
    grid = []
    for _, values in CONTINUUM_SLIT_TABLE:
        vals = list(values)
        for i in range(len(vals) - 2, -1, -1):
            if vals[i] is None:
                vals[i] = vals[i + 1]
        grid.append(np.array(vals, dtype=float))
    return depths, grid


def crack_window(t: float, segments: int) -> int:
    """Segments on each side of a slit whose mean stretch sets its strips' stiffness factor.

    About half a width each side (``t N / 2`` rounded half up, at least 1): a fixed length of
    beam, so the axial force that the stretch-dependent crack energy exerts on the beam is spread
    over one width whatever ``N``. On the two adjacent segments alone it was concentrated on a
    length ``2/N`` and grew with ``N`` (an open slit pulled them towards tension, and ``eps_c`` of
    the neo-Hookean rod drifted by 5.8e-4 from N = 160 to 320; docs/continuum.md, *The open cut,
    measured on the beams*).
    """
    return max(1, int(math.floor(float(t) * int(segments) / 2.0 + 0.5)))


def _check_material(material) -> None:
    if material not in MATERIALS:
        raise ValueError(f"material = {material!r} is invalid: allowed {', '.join(map(repr, MATERIALS))}")


def buckling_strain(t: float, shear: bool = True, extensible: bool = True, nu: float = NU,
                    shear_factor: float = SHEAR_FACTOR, material: Material = "hookean") -> float:
    """Continuum buckling strain of the clamped-clamped Reissner rod (first, symmetric mode).

    The root of ``B(lam) (2 pi)^2 = P lam + P^2 / GA_s`` (``lam = 1 - eps``, ``P`` the
    compressive force of :func:`axial_energy`, ``B = EI`` times :func:`bending_factor`; without
    shear the last term is absent). For Hooke's law this is ``eps (1 - eps) + (EA/GA_s) eps^2
    = pi^2 t^2 / 3`` (with shear), ``eps (1 - eps) = pi^2 t^2 / 3`` (without), or ``pi^2 t^2 / 3``
    (Euler, ``extensible=False``: the load ``4 pi^2 EI`` over ``EA``, any material).
    """
    _check_material(material)
    euler = math.pi ** 2 * t ** 2 / 3.0
    if not extensible:
        return euler
    inv_ga = 1.0 / shear_stiffness(nu, shear_factor) if shear else 0.0
    if material == "hookean":
        b = -1.0 + inv_ga
        # b eps^2 + eps - euler = 0
        if abs(b) < 1e-14:
            return euler
        return (-1.0 + math.sqrt(1.0 + 4.0 * b * euler)) / (2.0 * b)
    from scipy.optimize import brentq

    def condition(eps):
        lam = 1.0 - eps
        P = compressive_force(eps, material)
        return euler * bending_factor(lam, material) - P * lam - P * P * inv_ga

    hi = 0.5
    if condition(hi) > 0:
        raise ValueError(f"t = {t}: no buckling strain below {hi} for the neo-Hookean rod")
    return float(brentq(condition, 0.0, hi, xtol=1e-16, rtol=1e-15))


# ----------------------------------------------------------------------------- layout
def proportional_counts(segments: int, lengths: Sequence[float]) -> tuple[int, ...]:
    """Segments per interval, proportional to the lengths (largest remainder), each at least 1.

    The intervals lie end to end on [0, 1] in their order. Reversed lengths give the reversed
    counts (z -> -z maps the grid onto its mirror image): remainders are compared after rounding
    off their last digits (equal remainders stay equal whatever the rounding of ``z``), ties go to
    the longer interval, then to the one nearer the mid-length, and the rest is decided in one
    orientation of the layout (the lexicographically smaller of the lengths and their reverse)."""
    lengths = [float(x) for x in lengths]
    k = len(lengths)
    if segments < k:
        raise ValueError(f"segments = {segments} is too few for {k} intervals between the clamps, the "
                         "mid-length node and the slits: allowed segments >= " + str(k))
    total = sum(lengths)
    shape = [round(x / total, 9) for x in lengths]
    if shape[::-1] < shape:
        return _largest_remainder(segments, lengths[::-1])[::-1]
    return _largest_remainder(segments, lengths)


def _largest_remainder(segments: int, lengths: list[float]) -> tuple[int, ...]:
    k = len(lengths)
    total = sum(lengths)
    ideal = [segments * x / total for x in lengths]
    ends = np.cumsum([0.0] + lengths) / total
    off_mid = [round(abs(0.5 * (ends[j] + ends[j + 1]) - 0.5), 9) for j in range(k)]
    longer = [-round(x / total, 9) for x in lengths]
    counts = [max(1, int(math.floor(v + 1e-9))) for v in ideal]

    def excess(j):
        return round(counts[j] - ideal[j], 9)

    while sum(counts) > segments:  # only possible through the max(1, .) floor
        i = max((j for j in range(k) if counts[j] > 1), key=lambda j: (excess(j), counts[j], -longer[j],
                                                                     off_mid[j]))
        counts[i] -= 1
    order = sorted(range(k), key=lambda j: (excess(j), longer[j], off_mid[j], j))
    i = 0
    while sum(counts) < segments:
        counts[order[i % k]] += 1
        i += 1
    return tuple(counts)


@dataclass(frozen=True)
class BeamLayout:
    """The discretisation of one beam: grid, slits, strips (everything but the energy).

    Built by :func:`beam_layout`. The *structure* (what decides the symbolic
    energy) is ``(counts, shear, slit nodes, sides, strips per slit,
    imperfection kind)``; the grid lengths, ``t``, ``s`` and the strip
    constants are parameter values.

    Attributes
    ----------
    t, shear, slit_law, slits, imperfection
        As given to :func:`beam_model`.
    breakpoints
        Arclengths (from the bottom clamp) of the interval ends: ``0``, the
        mid-length ``1/2`` and the slits, ``1``.
    counts
        Segments per interval.
    strips
        Strips per slit (1 for the pivot law).
    nu, shear_factor
        Poisson ratio and Timoshenko shear factor.
    pivot_offset
        The pivot law's ``l_H`` (units of ``L``; ``None``: the kern ``t/6``).
    fibre_strips
        The fibre law's strip count asked for.
    material
        The section's material, one of :data:`MATERIALS` (:func:`axial_energy`,
        :func:`bending_factor`).
    slit_sliding
        Whether a slit's faces slide along the cut (:func:`sliding_compliance`).
    crack_window
        Segments on each side of a slit node whose mean stretch scales its strips' stiffness
        (:func:`crack_window`; used by the neo-Hookean section).
    """

    t: float
    shear: bool
    slit_law: str
    slits: tuple[Slit, ...]
    imperfection: Imperfection | None
    breakpoints: tuple[float, ...]
    counts: tuple[int, ...]
    strips: tuple[int, ...]
    nu: float = NU
    shear_factor: float = SHEAR_FACTOR
    pivot_offset: float | None = None
    fibre_strips: int = STRIPS
    material: str = "hookean"
    slit_sliding: bool = False
    crack_window: int = 1

    @property
    def segments(self) -> int:
        return int(sum(self.counts))

    @property
    def interval_lengths(self) -> np.ndarray:
        return np.diff(np.asarray(self.breakpoints))

    @property
    def segment_interval(self) -> np.ndarray:
        """Interval index of each segment."""
        return np.repeat(np.arange(len(self.counts)), self.counts)

    @property
    def segment_lengths(self) -> np.ndarray:
        return (self.interval_lengths / np.asarray(self.counts))[self.segment_interval]

    @property
    def node_arclength(self) -> np.ndarray:
        """Rest arclength ``S_j`` of the nodes ``j = 0..N``."""
        return np.concatenate([[0.0], np.cumsum(self.segment_lengths)])

    @property
    def breakpoint_nodes(self) -> tuple[int, ...]:
        return tuple(int(v) for v in np.concatenate([[0], np.cumsum(self.counts)]))

    def _node_at(self, arclength: float) -> int:
        k = int(np.argmin(np.abs(np.asarray(self.breakpoints) - arclength)))
        return self.breakpoint_nodes[k]

    @property
    def mid_node(self) -> int:
        """The node at mid-length (where ``x_m`` is measured)."""
        return self._node_at(0.5)

    @property
    def slit_nodes(self) -> tuple[int, ...]:
        """The node of each slit (in the order of ``slits``)."""
        return tuple(self._node_at(sl.z + 0.5) for sl in self.slits)

    def structure(self) -> tuple:
        """What the symbolic energy depends on (equal structures compile once)."""
        imp = None if self.imperfection is None else self.imperfection.kind
        if imp == "indenter":
            imp = ("indenter", 1 if self.imperfection.magnitude > 0 else -1)
        key = (self.counts, self.shear, self.slit_nodes, tuple(sl.side for sl in self.slits),
               self.strips, imp)
        if self.material != "hookean":
            # the continuum law's strips carry the cells' stiffening instead of the section's factor
            key = key + ((self.material, "continuum-law") if self.slit_law == "continuum" and self.slits
                         else (self.material, self.crack_window))
        return key + ("sliding",) if self.slit_sliding and self.slits else key


def beam_layout(t: float = 0.125, segments: int = 80, slits: Sequence[Slit] = (),
                shear: bool | None = None, slit_law: SlitLaw = "fibre",
                imperfection: Imperfection | None = None, *, counts: Sequence[int] | None = None,
                strips: int = STRIPS, pivot_offset: float | None = None, nu: float = NU,
                shear_factor: float = SHEAR_FACTOR, material: Material = "hookean",
                slit_sliding: bool = False) -> BeamLayout:
    """The grid and slit bookkeeping of :func:`beam_model` (same arguments)."""
    if not isinstance(t, (int, float)) or isinstance(t, bool) or not 0 < t < 0.5:
        raise ValueError(f"t = {t!r} is invalid: allowed 0 < t < 0.5")
    if not isinstance(segments, int) or isinstance(segments, bool) or segments < 4:
        raise ValueError(f"segments = {segments!r} is invalid: allowed an integer >= 4")
    if slit_law not in SLIT_LAWS:
        raise ValueError(f"slit_law = {slit_law!r} is invalid: allowed {', '.join(map(repr, SLIT_LAWS))}")
    _check_material(material)
    if not isinstance(slit_sliding, bool):
        raise ValueError(f"slit_sliding = {slit_sliding!r} is invalid: allowed true or false")
    slits = tuple(slits)
    for k, sl in enumerate(slits):
        if not isinstance(sl, Slit):
            raise ValueError(f"slits[{k}] = {sl!r} is not a Slit")
    seen = set()
    for k, sl in enumerate(slits):
        if (sl.side, sl.z) in seen:
            raise ValueError(f"slits[{k}] duplicates a slit on side {sl.side!r} at z = {sl.z}")
        seen.add((sl.side, sl.z))
    if shear is None:
        shear = t >= 0.05
    if imperfection is not None and not isinstance(imperfection, Imperfection):
        raise ValueError(f"imperfection = {imperfection!r} is not an Imperfection")
    pts = sorted({0.5, *(round(sl.z + 0.5, 14) for sl in slits)})
    bps = (0.0, *pts, 1.0)
    lengths = np.diff(bps)
    if counts is None:
        counts = proportional_counts(segments, lengths)
    else:
        counts = tuple(int(c) for c in counts)
        if len(counts) != len(lengths) or min(counts) < 1:
            raise ValueError(f"counts = {counts} must give >= 1 segment to each of the {len(lengths)} "
                             "intervals between the clamps, mid-length and the slits")
    if slit_law == "continuum" and slits:
        lo, hi = CONTINUUM_SLIT_TABLE[0][0], CONTINUUM_SLIT_TABLE[-1][0]
        for k, sl in enumerate(slits):
            if not lo <= sl.s <= hi:
                raise ValueError(f"slits[{k}].s = {sl.s} is out of range with slit_law = 'continuum': allowed "
                                 f"{lo:g} <= s <= {hi:g} (the continuum cells' table, continuum_slit_beta)")
        lo, hi = continuum_widths(shear, material, nu, shear_factor)
        if not lo <= t <= hi:
            raise ValueError(f"t = {t!r} is out of range with slit_law = 'continuum': allowed {lo:.4f} <= t <= "
                             f"{hi:.4f} (the buckling force, the law's reference force, within the continuum "
                             f"cells' forces {CONTINUUM_FORCES[0]:g}-{CONTINUUM_FORCES[-1]:g} EA)")
    if slit_sliding:
        for k, sl in enumerate(slits):
            if sl.s > SLIDING_S_MAX:
                raise ValueError(f"slits[{k}].s = {sl.s} is out of range with slit_sliding: allowed s <= "
                                 f"{SLIDING_S_MAX} (the continuum cells' table, sliding_compliance)")
    n_strips = tuple(1 if slit_law == "pivot" else int(strips) for _ in slits)
    return BeamLayout(t=float(t), shear=bool(shear), slit_law=slit_law, slits=slits,
                      imperfection=imperfection, breakpoints=tuple(float(b) for b in bps),
                      counts=tuple(counts), strips=n_strips, nu=float(nu),
                      shear_factor=float(shear_factor), pivot_offset=pivot_offset,
                      fibre_strips=int(strips), material=material, slit_sliding=slit_sliding,
                      crack_window=crack_window(t, segments))


# ----------------------------------------------------------------------------- names
def _coord_names(lay: BeamLayout) -> list[str]:
    """Coordinates in order along the beam (banded Hessian)."""
    N = lay.segments
    slit_at: dict[int, list[int]] = {}
    for c, j in enumerate(lay.slit_nodes):
        slit_at.setdefault(j, []).append(c)
    names = []
    indenter = lay.imperfection is not None and lay.imperfection.kind == "indenter"
    for j in range(N):
        if j > 0:
            names.append("gamma_in" if (indenter and j == lay.mid_node) else f"u_{j}")
            names.append(f"v_{j}")
            if j in slit_at:
                names.append(f"psi_{j}")
                if lay.slit_sliding:
                    names.append(f"w_{j}")
                for c in slit_at[j]:
                    names.extend(f"g_{c}_{k}" for k in range(lay.strips[c]))
        if lay.shear:
            names.append(f"phi_{j}")
    return names


def _param_names(lay: BeamLayout) -> list[str]:
    names = ["EA", "EI"] + (["GA"] if lay.shear else [])
    names += [f"D_{i}" for i in range(len(lay.counts))]
    if lay.slit_sliding:
        names += [f"kw_{j}" for j in sorted(set(lay.slit_nodes))]
    for c, _ in enumerate(lay.slits):
        for k in range(lay.strips[c]):
            names += [f"e_{c}_{k}", f"K_{c}_{k}"]
    imp = lay.imperfection
    if imp is not None:
        if imp.kind == "force":
            names.append("F_in")
        elif imp.kind == "indenter":
            names.append("x_in")
        else:
            names += [f"k0_{j}" for j in range(lay.segments + 1)]
    return names


def beam_params(lay: BeamLayout, slit_forces: Sequence[float | None] | None = None) -> dict[str, float]:
    """Values of the fixed parameters of ``lay`` (normalised units, see the module docstring).

    With :meth:`EnergyProblem.with_params` these move a compiled problem to
    another ``t``, slit depth or slit position of the same structure.

    ``slit_forces``: with the continuum slit law, the compressive force (units ``EA``) at which
    each slit's law is taken, one per slit in the order of ``lay.slits`` (None: the beam's buckling
    force, :func:`slit_reference_force`, the default for every slit). Each must lie within the
    cells' forces :data:`CONTINUUM_FORCES`; raises :class:`ValueError` naming the entry otherwise.
    """
    t = lay.t
    if slit_forces is not None:
        if lay.slit_law != "continuum":
            raise ValueError(f"slit_forces is given with slit_law = {lay.slit_law!r}: allowed only with the "
                             "continuum slit law (the force its table is read at)")
        slit_forces = list(slit_forces)
        if len(slit_forces) != len(lay.slits):
            raise ValueError(f"slit_forces has {len(slit_forces)} entries: allowed one per slit ({len(lay.slits)})")
        for c, f in enumerate(slit_forces):
            if f is not None and not CONTINUUM_FORCES[0] <= float(f) <= CONTINUUM_FORCES[-1]:
                raise ValueError(f"slit_forces[{c}] = {f!r} is out of range: allowed {CONTINUUM_FORCES[0]:g} <= "
                                 f"force <= {CONTINUUM_FORCES[-1]:g} (units of EA, the continuum cells' forces)")
    vals = {"EA": 1.0, "EI": t * t / 12.0}
    if lay.shear:
        vals["GA"] = shear_stiffness(lay.nu, lay.shear_factor)
    for i, (L, n) in enumerate(zip(lay.interval_lengths, lay.counts)):
        vals[f"D_{i}"] = float(L / n)
    if lay.slit_sliding:
        for j in sorted(set(lay.slit_nodes)):
            # cuts at one node slide together: their compliances in series
            c = sum(t * sliding_compliance(sl.s) for sl, n in zip(lay.slits, lay.slit_nodes) if n == j)
            vals[f"kw_{j}"] = min(1.0 / c, SLIDING_STIFFNESS_MAX)
    for c, sl in enumerate(lay.slits):
        force = None
        if lay.slit_law == "continuum":
            given = None if slit_forces is None else slit_forces[c]
            force = slit_reference_force(t, lay.shear, lay.material, lay.nu, lay.shear_factor) \
                if given is None else float(given)
        law = strip_law(t, sl.s, lay.slit_law, lay.fibre_strips, lay.pivot_offset, force)
        for k, (e, K) in enumerate(law):
            vals[f"e_{c}_{k}"] = e
            vals[f"K_{c}_{k}"] = K
    imp = lay.imperfection
    if imp is not None:
        if imp.kind == "force":
            vals["F_in"] = float(imp.magnitude)
        elif imp.kind == "indenter":
            vals["x_in"] = float(imp.x_in)
        else:
            # stress-free shape x0 = a (1 - cos 2 pi s)/2: rest rotations phi0 = -asin(a pi sin 2 pi s)
            a = float(imp.magnitude)
            S = lay.node_arclength
            mids = 0.5 * (S[1:] + S[:-1])
            phi0 = -np.arcsin(np.clip(a * np.pi * np.sin(2 * np.pi * mids), -1, 1))
            k0 = np.diff(np.concatenate([[0.0], phi0, [0.0]]))
            for j, v in enumerate(k0):
                vals[f"k0_{j}"] = float(v)
    return vals


# ----------------------------------------------------------------------------- kinematics
class _Lib:
    def __init__(self, sin, cos, atan2, sqrt):
        self.sin, self.cos, self.atan2, self.sqrt = sin, cos, atan2, sqrt


_SYMLIB = _Lib(sp.sin, sp.cos, sp.atan2, sp.sqrt)
_NUMLIB = _Lib(np.sin, np.cos, np.arctan2, np.sqrt)


def _sinc_half(x):
    """``2 sin(x/2)/x`` as an even polynomial (smooth at 0, no division)."""
    x2 = x * x
    out = _SINC[-1]
    for c in reversed(_SINC[:-1]):
        out = out * x2 + c
    return out


def _geometry(lay: BeamLayout, coord, par, eps, lib: _Lib, top_y=None) -> dict:
    """Points, rotations and slit kinematics, for sympy (energy) or numpy (drawing) inputs.

    ``coord(name)`` and ``par(name)`` return a coordinate/parameter (symbol or
    number). Returns segment start/end points ``a``, ``b``, section rotations
    ``phi``, per slit node its face rotation, crack rotation and centres.
    """
    N = lay.segments
    D = [par(f"D_{i}") for i in lay.segment_interval]
    # rest arclength as expressions in the interval lengths
    S = [0]
    for i in range(N):
        S.append(S[-1] + D[i])
    imp = lay.imperfection
    mid = lay.mid_node
    nodes = []
    for j in range(N + 1):
        if j == 0:
            nodes.append((0, 0))
        elif j == N:
            nodes.append((0, (1 - eps) if top_y is None else top_y))
        else:
            if imp is not None and imp.kind == "indenter" and j == mid:
                sgn = 1 if imp.magnitude > 0 else -1
                u = par("x_in") + sgn * coord("gamma_in")
            else:
                u = coord(f"u_{j}")
            nodes.append((u, (1 - eps) * S[j] + coord(f"v_{j}")))
    slit_at: dict[int, list[int]] = {}
    for c, j in enumerate(lay.slit_nodes):
        slit_at.setdefault(j, []).append(c)
    upper = {}   # slit node -> (R2, psi, T signed rotation, per-slit Theta)
    for j, cs in slit_at.items():
        psi = coord(f"psi_{j}")
        T = 0
        A = 0
        thetas = {}
        for c in cs:
            sl = lay.slits[c]
            th = 0
            am = 0
            for k in range(lay.strips[c]):
                g = coord(f"g_{c}_{k}")
                th = th + g
                am = am + par(f"e_{c}_{k}") * g
            thetas[c] = th
            T = T + sl.sign * th
            A = A + am * _sinc_half(th)
        R1 = nodes[j]
        tx, ty = -lib.sin(psi), lib.cos(psi)
        if lay.slit_sliding:   # the faces slide along the cut, the section's normal n = (cos, sin)
            w = coord(f"w_{j}")
            R2 = (R1[0] + A * tx + w * ty, R1[1] + A * ty - w * tx)
        else:
            R2 = (R1[0] + A * tx, R1[1] + A * ty)
        upper[j] = (R2, psi, T, thetas)
    a, b, phi = [], [], []
    for i in range(N):
        start = upper[i][0] if i in upper else nodes[i]
        end = nodes[i + 1]
        a.append(start)
        b.append(end)
        if lay.shear:
            phi.append(coord(f"phi_{i}"))
        else:
            phi.append(lib.atan2(-(end[0] - start[0]), end[1] - start[1]))
    return {"nodes": nodes, "a": a, "b": b, "phi": phi, "D": D, "S": S, "upper": upper}


# ----------------------------------------------------------------------------- energy
@dataclass(frozen=True)
class BeamModel(Model):
    """A :class:`~slitcont.model.Model` of a beam, with its :class:`BeamLayout`."""

    layout: BeamLayout | None = None

    def shape(self, q, eps, params: dict | None = None) -> dict:
        """The beam's shape at state ``q``, strain ``eps`` (see :func:`beam_shape`)."""
        return beam_shape(self.layout, q, eps, params)

    def slit_coordinates(self, c: int) -> list[int]:
        """Indices (in ``coords``) of slit ``c``'s strip openings."""
        names = [str(s) for s in self.coords]
        return [names.index(f"g_{c}_{k}") for k in range(self.layout.strips[c])]


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def _energy(lay: BeamLayout):
    """The energy, its outputs and symbols (parameters symbolic)."""
    eps = _sym("eps")
    Y = _sym("Y_top")  # the top clamp's height, for the end force
    cnames = _coord_names(lay)
    pnames = _param_names(lay)
    csym = {n: _sym(n) for n in cnames}
    psym = {n: _sym(n) for n in pnames}
    geo = _geometry(lay, csym.__getitem__, psym.__getitem__, eps, _SYMLIB, top_y=Y)
    EA, EI = psym["EA"], psym["EI"]
    GA = psym.get("GA")
    N = lay.segments
    D, phi = geo["D"], geo["phi"]
    imp = lay.imperfection
    k0 = (lambda j: psym[f"k0_{j}"]) if imp is not None and imp.kind == "offset" else (lambda j: 0)
    half = sp.Rational(1, 2)
    terms = []
    top_terms = []
    strain = []
    for i in range(N):
        (ax, ay), (bx, by) = geo["a"][i], geo["b"][i]
        dx, dy = bx - ax, by - ay
        if lay.shear:
            c, s = sp.cos(phi[i]), sp.sin(phi[i])
            e = (-dx * s + dy * c) / D[i] - 1
            g = (dx * c + dy * s) / D[i]
            term = D[i] * (EA * axial_energy(e, lay.material) + half * GA * g ** 2)
        else:
            e = sp.sqrt(dx ** 2 + dy ** 2) / D[i] - 1
            term = D[i] * EA * axial_energy(e, lay.material)
        strain.append(e)
        (top_terms if i == N - 1 else terms).append(term)
    # the bending stiffness at a hinge follows the stretch of the segments it joins
    if lay.material == "hookean":
        def stiff(*segs):
            return EI
    else:
        def stiff(*segs):
            lam = 1 + sp.Add(*(strain[i] for i in segs)) / len(segs)
            return EI * bending_factor(lam, lay.material)
    # clamps: half-cell hinges
    terms.append(half * stiff(0) / (D[0] / 2) * (phi[0] - k0(0)) ** 2)
    clamp_top = half * stiff(N - 1) / (D[N - 1] / 2) * (-phi[N - 1] - k0(N)) ** 2
    (top_terms if not lay.shear or lay.material != "hookean" else terms).append(clamp_top)
    slit_moment = {}
    for j in range(1, N):
        h = (D[j - 1] + D[j]) / 2
        hinge_terms = top_terms if ((not lay.shear or lay.material != "hookean") and j == N - 1) \
            else terms
        if j in geo["upper"]:
            _, psi, T, thetas = geo["upper"][j]
            lower = psi - T / 2 - phi[j - 1] - k0(j) / 2
            upper_ = phi[j] - psi - T / 2 - k0(j) / 2
            # both half-hinges at the stretch of the intact hinge: closed, the slit is that hinge
            B = stiff(j - 1, j)
            hinge_terms.append(half * (2 * B / h) * (lower ** 2 + upper_ ** 2))
            slit_moment[j] = 2 * B / h * lower
        else:
            hinge_terms.append(half * stiff(j - 1, j) / h * (phi[j] - phi[j - 1] - k0(j)) ** 2)
    if lay.slit_sliding:
        for j in sorted(set(lay.slit_nodes)):
            terms.append(half * psym[f"kw_{j}"] * csym[f"w_{j}"] ** 2)
    for c, sl in enumerate(lay.slits):
        # a crack's compliance is a bending compliance of the same solid: it follows the section's
        # incremental stiffness (1 for Hooke's law)
        j = lay.slit_nodes[c]
        if lay.material == "hookean" or lay.slit_law == "continuum":
            # the continuum law's strips already carry the cut's finite-strain stiffening, a constant
            factor, crack_terms = 1, terms
        else:   # the length-weighted mean stretch over the window
            segs = range(max(0, j - lay.crack_window), min(N, j + lay.crack_window))
            lam = 1 + sp.Add(*(D[i] * strain[i] for i in segs)) / sp.Add(*(D[i] for i in segs))
            factor = bending_factor(lam, lay.material)
            # on the top segment's stretch it is part of the top clamp's reaction
            crack_terms = top_terms if N - 1 in segs else terms
        for k in range(lay.strips[c]):
            crack_terms.append(half * psym[f"K_{c}_{k}"] * factor * csym[f"g_{c}_{k}"] ** 2)
    mid = lay.mid_node
    xm = geo["nodes"][mid][0]
    if mid in geo["upper"]:
        xm = (xm + geo["upper"][mid][0][0]) / 2
    if imp is not None and imp.kind == "force":
        terms.append(-psym["F_in"] * xm)
    E_top = sp.Add(*top_terms)
    force = -sp.diff(E_top, Y)
    top = 1 - eps
    energy = sp.Add(*terms) + E_top.subs(Y, top)
    outputs = {"x_m": xm, "axial_force": force.subs(Y, top)}
    for c, sl in enumerate(lay.slits):
        j = lay.slit_nodes[c]
        outputs[f"theta_{c}"] = geo["upper"][j][3][c]
        outputs[f"moment_{c}"] = slit_moment[j]
    coords = tuple(csym[n] for n in cnames)
    unilateral = tuple(csym[n] for n in cnames if n.startswith("g_") or n == "gamma_in")
    return energy, coords, eps, psym, unilateral, outputs


def _labels(lay: BeamLayout) -> dict[str, str]:
    lab = {"eps": r"\varepsilon", "x_m": r"x_m", "axial_force": r"P/EA"}
    for c, _ in enumerate(lay.slits):
        lab[f"theta_{c}"] = rf"\theta_{{{c}}}"
        lab[f"moment_{c}"] = rf"M_{{{c}}}/(EA\,L)"
    return lab


@functools.lru_cache(maxsize=64)
def _energy_cached(key):
    return _energy(_LAYOUTS[key])


@functools.lru_cache(maxsize=64)
def _unilateral_groups_and_scales(key, n_slits: int):
    """``(groups, scales)`` of a structure's unilateral coordinates, built once per structure.

    Each strip opening ``g_c_k`` belongs to slit ``c`` (results and views speak of slits, not
    strips); another unilateral coordinate (the indenter's contact) is a group of its own, after
    the slits. A strip's opening is about its contact force over its stiffness ``K_c_k`` (units
    ``EA L``): its scale is ``1 / max(1, K_c_k)``, a sympy expression of the stiffness symbol, so
    that the engine's tolerances follow a stiff strip (a shallow slit's strips, ``K ~ 1e10`` at
    ``s = 1e-6``, would otherwise pass a penetration of 1e-16 for an opening). The expressions are
    the same objects on every call, so the problem's scale law is found by identity.
    """
    _, _, _, psym, unilateral, _ = _energy_cached(key)
    names = [str(u).split("_") for u in unilateral]
    extra = iter(range(n_slits, n_slits + len(names)))
    groups = tuple(int(n[1]) if len(n) == 3 and n[0] == "g" and n[1].isdigit() else next(extra)
                   for n in names)
    scale = {u: 1 / sp.Max(1, psym[f"K_{n[1]}_{n[2]}"]) for u, n in zip(unilateral, names)
             if len(n) == 3 and n[0] == "g" and f"K_{n[1]}_{n[2]}" in psym}
    return groups, scale


_LAYOUTS: dict = {}


def beam_model(t: float = 0.125, segments: int = 80, slits: Sequence[Slit] = (),
               shear: bool | None = None, slit_law: SlitLaw = "fibre",
               imperfection: Imperfection | None = None, *, counts: Sequence[int] | None = None,
               strips: int = STRIPS, pivot_offset: float | None = None, nu: float = NU,
               shear_factor: float = SHEAR_FACTOR, material: Material = "hookean",
               slit_sliding: bool = False) -> BeamModel:
    """The clamped-clamped slit beam as a :class:`~slitcont.model.Model`.

    Parameters
    ----------
    t
        Width (units of ``L``), ``0 < t < 0.5``.
    segments
        Number of segments ``N >= 4`` (distributed over the intervals between
        the clamps, mid-length and the slits in proportion to their lengths,
        unless ``counts`` is given).
    slits
        :class:`Slit` objects (any number; one right and one left slit may
        share a height).
    shear
        Timoshenko shear flexibility; ``None``: on for ``t >= 0.05``.
    slit_law
        ``"fibre"``, ``"continuum"`` or ``"pivot"`` (module docstring).
    imperfection
        An :class:`Imperfection` or ``None`` (the straight state's pitchfork
        then gives both buckled branches).
    counts
        Segments per interval (from the bottom clamp), to hold the structure
        fixed while slits move (a sweep over ``z`` then never recompiles).
    strips
        Strips per slit of the fibre law (default :data:`STRIPS` = 8: within
        0.3-0.7 % of the strip-converged opening strain, docs/beam.md).
    pivot_offset
        Pivot offset ``l_H`` of the pivot law (default the kern ``t/6``).
    nu, shear_factor
        Poisson ratio and shear factor (``GA_s/EA = shear_factor/(2(1+nu))``).
    material
        ``"hookean"`` (linear, the reference section) or ``"neo-hookean"`` (the continuum
        tier's rubber in the current section: :func:`axial_energy`, :func:`bending_factor`).
    slit_sliding
        Let each slit's faces slide along the cut (a coordinate ``w_j`` per slit node, stiffness
        ``1 / (t`` :func:`sliding_compliance` ``)``): a closed frictionless cut carries no shear
        across its faces, so off mid-height the closed slit is then *not* the intact hinge, as in
        the continuum tier. Needs every ``s <= 0.98``.

    Returns
    -------
    BeamModel
        Coordinates (in order along the beam): ``u_j, v_j`` (lateral and axial
        displacement of node ``j`` from the uniformly compressed straight
        state), ``phi_i`` (segment rotations, with shear), ``psi_j`` and the
        strip openings ``g_c_k >= 0`` (unilateral) at slit nodes, and
        ``gamma_in >= 0`` for an indenter (replacing the mid node's ``u``).
        Outputs: ``x_m`` (lateral displacement of the mid-length point, the
        midpoint of ``R1, R2`` at a slit), ``axial_force`` (compressive end
        force ``P = dE/deps``, units of ``EA``), per slit ``c``: ``theta_c``
        (opening angle, radians) and ``moment_c`` (bending moment at the slit,
        units of ``EA L``, positive with tension on the ``+x`` edge).

    Raises
    ------
    ValueError
        For an argument out of range (the message names it and what is allowed).
    """
    lay = beam_layout(t, segments, slits, shear, slit_law, imperfection, counts=counts, strips=strips,
                      pivot_offset=pivot_offset, nu=nu, shear_factor=shear_factor, material=material,
                      slit_sliding=slit_sliding)
    key = lay.structure()
    if key not in _LAYOUTS:
        _LAYOUTS[key] = lay
    energy, coords, eps, psym, unilateral, outputs = _energy_cached(key)
    values = beam_params(lay)
    groups, scale = _unilateral_groups_and_scales(key, len(lay.strips))
    return BeamModel(name="beam", energy=energy, coords=coords, param=eps,
                     params={psym[n]: values[n] for n in psym}, unilateral=unilateral,
                     outputs=outputs, labels=_labels(lay), layout=lay, unilateral_groups=groups,
                     structure_key=("beam", key), coordinate_scale=dict(scale))


# ----------------------------------------------------------------------------- drawing
def beam_shape(lay: BeamLayout, q, eps: float, params: dict | None = None) -> dict:
    """The beam's centre line, section rotations and slit faces at state ``q``.

    Parameters
    ----------
    lay
        The layout (``model.layout``).
    q
        Coordinates in the order of ``model.coords``.
    eps
        End-shortening strain.
    params
        Parameter values by name (default :func:`beam_params` of ``lay``).

    Returns
    -------
    dict
        ``"points"``: (N + 1 + k, 2) centre-line points from bottom to top
        (both face centres ``R1, R2`` at each of the k slit nodes);
        ``"rotation"``: section rotation at each point (radians,
        counter-clockwise; a face's own rotation at slits);
        ``"slits"``: per slit a dict with ``side``, ``z``, ``s``, ``theta``,
        ``index`` (of its lower face in ``points``; the upper face follows),
        ``lower``/``upper`` face centres and rotations.
    """
    names = _coord_names(lay)
    q = np.asarray(q, dtype=float)
    if q.shape != (len(names),):
        raise ValueError(f"q has shape {q.shape}; this beam has {len(names)} coordinates")
    idx = {n: i for i, n in enumerate(names)}
    vals = beam_params(lay) if params is None else {**beam_params(lay), **params}
    geo = _geometry(lay, lambda n: q[idx[n]], lambda n: vals[n], float(eps), _NUMLIB)
    N = lay.segments
    phi = [float(p) for p in geo["phi"]]
    pts, rot = [np.array(geo["nodes"][0], float)], [phi[0]]
    slit_info = []
    face_index = {}
    for j in range(1, N):
        if j in geo["upper"]:
            R2, psi, T, thetas = geo["upper"][j]
            face_index[j] = len(pts)
            pts.append(np.array(geo["nodes"][j], float))
            rot.append(float(psi - T / 2))
            pts.append(np.array(R2, float))
            rot.append(float(psi + T / 2))
        else:
            pts.append(np.array(geo["nodes"][j], float))
            rot.append(0.5 * (phi[j - 1] + phi[j]))
    pts.append(np.array(geo["nodes"][N], float))
    rot.append(phi[N - 1])
    for c, sl in enumerate(lay.slits):
        j = lay.slit_nodes[c]
        R2, psi, T, thetas = geo["upper"][j]
        slit_info.append({"side": sl.side, "z": sl.z, "s": sl.s, "theta": float(thetas[c]),
                          "index": face_index[j],
                          "lower": np.array(geo["nodes"][j], float), "lower_rotation": float(psi - T / 2),
                          "upper": np.array(R2, float), "upper_rotation": float(psi + T / 2)})
    return {"points": np.array(pts), "rotation": np.array(rot), "slits": slit_info, "t": lay.t}


def model_from_spec(spec) -> BeamModel:
    """The beam of a scene's ``[model]`` table (a validated :class:`slitcont.scene.BeamSpec`).

    Raises :class:`slitcont.scene.SceneError` naming the key path when the model rejects a value.
    """
    from .scene import SceneError, _fmt

    slits = []
    for i, sl in enumerate(spec.slits):
        try:
            slits.append(Slit(sl.side, sl.z, sl.s))
        except ValueError as err:
            raise SceneError(f"model.slits[{i}] = {_fmt(sl.to_dict())}: {err}") from None
    imperfection = None
    if spec.imperfection is not None:
        imp = spec.imperfection
        try:
            imperfection = Imperfection(imp.kind, imp.magnitude, imp.x_in)
        except ValueError as err:
            raise SceneError(f"model.imperfection = {_fmt(imp.to_dict())}: {err}") from None
    try:
        return beam_model(t=spec.t, segments=spec.segments, slits=slits, shear=spec.shear,
                          slit_law=spec.slit_law, imperfection=imperfection, strips=spec.strips,
                          material=spec.material, slit_sliding=spec.slit_sliding)
    except ValueError as err:
        raise SceneError(f"model: {err}") from None
