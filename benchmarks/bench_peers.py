"""Speed against accuracy: mbsim HWP beside scipy, MuJoCo, Exudyn and a hand-written RK4.

    python benchmarks/bench_peers.py            # full: 500 s of both seed cases (~12 min)
    python benchmarks/bench_peers.py --quick    # smoke check: 20 s, one repeat, no file

For both seed cases (Table 2: 30°/30° nonlinear, 90°/90° chaotic), in one process and
round-robin (every run once per repeat, best of ``--repeats``), it times:

* mbsim HWP at several dt, at order 2 (the paper's step) and at orders 4 and 6 (symmetric
  compositions of it: triple jump and Suzuki, Kahan-Li): ``simulate(model)`` whole, and the
  compiled loop alone (``HWPMarcher.advance`` after a one-step warm-up, as bench_engine.py
  does);
* scipy ``solve_ivp`` (RK45, DOP853, Radau, LSODA at several rtol) on the seed's Eq. (13),
  with a plain Python right-hand side (common.eq13_rhs) and a numba-compiled one
  (peers/ode.py);
* MuJoCo (peers/mujoco_pendulum.py): an MJCF of the same pendulum, RK4 and implicitfast at
  several dt, stepped by ``mujoco.rollout`` (no Python per step);
* Exudyn (peers/exudyn_pendulum.py): mass points with distance constraints and its implicit
  generalized-α (the same class of formulation as mbsim), and its minimum-coordinate
  KinematicTree with the adaptive DOPRI5;
* a hand-written numba RK4 loop on Eq. (13): the floor a code specialised to this 2-DOF
  problem reaches.

Accuracy: RMS bob position error against DOP853 at rtol 1e-13 over 0–4.86 s (the seed's
window, one period of the slow mode) and over the whole run, the time the lower bob's error
first exceeds 0.1 m, and the fractional energy change from each tool's own samples with one
energy definition. Every run's wall and CPU time (process time) is kept, each the best of
the repeats. A missing peer (``pip install '.[bench]'``) is skipped with a note.
Every number is measured in the run; the results go to benchmarks/RESULTS.md and stdout.
"""
from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_engine as BE  # noqa: E402  (reuse its mbsim runners)
import common as C  # noqa: E402
from peers import Run, missing, ode  # noqa: E402

from mbsim.model.loader import load_model  # noqa: E402
from mbsim.schemes import composition as COMP  # noqa: E402
from mbsim.solver.driver import chunk_samples, simulate  # noqa: E402
from mbsim.solver.hwp import HWPMarcher  # noqa: E402

HWP_DTS = (0.02, 0.01, 0.005, 0.002, 0.001, 0.0005)  # order 2 (the paper's step)
# (composition, dts): order 2, and the order-4 and order-6 compositions of the same step over
# dts that land in every band (every dt divides 500 s; the largest ones are where the error
# leaves the widest band or Newton needs many iterations)
PLAIN = "+plain"  # a composition's name with this: its plain summation
HWP_RUNS = (("midpoint", HWP_DTS),
            ("triple-jump", (0.125, 0.1, 0.08, 0.0625, 0.05, 0.025, 0.02, 0.01)),
            ("suzuki", (0.25, 0.2, 0.125, 0.1, 0.05, 0.04, 0.025, 0.02, 0.016, 0.01)),
            ("kahan-li", (0.5, 0.4, 0.3125, 0.25, 0.2, 0.16, 0.125, 0.1, 0.08, 0.0625, 0.05,
                          0.04)),
            # plain summation (derivation §18.7) beside the default compensated one, where
            # the bands are won: 10-16 % faster, its energy over 500 s still ~1e-14
            ("suzuki" + PLAIN, (0.2, 0.125, 0.1)),
            ("kahan-li" + PLAIN, (0.25, 0.2, 0.16, 0.125, 0.0625, 0.05)))
SCIPY_METHODS = ("RK45", "DOP853", "Radau", "LSODA")
# DOP853 and LSODA also at 1e-8 (and DOP853 at 1e-9): the settings that reach 1e-6 m
SCIPY_RTOLS = {"RK45": (1e-4, 1e-7, 1e-10), "DOP853": (1e-4, 1e-7, 1e-8, 1e-9, 1e-10),
               # Radau (implicit, finite-difference Jacobian) is the least suited of the four
               # to this non-stiff problem: at rtol 1e-7 it takes 12-14 s per 500 s run
               # (chaotic case), a third of the whole benchmark, and at 1e-10 minutes; it
               # never wins a band
               "Radau": (1e-4,),
               "LSODA": (1e-4, 1e-7, 1e-8, 1e-10)}
