"""Time functions: a small vocabulary of f(t) with f, f' and f'' in closed form.

Drives (a hinge angle or a slider displacement prescribed in time, a point following
x(t), y(t), a motor in speed mode) and loads (a force or torque varying in time) take a time
function from the mechanism file. This module is plain Python (no numba: :mod:`mbsim.kernels`
is the only package that imports it; :mod:`mbsim.kernels.timefn` registers :func:`evaluate`
and its :func:`horner` with ``numba.extending.register_jitable`` so that compiled code can
call it).

File syntax (YAML; SI numbers or unit strings, as everywhere in the format)
-------------------------------------------------------------------------
A time function is one of

* a number or a quantity string (``30 deg``, ``0.2 m``, ``5 N``): a constant;
* a mapping with exactly one key naming its kind:

  ``sine: {amplitude, frequency | period | angular_frequency, phase: 0, offset: 0}``
      offset + amplitude·sin(ω t + phase), with exactly one of ``frequency`` (Hz, ω = 2π f),
      ``period`` (s, ω = 2π/T) and ``angular_frequency`` (rad/s, ω), each > 0.
  ``ramp: {rate, start: 0, blend: 0}``
      0 before ``start``, then rising at ``rate`` (a quantity per second: rad/s for an
      angle, m/s for a length, rad/s^2 for an angular rate, m/s^2 for a velocity, N/s for
      a force, N m/s for a torque). With ``blend`` b > 0 the rate itself rises from 0 to
      ``rate`` over [start, start + b] by the quintic smooth step S(s) = 6s⁵ − 15s⁴ + 10s³,
      s = (t − start)/b, so value, rate and acceleration are continuous: the value is
      rate·b·(s⁶ − 3s⁵ + 2.5s⁴) on the blend and rate·(t − start − b/2) after it.
  ``smooth_step: {from: 0, to, start, end}``
      ``from`` until ``start``, ``to`` from ``end`` on, and from + (to − from)·S(s),
      s = (t − start)/(end − start), between: C² everywhere (end > start).
  ``polynomial: {coefficients: [c0, c1, ...], start: 0}``
      Σ c_k (t − start)^k. The coefficients are plain SI numbers (c_k in unit/s^k).
  ``table: {times, values, interpolation: cubic, repeat: false}``
      Interpolation through (times[i], values[i]): ``times`` strictly increasing, at least
      2, ``values`` as many. ``linear``: straight pieces. ``cubic`` (the default): the C²
      cubic spline with scipy's default *not-a-knot* end conditions (two points: the line;
      three: the parabola), equal to ``scipy.interpolate.CubicSpline(times, values)``.
      Without ``repeat``, outside [t_first, t_last] the table holds its end value with zero
      derivatives: the value is continuous there, its derivatives in general are not (give
      flat ends, or use a smooth_step, for a drive that must start smoothly). With
      ``repeat: true`` the table repeats with period t_last − t_first, before t_first as
      after t_last; a repeating cubic table is the *periodic* spline (C² across the
      period) and needs values[0] == values[-1]; a repeating linear table with unequal
      ends jumps back each period (a sawtooth).

* a list of the above: their sum (a list in a list is summed too).

:func:`schema` gives the JSON Schema of a time function whose values are of a quantity kind
(``angle``, ``length``, ``force``, ``torque``, ``angular_rate``, ``velocity``): the
generator (:mod:`mbsim.model.schemagen`) puts it at ``#/$defs/function_<kind>``, for element
fragments to ``$ref``. :func:`check` finds what a schema cannot (strictly increasing times,
equal lengths, ...), :func:`compile` turns an SI spec (validated, defaulted, converted by
:mod:`mbsim.model.schema`) into a program, :func:`evaluate` runs it.

Program encoding
----------------
A program is a 1-D float64 array; integers (counts, codes) are stored as exact floats.
Several programs may be concatenated into one array (:func:`pack`): each is addressed by its
offset ``o``::

    P[o]       number of terms N
    P[o + 1]   length of the whole program (header included)
    then N terms, term j at q:   P[q] kind code, P[q + 1] term length, then its parameters

    CONST (0)   c                                   c
    SINE  (1)   A, ω, φ                             A sin(ω t + φ)
    POLY  (2)   s, n, a_{n-1}, ..., a_0             Σ a_k (t − s)^k  (highest power first)
    PIECES (3)  periodic, m, K, x_0..x_m,           piecewise polynomial (scipy PPoly's
                c[0, 0..K-1], ..., c[m-1, 0..K-1]   layout, transposed): on [x_i, x_{i+1})
                                                    Σ_k c[i, k] (t − x_i)^(K−1−k)

A PIECES term without ``periodic`` extends its first piece below x_0 and its last above x_m
(as ``PPoly(extrapolate=True)``): a held end is a constant piece [x_m, x_m + w) added by
:func:`compile`, a ramp's last piece is its straight line. A periodic one wraps t into
[x_0, x_m) first. The interval is found by bisection (log2 m comparisons). The constants
of a sum are merged into one CONST term. Cost: one sin and cos per sine term, one Horner
pass per polynomial or piece term.

Guarantees
----------
* At a breakpoint the piece on its right is used (right-continuous): at a table's t_last the
  hold has begun, at the start of a ramp without blend the rate is already ``rate``.
* :func:`mbsim.model.schema.to_si` leaves a plain number as written (an int stays an int);
  :func:`compile` converts.
* :func:`evaluate` returns f, f', f'' in closed form (no differencing), for every float t;
  it is plain Python on scalars that numba compiles in nopython mode: no Python objects,
  no exceptions, no allocation. Compiled and interpreted, it gives the same floats (the
  same operations in the same order: bit for bit on the tests' 200,000 values, which
  allow 1 ulp).
* :func:`values` is its NumPy twin on arrays (the same formulas, vectorised; equal to it to
  rounding), for the reference solver and post-processing.
* :func:`integrate` gives the program of F(t) = ∫_{t0}^t f ds (F(t0) = 0 to rounding), in
  closed form for constants, sines and polynomials and exactly (PPoly.antiderivative) for
  pieces. A repeating table's integral is a periodic part plus the mean times (t − t_first):
  it grows by the per-period integral each period. Held ends integrate to straight lines.
"""
from __future__ import annotations

