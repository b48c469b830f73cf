"""nrcgen build and the files around it: it replaces only what an earlier build of the same
design made, never writes outside OUT, survives a concurrent build and an interruption.

What must happen to a user's file inside OUT/NAME (a directory an earlier build made):
replacing OUT/NAME wholesale would lose it, so the build refuses, names the file, and
leaves everything as it was. A build's own files are those it writes now and those the
earlier build's report.json lists (a design whose targets changed may drop some).

A build killed outright (SIGKILL: no cleanup runs) leaves the previous build, its own
temporary directories and the journal OUT/.nrcgen-journal that names them; the next build
into OUT, of any design, puts a stranded previous build back and removes the leftovers,
never those of a build still running (builds into one OUT take turns: a flock on OUT) nor
a user's lookalike (tests/test_data_safety.py has many more).

The writer is tested with small synthetic file sets, in child processes where a real
signal or a second process matters; two pairs of real ``nrcgen build`` subprocesses check
concurrent builds (two designs, one design twice) against ``build_files``.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from nrcgen._outdir import JOURNAL
from nrcgen.build import MARKER, build_files, write_build
from nrcgen.errors import NrcgenError
from tests.conftest import ROOT, design_from, example_build, example_dict

NAME = "demo"


def _files(version: str, extra: dict[str, str] | None = None, name: str = NAME) -> dict[str, str]:
    """A small build of ``name``: a marker, a report listing the files, sources."""
    files = {
        "c/demo.c": f"/* {version} */\n",
        "c/demo.h": f"/* {version} header */\n",
        "vhdl/demo.vhd": f"-- {version}\n",
        "design.yaml": f"name: demo  # {version}\n",
        **(extra or {}),
    }
    listed = sorted([*files, "report/report.json"])
    files["report/report.json"] = json.dumps({"build": {"files": listed}}) + "\n"
    files[MARKER] = f"nrcgen test build of {name} ({version})\n"
    return files


def _snapshot(root: Path) -> dict[str, Any]:
    """Every path under root: file bytes and mtimes, directories, symlinks."""
    state: dict[str, Any] = {}
    for path in sorted(root.rglob("*")):
        relative = path.relative_to(root).as_posix()
        if path.is_symlink():
            state[relative] = ("link", str(path.readlink()))
        elif path.is_dir():
            state[relative] = ("dir",)
        else:
            state[relative] = ("file", path.read_bytes(), path.stat().st_mtime_ns)
    return state


def _tree(directory: Path) -> dict[str, str]:
    return {
        p.relative_to(directory).as_posix(): p.read_text(encoding="utf-8")
        for p in directory.rglob("*")
        if p.is_file()
    }


# --- a user's files --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("placed", "named"),
    [
        ("notes.txt", "notes.txt"),
        ("c/my_main.c", "c/my_main.c"),
        ("mine/", "mine"),
        ("c/mine/deep.txt", "c/mine"),
    ],
)
def test_a_users_file_inside_a_build_is_kept_by_refusing(
    tmp_path: Path, placed: str, named: str
) -> None:
    target = write_build(_files("v1"), tmp_path, NAME)
    user = target / placed
    user.parent.mkdir(parents=True, exist_ok=True)
    if placed.endswith("/"):
        user.mkdir()
    else:
        user.write_text("my work\n")
    before = _snapshot(tmp_path)
    with pytest.raises(NrcgenError, match=f"^{target}: holds '{named}'.*did not make"):
        write_build(_files("v2"), tmp_path, NAME)
    assert _snapshot(tmp_path) == before


def test_own_files_are_replaced_even_when_edited_or_dropped(tmp_path: Path) -> None:
    """Files of the earlier build (listed in its report.json) are the build's to replace:
    an edited source is overwritten, a target the design no longer has disappears."""
    old = _files("v1", {"vhdl/tb_demo.vhd": "-- testbench\n"})
    target = write_build(old, tmp_path, NAME)
    (target / "c" / "demo.c").write_text("edited by hand\n")
    new = {k: v for k, v in _files("v2").items() if not k.startswith("vhdl/")}
    write_build(new, tmp_path, NAME)
    assert _tree(target) == new
    assert [p.name for p in tmp_path.iterdir()] == [NAME]


def test_files_next_to_the_build_are_untouched(tmp_path: Path) -> None:
    out = tmp_path / "out"
    write_build(_files("other", name="other_design"), out, "other_design")
    (out / "README.txt").write_text("the user's\n")
    (out / "data").mkdir()
    (out / "data" / "plant.csv").write_text("1,2\n")
    (out / ".demo.keep").write_text("looks like a staging directory, is not\n")
    (tmp_path / "beside_out.txt").write_text("x\n")
    before = _snapshot(tmp_path)
    write_build(_files("v1"), out, NAME)
    write_build(_files("v2"), out, NAME)
    after = _snapshot(tmp_path)
    added = {path for path in after if path not in before}
    assert all(path == f"out/{NAME}" or path.startswith(f"out/{NAME}/") for path in added)
    assert {path: after[path] for path in before} == before
    assert _tree(out / NAME) == _files("v2")


# --- never outside OUT -----------------------------------------------------------------


@pytest.mark.parametrize(
    "relative",
    ["../escape.txt", "c/../../escape.txt", "/tmp/nrcgen_escape.txt", "../demo_x/a.txt"],
)
def test_never_writes_outside_out(tmp_path: Path, relative: str) -> None:
    out = tmp_path / "out"
    write_build(_files("v1"), out, NAME)
    (tmp_path / "sibling").mkdir()
    before = _snapshot(tmp_path)
    escape = Path("/tmp/nrcgen_escape.txt")
    existed = escape.exists()
    bad = {"c/demo.c": "first\n", relative: "outside\n", **_files("v2")}
    with pytest.raises(NrcgenError, match="refusing to write outside"):
        write_build(bad, out, NAME)
    assert _snapshot(tmp_path) == before  # previous build intact, no staging left
    assert escape.exists() == existed


def test_a_build_adds_paths_only_under_out_name(tmp_path: Path) -> None:
    before = _snapshot(tmp_path)
    write_build(_files("v1"), tmp_path / "a" / "out", NAME)
    added = set(_snapshot(tmp_path)) - set(before)
    expected = {"a", "a/out", f"a/out/{NAME}"}
    expected |= {f"a/out/{NAME}/{p}" for p in ("c", "vhdl", "report", *_files("v1"))}
    assert added == expected


# --- interruptions ---------------------------------------------------------------------


def _replace_fails_at(monkeypatch: pytest.MonkeyPatch, call: int, error: BaseException) -> None:
    original = Path.replace
    calls = {"n": 0}

    def replace(self: Path, target: Any) -> Path:
        calls["n"] += 1
        if calls["n"] == call:
            raise error
        return original(self, target)

    monkeypatch.setattr(Path, "replace", replace)


def _write_fails_after(monkeypatch: pytest.MonkeyPatch, count: int, error: BaseException) -> None:
    original = Path.write_text
    calls = {"n": 0}

    def write_text(self: Path, *args: Any, **kwargs: Any) -> int:
        calls["n"] += 1
        if calls["n"] > count:
            raise error
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", write_text)


@pytest.mark.parametrize(
    ("error", "raised"),
    [
        (KeyboardInterrupt(), KeyboardInterrupt),
        (OSError(28, "No space left on device"), NrcgenError),
        (MemoryError(), MemoryError),
    ],
    ids=["interrupt", "disk full", "memory"],
)
@pytest.mark.parametrize("where", ["after 3 files", "between the renames", "first rename"])
def test_a_failed_build_leaves_the_previous_one(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    error: BaseException,
    raised: type[BaseException],
    where: str,
) -> None:
    write_build(_files("v1"), tmp_path, NAME)
    before = _snapshot(tmp_path)
    if where == "after 3 files":
        _write_fails_after(monkeypatch, 3, error)
    else:  # replace #1 moves the old build aside, #2 moves the new one into place
        _replace_fails_at(monkeypatch, 2 if where == "between the renames" else 1, error)
    with pytest.raises(raised):
        write_build(_files("v2"), tmp_path, NAME)
    monkeypatch.undo()
    assert _snapshot(tmp_path) == before  # old build, same bytes, nothing else left


def test_a_failed_first_build_leaves_nothing_inside_out(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _write_fails_after(monkeypatch, 2, KeyboardInterrupt())
    with pytest.raises(KeyboardInterrupt):
        write_build(_files("v1"), tmp_path, NAME)
    assert list(tmp_path.iterdir()) == []


#: Writes a build of 200 files slowly (10 ms each) so that the test can interrupt it.
SLOW_WRITER = """
import sys, time
from pathlib import Path
from nrcgen.build import MARKER, write_build
original = Path.write_text
def slow(self, *args, **kwargs):
    time.sleep(0.01)
    return original(self, *args, **kwargs)
