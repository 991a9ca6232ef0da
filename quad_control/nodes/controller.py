"""The base of the controller nodes (``cascade_controller``, ``rate_controller``,
``attitude_altitude_controller``): what every one of them does around its stage.

- **Tick inputs**: each stream (``imu``, ``mocap``, a setpoint ...) has its topic, message
  type, a check of its fields (:meth:`ControllerNode.check_input`, overridden per node) and a
  :class:`~quad_control.nodes.inputs.StampGate`; a message that passes goes into the node's
  :class:`~quad_control.nodes.sync.TickSync`, which pairs the n-th of every stream (lockstep)
  or samples the newest (``sync: latest``); a refused one changes nothing and is counted and
  logged (:meth:`QuadNode.checked`). :meth:`ControllerNode.run_ticks` is called for every
  complete tick.
- **Saturation feedback**: with :meth:`ControllerNode.subscribe_saturation` the node reads the
  mixer's q_X (``/mixer/saturation``), checked against the airframe's wrench bounds, hands it to
  its stage's ``on_saturation`` (the node's slice of an AW filter, or a saturation-aware
  controller) and, in lockstep, waits for it before the next tick (a credit).
- **Resets**: a stage that reset non-finite states says so (``resets``, ``reset_reason``);
  :meth:`ControllerNode.log_reset` logs it once per reset.
- **Arming** (with a ground, :meth:`ControllerNode.setup_flight`): the services ``~/arm``
  (``std_srvs/srv/SetBool``) and ``~/land`` (``std_srvs/srv/Trigger``) of the node that owns
  the :class:`~quad_control.land.FlightManager`, requests applied at the next controller
  sample (:meth:`ControllerNode.flight_requests`); every stage, phase and arming change and
  every refusal logged, on ``/quad/status`` (``land_detector``, ``flight_phase``, ``armed``)
  and recorded on ``/quad/land_detected`` (:meth:`ControllerNode.flight_report`).
- **Waiting**: what the node waits for (``waiting_for`` on ``/quad/status``) names the topics
  of the streams still missing.
"""

from __future__ import annotations

from collections.abc import Callable

from std_srvs.srv import SetBool, Trigger

from quad_control.config import load_airframe
from quad_control.nodes import convert, inputs
from quad_control.nodes.common import QuadNode, message_class
from quad_control.nodes.sync import TickSync
from quad_control.topics import LAND_DETECTED, MIXER_SATURATION

#: the mixer's saturation excess q_X
SATURATION_TOPIC = MIXER_SATURATION


