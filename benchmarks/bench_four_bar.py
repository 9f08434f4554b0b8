"""The four-bar beside Exudyn's at the same dt: time per step, energy, joints, agreement.

    python benchmarks/bench_four_bar.py            # 5 s runs, best of 3 (~40 s)
    python benchmarks/bench_four_bar.py --quick    # smoke check: 1 s runs, one repeat, no file

The mechanism is models/four_bar.yaml (crank-rocker, free under gravity), its start pose and
velocities as mbsim's loader solves them. Exudyn's model (peers/exudyn_four_bar.py) is built
from those numbers: three ``ObjectRigidBody2D`` with the bars' masses and inertias
(J = m L²/12), four ``ObjectJointRevolute2D`` at the same points, gravity m g on each centre
of mass, marched by Exudyn's implicit generalized-α at the same fixed dt. In one process and
round-robin (every run once per repeat, best of ``--repeats``) it times:

* mbsim HWP, the compiled loop alone (``HWPMarcher.advance`` after a one-step warm-up, as
  bench_engine.py does): µs per step;
* Exudyn ``SolveDynamic`` alone (system built and assembled before, timed apart), and the
  same call for one step (its fixed cost: solver set-up, initial accelerations).

From each tool's own samples (every 0.01 s), with one definition for both: the fractional
energy change max |E − E0| / |E0|, E = Σ ½ m |v|² + ½ J ω² − m g·(r − r_low) with r_low
mbsim's zero of the potential (``hanging_positions``, the reference mbsim reports against);
the largest hinge gap |r_p + R(φ_p) p_p − r_c − R(φ_c) p_c| over the samples; the RMS
difference of the bodies' centres (and of the crank angle) from a reference run, mbsim at
dt 1e-5, and between the two tools at the same dt. Exudyn's own run at dt 1e-5 against
mbsim's says whether the two models are the same mechanism. Results go to
benchmarks/RESULTS-four-bar.md and stdout; without Exudyn only mbsim's rows are measured.
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_engine as BE  # noqa: E402  (reuse its mbsim runner)
import common as C  # noqa: E402
from peers import missing  # noqa: E402

from mbsim.model.loader import load_model  # noqa: E402
from mbsim.model.tree import hanging_positions, loop_closures  # noqa: E402

MODEL = "models/four_bar.yaml"
DTS = (2e-3, 1e-3, 1e-4)
REF_DT = 1e-5  # the reference runs (not timed)
SPECTRAL_RADII = (0.9, 0.95)  # Exudyn's default, and the closest to 1 that finishes here
STOPPING_RADII = (0.99, 1.0)  # seen to stop on this model at dt 1e-3: run once to show where
SAMPLE = 0.01  # s
TARGET_US = 3.0  # the target for mbsim's four-bar, µs per step


def mechanism(model):
    """The four-bar as plain numbers for the Exudyn peer (peers.exudyn_four_bar)."""
    from peers.exudyn_four_bar import Mechanism
    idx = {b.name: i for i, b in enumerate(model.bodies)}
    hinges = [(-1 if j.parent == "ground" else idx[j.parent], j.parent_point,
               idx[j.child], j.child_point) for j in model.joints]
    ini = model.initial
    return Mechanism(np.array([b.mass for b in model.bodies]),
                     np.array([b.inertia for b in model.bodies]), hinges,
                     np.array(ini.position), np.array(ini.orientation),
                     np.array(ini.velocity), np.array(ini.spin), tuple(model.gravity))


# -- mbsim: one timed run, its samples as bodies' poses and rates -------------------------
def mbsim_run(model) -> dict:
    wall, steps, extra = BE.run_inloop(model)
    t, pos, vel, z, rate = (np.concatenate([getattr(c, k) for c in extra["chunks"]])
                            for k in ("time", "position", "velocity", "z", "rate"))
    graph = extra["marcher"].graph
    nb = len(model.bodies)
    # orientation from each body's director (cos φ, sin φ) in its ξ slots 2, 3
    phi = np.empty((len(t), nb))
    for b, body in enumerate(model.bodies):
        ci, si = graph.layout.coordinates(body.name)[0][2:4]
        phi[:, b] = np.unwrap(np.arctan2(z[:, si], z[:, ci]))
    # spin: a hinge's rate is its child's spin less its parent's, down the tree
    idx = {b.name: i for i, b in enumerate(model.bodies)}
    closing = set(loop_closures(model))
    spin = np.zeros((len(t), nb))
    for j, jt in enumerate(model.joints):
        if jt.name not in closing:
            spin[:, idx[jt.child]] = rate[:, j] + (0.0 if jt.parent == "ground"
                                                   else spin[:, idx[jt.parent]])
    own = graph.energy(pos, vel, z)[2]
    c = extra["marcher"].counters
    return {"wall": wall, "steps": steps, "t": t, "position": pos, "velocity": vel,
            "orientation": phi, "spin": spin, "status": "finished",
            "own_de": C.frac_energy_change(own), "step_violation": c["max_violation"],
            "it": c["iterations"] / c["steps"], "jac": c["jacobians"] / c["steps"],
            "t_from": extra["t_from"]}


def exudyn_run(mech, t_end, dt, radius) -> dict:
    from peers import exudyn_four_bar as XF
    r = XF.run(mech, t_end, dt, spectral_radius=radius, sample=SAMPLE)
    return {"wall": r.wall, "setup": r.setup, "steps": r.steps, "t": r.t,
            "position": r.position, "velocity": r.velocity, "orientation": r.orientation,
            "spin": r.spin, "status": r.status}


# -- one definition for both tools --------------------------------------------------------
def energy(model, low, pos, vel, spin):
    m = np.array([b.mass for b in model.bodies])
    J = np.array([b.inertia for b in model.bodies])
    g = np.array(model.gravity)
    kin = 0.5 * np.sum(vel ** 2, axis=-1) @ m + 0.5 * (spin ** 2) @ J
    return kin - ((pos - low) @ g) @ m


def hinge_gap(model, pos, phi) -> float:
    """Largest distance (m) between the two points of any hinge, over the samples."""
    idx = {b.name: i for i, b in enumerate(model.bodies)}

    def point(name, p):
        if name == "ground":
            return np.asarray(p, dtype=float)
        i = idx[name]
        c, s = np.cos(phi[:, i]), np.sin(phi[:, i])
        return pos[:, i] + np.stack([c * p[0] - s * p[1], s * p[0] + c * p[1]], axis=-1)

    return max(float(np.max(np.linalg.norm(point(j.parent, j.parent_point)
                                           - point(j.child, j.child_point), axis=-1)))
               for j in model.joints)


def on_grid(run, grid):
    """Index of the run's sample at each grid time, and whether it has one there (both tools
    sample every 0.01 s; mbsim's warm-up step adds a sample at t = dt)."""
    i = np.minimum(np.searchsorted(run["t"], grid - 1e-9), len(run["t"]) - 1)
    return i, np.abs(run["t"][i] - grid) < 1e-7