import difflib
import json
import math
import os
import numpy as np

# -- the kinds of the file ------------------------------------------------------------------
KINDS = ("sine", "ramp", "smooth_step", "polynomial", "table")
# the value kinds a time function may have (schema), and the kind of a ramp's rate for each
VALUE_KINDS = ("angle", "length", "force", "torque", "angular_rate", "velocity")
RATE_KIND = {"angle": "angular_rate", "length": "velocity", "force": "force_rate",
             "torque": "torque_rate", "angular_rate": "angular_acceleration",
             "velocity": "acceleration"}
FREQUENCY_KEYS = ("frequency", "period", "angular_frequency")
# every key of each kind and its default (None: required; (): optional, no default)
_KEYS = {
    "sine": {"amplitude": None, "frequency": (), "period": (), "angular_frequency": (),
             "phase": 0.0, "offset": 0.0},
    "ramp": {"rate": None, "start": 0.0, "blend": 0.0},
    "smooth_step": {"from": 0.0, "to": None, "start": None, "end": None},
    "polynomial": {"coefficients": None, "start": 0.0},
    "table": {"times": None, "values": None, "interpolation": "cubic", "repeat": False},
}

# -- program term codes ---------------------------------------------------------------------
CONST = 0
SINE = 1
POLY = 2
PIECES = 3
HEADER = 2  # number of terms, program length

TWO_PI = 2.0 * math.pi


# ===========================================================================================
# evaluation (compiled by mbsim.kernels.timefn; keep to scalars, loops and math)
# ===========================================================================================
def horner(P, first, k, u):
    """The polynomial of the k coefficients P[first:first + k] (highest power first) at u:
    its value, derivative and half its second derivative, by Horner's scheme."""
    pv = 0.0
    pd = 0.0
    ph = 0.0
    for i in range(first, first + k):
        ph = ph * u + pd
        pd = pd * u + pv
        pv = pv * u + P[i]
    return pv, pd, ph


def evaluate(P, o, t):
    """Value, first and second derivative at time ``t`` of the program at ``P[o]``.

    ``P`` a float64 array holding the program (see the module docstring) at offset ``o``.
    It calls only :mod:`math` and :func:`horner`, which :mod:`mbsim.kernels.timefn`
    registers with ``register_jitable`` beside it, so that compiled code can call it.
    """
    n = int(P[o])
    q = o + 2
    v = 0.0
    d = 0.0
    dd = 0.0
    for _ in range(n):
        code = int(P[q])
        if code == CONST:
            v += P[q + 2]
        elif code == SINE:
            a = P[q + 2]
            w = P[q + 3]
            x = w * t + P[q + 4]
            s = math.sin(x)
            c = math.cos(x)
            v += a * s
            d += a * w * c
            dd -= a * w * w * s
        elif code == POLY:
            pv, pd, ph = horner(P, q + 4, int(P[q + 3]), t - P[q + 2])
            v += pv
            d += pd
            dd += 2.0 * ph
        else:  # PIECES
            m = int(P[q + 3])
            kk = int(P[q + 4])
            xb = q + 5
            tt = t
            if P[q + 2] != 0.0:  # periodic: wrap into [x_0, x_m)
                x0 = P[xb]
                period = P[xb + m] - x0
                # Python's float %: exact (fmod, sign of the period), in [0, period]; NaN
                # for a NaN or infinite t, never an exception
                tt = x0 + (t - x0) % period
            lo = 0
            hi = m - 1
            while lo < hi:  # the last i with x_i <= tt (0 below x_0)
                mid = (lo + hi + 1) // 2
                if tt >= P[xb + mid]:
                    lo = mid
                else:
                    hi = mid - 1
            pv, pd, ph = horner(P, xb + m + 1 + lo * kk, kk, tt - P[xb + lo])
            v += pv
            d += pd
            dd += 2.0 * ph
        q += int(P[q + 1])
    return v, d, dd