Path.write_text = slow
files = {f"part/{i:03d}.txt": "v2\\n" for i in range(200)}
files[MARKER] = "nrcgen test build of demo (v2)\\n"
print("writing", flush=True)
write_build(files, Path(sys.argv[1]), "demo")
"""


def test_sigint_midway_leaves_the_previous_build(tmp_path: Path) -> None:
    """A real Ctrl-C in a real process, once some of the new files are on disk."""
    out = tmp_path / "out"
    write_build(_files("v1"), out, NAME)
    before = _snapshot(tmp_path)
    process = subprocess.Popen(
        [sys.executable, "-c", SLOW_WRITER, str(out)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    staged: list[Path] = []
    while time.monotonic() < deadline and len(staged) < 20:
        staged = list(out.glob(f".{NAME}.*/part/*.txt"))
        time.sleep(0.01)
    assert len(staged) >= 20, "the slow build did not start"
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode != 0
    assert stderr.rstrip().endswith("KeyboardInterrupt"), stderr
    assert _snapshot(tmp_path) == before


# --- concurrent builds -----------------------------------------------------------------


def _nrcgen_build(source: Path, out: Path) -> subprocess.Popen[str]:
    """A real `nrcgen build SOURCE -o OUT` process."""
    return subprocess.Popen(
        [sys.executable, "-m", "nrcgen", "build", str(source), "-o", str(out)],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_two_designs_built_at_once_into_one_directory(tmp_path: Path) -> None:
    """Two `nrcgen build` processes started together: both complete, each byte for byte
    what ``build_files`` makes of its design, and nothing else appears. The designs are
    textbook_nrc and a twin under another name (p621_nrc would take a minute more)."""
    twin = example_dict("textbook_nrc")
    twin["name"] = "textbook_twin"
    twin_file = tmp_path / "textbook_twin.yaml"
    twin_file.write_text(yaml.safe_dump(twin, sort_keys=False))
    sources = {"textbook_nrc": ROOT / "examples" / "textbook_nrc.yaml", "textbook_twin": twin_file}
    out = tmp_path / "out"
    out.mkdir()
    (out / "user.txt").write_text("keep\n")
    before = _snapshot(tmp_path)
    processes = [_nrcgen_build(source, out) for source in sources.values()]
    expected = {  # meanwhile, in this process
        "textbook_nrc": example_build("textbook_nrc"),
        "textbook_twin": build_files(design_from(twin)),
    }
    for process in processes:
        _, stderr = process.communicate(timeout=300)
        assert process.returncode == 0, stderr
    for name in sources:
        assert _tree(out / name) == expected[name], name
    after = _snapshot(tmp_path)
    assert {path: after[path] for path in before} == before
    added = {path.split("/")[1] for path in set(after) - set(before)}
    assert added == set(sources)  # no staging or old directories left


def test_one_design_built_twice_at_once(tmp_path: Path) -> None:
    """Two `nrcgen build` processes of the same design into one directory: they take
    turns replacing OUT/NAME (the lock on OUT), both succeed, the result is the build."""
    out = tmp_path / "out"
    source = ROOT / "examples" / "textbook_nrc.yaml"
    processes = [_nrcgen_build(source, out) for _ in range(2)]
    expected = example_build("textbook_nrc")
    for process in processes:
        _, stderr = process.communicate(timeout=300)
        assert process.returncode == 0, stderr
    assert _tree(out / "textbook_nrc") == expected
    assert _names(out) == ["textbook_nrc"]


# --- builds killed with SIGKILL (no cleanup runs) and the lock on OUT --------------------

#: write_build of the files in argv[4] (JSON) into argv[2]/argv[3], stopped as argv[1] says:
#: "hang" sleeps a minute and "stall" a second once the marker and two files are staged,
#: "kill-between-renames" SIGKILLs itself once the old build is moved out of the way,
#: "plain" just builds. Prints "ready" before write_build and "done" when it returns.
KILLABLE_WRITER = """
import json, os, signal, sys, time
from pathlib import Path
from nrcgen.build import write_build
mode, out, name = sys.argv[1], Path(sys.argv[2]), sys.argv[3]
files = json.loads(Path(sys.argv[4]).read_text())
write_text, replace = Path.write_text, Path.replace
calls = {"write": 0, "replace": 0}
def slow_write(self, *args, **kwargs):
    calls["write"] += 1
    if calls["write"] == 4:
        time.sleep(60.0 if mode == "hang" else 1.0)
    return write_text(self, *args, **kwargs)
