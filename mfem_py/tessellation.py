"""Extended Delaunay tessellation and alpha-shape of a node cloud.

One :class:`Tessellation` per time step (never mutated). The stages follow
docs/method.md §2.1–2.3 and Idelsohn, Calvo & Oñate (CMAME 192, 2003):

1. Delaunay triangulation of all nodes, fluid and wall together:
   ``scipy.spatial.Delaunay`` (Qhull), or in 2-D Shewchuk's Triangle (the
   optional ``triangle`` package, 4-5x faster than Qhull: 1.6 against 6.3 ms
   on 3,000 random points) when it is installed (:data:`DELAUNAY_BACKENDS`).
   Either triangulates every cospherical group arbitrarily (Qhull in 3-D
   also leaves zero-volume, "flat", tetrahedra in them); the EDT below
   makes the result independent of that choice.
2. Extended Delaunay tessellation (EDT): simplices whose nodes lie within
   ``delta * h`` of one sphere are merged into one polygon/polyhedron, tested
   by node-to-sphere distances, never by circumcentre distances (a sliver's
   circumcentre is ill-conditioned: on jittered lattices they lay a median
   0.5 h from their cube's centre at every jitter). Robust simplices form core
   groups; slivers and flat simplices join the group whose sphere fits their
   nodes, and link two sub-groups whose spheres agree (the two halves of one
   cube); invalid groups (not convex, no closed surface) are split back
   (see :meth:`Tessellation._merge_nodes`, ``docs/edt.md``). The previous rule
   (``merge="centres"``) is kept for comparison.
3. Alpha-shape: element ``e`` is kept if ``R_e < alpha * h_e``
   (``h_e`` the mean of ``h`` over its nodes); ``alpha=None`` keeps the convex
   hull. Elements made only of wall nodes are rejected. Slivers (measure
   ``< sliver * h_e**dim``) are rejected only among elements that touch the
   free surface (a boundary facet with a non-wall node): removing an
   interior sliver would punch a hole, and removing a sliver between a wall
   and a fluid node sliding along it would make that node free surface
   (``p = 0``) and let it fall through the wall.

Example
-------
>>> import numpy as np
>>> from mfem_py import Tessellation
>>> x, y = np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
>>> tess = Tessellation(np.c_[x.ravel(), y.ravel()])
>>> tess.n_elements, int(tess.element_size.max())
(16, 4)
"""
from __future__ import annotations

import logging
import time
from functools import cached_property
from math import factorial

import numpy as np
from scipy.spatial import Delaunay, QhullError

from ._checks import as_points, check_positive, find_duplicates

logger = logging.getLogger(__name__)

__all__ = ["Tessellation", "CoincidentNodesError", "simplex_measure", "circumspheres",
           "DELAUNAY_BACKENDS", "delaunay_backend"]

#: Delaunay backends: ``"qhull"`` (scipy, any dimension) and ``"triangle"``
#: (2-D only; the ``triangle`` package, Shewchuk's Triangle with exact
#: predicates; install with ``pip install mfem_py[fast]``. Triangle's own
#: licence forbids commercial redistribution without the author's consent,
#: which is why it is optional). ``"auto"`` picks Triangle in 2-D when it is
#: installed, else Qhull.
DELAUNAY_BACKENDS = ("auto", "qhull", "triangle")

#: Relative measure below which a simplex counts as flat (zero measure).
FLAT_TOL = 1e-10
#: Quality (3-D: volume / circumradius**3; 2-D: area / longest edge**2) below which
#: a simplex is a sliver (3-D) or a needle (2-D): its circumsphere is
#: ill-conditioned, so it never defines a
#: group's sphere (it joins a group whose sphere fits its nodes), and a polyhedron
#: that contains one is integrated on cones (:attr:`Tessellation.polytope_cells`).
#: Tetrahedra of a box with edges (1, 1/a, 1/a) have 1.33 / a**2: boxes up to
#: aspect ratio 11 are not slivers; a face sliver of a jittered lattice has about
#: the jitter / h.
SLIVER_Q = 1e-2
#: Largest reflex fold of a merged group's surface, relative to the distance from
#: its node centroid to the facet's plane (see :func:`_bad_group_surfaces`).
REFLEX = 0.02
#: Default EDT merge tolerance (times h, or times a simplex's shortest edge where
#: that is shorter): a group's nodes lie within it of its sphere. Chosen from
#: ``verification/edt_tolerance.py`` (docs/edt.md): near-lattices whose jitter is
#: below about DELTA / 10 merge into whole cells (3-D Poisson, n = 12: L2 error
#: within 1.001x of the exact lattice's up to 1e-3 h jitter), at every jitter up to
#: 0.25 h the error is below the previous rule's, and no other value tried does
#: better at 1e-2 h; larger values merged quadrilaterals far from cocircular (a
#: broken Galerkin patch test) and folds that break the Laplace evaluation.
DELTA = 1e-2
#: The merge tolerance is ``DELTA`` times the node spacing, or times ``EDGE_FACTOR``
#: times a simplex's shortest edge ``l`` where that is smaller: a node off the sphere by
#: ``e`` moves the Voronoi vertices next to a short edge by about ``e / l`` of the
#: element's size, so the Laplace functions need ``e / l`` bounded (``<= EDGE_FACTOR *
#: DELTA``). Measured (docs/edt.md): 2-D quadrilaterals with a short edge reached
#: ``N = -0.016`` at ``e / l = 0.73`` and ``-0.0375`` at ``0.091`` (a needle on a flat
#: cap); on unit-circle quads ``-N <= 0.29 e / l``. With 3, no simplex of the Lobovsky
#: tank at H/20 changes its group (with 1, groups changed and the run lost volume).
EDGE_FACTOR = 3.0
#: Node distance, relative to the node spacing ``h``, below which two nodes coincide.
_ROUNDOFF = 1e-12


class CoincidentNodesError(ValueError):
    """Duplicate nodes, or nodes that coincide within round-off (Qhull left them out)."""


def _edge_det(e):
    """Determinant of the edge matrices ``e`` (n, d, d), closed form for d = 2, 3."""
    if e.shape[-1] == 2:
        return e[:, 0, 0] * e[:, 1, 1] - e[:, 0, 1] * e[:, 1, 0]
    return np.einsum("nd,nd->n", e[:, 0], np.cross(e[:, 1], e[:, 2]))


def simplex_measure(vertices):
    """Measure (area/volume) of simplices, ``vertices`` of shape ``(n, d+1, d)``."""
    d = vertices.shape[-1]
    e = vertices[:, 1:, :] - vertices[:, :1, :]
    return np.abs(_edge_det(e)) / factorial(d)


def circumspheres(vertices):
    """Circumcentres ``(n, d)`` and circumradii ``(n,)`` of non-degenerate simplices.

    Closed form relative to the first vertex (for accuracy and speed):
    2-D ``c' = (|b|² c⊥ - |c|² b⊥) / (2 b×c)``, 3-D
    ``c' = (|a|² b×c + |b|² c×a + |c|² a×b) / (2 a·(b×c))`` with the edge
    vectors ``a, b, c`` from vertex 0.
    """
    e = vertices[:, 1:, :] - vertices[:, :1, :]
    n2 = np.einsum("nkd,nkd->nk", e, e)
    if e.shape[-1] == 2:
        b, c = e[:, 0], e[:, 1]
        den = 2.0 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
        cc = np.stack([c[:, 1] * n2[:, 0] - b[:, 1] * n2[:, 1],
                       b[:, 0] * n2[:, 1] - c[:, 0] * n2[:, 0]], axis=1) / den[:, None]
    else:
        a, b, c = e[:, 0], e[:, 1], e[:, 2]
        bxc, cxa, axb = np.cross(b, c), np.cross(c, a), np.cross(a, b)
        den = 2.0 * np.einsum("nd,nd->n", a, bxc)
        cc = (n2[:, 0, None] * bxc + n2[:, 1, None] * cxa + n2[:, 2, None] * axb) / den[:, None]
    return cc + vertices[:, 0, :], np.linalg.norm(cc, axis=1)


def _triangle_module():
    try:
        import triangle
    except ImportError:
        return None
    return triangle


