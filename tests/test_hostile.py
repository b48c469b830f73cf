"""Hostile input: every design or environment a hostile or careless user can give is built
or refused in one line, in bounded time and memory (issue 13, items 3 and 4).

Each case is ``python -m nrcgen ...`` as a user types it, in a process of its own, with
its address space limited to 1 GiB and its time to 20 s (the harness of
tests/test_bad_designs.py, two at a time). A refusal: exit code 2, stdout empty, exactly
one line on stderr, ``nrcgen: error: <file>: <field>: ...`` matched in full by an anchored
regular expression, no traceback, nothing in its output directory. Around all of them the
user's files (the designs, a cache path that is a file, a previous build) are hashed
before and after: nothing is changed or deleted. The environment cases: a cache directory
that cannot be used (the build falls back and succeeds), a full or closed stdout, Ctrl-C
during analyze, build and verify (exit 130, ``nrcgen: interrupted``, no half-written
build or report). :func:`test_worst_case` records the slowest and largest case.
"""

from __future__ import annotations

import copy
import hashlib
import os
import re
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.conftest import ROOT, example_dict, require_tool
from tests.test_bad_designs import GIB, Job, Run, _check_one_line, _run_all

#: Per case: a refusal must come well within this (the slowest takes about 3 s).
TIME_LIMIT_S = 20.0
CLI = ("-m", "nrcgen")

Mutation = Callable[[dict[str, Any]], None]


def _set(path: str, value: Any) -> Mutation:
    def mutate(data: dict[str, Any]) -> None:
        node: Any = data
        keys = path.split(".")
        for key in keys[:-1]:
            node = node[int(key)] if key.isdigit() else node.setdefault(key, {})
        node[int(keys[-1]) if keys[-1].isdigit() else keys[-1]] = value

    return mutate


def _all(*mutations: Mutation) -> Mutation:
    def mutate(data: dict[str, Any]) -> None:
        for mutation in mutations:
            mutation(data)

    return mutate


class _NoAliases(yaml.SafeDumper):
    def ignore_aliases(self, data: Any) -> bool:
        return True


@dataclass(frozen=True)
class Case:
    """A design that ``nrcgen analyze`` (and with ``build`` also ``nrcgen build``) refuses
    with ``nrcgen: error: FILE: MESSAGE``, MESSAGE matching ``expected`` in full."""

    name: str
    expected: str
    mutation: Mutation | None = None
    text: Callable[[str], str] | None = None  # or the example's text, edited
    example: str = "p621_nrc"
    build: bool = False
    analyze: bool = True  # False: analyze accepts it, only a build refuses it

    def design_text(self) -> str:
        if self.text is not None:
            return self.text((ROOT / "examples" / f"{self.example}.yaml").read_text())
        data = copy.deepcopy(example_dict(self.example))
        assert self.mutation is not None
        self.mutation(data)
        return yaml.dump(data, Dumper=_NoAliases, sort_keys=False)


_NYQ = r"\(0\.0166667 Hz for sample_time_s 3e-05\)"
_MODE = {"freq_hz": 800.0, "zeta": 0.01, "weight": 0.01}
_NOTCH = {"freq_hz": 1000.0, "q_num": 1.1, "q_den": 1.0}


def _word(value: str) -> Callable[[str], str]:
    """The p621 example with the command word written as ``value``."""
    return lambda text: text.replace(
        "command:   {signed: true, word: 16,", f"command:   {{signed: true, word: {value},"
    )


