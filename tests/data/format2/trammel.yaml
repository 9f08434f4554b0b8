# yaml-language-server: $schema=../../../schemas/mechanism.schema.json
#
# The trammel of Archimedes as a pendulum: a bar whose end 'a' slides in a slot along the
# x axis and whose end 'b' slides in a slot along the y axis (two pin-slots of ground),
# under gravity along -y. Its centre of mass moves on a circle of radius L/2 about the
# corner, so it swings as a bar pinned at its end would: theta'' = -(3g/2L) sin(theta),
# theta the angle of end b's slot position from hanging (b at (0, -L)). Every point of the
# bar traces an ellipse. The slot of 'b' closes the loop.
# Check it:  mbsim validate tests/data/format2/trammel.yaml

mbsim: 2
name: trammel
gravity: [0, -9.807]

bodies:
  bar: {type: bar, mass: 1.0, length: 1.0, points: {quarter: [-0.25, 0]}}

joints:
  floor: {type: pin-slot, parent: ground, at: [0, 0], axis: [1, 0], child: bar,
          child_point: a}
  wall:  {type: pin-slot, parent: ground, at: [0, 0], axis: [0, 1], child: bar,
          child_point: b}      # closes the loop

# swung 60 deg from hanging: end a at x = L sin 60 deg, the bar pointing from a to b
# at -150 deg (b on the wall at y = -L cos 60 deg)
initial:
  floor: {displacement: 0.8660254037844386, angle: -150 deg}

simulation: {t_end: 3, dt: 0.001, tolerance: 1.0e-12}
