# Rate loop. type selects a registered rate controller (quad_control/rate/).
# pid: paper 000 (7), tau = PI(z)(omega_d - omega) - D(z) omega, per body axis (roll, pitch, yaw).
# Units: kp [N m/(rad/s)]; ki [N m/rad]; kd [N m s/rad]; n_filter [rad/s].
# statespace: a MIMO discrete state-space controller from a design file (quad_control/rate/).
rate_controller:
  ros__parameters:
    # lockstep: pair the tick inputs in order (deterministic); latest: run on the newest
    # sample, others held (set it with dynamics_sim.mode: realtime). read-only
    sync: lockstep
    airframe: x500
    type: pid
    rate_hz: 250.0
    # rate of /control/thrust_setpoint and /control/rate_setpoint = cascade_controller.rate_hz
    # (a divisor of rate_hz; the setpoint is held between); experiments set it. read-only
    setpoint_rate_hz: 250.0
    aw_design: ""
    pid:
      kp: [0.30, 0.30, 0.25]
      ki: [0.30, 0.30, 0.10]
      kd: [0.004, 0.004, 0.0]
      n_filter: [100.0, 100.0, 100.0]
    statespace:
      design: ""   # design file (YAML: A, B, C, D, dt, airframe); used when type: statespace
