# Paper 001's torque-pulse test (paper001_disturbance_x500.yaml) at an amplitude that saturates: a
# body torque of 0.85 tau_max per axis instead of tau_max / 3, one axis after the other, each a
# 0.5 s pulse (tau_max = 2.536, 2.536, 0.2334 N m roll, pitch, yaw; derived in
# paper001_disturbance_x500.yaml).
# The amplitude is the largest at which C_RP alone keeps the vehicle: at tau_max every
# controller loses the x500, at 0.9 tau_max only the position-priority AW variants keep it, the
# rate PID alone loses it from 0.85 tau_max on (docs/chain.md, the amplitude scan).
# C_exp (the rate PID) against C_RP and C_RP with paper 000's AW filter:
#   quad experiment config/experiments/paper001_disturbance_x500_saturating.yaml
name: paper001_disturbance_x500_saturating
description: x500 hover, torque pulses of 0.85 tau_max per axis (saturating), C_exp vs C_RP vs C_RP + AW
duration_s: 11.0
physics_rate_hz: 1000.0
airframe: x500
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
disturbances:
  - {t_start_s: 1.0, t_end_s: 1.5, torque_nm: [2.1556, 0.0, 0.0]}
  - {t_start_s: 4.0, t_end_s: 4.5, torque_nm: [0.0, 2.1556, 0.0]}
  - {t_start_s: 7.0, t_end_s: 7.5, torque_nm: [0.0, 0.0, 0.1984]}
variants:
  c_exp:
    description: "C_exp: the x500's rate PID (config/rate_controller.yaml)"
    params: {}
  c_rp: null  # built in (config/variants.yaml): config/rate/<airframe>_robust.yaml
  c_rp_aw_position: null  # C_RP + paper 000's AW, position priority
  c_rp_aw_yaw: null  # yaw and altitude priority
