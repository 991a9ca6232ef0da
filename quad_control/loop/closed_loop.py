"""The in-process closed loop: the same core objects as the ROS pipeline, in one process.

Per physics step k (time t_k = k dt):

1. on a cascade tick: the cascade reads the vehicle state and the setpoint in force at t_k and
   computes T_c^d and omega^d;
2. on a rate tick: the rate controller computes tau_c^d; y_c = (T_c^d + v_y,T, tau_c^d + v_y,tau)
   goes to the mixer, which returns the rotor commands (held, zero-order) and q_X; an
   anti-windup filter, if the variant has one, turns q_X into v_x (injected into the controller
   states) and its next v_y;
3. the dynamics advance one step with the held commands and the scenario's disturbance.

The ROS pipeline in lockstep executes the same sequence, message by message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from quad_control.cascade import Cascade, CascadeParams
from quad_control.loop.scenario import Scenario
from quad_control.mixer import make_mixer
from quad_control.params import default_params
from quad_control.rate import make_rate_controller
from quad_control.validation import InputError
from quad_sim.airframe import Airframe, load_airframe
from quad_sim.dynamics import QuadrotorDynamics, State
from quad_sim.rotation import yaw_from_quat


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
    physics_rate_hz: float = 1000.0
    variant: str = "baseline"
    aw_factory: object | None = None  # callable () -> AntiWindup, set by AW variants
    extra: dict = field(default_factory=dict)


def _sub(params: dict, prefix: str) -> dict:
    n = len(prefix) + 1
    return {k[n:]: v for k, v in params.items() if k.startswith(prefix + ".")}


def build_config(scenario: Scenario, variant: str = "baseline",
                 overrides: dict | None = None) -> LoopConfig:
    """Load the shipped node parameter files, apply the scenario's and the variant's overrides."""
    from quad_control.loop.variants import apply_variant

    node_params = {n: default_params(n) for n in ("cascade_controller", "rate_controller", "mixer")}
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
    cfg = LoopConfig(
        airframe=airframe,
        cascade=CascadeParams.from_params(cp),
        rate_type=str(rp["type"]),
        rate_params=_sub(rp, str(rp["type"])),
        rate_hz=float(rp["rate_hz"]),
        mixer=str(node_params["mixer"]["strategy"]),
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
    """Runs one scenario with one configuration."""

    def __init__(self, config: LoopConfig) -> None:
        self.config = config
        af = config.airframe
        self.dt = 1.0 / config.physics_rate_hz
        self.n_cascade = self._ratio(config.physics_rate_hz, config.cascade.rate_hz, "cascade")
        self.n_rate = self._ratio(config.physics_rate_hz, config.rate_hz, "rate_controller")
        if self.n_cascade % self.n_rate:
            raise InputError(f"cascade rate {config.cascade.rate_hz} Hz must divide the rate-loop "
                             f"rate {config.rate_hz} Hz")
        self.cascade = Cascade(config.cascade, af)
        self.rate = make_rate_controller(config.rate_type, config.rate_params, 1.0 / config.rate_hz,
                                         airframe=af)
        self.mixer = make_mixer(config.mixer, af)
        self.aw = config.aw_factory() if config.aw_factory is not None else None
        if self.aw is not None and self.n_cascade != self.n_rate:
            raise InputError("an AW variant needs the cascade and rate loop at one sampling time")

    @staticmethod
    def _ratio(physics: float, rate: float, name: str) -> int:
        r = physics / rate
        n = round(r)
        if n < 1 or abs(r - n) > 1e-9:
            raise InputError(f"{name}.rate_hz: {rate} must divide physics_rate_hz {physics}")
        return n

    def run(self, scenario: Scenario) -> Trajectory:
        af = self.config.airframe
        dyn = QuadrotorDynamics(af, self.dt,
                                State.hover(scenario.initial_position, scenario.initial_yaw))
        n_steps = round(scenario.duration / self.dt)
        n_log = n_steps // self.n_rate + 1
        log = {k: [] for k in ("t", "p", "v", "q", "w", "psp", "ysp", "yc", "cmd", "act", "qx",
                               "sat")}
        thrust = af.mass * af.gravity
        rate_sp = np.zeros(3)
        v_y = np.zeros(4)
        for k in range(n_steps + 1):
            t = k * self.dt
            if k % self.n_rate == 0:
                st = dyn.state
                sp = scenario.setpoint_at(t)
                if k % self.n_cascade == 0:
                    out = self.cascade.update(st.position, st.velocity, st.quaternion,
                                              sp.position, sp.yaw)
                    thrust, rate_sp = out.thrust, out.rate_sp
                tau = self.rate.update(rate_sp, st.angular_velocity)
                if self.aw is not None:
                    v_y = self.aw.output()
                y_c = np.array([thrust, tau[0], tau[1], tau[2]]) + v_y
                alloc = self.mixer.allocate(y_c)
                if self.aw is not None:
                    vx_pos, vx_att = self.aw.update(alloc.q_x)
                    self.cascade.inject(vx_pos)
                    self.rate.inject(vx_att)
                dyn.set_motor_commands(alloc.thrusts)
                log["t"].append(t)
                log["p"].append(st.position)
                log["v"].append(st.velocity)
                log["q"].append(st.quaternion)
                log["w"].append(st.angular_velocity)
                log["psp"].append(sp.position)
                log["ysp"].append(sp.yaw)
                log["yc"].append(y_c)
                log["cmd"].append(alloc.thrusts)
                log["act"].append(dyn.motor_thrusts)
                log["qx"].append(alloc.q_x)
                log["sat"].append(alloc.any_saturated)
            if k == n_steps:
                break
            if scenario.disturbances:
                dyn.set_disturbance(*scenario.disturbance_at(t))
            dyn.step()
        assert len(log["t"]) == n_log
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


__all__ = ["AntiWindup", "ClosedLoop", "LoopConfig", "Trajectory", "build_config", "math",
           "run_inprocess"]
