# From rest on the ground to rest on the ground (docs/ground.md): the x500 starts landed and
# disarmed on a ground at z = 0, is armed at 0.5 s, takes off to the 1 m setpoint at 1 s,
# hovers, and lands on the land command at 5 s (descent at land.land_speed = 0.7 m/s); the land
# detector goes through ground contact, maybe landed and landed, and disarms 2 s later.
name: takeoff_hover_land
description: x500 take-off from the ground, hover at 1 m, land command, landed and disarmed
duration_s: 10.5
physics_rate_hz: 1000.0
airframe: x500
seed: 0
initial: {position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
ground: {height_m: 0.0, start: landed, stop_at_crash: true}
events:
  - {t_s: 0.5, action: arm}
  - {t_s: 5.0, action: land}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 0.0], yaw_deg: 0.0}
  - {t_s: 1.0, position_m: [0.0, 0.0, 1.0], yaw_deg: 0.0}
variants: [baseline]
