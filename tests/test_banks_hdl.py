"""Run-time coefficient banks in the HDL (issue 17, docs/hardware.md), both languages and
both architectures, against the bit-true engine with the same per-sample banks.

* VHDL (GHDL) and Verilog (Icarus), node-per-cycle and shared-mac, equal
  :func:`~nrcgen.sim.engine.simulate_bittrue` on every sample of a stimulus that switches
  banks every few samples (also right after the reference steps: mid-transient), stays in
  one bank for long stretches and comes back; two designs: the textbook NRC with three
  banks that change its terms and its integrator clamp (every bank's clamp is reached), and
  p621 with the four banks of BANKS.md (a power of two: no index check);
* an index >= N on the ``bank`` port (N = 3 is no power of two) keeps the bank before it:
  the engine runs that one;
* the shared-mac schedule of a banked design (its :class:`ScheduleModel`, edge by edge)
  equals the engine; its latency and issue edges are those of the same datapath with one
  bank (the coefficient ROM is read with the microcode word), and so are the testbenches'
  and :func:`~nrcgen.codegen.computation_delay_s`;
* a one-code change of a banked constant (one bank's clamp) in the VHDL fails the vectors;
* the ``bank`` port is max(1, ceil(log2 N)) bits, the top levels pass it on (GHDL
  elaborates the VHDL one, Icarus compiles the Verilog one); a design without banks has
  no bank port;
* yosys synth_xilinx still maps the banked shared-mac to at most 4 DSP48E1.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import random
import re
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from nrcgen.codegen import ARCHITECTURES, computation_delay_s, render, timing
from nrcgen.codegen._arithmetic import arithmetic
from nrcgen.codegen._mac import (
    BIG,
    ONE,
    _constant_parts,
    bank_chunks,
    build_schedule,
    code_chunks,
    run_schedule,
)
from nrcgen.codegen.vhdl import bank_bits, bit_string
from nrcgen.fixed.banks import fixed_design
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.sim.engine import simulate_bittrue
from nrcgen.verify.synth import synth_xilinx
from nrcgen.verify.tools import verify_verilog, verify_vhdl
from nrcgen.verify.vectors import format_expected, format_vectors
from tests.conftest import design_from, example_dict, first_difference, require_tool

CLOCK_HZ = 40.0e6
#: textbook_nrc's banks: the PI's gains and the integrator clamp (soft), the NRC (firm)
TEXTBOOK_BANKS = [
    {"name": "soft", "tracking": {"kp": 0.4, "integrator_limit": 0.2}},
    {"name": "firm", "damping": {"n": 4.0}, "tracking": {"integrator_limit": 0.6}},
]
P621_BANKS = [
    {"name": "n4", "damping": {"n": 4.0}},
    {"name": "n6", "damping": {"n": 6.0}},
    {"name": "n10", "damping": {"n": 10.0}},
]
SAMPLES = {"textbook": 400, "p621": 200}


def _data(name: str, banks: list[dict[str, Any]], architecture: str) -> dict[str, Any]:
    data = copy.deepcopy(example_dict(name))
    data["banks"] = banks
    data["hardware"] = {"architecture": architecture, "clock_hz": CLOCK_HZ}
    data.pop("vhdl", None)
    return data


def _as_architecture(fixed: FixedDesign, architecture: str) -> FixedDesign:
    """The same quantized design built as ``architecture`` (quantizing p621's banks takes
    seconds)."""
    hardware = fixed.design.hardware.model_copy(update={"architecture": architecture})
    return dataclasses.replace(fixed, design=fixed.design.model_copy(update={"hardware": hardware}))


@pytest.fixture(scope="module")
def textbook() -> dict[str, FixedDesign]:
    out = {}
    for architecture in ARCHITECTURES:
        data = _data("textbook_nrc", TEXTBOOK_BANKS, architecture)
        data["tracking"]["integrator_limit"] = 0.4
        out[architecture] = fixed_design(design_from(data))
    return out


@pytest.fixture(scope="module")
def p621() -> dict[str, FixedDesign]:
    fixed = fixed_design(design_from(_data("p621_nrc", P621_BANKS, "shared-mac")))
    return {architecture: _as_architecture(fixed, architecture) for architecture in ARCHITECTURES}


def _stimulus(fixed: FixedDesign, n: int, seed: int = 1) -> tuple[Any, Any, Any, Any]:
    """(reference, measured, banks the engine runs, banks on the HDL's port).

    Reference steps of 3/4 full scale every 80 samples (the integrator reaches its
    clamp), measured a sine with noise. Banks: a switch to another bank every 3 samples for
    the first 3/10, one bank for a long stretch, a switch every 5 samples, the last bank for
    a long stretch, then every 3 samples again. During the first stretch the port carries
    the index N every fourth sample when N is no power of two (the bank stays)."""
    rng = np.random.default_rng(seed)
    rf, yf = fixed.fmt("reference"), fixed.fmt("measured")
    k = np.arange(n)
    reference = np.where((k // 80) % 2 == 0, rf.raw_max * 3 // 4, -(rf.raw_max * 3 // 4))
    noise = max(1, yf.raw_max // 500)
    sine = (yf.raw_max * 0.3 * np.sin(k / 7.0)).astype(np.int64)
    measured = sine + rng.integers(-noise, noise, n)
    count = fixed.bank_count
    edges = [0, 3 * n // 10, 5 * n // 10, 7 * n // 10, 9 * n // 10, n]
    banks = np.zeros(n, dtype=np.int64)
    current = 0
    for segment, (start, stop) in enumerate(zip(edges, edges[1:], strict=False)):
        every = {0: 3, 1: None, 2: 5, 3: None, 4: 3}[segment]
        if every is None:
            current = 1 if segment == 1 else count - 1
            banks[start:stop] = current
            continue
        for at in range(start, stop, every):
            current = int(rng.choice([b for b in range(count) if b != current]))
            banks[at : at + every] = current
    port = banks.copy()
    if count & (count - 1):  # not a power of two: the port can carry N
        port[edges[1] + 1 : edges[2] : 4] = count  # after the switch to the stretch's bank
    return reference, measured, banks, port


def _write(tmp: Path, fixed: FixedDesign, n: int) -> tuple[Path, Path, Path, list[int]]:
    """The design's HDL files and the vectors (the port's banks in the stimulus file)."""
    build = tmp / timing(fixed).architecture
    for path, text in render(fixed).items():
        target = build / path
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
    reference, measured, banks, port = _stimulus(fixed, n)
    expected = [int(c) for c in simulate_bittrue(fixed, reference, measured, banks=banks).command]
    stimulus = build / "stimulus.txt"
    stimulus.write_text(format_vectors(reference, measured, banks=port), encoding="utf-8")
    expected_file = build / "expected.txt"
    expected_file.write_text(format_expected(expected), encoding="utf-8")
    return build, stimulus, expected_file, expected


@pytest.mark.parametrize("language", [pytest.param("vhdl", marks=pytest.mark.ghdl), "verilog"])
@pytest.mark.parametrize("architecture", ARCHITECTURES)
@pytest.mark.parametrize("design", ["textbook", "p621"])
def test_banked_hdl_is_bit_exact(
    tmp_path: Path, request: pytest.FixtureRequest, design: str, architecture: str, language: str
) -> None:
    fixed = request.getfixturevalue(design)[architecture]
    assert timing(fixed).architecture == architecture
    require_tool("ghdl" if language == "vhdl" else "iverilog")
    n = SAMPLES[design]
    build, stimulus, expected_file, expected = _write(tmp_path, fixed, n)
    verify = verify_vhdl if language == "vhdl" else verify_verilog
    result = verify(build, fixed.design.name, stimulus, expected_file, n)
    assert result.passed, result.summary() + " " + result.detail
    assert result.samples == len(expected) == n


@pytest.mark.parametrize("design", ["textbook", "p621"])
def test_the_stimulus_exercises_the_banks(request: pytest.FixtureRequest, design: str) -> None:
    """The vectors switch often and the banks change the command; with the textbook's,
    every bank's own clamp is reached while it runs, and the port carries index N."""
    fixed = request.getfixturevalue(design)["node-per-cycle"]
    n = SAMPLES[design]
    reference, measured, banks, port = _stimulus(fixed, n)
    assert set(banks) == set(range(fixed.bank_count))
    assert np.count_nonzero(np.diff(banks)) > n // 10
    banked = simulate_bittrue(fixed, reference, measured, trace=True, banks=banks)
    nominal = simulate_bittrue(fixed, reference, measured).command
    assert np.count_nonzero(np.asarray(banked.command) != np.asarray(nominal)) > n // 4
    if design != "textbook":
        assert np.array_equal(port, banks)
        return
    assert fixed.bank_count == 3 and np.count_nonzero(port == 3) > 10
    assert np.array_equal(port[port != 3], banks[port != 3])
    (node,) = [node for node in arithmetic(fixed).nodes if node.clamp_banked]
    values = np.abs(np.asarray(banked.traces[node.name]))  # type: ignore[index]
    for bank, clamp in enumerate(node.clamps):
        assert np.count_nonzero((values == clamp) & (banks == bank)) > 0, (bank, clamp)
        assert values[banks == bank].max() <= clamp


