"""Point masses as joint ends in format 2: a bob hinged at a bar's tip (a pin: the quadratic
element's two perpendicular lines with a point-mass end), a bar hinged to a point mass, a
bead on a line (a pin-slot). Checked against things mbsim did not produce: the exact
elliptic-integral period of the physical pendulum, the closed form of a bead sliding down an
incline, the slider-crank's closed form, the tree-ODE reference of the equivalent rigid
chain; and the DAE reference (mbsim/kernels/dae_rigid.py) at second order."""
from __future__ import annotations

import math

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from scipy.special import ellipk

from _cli import fails
from _rigid_models import G, assert_jacobian_and_pattern
from mbsim.assembly.graph import build
from mbsim.cli.main import cli
from mbsim.elements.registry import index
from mbsim.model.loader import load_model
from mbsim.model.types import Prismatic

BOB = """\
mbsim: 2
name: bob-on-bar
gravity: [0, -{g}]
bodies:
  bar: {{type: bar, mass: {mbar}, length: {L}}}
  bob: {{type: point-mass, mass: {mbob}}}
joints:
  pivot: {{type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}}
  tip: {{type: hinge, parent: bar, parent_point: b, child: bob, child_point: [0, 0]}}
initial:
  pivot: {{angle: {phi} deg, rate: 0}}
sections:
  bottom: {{joint: pivot, angle: -90 deg, direction: increasing}}
simulation: {{t_end: {t_end}, dt: {dt}, tolerance: 1.0e-12}}
"""

BEAD = """\
mbsim: 2
name: bead
gravity: [0, -9.807]
bodies:
  bead: {type: point-mass, mass: 0.3}
joints:
  wire: {type: pin-slot, parent: ground, at: [0.5, 1], axis: [AX, AY], child: bead,
         child_point: [0, 0]}
initial:
  wire: {displacement: 0.2, displacement_rate: 0.7}
simulation: {t_end: 2, dt: 0.01, tolerance: 1.0e-12}
"""

# a slider-crank whose piston is a point mass: held at the rod's end by a pin (tree) and on
# the x axis by a pin-slot (closing the loop)
CRANK_BEAD = """\
mbsim: 2
name: crank-bead
bodies:
  crank: {type: bar, mass: 1.0, length: 0.4}
  rod: {type: bar, mass: 0.5, length: 1.0}
  bead: {type: point-mass, mass: 0.8}     # the piston
gravity: [0, -9.807]
joints:                                   # the bead: a pin, then a pin-slot
  shaft: {type: hinge, parent: ground, at: [0, 0], child: crank, child_point: a}
  wrist: {type: hinge, parent: crank, parent_point: b, child: rod, child_point: a}
  pin: {type: hinge, parent: rod, parent_point: b, child: bead, child_point: [0, 0]}
  guide: {type: pin-slot, parent: ground, at: [0, 0], axis: [1, 0], child: bead,
          child_point: [0, 0]}
initial:
  shaft: {angle: 60 deg, rate: 3}
  wrist: {angle: -80 deg, solve: true}
simulation: {t_end: 3, dt: 0.001, tolerance: 1.0e-12}
"""

# a bar hanging from a point mass (the point mass the hinge's parent, its point its centre)
KNEE = """\
mbsim: 2
name: knee
bodies:
  upper: {type: bar, mass: 1.5, length: 1.0}
  knee: {type: point-mass, mass: 0.7}
  lower: {type: bar, mass: 1.0, length: 0.8}
gravity: [0, -9.807]
joints:
  hip: {type: hinge, parent: ground, at: [0, 0], child: upper, child_point: a}
  knee_pin: {type: hinge, parent: upper, parent_point: b, child: knee, child_point: [0, 0]}
  ankle: {type: hinge, parent: knee, child: lower, child_point: a}
initial:
  hip: {angle: -60 deg, rate: 0.5}
  ankle: {angle: -45 deg, rate: 0}
simulation: {t_end: 3, dt: 0.001, tolerance: 1.0e-12}
"""


def _write(tmp_path, text, name):
    f = tmp_path / f"{name}.yaml"
    f.write_text(text)
    return f


