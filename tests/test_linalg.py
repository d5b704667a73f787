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
