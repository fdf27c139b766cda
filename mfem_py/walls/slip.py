"""Free slip: kinematic slip ``v·n = 0`` with the tangential mean of the fluid neighbours."""
from __future__ import annotations

import numpy as np

from .base import WallCondition

__all__ = ["Slip", "tangential"]


def tangential(v, normal):
    """The part of ``v`` tangential to the unit ``normal`` (rows); zero where the normal is zero.

    A node with a zero normal is a corner, where no slip direction exists.
    """
    out = v - np.sum(v * normal, axis=1)[:, None] * normal
    out[np.all(normal == 0, axis=1)] = 0.0
    return out


class Slip(WallCondition):
    """Free-slip wall: a wall node carries the tangential part of its fluid neighbours' mean.

    Integrating the wall nodes' own momentum equations instead is unstable:
    a dry wall node reached only through a corner element has a tiny lumped
    mass.
    """

    uses_fluid_mean = True

    def velocity(self, t, normal, fluid_mean):
        return tangential(fluid_mean, normal)
