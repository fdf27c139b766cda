"""Fractional-step free-surface flow: rest state, faults and bad input."""
import logging

import numpy as np
import pytest

from mfem_py.cases import dam_break_state, tank_state
from mfem_py.flow import (FlowError, FlowSolver, FluidProperties, ParticleState,
                          pressure_stabilization)
from mfem_py.flow.boundary import (drop_nodes, floor_film, inversion_counter, sheet_wall_nodes,
                                   wall_averager, wall_fluid_pairs)
from mfem_py.flow.nodes import insertion_sites, inserted_state
from mfem_py.geometry import jitter
from mfem_py.tessellation import Tessellation

G = 9.81


def _tank(h=0.01, H=0.1, jit=0.0):
    state, walls = tank_state([0.0, 0.0], [2 * H, H], 2 * H, 1.5 * H, h)
    if jit:
        x = state.x
        inner = state.fluid & (x[:, 1] < H - 0.5 * h) & (x[:, 0] > 0.5 * h) & \
            (x[:, 0] < 2 * H - 0.5 * h)
        state.x = jitter(x, h, jit, fixed=~inner, seed=7919)
    return state, walls


@pytest.mark.parametrize("jit", [0.0, 0.25])
def test_hydrostatic_tank_stays_at_rest(jit):
    # water at rest with the default scheme (theta = 1 + stabilisation), 0.15 s.
    H, h = 0.1, 0.01
    state, walls = _tank(h, H, jit)
    sol = FlowSolver(state, FluidProperties(), h, walls=walls)
    V0 = sol.set_initial_pressure().volume
    vmax = []
    sol.run(0.15, callback=lambda s, r: vmax.append(r.max_speed))
    s = sol.state
    bottom = s.is_wall & (np.abs(s.x[:, 1]) < 1e-12) & (s.x[:, 0] > 0.5 * h) & \
        (s.x[:, 0] < 2 * H - 0.5 * h)
    assert np.mean(s.p[bottom]) == pytest.approx(1000 * G * H, rel=0.02)
    assert max(vmax) < 0.01 * np.sqrt(G * H)
    assert abs(sol.history[-1].volume / V0 - 1) < 0.005


def test_lattice_tank_stays_at_rest_to_round_off():
    # The rest state is a discrete fixed point: only round-off and the CG
    # tolerance move it. With the tolerance relative to the full right-hand side
    # (hydrostatic K p dominates) an O(rtol) pressure error grew to 3e-9 sqrt(gH)
    # by 0.4 s and a jump to 0.02 sqrt(gH) at 0.43 s; relative to the increment
    # the velocities stay at 1e-14 sqrt(gH).
    H, h = 0.1, 0.005
    state, walls = _tank(h, H)
    sol = FlowSolver(state, FluidProperties(), h, walls=walls)
    sol.set_initial_pressure()
    vmax = []
    sol.run(0.45, callback=lambda s, r: vmax.append(r.max_speed))
    assert max(vmax) < 1e-9 * np.sqrt(G * H)


def test_initial_pressure_is_hydrostatic_in_a_tank():
    H, h = 0.1, 0.01
    state, walls = _tank(h, H, 0.25)
    sol = FlowSolver(state, FluidProperties(), h, walls=walls)
    tess = sol.set_initial_pressure()
    s = sol.state
    wet = tess.in_kept & (s.x[:, 1] <= H + 1e-12)
    # linear completeness: exactly rho g (H - y) below the surface
    assert np.allclose(s.p[wet], 1000 * G * (H - s.x[wet, 1]), atol=1e-8 * 1000 * G * H)


def test_stabilization_vanishes_for_linear_pressure():
    from mfem_py import Assembler, Tessellation
    state, _ = _tank(0.025, 0.1, 0.25)
    tess = Tessellation(state.x, alpha=1.25, h=0.025, is_wall=state.is_wall)
    A = Assembler(tess)
    S = pressure_stabilization(A.K(), A.G(), A.M_lumped())
    p = 3.0 + 2.0 * state.x[:, 0] - 5.0 * state.x[:, 1]
    assert np.abs(S @ p).max() < 1e-10 * np.abs(A.K()).max()
    assert abs(S - S.T).max() < 1e-12 * abs(S).max()


def test_dam_break_front_moves_and_volume_is_kept():
    a = 0.146
    h = a / 8
    state, walls = dam_break_state(h)
    sol = FlowSolver(state, FluidProperties(), h, walls=walls)
    V0 = sol.set_initial_pressure().volume
    E0 = None
    energies = []

    def cb(s, r):
        energies.append(r.kinetic_energy + r.potential_energy)

    T_end = 1.0
    sol.run(T_end / np.sqrt(2 * G / a), callback=cb)
    x = sol.state.x[sol.state.fluid]
    Z = x[:, 0].max() / a
    # Martin & Moyce: Z(T=0.84) = 1.22, Z(T=1.19) = 1.44; an inviscid solver leads by < 0.35
    assert 1.2 < Z < 1.33 + 0.35
    assert abs(sol.history[-1].volume / V0 - 1) < 0.01
    E0 = energies[0]
    # The approximate (non-orthogonal) projection K != D M_L^-1 G may add a little
    # kinetic energy; measured growth 0.19 % over T = 1 at h = a/8.
    assert max(energies) <= E0 * 1.005


def test_nan_during_run_stops_with_step_and_time():
    state, walls = _tank()
    sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls)
    sol.set_initial_pressure()
    sol.run(0.002)
    sol.state.p[5] = np.nan
    with pytest.raises(FlowError, match=r"NaN.*step 3.*t = 0.002"):
        sol.step()