def _run(tmp_path, text, name, *args):
    f = _write(tmp_path, text, name)
    out = tmp_path / f"{name}-{len(list(tmp_path.iterdir()))}.h5"
    result = CliRunner().invoke(cli, ["run", str(f), "-o", str(out), "-q", *args])
    assert result.exit_code == 0, result.output
    return h5py.File(out, "r")


def _positions(f):
    return np.stack([f[f"bodies/{b.decode() if isinstance(b, bytes) else b}/position"][:]
                     for b in f.attrs["bodies"]], axis=1)


def assert_second_order_against_the_dae(tmp_path, text):
    """HWP's centres against the DAE reference (rtol 1e-12) over the file's run, RMS at
    Δt = 2e-3 and 1e-3: observed order 2."""
    ref = _run(tmp_path, text, "ref", "--method", "reference", "--rtol", "1e-12", "--dt",
               "0.01")
    errors = {}
    for dt in (2e-3, 1e-3):
        with _run(tmp_path, text, "hwp", "--dt", str(dt), "--every",
                  str(round(0.01 / dt))) as a:
            d = _positions(a) - _positions(ref)
            errors[dt] = float(np.sqrt(np.mean(np.sum(d * d, axis=-1))))
    ref.close()
    order = math.log(errors[2e-3] / errors[1e-3]) / math.log(2.0)
    assert abs(order - 2.0) < 0.05, errors


@pytest.mark.parametrize("theta0", [10.0, 60.0, 150.0])
def test_bob_on_a_bar_swings_with_the_physical_pendulums_elliptic_period(tmp_path, theta0):
    """J_O θ'' = −(m_bar g L/2 + m_bob g L) sin θ, J_O = m_bar L²/3 + m_bob L²: period
    4 sqrt(J_O / (g L (m_bar/2 + m_bob))) K(sin²(θ₀/2)), to 1e-6 at dt 1e-4; energy to
    1e-11, joints to 1e-12 m; the bob at the bar's tip, the tip's angle −φ_bar (a point
    mass's angle is 0); its force on the bob Newton's m (a − g) to 1e-3."""
    L, mbar, mbob = 1.2, 2.0, 0.5
    J = mbar * L ** 2 / 3 + mbob * L ** 2
    exact = 4 * math.sqrt(J / (G * L * (mbar / 2 + mbob))) * ellipk(
        math.sin(math.radians(theta0) / 2) ** 2)
    text = BOB.format(g=G, L=L, mbar=mbar, mbob=mbob, phi=theta0 - 90.0, t_end=2.2 * exact,
                      dt=1e-4)
    with _run(tmp_path, text, "bob") as f:
        crossings, e = f["sections/bottom/time"][:], f["energy/total"][:]
        assert len(crossings) >= 2 and f["solver/constraint_violation"][:].max() <= 1e-12
        assert abs(np.diff(crossings).mean() / exact - 1.0) <= 1e-6, (crossings, exact)
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-11
        r, phi = f["bodies/bar/position"][:], f["bodies/bar/angle"][:]
        tip = r + L / 2 * np.stack([np.cos(phi), np.sin(phi)], axis=1)
        assert np.max(np.abs(tip - f["bodies/bob/position"][:])) <= 1e-12
        np.testing.assert_allclose(f["joints/tip/angle"][:], -phi, rtol=0, atol=1e-12)
        assert np.max(np.abs(f["joints/tip/displacement"][:])) <= 1e-12
        # the pin's force on the bob is Newton's m (a − g), a by central differences
        t, v, force = f["time"][:], f["bodies/bob/velocity"][:], f["joints/tip/reaction"][:]
        a = (v[2:] - v[:-2]) / (t[2:, None] - t[:-2, None])
        newton = mbob * (a - np.array([0.0, -G]))
        assert np.abs(newton - force[1:-1]).max() <= 1e-3 * np.abs(force[1:]).max()


