"""Evaluate nodal fields at arbitrary points through the MFEM shape functions."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ._checks import as_points
from .shape import element_shape

__all__ = ["locate", "probe_matrix", "evaluate"]


def locate(tess, x):
    """EDT element containing each point (``-1`` outside the convex hull).

    Uses :meth:`Tessellation.find_simplex`; points on a flat simplex are
    attributed to that simplex's group, like every other point of it.
    """
    x = as_points(x, "x", dims=(tess.dim,))
    s = tess.find_simplex(x)
    return np.where(s >= 0, tess.simplex_element[np.maximum(s, 0)], -1)


def probe_matrix(tess, x, kept_only=True):
    """Sparse ``(n_points, N)`` matrix ``P`` with ``(P u)_k = u_h(x_k)``.

    Parameters
    ----------
    tess : Tessellation
    x : array_like, shape (n, dim)
    kept_only : bool
        If True, points outside the alpha-shape get an empty row.

    Returns
    -------
    P : scipy.sparse.csr_matrix
    inside : ndarray of bool, shape (n,)
    """
    x = as_points(x, "x", dims=(tess.dim,))
    e = locate(tess, x)
    inside = e >= 0
    if kept_only:
        inside &= tess.kept[np.maximum(e, 0)]
    rows, cols, vals = [], [], []
    size = np.where(inside, tess.element_size[np.maximum(e, 0)], 0)
    for m in np.unique(size[size > 0]):
        k = np.flatnonzero(size == m)
        enodes, N, _ = element_shape(tess, e[k], x[k])
        rows.append(np.repeat(k, m))
        cols.append(enodes.ravel())
        vals.append(N.ravel())
    if rows:
        P = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(len(x), len(tess.points)))
    else:
        P = sp.csr_matrix((len(x), len(tess.points)))
    return P, inside


def evaluate(tess, u, x):
    """Values of the nodal field ``u`` at points ``x`` (NaN outside the alpha-shape)."""
    P, inside = probe_matrix(tess, x)
    out = P @ np.asarray(u, float)
    return np.where(inside, out, np.nan) if out.ndim == 1 else np.where(inside[:, None], out, np.nan)
