"""nrcgen.parallel: a call in a forked child gives what the call gives, or runs here."""

from __future__ import annotations

import os
import time

import pytest

from nrcgen import parallel
from nrcgen.parallel import ForkedCall

needs_fork = pytest.mark.skipif(not parallel.parallel_allowed(), reason="one CPU or no fork")


@needs_fork
def test_the_child_computes_and_the_parent_gets_the_result() -> None:
    parent = os.getpid()
    call = ForkedCall(lambda: {"pid": os.getpid(), "data": bytes(range(256)) * 4000})
    assert call._pid is not None  # a child was started
    result = call.result()
    assert result["pid"] != parent  # computed in the child
    assert result["data"] == bytes(range(256)) * 4000  # ~1 MB through the pipe intact


@needs_fork
def test_a_failing_child_falls_back_to_the_call_here() -> None:
    """The child's exception is not lost or replaced: the parent runs the call itself and
    raises exactly what an ordinary call raises."""
    parent = os.getpid()

    def fails_in_child() -> int:
        if os.getpid() != parent:
            raise RuntimeError("child only")
        return 7

    assert ForkedCall(fails_in_child).result() == 7

    def always_fails() -> int:
        raise ValueError("bad input")

    with pytest.raises(ValueError, match="bad input"):
        ForkedCall(always_fails).result()


def test_nrcgen_jobs_1_runs_in_process(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NRCGEN_JOBS", "1")
    assert not parallel.parallel_allowed()
    call = ForkedCall(os.getpid)
    assert call._pid is None
    assert call.result() == os.getpid()


@needs_fork
def test_cancel_stops_and_reaps_the_child() -> None:
    call = ForkedCall(lambda: time.sleep(60))
    pid = call._pid
    assert pid is not None
    started = time.monotonic()
    call.cancel()
    assert time.monotonic() - started < 10
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # already reaped
