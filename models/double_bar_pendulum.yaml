# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# A double pendulum of two uniform bars in format 2: the upper bar hinged at its end 'a' to
# a fixed pivot, the lower bar's end 'a' hinged at the upper bar's end 'b'.
# Check it:  mbsim validate models/double_bar_pendulum.yaml
# Run it:    mbsim run models/double_bar_pendulum.yaml

mbsim: 2
name: double-bar-pendulum
gravity: [0, -9.807]            # m/s^2

# A bar's frame has x along it from its end 'a' to its end 'b'; a bar hanging straight
# down from 'a' has phi = -90 deg. Its inertia about its centre is m L^2 / 12.
bodies:
  upper: {type: bar, mass: 1, length: 1}
  lower: {type: bar, mass: 0.5, length: 800 mm}

joints:
  shoulder: {type: hinge, parent: ground, at: [0, 2], child: upper, child_point: a}
  elbow:    {type: hinge, parent: upper, parent_point: b, child: lower, child_point: a}

# Angles are relative: the upper bar hangs straight down and turns at 1 rad/s, the lower
# bar is bent 90 deg counter-clockwise from it (so it points along +x) and at rest relative
# to it.
initial:
  shoulder: {angle: -90 deg, rate: 1 rad/s}
  elbow:    {angle: 90 deg, rate: 0}

simulation: {t_end: 10, dt: 0.001, tolerance: 1.0e-12}
