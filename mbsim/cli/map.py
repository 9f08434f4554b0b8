"""``mbsim map``: a sweep's record drawn over two of its axes."""
from __future__ import annotations

import click

from mbsim.cli import options


@click.command("map", short_help="Draw a sweep's record over two axes.")
@click.argument("file", metavar="SWEEP.h5", type=click.Path(dir_okay=False))
@click.argument("record", required=False)
@click.option("--x", "x_key", help="The axis across (default: the second grid axis, or the "
                                   "first key of random members).")
@click.option("--y", "y_key", help="The axis up (default: the first grid axis).")
@click.option("--at", "at", multiple=True, metavar="KEY=INDEX",
              help="For a grid of more than two axes: the index along each other axis.")
@click.option("--log", is_flag=True, help="A logarithmic colour scale (positive values).")
@options.degrees
@options.output("<sweep>-<record>.png")
@options.size
@options.force
@options.reports_errors
def command(file, record, x_key, y_key, at, log, degrees, output, size, force):
    """Draw RECORD of the sweep results SWEEP.h5 over two of its axes (members without a
    value, such as one that never flipped, are white). Without RECORD, list the records.

    \b
    Examples:
      mbsim map flip.h5                       # the records it holds
      mbsim map flip.h5 flip --log --degrees  # the flip-time map
      mbsim map masses.h5 energy --x bodies.lower.mass --log
    """
    import os

    import numpy as np

    from mbsim.errors import MbsimError, Problem
    from mbsim.results.sweep import SweepFile

    with SweepFile(file) as sf:
        names = sf.records()
        if record is None:
            for name in names:
                ds = sf.f[name]
                click.echo(f"{name}  [{', '.join(sf.dims(name))}]  "
                           f"{ds.attrs.get('units', '')}  {ds.attrs.get('long_name', '')}")
            return
        if record not in names:
            from mbsim.model.validation import suggest

            raise MbsimError(Problem(f"no record '{record}' in the file",
                                     suggest(record, names) or f"records: {', '.join(names)}",
                                     file=file))
        ds = sf.f[record]
        dims = sf.dims(record)
        mode = sf.attrs["mode"]
        values = ds[...]
        units = ds.attrs.get("units", "")
        if values.ndim != len([d for d in dims if d not in ("joint", "body", "component")]):
            raise MbsimError(Problem(f"'{record}' has a value per {', '.join(dims[1:])}: "
                                     "it is not one number per member", "map a record of "
                                     "one number (flip, energy-error, min, …)", file=file))
        status = sf.f["status"][...]
        values = np.where(status == 0, np.nan, values)  # pending: no value yet
        pending = int((status == 0).sum())

        def scaled(key, v):
            u = sf.f[key].attrs.get("units", "") if key in sf.f else ""
            if degrees and u in ("rad", "rad/s"):
                return v * 180 / np.pi, u.replace("rad", "deg")
            return v, u

        if mode == "grid":
            axes = list(dims)
            if len(axes) == 1:
                raise MbsimError(Problem("the sweep has one axis: a map needs two",
                                         "plot it as a line (xarray: ds[RECORD].plot())",
                                         file=file))
            y_key = y_key or axes[0]
            x_key = x_key or (axes[1] if y_key != axes[1] else axes[0])
            _two_keys(x_key, y_key, axes, file)
            chosen = {}
            for item in at:
                key, _, idx = item.partition("=")
                if key not in axes or not idx.strip().isdigit() or \
                        not int(idx) < values.shape[axes.index(key)]:
                    raise MbsimError(Problem(f"--at {item}: give KEY=INDEX with KEY one of "
                                             f"{', '.join(axes)} and INDEX from 0 to its "
                                             "values' count less one", "", file=file))
                chosen[key] = int(idx)
            sel = []
            for i, key in enumerate(axes):
                if key in (x_key, y_key):
                    sel.append(slice(None))
                else:
                    if key not in chosen:
                        raise MbsimError(Problem(f"the sweep has more than two axes: say "
                                                 f"where along {key} (--at {key}=INDEX)", "",
                                                 file=file))
                    sel.append(chosen[key])
            grid = values[tuple(sel)]
            if axes.index(x_key) < axes.index(y_key):
                grid = grid.T
            x, xu = scaled(x_key, sf.axis(x_key))
            y, yu = scaled(y_key, sf.axis(y_key))
            scatter = False
        else:
            keys = sf.keys()
            if len(keys) < 2 and not (x_key and y_key):
                raise MbsimError(Problem("the members vary one key: a map needs two",
                                         "plot it with xarray", file=file))
            x_key = x_key or keys[0]
            y_key = y_key or (keys[1] if x_key != keys[1] else keys[0])
            _two_keys(x_key, y_key, keys, file)
            x, xu = scaled(x_key, sf.f[x_key][...])
            y, yu = scaled(y_key, sf.f[y_key][...])
            grid = values
            scatter = True
        from mbsim.post import figures

        path = output or f"{os.path.splitext(os.path.basename(file))[0]}-{record.replace('/', '-')}.png"
        options.check_outputs([(path, "-o")], inputs=[file], force=force)
        options.check_image_path(path)
        label = figures.axis_label(f"{record} ({ds.attrs.get('long_name', '')})"
                                   if len(ds.attrs.get("long_name", "")) < 40 else record,
                                   units)
        note = (f"{int(np.isnan(grid).sum()):,} of {grid.size:,} without a value (white)"
                + (f"; {pending:,} members not run yet" if pending else ""))
        fig = figures.record_map(x, y, grid, xlabel=figures.axis_label(x_key, xu),
                                 ylabel=figures.axis_label(y_key, yu), label=label,
                                 title=f"{sf.attrs.get('name', '')}: {record}", note=note,
                                 log=log, size=size, scatter=scatter)
        with options.replacing(path) as tmp:
            figures.save(fig, tmp)
    click.echo(f"wrote {path}")


def _two_keys(x_key, y_key, keys, file) -> None:
    """--x and --y: two different keys the sweep varies."""
    from mbsim.errors import MbsimError, Problem

    for key, opt in ((x_key, "--x"), (y_key, "--y")):
        if key not in keys:
            raise MbsimError(Problem(f"{opt} {key}: not a key the sweep varies",
                                     f"keys: {', '.join(keys)}", file=file))
    if x_key == y_key:
        raise MbsimError(Problem(f"--x and --y are both {x_key}", "give two keys", file=file))
