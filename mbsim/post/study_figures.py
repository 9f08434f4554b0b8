"""The figure of ``mbsim study``: a work–precision diagram beside error against dt.

Left, the RMS position error of every run against its wall time (log–log), each scheme in its
colours and markers (a fixed-step scheme, e.g. HWP, one line per tolerance; an adaptive one,
e.g. the reference ODE, dashed), each point labelled with its dt or rtol. Right, the
fixed-step runs' RMS error against dt (log–log) with a dt^p guide, p the order the first
fixed-step scheme declares (HWP: dt²): the seed paper's Fig. 6.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.ticker import NullFormatter

from mbsim.post import figures
from mbsim.solver.study import StudyResult, primary

MARKERS = ("o", "^", "v", "D", "P", "X")  # fixed-step schemes, one per tolerance
ODE_MARKER = "s"  # adaptive schemes
GUIDE_OFFSET = 0.4  # the dt^p guide passes this factor below the finest point
SUPERSCRIPTS = str.maketrans("0123456789.", "⁰¹²³⁴⁵⁶⁷⁸⁹·")


def _measured(study: StudyResult, method: str):
    """Runs of ``method`` with a finite, positive error (a failed run has none)."""
    return [r for r in study.runs if r.setting.method == method and r.ok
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
    schemes = list(dict.fromkeys(r.setting.scheme for r in study.runs))
    first = primary(study.runs)
    colour = 0
    tight_runs = []
    for sc in (s for s in schemes if s.fixed_step):
        mine = _measured(study, sc.name)
        tolerances = sorted({r.setting.tolerance for r in mine})
        tightest = tolerances[0] if tolerances else None
        for k, tol in enumerate(tolerances):
            runs = sorted((r for r in mine if r.setting.tolerance == tol),
                          key=lambda r: r.setting.dt)
            style = dict(color=figures.colour(colour), marker=MARKERS[k % len(MARKERS)], ms=5,
                         lw=1)
            colour += 1
            label = f"{sc.title()}, tol {tol:g}" if sc.tolerance else sc.title()
            left.loglog([r.wall_time for r in runs], [r.rms_error for r in runs],
                        label=label, **style)
            right.loglog([r.setting.dt for r in runs], [r.rms_error for r in runs],
                         label=label, **style)
            if tol == tightest:
                for r in runs:
                    left.annotate(f"{r.setting.dt:g}", (r.wall_time, r.rms_error),
                                  textcoords="offset points", xytext=(4, 4),
                                  fontsize="x-small")
                if sc is first:
                    tight_runs = runs
    for sc in (s for s in schemes if not s.fixed_step):
        runs = sorted(_measured(study, sc.name), key=lambda r: -r.setting.tolerance)
        if not runs:
            continue
        left.loglog([r.wall_time for r in runs], [r.rms_error for r in runs],
                    color=figures.colour(colour), marker=ODE_MARKER, ms=5, lw=1,
                    ls="--", label=sc.title())
        colour += 1
        key = sc.tolerance or "tol"
        for r in runs:
            left.annotate(f"{key} {r.setting.tolerance:g}", (r.wall_time, r.rms_error),
                          textcoords="offset points", xytext=(4, -9), fontsize="x-small")
    p = first.order() if first is not None else None
    if tight_runs and p is not None:
        dts = np.array([r.setting.dt for r in tight_runs])
        anchor = tight_runs[0]
        # drawn a factor GUIDE_OFFSET below the finest point, so a line of the scheme's
        # order stays visible beside it rather than under it
        guide = anchor.rms_error * GUIDE_OFFSET * (dts / anchor.setting.dt) ** p
        right.loglog(dts, guide, color="0.5", ls=":", lw=1.5, label=f"∝ {_power(p)} (guide)")
        right.xaxis.set_minor_formatter(NullFormatter())
        right.set_xticks(dts, [f"{d:g}" for d in dts])
    left.margins(x=0.12)  # room for the point labels at the ends
    left.set_xlabel(figures.axis_label("wall time", "s"))
    left.set_ylabel(figures.axis_label("RMS position error", "m"))
    right.set_xlabel(figures.axis_label("time step dt", "s"))
    right.set_ylabel(figures.axis_label("RMS position error", "m"))
    span = f"{study.t_start:g}–{study.t_end:g} s"
    order = (f"; observed order {study.order.slope:.2f}" if study.order is not None else "")
    figures.finish(fig, left, f"{study.model_name}: work–precision, {span}", legend=True)
    figures.finish(fig, right, f"error against dt{order}",
                   note=f"reference: {study.reference.description}", legend=True)
    figures.save(fig, path)
