"""Rate controllers behind one interface (:class:`RateController`)."""

from quad_control.rate import pid  # noqa: F401  (registers "pid")
from quad_control.rate.base import RateController, available, make_rate_controller, register

__all__ = ["RateController", "available", "make_rate_controller", "register"]