def test_bead_on_an_incline_follows_its_closed_form(tmp_path):
    """A bead on a fixed line at α below the horizontal: s(t) = s₀ + v₀ t + ½ g sin α t²
    (constant acceleration: the midpoint rule is exact, so to round-off), by HWP and by the
    DAE; its position O + s u."""
    alpha = math.radians(25.0)
    u = np.array([math.cos(alpha), -math.sin(alpha)])
    text = BEAD.replace("AX", repr(float(u[0]))).replace("AY", repr(float(u[1])))
    for method in ("hwp", "reference"):
        with _run(tmp_path, text, "bead", "--method", method) as f:
            t = f["time"][:]
            s = 0.2 + 0.7 * t + 0.5 * G * math.sin(alpha) * t ** 2
            tol = 1e-12 if method == "hwp" else 1e-9
            np.testing.assert_allclose(f["joints/wire/displacement"][:], s, rtol=0,
                                       atol=tol * 10)
            np.testing.assert_allclose(f["bodies/bead/position"][:],
                                       np.array([0.5, 1.0]) + s[:, None] * u, rtol=0,
                                       atol=tol * 10)
            e = f["energy/total"][:]
            assert np.max(np.abs(e - e[0])) <= (1e-12 if method == "hwp" else 1e-9)


def test_slider_crank_with_a_point_mass_piston_closes_and_agrees_with_the_dae(tmp_path):
    """The bead where the crank angle puts it (x = r cos θ + sqrt(l² − r² sin² θ), closed
    form) to 1e-12 m; energy to 1e-11; HWP against the DAE reference at second order."""
    with _run(tmp_path, CRANK_BEAD, "crank", "--dt", "1e-4", "--every", "10") as f:
        e = f["energy/total"][:]
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-11
        assert f["solver/constraint_violation"][:].max() <= 1e-12
        th = f["bodies/crank/angle"][:]
        x = 0.4 * np.cos(th) + np.sqrt(1.0 - (0.4 * np.sin(th)) ** 2)
        bead = f["bodies/bead/position"][:]
        assert np.max(np.abs(bead[:, 0] - x)) <= 1e-12
        assert np.max(np.abs(bead[:, 1])) <= 1e-12
    assert_second_order_against_the_dae(tmp_path, CRANK_BEAD)


def _equivalent_rigid_chain(L1=1.0, m1=1.5, mk=0.7):
    """KNEE with the point mass welded into the upper bar: one rigid body of mass m1 + mk,
    its centre c along the bar from the bar's centre, J = m1 L²/12 + m1 c² + mk (L/2 − c)²,
    its ends at ∓L/2 − c; the lower bar hinged at its end b (the ankle's angle now relative
    to the upper body: −45° − (−60°), its rate 0 − 0.5; hinged to the point mass it is the lower bar's own)."""
    m = m1 + mk
    c = mk * (L1 / 2) / m
    J = m1 * L1 ** 2 / 12 + m1 * c ** 2 + mk * (L1 / 2 - c) ** 2
    return KNEE.replace("  upper: {type: bar, mass: 1.5, length: 1.0}\n",
                        f"  upper: {{type: rigid, mass: {m!r}, inertia: {J!r}, points: "
                        f"{{a: [{-L1 / 2 - c!r}, 0], b: [{L1 / 2 - c!r}, 0]}}}}\n").replace(
        "  knee: {type: point-mass, mass: 0.7}\n", "").replace(
        "  knee_pin: {type: hinge, parent: upper, parent_point: b, child: knee, "
        "child_point: [0, 0]}\n", "").replace("parent: knee, child: lower",
                                              "parent: upper, parent_point: b, child: lower"
                                              ).replace("ankle: {angle: -45 deg, rate: 0",
                                                        "ankle: {angle: 15 deg, rate: -0.5")


