"""The case model: geometry, fluid, initial regions, probes, end time and outputs."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..flow import FluidProperties, ParticleState
from ..geometry import fill_box, fill_polygon
from ..walls import Walls

__all__ = ["Box", "Polygon", "Case"]


@dataclass(frozen=True)
class Box:
    """A fluid region ``[lower, upper]``, filled at spacing ``h`` faces included.

    ``density`` (kg/m³) gives the region its own fluid (multi-density SPH);
    ``None``: the case's fluid.
    """

    lower: tuple
    upper: tuple
    density: float = None

    def points(self, h):
        """Nodes of the region at spacing ``h`` (MFEM: nodes on the faces)."""
        return fill_box(self.lower, self.upper, h)

    @property
    def bounds(self):
        return np.asarray(self.lower, float), np.asarray(self.upper, float)


@dataclass(frozen=True)
class Polygon:
    """A 2-D fluid region bounded by ``vertices``, filled with the lattice of spacing ``h``."""

    vertices: tuple

    def points(self, h):
        return fill_polygon(self.vertices, h)

    @property
    def bounds(self):
        v = np.asarray(self.vertices, float)
        return v.min(axis=0), v.max(axis=0)


@dataclass
class Case:
    """A free-surface flow problem, independent of the method that runs it.

    Parameters
    ----------
    name : str
        Short name, used for file names (``vtu/<name>.pvd``, ``<name>.gif``).
    kind : str
        What the case is (``"dam-break"``, ``"hydrostatic"``, ``"tank"``, ...):
        with :attr:`geometry` it selects the experimental reference.
    walls : Walls
    regions : sequence of Box or Polygon
        Initial fluid regions (at rest).
    fluid : FluidProperties
    h : float
        Node / particle spacing (m).
    t_end : float
        End time (s).
    probes : sequence
        Series probes (:mod:`mfem_py.probes`), one ``timeseries.csv`` column each.
    pressure_probes : sequence of PressureProbe
        Pressure points, the columns of ``probes.csv`` (Pa).
    frames : int
        Number of output times (VTU files, PNG frames of the GIF).
    geometry : dict
        Named lengths of the case (m), e.g. ``column_width``, ``tank_width``.
    params : dict
        What ``run.json`` records of the case beyond the above.
    description : str
    """

    name: str
    kind: str
    walls: Walls
    regions: tuple
    fluid: FluidProperties
    h: float
    t_end: float
    probes: tuple = ()
    pressure_probes: tuple = ()
    frames: int = 30
    geometry: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    description: str = ""

    def __post_init__(self):
        for name in ("h", "t_end"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise TypeError(f"{name} must be a number, got {type(v).__name__} {v!r}")
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v!r}")
        if isinstance(self.frames, bool) or not isinstance(self.frames, (int, np.integer)) \
                or self.frames < 1:
            raise ValueError(f"frames must be an integer >= 1, got {self.frames!r}")
        if not isinstance(self.walls, Walls):
            raise TypeError(f"walls must be a mfem_py.walls.Walls, got {type(self.walls).__name__}")
        if not isinstance(self.fluid, FluidProperties):
            raise TypeError("fluid must be FluidProperties")
        self.regions = tuple(self.regions)
        if not self.regions:
            raise ValueError("a case needs at least one fluid region")
        names = [p.name for p in (*self.probes, *self.pressure_probes)]
        if len(set(names)) != len(names):
            raise ValueError(f"probe names must be unique, got {names}")

    @property
    def dim(self):
        return len(self.fluid.gravity)

    @property
    def densities(self):
        """The distinct fluid densities of the regions (kg/m³)."""
        return sorted({self.fluid.density if getattr(r, "density", None) is None else
                       float(r.density) for r in self.regions})

    def fluid_points(self, h=None):
        """The regions' nodes at spacing ``h`` (default :attr:`h`), duplicates removed."""
        h = self.h if h is None else h
        pts = np.concatenate([r.points(h) for r in self.regions])
        if len(self.regions) > 1:
            pts = np.unique(np.round(pts / (1e-9 * h)) * (1e-9 * h), axis=0)
        return pts

    def mfem_state(self):
        """MFEM nodes at rest: the regions' nodes, then the walls' nodes."""
        return ParticleState.from_walls(self.walls, self.fluid_points(), self.h)

    @property
    def extent(self):
        """``(xmin, xmax, ymin, ymax)`` of the walls and regions (for snapshots)."""
        lo = np.min([r.bounds[0] for r in self.regions], axis=0)
        hi = np.max([r.bounds[1] for r in self.regions], axis=0)
        for w in self.walls:
            if w.geometry is not None:
                v = w.geometry.facets.reshape(-1, self.dim)
                lo, hi = np.minimum(lo, v.min(axis=0)), np.maximum(hi, v.max(axis=0))
        return float(lo[0]), float(hi[0]), float(lo[-1]), float(hi[-1])

    def describe(self):
        """A JSON-able description (for ``run.json``)."""
        return {"name": self.name, "kind": self.kind, "h": self.h, "t_end": self.t_end,
                "frames": int(self.frames), "geometry": dict(self.geometry),
                "walls": self.walls.describe(), "density": self.fluid.density,
                "viscosity": self.fluid.viscosity, "gravity": list(self.fluid.gravity),
                "regions": [{"kind": type(r).__name__, **{k: (None if v is None else np.asarray(v).tolist())
                                                           for k, v in vars(r).items()}}
                            for r in self.regions],
                "probes": [p.name for p in self.probes],
                "pressure_probes": {p.name: list(p.point) for p in self.pressure_probes},
                **self.params}
