"""Post-processing of format-2 results: body angles, joint coordinates and reaction forces
in `plot`, `phase` and `poincare --when`, and `animate` drawing bars, points and hinges at
a size that follows the scene (a 50-bar chain stays readable).

Everything plotted is compared with the file's own datasets (read with h5py), and the
after-the-fact section with crossings located here independently (scipy's cubic Hermite
and a bracketing root finder on the stored angle and rate)."""
from __future__ import annotations

import csv
import os

import h5py
import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq

from _cli import fails, ok

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.path.join(ROOT, "models")


def run(model, out, *extra):
    ok("run", model, "-o", out, "--force", "-q", *extra)
    return str(out)


def chain_file(path, links=50, length=0.2):
    """A chain of ``links`` equal bars hinged end to end, hanging from (0, 0), released
    horizontal (every hinge straight)."""
    lines = ["mbsim: 2", "name: chain", "gravity: [0, -9.807]", "bodies:"]
    lines += [f"  l{i}: {{type: bar, mass: 0.1, length: {length}}}" for i in range(links)]
    lines += ["joints:",
              "  j0: {type: hinge, parent: ground, at: [0, 0], child: l0, child_point: a}"]
    lines += [f"  j{i}: {{type: hinge, parent: l{i - 1}, parent_point: b, child: l{i}, "
              "child_point: a}" for i in range(1, links)]
    lines += ["initial:", "  j0: {angle: 0 deg, rate: 0}",
              "simulation: {t_end: 0.05, dt: 0.001, tolerance: 1.0e-10}"]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bodies")
    return {
        "fb": run(os.path.join(MODELS, "four_bar.yaml"), d / "fb.h5", "--t-end", 1.5),
        "dbp": run(os.path.join(MODELS, "double_bar_pendulum.yaml"), d / "dbp.h5",
                   "--t-end", 0.5),
        "dp": run(os.path.join(MODELS, "double_pendulum.yaml"), d / "dp.h5", "--t-end", 0.5),
        "chain": run(chain_file(d / "chain.yaml"), d / "chain.h5"),
        "dir": d,
    }


@pytest.fixture
def figure(monkeypatch):
    """The figure a command saves (captured instead of only written)."""
    from mbsim.post import figures

    got = []
    save = figures.save

    def keep(fig, path):
        got.append([(ax, [line.get_ydata() for line in ax.lines]) for ax in fig.axes])
        save(fig, path)
    monkeypatch.setattr(figures, "save", keep)
    return got


def dataset(path, name):
    with h5py.File(path, "r") as f:
        return f[name][()]


# -- plot ------------------------------------------------------------------------------------
def test_plot_draws_reaction_components_magnitude_and_body_angles(files, figure):
    fb, d = files["fb"], files["dir"]
    out = ok("plot", fb, "joints.A.reaction", "joints.C.reaction.x", "joints.C.reaction.y",
             "joints.C.reaction.magnitude", "bodies.coupler.angle", "joints.B.rate",
             "-o", d / "plot.png")
    (panels,) = figure
    reaction_a = dataset(fb, "joints/A/reaction")
    reaction_c = dataset(fb, "joints/C/reaction")
    want = [[reaction_a[:, 0], reaction_a[:, 1]], [reaction_c[:, 0]], [reaction_c[:, 1]],
            [np.hypot(reaction_c[:, 0], reaction_c[:, 1])],
            [dataset(fb, "bodies/coupler/angle")], [dataset(fb, "joints/B/rate")]]
    assert len(panels) == len(want)
    for (ax, lines), expected in zip(panels, want):
        assert len(lines) == len(expected)
        for line, e in zip(lines, expected):
            np.testing.assert_array_equal(line, e)
    assert panels[3][0].get_ylabel() == "reaction magnitude (N)"
    assert panels[3][0].get_title(loc="left").startswith("magnitude of the force of C on its child")
    assert panels[1][0].get_title(loc="left").startswith("x component of the force of C")
    mag = np.hypot(reaction_c[:, 0], reaction_c[:, 1])
    # no step ends at the first sample: its multipliers, so the reactions, are NaN (as
    # format 1's λ, μ), not a zero force that the range and the curve would show
    assert np.isnan(reaction_c[0]).all() and np.isfinite(reaction_c[1:]).all()
    lo, hi = mag[1:].min(), mag[1:].max()
    assert f"joints.C.reaction.magnitude: {lo:.6g} … {hi:.6g} N" in out
    assert lo > 1.0  # a loop's closing hinge carries a force


