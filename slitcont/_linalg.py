"""Sparse linear algebra of the engine: one factorisation per point and what it yields.

:func:`factor` factorises a square matrix once; the result answers every
question the engine asks at that point:

- solves (``solve``), and solves with a one-row-one-column border
  (:class:`Bordered`, by block elimination with iterative refinement);
- the sign of the determinant (``det_sign``);
- for a symmetric matrix, the inertia (``negative``: the number of negative
  eigenvalues) from a symmetric factorisation ``P A P^T = L D L^T``
  (Sylvester's law of inertia), with checked fallbacks;
- null vectors and the lowest modes by shift-invert Lanczos on the same
  factorisation, each with its residual checked.

Symmetric sparse matrices beyond the band path are factorised by QDLDL (the
OSQP project's ``L D L^T``: approximate minimum degree order, diagonal pivots
only), its ordering and symbolic factorisation computed once per sparsity
pattern and every later matrix of the pattern factorised numerically only
(:class:`_LDLCache`; measured on the 2D Bratu Hessian of 1e4 unknowns: 10-14 ms
against SuperLU's 44-59 ms and the ordered banded Cholesky's 24 ms); its pivots
give the determinant's sign and the inertia at no extra cost. A zero pivot sends
the matrix to the fallbacks: banded Cholesky in a narrower-band order (below),
then SuperLU in symmetric mode (``MMD_AT_PLUS_A``, diagonal pivots), an
``L D L^T`` too. When the pivots cannot be used (SuperLU left the diagonal, or
the factor's growth makes their signs untrustworthy) the inertia comes from (in order) dense eigenvalues below
:data:`DENSE_LIMIT`, a banded eigenvalue count (LAPACK ``dsbevx``) for a matrix
whose reverse Cuthill-McKee bandwidth is at most :data:`BAND_LIMIT`, or a
shifted factorisation plus shift-invert ``eigsh`` for the eigenvalues between
the shift and zero; if none applies the inertia is *unknown* (``None``), never
guessed. No dense ``n x n`` matrix is formed above :data:`DENSE_LIMIT`.

*Orderings.* Without QDLDL (or after its zero pivot) a symmetric sparse matrix whose own
bandwidth exceeds :data:`BAND_LIMIT` is first tried by banded Cholesky (``dpbtrf``) in its reverse Cuthill-McKee order, or
in its own order when that band is narrower (the ordering and the scatter positions
computed once per sparsity pattern), while
``n bw^2 <= ORDERED_BAND_FLOPS``. It succeeds exactly when the matrix is positive
definite (inertia 0, determinant positive); then it is 2.5-10x faster than
SuperLU's symmetric-mode LU (measured: the 2D beam of 3566 unknowns numbered by rows,
bandwidth 123, 11 ms against 38 ms, in RCM order 189 and 15-19 ms; 2D Laplacians of
400 to 40000 unknowns, 0.2-250 ms against 2-370 ms; equal at 90000). An indefinite
matrix (an unstable state) fails it and goes to SuperLU (``band_failed``); a caller
that factorises a sequence of matrices (the engine's Hessians along a branch,
``ModeSystem.factor_hessian``) then skips the attempt for its next
:data:`ORDERED_BAND_SKIP` factorisations (``ordered_band=False``), twice as many after
each failure in a row. The only state kept here is per sparsity pattern (the QDLDL analyses
and the band orders): a factorisation's answers depend only on its matrix and arguments (a
:class:`Factorization` whose QDLDL solver was since given another matrix of its pattern
refactorises its own before solving).

Bordered systems ``[[A, b], [c^T, d]] [x; y] = [f; g]`` are solved by block
elimination (Keller's bordering) with the factorisation of ``A``::

    w = A^{-1} b,  delta = d - c^T w,  y = (g - c^T A^{-1} f) / delta,  x = A^{-1} f - w y,

followed by iterative refinement on the bordered residual (Govaerts' deferred
correction), which keeps the solve accurate when ``A`` is nearly singular (at
a fold); ``det [[A, b], [c^T, d]] = det(A) delta``. If refinement does not
reach the requested accuracy the bordered matrix is factorised directly.

References
----------
Keller, H. B. (1977), Numerical solution of bifurcation and nonlinear eigenvalue
problems. Govaerts, W. (1991), Stable solvers and block elimination for bordered
systems, SIAM J. Matrix Anal. Appl. 12, 469-483. Govaerts, W. (2000), Numerical
Methods for Bifurcations of Dynamical Equilibria, SIAM, ch. 3.
"""

from __future__ import annotations

import copy
import threading
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.linalg.blas as blas
import scipy.linalg.lapack as lapack
import scipy.sparse as sps
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla

try:  # the symmetric sparse factorisation with a reusable symbolic analysis (a dependency)
    import qdldl
except ImportError:  # pragma: no cover - without it SuperLU factorises symmetric matrices
    qdldl = None

