"""Single output files (``nrcgen simulate --output``, verify's report.json update): regular
files only, never a device, FIFO, directory or symlink (its target); a new file gets the
user's umask, a replaced one keeps its permission bits; nothing half-written."""

from __future__ import annotations

import contextlib
import io
import os
import socket
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest

from nrcgen import _files as files
from nrcgen import cli
from nrcgen._files import atomic_output, check_output, file_kind, write_atomically
from nrcgen.errors import NrcgenError
from tests.conftest import ROOT

EXAMPLE = str(ROOT / "examples" / "p621_nrc.yaml")


@contextlib.contextmanager
def _umask(mask: int) -> Iterator[None]:
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def _simulate(tmp_path: Path, output: Path, *extra: str) -> tuple[int, str]:
    stimulus = tmp_path / "stim.txt"
    stimulus.write_text("1 2\n3 4\n")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = cli.main(
            ["simulate", EXAMPLE, "--stimulus", str(stimulus), "--output", str(output), *extra]
        )
    return code, err.getvalue()


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".tmp"))


def test_file_kind_names_what_is_not_a_regular_file() -> None:
    """On st_mode values: the real /dev/null's (stat only, nothing opened) and synthetic."""
    assert file_kind(Path("/dev/null").stat().st_mode) == "a character device"
    assert file_kind(stat.S_IFBLK | 0o660) == "a block device"
    assert file_kind(stat.S_IFIFO | 0o644) == "a FIFO"
    assert file_kind(stat.S_IFSOCK | 0o755) == "a socket"
    assert file_kind(stat.S_IFDIR | 0o755) == "a directory"
    assert file_kind(stat.S_IFLNK | 0o777) == "a symbolic link"
    assert file_kind(stat.S_IFREG | 0o600) is None


@pytest.mark.parametrize("kind", ["fifo", "directory", "socket"])
def test_simulate_refuses_an_output_that_is_not_a_regular_file(kind: str, tmp_path: Path) -> None:
    target = tmp_path / "out"
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "directory":
        target.mkdir()
    else:
        server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        server.bind(str(target))
        server.close()
    before = os.lstat(target)
    code, stderr = _simulate(tmp_path, target)
    names = {"fifo": "a FIFO", "directory": "a directory", "socket": "a socket"}
    assert code == 2
    assert stderr == (
        f"nrcgen: error: {target}: cannot write: it is {names[kind]} "
        "(nrcgen writes regular files only)\n"
    )
    after = os.lstat(target)
    assert (after.st_mode, after.st_ino, after.st_mtime_ns) == (
        before.st_mode,
        before.st_ino,
        before.st_mtime_ns,
    )
    assert _leftovers(tmp_path) == []


def test_a_closed_loop_output_that_is_a_fifo_is_refused_before_the_run(tmp_path: Path) -> None:
    fifo = tmp_path / "cl"
    os.mkfifo(fifo)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = cli.main(
            ["simulate", EXAMPLE, "--closed-loop", "--reference", "step:1", "--duration", "0.01"]
            + ["--output", str(fifo)]
        )
    assert code == 2
    assert err.getvalue() == (
        f"nrcgen: error: {fifo}: cannot write: it is a FIFO (nrcgen writes regular files only)\n"
    )
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


@pytest.mark.parametrize("dangling", [False, True])
def test_a_symlink_is_refused_and_its_target_never_written(dangling: bool, tmp_path: Path) -> None:
    target = tmp_path / "target.txt"
    if not dangling:
        target.write_text("the user's file\n")
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    code, stderr = _simulate(tmp_path, link)
    assert code == 2
    assert stderr == (
        f"nrcgen: error: {link}: cannot write: it is a symbolic link "
        "(nrcgen writes regular files only)\n"
    )
    assert link.is_symlink() and link.readlink() == target
    if dangling:
        assert not target.exists()
    else:
        assert target.read_text() == "the user's file\n"
    assert _leftovers(tmp_path) == []


def test_a_character_device_is_refused_before_anything_is_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A path whose lstat says character device (a regular file here, so no device is ever
    at risk): refused, the file and the directory untouched."""
    path = tmp_path / "dev"
    path.write_text("untouched\n")
    real_lstat = os.lstat

    def lstat(target: object, *args: object, **kwargs: object) -> os.stat_result:
        found = real_lstat(target, *args, **kwargs)  # type: ignore[arg-type]
        if Path(str(target)) == path:
            fields = list(found)
            fields[0] = stat.S_IFCHR | 0o666
            return os.stat_result(fields)
        return found

    monkeypatch.setattr(files.os, "lstat", lstat)
    with pytest.raises(NrcgenError, match=r"cannot write: it is a character device"):
        write_atomically(path, "replaced\n")
    with pytest.raises(NrcgenError, match=r"cannot write: it is a character device"):
        check_output(path)
    monkeypatch.undo()
    assert path.read_text() == "untouched\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dev"]


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_a_new_file_gets_the_umask(mask: int, tmp_path: Path) -> None:
    """0666 less the umask (mkstemp would give 0600 whatever the umask)."""
    path = tmp_path / "new.txt"
    with _umask(mask):
        write_atomically(path, "x\n")
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
    out = tmp_path / "u.txt"
    with _umask(mask):
        code, stderr = _simulate(tmp_path, out)
    assert code == 0, stderr
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~mask


@pytest.mark.parametrize("mode", [0o640, 0o600, 0o755, 0o444])
def test_a_replaced_file_keeps_its_permission_bits(mode: int, tmp_path: Path) -> None:
    path = tmp_path / "report.json"
    path.write_text("old\n")
    path.chmod(mode)
    with _umask(0o022):
        write_atomically(path, "new\n")
    assert path.read_text() == "new\n"
    assert stat.S_IMODE(path.stat().st_mode) == mode
    assert _leftovers(tmp_path) == []


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    path = tmp_path / "u.txt"
    path.write_text("old\n")
    with pytest.raises(RuntimeError), atomic_output(path) as stream:
        stream.write(b"half")
        raise RuntimeError("stop")
    assert path.read_text() == "old\n"
    assert _leftovers(tmp_path) == []
    stimulus_error = tmp_path / "bad.txt"
    stimulus_error.write_text("1 2\n3\n")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = cli.main(
            ["simulate", EXAMPLE, "--stimulus", str(stimulus_error), "--output", str(path)]
        )
    assert code == 2 and ": line 2: " in err.getvalue()
    assert path.read_text() == "old\n"
    assert _leftovers(tmp_path) == []
