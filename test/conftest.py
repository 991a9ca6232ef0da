"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def x500():
    from quad_sim.airframe import load_airframe

    return load_airframe("x500")
