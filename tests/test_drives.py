"""Drives (format 2): a hinge's angle, a slider's displacement or a free body's point
prescribed in time (mbsim/elements/drive.py for HWP; the reference's rows in
mbsim/kernels/dae_rigid.py, docs/derivation.md §14a).

The rows' derivatives (the DAE's G and γ, the element's Jacobian, uncompiled and compiled)
against central differences for every kind; the driven slider-crank (kinematics to
round-off at any Δt, the motor's torque against the reference at second order, the energy
budget); Kapitza's pendulum, stable and falling, against the theory and the reference; and
hostile drive entries, each refused with FILE:LINE:COL and a remedy."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from _cli import fails, ok
from _models import central_differences, run_marcher
from mbsim.assembly.graph import Layout, build
from mbsim.elements import drive
from mbsim.elements.registry import TYPES, index
from mbsim.errors import MbsimError
from mbsim.kernels.dae_rigid import rigid_dae
from mbsim.model.loader import load_model
from mbsim.solver.driver import make_marcher

MODELS = os.path.join(os.path.dirname(__file__), os.pardir, "models")
CRANK = os.path.join(MODELS, "slider_crank_driven.yaml")
KAPITZA = os.path.join(MODELS, "kapitza.yaml")
KAPITZA_SLOW = os.path.join(MODELS, "kapitza_slow.yaml")

# Every kind of drive row, parents on ground and on bodies: a hinge to ground and one
# between two bars (angles), a slider on ground, a slider on a bar and a pin-slot on a bar
# (displacements), a free rigid body at a point off its centre and a point-mass carrier
# with a bar pinned to it (paths); time functions with second derivatives.
EVERY = """\
mbsim: 2
name: every-drive
gravity: [0, -9.807]
bodies:
  upper: {type: bar, mass: 1.0, length: 0.8}
  lower: {type: bar, mass: 0.7, length: 0.6}
  block: {type: rigid, mass: 2.0, inertia: 0.01}
  bead:  {type: rigid, mass: 0.3, inertia: 0.001}
  ring:  {type: bar, mass: 0.2, length: 0.2}
  plate: {type: rigid, mass: 1.5, inertia: 0.05, points: {corner: [0.1, -0.2]}}
  carrier: {type: point-mass, mass: 1.0}
  arm:   {type: bar, mass: 0.4, length: 0.5}
joints:
  shoulder: {type: hinge, parent: ground, at: [0, 0], child: upper, child_point: a}
  elbow:    {type: hinge, parent: upper, parent_point: b, child: lower, child_point: a}
  rail:     {type: slider, parent: ground, at: [1, -0.5], axis: [0.6, 0.8], child: block,
             child_point: [0.05, 0]}
  runner:   {type: slider, parent: lower, parent_point: [0, 0.05], axis: [1, 0], child: bead,
             child_point: [0, 0]}
  slot:     {type: pin-slot, parent: upper, parent_point: [0.1, 0], axis: [1, 0], child: ring,
             child_point: a}
  pin:      {type: hinge, parent: carrier, child: arm, child_point: a}
drives:
  turn:   {joint: shoulder, angle: {sine: {amplitude: 0.4, angular_frequency: 3, phase: 0.2,
                                           offset: -1.2}}}
  bend:   {joint: elbow, angle: {polynomial: {coefficients: [0.3, 0.5, -0.8, 0.2],
                                              start: 0.1}}}
  push:   {joint: rail, displacement: {sine: {amplitude: 0.1, angular_frequency: 5}}}
  slide:  {joint: runner, displacement: {polynomial: {coefficients: [0.1, 0.2, 0.3]}}}
  thread: {joint: slot, displacement: [0.05, {sine: {amplitude: 0.02, angular_frequency: 7}}]}
  carry:  {body: plate, point: corner, x: {sine: {amplitude: 0.3, angular_frequency: 2}},
           y: {polynomial: {coefficients: [1, -0.5, 0.7]}}}
  shake:  {body: carrier, x: 0.2, y: {sine: {amplitude: 0.05, angular_frequency: 40,
                                             phase: 1}}}
