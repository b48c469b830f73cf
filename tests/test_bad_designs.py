"""The bad-input corpus (tests/bad_designs/): the command line refuses every file with one
line naming the file and the field, exit code 2, no traceback and nothing written.

Two ways to run the command line, both in processes of their own:

- ``python -m nrcgen ...`` exactly as a user types it, for a sample of the corpus (every
  kind of refusal, the alias bombs, ``build``) and the output-directory cases;
- every file of the corpus through ``nrcgen.cli.main`` (what ``python -m nrcgen`` runs) in
  a child forked per case from one interpreter that has imported nrcgen once: a fresh
  interpreter spends about a second importing numpy and scipy, sixty of them a minute.

Each child has its address space limited to 1 GiB and its time to 60 s. See
tests/bad_designs/README.md.
"""

from __future__ import annotations

import json
import os
import re
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from tests.conftest import ROOT

CORPUS = Path(__file__).resolve().parent / "bad_designs"
EXPECTED: dict[str, str] = yaml.safe_load((CORPUS / "expected.yaml").read_text(encoding="utf-8"))
GOOD = ROOT / "examples" / "textbook_nrc.yaml"
GIB = 1 << 30
#: The refusals that must stay cheap whatever the file holds.
BOUNDED = ("alias_bomb.yaml", "alias_bomb_under_limit.yaml", "deep_nesting.yaml")
#: Files also given to ``python -m nrcgen build FILE -o DIR``: DIR must not appear.
BUILD_TOO = (
    "<directory>",
    "alias_bomb_under_limit.yaml",
    "python_object_apply.yaml",
    "unknown_key_newline.yaml",
    "k_and_gamma.yaml",
)
IS_ROOT = os.geteuid() == 0

#: Runs the jobs (JSON on stdin) one at a time, each in a child forked from this warm
#: interpreter, with stdout/stderr to files, 1 GiB of address space and 60 s; prints
#: {key: [exit code, seconds]}.
FORK_SERVER = f"""
import json, os, resource, signal, sys, time, traceback
from nrcgen.cli import main
results = {{}}
for job in json.load(sys.stdin):
    started = time.monotonic()
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            for fd, path in ((1, job["stdout"]), (2, job["stderr"])):
                os.dup2(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644), fd)
            resource.setrlimit(resource.RLIMIT_AS, ({GIB}, {GIB}))
            signal.alarm(60)
            sys.argv = ["nrcgen", *job["args"]]
            code = main(job["args"])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:
            traceback.print_exc()
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    results[job["key"]] = [os.waitstatus_to_exitcode(status), time.monotonic() - started]
print(json.dumps(results))
"""


@dataclass(frozen=True)
class Run:
    returncode: int
    stdout: str
    stderr: str
    seconds: float
    peak_kib: int = 0  # the child's peak resident memory (ru_maxrss)


@dataclass(frozen=True)
class Job:
    key: str
    args: tuple[str, ...]
    limit_memory: bool = True
    stdin: str = ""
    env: tuple[tuple[str, str], ...] = ()  # added to the environment
    stdout: str | None = None  # a file for stdout ("/dev/full"), "" for a closed stdout
    interrupt_after: float | None = None  # SIGINT (Ctrl-C) this many seconds after start,
    interrupt_when: str | None = None  # or once a path matching this glob exists


def _limit_address_space() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (GIB, GIB))


def _matches(pattern: str) -> bool:
    """A path matching ``pattern`` (a glob in its last part) exists."""
    path = Path(pattern)
    return any(path.parent.glob(path.name))


def _child_setup(job: Job) -> Callable[[], None]:
    """What the child does before exec: the memory limit, Ctrl-C as at a terminal (a
    background shell may have left SIGINT ignored), a closed stdout."""

    def setup() -> None:
        if job.limit_memory:
            _limit_address_space()
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if job.stdout == "":
            os.close(1)

    return setup


def _log(logs: Path, key: str, stream: str) -> Path:
    return logs / f"{re.sub(r'[^A-Za-z0-9_.-]', '_', key)}.{stream}"


def _read(path: Path) -> str:
    return path.read_text(encoding="utf-8", errors="replace")


