"""Writing one file so that it is never seen half-written (simulate outputs, verify's
report update; regular files only), opening an input that must be a regular file (never a
FIFO or device that would block), and the lock that builds and verifications of one
output directory take (whole builds go through :func:`nrcgen.build.write_build`)."""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import stat
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import BinaryIO

from nrcgen.errors import NrcgenError

try:
    import fcntl
except ImportError:  # Windows: no lock (see directory_lock)
    fcntl = None  # type: ignore[assignment]  # the module, or None where there is none


def file_kind(mode: int) -> str | None:
    """What a path whose ``st_mode`` (from ``os.lstat``) is ``mode`` is, when it is not a
    regular file ("a directory", "a FIFO", "a character device", "a symbolic link", ...);
    None for a regular file."""
    if stat.S_ISREG(mode):
        return None
    kinds = (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    )
    return next((name for test, name in kinds if test(mode)), "not a regular file")


def check_output(path: Path) -> os.stat_result | None:
    """Refuse an output path that exists and is not a regular file (one line naming it):
    a directory, FIFO, device, socket, or a symbolic link (refused, not followed: its
    target is never written). Returns the existing file's stat, or None if there is none."""
    try:
        found = os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise NrcgenError(f"{path}: cannot write: {exc.strerror or exc}") from None
    kind = file_kind(found.st_mode)
    if kind is not None:
        raise NrcgenError(f"{path}: cannot write: it is {kind} (nrcgen writes regular files only)")
    return found


@contextlib.contextmanager
def atomic_output(path: Path) -> Iterator[BinaryIO]:
    """A binary file that becomes ``path`` when the block ends without an error: written
    as a temporary in the same directory and renamed over ``path``, so it is never seen
    half-written, and no temporary is left when the block fails.

    ``path`` must be absent or a regular file (:func:`check_output`, checked before and
    again just before the rename). A new file is created with mode 0666 less the umask (as
    any program creates files); a replaced file keeps its permission bits (rwx)."""
    directory = path.parent
    if not directory.is_dir():
        raise NrcgenError(f"{path}: cannot write: {directory} is not a directory")
    check_output(path)
    tmp: Path | None = None
    try:
        fd, tmp = _create_temporary(directory, path.name)
        with os.fdopen(fd, "wb") as stream:
            yield stream
            stream.flush()
            found = check_output(path)
            if found is not None:
                os.fchmod(stream.fileno(), stat.S_IMODE(found.st_mode) & 0o777)
        tmp.replace(path)
        tmp = None
    except OSError as exc:
        raise NrcgenError(f"{path}: cannot write: {exc.strerror or exc}") from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                tmp.unlink()


def _create_temporary(directory: Path, name: str) -> tuple[int, Path]:
    """A new file ``directory/.NAME.XXXXXXXX.tmp`` opened for writing, created with mode
    0666 (the kernel applies the umask; mkstemp would make it 0600)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        candidate = directory / f".{name}.{secrets.token_hex(4)}.tmp"
        try:
            return os.open(candidate, flags, 0o666), candidate
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name in {directory}")


def write_atomically(path: Path, text: str) -> None:
    """Write a text file (UTF-8) through :func:`atomic_output`: never half-written, a
    regular file only, the umask or the replaced file's permissions."""
    with atomic_output(path) as stream:
        stream.write(text.encode("utf-8"))


def open_regular(path: Path) -> BinaryIO:
    """``path`` opened for reading in binary, if it is a regular file: a FIFO or a device
    would block or never end, so it raises :class:`OSError` (``strerror``: "it is a FIFO
    (nrcgen reads regular files only)") as a missing file does. The open does not block
    (``O_NONBLOCK``), and the check is made on the opened file (``fstat``)."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    fd = os.open(path, flags)
    try:
        kind = file_kind(os.fstat(fd).st_mode)
        if kind is not None:
            reason = f"it is {kind} (nrcgen reads regular files only)"
            raise OSError(errno.EINVAL, reason, str(path))
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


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
