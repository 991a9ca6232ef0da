"""The in-process closed loop: the same core objects as the ROS pipeline, in one process.

Per physics step k (time t_k = k dt):

1. the sensor models sample the true state (mo-cap and IMU, with noise, latency, dropouts);
2. on a control tick (the IMU grid): the estimator fuses the latest samples, the cascade (every
   n-th tick) computes T_c^d and omega^d from the estimate and the setpoint in force, the rate
   controller computes tau_c^d; y_c = (T_c^d + v_y,T, tau_c^d + v_y,tau) goes to the mixer,
   which returns the rotor commands (held, zero-order) and q_X; an anti-windup filter, if the
   variant has one, turns q_X into v_x (injected into the controller states) and its next v_y;
3. the dynamics advance one step with the held commands and the scenario's disturbance.

The controllers never see the true state: only sensor samples. See
:mod:`quad_control.loop.stages` for the timing model.

The ROS pipeline in lockstep executes the same sequence, message by message.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from quad_control.cascade import Cascade, CascadeParams
from quad_control.estimation import EstimatorParams
from quad_control.loop.scenario import Scenario
from quad_control.mixer import make_mixer
from quad_control.params import default_params
from quad_control.rate import make_rate_controller
from quad_control.validation import InputError, check_divides
from quad_sim.airframe import Airframe, load_airframe
from quad_sim.dynamics import QuadrotorDynamics, State
from quad_sim.rotation import yaw_from_quat
from quad_sim.sensors import ImuParams, MocapParams


class AntiWindup(Protocol):
    """Runtime AW filter interface, paper 000 (17): x_aw+ = B_aw q_X, v = [0; I] x_aw + D_aw q_X."""

    def output(self) -> np.ndarray:
        """v_y (4,) = x_aw: added to (T_c^d, tau_c^d) of the current sample [N, N m]."""
        ...

    def update(self, q_x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Consume q_X of this sample; return (v_x,pos (6,), v_x,att (6,)) and advance x_aw."""
        ...


@dataclass
class LoopConfig:
    """Everything the loop needs besides the scenario."""

    airframe: Airframe
    cascade: CascadeParams
    rate_type: str
    rate_params: dict
    rate_hz: float
    mixer: str
    mocap: MocapParams = field(default_factory=MocapParams)
    imu: ImuParams = field(default_factory=ImuParams)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    physics_rate_hz: float = 1000.0
    variant: str = "baseline"
    node_params: dict = field(default_factory=dict)  # the per-node parameters it came from
    #: the simulated vehicle if it differs from ``airframe`` (what the controllers, the mixer
    #: and an AW design assume); used by ``quad montecarlo`` to perturb the plant only
    plant_airframe: Airframe | None = None

    @property
    def aw_design(self) -> str:
        """The anti-windup design of this run ('' for none), as the nodes receive it."""
        a = str(self.node_params.get("cascade_controller", {}).get("aw_design", "") or "")
        b = str(self.node_params.get("rate_controller", {}).get("aw_design", "") or "")
        if a != b:
            raise InputError(f"aw_design: cascade_controller has {a!r}, rate_controller {b!r}; "
                             "both slices of the filter must come from one design")
        return a

    def make_aw(self, node_name: str) -> AntiWindup | None:
        """The AW filter slice holder for ``node_name`` (a fresh filter), or None."""
        if not self.aw_design:
            return None
        from quad_control.aw.design_io import filter_for_node

        return filter_for_node(self.aw_design, node_name, self.node_params[node_name])


#: The parameter files the in-process loop reads (the nodes read the same ones).
NODE_PARAM_FILES = ("dynamics_sim", "sensor_emulator", "cascade_controller", "rate_controller",
                    "mixer")


def _sub(params: dict, prefix: str) -> dict:
    n = len(prefix) + 1
    return {k[n:]: v for k, v in params.items() if k.startswith(prefix + ".")}


def _tuple3(d: dict, key: str) -> None:
    if key in d:
        d[key] = tuple(float(x) for x in d[key])


def sensor_params(p: dict) -> tuple[MocapParams, ImuParams]:
    """Mo-cap and IMU parameters from the ``sensor_emulator`` parameters."""
    m = _sub(p, "mocap")
    i = _sub(p, "imu")
    for k in ("gyro_bias", "accel_bias"):
        _tuple3(i, k)
    try:
        return MocapParams(**m), ImuParams(**i)
    except TypeError as exc:
        raise InputError(f"sensor_emulator: {exc}") from None


