"""The fractional-step MFEM flow solver: one step as a sequence of named phases."""
from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from ..assembly import Assembler, divergence
from ..solvers import Condensation, default_pressure_solver, linear_solver
from ..tessellation import Tessellation, delaunay_backend
from ..walls import Walls
from . import boundary, nodes
from .config import FlowConfig, FluidProperties
from .contact import ContactRule, kept_edges
from .levelset import LevelSetFilter
from .energy import initial_node_masses, mechanical_energy
from .operators import floating_pins, initial_pressure, stabilized_pressure_matrix, \
    viscous_predictor
from .state import ParticleState

logger = logging.getLogger(__name__)

__all__ = ["FlowSolver", "FlowError", "StepRecord", "FlowCounters"]

#: One quadrature for all flow operators (K, M_L, G), so one basis per step:
#: the centroid rule is exact for them on simplices; on 2-D boxes (Q1) order
#: 3 integrates K (degree 2), M_L (2) and G (3) exactly, in 3-D order 5.
_FLOW_SIMPLEX_ORDERS = {"K": 1, "M": 1, "G": 1, "load": 1}
_FLOW_ORDERS = {2: {"K": 3, "M": 3, "G": 3}, 3: {"K": 5, "M": 5, "G": 5}}

#: Timing keys of :attr:`FlowSolver.timings` (wall seconds, ``cpu``: CPU seconds).
TIMING_KEYS = ("tessellation", "tess_delaunay", "tess_merge", "tess_alpha", "node_management",
               "assembly", "pressure_setup", "pressure_solve", "rest", "cpu", "wall")


#: The arrays of a :class:`ParticleState`, in its constructor's order.
_NODE_FIELDS = ("ids", "x", "v", "p", "is_wall", "wall_normal", "wall_id", "mass")


class FlowError(RuntimeError):
    """A run cannot continue (NaN, an inversion that halving cannot cure)."""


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
    isolated_volume: float = 0.0   #: the isolated fluid nodes' m/ρ
    fluid_mass: float = 0.0        #: total mass of the fluid nodes
    #: PE that the volume correction's displacement adds (J; its velocity is unchanged)
    correction_energy: float = 0.0
    #: KE + PE change by node management (insertion, shifting, keep-out, merges; J)
    management_energy: float = 0.0


@dataclass
class FlowCounters:
    """Run totals of the events of node management and wall treatment."""

    removed: int = 0           #: fluid nodes that left the domain
    inserted: int = 0          #: nodes inserted into large elements
    node_removals: int = 0     #: nodes merged or removed by node management
    wall_corrections: int = 0  #: node-steps whose wall crossing was undone
    merged: int = 0            #: nodes merged as coincident
    halvings: int = 0          #: time-step halvings
    sheet_clips: int = 0       #: side-wall node-steps whose sheet pressure was limited


@dataclass
class _Step:
    """What the phases of one step share (built by :meth:`FlowSolver._tessellate`)."""

    tess: Tessellation
    merged: int
    node_time: float = 0.0
    sites: object = None
    Kpress: object = None
    cond: object = None
    K: object = None
    ML: np.ndarray = None
    G: list = None
    active: np.ndarray = None
    p_zero: np.ndarray = None
    p_film: np.ndarray = None
    pairs: tuple = None
    averager: object = None
    shear: object = None
    #: (PE the volume correction added, KE + PE after the move, before node management)
    energies: tuple = (0.0, 0.0)


