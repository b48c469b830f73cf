"""Generated C (gcc) and VHDL (GHDL) against the bit-true model, bit for bit.

These tests run the real tools; in CI (CI=true) a missing tool is a failure, not a skip.
"""

from __future__ import annotations

import itertools
import os
import re
import shutil
import subprocess
import threading
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from nrcgen.build import write_build
from nrcgen.codegen import render
from nrcgen.controller.sections import discretize
from nrcgen.fixed.quantize import FixedDesign, quantize
from nrcgen.sim.engine import simulate_bittrue
from nrcgen.verify import mutation, vectors
from nrcgen.verify.tools import run_verification, verify_c, verify_verilog, verify_vhdl
from tests import source_mutants
from tests.conftest import (
    EXAMPLES,
    design_from,
    example_build,
    example_dict,
    example_with,
    require_tool,
)

GRID_SAMPLES = 600


def _write(
    fixed: FixedDesign, root: Path, samples: int | None = None, files: dict[str, str] | None = None
) -> tuple[Path, Path, list[int]]:
    """Sources and vectors of a design in ``root``: (stimulus path, expected path, codes)."""
    for relative, text in (files or render(fixed)).items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    reference, measured = vectors.stimulus(fixed, samples)
    expected = simulate_bittrue(fixed, reference, measured).command
    stimulus = root / "stimulus.txt"
    stimulus.write_text(vectors.format_vectors(reference, measured))
    expected_file = root / "expected.txt"
    expected_file.write_text(vectors.format_expected(expected))
    return stimulus, expected_file, expected


def _assert_pass(result) -> None:  # type: ignore[no-untyped-def]
    assert result.passed, result.summary()


@pytest.mark.gcc
@pytest.mark.ghdl
@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_examples_bit_exact_in_c_and_vhdl(path: Path, tmp_path: Path) -> None:
    require_tool("cc")
    require_tool("ghdl")
    design = design_from(example_dict(path.stem))
    target = write_build(example_build(path.stem), tmp_path, design.name)
    result = run_verification(target)
    for target_result in result.results:
        _assert_pass(target_result)
        print(target_result.summary())
    assert [r.target for r in result.results] == ["vectors", "sources", "c", "vhdl", "verilog"]
    assert result.results[2].samples == result.results[3].samples >= 5000
    assert result.results[4].samples == result.results[2].samples
    sources = sum(1 for path in render(quantize(discretize(design))) if not path.startswith("."))
    assert result.results[1].summary() == f"sources: {sources} files as design.yaml gives them"


GRID = list(
    itertools.product(
        ("truncate", "round-half-up", "round-half-even"),
        ("saturate", "wrap"),
        ("auto", "split", "df1"),
        ("tustin", "zoh", "matched"),
    )
)


@pytest.mark.gcc
@pytest.mark.ghdl
@pytest.mark.parametrize(
    ("rounding", "overflow", "structure", "method"), GRID, ids=["-".join(g) for g in GRID]
)
def test_grid_bit_exact(
    rounding: str, overflow: str, structure: str, method: str, tmp_path: Path
) -> None:
    """Python model == C == VHDL over rounding x overflow x structure x method."""
    require_tool("cc")
    require_tool("ghdl")
    data = example_with(rounding=rounding, overflow=overflow, nrc_structure=structure)
    data["discretization"] = {"method": method}
    data["damping"]["taming_l"] = 5.0 if method == "matched" else None
    data["accept"] = {"unstable_inner_loop": True}  # df1 may round gamma_eff above 1
    fixed = quantize(discretize(design_from(data)))
    stimulus, expected_file, expected = _write(fixed, tmp_path, GRID_SAMPLES)
    _assert_pass(verify_c(tmp_path, fixed.design.name, stimulus, expected))
    _assert_pass(verify_vhdl(tmp_path, fixed.design.name, stimulus, expected_file, len(expected)))


