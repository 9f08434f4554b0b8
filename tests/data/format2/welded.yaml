# yaml-language-server: $schema=../../../schemas/mechanism.schema.json
#
# A plate welded to the end of a bar that swings from a fixed hinge: the two move as one
# rigid body, a physical pendulum whose period follows from the combined centre of mass
# and inertia about the hinge (tests/test_slider.py).
# Check it:  mbsim validate tests/data/format2/welded.yaml

mbsim: 2
name: welded
gravity: [0, -9.807]

bodies:
  bar:   {type: bar, mass: 2.0, length: 1.0}
  plate: {type: rigid, mass: 1.0, inertia: 0.05, points: {corner: [-0.2, 0.1]}}

joints:
  pivot: {type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}
  # the plate's corner held at the bar's end b, the plate turned 30 deg from the bar
  glue:  {type: weld, parent: bar, parent_point: b, child: plate, child_point: corner,
          angle: 30 deg}

initial:
  pivot: {angle: -30 deg, rate: 0}

simulation: {t_end: 5, dt: 0.001, tolerance: 1.0e-12}
