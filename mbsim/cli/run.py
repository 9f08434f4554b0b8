"""``mbsim run``: simulate a mechanism file into an HDF5 results file."""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time

import click

from mbsim.cli import options as opts  # "options" is the scheme's options dict below
from mbsim.schemes import registry
from mbsim.schemes.base import SchemeOptionError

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
    from mbsim.results.layout import stacked_for
    from mbsim.results.writer import SECTION_ROWS_PER_CHUNK, expected_samples, rows_per_chunk

    samples = expected_samples(model)
    # bytes per row of each time series: time, 2 (N,2) per body, 4 per joint, 3 energies,
    # 2 solver counters
    rows = [8] + [16, 16] * len(model.bodies) + [8] * (4 * len(model.joints)) + [8] * 5
    per_sample = 1.1 * sum(rows)
    chunk = rows_per_chunk(samples)
    rounding = (-samples % chunk) * sum(rows)  # the last chunk of each series is whole
    section_rows = rows_per_chunk(samples, SECTION_ROWS_PER_CHUNK)
    section_bytes = sum(8 * (1 + 2 * len(s.record)) for s in model.sections) * section_rows
    if stacked_for(len(model.bodies), len(model.joints)):
        # format 2: a dataset per element type and quantity (and per section quantity), and
        # chunks no longer than the run (a short run's are whole: no rounding)
        datasets = 16 + 8 * len(model.drives) + 8 * len(model.sections)
        rounding = rounding if samples > chunk else 0
    else:
        datasets = len(rows) + sum(1 + 2 * len(s.record) for s in model.sections)
    overhead = FILE_OVERHEAD + rounding + datasets * DATASET_OVERHEAD + section_bytes
    return overhead + samples * per_sample, samples, per_sample


class _SchemeChoice(click.Choice):
    """``--method``: the registry's names, read when the option is parsed (so a scheme
    registered after this module was imported is a choice too)."""

    def __init__(self):
        super().__init__(registry.names())

    @property
    def choices(self):
        return registry.names()

    @choices.setter
    def choices(self, value):  # click.Choice.__init__ sets it
        pass


# how the command line reads each Option.kind (mbsim.schemes.base.KINDS)
_OPTION_TYPES = {"float": opts.FINITE, "positive": opts.POSITIVE, "rtol": opts.RTOL}


def _scheme_options(command):
    """One flag per option of the registered schemes (an option several take is one flag).

    Each defaults to None (not given): the scheme fills in its own default, and refuses an
    option it does not take (mbsim.schemes.base.Scheme.check_options).
    """
    flags: dict = {}
    for sc in registry.schemes():
        for o in sc.options:
            flags.setdefault(o.name, (o, []))[1].append(sc)
    for name, (o, owners) in reversed(list(flags.items())):
        kind = click.Choice(o.choices) if o.kind == "choice" else _OPTION_TYPES[o.kind]
        each = {sc.name: next(x for x in sc.options if x.name == name).describe_default()
                for sc in owners}
        default = (next(iter(each.values())) if len(set(each.values())) == 1 else
                   ", ".join(f"{k} {v}" for k, v in each.items()))
        command = click.option(
            f"--{name.replace('_', '-')}", name, type=kind, default=None,
            help=f"{o.help.rstrip('.')} (--method {' or '.join(each)}). "
                 f"Default: {default}.")(command)
    return command


def _method_help() -> str:
    return " ".join(f"{sc.name}: {sc.description}" for sc in registry.schemes())


# The first run after an install compiles the kernels; later ones load them from numba's
# on-disk cache in well under a second. Said only when loading has taken NOTICE_AFTER s.
NOTICE_AFTER = 1.0
COMPILING_NOTICE = ("compiling the numerical kernels to machine code (numba): once after an "
                    "install or upgrade, about 20-60 s; later runs load them from the cache")


