# Paper 001, Section 7.3, Table 3: disturbance rejection while hovering. A body torque of
# tau_max / 3 per axis is added at the plant input, one axis after the other, each a 0.5 s pulse
# (tau_max: the largest torque the tiltquad's actuators produce about hover on that axis with
# the other axes and the thrust unchanged, computed from the airframe's effectiveness by a
# linear program: roll 1.986, pitch 6.891, yaw 0.700 N m; see docs/tiltquad.md). Sensor noise
# on, no gusts. C_exp against the robust rate controller C_RP.
#   quad experiment config/experiments/paper001_disturbance.yaml --out out/paper001_disturbance
# The report's attitude-error table (std [deg] per axis, whole run) is Table 3.
name: paper001_disturbance
description: Tiltquad hover, torque steps tau_max/3 per axis, C_exp vs C_RP (paper 001, Table 3)
duration_s: 11.0
physics_rate_hz: 1000.0
airframe: tiltquad
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
disturbances:
  - {t_start_s: 1.0, t_end_s: 1.5, torque_nm: [0.662, 0.0, 0.0]}
  - {t_start_s: 4.0, t_end_s: 4.5, torque_nm: [0.0, 2.297, 0.0]}
  - {t_start_s: 7.0, t_end_s: 7.5, torque_nm: [0.0, 0.0, 0.2334]}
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