initial:
  slot: {angle: 0.7}
  pin:  {angle: 1.9, rate: 0.3}
  plate: {angle: 0.4, rate: -0.6}
simulation: {t_end: 0.5, dt: 0.001, tolerance: 1.0e-12}
"""


@pytest.fixture(scope="module")
def every():
    return load_model("every_drive.yaml", text=EVERY)


def _run(model, method="hwp", **options):
    chunk, _crossings, status = run_marcher(make_marcher(model, method, **options), 10 ** 7)
    assert status.state == "finished", status
    return chunk


def _balance(model, chunk) -> float:
    """max |total − input − E(0)| / |E(0)| over the chunk's samples (the driver's measure,
    mbsim.solver.driver: the energy from the bodies' z, the input the drives' work)."""
    total = build(model).energy(chunk.position, chunk.velocity, chunk.z)[2]
    budget = total - chunk.input + chunk.dissipated
    return float(np.abs(budget - budget[0]).max() / abs(budget[0]))


# -- the reference's rows: G, ∂c/∂t and γ are the derivatives of c ---------------------------
def test_drive_rows_are_the_derivatives_of_c(every):
    """Every drive row of the DAE (§14a) at random states and times, against central
    differences: G = ∂c/∂q, ∂c/∂t, and γ = −d/dτ (G q̇ + c_t) along (q + τ q̇, t + τ) (so
    G q̈ = γ is c̈ = 0): relative 1e-8 of each block's largest entry. The drive rows are the
    last n_d rows (after the joints', which test_reference_dae checks)."""
    dae = rigid_dae(every)
    d = dae.drives
    assert d.kind == ("angle", "angle", "displacement", "displacement", "displacement",
                      "path", "path")
    rows = [r for k in range(len(d)) for r in d.rows(k)]
    assert rows == list(range(dae.n_rows - 9, dae.n_rows))
    # parents on ground (the phantom body n_b) and on bodies, a point mass on a path
    nb = dae.n_bodies
    assert list(d.parent[:5] == nb) == [True, False, True, False, False]
    assert not hasattr(every.bodies[int(d.child[6])], "inertia")
    rng = np.random.default_rng(7)
    nq, h = dae.nq, 1e-6
    for _ in range(4):
        y = np.concatenate([rng.uniform(-2, 2, nq), rng.uniform(-3, 3, nq), np.zeros(len(d))])
        t = rng.uniform(0, 2)
        res, G, gamma, ct = dae._constraints(y, t)
        fd = np.empty_like(G)
        for k in range(nq):
            e = np.zeros_like(y)
            e[k] = h
            fd[:, k] = (dae.constraints(y + e, t)[0] - dae.constraints(y - e, t)[0]) / (2 * h)
        np.testing.assert_allclose(G[rows], fd[rows], rtol=0, atol=1e-8 * np.abs(G).max())
        dt = (dae.constraints(y, t + h)[0] - dae.constraints(y, t - h)[0]) / (2 * h)
        np.testing.assert_allclose(ct[rows], dt[rows], rtol=0, atol=1e-8 * np.abs(ct).max())
        move = np.concatenate([y[nq:2 * nq], np.zeros(nq + len(d))])

        def rate(s):
            _r, Gs, _g, cts = dae._constraints(y + s * move, t + s)
            return Gs @ y[nq:2 * nq] + cts

        np.testing.assert_allclose(gamma[rows], -(rate(h) - rate(-h))[rows] / (2 * h),
                                   rtol=0, atol=1e-8 * np.abs(gamma[rows]).max())
        # a point mass's φ has no column, as for its joints (§15)
        assert np.all(G[:, 3 * int(d.child[6]) + 2] == 0.0)


# -- HWP's element: its Jacobian is the derivative of its residual ---------------------------
def _terms(g, z, zn, t, dt, types):
    R = np.zeros(g.nz)
    J = np.zeros((g.nz, g.nz))
    for tp, s in zip(TYPES, g.elements):
        if tp.name in types:
            for e in range(len(s[0])):
                tp.residual(e, s, z, zn, t, dt, R)
                if tp.jacobian is not None:
                    tp.jacobian(e, s, z, zn, t, dt, J)
    return R, J


def _state(g, seed):
    rng = np.random.default_rng(seed)
    zn = g.z0 + 0.1 * rng.standard_normal(g.nz)
    z = zn + 0.05 * rng.standard_normal(g.nz)
    return z, zn


def test_the_drive_jacobian_is_the_derivative_of_its_residual(every):
    """drive.residual / drive.jacobian (uncompiled) for every kind (angles on ground and on
    a bar, displacements of sliders on ground and on a bar and of a pin-slot, a rigid body's
    and a point mass's path) at random z, zₙ and t: central differences of the residual
    (its terms are at most quadratic in z: exact to round-off, relative 1e-7), and nothing
    outside drive.pattern."""
    g = build(every)
    s = g.elements[index("drive")]
    assert len(s[0]) == 7
    declared = np.zeros((g.nz, g.nz), dtype=bool)
    for r, c in drive.pattern(s):
        declared[r, c] = True
    for seed, t in ((0, 0.0), (1, 0.37), (2, 1.9)):
        z, zn = _state(g, seed)
        dt = 0.01
        _R, J = _terms(g, z, zn, t, dt, ("drive",))
        fd = central_differences(lambda x: _terms(g, x, zn, t, dt, ("drive",))[0], z)
        assert np.abs(J - fd).max() <= 1e-7 * np.abs(J).max()
        assert not np.any((J != 0) & ~declared), [
            (g.rows[r], g.unknowns[c]) for r, c in zip(*np.nonzero((J != 0) & ~declared))]
    # each drive writes its own rows: f and g of each of its rows are nonzero somewhere
    for name in every.drives:
        lam, mu = g.layout.constraint_slots(name.name)
        assert np.all(np.abs(J[list(lam) + list(mu)]).max(axis=1) > 0)


def test_the_compiled_terms_equal_the_uncompiled_with_drives(every):
    """The generated kernels (every type inlined, the drives' time functions at t) equal
    the uncompiled terms bit for bit at t ≠ 0."""
    from mbsim.kernels import hwp as K

    g = build(every)
    z, zn = _state(g, 11)
    names = {tp.name for tp in TYPES}
    R0, J0 = _terms(g, z, zn, 0.83, 0.004, names)
    R = np.empty(g.nz)
    K.residual(z, zn, 0.83, 0.004, g.elements, R)
    np.testing.assert_array_equal(R, R0)
    J = np.empty((g.nz, g.nz))
    K.jacobian(z, zn, 0.83, 0.004, g.elements, J)
    np.testing.assert_array_equal(J, J0)


def test_every_drive_agrees_with_the_reference(every):
    """HWP and the DAE on the every-drive scene over 0.5 s (dt 1e-3): the driven bodies
    follow their drives in both (positions to 1e-12 m; measured 8e-15 m), the free ones
    (the pin-slot's ring, the plate's rotation, the carrier's arm) agree to 1e-4 m (2.5e-5
    m); the drives' work to 1e-4 of its scale (1.9e-5: the same signs, torque and force on
    the child, power = λ·rate); both budgets total − input = E(0): HWP's to 1e-13 (2.8e-15),
    the reference's to 1e-11 (4.1e-13) relative."""
    hwp = _run(every)
    ref = _run(every, "reference")
    held = [every.body_index(b) for b in ("upper", "lower", "block", "bead", "carrier")]
    np.testing.assert_allclose(hwp.position[:, held], ref.position[:, held], atol=1e-12)
    assert np.abs(hwp.position - ref.position).max() < 1e-4
    w_h, w_r = hwp.work[:, :, 0], ref.work[:, :, 0]
    assert np.abs(w_h - w_r).max() < 1e-4 * np.abs(w_r).max()
    np.testing.assert_allclose(hwp.input, w_h.sum(axis=1), rtol=1e-12, atol=1e-15)
    assert _balance(every, hwp) < 1e-13 and _balance(every, ref) < 1e-11


# -- the driven slider-crank ------------------------------------------------------------------
@pytest.fixture(scope="module")
def crank():
    return load_model(CRANK)


def _piston_closed_form(t, r=0.1, ell=0.3, theta0=math.pi / 3, omega=20.0):
    th = theta0 + omega * t
    return r * np.cos(th) + np.sqrt(ell ** 2 - (r * np.sin(th)) ** 2)


@pytest.mark.parametrize("dt", [1e-2, 1e-4])
def test_the_driven_piston_follows_the_closed_form_at_any_dt(crank, dt):
    """Crank at θ = 60° + 20 rad/s · t (a motor in speed mode): with no degree of freedom
    left, the piston is kinematics, x = r cos θ + (l² − r² sin² θ)^½, and HWP's drive holds
    θ exactly at every step's end, so the piston follows to round-off at Δt = 1e-2 as at
    1e-4 (≤ 1e-9 m asked; measured 7e-16 m); energy balance ≤ 1e-12 relative (measured
    ~1e-14)."""
    m = crank.with_simulation(dt=dt)
    c = _run(m)
    x = _piston_closed_form(c.time)
    assert np.abs(c.position[:, m.body_index("piston"), 0] - x).max() <= 1e-9
    assert np.abs(c.position[:, m.body_index("piston"), 1]).max() <= 1e-12
    assert _balance(m, c) <= 1e-12 and np.abs(c.input).max() > 1.0


def test_the_motor_torque_converges_to_the_reference_at_second_order(crank):
    """drives/motor/torque (the multiplier λ of the drive's row: the torque on the crank)
    against the reference's (the DAE's λ of its row φ_crank − θ(t), §14a) over 2 s.
    HWP's λ belongs to its step: the results store it at the step's end t_{n+1}, but it
    approximates the continuous multiplier at the step's *midpoint* t_{n+1} − Δt/2 (§2), so
    it is compared with the reference's λ there (the reference sampled every 5e-4 s holds
    every midpoint). Max differences 1.01e-2, 2.53e-3, 6.33e-4 N m (of a torque up to
    7.8 N m) at Δt = 4e-3, 2e-3, 1e-3: order 2.00 (at the stored end times the difference
    is first order, 0.73, 0.37, 0.18 N m: the half-step shift of a torque that moves).
    The reference's own energy budget to 1e-11."""
    layout = Layout(crank)
    slot = layout.constraint_slots("motor")[0][0]
    ref = _run(crank.with_simulation(dt=5e-4), "reference")
    assert np.all(np.isfinite(ref.z[:, slot]))
    errors = []
    for dt in (4e-3, 2e-3, 1e-3):
        c = _run(crank.with_simulation(dt=dt))
        tau = c.z[1:, slot]
        k = np.rint((c.time[1:] - dt / 2 - ref.time[0]) / 5e-4).astype(int)
        np.testing.assert_allclose(ref.time[k], c.time[1:] - dt / 2, atol=1e-12)
        errors.append(np.abs(tau - ref.z[k, slot]).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 2) < 0.1), (errors, orders)
    assert errors[-1] < 1e-3
    assert _balance(crank, ref) < 1e-11


