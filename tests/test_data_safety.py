"""A user's files that look like nrcgen's leftovers survive every command byte for byte.

nrcgen removes or puts back only the temporary directories its journal (OUT/.nrcgen-journal)
proves its own, and replaces only OUT/NAME (a build) or OUT/NAME/report (a report). Here a
user's look-alikes sit beside real builds: copies of a build with its marker under names
like a leftover's, old-style and new-style leftover names with and without a copied
marker, empty ones, symlinks named like leftovers pointing at the user's data, files
named like the journal. Every command (build twice, verify, report, a build after a build
killed with SIGKILL) must leave each of them as it was: same bytes, mode, inode and mtime,
and a directory's entries too, while a really stranded build is still put back.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from nrcgen._outdir import HEADER, JOURNAL
from nrcgen.build import MARKER, build_files
from tests.conftest import ROOT, design_from, example_build, example_dict, require_tool

NAME = "textbook_nrc"
SOURCE = ROOT / "examples" / f"{NAME}.yaml"
NEW = re.compile(rf"\.{NAME}\.nrcgen-new-[0-9a-f]{{16}}")
OLD = re.compile(rf"\.{NAME}\.nrcgen-old-[0-9a-f]{{16}}")

#: ``nrcgen COMMAND SOURCE -o OUT`` in a process that SIGKILLs itself: "writing" as it is
#: about to write the second file of the new tree, "renames" once the present tree is moved
#: aside (the new one is about to be renamed into place).
KILLED = """
import os, signal, sys
from pathlib import Path
from nrcgen import cli
command, when, source, out = sys.argv[1:5]
write_text, replace = Path.write_text, Path.replace
staged = []
def kill_while_writing(self, *args, **kwargs):
    if ".nrcgen-new-" in str(self):
        staged.append(self)
        if len(staged) == 2:
            os.kill(os.getpid(), signal.SIGKILL)
    return write_text(self, *args, **kwargs)
def kill_between_renames(self, target):
    if ".nrcgen-new-" in self.name:
        os.kill(os.getpid(), signal.SIGKILL)
    return replace(self, target)
if when == "writing":
    Path.write_text = kill_while_writing
else:
    Path.replace = kill_between_renames
cli.main([command, source, "-o", out])
"""


def _nrcgen(*args: str | Path) -> subprocess.CompletedProcess[str]:
    """A real ``nrcgen`` command in a process of its own."""
    return subprocess.run(
        [sys.executable, "-m", "nrcgen", *map(str, args)],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        check=False,
    )


def _killed(command: str, when: str, out: Path, source: Path = SOURCE) -> None:
    """``nrcgen COMMAND SOURCE -o OUT`` killed with SIGKILL as KILLED says."""
    done = subprocess.run(
        [sys.executable, "-c", KILLED, command, when, str(source), str(out)],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == -9, done.stderr


def _state(root: Path) -> dict[str, tuple[Any, ...]]:
    """Every path under root, never following a symlink: a file's mode, inode, mtime and
    sha256, a directory's mode, inode and mtime (which any entry added or removed
    changes), a symlink's target."""
    state: dict[str, tuple[Any, ...]] = {}
    for folder, dirs, files in os.walk(root):
        for entry in (*dirs, *files):
            path = Path(folder) / entry
            info = path.lstat()
            key = path.relative_to(root).as_posix()
            if stat.S_ISLNK(info.st_mode):
                state[key] = ("link", str(path.readlink()))
            elif stat.S_ISDIR(info.st_mode):
                state[key] = ("dir", info.st_mode, info.st_ino, info.st_mtime_ns)
            else:
                digest = hashlib.sha256(path.read_bytes()).hexdigest()
                state[key] = ("file", info.st_mode, info.st_ino, info.st_mtime_ns, digest)
    return state


def _user(state: dict[str, tuple[Any, ...]], *ours: str) -> dict[str, tuple[Any, ...]]:
    """The paths of a state that no command may touch: all but ``ours`` (and below)."""
    return {
        path: value
        for path, value in state.items()
        if not any(path == mine or path.startswith(f"{mine}/") for mine in ours)
    }


def _around(root: Path, *ours: str) -> dict[str, tuple[Any, ...]]:
    """The state of root but for OUT itself (its entries change), OUT/NAME and ``ours``."""
    state = _user(_state(root), f"out/{NAME}", *(f"out/{mine}" for mine in ours))
    del state["out"]
    return state


def _names(directory: Path) -> list[str]:
    return sorted(path.name for path in directory.iterdir())


def _files(directory: Path) -> dict[str, str]:
    """The text of every file under directory."""
    return {
        path.relative_to(directory).as_posix(): path.read_text(encoding="utf-8")
        for path in directory.rglob("*")
        if path.is_file()
    }


