"""Node management of a flow: merging close nodes and inserting nodes into large elements."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["merge_close", "insertion_sites", "inserted_state"]


def merge_close(state, radius):
    """Merge node pairs closer than ``radius``; returns ``(state, n_merged)``.

    In each pair the wall node is kept (else the first); the kept node takes
    the pair's mean velocity and pressure, and a kept fluid node the mean
    position. A node takes part in at most one merge per call (pairs are
    taken in order, the rest on a later call), so every merge is between
    exactly two nodes. Used for nodes that coincide (``merge_tol * h``) and
    for close-pair removal (``remove_gamma * h``), where a fluid node that
    close to a wall node is thereby removed.
    """
    pairs = cKDTree(state.x).query_pairs(radius, output_type="ndarray")
    if len(pairs) == 0:
        return state, 0
    s = state
    i, j = pairs[:, 0], pairs[:, 1]
    swap = s.is_wall[j] & ~s.is_wall[i]
    i, j = np.where(swap, j, i), np.where(swap, i, j)
    # disjoint pairs: the first pair of each node wins
    order = np.argsort(np.minimum(i, j), kind="stable")
    i, j = i[order], j[order]
    used = np.zeros(len(s.ids), bool)
    keep = np.zeros(len(i), bool)
    for k in range(len(i)):  # a handful of pairs per call
        if not (used[i[k]] or used[j[k]]):
            keep[k] = used[i[k]] = used[j[k]] = True
    i, j = i[keep], j[keep]
    fl = ~s.is_wall[i]
    s.x[i[fl]] = 0.5 * (s.x[i[fl]] + s.x[j[fl]])
    s.v[i] = 0.5 * (s.v[i] + s.v[j])
    s.p[i] = 0.5 * (s.p[i] + s.p[j])
    drop = np.zeros(len(s.ids), bool)
    drop[j] = True
    return s.subset(~drop), int(drop.sum())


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