def test_a_bar_hung_from_a_point_mass_is_the_rigid_chain_with_the_mass_welded_in(tmp_path):
    """The point mass at the upper bar's tip, the lower bar hinged to the point mass: the
    same motion as one rigid upper body carrying the mass (its tree ODE reference,
    mbsim/kernels/tree_rigid.py, a formulation sharing nothing with the pin's terms), RMS
    position error ≤ 1e-6 m over 3 s at dt 1e-4 and second order; energy 1e-11; the ankle's
    angle the lower bar's own (the point mass's is 0); and the DAE of the point-mass model
    agrees with that reference to 1e-10 m."""
    rigid = _run(tmp_path, _equivalent_rigid_chain(), "rigid", "--method", "reference",
                 "--rtol", "1e-12", "--dt", "0.01")
    lower_ref = rigid["bodies/lower/position"][:]
    upper_ref = rigid["bodies/upper/angle"][:]
    rigid.close()
    with _run(tmp_path, KNEE, "dae", "--method", "reference", "--rtol", "1e-12",
              "--dt", "0.01") as d:
        assert np.max(np.abs(d["bodies/lower/position"][:] - lower_ref)) <= 1e-10
    errors = {}
    for dt in (1e-4, 2e-3, 1e-3):
        with _run(tmp_path, KNEE, "knee", "--dt", str(dt), "--every",
                  str(round(0.01 / dt))) as a:
            diff = a["bodies/lower/position"][:] - lower_ref
            errors[dt] = float(np.sqrt(np.mean(np.sum(diff * diff, axis=-1))))
            if dt == 1e-4:
                e = a["energy/total"][:]
                assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-11
                assert a["solver/constraint_violation"][:].max() <= 1e-12
                assert np.max(np.abs(a["bodies/upper/angle"][:] - upper_ref)) <= 1e-5
                np.testing.assert_allclose(a["joints/ankle/angle"][:],
                                           a["bodies/lower/angle"][:], rtol=0, atol=1e-12)
    assert errors[1e-4] <= 1e-6, errors
    order = math.log(errors[2e-3] / errors[1e-3]) / math.log(2.0)
    assert abs(order - 2.0) < 0.05, errors


@pytest.mark.parametrize("name", ["bob", "bead", "crank", "knee"])
def test_jacobian_matches_finite_differences_and_its_pattern(name, tmp_path):
    """The pin's and the bead's rows, with a point-mass child and a point-mass parent: the
    Jacobian against central differences of the residual, and no entry outside the
    pattern."""
    text = {"bob": BOB.format(g=G, L=1.2, mbar=2.0, mbob=0.5, phi=-30.0, t_end=1, dt=0.01),
            "bead": BEAD.replace("AX", "0.8").replace("AY", "-0.6"), "crank": CRANK_BEAD,
            "knee": KNEE}[name]
    model = load_model(_write(tmp_path, text, name))
    assert any(isinstance(j, Prismatic) for j in model.joints)
    g = build(model)
    assert len(g.elements[index("prismatic")][0]) >= 1
    assert_jacobian_and_pattern(g)


_TIP = "tip: {type: hinge, parent: bar, parent_point: b, child: bob, child_point: [0, 0]}"
HOSTILE = [
    ("off-centre", _TIP.replace("child_point: [0, 0]", "child_point: [0.1, 0]"),
     "joints.tip.child_point", "the hinge holds it at its centre, so its point is [0, 0]",
     "write 'child_point: [0, 0]'"),
    ("named-point", _TIP.replace("child_point: [0, 0]", "child_point: a"),
     "joints.tip.child_point", "'bob' is a point mass", "make 'bob' 'type: rigid'"),
    ("slider", _TIP.replace("type: hinge", "type: slider, axis: [1, 0]"),
     "joints.tip.child", "has no rotation for a slider to lock", "make it 'type: pin-slot'"),
    ("weld", _TIP.replace("type: hinge", "type: weld"), "joints.tip.child",
     "has no rotation for a weld to lock", "make it 'type: hinge'"),
    ("parent-off-centre", _TIP + "\n  foot: {type: hinge, parent: bob, parent_point: [0, 1], "
     "child: bar2, child_point: a}", "joints.foot.parent_point",
     "its point is [0, 0]", "(or leave it out)"),
    ("line-on-a-point-mass", _TIP + "\n  foot: {type: pin-slot, parent: bob, parent_point: "
     "[0, 0], axis: [1, 0], child: bar2, child_point: a}", "joints.foot.parent",
     "carries no line", "make 'bob' 'type: rigid' or 'type: bar'"),
]


@pytest.mark.parametrize("case", HOSTILE, ids=[c[0] for c in HOSTILE])
def test_hostile_point_mass_joints_say_where_and_what(case, tmp_path):
    name, joint, path, what, remedy = case
    text = BOB.format(g=G, L=1.2, mbar=2.0, mbob=0.5, phi=-30.0, t_end=1, dt=0.01)
    text = text.replace(_TIP, joint)
    if "bar2" in joint:
        text = text.replace("bodies:\n", "bodies:\n  bar2: {type: bar, mass: 1, length: 1}\n")
    f = _write(tmp_path, text, name)
    out = fails("validate", f, words=(what, remedy)).output
    rows = [r for r in out.splitlines() if f": {path}:" in r]  # FILE:LINE:COL: path: …
    assert rows and rows[0].startswith(f"{f}:") and rows[0].split(":")[1].isdigit(), out