def _copy(source: Path, destination: Path) -> None:
    shutil.copytree(source, destination, symlinks=True)


def _lookalikes(out: Path, outside: Path) -> None:
    """A user's directories and files in OUT (a build of NAME is there) that look like
    nrcgen's leftovers, and the data outside OUT that some of them link to."""
    build = out / NAME
    backup = out / f".{NAME}.backup01"  # a copy of the build, marker and all, tuned by hand
    _copy(build, backup)
    (backup / "c" / f"{NAME}.c").write_text("/* hand-tuned */\n")
    (backup / "c" / "tuned.c").write_text("int tuned;\n")
    _copy(build, out / ".other_design.v2_final")
    _copy(build, out / f".{NAME}.old.abcdefgh" / NAME)  # the old leftover layout, marked
    (out / f".{NAME}.old.bcdefghi").mkdir()  # and without a marker
    (out / f".{NAME}.old.bcdefghi" / "notes.txt").write_text("mine\n")
    (out / f".{NAME}.12345678").mkdir()  # empty, an old staging name
    (out / f".{NAME}.abcdefgh").mkdir()  # an old staging name holding a copied marker
    shutil.copy2(build / MARKER, out / f".{NAME}.abcdefgh" / MARKER)
    (out / f".{NAME}.nrcgen-new-0123456789abcdef").mkdir()  # today's names, no journal
    _copy(build, out / f".{NAME}.nrcgen-old-fedcba9876543210")
    _copy(build, out / ".other_design.nrcgen-new-bbbbbbbbbbbbbbbb")
    (out / ".nrcgen-journal.bak").write_text("my notes about the journal\n")
    (out / ".nrcgen-journal.0123456789abcdef.tmp").write_text(HEADER + "{}\n")  # our header
    (out / f"{NAME}.nrcgen-journal").write_text("mine\n")
    (out / "nrcgen-journal").mkdir()
    (outside / "data").mkdir(parents=True)
    (outside / "data" / MARKER).write_text((build / MARKER).read_text())
    (outside / "data" / "measurements.csv").write_text("1,2,3\n")
    (outside / "old" / NAME).mkdir(parents=True)
    (outside / "old" / NAME / MARKER).write_text((build / MARKER).read_text())
    (outside / "journal.txt").write_text("mine\n")
    (out / f".{NAME}.zyxwvuts").symlink_to(outside / "data", target_is_directory=True)
    (out / f".{NAME}.old.cdefghij").symlink_to(outside / "old", target_is_directory=True)
    (out / f".{NAME}.nrcgen-old-aaaaaaaaaaaaaaaa").symlink_to(outside / "data")
    (out / f".{NAME}.nrcgen-new-cccccccccccccccc").symlink_to(outside / "data")
    (out / ".nrcgen-journal.lnk").symlink_to(outside / "journal.txt")


def test_lookalikes_survive_every_command(tmp_path: Path) -> None:
    """Build, look-alikes placed, then build twice, verify, report, a build killed while
    writing and one killed between its renames each followed by a command: after every
    step the user's paths are as they were, OUT holds nothing else but OUT/NAME, and no
    note was needed (none of them is journaled). A stranded build is put back byte for
    byte; a user's copy of it, taken while it was stranded, stays."""
    require_tool("cc")
    require_tool("ghdl")
    out, outside = tmp_path / "out", tmp_path / "outside"
    first = _nrcgen("build", SOURCE, "-o", out)
    assert first.returncode == 0, first.stderr
    _lookalikes(out, outside)
    user = _around(tmp_path)
    names = _names(out)

    def unchanged(done: subprocess.CompletedProcess[str], code: int = 0) -> None:
        assert done.returncode == code, done.stdout + done.stderr
        assert "note:" not in done.stderr, done.stderr
        assert _around(tmp_path) == user
        assert _names(out) == names  # no leftover, no journal

    for _ in range(2):
        unchanged(_nrcgen("build", SOURCE, "-o", out))
    assert _files(out / NAME) == example_build(NAME)
    unchanged(_nrcgen("verify", out / NAME))
    unchanged(_nrcgen("report", SOURCE, "-o", out))

    _killed("build", "writing", out)
    assert [p for p in out.iterdir() if NEW.fullmatch(p.name) and p.name not in names]
    unchanged(_nrcgen("build", SOURCE, "-o", out))

    before_kill = _state(out / NAME)
    _killed("build", "renames", out)
    assert not (out / NAME).exists()
    [stranded] = [p for p in out.iterdir() if OLD.fullmatch(p.name) and p.name not in names]
    assert _state(stranded) == before_kill
    rescue = out / f".{NAME}.rescue"  # the user's copy of the stranded build
    _copy(stranded, rescue)
    user |= {f"out/{rescue.name}/{k}": v for k, v in _state(rescue).items()}
    user[f"out/{rescue.name}"] = _state(out)[rescue.name]
    names = sorted([*names, rescue.name])
    design = _nrcgen("report", SOURCE, "-o", out)  # puts it back, then replaces report/
    assert design.returncode == 0, design.stderr
    assert f"nrcgen: note: {out / NAME}: put back" in design.stderr
    after = _state(out / NAME)
    assert _user(after, "report") == _user(before_kill, "report")  # same inodes, bytes
    assert _around(tmp_path) == user
    assert _names(out) == names
    unchanged(_nrcgen("build", SOURCE, "-o", out))


