"""``rate_controller`` node: /imu/data + /control/thrust_setpoint + /control/rate_setpoint
-> /control/wrench_demand (y_c = T_c^d, tau_c^d). The setpoints come at the cascade's rate
(``setpoint_rate_hz``): a new pair every rate_hz / setpoint_rate_hz ticks, held in between.
With an AW design it also reads /mixer/saturation and applies the v_x,att / v_y,tau slice of
the filter.

Core: :class:`quad_control.loop.stages.RateStage` around a registered rate controller.
"""

from __future__ import annotations

from geometry_msgs.msg import TwistStamped, WrenchStamped
from sensor_msgs.msg import Imu

from quad_control.aw.design_io import filter_for_node
from quad_control.config import load_airframe
from quad_control.loop.stages import RateStage
from quad_control.nodes import convert
from quad_control.nodes.common import CONTROL_QOS, QuadNode, main_for
from quad_control.nodes.sync import TickSync
from quad_control.rate import make_rate_controller
from quad_sim.validation import InputError, check_divides


class RateControllerNode(QuadNode):
    NODE_NAME = "rate_controller"  # parameters: quad_control.schema.RATE_CONTROLLER

    def __init__(self) -> None:
        super().__init__()
        self.stage = RateStage(self.validate(self.params), self._make_aw(self.params))
        aw = self.stage.aw is not None
        self.every = self._every(self.params)
        self.sync = TickSync(["imu", "thrust", "rate"], credit=["q_x"] if aw else None,
                             latest_on="imu" if self.latest else None,
                             every={"thrust": self.every, "rate": self.every})
        qos = self.tick_qos()
        self.pub = self.create_publisher(WrenchStamped, "/control/wrench_demand", CONTROL_QOS)
        self.create_subscription(Imu, "/imu/data", lambda m: self._push("imu", m), qos)
        self.create_subscription(WrenchStamped, "/control/thrust_setpoint",
                                 lambda m: self._push("thrust", m), qos)
        self.create_subscription(TwistStamped, "/control/rate_setpoint",
                                 lambda m: self._push("rate", m), qos)
        if aw:
            self.create_subscription(WrenchStamped, "/mixer/saturation", self._on_q, qos)
        topics = {"imu": "/imu/data", "thrust": "/control/thrust_setpoint",
                  "rate": "/control/rate_setpoint", "q_x": "/mixer/saturation"}
        self.waiting_log(lambda: [self.topic_state(topics[s]) for s in self.sync.waiting_for()])

    @staticmethod
    def _every(params: dict) -> int:
        """Rate-loop ticks per cascade setpoint (rate_hz / setpoint_rate_hz, a whole number;
        each rate's range is the schema's)."""
        rate = float(params["rate_hz"])
        sp = float(params["setpoint_rate_hz"])
        return check_divides("setpoint_rate_hz (= cascade_controller.rate_hz)", sp, rate,
                             "rate_hz")

    def validate(self, params: dict):
        self._every(params)
        prefix = str(params["type"]) + "."
        sub = {k[len(prefix):]: v for k, v in params.items() if k.startswith(prefix)}
        aw = bool(str(params.get("aw_design", "") or ""))
        ctrl = make_rate_controller(str(params["type"]), sub, 1.0 / float(params["rate_hz"]),
                                    airframe=load_airframe(params["airframe"]),
                                    needs_injection=aw)
        if aw:  # new gains must still fit the design
            filter_for_node(params["aw_design"], self.NODE_NAME, params)
        return ctrl

    def apply(self, params: dict, validated) -> None:
        old = self.stage.controller
        take = getattr(validated, "take_state", None)
        if take is not None and type(old) is type(validated):  # new gains, same state
            take(old)
        self.stage.controller = validated

    def _make_aw(self, params: dict):
        path = str(params.get("aw_design", "") or "")
        if not path:
            return None
        return filter_for_node(path, "rate_controller", params)

    def _push(self, stream: str, msg) -> None:
        self.sync.push(stream, msg)
        self._run()

    def _on_q(self, msg: WrenchStamped) -> None:
        self.stage.on_saturation(convert.wrench_vector(msg))
        self.sync.add_credit("q_x")
        self._run()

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
                f"/control/rate_setpoint of t = {t_sp:.6f} s paired with the IMU sample of "
                f"t = {t_imu:.6f} s: set rate_controller.setpoint_rate_hz to "
                "cascade_controller.rate_hz")

    def _run(self) -> None:
        while (item := self.sync.pop()) is not None:
            self.progressed()
            try:
                imu = convert.imu_sample(item["imu"])
                self._check_period(imu.stamp)
                cmd = convert.command_from(item["thrust"], item["rate"])
                self._check_setpoint(imu.stamp, cmd.stamp)
                d = self.stage.on_tick(imu, cmd)
            except InputError as exc:
                self.get_logger().error(f"tick refused: {exc}")
                continue
            self.pub.publish(convert.wrench_msg(d.stamp, d.wrench))


main = main_for(RateControllerNode)

if __name__ == "__main__":
    main()
