"""Node management of a flow: merging close nodes and inserting nodes into large elements."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["merge_coincident", "remove_close", "insertion_sites", "inserted_state"]


def merge_coincident(state, radius):
    """Merge node pairs closer than ``radius``; returns ``(state, n_merged)``.

    The first node of each pair is kept (a wall node if either is one) with
    the pair's mean velocity and pressure (and mean position for fluid).
    """
    pairs = cKDTree(state.x).query_pairs(radius, output_type="ndarray")
    if len(pairs) == 0:
        return state, 0
    s = state
    i, j = pairs[:, 0], pairs[:, 1]
    swap = s.is_wall[j] & ~s.is_wall[i]
    i, j = np.where(swap, j, i), np.where(swap, i, j)
    drop = np.zeros(len(s.ids), bool)
    drop[j] = True
    keep_i = ~drop[i]
    i, j = i[keep_i], j[keep_i]
    fl = ~s.is_wall[i]
    s.x[i[fl]] = 0.5 * (s.x[i[fl]] + s.x[j[fl]])
    s.v[i] = 0.5 * (s.v[i] + s.v[j])
    s.p[i] = 0.5 * (s.p[i] + s.p[j])
    return s.subset(~drop), int(drop.sum())


def remove_close(state, radius):
    """Merge fluid pairs closer than ``radius`` and drop fluid nodes that close to a wall node.

    Only pairs whose nodes are in no other pair merge (the rest on a later
    step). Returns ``(state, n_removed)``.
    """
    s = state
    pairs = cKDTree(s.x).query_pairs(radius, output_type="ndarray")
    if len(pairs) == 0:
        return s, 0
    i, j = pairs[:, 0], pairs[:, 1]
    wi, wj = s.is_wall[i], s.is_wall[j]
    drop = np.zeros(len(s.ids), bool)
    drop[np.r_[j[wi & ~wj], i[~wi & wj]]] = True  # fluid node next to a wall node
    ff = ~wi & ~wj
    i, j = i[ff], j[ff]
    ok = ~drop[i] & ~drop[j]
    i, j = i[ok], j[ok]
    cnt = np.bincount(np.r_[i, j], minlength=len(s.ids))
    single = (cnt[i] == 1) & (cnt[j] == 1)
    i, j = i[single], j[single]
    s.x[i] = 0.5 * (s.x[i] + s.x[j])
    s.v[i] = 0.5 * (s.v[i] + s.v[j])
    s.p[i] = 0.5 * (s.p[i] + s.p[j])
    drop[j] = True
    n = int(drop.sum())
    return (s.subset(~drop), n) if n else (s, 0)


def insertion_sites(tess, is_wall, threshold):
    """The kept fluid elements to split: those whose measure per sub-simplex exceeds ``threshold``.

    Measured per sub-simplex so that a lattice square (two half-squares) is
    not "big". Returns ``(xc, groups)`` with the centroids ``(M, dim)`` and,
    per element size, ``(rows, enodes, N)``: the rows of ``xc``, the element
    nodes and their shape-function values at the centroid (the nodal mean
    on a simplex); ``None`` when nothing is to be inserted.
    """
    from ..shape import laplace_shape_2d, laplace_shape_3d

    d = tess.dim
    has_fluid = np.logical_or.reduceat(~is_wall[tess.element_node_index], tess.element_ptr[:-1])
    nsub = np.maximum(np.diff(tess.element_simplex_ptr), 1)
    big = np.flatnonzero(tess.kept & has_fluid & (tess.element_measure / nsub > threshold))
    if big.size == 0:
        return None
    sizes = tess.element_size[big]
    groups, elems, start = [], [], 0
    for m in np.unique(sizes):  # a few element sizes
        e = big[sizes == m]
        elems.append(e)
        enodes = tess.element_node_index[tess.element_ptr[e][:, None] + np.arange(m)]
        xc = tess.element_centroid[e]
        if m == d + 1:
            N = np.full((len(e), m), 1.0 / m)
        elif d == 2:
            N, _ = laplace_shape_2d(xc, tess.points[enodes], owner=np.arange(len(e)))
        else:
            facets, fowner = tess.element_surface
            first = np.searchsorted(fowner, e)
            faces = facets[first[:, None] + np.arange(2 * m - 4)]
            N, _ = laplace_shape_3d(xc, tess.points[enodes], faces, owner=np.arange(len(e)))
        groups.append((np.arange(start, start + len(e)), enodes, N))
        start += len(e)
    return tess.element_centroid[np.concatenate(elems)], groups


def inserted_state(sites, v, p, dt):
    """Positions, velocities and pressures of the nodes inserted at ``sites``.

    ``v`` and ``p`` are interpolated with the element's shape functions at the
    centroid, which then moves with that velocity for ``dt`` (for a simplex,
    exactly to the centroid of the moved nodes).
    """
    xc, groups = sites
    vc = np.empty_like(xc)
    pc = np.empty(len(xc))
    for rows, enodes, N in groups:
        vc[rows] = np.einsum("em,emd->ed", N, v[enodes])
        pc[rows] = np.einsum("em,em->e", N, p[enodes])
    return xc + dt * vc, vc, pc
