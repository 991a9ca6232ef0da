"""Thin rclpy nodes: message conversion, parameters, callbacks. Algorithms live in the core.

:data:`CHAIN_NODES` is the one list of the control chain's nodes, in start order (consumers
first, the simulator, which starts the clock, last): the experiment runner, the launch file
and ``setup.py`` all take it from here.
"""

#: The five nodes of the control chain, in start order.
CHAIN_NODES = ("mixer", "rate_controller", "cascade_controller", "sensor_emulator",
               "dynamics_sim")
#: The bag nodes (not part of the chain).
BAG_NODES = ("bag_recorder", "bag_player")
