# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# The double pendulum of models/double_pendulum.yaml released from 90 deg, where its motion
# is chaotic: two point masses on rigid massless rods, the upper one hanging from a fixed
# pivot at the origin. Only the name, description and initial angles differ.
# Check it:  mbsim validate models/double_pendulum_chaotic.yaml
# Run it:    mbsim run models/double_pendulum_chaotic.yaml
# Every key is described in docs/format.md (generated from schemas/mechanism.schema.json).

mbsim: 1                        # format version: always 1 for now
name: double-pendulum-chaotic   # also the default name of the results file
description: Seed paper double pendulum released from 90 deg (chaotic)
space: planar                   # x to the right, y up
gravity: [0, -9.807]            # m/s^2, pointing down

# Bodies, by name. Format 1 has point masses only; `type: point-mass` is the default.
# Numbers are SI: mass in kg.
bodies:
  upper: {type: point-mass, mass: 2}
  lower: {type: point-mass, mass: 1}

# Joints, by name. A hinge joins `parent` (ground or a body) to `child` by a rigid massless
# rod of `length` (m). `at` is the pivot, for a ground parent only (default [0, 0]).
# A joint's angle is measured from straight down, counter-clockwise positive.
joints:
  shoulder: {type: hinge, parent: ground, at: [0, 0], child: upper, length: 5}
  elbow:    {type: hinge, parent: upper, child: lower, length: 2}

# Initial state, per joint: angle and rate (d angle / dt). A string with a unit is fine
# wherever a quantity goes: '30 deg', '90 deg/s', '500 mm'.
initial:
  shoulder: {angle: 90 deg, rate: 0}
  elbow:    {angle: 90 deg, rate: 0}

simulation:
  t_end: 500                    # s (t_start defaults to 0)
  dt: 0.01                      # s
  tolerance: 1.0e-10            # relative Newton tolerance per step

output: {every: 1}              # keep every step in the results file

# Poincare sections, detected during the run. Here: each time the upper link swings from
# right to left through the vertical, record the elbow's angle and rate.
sections:
  right-to-left:
    joint: shoulder             # the shoulder angle crosses ...
    angle: 0                    # ... 0 (mod 2 pi) ...
    direction: decreasing       # ... while decreasing (decreasing | increasing | both)
    record: [elbow]             # joints recorded at each crossing (default: all)
