"""Meshes of the slit beam: structured 9-node quadrilaterals, or 6-node triangles around stop holes.

Geometry (units of the beam's length ``L = 1``): the reference body is
``-t/2 <= X <= t/2`` (width ``t`` along ``x``) by ``0 <= Y <= 1`` (length along
``y``). A slit ``(side, z, s)`` is a straight cut at height ``Y_s = z + 1/2`` from
the ``side`` edge (``"right"``: ``X = +t/2``) to depth ``s t``; its *tip* is at
``X_tip = t/2 - s t`` (right) or ``-t/2 + s t`` (left). With a stop hole of
diameter ``H`` (units of ``t``), the hole's far edge is at depth ``s`` (the
ligament stays ``(1 - s) t``, as in ``docs/beam.md``): the straight cut runs to
depth ``s - H`` and ends on the hole's circle.

A cut has two faces: the nodes on it are duplicated (the *lower* copy belongs
to the elements below, the *upper* copy to those above); the tip node of a
plain cut is shared. :class:`SlitFaces` lists, per slit, the lower and upper
node of each pair and the tangent stencil of the lower face used by the
contact parametrisation (:mod:`slitcont.continuum.model`).

Structured meshes (no hole): a tensor grid whose across-width lines contain
``X = 0`` and every slit's tip (mirrored: the grid is symmetric in ``X``, so a
closed cut is exactly the intact, symmetric body), and whose along-length lines contain
``Y = 1/2`` and every slit's height. Element sizes follow a size field
``h(d) = min(h_far, h_near + growth d)`` of the distance ``d`` to the nearest
tip (across) or slit (along), ``h_far = t / density``; every interval between
grid lines gets at least two elements (so the thinnest ligament, ``0.05 t`` at
``s = 0.95``, has two or more elements across).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SlitFaces", "BeamMesh", "graded_grid", "structured_mesh", "hole_mesh",
           "tip_position"]

#: Across-width size at a tip, as a fraction of ``h_far = t / density``.
TIP_REFINEMENT = 0.5
#: Along-length size at a slit, as a fraction of ``h_far``.
SLIT_REFINEMENT = 0.5
#: Largest along-length element size, in units of ``h_far`` (elements far from slits are elongated).
ALONG_ASPECT = 2.0
#: Growth rate of the size field (size increase per unit distance).
GROWTH = 0.6


@dataclass(frozen=True)
class SlitFaces:
    """The two faces of one cut.

    Attributes
    ----------
    lower, upper
        ``(k,)`` node indices of the paired lower-face and upper-face nodes, ordered by
        increasing reference ``X`` (the upper node ``upper[j]`` coincides with
        ``lower[j]`` at rest).
    stencil
        ``(k, 3)`` lower-face nodes ``(previous, self, next)`` of each pair's tangent.
    coefficients
        ``(k, 3)`` weights: the face tangent at pair ``j`` is ``sum_i c_ji x(stencil_ji)``.
    mouth, end
        Index (into the pairs) of the pair on the beam's edge and of the pair at the
        inner end of the cut (next to the tip, or on the hole).
    tip
        The shared tip node of a plain cut, or -1 (a cut ending on a hole).
    """

    lower: np.ndarray
    upper: np.ndarray
    stencil: np.ndarray
    coefficients: np.ndarray
    mouth: int
    end: int
    tip: int


@dataclass(frozen=True)
class BeamMesh:
    """A mesh of the slit beam (module docstring).

    Attributes
    ----------
    kind
        ``"Q9"`` or ``"T6"``.
    X
        ``(n_nodes, 2)`` reference coordinates.
    elements
        ``(n_el, 9)`` or ``(n_el, 6)`` node indices (local order of
        :mod:`slitcont.continuum.elements`).
    faces
        One :class:`SlitFaces` per slit, in the order of the slits.
    bottom, top
        Node indices on ``Y = 0`` and ``Y = 1`` (the clamps).
    centre
        The node at ``(0, 1/2)`` (the lower copy if a cut passes through it) and its
        upper copy (or -1).
    left_mid, right_mid
        The edge nodes at mid-height (lower copies).
    boundary
        ``(n_b, 2)`` node pairs of the boundary's element edges (corner nodes), for drawing.
    """

    kind: str
    X: np.ndarray
    elements: np.ndarray
    faces: tuple[SlitFaces, ...]
    bottom: np.ndarray
    top: np.ndarray
    centre: tuple[int, int]
    left_mid: int
    right_mid: int
    boundary: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))

    @property
    def n_nodes(self) -> int:
        return int(self.X.shape[0])

    @property
    def n_elements(self) -> int:
        return int(self.elements.shape[0])


def tip_position(t: float, side: str, s: float) -> float:
    """Reference ``X`` of a cut's tip (depth ``s t`` from the ``side`` edge)."""
    return t / 2 - s * t if side == "right" else -t / 2 + s * t


