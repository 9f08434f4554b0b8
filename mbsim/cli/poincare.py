"""``mbsim poincare``: the Poincaré map of a section (seed Figs. 4, 5, 9, 12)."""
from __future__ import annotations

import click

from mbsim.cli import options


def _spec(ctx, param, value):
    if value is None:
        return None
    from mbsim.post.sections import parse_spec

    import math

    try:
        spec = parse_spec(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc), ctx=ctx, param=param) from None
    if not math.isfinite(spec.angle):
        raise click.BadParameter(f"the angle of '{value}' is not a finite number: give e.g. "
                                 "shoulder=0:decreasing or elbow=30deg", ctx=ctx, param=param)
    return spec


@click.command(short_help="Plot the Poincaré map of a section.")
@options.results_files
@click.option("--section", help="Section recorded during the run, by name. Default: the "
                                "file's first section.")
@click.option("--when", callback=_spec, metavar="NAME=ANGLE[:DIRECTION] | 'every T [phase P]'",
              help="Define the section after the fact from the stored samples instead: "
                   "the angle of NAME, a joint or a rigid body (its angle from the scene's "
                   "x axis), crosses ANGLE (rad, or e.g. 30deg; mod 2π) in DIRECTION "
                   "(decreasing | increasing | both; default both); or a time section, "
                   "one point at each t = P + kT ('every 3 s phase 0.5 s'; s by default, "
                   "P default 0), refused when the file stores samples further apart than "
                   "T and not every step.")
@click.option("--record", multiple=True, metavar="NAME",
              help="With --when: joints or rigid bodies whose angle and rate are taken at "
                   "each crossing (repeatable). Default: every joint.")
@click.option("--joint", help="The recorded joint to plot. Default: the first recorded.")
@click.option("--body", help="The recorded rigid body to plot instead (with --when and "
                             "--record BODY).")
@options.degrees
@options.output("<model>-poincare.png")
@options.csv("time (s), then each recorded joint's angle (rad, continuous as stored) and "
             "rate (rad/s)")
@options.size
@options.force
@options.reports_errors
def command(files, section, when, record, joint, body, degrees, output, csv_path, size,
            force):
    """Plot a joint's or a rigid body's angle (wrapped to [−π, π)) against its rate at a
    Poincaré section.

    \b
    Examples:
      mbsim poincare dp.h5
      mbsim poincare ode.h5 dp.h5 -o map.png          # overlaid, as seed Fig. 9
      mbsim poincare dp.h5 --degrees --csv points.csv
      mbsim poincare dp.h5 --when shoulder=0:decreasing --record elbow
      mbsim poincare fb.h5 --when crank=90deg:increasing --record rocker --body rocker
      mbsim poincare driven.h5 --when "every 3.0 s phase 0.5 s" --record elbow

    By default the section is one recorded during the run (located inside each step): an
    angle section or a time section (one point per period, `every:` in the model).
    --when defines one after the fact: each crossing is located between stored samples on
    the cubic Hermite interpolant of the stored angle and rate (a run of `--order 4|6`: the
    quintic through the interval before too, as the run locates its own), and every
    recorded joint is interpolated there; it is as accurate as the samples are dense (store
    every step, `mbsim run --every 1`, for in-run accuracy). The figure says which kind it is. Several
    files overlay in distinct colours with a legend. Prints the number of points per file.
    """
    if when is not None and section is not None:
        raise click.BadParameter("give --section (recorded) or --when (after the fact), "
                                 "not both", param_hint="--when")
    if joint is not None and body is not None:
        raise click.BadParameter("give --joint or --body, not both", param_hint="--body")
    if record and when is None:
        raise click.BadParameter("--record goes with --when (a recorded section already "
                                 "says what it records)", param_hint="--record")
    runs = options.open_all(files, samples=2 if when is not None else 1)
    out = options.check_image_path(
        options.default_output(runs[0], "poincare") if output is None else output)
    options.check_outputs([(out, "-o"), (csv_path, "--csv")], files, force)
    if csv_path is not None:
        options.check_csv_path(csv_path)
    from mbsim.post.sections import recorded_section, section_after_the_fact

    points = []
    for res in runs:
        if when is not None:
            for name in (when.joint,) * (not when.is_time) + record:  # a clear error
                options.coordinate_kind(res, name)
            pts = section_after_the_fact(res, when, list(record) or None)
        else:
            pts = recorded_section(res, section)
        asked = body if body is not None else joint
        shown = points_joint(points, pts) if asked is None else asked
        if asked is not None:
            options.coordinate_kind(res, asked, "body" if body is not None else "joint")
        if shown not in pts.record:
            kind = "body" if shown in res.bodies else "joint"
            more = f"; add --record {shown}" if when is not None else ""
            raise click.BadParameter(f"{kind} '{shown}' is not recorded at the section of "
                                     f"{res.path} (recorded: {', '.join(pts.record)}{more})",
                                     param_hint=f"--{kind}")
        points.append(pts)
        click.echo(f"{res.path}: {len(pts)} points ({pts.describe(degrees)})")
        if not len(pts):
            click.echo(f"warning: {res.path} has no crossings of this section: the joint "
                       "never passed its angle in that direction (a longer run, another "
                       "--section or a --when with direction 'both' may find some)", err=True)
    if csv_path:
        write_csv(csv_path, runs, points)
        click.echo(f"wrote {csv_path}")
    _figure(runs, points, body or joint or points[0].record[0], degrees, out, size)
    click.echo(f"wrote {out}")
    for res in runs:
        res.close()


def points_joint(points, pts) -> str:
    """The joint plotted by default: the first one recorded in the first file."""
    return (points[0] if points else pts).record[0]


def write_csv(path: str, runs, points) -> None:
    """One row per point: (file,) time, then each recorded angle and rate."""
    from mbsim.post.tables import write_csv as write

    record = points[0].record
    header = ["time (s)"]
    for j in record:
        header += [f"{j} angle (rad)", f"{j} rate (rad/s)"]
    blocks = [(res.path, [pts.time] + [c for j in record
                                       for c in (pts.angle_of[j], pts.rate_of[j])])
              for res, pts in zip(runs, points)]
    with options.replacing(path, "--csv") as tmp:
        write(tmp, header, blocks, file_column=len(runs) > 1)


def _figure(runs, points, joint, degrees, out, size) -> None:
    from mbsim.post import figures
    from mbsim.post.sections import wrap_angle

    scale, au, ru = figures.angle_units(degrees)
    fig, ax = figures.new_figure(size)
    total = sum(len(p) for p in points)
    marker = 6.0 if total < 500 else 2.0 if total < 5000 else 0.6
    for i, (res, pts) in enumerate(zip(runs, points)):
        if joint not in pts.angle_of:
            continue
        under = i == 0 and len(runs) > 1  # drawn larger, so points on top of it still show
        ax.scatter(scale * wrap_angle(pts.angle_of[joint]), scale * pts.rate_of[joint],
                   s=marker * (2.5 if under else 1.0), color=figures.colour(i), linewidths=0,
                   label=f"{res.label()}, {len(pts)} points", rasterized=True)
    ax.set_xlabel(figures.axis_label(f"{joint} angle, {figures.wrapped(degrees)}", au))
    ax.set_ylabel(figures.axis_label(f"{joint} rate", ru))
    figures.finish(fig, ax, f"{runs[0].name}: Poincaré map", points[0].describe(degrees),
                   legend=len(runs) > 1)
    with options.replacing(out) as tmp:
        figures.save(fig, tmp)