ATOL_PER_RTOL = 1e-2  # angles and rates are O(1): as mbsim's reference method
MUJOCO_RUNS = (("RK4", 0.05), ("RK4", 0.04), ("RK4", 0.025), ("RK4", 0.02), ("RK4", 0.01),
               ("RK4", 0.005), ("RK4", 0.002),
               ("implicitfast", 0.01), ("implicitfast", 0.002), ("implicitfast", 0.0005))
EXUDYN_GA_DTS = (0.02, 0.01, 0.005, 0.002)
# a fine sweep, so each band has the peer's own best setting; rtol 2e-3 in the nonlinear
# case only: in the chaotic one 2e-3 (and 3e-3) drive DOPRI5 to its minimum step size
# (Exudyn warns) and a run takes minutes
EXUDYN_TREE_RTOLS = (1e-3, 3e-4, 1e-4, 1e-5, 2e-6, 1e-6, 1e-7, 2e-8, 1e-8, 1e-10)
EXUDYN_TREE_EXTRA = {"nonlinear": (2e-3,)}
RK4_DTS = (0.05, 0.04, 0.02, 0.01, 0.005, 0.002)
TRUTH_RTOL, TRUTH_ATOL = BE.TRUTH_RTOL, BE.TRUTH_ATOL
SHORT = 4.86  # s: the seed's accuracy window (the slow mode's period)
DIVERGE = BE.DIVERGE  # m
BANDS = (1e-1, 1e-2, 1e-4, 1e-6)  # m, RMS position error
MUST_BANDS = (1e-2, 1e-4, 1e-6)  # issue 14: mbsim the fastest tool in each
TIGHT = 1e-6  # m: ... and faster than Exudyn's DOPRI5 to it,
ENERGY_FACTOR = 1e4  # with this many times smaller an energy change
SAMPLE = 0.01  # s: every peer is sampled on this grid (or its own coarser step)
# Configurations seen to stop on this model, run once per case over DIAG_T s (not timed
# for the tables): Exudyn's generalized-α with spectral radius 1, its Newmark trapezoidal
# rule, and its explicit DOPRI5 on the maximum-coordinate model.
DIAG_T = 40.0

MBSIM, FLOOR = "mbsim", "hand-written RK4"


@dataclass
class Job:
    key: tuple
    tool: str  # mbsim | scipy | MuJoCo | Exudyn | hand-written RK4
    method: str
    settings: str
    thunk: Callable[[], Run]
    simulated: float = 0.0  # s covered by the timed part (set from t_end)


# -- runners: each returns a peers.Run --------------------------------------------------
def hwp_options(comp: str) -> dict:
    """simulate()/HWPMarcher options: none for the paper's step (the order-2 default); a
    name ending in PLAIN: that composition with plain summation."""
    if comp == "midpoint":
        return {}
    name = comp.removesuffix(PLAIN)
    return {"composition": name} | ({"summation": "plain"} if name != comp else {})


def hwp_name(comp: str) -> str:
    name = comp.removesuffix(PLAIN)
    c = COMP.COMPOSITIONS[name]
    return f"order {c.order}" + ("" if c.stages == 1 else f" {name} ({c.stages} sub-steps"
                                 + (", plain summation)" if name != comp else ")"))


def mbsim_simulate(model, comp) -> Run:
    """The whole ``simulate(model)`` (no sink), as bench_engine's runner; a failure reported."""
    t0, c0 = time.perf_counter(), time.process_time()
    s = simulate(model, method="hwp", **hwp_options(comp))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    status = ("finished" if s.status.state == "finished"
              else f"stopped: {s.status.code}: {s.status.message[:120]}")
    return Run(wall, None, None, None, None, None, steps=s.counters["steps"], status=status,
               cpu=cpu, info={"de_mbsim": s.energy_change})


def mbsim_loop(model, comp) -> Run:
    """HWPMarcher.advance alone after a one-step warm-up (bench_engine.run_inloop, with the
    composition and without its assertion that the run finishes)."""
    mk = HWPMarcher(model, **hwp_options(comp))
    first = mk.initial_sample()
    warm, _, st = mk.advance(1)
    steps0 = mk.counters["steps"]
    n = chunk_samples(model.output.every)
    chunks = [first, warm]
    t0, c0 = time.perf_counter(), time.process_time()
    while not st.done:
        ch, _, st = mk.advance(n)
        chunks.append(ch)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    status = "finished" if st.state == "finished" else f"stopped: {st.code}: {st.message[:120]}"
    t = np.concatenate([c.time for c in chunks])
    pos = np.concatenate([c.position for c in chunks])
    vel = np.concatenate([c.velocity for c in chunks])
    c = mk.counters
    return Run(wall, t, pos[:, 0], pos[:, 1], vel[:, 0], vel[:, 1],
               steps=c["steps"] - steps0, status=status, cpu=cpu,
               info={"t_from": float(warm.time[-1]), "it": c["iterations"] / max(c["steps"], 1)})


