"""C code generation (slitcont.codegen): the compiled function equals CasADi's VM, is cached on
disk by structure key, and falls back to the VM when disabled."""

import casadi as ca
import numpy as np
import sympy as sp

from slitcont import codegen
from slitcont.problem import EnergyProblem


def _function():
    x = ca.SX.sym("x", 3)
    return ca.Function("cg_probe", [x], [ca.vertcat(ca.sin(x[0]) * x[1], x[2] ** 3 - x[0])])


def test_compiled_equals_vm_and_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("SLITCONT_CACHE_DIR", str(tmp_path))
    f = _function()
    g = codegen.compiled(f, key="probe-1")
    libs = list((tmp_path / "functions").glob("cg_probe_*.so"))
    assert len(libs) == 1, "one library per structure key"
    x = np.array([0.3, -1.7, 2.2])
    np.testing.assert_allclose(np.asarray(g(x)).ravel(), np.asarray(f(x)).ravel(), rtol=0, atol=1e-15)
    mtime = libs[0].stat().st_mtime_ns
    codegen.compiled(f, key="probe-1")
    assert libs[0].stat().st_mtime_ns == mtime, "a cache hit compiles nothing"
    codegen.compiled(f, key="probe-2")
    assert len(list((tmp_path / "functions").glob("cg_probe_*.so"))) == 2


def test_disabled_returns_the_vm_function(tmp_path, monkeypatch):
    monkeypatch.setenv("SLITCONT_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("SLITCONT_CODEGEN", "0")
    f = _function()
    assert codegen.compiled(f, key="probe") is f
    assert not (tmp_path / "functions").exists()


def test_problem_with_codegen_solves_like_the_vm(tmp_path, monkeypatch):
    monkeypatch.setenv("SLITCONT_CACHE_DIR", str(tmp_path))
    u, v, lam = sp.symbols("u v lam")
    energy = (u**2 + v**2) / 2 + u**4 / 4 - lam * u + sp.Rational(1, 10) * u * v**2
    vm = EnergyProblem.from_sympy(energy, [u, v], lam, structure_key=("codegen-test", 1))
    fast = EnergyProblem.from_sympy(energy, [u, v], lam, structure_key=("codegen-test", 1), codegen=True)
    q = np.array([0.4, -0.2])
    for p in (0.0, 0.7):
        np.testing.assert_allclose(fast.residual(q, p), vm.residual(q, p), rtol=0, atol=1e-14)


def test_element_maps_of_many_elements_are_compiled_and_equal_the_vm(tmp_path, monkeypatch):
    """An element group of at least COMPILE_MIN_ELEMENTS elements is evaluated by a compiled map
    (cached on disk under elements/); its gradient, Hessian, dF/dp and dE/dp equal the VM's."""
    import sys
    from pathlib import Path

    from slitcont import assembly

    sys.path.insert(0, str(Path(__file__).parent))
    from bratu_models import bratu1d_elements

    n = 2 * assembly.COMPILE_MIN_ELEMENTS
    q = np.sin(np.linspace(0.0, 3.0, n))
    values = {}
    for flag in ("0", "1"):
        monkeypatch.setenv("SLITCONT_CACHE_DIR", str(tmp_path / flag))
        monkeypatch.setenv("SLITCONT_CODEGEN", flag)
        assembly.clear_assembly_cache()
        prob = bratu1d_elements(n)
        F, H, Fp = prob.linearization(q, 1.3)
        values[flag] = (F, H, Fp, prob.dE_dp(q, 1.3), prob.energy(q, 1.3))
    assembly.clear_assembly_cache()
    assert not (tmp_path / "0" / "elements").exists()
    assert len(list((tmp_path / "1" / "elements").glob("*.so"))) >= 2   # the Newton and the dE/dp maps
    for vm, compiled in zip(values["0"], values["1"]):
        np.testing.assert_allclose(compiled, vm, rtol=1e-13, atol=1e-13)