def test_the_reference_results_have_the_drive_datasets_of_hwp(crank, tmp_path):
    """`mbsim run --method reference` writes drives/motor/{torque, work, power} and
    energy/input as HWP does (the same datasets but the checkpoint), work and input equal,
    and the two agree: work to 1e-5 J at Δt = 1e-3 (the step's exact work against the
    solver's integral), the torque to 1e-2 of its scale at the midpoints."""
    import h5py

    files = {}
    for method in ("hwp", "reference"):
        out = tmp_path / f"{method}.h5"
        ok("run", CRANK, "-o", out, "-q", "--method", method, "--t-end", "0.5")
        files[method] = h5py.File(out, "r")
    h, r = files["hwp"], files["reference"]

    def names(group, prefix=""):
        out = set()
        for key, item in group.items():
            out |= (names(item, f"{prefix}{key}/") if isinstance(item, h5py.Group)
                    else {prefix + key})
        return out

    assert {p for p in names(h) if not p.startswith("checkpoint")} == names(r)
    for key in ("torque", "work", "power"):
        assert f"drives/motor/{key}" in r
    np.testing.assert_allclose(r["energy/input"][:], r["drives/motor/work"][:], rtol=0,
                               atol=1e-15)
    assert np.abs(h["drives/motor/work"][:] - r["drives/motor/work"][:]).max() < 1e-5
    tau = r["drives/motor/torque"][:]
    mid = 0.5 * (tau[1:] + tau[:-1])  # the reference's λ at HWP's midpoints, to O(Δt²)
    assert np.abs(h["drives/motor/torque"][1:] - mid).max() < 1e-2 * np.abs(tau).max()
    for f in files.values():
        f.close()