def scipy_run(fun, method, rtol, y0, t_end, grid) -> Run:
    t0, c0 = time.perf_counter(), time.process_time()
    sol = solve_ivp(fun, (0.0, t_end), y0, method=method, t_eval=grid, rtol=rtol,
                    atol=ATOL_PER_RTOL * rtol, dense_output=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    y = sol.y
    from peers import bobs_from_angles
    up, lo, vup, vlo = bobs_from_angles(y[0], y[1], y[2], y[3], C.L1, C.L2)
    status = "finished" if sol.status == 0 else f"stopped: {sol.message}"
    return Run(wall, sol.t, up, lo, vup, vlo, steps=None, status=status, cpu=cpu,
               info={"nfev": sol.nfev})


def every_of(dt: float) -> int:
    return max(1, int(round(SAMPLE / dt)))


def build_jobs(case, model, y0, deg, t_end, grid, notes) -> list[Job]:
    jobs: list[Job] = []
    for comp, dts in HWP_RUNS:
        for dt in dts:
            m = model.with_simulation(dt=dt).with_output(every=every_of(dt))
            settings = f"{hwp_name(comp)}, dt {dt:g}, tol {m.simulation.tolerance:g}"
            jobs.append(Job(("hwp", comp, dt), MBSIM, "HWP `simulate`", settings,
                            lambda m=m, c=comp: mbsim_simulate(m, c)))
            jobs.append(Job(("loop", comp, dt), MBSIM, "HWP `advance` loop", settings,
                            lambda m=m, c=comp: mbsim_loop(m, c)))
    for rhs_name, fun in (("Python", C.eq13_rhs), ("numba", ode.rhs)):
        for meth in SCIPY_METHODS:
            for rtol in SCIPY_RTOLS[meth]:
                jobs.append(Job(("scipy", rhs_name, meth, rtol), "scipy",
                                f"`solve_ivp` {meth}, {rhs_name} RHS",
                                f"rtol {rtol:g}, atol {ATOL_PER_RTOL * rtol:g}",
                                lambda f=fun, me=meth, r=rtol: scipy_run(f, me, r, y0, t_end,
                                                                         grid)))
    note = missing("mujoco")
    if note:
        notes.append(f"MuJoCo: {note}.")
    else:
        from peers import mujoco_pendulum as MJ
        for integ, dt in MUJOCO_RUNS:
            jobs.append(Job(("mujoco", integ, dt), "MuJoCo", f"{integ}, `rollout`",
                            f"dt {dt:g}, bob inertia {MJ.INERTIA:g} kg m²",
                            lambda i=integ, d=dt: MJ.run(deg, t_end, i, d, SAMPLE)))
    note = missing("exudyn")
    if note:
        notes.append(f"Exudyn: {note}.")
    else:
        from peers import exudyn_pendulum as EX
        for dt in EXUDYN_GA_DTS:
            jobs.append(Job(("exu-ga", dt), "Exudyn",
                            "mass points + distance constraints, generalized-α",
                            f"dt {dt:g}, spectral radius 0.9 (default), index 3",
                            lambda d=dt: EX.run_mass_points(deg, t_end, d, sample=SAMPLE)))
        for rtol in sorted(EXUDYN_TREE_RTOLS + EXUDYN_TREE_EXTRA.get(case, ()), reverse=True):
            jobs.append(Job(("exu-tree", rtol), "Exudyn", "KinematicTree, DOPRI5 (adaptive)",
                            f"rtol {rtol:g}, atol {ATOL_PER_RTOL * rtol:g}",
                            lambda r=rtol: EX.run_tree(deg, t_end, r, atol_per_rtol=ATOL_PER_RTOL,
                                                       sample=SAMPLE)))
    for dt in RK4_DTS:
        jobs.append(Job(("rk4", dt), FLOOR, "RK4 on Eq. 13, numba loop", f"dt {dt:g}",
                        lambda d=dt: ode.run_rk4(y0, t_end, d, max(SAMPLE, d))))
    for j in jobs:
        j.simulated = t_end
    return jobs


# -- accuracy --------------------------------------------------------------------------
def errors(truth, t, up, lo):
    """Per sample: combined error sqrt((|Δr_up|² + |Δr_lo|²)/2) and the lower bob's |Δr|."""
    th = truth.sol(t)
    tu, tl = C.positions(th[0], th[1])
    eu2 = np.sum((up - tu) ** 2, axis=-1)
    el2 = np.sum((lo - tl) ** 2, axis=-1)
    return np.sqrt(0.5 * (eu2 + el2)), np.sqrt(el2)


def accuracy(truth, run: Run, t_end: float) -> dict:
    t, up, lo = run.on_grid if run.on_grid is not None else (run.t, run.up, run.lo)
    if t is None or len(t) == 0:
        return {"short": np.nan, "long": np.nan, "tdiv": None, "de": np.nan, "reached": 0.0}
    e, el = errors(truth, t, up, lo)
    short = t <= SHORT + 1e-9
    over = np.flatnonzero(el > DIVERGE)
    de = C.frac_energy_change(C.energy_xy(run.up, run.lo, run.vup, run.vlo))
    return {"short": float(np.sqrt(np.mean(e[short] ** 2))),
            "long": float(np.sqrt(np.mean(e ** 2))),
            "tdiv": float(t[over[0]]) if len(over) else None,
            "de": de, "reached": float(t[-1])}


# -- one case --------------------------------------------------------------------------
def bench_case(case, path, deg, t_end, repeats, log, notes):
    model = load_model(os.path.join(C.ROOT, path)).with_simulation(t_end=t_end)
    y0 = C.y0_of(deg)
    assert np.allclose(model.initial.angle, y0[:2]), "model and Table 2 disagree"
    t0 = time.perf_counter()
    truth = solve_ivp(ode.rhs, (0.0, t_end), y0, method="DOP853", rtol=TRUTH_RTOL,
                      atol=TRUTH_ATOL, dense_output=True)
    log(f"[{case}] truth: DOP853 rtol {TRUTH_RTOL:g}, {time.perf_counter() - t0:.1f} s, "
        f"{truth.nfev} evaluations")
    grid = BE.grid_of(t_end, SAMPLE)
    jobs = build_jobs(case, model, y0, deg, t_end, grid, notes)
    for comp, _ in HWP_RUNS:  # load (or compile) mbsim's kernels for every composition
        mbsim_simulate(model.with_simulation(t_end=0.1), comp)
    best: dict = {}
    walls: dict = {}
    cpus: dict = {}
    for rep in range(repeats):
        r0 = time.perf_counter()
        for j in jobs:
            run = j.thunk()
            walls.setdefault(j.key, []).append(run.wall)
            cpus.setdefault(j.key, []).append(run.cpu)
            if j.key not in best or run.wall < best[j.key].wall:
                best[j.key] = run
        log(f"[{case}] repeat {rep + 1}/{repeats}: {len(jobs)} runs, "
            f"{time.perf_counter() - r0:.0f} s")
    results = {}
    for j in jobs:
        run = best[j.key]
        run.cpu = min(cpus[j.key])  # best of the repeats too (not always the same repeat)
        src = best[("loop",) + j.key[1:]] if j.key[0] == "hwp" else run
        acc = accuracy(truth, src, t_end)
        simulated = t_end - run.info.get("t_from", 0.0)
        if run.status != "finished":
            simulated = acc["reached"]
        results[j.key] = (j, run, acc, simulated)
    diag = diagnostics(deg, min(DIAG_T, t_end), log) if not missing("exudyn") else []
    e_truth = C.frac_energy_change(C.energy(truth.sol(grid)))
    return results, walls, truth, e_truth, diag


def diagnostics(deg, t_end, log):
    """Exudyn configurations reported to stop on this model: run once, report where."""
    from peers import exudyn_pendulum as EX
    out = []
    for label, kw in (("generalized-α, spectral radius 1", dict(spectral_radius=1.0,
                                                                 adaptive=False)),
                      ("Newmark trapezoidal (β 1/4, γ 1/2)", dict(newmark=True,
                                                                  adaptive=False)),
                      ("explicit DOPRI5 on the mass-point model", dict(solver="DOPRI5"))):
        run = EX.run_mass_points(deg, t_end, 0.01, sample=SAMPLE, **kw)
        log(f"  Exudyn {label}: {run.status} ({run.wall:.1f} s)")
        out.append((label, run))
    return out


# -- report ----------------------------------------------------------------------------
def fmt_e(x) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.2e}"


