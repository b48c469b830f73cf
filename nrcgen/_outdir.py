"""Replacing one directory of an output directory so that nothing but what nrcgen made
there is ever removed or replaced (``nrcgen build`` and ``nrcgen report``).

A replacement of ``DIR/[PARENT/]NAME`` (a build: ``DIR/NAME``; a report:
``DIR/NAME/report``) writes the new tree into ``.NAME.nrcgen-new-ID`` beside it, moves the
present one to ``.NAME.nrcgen-old-ID``, moves the new one into place and removes the old
one; ID is 64 random bits, one per replacement. All of it runs under the exclusive lock on
DIR (:func:`nrcgen._files.directory_lock`), and before either directory exists the journal
``DIR/.nrcgen-journal`` (written to a temporary, fsynced, renamed) says what it will be:
its name, the device and inode it got, every path it may hold and its marker file's text.

Names are never the proof (a user's ``.p621_nrc.backup01`` is a name too), nor is a marker
(a copy of a build copies its marker). A directory is nrcgen's to remove or put back only
when the journal names it and either it is empty, or its device and inode are the journaled
ones, it holds journaled paths only (no symlink where a directory was) and its marker is
the journaled text. Anything else is left alone, with one line on stderr.

What a killed build (SIGKILL, no cleanup) leaves, and what the next command taking the lock
on DIR (a build or report of any design) does with it:

- killed while writing: ``.NAME.nrcgen-new-ID`` (partial) and its journal entry: removed;
- killed between the renames: DIR/NAME is missing, the previous build is in
  ``.NAME.nrcgen-old-ID``, the new one complete in ``.NAME.nrcgen-new-ID``: the previous
  build goes back to DIR/NAME (same bytes), the new one is removed;
- killed after the renames or while removing the previous build (the journal marks it
  discarded first): the new build is in place and the rest of the previous one is removed.

The journal is removed when nothing is pending. A file named ``.nrcgen-journal`` that does
not start with nrcgen's header line was not written by nrcgen: it is never touched, and
nrcgen refuses to write into that DIR. A journal write killed midway (between creating its
temporary ``.nrcgen-journal.ID.tmp`` and renaming it) leaves that temporary: no journal
names it, so it is left alone too. Without the lock (Windows, some network file
systems) there is no journal: replacement is still atomic, a killed build's directories
are left alone.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import stat
from collections.abc import Callable, Iterator
from pathlib import Path, PurePosixPath
from typing import Any

from nrcgen._files import directory_lock
from nrcgen.errors import NrcgenError

Say = Callable[[str], None]

MARKER = ".nrcgen-build"
JOURNAL = ".nrcgen-journal"
#: The journal's first line: what makes a file of that name nrcgen's (content, not name).
HEADER = "nrcgen journal 1: unfinished replacements in this directory (see nrcgen's README)\n"
_MAX_JOURNAL = 1 << 20
_ID = re.compile(r"[0-9a-f]{16}")
_SIMPLE = re.compile(r"[^/\x00]+")
_MARKER_TEXT = re.compile(r"nrcgen \S+ build of (?P<name>[a-z_][a-z0-9_]*) \([^()\n]*\)\n")


def marker_names(text: str | None, name: str) -> bool:
    """Whether a marker's text is an nrcgen build marker of the design ``name``."""
    match = _MARKER_TEXT.fullmatch(text or "")
    return match is not None and match["name"] == name


