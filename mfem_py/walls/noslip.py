"""No slip: wall nodes at rest."""
from __future__ import annotations

from .base import WallCondition

__all__ = ["NoSlip"]


class NoSlip(WallCondition):
    """No-slip wall: its nodes carry ``v = 0``."""
