"""``quad montecarlo`` on dask.distributed (:mod:`quad_control.tools.montecarlo`): the same
numbers as the local processes for the same seed, a task that raises and a worker that dies are
retried (not dropped), a run failing after its retries is recorded as failed, the results file
is resumable, and refusals exit with code 2 before anything is written.

Each dask test starts a LocalCluster of two worker processes (a few seconds) and flies four
runs of a 0.6 s step (two variants each)."""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path

import pytest

from quad_control.cli import main
from quad_control.tools import montecarlo
from quad_control.tools.montecarlo import load_runs, one_run, run_jobs, study_header

pytest.importorskip("distributed")

SCENARIO = """\
name: mc_short
description: a short step for the Monte Carlo tests
duration_s: 0.6
physics_rate_hz: 1000.0
airframe: x500
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
  - {t_s: 0.1, position_m: [0.0, 4.0, 2.0], yaw_deg: 30.0}
variants: [baseline]
"""
VARIANTS = ("baseline", "aw_position")
N_RUNS = 4


@pytest.fixture(scope="module")
def scenario(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("mc") / "mc_short.yaml"
    path.write_text(SCENARIO)
    return str(path)


def _settings(scenario: str, seed: int = 7) -> dict:
    return {"scenario": scenario, "scenario_sha256": _sha(scenario), "variants": list(VARIANTS),
            "seed": seed, "per_rotor": False, "metric": "x1_peak_abs_m"}


def _sha(path: str) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _jobs(scenario: str, n: int = N_RUNS, seed: int = 7) -> list[tuple]:
    """The jobs of the ``variants`` study (study name, settings, index)."""
    return [("variants", _settings(scenario, seed), i) for i in range(n)]


@pytest.fixture(scope="module")
def reference(scenario) -> list[dict]:
    """The runs flown one after the other in this process (``--backend processes --jobs 1``)."""
    return [one_run(j) for j in _jobs(scenario)]


def _by_index(results) -> list[dict]:
    return sorted(results, key=lambda r: r["index"])


# module-level tasks: the workers import them from this module
def raise_once(marker_dir: str, job: tuple) -> dict:
    """Raises on the first attempt of run 1 (a marker file remembers it across processes)."""
    marker = Path(marker_dir) / f"raised_{job[2]}"
    if job[2] == 1 and not marker.exists():
        marker.write_text("raised")
        raise RuntimeError("injected failure of run 1")
    return one_run(job)


def always_raise(job: tuple) -> dict:
    """Run 2 raises at every attempt; the others fly."""
    if job[2] == 2:
        raise RuntimeError("injected permanent failure of run 2")
    return one_run(job)


def kill_worker_once(marker_dir: str, job: tuple) -> dict:
    """The worker process flying run 2 dies (os._exit) on its first attempt."""
    marker = Path(marker_dir) / f"killed_{job[2]}"
    if job[2] == 2 and not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(13)
    return one_run(job)


def test_dask_local_cluster_gives_the_numbers_of_the_local_processes(scenario, reference):
    got = list(run_jobs(_jobs(scenario), backend="dask", workers=2))
    assert len(got) == N_RUNS
    assert _by_index(got) == reference  # every figure, bit for bit (JSON-equal floats)
    assert len({r["noise_seed"] for r in reference}) == N_RUNS  # the runs do differ


def test_a_task_that_raises_once_is_retried(scenario, reference, tmp_path):
    task = functools.partial(raise_once, str(tmp_path))
    got = list(run_jobs(_jobs(scenario), backend="dask", workers=2, retries=1, task=task))
    assert (tmp_path / "raised_1").exists()  # it did raise
    assert _by_index(got) == reference


def test_a_killed_worker_s_run_is_rescheduled(scenario, reference, tmp_path):
    task = functools.partial(kill_worker_once, str(tmp_path))
    got = list(run_jobs(_jobs(scenario), backend="dask", workers=2, retries=2, task=task))
    killer = int((tmp_path / "killed_2").read_text())
    assert killer != os.getpid()  # a worker process died, not this one
    assert _by_index(got) == reference


def test_a_run_failing_after_its_retries_is_recorded_not_dropped(scenario, reference):
    got = _by_index(run_jobs(_jobs(scenario), backend="dask", workers=2, retries=1,
                             task=always_raise))
    assert [r["index"] for r in got] == list(range(N_RUNS))
    failed = [r for r in got if r.get("failed")]
    assert [r["index"] for r in failed] == [2] and failed[0]["attempts"] == 2
    assert "injected permanent failure" in failed[0]["error"]
    assert [r for r in got if not r.get("failed")] == [r for r in reference if r["index"] != 2]


def test_processes_backend_retries_in_its_process(scenario, reference, tmp_path):
    task = functools.partial(raise_once, str(tmp_path))
    got = list(run_jobs(_jobs(scenario), backend="processes", workers=1, retries=1, task=task))
    assert got == reference
    got = _by_index(run_jobs(_jobs(scenario), backend="processes", workers=1, retries=0,
                             task=always_raise))
    assert got[2]["failed"] and got[2]["attempts"] == 1 and not got[1].get("failed")


def _cli(scenario: str, out: Path, *extra: str) -> int:
    return main(["montecarlo", "--scenario", scenario, "--seed", "7", "--out", str(out),
                 "--backend", "processes", "--jobs", "1", "--variant", "aw_position", *extra])


def test_cli_resume_flies_only_the_missing_runs(scenario, reference, tmp_path, capsys):
    out = tmp_path / "study"
    assert _cli(scenario, out, "--runs", "2") == 0
    lines = (out / "runs.jsonl").read_text().splitlines()
    header = study_header("variants", _settings(scenario))
    assert json.loads(lines[0])["header"] == header
    assert len(lines) == 3
    capsys.readouterr()
    assert _cli(scenario, out, "--runs", str(N_RUNS), "--resume") == 0
    assert f"{N_RUNS - 2} runs to fly" in capsys.readouterr().out
    data = json.loads((out / "montecarlo.json").read_text())
    assert data["runs"] == reference and data["failed"] == []
    assert data["summary"]["runs"] == N_RUNS
    assert sorted(load_runs(out / "runs.jsonl", header)) == list(range(N_RUNS))


def test_cli_refusals_exit_2_and_write_nothing(scenario, tmp_path, capsys):
    out = tmp_path / "none"
    assert _cli(scenario, out, "--runs", "2", "--scheduler", "tcp://127.0.0.1:1") == 2
    assert _cli(scenario, out, "--runs", "2", "--retries", "-1") == 2
    assert _cli(scenario, out, "--runs", "2", "--jobs", "0") == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert "--scheduler: only with --backend dask" in err and "--retries: -1" in err
    # a results file of another study is not resumed
    study = tmp_path / "study"
    assert _cli(scenario, study, "--runs", "1") == 0
    assert main(["montecarlo", "--scenario", scenario, "--seed", "8", "--out", str(study),
                 "--backend", "processes", "--jobs", "1", "--runs", "1", "--resume"]) == 2
    assert "belongs to another study" in capsys.readouterr().err
    assert montecarlo.BACKENDS == ("dask", "processes")
