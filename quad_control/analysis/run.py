"""One analysed run, in-process or from a bag, of any controller stack, and its metrics.

:class:`Run` is what every report reads: the run's :class:`~quad_control.analysis.trajectory.
Trajectory`, its attitude errors and, for a bag, what the bag held and what could not be used.
:func:`run_metrics` is the one set of metrics of a run (the keys of ``metrics.json`` per
variant): the position-step metrics where the run flew position setpoints
(:func:`quad_control.analysis.metrics.trajectory_metrics`), paper 003's reference metrics where
an attitude/altitude controller tracked a reference (``reference``,
:func:`quad_control.analysis.metrics.reference_metrics`), and the attitude error of every run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quad_control.analysis.metrics import (
    STEP_METRICS,
    attitude_errors,
    attitude_metrics,
    ground_metrics,
    reference_metrics,
    tilt_metrics,
    trajectory_metrics,
)
from quad_control.analysis.trajectory import Trajectory


@dataclass
class Run:
    """One analysed run: its label, trajectory, attitude error and, for a bag, its facts.

    ``missing``: optional topics the bag lacks (or whose every message was refused);
    ``recovery``: what the reader and the checks could not use (see
    :func:`quad_control.analysis.bag.analyse_bag`); an in-process run has neither.
    """

    label: str
    path: Path
    trajectory: Trajectory
    att_t: np.ndarray  # [s] stamps of the attitude errors
    att_error: np.ndarray  # (n, 3) roll, pitch, yaw error [rad]
    counts: dict[str, int]
    warnings: list[str]
    missing: list[str] = field(default_factory=list)
    recovery: dict[str, Any] = field(default_factory=dict)


def inprocess_run(tr: Trajectory, source: str = "") -> Run:
    """An in-process run as a :class:`Run` (no bag: no messages, warnings or recovery), with
    the attitude error of every tick that computed its attitude setpoint, so that it gets the
    same metrics keys and figures as a pipeline bag."""
    att_t, att = attitude_errors(tr, tr.stamp)
    recovery = {"mode": "inprocess", "complete": True, "recovered_messages": 0, "files": [],
                "refused": {}, "missing_topics": [], "tick_gaps_s": [],
                "control_ticks": int(tr.t.size), "chunks_with_crc": [0, 0]}
    return Run(tr.variant, Path(source), tr, att_t, att, {}, [], [], recovery)


def run_metrics(run: Run, hover_from: float = 1.0) -> dict:
    """The metrics of one run (``metrics.json``, per variant or bag):

    - with position setpoints, the keys of :func:`~quad_control.analysis.metrics.
      experiment_metrics`; without (a run that tracked attitude/altitude references, or a bag
      without ``/control/position_setpoint``) the position-step keys are left out and listed
      in ``omitted_metrics``;
    - ``reference``: paper 003's metrics (:func:`~quad_control.analysis.metrics.
      reference_metrics`, ``hover_from`` [s]) of a run that tracked a reference;
    - ``attitude_error``: RMS, std and peak per axis [deg] (when the run has attitude errors);
    - ``max_tilt_deg`` and ``lost`` (:func:`~quad_control.analysis.metrics.tilt_metrics`);
    - ``ground``: touchdown speed, time to landed and any crash of a run with a ground
      (:func:`~quad_control.analysis.metrics.ground_metrics`);
    - ``messages`` (count per topic), ``warnings`` and ``recovery`` (what was damaged, refused
      or missing in a bag; see :func:`quad_control.analysis.bag.analyse_bag`).
    """
    tr = run.trajectory
    m = trajectory_metrics(tr)
    if not tr.has_position_setpoint:
        for k in STEP_METRICS:
            m.pop(k, None)
        m["omitted_metrics"] = {
            "keys": list(STEP_METRICS),
            "reason": ("no usable /control/position_setpoint in the bag"
                       if tr.stack == "cascade_rate" else
                       "the run tracked attitude/altitude references, no position setpoint")}
    if tr.has_reference:
        m["reference"] = reference_metrics(tr, hover_from)
    if run.att_t.size:
        m["attitude_error"] = attitude_metrics(run.att_error)
    m.update(tilt_metrics(tr.euler))
    g = ground_metrics(tr)
    if g is not None:
        m["ground"] = g
    m["messages"] = dict(run.counts)
    m["warnings"] = list(run.warnings)
    m["recovery"] = dict(run.recovery)
    return m


__all__ = ["Run", "inprocess_run", "run_metrics"]