@pytest.mark.parametrize("design", ["textbook", "p621"])
def test_shared_mac_schedule_with_banks(request: pytest.FixtureRequest, design: str) -> None:
    fixed = request.getfixturevalue(design)["shared-mac"]
    schedule = build_schedule(fixed, CLOCK_HZ)
    reference, measured, banks, port = _stimulus(fixed, 600, seed=2)
    want = simulate_bittrue(fixed, reference, measured, banks=banks).command
    got = run_schedule(schedule, list(reference), list(measured), list(port))
    problem = first_difference("command", got, want)
    assert problem is None, problem
    # the coefficients per bank in their ROM, none in the microcode
    assert "coef" not in schedule.fields
    assert len(schedule.coefficients) == fixed.bank_count
    assert all(len(table) == len(schedule.words) for table in schedule.coefficients)
    # one bank on the same datapath: the same operations at the same edges
    alone = build_schedule(dataclasses.replace(fixed, banks=(), bank_names=()), CLOCK_HZ)
    assert "coef" in alone.fields and alone.coefficients == ()
    assert [op.edge for op in schedule.ops] == [op.edge for op in alone.ops]
    assert [op.coef for op in schedule.ops] == [op.coef for op in alone.ops]
    assert schedule.latency == alone.latency == timing(fixed).latency_cycles
    assert computation_delay_s(fixed) == pytest.approx(alone.latency / CLOCK_HZ, rel=1e-12)
    files = render(fixed)
    name = fixed.design.name
    assert f"localparam LATENCY = {alone.latency};" in files[f"verilog/tb_{name}.v"]
    assert f"constant LATENCY : natural := {alone.latency};" in files[f"vhdl/tb_{name}.vhd"]


