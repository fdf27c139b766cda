"""Gauges of a flow past the wall impact: wall-pressure probe, water level, cloud spacing.

Definitions (used by the impact verification against Lobovský et al. 2014):

* **Wall-pressure probe** -- the pressure at a point of a straight wall is
  interpolated linearly, along the wall, between the pressures of the wall
  nodes on that wall; a point beyond the last wall node on either side
  takes that node's value (so a sensor below the first wall node reads that
  node's pressure). The raw probe is this value, unfiltered.
* **Water level** -- at a given ``x``, the highest point of the fluid
  domain's boundary (the alpha-shape's free-surface facets) above that
  ``x``, counting only the fluid connected to the floor (so a detached
  droplet or a jet that has broken off is ignored, a jet still attached is
  not). No facet there: 0.
* **Spacing** -- the distance of each fluid node to its nearest other fluid
  node, and to the nearest wall segment, in units of ``h``.

>>> import numpy as np
>>> y = np.array([0.0, 0.1, 0.2]); wall = np.c_[np.ones(3), y]
>>> float(wall_probe(wall, np.array([30.0, 20.0, 10.0]), (1.0, 0.0), (1.0, 1.0), 0.05)[0])
25.0
"""
from __future__ import annotations

import logging

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

logger = logging.getLogger(__name__)

__all__ = ["wall_probe", "water_level", "fluid_components", "floor_connected",
           "nearest_neighbour_distance", "segment_distance", "spacing_statistics"]


def wall_probe(points, values, a, b, s, tol=1e-9, normals=None):
    """Values at points of the wall segment ``a -> b``, interpolated from the nodes on it.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        Positions of the candidate nodes (e.g. all wall nodes).
    values : ndarray, shape (N,)
        Their values (e.g. pressure).
    a, b : array_like, shape (2,)
        End points of the wall segment.
    s : float or array_like
        Probe positions as the distance from ``a`` along the wall (m).
    tol : float
        Nodes within ``tol`` (m) of the segment's line and within the
        segment count as nodes on the wall.
    normals : ndarray, shape (N, 2), optional
        The nodes' wall normals: with them, only nodes whose normal is
        perpendicular to the segment count, which leaves out the tank's
        corner nodes (zero normal). A corner node is fixed and, once the fluid
        keeps clear of the walls, in no kept element, so its pressure is 0,
        which is not the wall's.

    Returns
    -------
    ndarray
        Linear interpolation along the wall, clamped to the end nodes'
        values; NaN when no node lies on the wall.
    """
    p = np.asarray(points, float)
    v = np.asarray(values, float)
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    if length == 0:
        raise ValueError("the wall segment has zero length")
    t = (b - a) / length
    rel = p - a
    along = rel @ t
    off = np.abs(rel @ np.array([-t[1], t[0]]))
    on = (off <= tol) & (along >= -tol) & (along <= length + tol)
    if normals is not None:
        on &= np.abs(np.asarray(normals, float) @ t) < 1e-6
        on &= np.linalg.norm(np.asarray(normals, float), axis=1) > 0
    s = np.atleast_1d(np.asarray(s, float))
    if not on.any():
        return np.full(s.shape, np.nan)
    order = np.argsort(along[on], kind="stable")
    return np.interp(s, along[on][order], v[on][order])


def fluid_components(edges, is_wall):
    """Connected-component label of every node, linked through the given node pairs
    with no wall node in them, so that fluid is not connected through a wall.

    Parameters
    ----------
    edges : ndarray of int, shape (E, 2)
    is_wall : ndarray of bool, shape (N,)

    Returns
    -------
    ndarray of int, shape (N,)
    """
    w = np.asarray(is_wall, bool)
    n = len(w)
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    e = e[~w[e].any(axis=1)]
    g = coo_matrix((np.ones(len(e), np.int8), (e[:, 0], e[:, 1])), shape=(n, n))
    return connected_components(g, directed=False)[1]


