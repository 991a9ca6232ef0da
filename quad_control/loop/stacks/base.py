"""The controller-stack concept: which command a stack flies, which nodes it runs as, and the
stage objects it builds (one protocol, one registry).

A *controller stack* is everything between the sensors and the mixer: paper 000's cascade and
rate loop (``cascade_rate``), or one of paper 003's attitude/altitude controllers, with or
without the position loop above it (``attitude_altitude``). A variant selects a stack
(``config/variants.yaml``: ``stack:``) and its parameters; everything else (the simulator, the
sensors, the mixer, the runner, the recorder, the analysis) is the same for every stack.

:class:`ControllerStack` says what a stack needs from a scenario (:attr:`commands`), which node
processes it runs (:attr:`nodes`, from :data:`quad_control.topics.STACK_NODES`), what the
scenario fixes in their parameters (:meth:`fix`, :attr:`fixed`), its rules across nodes
(:meth:`check`) and the stage objects it runs in one process (:meth:`build`): a
:class:`ControlStage`, the same objects its nodes run, composed as the nodes run them. A new
stack is one module in this folder registered with ``@STACKS.register(name)``, plus its test.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from quad_control.loop.stages import Demand, ImuSample, MocapSample
from quad_control.registry import Registry

#: The commands a scenario can carry: position setpoints, or attitude/altitude references.
COMMANDS = ("setpoints", "references")


@runtime_checkable
class ControlStage(Protocol):
    """One control tick of a stack in one process (IMU and mo-cap sample in, the wrench
    demand out), and what it tracked in that tick, read by the in-process loop's recorder:

    - ``attitude_sp``: the attitude (quaternion x, y, z, w) its attitude loop tracks, or None;
      ``attitude_sp_new``: whether this tick computed it (False: held from an earlier tick);
    - ``reference``: (roll, pitch, yaw [rad], z [m]) an attitude/altitude controller tracks,
      or None;
    - ``estimate``: the state estimate of this tick (``position``, ``velocity``,
      ``quaternion``);
    - ``rate_sp``, ``rate_sp_stamp``: the rate loop's setpoint [rad/s] and its stamp, and
      ``excitation``: the identification multisine added to it [rad/s] (None without a rate
      loop, or with the excitation off)."""

    attitude_sp: np.ndarray | None
    attitude_sp_new: bool
    reference: np.ndarray | None

    def on_tick(self, imu: ImuSample, mocap: MocapSample) -> Demand:
        """The tick's wrench demand (6,) [N, N m], stamped with the IMU sample."""
        ...

    def on_saturation(self, q_x: np.ndarray) -> None:
        """The mixer's saturation excess q_X (6,) of the tick just computed."""
        ...

    def setpoint_at(self, t: float) -> tuple[np.ndarray, float] | None:
        """The position setpoint (position [m], yaw [rad]) in force at ``t`` [s], if any."""
        ...


@runtime_checkable
class ControllerStack(Protocol):
    """A pluggable controller stack (see the module docstring)."""

    name: str
    #: what a scenario must carry for it (one of :data:`COMMANDS` at least)
    commands: tuple[str, ...]
    #: its node processes, in start order (consumers first)
    nodes: tuple[str, ...]
    #: (node, parameter) -> the scenario field that sets it (neither a scenario's ``params``
    #: nor a variant may set these)
    fixed: dict[tuple[str, str], str]

    def fix(self, params: dict[str, dict], scenario, tick_hz: float) -> None:
        """Write what ``scenario`` fixes into its nodes' parameters (``params[node]``, flat):
        the command schedule, the control tick ``tick_hz`` [Hz] (the IMU rate), ..."""
        ...

    def check(self, params: dict[str, dict]) -> None:
        """Its rules across nodes (InputError naming the parameters and the bound)."""
        ...

    def build(self, params: dict[str, dict]) -> ControlStage:
        """Fresh stage objects from its nodes' checked parameters (what the nodes build)."""
        ...


#: The registered controller stacks (a variant's ``stack``).
STACKS: Registry[ControllerStack] = Registry("controller stack", ControllerStack,
                                             "variant stack")


def make_stack(name: str) -> ControllerStack:
    """The registered stack ``name`` (InputError naming the allowed ones)."""
    return STACKS.make(name)


__all__ = ["COMMANDS", "STACKS", "ControlStage", "ControllerStack", "make_stack"]