def estimator_params(p: dict, gravity: float) -> EstimatorParams:
    """Estimator parameters from the ``cascade_controller`` parameters (``estimator.*``).

    Stamp snapping is off (``time_step = 0``): stamps reach the estimator through the same
    nanosecond round trip in both paths (:func:`quad_control.loop.stages.canonical_time`)."""
    e = _sub(p, "estimator")
    for k in ("gyro_bias", "accel_bias"):
        _tuple3(e, k)
    try:
        return EstimatorParams(**e, time_step=0.0, gravity=gravity)
    except TypeError as exc:
        raise InputError(f"cascade_controller.estimator: {exc}") from None


def node_parameters(scenario: Scenario, variant: str = "baseline",
                    overrides: dict | None = None) -> dict[str, dict]:
    """The flat parameter set of every node for one run: the shipped ``config/<node>.yaml``,
    then the variant's overrides, the scenario's ``params`` and ``overrides``; the scenario also
    fixes the airframe, rates, duration, initial pose and sensor seeds. The in-process loop and
    the ROS pipeline are both built from this one mapping."""
    from quad_control.loop.stages import disturbances_to_flat, setpoints_to_flat
    from quad_control.loop.variants import variant_overrides

    node_params = {n: default_params(n) for n in NODE_PARAM_FILES}
    for node, values in scenario.params.items():
        for k in values or {}:
            if (node, k) in SCENARIO_FIXED:
                raise InputError(f"params.{node}.{k}: set by the scenario "
                                 f"({SCENARIO_FIXED[node, k]}), not here; the value would be "
                                 "overwritten")
    for src in (variant_overrides(variant), scenario.params, overrides or {}):
        for node, values in src.items():
            if node not in node_params:
                raise InputError(f"params: unknown node {node!r}, allowed {sorted(node_params)}")
            for k, v in (values or {}).items():
                if k not in node_params[node]:
                    raise InputError(f"params.{node}: unknown parameter {k!r}, allowed "
                                     f"{sorted(node_params[node])}")
                node_params[node][k] = v
    for n in ("cascade_controller", "rate_controller", "mixer", "dynamics_sim"):
        node_params[n]["airframe"] = scenario.airframe
    se = node_params["sensor_emulator"]
    se["physics_rate_hz"] = scenario.physics_rate_hz
    se["mocap.seed"] = 2 * scenario.seed + 1
    se["imu.seed"] = 2 * scenario.seed + 2
    ds = node_params["dynamics_sim"]
    ds["physics_rate_hz"] = scenario.physics_rate_hz
    ds["control_rate_hz"] = float(se["imu.rate_hz"])
    ds["duration_s"] = scenario.duration
    ds["initial_position"] = [float(x) for x in scenario.initial_position]
    ds["initial_yaw_deg"] = math.degrees(scenario.initial_yaw)
    ds["disturbances"] = disturbances_to_flat(scenario)
    node_params["cascade_controller"]["imu_rate_hz"] = float(se["imu.rate_hz"])
    node_params["rate_controller"]["setpoint_rate_hz"] = float(
        node_params["cascade_controller"]["rate_hz"])
    node_params["cascade_controller"]["setpoints"] = setpoints_to_flat(scenario)
    # realtime simulator: the chain samples and holds instead of pairing in order
    sync = "latest" if ds.get("mode") == "realtime" else "lockstep"
    for n in SYNC_NODES:
        node_params[n]["sync"] = sync
    return node_params


#: nodes with a ``sync`` parameter (lockstep or latest), set from ``dynamics_sim.mode``
SYNC_NODES = ("sensor_emulator", "cascade_controller", "rate_controller", "mixer")
#: (node, parameter) -> the scenario field that sets it (a scenario's ``params`` may not)
SCENARIO_FIXED = {
    **{(n, "airframe"): "airframe" for n in ("cascade_controller", "rate_controller", "mixer",
                                             "dynamics_sim")},
    ("sensor_emulator", "physics_rate_hz"): "physics_rate_hz",
    ("sensor_emulator", "mocap.seed"): "seed",
    ("sensor_emulator", "imu.seed"): "seed",
    ("dynamics_sim", "physics_rate_hz"): "physics_rate_hz",
    ("dynamics_sim", "control_rate_hz"): "params.sensor_emulator.imu.rate_hz",
    ("dynamics_sim", "duration_s"): "duration_s",
    ("dynamics_sim", "initial_position"): "initial.position_m",
    ("dynamics_sim", "initial_yaw_deg"): "initial.yaw_deg",
    ("dynamics_sim", "disturbances"): "disturbances",
    ("cascade_controller", "imu_rate_hz"): "params.sensor_emulator.imu.rate_hz",
    ("rate_controller", "setpoint_rate_hz"): "params.cascade_controller.rate_hz",
    ("cascade_controller", "setpoints"): "setpoints",
    **{(n, "sync"): "dynamics_sim.mode" for n in SYNC_NODES},
}


