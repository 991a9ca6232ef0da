# Draganfly X-Pro-like "+" quadrotor, the vehicle of paper 003 (its Section 2: the X-Pro's four
# arms with their actuators and the bottom carbon sheet reused, two boards added for the power
# drive, an MPC555, an MTi-G IMU/GPS, SRF04 ultrasonic sensors and a radio). The paper prints
# no mass, inertia or rotor data: the values below are a documented estimate, not the paper's.
#
# Mass breakdown (kg): carbon centre sheet, hub and the two added boards 0.40; four arms
# 0.25; four motors with gearboxes 0.48 (0.12 each); four rotors 0.12; 3S 4 Ah LiPo 0.33;
# MPC555 board and power drive 0.18; MTi-G 0.07; SRF04 and radio 0.05; wiring and fasteners
# 0.12 -> 2.00 kg.
# Inertia (kg m^2), "+" frame, rotor hubs at l = 0.30 m on the body axes:
#   motor + rotor as point masses (0.15 kg at 0.30 m): two of them off each horizontal axis:
#   2 * 0.15 * 0.09 = 0.0270 about x and y, 4 * 0.15 * 0.09 = 0.0540 about z;
#   arms as rods (0.0625 kg, 0.30 m, m l^2 / 3 = 0.0019 each): 0.0038 about x, y; 0.0075 about z;
#   centre body, boards and battery (1.13 kg, 0.20 x 0.20 x 0.10 m box):
#   m (b^2 + c^2) / 12 = 0.0047 about x, y; m (a^2 + b^2) / 12 = 0.0075 about z;
#   sum: Ixx = Iyy = 0.0355, Izz = 0.069.
# Cross-check with the paper's own numbers: its LQR gains (19), K = [10, 2.4698] for
# Q = diag(1, 0.001), R = 0.01 on the double integrator phi_dd = b U2, give
# K2^2 = q2 / r + 2 K1 / (b r), i.e. 1 / b = 0.30 kg m^2 (0.28 for yaw), about 8x our Ixx:
# its U2 is not a torque in N m (a rotor-thrust difference, or a model in other units), so
# its LQR gains are not usable as printed here; ours come from Bryson weights (config/
# attitude_altitude/xpro.yaml).
# Rotors: thrust_max 10 N each (thrust-to-weight 2.0); hover 2.0 * 9.81 / 4 = 4.905 N = 49 %
# of T_max. Yaw moment per newton sigma = 0.025 m (large, slow rotors). Geared brushed motors: slower than the
# x500's (tau_up 0.02 s, tau_down 0.03 s).
# Body frame FLU, "+" layout: rotor 0 front (+x), 1 left (+y), 2 back, 3 right; front/back spin
# one way, left/right the other.
name: xpro
description: X-Pro-like + quad, 2.0 kg, arm 0.30 m, T_max 10 N per rotor (paper 003)
mass_kg: 2.0
gravity_m_s2: 9.81
inertia_kg_m2: [0.0355, 0.0355, 0.069]
rotors:
  - {position_m: [0.30, 0.0, 0.0], axis: [0, 0, 1], spin: -1, sigma_m: 0.025,
     thrust_max_n: 10.0, tau_up_s: 0.02, tau_down_s: 0.03}
  - {position_m: [0.0, 0.30, 0.0], axis: [0, 0, 1], spin: 1, sigma_m: 0.025,
     thrust_max_n: 10.0, tau_up_s: 0.02, tau_down_s: 0.03}
  - {position_m: [-0.30, 0.0, 0.0], axis: [0, 0, 1], spin: -1, sigma_m: 0.025,
     thrust_max_n: 10.0, tau_up_s: 0.02, tau_down_s: 0.03}
  - {position_m: [0.0, -0.30, 0.0], axis: [0, 0, 1], spin: 1, sigma_m: 0.025,
     thrust_max_n: 10.0, tau_up_s: 0.02, tau_down_s: 0.03}
