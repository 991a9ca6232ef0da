"""Every controller of the package on one manoeuvre: paper 000's step on the x500, in process.

Flown on the same vehicle, sensors (the scenario's noise seed) and estimator:

* ``cascade + rate PID``: paper 000's PX4-like cascade (5)-(7) with the inverse mixer (16),
  the ``baseline`` variant as shipped;
* ``cascade + rate PID, PX4 mixer``: the same with PX4's desaturating mixer (MC_AIRMODE 0,
  the ``px4_mixer`` variant);
* ``cascade + C_RP, PX4 mixer``: the same cascade over paper 001's robust rate controller
  (``config/rate/<airframe>_robust.yaml``, ``quad synth-rate``);
* ``position loop + <paper-003 controller>, PX4 mixer``: paper 000's position/velocity loop
  (5)-(6) with the cascade's gains
  (:class:`~quad_control.attitude_altitude.position_outer.PositionOuterLoop`, tilt references
  limited to 45 deg) giving the attitude and altitude references of paper 003's AIBC, TLC PID
  and integral LQR (gains ``config/attitude_altitude/<airframe>.yaml``).

The paper-003 rows use PX4's mixer because with the inverse mixer's plain clipping they lose
the x500 on this step: the 2 m climb saturates U1 and the 30 deg yaw step U4, and the clipped
allocation leaves no roll and pitch authority; PX4's mixer keeps roll and pitch first.

Per run: for x2, x3 and yaw, the 10-90 % rise time, the 2 % settling time and the overshoot
(:func:`quad_control.analysis.metrics.step_metrics`), the largest tilt and the share of
saturated ticks; a run whose tilt exceeds 90 deg is marked lost. ``quad paper003 compare
--out DIR`` prints the table and writes ``compare.json`` and a figure.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from quad_control.analysis.metrics import step_metrics
from quad_control.attitude_altitude.base import controller_from_gains, load_gains
from quad_control.attitude_altitude.position_outer import PositionOuterLoop
from quad_control.config import CONFIG_DIR, default_params
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.configuration import build_config, node_parameters
from quad_control.loop.scenario import load_scenario
from quad_control.loop.stages import WrenchSchedule
from quad_control.loop.stages_attalt import AttAltLoopConfig, run_attalt_loop
from quad_sim.rotation import euler_from_quat

SCENARIO = CONFIG_DIR / "experiments" / "paper000_step.yaml"
PAPER003 = ("aibc", "tlc_pid", "integral_lqr")
AXES = (("x2", 1), ("x3", 2), ("yaw", None))
PX4_MIXER = "px4_airmode0"
LOST_TILT_DEG = 90.0


def _signals(t, position, yaw, scenario) -> dict:
    """{axis: (y, y_sp)}: positions [m], yaw [deg] (unwrapped)."""
    sps = [scenario.setpoint_at(float(x)) for x in t]
    p_sp = np.array([s.position for s in sps])
    y_sp = np.degrees(np.unwrap(np.array([s.yaw for s in sps])))
    return {name: ((np.degrees(np.unwrap(yaw)), y_sp) if i is None
                   else (position[:, i], p_sp[:, i])) for name, i in AXES}


def _metrics(t, sig: dict, t_step: float, saturated, tilt_deg: float) -> dict:
    m: dict = {name: step_metrics(t, y, ysp, t_step) for name, (y, ysp) in sig.items()}
    m["saturation_fraction"] = float(np.mean(saturated))
    m["max_tilt_deg"] = tilt_deg
    m["lost"] = bool(tilt_deg > LOST_TILT_DEG)
    return m


def _max_tilt_deg(euler: np.ndarray) -> float:
    """Largest roll or pitch [deg] of (n, 3) ZYX angles [rad] (unwrapped: a flip shows)."""
    return float(np.degrees(np.max(np.abs(euler[:, :2])))) if euler.size else 0.0


def position_node_parameters(sc, controller: str, gains: str | None = None
                             ) -> dict[str, dict]:
    """The parameters of paper 003's four nodes flying scenario ``sc`` (its setpoints,
    disturbances, sensors, estimator and position gains: those of its ``baseline`` variant)
    with ``controller`` under the position loop (``position_loop: true``) and PX4's mixer;
    :func:`run_position_inprocess` is built from the same parameters."""
    params = node_parameters(sc, "baseline")
    cas = params["cascade_controller"]
    aa = default_params("attitude_altitude_controller")
    aa.update(airframe=sc.airframe, controller=controller, gains=gains or sc.airframe,
              rate_hz=float(params["sensor_emulator"]["imu.rate_hz"]), position_loop=True,
              references=[], sync="lockstep")
    for k in aa:
        if k.startswith("estimator.") or k in ("setpoints", "kp_pos", "kp_vel", "ki_vel",
                                               "kd_vel", "n_vel"):
            aa[k] = cas[k]
    ds = dict(params["dynamics_sim"], start_graph="attitude_altitude")
    mx = dict(params["mixer"], strategy=PX4_MIXER)
    return {"dynamics_sim": ds, "sensor_emulator": dict(params["sensor_emulator"]),
            "attitude_altitude_controller": aa, "mixer": mx}


def run_position_inprocess(sc, controller: str, gains: str | None = None):
    """``sc`` flown in process by ``controller`` under the position loop, PX4's mixer (the
    loop of :func:`position_node_parameters`)."""
    params = position_node_parameters(sc, controller, gains)
    aa = params["attitude_altitude_controller"]
    base = build_config(sc, "baseline")
    af = base.airframe
    ts = 1.0 / float(aa["rate_hz"])
    ctrl = controller_from_gains(controller, af, ts, load_gains(str(aa["gains"])))
    cfg = AttAltLoopConfig(af, ctrl, base.mocap, base.imu, base.estimator,
                           mixer=str(params["mixer"]["strategy"]),
                           physics_rate_hz=sc.physics_rate_hz,
                           truth_rate_hz=float(params["dynamics_sim"]["truth_rate_hz"]),
                           initial_position=tuple(float(x) for x in sc.initial_position),
                           initial_yaw=sc.initial_yaw)
    outer = PositionOuterLoop.from_params(aa, af.mass, af.gravity, ts)
    return run_attalt_loop(cfg, None, WrenchSchedule.from_scenario(sc), sc.duration, outer)


def compare(scenario_path=SCENARIO, gains: str | None = None) -> tuple[dict, dict]:
    """(metrics per run, (t, signals) per run) for the runs of the module docstring."""
    sc = load_scenario(scenario_path)
    runs, sigs = {}, {}
    robust = CONFIG_DIR / "rate" / f"{sc.airframe}_robust.yaml"
    px4 = {"mixer": {"strategy": PX4_MIXER}}
    cascade_runs = [("cascade + rate PID", None),
                    ("cascade + rate PID, PX4 mixer", px4)]
    if robust.is_file():
        cascade_runs.append(("cascade + C_RP, PX4 mixer",
                             {**px4, "rate_controller": {"type": "statespace",
                                                         "statespace.design": str(robust)}}))
    for label, over in cascade_runs:
        tr = run_inprocess(sc, "baseline", over)
        eu = np.unwrap(np.array([euler_from_quat(q) for q in tr.quaternion]), axis=0)
        sigs[label] = (tr.t, _signals(tr.t, tr.position, tr.yaw, sc))
        runs[label] = _metrics(tr.t, sigs[label][1], sc.step_time, tr.saturated,
                               _max_tilt_deg(eu))
    for c in PAPER003:
        tr = run_position_inprocess(sc, c, gains)
        label = f"position loop + {c}, PX4 mixer"
        sigs[label] = (tr.t, _signals(tr.t, tr.position, tr.euler[:, 2], sc))
        runs[label] = _metrics(tr.t, sigs[label][1], sc.step_time, tr.saturated,
                               _max_tilt_deg(tr.euler))
    return runs, sigs


def _cell(v, nd: int = 2) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{nd}f}"


def table_rows(runs: dict) -> tuple[list[str], list[list[str]]]:
    """Columns and rows of the comparison table (a lost run: 'lost' in every cell)."""
    cols = ["run"] + [f"{a} {k}" for a, _ in AXES for k in ("rise [s]", "settle [s]", "over [%]")]
    cols += ["max tilt [deg]", "saturated [%]"]
    rows = []
    for label, m in runs.items():
        row = [label]
        for a, _ in AXES:
            row += (["lost"] * 3 if m["lost"] else
                    [_cell(m[a]["rise_time_s"]), _cell(m[a]["settling_time_s"]),
                     _cell(m[a]["overshoot_pct"], 1)])
        row += [_cell(m["max_tilt_deg"], 1), _cell(100.0 * m["saturation_fraction"], 1)]
        rows.append(row)
    return cols, rows


def print_table(runs: dict) -> None:
    cols, rows = table_rows(runs)
    w = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
    print("  ".join(c.rjust(w[i]) if i else c.ljust(w[i]) for i, c in enumerate(cols)))
    for r in rows:
        print("  ".join(x.rjust(w[i]) if i else x.ljust(w[i]) for i, x in enumerate(r)))


def plot(sigs: dict, runs: dict, path: Path, title: str, fmt: str = "png") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True, layout="constrained")
    for k, (name, _) in enumerate(AXES):
        ax = axes[k]
        for j, (label, (t, s)) in enumerate(sigs.items()):
            if runs[label]["lost"]:
                continue
            ax.plot(t, s[name][0], label=label, lw=1.2, ls="-" if j < 3 else "--")
        t0, s0 = next(iter(sigs.values()))
        ax.plot(t0, s0[name][1], "k:", lw=1, label="setpoint")
        ax.set_ylabel(f"{name} [{'deg' if name == 'yaw' else 'm'}]")
        ax.grid(alpha=0.3)
    lost = [lb for lb, m in runs.items() if m["lost"]]
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title + (f"\nlost (not drawn): {', '.join(lost)}" if lost else ""), fontsize=9)
    out = path.with_suffix("." + fmt)
    fig.savefig(out, format=fmt, dpi=120)
    plt.close(fig)
    return out


def cmd_compare(args) -> int:
    out = Path(args.out)
    runs, sigs = compare(args.scenario, args.gains)
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json.dumps(runs, indent=1, default=float))
    fig = plot(sigs, runs, out / "compare",
               f"{Path(args.scenario).stem}: every controller of the package (in process)",
               args.format)
    print_table(runs)
    print(f"wrote {out / 'compare.json'}, {fig}")
    return 0


__all__ = ["cmd_compare", "compare", "print_table", "table_rows"]
