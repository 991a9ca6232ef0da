"""``cascade_controller`` node: estimator + position/attitude cascade of paper 000 (5)-(7).

Inputs per control tick: /imu/data and /mocap/pose (paired in order); /setpoint/pose
(schedule: each setpoint takes effect from its stamp); with an AW design, /mixer/saturation.
Outputs per cascade tick (every imu_rate_hz / rate_hz control ticks; the estimator itself runs
on every IMU sample): /control/thrust_setpoint, /control/rate_setpoint,
/control/position_setpoint, /control/attitude_setpoint (R_p) and /estimate/odom (the estimate
the cascade used).

Core: :class:`quad_control.loop.stages.CascadeStage`.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu

from quad_control.aw.design_io import filter_for_node
from quad_control.cascade import Cascade, CascadeParams
from quad_control.config import load_airframe
from quad_control.loop.configuration import estimator_params
from quad_control.loop.stages import CascadeStage, ImuSample, MocapSample, SetpointSchedule
from quad_control.nodes import convert
from quad_control.nodes.common import (
    CONTROL_QOS,
    SCHEDULE_QOS,
    QuadNode,
    main_for,
)
from quad_control.nodes.sync import TickSync
from quad_sim.dynamics import State
from quad_sim.rotation import quat_from_yaw
from quad_sim.validation import InputError, check_divides


class CascadeControllerNode(QuadNode):
    NODE_NAME = "cascade_controller"  # parameters: quad_control.schema.CASCADE_CONTROLLER

    def __init__(self) -> None:
        super().__init__()
        cparams, est = self.validate(self.params)
        self.airframe = load_airframe(self.params["airframe"])
        every = round(float(self.params["imu_rate_hz"]) / cparams.rate_hz)
        self.stage = CascadeStage(Cascade(cparams, self.airframe), est, every,
                                  self._make_aw(self.params),
                                  SetpointSchedule.from_flat(self.params["setpoints"]))
        aw = self.stage.aw is not None
        self.ground_truth = bool(self.params["use_ground_truth"])
        self.sync = TickSync(["imu", "mocap"], credit=["q_x"] if aw else None,
                             latest_on="imu" if self.latest else None)
        qos = self.tick_qos()
        self.pub_thrust = self.create_publisher(WrenchStamped, "/control/thrust_setpoint",
                                                CONTROL_QOS)
        self.pub_rate = self.create_publisher(TwistStamped, "/control/rate_setpoint", CONTROL_QOS)
        self.pub_att = self.create_publisher(PoseStamped, "/control/attitude_setpoint",
                                             CONTROL_QOS)
        self.pub_est = self.create_publisher(Odometry, "/estimate/odom", CONTROL_QOS)
        self.pub_sp = self.create_publisher(PoseStamped, "/control/position_setpoint",
                                            CONTROL_QOS)
        self.create_subscription(Imu, "/imu/data", lambda m: self._push("imu", m), qos)
        self.create_subscription(PoseStamped, "/mocap/pose", lambda m: self._push("mocap", m),
                                 qos)
        self.create_subscription(PoseStamped, "/setpoint/pose", self._on_setpoint, SCHEDULE_QOS)
        self._truth: State | None = None
        if self.ground_truth:  # (an idle reader of /sim/odom would cost the simulator a send)
            self.create_subscription(Odometry, "/sim/odom", self._on_truth, qos)
        if aw:
            self.create_subscription(WrenchStamped, "/mixer/saturation", self._on_q, qos)
        topics = {"imu": "/imu/data", "mocap": "/mocap/pose", "q_x": "/mixer/saturation"}
        self.waiting_log(lambda: [self.topic_state(topics[s]) for s in self.sync.waiting_for()])

    # ------------------------------------------------------------------ parameters
    def validate(self, params: dict):
        """Rules across fields (the schema has checked each one): rate_hz divides the IMU
        rate; the airframe, the cascade, the schedule, an AW design and the estimator build."""
        check_divides("rate_hz", float(params["rate_hz"]), float(params["imu_rate_hz"]),
                      "imu_rate_hz")
        af = load_airframe(params["airframe"])
        cp = CascadeParams.from_params(params)
        SetpointSchedule.from_flat(params["setpoints"])
        if str(params.get("aw_design", "") or ""):  # new gains must still fit the design
            filter_for_node(params["aw_design"], self.NODE_NAME, params)
        return cp, estimator_params(params, af.gravity)

    def apply(self, params: dict, validated) -> None:
        cparams, _ = validated
        self.stage.cascade.set_gains(cparams)  # every state kept (integrators, filters, R_p)
        self.ground_truth = bool(params["use_ground_truth"])

    def _make_aw(self, params: dict):
        path = str(params.get("aw_design", "") or "")
        if not path:
            return None
        return filter_for_node(path, "cascade_controller", params)

    # ------------------------------------------------------------------ callbacks
    def _on_setpoint(self, msg: PoseStamped) -> None:
        t, p, q = convert.pose_parts(msg)
        try:
            self.stage.setpoints.add(t, p, q)
        except InputError as exc:
            self.get_logger().error(f"/setpoint/pose refused: {exc}; keeping the current "
                                    "setpoint")
            return
        self.get_logger().info(f"setpoint from t={t:.3f} s: position {np.round(p, 3).tolist()} m")

    def _on_truth(self, msg: Odometry) -> None:
        if self.ground_truth:
            self._truth = convert.state_from_odometry(msg)

    def _on_q(self, msg: WrenchStamped) -> None:
        self.stage.on_saturation(convert.wrench_vector(msg))
        self.sync.add_credit("q_x")
        self._run()

    def _push(self, stream: str, msg) -> None:
        self.sync.push(stream, msg)
        self._run()

    def _run(self) -> None:
        while (item := self.sync.pop()) is not None:
            self.progressed()
            imu = convert.imu_sample(item["imu"])
            mocap = convert.mocap_sample(item["mocap"])
            if self.ground_truth and self._truth is not None:
                s = self._truth
                imu = ImuSample(imu.stamp, s.angular_velocity, imu.accel)
                mocap = MocapSample(imu.stamp, s.position, s.quaternion)
            try:
                cmd = self.stage.on_tick(imu, mocap)
            except InputError as exc:
                self.get_logger().error(f"tick refused: {exc}")
                continue
            if self.stage.updated:  # a cascade tick (in between, the rate loop holds it)
                # the rate loop's inputs first: it can start while the records are sent
                self.pub_thrust.publish(convert.thrust_msg(cmd))
                self.pub_rate.publish(convert.rate_msg(cmd))
                sp = self.stage.setpoint
                if sp is not None:
                    self.pub_sp.publish(convert.pose_msg(cmd.stamp, sp[0], quat_from_yaw(sp[1])))
                self.pub_att.publish(convert.pose_msg(cmd.stamp, [0.0, 0.0, 0.0],
                                                      cmd.attitude_sp))
                e = self.stage.estimate
                self.pub_est.publish(convert.odometry(cmd.stamp, State(
                    e.position, e.velocity, e.quaternion, e.angular_velocity)))


main = main_for(CascadeControllerNode)

if __name__ == "__main__":
    main()