CASES: list[Case] = [
    # --- the values of the issue that ran into tracebacks or unbounded work
    Case(
        "delay of a second",
        r"plant\.delay_s: must be at most 0\.00759 s \(253 samples of sample_time_s 3e-05: "
        r"the sampled plant has a state per sample, at most 256 states\), not 1 s "
        r"\(3\.333e\+04 samples\)",
        _set("plant.delay_s", 1.0),
        example="textbook_nrc",
        build=True,
    ),
    Case(
        "sample time 1e-8",
        r"sample_time_s: must be in \[1e-06, 1\], not 1e-08",
        _set("sample_time_s", 1e-8),
        example="textbook_nrc",
    ),
    Case(
        "sample time subnormal",
        r"sample_time_s: must be in \[1e-06, 1\], not 5e-324",
        _set("sample_time_s", 5e-324),
        example="textbook_nrc",
    ),
    Case(
        "mode frequency 1e-300",
        rf"plant\.modes\[0\]\.freq_hz: must be at least 1e-06 x Nyquist {_NYQ}, not 1e-300 Hz",
        _set("plant.modes.0.freq_hz", 1e-300),
        example="textbook_nrc",
    ),
    Case(
        "k 1e-300",
        r"damping\.k: gamma = k\*\|G\(0\)\| must be at least 1e-06 \(below, the NRC does not "
        r"damp\), not 5\.236e-301",
        _set("damping.k", 1e-300),
    ),
    Case(
        "n 1e-300",
        r"damping\.n: must be in \[0\.001, 1000\], not 1e-300",
        _set("damping.n", 1e-300),
        example="textbook_nrc",
    ),
    Case(
        "kp 1e300",
        r"tracking\.kp: must be in \[1e-06, 1e\+06\], not 1e\+300",
        _set("tracking.kp", 1e300),
        example="textbook_nrc",
    ),
    Case(
        "notch q_num 1e-9",
        r"tracking\.notches\[0\]\.q_num: must be in \[0\.001, 1000\], not 1e-09",
        _set("tracking.notches.0.q_num", 1e-9),
    ),
    Case(
        "600 notches",
        r"tracking\.notches: must have at most 16 notches, not 600",
        _set("tracking.notches", [_NOTCH] * 600),
    ),
    Case(
        "300 modes",
        r"plant\.modes: must have at most 32 modes, not 300",
        _set("plant.modes", [_MODE] * 300),
    ),
    Case(
        "17 load cases",
        r"analysis\.load_eta: must have at most 16 values, not 17",
        _set("analysis", {"load_eta": [0.5] * 17}),
    ),
    Case(
        "21 discretization sections",
        r"discretization\.sections: must have at most 20 sections, not 21",
        _set("discretization.sections", {f"s{i}": {"method": "zoh"} for i in range(21)}),
    ),
    # --- more values that overflowed or divided 0 by 0
    Case(
        "NRC corner far below Nyquist",
        r"damping\.n: puts the NRC corner at 0\.739 Hz, which must be at least 0\.001 x "
        r"Nyquist \(16\.6667 Hz for sample_time_s 3e-05\), not 0\.739 Hz",
        _set("damping.n", 1e-3),
    ),
    Case(
        "gain 1e300",
        r"plant\.gain: must be in \[1e-06, 1e\+06\], not 1e\+300",
        _set("plant.gain", 1e300),
    ),
    Case(
        "gamma 1e300 accepted unstable",
        r"damping\.gamma: gamma = k\*\|G\(0\)\| must be at most 10 \(even with "
        r"accept\.unstable_inner_loop\), not 1e\+300",
        _all(_set("damping.gamma", 1e300), _set("accept", {"unstable_inner_loop": True})),
        example="textbook_nrc",
    ),
    Case(
        "integrator corner 1e-300",
        rf"tracking\.wi_hz: must be at least 1e-06 x Nyquist {_NYQ}, not 1e-300 Hz",
        _set("tracking.wi_hz", 1e-300),
    ),
    Case(
        "clock 1e-300",
        r"vhdl\.clock_hz: must be in \[1000, 1e\+10\], not 1e-300",
        _set("vhdl.clock_hz", 1e-300),
    ),
    Case(
        "input bound 1e-300",
        r"fixed_point\.input_bounds\.measured: must be at least one LSB of the measured "
        r"format \(1\.52588e-05\), not 1e-300",
        _set("fixed_point.input_bounds", {"measured": 1e-300}),
        build=True,
    ),
    # --- refused by the build only: vectors and closed-loop runs that would not end
    Case(
        "integrator that takes 88 million samples clamp to clamp",
        r"tracking\.integrator_limit: the PI integrator must go from clamp to clamp within "
        r"65536 samples of full-scale error \(the test vectors drive it there\), not "
        r"88244597: a lower limit, a higher tracking\.wi_hz or wider fixed_point\.input_bounds "
        r"shorten it",
        _set("fixed_point.input_bounds", {"reference": 2.0**-16, "measured": 2.0**-16}),
        build=True,
        analyze=False,
    ),
    Case(
        "dual loop that settles in 2 million samples",
        r"tracking: the sampled dual loop must settle within 1048576 samples \(the build "
        r"measures its steady state\), not 19543\d\d \(slowest pole at \|z\| = 0\.99999\d+\): a "
        r"faster tracker \(tracking\.kp, tracking\.wi_hz\) settles sooner",
        _set("tracking", {"kp": 0.7, "wi_hz": 0.05, "integrator_limit": 0.01}),
        example="textbook_nrc",
        build=True,
        analyze=False,
    ),
    # --- unsigned formats
    *(
        Case(
            f"unsigned {key}",
            rf"fixed_point\.{key}\.signed: must be true \(the generated ports and arithmetic "
            r"are two's complement; for an offset-binary ADC or DAC, convert outside the "
            r"controller core by inverting the MSB\), not False",
            _set(f"fixed_point.{key}", {"signed": False, "word": 16, "integer": 4}),
            build=key == "command",
        )
        for key in ("reference", "measured", "command")
    ),
    # --- YAML 1.1 scalars
    Case(
        "octal 020",
        r"fixed_point\.command\.word: '020' is not a YAML 1\.2 number \(YAML 1\.1 reads it as "
        r"16\): write 20 without the leading zero \(or 16 if octal was meant\), or quote it "
        r"for text",
        text=_word("020"),
    ),
    Case(
        "hex 0x10",
        r"fixed_point\.command\.word: '0x10' is not a YAML 1\.2 number \(YAML 1\.1 reads it "
        r"as 16\): write 16 in decimal, or quote it for text",
        text=_word("0x10"),
    ),
    Case(
        "digit separator 1_6",
        r"fixed_point\.command\.word: '1_6' is not a YAML 1\.2 number \(YAML 1\.1 reads it as "
        r"16\): write 16 \(no '_' between digits\), or quote it for text",
        text=_word("1_6"),
    ),
    Case(
        "base 60 1:20",
        r"tracking\.wi_hz: '1:20' is not a YAML 1\.2 number \(YAML 1\.1 reads it as 80\): "
        r"write 80 in decimal, or quote it for text",
        text=lambda text: text.replace("wi_hz: 28.0", "wi_hz: 1:20"),
    ),
    Case(
        "boolean yes",
        r"accept\.latency_overrun: 'yes' is not a YAML 1\.2 boolean \(YAML 1\.1 reads it as "
        r"true\): write true, or quote it for text",
        text=lambda text: text + "accept: {latency_overrun: yes}\n",
    ),
    Case(
        "boolean off",
        r"accept\.unstable_inner_loop: 'off' is not a YAML 1\.2 boolean \(YAML 1\.1 reads it "
        r"as false\): write false, or quote it for text",
        text=lambda text: text + "accept: {unstable_inner_loop: off}\n",
    ),
    # --- files too large for a design
    Case(
        "20000 values",
        r"line \d+: more than 10000 YAML values \(refused: not a design\)",
        text=lambda text: text + "x: [" + ", ".join(["0"] * 20_000) + "]\n",
    ),
]

