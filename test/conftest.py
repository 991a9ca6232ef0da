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


@pytest.fixture(scope="session")
def pipeline_bags(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """The same lockstep pipeline run (:data:`DURATION`) recorded twice (MCAP bags)."""
    from quad_control.ros.pipeline import run_pipeline

    base = tmp_path_factory.mktemp("pipeline")
    bags = []
    for k in range(2):
        bag = base / f"run{k}"
        r = run_pipeline(short_scenario(), bag=bag, log_dir=base / f"logs{k}", progress=False)
        assert set(r.exit_codes.values()) == {0}, r.exit_codes
        bags.append(bag)
    return bags
