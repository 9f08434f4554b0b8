# yaml-language-server: $schema=../schemas/mechanism.schema.json
#
# Kapitza's pendulum: an inverted pendulum made stable by shaking its pivot. A bar
# (length l = 1.5 m) stands *up* from its end 'a', hinged to a carrier (a point mass) that a
# path drive moves up and down, y(t) = a cos(ω t) (a sine with phase π/2: the carrier
# starts at rest at the top of its stroke), x = 0. Started 0.1 rad off upright, it stays up.
#
# Why (docs/derivation.md §14a): in the carrier's frame gravity is g + ÿ(t); with θ from
# upright, the bar's moment of inertia I = m l²/3 about the pivot and its centre d = l/2
# from it, I θ̈ = m d (g + ÿ) sin θ: a simple pendulum of the equivalent length
# L = I / (m d) = 2 l / 3. Averaged over the fast shake (Kapitza), the slow angle moves in
# the effective potential
#     U(θ) = m g d cos θ + (m d a ω)² / (4 I) · sin² θ,
# whose top θ = 0 is a minimum when
#     a² ω² > 2 g I / (m d) = 2 g L      (for a point mass on a rod of length L the same
#                                        with L its length; for this bar, (4/3) g l).
# Here L = 1 m, 2 g L = 19.6 m²/s²; a = 0.1 m (a/L = 0.1) and ω = 90 rad/s give
# a² ω² = 81 m²/s², 4.1 times the threshold. The slow motion about the top has
#     Ω² = (a ω)² / (2 L²) − g / L = 40.5 − 9.8 = 30.7 s⁻²   (Ω = 5.5 rad/s, 2π/Ω = 1.1 s),
# well apart from the shake (ω/Ω = 16), with a jitter of (a/L) sin θ ≈ 0.01 rad on top.
# The slower shake of models/kapitza_slow.yaml (a² ω² < 2 g L) lets the bar fall.
# Check it:  mbsim validate models/kapitza.yaml
# Run it:    mbsim run models/kapitza.yaml
# Look at:   joints/pivot/angle (the bar's angle: π/2 is upright), drives/shaker/force,
#            drives/shaker/work, energy/input

mbsim: 2
name: kapitza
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
    y: {sine: {amplitude: 0.1 m, angular_frequency: 90 rad/s, phase: 90 deg}}

initial:
  pivot: {angle: 1.6707963267948966, rate: 0}     # rad: upright (π/2) + 0.1 rad

simulation: {t_end: 60, dt: 0.0002, tolerance: 1.0e-12}
