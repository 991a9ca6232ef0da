# Paper 001's vehicle flying paper 000's step (x2 = 4 m, x3 = 2 m, yaw 30 deg at t = 1 s) through
# the five-node pipeline: the tiltquad, the PX4-style mixing (29) (mixer inverse x paper001_29),
# C_exp (the pid rate controller with kd = 0, gains from config/rate/tiltquad_cexp.yaml, tuned by
# `python -m quad_control.bench.tune_cexp` to paper 001's margins with a 8 ms gyro delay), and the
# x500 cascade softened for this vehicle (docs/tiltquad.md, "Baseline flight").
name: tiltquad_step
description: Tiltquad (paper 001) with C_exp and mixing (29) flying the paper-000 step
duration_s: 8.0
physics_rate_hz: 1000.0
airframe: tiltquad
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
  - {t_s: 1.0, position_m: [0.0, 4.0, 2.0], yaw_deg: 30.0}
variants: [baseline]
params:
  mixer: {method: inverse, effectiveness: paper001_29}
  sensor_emulator: {imu.latency: 0.008}
  rate_controller:
    pid.kp: [0.40662, 0.93448, 0.10499]
    pid.ki: [1.7671, 1.1238, 0.093528]
    pid.kd: [0.0, 0.0, 0.0]
  cascade_controller:
    kp_att: [3.0, 3.0, 0.4]