def graded_grid(lo: float, hi: float, breaks, foci, h_near: float, h_far: float, growth: float = GROWTH,
                min_per_interval: int = 2) -> np.ndarray:
    """Grid points on ``[lo, hi]`` containing ``breaks``, sized by ``min(h_far, h_near + growth d)``.

    ``d`` is the distance to the nearest point of ``foci`` (none: ``h = h_far``). Each
    interval between consecutive break points gets ``max(min_per_interval, ceil(int dx/h))``
    elements, placed so that each spans an equal share of ``int dx / h``.
    """
    pts = np.unique(np.clip(np.r_[lo, hi, np.asarray(breaks, float)], lo, hi))
    foci = np.asarray(foci, dtype=float)

    def size(x):
        if foci.size == 0:
            return np.full_like(x, h_far)
        d = np.min(np.abs(x[:, None] - foci[None, :]), axis=1)
        return np.minimum(h_far, h_near + growth * d)

    out = [pts[0]]
    for a, b in zip(pts[:-1], pts[1:]):
        xs = np.linspace(a, b, 2001)
        dens = np.r_[0.0, np.cumsum(0.5 * (1 / size(xs[1:]) + 1 / size(xs[:-1])) * np.diff(xs))]
        k = max(min_per_interval, int(math.ceil(dens[-1] - 1e-9)))
        targets = np.linspace(0.0, dens[-1], k + 1)[1:-1]
        out.extend(np.interp(targets, dens, xs).tolist())
        out.append(b)
    return np.array(out)


def _face(lower: list[int], upper: list[int], tip: int, X: np.ndarray, side: str) -> SlitFaces:
    """A :class:`SlitFaces` from lower/upper node lists (any order) and the tip node (or -1)."""
    lower = np.asarray(lower, np.int64)
    upper = np.asarray(upper, np.int64)
    order = np.argsort(X[lower, 0])
    lower, upper = lower[order], upper[order]
    # the whole lower face by increasing X, tip included: tangents use it as a stencil
    seq = list(lower)
    if tip >= 0:
        seq = ([tip] + seq) if side == "right" else (seq + [tip])
    seq = np.asarray(seq, np.int64)
    k = len(lower)
    st, co = np.zeros((k, 3), np.int64), np.zeros((k, 3))
    for j, a in enumerate(lower):
        i = int(np.flatnonzero(seq == a)[0])
        if 0 < i < len(seq) - 1:
            st[j], co[j] = (seq[i - 1], a, seq[i + 1]), (-1.0, 0.0, 1.0)
        elif i == 0:
            st[j], co[j] = (a, a, seq[i + 1]), (0.0, -1.0, 1.0)
        else:
            st[j], co[j] = (seq[i - 1], a, a), (-1.0, 1.0, 0.0)
    mouth = k - 1 if side == "right" else 0
    end = 0 if side == "right" else k - 1
    return SlitFaces(lower=lower, upper=upper, stencil=st, coefficients=co, mouth=mouth, end=end, tip=int(tip))


