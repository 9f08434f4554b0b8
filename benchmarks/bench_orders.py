"""Work against precision of mbsim's HWP orders: which composition is cheapest for an error.

    python benchmarks/bench_orders.py            # full: 500 s of both seed cases (~5 min)
    python benchmarks/bench_orders.py --quick    # smoke check: 20 s, one repeat, no file

For both seed cases, over a range of dt, round-robin in one process (best of ``--repeats``,
default 5), it runs the HWP step at order 2 (the paper's step) and its symmetric compositions
of order 4 (triple jump, 3 sub-steps; Suzuki, 5) and 6 (Kahan-Li, 9), each through the
compiled ``HWPMarcher.advance`` loop alone (after a one-step warm-up, as bench_peers.py), and
reports CPU time (process time) and wall time against the RMS bob position error (against
DOP853 at rtol 1e-13 on Eq. (13), as bench_peers.py), Newton iterations per sub-step and the
energy change. From these it finds, per composition, the cost of reaching RMS 1e-4 and 1e-6
m: the cheapest measured run within it, and the CPU time interpolated at it (log-log,
between the two measured dts bracketing the error). It says which composition is cheaper.
Every number is measured in the run; results go to benchmarks/RESULTS-orders.md and stdout.
"""
from __future__ import annotations

import math
import os
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_peers as BP  # noqa: E402  (its mbsim runner and accuracy)
import common as C  # noqa: E402
from peers import ode  # noqa: E402

from mbsim.model.loader import load_model  # noqa: E402
from mbsim.schemes import composition as COMP  # noqa: E402

DTS = {
    "midpoint": (0.02, 0.01, 0.005, 0.002, 0.001, 0.0005, 0.0002),
    "triple-jump": (0.125, 0.1, 0.08, 0.0625, 0.05, 0.04, 0.025, 0.02, 0.0125, 0.01, 0.008,
                    0.005),
    "suzuki": (0.25, 0.2, 0.125, 0.1, 0.08, 0.0625, 0.05, 0.04, 0.025, 0.02, 0.016, 0.0125,
               0.01),
    "kahan-li": (0.5, 0.4, 0.3125, 0.25, 0.2, 0.16, 0.125, 0.1, 0.08, 0.0625, 0.05, 0.04,
                 0.025, 0.02),
}
TARGETS = (1e-2, 1e-4, 1e-6)  # m, RMS
TRUTH_RTOL, TRUTH_ATOL = BP.TRUTH_RTOL, BP.TRUTH_ATOL


def name(comp: str) -> str:
    c = COMP.COMPOSITIONS[comp]
    return f"order {c.order}, {comp} ({c.stages} sub-step{'s' if c.stages > 1 else ''})"


def bench_case(case, path, deg, t_end, repeats, log):
    model = load_model(os.path.join(C.ROOT, path)).with_simulation(t_end=t_end)
    y0 = C.y0_of(deg)
    assert np.allclose(model.initial.angle, y0[:2]), "model and Table 2 disagree"
    truth = solve_ivp(ode.rhs, (0.0, t_end), y0, method="DOP853", rtol=TRUTH_RTOL,
                      atol=TRUTH_ATOL, dense_output=True)
    jobs = []
    for comp, dts in DTS.items():
        for dt in dts:
            m = model.with_simulation(dt=dt).with_output(every=BP.every_of(dt))
            jobs.append(((comp, dt), m))
    for comp in DTS:  # load (or compile) the kernels for every composition
        BP.mbsim_loop(model.with_simulation(t_end=0.1), comp)
    best, cpus = {}, {}
    for rep in range(repeats):
        r0 = time.perf_counter()
        for key, m in jobs:
            run = BP.mbsim_loop(m, key[0])
            cpus.setdefault(key, []).append(run.cpu)
            if key not in best or run.wall < best[key].wall:
                best[key] = run
        log(f"[{case}] repeat {rep + 1}/{repeats}: {len(jobs)} runs, "
            f"{time.perf_counter() - r0:.0f} s")
    rows = {}
    for key, _ in jobs:
        run = best[key]
        run.cpu = min(cpus[key])
        rows[key] = (run, BP.accuracy(truth, run, t_end))
    return rows