def killing_replace(self, target):
    calls["replace"] += 1  # 1 moves the old build aside, 2 the new one into place
    if calls["replace"] == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    return replace(self, target)
if mode in ("hang", "stall"):
    Path.write_text = slow_write
elif mode == "kill-between-renames":
    Path.replace = killing_replace
print("ready", flush=True)
write_build(files, out, name)
print("done", flush=True)
"""

STAGING = re.compile(rf"\.{NAME}\.nrcgen-new-[0-9a-f]{{16}}")
OLD = re.compile(rf"\.{NAME}\.nrcgen-old-[0-9a-f]{{16}}")


def _writer(mode: str, out: Path, files: dict[str, str], name: str = NAME) -> Any:
    """KILLABLE_WRITER in a process of its own (the file set beside OUT)."""
    spec = out.parent / f"{mode}.json"
    spec.write_text(json.dumps(files))
    return subprocess.Popen(
        [sys.executable, "-c", KILLABLE_WRITER, mode, str(out), name, str(spec)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _names(directory: Path) -> list[str]:
    return sorted(path.name for path in directory.iterdir())


def _matching(out: Path, pattern: re.Pattern[str]) -> list[Path]:
    return [path for path in out.iterdir() if pattern.fullmatch(path.name)]


def _wait_staged(process: Any, out: Path, count: int) -> Path:
    """The writer's staging directory once it holds ``count`` files."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and process.poll() is None:
        for staging in _matching(out, STAGING):
            if sum(path.is_file() for path in staging.rglob("*")) >= count:
                return staging
        time.sleep(0.01)
    process.kill()
    _, stderr = process.communicate(timeout=60)
    raise AssertionError(f"the writer did not stage {count} files: {stderr}")


