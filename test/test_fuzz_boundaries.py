"""Property-based fuzzing of every node boundary, in process (hypothesis; docs/reliability.md,
Messages): every subscribed topic of every chain node gets at least 10 000 generated messages
(floats including NaN, +-inf, subnormals, -0 and huge values; array lengths; frames; stamps
jumping both ways, ahead by less than the gate's lead) through the checks, stamp gates, tick
sync and stages the nodes run (:mod:`quad_control.nodes.inputs`,
:class:`~quad_control.nodes.sync.TickSync`, :mod:`quad_control.loop.stages`), interleaved with a
real stream. Properties: nothing but a refusal (InputError) is raised, no controller state
becomes non-finite, and every output passes its consumer's check.

Deterministic (``derandomize``): the same messages on every run. Each example is a batch of
messages, so the generation cost stays small beside the checks and stages.
"""

from __future__ import annotations

import copy
import math
from types import SimpleNamespace as NS  # noqa: N814

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quad_control.config import CONFIG_DIR, load_airframe
from quad_control.loop import node_rules
from quad_control.loop.configuration import node_parameters
from quad_control.loop.scenario import load_scenario
from quad_control.loop.stages import CascadeCommand, PlantStage
from quad_control.nodes import convert, inputs
from quad_control.nodes.sync import TickSync
from quad_control.topics import (
    CLOCK,
    IMU_DATA,
    MIXER_SATURATION,
    MOCAP_POSE,
    MOTORS_COMMAND,
    RATE_SETPOINT,
    SETPOINT_ATTITUDE,
    SETPOINT_POSE,
    SIM_DISTURBANCE,
    SIM_IMU,
    SIM_ODOM,
    THRUST_SETPOINT,
    VEHICLE_RATES_SETPOINT,
    WRENCH_DEMAND,
)
from quad_sim.dynamics import State
from quad_sim.validation import InputError

TS = 0.004  # control tick [s]
G = np.array([0.0, 0.0, 9.81])
Q1 = np.array([0.0, 0.0, 0.0, 1.0])
#: fuzz messages per example and examples per topic: 500 x 20 = 10 000 per topic
BATCH, EXAMPLES = 500, 20
#: real ticks: one per this many fuzz messages (the real stream runs on meanwhile)
EVERY = 25
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck))

SPECIALS = [math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308,
            1e-300, 1e300, -1e300, 1.7976931348623157e308, 1e30, -1e30, 35.0, 35.0000001,
            156.96, 1000.0, 1000.0001, 342.0, 342.00001, 84.1, 1e6, 8.55, 1.0, -1.0, 1.0005]
#: one number: a special value, plausible or anything hypothesis draws
NUM = st.one_of(st.sampled_from(SPECIALS), st.floats(-2.0, 2.0), st.floats(-400.0, 400.0),
                st.floats(allow_nan=True, allow_infinity=True))
#: stamp offsets [s] from the real stream's time: both ways, within and beyond the leads
OFFSETS = [0.0, -TS, TS, 2 * TS, 0.05, 0.099, 0.1, 0.101, 0.3, 0.9, 0.999, 1.0, 1.001, 5.0,
           -0.05, -0.5, -1.0, -1.5, -100.0, 1e-9, -1e-9, 1e6]
OFFSET = st.one_of(st.sampled_from(OFFSETS), st.floats(-2.0, 2.0))
FRAMES = ["world", "base_link", "", "map", "x" * 300]
#: what hypothesis draws per example: the values, offsets, frames and lengths it stresses
#: and a seed; :func:`_batch` spreads them over the example's BATCH messages with plausible
#: values, the special values and random ones between (drawing every number of 10 000
#: messages through hypothesis would take minutes per topic)
RECIPE = st.fixed_dictionaries({
    "seed": st.integers(0, 2**32 - 1),
    "values": st.lists(NUM, min_size=1, max_size=6),
    "offsets": st.lists(OFFSET, min_size=1, max_size=4),
    "frames": st.lists(st.sampled_from(FRAMES), min_size=1, max_size=2),
    "lengths": st.lists(st.integers(0, 7), min_size=1, max_size=2),
})


