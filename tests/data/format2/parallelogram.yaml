# yaml-language-server: $schema=../../../schemas/mechanism.schema.json
#
# A parallelogram four-bar (crank = rocker = 0.5 m, coupler = ground = 0.8 m), free under
# gravity and cranking: twice a turn all four links line up (its change points), where the
# loop's constraints are dependent and the linkage could fold into an antiparallelogram.
# A run passes them on the parallelogram branch (tests/test_singular.py).
# Check it:  mbsim validate tests/data/format2/parallelogram.yaml

mbsim: 2
name: parallelogram
gravity: [0, -9.807]            # m/s^2; the scene has x to the right, y up

bodies:
  crank:   {type: bar, mass: 0.5, length: 0.5}
  coupler: {type: bar, mass: 1.5, length: 0.8}
  rocker:  {type: bar, mass: 1.2, length: 0.5}

joints:
  A: {type: hinge, parent: ground, at: [0, 0], child: crank, child_point: a}
  B: {type: hinge, parent: crank, parent_point: b, child: coupler, child_point: a}
  D: {type: hinge, parent: ground, at: [0.8, 0], child: rocker, child_point: a}
  C: {type: hinge, parent: coupler, parent_point: b, child: rocker, child_point: b}   # closes the loop

# The crank's angle and rate are given exactly; the coupler's and rocker's are guesses that
# mbsim corrects so that C closes (with the least change), velocities too.
initial:
  A: {angle: 90 deg, rate: 6 rad/s}
  B: {angle: -90 deg, rate: 0, solve: true}
  D: {angle: 90 deg, rate: 0, solve: true}

simulation: {t_end: 10, dt: 0.001, tolerance: 1.0e-12}
