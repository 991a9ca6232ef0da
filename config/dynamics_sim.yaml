# Dynamics simulator (quad_sim/dynamics.py). mode: lockstep (advance a control tick only when
# the motor command for it has arrived: deterministic) or realtime (paced by the wall clock,
# real_time_factor times real time, using the latest motor command).
# control_rate_hz is the tick at which motor commands come back (= IMU rate).
# Units: rates [Hz]; position [m]; yaw [deg]; duration [s] (0: run until stopped).
dynamics_sim:
  ros__parameters:
    airframe: x500
    mode: lockstep
    physics_rate_hz: 1000.0
    control_rate_hz: 250.0
    truth_rate_hz: 250.0   # /sim/odom, /clock (/sim/imu: every control tick); must cover the
                           # mo-cap sample instants
    real_time_factor: 1.0
    duration_s: 0.0
    initial_position: [0.0, 0.0, 0.0]
    initial_yaw_deg: 0.0
    publish_clock: true
    wait_for_graph: true
    extra_subscribers: 0     # recorders/collectors to wait for on every chain topic
    # Disturbance schedule, [t [s], fx, fy, fz [N] world, tx, ty, tz [N m] body] per change
    # point (experiments fill it); /sim/disturbance adds entries at run time.
    disturbances: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
