"""Lagrangian free-surface incompressible flow with MFEM (fractional step, PFEM 2004).

Every step of :class:`FlowSolver`:

1. merge nodes that have become coincident (state averaged, logged);
2. re-tessellate all nodes with the alpha-shape (:class:`~mfem_py.Tessellation`);
   free-surface nodes (boundary nodes that are not wall nodes) get ``p = 0``;
3. assemble ``K``, the lumped mass ``M_L`` and ``G`` (:class:`~mfem_py.Assembler`);
4. predictor
   ``v* = vⁿ + Δt [g − (μ/ρ) K v / M_L − θ (1/ρ) G pⁿ / M_L]``, explicit
   except for the diagonal of the viscous term (:func:`viscous_predictor`);
5. pressure Poisson ``(K + cS) pⁿ⁺¹ = −(ρ/Δt) D v* + θ K pⁿ`` (solved for the increment ``pⁿ⁺¹ − θ pⁿ``) with
   ``p = 0`` on the free surface (:func:`stabilized_pressure_matrix`), by the
   pressure solver (:mod:`mfem_py.solvers`);
6. explicit correction ``vⁿ⁺¹ = v* − (Δt/ρ) G (pⁿ⁺¹ − θ pⁿ) / M_L``;
7. move the fluid nodes ``xⁿ⁺¹ = xⁿ + Δt vⁿ⁺¹`` (wall nodes are fixed), with
   the volume correction;
8. node management: insertion into large elements, particle shifting, the
   walls' keep-out, and last the merge of fluid pairs closer than
   ``merge_gamma h``, so that the cloud a step ends with has no close pairs.

``p = 0`` is imposed on the free-surface nodes and on the wall nodes where
the free surface meets a wall (:meth:`~mfem_py.Tessellation.contact_nodes`):
left Neumann, such a node takes a spurious negative pressure that sucks the
adjacent free-surface node into the wall. Wall nodes above the fluid they
touch stay Neumann, so a tank at rest stays a discrete fixed point, and
floor nodes (normal within 60° of the upward direction) stay Neumann so that
they carry the pressure under a thin front. Under a film one node thick the
floor pressure is prescribed, the film's hydrostatic ``ρ|g|δ``
(:func:`~mfem_py.flow.boundary.floor_film`).

Walls carry ``v = 0`` (no-slip) or the tangential part of the mean velocity
of their fluid neighbours (kinematic slip, ``v·n = 0``); wall nodes with a
zero normal (corners) are fixed. Nodes in no kept element get ``p = 0``;
isolated fluid nodes fall freely. ``θ = 1`` is the incremental scheme,
``θ = 0`` the non-incremental one.

Time step: ``Δt = min(dt_max, C h / max|v|)``; a step that would invert a
kept element is retried with half the step (at most ``max_halvings`` times,
then :class:`FlowError`).
"""
from .config import FlowConfig, FluidProperties
from .operators import (floating_pins, initial_pressure, pressure_stabilization,
                        stabilized_pressure_matrix, viscous_predictor)
from .solver import FlowCounters, FlowError, FlowSolver, StepRecord
from .state import ParticleState

__all__ = ["FluidProperties", "FlowConfig", "ParticleState", "FlowSolver", "FlowError",
           "FlowCounters", "StepRecord", "initial_pressure", "floating_pins",
           "pressure_stabilization", "stabilized_pressure_matrix", "viscous_predictor"]