@pytest.mark.gcc
def test_c_is_clean_under_sanitizers(tmp_path: Path) -> None:
    cc = require_tool("cc")
    fixed = quantize(discretize(design_from(example_dict())))
    stimulus, _, expected = _write(fixed, tmp_path)
    exe = tmp_path / "sanitized"
    subprocess.run(
        [
            cc,
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Wpedantic",
            "-Werror",
            "-O1",
            "-g",
            "-fsanitize=undefined,address",
            "-fno-sanitize-recover=all",
            "-o",
            str(exe),
            str(tmp_path / "c" / "p621_nrc.c"),
            str(tmp_path / "c" / "p621_nrc_main.c"),
        ],
        check=True,
        capture_output=True,
    )
    with stimulus.open("rb") as stdin:
        ran = subprocess.run([str(exe)], stdin=stdin, capture_output=True, check=False)
    assert ran.returncode == 0, ran.stderr.decode()[:2000]
    assert b"runtime error" not in ran.stderr
    assert [int(v) for v in ran.stdout.split()] == expected


def _coefficient_mutants(fixed: FixedDesign) -> list[mutation.Mutant]:
    """Every coefficient code of the design, +1 and -1 (the exact gains left out)."""
    return [m for m in mutation.mutants(fixed) if m.kind == "code" and "exact gain" not in m.what]


@pytest.mark.gcc
def test_every_coefficient_change_in_the_c_fails_on_the_vectors(tmp_path: Path) -> None:
    """Each coefficient literal of p621's C, +1 and -1, edited in the text: the harness
    compiled from it mismatches on the build's vectors, at the sample the model says."""
    require_tool("cc")
    fixed = quantize(discretize(design_from(example_dict())))
    files = render(fixed)
    stimulus, _, expected = _write(fixed, tmp_path, files=files)
    built = vectors.build_stimulus(fixed)
    assert built.mutation is not None
    found = _coefficient_mutants(fixed)
    assert {m.what.split()[2] for m in found} == set(fixed.coefficients)  # each, +1 and -1
    assert len(found) == 2 * len(fixed.coefficients)
    source = tmp_path / "c" / "p621_nrc.c"
    for m in found:
        path, text, line = source_mutants.edit(files, fixed, m, "c")
        source.write_text(text)
        result = verify_c(tmp_path, "p621_nrc", stimulus, expected)
        assert not result.passed and result.first_mismatch is not None, m.name
        assert result.first_mismatch["sample"] == built.mutation.first[m.name], m.name
    source.write_text(files["c/p621_nrc.c"])
    _assert_pass(verify_c(tmp_path, "p621_nrc", stimulus, expected))


#: VHDL edits checked with GHDL: the issue's one-LSB change of alpha (K_nrc_allpass_0), the
#: NRC gain, the anti-windup clamp's code and a rounding shift.
VHDL_MUTANTS = (
    "nrc_allpass.code[0]-1",
    "nrc.code[0]+1",
    "pi_integrator.clamp_high-1",
    "notch0.shift+1",
)


@pytest.mark.ghdl
@pytest.mark.parametrize("name", VHDL_MUTANTS)
def test_vhdl_constant_changes_fail_on_the_vectors(name: str, tmp_path: Path) -> None:
    """The VHDL with one constant changed by one code mismatches on the build's vectors.
    GHDL runs them up to the sample where the model says the command first differs (a
    full run of 6000 samples takes GHDL a dozen seconds): it must mismatch exactly there."""
    require_tool("ghdl")
    data = example_dict()
    data["hardware"] = {"architecture": "node-per-cycle"}  # the VHDL whose literals are edited
    fixed = quantize(discretize(design_from(data)))
    files = render(fixed)
    built = vectors.build_stimulus(fixed)
    assert built.mutation is not None
    m = next(m for m in mutation.mutants(fixed) if m.name == name)
    first = built.mutation.first[name]
    stimulus, expected_file, expected = _write(fixed, tmp_path, files=files, samples=None)
    cut = tmp_path / "cut.txt"
    cut.write_text(
        vectors.format_vectors(built.reference[: first + 1], built.measured[: first + 1])
    )
    cut_expected = tmp_path / "cut_expected.txt"
    cut_expected.write_text(vectors.format_expected(expected[: first + 1]))
    path, text, _ = source_mutants.edit(files, fixed, m, "vhdl")
    (tmp_path / path).write_text(text)
    result = verify_vhdl(tmp_path, "p621_nrc", cut, cut_expected, first + 1)
    assert not result.passed and result.first_mismatch is not None, result.summary()
    assert result.first_mismatch["sample"] == first, result.summary()
    print(result.summary())