def test_a_journaled_directory_that_is_no_longer_ours_is_left_alone(tmp_path: Path) -> None:
    """After a kill between the renames the user swaps the stranded build for a copy of it
    (another inode) and puts a file into the new tree: the journal names both, but proves
    neither. They are left alone, said on stderr at each build; once moved away the
    journal is gone too."""
    out = tmp_path / "out"
    assert _nrcgen("build", SOURCE, "-o", out).returncode == 0
    _killed("build", "renames", out)
    [new] = [p for p in out.iterdir() if NEW.fullmatch(p.name)]
    [old] = [p for p in out.iterdir() if OLD.fullmatch(p.name)]
    old.rename(tmp_path / "moved")
    _copy(tmp_path / "moved", old)  # marker, bytes, names: all the same but the inode
    (new / "notes.txt").write_text("mine\n")
    user = _around(tmp_path, JOURNAL)
    for _ in range(2):
        done = _nrcgen("build", SOURCE, "-o", out)
        assert done.returncode == 0, done.stderr
        notes = [line for line in done.stderr.splitlines() if "note:" in line]
        assert notes == [
            f"nrcgen: note: {new}: left alone: it holds 'notes.txt', "
            "which nrcgen did not put there",
            f"nrcgen: note: {old}: left alone: it is not the directory nrcgen made there "
            "(another device or inode)",
        ]
        assert _around(tmp_path, JOURNAL) == user
        assert (out / JOURNAL).read_text().startswith(HEADER)
    shutil.rmtree(new)
    shutil.rmtree(old)
    done = _nrcgen("build", SOURCE, "-o", out)
    assert done.returncode == 0 and "note:" not in done.stderr, done.stderr
    assert _names(out) == [NAME]


@pytest.mark.parametrize(
    "kind", ["text", "empty", "symlink", "directory", "nrcgen header, garbage"]
)
def test_a_journal_nrcgen_did_not_write_is_never_touched(tmp_path: Path, kind: str) -> None:
    """OUT/.nrcgen-journal that is not nrcgen's (or not readable as one): every writing
    command refuses in one line, exit 2, and nothing in OUT changes."""
    out = tmp_path / "out"
    assert _nrcgen("build", SOURCE, "-o", out).returncode == 0
    journal = out / JOURNAL
    if kind == "text":
        journal.write_text("my journal\n")
    elif kind == "empty":
        journal.touch()
    elif kind == "symlink":
        (tmp_path / "mine.txt").write_text("mine\n")
        journal.symlink_to(tmp_path / "mine.txt")
    elif kind == "directory":
        journal.mkdir()
        (journal / "entry.txt").write_text("mine\n")
    else:
        journal.write_text(HEADER + "{not json\n")
    before = _state(tmp_path)
    why = "unreadable nrcgen journal" if kind.startswith("nrcgen") else "exists and was not"
    for command in ("build", "report"):
        done = _nrcgen(command, SOURCE, "-o", out)
        assert done.returncode == 2
        assert re.fullmatch(
            rf"nrcgen: error: {re.escape(str(journal))}: {why}[^\n]*refusing to write into "
            rf"{re.escape(str(out))}[^\n]*\n",
            done.stderr,
        ), done.stderr
        assert _state(tmp_path) == before


# --- nrcgen report ---------------------------------------------------------------------