@pytest.mark.ghdl
def test_a_changed_banked_constant_fails_the_vectors(
    tmp_path: Path, textbook: dict[str, FixedDesign]
) -> None:
    """One code more in bank 1's clamp of the node-per-cycle VHDL: GHDL names a mismatch
    on the vectors the unchanged VHDL passes."""
    require_tool("ghdl")
    fixed = textbook["node-per-cycle"]
    n = SAMPLES["textbook"]
    build, stimulus, expected_file, _ = _write(tmp_path, fixed, n)
    assert verify_vhdl(build, fixed.design.name, stimulus, expected_file, n).passed
    (node,) = [node for node in arithmetic(fixed).nodes if node.clamp_banked]
    bits = max(abs(code).bit_length() + 1 for code in node.clamp_codes)
    code = node.clamp_codes[1]
    source = build / "vhdl" / f"{fixed.design.name}.vhd"
    text = source.read_text(encoding="utf-8")
    line = re.compile(
        rf"signed'\(\"{bit_string(code, bits)}\"\), {node.acc_bits}\), {node.clamp_shift}\),"
        rf"  -- {node.clamps[1]}: bank 1 soft\n"
    )
    assert len(line.findall(text)) == 1
    changed = line.sub(
        lambda m: m.group(0).replace(bit_string(code, bits), bit_string(code + 1, bits)), text
    )
    source.write_text(changed, encoding="utf-8")
    result = verify_vhdl(build, fixed.design.name, stimulus, expected_file, n)
    assert not result.passed
    assert result.first_mismatch is not None, result.detail


@pytest.mark.parametrize("count", range(1, 18))
def test_bank_port_width(count: int) -> None:
    assert bank_bits(count) == max(1, math.ceil(math.log2(count)))