class _Progress:
    """A one-line progress bar on a terminal: simulated time, steps/s, ETA. Silent otherwise.

    ``loud`` (not ``--quiet``) lets :meth:`preparing` say what a slow first start is doing,
    on a terminal or not."""

    def __init__(self, t_start: float, t_end: float, dt: float, enabled: bool,
                 loud: bool = True):
        self.t0, self.t1, self.dt = t_start, t_end, dt
        self.enabled = enabled
        self.loud = loud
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

    @contextlib.contextmanager
    def preparing(self):
        """Around the kernels' loading: if it takes over a second (numba compiling them to
        machine code, once after an install or upgrade), say so on stderr, then how long."""
        start = time.perf_counter()
        said = threading.Event()

        def _say():
            said.set()
            click.echo(COMPILING_NOTICE, err=True)

        timer = threading.Timer(NOTICE_AFTER, _say)
        timer.daemon = True
        if self.loud:
            timer.start()
        try:
            yield
        finally:
            timer.cancel()
            if said.is_set():
                click.echo(f"compiled in {time.perf_counter() - start:.0f} s", err=True)
            self.start = time.perf_counter()  # the bar's steps/s count from the first step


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
    room = (0.9 * limit - (size - samples * per_sample)) / per_sample  # samples that fit
    fewer = (f"store fewer samples with --every {model.output.every * int(-(-samples // room))}"
             f" (output.every in the file; Poincaré sections stay exact), "
             if room >= 2 else "")
    raise click.ClickException(
        f"the results file would take about {_human(size)} ({samples:,} samples), more than "
        f"{what}: {fewer}shorten --t-end, or raise --max-size")


