"""``quad bench --inprocess``: physics steps per second of the in-process closed loop.

Prints, in the same run, a physics-only baseline (the dynamics with constant commands) so the
controller's share of the cost is visible as a ratio.
"""

from __future__ import annotations

import time

from quad_control.config import load_airframe
from quad_control.loop.closed_loop import ClosedLoop
from quad_control.loop.configuration import build_config
from quad_control.loop.scenario import load_scenario
from quad_sim.dynamics import QuadrotorDynamics


def bench_inprocess(scenario_path: str, repeat: int = 3) -> dict:
    sc = load_scenario(scenario_path)
    cfg = build_config(sc)
    n_steps = round(sc.duration * sc.physics_rate_hz)
    best = float("inf")
    for _ in range(repeat):
        loop = ClosedLoop(cfg)
        t0 = time.perf_counter()
        loop.run(sc)
        best = min(best, time.perf_counter() - t0)
    dyn = QuadrotorDynamics(load_airframe(sc.airframe), 1.0 / sc.physics_rate_hz)
    t0 = time.perf_counter()
    dyn.step(n_steps)
    phys = time.perf_counter() - t0
    return {
        "physics_steps": n_steps,
        "physics_hz": sc.physics_rate_hz,
        "closed_loop_steps_per_s": n_steps / best,
        "real_time_factor": sc.duration / best,
        "physics_only_steps_per_s": n_steps / phys,
        "cascade_hz": cfg.cascade.rate_hz,
        "rate_hz": cfg.rate_hz,
    }


def print_inprocess(r: dict, repeat: int) -> None:
    """The figures of :func:`bench_inprocess` on the terminal."""
    print(f"in-process closed loop ({r['physics_steps']} physics steps at "
          f"{r['physics_hz']:.0f} Hz, cascade "
          f"{r['cascade_hz']:.0f} Hz, rate loop {r['rate_hz']:.0f} Hz, best of {repeat}):")
    print(f"  closed loop : {r['closed_loop_steps_per_s']:10.0f} physics steps/s   "
          f"real-time factor {r['real_time_factor']:.1f}")
    print(f"  physics only: {r['physics_only_steps_per_s']:10.0f} steps/s   "
          f"(closed loop / physics only = "
          f"{r['closed_loop_steps_per_s'] / r['physics_only_steps_per_s']:.2f})")
