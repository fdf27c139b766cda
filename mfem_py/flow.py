"""Lagrangian free-surface incompressible flow with MFEM (fractional step, PFEM 2004).

Every step (DESIGN §2.6):

1. merge nodes that have become coincident (state averaged, logged);
2. re-tessellate all nodes with the alpha-shape (:class:`Tessellation`);
   free-surface nodes (boundary nodes that are not wall nodes) get ``p = 0``;
3. assemble ``K``, the lumped mass ``M_L`` and ``G`` (:class:`Assembler`);
4. predictor
   ``v* = vⁿ + Δt [g − (μ/ρ) K v / M_L − θ (1/ρ) G pⁿ / M_L]``, explicit
   except for the diagonal of the viscous term (:func:`viscous_predictor`);
5. pressure Poisson ``K pⁿ⁺¹ = −(ρ/Δt) D v* + θ K pⁿ`` with ``p = 0`` on the
   free surface, by PyAMG-preconditioned CG warm-started from ``pⁿ``;
6. explicit correction ``vⁿ⁺¹ = v* − (Δt/ρ) G (pⁿ⁺¹ − θ pⁿ) / M_L``;
7. move the fluid nodes ``xⁿ⁺¹ = xⁿ + Δt vⁿ⁺¹`` (wall nodes are fixed).

``p = 0`` is imposed on the free-surface nodes and on the wall nodes where
the free surface meets a wall (:meth:`Tessellation.contact_nodes`): left
Neumann, such a node takes a spurious negative pressure that sucks the
adjacent free-surface node into the wall (measured: the top corner node of
a dam-break column is pulled through the wall within 45 steps). Wall nodes
above the fluid they touch stay Neumann, so a tank at rest (whose
alpha-shape keeps a wall-wall-fluid triangle above each contact line) is
still a discrete fixed point, and floor nodes (normal within 60° of the
upward direction) stay Neumann so that they carry the pressure under a
thin front (with p = 0 there, measured, the front falls onto the floor,
rides on it and opens internal free surfaces). Under a film one node thick
(every fluid neighbour of the floor node on the free surface) the floor
pressure is prescribed, the film's hydrostatic ``ρ|g|δ`` (``floor_film``):
solved for, the film's flat elements gave the floor spikes of ±1e4 Pa under
the surge front that kicked its nodes about.

Walls: wall nodes carry ``v = 0`` (``wall="noslip"``) or, for
``wall="slip"``, the tangential part of the mean velocity of their fluid
neighbours (kinematic slip, ``v·n = 0``); wall nodes with a zero normal
(corners) are fixed. Nodes in no kept element get
``p = 0``; isolated fluid nodes fall freely (explicit update). ``θ = 1`` is
the incremental scheme, ``θ = 0`` the non-incremental one.

Time step: ``Δt = min(dt_max, C h / max|v|)``; a step that would invert a
kept element is retried with half the step (at most ``max_halvings`` times,
then :class:`FlowError`). Fluid nodes leaving ``domain`` are removed and
counted.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ._checks import as_points, check_positive
from .assembly import Assembler, divergence
from .solvers import solve_dirichlet
from .tessellation import Tessellation, _edge_det, delaunay_backend, is_floor

logger = logging.getLogger(__name__)

__all__ = ["FluidProperties", "ParticleState", "FlowSolver", "FlowError", "initial_pressure",
           "floating_pins",
           "pressure_stabilization", "viscous_predictor", "FLOW_AMG_OPTIONS"]


#: One quadrature for all flow operators (K, M_L, G), so one basis per step:
#: the centroid rule is exact for them on simplices; on 2-D boxes (Q1) order
#: 3 integrates K (degree 2), M_L (2) and G (3) exactly, in 3-D order 5.
_FLOW_SIMPLEX_ORDERS = {"K": 1, "M": 1, "G": 1, "load": 1}
_FLOW_ORDERS = {2: {"K": 3, "M": 3, "G": 3}, 3: {"K": 5, "M": 5, "G": 5}}


#: PyAMG options of the flow's pressure solve, per method. The hierarchy is
#: built from the plain ``K`` (7 nonzeros per row in 2-D), not from the
#: stabilised pressure matrix (18): ``K <= K + cS <= (1 + c) K``, so it
#: preconditions CG on the latter as well. Measured on four pressure systems
#: of the h = a/34 dam break (2,300-2,800 unknowns, setup + CG to 1e-8, best
#: of 7): RS on the pressure matrix coarsened to 10 unknowns 16.7 ms; RS with a
#: direct solve below 500 unknowns 11.4 ms; the same on K 10.1 ms;
#: unsmoothed aggregation on K with a direct coarse solve 8.1 ms (setup 2 ms
#: instead of 6, 25-34 CG iterations instead of 11-13). Unsmoothed
#: aggregation degrades with every further level (44 iterations at a/70, 68
#: at a/141 with three or more levels), so it is used as a two-level method:
#: about 27 iterations at every size, and per dam-break step (setup + CG,
#: first 0.1-0.5 s of T) 6.8 / 15.5 / 26.4 / 114 ms against RS's
#: 10.0 / 16.5 / 25.9 / 120 ms at a/34, a/50, a/70, a/141 (2,300 to 40,000
#: fluid nodes). In 3-D the coarse direct solve would fill in: RS there.
FLOW_AMG_OPTIONS = {
    "sa": {"smooth": None, "max_levels": 2, "coarse_solver": "splu"},
    "rs": {"max_coarse": 500, "coarse_solver": "splu"},
}
#: Gauss–Seidel sweeps of the V-cycle per method (``solve_dirichlet``'s
#: ``smoothing``): "split" (forward before, backward after) was 11-25 %
#: faster per solve than PyAMG's symmetric pairs on 2-D pressure systems
#: with two-level aggregation; RS (3-D) keeps PyAMG's default, unmeasured.
FLOW_SMOOTHING = {"sa": "split", "rs": "symmetric"}


class FlowError(RuntimeError):
    """A run cannot continue (NaN, an inversion that halving cannot cure)."""


@dataclass(frozen=True)
class FluidProperties:
    """Fluid data (SI units).

    Parameters
    ----------
    density : float
        ρ (kg/m³), > 0.
    viscosity : float
        Dynamic viscosity μ (Pa s), >= 0.
    gravity : tuple of float
        Gravitational acceleration vector (m/s²); its length sets the dimension.
    """

    density: float = 1000.0
    viscosity: float = 1.0e-3
    gravity: tuple = (0.0, -9.81)

    def __post_init__(self):
        if not np.isfinite(self.density) or self.density <= 0:
            raise ValueError(f"density must be positive, got {self.density}")
        if not np.isfinite(self.viscosity) or self.viscosity < 0:
            raise ValueError(f"viscosity must be non-negative, got {self.viscosity}")
        g = np.asarray(self.gravity, float)
        if g.ndim != 1 or g.size not in (2, 3) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity must be a finite 2- or 3-vector, got {self.gravity}")


@dataclass
class ParticleState:
    """Nodes of a flow: ids, positions, velocities, pressure and wall data.

    Attributes
    ----------
    ids : ndarray of int, shape (N,)
        Persistent node ids (never renumbered).
    x, v : ndarray, shape (N, dim)
        Positions (m) and velocities (m/s).
    p : ndarray, shape (N,)
        Pressure (Pa).
    is_wall : ndarray of bool, shape (N,)
    wall_normal : ndarray, shape (N, dim)
        Unit inward normal of wall nodes for the slip condition; zero rows
        (fluid nodes, wall corners) mean "no slip direction".
    """

    ids: np.ndarray
    x: np.ndarray
    v: np.ndarray
    p: np.ndarray
    is_wall: np.ndarray
    wall_normal: np.ndarray

    @classmethod
    def from_points(cls, points, is_wall, wall_normal=None, velocity=None):
        """State at rest (or with ``velocity``), ids ``0..N-1``, zero pressure."""
        x = as_points(points)
        n, d = x.shape
        is_wall = np.asarray(is_wall, bool)
        if is_wall.shape != (n,):
            raise ValueError(f"is_wall must have shape ({n},), got {is_wall.shape}")
        wn = np.zeros((n, d)) if wall_normal is None else np.asarray(wall_normal, float)
        if wn.shape != (n, d):
            raise ValueError(f"wall_normal must have shape ({n}, {d}), got {wn.shape}")
        v = np.zeros((n, d)) if velocity is None else np.array(velocity, float)
        if v.shape != (n, d) or not np.all(np.isfinite(v)):
            raise ValueError(f"velocity must be a finite ({n}, {d}) array")
        return cls(np.arange(n), x.copy(), v, np.zeros(n), is_wall.copy(), wn.copy())

    @property
    def fluid(self):
        """Boolean mask of fluid nodes."""
        return ~self.is_wall

    def subset(self, keep):
        """The state restricted to the nodes ``keep`` (bool mask or indices)."""
        return ParticleState(self.ids[keep], self.x[keep], self.v[keep], self.p[keep],
                             self.is_wall[keep], self.wall_normal[keep])


def pressure_stabilization(K, G, ML):
    """Pressure-gradient-projection stabilisation matrix ``S = K - Σ_d G_dᵀ M_L⁻¹ G_d``.

    ``p·S p = ∫ |∇p_h - π_h|²`` (with the lumped projection
    ``π_h = M_L⁻¹ G p`` of the pressure gradient), in the spirit of Codina's
    orthogonal-subscale / FIC stabilisation of equal-order pairs: it damps
    the checkerboard modes that the incremental scheme (θ = 1) leaves
    unstabilised, and vanishes for a linear pressure, so a fluid at rest
    (hydrostatic ``p``) stays a discrete fixed point. With weight 1 in the
    scaled pressure equation it matches the ``O(Δt)`` stabilisation that the
    non-incremental splitting introduces implicitly, but only on the
    non-linear part of ``p``.
    """
    return sp.csr_matrix(K - _projected_gradient_product(G, ML))


def _projected_gradient_product(G, ML):
    """``Σ_d G_dᵀ M_L⁻¹ G_d`` as one sparse product of the stacked ``G`` (2.8x
    faster than one product per direction; measured on 2,900 nodes)."""
    w = np.where(ML > 0, 1.0 / np.where(ML > 0, ML, 1.0), 0.0)
    Gc = sp.vstack(G, format="csr")
    Gw = Gc.copy()
    Gw.data = Gw.data * np.repeat(np.tile(w, len(G)), np.diff(Gc.indptr))
    return Gc.T.tocsr() @ Gw


def viscous_predictor(v, Kv, Kdiag, ML, nu, dt, acc):
    """Predictor ``v*`` with the viscous term point-implicit in the diagonal of ``K``.

    ``v*_i = (v_i + Δt a_i − Δt ν (K v − K_ii v)_i / M_i) / (1 + σ_i)``,
    ``σ_i = Δt ν K_ii / M_i`` (the diffusion number), with ``a`` the other
    accelerations (gravity, old pressure). For ``σ ≪ 1`` this is the explicit
    ``v + Δt (a − ν K v / M)`` to ``O(σ²)`` (σ ~ 1e-4 for water at the dam
    break's resolutions); it stays bounded when a sliver makes ``σ`` large,
    where the explicit term is unstable: measured at h = a/40, a sliver of
    three front-tip nodes pressed onto the floor (area 5e-5 h²) had σ = 336
    and the explicit viscous term gave one node 116 m/s in one step; that
    node then crossed the tank at a 70-fold smaller CFL step (12,088 steps
    instead of ~650 for the run).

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
    defined up to a constant), and the AMG coarse solve then returns garbage:
    measured in the a/20 dam break with C = 0.5, two clusters of 4 and 6
    nodes without a free-surface node gave the preconditioner an eigenvalue
    of -1e14 and CG stalled at step 306. Fixing ``p = 0`` at the cluster's top node
    (``height`` largest) is the free-surface condition of an enclosed
    pocket; it leaves every other cluster unchanged.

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


