"""``quad bench --inprocess``: physics steps per second of the in-process closed loop.

Prints, in the same run, a physics-only baseline (the dynamics with constant commands) so the
controller's share of the cost is visible as a ratio, and, when RotorPy is importable, RotorPy's
closed loop at the same physics rate (:func:`rotorpy_runner`) and the ratio to it.

RotorPy is an optional reference, not a dependency: ``pip install rotorpy==3.0.0`` (it brings
gymnasium, pandas, cvxopt, ...). What is compared: both simulate a quadrotor at 1 kHz physics
(``physics_rate_hz`` of the scenario) with a closed loop around it. Ours flies the scenario
(the paper-000 step by default: x500, mo-cap and IMU models with noise, latency and dropouts,
estimator, cascade at 250 Hz, rate loop at 250 Hz, mixer, motor lag, RK4); RotorPy flies its
Crazyflie hovering (``HoverTraj``) under its own ``SE3Control`` through its ``Environment``
with ``sim_rate`` = the same physics rate (its controller, IMU and mo-cap models run at every
physics step; its rigid body is integrated by ``scipy.integrate.solve_ivp``), no plots, no
animation. Both are timed around the run alone (construction excluded), in wall time and
in CPU time of the process (the fairer figure on a loaded machine: both are single-threaded),
the runs of the two alternating so that they see the same machine state.
"""

from __future__ import annotations

import time

from quad_control.config import load_airframe
from quad_control.loop.closed_loop import ClosedLoop
from quad_control.loop.configuration import build_config
from quad_control.loop.scenario import load_scenario
from quad_sim.dynamics import QuadrotorDynamics

#: simulated seconds of each RotorPy run (RotorPy runs about 600 steps/s at 1 kHz)
ROTORPY_SECONDS = 2.0


def rotorpy_runner(physics_hz: float = 1000.0, seconds: float = ROTORPY_SECONDS):
    """A function that flies RotorPy once and returns (physics steps, wall [s], CPU [s]): a
    Crazyflie hovering under ``SE3Control`` in an ``Environment`` at ``sim_rate =
    physics_hz`` [Hz] for ``seconds`` [s] of simulated time (construction not timed); None
    when RotorPy is not installed."""
    try:
        import numpy as np
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.environments import Environment
        from rotorpy.trajectories.hover_traj import HoverTraj
        from rotorpy.vehicles.crazyflie_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:
        return None

    def once() -> tuple[int, float, float]:
        x0 = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]),
              "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, 1788.53)}
        env = Environment(vehicle=Multirotor(quad_params, initial_state=x0),
                          controller=SE3Control(quad_params),
                          trajectory=HoverTraj(x0=np.zeros(3)), sim_rate=physics_hz)
        t0, c0 = time.perf_counter(), time.process_time()
        out = env.run(t_final=seconds, use_mocap=False, plot=False, animate_bool=False,
                      verbose=False)
        return len(out["time"]) - 1, time.perf_counter() - t0, time.process_time() - c0

    return once


def bench_inprocess(scenario_path: str, repeat: int = 3, rotorpy: bool = False) -> dict:
    """Closed loop and physics only, best of ``repeat`` each (wall time; CPU time too). With
    ``rotorpy`` (and RotorPy importable), ``repeat`` RotorPy runs alternate with the closed-loop
    runs, so both see the same machine state: ``rotorpy`` (version, steps/s wall and CPU) and
    ``ratio_to_rotorpy`` (wall) / ``ratio_to_rotorpy_cpu`` (None without RotorPy)."""
    sc = load_scenario(scenario_path)
    cfg = build_config(sc)
    n_steps = round(sc.duration * sc.physics_rate_hz)
    rp_once = rotorpy_runner(sc.physics_rate_hz) if rotorpy else None
    best = best_cpu = float("inf")
    rp_best = rp_cpu = float("inf")
    rp_steps = 0
    for _ in range(repeat):
        loop = ClosedLoop(cfg)
        t0, c0 = time.perf_counter(), time.process_time()
        loop.run(sc)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
        if rp_once is not None:
            rp_steps, w, c = rp_once()
            rp_best, rp_cpu = min(rp_best, w), min(rp_cpu, c)
    dyn = QuadrotorDynamics(load_airframe(sc.airframe), 1.0 / sc.physics_rate_hz)
    t0 = time.perf_counter()
    dyn.step(n_steps)
    phys = time.perf_counter() - t0
    closed = n_steps / best
    rp = None
    if rp_once is not None:
        import importlib.metadata

        rp = {"version": importlib.metadata.version("rotorpy"), "steps": rp_steps,
              "physics_hz": sc.physics_rate_hz, "steps_per_s": rp_steps / rp_best,
              "steps_per_cpu_s": rp_steps / rp_cpu}
    return {
        "physics_steps": n_steps,
        "physics_hz": sc.physics_rate_hz,
        "closed_loop_steps_per_s": closed,
        "closed_loop_steps_per_cpu_s": n_steps / best_cpu,
        "closed_loop_runs": repeat,
        "real_time_factor": sc.duration / best,
        "physics_only_steps_per_s": n_steps / phys,
        "cascade_hz": cfg.cascade.rate_hz,
        "rate_hz": cfg.rate_hz,
        "rotorpy": rp,
        "rotorpy_asked": rotorpy,
        "rotorpy_steps_per_s": rp["steps_per_s"] if rp else None,
        "ratio_to_rotorpy": closed / rp["steps_per_s"] if rp else None,
        "ratio_to_rotorpy_cpu": n_steps / best_cpu / rp["steps_per_cpu_s"] if rp else None,
    }


def print_inprocess(r: dict, repeat: int) -> None:
    """The figures of :func:`bench_inprocess` on the terminal."""
    print(f"in-process closed loop ({r['physics_steps']} physics steps at "
          f"{r['physics_hz']:.0f} Hz, cascade "
          f"{r['cascade_hz']:.0f} Hz, rate loop {r['rate_hz']:.0f} Hz, "
          f"best of {r['closed_loop_runs']}):")
    print(f"  closed loop : {r['closed_loop_steps_per_s']:10.0f} physics steps/s   "
          f"real-time factor {r['real_time_factor']:.1f}")
    print(f"  physics only: {r['physics_only_steps_per_s']:10.0f} steps/s   "
          f"(closed loop / physics only = "
          f"{r['closed_loop_steps_per_s'] / r['physics_only_steps_per_s']:.2f})")
    rp = r.get("rotorpy")
    if rp is None and not r.get("rotorpy_asked"):
        return
    if rp is None:
        print("  RotorPy     : not installed (pip install rotorpy==3.0.0 for the reference)")
        return
    print(f"  RotorPy {rp['version']}: {rp['steps_per_s']:10.0f} physics steps/s   "
          f"(Crazyflie hovering, SE3Control, sim_rate {rp['physics_hz']:.0f} Hz, "
          f"{rp['steps']} steps, best of {repeat}, alternating with the closed-loop runs)")
    print(f"  closed loop / RotorPy = {r['ratio_to_rotorpy']:.1f}x wall time, "
          f"{r['ratio_to_rotorpy_cpu']:.1f}x CPU time ({r['closed_loop_steps_per_cpu_s']:.0f} "
          f"vs {rp['steps_per_cpu_s']:.0f} steps per CPU second)")
