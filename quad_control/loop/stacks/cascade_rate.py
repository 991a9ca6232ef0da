"""``cascade_rate``: paper 000's position/attitude cascade (5)-(7) and any registered rate
controller (PID, state space), with or without the anti-windup filter (17) of paper 000.

Nodes ``cascade_controller`` (estimator + cascade, :class:`~quad_control.loop.stages.
CascadeStage`) and ``rate_controller`` (:class:`~quad_control.loop.stages.RateStage`); flies
position setpoints. An AW design is named by both nodes' ``aw_design`` (one filter, each node
applies its slice), which needs the cascade and the rate loop at one sampling time.
"""

from __future__ import annotations

import numpy as np

from quad_control.aw.design_io import check_mixer
from quad_control.loop import node_rules
from quad_control.loop.stacks.base import STACKS
from quad_control.loop.stages import (
    CascadeStage,
    Demand,
    ImuSample,
    MocapSample,
    RateStage,
    events_to_flat,
    setpoints_to_flat,
)
from quad_control.topics import STACK_NODES
from quad_sim.validation import InputError, check_divides


class CascadeRateControl:
    """The two stages of one tick: the cascade's command, then the rate loop's demand; q_X to
    both (each applies its slice of the AW filter)."""

    reference = None

    def __init__(self, cascade: CascadeStage, rate: RateStage) -> None:
        self.cascade = cascade
        self.rate = rate
        self.attitude_sp: np.ndarray | None = None
        self.attitude_sp_new = False
        self.rate_sp: np.ndarray | None = None
        self.rate_sp_stamp: float | None = None

    @property
    def estimate(self):
        return self.cascade.estimate

    @property
    def flight(self):
        """The cascade's :class:`~quad_control.land.FlightManager` (None without a ground)."""
        return self.cascade.flight

    @property
    def excitation(self) -> np.ndarray | None:
        """The identification multisine the rate loop added this tick (None: off)."""
        return self.rate.excitation_value

    def on_tick(self, imu: ImuSample, mocap: MocapSample) -> Demand:
        cmd = self.cascade.on_tick(imu, mocap)
        self.attitude_sp = cmd.attitude_sp
        self.attitude_sp_new = self.cascade.updated
        self.rate_sp = cmd.rate_sp
        self.rate_sp_stamp = cmd.stamp
        return self.rate.on_tick(imu, cmd)

    def on_saturation(self, q_x: np.ndarray) -> None:
        self.cascade.on_saturation(q_x)
        self.rate.on_saturation(q_x)

    def setpoint_at(self, t: float):
        return self.cascade.setpoints.at(t)


@STACKS.register("cascade_rate")
class CascadeRateStack:
    """See the module docstring."""

    name = "cascade_rate"
    commands = ("setpoints",)
    nodes = STACK_NODES["cascade_rate"]
    fixed = {
        ("cascade_controller", "imu_rate_hz"): "params.sensor_emulator.imu.rate_hz",
        ("rate_controller", "setpoint_rate_hz"): "params.cascade_controller.rate_hz",
        ("cascade_controller", "setpoints"): "setpoints",
        ("cascade_controller", "ground.enabled"): "ground",
        ("cascade_controller", "ground.height_m"): "ground",
        ("cascade_controller", "ground.start_landed"): "ground",
        ("cascade_controller", "arming.events"): "events",
        ("rate_controller", "ground.enabled"): "ground",
    }

    def fix(self, params: dict[str, dict], scenario, tick_hz: float) -> None:
        cas = params["cascade_controller"]
        cas["imu_rate_hz"] = float(tick_hz)
        params["rate_controller"]["setpoint_rate_hz"] = float(cas["rate_hz"])
        cas["setpoints"] = setpoints_to_flat(scenario)
        g = scenario.ground
        cas["ground.enabled"] = params["rate_controller"]["ground.enabled"] = g is not None
        cas["ground.height_m"] = g.params["height_m"] if g is not None else 0.0
        cas["ground.start_landed"] = g.start_landed if g is not None else True
        cas["arming.events"] = events_to_flat(scenario)

    def check(self, params: dict[str, dict]) -> None:
        """The IMU sample is the rate loop's tick; the cascade's rate divides it; an AW design
        is one for both nodes and needs them at one sampling time."""
        cp, rp = params["cascade_controller"], params["rate_controller"]
        imu = float(params["sensor_emulator"]["imu.rate_hz"])
        rate = float(rp["rate_hz"])
        if abs(imu - rate) > 1e-9:
            raise InputError(f"imu.rate_hz {imu} must equal rate_controller.rate_hz {rate}: the "
                             "IMU sample is the control tick")
        every = check_divides("cascade_controller.rate_hz", float(cp["rate_hz"]), rate,
                              "rate_controller.rate_hz")
        a = str(cp.get("aw_design", "") or "")
        b = str(rp.get("aw_design", "") or "")
        if a != b:
            raise InputError(f"aw_design: cascade_controller has {a!r}, rate_controller {b!r}; "
                             "both slices of the filter must come from one design")
        if a and every != 1:
            raise InputError("an AW variant needs the cascade and rate loop at one sampling "
                             "time")
        if a:  # the nodes check their own slices; the mixer's table is checked here
            check_mixer(a, str(params["mixer"]["airframe"]),
                        str(params["mixer"]["effectiveness"]))

    def build(self, params: dict[str, dict]) -> CascadeRateControl:
        return CascadeRateControl(node_rules.cascade_stage(params["cascade_controller"]),
                                  node_rules.rate_stage(params["rate_controller"]))


__all__ = ["CascadeRateControl", "CascadeRateStack"]