def _horner(coeffs, u):
    """NumPy Horner: p, p', p'' of rows ``coeffs[..., k]`` (highest power first) at ``u``."""
    pv = np.zeros_like(u)
    pd = np.zeros_like(u)
    ph = np.zeros_like(u)
    for k in range(coeffs.shape[-1]):
        ph = ph * u + pd
        pd = pd * u + pv
        pv = pv * u + coeffs[..., k]
    return pv, pd, 2.0 * ph


def values(P, t, o=0):
    """The NumPy twin of :func:`evaluate`: f, f', f'' of the program at ``P[o]`` at the times
    ``t`` (any shape), as three float64 arrays of that shape."""
    t = np.asarray(t, dtype=float)
    v = np.zeros_like(t)
    d = np.zeros_like(t)
    dd = np.zeros_like(t)
    for code, p in terms(P, o):
        if code == CONST:
            v = v + p[0]
        elif code == SINE:
            a, w, phi = p
            x = w * t + phi
            s, c = np.sin(x), np.cos(x)
            v, d, dd = v + a * s, d + a * w * c, dd - a * w * w * s
        elif code == POLY:
            pv, pd, pdd = _horner(np.asarray(p[2:]), t - p[0])
            v, d, dd = v + pv, d + pd, dd + pdd
        else:
            periodic, x, c = _pieces(p)
            tt = t
            if periodic:
                period = x[-1] - x[0]
                tt = x[0] + np.mod(t - x[0], period)
            i = np.clip(np.searchsorted(x, tt, side="right") - 1, 0, len(x) - 2)
            pv, pd, pdd = _horner(c[i], tt - x[i])
            v, d, dd = v + pv, d + pd, dd + pdd
    return v, d, dd


# ===========================================================================================
# programs: building and reading
# ===========================================================================================
def terms(P, o=0):
    """The terms of the program at ``P[o]``: a list of ``(code, parameters)`` (parameters a
    float64 array view, without code and length)."""
    P = np.asarray(P, dtype=float)
    out = []
    q = o + HEADER
    for _ in range(int(P[o])):
        size = int(P[q + 1])
        out.append((int(P[q]), P[q + 2:q + size]))
        q += size
    return out


def _pieces(p):
    """(periodic, breakpoints x (m+1,), coefficients c (m, K)) of a PIECES term's parameters."""
    m, k = int(p[1]), int(p[2])
    x = np.asarray(p[3:4 + m])
    return bool(p[0]), x, np.asarray(p[4 + m:4 + m + m * k]).reshape(m, k)


def _term(code, params) -> np.ndarray:
    params = np.asarray(params, dtype=float).ravel()
    return np.concatenate(([float(code), 2.0 + params.size], params))


def _const(c):
    return _term(CONST, [c])


def _sine(a, w, phi):
    return _term(SINE, [a, w, phi])


def _poly(start, coeffs_high_first):
    c = np.asarray(coeffs_high_first, dtype=float)
    return _term(POLY, np.concatenate(([start, c.size], c)))


def _pieces_term(x, c, periodic=False):
    """A PIECES term of breakpoints ``x`` (m+1) and coefficients ``c`` (m, K), highest
    power first (``PPoly(c.T, x)``)."""
    x = np.asarray(x, dtype=float)
    c = np.asarray(c, dtype=float)
    m, k = c.shape
    assert x.size == m + 1
    return _term(PIECES, np.concatenate(([1.0 if periodic else 0.0, m, k], x, c.ravel())))


def _program(term_list) -> np.ndarray:
    """A program of terms, its constants merged into one (first) CONST term."""
    const = 0.0
    rest = []
    have_const = False
    for t in term_list:
        if int(t[0]) == CONST:
            const += float(t[2])
            have_const = True
        else:
            rest.append(t)
    if have_const or not rest:
        rest.insert(0, _const(const))
    body = np.concatenate(rest)
    return np.concatenate(([float(len(rest)), HEADER + body.size], body))


def fastest(P) -> float:
    """The largest angular frequency ω (rad/s) of the program's sines, 0 without one: the
    time scale a drive or load sets for the step (the dt check)."""
    return max([float(p[1]) for code, p in terms(P) if code == SINE] + [0.0], key=abs)


