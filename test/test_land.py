"""Land detector, arming and flight phases (quad_control/land), and the in-process loop flying
from the ground to the ground (take-off, hover, landing; the mo-cap-lost descent ending landed
and disarmed)."""

from __future__ import annotations

import numpy as np
import pytest

from quad_control.land import (
    DISARMED,
    FLYING,
    GROUND_CONTACT,
    IDLE,
    LANDED,
    LANDING,
    MAYBE_LANDED,
    TAKEOFF,
    FlightManager,
    LandDetector,
    LandParams,
    parse_events,
)
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.scenario import scenario_from_dict
from quad_sim.validation import InputError

HOVER = 19.62


def test_detector_stages_take_a_third_of_the_trigger_time_each():
    """Low thrust and no motion: ground contact after 1/3 of trigger_time_s, maybe landed
    after 2/3 (minimal thrust, no rotation), landed after the whole; a thrust rise leaves at
    once (PX4's hysteresis)."""
    d = LandDetector(LandParams(), HOVER)
    d.reset(FLYING)
    dt = 0.004
    seen = {}
    for k in range(400):
        t = k * dt
        st = d.update(t, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0, False)
        seen.setdefault(st, t)
    assert seen[GROUND_CONTACT] == pytest.approx(1 / 3, abs=dt)
    assert seen[MAYBE_LANDED] == pytest.approx(2 / 3, abs=2 * dt)
    assert seen[LANDED] == pytest.approx(1.0, abs=3 * dt)
    assert d.update(2.0, [0, 0, 0], [0, 0, 0], HOVER, False) == FLYING
    # moving down, or rotating: no landing
    d.reset(FLYING)
    for k in range(400):
        assert d.update(k * dt, [0, 0, -0.5], [0, 0, 0], 0.0, True) == FLYING
    d.reset(FLYING)
    for k in range(400):
        st = d.update(k * dt, [0, 0, 0], [0.5, 0, 0], 0.0, False)
    assert st == GROUND_CONTACT  # rotating at 29 deg/s: never maybe landed


def test_flight_manager_refuses_what_a_px4_commander_refuses():
    """Arming in flight and disarming in flight are refused (an event names why); a land
    command on the ground is refused; scripted events run at their time."""
    fm = FlightManager(LandParams(), HOVER, 0.12, 1.1, start_landed=False)
    ok, msg = fm.arm(0.0)
    assert ok and msg == "already armed"
    fm.update(0.0, [0, 0, 1], [0, 0, 0], 0.0, [0, 0, 0], (np.array([0, 0, 1.0]), 0.0))
    ok, msg = fm.disarm(0.1)
    assert not ok and "in flight" in msg and fm.events[-1].what == "refused"
    fm = FlightManager(LandParams(), HOVER, 0.12, 1.1, events=[(0.5, 1)])
    ok, msg = fm.land(0.0)
    assert not ok and "disarmed" in msg
    sp = (np.array([0, 0, 0.12]), 0.0)
    d = fm.update(0.0, [0, 0, 0.12], [0, 0, 0], 0.0, [0, 0, 0], sp)
    assert d.motors_off and fm.phase == DISARMED
    fm.update(0.5, [0, 0, 0.12], [0, 0, 0], 0.0, [0, 0, 0], sp)
    assert fm.armed and fm.phase == IDLE
    d = fm.update(0.6, [0, 0, 0.12], [0, 0, 0], 0.0, [0, 0, 0], (np.array([0, 0, 1.0]), 0.0))
    assert not d.motors_off and d.reset and fm.phase == TAKEOFF
    assert parse_events([1.0, 1, 5.0, 2]) == [(1.0, 1), (5.0, 2)]
    with pytest.raises(InputError, match=r"arming\.events\[0\]\.code = 7"):
        parse_events([1.0, 7])
    with pytest.raises(InputError, match="pairs"):
        parse_events([1.0])


def _takeoff_land(**extra) -> dict:
    d = {"name": "takeoff_land", "duration_s": 15.0, "airframe": "x500", "sensors": "ideal",
         "ground": {"height_m": 0.0, "start": "landed"},
         "events": [{"t_s": 0.5, "action": "arm"}, {"t_s": 8.0, "action": "land"}],
         "setpoints": [{"t_s": 0.0}, {"t_s": 1.0, "position_m": [0.0, 0.0, 1.5]}]}
    d.update(extra)
    return d


