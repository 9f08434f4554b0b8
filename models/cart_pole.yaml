# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# The cart-pole (an inverted pendulum on a cart), free: a cart slides along the x axis
# without friction, a pole hinged on it starts 10 deg from upright and falls. Nothing
# drives the cart (drives come later), so the pole swings through the bottom and back, and
# the cart recoils: the horizontal momentum of cart and pole stays zero (no horizontal
# force acts), which is a check on the run: the system's centre of mass does not move in x.
# Check it:  mbsim validate models/cart_pole.yaml
# Run it:    mbsim run models/cart_pole.yaml
# Look at:   joints/rail/displacement (the cart), joints/pivot/angle (the pole)

mbsim: 2
name: cart-pole
gravity: [0, -9.807]            # m/s^2; the scene has x to the right, y up

bodies:
  cart: {type: rigid, mass: 1.0, inertia: 0.01, points: {top: [0, 0.05]}}
  pole: {type: bar, mass: 0.3, length: 0.8}

joints:
  # the cart's centre slides along the x axis, its rotation locked (angle 0)
  rail:  {type: slider, parent: ground, at: [0, 0], axis: [1, 0], child: cart,
          child_point: [0, 0]}
  # the pole's end a is pinned to the top of the cart; the pole's angle is its own,
  # relative to the cart: 90 deg is upright
  pivot: {type: hinge, parent: cart, parent_point: top, child: pole, child_point: a}

initial:
  rail:  {displacement: 0, displacement_rate: 0}
  pivot: {angle: 80 deg, rate: 0}

simulation: {t_end: 5, dt: 0.001, tolerance: 1.0e-12}
