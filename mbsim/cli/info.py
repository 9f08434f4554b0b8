"""``mbsim info``: what a results file holds."""
from __future__ import annotations

import click

from mbsim.cli import options


@click.command(short_help="Describe a results file.")
@options.results_files
@click.option("--json", "as_json", is_flag=True,
              help="Print JSON instead of text. Default: text.")
@options.reports_errors
def command(files, as_json):
    """Describe results files: model, status, method, time step, span, sizes, sections.

    \b
    Examples:
      mbsim info dp.h5
      mbsim info dp.h5 ode.h5 --json

    A sweep's results file (mbsim sweep) is described by its sweep: base model, axes, records,
    members by status and the members that failed, with their messages.

    Long lists of bodies and joints are cut to their first names (--json lists them
    all). Reads only the file. A run marked running, failed or interrupted is described with a
    warning on stderr. Exits 1 when a file cannot be read.
    """
    import json

    from mbsim.results.sweep import is_sweep_file

    sweeps = [f for f in files if is_sweep_file(f)]
    for path in sweeps:
        facts = describe_sweep(path)
        if as_json:
            click.echo(json.dumps(facts, indent=2))
        else:
            _print_sweep(facts)
    files = [f for f in files if f not in sweeps]
    for res in (options.open_all(files) if files else []):
        with res:
            facts = describe(res)
        if as_json:
            click.echo(json.dumps(facts, indent=2))
            continue
        click.echo(f"{facts['file']}: model {facts['model']}")
        status = facts["status"] + (f" ({facts['message']})" if facts["message"] else "")
        click.echo(f"  status   {status}")
        told = [f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                for k, v in facts["options"].items()]
        # the scheme's order, unless it is one of its options (hwp's order)
        order = ([] if facts["order"] is None or "order" in facts["options"]
                 else [f"order {facts['order']:g}"])
        how = ", ".join(told + order)
        click.echo(f"  method   {facts['method']}{f' ({how})' if how else ''}, dt "
                   f"{facts['dt']:g} s, every {facts['every']} step(s)")
        if facts["samples"]:
            click.echo(f"  span     t = {facts['t_first']:.6g} … {facts['t_last']:.6g} s, "
                       f"{facts['samples']:,} samples; file {facts['bytes'] / 1e6:.3g} MB")
        else:
            click.echo("  span     no samples")
        click.echo(f"  bodies   {_names(facts['bodies'])}")
        click.echo(f"  joints   {_names(facts['joints'])}")
        for name, sec in facts["sections"].items():
            what = (f"every {sec['every']:g} s (phase {sec['phase']:g} s)" if "every" in sec
                    else f"{sec['joint']} = {sec['angle']:g} rad ({sec['direction']})")
            click.echo(f"  section  {name}: {what}, records {_names(sec['record'])}: "
                       f"{sec['points']} points")
        if not facts["sections"]:
            click.echo("  sections none")
        for name, d in facts["drives"].items():
            click.echo(f"  drive    {name}: work {d['work']:.6g} J put in by t = "
                       f"{facts['t_last']:.6g} s")
        if facts["input"] or facts["dissipated"]:
            click.echo(f"  energy   input {facts['input']:.6g} J, dissipated "
                       f"{facts['dissipated']:.6g} J by the last sample")


# Longer lists of names are summarised in the text (--json keeps them whole).
NAMES_SHOWN = 8


def _names(names: list) -> str:
    """``names`` joined, or the first few and '… and N more' (N of M) for a long list."""
    if len(names) <= NAMES_SHOWN:
        return ", ".join(names)
    shown = NAMES_SHOWN - 3
    return (f"{', '.join(names[:shown])}, … and {len(names) - shown:,} more "
            f"({len(names):,} in all)")


