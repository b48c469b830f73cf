"""Random designs with 2 to 4 coefficient banks (tests/strategies.py ``banked_designs``).

For every drawn design that the bank proof accepts (refusals are counted and printed):

* the dwell proof: the bit-true engine switching banks every ``bank_dwell_samples`` on
  full-scale inputs keeps every node within its proven bound and |u_fixed - u_float|
  within ``switching_error_bound_command``;
* the certificate: every single-LSB mutant of every bank the stream says it kills differs
  from the original on a second run of all of them, bank by bank with the states passed
  on (the mutant kernels, not the search's numpy steps), and the survivors do not;
* ``c``: the generated C (gcc, strict flags) on the whole banked stream == the bit-true
  engine, every sample;
* ``vhdl[ARCH]``, ``verilog[ARCH]`` for each HDL architecture that computes the design:
  GHDL / Icarus on a cut of the stream (the head of each bank's part and every switching
  segment) == the bit-true engine on that cut.
"""

from __future__ import annotations

import os
import tempfile
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings

from nrcgen.codegen import ARCHITECTURES, render, timing
from nrcgen.design.schema import Design
from nrcgen.errors import DesignError, QuantizationError
from nrcgen.fixed.banks import fixed_design
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.sim.engine import simulate_bittrue, simulate_float
from nrcgen.verify import mutation, vectors
from nrcgen.verify.tools import verify_c, verify_verilog, verify_vhdl
from tests.conftest import design_from, require_tool
from tests.strategies import banked_designs, classify_refusal

