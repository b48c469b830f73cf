"""Writing one file so that it is never seen half-written (simulate outputs, verify's
report update); whole builds go through :func:`nrcgen.build.write_build`."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from nrcgen.errors import NrcgenError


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