def describe(res) -> dict:
    """The facts printed by ``mbsim info``, as plain Python values."""
    t = res.time
    sections = {}
    for name in res.sections:
        sec = res.section(name)
        how = (dict(every=sec.every, phase=sec.phase) if sec.every > 0 else  # a time section
               dict(joint=sec.joint, angle=sec.angle, direction=sec.direction))
        sections[name] = dict(how, record=list(sec.record), points=len(sec))
    import os

    # the scheme says which of the root attributes are its options, and its order with them
    scheme, options = res.scheme_options()
    order = res.order()
    return dict(file=res.path, bytes=os.path.getsize(res.path), model=res.name, status=res.status, message=res.message,
                method=res.method, scheme=scheme.description if scheme is not None else None,
                options=options, order=order, dt=res.dt, every=res.every,
                samples=int(res.n), t_first=float(t[0]) if res.n else None,
                t_last=float(t[-1]) if res.n else None, bodies=list(res.bodies),
                joints=list(res.joints), sections=sections, drives=_drives(res),
                **_budget(res))


def _last(ds) -> float:
    return float(ds[-1]) if ds.shape[0] else 0.0


def _drives(res) -> dict:
    """Per drive of the file: the work it has put in by the last sample (J)."""
    group = res._f.get("drives")
    if group is None:
        return {}
    return {name: dict(work=_last(group[name]["work"])) for name in group
            if "work" in group[name]}


def _budget(res) -> dict:
    """The energy budget at the last sample: work put in and dissipated (J)."""
    f = res._f
    return {key: _last(f[f"energy/{key}"]) if f"energy/{key}" in f else 0.0
            for key in ("input", "dissipated")}


FAILURES_SHOWN = 10


def describe_sweep(path: str) -> dict:
    """The facts of a sweep results file (``mbsim info``), as plain Python values."""
    import os

    import numpy as np

    from mbsim.results.sweep import STATUS_MEANINGS, SweepFile

    with SweepFile(path) as sf:
        a = sf.attrs
        status = sf.f["status"][...]
        names = STATUS_MEANINGS.split()
        counts = {names[c]: int((status == c).sum()) for c in range(len(names))}
        mode = a["mode"]
        axes = {}
        for key in sf.keys():
            v = sf.f[key][...]
            axes[key] = dict(count=int(v.size), first=float(v.min()), last=float(v.max()),
                             units=str(sf.f[key].attrs.get("units", "")))
        bad = np.argwhere((status == 3) | (status == 4))  # failed, invalid
        msgs = sf.f["message"]
        failures = [dict(member=[int(i) for i in idx], status=names[int(status[tuple(idx)])],
                         message=msgs[tuple(idx)].decode("utf-8", "replace"))
                    for idx in bad[:FAILURES_SHOWN]]
        done = sf.done()
        return dict(file=path, bytes=os.path.getsize(path), kind="sweep", name=str(a["name"]),
                    status=str(a["status"]), message=str(a["message"]),
                    model=str(a["model_path"]), mode=mode, members=int(a["members"]),
                    shape=list(status.shape), chunk=int(a["chunk"]),
                    chunks_done=int(done.sum()), chunks=int(done.size), axes=axes,
                    records=sf.records(), by_status=counts, failures=failures,
                    failed=int(bad.shape[0]),
                    wall_time=float(a.get("summary_wall_time", float("nan"))))


def _print_sweep(f: dict) -> None:
    click.echo(f"{f['file']}: sweep {f['name']} of {f['model']}")
    status = f["status"] + (f" ({f['message']})" if f["message"] else "")
    click.echo(f"  status   {status}")
    shape = " x ".join(str(n) for n in f["shape"])
    click.echo(f"  members  {f['members']:,} ({f['mode']}, {shape}); chunks "
               f"{f['chunks_done']}/{f['chunks']} done, {f['chunk']} members each")
    for key, ax in f["axes"].items():
        click.echo(f"  axis     {key}: {ax['count']:,} values, {ax['first']:.6g} … "
                   f"{ax['last']:.6g} {ax['units']}")
    click.echo(f"  records  {_names(f['records'])}")
    click.echo("  status   " + ", ".join(f"{n:,} {k}" for k, n in f["by_status"].items() if n))
    for x in f["failures"]:
        click.echo(f"  {x['status']:8} member {x['member']}: {x['message']}")
    if f["failed"] > len(f["failures"]):
        click.echo(f"  … and {f['failed'] - len(f['failures']):,} more (--json lists the "
                   f"first {FAILURES_SHOWN})")