#: Distinct accepted designs.
DESIGNS = int(os.environ.get("NRCGEN_RANDOM_BANK_DESIGNS", "5"))
#: Samples of each bank's part in the HDL cut (the switching segments come whole).
HEAD = int(os.environ.get("NRCGEN_RANDOM_BANK_HEAD", "150"))
SETTINGS = settings(
    max_examples=4 * DESIGNS,
    database=None,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
#: A banked stream longer than this (a slow integrator charged in every bank) is counted,
#: not verified here (the C and the model run the whole stream).
STREAM_CAP = int(os.environ.get("NRCGEN_RANDOM_BANK_STREAM_CAP", "40000"))
#: Mutants the search may leave alive (tests/test_random_designs.py's kinds).
SURVIVING_KINDS = ("code", "saturation_low", "saturation_high", "wrap")
COUNTS: Counter[str] = Counter()
OUTCOMES: dict[str, str] = {}
STREAMS: dict[str, tuple[Design, FixedDesign, vectors.Stimulus]] = {}
VERIFIED: set[str] = set()


def _switching_codes(fixed: FixedDesign, samples: int, seed: int) -> tuple[Any, Any, Any]:
    """Full-scale square waves and random codes, a switch to a random other bank every
    ``bank_dwell_samples`` samples."""
    rng = np.random.default_rng(seed)
    dwell = max(fixed.bank_dwell_samples, 1)
    r_fmt, y_fmt = fixed.input_formats["reference"], fixed.input_formats["measured"]
    limits = vectors.input_limits(fixed)
    (r_lo, r_hi), (y_lo, y_hi) = limits["reference"], limits["measured"]
    reference, measured, banks = [], [], []
    bank = 0
    for n in range(samples):
        if n and n % dwell == 0:
            bank = int(rng.choice([b for b in range(fixed.bank_count) if b != bank]))
        if (n // 41) % 3 == 2:
            reference.append(int(rng.integers(r_lo, r_hi + 1)))
            measured.append(int(rng.integers(y_lo, y_hi + 1)))
        else:
            high = (n // 29) % 2 == 0
            reference.append(r_hi if high else r_lo)
            measured.append(y_lo if high else y_hi)
        banks.append(bank)
    assert r_fmt.raw_min <= r_lo and y_fmt.raw_min <= y_lo
    return reference, measured, banks


def _dwell_problem(fixed: FixedDesign) -> str | None:
    reference, measured, banks = _switching_codes(fixed, 3000, 17)
    run = simulate_bittrue(fixed, reference, measured, trace=True, banks=banks)
    assert run.traces is not None
    for position, node in enumerate(fixed.nodes):
        if node.name == "command":
            continue
        bound = max(fixed.bank(b).nodes[position].range_bound for b in range(fixed.bank_count))
        peak = max(abs(int(v)) for v in run.traces[node.name]) * float(node.fmt.lsb)
        if peak > bound:
            return f"{node.name}: {peak} beyond its proven bound {bound}"
    if set(run.overflows) - {"command"}:
        return f"overflows {run.overflows}"
    floating = simulate_float(fixed, reference, measured, banks=banks).command
    lsb = float(fixed.command_format.lsb)
    error = float(np.max(np.abs(np.asarray(run.command, dtype=float) * lsb - floating)))
    if error > fixed.switching_error_bound_command:
        return f"error {error} beyond {fixed.switching_error_bound_command}"
    return None


def _runs(banks: list[int]) -> list[tuple[int, int, int]]:
    out, start = [], 0
    for n in range(1, len(banks) + 1):
        if n == len(banks) or banks[n] != banks[start]:
            out.append((start, n, banks[start]))
            start = n
    return out


def _mutation_problem(fixed: FixedDesign, built: vectors.Stimulus) -> str | None:
    """The coverage record against every mutant run again on the whole stream, bank by bank."""
    coverage = built.mutation
    assert coverage is not None and built.banks is not None
    equivalent = {name for name, _ in coverage.equivalent}
    live = [m for m in mutation.mutants(fixed) if m.name not in equivalent]
    if len(live) != coverage.total:
        return f"{len(live)} mutants not equivalent, coverage counts {coverage.total}"
    bases = mutation.schedules(fixed)
    groups = [[bases[b], *(m.schedules[b] for m in live)] for b in range(fixed.bank_count)]
    runners = mutation.batches(groups)
    states: Any = None
    commands = []
    for start, stop, bank in _runs(built.banks):
        command, states = runners[bank].run(
            built.reference[start:stop], built.measured[start:stop], states
        )
        commands.append(command)
    command = np.concatenate(commands, axis=1)
    expected = simulate_bittrue(fixed, built.reference, built.measured, banks=built.banks)
    if not np.array_equal(command[0], np.asarray(expected.command)):
        return "the mutant kernels' original differs from the bit-true engine"
    alive = {m.name for i, m in enumerate(live) if not (command[i + 1] != command[0]).any()}
    if alive != set(coverage.survivors):
        return f"survivors {sorted(alive)}, coverage says {sorted(coverage.survivors)}"
    odd = [m.name for m in live if m.name in alive and m.kind not in SURVIVING_KINDS]
    return f"mutants of a kind that always shows survive: {odd}" if odd else None


def _cut(built: vectors.Stimulus) -> list[int]:
    """The head of each bank's part and every switching segment."""
    indices: list[int] = []
    for segment in built.segments:
        if segment.name.startswith("switch:"):
            indices.extend(range(segment.start, segment.stop))
        elif segment.name.endswith(":zeros") or segment.name == "zeros":
            indices.extend(range(segment.start, min(segment.start + HEAD, len(built.banks or []))))
    return sorted(set(indices))


def _write(tmp: Path, fixed: FixedDesign, label: str) -> Path:
    build = tmp / label
    for path, text in render(fixed).items():
        (build / path).parent.mkdir(parents=True, exist_ok=True)
        (build / path).write_text(text, encoding="utf-8")
    return build


def _verify(design: Design, fixed: FixedDesign, built: vectors.Stimulus) -> None:
    """Every check of one accepted design (AssertionError on the first that fails)."""
    assert _dwell_problem(fixed) is None
    assert built.banks is not None and set(built.banks) == set(range(fixed.bank_count))
    assert _mutation_problem(fixed, built) is None
    expected = simulate_bittrue(fixed, built.reference, built.measured, banks=built.banks)
    with tempfile.TemporaryDirectory(prefix="nrcgen-random-banks-") as tmp_name:
        tmp = Path(tmp_name)
        build = _write(tmp, fixed, "c")
        stimulus = tmp / "stimulus.txt"
        stimulus.write_text(
            vectors.format_vectors(built.reference, built.measured, banks=built.banks)
        )
        result = verify_c(build, design.name, stimulus, [int(v) for v in expected.command])
        assert result.passed, result.summary() + " " + result.detail
        cut = _cut(built)
        r = [built.reference[i] for i in cut]
        y = [built.measured[i] for i in cut]
        b = [built.banks[i] for i in cut]
        codes = simulate_bittrue(fixed, r, y, banks=b).command
        (tmp / "cut.txt").write_text(vectors.format_vectors(r, y, banks=b))
        (tmp / "expected.txt").write_text(vectors.format_expected(codes))
        for architecture in ARCHITECTURES:
            hardware = design.hardware.model_copy(update={"architecture": architecture})
            arch = replace(fixed, design=fixed.design.model_copy(update={"hardware": hardware}))
            try:
                render(arch)
                timing(arch)
            except QuantizationError:
                COUNTS[f"{architecture}: not computed"] += 1
                continue
            hdl = _write(tmp, arch, architecture)
            for language, verify, tool in (
                ("vhdl", verify_vhdl, "ghdl"),
                ("verilog", verify_verilog, "iverilog"),
            ):
                require_tool(tool)
                result = verify(hdl, design.name, tmp / "cut.txt", tmp / "expected.txt", len(r))
                assert result.passed, f"{language}[{architecture}] {result.detail}"
                COUNTS[f"{language}[{architecture}] verified"] += 1


def _outcome(data: dict[str, Any]) -> str | None:
    """ "accepted", or why the design is not verified here (counted), computed once per
    design: hypothesis replays a failing draw, and its outcome must not change."""
    try:
        design = design_from(data)
    except DesignError as exc:
        return f"invalid: {str(exc)[:50]}"
    key = design.model_dump_json()
    if key in OUTCOMES:
        return OUTCOMES[key]
    try:
        fixed = fixed_design(design.model_copy(update={"targets": ("c", "vhdl", "verilog")}))
        render(fixed)
        built = vectors.build_stimulus(fixed)
    except QuantizationError as exc:
        outcome = classify_refusal(str(exc).split(": ", 1)[-1])
    except DesignError as exc:  # an integrator the vectors cannot charge in time
        outcome = f"vectors: {str(exc).split(':', 1)[0]}"
    else:
        if len(built.reference) > STREAM_CAP:
            outcome = "stream longer than STREAM_CAP"
        else:
            outcome = "accepted"
            STREAMS[key] = (design, fixed, built)
    OUTCOMES[key] = outcome
    return outcome


@given(banked_designs())
@SETTINGS
def test_random_banked_designs(data: dict[str, Any]) -> None:
    require_tool("cc")
    try:
        key = design_from(data).model_dump_json()
    except DesignError:
        key = ""
    # enough designs verified: the rest are not drawn out (each costs a bank proof and a
    # stream), a replay of a verified one is
    assume(key in VERIFIED or len(VERIFIED) < DESIGNS)
    outcome = _outcome(data)
    if outcome != "accepted":
        COUNTS[outcome or "?"] += 1
        assume(False)
        return
    if key not in VERIFIED:
        VERIFIED.add(key)
        COUNTS["accepted"] += 1
    _verify(*STREAMS[key])


def test_random_banked_designs_were_verified() -> None:
    """Runs after the property (file order): enough designs were accepted and printed."""
    print(dict(COUNTS))
    if os.environ.get("NRCGEN_RANDOM_BANK_DESIGNS") == "0":
        pytest.skip("NRCGEN_RANDOM_BANK_DESIGNS=0")
    assert COUNTS["accepted"] >= DESIGNS