#: Design paths the fixture makes in place of a file (a FIFO, a 70 MiB file), and devices.
SPECIAL = {
    "fifo": r"cannot read: must be a regular file, not a FIFO",
    "/dev/zero": r"cannot read: must be a regular file, not a character device",
    "/dev/null": r"cannot read: must be a regular file, not a character device",
    "huge": r"the file must be at most 1048576 bytes \(a design is a few kilobytes\), not "
    r"73400320 bytes",
}


#: The special files also given to ``nrcgen build`` (its output directory must not appear).
SPECIAL_BUILD = ("fifo", "/dev/zero")


@dataclass(frozen=True)
class Hostile:
    root: Path
    user: Path
    runs: dict[str, Run]
    before: dict[str, str]
    after: dict[str, str]

    def design(self, name: str) -> Path:
        return Path(name) if name.startswith("/dev/") else self.user / _file(name)

    def out(self, key: str) -> Path:
        return self.root / "out" / re.sub(r"\W", "_", key)


def _file(name: str) -> str:
    return re.sub(r"\W", "_", name) + ".yaml"


def _tree_hashes(top: Path) -> dict[str, str]:
    """sha256 of every file under top (FIFOs and other special files by their kind)."""
    out = {}
    for path in sorted(top.rglob("*")):
        relative = str(path.relative_to(top))
        if path.is_symlink():
            out[relative] = f"link {path.readlink()}"
        elif path.is_fifo():
            out[relative] = "fifo"
        elif path.is_file():
            out[relative] = hashlib.sha256(path.read_bytes()).hexdigest()
        elif path.is_dir():
            out[relative] = "dir"
    return out


