"""The floor of the node architecture: a bare ring of four rclpy processes passing one
``sensor_msgs/Imu`` around (sim -> sensors -> rate -> mixer -> sim), no computation.

Each hop is its own process (``python -m quad_control.ros.ring <hop> ...``) with a
:class:`rclpy.executors.SingleThreadedExecutor`, as the nodes; every topic uses the control
path's QoS (:data:`quad_control.nodes.common.CONTROL_QOS`); the graph is isolated and
localhost-only (:class:`quad_control.ros.graph.RosGraph`). The ``sim`` hop waits until the
whole ring is matched, sends the message, and times ``cycles`` round trips after ``warmup``
ones; it prints ``RING_RESULT {json}`` and exits 0; every hop prints ``RING_CPU {json}``, its
process CPU time over those cycles. :func:`run_ring` starts the four processes and returns the
figures (``cpu_us_per_cycle``: the four processes' CPU time per cycle).

``per_hop`` > 1 sends that many copies per hop, each on its own topic, and a hop forwards once
it has one of each: the cost of a topic design that moves several messages between two nodes
(the pipeline moves 9 per cycle over 5 hops).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from quad_control.nodes.common import CONTROL_QOS, make_executor
from quad_control.nodes.sync import TickSync
from quad_control.ros.graph import RosGraph

#: The ring, in message order: hop -> (subscribed topic, published topic).
HOPS = {
    "sim": ("/ring/mixer_out", "/ring/sim_out"),
    "sensors": ("/ring/sim_out", "/ring/sensors_out"),
    "rate": ("/ring/sensors_out", "/ring/rate_out"),
    "mixer": ("/ring/rate_out", "/ring/mixer_out"),
}
TAG = "RING_RESULT"
CPU_TAG = "RING_CPU"


def _hop_main(argv: list[str]) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import Imu

    rclpy.init(args=argv)
    args_only = rclpy.utilities.remove_ros_args(argv)[1:]
    ap = argparse.ArgumentParser(prog="ring_bench")
    ap.add_argument("hop", choices=list(HOPS))
    ap.add_argument("--cycles", type=int, default=3000)
    ap.add_argument("--warmup", type=int, default=500)
    ap.add_argument("--per-hop", type=int, default=1)
    ap.add_argument("--executor", choices=("stock", "lean"), default="stock")
    a = ap.parse_args(args_only)
    sub_topic, pub_topic = HOPS[a.hop]
    node = rclpy.create_node(f"ring_{a.hop}")
    pubs = [node.create_publisher(Imu, _copy(pub_topic, i), CONTROL_QOS)
            for i in range(a.per_hop)]

    def send(msg: Imu) -> None:
        for p in pubs:
            p.publish(msg)

    state = {"n": 0, "t0": None, "done": False, "started": False, "seen": None}
    executor = make_executor(kind=a.executor)

    def count_cpu() -> None:
        """Process CPU time (every thread) over the timed cycles, printed by every hop."""
        state["n"] += 1
        if state["n"] == a.warmup:
            state["cpu0"] = time.process_time()
        if state["n"] == a.warmup + a.cycles:
            print(f"{CPU_TAG} " + json.dumps({"hop": a.hop,
                                              "cpu_s": time.process_time() - state["cpu0"]}),
                  flush=True)

    if a.hop == "sim":
        def on_msg(msg: Imu) -> None:
            if state["done"]:
                return
            count_cpu()
            if state["n"] == a.warmup:
                state["t0"] = time.perf_counter()
            if state["n"] == a.warmup + a.cycles:
                dt = time.perf_counter() - state["t0"]
                state["done"] = True
                print(f"{TAG} " + json.dumps({"cycles": a.cycles, "wall_s": dt,
                                              "cycles_per_s": a.cycles / dt,
                                              "hop_ms": dt / a.cycles / len(HOPS) * 1e3}),
                      flush=True)
                executor.create_task(lambda: rclpy.try_shutdown())
                return
            msg.header.stamp.nanosec = state["n"] % 1_000_000_000
            send(msg)

        def try_start() -> None:
            if state["started"]:
                return
            ok = all(node.count_publishers(_copy(s, i)) >= 1 and
                     node.count_subscribers(_copy(p, i)) >= 1
                     for s, p in HOPS.values() for i in range(a.per_hop))
            if not ok:
                state["seen"] = None
                return
            now = time.monotonic()
            if state["seen"] is None:
                state["seen"] = now
                return
            if now - state["seen"] < 0.5:  # let endpoint matching settle
                return
            state["started"] = True
            send(Imu())

        node.create_timer(0.05, try_start)
    else:
        def on_msg(msg: Imu) -> None:
            send(msg)
            count_cpu()

    if a.per_hop == 1:  # bare: no pairing at all
        node.create_subscription(Imu, sub_topic, on_msg, CONTROL_QOS)
    else:  # forward once one copy of each arrived, paired as the nodes pair their inputs

        sync = TickSync([str(i) for i in range(a.per_hop)])

        def on_copy(i: int):
            def cb(msg: Imu) -> None:
                sync.push(str(i), msg)
                if sync.pop() is not None:
                    on_msg(msg)
            return cb

        for i in range(a.per_hop):
            node.create_subscription(Imu, _copy(sub_topic, i), on_copy(i), CONTROL_QOS)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def parse_result(log_text: str, tag: str = TAG) -> dict | None:
    """The ``RING_RESULT`` of the ``sim`` hop's log (or the ``RING_CPU`` of any hop), or
    None."""
    for line in log_text.splitlines():
        i = line.find(tag + " {")
        if i >= 0:
            return json.loads(line[i + len(tag) + 1:])
    return None


def _copy(topic: str, i: int) -> str:
    return topic if i == 0 else f"{topic}_{i}"


def run_ring(cycles: int = 3000, warmup: int = 500, timeout_s: float = 120.0,
             log_dir: Path | None = None, per_hop: int = 1, executor: str = "stock") -> dict:
    """Start the four hops on an isolated domain; ``{cycles, wall_s, cycles_per_s, hop_ms}``.
    ``per_hop``: messages per hop (see the module docstring); ``executor``: ``"stock"``
    (rclpy's SingleThreadedExecutor, the reference ring) or ``"lean"``
    (:class:`quad_control.nodes.executor.LeanExecutor`, what the nodes spin)."""
    with RosGraph(log_dir=log_dir) as g:
        procs = {}
        for hop in ("mixer", "rate", "sensors", "sim"):  # the origin last
            cmd = [sys.executable, "-m", "quad_control.ros.ring", hop,
                   "--cycles", str(cycles), "--warmup", str(warmup), "--per-hop", str(per_hop),
                   "--executor", executor]
            procs[hop] = g.start(f"ring_{hop}", command=cmd)
        deadline = time.monotonic() + timeout_s
        sim = procs["sim"]
        while sim.alive():
            for name, p in procs.items():
                if not p.alive() and p.returncode != 0:
                    raise RuntimeError(f"ring hop {name} exited with {p.returncode}:\n"
                                       f"{p.log_tail()}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"ring stalled; sim log:\n{sim.log_tail()}")
            time.sleep(0.05)
        result = parse_result(sim.log_text())
        if result is None:
            raise RuntimeError(f"ring: no result (exit {sim.returncode}):\n{sim.log_tail()}")
        cpu = [parse_result(p.log_text(), CPU_TAG) for p in procs.values()]
        g.close()
    if all(c is not None for c in cpu):  # CPU time of the four processes per timed cycle
        result["cpu_us_per_cycle"] = sum(c["cpu_s"] for c in cpu) / result["cycles"] * 1e6
    return result


if __name__ == "__main__":
    sys.exit(_hop_main(sys.argv))