def delaunay_backend(dim, backend="auto"):
    """The Delaunay backend used for a ``dim``-D cloud: ``"qhull"`` or ``"triangle"``.

    Raises
    ------
    ValueError
        Unknown backend, or ``"triangle"`` asked for in 3-D or not installed.
    """
    if backend not in DELAUNAY_BACKENDS:
        raise ValueError(f"delaunay backend must be one of {DELAUNAY_BACKENDS}, got {backend!r}")
    if backend == "auto":
        return "triangle" if dim == 2 and _triangle_module() is not None else "qhull"
    if backend == "triangle":
        if dim != 2:
            raise ValueError("the 'triangle' Delaunay backend is 2-D only; use 'qhull' in 3-D")
        if _triangle_module() is None:
            raise ValueError("the 'triangle' Delaunay backend needs the triangle package "
                             "(pip install mfem_py[fast])")
    return backend


def _triangle_delaunay(p):
    """``(simplices, neighbors)`` of the 2-D Delaunay triangulation by Triangle.

    Same conventions as Qhull: ``neighbors[s, k]`` is the triangle opposite
    local vertex ``k`` (``-1`` on the hull). Exact duplicates are left out
    of every triangle (reported by the caller); a collinear cloud has none.
    """
    out = _triangle_module().triangulate({"vertices": p}, "Qn")  # Q: quiet, n: neighbours
    tri = out.get("triangles")
    if tri is None or len(tri) == 0:
        raise ValueError("Delaunay tessellation failed: all nodes are collinear "
                         "(flat 2-D cloud)")
    return tri.astype(np.int64), out["neighbors"].astype(np.int64)


def _pair_components(a, b, m):
    """Connected components of the graph on ``0..m-1`` with edges ``(a[k], b[k])``.

    Returns ``(n_components, labels)``, components numbered in the order of
    their smallest member (as ``scipy.sparse.csgraph.connected_components``
    numbers them). Minimum-label propagation with pointer jumping: the
    cospherical groups are small (2-6 simplices), so a few sweeps suffice,
    and for the few hundred pairs per step this is 4x cheaper than building
    a sparse graph.
    """
    label = np.arange(m)
    while True:
        low = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, low)
        np.minimum.at(new, b, low)
        new = new[new]  # pointer jumping
        if np.array_equal(new, label):
            break
        label = new
    roots, labels = np.unique(label, return_inverse=True)
    return len(roots), labels


def _sorted_unique(a):
    """Sorted unique values of an int array by sort + neighbour test (numpy 2's
    ``np.unique`` took a slow hash path on millions of int64 keys)."""
    a = np.sort(a)
    return a[np.r_[True, a[1:] != a[:-1]]] if a.size else a


def _csr_groups(labels, n_groups):
    """Return ``(ptr, order)``: members of group ``g`` are ``order[ptr[g]:ptr[g+1]]``."""
    order = np.argsort(labels, kind="stable")
    counts = np.bincount(labels, minlength=n_groups)
    ptr = np.r_[0, np.cumsum(counts)]
    return ptr, order


def _adjacent_pairs(nb):
    """Each pair of adjacent simplices once: ``(s, ks, t)`` with ``s < t``, ``ks`` the
    local index of the vertex of ``s`` opposite their shared facet
    (:func:`_opposite` gives that of ``t``)."""
    S, d1 = nb.shape
    s = np.repeat(np.arange(S), d1)
    ks = np.tile(np.arange(d1), S)
    t = nb.ravel()
    m = t > s
    return s[m], ks[m], t[m]


def _opposite(nb, s, t):
    """Local index of the vertex of ``t`` opposite the facet it shares with ``s``."""
    return np.argmax(nb[t] == s[:, None], axis=1)


def _sphere_residual(x, c, r):
    """Distance ``| |x - c| - r |`` of points ``x`` (..., d) from spheres ``(c, r)``."""
    e = x - c
    d2 = e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1]      # (einsum with "..." was 5x slower)
    if e.shape[-1] == 3:
        d2 += e[..., 2] * e[..., 2]
    return np.abs(np.sqrt(d2) - r)


def _core_groups(pl, simp, nb, robust, c, r, tol, agree=False, adj=None):
    """Groups of robust (non-sliver) simplices: neighbours each of whose opposite
    vertex lies within the tolerance of the other's circumsphere, connected.
    With ``agree``, neighbours must also have centres and radii within the tolerance
    (for slivers, whose spheres are ill-conditioned: two nearly coplanar slivers of
    radius 1e8 h fit each other's nodes and nothing else).

    ``adj``: the adjacent pairs of ``nb`` (:func:`_adjacent_pairs`), if known.

    Returns ``label`` (``-1`` for the other simplices) and the groups' spheres
    (mean centre and radius of their members). A group with a node farther
    than the tolerance from that sphere (a chain: each pair fits, the ends do
    not) is split into its simplices and logged.
    """
    S = len(simp)
    s, ks, t = _adjacent_pairs(nb) if adj is None else adj
    m = robust[s] & robust[t]
    s, ks, t = s[m], ks[m], t[m]
    kt = _opposite(nb, s, t)
    ptol = np.minimum(tol[s], tol[t])
    fit = ((_sphere_residual(pl[simp[t, kt]], c[s], r[s]) <= ptol)
           & (_sphere_residual(pl[simp[s, ks]], c[t], r[t]) <= ptol))
    if agree:
        fit &= (np.linalg.norm(c[s] - c[t], axis=1) <= ptol) & (np.abs(r[s] - r[t]) <= ptol)
    s, t = s[fit], t[fit]
    label = np.full(S, -1)
    rob = np.flatnonzero(robust)
    if s.size:
        members, loc = np.unique(np.r_[s, t], return_inverse=True)
        n_sub, sub = _pair_components(loc[:len(s)], loc[len(s):], len(members))
        cnt = np.bincount(sub, minlength=n_sub)
        gc = np.stack([np.bincount(sub, weights=c[members, k], minlength=n_sub)
                       for k in range(c.shape[1])], axis=1) / cnt[:, None]
        gr = np.bincount(sub, weights=r[members], minlength=n_sub) / cnt
        dev = (_sphere_residual(pl[simp[members]], gc[sub][:, None, :], gr[sub][:, None])
               .max(axis=1) > tol[members])
        broken = np.bincount(sub, weights=dev, minlength=n_sub) > 0
        if broken.any():
            logger.info("EDT: %d chained group(s) (%d simplices) exceed the merge "
                           "tolerance; left unmerged", int(broken.sum()),
                           int(broken[sub].sum()))
            keep = ~broken[sub]
            uniq, sub = np.unique(sub[keep], return_inverse=True)
            members, n_sub = members[keep], len(uniq)
        label[members] = sub
    else:
        n_sub = 0
    single = rob[label[rob] < 0]
    label[single] = n_sub + np.arange(single.size)
    n = n_sub + single.size
    cnt = np.bincount(label[rob], minlength=n)
    gc = np.stack([np.bincount(label[rob], weights=c[rob, k], minlength=n)
                   for k in range(c.shape[1])], axis=1) / np.maximum(cnt, 1)[:, None]
    gr = np.bincount(label[rob], weights=r[rob], minlength=n) / np.maximum(cnt, 1)
    return label, gc, gr


def _attach(pl, simp, nb, label, gc, gr, tol, free, target, sweeps=4):
    """Let the ``free`` simplices join a neighbouring ``target`` group whose sphere passes
    within the tolerance of all their nodes: the best-fitting one.

    Parameters
    ----------
    label : (S,) group of each simplex (``-1``: none yet); ``gc``, ``gr`` the groups'
        spheres; ``free`` (S,) bool the simplices that may move; ``target`` (G,) bool
        the groups they may join.

    A simplex that fits several neighbouring groups whose spheres agree (centres
    and radii within the tolerance: two halves of one near-cospherical cell)
    links them; the links are returned as group pairs ``(E, 2)``. Repeated
    while simplices join (a flat simplex next to a sliver that joined a group).
    """
    label, free = label.copy(), free.copy()
    edges = []
    for _ in range(sweeps if target.any() else 0):
        f = np.flatnonzero(free)
        if not f.size:
            break
        cand = nb[f]
        cl = np.where(cand >= 0, label[np.maximum(cand, 0)], -1)
        fi, kk = np.nonzero((cl >= 0) & target[np.maximum(cl, 0)])
        if not fi.size:
            break
        g = cl[fi, kk]
        res = _sphere_residual(pl[simp[f[fi]]], gc[g][:, None, :], gr[g][:, None]).max(axis=1)
        ok = res <= tol[f[fi]]
        fi, g, res = fi[ok], g[ok], res[ok]
        if not fi.size:
            break
        order = np.lexsort((g, res, fi))          # per simplex: best fit, then lowest group
        fi, g, res = fi[order], g[order], res[order]
        first = np.r_[True, fi[1:] != fi[:-1]]
        best = np.repeat(g[first], np.diff(np.r_[np.flatnonzero(first), len(fi)]))
        other = ~first & (g != best)
        if other.any():
            a, b, tt = best[other], g[other], tol[f[fi[other]]]
            agree = ((np.linalg.norm(gc[a] - gc[b], axis=1) <= tt) & (np.abs(gr[a] - gr[b]) <= tt))
            edges.append(np.c_[a[agree], b[agree]])
        label[f[fi[first]]] = g[first]
        free[f[fi[first]]] = False
    return label, (np.concatenate(edges) if edges else np.zeros((0, 2), np.int64))


