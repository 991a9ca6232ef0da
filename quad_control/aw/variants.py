"""AW experiment variants ``aw_position``, ``aw_yaw``, ``aw_equal``.

They are now registered as parameter overrides in :mod:`quad_control.loop.variants`
(``aw_design: position|yaw|equal`` on both the cascade and the rate node); each node builds its
filter with :func:`quad_control.aw.design_io.filter_for_node`, which refuses a design made for
another airframe, other gains or another sampling time. Nothing to register here.
"""

DESIGNS = {"aw_position": "position", "aw_yaw": "yaw", "aw_equal": "equal"}
