"""The per-user cache directory: compiled fast-engine kernels and compiled templates.

Both are code that runs when loaded (a shared library, marshalled template bytecode), so
only a directory private to this user is used: :func:`private_cache_dir` passes over one
that another user made, that is a symbolic link, or that others may write in, for a fresh
private directory of this process. Nothing in a cache changes what a command outputs:
kernels are keyed by their sources and compiler, templates by their source's checksum.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

_private_fallback: Path | None = None


def cache_dir() -> Path:
    """Where the caches live: ``$XDG_CACHE_HOME/nrcgen-fast``, else a per-user directory
    in the temporary directory (created on demand, private to the user)."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "nrcgen-fast"
    uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
    return Path(tempfile.gettempdir()) / f"nrcgen-fast-{uid}"


def private_cache_dir() -> Path:
    """:func:`cache_dir` (created), or, if that directory is not private to this user, a
    fresh private directory for this process. OSError if neither can be made."""
    global _private_fallback
    directory = cache_dir()
    directory.mkdir(parents=True, exist_ok=True, mode=0o700)
    if not hasattr(os, "getuid"):
        return directory
    info = directory.lstat()
    if directory.is_symlink() or info.st_uid != os.getuid() or info.st_mode & 0o022:
        if _private_fallback is None:
            _private_fallback = Path(tempfile.mkdtemp(prefix="nrcgen-fast-"))
        return _private_fallback
    return directory
