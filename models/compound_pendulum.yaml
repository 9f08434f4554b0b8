# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# A compound pendulum: a uniform bar pinned at one end, released from 60 deg. Its exact
# motion is theta'' = -(3g/2L) sin(theta) (theta from hanging), whose period is an elliptic
# integral, T = 4 sqrt(2L/3g) K(sin^2(theta0/2)) = 2.0275 s here (tests check mbsim to 1e-6).
# Check it:  mbsim validate models/compound_pendulum.yaml
# Run it:    mbsim run models/compound_pendulum.yaml
# Every key is described in docs/format.md (generated from schemas/mechanism.schema.json).

mbsim: 2                        # format 2: rigid bodies and hinges at points
name: compound-pendulum
gravity: [0, -9.807]            # m/s^2; the scene has x to the right, y up

# A bar is a uniform slender rigid body: inertia m L^2/12 about its centre, its ends are the
# points 'a' (-L/2, 0) and 'b' (+L/2, 0) of its own frame (x along the bar, from a to b).
bodies:
  bar: {type: bar, mass: 2 kg, length: 1.2 m}

# A hinge holds a point of the child at a point of the parent (here: a fixed point of
# ground). Its angle is the child's rotation relative to the parent; a body's angle is its
# x axis from the scene's x axis, counter-clockwise, so the bar hanging straight down from
# 'a' is at -90 deg.
joints:
  pivot: {type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}

initial:
  pivot: {angle: -30 deg, rate: 0}        # 60 deg from hanging, at rest

# Crossings of the hanging position, swinging counter-clockwise: one per period.
sections:
  bottom: {joint: pivot, angle: -90 deg, direction: increasing}

simulation: {t_end: 20, dt: 0.001, tolerance: 1.0e-12}
