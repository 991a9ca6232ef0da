# Soak: a 30-minute realtime flight at real-time factor 1 through the five-node pipeline
# with the bag recorder (quad bench --soak; quad_control/bench/soak.py). Every 30 s the
# setpoint moves to the next of ten waypoints in a 2 m x 2 m x 0.6 m box, the yaw by 15 deg
# on every other one (larger yaw steps together with a position step tilt the x500 by 40-50
# deg under gusts, in-process as well); seeded gusts act for the whole flight: a horizontal
# world force of 0.5 N std per axis, correlation 5 s, held 1 s. 1 800 change points for
# 30 min keep the simulator's parameter file at about 190 kB, under the 256 KiB limit of
# parameter files (quad_control.limits.MAX_FILE_BYTES); torques and a vertical force, or a
# shorter hold, would pass it. quad bench --soak --minutes N flies the first N minutes (the
# setpoints from the end on dropped, the gusts clipped).
#   quad bench --soak                  # 30 min, figures per 5-minute window
#   quad experiment config/experiments/soak.yaml --out out/soak   # the flight alone
name: soak
description: 30-minute realtime soak, setpoint changes every 30 s and gusts (quad bench --soak)
duration_s: 1800.0
physics_rate_hz: 1000.0
airframe: x500
seed: 0
initial: {position_m: [0.0, 0.0, 1.5], yaw_deg: 0.0}
setpoints:
  - {t_s: 0.0, position_m: [0.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 30.0, position_m: [1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 60.0, position_m: [1.0, 1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 90.0, position_m: [0.0, 1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 120.0, position_m: [-1.0, 1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 150.0, position_m: [-1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 180.0, position_m: [-1.0, -1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 210.0, position_m: [0.0, -1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 240.0, position_m: [1.0, -1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 270.0, position_m: [0.0, 0.0, 1.2], yaw_deg: 0.0}
  - {t_s: 300.0, position_m: [0.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 330.0, position_m: [1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 360.0, position_m: [1.0, 1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 390.0, position_m: [0.0, 1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 420.0, position_m: [-1.0, 1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 450.0, position_m: [-1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 480.0, position_m: [-1.0, -1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 510.0, position_m: [0.0, -1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 540.0, position_m: [1.0, -1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 570.0, position_m: [0.0, 0.0, 1.2], yaw_deg: 0.0}
  - {t_s: 600.0, position_m: [0.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 630.0, position_m: [1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 660.0, position_m: [1.0, 1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 690.0, position_m: [0.0, 1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 720.0, position_m: [-1.0, 1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 750.0, position_m: [-1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 780.0, position_m: [-1.0, -1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 810.0, position_m: [0.0, -1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 840.0, position_m: [1.0, -1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 870.0, position_m: [0.0, 0.0, 1.2], yaw_deg: 0.0}
  - {t_s: 900.0, position_m: [0.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 930.0, position_m: [1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 960.0, position_m: [1.0, 1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 990.0, position_m: [0.0, 1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1020.0, position_m: [-1.0, 1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 1050.0, position_m: [-1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1080.0, position_m: [-1.0, -1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 1110.0, position_m: [0.0, -1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1140.0, position_m: [1.0, -1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 1170.0, position_m: [0.0, 0.0, 1.2], yaw_deg: 0.0}
  - {t_s: 1200.0, position_m: [0.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1230.0, position_m: [1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1260.0, position_m: [1.0, 1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 1290.0, position_m: [0.0, 1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1320.0, position_m: [-1.0, 1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 1350.0, position_m: [-1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1380.0, position_m: [-1.0, -1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 1410.0, position_m: [0.0, -1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1440.0, position_m: [1.0, -1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 1470.0, position_m: [0.0, 0.0, 1.2], yaw_deg: 0.0}
  - {t_s: 1500.0, position_m: [0.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1530.0, position_m: [1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1560.0, position_m: [1.0, 1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 1590.0, position_m: [0.0, 1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1620.0, position_m: [-1.0, 1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 1650.0, position_m: [-1.0, 0.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1680.0, position_m: [-1.0, -1.0, 1.8], yaw_deg: 15.0}
  - {t_s: 1710.0, position_m: [0.0, -1.0, 1.5], yaw_deg: 0.0}
  - {t_s: 1740.0, position_m: [1.0, -1.0, 1.2], yaw_deg: -15.0}
  - {t_s: 1770.0, position_m: [0.0, 0.0, 1.2], yaw_deg: 0.0}
gusts:
  t_start_s: 0.0
  t_end_s: 1800.0
  hold_s: 1.0
  correlation_s: 5.0
  force_std_n: [0.5, 0.5, 0.0]
  torque_std_nm: [0.0, 0.0, 0.0]
  seed: 7
variants: [baseline]
params:
  dynamics_sim: {mode: realtime, real_time_factor: 1.0}
