"""``mixer`` node: /control/wrench_demand -> /motors/command and /mixer/saturation (q_X).

Core: :mod:`quad_control.mixer` (one allocation per demand message).
"""

from __future__ import annotations

from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from quad_control.loop import node_rules
from quad_control.nodes import convert, inputs
from quad_control.nodes.common import QuadNode, main_for
from quad_control.topics import MIXER_SATURATION, MOTORS_COMMAND, WRENCH_DEMAND
from quad_sim.validation import InputError


class MixerNode(QuadNode):
    NODE_NAME = "mixer"  # parameters: quad_control.schema.MIXER

    def __init__(self) -> None:
        super().__init__()
        self.mixer = self.validate(self.params)
        #: the previous command: airframes with servos are linearised about it
        self._last = self._airframe.hover_controls
        self.pub_motor = self.publisher_for(MOTORS_COMMAND)
        self.pub_q = self.publisher_for(MIXER_SATURATION)
        #: refilled per demand (publish serializes at once)
        self._motor_msg, self._q_msg = JointState(), WrenchStamped()
        self.create_subscription(WrenchStamped, WRENCH_DEMAND, self._on_demand,
                                 self.tick_qos())
        self.waiting_log(lambda: [self.topic_state(WRENCH_DEMAND)])
        self.count = 0
        self.gate = inputs.StampGate(WRENCH_DEMAND)

    def validate(self, params: dict):
        # one rule set with the experiment runner: quad_control.loop.node_rules

        self._airframe, mixer = node_rules.mixer(params)
        return mixer

    def apply(self, params: dict, validated) -> None:
        self.mixer = validated

    def _on_demand(self, msg: WrenchStamped) -> None:
        self.progressed()
        topic = WRENCH_DEMAND
        fmax, tmax = self.mixer.bounds
        d = self.checked(topic, lambda: inputs.check_wrench(msg, topic, fmax, tmax), self.gate,
                         stamp=lambda s: s[0], consequence="motors keep the previous command")
        if d is None:
            return
        stamp, wrench = d
        try:
            alloc = self.mixer.allocate(wrench, self._last)
        except InputError as exc:
            self.refuse(topic, exc, "motors keep the previous command")
            return
        # the simulator's input first (q_X is counted as a credit, its arrival order is free)
        self._last = alloc.controls
        self.pub_motor.publish(convert.motor_msg(stamp, alloc.controls,
                                                 self._airframe.n_rotors, out=self._motor_msg))
        self.pub_q.publish(convert.wrench_msg(stamp, alloc.q_x, out=self._q_msg))
        self.count += 1


main = main_for(MixerNode)

if __name__ == "__main__":
    main()
