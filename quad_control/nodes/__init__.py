"""Thin rclpy nodes: message conversion, parameters, callbacks. Algorithms live in the core.

The node lists of the graphs are in :mod:`quad_control.topics` (the one table of topics and
nodes): the experiment runner, the launch file and ``setup.py`` all take them from there.
:data:`CHAIN_NODES` is paper 000's graph (the ``cascade_rate`` stack), in start order.
"""

from quad_control.topics import BAG_NODES, graph_nodes

#: The five nodes of paper 000's control chain, in start order.
CHAIN_NODES = graph_nodes("cascade_rate")

__all__ = ["BAG_NODES", "CHAIN_NODES"]