def initial_pressure(tess, density, gravity, method="rs", wall_normal=None):
    """Pressure of the fluid at rest: ``K p = ρ ∫ ∇N_i · g``, ``p = 0`` on the free surface.

    In a tank at rest this is ``ρ g (H − y)`` (exactly, for a linear
    solution, by linear completeness); for a dam-break column it is the
    rest pressure consistent with ``p = 0`` on its free sides. Returns 0 at
    nodes in no kept element.
    """
    A = Assembler(tess)
    K = A.K()
    G = A.G()
    g = np.asarray(gravity, float)
    b = density * sum(g[k] * np.asarray(G[k].sum(axis=0)).ravel() for k in range(tess.dim))
    up = -g / np.linalg.norm(g)
    p, _ = solve_dirichlet(K, b, tess.free_surface | tess.contact_nodes(up, wall_normal), 0.0,
                           method=method,
                           rtol=1e-12)
    return np.where(tess.in_kept, p, 0.0)


@dataclass
class StepRecord:
    """Diagnostics of one step (all SI)."""

    step: int
    t: float
    dt: float
    n_nodes: int
    n_fluid: int
    volume: float
    kinetic_energy: float
    potential_energy: float
    max_speed: float
    cg_iterations: int
    cg_residual: float
    halvings: int
    removed: int
    merged: int
    n_free_surface: int
    n_isolated: int