def structured_mesh(t: float, slits, density: int = 8) -> BeamMesh:
    """The structured Q9 mesh of a beam with plain cuts (module docstring).

    Parameters
    ----------
    t
        Width.
    slits
        Objects with ``side``, ``z``, ``s``.
    density
        Elements across the width far from the tips (``h_far = t / density``).
    """
    h_far = t / density
    tips = [tip_position(t, sl.side, sl.s) for sl in slits]
    heights = [sl.z + 0.5 for sl in slits]
    # mirror-symmetric across the width (a closed cut is then exactly the intact, symmetric body)
    mirrored = sorted({round(v, 15) for x in tips for v in (x, -x)})
    half = graded_grid(0.0, t / 2, [v for v in mirrored if v > 0], mirrored, TIP_REFINEMENT * h_far, h_far)
    xs = np.r_[-half[:0:-1], half]
    ys = graded_grid(0.0, 1.0, [0.5, *heights], heights, SLIT_REFINEMENT * h_far, ALONG_ASPECT * h_far)
    nx, ny = len(xs) - 1, len(ys) - 1
    # quadratic nodes: mid-points between grid lines (affine elements)
    xn = np.empty(2 * nx + 1)
    xn[0::2], xn[1::2] = xs, 0.5 * (xs[:-1] + xs[1:])
    yn = np.empty(2 * ny + 1)
    yn[0::2], yn[1::2] = ys, 0.5 * (ys[:-1] + ys[1:])
    NX = 2 * nx + 1
    node = np.arange(NX * (2 * ny + 1)).reshape(2 * ny + 1, NX)
    XX, YY = np.meshgrid(xn, yn)
    X = [np.c_[XX.ravel(), YY.ravel()]]
    n_nodes = node.size
    el = np.empty((nx * ny, 9), np.int64)
    for ey in range(ny):
        for ex in range(nx):
            i, j = 2 * ex, 2 * ey
            el[ey * nx + ex] = (node[j, i], node[j, i + 2], node[j + 2, i + 2], node[j + 2, i],
                                node[j, i + 1], node[j + 1, i + 2], node[j + 2, i + 1], node[j + 1, i],
                                node[j + 1, i + 1])
    faces = []
    upper_of: dict[int, int] = {}
    for sl, x_tip, y_s in zip(slits, tips, heights):
        j = int(np.argmin(np.abs(yn - y_s)))
        i_tip = int(np.argmin(np.abs(xn - x_tip)))
        cols = range(i_tip + 1, NX) if sl.side == "right" else range(0, i_tip)
        lower, upper = [], []
        for i in cols:
            a = int(node[j, i])
            if a in upper_of:
                raise ValueError(f"two slits cut the same node at height z = {sl.z}: allowed at most one "
                                 "slit per side and height, and a right and a left slit at one height "
                                 "must not overlap (s_right + s_left < 1)")
            b = n_nodes
            n_nodes += 1
            X.append(X[0][a][None])
            upper_of[a] = b
            lower.append(a)
            upper.append(b)
        tip = int(node[j, i_tip])
        if tip in upper_of:
            raise ValueError(f"the tip of the slit at z = {sl.z} lies on another cut: a right and a left "
                             "slit at one height must leave a ligament (s_right + s_left < 1)")
        faces.append((lower, upper, tip, sl.side, j))
    X = np.concatenate(X)
    # elements above a cut use the upper copies on their bottom edge
    for lower, upper, tip, side, j in faces:
        ey = j // 2
        rowels = el[ey * nx:(ey + 1) * nx]
        for lo_node, up_node in zip(lower, upper):
            rowels[:, [0, 1, 4]] = np.where(rowels[:, [0, 1, 4]] == lo_node, up_node, rowels[:, [0, 1, 4]])
    face_objs = tuple(_face(lo, up, tip, X, side) for lo, up, tip, side, _ in faces)
    jm = int(np.argmin(np.abs(yn - 0.5)))
    ic = int(np.argmin(np.abs(xn)))
    centre = int(node[jm, ic])
    left_mid, right_mid = int(node[jm, 0]), int(node[jm, -1])
    # boundary edges (corner grid lines) for drawing
    bnd = []
    for i in range(0, NX - 2, 2):
        bnd += [(node[0, i], node[0, i + 2]), (node[-1, i], node[-1, i + 2])]
    for j in range(0, 2 * ny, 2):
        bnd += [(node[j, 0], node[j + 2, 0]), (node[j, -1], node[j + 2, -1])]
    return BeamMesh(kind="Q9", X=X, elements=el, faces=face_objs, bottom=node[0].copy(), top=node[-1].copy(),
                    centre=(centre, upper_of.get(centre, -1)), left_mid=left_mid, right_mid=right_mid,
                    boundary=np.array(bnd, np.int64))