def plus(P, c: float) -> np.ndarray:
    """The program of f(t) + c (``P`` a program at offset 0): a motor in speed mode holds its
    initial angle plus the integral of its rate."""
    return _program([_term(code, params) for code, params in terms(P)] + [_const(float(c))])


def pack(programs) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate programs into one array: ``(P, offsets)``, program i at ``P[offsets[i]]``."""
    programs = [np.asarray(p, dtype=float) for p in programs]
    offsets = np.cumsum([0] + [p.size for p in programs[:-1]]).astype(np.int64)
    return (np.concatenate(programs) if programs else np.zeros(0)), offsets


# ===========================================================================================
# compile: SI spec -> program
# ===========================================================================================
def compile(spec) -> np.ndarray:  # noqa: A001  (the name of the task: spec -> program)
    """The program (1-D float64 array, see the module docstring) of an SI time function.

    ``spec`` is what :func:`mbsim.model.schema.to_si` makes of a file's time function: a
    number, a mapping ``{kind: {...}}`` with SI numbers (missing defaults are filled here
    too) or a list of them. Raises ``ValueError`` with :func:`check`'s messages when the
    spec is not valid.
    """
    problems = check(spec)
    if problems:
        raise ValueError("; ".join(_where(p) + m for p, m, _ in problems))
    return _program(_compile_terms(spec))


def _where(path) -> str:
    return (".".join(str(k) for k in path) + ": ") if path else ""


def _compile_terms(spec) -> list[np.ndarray]:
    if isinstance(spec, list):
        return [t for item in spec for t in _compile_terms(item)]
    if not isinstance(spec, dict):
        return [_const(float(spec))]
    (kind, p), = spec.items()
    p = _with_defaults(kind, p)
    if kind == "sine":
        out = [_sine(p["amplitude"], omega(p), p["phase"])]
        return out + ([_const(p["offset"])] if p["offset"] != 0.0 else [])
    if kind == "polynomial":
        c = [float(x) for x in p["coefficients"]]
        if len(c) == 1:
            return [_const(c[0])]
        return [_poly(p["start"], c[::-1])]
    return [_pieces_term(*_piecewise(kind, p))]


def _with_defaults(kind, params) -> dict:
    out = {k: v for k, v in _KEYS[kind].items() if v is not None and v != ()}
    out.update(params)
    return out


def omega(sine_params) -> float:
    """The angular frequency ω (rad/s) of a sine's SI parameters."""
    if "frequency" in sine_params:
        return TWO_PI * float(sine_params["frequency"])
    if "period" in sine_params:
        return TWO_PI / float(sine_params["period"])
    return float(sine_params["angular_frequency"])


def _piecewise(kind, p):
    """(x, c, periodic) of a ramp, smooth step or table: breakpoints and coefficients."""
    if kind == "ramp":
        r, a, b = float(p["rate"]), float(p["start"]), float(p["blend"])
        if b > 0.0:
            # rate·b·(s⁶ − 3s⁵ + 2.5s⁴), s = u/b, in powers of u = t − start
            blend = [r / b ** 5, -3.0 * r / b ** 4, 2.5 * r / b ** 3, 0.0, 0.0, 0.0, 0.0]
            line = [0.0] * 5 + [r, 0.5 * r * b]
            zero = [0.0] * 7
            return [a - _pad(b), a, a + b, a + b + _pad(b)], [zero, blend, line], False
        return [a - 1.0, a, a + 1.0], [[0.0, 0.0], [r, 0.0]], False
    if kind == "smooth_step":
        f0, f1 = float(p["from"]), float(p["to"])
        a, e = float(p["start"]), float(p["end"])
        h, dl = e - a, f1 - f0
        step = [6.0 * dl / h ** 5, -15.0 * dl / h ** 4, 10.0 * dl / h ** 3, 0.0, 0.0, f0]
        return ([a - _pad(h), a, e, e + _pad(h)],
                [[0.0] * 5 + [f0], step, [0.0] * 5 + [f1]], False)
    # table
    x = np.array([float(v) for v in p["times"]])
    y = np.array([float(v) for v in p["values"]])
    repeat = bool(p["repeat"])
    if p["interpolation"] == "linear":
        c = np.column_stack((np.diff(y) / np.diff(x), y[:-1]))
    else:
        from scipy.interpolate import CubicSpline

        if x.size == 2 and repeat:  # a periodic spline through two equal values: constant
            c = np.array([[0.0, 0.0, 0.0, y[0]]])
        else:
            c = CubicSpline(x, y, bc_type="periodic" if repeat else "not-a-knot").c.T
    if repeat:
        return x, c, True
    k = c.shape[1]
    w = _pad(x[-1] - x[0])
    held0 = np.zeros((1, k))
    held0[0, -1] = y[0]
    held1 = np.zeros((1, k))
    held1[0, -1] = y[-1]
    return (np.concatenate(([x[0] - w], x, [x[-1] + w])),
            np.vstack((held0, c, held1)), False)