def _with_code(fixed: FixedDesign, name: str, delta: int) -> FixedDesign:
    """``fixed`` with coefficient ``name``'s code changed by ``delta`` LSB."""
    coef = fixed.coefficients[name]
    return replace(
        fixed, coefficients={**fixed.coefficients, name: replace(coef, raw=coef.raw + delta)}
    )


@pytest.mark.slow
@pytest.mark.parametrize("example", ["p621_nrc", "textbook_nrc"])
def test_every_coefficient_change_in_the_shared_mac_fails_on_the_vectors(
    example: str, tmp_path: Path
) -> None:
    """The shared-mac core prints each coefficient pre-shifted into its microcode: the core
    rendered with any one coefficient code +1 or -1 mismatches on the build's vectors
    (Icarus, the build's stimulus cut after the sample where the mutated model first
    differs), at exactly that sample."""
    require_tool("iverilog")
    data = example_dict(example)
    data["hardware"] = {"architecture": "shared-mac"}
    data["targets"] = ["verilog"]
    fixed = quantize(discretize(design_from(data)))
    name = fixed.design.name
    built = vectors.build_stimulus(fixed)
    assert built.mutation is not None
    equivalent = {mutant for mutant, _ in built.mutation.equivalent}
    reference, measured = built.reference, built.measured
    expected = simulate_bittrue(fixed, reference, measured).command
    checked = proven = 0
    for coefficient in sorted(fixed.coefficients):
        for delta in (1, -1):
            mutated = _with_code(fixed, coefficient, delta)
            files = render(mutated)
            assert files[f"verilog/{name}.v"] != render(fixed)[f"verilog/{name}.v"]
            changed = simulate_bittrue(mutated, reference, measured).command
            differ = [i for i, (a, b) in enumerate(zip(changed, expected, strict=True)) if a != b]
            if not differ:  # no input tells it apart: the mutation analysis proved it
                names = {
                    m.name
                    for m in mutation.mutants(fixed)
                    if m.kind == "code" and m.what.split()[2] == coefficient and m.delta == delta
                }
                assert names and names <= equivalent, (coefficient, delta, names)
                proven += 1
                continue
            first = differ[0]
            work = tmp_path / f"{coefficient}{delta:+d}"
            (work / "verilog").mkdir(parents=True)
            for relative in (f"verilog/{name}.v", f"verilog/tb_{name}.v"):
                (work / relative).write_text(files[relative])
            cut = work / "cut.txt"
            cut.write_text(vectors.format_vectors(reference[: first + 1], measured[: first + 1]))
            cut_expected = work / "cut_expected.txt"
            cut_expected.write_text(vectors.format_expected(expected[: first + 1]))
            result = verify_verilog(work, name, cut, cut_expected, first + 1)
            assert not result.passed and result.first_mismatch is not None, (coefficient, delta)
            assert result.first_mismatch["sample"] == first, (coefficient, delta)
            checked += 1
    print(f"{example}: {checked} coefficient changes caught, {proven} proven equivalent")
    assert checked + proven == 2 * len(fixed.coefficients) and checked > proven