def test_incurable_inversion_stops_with_error():
    state, walls = _tank(h=0.025)
    v = np.zeros_like(state.x)
    # an interior node (column 3, row 2 of the 7 x 4 fluid lattice) shot sideways
    # through its neighbours
    fl = np.flatnonzero(state.fluid)
    k = fl[np.argmin(np.linalg.norm(state.x[fl] - (0.1, 0.075), axis=1))]
    v[k] = (40.0, 0.0)
    v[fl[np.argmin(np.linalg.norm(state.x[fl] - (0.125, 0.075), axis=1))]] = (-40.0, 0.0)
    state.v = v
    # two neighbours that swap places within one CFL step (C = 1): no halving allowed
    sol = FlowSolver(state, FluidProperties(), 0.025, walls=walls, cfl=1.0,
                     dt_max=1e-2, max_halvings=0)
    with pytest.raises(FlowError, match="invert at step 1"):
        sol.step()


def test_requested_dt_above_cfl_is_clamped(caplog):
    state, walls = _tank()
    sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls, dt_max=1e-3)
    sol.set_initial_pressure()
    with caplog.at_level(logging.WARNING, logger="mfem_py.flow"):
        rec = sol.step(0.5)
    assert rec.dt == pytest.approx(1e-3)
    assert "exceeds the CFL" in caplog.text


def _tank_with_a_node_near(offset):
    """The test tank plus one fluid node at ``offset`` from its 30th fluid node."""
    state, walls = _tank()
    k = np.flatnonzero(state.fluid)[30]
    st = ParticleState.from_points(np.vstack([state.x, state.x[k] + offset]),
                                   np.r_[state.is_wall, False],
                                   np.vstack([state.wall_normal, [0.0, 0.0]]))
    return st, walls


def test_coincident_nodes_are_merged_not_raised(caplog):
    st, walls = _tank_with_a_node_near([0.0, 0.0])
    sol = FlowSolver(st, FluidProperties(), 0.01, walls=walls)
    with caplog.at_level(logging.INFO, logger="mfem_py.flow"):
        rec = sol.step(1e-4)
    assert rec.merged == 1 and len(sol.state.ids) == len(st.ids) - 1
    assert "merged 1 coincident" in caplog.text


def test_near_coincident_nodes_found_by_the_tessellation_are_merged(caplog):
    # 1e-8 h apart: Qhull keeps both (above round-off), the shortest Delaunay
    # edge reveals the pair (below merge_tol * h) and it is merged.
    st, walls = _tank_with_a_node_near([1e-10, 0.0])
    tess = Tessellation(st.x, alpha=1.25, h=0.01, is_wall=st.is_wall)
    assert tess.min_edge == pytest.approx(1e-10, rel=1e-3)
    sol = FlowSolver(st, FluidProperties(), 0.01, walls=walls)
    with caplog.at_level(logging.INFO, logger="mfem_py.flow"):
        rec = sol.step(1e-4)
    assert rec.merged == 1 and len(sol.state.ids) == len(st.ids) - 1
    assert sol.tessellation.min_edge > 0.5 * 0.01
    assert "merged 1 coincident" in caplog.text


def test_nodes_leaving_the_tank_are_removed_and_counted():
    H, h = 0.1, 0.01
    state, walls = _tank(h, H)
    # a droplet above the right wall top, flying outwards
    st = ParticleState.from_points(np.vstack([state.x, [0.2 - 0.001, 0.2]]),
                                   np.r_[state.is_wall, False],
                                   np.vstack([state.wall_normal, [0.0, 0.0]]),
                                   velocity=np.vstack([state.v, [3.0, 0.0]]))
    sol = FlowSolver(st, FluidProperties(), h, walls=walls)
    sol.set_initial_pressure()
    sol.run(0.003)
    assert sol.counters.removed == 1
    assert len(sol.state.ids) == len(st.ids) - 1


@pytest.mark.parametrize("kw, match", [
    (dict(density=-1.0), "density"),
    (dict(density=0.0), "density"),
    (dict(viscosity=-1e-3), "viscosity"),
    (dict(gravity=(0.0, np.nan)), "gravity"),
    (dict(gravity=(0.0, 0.0)), "gravity must be non-zero"),
])
def test_bad_fluid_properties(kw, match):
    with pytest.raises(ValueError, match=match):
        FluidProperties(**kw)


@pytest.mark.parametrize("kw, match", [
    (dict(h=0.0), "h must be positive"),
    (dict(h=-0.01), "h must be positive"),
    (dict(theta=1.5), "theta"),
    (dict(alpha=0.0), "alpha"),
    (dict(delaunay="cgal"), "delaunay backend"),
    (dict(cfl=1.5), "cfl"),
    (dict(stabilization=-1.0), "stabilization"),
    (dict(stabilization=np.nan), "stabilization"),
    (dict(max_halvings=-1), "max_halvings"),
    (dict(dt_min=-1.0), "dt_min"),
    (dict(insert_every=0), "insert_every"),
    (dict(sheet_suction=0.0), "sheet_suction"),
    (dict(sheet_suction=np.inf), "sheet_suction"),
    (dict(sheet_pressure=-2.0), "sheet_pressure"),
    (dict(insert_radius=np.nan), "insert_radius"),
    (dict(insert_radius=-1.0), "insert_radius"),
    (dict(levelset_band=0.0), "levelset_band"),
    (dict(wall_separation=-1.0), "wall_separation"),
    (dict(levelset_band=0.5, levelset_depth=np.inf), "levelset_depth"),
    (dict(levelset_depth=1.0), "levelset_depth needs levelset_band"),
    (dict(pressure_solver="petsc"), "unknown linear solver"),
])
def test_bad_solver_parameters(kw, match):
    state, walls = _tank()
    args = dict(h=0.01, walls=walls)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        FlowSolver(state, FluidProperties(), **args)


