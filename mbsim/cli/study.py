"""``mbsim study``: convergence and work–precision of a model over many settings."""
from __future__ import annotations

import csv
import math

import click

from mbsim.cli import options
from mbsim.schemes import registry
from mbsim.schemes.base import SIMULATION_TOLERANCE

DEFAULT_RTOLS = "1e-4,1e-6,1e-8,1e-10"
REFERENCES = ("auto", "ode", "richardson")
# flags that sweep a scheme option (flag's parameter name -> the option it sweeps); every
# scheme taking the option runs at each value (mbsim.solver.study.settings_grid's options)
OPTION_AXES = {"orders": "order"}


def _methods(ctx, param, value):
    names = [v.strip() for v in value.split(",") if v.strip()]
    known = registry.names()  # at call time: a scheme registered later is a choice too
    bad = [n for n in names if n not in known]
    if bad or not names:
        raise click.BadParameter(f"{value!r}: use {', '.join(known)} or {','.join(known)}",
                                 ctx=ctx, param=param)
    return tuple(dict.fromkeys(names))


def _value_list(ctx, param, value):
    """``V[,V...]`` as a tuple of strings (None when not given): no empty item or list, no
    value twice. Whether the scheme takes each value is checked with the methods."""
    if value is None:
        return None
    items = [v.strip() for v in value.split(",")]
    if not value.strip() or not all(items):
        raise click.BadParameter(f"{value!r}: give comma-separated values, e.g. 4,6",
                                 ctx=ctx, param=param)
    if len(set(items)) != len(items):
        raise click.BadParameter(f"{value!r} lists a value twice", ctx=ctx, param=param)
    return tuple(items)


def _option_axes(methods, given: dict) -> dict:
    """The option axes of the settings: {option: values}, each value checked by every chosen
    scheme taking the option; click.BadParameter naming the flag otherwise."""
    from mbsim.schemes.base import SchemeOptionError

    axes = {}
    for flag, name in OPTION_AXES.items():
        values = given.get(flag)
        if values is None:
            continue
        hint = f"--{flag}"
        takers = [m for m in methods if name in registry.get(m).option_names()]
        if not takers:
            every = [sc.name for sc in registry.schemes() if name in sc.option_names()]
            raise click.BadParameter(
                f"sets option {name!r} of {', '.join(every) or 'no scheme'}, which --method "
                f"{','.join(methods)} does not include"
                + (f": add --method {','.join(dict.fromkeys(tuple(every[:1]) + methods))}"
                   if every else ""), param_hint=hint)
        for m in takers:
            for v in values:
                try:
                    registry.get(m).check_options({name: v})
                except SchemeOptionError as exc:
                    raise click.BadParameter(f"{exc} (method {m})", param_hint=hint) from None
        axes[name] = list(values)
    return axes


def _fixed(methods) -> list[str]:
    """The fixed-step schemes among ``methods`` (those swept over --dt and --tolerance)."""
    return [m for m in methods if registry.get(m).fixed_step]


def _adaptive(methods) -> list[str]:
    """The adaptive schemes among ``methods`` (those swept over --rtol)."""
    return [m for m in methods if not registry.get(m).fixed_step]


def _g(x: float, digits: int = 3) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


# (header, width, alignment); the method column widens to its longest cell (hwp order=4)
TABLE = (("method", 9, "<"), ("order", 5, ">"), ("dt (s)", 7, ">"), ("tol/rtol", 8, ">"),
         ("wall (s)", 9, ">"), ("steps", 7, ">"), ("it/step", 7, ">"), ("RMS err (m)", 11, ">"),
         ("max err (m)", 11, ">"), ("ΔE/E0", 9, ">"), ("violation (m)", 13, ">"))


def _method_cell(s) -> str:
    """``hwp`` or, for a setting with options, ``hwp order=4``."""
    from mbsim.solver.study import options_text

    return " ".join(filter(None, [s.method, options_text(s.options)]))


def _declared(s) -> str:
    """The order the setting's scheme declares with its options ("—" when none)."""
    p = s.declared_order()
    return "—" if p is None else f"{p:g}"


