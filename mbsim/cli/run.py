"""``mbsim run``: simulate a mechanism file into an HDF5 results file."""
from __future__ import annotations

import os
import signal
import sys
import time

import click

from mbsim.cli import options as opts  # "options" is the reference method's dict below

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
    if not m or unit not in _SIZE_UNITS or not 0 < float(m.group(1)) < float("inf"):
        raise click.BadParameter(f"{value!r} is not a size: use e.g. 500MB, 4GB, 2GiB",
                                 ctx=ctx, param=param)
    return float(m.group(1)) * _SIZE_UNITS[unit]


def _human(nbytes: float) -> str:
    for unit, f in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= f:
            return f"{nbytes / f:.3g} {unit}"
    return f"{nbytes:.0f} B"


FILE_OVERHEAD = 5e5  # bytes: superblock, root attributes (the model text), free space
DATASET_OVERHEAD = 2e3  # bytes per dataset: object header, attributes, chunk index


def estimated_size(model) -> tuple[float, int, float]:
    """An upper estimate of the results file of ``model``: (bytes, samples, bytes/sample).

    Counts every dataset the writer creates: the time series (their HDF5 chunks rounded
    up, as stored), each dataset's own metadata, and a first chunk for each section
    dataset. Section crossings are not known before the run: ``mbsim run`` enforces
    --max-size while writing and stops the run there if they outgrow it.
    """
    from mbsim.results.writer import SECTION_ROWS_PER_CHUNK, expected_samples, rows_per_chunk

    samples = expected_samples(model)
    # bytes per row of each time series: time, 2 (N,2) per body, 4 per joint, 3 energies,
    # 2 solver counters
    rows = [8] + [16, 16] * len(model.bodies) + [8] * (4 * len(model.joints)) + [8] * 5
    per_sample = 1.1 * sum(rows)
    chunk = rows_per_chunk(samples)
    rounding = (-samples % chunk) * sum(rows)  # the last chunk of each series is whole
    section_datasets = sum(1 + 2 * len(s.record) for s in model.sections)
    section_rows = rows_per_chunk(samples, SECTION_ROWS_PER_CHUNK)
    overhead = (FILE_OVERHEAD + rounding + (len(rows) + section_datasets) * DATASET_OVERHEAD
                + section_datasets * section_rows * 8)
    return overhead + samples * per_sample, samples, per_sample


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


def _guard_size(model, out_dir: str, max_size: float) -> None:
    """Refuse a run whose results would not fit under --max-size or on the disk."""
    import shutil

    size, samples, per_sample = estimated_size(model)
    free = shutil.disk_usage(out_dir).free
    limit, what = (max_size, f"--max-size {_human(max_size)}") if max_size <= free else \
        (free, f"the free disk space ({_human(free)})")
    if size <= limit:
        return
    room = (0.9 * limit - (size - samples * per_sample)) / per_sample  # samples that fit
    fewer = (f"store fewer samples with --every {model.output.every * int(-(-samples // room))}"
             f" (output.every in the file; Poincaré sections stay exact), "
             if room >= 2 else "")
    raise click.ClickException(
        f"the results file would take about {_human(size)} ({samples:,} samples), more than "
        f"{what}: {fewer}shorten --t-end, or raise --max-size")


def _resumed_model(path, model_file, t_end, dt, tolerance, every, method, output):
    """The model of the run in ``path``, to continue, and what it left (a Resumable)."""
    from mbsim.results import layout
    from mbsim.results.resume import Resumable
    from mbsim.solver.base import step_count
    from mbsim.solver.driver import checkpoint, make_marcher

    if model_file is not None or output is not None:
        raise click.UsageError("--resume continues the file in place, with the model stored in "
                               "it: give no MODEL.yaml and no -o")
    for name, value in (("--dt", dt), ("--tolerance", tolerance), ("--every", every)):
        if value is not None:
            raise click.UsageError(f"{name} cannot change on --resume: the run continues with "
                                   "the settings stored in the file")
    if method != "hwp":
        raise click.UsageError("--resume continues HWP runs (the file says which method)")
    source = Resumable(path)  # checks the file, its model and settings against their digest
    st = source.settings
    model = source.model.with_simulation(t_start=st["t_start"], t_end=st["t_end"],
                                         dt=st["dt"], tolerance=st["tolerance"],
                                         max_iterations=int(st["max_iterations"]))
    model = model.with_output(every=int(st["every"]))
    source.choose(checkpoint(make_marcher(model, "hwp"), 0, 0.0, 0.0))  # ... each slot
    if t_end is None and st["t_end"] < source.t_reached:
        source.close()
        raise click.ClickException(f"{path}: @t_end ({st['t_end']:g} s) is before the "
                                   f"checkpoint (t = {source.t_reached:g} s): the file was "
                                   "altered; it is left as it is")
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
    elif source.status == layout.STATUS_COMPLETE:
        source.close()
        raise click.UsageError(f"{path} is complete (t_end = {st['t_end']:g} s): give a later "
                               "--t-end to extend it")
    return model, source


