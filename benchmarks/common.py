"""Shared pieces of the benchmark scripts: the seed's Eq. (13), positions, energy, machine info.

Nothing here imports mbsim: it is the independent yardstick the engine is measured against.
"""
from __future__ import annotations

import datetime
import math
import os
import platform
import subprocess
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH = os.path.join(ROOT, "benchmarks")

# Seed paper, Table 2 (both cases; only the initial angles differ).
M1, M2 = 2.0, 1.0  # kg
L1, L2 = 5.0, 2.0  # m
G = 9.807  # m/s^2

CASES = {
    # name: (model file, initial angles in degrees)
    "nonlinear": ("models/double_pendulum.yaml", 30.0),
    "chaotic": ("models/double_pendulum_chaotic.yaml", 90.0),
}


def eq13_accel(th1, th2, w1, w2):
    """Seed paper Eq. (13) solved for (ω̇1, ω̇2): plain Python, also compiled by peers/ode.py."""
    d = th1 - th2
    c, s = math.cos(d), math.sin(d)
    a11 = (M1 + M2) * L1 * L1
    a12 = M2 * L1 * L2 * c
    a22 = M2 * L2 * L2
    b1 = -M2 * L1 * L2 * w2 * w2 * s - G * (M1 + M2) * L1 * math.sin(th1)
    b2 = M2 * L1 * L2 * w1 * w1 * s - G * M2 * L2 * math.sin(th2)
    det = a11 * a22 - a12 * a12
    return (b1 * a22 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det


def eq13_rhs(t, y):
    """Seed paper Eq. (13), written out: y = [θ1, θ2, ω1, ω2] (absolute angles from down)."""
    th1, th2, w1, w2 = y
    a1, a2 = eq13_accel(th1, th2, w1, w2)
    return np.array([w1, w2, a1, a2])


def y0_of(deg: float) -> np.ndarray:
    return np.array([math.radians(deg), math.radians(deg), 0.0, 0.0])


def positions(th1, th2):
    """Bob positions (n, 2) each, pivot at the origin, y up."""
    th1, th2 = np.asarray(th1), np.asarray(th2)
    up = np.stack([L1 * np.sin(th1), -L1 * np.cos(th1)], axis=-1)
    lo = up + np.stack([L2 * np.sin(th2), -L2 * np.cos(th2)], axis=-1)
    return up, lo


def energy(y):
    """Total energy (J) of states y (4, n), mbsim's convention: V = 0 with both rods hanging
    straight down (mbsim/assembly/compact.py ``energy``), so E(0) > 0 for any moving start."""
    th1, th2, w1, w2 = y
    v1x, v1y = L1 * w1 * np.cos(th1), L1 * w1 * np.sin(th1)
    v2x, v2y = v1x + L2 * w2 * np.cos(th2), v1y + L2 * w2 * np.sin(th2)
    kin = 0.5 * M1 * (v1x ** 2 + v1y ** 2) + 0.5 * M2 * (v2x ** 2 + v2y ** 2)
    h1 = L1 * (1 - np.cos(th1))  # height above the hanging position
    h2 = h1 + L2 * (1 - np.cos(th2))
    return kin + G * (M1 * h1 + M2 * h2)


def energy_xy(up, lo, vup, vlo):
    """Total energy (J) from bob positions and velocities (..., 2) in the scene frame (pivot
    at the origin, y up): the same convention as :func:`energy` (V = 0 hanging straight
    down), for tools whose states are not angles."""
    up, lo, vup, vlo = (np.asarray(a) for a in (up, lo, vup, vlo))
    kin = 0.5 * M1 * np.sum(vup ** 2, axis=-1) + 0.5 * M2 * np.sum(vlo ** 2, axis=-1)
    return kin + G * (M1 * (up[..., 1] + L1) + M2 * (lo[..., 1] + L1 + L2))


def frac_energy_change(e) -> float:
    """max_t |E(t) − E(0)| / |E(0)| (the seed's fractional energy change, its worst value)."""
    e = np.asarray(e)
    return float(np.max(np.abs(e - e[0])) / abs(e[0]))


def wrap(a):
    """Angle wrapped to [−π, π)."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def machine() -> dict:
    model = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    nproc = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
    import mbsim
    src = os.path.dirname(os.path.dirname(os.path.abspath(mbsim.__file__)))
    stamp = os.path.join(src, ".commit")  # written by a `git archive` snapshot (README)
    if os.path.exists(stamp):
        with open(stamp) as f:
            commit = f"{f.read().strip()} (snapshot {src})"
    else:
        try:
            commit = subprocess.run(["git", "-C", src, "rev-parse", "--short", "HEAD"],
                                    capture_output=True, text=True).stdout.strip()
            dirty = subprocess.run(["git", "-C", src, "status", "--porcelain", "--", "mbsim"],
                                   capture_output=True, text=True).stdout.strip()
            commit += f" ({src}{', mbsim/ has uncommitted changes' if dirty else ''})"
        except OSError:
            commit = f"unknown ({src})"
    import numba
    import scipy
    return {
        "cpu": model, "nproc": nproc,
        "python": platform.python_version(), "numpy": np.__version__,
        "scipy": scipy.__version__, "numba": numba.__version__,
        "commit": commit,
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
    }


def machine_lines(info: dict, command: str) -> list[str]:
    return [
        f"- Command: `{command}`",
        f"- Date: {info['date']}",
        f"- Machine: {info['cpu']}, `nproc` = {info['nproc']} (shared with other "
        "developers' jobs: timings are best of several, peers timed side by side)",
        f"- Python {info['python']}, NumPy {info['numpy']}, SciPy {info['scipy']}, "
        f"numba {info['numba']}; mbsim at {info['commit']}",
    ]


def command_line() -> str:
    return " ".join(["python", os.path.relpath(sys.argv[0], ROOT)] + sys.argv[1:])


def md_table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def log(msg: str) -> None:
    """Progress to stderr (the results go to stdout and the Markdown file)."""
    print(msg, file=sys.stderr, flush=True)


def emit(lines: list[str], out, started: float, what: str = "Benchmark") -> None:
    """Print the results and write them to ``out`` (if any), with the script's wall time."""
    import time

    lines = lines + [f"{what} wall time: {time.perf_counter() - started:.0f} s."]
    text = "\n".join(lines) + "\n"
    print(text)
    if out:
        with open(out, "w") as f:
            f.write(text)
        log(f"wrote {out}")


def timing_args(doc: str, results: str, argv=None):
    """The shared --quick/--repeats/--out options; returns (args, t_end, repeats, out)."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="20 s runs, one repeat (smoke check)")
    ap.add_argument("--repeats", type=int, help="best of this many (default 3; quick 1)")
    ap.add_argument("--out", help=f"Markdown file to write (default benchmarks/{results}; "
                                  "with --quick: none)")
    args = ap.parse_args(argv)
    out = args.out or (None if args.quick else os.path.join(BENCH, results))
    return args, 20.0 if args.quick else 500.0, args.repeats or (1 if args.quick else 3), out