def test_plot_lists_components(files):
    out = ok("plot", files["fb"], "?")
    assert "joints.C.reaction\n" in out and "bodies.crank.angular_rate\n" in out
    assert ".magnitude" in out


@pytest.mark.parametrize("quantity, words", [
    ("joints.Z.reaction", ["no joint 'Z'", "joints in the file: A, B, D, C"]),
    ("bodies.crank.reaction", ["body 'crank' stores no 'reaction'",
                               "bodies.crank.angle, bodies.crank.angular_rate",
                               "bodies.crank.position (also .x, .y, .magnitude)"]),
    ("joints.A.reaction.z", ["joint 'A' stores no 'reaction.z'",
                             "joints.A.reaction (also .x, .y, .magnitude)"]),
    ("joints.A.angle.magnitude", ["'joints.A.angle' holds one number per sample",
                                  "plot it as joints.A.angle"]),
    ("forces.s.length", ["no stored quantity 'forces.s.length'", "joints.JOINT.KEY"]),
])
def test_plot_names_what_exists(files, quantity, words):
    fails("plot", files["fb"], quantity, "-o", files["dir"] / "x.png", words=words)


# -- phase -----------------------------------------------------------------------------------
def test_phase_of_a_body_is_its_stored_angle_and_rate(files):
    from mbsim.post.sections import wrap_angle

    fb, d = files["fb"], files["dir"]
    out = ok("phase", fb, "--body", "rocker", "--csv", d / "rocker.csv", "-o", d / "r.png")
    with open(d / "rocker.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time (s)", "rocker angle (rad)", "rocker angular rate (rad/s)"]
    table = np.array(rows[1:], dtype=float)
    np.testing.assert_array_equal(table[:, 0], dataset(fb, "time"))
    np.testing.assert_array_equal(table[:, 1], wrap_angle(dataset(fb, "bodies/rocker/angle")))
    np.testing.assert_array_equal(table[:, 2], dataset(fb, "bodies/rocker/angular_rate"))
    assert "rocker angle" in out and "angular rate" in out


def test_phase_of_a_joint_of_format_2_is_its_relative_angle(files):
    dbp, d = files["dbp"], files["dir"]
    ok("phase", dbp, "--joint", "elbow", "--no-wrap", "--csv", d / "elbow.csv",
       "-o", d / "e.png")
    table = np.loadtxt(d / "elbow.csv", delimiter=",", skiprows=1)
    elbow = dataset(dbp, "joints/elbow/angle")
    np.testing.assert_array_equal(table[:, 1], elbow)
    # relative: the lower bar's angle minus the upper's (not either body's own)
    rel = dataset(dbp, "bodies/lower/angle") - dataset(dbp, "bodies/upper/angle")
    np.testing.assert_allclose(elbow, rel, atol=1e-12)
    assert np.ptp(rel) > 0.05


@pytest.mark.parametrize("which, args, words", [
    ("fb", ("--joint", "crank"), ["'crank' is a body, not a joint", "--body crank"]),
    ("fb", ("--body", "C"), ["'C' is a joint, not a body", "--joint C"]),
    ("fb", ("--body", "frame"), ["no joint or body 'frame'", "joints in the file: A, B, D, C",
                                 "bodies with an angle: crank, coupler, rocker"]),
    ("dp", ("--body", "lower"), ["body 'lower' (a point mass) has no angle"]),
    ("fb", ("--body", "crank", "--joint", "A"), ["not both"]),
])
def test_phase_names_what_exists(files, which, args, words):
    fails("phase", files[which], *args, "-o", files["dir"] / "x.png", words=words)