@dataclass
class FlowSolver:
    """Fractional-step MFEM solver for free-surface flow.

    Parameters
    ----------
    state : ParticleState
    fluid : FluidProperties
    h : float
        Characteristic node spacing (m).
    alpha : float
        Alpha-shape parameter (default 1.25, as Kratos PFEM in 2-D).
    theta : float
        Pressure increment parameter θ in [0, 1] (1: incremental, default).
    cfl : float
        Courant number C in ``Δt = C h / max|v|``.
    dt_max : float
        Time-step cap (s).
    dt_min : float
        A CFL step below this (s) means the velocities have blown up:
        :class:`FlowError`.
    wall : {"slip", "noslip"}
    domain : tuple of array_like, optional
        ``(lower, upper)`` box; fluid nodes leaving it are removed (use
        ``inf`` for an open side).
    wall_top : float
        Height (last coordinate) of the top of the side walls. A fluid node
        found outside ``domain`` below it has crossed a wall by a numerical
        error (the wall pressure is zero under a thin front): the normal
        part of its step is undone and its normal velocity zeroed (counted in
        ``wall_corrections``, logged at INFO). A node outside the domain above
        it has left the tank and is removed.
    merge_tol : float
        Nodes closer than ``merge_tol * h`` are merged.
    stabilization : float
        Weight ``c`` of the pressure-gradient-projection stabilisation
        ``c (K - Σ_d G_dᵀ M_L⁻¹ G_d)`` added to the pressure matrix (see
        :func:`pressure_stabilization`); 0 switches it off.
    insert_omega : float, optional
        Node management (PFEM3D): insert a fluid node at the centroid of
        each kept element whose measure per sub-simplex exceeds
        ``insert_omega * h**dim``
        (state interpolated with the shape functions). ``None``: off.
        Default 1.0: on the h = a/20 dam break it cut the volume change at
        T = 3 from -4.25 % to -1.22 % and the front's RMS deviation from
        0.220 to 0.209, for 17 % more CPU time (0.7 with removal at 0.3 h
        moved the front 0.46 ahead of the experiment, so removal is off).
    insert_every : int
        Check for node insertion every this many steps. The elements are
        chosen on the step's tessellation and the nodes join at the end of
        the step (state interpolated from its result), so the next step's
        tessellation includes them.
    insert_at : {"end", "start"}
        When the inserted nodes join: at the end of the step (default, state
        interpolated from its result; no extra tessellation) or at its start
        (state interpolated from the current one, then the step's nodes are
        tessellated again, which costs a second tessellation on every step
        that inserts).
    remove_gamma : float, optional
        Node management: merge fluid nodes closer than ``remove_gamma * h``
        (state averaged) and remove fluid nodes that close to a wall node.
        ``None``: off.
    floor_film : {"hydrostatic", "zero", None}
        Pressure of floor wall nodes whose fluid neighbours are all
        free-surface nodes (under a film one node thick, e.g. the tip of a
        dam-break surge): set to the film's hydrostatic pressure ``ρ|g|δ``
        (default), set to 0, or solved for like any wall node (``None``, the
        behaviour before; see :meth:`FlowSolver._floor_film`). Measured on
        the slip dam break, max |ΔZ| of the front between levels a/10-a/20,
        a/20-a/40, a/40-a/80: 0.224 / 0.100 / 0.035 hydrostatic against
        0.092 / 0.107 / 0.069 solved, and the a/40 front's spread over
        round-off perturbations 0.341-0.347 against 0.327-0.392 (max lead);
        ``"zero"`` lets the film fall onto the floor (a/40 lead 0.388, ΔV
        -1.9 %).
    max_halvings : int
        Halvings of ``Δt`` tried when an element would invert.
    inversion_tol : float
        An element counts as inverted when its signed determinant falls
        below ``-inversion_tol * h**dim``.
    delaunay : {"auto", "qhull", "triangle"}
        Delaunay backend of the tessellations (see
        :data:`mfem_py.tessellation.DELAUNAY_BACKENDS`; ``"auto"``: Triangle
        in 2-D when installed, else Qhull).
    amg : {"sa", "rs"}, optional
        AMG of the pressure solve (default: two-level unsmoothed aggregation
        in 2-D, Ruge–Stüben in 3-D; see :data:`FLOW_AMG_OPTIONS`).
    amg_options : dict, optional
        PyAMG options of the pressure solve (default
        ``FLOW_AMG_OPTIONS[amg]``).
    rtol : float
        CG tolerance of the pressure solve, relative to the right-hand side
        of the pressure *increment* ``pⁿ⁺¹ − θ pⁿ`` (solved from a zero
        guess: the same iterates as ``pⁿ⁺¹`` from ``pⁿ``). Relative to the
        full right-hand side, which the hydrostatic ``θ K pⁿ`` dominates at
        rest, a 1e-6 tolerance left an O(1e-6) pressure error that let the
        lattice tank at rest drift (0.036 √(gH) after 1 s); relative to the
        increment the tank stays at rest to 1e-14 √(gH). In the dam break
        the increment's right-hand side is 0.36-0.86 of the full one (a/34),
        so 1e-6 here is slightly stricter than 1e-6 of the full system,
        which, against 1e-8, took 24 instead of 32 CG iterations at a/40 and
        left the a/10 and a/20 fronts, heights and volumes unchanged to three
        decimals.
    """

    state: ParticleState
    fluid: FluidProperties
    h: float
    alpha: float = 1.25
    theta: float = 1.0
    cfl: float = 0.25
    dt_max: float = 1e-3
    dt_min: float = 1e-6
    wall: str = "slip"
    domain: tuple = None
    wall_top: float = np.inf
    merge_tol: float = 1e-6
    stabilization: float = 1.0
    insert_omega: float = 1.0
    insert_every: int = 1
    insert_at: str = "end"
    remove_gamma: float = None
    floor_film: str = "hydrostatic"
    max_halvings: int = 6
    inversion_tol: float = 0.01
    delaunay: str = "auto"
    amg: str = None
    amg_options: dict = None
    rtol: float = 1e-6
    t: float = 0.0
    step_count: int = 0
    history: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    removed_total: int = 0
    node_insertions: int = 0
    node_mass: float = None
    node_removals: int = 0
    wall_corrections: int = 0
    merged_total: int = 0

    def __post_init__(self):
        check_positive(self.h, "h")
        check_positive(self.alpha, "alpha")
        check_positive(self.cfl, "cfl")
        check_positive(self.dt_max, "dt_max")
        if not 0.0 <= self.theta <= 1.0:
            raise ValueError(f"theta must lie in [0, 1], got {self.theta}")
        if self.wall not in ("slip", "noslip"):
            raise ValueError(f"wall must be 'slip' or 'noslip', got {self.wall!r}")
        s = self.state
        d = s.x.shape[1]
        if len(self.fluid.gravity) != d:
            raise ValueError(f"gravity has {len(self.fluid.gravity)} components, points are {d}-D")
        if self.domain is not None:
            lo, hi = (np.asarray(b, float) for b in self.domain)
            self.domain = (lo, hi)
            out = self._outside(s.x) & s.fluid
            if out.any():
                raise ValueError(f"{int(out.sum())} fluid node(s) lie outside the domain at the "
                                 f"start, first ids {s.ids[out][:5].tolist()}")
        nrm = np.linalg.norm(s.wall_normal, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            s.wall_normal = np.where(nrm[:, None] > 0, s.wall_normal / nrm[:, None], 0.0)
        delaunay_backend(d, self.delaunay)  # a clear error for a bad name now, not at step 1
        if self.floor_film not in ("hydrostatic", "zero", None):
            raise ValueError(f"floor_film must be 'hydrostatic', 'zero' or None, got "
                             f"{self.floor_film!r}")
        if self.insert_at not in ("end", "start"):
            raise ValueError(f"insert_at must be 'end' or 'start', got {self.insert_at!r}")
        self._gravity = np.asarray(self.fluid.gravity, float)
        self._orders = _FLOW_ORDERS[d]
        if self.amg is None:
            self.amg = "sa" if d == 2 else "rs"
        if self.amg not in FLOW_AMG_OPTIONS:
            raise ValueError(f"amg must be 'sa' or 'rs', got {self.amg!r}")
        self._amg_options = (FLOW_AMG_OPTIONS[self.amg] if self.amg_options is None
                             else self.amg_options)
        self._up = -self._gravity / np.linalg.norm(self._gravity)
        for k in ("tessellation", "tess_delaunay", "tess_merge", "tess_alpha", "node_management",
                  "assembly", "pressure_setup", "pressure_solve", "rest"):
            self.timings.setdefault(k, 0.0)
        self.timings.setdefault("cpu", 0.0)

    # ------------------------------------------------------------ helpers
    def _outside(self, x):
        lo, hi = self.domain
        return np.any((x < lo) | (x > hi), axis=1)

    def tessellate(self, validate=True):
        """Tessellation of the current nodes (alpha-shape with walls)."""
        s = self.state
        return Tessellation(s.x, alpha=self.alpha, h=self.h, is_wall=s.is_wall,
                            validate=validate, delaunay=self.delaunay)

    def _tessellate_merged(self):
        """Tessellate; if two nodes are closer than ``merge_tol * h``, merge them and
        tessellate again. Returns ``(tess, n_merged)``.

        The shortest Delaunay edge is the smallest node distance, so the
        tessellation itself tells whether a merge is needed; the k-d tree
        search for the pairs runs only then (it cost 0.9 ms per step).
        """
        tol = self.merge_tol * self.h
        try:
            tess = self.tessellate(validate=False)
            if tess.min_edge >= tol:
                return tess, 0
        except ValueError:  # coincident within round-off: Qhull left nodes out
            pass
        merged = self._merge_coincident()
        return self.tessellate(validate=False), merged

    def _add_tess_timings(self, tess):
        for k, v in tess.timings.items():
            self.timings["tess_" + k] += v
        return sum(tess.timings.values())

    def cfl_dt(self):
        """Largest stable step ``min(dt_max, C h / max|v_fluid|)``."""
        s = self.state
        vmax = float(np.max(np.linalg.norm(s.v[s.fluid], axis=1), initial=0.0))
        return self.dt_max if vmax == 0 else min(self.dt_max, self.cfl * self.h / vmax)

    def set_initial_pressure(self):
        """Set ``p`` to the rest pressure of the initial configuration."""
        tess = self.tessellate()
        # Ruge–Stüben: PyAMG's smoothed aggregation estimates a spectral radius
        # from a random vector, which made repeated runs differ from step 1 on.
        self.state.p = initial_pressure(tess, self.fluid.density, self._gravity, "rs",
                                        self.state.wall_normal)
        self.volume0 = tess.volume
        A = Assembler(tess)
        ML = A.M_lumped()
        fl = self.state.fluid
        self.node_mass = self.fluid.density * float(np.sum(ML[fl])) / max(int(fl.sum()), 1)
        return tess

    def _merge_coincident(self):
        s = self.state
        pairs = cKDTree(s.x).query_pairs(self.merge_tol * self.h, output_type="ndarray")
        if len(pairs) == 0:
            return 0
        # Keep the first of each pair (a wall node if either is one): average the state.
        i, j = pairs[:, 0], pairs[:, 1]
        swap = s.is_wall[j] & ~s.is_wall[i]
        i, j = np.where(swap, j, i), np.where(swap, i, j)
        drop = np.zeros(len(s.ids), bool)
        drop[j] = True
        keep_i = ~drop[i]
        i, j = i[keep_i], j[keep_i]
        fl = ~s.is_wall[i]
        s.x[i[fl]] = 0.5 * (s.x[i[fl]] + s.x[j[fl]])
        s.v[i] = 0.5 * (s.v[i] + s.v[j])
        s.p[i] = 0.5 * (s.p[i] + s.p[j])
        self.state = s.subset(~drop)
        logger.info("step %d: merged %d coincident node pair(s)", self.step_count, int(drop.sum()))
        return int(drop.sum())

    def _wall_fluid_pairs(self, tess):
        """``(i, j)``: wall node ``i`` and fluid node ``j`` sharing a kept simplex
        (a pair listed once per shared simplex)."""
        w = self.state.is_wall
        simp = tess.simplices[tess.kept_simplices]
        nw = w[simp].sum(axis=1)
        simp = simp[(nw > 0) & (nw < simp.shape[1])]  # simplices with wall and fluid nodes
        d1 = simp.shape[1]
        i = np.repeat(simp, d1, axis=1).ravel()
        j = np.tile(simp, (1, d1)).ravel()
        m = w[i] & ~w[j]
        return i[m], j[m]

    def _wall_averager(self, pairs):
        """``v -> (n_wall, dim)``: each wall node's mean of the velocities of its fluid neighbours.

        Neighbours share a kept simplex (``pairs`` from
        :meth:`_wall_fluid_pairs`; a neighbour counted once per shared
        simplex); wall nodes with none get 0. Used for the slip condition: a
        wall node's velocity is the tangential part of the mean velocity of
        the fluid nodes next to it (kinematic slip). Integrating the wall
        nodes' own momentum equations instead is unstable: a dry wall node
        reached only through a corner element has a tiny lumped mass
        (measured: wall speeds of 1e1 m/s within 190 steps of a dam break at
        h = a/20). Pairs and ``bincount`` instead of a sparse ``(N, N)``
        matrix: 0.19 instead of 0.58 ms per step (build and two uses) on
        2,900 nodes.
        """
        i, j = pairs
        w = self.state.is_wall
        n = len(w)
        walls = np.flatnonzero(w)
        cnt = np.bincount(i, minlength=n)[walls]
        inv = np.where(cnt > 0, 1.0 / np.maximum(cnt, 1), 0.0)

        def average(v):
            return np.column_stack([np.bincount(i, weights=v[j, k], minlength=n)[walls]
                                    for k in range(v.shape[1])]) * inv[:, None]
        return average

    def _floor_film(self, tess, pairs):
        """Floor wall nodes under a film one node thick, and their pressure.

        A floor node (normal within 60° of the upward direction) whose fluid
        neighbours are all free-surface nodes lies under a layer whose top
        is its own fluid nodes. Its pressure is then set, not solved for:
        the hydrostatic pressure ``ρ |g| δ`` of the film, ``δ`` the mean
        height of those neighbours above it (each counted once per shared
        simplex, as in the slip average) (``floor_film="hydrostatic"``),
        or 0 (``"zero"``). Solved for (``None``), the continuity equation of
        the film's flat elements put 1e4 Pa under the front of the a/20 dam
        break (3.5x the column's own bottom pressure), alternating in sign
        from step to step, which kicked the front nodes by up to 0.7 m/s a
        step. Returns ``(mask, values)``, ``values`` of shape ``(N,)``, or ``None``
        when they are all zero.
        """
        s = self.state
        n = len(s.ids)
        if self.floor_film is None:
            return np.zeros(n, bool), None
        i, j = pairs
        nfl = np.bincount(i, minlength=n)
        interior = np.bincount(i, weights=~tess.free_surface[j], minlength=n)
        film = s.is_wall & is_floor(s.wall_normal, self._up) & (nfl > 0) & (interior == 0)
        if self.floor_film == "zero" or not film.any():
            return film, None  # zero Dirichlet values: the solve skips their product
        dz = np.maximum((s.x[j] - s.x[i]) @ self._up, 0.0)
        mean_dz = np.bincount(i, weights=dz, minlength=n) / np.maximum(nfl, 1)
        values = np.zeros(n)
        values[film] = self.fluid.density * float(np.linalg.norm(self._gravity)) * mean_dz[film]
        return film, values

    def _remove_close(self):
        """Node management: merge fluid pairs closer than ``remove_gamma*h``, drop
        fluid nodes closer than that to a wall node. Returns the number removed."""
        s = self.state
        pairs = cKDTree(s.x).query_pairs(self.remove_gamma * self.h, output_type="ndarray")
        if len(pairs) == 0:
            return 0
        i, j = pairs[:, 0], pairs[:, 1]
        wi, wj = s.is_wall[i], s.is_wall[j]
        drop = np.zeros(len(s.ids), bool)
        drop[np.r_[j[wi & ~wj], i[~wi & wj]]] = True  # fluid node next to a wall node
        ff = ~wi & ~wj
        i, j = i[ff], j[ff]
        ok = ~drop[i] & ~drop[j]
        i, j = i[ok], j[ok]
        # merge only pairs whose nodes are in no other pair (the rest next step)
        cnt = np.bincount(np.r_[i, j], minlength=len(s.ids))
        single = (cnt[i] == 1) & (cnt[j] == 1)
        i, j = i[single], j[single]
        s.x[i] = 0.5 * (s.x[i] + s.x[j])
        s.v[i] = 0.5 * (s.v[i] + s.v[j])
        s.p[i] = 0.5 * (s.p[i] + s.p[j])
        drop[j] = True
        n = int(drop.sum())
        if n:
            self.state = s.subset(~drop)
            self.node_removals += n
            logger.debug("step %d: node management removed %d node(s)", self.step_count + 1, n)
        return n

    def _insertion_sites(self, tess):
        """Node management: the kept elements to split this step.

        Every kept fluid element whose measure per sub-simplex exceeds
        ``insert_omega * h**dim`` gets a node at its centroid. Returns
        ``(xc, groups)`` with the centroids ``(M, dim)`` and, per element
        size, ``(rows, enodes, N)``: the rows of ``xc``, the element nodes
        and their shape-function values at the centroid (the nodal mean on
        a simplex); ``None`` when nothing is to be inserted.
        """
        from .shape import laplace_shape_2d, laplace_shape_3d

        s = self.state
        d = tess.dim
        has_fluid = np.logical_or.reduceat(~s.is_wall[tess.element_node_index],
                                           tess.element_ptr[:-1])
        # measure per sub-simplex, so that a lattice square (two half-squares) is not "big"
        nsub = np.maximum(np.diff(tess.element_simplex_ptr), 1)
        big = np.flatnonzero(tess.kept & has_fluid &
                             (tess.element_measure / nsub > self.insert_omega * self.h ** d))
        if big.size == 0:
            return None
        sizes = tess.element_size[big]
        groups, elems, start = [], [], 0
        for m in np.unique(sizes):  # a few element sizes
            e = big[sizes == m]
            elems.append(e)
            enodes = tess.element_node_index[tess.element_ptr[e][:, None] + np.arange(m)]
            xc = tess.element_centroid[e]
            if m == d + 1:
                N = np.full((len(e), m), 1.0 / m)
            elif d == 2:
                N, _ = laplace_shape_2d(xc, tess.points[enodes], owner=np.arange(len(e)))
            else:
                facets, fowner = tess.element_surface
                first = np.searchsorted(fowner, e)
                faces = facets[first[:, None] + np.arange(2 * m - 4)]
                N, _ = laplace_shape_3d(xc, tess.points[enodes], faces, owner=np.arange(len(e)))
            groups.append((np.arange(start, start + len(e)), enodes, N))
            start += len(e)
        return tess.element_centroid[np.concatenate(elems)], groups

    @staticmethod
    def _inserted_state(sites, v, p, dt):
        """Positions, velocities and pressures of the nodes inserted at ``sites``
        at the end of a step: ``v``, ``p`` interpolated with the element's
        shape functions at the centroid, which then moves with that velocity
        (for a simplex, exactly to the centroid of the moved nodes)."""
        xc, groups = sites
        vc = np.empty_like(xc)
        pc = np.empty(len(xc))
        for rows, enodes, N in groups:
            vc[rows] = np.einsum("em,emd->ed", N, v[enodes])
            pc[rows] = np.einsum("em,em->e", N, p[enodes])
        return xc + dt * vc, vc, pc

    def _append_fluid_nodes(self, x, v, p):
        """Append fluid nodes (new ids) to the state; returns the new state."""
        s = self.state
        k, d = x.shape
        self.state = ParticleState(
            np.r_[s.ids, s.ids.max() + 1 + np.arange(k)], np.vstack([s.x, x]),
            np.vstack([s.v, v]), np.r_[s.p, p], np.r_[s.is_wall, np.zeros(k, bool)],
            np.vstack([s.wall_normal, np.zeros((k, d))]))
        self.node_insertions += k
        logger.debug("step %d: node management inserted %d node(s)", self.step_count + 1, k)
        return self.state

    def _apply_walls(self, v, averager):
        """Wall velocities: zero (no-slip) or the tangential mean of fluid neighbours (slip)."""
        s = self.state
        w = s.is_wall
        if self.wall == "noslip":
            v[w] = 0.0
            return v
        n = s.wall_normal[w]
        vw = averager(v)
        vw -= np.sum(vw * n, axis=1)[:, None] * n
        vw[np.all(n == 0, axis=1)] = 0.0
        v[w] = vw
        return v

    def _inversion_check(self, tess):
        """``disp -> number of kept simplices that the displacement would invert``.

        Counted only beyond ``inversion_tol * h**dim`` (in units of the signed
        determinant): an interior sliver of near-zero measure can flip under
        any motion, which the next re-tessellation repairs; a time step that
        is too large inverts elements by an O(h^dim) amount. The undeformed
        edges and determinants are computed once per step, not per halving.
        """
        d = tess.dim
        simp = tess.simplices[tess.kept_simplices]
        # Elements on a wall facet are left out: one of them "inverts" when a
        # fluid node crosses the wall line, which the wall correction handles.
        simp = simp[self.state.is_wall[simp].sum(axis=1) < d]
        x0 = tess.points[simp]
        e0 = x0[:, 1:] - x0[:, :1]
        det0 = _edge_det(e0)
        # Slivers (|det| < 0.1 h^d) are left out too: the bottom layer of a
        # spreading flow is compressed onto the floor (Lagrangian kinematics),
        # and its slivers flip as nodes slide past wall nodes (measured at
        # h = a/20 near T = 2: 8 of 30 steps halved for such slivers), which the
        # next re-tessellation repairs; a too-large step inverts sound elements.
        sound = np.abs(det0) >= 0.1 * self.h ** d
        simp, e0, sgn = simp[sound], e0[sound], np.sign(det0[sound])
        tol = -self.inversion_tol * self.h ** d

        def count(disp):
            u = disp[simp]
            return int(np.sum(sgn * _edge_det(e0 + (u[:, 1:] - u[:, :1])) < tol))
        return count

    # --------------------------------------------------------------- step
    def step(self, dt=None):
        """Advance one step; returns its :class:`StepRecord`."""
        c0 = time.process_time()
        tw = time.perf_counter()
        s = self.state
        bad = ~(np.isfinite(s.x).all(axis=1) & np.isfinite(s.v).all(axis=1) & np.isfinite(s.p))
        if bad.any():
            raise FlowError(f"NaN/inf in the state of {int(bad.sum())} node(s) (ids "
                            f"{s.ids[bad][:5].tolist()}) at step {self.step_count + 1}, "
                            f"t = {self.t:.6g} s")
        s = self.state
        rho, mu, g = self.fluid.density, self.fluid.viscosity, self._gravity
        limit = self.cfl_dt()
        if limit < self.dt_min:
            vmax = self.cfl * self.h / limit
            raise FlowError(f"time step collapsed to {limit:.3e} s (< dt_min = {self.dt_min:.1e} s; "
                            f"max fluid speed {vmax:.3g} m/s) at step {self.step_count + 1}, "
                            f"t = {self.t:.6g} s: the run has become unstable")
        if dt is None:
            dt = limit
        else:
            check_positive(dt, "dt")
            if dt > limit * (1 + 1e-12):
                logger.warning("requested dt = %.3e s exceeds the CFL/cap limit %.3e s; clamped",
                               dt, limit)
                dt = limit
        t0 = time.perf_counter()
        if self.remove_gamma:
            self._remove_close()
        insert = bool(self.insert_omega) and self.step_count % self.insert_every == 0
        tess, merged = self._tessellate_merged()
        s = self.state
        self._add_tess_timings(tess)
        sites = None
        if insert:
            tn = time.perf_counter()
            sites = self._insertion_sites(tess)
            staged = 0.0
            if sites is not None and self.insert_at == "start":
                # the new nodes take part in this step: state from the current one,
                # then a second tessellation
                xn, vn, pn = self._inserted_state(sites, s.v, s.p, 0.0)
                self._append_fluid_nodes(xn, vn, pn)
                sites = None
                tess, merged2 = self._tessellate_merged()
                merged += merged2
                staged = self._add_tess_timings(tess)
                s = self.state
            self.timings["node_management"] += time.perf_counter() - tn - staged
        t1 = time.perf_counter()
        A = Assembler(tess, orders=self._orders, simplex_orders=_FLOW_SIMPLEX_ORDERS)
        K, ML, G = A.flow_operators()
        t2 = time.perf_counter()
        self.timings["tessellation"] += t1 - t0
        self.timings["assembly"] += t2 - t1
        active = tess.in_kept
        fluid = s.fluid
        iso = fluid & ~active
        # p = 0 on the free surface and where it meets the walls (contact line).
        p_zero = tess.free_surface | tess.contact_nodes(self._up, s.wall_normal)
        pairs = self._wall_fluid_pairs(tess)
        film, p_film = self._floor_film(tess, pairs)
        p_zero |= film  # Dirichlet nodes (value p_film on the film nodes, else 0)
        pins = floating_pins(K, p_zero | ~active, s.x @ self._up)
        if pins.size:
            p_zero[pins] = True
            logger.info("step %d: p = 0 at the top node of %d cluster(s) without a free "
                        "surface", self.step_count + 1, pins.size)
        p_old = np.where(active & ~p_zero, s.p, 0.0)
        ML_safe = np.where(ML > 0, ML, 1.0)[:, None]
        d = s.x.shape[1]
        Kv = np.column_stack([K @ s.v[:, k] for k in range(d)])
        Gp = np.column_stack([G[k] @ p_old for k in range(d)])
        acc = g[None, :] - self.theta / rho * Gp / ML_safe  # gravity and pressure
        Kdiag = K.diagonal()
        Kp_old = K @ p_old if self.theta > 0 else 0.0
        Kpress = K
        if self.stabilization > 0:
            c = self.stabilization  # K + c (K - Σ G_dᵀ M_L⁻¹ G_d), in one pass
            Kpress = sp.csr_matrix((1.0 + c) * K - c * _projected_gradient_product(G, ML))
        Kpress_p_old = Kpress @ p_old if self.theta > 0 else 0.0
        averager = self._wall_averager(pairs) if self.wall == "slip" else None
        inverted = self._inversion_check(tess)
        halvings = 0
        solve_cache = {}  # a halving changes only the right-hand side
        t_setup = t_solve = 0.0
        while True:
            v_star = viscous_predictor(s.v, Kv, Kdiag, ML, mu / rho, dt, acc)
            v_star[~active] = 0.0
            v_star = self._apply_walls(v_star, averager)
            # Solved for the increment dp = p_new - θ p_old (zero initial guess: the
            # same Krylov iterates as p_new from p_old), so that the CG tolerance is
            # relative to what changes, not to the hydrostatic part K p_old.
            rhs = -(rho / dt) * divergence(G, v_star) + self.theta * (Kp_old - Kpress_p_old)
            dp, info = solve_dirichlet(Kpress, rhs, p_zero, 0.0 if p_film is None else p_film,
                                       method=self.amg,
                                       rtol=self.rtol, cache=solve_cache,
                                       amg_options=self._amg_options, amg_matrix=K,
                                       smoothing=FLOW_SMOOTHING[self.amg])
            t_setup += info.setup_time
            t_solve += info.solve_time
            p_new = self.theta * p_old + dp
            corr = np.column_stack([G[k] @ dp for k in range(d)]) / ML_safe
            v_new = v_star - (dt / rho) * corr
            v_new[~active] = 0.0
            v_new = self._apply_walls(v_new, averager)
            v_new[iso] = s.v[iso] + dt * g
            if not (np.all(np.isfinite(v_new)) and np.all(np.isfinite(p_new))):
                raise FlowError(f"NaN/inf in the solution at step {self.step_count + 1}, "
                                f"t = {self.t:.6g} s")
            disp = np.where(fluid[:, None], dt * v_new, 0.0)
            n_inv = inverted(disp)
            if n_inv == 0:
                break
            if halvings >= self.max_halvings or 0.5 * dt < self.dt_min:
                raise FlowError(f"{n_inv} element(s) invert at step {self.step_count + 1}, "
                                f"t = {self.t:.6g} s, even after {halvings} halvings of dt "
                                f"(dt = {dt:.3e} s)")
            halvings += 1
            dt *= 0.5
            logger.info("step %d: %d element(s) would invert; dt halved to %.3e s",
                        self.step_count + 1, n_inv, dt)
        s.v = v_new
        s.p = np.where(active, p_new, 0.0)
        s.x = s.x + disp
        if sites is not None:
            # The new nodes join at the end of the step (one tessellation per
            # step: inserting them before the solve cost a second one on half
            # the steps), with the state interpolated from this step's result.
            xn, vn, pn = self._inserted_state(sites, v_new, s.p, dt)
            s = self._append_fluid_nodes(xn, vn, pn)
            fluid_now = np.r_[fluid, np.ones(len(xn), bool)]
            disp_now = np.vstack([disp, dt * vn])
        else:
            fluid_now, disp_now = fluid, disp
        removed = corrected = 0
        if self.domain is not None:
            out = self._outside(s.x) & fluid_now
            back = out & (s.x[:, -1] <= self.wall_top)
            if back.any():
                # Undo the normal part of the step: the node slides along the wall.
                corrected = int(back.sum())
                lo, hi = self.domain
                xb, x0b, vb = s.x[back], s.x[back] - disp_now[back], s.v[back]
                crossed = (xb < lo) | (xb > hi)
                xb[crossed] = x0b[crossed]
                vb[crossed] = 0.0
                s.x[back], s.v[back] = xb, vb
                logger.info("step %d: %d fluid node(s) would cross a wall; normal motion undone",
                            self.step_count + 1, corrected)
                out &= ~back
            if out.any():
                removed = int(out.sum())
                logger.warning("step %d: %d fluid node(s) left the domain and were removed "
                               "(ids %s)", self.step_count + 1, removed, s.ids[out][:5].tolist())
                self.state = s = s.subset(~out)
        self.removed_total += removed
        self.wall_corrections += corrected
        self.merged_total += merged
        self.t += dt
        self.step_count += 1
        # Energies with a constant mass per fluid node (rho V0 / N_fluid at the
        # start): the lumped masses shift between fluid and wall nodes with
        # every re-tessellation, which would make the energy jump.
        if self.node_mass is None:
            self.node_mass = rho * float(np.sum(ML[fluid])) / max(int(fluid.sum()), 1)
        m = self.node_mass * fluid
        vel = v_new
        x_new = tess.points + disp
        rec = StepRecord(
            step=self.step_count, t=self.t, dt=dt, n_nodes=len(s.ids),
            n_fluid=int(s.fluid.sum()), volume=tess.volume,
            kinetic_energy=float(0.5 * np.sum(m * np.sum(vel ** 2, axis=1))),
            potential_energy=float(-np.sum(m * (x_new @ g))),
            max_speed=float(np.max(np.linalg.norm(vel[fluid], axis=1), initial=0.0)),
            cg_iterations=info.iterations, cg_residual=info.residual, halvings=halvings,
            removed=removed, merged=merged, n_free_surface=int(tess.free_surface.sum()),
            n_isolated=int(iso.sum()))
        self.history.append(rec)
        self.last_tessellation = tess
        total = time.perf_counter() - tw
        self.timings["pressure_setup"] += t_setup
        self.timings["pressure_solve"] += t_solve
        self.timings["rest"] += total - (t2 - t0) - t_setup - t_solve
        self.timings["cpu"] += time.process_time() - c0
        self.timings["wall"] = self.timings.get("wall", 0.0) + total
        return rec

    def run(self, t_end, callback=None, max_steps=None):
        """Step until ``t_end`` (s); ``callback(solver, record)`` after every step."""
        check_positive(t_end, "t_end")
        while self.t < t_end * (1 - 1e-12):
            if max_steps is not None and self.step_count >= max_steps:
                break
            dt = min(self.cfl_dt(), t_end - self.t)
            rec = self.step(dt)
            if callback is not None:
                callback(self, rec)
        return self.history
