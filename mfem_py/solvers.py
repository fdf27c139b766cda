"""Symmetric Dirichlet elimination and PyAMG-preconditioned conjugate gradients.

The system handed to CG must stay symmetric positive definite, so Dirichlet
nodes are condensed out (``K_II x_I = b_I - K_ID x_D``) rather than enforced
by row replacement (scikit-fem's ``enforce`` breaks symmetry). Nodes with an
empty row (in no element) are fixed too, at 0 unless a value is given.

The AMG hierarchy is rebuilt every call: measured in the notes, a hierarchy
lagged by one re-tessellation stalls CG.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import pyamg
import scipy.sparse as sp

from ._checks import check_indices

logger = logging.getLogger(__name__)

__all__ = ["SolveInfo", "amg_solver", "pcg", "solve_dirichlet"]


@dataclass
class SolveInfo:
    """What a solve did.

    Attributes
    ----------
    iterations : int
        CG iterations.
    residual : float
        Final relative residual ``|b - A x| / |b|`` of the condensed system.
    converged : bool
    n_unknowns : int
    setup_time, solve_time : float
        Wall seconds for the AMG setup and the CG iterations.
    method : str
    """

    iterations: int
    residual: float
    converged: bool
    n_unknowns: int
    setup_time: float
    solve_time: float
    method: str


def amg_solver(A, method="rs", options=None):
    """PyAMG hierarchy for an SPD matrix.

    Parameters
    ----------
    A : sparse matrix
    method : {"rs", "sa"}
        Ruge–Stüben (classical; the faster on these matrices in the notes'
        measurements) or smoothed aggregation.
    options : dict, optional
        Keyword arguments of ``pyamg.ruge_stuben_solver`` /
        ``smoothed_aggregation_solver`` (e.g. ``max_coarse``, ``coarse_solver``).
    """
    A = sp.csr_matrix(A)
    options = dict(options or {})
    if method == "rs":
        return pyamg.ruge_stuben_solver(A, **options)
    if method == "sa":
        options.setdefault("symmetry", "symmetric")
        return pyamg.smoothed_aggregation_solver(A, **options)
    raise ValueError(f"unknown AMG method {method!r}; use 'rs' or 'sa'")


def _gauss_seidel(A, x, b, forward=True, backward=True):
    """Gauss–Seidel sweeps on CSR ``A`` in place (PyAMG's C kernel): forward, then backward."""
    n = len(x)
    if forward:
        pyamg.amg_core.gauss_seidel(A.indptr, A.indices, A.data, x, b, 0, n, 1)
    if backward:
        pyamg.amg_core.gauss_seidel(A.indptr, A.indices, A.data, x, b, n - 1, -1, -1)


class _VCycle:
    """One V-cycle of a PyAMG hierarchy as a preconditioner, without PyAMG's per-call overhead.

    The same cycle as ``ml.aspreconditioner()`` for hierarchies built with
    the default smoothers (symmetric Gauss–Seidel before and after the
    coarse correction, PyAMG's C kernel) and a direct coarse solve:
    ``ml.solve(b, maxiter=1)`` additionally checks its arguments in every
    relaxation call and computes residual norms, which on the flow's
    2,700-unknown pressure systems was half of the 0.6 ms per application.
    The coarse matrix is factorised here, once (PyAMG's ``splu`` does it at
    the first application).

    ``smoothing="split"`` does one forward Gauss–Seidel sweep before and one
    backward sweep after the coarse correction instead of a symmetric pair
    each time: still a symmetric preconditioner, at half the smoothing work
    (measured on four 2,600-3,000-unknown pressure systems of the dam break
    with two-level aggregation: 21-29 instead of 19-27 CG iterations, but
    11-25 % less time per solve).
    """

    def __init__(self, ml, smoothing="symmetric"):
        levels = ml.levels
        # aggregation builds P and R as BSR matrices; CSR products are cheaper
        self._setup([sp.csr_matrix(lv.A) for lv in levels],
                    [sp.csr_matrix(lv.P) for lv in levels[:-1]],
                    [sp.csr_matrix(lv.R) for lv in levels[:-1]], smoothing)

    @classmethod
    def from_levels(cls, A, P, R, smoothing="symmetric"):
        """V-cycle on explicit levels: CSR matrices ``A`` (fine to coarse), ``P``, ``R``."""
        self = cls.__new__(cls)
        self._setup(A, P, R, smoothing)
        return self

    def _setup(self, A, P, R, smoothing):
        from scipy.sparse.linalg import splu
        if smoothing not in ("symmetric", "split"):
            raise ValueError(f"smoothing must be 'symmetric' or 'split', got {smoothing!r}")
        self.split = smoothing == "split"
        self.A, self.P, self.R = A, P, R
        self.lu = splu(sp.csc_matrix(A[-1]))
        n = A[0].shape[0]
        self.shape = (n, n)

    def _smooth(self, A, x, b, post):
        _gauss_seidel(A, x, b, forward=not (self.split and post),
                      backward=not (self.split and not post))

    def _cycle(self, level, b):
        if level == len(self.A) - 1:
            return self.lu.solve(b)
        A = self.A[level]
        x = np.zeros_like(b)
        self._smooth(A, x, b, post=False)
        x += self.P[level] @ self._cycle(level + 1, self.R[level] @ (b - A @ x))
        self._smooth(A, x, b, post=True)
        return x

    def __call__(self, b):
        return self._cycle(0, np.ascontiguousarray(b, dtype=float).ravel())


#: The PyAMG options for which :func:`_two_level_aggregation` builds the same
#: hierarchy as ``smoothed_aggregation_solver`` (the flow's 2-D default).
_TWO_LEVEL_UA = {"smooth": None, "max_levels": 2, "coarse_solver": "splu"}


def _two_level_aggregation(A, smoothing="symmetric"):
    """Two-level unsmoothed-aggregation V-cycle, PyAMG's algorithm without its setup overhead.

    The hierarchy of ``smoothed_aggregation_solver(A, smooth=None,
    max_levels=2, coarse_solver="splu")`` built from PyAMG's own kernels —
    symmetric strength (θ = 0), standard aggregation, the constant
    candidate improved by four symmetric Gauss–Seidel sweeps on ``A B = 0``,
    the tentative prolongator ``T`` (candidate normalised per aggregate),
    ``A_c = Tᵀ A T`` — without PyAMG's ``MultilevelSolver`` and BSR
    conversions: 1.5-2.0 instead of 1.8-2.3 ms (medians of 30) on the
    flow's 2,500-2,900-unknown pressure systems, the V-cycle included. Returns ``None`` where PyAMG would not build two levels
    (at most 10 unknowns) or nothing aggregates.
    """
    from pyamg.aggregation.aggregate import standard_aggregation
    from pyamg.strength import symmetric_strength_of_connection

    n = A.shape[0]
    if n <= 10:
        return None
    C = symmetric_strength_of_connection(A, 0.0)
    agg_op = sp.csr_matrix(standard_aggregation(C)[0])
    nc = agg_op.shape[1]
    if nc == 0:
        return None
    B = np.ones(n)
    zero = np.zeros(n)
    for _ in range(4):
        _gauss_seidel(A, B, zero)
    rows = np.flatnonzero(np.diff(agg_op.indptr))  # aggregated nodes (isolated ones are not)
    agg = agg_op.indices
    norm = np.sqrt(np.bincount(agg, weights=B[rows] ** 2, minlength=nc))
    T = sp.csr_matrix((B[rows] / norm[agg], (rows, agg)), shape=(n, nc))
    R = sp.csr_matrix(T.T)
    Ac = sp.csr_matrix(R @ (A @ T))
    return _VCycle.from_levels([A, Ac], [T], [R], smoothing)


def _preconditioner(ml, options, smoothing="symmetric"):
    """``r -> M r``: the lean V-cycle when the hierarchy uses the default smoothers
    and ``splu``, else PyAMG's own (``smoothing`` applies to the lean one only)."""
    o = options or {}
    if ("presmoother" in o or "postsmoother" in o or o.get("coarse_solver") != "splu"
            or len(ml.levels) < 2):
        return ml.aspreconditioner().matvec
    return _VCycle(ml, smoothing)


def pcg(A, b, x0=None, M=None, rtol=1e-10, maxiter=1000):
    """Preconditioned conjugate gradients on an SPD CSR matrix.

    The algorithm and stopping test of ``scipy.sparse.linalg.cg``
    (``|r| < rtol |b|``, checked before each iteration) without its
    per-iteration overhead (operator wrapping, callbacks): 4-7 % faster on
    the flow's 2,500-2,900-unknown pressure systems (21-29 iterations;
    medians of 40 interleaved solves each).

    Parameters
    ----------
    A : scipy.sparse.csr_matrix, shape (n, n)
    b : ndarray, shape (n,)
    x0 : ndarray, shape (n,), optional
        Initial guess (copied).
    M : callable, optional
        Preconditioner ``r -> M r`` (identity when ``None``).
    rtol : float
    maxiter : int

    Returns
    -------
    x : ndarray, shape (n,)
    iterations : int
    converged : bool
    """
    x = np.zeros_like(b) if x0 is None else np.array(x0, dtype=float)
    tol = rtol * np.sqrt(b @ b)
    r = b - A @ x if x0 is not None else b.copy()
    p = None
    rho_prev = 0.0
    for it in range(maxiter):
        if np.sqrt(r @ r) < tol:
            return x, it, True
        z = r if M is None else M(r)
        rho = r @ z
        if p is None:
            p = z.copy()
        else:
            p *= rho / rho_prev
            p += z
        q = A @ p
        alpha = rho / (p @ q)
        x += alpha * p
        r -= alpha * q
        rho_prev = rho
    return x, maxiter, bool(np.sqrt(r @ r) < tol)


def _principal_submatrix(A, keep):
    """``A[keep][:, keep]`` of a CSR matrix in one pass over its entries (boolean
    ``keep``); scipy's two fancy-indexing passes took twice as long."""
    n = A.shape[0]
    rows = np.repeat(np.arange(n), np.diff(A.indptr))
    sel = keep[rows] & keep[A.indices]
    new = np.cumsum(keep) - 1  # old index -> new index of the kept nodes
    m = int(keep.sum())
    indptr = np.r_[0, np.cumsum(np.bincount(new[rows[sel]], minlength=m))]
    return sp.csr_matrix((A.data[sel], new[A.indices[sel]], indptr), shape=(m, m))


def solve_dirichlet(A, b, dirichlet=None, values=0.0, x0=None, method="rs", rtol=1e-10,
                    maxiter=1000, cache=None, amg_options=None, amg_matrix=None,
                    smoothing="symmetric"):
    """Solve ``A x = b`` with ``x = values`` on the Dirichlet nodes, by AMG-preconditioned CG.

    Parameters
    ----------
    A : sparse matrix, shape (N, N)
        Symmetric (positive semi-definite before elimination).
    b : ndarray, shape (N,)
    dirichlet : array_like of int or bool mask, optional
        Dirichlet nodes.
    values : float or ndarray
        Dirichlet values: scalar, ``(len(dirichlet),)`` or ``(N,)``.
    x0 : ndarray, shape (N,), optional
        Initial guess (warm start).
    method : {"rs", "sa"}
        AMG flavour, see :func:`amg_solver`.
    rtol : float
        Relative residual tolerance of CG.
    maxiter : int
    cache : dict, optional
        Pass the same (initially empty) dict to repeated solves with the same
        ``A``, Dirichlet nodes and method but new right-hand sides (e.g. the
        time-step halvings of one flow step): the condensed matrix and the AMG
        hierarchy are built once. ``setup_time`` is then 0 for the reuses.
    amg_options : dict, optional
        Passed to :func:`amg_solver`.
    amg_matrix : sparse matrix, shape (N, N), optional
        Build the AMG hierarchy of this matrix (condensed alike) instead of
        ``A``'s: any SPD matrix spectrally equivalent to ``A`` with fewer
        nonzeros preconditions CG as well at a cheaper setup (the flow solver
        passes the plain ``K`` for its stabilised pressure matrix).
    smoothing : {"symmetric", "split"}
        Gauss–Seidel sweeps of the V-cycle (see :class:`_VCycle`):
        PyAMG's symmetric pair before and after the coarse correction, or
        one forward sweep before and one backward sweep after.

    Returns
    -------
    x : ndarray, shape (N,)
    info : SolveInfo
    """
    A_in = A  # the caller's object identifies the matrix for ``cache``
    A = sp.csr_matrix(A)
    n = A.shape[0]
    b = np.asarray(b, dtype=float)
    if A.shape != (n, n) or b.shape != (n,):
        raise ValueError(f"shape mismatch: A {A.shape}, b {b.shape}")
    if not np.all(np.isfinite(b)):
        raise ValueError("right-hand side contains NaN/inf")
    D = check_indices([] if dirichlet is None else dirichlet, n, "dirichlet nodes")
    x = np.zeros(n)
    vals = np.asarray(values, dtype=float)
    if vals.ndim == 0:
        x[D] = vals
    elif vals.shape == (D.size,):
        x[D] = vals
    elif vals.shape == (n,):
        x[D] = vals[D]
    else:
        raise ValueError(f"Dirichlet values must be scalar, ({D.size},) or ({n},), got {vals.shape}")
    fixed = np.zeros(n, bool)
    fixed[D] = True
    empty = (A.diagonal() == 0) & ~fixed
    if empty.any():
        logger.debug("solve: %d empty rows fixed at 0", int(empty.sum()))
    fixed |= empty
    I = np.flatnonzero(~fixed)
    if I.size == 0:
        return x, SolveInfo(0, 0.0, True, 0, 0.0, 0.0, method)
    key = (id(A_in), id(amg_matrix), method, repr(sorted((amg_options or {}).items())),
           smoothing, fixed.tobytes())
    if cache is not None and cache.get("key") == key:
        AII, ml = cache["AII"], cache["ml"]
        t0 = t1 = time.perf_counter()
    else:
        AII = _principal_submatrix(A, ~fixed)
        t0 = time.perf_counter()
        P = AII if amg_matrix is None else _principal_submatrix(sp.csr_matrix(amg_matrix),
                                                                 ~fixed)
        ml = None
        if method == "sa" and amg_options == _TWO_LEVEL_UA:
            ml = _two_level_aggregation(sp.csr_matrix(P, dtype=float), smoothing)
        if ml is None:
            ml = _preconditioner(amg_solver(P, method, amg_options), amg_options, smoothing)
        if cache is not None:
            # keep A_in and amg_matrix alive so that their ids stay valid keys
            cache.update(key=key, AII=AII, ml=ml, A=A_in, P=amg_matrix)
        t1 = time.perf_counter()
    rhs = b[I]
    if np.any(x[fixed] != 0):  # the flow's Dirichlet values are 0: no A_IF needed
        rhs = rhs - A[I][:, fixed] @ x[fixed]
    guess = None if x0 is None else np.asarray(x0, dtype=float)[I]
    bnorm = np.linalg.norm(rhs)
    if bnorm == 0.0:
        x[I] = 0.0
        return x, SolveInfo(0, 0.0, True, I.size, t1 - t0, 0.0, method)
    xI, its, converged = pcg(AII, rhs, x0=guess, M=ml, rtol=rtol, maxiter=maxiter)
    t2 = time.perf_counter()
    res = float(np.linalg.norm(rhs - AII @ xI) / bnorm)
    info = SolveInfo(its, res, converged, I.size, t1 - t0, t2 - t1, method)
    if not converged:
        logger.warning("CG did not converge: %d iterations, relative residual %.2e", its, res)
    else:
        logger.debug("CG: %d iterations, residual %.2e", its, res)
    x[I] = xI
    return x, info
