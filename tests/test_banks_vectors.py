"""The test vectors of a design with coefficient banks (issue 17): every bank's stream and
mutant search, the switching segments, and the certificate's power: every single-LSB
mutant of every bank's coefficients and clamps is killed, checked by running each one
again on the reference engine, bank by bank."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

from nrcgen.controller.sections import discretize
from nrcgen.fixed.banks import fixed_design, shared_nodes
from nrcgen.fixed.quantize import FixedDesign, quantize
from nrcgen.sim.engine import simulate_bittrue, simulate_float
from nrcgen.verify import mutation, vectors
from tests.conftest import design_from, example_dict

#: The textbook loop with a bank that changes the PI (and its anti-windup clamp) and one
#: that changes the NRC: banked codes in three nodes and a banked clamp.
BANKS = [
    {"name": "soft", "tracking": {"kp": 0.5, "integrator_limit": 1.5}},
    {"name": "n4", "damping": {"n": 4.0}},
]
STRUCTURED = ("zeros", "steps", "chirp", "full_scale", "worst_case", "random", "small", "quiet")


@pytest.fixture(scope="module")
def fixed() -> FixedDesign:
    return fixed_design(design_from(example_dict("textbook_nrc") | {"banks": BANKS}))


@pytest.fixture(scope="module")
def built(fixed: FixedDesign) -> vectors.Stimulus:
    return vectors.build_stimulus(fixed)


def _alone(fixed: FixedDesign, bank: int) -> FixedDesign:
    """Bank ``bank`` as a design without banks (the common formats, its codes)."""
    if bank == 0:
        return fixed.alone()
    return fixed.bank(bank)


def _runs(banks: Sequence[int]) -> list[tuple[int, int, int]]:
    """(start, stop, bank) of each run of one bank."""
    out, start = [], 0
    for bank, group in itertools.groupby(banks):
        length = len(list(group))
        out.append((start, start + length, bank))
        start += length
    return out


def _reference(
    schedules: Sequence[mutation.Schedule], built: vectors.Stimulus, stop: int
) -> list[int]:
    """Command codes of the first ``stop`` samples of a controller that runs
    ``schedules[b]`` while the stream says bank b, on the Python-int reference engine."""
    assert built.banks is not None
    engines = [mutation.ReferenceBatch([s]) for s in schedules]
    state: Any = None
    out: list[int] = []
    for start, end, bank in _runs(built.banks[:stop]):
        command, state = engines[bank].run(
            built.reference[start:end], built.measured[start:end], state
        )
        out.extend(int(v) for v in command[0])
    return out


def _segment(built: vectors.Stimulus, name: str) -> vectors.Segment:
    return next(s for s in built.segments if s.name == name)


def _switches(banks: Sequence[int], start: int, stop: int) -> list[int]:
    """The samples in [start, stop) whose bank differs from the sample before's."""
    return [n for n in range(max(start, 1), stop) if banks[n] != banks[n - 1]]


def test_every_mutant_of_every_bank_is_killed_on_the_reference_engine(
    fixed: FixedDesign, built: vectors.Stimulus
) -> None:
    coverage = built.mutation
    assert coverage is not None and built.banks is not None
    found = mutation.mutants(fixed)
    equivalent = dict(coverage.equivalent)
    assert coverage.survivors == ()
    assert coverage.killed == coverage.total == len(found) - len(equivalent)
    # the stream's own engine (the bit-true model, switching as the stream says) and the
    # reference engine on the per-bank schedules agree on the original
    base = simulate_bittrue(fixed, built.reference, built.measured, banks=built.banks).command
    assert _reference(mutation.schedules(fixed), built, len(base)) == [int(v) for v in base]
    killed_in = set()
    for m in found:
        if m.name in equivalent:
            continue
        first = coverage.first[m.name]
        command = _reference(m.schedules, built, first + 1)
        assert command[:first] == [int(v) for v in base[:first]], m.name
        assert command[first] != base[first], m.name
        killed_in.add(built.banks[first])
    assert killed_in == set(range(fixed.bank_count))  # each bank's part kills some


