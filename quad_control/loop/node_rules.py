"""Every node's parameters -> the core objects it runs, as pure functions (no ROS).

One rule set and one set of builders: each node's ``validate`` (:class:`quad_control.nodes.
common.QuadNode`) calls its rule function here on the schema-checked parameters, at start-up
and on every runtime change, and builds its stage with the builder here; the in-process loop
builds the same stages from the same parameters (:mod:`quad_control.loop.stacks`); the
experiment runner calls :func:`validate_node_parameters` on the parameter set of every node of
a run before any node starts (so a scenario's bad ``params`` stop ``quad experiment`` with exit
code 2 and nothing written, instead of a node exiting later).

Each rule takes the flat dict :func:`quad_control.schema.check` returned and returns what the
node builds from it (the core objects), or raises :class:`InputError` naming the parameter,
the value and the bound.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from quad_control import schema
from quad_control.attitude_altitude import controller_from_gains, load_gains
from quad_control.attitude_altitude.base import node_options
from quad_control.attitude_altitude.position_outer import PositionOuterLoop
from quad_control.aw.design_io import filter_for_node
from quad_control.cascade import Cascade, CascadeParams
from quad_control.config import load_airframe
from quad_control.estimation import EstimatorParams
from quad_control.failsafe import MocapFailsafe
from quad_control.ident.multisine import Excitation
from quad_control.land import FlightManager, LandParams, parse_events
from quad_control.limits import wrench_bounds
from quad_control.loop.stages import (
    AttitudeAltitudeStage,
    AttitudeSchedule,
    CascadeStage,
    MixerStage,
    PlantStage,
    RateStage,
    SensorStage,
    SetpointSchedule,
    WrenchSchedule,
)
from quad_control.mixer import MixerSpec, make_mixer
from quad_control.rate import make_rate_controller
from quad_sim.dynamics import State
from quad_sim.ground import GroundParams
from quad_sim.sensors import ImuParams, MocapParams
from quad_sim.validation import InputError, check_divides, check_range, check_vector


# ----------------------------------------------------------------------------- parsers
def sub_params(params: dict, prefix: str) -> dict:
    """The parameters under ``<prefix>.``, prefix removed."""
    n = len(prefix) + 1
    return {k[n:]: v for k, v in params.items() if k.startswith(prefix + ".")}


def _tuple3(d: dict, key: str) -> None:
    if key in d:
        d[key] = tuple(float(x) for x in d[key])


def sensor_params(p: dict) -> tuple[MocapParams, ImuParams]:
    """Mo-cap and IMU parameters from the ``sensor_emulator`` parameters."""
    m = sub_params(p, "mocap")
    i = sub_params(p, "imu")
    for k in ("gyro_bias", "accel_bias"):
        _tuple3(i, k)
    try:
        return MocapParams(**m), ImuParams(**i)
    except TypeError as exc:
        raise InputError(f"sensor_emulator: {exc}") from None


def estimator_params(p: dict, gravity: float, node: str = "cascade_controller"
                     ) -> EstimatorParams:
    """Estimator parameters from a controller node's parameters (``estimator.*``).

    Stamp snapping is off (``time_step = 0``): stamps reach the estimator through the same
    nanosecond round trip in both paths (:func:`quad_control.loop.stages.canonical_time`)."""
    e = sub_params(p, "estimator")
    for k in ("gyro_bias", "accel_bias"):
        _tuple3(e, k)
    try:
        return EstimatorParams(**e, time_step=0.0, gravity=gravity)
    except TypeError as exc:
        raise InputError(f"{node}.estimator: {exc}") from None


# ----------------------------------------------------------------------------- rules
def dynamics_sim(params: dict) -> dict:
    """The control tick and the truth rate divide the physics rate; the airframe loads; the
    disturbance schedule is whole. Returns ``params``."""
    phys = float(params["physics_rate_hz"])
    ctrl = check_range("control_rate_hz", params["control_rate_hz"], 1.0, phys)
    check_divides("control_rate_hz", ctrl, phys, "physics_rate_hz")
    truth = check_range("truth_rate_hz", params["truth_rate_hz"], 1.0, phys)
    check_divides("truth_rate_hz", truth, phys, "physics_rate_hz")
    af = load_airframe(params["airframe"])
    WrenchSchedule.from_flat(params["disturbances"])
    g = ground_params(params)
    if g is not None:  # the contact must be stable at the physics step
        from quad_sim.ground import GroundContact
        GroundContact(g, af.feet, af.mass, af.gravity, af.inertia, 1.0 / phys)
    return params


def sensor_emulator(params: dict, mocap_ahead: bool = True) -> SensorStage:
    """The sensor models: whole physics steps per sample period and latency."""
    rate = float(params["physics_rate_hz"])
    mocap, imu = sensor_params(params)
    return SensorStage(mocap, imu, 1.0 / rate, mocap_ahead=mocap_ahead)


def cascade_controller(params: dict):
    """rate_hz divides the IMU rate; the airframe, the cascade, the setpoint schedule, an AW
    design and the estimator build. Returns ``(CascadeParams, EstimatorParams)``."""
    check_divides("rate_hz", float(params["rate_hz"]), float(params["imu_rate_hz"]),
                  "imu_rate_hz")
    af = load_airframe(params["airframe"])
    cp = CascadeParams.from_params(params)
    SetpointSchedule.from_flat(params["setpoints"])
    parse_events(params.get("arming.events", []))
    if str(params.get("aw_design", "") or ""):  # the gains must fit the design
        filter_for_node(params["aw_design"], "cascade_controller", params)
    return cp, estimator_params(params, af.gravity)


def flight_manager(params: dict) -> FlightManager | None:
    """The arming / land-detector logic of the ``cascade_controller`` or the
    ``attitude_altitude_controller`` (None without ``ground.enabled``): hover thrust m g, the
    resting CG height = ground height minus the lowest foot of the airframe minus the static
    deflection of the plant's default ground, the position loop's z gain ``kp_pos[2]``."""
    if not params.get("ground.enabled", False):
        return None
    af = load_airframe(params["airframe"])
    rest = (float(params["ground.height_m"]) - float(af.feet[:, 2].min())
            - GroundParams().static_deflection_m)
    kp_z = float(check_vector("kp_pos", params["kp_pos"], 3, 0.0, 1e4)[2])
    return FlightManager(LandParams.from_params(params), af.mass * af.gravity, rest,
                         kp_z, bool(params["ground.start_landed"]),
                         parse_events(params.get("arming.events", [])))


def rate_controller(params: dict):
    """setpoint_rate_hz divides rate_hz; the registered controller builds for the airframe;
    an AW design fits the gains. Returns the rate controller."""
    check_divides("setpoint_rate_hz (= cascade_controller.rate_hz)",
                  float(params["setpoint_rate_hz"]), float(params["rate_hz"]), "rate_hz")
    aw = bool(str(params.get("aw_design", "") or ""))
    ctrl = make_rate_controller(str(params["type"]), sub_params(params, str(params["type"])),
                                1.0 / float(params["rate_hz"]),
                                airframe=load_airframe(params["airframe"]),
                                needs_injection=aw)
    if aw:  # the gains must fit the design
        filter_for_node(params["aw_design"], "rate_controller", params)
    return ctrl


def mixer(params: dict):
    """The airframe loads and the method x effectiveness builds for it (a combination the
    method cannot do is refused, naming both). Returns ``(airframe, mixer)``, the mixer in its
    :class:`~quad_control.loop.stages.MixerStage` (q_X within the controllers' bounds)."""
    af = load_airframe(params["airframe"])
    return af, MixerStage(make_mixer(MixerSpec.from_params(params), af), wrench_bounds(af))


def attitude_altitude_controller(params: dict):
    """The airframe, its gains file and the controller section build (with the controller's
    options ``<controller>.<option>``); the reference schedule is whole; with ``position_loop``
    the references are empty and the position loop builds; the estimator parameters parse.
    Returns ``(controller, EstimatorParams, outer | None)``."""
    af = load_airframe(params["airframe"])
    gains = load_gains(str(params["gains"] or params["airframe"]))
    ts = 1.0 / float(params["rate_hz"])
    name = str(params["controller"])
    ctrl = controller_from_gains(name, af, ts, gains, node_options(name, params))
    AttitudeSchedule.from_flat(params["references"])
    outer = None
    if params["position_loop"]:
        if len(params["references"]):
            raise InputError("references: not empty with position_loop on (the position "
                             "loop makes the attitude and altitude references)")
        outer = PositionOuterLoop.from_params(params, af.mass, af.gravity, ts,
                                              SetpointSchedule.from_flat(params["setpoints"]))
    return ctrl, estimator_params(params, af.gravity, "attitude_altitude_controller"), outer


# ----------------------------------------------------------------------------- stages
def aw_filter(params: dict, node: str):
    """The node's slice of the AW filter its ``aw_design`` names (None without one)."""
    design = str(params.get("aw_design", "") or "")
    return filter_for_node(design, node, params) if design else None


def cascade_stage(params: dict) -> CascadeStage:
    """The ``cascade_controller``'s stage from its (checked) parameters."""
    cp, est = cascade_controller(params)
    every = round(float(params["imu_rate_hz"]) / cp.rate_hz)
    af = load_airframe(params["airframe"])
    return CascadeStage(Cascade(cp, af), est, every,
                        aw_filter(params, "cascade_controller"),
                        SetpointSchedule.from_flat(params["setpoints"]),
                        MocapFailsafe.from_params(params), flight_manager(params),
                        thrust_max=wrench_bounds(af)[0])


def rate_stage(params: dict) -> RateStage:
    """The ``rate_controller``'s stage from its (checked) parameters."""
    return RateStage(rate_controller(params), aw_filter(params, "rate_controller"),
                     Excitation.from_params(params),
                     idle_at_zero_thrust=bool(params.get("ground.enabled", False)),
                     bounds=wrench_bounds(load_airframe(params["airframe"])))


def ground_params(params: dict) -> GroundParams | None:
    """The ``dynamics_sim``'s ground (None without ``ground.enabled``)."""
    if not params.get("ground.enabled", False):
        return None
    return GroundParams(**{k: float(params[f"ground.{k}"]) for k in (
        "height_m", "static_deflection_m", "damping_ratio", "friction", "crash_speed_m_s",
        "crash_tilt_deg")})


def plant_stage(params: dict, airframe=None, disturbances=None) -> PlantStage:
    """The ``dynamics_sim``'s :class:`PlantStage` from its (checked) parameters (the in-process
    loop passes the plant's airframe, which ``quad montecarlo`` may perturb)."""
    af = airframe if airframe is not None else load_airframe(params["airframe"])
    phys = float(params["physics_rate_hz"])
    n_tick = round(phys / float(params["control_rate_hz"]))
    n_truth = round(phys / float(params["truth_rate_hz"]))
    pos = check_vector("initial_position", params["initial_position"], 3, -1000, 1000)
    wrench = (disturbances if disturbances is not None
              else WrenchSchedule.from_flat(params["disturbances"]))
    g = ground_params(params)
    plant = PlantStage(af, 1.0 / phys, n_tick, n_truth,
                       State.hover(pos, math.radians(float(params["initial_yaw_deg"]))), wrench,
                       g, bool(params.get("ground.start_landed", False)))
    plant.stop_at_crash = g is not None and bool(params["ground.stop_at_crash"])
    return plant


def attitude_altitude_stage(params: dict) -> AttitudeAltitudeStage:
    """The ``attitude_altitude_controller``'s stage from its (checked) parameters."""
    ctrl, est, outer = attitude_altitude_controller(params)
    return AttitudeAltitudeStage(ctrl, est, AttitudeSchedule.from_flat(params["references"]),
                                 outer=outer, flight=flight_manager(params),
                                 bounds=wrench_bounds(load_airframe(params["airframe"])))


#: node name -> its rules across fields
RULES: dict[str, Callable[[dict], object]] = {
    "dynamics_sim": dynamics_sim,
    "sensor_emulator": sensor_emulator,
    "cascade_controller": cascade_controller,
    "rate_controller": rate_controller,
    "mixer": mixer,
    "attitude_altitude_controller": attitude_altitude_controller,
}


def validate(node: str, params: dict) -> dict:
    """The node's whole parameter set as the node checks it: field by field
    (:func:`quad_control.schema.check`), then across fields (:data:`RULES`). Returns the
    checked dict; InputError ``"<node>: <parameter>: <value> ... <bound>"``."""
    checked = schema.check(node, params)
    rule = RULES.get(node)
    if rule is not None:
        try:
            rule(checked)
        except InputError as exc:
            text = str(exc)
            raise InputError(text if text.startswith(node) else f"{node}: {text}") from None
    return checked


def validate_node_parameters(node_params: dict[str, dict]) -> None:
    """:func:`validate` on every node of a run (``{node: flat params}``)."""
    for node, params in node_params.items():
        validate(node, params)