def _jobs(root: Path, user: Path) -> list[Job]:
    """Every case as its command lines; the slow ones (builds, verify) first."""
    out = root / "out"
    textbook = user / "textbook.yaml"
    cache_file = user / "cache_is_a_file"
    jobs = [
        Job(
            "build, XDG_CACHE_HOME a file",
            (*CLI, "build", str(textbook), "-o", str(out / "xdg_file")),
            env=(("XDG_CACHE_HOME", str(cache_file)), ("TMPDIR", str(root / "tmp_xdg_file"))),
        ),
        Job(
            "build, XDG_CACHE_HOME not writable",
            (*CLI, "build", str(textbook), "-o", str(out / "xdg_proc")),
            env=(("XDG_CACHE_HOME", "/proc/nrcgen-cache"), ("TMPDIR", str(root / "tmp_xdg_proc"))),
        ),
    ]
    cache, tmp = root / "cache_ctrl_c", root / "tmp_ctrl_c"
    p621 = str(user / "p621.yaml")
    jobs += [
        Job(  # while the build computes: its cache directory appears at the first render
            "build, Ctrl-C while it computes",
            (*CLI, "build", p621, "-o", str(out / "ctrl_c_computing")),
            env=(("XDG_CACHE_HOME", str(cache)),),
            interrupt_when=str(cache / "nrcgen-fast"),
        ),
        Job(  # while Python loads numpy and scipy
            "build, Ctrl-C while it loads",
            (*CLI, "build", p621, "-o", str(out / "ctrl_c_loading")),
            interrupt_after=0.2,
        ),
        Job("analyze, Ctrl-C while it loads", (*CLI, "analyze", p621), interrupt_after=0.2),
    ]
    if shutil.which("cc") and shutil.which("ghdl"):
        jobs.append(  # while gcc or GHDL runs: their temporary directory exists
            Job(
                "verify, Ctrl-C",
                (*CLI, "verify", str(root / "verify" / "p621_nrc")),
                env=(("TMPDIR", str(tmp)),),
                interrupt_when=str(tmp / "nrcgen-*"),
            )
        )
    for case in CASES:
        design = str(user / _file(case.name))
        if case.build:
            key = f"build {case.name}"
            jobs.append(Job(key, (*CLI, "build", design, "-o", str(out / re.sub(r"\W", "_", key)))))
        if case.analyze:
            jobs.append(Job(f"analyze {case.name}", (*CLI, "analyze", design)))
    for name in SPECIAL:
        design = name if name.startswith("/dev/") else str(user / _file(name))
        jobs.append(Job(f"analyze {name}", (*CLI, "analyze", design)))
        if name in SPECIAL_BUILD:
            key = f"build {name}"
            jobs.append(Job(key, (*CLI, "build", design, "-o", str(out / re.sub(r"\W", "_", key)))))
    jobs += [
        Job("analyze > /dev/full", (*CLI, "analyze", str(textbook)), stdout="/dev/full"),
        Job(
            "analyze --json > /dev/full",
            (*CLI, "analyze", "--json", str(textbook)),
            stdout="/dev/full",
        ),
        Job("analyze, stdout closed", (*CLI, "analyze", str(textbook)), stdout=""),
        Job("--help > /dev/full", (*CLI, "--help"), stdout="/dev/full"),
        Job("--version > /dev/full", (*CLI, "--version"), stdout="/dev/full"),
    ]
    return jobs


