"""Dirichlet condensation and the linear solvers of the pressure systems.

:class:`Condensation` eliminates Dirichlet values symmetrically
(``K_II x_I = b_I - K_ID x_D``), so the system handed to CG stays symmetric
positive definite (scikit-fem's ``enforce`` breaks symmetry); nodes with an
empty row (in no element) are fixed too, at 0 unless given a value. A
:class:`LinearSolver` (``setup(A, preconditioner_matrix)``, ``solve(b, x0)``)
then solves the condensed system: :class:`AMGCG` (PyAMG-preconditioned CG,
the hierarchy rebuilt at every setup) or :class:`DirectSolver`.
:func:`linear_solver` turns a strategy (``"name"``, ``("name", options)`` or
an instance) into one, as PyAMG does for its own strategies.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import pyamg
import scipy.sparse as sp

from ._checks import check_indices, check_positive

logger = logging.getLogger(__name__)

__all__ = ["SolveInfo", "amg_solver", "pcg", "Condensation", "LinearSolver", "AMGCG",
           "DirectSolver", "AMG_METHODS", "LINEAR_SOLVERS", "linear_solver",
           "default_pressure_solver", "solve_dirichlet"]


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
        Ruge–Stüben (classical) or smoothed aggregation.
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
    coarse correction, PyAMG's C kernel) and a direct coarse solve, without
    the argument checks and residual norms that ``ml.solve(b, maxiter=1)``
    computes in every call; the coarse matrix is factorised once, here.

    ``smoothing="split"`` does one forward Gauss–Seidel sweep before and one
    backward sweep after the coarse correction instead of a symmetric pair
    each time: still a symmetric preconditioner, at half the smoothing work
    for a few more CG iterations (docs/benchmarks.md has the figures).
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
    conversions. Returns ``None`` where PyAMG would not build two levels (at
    most 10 unknowns) or nothing aggregates.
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
    per-iteration overhead (operator wrapping, callbacks).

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
    ``keep``); scipy's two fancy-indexing passes take twice as long."""
    n = A.shape[0]
    rows = np.repeat(np.arange(n), np.diff(A.indptr))
    sel = keep[rows] & keep[A.indices]
    new = np.cumsum(keep) - 1  # old index -> new index of the kept nodes
    m = int(keep.sum())
    indptr = np.r_[0, np.cumsum(np.bincount(new[rows[sel]], minlength=m))]
    return sp.csr_matrix((A.data[sel], new[A.indices[sel]], indptr), shape=(m, m))