def test_mbsim_study_of_the_driven_slider_crank(tmp_path):
    """`mbsim study` runs on a driven model against the reference (the DAE at rtol 1e-13).
    Its positions are kinematics: every dt's error is at round-off (measured RMS 4.3e-15 to
    4.7e-15 m at dt 4e-3 … 1e-3 over 0.5 s), so the observed order is that of round-off
    (≈ 0), not the scheme's; the motor's torque is where the order shows (above)."""
    csv = tmp_path / "study.csv"
    out = ok("study", CRANK, "--t-end", "0.5", "--dt", "4e-3,2e-3,1e-3", "-o", csv)
    assert "index-1 DAE" in out and "observed order" in out
    rows = csv.read_text().splitlines()
    head = rows[0].split(",")
    rms = [float(r.split(",")[head.index("rms_error_m")]) for r in rows[1:]
           if r.startswith("hwp")]
    assert len(rms) == 3 and max(rms) < 1e-12, rms


# -- Kapitza's pendulum -------------------------------------------------------------------------
def _bar_angle(model, chunk):
    """The bar's angle φ (rad; π/2 upright): the pin's second tracked slot (a pin with a
    point-mass parent tracks [s = 0, φ_child])."""
    slot = Layout(model).tracked("pivot")[1]
    return chunk.tracked[:, slot]