def test_the_level_set_filter_is_refused_in_3d_before_the_first_step():
    g = np.arange(3, dtype=float)
    cube = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) * 0.01
    state = ParticleState.from_points(cube, np.zeros(len(cube), bool))
    with pytest.raises(ValueError, match="level-set filter is implemented for 2-D"):
        FlowSolver(state, FluidProperties(gravity=(0, 0, -9.81)), 0.01, levelset_band=0.5)


@pytest.mark.parametrize("kw", [dict(cfl="0.2"), dict(h="0.01"), dict(insert_every=1.5)])
def test_solver_parameters_of_the_wrong_type(kw):
    state, walls = _tank()
    args = dict(h=0.01, walls=walls)
    args.update(kw)
    with pytest.raises(TypeError, match=next(iter(kw))):
        FlowSolver(state, FluidProperties(), **args)


def test_unknown_wall_condition_is_named():
    with pytest.raises(ValueError, match="wall must be one of"):
        tank_state([0.0, 0.0], [0.1, 0.1], 0.2, 0.15, 0.01, wall="sticky")


def test_fluid_outside_tank_at_start_rejected():
    state, walls = _tank()
    state.x[np.flatnonzero(state.fluid)[0]] = (-0.05, 0.05)
    with pytest.raises(ValueError, match="outside the domain at the start"):
        FlowSolver(state, FluidProperties(), 0.01, walls=walls)


def test_gravity_dimension_must_match():
    state, walls = _tank()
    with pytest.raises(ValueError, match="gravity has 3 components"):
        FlowSolver(state, FluidProperties(gravity=(0, 0, -9.81)), 0.01, walls=walls)


def test_time_step_collapse_stops_the_run():
    state, walls = _tank()
    state.v[np.flatnonzero(state.fluid)[3]] = (0.0, 3e3)  # a runaway node
    sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls, dt_min=1e-6)
    with pytest.raises(FlowError, match="time step collapsed.*step 1"):
        sol.step()


def test_node_removal_merges_close_fluid_pairs_and_drops_fluid_next_to_walls():
    state, walls = _tank()
    fl = np.flatnonzero(state.fluid)
    a, b = fl[40], fl[41]                 # vertical neighbours h apart, interior
    x = state.x.copy()
    x[b] = x[a] + (0.0, 0.002)           # 0.2 h apart
    floor = np.flatnonzero(state.is_wall & (np.abs(state.x[:, 1]) < 1e-12))
    wall_k = floor[np.argmax(np.linalg.norm(state.x[floor] - x[a], axis=1))]  # far from a
    extra = x[wall_k] + (0.0, 0.001)     # a fluid node 0.1 h above a floor node
    st = ParticleState.from_points(np.vstack([x, extra]), np.r_[state.is_wall, False],
                                   np.vstack([state.wall_normal, [0.0, 0.0]]))
    st.v[a], st.v[b] = (0.1, 0.0), (0.3, 0.0)
    sol = FlowSolver(st, FluidProperties(), 0.01, walls=walls, merge_gamma=0.3, wall_gamma=0.2,
                     insert_omega=None)
    sol.set_initial_pressure()
    s0 = sol.state
    m0, P0 = s0.mass.sum(), (s0.mass[:, None] * s0.v).sum(axis=0)
    ma, mb = s0.mass[a], s0.mass[b]
    sol._thin_out()
    s = sol.state
    assert sol.counters.node_removals == 2 and len(s.ids) == len(st.ids) - 2
    assert st.ids[b] not in s.ids and st.ids[-1] not in s.ids
    # mass and momentum conserved; the pair merged at its mass centre
    assert s.mass.sum() == pytest.approx(m0, rel=1e-14)
    assert np.allclose((s.mass[:, None] * s.v).sum(axis=0), P0, rtol=1e-13, atol=1e-15)
    k = np.flatnonzero(s.ids == st.ids[a])[0]
    assert np.allclose(s.x[k], (ma * x[a] + mb * x[b]) / (ma + mb))
    assert s.mass[k] == pytest.approx(ma + mb)


def test_every_step_ends_without_close_fluid_pairs():
    # the close-pair merge runs last, so the cloud a step ends with (recorded,
    # written, tessellated next) has no fluid pair closer than merge_gamma h,
    # also through the dam break's impact on the far wall
    from scipy.spatial import cKDTree
    a = 0.146
    h = a / 10
    state, walls = dam_break_state(h)
    sol = FlowSolver(state, FluidProperties(), h, walls=walls)
    sol.set_initial_pressure()
    closest = []

    def cb(solver, rec):
        x = solver.state.x[solver.state.fluid]
        closest.append(cKDTree(x).query(x, k=2)[0][:, 1].min() / h)

    sol.run(3.0 / np.sqrt(2 * G / a), callback=cb)
    assert sol.counters.node_removals > 0          # the merge has fired
    assert min(closest) >= sol.config.merge_gamma


def test_spreading_puts_a_floor_under_the_spacing_through_the_impact():
    # with spread_gamma = 0.5 the pairs the merge leaves (0.4 h to 0.5 h, most of
    # them free-surface nodes, which shifting leaves) are pushed to 0.5 h: every
    # step of the dam break to T = 3 ends with no fluid pair below it (up to the
    # passes' round-off); without it pairs sit just above the merge's 0.4 h
    from scipy.spatial import cKDTree
    a = 0.146
    h = a / 10
    closest = {}
    for gamma in (None, 0.5):
        state, walls = dam_break_state(h)
        sol = FlowSolver(state, FluidProperties(), h, walls=walls, spread_gamma=gamma)
        sol.set_initial_pressure()
        m0 = sol.state.mass.sum()
        nn = []

        def cb(solver, rec):
            x = solver.state.x[solver.state.fluid]
            nn.append(cKDTree(x).query(x, k=2)[0][:, 1].min() / h)

        sol.run(3.0 / np.sqrt(2 * G / a), callback=cb)
        closest[gamma] = min(nn)
        assert sol.state.mass.sum() == pytest.approx(m0, rel=1e-12)
    assert closest[None] < 0.45
    assert closest[0.5] >= 0.5 - 1e-3


