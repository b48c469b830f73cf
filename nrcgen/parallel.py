"""One function call in a forked child process, overlapped with the parent's own work.

``nrcgen build`` renders half of its report plots in a child while the parent runs the
closed-loop simulations and the other half (a build has two independent halves). The child
inherits the parent's memory (no pickling of the inputs), sends the pickled result through
a pipe and exits. Where fork is missing (Windows), only one CPU is usable, or
``NRCGEN_JOBS=1`` is set, the call simply runs in the parent when its result is asked for;
if the child fails for any reason, the parent runs the call itself, so the result and any
error are exactly those of an ordinary call.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


def parallel_allowed() -> bool:
    """Fork exists, more than one CPU is ours, and ``NRCGEN_JOBS`` is not 1."""
    if os.environ.get("NRCGEN_JOBS", "").strip() == "1" or not hasattr(os, "fork"):
        return False
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    return cpus > 1


class ForkedCall(Generic[T]):
    """``fn()`` started now in a forked child; :meth:`result` waits for it."""

    def __init__(self, fn: Callable[[], T]) -> None:
        self._fn = fn
        self._pid: int | None = None
        self._read: int | None = None
        if not parallel_allowed():
            return
        read, write = os.pipe()
        try:
            pid = os.fork()
        except OSError:
            os.close(read)
            os.close(write)
            return
        if pid == 0:  # the child: never returns into the caller's code
            status = 1
            try:
                os.close(read)
                signal.signal(signal.SIGINT, signal.SIG_DFL)
                payload = pickle.dumps(fn(), protocol=pickle.HIGHEST_PROTOCOL)
                with os.fdopen(write, "wb") as pipe:
                    pipe.write(payload)
                status = 0
            finally:
                os._exit(status)
        os.close(write)
        self._pid, self._read = pid, read

    def result(self) -> T:
        """The child's result; the call run here if there is no child or it failed."""
        if self._pid is None or self._read is None:
            return self._fn()
        with os.fdopen(self._read, "rb") as pipe:
            self._read = None
            payload = pipe.read()
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        if os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0 and payload:
            try:
                return pickle.loads(payload)  # noqa: S301 - our own child's output
            except Exception:  # noqa: BLE001 - a damaged payload: compute it here
                pass
        return self._fn()

    def cancel(self) -> None:
        """Stop the child (if still running) and reap it."""
        if self._read is not None:
            os.close(self._read)
            self._read = None
        if self._pid is not None:
            with contextlib.suppress(OSError):
                os.kill(self._pid, signal.SIGKILL)
            with contextlib.suppress(OSError):
                os.waitpid(self._pid, 0)
            self._pid = None
