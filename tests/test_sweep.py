"""mbsim sweep: sweep files checked like mechanism files, members marched as mbsim run would,
records over the axes, failing members recorded (issue 15)."""
from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from _cli import fails, ok
from mbsim.model.loader import load_model
from mbsim.model.sweep import load_sweep
from mbsim.solver.hwp import HWPMarcher
from mbsim.solver.sweep import FAILED, FINISHED, SETTLED, _first_crossing, run_chunk

MODELS = Path(__file__).resolve().parents[1] / "models"

FLIP = """\
mbsim-sweep: 1
name: flip
model: double_pendulum.yaml
set: {simulation.t_end: 3 s}
grid:
  initial.shoulder.angle: {linspace: [-180 deg, 180 deg, 5]}
  initial.elbow.angle: {values: [0, 100 deg, 170 deg]}
record:
  flip: {kind: flip}
  energy: {kind: energy-error}
  viol: {kind: violation}
  top: {kind: max, of: joints.elbow.angle}
  pts: {kind: section-points, section: right-to-left}
  end: {kind: final}
  path: {kind: trajectory, every: 7}
stop-early: false
"""


@pytest.fixture()
def where(tmp_path):
    shutil.copy(MODELS / "double_pendulum.yaml", tmp_path / "double_pendulum.yaml")
    return tmp_path


def write(where, text, name="sweep.yaml"):
    path = where / name
    path.write_text(text)
    return path


def march(model):
    """Every step of a member's model marched alone (as mbsim run): times, tracked angles,
    rates, z."""
    m = HWPMarcher(model)
    first = m.initial_sample()
    t, th, w, z = [first.time], [first.tracked], [first.tracked_rate], [first.z]
    while True:
        chunk, _cr, st = m.advance(1000)
        t.append(chunk.time)
        th.append(chunk.tracked)
        w.append(chunk.tracked_rate)
        z.append(chunk.z)
        if st.done:
            return st, np.concatenate(t), np.concatenate(th), np.concatenate(w), np.concatenate(z)


def test_members_are_the_runs_of_their_own_files(where):
    """Every member's record equals what a single run of the member's own mechanism file
    gives, bit for bit: its final state, and its flip time located on the same samples."""
    sw = load_sweep(write(where, FLIP))
    assert sw.shape == (5, 3)
    res = run_chunk(sw, np.arange(sw.n_members))
    assert (res.status == FINISHED).all()
    for k in (0, 4, 7, 11, 13):
        text = sw.member_file_text(k)
        (where / f"m{k}.yaml").write_text(text)
        model = load_model(where / f"m{k}.yaml")
        st, t, th, w, z = march(model)
        assert st.state == "finished"
        assert np.array_equal(res.records["end/angle"][k], th[-1])
        assert np.array_equal(res.records["end/rate"][k], w[-1])
        assert res.records["end/time"][k] == t[-1] == 3.0
        assert res.records["top"][k] == th[:, 1].max()
        assert np.array_equal(res.records["path/angle"][k], th[::7])
        assert np.array_equal(res.records["path/time"][k], t[::7])
        # the flip: first sample out of [-pi, pi], located on the step's cubic Hermite
        out = np.nonzero((np.abs(th) > np.pi).any(axis=1))[0]
        if out.size == 0 or out[0] == 0:
            expect = np.nan if out.size == 0 else t[0]
        else:
            i = out[0]
            h = t[i] - t[i - 1]
            fr = [_first_crossing(np.array([th[i - 1, j]]), np.array([th[i, j]]),
                                  np.array([w[i - 1, j]]), np.array([w[i, j]]), h,
                                  np.pi if th[i, j] > np.pi else -np.pi, th[i, j] > np.pi)[0]
                  for j in range(2) if abs(th[i, j]) > np.pi]
            expect = t[i - 1] + min(fr) * h
        assert (np.isnan(expect) and np.isnan(res.records["flip"][k])) or \
            res.records["flip"][k] == expect
    # the grid's values as written: whole degrees
    assert np.array_equal(sw.axes[0].values, np.linspace(-180, 180, 5) * (np.pi / 180))
    flipped = ~np.isnan(res.records["flip"])
    assert flipped.any() and (~flipped).any()  # the checks above saw both kinds
    assert (res.records["energy"] < 1e-12).all() and (res.records["viol"] < 1e-12).all()


