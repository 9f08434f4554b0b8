"""Orders 4 and 6 over 50,000 s of the chaotic seed case: energy, constraints, cost.

    python benchmarks/long_orders.py            # full: 50,000 s per run (~3 min)
    python benchmarks/long_orders.py --quick    # smoke check: 500 s per run, no file

Runs models/double_pendulum_chaotic.yaml through ``mbsim.solver.driver.simulate`` (a sample
every second, every step's energy change and constraint violation measured by the marcher's
own counters and samples) at fixed steps, orders 4 and 6 at two dt each, and adaptive
(``hwp-adaptive``, order 6) at two rtol; reports the largest |E − E0|/E0 over the run and at
5,000 s, the largest constraint violation, the CPU time (process time, one run each: the runs
are long) and steps. Issue 14 asks for energy and constraints ≤ 1e-12 over 50,000 s at orders
4 and 6, and the adaptive order-6 run in ≤ 5 s. Every number is measured in the run; results
go to benchmarks/RESULTS-long-orders.md and stdout.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common as C  # noqa: E402

from mbsim.model.loader import load_model  # noqa: E402
from mbsim.solver.driver import simulate  # noqa: E402

MODEL = os.path.join(C.ROOT, "models", "double_pendulum_chaotic.yaml")
# (method, order, dt, rtol, summation): the default (compensated) and, at the shorter dt
# of each order, plain summation beside it (derivation §18.7)
RUNS = (("hwp", "4", 0.04, None, None), ("hwp", "4", 0.02, None, None),
        ("hwp", "4", 0.02, None, "plain"), ("hwp", "6", 0.05, None, None),
        ("hwp", "6", 0.025, None, None), ("hwp", "6", 0.025, None, "plain"),
        ("hwp-adaptive", "6", None, 1e-3, None), ("hwp-adaptive", "6", None, 1e-6, None))
SAMPLE = 1.0  # s between samples


class _Sink:
    def __init__(self):
        self.energy, self.time, self.violation = [], [], []

    def append(self, chunk, energy, crossings, checkpoint):
        self.energy.append(energy[2])
        self.time.append(chunk.time)
        self.violation.append(chunk.violation)


def run(base, method, order, dt, rtol, summation, t_end):
    sim = dataclasses.replace(base.simulation, t_end=t_end,
                              dt=SAMPLE if dt is None else dt)
    every = 1 if dt is None else int(round(SAMPLE / dt))
    m = dataclasses.replace(base, simulation=sim,
                            output=dataclasses.replace(base.output, every=every))
    options = ({"order": order} | ({} if rtol is None else {"rtol": rtol})
               | ({} if summation is None else {"summation": summation}))
    simulate(dataclasses.replace(m, simulation=dataclasses.replace(sim, t_end=2.0)), None,
             method=method, **options)  # compile or load the kernels outside the timing
    sink = _Sink()
    t0 = time.process_time()
    summary = simulate(m, sink, method=method, **options)
    cpu = time.process_time() - t0
    e = np.concatenate(sink.energy)
    t = np.concatenate(sink.time)
    d = np.abs(e - e[0]) / abs(e[0])
    return dict(cpu=cpu, de=d.max(), de_5000=d[t <= min(5000.0, t_end / 10)].max(),
                viol=float(np.concatenate(sink.violation).max()),
                steps=summary.counters.get("steps", 0), status=summary.status.state,
                rejected=summary.counters.get("rejected_steps"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="500 s runs, no file")
    ap.add_argument("--out", default=None, help="Markdown file (default: "
                    "benchmarks/RESULTS-long-orders.md; none with --quick)")
    args = ap.parse_args(argv)
    t_end = 500.0 if args.quick else 50_000.0
    out = args.out or (None if args.quick else os.path.join(C.ROOT, "benchmarks",
                                                               "RESULTS-long-orders.md"))
    started = time.perf_counter()
    base = load_model(MODEL)
    rows = []
    for method, order, dt, rtol, summation in RUNS:
        C.log(f"{method} order {order} {'dt %g' % dt if dt else 'rtol %g' % rtol} "
              f"{summation or ''} ...")
        r = run(base, method, order, dt, rtol, summation, t_end)
        rows.append([method, order, summation or "compensated (default)",
                     "—" if dt is None else f"{dt:g}",
                     "—" if rtol is None else f"{rtol:g}", f"{r['steps']:,}",
                     "—" if r["rejected"] is None else f"{r['rejected']:,}",
                     f"{r['cpu']:.1f}", f"{r['de_5000']:.2e}", f"{r['de']:.2e}",
                     f"{r['viol']:.1e}", "yes" if r["de"] <= 1e-12 and r["viol"] <= 1e-12
                     else "no", r["status"]])
    lines = [f"# Orders 4 and 6 over {t_end:,.0f} s of the chaotic seed case", ""]
    lines += C.machine_lines(C.machine(), C.command_line())
    lines += ["", f"`{os.path.relpath(MODEL, C.ROOT)}`, a sample every {SAMPLE:g} s; "
              "one run each (CPU = process time, kernels compiled beforehand).", ""]
    lines += C.md_table(["method", "order", "summation", "dt (s)", "rtol", "steps", "rejected",
                         "CPU (s)", f"max ΔE/E0 to {t_end / 10:,.0f} s",
                         f"max ΔE/E0 to {t_end:,.0f} s", "max violation (m)",
                         "≤ 1e-12 both", "status"], rows)
    lines += ["", "ΔE/E0 = |E − E0| / E0 at the samples; violation: the largest of any "
              "joint's constraint at any sample."]
    C.emit(lines, out, started)


if __name__ == "__main__":
    main()
