"""The figure of ``mbsim study``: a work–precision diagram beside error against dt.

Left, the RMS position error of every run against its wall time (log–log), each group (a
scheme with its options, e.g. HWP order 4) in its colours and markers (a fixed-step group one
line per tolerance; an adaptive one, e.g. the reference ODE, dashed), each point labelled with
its dt or rtol. Right, the fixed-step runs' RMS error against dt (log–log), with a dt^p guide
beside each group's runs at its tightest tolerance, p the order its scheme declares with its
options (HWP: dt², order 4: dt⁴): the seed paper's Fig. 6.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.ticker import NullFormatter

from mbsim.post import figures
from mbsim.schemes import registry
from mbsim.solver.study import StudyResult

MARKERS = ("o", "^", "v", "D", "P", "X")  # fixed-step schemes, one per tolerance
ODE_MARKER = "s"  # adaptive schemes
GUIDE_OFFSET = 0.4  # the dt^p guide passes this factor below the finest point
SUPERSCRIPTS = str.maketrans("0123456789.", "⁰¹²³⁴⁵⁶⁷⁸⁹·")


def _measured(study: StudyResult, group):
    """Runs of ``group`` (method, options) with a finite, positive error (a failed run has
    none)."""
    return [r for r in study.runs if r.setting.group == group and r.ok
            and math.isfinite(r.rms_error) and r.rms_error > 0]


def _power(p) -> str:
    """``dt²`` for p = 2."""
    return "dt" + f"{p:g}".translate(SUPERSCRIPTS)


def study_figure(study: StudyResult, path: str, size: str = "slide") -> None:
    """Draw the two panels of ``study`` and save them to ``path`` (PNG, SVG or PDF).

    Parameters
    ----------
    study : StudyResult
        From :func:`mbsim.solver.study.run_study`.
    path : str
        The image; its format follows the extension.
    size : str
        One of :data:`mbsim.post.figures.SIZES`.
    """
    w, h, dpi = figures.SIZES[size]
    # two panels side by side with their own x axes (new_figure stacks rows on one x axis)
    fig, (left, right) = figures.plt.subplots(1, 2, figsize=(w, h), dpi=dpi,
                                              layout="constrained")
    groups = list(dict.fromkeys(r.setting.group for r in study.runs))
    colour = 0
    guides = []  # (runs at the tightest tolerance, declared order) of each fixed-step group
    fixed = [g for g in groups if registry.get(g[0]).fixed_step]
    for group in fixed:
        sc, options = registry.get(group[0]), dict(group[1])
        mine = _measured(study, group)
        tolerances = sorted({r.setting.tolerance for r in mine})
        tightest = tolerances[0] if tolerances else None
        for k, tol in enumerate(tolerances):
            runs = sorted((r for r in mine if r.setting.tolerance == tol),
                          key=lambda r: r.setting.dt)
            style = dict(color=figures.colour(colour), marker=MARKERS[k % len(MARKERS)], ms=5,
                         lw=1)
            colour += 1
            title = sc.title(options)
            label = f"{title}, tol {tol:g}" if sc.tolerance else title
            left.loglog([r.wall_time for r in runs], [r.rms_error for r in runs],
                        label=label, **style)
            # several groups: named in the left legend only (same colours), the right one
            # holds their guides
            right.loglog([r.setting.dt for r in runs], [r.rms_error for r in runs],
                         label=label if len(fixed) == 1 else None, **style)
            if tol == tightest:
                for r in runs:
                    left.annotate(f"{r.setting.dt:g}", (r.wall_time, r.rms_error),
                                  textcoords="offset points", xytext=(4, 4),
                                  fontsize="x-small")
                p = sc.order(options)
                if p is not None and len(runs) >= 2:
                    guides.append((runs, p))
    for group in (g for g in groups if not registry.get(g[0]).fixed_step):
        sc = registry.get(group[0])
        runs = sorted(_measured(study, group), key=lambda r: -r.setting.tolerance)
        if not runs:
            continue
        left.loglog([r.wall_time for r in runs], [r.rms_error for r in runs],
                    color=figures.colour(colour), marker=ODE_MARKER, ms=5, lw=1,
                    ls="--", label=sc.title(dict(group[1])))
        colour += 1
        key = sc.tolerance or "tol"
        for r in runs:
            left.annotate(f"{key} {r.setting.tolerance:g}", (r.wall_time, r.rms_error),
                          textcoords="offset points", xytext=(4, -9), fontsize="x-small")
    ticks = set()
    for runs, p in guides:
        dts = np.array([r.setting.dt for r in runs])
        anchor = runs[0]
        # drawn a factor GUIDE_OFFSET below the finest point, so a line of the scheme's
        # order stays visible beside it rather than under it
        guide = anchor.rms_error * GUIDE_OFFSET * (dts / anchor.setting.dt) ** p
        right.loglog(dts, guide, color="0.5", ls=":", lw=1.5, label=f"∝ {_power(p)} (guide)")
        ticks.update(dts.tolist())
    if ticks:
        dts = sorted(ticks)
        right.xaxis.set_minor_formatter(NullFormatter())
        right.set_xticks(dts, [f"{d:g}" for d in dts])
    left.margins(x=0.12)  # room for the point labels at the ends
    left.set_xlabel(figures.axis_label("wall time", "s"))
    left.set_ylabel(figures.axis_label("RMS position error", "m"))
    right.set_xlabel(figures.axis_label("time step dt", "s"))
    right.set_ylabel(figures.axis_label("RMS position error", "m"))
    span = f"{study.t_start:g}–{study.t_end:g} s"
    # several groups: their observed orders in the order of the legend
    order = ("" if not study.orders else
             f"; observed order {study.orders[0].slope:.2f}" if len(study.orders) == 1 else
             "\nobserved orders " + ", ".join(f"{o.slope:.1f}" for o in study.orders))
    figures.finish(fig, left, f"{study.model_name}: work–precision, {span}", legend=True)
    figures.finish(fig, right, f"error against dt{order}",
                   note=f"reference: {study.reference.description}", legend=True)
    figures.save(fig, path)
