# yaml-language-server: $schema=../../../schemas/mechanism.schema.json
#
# A plate pendulum in format 2: a rigid plate hung from a fixed pin through one of its named
# points, the pin 0.25 m above and 0.1 m beside its centre of mass.
# Check it:  mbsim validate tests/data/format2/plate_pendulum.yaml

mbsim: 2
name: plate-pendulum
gravity: [0, -9.807]

# A rigid body: mass, inertia about its centre of mass, named points in its frame (m, origin
# at the centre of mass).
bodies:
  plate:
    type: rigid
    mass: 4 kg
    inertia: 1500 kg*cm^2
    points:
      hole: [-0.1, 0.25]
      corner: [0.2, -0.25]

joints:
  pin: {type: hinge, parent: ground, at: [0, 1], child: plate, child_point: hole}

# The plate turned 30 deg counter-clockwise, swinging at 2 rad/s.
initial:
  pin: {angle: 30 deg, rate: 2 rad/s}

simulation: {t_end: 5, dt: 0.001}