def case_table(results, t_end, e_truth, truth) -> list[str]:
    header = ["tool", "method", "settings", "wall (s)", "CPU (s)", "fraction of real time",
              "steps / nfev", f"RMS error 0–{SHORT:g} s (m)", f"RMS error 0–{t_end:g} s (m)",
              f"lower error > {DIVERGE:g} m at (s)", "max ΔE/E0", "status"]
    rows = []
    for key, (j, run, acc, simulated) in results.items():
        settings = j.settings
        if key[0] == "loop":
            settings += f"; Newton it/step {run.info['it']:.2f}"
        count = (f"{run.steps:,}" if run.steps else "—")
        if "nfev" in run.info:
            count = f"nfev {run.info['nfev']:,}"
        tdiv = (f"{acc['tdiv']:.1f}" if acc["tdiv"] is not None
                else (f"never (≤ {acc['reached']:g})" if acc["reached"] else "—"))
        rows.append([j.tool, j.method, settings, f"{run.wall:.3f}",
                     f"{run.cpu:.3f}" if run.cpu is not None else "—",
                     f"{run.wall / simulated:.2e}" if simulated else "—", count,
                     fmt_e(acc["short"]), fmt_e(acc["long"]), tdiv, fmt_e(acc["de"]),
                     run.status])
    rows.append(["truth", "`solve_ivp` DOP853, numba RHS (not timed)",
                 f"rtol {TRUTH_RTOL:g}, atol {TRUTH_ATOL:g}", "—", "—", "—",
                 f"nfev {truth.nfev:,}", "0", "0", "—", fmt_e(e_truth), "finished"])
    return C.md_table(header, rows)