def _sliver_groups(pl, simp, nb, rest, c, r, tol, lmax, adj=None):
    """Elements of the slivers ``rest`` that joined no group.

    Those whose spheres agree and are no larger than their longest edge group like
    robust simplices (:func:`_core_groups` with ``agree``): an exactly cospherical set
    that Qhull cut into slivers only (between two lattice blobs, R / lmax 0.6-0.8). The
    others are elements of their own (P1): a larger sphere is set by the sliver's
    thickness, not by its nodes (a hull-face sliver at 1e-8 h jitter has R ~ 1e8 h,
    which every nearly coplanar node fits), and for that reason no flat simplex joins a
    left-over sliver either (see :meth:`Tessellation._leftover_flats`).

    Returns ``label`` (-1 outside ``rest``) and the groups' centres and radii.
    """
    with np.errstate(invalid="ignore"):
        sized = rest & (r <= lmax)
    label, gc, gr = _core_groups(pl, simp, nb, sized, c, r, tol, agree=True, adj=adj)
    alone = np.flatnonzero(rest & ~sized)
    label[alone] = len(gr) + np.arange(alone.size)
    return label, np.r_[gc, c[alone]], np.r_[gr, r[alone]]


def _bad_group_surfaces(pl, simp, nb, label, flat, tol):
    """Merged groups that are no valid MFEM element.

    The Laplace functions and the quadrature need the boundary of a group to be
    a closed polygon (2-D: ``m`` edges, each node on two) or a closed genus-0
    triangulated surface through all its ``m`` nodes (3-D: ``2m - 4`` triangles,
    each edge on two), and the group convex up to the tolerance: at each ridge
    (a polygon vertex, a surface edge) the far node of either boundary facet
    lies at most ``tol``, and at most ``REFLEX`` times the facet plane's distance
    from the node centroid, outside the other's line / plane (outward: away
    from the node centroid). A group of a near-cube without its central
    tetrahedron, or with a sliver hung on by one facet, is not, and its Laplace
    functions were measured to reach -15. Inside a reflex fold the extended
    plane of a face crosses the element, where its Voronoi vertex goes to
    infinity: a quadrature point there made K change by 6 % under a 1e-10
    relative perturbation of the nodes.
    """
    S, d1 = simp.shape
    d = d1 - 1
    grouped = label >= 0  # flat simplices in no group yet (label -1) belong to none
    size = np.bincount(label[grouped], minlength=int(label.max(initial=-1)) + 1)
    merged = grouped & (size[np.maximum(label, 0)] > 1)
    if not merged.any():
        return np.zeros(0, np.int64)
    nb_lab = np.where(nb >= 0, label[np.maximum(nb, 0)], -1)
    s, k = np.nonzero((nb_lab != label[:, None]) & merged[:, None])
    local = np.array([[j for j in range(d1) if j != i] for i in range(d1)])
    fac = simp[s[:, None], local[k]]
    g = label[s]
    n = len(pl)
    nodes = _sorted_unique((label[merged][:, None] * n + simp[merged]).ravel())
    ng = nodes // n
    m = np.bincount(ng, minlength=len(size))
    on = _sorted_unique((g[:, None] * n + fac).ravel())
    ok = (np.bincount(g, minlength=len(size)) == (m if d == 2 else 2 * m - 4))
    ok &= np.bincount(on // n, minlength=len(size)) == m
    # ridges: facet minus one node; each must be shared by exactly two facets
    F = len(fac)
    rid = np.concatenate([np.sort(np.delete(fac, j, axis=1), axis=1) for j in range(d)])
    far = fac.T.ravel()                                        # the node left out
    own = np.tile(np.arange(F), d)
    gown = g[own]
    if len(size) * float(n) ** (d - 1) < 2.0 ** 62:            # one packed int64 key
        key = gown.astype(np.int64)
        for j in range(d - 1):
            key = key * n + rid[:, j]
        order = np.argsort(key, kind="stable")
        ks = key[order]
        first = np.r_[True, ks[1:] != ks[:-1]]
    else:
        order = np.lexsort(tuple(rid.T[::-1]) + (gown,))
        ks = np.c_[gown, rid][order]
        first = np.r_[True, np.any(ks[1:] != ks[:-1], axis=1)]
    run = np.diff(np.r_[np.flatnonzero(first), len(order)])
    ok[gown[order][first][run != 2]] = False
    # convex up to tol, normals pointing away from the node centroid
    cen = np.stack([np.bincount(ng, weights=pl[nodes % n, j], minlength=len(size))
                    for j in range(d)], axis=1) / np.maximum(m, 1)[:, None]
    a = pl[fac[:, 0]]
    if d == 2:
        t = pl[fac[:, 1]] - a
        nrm = np.c_[t[:, 1], -t[:, 0]]
    else:
        nrm = np.cross(pl[fac[:, 1]] - a, pl[fac[:, 2]] - a)
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1), 1e-300)[:, None]
    nrm *= np.where(np.einsum("nd,nd->n", nrm, a - cen[g]) < 0, -1.0, 1.0)[:, None]
    pair = np.flatnonzero(first[:-1] & ~first[1:])             # runs of two
    i1, i2 = own[order[pair]], own[order[pair + 1]]
    f1, f2 = far[order[pair]], far[order[pair + 1]]
    out1 = np.einsum("nd,nd->n", nrm[i1], pl[f2] - a[i1])
    out2 = np.einsum("nd,nd->n", nrm[i2], pl[f1] - a[i2])
    # a reflex fold must also stay well inside the quadrature points nearest the
    # face (the 4th-order tetrahedron rule's are at 0.07 of a cone's height)
    depth = np.einsum("nd,nd->n", nrm, a - cen[g])             # centroid to facet plane
    lim1 = np.minimum(tol[s[i1]], REFLEX * depth[i1])
    lim2 = np.minimum(tol[s[i2]], REFLEX * depth[i2])
    ok[g[i1][(out1 > lim1) | (out2 > lim2)]] = False
    groups = _sorted_unique(label[merged])
    return groups[~ok[groups]]


def _edge_lengths(verts, collect):
    """Longest edge, shortest squared edge and (``collect``) all squared edges of ``verts``."""
    d = verts.shape[-1]
    # squared edge lengths per simplex (one (S, d) temporary per edge: memory O(S))
    lmax = np.zeros(len(verts))
    lmin = np.full(len(verts), np.inf)
    elen = []
    for i in range(d + 1):
        for j in range(i + 1, d + 1):
            e = verts[:, i] - verts[:, j]
            e = np.einsum("nd,nd->n", e, e)
            np.maximum(lmax, e, out=lmax)
            np.minimum(lmin, e, out=lmin)
            if collect:
                elen.append(e)
    return np.sqrt(lmax), lmin, elen


def is_floor(wall_normal, up):
    """Mask of nodes whose wall normal lies within 60° of ``up`` (floors; zero normals: no)."""
    return np.asarray(wall_normal) @ np.asarray(up, float) > 0.5


