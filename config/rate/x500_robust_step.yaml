# Paper 000's step (x2 = 4 m, x3 = 2 m, yaw 30 deg at t = 1 s) on the x500 with the rate PID
# (baseline) and with paper 001's robust rate controller C_RP (variant robust: the statespace
# rate controller running config/rate/x500_robust.yaml, made by
# `quad synth-rate --airframe x500 --method best --out config/rate/x500_robust.yaml`).
#   quad experiment config/rate/x500_robust_step.yaml --inprocess
name: x500_robust_step
description: x500, paper-000 step, rate PID vs the robust rate controller C_RP (paper 001)
duration_s: 8.0
physics_rate_hz: 1000.0
airframe: x500
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
  - {t_s: 1.0, position_m: [0.0, 4.0, 2.0], yaw_deg: 30.0}
variants:
  baseline: null
  robust:
    description: "paper 001 robust rate controller C_RP (statespace, config/rate/x500_robust.yaml)"
    params:
      rate_controller: {type: statespace, statespace.design: config/rate/x500_robust.yaml}
