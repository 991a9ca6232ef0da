# Paper 003, Section 5.2 / Figs. 9-10: hover holding at 1 m with sensor noise and a turbulent
# torque. The paper flew the X-Pro with an MTi-G (roll/pitch 0.5 deg static accuracy, yaw 1
# deg): the attitude noise below is that (0.5 deg = 0.0087 rad); the IMU is a MEMS gyro (0.005
# rad/s per sample). The torque windows are gust-like steps of +-0.1 N m (about 7 % of the roll
# authority) every 0.5 s. The range is max |angle| after 1 s, of the true attitude (what the
# vehicle did) and of the controller's estimate (what a log of the flight shows).
# Run: quad experiment config/experiments/paper003_hover.yaml --inprocess --out out/p003_hover
name: paper003_hover
description: hover holding, MTi-G-like attitude noise and torque gusts (paper 003 Figs. 9-10)
duration_s: 8.0
airframe: xpro
initial: {position_m: [0.0, 0.0, 1.0]}
seed: 3
params:
  sensor_emulator:
    mocap.attitude_noise_std: 0.0087
    mocap.position_noise_std: 0.01
    imu.gyro_noise_std: 0.005
references:
  - {t_s: 0.0, attitude_deg: [0, 0, 0], altitude_m: 1.0}
disturbances:
  - {t_start_s: 1.0, t_end_s: 1.5, torque_nm: [0.1, -0.08, 0.02]}
  - {t_start_s: 2.0, t_end_s: 2.5, torque_nm: [-0.1, 0.1, -0.02]}
  - {t_start_s: 3.0, t_end_s: 3.5, torque_nm: [0.08, 0.1, 0.02]}
  - {t_start_s: 4.0, t_end_s: 4.5, torque_nm: [-0.06, -0.1, -0.02]}
  - {t_start_s: 5.0, t_end_s: 5.5, torque_nm: [0.1, 0.05, 0.02]}
  - {t_start_s: 6.0, t_end_s: 6.5, torque_nm: [-0.1, -0.06, -0.02]}
variants: [aibc, tlc_pid, integral_lqr]
hover_from_s: 1.0