_MANAGEMENT_OFF = {"insert_omega": None, "shift": None, "merge_gamma": None}
_CORRECTION_OFF = {"volume_correction": None, "volume_relax": None}


@pytest.mark.parametrize("part", ["correction_energy", "management_energy"])
def test_energy_budget_parts_are_what_the_position_operations_add(part):
    # One step from the same state twice, once without the operation (the
    # volume correction, or node management: insertion, shifting, merges);
    # the end states' energies differ by exactly the part the full step records.
    import dataclasses
    from mfem_py.flow.energy import mechanical_energy
    a = 0.146
    h = a / 8
    state, walls = dam_break_state(h)
    sol = FlowSolver(state, FluidProperties(), h, walls=walls)
    sol.set_initial_pressure()
    for _ in range(60):
        sol.step(2e-3)
    base = {} if part == "management_energy" else _MANAGEMENT_OFF
    off = _MANAGEMENT_OFF if part == "management_energy" else {**_MANAGEMENT_OFF,
                                                               **_CORRECTION_OFF}
    recs = []
    for opts in (base, off):
        twin = FlowSolver(dam_break_state(h)[0], FluidProperties(), h, walls=walls)
        twin.load_state_dict(sol.state_dict())
        object.__setattr__(twin, "config", dataclasses.replace(twin.config, **opts))
        recs.append(twin.step(2e-3))
        s = twin.state
        E = sum(mechanical_energy(s.mass, s.x, s.v, np.array([0.0, -G])))
        assert recs[-1].kinetic_energy + recs[-1].potential_energy == pytest.approx(E, rel=1e-14)
    full, without = recs
    assert getattr(without, part) == 0.0 and abs(getattr(full, part)) > 0
    E_full = full.kinetic_energy + full.potential_energy
    dE = E_full - (without.kinetic_energy + without.potential_energy)
    assert dE == pytest.approx(getattr(full, part), rel=1e-9, abs=1e-13 * E_full)


def test_energy_budget_parts_vanish_at_rest():
    H, h = 0.1, 0.01
    state, walls = _tank(h, H)
    sol = FlowSolver(state, FluidProperties(), h, walls=walls)
    sol.set_initial_pressure()
    E0 = float(np.sum(sol.state.mass * sol.state.x[:, 1]) * G)
    recs = [sol.step() for _ in range(20)]
    assert max(abs(r.correction_energy) + abs(r.management_energy) for r in recs) < 1e-12 * E0


def test_dense_interior_node_is_merged_at_the_end_of_the_step():
    # a node near the centre of an interior lattice square has lumped measure
    # ~h^2/3 < 0.5 h^2: with dense_beta = 0.5 it joins its nearest neighbour
    # (mass and momentum kept); without, the cloud keeps it
    H, h = 0.1, 0.01
    state, walls = _tank(h, H)
    fl = np.flatnonzero(state.fluid)
    x = state.x
    a = fl[np.argmin(np.linalg.norm(x[fl] - (0.1, 0.05), axis=1))]
    extra = x[a] + (0.45 * h, 0.52 * h)
    nearest = np.argmin(np.linalg.norm(x - extra, axis=1))
    counts = []
    for beta in (None, 0.5):
        st = ParticleState.from_points(np.vstack([x, extra]), np.r_[state.is_wall, False],
                                       np.vstack([state.wall_normal, [0.0, 0.0]]))
        sol = FlowSolver(st, FluidProperties(), h, walls=walls, dense_beta=beta)
        sol.set_initial_pressure()
        m0 = sol.state.mass.sum()
        sol.step(1e-3)
        s = sol.state
        assert s.mass.sum() == pytest.approx(m0, rel=1e-14)
        counts.append(int(s.fluid.sum()))
    assert counts[1] == counts[0] - 1
    assert st.ids[nearest] in s.ids and st.ids[-1] not in s.ids   # merged into its nearest


def test_viscous_predictor_is_explicit_for_small_diffusion_numbers_and_bounded_on_slivers():
    from mfem_py.assembly import Assembler
    from mfem_py.flow import viscous_predictor
    rng = np.random.default_rng(9)
    nu, dt = 1e-6, 5e-4

    def parts(p):
        A = Assembler(Tessellation(p))
        K, ML = A.K(), A.M_lumped()
        v = rng.uniform(-1, 1, (len(p), 2))
        Kv = np.column_stack([K @ v[:, k] for k in range(2)])
        return v, Kv, K.diagonal(), ML

    # regular cloud (h = 0.01): sigma ~ 1e-5, the explicit update to O(sigma^2)
    v, Kv, Kd, ML = parts(jitter(np.mgrid[0:10, 0:10].reshape(2, -1).T * 0.01, 0.01, seed=1))
    sigma = dt * nu * Kd / ML
    explicit = v - dt * nu * Kv / ML[:, None]
    vs = viscous_predictor(v, Kv, Kd, ML, nu, dt, np.zeros_like(v))
    assert sigma.max() < 1e-3
    assert np.abs(vs - explicit).max() <= 5 * (sigma.max() ** 2) * np.abs(Kv / Kd[:, None]).max() + \
        2 * sigma.max() ** 2 * np.abs(v).max()
    # one sliver of three nearly collinear nodes (area 5e-5 h^2): sigma >> 1; the explicit
    # term throws the nodes off, the point-implicit one keeps them within the input range
    v, Kv, Kd, ML = parts(np.array([[0.0, 0.0], [0.01, 0.0], [0.005, 1e-9]]))
    assert (dt * nu * Kd / ML).min() > 10
    explicit = v - dt * nu * Kv / ML[:, None]
    vs = viscous_predictor(v, Kv, Kd, ML, nu, dt, np.zeros_like(v))
    assert np.abs(explicit).max() > 10 * np.abs(v).max()
    assert np.abs(vs).max() <= np.abs(v).max() + 1e-12
    # a uniform velocity is unchanged (rows of K sum to zero)
    u = np.tile([0.3, -0.2], (3, 1))
    assert np.allclose(viscous_predictor(u, np.zeros_like(u), Kd, ML, nu, dt, np.zeros_like(u)), u,
                       atol=1e-12)


