"""Independent reference values for the slit-truss model.

Plain numpy/scipy root finding on the model's energy (``sympy.lambdify``), with
no use of the continuation engine (``slitcont.problem``,
``slitcont.continuation``): these numbers are what the engine's tests compare
against. Two further cross-checks do not use the sympy energy at all: a
hand-written numpy energy (:func:`energy_numpy`) and the scalar closed-branch
equation (:func:`closed_branch_residual`).

Sign convention (docs/design.md): a closed slit (``theta = 0``) is admissible while
``lambda = dE/dtheta >= 0``.

Functions
---------
eps_b
    Buckling strain of the closed truss (closed form).
opening_point, opening_strain
    Where ``lambda`` crosses zero on a buckled closed branch.
open_branch
    The open branch (``theta`` free) parametrised by ``theta``.
open_fold
    The fold (saddle-node) of the open branch: the closing strain ``eps_c``.
kappa_theta_at_eps_o, kappa_theta_at_eps_b, hysteresis_onset
    The ``kappa_theta`` at which ``eps_c = eps_o`` (below it the opening is
    hysteretic) and at which ``eps_c = eps_b``.
kappa_theta_onset_exact
    ``kappa_theta`` at ``eps_c = eps_o`` from the Hessian at the opening point.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
import sympy as sp
from scipy.optimize import brentq, fsolve

from slitcont.truss import KAPPA_ALPHA, KS, LH, truss_model

__all__ = [
    "eps_b",
    "opening_point",
    "opening_strain",
    "open_fold",
    "open_branch",
    "kappa_theta_at_eps_o",
    "kappa_theta_at_eps_b",
    "hysteresis_onset",
    "energy_numpy",
    "closed_branch_residual",
    "kappa_theta_onset_exact",
    "Fold",
    "Onsets",
]

_XTOL = 1e-14
_RESIDUAL_TOL = 1e-11


class Fold(NamedTuple):
    """A fold of the open branch: strain ``eps_c`` and state ``(x, theta)``."""

    eps_c: float
    x: float
    theta: float


class Onsets(NamedTuple):
    """The two ``kappa_theta`` thresholds of the closing strain.

    Attributes
    ----------
    kappa_theta_o
        ``eps_c = eps_o``: the fold of the open branch sits at the opening
        point (``theta = 0``). Below it the slit snaps open (hysteresis);
        above it the fold has ``theta < 0`` (inadmissible) and the slit opens
        smoothly, with a kink in ``x_m(eps)``.
    kappa_theta_b
        ``eps_c = eps_b``: below it the open state survives below the buckling
        strain.
    """

    kappa_theta_o: float
    kappa_theta_b: float


def _params(ks=KS, lH=LH, kappa_alpha=KAPPA_ALPHA, kappa_theta=None, side="right"):
    if kappa_theta is None:
        kappa_theta = 3.0 * kappa_alpha
    return dict(ks=float(ks), lH=float(lH), kappa_alpha=float(kappa_alpha),
                kappa_theta=float(kappa_theta)), side


@functools.lru_cache(maxsize=None)
def _symbolic(side: str):
    """The energy's symbols ``(x, theta, eps, ks, lH, kappa_alpha, kappa_theta)``,
    gradient and Hessian."""
    m = truss_model(side=side)
    x, th = m.coords
    by_name = {s.name: s for s in m.params}
    args = (x, th, m.param, *(by_name[n] for n in ("k_s", "l_H", "kappa_alpha", "kappa_theta")))
    grad = [sp.diff(m.energy, v) for v in (x, th)]
    hess = sp.Matrix(2, 2, lambda i, j: sp.diff(grad[i], (x, th)[j]))
    return args, m.energy, grad, hess


@functools.lru_cache(maxsize=None)
def _compiled(side: str, name: str):
    """One lambdified function (compiled on first use).

    ``name`` is ``"energy"``, ``"grad"``, ``"hess"``, ``"fold"``
    (``[E_x, E_theta, det(Hessian)]``), ``"dgrad_deps"`` or ``"dhess"`` (the
    Hessian's derivatives in ``x``, ``theta``, ``eps``). All take
    ``(x, theta, eps, ks, lH, kappa_alpha, kappa_theta)``.
    """
    args, E, grad, hess = _symbolic(side)
    det = hess[0, 0] * hess[1, 1] - hess[0, 1] * hess[1, 0]
    if name == "energy":
        expr = E
    elif name == "grad":
        expr = grad
    elif name == "hess":
        expr = hess.tolist()
    elif name == "fold":
        expr = [grad[0], grad[1], det]
    elif name == "dgrad_deps":
        expr = [sp.diff(g, args[2]) for g in grad]
    elif name == "dhess":
        x, th, eps = args[:3]
        hxx, hxt, htt = hess[0, 0], hess[0, 1], hess[1, 1]
        e_xxx, e_xxt, e_xtt, e_ttt = (sp.diff(hxx, x), sp.diff(hxx, th), sp.diff(htt, x),
                                      sp.diff(htt, th))
        d_eps = [sp.diff(h, eps) for h in (hxx, hxt, htt)]
        expr = [[[e_xxx, e_xxt], [e_xxt, e_xtt]],
                [[e_xxt, e_xtt], [e_xtt, e_ttt]],
                [[d_eps[0], d_eps[1]], [d_eps[1], d_eps[2]]]]
    else:
        raise KeyError(name)
    return sp.lambdify(args, expr, modules="numpy", cse=True)


def _call(name, side, p, *state):
    f = _compiled(side, name)
    return np.asarray(f(*state, p["ks"], p["lH"], p["kappa_alpha"], p["kappa_theta"]), dtype=float)


# --------------------------------------------------------------------------- closed forms

def eps_b(kappa_alpha: float = KAPPA_ALPHA, ks: float = KS) -> float:
    """Buckling strain of the closed truss, ``(1 - sqrt(1 - 4 kappa_alpha / ks)) / 2``.

    Notes
    -----
    At ``theta = 0`` the truss is a Bellini truss with spring tilt ``phi`` and
    energy ``ks (L - 1)^2 + kappa_alpha phi^2``; the straight state loses
    stability where ``L (1 - L) = kappa_alpha / ks`` with ``L = 1 - eps``.
    """
    return 0.5 * (1.0 - np.sqrt(1.0 - 4.0 * kappa_alpha / ks))


def closed_branch_residual(x: float, eps: float, ks: float = KS,
                           kappa_alpha: float = KAPPA_ALPHA) -> float:
    """``dE/dx`` on the closed branch, from the hand-derived Bellini form.

    With ``y = 1 - eps``, ``L = sqrt(x^2 + y^2)`` and ``phi = atan(x / y)``,
    ``E = ks (L - 1)^2 + kappa_alpha phi^2`` (independent of ``lH`` and
    ``kappa_theta``), so ``dE/dx = 2 ks (L - 1) x / L + 2 kappa_alpha phi y / L^2``.
    """
    y = 1.0 - eps
    L = np.hypot(x, y)
    phi = np.arctan2(x, y)
    return 2.0 * ks * (L - 1.0) * x / L + 2.0 * kappa_alpha * phi * y / L ** 2


def energy_numpy(x, theta, eps, ks=KS, lH=LH, kappa_alpha=KAPPA_ALPHA, kappa_theta=None,
                 side="right"):
    """The truss energy written out by hand with numpy (an independent check).

    The spring-bar angles are computed unsigned, ``arccos`` of the normalised
    dot product, which is valid as long as they stay in ``(0, pi)``.
    """
    p, side = _params(ks, lH, kappa_alpha, kappa_theta, side)
    sgn = 1.0 if side == "right" else -1.0       # H lies at x - sgn lH cos(theta/2)
    y_m = 1.0 - eps
    c, s = np.cos(theta / 2), np.sin(theta / 2)
    B, T = np.array([0.0, 0.0]), np.array([0.0, 2.0 * y_m])
    R1 = np.array([x, y_m - p["lH"] * s])
    R2 = np.array([x, y_m + p["lH"] * s])
    H = np.array([x - sgn * p["lH"] * c, y_m])

    def unsigned_angle(u, v):
        return np.arccos(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v)))

    a1 = unsigned_angle(H - R1, B - R1)
    a2 = unsigned_angle(H - R2, T - R2)
    L1, L2 = np.linalg.norm(R1 - B), np.linalg.norm(T - R2)
    return (0.5 * p["ks"] * ((L1 - 1) ** 2 + (L2 - 1) ** 2) + 0.5 * p["kappa_theta"] * theta ** 2
            + 0.5 * p["kappa_alpha"] * ((a1 - np.pi / 2) ** 2 + (a2 - np.pi / 2) ** 2))


# --------------------------------------------------------------------------- opening

def _closed_buckled_x(eps: float, sign: float, side: str, p: dict) -> float:
    """``x`` on the buckled closed branch (``theta = 0``) of the given sign, ``eps > eps_b``."""
    def f(x):
        return _call("grad", side, p, x, 0.0, eps)[0]
    return brentq(f, sign * 1e-9, sign * 0.95, xtol=1e-15, rtol=1e-15)


def opening_point(eps_max: float = 0.45, n_scan: int = 200, **params) -> tuple[float, float]:
    """Where a closed slit starts to open: ``(eps_o, x_o)``.

    Solves ``dE/dx = 0`` and ``dE/dtheta = 0`` at ``theta = 0`` for ``(x, eps)``
    with ``x != 0``. The zero crossing of ``lambda = dE/dtheta`` is first
    bracketed by scanning both buckled closed branches on ``(eps_b, eps_max]``,
    then polished by ``fsolve``.

    Parameters
    ----------
    eps_max, n_scan
        Scan range and number of scan points.
    **params
        ``ks, lH, kappa_alpha, kappa_theta, side`` (defaults: the paper's).

    Raises
    ------
    RuntimeError
        If not exactly one of the two buckled branches has a crossing, or the
        polished solution does not satisfy the equations to ``1e-11``.
    """
    p, side = _params(**params)
    eb = eps_b(p["kappa_alpha"], p["ks"])
    grid = np.linspace(eb * (1 + 1e-3), eps_max, n_scan)
    found = []
    for sign in (+1.0, -1.0):
        xs = np.array([_closed_buckled_x(e, sign, side, p) for e in grid])
        lam = np.array([_call("grad", side, p, x, 0.0, e)[1] for x, e in zip(xs, grid)])
        change = np.nonzero(np.sign(lam[:-1]) != np.sign(lam[1:]))[0]
        found += [(grid[i], xs[i]) for i in change]
    if len(found) != 1:
        raise RuntimeError(f"expected one opening crossing on the buckled closed branches, "
                           f"found {len(found)}: {found}")
    e0, x0 = found[0]

    def residual(z):
        return _call("grad", side, p, z[0], 0.0, z[1])

    z, info, ier, msg = fsolve(residual, [x0, e0], xtol=_XTOL, full_output=True)
    if np.max(np.abs(residual(z))) > _RESIDUAL_TOL:
        raise RuntimeError(f"opening point did not converge: {msg} (residual {residual(z)})")
    return float(z[1]), float(z[0])


def opening_strain(**params) -> float:
    """The opening strain ``eps_o`` (see :func:`opening_point`)."""
    return opening_point(**params)[0]


# --------------------------------------------------------------------------- open branch and fold

def open_branch(theta_min: float = -0.5, theta_max: float = 1.0, dtheta: float = 0.0025,
                **params) -> np.ndarray:
    """The open branch parametrised by ``theta``: rows ``(theta, x, eps)``, sorted by ``theta``.

    ``dE/dx = dE/dtheta = 0`` is solved for ``(x, eps)`` at fixed ``theta``,
    walking from the opening point (``theta = 0``, where the open branch meets
    the closed one) in both directions with the previous solution as guess.
    A direction stops at its end, where the solve fails (residual above
    ``1e-11``), or where ``theta`` stops being a good parameter (a jump larger
    than ``50 dtheta`` in ``x`` or ``eps``).
    ``theta < 0`` is inadmissible but kept: the fold may lie there.
    """
    p, side = _params(**params)
    e_o, x_o = opening_point(**params)
    rows = [(0.0, x_o, e_o)]
    for stop in (theta_max, theta_min):
        guess = np.array([x_o, e_o])
        n = int(round(abs(stop) / dtheta))
        for th in np.linspace(0.0, stop, n + 1)[1:]:
            def residual(z, th=th):
                return _call("grad", side, p, z[0], th, z[1])
            z, info, ier, msg = fsolve(residual, guess, xtol=1e-13, full_output=True)
            if (np.max(np.abs(residual(z))) > _RESIDUAL_TOL
                    or np.max(np.abs(z - guess)) > 50 * dtheta):
                break
            rows.append((th, z[0], z[1]))
            guess = z
    rows.sort()
    return np.array(rows)


def _fold_jacobian(side: str, p: dict, z) -> np.ndarray:
    """Exact Jacobian of ``[E_x, E_theta, det H]`` in ``(x, theta, eps)``.

    ``d det H = dH_xx H_tt + H_xx dH_tt - 2 H_xt dH_xt`` (Jacobi's formula).
    """
    h = _call("hess", side, p, *z)
    dh = _call("dhess", side, p, *z)                 # shape (3, 2, 2)
    jac = np.empty((3, 3))
    jac[:2, :2] = h
    jac[:2, 2] = _call("dgrad_deps", side, p, *z)
    jac[2] = dh[:, 0, 0] * h[1, 1] + h[0, 0] * dh[:, 1, 1] - 2.0 * h[0, 1] * dh[:, 0, 1]
    return jac


def open_fold(**params) -> Fold:
    """The fold of the open branch: ``eps_c`` and the state ``(x, theta)`` there.

    Solves ``dE/dx = dE/dtheta = 0`` and ``det(Hessian(x, theta)) = 0`` for
    ``(x, theta, eps)`` by Newton (``fsolve`` with the exact Jacobian), from the
    minimum of ``eps`` on a scan of :func:`open_branch`. The fold may have
    ``theta < 0`` (then it is inadmissible and the slit opens smoothly).

    Raises
    ------
    RuntimeError
        If the scan's minimum of ``eps`` lies at an end of the scanned branch
        (no fold found), or Newton does not converge to ``1e-11``.
    """
    p, side = _params(**params)
    br = open_branch(**params)
    i = int(np.argmin(br[:, 2]))
    if i in (0, len(br) - 1):
        raise RuntimeError(f"no fold on the scanned open branch (eps is smallest at its end, "
                           f"theta = {br[i, 0]:g})")
    th0, x0, e0 = br[i]

    def residual(z):
        return _call("fold", side, p, *z)

    def jac(z):
        return _fold_jacobian(side, p, z)

    z, info, ier, msg = fsolve(residual, [x0, th0, e0], fprime=jac, xtol=_XTOL, full_output=True)
    r = residual(z)
    if np.max(np.abs(r)) > _RESIDUAL_TOL or np.max(np.abs(z - [x0, th0, e0])) > 0.05:
        raise RuntimeError(f"fold did not converge: {msg} (residual {r}, z {z})")
    return Fold(eps_c=float(z[2]), x=float(z[0]), theta=float(z[1]))


# --------------------------------------------------------------------------- thresholds

def _with(params: dict, kappa_theta: float) -> dict:
    out = dict(params)
    out["kappa_theta"] = kappa_theta
    return out


def kappa_theta_at_eps_o(bracket: tuple[float, float] = (0.03, 0.3), **params) -> float:
    """The ``kappa_theta`` at which the fold of the open branch reaches ``theta = 0``.

    There ``eps_c = eps_o`` (the fold sits at the opening point). Found by
    ``brentq`` on ``theta_fold(kappa_theta)``, which changes sign there, while
    ``eps_c - eps_o`` only touches zero (it is negative on both sides).
    """
    params.pop("kappa_theta", None)
    return brentq(lambda k: open_fold(**_with(params, k)).theta, *bracket, xtol=1e-13)


def kappa_theta_at_eps_b(bracket: tuple[float, float] = (0.01, 0.048), **params) -> float:
    """The ``kappa_theta`` at which ``eps_c = eps_b`` (``brentq``)."""
    params.pop("kappa_theta", None)
    p, _ = _params(**params)
    eb = eps_b(p["kappa_alpha"], p["ks"])
    return brentq(lambda k: open_fold(**_with(params, k)).eps_c - eb, *bracket, xtol=1e-13)


def kappa_theta_onset_exact(**params) -> float:
    """``kappa_theta_o`` from the opening point alone (a check of :func:`kappa_theta_at_eps_o`).

    At ``(x_o, theta = 0, eps_o)`` (independent of ``kappa_theta``) only
    ``E_theta,theta`` depends on ``kappa_theta``, linearly with slope 1, so
    ``det(Hessian) = 0`` there gives
    ``kappa_theta = H_xtheta^2 / H_xx - (H_thetatheta - kappa_theta)``.
    """
    params.pop("kappa_theta", None)
    p, side = _params(**_with(params, 0.0))
    e_o, x_o = opening_point(**_with(params, 0.0))
    h = _call("hess", side, p, x_o, 0.0, e_o)
    return float(h[0, 1] ** 2 / h[0, 0] - h[1, 1])


def hysteresis_onset(**params) -> Onsets:
    """Both thresholds, ``Onsets(kappa_theta_o, kappa_theta_b)``.

    ``params`` are ``ks, lH, kappa_alpha, side`` (``kappa_theta`` is ignored).
    """
    return Onsets(kappa_theta_o=kappa_theta_at_eps_o(**dict(params)),
                  kappa_theta_b=kappa_theta_at_eps_b(**dict(params)))
