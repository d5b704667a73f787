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


def test_banded_lu_without_interchanges_gives_the_inertia_from_its_diagonal():
    """An indefinite band matrix whose banded LU interchanges no rows is ``L D L^T`` with
    ``|L| <= 1``: its inertia is read off U's diagonal, no second factorisation (Sylvester's law).
    Checked against the eigenvalues, beside a matrix whose LU does interchange rows (the sparse
    L D L^T then counts)."""
    rng = np.random.default_rng(11)
    for n, bw in ((120, 1), (200, 4)):
        signs = np.where(rng.random(n) < 0.3, -1.0, 1.0)
        diag = signs * (4.0 * bw + rng.random(n))          # dominant: partial pivoting keeps the diagonal
        offs = [rng.uniform(-1, 1, n - k) for k in range(1, bw + 1)]
        A = sps.diags(offs[::-1] + [diag] + offs, list(range(-bw, 0)) + [0] + list(range(1, bw + 1)),
                      format="csc")
        ev = np.linalg.eigvalsh(A.toarray())
        f = factor(A, symmetric=True)
        assert f._kind == "band" and f._chol is None
        assert np.array_equal(f._bpiv, np.arange(n))
        assert f.negative == int(np.sum(ev < 0)) == int(np.sum(signs < 0))
        assert f.inertia_method.startswith("banded LU without interchanges")
        B = _banded_symmetric(n, bw, rng, 0.0)                # not dominant: the LU pivots
        g = factor(B, symmetric=True)
        assert g._kind == "band" and not np.array_equal(g._bpiv, np.arange(n))
        assert g.negative == int(np.sum(np.linalg.eigvalsh(B.toarray()) < 0))
        assert not g.inertia_method.startswith("banded LU without interchanges")


def _scrambled_laplacian(m: int, shift: float, seed: int = 0):
    """A 2D Laplacian (m x m grid) plus ``shift``, its unknowns in a random order (bandwidth ~ n)."""
    T = sps.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(m, m))
    eye = sps.eye(m)
    A = (sps.kron(T, eye) + sps.kron(eye, T) + shift * sps.eye(m * m)).tocsc()
    p = np.random.default_rng(seed).permutation(m * m)
    return A[p][:, p].tocsc()


def test_rcm_banded_cholesky_when_positive_definite(monkeypatch):
    """Without QDLDL (the fallback): a wide-band symmetric matrix goes to banded Cholesky in its RCM
    order when it is positive definite: solves (vectors and blocks) to round-off, inertia 0,
    determinant +1, the lowest modes and a null vector through the same factorisation."""
    import slitcont._linalg as la

    monkeypatch.setattr(la, "qdldl", None)
    from slitcont._linalg import lowest_modes

    A = _scrambled_laplacian(30, 0.1)
    cols = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    assert np.max(np.abs(A.indices - cols)) > 400   # far beyond the natural band path
    f = factor(A, symmetric=True)
    assert f._kind == "ordered band" and "banded Cholesky, bandwidth" in f.inertia_method
    b = np.random.default_rng(3).standard_normal((A.shape[0], 2))
    assert np.max(np.abs(A @ f.solve(b[:, 0]) - b[:, 0])) < 1e-12
    assert np.max(np.abs(A @ f.solve(b) - b)) < 1e-12
    assert f.negative == 0 and f.det_sign() == 1
    ev = np.linalg.eigvalsh(A.toarray())
    vals, _ = lowest_modes(A, 2, fact=f)
    assert np.allclose(np.sort(vals), ev[:2], rtol=1e-8, atol=1e-10)


