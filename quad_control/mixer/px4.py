"""PX4's sequential desaturation, ``MC_AIRMODE`` 0 / 1 / 2, step by step
(``mixer.method: sequential_desaturation``, option ``sequential_desaturation.airmode``).

Written anew after PX4's ``ControlAllocationSequentialDesaturation`` (PX4-Autopilot,
``src/modules/control_allocator/ControlAllocation/ControlAllocationSequentialDesaturation.cpp``,
commit 1bdcb161cead7bb7e48ba8f27aec3c7c674500b4) and the normalisation of
``ControlAllocationPseudoInverse.cpp`` (commit 0950bb81abbf201870eb40abfe76ab579bd05e15).
The tests port PX4's ``ControlAllocationSequentialDesaturationTest.cpp`` and the airmode cases of
``src/lib/mixer/MultirotorMixer/mixer_multirotor.py`` (``test/test_mixer_px4.py``).

**The normalised core** (:func:`sequential_desaturation`) works, as PX4, on the control vector
``c = (roll, pitch, yaw, thrust_x, thrust_y, thrust_z)`` in PX4's body frame FRD (thrust_z < 0
lifts) and on the allocation ``M`` (n x 6, the pseudo-inverse of the effectiveness), with
actuator bounds ``[lo, hi]``. A *desaturation* along a column ``v`` of ``M`` adds ``k v`` to the
actuators with ``k = k_min + k_max`` over the actuators that are out of bounds (each asking for
``(bound - u_i) / v_i``; entries ``|v_i| < 0.2`` are skipped), then adds half of the same gain
computed again (which centres an overshoot that no shift removes):

* airmode 0 (disabled): mix roll, pitch and thrust; desaturate along thrust_z but only if that
  *reduces* the thrust (never raise it); desaturate along roll, then along pitch (this gives up
  roll/pitch torque); then the yaw step.
* airmode 1 (roll/pitch): mix roll, pitch and thrust; desaturate along thrust_z both ways
  (thrust is raised or lowered to keep the full roll/pitch torque); then the yaw step.
* airmode 2 (roll/pitch/yaw): mix everything; desaturate along thrust_z both ways, then along yaw.
* the yaw step (airmodes 0, 1): add the yaw column; desaturate along yaw against an upper bound
  raised by 15 % of the range (``hi + 0.15 (hi - lo)``: some yaw is kept at full thrust); then
  along thrust_z, reduce only, against the true bounds.

PX4's control allocator then clips every actuator to its bounds; so does this mixer.

**SI units.** PX4 allocates in normalised actuator units ([0, 1] per rotor) with the columns of
``M`` scaled (``CA`` normalisation of multicopters: roll and pitch columns to the norm
``sqrt(n/2)``, yaw to a largest entry of 1, thrust to a mean row norm of 1; entries below 1e-3
set to 0). :class:`PX4SequentialDesaturation` builds exactly that from the effectiveness
(``full``, 6 x n, the airframe's own with ``mixer.effectiveness: airframe``): the effectiveness
in FRD with the rotor thrusts divided by ``thrust_max`` gives ``M``; a demand in
SI (FLU) is mapped to PX4's normalised controls, allocated, and the rotor commands scaled back to
newtons. The normalisation and the bounds are the effectiveness's (``upper`` = T_max for the
airframe's own). Only the 0.2 and 1e-3 thresholds depend on the normalisation (the shifts
themselves are invariant to it), and with it they mean what they mean in PX4.

When no desaturation acted and nothing was clipped, the command is the exact inverse
``X^+ y`` (computed in SI), so q_X is exactly zero, as for every mixer of this package.

A linear effectiveness of fixed rotors only (one with tilt servos, or a fixed table about
hover such as ``paper001_29``, gives no constant effectiveness to invert and normalise: an
``InputError`` at start-up naming both).
"""

from __future__ import annotations

import numpy as np