def test_sigkill_while_writing_then_the_next_build_cleans_up(tmp_path: Path) -> None:
    """SIGKILL midway leaves the previous build as it was and a staging directory (no
    cleanup runs); the next build replaces the previous one and removes the leftover."""
    out = tmp_path / "out"
    write_build(_files("v1"), out, NAME)
    before = _snapshot(out / NAME)
    process = _writer("hang", out, _files("v2"))
    staging = _wait_staged(process, out, 3)
    process.kill()
    process.communicate(timeout=60)
    assert process.returncode == -signal.SIGKILL
    assert _snapshot(out / NAME) == before
    assert (staging / MARKER).is_file()  # the killed build's leftover, marked first
    assert (out / JOURNAL).is_file()
    write_build(_files("v3"), out, NAME)
    assert _tree(out / NAME) == _files("v3")
    assert _names(out) == [NAME]


def _killed_between_the_renames(out: Path) -> tuple[dict[str, Any], Path]:
    """Build v1, then kill a build of v2 right after it moved v1 aside; returns the
    snapshot of v1 and the old directory it is stranded in."""
    write_build(_files("v1"), out, NAME)
    before = _snapshot(out / NAME)
    process = _writer("kill-between-renames", out, _files("v2"))
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == -signal.SIGKILL, stderr
    assert not (out / NAME).exists()
    [old] = _matching(out, OLD)  # the previous build itself, moved aside
    assert _snapshot(old) == before
    assert len(_matching(out, STAGING)) == 1  # the complete new build, never moved in
    assert (out / JOURNAL).is_file()  # what proves both are nrcgen's
    return before, old


