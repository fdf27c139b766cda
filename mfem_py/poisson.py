"""Convenience driver: the Poisson problem ``-Δu = f`` on a node cloud."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import check_indices
from .assembly import Assembler
from .solvers import SolveInfo, solve_dirichlet
from .tessellation import Tessellation

__all__ = ["PoissonResult", "solve_poisson"]


@dataclass
class PoissonResult:
    """Solution of :func:`solve_poisson`.

    Attributes
    ----------
    u : ndarray, shape (N,)
        Nodal solution.
    tessellation : Tessellation
    assembler : Assembler
        Reusable for error norms (:meth:`Assembler.error_norms`).
    info : SolveInfo
    """

    u: np.ndarray
    tessellation: Tessellation
    assembler: Assembler
    info: SolveInfo


def solve_poisson(points, f, dirichlet_nodes, dirichlet_values=0.0, alpha=None, h=None,
                  orders=None, method=None, rtol=1e-10, x0=None, delta=None):
    """Solve ``-Δu = f`` with MFEM on a node cloud, ``u`` prescribed on some nodes.

    Parameters
    ----------
    points : array_like, shape (N, dim)
    f : callable
        Source ``f(x)``, ``x`` of shape ``(n, dim)``, returning one value per
        point, shape ``(n,)``; a scalar return (a constant source) is
        broadcast. Other shapes raise ``ValueError``.
    dirichlet_nodes : array_like of int or bool mask
        Nodes where ``u`` is prescribed (typically those on ``∂Ω``).
    dirichlet_values : float or array_like
    alpha, h : optional
        Alpha-shape (``None``: the convex hull).
    orders : dict, optional
        Quadrature orders (see :data:`mfem_py.assembly.DEFAULT_ORDERS`).
    method : {"rs", "sa"}, optional
        AMG flavour. Default: the faster one measured on these matrices
        (``benchmarks/poisson.py``, setup + CG to 1e-8, jittered lattices of
        1e5 nodes): Ruge–Stüben in 2-D (1.10 s vs 1.26 s), smoothed
        aggregation in 3-D (3.85 s vs 7.00 s; 30 vs 51 CG iterations).
    rtol : float
        CG tolerance.
    x0 : ndarray, optional
        Initial guess.
    delta : float, optional
        EDT merge tolerance (default :data:`mfem_py.tessellation.DELTA`).

    Returns
    -------
    PoissonResult

    Examples
    --------
    >>> import numpy as np
    >>> from mfem_py import solve_poisson
    >>> from mfem_py.geometry import lattice
    >>> p = lattice([0, 0], [1, 1], 0.1)
    >>> on_boundary = np.any((p == 0) | (p == 1), axis=1)
    >>> res = solve_poisson(p, lambda x: 2 * np.pi**2 * np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]),
    ...                     on_boundary)
    >>> round(float(res.u.max()), 2)  # Q1 on the lattice overshoots u(1/2, 1/2) = 1
    1.01
    """
    tess = Tessellation(points, alpha=alpha, h=h, **({} if delta is None else {"delta": delta}))
    D = check_indices(dirichlet_nodes, len(tess.points), "dirichlet_nodes")
    if method is None:
        method = "rs" if tess.dim == 2 else "sa"
    asm_ = Assembler(tess, orders=orders)
    K = asm_.K()
    b = asm_.load(f)
    u, info = solve_dirichlet(K, b, D, dirichlet_values, x0=x0, method=method, rtol=rtol)
    return PoissonResult(u, tess, asm_, info)
