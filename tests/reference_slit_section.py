"""Independent reference: the slit section as a 2D plane-stress contact problem (no slitcont code).

A strip of width ``W = 1`` and length ``2 half_length`` (E = 1, unit depth,
plane stress) is cut at mid-length from its right edge ``x = 1`` to depth
``cut`` (the cut faces are duplicated nodes, in frictionless unilateral
contact: gap >= 0, compressive contact force only) and optionally ends in a
stop hole of diameter ``hole`` whose far edge is at depth ``cut + hole`` (the
paper's specimens: H = 2 mm = 0.2 W at t = 0.125). The bottom end is on
rollers (``w = 0``); the top end carries the linear traction of a compressive
force ``P`` and a moment ``M`` (positive: tension on the cut side),
``sigma_zz = -P + 12 M (x - 1/2)``. The end rotation is the slope of a
least-squares line through the top end's axial displacements.

Bilinear quadrilaterals on a square grid (2x2 Gauss), the hole cut out of the
grid (a staircase boundary), contact by an active set with a penalty on the
closed pairs. The extra rotation of a slit, ``rotation(slit) - rotation(intact)``,
is the section law the beam's slit laws model: for an open crack it must be
Tada's ``72 pi int_0^s a F_M(a)^2 da`` per unit moment (checked in
tests/test_slit_section.py); under eccentric compression the crack-closure
(line-spring) law of ``slit_law = "fibre"``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla


def _q4_stiffness(h: float, nu: float) -> np.ndarray:
    """Plane-stress stiffness (E = 1) of a square bilinear element of side ``h``."""
    D = np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]]) / (1 - nu ** 2)
    g = 1 / np.sqrt(3)
    K = np.zeros((8, 8))
    for xi in (-g, g):
        for eta in (-g, g):
            dN = 0.25 * np.array([[-(1 - eta), 1 - eta, 1 + eta, -(1 + eta)],
                                  [-(1 - xi), -(1 + xi), 1 + xi, 1 - xi]]) * 2 / h
            B = np.zeros((3, 8))
            B[0, 0::2], B[1, 1::2] = dN[0], dN[1]
            B[2, 0::2], B[2, 1::2] = dN[1], dN[0]
            K += B.T @ D @ B * (h / 2) ** 2
    return K


class SlitSection:
    """The cut strip; :meth:`rotation` solves one load case."""

    def __init__(self, cut: float = 0.0, hole: float = 0.0, cells: int = 40,
                 half_length: float = 2.0, nu: float = 0.49):
        h = 1.0 / cells
        nz = int(round(2 * half_length / h))
        X, Z = np.meshgrid(np.arange(cells + 1) * h, -half_length + np.arange(nz + 1) * h)
        node = np.arange((cells + 1) * (nz + 1)).reshape(nz + 1, cells + 1)
        mid = nz // 2
        tip = 1.0 - cut
        xy = [np.c_[X.ravel(), Z.ravel()]]
        upper = {}                        # column -> upper copy of a cut-face node
        n_nodes = node.size
        for i in range(cells + 1):
            if cut > 0 and X[mid, i] > tip + 1e-9:
                upper[i] = n_nodes
                n_nodes += 1
                xy.append(xy[0][node[mid, i]][None])
        radius, centre = hole / 2, tip - hole / 2
        elements = []
        for r in range(nz):
            for c in range(cells):
                cx, cz = (c + 0.5) * h, -half_length + (r + 0.5) * h
                if hole > 0 and (cx - centre) ** 2 + cz ** 2 < radius ** 2:
                    continue
                n = [node[r, c], node[r, c + 1], node[r + 1, c + 1], node[r + 1, c]]
                if r == mid:              # the element above the cut line uses the upper face
                    n[0], n[1] = upper.get(c, n[0]), upper.get(c + 1, n[1])
                elements.append(n)
        elements = np.array(elements)
        dofs = np.stack([2 * elements, 2 * elements + 1], axis=2).reshape(len(elements), 8)
        Ke = _q4_stiffness(h, nu)
        K = sps.coo_matrix((np.tile(Ke.ravel(), len(elements)),
                            (np.repeat(dofs, 8, axis=1).ravel(), np.tile(dofs, 8).ravel())),
                           shape=(2 * n_nodes, 2 * n_nodes)).tocsr()
        unused = np.setdiff1d(np.arange(n_nodes), np.unique(elements))
        fixed = set((2 * unused).tolist()) | set((2 * unused + 1).tolist())
        fixed |= set((2 * node[0] + 1).tolist())   # rollers at the bottom end
        fixed.add(int(2 * node[0, 0]))              # no lateral rigid motion
        self.free = np.array(sorted(set(range(2 * n_nodes)) - fixed))
        self.K = K[self.free][:, self.free].tocsr()
        self.h, self.n_nodes, self.top = h, n_nodes, node[-1]
        self.x_top = X[-1]
        self.pairs = [(node[mid, i], upper[i]) for i in sorted(upper)]

    def _load(self, P: float, M: float) -> np.ndarray:
        f = np.zeros(2 * self.n_nodes)
        weight = np.full(self.x_top.size, self.h)
        weight[[0, -1]] = self.h / 2
        f[2 * self.top + 1] = (-P + 12 * M * (self.x_top - 0.5)) * weight
        return f[self.free]

    def rotation(self, P: float, M: float, penalty: float = 1e5, max_sets: int = 100):
        """End rotation (rad, per E W^2) and the contact state (True: closed) under ``P, M``."""
        w, closed = self._solve(self._load(P, M), penalty, max_sets)
        slope = np.polyfit(self.x_top, w[2 * self.top + 1], 1)[0]
        return float(slope), closed

    def lateral(self, P: float, M: float, Q: float, bonded: bool = False, penalty: float = 1e5,
                max_sets: int = 100):
        """``(lateral displacement, end rotation, contact state)`` of the top end under ``P, M`` and a
        shear force ``Q`` along ``+x`` (parabolic shear stress ``1.5 Q (1 - 4 (x - 1/2)^2)``); the
        lateral displacement is the mean over the top end's nodes. ``bonded``: the cut's faces are
        also tied tangentially (the intact strip on the same grid). The bottom end's lateral
        reaction is the one fixed node."""
        f = self._load(P, M)
        weight = np.full(self.x_top.size, self.h)
        weight[[0, -1]] = self.h / 2
        g = np.zeros(2 * self.n_nodes)
        g[2 * self.top] = 1.5 * Q * (1 - 4 * (self.x_top - 0.5) ** 2) * weight
        w, closed = self._solve(f + g[self.free], penalty, max_sets, bonded)
        slope = np.polyfit(self.x_top, w[2 * self.top + 1], 1)[0]
        return float(np.mean(w[2 * self.top])), float(slope), closed

    def _solve(self, f, penalty, max_sets, bonded=False):
        index = -np.ones(2 * self.n_nodes, int)
        index[self.free] = np.arange(self.free.size)
        pairs = np.array([(index[2 * i + 1], index[2 * j + 1]) for i, j in self.pairs]).reshape(-1, 2)
        closed = np.ones(len(pairs), bool)
        ties = np.array([(index[2 * i], index[2 * j]) for i, j in self.pairs]).reshape(-1, 2) if bonded \
            else np.zeros((0, 2), int)
        for _ in range(max_sets):
            a = np.concatenate([pairs[closed, 0], ties[:, 0]])
            b = np.concatenate([pairs[closed, 1], ties[:, 1]])
            rows = np.concatenate([a, b, a, b])
            cols = np.concatenate([a, b, b, a])
            vals = np.concatenate([np.full(a.size, penalty)] * 2 + [np.full(a.size, -penalty)] * 2)
            K = self.K + sps.coo_matrix((vals, (rows, cols)), shape=self.K.shape)
            u = spla.spsolve(K.tocsc(), f)
            gap = u[pairs[:, 1]] - u[pairs[:, 0]] if len(pairs) else np.zeros(0)
            now = gap < 0                 # a closed pair in compression penetrates by force/penalty
            if np.array_equal(now, closed):
                break
            closed = now
        else:
            raise RuntimeError("the contact active set did not settle")
        w = np.zeros(2 * self.n_nodes)
        w[self.free] = u
        return w, closed