class Condensation:
    """Symmetric elimination of Dirichlet values from ``A x = b``: the one owner of it.

    ``x_D = values`` on the Dirichlet nodes, and rows of ``A`` with a zero
    diagonal (nodes in no element) are fixed at 0 unless given a value. The
    remaining system ``A_II x_I = b_I − A_ID x_D`` stays symmetric positive
    definite, which row replacement (scikit-fem's ``enforce``) would not.

    Parameters
    ----------
    A : sparse matrix, shape (N, N)
    dirichlet : array_like of int or bool mask, optional
    values : float or ndarray
        Scalar, ``(len(dirichlet),)`` or ``(N,)``.
    """

    def __init__(self, A, dirichlet=None, values=0.0):
        self.A = A = sp.csr_matrix(A)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ValueError(f"the matrix must be square, got {A.shape}")
        D = check_indices([] if dirichlet is None else dirichlet, n, "dirichlet nodes")
        x = np.zeros(n)
        vals = np.asarray(values, dtype=float)
        if vals.ndim == 0 or vals.shape == (D.size,):
            x[D] = vals
        elif vals.shape == (n,):
            x[D] = vals[D]
        else:
            raise ValueError(f"Dirichlet values must be scalar, ({D.size},) or ({n},), got "
                             f"{vals.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("Dirichlet values contain NaN/inf")
        fixed = np.zeros(n, bool)
        fixed[D] = True
        empty = (A.diagonal() == 0) & ~fixed
        if empty.any():
            logger.debug("solve: %d empty rows fixed at 0", int(empty.sum()))
        #: Boolean mask of the eliminated nodes (Dirichlet and empty rows).
        self.fixed = fixed | empty
        #: Indices of the unknowns.
        self.free = np.flatnonzero(~self.fixed)
        self._x = x
        self._matrix = None

    @property
    def matrix(self):
        """The condensed matrix ``A_II`` (CSR), built once."""
        if self._matrix is None:
            self._matrix = _principal_submatrix(self.A, ~self.fixed)
        return self._matrix

    def condense(self, M):
        """``M_II`` of another ``(N, N)`` matrix (e.g. a cheaper preconditioner matrix)."""
        return _principal_submatrix(sp.csr_matrix(M), ~self.fixed)

    def rhs(self, b):
        """``b_I − A_ID x_D``; the product is skipped when the values are all 0."""
        b = np.asarray(b, dtype=float)
        if b.shape != (self.A.shape[0],):
            raise ValueError(f"shape mismatch: A {self.A.shape}, b {b.shape}")
        if not np.all(np.isfinite(b)):
            raise ValueError("right-hand side contains NaN/inf")
        r = b[self.free]
        if np.any(self._x[self.fixed] != 0):
            r = r - self.A[self.free][:, self.fixed] @ self._x[self.fixed]
        return r

    def expand(self, x_free):
        """The full solution: ``x_free`` on the unknowns, the fixed values elsewhere."""
        x = self._x.copy()
        x[self.free] = x_free
        return x


class LinearSolver:
    """Interface of a solver for the condensed SPD systems (the pressure solve).

    ``setup(A, preconditioner_matrix=None)`` prepares for one matrix (the
    preconditioner may be built from a cheaper spectrally equivalent
    matrix); ``solve(b, x0=None, rtol=None)`` returns ``(x, SolveInfo)`` and
    may be called for several right-hand sides after one setup (``rtol``
    overrides an iterative solver's tolerance for that call). Implementations:
    :class:`AMGCG` (PyAMG-preconditioned CG) and :class:`DirectSolver`
    (scipy's ``splu``); a PETSc/hypre solver plugs in the same way.
    """

    name = "linear solver"

    def setup(self, A, preconditioner_matrix=None):  # pragma: no cover (interface)
        raise NotImplementedError

    def solve(self, b, x0=None, rtol=None):  # pragma: no cover (interface)
        raise NotImplementedError


#: AMG flavours of :class:`AMGCG`: PyAMG's Ruge–Stüben and smoothed
#: aggregation, and the lean two-level unsmoothed aggregation (the hierarchy
#: of ``smoothed_aggregation_solver(smooth=None, max_levels=2,
#: coarse_solver="splu")`` built from PyAMG's kernels).
AMG_METHODS = ("rs", "sa", "two-level")


class AMGCG(LinearSolver):
    """CG preconditioned by one AMG V-cycle, the hierarchy rebuilt at every setup.

    A hierarchy lagged by one re-tessellation stalls CG, so every setup
    builds it anew.

    Parameters
    ----------
    amg : {"rs", "sa", "two-level"}
        AMG flavour (:data:`AMG_METHODS`).
    options : dict, optional
        Keyword arguments of ``pyamg.ruge_stuben_solver`` /
        ``smoothed_aggregation_solver`` (ignored by ``"two-level"``).
    smoothing : {"symmetric", "split"}
        Gauss–Seidel sweeps of the lean V-cycle: a symmetric pair before and
        after the coarse correction, or one forward sweep before and one
        backward sweep after (half the smoothing work, still symmetric).
    rtol : float
        Relative residual tolerance ``|b − A x| < rtol |b|``.
    maxiter : int
    """

    def __init__(self, amg="rs", options=None, smoothing="symmetric", rtol=1e-10, maxiter=1000):
        if amg not in AMG_METHODS:
            raise ValueError(f"unknown AMG method {amg!r}; use one of {AMG_METHODS}")
        if smoothing not in ("symmetric", "split"):
            raise ValueError(f"smoothing must be 'symmetric' or 'split', got {smoothing!r}")
        check_positive(rtol, "rtol")
        if int(maxiter) < 1:
            raise ValueError(f"maxiter must be >= 1, got {maxiter}")
        self.amg, self.options, self.smoothing = amg, dict(options or {}), smoothing
        self.rtol, self.maxiter = float(rtol), int(maxiter)
        self.name = amg
        self.setup_time = 0.0
        self._A = self._M = None

    def __repr__(self):
        return (f"AMGCG(amg={self.amg!r}, options={self.options!r}, smoothing={self.smoothing!r}, "
                f"rtol={self.rtol!r}, maxiter={self.maxiter!r})")

    def setup(self, A, preconditioner_matrix=None):
        """Build the hierarchy of ``preconditioner_matrix`` (default ``A``) for CG on ``A``."""
        t0 = time.perf_counter()
        self._A = sp.csr_matrix(A)
        P = self._A if preconditioner_matrix is None else sp.csr_matrix(preconditioner_matrix)
        ml = None
        if self._A.shape[0] == 0:
            self._M = None
        else:
            if self.amg == "two-level":
                ml = _two_level_aggregation(sp.csr_matrix(P, dtype=float), self.smoothing)
            if ml is None:
                method, opts = ("sa", _TWO_LEVEL_UA) if self.amg == "two-level" else \
                    (self.amg, self.options)
                ml = _preconditioner(amg_solver(P, method, opts), opts, self.smoothing)
            self._M = ml
        self.setup_time = time.perf_counter() - t0
        return self

    def solve(self, b, x0=None, rtol=None):
        """CG on the set-up matrix from ``x0`` (default 0), to ``rtol`` (default the
        solver's); returns ``(x, SolveInfo)``."""
        if self._A is None:
            raise RuntimeError("AMGCG.solve called before setup")
        t0 = time.perf_counter()
        n = self._A.shape[0]
        bnorm = np.linalg.norm(b)
        if n == 0 or bnorm == 0.0:
            return np.zeros(n), SolveInfo(0, 0.0, True, n, self.setup_time, 0.0, self.name)
        x, its, converged = pcg(self._A, b, x0=x0, M=self._M,
                                rtol=self.rtol if rtol is None else rtol, maxiter=self.maxiter)
        res = float(np.linalg.norm(b - self._A @ x) / bnorm)
        info = SolveInfo(its, res, converged, n, self.setup_time, time.perf_counter() - t0,
                         self.name)
        if not converged:
            logger.warning("CG did not converge: %d iterations, relative residual %.2e", its, res)
        else:
            logger.debug("CG: %d iterations, residual %.2e", its, res)
        return x, info


class DirectSolver(LinearSolver):
    """Sparse LU (``scipy.sparse.linalg.splu``): exact to round-off, for checks and small runs."""

    name = "direct"

    def __init__(self):
        self.setup_time = 0.0
        self._lu = self._A = None

    def __repr__(self):
        return "DirectSolver()"

    def setup(self, A, preconditioner_matrix=None):
        """Factorise ``A`` (``preconditioner_matrix`` is not used)."""
        from scipy.sparse.linalg import splu
        t0 = time.perf_counter()
        self._A = sp.csc_matrix(A)
        self._lu = splu(self._A) if self._A.shape[0] else None
        self.setup_time = time.perf_counter() - t0
        return self

    def solve(self, b, x0=None, rtol=None):
        """``A⁻¹ b`` (exact: ``x0`` and ``rtol`` are not used); returns ``(x, SolveInfo)``."""
        if self._A is None:
            raise RuntimeError("DirectSolver.solve called before setup")
        t0 = time.perf_counter()
        n = self._A.shape[0]
        if n == 0:
            return np.zeros(0), SolveInfo(0, 0.0, True, 0, self.setup_time, 0.0, self.name)
        x = self._lu.solve(np.asarray(b, float))
        bnorm = np.linalg.norm(b)
        res = float(np.linalg.norm(b - self._A @ x) / bnorm) if bnorm > 0 else 0.0
        return x, SolveInfo(0, res, True, n, self.setup_time, time.perf_counter() - t0,
                            self.name)


def default_pressure_solver(dim, rtol=1e-6):
    """The flow's pressure solver: two-level unsmoothed aggregation in 2-D, Ruge–Stüben in 3-D.

    Unsmoothed aggregation keeps about the same CG iteration count at every
    2-D size as a two-level method (it degrades with each further level) and
    its setup is the cheapest; in 3-D its coarse direct solve would fill in,
    so Ruge–Stüben with a direct solve below 500 unknowns is used there.
    ``rtol`` is relative to the right-hand side of the pressure increment.
    """
    if dim == 2:
        return AMGCG("two-level", smoothing="split", rtol=rtol)
    return AMGCG("rs", {"max_coarse": 500, "coarse_solver": "splu"}, rtol=rtol)


#: Named linear solvers for :func:`linear_solver`.
LINEAR_SOLVERS = {"amg": AMGCG, "direct": DirectSolver}


def linear_solver(spec=None, **defaults):
    """A :class:`LinearSolver` from a strategy: an instance, ``"name"`` or ``("name", options)``.

    Names are the keys of :data:`LINEAR_SOLVERS` (``"amg"``: :class:`AMGCG`,
    ``"direct"``: :class:`DirectSolver`); ``defaults`` are keyword arguments
    that ``options`` override (``None``: ``"amg"`` with ``defaults``).

    >>> linear_solver(("amg", {"amg": "sa", "rtol": 1e-8})).amg
    'sa'
    """
    if isinstance(spec, LinearSolver):
        return spec
    if spec is None:
        spec = "amg"
    name, opts = (spec, {}) if isinstance(spec, str) else tuple(spec)
    if name not in LINEAR_SOLVERS:
        raise ValueError(f"unknown linear solver {name!r}; use one of {sorted(LINEAR_SOLVERS)} "
                         f"or a LinearSolver instance")
    cls = LINEAR_SOLVERS[name]
    if cls is DirectSolver:
        return cls(**dict(opts))
    return cls(**{**defaults, **dict(opts)})


def solve_dirichlet(A, b, dirichlet=None, values=0.0, x0=None, method="rs", rtol=1e-10,
                    maxiter=1000, amg_options=None, amg_matrix=None, smoothing="symmetric",
                    solver=None):
    """Solve ``A x = b`` with ``x = values`` on the Dirichlet nodes (condensed, then solved).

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
    method : {"rs", "sa", "two-level"}
        AMG flavour of the default solver, see :class:`AMGCG`.
    rtol : float
        Relative residual tolerance of CG.
    maxiter : int
    amg_options : dict, optional
        PyAMG options of the default solver.
    amg_matrix : sparse matrix, shape (N, N), optional
        Build the preconditioner from this matrix (condensed alike) instead of
        ``A``: any SPD matrix spectrally equivalent to ``A`` with fewer
        nonzeros preconditions CG as well at a cheaper setup.
    smoothing : {"symmetric", "split"}
    solver : LinearSolver or str or tuple, optional
        Solver strategy (:func:`linear_solver`); overrides ``method``,
        ``rtol``, ``maxiter``, ``amg_options`` and ``smoothing``.

    Returns
    -------
    x : ndarray, shape (N,)
    info : SolveInfo
    """
    cond = Condensation(A, dirichlet, values)
    rhs = cond.rhs(b)
    if solver is None:
        if method == "sa" and amg_options == _TWO_LEVEL_UA:
            method, amg_options = "two-level", None
        solver = AMGCG(method, amg_options, smoothing, rtol, maxiter)
    else:
        solver = linear_solver(solver)
    if cond.free.size == 0:
        return cond.expand(np.zeros(0)), SolveInfo(0, 0.0, True, 0, 0.0, 0.0, solver.name)
    P = None if amg_matrix is None else cond.condense(amg_matrix)
    solver.setup(cond.matrix, P)
    guess = None if x0 is None else np.asarray(x0, dtype=float)[cond.free]
    x, info = solver.solve(rhs, guess)
    return cond.expand(x), info
