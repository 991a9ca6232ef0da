# Paper 001, Section 7.3, Table 2 on the x500: hover with sensor noise and gusts;
# attitude-error standard deviation per axis, C_exp (the x500's default rate PID,
# config/rate_controller.yaml) against the robust rate controller C_RP
# (config/rate/x500_robust.yaml, `quad synth-rate --airframe x500`).
# The gusts (quad_control/loop/gusts.py) are the tiltquad test's (paper001_hover.yaml: the
# same correlation time, hold and seed) scaled to the x500, so that they give the same
# accelerations: forces by the mass ratio 2.0 / 2.7, torques per axis by the inertia ratio
# (0.0217 / 0.03045, 0.0217 / 0.05614, 0.040 / 0.0668). Sensor noise is the sensor emulator's
# default.
#   quad experiment config/experiments/paper001_hover_x500.yaml --out out/paper001_hover_x500
# The report's attitude-error table (std [deg] per axis, whole run) is Table 2 for the x500.
name: paper001_hover_x500
description: x500 hover with sensor noise and gusts, C_exp (rate PID) vs C_RP (paper 001, Table 2)
duration_s: 30.0
physics_rate_hz: 1000.0
airframe: x500
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
gusts:
  t_start_s: 0.0
  t_end_s: 30.0
  hold_s: 0.02
  correlation_s: 0.5
  force_std_n: [0.3704, 0.3704, 0.1852]
  torque_std_nm: [0.02566, 0.01237, 0.002994]
  seed: 1
variants:
  c_exp:
    description: "C_exp: the x500's rate PID (config/rate_controller.yaml)"
    params: {}
  c_rp: null  # built in (config/variants.yaml): config/rate/<airframe>_robust.yaml
