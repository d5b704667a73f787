"""Sparse linear algebra used by the engine: LU with determinant sign, inertia, null vectors."""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla

__all__ = ["factor", "det_sign", "inertia", "null_vector", "DENSE_LIMIT"]

DENSE_LIMIT = 64  # below this size dense LAPACK is faster than SuperLU


class _DenseLU:
    """A dense LU with the interface of SuperLU's object (``solve``, ``det_sign``)."""

    def __init__(self, A: np.ndarray):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            self.lu, self.piv = sla.lu_factor(A, check_finite=False)
        if not np.all(np.diag(self.lu)):
            raise np.linalg.LinAlgError("matrix is exactly singular")

    def solve(self, b: np.ndarray, trans: str = "N") -> np.ndarray:
        return sla.lu_solve((self.lu, self.piv), b, trans={"N": 0, "T": 1}[trans], check_finite=False)

    def det_sign(self) -> int:
        d = np.diag(self.lu)
        swaps = int(np.count_nonzero(self.piv != np.arange(len(self.piv))))
        s = int(np.prod(np.sign(d)))
        return -s if swaps % 2 else s


class _SparseLU:
    def __init__(self, A: sps.csc_matrix):
        self.lu = spla.splu(A)

    def solve(self, b: np.ndarray, trans: str = "N") -> np.ndarray:
        return self.lu.solve(b, trans=trans)

    def det_sign(self) -> int:
        d = self.lu.U.diagonal()
        s = int(np.prod(np.sign(d)))
        return s * _parity(self.lu.perm_r) * _parity(self.lu.perm_c)


def _parity(perm) -> int:
    """Sign of a permutation (+1 even, -1 odd) from its number of cycles, ``(-1)^(n - cycles)``.

    Cycles are counted by pointer doubling: after ``ceil(log2 n)`` rounds every
    index holds the smallest index of its cycle.
    """
    nxt = np.asarray(perm, dtype=np.int64)
    n = len(nxt)
    if n == 0:
        return 1
    low = np.minimum(np.arange(n), nxt)
    for _ in range(max(1, int(np.ceil(np.log2(n))))):
        low = np.minimum(low, low[nxt])
        nxt = nxt[nxt]
    cycles = int(np.count_nonzero(low == np.arange(n)))
    return 1 if (n - cycles) % 2 == 0 else -1


def factor(A):
    """LU factorisation of a square sparse (CSC) or dense matrix; raises on exact singularity."""
    if sps.issparse(A):
        if A.shape[0] <= DENSE_LIMIT:
            return _DenseLU(A.toarray())
        return _SparseLU(A)
    return _DenseLU(np.asarray(A))


def det_sign(lu) -> int:
    return lu.det_sign()


def inertia(H) -> int:
    """Number of negative eigenvalues of the symmetric matrix ``H``.

    Small matrices use LAPACK's symmetric eigenvalues. Large sparse ones use an
    LDL^T obtained from SuperLU in symmetric mode without pivoting (Sylvester's
    law of inertia: the signs of D are the signs of the eigenvalues); if a pivot
    is tiny or SuperLU had to pivot off the diagonal, dense eigenvalues decide.
    """
    n = H.shape[0]
    if n == 0:
        return 0
    if not sps.issparse(H) or n <= DENSE_LIMIT:
        Hd = H.toarray() if sps.issparse(H) else np.asarray(H)
        return int(np.count_nonzero(np.linalg.eigvalsh(Hd) < 0))
    try:
        lu = spla.splu(H, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
        d = lu.U.diagonal()
        if np.array_equal(lu.perm_r, lu.perm_c) and np.min(np.abs(d)) > 1e-13 * np.max(np.abs(d)):
            return int(np.count_nonzero(d < 0))
    except RuntimeError:
        pass
    return int(np.count_nonzero(np.linalg.eigvalsh(H.toarray()) < 0))


def null_vector(A, transpose: bool = False) -> np.ndarray:
    """Unit vector spanning the (numerical) kernel of a nearly singular square matrix.

    Dense SVD for small matrices, shift-invert Lanczos/Arnoldi for large sparse ones.
    With ``transpose`` the kernel of ``A^T`` (the left null vector).
    """
    M = A.T if transpose else A
    n = M.shape[0]
    if not sps.issparse(M) or n <= 400:
        Md = M.toarray() if sps.issparse(M) else np.asarray(M)
        _, _, vt = np.linalg.svd(Md)
        v = vt[-1]
    else:
        M = sps.csc_matrix(M)
        shift = 1e-10 * abs(M).max()
        lu = spla.splu((M - shift * sps.eye(n, format="csc")).tocsc())
        rng = np.random.default_rng(12345)
        v = rng.standard_normal(n)
        for _ in range(6):
            v = lu.solve(v)
            v /= np.linalg.norm(v)
    v = v / np.linalg.norm(v)
    k = int(np.argmax(np.abs(v)))
    return v if v[k] > 0 else -v
