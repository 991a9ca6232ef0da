"""``rate_controller`` node: /imu/data + /control/vehicle_rates_setpoint -> /control/wrench_demand
(y_c = T_c^d, tau_c^d). The setpoint comes at the cascade's rate (``setpoint_rate_hz``): a new
one every rate_hz / setpoint_rate_hz ticks, held in between. ``setpoint_input: fused``
(default) reads the one fused message (TwistStamped: twist.angular = omega^d [rad/s],
twist.linear.z = T_c^d [N]; like PX4's vehicle_rates_setpoint), ``split`` the pair
/control/thrust_setpoint + /control/rate_setpoint instead (what older bags hold).
With an AW design it also reads /mixer/saturation and applies the v_x,att / v_y,tau slice of
the filter. With ``excitation.enabled`` it adds the identification multisine
(:mod:`quad_control.ident.multisine`) to omega^d and publishes the value it added on
/ident/excitation (TwistStamped, twist.angular [rad/s] body, stamped with the IMU stamp).

Core: :class:`quad_control.loop.stages.RateStage` around a registered rate controller, built
by :func:`quad_control.loop.node_rules.rate_stage` (as the in-process loop builds it); the
gates, the saturation feedback and the reset log are :class:`quad_control.nodes.controller.
ControllerNode`'s.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock

from quad_control.config import load_airframe
from quad_control.failsafe import IMU_LOST, Watchdog
from quad_control.loop import node_rules
from quad_control.loop.stages import CascadeCommand
from quad_control.nodes import convert, inputs
from quad_control.nodes.common import LATEST_QOS, main_for
from quad_control.nodes.controller import ControllerNode
from quad_control.topics import (
    CLOCK,
    IDENT_EXCITATION,
    IMU_DATA,
    RATE_SETPOINT,
    THRUST_SETPOINT,
    VEHICLE_RATES_SETPOINT,
    WRENCH_DEMAND,
)
from quad_sim.validation import InputError, check_divides

#: the attitude setpoint of a command built here (the rate loop does not use it)
_NO_ATTITUDE = np.array([0.0, 0.0, 0.0, 1.0])
_NO_ATTITUDE.setflags(write=False)


class RateControllerNode(ControllerNode):
    NODE_NAME = "rate_controller"  # parameters: quad_control.schema.RATE_CONTROLLER

    def __init__(self) -> None:
        super().__init__()
        self.validate(self.params)
        self.stage = node_rules.rate_stage(self.params)
        self.every = self._every(self.params)
        #: fused: one setpoint stream "sp" = (stamp, T_c^d, omega^d); split: "thrust" + "rate"
        self.fused = self.params.get("setpoint_input", "fused") == "fused"
        af = load_airframe(self.params["airframe"])
        self._force_max, self._torque_max = self.wrench_bounds()
        self._hover = af.mass * af.gravity
        #: IMU-lost failsafe (sync latest): watchdog of /imu/data on the simulated time of
        #: /clock (a paused or finished simulation stales nothing)
        self.imu_watch = Watchdog(float(self.params["failsafe.imu_timeout_s"])
                                  if self.latest else 0.0)
        self._clock_gate = inputs.StampGate(CLOCK)  # (lead: LEAD_S)
        self.failsafe = ""
        self._fs_count = 0
        self.pub = self.publisher_for(WRENCH_DEMAND)
        self._demand_msg = WrenchStamped()  # refilled per tick (publish serializes at once)
        self.exc_pub = (self.publisher_for(IDENT_EXCITATION)
                        if self.stage.excitation is not None else None)
        # (an IMU latency holds a sample over the first ticks: its stamp repeats)
        setpoints = ({"sp": VEHICLE_RATES_SETPOINT} if self.fused else
                     {"thrust": THRUST_SETPOINT, "rate": RATE_SETPOINT})
        self.setup_ticks({"imu": IMU_DATA, **setpoints},
                         saturation=self.stage.aw is not None,
                         every=dict.fromkeys(setpoints, self.every))
        if self.imu_watch.timeout > 0:
            self.create_subscription(Clock, CLOCK, self._on_clock, LATEST_QOS)

    @staticmethod
    def _every(params: dict) -> int:
        """Rate-loop ticks per cascade setpoint (rate_hz / setpoint_rate_hz, a whole number;
        each rate's range is the schema's)."""
        rate = float(params["rate_hz"])
        sp = float(params["setpoint_rate_hz"])
        return check_divides("setpoint_rate_hz (= cascade_controller.rate_hz)", sp, rate,
                             "rate_hz")

    def validate(self, params: dict):
        """One rule set with the experiment runner: :func:`quad_control.loop.node_rules.
        rate_controller`."""
        return node_rules.rate_controller(params)

    def apply(self, params: dict, validated) -> None:
        old = self.stage.controller
        take = getattr(validated, "take_state", None)
        if take is not None and type(old) is type(validated):  # new gains, same state
            take(old)
        self.stage.controller = validated

    # ------------------------------------------------------------------ inputs
    def check_input(self, stream: str, msg):
        """The checked sample of a tick input (:mod:`quad_control.nodes.inputs`): fields, frame,
        stamp order, and for the setpoints a stamp at most the clock's lead ahead of the newest
        IMU sample and at most 1 s behind it."""
        clock = self.gates["imu"].last
        if stream == "imu":
            return inputs.check_imu(msg)
        if stream == "sp":
            out = inputs.check_rates_setpoint(msg, self._force_max)
        elif stream == "thrust":
            out = inputs.check_thrust_setpoint(msg, self._force_max)
        else:
            out = inputs.check_rate_setpoint(msg)
        inputs.check_near(self.gates[stream].topic, out[0], clock, self.lead_s)
        return out

    def accepted(self, stream: str, sample) -> None:
        if stream == "imu":
            self.imu_watch.feed(sample.stamp)
            if self.failsafe:
                self.warn_throttled("imu back", f"/imu/data back at t = {sample.stamp:.3f} s: "
                                    "rate control resumes")
                self._set_failsafe("")

    # ------------------------------------------------------------------ failsafe
    def _set_failsafe(self, name: str) -> None:
        self.failsafe = name
        self.status.update(failsafe=name)

    def _on_clock(self, msg: Clock) -> None:
        """IMU lost (sync latest): while the simulated time advances and /imu/data is older
        than failsafe.imu_timeout_s, a demand of zero torque and the failsafe thrust per
        /clock sample, stamped with its time, until a valid /imu/data sample comes back."""
        now = self.checked(CLOCK, lambda: inputs.check_stamp(CLOCK, msg.clock),
                           self._clock_gate, stamp=lambda t: t)
        if now is None or not self.imu_watch.expired(now):
            return
        frac = float(self.params["failsafe.imu_lost_thrust_fraction"])
        if not self.failsafe:
            self.error_throttled("imu lost",
                f"/imu/data lost: newest valid sample {self.imu_watch.age(now):.3f} s old at "
                f"t = {now:.3f} s (limit failsafe.imu_timeout_s = {self.imu_watch.timeout:g} "
                f"s): failsafe {IMU_LOST}, zero torque, thrust {frac:g} x hover")
            self._set_failsafe(IMU_LOST)
        self.pub.publish(convert.wrench_msg(now, [0.0, 0.0, frac * self._hover, 0.0, 0.0, 0.0]))

    def _check_period(self, t: float) -> None:
        """Log once if the IMU period differs from the rate_hz the controller is discretised
        for (the controller would then run with a wrong t_s)."""
        last, self._last_imu_t = getattr(self, "_last_imu_t", None), t
        # (sync latest skips samples by design)
        if last is None or self.latest or getattr(self, "_period_warned", False):
            return
        ts = 1.0 / float(self.params["rate_hz"])
        if abs((t - last) - ts) > 1e-6:
            self._period_warned = True
            self.get_logger().error(
                f"/imu/data period {t - last:.6f} s differs from 1/rate_hz = {ts:.6f} s: set "
                "rate_controller.rate_hz to the IMU rate (sensor_emulator imu.rate_hz)")

    def _check_setpoint(self, t_imu: float, t_sp: float) -> None:
        """Log once if a fresh setpoint was not computed from this tick's IMU sample: the
        cascade runs at another rate than setpoint_rate_hz says (or a sample was lost)."""
        if self.latest or getattr(self, "_sp_warned", False):
            return
        if (self.sync.ticks - 1) % self.every == 0 and t_sp != t_imu:
            self._sp_warned = True
            self.get_logger().error(
                f"{'/control/vehicle_rates_setpoint' if self.fused else '/control/rate_setpoint'}"
                f" of t = {t_sp:.6f} s paired with the IMU sample of "
                f"t = {t_imu:.6f} s: set rate_controller.setpoint_rate_hz to "
                "cascade_controller.rate_hz")

    def on_tick_inputs(self, item: dict) -> None:
        imu = item["imu"]
        self._check_period(imu.stamp)
        if self.fused:
            t_sp, thrust, rate = item["sp"]
            cmd = CascadeCommand(t_sp, thrust, rate, _NO_ATTITUDE)
        else:
            cmd = inputs.command(item["thrust"], item["rate"])
        self._check_setpoint(imu.stamp, cmd.stamp)
        resets = self.stage.resets
        try:
            d = self.stage.on_tick(imu, cmd)
        except InputError as exc:
            self.error_throttled("tick refused", f"tick refused: {exc}")
            return
        self.log_reset(resets)
        if self.exc_pub is not None:  # before the demand: recorded when the tick is
            self.exc_pub.publish(convert.rate_msg(CascadeCommand(
                d.stamp, 0.0, self.stage.excitation_value, cmd.attitude_sp)))
        self.pub.publish(convert.wrench_msg(d.stamp, d.wrench, out=self._demand_msg))


main = main_for(RateControllerNode)

if __name__ == "__main__":
    main()
