# Gains of paper 003's attitude/altitude controllers for the X-Pro-like airframe
# (config/airframes/xpro.yaml). One section per controller; a section <controller>_<suffix>
# is a variant of a registered controller (aibc_fixed: AIBC without adaptation). Keys and
# bounds: quad_control/attitude_altitude/README.md. Axis order of every list: roll, pitch,
# yaw, altitude. Units: attitude gains in N m per rad (s, 1/s), altitude gains in N per m.
airframe: xpro
description: paper 003 Table 1 PID, Bryson integral LQR, AIBC with triple-pole gains
tlc_pid:            # paper 003 Table 1 as printed (TLC tuning for the paper's X-Pro)
  kp: [9.999, 9.999, 5.454, 9.090]
  ki: [5.737, 5.737, 3.482, 2.070]
  kd: [1.304, 1.304, 0.639, 2.985]
  integral_limit: [1.0, 1.0, 1.0, 5.0]
  gravity_feedforward: true
tlc_pid_retuned:    # TLC retune for this airframe: python -m quad_control.attitude_altitude.tlc_tune
                    # --airframe xpro (roll, pitch, yaw: Ku 10.49 / 10.49 / 18.44, Pu 0.360 /
                    # 0.360 / 0.379 s, damping fixed point reached; altitude: Ku 111.9,
                    # Pu 0.839 s under the Table 1 damping, --rounds 1: its fixed point diverges)
  kp: [4.767, 4.767, 8.380, 50.886]
  ki: [6.012, 6.012, 10.047, 27.552]
  kd: [0.273, 0.273, 0.504, 6.781]
  integral_limit: [1.0, 1.0, 1.0, 5.0]
  gravity_feedforward: true
integral_lqr:       # Bryson's rule (16), CARE (14)
  chi_max: [0.05, 0.05, 0.05, 2.0]
  e_max: [0.1745, 0.1745, 0.1745, 0.5]
  edot_max: [1.0, 1.0, 1.0, 2.0]
  u_max: [2.0, 2.0, 0.8, 8.0]
  integral_limit: [1.0, 1.0, 1.0, 5.0]
  discrete: false
aibc:               # (20)-(45); error-dynamics poles at -triple_pole
  c1: [9.3, 9.3, 4.5, 3.9]
  c2: [24.6, 24.6, 12.9, 2.6]
  lambda: [1.26, 1.26, 0.074, 0.28]
  triple_pole: [0.0, 0.0, 0.0, 0.0]
  gamma: [267.0, 267.0, 86.0, 18.0]
  eta_m: 0.02
  mass_bounds: [0.5, 2.0]
  integral_limit: [1.0, 1.0, 1.0, 5.0]
  adaptation: true
aibc_fixed:         # the same AIBC without adaptation (A^ = 0, m^ = m)
  c1: [9.3, 9.3, 4.5, 3.9]
  c2: [24.6, 24.6, 12.9, 2.6]
  lambda: [1.26, 1.26, 0.074, 0.28]
  triple_pole: [0.0, 0.0, 0.0, 0.0]
  gamma: [267.0, 267.0, 86.0, 18.0]
  eta_m: 0.02
  mass_bounds: [0.5, 2.0]
  integral_limit: [1.0, 1.0, 1.0, 5.0]
  adaptation: false
