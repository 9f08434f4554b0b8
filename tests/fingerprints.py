"""Fingerprints of short runs: a sha256 of every dataset's bytes, per model.

``python tests/fingerprints.py`` (from the repository root) writes
``tests/data/fingerprints.json``; it was run at the commit before the element registry
(issue #11), and ``tests/test_fingerprints.py`` asserts every later commit reproduces it,
bit for bit; the format-2 models were added (``--add``) at the end of issue #12. Regenerate
only when a change of results is intended and explained.

The cases: every file in ``models/`` (its first ``STEPS`` steps at its own dt and output
settings) and the test models of ``tests/_models.py`` (the seed case, a branched tree with
gravity off −y, a whirling single pendulum with sections), by the HWP scheme; the seed case
also by the reference solver. Datasets under ``/checkpoint`` (marching state, whose layout
may grow) and the run summary (wall times) are not fingerprinted.
"""
from __future__ import annotations

import dataclasses
import glob
import hashlib
import json
import os
import sys
import tempfile

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATA = os.path.join(HERE, "data", "fingerprints.json")
STEPS = 400
SKIP = ("checkpoint", "summary")


def cases():
    """(name, model, method) of every fingerprinted run."""
    sys.path.insert(0, HERE)
    from _models import section, seed_double_pendulum, single_pendulum, tree_model

    from mbsim.model.loader import load_model

    out = []
    for path in sorted(glob.glob(os.path.join(ROOT, "models", "*.yaml"))):
        out.append((os.path.basename(path), load_model(path), "hwp"))
    branched = dict(masses=[2.0, 0.5, 3.0, 1.5], lengths=[1.5, 0.7, 2.0, 0.4],
                    parents=[-1, 0, 0, 2], angles=[0.3, -1.2, 2.0, 0.1],
                    rates=[0.5, -1.0, 0.2, 3.0], gravity=(1.0, -9.0), pivot=(0.7, -0.4))
    out.append(("test:seed", seed_double_pendulum(t_end=4.0), "hwp"))
    out.append(("test:branched", tree_model(**branched, t_end=4.0, every=3), "hwp"))
    out.append(("test:whirl", single_pendulum(angle=0.5, rate=9.0, t_end=4.0,
                                              sections=(section(),)), "hwp"))
    out.append(("test:seed-reference", seed_double_pendulum(t_end=2.0), "reference"))
    return out


def shorten(model):
    sim = model.simulation
    t_end = min(sim.t_end, sim.t_start + STEPS * sim.dt)
    return dataclasses.replace(model, simulation=dataclasses.replace(sim, t_end=t_end))


def fingerprint(model, method) -> dict:
    """sha256 of every dataset of the results file of ``model`` (shortened) run by ``method``."""
    from mbsim.results.writer import ResultsWriter
    from mbsim.solver.driver import simulate

    model = shorten(model)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "r.h5")
        with ResultsWriter(path, model, method=method) as w:
            s = simulate(model, w, method=method)
            w.finish("complete", "run complete", s.as_dict())
        out = {}
        with h5py.File(path, "r") as f:
            def walk(group, prefix):
                # every path, not every object: a dimension scale hard-linked into several
                # groups is one object that visititems would report under one name only
                for key in group:
                    obj, name = group[key], prefix + key
                    if isinstance(obj, h5py.Group):
                        walk(obj, name + "/")
                    elif name.split("/")[0] not in SKIP:
                        a = np.ascontiguousarray(obj[()])
                        if a.dtype.kind == "O":  # strings: their text, not the pointers
                            data = "\0".join(map(str, a.ravel())).encode()
                        else:
                            data = a.tobytes()
                        out[name] = hashlib.sha256(data).hexdigest()
            walk(f, "")
    return out


def main() -> None:
    """Write every case's fingerprint; with ``--add``, only the cases not stored yet (the
    stored ones stay as they were made: e.g. the format-2 models, added after issue #12)."""
    table = json.load(open(DATA)) if "--add" in sys.argv and os.path.exists(DATA) else {}
    table.update({name: fingerprint(model, method) for name, model, method in cases()
                  if name not in table})
    os.makedirs(os.path.dirname(DATA), exist_ok=True)
    with open(DATA, "w") as fh:
        json.dump(table, fh, indent=1, sort_keys=True)
        fh.write("\n")
    print(f"wrote {DATA}: {len(table)} runs, {sum(map(len, table.values()))} datasets")


if __name__ == "__main__":
    main()
