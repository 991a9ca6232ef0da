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

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from quad_control.cascade import Cascade, CascadeParams
from quad_control.estimation import EstimatorParams
from quad_control.loop.scenario import Scenario
from quad_control.mixer import make_mixer
from quad_control.params import default_params
from quad_control.rate import make_rate_controller
from quad_control.validation import InputError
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
    aw_factory: object | None = None  # callable () -> AntiWindup, set by AW variants
    extra: dict = field(default_factory=dict)


#: The parameter files the in-process loop reads (the nodes read the same ones).
NODE_PARAM_FILES = ("cascade_controller", "rate_controller", "mixer", "sensor_emulator")


def _sub(params: dict, prefix: str) -> dict:
    n = len(prefix) + 1
    return {k[n:]: v for k, v in params.items() if k.startswith(prefix + ".")}


def _tuple3(d: dict, key: str) -> None:
    if key in d:
        d[key] = tuple(float(x) for x in d[key])


def sensor_params(p: dict, seed: int | None = None) -> tuple[MocapParams, ImuParams]:
    """Mo-cap and IMU parameters from the ``sensor_emulator`` parameters; a scenario seed
    (if given) sets mocap.seed = 2 seed + 1 and imu.seed = 2 seed + 2."""
    m = _sub(p, "mocap")
    i = _sub(p, "imu")
    for k in ("gyro_bias", "accel_bias"):
        _tuple3(i, k)
    if seed is not None:
        m["seed"] = 2 * seed + 1
        i["seed"] = 2 * seed + 2
    try:
        return MocapParams(**m), ImuParams(**i)
    except TypeError as exc:
        raise InputError(f"sensor_emulator: {exc}") from None


def estimator_params(p: dict, physics_rate_hz: float, gravity: float) -> EstimatorParams:
    """Estimator parameters from the ``cascade_controller`` parameters (``estimator.*``)."""
    e = _sub(p, "estimator")
    for k in ("gyro_bias", "accel_bias"):
        _tuple3(e, k)
    try:
        return EstimatorParams(**e, time_step=1.0 / physics_rate_hz, gravity=gravity)
    except TypeError as exc:
        raise InputError(f"cascade_controller.estimator: {exc}") from None


def build_config(scenario: Scenario, variant: str = "baseline",
                 overrides: dict | None = None) -> LoopConfig:
    """Load the shipped node parameter files, apply the scenario's and the variant's overrides."""
    from quad_control.loop.variants import apply_variant

    node_params = {n: default_params(n) for n in NODE_PARAM_FILES}
    for src in (scenario.params, overrides or {}):
        for node, values in src.items():
            if node not in node_params:
                raise InputError(f"params: unknown node {node!r}, allowed {sorted(node_params)}")
            for k, v in (values or {}).items():
                if k not in node_params[node]:
                    raise InputError(f"params.{node}: unknown parameter {k!r}, allowed "
                                     f"{sorted(node_params[node])}")
                node_params[node][k] = v
    airframe = load_airframe(scenario.airframe)
    cp = node_params["cascade_controller"]
    rp = node_params["rate_controller"]
    sp = node_params["sensor_emulator"]
    mocap, imu = sensor_params(sp, scenario.seed)
    cfg = LoopConfig(
        airframe=airframe,
        cascade=CascadeParams.from_params(cp),
        rate_type=str(rp["type"]),
        rate_params=_sub(rp, str(rp["type"])),
        rate_hz=float(rp["rate_hz"]),
        mixer=str(node_params["mixer"]["strategy"]),
        mocap=mocap,
        imu=imu,
        estimator=estimator_params(cp, scenario.physics_rate_hz, airframe.gravity),
        physics_rate_hz=scenario.physics_rate_hz,
        variant=variant,
    )
    return apply_variant(cfg, variant)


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
        r = config.rate_hz / config.cascade.rate_hz
        self.every = round(r)
        if self.every < 1 or abs(r - self.every) > 1e-9:
            raise InputError(f"cascade_controller.rate_hz {config.cascade.rate_hz} must divide "
                             f"rate_controller.rate_hz {config.rate_hz}")
        if config.aw_factory is not None and self.every != 1:
            raise InputError("an AW variant needs the cascade and rate loop at one sampling time")

    @staticmethod
    def _ratio(physics: float, rate: float, name: str) -> int:
        r = physics / rate
        n = round(r)
        if n < 1 or abs(r - n) > 1e-9:
            raise InputError(f"{name}.rate_hz: {rate} must divide physics_rate_hz {physics}")
        return n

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
        aw_c = c.aw_factory() if c.aw_factory is not None else None
        aw_r = c.aw_factory() if c.aw_factory is not None else None
        cascade = CascadeStage(Cascade(c.cascade, af), c.estimator, self.every, aw_c,
                               SetpointSchedule.from_scenario(scenario))
        rate = RateStage(make_rate_controller(c.rate_type, c.rate_params, 1.0 / c.rate_hz,
                                              airframe=af), aw_r)
        return sensors, cascade, rate, make_mixer(c.mixer, af), WrenchSchedule.from_scenario(
            scenario)

    def run(self, scenario: Scenario) -> Trajectory:
        af = self.config.airframe
        dyn = QuadrotorDynamics(af, self.dt,
                                State.hover(scenario.initial_position, scenario.initial_yaw))
        sensors, cascade, rate, mixer, wrench = self.build_stages(scenario)
        n_steps = round(scenario.duration / self.dt)
        log = {k: [] for k in ("t", "p", "v", "q", "w", "psp", "ysp", "yc", "cmd", "act", "qx",
                               "sat")}
        has_dist = bool(scenario.disturbances)
        for k in range(n_steps + 1):
            t = k * self.dt
            if sensors.step(t, lambda: (dyn.state, dyn.linear_acceleration_body())):
                st = dyn.state
                imu, mocap = sensors.latest()
                cmd = cascade.on_tick(imu, mocap)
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
