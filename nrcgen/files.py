"""Writing one file so that it is never seen half-written (simulate outputs, verify's
report update), and the lock that builds and verifications of one output directory take
(whole builds go through :func:`nrcgen.build.write_build`)."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from nrcgen.errors import NrcgenError

try:
    import fcntl
except ImportError:  # Windows: no lock (see directory_lock)
    fcntl = None  # type: ignore[assignment]


def write_atomically(path: Path, text: str) -> None:
    """Write a file through a temporary in the same directory: never half-written, and no
    temporary left behind when the write fails."""
    directory = path.parent
    if not directory.is_dir():
        raise NrcgenError(f"{path}: cannot write: {directory} is not a directory")
    tmp: str | None = None
    try:
        handle, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
        Path(tmp).replace(path)
        tmp = None
    except OSError as exc:
        raise NrcgenError(f"{path}: cannot write: {exc.strerror or exc}") from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                Path(tmp).unlink()


@contextlib.contextmanager
def directory_lock(
    out_dir: Path, waiting: Callable[[str], None] | None = None, shared: bool = False
) -> Iterator[bool]:
    """Hold a ``flock`` on the directory out_dir itself (no lock file) while the block
    runs; yields whether the lock is held. A build holds it exclusively while it replaces
    OUT/NAME (and cleans up after a killed build); ``nrcgen verify`` holds it ``shared``
    while it reads a build and records its result, so no build swaps the directory under
    it, and verifications of one OUT can run together. The kernel drops the lock when its
    process dies, even by SIGKILL. Without ``fcntl`` (Windows) or where flock fails on a
    directory (some network file systems) nothing is locked: builds still replace
    atomically, but concurrent commands on one directory may fail, and leftovers of a
    killed build are left alone. ``waiting`` is told once when another command holds the
    lock (the wait is not silent)."""
    if fcntl is None:
        yield False
        return
    try:
        fd = os.open(out_dir, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        yield False
        return
    mode = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
    try:
        try:
            try:
                fcntl.flock(fd, mode | fcntl.LOCK_NB)
            except BlockingIOError:
                if waiting is not None:
                    waiting(f"waiting for another nrcgen build or verify in {out_dir}")
                fcntl.flock(fd, mode)  # waits for the other command to finish
            locked = True
        except OSError:
            locked = False
        yield locked
    finally:
        os.close(fd)  # releases the lock
