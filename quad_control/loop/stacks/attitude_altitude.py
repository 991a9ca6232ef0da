"""``attitude_altitude``: one of paper 003's attitude/altitude controllers (TLC PID, integral
LQR, AIBC: :mod:`quad_control.attitude_altitude`) straight to the thrust and torques, with paper
000's position loop above it when the scenario flies position setpoints.

Node ``attitude_altitude_controller`` (:class:`~quad_control.loop.stages.AttitudeAltitudeStage`).
A scenario with ``references`` (attitude and altitude) is flown as it is; one with
``setpoints`` turns on the node's ``position_loop``
(:class:`~quad_control.attitude_altitude.position_outer.PositionOuterLoop`).
"""

from __future__ import annotations

import numpy as np

from quad_control.loop import node_rules
from quad_control.loop.stacks.base import STACKS
from quad_control.loop.stages import (
    AttitudeAltitudeStage,
    Demand,
    ImuSample,
    MocapSample,
    events_to_flat,
    references_to_flat,
    setpoints_to_flat,
)
from quad_control.topics import STACK_NODES
from quad_sim.validation import InputError


class AttitudeAltitudeControl:
    """The stage of one tick; ``reference`` is what the controller tracked (roll, pitch, yaw
    [rad], z [m]); its attitude setpoint is that of the reference's Euler angles (made by the
    recorder)."""

    attitude_sp = None
    attitude_sp_new = True
    rate_sp = rate_sp_stamp = excitation = None  # (no rate loop)

    def __init__(self, stage: AttitudeAltitudeStage) -> None:
        self.stage = stage
        self.reference: np.ndarray | None = None

    @property
    def flight(self):
        """The stage's :class:`~quad_control.land.FlightManager` (None without a ground or
        without the position loop)."""
        return self.stage.flight if self.stage.outer is not None else None

    @property
    def estimate(self):
        return self.stage.estimator.estimate

    def on_tick(self, imu: ImuSample, mocap: MocapSample) -> Demand:
        d = self.stage.on_tick(imu, mocap)
        r = self.stage.reference
        self.reference = np.array([r.euler[0], r.euler[1], r.euler[2], r.z])
        return d

    def on_saturation(self, q_x: np.ndarray) -> None:
        """q_X to the controller when its ``anti_windup`` is on (paper 003's laws take none)."""
        self.stage.on_saturation(q_x)

    def setpoint_at(self, t: float):
        outer = self.stage.outer
        return outer.setpoints.at(t) if outer is not None else None


@STACKS.register("attitude_altitude")
class AttitudeAltitudeStack:
    """See the module docstring."""

    name = "attitude_altitude"
    commands = ("references", "setpoints")
    nodes = STACK_NODES["attitude_altitude"]
    fixed = {
        ("attitude_altitude_controller", "rate_hz"): "params.sensor_emulator.imu.rate_hz",
        ("attitude_altitude_controller", "references"): "references",
        ("attitude_altitude_controller", "setpoints"): "setpoints",
        ("attitude_altitude_controller", "position_loop"): "setpoints (present or not)",
        **{("attitude_altitude_controller", k): "ground" for k in (
            "ground.enabled", "ground.height_m", "ground.start_landed")},
        ("attitude_altitude_controller", "arming.events"): "events",
    }

    def fix(self, params: dict[str, dict], scenario, tick_hz: float) -> None:
        g = getattr(scenario, "ground", None)
        if g is not None and scenario.references:
            raise InputError("ground: the attitude_altitude stack takes off and lands on "
                             "position setpoints (its position loop), not on references")
        aa = params["attitude_altitude_controller"]
        aa["rate_hz"] = float(tick_hz)
        aa["ground.enabled"] = g is not None
        aa["ground.height_m"] = g.params["height_m"] if g is not None else 0.0
        aa["ground.start_landed"] = g.start_landed if g is not None else True
        aa["arming.events"] = events_to_flat(scenario)
        if scenario.references:
            aa.update(references=references_to_flat(scenario), setpoints=[],
                      position_loop=False)
        else:
            aa.update(references=[], setpoints=setpoints_to_flat(scenario), position_loop=True)

    def check(self, params: dict[str, dict]) -> None:
        """Nothing across nodes: the controller runs at the IMU rate (fixed)."""

    def build(self, params: dict[str, dict]) -> AttitudeAltitudeControl:
        return AttitudeAltitudeControl(
            node_rules.attitude_altitude_stage(params["attitude_altitude_controller"]))


__all__ = ["AttitudeAltitudeControl", "AttitudeAltitudeStack"]
