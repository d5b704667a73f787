"""Linear algebra helpers: permutation parity, determinant sign, inertia (dense and sparse paths)."""

import itertools

import numpy as np
import scipy.sparse as sps

from slitcont._linalg import _parity, factor, inertia


def _parity_by_cycles(p):
    p = list(p)
    seen, cycles = [False] * len(p), 0
    for i in range(len(p)):
        if not seen[i]:
            cycles += 1
            j = i
            while not seen[j]:
                seen[j], j = True, p[j]
    return 1 if (len(p) - cycles) % 2 == 0 else -1


def test_parity_exhaustive_and_random():
    for n in range(1, 7):
        for p in itertools.permutations(range(n)):
            assert _parity(np.array(p)) == _parity_by_cycles(p)
    rng = np.random.default_rng(1)
    for n in rng.integers(1, 3000, 50):
        q = rng.permutation(int(n))
        assert _parity(q) == _parity_by_cycles(q)


def _random_symmetric(n, rng, density=0.02, shift=0.0):
    A = sps.random(n, n, density=density, random_state=np.random.RandomState(int(rng.integers(1e9))))
    return sps.csc_matrix(A + A.T + sps.diags(rng.normal(shift, 1.0, n)))


def test_inertia_matches_eigenvalues_on_both_paths():
    rng = np.random.default_rng(2)
    for n in (5, 40, 120, 400):  # dense LAPACK below 64, sparse LDL^T above
        for shift in (-1.0, 0.0, 3.0):
            A = _random_symmetric(n, rng, shift=shift)
            assert inertia(A) == int(np.sum(np.linalg.eigvalsh(A.toarray()) < 0))


def test_det_sign_matches_numpy():
    rng = np.random.default_rng(3)
    for n in (3, 30, 90, 300):
        A = sps.csc_matrix(sps.random(n, n, density=0.05, random_state=np.random.RandomState(n))
                           + sps.diags(rng.normal(0, 1, n)))
        assert factor(A).det_sign() == int(np.sign(np.linalg.det(A.toarray())))


def _banded_symmetric(n, bw, rng, shift):
    """A symmetric matrix of half-bandwidth ``bw`` (dense diagonals), eigenvalues spread around ``shift``."""
    A = sps.diags(rng.normal(shift, 1.0, n))
    for k in range(1, bw + 1):
        v = rng.normal(0.0, 0.3, n - k)
        A = A + sps.diags(v, k) + sps.diags(v, -k)
    return sps.csc_matrix(A)


def test_banded_path_cholesky_when_positive_definite_lu_otherwise():
    """The banded factorisation (half-bandwidth <= n/4) takes the banded Cholesky exactly when the
    matrix is positive definite -- inertia 0, det > 0 -- and the banded LU otherwise; both solve to
    round-off and give the inertia and determinant sign of the eigenvalues."""
    rng = np.random.default_rng(4)
    for n, bw in ((200, 1), (300, 3), (240, 12)):
        for shift, definite in ((6.0, True), (0.0, False), (-6.0, False)):
            A = _banded_symmetric(n, bw, rng, shift)
            ev = np.linalg.eigvalsh(A.toarray())
            assert (ev.min() > 0) == definite
            f = factor(A, symmetric=True)
            assert f._kind == "band"
            assert (f.inertia_method == "banded Cholesky (positive definite)") == definite
            assert f.negative == int(np.sum(ev < 0))
            assert f.det_sign() == int(np.prod(np.sign(ev)))
            b = rng.normal(size=n)
            x = f.solve(b)
            assert np.max(np.abs(A @ x - b)) <= 1e-10 * np.max(np.abs(b)) * np.linalg.cond(A.toarray())
            X = f.solve(np.column_stack([b, 2 * b]))
            np.testing.assert_allclose(X[:, 1], 2 * x, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(f.matvec(x), A @ x, rtol=1e-12, atol=1e-12)
