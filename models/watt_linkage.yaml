# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# Watt's linkage (1784), free under gravity: two equal rockers of length r = 0.5 m, the left
# one hanging from O1 = (-0.25, 0.5), the right one standing on O2 = (0.25, -0.5), their free
# ends joined by a coupler bar of length c = 0.5 m, horizontal in the symmetric pose. The
# coupler's midpoint 'mid' then moves on a near-straight line (y = 0) although every point
# of the linkage turns on a circle: for the left rocker turned by alpha from hanging, the
# midpoint is off the line by y = r^2 alpha^5 / (4 c) (1 + alpha^2 / 6) - 5 r^3 alpha^8 /
# (16 c^2) + O(alpha^9) while it moves by x = r alpha - r^2 alpha^4 / (4 c) + O(alpha^5)
# along it; the rockers' ends leave the line by r (1 - cos alpha), 30 mm at 20 deg.
#
# The hanging rocker is the heavier, so the linkage swings about the symmetric pose like a
# pendulum (period about 3 s). Released at rest with the left rocker turned 20 deg, it
# swings to -22.4 deg and back (gravity's pull is not quite even about the symmetric pose):
# the midpoint sweeps x = +0.17 ... -0.19 m, and y stays within 1.3 mm of the line
# (0.63 mm on the +x side).
# The coupler's hinge to the right rocker closes the loop: mbsim solves the coupler's and
# the right rocker's angles from the guesses (solve: true).
# Check it:  mbsim validate models/watt_linkage.yaml
# Run it:    mbsim run models/watt_linkage.yaml -o watt.h5
# Look at:   mbsim plot watt.h5 bodies.coupler.position.x bodies.coupler.position.y
#            (the coupler is a uniform bar: its centre of mass is the point 'mid')
#            mbsim animate watt.h5     # the trace follows the last body: the coupler's centre
#            mbsim poincare watt.h5    # the rockers' angles each time the left one hangs

mbsim: 2
name: watt-linkage
gravity: [0, -9.807]            # m/s^2; the scene has x to the right, y up

bodies:
  left:    {type: bar, mass: 1.0, length: 0.5}                 # the hanging rocker
  right:   {type: bar, mass: 0.5, length: 0.5}                 # the standing rocker
  coupler: {type: bar, mass: 0.5, length: 0.5, points: {mid: [0, 0]}}   # last: traced

joints:
  left_pivot:  {type: hinge, parent: ground, at: [-0.25, 0.5], child: left, child_point: a}
  right_pivot: {type: hinge, parent: ground, at: [0.25, -0.5], child: right, child_point: a}
  left_pin:    {type: hinge, parent: left, parent_point: b, child: coupler, child_point: a}
  right_pin:   {type: hinge, parent: coupler, parent_point: b, child: right, child_point: b}  # closes the loop

# The left rocker hangs at phi = -90 deg; turned 20 deg counter-clockwise it is at -70 deg
# (its end b moves to +x). The coupler (about horizontal, phi = 0: relative angle 70 deg) and
# the right rocker (standing at phi = 90 deg, leaning about 20 deg towards +x) are guesses.
initial:
  left_pivot:  {angle: -70 deg, rate: 0}
  left_pin:    {angle: 70 deg, rate: 0, solve: true}
  right_pivot: {angle: 70 deg, rate: 0, solve: true}

# Each time the left rocker swings through hanging, left to right: one per period.
sections:
  through-the-middle: {joint: left_pivot, angle: -90 deg, direction: increasing,
                       record: [left_pivot, right_pivot]}

simulation: {t_end: 10, dt: 0.001, tolerance: 1.0e-12}