def label(j: Job) -> str:
    return f"{j.tool}: {j.method}, {j.settings}"


def clock_of(run: Run, clock: str) -> float:
    return run.wall if clock == "wall" else run.cpu


def band_pick(results, window: str, band: float, clock: str) -> dict:
    """Among finished runs within ``band`` (RMS over ``window``), by ``clock``: the fastest
    peer, mbsim's fastest `simulate` at any order and at order 2, the fastest Exudyn
    KinematicTree DOPRI5, and the hand-written floor. Each an (Job, Run, accuracy) or None."""
    inb = [(j, run, acc) for j, run, acc, _ in results.values()
           if run.status == "finished" and j.key[0] != "loop" and np.isfinite(acc[window])
           and acc[window] <= band]

    def fastest(pred):
        xs = [x for x in inb if pred(x[0])]
        return min(xs, key=lambda x: clock_of(x[1], clock)) if xs else None

    return {"band": band,
            "peer": fastest(lambda j: j.tool not in (MBSIM, FLOOR)),
            "mbsim": fastest(lambda j: j.tool == MBSIM),
            "order2": fastest(lambda j: j.tool == MBSIM and j.key[1] == "midpoint"),
            "dopri5": fastest(lambda j: j.key[0] == "exu-tree"),
            "floor": fastest(lambda j: j.tool == FLOOR)}


def ratio_text(r) -> str:
    return "—" if r is None else f"{r:.2f}× " + ("slower" if r > 1 else "(faster)")


def bands_table(results, window: str, t_end: float, clock: str = "wall") -> list[str]:
    """Per band: the fastest run (any tool but the hand-written floor), the fastest peer,
    mbsim's fastest (`simulate`, whole run) at any order and at order 2, its ratio, and the
    floor."""
    rows = []
    for band in BANDS:
        p = band_pick(results, window, band, clock)
        fastest, mbest, m2, floor = p["peer"], p["mbsim"], p["order2"], p["floor"]
        overall = min([x for x in (fastest, mbest) if x], key=lambda x: clock_of(x[1], clock),
                      default=None)
        ratio = (clock_of(mbest[1], clock) / clock_of(fastest[1], clock)
                 if (fastest and mbest) else None)
        rows.append([
            f"≤ {band:g} m",
            label(overall[0]) if overall else "none",
            f"{label(fastest[0])} ({fmt_e(fastest[2][window])} m)" if fastest else "none",
            f"{clock_of(fastest[1], clock):.3f}" if fastest else "—",
            f"{mbest[0].settings} ({fmt_e(mbest[2][window])} m)" if mbest else "none",
            f"{clock_of(mbest[1], clock):.3f}" if mbest else "—",
            ratio_text(ratio),
            (f"dt {m2[0].key[2]:g}: {clock_of(m2[1], clock):.3f}" if m2
             else f"none (finest dt {min(HWP_DTS):g})"),
            f"{floor[0].settings}: {clock_of(floor[1], clock):.4f}" if floor else "—",
            f"{clock_of(mbest[1], clock) / clock_of(floor[1], clock):.0f}×"
            if (mbest and floor) else "—"])
    header = ["band (RMS, " + ("0–4.86 s" if window == "short" else f"0–{t_end:g} s") + ")",
              "fastest run (mbsim included)", "fastest peer (its RMS)", f"peer {clock} (s)",
              "fastest mbsim HWP `simulate` (its RMS)", f"mbsim {clock} (s)",
              "mbsim / fastest peer", f"mbsim order 2 {clock} (s)",
              f"hand-written RK4 floor {clock} (s)", "mbsim / floor"]
    return C.md_table(header, rows)