__all__ = ["factor", "det_sign", "inertia", "null_vector", "lowest_modes", "Factorization", "Bordered", "BandLayout",
           "FactorizationError", "DENSE_LIMIT", "BAND_LIMIT", "LDL_GROWTH_LIMIT"]

#: Below this size dense LAPACK is used (and is faster than SuperLU); above it no dense n x n matrix.
DENSE_LIMIT = 64
#: Largest reverse Cuthill-McKee bandwidth for which the banded eigenvalue count is used.
BAND_LIMIT = 64
#: An L D L^T factor with entries of L larger than this is not trusted for the inertia.
LDL_GROWTH_LIMIT = 1e8
#: A symmetric sparse matrix is tried by banded Cholesky in its narrower-band order while
#: ``n bw^2`` (the band factorisation's flops) is at most this (module docstring, *Orderings*).
ORDERED_BAND_FLOPS = 2e9
#: After a failed Cholesky (an indefinite matrix) a sequence's next this many factorisations skip it.
ORDERED_BAND_SKIP = 4
#: ... twice as many after each failure in a row, at most this many.
ORDERED_BAND_SKIP_MAX = 64


def _with_data(template: sps.csc_matrix, data: np.ndarray) -> sps.csc_matrix:
    """A CSC matrix with ``template``'s (validated) pattern and new values, without re-validation.

    With a sorted pattern (the engine's are) the index arrays are the template's own, shared (a
    shallow copy, 14 us against 350 us for a copy of 1e5 nonzeros): nothing sorts them in place,
    and a factorisation recognises its pattern by identity (:func:`_pattern_band`,
    :class:`_LDLCache`). An unsorted one is copied, so that an in-place sort cannot reorder the
    template's."""
    if template.has_sorted_indices:
        out = copy.copy(template)
    else:
        out = template.copy()
    out.data = np.asarray(data, dtype=float)
    return out


def _pattern_band(A: sps.csc_matrix) -> tuple[np.ndarray, int]:
    """``(column of each nonzero, half-bandwidth)`` of ``A``'s pattern, kept per pattern by the
    identity of its index arrays (the engine's matrices share their template's)."""
    cache = _PATTERNS.__dict__.setdefault("cache", {})
    key = (id(A.indptr), id(A.indices))
    hit = cache.get(key)
    if hit is not None and hit[0] is A.indptr and hit[1] is A.indices:
        return hit[2], hit[3]
    n = A.shape[0]
    cols = np.repeat(np.arange(n), np.diff(A.indptr))
    bw = int(np.max(np.abs(A.indices - cols), initial=0))
    if len(cache) >= 16:
        cache.pop(next(iter(cache)))
    cache[key] = (A.indptr, A.indices, cols, bw)    # the arrays held: their ids stay theirs
    return cols, bw


_PATTERNS = threading.local()


class FactorizationError(RuntimeError):
    """A matrix could not be factorised (exactly singular, or non-finite entries)."""