def test_runs_are_bitwise_reproducible():
    # PyAMG's smoothed aggregation seeds a spectral-radius estimate from the global
    # random state; nothing in a run may depend on it (the flow is chaotic at node level).
    from mfem_py.dambreak import run_dam_break
    np.random.seed(1)
    a = run_dam_break(None, resolution=12, T_end=0.6)
    np.random.seed(2)
    b = run_dam_break(None, resolution=12, T_end=0.6)
    assert a.summary["steps"] == b.summary["steps"] > 10
    assert np.array_equal(np.asarray(a.series["Z"]), np.asarray(b.series["Z"]))
    assert np.array_equal(np.asarray(a.series["kinetic_energy"]),
                          np.asarray(b.series["kinetic_energy"]))


def _holed_tank():
    """A tank at rest with three interior fluid nodes taken out: a big element."""
    state, walls = _tank()
    fl = np.flatnonzero(state.fluid & (np.abs(state.x[:, 0] - 0.1) < 0.011)
                        & (np.abs(state.x[:, 1] - 0.05) < 0.001))
    assert len(fl) == 3
    return state.subset(np.setdiff1d(np.arange(len(state.ids)), fl)), walls


def test_node_insertion_sites_interpolate_linear_fields_exactly():
    # Laplace shape functions reproduce linear fields: the inserted node's state
    # is the field at the element centroid, moved with that velocity.
    state, walls = _holed_tank()
    sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls)
    tess = sol.tessellate()
    sites = insertion_sites(tess, state.is_wall, 0.01 ** 2)
    assert sites is not None
    xc, groups = sites
    assert np.all(np.abs(xc[:, 1] - 0.05) <= 0.01) and np.all(np.abs(xc[:, 0] - 0.1) <= 0.02)
    A = np.array([[0.3, -0.2], [0.5, 0.1]])
    v = state.x @ A.T + (1.0, -2.0)
    p = 7.0 + 3.0 * state.x[:, 0] - 4.0 * state.x[:, 1]
    dt = 1e-3
    xn, vn, pn = inserted_state(sites, v, p, dt)
    v_exact = xc @ A.T + (1.0, -2.0)
    assert np.allclose(vn, v_exact, atol=1e-12)
    assert np.allclose(pn, 7.0 + 3.0 * xc[:, 0] - 4.0 * xc[:, 1], atol=1e-12)
    assert np.allclose(xn, xc + dt * v_exact, atol=1e-15)


def test_node_insertion_fills_the_hole():
    state, walls = _holed_tank()
    n0 = len(state.ids)
    sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls)
    sol.set_initial_pressure()
    rec = sol.step()
    k = sol.counters.inserted
    assert k >= 1 and len(sol.state.ids) == n0 + k and rec.n_nodes == n0 + k
    # the new nodes join at the end of the step: this step's tessellation is without them
    assert len(sol.tessellation.points) == n0
    assert len(np.unique(sol.state.ids)) == len(sol.state.ids)
    new = sol.state.ids > state.ids.max()
    assert new.sum() == k and not sol.state.is_wall[new].any()
    # the next step tessellates the new nodes; the hole (three nodes taken out)
    # is refilled within a few steps, never over-filled, and insertion stops
    for _ in range(4):
        sol.step()
    assert 1 <= sol.counters.inserted <= 3
    assert insertion_sites(sol.tessellate(), sol.state.is_wall, 0.01 ** 2) is None


def test_wall_averager_is_the_mean_over_fluid_neighbours_per_shared_simplex():
    state, walls = _tank()
    sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls)
    tess = sol.tessellate()
    rng = np.random.default_rng(12)
    v = rng.standard_normal(state.x.shape)
    got = wall_averager(wall_fluid_pairs(tess, state.is_wall), state.is_wall)(v)
    # reference: loop over kept simplices
    w = state.is_wall
    acc = np.zeros_like(v)
    cnt = np.zeros(len(w))
    for simp in tess.simplices[tess.kept_simplices]:
        for i in simp:
            for j in simp:
                if w[i] and not w[j]:
                    acc[i] += v[j]
                    cnt[i] += 1
    ref = np.where(cnt[:, None] > 0, acc / np.maximum(cnt, 1)[:, None], 0.0)[w]
    assert np.allclose(got, ref, rtol=1e-13, atol=1e-15)
    assert (cnt[w] > 0).any() and (cnt[w] == 0).any()  # wet and dry wall nodes


def test_inversion_check_counts_sound_elements_only():
    state, walls = _tank(h=0.025)
    sol = FlowSolver(state, FluidProperties(), 0.025, walls=walls)
    tess = sol.tessellate()
    count = inversion_counter(tess, state.is_wall, 0.025, 0.01)
    disp = np.zeros_like(state.x)
    assert count(disp) == 0
    # a uniform translation of the fluid inverts nothing
    disp[state.fluid] = (0.01, -0.004)
    assert count(disp) == 0
    # an interior node pushed 1.5 h sideways inverts the sound triangles it crosses
    fl = np.flatnonzero(state.fluid)
    k = fl[np.argmin(np.linalg.norm(state.x[fl] - (0.1, 0.075), axis=1))]
    disp[:] = 0.0
    disp[k] = (1.5 * 0.025, 0.0)
    n = count(disp)
    simp = tess.simplices[tess.kept_simplices]
    x0, x1 = state.x[simp], state.x[simp] + disp[simp]
    det = lambda x: (x[:, 1, 0] - x[:, 0, 0]) * (x[:, 2, 1] - x[:, 0, 1]) - \
        (x[:, 1, 1] - x[:, 0, 1]) * (x[:, 2, 0] - x[:, 0, 0])
    flipped = np.sign(det(x0)) * det(x1) < -0.01 * 0.025 ** 2
    assert n == int(flipped.sum()) > 0


