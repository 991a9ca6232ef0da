"""quad_sim: the plant side (pure Python, no ROS).

- ``airframe``   -- airframes as data; effectiveness computed from rotor geometry.
- ``rotation``   -- quaternion (x, y, z, w) and rotation helpers.
- ``dynamics``   -- 6-DOF rigid body on unit quaternions, RK4, motor lag, disturbances.
"""
