# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# The elastic (spring) pendulum: a 1 kg bob on a linear spring from a fixed pivot, under
# gravity, with no rod. The bob is a free body: no joint holds it, so its initial state is
# given as a position (and velocity). Stretch and swing exchange energy; from a large start
# like this one the motion is chaotic. The scheme keeps the energy constant to round-off
# (the spring's terms are a discrete gradient: docs/derivation.md §9).
# --method reference integrates it in minimum coordinates (the bob's x, y; the spring as a
# generalised force): tests/test_reference_spring.py compares the two.

mbsim: 1
name: elastic-pendulum
description: 1 kg on a 40 N/m spring of rest length 1 m from the origin, released stretched and to the side
gravity: [0, -9.807]            # m/s^2

bodies:
  bob: {mass: 1}                # kg

forces:
  spring:
    type: spring-damper
    between: [ground, bob]      # the fixed point `at` and the bob
    at: [0, 0]                  # m
    stiffness: 40               # N/m: static stretch m g / k = 0.245 m
    rest_length: 1              # m
    # damping: 0                # N s/m, the default: conservative

initial:
  bob: {position: [0.8, -1.0], velocity: [0, 0]}   # m, m/s

simulation:
  t_end: 30                     # s
  dt: 0.005                     # s: the spring's period 2 pi sqrt(m/k) = 0.99 s, ~200 steps