def _changes(tr) -> list[tuple[float, str]]:
    out, prev = [], None
    for t, s in zip(tr.t, tr.land_stage, strict=True):
        if s != prev:
            out.append((float(t), str(s)))
            prev = s
    return out


def test_inprocess_takeoff_hover_land_disarm(tmp_path):
    """From rest on the ground to rest on the ground: disarmed (motors 0), armed at 0.5 s,
    take-off at the 1.5 m setpoint, hover, land command at 8 s: descent at 0.7 m/s, touchdown
    well below the crash speed, the detector's stages in order, disarmed 2 s after landed;
    the rotors are exactly 0 while disarmed or landed."""
    tr = run_inprocess(scenario_from_dict(_takeoff_land()))
    ch = _changes(tr)
    phases = [s.split("/")[1] for _, s in ch]
    assert phases[0] == DISARMED and TAKEOFF in phases and FLYING in phases
    i = phases.index(LANDING)
    stages = [s.split("/")[0] for _, s in ch[i:]]
    assert stages[:4] == [FLYING, GROUND_CONTACT, MAYBE_LANDED, LANDED]
    assert phases[-1] == DISARMED
    t_landed = next(t for t, s in ch[i:] if s == f"{LANDED}/{IDLE}")
    t_disarm = ch[-1][0]
    assert t_disarm - t_landed == pytest.approx(2.0, abs=0.01)
    off = np.array([s.endswith(DISARMED) or s.endswith(IDLE) for s in tr.land_stage])
    assert np.all(tr.thrust_cmd[off] == 0.0) and np.all(tr.demand[off] == 0.0)
    hover = (tr.t > 5.0) & (tr.t < 8.0)
    assert np.abs(tr.position[hover, 2] - 1.5).max() < 0.05
    td = [e for e in tr.contact_events if e.kind == "touchdown"]
    assert len(td) == 1 and 0.5 < td[0].speed < 0.9
    assert not any(e.kind == "crash" for e in tr.contact_events)
    assert np.abs(tr.position[-1, :2]).max() < 0.01 and abs(tr.velocity[-1]).max() < 1e-3
    # the run metrics and the ground figure of quad experiment / quad analyze
    from quad_control.analysis.figures import plot_ground
    from quad_control.analysis.run import inprocess_run, run_metrics

    g = run_metrics(inprocess_run(tr))["ground"]
    assert g["touchdowns"] == 1 and g["touchdown_speed_m_s"] == td[0].speed
    assert g["time_to_landed_s"] == pytest.approx(t_landed - td[0].t)
    assert g["disarmed_t_s"] == pytest.approx(t_disarm) and g["crash"] is False
    assert g["final_stage"] == f"{LANDED}/{DISARMED}"
    assert plot_ground([("baseline", tr)], tmp_path / "ground.png").stat().st_size > 10_000


def test_integrators_hold_on_the_ground():
    """Armed and idle on the ground for seconds: the cascade's and the rate loop's integrators
    do not move (PX4 holds them while landed), so the take-off starts from zero."""
    from quad_control.loop.closed_loop import ClosedLoop
    from quad_control.loop.configuration import build_config

    sc = scenario_from_dict(_takeoff_land(duration_s=3.0, setpoints=[{"t_s": 0.0}],
                                          events=[{"t_s": 0.2, "action": "arm"}]))
    loop = ClosedLoop(build_config(sc))
    seen = []
    orig = loop.build_stages

    def spy():
        st = orig()
        seen.append(st[1])
        return st

    loop.build_stages = spy
    tr = loop.run(sc)
    control = seen[0]
    assert np.all(control.cascade.cascade.state == 0.0)
    assert np.all(np.asarray(control.rate.controller.state) == 0.0)
    assert tr.land_stage[-1] == f"{LANDED}/{IDLE}"


def test_inprocess_mocap_lost_descends_lands_and_disarms():
    """mo-cap lost from the start at 1 m: the failsafe descent ends on the ground, the land
    detector goes through its stages and the vehicle is disarmed; no crash."""
    sc = scenario_from_dict({
        "name": "mocap_lost_ground", "duration_s": 8.0, "initial": {"position_m": [0, 0, 1.0]},
        "ground": {"start": "air"}, "setpoints": [{"t_s": 0.0, "position_m": [0, 0, 1.0]}],
        "params": {"sensor_emulator": {"mocap.dropout_probability": 1.0}}})
    tr = run_inprocess(sc)
    stages = [s for _, s in _changes(tr)]
    assert stages[0] == f"{FLYING}/{FLYING}"
    assert stages[-1] == f"{LANDED}/{DISARMED}"
    assert any(s.startswith(MAYBE_LANDED) for s in stages)
    td = [e for e in tr.contact_events if e.kind == "touchdown"]
    assert td and td[0].speed < 0.8 and not any(e.kind == "crash" for e in tr.contact_events)
    assert tr.thrust_cmd[-1].tolist() == [0.0] * 4


