"""Per-node masses and the energy budget of a free-surface flow.

Masses: the fluid's mass ``ρ V₀`` (``V₀`` the alpha-shape measure at
``t = 0``) is split over the fluid nodes in proportion to their lumped
volumes at ``t = 0`` (:func:`initial_node_masses`). The lumped volumes of
the fluid nodes alone add up to less than ``V₀`` (at h = a/20, 96.2 %): the
rest sits on the wall nodes, whose lumped volumes change with every
re-tessellation as fluid slides along them. That wall share is carried by
the fluid nodes (the proportional split scales every fluid node's lumped
volume by ``V₀ / Σ_fluid M_L``), so the total fluid mass is ``ρ V₀`` and
stays so: node management moves mass between nodes, it never creates or
destroys it (:mod:`mfem_py.flow.nodes`).

Energies use those masses: ``KE = ½ Σ m_i |v_i|²``, ``PE = Σ m_i |g| (y_i -
y_floor)``, and the viscous dissipation rate ``Φ = ∫ 2 μ ε:ε`` over the
kept simplices (``ε`` the symmetric velocity gradient of the piecewise-linear
interpolant on each simplex), integrated in time with the step's ``Δt``.
The budget's remainder ``KE + PE + ∫Φ dt - E₀`` is the energy the scheme
creates (> 0) or destroys (< 0) beyond viscosity. Two parts of it are
recorded apart because they move nodes without a force doing the work: the
PE the volume correction adds (its displacement leaves velocities as they
are) and the KE + PE change of node management (insertion, shifting,
keep-out, merges); the rest is the time integration's.
"""
from __future__ import annotations

import numpy as np

__all__ = ["initial_node_masses", "mechanical_energy", "viscous_dissipation_rate"]


def initial_node_masses(lumped, is_wall, density, volume0):
    """Masses of the fluid nodes: ``ρ V₀`` split in proportion to the lumped volumes.

    Parameters
    ----------
    lumped : ndarray, shape (N,)
        Lumped volumes (diagonal of ``M_L``) of all nodes at ``t = 0``.
    is_wall : ndarray of bool, shape (N,)
    density : float
    volume0 : float
        Fluid volume at ``t = 0`` (alpha-shape measure).

    Returns
    -------
    ndarray, shape (N,)
        Zero on wall nodes; the fluid nodes' masses add up to ``ρ V₀``.
    """
    ml = np.where(np.asarray(is_wall, bool), 0.0, np.asarray(lumped, float))
    total = ml.sum()
    if not total > 0:
        raise ValueError("no fluid node has a positive lumped volume")
    return density * volume0 * ml / total


def mechanical_energy(mass, x, v, gravity, floor=0.0):
    """``(KE, PE)`` with per-node masses, ``PE`` from the floor ``y = floor`` (J)."""
    m = np.asarray(mass, float)
    v = np.asarray(v, float)
    g = np.asarray(gravity, float)
    gn = float(np.linalg.norm(g))
    up = -g / gn
    ke = 0.5 * float(np.sum(m * np.einsum("ij,ij->i", v, v)))
    pe = gn * float(np.sum(m * (np.asarray(x, float) @ up - floor)))
    return ke, pe


def viscous_dissipation_rate(points, simplices, v, viscosity):
    """``∫ 2 μ ε:ε`` (W, per unit depth in 2-D) over the given simplices.

    On each simplex the velocity is linear in the nodal values; its gradient
    ``∇v = V E⁻¹`` (``E`` the edge matrix) gives ``ε = (∇v + ∇vᵀ)/2``.
    Degenerate simplices (zero measure) contribute nothing.
    """
    x = np.asarray(points, float)[simplices]
    u = np.asarray(v, float)[simplices]
    E = np.swapaxes(x[:, 1:] - x[:, :1], 1, 2)          # (S, d, d): columns are edges
    U = np.swapaxes(u[:, 1:] - u[:, :1], 1, 2)
    det = np.linalg.det(E)
    d = x.shape[2]
    fact = np.prod(np.arange(1, d + 1))
    ok = np.abs(det) > 1e-300
    grad = np.zeros_like(E)
    grad[ok] = U[ok] @ np.linalg.inv(E[ok])           # ∂v_a/∂x_b
    eps = 0.5 * (grad + np.swapaxes(grad, 1, 2))
    return float(2.0 * viscosity * np.sum(np.abs(det) / fact * np.einsum("sab,sab->s", eps, eps)))