def _batch(r: dict, n: int = BATCH) -> list[tuple]:
    """BATCH messages of a recipe: (stamp offset [s], frame, 10 numbers, an array length,
    a raw stamp fault or None)."""
    rng = np.random.default_rng(r["seed"])
    pools = [np.array(r["values"], float), np.array(SPECIALS)]
    kind = rng.choice(5, size=(n, 10), p=[0.2, 0.15, 0.35, 0.2, 0.1])
    x = np.where(kind == 2, rng.normal(0.0, 1.0, (n, 10)), 0.0)
    x = np.where(kind == 3, rng.uniform(-40.0, 40.0, (n, 10)), x)
    wide = rng.choice([-1.0, 1.0], (n, 10)) * 10.0 ** rng.uniform(-320.0, 308.0, (n, 10))
    x = np.where(kind == 4, wide, x)
    for k, pool in enumerate(pools):
        x = np.where(kind == k, pool[rng.integers(0, len(pool), (n, 10))], x)
    offs = np.array(r["offsets"] + OFFSETS, float)
    off = np.where(rng.random(n) < 0.6, offs[rng.integers(0, len(offs), n)],
                   rng.uniform(-1.5, 1.5, n))
    frames = r["frames"] + ["world", "base_link"] * 2
    fr = [frames[i] for i in rng.integers(0, len(frames), n)]
    lens = r["lengths"] + [4, 4]
    ln = [lens[i] for i in rng.integers(0, len(lens), n)]
    fault = rng.choice([None, "neg", "nanosec"], n, p=[0.9, 0.05, 0.05])
    return list(zip(off.tolist(), fr, x.tolist(), ln, fault.tolist(), strict=True))


# ----------------------------------------------------------------------------- messages
# The checks read a message's fields by attribute: a namespace with the fields of the message
# type stands in for it (building 200 000 rclpy messages would dominate the run).
def _v(x, y, z):
    return NS(x=x, y=y, z=z)


def _header(t: float, frame: str, fault) -> NS:
    t = min(max(t, 0.0), 2.0e9)
    sec = int(t)
    ns = min(round((t - sec) * 1e9), 999_999_999)
    if fault == "neg":
        sec = -1
    elif fault == "nanosec":
        ns = 1_500_000_000
    return NS(frame_id=frame, stamp=NS(sec=sec, nanosec=ns))


def _imu_msg(t, fault, frame, x, n=0):
    return NS(header=_header(t, frame, fault), angular_velocity=_v(*x[0:3]),
              linear_acceleration=_v(*x[3:6]))


def _quat(x):
    if abs(x[7]) < 1.5:  # mostly a (nearly) unit quaternion: reaches the stage
        return NS(x=x[3] * 1e-3, y=0.0, z=0.0, w=1.0 + x[7] * 1e-3)
    return NS(x=x[3], y=x[4], z=x[5], w=x[6])


def _pose_msg(t, fault, frame, x, n=0):
    return NS(header=_header(t, frame, fault), pose=NS(position=_v(*x[0:3]),
                                                       orientation=_quat(x)))


def _wrench_msg(t, fault, frame, x, n=0):
    return NS(header=_header(t, frame, fault), wrench=NS(force=_v(*x[0:3]),
                                                         torque=_v(*x[3:6])))


def _twist_msg(t, fault, frame, x, n=0):
    return NS(header=_header(t, frame, fault), twist=NS(angular=_v(*x[0:3]),
                                                        linear=_v(*x[3:6])))


def _odom_msg(t, fault, frame, x, n=0):
    return NS(header=_header(t, frame, fault),
              child_frame_id="base_link" if frame == "world" else frame,
              pose=NS(pose=NS(position=_v(*x[0:3]), orientation=_quat(x))),
              twist=NS(twist=NS(linear=_v(x[6], x[7], x[8]), angular=_v(*x[3:6]))))


def _joint_msg(t, fault, frame, x, n=4):
    return NS(header=_header(t, frame, fault), name=[f"rotor_{i}" for i in range(n)],
              effort=[v if abs(v) > 1.5 else 4.9 + v for v in x[:n]], position=[],
              velocity=[])


def _finite(*xs) -> bool:
    return all(np.isfinite(np.asarray(x, dtype=float)).all() for x in xs)


