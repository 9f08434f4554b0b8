"""``mbsim compare``: the RMS (L2) norm of the position difference of two runs (seed Fig. 11)."""
from __future__ import annotations

import click

from mbsim.cli import options


@click.command(short_help="Norm of the position difference of two runs.")
@click.argument("file_a", metavar="A.h5", type=click.Path(dir_okay=False))
@click.argument("file_b", metavar="B.h5", type=click.Path(dir_okay=False))
@options.t_from
@options.until
@click.option("--window", type=options.POSITIVE,
              help="With -o: plot the norm over consecutive windows of this width (s; "
                   "seed Fig. 11 uses 4.86 s, the longer natural period) instead of the "
                   "running norm. Default: the running norm.")
@click.option("--json", "as_json", is_flag=True,
              help="Print the norms as JSON instead of text. Default: text.")
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Also plot the norm against time: PNG, SVG or PDF by the extension. "
                   "Default: no plot.")
@options.size
@options.force
@options.reports_errors
def command(file_a, file_b, t_from, until, window, as_json, output, size, force):
    """Print, per body, the RMS over time of the distance between its positions in A and B.

    \b
    Examples:
      mbsim compare dp.h5 ode.h5
      mbsim compare dp.h5 ode.h5 --until 4.86 --json
      mbsim compare dp.h5 ode.h5 -o norm.png --window 4.86     # as seed Fig. 11

    For body b, over the window [t0, t1] (default: the span both files cover),

    \b
      ‖Δr_b‖ = sqrt( 1/(t1 − t0) ∫ |r_A(t) − r_B(t)|² dt )   (m),

    the integral by the trapezoidal rule on A's samples in the window, with B evaluated at
    A's times by cubic Hermite interpolation of its stored positions and velocities (so
    the time grids may differ). Also printed: the largest |r_A − r_B| in the window. The
    plot (-o) shows the running norm, the same RMS over [t0, t], against t; or, with
    --window W, the RMS over each consecutive window [t0 + kW, t0 + (k+1)W] against the
    window's end.
    """
    if output:
        options.check_image_path(output)
    options.check_outputs([(output, "-o")], [file_a, file_b], force)
    a, b = options.open_all([file_a, file_b], samples=2)
    from mbsim.post.norms import position_difference

    try:
        diff = position_difference(a, b, t_from=t_from, until=until)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="A.h5/B.h5 or --from/--until") from None
    if diff.time.shape[0] < 2:
        raise click.BadParameter(f"the window holds {diff.time.shape[0]} sample of A at "
                                 f"t = {diff.time[0]:g} s; an RMS over time needs two or more",
                                 param_hint="--from/--until")
    if window is not None:
        _check_window(window, diff, output)
    rms, largest = diff.rms(), diff.maximum()
    t0, t1 = diff.span
    if as_json:
        import json

        click.echo(json.dumps({"a": a.path, "b": b.path, "t_from": t0, "t_until": t1,
                               "samples": int(diff.time.shape[0]), "units": "m",
                               "rms": rms, "max": largest}, indent=2))
    else:
        click.echo(f"{a.path} vs {b.path}: t = {t0:.6g} … {t1:.6g} s "
                   f"({diff.time.shape[0]:,} samples of A)")
        width = max(len(n) for n in rms)
        for name in rms:
            click.echo(f"  {name:<{width}}  RMS |Δr| {rms[name]:.4e} m   max |Δr| "
                       f"{largest[name]:.4e} m")
    if output:
        _figure(a, b, diff, window, output, size)
        if not as_json:
            click.echo(f"wrote {output}")
    a.close()
    b.close()


def _check_window(window, diff, output) -> None:
    """A --window must go with -o, hold at least one sample spacing and fit the span."""
    import numpy as np

    if not output:
        raise click.BadParameter("--window sets the plot's windows: add -o FILE.png (the "
                                 "printed norms are over the whole span)",
                                 param_hint="--window")
    t = diff.time
    spacing = float(np.max(np.diff(t)))
    if window < spacing:
        raise click.BadParameter(f"the window ({window:g} s) is shorter than the spacing of "
                                 f"A's samples ({spacing:g} s), so it cannot be resolved: "
                                 f"give {spacing:g} s or more", param_hint="--window")
    if window > t[-1] - t[0] + 1e-9 * max(1.0, abs(t[-1])):
        raise click.BadParameter(f"the window ({window:g} s) is longer than the span "
                                 f"compared ({t[-1] - t[0]:g} s)", param_hint="--window")


def _figure(a, b, diff, window, out, size) -> None:
    from mbsim.post import figures

    fig, ax = figures.new_figure(size)
    if window:
        ends, norms = diff.windowed_rms(window)
        if not ends.size:
            raise click.BadParameter(f"the window ({window:g} s) is longer than the span "
                                     "compared", param_hint="--window")
        for i, (name, y) in enumerate(norms.items()):
            ax.semilogy(ends, y, "o-", ms=3, lw=0.8, color=figures.colour(i), label=name)
        what = f"RMS of |r_A − r_B| over consecutive {window:g} s windows (at each end)"
    else:
        for i, (name, y) in enumerate(diff.running_rms().items()):
            ax.semilogy(diff.time[1:], y[1:], lw=1.0, color=figures.colour(i), label=name)
        what = "running RMS of |r_A − r_B| over [t0, t]"
    ax.set_xlabel(figures.axis_label("time", "s"))
    ax.set_ylabel(figures.axis_label("position difference norm", "m"))
    import os

    figures.finish(fig, ax, f"{a.name}: position difference, {a.method} vs {b.method}",
                   f"{what}\nA = {os.path.basename(a.path)}, B = {os.path.basename(b.path)} "
                   "interpolated at A's samples (cubic Hermite)", legend=True)
    with options.replacing(out) as tmp:
        figures.save(fig, tmp)
