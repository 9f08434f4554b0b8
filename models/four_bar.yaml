# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# A four-bar linkage (crank-rocker), free under gravity: a crank hinged at A = (0, 0), a
# rocker hinged at D = (0.8 m, 0), a coupler joining their ends. Grashof: the shortest link
# plus the longest (0.2 + 0.8, the ground link) is less than the other two (0.7 + 0.5), so
# the crank turns full circles. The coupler's hinge to the rocker closes the loop: mbsim
# hangs the tree from the other joints and solves the loop's angles from the guesses.
# Check it:  mbsim validate models/four_bar.yaml
# Run it:    mbsim run models/four_bar.yaml

mbsim: 2
name: four-bar
gravity: [0, -9.807]            # m/s^2; the scene has x to the right, y up

bodies:
  crank:   {type: bar, mass: 0.5, length: 0.2}
  coupler: {type: bar, mass: 1.5, length: 0.7}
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
  B: {angle: -60 deg, rate: 0, solve: true}
  D: {angle: 100 deg, rate: 0, solve: true}

simulation: {t_end: 10, dt: 0.001, tolerance: 1.0e-12}
