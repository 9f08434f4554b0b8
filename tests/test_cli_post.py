"""The post-processing commands on short runs of the seed cases: images, numbers, errors."""
from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess

import h5py
import numpy as np
import pytest
from matplotlib.image import imread

from _cli import fails, invoke, ok
from mbsim.post.figures import pixel_size

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.path.join(ROOT, "models")
POST = ("info", "poincare", "phase", "energy", "compare", "plot", "animate")


def run_model(model: str, out, *extra) -> str:
    result = invoke("run", os.path.join(MODELS, model), "-o", out, "--force", "-q", *extra)
    assert result.exit_code == 0, result.output
    return str(out)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("post")
    return {
        "hwp": run_model("double_pendulum.yaml", d / "hwp.h5", "--t-end", 30),
        "ode": run_model("double_pendulum.yaml", d / "ode.h5", "--t-end", 30,
                         "--method", "reference", "--every", 3),
        "chaos": run_model("double_pendulum_chaotic.yaml", d / "chaos.h5", "--t-end", 20),
        "dir": d,
    }


def image(path, size="paper"):
    img = imread(str(path))
    w, h = pixel_size(size)
    assert img.shape[:2] == (h, w)
    assert img[..., :3].std() > 0.05  # not blank
    return img


@pytest.mark.parametrize("name", POST)
def test_registered_with_help(name):
    out = ok(name, "--help")
    assert "Examples:" in out


def test_info(files):
    out = ok("info", files["hwp"])
    assert "model double-pendulum" in out and "status   complete" in out
    assert "dt 0.01 s" in out and "t = 0 … 30 s, 3,001 samples" in out
    with h5py.File(files["hwp"]) as f:
        k = f["sections/right-to-left/time"].shape[0]
    assert f"right-to-left: shoulder = 0 rad (decreasing), records elbow: {k} points" in out
    facts = json.loads(ok("info", files["ode"], "--json"))
    assert facts["method"] == "reference" and facts["samples"] == 1001
    assert facts["sections"]["right-to-left"]["points"] > 0


def test_poincare_overlay_and_csv(files):
    d = files["dir"]
    out = ok("poincare", files["ode"], files["hwp"], "-o", d / "map.png", "--csv",
             d / "map.csv", "--degrees")
    image(d / "map.png")
    rows = list(csv.reader(open(d / "map.csv")))
    assert rows[0] == ["file", "time (s)", "elbow angle (rad)", "elbow rate (rad/s)"]
    with h5py.File(files["hwp"]) as f:
        g = f["sections/right-to-left"]
        expect = np.column_stack([g["time"][:], g["elbow/angle"][:], g["elbow/rate"][:]])
    got = np.array([[float(v) for v in r[1:]] for r in rows[1:] if r[0] == files["hwp"]])
    np.testing.assert_array_equal(got, expect)  # repr() round-trips float64 exactly
    assert f"{files['hwp']}: {len(expect)} points" in out


def test_poincare_single_csv_has_no_file_column(files):
    d = files["dir"]
    ok("poincare", files["hwp"], "-o", d / "one.svg", "--csv", d / "one.csv")
    assert open(d / "one.svg").read(200).lstrip().startswith("<?xml")
    assert next(csv.reader(open(d / "one.csv")))[0] == "time (s)"


def test_poincare_after_the_fact(files):
    d = files["dir"]
    out = ok("poincare", files["hwp"], "--when", "shoulder=0:decreasing", "--record",
             "elbow", "-o", d / "late.png", "--size", "slide")
    image(d / "late.png", "slide")
    assert "after the fact" in out
    with h5py.File(files["hwp"]) as f:
        k = f["sections/right-to-left/time"].shape[0]
    assert f"{k} points" in out


