# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# The simplest mechanism: 1 kg on a 1 m rod, released from 10 deg. For small angles the
# period is 2 pi sqrt(L / g) = 2 pi sqrt(1 / 9.807) = 2.006 s, so 20 s is about 10 swings.
# Everything not written here takes its default (see docs/format.md).

mbsim: 1
name: single-pendulum
description: 1 kg on 1 m released from 10 deg; small-angle period 2 pi sqrt(L/g) = 2.006 s
gravity: [0, -9.807]            # m/s^2

bodies:
  bob: {mass: 1}                # kg; type point-mass is the default

joints:
  pivot: {parent: ground, child: bob, length: 1}   # hinge is the default type; at [0, 0]

initial:
  pivot: {angle: 10 deg}        # rate defaults to 0

simulation:
  t_end: 20                     # s
  dt: 0.01                      # s

# The bob swings through the bottom twice a period; count the crossings from left to right.
sections:
  bottom:
    joint: pivot
    direction: increasing       # angle defaults to 0
