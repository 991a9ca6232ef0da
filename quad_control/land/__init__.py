"""Arming, take-off, landing and PX4's land detector. Pure Python (no ROS).

:class:`LandDetector` has PX4's three stages (``MulticopterLandDetector``):

* ``ground_contact``: no vertical movement (|v_z| < ``z_vel_max``, PX4 LNDMC_Z_VEL_MAX =
  0.25 m/s), no horizontal movement (|v_xy| < ``xy_vel_max``, LNDMC_XY_VEL_MAX = 1.5 m/s) and
  either low thrust (T <= ``low_thrust_fraction`` x hover, 0.3 as PX4's) or a descent demanded
  that does not happen (PX4's ``hit_ground``), for a third of ``trigger_time_s``;
* ``maybe_landed``: ground contact, and minimal thrust (T <= ``minimal_thrust_fraction`` x
  hover, 0.1) and no rotation (every body rate below ``rot_max_deg_s``, LNDMC_ROT_MAX = 20
  deg/s), for another third;
* ``landed``: maybe landed for the last third (LNDMC_TRIG_TIME = 1 s for the three).

A stage is entered when its condition has held for its time and left at once when it fails
(PX4's hysteresis). Disarmed, the detector is ``landed``.

:class:`FlightManager` is the arming and flight-phase logic a PX4 user knows, run by a
controller stage (:class:`quad_control.loop.stages.CascadeStage`) once per controller sample:

==============  ============================================================================
phase           what the stage flies
==============  ============================================================================
``disarmed``    motors off (thrust 0, zero torque; the rate loop holds its integrators)
``idle``        armed on the ground, motors at idle (thrust 0) until a setpoint above the
                ground: then ``takeoff`` (integrators reset, as PX4 at take-off)
``takeoff``     the setpoint; ``flying`` once the detector leaves ground contact
``flying``      the setpoint; a land command or a setpoint at ground height: ``landing``
``landing``     descent at ``land_speed`` (PX4 MPC_LAND_SPEED = 0.7 m/s) holding x, y and the
                heading; at ground contact the thrust ramps to 0 over a third of the trigger
                time; at maybe landed thrust 0 and the integrators reset (PX4); landed:
                ``idle``, and disarmed ``disarm_after_s`` later (PX4 COM_DISARM_LAND = 2 s)
==============  ============================================================================

A failsafe descent (mo-cap lost) counts as a descent for the detector (``descending``), so it
ends landed and disarmed the same way. Stage and phase changes are :class:`LandEvent` entries
of :attr:`FlightManager.events` (the node logs them and reports ``land_detector``,
``flight_phase`` and ``armed`` on ``/quad/status``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_sim.validation import InputError, check_range

#: land-detector stages, in order
FLYING = "flying"
GROUND_CONTACT = "ground_contact"
MAYBE_LANDED = "maybe_landed"
LANDED = "landed"
STAGES = (FLYING, GROUND_CONTACT, MAYBE_LANDED, LANDED)
#: flight phases
DISARMED, IDLE, TAKEOFF, LANDING = "disarmed", "idle", "takeoff", "landing"
PHASES = (DISARMED, IDLE, TAKEOFF, FLYING, LANDING)
#: scripted actions (the ``arming.events`` codes: [t, code] per entry)
ACTIONS = {0: "disarm", 1: "arm", 2: "land"}
#: a setpoint this close above the resting height [m] (or below it) is "at ground height"
GROUND_SETPOINT_MARGIN_M = 0.05


@dataclass(frozen=True)
class LandParams:
    """Land detector and landing parameters (``cascade_controller`` ``land.*``), SI.

    trigger_time_s [s], z_vel_max [m/s], xy_vel_max [m/s], rot_max_deg_s [deg/s],
    low_thrust_fraction and minimal_thrust_fraction [-] of hover thrust, land_speed [m/s]
    (down), disarm_after_s [s] (< 0: never disarm automatically)."""

    trigger_time_s: float = 1.0
    z_vel_max: float = 0.25
    xy_vel_max: float = 1.5
    rot_max_deg_s: float = 20.0
    low_thrust_fraction: float = 0.3
    minimal_thrust_fraction: float = 0.1
    land_speed: float = 0.7
    disarm_after_s: float = 2.0

    @classmethod
    def from_params(cls, p: dict) -> LandParams:
        d = cls()
        return cls(**{k: float(p.get(f"land.{k}", getattr(d, k))) for k in (
            "trigger_time_s", "z_vel_max", "xy_vel_max", "rot_max_deg_s",
            "low_thrust_fraction", "minimal_thrust_fraction", "land_speed", "disarm_after_s")})


@dataclass(frozen=True)
class LandEvent:
    """A change at time ``t`` [s]: ``what`` (``land_detector``, ``flight_phase``, ``armed``,
    ``refused``), the new value and why."""

    t: float
    what: str
    value: str
    why: str = ""

    def text(self) -> str:
        return f"{self.what} -> {self.value} at t = {self.t:.3f} s" + (
            f" ({self.why})" if self.why else "")


class LandDetector:
    """PX4's three-stage land detector (module docstring), on the controller's samples."""

    def __init__(self, params: LandParams, hover_thrust: float) -> None:
        self.p = params
        self.hover = float(hover_thrust)
        self.stage = LANDED
        self._since: list[float | None] = [-math.inf] * 3  # when each condition began to hold

    def reset(self, stage: str) -> None:
        """Put the detector in ``stage`` (its conditions taken as holding for long: the next
        sample keeps it while they hold)."""
        self.stage = stage
        k = STAGES.index(stage)
        self._since = [-math.inf] * k + [None] * (3 - k)

    def update(self, t: float, velocity, gyro, thrust: float, descending: bool) -> str:
        """One sample at ``t`` [s]: velocity [m/s] world, body rates [rad/s], the collective
        thrust commanded [N], whether a descent is demanded. Returns the stage."""
        p = self.p
        v = np.asarray(velocity, float)
        still_z = abs(float(v[2])) < p.z_vel_max
        still_xy = math.hypot(float(v[0]), float(v[1])) < p.xy_vel_max
        low = thrust <= p.low_thrust_fraction * self.hover
        gc = still_z and still_xy and (low or descending)
        rot = float(np.max(np.abs(gyro))) < math.radians(p.rot_max_deg_s)
        ml = gc and thrust <= p.minimal_thrust_fraction * self.hover and rot
        dwell = p.trigger_time_s / 3.0
        conds = (gc, ml, ml)
        stage_ok = 0
        for i, c in enumerate(conds):
            if not c:
                self._since[i:] = [None] * (3 - i)
                break
            if self._since[i] is None:
                self._since[i] = t
            if t - self._since[i] + 1e-9 < dwell:
                self._since[i + 1:] = [None] * (2 - i)
                break
            stage_ok = i + 1
        self.stage = STAGES[stage_ok]
        return self.stage


@dataclass
class Decision:
    """What the controller stage flies this sample: ``motors_off`` (thrust 0, no loop
    update), else the ``setpoint`` (position [m], yaw [rad]) with the collective thrust capped
    at ``thrust_cap`` [N] (None: no cap); ``reset``: reset the integrators first."""

    motors_off: bool
    setpoint: tuple | None = None
    thrust_cap: float | None = None
    reset: bool = False


class FlightManager:
    """Arming and flight phases over a :class:`LandDetector` (module docstring).

    Parameters
    ----------
    params : LandParams
    hover_thrust : float
        m g [N].
    rest_height : float
        CG height [m] of the vehicle resting on the ground (ground height + landing gear).
    kp_z : float
        The position loop's z gain [1/s] (a landing setpoint leads the vehicle by
        land_speed / kp_z, so the loop asks for the landing speed).
    start_landed : bool
        Start disarmed on the ground (else armed and flying, as without a ground).
    events : list of (t [s], code)
        Scripted actions (:data:`ACTIONS`).
    """

    def __init__(self, params: LandParams, hover_thrust: float, rest_height: float,
                 kp_z: float, start_landed: bool = True, events=()) -> None:
        self.p = params
        self.detector = LandDetector(params, hover_thrust)
        self.rest_height = float(rest_height)
        self.kp_z = max(float(kp_z), 1e-6)
        self.armed = not start_landed
        self.phase = DISARMED if start_landed else FLYING
        if not start_landed:
            self.detector.reset(FLYING)
        self.events: list[LandEvent] = []
        self.schedule = sorted((float(t), int(c)) for t, c in events)
        self._next = 0
        self._land_requested = False
        self._hold: tuple | None = None  # (x, y, yaw) held while landing
        self._gc_time: float | None = None
        self._landed_time: float | None = None
        self._thrust = 0.0 if start_landed else hover_thrust
        self.t = 0.0

    # ------------------------------------------------------------------ requests
    def arm(self, t: float) -> tuple[bool, str]:
        """Arm (only on the ground, disarmed). Returns (done, message)."""
        if self.armed:
            return True, "already armed"
        if self.detector.stage != LANDED:
            return self._refuse(t, "arm", f"land detector {self.detector.stage}, not landed")
        self.armed = True
        self._landed_time = None
        self._emit(t, "armed", "true", "arm request")
        self._set_phase(t, IDLE, "armed on the ground")
        return True, "armed"

    def disarm(self, t: float) -> tuple[bool, str]:
        """Disarm (only when landed or maybe landed: not in flight)."""
        if not self.armed:
            return True, "already disarmed"
        if self.detector.stage not in (LANDED, MAYBE_LANDED) and self.phase != IDLE:
            return self._refuse(t, "disarm", f"land detector {self.detector.stage}: in flight")
        self._disarm(t, "disarm request")
        return True, "disarmed"

    def land(self, t: float) -> tuple[bool, str]:
        """Land where the vehicle is (in flight)."""
        if self.phase in (TAKEOFF, FLYING):
            self._land_requested = True
            return True, "landing"
        return self._refuse(t, "land", f"flight phase {self.phase}")

    def _refuse(self, t: float, what: str, why: str) -> tuple[bool, str]:
        self._emit(t, "refused", what, why)
        return False, f"{what} refused: {why}"

    def _emit(self, t: float, what: str, value: str, why: str = "") -> None:
        self.events.append(LandEvent(t, what, value, why))

    def _set_phase(self, t: float, phase: str, why: str) -> None:
        if phase != self.phase:
            self.phase = phase
            self._emit(t, "flight_phase", phase, why)

    def _disarm(self, t: float, why: str) -> None:
        self.armed = False
        self._land_requested = False
        self._emit(t, "armed", "false", why)
        self._set_phase(t, DISARMED, why)

    # ------------------------------------------------------------------ per sample
    def update(self, t: float, position, velocity, yaw: float, gyro,
               setpoint: tuple | None, descending: bool = False) -> Decision:
        """One controller sample at ``t`` [s] with the estimate (position [m], velocity
        [m/s], yaw [rad]), the body rates [rad/s] and the setpoint in force ((position, yaw)
        or None). ``descending``: a failsafe descent is flown (not a decision of this
        manager)."""
        self.t = t
        while self._next < len(self.schedule) and self.schedule[self._next][0] <= t + 1e-9:
            code = self.schedule[self._next][1]
            self._next += 1
            {0: self.disarm, 1: self.arm, 2: self.land}[code](t)
        sp_ground = setpoint is not None and \
            float(setpoint[0][2]) <= self.rest_height + GROUND_SETPOINT_MARGIN_M
        old = self.detector.stage
        desc = descending or self.phase == LANDING
        stage = self.detector.update(t, velocity, gyro, self._thrust, desc)
        if not self.armed:
            self.detector.reset(LANDED)
            stage = LANDED
        if stage != old:
            self._emit(t, "land_detector", stage)
        d = self._decide(t, position, yaw, setpoint, sp_ground, stage, descending)
        return d

    def _decide(self, t, position, yaw, setpoint, sp_ground, stage, descending) -> Decision:
        p = self.p
        if self.phase == DISARMED:
            self._thrust = 0.0
            return Decision(True)
        if self.phase == IDLE:
            if (self._landed_time is not None and p.disarm_after_s >= 0
                    and t - self._landed_time + 1e-9 >= p.disarm_after_s):
                self._disarm(t, f"landed for {p.disarm_after_s:g} s (land.disarm_after_s)")
                self._thrust = 0.0
                return Decision(True)
            if setpoint is not None and not sp_ground and not descending \
                    and self._landed_time is None:
                self._set_phase(t, TAKEOFF, "setpoint above the ground")
                return Decision(False, setpoint, None, reset=True)
            self._thrust = 0.0
            return Decision(True)
        if self.phase == TAKEOFF and stage == FLYING:
            self._set_phase(t, FLYING, "left the ground")
        if self.phase in (TAKEOFF, FLYING) and (self._land_requested or
                                                (sp_ground and self.phase == FLYING)):
            self._land_requested = False
            self._hold = (float(position[0]), float(position[1]), float(yaw))
            self._gc_time = None
            self._set_phase(t, LANDING, "land command" if not sp_ground else
                            "setpoint at ground height")
        if self.phase == LANDING or descending:
            if stage == LANDED:
                self._landed_time = t
                self._set_phase(t, IDLE, "landed")
                self._thrust = 0.0
                return Decision(True)
            if stage == MAYBE_LANDED:
                self._thrust = 0.0
                return Decision(True, reset=True)
            cap = None
            if stage == GROUND_CONTACT:
                if self._gc_time is None:
                    self._gc_time = t
                ramp = p.trigger_time_s / 3.0
                cap = self.detector.hover * max(0.0, 1.0 - (t - self._gc_time) / ramp)
            else:
                self._gc_time = None
            if descending:
                return Decision(False, None, cap)
            x, y, hyaw = self._hold
            z = float(position[2]) - p.land_speed / self.kp_z
            return Decision(False, (np.array([x, y, z]), hyaw), cap)
        return Decision(False, setpoint, None)

    def commanded(self, thrust: float) -> None:
        """The collective thrust [N] the stage commanded this sample (the detector's input
        at the next one)."""
        self._thrust = float(thrust)


def parse_events(flat) -> list[tuple[float, int]]:
    """``arming.events`` [t [s], code] per entry -> [(t, code)]; codes :data:`ACTIONS`."""
    vals = [float(x) for x in flat]
    if len(vals) % 2:
        raise InputError(f"arming.events: {len(vals)} numbers, need pairs [t [s], code]")
    out = []
    for i in range(0, len(vals), 2):
        t = check_range(f"arming.events[{i // 2}].t", vals[i], 0.0, 1e6)
        c = vals[i + 1]
        if c not in ACTIONS:
            raise InputError(f"arming.events[{i // 2}].code = {c:g}: allowed "
                             f"{', '.join(f'{k} ({v})' for k, v in ACTIONS.items())}")
        out.append((t, int(c)))
    return out


__all__ = ["ACTIONS", "DISARMED", "FLYING", "GROUND_CONTACT", "IDLE", "LANDED", "LANDING",
           "MAYBE_LANDED", "PHASES", "STAGES", "TAKEOFF", "Decision", "FlightManager",
           "LandDetector", "LandEvent", "LandParams", "parse_events"]