def exudyn_comparison(results, case) -> list[str]:
    """mbsim HWP (order 2) against Exudyn's maximum-coordinate generalized-α at the same dt."""
    lines = []
    rows = []
    for dt in EXUDYN_GA_DTS:
        ex, mb, lp = (results.get(k) for k in (("exu-ga", dt), ("hwp", "midpoint", dt),
                                                ("loop", "midpoint", dt)))
        if not (ex and mb and lp):
            continue
        _, exr, exa, _ = ex
        _, mbr, mba, _ = mb
        _, lpr, _, _ = lp
        tr = exr.wall / mbr.wall
        win = "long" if case == "nonlinear" else "short"
        er = exa[win] / mba[win]
        enr = exa["de"] / mba["de"] if mba["de"] > 0 else np.inf
        verdict = ("met" if tr >= 3 and er > 1 and enr >= 1e6 else "NOT met") \
            if dt == 0.01 else ""
        rows.append([f"{dt:g}", f"{exr.wall:.3f}", f"{mbr.wall:.3f} ({lpr.wall:.3f})",
                     f"{tr:.1f}×", f"{fmt_e(exa[win])} / {fmt_e(mba[win])}", f"{er:.2f}×",
                     f"{fmt_e(exa['de'])} / {fmt_e(mba['de'])}", f"{enr:.1e}×", verdict])
    if not rows:
        return ["Exudyn not installed: no maximum-coordinate comparison.", ""]
    win_name = "0–500 s" if case == "nonlinear" else "0–4.86 s (chaotic: 500 s is decorrelated)"
    lines += C.md_table(
        ["dt (s)", "Exudyn wall (s)", "mbsim order 2 `simulate` (`advance`) wall (s)",
         "time Exudyn / mbsim", f"RMS error {win_name}: Exudyn / mbsim (m)", "error ratio",
         "max ΔE/E0: Exudyn / mbsim", "energy ratio", "target at dt 0.01 (≥3×, >1×, ≥1e6×)"],
        rows)
    return lines + [""]


def main(argv=None):
    args, t_end, repeats, out = C.timing_args(__doc__, "RESULTS.md", argv)
    started = time.perf_counter()
    log = C.log

    ode.warm_up()
    info = C.machine()
    versions = []
    for mod in ("mujoco", "exudyn"):
        if missing(mod):
            versions.append(f"{mod} not installed (skipped)")
        else:
            versions.append(f"{mod} {__import__(mod).__version__}")
    notes: list[str] = []
    lines = ["# Speed against accuracy: mbsim HWP and its peers", ""]
    lines += C.machine_lines(info, C.command_line())
    lines += [f"- Peers: {', '.join(versions)}",
              f"- Simulated time {t_end:g} s per run; best of {repeats} (round-robin over every "
              "run, one process)", ""]
    body = []
    all_results = {}
    for case, (path, deg) in C.CASES.items():
        results, walls, truth, e_truth, diag = bench_case(case, path, deg, t_end, repeats,
                                                          log, notes)
        all_results[case] = results
        body += [f"## {case.capitalize()} case: `{path}` ({deg:g}°/{deg:g}°)", ""]
        body += case_table(results, t_end, e_truth, truth) + [""]
        body += ["### Accuracy bands: fastest tool and mbsim's ratio to it", ""]
        for window in (("long", "short") if case == "nonlinear" else ("short", "long")):
            body += bands_table(results, window, t_end) + [""]
        body += ["The same bands by CPU time (process time of the same calls, best of the "
                 "repeats):", ""]
        body += bands_table(results, "long" if case == "nonlinear" else "short", t_end,
                            clock="cpu") + [""]
        body += ["### mbsim against Exudyn in maximum coordinates (same class, same dt)", ""]
        body += exudyn_comparison(results, case)
        if diag:
            body += [f"Exudyn configurations that stop on this model (one run over "
                     f"{min(DIAG_T, t_end):g} s each, dt 0.01; the implicit ones with "
                     "Exudyn's step reduction after a failed Newton solve turned off, so they "
                     "stop at once instead of after minutes of halving the step):", ""]
            body += [f"- {lab}: {run.status}; {run.wall:.1f} s wall" for lab, run in diag]
            body += [""]
        body += ["All wall times (s), in run order: " + "; ".join(
            " ".join(f"{k:g}" if isinstance(k, float) else str(k) for k in key) + ": "
            + ", ".join(f"{w:.3f}" for w in v) for key, v in walls.items()), ""]
    if "nonlinear" in all_results:
        lines += key_findings(all_results["nonlinear"], t_end)
    lines += body
    lines += NOTES + [f"- {n}" for n in dict.fromkeys(notes)] + [""]
    C.emit(lines, out, started)