def read_marker(directory: Path) -> str | None:
    """The text of directory's marker (a regular file, not followed through a symlink)."""
    try:
        fd = os.open(directory / MARKER, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        return os.read(fd, 4096).decode("utf-8", "replace")
    finally:
        os.close(fd)


def is_real_dir(path: Path) -> bool:
    """A directory itself, not a symlink to one."""
    try:
        return stat.S_ISDIR(path.lstat().st_mode)
    except OSError:
        return False


def listing(directory: Path) -> tuple[list[str], list[str]]:
    """Every path under directory (relative, '/'): the non-directories and the directories;
    symlinks are listed as non-directories and never followed."""
    files: list[str] = []
    dirs: list[str] = []
    pending = [""]
    while pending:
        relative = pending.pop()
        with os.scandir(directory / relative) as entries:
            for entry in entries:
                path = f"{relative}/{entry.name}" if relative else entry.name
                if entry.is_dir(follow_symlinks=False):
                    dirs.append(path)
                    pending.append(path)
                else:
                    files.append(path)
    return sorted(files), sorted(dirs)


def check_relative(relative: str, out_dir: Path) -> None:
    """A path a replacement may write: relative, normalized, no '..'."""
    path = PurePosixPath(relative)
    if (
        not relative
        or path.is_absolute()
        or str(path) != relative
        or any(part in ("..", ".") for part in path.parts)
    ):
        raise NrcgenError(f"{relative}: refusing to write outside {out_dir}")


def _folders(files: list[str]) -> list[str]:
    return sorted({str(p) for f in files for p in PurePosixPath(f).parents if str(p) != "."})


# --- the journal -----------------------------------------------------------------------


def _valid_record(record: Any, kind: str, entry: dict[str, Any]) -> bool:
    if not isinstance(record, dict) or set(record) != {
        "path", "dev", "ino", "marker", "files", "dirs", "discard",
    }:  # fmt: skip
        return False
    ids = [record["dev"], record["ino"]]
    return (
        record["path"] == f".{entry['name']}.nrcgen-{kind}-{entry['id']}"
        and (ids == [None, None] or all(type(v) is int for v in ids))
        and (record["marker"] is None or isinstance(record["marker"], str))
        and isinstance(record["discard"], bool)
        and all(
            isinstance(items, list) and all(isinstance(item, str) for item in items)
            for items in (record["files"], record["dirs"])
        )
    )


def _valid_entry(entry: Any) -> bool:
    return (
        isinstance(entry, dict)
        and set(entry) == {"id", "parent", "name", "new", "old"}
        and isinstance(entry["id"], str)
        and _ID.fullmatch(entry["id"]) is not None
        and isinstance(entry["parent"], str)
        and (entry["parent"] == "" or _SIMPLE.fullmatch(entry["parent"]) is not None)
        and entry["parent"] not in (".", "..")
        and isinstance(entry["name"], str)
        and _SIMPLE.fullmatch(entry["name"]) is not None
        and entry["name"] not in (".", "..")
        and _valid_record(entry["new"], "new", entry)
        and (entry["old"] is None or _valid_record(entry["old"], "old", entry))
    )


def _read_ours(path: Path) -> str | None:
    """A regular file's text if it starts with nrcgen's journal header, else None (a file
    nrcgen did not write); raises FileNotFoundError when there is none."""
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)  # a symlink: ELOOP, not ours
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        data = os.read(fd, _MAX_JOURNAL + 1)
    finally:
        os.close(fd)
    text = data.decode("utf-8", "replace")
    return text if text.startswith(HEADER) else None


class Journal:
    """``DIR/.nrcgen-journal``: the replacements started in DIR and not finished."""

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = out_dir
        self.path = out_dir / JOURNAL
        self.entries: list[dict[str, Any]] = []
        self._exists = False
        refuse = f"refusing to write into {out_dir} (nrcgen keeps its journal there)"
        try:
            text = _read_ours(self.path)
        except FileNotFoundError:
            text = ""
        except OSError:
            text = None
        if text is None:
            raise NrcgenError(f"{self.path}: exists and was not written by nrcgen; {refuse}")
        if text:
            self._exists = True
            try:
                if len(text) > _MAX_JOURNAL:
                    raise ValueError("too long")
                data = json.loads(text[len(HEADER) :])
                if not isinstance(data, dict) or set(data) != {"pending"}:
                    raise ValueError("not a journal")
                if not isinstance(data["pending"], list):
                    raise ValueError("not a journal")
                if not all(_valid_entry(entry) for entry in data["pending"]):
                    raise ValueError("not a journal")
            except ValueError:
                raise NrcgenError(
                    f"{self.path}: unreadable nrcgen journal; {refuse}: "
                    "remove it if no build is running (a killed build's directories are "
                    "then left as they are)"
                ) from None
            self.entries = data["pending"]

    def save(self) -> None:
        """Write the entries (fsynced) or, with none left, remove the journal."""
        if not self.entries:
            if self._exists:
                self.path.unlink(missing_ok=True)
                self._exists = False
            return
        text = HEADER + json.dumps({"pending": self.entries}, sort_keys=True) + "\n"
        tmp = self.out_dir / f"{JOURNAL}.{secrets.token_hex(8)}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o666)
            try:
                data = text.encode("utf-8")
                while data:
                    data = data[os.write(fd, data) :]
                os.fsync(fd)
            finally:
                os.close(fd)
            tmp.rename(self.path)  # POSIX: replaces the previous journal in one step
            self._exists = True
            directory = os.open(self.out_dir, os.O_RDONLY)
            try:
                os.fsync(directory)
            finally:
                os.close(directory)
        except OSError as exc:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise NrcgenError(f"{self.path}: cannot write: {exc.strerror or exc}") from None

    def drop(self, entry: dict[str, Any]) -> None:
        self.entries = [e for e in self.entries if e["id"] != entry["id"]]
        self.save()