@pytest.fixture(scope="module")
def hostile(tmp_path_factory: pytest.TempPathFactory) -> Hostile:
    root = tmp_path_factory.mktemp("hostile")
    user, logs = root / "user", root / "logs"
    for folder in (user, logs, root / "out", root / "cwd"):
        folder.mkdir()
    for case in CASES:
        (user / _file(case.name)).write_text(case.design_text(), encoding="utf-8")
    os.mkfifo(user / _file("fifo"))  # nobody writes to it: reading would block forever
    with (user / _file("huge")).open("wb") as stream:
        stream.truncate(70 << 20)  # sparse: 70 MiB
    shutil.copy(ROOT / "examples" / "textbook_nrc.yaml", user / "textbook.yaml")
    shutil.copy(ROOT / "examples" / "p621_nrc.yaml", user / "p621.yaml")
    (user / "cache_is_a_file").write_text("a user's file, not a directory\n")
    # a previous build that Ctrl-C during a new one must leave whole
    for which in ("computing", "loading"):
        shutil.copytree(
            ROOT / "generated" / "p621_nrc", root / "out" / f"ctrl_c_{which}" / "p621_nrc"
        )
    for tmp in ("tmp_ctrl_c", "tmp_xdg_file", "tmp_xdg_proc"):
        (root / tmp).mkdir()
    shutil.copytree(ROOT / "generated" / "p621_nrc", root / "verify" / "p621_nrc")
    before = _tree_hashes(user)
    runs = _run_all(_jobs(root, user), root / "cwd", logs, timeout=TIME_LIMIT_S + 10.0)
    return Hostile(root, user, runs, before, _tree_hashes(user))


def _refused(hostile: Hostile, key: str, path: Path, expected: str) -> None:
    run = hostile.runs[key]
    assert run.seconds < TIME_LIMIT_S, f"{key}: {run.seconds:.1f} s"
    message = _check_one_line(run, str(path))
    assert re.fullmatch(expected, message), message


@pytest.mark.parametrize(
    "case", [c for c in CASES if c.analyze], ids=[c.name for c in CASES if c.analyze]
)
def test_analyze_refuses(hostile: Hostile, case: Case) -> None:
    _refused(hostile, f"analyze {case.name}", hostile.design(case.name), case.expected)


@pytest.mark.parametrize(
    "case", [c for c in CASES if c.build], ids=[c.name for c in CASES if c.build]
)
def test_build_refuses_and_writes_nothing(hostile: Hostile, case: Case) -> None:
    key = f"build {case.name}"
    _refused(hostile, key, hostile.design(case.name), case.expected)
    assert not hostile.out(key).exists()


@pytest.mark.parametrize("name", list(SPECIAL))
def test_special_files_are_refused_without_reading(hostile: Hostile, name: str) -> None:
    """A FIFO no one writes to, /dev/zero, /dev/null, a 70 MiB file: refused at once."""
    for command in ("analyze", "build") if name in SPECIAL_BUILD else ("analyze",):
        key = f"{command} {name}"
        _refused(hostile, key, hostile.design(name), SPECIAL[name])
        assert hostile.runs[key].seconds < 10.0
    assert not hostile.out(f"build {name}").exists()


def test_nothing_of_the_user_changes(hostile: Hostile) -> None:
    """The designs, the FIFO, the file named as a cache directory: the same bytes after
    every case; the commands' working directory stays empty."""
    assert hostile.after == hostile.before
    assert list((hostile.root / "cwd").iterdir()) == []


@pytest.mark.parametrize("which", ["xdg_file", "xdg_proc"])
def test_an_unusable_cache_directory_is_passed_over(hostile: Hostile, which: str) -> None:
    """XDG_CACHE_HOME naming a file, or a directory no one can create: the build uses a
    private temporary cache (in TMPDIR, removed at exit) and succeeds, the file stays as
    it was."""
    key = {
        "xdg_file": "build, XDG_CACHE_HOME a file",
        "xdg_proc": "build, XDG_CACHE_HOME not writable",
    }[which]
    run = hostile.runs[key]
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stderr
    build = hostile.root / "out" / which / "textbook_nrc"
    committed = ROOT / "generated" / "textbook_nrc"
    count = sum(1 for path in committed.rglob("*") if path.is_file())
    assert run.stderr == f"{build}: {count} files\n"
    expected = (ROOT / "generated" / "textbook_nrc" / "c" / "textbook_nrc.c").read_text()
    assert (build / "c" / "textbook_nrc.c").read_text() == expected
    assert list((hostile.root / f"tmp_{which}").iterdir()) == []


