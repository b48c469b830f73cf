"""The per-user cache directory: compiled fast-engine kernels and compiled templates.

Both are code that runs when loaded (a shared library, marshalled template bytecode), so
only a directory private to this user is used: :func:`private_cache_dir` passes over one
that another user made, that is a symbolic link, or that others may write in, and one that
cannot be used at all (``$XDG_CACHE_HOME`` naming a file, a directory that cannot be
written), for a fresh private directory of this process, removed when it exits. Nothing
in a cache changes what a command outputs: kernels are keyed by their sources and
compiler, templates by their source's checksum.
"""

from __future__ import annotations

import atexit
import os
import shutil
import stat
import tempfile
from pathlib import Path

from nrcgen.errors import CacheError

_private_fallback: Path | None = None


def cache_dir() -> Path:
    """Where the caches live: ``$XDG_CACHE_HOME/nrcgen-fast``, else a per-user directory
    in the temporary directory (created on demand, private to the user)."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "nrcgen-fast"
    uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
    return Path(tempfile.gettempdir()) / f"nrcgen-fast-{uid}"


def _usable(directory: Path) -> bool:
    """The directory exists (made if need be), is private to this user and writable."""
    try:
        directory.mkdir(parents=True, exist_ok=True, mode=0o700)
        if not hasattr(os, "getuid"):
            return directory.is_dir()
        info = directory.lstat()
    except OSError:
        return False
    return (
        stat.S_ISDIR(info.st_mode)
        and info.st_uid == os.getuid()
        and not info.st_mode & 0o022
        and os.access(directory, os.W_OK | os.X_OK)
    )


def private_cache_dir() -> Path:
    """:func:`cache_dir` (created), or, if that directory cannot be used or is not private
    to this user, a fresh private directory for this process (removed at exit).
    :class:`~nrcgen.errors.CacheError` (an OSError) if neither can be made."""
    global _private_fallback
    try:
        directory = cache_dir()
    except OSError:  # no usable temporary directory for the default either
        directory = None
    if directory is not None and _usable(directory):
        return directory
    if _private_fallback is None:
        try:
            _private_fallback = Path(tempfile.mkdtemp(prefix="nrcgen-fast-"))
        except OSError as exc:
            raise CacheError(
                f"{directory or 'cache'}: no usable cache directory, and no temporary one "
                f"can be made ({exc.strerror or exc}): set XDG_CACHE_HOME or TMPDIR to a "
                "writable directory"
            ) from None
        atexit.register(shutil.rmtree, _private_fallback, ignore_errors=True)
    return _private_fallback