def test_kapitza_pendulum_stays_up_for_a_minute():
    """models/kapitza.yaml (a²ω² = 81 m²/s² > 2gL = 19.6 m²/s², L = 2l/3, §14a): from 0.1 rad
    off upright it stays within 0.2 rad of upright for 60 s (measured: within 0.1 rad, the
    start), and the energy balance total − input = E(0) (input the shaker's work) holds to
    1e-12 relative (measured 8.4e-13 over 300,000 steps, the shaker's work up to 59 J)."""
    m = load_model(KAPITZA)
    assert m.simulation.t_end == 60.0
    c = _run(m.with_output(every=50))
    phi = _bar_angle(m, c)
    assert c.time[-1] == 60.0
    assert np.abs(phi - math.pi / 2).max() < 0.2
    assert _balance(m, c) <= 1e-12 and np.abs(c.input).max() > 1.0


def test_kapitza_pendulum_shaken_too_slowly_falls():
    """models/kapitza_slow.yaml (a²ω² = 9 < 2gL = 19.6 m²/s²): the top is a maximum of the
    effective potential; the bar leaves 0.5 rad off upright within 2 s (measured at
    t = 1.006 s) and swings through hanging (π/2 away); energy balance ≤ 1e-12 (3.2e-14)."""
    m = load_model(KAPITZA_SLOW)
    c = _run(m.with_output(every=10))
    off = np.abs(_bar_angle(m, c) - math.pi / 2)
    first = c.time[np.argmax(off > 0.5)]
    assert off.max() > math.pi / 2 and 0.0 < first < 2.0
    assert _balance(m, c) <= 1e-12


@pytest.mark.parametrize("path, tol", [(KAPITZA, 1e-4), (KAPITZA_SLOW, 1e-3)],
                         ids=["stable", "falling"])