class Tessellation:
    """Extended Delaunay tessellation of a node cloud with an alpha-shape.

    Parameters
    ----------
    points : array_like, shape (N, dim)
        Node coordinates (m), ``dim`` 2 or 3.
    alpha : float or None
        Alpha-shape parameter: keep elements with circumradius
        ``R < alpha * h``. ``None`` keeps every element (convex hull).
    h : float or array_like of shape (N,), optional
        Characteristic node spacing (scalar or per node). Required when
        ``alpha`` is given; otherwise defaults to the median Delaunay edge
        length (used only to scale tolerances).
    is_wall : array_like of bool, shape (N,), optional
        Wall nodes. Elements made only of wall nodes are rejected and wall
        nodes are never free-surface nodes.
    delta : float
        EDT merge tolerance (times ``h``): a merged group's nodes all lie within
        ``delta * h`` of its sphere (default :data:`DELTA`). See ``merge``.
    merge : {"nodes", "centres"}
        EDT grouping rule. ``"nodes"`` (default): robust simplices whose
        opposite vertices lie within the tolerance of each other's circumspheres
        form groups; slivers and flat simplices (whose circumspheres are
        ill-conditioned) join a neighbouring group whose sphere passes within
        the tolerance of all their nodes, and link two groups whose spheres
        agree; groups that are not convex (within the tolerance) or have no
        closed surface are split back into simplices (:attr:`n_split_groups`).
        ``"centres"``: the previous rule (centres and radii within the
        tolerance; flat simplices never link two groups), kept for comparison
        (``verification/edt_tolerance.py``); it needs a tiny ``delta``.
    sliver : float or None
        Boundary elements with measure below ``sliver * h_e**dim`` are
        rejected (only when ``alpha`` is given). ``None`` disables it.
    qhull_options : str, optional
        Passed to ``scipy.spatial.Delaunay`` (implies the Qhull backend).
    incremental : bool
        Build Qhull's triangulation in incremental mode, so that
        :meth:`add_points` can insert a few nodes without a new tessellation
        from scratch (measured on 3,000 nodes: 1.2 ms instead of 7 ms). With
        the Triangle backend :meth:`add_points` triangulates anew (1.6 ms).
    delaunay : {"auto", "qhull", "triangle"}
        Delaunay backend (:data:`DELAUNAY_BACKENDS`); the one used is
        :attr:`backend`.
    solid : callable, optional
        ``points (M, dim) -> bool mask`` of points inside solid bodies
        (obstacles): elements whose centroid it flags are rejected, as they
        span a solid, not fluid.
    keep : callable, optional
        ``keep(tess, kept) -> mask``: a further rule on the alpha-shape, called
        after the alpha and solid tests with the mask of kept elements; the
        elements it returns False for are dropped (e.g. the flow solver's
        contact rule, :mod:`mfem_py.flow.contact`), and those it returns True
        for are kept if they are valid elements (finite circumsphere, positive
        measure, a non-wall node, not in a solid; the level-set filter,
        :mod:`mfem_py.flow.levelset`).
    validate : bool
        Check for bit-identical duplicate nodes and flat clouds before calling
        Qhull. Callers that guarantee neither (the flow solver merges nodes
        closer than a tolerance, see :attr:`min_edge`) may skip it; nodes that
        Qhull leaves out are reported either way.

    Raises
    ------
    ValueError
        Bad coordinates (NaN/inf, wrong shape), duplicate nodes, too few
        nodes, a flat (collinear/coplanar) cloud, ``alpha <= 0``, ``h <= 0``,
        nodes that Qhull leaves out as coincident.

    Notes
    -----
    Elements are numbered ``0 .. n_elements-1``; connectivity is stored in
    CSR form (:attr:`element_ptr`, :attr:`element_node_index`, local nodes
    sorted by global index), and each element's non-flat sub-simplices in
    (:attr:`element_simplex_ptr`, :attr:`element_simplex_index`).
    """

    def __init__(self, points, alpha=None, h=None, is_wall=None, delta=DELTA,
                 sliver=0.01, qhull_options=None, incremental=False, validate=True, merge="nodes",
                 delaunay="auto", solid=None, keep=None, _delaunay=None, _insert_time=0.0,
                 _shift=None):
        p = as_points(points)
        self.points = p
        self.dim = p.shape[1]
        # Every geometric test runs on coordinates relative to the lower corner of
        # the bounding box: in absolute coordinates far from the origin (a tank at
        # real-world coordinates) Qhull and the sphere comparisons lose the digits
        # of the offset and called nodes 0.05 apart coincident (offset 1e6). The
        # corner rather than the centre: a cloud whose corner is the origin (the
        # usual case) is then tessellated bit for bit as without the shift.
        #: Lower corner of the bounding box, subtracted before every geometric computation.
        self.shift = p.min(axis=0) if _shift is None else _shift
        self._local = p - self.shift
        h = self._set_parameters(alpha, h, is_wall, delta, merge, sliver, solid)
        self._keep = keep
        if validate:
            self._validate_cloud()
        self._set_backend(delaunay, qhull_options, _delaunay is not None)
        t0 = time.perf_counter()
        if _delaunay is not None:
            t0 -= _insert_time  # from add_points: Qhull's incremental insertion, already done
        self._triangulate(_delaunay, incremental)
        t1 = time.perf_counter()

        self._simplex_geometry(h)
        self.simplex_element = self._merge()
        self._build_elements()
        t2 = time.perf_counter()
        self._alpha_shape()
        t3 = time.perf_counter()
        #: Wall seconds per stage: ``delaunay``, ``merge`` (EDT incl. circumspheres), ``alpha``.
        self.timings = {"delaunay": t1 - t0, "merge": t2 - t1, "alpha": t3 - t2}

    def _set_parameters(self, alpha, h, is_wall, delta, merge, sliver, solid):
        """Check and store the constructor's parameters; return ``h`` as an array (or ``None``)."""
        n, d = self.points.shape
        if n < d + 1:
            raise ValueError(f"need at least {d + 1} nodes for a {d}-D tessellation, got {n}")
        if alpha is not None:
            check_positive(alpha, "alpha")
            if h is None:
                raise ValueError("h (node spacing) is required when alpha is given")
        if h is not None:
            check_positive(h, "h")
            h = np.asarray(h, dtype=float)
            if h.ndim == 1 and h.shape != (n,):
                raise ValueError(f"per-node h must have shape ({n},), got {h.shape}")
            if h.ndim > 1:
                raise ValueError("h must be a scalar or an (N,) array")
        check_positive(delta, "delta")
        if is_wall is None:
            is_wall = np.zeros(n, dtype=bool)
        is_wall = np.asarray(is_wall, dtype=bool)
        if is_wall.shape != (n,):
            raise ValueError(f"is_wall must have shape ({n},), got {is_wall.shape}")
        self.is_wall = is_wall
        self.alpha = alpha
        self.delta = delta
        if merge not in ("nodes", "centres"):
            raise ValueError(f"merge must be 'nodes' or 'centres', got {merge!r}")
        self.merge = merge
        self.sliver = sliver
        self._solid = solid
        self._h_in = h
        return h

    def _validate_cloud(self):
        """Reject bit-identical duplicate nodes and a flat (collinear / coplanar) cloud."""
        p, pl = self.points, self._local
        n, d = p.shape
        dup = find_duplicates(p)
        if len(dup):
            raise CoincidentNodesError(
                f"{len(dup)} duplicate node pair(s), first {dup[:5].tolist()}; "
                "merge coincident nodes before tessellating")
        sv = np.linalg.svd((pl - pl.mean(axis=0))[:: max(1, n // 20000)], compute_uv=False)
        if sv[-1] <= 1e-12 * sv[0]:
            what = "collinear" if d == 2 else "coplanar"
            raise ValueError(f"all nodes are {what} (flat {d}-D cloud): cannot tessellate")

    def _set_backend(self, delaunay, qhull_options, inserted):
        """Set :attr:`backend`: Qhull after add_points and for ``qhull_options`` with "auto"."""
        if inserted:
            backend = "qhull"
        elif qhull_options is not None and delaunay == "auto":
            backend = "qhull"
        else:
            backend = delaunay_backend(self.dim, delaunay)
        if backend == "triangle" and qhull_options is not None:
            raise ValueError("qhull_options given with the 'triangle' Delaunay backend")
        #: Delaunay backend used: ``"qhull"`` or ``"triangle"``.
        self.backend = backend
        self._qhull_options = qhull_options

    def _triangulate(self, tri, incremental):
        """Set :attr:`simplices` and :attr:`neighbors`; nodes left out by the backend coincide."""
        pl = self._local
        inserted = tri is not None
        if tri is None and self.backend == "qhull":
            try:
                tri = Delaunay(pl, qhull_options=self._qhull_options, incremental=incremental)
            except QhullError as err:
                first = str(err).strip().splitlines()[0] if str(err).strip() else "Qhull error"
                raise ValueError(f"Delaunay tessellation failed (degenerate cloud?): {first}") \
                    from None
        if tri is not None:
            if len(tri.coplanar):
                lost = tri.coplanar[:, 0]
                raise CoincidentNodesError(
                    f"{len(lost)} node(s) coincide with others within round-off and were left "
                    f"out by Qhull (first {lost[:5].tolist()}); merge them before tessellating")
            self.simplices = np.ascontiguousarray(tri.simplices, dtype=np.int64)
            self.neighbors = np.ascontiguousarray(tri.neighbors, dtype=np.int64)
        else:
            self.simplices, self.neighbors = _triangle_delaunay(pl)
            used = np.zeros(len(pl), bool)
            used[self.simplices.ravel()] = True
            if not used.all():
                lost = np.flatnonzero(~used)
                raise CoincidentNodesError(
                    f"{len(lost)} node(s) coincide with others and were left out by Triangle "
                    f"(first {lost[:5].tolist()}); merge them before tessellating")
        self._incremental = incremental or inserted
        #: Qhull's ``scipy.spatial.Delaunay`` object (``None`` with the Triangle
        #: backend, and after :meth:`add_points` has taken it over). It holds the
        #: points relative to the bounding box's lower corner (``points - shift``): use
        #: :meth:`find_simplex`, which shifts its input the same way.
        self.delaunay = tri
        self._trifinder = None

    def _simplex_geometry(self, h):
        """Per simplex: measure, flatness, circumsphere, sliver mask and merge tolerance."""
        d = self.dim
        verts = self._local[self.simplices]
        lmax, lmin, elen = _edge_lengths(verts, h is None)
        self._lmax = lmax
        self._set_spacing(h, lmin, elen)
        vol = simplex_measure(verts)
        self.simplex_volume = vol
        self.flat = vol <= FLAT_TOL * lmax ** d
        centre = np.full((len(vol), d), np.nan)
        radius = np.full(len(vol), np.nan)
        ok = ~self.flat
        centre[ok], radius[ok] = circumspheres(verts[ok])
        self._centre = centre
        self._radius = radius
        with np.errstate(invalid="ignore"):
            # 3-D: against R, so that boxes up to aspect ratio 11 are not slivers; 2-D:
            # against the longest edge (with R, the a/40 dam-break front led by 0.380
            # instead of 0.338: needles next to the free surface counted as robust)
            self._sliver = ~self.flat & ~(vol > SLIVER_Q * (radius if d == 3 else lmax) ** d)
        tol = self.delta * np.minimum(self._node_h[self.simplices].mean(axis=1),
                                      EDGE_FACTOR * np.sqrt(lmin))
        self._tol = tol

    def _set_spacing(self, h, lmin, elen):
        """Set :attr:`min_edge` and :attr:`h` (default: the median Delaunay edge length)."""
        #: Shortest Delaunay edge: the closest pair of nodes is always joined by
        #: a Delaunay edge, so this is the smallest node distance.
        self.min_edge = float(np.sqrt(lmin.min()))
        if h is None:
            h = float(np.sqrt(np.median(np.concatenate(elen))))
        if self.backend == "triangle":
            # Triangle's exact predicates keep nodes that coincide within round-off
            # (Qhull leaves them out): report them the same way.
            h_min = float(np.min(h))
            if self.min_edge <= _ROUNDOFF * h_min:
                raise CoincidentNodesError(
                    f"two nodes are {self.min_edge:.3g} apart (coincident within round-off "
                    f"of the node spacing {h_min:.3g}); merge them before tessellating")
        self.h = h
        node_h = np.broadcast_to(np.asarray(h, float), (len(self.points),))
        self._node_h = node_h

    def add_points(self, new_points, is_wall=None):
        """Tessellation of ``points`` followed by ``new_points``, by incremental Qhull.

        Only for a tessellation built with ``incremental=True`` and a scalar
        ``h``. Qhull's triangulation is handed over to the new object: this one
        keeps its own arrays but can no longer add points (its
        :attr:`delaunay` becomes ``None``). The result is the Delaunay
        tessellation of all nodes (unique up to the triangulation of
        cospherical groups, which the EDT merges anyway), followed by the same
        EDT merge and alpha-shape as the constructor.

        Parameters
        ----------
        new_points : array_like, shape (M, dim)
        is_wall : array_like of bool, shape (M,), optional
            Wall flags of the new nodes (default: fluid).
        """
        tri = self.delaunay
        if not self._incremental or (tri is None and self.backend == "qhull"):
            raise ValueError("add_points needs a tessellation built with incremental=True "
                             "(and not already extended)")
        if np.ndim(self._h_in) != 0:
            raise ValueError("add_points needs a scalar h")
        q = as_points(new_points, "new_points")
        if q.shape[1] != self.dim:
            raise ValueError(f"new_points must be {self.dim}-D, got shape {q.shape}")
        w = np.zeros(len(q), bool) if is_wall is None else np.asarray(is_wall, bool)
        if w.shape != (len(q),):
            raise ValueError(f"is_wall must have shape ({len(q)},), got {w.shape}")
        if self.backend == "triangle":  # Triangle is fast enough to start afresh
            return Tessellation(np.vstack([self.points, q]), alpha=self.alpha, h=self._h_in,
                                is_wall=np.r_[self.is_wall, w], delta=self.delta,
                                sliver=self.sliver, incremental=True, validate=False,
                                delaunay="triangle", solid=self._solid, keep=self._keep,
                                merge=self.merge)
        t0 = time.perf_counter()
        try:
            tri.add_points(q - self.shift)  # the frame Qhull holds
        except QhullError as err:
            first = str(err).strip().splitlines()[0] if str(err).strip() else "Qhull error"
            raise ValueError(f"incremental Delaunay insertion failed: {first}") from None
        dt = time.perf_counter() - t0
        self.delaunay = None
        return Tessellation(np.vstack([self.points, q]), alpha=self.alpha, h=self._h_in,
                            is_wall=np.r_[self.is_wall, w], delta=self.delta,
                            sliver=self.sliver, validate=False, _delaunay=tri, _insert_time=dt,
                            _shift=self.shift, solid=self._solid, keep=self._keep,
                            merge=self.merge)

    # ------------------------------------------------------------------ EDT
    def _merge(self):
        """Label each simplex with its EDT element (group) index, compact ``0..E-1``.

        Also sets :attr:`n_flat_unassigned`, :attr:`n_split_groups` and the mask
        ``_core`` of the simplices whose circumspheres define their element's.
        """
        self.n_split_groups = 0
        if self.merge == "centres":
            label = self._merge_centres()
            self._core = ~self.flat
        else:
            label = self._merge_nodes()
        # compact relabelling 0..E-1 (O(N); np.unique's hash path was 17 s at 2e6)
        used = np.zeros(int(label.max()) + 1, bool)
        used[label] = True
        return (np.cumsum(used) - 1)[label].astype(np.int64)

    def _merge_centres(self):
        """The rule before the node-to-sphere one (kept for comparison, ``merge="centres"``).

        Non-flat neighbours whose circumcentres and radii agree within the
        tolerance are merged; each flat simplex joins the lowest-index non-flat
        neighbour whose sphere passes through its nodes and never links two
        groups.
        """
        S = len(self.simplices)
        nb = self.neighbors
        flat = self.flat
        c, r, tol = self._centre, self._radius, self._tol
        s_idx = np.repeat(np.arange(S), nb.shape[1])
        t_idx = nb.ravel()
        m = (t_idx > s_idx)
        s_idx, t_idx = s_idx[m], t_idx[m]
        m = ~flat[s_idx] & ~flat[t_idx]
        s_idx, t_idx = s_idx[m], t_idx[m]
        ptol = np.minimum(tol[s_idx], tol[t_idx])
        # radii first (cheap, and they rule out almost every pair), then centres
        same = np.abs(r[s_idx] - r[t_idx]) <= ptol
        s_idx, t_idx, ptol = s_idx[same], t_idx[same], ptol[same]
        same = np.linalg.norm(c[s_idx] - c[t_idx], axis=1) <= ptol
        s_idx, t_idx = s_idx[same], t_idx[same]
        if s_idx.size == 0:  # nothing cospherical (a disordered cloud): one group each
            n_comp, label = S, np.arange(S)
            broken = np.zeros(S, bool)
        else:
            # Components of the graph of cospherical pairs, on the simplices in a pair
            # only (the rest are singletons): O(pairs), not O(S), per call.
            inv_nodes, loc = np.unique(np.r_[s_idx, t_idx], return_inverse=True)
            n_sub, sub = _pair_components(loc[:len(s_idx)], loc[len(s_idx):], len(inv_nodes))
            label = np.arange(S) + n_sub  # singletons after the groups
            label[inv_nodes] = sub
            n_comp = S + n_sub
            # Chain check: every member within tolerance of its group's mean centre.
            cnt = np.bincount(sub, minlength=n_sub)
            gc = np.stack([np.bincount(sub, weights=c[inv_nodes, k], minlength=n_sub)
                           for k in range(self.dim)], axis=1) / cnt[:, None]
            dev = np.linalg.norm(c[inv_nodes] - gc[sub], axis=1)
            broken = np.zeros(n_comp, bool)
            broken[:n_sub] = np.bincount(sub, weights=(dev > tol[inv_nodes]), minlength=n_sub) > 0
        if broken.any():
            bad = np.flatnonzero(broken[label] & ~flat)
            logger.info("EDT: %d chained group(s) (%d simplices) exceed the merge tolerance; "
                           "left unmerged", int(broken.sum()), bad.size)
            label = label.copy()
            label[bad] = n_comp + np.arange(bad.size)
            n_comp += bad.size
        # Flat simplices: join the lowest-index non-flat neighbour whose sphere
        # passes through all their nodes (never link two groups).
        fl = np.flatnonzero(flat)
        self.n_flat_unassigned = 0
        if fl.size:
            cand = np.sort(nb[fl], axis=1)  # ascending; -1 first
            assigned = np.full(fl.size, -1)
            fverts = self._local[self.simplices[fl]]
            for k in range(cand.shape[1]):
                t = cand[:, k]
                use = (assigned < 0) & (t >= 0)
                use[use] &= ~flat[t[use]]
                if not use.any():
                    continue
                tt = t[use]
                dist = np.linalg.norm(fverts[use] - c[tt][:, None, :], axis=2)
                fits = np.all(np.abs(dist - r[tt][:, None]) <= tol[tt][:, None], axis=1)
                ii = np.flatnonzero(use)[fits]
                assigned[ii] = tt[fits]
            label = label.copy()
            ok = assigned >= 0
            label[fl[ok]] = label[assigned[ok]]
            if (~ok).any():
                # Only possible on degenerate hulls; such a flat simplex becomes a
                # zero-measure element that the alpha-shape never keeps.
                self.n_flat_unassigned = int((~ok).sum())
                logger.info("EDT: %d flat simplices have no cospherical non-flat neighbour; "
                               "kept as zero-measure elements (never in the alpha-shape)",
                               self.n_flat_unassigned)
        return label

    def _merge_nodes(self):
        """Node-to-sphere grouping (the default ``merge="nodes"``).

        1. :func:`_core_groups`: robust simplices that fit each other's spheres;
        2. :func:`_attach`: robust simplices left alone join a core group of
           several, then slivers and flat simplices join any group, and link
           two whose spheres agree; left-over slivers group where their spheres
           agree (:func:`_sliver_groups`), else are elements of their own;
        3. :meth:`_split_bad_groups`, :meth:`_leftover_flats`.
        """
        S, d1 = self.simplices.shape
        flat, c, r, tol = self.flat, self._centre, self._radius, self._tol
        robust = ~flat & ~self._sliver
        pl, simp = self._local, self.simplices
        nb = self.neighbors
        adj = _adjacent_pairs(nb)
        label, gc, gr = _core_groups(pl, simp, nb, robust, c, r, tol, adj=adj)
        # 1. robust simplices left alone join a neighbouring group of several whose
        # (averaged, better conditioned) sphere fits their nodes
        size = np.bincount(label[robust], minlength=len(gr))
        alone = robust.copy()
        alone[robust] = size[label[robust]] == 1
        before = label.copy()
        label, edges = _attach(pl, simp, nb, label, gc, gr, tol, alone, size > 1)
        # the simplices whose spheres define their group's (those that joined one
        # were only checked against it)
        core = robust & (label == before)
        # 2. slivers and flat simplices join any group whose sphere fits their nodes
        label, more = _attach(pl, simp, nb, label, gc, gr, tol, label < 0,
                              np.ones(len(gr), bool))
        edges = np.r_[edges, more]
        # 3. left-over slivers: groups of their own (see _sliver_groups)
        rest = (label < 0) & ~flat
        if rest.any():
            lab_s, sc, sr = _sliver_groups(pl, simp, nb, rest, c, r, tol, self._lmax, adj)
            label[rest] = len(gr) + lab_s[rest]
            gc, gr = np.r_[gc, sc], np.r_[gr, sr]
            core[rest] = True
        n_groups = len(gr)
        if len(edges):  # sub-groups linked through a simplex on both their spheres
            _, glab = _pair_components(edges[:, 0], edges[:, 1], n_groups)
            assigned = label >= 0
            label[assigned] = glab[label[assigned]]
            n_groups = int(glab.max()) + 1
        self._core = core
        label = self._split_bad_groups(label)
        return self._leftover_flats(label)

    def _leftover_flats(self, label):
        """Flat simplices in no group (``label < 0``) become zero-measure elements of
        their own; the alpha-shape keeps one when all its neighbours are kept, so
        that it punches no hole (:meth:`_alpha_shape`). (A cocircular face square
        between tetrahedra of different spheres: joining one of them, as the
        previous rule did, left a zero-thickness fin that folds the element's
        surface over itself.)"""
        left = np.flatnonzero(label < 0)
        self.n_flat_unassigned = int(left.size)
        if left.size:
            logger.info("EDT: %d flat simplices have no cospherical neighbour; kept as "
                        "zero-measure elements", left.size)
            label[left] = label.max() + 1 + np.arange(left.size)
        return label

    def _split_bad_groups(self, label):
        """Split every group that is not a valid element (:func:`_bad_group_surfaces`)
        into its simplices (a safety net, logged); its flat simplices are left to
        :meth:`_leftover_flats`."""
        bad = _bad_group_surfaces(self._local, self.simplices, self.neighbors, label,
                                  self.flat, self._tol)
        if not bad.size:
            return label
        self.n_split_groups = int(bad.size)
        members = np.flatnonzero(np.isin(label, bad))
        logger.info("EDT: %d merged group(s) (%d simplices) not convex or without a "
                       "closed surface; split into their simplices", bad.size, members.size)
        label = label.copy()
        self._core[members] = ~self.flat[members]
        solid, fl = members[~self.flat[members]], members[self.flat[members]]
        label[solid] = label.max() + 1 + np.arange(solid.size)
        label[fl] = -1                                   # see _leftover_flats
        return label

    def _build_elements(self):
        S, d1 = self.simplices.shape
        n = len(self.points)
        lab = self.simplex_element
        E = int(lab.max()) + 1
        self.n_elements = E
        keys = _sorted_unique((lab[:, None] * n + self.simplices).ravel())
        elem = keys // n
        self.element_node_index = keys - elem * n
        self.element_ptr = np.r_[0, np.cumsum(np.bincount(elem, minlength=E))]
        self.element_size = np.diff(self.element_ptr)
        nonflat = np.flatnonzero(~self.flat)
        ptr, order = _csr_groups(lab[nonflat], E)
        self.element_simplex_ptr = ptr
        self.element_simplex_index = nonflat[order]
        # all members, flat ones too: "flat" is relative (1e-10), and at round-off
        # jitter their volumes are what makes the measures sum to the hull's; 3-D
        # polyhedra: the volume of their integration cells (polytope_cells)
        self.element_measure = np.bincount(lab, weights=self.simplex_volume, minlength=E)
        self._coned = np.zeros(E, bool)
        if self.dim == 3:
            poly = self.element_size > d1
            if poly.any():
                owner, verts = self._cone_cells(poly, local=True)
                cones = np.bincount(owner, weights=simplex_measure(verts), minlength=E)
                sub = self.element_measure
                sliver = np.zeros(E, bool)
                thin = nonflat[self._sliver[nonflat]]
                sliver[lab[thin]] = True
                # Qhull's sub-simplices overlap: their volumes exceed the cones' (a
                # flat fin, whose cones count twice, makes it the other way round)
                self._coned = poly & (sliver | (sub > (1 + 1e-9) * cones))
                self.element_measure = np.where(self._coned, cones, sub)
        # the element's sphere: the mean over the members that define it (the
        # slivers' circumspheres are arbitrary)
        radius, has = self._core_mean(self._radius)
        self.element_circumradius = np.where(has, radius, np.inf)
        self.element_h = np.add.reduceat(self._node_h[self.element_node_index],
                                         self.element_ptr[:-1]) / self.element_size
        self.n_merged = int(np.sum(self.element_size > d1))
        logger.debug("EDT: %d simplices (%d flat) -> %d elements (%d merged)",
                    S, int(self.flat.sum()), E, self.n_merged)

    # ------------------------------------------------------------ alpha-shape
    def _alpha_shape(self):
        E = self.n_elements
        wall_only = np.logical_and.reduceat(self.is_wall[self.element_node_index],
                                            self.element_ptr[:-1])
        valid = np.isfinite(self.element_circumradius) & (self.element_measure > 0) & ~wall_only
        kept = valid.copy()
        if self.alpha is not None:
            kept &= self.element_circumradius < self.alpha * self.element_h
        if self._solid is not None:
            kept[kept] &= ~np.asarray(self._solid(self.element_centroid[kept]), bool)
        if self._keep is not None:
            kept = self._apply_keep(kept, valid)
        if self.alpha is not None and self.sliver is not None:
            # Only elements on the free surface: a sliver between a fluid node
            # and the wall it slides along is what keeps the node off the wall.
            s, k = self._boundary_sk(kept)
            d1 = self.dim + 1
            local = np.array([[j for j in range(d1) if j != i] for i in range(d1)])
            fac = self.simplices[s[:, None], local[k]]
            free = ~np.all(self.is_wall[fac], axis=1)
            touches = np.zeros(E, bool)
            touches[self.simplex_element[s[free]]] = True
            sliv = touches & kept & (self.element_measure < self.sliver * self.element_h ** self.dim)
            if sliv.any():
                logger.info("alpha-shape: rejected %d boundary sliver(s)", int(sliv.sum()))
                kept &= ~sliv
        self.kept = self._keep_enclosed_flats(kept)

    def _apply_keep(self, kept, valid):
        """The ``keep`` rule's mask: it drops what it returns False for and may add valid
        elements (finite circumsphere, positive measure, a non-wall node, not in a solid)."""
        out = np.asarray(self._keep(self, kept.copy()), bool)
        added = out & ~kept & valid
        if added.any() and self._solid is not None:
            added[added] &= ~np.asarray(self._solid(self.element_centroid[added]), bool)
        if added.any():
            logger.debug("alpha-shape: the keep rule added %d element(s)", int(added.sum()))
        return (kept & out) | added

    def _keep_enclosed_flats(self, kept):
        """Also keep the zero-measure elements (flat simplices in no group) whose
        neighbours are all kept: they have no quadrature, and dropping them would
        make their facets boundary facets inside the fluid."""
        if not self.n_flat_unassigned:
            return kept
        lab = self.simplex_element
        alone = np.flatnonzero(self.flat & ~np.isfinite(self.element_circumradius[lab]))
        nb = self.neighbors[alone]
        enclosed = np.all((nb >= 0) & kept[lab[np.maximum(nb, 0)]], axis=1)
        kept = kept.copy()
        kept[lab[alone[enclosed]]] = True
        return kept

    def _boundary_sk(self, kept):
        lab = self.simplex_element
        nb = self.neighbors
        own = kept[lab][:, None]
        nb_lab = np.where(nb >= 0, lab[np.maximum(nb, 0)], -1)
        nb_kept = (nb >= 0) & kept[np.maximum(nb_lab, 0)] & (nb_lab >= 0)
        bnd = own & (~nb_kept) & (nb_lab != lab[:, None])
        return np.nonzero(bnd)

    # ------------------------------------------------------------ derived data
    def find_simplex(self, x):
        """Index of the Delaunay simplex containing each point of ``x`` (``-1`` outside).

        Qhull's ``find_simplex`` when this tessellation holds Qhull's object,
        otherwise (Triangle backend, 2-D) matplotlib's trapezoid-map search on
        :attr:`simplices`.
        """
        x = as_points(x, "x", dims=(self.dim,)) - self.shift  # the frame Qhull holds
        if self.delaunay is not None:
            return self.delaunay.find_simplex(x)
        if self.dim != 2:
            raise ValueError("find_simplex: the Qhull object was handed over by add_points")
        if self._trifinder is None:
            from matplotlib.tri import Triangulation
            tri = Triangulation(self._local[:, 0], self._local[:, 1], self.simplices)
            self._trifinder = tri.get_trifinder()
        return np.asarray(self._trifinder(x[:, 0], x[:, 1]), dtype=np.int64)

    @cached_property
    def boundary_facets(self):
        """Facets of exactly one kept element, ``(F, dim)`` node indices."""
        s, k = self._boundary_sk(self.kept)
        d1 = self.dim + 1
        local = np.array([[j for j in range(d1) if j != i] for i in range(d1)])
        return self.simplices[s[:, None], local[k]]

    @cached_property
    def boundary_facet_element(self):
        """Kept element owning each boundary facet, ``(F,)``."""
        s, _ = self._boundary_sk(self.kept)
        return self.simplex_element[s]

    @cached_property
    def boundary_nodes(self):
        """Indices of the nodes on the alpha-shape boundary."""
        return _sorted_unique(self.boundary_facets.ravel())

    @cached_property
    def free_surface(self):
        """Boolean mask of free-surface nodes: boundary nodes that are not wall nodes."""
        m = np.zeros(len(self.points), bool)
        m[self.boundary_nodes] = True
        return m & ~self.is_wall

    @cached_property
    def free_surface_facets(self):
        """Boundary facets with at least one non-wall node, ``(F, dim)``."""
        f = self.boundary_facets
        return f[~np.all(self.is_wall[f], axis=1)]

    def contact_nodes(self, up=None, wall_normal=None):
        """Boolean mask of wall nodes where the free surface meets a wall (the contact line).

        A wall node is a contact node if it lies on a free-surface facet
        (a boundary facet with a non-wall node). With ``up`` (the upward unit
        vector, ``-g/|g|``) two kinds are excluded:

        * wall nodes above every fluid node of those facets (dry wall nodes
          reached only by an alpha-shape corner element);
        * with ``wall_normal`` (``(N, dim)``), wall nodes of floors, whose
          normal is within 60° of ``up``: under a thin front the floor must
          carry pressure, or the front falls through it.

        Pressure-Dirichlet nodes of a flow are ``free_surface | contact_nodes(...)``.
        """
        f = self.free_surface_facets
        m = np.zeros(len(self.points), bool)
        if up is None:
            m[f.ravel()] = True
            return m & self.is_wall
        up = np.asarray(up, float)
        z = self._local @ up
        # lowest fluid node of each free-surface facet
        zf = np.where(self.is_wall[f], np.inf, z[f]).min(axis=1)
        wet = self.is_wall[f] & (z[f] <= zf[:, None] + 1e-9 * np.mean(self.element_h))
        m[f[wet]] = True
        if wall_normal is not None:
            m &= ~is_floor(wall_normal, up)
        return m

    @cached_property
    def in_kept(self):
        """Boolean mask of nodes that belong to at least one kept element."""
        m = np.zeros(len(self.points), bool)
        ke = np.repeat(self.kept, self.element_size)
        m[self.element_node_index[ke]] = True
        return m

    @cached_property
    def isolated(self):
        """Boolean mask of non-wall nodes in no kept element (they fall freely)."""
        return ~self.in_kept & ~self.is_wall

    @property
    def volume(self):
        """Measure (area/volume, m^dim) of the kept elements."""
        return float(self.element_measure[self.kept].sum())

    def element_nodes(self, e):
        """Global node indices of element ``e`` (sorted)."""
        return self.element_node_index[self.element_ptr[e]:self.element_ptr[e + 1]]

    def element_simplices(self, e):
        """Indices (into :attr:`simplices`) of the non-flat sub-simplices of element ``e``."""
        return self.element_simplex_index[self.element_simplex_ptr[e]:self.element_simplex_ptr[e + 1]]

    @cached_property
    def simplex_local_nodes(self):
        """``(S, dim+1)``: position of each simplex node within its element's node list."""
        n = len(self.points)
        lab = self.simplex_element
        elem_of_entry = np.repeat(np.arange(self.n_elements), self.element_size)
        sorted_keys = elem_of_entry * n + self.element_node_index
        q = lab[:, None] * n + self.simplices
        pos = np.searchsorted(sorted_keys, q)
        return pos - self.element_ptr[lab][:, None]

    @cached_property
    def element_surface(self):
        """``(facets, owner)``: boundary facets of every EDT element (kept or not).

        ``facets`` is ``(F, dim)`` local node indices (into the element's node
        list), ``owner`` is ``(F,)``, sorted by owner. For a polyhedron with
        ``m`` nodes these are the ``2m - 4`` triangles of its hull.
        """
        lab = self.simplex_element
        nb = self.neighbors
        nb_lab = np.where(nb >= 0, lab[np.maximum(nb, 0)], -1)
        s, k = np.nonzero(nb_lab != lab[:, None])
        d1 = self.dim + 1
        local = np.array([[j for j in range(d1) if j != i] for i in range(d1)])
        loc = self.simplex_local_nodes
        facets = loc[s[:, None], local[k]]
        owner = lab[s]
        order = np.argsort(owner, kind="stable")
        return facets[order], owner[order]

    def _core_mean(self, values):
        """Per element, the mean of ``values`` (one row per simplex) over the members that
        define its sphere (the slivers' spheres are arbitrary), and whether it has any."""
        core = np.flatnonzero(self._core)
        lab = self.simplex_element[core]
        cnt = np.bincount(lab, minlength=self.n_elements)
        v = values[core].reshape(len(core), -1)
        sums = np.column_stack([np.bincount(lab, weights=v[:, k], minlength=self.n_elements)
                                for k in range(v.shape[1])])
        mean = sums / np.maximum(cnt, 1)[:, None]
        return (mean[:, 0] if values.ndim == 1 else mean), cnt > 0

    @cached_property
    def element_circumcentre(self):
        """Centre of each element's circumsphere, ``(E, dim)`` (NaN where it has none):
        the mean over the members that define it, as for :attr:`element_circumradius`."""
        centre, has = self._core_mean(self._centre)
        return np.where(has[:, None], centre, np.nan) + self.shift

    @cached_property
    def element_centroid(self):
        """Mean of each element's node coordinates, ``(E, dim)``."""
        sums = np.add.reduceat(self.points[self.element_node_index], self.element_ptr[:-1])
        return sums / self.element_size[:, None]

    def polygons(self, kept_only=True):
        """2-D elements as node lists ordered counter-clockwise (for output/plots).

        Returns
        -------
        list of ndarray
            One ``(m, )`` node array per (kept) element, grouped by ``m``.
        """
        if self.dim != 2:
            raise ValueError("polygons() is for 2-D tessellations")
        elems = np.flatnonzero(self.kept) if kept_only else np.arange(self.n_elements)
        out = []
        for m in np.unique(self.element_size[elems]):
            e = elems[self.element_size[elems] == m]
            nodes = self.element_node_index[self.element_ptr[e][:, None] + np.arange(m)]
            rel = self.points[nodes] - self.element_centroid[e][:, None, :]
            order = np.argsort(np.arctan2(rel[..., 1], rel[..., 0]), axis=1)
            out.extend(np.take_along_axis(nodes, order, axis=1))
        return out

    @cached_property
    def polytope_cells(self):
        """Integration cells of the kept polygons / polyhedra (elements of more than
        ``dim + 1`` nodes): ``(element (nc,), vertices (nc, dim + 1, dim))``, sorted by element.

        The element's non-flat Delaunay sub-simplices, except for a 3-D
        polyhedron that contains a sliver (relative measure below
        :data:`SLIVER_Q`) or whose sub-simplices overlap: there the cones from
        its node centroid over its surface triangles. The faces of a merged
        near-cospherical polyhedron are not quite planar, and within that
        distance of a face its Laplace functions change by O(1) (from the
        face's own 2-D functions to those of its two triangles); a sliver lies
        entirely in that layer, so quadrature points in it see gradients of
        order 1/thickness (3-D Poisson at 1e-7 h jitter, n = 12: L2 error 0.354
        with the sub-simplices, 2.557e-3 with the cones, 2.556e-3 on the exact
        lattice). Qhull's triangulation of a group at round-off jitter may
        overlap itself (11^3 lattice at 1e-11 h: sub-simplex volumes summing to
        1.00025 of the cube's); the cones use only the group's surface. Cones
        everywhere were worse (1e-1 h jitter: L2 1.37e-2 against 1.19e-2, 649
        CG iterations against 35): their quadrature points crowd the faces.
        """
        d = self.dim
        poly = self.kept & (self.element_size > d + 1)
        ks = self.kept_simplices
        el = self.simplex_element[ks]
        sub = poly & ~self._coned
        ks, el = ks[sub[el]], el[sub[el]]
        verts = self.points[self.simplices[ks]]
        if self._coned.any():
            co, cv = self._cone_cells(poly & self._coned)
            el, verts = np.r_[el, co], np.concatenate([verts, cv])
        order = np.argsort(el, kind="stable")
        return el[order], verts[order]

    def _cone_cells(self, mask, local=False):
        """Cones ``(owner, vertices (nc, 4, 3))`` from the node centroid of each element in
        ``mask`` over its surface triangles (local coordinates if ``local``)."""
        facets, owner = self.element_surface
        sel = mask[owner]
        fo = owner[sel]
        pts = self._local if local else self.points
        corners = pts[self.element_node_index[self.element_ptr[fo][:, None] + facets[sel]]]
        cen = self.element_centroid - (self.shift if local else 0.0)
        return fo, np.concatenate([cen[fo][:, None, :], corners], axis=1)

    @cached_property
    def kept_simplices(self):
        """Indices of the non-flat simplices of kept elements."""
        return np.flatnonzero(~self.flat & self.kept[self.simplex_element])

    def faces(self):
        """Faces between kept elements and of the boundary, identified by sorted node sets.

        Returns
        -------
        list of tuple
            ``(nodes, element_a, element_b)`` with ``element_b = -1`` on the
            boundary. Coplanar facets between the same pair of elements (e.g.
            the two triangles of a cube's square face) form one face. Not for
            hot paths.
        """
        lab = self.simplex_element
        nb = self.neighbors
        d1 = self.dim + 1
        local = np.array([[j for j in range(d1) if j != i] for i in range(d1)])
        s, k = np.nonzero(np.broadcast_to(self.kept[lab][:, None], nb.shape))
        nb_lab = np.where(nb[s, k] >= 0, lab[np.maximum(nb[s, k], 0)], -1)
        a = lab[s]
        inner = nb_lab != a
        s, k, a, b = s[inner], k[inner], a[inner], nb_lab[inner]
        b = np.where((b >= 0) & self.kept[np.maximum(b, 0)], b, -1)
        fac = self.simplices[s[:, None], local[k]]
        pts = self.points
        # Outward unit normal of each facet, to split boundary facets by plane.
        if self.dim == 2:
            t = pts[fac[:, 1]] - pts[fac[:, 0]]
            nrm = np.c_[t[:, 1], -t[:, 0]]
        else:
            nrm = np.cross(pts[fac[:, 1]] - pts[fac[:, 0]], pts[fac[:, 2]] - pts[fac[:, 0]])
        nrm /= np.linalg.norm(nrm, axis=1)[:, None]
        # Orient by the element centroid: a flat simplex has no opposite-vertex side.
        opp = self.element_centroid[a] - pts[fac[:, 0]]
        nrm *= -np.sign(np.einsum("nd,nd->n", nrm, opp))[:, None]
        key_plane = np.round(nrm, 6)
        out = {}
        for f, ea, eb, kp in zip(fac, a, b, map(tuple, key_plane)):
            if eb >= 0:
                key = (min(ea, eb), max(ea, eb))
            else:
                key = (ea, -1, kp)
            out.setdefault(key, set()).update(f.tolist())
        faces = []
        for key, nodes in out.items():
            faces.append((tuple(sorted(nodes)), int(key[0]), int(key[1])))
        return faces
