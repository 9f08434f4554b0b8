"""``mbsim sweep``: run a sweep file's members into one HDF5 file of records over its axes."""
from __future__ import annotations

import contextlib
import signal
import sys
import time

import click

from mbsim.cli import options as opts


def _progress(out, n_total: int, t0: float, done: int, first: int, final=False) -> None:
    rate = (done - first) / max(time.perf_counter() - t0, 1e-9)
    eta = (n_total - done) / rate if rate > 0 else float("inf")
    text = (f"members {done:,}/{n_total:,} ({100 * done / max(n_total, 1):.0f} %)  "
            f"{rate:,.0f} members/s  ETA {eta:,.0f} s" if not final else
            f"members {done:,}/{n_total:,} in {time.perf_counter() - t0:.1f} s "
            f"({rate:,.0f} members/s)")
    if out.isatty():
        out.write("\r" + text.ljust(78) + ("\n" if final else ""))
    else:
        out.write(text + "\n")
    out.flush()


@click.command("sweep")
@click.argument("sweep_file", required=False, type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Results file to write (default: the sweep's name + .h5).")
@opts.force
@click.option("--resume", "resume", type=click.Path(dir_okay=False),
              help="Continue the interrupted or killed sweep of this results file: only its "
                   "missing chunks are run (its embedded sweep and model are used).")
@click.option("--scheduler", envvar="DASK_SCHEDULER_ADDRESS", default=None,
              help="Run on this existing Dask scheduler (tcp://HOST:PORT; default: "
                   "$DASK_SCHEDULER_ADDRESS, else a local cluster of one worker per core).")
@click.option("--workers", type=opts.count(1, 1024), default=None,
              help="Worker processes of the local cluster (default: one per core).")
@click.option("--serial", is_flag=True,
              help="Run every chunk in this process, one after the other (no Dask), its "
                   "members over the cores by numba's threads.")
@click.option("--chunk", type=opts.count(1, 1_000_000), default=None,
              help="Members per chunk (default: the sweep file's, else about 16 chunks per "
                   "worker, at most 2000).")
@click.option("--max-members", type=opts.count(1, 10 ** 12), default=None,
              help="Allow sweeps of up to this many members (default 1,000,000).")
@click.option("--member", "member", default=None, metavar="INDEX",
              help="Write member INDEX's own mechanism file (to -o, default "
                   "NAME-member-INDEX.yaml) instead of running the sweep: `mbsim run` of it "
                   "marches exactly as the sweep does. INDEX: the member's number (C order "
                   "over the grid), or one index per axis, comma-separated (3,17).")
@click.option("-q", "--quiet", is_flag=True, help="No progress line.")
@opts.reports_errors
def command(sweep_file, output, force, resume, scheduler, workers, serial, chunk,
            max_members, member, quiet):
    """Run the members of SWEEP_FILE (a base model, the keys varied, the records kept).

    Each member is the base model with its values set, marched exactly as `mbsim run` would
    march it; the records of each are written as arrays over the sweep's axes (xarray:
    `xarray.open_dataset(FILE, engine="h5netcdf")`). Draw one with `mbsim map FILE
    RECORD`. A sweep stopped by Ctrl-C or killed continues with `mbsim sweep --resume FILE`.
    """
    from mbsim.errors import MbsimError, Problem
    from mbsim.model import sweep as msweep
    from mbsim.results import sweep as rsweep
    from mbsim.solver import dispatch
    from mbsim.solver.sweep import Stopped, record_arrays

    limit = max_members or msweep.MAX_MEMBERS
    old = None
    if resume:
        if sweep_file:
            raise click.UsageError("give either SWEEP_FILE or --resume RESULTS, not both")
        old = rsweep.SweepFile(resume)
        a = old.attrs
        sw = msweep.load_sweep(a["sweep_path"], text=a["sweep"], model_text=a["model"],
                               model_file=a["model_path"], max_members=max(limit, int(a["members"])))
        if sw.digest() != a["digest"]:
            raise MbsimError(Problem("the file's sweep does not match its digest",
                                     "start the sweep afresh", file=resume))
        chunk = int(a["chunk"])
        path = resume
        status = a["status"]
        if status == rsweep.STATUS_COMPLETE and old.done().all():
            old.close()
            click.echo(f"{path}: the sweep is complete; nothing to do", err=True)
            return
    else:
        if not sweep_file:
            raise click.UsageError("give a sweep file (or --resume RESULTS)")
        sw = msweep.load_sweep(sweep_file, max_members=limit)
        if member is not None:
            return _export(sw, member, output, force, sweep_file)
        path = output or f"{sw.name}.h5"
        opts.check_outputs([(path, "-o")], inputs=[sweep_file, sw.model_file], force=force)
    n_workers = 1 if serial else (workers or dispatch.cores())
    chunk = chunk or sw.chunk or dispatch.default_chunk(sw.n_members, n_workers)
    from mbsim.results.lock import WriteLock

    lock = WriteLock(path)
    lock.acquire()
    stop = {"signal": None}

    def _on_signal(signum, _frame):  # a flag, polled between compiled calls: no
        stop["signal"] = signum  # exception is ever raised inside one

    previous: dict = {}
    writer = rsweep.SweepWriter(path, sw, chunk, record_arrays(sw))
    try:
        writer.open(done_from=old)
        if old is not None:
            old.close()
            old = None
        todo = [k for k, d in enumerate(writer.done()) if not d]
        spec = dispatch.spec_of(sw, chunk, limit)
        n_done = sw.n_members - sum(spec.indices(k).size for k in todo)
        first = n_done
        t0 = time.perf_counter()
        out = sys.stderr
        if not quiet:
            where = ("this process" if serial else scheduler or
                     f"a local Dask cluster of {n_workers} workers")
            out.write(f"{sw.name}: {sw.n_members:,} members in {writer.n_chunks} chunks of "
                      f"{chunk} ({len(todo)} to run) on {where}\n")
        last = 0.0
        steps = 0
        counts = {}
        previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)
                    if signal.getsignal(s) != signal.SIG_IGN}
        stopping = (lambda: stop["signal"] is not None)
        ctx = dispatch.DaskRunner(scheduler, workers) if not serial else contextlib.nullcontext()
        with ctx as dask_runner:
            results = (dispatch.run_serial(spec, todo, stopping) if serial
                       else dask_runner.run(spec, todo, stopping))
            for k, result in results:
                writer.write(k, result)
                n_done += result.index.size
                steps += result.steps
                for s in result.status:
                    counts[int(s)] = counts.get(int(s), 0) + 1
                now = time.perf_counter()
                if not quiet and now - last > (0.5 if out.isatty() else 5.0):
                    _progress(out, sw.n_members, t0, n_done, first)
                    last = now
        wall = time.perf_counter() - t0
        if not quiet:
            _progress(out, sw.n_members, t0, n_done, first, final=True)
        writer.finish(rsweep.STATUS_COMPLETE, "", {"wall_time": wall, "member_steps": steps})
    except (KeyboardInterrupt, Stopped):
        name = signal.Signals(stop["signal"]).name if stop["signal"] else "SIGINT"
        writer.finish(rsweep.STATUS_INTERRUPTED, f"sweep interrupted by {name}; continue it "
                      f"with `mbsim sweep --resume {path}`")
        sys.stderr.write(f"\nmbsim sweep: interrupted by {name}; the chunks done are in "
                         f"{path}: continue with `mbsim sweep --resume {path}`\n")
        sys.exit(143 if stop["signal"] == signal.SIGTERM else 130)
    except Exception as exc:
        writer.finish(rsweep.STATUS_FAILED, f"sweep failed: {type(exc).__name__}: {exc}; "
                      f"continue it with `mbsim sweep --resume {path}`")
        raise
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        lock.release()
    from mbsim.solver.sweep import FAILED, INVALID, STATUS_NAMES

    summary = ", ".join(f"{counts[c]:,} {STATUS_NAMES[c]}" for c in sorted(counts))
    click.echo(f"{path}: {summary or 'nothing run'}")
    if counts.get(FAILED) or counts.get(INVALID):
        click.echo(f"  members that failed or are invalid: `mbsim info {path}` lists them",
                   err=True)


