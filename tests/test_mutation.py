"""Single-LSB mutants of the emitted code: the set, the engines, the proofs, the kills."""

from __future__ import annotations

import re
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

import nrcgen
from nrcgen.codegen import render
from nrcgen.controller.sections import discretize
from nrcgen.fixed.quantize import FixedDesign, quantize
from nrcgen.sim import native
from nrcgen.sim.engine import simulate_bittrue
from nrcgen.sim.stimulus import read_stimulus
from nrcgen.verify import mutation, vectors
from nrcgen.verify.mutation import Mutant, Op, Schedule, Term
from tests.conftest import ROOT, design_from, require_tool
from tests.source_mutants import C_LITERAL, VHDL_CODE

EXAMPLES = ("p621_nrc", "textbook_nrc")


@pytest.fixture(scope="module", params=EXAMPLES)
def fixed(request: pytest.FixtureRequest) -> FixedDesign:
    """The example built as node-per-cycle: the VHDL whose literals these tests read back
    (the shared-mac's microcode: tests/test_hardware.py)."""
    design = nrcgen.load_design(ROOT / "examples" / f"{request.param}.yaml")
    hardware = design.hardware.model_copy(update={"architecture": "node-per-cycle"})
    return quantize(discretize(design.model_copy(update={"hardware": hardware})))


# ---------------------------------------------------------------------------------------
# The emitted sources, read back independently of the context the templates print


def _signal(operand: str, signals: tuple[str, ...]) -> tuple[int, int]:
    """(signal index, delay) of a C or VHDL operand: x, s->x_zD, s_x, s_x_zD."""
    name = operand.removeprefix("s->").removeprefix("s_")
    match = re.fullmatch(r"(\w+?)_z(\d)", name)
    if match and match.group(1) in signals:
        return signals.index(match.group(1)), int(match.group(2))
    return signals.index(name), 0


def _c_literal(match: re.Match[str]) -> int:
    sign = -1 if match.group(1) else 1
    if match.group(2) is not None:
        return sign * (int(match.group(2)) << int(match.group(3)))
    return sign * int(match.group(4))


def parse_c(text: str, base: Schedule) -> Schedule:
    """The arithmetic of a generated c/NAME.c, read from its text."""
    ops = []
    for index, op in enumerate(base.ops):
        start = text.index(f"    /* {op.name} (")
        block = text[start : text.index(f"NRCGEN_OBSERVE({index},", start)]
        acc = block.index("acc = ")
        expression = block[acc : block.index(";", acc)]
        terms = []
        for match in re.finditer(C_LITERAL.pattern + r" \* ([\w>-]+)", expression):
            signal, delay = _signal(match.group(5), base.signals)
            terms.append(Term(signal, delay, _c_literal(match)))
        clamp = None
        found = re.search(r"acc = nrcgen_saturate\(acc, (.+?)\);  /\* anti-windup", block)
        if found:
            low, high = (_c_literal(m) for m in C_LITERAL.finditer(found.group(1)))
            clamp = (low, high)
        shift = re.search(r"nrcgen_round\(acc, (\d+)\)", block)
        wrap = re.search(rf"{op.name} = nrcgen_wrap\(\w+, (\d+)\)", block)
        if wrap:
            word = int(wrap.group(1))
            low, high = -(1 << (word - 1)), (1 << (word - 1)) - 1
        else:
            limits = re.search(rf"{op.name} = nrcgen_saturate\(\w+, (.+?)\);", block)
            assert limits is not None, op.name
            low, high = (_c_literal(m) for m in C_LITERAL.finditer(limits.group(1)))
        ops.append(
            Op(
                op.name,
                tuple(terms),
                clamp,
                int(shift.group(1)) if shift else 0,
                low,
                high,
                int(wrap.group(1)) if wrap else None,
            )
        )
    return replace(base, ops=tuple(ops))


def _bits_value(bits: str) -> int:
    value = int(bits, 2)
    return value - (1 << len(bits)) if bits[0] == "1" else value


