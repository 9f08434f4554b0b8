"""Long chains (issue 15's baseline): set-up, cost per step, Newton work and file size
against the number of links.

    python benchmarks/bench_chain.py                   # 100, 300, 1000, 3000 links
    python benchmarks/bench_chain.py --links 100,300   # a subset
    python benchmarks/bench_chain.py --quick           # 100 and 300 links, no file

The chain of `mbsim new chain --links N` (1 kg point masses on 1 m rods, j1 released from
30°, dt 0.01, tolerance 1e-10), written by ``mbsim.model.starter.chain_text`` (which
`mbsim new` caps at 1,000 links; the loader reads more). Per N, each measured here:

- *load*: read, validate and resolve the file (``load_model``);
- *build + plan*: the residual graph and the elimination plan (``HWPMarcher``'s set-up);
- *step*: CPU time per step of the compiled loop over ``STEPS`` steps (``advance``, after a
  one-step warm-up and with the kernels compiled beforehand), with Newton iterations and
  Jacobians per step, at dt 0.01 and at dt 0.001 (the fast tension waves of a long chain
  reach ωΔt ≈ 2 at dt 0.01: see the note below the table);
- *mbsim run*: the whole command for two steps (`-q`), wall time, and the file's size
  against the data it holds (every dataset's shape × item size).

Issue 15 asks, at 1,000 links: ≤ 4 ms a step, ≤ 3 mean Newton iterations, set-up ≤ 2 s and
a file within 2× of its data. Every number is measured in this run.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common as C  # noqa: E402

from mbsim.model.loader import load_model  # noqa: E402
from mbsim.model.starter import chain_text  # noqa: E402
from mbsim.solver.hwp import HWPMarcher  # noqa: E402

LINKS = (100, 300, 1000, 3000)
STEPS = 100  # timed steps per run (the first ones after release)
RUN_LIMIT = 1000  # `mbsim run` (the results writer) is timed up to this many links


def step_cost(model, dt: float, steps: int) -> dict:
    m = model.with_simulation(dt=dt, t_end=(steps + 1) * dt)
    t0 = time.perf_counter()
    mk = HWPMarcher(m)
    setup = time.perf_counter() - t0
    mk.prepare()  # compiled or loaded, outside the timing
    mk.initial_sample()
    mk.advance(1)
    c0 = dict(mk.counters)
    t0 = time.process_time()
    while True:
        _, _, st = mk.advance(10_000)
        if st.done:
            break
    cpu = time.process_time() - t0
    c = mk.counters
    n = c["steps"] - c0["steps"]
    return {"setup": setup, "ms": 1e3 * cpu / n, "it": (c["iterations"] - c0["iterations"]) / n,
            "jac": (c["jacobians"] - c0["jacobians"]) / n, "state": st.state}


def stored_bytes(path: str) -> int:
    """The bytes of every dataset's contents in the file (shape × item size): the data."""
    import h5py

    total = 0

    def add(_name, obj):
        nonlocal total
        if isinstance(obj, h5py.Dataset):
            total += obj.size * obj.dtype.itemsize

    with h5py.File(path, "r") as f:
        f.visititems(add)
    return total


def cli_run(path: str, out: str) -> tuple[float, int]:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", "from mbsim.cli.main import cli; cli()", "run",
                        path, "-o", out, "-q", "--t-end", "0.02", "--force"],
                       capture_output=True, text=True, cwd=C.ROOT)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(r.stderr)
    return wall, os.path.getsize(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--links", default=None, help="comma-separated chain lengths")
    ap.add_argument("--quick", action="store_true", help="100 and 300 links, no file")
    ap.add_argument("--out", default=None, help="Markdown file (default: "
                    "benchmarks/RESULTS-chain.md; none with --quick)")
    args = ap.parse_args(argv)
    links = ((100, 300) if args.quick else
             tuple(int(x) for x in args.links.split(",")) if args.links else LINKS)
    out = args.out or (None if args.quick else os.path.join(C.BENCH, "RESULTS-chain.md"))
    started = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in links:
            path = os.path.join(tmp, f"chain{n}.yaml")
            with open(path, "w") as f:
                f.write(chain_text(n))
            t0 = time.perf_counter()
            model = load_model(path)
            load = time.perf_counter() - t0
            C.log(f"{n} links: load {load:.2f} s ...")
            a = step_cost(model, 0.01, STEPS)
            b = step_cost(model, 0.001, STEPS)
            nz = HWPMarcher(model.with_simulation(t_end=0.02)).graph.nz
            if n <= RUN_LIMIT:
                h5 = os.path.join(tmp, f"chain{n}.h5")
                wall, size = cli_run(path, h5)
                data = stored_bytes(h5)
                run = (f"{wall:.1f}", f"{size / 1e6:.2f}", f"{data / 1e6:.3f}",
                       f"{size / data:.1f}×")
            else:
                run = ("—", "—", "—", "—")
            rows.append([f"{n:,}", f"{nz:,}", f"{load:.2f}", f"{a['setup']:.2f}",
                         f"{a['ms']:.3f}", f"{a['it']:.2f}", f"{a['jac']:.2f}",
                         f"{b['ms']:.3f}", f"{b['it']:.2f}", *run])
            C.log("  " + " | ".join(rows[-1]))
    lines = ["# Long chains: set-up, cost per step and file size against the number of links",
             ""]
    lines += C.machine_lines(C.machine(), C.command_line())
    lines += ["", f"`mbsim new chain --links N` (its text, for any N); {STEPS} steps timed "
              "per dt after release (CPU time of the compiled loop, kernels compiled "
              "beforehand); `mbsim run` for two steps, one run each.", ""]
    lines += C.md_table(["links", "unknowns", "load (s)", "build + plan (s)",
                         "ms / step, dt 0.01", "Newton it / step", "Jacobians / step",
                         "ms / step, dt 0.001", "Newton it / step, dt 0.001",
                         "`mbsim run` 2 steps, wall (s)", "file (MB)", "data stored (MB)",
                         "file / data"], rows)
    lines += ["", "Issue 15's targets at 1,000 links: ≤ 4 ms a step, ≤ 3 Newton iterations, "
              "set-up ≤ 2 s, a file within 2× of its data. A rod near the top of an N-link "
              "chain carries about N m g of tension, so its transverse waves are fast: at "
              "dt 0.01 they reach ωΔt ≈ 2 for 1,000 links, which the predictor cannot "
              "follow (dt 0.001 shows the same chain with a step that resolves them)."]
    C.emit(lines, out, started)


if __name__ == "__main__":
    main()
