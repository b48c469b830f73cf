"""``python -m nrcgen`` and the ``nrcgen`` command (:func:`entry`)."""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import sys
import threading
from types import FrameType

EXIT_INTERRUPTED = 130
#: A Ctrl-C that lands inside an import is raised again this much later (seconds).
_IMPORT_RETRY_S = 0.02


def _inside_import(frame: FrameType | None) -> bool:
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _on_sigint(signum: int, frame: FrameType | None) -> None:
    """Ctrl-C as KeyboardInterrupt, except inside an import: there importlib's module-lock
    callback swallows it ("Exception ignored in ... _get_module_lock", and the command
    goes on: 2 of 30 builds interrupted at 0.2-0.5 s here), so it is sent again a moment
    later, until it lands outside one."""
    if _inside_import(frame):
        threading.Timer(_IMPORT_RETRY_S, os.kill, (os.getpid(), signum)).start()
        return
    raise KeyboardInterrupt


def entry() -> int:
    """:func:`nrcgen.cli.main`; Ctrl-C while it loads (numpy, scipy: about a second) is the
    same one line and exit code as later (``cli.EXIT_INTERRUPTED``). Only the interpreter's
    own start (tens of milliseconds, before this runs) keeps Python's default."""
    if threading.current_thread() is threading.main_thread():
        with contextlib.suppress(ValueError, OSError):
            if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
                signal.signal(signal.SIGINT, _on_sigint)
    try:
        from nrcgen.cli import main

        status = main()
    except KeyboardInterrupt:
        sys.stderr.write("nrcgen: interrupted\n")
        status = EXIT_INTERRUPTED
    if status == EXIT_INTERRUPTED:
        _exit_interrupted()
    return status


def _exit_interrupted() -> None:
    """Exit with 130 now, after the exit handlers. CPython 3.11 remembers a Ctrl-C that
    surfaced in code an extension module ran while it was imported (numpy and scipy run
    some) as unhandled even when nrcgen caught it, and at exit kills itself with SIGINT
    instead of returning 130 (9 of 40 interrupted builds here): ``os._exit`` skips that."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError, AttributeError):
            stream.flush()
    with contextlib.suppress(Exception):
        atexit._run_exitfuncs()
    os._exit(EXIT_INTERRUPTED)


if __name__ == "__main__":
    raise SystemExit(entry())