def test_flip_time_against_bisection_of_a_known_cubic():
    # y = s^3 crosses 0.125 at s = 0.5 (Hermite of y0=0, y1=1, d0=0, d1=3)
    s = _first_crossing(np.array([0.0]), np.array([1.0]), np.array([0.0]), np.array([3.0]),
                        1.0, 0.125, True)
    assert abs(s[0] - 0.5) < 1e-15


def test_a_settled_member_stops_early_and_says_so(where):
    text = FLIP.replace("stop-early: false\n", "").replace(
        "  energy: {kind: energy-error}\n  viol: {kind: violation}\n  top: {kind: max, of: "
        "joints.elbow.angle}\n  pts: {kind: section-points, section: right-to-left}\n  end: "
        "{kind: final}\n  path: {kind: trajectory, every: 7}\n", "")
    sw = load_sweep(write(where, text))
    assert sw.settles
    res = run_chunk(sw, np.arange(sw.n_members))
    flipped = ~np.isnan(res.records["flip"])
    assert flipped.any() and (~flipped).any()
    ran = ~flipped & (res.status == FINISHED)  # the others: bounded (never marched)
    assert (res.status[flipped] == SETTLED).all() and ran.any()
    assert (res.status[~flipped & ~ran] == 5).all()
    assert (res.t_stop[flipped] < 3.0).all() and (res.t_stop[ran] == 3.0).all()
    assert (res.t_stop[flipped] >= res.records["flip"][flipped]).all()


def test_failing_members_are_recorded_and_the_sweep_goes_on(where):
    """A dt too large for part of the grid (with few Newton iterations allowed): those
    members fail with mbsim run's message; the others finish; the file says which."""
    write(where, """\
mbsim-sweep: 1
name: fail
model: double_pendulum.yaml
set: {simulation.t_end: 2 s, simulation.max_iterations: 3}
grid:
  simulation.dt: {values: [0.01, 1.0]}
record: {e: {kind: energy-error}}
""")
    out = ok("sweep", where / "sweep.yaml", "--serial", "-o", where / "fail.h5")
    assert "1 finished, 1 failed" in out
    with h5py.File(where / "fail.h5") as f:
        assert list(f["status"][...]) == [FINISHED, FAILED]
        msg = f["message"][1].decode()
        assert "Newton–Raphson did not converge" in msg and "reduce simulation.dt" in msg
        assert f["message"][0] == b"" and f.attrs["status"] == "complete"
    info = ok("info", where / "fail.h5")
    assert "1 finished, 1 failed" in info and "Newton–Raphson did not converge" in info


def test_the_file_opens_in_xarray_with_labelled_axes(where):
    xr = pytest.importorskip("xarray")
    ok("sweep", write(where, FLIP), "--serial", "-o", where / "flip.h5")
    with xr.open_dataset(where / "flip.h5", engine="h5netcdf") as ds:
        assert ds["flip"].dims == ("initial.shoulder.angle", "initial.elbow.angle")
        assert ds["initial.elbow.angle"].attrs["units"] == "rad"
        assert np.allclose(ds["initial.elbow.angle"].values, np.radians([0, 100, 170]))
        assert int((ds["status"] == FINISHED).sum()) == 15
    with xr.open_dataset(where / "flip.h5", engine="h5netcdf", group="end") as ds:
        assert ds["angle"].dims[-1] == "joint"
    out = ok("map", where / "flip.h5", "flip", "--log", "--degrees", "-o", where / "m.png")
    assert (where / "m.png").stat().st_size > 1000 and "wrote" in out
    for bad in (["--x", "bodies.upper.mass"], ["--x", "initial.elbow.angle", "--y",
                                               "initial.elbow.angle"]):
        fails("map", where / "flip.h5", "flip", *bad, "-o", where / "n.png",
              words=["--"])
    assert "initial.shoulder.angle" in ok("info", where / "flip.h5")


