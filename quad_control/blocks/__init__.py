"""Building blocks shared by the controllers: the PI + filtered-D block of paper 000 and the
state-space system (continuous or discrete, python-control naming)."""

from quad_control.blocks.pid import PIDBlock
from quad_control.blocks.statespace import DiscreteStateSpace, StateSpace

__all__ = ["DiscreteStateSpace", "PIDBlock", "StateSpace"]