def build_config(scenario: Scenario, variant: str = "baseline",
                 overrides: dict | None = None) -> LoopConfig:
    """The in-process configuration of :func:`node_parameters`."""
    from quad_control.loop.variants import check_variant

    check_variant(variant)
    node_params = node_parameters(scenario, variant, overrides)
    airframe = load_airframe(scenario.airframe)
    cp = node_params["cascade_controller"]
    rp = node_params["rate_controller"]
    mocap, imu = sensor_params(node_params["sensor_emulator"])
    return LoopConfig(
        airframe=airframe,
        cascade=CascadeParams.from_params(cp),
        rate_type=str(rp["type"]),
        rate_params=_sub(rp, str(rp["type"])),
        rate_hz=float(rp["rate_hz"]),
        mixer=str(node_params["mixer"]["strategy"]),
        mocap=mocap,
        imu=imu,
        estimator=estimator_params(cp, airframe.gravity),
        physics_rate_hz=scenario.physics_rate_hz,
        variant=variant,
        node_params=node_params,
    )


@dataclass
class Trajectory:
    """Logged signals, one row per rate-loop tick. Units SI; quaternions (x, y, z, w)."""

    variant: str
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray
    angular_velocity: np.ndarray
    yaw: np.ndarray
    position_sp: np.ndarray
    yaw_sp: np.ndarray
    demand: np.ndarray  # y_c sent to the mixer (4,)
    thrust_cmd: np.ndarray  # rotor commands [N]
    thrust_actual: np.ndarray  # rotor thrusts after the motor lag [N]
    q_x: np.ndarray
    saturated: np.ndarray  # bool per tick: any rotor at a bound
    thrust_max: np.ndarray
    step_time: float = 0.0


