# The built-in variants of `quad experiment --variant NAME` (quad_control/loop/variants.py).
# A variant is a name, a description, the controller stack it flies (`stack`: cascade_rate,
# the default, or attitude_altitude; quad_control/loop/stacks) and node-parameter overrides
# `params: {node: {param: value}}`, applied on top of config/<node>.yaml for both the
# in-process loop and the ROS pipeline. A scenario can define more under its `variants:` key (config/README.md); it may
# not redefine these names. The aw_* variants name the shipped designs config/aw/<name>.yaml.
baseline:
  description: PX4-like cascade (5)-(7), saturated inverse mixer (16)
  params: {}
sequential_mixer:
  description: "baseline with the thrust-raising sequential desaturation (roll/pitch over thrust
    over yaw, thrust moved both ways: like PX4's roll/pitch airmode, MC_AIRMODE 1)"
  params:
    mixer: {method: thrust_raising}
aw_position:
  description: "position priority W = diag(1,1,1,0): anti-windup filter of paper 000 (17)-(18),
    design config/aw/position.yaml"
  params:
    cascade_controller: {aw_design: position}
    rate_controller: {aw_design: position}
aw_yaw:
  description: "yaw and altitude priority W = diag(0,0,1,1): anti-windup filter of paper 000
    (17)-(18), design config/aw/yaw.yaml"
  params:
    cascade_controller: {aw_design: yaw}
    rate_controller: {aw_design: yaw}
aw_equal:
  description: "equal weights W = diag(1,1,1,1): anti-windup filter of paper 000 (17)-(18),
    design config/aw/equal.yaml"
  params:
    cascade_controller: {aw_design: equal}
    rate_controller: {aw_design: equal}
px4_mixer:
  description: baseline with PX4's sequential desaturation, MC_AIRMODE 0 (airmode off)
  params:
    mixer: {method: sequential_desaturation, sequential_desaturation.airmode: 0}
px4_airmode1:
  description: baseline with PX4's sequential desaturation, MC_AIRMODE 1 (roll/pitch airmode)
  params:
    mixer: {method: sequential_desaturation, sequential_desaturation.airmode: 1}
px4_airmode2:
  description: baseline with PX4's sequential desaturation, MC_AIRMODE 2 (roll/pitch/yaw airmode)
  params:
    mixer: {method: sequential_desaturation, sequential_desaturation.airmode: 2}
px4_attitude:
  description: "baseline with PX4's attitude law (tilt first, yaw weight 0.4, rate limits
    220/220/200 deg/s)"
  params:
    cascade_controller: {attitude_law: px4}
px4_full:
  description: PX4's mixer (MC_AIRMODE 0) and PX4's attitude law
  params:
    mixer: {method: sequential_desaturation, sequential_desaturation.airmode: 0}
    cascade_controller: {attitude_law: px4}
# Paper 003's attitude/altitude controllers (stack attitude_altitude): the gains are the
# section `controller` of config/attitude_altitude/<airframe>.yaml. A scenario with
# `references` is flown as it is; one with `setpoints` gets paper 000's position loop above the
# controller (attitude_altitude_controller position_loop).
aibc:
  description: paper 003 adaptive integral backstepping (AIBC), (20)-(45)
  stack: attitude_altitude
  params:
    attitude_altitude_controller: {controller: aibc}
aibc_fixed:
  description: paper 003 AIBC without adaptation (A^ = 0, m^ = m)
  stack: attitude_altitude
  params:
    attitude_altitude_controller: {controller: aibc_fixed}
tlc_pid:
  description: paper 003 PID, Table 1 (TLC tuning as printed)
  stack: attitude_altitude
  params:
    attitude_altitude_controller: {controller: tlc_pid}
tlc_pid_retuned:
  description: paper 003 PID, TLC retune for the airframe (gains section tlc_pid_retuned)
  stack: attitude_altitude
  params:
    attitude_altitude_controller: {controller: tlc_pid_retuned}
