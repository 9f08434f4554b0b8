"""mbsim: multibody system simulation based on Hamilton's weak principle (HWP)."""
from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__", "load_model", "MbsimError"]

from mbsim.errors import MbsimError


def load_model(path, *, text=None):
    """Load, validate and resolve a mechanism file into a :class:`mbsim.model.Model`."""
    from mbsim.model.loader import load_model as _load

    return _load(path, text=text)