def _pad(span) -> float:
    """The width of an end piece that is extended (its width is immaterial; keep it wide)."""
    return max(1.0, float(span))


# ===========================================================================================
# integrate
# ===========================================================================================
def integrate(f, t0: float = 0.0) -> np.ndarray:
    """The program of F(t) = ∫_{t0}^t f(s) ds, F(t0) = 0, of a spec or program ``f``.

    Constants become lines c·(t − t0), a sine A sin(ωt + φ) the sine −(A/ω) sin(ωt + φ + π/2),
    a polynomial its antiderivative, pieces ``PPoly.antiderivative`` (continuous; an
    extended end piece integrates to its extension: a held end to a straight line). A
    periodic pieces term of mean m (over its period T) becomes the periodic antiderivative
    of f − m plus the line m·(t − x_0): each period adds m·T, the per-period integral. A
    program may be integrated again.
    """
    from scipy.interpolate import PPoly

    P = f if isinstance(f, np.ndarray) else compile(f)
    t0 = float(t0)
    out = []
    for code, p in terms(P):
        if code == CONST:
            out.append(_poly(t0, [p[0], 0.0]))
        elif code == SINE:
            a, w, phi = p
            out.append(_sine(-a / w, w, phi + 0.5 * math.pi))
        elif code == POLY:
            out.append(_poly(p[0], np.polyint(np.asarray(p[2:]))))
        else:
            periodic, x, c = _pieces(p)
            if periodic:
                mean = PPoly(c.T, x).integrate(x[0], x[-1]) / (x[-1] - x[0])
                c = c.copy()
                c[:, -1] -= mean
                out.append(_poly(x[0], [mean, 0.0]))
            anti = PPoly(c.T, x).antiderivative()
            out.append(_pieces_term(anti.x, anti.c.T, periodic))
    F = _program(out)
    v0 = evaluate(F, 0, t0)[0]
    return _program(out + [_const(-v0)]) if v0 != 0.0 else F


# ===========================================================================================
# check: what the schema cannot say
# ===========================================================================================
def check(spec, path: tuple = ()) -> list[tuple[tuple, str, str]]:
    """The semantic problems of an SI time function ``spec`` at key path ``path``.

    A list of ``(key path, message, hint)``, the key paths extending ``path`` (so that the
    caller reports FILE:LINE:COL, e.g. ``self.add(*problem)`` in
    :mod:`mbsim.model.semantics2`). Empty when ``spec`` can be compiled. It also reports
    what the schema rejects (unknown kinds or keys, missing keys, wrong types), for specs
    that did not come through the schema.
    """
    out: list = []
    _check(spec, tuple(path), out)
    return out


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check(spec, path, out) -> None:
    if isinstance(spec, list):
        if not spec:
            out.append((path, "an empty list: a sum of no time functions",
                        "give at least one function in the list, or a number for a "
                        "constant"))
        for i, item in enumerate(spec):
            _check(item, path + (i,), out)
        return
    if _is_number(spec):
        if not math.isfinite(spec):
            out.append((path, f"{spec} is not a finite number", "give a finite value"))
        return
    if not isinstance(spec, dict):
        what = f"the string '{spec}'" if isinstance(spec, str) else type(spec).__name__
        out.append((path, f"expected a time function, got {what}",
                    "give a number (SI), a mapping with one of " + ", ".join(KINDS)
                    + " or a list of these (their sum); unit strings are converted to SI "
                    "before this check"))
        return
    if len(spec) != 1:
        if not spec:
            out.append((path, "an empty mapping names no kind of time function",
                        "give one of " + ", ".join(KINDS)))
        else:
            named = ", ".join(f"'{k}'" for k in spec)
            out.append((path, f"a time function names one kind; this mapping has "
                              f"{len(spec)} keys ({named})",
                        "to add functions, write them as a list: [{sine: ...}, {ramp: ...}]"))
        return
    (kind, params), = spec.items()
    if kind not in _KEYS:
        close = difflib.get_close_matches(str(kind), KINDS, n=1, cutoff=0.6)
        out.append((path + (kind,), f"unknown kind of time function '{kind}'",
                    f"did you mean '{close[0]}'?" if close else "give one of " + ", ".join(KINDS)))
        return
    here = path + (kind,)
    if not isinstance(params, dict):
        needed = ", ".join(k for k, v in _KEYS[kind].items() if v is None)
        out.append((here, f"the parameters of a {kind} are a mapping",
                    f"write '{kind}: {{{needed}: ...}}'"))
        return
    bad = False
    for key in params:
        if key not in _KEYS[kind]:
            close = difflib.get_close_matches(str(key), list(_KEYS[kind]), n=1, cutoff=0.6)
            out.append((here + (key,), f"unknown key '{key}' of a {kind}",
                        f"did you mean '{close[0]}'?" if close
                        else "allowed keys: " + ", ".join(_KEYS[kind])))
            bad = True
    for key, default in _KEYS[kind].items():
        if default is None and key not in params:
            out.append((here, f"missing required key '{key}' of a {kind}", f"add '{key}: ...'"))
            bad = True
    if bad:
        return
    n_before = len(out)
    for key, value in params.items():
        if key in ("coefficients", "times", "values"):
            if not isinstance(value, list) or not all(_is_number(x) for x in value):
                out.append((here + (key,), f"'{key}' is a list of numbers (SI)",
                            f"write '{key}: [..., ...]'"))
            elif not all(math.isfinite(x) for x in value):
                i = next(i for i, x in enumerate(value) if not math.isfinite(x))
                out.append((here + (key, i), f"{value[i]} is not a finite number",
                            "give a finite value"))
        elif key == "interpolation":
            if value not in ("linear", "cubic"):
                out.append((here + (key,), f"unknown interpolation '{value}'",
                            "give 'linear' or 'cubic'"))
        elif key == "repeat":
            if not isinstance(value, bool):
                out.append((here + (key,), "'repeat' is true or false", "write 'repeat: true'"))
        elif not _is_number(value):
            out.append((here + (key,), f"'{key}' is a number (SI), not {type(value).__name__}",
                        "give a number; unit strings are converted to SI before this check"))
        elif not math.isfinite(value):
            out.append((here + (key,), f"{value} is not a finite number", "give a finite value"))
    if len(out) > n_before:
        return
    globals()["_check_" + kind](params, here, out)


