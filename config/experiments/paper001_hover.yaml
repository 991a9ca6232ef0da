# Paper 001, Section 7.3, Table 2: hover with sensor noise and gusts; attitude-error standard
# deviation per axis, C_exp (the PI rate controller of config/rate/tiltquad_cexp.yaml) against
# the robust rate controller C_RP (config/rate/tiltquad_robust.yaml, `quad synth-rate`).
# The gusts (quad_control/loop/gusts.py) are a seeded first-order Gauss-Markov force and
# torque, the same for both variants; sensor noise is the sensor emulator's (seed below).
#   quad experiment config/experiments/paper001_hover.yaml --out out/paper001_hover
# The report's attitude-error table (std [deg] per axis, whole run) is Table 2.
name: paper001_hover
description: Tiltquad hover with sensor noise and gusts, C_exp vs C_RP (paper 001, Table 2)
duration_s: 30.0
physics_rate_hz: 1000.0
airframe: tiltquad
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
gusts:
  t_start_s: 0.0
  t_end_s: 30.0
  hold_s: 0.02
  correlation_s: 0.5
  force_std_n: [0.5, 0.5, 0.25]
  torque_std_nm: [0.036, 0.032, 0.005]
  seed: 1
variants:
  c_exp:
    description: "C_exp: PI rate controller tuned to paper 001's margins (config/rate/tiltquad_cexp.yaml)"
    params: {}
  c_rp: null  # built in (config/variants.yaml): config/rate/<airframe>_robust.yaml
params:
  mixer: {method: inverse, effectiveness: paper001_29}
  sensor_emulator: {imu.latency: 0.008}
  rate_controller:
    pid.kp: [0.40662, 0.93448, 0.10499]
    pid.ki: [1.7671, 1.1238, 0.093528]
    pid.kd: [0.0, 0.0, 0.0]
  cascade_controller:
    kp_att: [3.0, 3.0, 0.4]