def _params(variant: str = "baseline", scenario=None) -> dict[str, dict]:
    sc = scenario or load_scenario(CONFIG_DIR / "experiments" / "paper000_step.yaml")
    return node_parameters(sc, variant)


# ----------------------------------------------------------------------------- controllers
class Controller:
    """A controller node's boundary as :class:`quad_control.nodes.controller.ControllerNode`
    runs it: per stream a check and a :class:`StampGate` (the first stream is the node's
    clock, the others anchored to it), a :class:`TickSync`, the stage; q_X to the stage's
    ``on_saturation`` with the saturation credit."""

    def __init__(self, node: str, params: dict, streams: dict[str, str]):
        self.node, self.params = node, params
        rate = float(params.get("imu_rate_hz", params.get("rate_hz")))
        self.lead = inputs.clock_lead(1.0 / rate)
        self.topics = dict(streams)
        self.gates = {s: inputs.StampGate(t, lead_s=self.lead if i == 0 else inputs.MAX_GAP_S)
                      for i, (s, t) in enumerate(streams.items())}
        af = load_airframe(params["airframe"])
        self.bounds = inputs.wrench_bounds(af)
        every = None
        if node == "rate_controller":
            n = round(float(params["rate_hz"]) / float(params["setpoint_rate_hz"]))
            every = {s: n for s in streams if s != "imu"}
        self.stage = {"cascade_controller": node_rules.cascade_stage,
                      "rate_controller": node_rules.rate_stage,
                      "attitude_altitude_controller": node_rules.attitude_altitude_stage}[node](
            params)
        # as the nodes decide: an AW slice, or a controller that reads q_X
        saturation = (getattr(self.stage, "aw", None) is not None
                      or getattr(self.stage, "needs_saturation", False))
        self.sync = TickSync(list(streams), credit=["q_x"] if saturation else None,
                             every=every)
        if saturation:
            self.gates["q_x"] = inputs.StampGate(MIXER_SATURATION, lead_s=self.lead)
        self.ticks = self.refused = 0

    def check(self, stream: str, msg):
        clock = self.gates["imu"].last
        if self.node == "rate_controller":
            return inputs.check_rate_input(stream, msg, clock, self.bounds[0], self.lead)
        return inputs.check_estimator_input(stream, msg, clock, self.lead)

    def push(self, stream: str, msg) -> None:
        gate = self.gates[stream]
        try:
            s = inputs.take(lambda: self.check(stream, msg), gate,
                            lambda s: s.stamp if hasattr(s, "stamp") else s[0])
        except InputError:
            self.refused += 1
            return
        self.sync.push(stream, s)
        while (item := self.sync.pop()) is not None:
            self.tick(item)

    def saturation(self, msg) -> None:
        gate = self.gates["q_x"]
        try:
            _, q = inputs.take(lambda: inputs.check_wrench(msg, gate.topic, *self.bounds), gate,
                               lambda s: s[0])
        except InputError:
            self.refused += 1
            return
        self.stage.on_saturation(q)
        self._finite_state()
        self.sync.add_credit("q_x")
        while (item := self.sync.pop()) is not None:
            self.tick(item)

    def tick(self, item: dict) -> None:
        st = self.stage
        try:
            if self.node == "rate_controller":
                t, thrust, rate = item["sp"]
                out = st.on_tick(item["imu"], CascadeCommand(t, thrust, rate, Q1))
            else:
                out = st.on_tick(item["imu"], item["mocap"])
        except InputError:  # "tick refused": logged by the node, nothing published
            self.refused += 1
            return
        self.ticks += 1
        if self.node == "cascade_controller":  # the rate loop's checks of the setpoint
            r = out.rate_sp.tolist()
            inputs.check_rates_setpoint(_twist_msg(out.stamp, None, "base_link",
                                                   [*r, 0.0, 0.0, out.thrust]), self.bounds[0])
            inputs.check_thrust_setpoint(_wrench_msg(out.stamp, None, "base_link",
                                                     [0.0, 0.0, out.thrust, 0, 0, 0]),
                                         self.bounds[0])
        else:  # the mixer's check of the demand
            inputs.check_wrench(_wrench_msg(out.stamp, None, "base_link", out.wrench.tolist()),
                                WRENCH_DEMAND, *self.bounds)
        self._finite_state()

    def _finite_state(self) -> None:
        st = self.stage
        if self.node == "cascade_controller":
            e = st.estimator.estimate
            assert _finite(st.cascade.state, e.position, e.velocity, e.quaternion), e
            if st.aw is not None:
                assert _finite(st.aw.output())
        else:
            assert _finite(st.controller.state)
            if getattr(st, "aw", None) is not None:
                assert _finite(st.aw.output())

    def real_tick(self, k: int) -> None:
        """The real stream's messages of tick ``k`` (hover at the origin) and its q_X."""
        t = k * TS
        self.push("imu", _imu_msg(t, None, "base_link", [0.0] * 5 + [9.81]))
        if "mocap" in self.topics:
            self.push("mocap", _pose_msg(t, None, "world", [0.0] * 10))
        if "sp" in self.topics and k % self.sync.every.get("sp", 1) == 0:
            self.push("sp", _twist_msg(t, None, "base_link", [0.0] * 5 + [19.62]))
        if "q_x" in self.gates:
            self.saturation(_wrench_msg(t, None, "base_link", [0.0] * 6))