integral_lqr:
  description: paper 003 integral LQR, Bryson weights (16), CARE (14)
  stack: attitude_altitude
  params:
    attitude_altitude_controller: {controller: integral_lqr}
# Beyond paper 003: the same controllers with their anti_windup option (the mixer's q_X stops
# the integrators, and AIBC's adaptive estimates, from growing into a saturation;
# docs/paper003.md, "A saturation-safe option"). Off in the variants above.
aibc_safe:
  description: "AIBC with anti_windup: chi1, chi2 (A^) and m^ held while a step would grow into
    the saturation q_X reports"
  stack: attitude_altitude
  params:
    attitude_altitude_controller: {controller: aibc, aibc.anti_windup: true}
tlc_pid_safe:
  description: "PID (Table 1) with anti_windup: each integrator held while its step would grow
    into the saturation q_X reports"
  stack: attitude_altitude
  params:
    attitude_altitude_controller: {controller: tlc_pid, tlc_pid.anti_windup: true}
integral_lqr_safe:
  description: "integral LQR with anti_windup: each integrator held while its step would grow
    into the saturation q_X reports"
  stack: attitude_altitude
  params:
    attitude_altitude_controller: {controller: integral_lqr, integral_lqr.anti_windup: true}
# PX4's shipped defaults, as far as the package expresses them (docs/px4_comparison.md, "The
# px4_defaults variant"), to compare a run with a PX4 log as PX4 flies.
px4_defaults:
  description: "PX4 v1.15's defaults: sequential desaturation with MC_AIRMODE 0; PX4's attitude
    law with MC_ROLL_P = MC_PITCH_P = 6.5, MC_YAW_P = 2.8 [1/s], MC_YAW_WEIGHT 0.4,
    MC_ROLLRATE_MAX = MC_PITCHRATE_MAX = 220, MC_YAWRATE_MAX = 200 deg/s, and the setpoint's yaw
    rate fed forward (trajectory_setpoint.yawspeed; 0 for position/yaw setpoints). Not PX4's:
    the rate PID (MC_*RATE_P/I/D/K are normalised torque units), the position loop (MPC_* gains
    are accelerations, and its velocity, tilt and thrust limits are not modelled), the filters
    and loop rates"
  params:
    mixer: {method: sequential_desaturation, sequential_desaturation.airmode: 0}
    cascade_controller:
      attitude_law: px4
      kp_att: [6.5, 6.5, 2.8]
      px4.yaw_weight: 0.4
      px4.rate_max: [220.0, 220.0, 200.0]
      yaw_rate_ff: true
# Paper 001's robust rate controller C_RP in the chain: `statespace.design: robust` is
# config/rate/<airframe>_robust.yaml (quad synth-rate), so one variant flies the x500's or the
# tiltquad's C_RP; `aw_design: c_rp_<name>` is config/aw/<airframe>_c_rp_<name>.yaml, paper
# 000's AW filter designed over that C_RP (quad synth-aw --variant c_rp; docs/chain.md).
c_rp:
  description: "paper 001's robust rate controller C_RP (config/rate/<airframe>_robust.yaml)
    under paper 000's cascade"
  params:
    rate_controller: {type: statespace, statespace.design: robust}
c_rp_aw_position:
  description: "C_RP with paper 000's AW filter, position priority W = diag(1,1,1,0) (design
    config/aw/<airframe>_c_rp_position.yaml)"
  params:
    rate_controller: {type: statespace, statespace.design: robust, aw_design: c_rp_position}
    cascade_controller: {aw_design: c_rp_position}
c_rp_aw_yaw:
  description: "C_RP with paper 000's AW filter, yaw and altitude priority W = diag(0,0,1,1)
    (design config/aw/<airframe>_c_rp_yaw.yaml)"
  params:
    rate_controller: {type: statespace, statespace.design: robust, aw_design: c_rp_yaw}
    cascade_controller: {aw_design: c_rp_yaw}
