# Mo-cap and IMU emulation (quad_sim/sensors.py). The IMU rate is the control tick: it must
# equal rate_controller.rate_hz; the IMU samples /sim/imu (published at every tick). The mo-cap
# samples /sim/odom (dynamics_sim.truth_rate_hz): its instants must lie on that grid (the
# defaults: truth and IMU 250 Hz, mo-cap 125 Hz). Latencies are whole physics steps; in
# lockstep a mo-cap message leaves up to mocap.latency before its tick (its content is fixed
# by then). The scenario's seed (default 0) sets mocap.seed = 2 seed + 1 and
# imu.seed = 2 seed + 2 in experiments.
# Units: rates [Hz]; position noise [m]; attitude noise [rad]; gyro [rad/s]; accel [m/s^2];
# bias walks [unit/sqrt(s)]; latency [s].
sensor_emulator:
  ros__parameters:
    # lockstep: pair the tick inputs in order (deterministic); latest: run on the newest
    # sample, others held (set it with dynamics_sim.mode: realtime). read-only
    sync: lockstep
    physics_rate_hz: 1000.0
    mocap:
      rate_hz: 125.0
      position_noise_std: 0.0005
      attitude_noise_std: 0.001
      latency: 0.008
      dropout_probability: 0.01
      seed: 1
    imu:
      rate_hz: 250.0
      gyro_noise_std: 0.003
      accel_noise_std: 0.03
      gyro_bias: [0.0, 0.0, 0.0]
      accel_bias: [0.0, 0.0, 0.0]
      gyro_bias_walk_std: 0.0
      accel_bias_walk_std: 0.0
      latency: 0.0
      seed: 2
