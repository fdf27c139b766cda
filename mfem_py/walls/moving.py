"""A wall moving rigidly with a prescribed position and velocity (e.g. a piston wavemaker)."""
from __future__ import annotations

import numpy as np

from .base import WallCondition
from .slip import tangential

__all__ = ["MovingWall", "piston"]


class MovingWall(WallCondition):
    """A rigid wall translated by ``position(t)`` with velocity ``velocity(t)``.

    Its nodes move with the wall and carry its velocity plus, with
    ``slip=True``, the tangential part of the fluid neighbours' mean
    velocity relative to the wall (free slip in the wall's frame).

    Parameters
    ----------
    position : callable
        ``t -> (dim,)`` displacement (m) from the initial position;
        ``position(0)`` should be 0.
    velocity : callable
        ``t -> (dim,)`` velocity (m/s), the derivative of ``position``.
    slip : bool
        Free slip (True) or no slip relative to the wall.
    """

    moving = True

    def __init__(self, position, velocity, slip=True):
        if not (callable(position) and callable(velocity)):
            raise TypeError("position and velocity must be callables of t")
        self._position, self._velocity, self.slip = position, velocity, bool(slip)
        self.uses_fluid_mean = self.slip

    def offset(self, t):
        return np.asarray(self._position(t), float)

    def wall_velocity(self, t):
        return np.asarray(self._velocity(t), float)

    def velocity(self, t, normal, fluid_mean):
        u = np.broadcast_to(self.wall_velocity(t), normal.shape)
        if not self.slip:
            return np.array(u)
        return u + tangential(fluid_mean - u, normal)

    def describe(self):
        return {"condition": "MovingWall", "slip": self.slip}


def piston(stroke, period=None, speed=None, axis=0, dim=2):
    """A piston wavemaker: sinusoidal ``stroke/2 (1 − cos 2πt/T)``, or a constant ``speed``.

    Parameters
    ----------
    stroke : float
        Total travel (m) of the sinusoidal motion; with ``speed``, the
        distance after which the piston stops.
    period : float, optional
        Period ``T`` (s) of the sinusoidal motion.
    speed : float, optional
        Constant speed (m/s) instead: the piston moves ``speed * t`` until
        it has travelled ``stroke``, then stops.
    axis : int
        Direction of motion.
    dim : int
    """
    if (period is None) == (speed is None):
        raise ValueError("give exactly one of period and speed")
    e = np.zeros(dim)
    e[axis] = 1.0
    if period is not None:
        w = 2 * np.pi / period
        return MovingWall(lambda t: 0.5 * stroke * (1 - np.cos(w * t)) * e,
                          lambda t: 0.5 * stroke * w * np.sin(w * t) * e)
    t_stop = abs(stroke / speed)
    return MovingWall(lambda t: speed * min(t, t_stop) * e,
                      lambda t: (speed if t < t_stop else 0.0) * e)