class ClosedLoop:
    """Runs one scenario with one configuration, composing the stages of
    :mod:`quad_control.loop.stages` exactly as the ROS nodes do."""

    def __init__(self, config: LoopConfig) -> None:
        self.config = config
        self.dt = 1.0 / config.physics_rate_hz
        self.n_tick = self._ratio(config.physics_rate_hz, config.rate_hz, "rate_controller")
        if abs(config.imu.rate_hz - config.rate_hz) > 1e-9:
            raise InputError(f"imu.rate_hz {config.imu.rate_hz} must equal rate_controller."
                             f"rate_hz {config.rate_hz}: the IMU sample is the control tick")
        self.every = check_divides("cascade_controller.rate_hz", config.cascade.rate_hz,
                                   config.rate_hz, "rate_controller.rate_hz")
        if config.aw_design and self.every != 1:
            raise InputError("an AW variant needs the cascade and rate loop at one sampling time")

    def truth_every(self, scenario: Scenario) -> int:
        """Physics steps between truth samples (``/sim/odom``, dynamics_sim.truth_rate_hz);
        every mo-cap sample instant must lie on that grid, as in the pipeline where the mo-cap
        sees only those (the IMU samples ``/sim/imu``, published at every control tick)."""
        c = self.config
        rate = float(c.node_params.get("dynamics_sim", {}).get("truth_rate_hz", c.physics_rate_hz))
        n = self._ratio(c.physics_rate_hz, rate, "dynamics_sim.truth_rate")
        check_divides("mocap.rate_hz (its samples must lie on the truth grid)", c.mocap.rate_hz,
                      rate, "dynamics_sim.truth_rate_hz")
        return n

    @staticmethod
    def _ratio(physics: float, rate: float, name: str) -> int:
        return check_divides(f"{name}.rate_hz", rate, physics, "physics_rate_hz")

    def build_stages(self, scenario: Scenario):
        """Fresh stage objects for one run (the same classes the nodes instantiate)."""
        from quad_control.loop.stages import (
            CascadeStage,
            RateStage,
            SensorStage,
            SetpointSchedule,
            WrenchSchedule,
        )

        c = self.config
        af = c.airframe
        sensors = SensorStage(c.mocap, c.imu, self.dt)
        aw_c = c.make_aw("cascade_controller")
        aw_r = c.make_aw("rate_controller")
        cp = c.node_params.get("cascade_controller", {})
        schedule = (SetpointSchedule.from_flat(cp["setpoints"]) if cp.get("setpoints")
                    else SetpointSchedule.from_scenario(scenario))
        cascade = CascadeStage(Cascade(c.cascade, af), c.estimator, self.every, aw_c, schedule)
        rate = RateStage(make_rate_controller(c.rate_type, c.rate_params, 1.0 / c.rate_hz,
                                              airframe=af), aw_r)
        ds = c.node_params.get("dynamics_sim", {})
        wrench = (WrenchSchedule.from_flat(ds["disturbances"]) if ds.get("disturbances")
                  else WrenchSchedule.from_scenario(scenario))
        return sensors, cascade, rate, make_mixer(c.mixer, af), wrench

    def run(self, scenario: Scenario) -> Trajectory:
        af = self.config.airframe
        plant = self.config.plant_airframe or af
        dyn = QuadrotorDynamics(plant, self.dt,
                                State.hover(scenario.initial_position, scenario.initial_yaw))
        sensors, cascade, rate, mixer, wrench = self.build_stages(scenario)
        n_steps = round(scenario.duration / self.dt)
        n_truth = self.truth_every(scenario)
        log = {k: [] for k in ("t", "p", "v", "q", "w", "psp", "ysp", "yc", "cmd", "act", "qx",
                               "sat")}
        has_dist = bool(scenario.disturbances)
        mocap_fifo: deque = deque()
        for k in range(n_steps + 1):
            t = k * self.dt
            imu = None
            tick, truth = k % self.n_tick == 0, k % n_truth == 0
            if tick or truth:
                st = dyn.state
                if tick:  # /sim/imu, as the simulator publishes it
                    imu = sensors.imu_step(t, st.angular_velocity,
                                           dyn.linear_acceleration_body())
                if truth:  # /sim/odom
                    mocap_fifo.extend(sensors.mocap_step(t, st))
            if imu is not None:  # a control tick: the n-th IMU with the n-th mo-cap message
                cmd = cascade.on_tick(imu, mocap_fifo.popleft())
                demand = rate.on_tick(imu, cmd)
                alloc = mixer.allocate(demand.values)
                cascade.on_saturation(alloc.q_x)
                rate.on_saturation(alloc.q_x)
                dyn.set_motor_commands(alloc.thrusts)
                sp = cascade.setpoints.at(imu.stamp)
                log["t"].append(t)
                log["p"].append(st.position)
                log["v"].append(st.velocity)
                log["q"].append(st.quaternion)
                log["w"].append(st.angular_velocity)
                log["psp"].append(sp[0] if sp else st.position)
                log["ysp"].append(sp[1] if sp else 0.0)
                log["yc"].append(demand.values)
                log["cmd"].append(alloc.thrusts)
                log["act"].append(dyn.motor_thrusts)
                log["qx"].append(alloc.q_x)
                log["sat"].append(alloc.any_saturated)
            if k == n_steps:
                break
            if has_dist:
                dyn.set_disturbance(*wrench.at(t))
            dyn.step()
        q = np.array(log["q"])
        return Trajectory(
            variant=self.config.variant,
            t=np.array(log["t"]),
            position=np.array(log["p"]),
            velocity=np.array(log["v"]),
            quaternion=q,
            angular_velocity=np.array(log["w"]),
            yaw=np.unwrap(np.array([yaw_from_quat(qq) for qq in q])),
            position_sp=np.array(log["psp"]),
            yaw_sp=np.array(log["ysp"]),
            demand=np.array(log["yc"]),
            thrust_cmd=np.array(log["cmd"]),
            thrust_actual=np.array(log["act"]),
            q_x=np.array(log["qx"]),
            saturated=np.array(log["sat"], dtype=bool),
            thrust_max=af.thrust_max,
            step_time=scenario.step_time,
        )


def run_inprocess(scenario: Scenario, variant: str = "baseline",
                  overrides: dict | None = None) -> Trajectory:
    """Build the configuration for ``variant`` and run the scenario in one process."""
    return ClosedLoop(build_config(scenario, variant, overrides)).run(scenario)


__all__ = ["AntiWindup", "ClosedLoop", "LoopConfig", "Trajectory", "build_config",
           "run_inprocess"]
