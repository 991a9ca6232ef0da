"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def x500():
    from quad_control.config import load_airframe

    return load_airframe("x500")


DURATION = 1.5  # [s] simulated length of the shared pipeline run: 376 messages per tick topic


def short_scenario():
    """The paper-000 step scenario cut to :data:`DURATION` (step at 1 s)."""
    import dataclasses

    from quad_control.loop.scenario import load_scenario

    sc = load_scenario(ROOT / "config" / "experiments" / "paper000_step.yaml")
    return dataclasses.replace(sc, duration=DURATION)


def lockstep_counts(duration_s: float, params: dict[str, dict] | None = None) -> dict[str, int]:
    """Messages per topic of :data:`quad_control.ros.pipeline.BAG_TOPICS` that a lockstep run
    of ``duration_s`` [s] publishes, from the tick count (a sanity check of the publishers' own
    counts; ``params`` as :func:`quad_control.loop.configuration.node_parameters` gives them,
    default: the shipped ``config/*.yaml``).

    The simulator publishes truth (``/clock``, ``/sim/odom``) at t = 0 and after every truth
    step up to the duration: ``duration * truth_hz + 1``; every control tick gives one message
    on each tick topic (``/sim/imu`` included) (the command of the last one is not applied):
    ``duration * tick_hz + 1``, and the cascade's setpoints come on every cascade tick:
    ``duration * cascade_hz + 1``; ``/mocap/pose`` also holds the messages of the ticks up to
    the mo-cap latency after the last truth sample (they leave that early, see
    :class:`quad_control.loop.stages.SensorStage`); ``/sim/motors`` is published once per
    applied command: ``duration * tick_hz``.
    """
    from quad_control.config import default_params
    from quad_control.nodes import CHAIN_NODES
    from quad_control.ros.pipeline import BAG_TOPICS, SETPOINT_TOPICS

    if params is None:
        params = {n: default_params(n) for n in CHAIN_NODES}
    sim, se = params["dynamics_sim"], params["sensor_emulator"]
    tick_hz = float(sim["control_rate_hz"])
    n_tick = round(duration_s * tick_hz)
    n_truth = round(duration_s * float(sim["truth_rate_hz"]))
    n_cascade = round(duration_s * float(params["cascade_controller"]["rate_hz"]))
    physics = float(se["physics_rate_hz"])
    n_ahead = round(float(se["mocap.latency"]) * physics) // round(physics / tick_hz)
    out = {}
    for t in BAG_TOPICS:
        if t in ("/clock", "/sim/odom"):
            out[t] = n_truth + 1
        elif t == "/sim/imu":
            out[t] = n_tick + 1
        elif t == "/sim/motors":
            out[t] = n_tick
        elif t in SETPOINT_TOPICS:
            out[t] = n_cascade + 1
        elif t == "/mocap/pose":
            out[t] = n_tick + 1 + n_ahead
        else:
            out[t] = n_tick + 1
    return out


@pytest.fixture(scope="session")
def pipeline_runs(tmp_path_factory: pytest.TempPathFactory) -> list:
    """The same lockstep pipeline run (:data:`DURATION`) recorded twice (MCAP bags): the two
    :class:`quad_control.ros.pipeline.PipelineRun` (bag, final /quad/status counts)."""
    from quad_control.ros.pipeline import run_pipeline

    base = tmp_path_factory.mktemp("pipeline")
    runs = []
    for k in range(2):
        bag = base / f"run{k}"
        r = run_pipeline(short_scenario(), bag=bag, log_dir=base / f"logs{k}", progress=False)
        assert set(r.exit_codes.values()) == {0}, r.exit_codes
        runs.append(r)
    return runs


@pytest.fixture(scope="session")
def pipeline_bags(pipeline_runs: list) -> list[Path]:
    """The bags of :func:`pipeline_runs`."""
    return [r.bag for r in pipeline_runs]



@pytest.fixture(autouse=True)
def _restore_ros_environment():
    """Every test starts from the ROS environment the session started with: a RosGraph sets
    ROS_DOMAIN_ID / ROS_AUTOMATIC_DISCOVERY_RANGE in this process for its own rclpy context,
    and a test that changes the discovery range (test_netns.py) must not inherit another's."""
    import os

    keys = ("ROS_", "RMW_", "FASTRTPS", "FASTDDS")
    saved = {k: v for k, v in os.environ.items() if k.startswith(keys)}
    yield
    for k in [k for k in os.environ if k.startswith(keys)]:
        if k not in saved:
            del os.environ[k]
    os.environ.update(saved)