@pytest.mark.parametrize(
    ("key", "reason"),
    [
        ("analyze > /dev/full", "No space left on device"),
        ("analyze --json > /dev/full", "No space left on device"),
        ("analyze, stdout closed", "it is closed"),
        ("--help > /dev/full", "No space left on device"),
        ("--version > /dev/full", "No space left on device"),
    ],
)
def test_stdout_that_cannot_be_written(hostile: Hostile, key: str, reason: str) -> None:
    run = hostile.runs[key]
    assert "Traceback" not in run.stderr, run.stderr
    assert run.returncode == 2
    assert run.stderr == f"nrcgen: error: stdout: cannot write: {reason}\n"


@pytest.mark.parametrize("which", ["computing", "loading"])
def test_ctrl_c_during_a_build_leaves_the_previous_build_whole(
    hostile: Hostile, which: str
) -> None:
    """SIGINT while the build computes (its cache appears) or while Python loads: exit
    130, one line, no traceback; the output directory holds the previous build, whole,
    and nothing else (no staging directory)."""
    run = hostile.runs[f"build, Ctrl-C while it {'computes' if which == 'computing' else 'loads'}"]
    assert (run.returncode, run.stderr, run.stdout) == (130, "nrcgen: interrupted\n", "")
    out = hostile.root / "out" / f"ctrl_c_{which}"
    assert [p.name for p in out.iterdir()] == ["p621_nrc"]
    assert _tree_hashes(out / "p621_nrc") == _tree_hashes(ROOT / "generated" / "p621_nrc")


def test_ctrl_c_during_analyze(hostile: Hostile) -> None:
    run = hostile.runs["analyze, Ctrl-C while it loads"]
    assert (run.returncode, run.stderr, run.stdout) == (130, "nrcgen: interrupted\n", "")


def test_ctrl_c_during_verify_leaves_the_report(hostile: Hostile) -> None:
    require_tool("cc")
    require_tool("ghdl")
    run = hostile.runs["verify, Ctrl-C"]
    assert (run.returncode, run.stderr, run.stdout) == (130, "nrcgen: interrupted\n", "")
    build = hostile.root / "verify" / "p621_nrc"
    assert _tree_hashes(build) == _tree_hashes(ROOT / "generated" / "p621_nrc")


def test_worst_case(hostile: Hostile) -> None:
    """Every command, refused or not, within the time limit and well under the memory
    limit; prints the slowest and the largest (pytest -s)."""
    slowest = max(hostile.runs.items(), key=lambda item: item[1].seconds)
    largest = max(hostile.runs.items(), key=lambda item: item[1].peak_kib)
    refusals = {k: r for k, r in hostile.runs.items() if r.returncode == 2}
    worst = max(refusals.items(), key=lambda item: item[1].seconds)
    print(
        f"\n{len(hostile.runs)} runs; slowest: {slowest[0]!r} {slowest[1].seconds:.1f} s; "
        f"largest: {largest[0]!r} {largest[1].peak_kib / 1024:.0f} MiB peak RSS; slowest "
        f"refusal: {worst[0]!r} {worst[1].seconds:.1f} s, {worst[1].peak_kib / 1024:.0f} MiB"
    )
    for key, run in hostile.runs.items():
        assert run.returncode != -9, f"{key}: killed after {run.seconds:.1f} s"
        assert run.seconds < TIME_LIMIT_S, f"{key}: {run.seconds:.1f} s"
        assert run.peak_kib * 1024 < GIB // 2, f"{key}: {run.peak_kib} KiB"


def test_the_cache_falls_back_into_tmpdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """In process: XDG_CACHE_HOME naming a file gives a fresh directory in TMPDIR, private
    to the user (0700), the same one for the rest of the process."""
    import tempfile

    from nrcgen import _cache as cache

    blocker = tmp_path / "file"
    blocker.write_text("x")
    (tmp_path / "tmp").mkdir()
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    monkeypatch.setattr(cache, "_private_fallback", None)
    directory = cache.private_cache_dir()
    assert directory.parent == tmp_path / "tmp"
    assert directory.stat().st_mode & 0o777 == 0o700
    assert cache.private_cache_dir() == directory
    assert blocker.read_text() == "x"
