"""Thin rclpy nodes: message conversion, parameters, callbacks. Algorithms live in the core.

The node lists of the graphs are in :mod:`quad_control.topics` (the one table of topics and
nodes): the experiment runner, the launch file and ``setup.py`` all take them from there.
:data:`CHAIN_NODES` is paper 000's graph (the ``cascade_rate`` stack), in start order.
"""

import os
import signal
import sys
import threading

from quad_control.topics import ALL_NODES, BAG_NODES, graph_nodes

#: The five nodes of paper 000's control chain, in start order.
CHAIN_NODES = graph_nodes("cascade_rate")


def _startup_sigint(signum, frame) -> None:
    """SIGINT while a node executable imports its modules: exit 0 at once, without a
    KeyboardInterrupt traceback (:func:`quad_control.nodes.common.run_node` puts Python's own
    handler back before it starts the node). ``os._exit``: an exception raised here would
    unwind through whatever import runs (numpy turns it into an ImportError traceback), and
    nothing needs cleaning up before the node exists."""
    sys.stderr.flush()
    os._exit(0)


def _node_executable() -> bool:
    """Whether this process is a node executable: ``.venv/bin/mixer``, ``ros2 run
    quad_control mixer`` or ``python -m quad_control.nodes.mixer``."""
    argv0 = os.path.basename(sys.argv[0]) if sys.argv else ""
    orig = list(getattr(sys, "orig_argv", []))
    mod = orig[orig.index("-m") + 1] if "-m" in orig[:-1] else ""
    return argv0 in ALL_NODES or mod.removeprefix("quad_control.nodes.") in ALL_NODES


# a node executable: SIGINT during the imports (rclpy, numpy, scipy: seconds on a loaded
# machine) stops it quietly
if _node_executable() and threading.current_thread() is threading.main_thread() and \
        signal.getsignal(signal.SIGINT) is signal.default_int_handler:
    signal.signal(signal.SIGINT, _startup_sigint)


__all__ = ["BAG_NODES", "CHAIN_NODES"]
