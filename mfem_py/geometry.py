"""Node clouds for tanks and fluid blocks.

Points are ``(N, dim)`` arrays in metres. Lattices include
their edges, so a block ``[0, a] x [0, H]`` sampled at spacing ``h`` has
nodes exactly on ``x = a`` and ``y = H`` (the initial dam-break front is
exact).
"""
from __future__ import annotations

import numpy as np

__all__ = ["lattice", "fill_box", "fill_polygon", "jitter", "morton_order"]


def _count(length, h):
    n = int(round(length / h))
    if n < 1 or abs(n * h - length) > 1e-6 * h:
        raise ValueError(f"length {length} is not a positive multiple of spacing h={h}")
    return n


def lattice(lower, upper, h):
    """Regular lattice filling the box ``[lower, upper]`` including its faces.

    Parameters
    ----------
    lower, upper : array_like, shape (dim,)
        Box corners (m). Each side must be a multiple of ``h``.
    h : float
        Node spacing (m).

    Returns
    -------
    points : ndarray, shape (N, dim)
    """
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    if h <= 0 or not np.isfinite(h):
        raise ValueError(f"spacing h must be positive and finite, got {h}")
    if lower.shape != upper.shape or lower.ndim != 1:
        raise ValueError("lower and upper must be 1-D arrays of the same length")
    axes = [lo + h * np.arange(_count(hi - lo, h) + 1) for lo, hi in zip(lower, upper)]
    grids = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def jitter(points, h, amplitude=0.25, fixed=None, seed=20021):
    """Move points by a uniform random offset in ``[-amplitude*h, amplitude*h]^dim``.

    Parameters
    ----------
    points : ndarray, shape (N, dim)
    h : float
        Node spacing (m).
    amplitude : float
        Maximum offset per coordinate, as a fraction of ``h``.
    fixed : ndarray of bool, shape (N,), optional
        Points that are not moved (e.g. boundary nodes).
    seed : int
        Seed of ``numpy.random.default_rng``.
    """
    rng = np.random.default_rng(seed)
    out = np.array(points, float, copy=True)
    d = rng.uniform(-amplitude * h, amplitude * h, size=out.shape)
    if fixed is not None:
        d[np.asarray(fixed, bool)] = 0.0
    return out + d


def fill_box(lower, upper, h):
    """Nodes filling the box ``[lower, upper]`` at spacing ≈ ``h``, faces included.

    Each side of length ``L`` gets ``max(1, round(L/h))`` equal intervals (of
    exactly ``h`` when ``L`` is a multiple of it), so any box can be filled
    and nodes lie on its faces (the initial front of a dam-break column is
    exact).

    Returns
    -------
    points : ndarray, shape (N, dim)
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"spacing h must be positive and finite, got {h}")
    if lower.shape != upper.shape or lower.ndim != 1 or np.any(upper <= lower):
        raise ValueError(f"a box needs lower < upper of the same length, got {lower}, {upper}")
    from .walls.geometry import spacing
    axes = []
    for lo, hi in zip(lower, upper):
        m, step = spacing(hi - lo, h)
        axes.append(lo + step * np.arange(m + 1))
    grids = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def fill_polygon(vertices, h):
    """Nodes of the lattice of spacing ``h`` inside or on the polygon ``vertices`` (2-D).

    The lattice is anchored at the polygon's lowest-left bounding-box corner.
    """
    from matplotlib.path import Path
    v = np.asarray(vertices, float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        raise ValueError(f"a polygon needs (M >= 3, 2) vertices, got shape {v.shape}")
    lo, hi = v.min(axis=0), v.max(axis=0)
    n = np.floor((hi - lo) / h + 1e-9).astype(int)
    axes = [a + h * np.arange(m + 1) for a, m in zip(lo, n)]
    gx, gy = np.meshgrid(*axes, indexing="ij")
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    inside = Path(v).contains_points(pts, radius=1e-9 * h) | \
        Path(v[::-1]).contains_points(pts, radius=1e-9 * h)
    return pts[inside]


def morton_order(points, bits=None):
    """Permutation that sorts points along a Morton (Z-order) space-filling curve.

    Sorting particle arrays this way gives memory locality to Qhull, the
    assembly and AMG.
    Permute every per-node array with it; persistent ids travel along.

    Parameters
    ----------
    points : ndarray, shape (N, dim)
    bits : int, optional
        Bits per coordinate (default: 21 in 3-D, 31 in 2-D).

    Returns
    -------
    order : ndarray of int, shape (N,)
    """
    p = np.asarray(points, float)
    n, d = p.shape
    bits = bits or (63 // d)
    lo = p.min(axis=0)
    span = np.maximum(p.max(axis=0) - lo, np.finfo(float).tiny)
    q = ((p - lo) / span * (2 ** bits - 1)).astype(np.uint64)
    key = np.zeros(n, dtype=np.uint64)
    for b in range(bits):
        for k in range(d):
            key |= ((q[:, k] >> np.uint64(b)) & np.uint64(1)) << np.uint64(d * b + k)
    return np.argsort(key, kind="stable")
