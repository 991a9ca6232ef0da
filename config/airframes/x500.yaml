# Holybro X500-class quadrotor, after PX4's x500 Gazebo model.
# Body frame FLU (x forward, y left, z up). Rotors numbered as in paper 000 (3):
# beta_i = pi/4 + (i-1) pi/2 about b3, i.e. front-left, back-left, back-right, front-right;
# arm length 0.246 m -> 0.246 / sqrt(2) = 0.173948 m per axis.
# Spins (-1, +1, -1, +1) give paper 000's yaw row (sigma, -sigma, sigma, -sigma).
# Hover: 2.0 kg * 9.81 / 4 = 4.905 N per rotor = 57 % of T_max.
name: x500
description: X quad, 2.0 kg, arm 0.246 m, T_max 8.55 N per rotor
mass_kg: 2.0
gravity_m_s2: 9.81
inertia_kg_m2: [0.0217, 0.0217, 0.040]
rotors:
  - {position_m: [0.173948, 0.173948, 0.0], axis: [0, 0, 1], spin: -1, sigma_m: 0.016,
     thrust_max_n: 8.55, tau_up_s: 0.0125, tau_down_s: 0.025}
  - {position_m: [-0.173948, 0.173948, 0.0], axis: [0, 0, 1], spin: 1, sigma_m: 0.016,
     thrust_max_n: 8.55, tau_up_s: 0.0125, tau_down_s: 0.025}
  - {position_m: [-0.173948, -0.173948, 0.0], axis: [0, 0, 1], spin: -1, sigma_m: 0.016,
     thrust_max_n: 8.55, tau_up_s: 0.0125, tau_down_s: 0.025}
  - {position_m: [0.173948, -0.173948, 0.0], axis: [0, 0, 1], spin: 1, sigma_m: 0.016,
     thrust_max_n: 8.55, tau_up_s: 0.0125, tau_down_s: 0.025}
