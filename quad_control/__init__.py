"""quad_control: the control side of the project (pure-Python core plus thin ROS nodes).

Folders (each has a README stating its interface): ``interfaces.py`` (the typed plug-in
protocols), ``config.py`` (the shipped config folder), ``blocks/``, ``cascade/``, ``rate/``,
``mixer/``, ``estimation/``, ``aw/``, ``loop/``, ``analysis/``, ``bag/``, ``nodes/`` (rclpy),
``ros/`` (graph orchestration, rclpy), ``bench/``, ``tools/`` (the ``quad`` command line).
Validation helpers are :mod:`quad_sim.validation`.
"""

__all__ = ["__version__"]
__version__ = "0.1.0"