@pytest.mark.ghdl
def test_ports_and_top_levels(tmp_path: Path, textbook: dict[str, FixedDesign]) -> None:
    """The bank port (2 bits for 3 banks) on the core and the top levels, which pass it
    on: GHDL elaborates the VHDL top, Icarus compiles the Verilog one."""
    ghdl, iverilog = require_tool("ghdl"), require_tool("iverilog")
    for architecture, fixed in textbook.items():
        files = render(fixed)
        name = fixed.design.name
        assert "    bank      : in  unsigned(1 downto 0);" in files[f"vhdl/{name}.vhd"]
        assert "  input  wire [1:0] bank," in files[f"verilog/{name}.v"]
        assert (
            "    bank             : in  std_logic_vector(1 downto 0);"
            in files[f"vhdl/{name}_top.vhd"]
        )
        assert "bank => core_bank" in files[f"vhdl/{name}_top.vhd"]
        assert "  input  wire [1:0] bank," in files[f"verilog/{name}_top.v"]
        assert ".bank(bank)," in files[f"verilog/{name}_top.v"]
        build = tmp_path / architecture
        for path, text in files.items():
            (build / path).parent.mkdir(parents=True, exist_ok=True)
            (build / path).write_text(text, encoding="utf-8")
        vhdl = [str(build / "vhdl" / f"{name}.vhd"), str(build / "vhdl" / f"{name}_top.vhd")]
        for cmd in (
            [ghdl, "-a", "--std=08", f"--workdir={build}", *vhdl],
            [ghdl, "-e", "--std=08", f"--workdir={build}", f"{name}_top"],
        ):
            done = subprocess.run(cmd, capture_output=True, text=True, check=False, cwd=build)
            assert done.returncode == 0, done.stdout + done.stderr
        verilog = [str(build / "verilog" / f"{name}_top.v"), str(build / "verilog" / f"{name}.v")]
        done = subprocess.run(
            [iverilog, "-g2005", "-Wall", "-o", str(build / "top"), *verilog],
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 0 and not done.stderr, done.stderr
    # without banks: no port, nothing of it
    plain = design_from(_data("textbook_nrc", [], "shared-mac"))
    for path, text in render(fixed_design(plain)).items():
        if path.startswith(("vhdl/", "verilog/")):
            assert not re.search(r"\bbank\b", text, re.IGNORECASE), path


def test_yosys_synthesizes_a_banked_shared_mac(
    tmp_path: Path, textbook: dict[str, FixedDesign]
) -> None:
    require_tool("yosys")
    fixed = textbook["shared-mac"]
    source = tmp_path / f"{fixed.design.name}.v"
    source.write_text(render(fixed)[f"verilog/{fixed.design.name}.v"], encoding="utf-8")
    counts = synth_xilinx([source], fixed.design.name)
    assert 1 <= counts.dsp48e1 <= 4
    assert counts.lut > 0 and counts.ff > 0


def test_wide_codes_split_alike_in_every_bank() -> None:
    """Every bank's code, wide or not, is the sum of its chunks at the same shifts; a low
    chunk is 24 unsigned bits, the top one 25 signed; a chunk zero in every bank is left
    out; one bank splits as :func:`code_chunks` does."""
    rng = random.Random(3)
    for _ in range(300):
        widths = [rng.randint(2, 64) for _ in range(rng.randint(1, 4))]
        codes = tuple(rng.randrange(-(1 << (w - 1)), 1 << (w - 1)) for w in widths)
        chunks = bank_chunks(codes)
        for bank, code in enumerate(codes):
            assert sum(chunk[bank] << shift for chunk, shift in chunks) == code
        assert all(any(chunk) for chunk, _ in chunks) or not any(codes)
        if len(chunks) > 1 or chunks[0][1] > 0:
            for chunk, shift in chunks[:-1]:
                assert all(0 <= c < 1 << 24 for c in chunk) and shift % 24 == 0
            assert all(-(1 << 24) <= c < 1 << 24 for c in chunks[-1][0])
        for code in codes:
            alone = code_chunks(code)
            assert sum(c << s for c, s in alone) == code


def test_clamp_constants_alike_in_every_bank() -> None:
    """The clamp's constant products: the same constant words in every bank, each bank's
    coefficients summing to its value."""
    rng = random.Random(4)
    for _ in range(300):
        width = rng.randint(2, 75)  # the split's top coefficient: 42 bits
        big = rng.random() < 0.3  # multiples of 2^33 (the C x 2^33 case)
        values = tuple(
            rng.randrange(-(1 << 41), 1 << 41) << 33
            if big
            else rng.randrange(-(1 << (width - 1)), 1 << (width - 1))
            for _ in range(rng.randint(1, 4))
        )
        parts = _constant_parts(values, 0, 1, "node")
        constant = {0: ONE, 1: BIG}
        for bank, value in enumerate(values):
            assert sum(coefs[bank] * constant[word] for coefs, word in parts) == value
        assert all(-(1 << 41) <= c < 1 << 41 for coefs, _ in parts for c in coefs)
