"""The engine issue's "must show" measurements, side by side in one process.

    python benchmarks/bench_engine.py            # full: 500 s of both seed cases (~2-3 min)
    python benchmarks/bench_engine.py --quick    # smoke check: 20 s, one repeat

For both seed cases (models/double_pendulum.yaml, 30°/30°, and
models/double_pendulum_chaotic.yaml, 90°/90°) it times, round-robin so machine noise hits every
method alike, best of ``--repeats``:

* mbsim HWP at dt 0.01, 0.005, 0.02: the whole ``simulate(model)`` (no sink), and the compiled
  loop alone (``HWPMarcher.advance`` after one warm-up step, so numba compilation and cache
  loading are excluded);
* mbsim's reference method (``ReferenceMarcher``, DOP853, rtol 1e-10 and 1e-12);
* plain ``scipy.integrate.solve_ivp`` on the seed's Eq. (13) written in NumPy/Python
  (benchmarks/common.py), DOP853 and RK45 at rtol 1e-10, dense_output off, t_eval on the 0.01 grid;
* the whole ``mbsim run`` command as a subprocess (process start included, warm kernel cache).

Accuracy: RMS position error per bob against DOP853 at rtol 1e-13, atol 1e-15 on Eq. (13), and
the fractional energy change max |E − E0| / E0 with mbsim's energy (zero with the rods hanging).
Every number is measured in the run; results go to benchmarks/RESULTS-engine.md and stdout.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common as C  # noqa: E402

from mbsim.assembly.compact import energy as mbsim_energy  # noqa: E402
from mbsim.model.loader import load_model  # noqa: E402
from mbsim.solver.driver import chunk_samples, simulate  # noqa: E402
from mbsim.solver.hwp import HWPMarcher  # noqa: E402

HWP_DTS = (0.01, 0.005, 0.02)
REF_RTOLS = (1e-10, 1e-12)
SCIPY_METHODS = ("DOP853", "RK45")
SCIPY_RTOL = 1e-10
SCIPY_ATOL = 1e-12  # = mbsim's reference default atol (1e-2 rtol): angles, rates are O(1)
TRUTH_RTOL, TRUTH_ATOL = 1e-13, 1e-15
DIVERGE = 0.1  # m: report when the lower bob's error first exceeds this


class Collect:
    """A sink keeping every chunk (for the accuracy runs, never for the timed ones)."""

    def __init__(self):
        self.t, self.pos, self.e = [], [], []

    def append(self, chunk, energy, crossings, checkpoint=None):
        self.t.append(chunk.time)
        self.pos.append(chunk.position)
        self.e.append(energy[2])

    def arrays(self):
        return np.concatenate(self.t), np.concatenate(self.pos), np.concatenate(self.e)


def accuracy(truth, t, up, lo):
    """RMS position error (m) of each bob over samples at times t, and the divergence time."""
    th = truth.sol(t)
    tu, tl = C.positions(th[0], th[1])
    eu = np.linalg.norm(up - tu, axis=-1)
    el = np.linalg.norm(lo - tl, axis=-1)
    over = np.flatnonzero(el > DIVERGE)
    return (float(np.sqrt(np.mean(eu ** 2))), float(np.sqrt(np.mean(el ** 2))),
            float(t[over[0]]) if len(over) else None)


# -- the timed runs: each returns (wall s, steps or None, extra dict) ----------------------
def run_simulate(model, **options):
    t0 = time.perf_counter()
    s = simulate(model, **options)
    wall = time.perf_counter() - t0
    assert s.status.state == "finished", s.status
    return wall, s.counters["steps"], {"energy": s.energy_change, "counters": s.counters}


def run_inloop(model):
    """Time HWPMarcher.advance alone, after a one-step warm-up; keep the chunks."""
    mk = HWPMarcher(model)
    first = mk.initial_sample()
    warm, _, st = mk.advance(1)
    steps0 = mk.counters["steps"]
    n = chunk_samples(model.output.every)
    chunks = [first, warm]
    t0 = time.perf_counter()
    while not st.done:
        ch, _, st = mk.advance(n)
        chunks.append(ch)
    wall = time.perf_counter() - t0
    assert st.state == "finished", st
    return wall, mk.counters["steps"] - steps0, {"chunks": chunks, "marcher": mk,
                                                 "t_from": float(warm.time[-1])}


def run_scipy(method, y0, t_end, grid):
    t0 = time.perf_counter()
    sol = solve_ivp(C.eq13_rhs, (0.0, t_end), y0, method=method, t_eval=grid,
                    rtol=SCIPY_RTOL, atol=SCIPY_ATOL, dense_output=False)
    wall = time.perf_counter() - t0
    assert sol.status == 0, sol.message
    return wall, None, {"sol": sol}


def grid_of(t_end, dt=0.01):
    n = int(round(t_end / dt))
    g = np.arange(n + 1) * dt
    g[-1] = t_end
    return g


def bench_case(case, path, deg, t_end, repeats, log):
    model = load_model(os.path.join(C.ROOT, path)).with_simulation(t_end=t_end)
    y0 = C.y0_of(deg)
    assert np.allclose(model.initial.angle, y0[:2]), "model and Table 2 disagree"
    log(f"[{case}] truth: DOP853 rtol {TRUTH_RTOL:g} atol {TRUTH_ATOL:g} over {t_end:g} s")
    t0 = time.perf_counter()
    truth = solve_ivp(C.eq13_rhs, (0.0, t_end), y0, method="DOP853", rtol=TRUTH_RTOL,
                      atol=TRUTH_ATOL, dense_output=True)
    log(f"[{case}]   {time.perf_counter() - t0:.1f} s, {truth.nfev} evaluations")
    grid = grid_of(t_end)

    # (key, label, settings, thunk)
    jobs = []
    for dt in HWP_DTS:
        m = model.with_simulation(dt=dt)
        jobs.append((("hwp", dt), "mbsim HWP `simulate`", f"dt {dt:g}, tol "
                     f"{m.simulation.tolerance:g}", lambda m=m: run_simulate(m)))
        jobs.append((("loop", dt), "mbsim HWP in-loop (`advance`)", f"dt {dt:g}",
                     lambda m=m: run_inloop(m)))
    for rtol in REF_RTOLS:
        jobs.append((("ref", rtol), "mbsim reference `simulate`",
                     f"DOP853, rtol {rtol:g}, atol {1e-2 * rtol:g}",
                     lambda r=rtol: run_simulate(model, method="reference", rtol=r,
                                                 integrator="DOP853")))
    for meth in SCIPY_METHODS:
        jobs.append((("scipy", meth), "scipy `solve_ivp`, Eq. 13 in NumPy",
                     f"{meth}, rtol {SCIPY_RTOL:g}, atol {SCIPY_ATOL:g}, t_eval 0.01",
                     lambda me=meth: run_scipy(me, y0, t_end, grid)))

    best: dict = {}
    walls: dict = {}
    for rep in range(repeats):
        for key, label, settings, thunk in jobs:
            wall, steps, extra = thunk()
            walls.setdefault(key, []).append(wall)
            if key not in best or wall < best[key][0]:
                best[key] = (wall, steps, extra)
        log(f"[{case}] repeat {rep + 1}/{repeats}: " + ", ".join(
            f"{k[0]} {k[1]:g}" if not isinstance(k[1], str) else f"{k[0]} {k[1]}"
            for k, *_ in jobs) + " done")

    # accuracy (untimed where a sink is needed)
    acc: dict = {}
    for dt in HWP_DTS:
        extra = best[("loop", dt)][2]
        chunks, mk = extra["chunks"], extra["marcher"]
        t = np.concatenate([c.time for c in chunks])
        pos = np.concatenate([c.position for c in chunks])
        vel = np.concatenate([c.velocity for c in chunks])
        e = mbsim_energy(mk.graph, pos, vel)[2]
        ru, rl, tdiv = accuracy(truth, t, pos[:, 0], pos[:, 1])
        acc[("loop", dt)] = acc[("hwp", dt)] = (ru, rl, tdiv, C.frac_energy_change(e))
        acc[("loop", dt)] += (mk.counters,)
    for rtol in REF_RTOLS:
        sink = Collect()
        simulate(model, sink, method="reference", rtol=rtol, integrator="DOP853")
        t, pos, e = sink.arrays()
        ru, rl, tdiv = accuracy(truth, t, pos[:, 0], pos[:, 1])
        acc[("ref", rtol)] = (ru, rl, tdiv, C.frac_energy_change(e))
    for meth in SCIPY_METHODS:
        sol = best[("scipy", meth)][2]["sol"]
        up, lo = C.positions(sol.y[0], sol.y[1])
        ru, rl, tdiv = accuracy(truth, sol.t, up, lo)
        acc[("scipy", meth)] = (ru, rl, tdiv, C.frac_energy_change(C.energy(sol.y)))
    e_truth = C.frac_energy_change(C.energy(truth.sol(grid)))

    rows = []
    for key, label, settings, _ in jobs:
        wall, steps, extra = best[key]
        ru, rl, tdiv, de = acc[key][:4]
        simulated = t_end - (extra["t_from"] if key[0] == "loop" else 0.0)
        if key[0] in ("hwp", "loop"):
            c = best[("loop", key[1])][2]["marcher"].counters
            settings += f"; Newton it/step {c['iterations'] / c['steps']:.2f}"
        if key[0] == "scipy":
            settings += f"; nfev {extra['sol'].nfev:,}"
        rows.append([label, settings, f"{wall:.3f}", f"{steps:,}" if steps else "—",
                     f"{1e6 * wall / steps:.2f}" if steps else "—",
                     f"{wall / simulated:.2e}", f"{ru:.2e}", f"{rl:.2e}",
                     f"{tdiv:.1f}" if tdiv is not None else f"never (≤ {t_end:g})",
                     f"{de:.2e}"])
    rows.append(["truth (not timed)", f"solve_ivp DOP853, rtol {TRUTH_RTOL:g}, atol "
                 f"{TRUTH_ATOL:g}; nfev {truth.nfev:,}", "—", "—", "—", "—", "0", "0", "—",
                 f"{e_truth:.2e}"])
    return rows, walls


def bench_cli(repeats, log):
    """Whole `mbsim run` as a subprocess, process start included; warm cache; best of n."""
    exe = shutil.which("mbsim") or os.path.join(os.path.dirname(sys.executable), "mbsim")
    tmp = tempfile.mkdtemp(prefix="mbsim-bench-")
    results = []
    try:
        floor = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run([exe, "--version"], check=True, capture_output=True, cwd=C.ROOT)
            floor.append(time.perf_counter() - t0)
        for case in ("nonlinear", "chaotic"):
            path = C.CASES[case][0]
            out = os.path.join(tmp, "x.h5")
            cmd = [exe, "run", path, "-o", out, "--force", "-q"]
            subprocess.run(cmd, check=True, capture_output=True, cwd=C.ROOT)  # warm the cache
            walls = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                subprocess.run(cmd, check=True, capture_output=True, cwd=C.ROOT)
                walls.append(time.perf_counter() - t0)
            size = os.path.getsize(out)
            log(f"[cli] {case}: " + ", ".join(f"{w:.3f}" for w in walls) + " s")
            results.append((case, " ".join(["mbsim"] + cmd[1:3] + ["-o", "/tmp/x.h5"]
                                           + cmd[5:]), min(walls), walls, size))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return results, min(floor)


def main(argv=None):
    args, t_end, repeats, out = C.timing_args(__doc__, "RESULTS-engine.md", argv)
    started = time.perf_counter()
    log = C.log

    info = C.machine()
    lines = ["# Engine benchmark: mbsim HWP vs reference ODE vs plain scipy", ""]
    lines += C.machine_lines(info, C.command_line())
    lines += [f"- Simulated time {t_end:g} s per run; best of {repeats} (round-robin over "
              "methods, same process)", ""]
    header = ["method", "settings", "wall (s)", "steps", "µs/step", "fraction of real time",
              "RMS error upper (m)", "RMS error lower (m)", f"lower error > {DIVERGE} m at (s)",
              "max ΔE/E0"]
    key_numbers = {}
    for case, (path, deg) in C.CASES.items():
        rows, walls = bench_case(case, path, deg, t_end, repeats, log)
        lines += [f"## {case.capitalize()} case: `{path}` ({deg:g}°/{deg:g}°)", ""]
        lines += C.md_table(header, rows)
        lines += ["", "All wall times (s), in run order: " + "; ".join(
            f"{k[0]} {k[1]}: " + ", ".join(f"{w:.3f}" for w in v) for k, v in walls.items()),
            ""]
        key_numbers[case] = rows
    lines += [
        "Notes",
        "",
        "- *wall*: `simulate(model)` without a sink (marcher set-up, every chunk, energy) for "
        "the `simulate` rows; the `advance` calls alone after a one-step warm-up for the "
        "in-loop rows (no numba compile or cache load); `solve_ivp` itself for scipy.",
        "- *steps*: fixed HWP steps, or the adaptive integrator's accepted steps (mbsim "
        "reference); µs/step is wall / steps. *Fraction of real time* = wall / simulated time "
        "(the seed's Table 3 measure: HWP 0.29 nonlinear, 0.45 chaotic on a 600 MHz "
        "Pentium III; ODE 0.0043 and 1.25).",
        "- *RMS error*: sqrt(mean |r(t) − r_truth(t)|²) of each bob's position over every stored "
        "sample (every step of the method's grid), truth = DOP853 at rtol 1e-13, atol 1e-15 "
        "on Eq. (13) evaluated by its dense output. In the chaotic case the error grows "
        "exponentially from round-off, so a 500 s RMS only says the trajectories have "
        "decorrelated (seed: \"it makes no sense to attempt to calculate the L2 norm\"); the "
        "divergence time is the meaningful number there.",
        "- *ΔE/E0*: max over stored samples of |E − E0| / E0, mbsim's energy (potential zero "
        "with both rods hanging along gravity, E0 > 0).",
        "",
    ]
    cli, floor = bench_cli(3 if not args.quick else 1, log)
    lines += ["## Whole command (subprocess, process start included, warm kernel cache)", ""]
    lines += C.md_table(["command", "best wall (s)", "all runs (s)", "results file"],
                        [[f"`{cmd}`" + (" (chaotic)" if case == "chaotic" else ""),
                          f"{best:.3f}", ", ".join(f"{w:.3f}" for w in walls),
                          f"{size / 1e6:.1f} MB"] for case, cmd, best, walls, size in cli])
    lines += ["", f"Process-start floor: `mbsim --version` takes {floor:.3f} s (best). The "
              "target for the nonlinear case is ≤ 1.5 s "
              f"({'met' if cli[0][2] <= 1.5 else 'NOT met'}).", ""]
    C.emit(lines, out, started)


if __name__ == "__main__":
    main()
