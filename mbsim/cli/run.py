"""``mbsim run``: simulate a mechanism file into an HDF5 results file."""
from __future__ import annotations

import os
import signal
import sys
import time

import click

METHODS = ("hwp", "reference")
INTEGRATORS = ("DOP853", "RK45", "Radau", "LSODA")


class _Progress:
    """A one-line progress bar on a terminal: simulated time, steps/s, ETA. Silent otherwise."""

    def __init__(self, t_start: float, t_end: float, dt: float, enabled: bool):
        self.t0, self.t1, self.dt = t_start, t_end, dt
        self.enabled = enabled
        self.start = time.perf_counter()
        self.last = 0.0

    def __call__(self, t: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < 0.1 and t < self.t1:
            return
        self.last = now
        frac = (t - self.t0) / (self.t1 - self.t0) if self.t1 > self.t0 else 1.0
        wall = now - self.start
        steps = (t - self.t0) / self.dt
        rate = steps / wall if wall > 0 else 0.0
        eta = wall * (1 - frac) / frac if frac > 0 else float("nan")
        width = 30
        bar = "#" * int(width * frac) + "-" * (width - int(width * frac))
        click.echo(f"\r[{bar}] t = {t:.6g}/{self.t1:.6g} s  {rate:,.0f} steps/s  "
                   f"ETA {eta:.1f} s ", nl=False, err=True)

    def close(self) -> None:
        if self.enabled:
            click.echo("", err=True)


def _check_settings(sim) -> list[str]:
    problems = []
    if not (sim.t_end > sim.t_start):
        problems.append(f"t_end ({sim.t_end:g} s) must be after t_start ({sim.t_start:g} s)")
    elif sim.dt > sim.t_end - sim.t_start:
        problems.append(f"dt ({sim.dt:g} s) is longer than the run "
                        f"({sim.t_end - sim.t_start:g} s): lower --dt or raise --t-end")
    return problems


def _summary_lines(summary, model, out: str, sections: dict) -> list[str]:
    c = summary.counters
    steps = c.get("steps", 0)
    lines = [f"wrote {out}: {summary.samples} samples, t = {model.simulation.t_start:g} … "
             f"{summary.t_reached:.6g} s, method {summary.method}"]
    if summary.method == "hwp":
        mean = c.get("iterations", 0) / steps if steps else 0.0
        lines.append(f"steps {steps:,}; Newton iterations mean {mean:.2f}, max "
                     f"{c.get('max_iterations', 0)}; Jacobians {c.get('jacobians', 0):,}")
        if c.get("substepped_steps"):
            lines.append(f"{c['substepped_steps']:,} steps did not converge at dt and were "
                         f"retried in {c['substeps']:,} sub-steps (a smaller dt may be faster)")
        if c.get("roundoff_steps"):
            lines.append(f"warning: {c['roundoff_steps']:,} steps stopped at the round-off "
                         f"floor before reaching tolerance {model.simulation.tolerance:g} "
                         f"(it is below what float64 can resolve; 1e-12 or looser is enough)")
    else:
        lines.append(f"integrator steps {steps:,}; right-hand side evaluations "
                     f"{c.get('nfev', 0):,}")
    simulated = summary.simulated
    frac = summary.wall_time / simulated if simulated > 0 else float("nan")
    lines.append(f"wall time {summary.wall_time:.3g} s ({frac:.3g} of real time), after "
                 f"{summary.prepare_time:.2g} s loading the kernels")
    lines.append(f"fractional energy change {summary.energy_change:.3g}; largest constraint "
                 f"violation {summary.max_violation:.3g} m")
    for name, count in sections.items():
        lines.append(f"section {name}: {count} points")
    return lines


@click.command(short_help="Simulate a mechanism file into an HDF5 results file.")
@click.argument("model_file", metavar="MODEL.yaml", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Results file to write. Default: <model name>.h5 in the current folder.")
@click.option("--t-end", type=float, help="End time (s). Default: simulation.t_end.")
@click.option("--dt", type=click.FloatRange(min=0, min_open=True),
              help="Time step (s). Default: simulation.dt.")
@click.option("--tolerance", type=click.FloatRange(min=0, min_open=True),
              help="Relative Newton tolerance. Default: simulation.tolerance.")
@click.option("--every", type=click.IntRange(min=1),
              help="Keep every k-th step in the file. Default: output.every.")
@click.option("--method", type=click.Choice(METHODS), default="hwp", show_default=True,
              help="hwp: Hamilton's weak principle in maximum coordinates. reference: the "
                   "minimum-coordinate ODE of the chain, by scipy (open chains and trees).")
@click.option("--rtol", type=click.FloatRange(min=0, min_open=True), default=1e-12,
              show_default=True, help="Relative tolerance of --method reference.")
@click.option("--integrator", type=click.Choice(INTEGRATORS), default="DOP853",
              show_default=True, help="scipy integrator of --method reference.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary.")
@click.option("--force", is_flag=True, help="Overwrite an existing results file.")
def command(model_file, output, t_end, dt, tolerance, every, method, rtol, integrator, quiet,
            force):
    """Simulate MODEL.yaml and write every stored step to an HDF5 results file.

    \b
    Examples:
      mbsim run models/double_pendulum.yaml
      mbsim run models/double_pendulum.yaml -o dp.h5 --t-end 50 --dt 0.005
      mbsim run models/double_pendulum_chaotic.yaml --every 100 --t-end 50000
      mbsim run models/double_pendulum.yaml --method reference --rtol 1e-12 -o ode.h5

    The file holds time series of every body and joint, the energy, the solver's counters
    and the Poincaré sections of the model (located inside the steps, so they are exact
    whatever --every is). Ctrl-C stops at the end of the current chunk and leaves a
    readable file marked 'interrupted'.
    """
    from mbsim.errors import MbsimError
    from mbsim.model.loader import load_model

    try:
        model = load_model(model_file)
    except MbsimError as exc:
        raise click.ClickException(exc.format()) from None
    changes = {k: v for k, v in dict(t_end=t_end, dt=dt, tolerance=tolerance).items()
               if v is not None}
    if changes:
        model = model.with_simulation(**changes)
    if every is not None:
        model = model.with_output(every=every)
    for problem in _check_settings(model.simulation):
        raise click.BadParameter(problem, param_hint="--t-end/--dt")
    out = output or f"{model.name}.h5"
    if os.path.exists(out) and not force:
        raise click.ClickException(f"{out} exists: choose another -o or pass --force to "
                                   "overwrite it")
    out_dir = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(out_dir) or not os.access(out_dir, os.W_OK):
        raise click.ClickException(f"{out}: cannot write in {out_dir} (no such folder or no "
                                   "permission): choose another -o")

    from mbsim.results import layout
    from mbsim.results.writer import ResultsWriter
    from mbsim.solver.driver import INTERRUPTED, simulate

    options = {"rtol": rtol, "integrator": integrator} if method == "reference" else {}
    settings = {"rtol": rtol, "integrator": integrator} if method == "reference" else {}
    sim = model.simulation
    progress = _Progress(sim.t_start, sim.t_end, sim.dt,
                         enabled=not quiet and sys.stderr.isatty())
    stop = {"signal": None}

    def _on_signal(signum, _frame):
        stop["signal"] = signum

    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with ResultsWriter(out, model, method=method, settings=settings) as writer:
            summary = simulate(model, writer, method=method, progress=progress,
                               should_stop=lambda: stop["signal"] is not None, **options)
            st = summary.status
            if st.state == "finished":
                status, message = layout.STATUS_COMPLETE, "run complete"
            elif st.state == INTERRUPTED:
                status = layout.STATUS_INTERRUPTED
                message = f"{st.message} by signal {stop['signal']}"
            else:
                status, message = layout.STATUS_FAILED, f"{st.message} ({st.remedy})"
            writer.finish(status, message, summary.as_dict())
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        progress.close()
    if not quiet:
        for line in _summary_lines(summary, model, out, writer.section_counts):
            click.echo(line)
    if status == layout.STATUS_FAILED:
        raise click.ClickException(f"run failed: {st.message} — try: {st.remedy}. The "
                                   f"results up to t = {summary.t_reached:.6g} s are in {out}.")
    if status == layout.STATUS_INTERRUPTED:
        click.echo(f"interrupted at t = {summary.t_reached:.6g} s; the results so far are in "
                   f"{out}", err=True)
        sys.exit(130 if stop["signal"] == signal.SIGINT else 143)
