"""Read an interrupted or killed run back, to continue it (``mbsim run --resume``)."""
from __future__ import annotations

import os
from typing import Iterator

import h5py
import numpy as np

from mbsim.errors import MbsimError, Problem
from mbsim.results import layout as L

COPY_BLOCK = 1_000_000  # rows copied at a time: constant memory for any run length


def open_h5(path: str) -> h5py.File:
    """Open a results file for reading, also one a killed run left in SWMR-write state."""
    try:
        return h5py.File(path, "r")
    except OSError:
        return h5py.File(path, "r", swmr=True)


class Resumable:
    """What an earlier run left: its model, settings and the newest complete checkpoint."""

    def __init__(self, path: str):
        self.path = path

        def fail(message, hint):
            return MbsimError(Problem(message, hint, file=path))

        if not os.path.isfile(path):
            raise fail("no such results file", "give the .h5 file of the run to continue")
        try:
            f = self.file = open_h5(path)
        except OSError as exc:
            raise fail(f"cannot open it as HDF5 ({exc})", "run the model again") from None
        a = f.attrs
        if a.get("format") != L.FORMAT:
            f.close()
            raise fail("not an mbsim results file", "give a file written by `mbsim run`")
        self.status = str(a.get("status"))
        self.method = str(a.get("method"))
        self.model_text = str(a.get("model"))
        self.model_path = str(a.get("model_path", ""))
        self.settings = {k: a[k].item() for k in ("dt", "t_start", "t_end", "tolerance",
                                                   "max_iterations", "every") if k in a}
        if self.status == L.STATUS_FAILED:
            f.close()
            raise fail("this run failed; resuming would fail the same way",
                       "run it again with a smaller --dt or a looser --tolerance")
        if "checkpoint" not in f:
            f.close()
            raise fail(f"method '{self.method}' runs cannot be resumed",
                       "run the model again (the reference ODE is cheap to redo)")
        length = min(f[p].shape[0] for p in self._series_paths())
        g = f["checkpoint"]
        best = None
        for slot in range(2):
            driver = g["driver"][slot]
            n = int(driver[0])
            counts = g["sections"][slot]
            ok = n > 0 and n <= length and all(
                0 <= c <= f[f"sections/{s}/time"].shape[0]
                for s, c in zip(self._section_names(), counts))
            if ok and (best is None or n > best[0]):
                best = (n, slot)
        if best is None:
            f.close()
            raise fail("no complete checkpoint in the file (the run stopped before its first "
                       "chunk was written)", "run the model again")
        self.samples, slot = best
        self.checkpoint = {k: g[k][slot] for k in g.keys() if k != "sections"}
        self.section_counts = dict(zip(self._section_names(),
                                       (int(c) for c in g["sections"][slot])))
        self.t_reached = float(f["time"][self.samples - 1])

    def _section_names(self) -> list[str]:
        return list(self.file["sections"].keys()) if "sections" in self.file else []

    def _series_paths(self) -> list[str]:
        out = ["time"]
        for group in L.TIME_SERIES_GROUPS:
            self.file[group].visititems(
                lambda p, o, g=group: out.append(f"{g}/{p}") if isinstance(o, h5py.Dataset)
                else None)
        return out

    def series(self) -> Iterator[tuple[str, np.ndarray]]:
        """(path, rows) blocks of every time series, up to the checkpoint's sample count."""
        for path in self._series_paths():
            ds = self.file[path]
            for lo in range(0, self.samples, COPY_BLOCK):
                yield path, ds[lo:min(self.samples, lo + COPY_BLOCK)]

    def section_values(self, name: str, sub: str) -> np.ndarray:
        return self.file[f"sections/{name}/{sub}"][: self.section_counts[name]]

    def close(self) -> None:
        self.file.close()
