"""Position regularisation: particle shifting and the local node spacing.

Shifting (as in δ-SPH and ISPH; Xu, Stansby & Laurence 2009, *J. Comput.
Phys.* 228:6703) moves each interior fluid node towards a uniform
spacing, away from nodes closer than the mean:

    δx_i = C · U Δt-scale · Σ_j (r̄_i / r_ij)² e_ij,

``e_ij`` the unit vector from ``j`` to ``i``, ``r̄_i`` the mean distance
of node ``i``'s neighbours within ``1.5 h`` (fluid and wall nodes), and
the step scale ``max_disp`` (the solver passes ``C_cfl h``, the largest
advection per step). ``|δx_i|`` is capped at ``0.1 h``. On a uniform lattice
the sum vanishes. The caller corrects the node's velocity and pressure to
first order, ``φ(x + δx) ≈ φ(x) + ∇φ · δx``, and leaves free-surface nodes
where they are (shifting them would move the free surface).

:func:`local_spacing` gives each node the median distance to its 6
nearest nodes, clipped to ``[h, 1.5 h]``: a per-node ``h`` for the alpha
test, lenient where the cloud has spread (a splash) and ``h`` elsewhere.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["shift_displacement", "local_spacing"]


def shift_displacement(x, move, h, coefficient, max_disp, radius=1.5, cap=0.1, edges=None):
    """Shifting displacement of the nodes ``move`` (zero elsewhere).

    Parameters
    ----------
    x : ndarray, shape (N, dim)
        All nodes (every node repels; only ``move`` nodes are shifted).
    move : ndarray of bool, shape (N,)
    h : float
    coefficient : float
        ``C`` (0.01-0.1 in the ISPH literature).
    max_disp : float
        Step scale (m).
    radius : float
        Neighbour radius in units of ``h``.
    cap : float
        Largest shift per call in units of ``h``.
    edges : ndarray of int, shape (E, 2), optional
        Candidate neighbour pairs (e.g. the Delaunay edges); pairs longer
        than ``radius * h`` are ignored. Default: every pair within
        ``radius * h`` (k-d tree), which gives the more uniform cloud.

    Returns
    -------
    ndarray, shape (N, dim)
    """
    x = np.asarray(x, float)
    move = np.asarray(move, bool)
    out = np.zeros_like(x)
    idx = np.flatnonzero(move)
    if idx.size == 0:
        return out
    if edges is None:
        pairs = cKDTree(x).query_pairs(radius * h, output_type="ndarray")
    else:
        e = np.sort(np.asarray(edges, np.int64).reshape(-1, 2), axis=1)
        key = np.unique(e[:, 0] * len(x) + e[:, 1])
        pairs = np.c_[key // len(x), key % len(x)]
        pairs = pairs[np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1) < radius * h]
    i = np.r_[pairs[:, 0], pairs[:, 1]]
    j = np.r_[pairs[:, 1], pairs[:, 0]]
    ok = move[i]
    i, j = i[ok], j[ok]
    rel = x[i] - x[j]
    r = np.linalg.norm(rel, axis=1)
    n = len(x)
    nb = np.bincount(i, minlength=n)
    rbar = np.bincount(i, weights=r, minlength=n) / np.maximum(nb, 1)
    w = (rbar[i] / np.maximum(r, 1e-12 * h)) ** 2 / np.maximum(r, 1e-12 * h)
    R = np.column_stack([np.bincount(i, weights=w * rel[:, c], minlength=n)
                         for c in range(x.shape[1])])
    dx = coefficient * max_disp * R
    size = np.linalg.norm(dx, axis=1)
    lim = cap * h
    dx *= np.where(size > lim, lim / np.maximum(size, 1e-300), 1.0)[:, None]
    out[idx] = dx[idx]
    return out


def local_spacing(x, h, k=6, hi=1.5):
    """Per-node spacing: the median distance to the ``k`` nearest nodes, clipped to ``[h, hi h]``."""
    x = np.asarray(x, float)
    kk = min(k + 1, len(x))
    d, _ = cKDTree(x).query(x, k=kk)
    return np.clip(np.median(d[:, 1:], axis=1), h, hi * h)
