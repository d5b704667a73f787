"""Independent references for the beam model (no slitcont code is used here).

- :func:`elastica_eps_at_xm`: the exact inextensible, unshearable clamped-clamped
  elastica (first mode), ``eps = 2 (1 - E(k)/K(k))``, ``x_m = k / K(k)``
  (complete elliptic integrals of modulus ``k``; scipy's ``ellipk``/``ellipe``
  take the parameter ``m = k^2``).
- :func:`rod_bvp`: the extensible (and optionally shearable) Reissner rod,
  clamped-clamped, solved as a boundary-value problem with
  ``scipy.integrate.solve_bvp``.
- :func:`discrete_onset`: the buckling strain of the *discrete* rod of
  ``slitcont.beam`` on a uniform grid, from a hand-assembled quadratic form of
  the energy about the straight state (the second variation written out on
  paper, not derived from the model code).
- :func:`continuum_onset`: ``eps (1 - eps) + (EA/GA) eps^2 = pi^2 t^2 / 3``.

Units as in ``slitcont.beam``: ``L = 1``, energies over ``EA L``: ``EA = 1``
(or a given value), ``EI = t^2/12``, ``GA = kappa_s / (2 (1 + nu))``.

The rod (rest arclength ``s``): ``r' = (1 + e) t(phi) + g n(phi)``,
``t = (-sin phi, cos phi)``, ``n = (cos phi, sin phi)``; internal force
``(H, V)`` constant, ``N = (H, V).t = EA e``, ``Q = (H, V).n = GA g``,
``M = EI phi'``, ``M' = (1 + e) Q - g N`` (stationarity of
``int EA e^2/2 + GA g^2/2 + EI phi'^2/2``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_bvp
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

NU = 0.49
KAPPA_S = 5.0 / 6.0


def shear_stiffness(nu: float = NU, kappa: float = KAPPA_S) -> float:
    return kappa / (2.0 * (1.0 + nu))


# ----------------------------------------------------------------------------- elastica
def elastica(k: float) -> tuple[float, float]:
    """``(eps, x_m)`` of the exact clamped-clamped elastica with modulus ``k``."""
    K, E = ellipk(k * k), ellipe(k * k)
    return 2.0 * (1.0 - E / K), k / K


def elastica_eps_at_xm(x_m: float) -> float:
    """End-shortening of the exact inextensible elastica at mid-length deflection ``x_m < 0.4``.

    ``x_m = k/K(k)`` grows with ``k`` up to ``k ~ 0.85`` (``x_m ~ 0.405``); the root is sought on
    ``k in (0, 0.8]``.
    """
    k = brentq(lambda k: elastica(k)[1] - x_m, 1e-12, 0.8, xtol=1e-15, rtol=1e-15)
    return elastica(k)[0]


# ----------------------------------------------------------------------------- onset
def continuum_onset(t: float, shear: bool, EA: float = 1.0, nu: float = NU) -> float:
    """Root of ``eps (1 - eps) + (EA/GA) eps^2 = 4 pi^2 EI / EA`` (``EI = t^2/12``, ``EA`` normalised)."""
    rhs = 4 * math.pi ** 2 * (t * t / 12.0) / EA
    b = (EA / shear_stiffness(nu) if shear else 0.0) - 1.0
    return brentq(lambda e: e + b * e * e - rhs, 1e-12, 0.4)


def discrete_quadratic_form(N: int, t: float, eps: float, shear: bool, EA: float = 1.0,
                            nu: float = NU) -> np.ndarray:
    """Second variation of the discrete rod's energy about the straight state (uniform grid).

    Unknowns: the lateral displacements ``u_1..u_{N-1}`` and, with shear, the
    segment rotations ``phi_0..phi_{N-1}``. With ``dx_i = u_{i+1} - u_i``,
    ``c = 1 - eps``, ``P = EA eps``, ``h = 1/N``:

    with shear  ``2 Q = sum_i h [GA (dx_i/h + c phi_i)^2 + 2 P phi_i dx_i/h + P c phi_i^2]``
                ``+ EI/h sum (phi_i - phi_{i-1})^2 + 2 EI/h (phi_0^2 + phi_{N-1}^2)``;
    without     ``phi_i = -dx_i/(c h)`` and ``2 Q = (bending as above) - sum P dx_i^2/(c h)``.
    """
    h = 1.0 / N
    EI = t * t / 12.0
    GA = shear_stiffness(nu)
    c = 1.0 - eps
    P = EA * eps
    nu_ = N - 1
    # D: dx = D u  (N x (N-1))
    D = np.zeros((N, nu_))
    for i in range(N):
        if i < nu_:
            D[i, i] += 1.0
        if i - 1 >= 0:
            D[i, i - 1] -= 1.0
    # bending of segment rotations: B (N x N)
    B = np.zeros((N, N))
    for i in range(1, N):
        B[i, i] += 1; B[i - 1, i - 1] += 1; B[i, i - 1] -= 1; B[i - 1, i] -= 1  # noqa: E702
    B[0, 0] += 2.0
    B[N - 1, N - 1] += 2.0
    B *= EI / h
    if not shear:
        T = -D / (c * h)          # phi = T u
        return T.T @ B @ T - P / (c * h) * (D.T @ D)
    # unknowns (u, phi)
    A = D / h                      # dx/h
    Kuu = h * (GA * A.T @ A)
    Kup = h * (GA * c * A.T + P * A.T)          # (N-1) x N
    Kpp = h * (GA * c * c + P * c) * np.eye(N) + B
    return np.block([[Kuu, Kup], [Kup.T, Kpp]])


def discrete_onset(N: int, t: float, shear: bool, EA: float = 1.0, nu: float = NU) -> float:
    """The smallest ``eps`` at which the discrete rod's straight state loses stability (uniform grid)."""
    def lam(e):
        return np.linalg.eigvalsh(discrete_quadratic_form(N, t, e, shear, EA, nu))[0]
    guess = continuum_onset(t, shear, EA, nu)
    lo, hi = 0.5 * guess, 1.5 * guess
    return brentq(lam, lo, hi, xtol=1e-15, rtol=1e-14)


