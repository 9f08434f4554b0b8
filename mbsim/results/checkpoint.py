"""What a checkpoint was made from: digests written with it and checked on resume.

``/checkpoint@settings_sha256`` is the SHA-256 of every root attribute the continuation
depends on or that describes the run (the model text, method, dt, t_start, tolerance,
max_iterations, every, format_version, body/joint names, ...; all but those that change
legitimately at the finish or on an extension: :data:`NOT_DIGESTED`) and of the section
names in model order. ``/checkpoint/sha256[slot]`` is the SHA-256 of that digest and of
the slot's arrays, written with each slot. ``mbsim run --resume`` recomputes both: a file
altered after it was written (another model, another dt, a tampered state) is refused
instead of continuing into a wrong answer that looks right.
"""
from __future__ import annotations

import hashlib
import json

import numpy as np

# root attributes that change after the checkpoint was written: the finish writes status,
# message and finished; --resume --t-end writes a later t_end
NOT_DIGESTED = ("status", "message", "finished", "t_end")
# the arrays of one slot, with their stored dtypes
SLOT_ARRAYS = {"floats": np.float64, "ints": np.int64, "driver": np.float64,
               "sections": np.int64}


def _plain(value):
    if isinstance(value, bytes):
        return value.decode(errors="replace")
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def settings_digest(attrs, sections) -> str:
    """SHA-256 (hex) of the root attributes ``attrs`` (a mapping; see :data:`NOT_DIGESTED`)
    and the section names, in model order."""
    items = {k: _plain(attrs[k]) for k in sorted(attrs.keys()) if k not in NOT_DIGESTED}
    items["@sections"] = [str(s) for s in sections]
    text = json.dumps(items, sort_keys=True, default=repr, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def slot_digest(settings: str, arrays: dict) -> bytes:
    """SHA-256 (hex, as bytes) of a settings digest and one slot's arrays."""
    h = hashlib.sha256(settings.encode())
    for key, dtype in SLOT_ARRAYS.items():
        a = np.ascontiguousarray(arrays[key], dtype=dtype)
        h.update(f"{key}{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest().encode()
