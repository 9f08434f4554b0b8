# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# A triple pendulum hanging from a pivot at [0, 2] m. It shows the two forms of initial
# conditions: per joint (angle, rate) and per body (position, velocity).

mbsim: 1
name: triple-pendulum
description: Three equal links; the top one starts horizontal, given as a body position
gravity: [0, -9.807 m/s^2]      # units are accepted per component

bodies:
  a: {mass: 1 kg}
  b: {mass: 500 g}
  c: {mass: 0.25}

joints:
  top:    {parent: ground, at: [0, 2], child: a, length: 1}
  middle: {parent: a, child: b, length: 1}
  bottom: {parent: b, child: c, length: 100 cm}

initial:
  # Body form: `a` sits 1 m to the right of the pivot, i.e. joint `top` at +90 deg. The
  # position must lie on the rod's circle (to 1e-6 * length) and the velocity be
  # perpendicular to the rod; mbsim turns it into the joint's angle and rate.
  a: {position: [1, 2], velocity: [0, 0]}
  # Joint form: angle relative to straight down, counter-clockwise positive.
  middle: {angle: 0, rate: 60 deg/s}
  # `bottom` is not mentioned: it starts at angle 0, rate 0.

simulation: {t_end: 30, dt: 0.005, tolerance: 1.0e-10, max_iterations: 25}

output: {every: 2}              # keep every 2nd step

sections:
  top-through-bottom:
    joint: top
    direction: both             # the default; shown for clarity
    record: [middle, bottom]