def floor_connected(points, edges, is_wall, floor_y=0.0, band=1.5, h=1.0):
    """Fluid nodes whose fluid component reaches the floor band ``y <= floor_y + band*h``.

    Parameters
    ----------
    points : ndarray, shape (N, dim)
    edges : ndarray of int, shape (E, 2)
        Node pairs that are connected (e.g. the edges of the kept simplices);
        pairs with a wall node are ignored, so fluid is not connected
        through a wall.
    is_wall : ndarray of bool, shape (N,)
    floor_y, band, h : float
        The floor's height, and the band above it (in units of ``h``) that a
        component must reach.

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    p = np.asarray(points, float)
    w = np.asarray(is_wall, bool)
    n = len(p)
    lab = fluid_components(edges, w)
    low = ~w & (p[:, -1] <= floor_y + band * h)
    hit = np.zeros(lab.max() + 1 if n else 0, bool)
    hit[lab[low]] = True
    return ~w & hit[lab]


def water_level(points, facets, x0, node_mask=None, floor_y=0.0):
    """Highest crossing of the boundary segments ``facets`` with the vertical line ``x = x0``.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
    facets : ndarray of int, shape (F, 2)
        Boundary segments (e.g. :attr:`Tessellation.free_surface_facets`).
    x0 : float or array_like
        Gauge positions (m).
    node_mask : ndarray of bool, shape (N,), optional
        Only segments with a node in this mask count (e.g. the fluid
        connected to the floor, :func:`floor_connected`).
    floor_y : float
        Floor height, subtracted.

    Returns
    -------
    ndarray
        Level above the floor (m) at each ``x0``; 0 where no segment crosses.
    """
    p = np.asarray(points, float)
    f = np.asarray(facets, np.int64).reshape(-1, 2)
    if node_mask is not None:
        f = f[np.asarray(node_mask, bool)[f].any(axis=1)]
    x0 = np.atleast_1d(np.asarray(x0, float))
    xa, xb = p[f[:, 0], 0], p[f[:, 1], 0]
    ya, yb = p[f[:, 0], 1], p[f[:, 1], 1]
    lo, hi = np.minimum(xa, xb), np.maximum(xa, xb)
    cross = (lo[None, :] <= x0[:, None]) & (x0[:, None] <= hi[None, :])
    dx = np.where(hi > lo, xb - xa, 1.0)
    r = np.clip((x0[:, None] - xa[None, :]) / dx[None, :], 0.0, 1.0)
    y = np.where(hi > lo, ya + r * (yb - ya), np.maximum(ya, yb))  # vertical facet: its top
    y = np.where(cross, y, -np.inf)
    top = y.max(axis=1, initial=-np.inf)
    return np.where(np.isfinite(top), top - floor_y, 0.0)


def nearest_neighbour_distance(points, mask=None):
    """Distance of each masked node to its nearest other masked node (``inf`` if alone)."""
    p = np.asarray(points, float)
    if mask is not None:
        p = p[np.asarray(mask, bool)]
    if len(p) < 2:
        return np.full(len(p), np.inf)
    d, _ = cKDTree(p).query(p, k=2)
    return d[:, 1]


def segment_distance(points, segments):
    """Distance of each point to the nearest of the segments.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
    segments : ndarray, shape (M, 2, 2)
        End points of the segments (a handful, e.g. the tank walls).

    Returns
    -------
    ndarray, shape (N,)
    """
    p = np.asarray(points, float)
    seg = np.asarray(segments, float).reshape(-1, 2, 2)
    a, b = seg[:, 0], seg[:, 1]
    ab = b - a
    L2 = np.maximum(np.einsum("md,md->m", ab, ab), 1e-300)
    rel = p[:, None, :] - a[None]
    t = np.clip(np.einsum("nmd,md->nm", rel, ab) / L2, 0.0, 1.0)
    d = rel - t[..., None] * ab[None]
    return np.sqrt(np.einsum("nmd,nmd->nm", d, d)).min(axis=1, initial=np.inf)


def spacing_statistics(points, is_wall, h, segments=None, percentiles=(1, 50)):
    """Closest-pair statistics of the fluid nodes, in units of ``h``.

    Returns
    -------
    dict
        ``nn_min`` and ``nn_p<q>`` (the q-th percentiles) of the fluid
        nodes' nearest-fluid-neighbour distance; with ``segments``,
        ``wall_min`` (closest fluid node to a wall segment) and
        ``n_near_wall`` (fluid nodes within 0.2 h of one); ``n_close``
        (fluid nodes within 0.2 h of another).
    """
    fl = ~np.asarray(is_wall, bool)
    nn = nearest_neighbour_distance(points, fl) / h
    out = {"nn_min": float(nn.min(initial=np.inf)), "n_close": int(np.sum(nn < 0.2))}
    for q in percentiles:
        out[f"nn_p{q:g}"] = float(np.percentile(nn, q)) if nn.size else float("nan")
    if segments is not None:
        dw = segment_distance(np.asarray(points, float)[fl], segments) / h
        out["wall_min"] = float(dw.min(initial=np.inf))
        out["n_near_wall"] = int(np.sum(dw < 0.2))
    return out