# --- proof and removal -----------------------------------------------------------------


def why_not_ours(path: Path, record: dict[str, Any]) -> str | None:
    """None when path is the directory the journal record describes, else why not."""
    try:
        info = path.lstat()
    except FileNotFoundError:
        return "it is gone"
    if not stat.S_ISDIR(info.st_mode):
        return "it is not a directory"
    files, dirs = listing(path)
    if not files and not dirs:
        return None  # empty: nothing to lose, and the journal names it
    if [info.st_dev, info.st_ino] != [record["dev"], record["ino"]]:
        return "it is not the directory nrcgen made there (another device or inode)"
    known_files, known_dirs = set(record["files"]), set(record["dirs"])
    extra = [p for p in files if p not in known_files] + [d for d in dirs if d not in known_dirs]
    if extra:
        return f"it holds {extra[0]!r}, which nrcgen did not put there"
    if record["marker"] is not None and read_marker(path) != record["marker"]:
        return "its marker is not the one nrcgen wrote"
    return None


def remove_if_ours(path: Path, record: dict[str, Any]) -> str | None:
    """Remove path if it is the recorded directory: its listed entries, deepest first, the
    marker last (interrupted, what is left is still provably nrcgen's). Returns why not."""
    why = why_not_ours(path, record)
    if why is not None:
        return why
    files, dirs = listing(path)
    for relative in files:
        if relative != MARKER:
            (path / relative).unlink()
    for relative in sorted(dirs, key=lambda d: d.count("/"), reverse=True):
        (path / relative).rmdir()  # fails on anything that appeared meanwhile
    (path / MARKER).unlink(missing_ok=True)
    path.rmdir()
    return None


def _record(path: str, files: list[str], dirs: list[str], marker: str | None) -> dict[str, Any]:
    return {
        "path": path,
        "dev": None,
        "ino": None,
        "marker": marker,
        "files": files,
        "dirs": dirs,
        "discard": False,
    }


def _set_inode(record: dict[str, Any], path: Path) -> None:
    info = path.lstat()
    record["dev"], record["ino"] = info.st_dev, info.st_ino


def _base(out_dir: Path, parent: str) -> Path:
    return out_dir / parent if parent else out_dir


def recover(out_dir: Path, journal: Journal, say: Say) -> None:
    """Finish or undo the journaled replacements of killed commands (call under the
    exclusive lock: then none is running). What cannot be proven nrcgen's is left alone
    and said; its entry stays, so it is said again until it is moved away."""
    for entry in list(journal.entries):
        base = _base(out_dir, entry["parent"])
        if not is_real_dir(base):  # moved away (or replaced): nothing of ours there
            journal.drop(entry)
            continue
        target = base / entry["name"]
        new, old = entry["new"], entry["old"]
        pending = False
        try:
            staging = base / new["path"]
            if staging.is_symlink() or staging.exists():
                why = remove_if_ours(staging, new)
                if why is not None:
                    say(f"{staging}: left alone: {why}")
                    pending = True
            previous = base / old["path"] if old else None
            if old and previous and (previous.is_symlink() or previous.exists()):
                why = why_not_ours(previous, old)
                restore = not old["discard"] and not (target.is_symlink() or target.exists())
                replaced = is_real_dir(target) and (
                    old["marker"] is None or marker_names(read_marker(target), entry["name"])
                )
                if why is not None:
                    say(f"{previous}: left alone: {why}")
                    pending = True
                elif listing(previous) == ([], []):
                    previous.rmdir()
                elif restore:
                    previous.rename(target)
                    say(f"{target}: put back (a replacement of it was killed)")
                elif old["discard"] or replaced:
                    old["discard"] = True
                    journal.save()
                    if (why := remove_if_ours(previous, old)) is not None:
                        say(f"{previous}: left alone: {why}")
                        pending = True
                else:
                    say(f"{previous}: left alone: {target} is not nrcgen's, so kept")
                    pending = True
        except OSError as exc:
            say(f"{base}: cleanup after a killed build stopped: {exc.strerror or exc}")
            pending = True
        if not pending:
            journal.drop(entry)