def test_reader_refuses_a_key_the_instance_does_not_store(files):
    from mbsim.errors import MbsimError
    from mbsim.results.reader import open_results

    with open_results(files["dp"]) as res:  # format 1: point masses, rod hinges
        with pytest.raises(MbsimError, match="body 'lower' \\(a point mass\\) stores no "
                                             "'angle' \\(it stores position, velocity\\)"):
            res.body("lower", "angle")
        with pytest.raises(MbsimError, match="stores no 'reaction'"):
            res.joint("elbow", "reaction")


# -- poincare --when -------------------------------------------------------------------------
def crossings(t, y, w, level, direction):
    """Times at which y (mod 2π) crosses ``level`` upwards (+1) or downwards (−1), located
    on scipy's cubic Hermite of the samples (y, w) by a bracketing root finder."""
    spline = CubicHermiteSpline(t, y, w)
    out = []
    k = np.floor((y - level) / (2 * np.pi))
    for i in np.nonzero(np.diff(k) * direction > 0)[0]:
        lv = level + 2 * np.pi * max(k[i], k[i + 1])
        out.append(brentq(lambda s: spline(s) - lv, t[i], t[i + 1], xtol=1e-15, rtol=1e-15))
    return np.array(out), spline


@pytest.mark.parametrize("when, name, level, direction", [
    ("crank=90deg:increasing", "crank", np.pi / 2, 1),   # a body's angle
    ("rocker=1.9:decreasing", "rocker", 1.9, -1),
    ("C=1.3:increasing", "C", 1.3, 1),                   # a joint's angle
])
def test_poincare_when_a_body_or_joint_angle_crosses(files, when, name, level, direction):
    fb, d = files["fb"], files["dir"]
    out = ok("poincare", fb, "--when", when, "--record", "rocker", "--record", "B",
             "--body", "rocker", "--csv", d / "points.csv", "-o", d / "map.png", "--force")
    table = np.loadtxt(d / "points.csv", delimiter=",", skiprows=1, ndmin=2)
    group = "bodies" if name in ("crank", "rocker") else "joints"
    rate = "angular_rate" if group == "bodies" else "rate"
    t = dataset(fb, "time")
    want, _ = crossings(t, dataset(fb, f"{group}/{name}/angle"),
                        dataset(fb, f"{group}/{name}/{rate}"), level, direction)
    assert len(want) >= 2 and f"{len(want)} points" in out
    np.testing.assert_allclose(table[:, 0], want, rtol=0, atol=1e-12)
    rocker = CubicHermiteSpline(t, dataset(fb, "bodies/rocker/angle"),
                                dataset(fb, "bodies/rocker/angular_rate"))
    np.testing.assert_allclose(table[:, 1], rocker(want), rtol=0, atol=1e-12)
    np.testing.assert_allclose(table[:, 2], rocker(want, 1), rtol=0, atol=1e-9)
    b = CubicHermiteSpline(t, dataset(fb, "joints/B/angle"), dataset(fb, "joints/B/rate"))
    np.testing.assert_allclose(table[:, 3], b(want), rtol=0, atol=1e-12)


@pytest.mark.parametrize("which, args, words", [
    ("fb", ("--when", "frame=0"), ["no joint or body 'frame'", "bodies with an angle"]),
    ("fb", ("--when", "crank=0", "--record", "shaft"), ["no joint or body 'shaft'"]),
    ("fb", ("--when", "crank=0", "--body", "rocker"), ["body 'rocker' is not recorded",
                                                        "add --record rocker"]),
    ("fb", ("--when", "crank=0", "--joint", "rocker"), ["'rocker' is a body, not a joint"]),
    ("dp", ("--when", "upper=0"), ["body 'upper' (a point mass) has no angle"]),
])
def test_poincare_names_what_exists(files, which, args, words):
    fails("poincare", files[which], *args, "-o", files["dir"] / "x.png", words=words)