def difference(a, b) -> tuple[float, float]:
    """RMS over common samples of the bodies' centre distance (m) and of the crank angle
    (rad) between runs a and b."""
    grid = np.arange(int(round(min(a["t"][-1], b["t"][-1]) / SAMPLE)) + 1) * SAMPLE
    (ia, oka), (ib, okb) = on_grid(a, grid), on_grid(b, grid)
    ia, ib = ia[oka & okb], ib[oka & okb]
    d = a["position"][ia] - b["position"][ib]
    dphi = a["orientation"][ia, 0] - b["orientation"][ib, 0]
    return (float(np.sqrt(np.mean(np.sum(d * d, axis=-1)))),
            float(np.sqrt(np.mean(dphi * dphi))))


def measures(model, low, run) -> dict:
    e = energy(model, low, run["position"], run["velocity"], run["spin"])
    return {"de": C.frac_energy_change(e), "e0": float(e[0]),
            "gap": hinge_gap(model, run["position"], run["orientation"])}


# -- the benchmark ------------------------------------------------------------------------
def main(argv=None):
    args, _t, repeats, out = C.timing_args(__doc__, "RESULTS-four-bar.md", argv)
    t_end = 1.0 if args.quick else 5.0
    started = time.perf_counter()
    log = C.log
    info = C.machine()
    base = load_model(os.path.join(C.ROOT, MODEL)).with_simulation(t_end=t_end)
    low = hanging_positions(base)
    every = {dt: max(1, int(round(SAMPLE / dt))) for dt in DTS + (REF_DT,)}
    models = {dt: base.with_simulation(dt=dt).with_output(every=every[dt])
              for dt in DTS + (REF_DT,)}
    note = missing("exudyn")
    mech = None if note else mechanism(base)
    BE.run_simulate(models[DTS[0]].with_simulation(t_end=0.1))  # load mbsim's kernel cache

    jobs = [(("mbsim", dt), lambda dt=dt: mbsim_run(models[dt])) for dt in DTS]
    if mech is not None:
        jobs += [(("exudyn", dt, r), lambda dt=dt, r=r: exudyn_run(mech, t_end, dt, r))
                 for dt in DTS for r in SPECTRAL_RADII]
        jobs += [(("exudyn-1", dt, r), lambda dt=dt, r=r: exudyn_run(mech, dt, dt, r))
                 for dt in DTS for r in SPECTRAL_RADII[:1]]
    best, walls = {}, {}
    for rep in range(repeats):
        r0 = time.perf_counter()
        for key, thunk in jobs:
            run = thunk()
            walls.setdefault(key, []).append(run["wall"])
            if key not in best or run["wall"] < best[key]["wall"]:
                best[key] = run
        log(f"repeat {rep + 1}/{repeats}: {len(jobs)} runs, {time.perf_counter() - r0:.0f} s")

    log(f"reference runs at dt {REF_DT:g}")
    ref = mbsim_run(models[REF_DT])
    ref_ex = exudyn_run(mech, t_end, REF_DT, SPECTRAL_RADII[0]) if mech is not None else None
    diag = []
    if mech is not None:
        for r in STOPPING_RADII:
            run = exudyn_run(mech, t_end, 1e-3, r)
            diag.append((r, run["status"]))

    lines = ["# The four-bar: mbsim HWP beside Exudyn's generalized-α at the same dt", ""]
    lines += C.machine_lines(info, C.command_line())
    peer = note if mech is None else f"exudyn {__import__('exudyn').__version__}"
    lines += [f"- Peer: {peer}",
              f"- `{MODEL}`, {t_end:g} s simulated per run (the crank turns about "
              f"{(ref['orientation'][-1, 0] - ref['orientation'][0, 0]) / (2 * np.pi):.1f} "
              f"times), samples every {SAMPLE:g} s; best of {repeats} (round-robin, one process)",
              ""]
    m_ref = measures(base, low, ref)
    header = ["tool", "method", "dt (s)", "µs / step", "solve wall (s)", "steps",
              "max ΔE/E0", "largest hinge gap (m)", "RMS Δr vs reference (m)",
              "RMS Δθ crank vs reference (rad)", "RMS Δr vs the other tool, same dt (m)",
              "status"]
    rows, verdicts = [], []
    for dt in DTS:
        mb = best[("mbsim", dt)]
        mm = measures(base, low, mb)
        dr, dth = difference(mb, ref)
        ex0 = best.get(("exudyn", dt, SPECTRAL_RADII[0]))
        cross = f"{difference(mb, ex0)[0]:.2e}" if ex0 is not None else "—"
        us = mb["wall"] / mb["steps"] * 1e6
        rows.append(["mbsim", f"HWP `advance` loop, tol {mb_tol(models[dt])}; Newton "
                     f"it/step {mb['it']:.2f}, Jacobians/step {mb['jac']:.2f}", f"{dt:g}",
                     f"{us:.2f}", f"{mb['wall']:.3f}", f"{mb['steps']:,}",
                     f"{mm['de']:.2e} (own: {mb['own_de']:.2e})",
                     f"{mm['gap']:.1e} (every step: {mb['step_violation']:.1e})",
                     f"{dr:.2e}", f"{dth:.2e}", cross, mb["status"]])
        for r in SPECTRAL_RADII:
            ex = best.get(("exudyn", dt, r))
            if ex is None:
                continue
            em = measures(base, low, ex)
            edr, edth = difference(ex, ref)
            one = best.get(("exudyn-1", dt, r))
            fixed = f"; one-step call {one['wall'] * 1e3:.2f} ms" if one else ""
            eus = ex["wall"] / ex["steps"] * 1e6
            net = (f" ({(ex['wall'] - one['wall']) / (ex['steps'] - 1) * 1e6:.2f} less the "
                   "one-step call)" if one else "")
            rows.append(["Exudyn", f"generalized-α, spectral radius {r:g}, index 3; set-up "
                         f"{ex['setup'] * 1e3:.1f} ms{fixed}", f"{dt:g}", f"{eus:.2f}{net}",
                         f"{ex['wall']:.3f}", f"{ex['steps']:,}", f"{em['de']:.2e}",
                         f"{em['gap']:.1e}", f"{edr:.2e}", f"{edth:.2e}",
                         cross if r == SPECTRAL_RADII[0] else f"{difference(mb, ex)[0]:.2e}",
                         ex["status"]])
            if ex["status"] == "finished":
                verdicts.append(
                    f"- dt {dt:g}, spectral radius {r:g}: mbsim {us:.2f} µs/step vs Exudyn "
                    f"{eus:.2f} ({eus / us:.1f}× {'faster' if eus > us else 'SLOWER'}); "
                    f"ΔE/E0 {mm['de']:.1e} vs {em['de']:.1e} "
                    f"({'smaller' if mm['de'] < em['de'] else 'NOT smaller'}, "
                    f"{em['de'] / mm['de']:.0e}×); RMS Δr vs reference {dr:.1e} vs "
                    f"{edr:.1e} m ({edr / dr:.1f}× {'smaller' if dr < edr else 'LARGER'})")
    rows.append(["mbsim", "reference: HWP, not timed", f"{REF_DT:g}", "—", "—",
                 f"{ref['steps']:,}", f"{m_ref['de']:.2e}", f"{m_ref['gap']:.1e}", "0", "0",
                 f"{difference(ref, ref_ex)[0]:.2e}" if ref_ex is not None else "—",
                 ref["status"]])
    if ref_ex is not None:
        xm = measures(base, low, ref_ex)
        xdr, xdth = difference(ref_ex, ref)
        rows.append(["Exudyn", f"generalized-α, spectral radius {SPECTRAL_RADII[0]:g}, "
                     "not timed", f"{REF_DT:g}", "—", "—", f"{ref_ex['steps']:,}",
                     f"{xm['de']:.2e}", f"{xm['gap']:.1e}", f"{xdr:.2e}", f"{xdth:.2e}",
                     f"{xdr:.2e}", ref_ex["status"]])
    lines += ["## Per dt", ""] + C.md_table(header, rows) + [""]
    lines += ["## mbsim against Exudyn at the same dt", ""]
    lines += verdicts or ["Exudyn not installed: no comparison."]
    per = {dt: best[("mbsim", dt)]["wall"] / best[("mbsim", dt)]["steps"] * 1e6 for dt in DTS}
    lines += ["", f"mbsim's four-bar step against the issue's target of ≤ {TARGET_US:g} µs: "
              + "; ".join(f"dt {dt:g}: {us:.2f} µs ({'met' if us <= TARGET_US else 'NOT met'})"
                          for dt, us in per.items()), ""]
    if diag:
        lines += [f"Exudyn with spectral radius nearer 1 (one run each at dt 1e-3 over "
                  f"{t_end:g} s, not timed): "
                  + "; ".join(f"{r:g}: {s}" for r, s in diag), ""]
    lines += ["All wall times (s), in run order: " + "; ".join(
        " ".join(f"{k:g}" if isinstance(k, float) else str(k) for k in key) + ": "
        + ", ".join(f"{w:.4f}" for w in v) for key, v in walls.items()), ""]
    lines += notes(m_ref["e0"], low, base)
    C.emit(lines, out, started)


