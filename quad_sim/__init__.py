"""quad_sim: the plant side (pure Python, no ROS; imports nothing from quad_control).

- ``validation`` -- the one way to refuse bad numbers (names field, value, bound).
- ``airframe``   -- airframes as data: rotors, tilt servos, effectiveness from geometry.
- ``rotation``   -- quaternion (x, y, z, w) and rotation helpers, exp/log.
- ``dynamics``   -- 6-DOF rigid body on unit quaternions, RK4, motor and servo dynamics,
  disturbances.
- ``sensors``    -- seeded mo-cap and IMU models.
"""