def observed_order(pts):
    """Slope of log RMS against log dt over the finest half of the points (≥ 2)."""
    pts = sorted(pts)[: max(2, len(pts) // 2)]
    if len(pts) < 2:
        return None
    x = np.log([p[0] for p in pts])
    y = np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def cost_at(pts, target):
    """CPU time at RMS ``target``, log-log interpolated between the two dts whose errors
    bracket it ((dt, rms, cpu) points, errors falling with dt); None if not bracketed."""
    pts = sorted(pts, reverse=True)  # largest dt first: error falling
    for (d0, e0, c0), (d1, e1, c1) in zip(pts, pts[1:]):
        if e0 >= target >= e1 and e0 > e1 > 0:
            s = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(c0) + s * (math.log(c1) - math.log(c0)))
    return None


def case_lines(case, rows, window, t_end):
    win = "0–4.86 s" if window == "short" else f"0–{t_end:g} s"
    out = [f"## {case.capitalize()} case, RMS over {win}", ""]
    table = []
    for (comp, dt), (run, acc) in rows.items():
        stages = COMP.COMPOSITIONS[comp].stages
        table.append([name(comp), f"{dt:g}", f"{run.steps:,}", f"{run.cpu:.3f}",
                      f"{run.wall:.3f}", f"{run.cpu / (run.steps * stages) * 1e6:.2f}",
                      f"{run.info['it'] / stages:.2f}", BP.fmt_e(acc[window]),
                      BP.fmt_e(acc["de"]), run.status])
    out += C.md_table(["composition", "dt (s)", "steps", "CPU (s)", "wall (s)",
                       "CPU µs per sub-step", "Newton it per sub-step", f"RMS {win} (m)",
                       "max ΔE/E0", "status"], table) + [""]
    # per composition: observed order, cheapest measured run per target, interpolated cost
    summary, cheapest = [], {}
    for comp in DTS:
        pts = [(dt, acc[window], run.cpu) for (c, dt), (run, acc) in rows.items()
               if c == comp and run.status == "finished" and np.isfinite(acc[window])]
        p = observed_order([(d, e) for d, e, _ in pts])
        cells = [name(comp), f"{p:.2f}" if p is not None else "—"]
        for target in TARGETS:
            inb = [(cpu, dt, e) for dt, e, cpu in pts if e <= target]
            m = min(inb) if inb else None
            interp = cost_at(pts, target)
            cheapest.setdefault(target, []).append((m, interp, comp))
            cells += [f"{m[0]:.3f} (dt {m[1]:g}, {BP.fmt_e(m[2])} m)" if m else "not reached",
                      f"{interp:.3f}" if interp is not None else "—"]
        summary.append(cells)
    head = ["composition", "observed order (finest half)"]
    for target in TARGETS:
        head += [f"cheapest run ≤ {target:g} m: CPU s (dt, RMS)",
                 f"CPU s at {target:g} m (interpolated)"]
    out += C.md_table(head, summary) + [""]
    for target in TARGETS:
        meas = [(m[0], comp) for m, _, comp in cheapest[target] if m]
        interp = [(i, comp) for _, i, comp in cheapest[target] if i is not None]
        o4 = {comp: (m, i) for m, i, comp in cheapest[target]
              if COMP.COMPOSITIONS[comp].order == 4}
        line = f"- ≤ {target:g} m: cheapest measured: " + (
            f"{name(min(meas)[1])}, {min(meas)[0]:.3f} s CPU" if meas else "none reaches it")
        if interp:
            line += f"; cheapest interpolated: {name(min(interp)[1])}, {min(interp)[0]:.3f} s"
        s, t = o4.get("suzuki"), o4.get("triple-jump")
        if s and t and s[1] is not None and t[1] is not None:
            line += (f"; order 4: Suzuki / triple jump = {s[1] / t[1]:.2f} (interpolated: "
                     + ("Suzuki" if s[1] < t[1] else "the triple jump") + " is cheaper)")
        out.append(line)
    return out + [""]


def main(argv=None):
    args, t_end, repeats, out = C.timing_args(__doc__, "RESULTS-orders.md", argv)
    if args.repeats is None and not args.quick:
        repeats = 5
    started = time.perf_counter()
    ode.warm_up()
    info = C.machine()
    lines = ["# Work against precision of the HWP orders (compositions of the exact step)", ""]
    lines += C.machine_lines(info, C.command_line())
    lines += [f"- Simulated time {t_end:g} s per run; best of {repeats} (round-robin over every "
              "run, one process), CPU and wall each the best of the repeats", ""]
    for case, (path, deg) in C.CASES.items():
        rows = bench_case(case, path, deg, t_end, repeats, C.log)
        windows = ("long",) if case == "nonlinear" else ("short",)
        for w in windows:
            lines += case_lines(case, rows, w, t_end)
    lines += [
        "## Notes", "",
        "- Each run is the compiled `HWPMarcher.advance` loop alone after a one-step warm-up "
        "(bench_peers.py's `advance` rows): no set-up, no energy pass. *CPU*: process time of "
        "the loop; *wall*: its elapsed time; each the best of the repeats.",
        "- *RMS*: both bobs' positions against DOP853 at rtol 1e-13, atol 1e-15 on Eq. (13), "
        "over the stored samples (every 0.01 s, or every step when dt > 0.01 s); the chaotic "
        "case over 0–4.86 s (over 500 s any two solutions decorrelate).",
        "- A composition step of s sub-steps costs s Newton solves; *Newton it per sub-step* "
        "is the iterations of a whole step divided by s (more at large dt: the table).",
        "- *max ΔE/E0* from the bobs' sampled positions and velocities (common.energy_xy): the "
        "Newton tolerance (1e-10, the models' default) bounds it, sub-step by sub-step.",
        "- *observed order*: the slope of log RMS against log dt over the finest half of each "
        "composition's dts; *interpolated*: CPU time at the target error, linear in log CPU "
        "against log RMS between the two measured dts bracketing the target.",
        "",
    ]
    C.emit(lines, out, started)


if __name__ == "__main__":
    main()
