"""Paper 003's architecture as stage objects: the attitude/altitude controller on the sensor
samples, producing the mixer's wrench demand; and the in-process closed loop that composes it
with the same sensor, mixer and plant stages as paper 000's loop.

Chain per control tick (the IMU grid, as in :mod:`quad_control.loop.stages`): the estimator
(the cascade's mo-cap + IMU filter, :class:`quad_control.estimation.Estimator`) fuses the
tick's IMU and mo-cap samples; its attitude gives the ZYX Euler angles, the IMU gyro the body
rates, its position and velocity z and z_dot; the reference in force at the IMU stamp
(:class:`AttitudeSchedule`) and this estimate go to the controller, whose U = (U1, U2, U3, U4)
is the demand (force.z = U1 [N], torque = U2..U4 [N m]). The mixer, the plant and the sensors
are those of paper 000's loop, so the ``attitude_altitude_controller`` node reproduces this
loop bit for bit in lockstep.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from quad_control.attitude_altitude.base import (
    AttAltEstimate,
    AttAltReference,
    AttitudeAltitudeController,
)
from quad_control.estimation import Estimator, EstimatorParams
from quad_control.loop.stages import (
    Demand,
    ImuSample,
    MocapSample,
    PlantStage,
    SensorStage,
    TruthSample,
    WrenchSchedule,
    _Schedule,
    canonical_time,
    elapsed_periods,
    flat_groups,
)
from quad_control.mixer import make_mixer
from quad_sim.airframe import Airframe
from quad_sim.dynamics import State
from quad_sim.rotation import euler_from_quat, quat_from_euler
from quad_sim.sensors import ImuParams, MocapParams
from quad_sim.validation import InputError, check_divides, check_vector


@dataclass
class AttitudeSchedule(_Schedule):
    """Attitude (ZYX Euler angles [rad]) and altitude [m] references, each effective from its
    stamp [s] on. Refused (InputError naming the field and the bound): roll or pitch beyond
    +-60 deg, yaw beyond +-180 deg, altitude beyond +-1000 m, a non-finite value or stamp."""

    entries: list[tuple[np.ndarray, float]] = field(default_factory=list)

    def add(self, stamp: float, euler, z: float) -> bool:
        lim = math.radians(60.0)
        e = check_vector("reference.euler", euler, 3, -math.pi, math.pi)
        check_vector("reference.roll_pitch", e[:2], 2, -lim, lim)
        zz = float(check_vector("reference.altitude", [z], 1, -1000.0, 1000.0)[0])
        return self._insert("reference", stamp, (e, zz))

    def at(self, t: float) -> AttAltReference | None:
        i = self._index(t)
        if not i:
            return None
        e, z = self.entries[i - 1]
        return AttAltReference(e, z)

    @classmethod
    def from_flat(cls, flat) -> AttitudeSchedule:
        """From the ``references`` parameter: [t [s], roll, pitch, yaw [deg], z [m]] per entry."""
        s = cls()
        for r in flat_groups("references", flat, 5, "t [s], roll, pitch, yaw [deg], z [m]"):
            s.add(canonical_time(r[0]), np.radians(r[1:4]), r[4])
        return s


#: the reference in force, published by the ``attitude_altitude_controller`` node when it
#: changes (PoseStamped, see :func:`reference_pose`); bags of it are read by ``quad analyze``
REFERENCE_TOPIC = "/control/attitude_altitude_reference"


def reference_pose(euler: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``/setpoint/attitude`` PoseStamped content of a reference: position (0, 0, z) [m],
    orientation = quaternion (x, y, z, w) of the ZYX Euler angles [rad]."""
    return np.array([0.0, 0.0, float(z)]), quat_from_euler(*(float(a) for a in euler))


def estimate_from(est, gyro: np.ndarray) -> AttAltEstimate:
    """The controller's estimate from the filter's state and the tick's gyro sample."""
    return AttAltEstimate(np.array(euler_from_quat(est.quaternion)), np.asarray(gyro, float),
                          float(est.position[2]), float(est.velocity[2]))


