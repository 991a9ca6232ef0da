"""The fixed, normalised mixing table (29) of the tiltquad, paper 001, about hover
(``mixer.effectiveness: paper001_29``; the paper's vehicle flies it with the ``inverse`` method,
plain clipping).

The paper flies its vehicle through PX4 with a *normalised*, constant rotor mixing matrix T_u
from (delta T, tau_x, tau_y, tau_z) to (delta w_1..4, delta alpha_2, delta alpha_4); its printed
magnitudes (the extracted text lost the signs) are

    w_1: (1.2, 0, 0.3, 0)   w_2: (0.8, 1, 0, 0)   w_3: (1.2, 0, 0.3, 0)   w_4: (0.8, 1, 0, 0)
    alpha_2: (0, 0, 0, 1)   alpha_4: (0, 0, 0, 1)

The signs here follow the geometry of ``config/airframes/tiltquad.yaml`` (body FLU,
docs/tiltquad.md): roll from the small rotors (2 left +, 4 right -), pitch from the large ones
(front rotor 1 pitches nose down: -, back rotor 3 +), yaw from differential tilt only (a
forward tilt of the left rotor 2 yaws right: alpha_2 -, alpha_4 +), collective on all four
rotors (large 1.2, small 0.8). See :data:`TU_NORMALISED`.

Normalisation (PX4's): a rotor output is its thrust as a fraction of T_max, a servo output its
angle as a fraction of the largest angle (25 deg), so ``D_out = diag(T_max, alpha_max)``; the
input axes are scaled (``D_in``) so that the *diagonal* of the wrench the nominal vehicle
produces about hover, ``X_h D_out T_u D_in``, is exactly 1 (X_h = ``effectiveness_at()`` of the
nominal airframe at hover on f_z, tau_x, tau_y, tau_z). The unconstrained allocation in SI is

    u0 = u_h + T (y_c - y_h),    T = D_out T_u D_in  (6 x 4, constant),

u_h the nominal hover controls, y_h = (m g, 0, 0, 0). Its off-diagonal terms are what (29)
leaves coupled (the paper: "small couplings between the yaw and other axes"): the drag torques
of the small rotors put roll into yaw and yaw (tilt) into roll (sigma_s / l_s = 0.074), the
large rotors' drag puts pitch into yaw. The mixer is linear about hover and ignores the
actuator state (PX4 does the same), so nothing alternates from tick to tick.

Saturation (the ``inverse`` method): every control is clipped to its bounds (rotor thrusts to
[0, T_max], tilts to their limits; no desaturation by thrust shifting). The excess q_X is the
wrench the clipping removed, in the same model: ``q_X[axes] = X_h (u0 - u)`` on f_z, tau_x,
tau_y, tau_z (exactly zero when nothing is clipped, as for every mixer, although T is not the
exact inverse of X_h) and, on f_x, f_y (not allocated), the demand minus the linear prediction
about hover ``w(u_h) + J_h (u - u_h)`` (the common tilt pushes forward).

It is a table about hover with tilt servos, not a linear effectiveness of fixed rotors
(``linear`` is False): the methods that need one (``thrust_raising``,
``sequential_desaturation``) refuse it.
"""

from __future__ import annotations

import numpy as np

from quad_control.mixer.base import register_effectiveness
from quad_sim.airframe import Airframe
from quad_sim.validation import InputError

#: (29) with the signs of this geometry: rows (w_1, w_2, w_3, w_4, alpha_2, alpha_4), columns
#: (delta T, tau_x, tau_y, tau_z), body FLU.
TU_NORMALISED = np.array([
    [1.2, 0.0, -0.3, 0.0],
    [0.8, 1.0, 0.0, 0.0],
    [1.2, 0.0, 0.3, 0.0],
    [0.8, -1.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, -1.0],
    [0.0, 0.0, 0.0, 1.0],
])


@register_effectiveness("paper001_29", description="paper 001's fixed table (29) about hover")
class Paper001Table29:
    """Constant normalised mixing (29) of the tiltquad about hover (module docstring)."""

    name = "paper001_29"
    linear = False

    def __init__(self, airframe: Airframe) -> None:
        af = airframe
        if af.n_rotors != 4 or af.servos != (1, 3) or tuple(af.controlled_axes) != (2, 3, 4, 5):
            raise InputError(
                f"mixer.effectiveness: paper001_29 needs 4 rotors with tilt servos on rotors 2 "
                f"and 4 controlling fz, tx, ty, tz; airframe {af.name} has {af.n_rotors} "
                f"rotors, servos on {[i + 1 for i in af.servos]}")
        self.airframe = af
        self.axes = [2, 3, 4, 5]
        self.free = [0, 1]
        self.lower = af.control_lower
        self.upper = af.control_upper
        #: u_h (6,) the nominal hover controls [N, rad]; y_h: its wrench w(u_h) [N, N m]
        self.u_hover = af.hover_controls
        self.w_hover = af.wrench(self.u_hover)
        #: J_h (6, 6) the Jacobian at hover; X_h = J_h[axes] (4, 6)
        self.full = af.effectiveness_at(self.u_hover)
        self.matrix = self.full[self.axes]
        amax = np.maximum(np.abs(self.lower[4:]), np.abs(self.upper[4:]))
        self.d_out = np.r_[af.thrust_max, amax]
        M = self.matrix @ (self.d_out[:, None] * TU_NORMALISED)
        self.d_in = 1.0 / np.diag(M)
        #: T (6 x 4) in SI: [N per N, N per N m ..., rad per N m]
        self.allocation = self.d_out[:, None] * TU_NORMALISED * self.d_in[None, :]

    def solve(self, demand: np.ndarray, actuator_state=None) -> np.ndarray:
        """u0 = u_h + T (y_c - y_h) [N, rad]; the actuator state is ignored (as in PX4)."""
        return self.u_hover + self.allocation @ (demand[self.axes] - self.w_hover[self.axes])

    def excess(self, demand: np.ndarray, unsaturated: np.ndarray, u: np.ndarray,
               limited: bool, actuator_state=None) -> np.ndarray:
        """q_X (6,) [N, N m]: X_h (u0 - u) on the controlled axes (zero unless ``limited``);
        on f_x, f_y the demand minus w(u_h) + J_h (u - u_h)."""
        q = np.zeros(6)
        if limited:
            q[self.axes] = self.matrix @ (unsaturated - u)
        w = self.w_hover + self.full @ (u - self.u_hover)
        q[self.free] = demand[self.free] - w[self.free]
        return q

    def flags(self, u: np.ndarray) -> np.ndarray:
        """Per control: at (or beyond) a bound."""
        return (u <= self.lower) | (u >= self.upper)
