"""Paper 003's experiments (``config/experiments/paper003_*.yaml``) in one process.

File format (every key checked; unknown keys refused)::

    name: paper003_roll_step
    description: free text
    duration_s: 3.0                    # (0, 600]
    airframe: xpro                     # shipped name or path
    gains: xpro                        # config/attitude_altitude/<name>.yaml or a path
                                       # (default: the airframe's name)
    seed: 0                            # sensor-noise seed (mocap 2 seed + 1, imu 2 seed + 2)
    initial: {altitude_m: 1.0, yaw_deg: 0.0}
    sensors: ideal                     # ideal (no noise, no dropouts; latencies kept),
                                       # shipped (config/sensor_emulator.yaml), or a mapping
                                       # of sensor_emulator parameters over the shipped ones
    references:                        # piecewise constant, sorted by t_s, the first at 0
      - {t_s: 0.0, attitude_deg: [0, 0, 0], altitude_m: 1.0}
      - {t_s: 0.5, attitude_deg: [10, 0, 0], altitude_m: 1.0}
    disturbances:                      # optional windows [t_start_s, t_end_s)
      - {t_start_s: 1.0, t_end_s: 3.0, force_n: [0, 0, 0], torque_nm: [0.1, 0, 0]}
    controllers: [aibc, tlc_pid, integral_lqr]   # sections of the gains file
    metrics: step                      # step (Table 2 settling times) or hover (ranges)
    hover_from_s: 1.0                  # hover metrics: the window start

:func:`run_experiment` flies each controller and returns the trajectories; :func:`report`
computes the metrics (2 % settling time of every stepped axis, or the hover ranges);
:func:`bag_trajectory` reads a run back from a bag, and :func:`run_metrics` with
:func:`reference_steps` computes the same metrics from the bag alone (``quad analyze``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quad_control.analysis.bag import load_bag
from quad_control.analysis.settling import hover_range, settling_time
from quad_control.analysis.topics import rotor_efforts, stamp_ns
from quad_control.attitude_altitude.base import controller_from_gains, gains_path, load_gains
from quad_control.config import CONFIG_DIR, default_params, load_airframe
from quad_control.loop.configuration import estimator_params, sensor_params
from quad_control.loop.stages import WrenchSchedule
from quad_control.loop.stages_attalt import (
    REFERENCE_TOPIC,
    AttAltLoopConfig,
    AttAltTrajectory,
    AttitudeSchedule,
    run_attalt_loop,
)
from quad_control.yaml_load import load_yaml_file
from quad_sim.rotation import euler_from_quat
from quad_sim.validation import InputError, check_keys, check_range, check_vector

_KEYS = ("name", "description", "duration_s", "airframe", "gains", "seed", "initial", "sensors",
         "references", "disturbances", "controllers", "metrics", "hover_from_s")
AXIS_NAMES = ("roll", "pitch", "yaw", "altitude")
#: paper 003 Table 2, 2 % settling times [s] (roll, pitch, yaw, altitude)
PAPER_TABLE2 = {"aibc": (0.61, 0.56, 0.70, 2.07), "tlc_pid": (0.76, 1.08, 1.33, 16.5),
                "integral_lqr": (1.08, 0.95, 0.90, 8.2)}
#: paper 003 Section 5.2: hover ranges of roll / pitch [deg]
PAPER_HOVER = {"aibc": 1.0, "tlc_pid": 2.0, "integral_lqr": 1.5}


@dataclass(frozen=True)
class Experiment:
    """A parsed paper-003 experiment (see the module docstring)."""

    name: str
    duration: float
    airframe: str
    gains: str
    references: tuple[tuple[float, np.ndarray, float], ...]  # (t [s], euler [rad], z [m])
    disturbances: tuple[tuple[float, float, np.ndarray, np.ndarray], ...] = ()
    controllers: tuple[str, ...] = ("aibc", "tlc_pid", "integral_lqr")
    seed: int = 0
    initial_altitude: float = 0.0
    initial_yaw: float = 0.0
    sensors: object = "ideal"
    metrics: str = "step"
    hover_from: float = 1.0
    description: str = ""
    source: str = ""
    extra: dict = field(default_factory=dict)


def experiment_from_dict(data: dict, source: str = "experiment") -> Experiment:
    """Validate a mapping (a file's content) and build the :class:`Experiment`."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected a mapping at the top level")
    check_keys(source, data.keys(), _KEYS)
    dur = check_range(f"{source}: duration_s", data.get("duration_s", 3.0), 0.0, 600.0,
                      lo_open=True)
    af = str(data.get("airframe", "xpro"))
    init = data.get("initial", {}) or {}
    if not isinstance(init, dict):
        raise InputError(f"{source}: initial must be a mapping")
    check_keys(f"{source}: initial", init.keys(), ("altitude_m", "yaw_deg"))
    z0 = check_range(f"{source}: initial.altitude_m", init.get("altitude_m", 0.0), -1000, 1000)
    yaw0 = math.radians(check_range(f"{source}: initial.yaw_deg", init.get("yaw_deg", 0.0),
                                    -180.0, 180.0))
    refs = data.get("references")
    if not isinstance(refs, list) or not refs:
        raise InputError(f"{source}: references must be a non-empty list")
    out = []
    last = -1.0
    for i, r in enumerate(refs):
        f = f"{source}: references[{i}]"
        if not isinstance(r, dict):
            raise InputError(f"{f}: expected a mapping")
        check_keys(f, r.keys(), ("t_s", "attitude_deg", "altitude_m"))
        t = check_range(f"{f}.t_s", r.get("t_s", 0.0), 0.0, dur)
        if i == 0 and t != 0.0:
            raise InputError(f"{f}.t_s: {t}, the first reference must be at 0")
        if t <= last:
            raise InputError(f"{f}.t_s: {t}, allowed > {last} (sorted, distinct)")
        last = t
        att = check_vector(f"{f}.attitude_deg", r.get("attitude_deg", [0, 0, 0]), 3, -60.0, 60.0)
        z = check_range(f"{f}.altitude_m", r.get("altitude_m", z0), -1000.0, 1000.0)
        out.append((t, np.radians(att), z))
    dist = []
    for i, d in enumerate(data.get("disturbances", []) or []):
        f = f"{source}: disturbances[{i}]"
        if not isinstance(d, dict):
            raise InputError(f"{f}: expected a mapping")
        check_keys(f, d.keys(), ("t_start_s", "t_end_s", "force_n", "torque_nm"))
        a = check_range(f"{f}.t_start_s", d.get("t_start_s", 0.0), 0.0, dur)
        b = check_range(f"{f}.t_end_s", d.get("t_end_s", dur), a, 1e6, lo_open=True)
        dist.append((a, b, check_vector(f"{f}.force_n", d.get("force_n", [0, 0, 0]), 3, -1e3,
                                        1e3),
                     check_vector(f"{f}.torque_nm", d.get("torque_nm", [0, 0, 0]), 3, -100, 100)))
    ctrls = data.get("controllers", ["aibc", "tlc_pid", "integral_lqr"])
    if not isinstance(ctrls, list) or not ctrls or not all(isinstance(c, str) for c in ctrls):
        raise InputError(f"{source}: controllers must be a non-empty list of names")
    gains = str(data.get("gains", af))
    g = load_gains(gains)
    for c in ctrls:
        if c not in g:
            raise InputError(f"{source}: controllers: {c!r} has no section in "
                             f"{gains_path(gains)}, sections: {sorted(g)}")
    sensors = data.get("sensors", "ideal")
    if not (sensors in ("ideal", "shipped") or isinstance(sensors, dict)):
        raise InputError(f"{source}: sensors: {sensors!r}, allowed ideal, shipped or a mapping "
                         "of sensor_emulator parameters")
    metrics = data.get("metrics", "step")
    if metrics not in ("step", "hover"):
        raise InputError(f"{source}: metrics: {metrics!r}, allowed step or hover")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise InputError(f"{source}: seed: {seed!r}, allowed an integer >= 0")
    return Experiment(
        name=str(data.get("name", Path(source).stem)), duration=dur, airframe=af, gains=gains,
        references=tuple(out), disturbances=tuple(dist), controllers=tuple(ctrls), seed=seed,
        initial_altitude=z0, initial_yaw=yaw0, sensors=sensors, metrics=metrics,
        hover_from=check_range(f"{source}: hover_from_s",
                               data.get("hover_from_s", min(1.0, dur / 2)), 0.0,
                               dur),
        description=str(data.get("description", "")), source=source)


def load_experiment(path: str | Path) -> Experiment:
    """Read and validate an experiment file (a shipped name in config/experiments, or a path)."""
    p = Path(path)
    if not p.suffix:
        p = CONFIG_DIR / "experiments" / f"{path}.yaml"
    if not p.is_file():
        raise InputError(f"experiment: {p} does not exist")
    return experiment_from_dict(load_yaml_file(p), str(p))


def sensor_settings(exp: Experiment) -> dict:
    """The sensor_emulator parameters of an experiment (with its seeds)."""
    se = default_params("sensor_emulator")
    if exp.sensors == "ideal":
        for k in list(se):
            if "noise" in k or "dropout" in k or "walk" in k:
                se[k] = 0.0
    elif isinstance(exp.sensors, dict):
        for k, v in exp.sensors.items():
            if k not in se:
                raise InputError(f"{exp.source}: sensors: unknown parameter {k!r}, allowed "
                                 f"{sorted(se)}")
            se[k] = v
    se["mocap.seed"] = 2 * exp.seed + 1
    se["imu.seed"] = 2 * exp.seed + 2
    return se


def schedules(exp: Experiment) -> tuple[AttitudeSchedule, WrenchSchedule]:
    """The reference schedule and the disturbance schedule (change points of the windows)."""
    refs = AttitudeSchedule()
    for t, e, z in exp.references:
        refs.add(t, e, z)
    flat: list[float] = []
    cuts = sorted({d[0] for d in exp.disturbances} | {d[1] for d in exp.disturbances})
    for c in cuts:
        f = np.zeros(3)
        tq = np.zeros(3)
        for a, b, ff, tt in exp.disturbances:
            if a <= c < b:
                f, tq = f + ff, tq + tt
        flat += [float(c), *f.tolist(), *tq.tolist()]
    return refs, WrenchSchedule.from_flat(flat)


def loop_config(exp: Experiment, controller: str, *, plant_airframe=None,
                gains: dict | None = None) -> AttAltLoopConfig:
    """The in-process configuration of one controller of ``exp`` (nominal airframe for the
    controller and mixer; ``plant_airframe`` for the simulated vehicle)."""
    af = load_airframe(exp.airframe)
    mocap, imu = sensor_params(sensor_settings(exp))
    est = estimator_params(default_params("cascade_controller"), af.gravity)
    ctrl = controller_from_gains(controller, af, 1.0 / imu.rate_hz,
                                 load_gains(exp.gains) if gains is None else gains)
    ds = default_params("dynamics_sim")
    return AttAltLoopConfig(af, ctrl, mocap, imu, est, mixer=str(default_params("mixer")
                                                                 ["strategy"]),
                            physics_rate_hz=1000.0, truth_rate_hz=float(ds["truth_rate_hz"]),
                            plant_airframe=plant_airframe,
                            initial_position=(0.0, 0.0, exp.initial_altitude),
                            initial_yaw=exp.initial_yaw)


def run_experiment(exp: Experiment, controllers: tuple[str, ...] | None = None,
                   **kw) -> dict[str, AttAltTrajectory]:
    """Fly every controller of ``exp`` (or ``controllers``) in one process."""
    out = {}
    for c in controllers or exp.controllers:
        refs, dist = schedules(exp)
        out[c] = run_attalt_loop(loop_config(exp, c, **kw), refs, dist, exp.duration)
    return out


def step_axes(exp: Experiment) -> list[tuple[str, int, float, float, float]]:
    """(axis name, index, t_step [s], y0, y1) of every axis that steps between references."""
    steps = []
    for (_t0, e0, z0), (t1, e1, z1) in zip(exp.references[:-1], exp.references[1:],
                                           strict=True):
        for i in range(3):
            if abs(e1[i] - e0[i]) > 1e-12:
                steps.append((AXIS_NAMES[i], i, t1, float(e0[i]), float(e1[i])))
        if abs(z1 - z0) > 1e-12:
            steps.append(("altitude", 3, t1, float(z0), float(z1)))
    return steps


def axis_signal(tr: AttAltTrajectory, i: int, estimate: bool = False) -> np.ndarray:
    """Axis ``i`` (roll, pitch, yaw [rad], altitude [m]) of a trajectory (true or estimate)."""
    if i < 3:
        return (tr.euler_est if estimate else tr.euler)[:, i]
    return tr.z_est if estimate else tr.z


Step = tuple[str, int, float, float, float, float]  # axis, index, t_step, y0, y1, t_end [s]


def experiment_steps(exp: Experiment) -> list[Step]:
    """:func:`step_axes` of ``exp`` with the end of each step's window: the next reference
    entry's time (``inf``: the end of the run)."""
    out = []
    for name, i, ts, y0, y1 in step_axes(exp):
        nxt = [t for t, *_ in exp.references if t > ts]
        out.append((name, i, ts, y0, y1, nxt[0] if nxt else math.inf))
    return out


def reference_steps(tr: AttAltTrajectory, tol: float = 1e-9) -> list[Step]:
    """The steps of a trajectory's own reference series (a bag's): every tick where an axis's
    reference changes by more than ``tol`` [rad | m] from the tick before; the window ends at
    the next tick where any axis's reference changes (``inf``: the end of the run)."""
    ref = np.column_stack([tr.euler_ref, tr.z_ref])
    ticks = np.flatnonzero(np.any(np.abs(np.diff(ref, axis=0)) > tol, axis=1)) + 1
    out = []
    for k, j in enumerate(ticks):
        end = float(tr.t[ticks[k + 1]]) if k + 1 < ticks.size else math.inf
        for i in range(4):
            if abs(ref[j, i] - ref[j - 1, i]) > tol:
                out.append((AXIS_NAMES[i], i, float(tr.t[j]), float(ref[j - 1, i]),
                            float(ref[j, i]), end))
    return out


def run_metrics(tr: AttAltTrajectory, steps: list[Step], metrics: str = "step",
                hover_from: float = 1.0) -> dict:
    """Metrics of one run: per step (see :func:`experiment_steps`) the 2 % settling time [s]
    within its window and the overshoot [%]; with ``metrics="hover"`` per axis the ranges
    max |y - y_ref| [deg | m] after ``hover_from`` [s] of the true attitude and altitude and of
    the controller's estimate (``range_measured``: left out when the run holds no estimate, as
    a bag does), and the standard deviation of the true error."""
    r: dict = {"saturated_fraction": float(tr.saturated.mean())}
    if metrics == "step":
        for name, i, ts, y0, y1, end in steps:
            m = tr.t < (end if math.isfinite(end) else tr.t[-1] + 1e-9)
            y = axis_signal(tr, i)[m]
            s = settling_time(tr.t[m], y, ts, y0, y1)
            over = 100.0 * max(0.0, float(np.max((y[tr.t[m] >= ts] - y1) * np.sign(y1 - y0))))
            r[name] = {"settling_time_s": s, "overshoot_pct": over / abs(y1 - y0),
                       "step": [y0, y1]}
        return r
    for i, name in enumerate(AXIS_NAMES):
        ref = tr.euler_ref[:, i] if i < 3 else tr.z_ref
        scale = 180.0 / math.pi if i < 3 else 1.0
        r[name] = {"range_true": scale * hover_range(tr.t, axis_signal(tr, i), ref, hover_from),
                   "std_true": scale * float(np.std(
                       (axis_signal(tr, i) - ref)[tr.t >= hover_from]))}
        est = axis_signal(tr, i, True)
        if not np.all(np.isnan(est)):
            r[name]["range_measured"] = scale * hover_range(tr.t, est, ref, hover_from)
    return r


def report(exp: Experiment, runs: dict[str, AttAltTrajectory]) -> dict:
    """:func:`run_metrics` of every run against the steps of ``exp``'s references (the window
    of a step: to the next reference entry or the end), or its hover metrics after
    ``hover_from_s``."""
    steps = experiment_steps(exp)
    return {c: run_metrics(tr, steps, exp.metrics, exp.hover_from) for c, tr in runs.items()}


#: what a paper-003 trajectory is read from (besides REFERENCE_TOPIC, when the bag has it)
BAG_REQUIRED = ("/sim/odom", "/control/wrench_demand", "/motors/command")


def bag_trajectory(path: str | Path, airframe: str, controller: str = "",
                   exp: Experiment | None = None) -> tuple[AttAltTrajectory, list[str], dict]:
    """A paper-003 run read back from a bag (of :data:`quad_control.ros.pipeline_attalt.
    BAG_TOPICS`, or ``ros2 bag record`` of the same topics), its warnings and per-topic
    message counts.

    Per control tick (the stamps of ``/control/wrench_demand``): the true attitude and
    altitude from the ``/sim/odom`` of the same stamp, U from the demand, the rotor commands
    from ``/motors/command`` (saturated: a command at 0 or T_max of ``airframe``), the
    reference from the latest ``/control/attitude_altitude_reference`` stamped at or before
    the tick (what the controller tracked; from ``exp``'s references when the bag has none).
    The estimate is not recorded: ``euler_est`` and ``z_est`` are NaN. Messages that do not
    decode, are not finite or hold no unit quaternion are refused and counted in the
    warnings.

    Raises:
        InputError: A needed topic is missing or unusable (named), the bag has no reference
            and no ``exp`` is given, or a control tick has no ``/sim/odom`` sample.
    """
    af = load_airframe(airframe)
    b = load_bag(path, BAG_REQUIRED, (REFERENCE_TOPIC,), n_rotors=int(af.thrust_max.size))
    warnings = list(b.warnings)

    def stamp(m) -> float:
        return stamp_ns(m) / 1e9

    odom = {}
    for m in b.topics["/sim/odom"]:
        o = m.pose.pose.orientation
        odom[stamp(m)] = (euler_from_quat(np.array([o.x, o.y, o.z, o.w])),
                          (m.pose.pose.position.x, m.pose.pose.position.y,
                           m.pose.pose.position.z))
    demand = []
    for m in b.topics["/control/wrench_demand"]:
        w = m.wrench
        demand.append((stamp(m), np.array([w.force.z, w.torque.x, w.torque.y, w.torque.z])))
    t = np.array([d[0] for d in demand])
    missing = [x for x in t if x not in odom]
    if missing:
        raise InputError(f"bag {path}: /sim/odom has no sample at {len(missing)} control ticks "
                         f"(first t = {missing[0]:.3f} s)")
    cmd = np.array([rotor_efforts(m) for m in b.topics["/motors/command"]][:t.size], float)
    if cmd.shape[0] != t.size:
        raise InputError(f"bag {path}: /motors/command has {cmd.shape[0]} usable messages for "
                         f"{t.size} control ticks")
    refs = sorted((stamp(m), m) for m in b.topics.get(REFERENCE_TOPIC, []))
    if refs:
        times = np.array([r[0] for r in refs])
        k = np.searchsorted(times, t + 1e-12, side="right") - 1
        if k[0] < 0:
            warnings.append(f"{REFERENCE_TOPIC}: no reference before t = {times[0]:.3f} s; "
                            f"the {int(np.sum(k < 0))} control ticks before it are left out")
            keep = k >= 0
            t, k, cmd = t[keep], k[keep], cmd[keep]
            demand = [d for d, kk in zip(demand, keep, strict=True) if kk]
        ref_e = []
        for m in (refs[j][1] for j in k):
            q = m.pose.orientation
            ref_e.append((euler_from_quat(np.array([q.x, q.y, q.z, q.w])), m.pose.position.z))
        euler_ref = np.array([r[0] for r in ref_e], float)
        z_ref = np.array([r[1] for r in ref_e], float)
    elif exp is not None:
        rr = [[r for r in exp.references if r[0] <= x + 1e-12][-1] for x in t]
        euler_ref = np.array([r[1] for r in rr])
        z_ref = np.array([r[2] for r in rr])
    else:
        raise InputError(f"bag {path}: needed topic {REFERENCE_TOPIC} missing or empty (the "
                         "reference the attitude_altitude_controller tracked); the bag has: "
                         + ", ".join(sorted(b.counts)))
    eu = np.unwrap(np.array([odom[x][0] for x in t]).reshape(-1, 3), axis=0)
    pos = np.array([odom[x][1] for x in t]).reshape(-1, 3)
    sat = np.any((cmd <= 1e-9) | (cmd >= af.thrust_max - 1e-9), axis=1)
    nan = np.full(t.size, np.nan)
    tr = AttAltTrajectory(controller=controller, t=t, euler=eu, z=pos[:, 2],
                          euler_est=np.full((t.size, 3), np.nan), z_est=nan,
                          euler_ref=euler_ref, z_ref=z_ref,
                          u=np.array([d[1] for d in demand]).reshape(-1, 4), thrust_cmd=cmd,
                          saturated=sat, ctrl_state=np.zeros((t.size, 0)), position=pos)
    return tr, warnings, dict(b.counts)


def trajectory_from_bag(path: str | Path, exp: Experiment, controller: str) -> AttAltTrajectory:
    """The run of ``exp`` flown by ``controller`` read back from its bag (see
    :func:`bag_trajectory`)."""
    return bag_trajectory(path, exp.airframe, controller, exp)[0]
