# yaml-language-server: $schema=../../schemas/sweep.schema.json
#
# The double pendulum's flip-time map: the seed pendulum (models/double_pendulum.yaml)
# released from rest at every pair of initial angles on a 317 x 317 grid, and the first
# time either link goes over the top (its angle leaves [-180 deg, 180 deg]).
# Run it:   mbsim sweep models/sweeps/flip-map.yaml
# Draw it:  mbsim map flip-map.h5 flip --log --degrees
# Every key is described in docs/sweep.md (from schemas/sweep.schema.json).

mbsim-sweep: 1
name: flip-map
description: Seed pendulum, first flip over 10 s, from rest at 317 x 317 initial angles
model: ../double_pendulum.yaml         # the base model, relative to this file

set:                                   # every member: these keys of the base model
  simulation.t_end: 10 s

grid:                                  # every combination is a member (first axis slowest)
  initial.shoulder.angle: {linspace: [-180 deg, 180 deg, 317]}
  initial.elbow.angle: {linspace: [-180 deg, 180 deg, 317]}

record:                                # per member, by name
  flip: {kind: flip}                   # first time any joint leaves [-180 deg, 180 deg] (s)

# a member stops once every record is settled (here: once it has flipped)
stop-early: true
