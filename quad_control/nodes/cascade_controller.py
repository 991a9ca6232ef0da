"""``cascade_controller`` node: estimator + position/attitude cascade of paper 000 (5)-(7).

Inputs per control tick: /imu/data and /mocap/pose (paired in order); /setpoint/pose
(schedule: each setpoint takes effect from its stamp); with an AW design, /mixer/saturation.
Outputs per cascade tick (every imu_rate_hz / rate_hz control ticks; the estimator itself runs
on every IMU sample): first the rate loop's input /control/vehicle_rates_setpoint (one
TwistStamped: twist.angular = omega^d [rad/s], twist.linear.z = T_c^d [N]; like PX4's
vehicle_rates_setpoint), then the records /control/thrust_setpoint, /control/rate_setpoint
(the same values, for bags and the analysis), /control/position_setpoint,
/control/attitude_setpoint (R_p) and /estimate/odom (the estimate the cascade used).

With a ground (``ground.enabled``, the scenario's ``ground`` key) the node owns the arming
state and the land detector (:mod:`quad_control.land`): services ``~/arm``
(``std_srvs/srv/SetBool``: true arms, false disarms) and ``~/land`` (``std_srvs/srv/Trigger``),
applied at the next cascade sample; every stage, phase and arming change and every refused
request is logged and reported on ``/quad/status`` (``land_detector``, ``flight_phase``,
``armed``).

Core: :class:`quad_control.loop.stages.CascadeStage`, built by
:func:`quad_control.loop.node_rules.cascade_stage` (as the in-process loop builds it); the gates,
the saturation feedback and the reset log are :class:`quad_control.nodes.controller.
ControllerNode`'s.
"""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry

from quad_control.failsafe import MOCAP_LOST, MocapFailsafe
from quad_control.loop import node_rules
from quad_control.loop.stages import ImuSample, MocapSample
from quad_control.nodes import convert, inputs
from quad_control.nodes.common import main_for, schedule_subscription
from quad_control.nodes.controller import ControllerNode
from quad_control.topics import (
    ATTITUDE_SETPOINT,
    ESTIMATE_ODOM,
    IMU_DATA,
    MOCAP_POSE,
    POSITION_SETPOINT,
    RATE_SETPOINT,
    SETPOINT_POSE,
    SIM_ODOM,
    THRUST_SETPOINT,
)
from quad_sim.dynamics import State
from quad_sim.rotation import quat_from_yaw
from quad_sim.validation import InputError


