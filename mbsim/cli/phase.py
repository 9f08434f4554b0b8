"""``mbsim phase``: a joint's or a rigid body's phase plane (seed Figs. 2, 3, 7, 8)."""
from __future__ import annotations

import click

from mbsim.cli import options


@click.command(short_help="Plot a joint's or a body's angle against its rate.")
@options.results_files
@click.option("--joint", help="The joint (its angle: relative, for a hinge of format 2). "
                              "Default: the first joint of the model.")
@click.option("--body", help="A rigid body or bar instead: its angle (from the scene's x "
                             "axis) against its angular rate.")
@options.degrees
@click.option("--wrap/--no-wrap", default=True,
              help="Wrap the angle to [−π, π) (the line breaks where it wraps) or show it "
                   "continuous. Default: wrap.")
@options.t_from
@options.until
@options.output("<model>-phase-<joint>.png")
@options.csv("time (s), angle (rad, wrapped or not as plotted), rate (rad/s)")
@options.size
@options.force
@options.reports_errors
def command(files, joint, body, degrees, wrap, t_from, until, output, csv_path, size, force):
    """Plot the phase plane of a joint or of a rigid body: its angle against its rate, one
    curve per file.

    \b
    Examples:
      mbsim phase dp.h5 --joint shoulder
      mbsim phase ode.h5 dp.h5 --joint elbow --degrees -o elbow.png
      mbsim phase dp.h5 --joint elbow --until 50 --csv elbow.csv
      mbsim phase fb.h5 --body rocker --no-wrap

    Several files overlay in distinct colours with a legend (the first drawn widest, so a
    curve on top of it still shows). Every stored sample is drawn.
    """
    if joint is not None and body is not None:
        raise click.BadParameter("give --joint or --body, not both", param_hint="--body")
    runs = options.open_all(files, samples=2)
    name = body if body is not None else runs[0].joints[0] if joint is None else joint
    for res in runs:  # every file checked before reading any
        options.coordinate_kind(res, name, "body" if body is not None else "joint")
    out = options.check_image_path(
        options.default_output(runs[0], f"phase-{name}") if output is None else output)
    options.check_outputs([(out, "-o"), (csv_path, "--csv")], files, force)
    if csv_path is not None:
        options.check_csv_path(csv_path)
    import numpy as np

    from mbsim.post import figures
    from mbsim.post.sections import wrap_angle
    from mbsim.post.tables import write_csv

    _kind, key, rate = runs[0].coordinate_keys(name)
    linear = key == "displacement"  # a slider's: metres, never wrapped
    wrap = wrap and not linear
    curves = []
    for res in runs:
        c = res.coordinate(name)
        keep = options.window(res, t_from, until)
        t, a, w = res.time[keep], c.values[keep], c.rate[keep]
        curves.append((t, wrap_angle(a) if wrap else a, w))
    rate = rate.replace("_", " ")
    what = "displacement" if linear else "angle"
    if csv_path:
        units = ("m", "m/s") if linear else ("rad", "rad/s")
        with options.replacing(csv_path, "--csv") as tmp:
            write_csv(tmp, ["time (s)", f"{name} {what} ({units[0]})",
                            f"{name} {rate} ({units[1]})"],
                      [(res.path, c) for res, c in zip(runs, curves)],
                      file_column=len(runs) > 1)
        click.echo(f"wrote {csv_path}")

    scale, au, ru = (1.0, "m", "m/s") if linear else figures.angle_units(degrees)
    fig, ax = figures.new_figure(size)
    for i, (res, (t, a, w)) in enumerate(zip(runs, curves)):
        x, y = scale * a, scale * w
        if wrap:  # break the line where the angle wraps
            jumps = np.nonzero(np.abs(np.diff(a)) > np.pi)[0] + 1
            x, y = np.insert(x, jumps, np.nan), np.insert(y, jumps, np.nan)
        width = (2.0 if len(t) < 20000 else 1.2) if i == 0 and len(runs) > 1 else \
            (0.7 if len(t) < 20000 else 0.3)  # dense curves stay legible
        ax.plot(x, y, lw=width, color=figures.colour(i),
                label=f"{res.label()}, t = {t[0]:g} … {t[-1]:g} s")
        click.echo(f"{res.path}: {len(t):,} samples, {name} {what} {a.min() * scale:.4g} … "
                   f"{a.max() * scale:.4g} {au}, {rate} {w.min() * scale:.4g} … "
                   f"{w.max() * scale:.4g} {ru}")
    span = f", {figures.wrapped(degrees)}" if wrap else ""
    ax.set_xlabel(figures.axis_label(f"{name} {what}{span}", au))
    ax.set_ylabel(figures.axis_label(f"{name} {rate}", ru))
    figures.finish(fig, ax, f"{runs[0].name}: phase plane of {name}", legend=len(runs) > 1)
    with options.replacing(out) as tmp:
        figures.save(fig, tmp)
    click.echo(f"wrote {out}")
    for res in runs:
        res.close()