def test_random_and_listed_members(where):
    write(where, """\
mbsim-sweep: 1
model: double_pendulum.yaml
set: {simulation.t_end: 0.5 s}
random:
  count: 6
  seed: 7
  ranges:
    bodies.lower.mass: {loguniform: [0.5 kg, 2 kg]}
    joints.elbow.length: {uniform: [1 m, 3 m]}
record: {e: {kind: energy-error}, m: {kind: mean, of: energy.total}}
""")
    a = load_sweep(where / "sweep.yaml")
    b = load_sweep(where / "sweep.yaml")
    assert np.array_equal(a.axes[0].values, b.axes[0].values)  # the seed: the same members
    assert ((a.axes[0].values >= 0.5) & (a.axes[0].values <= 2)).all()
    res = run_chunk(a, np.arange(6))
    assert (res.status == FINISHED).all() and (res.records["e"] < 1e-12).all()
    # members of other masses: a model each, as its own file would give
    m = load_model(where / "double_pendulum.yaml")
    assert a.member_model(3).bodies[1].mass == a.axes[0].values[3] != m.bodies[1].mass
    write(where, """\
mbsim-sweep: 1
model: double_pendulum.yaml
set: {simulation.t_end: 0.2 s}
members:
  - {initial.elbow.angle: 10 deg, initial.elbow.rate: 0}
  - {initial.elbow.angle: 20 deg, initial.elbow.rate: 1 rad/s}
record: {e: {kind: final}}
""", "list.yaml")
    ok("sweep", where / "list.yaml", "--serial", "-o", where / "list.h5")
    fails("map", where / "list.h5", "e/angle", words=["not one number per member"])
    ok("sweep", where / "sweep.yaml", "--serial", "-o", where / "r.h5")
    fails("map", where / "r.h5", "e", "--x", "nope", words=["not a key the sweep varies"])
    ok("map", where / "r.h5", "e", "-o", where / "r.png")
    with h5py.File(where / "list.h5") as f:
        assert list(f["initial.elbow.rate"][...]) == [0.0, 1.0]
        assert f["e/angle"].shape == (2, 2)


