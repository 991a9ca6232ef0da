"""Discrete building blocks shared by the controllers: the PI + filtered-D block of paper 000
and a discrete state-space system (python-control naming)."""

from quad_control.blocks.pid import PIDBlock
from quad_control.blocks.statespace import DiscreteStateSpace

__all__ = ["DiscreteStateSpace", "PIDBlock"]