def _check_sine(p, here, out) -> None:
    given = [k for k in FREQUENCY_KEYS if k in p]
    if not given:
        out.append((here, "a sine needs its frequency: none of frequency, period, "
                          "angular_frequency is given",
                    "give one: 'frequency: 1.5 Hz', 'period: 2 s' or "
                    "'angular_frequency: 3 rad/s'"))
    elif len(given) > 1:
        out.append((here + (given[1],), f"a sine takes one of frequency, period, "
                                        f"angular_frequency; {' and '.join(given)} are given",
                    f"keep one of {' and '.join(given)}"))
    else:
        key = given[0]
        unit = {"frequency": "Hz", "period": "s", "angular_frequency": "rad/s"}[key]
        if not p[key] > 0:
            out.append((here + (key,), f"the {key.replace('_', ' ')} {p[key]:g} {unit} of a "
                                       f"sine must be > 0",
                        "give a positive value; reverse a sine by a negative amplitude or "
                        "a phase of 180 deg"))


def _check_ramp(p, here, out) -> None:
    if p.get("blend", 0.0) < 0:
        out.append((here + ("blend",), f"the blend {p['blend']:g} s of a ramp is negative",
                    "give a blend >= 0 s (0: the rate starts at once)"))


def _check_smooth_step(p, here, out) -> None:
    if not p["end"] > p["start"]:
        out.append((here + ("end",), f"the smooth step ends at {p['end']:g} s, not after its "
                                     f"start {p['start']:g} s",
                    "give an end later than the start"))


def _check_polynomial(p, here, out) -> None:
    if not p["coefficients"]:
        out.append((here + ("coefficients",), "a polynomial needs at least one coefficient",
                    "give [c0, c1, ...]: c0 + c1 (t - start) + ..."))


def _check_table(p, here, out) -> None:
    times, vals = p["times"], p["values"]
    if len(times) < 2:
        out.append((here + ("times",), f"a table needs at least 2 times, it has {len(times)}",
                    "give two or more times, or a number for a constant"))
        return
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            out.append((here + ("times", i), f"times[{i}] = {times[i]:g} s is not after "
                                             f"times[{i - 1}] = {times[i - 1]:g} s: the "
                                             "times must be strictly increasing",
                        "sort the times and give each once"))
            return
    if len(vals) != len(times):
        out.append((here + ("values",), f"{len(vals)} values for {len(times)} times",
                    "give one value per time"))
        return
    if (p.get("repeat", False) and p.get("interpolation", "cubic") == "cubic"
            and vals[-1] != vals[0]):
        out.append((here + ("values", len(vals) - 1),
                    f"a repeating cubic table must end where it starts: values[-1] = "
                    f"{vals[-1]:g} differs from values[0] = {vals[0]:g}",
                    "make the last value equal the first (the spline is periodic), or use "
                    "'interpolation: linear' for a jump back each period"))


