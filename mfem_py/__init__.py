"""mfem_py: the Meshless Finite Element Method for free-surface particle flows.

Idelsohn, Oñate, Calvo & Del Pin (2002/2003). A cloud of nodes is
re-tessellated (Delaunay -> extended Delaunay tessellation -> alpha-shape),
non-Sibsonian (Laplace) shape functions are built on each element and the
equations are solved by a Galerkin method. A weakly-compressible SPH solver
(:mod:`mfem_py.sph`) runs the same problems for comparison.

>>> import numpy as np
>>> import mfem_py
>>> tess = mfem_py.Tessellation(mfem_py.geometry.lattice([0, 0], [1, 1], 0.25))
>>> K = mfem_py.stiffness(tess)
>>> float(abs(K.sum(axis=1)).max()) < 1e-12
True

A case (walls, fluid regions, probes, end time) runs with either method:

>>> case = mfem_py.cases.get_case("dam-break", resolution=6, t_end=0.01)
>>> res = mfem_py.run(case, "mfem")
>>> res.summary["steps"] > 0, res.summary["reference"]
(True, 'Martin & Moyce (1952), Koshizuka & Oka (1996)')
"""
import logging

from . import cases, geometry, probes, sph, walls
from .assembly import (Assembler, PrecomputedBasis, divergence, gradient, load, lumped_mass,
                       mass, stiffness)
from .cases import Case, dam_break_state, get_case, load_case, tank_state
from .dambreak import DamBreakResult, compare_with_experiment, run_dam_break
from .driver import RunResult, run
from .interrupt import RunInterrupted
from .flow import (FlowConfig, FlowError, FlowSolver, FluidProperties, ParticleState,
                   initial_pressure, pressure_stabilization, viscous_predictor)
from .interpolate import evaluate, locate, probe_matrix
from .poisson import PoissonResult, solve_poisson
from .schemes import SCHEMES, scheme_options
from .shape import barycentric, laplace_shape, laplace_shape_2d, laplace_shape_3d
from .solvers import (AMGCG, Condensation, DirectSolver, LinearSolver, SolveInfo, amg_solver,
                      default_pressure_solver, linear_solver, solve_dirichlet)
from .tessellation import CoincidentNodesError, Tessellation

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "__version__", "geometry", "sph", "walls", "cases", "probes",
    # tessellation and shape functions
    "Tessellation", "CoincidentNodesError", "laplace_shape", "laplace_shape_2d",
    "laplace_shape_3d", "barycentric",
    "evaluate", "locate", "probe_matrix",
    # Galerkin operators and solvers
    "Assembler", "PrecomputedBasis", "stiffness", "mass", "lumped_mass", "gradient",
    "divergence", "load", "SolveInfo", "amg_solver", "solve_dirichlet", "Condensation",
    "LinearSolver", "AMGCG", "DirectSolver", "linear_solver", "default_pressure_solver",
    "PoissonResult", "solve_poisson",
    # free-surface flow
    "FluidProperties", "FlowConfig", "ParticleState", "FlowSolver", "FlowError",
    "initial_pressure", "pressure_stabilization", "viscous_predictor", "tank_state",
    "dam_break_state",
    # cases and the driver
    "Case", "get_case", "load_case", "run", "RunResult", "RunInterrupted", "SCHEMES",
    "scheme_options",
    "run_dam_break", "DamBreakResult", "compare_with_experiment",
]
