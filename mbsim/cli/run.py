"""``mbsim run``: simulate a mechanism file into an HDF5 results file."""
from __future__ import annotations

import os
import signal
import sys
import time

import click

METHODS = ("hwp", "reference")
DEFAULT_MAX_SIZE = "4GB"
_SIZE_UNITS = {"": 1, "B": 1, "KB": 1e3, "MB": 1e6, "GB": 1e9, "TB": 1e12,
               "KIB": 2 ** 10, "MIB": 2 ** 20, "GIB": 2 ** 30, "TIB": 2 ** 40}


def _parse_size(ctx, param, value: str) -> float:
    import re

    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*([A-Za-z]*)\s*", value or "")
    unit = m.group(2).upper() if m else None
    if unit is not None and unit.endswith("I"):
        unit += "B"
    if unit in ("K", "M", "G", "T"):
        unit += "B"
    if not m or unit not in _SIZE_UNITS or float(m.group(1)) <= 0:
        raise click.BadParameter(f"{value!r} is not a size: use e.g. 500MB, 4GB, 2GiB",
                                 ctx=ctx, param=param)
    return float(m.group(1)) * _SIZE_UNITS[unit]


def _human(nbytes: float) -> str:
    for unit, f in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= f:
            return f"{nbytes / f:.3g} {unit}"
    return f"{nbytes:.0f} B"


FILE_OVERHEAD = 2e6  # bytes: metadata and the first HDF5 chunk of every dataset


def estimated_size(model) -> tuple[float, int, float]:
    """An upper estimate of the results file of ``model``: (bytes, samples, bytes/sample)."""
    from mbsim.solver.base import step_count

    sim = model.simulation
    steps, _ = step_count(sim.t_start, sim.t_end, sim.dt)
    samples = steps // model.output.every + 2
    # time, 4 per body (position, velocity), 4 per joint, 3 energies, 2 solver counters
    per_sample = 1.1 * 8 * (1 + 4 * len(model.bodies) + 4 * len(model.joints) + 3 + 2)
    return FILE_OVERHEAD + samples * per_sample, samples, per_sample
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
    """The time axis after --t-end/--dt (mbsim.solver.base.time_axis_problems), as text."""
    from mbsim.solver.base import time_axis_problems

    return [f"{p.message}: {p.hint}"
            for p in time_axis_problems(sim.t_start, sim.t_end, sim.dt)]


def _guard_size(model, out_dir: str, max_size: float) -> None:
    """Refuse a run whose results would not fit under --max-size or on the disk."""
    import shutil

    size, samples, per_sample = estimated_size(model)
    free = shutil.disk_usage(out_dir).free
    limit, what = (max_size, f"--max-size {_human(max_size)}") if max_size <= free else \
        (free, f"the free disk space ({_human(free)})")
    if size <= limit:
        return
    room = (0.9 * limit - FILE_OVERHEAD) / per_sample  # samples that would fit
    fewer = (f"store fewer samples with --every {model.output.every * int(-(-samples // room))}"
             f" (output.every in the file; Poincaré sections stay exact), "
             if room >= 2 else "")
    raise click.ClickException(
        f"the results file would take about {_human(size)} ({samples:,} samples), more than "
        f"{what}: {fewer}shorten --t-end, or raise --max-size")