def test_sigkill_between_the_renames_then_the_next_build_replaces(tmp_path: Path) -> None:
    out = tmp_path / "out"
    _killed_between_the_renames(out)
    write_build(_files("v3"), out, NAME)
    assert _tree(out / NAME) == _files("v3")
    assert _names(out) == [NAME]


def test_sigkill_between_the_renames_then_another_design_restores(tmp_path: Path) -> None:
    """A build of another design into OUT puts the stranded previous build of demo back
    where it was (same bytes, same mtimes) and removes the rest of the leftovers."""
    out = tmp_path / "out"
    before, _ = _killed_between_the_renames(out)
    other = _files("other", name="other")
    write_build(other, out, "other")
    assert _snapshot(out / NAME) == before
    assert _tree(out / "other") == other
    assert _names(out) == [NAME, "other"]


def test_a_restored_build_gets_the_usual_checks(tmp_path: Path) -> None:
    """A stranded previous build is put back before the checks: a user's file in it makes
    the build refuse, and the file is back where the user left it. (The killed build
    makes a notes.txt of its own, so it took the user's for one of its files and moved
    the build aside; the journal lists it among the previous build's paths.)"""
    out = tmp_path / "out"
    target = write_build(_files("v1"), out, NAME)
    (target / "notes.txt").write_text("my work\n")
    before = _snapshot(target)
    killed = _files("k", {"notes.txt": "theirs\n"})
    process = _writer("kill-between-renames", out, killed)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == -signal.SIGKILL, stderr
    assert not target.exists()
    with pytest.raises(NrcgenError, match=f"^{target}: holds 'notes.txt'.*did not make"):
        write_build(_files("v2"), out, NAME)
    assert _snapshot(target) == before
    assert _names(out) == [NAME]


@pytest.mark.parametrize("name", [NAME, "other"], ids=["same design", "another design"])
def test_a_live_build_is_waited_for_not_cleaned_up(tmp_path: Path, name: str) -> None:
    """A build (in another process) holds the lock while it writes: this build waits for
    it instead of taking its staging directory for a leftover, then replaces it."""
    out = tmp_path / "out"
    write_build(_files("v1"), out, NAME)
    process = _writer("stall", out, _files("theirs"))
    _wait_staged(process, out, 3)  # then it stalls for a second
    ours = _files("ours", name=name)
    write_build(ours, out, name)
    stdout, stderr = process.communicate(timeout=60)
    assert (process.returncode, stdout) == (0, "ready\ndone\n"), stderr
    if name == NAME:  # theirs first, then ours replaced it
        assert _tree(out / NAME) == ours
    else:
        assert _tree(out / NAME) == _files("theirs")
        assert _tree(out / name) == ours
    assert _names(out) == sorted({NAME, name})


