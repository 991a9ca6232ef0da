# Paper 003, Table 2 / Fig. 8: a 10 deg roll step at t = 0.5 s from hover at 1 m, one axis at a
# time, with the three controllers on config/attitude_altitude/xpro.yaml. Ideal sensors (the
# paper's Table 2 comes from simulation); the 2 % settling time is measured on the true angle.
# Run: quad experiment config/experiments/paper003_roll_step.yaml --inprocess --out out/p003_roll
name: paper003_roll_step
description: 10 deg roll step at 0.5 s, AIBC vs TLC PID vs integral LQR (paper 003 Table 2)
duration_s: 4.0
airframe: xpro
initial: {position_m: [0.0, 0.0, 1.0]}
sensors: ideal
references:
  - {t_s: 0.0, attitude_deg: [0, 0, 0], altitude_m: 1.0}
  - {t_s: 0.5, attitude_deg: [10, 0, 0], altitude_m: 1.0}
variants: [aibc, tlc_pid, integral_lqr]
