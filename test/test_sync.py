"""Unit tests of the input pairing of the chain nodes (quad_control/nodes/sync.py, no rclpy)."""

from __future__ import annotations

import pytest

from quad_control.nodes.sync import TickSync


def test_lockstep_pairs_the_nth_message_of_every_stream_whatever_the_arrival_order():
    s = TickSync(["imu", "mocap"])
    s.push("imu", "i0")
    s.push("imu", "i1")
    assert s.pop() is None and s.waiting_for() == ["mocap"]
    s.push("mocap", "m0")
    assert s.pop() == {"imu": "i0", "mocap": "m0"}
    assert s.pop() is None
    s.push("mocap", "m1")
    assert s.pop() == {"imu": "i1", "mocap": "m1"}
    assert s.dropped == 0


def test_lockstep_drops_a_backlog_on_every_stream_and_uses_the_newest():
    s = TickSync(["a", "b"])
    for k in range(3):
        s.push("a", f"a{k}")
        s.push("b", f"b{k}")
    assert s.pop() == {"a": "a2", "b": "b2"}
    assert s.dropped == 2


def test_lockstep_credit_stream_must_keep_up_with_the_ticks():
    s = TickSync(["imu"], credit=["q_x"])
    s.push("imu", 0)
    assert s.pop() == {"imu": 0}  # the first tick needs no q_X yet
    s.push("imu", 1)
    assert s.pop() is None and s.waiting_for() == ["q_x"]
    s.add_credit("q_x")
    assert s.pop() == {"imu": 1}


def test_latest_runs_once_per_trigger_with_the_other_streams_held():
    s = TickSync(["imu", "thrust"], credit=["q_x"], latest_on="imu")
    s.push("imu", "i0")
    assert s.pop() is None and s.waiting_for() == ["thrust"]  # nothing to hold yet
    s.push("thrust", "t0")
    assert s.pop() == {"imu": "i0", "thrust": "t0"}
    assert s.pop() is None  # the trigger was consumed
    s.push("imu", "i1")  # no new thrust: the held one is used again (and no q_X credit)
    assert s.pop() == {"imu": "i1", "thrust": "t0"}
    s.push("thrust", "t1")
    s.push("thrust", "t2")  # only the newest is kept
    s.push("imu", "i2")
    s.push("imu", "i3")  # i2 is overtaken before it was used
    assert s.pop() == {"imu": "i3", "thrust": "t2"}
    assert s.dropped == 1


def test_latest_trigger_must_be_a_stream():
    with pytest.raises(ValueError, match="latest_on"):
        TickSync(["imu"], latest_on="mocap")


def test_sparse_stream_is_consumed_every_nth_tick_and_held_between():
    """The rate loop at 500 Hz, the cascade's setpoints at 250 Hz: a new setpoint on ticks 0,
    2, 4, ..., the last one held on the ticks between; a tick waits only for what it needs."""
    s = TickSync(["imu", "sp"], every={"sp": 2})
    s.push("imu", "i0")
    assert s.pop() is None and s.waiting_for() == ["sp"]
    s.push("sp", "s0")
    assert s.pop() == {"imu": "i0", "sp": "s0"}
    s.push("imu", "i1")  # tick 1: no new setpoint due
    assert s.waiting_for() == []
    assert s.pop() == {"imu": "i1", "sp": "s0"}
    s.push("imu", "i2")
    s.push("imu", "i3")
    assert s.pop() is None and s.waiting_for() == ["sp"]  # tick 2 needs s1
    s.push("sp", "s1")
    assert s.pop() == {"imu": "i2", "sp": "s1"}
    assert s.pop() == {"imu": "i3", "sp": "s1"}  # a backlog is worked through, not dropped
    assert s.dropped == 0


def test_sparse_stream_must_be_a_stream():
    with pytest.raises(ValueError, match="every"):
        TickSync(["imu"], every={"sp": 2})


def test_check_divides_gives_the_whole_ratio_or_names_the_field():
    """quad_sim.validation.check_divides, the one rate-ratio check of the nodes and the
    in-process loop."""
    from quad_sim.validation import InputError, check_divides

    assert check_divides("rate_hz", 250.0, 500.0, "imu_rate_hz") == 2
    assert check_divides("rate_hz", 250.0, 250.0, "imu_rate_hz") == 1
    with pytest.raises(InputError, match=r"rate_hz: 300.0 must divide imu_rate_hz 500.0"):
        check_divides("rate_hz", 300.0, 500.0, "imu_rate_hz")
    with pytest.raises(InputError, match="must divide"):
        check_divides("rate_hz", 1000.0, 500.0, "imu_rate_hz")  # ratio below 1
