"""A factorisation recognises its matrix's pattern by the identity of its index arrays.

The engine's Hessians are shallow copies of a template (`_modes._with_data`): same index arrays,
new values. These tests check that the shortcut gives the same bits as a freshly built matrix,
that two patterns of one size are never confused, and that an unsorted template is copied.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sps

from slitcont._linalg import factor
from slitcont._modes import _with_data


def _laplacian(m: int, shift: float) -> sps.csc_matrix:
    """2D five-point Laplacian on m x m nodes minus ``shift`` I: half-bandwidth m, beyond the
    banded path's limit for m > 64 (QDLDL's path)."""
    T = sps.diags([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], [-1, 0, 1])
    A = sps.kronsum(T, T, format="csc") - shift * sps.eye(m * m, format="csc")
    A.sort_indices()
    return sps.csc_matrix(A)


@pytest.fixture(scope="module")
def templates():
    a = _laplacian(70, 0.0)
    # another pattern of the same size: an extra coupling two rows further away
    c = (a + 1e-3 * (sps.eye(4900, k=140, format="csc") + sps.eye(4900, k=-140, format="csc"))).tocsc()
    c.sort_indices()
    assert a.has_sorted_indices and c.has_sorted_indices
    return a, c


def test_shallow_copies_share_the_pattern(templates):
    a = templates[0]
    h = _with_data(a, a.data * 2.0)
    assert h.indices is a.indices and h.indptr is a.indptr
    assert h.has_sorted_indices
    np.testing.assert_array_equal(a.data * 2.0, h.data)


def test_an_unsorted_template_is_copied():
    A = sps.csc_matrix((np.array([1.0, 2.0, 3.0]), np.array([1, 0, 1]), np.array([0, 2, 3])), shape=(2, 2))
    assert not A.has_sorted_indices
    before = A.indices.copy()
    h = _with_data(A, np.array([4.0, 5.0, 6.0]))
    assert h.indices is not A.indices
    h.sort_indices()                                   # in place, on the copy only
    np.testing.assert_array_equal(A.indices, before)


@pytest.mark.parametrize("shift", [0.0, 0.05])       # definite, and indefinite (15 eigenvalues below 0.05)
def test_the_shortcut_gives_the_same_bits(templates, shift):
    a, _ = templates
    values = a.data - shift * (a.indices == np.repeat(np.arange(a.shape[0]), np.diff(a.indptr)))
    rhs = np.linspace(-1.0, 1.0, a.shape[0])
    fresh = factor(sps.csc_matrix((values.copy(), a.indices.copy(), a.indptr.copy()), shape=a.shape),
                   symmetric=True)
    x_fresh, neg_fresh, sign_fresh = fresh.solve(rhs), fresh.negative, fresh.det_sign()
    assert "QDLDL" in fresh.inertia_method            # the path whose analysis is kept per pattern
    results = []
    for _ in range(3):                                 # repeated: the pattern found by identity
        f = factor(_with_data(a, values), symmetric=True)
        results.append((f.solve(rhs), f.negative, f.det_sign()))
    for x, neg, sign in results:
        np.testing.assert_array_equal(x, x_fresh)
        assert neg == neg_fresh and sign == sign_fresh
    if shift:
        # the 2D Laplacian's eigenvalues 4 - 2 cos(k pi/71) - 2 cos(l pi/71), k, l = 1..70: those below
        # the shift (15 of them at 0.05)
        k = np.arange(1, 71)
        lam = 4 - 2 * np.cos(k[:, None] * np.pi / 71) - 2 * np.cos(k[None, :] * np.pi / 71)
        assert neg_fresh == int(np.sum(lam < shift)) == 15
    else:
        assert neg_fresh == 0


def test_two_patterns_of_one_size_alternate(templates):
    """Factorising two patterns of the same size in turn: each solve is its own matrix's."""
    a, c = templates
    rhs = np.cos(np.arange(a.shape[0]))
    for _ in range(2):
        for A in (a, c):
            f = factor(_with_data(A, A.data), symmetric=True)
            x = f.solve(rhs)
            assert np.max(np.abs(A @ x - rhs)) < 1e-9