@pytest.mark.parametrize("entry,words", [
    ("  tip: {angle: 10 deg}\n", "remove 'initial.tip'"),
])
def test_a_pin_on_a_point_mass_has_no_angle_to_give(entry, words, tmp_path):
    text = BOB.format(g=G, L=1.2, mbar=2.0, mbob=0.5, phi=-30.0, t_end=1, dt=0.01)
    text = text.replace("sections:", entry + "sections:")
    fails("validate", _write(tmp_path, text, "x"), words=("initial.tip.angle", words))


@pytest.mark.parametrize("name", ["bob", "crank", "knee"])
def test_the_dae_leaves_a_point_masss_angle_alone(name, tmp_path):
    """The reference's point mass has (x, y, φ) with a placeholder inertia: no row touches
    its φ (G's φ column zero at any state: its joints' points are its centre), so φ̈ = 0 and
    its ½ J ω² stays 0; the pin's rows are a hinge's P_c − P_p, G and γ their derivatives
    (central differences at random states)."""
    from mbsim.kernels import dae_rigid

    text = {"bob": BOB.format(g=G, L=1.2, mbar=2.0, mbob=0.5, phi=-30.0, t_end=1, dt=0.01),
            "crank": CRANK_BEAD, "knee": KNEE}[name]
    model = load_model(_write(tmp_path, text, name))
    dae = dae_rigid.rigid_dae(model)
    points = [3 * i + 2 for i, b in enumerate(model.bodies) if not hasattr(b, "inertia")]
    assert points and np.all(dae.y0[points] == 0.0) and np.all(dae.y0[dae.nq:][points] == 0)
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(3):
        y = np.concatenate([rng.uniform(-2, 2, dae.nq), rng.uniform(-3, 3, dae.nq)])
        y[dae.nq:][points] = 0.0
        _res, G_, gamma = dae.constraints(y)
        assert np.all(G_[:, points] == 0.0)
        assert np.all(dae.solve(y)[0][..., points] == 0.0)
        fd = np.stack([(dae.constraints(y + e)[0] - dae.constraints(y - e)[0]) / (2 * h)
                       for e in h * np.eye(2 * dae.nq)[:dae.nq]], axis=1)
        np.testing.assert_allclose(G_, fd, rtol=0, atol=1e-8 * np.abs(G_).max())
        move = np.concatenate([y[dae.nq:], np.zeros(dae.nq)])
        Gp, Gm = dae.constraints(y + h * move)[1], dae.constraints(y - h * move)[1]
        np.testing.assert_allclose(gamma, -(Gp - Gm) @ y[dae.nq:] / (2 * h), rtol=0,
                                   atol=1e-8 * np.abs(gamma).max())


# -- the rod: a massless distance link ------------------------------------------------------
ROD_PENDULUM = """\
mbsim: 2
name: rod-pendulum
gravity: [0, -9.807]
bodies:
  bob: {type: point-mass, mass: 1}
joints:
  pivot: {type: rod, parent: ground, at: [0, 0], child: bob, child_point: [0, 0], length: 1}
initial:
  pivot: {angle: -80 deg}       # its direction from the scene's x axis: 10 deg from hanging
simulation: {t_end: 20, dt: 0.01}
"""

# format 1's models/double_pendulum.yaml: a rod's angle is its direction from the parent's x
# axis (a point mass's is 0: the scene's), format 1's from straight down
ROD_DOUBLE = """\
mbsim: 2
name: rod-double
bodies:
  upper: {type: point-mass, mass: 2}
  lower: {type: point-mass, mass: 1}
gravity: [0, -9.807]
joints:
  shoulder: {type: rod, parent: ground, at: [0, 0], child: upper, child_point: [0, 0],
             length: 5}
  elbow: {type: rod, parent: upper, child: lower, child_point: [0, 0], length: 2}
initial:
  shoulder: {angle: -60 deg}
  elbow: {angle: -60 deg}
simulation: {t_end: 20, dt: 0.01, tolerance: 1.0e-10}
"""