def test_kapitza_pendulum_matches_the_reference(path, tol):
    """The first 5 s, HWP at Δt = 2e-4 against the reference (the DAE, DOP853 at rtol 1e-10;
    its own error, against rtol 1e-12: 1.2e-11 m stable, 1.3e-9 m falling) sampled every
    2 ms: the bar's centre agrees to 3.56e-5 m (stable) and 2.76e-4 m (falling: the swing
    after the fall amplifies differences), second order (1.42e-4, 3.56e-5, 8.9e-6 m and
    1.10e-3, 2.76e-4, 6.9e-5 m at Δt = 4e-4, 2e-4, 1e-4); the bar's angle 4.7e-5 and
    4.2e-4 rad; the carrier (the drive's) to round-off; the shaker's work to 1e-3 of its
    scale (1.5e-6, 2.3e-4); the reference's own budget to its accuracy (1.1e-9, 7.8e-11)."""
    m = load_model(path).with_simulation(t_end=5.0)
    ref = _run(m.with_output(every=10), "reference", rtol=1e-10)
    c = _run(m.with_output(every=10))
    k = np.rint(c.time / 2e-3).astype(int)
    np.testing.assert_allclose(ref.time[k], c.time, atol=1e-12)
    bar = m.body_index("bar")
    assert np.abs(c.position[:, bar] - ref.position[k, bar]).max() < tol
    assert np.abs(_bar_angle(m, c) - _bar_angle(m, ref)[k]).max() < 2 * tol
    np.testing.assert_allclose(c.position[:, m.body_index("carrier")],
                               ref.position[k, m.body_index("carrier")], atol=1e-9)
    w, wr = c.work[:, 0, 0], ref.work[k, 0, 0]
    assert np.abs(w - wr).max() < 1e-3 * np.abs(wr).max()
    assert _balance(m, ref) < 1e-8 and _balance(m, c) <= 1e-12


# -- hostile drive entries ------------------------------------------------------------------
def _edit(path, old, new):
    with open(path, encoding="utf-8") as f:
        text = f.read()
    assert old in text, old
    return text.replace(old, new)


MOTOR = "motor: {joint: crank_pin, rate: 20 rad/s}"
HOSTILE = [
    ("missing-joint", CRANK, MOTOR, "motor: {joint: crank_pn, rate: 20}",
     "drives.motor.joint", ("does not exist", "did you mean 'crank_pin'")),
    ("two-drives", CRANK, MOTOR, MOTOR + "\n  second: {joint: crank_pin, angle: 1.0}",
     "drives.second.joint", ("already driven by drive 'motor'", "over-constrain",
                             "remove one of them")),
    ("angle-contradicts", CRANK, MOTOR,
     "motor: {joint: crank_pin, angle: {polynomial: {coefficients: [1.0, 20]}}}",
     "initial.crank_pin.angle", ("contradicts drive 'motor'", "gives 1 rad",
                                 "remove 'initial.crank_pin.angle'")),
    ("rate-contradicts", CRANK, "crank_pin: {angle: 60 deg}",
     "crank_pin: {angle: 60 deg, rate: 10}",
     "initial.crank_pin.rate", ("contradicts drive 'motor'", "gives 20 rad/s",
                                "remove 'initial.crank_pin.rate'")),
    ("solve-driven", CRANK, "crank_pin: {angle: 60 deg}",
     "crank_pin: {angle: 60 deg, solve: true}",
     "initial.crank_pin.solve", ("driven by drive 'motor'", "remove 'solve: true'")),
    ("path-of-a-held-body", CRANK, MOTOR, "motor: {body: crank, x: 0, y: 0}",
     "drives.motor.body", ("held by joint 'crank_pin'", "drive joint 'crank_pin' instead")),
    ("loop-closing-joint", CRANK, MOTOR, "motor: {joint: wrist_pin, rate: 20}",
     "drives.motor.joint", ("closes a loop", "drive another joint of the loop")),
    ("displacement-of-a-hinge", CRANK, MOTOR, "motor: {joint: crank_pin, displacement: 1}",
     "drives.motor.displacement", ("a hinge has angle", "give angle or rate")),
    ("angle-of-a-slider", CRANK, MOTOR, "motor: {joint: guide, rate: 20}",
     "drives.motor.rate", ("a slider has displacement", "displacement_rate")),
    ("no-motion", CRANK, MOTOR, "motor: {joint: crank_pin}",
     "drives.motor", ("gives no motion", "give exactly one of")),
    ("point-mass-carrier-turned", KAPITZA, "initial:\n",
     "  spin: {joint: pivot, angle: 1.6707963267948966}\ninitial:\n",
     "drives.spin.angle", ("parent 'carrier' is a point mass", "no orientation",
                           "make 'carrier' a rigid body")),
    ("point-of-a-point-mass", KAPITZA, "    x: 0\n", "    point: [0.1, 0]\n    x: 0\n",
     "drives.shaker.point", ("is a point mass: its point is its centre",
                             "remove 'point'")),
    ("pin-slot-angle", None, "thread: {joint: slot, displacement:",
     "thread: {joint: slot, angle:", "drives.thread.angle",
     ("a pin-slot's angle is free", "give 'displacement' or 'displacement_rate'")),
]