def _run_all(jobs: list[Job], cwd: Path, logs: Path, timeout: float = 180.0) -> dict[str, Run]:
    """``python JOB.args`` for every job, os.cpu_count() at a time, started from this one
    thread (a preexec_fn is only safe without other threads); output goes to files. A job
    still running after ``timeout`` seconds is killed (its return code is -9)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONDONTWRITEBYTECODE": "1"}
    width = max(2, os.cpu_count() or 2)
    waiting = list(reversed(jobs))
    running: dict[str, tuple[subprocess.Popen[bytes], float, Job]] = {}
    runs: dict[str, Run] = {}
    while waiting or running:
        while waiting and len(running) < width:
            job = waiting.pop()
            stdin = _log(logs, job.key, "stdin")
            stdin.write_text(job.stdin, encoding="utf-8")
            out_path = job.stdout or _log(logs, job.key, "stdout")
            with (
                stdin.open("rb") as source,
                Path(out_path).open("wb") as out,
                _log(logs, job.key, "stderr").open("wb") as err,
            ):
                process = subprocess.Popen(
                    [sys.executable, *job.args],
                    cwd=cwd,
                    env={**env, **dict(job.env)},
                    stdin=source,
                    stdout=out,
                    stderr=err,
                    preexec_fn=_child_setup(job),
                )
            running[job.key] = (process, time.monotonic(), job)
        for key, (process, started, job) in list(running.items()):
            pid, status, usage = os.wait4(process.pid, os.WNOHANG)
            elapsed = time.monotonic() - started
            if pid == 0:
                late = job.interrupt_after is not None and elapsed >= job.interrupt_after
                if late or (job.interrupt_when is not None and _matches(job.interrupt_when)):
                    process.send_signal(signal.SIGINT)
                    job = Job(job.key, job.args, job.limit_memory, job.stdin, job.env, job.stdout)
                    running[key] = (process, started, job)
                if elapsed < timeout:
                    continue
                process.kill()
                _, status, usage = os.wait4(process.pid, 0)
            process.returncode = os.waitstatus_to_exitcode(status)
            del running[key]
            stdout = _read(_log(logs, key, "stdout")) if job.stdout is None else ""
            stderr = _read(_log(logs, key, "stderr"))
            runs[key] = Run(process.returncode, stdout, stderr, elapsed, usage.ru_maxrss)
        time.sleep(0.02)
    return runs


@dataclass(frozen=True)
class Corpus:
    root: Path
    cwd: Path
    runs: dict[str, Run]

    def design(self, case: str) -> Path:
        if case == "<directory>":
            return self.root / "a_directory.yaml"
        if case == "<missing>":
            return self.root / "missing.yaml"
        return CORPUS / case

    def out(self, case: str) -> Path:
        return self.root / "out" / re.sub(r"\W", "_", case)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Corpus:
    root = tmp_path_factory.mktemp("bad_designs")
    for folder in ("a_directory.yaml", "out", "cwd", "logs"):
        (root / folder).mkdir()
    (root / "blocker").write_text("a user's file\n")
    (root / "readonly").mkdir(mode=0o555)
    context = Corpus(root, root / "cwd", {})
    logs = root / "logs"
    cli = ("-m", "nrcgen")
    jobs = [  # the slow ones first: the short ones run beside them
        Job("-o file", (*cli, "build", str(GOOD), "-o", str(root / "blocker")), False),
        Job("-o under file", (*cli, "build", str(GOOD), "-o", str(root / "blocker/sub")), False),
    ]
    if not IS_ROOT:
        readonly = str(root / "readonly" / "out")
        jobs.append(Job("-o read-only", (*cli, "build", str(GOOD), "-o", readonly), False))
    forked = []
    for case in EXPECTED:
        design = str(context.design(case))
        key = f"main analyze {case}"
        forked.append(
            {
                "key": key,
                "args": ["analyze", design],
                "stdout": str(_log(logs, key, "stdout")),
                "stderr": str(_log(logs, key, "stderr")),
            }
        )
        if case in BUILD_TOO:
            out = str(context.out(case))
            jobs.append(Job(f"build {case}", (*cli, "build", design, "-o", out)))
        if case in BOUNDED or case == "python_object_apply.yaml":
            jobs.append(Job(f"analyze {case}", (*cli, "analyze", design)))
    # the fork server itself is not limited: a child sets its own limit
    jobs.insert(2, Job("fork server", ("-c", FORK_SERVER), False, json.dumps(forked)))
    runs = _run_all(jobs, context.cwd, logs)
    server = runs.pop("fork server")
    assert server.returncode == 0, server.stderr
    for key, (code, seconds) in json.loads(server.stdout).items():
        stdout, stderr = _read(_log(logs, key, "stdout")), _read(_log(logs, key, "stderr"))
        runs[key] = Run(code, stdout, stderr, seconds)
    return Corpus(root, context.cwd, runs)


def _check_one_line(run: Run, message: str) -> str:
    """The refusal's message after ``nrcgen: error: <prefix>``; checks the line's shape."""
    assert "Traceback" not in run.stderr, run.stderr
    assert run.returncode == 2, run.stderr
    assert run.stdout == ""
    assert run.stderr.endswith("\n") and run.stderr.count("\n") == 1, run.stderr
    assert run.stderr.startswith(f"nrcgen: error: {message}: "), run.stderr
    return run.stderr[len(f"nrcgen: error: {message}: ") : -1]


def test_every_file_has_an_expected_message() -> None:
    files = {p.name for p in CORPUS.iterdir()} - {"expected.yaml", "README.md"}
    made_by_the_test = {case for case in EXPECTED if case.startswith("<")}
    assert files == set(EXPECTED) - made_by_the_test
    assert len(files) >= 30
    for pattern in EXPECTED.values():
        re.compile(pattern)


@pytest.mark.parametrize("case", list(EXPECTED))
def test_analyze_refuses(corpus: Corpus, case: str) -> None:
    """Every file, through nrcgen.cli.main in a forked child."""
    run = corpus.runs[f"main analyze {case}"]
    message = _check_one_line(run, str(corpus.design(case)))
    assert re.fullmatch(EXPECTED[case], message), message
    if case in BOUNDED:
        assert run.seconds < 5.0, f"{case}: {run.seconds:.1f} s"


@pytest.mark.parametrize("case", [*BOUNDED, "python_object_apply.yaml"])
def test_python_m_nrcgen_analyze_refuses(corpus: Corpus, case: str) -> None:
    """A sample, as a user runs it: a fresh interpreter, the address space at 1 GiB."""
    run = corpus.runs[f"analyze {case}"]
    message = _check_one_line(run, str(corpus.design(case)))
    assert re.fullmatch(EXPECTED[case], message), message
    assert run.seconds < 10.0, f"{case}: {run.seconds:.1f} s"


@pytest.mark.parametrize("case", BUILD_TOO)
def test_build_refuses_and_writes_nothing(corpus: Corpus, case: str) -> None:
    run = corpus.runs[f"build {case}"]
    message = _check_one_line(run, str(corpus.design(case)))
    assert re.fullmatch(EXPECTED[case], message), message
    assert not corpus.out(case).exists()


def test_nothing_is_written_or_executed(corpus: Corpus) -> None:
    """The commands' working directory stays empty: no `generated/`, no file made by a
    `!!python/object/apply:os.system` or `!!python/object/new:subprocess.Popen` tag."""
    assert not (corpus.cwd / "nrcgen_tag_executed").exists()
    assert list(corpus.cwd.iterdir()) == []
    assert sorted(p.name for p in (corpus.root / "out").iterdir()) == []
    assert list((corpus.root / "a_directory.yaml").iterdir()) == []


def test_output_directory_is_a_file(corpus: Corpus) -> None:
    blocker = corpus.root / "blocker"
    message = _check_one_line(corpus.runs["-o file"], str(blocker))
    assert message == "cannot build there: it is a file, not a directory"
    assert blocker.read_text() == "a user's file\n"


def test_output_directory_under_a_file(corpus: Corpus) -> None:
    """What a read-only directory is for root: a path that no one can create."""
    out = corpus.root / "blocker" / "sub"
    message = _check_one_line(corpus.runs["-o under file"], str(out))
    assert message == "cannot write: Not a directory"
    assert (corpus.root / "blocker").read_text() == "a user's file\n"


@pytest.mark.skipif(IS_ROOT, reason="root ignores permission bits (CI runs as root)")
def test_output_directory_read_only(corpus: Corpus) -> None:
    out = corpus.root / "readonly" / "out"
    message = _check_one_line(corpus.runs["-o read-only"], str(out))
    assert message == "cannot write: Permission denied"
    assert list((corpus.root / "readonly").iterdir()) == []
