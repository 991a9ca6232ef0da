"""Thrust-raising desaturation (``mixer.method: thrust_raising``).

What it is, compared with PX4 (``quad_control/mixer/px4.py`` has PX4's exact algorithm): where
nothing saturates it equals PX4's allocation to rounding. Where a rotor hits a bound it moves
the collective thrust *both ways* to keep the full roll/pitch torque, which is PX4's
``MC_AIRMODE = 1`` (roll/pitch airmode), not airmode off; and it handles yaw differently from
PX4 (yaw is scaled down into the room left, with no headroom above the upper bound and no
thrust reduction for yaw). The paper-000 experiments (variant ``sequential_mixer``) use it (it
was the mixer ``sequential`` before the method/effectiveness split; the numbers are the same).
Written anew:

1. Roll, pitch and thrust: u = X^-1 (T, tau_x, tau_y, 0). If u leaves [0, T_max], shift all
   rotors along the thrust direction t = X^-1 e1 (this changes the collective thrust, up or
   down, not the torques). If the roll/pitch spread alone exceeds the range, the roll/pitch
   torques are scaled down (keeping their direction) until they fit, and the thrust shift
   centres them.
2. Yaw: add s X^-1 (0, 0, 0, tau_z) with the largest s in [0, 1] that keeps every rotor in range.

The remaining mismatch is reported as q_X = y_c - X u, like the saturated inverse. A rotor
that ends within 1e-12 N of a bound (the shifts are computed in floating point) is set exactly
to the bound, so the saturation flag is the same exact comparison as everywhere else.

A linear effectiveness of fixed rotors on the axes (f_z, tau_x, tau_y, tau_z) only (the
airframe's own for such an airframe; another is refused at start-up).
"""

from __future__ import annotations

import numpy as np

from quad_control.interfaces import Allocation, Effectiveness
from quad_control.mixer.base import check_demand, incompatible, register_method

#: [N] a rotor this close to a bound after desaturation is put on it
SNAP = 1e-12


def _shift_range(u: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray
                 ) -> tuple[float, float]:
    """Interval of k such that lo <= u + k d <= hi (may be empty: kmin > kmax)."""
    kmin, kmax = -np.inf, np.inf
    for ui, di, lo_i, hi_i in zip(u, d, lo, hi, strict=True):
        if abs(di) < 1e-12:
            if ui < lo_i - 1e-12 or ui > hi_i + 1e-12:
                return 1.0, -1.0
            continue
        a, b = (lo_i - ui) / di, (hi_i - ui) / di
        if a > b:
            a, b = b, a
        kmin, kmax = max(kmin, a), min(kmax, b)
    return kmin, kmax


@register_method("thrust_raising", description="roll/pitch over thrust over yaw, the thrust "
                 "moved both ways")
class ThrustRaisingDesaturation:
    """Roll/pitch over thrust over yaw; the thrust moves both ways (roll/pitch-airmode-like)."""

    name = "thrust_raising"

    def __init__(self, effectiveness: Effectiveness) -> None:
        eff = effectiveness
        if not eff.linear or tuple(eff.axes) != (2, 3, 4, 5):
            what = ("linear" if eff.linear else "not linear (tilt servos, or a table about "
                    "an operating point)")
            raise incompatible(self.name, eff, "it needs a linear effectiveness of fixed rotors "
                               "(u = X^+ y) controlling (f_z, tau_x, tau_y, tau_z); this one is "
                               f"{what} on the axes {list(eff.axes)} of airframe "
                               f"{eff.airframe.name}")
        self.effectiveness = eff
        self.matrix = eff.matrix
        self.allocation = eff.allocation
        self.upper = eff.upper
        self.lower = eff.lower
        self._t = self.allocation[:, 0]
        self._rp = self.allocation[:, 1:3]
        self._yaw = self.allocation[:, 3]

    def _fit_thrust(self, u: np.ndarray) -> np.ndarray | None:
        kmin, kmax = _shift_range(u, self._t, self.lower, self.upper)
        if kmin > kmax:
            return None
        k = min(max(0.0, kmin), kmax)  # smallest thrust change that fits
        return u + k * self._t

    def allocate(self, demand, actuator_state=None) -> Allocation:
        d = check_demand(demand)
        y = d[2:6]
        u0 = self.allocation @ y
        base = self._t * y[0]
        rp = self._rp @ y[1:3]
        u = self._fit_thrust(base + rp)
        if u is None:
            # bisection on the roll/pitch scale: the largest that still fits after a thrust shift
            lo, hi = 0.0, 1.0
            for _ in range(50):
                mid = 0.5 * (lo + hi)
                if self._fit_thrust(base + mid * rp) is None:
                    hi = mid
                else:
                    lo = mid
            u = self._fit_thrust(base + lo * rp)
            if u is None:  # even zero roll/pitch does not fit: clip the thrust itself
                u = np.clip(base, self.lower, self.upper)
        yaw = self._yaw * y[3]
        kmin, kmax = _shift_range(u, yaw, self.lower, self.upper)
        s = 0.0 if kmin > kmax else min(max(0.0, min(1.0, kmax)), 1.0) if kmin <= 0.0 else 0.0
        u = np.clip(u + s * yaw, self.lower, self.upper)
        u = np.where(u <= self.lower + SNAP, self.lower, np.where(u >= self.upper - SNAP,
                                                                   self.upper, u))
        clipped = np.abs(u - u0) > 1e-12
        q = self.effectiveness.excess(d, u0, u, bool(clipped.any()), None)
        return Allocation(controls=u, q_x=q, saturated=self.effectiveness.flags(u),
                          unsaturated=u0)
