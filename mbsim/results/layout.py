"""The results-file layout: every name, unit and description in one place.

A results file is HDF5, self-describing (NeXus-style) and netCDF-4-readable: every dataset
carries ``long_name`` and, but for the ``component`` labels, ``units`` (SI); every axis of
every dataset has an HDF5 dimension scale, named by the dims declared here, so netCDF and
xarray read labelled arrays without mbsim (see :data:`SCALES` for the arrangement). The
tree (dims in brackets)::

    /                    @format="mbsim-results" @format_version=1 (or 2: below)
                         @mbsim_version
                         @status = running | complete | interrupted | failed   @message
                         @model (the mechanism file's text) @model_path @created (ISO 8601)
                         @method  @dt @t_start @t_end @tolerance @every, and the scheme's
                         options that are set (reference: @rtol @integrator [@atol];
                         hwp: [@order] [@composition])
                         @exact  what the scheme keeps exact (to round-off) and what it
                         does not (:meth:`mbsim.schemes.base.Scheme.exact`)
                         @bodies, @joints (name lists in model order)
    /time                          (N,)   s     [time]  dimension scale of the samples
    /component                     (2,)   "x", "y"  [component]  dimension scale
    /bodies/<body>/position        (N,2)  m     [time, component]
    /bodies/<body>/velocity        (N,2)  m/s   [time, component]
    /joints/<joint>/angle          (N,)   rad   (continuous, not wrapped)
    /joints/<joint>/rate           (N,)   rad/s
    /joints/<joint>/lambda, /mu    (N,)   multipliers of the displacement / momentum constraint
    /energy/kinetic, /potential, /total   (N,)  J
    /energy/dissipated, /input            (N,)  J  total − input + dissipated = E(0)
    /solver/iterations             (N,)   Newton iterations of the step ending at the sample
    /solver/constraint_violation   (N,)   m, max over joints of | |child − pivot| − length |
    (every other time series: [time])
    /sections/<name>/time          (K,)   s     [time]  the section's own dimension scale
                                   (crossing times)   @joint @angle @direction @record; a
                                   time section's (its times phase + k·every) @every @phase
                                   @record
    /sections/<name>/<joint>/angle, /rate  (K,)   [time] (the section's crossing times)
    <group>/time, <group>/component  the scales above, hard-linked (same object, no copy)
                                   into every group whose datasets use them, when the
                                   run finishes (a killed run's file has none)
    /summary                       @steps @iterations @max_iterations @wall_time ... (at the end)
    /checkpoint/floats, /ints, /driver, /sections   (2, ...)  the marching state after the
                                   samples written so far, two alternating slots (resume)
    /checkpoint/sha256             (2,)  digest of each slot; @settings_sha256 the digest of
                                   the model and settings (mbsim.results.checkpoint)

That is format 1, written for models of up to :data:`STACKED_ABOVE` bodies and joints
together. A larger model's file is format 2 (``@format_version=2 @layout="stacked"``): a
group per body and joint made thousands of HDF5 objects (most of a short run's file, and a
set-up that grew with their square: each dimension scale keeps a list of what is attached
to it). In format 2 the bodies' and joints' series of one element type are the columns of
one dataset, along the instance dim (``body``, ``joint``), whose scale holds their names
(see :func:`places` for where each logical series ``bodies/<body>/<key>`` is stored)::

    /bodies/<type>/body            (n,)   names of the bodies of that type, model order [body]
    /bodies/<type>/<key>           (N, n, ...)  [time, body, ...]  e.g. position (N, n, 2)
    /joints/<type>/joint           (n,)   [joint]
    /joints/<type>/<key>           (N, n, ...)  [time, joint, ...]
    /sections/<name>/joint         (k,)   the recorded joints [joint]
    /sections/<name>/angle, /rate  (K, k) [time, joint]

and the rest as in format 1 (drives stay one group each). Its HDF5 chunks hold the run's
samples when it is short (none empty) and as many instances as fit in 64 kB
(:func:`mbsim.results.writer.stacked_chunks`).

While a run is going the file is in HDF5's SWMR mode (every flush leaves it consistent); a
run killed before its end leaves it so, and it opens with ``h5py.File(path, "r", swmr=True)``.
Time series may then differ in length by a chunk: readers cut them to the shortest.
``/summary`` (attributes only) opens in xarray as an empty dataset; ``/checkpoint`` is
mbsim's own and has no dimension scales (xarray gives it phony dims).
"""
from __future__ import annotations

from typing import NamedTuple, Optional

from mbsim.elements.registry import TYPES

FORMAT = "mbsim-results"
# 1: one group per body and joint (/bodies/<body>/position, ...); 2: the stacked layout
# (/bodies/<type>/position (N, n, 2), ...), written for models of more than STACKED_ABOVE
# bodies and joints together (see the module docstring). Both are read and resumed.
FORMAT_VERSION = 2
VERSIONS = (1, 2)  # the versions this mbsim reads and resumes
PER_INSTANCE, STACKED = 1, 2
STACKED_ABOVE = 32

