# The vertices of the tiltquad's AW designs (quad synth-aw --vertices): paper 000's eight
# (x1 or x2 = +-4 m, x3 = 2 m, psi = +-30 deg) with the positions doubled, the step of
# config/experiments/tiltquad_step_saturating.yaml: paper 000's step does not saturate the
# tiltquad (it hovers at 40 % of T_max and flies a softened cascade), twice that step does.
vertices:
  - [8.0, 0.0, 4.0, 0.5235987755982988]
  - [8.0, 0.0, 4.0, -0.5235987755982988]
  - [-8.0, 0.0, 4.0, 0.5235987755982988]
  - [-8.0, 0.0, 4.0, -0.5235987755982988]
  - [0.0, 8.0, 4.0, 0.5235987755982988]
  - [0.0, 8.0, 4.0, -0.5235987755982988]
  - [0.0, -8.0, 4.0, 0.5235987755982988]
  - [0.0, -8.0, 4.0, -0.5235987755982988]