@pytest.mark.parametrize("case", HOSTILE, ids=[c[0] for c in HOSTILE])
def test_a_hostile_drive_is_refused_with_its_place_and_a_remedy(case, tmp_path):
    name, base, old, new, where, words = case
    text = EVERY.replace(old, new) if base is None else _edit(base, old, new)
    assert text != (EVERY if base is None else open(base, encoding="utf-8").read())
    path = tmp_path / f"{name}.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(MbsimError) as info:
        load_model(str(path))
    rows = info.value.problems
    assert len(rows) == 1, [p.format() for p in rows]
    p = rows[0]
    assert p.path == where, p.format()
    assert p.file == str(path) and p.line is not None and p.column is not None
    assert p.hint, p.format()
    for w in words:
        assert w in p.format(), p.format()
    result = fails("validate", path, words=(f"{path}:{p.line}:{p.column}", where) + words)
    assert "Traceback" not in result.output


POINT_MASS_PIN = """\
mbsim: 2
name: bob-on-a-bar
gravity: [0, -9.807]
bodies:
  bar: {type: bar, mass: 1.0, length: 1.0}
  bob: {type: point-mass, mass: 0.5}
joints:
  pivot: {type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}
  tip:   {type: hinge, parent: bar, parent_point: b, child: bob, child_point: [0, 0]}
drives:
  motor: {joint: tip, angle: 0.3}
initial:
  pivot: {angle: -60 deg}
"""


def test_a_drive_on_a_point_mass_pin_is_refused(tmp_path):
    """A hinge whose child is a point mass (a pin) has no angle to drive: FILE:LINE:COL,
    the reason and a remedy, by the loader and `mbsim validate`."""
    path = tmp_path / "pin.yaml"
    path.write_text(POINT_MASS_PIN, encoding="utf-8")
    with pytest.raises(MbsimError) as info:
        load_model(str(path))
    (p,) = info.value.problems
    assert p.path == "drives.motor.angle" and (p.line, p.column) == (11, 23), p.format()
    assert "point mass 'bob'" in p.message and "no angle" in p.message
    assert "drive a hinge between rigid bodies or bars" in p.hint
    fails("validate", path, words=(f"{path}:11:23", "no angle"))


def test_drives_in_a_format_1_file_are_refused(tmp_path):
    text = open(os.path.join(MODELS, "single_pendulum.yaml"), encoding="utf-8").read()
    path = tmp_path / "f1.yaml"
    path.write_text(text + "drives:\n  m: {joint: pivot, rate: 1}\n", encoding="utf-8")
    with pytest.raises(MbsimError) as info:
        load_model(str(path))
    (p,) = info.value.problems
    assert p.path == "drives" and p.line is not None and "need format 2" in p.message
    assert "mbsim: 2" in p.hint
    fails("validate", path, words=(f"{path}:{p.line}:{p.column}", "need format 2"))
