"""``mbsim plot``: time histories of stored quantities."""
from __future__ import annotations

import click

from mbsim.cli import options


@click.command(short_help="Plot stored quantities against time.")
@options.results_file
@click.argument("quantities", metavar="QUANTITY...", nargs=-1, required=True)
@options.t_from
@options.until
@options.output("<model>-plot.png")
@options.size
@options.force
@options.reports_errors
def command(file, quantities, t_from, until, output, size, force):
    """Plot time histories of stored quantities, one panel each, sharing the time axis.

    \b
    Examples:
      mbsim plot dp.h5 joints.elbow.angle
      mbsim plot dp.h5 joints.elbow.angle bodies.lower.position --until 20
      mbsim plot dp.h5 energy.total solver.iterations -o solver.pdf
      mbsim plot fb.h5 bodies.crank.angle joints.A.reaction joints.C.reaction.magnitude

    A QUANTITY is a dotted path to a dataset of the file: joints.elbow.angle is
    /joints/elbow/angle (a slash path works too); `mbsim plot FILE ?` lists them all. A
    (N, 2) dataset such as a position or a hinge's reaction plots its x and y components;
    add .x, .y or .magnitude for one of them or the vector's length
    (joints.A.reaction.magnitude). Each panel's axis
    carries the dataset's long name and its units attribute. Prints each quantity's range.
    """
    from mbsim.errors import MbsimError

    (res,) = options.open_all([file])
    if quantities == ("?",):
        click.echo("\n".join(p.replace("/", ".") for p in res.dataset_paths()))
        click.echo("(a quantity of x and y also takes .x, .y or .magnitude, e.g. "
                   "bodies.BODY.position.x or joints.JOINT.reaction.magnitude)", err=True)
        res.close()
        return
    if res.n < 2:
        raise MbsimError(options.too_few_samples(res))
    out = options.check_image_path(
        options.default_output(res, "plot") if output is None else output)
    options.check_outputs([(out, "-o")], [file], force)
    series = [res.series(q) for q in quantities]  # every name checked before drawing
    keep = options.window(res, t_from, until)
    t = res.time[keep]
    from mbsim.post import figures

    fig, axes = figures.new_figure(size, rows=len(series))
    axes = [axes] if len(series) == 1 else list(axes)
    for ax, q, (values, units, long_name) in zip(axes, quantities, series):
        values = values[keep]
        if values.ndim == 2:
            for k, comp in enumerate("xy"[: values.shape[1]]):
                ax.plot(t, values[:, k], lw=0.8, color=figures.colour(k),
                        label=f"{comp} ({units})")
            ax.legend(fontsize="x-small", loc="upper right")
        else:
            ax.plot(t, values, lw=0.8, color=figures.colour(0))
            ax.yaxis.get_major_formatter().set_useOffset(False)  # no offset over the title
        ax.set_ylabel(figures.axis_label(_short(q), units), fontsize="small")
        ax.set_title(long_name, fontsize="small", loc="left")
        ax.grid(True, lw=0.4, alpha=0.5)
        click.echo(f"{q}: {options.value_range(values)} {units}")
    axes[-1].set_xlabel(figures.axis_label("time", "s"))
    fig.suptitle(f"{res.name} ({res.label()})", fontsize="medium")
    with options.replacing(out) as tmp:
        figures.save(fig, tmp)
    click.echo(f"wrote {out}")
    res.close()


def _short(quantity: str) -> str:
    """A panel's axis label: the quantity without its group and instance
    (``joints.A.reaction.x`` -> ``reaction x``, ``energy.total`` -> ``total``)."""
    parts = quantity.strip("/").replace("/", ".").split(".")
    return " ".join(parts[2:] if parts[0] in ("bodies", "joints") else parts[1:]) or parts[0]