class AttitudeAltitudeStage:
    """Estimator + attitude/altitude controller: ``on_tick(imu, mocap) -> Demand``.

    Before the first reference takes effect the vehicle holds level attitude, its current
    heading and altitude (the reference of the first tick)."""

    def __init__(self, controller: AttitudeAltitudeController, estimator: EstimatorParams,
                 references: AttitudeSchedule | None = None, outer=None) -> None:
        #: optional position loop above the controller (an object with
        #: ``reference(t, position, velocity) -> AttAltReference | None``, e.g.
        #: :class:`quad_control.attitude_altitude.position_outer.PositionOuterLoop`); it
        #: replaces ``references``
        self.outer = outer
        self.controller = controller
        self.estimator = Estimator(estimator)
        self.references = references if references is not None else AttitudeSchedule()
        self._last_imu = -1.0
        self._last_mocap = -1.0
        self._last: float | None = None
        self._hold: AttAltReference | None = None
        self.estimate: AttAltEstimate | None = None
        self.reference: AttAltReference | None = None
        self.resets = 0
        self.reset_reason = ""

    def on_tick(self, imu: ImuSample, mocap: MocapSample) -> Demand:
        if mocap.stamp != self._last_mocap:
            self.estimator.correct_mocap(mocap.stamp, mocap.position, mocap.quaternion)
            self._last_mocap = mocap.stamp
        if imu.stamp != self._last_imu:
            self.estimator.predict_imu(imu.stamp, imu.gyro, imu.accel)
            self._last_imu = imu.stamp
        est = estimate_from(self.estimator.estimate, imu.gyro)
        self.estimate = est
        if self.outer is not None:
            e = self.estimator.estimate
            ref = self.outer.reference(imu.stamp, e.position, e.velocity)
        else:
            ref = self.references.at(imu.stamp)
        if ref is None:
            if self._hold is None:
                self._hold = AttAltReference(np.array([0.0, 0.0, est.euler[2]]), est.z)
            ref = self._hold
        self.reference = ref
        dt = elapsed_periods(imu.stamp, self._last, self.controller.ts)
        self._last = imu.stamp
        u = self.controller.update(ref, est, dt)
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(self.controller.state))):
            self.controller.reset()
            self.resets += 1
            self.reset_reason = f"U {np.asarray(u).tolist()} or controller state not finite"
            u = self.controller.update(ref, est, dt)
            if not np.all(np.isfinite(u)):
                raise InputError(f"attitude/altitude controller: U {u.tolist()} not finite "
                                 "after a reset")
        return Demand(imu.stamp, np.array([0.0, 0.0, u[0], u[1], u[2], u[3]]))


@dataclass
class AttAltTrajectory:
    """One row per control tick: time [s]; true ZYX Euler angles [rad] and altitude [m]; the
    controller's estimate of them; the reference; U (4,) [N, N m]; rotor commands [N];
    saturation flags; the controller state (integrators, adaptive estimates)."""

    controller: str
    t: np.ndarray
    euler: np.ndarray
    z: np.ndarray
    euler_est: np.ndarray
    z_est: np.ndarray
    euler_ref: np.ndarray
    z_ref: np.ndarray
    u: np.ndarray
    thrust_cmd: np.ndarray
    saturated: np.ndarray
    ctrl_state: np.ndarray
    position: np.ndarray


@dataclass
class AttAltLoopConfig:
    """What the paper-003 loop needs besides the references and disturbances."""

    airframe: Airframe
    controller: AttitudeAltitudeController
    mocap: MocapParams
    imu: ImuParams
    estimator: EstimatorParams
    mixer: str = "inverse"
    physics_rate_hz: float = 1000.0
    truth_rate_hz: float = 250.0
    #: the simulated vehicle when it differs from ``airframe`` (Monte Carlo)
    plant_airframe: Airframe | None = None
    initial_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    initial_yaw: float = 0.0