def test_verify_names_an_edited_source_and_its_line(tmp_path: Path) -> None:
    """The sources are regenerated from design.yaml: a changed literal (C), a comment
    (VHDL: no test vector can see it), a LabVIEW constant or a missing file fails the
    ``sources`` target with one line naming the file and the first differing line."""
    import json
    import sys

    design = design_from(example_dict("textbook_nrc"))
    target = write_build(example_build("textbook_nrc"), tmp_path, design.name)
    files = render(quantize(discretize(design)))
    name = design.name
    run = [sys.executable, "-m", "nrcgen", "verify", str(target)]
    alpha = next(
        m
        for m in mutation.mutants(quantize(discretize(design)))
        if m.name == "nrc_allpass.code[0]+1"
    )
    _, text, line = source_mutants.edit(files, quantize(discretize(design)), alpha, "c")
    edits = {
        f"c/{name}.c": (text, line),
        f"vhdl/{name}.vhd": (
            files[f"vhdl/{name}.vhd"].replace("-- Generated file", "--  Generated file"),
            None,
        ),
        f"labview/{name}_constants.csv": (
            files[f"labview/{name}_constants.csv"].replace(",10977866,", ",10977867,"),
            None,
        ),
    }
    for relative, (text, line) in edits.items():
        original = (target / relative).read_text()
        assert text != original
        (target / relative).write_text(text)
        if line is None:
            line = next(
                i + 1
                for i, (a, b) in enumerate(
                    zip(text.splitlines(), original.splitlines(), strict=False)
                )
                if a != b
            )
        done = subprocess.run(run, capture_output=True, text=True, check=False)
        assert done.returncode == 1, done.stdout + done.stderr
        lines = [x for x in done.stdout.splitlines() if x.startswith("sources:")]
        assert len(lines) == 1 and re.fullmatch(
            rf"sources: {re.escape(relative)}: line {line} differs from what design\.yaml "
            r"gives: '.*', design: '.*'",
            lines[0],
        ), done.stdout
        record = json.loads((target / "report" / "report.json").read_text())["verification"]
        sources = next(t for t in record["targets"] if t["target"] == "sources")
        assert sources["passed"] is False
        assert sources["first_mismatch"]["file"] == relative
        assert sources["first_mismatch"]["line"] == line
        (target / relative).write_text(original)
    (target / f"c/{name}.h").unlink()
    result = run_verification(target)
    sources = next(r for r in result.results if r.target == "sources")
    assert sources.summary() == f"sources: c/{name}.h: missing (design.yaml gives it)"


@pytest.mark.ghdl
def test_testbench_fails_on_a_wrong_expected_file(tmp_path: Path) -> None:
    """A testbench that passes whatever the expected file says is worthless."""
    require_tool("ghdl")
    fixed = quantize(discretize(design_from(example_dict())))
    stimulus, expected_file, expected = _write(fixed, tmp_path, 800)
    wrong = list(expected)
    wrong[517] += 1
    expected_file.write_text(vectors.format_expected(wrong))
    result = verify_vhdl(tmp_path, "p621_nrc", stimulus, expected_file, len(expected))
    assert not result.passed
    assert result.first_mismatch == {
        "sample": 517,
        "node": "command",
        "got": expected[517],
        "expected": wrong[517],
    }
    expected_file.write_text(vectors.format_expected(expected[:-3]))  # too short
    short = verify_vhdl(tmp_path, "p621_nrc", stimulus, expected_file, len(expected))
    assert not short.passed and "expected file ends before sample 797" in short.detail


@pytest.mark.gcc
@pytest.mark.ghdl
def test_hostile_description_still_compiles(tmp_path: Path) -> None:
    require_tool("cc")
    require_tool("ghdl")
    data = example_dict("textbook_nrc")
    data["description"] = 'x */ int y; /* -- evil\nnext line\r\n"quoted" \\ back'
    fixed = quantize(discretize(design_from(data)))
    stimulus, expected_file, expected = _write(fixed, tmp_path, 300)
    _assert_pass(verify_c(tmp_path, fixed.design.name, stimulus, expected))
    _assert_pass(verify_vhdl(tmp_path, fixed.design.name, stimulus, expected_file, len(expected)))


def test_cli_build_verify_and_records_the_result(tmp_path: Path) -> None:
    require_tool("cc")
    require_tool("ghdl")
    import json
    import sys

    root = Path(__file__).resolve().parents[1]
    run = [sys.executable, "-m", "nrcgen"]
    built = subprocess.run(
        [*run, "build", "examples/textbook_nrc.yaml", "-o", str(tmp_path)],
        cwd=root,
        capture_output=True,
        text=True,
        check=False,
    )
    assert built.returncode == 0, built.stderr
    checked = subprocess.run(
        [*run, "verify", str(tmp_path / "textbook_nrc")],
        cwd=root,
        capture_output=True,
        text=True,
        check=False,
    )
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert re.search(r"^c: \d+ samples bit-exact$", checked.stdout, re.M)
    assert re.search(r"^vhdl: \d+ samples bit-exact$", checked.stdout, re.M)
    report = json.loads((tmp_path / "textbook_nrc" / "report" / "report.json").read_text())
    assert report["verification"]["passed"] is True
    # a broken build is reported with exit code 1 and the first mismatch
    source = tmp_path / "textbook_nrc" / "c" / "textbook_nrc.c"
    source.write_text(
        source.read_text().replace("return (int32_t)command;", "return (int32_t)(command + 1);")
    )
    broken = subprocess.run(
        [*run, "verify", str(tmp_path / "textbook_nrc")],
        cwd=root,
        capture_output=True,
        text=True,
        check=False,
    )
    assert broken.returncode == 1
    assert re.search(
        r"^c: MISMATCH at sample 0 \(command\): got 1, model 0$", broken.stdout, re.M
    ), broken.stdout
    shutil.rmtree(tmp_path / "textbook_nrc")