def table_lines(study) -> list[str]:
    """The printed table: one row per run (its method and options, the order its scheme
    declares with them, ...), then the reference and each group's observed order."""
    widths = [max([w] + [len(_method_cell(r.setting)) for r in study.runs]) if k == 0 else w
              for k, (_, w, _) in enumerate(TABLE)]

    def row(cells):
        return "  ".join(f"{c:{a}{w}}" for c, w, (_, _, a) in zip(cells, widths, TABLE))

    lines = [row([h for h, _, _ in TABLE])]
    notes = []
    for r in study.runs:
        s = r.setting
        sc = s.scheme
        lines.append(row([
            _method_cell(s), _declared(s), f"{s.dt:g}" if sc.fixed_step else "—",
            f"{s.tolerance:g}" if sc.tolerance else "—", _g(r.wall_time),
            f"{r.steps:,}", f"{r.iterations_per_step:.2f}" if sc.iterative else "—",
            _g(r.rms_error), _g(r.max_error), _g(r.energy_change, 2),
            # exact by construction, but the reference's DAE (loops, sliders) drifts: its own
            "0 (exact)" if sc.exact_constraints and not r.max_violation
            else _g(r.max_violation, 2)]))
        if not r.ok:
            notes.append(f"{s.label()}: {r.status}")
        if r.substepped_steps:
            notes.append(f"{s.label()}: {r.substepped_steps:,} steps retried in sub-steps")
        if r.roundoff_steps and r.stages == 1:  # (a composition's floor is its own: 1e-14)
            notes.append(f"{s.label()}: warning: {r.roundoff_steps:,} steps stopped at the "
                         f"round-off floor before tolerance {s.tolerance:g}")
    lines += notes
    lines.append(f"reference: {study.reference.description}")
    for o in study.orders:
        sc = registry.get(o.method)
        pairs = ", ".join(f"{a:g}→{b:g}: {p:.3f}" for a, b, p in o.pairwise)
        tol = f", tol {o.tolerance:g}" if sc.tolerance else ""
        lines.append(f"observed order ({o.label}{tol}): {o.slope:.3f} "
                     f"(least-squares slope of log RMS error against log dt); pairwise {pairs}")
    lines += [f"observed order: {n}" for n in study.order_notes]
    return lines


def write_csv(study, path: str) -> None:
    """One header row, then one row per run (columns in the command's help)."""
    from mbsim.solver.study import options_text

    body_cols = [f"rms_error_{b}_m" for b in study.bodies]
    header = (["method", "options", "order", "dt_s", "tolerance", "rtol", "status", "wall_s",
               "steps", "iterations_per_step", "rms_error_m", "max_error_m"] + body_cols
              + ["energy_change", "max_violation_m", "substepped_steps", "roundoff_steps",
                 "reference"])
    with options.replacing(path, "-o") as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in study.runs:
            s = r.setting
            sc = s.scheme
            per_body = list(r.body_rms_error) or [math.nan] * len(study.bodies)
            # the tolerance goes in the column named by what it sets (tolerance or rtol)
            tol = {"tolerance" if sc.tolerance == SIMULATION_TOLERANCE else sc.tolerance:
                   repr(s.tolerance)}
            p = s.declared_order()
            w.writerow([s.method, options_text(s.options), "" if p is None else f"{p:g}",
                        repr(s.dt) if sc.fixed_step else "",
                        tol.get("tolerance", ""), tol.get("rtol", ""), r.status,
                        f"{r.wall_time:.6g}",
                        r.steps, f"{r.iterations_per_step:.4f}", f"{r.rms_error:.6e}",
                        f"{r.max_error:.6e}"] + [f"{e:.6e}" for e in per_body]
                       + [f"{r.energy_change:.3e}", f"{r.max_violation:.3e}",
                          r.substepped_steps, r.roundoff_steps,
                          f"{study.reference.kind}: {study.reference.description}"])


