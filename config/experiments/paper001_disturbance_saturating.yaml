# Paper 001's torque-pulse test (paper001_disturbance.yaml) at an amplitude that saturates: a body
# torque of 2/3 tau_max per axis instead of tau_max / 3, one axis after the other, each a 0.5 s
# pulse (tau_max = 1.986, 6.891, 0.7 N m roll, pitch, yaw; derived in paper001_disturbance.yaml).
# The amplitude is the largest at which C_RP alone keeps the vehicle: from 0.8 tau_max on
# every controller without AW loses the tiltquad, C_exp already at 2/3 tau_max (docs/chain.md,
# the amplitude scan).
# C_exp (the rate PID) against C_RP and C_RP with paper 000's AW filter:
#   quad experiment config/experiments/paper001_disturbance_saturating.yaml
name: paper001_disturbance_saturating
description: tiltquad hover, torque pulses of 2/3 tau_max per axis (saturating), C_exp vs C_RP vs C_RP + AW
duration_s: 11.0
physics_rate_hz: 1000.0
airframe: tiltquad
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
disturbances:
  - {t_start_s: 1.0, t_end_s: 1.5, torque_nm: [1.324, 0.0, 0.0]}
  - {t_start_s: 4.0, t_end_s: 4.5, torque_nm: [0.0, 4.594, 0.0]}
  - {t_start_s: 7.0, t_end_s: 7.5, torque_nm: [0.0, 0.0, 0.4667]}
variants:
  c_exp:
    description: "C_exp: PI rate controller tuned to paper 001's margins (config/rate/tiltquad_cexp.yaml)"
    params: {}
  c_rp: null  # built in (config/variants.yaml): config/rate/<airframe>_robust.yaml
  c_rp_aw_position: null  # C_RP + paper 000's AW, position priority
  c_rp_aw_yaw: null  # yaw and altitude priority
params:
  mixer: {method: inverse, effectiveness: paper001_29}
  sensor_emulator: {imu.latency: 0.008}
  rate_controller:
    pid.kp: [0.40662, 0.93448, 0.10499]
    pid.ki: [1.7671, 1.1238, 0.093528]
    pid.kd: [0.0, 0.0, 0.0]
  cascade_controller:
    kp_att: [3.0, 3.0, 0.4]
