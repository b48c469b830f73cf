"""Verify generated code bit-exactly against the bit-true model with real tools (gcc, GHDL,
Icarus Verilog).

The C is compiled with ``cc`` under the strict flags of the contract and run on the
vectors through its harness; the VHDL testbench is analysed, elaborated and run with GHDL,
the Verilog testbench compiled and run with Icarus (``iverilog -g2005``, ``vvp``), both
reading the same vectors and the model's expected codes. Both are compared on every
sample; a mismatch names the first sample, the node (the command: the observable output)
and both values. Before the tools run, the emitted sources are compared with what the
build's design.yaml gives (:func:`verify_sources`): an edited source fails there, naming
the file and its first differing line, whether or not the vectors would notice.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from nrcgen._files import directory_lock, write_atomically
from nrcgen._json import to_json
from nrcgen.codegen import render
from nrcgen.design import load_design
from nrcgen.errors import VerificationError
from nrcgen.fixed.banks import fixed_design
from nrcgen.sim.engine import simulate_bittrue
from nrcgen.sim.stimulus import read_stimulus_banks
from nrcgen.verify.vectors import format_expected, format_vectors

C_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2")
GHDL_STD = "--std=08"
TOOL_TIMEOUT_S = 600
_PASS = re.compile(r"PASS (\d+) samples")
#: The target of the regeneration check: the emitted sources against the design's.
SOURCES = "sources"
#: Characters of a differing line shown in the one-line message.
LINE_SHOWN = 60
_FAIL = re.compile(r"FAIL: .*")
IVERILOG_FLAGS = ("-g2005", "-Wall")
_MISMATCH = re.compile(r"MISMATCH at sample (\d+): command (-?\d+), expected (-?\d+)")


@dataclass(frozen=True)
class TargetResult:
    target: str
    samples: int
    passed: bool
    first_mismatch: dict[str, object] | None
    detail: str

    def summary(self) -> str:
        if self.target == SOURCES:
            return f"{self.target}: {self.detail}"
        if self.passed:
            return f"{self.target}: {self.samples} samples bit-exact"
        if self.first_mismatch:
            m = self.first_mismatch
            return (
                f"{self.target}: MISMATCH at sample {m['sample']} ({m['node']}): "
                f"got {m['got']}, model {m['expected']}"
            )
        return f"{self.target}: FAILED: {self.detail}"


@dataclass(frozen=True)
class VerificationResult:
    results: tuple[TargetResult, ...]

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.results)

    def to_dict(self) -> dict[str, object]:
        return {"passed": self.passed, "targets": [asdict(r) for r in self.results]}


def _run(
    cmd: list[str], cwd: Path, stdin_path: Path | None = None
) -> subprocess.CompletedProcess[str]:
    handle = stdin_path.open("rb") if stdin_path else None
    stdin = subprocess.DEVNULL if handle is None else handle
    try:
        out = subprocess.run(
            cmd, cwd=cwd, stdin=stdin, capture_output=True, timeout=TOOL_TIMEOUT_S, check=False
        )
    except FileNotFoundError:
        raise VerificationError(f"{cmd[0]}: not found (install it to verify this target)") from None
    except subprocess.TimeoutExpired:
        raise VerificationError(f"{cmd[0]}: timed out after {TOOL_TIMEOUT_S} s") from None
    finally:
        if handle is not None:
            handle.close()
    return subprocess.CompletedProcess(
        out.args,
        out.returncode,
        out.stdout.decode("utf-8", "replace"),
        out.stderr.decode("utf-8", "replace"),
    )


def compare_codes(target: str, got: list[int], expected: list[int]) -> TargetResult:
    """Every sample equal, or the first mismatch (a missing output counts as one)."""
    for index, want in enumerate(expected):
        if index >= len(got):
            return TargetResult(
                target,
                index,
                False,
                {"sample": index, "node": "command", "got": None, "expected": want},
                f"output ends after {len(got)} of {len(expected)} samples",
            )
        if got[index] != want:
            return TargetResult(
                target,
                index,
                False,
                {"sample": index, "node": "command", "got": got[index], "expected": want},
                "mismatch",
            )
    if len(got) != len(expected):
        return TargetResult(
            target, len(expected), False, None, f"{len(got)} outputs for {len(expected)} samples"
        )
    return TargetResult(target, len(expected), True, None, "bit-exact")


def _show(line: str | None) -> str:
    if line is None:
        return "the end of the file"
    return repr(line if len(line) <= LINE_SHOWN else line[:LINE_SHOWN] + "...")


def verify_sources(build_dir: Path, files: dict[str, str]) -> TargetResult:
    """Every emitted source of the build (C, VHDL, LabVIEW constants) as ``files`` (what
    :func:`nrcgen.codegen.render` gives for the build's design.yaml): the first file that
    differs, with its first differing line (1-based) and both texts."""
    for relative in sorted(files):
        path = build_dir / relative
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            reason = "missing" if isinstance(exc, FileNotFoundError) else f"unreadable: {exc}"
            return TargetResult(
                SOURCES,
                0,
                False,
                {"file": relative, "line": None, "got": None, "expected": None},
                f"{relative}: {reason} (design.yaml gives it)",
            )
        if text == files[relative]:
            continue
        got, want = text.splitlines(keepends=True), files[relative].splitlines(keepends=True)
        line = next(
            (i for i, (a, b) in enumerate(zip(got, want, strict=False)) if a != b),
            min(len(got), len(want)),
        )
        ours = got[line].rstrip("\r\n") if line < len(got) else None
        theirs = want[line].rstrip("\r\n") if line < len(want) else None
        return TargetResult(
            SOURCES,
            0,
            False,
            {"file": relative, "line": line + 1, "got": ours, "expected": theirs},
            f"{relative}: line {line + 1} differs from what design.yaml gives: "
            f"{_show(ours)}, design: {_show(theirs)}",
        )
    return TargetResult(SOURCES, 0, True, None, f"{len(files)} files as design.yaml gives them")


def verify_c(
    build_dir: Path, name: str, stimulus: Path, expected: list[int], compiler: str | None = None
) -> TargetResult:
    """Compile c/NAME.c + c/NAME_main.c and compare the harness output with ``expected``."""
    cc = compiler or os.environ.get("CC", "cc")
    with tempfile.TemporaryDirectory(prefix="nrcgen-c-") as tmp:
        exe = Path(tmp) / name
        sources = [str(build_dir / "c" / f"{name}.c"), str(build_dir / "c" / f"{name}_main.c")]
        built = _run([cc, *C_FLAGS, "-o", str(exe), *sources], cwd=build_dir)
        if built.returncode != 0:
            return TargetResult("c", 0, False, None, f"{cc} failed: {built.stderr.strip()[:2000]}")
        ran = _run([str(exe)], cwd=build_dir, stdin_path=stimulus)
        if ran.returncode != 0:
            return TargetResult(
                "c", 0, False, None, f"harness exit {ran.returncode}: {ran.stderr.strip()[:500]}"
            )
        try:
            got = [int(line) for line in ran.stdout.split()]
        except ValueError:
            return TargetResult("c", 0, False, None, "harness printed a non-integer")
    return compare_codes("c", got, expected)


def verify_vhdl(
    build_dir: Path, name: str, stimulus: Path, expected_file: Path, samples: int
) -> TargetResult:
    """GHDL analyse, elaborate and run tb_NAME on the vectors; its own check must PASS."""
    ghdl = shutil.which("ghdl")
    if ghdl is None:
        raise VerificationError("ghdl: not found (apt-get install ghdl) to verify the VHDL")
    with tempfile.TemporaryDirectory(prefix="nrcgen-ghdl-") as tmp:
        work = Path(tmp)
        sources = [
            str(build_dir / "vhdl" / f"{name}.vhd"),
            str(build_dir / "vhdl" / f"tb_{name}.vhd"),
        ]
        steps = [
            [ghdl, "-a", GHDL_STD, f"--workdir={work}", *sources],
            [ghdl, "-e", GHDL_STD, f"--workdir={work}", f"tb_{name}"],
        ]
        for cmd in steps:
            done = _run(cmd, cwd=work)
            if done.returncode != 0:
                return TargetResult(
                    "vhdl",
                    0,
                    False,
                    None,
                    f"ghdl {cmd[1]} failed: {(done.stdout + done.stderr)[:2000]}",
                )
        ran = _run(
            [
                ghdl,
                "-r",
                GHDL_STD,
                f"--workdir={work}",
                f"tb_{name}",
                f"-gSTIMULUS_FILE={stimulus.resolve()}",
                f"-gEXPECTED_FILE={expected_file.resolve()}",
            ],
            cwd=work,
        )
    return _testbench_result("vhdl", ran, samples, "ghdl -r")


def _testbench_result(
    target: str, ran: subprocess.CompletedProcess[str], samples: int, tool: str
) -> TargetResult:
    """A self-checking testbench's verdict: PASS of every sample, else the first mismatch
    (sample, both values) or what the simulator said."""
    text = ran.stdout + ran.stderr
    mismatch = _MISMATCH.search(text)
    if mismatch:
        sample, got, want = (int(g) for g in mismatch.groups())
        return TargetResult(
            target,
            sample,
            False,
            {"sample": sample, "node": "command", "got": got, "expected": want},
            "mismatch",
        )
    passed = _PASS.search(text)
    if ran.returncode == 0 and passed and int(passed.group(1)) == samples:
        return TargetResult(target, samples, True, None, "bit-exact")
    failed = _FAIL.search(text)
    return TargetResult(
        target,
        int(passed.group(1)) if passed else 0,
        False,
        None,
        failed.group(0) if failed else f"{tool} exit {ran.returncode}: {text.strip()[-1500:]}",
    )


def verify_verilog(
    build_dir: Path, name: str, stimulus: Path, expected_file: Path, samples: int
) -> TargetResult:
    """Icarus Verilog (iverilog + vvp) of verilog/tb_NAME.v and verilog/NAME.v, the same
    vectors as the VHDL's (paths as plusargs); its own check must PASS."""
    iverilog = shutil.which("iverilog")
    vvp = shutil.which("vvp")
    if iverilog is None or vvp is None:
        raise VerificationError(
            "iverilog: not found (apt-get install iverilog) to verify the Verilog"
        )
    with tempfile.TemporaryDirectory(prefix="nrcgen-iverilog-") as tmp:
        work = Path(tmp)
        sources = [
            str(build_dir / "verilog" / f"tb_{name}.v"),
            str(build_dir / "verilog" / f"{name}.v"),
        ]
        built = _run([iverilog, *IVERILOG_FLAGS, "-o", str(work / "tb"), *sources], cwd=work)
        if built.returncode != 0:
            return TargetResult(
                "verilog",
                0,
                False,
                None,
                f"iverilog failed: {(built.stdout + built.stderr)[:2000]}",
            )
        ran = _run(
            [
                vvp,
                "-n",
                str(work / "tb"),
                f"+STIMULUS_FILE={stimulus.resolve()}",
                f"+EXPECTED_FILE={expected_file.resolve()}",
            ],
            cwd=work,
        )
    return _testbench_result("verilog", ran, samples, "vvp")


def run_verification(
    build_dir: Path,
    stimulus: Path | None = None,
    waiting: Callable[[str], None] | None = None,
) -> VerificationResult:
    """Verify a build directory (DIR/NAME) on its vectors or on ``stimulus``.

    The bit-true model is rebuilt from the build's design.yaml; the build's own
    vectors/expected.txt must be that model's output too. The result is recorded under
    ``verification`` in report/report.json. All of it under a shared lock on DIR
    (:func:`nrcgen._files.directory_lock`): a build into DIR waits until the verification
    has read the build and written its result (``waiting``: told if this one waits).
    """
    build_dir = build_dir.resolve()
    stimulus = stimulus.resolve() if stimulus else None
    with directory_lock(build_dir.parent, waiting, shared=True):
        return _verify_locked(build_dir, stimulus)


def _verify_locked(build_dir: Path, stimulus: Path | None) -> VerificationResult:
    design_file = build_dir / "design.yaml"
    if not design_file.is_file():
        raise VerificationError(f"{build_dir}: not an nrcgen build (no design.yaml)")
    design = load_design(design_file)
    fixed = fixed_design(design)
    sources = verify_sources(build_dir, render(fixed))
    stimulus_file = stimulus or build_dir / "vectors" / "stimulus.txt"
    reference, measured, banks = read_stimulus_banks(stimulus_file, fixed)
    simulated = simulate_bittrue(fixed, reference, measured, banks=banks)
    expected = [int(code) for code in simulated.command]
    results = []
    with tempfile.TemporaryDirectory(prefix="nrcgen-verify-") as tmp:
        expected_file = Path(tmp) / "expected.txt"
        expected_file.write_text(format_expected(expected), encoding="utf-8")
        # the parsed vectors, one 'reference measured' pair per line (a design with banks:
        # 'reference measured bank' on every line), for every target: the testbenches read
        # integers only (no comments or blank lines)
        vectors = Path(tmp) / "stimulus.txt"
        banked = banks if fixed.bank_count > 1 else None
        vectors.write_text(format_vectors(reference, measured, banks=banked), encoding="utf-8")
        if stimulus is None:
            shipped = build_dir / "vectors" / "expected.txt"
            try:
                codes = [int(v) for v in shipped.read_text(encoding="utf-8").split()]
            except (OSError, ValueError) as exc:
                raise VerificationError(f"{shipped}: unreadable: {exc}") from None
            results.append(compare_codes("vectors", codes, expected))
        results.append(sources)
        if "c" in design.targets:
            results.append(verify_c(build_dir, design.name, vectors, expected))
        if "vhdl" in design.targets:
            results.append(
                verify_vhdl(build_dir, design.name, vectors, expected_file, len(expected))
            )
        if "verilog" in design.targets:
            results.append(
                verify_verilog(build_dir, design.name, vectors, expected_file, len(expected))
            )
    result = VerificationResult(tuple(results))
    report_file = build_dir / "report" / "report.json"
    if report_file.is_file():
        report = json.loads(report_file.read_text(encoding="utf-8"))
        report["verification"] = result.to_dict() | {
            "stimulus": str(stimulus) if stimulus else "vectors/stimulus.txt"
        }
        write_atomically(report_file, to_json(report))
    return result
