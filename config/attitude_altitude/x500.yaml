# Gains of paper 003's attitude/altitude controllers on the x500 (config/airframes/x500.yaml),
# for the comparison with the paper-000 cascade: the xpro sections unchanged. The AIBC gains are
# accelerations per unit error (U = I x ...), so they carry over; the integral LQR is re-solved
# from the x500's inertia and mass with the same Bryson weights; the PID is Table 1 as printed.
# Keys and bounds: quad_control/attitude_altitude/README.md. Axis order: roll, pitch, yaw,
# altitude.
airframe: x500
description: paper 003 controllers on the x500 (xpro gains; PID Table 1 as printed)
tlc_pid:            # paper 003 Table 1 as printed (TLC tuning for the paper's X-Pro)
  kp: [9.999, 9.999, 5.454, 9.090]
  ki: [5.737, 5.737, 3.482, 2.070]
  kd: [1.304, 1.304, 0.639, 2.985]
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
