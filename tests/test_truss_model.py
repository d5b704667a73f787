"""The slit-truss model: its energy, geometry, symmetry and reference numbers.

Reference values come from ``reference_truss`` (plain scipy root finding), not
from the continuation engine.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq

import reference_truss as ref
from slitcont.truss import (KAPPA_ALPHA, KAPPA_THETA, KS, LH, truss_joints, truss_model)

EPS_B = 0.0505559          # the paper, 7 digits (closed form: reference_truss)
EPS_O = 0.0585073          # the paper (0.058507), one more digit from the reference solver


def _symbols(model):
    by_name = {s.name: s for s in model.params}
    return (*model.coords, model.param, by_name["k_s"], by_name["l_H"],
            by_name["kappa_alpha"], by_name["kappa_theta"])


def _energy_function(model):
    """``E(x, theta, eps, ks, lH, kappa_alpha, kappa_theta)`` as a numpy function."""
    return sp.lambdify(_symbols(model), model.energy, modules="numpy")


@pytest.fixture(scope="module")
def model():
    return truss_model()


@pytest.fixture(scope="module")
def onsets():
    return ref.hysteresis_onset()


# --------------------------------------------------------------------------- structure

def test_model_fields(model):
    x, theta = model.coords
    assert model.name == "truss"
    assert (x.name, theta.name, model.param.name) == ("x", "theta", "eps")
    assert model.unilateral == (theta,)
    assert set(model.outputs) == {"x_m", "alpha"} and model.outputs["x_m"] == x
    # alpha is the spring-bar angle at R1: pi/2 at rest; bounds keep the truss in its physical range
    subs = {x: 0, theta: 0, model.param: 0, **model.params}
    assert abs(float(model.outputs["alpha"].subs(subs)) - math.pi / 2) < 1e-15
    assert dict(model.bounds) == {theta: (-math.pi, math.pi), "alpha": (0.0, math.pi)}
    values = {s.name: v for s, v in model.params.items()}
    assert values == {"k_s": KS, "l_H": LH, "kappa_alpha": KAPPA_ALPHA,
                      "kappa_theta": pytest.approx(3 * KAPPA_ALPHA)}
    assert KAPPA_THETA == pytest.approx(0.144, abs=1e-15)
    for key in ("eps", "x_m", "theta", "kappa_alpha", "kappa_theta"):
        assert key in model.labels
    assert model.labels["eps"] == r"\varepsilon"
    assert r"\kappa_{\theta}" in model.latex()


def test_energy_depends_on_coords_param_and_four_parameters_only(model):
    assert model.energy.free_symbols == set(_symbols(model))
    assert len(model.energy.free_symbols) == 7


def test_parameter_values_are_not_substituted():
    a = truss_model()
    b = truss_model(ks=2.0, lH=0.2, kappa_alpha=0.01, kappa_theta=0.5, side="right")
    assert a.energy == b.energy
    assert {s.name: v for s, v in b.params.items()} == {
        "k_s": 2.0, "l_H": 0.2, "kappa_alpha": 0.01, "kappa_theta": 0.5}


def test_energy_uses_only_smooth_functions(model):
    funcs = {type(f).__name__ for f in model.energy.atoms(sp.Function)}
    assert funcs <= {"sin", "cos", "atan2"}
    assert not model.energy.has(sp.Abs, sp.sign, sp.Piecewise, sp.Max, sp.Min)


# --------------------------------------------------------------------------- energy values

@pytest.mark.parametrize("side", ["right", "left"])
def test_energy_vanishes_at_the_undeformed_state(side):
    m = truss_model(side=side)
    x, theta = m.coords
    E0 = m.energy.subs({x: 0, theta: 0, m.param: 0})
    assert sp.simplify(E0) == 0
    assert float(E0.subs(m.params)) == 0.0


def test_straight_closed_state_is_an_equilibrium_for_every_eps(model):
    x, theta = model.coords
    y = sp.Symbol("y", positive=True)       # y = 1 - eps > 0: the truss is not flattened
    dEdx = sp.diff(model.energy, x).subs({x: 0, theta: 0, model.param: 1 - y})
    assert sp.simplify(dEdx) == 0
    f = sp.lambdify(_symbols(model), sp.diff(model.energy, x), modules="numpy")
    eps = np.linspace(-0.2, 0.5, 71)
    assert np.max(np.abs(f(0.0, 0.0, eps, KS, LH, KAPPA_ALPHA, KAPPA_THETA))) < 1e-15


@pytest.mark.parametrize("ks, kappa_alpha", [(KS, KAPPA_ALPHA), (2.0, 0.1), (1.0, 0.2)])
def test_buckling_strain_from_linearisation(model, ks, kappa_alpha):
    x, theta = model.coords
    d2 = sp.lambdify(_symbols(model), sp.diff(model.energy, x, 2), modules="numpy")
    root = brentq(lambda e: d2(0.0, 0.0, e, ks, LH, kappa_alpha, KAPPA_THETA), 0.0, 0.45,
                  xtol=1e-15)
    assert root == pytest.approx(ref.eps_b(kappa_alpha, ks), abs=1e-10)
    assert ref.eps_b() == pytest.approx(EPS_B, abs=1e-7)


@pytest.mark.parametrize("side", ["right", "left"])
def test_energy_matches_hand_written_numpy_energy(side):
    m = truss_model(side=side)
    E = _energy_function(m)
    rng = np.random.default_rng(1)
    for _ in range(40):
        x, th, e = rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 1.2), rng.uniform(-0.1, 0.3)
        ks, lH, ka, kt = rng.uniform(0.5, 2), rng.uniform(0.05, 0.3), rng.uniform(0, 0.1), \
            rng.uniform(0, 0.3)
        expected = ref.energy_numpy(x, th, e, ks, lH, ka, kt, side=side)
        assert E(x, th, e, ks, lH, ka, kt) == pytest.approx(expected, rel=1e-12, abs=1e-14)


def test_mirror_left_energy_equals_right_energy_at_minus_x():
    right, left = truss_model(side="right"), truss_model(side="left")
    assert _symbols(right) == _symbols(left)
    Er, El = _energy_function(right), _energy_function(left)
    rng = np.random.default_rng(2)
    for _ in range(100):
        x, th, e = rng.uniform(-0.6, 0.6), rng.uniform(-0.5, 1.5), rng.uniform(-0.1, 0.4)
        p = (rng.uniform(0.5, 2), rng.uniform(0.05, 0.5), rng.uniform(0, 0.2), rng.uniform(0, 0.3))
        assert abs(El(x, th, e, *p) - Er(-x, th, e, *p)) < 1e-13


# --------------------------------------------------------------------------- geometry

@pytest.mark.parametrize("side, h_sign", [("right", -1.0), ("left", 1.0)])
def test_joints(side, h_sign):
    x, theta, eps, lH = 0.17, 0.4, 0.06, 0.125
    j = truss_joints(x, theta, eps, lH=lH, side=side)
    assert set(j) == {"B", "R1", "H", "R2", "T"}
    assert all(v.shape == (2,) for v in j.values())
    np.testing.assert_allclose(j["B"], [0, 0], atol=1e-15)
    np.testing.assert_allclose(j["T"], [0, 2 * (1 - eps)], atol=1e-15)
    np.testing.assert_allclose((j["R1"] + j["R2"]) / 2, [x, 1 - eps], atol=1e-15)
    assert j["H"][1] == pytest.approx(1 - eps, abs=1e-15)
    assert np.sign(j["H"][0] - x) == h_sign
    assert np.linalg.norm(j["H"] - j["R1"]) == pytest.approx(lH, abs=1e-15)
    assert np.linalg.norm(j["R2"] - j["H"]) == pytest.approx(lH, abs=1e-15)
    u, v = j["R1"] - j["H"], j["R2"] - j["H"]
    assert math.acos(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v))) == \
        pytest.approx(theta, abs=1e-13)
    rest = truss_joints(0, 0, 0, lH=lH, side=side)
    np.testing.assert_allclose(rest["R1"], rest["R2"], atol=1e-15)
    np.testing.assert_allclose(rest["R1"], [0, 1], atol=1e-15)


def test_joints_mirror():
    r = truss_joints(-0.2, 0.3, 0.05, side="right")
    l = truss_joints(0.2, 0.3, 0.05, side="left")
    for k in r:
        np.testing.assert_allclose(l[k], r[k] * [-1, 1], atol=1e-15)


# --------------------------------------------------------------------------- validation

@pytest.mark.parametrize("kwargs, name", [
    ({"ks": 0.0}, "ks"), ({"ks": -1.0}, "ks"), ({"ks": math.inf}, "ks"), ({"ks": "1"}, "ks"),
    ({"lH": 0.0}, "lH"), ({"lH": 1.0}, "lH"), ({"lH": math.nan}, "lH"), ({"lH": True}, "lH"),
    ({"kappa_alpha": -0.01}, "kappa_alpha"), ({"kappa_alpha": math.nan}, "kappa_alpha"),
    ({"kappa_theta": -1e-9}, "kappa_theta"), ({"kappa_theta": -math.inf}, "kappa_theta"),
    ({"kappa_theta": 1j}, "kappa_theta"), ({"side": "top"}, "side"), ({"side": None}, "side"),
])
def test_invalid_inputs_name_the_argument_and_value(kwargs, name):
    (value,) = kwargs.values()
    with pytest.raises(ValueError, match=rf"^{name} = {repr(value)} is invalid: allowed"):
        truss_model(**kwargs)


def test_zero_torsional_stiffnesses_are_allowed():
    m = truss_model(kappa_alpha=0.0, kappa_theta=0.0)
    assert sorted(m.params.values()) == [0.0, 0.0, LH, KS]
    assert {s.name: v for s, v in truss_model(kappa_alpha=0.02).params.items()}[
        "kappa_theta"] == pytest.approx(0.06)


def test_joints_validate_side_and_lH():
    with pytest.raises(ValueError, match="side"):
        truss_joints(0, 0, 0, side="middle")
    with pytest.raises(ValueError, match="lH"):
        truss_joints(0, 0, 0, lH=-0.1)


# --------------------------------------------------------------------------- opening and closing

@pytest.mark.parametrize("kappa_theta", [0.01, 0.048, 0.144])
def test_opening_strain_is_independent_of_kappa_theta(kappa_theta):
    eps_o, x_o = ref.opening_point(kappa_theta=kappa_theta)
    assert eps_o == pytest.approx(EPS_O, abs=1e-6)
    assert x_o > 0                           # the right-buckled branch opens (right slit)
    # the contact moment vanishes when the pivot H = (x - lH, y_m) is on the load line x = 0
    assert x_o == pytest.approx(LH, abs=1e-10)
    assert ref.closed_branch_residual(x_o, eps_o) == pytest.approx(0.0, abs=1e-13)


def test_left_slit_opens_on_the_left_buckled_branch():
    eps_r, x_r = ref.opening_point(side="right")
    eps_l, x_l = ref.opening_point(side="left")
    assert eps_l == pytest.approx(eps_r, abs=1e-12)
    assert x_l == pytest.approx(-x_r, abs=1e-12)


def test_multiplier_never_crosses_zero_on_the_other_buckled_branch(model):
    x, theta = model.coords
    dE = sp.lambdify(_symbols(model), [sp.diff(model.energy, v) for v in (x, theta)], "numpy")
    p = (KS, LH, KAPPA_ALPHA, KAPPA_THETA)
    for eps in np.linspace(ref.eps_b() + 1e-4, 0.45, 60):
        xl = brentq(lambda s: dE(s, 0.0, eps, *p)[0], -0.95, -1e-9, xtol=1e-14)
        assert dE(xl, 0.0, eps, *p)[1] > 0   # closed slit stays admissible (compressed)


def test_fold_below_opening_strain_for_small_kappa_theta():
    eps_o = ref.opening_strain(kappa_theta=0.03)
    fold = ref.open_fold(kappa_theta=0.03)
    assert fold.eps_c < eps_o - 1e-3
    assert fold.theta > 0                    # admissible: hysteresis
    assert fold.x > 0
    model = truss_model(kappa_theta=0.03)
    x, theta = model.coords
    hess = sp.hessian(model.energy, (x, theta)).subs(model.params)
    h = np.array(hess.subs({x: fold.x, theta: fold.theta, model.param: fold.eps_c}),
                 dtype=float)
    eig = np.linalg.eigvalsh(h)
    assert abs(eig[0]) < 1e-10 and eig[1] > 0.1


def test_onset_values(onsets):
    assert 0.005 < onsets.kappa_theta_b < onsets.kappa_theta_o < 0.2
    # the paper's kappa_theta = 3 kappa_alpha lies above the hysteresis onset
    assert onsets.kappa_theta_o < KAPPA_THETA
    assert onsets.kappa_theta_o == pytest.approx(ref.kappa_theta_onset_exact(), abs=1e-9)
    at_o = ref.open_fold(kappa_theta=onsets.kappa_theta_o)
    assert at_o.eps_c == pytest.approx(ref.opening_strain(), abs=1e-9)
    assert at_o.theta == pytest.approx(0.0, abs=1e-9)
    at_b = ref.open_fold(kappa_theta=onsets.kappa_theta_b)
    assert at_b.eps_c == pytest.approx(ref.eps_b(), abs=1e-10)


def test_closing_strain_increases_with_kappa_theta():
    eps_c = [ref.open_fold(kappa_theta=k).eps_c for k in (0.01, 0.02, 0.03, 0.048, 0.08)]
    assert np.all(np.diff(eps_c) > 0)


# --------------------------------------------------------------------------- primitives

def test_mechanics_primitives():
    from slitcont.mechanics import angle_between, bar_end, spring, torsional_hinge

    a, b = sp.symbols("a b", positive=True)
    assert sp.simplify(spring((0, 0), (3, 4), 5, a)) == 0
    assert sp.simplify(spring((0, 0), (0, 2), 1, a) - a / 2) == 0
    assert torsional_hinge(b, 1, a) == a * (b - 1) ** 2 / 2
    assert angle_between((1, 0), (0, 1)) == sp.pi / 2
    assert angle_between((0, 1), (1, 0)) == -sp.pi / 2
    assert angle_between((2, 0), (1, 1)) == sp.pi / 4
    assert list(bar_end((1, 1), 2, sp.pi / 2)) == [1, 3]
    with pytest.raises(ValueError, match="2 components"):
        spring((0, 0, 0), (1, 1), 1, 1)