def _export(sw, member: str, output, force, sweep_file) -> None:
    """``--member``: member INDEX's mechanism file."""
    import numpy as np

    parts = [p.strip() for p in member.split(",")]
    try:
        idx = [int(p) for p in parts]
    except ValueError:
        raise click.BadParameter(f"{member!r}: give a member's number or one index per axis "
                                 "(3,17)", param_hint="--member") from None
    if len(idx) == 1:
        k = idx[0]
    elif len(idx) == len(sw.shape):
        if any(not 0 <= i < n for i, n in zip(idx, sw.shape)):
            raise click.BadParameter(f"{member}: the axes have {sw.shape} values",
                                     param_hint="--member")
        k = int(np.ravel_multi_index(idx, sw.shape))
    else:
        raise click.BadParameter(f"{member}: the sweep has {len(sw.shape)} axes",
                                 param_hint="--member")
    if not 0 <= k < sw.n_members:
        raise click.BadParameter(f"{k}: the sweep has {sw.n_members:,} members (0 … "
                                 f"{sw.n_members - 1:,})", param_hint="--member")
    path = output or f"{sw.name}-member-{k}.yaml"
    opts.check_outputs([(path, "-o")], inputs=[sweep_file, sw.model_file], force=force)
    sw.member_model(k)  # an invalid member is refused here, with its problems
    values = ", ".join(f"{'.'.join(map(str, p))} = {v!r}" for p, v in sw.member_values(k))
    text = (f"# member {k} of the sweep {sw.name} ({sw.file}): {values}\n"
            f"# its values are written as plain SI numbers\n" + sw.member_file_text(k))
    with opts.replacing(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
    click.echo(f"wrote {path}: member {k} ({values})")