def test_the_relaxation_restricts_the_hessian_to_a_shared_pattern():
    """The Newton relaxation's Hessian on the free coordinates equals scipy's restriction of the full
    one, value for value, and its index arrays are the same objects from one state to the next."""
    from slitcont.beam import Slit, beam_model, beam_params
    from slitcont._modes import free_hessian as _free_hessian
    from slitcont.relax import _free

    model = beam_model(t=0.125, segments=16, slits=[Slit("right", 0.0, 0.6)])
    prob = model.problem().with_params(**beam_params(model.layout))
    rng = np.random.default_rng(2)
    mode = tuple(prob.unilateral[:3])                       # three strips open, the rest closed
    free = _free(prob, mode)
    assert len(free) < prob.n
    mats = []
    for _ in range(2):
        q = 1e-2 * rng.standard_normal(prob.n)
        H = _free_hessian(prob, q, 0.05, free)
        ref = sps.csc_matrix(prob.hessian(q, 0.05)[free][:, free])
        ref.sort_indices()
        np.testing.assert_array_equal(H.indptr, ref.indptr)
        np.testing.assert_array_equal(H.indices, ref.indices)
        np.testing.assert_array_equal(H.data, ref.data)
        mats.append(H)
    assert mats[0].indices is mats[1].indices and mats[0].data is not mats[1].data


def test_the_cone_test_blocks_are_scipys_blocks():
    """The cone test's blocks gathered by precomputed indices (``restrict_values``,
    ``hessian_columns``) equal scipy's fancy-indexed blocks value for value, and the verdict on a
    straight state's strips taken as degenerate is stable below buckling and unstable above."""
    from slitcont._modes import hessian_columns, restrict_values
    from slitcont.beam import Slit, beam_model, beam_params
    from slitcont.stability import cone_stability

    model = beam_model(t=0.125, segments=16, slits=[Slit("right", 0.0, 0.6)])
    prob = model.problem().with_params(**beam_params(model.layout))
    rng = np.random.default_rng(5)
    q = 1e-2 * rng.standard_normal(prob.n)
    _, Hv, _ = prob.linearization(q, 0.05)
    H = sps.csc_matrix(prob.hessian(q, 0.05))
    uni = list(prob.unilateral)
    degen = uni[:2]
    free = [i for i in range(prob.n) if i not in uni]
    A = restrict_values(prob, Hv, free)
    ref = sps.csc_matrix(H[free][:, free])
    ref.sort_indices()
    np.testing.assert_array_equal(A.toarray(), ref.toarray())
    np.testing.assert_array_equal(hessian_columns(prob, Hv, degen), H[:, degen].toarray())
    # the straight state, every strip closed and taken as degenerate (a tolerance above its
    # multipliers): the cone test runs on the Schur complement over the strips
    q0 = np.zeros(prob.n)
    verdict = cone_stability(prob, q0, 0.01, mode=(), tol=1e6)
    assert verdict.verdict == "stable" and f"{len(uni)} degenerate" in verdict.reason
    assert cone_stability(prob, q0, 0.06, mode=(), tol=1e6).verdict == "unstable"   # past eps_b: Euler


def test_restricted_patterns_are_kept_per_thread():
    """Two threads restricting the same problem to different free sets, at once: each gets its own
    matrices, equal to scipy's restriction, and the threads keep separate pattern caches. (Before
    the compiled functions' buffers were per thread, this failed 3 times in 8: the two threads'
    evaluations of one problem overwrote each other's arguments.)"""
    import threading

    from slitcont.beam import Slit, beam_model, beam_params
    from slitcont._modes import free_hessian as _free_hessian
    from slitcont.relax import _free

    model = beam_model(t=0.125, segments=12, slits=[Slit("right", 0.0, 0.6)])
    prob = model.problem().with_params(**beam_params(model.layout))
    q = 1e-2 * np.random.default_rng(4).standard_normal(prob.n)
    modes = [tuple(prob.unilateral[:2]), tuple(prob.unilateral[2:5])]
    errors, templates = [], {}

    def work(k):
        free = _free(prob, modes[k])
        ref = sps.csc_matrix(prob.hessian(q, 0.05)[free][:, free])
        ref.sort_indices()
        for _ in range(30):
            H = _free_hessian(prob, q, 0.05, free)
            if not (np.array_equal(H.indices, ref.indices) and np.array_equal(H.data, ref.data)):
                errors.append(k)
        templates[k] = H.indices

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors and len(templates) == 2
    assert templates[0] is not templates[1]