def parse_vhdl(text: str, base: Schedule) -> Schedule:
    """The arithmetic of a generated vhdl/NAME.vhd (its saturation limits from the word)."""
    ops = []
    for op in base.ops:
        terms = []
        acc = re.search(rf"acc_{op.name} := (.+?);", text, re.S)
        assert acc is not None
        pattern = rf"(?:shift_left\()?resize\(K_{op.name}_(\d+) \* (\w+), \d+\)(?:, (\d+)\))?"
        for match in re.finditer(pattern, acc.group(1)):
            line = re.search(rf"constant K_{op.name}_{match.group(1)} : [^\n]*", text)
            assert line is not None
            code = VHDL_CODE.search(line.group(0))
            assert code is not None
            signal, delay = _signal(match.group(2), base.signals)
            shift = int(match.group(3) or 0)
            terms.append(Term(signal, delay, _bits_value(code.group(2)) << shift))
        clamp = None
        if f"constant CLAMP_{op.name} :" in text:
            values = []
            for name in ("NEG_CLAMP", "CLAMP"):
                found = re.search(
                    rf"constant {name}_{op.name} : .*?signed'\(\"([01]+)\"\), \d+\), (\d+)\)", text
                )
                assert found is not None
                values.append(_bits_value(found.group(1)) << int(found.group(2)))
            clamp = (values[0], values[1])
        shift = re.search(rf"nrcgen_round\(acc_{op.name}, (\d+)\)", text)
        word = re.search(rf"s_{op.name} <= nrcgen_(saturate|wrap)\(acc_{op.name}, (\d+)\)", text)
        assert word is not None
        width = int(word.group(2))
        ops.append(
            Op(
                op.name,
                tuple(terms),
                clamp,
                int(shift.group(1)) if shift else 0,
                -(1 << (width - 1)),
                (1 << (width - 1)) - 1,
                width if word.group(1) == "wrap" else None,
            )
        )
    return replace(base, ops=tuple(ops))


def test_the_schedule_is_what_the_c_and_the_vhdl_print(fixed: FixedDesign) -> None:
    base = mutation.schedule(fixed)
    files = render(fixed)
    name = fixed.design.name
    assert parse_c(files[f"c/{name}.c"], base) == base
    assert parse_vhdl(files[f"vhdl/{name}.vhd"], base) == base


def _site_edits(text: str, start: int, stop: int) -> list[str]:
    """Every integer printed in text[start:stop] (a C literal's code and shift, a rounding
    shift, a wrap width) changed by +1 and by -1: one text per change."""
    out = []
    region = text[start:stop]
    for match in C_LITERAL.finditer(region):
        sign = -1 if match.group(1) else 1
        code = int(match.group(2) or match.group(4))
        shift = int(match.group(3) or 0)
        for delta in (1, -1):
            changes = [(sign * code + delta, shift)]
            if match.group(3) is not None:
                changes.append((sign * code, shift + delta))
            for new_code, new_shift in changes:
                body = f"INT64_C({abs(new_code)})"
                if match.group(3) is not None:
                    body = f"({body} << {new_shift})"
                new = ("-" if new_code < 0 else "") + body
                a, b = start + match.start(), start + match.end()
                out.append(text[:a] + new + text[b:])
    for match in re.finditer(r"(nrcgen_round\(acc, |nrcgen_wrap\(\w+, )(\d+)\)", region):
        for delta in (1, -1):
            a, b = start + match.start(2), start + match.end(2)
            out.append(text[:a] + str(int(match.group(2)) + delta) + text[b:])
    return out


def test_the_mutants_are_every_printed_integer_of_the_c(fixed: FixedDesign) -> None:
    """Each integer of the step function's node statements, +1 and -1, read back with the
    parser above, is a mutant printed in the C; and every such mutant is one of those."""
    base = mutation.schedule(fixed)
    text = render(fixed)[f"c/{fixed.design.name}.c"]
    start = text.index(f"    /* {base.ops[0].name} (")
    stop = text.index("    /* previous samples")
    edited = {parse_c(t, base) for t in _site_edits(text, start, stop)}
    edited.discard(base)
    printed = {m.schedule for m in mutation.mutants(fixed) if "c" in m.targets}
    assert printed == edited
    # the VHDL prints the same codes, shifts and clamps; the C alone the overflow limits
    vhdl_only = {m.name for m in mutation.mutants(fixed) if m.targets == ("vhdl",)}
    assert vhdl_only == set()
    c_only = {m.kind for m in mutation.mutants(fixed) if m.targets == ("c",)}
    assert c_only <= {"saturation_low", "saturation_high", "wrap"}


