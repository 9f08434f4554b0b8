# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# A spring-mass-damper: a 1 kg block on a horizontal slider to ground, pulled back to
# displacement 0 by an axial spring (100 N/m) and slowed by a damper (0.4 N s/m), released
# 0.1 m out. No gravity acts along the rail (it is horizontal), so the block's displacement
# is the underdamped oscillation of m x'' + c x' + k x = 0:
#   x(t) = x0 e^(-zeta w t) (cos(wd t) + zeta w / wd sin(wd t)),
#   w = sqrt(k/m) = 10 rad/s, zeta = c / (2 sqrt(k m)) = 0.02, wd = w sqrt(1 - zeta^2)
# (tests/test_forces2.py checks mbsim against it at order 2). The energy budget closes
# exactly: /energy/total + /energy/dissipated stays E(0) = 0.5 J to round-off.
# Check it:  mbsim validate models/spring_mass_damper.yaml
# Run it:    mbsim run models/spring_mass_damper.yaml
# Look at:   joints/rail/displacement, /energy/dissipated

mbsim: 2
name: spring-mass-damper
gravity: [0, -9.807]            # m/s^2: down, across the rail (the slider carries it)

bodies:
  block: {type: rigid, mass: 1 kg, inertia: 0.01}

joints:
  # the block's centre slides along the scene's x axis, its rotation locked
  rail: {type: slider, parent: ground, at: [0, 0], axis: [1, 0], child: block,
         child_point: [0, 0]}

forces:
  # on the slider's displacement s: the force -stiffness (s - rest) - damping ds/dt
  spring: {type: axial-spring, joint: rail, stiffness: 100 N/m, rest: 0 m,
           damping: 0.4 N*s/m}

initial:
  rail: {displacement: 0.1 m, displacement_rate: 0}

# 20 steps per period are the least the dt check accepts; 1 ms is ~630
simulation: {t_end: 10, dt: 0.001, tolerance: 1.0e-12}