# a four-bar whose coupler is a rod between the crank's and the rocker's ends (it closes the
# loop between two rigid bodies)
ROD_FOUR_BAR = """\
mbsim: 2
name: rod-four-bar
bodies:
  crank: {type: bar, mass: 1.0, length: 0.5}
  rocker: {type: bar, mass: 1.5, length: 0.9}
gravity: [0, -9.807]
joints:
  a: {type: hinge, parent: ground, at: [0, 0], child: crank, child_point: a}
  d: {type: hinge, parent: ground, at: [1.2, 0], child: rocker, child_point: a}
  coupler: {type: rod, parent: crank, parent_point: b, child: rocker, child_point: b,
            length: 1.0}
initial:
  a: {angle: 60 deg, rate: 2}
  d: {angle: 100 deg, solve: true}
simulation: {t_end: 3, dt: 0.001, tolerance: 1.0e-12}
"""


# a point mass on a rod from a swinging bar's end: the rod's angle is relative to the bar
ROD_ON_BAR = """\
mbsim: 2
name: rod-on-bar
bodies:
  crank: {type: bar, mass: 1.0, length: 0.5}
  bob: {type: point-mass, mass: 0.4}
gravity: [0, -9.807]
joints:
  a: {type: hinge, parent: ground, at: [0, 0], child: crank, child_point: a}
  sling: {type: rod, parent: crank, parent_point: b, child: bob, child_point: [0, 0],
          length: 1.0}
initial:
  a: {angle: 60 deg, rate: 2}
  sling: {angle: -100 deg, rate: 1}
simulation: {t_end: 3, dt: 0.001, tolerance: 1.0e-12}
"""


def test_a_rod_from_a_bar_places_its_bob_and_agrees_with_the_dae(tmp_path):
    """The tree places the bob at the bar's end plus L R(φ_bar + θ) x̂; HWP's rod angle (its
    direction from the bar's axis) against the DAE's (atan2, made continuous across
    samples) to 1e-3 rad at Δt = 1e-3; energy and length to round-off; second order."""
    with _run(tmp_path, ROD_ON_BAR, "hwp", "--every", "10") as a, \
            _run(tmp_path, ROD_ON_BAR, "dae", "--method", "reference", "--rtol", "1e-12",
                 "--dt", "0.01") as b:
        r, phi = a["bodies/crank/position"][:], a["bodies/crank/angle"][:]
        th = a["joints/sling/angle"][:]
        bob = (r + 0.25 * np.stack([np.cos(phi), np.sin(phi)], 1)
               + np.stack([np.cos(phi + th), np.sin(phi + th)], 1))
        assert np.max(np.abs(bob - a["bodies/bob/position"][:])) <= 1e-12
        assert np.max(np.abs(th - b["joints/sling/angle"][:])) <= 1e-3
        e = a["energy/total"][:]
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-12
        assert np.max(np.abs(a["joints/sling/displacement"][:] - 1.0)) <= 1e-12
    assert_second_order_against_the_dae(tmp_path, ROD_ON_BAR)


@pytest.mark.parametrize("mine,theirs", [(ROD_PENDULUM, "single_pendulum.yaml"),
                                         (ROD_DOUBLE, "double_pendulum.yaml")])
def test_a_rod_pendulum_is_format_1s_to_round_off(tmp_path, mine, theirs):
    """Format 1's rod rows f = |d|² − L², g = d·u and the rod row of the quadratic element
    (f the same, g = 2 d·u: μ halves) are the same equations: the positions agree to
    1e-12 m over 20 s (2000 steps), the rod's length is L, its angle format 1's − 90°."""
    from pathlib import Path

    models = Path(__file__).resolve().parents[1] / "models"
    one = _run(tmp_path, (models / theirs).read_text(), "one", "--t-end", "20", "--dt",
               "0.01")
    with _run(tmp_path, mine, "two") as two:
        for body in ("bob",) if "bob" in mine else ("upper", "lower"):
            d = two[f"bodies/{body}/position"][:] - one[f"bodies/{body}/position"][:]
            assert np.max(np.abs(d)) <= 1e-12, np.max(np.abs(d))
        first = "pivot" if "bob" in mine else "shoulder"
        np.testing.assert_allclose(two[f"joints/{first}/angle"][:],
                                   one[f"joints/{first}/angle"][:] - math.pi / 2, atol=1e-11)
        length = two[f"joints/{first}/displacement"][:]
        assert np.max(np.abs(length - length[0])) <= 1e-12
    one.close()


