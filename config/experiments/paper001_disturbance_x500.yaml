# Paper 001, Section 7.3, Table 3 on the x500: disturbance rejection while hovering. A body
# torque of tau_max / 3 per axis is added at the plant input, one axis after the other, each a
# 0.5 s pulse, as in paper001_disturbance.yaml (tau_max: the largest torque the x500's four
# rotors give about hover with the other axes and the thrust unchanged, from its effectiveness:
# roll = pitch = 4 x 3.645 N x 0.17395 m = 2.536 N m, yaw 0.2334 N m; tau_max / 3 = 0.845,
# 0.845, 0.0778 N m). Sensor noise on, no gusts. C_exp (the rate PID) against C_RP.
#   quad experiment config/experiments/paper001_disturbance_x500.yaml --out out/paper001_disturbance_x500
# The report's attitude-error table (std [deg] per axis, whole run) is Table 3 for the x500.
name: paper001_disturbance_x500
description: x500 hover, torque pulses tau_max/3 per axis, C_exp (rate PID) vs C_RP (paper 001, Table 3)
duration_s: 11.0
physics_rate_hz: 1000.0
airframe: x500
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
disturbances:
  - {t_start_s: 1.0, t_end_s: 1.5, torque_nm: [0.845, 0.0, 0.0]}
  - {t_start_s: 4.0, t_end_s: 4.5, torque_nm: [0.0, 0.845, 0.0]}
  - {t_start_s: 7.0, t_end_s: 7.5, torque_nm: [0.0, 0.0, 0.0778]}
variants:
  c_exp:
    description: "C_exp: the x500's rate PID (config/rate_controller.yaml)"
    params: {}
  c_rp: null  # built in (config/variants.yaml): config/rate/<airframe>_robust.yaml
