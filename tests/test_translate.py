"""sympy -> CasADi translation and the derivatives of :class:`EnergyProblem`.

Every compiled quantity (energy, gradient ``F``, Hessian ``H``, ``dF/dp``,
``D^2 F[v, w]``) is compared with an independent evaluation: sympy's own
derivatives (``sympy.diff`` + ``lambdify``) to 1e-12 and central finite
differences of the next lower derivative to ~1e-6, a tolerance that a wrong
derivative (even one off by 1e-4 relative) fails.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from slitcont.problem import (EnergyProblem, ProblemError, TranslationError, compile_cache_info)

x, y, z, w, p = sp.symbols("x y z w p", real=True)
a, b = sp.symbols("a b", real=True)
FIXED = {a: 1.3, b: -0.7}

# name -> (energy, coordinates); coordinates and p are sampled in the box BOX,
# where every function is smooth (away from kinks with probability 1) and in its domain.
ENERGIES = {
    "trig": (a * sp.sin(x * y) + sp.cos(p * z) ** 2 * x + sp.tan(x / 2 + y * z / 3)
             + b * sp.sin(p * x) * sp.cos(y - z), (x, y, z)),
    "inverse_trig": (sp.asin(x * y / 2 + p / 4) + b * sp.acos((y - z) / 2) * x
                     + sp.atan(p * x * z ** 2) + sp.atan2(y + p, x - 2)      # 2nd quadrant
                     + sp.atan2(-z, y) * x + a * sp.atan2(-y, -x - p) * z,   # 4th and 3rd
                     (x, y, z)),
    "sqrt_exp_log": (sp.sqrt(1 + x ** 2 + y * z) + a * sp.exp(-p * x * y)
                     + sp.log(1 + y + z ** 2) * x + sp.sqrt(x) * y + p * sp.log(x * z)
                     + b * sp.exp(z) * sp.log(y), (x, y, z)),
    "pow": (x ** 3 * y + y ** -2 + z ** sp.Rational(3, 2) + x ** sp.Rational(-1, 3) * z
            + (x + y) ** (p + z) + x ** y + a * p * y ** sp.Rational(5, 2) + z ** b
            + y ** 4 / x + x ** 7 * z ** -3 + (1 + y) ** sp.Rational(1, 2) * z ** sp.Rational(-1, 2),
            (x, y, z)),
    "nonsmooth": (sp.Abs(x - y) * z + p * sp.Min(x, y * z) + y * sp.Max(x ** 2, z)
                  + sp.Piecewise((x ** 2 * y, x < y), (x * y ** 2 + z ** 3, True))
                  + sp.Min(x, y, z + p / 10) ** 2 + sp.Abs(b) * sp.Max(x * z, y ** 2, p / 3) * x
                  + sp.Piecewise((sp.sin(z), sp.And(x > 0.5, y > 0.5)), (sp.cos(z) * x, x + y > 1),
                                 (z ** 2 * y, True)), (x, y, z)),
    "hyperbolic_chain": (sum(a / 2 * (sp.sqrt(1 + (u - v) ** 2) - 1) ** 2
                             for u, v in ((x, y), (y, z), (z, w)))
                         + b * sp.cosh(x * p) + sp.sinh(w) * sp.tanh(y) + p * (x + y + z + w) ** 2
                         - p * sp.cos(w) * sp.exp(x * z), (x, y, z, w)),
    "one_coordinate": (a * x ** 4 / 4 - p * x ** 2 / 2 + b * x + sp.atan2(x, p) * sp.exp(-x), (x,)),
}
LO, HI = 0.15, 0.85
RTOL_EXACT = 1e-12
RTOL_FD = 1e-6


def _sym_functions(energy, coords):
    """Energy, gradient, Hessian, dF/dp and the parameter Jacobian of H, lambdified from sympy."""
    args = (*coords, p, a, b)
    grad = [sp.diff(energy, c) for c in coords]
    hess = [[sp.diff(g, c) for c in coords] for g in grad]
    fp = [sp.diff(g, p) for g in grad]

    def clean(e):  # sympy writes the derivative of Heaviside as DiracDelta: 0 away from kinks
        if isinstance(e, list):
            return [clean(t) for t in e]
        return e.replace(lambda t: isinstance(t, sp.DiracDelta), lambda t: sp.S.Zero)

    lam = lambda ex: sp.lambdify(args, clean(ex), modules="numpy")  # noqa: E731
    fE, fg, fH, fpp = lam(energy), lam(grad), lam(hess), lam(fp)
    k = (FIXED[a], FIXED[b])
    return (lambda q, pv: float(fE(*q, pv, *k)),
            lambda q, pv: np.array(fg(*q, pv, *k), dtype=float).ravel(),
            lambda q, pv: np.array(fH(*q, pv, *k), dtype=float).reshape(len(q), len(q)),
            lambda q, pv: np.array(fpp(*q, pv, *k), dtype=float).ravel())


@pytest.fixture(scope="module")
def compiled():
    out = {}
    for name, (energy, coords) in ENERGIES.items():
        prob = EnergyProblem.from_sympy(energy, coords, p, params=FIXED)
        out[name] = (prob, _sym_functions(energy, coords))
    return out


def _points(n: int, count: int, seed: int):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(LO, HI, n), float(rng.uniform(LO, HI))) for _ in range(count)]


def _assert_rel(actual, expected, rtol, what=""):
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    assert actual.shape == expected.shape, what
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    err = float(np.max(np.abs(actual - expected)))
    assert err <= rtol * scale, f"{what}: max error {err:.3e} > {rtol:g} * {scale:.3e}"


def _fd_gradient(prob, q, pv, h=1e-5):
    g = np.empty(len(q))
    for i in range(len(q)):
        e = np.zeros(len(q))
        e[i] = h
        g[i] = (prob.energy(q + e, pv) - prob.energy(q - e, pv)) / (2 * h)
    return g


def _fd_hessian(prob, q, pv, h=1e-5):
    n = len(q)
    H = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        H[:, j] = (prob.residual(q + e, pv) - prob.residual(q - e, pv)) / (2 * h)
    return H


def _jacobian(prob, q, pv):
    """``[H | F_p]``: the Jacobian of ``F`` in ``(q, p)``."""
    return np.column_stack([prob.hessian(q, pv).toarray(), prob.dresidual_dp(q, pv)])


# --------------------------------------------------------------------------- exact agreement
@pytest.mark.parametrize("name", list(ENERGIES))
def test_energy_gradient_hessian_equal_sympy(compiled, name):
    prob, (fE, fg, fH, fp) = compiled[name]
    n = prob.n
    assert prob.coord_names == tuple(str(c) for c in ENERGIES[name][1])
    for k, (q, pv) in enumerate(_points(n, 25, seed=100 + len(name))):
        _assert_rel(prob.energy(q, pv), fE(q, pv), RTOL_EXACT, f"{name} energy at point {k}")
        _assert_rel(prob.residual(q, pv), fg(q, pv), RTOL_EXACT, f"{name} gradient at point {k}")
        _assert_rel(prob.hessian(q, pv).toarray(), fH(q, pv), RTOL_EXACT, f"{name} Hessian at {k}")
        _assert_rel(prob.dresidual_dp(q, pv), fp(q, pv), RTOL_EXACT, f"{name} dF/dp at {k}")
        F, hv, Fp = prob.linearization(q, pv)
        np.testing.assert_array_equal(F, prob.residual(q, pv))
        np.testing.assert_array_equal(Fp, prob.dresidual_dp(q, pv))
        np.testing.assert_array_equal(hv, prob.hessian_values(q, pv))


@pytest.mark.parametrize("name", list(ENERGIES))
def test_hessian_is_symmetric(compiled, name):
    prob, _ = compiled[name]
    for q, pv in _points(prob.n, 10, seed=7):
        H = prob.hessian(q, pv).toarray()
        scale = max(1.0, float(np.max(np.abs(H))))
        assert np.max(np.abs(H - H.T)) <= 1e-14 * scale
    # the sparsity pattern itself is symmetric
    pattern = np.zeros((prob.n, prob.n), dtype=bool)
    cols = np.repeat(np.arange(prob.n), np.diff(prob.hess_colptr))
    pattern[prob.hess_rows, cols] = True
    assert np.array_equal(pattern, pattern.T)


# --------------------------------------------------------------------------- finite differences
@pytest.mark.parametrize("name", list(ENERGIES))
def test_gradient_and_hessian_match_finite_differences(compiled, name):
    prob, _ = compiled[name]
    for k, (q, pv) in enumerate(_points(prob.n, 8, seed=200 + len(name))):
        g = prob.residual(q, pv)
        g_fd = _fd_gradient(prob, q, pv)
        _assert_rel(g, g_fd, RTOL_FD, f"{name} gradient vs FD at point {k}")
        H = prob.hessian(q, pv).toarray()
        _assert_rel(H, _fd_hessian(prob, q, pv), RTOL_FD, f"{name} Hessian vs FD at point {k}")
    # the tolerance discriminates: a derivative wrong by 1e-4 relative fails it
    q, pv = _points(prob.n, 1, seed=3)[0]
    g = prob.residual(q, pv)
    wrong = g * (1 + 1e-4)
    assert np.max(np.abs(wrong - _fd_gradient(prob, q, pv))) > RTOL_FD * np.max(np.abs(g))


@pytest.mark.parametrize("name", list(ENERGIES))
def test_dresidual_dp_matches_finite_differences(compiled, name):
    prob, _ = compiled[name]
    h = 1e-5
    for k, (q, pv) in enumerate(_points(prob.n, 8, seed=300 + len(name))):
        fd = (prob.residual(q, pv + h) - prob.residual(q, pv - h)) / (2 * h)
        _assert_rel(prob.dresidual_dp(q, pv), fd, RTOL_FD, f"{name} dF/dp vs FD at point {k}")


@pytest.mark.parametrize("name", list(ENERGIES))
def test_second_derivative_matches_finite_differences(compiled, name):
    prob, _ = compiled[name]
    n = prob.n
    rng = np.random.default_rng(400 + len(name))
    h = 1e-5
    for k, (q, pv) in enumerate(_points(n, 8, seed=500 + len(name))):
        v = rng.standard_normal(n + 1)
        wv = rng.standard_normal(n + 1)
        wv *= 0.2 / np.linalg.norm(wv)      # keep q +- h w inside the box
        d2 = prob.second_derivative(q, pv, v, wv)
        assert d2.shape == (n,)
        Jp = _jacobian(prob, q + h * wv[:-1], pv + h * wv[-1])
        Jm = _jacobian(prob, q - h * wv[:-1], pv - h * wv[-1])
        fd = (Jp - Jm) @ v / (2 * h)
        _assert_rel(d2, fd, RTOL_FD, f"{name} D2F[v, w] vs FD at point {k}")
        # a symmetric bilinear form
        _assert_rel(prob.second_derivative(q, pv, wv, v), d2, 1e-12, f"{name} D2F symmetry")
        # bilinear: linear in v
        _assert_rel(prob.second_derivative(q, pv, 3 * v, wv), 3 * d2, 1e-12, f"{name} D2F linear")


def test_second_derivative_parameter_direction(compiled):
    """Along ``w = e_p`` the second derivative is ``d/dp [H | F_p] v``, checked against sympy."""
    prob, _ = compiled["pow"]
    energy, coords = ENERGIES["pow"]
    grad = [sp.diff(energy, c) for c in coords]
    J = sp.Matrix([[sp.diff(g, c) for c in (*coords, p)] for g in grad])
    dJdp = sp.lambdify((*coords, p, a, b), sp.diff(J, p), modules="numpy")
    q, pv = np.array([0.4, 0.6, 0.3]), 0.55
    v = np.array([0.3, -1.2, 0.7, 2.0])
    e_p = np.array([0.0, 0.0, 0.0, 1.0])
    ref = np.array(dJdp(*q, pv, FIXED[a], FIXED[b]), dtype=float) @ v
    _assert_rel(prob.second_derivative(q, pv, v, e_p), ref, 1e-12, "D2F[v, e_p]")


# --------------------------------------------------------------------------- property
_HYP_ENERGY = (a * sp.sin(x * y) * sp.exp(z / 2) + sp.sqrt(1 + x ** 2 * z ** 2) * p
               + sp.atan2(y + 3, 2 + x ** 2 - z) * z ** 3 + b * sp.log(10 + x * y * z) + (1 + x ** 2) ** (p / 2)
               + (x - 3) ** 5 * p + (y - 3) ** -3 + z ** 4 * x ** 3)
_HYP = {}


def _hyp_problem():
    if not _HYP:
        _HYP["prob"] = EnergyProblem.from_sympy(_HYP_ENERGY, (x, y, z), p, params=FIXED)
        _HYP["sym"] = _sym_functions(_HYP_ENERGY, (x, y, z))
    return _HYP["prob"], _HYP["sym"]


_box = st.floats(min_value=-2.0, max_value=2.0, allow_nan=False, allow_infinity=False)


# hypothesis's failure report imports a module that warns about mypy_extensions.TypedDict; with the
# project's filterwarnings = error that would turn a falsifying example into a pytest INTERNALERROR
@pytest.mark.filterwarnings("ignore:mypy_extensions.TypedDict is deprecated:DeprecationWarning")
@settings(max_examples=60, deadline=None, derandomize=True)
@given(qx=_box, qy=_box, qz=_box, pv=_box)
def test_property_random_points_in_box(qx, qy, qz, pv):
    prob, (fE, fg, fH, _) = _hyp_problem()
    q = np.array([qx, qy, qz])
    _assert_rel(prob.energy(q, pv), fE(q, pv), RTOL_EXACT, "energy")
    _assert_rel(prob.residual(q, pv), fg(q, pv), RTOL_EXACT, "gradient")
    H = prob.hessian(q, pv).toarray()
    _assert_rel(H, fH(q, pv), RTOL_EXACT, "Hessian")
    assert np.max(np.abs(H - H.T)) <= 1e-14 * max(1.0, np.max(np.abs(H)))


# --------------------------------------------------------------------------- errors
@pytest.mark.parametrize("bad, name", [(sp.gamma(x), "gamma"), (sp.besselj(0, x), "besselj"),
                                       (sp.floor(x), "floor"), (sp.erf(y) * x, "erf"),
                                       (sp.sign(x - y), "sign"), (sp.zeta(x), "zeta")])
def test_unsupported_function_raises_naming_it(bad, name):
    with pytest.raises(TranslationError, match=name):
        EnergyProblem.from_sympy(x ** 2 + y ** 2 + bad, (x, y), p)
    # also inside an output
    with pytest.raises(TranslationError, match=name):
        EnergyProblem.from_sympy(x ** 2 + y ** 2, (x, y), p, outputs={"o": bad + x})


def test_translation_error_is_a_value_error_listing_supported():
    with pytest.raises(ValueError, match=r"gamma.*supported: .*atan2"):
        EnergyProblem.from_sympy(sp.gamma(x) * p, (x,), p)


def test_non_finite_constants_raise():
    with pytest.raises(TranslationError, match="oo"):
        EnergyProblem.from_sympy(x ** 2 + sp.oo * x, (x,), p)
    with pytest.raises(TranslationError, match="zoo"):
        EnergyProblem.from_sympy(x ** 2 + sp.zoo * x, (x,), p)


def test_nan_constant_raises():
    """A NaN in the energy is not a finite number and must be refused like oo and zoo."""
    with pytest.raises(TranslationError, match="nan"):
        EnergyProblem.from_sympy(sp.Piecewise((sp.nan, x < 0), (x ** 2, True)) * p, (x,), p)


def test_piecewise_without_otherwise_raises():
    with pytest.raises(TranslationError, match="otherwise"):
        EnergyProblem.from_sympy(sp.Piecewise((x ** 2, x < p)), (x,), p)


@pytest.mark.parametrize("stray", ["zeta_k", "mu0"])
def test_unknown_symbol_raises_problem_error_naming_it(stray):
    s = sp.Symbol(stray)
    with pytest.raises(ProblemError, match=stray):
        EnergyProblem.from_sympy(a * x ** 2 + s * x + p * y ** 2, (x, y), p, params={a: 1.0})
    with pytest.raises(ProblemError, match=stray):
        EnergyProblem.from_sympy(x ** 2, (x,), p, outputs={"o": s * x})


# --------------------------------------------------------------------------- parameters and cache
def test_with_params_changes_values_without_recompiling():
    k1, k2 = sp.symbols("k1 k2", real=True)
    energy = k1 * x ** 2 / 2 + k2 * sp.sin(x) * y + p * y ** 3 / 3 - 0.3141592653589 * x * y
    prob = EnergyProblem.from_sympy(energy, (x, y), p, params={k1: 2.0, k2: 0.5})
    before = compile_cache_info()
    other = prob.with_params(k1=5.0)
    third = other.with_params(k2=-1.5, k1=0.25)
    after = compile_cache_info()
    assert after["misses"] == before["misses"]
    assert after["size"] == before["size"]
    assert prob.params == {"k1": 2.0, "k2": 0.5}          # the original is unchanged
    assert other.params == {"k1": 5.0, "k2": 0.5}
    assert third.params == {"k1": 0.25, "k2": -1.5}
    q, pv = np.array([0.7, -0.4]), 1.3

    def ref(k1v, k2v):
        return np.array([k1v * q[0] + k2v * np.cos(q[0]) * q[1] - 0.3141592653589 * q[1],
                         k2v * np.sin(q[0]) + pv * q[1] ** 2 - 0.3141592653589 * q[0]])

    for pr, (k1v, k2v) in ((prob, (2.0, 0.5)), (other, (5.0, 0.5)), (third, (0.25, -1.5))):
        _assert_rel(pr.residual(q, pv), ref(k1v, k2v), 1e-14, "residual after with_params")
        _assert_rel(pr.hessian(q, pv).toarray()[0, 0], k1v - k2v * np.sin(q[0]) * q[1], 1e-14, "H00")
        e = k1v * q[0] ** 2 / 2 + k2v * np.sin(q[0]) * q[1] + pv * q[1] ** 3 / 3 - 0.3141592653589 * q[0] * q[1]
        _assert_rel(pr.energy(q, pv), e, 1e-14, "energy")
    # the compiled functions are shared, the values are CasADi inputs
    assert other.functions["residual"] is prob.functions["residual"]
    f = prob.functions["energy"]
    assert float(f(q, pv, [5.0, 0.5])) == pytest.approx(other.energy(q, pv), rel=1e-15)


def test_same_energy_twice_is_a_cache_hit():
    energy = 0.123456789 * x ** 7 + p * sp.cos(x * y) + y ** 2
    first = EnergyProblem.from_sympy(energy, (x, y), p)
    info1 = compile_cache_info()
    second = EnergyProblem.from_sympy(energy, (x, y), p)
    info2 = compile_cache_info()
    assert info2["misses"] == info1["misses"]
    assert info2["hits"] == info1["hits"] + 1
    assert second.key == first.key
    assert second.functions["hessian"] is first.functions["hessian"]
    # a different structure (other coordinate order) is a miss
    EnergyProblem.from_sympy(energy, (y, x), p)
    assert compile_cache_info()["misses"] == info2["misses"] + 1


def test_functions_dict_and_names():
    prob = EnergyProblem.from_sympy(a * x ** 2 + p * y, (x, y), p, params={a: 2.0})
    fns = prob.functions
    assert set(fns) == {"energy", "residual", "hessian", "dresidual_dp", "newton", "outputs",
                        "second_derivative"}
    assert fns["residual"].name_in() == ["q", "p", "k"]
    np.testing.assert_allclose(np.asarray(fns["residual"]([1.5, 0.0], 2.0, [2.0])).ravel(), [6.0, 2.0],
                               rtol=0, atol=1e-15)
