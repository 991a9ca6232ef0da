"""What the adaptation buys: paper 003's controllers on perturbed vehicles, in one process.

Each run draws a true vehicle (mass x U(0.75, 1.25), each principal inertia x U(0.8, 1.2)) and a
constant body torque (roll and pitch U(-0.15, 0.15) N m, yaw U(-0.05, 0.05) N m, from t = 0),
all from one PCG64 stream seeded by (seed, run index); the controllers keep the nominal
airframe. The vehicle starts in hover at 1 m, the altitude reference steps to 1.5 m at 0.5 s,
attitude references stay 0. Steady-state errors are the mean absolute errors in the window
[``window_s``, duration]: altitude |z - z_d| [m] and attitude |e| = sqrt(e_phi^2 + e_theta^2 +
e_psi^2) [deg] of the true vehicle; and the integrals of the same absolute errors over the
whole run (IAE [m s], [deg s]: how much error the disturbance and the step cause at all).
``quad paper003 montecarlo`` prints how often each
controller has the smallest error.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from quad_control.attitude_altitude.experiment import experiment_from_dict, loop_config, schedules
from quad_control.config import load_airframe
from quad_control.loop.stages_attalt import run_attalt_loop
from quad_sim.airframe import Airframe

CONTROLLERS = ("aibc", "aibc_fixed", "tlc_pid", "integral_lqr")
DURATION_S = 5.0
WINDOW_S = 4.0


def draw(seed: int, index: int) -> dict:
    """The perturbation of run ``index``: mass and inertia scales, torque [N m]."""
    rng = np.random.default_rng([seed, index])
    return {"mass_scale": float(rng.uniform(0.75, 1.25)),
            "inertia_scale": rng.uniform(0.8, 1.2, 3).tolist(),
            "torque_nm": [float(rng.uniform(-0.15, 0.15)), float(rng.uniform(-0.15, 0.15)),
                          float(rng.uniform(-0.05, 0.05))]}


def perturbed(af: Airframe, mass_scale: float, inertia_scale) -> Airframe:
    """The true vehicle: scaled mass and principal inertias (rotors unchanged)."""
    j = af.inertia * np.asarray(inertia_scale, float)[:, None] ** 0.5 \
        * np.asarray(inertia_scale, float)[None, :] ** 0.5
    return replace(af, mass=af.mass * mass_scale, inertia=j)


def run_one(airframe: str, seed: int, index: int,
            controllers: tuple[str, ...] = CONTROLLERS) -> dict:
    """One run: the draw and, per controller, the steady-state errors."""
    d = draw(seed, index)
    af = load_airframe(airframe)
    plant = perturbed(af, d["mass_scale"], d["inertia_scale"])
    exp = experiment_from_dict({
        "duration_s": DURATION_S, "airframe": airframe, "initial": {"altitude_m": 1.0},
        "references": [{"t_s": 0.0, "altitude_m": 1.0}, {"t_s": 0.5, "altitude_m": 1.5}],
        "disturbances": [{"t_start_s": 0.0, "t_end_s": DURATION_S + 1.0,
                          "torque_nm": d["torque_nm"]}],
        "controllers": list(controllers)}, "montecarlo")
    out = {"index": index, **d}
    for c in controllers:
        refs, dist = schedules(exp)
        tr = run_attalt_loop(loop_config(exp, c, plant_airframe=plant), refs, dist,
                             exp.duration)
        m = tr.t >= WINDOW_S
        ez = float(np.mean(np.abs(tr.z[m] - tr.z_ref[m])))
        ea = float(np.mean(np.linalg.norm(tr.euler[m] - tr.euler_ref[m], axis=1)))
        dt = float(tr.t[1] - tr.t[0])
        iz = float(np.sum(np.abs(tr.z - tr.z_ref)) * dt)
        ia = float(np.sum(np.linalg.norm(tr.euler - tr.euler_ref, axis=1)) * dt)
        ok = bool(np.all(np.isfinite(tr.z)) and abs(tr.z[-1]) < 100)
        out[c] = {"altitude_m": ez if ok else math.inf,
                  "attitude_deg": math.degrees(ea) if ok else math.inf,
                  "altitude_iae_m_s": iz if ok else math.inf,
                  "attitude_iae_deg_s": math.degrees(ia) if ok else math.inf}
    return out


def run_job(job: tuple) -> dict:
    """:func:`run_one` of a ``(airframe, seed, index)`` job: the task that
    :func:`quad_control.tools.montecarlo.run_jobs` hands to its workers (the index third)."""
    airframe, seed, index = job
    return run_one(airframe, seed, index)


def summarise(runs: list[dict], controllers: tuple[str, ...] = CONTROLLERS) -> dict:
    """Per controller: share of runs with the smallest altitude / attitude / both errors,
    median and 95th percentile of each error."""
    res: dict = {"runs": len(runs)}

    def best(r: dict, c: str, key: str) -> bool:
        return all(r[c][key] < r[o][key] for o in controllers if o != c)

    for c in controllers:
        za = np.array([r[c]["altitude_m"] for r in runs])
        aa = np.array([r[c]["attitude_deg"] for r in runs])
        best_z = [all(r[c]["altitude_m"] < r[o]["altitude_m"] for o in controllers if o != c)
                  for r in runs]
        best_a = [all(r[c]["attitude_deg"] < r[o]["attitude_deg"] for o in controllers
                      if o != c) for r in runs]
        res[c] = {"best_altitude_share": float(np.mean(best_z)),
                  "best_attitude_share": float(np.mean(best_a)),
                  "best_both_share": float(np.mean(np.logical_and(best_z, best_a))),
                  "altitude_median_m": float(np.median(za)),
                  "altitude_p95_m": float(np.percentile(za, 95)),
                  "attitude_median_deg": float(np.median(aa)),
                  "attitude_p95_deg": float(np.percentile(aa, 95)),
                  "best_altitude_iae_share": float(np.mean([best(r, c, "altitude_iae_m_s")
                                                            for r in runs])),
                  "best_attitude_iae_share": float(np.mean([best(r, c, "attitude_iae_deg_s")
                                                            for r in runs])),
                  "altitude_iae_median_m_s": float(np.median([r[c]["altitude_iae_m_s"]
                                                              for r in runs])),
                  "attitude_iae_median_deg_s": float(np.median([r[c]["attitude_iae_deg_s"]
                                                                for r in runs]))}
    return res
