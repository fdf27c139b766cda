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
    """

    ids: np.ndarray
    x: np.ndarray
    v: np.ndarray
    p: np.ndarray
    is_wall: np.ndarray
    wall_normal: np.ndarray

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

    def append_fluid(self, x, v, p):
        """The state with fluid nodes appended (new ids above the largest)."""
        k, d = x.shape
        start = self.ids.max() + 1 if len(self.ids) else 0
        return ParticleState(
            np.r_[self.ids, start + np.arange(k)], np.vstack([self.x, x]),
            np.vstack([self.v, v]), np.r_[self.p, p], np.r_[self.is_wall, np.zeros(k, bool)],
            np.vstack([self.wall_normal, np.zeros((k, d))]))