def _drive(h, recipe, topic_push, make) -> None:
    """Feed an example: a real tick every EVERY fuzz messages, each fuzz message stamped
    around the real stream's time."""
    k = 0
    for i, (off, frame, x, n, fault) in enumerate(_batch(recipe)):
        if i % EVERY == 0:
            h.real_tick(k)
            k += 1
        topic_push(make(k * TS + off, fault, frame, x, n))


_BUILT: dict = {}


def _controller(node: str, variant: str = "baseline", scenario=None,
                extra: dict | None = None) -> Controller:
    """A fresh boundary (a copy of one built once per node and variant: an AW design takes
    seconds to load and check)."""
    key = (node, variant, None if scenario is None else scenario.name, repr(extra))
    if key not in _BUILT:
        p = dict(_params(variant, scenario)[node])
        p.update(extra or {})
        p = node_rules.validate(node, p)
        streams = ({"imu": IMU_DATA, "sp": VEHICLE_RATES_SETPOINT}
                   if node == "rate_controller" else {"imu": IMU_DATA, "mocap": MOCAP_POSE})
        _BUILT[key] = Controller(node, p, streams)
    return copy.deepcopy(_BUILT[key])


# cascade (AW variant: also /mixer/saturation)
@FUZZ
@given(recipe=RECIPE)
def test_fuzz_cascade_imu(recipe):
    h = _controller("cascade_controller", "aw_position")
    _drive(h, recipe, lambda m: h.push("imu", m), _imu_msg)
    assert h.ticks > 0


@FUZZ
@given(recipe=RECIPE)
def test_fuzz_cascade_mocap(recipe):
    h = _controller("cascade_controller", "aw_position")
    _drive(h, recipe, lambda m: h.push("mocap", m), _pose_msg)
    assert h.ticks > 0


@FUZZ
@given(recipe=RECIPE)
def test_fuzz_cascade_saturation(recipe):
    h = _controller("cascade_controller", "aw_position")
    _drive(h, recipe, h.saturation, _wrench_msg)
    assert h.ticks > 0


@FUZZ
@given(recipe=RECIPE)
def test_fuzz_cascade_setpoints(recipe):
    """/setpoint/pose into the schedule as :meth:`QuadNode.take_setpoint` does."""
    h = _controller("cascade_controller")

    def take(m):
        t, p, q = convert.pose_parts(m)
        try:
            inputs.check_schedule_header("setpoint", m.header, "world poses")
            h.stage.setpoints.add(t, p, q)
        except InputError:
            h.refused += 1

    _drive(h, recipe, take, _pose_msg)
    assert h.ticks > 0


# rate controller (AW variant: also /mixer/saturation)
@FUZZ
@given(recipe=RECIPE)
def test_fuzz_rate_imu(recipe):
    h = _controller("rate_controller", "aw_position")
    _drive(h, recipe, lambda m: h.push("imu", m), _imu_msg)
    assert h.ticks > 0


@FUZZ
@given(recipe=RECIPE)
def test_fuzz_rate_setpoint(recipe):
    h = _controller("rate_controller", "aw_position")
    _drive(h, recipe, lambda m: h.push("sp", m), _twist_msg)
    assert h.ticks > 0


