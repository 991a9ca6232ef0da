"""The in-process closed loop: the same core objects as the ROS pipeline, in one process, for
every controller stack.

Per physics step k (time t_k = k dt):

1. the sensor models sample the true state (mo-cap and IMU, with noise, latency, dropouts);
2. on a control tick (the IMU grid): the stack's stages (:mod:`quad_control.loop.stacks`: the
   estimator and the cascade and rate loop, or an attitude/altitude controller) turn the
   tick's IMU and mo-cap samples into the wrench demand; the mixer returns the actuator
   commands (held, zero-order) and q_X, which goes back to the stages (the AW filter's
   slices);
3. the dynamics advance one step with the held commands and the scenario's disturbance.

The controllers never see the true state: only sensor samples. See
:mod:`quad_control.loop.stages` for the timing model. The ROS pipeline in lockstep executes
the same sequence, message by message, from the same node parameters.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from quad_control.analysis.trajectory import Trajectory
from quad_control.loop import node_rules
from quad_control.loop.configuration import LoopConfig, build_config
from quad_control.loop.scenario import Scenario
from quad_control.loop.stacks import ControlStage, make_stack
from quad_control.loop.stages import PlantStage, SensorStage, TruthSample, WrenchSchedule
from quad_sim.dynamics import State
from quad_sim.rotation import quat_from_euler, yaw_from_quat
from quad_sim.validation import check_divides


class ClosedLoop:
    """Runs one scenario with one configuration, composing the stages its nodes run exactly
    as the ROS nodes do."""

    def __init__(self, config: LoopConfig) -> None:
        self.config = config
        self.dt = 1.0 / config.physics_rate_hz
        self.stack = make_stack(config.stack)
        self.stack.check(config.node_params)
        self.n_tick = self._ratio(config.physics_rate_hz, config.imu.rate_hz, "imu")

    def truth_every(self) -> int:
        """Physics steps between truth samples (``/sim/odom``, dynamics_sim.truth_rate_hz);
        every mo-cap sample instant must lie on that grid, as in the pipeline where the mo-cap
        sees only those (the IMU samples ``/sim/imu``, published at every control tick)."""
        c = self.config
        rate = c.truth_rate_hz
        n = self._ratio(c.physics_rate_hz, rate, "dynamics_sim.truth_rate")
        check_divides("mocap.rate_hz (its samples must lie on the truth grid)", c.mocap.rate_hz,
                      rate, "dynamics_sim.truth_rate_hz")
        return n

    @staticmethod
    def _ratio(physics: float, rate: float, name: str) -> int:
        return check_divides(f"{name}.rate_hz", rate, physics, "physics_rate_hz")

    def build_stages(self) -> tuple[SensorStage, ControlStage, object, WrenchSchedule]:
        """Fresh stage objects for one run (the same classes the nodes instantiate, from the
        same parameters): sensors, the stack's control stage, the mixer, the disturbances."""
        p = self.config.node_params
        sensors = SensorStage(self.config.mocap, self.config.imu, self.dt)
        control = self.stack.build(p)
        _, mixer = node_rules.mixer(p["mixer"])
        wrench = WrenchSchedule.from_flat(p["dynamics_sim"]["disturbances"])
        return sensors, control, mixer, wrench

    def run(self, scenario: Scenario) -> Trajectory:
        c = self.config
        af = c.airframe
        sensors, control, mixer, wrench = self.build_stages()
        ds = c.node_params["dynamics_sim"]
        ground = node_rules.ground_params(ds)
        plant = PlantStage(c.plant_airframe or af, self.dt, self.n_tick, self.truth_every(),
                           State.hover(scenario.initial_position, scenario.initial_yaw), wrench,
                           ground, bool(ds.get("ground.start_landed", False)))
        plant.stop_at_crash = ground is not None and bool(ds["ground.stop_at_crash"])
        flight = getattr(control, "flight", None)  # the stack's FlightManager (a ground)
        stages: list[str] = []  # per tick: the land detector's stage and the flight phase
        n_rotors = af.n_rotors
        keys = ("t", "p", "v", "q", "w", "psp", "ysp", "yc", "cmd", "act", "qx", "sat", "att",
                "new", "ref", "ep", "eq", "st", "gy", "ac", "rs", "rst", "ex")
        log: dict[str, list] = {k: [] for k in keys}
        # the appends of the log, bound once (the hot loop below calls them every tick)
        (lt, lp, lv, lq, lw, lpsp, lysp, lyc, lcmd, lact, lqx, lsat, latt, lnew, lref, lep,
         leq, lst, lgy, lac, lrs, lrst, lex) = (log[k].append for k in keys)
        mocap_fifo: deque = deque()
        ticks: deque = deque()  # (truth, /imu/data) of the ticks not yet controlled

        def on_truth(s: TruthSample) -> None:  # what the sensor emulator does with the truth
            s = s.bounded()  # as dynamics_sim publishes it
            if s.tick:  # /sim/imu
                ticks.append((s, sensors.imu_step(s.t, s.state.angular_velocity,
                                                  s.specific_force)))
            if s.truth:  # /sim/odom
                mocap_fifo.extend(sensors.mocap_step(s.t, s.state))

        on_truth(plant.sample())
        last_controls = af.hover_controls
        setpoints = scenario.command == "setpoints"
        nan3 = np.full(3, np.nan)
        while True:
            s, imu = ticks.popleft()
            st = s.state
            # a control tick: the n-th IMU with the n-th mo-cap message
            demand = control.on_tick(imu, mocap_fifo.popleft())
            # linearised about the previous command (the node does the same)
            alloc = mixer.allocate(demand.wrench, last_controls)
            last_controls = alloc.controls
            control.on_saturation(alloc.q_x)
            plant.apply(alloc.controls)
            sp = control.setpoint_at(imu.stamp)
            lt(s.t)
            lp(st.position)
            lv(st.velocity)
            lq(st.quaternion)
            lw(st.angular_velocity)
            if setpoints:
                lpsp(sp[0] if sp else st.position)
                lysp(sp[1] if sp else 0.0)
            else:
                lpsp(nan3)
                lysp(np.nan)
            lyc(demand.y_c)
            lcmd(alloc.controls[:n_rotors])
            lact(plant.dyn.motor_thrusts)
            lqx(alloc.q_x[2:6])
            lsat(alloc.any_saturated)
            latt(control.attitude_sp)
            lnew(control.attitude_sp_new)
            lref(control.reference)
            e = control.estimate
            lep(e.position)
            leq(e.quaternion)
            lst(demand.stamp)
            lgy(imu.gyro)
            lac(imu.accel)
            lrs(control.rate_sp)
            lrst(control.rate_sp_stamp)
            lex(control.excitation)
            if flight is not None:
                stages.append(f"{flight.detector.stage}/{flight.phase}")
            if plant.time >= scenario.duration - 1e-9 or plant.crashed:
                break
            plant.advance_tick(on_truth)
        q = np.array(log["q"])
        n = q.shape[0]
        ref = (np.array(log["ref"], float) if log["ref"] and log["ref"][0] is not None
               else None)
        if log["att"] and log["att"][0] is not None:
            att = np.array(log["att"], float)
        elif ref is not None:  # the attitude of an attitude/altitude reference
            att = np.array([quat_from_euler(*r[:3]) for r in ref]).reshape(n, 4)
        else:
            att = None
        return Trajectory(
            variant=c.variant,
            t=np.array(log["t"]),
            position=np.array(log["p"]),
            velocity=np.array(log["v"]),
            quaternion=q,
            angular_velocity=np.array(log["w"]),
            yaw=np.unwrap(np.array([yaw_from_quat(qq) for qq in q])),
            position_sp=np.array(log["psp"], float).reshape(n, 3),
            yaw_sp=np.array(log["ysp"], float),
            demand=np.array(log["yc"]),
            thrust_cmd=np.array(log["cmd"]),
            thrust_actual=np.array(log["act"]),
            q_x=np.array(log["qx"]),
            saturated=np.array(log["sat"], dtype=bool),
            thrust_max=af.thrust_max,
            step_time=scenario.step_time,
            stack=c.stack,
            attitude_sp=att,
            attitude_sp_new=np.array(log["new"], dtype=bool),
            reference=ref,
            estimate_position=np.array(log["ep"], float).reshape(n, 3),
            estimate_quaternion=np.array(log["eq"], float).reshape(n, 4),
            stamp=np.array(log["st"], float),
            imu_gyro=np.array(log["gy"], float).reshape(n, 3),
            imu_accel=np.array(log["ac"], float).reshape(n, 3),
            rate_sp=_rows(log["rs"], n),
            rate_sp_stamp=(np.array(log["rst"], float) if log["rst"][0] is not None
                           else None),
            excitation=_rows(log["ex"], n),
            land_stage=np.array(stages) if flight is not None else None,
            contact_events=tuple(plant.dyn.ground.events) if ground is not None else None,
            ground_height=ground.height_m if ground is not None else None,
        )


def _rows(values: list, n: int) -> np.ndarray | None:
    """(n, 3) of a per-tick log whose entries may be None (NaN rows), or None if all are."""
    if all(v is None for v in values):
        return None
    nan = np.full(3, np.nan)
    return np.array([nan if v is None else v for v in values], float).reshape(n, 3)


def run_inprocess(scenario: Scenario, variant: str = "baseline",
                  overrides: dict | None = None, plant_airframe=None) -> Trajectory:
    """Build the configuration for ``variant`` and run the scenario in one process
    (``plant_airframe``: the simulated vehicle when it differs from the one the controllers
    were made for, :attr:`~quad_control.loop.configuration.LoopConfig.plant_airframe`)."""
    cfg = build_config(scenario, variant, overrides)
    if plant_airframe is not None:
        cfg.plant_airframe = plant_airframe
    return ClosedLoop(cfg).run(scenario)


__all__ = ["ClosedLoop", "run_inprocess"]
