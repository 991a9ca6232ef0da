# Control allocation. strategy: inverse (paper 000 (16): sat(X^-1 y_c)) or sequential
# (PX4-style: roll/pitch over thrust over yaw). Both publish q_X = y_c - X u (paper 000 (18)).
mixer:
  ros__parameters:
    # lockstep: pair the tick inputs in order (deterministic); latest: run on the newest
    # sample, others held (set it with dynamics_sim.mode: realtime). read-only
    sync: lockstep
    airframe: x500
    strategy: inverse