# ----------------------------------------------------------------------------- factorisations
class Factorization:
    """A factorised square matrix (see the module docstring); build with :func:`factor`.

    Attributes
    ----------
    n
        Size.
    symmetric
        Whether the matrix was factorised as symmetric.
    matrix
        The matrix factorised (CSC, or dense below :data:`DENSE_LIMIT`).
    """

    def __init__(self, A, symmetric: bool, ordered_band: bool = True):
        self.symmetric = bool(symmetric)
        self.band_failed = False   # the ordered banded Cholesky was tried and the matrix is not definite
        self.n = A.shape[0]
        self._inertia: int | None | bool = False   # False: not yet computed
        self.inertia_method = ""
        self.inertia_note = ""
        if self.n == 0:
            self.matrix = A
            self.norm_max = 0.0
            self._kind = "empty"
            return
        if sps.issparse(A) and self.n > DENSE_LIMIT:
            if type(A) is not sps.csc_matrix:
                A = sps.csc_matrix(A)
            if not np.all(np.isfinite(A.data)):
                raise FactorizationError("the matrix has non-finite entries")
            self.matrix = A
            self.norm_max = float(np.max(np.abs(A.data), initial=0.0))
            cols, bw = _pattern_band(A)
            if bw <= BAND_LIMIT and 4 * bw <= self.n:
                self._band_factor(A, cols, bw)
                return
            if self.symmetric and self._qdldl(A):
                return
            if self.symmetric and ordered_band and self._ordered_band_cholesky(A, cols):
                return
            self._kind = "sparse"
            self._ldl = False
            try:
                if self.symmetric:
                    lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                   options={"SymmetricMode": True})
                    self._ldl = bool(np.array_equal(lu.perm_r, lu.perm_c))
                else:
                    lu = spla.splu(A)
            except RuntimeError as err:  # SuperLU: "Factor is exactly singular"
                raise FactorizationError(f"sparse LU failed: {err}") from None
            self._lu = lu
        else:
            Ad = A.toarray() if sps.issparse(A) else np.asarray(A, dtype=float)
            if not np.all(np.isfinite(Ad)):
                raise FactorizationError("the matrix has non-finite entries")
            self.matrix = Ad
            self.norm_max = float(np.max(np.abs(Ad), initial=0.0))
            self._kind = "dense"
            # LAPACK directly (dgetrf/dgetrs): the scipy.linalg wrappers cost more than a small solve
            self._dlu, self._piv, info = lapack.dgetrf(Ad)
            if info > 0 or not np.all(np.diag(self._dlu)):
                raise FactorizationError("the matrix is exactly singular")

    @classmethod
    def banded(cls, data: np.ndarray, layout: "BandLayout", symmetric: bool) -> "Factorization":
        """Factorise the matrix with nonzeros ``data`` on a precomputed banded pattern (no scipy
        matrix is built unless a fallback needs one)."""
        self = object.__new__(cls)
        self.symmetric = bool(symmetric)
        self.n = layout.n
        self._inertia = False
        self.inertia_method = ""
        self.inertia_note = ""
        if not np.all(np.isfinite(data)):
            raise FactorizationError("the matrix has non-finite entries")
        self._data, self._layout = data, layout
        self.norm_max = float(np.max(np.abs(data), initial=0.0))
        ab = np.zeros((3 * layout.bw + 1, layout.n))
        ab.flat[layout.pos] = data
        self._band(ab, layout.cols, layout.bw)
        return self

    @property
    def matrix(self):
        m = self.__dict__.get("_matrix")
        if m is None and self._kind == "band":
            lay = self._layout
            m = self.__dict__["_matrix"] = sps.csc_matrix((self._data, lay.indices, lay.indptr),
                                                          shape=(lay.n, lay.n))
        return m

    @matrix.setter
    def matrix(self, value):
        self.__dict__["_matrix"] = value

    def _band_factor(self, A: sps.csc_matrix, cols: np.ndarray, bw: int) -> None:
        ab = np.zeros((3 * bw + 1, self.n))
        ab[2 * bw + A.indices - cols, cols] = A.data
        self._band(ab, cols, bw)

    def _qdldl(self, A: sps.csc_matrix) -> bool:
        """``P A P^T = L D L^T`` by QDLDL (approximate minimum degree order, diagonal pivots), the
        symbolic analysis kept per sparsity pattern (:class:`_LDLCache`); False when QDLDL is not
        installed or meets a zero pivot (then SuperLU). The pivots give the determinant's sign and,
        while ``max |L| <= LDL_GROWTH_LIMIT``, the inertia."""
        entry = _LDLCache.same(A)
        if entry is None:
            if not A.has_sorted_indices:  # one key per pattern
                A = A.sorted_indices()
            entry = _LDLCache.entry(A)
        if entry is None:
            return False
        try:
            entry.load(A, self)
            L, d, _ = entry.solver.factors()
        except RuntimeError:   # QDLDL: a zero pivot ("not quasi-definite")
            entry.owner = None
            return False
        if not np.all(np.isfinite(d)) or not np.all(d != 0):
            entry.owner = None
            return False
        self._kind = "ldl"
        self._entry, self._A = entry, A
        self._d_negative = int(np.count_nonzero(d < 0))
        self._d_sign = -1 if self._d_negative % 2 else 1
        self._growth = float(np.max(np.abs(L.data), initial=1.0))
        return True

    def _ordered_band_cholesky(self, A: sps.csc_matrix, cols: np.ndarray) -> bool:
        """Banded Cholesky in the pattern's narrower-band order (module docstring, *Orderings*);
        False when the pattern does not pay or the matrix is not positive definite."""
        if not A.has_sorted_indices:  # one key per pattern (SuperLU sorts a matrix's indices in place)
            A = A.sorted_indices()
        plan = _BandPlan.of(A, cols)
        if plan is None:
            return False
        ab = np.zeros((plan.bw + 1, self.n))
        ab.flat[plan.pos] = A.data[plan.lower]
        chol, info = lapack.dpbtrf(ab, lower=1, overwrite_ab=1)
        if info != 0:
            self.band_failed = True
            return False
        self._kind = "ordered band"
        self._chol, self._perm, self._bw = chol, plan.perm, plan.bw
        self._inertia = 0
        self.inertia_method = f"banded Cholesky, bandwidth {plan.bw} (positive definite)"
        return True

    def _band(self, ab: np.ndarray, cols: np.ndarray, bw: int) -> None:
        """Factorise a band matrix with half-bandwidth ``bw`` (LAPACK general band storage ``ab``):
        a symmetric one first by banded Cholesky (``dpbtrf``), which succeeds exactly when it is
        positive definite (then the inertia is 0 and the determinant positive, and the solves cost
        half the LU's: measured 1.5-2x faster at bw = 1-12), else by banded LU (``dgbtrf``); O(n bw^2)."""
        self._kind = "band"
        self._bw, self._ab, self._cols = bw, ab, cols
        self._chol = None
        if self.symmetric:
            chol, info = lapack.dpbtrf(ab[2 * bw:], lower=1)   # the lower band, symmetric band storage
            if info == 0:
                self._chol = chol
                self._inertia = 0
                self.inertia_method = "banded Cholesky (positive definite)"
                return
        lub, piv, info = lapack.dgbtrf(ab, bw, bw)
        if info > 0:
            raise FactorizationError(f"the matrix is exactly singular (banded LU, zero pivot {info})")
        if info < 0:  # pragma: no cover - argument error
            raise FactorizationError(f"banded LU failed (info {info})")
        self._lub, self._bpiv = lub, piv

    # ---------------------------------------------------------------- solves
    def solve(self, b: np.ndarray, trans: str = "N") -> np.ndarray:
        """``A^{-1} b`` (``trans="T"``: ``A^{-T} b``); ``b`` a vector or an ``(n, k)`` array."""
        if self._kind == "empty":
            return np.zeros_like(b, dtype=float)
        if self._kind == "dense":
            x, _ = lapack.dgetrs(self._dlu, self._piv, np.asarray(b, dtype=float), trans={"N": 0, "T": 1}[trans])
            return x
        if self._kind == "band" and self._chol is not None:
            x, info = lapack.dpbtrs(self._chol, np.asarray(b, dtype=float), lower=1)
            return x
        if self._kind == "ordered band":
            b = np.asarray(b, dtype=float)
            y, info = lapack.dpbtrs(self._chol, b[self._perm], lower=1)
            x = np.empty_like(y)
            x[self._perm] = y
            return x
        if self._kind == "band":
            x, info = lapack.dgbtrs(self._lub, self._bw, self._bw, np.asarray(b, dtype=float), self._bpiv,
                                    trans={"N": 0, "T": 1}[trans])
            return x
        if self._kind == "ldl":   # symmetric: A^-T = A^-1
            entry = self._entry
            if entry.owner is not self:
                entry.load(self._A, self)
            b = np.asarray(b, dtype=float)
            if b.ndim == 1:
                return entry.solver.solve(b)
            return np.column_stack([entry.solver.solve(np.ascontiguousarray(b[:, j])) for j in range(b.shape[1])])
        return self._lu.solve(np.asarray(b, dtype=float), trans=trans)

    def matvec(self, v: np.ndarray) -> np.ndarray:
        if self._kind == "band":
            b = self._bw
            return blas.dgbmv(self.n, self.n, b, b, 1.0, self._ab[b:], np.asarray(v, dtype=float))
        return self.matrix @ v

    # ---------------------------------------------------------------- determinant and inertia
    def det_sign(self) -> int:
        """Sign of the determinant (+1 or -1; the matrix is non-singular)."""
        if self._kind == "empty":
            return 1
        if self._kind == "dense":
            d = np.diag(self._dlu)
            swaps = int(np.count_nonzero(self._piv != np.arange(len(self._piv))))
            s = int(np.prod(np.sign(d)))
            return -s if swaps % 2 else s
        if (self._kind == "band" and self._chol is not None) or self._kind == "ordered band":
            return 1
        if self._kind == "ldl":   # det A = det(P)^2 det(L)^2 prod d
            return self._d_sign
        if self._kind == "band":
            d = self._lub[2 * self._bw]
            swaps = int(np.count_nonzero(self._bpiv != np.arange(len(self._bpiv))))
            s = int(np.prod(np.sign(d)))
            return -s if swaps % 2 else s
        d = self._lu.U.diagonal()
        s = int(np.prod(np.sign(d)))
        return s * _parity(self._lu.perm_r) * _parity(self._lu.perm_c)

    @property
    def negative(self) -> int | None:
        """Number of negative eigenvalues (symmetric matrices), or None when it cannot be certified.

        ``inertia_method`` says how it was obtained; ``inertia_note`` why it is unknown.
        """
        if self._inertia is False:
            self._inertia = self._compute_inertia()
        return self._inertia

    def _compute_inertia(self) -> int | None:
        if not self.symmetric:
            self.inertia_note = "the matrix is not symmetric"
            return None
        if self._kind == "empty":
            self.inertia_method = "empty"
            return 0
        if self._kind == "dense":
            self.inertia_method = "dense eigenvalues"
            return int(np.count_nonzero(np.linalg.eigvalsh(self.matrix) < 0))
        if self._kind == "band":
            # not positive definite (the Cholesky of _band failed). A banded LU that interchanged no
            # rows is A = L U with |L| <= 1; A symmetric makes U = D L^T, so A = L D L^T and, by
            # Sylvester's law, A has as many negative eigenvalues as U's diagonal negative entries
            if np.array_equal(self._bpiv, np.arange(len(self._bpiv))):
                self.inertia_method = "banded LU without interchanges (L D L^T, |L| <= 1)"
                return int(np.count_nonzero(self._lub[2 * self._bw] < 0))
            # else the L D L^T pivots of a symmetric-mode sparse LU
            A = self.matrix
            try:
                lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                               options={"SymmetricMode": True})
            except RuntimeError:
                return _inertia_fallback(A, self, "an exactly singular pivot", self)
            d = lu.U.diagonal()
            growth = float(np.max(np.abs(lu.L.data))) if lu.L.nnz else 1.0
            if np.array_equal(lu.perm_r, lu.perm_c) and np.all(d != 0) and growth <= LDL_GROWTH_LIMIT:
                self.inertia_method = "LDL^T pivots"
                return int(np.count_nonzero(d < 0))
            return _inertia_fallback(A, self, "the symmetric factorisation pivoted", self)
        if self._kind == "ldl":
            if self._growth <= LDL_GROWTH_LIMIT:
                self.inertia_method = "L D L^T pivots (QDLDL)"
                return self._d_negative
            return _inertia_fallback(self.matrix, self, f"factor growth {self._growth:.1e}", self)
        lu = self._lu
        if self._ldl:
            d = lu.U.diagonal()
            growth = float(np.max(np.abs(lu.L.data))) if lu.L.nnz else 1.0
            if np.all(d != 0) and growth <= LDL_GROWTH_LIMIT:
                self.inertia_method = "LDL^T pivots"
                return int(np.count_nonzero(d < 0))
            why = "a zero pivot" if not np.all(d != 0) else f"factor growth {growth:.1e}"
        else:
            why = "SuperLU left the diagonal (a zero pivot)"
        return _inertia_fallback(self.matrix, self, why, self)


