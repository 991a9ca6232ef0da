"""The nodes' executor (quad_control/nodes/executor.py) in one process: subscriptions in order
on the fast path, timers, tasks and parameter services through the stock path, shutdown."""

from __future__ import annotations

import time

import pytest
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter
from std_msgs.msg import Int32

from quad_control.nodes.common import CONTROL_QOS
from quad_control.nodes.executor import LeanExecutor
from quad_control.ros.graph import free_domain_id


@pytest.fixture()
def ctx():
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain_id(),
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    yield context
    rclpy.try_shutdown(context=context)


def _spin_until(ex: LeanExecutor, cond, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        ex.spin_once(timeout_sec=0.05)


def test_subscriptions_timers_tasks_and_parameter_services(ctx):
    import rclpy

    node = rclpy.create_node("lean_test", context=ctx)
    peer = rclpy.create_node("lean_peer", context=ctx)
    node.declare_parameter("gain", 1.0)
    ex = LeanExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(peer)
    got: list[int] = []
    node.create_subscription(Int32, "/lean/a", lambda m: got.append(m.data), CONTROL_QOS)
    pub = peer.create_publisher(Int32, "/lean/a", CONTROL_QOS)
    fired: list[float] = []
    node.create_timer(0.02, lambda: fired.append(time.monotonic()))
    _spin_until(ex, lambda: pub.get_subscription_count() >= 1)
    for k in range(50):
        pub.publish(Int32(data=k))
    _spin_until(ex, lambda: len(got) == 50)
    assert got == list(range(50))  # every message, in order
    _spin_until(ex, lambda: len(fired) >= 3)  # timers run (through the stock path)
    done: list[bool] = []
    ex.create_task(lambda: done.append(True))
    _spin_until(ex, lambda: bool(done))
    # a parameter service request from another node (its response is a client callback)
    from rcl_interfaces.srv import SetParameters

    cli = peer.create_client(SetParameters, "/lean_test/set_parameters")
    _spin_until(ex, cli.service_is_ready)
    fut = cli.call_async(SetParameters.Request(
        parameters=[Parameter("gain", value=2.5).to_parameter_msg()]))
    _spin_until(ex, fut.done)
    assert fut.result().results[0].successful
    assert node.get_parameter("gain").value == 2.5


def test_shutdown_raises_external_shutdown(ctx):
    import rclpy

    node = rclpy.create_node("lean_stop", context=ctx)
    ex = LeanExecutor(context=ctx)
    ex.add_node(node)
    ex.spin_once(timeout_sec=0.01)
    rclpy.shutdown(context=ctx)
    with pytest.raises(ExternalShutdownException):
        ex.spin_once(timeout_sec=0.01)
