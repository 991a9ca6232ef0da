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

from collections import deque

import numpy as np

from quad_control.analysis.trajectory import Trajectory
from quad_control.cascade import Cascade
from quad_control.failsafe import MocapFailsafe
from quad_control.ident.multisine import Excitation
from quad_control.loop.configuration import LoopConfig, build_config
from quad_control.loop.scenario import Scenario
from quad_control.loop.stages import (
    CascadeStage,
    PlantStage,
    RateStage,
    SensorStage,
    SetpointSchedule,
    TruthSample,
    WrenchSchedule,
)
from quad_control.mixer import make_mixer
from quad_control.rate import make_rate_controller
from quad_sim.dynamics import State
from quad_sim.rotation import yaw_from_quat
from quad_sim.validation import InputError, check_divides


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
        c = self.config
        af = c.airframe
        sensors = SensorStage(c.mocap, c.imu, self.dt)
        aw_c = c.make_aw("cascade_controller")
        aw_r = c.make_aw("rate_controller")
        cp = c.node_params.get("cascade_controller", {})
        schedule = (SetpointSchedule.from_flat(cp["setpoints"]) if cp.get("setpoints")
                    else SetpointSchedule.from_scenario(scenario))
        cascade = CascadeStage(Cascade(c.cascade, af), c.estimator, self.every, aw_c, schedule,
                               MocapFailsafe.from_params(cp))
        rate = RateStage(make_rate_controller(c.rate_type, c.rate_params, 1.0 / c.rate_hz,
                                              airframe=af, needs_injection=aw_r is not None),
                         aw_r, Excitation.from_params(c.node_params.get("rate_controller", {})))
        ds = c.node_params.get("dynamics_sim", {})
        wrench = (WrenchSchedule.from_flat(ds["disturbances"]) if ds.get("disturbances")
                  else WrenchSchedule.from_scenario(scenario))
        return sensors, cascade, rate, make_mixer(c.mixer, af), wrench

    def run(self, scenario: Scenario) -> Trajectory:
        af = self.config.airframe
        sensors, cascade, rate, mixer, wrench = self.build_stages(scenario)
        plant = PlantStage(self.config.plant_airframe or af, self.dt, self.n_tick,
                           self.truth_every(scenario),
                           State.hover(scenario.initial_position, scenario.initial_yaw), wrench)
        n_rotors = af.n_rotors
        log = {k: [] for k in ("t", "p", "v", "q", "w", "psp", "ysp", "yc", "cmd", "act", "qx",
                               "sat")}
        # the appends of the log, bound once (the hot loop below calls them every tick)
        lt, lp, lv, lq, lw, lpsp, lysp, lyc, lcmd, lact, lqx, lsat = (
            log[k].append for k in ("t", "p", "v", "q", "w", "psp", "ysp", "yc", "cmd", "act",
                                    "qx", "sat"))
        mocap_fifo: deque = deque()
        ticks: deque = deque()  # (truth, /imu/data) of the ticks not yet controlled

        def on_truth(s: TruthSample) -> None:  # what the sensor emulator does with the truth
            if s.tick:  # /sim/imu
                ticks.append((s, sensors.imu_step(s.t, s.state.angular_velocity,
                                                  s.specific_force)))
            if s.truth:  # /sim/odom
                mocap_fifo.extend(sensors.mocap_step(s.t, s.state))

        on_truth(plant.sample())
        last_controls = af.hover_controls
        while True:
            s, imu = ticks.popleft()
            st = s.state
            # a control tick: the n-th IMU with the n-th mo-cap message
            cmd = cascade.on_tick(imu, mocap_fifo.popleft())
            demand = rate.on_tick(imu, cmd)
            # linearised about the previous command (the node does the same)
            alloc = mixer.allocate(demand.wrench, last_controls)
            last_controls = alloc.controls
            cascade.on_saturation(alloc.q_x)
            rate.on_saturation(alloc.q_x)
            plant.apply(alloc.controls)
            sp = cascade.setpoints.at(imu.stamp)
            lt(s.t)
            lp(st.position)
            lv(st.velocity)
            lq(st.quaternion)
            lw(st.angular_velocity)
            lpsp(sp[0] if sp else st.position)
            lysp(sp[1] if sp else 0.0)
            lyc(demand.y_c)
            lcmd(alloc.controls[:n_rotors])
            lact(plant.dyn.motor_thrusts)
            lqx(alloc.q_x[2:6])
            lsat(alloc.any_saturated)
            if plant.time >= scenario.duration - 1e-9:
                break
            plant.advance_tick(on_truth)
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


__all__ = ["ClosedLoop", "run_inprocess"]