@pytest.mark.ghdl
@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_vhdl_synthesizes_with_ghdl(path: Path, tmp_path: Path) -> None:
    """`ghdl --synth` elaborates the design unit into a netlist (no real, no textio)."""
    ghdl = require_tool("ghdl")
    design = design_from(example_dict(path.stem))
    source = tmp_path / f"{design.name}.vhd"
    source.write_text(render(quantize(discretize(design)))[f"vhdl/{design.name}.vhd"])
    done = subprocess.run(
        [ghdl, "--synth", "--std=08", str(source), "-e", design.name],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"entity {design.name} is" in done.stdout


@pytest.mark.gcc
@pytest.mark.ghdl
def test_verify_on_another_stimulus(tmp_path: Path) -> None:
    """--stimulus: any vector set runs without regeneration; the model gives the expected."""
    require_tool("cc")
    require_tool("ghdl")
    design = design_from(example_dict("textbook_nrc"))
    target = write_build(example_build("textbook_nrc"), tmp_path, design.name)
    stimulus = tmp_path / "mine.txt"
    lines = [f"{(k * 7919) % 40000 - 20000} {(k * 104729) % 30000 - 15000}\n" for k in range(400)]
    # comments and blank lines are allowed in a stimulus file: both targets must skip them
    lines[:0] = ["# my vectors\n", "\n"]
    lines[200:200] = ["   \n", "# half way\n"]
    stimulus.write_text("".join(lines))
    result = run_verification(target, stimulus)
    assert [r.target for r in result.results] == ["sources", "c", "vhdl", "verilog"]
    for r in result.results[1:]:
        _assert_pass(r)
        assert r.samples == 400


@pytest.mark.gcc
@pytest.mark.ghdl
def test_verify_takes_turns_with_a_build_of_its_directory(tmp_path: Path) -> None:
    """verify holds a shared lock on DIR while it reads DIR/NAME and records its result:
    next to another verify (shared) it runs at once, while a build holds DIR it waits and
    says so (flock conflicts between two open() of DIR, even in one process)."""
    fcntl = pytest.importorskip("fcntl")
    require_tool("cc")
    require_tool("ghdl")
    out = tmp_path / "out"
    design = design_from(example_dict("textbook_nrc"))
    target = write_build(example_build("textbook_nrc"), out, design.name)
    stimulus = tmp_path / "short.txt"
    stimulus.write_text("".join(f"{100 * k} {-50 * k}\n" for k in range(60)))
    messages: list[str] = []
    told = threading.Event()

    def waiting(message: str) -> None:
        messages.append(message)
        told.set()

    other_verify = os.open(out, os.O_RDONLY)
    fcntl.flock(other_verify, fcntl.LOCK_SH)
    try:
        assert run_verification(target, stimulus, waiting).passed
    finally:
        os.close(other_verify)
    assert messages == []
    report = target / "report" / "report.json"
    recorded = report.read_text()
    report.write_text(recorded.replace('"verification"', '"verification_before"'))
    build = os.open(out, os.O_RDONLY)
    fcntl.flock(build, fcntl.LOCK_EX)
    results: list[Any] = []
    verifier = threading.Thread(
        target=lambda: results.append(run_verification(target, stimulus, waiting))
    )
    verifier.start()
    try:
        assert told.wait(30), "the waiting verify said nothing"
        assert '"verification"' not in report.read_text()  # nothing recorded while it waits
    finally:
        os.close(build)
    verifier.join(120)
    assert len(results) == 1 and results[0].passed
    assert '"verification"' in report.read_text()
    assert messages == [f"waiting for another nrcgen build or verify in {out}"]
