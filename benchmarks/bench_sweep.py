"""The seed pendulum's flip-time map (issue 15): a 317 x 317 sweep of the initial angles over
10 s, timed as `mbsim sweep` runs it, beside a single run's steps per second.

    python benchmarks/bench_sweep.py            # the whole map (about a minute and a half)
    python benchmarks/bench_sweep.py --quick    # 41 x 41 members, no file

Measured here, in one run:

- *single run*: the seed model (`models/double_pendulum.yaml`, dt 0.01) marched by
  `HWPMarcher` over 500 s: steps per CPU second of the compiled loop (output included);
- *batch*: 2,000 members of the map's grid marched together by `MemberBatch` on one thread
  (`march_members`, every step stored), member-steps per CPU second;
- *sweep*: `mbsim sweep models/sweeps/flip-map.yaml` as a user runs it (the embedded default:
  a Dask LocalCluster of one worker process per core, started and stopped by mbsim): wall
  time from the command's start to its end, the member-steps it took (its file's
  summary), and member-steps per second per core (that over wall time and cores).

Issue 15 asks for the whole map in ≤ 90 s wall on this 2-core machine.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common as C  # noqa: E402

SWEEP = os.path.join(C.ROOT, "models", "sweeps", "flip-map.yaml")


def single_run() -> float:
    from mbsim.model.loader import load_model
    from mbsim.solver.hwp import HWPMarcher

    model = load_model(os.path.join(C.ROOT, "models", "double_pendulum.yaml"))
    best = 0.0
    for _ in range(3):
        mk = HWPMarcher(model)
        mk.prepare()
        mk.initial_sample()
        t0 = time.process_time()
        while True:
            _c, _x, st = mk.advance(20_000)
            if st.done:
                break
        best = max(best, mk.counters["steps"] / (time.process_time() - t0))
    return best


def batch_rate(members: int = 2000) -> float:
    from mbsim.model.sweep import load_sweep
    from mbsim.solver.sweep import run_chunk
    import mbsim.kernels.hwp as K

    sw = load_sweep(SWEEP)
    run_chunk(sw, np.arange(20))  # kernels loaded
    spent = [0.0]
    kernel = K.march_members

    def timed(*a):
        t0 = time.process_time()
        r = kernel(*a)
        spent[0] += time.process_time() - t0
        return r

    K.march_members = timed
    try:
        res = run_chunk(sw, np.arange(40_000, 40_000 + members))
    finally:
        K.march_members = kernel
    return res.steps / spent[0]


def sweep_wall(path: str, out: str) -> tuple[float, int, str]:
    import h5py

    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", "from mbsim.cli.main import cli; cli()",
                        "sweep", path, "-o", out, "-q", "--force"], capture_output=True,
                       text=True, cwd=C.ROOT)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(r.stderr)
    with h5py.File(out, "r") as f:
        steps = int(f.attrs["summary_member_steps"])
        status = f["status"][...]
    counts = ", ".join(f"{int((status == c).sum()):,} {n}" for c, n in
                       ((1, "finished"), (2, "settled"), (5, "bounded"), (3, "failed"),
                        (4, "invalid"))
                       if (status == c).any())
    return wall, steps, counts


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="41 x 41 members, no file")
    ap.add_argument("--out", default=None, help="Markdown file (default: "
                    "benchmarks/RESULTS-sweep.md; none with --quick)")
    args = ap.parse_args(argv)
    out = args.out or (None if args.quick else os.path.join(C.BENCH, "RESULTS-sweep.md"))
    started = time.perf_counter()
    cores = int(C.machine()["nproc"])
    C.log("single run ...")
    single = single_run()
    C.log(f"  {single:,.0f} steps/s; batch ...")
    batch = batch_rate()
    C.log(f"  {batch:,.0f} member-steps/s; sweep ...")
    with tempfile.TemporaryDirectory() as tmp:
        path = SWEEP
        if args.quick:
            path = os.path.join(tmp, "flip-map.yaml")
            text = open(SWEEP).read().replace("317]", "41]").replace(
                "model: ../double_pendulum.yaml", "model: " +
                os.path.join(C.ROOT, "models", "double_pendulum.yaml"))
            with open(path, "w") as f:
                f.write(text)
        wall, steps, counts = sweep_wall(path, os.path.join(tmp, "flip.h5"))
    n = 41 * 41 if args.quick else 317 * 317
    rows = [["single `mbsim run` loop (seed model, 500 s)", "1", f"{single:,.0f}", "—", "—"],
            ["`MemberBatch`, 2,000 members, one thread", "1", f"{batch:,.0f}", "—", "—"],
            [f"`mbsim sweep` flip map, {n:,} members x 10 s", str(cores),
             f"{steps / wall / cores:,.0f}", f"{wall:.1f}", counts]]
    lines = ["# The flip-time map: a sweep against a single run", "",
             *C.machine_lines(C.machine(), C.command_line()), "",
             *C.md_table(["what", "cores", "steps / s per core", "wall (s)", "members"],
                         rows), "",
             f"The sweep took {steps:,} member-steps (members stop once they flip, and "
             "those whose energy cannot flip them, *bounded*, are not marched); "
             f"steps / s per core is that over the wall time (start-up, Dask's cluster, "
             f"building members and writing included) and {cores} cores. Issue 15's "
             "target: the whole map in ≤ 90 s on this machine."]
    C.emit(lines, out, started)


if __name__ == "__main__":
    main()