def mb_tol(model) -> str:
    return f"{model.simulation.tolerance:g}"


def notes(e0, low, model) -> list[str]:
    zero = ", ".join(f"{b.name} ({p[0]:.3g}, {p[1]:.3g})" for b, p in zip(model.bodies, low))
    return [
        "## Notes",
        "",
        "- *µs / step*: the solve alone over the whole run, divided by its steps: mbsim's "
        "`advance` calls after a one-step warm-up (numba compilation and cache loading "
        "excluded); Exudyn's `SolveDynamic` with the system built and assembled before "
        "(*set-up*, not in the time). Exudyn's *one-step call* is `SolveDynamic` for a single "
        "step: the fixed part of its time (solver set-up, initial accelerations), which the "
        "per-step figure includes once per run.",
        f"- *max ΔE/E0*: max |E − E0| / |E0| over each tool's samples, one definition for both "
        f"(module docstring). E0 = {e0:.4f} J, with the potential zero at mbsim's "
        f"`hanging_positions` ({zero} m), "
        "the reference mbsim's own reports use; the ratio between the tools does not depend "
        "on it. mbsim's rows give in brackets its own energy's change (`graph.energy`, its "
        "kinetic energy from the momenta, as `mbsim run` reports it).",
        "- *hinge gap*: from the sampled poses (every 0.01 s), the same formula for both; "
        "mbsim's largest violation over every step, from its solver counters, in brackets.",
        f"- *reference*: mbsim HWP at dt {REF_DT:g}: second order (tests/test_four_bar.py "
        "checks it against the four-bar's closed-form 1-DOF equation), so its own error is "
        "some 100× below the dt 1e-4 rows'. Exudyn's run at the same dt against it (last "
        "row) says how far apart the two models' limits are.",
        "- Exudyn's generalized-α (Chung–Hulbert, `DynamicSolverType.GeneralizedAlpha`, "
        "index-3 constraints, its default modified Newton with relative tolerance 1e-8; "
        "mbsim's Newton tolerance is the model's, 1e-12) keeps energy only to its order (the "
        "change falls as dt²) and, with spectral radius < 1, damps high frequencies, which "
        "keeps it stable on index-3 constraints; nearer 1 it stops on this model. Its step "
        "reduction after a failed Newton solve is off (a fixed step, as mbsim's).",
    ]


if __name__ == "__main__":
    main()
