"""The figure of ``mbsim study``: a work–precision diagram beside error against dt.

Left, the RMS position error of every run against its wall time (log–log), HWP and the
reference ODE in different colours and markers, each point labelled with its dt or rtol.
Right, the HWP runs' RMS error against dt (log–log) with a dt² guide: the seed paper's Fig. 6.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.ticker import NullFormatter

from mbsim.post import figures
from mbsim.solver.study import HWP, StudyResult

MARKERS = ("o", "^", "v", "D", "P", "X")  # HWP, one per Newton tolerance
ODE_MARKER = "s"
GUIDE_OFFSET = 0.4  # the dt² guide passes this factor below the finest HWP point


def _measured(study: StudyResult, method: str):
    """Runs of ``method`` with a finite, positive error (a failed run has none)."""
    return [r for r in study.runs if r.setting.method == method and r.ok
            and math.isfinite(r.rms_error) and r.rms_error > 0]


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
    hwp = _measured(study, HWP)
    ode = _measured(study, "reference")
    tolerances = sorted({r.setting.tolerance for r in hwp})
    tightest = tolerances[0] if tolerances else None
    for k, tol in enumerate(tolerances):
        runs = sorted((r for r in hwp if r.setting.tolerance == tol), key=lambda r: r.setting.dt)
        style = dict(color=figures.colour(k), marker=MARKERS[k % len(MARKERS)], ms=5, lw=1)
        label = f"HWP, tol {tol:g}"
        left.loglog([r.wall_time for r in runs], [r.rms_error for r in runs], label=label,
                    **style)
        right.loglog([r.setting.dt for r in runs], [r.rms_error for r in runs], label=label,
                     **style)
        if tol == tightest:
            for r in runs:
                left.annotate(f"{r.setting.dt:g}", (r.wall_time, r.rms_error),
                              textcoords="offset points", xytext=(4, 4), fontsize="x-small")
    if ode:
        runs = sorted(ode, key=lambda r: -r.setting.tolerance)
        left.loglog([r.wall_time for r in runs], [r.rms_error for r in runs],
                    color=figures.colour(len(tolerances)), marker=ODE_MARKER, ms=5, lw=1,
                    ls="--", label="reference ODE (DOP853)")
        for r in runs:
            left.annotate(f"rtol {r.setting.tolerance:g}", (r.wall_time, r.rms_error),
                          textcoords="offset points", xytext=(4, -9), fontsize="x-small")
    tight_runs = sorted((r for r in hwp if r.setting.tolerance == tightest),
                        key=lambda r: r.setting.dt)
    if tight_runs:
        dts = np.array([r.setting.dt for r in tight_runs])
        anchor = tight_runs[0]
        # drawn a factor GUIDE_OFFSET below the finest point, so a second-order run's line
        # stays visible beside it rather than under it
        guide = anchor.rms_error * GUIDE_OFFSET * (dts / anchor.setting.dt) ** 2
        right.loglog(dts, guide, color="0.5", ls=":", lw=1.5, label="∝ dt² (guide)")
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
