"""Node removal and insertion that conserve the fluid's mass.

Every fluid node carries a mass (:mod:`mfem_py.flow.energy`); node management
moves mass between nodes and never creates or destroys it:

* **Merging close pairs** (:func:`merge_close_pairs`): two fluid nodes
  closer than ``γ h`` become one node at their mass-weighted mean position,
  with the pair's mass and momentum (mass-weighted velocity) and the
  mass-weighted pressure. Pairs are mutual nearest neighbours, so no node is
  in two merges at once; passes repeat until no pair is left (each pass merges
  at least the closest pair, which is always mutual).
* **Spreading close pairs** (:func:`spread_close_pairs`): two fluid nodes
  closer than ``γ_s h`` (but not close enough to merge) are pushed apart to
  ``γ_s h`` along the line joining them, about their mass centre; masses,
  velocities and the pair's mass centre (hence the potential energy) stay.
* **Removing nodes pressed into walls** (:func:`remove_near_walls`): a
  fluid node closer than ``γ_w h`` to a wall segment is removed, and its
  mass and momentum go to its nearest fluid neighbours in equal shares.
* **Insertion** (:func:`insertion_masses`): a node inserted at the
  centroid of an element takes, from each node of that element, the mass
  of the lumped volume it takes over: with centroid splitting, the new node's
  lumped volume is ``|e| / (d+1)``, made up of ``N_i(x_c) |e| / (d+1)`` from
  element node ``i``, which gives up that fraction of its lumped volume
  and hence of its mass.

Franci & Cremonesi (2017, *Comput. Part. Mech.* 4:331) show that plain PFEM
removal and insertion change the volume; here they at least keep the mass
exact, so that the energies and the isolated nodes' volume ``m/ρ`` are
honest.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.spatial import cKDTree

logger = logging.getLogger(__name__)

__all__ = ["merge_coincident", "mutual_close_pairs", "merge_close_pairs", "merge_dense",
           "spread_close_pairs", "remove_near_walls",
           "insertion_sites", "inserted_state", "insertion_masses", "inserted_masses"]


def merge_coincident(state, radius):
    """Merge nodes closer than ``radius``: the mass-conserving merge of fluid pairs
    (:func:`merge_close_pairs`), and a fluid node that close to a wall node is
    removed, its mass and momentum given to its fluid neighbours. Returns
    ``(state, n_removed)``."""
    s = state
    weights = s.fluid.astype(float) if s.mass is None else s.mass  # before masses are set: equal
    x, v, p, mass, drop = merge_close_pairs(s.x, s.v, s.p, weights, s.fluid, radius)
    walls = np.flatnonzero(s.is_wall)
    if walls.size:
        d, _ = cKDTree(x[walls]).query(x, distance_upper_bound=radius)
        v, mass, near = remove_near_walls(x, v, mass, s.fluid & ~drop, d, radius)
        drop |= near
    s.x, s.v, s.p = x, v, p
    if s.mass is not None:
        s.mass = mass
    n = int(drop.sum())
    return (s.subset(~drop), n) if n else (s, 0)


def insertion_sites(tess, is_wall, threshold, surface=True, radius=None):
    """The kept fluid elements to split, and where.

    By default (``radius=None``) an element is split at its centroid when its
    measure per sub-simplex exceeds ``threshold`` (measured per sub-simplex so
    that a lattice square, two half-squares, is not "big"). With ``radius``
    (m), Delaunay refinement with the size field ``h`` (Chew's rule): an
    element whose circumradius exceeds ``radius`` is split at its
    circumcentre, the point of the element farthest from every node (its
    circumsphere is empty), so the new node makes no close pair; an element
    that does not contain its circumcentre (an obtuse triangle) is left to
    the element that does. With ``surface=False`` an element with ``dim`` or
    more free-surface nodes is not split: a node inserted there lets the next
    alpha-shape reach further out, so a thinning, breaking layer would gain
    nodes and area. Returns ``(xs, groups)`` with the insertion points
    ``(M, dim)`` and, per element size, ``(rows, enodes, N, measure)``: the
    rows of ``xs``, the element nodes, their shape-function values at the
    point and the element measures; ``None`` when nothing is to be inserted.
    """
    from ..shape import element_shape

    d = tess.dim
    has_fluid = np.logical_or.reduceat(~is_wall[tess.element_node_index], tess.element_ptr[:-1])
    candidates = tess.kept & has_fluid
    if not surface:
        n_fs = np.add.reduceat(tess.free_surface[tess.element_node_index].astype(int),
                               tess.element_ptr[:-1])
        candidates &= n_fs < d
    if radius is None:
        nsub = np.maximum(np.diff(tess.element_simplex_ptr), 1)
        big = np.flatnonzero(candidates & (tess.element_measure / nsub > threshold))
        points = tess.element_centroid
    else:
        big = np.flatnonzero(candidates & (tess.element_circumradius > radius))
        points = tess.element_circumcentre
        big = big[_contains(tess, big, points[big])]
    if big.size == 0:
        return None
    sizes = tess.element_size[big]
    groups, elems, start = [], [], 0
    for m in np.unique(sizes):  # a few element sizes
        e = big[sizes == m]
        elems.append(e)
        if m == d + 1:  # a simplex: barycentric coordinates (the nodal mean at the centroid)
            enodes = tess.element_node_index[tess.element_ptr[e][:, None] + np.arange(m)]
            N = (np.full((len(e), m), 1.0 / m) if radius is None
                 else _barycentric(tess.points[enodes], points[e]))
        else:
            enodes, N, _ = element_shape(tess, e, points[e])
        groups.append((np.arange(start, start + len(e)), enodes, N, tess.element_measure[e]))
        start += len(e)
    return points[np.concatenate(elems)], groups


def _barycentric(verts, x):
    """Barycentric coordinates ``(n, d+1)`` of the points ``x (n, d)`` in the simplices
    ``verts (n, d+1, d)``; NaN in a flat simplex (volume below 1e-12 of its edges')."""
    T = np.swapaxes(verts[:, 1:] - verts[:, :1], 1, 2)
    flat = np.abs(np.linalg.det(T)) <= 1e-12 * np.prod(np.linalg.norm(T, axis=1), axis=1)
    if flat.any():
        T = np.where(flat[:, None, None], np.eye(T.shape[1]), T)
    lam = np.linalg.solve(T, (x - verts[:, 0])[:, :, None])[:, :, 0]
    lam[flat] = np.nan
    return np.c_[1.0 - lam.sum(axis=1), lam]


def _contains(tess, elements, x, tol=1e-9):
    """Whether ``x[k]`` lies in element ``elements[k]`` (in one of its non-flat sub-simplices)."""
    pos = np.full(tess.n_elements, -1)
    pos[elements] = np.arange(len(elements))
    sub = tess.element_simplex_index
    k = pos[tess.simplex_element[sub]]
    sub, k = sub[k >= 0], k[k >= 0]
    lam = _barycentric(tess.points[tess.simplices[sub]], x[k])
    inside = np.all(lam >= -tol, axis=1)
    return np.bincount(k, weights=inside, minlength=len(elements)) > 0


def inserted_state(sites, v, p, dt):
    """Positions, velocities and pressures of the nodes inserted at ``sites``.

    ``v`` and ``p`` are interpolated with the element's shape functions at the
    centroid, which then moves with that velocity for ``dt`` (for a simplex,
    exactly to the centroid of the moved nodes).
    """
    xc, groups = sites
    vc = np.empty_like(xc)
    pc = np.empty(len(xc))
    for rows, enodes, N, _ in groups:
        vc[rows] = np.einsum("em,emd->ed", N, v[enodes])
        pc[rows] = np.einsum("em,em->e", N, p[enodes])
    return xc + dt * vc, vc, pc



def mutual_close_pairs(x, candidates, radius):
    """Disjoint pairs ``(i, j)`` of candidate nodes that are each other's nearest and closer than ``radius``.

    Parameters
    ----------
    x : ndarray, shape (N, dim)
    candidates : ndarray of bool, shape (N,)
    radius : float

    Returns
    -------
    i, j : ndarray of int
        Global indices, ``i < j``.
    """
    idx = np.flatnonzero(candidates)
    empty = np.zeros(0, np.int64)
    if idx.size < 2:
        return empty, empty
    pr = cKDTree(x[idx]).query_pairs(radius, output_type="ndarray")
    if len(pr) == 0:
        return empty, empty
    # each node's nearest neighbour, if closer than radius, is among these pairs
    a, b = np.r_[pr[:, 0], pr[:, 1]], np.r_[pr[:, 1], pr[:, 0]]
    d = np.linalg.norm(x[idx[a]] - x[idx[b]], axis=1)
    order = np.lexsort((d, a))
    first = order[np.r_[True, a[order][1:] != a[order][:-1]]]
    nb = np.full(idx.size, -1)
    nb[a[first]] = b[first]
    k = a[first]
    mutual = (nb[nb[k]] == k) & (k < nb[k])
    return idx[k[mutual]], idx[nb[k][mutual]]


def merge_close_pairs(x, v, p, mass, fluid, radius, passes=None):
    """Merge fluid-node pairs closer than ``radius`` (mass, momentum and position conserved).

    Parameters
    ----------
    x, v : ndarray, shape (N, dim)
    p, mass : ndarray, shape (N,)
    fluid : ndarray of bool, shape (N,)
    radius : float
    passes : int, optional
        Merging rounds (each round merges mutual nearest pairs); default: until
        no pair closer than ``radius`` is left.

    Returns
    -------
    x, v, p, mass : ndarray
        Updated copies (the merged nodes' rows hold the pair's state).
    drop : ndarray of bool, shape (N,)
        Nodes merged into their partner (to be removed by the caller).
    """
    x, v, p, mass = (np.array(a, float) for a in (x, v, p, mass))
    drop = np.zeros(len(x), bool)
    for _ in range(len(x) if passes is None else passes):
        i, j = mutual_close_pairs(x, np.asarray(fluid, bool) & ~drop, radius)
        if i.size == 0:
            break
        _merge_into(x, v, p, mass, drop, i, j)
    return x, v, p, mass, drop


def spread_close_pairs(x, mass, movable, radius, allowed=None, passes=None):
    """Push mutual-nearest pairs of ``movable`` nodes closer than ``radius`` apart to ``radius``.

    Each node of a pair moves along the line joining them, by the share of the
    gap that keeps the pair's mass centre fixed (the heavier node moves less),
    so mass, momentum and potential energy are unchanged; velocities stay. The
    pairs of a pass are disjoint; passes repeat while a pushed node ends nearer
    than ``radius`` to a third one, until no movable pair is left (or ``passes``
    have run: a warning is logged then, since the floor does not hold).

    Parameters
    ----------
    x : ndarray, shape (N, dim)
    mass : ndarray, shape (N,)
    movable : ndarray of bool, shape (N,)
    radius : float
    allowed : callable, optional
        ``allowed(y) -> ndarray of bool``: whether a node may end at ``y``
        (e.g. clear of the walls); a pair with a member not allowed stays put.
    passes : int, optional
        Cap on the passes; default: the number of ``movable`` nodes.

    Returns
    -------
    x : ndarray, shape (N, dim)
        Updated copy.
    moved : int
        Pair moves made (summed over the passes).
    """
    x = np.array(x, float)
    mass = np.asarray(mass, float)
    movable = np.asarray(movable, bool).copy()
    moved = 0
    cap = int(movable.sum()) if passes is None else passes
    for k in range(cap + 1):
        # pairs pushed to radius exactly must not come back through round-off
        i, j = mutual_close_pairs(x, movable, radius * (1.0 - 1e-9))
        if i.size == 0:
            break
        if k == cap:
            logger.warning("spacing floor: %d pair(s) closer than %.3g left after %d passes",
                           i.size, radius, cap)
            break
        d = x[j] - x[i]
        r = np.linalg.norm(d, axis=1)
        u = d / np.where(r > 0, r, 1.0)[:, None]
        gap = (radius - r)[:, None]
        mt = mass[i] + mass[j]
        wi = np.where(mt > 0, mass[j] / np.where(mt > 0, mt, 1.0), 0.5)[:, None]
        xi, xj = x[i] - wi * gap * u, x[j] + (1.0 - wi) * gap * u
        ok = (r > 0) if allowed is None else (r > 0) & allowed(xi) & allowed(xj)
        x[i[ok]], x[j[ok]] = xi[ok], xj[ok]
        movable[i[~ok]] = movable[j[~ok]] = False  # these pairs stay as they are
        moved += int(ok.sum())
    return x, moved


def _merge_into(x, v, p, mass, drop, i, j):
    """Node ``j`` joins node ``i`` (disjoint pairs, in place): mass-weighted position,
    velocity and pressure, summed mass; ``j`` is marked in ``drop``."""
    mi, mj = mass[i], mass[j]
    mt = mi + mj
    wi = np.where(mt > 0, mi / np.where(mt > 0, mt, 1.0), 0.5)[:, None]
    x[i] = wi * x[i] + (1 - wi) * x[j]
    v[i] = wi * v[i] + (1 - wi) * v[j]
    p[i] = wi[:, 0] * p[i] + (1 - wi[:, 0]) * p[j]
    mass[i] = mt
    mass[j] = 0.0
    drop[j] = True


def merge_dense(x, v, p, mass, fluid, dense, passes=3):
    """Merge each ``dense`` node with its nearest fluid neighbour (mass, momentum and mass
    centre kept).

    A node takes part in one merge per pass: of the pairs that share a node,
    the shortest goes ahead and the others wait for the next pass.

    Parameters
    ----------
    x, v : ndarray, shape (N, dim)
    p, mass : ndarray, shape (N,)
    fluid, dense : ndarray of bool, shape (N,)
    passes : int

    Returns
    -------
    x, v, p, mass, drop
        As :func:`merge_close_pairs`.
    """
    x, v, p, mass = (np.array(a, float) for a in (x, v, p, mass))
    fluid = np.asarray(fluid, bool)
    todo = np.asarray(dense, bool) & fluid
    drop = np.zeros(len(x), bool)
    for _ in range(passes):
        live = np.flatnonzero(fluid & ~drop)
        cand = np.flatnonzero(todo & ~drop)
        if cand.size == 0 or live.size < 2:
            break
        _, k = cKDTree(x[live]).query(x[cand], k=2)
        nb = live[k[:, 1]]
        a, b = np.minimum(cand, nb), np.maximum(cand, nb)
        key = np.unique(a * len(x) + b)
        a, b = key // len(x), key % len(x)
        # a pair goes ahead if it is the shortest of both its nodes' pairs
        d = np.linalg.norm(x[a] - x[b], axis=1)
        best = np.full(len(x), np.inf)
        np.minimum.at(best, a, d)
        np.minimum.at(best, b, d)
        ok = (d <= best[a]) & (d <= best[b])
        ok &= np.bincount(np.r_[a[ok], b[ok]], minlength=len(x))[a] == 1  # ties: wait
        ok &= np.bincount(np.r_[a[ok], b[ok]], minlength=len(x))[b] == 1
        if not ok.any():
            break
        _merge_into(x, v, p, mass, drop, a[ok], b[ok])
        todo[a[ok]] = False
    return x, v, p, mass, drop


def remove_near_walls(x, v, mass, fluid, wall_distance, radius, k=3):
    """Remove fluid nodes closer than ``radius`` to a wall; their mass and momentum go to ``k`` fluid neighbours.

    Parameters
    ----------
    x, v : ndarray, shape (N, dim)
    mass : ndarray, shape (N,)
    fluid : ndarray of bool, shape (N,)
    wall_distance : ndarray, shape (N,)
        Distance of each node to the nearest wall segment.
    radius : float
    k : int
        Receivers per removed node (the nearest fluid nodes that stay).

    Returns
    -------
    v, mass : ndarray
        Updated copies (receivers' velocities mass-weighted).
    drop : ndarray of bool, shape (N,)
    """
    v, mass = np.array(v, float), np.array(mass, float)
    fluid = np.asarray(fluid, bool)
    drop = fluid & (np.asarray(wall_distance) < radius)
    keep = np.flatnonzero(fluid & ~drop)
    r = np.flatnonzero(drop)
    if r.size == 0 or keep.size == 0:
        return v, mass, np.zeros(len(x), bool) if keep.size == 0 else drop
    kk = min(k, keep.size)
    _, nb = cKDTree(x[keep]).query(x[r], k=kk)
    recv = keep[np.asarray(nb).reshape(len(r), kk)].ravel()
    share = np.repeat(mass[r] / kk, kk)
    mom = share[:, None] * np.repeat(v[r], kk, axis=0)
    n = len(x)
    dm = np.bincount(recv, weights=share, minlength=n)
    dp = np.column_stack([np.bincount(recv, weights=mom[:, c], minlength=n)
                          for c in range(v.shape[1])])
    new_m = mass + dm
    got = dm > 0
    v[got] = (mass[got, None] * v[got] + dp[got]) / new_m[got, None]
    mass = new_m
    mass[r] = 0.0
    return v, mass, drop


def insertion_masses(mass, lumped, enodes, N, measure, dim, cap=0.5):
    """Masses of nodes inserted at element centroids, taken from the element nodes.

    Parameters
    ----------
    mass, lumped : ndarray, shape (N_nodes,)
        Masses and lumped volumes (``M_L``) of the current nodes.
    enodes : ndarray of int, shape (M, m)
        Nodes of each split element (one row per inserted node).
    N : ndarray, shape (M, m)
        Shape-function values of the element nodes at the centroid.
    measure : ndarray, shape (M,)
        Element measures.
    dim : int
    cap : float
        Largest fraction of its mass a node gives up in one step.

    Returns
    -------
    mass : ndarray, shape (N_nodes,)
        The current nodes' masses after giving.
    new_mass : ndarray, shape (M,)
        The inserted nodes' masses (the sum given; wall nodes give nothing).
    """
    mass = np.array(mass, float)
    lumped = np.asarray(lumped, float)
    vol = N * (np.asarray(measure, float) / (dim + 1))[:, None]
    frac = vol / np.where(lumped[enodes] > 0, lumped[enodes], np.inf)
    # a node in several split elements gives no more than ``cap`` in total
    tot = np.bincount(enodes.ravel(), weights=frac.ravel(), minlength=len(mass))
    scale = np.where(tot > cap, cap / np.where(tot > 0, tot, 1.0), 1.0)
    give = frac * scale[enodes] * mass[enodes]
    mass -= np.bincount(enodes.ravel(), weights=give.ravel(), minlength=len(mass))
    return mass, give.sum(axis=1)


def inserted_masses(state, sites, lumped):
    """Masses of the nodes inserted at ``sites``, taken from the element nodes
    (:func:`insertion_masses`); the state's masses are reduced accordingly."""
    new = np.empty(len(sites[0]))
    for rows, enodes, N, measure in sites[1]:
        state.mass, new[rows] = insertion_masses(state.mass, lumped, enodes, N, measure,
                                                 state.x.shape[1])
    return new
