# Paper 001's vehicle flying twice paper 000's step (x2 = 8 m, x3 = 4 m, yaw 30 deg at t = 1 s):
# paper 000's step itself does not saturate the tiltquad (it hovers at 40 % of T_max and flies
# the softened cascade of tiltquad_step.yaml: 0 % of the ticks at a bound), twice it does
# (2 % of the ticks). The vehicle, mixer (29), C_exp and cascade are
# those of tiltquad_step.yaml. C_exp (baseline), C_RP and C_RP with paper 000's AW designed
# over it for these amplitudes (config/aw/tiltquad_vertices.yaml):
#   quad experiment config/experiments/tiltquad_step_saturating.yaml
name: tiltquad_step_saturating
description: Tiltquad (paper 001) with mixing (29) flying twice the paper-000 step
duration_s: 10.0
physics_rate_hz: 1000.0
airframe: tiltquad
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
  - {t_s: 1.0, position_m: [0.0, 8.0, 4.0], yaw_deg: 30.0}
variants: [baseline, c_rp, c_rp_aw_position, c_rp_aw_yaw]
params:
  mixer: {method: inverse, effectiveness: paper001_29}
  sensor_emulator: {imu.latency: 0.008}
  rate_controller:
    pid.kp: [0.40662, 0.93448, 0.10499]
    pid.ki: [1.7671, 1.1238, 0.093528]
    pid.kd: [0.0, 0.0, 0.0]
  cascade_controller:
    kp_att: [3.0, 3.0, 0.4]
