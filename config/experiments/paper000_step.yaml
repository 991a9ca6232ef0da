# Paper 000, Section 4: steps x2 = 4 m, x3 = 2 m, yaw = 30 deg at t = 1 s (x1 setpoint stays 0).
name: paper000_step
description: Combined lateral, vertical and yaw step of Marzagalli et al., Section 4
duration_s: 8.0
physics_rate_hz: 1000.0
airframe: x500
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
  - {t_s: 1.0, position_m: [0.0, 4.0, 2.0], yaw_deg: 30.0}
variants: [baseline]