def _hold_write_lock(path: str) -> None:
    """Take the write lock of the results file ``path`` until the command ends (released
    by click when its context closes, also on errors), or exit 1 naming who holds it."""
    from mbsim.errors import MbsimError
    from mbsim.results.lock import WriteLock

    lock = WriteLock(path)
    try:
        lock.acquire()
    except MbsimError as exc:
        raise click.ClickException(exc.format()) from None
    click.get_current_context().call_on_close(lock.release)


def _summary_lines(summary, model, out: str, sections: dict) -> list[str]:
    c = summary.counters
    steps = c.get("steps", 0)
    lines = [f"wrote {out}: {summary.samples} samples, t = {model.simulation.t_start:g} … "
             f"{summary.t_reached:.6g} s, method {summary.method}"]
    if summary.method == "hwp":
        mean = c.get("iterations", 0) / steps if steps else 0.0
        retried = c.get("substepped_steps") or c.get("pivoted_steps")
        lines.append(f"steps {steps:,}; Newton iterations mean {mean:.2f} per step"
                     f"{' (including retries and sub-steps)' if retried else ''}, max "
                     f"{c.get('max_iterations', 0)} in one solve; Jacobians "
                     f"{c.get('jacobians', 0):,}")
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
    pace = (f"{summary.wall_time / simulated:.3g} of real time" if simulated > 0 else
            "no step completed")
    lines.append(f"wall time {summary.wall_time:.3g} s ({pace}), after "
                 f"{summary.prepare_time:.2g} s loading the kernels")
    change = (f"fractional energy change {summary.energy_change:.3g}"
              if summary.energy_reference > 0 else
              f"energy change {summary.energy_change:.3g} J (E(0) = 0: at rest hanging along "
              f"gravity, so no fractional change)")
    lines.append(f"{change}; largest constraint violation {summary.max_violation:.3g} m")
    for name, count in sections.items():
        lines.append(f"section {name}: {count} points")
    return lines


# More than this fraction of steps retried in sub-steps is warned about: a retry now and then
# (a close pass through an awkward configuration) is harmless, but when one step in a
# hundred needs one, Newton from the predictor is failing routinely, the mark of a dt
# longer than the motion's time scale (and of a run slower than at a shorter dt).
SUBSTEP_FRACTION = 0.01


def _run_warnings(summary, model, out: str) -> list:
    """``warning:`` rows (Problems) when what the HWP run measured says dt was too long.

    The largest turn of a joint in one step (the compiled loop's C_MAXTURN) above
    :data:`mbsim.model.timescale.MAX_TURN_PER_STEP`, and sub-stepping in more than
    SUBSTEP_FRACTION of the steps. Each gives the measured number and a dt to try.
    """
    from mbsim.errors import Problem
    from mbsim.model.timescale import MAX_TURN_PER_STEP, nice_dt

    if summary.method != "hwp":
        return []
    c = summary.counters
    dt = model.simulation.dt
    file = model.source_path or out
    found = []  # (message, the dt it suggests)
    turn = c.get("max_turn", 0.0)
    if turn > MAX_TURN_PER_STEP:
        joint = model.joints[c.get("max_turn_joint", 0)].name
        found.append((f"warning: joint '{joint}' turned {turn:.3g} rad in one step of dt = "
                      f"{dt:g} s (the most in the run); above {MAX_TURN_PER_STEP:g} rad per "
                      f"step the steps cannot follow the motion although energy and rod "
                      f"lengths stay exact", dt * MAX_TURN_PER_STEP / turn))
    steps, retried = c.get("steps", 0), c.get("substepped_steps", 0)
    if steps and retried > SUBSTEP_FRACTION * steps:
        each = c.get("substeps", 0) / retried
        found.append((f"warning: {retried:,} of {steps:,} steps ({100 * retried / steps:.2g}%) "
                      f"did not converge at dt = {dt:g} s and were retried in {each:.3g} "
                      f"sub-steps each on average: the motion is faster than dt resolves",
                      dt / each))
    if not found:
        return []
    # one suggestion for all: the shortest dt any of them asks for
    hint = f"run again with --dt {nice_dt(min(d for _m, d in found)):g} or shorter"
    rows = [Problem(message, hint, file=file) for message, _d in found]
    return rows


@click.command(short_help="Simulate a mechanism file into an HDF5 results file.")
@click.argument("model_file", metavar="MODEL.yaml", type=click.Path(dir_okay=False),
                required=False)
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Results file to write. Default: <model name>.h5 in the current folder.")
@click.option("--t-end", type=opts.FINITE, help="End time (s). Default: simulation.t_end.")
@click.option("--dt", type=opts.POSITIVE,
              help="Time step (s). Default: simulation.dt.")
@click.option("--tolerance", type=opts.POSITIVE,
              help="Relative Newton tolerance. Default: simulation.tolerance.")
