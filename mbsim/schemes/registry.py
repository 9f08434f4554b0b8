"""The registry of time schemes: name -> scheme. The only list of schemes.

A new scheme is one module of :mod:`mbsim.schemes` (defining ``SCHEME``; see the rules in
:class:`mbsim.schemes.base.Scheme`) and one line of :data:`MODULES`. The first is the default
``--method``. :func:`register` adds one at run time (a plugin, a test).
"""
from __future__ import annotations

import importlib

from mbsim.schemes.base import Scheme

MODULES = (
    "mbsim.schemes.hwp",
    "mbsim.schemes.reference",
    "mbsim.schemes.hwp_adaptive",
)

SCHEMES: dict[str, Scheme] = {}


def register(scheme: Scheme) -> Scheme:
    """Add ``scheme`` under its name (refused if the name is taken or not declared)."""
    if not isinstance(scheme, Scheme):
        raise TypeError(f"register: {scheme!r} is not a Scheme")
    if not scheme.name or scheme.name != scheme.name.strip().lower() or "," in scheme.name:
        raise ValueError(f"register: scheme name {scheme.name!r} must be lower case, with no "
                         "spaces or commas")
    if scheme.name in SCHEMES:
        raise ValueError(f"register: a scheme {scheme.name!r} is already registered")
    SCHEMES[scheme.name] = scheme
    return scheme


def unregister(name: str) -> None:
    """Remove the scheme ``name`` (a test's toy scheme); the built-in ones stay."""
    if name == DEFAULT:
        raise ValueError(f"unregister: {name!r} is the default scheme")
    SCHEMES.pop(name, None)


def names() -> tuple[str, ...]:
    """Registered scheme names, in registration order."""
    return tuple(SCHEMES)


def schemes() -> tuple[Scheme, ...]:
    return tuple(SCHEMES.values())


def find(name) -> Scheme | None:
    """The scheme ``name``, or None (e.g. a results file's unknown @method)."""
    return SCHEMES.get(name) if isinstance(name, str) else None


def get(name: str) -> Scheme:
    """The scheme ``name``; ValueError naming the registered ones if there is none."""
    scheme = find(name)
    if scheme is None:
        raise ValueError(f"unknown method {name!r}: use one of {', '.join(SCHEMES)}")
    return scheme


for _module in MODULES:
    register(importlib.import_module(_module).SCHEME)

DEFAULT = next(iter(SCHEMES))  # the first line of MODULES