def test_phase(files):
    d = files["dir"]
    out = ok("phase", files["ode"], files["hwp"], "--joint", "shoulder", "-o", d / "ph.png",
             "--csv", d / "ph.csv")
    image(d / "ph.png")
    assert f"{files['hwp']}: 3,001 samples, shoulder angle" in out
    rows = list(csv.reader(open(d / "ph.csv")))
    assert len(rows) == 1 + 3001 + 1001
    with h5py.File(files["hwp"]) as f:
        a0 = f["joints/shoulder/angle"][0]
    assert float(rows[1 + 1001][2]) == pytest.approx(a0)  # first hwp row, 30 deg


def test_energy_prints_the_maximum(files):
    d = files["dir"]
    out = ok("energy", files["ode"], files["hwp"], files["chaos"], "-o", d / "en.png")
    image(d / "en.png")
    for key in ("ode", "hwp", "chaos"):
        with h5py.File(files[key]) as f:
            e = f["energy/total"][:]
        line = next(s for s in out.splitlines() if s.startswith(files[key] + ":"))
        expect = np.max(np.abs(e - e[0]) / abs(e[0]))
        assert float(line.split("= ")[2].split()[0]) == pytest.approx(expect, rel=1e-3)
    # the chaotic case starts at the pivot's height: E(0) = m g h above the lowest point
    chaos = next(s for s in out.splitlines() if s.startswith(files["chaos"]))
    assert "E(0) = " + f"{9.807 * (2 * 5 + 1 * 7):.10g}"[:8] in chaos


def test_energy_zero_start(tmp_path):
    text = open(os.path.join(MODELS, "double_pendulum.yaml")).read()
    text = text.replace("angle: 30 deg", "angle: 0 deg")
    model = tmp_path / "rest.yaml"
    model.write_text(text)
    result = invoke("run", model, "-o", tmp_path / "rest.h5", "--t-end", 0.1, "-q")
    assert result.exit_code == 0, result.output
    fails("energy", tmp_path / "rest.h5", "-o", tmp_path / "e.png", words=["E(0) = 0 J"])


def test_compare(files):
    d = files["dir"]
    facts = json.loads(ok("compare", files["hwp"], files["ode"], "--until", 4.86, "--json"))
    assert facts["t_until"] == pytest.approx(4.86)
    assert set(facts["rms"]) == {"upper", "lower"}
    for body, value in facts["rms"].items():
        assert 0 < value < facts["max"][body] < 1e-2  # HWP dt 0.01 vs the ODE
    same = json.loads(ok("compare", files["hwp"], files["hwp"], "--json"))
    assert same["rms"] == {"upper": 0.0, "lower": 0.0}
    out = ok("compare", files["hwp"], files["ode"], "-o", d / "norm.png", "--window", 4.86)
    image(d / "norm.png")
    assert "upper  RMS |Δr|" in out
    ok("compare", files["hwp"], files["ode"], "-o", d / "run.png")
    image(d / "run.png")


def test_plot(files):
    d = files["dir"]
    out = ok("plot", files["hwp"], "joints.elbow.angle", "bodies.lower.position",
             "energy.total", "-o", d / "plot.png")
    image(d / "plot.png")
    with h5py.File(files["hwp"]) as f:
        a = f["joints/elbow/angle"][:]
    assert f"joints.elbow.angle: {a.min():.6g} … {a.max():.6g} rad" in out
    assert "energy.total:" in out and out.split("energy.total: ")[1].split("\n")[0][-1] == "J"
    assert "bodies.lower.position" in ok("plot", files["hwp"], "?")


def test_animate_is_quick_and_samples_frames(files):
    from PIL import Image

    d = files["dir"]
    out = ok("animate", files["hwp"], "-o", d / "a.gif", "--max-frames", 12, "--speed", 2,
             "--dpi", 40)
    with Image.open(d / "a.gif") as im:
        assert im.n_frames == 12 and im.size == (200, 200)
    assert "12 frames, t = 0 … 1.1 s at 2x" in out


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed")
def test_animate_mp4_where_ffmpeg_exists(files):
    d = files["dir"]
    ok("animate", files["hwp"], "-o", d / "a.mp4", "--max-frames", 12, "--dpi", 40)
    probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-show_entries",
                            "stream=width,height,nb_read_frames", "-of", "csv=p=0",
                            str(d / "a.mp4")], capture_output=True, text=True, check=True)
    assert probe.stdout.strip() == "200,200,12"