def _resumed_model(path, model_file, t_end, dt, tolerance, every, method, output, given):
    """The model of the run in ``path``, to continue, and what it left (a Resumable)."""
    from mbsim.results import layout
    from mbsim.results.resume import Resumable
    from mbsim.solver.base import step_count
    from mbsim.solver.driver import checkpoint

    if model_file is not None or output is not None:
        raise click.UsageError("--resume continues the file in place, with the model stored in "
                               "it: give no MODEL.yaml and no -o")
    for name, value in [("--dt", dt), ("--tolerance", tolerance), ("--every", every)] + [
            (f"--{k.replace('_', '-')}", v) for k, v in given.items()]:
        if value is not None:
            raise click.UsageError(f"{name} cannot change on --resume: the run continues with "
                                   "the settings stored in the file")
    source = Resumable(path)  # checks the file, its model and settings against their digest
    if method is not None and method != source.method:
        source.close()
        raise click.UsageError(f"--method {method}: the run in {path} is method "
                               f"{source.method}, and --resume continues it with that one")
    st = source.settings
    model = source.model.with_simulation(t_start=st["t_start"], t_end=st["t_end"],
                                         dt=st["dt"], tolerance=st["tolerance"],
                                         max_iterations=int(st["max_iterations"]))
    model = model.with_output(every=int(st["every"]))
    source.choose(checkpoint(source.scheme.marcher(model, **source.options), 0, 0.0, 0.0))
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
        for problem in _check_settings(model.simulation):
            source.close()
            raise click.BadParameter(problem, param_hint="--t-end")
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
    lines = [f"wrote {out}: {summary.samples} samples, t = {model.simulation.t_start:g} … "
             f"{summary.t_reached:.6g} s, method {summary.method}"]
    lines += summary.scheme.summary_lines(summary.counters, model)
    simulated = summary.simulated
    pace = (f"{summary.wall_time / simulated:.3g} of real time" if simulated > 0 else
            "no step completed")
    lines.append(f"wall time {summary.wall_time:.3g} s ({pace}), after "
                 f"{summary.prepare_time:.2g} s loading the kernels")
    worked = summary.dissipated != 0.0 or summary.input != 0.0
    what = ("energy balance drift (total − input + dissipated, over the larger of |E(0)| "
            f"and the work in or out; dissipated {summary.dissipated:.6g} J, input "
            f"{summary.input:.6g} J)" if worked else
            "energy change")
    change = (f"fractional {what} {summary.energy_change:.3g}"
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
@click.option("--t-end", type=opts.FINITE, help="End time (s). Default: simulation.t_end.")
@click.option("--dt", type=opts.POSITIVE,
              help="Time step (s). Default: simulation.dt.")
@click.option("--tolerance", type=opts.POSITIVE,
              help="Relative Newton tolerance. Default: simulation.tolerance.")
@click.option("--every", type=opts.count(1, 10 ** 12),
              help="Keep every k-th step in the file (1 to 1e12, as output.every). "
                   "Default: output.every.")
@click.option("--method", type=_SchemeChoice(), default=None,
              help=f"The time scheme. {_method_help()} Default: {registry.DEFAULT} (on "
                   "--resume: the file's).")
@_scheme_options
@click.option("-q", "--quiet", is_flag=True,
              help="No progress bar and no summary (warnings still go to stderr).")
@opts.force
@click.option("--max-size", default=DEFAULT_MAX_SIZE, show_default=True, callback=_parse_size,
              help="Refuse to start a run whose results file would be larger than this "
                   "(e.g. 500MB, 20GB), or larger than the free disk space.")
@click.option("--resume", "resume_file", type=click.Path(dir_okay=False), metavar="RESULTS.h5",
              help="Continue an interrupted or killed run in RESULTS.h5 to its t_end (or a new "
                   "--t-end), with the model and settings stored in the file.")
def command(model_file, output, t_end, dt, tolerance, every, method, quiet, force, max_size,
            resume_file, **scheme_options):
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
    given = {k: v for k, v in scheme_options.items() if v is not None}
    try:
        if resume_file is not None:
            _hold_write_lock(resume_file)  # before reading it: a live run is refused here
            model, source = _resumed_model(resume_file, model_file, t_end, dt, tolerance,
                                           every, method, output, given)
            out = resume_file
        else:
            if model_file is None:
                raise click.UsageError("give a MODEL.yaml to run, or --resume RESULTS.h5")
            model = load_model(model_file)
            out = f"{model.name}.h5" if output is None else output
            for warning in model.warnings:
                click.echo(warning.format(), err=True)
            if not quiet:
                from mbsim.model.semantics2 import describe_assembly

                for line in describe_assembly(model):
                    click.echo(f"closing the loop: {line}")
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
        scheme = registry.get(registry.DEFAULT if method is None else method)
        try:  # an option the scheme does not take is refused by name, never dropped
            options = scheme.check_options(given)
        except SchemeOptionError as exc:
            raise click.BadParameter(str(exc), param_hint=f"--{exc.option.replace('_', '-')}") \
                from None
        if scheme.fixed_step:  # an adaptive scheme chooses its own steps; dt only samples it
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
    from mbsim.solver.driver import INTERRUPTED, checkpoint, simulate

    if source is not None:
        scheme, options = source.scheme, source.options
    try:
        marcher = scheme.marcher(model, **options)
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
                         enabled=not quiet and sys.stderr.isatty(), loud=not quiet)
    stop = {"signal": None}

    def _on_signal(signum, _frame):
        stop["signal"] = signum

    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    finished = False
    try:
        with ResultsWriter(target, model, method=scheme, settings=options,
                           checkpoint=template, copy_from=source,
                           max_bytes=max_size) as writer:
            summary = simulate(model, writer, marcher=marcher, progress=progress,
                               preparing=progress.preparing,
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
    except (OSError, RuntimeError) as exc:  # h5py raises both for HDF5-level failures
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
    # on stderr, even with -q
    for warning in summary.scheme.run_warnings(summary, model, model.source_path or out):
        click.echo(warning.format(), err=True)
    if status == layout.STATUS_FAILED:
        raise click.ClickException(f"run failed: {st.message} — try: {st.remedy}. The "
                                   f"results up to t = {summary.t_reached:.6g} s are in {out}.")
    if status == layout.STATUS_INTERRUPTED:
        click.echo(f"interrupted at t = {summary.t_reached:.6g} s; the results so far are in "
                   f"{out}; continue with: mbsim run --resume {out}", err=True)
        sys.exit(130 if stop["signal"] == signal.SIGINT else 143)
