# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# A slider-crank (the mechanism of a piston engine), free under gravity: a crank hinged at
# the origin, a connecting rod from the crank's end to a block (the piston) that slides
# along the x axis. The crank is spun up and then left alone: gravity on the crank and rod
# speeds it up and slows it down as it turns, and the block oscillates between its dead
# centres at x = 0.3 +- 0.1 m. The rod's hinge to the block closes the loop: mbsim hangs the
# tree from the other joints and solves the rod's angle and the block's place from guesses.
# Check it:  mbsim validate models/slider_crank.yaml
# Run it:    mbsim run models/slider_crank.yaml
# Look at:   joints/guide/displacement (the piston stroke), joints/guide/reaction (the
#            force of the guide on the piston), joints/crank_pin/angle

mbsim: 2
name: slider-crank
gravity: [0, -9.807]            # m/s^2; the scene has x to the right, y up

bodies:
  crank:  {type: bar, mass: 0.5, length: 0.1}
  rod:    {type: bar, mass: 1.0, length: 0.3}
  piston: {type: rigid, mass: 2.0, inertia: 0.002}    # kg, kg m^2 about its centre

joints:
  crank_pin: {type: hinge, parent: ground, at: [0, 0], child: crank, child_point: a}
  big_end:   {type: hinge, parent: crank, parent_point: b, child: rod, child_point: a}
  # the piston's centre slides along the x axis of the scene, its rotation locked
  guide:     {type: slider, parent: ground, at: [0, 0], axis: [1, 0], child: piston,
              child_point: [0, 0]}
  wrist_pin: {type: hinge, parent: piston, parent_point: [0, 0], child: rod,
              child_point: b}      # closes the loop

# The crank's angle and rate are given exactly; the rod's angle and the piston's place are
# guesses that mbsim corrects so that the wrist pin closes (with the least change).
initial:
  crank_pin: {angle: 60 deg, rate: 20 rad/s}
  big_end:   {angle: -80 deg, solve: true}
  guide:     {displacement: 0.3 m, solve: true}

simulation: {t_end: 5, dt: 0.001, tolerance: 1.0e-12}