BAD = [
    # (the sweep file's text after the header, words of the message)
    ("grid: {initial.shoulder.angel: {values: [1]}}\nrecord: {e: {kind: violation}}",
     ["sweep.yaml:", "no key 'angel'", "did you mean 'angle'"]),
    ("grid: {bodies.upper.mass: {values: [2, -1 kg]}}\nrecord: {e: {kind: violation}}",
     ["sweep.yaml:", "grid.bodies.upper.mass.values[1]", "must be > 0"]),
    ("grid: {bodies.upper.mass: {values: []}}\nrecord: {e: {kind: violation}}",
     ["sweep.yaml:", "grid.bodies.upper.mass.values"]),
    ("grid: {initial.shoulder.angle: {linspace: [0, 1, 100000]}, initial.elbow.angle: "
     "{linspace: [0, 1, 10000]}}\nrecord: {e: {kind: violation}}",
     ["1,000,000,000 members", "--max-members"]),
    ("grid: {name: {values: [1]}}\nrecord: {e: {kind: violation}}",
     ["is not a number or quantity"]),
    ("grid: {bodies.upper.mass: {values: [1]}}\nrandom: {count: 2, ranges: {bodies.upper.mass: "
     "{uniform: [1, 2]}}}\nrecord: {e: {kind: violation}}", ["exactly one of grid"]),
    ("grid: {bodies.upper.mass: {logspace: [-1, 1, 3]}}\nrecord: {e: {kind: violation}}",
     ["logarithmic spacing"]),
    ("grid: {bodies.upper.mass: {values: [1 m]}}\nrecord: {e: {kind: violation}}",
     ["grid.bodies.upper.mass.values[0]", "kg"]),
    ("grid: {bodies.upper.mass: {values: [1]}}\nrecord: {f: {kind: flip, joints: [knee]}}",
     ["no joint 'knee'"]),
    ("grid: {bodies.upper.mass: {values: [1]}}\nrecord: {f: {kind: max, of: joints.elbow.speed}}",
     ["not a time series"]),
    ("grid: {bodies.upper.mass: {values: [1]}}\nrecord: {f: {kind: section-points, section: x}}",
     ["no section 'x'"]),
    ("grid: {bodies.upper.mass: {values: [1]}}\nrecord: {f: {kind: flip, range: [1, 0]}}",
     ["is empty"]),
    ("grid: {bodies.upper.mass: {values: [1], linspace: [1, 2, 3]}}\nrecord: {e: {kind: violation}}",
     ["grid.bodies.upper.mass"]),
    ("grid: {bodies.upper.mass: {values: [1]}}\nrecord: {e: {kind: violation, joints: [a]}}",
     ["unknown key 'joints'"]),
    ("grid: {bodies.upper.mass: {values: [.nan]}}\nrecord: {e: {kind: violation}}",
     ["not a finite number"]),
    ("grid: {initial.shoulder.angle: {linspace: [0, 1, 100000]}}\nrecord: {p: {kind: "
     "trajectory}}", ["GB", "every:"]),
    ("grid: {initial.shoulder.angle: {values: [1]}}\nrecord: {p: {kind: lyapunov, joint: "
     "knee}}", ["no joint 'knee'"]),
    ("grid: {initial.shoulder.angle: {values: [1]}}\norder: 4\nrecord: {p: {kind: "
     "lyapunov}}", ["order 2"]),
    ("grid: {initial.shoulder.angle: {values: [1]}, initial.shoulder.angle : {values: [2]}}\n"
     "record: {e: {kind: violation}}", ["sweep.yaml:"]),
]


@pytest.mark.parametrize("body,words", BAD)
def test_hostile_sweep_files_are_one_clear_error(where, body, words):
    path = write(where, "mbsim-sweep: 1\nmodel: double_pendulum.yaml\n" + body + "\n")
    fails("sweep", path, "--serial", "-o", where / "x.h5", words=words)
    assert not (where / "x.h5").exists()


def test_a_base_model_with_errors_shows_its_own_places(where):
    (where / "bad.yaml").write_text((where / "double_pendulum.yaml").read_text().replace(
        "mass: 2}", "mass: -2}"))
    path = write(where, "mbsim-sweep: 1\nmodel: bad.yaml\ngrid: {bodies.lower.mass: "
                        "{values: [1]}}\nrecord: {e: {kind: violation}}\n")
    r = fails("sweep", path, "--serial", words=["sweep.yaml:2:", "bad.yaml:"])
    assert "bodies.upper.mass" in r.output


def test_many_members_need_max_members(where):
    text = ("mbsim-sweep: 1\nmodel: double_pendulum.yaml\nrandom: {count: 1000000000, "
            "ranges: {bodies.upper.mass: {uniform: [1, 2]}}}\nrecord: {e: {kind: violation}}\n")
    fails("sweep", write(where, text), "--serial", words=["1,000,000,000 members",
                                                          "--max-members"])


def test_outputs_are_never_inputs_and_never_overwritten(where):
    path = write(where, FLIP)
    fails("sweep", path, "-o", path, "--force", words=["is an input"])
    fails("sweep", path, "-o", where / "double_pendulum.yaml", "--force", words=["is an input"])
    (where / "x.h5").write_text("keep me")
    fails("sweep", path, "-o", where / "x.h5", words=["exists", "--force"])
    assert (where / "x.h5").read_text() == "keep me"
    fails("map", where / "x.h5", "flip", words=["x.h5"])
    fails("sweep", "--resume", where / "x.h5", words=["x.h5"])