@FUZZ
@given(recipe=RECIPE)
def test_fuzz_rate_saturation(recipe):
    h = _controller("rate_controller", "aw_position")
    _drive(h, recipe, h.saturation, _wrench_msg)
    assert h.ticks > 0


@FUZZ
@given(recipe=RECIPE)
def test_fuzz_rate_split_setpoints_and_clock(recipe):
    """``setpoint_input: split`` (/control/thrust_setpoint + /control/rate_setpoint) and
    /clock, through the same checks and gates."""
    gates = {s: inputs.StampGate(t, lead_s=inputs.MAX_GAP_S)
             for s, t in (("thrust", THRUST_SETPOINT), ("rate", RATE_SETPOINT))}
    clock_gate = inputs.StampGate(CLOCK)
    bound = inputs.wrench_bounds(load_airframe("x500"))[0]
    for k, (off, frame, x, _, fault) in enumerate(_batch(recipe)):
        t = k * TS + off
        w = _wrench_msg(t, fault, frame, x)
        tw = _twist_msg(t, fault, frame, x)
        for s, m in (("thrust", w), ("rate", tw)):
            try:
                inputs.take(lambda s=s, m=m, c=k * TS: inputs.check_rate_input(s, m, c, bound),
                            gates[s], lambda v: v[0])
            except InputError:
                pass
        try:
            inputs.take(lambda w=w: inputs.check_stamp(CLOCK, w.header.stamp), clock_gate,
                        lambda v: v)
        except InputError:
            pass


# paper 003's controller: references (with anti_windup) and the position loop
def _attalt_scenario():
    return load_scenario(CONFIG_DIR / "experiments" / "paper003_roll_step.yaml")


@FUZZ
@given(recipe=RECIPE)
def test_fuzz_attitude_altitude_imu_and_saturation(recipe):
    h = _controller("attitude_altitude_controller", "aibc_safe", _attalt_scenario())
    assert "q_x" in h.gates
    _drive(h, recipe, lambda m: h.push("imu", m), _imu_msg)
    _drive(h, recipe, h.saturation, _wrench_msg)
    assert h.ticks > 0


@FUZZ
@given(recipe=RECIPE)
def test_fuzz_attitude_altitude_mocap_and_references(recipe):
    h = _controller("attitude_altitude_controller", "aibc", _attalt_scenario())

    def ref(m):
        try:
            t, e, z = inputs.check_reference(m)
            h.stage.references.add(t, e, z)
        except InputError:
            h.refused += 1

    _drive(h, recipe, lambda m: h.push("mocap", m), _pose_msg)
    _drive(h, recipe, ref, _pose_msg)
    assert h.ticks > 0


@FUZZ
@given(recipe=RECIPE)
def test_fuzz_attitude_altitude_position_loop_setpoints(recipe):
    h = _controller("attitude_altitude_controller", "aibc", _attalt_scenario(),
                    {"position_loop": True, "references": [], "setpoints": [0.0] * 5})
    assert h.stage.outer is not None

    def take(m):
        t, p, q = convert.pose_parts(m)
        try:
            inputs.check_schedule_header("setpoint", m.header, "world poses")
            h.stage.outer.setpoints.add(t, p, q)
        except InputError:
            h.refused += 1

    _drive(h, recipe, take, _pose_msg)
    assert h.ticks > 0


# ----------------------------------------------------------------------------- mixer
@FUZZ
@given(recipe=RECIPE)
def test_fuzz_mixer_demand(recipe):
    p = node_rules.validate("mixer", _params()["mixer"])
    af, mixer = node_rules.mixer(p)
    gate = inputs.StampGate(WRENCH_DEMAND)
    last = af.hover_controls
    n_ok = 0
    for k, (off, frame, x, _, fault) in enumerate(_batch(recipe)):
        for msg in (convert.wrench_msg(k * TS, [0, 0, 19.6, 0, 0, 0]),
                    _wrench_msg(k * TS + off, fault, frame, x)):
            try:
                stamp, w = inputs.take(lambda m=msg: inputs.check_wrench(
                    m, WRENCH_DEMAND, *mixer.bounds), gate, lambda s: s[0])
                a = mixer.allocate(w, last)
            except InputError:
                continue
            last = a.controls
            n_ok += 1
            # the simulator's and the controllers' checks of what the mixer publishes
            inputs.check_command(convert.motor_msg(stamp, a.controls, af.n_rotors), af, stamp)
            inputs.check_wrench(convert.wrench_msg(stamp, a.q_x), MIXER_SATURATION,
                                *mixer.bounds)
    assert n_ok > 0