class CascadeControllerNode(ControllerNode):
    NODE_NAME = "cascade_controller"  # parameters: quad_control.schema.CASCADE_CONTROLLER

    def __init__(self) -> None:
        super().__init__()
        self.validate(self.params)
        self.stage = node_rules.cascade_stage(self.params)
        self.ground_truth = bool(self.params["use_ground_truth"])
        #: the critical path's one message (created first: the rate loop's input)
        self.pub_fused = self.publisher_for(convert.RATES_SETPOINT)
        self._fused_msg = TwistStamped()  # refilled on every cascade tick (publish copies it)
        self.pub_thrust = self.publisher_for(THRUST_SETPOINT)
        self.pub_rate = self.publisher_for(RATE_SETPOINT)
        self.pub_att = self.publisher_for(ATTITUDE_SETPOINT)
        self.pub_est = self.publisher_for(ESTIMATE_ODOM)
        self.pub_sp = self.publisher_for(POSITION_SETPOINT)
        # (held samples repeat their stamp: StampGate accepts an equal one)
        self.setup_ticks({"imu": IMU_DATA, "mocap": MOCAP_POSE},
                         saturation=self.stage.aw is not None)
        schedule_subscription(self, PoseStamped, SETPOINT_POSE, self._on_setpoint)
        self._truth: State | None = None
        self.setup_flight(self.stage.flight)
        if self.ground_truth:  # (an idle reader of /sim/odom would cost the simulator a send)
            self.create_subscription(Odometry, SIM_ODOM, self._on_truth, self.tick_qos())

    # ------------------------------------------------------------------ parameters
    def validate(self, params: dict):
        """Rules across fields (the schema has checked each one): rate_hz divides the IMU
        rate; the airframe, the cascade, the schedule, an AW design and the estimator build
        (one rule set with the experiment runner: :mod:`quad_control.loop.node_rules`)."""
        return node_rules.cascade_controller(params)

    def apply(self, params: dict, validated) -> None:
        cparams, _ = validated
        self.stage.cascade.set_gains(cparams)  # every state kept (integrators, filters, R_p)
        self.stage.failsafe = MocapFailsafe.from_params(params)
        self.ground_truth = bool(params["use_ground_truth"])

    # ------------------------------------------------------------------ callbacks
    def _on_setpoint(self, msg: PoseStamped) -> None:
        """A schedule entry (:meth:`QuadNode.take_setpoint`: checked, refused or stored)."""
        self.take_setpoint(self.stage.setpoints, msg)

    def _on_truth(self, msg: Odometry) -> None:
        if self.ground_truth and self.checked(
                SIM_ODOM, lambda: inputs.check_odometry(msg), stamp=lambda t: t) is not None:
            self._truth = convert.state_from_odometry(msg)

    def check_input(self, stream: str, msg):
        """The checked sample (:func:`quad_control.nodes.inputs.check_estimator_input`)."""
        return inputs.check_estimator_input(stream, msg, self.gates["imu"].last, self.lead_s)

    def _report_failsafe(self, was: bool) -> None:
        st = self.stage
        if st.failsafe_active == was:
            return
        fs = st.failsafe
        if st.failsafe_active:
            self.warn_throttled("mocap lost",
                f"/mocap/pose lost: newest sample {st.mocap_age:.3f} s old at t = "
                f"{st.estimate.stamp:.3f} s (limit "
                f"failsafe.mocap_timeout_s = {fs.mocap_timeout_s:g} s): failsafe {MOCAP_LOST}, "
                f"level attitude, descending at {fs.descend_speed:g} m/s on the IMU")
            self.status.update(failsafe=MOCAP_LOST)  # (after the log line: tests read both)
        else:
            self.warn_throttled("mocap back", "/mocap/pose back: position control resumes")
            self.status.update(failsafe="")

    def on_tick_inputs(self, item: dict) -> None:
        imu, mocap = item["imu"], item["mocap"]
        if self.ground_truth and self._truth is not None:
            s = self._truth
            imu = ImuSample(imu.stamp, s.angular_velocity, imu.accel)
            mocap = MocapSample(imu.stamp, s.position, s.quaternion)
        resets, was = self.stage.resets, self.stage.failsafe_active
        if self.stage._ticks % self.stage.every == 0:  # a cascade sample
            self.flight_requests(imu.stamp)
        try:
            cmd = self.stage.on_tick(imu, mocap)
        except InputError as exc:
            self.error_throttled("tick refused", f"tick refused: {exc}")
            return
        self.log_reset(resets)
        self._report_failsafe(was)
        self.flight_report(cmd.stamp)
        if self.stage.updated:  # a cascade tick (in between, the rate loop holds it)
            # the rate loop's input first: it can start while the records are sent
            self.pub_fused.publish(convert.rates_setpoint_msg(cmd, self._fused_msg))
            self.pub_thrust.publish(convert.thrust_msg(cmd))
            self.pub_rate.publish(convert.rate_msg(cmd))
            sp = self.stage.setpoint
            if sp is not None:
                self.pub_sp.publish(convert.pose_msg(cmd.stamp, sp[0], quat_from_yaw(sp[1])))
            self.pub_att.publish(convert.pose_msg(cmd.stamp, [0.0, 0.0, 0.0], cmd.attitude_sp))
            e = self.stage.estimate
            self.pub_est.publish(convert.odometry(cmd.stamp, State(
                e.position, e.velocity, e.quaternion, e.angular_velocity)))


main = main_for(CascadeControllerNode)

if __name__ == "__main__":
    main()