def test_empty_and_non_sweep_files(where):
    fails("sweep", write(where, "# nothing\n"), words=["file is empty", "mbsim-sweep: 1"])
    fails("sweep", where / "double_pendulum.yaml", words=["unknown key"])


def test_docs_list_every_key_of_the_sweep_schema():
    import json

    schema = json.loads((Path(__file__).resolve().parents[1] / "schemas" /
                         "sweep.schema.json").read_text())
    docs = (Path(__file__).resolve().parents[1] / "docs" / "sweep.md").read_text()
    for key in schema["properties"]:
        assert f"| `{key}` |" in docs, key
    rec = schema["properties"]["record"]["additionalProperties"]["properties"]
    for kind in rec["kind"]["enum"]:
        assert f"`{kind}`" in docs, kind
    for key in rec:
        assert f"`{key}`" in docs, key


def test_the_example_sweep_files_are_valid():
    out = ok("validate", *sorted((MODELS / "sweeps").glob("*.yaml")))
    assert "100,489 members" in out


PENDULUM = """\
mbsim: 1
name: one
gravity: [0, -9.807]
bodies: {bob: {mass: 1}}
joints: {pivot: {type: hinge, parent: ground, child: bob, length: 1}}
initial: {pivot: {angle: 180 deg, rate: 0}}
simulation: {t_end: 4, dt: 0.005, tolerance: 1.0e-12}
"""


def test_lyapunov_exponent_of_the_inverted_pendulum_is_its_closed_form(where):
    """At the upright rest of a pendulum the twin's separation follows the linearised flow
    δ'' = (g/l) δ exactly: the same renormalisation (every 64 steps) applied to its closed
    form Φ(τ) = [[cosh λτ, sinh λτ / λ], [λ sinh λτ, cosh λτ]], λ = √(g/l), gives the
    estimate the sweep must give (to the scheme's O(dt²)); a pendulum swinging 10° has an
    exponent near 0 (a regular motion: log-growth only)."""
    (where / "one.yaml").write_text(PENDULUM)
    sw = load_sweep(write(where, """\
mbsim-sweep: 1
model: one.yaml
grid: {initial.pivot.angle: {values: [180 deg, 10 deg]}}
record: {lyap: {kind: lyapunov, perturbation: 1.0e-9}}
"""))
    res = run_chunk(sw, np.arange(2))
    upright, swinging = res.records["lyap"]
    lam, tau, d0 = np.sqrt(9.807), 64 * 0.005, 1e-9
    phi = np.array([[np.cosh(lam * tau), np.sinh(lam * tau) / lam],
                    [lam * np.sinh(lam * tau), np.cosh(lam * tau)]])
    v, total, t = np.array([d0, 0.0]), 0.0, 0.0
    n_full, rest = divmod(round(4 / 0.005), 64)
    for k in range(n_full + (rest > 0)):
        h = tau if k < n_full else rest * 0.005
        p = phi if k < n_full else np.array(
            [[np.cosh(lam * h), np.sinh(lam * h) / lam], [lam * np.sinh(lam * h),
                                                          np.cosh(lam * h)]])
        v = p @ v
        d = np.linalg.norm(v)
        total += np.log(d / d0)
        v *= d0 / d
        t += h
    expect = total / t
    assert abs(upright - expect) < 2e-3 * expect, (upright, expect, lam)
    assert abs(swinging) < 0.1 * upright  # regular: no exponential growth