def test_floating_pins_fix_the_top_node_of_clusters_without_free_surface():
    import scipy.sparse as sp
    from mfem_py.flow import floating_pins
    # three clusters: {0,1,2} with a fixed node, {3,4} and {5,6,7} without one
    edges = [(0, 1), (1, 2), (3, 4), (5, 6), (6, 7)]
    i, j = np.array(edges).T
    K = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(8, 8))
    K = sp.csr_matrix(K + K.T + sp.identity(8))
    fixed = np.zeros(8, bool)
    fixed[2] = True
    height = np.array([0.0, 1.0, 2.0, 5.0, 3.0, 1.0, 4.0, 4.0])
    assert floating_pins(K, fixed, height).tolist() == [3, 6]
    fixed[[3, 6]] = True
    assert floating_pins(K, fixed, height).size == 0


def test_pinned_cluster_gives_a_nonsingular_pressure_system():
    # a tank at rest with a 2x2 pocket of fluid nodes walled in at the far corner
    from mfem_py.flow import floating_pins
    from mfem_py.assembly import Assembler
    state, walls = _tank()
    sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls)
    tess = sol.tessellate()
    K = Assembler(tess).K()
    fixed = tess.free_surface | ~tess.in_kept
    # the tank's fluid has a free surface: nothing to pin
    assert floating_pins(K, fixed, state.x[:, 1]).size == 0
    # without the free surface the whole body floats: the condensed K is singular;
    # its top node is pinned, and then the condensed K is positive definite
    fixed = ~tess.in_kept
    pins = floating_pins(K, fixed, state.x[:, 1])
    assert pins.size == 1 and state.x[pins[0], 1] == state.x[tess.in_kept, 1].max()

    def smallest_eig(fix):
        keep = ~fix
        return np.linalg.eigvalsh(K.toarray()[np.ix_(keep, keep)])[[0, -1]]
    lo, hi = smallest_eig(fixed)
    assert abs(lo) < 1e-10 * hi
    fixed[pins] = True
    lo, hi = smallest_eig(fixed)
    assert lo > 1e-6 * hi


def _film_state(h=0.01):
    """Floor wall nodes at y = 0 (x = 0..10h) under a row of 4 fluid nodes at y = 0.8 h."""
    xw = np.column_stack([np.arange(11) * h, np.zeros(11)])
    xf = np.column_stack([(3 + np.arange(4)) * h, np.full(4, 0.8 * h)])
    normal = np.r_[np.tile([0.0, 1.0], (11, 1)), np.zeros((4, 2))]
    return ParticleState.from_points(np.vstack([xw, xf]), np.r_[np.ones(11, bool),
                                                                np.zeros(4, bool)], normal)


@pytest.mark.parametrize("mode", ["hydrostatic", "zero"])
def test_floor_under_a_one_node_film_gets_the_film_pressure(mode):
    h = 0.01
    sol = FlowSolver(_film_state(h), FluidProperties(), h, floor_film=mode)
    tess = sol.tessellate()
    s = sol.state
    film, values = floor_film(tess, wall_fluid_pairs(tess, s.is_wall), s, (0.0, 1.0), 1000.0 * G,
                              mode)
    # the floor nodes that share a kept triangle with the film, and only they
    touched = np.zeros(len(s.ids), bool)
    simp = tess.simplices[tess.kept_simplices]
    touched[simp[(~s.is_wall[simp]).any(axis=1)].ravel()] = True
    assert np.array_equal(film, touched & s.is_wall)
    assert film.sum() >= 4
    expected = 1000.0 * G * 0.8 * h if mode == "hydrostatic" else 0.0
    if mode == "zero":
        assert values is None
    else:
        assert np.allclose(values[film], expected, rtol=1e-12, atol=1e-12)
    sol.step(1e-4)
    assert np.allclose(sol.state.p[film], expected, rtol=1e-12, atol=1e-12)


def test_floor_under_deep_fluid_is_not_film():
    # the tank at rest: every floor node has an interior fluid neighbour
    state, walls = _tank()
    sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls)
    tess = sol.tessellate()
    film, _ = floor_film(tess, wall_fluid_pairs(tess, state.is_wall), state, (0.0, 1.0),
                         1000.0 * G)
    assert not film.any()


def _drop_at_wall_state(h=0.01):
    """A side wall at x = 0 (y = 0..10h) and one fluid node 0.9 h from it, moving into it."""
    xw = np.column_stack([np.zeros(11), np.arange(11) * h])
    x = np.vstack([xw, [[0.9 * h, 5.3 * h]]])
    normal = np.r_[np.tile([1.0, 0.0], (11, 1)), np.zeros((1, 2))]
    s = ParticleState.from_points(x, np.r_[np.ones(11, bool), False], normal)
    s.v[-1] = (-2.0, 0.0)
    return s


def test_drop_nodes_are_the_clusters_without_interior_nodes():
    # the tank at rest has none; a node beside a wall is one (its own cluster)
    state, walls = _tank()
    sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls)
    assert not drop_nodes(sol.tessellate(), state.is_wall).any()
    drop = _drop_at_wall_state(0.01)
    tess = FlowSolver(drop, FluidProperties(), 0.01).tessellate()
    assert np.array_equal(drop_nodes(tess, drop.is_wall), ~drop.is_wall)