def key_findings(results, t_end) -> list[str]:
    """Issue 14's must-show, from this run: per band the fastest peer and mbsim's fastest
    (order, dt), by wall and by CPU time; at ≤ 1e-6 m mbsim against Exudyn's DOPRI5."""
    out = [f"## Key rows (nonlinear case, RMS over 0–{t_end:g} s)", ""]
    verdicts = {}
    for clock in ("wall", "cpu"):
        rows = []
        ok = True
        for band in BANDS:
            p = band_pick(results, "long", band, clock)
            f, m, m2 = p["peer"], p["mbsim"], p["order2"]
            r = clock_of(m[1], clock) / clock_of(f[1], clock) if (f and m) else None
            if band in MUST_BANDS:
                ok &= r is not None and r < 1
            rows.append([f"≤ {band:g} m",
                         f"{label(f[0])} ({fmt_e(f[2]['long'])} m)" if f else "none",
                         f"{clock_of(f[1], clock):.3f}" if f else "—",
                         f"{m[0].settings} ({fmt_e(m[2]['long'])} m)" if m else "none",
                         f"{clock_of(m[1], clock):.3f}" if m else "—",
                         f"{r:.2f}" if r is not None else "—",
                         (f"dt {m2[0].key[2]:g}: {clock_of(m2[1], clock):.3f}" if m2
                          else "none"),
                         ("yes" if r is not None and r < 1 else "no")
                         if band in MUST_BANDS else "(not required)"])
        t = band_pick(results, "long", TIGHT, clock)
        m, d = t["mbsim"], t["dopri5"]
        line = f"none in the band (mbsim: {'yes' if m else 'no'}, Exudyn DOPRI5: " \
               f"{'yes' if d else 'no'})"
        tight_ok = False
        if m and d:
            tr = clock_of(m[1], clock) / clock_of(d[1], clock)
            de_m, de_d = m[2]["de"], d[2]["de"]
            er = de_d / de_m if de_m > 0 else np.inf
            tight_ok = tr < 1 and er >= ENERGY_FACTOR
            line = (f"mbsim {m[0].settings}: {clock_of(m[1], clock):.3f} s, max ΔE/E0 "
                    f"{fmt_e(de_m)}; Exudyn {d[0].method}, {d[0].settings}: "
                    f"{clock_of(d[1], clock):.3f} s, max ΔE/E0 {fmt_e(de_d)}; time mbsim / "
                    f"Exudyn {tr:.2f}, energy change Exudyn / mbsim {er:.1e}× → "
                    + ("met" if tight_ok else "NOT met"))
        verdicts[clock] = ok and tight_ok
        out += [f"By {'wall' if clock == 'wall' else 'CPU'} time (best of the repeats):", ""]
        out += C.md_table(["band", "fastest peer (its RMS)", f"peer {clock} (s)",
                           "fastest mbsim HWP `simulate` (its RMS)", f"mbsim {clock} (s)",
                           "mbsim / fastest peer", f"mbsim order 2 {clock} (s)",
                           "mbsim the fastest tool?"], rows)
        out += ["", f"- ≤ {TIGHT:g} m, mbsim against Exudyn's DOPRI5 (needs faster and ≥ "
                    f"{ENERGY_FACTOR:.0e}× smaller energy change): {line}", ""]
    out += [f"Must-show (issue 14: mbsim the fastest tool in each band ≤ "
            + ", ≤ ".join(f"{b:g}" for b in MUST_BANDS)
            + f" m, and to ≤ {TIGHT:g} m faster than Exudyn's DOPRI5 with ≥ "
              f"{ENERGY_FACTOR:.0e}× smaller energy change): by wall time "
            + ("**met**" if verdicts["wall"] else "**NOT met**") + "; by CPU time "
            + ("**met**" if verdicts["cpu"] else "**NOT met**") + ".", ""]
    return out


