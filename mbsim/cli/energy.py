"""``mbsim energy``: the fractional energy change (seed Figs. 10, 13)."""
from __future__ import annotations

import click

from mbsim.cli import options

PLOT_POINTS = 4000  # per curve: each bin's largest value, so peaks survive on long runs


@click.command(short_help="Plot the fractional energy change against time.")
@options.results_files
@options.t_from
@options.until
@options.output("<model>-energy.png")
@options.size
@options.force
@options.reports_errors
def command(files, t_from, until, output, size, force):
    """Plot |E(t) − E(0)| / |E(0)| against time on a log axis, one curve per file.

    \b
    Examples:
      mbsim energy dp.h5
      mbsim energy ode.h5 dp.h5 -o energy.png        # as seed Fig. 10
      mbsim energy dp.h5 --until 100 -o energy.pdf

    E is the file's total energy, kinetic plus potential, with the potential zero when
    every rod hangs along gravity (the lowest configuration): then E(0) > 0 for any start
    but rest at the bottom, also for the seed's chaotic case whose bobs start at the
    pivot's height (where a potential measured from the pivot would give E(0) = 0). E(0)
    is the first sample in the window. Prints, per file, E(0) and the largest fractional
    change with its time. A start at rest at the bottom (E(0) = 0) is an error. With
    dampers (or drives) E is the balance total − input + dissipated, constant in exact
    arithmetic.
    """
    runs = options.open_all(files, samples=2)
    out = options.check_image_path(
        options.default_output(runs[0], "energy") if output is None else output)
    options.check_outputs([(out, "-o")], files, force)
    import numpy as np

    from mbsim.post import figures
    from mbsim.post.energy import REFERENCE, envelope, fractional_change

    fig, ax = figures.new_figure(size)
    for i, res in enumerate(runs):
        keep = options.window(res, t_from, until)
        # the energy balance: E itself when nothing dissipates or does work (both zero)
        balance = res.energy("total") - res.energy("input") + res.energy("dissipated")
        change = fractional_change(res.time[keep], balance[keep], source=res.path)
        click.echo(f"{res.path}: E(0) = {change.e0:.10g} J; max |E − E(0)|/|E(0)| = "
                   f"{change.maximum:.3e} at t = {change.t_max:.6g} s")
        t, y = envelope(change.time, change.change, PLOT_POINTS)
        y = np.where(y > 0, y, np.nan)  # exact zeros have no place on a log axis
        ax.semilogy(t, y, lw=0.8, color=figures.colour(i),
                    label=f"{res.label()}: max {change.maximum:.2e}")
    ax.set_xlabel(figures.axis_label("time", "s"))
    ax.set_ylabel("fractional energy change |E − E(0)| / |E(0)|")
    figures.finish(fig, ax, f"{runs[0].name}: fractional energy change",
                   f"E = kinetic + potential, {REFERENCE} (lowest configuration)",
                   legend=True)
    with options.replacing(out) as tmp:
        figures.save(fig, tmp)
    click.echo(f"wrote {out}")
    for res in runs:
        res.close()
