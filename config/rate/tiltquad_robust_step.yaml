# The tiltquad (paper 001) flying paper 000's step with C_exp (baseline: the PI of
# config/rate/tiltquad_cexp.yaml, mixing (29), 8 ms gyro delay, as config/experiments/
# tiltquad_step.yaml) and with the robust rate controller C_RP (variant robust: the statespace
# rate controller running config/rate/tiltquad_robust.yaml, made by
# `quad synth-rate --airframe tiltquad --method best --out config/rate/tiltquad_robust.yaml`).
#   quad experiment config/rate/tiltquad_robust_step.yaml --inprocess
name: tiltquad_robust_step
description: tiltquad, paper-000 step, C_exp vs the robust rate controller C_RP (paper 001)
duration_s: 8.0
physics_rate_hz: 1000.0
airframe: tiltquad
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
  - {t_s: 1.0, position_m: [0.0, 4.0, 2.0], yaw_deg: 30.0}
variants:
  baseline: null
  robust:
    description: "paper 001 robust rate controller C_RP (statespace, config/rate/tiltquad_robust.yaml)"
    params:
      rate_controller: {type: statespace, statespace.design: config/rate/tiltquad_robust.yaml}
params:
  mixer: {method: inverse, effectiveness: paper001_29}
  sensor_emulator: {imu.latency: 0.008}
  rate_controller:
    pid.kp: [0.40662, 0.93448, 0.10499]
    pid.ki: [1.7671, 1.1238, 0.093528]
    pid.kd: [0.0, 0.0, 0.0]
  cascade_controller:
    kp_att: [3.0, 3.0, 0.4]
