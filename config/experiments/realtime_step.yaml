# Realtime mode: the simulator is paced by the wall clock (real-time factor 1) and every node
# runs with sync: latest (newest sample, others held; see quad_control/nodes/sync.py). Hover,
# then a 1 m lateral step. Not deterministic: for outside tools and hardware-like timing.
name: realtime_step
description: Hover and a 1 m x1 step with the simulator paced by the wall clock
duration_s: 6.0
physics_rate_hz: 1000.0
airframe: x500
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
  - {t_s: 2.0, position_m: [1.0, 0.0, 0.0], yaw_deg: 0.0}
variants: [baseline]
params:
  dynamics_sim: {mode: realtime, real_time_factor: 1.0}
