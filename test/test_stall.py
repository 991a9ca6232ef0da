"""A chain node stopped (SIGSTOP) and resumed (SIGCONT) in the middle of a flight
(``quad probe --probe stall:<node>:<seconds>``, quad_control/bench/probe.py), for each chain
node, 0.3 s and 2 s.

Lockstep: a stopped node stops the chain (every node waits for its inputs), and when it
resumes the run goes on as if nothing had happened: it equals the in-process loop bit for bit.
Realtime (``make test-realtime``): the failsafes of docs/reliability.md act while it is
stopped, and after it resumes the vehicle is back near the undisturbed run, or, where the
failsafe has cut the motors for longer than the 3 m height allows, the crash is reported.
"""
from __future__ import annotations

import pytest

from quad_control.bench.probe import STALL_AT, STALLED

#: Simulated seconds of the lockstep runs: the stall at STALL_AT s, then 1.5 s of flight.
LOCKSTEP_S = STALL_AT + 1.5
SECONDS = ("0.3", "2")


@pytest.fixture(scope="module")
def lockstep_reference(tmp_path_factory):
    from quad_control.bench.probe import STALL_SCENARIO, reference

    return reference("lockstep", LOCKSTEP_S, tmp_path_factory.mktemp("ref"), STALL_SCENARIO)


@pytest.mark.integration
@pytest.mark.parametrize("seconds", SECONDS)
@pytest.mark.parametrize("node", STALLED)
def test_lockstep_stalled_node_resumes_and_the_run_equals_the_inprocess_loop(
        tmp_path, lockstep_reference, node, seconds):
    from quad_control.bench.probe import run_probe

    r = run_probe(f"stall:{node}:{seconds}", "lockstep", tmp_path, lockstep_reference,
                  duration=LOCKSTEP_S)
    assert not r.error, r.line()
    assert r.stalled_s == float(seconds)
    assert r.counts_ok and r.equal, r.line()
    assert not r.crash and not r.failsafes, r.line()


@pytest.fixture(scope="module")
def realtime_reference(tmp_path_factory):
    from quad_control.bench.probe import STALL_SCENARIO, reference

    return reference("realtime", None, tmp_path_factory.mktemp("ref_rt"), STALL_SCENARIO)


@pytest.mark.integration
@pytest.mark.realtime
@pytest.mark.parametrize("seconds", SECONDS)
@pytest.mark.parametrize("node", STALLED)
def test_realtime_stalled_node_recovers_or_the_crash_is_reported(
        tmp_path, realtime_reference, node, seconds):
    from quad_control.bench.probe import GOAL_M, run_probe

    r = run_probe(f"stall:{node}:{seconds}", "realtime", tmp_path, realtime_reference,
                  duration=None)
    assert not r.error and r.counts_ok, r.line()
    if r.crash:
        assert r.failsafes, r.line()
    else:
        assert r.final_dev_m <= GOAL_M, r.line()
    if seconds == "0.3":  # at most 0.1 s past a failsafe's timeout: it must not fall
        assert not r.crash, r.line()
    assert r.ok, r.line()
