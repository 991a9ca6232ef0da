"""quad_control: the control side of the project (pure-Python core plus thin ROS nodes).

Folders (each has a README stating its interface):

- ``validation``  -- the one way to refuse bad numbers (names field, value, bound).
- ``cascade/``    -- PX4-like position and attitude loops, paper 000 (5)-(6).
- ``rate/``       -- rate controllers, one typed interface (``RateController``).
- ``mixer/``      -- control allocation with saturation excess q_X (``Mixer``).
- ``loop/``       -- scenarios and the in-process closed loop.
- ``analysis/``   -- metrics and figures.
"""

__all__ = ["__version__"]
__version__ = "0.1.0"