def _vhdl_site_edits(text: str) -> list[str]:
    """Every design integer of the VHDL (a coefficient code, a product's or the clamp's
    left shift, the clamp's code, a rounding shift) changed by +1 and by -1."""
    out = []

    def change(start: int, stop: int, new: str) -> None:
        out.append(text[:start] + new + text[stop:])

    for match in re.finditer(
        r'constant (?:NEG_)?\w+ : signed\((\d+) downto 0\) := "([01]+)"', text
    ):
        for delta in (1, -1):
            code = _bits_value(match.group(2)) + delta
            width = max(len(match.group(2)), code.bit_length() + 1)
            bits = format(code & ((1 << width) - 1), f"0{width}b")
            change(
                match.start(),
                match.end(),
                match.group(0).replace(
                    f'{match.group(1)} downto 0) := "{match.group(2)}"',
                    f'{width - 1} downto 0) := "{bits}"',
                ),
            )
    for match in re.finditer(r"signed'\(\"([01]+)\"\)", text):
        for delta in (1, -1):
            code = _bits_value(match.group(1)) + delta
            width = max(len(match.group(1)), code.bit_length() + 1)
            change(match.start(1), match.end(1), format(code & ((1 << width) - 1), f"0{width}b"))
    pattern = (
        r"(?:resize\(K_\w+ \* \w+, \d+\)|signed'\(\"[01]+\"\), \d+\)|nrcgen_round\(acc_\w+)"
        r", (\d+)\)"
    )
    for match in re.finditer(pattern, text):
        for delta in (1, -1):
            change(match.start(1), match.end(1), str(int(match.group(1)) + delta))
    return out


def test_the_mutants_are_every_design_integer_of_the_vhdl(fixed: FixedDesign) -> None:
    """Each coefficient code, alignment and rounding shift, clamp code and shift of the
    VHDL, +1 and -1, read back, is a mutant printed in the VHDL, and each such mutant is
    one of those (its saturation limits come from the word, which sets the signal's width
    too: no mutant)."""
    base = mutation.schedule(fixed)
    text = render(fixed)[f"vhdl/{fixed.design.name}.vhd"]
    edited = {parse_vhdl(t, base) for t in _vhdl_site_edits(text)}
    edited.discard(base)
    printed = {m.schedule for m in mutation.mutants(fixed) if "vhdl" in m.targets}
    assert printed == edited


def test_each_vhdl_literal_edit_is_its_mutant(fixed: FixedDesign) -> None:
    """The VHDL edit of every mutant printed there (tests/source_mutants.py) reads back as
    that mutant's schedule: codes, alignments, clamps and rounding shifts."""
    from tests.source_mutants import edit

    base = mutation.schedule(fixed)
    files = render(fixed)
    for m in mutation.mutants(fixed):
        if "vhdl" not in m.targets:
            continue
        path, text, line = edit(files, fixed, m, "vhdl")
        assert parse_vhdl(text, base) == m.schedule, m.name
        assert text.splitlines()[line - 1] != files[path].splitlines()[line - 1], m.name
        path, text, line = edit(files, fixed, m, "c")
        assert parse_c(text, base) == m.schedule, m.name


# ---------------------------------------------------------------------------------------
# The engines


def test_the_schedule_runs_as_the_bit_true_model(fixed: FixedDesign) -> None:
    reference, measured = vectors.stimulus(fixed)
    expected = simulate_bittrue(fixed, reference, measured).command
    assert mutation.run_reference(mutation.schedule(fixed), reference, measured) == expected


def _mutant_stream(fixed: FixedDesign) -> tuple[list[int], list[int]]:
    """A cut of the stream: its start (steps), worst-case windows and random codes."""
    built = vectors.build_stimulus(fixed)
    start = {s.name: s.start for s in built.segments}["random"]
    keep = [*range(600), *range(start - 400, start + 400)]
    return [built.reference[i] for i in keep], [built.measured[i] for i in keep]


@pytest.mark.gcc
def test_the_c_kernel_equals_the_python_reference_on_every_mutant(fixed: FixedDesign) -> None:
    require_tool("cc")
    reference, measured = _mutant_stream(fixed)
    schedules = [mutation.schedule(fixed), *(m.schedule for m in mutation.mutants(fixed))]
    fast = mutation.FastBatch(schedules)
    slow = mutation.ReferenceBatch(schedules)
    half = len(reference) // 2
    got, state = fast.run(reference[:half], measured[:half])  # and on from that state
    more, _ = fast.run(reference[half:], measured[half:], state)
    want, _ = slow.run(reference, measured)
    for i, name in enumerate(["original", *(m.name for m in mutation.mutants(fixed))]):
        both = np.concatenate([got[i], more[i]])
        assert np.array_equal(both, want[i]), (name, int(np.argmax(both != want[i])))


