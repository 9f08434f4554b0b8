# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# A bob on a bar: a uniform bar pinned at one end, a point-mass bob hinged at its other end
# (a compound pendulum with a tip mass), released from 60 deg. The bob has no orientation:
# the hinge holds it at the bar's tip. Its exact motion is J_O theta'' = -(m_bar g L/2 +
# m_bob g L) sin(theta) (theta from hanging), J_O = m_bar L^2/3 + m_bob L^2, whose period is
# an elliptic integral, T = 4 sqrt(J_O / (g L (m_bar/2 + m_bob))) K(sin^2(theta0/2)) =
# 2.0802 s here (tests/test_point_joints.py checks mbsim against it).
# Check it:  mbsim validate models/bob_on_bar.yaml
# Run it:    mbsim run models/bob_on_bar.yaml
# Every key is described in docs/format.md (generated from schemas/mechanism.schema.json).

mbsim: 2                        # format 2: rigid bodies, bars and point masses at points
name: bob-on-bar
gravity: [0, -9.807]            # m/s^2; the scene has x to the right, y up

# A bar's ends are its points 'a' (-L/2, 0) and 'b' (+L/2, 0); a point mass has no points
# but its centre, [0, 0].
bodies:
  bar: {type: bar, mass: 2 kg, length: 1.2 m}
  bob: {type: point-mass, mass: 0.5 kg}

# The pivot's angle is the bar's rotation (its x axis from the scene's, counter-clockwise:
# hanging straight down from 'a' is -90 deg). The tip holds the bob's centre at the bar's
# end 'b'; a point mass has no angle, so the tip has no coordinate to give.
joints:
  pivot: {type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}
  tip: {type: hinge, parent: bar, parent_point: b, child: bob, child_point: [0, 0]}

initial:
  pivot: {angle: -30 deg, rate: 0}        # 60 deg from hanging, at rest

# Crossings of the hanging position, swinging counter-clockwise: one per period.
sections:
  bottom: {joint: pivot, angle: -90 deg, direction: increasing}

simulation: {t_end: 10, dt: 0.001, tolerance: 1.0e-12}
