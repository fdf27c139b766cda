"""Weakly-compressible SPH (the lecture's second particle method).

Cubic spline kernel, continuity alternatives I/II, symmetric momentum with
Monaghan artificial viscosity, Tait equation of state, XSPH, three wall
models (repulsive boundary particles, perfect reflection, fixed layers) and
a staggered leapfrog with CFL and force limits.
"""
from .dam_break import DEFAULT_PROBE_HEIGHTS, dam_break_solver, run_sph_dam_break
from .equations import (artificial_viscosity, continuity_rate, default_sound_speed,
                        interpolate, interpolate_gradient, momentum_rate, sound_speed,
                        tait_B, tait_density, tait_internal_energy, tait_pressure,
                        xsph_correction)
from .gravity_current import (fit_front_speed, front_speed_theory, lock_release_solver,
                              run_lock_release)
from .integrator import SimulationDiverged, stable_time_step
from .kernels import SIGMA, cubic_spline, cubic_spline_dwdr, cubic_spline_gradient
from .neighbours import cross_pairs, pairs
from .output import state_fields, vtu_callback
from .setup import (fixed_wall_particles, fluid_block, hydrostatic_density, make_walls,
                    repulsive_wall_particles, tank_solver)
from .solver import WCSPH, Particles
from .walls import WALL_MODELS, ReflectiveWalls, RepulsiveWall

__all__ = [
    "SIGMA", "cubic_spline", "cubic_spline_dwdr", "cubic_spline_gradient",
    "pairs", "cross_pairs",
    "default_sound_speed", "tait_B", "tait_pressure", "tait_density", "sound_speed",
    "tait_internal_energy", "continuity_rate", "momentum_rate", "artificial_viscosity",
    "xsph_correction", "interpolate", "interpolate_gradient",
    "SimulationDiverged", "stable_time_step",
    "Particles", "WCSPH", "WALL_MODELS", "RepulsiveWall", "ReflectiveWalls",
    "fluid_block", "hydrostatic_density", "fixed_wall_particles",
    "repulsive_wall_particles", "make_walls", "tank_solver",
    "dam_break_solver", "run_sph_dam_break", "DEFAULT_PROBE_HEIGHTS",
    "state_fields", "vtu_callback",
    "lock_release_solver", "run_lock_release", "front_speed_theory", "fit_front_speed",
]
