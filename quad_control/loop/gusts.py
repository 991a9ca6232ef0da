"""Turbulence as a seeded random disturbance wrench (the scenario's ``gusts`` key).

Wind on a hovering multirotor acts as a force on the airframe and, through blade flapping and
the offset of the centre of pressure, as a torque. The gust model is the first-order form of
the Dryden spectrum: per axis a stationary first-order Gauss-Markov process with standard
deviation sigma and correlation time T_c,

    x_{k+1} = a x_k + sigma sqrt(1 - a^2) w_k,   a = exp(-h / T_c),   w_k ~ N(0, 1),

sampled every ``hold_s`` = h and held in between (so its power spectrum is flat up to about
1 / (2 pi T_c) and falls with -20 dB/decade above). The process starts in its stationary
distribution, x_0 ~ N(0, sigma^2). Force components are in the world frame [N], torques in
the body frame [N m], like every other disturbance window. The windows are generated when the
scenario is loaded, from ``seed`` alone (independent of the sensor-noise seed), so every
variant of an experiment, the in-process loop and the ROS pipeline see the same gusts.

Scenario syntax (all keys validated)::

    gusts:
      t_start_s: 1.0          # [s], within the run
      t_end_s: 31.0           # [s], > t_start_s (clipped to the run's end)
      hold_s: 0.02            # [s] sample-and-hold step, [0.001, 1]
      correlation_s: 0.5      # [s] T_c, [0.001, 100]
      force_std_n: [0.3, 0.3, 0.2]       # [N] world, each in [0, 1e3]
      torque_std_nm: [0.03, 0.03, 0.01]  # [N m] body, each in [0, 1e2]
      seed: 1                 # integer >= 0
"""

from __future__ import annotations

import math

import numpy as np

from quad_sim.validation import InputError, check_keys, check_range, check_vector

KEYS = ("t_start_s", "t_end_s", "hold_s", "correlation_s", "force_std_n", "torque_std_nm",
        "seed")
MAX_WINDOWS = 200_000  # a longer schedule is refused (it would be a huge parameter)


def gust_samples(n: int, hold: float, correlation: float, std: np.ndarray,
                 seed: int) -> np.ndarray:
    """(n, len(std)) samples of the stationary first-order Gauss-Markov process above."""
    std = np.asarray(std, float)
    rng = np.random.default_rng(seed)
    w = rng.standard_normal((n, std.size))
    a = math.exp(-hold / correlation)
    b = math.sqrt(1.0 - a * a)
    x = np.empty((n, std.size))
    x[0] = std * w[0]
    for k in range(1, n):
        x[k] = a * x[k - 1] + b * std * w[k]
    return x


def gust_windows(raw, duration: float, f: str) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
    """The ``gusts`` mapping as (t_start [s], t_end [s], force world [N], torque body [N m])
    windows, contiguous, one per hold step; ``[]`` when ``raw`` is None. Refusals
    (:class:`InputError`) name the key and the bound."""
    if raw is None:
        return []
    if not isinstance(raw, dict):
        raise InputError(f"{f}: expected a mapping with keys {list(KEYS)}")
    check_keys(f, raw.keys(), KEYS)
    for k in ("t_end_s", "correlation_s"):
        if k not in raw:
            raise InputError(f"{f}: missing key '{k}'")
    t0 = check_range(f"{f}.t_start_s", raw.get("t_start_s", 0.0), 0.0, duration)
    t1 = min(check_range(f"{f}.t_end_s", raw["t_end_s"], t0, math.inf, lo_open=True), duration)
    hold = check_range(f"{f}.hold_s", raw.get("hold_s", 0.02), 0.001, 1.0)
    corr = check_range(f"{f}.correlation_s", raw["correlation_s"], 0.001, 100.0)
    fstd = check_vector(f"{f}.force_std_n", raw.get("force_std_n", [0, 0, 0]), 3, 0.0, 1e3)
    tstd = check_vector(f"{f}.torque_std_nm", raw.get("torque_std_nm", [0, 0, 0]), 3, 0.0, 1e2)
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"{f}.seed: {seed!r}, allowed: an integer >= 0")
    n = math.ceil((t1 - t0) / hold - 1e-9)
    if n > MAX_WINDOWS:
        raise InputError(f"{f}: {n} hold steps of {hold} s, at most {MAX_WINDOWS}; "
                         "use a longer hold_s or a shorter window")
    if n <= 0:
        return []
    x = gust_samples(n, hold, corr, np.concatenate([fstd, tstd]), seed)
    edges = [round((t0 + k * hold) * 1e9) / 1e9 for k in range(n)] + [t1]
    return [(edges[k], edges[k + 1], x[k, :3].copy(), x[k, 3:].copy()) for k in range(n)]
