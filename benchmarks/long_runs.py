"""The long studies: energy and constraints over 50,000 s, Poincaré counts, peak memory.

    python benchmarks/long_runs.py            # full (~10 min on 2 shared cores)
    python benchmarks/long_runs.py --quick    # smoke check: 1,000 s runs

* HWP at dt 0.01 over 50,000 s for both seed cases through the Python API
  (``simulate(model, sink)`` with every step streamed to a sink that keeps only window
  maxima): the fractional energy change max |E − E0| / E0 (mbsim's energy), its value at
  500 / 10,000 / 50,000 s, and the constraint violation max_j | |d_j| − L_j | over the
  first and the last 500 s (and per 500 s window, in benchmarks/data/).
* Poincaré counts with the models' ``right-to-left`` section: the nonlinear case over
  10,000 s (the first 10,000 s of the same deterministic run) and the chaotic case over
  50,000 s, for HWP and for mbsim's reference ODE (DOP853, rtol 1e-10), against the seed's
  1942, 9769 (its ODE) and 9750 (its chaotic HWP run). The points (time, elbow angle wrapped
  to [−π, π), elbow rate) are written to benchmarks/data/poincare-<case>-<method>.csv.
* Peak memory (max RSS, from ``wait4`` of the child) of the command
  ``mbsim run models/double_pendulum_chaotic.yaml --t-end 50000 --every 100``.

Results go to benchmarks/RESULTS-long.md and stdout; every number is measured in the run.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common as C  # noqa: E402

from mbsim.model.loader import load_model  # noqa: E402
from mbsim.solver.driver import simulate  # noqa: E402

DATA = os.path.join(C.BENCH, "data")
WINDOW = 500.0  # s: the "first / last 500 s" windows
PAPER = {"nonlinear": (10_000.0, {"seed ODE": 1942}),
         "chaotic": (50_000.0, {"seed ODE": 9769, "seed HWP": 9750})}
REF_RTOL = 1e-10
ELBOW = 1  # joint index of the elbow (model order: shoulder, elbow)


class Stream:
    """A sink keeping per-window maxima of |E − E0| and of the violation, and the crossings."""

    def __init__(self, t_end: float):
        self.nwin = max(1, int(math.ceil(t_end / WINDOW)))
        self.de = np.zeros(self.nwin)
        self.viol = np.zeros(self.nwin)
        self.e0 = None
        self.last_t, self.last_e = 0.0, None
        self.marks: dict = {}  # t: |E − E0| at the stored sample nearest below t
        self.cr_t, self.cr_th, self.cr_w = [], [], []

    def append(self, chunk, energy, crossings, checkpoint=None):
        e = energy[2]
        if self.e0 is None:
            self.e0 = float(e[0])
        if len(chunk):
            w = np.minimum((chunk.time / WINDOW).astype(np.int64), self.nwin - 1)
            np.maximum.at(self.de, w, np.abs(e - self.e0))
            np.maximum.at(self.viol, w, chunk.violation)
            for mark in (500.0, 10_000.0, 50_000.0):
                i = np.searchsorted(chunk.time, mark, side="right") - 1
                if i >= 0 and abs(chunk.time[i] - mark) < 1e-6:
                    self.marks[mark] = abs(float(e[i]) - self.e0) / abs(self.e0)
            self.last_t, self.last_e = float(chunk.time[-1]), float(e[-1])
        if len(crossings):
            self.cr_t.append(crossings.time)
            self.cr_th.append(crossings.angle[:, ELBOW])
            self.cr_w.append(crossings.rate[:, ELBOW])

    def crossings(self):
        if not self.cr_t:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        return tuple(np.concatenate(x) for x in (self.cr_t, self.cr_th, self.cr_w))


def run(model, method, log, **options):
    sink = Stream(model.simulation.t_end)
    t0 = time.perf_counter()
    s = simulate(model, sink, method=method, **options)
    wall = time.perf_counter() - t0
    assert s.status.state == "finished", s.status
    log(f"  {method} {model.name} to {model.simulation.t_end:g} s: {wall:.1f} s wall, "
        f"{len(sink.crossings()[0])} crossings")
    return sink, s, wall


def write_points(path, t, th, w):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    np.savetxt(path, np.column_stack([t, C.wrap(th), w]), delimiter=",", fmt="%.10g",
               header="time_s,elbow_angle_rad_wrapped,elbow_rate_rad_per_s", comments="")


def write_windows(path, sink):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    edges = np.arange(sink.nwin) * WINDOW
    np.savetxt(path, np.column_stack([edges, edges + WINDOW, sink.de / abs(sink.e0),
                                      sink.viol]), delimiter=",", fmt="%.6g",
               header="window_start_s,window_end_s,max_frac_energy_change,max_violation_m",
               comments="")


def block_spread(t, t_end, blocks=10):
    """Counts in ``blocks`` equal blocks of [0, t_end]: (counts, std × sqrt(blocks)), the
    spread a single run of length t_end would show if the blocks were independent."""
    counts = np.histogram(t, bins=blocks, range=(0.0, t_end))[0]
    return counts, float(np.std(counts, ddof=1) * math.sqrt(blocks))


def memory_run(t_end, log):
    """Max RSS of `mbsim run chaotic --t-end T --every 100` (a child, via wait4)."""
    exe = shutil.which("mbsim") or os.path.join(os.path.dirname(sys.executable), "mbsim")
    tmp = tempfile.mkdtemp(prefix="mbsim-long-")
    out = os.path.join(tmp, "chaotic.h5")
    res = {}
    try:
        for label, cmd in (
                ("floor", [exe, "--version"]),
                ("imports", [sys.executable, "-c", "import mbsim.cli.run, mbsim.model.loader, "
                             "mbsim.solver.driver, mbsim.solver.hwp, mbsim.solver.reference, "
                             "mbsim.results.writer"]),
                ("default", [exe, "run", "models/double_pendulum_chaotic.yaml", "-o", out,
                             "--force"]),
                ("long", [exe, "run", "models/double_pendulum_chaotic.yaml", "--t-end",
                          f"{t_end:g}", "--every", "100", "-o", out, "--force"])):
            t0 = time.perf_counter()
            p = subprocess.run([sys.executable, "-c", RSS_WRAPPER] + cmd, cwd=C.ROOT,
                               capture_output=True, text=True)
            wall = time.perf_counter() - t0
            m = re.search(r"MAXRSS_KB (\d+)", p.stderr)
            rc = re.search(r"RC (-?\d+)", p.stderr)
            if p.returncode or not m or int(rc.group(1)):
                raise RuntimeError(f"{cmd} failed: {p.stderr}")
            res[label] = {"cmd": cmd, "wall": wall, "stdout": p.stdout,
                          "rss": int(m.group(1)) / 1024.0}
            log(f"  {label}: {wall:.1f} s")
        res["size"] = os.path.getsize(out)
        import h5py
        with h5py.File(out, "r") as f:
            res["h5_count"] = int(f["sections/right-to-left/time"].shape[0])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return res


# Runs argv as its only child and reports that child's max RSS (ru_maxrss is in KB on Linux).
RSS_WRAPPER = (
    "import resource, subprocess, sys\n"
    "r = subprocess.run(sys.argv[1:])\n"
    "print('RC', r.returncode, file=sys.stderr)\n"
    "print('MAXRSS_KB', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr)\n"
)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="1,000 s runs (smoke check)")
    ap.add_argument("--out", help="Markdown file (default benchmarks/RESULTS-long.md; with "
                                  "--quick: none)")
    args = ap.parse_args(argv)
    scale = 0.02 if args.quick else 1.0
    out = args.out or (None if args.quick else os.path.join(C.BENCH, "RESULTS-long.md"))
    data = os.path.join(tempfile.mkdtemp(prefix="mbsim-long-data-"), "data") if args.quick \
        else DATA
    started = time.perf_counter()

    log = C.log

    info = C.machine()
    t_long = 50_000.0 * scale
    lines = ["# Long runs: energy, constraints, Poincaré sections, memory", ""]
    lines += C.machine_lines(info, C.command_line())
    lines.append("")

    energy_rows, count_rows, section_notes = [], [], []
    for case, (path, _deg) in C.CASES.items():
        base = load_model(os.path.join(C.ROOT, path))
        log(f"[{case}]")
        hwp = base.with_simulation(t_end=t_long, dt=0.01).with_output(every=1)
        sink, summ, wall = run(hwp, "hwp", log)
        write_windows(os.path.join(data, f"long-{case}-hwp-windows.csv"), sink)
        de = sink.de / abs(sink.e0)
        first, last = sink.viol[0], sink.viol[-1]
        energy_rows.append([
            case, f"{t_long:g}", f"{wall:.1f}", f"{wall / t_long:.2e}", f"{de.max():.2e}",
            " / ".join(f"{sink.marks.get(m, float('nan')):.1e}" for m in
                       (500.0, 10_000.0, 50_000.0) if m <= t_long),
            f"{de[0]:.1e} / {de[-1]:.1e}", f"{first:.1e}", f"{last:.1e}",
            f"{summ.counters['max_violation']:.1e}",
            f"{summ.counters['iterations'] / summ.counters['steps']:.2f}"])

        t_sec, paper = PAPER[case]
        t_sec *= scale
        t, th, w = sink.crossings()
        keep = t <= t_sec
        points = {"mbsim HWP dt 0.01": (t[keep], th[keep], w[keep])}
        write_points(os.path.join(data, f"poincare-{case}-hwp.csv"), *points["mbsim HWP dt 0.01"])
        if case == "chaotic":
            hwp_long_count = int(keep.sum())
        ref = base.with_simulation(t_end=t_sec).with_output(every=100)
        rsink, rsumm, rwall = run(ref, "reference", log, rtol=REF_RTOL, integrator="DOP853")
        points[f"mbsim reference DOP853 rtol {REF_RTOL:g}"] = rsink.crossings()
        write_points(os.path.join(data, f"poincare-{case}-reference.csv"), *rsink.crossings())
        for label, (tt, _th, _w) in points.items():
            counts, spread = block_spread(tt, t_sec)
            gaps = np.diff(tt)
            count_rows.append([case, label, f"{t_sec:g}", f"{len(tt)}",
                               f"{len(tt) / t_sec:.5f}",
                               f"{gaps.min():.2f} … {gaps.max():.2f}" if len(gaps) else "—",
                               f"{spread:.0f}"])
        for label, n in paper.items():
            count_rows.append([case, f"{label} (paper)", f"{t_sec / scale:g}", f"{n}",
                               f"{n / (t_sec / scale):.5f}", "—", "—"])
        rde = rsink.de / abs(rsink.e0)
        section_notes.append(
            f"- {case}: reference run {rwall:.0f} s wall for {t_sec:g} s "
            f"({rwall / t_sec:.2e} of real time, {rsumm.counters['steps']:,} DOP853 steps), "
            f"its max ΔE/E0 {rde.max():.1e} (HWP over the same span: "
            f"{de[:max(1, int(t_sec / WINDOW))].max():.1e}).")

    lines += ["## Energy and constraints, HWP dt 0.01, every step checked", ""]
    lines += C.md_table(
        ["case", "simulated (s)", "wall (s)", "fraction of real time", "max ΔE/E0",
         "ΔE/E0 at 500 / 10,000 / 50,000 s", "max ΔE/E0 first / last 500 s",
         "max violation first 500 s (m)", "max violation last 500 s (m)",
         "max violation whole run (m)", "Newton it/step"], energy_rows)
    lines += ["", "ΔE/E0 = |E − E0| / E0 with mbsim's energy (potential zero with the rods "
              "hanging along gravity). Violation = max over joints of | |d_j| − L_j | at every "
              "step. Per-500 s window maxima: `benchmarks/data/long-<case>-hwp-windows.csv`. "
              "Target: ΔE/E0 ≤ 1e-9 at 50,000 s; violation at round-off with no secular growth.",
              ""]

    lines += ["## Poincaré section counts (`right-to-left`: shoulder angle through 0 mod 2π "
              "while decreasing; elbow angle and rate recorded)", ""]
    lines += C.md_table(["case", "solution", "simulated (s)", "points", "points per s",
                         "gap between points (s)", "count spread ± (s.d., from 10 blocks)"],
                        count_rows)
    lines += [""] + section_notes + [""]
    lines += [
        "Points: `benchmarks/data/poincare-<case>-<hwp|reference>.csv` "
        "(time s, elbow angle rad wrapped to [−π, π), elbow rate rad/s). The HWP nonlinear "
        "points are the first 10,000 s of the 50,000 s run above (the march is deterministic, "
        "so a separate 10,000 s run gives the same points).",
        "",
        "*Count spread*: the 10 equal blocks' counts give a standard deviation s; s·√10 is "
        "the spread of the whole-run count if the blocks were independent — the scale on "
        "which two chaotic runs (different methods, step sizes or tolerances, hence "
        "different trajectories after a few tens of seconds) may be expected to differ.",
        ""]

    log("[memory]")
    mem = memory_run(t_long, log)
    long_out = mem["long"]["stdout"]
    m = re.search(r"section right-to-left: (\d+) points", long_out)
    cli_count = int(m.group(1)) if m else None
    lines += ["## Peak memory (max RSS of the child process, from wait4)", ""]
    lines += C.md_table(["command", "wall (s)", "max RSS (MB)"], [
        [f"`{' '.join(['mbsim' if k != 'imports' else 'python'] + [os.path.basename(a) if a.endswith('.h5') else a for a in mem[k]['cmd'][1:]])}`",
         f"{mem[k]['wall']:.1f}", f"{mem[k]['rss']:.0f}"] for k in ("floor", "imports", "default",
                                                                     "long")])
    lines += ["", f"Target for the {t_long:g} s chaotic run with `--every 100`: < 200 MB "
              f"({'met' if mem['long']['rss'] < 200 else 'NOT met'}). Its results file: "
              f"{mem['size'] / 1e6:.1f} MB; section points in the file: {mem['h5_count']} "
              f"(summary line: {cli_count}; API run above: {hwp_long_count}). "
              "`mbsim --version` is the process floor (Python, click); the `python -c import …` row is the import floor of `mbsim run` (numpy, scipy, numba, h5py, mbsim), before any kernel is loaded.", "",
              "Summary printed by the long command:", "", "```", long_out.strip(), "```", ""]
    C.emit(lines, out, started, what="Script")


if __name__ == "__main__":
    main()
