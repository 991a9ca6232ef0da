"""The parameter set of one run, for every node and for the in-process loop alike, whatever the
controller stack.

:func:`node_parameters` is the single source of every node's flat parameters for a scenario and
a variant: the graph is the variant's stack's (:func:`quad_control.topics.graph_nodes`); each
node gets the shipped ``config/<node>.yaml``, the scenario's ``sensors`` choice, the variant's
overrides, the scenario's ``params``, and what the scenario itself fixes (the stack fixes its
own nodes' part). :func:`check_node_parameters` checks the whole set with the nodes' own
rules; :func:`build_config` turns it into the :class:`LoopConfig` of the in-process loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from quad_control import schema
from quad_control.aw.design_io import filter_for_node
from quad_control.cascade import CascadeParams
from quad_control.config import default_params, load_airframe
from quad_control.estimation import EstimatorParams
from quad_control.interfaces import AntiWindup
from quad_control.loop import node_rules
from quad_control.loop.node_rules import estimator_params, sensor_params, sub_params
from quad_control.loop.scenario import Scenario
from quad_control.loop.stacks import ControllerStack, make_stack
from quad_control.loop.stages import disturbances_to_flat
from quad_control.loop.variants import check_variant, variant_overrides, variant_stack
from quad_control.mixer import MixerSpec
from quad_control.topics import graph_nodes
from quad_sim.airframe import Airframe
from quad_sim.sensors import ImuParams, MocapParams
from quad_sim.validation import InputError

#: nodes with a ``sync`` parameter (lockstep or latest), set from ``dynamics_sim.mode``
SYNC_NODES = ("sensor_emulator", "cascade_controller", "rate_controller", "mixer",
              "attitude_altitude_controller")
#: (node, parameter) -> the scenario field that sets it, for every graph (a scenario's
#: ``params`` may not set them); each stack adds its own (:attr:`ControllerStack.fixed`)
SCENARIO_FIXED = {
    **{(n, "airframe"): "airframe" for n in ("cascade_controller", "rate_controller", "mixer",
                                             "dynamics_sim", "attitude_altitude_controller")},
    ("sensor_emulator", "physics_rate_hz"): "physics_rate_hz",
    ("sensor_emulator", "mocap.seed"): "seed",
    ("sensor_emulator", "imu.seed"): "seed",
    ("dynamics_sim", "physics_rate_hz"): "physics_rate_hz",
    ("dynamics_sim", "control_rate_hz"): "params.sensor_emulator.imu.rate_hz",
    ("dynamics_sim", "duration_s"): "duration_s",
    ("dynamics_sim", "initial_position"): "initial.position_m",
    ("dynamics_sim", "initial_yaw_deg"): "initial.yaw_deg",
    ("dynamics_sim", "disturbances"): "disturbances",
    ("dynamics_sim", "start_graph"): "the variant's stack",
    **{("dynamics_sim", f"ground.{k}"): "ground" for k in (
        "enabled", "height_m", "start_landed", "static_deflection_m", "damping_ratio",
        "friction", "crash_speed_m_s", "crash_tilt_deg", "stop_at_crash")},
    **{(n, "sync"): "dynamics_sim.mode" for n in SYNC_NODES},
}


def fixed_parameters(stack: ControllerStack) -> dict[tuple[str, str], str]:
    """:data:`SCENARIO_FIXED` and what ``stack`` fixes."""
    return {**SCENARIO_FIXED, **stack.fixed}


def ideal_sensors(params: dict) -> dict:
    """``sensor_emulator`` parameters with every noise, dropout and bias walk at 0 (the
    scenario's ``sensors: ideal``; latencies, rates and biases kept)."""
    return {k: (0.0 if ("noise" in k or "dropout" in k or "walk" in k) else v)
            for k, v in params.items()}


def stack_of(scenario: Scenario, variant: str) -> ControllerStack:
    """The stack ``variant`` flies, checked against what ``scenario`` carries."""
    check_variant(variant, scenario)
    stack = make_stack(variant_stack(variant, scenario))
    if scenario.command not in stack.commands:
        raise InputError(f"variant {variant!r} flies the {stack.name} stack, which takes "
                         f"{' or '.join(stack.commands)}; scenario "
                         f"{scenario.source or scenario.name} carries {scenario.command} "
                         "(choose a variant of a stack that flies them)")
    return stack


def node_parameters(scenario: Scenario, variant: str = "baseline",
                    overrides: dict | None = None) -> dict[str, dict]:
    """The flat parameter set of every node of the run's graph: the shipped
    ``config/<node>.yaml`` (the sensors made ideal with the scenario's ``sensors: ideal``),
    then the variant's overrides (a built-in variant, ``config/variants.yaml``, or one the
    scenario defines), the scenario's ``params`` (refused where it contradicts the variant) and
    ``overrides``; last, the scenario fixes the airframe, rates, duration, initial pose,
    schedules, sensor seeds and ``sync``, and the stack its nodes' command schedule (neither
    ``params`` nor a variant may set those). Parameters for nodes of another stack's graph are
    ignored (a scenario serves variants of every stack); an unknown node is refused. The
    in-process loop and the ROS pipeline are both built from this one mapping."""
    stack = stack_of(scenario, variant)
    nodes = graph_nodes(stack.name)
    # (the simulator first, the mixer last: the order the checks report them in)
    node_params = {n: default_params(n) for n in reversed(nodes)}
    if scenario.sensors == "ideal":
        node_params["sensor_emulator"] = ideal_sensors(node_params["sensor_emulator"])
    fixed = fixed_parameters(stack)
    by_variant = variant_overrides(variant, scenario)  # built in, or defined by the scenario
    for where, src in (("params", scenario.params), (f"variant {variant}: params", by_variant)):
        for node, values in src.items():
            for k in values or {}:
                if (node, k) in fixed:
                    raise InputError(f"{where}.{node}.{k}: set by the scenario "
                                     f"({fixed[node, k]}), not here; the value would "
                                     "be overwritten")
    for node, values in scenario.params.items():  # a scenario may not silently undo a variant
        for k, v in (values or {}).items():
            if k in by_variant.get(node, {}) and by_variant[node][k] != v:
                raise InputError(f"params.{node}.{k}: {v!r} contradicts variant {variant!r}, "
                                 f"which sets {by_variant[node][k]!r}; run another variant or "
                                 "drop the key from the scenario")
    for src in (by_variant, scenario.params, overrides or {}):
        for node, values in src.items():
            if node not in node_params:
                if node in schema.SCHEMAS:  # a node of another stack's graph
                    continue
                raise InputError(f"params: unknown node {node!r}, allowed "
                                 f"{sorted(set(schema.SCHEMAS) - {'bag_recorder', 'bag_player'})}")
            for k, v in (values or {}).items():
                if k not in node_params[node]:
                    raise InputError(f"params.{node}: unknown parameter {k!r}, allowed "
                                     f"{sorted(node_params[node])}")
                node_params[node][k] = v
    for n in nodes:
        if "airframe" in node_params[n]:
            node_params[n]["airframe"] = scenario.airframe
    se = node_params["sensor_emulator"]
    se["physics_rate_hz"] = scenario.physics_rate_hz
    se["mocap.seed"] = 2 * scenario.seed + 1
    se["imu.seed"] = 2 * scenario.seed + 2
    tick = float(se["imu.rate_hz"])
    ds = node_params["dynamics_sim"]
    ds["physics_rate_hz"] = scenario.physics_rate_hz
    ds["control_rate_hz"] = tick
    ds["duration_s"] = scenario.duration
    ds["initial_position"] = [float(x) for x in scenario.initial_position]
    ds["initial_yaw_deg"] = math.degrees(scenario.initial_yaw)
    ds["disturbances"] = disturbances_to_flat(scenario)
    ds["start_graph"] = stack.name
    g = scenario.ground
    ds["ground.enabled"] = g is not None
    if g is not None:
        ds.update({f"ground.{k}": v for k, v in g.params.items()})
        ds["ground.start_landed"] = g.start_landed
        ds["ground.stop_at_crash"] = g.stop_at_crash
    stack.fix(node_params, scenario, tick)
    # realtime simulator: the chain samples and holds instead of pairing in order
    sync = "latest" if ds.get("mode") == "realtime" else "lockstep"
    for n in SYNC_NODES:
        if n in node_params:
            node_params[n]["sync"] = sync
    return node_params


def check_node_parameters(node_params: dict[str, dict], where: str = "") -> None:
    """Every node's parameters checked as the node itself checks them at start-up: field by
    field (:func:`quad_control.schema.check`) and across fields (the rules of each node's
    ``validate``, :mod:`quad_control.loop.node_rules`), then the stack's rules across nodes.
    InputError naming the node, the parameter, the value and the bound (and ``where``), so a
    bad scenario stops before any node starts or anything is written."""
    try:
        node_rules.validate_node_parameters(node_params)
        stack = make_stack(str(node_params["dynamics_sim"]["start_graph"]))
        stack.check({n: schema.check(n, p) for n, p in node_params.items()})
    except InputError as exc:
        raise InputError(f"{exc} ({where})" if where else str(exc)) from None


@dataclass
class LoopConfig:
    """Everything the in-process loop needs besides the scenario: the run's node parameters
    (:func:`node_parameters`) and what they give."""

    airframe: Airframe
    stack: str
    node_params: dict
    physics_rate_hz: float = 1000.0
    variant: str = "baseline"
    mocap: MocapParams = field(default_factory=MocapParams)
    imu: ImuParams = field(default_factory=ImuParams)
    #: the simulated vehicle if it differs from ``airframe`` (what the controllers, the mixer
    #: and an AW design assume); ``quad montecarlo`` perturbs the plant only
    plant_airframe: Airframe | None = None

    @property
    def mixer(self) -> MixerSpec:
        """The mixer's method x effectiveness and their options."""
        return MixerSpec.from_params(self.node_params["mixer"])

    @property
    def truth_rate_hz(self) -> float:
        return float(self.node_params["dynamics_sim"]["truth_rate_hz"])

    # -- the cascade_rate stack's parameters, parsed (the AW synthesis and linearisation)
    def _cascade_rate(self, what: str) -> None:
        if self.stack != "cascade_rate":
            raise InputError(f"{what}: variant {self.variant!r} flies the {self.stack} stack, "
                             "which has no cascade and rate loop")

    @property
    def cascade(self) -> CascadeParams:
        self._cascade_rate("cascade")
        return CascadeParams.from_params(self.node_params["cascade_controller"])

    @property
    def estimator(self) -> EstimatorParams:
        node = "cascade_controller" if self.stack == "cascade_rate" else \
            "attitude_altitude_controller"
        return estimator_params(self.node_params[node], self.airframe.gravity, node)

    @property
    def rate_type(self) -> str:
        self._cascade_rate("rate_type")
        return str(self.node_params["rate_controller"]["type"])

    @property
    def rate_params(self) -> dict:
        return sub_params(self.node_params["rate_controller"], self.rate_type)

    @property
    def rate_hz(self) -> float:
        self._cascade_rate("rate_hz")
        return float(self.node_params["rate_controller"]["rate_hz"])

    @property
    def aw_design(self) -> str:
        """The anti-windup design of this run ('' for none), as the nodes receive it."""
        if self.stack != "cascade_rate":
            return ""
        a = str(self.node_params["cascade_controller"].get("aw_design", "") or "")
        b = str(self.node_params["rate_controller"].get("aw_design", "") or "")
        if a != b:
            raise InputError(f"aw_design: cascade_controller has {a!r}, rate_controller {b!r}; "
                             "both slices of the filter must come from one design")
        return a

    def make_aw(self, node_name: str) -> AntiWindup | None:
        """The AW filter slice holder for ``node_name`` (a fresh filter), or None."""
        if not self.aw_design:
            return None
        return filter_for_node(self.aw_design, node_name, self.node_params[node_name])


def build_config(scenario: Scenario, variant: str = "baseline",
                 overrides: dict | None = None) -> LoopConfig:
    """The in-process configuration of :func:`node_parameters` (the runner checks them with
    :func:`check_node_parameters` first)."""
    node_params = node_parameters(scenario, variant, overrides)
    mocap, imu = sensor_params(node_params["sensor_emulator"])
    return LoopConfig(airframe=load_airframe(scenario.airframe),
                      stack=str(node_params["dynamics_sim"]["start_graph"]),
                      node_params=node_params, physics_rate_hz=scenario.physics_rate_hz,
                      variant=variant, mocap=mocap, imu=imu)


__all__ = ["SCENARIO_FIXED", "SYNC_NODES", "LoopConfig", "build_config",
           "check_node_parameters", "estimator_params", "fixed_parameters", "ideal_sensors",
           "node_parameters", "sensor_params", "stack_of"]