from quad_control.interfaces import Allocation, Effectiveness
from quad_control.mixer.base import check_demand, incompatible, register_method
from quad_control.params import Param
from quad_sim.validation import InputError

#: PX4's control axes (``ControlAllocation::ControlAxis``)
ROLL, PITCH, YAW, THRUST_X, THRUST_Y, THRUST_Z = range(6)
#: yaw may use this fraction of the actuator range above the upper bound (PX4's ``0.15f``)
YAW_HEADROOM = 0.15
#: actuators whose entry in a desaturation vector is smaller are not used for it (PX4's ``0.2f``)
WEAK_EFFECTIVENESS = 0.2
#: entries of the normalised allocation below this are set to zero (PX4's ``1e-3f``)
SMALL_ENTRY = 1e-3
#: [normalised] an actuator this close to a bound after desaturation is put on it
SNAP = 1e-12
#: FLU wrench (f_x, f_y, f_z, tau_x, tau_y, tau_z) -> PX4 FRD controls, as (source, sign)
_FLU_TO_PX4 = ((3, 1.0), (4, -1.0), (5, -1.0), (0, 1.0), (1, -1.0), (2, -1.0))


def desaturation_gain(vector: np.ndarray, u: np.ndarray, lo: np.ndarray, hi: np.ndarray
                      ) -> float:
    """PX4's ``computeDesaturationGain``: ``k_min + k_max`` of the gains that bring each
    out-of-bounds actuator back to its bound along ``vector`` (both start at 0)."""
    k_min = 0.0
    k_max = 0.0
    for vi, ui, lo_i, hi_i in zip(vector, u, lo, hi, strict=True):
        if abs(vi) < WEAK_EFFECTIVENESS:
            continue
        if ui < lo_i:
            k = (lo_i - ui) / vi
            k_min, k_max = min(k_min, k), max(k_max, k)
        if ui > hi_i:
            k = (hi_i - ui) / vi
            k_min, k_max = min(k_min, k), max(k_max, k)
    return k_min + k_max


def desaturate(u: np.ndarray, vector: np.ndarray, lo: np.ndarray, hi: np.ndarray,
               increase_only: bool = False) -> tuple[np.ndarray, bool]:
    """PX4's ``desaturateActuators``: shift by the gain, then by half the gain computed again.
    ``increase_only``: do nothing if the first gain is negative (along thrust_z, FRD, a
    positive gain lowers the thrust). Returns the new actuators and whether anything moved."""
    gain = desaturation_gain(vector, u, lo, hi)
    if increase_only and gain < 0.0:
        return u, False
    u = u + gain * vector
    half = 0.5 * desaturation_gain(vector, u, lo, hi)
    u = u + half * vector
    return u, bool(gain != 0.0 or half != 0.0)


def _mix(mix: np.ndarray, control: np.ndarray, axes, trim: np.ndarray,
         control_trim: np.ndarray) -> np.ndarray:
    u = trim.astype(float).copy()
    for a in axes:  # PX4's order of the sum: roll, pitch, (yaw,) thrust x, y, z
        u = u + mix[:, a] * (control[a] - control_trim[a])
    return u


def _mix_yaw(u, mix, control, lo, hi, control_trim) -> tuple[np.ndarray, bool]:
    u = u + mix[:, YAW] * (control[YAW] - control_trim[YAW])
    u, a = desaturate(u, mix[:, YAW], lo, hi + (hi - lo) * YAW_HEADROOM)
    u, b = desaturate(u, mix[:, THRUST_Z], lo, hi, increase_only=True)
    return u, a or b


