"""The evolving nodes of a flow: :class:`ParticleState`."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_points

__all__ = ["ParticleState"]


@dataclass
class ParticleState:
    """Nodes of a flow: ids, positions, velocities, pressure and wall data.

    Attributes
    ----------
    ids : ndarray of int, shape (N,)
        Persistent node ids (unique, never renumbered).
    x, v : ndarray, shape (N, dim)
        Positions (m) and velocities (m/s).
    p : ndarray, shape (N,)
        Pressure (Pa).
    is_wall : ndarray of bool, shape (N,)
    wall_normal : ndarray, shape (N, dim)
        Unit inward normal of wall nodes for the slip condition; zero rows
        (fluid nodes, wall corners) mean "no slip direction".
    wall_id : ndarray of int, shape (N,), optional
        Index of each wall node's wall in the case's
        :class:`~mfem_py.walls.Walls`, -1 for fluid nodes (default: wall 0
        for every wall node).
    mass : ndarray, shape (N,), optional
        Mass of each fluid node (kg; per metre of depth in 2-D), 0 on wall
        nodes: the fluid's ``ρ V₀`` split by the lumped volumes at the start
        (:func:`mfem_py.flow.energy.initial_node_masses`) and moved between
        nodes by node management. ``None`` until the solver sets it.
    """

    ids: np.ndarray
    x: np.ndarray
    v: np.ndarray
    p: np.ndarray
    is_wall: np.ndarray
    wall_normal: np.ndarray
    wall_id: np.ndarray = None
    mass: np.ndarray = None

    def __post_init__(self):
        n = len(self.ids)
        x = np.asarray(self.x)
        if x.ndim != 2 or x.shape[0] != n:
            raise ValueError(f"x must have shape ({n}, dim) for {n} ids, got {x.shape}")
        d = x.shape[1]
        for name, shape in (("v", (n, d)), ("p", (n,)), ("is_wall", (n,)),
                            ("wall_normal", (n, d))):
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ValueError(f"{name} must have shape {shape}, got {got}")
        if n and len(np.unique(self.ids)) != n:
            raise ValueError("ids must be unique")
        if self.wall_id is None:
            self.wall_id = np.where(self.is_wall, 0, -1)
        elif np.shape(self.wall_id) != (n,) or np.any((self.wall_id >= 0) != self.is_wall):
            raise ValueError("wall_id must have shape (N,), >= 0 exactly on wall nodes")
        if self.mass is not None:
            self.mass = np.asarray(self.mass, float)
            if self.mass.shape != (n,) or not np.all(np.isfinite(self.mass)) or \
                    np.any(self.mass < 0):
                raise ValueError(f"mass must be a finite non-negative ({n},) array")

    @classmethod
    def from_points(cls, points, is_wall, wall_normal=None, velocity=None, wall_id=None):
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
        return cls(np.arange(n), x.copy(), v, np.zeros(n), is_wall.copy(), wn.copy(),
                   None if wall_id is None else np.asarray(wall_id, np.int64).copy())

    @classmethod
    def from_walls(cls, walls, fluid_points, h):
        """Fluid nodes first, then the walls' nodes at spacing ``h``, at rest.

        Fluid points within ``h/2`` of a wall or inside an obstacle are left
        out (the wall nodes stand there).
        """
        xw, nw, wid = walls.nodes(h)
        xf = as_points(fluid_points)
        drop = (walls.distance(xf)[0] < 0.5 * h) | walls.solid(xf)
        xf = xf[~drop]
        n_f = len(xf)
        return cls.from_points(np.concatenate([xf, xw]),
                               np.r_[np.zeros(n_f, bool), np.ones(len(xw), bool)],
                               np.concatenate([np.zeros_like(xf), nw]),
                               wall_id=np.r_[np.full(n_f, -1), wid])

    @property
    def fluid(self):
        """Boolean mask of fluid nodes."""
        return ~self.is_wall

    def subset(self, keep):
        """The state restricted to the nodes ``keep`` (bool mask or indices)."""
        return ParticleState(self.ids[keep], self.x[keep], self.v[keep], self.p[keep],
                             self.is_wall[keep], self.wall_normal[keep], self.wall_id[keep],
                             None if self.mass is None else self.mass[keep])

    def append_fluid(self, x, v, p, mass=None):
        """The state with fluid nodes appended (new ids above the largest)."""
        k, d = x.shape
        if (mass is None) != (self.mass is None):
            raise ValueError("appended nodes need masses exactly when the state has them")
        start = self.ids.max() + 1 if len(self.ids) else 0
        return ParticleState(
            np.r_[self.ids, start + np.arange(k)], np.vstack([self.x, x]),
            np.vstack([self.v, v]), np.r_[self.p, p], np.r_[self.is_wall, np.zeros(k, bool)],
            np.vstack([self.wall_normal, np.zeros((k, d))]), np.r_[self.wall_id, np.full(k, -1)],
            None if mass is None else np.r_[self.mass, mass])