class ControllerNode(QuadNode):
    """A controller node: tick streams, saturation feedback, reset logging (module
    docstring). Subclasses call :meth:`setup_ticks` in ``__init__`` and implement
    :meth:`check_input` and :meth:`on_ticks`; ``self.stage`` is their stage object."""

    stage: object

    def setup_ticks(self, streams: dict[str, str], *, saturation: bool = False,
                    every: dict[str, int] | None = None) -> None:
        """Subscribe the tick streams ``{stream: topic}`` (types from the topic table; the
        first stream is the clock of ``sync: latest``), with the saturation credit when
        ``saturation``; ``every``: per stream, the ticks between two of its messages (held in
        between)."""
        names = list(streams)
        self.stream_topics = dict(streams)
        rate = float(self.params.get("imu_rate_hz", self.params.get("rate_hz")))
        #: how far [s] one message may move the node's clock (its first stream) ahead, and a
        #: stamp lie ahead of that clock (:func:`quad_control.nodes.inputs.clock_lead`)
        self.lead_s = inputs.clock_lead(1.0 / rate)
        # the first stream is the node's clock; the others are anchored to it by their check
        self.gates = {s: inputs.StampGate(t, lead_s=self.lead_s if i == 0 else
                                          inputs.MAX_GAP_S)
                      for i, (s, t) in enumerate(self.stream_topics.items())}
        self.sync = TickSync(names, credit=["q_x"] if saturation else None,
                             latest_on=names[0] if self.latest else None, every=every)
        qos = self.tick_qos()
        for s, topic in streams.items():
            self.create_subscription(message_class(topic), topic, self._pusher(s), qos)
        if saturation:
            self.subscribe_saturation()
        topics = {**self.stream_topics, "q_x": SATURATION_TOPIC}
        self.waiting_log(lambda: [self.topic_state(topics[s]) for s in self.sync.waiting_for()])

    def _pusher(self, stream: str) -> Callable:
        return lambda m: self.push(stream, m)

    def wrench_bounds(self) -> tuple[float, float]:
        """(force, torque) bounds [N, N m] a wrench on this airframe's topics may carry."""
        if not hasattr(self, "_bounds"):
            self._bounds = inputs.wrench_bounds(load_airframe(self.params["airframe"]))
        return self._bounds

    # ------------------------------------------------------------------ inputs
    def check_input(self, stream: str, msg):
        """The checked sample of one tick-input message (raise InputError naming the field)."""
        raise NotImplementedError

    def stamp_of(self, stream: str, sample) -> float:
        """The stamp [s] of a checked sample (for its gate)."""
        return sample.stamp if hasattr(sample, "stamp") else sample[0]

    def accepted(self, stream: str, sample) -> None:
        """Called when a sample passed its check and gate, before it enters the tick sync."""

    def push(self, stream: str, msg) -> None:
        gate = self.gates[stream]
        sample = self.checked(gate.topic, lambda: self.check_input(stream, msg), gate,
                              stamp=lambda s: self.stamp_of(stream, s))
        if sample is None:  # refused: no tick consumed, nothing changed
            return
        self.accepted(stream, sample)
        self.sync.push(stream, sample)
        self.run_ticks()

    def run_ticks(self) -> None:
        """Every tick the sync has complete, in order, to :meth:`on_ticks`."""
        while (item := self.sync.pop()) is not None:
            self.progressed()
            self.on_tick_inputs(item)

    def on_tick_inputs(self, item: dict) -> None:
        """One complete tick (``{stream: sample}``): run the stage, publish."""
        raise NotImplementedError

    # ------------------------------------------------------------------ saturation
    def subscribe_saturation(self) -> None:
        self.gates["q_x"] = inputs.StampGate(SATURATION_TOPIC, lead_s=self.lead_s)
        self.create_subscription(message_class(SATURATION_TOPIC), SATURATION_TOPIC,
                                 self._on_saturation, self.tick_qos())

    def _on_saturation(self, msg) -> None:
        gate = self.gates["q_x"]
        force_max, torque_max = self.wrench_bounds()
        q = self.checked(gate.topic, lambda: inputs.check_wrench(
            msg, gate.topic, force_max, torque_max), gate, stamp=lambda s: s[0])
        if q is None:
            return
        resets = self.stage.resets
        self.stage.on_saturation(q[1])
        self.log_reset(resets)
        self.sync.add_credit("q_x")
        self.run_ticks()

    # ------------------------------------------------------------------ resets
    # ------------------------------------------------------------------ arming (ground)
    flight = None

    def setup_flight(self, flight) -> None:
        """With a :class:`~quad_control.land.FlightManager` (None: nothing): the services,
        the ``/quad/land_detected`` publisher and the first report."""
        self.flight = flight
        if flight is None:
            return
        self._flight_seen = 0  # events already logged
        self._requests: list[str] = []  # service requests, applied at the next sample
        self._land_sent: tuple | None = None
        self.pub_land = self.publisher_for(LAND_DETECTED)
        self.status.update(land_detector=flight.detector.stage, flight_phase=flight.phase,
                           armed=str(flight.armed).lower())
        self.create_service(SetBool, "~/arm", self._on_arm)
        self.create_service(Trigger, "~/land", self._on_land)

    def _on_arm(self, request, response):
        """``~/arm`` (SetBool: true arms, false disarms): taken; the decision is the flight
        manager's at the next controller sample (logged, ``armed`` on /quad/status)."""
        self._requests.append("arm" if request.data else "disarm")
        response.success = True
        response.message = (f"{self._requests[-1]} requested: applied at the next controller "
                            "sample (see armed on /quad/status)")
        return response

    def _on_land(self, request, response):
        """``~/land`` (Trigger): land where the vehicle is, at the next controller sample."""
        self._requests.append("land")
        response.success = True
        response.message = "land requested: applied at the next controller sample"
        return response

    def flight_requests(self, t: float) -> None:
        """Before a controller sample at ``t`` [s]: the service requests since the last one."""
        if self.flight is None or not self._requests:
            return
        for r in self._requests:
            ok, msg = getattr(self.flight, r)(t)
            if ok:  # (a refusal is a flight-manager event, logged by flight_report)
                self.get_logger().info(f"~/{'land' if r == 'land' else 'arm'}: {msg}")
        self._requests.clear()

    def flight_report(self, stamp: float) -> None:
        """After a tick stamped ``stamp`` [s]: the flight manager's new events logged, the
        state on /quad/status, and a ``/quad/land_detected`` record on the first tick and at
        every change."""
        fm = self.flight
        if fm is None:
            return
        new = fm.events[self._flight_seen:]
        if new:
            self._flight_seen = len(fm.events)
            for ev in new:
                if ev.what == "refused":
                    self.warn_throttled(f"refused {ev.value}", f"{ev.value} refused at t = "
                                        f"{ev.t:.3f} s: {ev.why}")
                else:
                    self.get_logger().info(ev.text())
            self.status.update(land_detector=fm.detector.stage, flight_phase=fm.phase,
                               armed=str(fm.armed).lower())
        now = (fm.detector.stage, fm.phase, fm.armed)
        if now != self._land_sent:
            self._land_sent = now
            self.pub_land.publish(convert.land_detected_msg(stamp, *now))

    def log_reset(self, before: int) -> None:
        """Log the stage's reset since ``before`` resets (none: nothing; throttled)."""
        if self.stage.resets != before:
            self.error_throttled("reset", f"controller states reset: {self.stage.reset_reason} "
                                 f"({self.stage.resets} resets in all)")


__all__ = ["SATURATION_TOPIC", "ControllerNode"]