@contextlib.contextmanager
def locked(out_dir: Path, waiting: Say | None, say: Say | None) -> Iterator[Journal | None]:
    """out_dir created and locked, the leftovers of killed commands dealt with; yields the
    journal (None without a lock: then nothing is journaled nor recovered)."""
    if out_dir.exists() and not out_dir.is_dir():
        raise NrcgenError(f"{out_dir}: cannot build there: it is a file, not a directory")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise NrcgenError(f"{out_dir}: cannot write: {exc.strerror or exc}") from None
    with directory_lock(out_dir, waiting) as held:
        journal = Journal(out_dir) if held else None
        if journal is not None:
            recover(out_dir, journal, say or (lambda _message: None))
        yield journal


def replace(
    out_dir: Path,
    journal: Journal | None,
    parent: str,
    name: str,
    files: dict[str, str],
    marker: str | None,
) -> Path:
    """Write ``files`` as out_dir/[parent/]name in one rename (see the module docstring);
    the present directory there, checked by the caller, is removed. ``marker``: the text
    of files[MARKER] for a build, None for a tree without one. An exception undoes it all."""
    for relative in files:
        check_relative(relative, out_dir)
    base = _base(out_dir, parent)
    target = base / name
    ident = secrets.token_hex(8)
    paths = sorted(files)
    entry: dict[str, Any] = {
        "id": ident,
        "parent": parent,
        "name": name,
        "new": _record(f".{name}.nrcgen-new-{ident}", paths, _folders(paths), marker),
        "old": None,
    }
    if target.is_symlink() or target.exists():
        entry["old"] = _record(f".{name}.nrcgen-old-{ident}", *listing(target), read_marker(target))
        _set_inode(entry["old"], target)
    new, old = entry["new"], entry["old"]
    staging = base / new["path"]
    previous = base / old["path"] if old else None

    def save() -> None:
        if journal is not None:
            journal.save()

    if journal is not None:
        journal.entries.append(entry)
    made: list[Path] = []  # what this call created, for _undo
    try:
        save()  # before the directories exist
        staging.mkdir()
        made.append(staging)
        _set_inode(new, staging)
        save()
        # the marker first: a killed build's staging directory is recognisably ours
        for relative in sorted(files, key=lambda relative: relative != MARKER):
            path = staging / relative
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(files[relative], encoding="utf-8")
        if previous is not None:
            previous.mkdir()  # the name is free; the rename below replaces this empty one
            made.append(previous)
            target.replace(previous)
        staging.replace(target)
    except BaseException as exc:
        _undo(journal, entry, target, made)
        if isinstance(exc, OSError):
            raise NrcgenError(f"{target}: cannot write: {exc.strerror or exc}") from None
        raise
    try:
        if previous is not None and old is not None:
            old["discard"] = True
            save()
            if remove_if_ours(previous, old) is not None:
                return target  # not removed: the journal keeps it, the next command says why
        if journal is not None:
            journal.drop(entry)
    except (OSError, NrcgenError):
        pass  # the new tree is in place; the journal keeps the rest for the next command
    return target


def _undo(journal: Journal | None, entry: dict[str, Any], target: Path, made: list[Path]) -> None:
    """Back to how it was before :func:`replace` began (``made``: the staging directory and
    the previous one's, as far as it got), as far as an error allows; what is left stays
    in the journal for the next command."""
    staging = made[0] if made else None
    previous = made[1] if len(made) > 1 else None
    try:
        if staging is not None and (staging.is_symlink() or staging.exists()):
            if remove_if_ours(staging, entry["new"]) is not None:
                return
        if previous is not None and (previous.is_symlink() or previous.exists()):
            if listing(previous) == ([], []):
                previous.rmdir()
            elif not (target.is_symlink() or target.exists()):
                previous.replace(target)
            else:
                return
    except OSError:
        return
    if journal is not None:
        with contextlib.suppress(NrcgenError):
            journal.drop(entry)
