# yaml-language-server: $schema=../../../schemas/mechanism.schema.json
#
# A mixed format-2 scene: a uniform bar hinged at its end 'a' to a fixed point, a plate
# hinged at the bar's other end 'b', and a free point mass beside them.
# Check it:  mbsim validate tests/data/format2/bar_plate_bob.yaml
# Run it:    mbsim run tests/data/format2/bar_plate_bob.yaml (HWP; the reference solver
#            refuses a point mass beside rigid bodies)

mbsim: 2                        # format 2: rigid bodies and hinges at points
name: compound-pendulum
gravity: [0, -9.807]            # m/s^2, pointing down; the scene has x right, y up

# Bodies, by name, by `type` (default point-mass). A body's angle phi is its local x axis
# from the scene's x axis, counter-clockwise; its point (a, b) sits at r + R(phi) (a, b),
# r the centre of mass. A bar's ends are its points 'a' (-L/2, 0) and 'b' (+L/2, 0), and
# its inertia is m L^2 / 12; a rigid body gives its inertia and names its points.
bodies:
  bar:   {type: bar, mass: 2 kg, length: 1.2 m}
  plate: {type: rigid, mass: 3, inertia: 0.2 kg*m^2, points: {pin: [-0.3, 0], tip: [0.3, 0.1]}}
  bob:   {mass: 1}              # a point mass no joint holds: free, falls from its position

# Joints, by name; `type: hinge` is required in format 2. A hinge holds the child's point
# `child_point` at the parent's `parent_point`, or at the fixed scene point `at` (parent
# ground, default [0, 0]). A point is a name of the body's points or [a, b] in its frame.
joints:
  pivot: {type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}
  elbow: {type: hinge, parent: bar, parent_point: b, child: plate, child_point: pin}

# Initial state. A hinge's angle is the child's rotation relative to the parent's,
# phi_child - phi_parent (ground's phi = 0): here the bar points 60 deg below the x axis.
# A free body gives its pose: position (and, for a rigid body, angle), velocity, rate.
initial:
  pivot: {angle: -60 deg, rate: 0}
  elbow: {angle: 10 deg, rate: 1 rad/s}
  bob:   {position: [1, 0], velocity: [0, 0.5]}

simulation: {t_end: 10, dt: 0.001}