def test_rebuilt_graphs_are_builds():
    from mbsim.assembly.graph import build, rebuilt

    sw = load_sweep(MODELS / "sweeps" / "flip-map.yaml")
    assert sw.initial_only
    g0 = build(sw.member_model(0))
    for k in (1, 5000, 77777):
        m = sw.member_model(k)
        a, b = rebuilt(g0, m), build(m)
        for name in ("z0", "zscale", "rscale"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        for sa, sb in zip(a.elements, b.elements):
            assert all(np.array_equal(x, y) for x, y in zip(sa, sb))
        assert all(np.array_equal(x, y) for x, y in zip(a.tracked0(), b.tracked0()))


def test_a_member_exported_and_run_by_mbsim_run_is_the_sweeps_member(where):
    """The must-show's check end to end: `mbsim sweep --member` writes a member's file,
    `mbsim run` runs it, and its results file's last sample is the sweep's record of that
    member, bit for bit."""
    sweep = write(where, FLIP)
    ok("sweep", sweep, "--serial", "-o", where / "flip.h5")
    out = ok("sweep", sweep, "--member", "3,2", "-o", where / "m.yaml")
    assert "member 11" in out
    ok("run", where / "m.yaml", "-o", where / "m.h5", "-q")
    with h5py.File(where / "m.h5") as run, h5py.File(where / "flip.h5") as sw:
        for j, name in enumerate(("shoulder", "elbow")):
            assert run[f"joints/{name}/angle"][-1] == sw["end/angle"][3, 2, j]
            assert run[f"joints/{name}/rate"][-1] == sw["end/rate"][3, 2, j]
        assert run["joints/elbow/angle"][...].max() == sw["top"][3, 2]
    fails("sweep", sweep, "--member", "99", words=["15 members"])
    fails("sweep", sweep, "--member", "1,2,3", words=["2 axes"])


def test_members_whose_energy_cannot_flip_them_are_not_marched_and_lose_nothing(where):
    """A flip-only sweep that stops early skips the members whose energy is below the least
    that takes a watched joint to the range's end (status 5, with the numbers): their
    records are those of the same sweep marched in full."""
    text = ("mbsim-sweep: 1\nmodel: double_pendulum.yaml\nset: {simulation.t_end: 3 s}\n"
            "grid:\n  initial.shoulder.angle: {linspace: [-180 deg, 180 deg, 9]}\n"
            "  initial.elbow.angle: {linspace: [-180 deg, 180 deg, 9]}\n"
            "record: {flip: {kind: flip}}\n")
    pruned = run_chunk(load_sweep(write(where, text)), np.arange(81))
    full = run_chunk(load_sweep(write(where, text + "stop-early: false\n", "b.yaml")),
                     np.arange(81))
    assert (pruned.status == 5).sum() >= 5 and not (full.status == 5).any()
    assert np.array_equal(pruned.records["flip"], full.records["flip"], equal_nan=True)
    assert np.isnan(full.records["flip"][pruned.status == 5]).all()
    k = int(np.argmax(pruned.status == 5))
    assert "below the least" in pruned.message[k] and pruned.t_stop[k] == 0.0
    assert pruned.steps < 0.8 * full.steps


def test_section_points_count_as_a_run_stores_them(where):
    """A time section's count includes its point at t_start, as `mbsim run`'s file does
    (mbsim.solver.base.initial_points), besides the points inside the steps."""
    shutil.copy(MODELS / "driven_pendulum.yaml", where / "driven_pendulum.yaml")
    sw = load_sweep(write(where, "mbsim-sweep: 1\nmodel: driven_pendulum.yaml\n"
                          "set: {simulation.t_end: 10 s}\n"
                          "grid: {initial.pivot.angle: {values: [0, 10 deg]}}\n"
                          "record: {n: {kind: section-points, section: strobe}}\n"))
    res = run_chunk(sw, np.arange(2))
    for k in range(2):
        (where / "m.yaml").write_text(sw.member_file_text(k))
        ok("run", where / "m.yaml", "-o", where / "m.h5", "-q", "--force")
        with h5py.File(where / "m.h5") as f:
            assert res.records["n"][k] == f["sections/strobe/time"].shape[0] >= 4