def test_the_mutants_are_each_banks_own_and_the_shared_ones(fixed: FixedDesign) -> None:
    found = mutation.mutants(fixed)
    bases = mutation.schedules(fixed)
    names = fixed.bank_names
    assert len({m.name for m in found}) == len(found)
    for bank in range(fixed.bank_count):
        alone = _alone(fixed, bank)
        assert bases[bank] == mutation.schedule(alone)
        # in one bank, the mutants that change it are that bank's single-LSB mutants as a
        # design of its own (the clamp aside: the banks print it at one common shift)
        own = {m.schedule for m in mutation.mutants(alone) if not m.kind.startswith("clamp")}
        seen = {
            m.in_bank(bank)
            for m in found
            if m.in_bank(bank) != bases[bank] and not m.kind.startswith("clamp")
        }
        assert seen == own
    codes = {
        name: {_alone(fixed, b).coefficients[name].raw for b in range(fixed.bank_count)}
        for name in fixed.coefficients
    }
    banked_coefficients = {name for name, values in codes.items() if len(values) > 1}
    assert banked_coefficients == {"pi_ki", "pi_kp", "nrc_alpha"}
    clamps = [_alone(fixed, b).node("pi_integrator").clamp_raw for b in range(fixed.bank_count)]
    assert len(set(clamps)) > 1
    shift = min((c & -c).bit_length() - 1 for c in clamps if c)
    for m in found:
        differs = [b for b in range(fixed.bank_count) if m.in_bank(b) != bases[b]]
        if m.bank is None:
            assert differs == list(range(fixed.bank_count)), m.name
            assert ":" not in m.name
            continue
        assert differs == [m.bank], m.name
        assert m.name.startswith(f"{names[m.bank]}:")
        assert m.kind in ("code", "clamp_low", "clamp_high"), m.name
        position = [op.name for op in bases[0].ops].index(m.node)
        before, after = bases[m.bank].ops[position], m.schedule.ops[position]
        if m.kind == "code":
            assert m.term is not None
            node = fixed.program.node(m.node)
            assert node.terms[m.term].coefficient in banked_coefficients
        else:
            assert before.clamp is not None and after.clamp is not None
            side = 0 if m.kind == "clamp_low" else 1
            assert after.clamp[side] - before.clamp[side] == m.delta << shift


def test_every_bank_runs_the_whole_stream(fixed: FixedDesign, built: vectors.Stimulus) -> None:
    assert built.banks is not None
    assert len(built.banks) == len(built.reference) == len(built.measured)
    ends = [s.start for s in built.segments[1:]] + [len(built.reference)]
    assert [s.stop for s in built.segments] == ends and built.segments[0].start == 0
    shared = shared_nodes([_alone(fixed, b) for b in range(fixed.bank_count)])
    assert shared and "pi" not in shared  # the soft bank changes the PI
    for bank, name in enumerate(fixed.bank_names):
        own = [s for s in built.segments if s.name.startswith(f"{name}:")]
        kinds = {s.name.split(":")[1] for s in own}
        start, stop = own[0].start, own[-1].stop
        assert set(built.banks[start:stop]) == {bank}
        if bank == 0:
            # the same codes as the bank's own stream of that length (without banks)
            assert kinds == set(STRUCTURED)
            alone = vectors.build_stimulus(_alone(fixed, bank), stop - start)
            assert built.reference[start:stop] == alone.reference
            assert built.measured[start:stop] == alone.measured
            assert [s.name for s in own] == [f"{name}:{s.name}" for s in alone.segments]
            continue
        # a later bank's lean part: no chirp, no worst-case window of a shared node, each
        # segment the same codes as in the bank's own stream
        assert kinds == set(STRUCTURED) - {"chirp"}
        windows = {s.name.split(":", 2)[2] for s in own if ":worst_case:" in s.name}
        assert windows and not windows & shared
        alone = vectors.build_stimulus(_alone(fixed, bank), 100_000)
        assert (
            windows
            == {s.name.split(":", 1)[1] for s in alone.segments if s.name.startswith("worst_case")}
            - shared
        )
        by_name = {s.name: s for s in alone.segments}
        for segment in own:
            kind = segment.name.split(":", 1)[1]
            if kind in ("random", "small", "quiet"):
                continue
            twin = by_name[kind]
            assert (
                built.reference[segment.start : segment.stop]
                == alone.reference[twin.start : twin.stop]
            ), segment.name
    for segment in built.segments:
        if segment.name.startswith("mutant:"):
            assert len(set(built.banks[segment.start : segment.stop])) == 1
    # a requested length: that much per bank, the switches, no search
    short = vectors.build_stimulus(fixed, 300)
    assert short.mutation is None and short.banks is not None
    switching = sum(s.stop - s.start for s in built.segments if s.name.startswith("switch:"))
    assert len(short.reference) == 300 * fixed.bank_count + switching