# -- errors: a clear message, exit 1, no traceback ------------------------------------
def test_missing_file(tmp_path):
    fails("info", tmp_path / "nope.h5", words=["no such file"])


def test_not_hdf5(tmp_path):
    p = tmp_path / "x.h5"
    p.write_text("hello")
    fails("poincare", p, words=["not an HDF5 file"])


def test_truncated(files, tmp_path):
    p = tmp_path / "cut.h5"
    data = open(files["hwp"], "rb").read()
    p.write_bytes(data[: len(data) // 3])
    fails("energy", p, "-o", tmp_path / "e.png", words=["truncated or damaged"])


def test_other_version(files, tmp_path):
    p = tmp_path / "v3.h5"
    shutil.copy(files["hwp"], p)
    with h5py.File(p, "r+") as f:
        f.attrs["format_version"] = 3
    fails("info", p, words=["format version 3 is not supported"])


def test_not_results(tmp_path):
    p = tmp_path / "other.h5"
    with h5py.File(p, "w") as f:
        f["x"] = [1, 2]
    fails("info", p, words=["not an mbsim results file"])


def test_unknown_section_and_joint(files):
    fails("poincare", files["hwp"], "--section", "left", words=["sections in the file: "
                                                                "right-to-left"])
    fails("phase", files["hwp"], "--joint", "knee", words=["joints in the file: shoulder, "
                                                           "elbow"])
    fails("poincare", files["hwp"], "--when", "knee=0", words=["no joint or body 'knee'",
                                                               "joints in the file: shoulder"])
    fails("plot", files["hwp"], "joints.knee.angle", words=["no joint 'knee'", "joints in "
                                                            "the file: shoulder, elbow"])
    fails("plot", files["hwp"], "energy.kinetik", words=["stored: energy.dissipated"])
    fails("poincare", files["hwp"], "--when", "shoulder=0:sideways", words=["direction"])
    fails("energy", files["hwp"], "-o", "x.jpg", words=["must end in .png, .svg, .pdf"])


@pytest.mark.parametrize("status", ["running", "failed", "interrupted"])
def test_unfinished_run_warns_but_plots(files, tmp_path, status):
    p = tmp_path / f"{status}.h5"
    shutil.copy(files["hwp"], p)
    with h5py.File(p, "r+") as f:
        f.attrs["status"] = status
        f.attrs["message"] = "stopped"
        f["energy/total"].resize(2000, axis=0)  # a chunk half written
    result = invoke("energy", p, "-o", tmp_path / "e.png")
    assert result.exit_code == 0, result.output
    image(tmp_path / "e.png")
    text = result.output
    assert f"marked '{status}'" in text and "t = 0 … 19.99 s" in text


def test_file_left_open_by_a_killed_writer(files, tmp_path):
    """A writer killed in SWMR mode leaves the file marked open: it is still read."""
    import signal
    import subprocess
    import sys

    p = tmp_path / "killed.h5"
    shutil.copy(files["hwp"], p)
    code = ("import h5py, sys, time\n"
            f"f = h5py.File({str(p)!r}, 'r+', libver='latest')\n"
            "f.attrs['status'] = 'running'\n"
            "f.swmr_mode = True\n"
            "f.flush()\n"
            "print('ready', flush=True)\n"
            "time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    with pytest.raises(OSError, match="already open for write"):
        h5py.File(p, "r")
    out = ok("info", p)
    assert "marked 'running'" in out and "3,001 samples" in out
