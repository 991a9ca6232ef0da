"""Position loop plus attitude P: everything the ``cascade_controller`` node computes.

Inputs per sample (ts): position [m], velocity [m/s], attitude quaternion (x, y, z, w), the
setpoint (position [m], yaw [rad], optionally its yaw rate [rad/s]). Outputs: collective thrust
T_c^d [N], body-rate setpoint omega^d [rad/s], the attitude reference R_p (quaternion) and
f_c^d [N].

Yaw-rate feed-forward (``yaw_rate_ff``, off by default) follows PX4: the trajectory setpoint
carries a yaw rate (``trajectory_setpoint.yawspeed``), ``PositionControl::update`` makes a NaN
0 and passes it as ``vehicle_attitude_setpoint.yaw_sp_move_rate`` to ``AttitudeControl``, which
adds it about world z. PX4 never differentiates the yaw setpoint for it in this path: a
position/yaw setpoint without a yaw rate (offboard, as the setpoint schedules here) gets 0, also
at a step of the yaw setpoint (a step's derivative is not fed forward; the attitude P and the
rate limits take it). So ``update`` takes the setpoint's rate (``yaw_rate_sp``, NaN = none
given = 0); the schedules, piecewise constant, give none.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quad_control.cascade.attitude import ATTITUDE_LAWS, make_attitude_controller
from quad_control.cascade.position import PositionControl, PositionGains
from quad_sim.airframe import Airframe
from quad_sim.validation import InputError, check_range, check_vector


@dataclass
class CascadeOutput:
    thrust: float  # T_c^d [N]
    rate_sp: np.ndarray  # omega^d [rad/s] body
    attitude_sp: np.ndarray  # R_p quaternion (x, y, z, w)
    force: np.ndarray  # f_c^d [N] world


@dataclass(frozen=True)
class CascadeParams:
    """Validated cascade parameters (see ``config/cascade_controller.yaml`` for units)."""

    rate_hz: float
    gains: PositionGains
    kp_att: np.ndarray
    #: registered attitude law (``attitude_law``) and its options, in the units of the law's
    #: parameter table (``<law>.<option>``: rate limits [deg/s], the PX4 law's yaw weight)
    attitude_law: str = "paper000"
    attitude_options: dict = field(default_factory=dict)
    #: pass the setpoint's yaw rate to the attitude law as its feed-forward (``yaw_rate_ff``)
    yaw_rate_ff: bool = False

    @property
    def ts(self) -> float:
        return 1.0 / self.rate_hz

    @classmethod
    def from_params(cls, p: dict) -> CascadeParams:
        f = "cascade_controller"
        rate = check_range(f"{f}.rate_hz", p["rate_hz"], 1.0, 10000.0)
        v = {k: check_vector(f"{f}.{k}", p[k], 3, 0.0, 1e4)
             for k in ("kp_pos", "kp_vel", "ki_vel", "kd_vel", "n_vel", "kp_att")}
        gains = PositionGains(v["kp_pos"], v["kp_vel"], v["ki_vel"], v["kd_vel"], v["n_vel"])
        law, options = _attitude_law(p)
        return cls(rate_hz=rate, gains=gains, kp_att=v["kp_att"], attitude_law=law,
                   attitude_options=options, yaw_rate_ff=bool(p.get("yaw_rate_ff", False)))


def _attitude_law(p: dict) -> tuple[str, dict]:
    """``attitude_law`` and its options from the flat parameters (the law's own table,
    :data:`~quad_control.cascade.attitude.ATTITUDE_LAWS`; absent keys take its defaults)."""
    law = str(p.get("attitude_law", "paper000"))
    ATTITUDE_LAWS.entry(law)  # unknown: InputError naming the parameter and the laws
    return law, ATTITUDE_LAWS.options(law, p, "cascade_controller")


class Cascade:
    """Paper 000 (5)-(6) and an attitude law: the P of (7) by default, ``params.attitude_law``.

    ``attitude_law`` overrides the law of ``params`` (then built with ``kp_att`` only, unless it
    is the same law, which gets ``params.attitude_options`` too).
    """

    def __init__(self, params: CascadeParams, airframe: Airframe,
                 attitude_law: str | None = None) -> None:
        self.params = params
        self.ts = params.ts
        self.position = PositionControl(params.gains, airframe.mass, airframe.gravity, params.ts)
        self._law = params.attitude_law if attitude_law is None else attitude_law
        self._law_options = self._law == params.attitude_law
        options = (params.attitude_options if self._law_options
                   else ATTITUDE_LAWS.options(self._law, {}, "cascade_controller"))
        self.attitude = make_attitude_controller(self._law, params.kp_att, **options)

    @property
    def state(self) -> np.ndarray:
        """x_c,pos (6,): velocity-PID integrators then D-filter states, world x, y, z."""
        return self.position.state

    def reset(self) -> None:
        self.position.reset()

    def set_gains(self, params: CascadeParams) -> None:
        """New gains at run time; every state is kept (velocity-PID integrators and filters,
        the previous b_p2 of the attitude reference)."""
        if params.rate_hz != self.params.rate_hz:
            raise InputError(f"cascade_controller.rate_hz: {params.rate_hz} differs from the "
                             f"running {self.params.rate_hz} (read-only)")
        if self._law_options:
            if params.attitude_law != self.params.attitude_law:
                raise InputError(f"cascade_controller.attitude_law: {params.attitude_law!r} "
                                 f"differs from the running {self.params.attitude_law!r} "
                                 "(read-only)")
            if params.attitude_options is not self.params.attitude_options:
                # the laws are stateless: a new one with the new limits / yaw weight
                self.attitude = make_attitude_controller(self._law, params.kp_att,
                                                         **params.attitude_options)
        self.position.set_gains(params.gains)
        self.attitude.kp = params.kp_att
        self.params = params

    def inject(self, v_x: np.ndarray) -> None:
        """Anti-windup state correction v_x,pos (6,)."""
        self.position.inject(v_x)

    def descend(self, velocity, attitude, descend_speed: float, yaw_sp: float) -> CascadeOutput:
        """The mo-cap-lost failsafe (:meth:`PositionControl.descend`) through the attitude P."""
        out = self.position.descend(velocity, descend_speed, yaw_sp)
        rate_sp = self.attitude.update(attitude, out.attitude)
        return CascadeOutput(thrust=out.thrust, rate_sp=rate_sp, attitude_sp=out.attitude,
                             force=out.force)

    def update(self, position, velocity, attitude, position_sp, yaw_sp: float,
               yaw_rate_sp: float = math.nan) -> CascadeOutput:
        """One cascade sample: position [m], velocity [m/s] (world), attitude (x, y, z, w), the
        setpoint position [m] and yaw [rad] and the setpoint's yaw rate [rad/s] about world z
        (NaN: none given, 0 as in PX4; fed forward only with ``params.yaw_rate_ff``)."""
        out = self.position.update(position, velocity, position_sp, yaw_sp)
        if self.params.yaw_rate_ff:
            ff = float(yaw_rate_sp)
            rate_sp = self.attitude.update(attitude, out.attitude,
                                           yaw_rate_ff=ff if math.isfinite(ff) else 0.0)
        else:
            rate_sp = self.attitude.update(attitude, out.attitude)
        return CascadeOutput(thrust=out.thrust, rate_sp=rate_sp, attitude_sp=out.attitude,
                             force=out.force)