def sequential_desaturation(mix, control, lo, hi, airmode: int, trim=None, control_trim=None
                            ) -> tuple[np.ndarray, bool]:
    """PX4's allocation with sequential desaturation, before the final clip.

    ``mix`` (n, 6) in PX4's axis order, ``control`` (6,), bounds ``lo``/``hi`` (n,), ``airmode``
    0 / 1 / 2 (``MC_AIRMODE``), ``trim`` the actuator trim (n,) and ``control_trim`` (6,) (both
    zero by default, as for multicopters). Returns the actuator setpoint (n,) and whether any
    desaturation moved it.
    """
    mix = np.asarray(mix, float)
    c = np.asarray(control, float)
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    n = mix.shape[0]
    trim = np.zeros(n) if trim is None else np.asarray(trim, float)
    ct = np.zeros(6) if control_trim is None else np.asarray(control_trim, float)
    no_yaw = (ROLL, PITCH, THRUST_X, THRUST_Y, THRUST_Z)
    if airmode == 1:
        u = _mix(mix, c, no_yaw, trim, ct)
        u, a = desaturate(u, mix[:, THRUST_Z], lo, hi)
        u, b = _mix_yaw(u, mix, c, lo, hi, ct)
        return u, a or b
    if airmode == 2:
        u = _mix(mix, c, (ROLL, PITCH, YAW, THRUST_X, THRUST_Y, THRUST_Z), trim, ct)
        u, a = desaturate(u, mix[:, THRUST_Z], lo, hi)
        u, b = desaturate(u, mix[:, YAW], lo, hi)
        return u, a or b
    if airmode != 0:
        raise InputError(f"mixer.airmode: {airmode!r}, allowed: 0, 1, 2")
    u = _mix(mix, c, no_yaw, trim, ct)
    u, a = desaturate(u, mix[:, THRUST_Z], lo, hi, increase_only=True)
    u, b = desaturate(u, mix[:, ROLL], lo, hi)
    u, c2 = desaturate(u, mix[:, PITCH], lo, hi)
    u, d = _mix_yaw(u, mix, c, lo, hi, ct)
    return u, a or b or c2 or d


def normalized_allocation(effectiveness: np.ndarray, normalize: bool = True
                          ) -> tuple[np.ndarray, np.ndarray]:
    """PX4's ``updatePseudoInverse`` with ``updateControlAllocationMatrixScale`` (multicopter:
    roll/pitch/yaw normalised too): the allocation ``M`` (n, 6) = pinv(effectiveness (6, n),
    PX4 axis order) with its columns divided by the control scales, entries below 1e-3 set to 0.
    Returns ``(M, scale (6,))``. ``normalize=False``: every scale 1 (PX4's
    ``update_normalization_scale = false``, as in its unit tests), only the small entries go."""
    m = np.linalg.pinv(np.asarray(effectiveness, float))
    n = m.shape[0]
    scale = np.ones(6)
    if not normalize:
        m[np.abs(m) < SMALL_ENTRY] = 0.0
        return m, scale
    # roll and pitch on one scale, yaw on its own (PX4's _normalize_rpy, multicopters)
    rp = np.sqrt(max(m[:, ROLL] @ m[:, ROLL], m[:, PITCH] @ m[:, PITCH]) / (n / 2.0))
    scale[ROLL] = scale[PITCH] = rp
    scale[YAW] = float(np.max(m[:, YAW]))
    norms = np.linalg.norm(m[:, THRUST_X:THRUST_Z + 1], axis=1)
    nonzero = int(np.sum(norms > np.finfo(np.float32).eps))
    if nonzero > 0:
        scale[THRUST_X:THRUST_Z + 1] = float(np.sum(norms)) / nonzero
    eps = np.finfo(np.float32).eps
    if scale[ROLL] > eps:
        m[:, ROLL] /= scale[ROLL]
        m[:, PITCH] /= scale[PITCH]
    if scale[YAW] > eps:
        m[:, YAW] /= scale[YAW]
    if scale[THRUST_X] > eps:
        m[:, THRUST_X:THRUST_Z + 1] /= scale[THRUST_X:THRUST_Z + 1]
    m[np.abs(m) < SMALL_ENTRY] = 0.0
    return m, scale