def _axis_help(name: str) -> tuple[str, str]:
    """What the schemes taking option ``name`` accept, and their defaults (for the help)."""
    owners = [(sc.name, next(o for o in sc.options if o.name == name))
              for sc in registry.schemes() if name in sc.option_names()]
    takes = "; ".join(f"{n}: {', '.join(o.choices)}" if o.choices else n for n, o in owners)
    return takes, ", ".join(f"{n} {o.describe_default()}" for n, o in owners)


@click.command(short_help="Convergence and work–precision of a model over many settings.")
@click.argument("model_file", metavar="MODEL.yaml", type=click.Path(dir_okay=False))
@click.option("--dt", "dts", callback=options.float_list(), metavar="DT[,DT...]",
              help="Time steps (s) of the fixed-step schemes (hwp), comma-separated. "
                   "Default: simulation.dt.")
@click.option("--tolerance", "tolerances", callback=options.float_list(example="1e-6,1e-10"),
              metavar="TOL[,TOL...]",
              help="Newton tolerances of the fixed-step schemes (hwp), comma-separated; every "
                   "dt runs at every tolerance. Default: simulation.tolerance.")
@click.option("--orders", callback=_value_list, metavar="ORDER[,ORDER...]",
              help="Orders of accuracy of the schemes that take option order ({}), "
                   "comma-separated; every order runs at every dt and tolerance, and each "
                   "has its observed order. Default: the scheme's own ({}).".format(
                       *_axis_help(OPTION_AXES["orders"])))
@click.option("--t-end", type=options.FINITE, help="End time (s). Default: simulation.t_end.")
@click.option("--method", "methods", default=registry.DEFAULT, show_default=True,
              callback=_methods,
              metavar="|".join(registry.names() + (",".join(registry.names()),)),
              help="Which schemes to study, comma-separated, on one diagram: "
                   + "; ".join(f"{s.name}: {s.description.rstrip('.')}"
                               for s in registry.schemes()) + ".")
@click.option("--rtol", "rtols", callback=options.float_list(options.RTOL, "1e-6,1e-9"), metavar="RTOL[,RTOL...]",
              help=f"rtols of the adaptive schemes (the reference ODE: DOP853, atol 1e-2 rtol), "
                   f"with --method reference or hwp,reference only. Default: {DEFAULT_RTOLS}.")
@click.option("--reference", type=click.Choice(REFERENCES), default="auto", show_default=True,
              help="What errors are measured against. auto: the ODE at rtol 1e-13 where the "
                   "topology is an open tree, else a Richardson estimate from the two finest "
                   "HWP runs. ode / richardson: force one.")
@click.option("--repeats", type=options.count(1, 1000), default=3, show_default=True,
              help="Time each run as the best of this many (runs over 2 s: once).")
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Also write the table as CSV: a header row, then one row per run. "
                   "Default: none.")
@click.option("--plot", type=click.Path(dir_okay=False),
              help="Draw the work–precision diagram and error against dt (PNG, SVG or "
                   "PDF by the extension). Default: none.")