def hole_mesh(t: float, slits, hole: float, density: int = 8) -> BeamMesh:
    """An unstructured T6 mesh (gmsh) of a beam whose cuts end in stop holes of diameter ``hole t``.

    The cut lines are embedded in the surface (node-to-node matching on the two faces by
    construction); their nodes are then duplicated, the elements above a cut taking the
    upper copies. Sizes: ``t / density`` far away, a fifth of it on the holes, half of it
    along the cuts.

    Raises
    ------
    ImportError
        If gmsh is not installed (``pip install slitcont[continuum]``).
    """
    try:
        import gmsh
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError("a stop hole needs gmsh: pip install 'slitcont[continuum]'") from err
    h_far = t / density
    H = hole * t
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.add("slit_beam")
        occ = gmsh.model.occ
        rect = occ.addRectangle(-t / 2, 0.0, 0.0, t, 1.0)
        holes, cuts = [], []
        for sl in slits:
            y = sl.z + 0.5
            far = tip_position(t, sl.side, sl.s)
            sign = 1.0 if sl.side == "right" else -1.0
            cx = far + sign * H / 2
            holes.append(occ.addDisk(cx, y, 0.0, H / 2, H / 2))
            x_edge = sign * t / 2
            x_end = cx + sign * H / 2
            p0, p1 = occ.addPoint(x_end, y, 0.0), occ.addPoint(x_edge, y, 0.0)
            cuts.append(occ.addLine(p0, p1))
        body, _ = occ.cut([(2, rect)], [(2, h) for h in holes])
        occ.synchronize()
        frag, _ = occ.fragment(body, [(1, c) for c in cuts])
        occ.synchronize()
        surfaces = [tag for dim, tag in gmsh.model.getEntities(2)]
        # size field: small on the holes, graded along the cuts
        curves = [tag for dim, tag in gmsh.model.getEntities(1)]
        dist = gmsh.model.mesh.field.add("Distance")
        gmsh.model.mesh.field.setNumbers(dist, "CurvesList", curves)
        gmsh.model.mesh.field.setNumber(dist, "Sampling", 200)
        thr = gmsh.model.mesh.field.add("MathEval")
        ypos = [sl.z + 0.5 for sl in slits] or [0.5]
        terms = []
        for sl, y in zip(slits, ypos):
            far = tip_position(t, sl.side, sl.s)
            sign = 1.0 if sl.side == "right" else -1.0
            cx = far + sign * H / 2
            r = f"Sqrt((x-({cx}))^2+(y-({y}))^2)"
            terms.append(f"{0.2 * h_far}+0.5*Max({r}-{H / 2},0)")
            terms.append(f"{0.5 * h_far}+0.6*Abs(y-({y}))")
        expr = f"Min({h_far}," + ",".join(f"Min({a}," for a in terms[:-1]) + terms[-1] + ")" * (len(terms) - 1) + ")"
        gmsh.model.mesh.field.setString(thr, "F", expr)
        gmsh.model.mesh.field.setAsBackgroundMesh(thr)
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.option.setNumber("Mesh.ElementOrder", 2)
        gmsh.option.setNumber("Mesh.SecondOrderLinear", 0)
        gmsh.model.mesh.generate(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        Xall = coords.reshape(-1, 3)[:, :2]
        index = {int(tg): i for i, tg in enumerate(tags)}
        els = []
        for s in surfaces:
            types, _, enodes = gmsh.model.mesh.getElements(2, s)
            for ty, en in zip(types, enodes):
                if ty != 9:   # 6-node triangle
                    raise RuntimeError(f"gmsh produced element type {ty}; expected 6-node triangles (9)")
                els.append(np.array([index[int(v)] for v in en], np.int64).reshape(-1, 6))
        el = np.concatenate(els)
        cut_nodes = []
        for sl in slits:
            y = sl.z + 0.5
            on = np.flatnonzero((np.abs(Xall[:, 1] - y) < 1e-9 * max(1.0, t)))
            far = tip_position(t, sl.side, sl.s)
            sign = 1.0 if sl.side == "right" else -1.0
            x_end = far + sign * H
            keep = on[(Xall[on, 0] - x_end) * sign >= -1e-12]
            cut_nodes.append(keep)
    finally:
        gmsh.finalize()
    # drop unused nodes (geometry points), renumber
    used = np.unique(el)
    new = -np.ones(len(Xall), np.int64)
    new[used] = np.arange(len(used))
    X = Xall[used]
    el = new[el]
    cut_nodes = [new[c][new[c] >= 0] for c in cut_nodes]
    # orientation: counter-clockwise
    a, b, c = X[el[:, 0]], X[el[:, 1]], X[el[:, 2]]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    flip = area < 0
    el[flip] = el[flip][:, [0, 2, 1, 5, 4, 3]]
    centroid_y = X[el[:, :3], 1].mean(axis=1)
    Xl = [X]
    n_nodes = len(X)
    faces = []
    for sl, nodes in zip(slits, cut_nodes):
        y = sl.z + 0.5
        above = centroid_y > y
        lower, upper = [], []
        for a_ in nodes:
            b_ = n_nodes
            n_nodes += 1
            Xl.append(X[a_][None])
            lower.append(int(a_))
            upper.append(b_)
            mask = above[:, None] & (el == a_)
            el[mask] = b_
        faces.append(_face(lower, upper, -1, np.concatenate(Xl), sl.side))
    X = np.concatenate(Xl)
    tol = 1e-9
    bottom = np.flatnonzero(np.abs(X[:, 1]) < tol)
    top = np.flatnonzero(np.abs(X[:, 1] - 1) < tol)

    def nearest(p):
        return int(np.argmin(np.sum((X - np.asarray(p)) ** 2, axis=1)))

    ups = {int(f.lower[j]): int(f.upper[j]) for f in faces for j in range(len(f.lower))}
    centre = nearest((0.0, 0.5))
    if ups and centre in ups.values():
        centre = next(k for k, v in ups.items() if v == centre)
    left_mid, right_mid = nearest((-t / 2, 0.5)), nearest((t / 2, 0.5))
    left_mid = next((k for k, v in ups.items() if v == left_mid), left_mid)
    right_mid = next((k for k, v in ups.items() if v == right_mid), right_mid)
    # boundary edges: corner-node edges used by one element only
    edges = np.concatenate([el[:, [0, 1]], el[:, [1, 2]], el[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    uniq, count = np.unique(key, axis=0, return_counts=True)
    return BeamMesh(kind="T6", X=X, elements=el, faces=tuple(faces), bottom=bottom, top=top,
                    centre=(centre, ups.get(centre, -1)), left_mid=left_mid, right_mid=right_mid,
                    boundary=uniq[count == 1])