# ----------------------------------------------------------------------------- simulator
def _plant():
    p = node_rules.validate("dynamics_sim", _params()["dynamics_sim"])
    af = load_airframe(p["airframe"])
    n_tick = round(float(p["physics_rate_hz"]) / float(p["control_rate_hz"]))
    n_truth = round(float(p["physics_rate_hz"]) / float(p["truth_rate_hz"]))
    plant = PlantStage(af, 1.0 / float(p["physics_rate_hz"]), n_tick, n_truth,
                       State.hover(np.zeros(3), 0.0))
    return af, plant


def _truth_ok(s) -> None:
    """What dynamics_sim publishes (:meth:`TruthSample.bounded`, the fields of
    :func:`convert.truth_imu` and :func:`convert.odometry`) passes the sensor emulator's
    checks."""
    s = s.bounded()
    st = s.state
    assert _finite(st.position, st.velocity, st.angular_velocity)
    if s.tick:
        inputs.check_imu(_imu_msg(s.t, None, "base_link",
                                  [*st.angular_velocity.tolist(), *s.specific_force.tolist()]),
                         SIM_IMU, truth=True)
    if s.truth:  # (the node rotates the velocity into the body: the same norm)
        q = st.quaternion.tolist()
        inputs.check_odometry(NS(
            header=_header(s.t, "world", None), child_frame_id="base_link",
            pose=NS(pose=NS(position=_v(*st.position.tolist()), orientation=NS(
                x=q[0], y=q[1], z=q[2], w=q[3]))),
            twist=NS(twist=NS(linear=_v(float(np.linalg.norm(st.velocity)), 0.0, 0.0),
                              angular=_v(*st.angular_velocity.tolist())))))


@FUZZ
@given(recipe=RECIPE)
def test_fuzz_simulator_commands_and_disturbances(recipe):
    """/motors/command through the simulator's check and gate, the plant stepped on the
    commands it takes (one tick per 5 messages); /sim/disturbance through its check into the
    schedule, whose entry in force stays within the schedule's bounds. (The plant is not
    stepped under the fuzzed disturbances: the schedule accepts torques up to 1e3 N m, which
    spin an x500 up until its integration is no longer finite.)"""
    af, plant = _plant()
    gate = inputs.StampGate(MOTORS_COMMAND, lead_s=inputs.MAX_GAP_S)
    lo, hi = af.control_lower, af.control_upper
    sched = plant.disturbances.__class__()
    for i, (off, frame, x, n, fault) in enumerate(_batch(recipe)):
        now = plant.time
        msg = _joint_msg(now + off, fault, frame if frame != "world" else "base_link", x, n)
        try:
            _, u = inputs.take(lambda m=msg, t=now: inputs.check_command(m, af, t), gate,
                               lambda c: c[0])
            plant.apply(np.clip(u, lo, hi))
        except InputError:
            pass
        d = _wrench_msg(now + off, fault, "world" if frame != "base_link" else frame, x)
        try:
            inputs.check_schedule_header("disturbance", d.header, "world")
            w = d.wrench
            sched.add(convert.seconds(d.header.stamp), [w.force.x, w.force.y, w.force.z],
                      [w.torque.x, w.torque.y, w.torque.z])
        except InputError:
            pass
        f, tq = sched.at(now)
        assert _finite(f, tq) and np.abs(f).max() <= 1e4 and np.abs(tq).max() <= 1e3
        if i % 5 == 0:
            plant.advance_tick(_truth_ok)


