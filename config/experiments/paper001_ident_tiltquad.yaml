# Paper 001, Section 7.1 on its own vehicle: closed-loop identification of the tiltquad's
# rate-loop plant P_o while hovering under C_exp (config/rate/tiltquad_cexp.yaml, the PI gains
# below), with the PX4-style mixing (29) and the 8 ms gyro delay of tiltquad_step.yaml.
# The multisine (33)-(34) (period 4 s, grid 2 pi {0.25 ... 20} rad/s, clipped Schroeder phases,
# crest factor 2.01) is added to the rate reference r2, one axis after the other (Q = I),
# 30 periods per axis (120 s each), and published on /ident/excitation. The amplitudes (peak
# body rate [rad/s]) keep the rotors and the tilt servos mostly inside their limits (measured:
# see quad_control/ident/README.md, "Tiltquad"). Then:
#   quad identify out/paper001_ident_tiltquad/bags/baseline --out out/ident_tiltquad \
#     --rate-params config/rate/tiltquad_rate_params.yaml --truth tiltquad
name: paper001_ident_tiltquad
description: Tiltquad multisine excitation at the rate reference while hovering (paper 001, 7.1)
duration_s: 362.5
physics_rate_hz: 1000.0
airframe: tiltquad
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
variants: [baseline]
params:
  mixer: {method: inverse, effectiveness: paper001_29}
  sensor_emulator: {imu.latency: 0.008}
  rate_controller:
    pid.kp: [0.40662, 0.93448, 0.10499]
    pid.ki: [1.7671, 1.1238, 0.093528]
    pid.kd: [0.0, 0.0, 0.0]
    excitation.enabled: true
    excitation.axis_order: [roll, pitch, yaw]
    excitation.amplitudes: [0.5, 0.5, 0.3]
    excitation.periods_per_axis: 30
    excitation.start_s: 2.0
  cascade_controller:
    kp_att: [3.0, 3.0, 0.4]
