"""Remake the README's figures under docs/figures/ from fresh runs (seed paper Figs. 4–13).

Usage::

    python docs/make_figures.py                      # runs into build/figure-runs/, ~2 min
    python docs/make_figures.py --chaotic-t-end 5000    # a shorter chaotic run
    python docs/make_figures.py --reuse              # redraw from the runs already there

Every figure is drawn by an mbsim command from the results files alone, exactly as a user
would; this script only runs the models and calls the commands. The captions it prints are
the ones the README uses.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
FIGURES = os.path.join(HERE, "figures")
NONLINEAR = os.path.join(ROOT, "models", "double_pendulum.yaml")
CHAOTIC = os.path.join(ROOT, "models", "double_pendulum_chaotic.yaml")
DRIVEN = os.path.join(ROOT, "models", "driven_pendulum.yaml")
PERIOD = 4.86  # s, the longer natural period: the seed's window for the L2 norm (Fig. 11)


def mbsim(*args: object) -> None:
    """Run one mbsim command in this process; stop on any failure."""
    from mbsim.cli.main import cli

    argv = [str(a) for a in args]
    print("$ mbsim " + " ".join(os.path.relpath(a, ROOT) if os.path.isabs(a) else a
                                for a in argv), flush=True)
    try:
        cli.main(argv, prog_name="mbsim", standalone_mode=False)
    except SystemExit as exc:
        if exc.code:
            sys.exit(f"mbsim {argv[0]} failed (exit {exc.code})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default=os.path.join(ROOT, "build", "figure-runs"),
                        help="folder for the results files (default: build/figure-runs)")
    parser.add_argument("--chaotic-t-end", type=float, default=50000.0,
                        help="length of the chaotic HWP run for its Poincaré map (s), as "
                             "the seed's Fig. 12. Default: 50,000")
    parser.add_argument("--reuse", action="store_true",
                        help="reuse results files already in --runs")
    parser.add_argument("--only", choices=["seed", "driven"], default=None,
                        help="only the seed paper's figures, or only the driven pendulum's")
    args = parser.parse_args()
    os.makedirs(args.runs, exist_ok=True)
    os.makedirs(FIGURES, exist_ok=True)

    def run(name: str, model: str, *options: object) -> str:
        out = os.path.join(args.runs, name + ".h5")
        if not (args.reuse and os.path.exists(out)):
            start = time.perf_counter()
            mbsim("run", model, "-o", out, "--force", "-q", *options)
            print(f"  ({time.perf_counter() - start:.0f} s)", flush=True)
        return out

    def fig(name: str) -> str:
        return os.path.join(FIGURES, name)

    captions = {}
    if args.only in (None, "driven"):
        # the damped driven pendulum's strange attractor, once per drive period: HWP and
        # the reference (the DAE) side by side, 1,500 periods each (the reference's Python
        # steps take minutes)
        driven_hwp = run("driven-hwp", DRIVEN, "--t-end", 3685.9434, "--every", 1000)
        driven_ref = run("driven-ref", DRIVEN, "--t-end", 3685.9434, "--method", "reference",
                         "--rtol", "1e-9", "--every", 400)
        mbsim("poincare", "--force", driven_hwp, "--size", "square", "-o",
              fig("driven-attractor-hwp.png"))
        mbsim("poincare", "--force", driven_ref, "--size", "square", "-o",
              fig("driven-attractor-reference.png"))
        captions.update({
            "driven-attractor-hwp.png": "Damped driven pendulum (q = 2, g = 1.5, ω_D = 2/3), "
                                        "its angle and rate once per drive period over "
                                        "1,500 periods: HWP at Δt = T/983.",
            "driven-attractor-reference.png": "The same by the reference (the DAE, DOP853 at "
                                              "rtol 1e-9)."})
    if args.only == "driven":
        _print_captions(captions, fig)
        return
    t_chaos = f"{args.chaotic_t_end:g}"
    # The seed's runs: 500 s stored every step; the long runs keep only the sections exact
    # (they are located inside the steps) and a sample every 1,000 steps.
    hwp = run("nonlinear-hwp-500", NONLINEAR, "--t-end", 500)
    ode = run("nonlinear-ode-500", NONLINEAR, "--t-end", 500, "--method", "reference")
    ode_long = run("nonlinear-ode-10000", NONLINEAR, "--t-end", 10000, "--method",
                   "reference", "--every", 1000)
    chaos_hwp = run("chaotic-hwp-500", CHAOTIC, "--t-end", 500)
    chaos_ode = run("chaotic-ode-500", CHAOTIC, "--t-end", 500, "--method", "reference")
    chaos_long = run(f"chaotic-hwp-{t_chaos}", CHAOTIC, "--t-end", t_chaos, "--every", 1000)

    mbsim("poincare", "--force", ode_long, hwp, "--degrees", "-o", fig("nonlinear-poincare.png"))
    mbsim("phase", "--force", ode, hwp, "--joint", "shoulder", "-o",
          fig("nonlinear-phase-upper.png"))
    mbsim("phase", "--force", ode, hwp, "--joint", "elbow", "-o", fig("nonlinear-phase-lower.png"))
    mbsim("poincare", "--force", chaos_long, "--degrees", "-o", fig("chaotic-poincare.png"))
    mbsim("energy", "--force", ode, hwp, "-o", fig("nonlinear-energy.png"))
    mbsim("energy", "--force", chaos_ode, chaos_hwp, "-o", fig("chaotic-energy.png"))
    mbsim("compare", "--force", hwp, ode, "--window", PERIOD, "-o", fig("nonlinear-l2-norm.png"))

    captions.update({
        "nonlinear-poincare.png": "Nonlinear case (30°, 30°), Poincaré map of the elbow as "
                                  "the upper rod swings right to left through the vertical: "
                                  "ODE over 10,000 s and HWP over 500 s overlaid (seed Fig. 9).",
        "nonlinear-phase-upper.png": "Nonlinear case, phase plane of the upper link over 500 "
                                     "s, ODE and HWP overlaid (seed Figs. 2, 7).",
        "nonlinear-phase-lower.png": "Nonlinear case, phase plane of the lower link over 500 "
                                     "s, ODE and HWP overlaid (seed Figs. 3, 8).",
        "chaotic-poincare.png": f"Chaotic case (90°, 90°), Poincaré map of HWP over "
                                f"{args.chaotic_t_end:,.0f} s (seed Figs. 5, 12).",
        "nonlinear-energy.png": "Nonlinear case, fractional energy change of HWP and the ODE "
                                "over 500 s (seed Fig. 10).",
        "chaotic-energy.png": "Chaotic case, fractional energy change of HWP and the ODE over "
                              "500 s (seed Fig. 13).",
        "nonlinear-l2-norm.png": "Nonlinear case, RMS over each 4.86 s window of the distance "
                                 "between the HWP and ODE positions of each bob (seed Fig. 11).",
    })
    _print_captions(captions, fig)


def _print_captions(captions: dict, fig) -> None:
    print("\nFigures:")
    for name, caption in captions.items():
        size = os.path.getsize(fig(name)) / 1024
        print(f"  docs/figures/{name} ({size:.0f} kB): {caption}")


if __name__ == "__main__":
    main()
