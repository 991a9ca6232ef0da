# A hover at 3 m over a ground at z = 0 (flying from the start): the scenario of the stall
# probes (`quad probe --probe stall:<node>:<seconds>`, quad_control/bench/probe.py). One node of
# the chain is stopped (SIGSTOP) at 3 s for a while, then resumed (SIGCONT); the failsafes of
# docs/reliability.md act while it is stopped, and the run shows whether the vehicle recovers,
# lands or crashes (reported by dynamics_sim).
name: stall_hover
description: x500 hover at 3 m over the ground, the scenario of the stall probes
duration_s: 12.0
physics_rate_hz: 1000.0
airframe: x500
seed: 0
initial: {position_m: [0.0, 0.0, 3.0], yaw_deg: 0.0}
ground: {height_m: 0.0, start: air, stop_at_crash: false}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 3.0], yaw_deg: 0.0}
variants: [baseline]
params:  # a MEMS IMU's full scale (2000 deg/s, 16 g), as in takeoff_hover_land.yaml
  sensor_emulator: {imu.gyro_full_scale: 34.9, imu.accel_full_scale: 156.9}
