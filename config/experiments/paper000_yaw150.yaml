# Paper 000, Section 4 (Fig. 6-7): the off-design condition "a large yaw setpoint
# psi^d(t) = 150 step(t - 1) deg". Section 4 names only the yaw setpoint, so the position
# setpoint is held at the origin (hover). With the x2 = 4 m, x3 = 2 m step added, the
# baseline x500 loses attitude and crashes (see quad_control/aw/README.md).
name: paper000_yaw150
description: Off-design 150 deg yaw step at hover (paper 000, Section 4, Fig. 7)
duration_s: 8.0
physics_rate_hz: 1000.0
airframe: x500
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
  - {t_s: 1.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 150.0}
variants: [baseline, aw_position]