def test_the_numpy_step_equals_the_python_reference(fixed: FixedDesign) -> None:
    """step_candidates (the search) against ReferenceBatch, one sample from states the
    stream reaches, for random inputs; and with Python ints where int64 would not hold."""
    reference, measured = _mutant_stream(fixed)
    found = mutation.mutants(fixed)
    rng = np.random.default_rng(7)
    limits = vectors.input_limits(fixed)
    refs = rng.integers(*limits["reference"], size=40, endpoint=True)
    meas = rng.integers(*limits["measured"], size=40, endpoint=True)
    base = mutation.schedule(fixed)
    huge = replace(
        base,
        ops=(replace(base.ops[0], terms=(Term(0, 0, 1 << 70), *base.ops[0].terms[1:])),)
        + base.ops[1:],
    )
    assert not mutation.fits_kernel(huge)
    for other in (found[0].schedule, found[len(found) // 2].schedule, huge):
        pair = mutation.ReferenceBatch([base, other])
        _, states = pair.run(reference[:700], measured[:700])
        values = mutation.step_candidates([base, other], states, refs, meas)
        for k in range(len(refs)):
            _, after = pair.run([int(refs[k])], [int(meas[k])], states)
            size = len(base.signals)
            assert [int(v) for v in values[k].ravel()] == [
                int(v) for v in after[:, :size].ravel()
            ], k
            assert np.array_equal(mutation.advance(states, values[k]).astype(object), after)


# ---------------------------------------------------------------------------------------
# Equivalent mutants


def test_equivalent_mutants_and_their_proofs(fixed: FixedDesign) -> None:
    """Only overflow limits beyond a proven range and one-term changes no operand code
    shows are set aside; the command's limits (it saturates) and every coefficient code of
    a node with more than one term must be killed."""
    bounds = vectors.code_bounds(fixed)
    for m in mutation.mutants(fixed):
        reason = mutation.equivalent(fixed, m, bounds)
        if m.node == "command" or m.kind in ("align", "shift") or m.kind.startswith("clamp"):
            assert reason is None, m.name
        if reason is not None and m.kind.startswith(("saturation", "wrap")):
            low, high = bounds[m.node]
            node = fixed.node(m.node)
            assert node.fmt.raw_min < low and high < node.fmt.raw_max, m.name
        if reason is not None and m.kind == "code":
            op = next(op for op in m.schedule.ops if op.name == m.node)
            assert len(op.terms) == 1, m.name


def test_the_one_term_equivalence_holds_for_every_code() -> None:
    """textbook_nrc's nrc = k ap with k = 2^23 - 1 and a 25-bit shift: k - 1 gives the same
    nrc for every |ap| in range, checked here with Python ints (round half even)."""
    fixed = quantize(discretize(nrcgen.load_design(ROOT / "examples" / "textbook_nrc.yaml")))
    m = next(m for m in mutation.mutants(fixed) if m.name == "nrc.code[0]-1")
    assert mutation.equivalent(fixed, m, vectors.code_bounds(fixed)) is not None
    op = next(op for op in mutation.schedule(fixed).ops if op.name == "nrc")
    k, shift = op.terms[0].constant, op.shift
    assert (k, shift) == ((1 << 23) - 1, 25)

    def rounded(acc: int) -> int:
        q, r = divmod(acc, 1 << shift)
        half = 1 << (shift - 1)
        return q + (r > half or (r == half and q % 2 == 1))

    low, high = vectors.code_bounds(fixed)["nrc_allpass"]
    assert all(rounded(k * x) == rounded((k - 1) * x) for x in range(low, high + 1, 7))
    for m in mutation.mutants(fixed):
        if m.name == "nrc.code[0]+1":  # the other direction shows
            assert mutation.equivalent(fixed, m, vectors.code_bounds(fixed)) is None


# ---------------------------------------------------------------------------------------
# The build's vectors kill every mutant


def _killed(fixed: FixedDesign, reference: list[int], measured: list[int]) -> dict[str, bool]:
    base = mutation.schedule(fixed)
    bounds = vectors.code_bounds(fixed)
    live = [m for m in mutation.mutants(fixed) if mutation.equivalent(fixed, m, bounds) is None]
    command, _ = mutation.batch([base, *(m.schedule for m in live)]).run(reference, measured)
    return {m.name: bool((command[i + 1] != command[0]).any()) for i, m in enumerate(live)}


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_build_vectors_kill_every_mutant(name: str) -> None:
    """Every mutant of the example's C and VHDL not proven equivalent changes the command
    on some sample of the committed vectors (generated/NAME/vectors/stimulus.txt); the
    stream without its search segments does not do that."""
    fixed = quantize(discretize(nrcgen.load_design(ROOT / "examples" / f"{name}.yaml")))
    path = ROOT / "generated" / name / "vectors" / "stimulus.txt"
    reference, measured = read_stimulus(path, fixed)
    killed = _killed(fixed, reference, measured)
    assert all(killed.values()), [m for m, k in killed.items() if not k]
    built = vectors.build_stimulus(fixed)
    assert (built.reference, built.measured) == (reference, measured)
    coverage = built.mutation
    assert coverage is not None
    assert coverage.killed == coverage.total == len(killed) and not coverage.survivors
    base = vectors.stimulus(fixed, vectors.DEFAULT_SAMPLES)
    assert not all(_killed(fixed, *base).values())  # the search's segments are needed
    for mutant, sample in coverage.first.items():  # each first difference is where it says
        schedules = [mutation.schedule(fixed)]
        schedules += [m.schedule for m in mutation.mutants(fixed) if m.name == mutant]
        command, _ = mutation.batch(schedules).run(reference[: sample + 1], measured[: sample + 1])
        assert command[0][-1] != command[1][-1] and np.array_equal(
            command[0][:-1], command[1][:-1]
        ), mutant


def test_the_search_is_the_same_without_a_compiler(monkeypatch: pytest.MonkeyPatch) -> None:
    """The vectors do not depend on the machine: with the Python reference engine (no C
    compiler) the search adds the same samples and finds the same coverage."""
    design = nrcgen.load_design(ROOT / "examples" / "textbook_nrc.yaml")
    with_c = vectors.build_stimulus(quantize(discretize(design)))
    monkeypatch.setattr(native, "available", lambda: False)
    without = vectors.build_stimulus(quantize(discretize(design)))
    assert with_c.mutation is not None and without.mutation is not None
    assert without.mutation.implementation == "reference"
    assert (without.reference, without.measured) == (with_c.reference, with_c.measured)
    assert without.segments == with_c.segments
    assert replace(with_c.mutation, implementation="reference") == without.mutation


#: A random design (tests/strategies.py) whose command saturation the stream never reaches:
#: its linear bound (9.2) only just exceeds full scale (8), and no segment of the stream is
#: that command's worst case.
UNSATURATED: dict[str, Any] = {
    "name": "rand",
    "sample_time_s": 5e-05,
    "plant": {
        "gain": 1.990609833123044,
        "modes": [
            {"freq_hz": 367.75080296144114, "zeta": 0.01353922376948214},
            {"freq_hz": 3455.544767461753, "zeta": 0.03389353200977906, "weight": 0.27497849873},
        ],
    },
    "damping": {"n": 5.255707971300253, "k": 0.25687468333426156},
    "tracking": {"kp": 0.38027181308104907, "lowpass_hz": 379.2216482732347},
    "discretization": {"method": "zoh"},
    "fixed_point": {
        "reference": {"signed": True, "word": 28, "integer": 5},
        "measured": {"signed": True, "word": 25, "integer": 3},
        "command": {"signed": True, "word": 24, "integer": 4},
        "coefficients": {"word": 29},
        "signals": {"max_word": 56},
        "rounding": "round-half-up",
        "overflow": "wrap",
        "error_budget_lsb": 2.0,
        "nrc_structure": "df1",
    },
    "accept": {"unstable_inner_loop": True},
}


def test_the_search_kills_what_the_stream_leaves() -> None:
    """The stream leaves the command's four saturation mutants alive; the search's
    segments (their prefix: the command's worst-case window) kill them, and the records
    name the segments and the first differing samples."""
    fixed = quantize(discretize(design_from(UNSATURATED)))
    base = vectors.stimulus(fixed, vectors.DEFAULT_SAMPLES)
    left = sorted(m for m, k in _killed(fixed, *base).items() if not k)
    assert left == sorted(f"command.saturation_{s}{d}1" for s in ("low", "high") for d in "+-")
    built = vectors.build_stimulus(fixed)
    coverage = built.mutation
    assert coverage is not None and coverage.killed == coverage.total
    searched = [s for s in built.segments if s.name.startswith("mutant:")]
    assert searched and searched[0].start == vectors.DEFAULT_SAMPLES
    assert all(coverage.first[name] >= searched[0].start for name in left)
    assert {s.name.split(":", 1)[1] for s in searched} <= set(left)
    assert all(_killed(fixed, built.reference, built.measured).values())


def test_mutant_names_are_unique_and_readable(fixed: FixedDesign) -> None:
    found = mutation.mutants(fixed)
    names = [m.name for m in found]
    assert len(set(names)) == len(names)
    assert all(re.fullmatch(r"\w+\.[a-z_]+(\[\d+\])?[+-]1", n) for n in names), names
    assert isinstance(found[0], Mutant)
