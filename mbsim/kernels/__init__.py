"""The compiled kernels (numba): the only package that imports numba.

On import, the on-disk caches of the compiled kernels are checked against the sources they
are compiled from (:func:`fresh_caches`).
"""
from __future__ import annotations

import glob
import hashlib
import os

HERE = os.path.dirname(os.path.abspath(__file__))
# every module whose functions the kernels compile: the kernels and the element terms
SOURCES = (HERE, os.path.join(os.path.dirname(HERE), "elements"))
STAMP = os.path.join(HERE, "__pycache__", "kernel-sources.sha256")


def _digest() -> str:
    h = hashlib.sha256()
    for folder in SOURCES:
        for path in sorted(glob.glob(os.path.join(folder, "*.py"))):
            h.update(os.path.basename(path).encode())
            with open(path, "rb") as f:
                h.update(f.read())
    return h.hexdigest()


def fresh_caches() -> bool:
    """Remove the cached kernels when any source they are compiled from changed.

    numba invalidates a cached function when *its own* file changes, not when a function
    it calls or inlines from another module does (numba's documented limitation): after
    an edit of an element module, ``newton`` in hwp.py would load machine code with the
    old terms linked in. So the caches next to the sources (``__pycache__``; a wheel
    install rewrites every file, an editable one does not) are stamped with a hash of all
    of them, and a changed hash removes them: the next run compiles afresh. Returns whether
    caches were removed. Caches elsewhere (``NUMBA_CACHE_DIR``) are left to the user.
    """
    try:
        digest = _digest()
        old = open(STAMP, encoding="ascii").read().strip() if os.path.exists(STAMP) else ""
        if old == digest:
            return False
        removed = False
        for folder in SOURCES:
            for path in glob.glob(os.path.join(folder, "__pycache__", "*.nb[ic]")):
                os.remove(path)
                removed = True
        os.makedirs(os.path.dirname(STAMP), exist_ok=True)
        with open(STAMP, "w", encoding="ascii") as f:
            f.write(digest + "\n")
        return removed
    except OSError:  # a read-only install: numba caches elsewhere, or not at all
        return False


fresh_caches()
