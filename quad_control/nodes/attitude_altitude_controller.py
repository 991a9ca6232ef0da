"""``attitude_altitude_controller`` node (paper 003): /imu/data + /mocap/pose (paired in order,
one per control tick) and the reference schedule -> /control/wrench_demand for the ``mixer``.

The reference comes from the ``references`` parameter ([t, roll, pitch, yaw [deg], z [m]] per
entry) and from ``/setpoint/attitude`` (geometry_msgs/PoseStamped, frame ``world``:
orientation = the attitude reference (quaternion of the ZYX angles), position.z = the altitude
reference [m]; effective from its stamp; schedule QoS). The demand is force.z = U1 [N],
torque = (U2, U3, U4) [N m], stamped with the IMU sample it was computed from.

With ``position_loop: true`` the node flies position setpoints instead: paper 000's
position/velocity loop (5)-(6) (:class:`quad_control.attitude_altitude.position_outer.
PositionOuterLoop`, gains ``kp_pos`` .. ``n_vel`` as the cascade's) runs above the controller on
every tick, from the ``setpoints`` parameter and ``/setpoint/pose`` (as the cascade_controller
takes them); ``references`` must then be empty and ``/setpoint/attitude`` is refused.

The reference the controller tracks goes out on ``/control/attitude_altitude_reference``
(PoseStamped, frame ``world``, the same content as ``/setpoint/attitude``) on the first tick
and on every tick where it changes, stamped with that tick, after the demand: a bag of it is
what ``quad analyze`` computes settling times and hover ranges against.

With its controller's ``anti_windup`` option on (the parameter ``<controller>.anti_windup``,
e.g. ``aibc.anti_windup: true``) the node also reads the mixer's q_X (``/mixer/saturation``,
checked against the airframe's wrench bounds like every input: a refused message changes
nothing and is logged) and, in lockstep, waits for the q_X of each tick before the next one,
as the in-process loop hands it over (:class:`quad_control.nodes.controller.ControllerNode`'s
saturation credit). With the option off it does not subscribe to it.

The paper-003 graph is dynamics_sim, sensor_emulator, attitude_altitude_controller, mixer (the
simulator with ``start_graph: attitude_altitude``: it starts on this graph).

Core: :class:`quad_control.loop.stages.AttitudeAltitudeStage` around a registered
controller of :mod:`quad_control.attitude_altitude`.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped

from quad_control import topics
from quad_control.limits import QUAT_NORM_TOL
from quad_control.loop import node_rules
from quad_control.loop.stages import reference_pose
from quad_control.nodes import convert, inputs
from quad_control.nodes.common import main_for, schedule_subscription
from quad_control.nodes.controller import ControllerNode
from quad_control.topics import (
    IMU_DATA,
    MOCAP_POSE,
    SETPOINT_ATTITUDE,
    SETPOINT_POSE,
    WRENCH_DEMAND,
)
from quad_sim.rotation import euler_from_quat
from quad_sim.validation import InputError


class AttitudeAltitudeControllerNode(ControllerNode):
    # parameters: quad_control.schema.ATTITUDE_ALTITUDE_CONTROLLER
    NODE_NAME = "attitude_altitude_controller"

    def __init__(self) -> None:
        super().__init__()
        self.validate(self.params)
        self.stage = node_rules.attitude_altitude_stage(self.params)
        self.pub = self.publisher_for(WRENCH_DEMAND)
        self._msg = WrenchStamped()
        self.ref_pub = self.publisher_for(topics.ATTALT_REFERENCE)
        self._sent: tuple[np.ndarray, float] | None = None  # the last reference published
        # q_X only for a controller with anti_windup (in lockstep a credit per tick)
        self.setup_ticks({"imu": IMU_DATA, "mocap": MOCAP_POSE},
                         saturation=self.stage.needs_saturation)
        schedule_subscription(self, PoseStamped, SETPOINT_ATTITUDE, self._on_reference)
        if self.stage.outer is not None:
            schedule_subscription(self, PoseStamped, SETPOINT_POSE,
                                  lambda m: self.take_setpoint(self.stage.outer.setpoints, m))
        self.setup_flight(self.stage.flight if self.stage.outer is not None else None)

    def validate(self, params: dict):
        """The airframe, its gains file and the controller section build; the estimator
        parameters parse (one rule set with the experiment runner:
        :func:`quad_control.loop.node_rules.attitude_altitude_controller`)."""
        return node_rules.attitude_altitude_controller(params)

    def apply(self, params: dict, validated) -> None:
        pass  # every parameter is read-only: nothing changes at run time

    def _on_reference(self, msg: PoseStamped) -> None:
        t, p, q = convert.pose_parts(msg)
        if self.stage.outer is not None:
            self.refuse(SETPOINT_ATTITUDE, "position_loop is on: the attitude and altitude "
                        "references come from the position loop (send /setpoint/pose)")
            return
        try:
            if msg.header.frame_id != convert.WORLD:
                raise InputError(f"reference.header.frame_id: {msg.header.frame_id!r}, "
                                 f"expected {convert.WORLD!r}")
            n = float(np.linalg.norm(q))
            if not abs(n - 1.0) <= QUAT_NORM_TOL:
                raise InputError(f"reference.orientation: quaternion norm {n:.6g}, allowed "
                                 f"1 +- {QUAT_NORM_TOL:g}")
            stored = self.stage.references.add(t, np.array(euler_from_quat(q / n)), p[2])
        except InputError as exc:
            self.refuse(SETPOINT_ATTITUDE, exc, "keeping the current reference")
            return
        if not stored:
            self.warn_throttled("/setpoint/attitude superseded",
                                f"/setpoint/attitude: reference stamped t={t:.3f} s arrived "
                                "after a newer one took effect: superseded")

    def check_input(self, stream: str, msg):
        """The checked sample (:func:`quad_control.nodes.inputs.check_estimator_input`)."""
        return inputs.check_estimator_input(stream, msg, self.gates["imu"].last, self.lead_s)

    def on_tick_inputs(self, item: dict) -> None:
        resets = self.stage.resets
        self.flight_requests(item["imu"].stamp)
        try:
            demand = self.stage.on_tick(item["imu"], item["mocap"])
        except InputError as exc:
            self.error_throttled("tick refused", f"tick refused: {exc}")
            return
        self.log_reset(resets)
        self.flight_report(demand.stamp)
        self.pub.publish(convert.wrench_msg(demand.stamp, demand.wrench, out=self._msg))
        ref = self.stage.reference
        if self._sent is None or not (ref.z == self._sent[1]
                                      and np.array_equal(ref.euler, self._sent[0])):
            self._sent = (np.array(ref.euler, float), float(ref.z))
            self.ref_pub.publish(convert.pose_msg(demand.stamp,
                                                  *reference_pose(ref.euler, ref.z)))


main = main_for(AttitudeAltitudeControllerNode)

if __name__ == "__main__":
    main()