NOTES = [
    "## Notes",
    "",
    "- *wall*: the solver call alone, best of the repeats: `simulate(model)` (set-up, every "
    "chunk, energy) or the `advance` calls after a one-step warm-up for mbsim; `solve_ivp` "
    "for scipy; `mujoco.rollout` (model compiled before) for MuJoCo; `SolveDynamic` (model "
    "assembled before) for Exudyn; the compiled loop for the hand-written RK4. Numba "
    "compilation and cache loading are excluded everywhere. *Fraction of real time* = wall / "
    "simulated time (the seed's Table 3 measure). *CPU*: the process time of the same call "
    "(all threads; every tool here runs single-threaded), best of the repeats on its own: on "
    "this shared machine a busy neighbour stretches wall time but hardly CPU time.",
    "- *RMS error*: sqrt(mean over samples of (|Δr_upper|² + |Δr_lower|²)/2), both bobs' "
    "positions in the scene frame against DOP853 at rtol 1e-13, atol 1e-15 on Eq. (13) (its "
    "dense output), over the samples in 0–4.86 s and over the whole run. Samples are on the "
    "0.01 s grid (runs with a coarser step: on their own step grid). Exudyn's adaptive "
    "DOPRI5 stores a sample per accepted step; its angles are interpolated onto the grid by "
    "quintic Hermite (value, rate, acceleration at both ends of each step).",
    "- *max ΔE/E0*: max |E − E0| / E0 over each tool's own samples, E = T + V with "
    "V = −Σ m g·r, zero with both rods hanging along gravity (mbsim's convention), from the "
    "sampled bob positions and velocities. In maximum coordinates (mbsim, Exudyn's mass "
    "points) the velocities are the solver's own, not derived from angles.",
    "- *Chaotic case*: any two solutions decorrelate (round-off alone does it), so the "
    "0–500 s RMS only says they have; the time the lower bob's error first exceeds 0.1 m "
    "and the 0–4.86 s bands are the meaningful numbers there.",
    "- *Accuracy bands*: among finished runs whose RMS error is within the band, the fastest "
    "peer and mbsim's fastest HWP `simulate` run (whole run, a conservative time for mbsim; "
    "the `advance` rows show the loop alone). The hand-written RK4 is the floor, not a tool, "
    "and is left out of \"fastest\".",
    "- mbsim HWP at order 2 is the paper's step (midpoint-like, energy-conserving to "
    "round-off): its error falls as dt², so each 10× tighter band costs it about 3× more "
    "steps. Orders 4 and 6 (`order=\"4\"|\"6\"`, `composition=`) compose that exact "
    "step symmetrically (triple jump: 3 sub-steps, one backwards; Suzuki: 5; Kahan-Li: 9; "
    "mbsim/schemes/composition.py): every sub-step keeps energy and the constraints to the "
    "Newton tolerance, and the error falls as dt⁴ or dt⁶. Its cost per sub-step is a "
    "Newton solve on 12 maximum coordinates (positions, momenta, two multiplier pairs) where "
    "an ODE of 2 degrees of freedom evaluates one 2×2 solve; *Newton it/step* counts the "
    "iterations of all sub-steps of a step. benchmarks/bench_orders.py compares the "
    "compositions at equal error (RESULTS-orders.md). Orders 4 and 6 sum the states with "
    "compensation by default (derivation §18.7: one more solve per sub-step, the energy at "
    "round-off over 10^7 sub-steps); rows marked *plain summation* run without it.",
    "- MuJoCo: `integrator=\"RK4\"` and `\"implicitfast\"` on an MJCF of point masses at the "
    "ends of massless rods (peers/mujoco_pendulum.py); each bob carries a tiny rotational "
    "inertia, which MuJoCo requires (1e-12 kg m²: 1e-9 floors the RK4 error near 2e-8 m). "
    "`rollout` records the state after every step; every k-th is kept.",
    "- Exudyn generalized-α runs use its defaults (spectral radius 0.9, index-3 constraints, "
    "modified Newton, relative tolerance 1e-8); the KinematicTree DOPRI5 runs use atol = "
    "1e-2 rtol and a maximum step of 1 s.",
    "- scipy's Radau is run at rtol 1e-4 only: at 1e-7 it takes 12-14 s per run, at 1e-10 "
    "minutes, and it never wins a band (implicit, for stiff problems; this one is not).",
    "- scipy's Radau and LSODA estimate their Jacobian by finite differences of the "
    "right-hand side (none is passed), for both right-hand sides alike.",
]


if __name__ == "__main__":
    main()
