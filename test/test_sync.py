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


def test_stamp_pair_uses_the_newest_pair_with_equal_stamps():
    from quad_control.nodes.sync import StampPair

    p = StampPair(("odom", "imu"))
    assert p.push("odom", 1, "o1") is None  # the imu of stamp 1 is on its way
    assert p.push("imu", 1, "i1") == {"odom": "o1", "imu": "i1"}
    assert p.push("odom", 2, "o2") is None
    assert p.push("odom", 3, "o3") is None  # o2 overtaken: its imu will find no partner
    assert p.push("imu", 2, "i2") is None
    assert p.push("imu", 3, "i3") == {"odom": "o3", "imu": "i3"}
    assert p.push("imu", 3, "i3 again") is None  # not newer than the last pair
    assert p.push("odom", 3, "o3 again") is None
