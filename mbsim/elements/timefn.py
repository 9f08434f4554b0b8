"""PLACEHOLDER (replaced by the time-function module being written on helper/timefn):
constants and sines only, enough to test the drive element."""
from __future__ import annotations

import math

import numpy as np

CONST, SINE, POLY = 0.0, 1.0, 2.0


def compile(spec) -> np.ndarray:
    if isinstance(spec, (int, float)):
        return np.array([1.0, CONST, float(spec)])
    if isinstance(spec, list):
        parts = [compile(x)[1:] for x in spec]
        return np.concatenate([[float(len(parts))]] + parts)
    (kind, p), = spec.items()
    if kind == "sine":
        w = p.get("angular_frequency") or 2 * math.pi * p.get("frequency", 0) or 2 * math.pi / p["period"]
        return np.array([2.0, SINE, p["amplitude"], w, p.get("phase", 0.0), CONST, p.get("offset", 0.0)])
    if kind == "polynomial":
        c = list(p["coefficients"])
        return np.array([1.0, POLY, p.get("start", 0.0), float(len(c))] + c)
    raise ValueError(kind)


def evaluate(P, o, t):
    n = int(P[o])
    k = o + 1
    v = dv = ddv = 0.0
    for _ in range(n):
        kind = P[k]
        if kind == CONST:
            v += P[k + 1]
            k += 2
        elif kind == SINE:
            a, w, ph = P[k + 1], P[k + 2], P[k + 3]
            s = math.sin(w * t + ph)
            c = math.cos(w * t + ph)
            v += a * s
            dv += a * w * c
            ddv -= a * w * w * s
            k += 4
        else:
            t0 = P[k + 1]
            m = int(P[k + 2])
            x = t - t0
            for j in range(m):
                cj = P[k + 3 + j]
                v += cj * x ** j
                if j >= 1:
                    dv += j * cj * x ** (j - 1)
                if j >= 2:
                    ddv += j * (j - 1) * cj * x ** (j - 2)
            k += 3 + m
    return v, dv, ddv


def describe(spec) -> str:
    return repr(spec)


JITABLE = (evaluate,)


def check(spec, path):
    return []


def integrate(program, t0, start):
    # stub: constants only
    assert program[0] == 1 and program[1] == CONST
    c = program[2]
    return np.array([1.0, POLY, t0, 2.0, start, c])


def schema(kind):
    return {"anyOf": [{"type": "number"}, {"type": "string"}, {"type": "object"}, {"type": "array"}]}