def test_the_lock_is_a_flock_on_out_itself(tmp_path: Path) -> None:
    """While another process holds ``flock(OUT)`` a build waits, and writes nothing."""
    fcntl = pytest.importorskip("fcntl")
    out = tmp_path / "out"
    out.mkdir()
    fd = os.open(out, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        process = _writer("plain", out, _files("v1"))
        assert process.stdout is not None
        assert process.stdout.readline() == "ready\n"
        time.sleep(1.0)
        assert process.poll() is None
        assert _names(out) == []
    finally:
        os.close(fd)
    stdout, stderr = process.communicate(timeout=60)
    assert (process.returncode, stdout) == (0, "done\n"), stderr
    assert _tree(out / NAME) == _files("v1")


def test_lookalikes_of_leftovers_are_never_touched(tmp_path: Path) -> None:
    """Directories named as leftovers were named before the journal, holding what a build
    put there or not, are neither removed nor restored: no journal names them (more
    look-alikes, and every command, in tests/test_data_safety.py)."""
    out = tmp_path / "out"
    write_build(_files("v1"), out, NAME)
    staged, previous = tmp_path / "staged", tmp_path / "previous"  # to link to
    (previous / NAME).mkdir(parents=True)
    (previous / NAME / MARKER).write_text("x\n")
    staged.mkdir()
    (staged / MARKER).write_text("x\n")
    lookalikes = {
        f".{NAME}.keep/notes.txt": "user",  # not mkdtemp's 8 letters
        f".{NAME}.old.mine/{NAME}/{MARKER}": "user",
        f".{NAME}.abcdefgh/notes.txt": "user",  # a staging name, but no marker
        f".{NAME}.old.abcdefgh/{NAME}/notes.txt": "user",  # no marker
        f".{NAME}.old.bcdefghi/{NAME}/{MARKER}": "user",  # and a second entry:
        f".{NAME}.old.bcdefghi/notes.txt": "user",
        f".{NAME}.old.cdefghij/other/{MARKER}": "user",  # not the name in its name
        f".{NAME}.old.defghijk/.nrcgen-discarded": "user",  # a file, not a directory
        f".{NAME}.Abcdefgh/{MARKER}": "user",  # mkdtemp uses no capitals
    }
    for relative, text in lookalikes.items():
        (out / relative).parent.mkdir(parents=True, exist_ok=True)
        (out / relative).write_text(text)
    (out / f".{NAME}.zzzzzzzz").write_text("a file\n")
    (out / f".{NAME}.efghijkl").symlink_to(staged, target_is_directory=True)
    (out / f".{NAME}.old.fghijklm").symlink_to(previous, target_is_directory=True)
    before = _snapshot(tmp_path)
    user = {path: state for path, state in before.items() if not path.startswith(f"out/{NAME}")}
    write_build(_files("v2"), out, NAME)
    write_build(_files("x", name="other"), out, "other")
    after = _snapshot(tmp_path)
    assert {path: after.get(path) for path in user} == user
    (out / NAME).rename(tmp_path / "moved")  # OUT/demo missing: still nothing restored
    write_build(_files("x", name="other"), out, "other")
    after = _snapshot(tmp_path)
    assert {path: after.get(path) for path in user} == user
    assert not (out / NAME).exists()


@pytest.mark.parametrize("holder", ["build", "verify"])
def test_a_build_that_waits_for_the_lock_says_so(tmp_path: Path, holder: str) -> None:
    """The wait is not silent: ``waiting`` is told once, then the build finishes when the
    other holder (a build: exclusive; a verify: shared) lets go (flock conflicts between
    two open() of OUT, even in one process)."""
    import threading

    fcntl = pytest.importorskip("fcntl")
    out = tmp_path / "out"
    out.mkdir()
    messages: list[str] = []
    told = threading.Event()

    def waiting(message: str) -> None:
        messages.append(message)
        told.set()

    fd = os.open(out, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX if holder == "build" else fcntl.LOCK_SH)
    results: list[Path] = []
    writer = threading.Thread(
        target=lambda: results.append(write_build(_files("v1"), out, NAME, waiting))
    )
    writer.start()
    try:
        assert told.wait(30), "the waiting build said nothing"
        assert _names(out) == []  # nothing written while it waits
    finally:
        os.close(fd)
    writer.join(60)
    assert results == [out / NAME] and _tree(out / NAME) == _files("v1")
    assert messages == [f"waiting for another nrcgen build or verify in {out}"]
    write_build(_files("v2"), out, NAME, waiting)  # uncontended: nothing said
    assert len(messages) == 1
