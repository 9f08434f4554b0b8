"""One writer per results file: an exclusive lock held for the whole run.

``mbsim run`` (also ``--resume``) takes the lock before it touches a results file and
releases it after the file is finished (and, for a resume, moved into place). A second
writer is refused with the PID of the first; readers take no lock and are never blocked.

Why a ``flock`` on a sidecar file ``RESULTS.h5.lock``, not a lock on the ``.h5`` itself:
HDF5 ``flock``\\ s the ``.h5`` file on its own (and drops that lock in SWMR mode), so a lock of
ours on it would fight the library's; POSIX ``fcntl`` record locks are dropped as soon as
*any* descriptor of the file is closed in the process, which HDF5 does freely. A ``flock``
belongs to the open file description of the sidecar, which only this module opens, so
nothing else can drop it; the kernel releases it when the process dies (``kill -9``), so
a stale lock file never blocks a later run. The file holds the PID, for the message.
"""
from __future__ import annotations

import errno
import fcntl
import os
from typing import Optional

from mbsim.errors import MbsimError, Problem


def lock_path(results_path: str) -> str:
    """The sidecar lock file of a results file (beside it, through symlinks)."""
    return os.path.realpath(results_path) + ".lock"


class WriteLock:
    """An exclusive, non-blocking write lock on a results file (see the module docstring)."""

    def __init__(self, results_path: str):
        self.results_path = str(results_path)
        self.path = lock_path(self.results_path)
        self._fd: Optional[int] = None

    def acquire(self) -> None:
        """Take the lock, or raise :class:`MbsimError` naming the process that holds it."""
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                raise MbsimError(Problem(
                    f"cannot create the lock file {self.path} ({exc.strerror})",
                    "write the results in a folder you can write to",
                    file=self.results_path)) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                pid = _read_pid(fd)
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
                    raise MbsimError(Problem(f"cannot lock {self.path} ({exc.strerror})",
                                             "write the results on a local disk",
                                             file=self.results_path)) from None
                who = f"process {pid}" if pid else "another process"
                raise MbsimError(Problem(
                    f"another mbsim run ({who}) is writing this file; nothing was changed",
                    f"wait for it to finish, or stop it first (kill {pid or 'PID'}); readers "
                    f"such as mbsim info work meanwhile", file=self.results_path)) from None
            # The holder before us removes the lock file before it unlocks: if what we
            # locked is no longer the file at the path, lock the new one instead.
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            self._fd = fd
            return

    def release(self) -> None:
        """Remove the lock file, then unlock (in that order: see :meth:`acquire`)."""
        if self._fd is None:
            return
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass
        os.close(self._fd)
        self._fd = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __enter__(self) -> "WriteLock":
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _read_pid(fd: int) -> Optional[int]:
    try:
        text = os.pread(fd, 32, 0).decode().strip()
        return int(text) if text else None
    except (OSError, ValueError):
        return None