def _resumed_model(path, model_file, t_end, dt, tolerance, every, method, output):
    """The model of the run in ``path``, to continue, and what it left (a Resumable)."""
    from mbsim.model.loader import load_model
    from mbsim.results import layout
    from mbsim.results.resume import Resumable
    from mbsim.solver.base import step_count

    if model_file is not None or output is not None:
        raise click.UsageError("--resume continues the file in place, with the model stored in "
                               "it: give no MODEL.yaml and no -o")
    for name, value in (("--dt", dt), ("--tolerance", tolerance), ("--every", every)):
        if value is not None:
            raise click.UsageError(f"{name} cannot change on --resume: the run continues with "
                                   "the settings stored in the file")
    if method != "hwp":
        raise click.UsageError("--resume continues HWP runs (the file says which method)")
    source = Resumable(path)
    st = source.settings
    model = load_model(source.model_path or path, text=source.model_text)
    model = model.with_simulation(t_start=st["t_start"], t_end=st["t_end"], dt=st["dt"],
                                  tolerance=st["tolerance"],
                                  max_iterations=int(st["max_iterations"]))
    model = model.with_output(every=int(st["every"]))
    if t_end is not None:
        if t_end < source.t_reached:
            source.close()
            raise click.BadParameter(f"the run already reached t = {source.t_reached:g} s",
                                     param_hint="--t-end")
        n, last = step_count(st["t_start"], st["t_end"], st["dt"])
        if source.status == layout.STATUS_COMPLETE and abs(last - st["dt"]) > 1e-9 * st["dt"]:
            source.close()
            raise click.BadParameter("this run ended with a shorter last step (t_end is not a "
                                     "whole number of steps), so it cannot be extended; run "
                                     "the model again with the new --t-end",
                                     param_hint="--t-end")
        model = model.with_simulation(t_end=t_end)
        for problem in _check_settings(model.simulation):
            source.close()
            raise click.BadParameter(problem, param_hint="--t-end")
    elif source.status == layout.STATUS_COMPLETE:
        source.close()
        raise click.UsageError(f"{path} is complete (t_end = {st['t_end']:g} s): give a later "
                               "--t-end to extend it")
    return model, source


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
        if c.get("pivoted_steps"):
            lines.append(f"{c['pivoted_steps']:,} steps were solved again with the pivoting "
                         f"dense LU after the tree elimination broke down on them")
        if c.get("roundoff_steps"):
            lines.append(f"warning: {c['roundoff_steps']:,} steps stopped at the attainable "
                         f"accuracy (float64 round-off times the step's conditioning) before "
                         f"reaching tolerance {model.simulation.tolerance:g}; their residuals "
                         f"are converged. Below about 1e-14, or with extreme mass or length "
                         f"ratios, this is expected; a looser --tolerance silences it")
    else:
        lines.append(f"integrator steps {steps:,}; right-hand side evaluations "
                     f"{c.get('nfev', 0):,}")
    simulated = summary.simulated
    frac = summary.wall_time / simulated if simulated > 0 else float("nan")
    lines.append(f"wall time {summary.wall_time:.3g} s ({frac:.3g} of real time), after "
                 f"{summary.prepare_time:.2g} s loading the kernels")
    change = (f"fractional energy change {summary.energy_change:.3g}"
              if summary.energy_reference > 0 else
              f"energy change {summary.energy_change:.3g} J (E(0) = 0: at rest hanging along "
              f"gravity, so no fractional change)")
    lines.append(f"{change}; largest constraint violation {summary.max_violation:.3g} m")
    for name, count in sections.items():
        lines.append(f"section {name}: {count} points")
    return lines


@click.command(short_help="Simulate a mechanism file into an HDF5 results file.")
@click.argument("model_file", metavar="MODEL.yaml", type=click.Path(dir_okay=False),
                required=False)
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Results file to write. Default: <model name>.h5 in the current folder.")
@click.option("--t-end", type=float, help="End time (s). Default: simulation.t_end.")
@click.option("--dt", type=click.FloatRange(min=0, min_open=True),
              help="Time step (s). Default: simulation.dt.")
@click.option("--tolerance", type=click.FloatRange(min=0, min_open=True),
              help="Relative Newton tolerance. Default: simulation.tolerance.")
@click.option("--every", type=click.IntRange(min=1, max=10 ** 12),
              help="Keep every k-th step in the file (1 to 1e12). Default: output.every.")
@click.option("--method", type=click.Choice(METHODS), default="hwp", show_default=True,
              help="hwp: Hamilton's weak principle in maximum coordinates. reference: the "
                   "minimum-coordinate ODE of the chain, by scipy (open chains and trees).")
@click.option("--rtol", type=click.FloatRange(min=0, min_open=True), default=1e-12,
              show_default=True, help="Relative tolerance of --method reference.")
@click.option("--integrator", type=click.Choice(INTEGRATORS), default="DOP853",
              show_default=True, help="scipy integrator of --method reference.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary.")
@click.option("--force", is_flag=True, help="Overwrite an existing results file.")
@click.option("--max-size", default=DEFAULT_MAX_SIZE, show_default=True, callback=_parse_size,
              help="Refuse to start a run whose results file would be larger than this "
                   "(e.g. 500MB, 20GB), or larger than the free disk space.")
@click.option("--resume", "resume_file", type=click.Path(dir_okay=False), metavar="RESULTS.h5",
              help="Continue an interrupted or killed run in RESULTS.h5 to its t_end (or a new "
                   "--t-end), with the model and settings stored in the file.")