# groups whose datasets are time series (first axis: the samples, scale /time)
TIME_SERIES_GROUPS = ("bodies", "joints", "energy", "solver")

STATUS_RUNNING = "running"
STATUS_COMPLETE = "complete"
STATUS_INTERRUPTED = "interrupted"
STATUS_FAILED = "failed"



class Quantity(NamedTuple):
    """A dataset of the layout: its ``units`` and ``long_name`` attributes (``{name}`` is
    the body's or joint's name) and ``dims``, the names of its axes in order. Each name is
    a dimension scale of :data:`SCALES`; the writer attaches it from this declaration."""

    units: str
    long_name: str
    dims: tuple[str, ...]


# Dimension scales. A dataset's dim resolves as a netCDF-4 dimension does: to the scale of
# that name in the dataset's group or its nearest ancestor (``time``: /time for the time
# series, /sections/<name>/time for a section's datasets; ``component``: /component). A scale
# found in an ancestor is also hard-linked into the dataset's group (the same HDF5 object,
# no copy), so a group opened alone (``xarray.open_dataset(f, group=...)``, which reads only
# the group's own variables) has its coordinates. The links are made when the run finishes
# (see ``mbsim.results.writer._attach_scales`` for why not under SWMR).
TIME = Quantity("s", "time", ("time",))
COMPONENT = Quantity("", "component in the scene frame (x right, y up)", ("component",))
COMPONENTS = ("x", "y")
SCALES = {"time": TIME, "component": COMPONENT}  # at the root, created before the datasets
SIZES = {"component": len(COMPONENTS)}  # fixed-length dims (the others grow with the run)

SAMPLE = ("time",)


def _declared(kind: str) -> dict:
    """type name -> {key: (Quantity, the Chunk field it is written from)}: the datasets the
    element types of ``kind`` declare (``ElementType.outputs``), in registry order."""
    return {t.name: {key: (Quantity(units, long_name, tuple(dims)), source)
                     for key, units, long_name, dims, source in t.outputs}
            for t in TYPES if t.kind == kind}


# a body's and a joint's datasets, by element type, as the types declare them; a file that
# does not say its instances' types (@body_types, @joint_types) has format 1's, the first
# type of each kind
OUTPUTS = {"body": _declared("body"), "joint": _declared("joint")}
DEFAULT_TYPE = {kind: next(iter(by_type)) for kind, by_type in OUTPUTS.items()}


def _quantities(kind: str) -> dict:
    out: dict = {}
    for by_key in OUTPUTS[kind].values():
        for key, (q, _source) in by_key.items():
            out.setdefault(key, q)
    return out


BODY = _quantities("body")  # every key any body type writes (a reader checks keys here)
JOINT = _quantities("joint")


def outputs(kind: str, type_name: str = "") -> dict:
    """{key: (Quantity, Chunk field)} of an instance of element type ``type_name``."""
    return OUTPUTS[kind][type_name or DEFAULT_TYPE[kind]]
ENERGY = {
    "kinetic": Quantity("J", "kinetic energy", SAMPLE),
    "potential": Quantity("J", "potential energy, zero with every rod hanging along gravity",
                          SAMPLE),
    "total": Quantity("J", "total mechanical energy", SAMPLE),
    "dissipated": Quantity("J", "work removed by dampers since the start (cumulative, >= 0)",
                           SAMPLE),
    "input": Quantity("J", "work done on the system by drives and loads since the start "
                           "(cumulative)", SAMPLE),
}
# Datasets a file written before they existed lacks (mbsim before the energy budget): read
# as zeros, and a resume of such a file writes zeros for its samples (nothing dissipated).
ADDED_LATER = ("energy/dissipated", "energy/input")
SOLVER = {
    "iterations": Quantity("1", "Newton iterations of the step ending at the sample", SAMPLE),
    "constraint_violation": Quantity("m", "max over joints of | |child − pivot| − length |",
                                     SAMPLE),
}
# a section's datasets: ``time`` is the section's own scale (its crossings), in its group
SECTION_TIME = Quantity("s", "time of the section crossing", ("time",))
SECTION_JOINT = {
    "angle": Quantity("rad", "angle of {name} at the section crossing (continuous)",
                      ("time",)),
    "rate": Quantity("rad/s", "angular rate of {name} at the section crossing", ("time",)),
}


def tail(q: Quantity) -> tuple[int, ...]:
    """The shape of a dataset after its first (growing) axis."""
    return tuple(SIZES[d] for d in q.dims[1:])