# ===========================================================================================
# describe, periods
# ===========================================================================================
def describe(spec, unit: str = "") -> str:
    """A short human text of an SI time function, e.g. ``0.1745 rad·sin(2π·1.5 Hz·t)``;
    ``unit`` is the SI unit of its values (``rad``, ``m``, ``N``...), shown after them."""
    u = f" {unit}" if unit else ""
    ru = f" {unit}/s" if unit else " /s"
    if isinstance(spec, list):
        return " + ".join(describe(s, unit) for s in spec)
    if not isinstance(spec, dict):
        return f"{_g(spec)}{u}"
    (kind, p), = spec.items()
    p = _with_defaults(kind, p)
    if kind == "sine":
        if "frequency" in p:
            arg = f"2π·{_g(p['frequency'])} Hz·t"
        elif "period" in p:
            arg = f"2π·t/{_g(p['period'])} s"
        else:
            arg = f"{_g(p['angular_frequency'])} rad/s·t"
        if p["phase"]:
            arg += f" {'+' if p['phase'] > 0 else '−'} {_g(abs(p['phase']))} rad"
        text = f"{_g(p['amplitude'])}{u}·sin({arg})"
        if p["offset"]:
            text += f" {'+' if p['offset'] > 0 else '−'} {_g(abs(p['offset']))}{u}"
        return text
    if kind == "ramp":
        text = f"ramp {_g(p['rate'])}{ru} from t = {_g(p['start'])} s"
        return text + (f" (blend {_g(p['blend'])} s)" if p["blend"] else "")
    if kind == "smooth_step":
        return (f"smooth step {_g(p['from'])} → {_g(p['to'])}{u} over "
                f"[{_g(p['start'])}, {_g(p['end'])}] s")
    if kind == "polynomial":
        tau = "t" if not p["start"] else f"(t − {_g(p['start'])} s)"
        parts = []
        for k, c in enumerate(p["coefficients"]):
            if c or len(p["coefficients"]) == 1:
                power = "" if k == 0 else tau if k == 1 else f"{tau}^{k}"
                parts.append(f"{_g(c)}" + (f"·{power}" if power else ""))
        return f"polynomial {' + '.join(parts) or '0'}{u}"
    times = p["times"]
    return (f"table of {len(times)} points over [{_g(times[0])}, {_g(times[-1])}] s, "
            f"{p['interpolation']}{', repeating' if p['repeat'] else ''}{u and ' (' + unit + ')'}")


def _g(x) -> str:
    return f"{float(x):.4g}"


def periods(spec, rtol: float = 1e-9) -> float | None:
    """The period (s) of a purely periodic SI time function, else ``None``.

    A sine's 2π/ω, a repeating table's t_last − t_first; constants add nothing; a sum has
    the longest of its terms' periods when every other divides it (a whole multiple, to
    ``rtol``), else ``None`` (other commensurate periods are refused). A function with a
    ramp, a smooth step, a non-constant polynomial or a non-repeating table is not periodic.
    """
    found = _periods(spec)
    if not found:
        return None
    longest = max(found)
    for T in found:
        ratio = longest / T
        if abs(ratio - round(ratio)) > rtol * ratio:
            return None
    return longest


def _periods(spec) -> list | None:
    """The periods of the terms (empty: constant), or None when a term is not periodic."""
    if isinstance(spec, list):
        out: list = []
        for s in spec:
            sub = _periods(s)
            if sub is None:
                return None
            out += sub
        return out
    if not isinstance(spec, dict):
        return []
    (kind, p), = spec.items()
    p = _with_defaults(kind, p)
    if kind == "sine":
        return [TWO_PI / omega(p)] if p["amplitude"] else []
    if kind == "polynomial":
        return [] if not any(p["coefficients"][1:]) else None
    if kind == "table" and p["repeat"]:
        return [float(p["times"][-1]) - float(p["times"][0])]
    return None


# ===========================================================================================
# schema
# ===========================================================================================
def _quantities() -> dict:
    """The quantity kinds of ``schema_base.json`` (read here so that the generator can build
    the function definitions before the generated schema has the kinds)."""
    base = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                        "model", "schema_base.json")
    with open(base, encoding="utf-8") as fh:
        defs = json.load(fh)["$defs"]
    return {k: v for k, v in defs.items() if "x-units" in v}


