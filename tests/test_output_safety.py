"""nrcgen build and the files around it: it replaces only what an earlier build of the same
design made, never writes outside OUT, survives a concurrent build and an interruption.

What must happen to a user's file inside OUT/NAME (a directory an earlier build made):
replacing OUT/NAME wholesale would lose it, so the build refuses, names the file, and
leaves everything as it was. A build's own files are those it writes now and those the
earlier build's report.json lists (a design whose targets changed may drop some).

The writer is tested with small synthetic file sets; one pair of real ``nrcgen build``
subprocesses checks concurrent builds against ``build_files`` of the same designs.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from nrcgen.build import MARKER, build_files, write_build
from nrcgen.errors import NrcgenError
from tests.conftest import ROOT, design_from, example_build, example_dict

NAME = "demo"


def _files(version: str, extra: dict[str, str] | None = None) -> dict[str, str]:
    """A small build: a marker, a report listing the files, sources in subfolders."""
    files = {
        "c/demo.c": f"/* {version} */\n",
        "c/demo.h": f"/* {version} header */\n",
        "vhdl/demo.vhd": f"-- {version}\n",
        "design.yaml": f"name: demo  # {version}\n",
        **(extra or {}),
    }
    listed = sorted([*files, "report/report.json"])
    files["report/report.json"] = json.dumps({"build": {"files": listed}}) + "\n"
    files[MARKER] = f"nrcgen test build of demo ({version})\n"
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
    write_build(_files("other"), out, "other_design")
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
files[MARKER] = "v2\\n"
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
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    processes = [
        subprocess.Popen(
            [sys.executable, "-m", "nrcgen", "build", str(source), "-o", str(out)],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for source in sources.values()
    ]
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
