"""Discrete operators of the fractional-step scheme that are not plain assembly.

The pressure-gradient-projection stabilisation, the point-implicit viscous
predictor, the rest pressure and the pins of pressure clusters without a
free surface.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..assembly import Assembler
from ..solvers import AMGCG, solve_dirichlet

__all__ = ["pressure_stabilization", "stabilized_pressure_matrix", "viscous_predictor",
           "floating_pins", "initial_pressure"]


def _projected_gradient_product(G, ML):
    """``Σ_d G_dᵀ M_L⁻¹ G_d`` as one sparse product of the stacked ``G`` (nodes with
    ``M_L <= 0`` weigh 0)."""
    w = np.where(ML > 0, 1.0 / np.where(ML > 0, ML, 1.0), 0.0)
    Gc = sp.vstack(G, format="csr")
    Gw = Gc.copy()
    Gw.data = Gw.data * np.repeat(np.tile(w, len(G)), np.diff(Gc.indptr))
    return Gc.T.tocsr() @ Gw


def pressure_stabilization(K, G, ML):
    """Pressure-gradient-projection stabilisation matrix ``S = K - Σ_d G_dᵀ M_L⁻¹ G_d``.

    ``p·S p = ∫ |∇p_h - π_h|²`` (with the lumped projection
    ``π_h = M_L⁻¹ G p`` of the pressure gradient), in the spirit of Codina's
    orthogonal-subscale / FIC stabilisation of equal-order pairs: it damps
    the checkerboard modes that the incremental scheme (θ = 1) leaves
    unstabilised, and vanishes for a linear pressure, so a fluid at rest
    (hydrostatic ``p``) stays a discrete fixed point.
    """
    return stabilized_pressure_matrix(K, G, ML, 1.0) - K


def stabilized_pressure_matrix(K, G, ML, c):
    """The pressure matrix ``K + c S`` (:func:`pressure_stabilization`), formed in one pass
    as ``(1 + c) K - c Σ_d G_dᵀ M_L⁻¹ G_d``; ``K`` itself when ``c = 0``."""
    if c == 0:
        return K
    return sp.csr_matrix((1.0 + c) * K - c * _projected_gradient_product(G, ML))


def viscous_predictor(v, Kv, Kdiag, ML, nu, dt, acc):
    """Predictor ``v*`` with the viscous term point-implicit in the diagonal of ``K``.

    ``v*_i = (v_i + Δt a_i − Δt ν (K v − K_ii v)_i / M_i) / (1 + σ_i)``,
    ``σ_i = Δt ν K_ii / M_i`` (the diffusion number), with ``a`` the other
    accelerations (gravity, old pressure). For ``σ ≪ 1`` this is the explicit
    ``v + Δt (a − ν K v / M)`` to ``O(σ²)``; it stays bounded where a sliver
    makes ``σ`` large and the explicit term would be unstable.

    Parameters
    ----------
    v, Kv, acc : ndarray, shape (N, dim)
        Velocities, ``K v`` and the other accelerations.
    Kdiag, ML : ndarray, shape (N,)
        Diagonal of ``K`` and lumped masses (nodes with ``ML <= 0`` get ``v + Δt a``).
    nu : float
        Kinematic viscosity μ/ρ.
    dt : float
    """
    pos = ML > 0
    inv = np.where(pos, 1.0 / np.where(pos, ML, 1.0), 0.0)
    sigma = dt * nu * Kdiag * inv
    off = Kv - Kdiag[:, None] * v  # the off-diagonal part of K v
    return (v + dt * acc - (dt * nu * inv)[:, None] * off) / (1.0 + sigma)[:, None]


def floating_pins(K, fixed, height):
    """Nodes to fix at ``p = 0``: the highest node of every cluster without a fixed node.

    A cluster (connected component of ``K``'s graph) in which no node has
    ``p = 0`` makes the condensed pressure matrix singular (its pressure is
    defined up to a constant), and the AMG coarse solve then returns
    garbage. Fixing ``p = 0`` at the cluster's top node (``height``
    largest) is the free-surface condition of an enclosed pocket; it leaves
    every other cluster unchanged.

    Parameters
    ----------
    K : sparse matrix, shape (N, N)
    fixed : ndarray of bool, shape (N,)
        Nodes with ``p = 0`` already (free surface, contact line, inactive).
    height : ndarray, shape (N,)
        Coordinate along the upward direction.

    Returns
    -------
    ndarray of int
        The nodes to fix (empty when every cluster has a fixed node).
    """
    from scipy.sparse.csgraph import connected_components
    n_comp, lab = connected_components(K, directed=False)
    if n_comp == 1 and fixed.any():
        return np.zeros(0, np.int64)
    has_fixed = np.bincount(lab[fixed], minlength=n_comp) > 0
    free = np.flatnonzero(~has_fixed[lab])
    if free.size == 0:
        return free
    # the highest node of each floating cluster (ties: the lowest index)
    order = free[np.lexsort((free, -height[free]))]
    first = np.unique(lab[order], return_index=True)[1]
    return np.sort(order[first])


def initial_pressure(tess, density, gravity, wall_normal=None, solver=None):
    """Pressure of the fluid at rest: ``K p = ρ ∫ ∇N_i · g``, ``p = 0`` on the free surface.

    In a tank at rest this is ``ρ g (H − y)`` (exactly, for a linear
    solution, by linear completeness); for a dam-break column it is the
    rest pressure consistent with ``p = 0`` on its free sides. Returns 0 at
    nodes in no kept element. The default solver is Ruge–Stüben AMG-CG to
    1e-12, which is deterministic (smoothed aggregation seeds a spectral
    estimate from a random vector).
    """
    A = Assembler(tess)
    K = A.K()
    G = A.G()
    g = np.asarray(gravity, float)
    b = density * sum(g[k] * np.asarray(G[k].sum(axis=0)).ravel() for k in range(tess.dim))
    up = -g / np.linalg.norm(g)
    solver = AMGCG("rs", rtol=1e-12) if solver is None else solver
    p, _ = solve_dirichlet(K, b, tess.free_surface | tess.contact_nodes(up, wall_normal), 0.0,
                           solver=solver)
    return np.where(tess.in_kept, p, 0.0)
