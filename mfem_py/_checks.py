"""Input validation shared by the public functions (clear errors, never a Qhull traceback)."""
from __future__ import annotations

import numpy as np

__all__ = ["as_points", "check_positive", "check_indices", "find_duplicates", "point_values"]


def as_points(points, name="points", dims=(2, 3)):
    """Return ``points`` as a C-contiguous float64 ``(N, dim)`` array, or raise ``ValueError``.

    Checks the shape, the dimension, that the coordinates are real (numpy
    would drop an imaginary part with only a ``ComplexWarning``) and that
    every coordinate is finite.
    """
    if np.iscomplexobj(points):
        raise ValueError(f"{name} must be real coordinates, got a complex array")
    try:
        p = np.ascontiguousarray(points, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a numeric (N, dim) array: {err}") from None
    if p.ndim != 2:
        raise ValueError(f"{name} must be an (N, dim) array, got shape {p.shape}")
    if p.shape[1] not in dims:
        raise ValueError(f"{name} must have dim in {dims} columns, got shape {p.shape}"
                         " (points are (N, dim), not (dim, N))")
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        idx = np.flatnonzero(bad)
        raise ValueError(f"{name} has {idx.size} node(s) with NaN/inf coordinates, "
                         f"first indices {idx[:5].tolist()}")
    return p


def find_duplicates(p):
    """Index pairs ``(i, j)``, ``i < j``, of nodes with bit-identical coordinates."""
    order = np.lexsort(p.T[::-1])
    q = p[order]
    same = np.all(q[1:] == q[:-1], axis=1)
    i = order[:-1][same]
    j = order[1:][same]
    return np.sort(np.c_[i, j], axis=1)


def check_positive(value, name, allow_none=False):
    """Raise ``ValueError`` unless ``value`` is finite and > 0 (elementwise for arrays)."""
    if value is None:
        if allow_none:
            return None
        raise ValueError(f"{name} is required")
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be positive and finite, got {value if arr.ndim == 0 else 'an array with non-positive or non-finite entries'}")
    return value


def check_indices(idx, n, name):
    """Return ``idx`` as an int array of node indices in ``[0, n)``, or raise ``ValueError``."""
    arr = np.asarray(idx)
    if arr.dtype == bool:
        if arr.shape != (n,):
            raise ValueError(f"{name}: boolean mask must have shape ({n},), got {arr.shape}")
        return np.flatnonzero(arr)
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must be integer node indices or a boolean mask")
    arr = arr.astype(np.int64).ravel()
    if arr.size and (arr.min() < 0 or arr.max() >= n):
        raise ValueError(f"{name}: node indices out of range [0, {n}): "
                         f"min {arr.min()}, max {arr.max()}")
    return arr


def point_values(values, n, name="f"):
    """Return the result of a user function ``name(x)`` at ``n`` points as an ``(n,)`` float array.

    A scalar (a constant function) is broadcast to ``(n,)``. Anything else
    must be one real value per point; otherwise ``ValueError`` says what the
    function must return and what it returned.
    """
    v = np.asarray(values)
    if np.iscomplexobj(v) or not (np.issubdtype(v.dtype, np.number) or v.dtype == bool):
        raise ValueError(f"{name}(x) must return real numbers, got dtype {v.dtype}")
    if v.ndim == 0:
        return np.full(n, float(v))
    if v.shape != (n,):
        raise ValueError(f"{name}(x) must return one value per point, shape ({n},) for x of "
                         f"shape ({n}, dim); it returned shape {v.shape}")
    return v.astype(float, copy=False)
