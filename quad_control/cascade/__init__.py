"""PX4-like position and attitude loops of paper 000 (5)-(7)."""

from quad_control.cascade.attitude import AttitudeControl
from quad_control.cascade.cascade import Cascade, CascadeOutput, CascadeParams
from quad_control.cascade.position import PositionControl, PositionGains, PositionOutput

__all__ = [
    "AttitudeControl",
    "Cascade",
    "CascadeOutput",
    "CascadeParams",
    "PositionControl",
    "PositionGains",
    "PositionOutput",
]