# a drive's datasets (drives/<name>/…), by what it drives (mbsim.model.types.Drive.kind)
_DRIVE_WORK = {
    "work": Quantity("J", "work {name} has put in since the start (cumulative)", SAMPLE),
    "power": Quantity("W", "mean power {name} put in over the step ending at the sample",
                      SAMPLE),
}
DRIVE = {
    "angle": {"torque": Quantity("N m", "torque {name} applies to the hinge's child (its "
                                 "parent gets the opposite; the step's multiplier)", SAMPLE),
              **_DRIVE_WORK},
    "displacement": {"force": Quantity("N", "force {name} applies to the slider's child "
                                       "along the axis (the step's multiplier)", SAMPLE),
                     **_DRIVE_WORK},
    "path": {"force": Quantity("N", "force {name} applies to the body at its point (the "
                               "step's multipliers)", ("time", "component")), **_DRIVE_WORK},
}


def series_shapes(bodies, joints, types: Optional[dict] = None, drives=()) -> dict:
    """Every time series of a file with these body and joint names: path -> its shape
    after the sample axis. ``types``: instance name -> element type name (default: format
    1's); ``drives``: (name, kind) of each drive."""
    types = types or {}
    out = {"time": tail(TIME)}
    for kind, group, names in (("body", "bodies", bodies), ("joint", "joints", joints)):
        for name in names:
            for k, (q, _source) in outputs(kind, types.get(name, "")).items():
                out[f"{group}/{name}/{k}"] = tail(q)
    for name, kind in drives:
        for k, q in DRIVE[kind].items():
            out[f"drives/{name}/{k}"] = tail(q)
    out.update({f"energy/{k}": tail(q) for k, q in ENERGY.items()})
    out.update({f"solver/{k}": tail(q) for k, q in SOLVER.items()})
    return out


# -- where each series is stored -----------------------------------------------------------
# A *series* is named by its logical path, ``bodies/<body>/<key>``, ``joints/<joint>/<key>``,
# ``drives/<drive>/<key>``, ``energy/<key>``, ``solver/<key>``, ``time`` (what
# :func:`series_shapes` lists and ``mbsim plot`` takes, dotted). Format 1 stores each in the
# dataset of that path; format 2 stores the bodies' and joints' series of one element type
# side by side, as the columns of ``bodies/<type>/<key>`` (N, n_type, ...) along the
# instance axis (dim ``body`` or ``joint``: the group's own scale of the instances' names).

INSTANCE_DIM = {"body": "body", "joint": "joint"}
GROUP = {"body": "bodies", "joint": "joints"}


def stacked_for(n_bodies: int, n_joints: int) -> bool:
    """Whether a model of this many bodies and joints is written in format 2's layout."""
    return n_bodies + n_joints > STACKED_ABOVE


class Place(NamedTuple):
    """Where a series is stored: the dataset ``path`` and, in a stacked dataset, the
    series' ``column`` along its instance axis (None: the whole dataset is the series)."""

    path: str
    column: Optional[int] = None


def by_type(kind: str, names, types: Optional[dict] = None) -> dict:
    """type name -> the names of its instances (model order), types in registry order."""
    types = types or {}
    out: dict = {t: [] for t in OUTPUTS[kind]}
    for name in names:
        out[types.get(name, "") or DEFAULT_TYPE[kind]].append(name)
    return {t: tuple(ns) for t, ns in out.items() if ns}


def stacked_groups(bodies, joints, types: Optional[dict] = None) -> list:
    """Format 2's instance groups: (kind, type name, group path, instance names), one per
    element type that has instances."""
    return [(kind, t, f"{GROUP[kind]}/{t}", names)
            for kind, all_names in (("body", bodies), ("joint", joints))
            for t, names in by_type(kind, all_names, types).items()]


def stacked_quantity(kind: str, q: Quantity) -> Quantity:
    """The stacked dataset's Quantity: the instance dim after the samples' (its long name
    says "each body" where the per-instance one names the body)."""
    return Quantity(q.units, q.long_name.format(name=f"each {kind}"),
                    q.dims[:1] + (INSTANCE_DIM[kind],) + q.dims[1:])


def places(bodies, joints, types: Optional[dict] = None, drives=(),
           version: int = PER_INSTANCE) -> dict:
    """logical path -> :class:`Place` of every time series of :func:`series_shapes`, as a
    file of format ``version`` stores it."""
    out = {p: Place(p) for p in series_shapes(bodies, joints, types, drives)}
    if version >= STACKED:
        for kind, t, group, names in stacked_groups(bodies, joints, types):
            for col, name in enumerate(names):
                for key in outputs(kind, t):
                    out[f"{GROUP[kind]}/{name}/{key}"] = Place(f"{group}/{key}", col)
    return out


# format 2's sections: one dataset per quantity, the recorded joints along dim ``joint``
SECTION_STACKED = {k: Quantity(q.units, q.long_name.format(name="each recorded joint"),
                               q.dims + ("joint",)) for k, q in SECTION_JOINT.items()}


def section_places(record, version: int = PER_INSTANCE) -> dict:
    """A section's series ("time", "<joint>/angle", "<joint>/rate") -> :class:`Place`,
    relative to the section's group."""
    out = {"time": Place("time")}
    for col, j in enumerate(record):
        for k in SECTION_JOINT:
            out[f"{j}/{k}"] = Place(k, col) if version >= STACKED else Place(f"{j}/{k}")
    return out