def _changed_design(tmp_path: Path) -> Path:
    """textbook_nrc with another tracking gain: same name, another build."""
    data = example_dict(NAME)
    data["tracking"]["kp"] = data["tracking"]["kp"] * 0.9
    path = tmp_path / "changed.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_report_over_a_build_touches_only_its_report(tmp_path: Path) -> None:
    """All 13 files stay; report/ is the new report. The same build: the verification
    recorded by verify is kept. Another design of that name: the sources stay, the
    verification is dropped (it checked other sources) and stderr says so."""
    require_tool("cc")
    require_tool("ghdl")
    out = tmp_path / "out"
    assert _nrcgen("build", SOURCE, "-o", out).returncode == 0
    assert _nrcgen("verify", out / NAME).returncode == 0
    build = _state(out / NAME)
    recorded = json.loads((out / NAME / "report" / "report.json").read_text())
    done = _nrcgen("report", SOURCE, "-o", out)
    assert done.returncode == 0 and "note:" not in done.stderr, done.stderr
    assert done.stderr.endswith(f"{out / NAME / 'report'}: report.json, report.md, report.html\n")
    assert _user(_state(out / NAME), "report") == _user(build, "report")
    files = example_build(NAME)
    assert json.loads((out / NAME / "report" / "report.json").read_text()) == recorded
    for name in ("report.md", "report.html"):
        assert (out / NAME / "report" / name).read_text() == files[f"report/{name}"]
    assert _names(out / NAME / "report") == ["report.html", "report.json", "report.md"]

    changed = _changed_design(tmp_path)
    done = _nrcgen("report", changed, "-o", out)
    assert done.returncode == 0, done.stderr
    assert f"nrcgen: note: {out / NAME / 'report'}/report.json: the recorded verification " in (
        done.stderr
    )
    assert _user(_state(out / NAME), "report") == _user(build, "report")
    other = build_files(design_from(yaml.safe_load(changed.read_text())))
    for name in ("report.json", "report.md", "report.html"):
        assert (out / NAME / "report" / name).read_text() == other[f"report/{name}"]
    assert _names(out) == [NAME]


def test_report_without_a_build_makes_one_that_a_build_replaces(tmp_path: Path) -> None:
    out = tmp_path / "out"
    done = _nrcgen("report", SOURCE, "-o", out)
    assert done.returncode == 0, done.stderr
    files = example_build(NAME)
    kept = (*(f"report/report.{kind}" for kind in ("json", "md", "html")), "design.yaml", MARKER)
    assert _files(out / NAME) == {path: files[path] for path in kept}
    done = _nrcgen("build", SOURCE, "-o", out)
    assert done.returncode == 0, done.stderr
    assert _files(out / NAME) == files
    assert _names(out) == [NAME]


@pytest.mark.parametrize(
    "case", ["no marker", "a user's file in report", "a folder in report", "report is a link"]
)
def test_report_refuses_what_nrcgen_did_not_make(tmp_path: Path, case: str) -> None:
    out = tmp_path / "out"
    build = out / NAME
    if case == "no marker":
        (build / "report").mkdir(parents=True)
        (build / "notes.txt").write_text("mine\n")
        message = f"{build}: exists and was not made by nrcgen; refusing to write its report"
    else:
        assert _nrcgen("build", SOURCE, "-o", out).returncode == 0
        report = build / "report"
        if case == "a user's file in report":
            (report / "notes.txt").write_text("mine\n")
            message = f"{report}: holds 'notes.txt', which nrcgen did not make"
        elif case == "a folder in report":
            (report / "figures").mkdir()
            message = f"{report}: holds 'figures', which nrcgen did not make"
        else:
            shutil.rmtree(report)
            (tmp_path / "elsewhere").mkdir()
            (tmp_path / "elsewhere" / "report.json").write_text("{}\n")
            report.symlink_to(tmp_path / "elsewhere", target_is_directory=True)
            message = f"{report}: exists and was not made by nrcgen; refusing to replace it"
    before = _state(tmp_path)
    done = _nrcgen("report", SOURCE, "-o", out)
    assert done.returncode == 2
    assert done.stderr.startswith(f"nrcgen: error: {message}") and done.stderr.count("\n") == 1
    assert _state(tmp_path) == before


@pytest.mark.parametrize("when", ["writing", "renames"])
def test_a_killed_report_is_cleaned_up_inside_the_build(tmp_path: Path, when: str) -> None:
    """A report killed while writing report/ or between its renames leaves its directories
    inside OUT/NAME; the next report puts the old report back first (or removes the
    partial one), then replaces it: OUT/NAME ends as a build with nothing else in it."""
    out = tmp_path / "out"
    assert _nrcgen("build", SOURCE, "-o", out).returncode == 0
    build = _state(out / NAME)
    top = sorted(path for path in build if "/" not in path)
    _killed("report", when, out)
    inside = _names(out / NAME)
    assert any(name.startswith(".report.nrcgen-") for name in inside), inside
    assert (out / NAME / "report").exists() == (when == "writing")
    done = _nrcgen("report", SOURCE, "-o", out)
    assert done.returncode == 0, done.stderr
    assert _user(_state(out / NAME), "report") == _user(build, "report")
    assert _names(out) == [NAME]
    assert _names(out / NAME) == top