# ----------------------------------------------------------------------------- sensors
@FUZZ
@given(recipe=RECIPE)
def test_fuzz_sensor_emulator_truth(recipe):
    p = node_rules.validate("sensor_emulator", _params()["sensor_emulator"])
    st = node_rules.sensor_emulator(p, mocap_ahead=True)
    gates = {SIM_IMU: inputs.StampGate(SIM_IMU), SIM_ODOM: inputs.StampGate(SIM_ODOM)}
    out = 0
    for k, (off, frame, x, _, fault) in enumerate(_batch(recipe)):
        t = k * TS
        real_imu = convert.truth_imu(t, State.hover(np.zeros(3), 0.0), G)
        real_odom = convert.odometry(t, State.hover(np.zeros(3), 0.0))
        fuzz_imu = _imu_msg(t + off, fault, frame, x)
        fuzz_odom = _odom_msg(t + off, fault, frame, x)
        for imu in (real_imu, fuzz_imu):
            try:
                s = inputs.take(lambda m=imu: inputs.check_imu(m, SIM_IMU, truth=True),
                                gates[SIM_IMU])
                got = st.imu_step(s.stamp, s.gyro, s.accel)
            except InputError:
                continue
            if got is not None:  # the controllers' check of /imu/data
                inputs.check_imu(convert.imu_msg(got))
                out += 1
        for odom in (real_odom, fuzz_odom):
            try:
                t_o = inputs.take(lambda m=odom: inputs.check_odometry(m), gates[SIM_ODOM],
                                  lambda v: v)
                got = st.mocap_step(t_o, convert.state_from_odometry(odom))
            except InputError:
                continue
            for m in got:  # the controllers' check of /mocap/pose
                inputs.check_mocap(convert.mocap_msg(m))
                out += 1
    assert out > 0


#: every subscribed topic of every chain node and the test that fuzzes it
COVERED = {
    ("cascade_controller", IMU_DATA): test_fuzz_cascade_imu,
    ("cascade_controller", MOCAP_POSE): test_fuzz_cascade_mocap,
    ("cascade_controller", MIXER_SATURATION): test_fuzz_cascade_saturation,
    ("cascade_controller", SETPOINT_POSE): test_fuzz_cascade_setpoints,
    ("cascade_controller", SIM_ODOM): test_fuzz_sensor_emulator_truth,  # use_ground_truth
    ("rate_controller", IMU_DATA): test_fuzz_rate_imu,
    ("rate_controller", VEHICLE_RATES_SETPOINT): test_fuzz_rate_setpoint,
    ("rate_controller", MIXER_SATURATION): test_fuzz_rate_saturation,
    ("rate_controller", THRUST_SETPOINT): test_fuzz_rate_split_setpoints_and_clock,
    ("rate_controller", RATE_SETPOINT): test_fuzz_rate_split_setpoints_and_clock,
    ("rate_controller", CLOCK): test_fuzz_rate_split_setpoints_and_clock,
    ("attitude_altitude_controller", IMU_DATA): test_fuzz_attitude_altitude_imu_and_saturation,
    ("attitude_altitude_controller", MIXER_SATURATION):
        test_fuzz_attitude_altitude_imu_and_saturation,
    ("attitude_altitude_controller", MOCAP_POSE):
        test_fuzz_attitude_altitude_mocap_and_references,
    ("attitude_altitude_controller", SETPOINT_ATTITUDE):
        test_fuzz_attitude_altitude_mocap_and_references,
    ("attitude_altitude_controller", SETPOINT_POSE):
        test_fuzz_attitude_altitude_position_loop_setpoints,
    ("mixer", WRENCH_DEMAND): test_fuzz_mixer_demand,
    ("dynamics_sim", MOTORS_COMMAND): test_fuzz_simulator_commands_and_disturbances,
    ("dynamics_sim", SIM_DISTURBANCE): test_fuzz_simulator_commands_and_disturbances,
    ("sensor_emulator", SIM_IMU): test_fuzz_sensor_emulator_truth,
    ("sensor_emulator", SIM_ODOM): test_fuzz_sensor_emulator_truth,
}


def test_every_subscribed_topic_of_the_chain_is_fuzzed():
    """The topic table's subscribers (and the optional inputs: q_X, the split setpoints,
    /clock, ground truth, the position loop's setpoints) all have a fuzz test above."""
    from quad_control.topics import TOPICS

    for t in TOPICS:
        for node in t.subscribers:
            assert (node, t.name) in COVERED, (node, t.name)
        for alt in t.alternatives:
            assert any(tp == alt for _, tp in COVERED), alt


def test_at_least_10000_messages_per_topic():
    assert BATCH * EXAMPLES >= 10_000