def command(model_file, output, t_end, dt, tolerance, every, method, rtol, integrator, quiet,
            force, max_size, resume_file):
    """Simulate MODEL.yaml and write every stored step to an HDF5 results file.

    \b
    Examples:
      mbsim run models/double_pendulum.yaml
      mbsim run models/double_pendulum.yaml -o dp.h5 --t-end 50 --dt 0.005
      mbsim run models/double_pendulum_chaotic.yaml --every 100 --t-end 50000
      mbsim run models/double_pendulum.yaml --method reference --rtol 1e-12 -o ode.h5
      mbsim run --resume dp.h5                 # continue an interrupted or killed run
      mbsim run --resume dp.h5 --t-end 1000    # ... or extend a finished one

    The file holds time series of every body and joint, the energy, the solver's counters
    and the Poincaré sections of the model (located inside the steps, so they are exact
    whatever --every is). Ctrl-C stops at the end of the current chunk and leaves a
    readable file marked 'interrupted'.
    """
    from mbsim.errors import MbsimError
    from mbsim.model.loader import load_model

    source = None
    try:
        if resume_file is not None:
            model, source = _resumed_model(resume_file, model_file, t_end, dt, tolerance,
                                           every, method, output)
            out = resume_file
        else:
            if model_file is None:
                raise click.UsageError("give a MODEL.yaml to run, or --resume RESULTS.h5")
            model = load_model(model_file)
            out = output or f"{model.name}.h5"
            for warning in model.warnings:
                click.echo(warning.format(), err=True)
    except MbsimError as exc:
        raise click.ClickException(exc.format()) from None
    if source is None:
        changes = {k: v for k, v in dict(t_end=t_end, dt=dt, tolerance=tolerance).items()
                   if v is not None}
        if changes:
            model = model.with_simulation(**changes)
        if every is not None:
            model = model.with_output(every=every)
        for problem in _check_settings(model.simulation):
            raise click.BadParameter(problem, param_hint="--t-end/--dt")
        if os.path.exists(out) and not force:
            raise click.ClickException(f"{out} exists: choose another -o or pass --force to "
                                       "overwrite it")
    out_dir = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(out_dir) or not os.access(out_dir, os.W_OK):
        raise click.ClickException(f"{out}: cannot write in {out_dir} (no such folder or no "
                                   "permission): choose another -o")
    _guard_size(model, out_dir, max_size)

    from mbsim.results import layout
    from mbsim.results.writer import ResultsWriter
    from mbsim.solver.driver import INTERRUPTED, checkpoint, make_marcher, simulate

    # the reference method's options, also recorded in the file's attributes
    options = {"rtol": rtol, "integrator": integrator} if method == "reference" else {}
    try:
        marcher = make_marcher(model, method, **options)
    except MbsimError as exc:
        raise click.ClickException(exc.format()) from None
    template = checkpoint(marcher, 0, 0.0, 0.0)
    # a resumed run writes a new file beside the old one and replaces it at the end, so
    # the old file stays whole until the new one is
    target = out + ".resuming" if source is not None else out
    sim = model.simulation
    progress = _Progress(sim.t_start, sim.t_end, sim.dt,
                         enabled=not quiet and sys.stderr.isatty())
    stop = {"signal": None}

    def _on_signal(signum, _frame):
        stop["signal"] = signum

    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with ResultsWriter(target, model, method=method, settings=options,
                           checkpoint=template, copy_from=source) as writer:
            summary = simulate(model, writer, marcher=marcher, progress=progress,
                               should_stop=lambda: stop["signal"] is not None,
                               resume=None if source is None else source.checkpoint)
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
        if source is not None:
            source.close()
            if os.path.exists(target):
                os.replace(target, out)
    if not quiet:
        for line in _summary_lines(summary, model, out, writer.section_counts):
            click.echo(line)
    if status == layout.STATUS_FAILED:
        raise click.ClickException(f"run failed: {st.message} — try: {st.remedy}. The "
                                   f"results up to t = {summary.t_reached:.6g} s are in {out}.")
    if status == layout.STATUS_INTERRUPTED:
        click.echo(f"interrupted at t = {summary.t_reached:.6g} s; the results so far are in "
                   f"{out}; continue with: mbsim run --resume {out}", err=True)
        sys.exit(130 if stop["signal"] == signal.SIGINT else 143)