def test_stop_at_crash_ends_the_run_and_reports_the_crash():
    """A vehicle released at 2 m with its motors off (disarmed, ground.start: air is armed, so
    a disarm event at 0): the crash ends the run (stop_at_crash) and the metrics name it."""
    from quad_control.analysis.run import inprocess_run, run_metrics

    sc = scenario_from_dict({
        "duration_s": 5.0, "initial": {"position_m": [0, 0, 2.0]}, "sensors": "ideal",
        "ground": {"start": "air", "stop_at_crash": True},
        "setpoints": [{"t_s": 0.0, "position_m": [0, 0, 2.0]}],
        "params": {"rate_controller": {"failsafe.imu_lost_thrust_fraction": 0.0},
                   "cascade_controller": {"kp_vel": [0.0, 0.0, 0.0],
                                          "ki_vel": [0.0, 0.0, 0.0],
                                          "kd_vel": [0.0, 0.0, 0.0]}},
        "disturbances": [{"t_start_s": 0.0, "t_end_s": 5.0, "force_n": [0, 0, -40.0]}]})
    tr = run_inprocess(sc)
    g = run_metrics(inprocess_run(tr))["ground"]
    assert g["crash"] and "crash_speed_m_s = 2" in g["crash_reason"]
    assert tr.t[-1] < 2.0  # stopped at the crash, not at 5 s
    assert tr.t[-1] - g["crash_t_s"] < 0.01


def test_scenario_ground_and_events_refusals():
    """The ground and events keys are checked like every scenario key."""
    with pytest.raises(InputError, match=r"ground\.start: 'sky'"):
        scenario_from_dict(_takeoff_land(ground={"start": "sky"}))
    with pytest.raises(InputError, match=r"ground\.friction"):
        scenario_from_dict(_takeoff_land(ground={"friction": -1.0}))
    with pytest.raises(InputError, match=r"events\[0\]\.action: 'jump'"):
        scenario_from_dict(_takeoff_land(events=[{"t_s": 1.0, "action": "jump"}]))
    with pytest.raises(InputError, match="events need a ground"):
        scenario_from_dict(_takeoff_land(ground=None))
    from quad_control.loop.configuration import node_parameters
    with pytest.raises(InputError, match="set by the scenario"):
        node_parameters(scenario_from_dict(_takeoff_land(
            params={"dynamics_sim": {"ground.height_m": 1.0}})))
    refs = _takeoff_land(references=[{"t_s": 0.0, "altitude_m": 1.0}])
    del refs["setpoints"]
    with pytest.raises(InputError, match="lands on position setpoints"):
        node_parameters(scenario_from_dict(refs), "aibc")


def test_paper003_controller_takes_off_and_lands():
    """The attitude_altitude stack (paper 003's integral LQR under the position loop) flies the
    same scenario through the same FlightManager: disarmed, take-off, landing on the land
    command, landed and disarmed, no crash."""
    sc = scenario_from_dict(_takeoff_land(
        duration_s=7.0, events=[{"t_s": 0.2, "action": "arm"}, {"t_s": 3.0, "action": "land"}],
        setpoints=[{"t_s": 0.0}, {"t_s": 0.3, "position_m": [0.0, 0.0, 0.6]}]))
    tr = run_inprocess(sc, "integral_lqr")
    stages = [s for _, s in _changes(tr)]
    assert stages[0] == f"{LANDED}/{DISARMED}" and f"{FLYING}/{FLYING}" in stages
    assert f"{LANDED}/{IDLE}" in stages[stages.index(f"{FLYING}/{FLYING}"):]
    assert stages[-1] == f"{LANDED}/{DISARMED}"
    assert tr.position[:, 2].max() > 0.5
    assert not any(e.kind == "crash" for e in tr.contact_events)
    assert tr.thrust_cmd[-1].tolist() == [0.0] * 4
