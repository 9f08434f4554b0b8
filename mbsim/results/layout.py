"""The results-file layout: every name, unit and description in one place.

A results file is HDF5, self-describing (NeXus-style): every dataset carries ``units`` (SI)
and ``long_name``; ``/time`` is an HDF5 dimension scale attached to every time series, so
netCDF/xarray readers see labelled arrays without mbsim. The tree::

    /                    @format="mbsim-results" @format_version=1 @mbsim_version
                         @status = running | complete | interrupted | failed   @message
                         @model (the mechanism file's text) @model_path @created (ISO 8601)
                         @method  @dt @t_start @t_end @tolerance @every, and the scheme's
                         options that are set (reference: @rtol @integrator [@atol])
                         @bodies, @joints (name lists in model order)
    /time                          (N,)   s
    /bodies/<body>/position        (N,2)  m
    /bodies/<body>/velocity        (N,2)  m/s
    /joints/<joint>/angle          (N,)   rad   (continuous, not wrapped)
    /joints/<joint>/rate           (N,)   rad/s
    /joints/<joint>/lambda, /mu    (N,)   multipliers of the displacement / momentum constraint
    /energy/kinetic, /potential, /total   (N,)  J
    /solver/iterations             (N,)   Newton iterations of the step ending at the sample
    /solver/constraint_violation   (N,)   m, max over joints of | |child − pivot| − length |
    /sections/<name>/time          (K,)   s          @joint @angle @direction @record
    /sections/<name>/<joint>/angle, /rate  (K,)
    /summary                       @steps @iterations @max_iterations @wall_time ... (at the end)
    /checkpoint/floats, /ints, /driver, /sections   (2, ...)  the marching state after the
                                   samples written so far, two alternating slots (resume)
    /checkpoint/sha256             (2,)  digest of each slot; @settings_sha256 the digest of
                                   the model and settings (mbsim.results.checkpoint)

While a run is going the file is in HDF5's SWMR mode (every flush leaves it consistent); a
run killed before its end leaves it so, and it opens with ``h5py.File(path, "r", swmr=True)``.
Time series may then differ in length by a chunk: readers cut them to the shortest.
"""
from __future__ import annotations

FORMAT = "mbsim-results"
FORMAT_VERSION = 1

# groups whose datasets are time series (first axis: the samples, scale /time)
TIME_SERIES_GROUPS = ("bodies", "joints", "energy", "solver")

STATUS_RUNNING = "running"
STATUS_COMPLETE = "complete"
STATUS_INTERRUPTED = "interrupted"
STATUS_FAILED = "failed"

# dataset path template -> (units, long_name)
BODY = {
    "position": ("m", "position of {name} in the scene frame (x right, y up)"),
    "velocity": ("m/s", "velocity of {name} in the scene frame"),
}
JOINT = {
    "angle": ("rad", "angle of {name} from straight down, counter-clockwise (continuous)"),
    "rate": ("rad/s", "angular rate of {name}"),
    "lambda": ("N/m", "multiplier λ of the displacement constraint of {name} "
                      "(rod force on the child = 2λ(child − pivot))"),
    "mu": ("kg", "multiplier μ of the momentum constraint of {name}"),
}
ENERGY = {
    "kinetic": ("J", "kinetic energy"),
    "potential": ("J", "potential energy, zero with every rod hanging along gravity"),
    "total": ("J", "total mechanical energy"),
}
SOLVER = {
    "iterations": ("1", "Newton iterations of the step ending at the sample"),
    "constraint_violation": ("m", "max over joints of | |child − pivot| − length |"),
}
SECTION_JOINT = {
    "angle": ("rad", "angle of {name} at the section crossing (continuous)"),
    "rate": ("rad/s", "angular rate of {name} at the section crossing"),
}
TIME = ("s", "time")
SECTION_TIME = ("s", "time of the section crossing")
