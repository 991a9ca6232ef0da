"""The scenario's seeded gust model (quad_control/loop/gusts.py)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from quad_control.loop.gusts import gust_samples, gust_windows
from quad_control.loop.scenario import scenario_from_dict
from quad_control.loop.stages import WrenchSchedule
from quad_sim.validation import InputError

SP = [{"t_s": 0.0, "position_m": [0, 0, 0], "yaw_deg": 0}]


def test_gauss_markov_statistics():
    """Stationary std and the lag-one correlation exp(-h / T_c) of the process."""
    h, tc, std = 0.02, 0.5, np.array([2.0, 0.5])
    x = gust_samples(200_000, h, tc, std, seed=3)
    assert np.allclose(x.std(axis=0), std, rtol=0.05)
    rho = [np.corrcoef(x[:-1, i], x[1:, i])[0, 1] for i in range(2)]
    assert np.allclose(rho, math.exp(-h / tc), atol=0.01)
    # a different seed gives other gusts, the same seed the same ones
    assert np.array_equal(x[:100], gust_samples(100, h, tc, std, seed=3))
    assert not np.array_equal(x[:100], gust_samples(100, h, tc, std, seed=4))


def test_windows_contiguous_and_in_the_scenario():
    g = {"t_start_s": 1.0, "t_end_s": 2.01, "hold_s": 0.1, "correlation_s": 0.3,
         "force_std_n": [1, 0, 0], "torque_std_nm": [0, 0, 0.1], "seed": 2}
    w = gust_windows(g, duration=5.0, f="gusts")
    assert len(w) == 11 and w[0][0] == 1.0 and w[-1][1] == 2.01
    assert all(a[1] == b[0] for a, b in itertools.pairwise(w))
    assert all(x[2][1] == 0 and x[3][0] == 0 for x in w)  # zero-std components stay zero
    sc = scenario_from_dict({"duration_s": 5.0, "setpoints": SP, "gusts": g,
                             "disturbances": [{"t_start_s": 0.0, "t_end_s": 5.0,
                                               "force_n": [0, 0, 1]}]})
    assert sc.disturbances and len(sc.gusts) == 11  # figures shade only the explicit ones
    sched = WrenchSchedule.from_scenario(sc)
    f, tq = sched.at(1.05)
    assert f[0] == w[0][2][0] and f[2] == 1.0 and tq[2] == w[0][3][2]
    f, tq = sched.at(3.0)
    assert f[0] == 0.0 and f[2] == 1.0 and tq[2] == 0.0


@pytest.mark.parametrize("g, what", [
    ({"t_end_s": 2, "correlation_s": 0.0}, "correlation_s"),
    ({"t_end_s": 2, "correlation_s": 0.5, "hold_s": 5.0}, "hold_s"),
    ({"t_end_s": 2, "correlation_s": 0.5, "torque_std_nm": [0, -1, 0]}, "torque_std_nm"),
    ({"t_end_s": 2, "correlation_s": 0.5, "force_std_n": [0, 0]}, "force_std_n"),
    ({"t_end_s": 2, "correlation_s": 0.5, "seed": -1}, "seed"),
    ({"t_end_s": 2, "correlation_s": 0.5, "wind": 1}, "wind"),
    ({"correlation_s": 0.5}, "t_end_s"),
    ({"t_end_s": 2000, "correlation_s": 0.5, "hold_s": 0.001}, "hold steps"),
])
def test_bad_gusts_refused(g, what):
    with pytest.raises(InputError, match=what):
        scenario_from_dict({"duration_s": 1000.0, "setpoints": SP, "gusts": g})