# -- animate ---------------------------------------------------------------------------------
@pytest.fixture
def movie(monkeypatch):
    """The movie's figure and its first rendered frame (the GIF is still written)."""
    from mbsim.cli import animate
    from mbsim.post import figures

    got = {}
    make, write = figures.movie_figure, animate._write_gif

    def movie_figure(*a):
        got["fig"], got["ax"] = make(*a)
        return got["fig"], got["ax"]

    def write_gif(out, images, fps):
        images = list(images)
        got["first"] = images[0].copy()
        write(out, iter(images), fps)
    monkeypatch.setattr(figures, "movie_figure", movie_figure)
    monkeypatch.setattr(animate, "_write_gif", write_gif)
    return got


def _diameters_px(ax, collection):
    """The markers' diameters (px) of a scatter ``collection``."""
    return np.sqrt(collection.get_sizes()) * ax.figure.dpi / 72.0


def test_animate_50_bar_chain_markers_follow_the_scene(files, movie):
    from mbsim.post.frames import sample_frames
    from mbsim.results.reader import open_results

    d = files["dir"]
    ok("animate", files["chain"], "-o", d / "chain.gif", "--max-frames", 3)
    ax = movie["ax"]
    bobs, dots, hinges = ax.collections[1:4]
    # a link's length on screen, in pixels (equal aspect)
    x0, x1 = ax.transData.transform([(0, 0), (0.2, 0)])
    link = abs(x1[0] - x0[0])
    assert link > 3  # the chain fits: 10 m in 320 px
    assert _diameters_px(ax, bobs).max() <= 0.5 * link  # was 14 pt, ~3x the link
    assert _diameters_px(ax, hinges).max() <= 0.5 * link
    assert len(hinges.get_offsets()) == 50 and len(dots.get_offsets()) == 100
    # and the hinges are drawn where the joints are: l(i)'s end a at l(i-1)'s end b
    with open_results(files["chain"]) as res:
        frames = sample_frames(res, np.array([0.0, 0.05]))
    joints = frames.place(1, frames.hinges)
    ends = frames.ends(1)
    np.testing.assert_allclose(joints[0], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(joints[1:], ends[:-1, 1], atol=1e-9)
    np.testing.assert_allclose(joints, ends[:, 0], atol=1e-9)
    frame = movie["first"][..., :3]
    assert frame.std() > 5  # not blank


def test_animate_four_bar_draws_points_and_hinges_from_the_file(files, movie):
    from mbsim.post.frames import sample_frames
    from mbsim.results.reader import open_results

    fb, d = files["fb"], files["dir"]
    ok("animate", fb, "-o", d / "fb.gif", "--max-frames", 2)
    ax = movie["ax"]
    bobs, dots, hinges = ax.collections[1:4]
    # long links: the bobs at full size (the heaviest 200 pt², as before)
    assert _diameters_px(ax, bobs).max() == pytest.approx(np.sqrt(200) * 80 / 72)
    r = dataset(fb, "bodies/coupler/position")[0]
    phi = dataset(fb, "bodies/coupler/angle")[0]
    with open_results(fb) as res:
        frames = sample_frames(res, np.array([0.0]))
    # hinges A, B, D, C in model order: C is the coupler's end b, B its end a
    at = frames.place(0, frames.hinges)
    u = np.array([np.cos(phi), np.sin(phi)])
    np.testing.assert_allclose(at[1], r - 0.35 * u, atol=1e-12)
    np.testing.assert_allclose(at[3], r + 0.35 * u, atol=1e-12)
    np.testing.assert_allclose(at[[0, 2]], [[0, 0], [0.8, 0]], atol=1e-12)
    assert len(frames.points) == 6  # two ends of each bar