@options.size
@options.force
@click.option("-q", "--quiet", is_flag=True, help="No progress lines on stderr.")
def command(model_file, dts, tolerances, orders, t_end, methods, rtols, reference, repeats, output,
            plot, size, force, quiet):
    """Run MODEL.yaml at every setting and measure each run against a reference.

    \b
    Examples:
      mbsim study models/double_pendulum.yaml --t-end 4.86 --dt 0.04,0.02,0.01,0.005
      mbsim study models/double_pendulum.yaml --dt 0.02,0.01 --tolerance 1e-6,1e-10 -o s.csv
      mbsim study models/double_pendulum.yaml --t-end 5 --dt 0.04,0.02,0.01 --orders 2,4,6
      mbsim study models/double_pendulum.yaml --t-end 4.86 --dt 0.04,0.02,0.01,0.005,0.0025 \\
          --method hwp,reference --rtol 1e-4,1e-6,1e-8,1e-10 --plot study.png --size slide

    Settings are every --orders value with every --dt and every --tolerance (HWP), then the
    reference ODE at every --rtol, its samples spaced by the finest dt. Per run it reports
    its method and options, the order the scheme declares with them, the wall time (kernel
    loading excluded, no results file written), steps, Newton iterations per step, the RMS
    (over time and bodies) and max position error against the reference at common sample
    times, the fractional energy change max |E − E0|/|E0| and the largest constraint
    violation; then the reference used and, for each HWP order, the observed order of
    convergence (least-squares slope of log RMS error against log dt over its runs at the
    tightest tolerance, and between neighbouring dts). A Richardson reference extrapolates
    the runs of the highest order, with that order.

    The CSV columns: method, options (e.g. order=4; empty for the scheme's defaults),
    order (declared), dt_s, tolerance, rtol, status, wall_s, steps, iterations_per_step,
    rms_error_m, max_error_m, rms_error_<body>_m per body, energy_change, max_violation_m,
    substepped_steps, roundoff_steps, reference.
    """
    from mbsim.errors import MbsimError
    from mbsim.model.loader import load_model

    every = registry.names()
    if rtols is not None and not _adaptive(methods):
        some = _adaptive(every)[0]
        raise click.BadParameter(f"--rtol sets the tolerances of the adaptive schemes "
                                 f"({', '.join(_adaptive(every))}): add --method {some} (or "
                                 f"{','.join(dict.fromkeys(methods + (some,)))})",
                                 param_hint="--rtol")
    if not _fixed(methods) and (dts and len(dts) > 1 or tolerances):
        some = _fixed(every)[0]
        raise click.BadParameter(f"--dt lists and --tolerance are settings of the fixed-step "
                                 f"schemes ({', '.join(_fixed(every))}): add --method "
                                 f"{','.join(dict.fromkeys((some,) + methods))}",
                                 param_hint="--method")
    axes = _option_axes(methods, {"orders": orders})
    if plot is not None:
        options.check_image_path(plot, hint="--plot")
    options.check_outputs([(output, "-o"), (plot, "--plot")], [model_file], force)
    if output is not None:
        options.check_csv_path(output, hint="-o")
    try:
        model = load_model(model_file)
    except MbsimError as exc:
        raise click.ClickException(exc.format()) from None
    if t_end is not None:
        model = model.with_simulation(t_end=t_end)
    sim = model.simulation
    from mbsim.solver.base import time_axis_problems

    for dt in dts or [sim.dt]:  # the run's time axis at every dt (one check, before any run)
        for p in time_axis_problems(sim.t_start, sim.t_end, dt):
            raise click.BadParameter(f"{p.message}: {p.hint}",
                                     param_hint="--t-end" if p.code == "order" else "--dt")

    from mbsim.solver.study import ReferenceFailed, run_study, settings_grid

    if _adaptive(methods) and rtols is None:
        rtols = [float(x) for x in DEFAULT_RTOLS.split(",")]
    settings = settings_grid(model, dts, tolerances, rtols or (), methods=methods,
                             options=axes)

    def on_run(i, n, label):
        if not quiet:
            click.echo(f"[{i}/{n}] {label} …", nl=False, err=True)

    def on_done(_result, wall):
        if not quiet:
            click.echo(f" {wall:.3g} s", err=True)

    try:
        study = run_study(model, settings, reference=reference, repeats=repeats,
                          on_run=on_run, on_done=on_done)
    except ReferenceFailed as exc:
        if not quiet:
            click.echo("", err=True)
        raise click.ClickException(exc.format()) from None
    except MbsimError as exc:
        if not quiet:
            click.echo("", err=True)
        raise click.ClickException(
            f"{exc.format()}\nthe reference ODE needs an open tree: use --method hwp and "
            "--reference auto (or richardson)") from None
    click.echo(f"{model.name}: {sim.t_start:g} … {sim.t_end:g} s, {len(study.runs)} runs")
    for line in table_lines(study):
        click.echo(line)
    if output is not None:
        write_csv(study, output)
        click.echo(f"wrote {output}")
    if plot is not None:
        from mbsim.post.study_figures import study_figure

        with options.replacing(plot, "--plot") as tmp:
            study_figure(study, tmp, size)
        click.echo(f"wrote {plot}")
