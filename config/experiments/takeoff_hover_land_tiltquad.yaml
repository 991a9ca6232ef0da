# takeoff_hover_land.yaml for paper 001's tiltquad (C_exp and mixing (29), as tiltquad_step.yaml):
# landed and disarmed, armed at 0.5 s, take-off to 1 m at 1 s, and this time the landing is a
# setpoint at ground height (z = 0) at 5 s; landed, then disarmed 2 s later.
name: takeoff_hover_land_tiltquad
description: Tiltquad take-off from the ground, hover at 1 m, setpoint at ground height, landed
duration_s: 10.5
physics_rate_hz: 1000.0
airframe: tiltquad
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
ground: {height_m: 0.0, start: landed, stop_at_crash: true}
events:
  - {t_s: 0.5, action: arm}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
  - {t_s: 1.0, position_m: [0.0, 0.0, 1.0], yaw_deg: 0.0}
  - {t_s: 5.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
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