class FlowSolver:
    """Fractional-step MFEM solver for free-surface flow.

    Every step runs the phases :meth:`_tessellate` (re-tessellation with
    coincident nodes merged, insertion sites), :meth:`_assemble` (``K``,
    ``M_L``, ``G``), :meth:`_boundary_conditions` (pressure-Dirichlet set,
    wall averages), then the predictor (:func:`viscous_predictor`), the
    pressure Poisson solve and the correction, retried with half the step
    while an element would invert, and :meth:`_move`, :meth:`_manage_nodes`
    (insertion, shifting, keep-out), :meth:`_thin_out` (close pairs merged)
    and :meth:`_record`. See :mod:`mfem_py.flow` for the scheme.

    Parameters
    ----------
    state : ParticleState
    fluid : FluidProperties
    config : FlowConfig or float
        The numerical parameters, or the node spacing ``h`` (m) with the
        other parameters of :class:`FlowConfig` as keyword ``options``.
    walls : Walls, optional
        The walls that the wall nodes belong to (``state.wall_id``): their
        conditions set the wall velocities and pressure rules, their
        geometry keeps fluid nodes out (a move that crosses a wall keeps
        only its tangential part) and their domain removes fluid nodes that
        left the case. Default: one free-slip wall without geometry.
    pressure_solver : LinearSolver or str or tuple, optional
        Strategy of the pressure solve (:func:`mfem_py.solvers.linear_solver`);
        default :func:`mfem_py.solvers.default_pressure_solver`.
    h : float, optional
        Node spacing when ``config`` is not given.
    **options
        :class:`FlowConfig` parameters when ``config`` is ``h``.
    """

    def __init__(self, state, fluid, config=None, *, h=None, walls=None, pressure_solver=None,
                 **options):
        if not isinstance(config, FlowConfig):
            if config is not None and h is not None:
                raise TypeError("give the spacing once: config=h or h=...")
            config = FlowConfig(h=config if h is None else h, **options)
        elif options or h is not None:
            raise TypeError(f"options {sorted(options)} given with a FlowConfig; use "
                            f"dataclasses.replace(config, ...)")
        if not isinstance(state, ParticleState):
            raise TypeError(f"state must be a ParticleState, got {type(state).__name__}")
        if not isinstance(fluid, FluidProperties):
            raise TypeError(f"fluid must be FluidProperties, got {type(fluid).__name__}")
        self.config = config
        self.fluid = fluid
        d = state.x.shape[1]
        if len(fluid.gravity) != d:
            raise ValueError(f"gravity has {len(fluid.gravity)} components, points are {d}-D")
        delaunay_backend(d, config.delaunay)  # a clear error for a bad backend now
        if config.levelset_band is not None and d != 2:
            raise ValueError(f"levelset_band: the level-set filter is implemented for 2-D "
                             f"clouds, points are {d}-D")
        self.walls = Walls.unbounded() if walls is None else walls
        if not isinstance(self.walls, Walls):
            raise TypeError(f"walls must be a mfem_py.walls.Walls, got {type(walls).__name__}")
        if state.is_wall.any() and state.wall_id.max() >= len(self.walls):
            raise ValueError(f"wall_id {state.wall_id.max()} given for {len(self.walls)} wall(s)")
        out = (self.walls.escaped(state.x) | self.walls.solid(state.x)) & state.fluid
        if out.any():
            raise ValueError(f"{int(out.sum())} fluid node(s) lie outside the domain at the "
                             f"start, first ids {state.ids[out][:5].tolist()}")
        nrm = np.linalg.norm(state.wall_normal, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            state.wall_normal = np.where(nrm[:, None] > 0, state.wall_normal / nrm[:, None], 0.0)
        self.state = state
        self.pressure_solver = default_pressure_solver(d) if pressure_solver is None else \
            linear_solver(pressure_solver)
        self._gravity = np.asarray(fluid.gravity, float)
        self._up = fluid.up
        self._orders = _FLOW_ORDERS[d]
        #: Simulated time (s) and steps taken.
        self.t = 0.0
        self.step_count = 0
        #: Mean mass per fluid node at the start (kg, per metre in 2-D).
        self.node_mass = None
        #: Fluid volume at the start (alpha-shape measure, m^dim).
        self.volume0 = None
        self._contact_edges = None  # kept node pairs (ids) of the last step, for alpha_contact
        self._levelset_simplices = None  # kept simplices (ids) of the last step, levelset_band
        #: The last step's tessellation (of its start-of-step positions).
        self.tessellation = None
        #: End-of-step velocities of the nodes of :attr:`tessellation`, before the
        #: thin-out (None when a node left the domain in that step).
        self.end_velocity = None
        self.history = []
        self.counters = FlowCounters()
        self.timings = dict.fromkeys(TIMING_KEYS, 0.0)

    # ------------------------------------------------------------ queries
    @property
    def h(self):
        """Node spacing (m)."""
        return self.config.h

    def tessellate(self, validate=True):
        """Tessellation of the current nodes (alpha-shape with walls)."""
        s, c = self.state, self.config
        h = c.h
        if c.local_h:
            from .shifting import local_spacing
            h = local_spacing(s.x, c.h)
        return Tessellation(s.x, alpha=c.alpha, h=h, is_wall=s.is_wall, validate=validate,
                            delaunay=c.delaunay, delta=c.delta, merge=c.edt,
                            solid=self._solid if self.walls.has_solids else None,
                            keep=self._keep_rule())

    def _keep_rule(self):
        """The alpha-shape's rules that remember the last step (None: the plain test)."""
        s, c = self.state, self.config
        rules = []
        if c.alpha_contact and self._contact_edges is not None:
            rules.append(ContactRule(c.alpha_contact, self._contact_edges, s.ids))
        if c.levelset_band and self._levelset_simplices is not None:
            rules.append(LevelSetFilter(c.levelset_band, c.levelset_depth,
                                        self._levelset_simplices, s.ids))
        if len(rules) < 2:
            return rules[0] if rules else None

        def keep(tess, kept):
            for rule in rules:
                kept = rule(tess, kept)
            return kept
        return keep

    def _solid(self, x):
        """Points inside the walls' solid bodies now (None: the walls enclose none)."""
        return self.walls.solid_at(x, self.t)

    def cfl_dt(self):
        """Largest stable step ``min(dt_max, C h / max|v_fluid|)``."""
        s, c = self.state, self.config
        vmax = float(np.max(np.linalg.norm(s.v[s.fluid], axis=1), initial=0.0))
        return c.dt_max if vmax == 0 else min(c.dt_max, c.cfl * c.h / vmax)

    def set_initial_pressure(self):
        """Set ``p`` to the rest pressure of the initial configuration and the nodes'
        masses; returns its tessellation."""
        tess = self.tessellate()
        self.state.p = initial_pressure(tess, self.fluid.density, self._gravity,
                                        self.state.wall_normal)
        self._init_masses(tess)
        return tess

    def _init_masses(self, tess):
        """The fluid's mass ``ρ V₀`` split over the fluid nodes by their lumped volumes.

        The fluid nodes' lumped volumes add up to less than ``V₀``: the rest
        sits on the wall nodes and shifts with every re-tessellation, so the
        fluid nodes carry it (a proportional split), and the fluid mass stays
        ``ρ V₀`` (node management moves mass, it never creates it).
        """
        s = self.state
        ML = Assembler(tess).M_lumped()
        self.volume0 = tess.volume
        s.mass = initial_node_masses(ML, s.is_wall, self.fluid.density, tess.volume)
        fl = s.fluid
        self.node_mass = self.fluid.density * float(np.sum(ML[fl])) / max(int(fl.sum()), 1)

    # ------------------------------------------------------------ phases
    def _check_state(self):
        s = self.state
        bad = ~(np.isfinite(s.x).all(axis=1) & np.isfinite(s.v).all(axis=1) & np.isfinite(s.p))
        if bad.any():
            raise FlowError(f"NaN/inf in the state of {int(bad.sum())} node(s) (ids "
                            f"{s.ids[bad][:5].tolist()}) at step {self.step_count + 1}, "
                            f"t = {self.t:.6g} s")

    def _time_step(self, dt):
        """The step to take: ``dt`` (clamped to the CFL limit) or the CFL limit itself."""
        c = self.config
        limit = self.cfl_dt()
        if limit < c.dt_min:
            vmax = c.cfl * c.h / limit
            raise FlowError(f"time step collapsed to {limit:.3e} s (< dt_min = {c.dt_min:.1e} s; "
                            f"max fluid speed {vmax:.3g} m/s) at step {self.step_count + 1}, "
                            f"t = {self.t:.6g} s: the run has become unstable")
        if dt is None:
            return limit
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be positive and finite, got {dt}")
        if dt > limit * (1 + 1e-12):
            logger.warning("requested dt = %.3e s exceeds the CFL/cap limit %.3e s; clamped",
                           dt, limit)
            return limit
        return dt

    def _tessellate_merged(self):
        """Tessellate; if two nodes are closer than ``merge_tol * h``, merge them and
        tessellate again. The shortest Delaunay edge is the smallest node distance,
        so the tessellation itself tells whether a merge is needed."""
        tol = self.config.merge_tol * self.config.h
        try:
            tess = self.tessellate(validate=False)
            if tess.min_edge >= tol:
                return tess, 0
        except ValueError:  # coincident within round-off: Qhull left nodes out
            pass
        self.state, merged = nodes.merge_coincident(self.state, tol)
        if merged:
            logger.info("step %d: merged %d coincident node pair(s)", self.step_count, merged)
        return self.tessellate(validate=False), merged

    def _thin_out(self, dense_ids=None):
        """Phase 8c: merge the nodes ``dense_ids`` with their nearest fluid neighbours,
        then fluid pairs closer than ``merge_gamma h`` (after, since a merged node moves
        to its pair's mass centre), push pairs closer than ``spread_gamma h`` apart (and
        merge again what that brings within ``merge_gamma h``), remove fluid nodes closer
        than ``wall_gamma h`` to a wall; mass and momentum go to the nodes that stay
        (:mod:`mfem_py.flow.nodes`).
        It runs at the end of the step, so that the cloud a step ends with (the one
        written, measured and tessellated next) has no such pairs."""
        c, s = self.config, self.state
        drop = np.zeros(len(s.ids), bool)
        if dense_ids is not None and dense_ids.size:  # first: a merged node moves
            dense = np.isin(s.ids, dense_ids)
            s.x, s.v, s.p, s.mass, drop = nodes.merge_dense(s.x, s.v, s.p, s.mass, s.fluid,
                                                            dense)
        if c.merge_gamma:
            drop |= self._merge_pairs(s, s.fluid & ~drop)
        if c.spread_gamma:
            s.x = self._spread(s, s.fluid & ~drop)
            if c.merge_gamma:  # a pushed node may end nearer a third than merge_gamma h
                drop |= self._merge_pairs(s, s.fluid & ~drop)
        if c.wall_gamma:
            fl = s.fluid & ~drop
            dw = np.full(len(s.ids), np.inf)
            dw[fl] = self.walls.distance(s.x[fl])[0]
            s.v, s.mass, near = nodes.remove_near_walls(s.x, s.v, s.mass, fl, dw,
                                                        c.wall_gamma * c.h)
            drop |= near
        n = int(drop.sum())
        if n:
            self.state = s.subset(~drop)
            self.counters.node_removals += n
            logger.debug("step %d: node management removed %d node(s)", self.step_count + 1, n)

    def _merge_pairs(self, s, fluid):
        """Merge the ``fluid`` pairs of ``s`` closer than ``merge_gamma h`` (in place);
        returns the mask of the nodes merged into their partners."""
        s.x, s.v, s.p, s.mass, merged = nodes.merge_close_pairs(
            s.x, s.v, s.p, s.mass, fluid, self.config.merge_gamma * self.config.h)
        return merged

    def _spread(self, s, movable):
        """Phase 8d: fluid pairs closer than ``spread_gamma h`` pushed apart to it, unless a
        node would end nearer a wall than the keep-out clearance (or ``0.2 h``) or outside
        the walls' domain: above a wall's top nothing else keeps a pushed node in the case."""
        c = self.config
        clear = (c.wall_clearance or 0.2) * c.h

        def allowed(y):
            return (self.walls.distance(y)[0] >= clear) & ~self.walls.escaped(y)

        x, moved = nodes.spread_close_pairs(s.x, s.mass, movable, c.spread_gamma * c.h,
                                            allowed)
        if moved:
            logger.debug("step %d: %d close pair(s) spread", self.step_count + 1, moved)
        return x

    def _dense_nodes(self, step):
        """Ids of the interior fluid nodes whose lumped measure is below ``dense_beta h^d``
        (None when off): where the cloud is denser than the spacing ``h`` asks for."""
        beta = self.config.dense_beta
        if not beta:
            return None
        tess = step.tess
        interior = tess.in_kept & ~tess.free_surface & ~tess.is_wall
        small = step.ML < beta * self.config.h ** tess.dim
        return self.state.ids[:len(tess.points)][interior & small]

    def _tessellate(self):
        """Phase 1: re-tessellation (coincident nodes merged), insertion sites."""
        c = self.config
        tess, merged = self._tessellate_merged()
        ids = self.state.ids[:len(tess.points)]
        if c.alpha_contact:  # the next step's contact rule knows this step's kept pairs
            self._contact_edges = kept_edges(tess, ids)
        if c.levelset_band:  # ... and its level-set filter this step's fluid
            self._levelset_simplices = ids[tess.simplices[tess.kept_simplices]]
        for k, v in tess.timings.items():
            self.timings["tess_" + k] += v
        step = _Step(tess, merged)
        if c.insert_omega and self.step_count % c.insert_every == 0:
            tn = time.perf_counter()
            step.sites = nodes.insertion_sites(tess, self.state.is_wall,
                                               c.insert_omega * c.h ** tess.dim,
                                               surface=c.insert_surface,
                                               radius=None if c.insert_radius is None
                                               else c.insert_radius * c.h)
            step.node_time = time.perf_counter() - tn
            self.timings["node_management"] += step.node_time
        return step

    def _assemble(self, step):
        """Phase 2: ``K``, ``M_L`` and ``G`` on the step's tessellation."""
        A = Assembler(step.tess, orders=self._orders, simplex_orders=_FLOW_SIMPLEX_ORDERS)
        step.K, step.ML, step.G = A.flow_operators()

    def _boundary_conditions(self, step):
        """Phase 3: the pressure-Dirichlet set and values, the wall averager and the wall shear.

        ``p = 0`` on the free surface and where it meets the walls (contact
        line), the film pressure under one-node films, ``p = 0`` at the top of
        clusters without a free surface. Walls with a wall function
        (:class:`~mfem_py.walls.WallFunction`) decelerate the fluid next to
        them in the predictor (:func:`~mfem_py.flow.boundary.wall_shear`).
        """
        s, tess, walls = self.state, step.tess, self.walls
        step.active = tess.in_kept
        contact = tess.contact_nodes(self._up, s.wall_normal)
        p_zero = tess.free_surface | (contact & walls.condition_mask(s.wall_id, "contact_line"))
        pairs = step.pairs = boundary.wall_fluid_pairs(tess, s.is_wall)
        rho_g = self.fluid.density * float(np.linalg.norm(self._gravity))
        film, step.p_film = boundary.floor_film(tess, pairs, s, self._up, rho_g,
                                                self.config.floor_film, self.config.drop_film)
        film &= walls.condition_mask(s.wall_id, "floor_film")
        if step.p_film is not None:
            step.p_film = np.where(film, step.p_film, 0.0)
        p_zero |= film
        pins = floating_pins(step.K, p_zero | ~step.active, s.x @ self._up)
        if pins.size:
            p_zero[pins] = True
            logger.info("step %d: p = 0 at the top node of %d cluster(s) without a free "
                        "surface", self.step_count + 1, pins.size)
        step.p_zero = p_zero
        uses_mean = any(w.condition.uses_fluid_mean for w in walls)
        step.averager = boundary.wall_averager(pairs, s.is_wall) if uses_mean else None
        rho = self.fluid.density
        step.shear = boundary.wall_shear(pairs, s, walls, self.config.h, self.t,
                                         self.fluid.viscosity / rho, rho)

    def _apply_walls(self, v, averager, t):
        """The wall nodes' velocities at time ``t``, set by their walls' conditions."""
        s = self.state
        w = s.is_wall
        if not w.any():
            return v
        mean = None if averager is None else averager(v)
        v[w] = self.walls.velocities(t, s.wall_id[w], s.wall_normal[w], mean)
        return v

    def _displacement(self, v_new, dt):
        """Node displacements of a step: fluid ``dt v``, moving walls their rigid motion."""
        s = self.state
        disp = np.where(s.fluid[:, None], dt * v_new, 0.0)
        if self.walls.moving:
            w = s.is_wall
            disp[w] = self.walls.displacement(s.wall_id[w], self.t, self.t + dt, disp.shape[1])
        return disp

    def _solve_step(self, step, dt):
        """Phases 4-6 (:meth:`_solve_once`), solved again once if a side-wall node under a
        one-node sheet takes more suction than ``sheet_suction`` or more pressure of either
        sign than ``sheet_pressure`` allows: those nodes get ``p = 0``
        (:func:`~mfem_py.flow.boundary.sheet_wall_nodes`). Returns
        ``(dt, v_new, p_new, disp, info, halvings)``."""
        out = self._solve_once(step, dt)
        c = self.config
        if c.sheet_suction is None and c.sheet_pressure is None:
            return out
        rho_g_h = self.fluid.density * float(np.linalg.norm(self._gravity)) * c.h
        p = out[2]
        over = np.zeros(len(p), bool)
        if c.sheet_suction is not None:
            over |= p < -c.sheet_suction * rho_g_h
        if c.sheet_pressure is not None:
            over |= np.abs(p) > c.sheet_pressure * rho_g_h
        clip = boundary.sheet_wall_nodes(step.tess, step.pairs, self.state, self._up)
        clip &= ~step.p_zero & over
        if not clip.any():
            return out
        self.counters.sheet_clips += int(clip.sum())
        step.p_zero = step.p_zero | clip
        again = self._solve_once(step, out[0])
        return again[:5] + (out[5] + again[5],)

    def _solve_once(self, step, dt):
        """Phases 4-6: predictor, pressure, correction; ``dt`` halved while elements invert.

        The pressure is solved for its increment ``p_new − θ p_old`` from a
        zero guess (the same Krylov iterates as ``p_new`` from ``p_old``), so
        that the CG tolerance is relative to what changes, not to the
        hydrostatic ``K p_old``. Returns ``(dt, v_new, p_new, disp, info, halvings)``.
        """
        s, c = self.state, self.config
        rho, mu, g = self.fluid.density, self.fluid.viscosity, self._gravity
        K, ML, G, active = step.K, step.ML, step.G, step.active
        p_old = np.where(active & ~step.p_zero, s.p, 0.0)
        ML_safe = np.where(ML > 0, ML, 1.0)[:, None]
        d = s.x.shape[1]
        Kv = np.column_stack([K @ s.v[:, k] for k in range(d)])
        Gp = np.column_stack([G[k] @ p_old for k in range(d)])
        acc = g[None, :] - c.theta / rho * Gp / ML_safe  # gravity and pressure
        Kdiag = K.diagonal()
        Kpress = stabilized_pressure_matrix(K, G, ML, c.stabilization)
        rhs_old = c.theta * (K @ p_old - Kpress @ p_old) if c.theta > 0 else 0.0
        cond = Condensation(Kpress, step.p_zero, 0.0 if step.p_film is None else step.p_film)
        self.pressure_solver.setup(cond.matrix, cond.condense(K) if Kpress is not K else None)
        step.Kpress, step.cond = Kpress, cond
        self.timings["pressure_setup"] += self.pressure_solver.setup_time
        inverted = boundary.inversion_counter(step.tess, s.is_wall, c.h, c.inversion_tol)
        iso = s.fluid & ~active
        for halvings in range(c.max_halvings + 1):
            v_star = viscous_predictor(s.v, Kv, Kdiag, ML, mu / rho, dt, acc)
            v_star[~active] = 0.0
            if step.shear is not None:  # wall functions: the wall shear on the fluid next to it
                v_star = step.shear(v_star, dt)
            t_wall = self.t + 0.5 * dt
            v_star = self._apply_walls(v_star, step.averager, t_wall)
            rhs = -(rho / dt) * divergence(G, v_star) + rhs_old
            x, info = self.pressure_solver.solve(cond.rhs(rhs))
            dp = cond.expand(x)
            self.timings["pressure_solve"] += info.solve_time
            p_new = c.theta * p_old + dp
            corr = np.column_stack([G[k] @ dp for k in range(d)]) / ML_safe
            v_new = v_star - (dt / rho) * corr
            v_new[~active] = 0.0
            v_new = self._apply_walls(v_new, step.averager, t_wall)
            v_new[iso] = s.v[iso] + dt * g
            if not (np.all(np.isfinite(v_new)) and np.all(np.isfinite(p_new))):
                raise FlowError(f"NaN/inf in the solution at step {self.step_count + 1}, "
                                f"t = {self.t:.6g} s")
            disp = self._displacement(v_new, dt)
            n_inv = inverted(disp)
            if n_inv == 0:
                return dt, v_new, p_new, disp, info, halvings
            if halvings == c.max_halvings or 0.5 * dt < c.dt_min:
                break
            dt *= 0.5
            logger.info("step %d: %d element(s) would invert; dt halved to %.3e s",
                        self.step_count + 1, n_inv, dt)
        raise FlowError(f"{n_inv} element(s) invert at step {self.step_count + 1}, "
                        f"t = {self.t:.6g} s, even after {halvings} halvings of dt "
                        f"(dt = {dt:.3e} s)")

    def _volume_correction(self, step, disp):
        """Phase 6b: the position correction that undoes the step's measure change.

        The projection makes ``K p`` (not ``-D M_L⁻¹ G p``) consistent, so the
        moved velocity is not discretely divergence-free and the free-surface
        rows are not constrained: each node's lumped measure changes by ``e``
        under the step's displacement (connectivity fixed). ``K φ = -e``
        (``φ = 0`` on the Dirichlet nodes, their error spread over the free
        rows) and ``δx = -M_L⁻¹ G φ`` undo it, a position-only projection with
        the pressure matrix whose preconditioner is already set up. With
        ``volume_relax``, a share of the fluid's volume deficit against ``V₀``
        (the alpha-shape measure plus the isolated nodes' ``m/ρ``) is restored
        too. Returns the correction of the displacements.
        """
        from .volume_correction import correction_rhs, nodal_area_change
        c, s, tess, ML = self.config, self.state, step.tess, step.ML
        movable = s.fluid & step.active
        e = nodal_area_change(tess.points, tess.simplices[tess.kept_simplices], disp)
        w = np.where(movable, ML, 0.0)
        fixed = step.cond.fixed
        rhs = c.volume_correction * correction_rhs(e, fixed, w)
        if c.volume_relax and w.sum() > 0:
            target = self.volume0 - float(np.sum(s.mass[tess.isolated])) / self.fluid.density
            rhs[~fixed] += c.volume_relax * (target - tess.volume) * w[~fixed] / w.sum()
        # a tolerance of 1e-3 of the correction is far below the error it removes
        x, _ = self.pressure_solver.solve(rhs[step.cond.free], rtol=1e-3)
        phi = step.cond.expand(x) * (~fixed)
        inv = np.where(ML > 0, 1.0 / np.where(ML > 0, ML, 1.0), 0.0)
        dx = -np.column_stack([G_k @ phi for G_k in step.G]) * inv[:, None]
        return np.where(movable[:, None], dx, 0.0)

    def _move(self, step, v_new, p_new, disp):
        """Phase 7: the new velocities and pressures; nodes move by ``disp``."""
        s = self.state
        s.v = v_new
        s.p = np.where(step.active, p_new, 0.0)
        s.x = s.x + disp

    def _shift(self, step, dt):
        """Phase 8b: particle shifting of the interior fluid nodes toward uniform spacing,
        their velocity and pressure corrected to first order with this step's
        lumped-projected gradients (free-surface nodes stay: moving them would move
        the surface). The shift scales with the step's largest advection
        ``max|v| Δt``, so a fluid at rest is not moved."""
        from .shifting import shift_displacement
        c, s, tess = self.config, self.state, step.tess
        n0 = len(tess.points)
        move = np.zeros(len(s.ids), bool)
        move[:n0] = tess.in_kept & ~tess.free_surface & ~tess.is_wall
        advect = dt * float(np.max(np.linalg.norm(s.v[s.fluid], axis=1), initial=0.0))
        dx = shift_displacement(s.x, move, c.h, c.shift, advect)
        ML_safe = np.where(step.ML > 0, step.ML, 1.0)[:, None]
        d = s.x.shape[1]
        dxo = dx[:n0]
        for k in range(d):
            grad = np.column_stack([G_k @ s.v[:n0, k] for G_k in step.G]) / ML_safe
            s.v[:n0, k] += np.sum(grad * dxo, axis=1)
        grad_p = np.column_stack([G_k @ s.p[:n0] for G_k in step.G]) / ML_safe
        s.p[:n0] += np.sum(grad_p * dxo, axis=1)
        s.x += dx
        return dx

    def _manage_nodes(self, step, dt, disp):
        """Phase 8: inserted nodes join, shifting, walls keep fluid out, escaped nodes go.

        The inserted nodes join at the end of the step (one tessellation per
        step), with their state interpolated from this step's result and
        their mass taken from the element's nodes. A fluid node that would
        end in or too near a wall is kept out (:meth:`~mfem_py.walls.Walls.keep_out`);
        one outside the walls' domain has left the case and is removed.
        Returns ``(removed, corrected)``.
        """
        c, s = self.config, self.state
        fluid_now = s.fluid
        if step.sites is not None:
            xn, vn, pn = nodes.inserted_state(step.sites, s.v, s.p, dt)
            mn = nodes.inserted_masses(s, step.sites, step.ML)
            self.state = s = s.append_fluid(xn, vn, pn, mn)
            self.counters.inserted += len(xn)
            logger.debug("step %d: node management inserted %d node(s)", self.step_count + 1,
                         len(xn))
            fluid_now = np.r_[fluid_now, np.ones(len(xn), bool)]
            disp = np.vstack([disp, dt * vn])
        if c.shift:
            disp = disp + self._shift(step, dt)
        removed = corrected = 0
        f = np.flatnonzero(fluid_now)
        x1, v1 = s.x[f], s.v[f]
        clearance = None if c.wall_clearance is None else c.wall_clearance * c.h
        separation = None if c.wall_separation is None else c.wall_separation * c.h
        back = self.walls.keep_out(x1 - disp[f], x1, v1, self.t, self.t + dt, clearance,
                                   separation)
        if back.any():
            corrected = int(back.sum())
            s.x[f], s.v[f] = x1, v1
            logger.info("step %d: %d fluid node(s) kept out of a wall", self.step_count + 1,
                        corrected)
        out = self.walls.escaped(s.x) & fluid_now
        if out.any():
            removed = int(out.sum())
            logger.warning("step %d: %d fluid node(s) left the domain and were removed "
                           "(ids %s)", self.step_count + 1, removed, s.ids[out][:5].tolist())
            self.state = s.subset(~out)
        return removed, corrected

    def _energy(self):
        """KE + PE of the fluid nodes now, with their masses (J)."""
        s = self.state
        return float(sum(mechanical_energy(s.mass, s.x, s.v, self._gravity)))

    def _record(self, step, dt, info, halvings, removed, mass):
        """Phase 9: the step's diagnostics. Energies and the largest speed are those of
        the state the step ends with (after node management), energies with the
        nodes' masses and ``PE`` from ``y = 0`` along the upward direction; the
        isolated volume is that of the step's own nodes (``mass``, before insertion)."""
        fluid = step.tess.is_wall == 0
        s = self.state
        iso = fluid & ~step.active
        ke, pe = mechanical_energy(s.mass, s.x, s.v, self._gravity)
        correction_energy, e_moved = step.energies
        rec = StepRecord(
            step=self.step_count, t=self.t, dt=dt, n_nodes=len(s.ids),
            n_fluid=int(s.fluid.sum()), volume=step.tess.volume,
            kinetic_energy=ke, potential_energy=pe,
            max_speed=float(np.max(np.linalg.norm(s.v[s.fluid], axis=1), initial=0.0)),
            cg_iterations=info.iterations, cg_residual=info.residual, halvings=halvings,
            removed=removed, merged=step.merged, n_free_surface=int(step.tess.free_surface.sum()),
            n_isolated=int(iso.sum()),
            isolated_volume=float(np.sum(mass[iso])) / self.fluid.density,
            fluid_mass=float(np.sum(s.mass)), correction_energy=correction_energy,
            management_energy=ke + pe - e_moved)
        self.history.append(rec)
        return rec

    # --------------------------------------------------------------- step
    def step(self, dt=None):
        """Advance one step; returns its :class:`StepRecord`."""
        c0, tw = time.process_time(), time.perf_counter()
        self._check_state()
        dt = self._time_step(dt)
        t0 = time.perf_counter()
        merged = 0
        if self.state.mass is None:  # no set_initial_pressure: masses of the first state
            tess, merged = self._tessellate_merged()
            self._init_masses(tess)
        if self.step_count == 0:  # the first cloud as given; later ones are thinned at step end
            self._thin_out()
        step = self._tessellate()
        step.merged += merged
        t1 = time.perf_counter()
        self._assemble(step)
        t2 = time.perf_counter()
        self._boundary_conditions(step)
        dt, v_new, p_new, disp, info, halvings = self._solve_step(step, dt)
        mass = self.state.mass.copy()  # the step's nodes, before insertion takes from them
        correction_energy = 0.0
        if self.config.volume_correction:
            dx = self._volume_correction(step, disp)
            correction_energy = -float(np.sum(mass * (dx @ self._gravity)))
            disp = disp + dx
        self._move(step, v_new, p_new, disp)
        e_moved = self._energy()
        dense = self._dense_nodes(step)
        removed, corrected = self._manage_nodes(step, dt, disp)
        n0 = len(step.tess.points)
        self.end_velocity = self.state.v[:n0].copy() if removed == 0 else None
        self._thin_out(dense)
        step.energies = (correction_energy, e_moved)
        k = self.counters
        k.removed += removed
        k.wall_corrections += corrected
        k.merged += step.merged
        k.halvings += halvings
        self.t += dt
        self.step_count += 1
        self.tessellation = step.tess
        rec = self._record(step, dt, info, halvings, removed, mass)
        total = time.perf_counter() - tw
        tm = self.timings
        tm["tessellation"] += t1 - t0 - step.node_time
        tm["assembly"] += t2 - t1
        tm["rest"] += total - (t2 - t0) - info.setup_time - info.solve_time
        tm["cpu"] += time.process_time() - c0
        tm["wall"] += total
        return rec

    # --------------------------------------------------------- checkpoints
    def state_dict(self):
        """Everything a step depends on, and what is recorded, as arrays and numbers (copies).

        The nodes (masses included), ``t``, ``step_count`` (node insertion runs
        every ``insert_every`` steps), ``node_mass``, ``volume0`` (the volume
        relaxation's target), the counters, timings and
        history, and the configuration to check a load against. The pressure
        solver is rebuilt every step and the walls are functions of ``t``:
        neither has state of its own.
        """
        s = self.state
        if s.mass is None:  # a solver that has not started: the masses of its first state
            self._init_masses(self._tessellate_merged()[0])
        return {"nodes": {k: getattr(s, k).copy() for k in _NODE_FIELDS},
                "t": self.t, "step_count": self.step_count, "node_mass": self.node_mass,
                "volume0": self.volume0,
                "contact_edges": (np.zeros((0, 2), np.int64) if self._contact_edges is None
                                  else self._contact_edges.copy()),
                "levelset_simplices": (np.zeros((0, s.x.shape[1] + 1), np.int64)
                                       if self._levelset_simplices is None
                                       else self._levelset_simplices.copy()),
                "counters": asdict(self.counters), "timings": dict(self.timings),
                "history": {f.name: np.array([getattr(r, f.name) for r in self.history])
                            for f in fields(StepRecord)},
                "config": self.config.to_dict()}

    def load_state_dict(self, state):
        """Continue from :meth:`state_dict` of a solver of the same configuration.

        Raises
        ------
        ValueError
            The state was saved with another configuration.
        """
        if state["config"] != self.config.to_dict():
            mine = self.config.to_dict()
            diff = sorted(k for k, v in mine.items() if state["config"].get(k) != v)
            raise ValueError(f"the state was saved with another FlowConfig (differs in {diff})")
        n = state["nodes"]
        self.state = ParticleState(*(np.array(n[k]) for k in _NODE_FIELDS))
        self.t, self.step_count = float(state["t"]), int(state["step_count"])
        self.node_mass = state["node_mass"]
        self.volume0 = state["volume0"]
        edges = np.asarray(state.get("contact_edges", np.zeros((0, 2))), np.int64).reshape(-1, 2)
        self._contact_edges = edges if len(edges) else None
        d1 = self.state.x.shape[1] + 1
        simp = np.asarray(state.get("levelset_simplices", np.zeros((0, d1))), np.int64)
        self._levelset_simplices = simp.reshape(-1, d1) if simp.size else None
        self.counters = FlowCounters(**state["counters"])
        self.timings = dict(state["timings"])
        cols = [np.asarray(state["history"][f.name]) for f in fields(StepRecord)]
        self.history = [StepRecord(*(c[i].item() for c in cols)) for i in range(len(cols[0]))]
        self.tessellation = None

    def run(self, t_end, callback=None, max_steps=None):
        """Step until ``t_end`` (s); ``callback(solver, record)`` after every step."""
        if not (np.isfinite(t_end) and t_end > 0):
            raise ValueError(f"t_end must be positive and finite, got {t_end}")
        while self.t < t_end * (1 - 1e-12):
            if max_steps is not None and self.step_count >= max_steps:
                break
            rec = self.step(min(self.cfl_dt(), t_end - self.t))
            if callback is not None:
                callback(self, rec)
        return self.history
