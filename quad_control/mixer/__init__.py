"""Control allocation: saturated inverse (paper 000) and PX4-style sequential desaturation."""

from quad_control.mixer import inverse, sequential  # noqa: F401  (registers the mixers)
from quad_control.mixer.base import Allocation, Mixer, available, make_mixer, register

__all__ = ["Allocation", "Mixer", "available", "make_mixer", "register"]
