# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# Kapitza's pendulum shaken too slowly: models/kapitza.yaml with ω = 30 rad/s instead of
# 90. Now a² ω² = 9 m²/s² is below the threshold 2 g L = 19.6 m²/s² (docs/derivation.md
# §14a; L = I/(m d) = 2 l/3 = 1 m the bar's equivalent length), the effective potential
#     U(θ) = m g d cos θ + (m d a ω)² / (4 I) · sin² θ
# has a maximum on top, Ω² = (a ω)² / (2 L²) − g / L = 4.5 − 9.8 = −5.3 s⁻² (the angle off
# upright grows about e-fold in 1/√5.3 = 0.43 s), and the bar falls from 0.1 rad within
# a second, then swings about hanging down, shaken.
# Check it:  mbsim validate models/kapitza_slow.yaml
# Run it:    mbsim run models/kapitza_slow.yaml
# Look at:   joints/pivot/angle (the bar's angle: π/2 is upright), drives/shaker/force,
#            drives/shaker/work, energy/input

mbsim: 2
name: kapitza-slow
gravity: [0, -9.807]            # m/s^2; the scene has x to the right, y up

bodies:
  carrier: {type: point-mass, mass: 1.0}
  bar:     {type: bar, mass: 0.5, length: 1.5}

joints:
  # the bar's end 'a' on the carrier: a pin (a hinge with a point-mass end)
  pivot: {type: hinge, parent: carrier, child: bar, child_point: a}

drives:
  # the carrier's path (m): x = 0, y = a sin(ω t + π/2) = a cos(ω t)
  shaker:
    body: carrier
    x: 0
    y: {sine: {amplitude: 0.1 m, angular_frequency: 30 rad/s, phase: 90 deg}}

initial:
  pivot: {angle: 1.6707963267948966, rate: 0}     # rad: upright (π/2) + 0.1 rad

simulation: {t_end: 10, dt: 0.0002, tolerance: 1.0e-12}
