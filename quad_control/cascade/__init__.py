"""PX4-like position and attitude loops of paper 000 (5)-(7)."""

from quad_control.cascade.attitude import AttitudeControl
from quad_control.cascade.discrete import PIDBlock
from quad_control.cascade.position import PositionControl, PositionGains, PositionOutput

__all__ = ["AttitudeControl", "PIDBlock", "PositionControl", "PositionGains", "PositionOutput"]