@click.option("--every", type=opts.count(1),
              help="Keep every k-th step in the file. Default: output.every.")
@click.option("--method", type=click.Choice(METHODS), default="hwp", show_default=True,
              help="hwp: Hamilton's weak principle in maximum coordinates. reference: the "
                   "minimum-coordinate ODE of the chain, by scipy (open chains and trees).")
@click.option("--rtol", type=opts.RTOL, default=1e-12,
              show_default=True, help="Relative tolerance of --method reference.")
@click.option("--integrator", type=click.Choice(INTEGRATORS), default="DOP853",
              show_default=True, help="scipy integrator of --method reference.")
@click.option("-q", "--quiet", is_flag=True,
              help="No progress bar and no summary (warnings still go to stderr).")
@opts.force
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
            _hold_write_lock(resume_file)  # before reading it: a live run is refused here
            model, source = _resumed_model(resume_file, model_file, t_end, dt, tolerance,
                                           every, method, output)
            out = resume_file
        else:
            if model_file is None:
                raise click.UsageError("give a MODEL.yaml to run, or --resume RESULTS.h5")
            model = load_model(model_file)
            out = f"{model.name}.h5" if output is None else output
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
        opts.check_outputs([(out, "-o")], [model_file], force)
        opts.check_results_path(out)
        if method == "hwp":  # the reference ODE adapts its own steps; dt only samples it
            from mbsim.model.timescale import dt_warnings

            for warning in dt_warnings(model, dt_from="--dt" if dt is not None else None):
                click.echo(warning.format(), err=True)
    out_dir = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(out_dir) or not os.access(out_dir, os.W_OK):
        raise click.ClickException(f"{out}: cannot write in {out_dir} (no such folder or no "
                                   "permission): choose another -o")
    _guard_size(model, out_dir, max_size)
    if source is None:
        _hold_write_lock(out)  # for the whole run, the finish included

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
    if source is not None and os.path.exists(target):
        # we hold the lock, so no run is writing it: a resume killed before its end left it
        os.remove(target)
        click.echo(f"note: removed {target}, left by a resume that did not finish (no run "
                   "holds the file)", err=True)
    sim = model.simulation
    progress = _Progress(sim.t_start, sim.t_end, sim.dt,
                         enabled=not quiet and sys.stderr.isatty())
    stop = {"signal": None}

    def _on_signal(signum, _frame):
        stop["signal"] = signum

    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    finished = False
    try:
        with ResultsWriter(target, model, method=method, settings=options,
                           checkpoint=template, copy_from=source,
                           max_bytes=max_size) as writer:
            summary = simulate(model, writer, marcher=marcher, progress=progress,
                               should_stop=lambda: stop["signal"] is not None or
                               writer.over_limit,
                               resume=None if source is None else source.checkpoint)
            st = summary.status
            if writer.over_limit:  # the file holds the chunks up to the one that did not fit
                summary.samples, summary.t_reached = writer.n, writer.t_written
                message = (f"stopped at t = {writer.t_written:.6g} s: the next chunk would have "
                           f"grown the file ({_human(writer.size)}) past --max-size "
                           f"{_human(max_size)} (the Poincaré sections, which cannot be "
                           f"estimated before the run, crossed often)")
                st = type(st)("failed", "max-size", message, "raise --max-size, or record "
                              "fewer sections or a shorter --t-end")
                status = layout.STATUS_FAILED
            elif st.state == "finished":
                status, message = layout.STATUS_COMPLETE, "run complete"
            elif st.state == INTERRUPTED:
                status = layout.STATUS_INTERRUPTED
                message = f"{st.message} by signal {stop['signal']}"
            else:
                status, message = layout.STATUS_FAILED, f"{st.message} ({st.remedy})"
            writer.finish(status, message, summary.as_dict())
        finished = True
    except OSError as exc:
        raise click.ClickException(f"{target}: cannot write the results file ({exc})") \
            from None
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        progress.close()
        if source is not None:
            source.close()
            # the old file is replaced only by a finished one; else it stays as it was
            if finished:
                os.replace(target, out)
            elif os.path.exists(target):
                os.remove(target)
    if not quiet:
        for line in _summary_lines(summary, model, out, writer.section_counts):
            click.echo(line)
    for warning in _run_warnings(summary, model, out):  # on stderr, even with -q
        click.echo(warning.format(), err=True)
    if status == layout.STATUS_FAILED:
        raise click.ClickException(f"run failed: {st.message} — try: {st.remedy}. The "
                                   f"results up to t = {summary.t_reached:.6g} s are in {out}.")
    if status == layout.STATUS_INTERRUPTED:
        click.echo(f"interrupted at t = {summary.t_reached:.6g} s; the results so far are in "
                   f"{out}; continue with: mbsim run --resume {out}", err=True)
        sys.exit(130 if stop["signal"] == signal.SIGINT else 143)