def px4_controls(wrench_flu: np.ndarray) -> np.ndarray:
    """A 6-axis FLU wrench [N, N m] as PX4's controls (roll, pitch, yaw, f_x, f_y, f_z), FRD."""
    return np.array([s * wrench_flu[i] for i, s in _FLU_TO_PX4])


#: ``MC_AIRMODE`` values
AIRMODES = (0, 1, 2)


@register_method("sequential_desaturation", params=(
    Param("airmode", "int", 0, "-", "PX4's MC_AIRMODE: 0 off (PX4's default: thrust never "
          "raised, roll/pitch then yaw given up), 1 roll/pitch (thrust moved both ways), "
          "2 roll/pitch/yaw", lo=0, hi=2),
), description="sequential_desaturation: PX4's ControlAllocationSequentialDesaturation "
               "(quad_control/mixer/px4.py).")
class PX4SequentialDesaturation:
    """PX4's ``ControlAllocationSequentialDesaturation`` with ``MC_AIRMODE = airmode``, in SI.

    ``airmode`` 0 (PX4's default): thrust is never raised; roll/pitch, then yaw, are given up
    to fit; yaw may lower the thrust (15 % headroom at the top). 1: thrust is raised or lowered
    to keep the full roll/pitch torque; yaw as in 0. 2: thrust is raised or lowered to keep
    roll, pitch and yaw; yaw is then desaturated on its own (roll/pitch over yaw)."""

    name = "sequential_desaturation"

    def __init__(self, effectiveness: Effectiveness, airmode: int = 0) -> None:
        eff = effectiveness
        if airmode not in AIRMODES:
            raise InputError(f"mixer.sequential_desaturation.airmode: {airmode!r}, allowed: "
                             "0, 1, 2")
        if not eff.linear:
            raise incompatible(self.name, eff, "PX4's desaturation inverts and normalises a "
                               "constant effectiveness of fixed rotors (w = B u); this one is "
                               "not linear (tilt servos, or a table about an operating point)")
        self.effectiveness = eff
        self.airmode = int(airmode)
        #: [N] the rotors' upper bounds (the airframe's T_max): the normalisation of PX4
        self.tmax = np.asarray(eff.upper, float)
        B = eff.full  # (6, n) FLU, per newton
        # FRD rows in PX4's order, per normalised command (thrust / thrust_max)
        B_px4 = np.array([s * B[i] for i, s in _FLU_TO_PX4]) * self.tmax
        self.mix, self.scale = normalized_allocation(B_px4)
        #: the bounds in PX4's normalised units: [lower / T_max, 1] ([0, 1] for the airframe's)
        self.lo = np.asarray(eff.lower, float) / self.tmax
        self.hi = np.ones(self.tmax.size)

    def allocate(self, demand, actuator_state=None) -> Allocation:
        d = check_demand(demand)
        eff = self.effectiveness
        u0 = eff.allocation @ d[eff.axes]  # the exact inverse [N]
        c = px4_controls(d) * self.scale  # PX4's normalised controls
        un, moved = sequential_desaturation(self.mix, c, self.lo, self.hi, self.airmode)
        clipped = bool(np.any((un < self.lo) | (un > self.hi)))
        limited = moved or clipped
        if limited:
            un = np.minimum(np.maximum(un, self.lo), self.hi)  # clipActuatorSetpoint
            un = np.where(un <= self.lo + SNAP, self.lo,
                          np.where(un >= self.hi - SNAP, self.hi, un))
            u = un * self.tmax
        else:
            u = u0
        q = eff.excess(d, u0, u, limited, None)
        return Allocation(controls=u, q_x=q, saturated=eff.flags(u), unsaturated=u0)


__all__ = [
    "AIRMODES",
    "PX4SequentialDesaturation",
    "desaturate",
    "desaturation_gain",
    "normalized_allocation",
    "px4_controls",
    "sequential_desaturation",
]
