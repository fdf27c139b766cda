"""Volume correction of the node motion: undo each step's divergence error.

The fractional step does not make the moved velocity discretely
divergence-free: its pressure equation uses the stiffness ``K`` (plus the
pressure stabilisation), not ``-D M_L⁻¹ G``, so ``D vⁿ⁺¹ = O(Δt ∇²p)`` row by
row, and the free-surface rows are not constrained at all: moving the nodes
loses volume, almost all of it in the linear term ``Δt ∫ div v``
(docs/impact.md has the budget).

After the move, :func:`nodal_area_change` measures each node's change of
lumped measure under the step's displacement with the connectivity fixed
(exact, not linearised), and :func:`correction_rhs` turns it into the
right-hand side of ``K φ = -e`` (``φ = 0`` on the pressure-Dirichlet
nodes; their error goes to the free rows in proportion to a weight, so the
total is restored). The positions then move by ``δx = -M_L⁻¹ G φ``, whose
``D δx ≈ K φ = -e``: a position-only projection, the same operator as the
pressure solve (its AMG hierarchy is reused), no velocity change.
"""
from __future__ import annotations

import numpy as np

from ..tessellation import _edge_det

__all__ = ["nodal_area_change", "correction_rhs"]


def nodal_area_change(points, simplices, disp, n=None):
    """Change of each node's lumped measure when the simplices' nodes move by ``disp``.

    Parameters
    ----------
    points : ndarray, shape (N, dim)
    simplices : ndarray of int, shape (S, dim+1)
    disp : ndarray, shape (N, dim)
    n : int, optional
        Number of nodes (default ``len(points)``).

    Returns
    -------
    ndarray, shape (N,)
        ``Σ_{s ∋ i} (|s|(x + u) - |s|(x)) / (dim + 1)``, signed measures with
        each simplex's original orientation (an inverted simplex counts
        negative).
    """
    x = np.asarray(points, float)
    u = np.asarray(disp, float)
    d = x.shape[1]
    fact = float(np.prod(np.arange(1, d + 1)))
    X = x[simplices]
    det0 = _edge_det(X[:, 1:] - X[:, :1])
    Y = X + u[simplices]
    det1 = _edge_det(Y[:, 1:] - Y[:, :1])
    dA = (det1 * np.sign(det0) - np.abs(det0)) / fact
    n = len(x) if n is None else n
    return np.bincount(simplices.ravel(), weights=np.repeat(dA / (d + 1), d + 1),
                       minlength=n)


def correction_rhs(e, fixed, weights):
    """Right-hand side ``-e`` on the free rows, with the fixed rows' error spread over them.

    Parameters
    ----------
    e : ndarray, shape (N,)
        Per-node measure change (:func:`nodal_area_change`).
    fixed : ndarray of bool, shape (N,)
        Dirichlet rows (their ``φ = 0``; the solve ignores their entries).
    weights : ndarray, shape (N,)
        Non-negative weights of the free rows (e.g. lumped masses); rows of
        weight 0 get nothing.
    """
    e = np.asarray(e, float)
    fixed = np.asarray(fixed, bool)
    w = np.where(fixed, 0.0, np.asarray(weights, float))
    rhs = np.where(fixed, 0.0, -e)
    tot = w.sum()
    if tot > 0:
        rhs -= float(e[fixed].sum()) * w / tot
    return rhs
