# Paper 003, Table 2 / Fig. 8: a 1 m altitude step (1 m -> 2 m) at t = 0.5 s, attitude held
# level, the three controllers on config/attitude_altitude/xpro.yaml, ideal sensors.
# Run: quad experiment config/experiments/paper003_altitude_step.yaml --out out/p003_alt
name: paper003_altitude_step
description: 1 m altitude step at 0.5 s, AIBC vs TLC PID vs integral LQR (paper 003 Table 2)
duration_s: 25.0
airframe: xpro
initial: {position_m: [0.0, 0.0, 1.0]}
sensors: ideal
references:
  - {t_s: 0.0, attitude_deg: [0, 0, 0], altitude_m: 1.0}
  - {t_s: 0.5, attitude_deg: [0, 0, 0], altitude_m: 2.0}
variants: [aibc, tlc_pid, integral_lqr]