# ----------------------------------------------------------------------------- BVP
def _neo_hookean_strain(N, M, EI):
    """Axial strain ``e`` of the neo-Hookean section at axial force ``N`` and moment ``M``.

    The section energy is ``(lam^2/2 + 1/lam - 3/2)/3 + EI b(lam) kappa^2/2`` (``lam = 1 + e``,
    ``b = (1/lam + 2/lam^4)/3``), so ``M = EI b kappa`` and
    ``N = (lam - 1/lam^2)/3 + EI b'(lam) kappa^2/2``; Newton on the second for ``lam``.
    """
    lam = 1.0 + N
    for _ in range(60):
        b = (1 / lam + 2 / lam ** 4) / 3
        db = (-1 / lam ** 2 - 8 / lam ** 5) / 3
        d2b = (2 / lam ** 3 + 40 / lam ** 6) / 3
        # N(lam) at fixed M: kappa = M / (EI b)
        f = (lam - 1 / lam ** 2) / 3 + db * M ** 2 / (2 * EI * b ** 2) - N
        df = (1 + 2 / lam ** 3) / 3 + (d2b / b ** 2 - 2 * db ** 2 / b ** 3) * M ** 2 / (2 * EI)
        step = f / df
        lam = lam - step
        if np.max(np.abs(step)) < 1e-15:
            break
    return lam - 1.0


def rod_bvp(eps: float, t: float, shear: bool, EA: float = 1.0, nu: float = NU,
            amplitude: float | None = None, nodes: int = 401, tol: float = 1e-10,
            material: str = "hookean") -> dict:
    """The buckled (first-mode, ``x_m > 0``) clamped-clamped Reissner rod at end-shortening ``eps``.

    ``material = "neo-hookean"``: the section law of ``slitcont.beam.axial_energy`` and
    ``bending_factor`` written out here (``EA = 1`` only). Returns ``{"x_m", "P" (compressive end
    force / EA), "solution"}``.
    """
    EI = t * t / 12.0
    GA = shear_stiffness(nu) if shear else None
    if material not in ("hookean", "neo-hookean") or (material != "hookean" and EA != 1.0):
        raise ValueError(f"material = {material!r} with EA = {EA}")

    def rhs(s, y, p):
        x, yy, phi, M = y
        H, V = p
        N = -H * np.sin(phi) + V * np.cos(phi)
        Q = H * np.cos(phi) + V * np.sin(phi)
        if material == "hookean":
            e, kappa = N / EA, M / EI
        else:
            e = _neo_hookean_strain(N, M, EI)
            lam = 1 + e
            kappa = M / (EI * (1 / lam + 2 / lam ** 4) / 3)
        g = Q / GA if shear else 0.0 * N
        return np.vstack([-(1 + e) * np.sin(phi) + g * np.cos(phi),
                          (1 + e) * np.cos(phi) + g * np.sin(phi),
                          kappa,
                          (1 + e) * Q - g * N])

    def bc(ya, yb, p):
        return np.array([ya[0], ya[1], ya[2], yb[0], yb[1] - (1 - eps), yb[2]])

    s = np.linspace(0.0, 1.0, nodes)
    eps_b = continuum_onset(t, shear, EA, nu)
    a = amplitude if amplitude is not None else 2.0 * math.sqrt(max(eps - eps_b, 1e-6)) / math.pi
    x0 = a * (1 - np.cos(2 * np.pi * s)) / 2
    phi0 = -np.arctan(a * np.pi * np.sin(2 * np.pi * s))
    M0 = EI * (-a * 2 * np.pi ** 2 * np.cos(2 * np.pi * s))
    y0 = np.vstack([x0, (1 - eps) * s, phi0, M0])
    P0 = 4 * np.pi ** 2 * EI
    sol = solve_bvp(rhs, bc, s, y0, p=np.array([0.0, -P0]), tol=tol, max_nodes=200000)
    if not sol.success:
        raise RuntimeError(f"solve_bvp failed at eps = {eps}: {sol.message}")
    return {"x_m": float(sol.sol(0.5)[0]), "P": float(-sol.p[1]),
            "solution": sol}
