# PX4-like position/attitude cascade of paper 000 (5)-(7) (position loop and attitude P).
# Units: kp_pos [1/s]; kp_vel [N/(m/s)]; ki_vel [N/m]; kd_vel [N s/m]; n_vel [rad/s];
# kp_att [1/s]. Axes: world x, y, z for position; body roll, pitch, yaw for attitude.
# Tuning ("aggressive but stable", see README): chosen so that the paper-000 step saturates
# the rotors of the x500 airframe.
cascade_controller:
  ros__parameters:
    # lockstep: pair the tick inputs in order (deterministic); latest: run on the newest
    # sample, others held (set it with dynamics_sim.mode: realtime). read-only
    sync: lockstep
    airframe: x500
    rate_hz: 250.0
    imu_rate_hz: 250.0   # control tick (the IMU rate); a multiple of rate_hz
    aw_design: ""        # anti-windup design (config/aw/*.yaml), "" = none
    use_ground_truth: false  # debug only: /sim/odom instead of the estimator (not lockstep)
    # Setpoint schedule, [t [s], x, y, z [m], yaw [deg]] per entry (experiments fill it);
    # /setpoint/pose adds entries at run time. Empty: hold the first estimated pose.
    setpoints: [0.0, 0.0, 0.0, 0.0, 0.0]
    kp_pos: [1.1, 1.1, 1.1]
    kp_vel: [4.0, 4.0, 8.0]
    ki_vel: [0.8, 0.8, 4.0]
    kd_vel: [0.3, 0.3, 0.3]
    n_vel: [50.0, 50.0, 50.0]
    kp_att: [8.0, 8.0, 4.0]
    # State estimator (quad_control/estimation): mo-cap + IMU fusion feeding the cascade.
    estimator:
      mode: filter
      mocap_position_std: 0.001
      accel_noise_std: 2.0
      attitude_gain: 0.2
      history_length: 0.1
