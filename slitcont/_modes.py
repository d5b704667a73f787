"""A problem restricted to one mode of its unilateral coordinates.

A *mode* is the set of open unilateral coordinates. In a mode the closed ones
are held at 0 and the equilibrium equations ``F_free(q, p) = 0`` are smooth.
This module knows only "coordinates with a sign constraint", nothing of slits.
"""

from __future__ import annotations

import threading

import numpy as np
import scipy.sparse as sps

from ._linalg import _with_data  # noqa: F401  (the engine's matrices: shallow copies of a template)

__all__ = ["ModeSystem", "free_hessian", "hessian_columns", "restrict_values", "restricted_pattern"]


class ModeSystem:
    """Restriction of a problem to the free coordinates of one mode.

    The unknowns are ``x = (q_free, p)``. ``bordered`` assembles the
    pseudo-arclength matrix ``[[H_ff, F_p], [w_u t_u^T, w_p t_p]]`` directly in
    CSC form from precomputed positions (no sparse re-indexing per Newton step).
    """

    def __init__(self, problem, mode, param_weight: float):
        n = problem.n
        uni = tuple(problem.unilateral)
        mode = tuple(sorted(int(i) for i in mode))
        bad = [i for i in mode if i not in uni]
        if bad:
            raise ValueError(f"mode opens coordinates {bad} that are not unilateral ({list(uni)})")
        self.problem = problem
        self.mode = mode
        self.closed = tuple(i for i in uni if i not in mode)
        self.open = mode
        self.free = np.array([i for i in range(n) if i not in self.closed], dtype=np.int64)
        nf = len(self.free)
        self.nf = nf
        self.uni = np.array(uni, dtype=np.int64)
        self.closed_idx = np.array(self.closed, dtype=np.int64)
        self.open_idx = np.array(self.open, dtype=np.int64)
        self.uni_open = np.isin(self.uni, self.open_idx)
        # scales of the unilateral values (openings) and of their multipliers: tolerances that
        # decide admissibility are relative to them (problem.coordinate_scale / residual_scale)
        cs = np.asarray(problem.coordinate_scale, dtype=float)
        rs = np.asarray(problem.residual_scale, dtype=float)
        self.open_scale = cs[self.open_idx]
        self.closed_scale = rs[self.closed_idx]
        self.event_scale = np.where(self.uni_open, cs[self.uni], rs[self.uni]) if len(self.uni) else np.zeros(0)
        self.w_u = (1.0 - param_weight) / max(nf, 1)
        self.w_p = param_weight
        self.weights = np.concatenate([np.full(nf, self.w_u), [self.w_p]])
        self.keep, self.h_rows, self.h_colptr, fc = restricted_pattern(problem.hess_rows, problem.hess_colptr,
                                                                       n, self.free)
        self.all_kept = len(self.keep) == len(problem.hess_rows)
        fr = self.h_rows
        nnz = len(fr)
        # bordered matrix positions: column j holds its H entries then row nf
        self.b_nnz = nnz + nf + nf + 1
        colj = fc
        self.pos_h = np.arange(nnz) + colj
        self.pos_t = self.h_colptr[1:] + np.arange(nf)
        start_last = nnz + nf
        self.pos_fp = start_last + np.arange(nf)
        self.pos_tp = start_last + nf
        idx = np.empty(self.b_nnz, dtype=np.int64)
        idx[self.pos_h] = fr
        idx[self.pos_t] = nf
        idx[start_last:] = np.arange(nf + 1)
        self.b_indices = idx
        self.b_indptr = np.concatenate([self.h_colptr + np.arange(nf + 1), [self.b_nnz]]).astype(np.int64)

    # ---------------------------------------------------------------- state maps
    def embed(self, u_free: np.ndarray) -> np.ndarray:
        q = np.zeros(self.problem.n)
        q[self.free] = u_free
        return q

    def split(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        return self.embed(x[:-1]), float(x[-1])

    def pack(self, q: np.ndarray, p: float) -> np.ndarray:
        return np.concatenate([q[self.free], [p]])

    def embed_tangent(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros(self.problem.n + 1)
        out[self.free] = t[:-1]
        out[-1] = t[-1]
        return out

    def restrict_tangent(self, t_full: np.ndarray) -> np.ndarray:
        return np.concatenate([t_full[:-1][self.free], [t_full[-1]]])

    # ---------------------------------------------------------------- evaluation
    def linearize(self, x: np.ndarray):
        """``(F_free, H_ff nonzeros, F_p free, F full)`` at ``x = (q_free, p)``."""
        q, p = self.split(x)
        F, Hv, Fp = self.problem.linearization(q, p)
        if self.all_kept:
            return F, Hv, Fp, F
        return F[self.free], Hv[self.keep], Fp[self.free], F

    def factor_hessian(self, h_values: np.ndarray, symmetric: bool):
        """One factorisation of the reduced Jacobian (banded LAPACK on a banded pattern, placed by
        precomputed indices; otherwise through :func:`slitcont._linalg.factor`)."""
        from ._linalg import BandLayout, Factorization, factor

        from ._linalg import DENSE_LIMIT, ORDERED_BAND_SKIP, ORDERED_BAND_SKIP_MAX

        if self.nf <= DENSE_LIMIT:  # dense LAPACK, the matrix placed by precomputed flat positions
            flat = self.__dict__.get("_dense_flat")
            if flat is None:
                cols = np.repeat(np.arange(self.nf), np.diff(self.h_colptr))
                flat = self._dense_flat = self.h_rows * self.nf + cols
            A = np.zeros((self.nf, self.nf))
            A.flat[flat] = h_values
            return factor(A, symmetric=symmetric)
        lay = self.__dict__.get("_band_layout", False)
        if lay is False:
            lay = self._band_layout = BandLayout.of(self.h_rows, self.h_colptr, self.nf)
        if lay is not None:
            return Factorization.banded(np.asarray(h_values, dtype=float), lay, symmetric)
        # after an indefinite Hessian (the banded Cholesky failed) skip it for a few factorisations,
        # twice as many after each failure in a row (an unstable branch), back to trying each time
        # after a success
        skip, wait = self.__dict__.get("_band_skip", 0), self.__dict__.get("_band_wait", ORDERED_BAND_SKIP)
        fact = factor(self.hessian(h_values), symmetric=symmetric, ordered_band=skip == 0)
        if skip:
            self._band_skip = skip - 1
        elif fact.band_failed:
            self._band_skip, self._band_wait = wait, min(2 * wait, ORDERED_BAND_SKIP_MAX)
        elif fact._kind == "ordered band":
            self._band_wait = ORDERED_BAND_SKIP
        return fact

    def hessian(self, h_values: np.ndarray) -> sps.csc_matrix:
        """The reduced Jacobian ``F_q`` (CSC), a new matrix sharing the fixed pattern."""
        return _with_data(self._h_template, h_values)

    def bordered(self, h_values, fp, row: np.ndarray) -> sps.csc_matrix:
        """``[[H, F_p], [row^T]]`` with ``row`` of length nf + 1 (already weighted)."""
        return _with_data(self._b_template, self.bordered_data(h_values, fp, row))

    def bordered_data(self, h_values, fp, row: np.ndarray) -> np.ndarray:
        """The nonzeros of :meth:`bordered` in CSC order of (``b_indices``, ``b_indptr``)."""
        data = np.empty(self.b_nnz)
        data[self.pos_h] = h_values
        data[self.pos_t] = row[:-1]
        data[self.pos_fp] = fp
        data[self.pos_tp] = row[-1]
        return data

    @property
    def _h_template(self) -> sps.csc_matrix:
        if self.__dict__.get("_h_tmpl") is None:
            self._h_tmpl = sps.csc_matrix((np.ones(len(self.h_rows)), self.h_rows, self.h_colptr),
                                          shape=(self.nf, self.nf))
        return self._h_tmpl

    @property
    def _b_template(self) -> sps.csc_matrix:
        if self.__dict__.get("_b_tmpl") is None:
            self._b_tmpl = sps.csc_matrix((np.ones(self.b_nnz), self.b_indices, self.b_indptr),
                                          shape=(self.nf + 1, self.nf + 1))
        return self._b_tmpl

    def dot(self, a: np.ndarray, b: np.ndarray) -> float:
        return float(np.dot(self.weights * a, b))

    def norm(self, a: np.ndarray) -> float:
        return float(np.sqrt(self.dot(a, a)))

    # ---------------------------------------------------------------- complementarity
    def multipliers(self, F_full: np.ndarray) -> np.ndarray:
        """``dE/dq_i`` of every unilateral coordinate (the contact torques)."""
        return F_full[self.uni]

    def event_values(self, q: np.ndarray, F_full: np.ndarray) -> np.ndarray:
        """Per unilateral coordinate: its multiplier if closed, its value if open."""
        return np.where(self.uni_open, q[self.uni], F_full[self.uni])

    def admissible(self, q: np.ndarray, F_full: np.ndarray, tol: float, at_event: int | None = None) -> bool:
        """Complementarity within ``tol`` relative to the scales: open ``q_i >= -tol c_i``,
        closed ``F_i >= -tol r_i`` (``c``, ``r`` the problem's coordinate and residual scales).

        ``at_event``: the coordinate whose value or multiplier is zero by construction at a
        located event (its sign there is that of the location error): it is not checked.
        """
        ok_open = q[self.open_idx] >= -tol * self.open_scale
        ok_closed = F_full[self.closed_idx] >= -tol * self.closed_scale
        if at_event is not None:
            ok_open = ok_open | (self.open_idx == at_event)
            ok_closed = ok_closed | (self.closed_idx == at_event)
        return bool(np.all(ok_open) and np.all(ok_closed))


def restricted_pattern(rows: np.ndarray, colptr: np.ndarray, n: int, free: np.ndarray):
    """The CSC pattern ``(rows, colptr)`` of an ``n x n`` matrix restricted to the coordinates
    ``free`` (sorted): ``(keep, h_rows, h_colptr, h_cols)``, ``keep`` the positions of the kept
    nonzeros in the full pattern's order (the restricted matrix's values are ``values[keep]``)."""
    nf = len(free)
    cols = np.repeat(np.arange(n), np.diff(colptr))
    pos = -np.ones(n, dtype=np.int64)
    pos[free] = np.arange(nf)
    kept = (pos[rows] >= 0) & (pos[cols] >= 0)
    keep = np.flatnonzero(kept)
    fr, fc = pos[rows[keep]], pos[cols[keep]]
    h_colptr = np.concatenate([[0], np.cumsum(np.bincount(fc, minlength=nf))]).astype(np.int64)
    return keep, fr, h_colptr, fc


#: Per thread, per Hessian pattern and set of free coordinates: the restricted pattern and where
#: its values are (a sweep's threads each keep their own, as the factorisations do).
_FREE_PATTERNS = threading.local()


def restrict_values(problem, values: np.ndarray, free: np.ndarray) -> sps.csc_matrix:
    """The Hessian with nonzeros ``values`` (the problem's pattern ``hess_rows``/``hess_colptr``)
    restricted to the ``free`` coordinates (sorted), equal to ``H[free][:, free]``: the values
    gathered into the restricted pattern (:func:`restricted_pattern`), kept per (pattern, free
    set), whose index arrays every such matrix shares (docs/engine.md, *A pattern is recognised
    by identity*)."""
    free = np.asarray(free, dtype=np.int64)
    rows, colptr = problem.hess_rows, problem.hess_colptr
    key = (id(rows), id(colptr), len(free), hash(free.tobytes()))
    cache = _FREE_PATTERNS.__dict__.setdefault("cache", {})
    hit = cache.get(key)
    if hit is None or hit[0] is not rows or hit[1] is not colptr or not np.array_equal(hit[2], free):
        keep, h_rows, h_colptr, _ = restricted_pattern(rows, colptr, problem.n, free)
        template = sps.csc_matrix((np.ones(len(keep)), h_rows, h_colptr), shape=(len(free), len(free)))
        hit = (rows, colptr, free.copy(), template, keep)
        if len(cache) >= 64:
            cache.pop(next(iter(cache)))
        cache[key] = hit
    return _with_data(hit[3], values[hit[4]])


def free_hessian(problem, q, p, free: np.ndarray) -> sps.csc_matrix:
    """``d2E/dq2`` at ``(q, p)`` restricted to the ``free`` coordinates (:func:`restrict_values`)."""
    return restrict_values(problem, problem.linearization(q, p)[1], free)


def hessian_columns(problem, values: np.ndarray, columns) -> np.ndarray:
    """The dense ``(n, k)`` columns ``columns`` of the Hessian with nonzeros ``values`` (the
    problem's CSC pattern): ``H[:, columns].toarray()`` without sparse indexing."""
    rows, colptr = problem.hess_rows, problem.hess_colptr
    out = np.zeros((problem.n, len(columns)))
    for j, c in enumerate(columns):
        lo, hi = colptr[c], colptr[c + 1]
        out[rows[lo:hi], j] = values[lo:hi]
    return out
