# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# The damped, driven pendulum in its chaotic regime (Baker and Gollub, "Chaotic Dynamics",
# q = 2, g = 1.5, ω_D = 2/3): a bar hinged at its end under gravity, a viscous damper at the
# hinge and a sinusoidal torque. With I = m l²/3 about the pivot, d = l/2 and
# ω₀² = m g d / I = 3 g / (2 l) (here ω₀ = 3.8355 rad/s for l = 1 m), in τ = ω₀ t it reads
#     θ'' + θ'/q + sin θ = g_D cos(ω_D τ)
# with c = I ω₀ / q (damping), the torque's amplitude g_D m g d and its angular frequency
# ω_D ω₀ = 2.5570 rad/s (period T = 2.4573 s). The motion never settles: sampled once per
# drive period (the section 'strobe') it fills a strange attractor.
# Check it:  mbsim validate models/driven_pendulum.yaml
# Run it:    mbsim run models/driven_pendulum.yaml
# Look at:   mbsim poincare driven_pendulum.h5 --section strobe   (the attractor)
#            energy/input (the torque's work), energy/dissipated (the damper's)

mbsim: 2
name: driven-pendulum
gravity: [0, -9.807]

bodies:
  bar: {type: bar, mass: 1.0, length: 1.0}        # I = m l²/3 = 1/3 kg m² about its end

joints:
  pivot: {type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}

forces:
  damper: {type: torsional-spring, joint: pivot, stiffness: 0, damping: 0.639238}  # I ω₀ / q
  drive:  {type: load, body: bar, torque: {sine: {amplitude: 7.35525 N m,           # g_D m g d
                                                  period: 2.4572956 s,             # 2π/(ω_D ω₀)
                                                  phase: 90 deg}}}                 # a cosine

sections:
  # once per drive period
  strobe: {every: 2.4572956 s, record: [pivot]}

initial:
  pivot: {angle: -90 deg, rate: 0}                # hanging, at rest

simulation: {t_end: 2500, dt: 0.0025, tolerance: 1.0e-12}
