# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# A torsional pendulum: a uniform bar (1 kg, 0.6 m) pinned at its end 'a' to ground, with a
# torsional spring at the pin (2 N m/rad, relaxed with the bar hanging, -90 deg) and a
# little damping, under gravity. About hanging, J theta'' = -(k + m g L/2) theta - c theta'
# with J = m L^2/3 = 0.12 kg m^2 (about the pin): omega = sqrt((2 + 2.942)/0.12) = 6.42
# rad/s, a period of 0.98 s. Without gravity the period is 2 pi sqrt(J/k) = 1.539 s (tests
# check both the closed form and the energy, which the discrete gradient keeps exactly).
# The spring must stay within half a turn of its rest angle (the run warns otherwise).
# Check it:  mbsim validate models/torsional_pendulum.yaml
# Run it:    mbsim run models/torsional_pendulum.yaml
# Look at:   joints/pivot/angle, /energy/dissipated

mbsim: 2
name: torsional-pendulum
gravity: [0, -9.807]            # m/s^2; the scene has x to the right, y up

bodies:
  bar: {type: bar, mass: 1 kg, length: 0.6 m}

joints:
  pivot: {type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}

forces:
  # the torque -stiffness (theta - rest_angle) - damping dtheta/dt on the bar (theta: the
  # hinge's angle, the bar's from the scene's x axis: hanging is -90 deg)
  coil: {type: torsional-spring, joint: pivot, stiffness: 2 N*m/rad, rest_angle: -90 deg,
         damping: 0.02 N*m*s/rad}

initial:
  pivot: {angle: -45 deg, rate: 0}        # 45 deg from hanging, at rest

simulation: {t_end: 10, dt: 0.001, tolerance: 1.0e-12}