@pytest.mark.parametrize("drop_film", [True, False])
def test_drop_meeting_a_side_wall_falls_no_faster_than_gravity(drop_film):
    # with drop_film the wall nodes that only the drop touches have p = 0 and the drop
    # falls at g; solved for, the wall node above it (not a contact node) takes a
    # pressure that pushes the drop down the wall far faster than its fall
    h, dt = 0.01, 1e-3
    sol = FlowSolver(_drop_at_wall_state(h), FluidProperties(), h, drop_film=drop_film)
    v0 = sol.state.v[-1].copy()
    sol.step(dt)
    dvy = sol.state.v[-1, 1] - v0[1]
    if drop_film:
        assert dvy == pytest.approx(-G * dt, rel=0.05)
    else:
        assert abs(dvy) > 10 * G * dt


@pytest.mark.parametrize("options", [{"levelset_band": 0.25, "levelset_depth": 1.0},
                                     {"wall_separation": 1.25}])
def test_rules_for_violent_flow_leave_a_tank_at_rest_unchanged(options):
    # at rest the advected previous fluid is this step's (the level-set filter drops and adds
    # nothing) and no node passes a wall top: pressures and motion are the same to the bit
    runs = []
    for opts in ({}, options):
        state, walls = _tank(jit=0.25)
        sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls, **opts)
        sol.set_initial_pressure()
        for _ in range(10):
            sol.step(2e-3)
        runs.append((sol.state.x.copy(), sol.state.p.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_drop_film_leaves_a_tank_without_drops_unchanged():
    # the tank's side-wall nodes touch the body's free-surface nodes, not drops: the
    # same pressures and motion to the bit, so the tank stays at rest as before
    runs = []
    for drop_film in (False, True):
        state, walls = _tank(jit=0.25)
        sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls, drop_film=drop_film)
        sol.set_initial_pressure()
        for _ in range(10):
            sol.step(2e-3)
        runs.append((sol.state.x.copy(), sol.state.p.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def _sheet_at_wall_state(h=0.01, n=8, v=3.0, v_top=3.0):
    """A side wall at x = 0 (y = 0..24 h) and a sheet one node thick 0.75 h from it
    (y = 3..10 h), rising at ``v``, its top node at ``v_top``."""
    xw = np.column_stack([np.zeros(25), np.arange(25) * h])
    xs = np.column_stack([np.full(n, 0.75 * h), (3 + np.arange(n)) * h])
    normal = np.r_[np.tile([1.0, 0.0], (25, 1)), np.zeros((n, 2))]
    s = ParticleState.from_points(np.vstack([xw, xs]), np.r_[np.ones(25, bool),
                                                             np.zeros(n, bool)], normal)
    s.v[25:] = (0.0, v)
    s.v[-1, 1] = v_top
    return s


def test_sheet_wall_nodes_are_the_side_wall_nodes_under_a_one_node_sheet():
    # the tank at rest: the side-wall nodes just above the still surface (their fluid
    # neighbours are the surface nodes); never a floor node
    state, walls = _tank()
    sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls)
    tess = sol.tessellate()
    mask = sheet_wall_nodes(tess, wall_fluid_pairs(tess, state.is_wall), state, np.r_[0, 1.0])
    assert mask.any() and np.all(np.abs(state.wall_normal[mask, 1]) < 0.5)
    s = _sheet_at_wall_state()
    tess = FlowSolver(s, FluidProperties(), 0.01).tessellate()
    mask = sheet_wall_nodes(tess, wall_fluid_pairs(tess, s.is_wall), s, np.r_[0, 1.0])
    y = s.x[mask, 1] / 0.01
    assert mask.sum() >= 8 and y.min() >= 2 and y.max() <= 11


@pytest.mark.parametrize("limit", [None, 2.0])
def test_a_stretching_sheet_on_a_side_wall_is_not_pulled_up_it(limit):
    # a free sheet on a frictionless wall falls at g. Its top node faster than the rest
    # (the sheet stretching), the solved wall nodes beside it take a suction of ~60 rho g h
    # that pulls the top node up the wall at ~13 g; with sheet_suction they get p = 0
    h, dt = 0.01, 5e-4
    sol = FlowSolver(_sheet_at_wall_state(h, v_top=4.0), FluidProperties(), h,
                     sheet_suction=limit)
    v0 = sol.state.v.copy()
    sol.step(dt)
    s = sol.state
    acc_y = (s.v[s.fluid, 1] - v0[s.fluid, 1]) / dt
    p_wall_min = s.p[s.is_wall].min() / (1000 * G * h)
    if limit is None:
        assert acc_y[-1] > 0 and p_wall_min < -10
    else:
        assert sol.counters.sheet_clips > 0 and p_wall_min >= -limit
        assert acc_y == pytest.approx(np.full(len(acc_y), -G), rel=0.02)


@pytest.mark.parametrize("option,case,steps", [
    ("sheet_suction", "uniform", 5), ("sheet_suction", "compressed", 1),
    ("sheet_suction", "tank", 5), ("sheet_pressure", "uniform", 5), ("sheet_pressure", "tank", 5)])
def test_sheet_limits_leave_sheets_within_them_and_a_tank_at_rest_unchanged(option, case, steps):
    # a uniform sheet, a compressed one (top node slower: a positive wall pressure, which
    # sheet_suction keeps) and the jittered tank at rest, whose side-wall node above the still
    # surface takes -rho g dy = -1.0 rho g h, run bit for bit as without the limit
    runs = []
    for limit in (None, 2.0):
        if case == "tank":
            state, walls = _tank(jit=0.25)
        else:
            state, walls = _sheet_at_wall_state(v_top=3.0 if case == "uniform" else 2.0), None
        sol = FlowSolver(state, FluidProperties(), 0.01, walls=walls, **{option: limit})
        if case == "tank":
            sol.set_initial_pressure()
        for _ in range(steps):
            sol.step(5e-4)
        assert sol.counters.sheet_clips == 0
        runs.append((sol.state.x.copy(), sol.state.p.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    if case == "tank":
        s = sol.state
        assert s.p[s.is_wall].min() == pytest.approx(-1000 * G * 0.01, rel=1e-6)


@pytest.mark.parametrize("v_top", [2.0, 4.0])
@pytest.mark.parametrize("limit", [None, 2.0])
def test_a_one_node_sheet_on_a_side_wall_is_not_pushed_off_it(limit, v_top):
    # a sheet compressed (top node slower) or stretched along a frictionless wall: the solved
    # wall nodes beside it take +-63 rho g h, which pushes its top nodes off the wall (or pulls
    # them into it) at ~40 g and brakes (or lifts) them along it; with sheet_pressure both
    # signs are limited, and the sheet falls at g without a push across the wall
    h, dt = 0.01, 5e-4
    sol = FlowSolver(_sheet_at_wall_state(h, v_top=v_top), FluidProperties(), h,
                     sheet_pressure=limit)
    v0 = sol.state.v.copy()
    sol.step(dt)
    s = sol.state
    acc = (s.v[s.fluid] - v0[s.fluid]) / dt
    p_wall = np.abs(s.p[s.is_wall]).max() / (1000 * G * h)
    if limit is None:
        assert p_wall > 50 and abs(acc[-1, 0]) > 30 * G
    else:
        assert sol.counters.sheet_clips > 0 and p_wall <= limit
        assert acc[:, 1] == pytest.approx(np.full(len(acc), -G), rel=0.02)
        assert np.abs(acc[:, 0]).max() < 0.01 * G


def test_floor_film_is_checked():
    with pytest.raises(ValueError, match="floor_film"):
        FlowSolver(_film_state(), FluidProperties(), 0.01, floor_film="yes")


@pytest.mark.parametrize("mode,bounded", [("hydrostatic", True), (None, False)])
def test_floor_pressure_under_the_surge_stays_below_the_static_column(mode, bounded):
    # a/10 dam break to T = 2.8: on the floor ahead of the column (1.5a < x < 3.9a)
    # the pressure of the spreading surge should stay below the column's own
    # static bottom pressure rho g 2a. Solved for under the one-node film at the
    # tip, the floor took 6,963 Pa (2.4 rho g 2a); with the film's hydrostatic
    # pressure 1,398 Pa.
    from mfem_py.dambreak import dam_break_solver, dam_break_scales
    a = 0.146
    # T <= 2.8: the spreading surge, before its tip reaches the far wall (impact)
    _, _, _, t_end = dam_break_scales(10, a, 2 * a, T_end=2.8)
    # walls at the column height: the geometry the film spikes were measured in
    sol, _ = dam_break_solver(10, floor_film=mode, tank_height=2 * a)
    peak = [0.0]

    def watch(s, rec):
        st = s.state
        floor = st.is_wall & (st.x[:, 1] < 1e-9) & (st.x[:, 0] > 1.5 * a) & (st.x[:, 0] < 3.9 * a)
        peak[0] = max(peak[0], float(st.p[floor].max()))
    sol.run(t_end, callback=watch)
    assert (peak[0] < 1000 * G * 2 * a) == bounded


def test_direct_pressure_solve_matches_cg_after_20_dam_break_steps():
    """The pressure solve is a strategy: scipy's splu against AMG-CG at rtol 1e-12."""
    from mfem_py.dambreak import dam_break_solver
    from mfem_py.solvers import default_pressure_solver
    runs = []
    for solver in ("direct", default_pressure_solver(2, rtol=1e-12)):
        # the volume correction's own solve runs to 1e-3 by design: off here
        sol, _ = dam_break_solver(10, pressure_solver=solver, volume_correction=None,
                                  volume_relax=None)
        x0 = sol.state.x.copy()
        for _ in range(20):
            sol.step()
        runs.append(sol.state)
    a, b = runs
    h = 0.0146
    assert np.array_equal(a.ids, b.ids) and len(a.ids) == len(x0)
    assert np.abs(a.x - x0).max() > 0.1 * h  # the column has started to collapse
    assert np.abs(a.x - b.x).max() < 1e-9 * h


def test_spreading_never_pushes_a_node_out_of_the_domain():
    # above a wall's top no wall keeps a node in the tank: a pair there whose push
    # would carry one node across the wall's line stays put (position-only node
    # management must not take fluid out of the case); a pair in the tank is spread
    a = 0.146
    h = a / 10
    state, walls = dam_break_state(h)
    W, top = 4 * a, 2 * a
    pairs = np.array([[W - 0.05 * h, top + 5 * h], [W - 0.35 * h, top + 5 * h],
                      [2 * a, 1.5 * a], [2 * a + 0.3 * h, 1.5 * a]])
    state = state.append_fluid(pairs, np.zeros_like(pairs), np.zeros(4))
    state.mass = np.ones(len(state.ids))
    sol = FlowSolver(state, FluidProperties(), h, walls=walls, spread_gamma=0.5)
    x = sol._spread(sol.state, sol.state.fluid)
    assert not walls.escaped(x).any()
    np.testing.assert_array_equal(x[-4:-2], pairs[:2])
    assert np.linalg.norm(x[-1] - x[-2]) == pytest.approx(0.5 * h, rel=1e-9)
    # without the domain test the first pair would be spread: equal masses share the
    # 0.2 h gap, so the first node would move 0.1 h, out of the tank
    assert walls.escaped(pairs[:1] + [0.1 * h, 0.0])[0]
