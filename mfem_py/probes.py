"""What a run records: probes evaluated on a running simulation of either method.

A probe has a ``name`` (its column) and ``measure(sim)``, where ``sim`` is a
running simulation (:class:`mfem_py.driver.Simulation`): it asks the
simulation for fluid positions, pressures at points or water levels, so the
same probe works for MFEM and SPH.

* :class:`TimeScale` — dimensionless time ``t * factor``;
* :class:`Front` — distance of the surge front from the wall the column
  starts at, over a length scale;
* :class:`ResidualHeight` — height of the fluid at that wall, over a scale;
* :class:`WaterLevel` — the water level at a vertical gauge;
* :class:`PressureProbe` — the pressure at a point (written to ``probes.csv``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .diagnostics import front_position, residual_height

__all__ = ["TimeScale", "Front", "ResidualHeight", "WaterLevel", "PressureProbe"]


def _from_wall(x, wall_x, direction):
    """Coordinates with the first axis replaced by the distance from the wall ``x = wall_x``
    into the fluid (``direction`` +1: the fluid lies at larger ``x``)."""
    y = np.array(x, float)
    y[:, 0] = direction * (y[:, 0] - wall_x)
    return y


@dataclass(frozen=True)
class TimeScale:
    """Dimensionless time ``t * factor`` (e.g. ``T = t sqrt(n² g / a)``)."""

    name: str
    factor: float

    def measure(self, sim):
        return sim.t * self.factor


@dataclass(frozen=True)
class Front:
    """Surge front: distance from the wall of the farthest node of the main fluid body.

    The body is the largest connected set of fluid nodes (neighbours within
    ``connect`` spacings), so detached drops are ignored; the result is over
    ``scale`` (``Z = x_front / a``). With ``density``, only the fluid of that
    density (the front of a gravity current).

    Parameters
    ----------
    wall_x : float
        ``x`` of the wall the column starts at (m).
    direction : {1, -1}
        +1 when the fluid lies at larger ``x`` (a column at the left wall).
    scale : float
        Length scale (m).
    """

    name: str
    wall_x: float
    direction: int
    scale: float
    connect: float = 1.5

    density: float = None

    def measure(self, sim):
        pts = sim.fluid_points() if self.density is None else sim.fluid_points(self.density)
        x = _from_wall(pts, self.wall_x, self.direction)
        return (front_position(x, None, sim.spacing, self.connect) + sim.cell_offset) / \
            self.scale


@dataclass(frozen=True)
class ResidualHeight:
    """Highest fluid node within ``band`` spacings of the wall the column starts at, over ``scale``."""

    name: str
    wall_x: float
    direction: int
    scale: float
    band: float = 1.5

    def measure(self, sim):
        x = _from_wall(sim.fluid_points(), self.wall_x, self.direction)
        return (residual_height(x, None, sim.spacing, band=self.band) + sim.cell_offset) / \
            self.scale


@dataclass(frozen=True)
class WaterLevel:
    """Water level at the vertical gauge ``x = x_gauge`` over ``scale`` (see the methods'
    ``water_level``)."""

    name: str
    x: float
    scale: float

    def measure(self, sim):
        return sim.water_level(self.x) / self.scale


@dataclass(frozen=True)
class PressureProbe:
    """Pressure (Pa) at a point, e.g. on a wall; its column is ``name``."""

    name: str
    point: tuple

    def measure(self, sim):
        return float(sim.pressure_at(np.asarray([self.point], float))[0])