def test_the_switches_cover_every_ordered_pair_fast_slow_and_mid_transient(
    fixed: FixedDesign, built: vectors.Stimulus
) -> None:
    banks = built.banks
    assert banks is not None
    count = fixed.bank_count
    pairs = set(itertools.permutations(range(count), 2))
    dwell = fixed.bank_dwell_samples
    limits = vectors.input_limits(fixed)["reference"]
    for name in ("switch:steps", "switch:dwell", "switch:rapid"):
        segment = _segment(built, name)
        at = _switches(banks, segment.start, segment.stop)
        assert {(banks[n - 1], banks[n]) for n in at} == pairs, name
        gaps = [b - a for a, b in itertools.pairwise(at)]
        if name == "switch:rapid":
            assert max(gaps) <= 5 and min(gaps) == 1
        else:  # within the range proof of back-to-back switches
            assert min(gaps) >= dwell
        if name == "switch:dwell":
            assert min(gaps) == dwell and max(gaps) >= 2 * dwell
        if name == "switch:steps":
            steps = [
                n
                for n in range(segment.start, segment.stop)
                if n == segment.start or built.reference[n] != built.reference[n - 1]
            ]
            for n in at:  # a few samples into a full-scale step
                last = max(s for s in steps if s <= n)
                assert n - last <= max(vectors.SWITCH_LAGS)
                assert built.reference[n] in limits
            assert any(n - max(s for s in steps if s <= n) > 0 for n in at)
    assert _segment(built, "switch:quiet").stop == len(banks)


def test_every_node_stays_within_its_proven_range(
    fixed: FixedDesign, built: vectors.Stimulus
) -> None:
    ratios = vectors.coverage(fixed, built.reference, built.measured, built.banks)
    assert max(ratios.values()) <= 1.0
    assert ratios["error"] > 0.99  # full-scale inputs take the error to its bound
    trace = vectors.error_trace(fixed, built=built)
    runs = (built.reference, built.measured)
    assert trace["codes"] == simulate_bittrue(fixed, *runs, banks=built.banks).command
    floating = simulate_float(fixed, *runs, banks=built.banks).command
    assert list(trace["float"]) == list(floating)
    # a stream that switches differs from the one that does not
    assert trace["codes"] != simulate_bittrue(fixed, *runs).command
    # the bound across switches at least the dwell apart: at least every bank's own
    assert trace["bound"] == fixed.switching_error_bound_command
    assert trace["bound"] >= max(
        _alone(fixed, b).error_bound_command for b in range(fixed.bank_count)
    )
    # the whole stream (its rapid switches too) stays within it here
    assert float(np.max(np.abs(trace["error"]))) <= trace["bound"]


def test_the_banked_stream_is_deterministic(fixed: FixedDesign, built: vectors.Stimulus) -> None:
    assert vectors.build_stimulus(fixed) == built


@pytest.mark.parametrize("name", ["textbook_nrc", "p621_nrc"])
def test_a_design_without_banks_gets_the_same_stream_on_the_banked_path(name: str) -> None:
    fixed = quantize(discretize(design_from(example_dict(name))))
    plain = vectors.build_stimulus(fixed)
    assert fixed.bank_count == 1 and plain.mutation is not None
    assert vectors._banked_stimulus(fixed) == plain
    assert plain.banks is None and not any(s.name.startswith("nominal:") for s in plain.segments)
    assert all(":" not in mutant for mutant in plain.mutation.first)
    assert vectors._banked_stimulus(fixed, 700) == vectors.build_stimulus(fixed, 700)