def test_a_rod_closing_a_four_bar_keeps_energy_and_agrees_with_the_dae(tmp_path):
    """The coupler a rod between two bars (a loop): energy to 1e-11, the rod's length to
    1e-12 m; HWP against the DAE reference at second order (RMS of the centres)."""
    with _run(tmp_path, ROD_FOUR_BAR, "fb", "--dt", "1e-4", "--every", "10") as f:
        e = f["energy/total"][:]
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-11
        assert f["solver/constraint_violation"][:].max() <= 1e-12
        rc, pc = f["bodies/crank/position"][:], f["bodies/crank/angle"][:]
        rr, pr = f["bodies/rocker/position"][:], f["bodies/rocker/angle"][:]
        gap = (rr + 0.45 * np.stack([np.cos(pr), np.sin(pr)], 1)
               - rc - 0.25 * np.stack([np.cos(pc), np.sin(pc)], 1))
        assert np.max(np.abs(np.hypot(*gap.T) - 1.0)) <= 1e-12
        np.testing.assert_allclose(f["joints/coupler/displacement"][:], 1.0, atol=1e-12)
    assert_second_order_against_the_dae(tmp_path, ROD_FOUR_BAR)


@pytest.mark.parametrize("text", [ROD_PENDULUM, ROD_DOUBLE, ROD_FOUR_BAR, ROD_ON_BAR],
                         ids=["pendulum", "double", "four-bar", "on-a-bar"])
def test_the_rods_jacobian_matches_finite_differences_and_its_pattern(text, tmp_path):
    g = build(load_model(_write(tmp_path, text, "rod")))
    assert_jacobian_and_pattern(g)


@pytest.mark.parametrize("edit,path,what,remedy", [
    (("length: 1}", "length: 0}"), "joints.pivot.length", "a rod needs a positive length",
     "use 'type: hinge'"),
    (("length: 1}", "length: -0.5}"), "joints.pivot.length", "is -0.5 m", "e.g. 'length: 1 m'"),
    (("bob: {type: point-mass, mass: 1}", "bob: {type: bar, mass: 1, length: 0.2}"),
     "joints.pivot.child", "the rod fixes where its point is, not how the body turns",
     "hinge it instead"),
    (("child_point: [0, 0], length", "child_point: [0.1, 0], length"),
     "joints.pivot.child_point", "the rod holds it at its centre", "'child_point: [0, 0]'"),
])
def test_hostile_rods_say_where_and_what(edit, path, what, remedy, tmp_path):
    text = ROD_PENDULUM.replace(*edit)
    f = _write(tmp_path, text, "rod")
    out = fails("validate", f, words=(what, remedy)).output
    rows = [r for r in out.splitlines() if f": {path}:" in r]
    assert rows and rows[0].startswith(f"{f}:") and rows[0].split(":")[1].isdigit(), out


def test_animate_draws_a_rod_between_centres_and_no_rod_for_a_pin(tmp_path):
    """``mbsim animate``'s topology: a format-2 rod from ground to a point mass, and between
    two point masses, is a drawn link (a ground pivot at its end); a pin (a hinge with a
    point-mass end) draws none (the bar's outline ends at the bob)."""
    from mbsim.post.frames import topology

    model = load_model(_write(tmp_path, ROD_DOUBLE, "dbl"))
    rods, pivots = topology(model, [b.name for b in model.bodies])
    assert rods == [(-1, 0), (0, 1)] and pivots.tolist() == [[0.0, 0.0]]
    model = load_model(_write(tmp_path, BOB.format(g=G, L=1.2, mbar=2.0, mbob=0.5,
                                                   phi=-30.0, t_end=1, dt=0.01), "bob"))
    assert topology(model, [b.name for b in model.bodies])[0] == []