def test_an_indefinite_matrix_fails_over_to_the_ldlt_and_a_sequence_skips_a_few(monkeypatch):
    """Without QDLDL (the fallback): the same matrix gives the same factorisation; the engine's
    sequence of Hessians (``ModeSystem.factor_hessian``) skips the banded attempt after a failure."""
    import slitcont._linalg as la
    from slitcont._linalg import ORDERED_BAND_SKIP
    from slitcont._modes import ModeSystem

    monkeypatch.setattr(la, "qdldl", None)

    indefinite = _scrambled_laplacian(30, -0.05, seed=5)
    definite = _scrambled_laplacian(30, 0.1, seed=5)      # the same pattern
    f = factor(indefinite, symmetric=True)
    assert f._kind == "sparse" and f.band_failed
    assert f.negative == int(np.sum(np.linalg.eigvalsh(indefinite.toarray()) < 0)) == 1
    assert [factor(definite, symmetric=True)._kind for _ in range(2)] == ["ordered band"] * 2
    assert factor(definite, symmetric=True, ordered_band=False)._kind == "sparse"

    class Sequence(ModeSystem):   # the reduced Hessian is the matrix itself
        def __init__(self):
            self.nf = definite.shape[0]

        def hessian(self, h):
            return h

    seq = Sequence()
    seq._band_layout = None
    kinds = [seq.factor_hessian(m, True)._kind for m in [indefinite] + [definite] * (ORDERED_BAND_SKIP + 2)]
    assert kinds == ["sparse"] * (ORDERED_BAND_SKIP + 1) + ["ordered band"] * 2
    # failures in a row (an unstable branch) double the wait: 4, 8, then back to 4 after a success
    seq = Sequence()
    seq._band_layout = None
    tried = [not seq.factor_hessian(indefinite, True).band_failed for _ in range(1 + 4 + 1 + 8)]
    assert [k for k, t in enumerate(tried) if not t] == [0, 5]   # the two attempts that failed
    assert [seq.factor_hessian(definite, True)._kind for _ in range(2)] == ["ordered band"] * 2
    assert seq._band_wait == ORDERED_BAND_SKIP
    # a pattern whose band would cost more than the limit is never tried
    la._BandPlan._cache.clear()
    old = la.ORDERED_BAND_FLOPS
    try:
        la.ORDERED_BAND_FLOPS = 1e3
        assert factor(definite, symmetric=True)._kind == "sparse"
    finally:
        la.ORDERED_BAND_FLOPS = old
        la._BandPlan._cache.clear()


def test_qdldl_ldlt_reuses_its_analysis_and_refactorises_for_an_older_factorisation():
    """Symmetric sparse matrices beyond the band path go to QDLDL: the inertia and determinant sign
    from its pivots (against eigenvalues), solves to round-off; two matrices of one pattern share
    its symbolic analysis, and the older one, solved after the newer was factorised, is refactorised
    first (its solve is its own matrix's)."""
    rng = np.random.default_rng(11)
    a = _scrambled_laplacian(30, -0.05, seed=5)            # indefinite (one negative eigenvalue)
    b = _scrambled_laplacian(30, 0.1, seed=5)              # the same pattern, positive definite
    fa, fb = factor(a, symmetric=True), factor(b, symmetric=True)
    assert fa._kind == fb._kind == "ldl" and fa._entry is fb._entry
    for f, A in ((fa, a), (fb, b), (fa, a)):                # fb loaded last: fa refactorises
        ev = np.linalg.eigvalsh(A.toarray())
        assert f.negative == int(np.sum(ev < 0)) and "QDLDL" in f.inertia_method
        assert f.det_sign() == int(np.prod(np.sign(ev)))
        rhs = rng.standard_normal((A.shape[0], 3))
        assert np.max(np.abs(A @ f.solve(rhs) - rhs)) < 1e-10
        assert np.max(np.abs(A @ f.solve(rhs[:, 0], trans="T") - rhs[:, 0])) < 1e-10
    assert fa.negative == 1 and fb.negative == 0


def test_qdldl_zero_pivot_falls_back_to_superlu():
    """A zero pivot in QDLDL's order (a symmetric matrix with a zero diagonal block) is not an error:
    SuperLU factorises it and the inertia is still certified (here by the fallbacks)."""
    n = 80
    rng = np.random.default_rng(4)
    B = sps.random(n, n, density=0.05, random_state=np.random.RandomState(4)) + sps.eye(n)
    A = sps.csc_matrix(sps.bmat([[None, B], [B.T, None]]))  # [[0, B], [B^T, 0]]: n positive, n negative
    A.sort_indices()
    f = factor(A, symmetric=True)
    assert f._kind != "ldl"
    ev = np.linalg.eigvalsh(A.toarray())
    assert f.negative in (None, int(np.sum(ev < 0)))
    rhs = rng.standard_normal(2 * n)
    assert np.max(np.abs(A @ f.solve(rhs) - rhs)) < 1e-8 * np.max(np.abs(f.solve(rhs)))


def test_qdldl_solvers_are_per_thread():
    """Two threads factorising and solving matrices of one pattern at once each get their own
    solver (a shared one would be refactorised under the other's solves)."""
    import threading

    a = _scrambled_laplacian(30, -0.05, seed=5)
    b = _scrambled_laplacian(30, 0.1, seed=5)
    rhs = np.random.default_rng(2).standard_normal(a.shape[0])
    errors, entries = [], []

    def work(A):
        for _ in range(20):
            f = factor(A, symmetric=True)
            entries.append(f._entry)
            errors.append(float(np.max(np.abs(A @ f.solve(rhs) - rhs))))

    threads = [threading.Thread(target=work, args=(A,)) for A in (a, b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(errors) == 40 and max(errors) < 1e-10
    assert len({id(e) for e in entries}) == 2