def run_attalt_loop(cfg: AttAltLoopConfig, references: AttitudeSchedule | None,
                    disturbances: WrenchSchedule, duration: float,
                    outer=None) -> AttAltTrajectory:
    """Fly ``duration`` [s] in one process: the plant and sensor stages of paper 000's loop,
    the :class:`AttitudeAltitudeStage`, the mixer (linearised about the previous command).
    ``outer``: a position loop above the controller (see :class:`AttitudeAltitudeStage`)."""
    af = cfg.airframe
    dt = 1.0 / cfg.physics_rate_hz
    n_tick = check_divides("imu.rate_hz", cfg.imu.rate_hz, cfg.physics_rate_hz,
                           "physics_rate_hz")
    n_truth = check_divides("dynamics_sim.truth_rate_hz", cfg.truth_rate_hz, cfg.physics_rate_hz,
                            "physics_rate_hz")
    check_divides("mocap.rate_hz", cfg.mocap.rate_hz, cfg.truth_rate_hz,
                  "dynamics_sim.truth_rate_hz")
    if abs(1.0 / cfg.imu.rate_hz - cfg.controller.ts) > 1e-12:
        raise InputError(f"attitude_altitude: controller ts {cfg.controller.ts} s differs from "
                         f"the IMU period {1.0 / cfg.imu.rate_hz} s (the control tick)")
    sensors = SensorStage(cfg.mocap, cfg.imu, dt)
    stage = AttitudeAltitudeStage(cfg.controller, cfg.estimator, references, outer)
    mixer = make_mixer(cfg.mixer, af)
    plant = PlantStage(cfg.plant_airframe or af, dt, n_tick, n_truth,
                       State.hover(cfg.initial_position, cfg.initial_yaw), disturbances)
    log: dict[str, list] = {k: [] for k in ("t", "eu", "z", "eue", "ze", "eur", "zr", "u", "cmd",
                                            "sat", "st", "p")}
    mocap_fifo: deque = deque()
    ticks: deque = deque()

    def on_truth(s: TruthSample) -> None:
        if s.tick:
            ticks.append((s, sensors.imu_step(s.t, s.state.angular_velocity, s.specific_force)))
        if s.truth:
            mocap_fifo.extend(sensors.mocap_step(s.t, s.state))

    on_truth(plant.sample())
    last = af.hover_controls
    while True:
        s, imu = ticks.popleft()
        demand = stage.on_tick(imu, mocap_fifo.popleft())
        alloc = mixer.allocate(demand.wrench, last)
        last = alloc.controls
        plant.apply(alloc.controls)
        st = s.state
        log["t"].append(s.t)
        log["eu"].append(euler_from_quat(st.quaternion))
        log["z"].append(st.position[2])
        log["p"].append(st.position)
        log["eue"].append(stage.estimate.euler)
        log["ze"].append(stage.estimate.z)
        log["eur"].append(stage.reference.euler)
        log["zr"].append(stage.reference.z)
        log["u"].append(demand.wrench[2:6])
        log["cmd"].append(alloc.controls[:af.n_rotors])
        log["sat"].append(alloc.any_saturated)
        log["st"].append(cfg.controller.state)
        if plant.time >= duration - 1e-9:
            break
        plant.advance_tick(on_truth)
    eu = np.unwrap(np.array(log["eu"]), axis=0)
    return AttAltTrajectory(
        controller=cfg.controller.name, t=np.array(log["t"]), euler=eu, z=np.array(log["z"]),
        euler_est=np.unwrap(np.array(log["eue"]), axis=0), z_est=np.array(log["ze"]),
        euler_ref=np.array(log["eur"]), z_ref=np.array(log["zr"]), u=np.array(log["u"]),
        thrust_cmd=np.array(log["cmd"]), saturated=np.array(log["sat"], bool),
        ctrl_state=np.array(log["st"]), position=np.array(log["p"]))


__all__ = ["AttAltLoopConfig", "AttAltTrajectory", "AttitudeAltitudeStage", "AttitudeSchedule",
           "estimate_from", "reference_pose", "run_attalt_loop"]