def _inertia_fallback(A: sps.csc_matrix, fact: "Factorization | None", why: str, record) -> int | None:
    """Inertia of a symmetric sparse matrix when the L D L^T pivots cannot be used."""
    n = A.shape[0]
    perm = csgraph.reverse_cuthill_mckee(A.tocsr(), symmetric_mode=True)
    B = A[perm][:, perm].tocoo()
    bw = int(np.max(np.abs(B.row - B.col))) if B.nnz else 0
    if bw <= BAND_LIMIT:
        ab = np.zeros((bw + 1, n))
        low = B.row >= B.col
        ab[B.row[low] - B.col[low], B.col[low]] = B.data[low]
        w = sla.eig_banded(ab, lower=True, eigvals_only=True, select="v", select_range=(-np.inf, 0.0),
                           check_finite=False)
        record.inertia_method = f"banded eigenvalue count (bandwidth {bw}; {why})"
        return int(np.count_nonzero(w < 0))
    # shift: H + sigma I has no eigenvalue in (-sigma, 0] of H below zero; count those by eigsh
    scale = float(abs(A).max()) or 1.0
    sigma = 1e-8 * scale
    try:
        shifted = spla.splu((A + sigma * sps.eye(n, format="csc")).tocsc(), permc_spec="MMD_AT_PLUS_A",
                            diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError:
        shifted = None
    if shifted is not None and np.array_equal(shifted.perm_r, shifted.perm_c):
        d = shifted.U.diagonal()
        growth = float(np.max(np.abs(shifted.L.data))) if shifted.L.nnz else 1.0
        if np.all(d != 0) and growth <= LDL_GROWTH_LIMIT:
            below = int(np.count_nonzero(d < 0))   # eigenvalues of A below -sigma
            try:
                vals = _eigsh_near_zero(A, fact, k=min(8, n - 1))
            except (RuntimeError, spla.ArpackError, spla.ArpackNoConvergence, FactorizationError):
                vals = None
            if vals is not None and (np.max(np.abs(vals)) > sigma or len(vals) == n - 1):
                near = int(np.count_nonzero((vals < 0) & (vals >= -sigma)))
                record.inertia_method = f"shifted L D L^T + eigsh ({why})"
                return below + near
    record.inertia_note = (f"inertia unknown: {why}; bandwidth {bw} > {BAND_LIMIT} and the shifted "
                           "factorisation failed")
    return None


def _eigsh_near_zero(A, fact: "Factorization | None", k: int) -> np.ndarray:
    """The ``k`` eigenvalues of the symmetric ``A`` closest to zero (shift-invert Lanczos)."""
    n = A.shape[0]
    if fact is None:
        fact = factor(A, symmetric=True)
    op = spla.LinearOperator((n, n), matvec=fact.solve, dtype=float)
    vals = spla.eigsh(A, k=k, sigma=0.0, which="LM", OPinv=op, return_eigenvectors=False,
                      v0=np.random.default_rng(12345).standard_normal(n), tol=1e-12, maxiter=2000)
    return np.sort(vals)


class _LDLEntry:
    """QDLDL's solver for one sparsity pattern and the factorisation currently loaded in it."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray):
        n = len(indptr) - 1
        self.indptr, self.indices = indptr.copy(), indices.copy()
        cols = np.repeat(np.arange(n), np.diff(indptr))
        self.upper = np.flatnonzero(indices <= cols)           # the upper triangle's entries of A.data
        self.tri_indices = indices[self.upper]
        self.tri_indptr = np.concatenate([[0], np.cumsum(np.bincount(cols[self.upper], minlength=n))])
        self.solver = None
        self.owner: "Factorization | None" = None
        self.source: tuple = ()     # the index arrays of the matrix it was made for (identity)
        self._tri: sps.csc_matrix | None = None

    def triangle(self, A: sps.csc_matrix) -> sps.csc_matrix:
        if self._tri is None:
            self._tri = sps.csc_matrix((A.data[self.upper], self.tri_indices, self.tri_indptr), shape=A.shape)
            return self._tri
        return _with_data(self._tri, A.data[self.upper])      # the validated triangle pattern, shared

    def load(self, A: sps.csc_matrix, owner: "Factorization") -> None:
        """Factorise ``A`` (this pattern) numerically, for ``owner``."""
        self.owner = None
        if self.solver is None:
            self.solver = qdldl.Solver(self.triangle(A), upper=True)
        else:
            self.solver.update(self.triangle(A), upper=True)
        self.owner = owner


class _LDLCache:
    """One QDLDL solver per sparsity pattern: its ordering and symbolic factorisation are computed
    once, every later matrix of the pattern is only factorised numerically (half the time of a new
    solver, a quarter of SuperLU's on a 2D Laplacian of 1e4 unknowns). A :class:`Factorization` that
    solves after another matrix of its pattern was factorised refactorises its own first. The
    solvers are per thread (a sweep's threads never share one)."""

    _local = threading.local()
    _CACHE_SIZE = 8

    @classmethod
    def same(cls, A: sps.csc_matrix) -> "_LDLEntry | None":
        """The entry last made or found for a matrix with these very index arrays (no hashing)."""
        if qdldl is None:
            return None
        e = cls._local.__dict__.get("last")
        if e is not None and e.source and e.source[0] is A.indptr and e.source[1] is A.indices:
            return e
        return None

    @classmethod
    def entry(cls, A: sps.csc_matrix) -> "_LDLEntry | None":
        if qdldl is None:
            return None
        cache = cls._local.__dict__.setdefault("cache", {})
        key = (A.shape[0], A.nnz, hash(A.indptr.tobytes()), hash(A.indices.tobytes()))
        e = cache.get(key)
        if e is not None and np.array_equal(e.indptr, A.indptr) and np.array_equal(e.indices, A.indices):
            e.source = (A.indptr, A.indices)
            cls._local.last = e
            return e
        e = _LDLEntry(A.indptr, A.indices)
        e.source = (A.indptr, A.indices)
        cls._local.last = e
        if len(cache) >= cls._CACHE_SIZE:
            cache.pop(next(iter(cache)))
        cache[key] = e
        return e


class _BandPlan:
    """The narrower-band order of one sparsity pattern (reverse Cuthill-McKee or its own) and where
    its lower triangle goes in LAPACK's symmetric band storage; cached per pattern."""

    _cache: "dict[tuple, _BandPlan | None]" = {}
    _CACHE_SIZE = 16

    def __init__(self, perm: np.ndarray, bw: int, lower: np.ndarray, pos: np.ndarray):
        self.perm, self.bw, self.lower, self.pos = perm, bw, lower, pos

    @classmethod
    def of(cls, A: sps.csc_matrix, cols: np.ndarray) -> "_BandPlan | None":
        n = A.shape[0]
        key = (n, A.nnz, hash(A.indptr.tobytes()), hash(A.indices.tobytes()))
        if key in cls._cache:
            return cls._cache[key]
        perm = csgraph.reverse_cuthill_mckee(A, symmetric_mode=True).astype(np.int64)
        inv = np.empty(n, dtype=np.int64)
        inv[perm] = np.arange(n)
        i, j = inv[A.indices], inv[cols]
        bw = int(np.max(np.abs(i - j), initial=0))
        own = int(np.max(np.abs(A.indices - cols), initial=0))
        if own <= bw:  # the matrix's own order is the narrower band (a model that numbers its mesh by rows)
            perm = np.arange(n, dtype=np.int64)
            i, j, bw = A.indices.astype(np.int64), cols, own
        plan = None
        if float(n) * bw * bw <= ORDERED_BAND_FLOPS and 4 * bw <= n:
            lower = np.flatnonzero(i >= j)
            plan = cls(perm, bw, lower, (i[lower] - j[lower]) * n + j[lower])
        if len(cls._cache) >= cls._CACHE_SIZE:
            cls._cache.pop(next(iter(cls._cache)))
        cls._cache[key] = plan
        return plan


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


@dataclass(frozen=True)
class BandLayout:
    """Where the nonzeros of a fixed CSC pattern go in LAPACK's general band storage (``dgbtrf``
    with ``kl = ku = bw``: ``3 bw + 1`` rows), computed once per pattern."""

    n: int
    bw: int
    indices: np.ndarray
    indptr: np.ndarray
    cols: np.ndarray
    pos: np.ndarray

    @classmethod
    def of(cls, indices, indptr, n: int) -> "BandLayout | None":
        """The layout of a pattern, or None when it is not banded enough (or too small) to pay."""
        indices = np.asarray(indices, dtype=np.int64)
        indptr = np.asarray(indptr, dtype=np.int64)
        if n <= DENSE_LIMIT:
            return None
        cols = np.repeat(np.arange(n), np.diff(indptr))
        bw = int(np.max(np.abs(indices - cols), initial=0))
        if bw > BAND_LIMIT or 4 * bw > n:
            return None
        rows_ab = 2 * bw + indices - cols
        return cls(n, bw, indices, indptr, cols, rows_ab * n + cols)


def factor(A, symmetric: bool = False, ordered_band: bool = True) -> Factorization:
    """Factorise a square sparse (CSC) or dense matrix once.

    ``symmetric=True`` uses the symmetric factorisation that also yields the inertia;
    ``ordered_band=False`` skips the banded Cholesky of a wide-band symmetric matrix
    (module docstring, *Orderings*).
    Raises :class:`FactorizationError` on exact singularity or non-finite entries.
    """
    return Factorization(A, symmetric, ordered_band)


def det_sign(lu) -> int:
    return lu.det_sign()


def inertia(H) -> int | None:
    """Number of negative eigenvalues of the symmetric matrix ``H`` (None: cannot be certified)."""
    n = H.shape[0]
    if n == 0:
        return 0
    if not sps.issparse(H) or n <= DENSE_LIMIT:
        Hd = H.toarray() if sps.issparse(H) else np.asarray(H)
        return int(np.count_nonzero(np.linalg.eigvalsh(Hd) < 0))
    try:
        return factor(H, symmetric=True).negative
    except FactorizationError:
        # exactly singular: count the eigenvalues below zero of a slightly shifted copy
        rec = _Record()
        return _inertia_fallback(sps.csc_matrix(H), None, "exactly singular", rec)


class _Record:
    inertia_method = ""
    inertia_note = ""


# ----------------------------------------------------------------------------- bordered systems
@dataclass
class Bordered:
    """The bordered matrix ``M = [[A, b], [c^T, d]]`` solved with the factorisation of ``A``.

    Attributes
    ----------
    w
        ``A^{-1} b``.
    delta
        The Schur complement ``d - c^T w``; ``det M = det(A) delta``.
    """

    fact: Factorization
    b: np.ndarray
    c: np.ndarray
    d: float
    w: np.ndarray
    delta: float
    refine_tol: float = 1e-12

    @classmethod
    def build(cls, fact: Factorization, b, c, d: float, refine_tol: float = 1e-12) -> "Bordered":
        b = np.asarray(b, dtype=float)
        c = np.asarray(c, dtype=float)
        w = fact.solve(b)
        delta = float(d - c @ w)
        if not (np.all(np.isfinite(w)) and np.isfinite(delta)):
            raise FactorizationError("the bordered system's block elimination overflowed")
        return cls(fact, b, c, float(d), w, delta, refine_tol)

    def det_sign(self) -> int:
        if self.delta == 0:
            raise FactorizationError("the bordered matrix is singular (zero Schur complement)")
        return self.fact.det_sign() * (1 if self.delta > 0 else -1)

    def _eliminate(self, f, g):
        x0 = self.fact.solve(f)
        y = (g - self.c @ x0) / self.delta
        return x0 - self.w * y, y

    def residual(self, x, y, f, g):
        return f - (self.fact.matvec(x) + self.b * y), g - (self.c @ x + self.d * y)

    def solve(self, f, g: float) -> tuple[np.ndarray, float]:
        """``(x, y)`` with ``A x + b y = f``, ``c^T x + d y = g``: block elimination + refinement."""
        if self.delta == 0:
            raise FactorizationError("the bordered matrix is singular (zero Schur complement)")
        f = np.asarray(f, dtype=float)
        x, y = self._eliminate(f, g)
        scale = max(float(np.max(np.abs(f), initial=0.0)), abs(g), 1e-300)
        for _ in range(3):
            rf, rg = self.residual(x, y, f, g)
            size = max(float(np.max(np.abs(rf), initial=0.0)), abs(rg))
            ref = scale + self._norm_m() * max(float(np.max(np.abs(x), initial=0.0)), abs(y))
            if size <= self.refine_tol * ref:
                return x, float(y)
            dx, dy = self._eliminate(rf, rg)
            x, y = x + dx, y + dy
        rf, rg = self.residual(x, y, f, g)
        size = max(float(np.max(np.abs(rf), initial=0.0)), abs(rg))
        ref = scale + self._norm_m() * max(float(np.max(np.abs(x), initial=0.0)), abs(y))
        if size <= 1e3 * self.refine_tol * ref:
            return x, float(y)
        return self._direct(f, g)

    def _norm_m(self) -> float:
        cached = self.__dict__.get("_nm")
        if cached is not None:
            return cached
        self._nm = max(self.fact.norm_max, float(np.max(np.abs(self.b), initial=0.0)),
                       float(np.max(np.abs(self.c), initial=0.0)), abs(self.d))
        return self._nm

    def _direct(self, f, g):
        A = self.fact.matrix
        n = self.fact.n
        M = sps.bmat([[sps.csc_matrix(A), sps.csc_matrix(self.b.reshape(n, 1))],
                      [sps.csc_matrix(self.c.reshape(1, n)), sps.csc_matrix([[self.d]])]], format="csc")
        z = factor(M).solve(np.append(f, g))
        return z[:-1], float(z[-1])


# ----------------------------------------------------------------------------- kernels and modes
def null_vector(A, transpose: bool = False, fact: Factorization | None = None,
                check: float | None = None) -> np.ndarray:
    """Unit vector spanning the numerical kernel of a nearly singular square matrix.

    Dense SVD below :data:`DENSE_LIMIT`; above it inverse iteration with the
    factorisation (``fact`` if given), iterated until the Rayleigh residual
    stops decreasing. With ``check``, raises :class:`FactorizationError` unless
    ``|A v| <= check``. With ``transpose`` the kernel of ``A^T``.
    """
    M = A.T if transpose else A
    n = M.shape[0]
    if n == 0:
        return np.zeros(0)
    if not sps.issparse(M) or n <= DENSE_LIMIT:
        Md = M.toarray() if sps.issparse(M) else np.asarray(M)
        _, _, vt = np.linalg.svd(Md)
        v = vt[-1]
    else:
        M = sps.csc_matrix(M)
        if fact is None or transpose:
            scale = float(abs(M).max()) or 1.0
            try:
                fact = factor(M)
            except FactorizationError:
                fact = factor((M + 1e-12 * scale * sps.eye(n, format="csc")).tocsc())
        v = np.random.default_rng(12345).standard_normal(n)
        v /= np.linalg.norm(v)
        last = np.inf
        for _ in range(30):
            v = fact.solve(v)
            nv = np.linalg.norm(v)
            if not np.isfinite(nv) or nv == 0:
                raise FactorizationError("inverse iteration for a null vector overflowed")
            v /= nv
            r = float(np.linalg.norm(M @ v))
            if r >= 0.5 * last:
                break
            last = r
    v = v / np.linalg.norm(v)
    if check is not None:
        r = float(np.linalg.norm(M @ v))
        if not r <= check:
            raise FactorizationError(f"no null vector: |A v| = {r:.3e} > {check:.3e}")
    k = int(np.argmax(np.abs(v)))
    return v if v[k] > 0 else -v


def lowest_modes(H, k: int = 1, fact: Factorization | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` eigenpairs of the symmetric ``H`` with the smallest eigenvalues (algebraically).

    Dense below :data:`DENSE_LIMIT`; above it shift-invert Lanczos about zero
    when ``H`` is positive definite (``fact``, its factorisation, if given), else
    about the first shift below the spectrum's low end found from the shifted
    matrix's inertia. Returns ``(values ascending, vectors as columns)``, each
    vector with its largest component positive.
    """
    n = H.shape[0]
    k = max(1, min(k, n))
    if not sps.issparse(H) or n <= DENSE_LIMIT:
        Hd = H.toarray() if sps.issparse(H) else np.asarray(H)
        w, V = np.linalg.eigh(Hd)
        w, V = w[:k], V[:, :k]
    else:
        H = sps.csc_matrix(H)
        if k >= n - 1:
            raise FactorizationError(f"lowest_modes: k = {k} is too many for a sparse {n} x {n} matrix")
        # shift-invert about a shift just below the lowest eigenvalue, so that the wanted
        # eigenvalues are well separated in 1/(lambda - sigma): zero when H is positive definite
        # (its factorisation, from the caller or made here), else the first of -d, -10 d, ...
        # (d a small fraction of the diagonal's median, so a stiff coordinate does not set it)
        # at which the shifted matrix is positive definite
        f = fact
        if f is None:
            try:
                f = factor(H, symmetric=True)
            except FactorizationError:
                f = None
        sigma = 0.0
        if f is None or f.negative != 0:
            diag = np.abs(H.diagonal())
            d = float(np.median(diag[diag > 0])) if np.any(diag > 0) else (float(abs(H).max()) or 1.0)
            sigma = -1e-8 * d
            for _ in range(40):
                try:
                    f = factor((H - sigma * sps.eye(n, format="csc")).tocsc(), symmetric=True)
                    neg = f.negative
                except FactorizationError:
                    neg = None
                if neg == 0:
                    break
                sigma *= 10.0
            else:
                raise FactorizationError("lowest_modes: no shift below the spectrum found")
        op = spla.LinearOperator((n, n), matvec=f.solve, dtype=float)
        try:
            w, V = spla.eigsh(H, k=k, sigma=sigma, which="LM", OPinv=op,
                              v0=np.random.default_rng(12345).standard_normal(n), tol=1e-12, maxiter=5000)
        except (spla.ArpackError, spla.ArpackNoConvergence) as err:
            raise FactorizationError(f"lowest_modes: Lanczos did not converge ({err})") from None
        order = np.argsort(w)
        w, V = w[order], V[:, order]
    for j in range(V.shape[1]):
        i = int(np.argmax(np.abs(V[:, j])))
        if V[i, j] < 0:
            V[:, j] = -V[:, j]
    return w, V
