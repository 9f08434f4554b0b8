# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# A hinged pendulum pulled by a damped spring to a fixed point beside it. The damper
# removes energy every step; the results file's /energy/dissipated holds the work removed
# so far, and total − input + dissipated stays at E(0) to round-off (the run summary
# reports the drift of that balance). --method reference integrates it too (the spring as
# the generalised force Jᵀ F on the joint angle, the damper's work as one more state).

mbsim: 1
name: damped-spring-pendulum
description: 1 kg on a 1 m rod from 60 deg, a 10 N/m spring with 0.8 N s/m damping to (1.5, -1)
gravity: [0, -9.807]            # m/s^2

bodies:
  bob: {mass: 1}                # kg

joints:
  pivot: {parent: ground, child: bob, length: 1}   # at [0, 0]

forces:
  damper:
    type: spring-damper
    between: [bob, ground]
    at: [1.5, -1]               # m
    stiffness: 10               # N/m
    rest_length: 0.5            # m
    damping: 0.8                # N s/m

initial:
  pivot: {angle: 60 deg}

simulation:
  t_end: 20                     # s
  dt: 0.005                     # s
