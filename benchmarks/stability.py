"""Stability at the extremes: the seed double pendulum pushed far from its comfortable settings.

Usage::

    python benchmarks/stability.py              # every case → docs/stability.md, ~4 min
    python benchmarks/stability.py --quick      # the 50,000 s run shortened to 500 s; no file
    python benchmarks/stability.py --out FILE   # write elsewhere

Every case starts from ``models/double_pendulum.yaml`` (seed Table 2: 2 kg and 1 kg on rods
of 5 m and 2 m, released from 30°/30°) and changes one thing: the time step (1e-5 … 0.5 s),
the mass ratio (1e-6 … 1e6), the length ratio (1e-3 … 1e3), an inverted start at 180°, a
whirling start at 50 rad/s, a 50,000 s run, a 100-link chain, or a Newton tolerance below
round-off (1e-15). Each runs through the API (``simulate`` with an ``HWPMarcher``, every step
checked for energy and constraints, no results file); beside it, where cheap, mbsim's
reference ODE (DOP853, rtol 1e-10) over the same span for its energy change.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass, replace

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common as C  # noqa: E402

from mbsim.errors import MbsimError  # noqa: E402
from mbsim.model.loader import load_model  # noqa: E402
from mbsim.model.types import GROUND, Body, InitialState, Joint, Model  # noqa: E402
from mbsim.solver.driver import simulate  # noqa: E402
from mbsim.solver.hwp import HWPMarcher  # noqa: E402
from mbsim.solver.reference import ReferenceMarcher  # noqa: E402

SEED = os.path.join(C.ROOT, "models", "double_pendulum.yaml")
OUT = os.path.join(C.ROOT, "docs", "stability.md")
MAX_STEPS = 100_000  # per short case: t_end = min(SPAN, MAX_STEPS · dt)
SPAN = 50.0  # s, the span of the short cases
LONG_SPAN = 50_000.0  # s
CHAIN_LINKS = 100
CHAIN_STEPS = 5000  # 50 s of a 600-unknown chain (the elimination plan makes it O(n) per step)
ODE_RTOL = 1e-10  # the comparison ODE (atol 1e-2 rtol, the reference marcher's default)
ODE_MAX_SPAN = 50.0  # s: the ODE comparison only where it is cheap
# what counts as looking wrong (flagged in the notes column)
FLAG_ENERGY = 1e-6
FLAG_VIOLATION = 1e-9  # m
FLAG_SUBSTEPS = 0.01  # fraction of steps that were sub-stepped


@dataclass
class Case:
    group: str
    name: str
    settings: str
    model: Model
    ode: bool = True  # also run the reference ODE for its energy change
    ode_note: str = "not run (cost)"  # the ODE column where it is not run


def chain(seed: Model, masses, lengths, angles, rates=None, names=None) -> Model:
    """``seed`` with its bodies and joints replaced by a chain from the origin.

    Joint i hangs body i from body i−1 (ground for i = 0); angles from straight down (rad),
    rates (rad/s). With two links the seed's names are kept, so its section still applies.
    """
    n = len(masses)
    rates = [0.0] * n if rates is None else list(rates)
    if names is None:
        bodies_n, joints_n = [f"b{i}" for i in range(n)], [f"j{i}" for i in range(n)]
    else:
        bodies_n, joints_n = names
    bodies = tuple(Body(b, float(m)) for b, m in zip(bodies_n, masses))
    joints = tuple(Joint(joints_n[i], GROUND if i == 0 else bodies_n[i - 1], bodies_n[i],
                         float(lengths[i]), at=(0.0, 0.0) if i == 0 else None)
                   for i in range(n))
    pos, vel = np.zeros((n, 2)), np.zeros((n, 2))
    p, v = np.zeros(2), np.zeros(2)
    for i in range(n):
        th, w, length = angles[i], rates[i], lengths[i]
        p = p + length * np.array([math.sin(th), -math.cos(th)])
        v = v + length * w * np.array([math.cos(th), math.sin(th)])
        pos[i], vel[i] = p, v
    initial = InitialState(tuple(map(float, angles)), tuple(map(float, rates)),
                           tuple(map(tuple, pos.tolist())), tuple(map(tuple, vel.tolist())))
    sections = seed.sections if names is not None else ()
    return replace(seed, bodies=bodies, joints=joints, initial=initial, sections=sections)


def cases(quick: bool) -> list[Case]:
    seed = load_model(SEED).with_output(every=1)
    names = ([b.name for b in seed.bodies], [j.name for j in seed.joints])
    m1, m2 = (b.mass for b in seed.bodies)
    l1, l2 = (j.length for j in seed.joints)
    a30 = math.radians(30)

    def two(masses=(m1, m2), lengths=(l1, l2), angles=(a30, a30), rates=(0.0, 0.0)):
        return chain(seed, masses, lengths, angles, rates, names)

    def short(model, dt=0.01, **sim):
        return model.with_simulation(dt=dt, t_end=min(SPAN, MAX_STEPS * dt), **sim)

    out = []
    for dt in (1e-5, 1e-4, 1e-3, 1e-2, 0.05, 0.1, 0.2, 0.5):
        m = short(seed, dt)
        out.append(Case("time step", f"dt {dt:g} s", f"dt {dt:g}, {m.simulation.t_end:g} s", m))
    for ratio in (1e-6, 1e-3, 1e3, 1e6):
        out.append(Case("mass ratio", f"m_lower/m_upper {ratio:g}",
                        f"{m1:g} kg / {m1 * ratio:g} kg, dt 0.01, {SPAN:g} s",
                        short(two(masses=(m1, m1 * ratio)))))
    # the failing extreme again at a looser tolerance (the workaround the message suggests)
    out.append(Case("mass ratio", "m_lower/m_upper 1e+06, tol 1e-8",
                    f"{m1:g} kg / {m1 * 1e6:g} kg, dt 0.01, tolerance 1e-8, {SPAN:g} s",
                    short(two(masses=(m1, m1 * 1e6)), tolerance=1e-8), ode=False,
                    ode_note="as above (the ODE has no Newton tolerance)"))
    for ratio in (1e-3, 1e-2, 1e2, 1e3):
        out.append(Case("length ratio", f"L_lower/L_upper {ratio:g}",
                        f"{l1:g} m / {l1 * ratio:g} m, dt 0.01, {SPAN:g} s",
                        short(two(lengths=(l1, l1 * ratio)))))
    out.append(Case("start", "inverted 180°/180°", f"dt 0.01, {SPAN:g} s",
                    short(two(angles=(math.pi, math.pi)))))
    out.append(Case("start", "inverted 180°/179°", f"dt 0.01, {SPAN:g} s",
                    short(two(angles=(math.pi, math.radians(179))))))
    for dt in (0.01, 0.001):
        out.append(Case("start", f"whirling 50 rad/s, dt {dt:g}",
                        f"30°/30°, both 50 rad/s, dt {dt:g}, {min(SPAN, MAX_STEPS * dt):g} s",
                        short(two(rates=(50.0, 50.0)), dt)))
    long_span = 500.0 if quick else LONG_SPAN
    out.append(Case("long run", f"{long_span:,.0f} s", f"dt 0.01, {long_span:,.0f} s",
                    seed.with_simulation(t_end=long_span), ode=False))
    n = CHAIN_LINKS
    ch = chain(seed, [3.0 / n] * n, [7.0 / n] * n, [a30] * n)
    out.append(Case("chain", f"{n}-link chain", f"{n} × ({3 / n:g} kg, {7 / n:g} m), 30°, "
                    f"dt 0.01, {CHAIN_STEPS} steps",
                    ch.with_simulation(t_end=CHAIN_STEPS * 0.01), ode=False))
    out.append(Case("tolerance", "tolerance 1e-15", f"dt 0.01, {SPAN:g} s",
                    short(seed, tolerance=1e-15)))
    return out


def run_hwp(model: Model) -> dict:
    t0 = time.perf_counter()
    s = simulate(model, None, marcher=HWPMarcher(model))
    total = time.perf_counter() - t0
    c = s.counters
    steps = int(c.get("steps", 0))
    st = s.status
    if st.state == "finished":
        status = "complete"
        if c.get("pivoted_steps"):
            status += (f"; {c['pivoted_steps']:,} steps solved again with the pivoting "
                       "dense LU")
        if c.get("roundoff_steps"):
            status += (f"; warning: {c['roundoff_steps']:,} steps stopped at the round-off "
                       "floor above the tolerance")
    else:
        status = f"failed: {st.message} (try: {st.remedy})"
    return dict(status=status, ok=st.state == "finished", wall=s.wall_time, total=total,
                steps=steps, substepped=int(c.get("substepped_steps", 0)),
                substeps=int(c.get("substeps", 0)),
                it_mean=c.get("iterations", 0) / steps if steps else float("nan"),
                it_max=int(c.get("max_iterations", 0)), energy=s.energy_change,
                violation=s.max_violation, t_reached=s.t_reached,
                us_step=1e6 * s.wall_time / steps if steps else float("nan"))


def run_ode(model: Model) -> str:
    try:
        s = simulate(model, None, marcher=ReferenceMarcher(model, rtol=ODE_RTOL))
    except MbsimError as exc:  # e.g. not an open tree: a finding, not a crash
        return f"failed: {exc}"
    if s.status.state != "finished":
        return f"failed at t = {s.t_reached:.4g} s: {s.status.message}"
    return f"{s.energy_change:.1e} ({s.wall_time:.2g} s)"


def notes(r: dict) -> str:
    flags = []
    if not r["ok"]:
        flags.append("**failed**")
    if r["energy"] > FLAG_ENERGY:
        flags.append(f"ΔE/E0 > {FLAG_ENERGY:g}")
    if r["violation"] > FLAG_VIOLATION:
        flags.append(f"violation > {FLAG_VIOLATION:g} m")
    if r["steps"] and r["substepped"] > FLAG_SUBSTEPS * r["steps"]:
        flags.append(f"{100 * r['substepped'] / r['steps']:.0f}% of steps sub-stepped")
    return "; ".join(flags)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="the long run over 500 s instead of 50,000 s; writes no file "
                         "unless --out is given")
    ap.add_argument("--out", help=f"Markdown file (default {os.path.relpath(OUT, C.ROOT)})")
    args = ap.parse_args(argv)
    out = args.out or (None if args.quick else OUT)
    info = C.machine()
    HWPMarcher(load_model(SEED)).prepare()  # compile or load the kernels once, untimed
    rows = []
    for case in cases(args.quick):
        print(f"{case.group}: {case.name} …", end=" ", flush=True, file=sys.stderr)
        r = run_hwp(case.model)
        ode = run_ode(case.model) if case.ode and case.model.simulation.t_end <= ODE_MAX_SPAN \
            else case.ode_note
        print(f"{r['total']:.2f} s, {r['status'][:90]}", file=sys.stderr)
        rows.append([case.group, case.name, case.settings, r["status"], f"{r['wall']:.3g}",
                     f"{r['steps']:,}", f"{r['us_step']:.3g}",
                     f"{r['substepped']:,}" + (f" ({r['substeps']:,} sub-steps)"
                                               if r["substepped"] else ""),
                     f"{r['it_mean']:.2f} / {r['it_max']}", f"{r['energy']:.1e}",
                     f"{r['violation']:.1e}", ode, notes(r)])
    lines = [
        "<!-- DO NOT EDIT. THIS FILE IS AUTOMATICALLY GENERATED by "
        f"`{C.command_line()}`. -->",
        "",
        "# Stability at the extremes",
        "",
        *C.machine_lines(info, C.command_line()),
        "",
        "Each case is the seed double pendulum (`models/double_pendulum.yaml`: 2 kg and 1 kg "
        "on rods of 5 m and 2 m from 30°/30°, Newton tolerance 1e-10) with one thing changed, "
        "run by HWP through the API (`simulate` with `HWPMarcher`, every step checked, no "
        "results file). Short cases run 50 s, or 100,000 steps where dt is small.",
        "",
        *C.md_table(["group", "case", "settings", "status", "wall (s)", "steps", "µs/step",
                     "sub-stepped steps", "Newton it mean / max", "ΔE/E0", "max violation (m)",
                     f"reference ODE ΔE/E0 (DOP853 rtol {ODE_RTOL:g}; wall)", "looks wrong"],
                    rows),
        "",
        "Notes",
        "",
        "- ΔE/E0 = max over every step of |E − E0| / |E0|, potential zero with every rod "
        "hanging along gravity; violation = max over steps and joints of | |d_j| − L_j |.",
        "- Wall time excludes kernel loading (`RunSummary.wall_time`); each case runs once on "
        "a shared machine, so µs/step is indicative.",
        f"- The {CHAIN_LINKS}-link chain solves a Newton system of "
        f"{4 * CHAIN_LINKS + 2 * CHAIN_LINKS} unknowns per iteration with the tree "
        "elimination plan (docs/derivation.md §7), O(n) per step; the count of steps that "
        "fell back to the pivoting dense LU is in the status column when it is not zero.",
        "- The tolerance 1e-15 case is below what float64 resolves: steps whose update reaches "
        "the round-off floor and stops shrinking are accepted and counted (the status says "
        "how many), so the run ends instead of looping.",
        f"- 'looks wrong' flags ΔE/E0 > {FLAG_ENERGY:g}, violation > {FLAG_VIOLATION:g} m, "
        f"more than {100 * FLAG_SUBSTEPS:g}% of steps sub-stepped, and failures.",
        "- The reference ODE is skipped for the long run and the chain (cost).",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if out:
        with open(out, "w") as f:
            f.write(text)
        print(f"wrote {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