def schema(kind: str) -> dict:
    """The JSON Schema of a time function whose values are of quantity ``kind``.

    Meant for ``#/$defs/function_<kind>`` of the mechanism schema (its ``$ref`` s name the
    quantity definitions and, for a list's items, ``#/$defs/function_<kind>`` itself).

    The node lists the JSON types it takes and carries the constraints of each where JSON
    Schema applies them to that type only (``properties``, ``additionalProperties``,
    ``min/maxProperties`` to a mapping, ``items`` to a list; a string is checked by the
    quantity's own definition through ``if``/``then``), so that jsonschema's errors are the
    specific ones (an unknown key, a bad unit) rather than one failed alternative. Its
    ``anyOf`` never fails: it is there for :func:`mbsim.model.schema.to_si`, whose walk picks
    an alternative by JSON type, and its string alternative carries the quantity's unit
    table, so that a unit string converts to SI.
    """
    if kind not in RATE_KIND:
        raise ValueError(f"no time functions of '{kind}': the kinds are {', '.join(RATE_KIND)}")
    q = _quantities()[kind]
    unit, example, title = q["x-unit"], q["x-example"], q["title"]
    rate = _quantities()[RATE_KIND[kind]]

    def ref(name, description, **extra):
        return {"$ref": f"#/$defs/{name}", **extra, "description": description}

    sine = {
        "type": "object", "additionalProperties": False, "required": ["amplitude"],
        "description": f"offset + amplitude·sin(ω t + phase), ω given by exactly one of "
                       f"frequency, period, angular_frequency.",
        "properties": {
            "amplitude": ref(kind, f"The amplitude ({unit})."),
            "frequency": ref("frequency", "The frequency f (> 0): ω = 2π f.",
                             exclusiveMinimum=0),
            "period": ref("time", "The period T (> 0): ω = 2π/T.", exclusiveMinimum=0),
            "angular_frequency": ref("angular_rate", "The angular frequency ω (> 0).",
                                     exclusiveMinimum=0),
            "phase": ref("angle", "The phase at t = 0.", default=0),
            "offset": ref(kind, f"The mean value ({unit}).", default=0),
        },
    }
    ramp = {
        "type": "object", "additionalProperties": False, "required": ["rate"],
        "description": "0 before start, then rising at rate; with blend > 0 the rate rises "
                       "from 0 over [start, start + blend] by the quintic smooth step, so "
                       "that value, rate and acceleration are continuous.",
        "properties": {
            "rate": ref(RATE_KIND[kind], f"The rate of rise ({rate['x-unit']})."),
            "start": ref("time", "When it starts.", default=0),
            "blend": ref("time", "How long the rate takes to rise to its value (0: at once).",
                         default=0, minimum=0),
        },
    }
    step = {
        "type": "object", "additionalProperties": False, "required": ["to", "start", "end"],
        "description": "from until start, to from end on, and between them the quintic "
                       "smooth step 6s^5 - 15s^4 + 10s^3 (C2).",
        "properties": {
            "from": ref(kind, "The value until start.", default=0),
            "to": ref(kind, "The value from end on."),
            "start": ref("time", "When it leaves from."),
            "end": ref("time", "When it reaches to (after start)."),
        },
    }
    poly = {
        "type": "object", "additionalProperties": False, "required": ["coefficients"],
        "description": "c0 + c1 (t - start) + c2 (t - start)^2 + ...",
        "properties": {
            "coefficients": {"type": "array", "items": {"type": "number"},
                             "description": f"[c0, c1, ...] as plain SI numbers: c_k in "
                                            f"{unit}/s^k."},
            "start": ref("time", "The time origin of the powers.", default=0),
        },
    }
    table = {
        "type": "object", "additionalProperties": False, "required": ["times", "values"],
        "description": "Interpolation through (times[i], values[i]). Without repeat it holds "
                       "the end values outside [times[0], times[-1]] (zero derivatives).",
        "properties": {
            "times": {"type": "array", "items": {"$ref": "#/$defs/time"},
                      "description": "The times: strictly increasing, at least 2."},
            "values": {"type": "array", "items": {"$ref": f"#/$defs/{kind}"},
                       "description": f"The values ({unit}), one per time."},
            "interpolation": {"type": "string", "enum": ["cubic", "linear"],
                              "default": "cubic",
                              "description": "'cubic': the C2 spline with not-a-knot ends "
                                             "(periodic with repeat), as scipy's "
                                             "CubicSpline; 'linear': straight pieces."},
            "repeat": {"type": "boolean", "default": False,
                       "description": "Repeat with period times[-1] - times[0] (cubic: "
                                      "needs values[-1] == values[0])."},
        },
    }
    kinds = ", ".join(KINDS)
    return {
        "title": f"time function ({title})",
        "x-unit": unit,
        "description": f"A time function of {title} ({unit}): a constant (a number in "
                       f"{unit} or a string such as '{example}'), a mapping with one key "
                       f"naming its kind ({kinds}), or a list of these: their sum.",
        "x-error": f"give a number ({unit}), a string such as '{example}', a mapping with "
                   f"one of {kinds}, or a list of these (their sum)",
        "type": ["number", "string", "object", "array"],
        "anyOf": [
            {"type": "string", "title": title, "x-unit": unit, "x-units": q["x-units"],
             "x-example": example},
            {"not": {"type": "string"}},
        ],
        "if": {"type": "string"},
        "then": {"$ref": f"#/$defs/{kind}"},
        "additionalProperties": False,
        "minProperties": 1,
        "maxProperties": 1,
        "properties": {"sine": sine, "ramp": ramp, "smooth_step": step, "polynomial": poly,
                       "table": table},
        "items": {"$ref": f"#/$defs/function_{kind}"},
    }
