# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# The slider-crank of models/slider_crank.yaml with its crank driven by a motor in speed
# mode: the crank turns at exactly 20 rad/s whatever the load, so the mechanism has no
# degree of freedom left and the piston follows the closed form of the crank angle,
#     x = r cos θ + (l² − r² sin² θ)^(1/2),   θ = θ₀ + ω t,
# (r = 0.1 m, l = 0.3 m), to round-off at any dt. The motor's torque (what it takes to
# keep the rate against the inertia of rod and piston and against gravity) and its work
# are the results to look at.
# Check it:  mbsim validate models/slider_crank_driven.yaml
# Run it:    mbsim run models/slider_crank_driven.yaml
# Look at:   drives/motor/torque, drives/motor/power, drives/motor/work,
#            joints/guide/displacement (the piston stroke), energy/input

mbsim: 2
name: slider-crank-driven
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

# the motor: the crank's angle is 60° + 20 rad/s · t (its rate integrated from the
# initial angle)
drives:
  motor: {joint: crank_pin, rate: 20 rad/s}

# The crank's angle is given (its rate is the motor's); the rod's angle and the piston's
# place are guesses that mbsim corrects so that the wrist pin closes.
initial:
  crank_pin: {angle: 60 deg}
  big_end:   {angle: -80 deg, solve: true}
  guide:     {displacement: 0.3 m, solve: true}

simulation: {t_end: 2, dt: 0.001, tolerance: 1.0e-12}
