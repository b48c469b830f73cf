"""Property-based verification on random valid designs (tests/strategies.py).

For every drawn design that quantize accepts, on the test stream of
:func:`nrcgen.verify.vectors.stimulus` (steps, chirp, full scale, per-node worst-case windows,
random and small codes):

* ``model``: |u_fixed - u_float| <= ``error_bound_command`` on every sample, no node ever
  exceeds its proven range (``trace=True``), no internal node overflows or saturates;
* ``c``: the generated C (gcc, strict flags) == the bit-true Python engine, every sample;
* ``vhdl[ARCH]``, ``verilog[ARCH]`` for every HDL architecture (shared-mac,
  node-per-cycle): the design rendered with ``hardware.architecture: ARCH`` and
  ``targets: [c, vhdl, verilog]``, its GHDL / Icarus testbench run == the bit-true Python
  engine on every sample of its cut of the stream, at the latency the testbench checks;
  a design the architecture cannot compute (the shared-mac schedule refuses it, or its
  latency exceeds the cycle budget at 40 MHz) is counted and printed, not verified;
* and with ``model``: the C loop kernels of :mod:`nrcgen.sim.native` == the Python loops
  (every node of the stream; positions, ADC codes, commands and events in closed loop);
  the stream's single-LSB mutant coverage (:mod:`nrcgen.verify.mutation`) is what a run of every
  mutant on it gives, only mutants of SURVIVING_KINDS survive, and over all designs at
  least MIN_KILLED of the mutants are killed.

The targets draw the same designs (derandomized, one inner test function), and share
one model run per design (cached). Designs refused by quantize/render (budget, node or
accumulator too wide) are ``assume``d away and counted; the counts are printed.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings

from nrcgen.codegen import ARCHITECTURES, render, timing
from nrcgen.controller.sections import discretize
from nrcgen.errors import NrcgenError, QuantizationError
from nrcgen.fixed.quantize import FixedDesign, quantize
from nrcgen.sim import closedloop, native
from nrcgen.sim.engine import simulate_bittrue, simulate_float
from nrcgen.verify import mutation, vectors
from nrcgen.verify.mutation import MutationCoverage
from nrcgen.verify.tools import TargetResult, verify_c, verify_verilog, verify_vhdl
from tests.conftest import design_from, first_difference, require_tool
from tests.strategies import classify_refusal, designs

#: Distinct accepted designs per target (and per HDL architecture).
DESIGNS = int(os.environ.get("NRCGEN_RANDOM_DESIGNS", "40"))
#: Samples per design for the HDL simulators: a cut of the full stream with its steps, the
#: end of the worst-case windows, random and small codes (cut_indices). Here (2 cores) GHDL
#: takes about 0.3 ms per sample of node-per-cycle, Icarus 0.4 ms of shared-mac.
SAMPLES = int(os.environ.get("NRCGEN_RANDOM_SAMPLES", "3000"))
#: The shared-mac VHDL's cut: GHDL takes 2-7 ms per sample there (20-50 clocks of numeric_std
#: arithmetic per sample), so 3000 samples would take 5 minutes for 40 designs. The same
#: cut_indices at 1000 samples (zeros and the first steps, the last worst-case windows,
#: random codes, the tail with the quiet part and the mutant segments) kills 94 % of the
#: single-LSB mutants the whole stream kills (3000: 98 %; 30 random designs); the
#: shared-mac Verilog, printed from the same schedule, runs the SAMPLES cut.
SHARED_MAC_VHDL_SAMPLES = int(os.environ.get("NRCGEN_RANDOM_SHARED_MAC_VHDL_SAMPLES", "1000"))
#: The HDL targets: every language in every architecture.
HDL_TARGETS = tuple(f"{lang}[{arch}]" for lang in ("vhdl", "verilog") for arch in ARCHITECTURES)
#: The model and the C run the whole default stream (every worst-case window) up to this.
FULL_CAP = int(os.environ.get("NRCGEN_RANDOM_FULL_CAP", "8000"))
#: A clamped integrator that needs more samples than this at full scale to go from clamp to
#: clamp makes nrcgen.verify.vectors' worst-case windows slow (seconds at 20000, a stall and > 1 GB
#: at 500000): such designs are skipped and counted.
MAX_CHARGE = 50000
#: Different draws can give the same design (e.g. the simplest ones hypothesis tries first):
#: each is verified once, and the run stops counting at DESIGNS distinct designs.
SETTINGS = settings(
    max_examples=2 * DESIGNS,
    database=None,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)


@dataclass
class ModelRun:
    """One accepted design: its quantization, the test stream and the model's answers."""

    fixed: FixedDesign
    files: dict[str, str]
    reference: list[int]
    measured: list[int]
    expected: list[int]
    cut: tuple[list[int], list[int], list[int]]  # the HDL stream: reference, measured, codes
    error_ratio: float  # max |u_fixed - u_float| / error_bound_command
    range_ratios: dict[str, float]  # per node: max |value| / range_bound
    clamped: frozenset[str]  # clamped integrator states (they reach the clamp by design)
    internal_overflows: dict[str, int]
    worst_case_complete: bool  # every worst-case window fits in the stream
    finer_nodes: tuple[str, ...]  # rounded nodes whose LSB is finer than their accumulator's
    kernel_problem: str | None = None  # the C loop kernels against the Python reference
    mutation: MutationCoverage | None = None  # the single-LSB mutants the stream kills
    mutation_problem: str | None = None  # the coverage record against a run of the mutants
    #: the shorter cut of the shared-mac VHDL (SHARED_MAC_VHDL_SAMPLES)
    short_cut: tuple[list[int], list[int], list[int]] = ([], [], [])


#: Closed-loop samples compared between the C loop kernels and the Python loop per design.
LOOP_SAMPLES = 1500


def _first_difference(name: str, got: Any, want: Any) -> str | None:
    return first_difference(name, got, want, ("kernel", "Python"))


def kernel_problem(
    fixed: FixedDesign, reference: list[int], measured: list[int], bittrue: Any
) -> str | None:
    """The observed C kernel (commands, events, every node) on the stream, and the closed
    loop (bit-true and float: positions, ADC codes, commands, events) on a sine, against
    the Python engines; None when all agree (or no compiler, or the kernel does not apply)."""
    if not native.loop_possible(fixed, len(reference)):
        return None
    run = native.kernel_bittrue_loop(fixed, reference, measured, trace=True)
    problem = _first_difference("kernel command", run.command, bittrue.command)
    if problem:
        return problem
    events = {k: v for k, v in run.events.items() if v}
    if events != bittrue.overflows:
        return f"kernel events {events} != reference {bittrue.overflows}"
    assert run.trace is not None
    for column, name in enumerate(bittrue.traces):
        problem = _first_difference(f"kernel {name}", run.trace[:, column], bittrue.traces[name])
        if problem:
            return problem
    t = fixed.design.sample_time_s
    amplitude = 0.5 * float(fixed.input_formats["reference"].max_value)
    sine = closedloop.reference_signal(f"sine:{0.02 / t:g}:{amplitude!r}", LOOP_SAMPLES * t, t)
    for engine in ("bittrue", "float"):
        try:
            slow = closedloop.simulate_closed_loop(fixed, sine, engine, implementation="reference")
        except (OverflowError, ValueError, NrcgenError):
            continue  # the loop diverges (a design need not be stable in closed loop)
        fast = closedloop.simulate_closed_loop(fixed, sine, engine, implementation="fast")
        for name in ("position", "measured_codes", "command"):
            problem = _first_difference(
                f"closed loop {engine} {name}", getattr(fast, name), getattr(slow, name)
            )
            if problem:
                return problem
        if fast.events != slow.events:
            return f"closed loop {engine} events {fast.events} != {slow.events}"
    return None


#: Of all mutants of the random designs, at least this share is killed by their vectors.
MIN_KILLED = 0.95
#: Mutants the search may leave alive (a one-code change of a 37-bit coefficient behind a
#: 12-bit command, a wrap width the node only nearly needs); a changed shift, alignment or
#: clamp always shows.
SURVIVING_KINDS = ("code", "saturation_low", "saturation_high", "wrap")


def mutation_problem(fixed: FixedDesign, built: vectors.Stimulus) -> str | None:
    """The stream's coverage record against every mutant run on the whole stream (the
    batch engine, not the search's): the killed ones differ, the survivors do not, and
    only kinds of SURVIVING_KINDS survive."""
    coverage = built.mutation
    if coverage is None:
        return "no mutation coverage for a design the generated code supports"
    equivalent = {name for name, _ in coverage.equivalent}
    live = [m for m in mutation.mutants(fixed) if m.name not in equivalent]
    if len(live) != coverage.total:
        return f"{len(live)} mutants not equivalent, coverage counts {coverage.total}"
    schedules = [mutation.schedule(fixed), *(m.schedule for m in live)]
    command, _ = mutation.batch(schedules).run(built.reference, built.measured)
    alive = {m.name for i, m in enumerate(live) if not (command[i + 1] != command[0]).any()}
    if alive != set(coverage.survivors):
        return f"survivors {sorted(alive)}, coverage says {sorted(coverage.survivors)}"
    odd = [m.name for m in live if m.name in alive and m.kind not in SURVIVING_KINDS]
    return f"mutants of a kind that always shows survive: {odd}" if odd else None


def cut_indices(built: vectors.Stimulus, samples: int = SAMPLES) -> list[int]:
    """About ``samples`` sample indices of the stream, in order: the first 1000 (zeros,
    steps), the last 1000 before ``random`` (worst-case windows), 600 random, the last 400
    (small codes, quiet)."""
    total = len(built.reference)
    if total <= samples:
        return list(range(total))
    start = {seg.name: seg.start for seg in built.segments}
    random_start = start.get("random", total)
    head = samples // 3  # 1000 of 3000
    random_n = samples // 5  # 600
    tail = samples - 2 * head - random_n  # 400
    ranges = [
        (0, head),
        (random_start - head, random_start),
        (random_start, random_start + random_n),
        (total - tail, total),
    ]
    keep = sorted({i for low, high in ranges for i in range(max(low, 0), min(high, total))})
    return keep


def model_run(data: dict[str, Any]) -> ModelRun | str:
    """Quantize, render and run both engines; a refusal returns its short reason."""
    try:
        fixed = quantize(discretize(design_from(data)))
        files = render(fixed)
    except QuantizationError as exc:
        return classify_refusal(str(exc))
    if vectors._integrator_charge(vectors._integrators(fixed)) > MAX_CHARGE:
        return f"skipped: integrator charge > {MAX_CHARGE} samples"
    built = vectors.build_stimulus(fixed, None)
    coverage, problem = built.mutation, mutation_problem(fixed, built)
    if len(built.reference) > FULL_CAP:
        segments = [
            vectors.Segment(seg.name, seg.start, min(seg.stop, FULL_CAP))
            for seg in built.segments
            if seg.start < FULL_CAP
        ]
        built = vectors.Stimulus(built.reference[:FULL_CAP], built.measured[:FULL_CAP], segments)
    reference, measured = built.reference, built.measured
    bittrue = simulate_bittrue(fixed, reference, measured, trace=True)
    floating = simulate_float(fixed, reference, measured)
    lsb = float(fixed.command_format.lsb)
    error = np.abs(np.asarray(bittrue.command, dtype=float) * lsb - floating.command)
    assert bittrue.traces is not None
    ranges = {}
    for node in fixed.nodes:
        peak = max(abs(int(v)) for v in bittrue.traces[node.name]) * float(node.fmt.lsb)
        ranges[node.name] = peak / node.range_bound if node.range_bound > 0 else float(peak > 0)

    def cut(samples: int) -> tuple[list[int], list[int], list[int]]:
        keep = cut_indices(built, samples)
        cut_r = [reference[i] for i in keep]
        cut_y = [measured[i] for i in keep]
        return cut_r, cut_y, list(simulate_bittrue(fixed, cut_r, cut_y).command)

    windows = {s.name for s in built.segments if s.name.startswith("worst_case:")}
    wanted = {f"worst_case:{n}" for n in vectors.worst_case_nodes(fixed)}
    return ModelRun(
        fixed=fixed,
        files=files,
        reference=reference,
        measured=measured,
        expected=list(bittrue.command),
        cut=cut(SAMPLES),
        short_cut=cut(SHARED_MAC_VHDL_SAMPLES),
        error_ratio=float(np.max(error)) / fixed.error_bound_command,
        range_ratios=ranges,
        clamped=frozenset(n.name for n in fixed.nodes if n.clamp_raw is not None),
        internal_overflows={k: v for k, v in bittrue.overflows.items() if k != "command"},
        worst_case_complete=wanted <= windows,
        finer_nodes=tuple(
            n.name for n in fixed.nodes if n.rounded and n.accumulator_frac < n.fmt.frac
        ),
        kernel_problem=kernel_problem(fixed, reference, measured, bittrue),
        mutation=coverage,
        mutation_problem=problem,
    )


@dataclass(frozen=True)
class HardwareRun:
    """One accepted design rendered in one HDL architecture."""

    architecture: str
    files: dict[str, str]
    latency_cycles: int
    cycles_per_sample: int


def hardware_data(data: dict[str, Any], architecture: str) -> dict[str, Any]:
    """The drawn design with ``hardware.architecture`` and every target set (the clock: the
    default 40 MHz)."""
    return data | {"hardware": {"architecture": architecture}, "targets": ["c", "vhdl", "verilog"]}


def hardware_run(data: dict[str, Any], architecture: str) -> HardwareRun | str:
    """The design in ``architecture``; a refusal returns its short reason."""
    try:
        fixed = quantize(discretize(design_from(hardware_data(data, architecture))))
        files = render(fixed)
    except QuantizationError as exc:
        return classify_refusal(str(exc))
    clocked = timing(fixed)
    assert clocked.architecture == architecture
    return HardwareRun(architecture, files, clocked.latency_cycles, clocked.cycles_per_sample)


def write_sources(
    run: ModelRun,
    root: Path,
    reference: list[int],
    measured: list[int],
    expected: list[int],
    files: dict[str, str] | None = None,
) -> tuple[Path, Path]:
    """Generated files (``files``, default the run's) and vectors in ``root``: (stimulus,
    expected file)."""
    for relative, text in (run.files if files is None else files).items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    stimulus = root / "stimulus.txt"
    stimulus.write_text(vectors.format_vectors(reference, measured))
    expected_file = root / "expected.txt"
    expected_file.write_text(vectors.format_expected(expected))
    return stimulus, expected_file


def hdl_stream(target: str) -> str:
    """Which cut of the stream an HDL target runs: ``cut`` or ``short_cut``."""
    return "short_cut" if target == "vhdl[shared-mac]" else "cut"


def run_target(run: ModelRun, target: str, hardware: HardwareRun | None = None) -> TargetResult:
    """Verify one target of a run against the bit-true model: ``c``, ``vhdl`` (the run's
    files: the design's default architecture), or ``vhdl[ARCH]`` / ``verilog[ARCH]`` with
    the files of ``hardware`` (that architecture)."""
    name = run.fixed.design.name
    with tempfile.TemporaryDirectory(prefix="nrcgen-random-") as tmp:
        root = Path(tmp)
        if target == "c":
            stimulus, _ = write_sources(run, root, run.reference, run.measured, run.expected)
            return verify_c(root, name, stimulus, run.expected)
        if target == "vhdl":
            stimulus, expected_file = write_sources(run, root, *run.cut)
            return verify_vhdl(root, name, stimulus, expected_file, len(run.cut[2]))
        language, architecture = target.rstrip("]").split("[")
        assert hardware is not None and hardware.architecture == architecture, target
        stream = getattr(run, hdl_stream(target))
        stimulus, expected_file = write_sources(run, root, *stream, files=hardware.files)
        verify = verify_vhdl if language == "vhdl" else verify_verilog
        return verify(root, name, stimulus, expected_file, len(stream[2]))


def model_problems(run: ModelRun) -> list[str]:
    """What the model run breaks of the properties (empty: all hold)."""
    problems = []
    if not run.error_ratio <= 1.0:
        problems.append(f"|u_fixed - u_float| = {run.error_ratio:.6g} x the proven bound")
    for node, ratio in run.range_ratios.items():
        if not ratio <= 1.0:
            problems.append(f"node {node}: peak = {ratio:.6g} x its proven range")
    if run.internal_overflows:
        problems.append(f"internal overflow/saturation events {run.internal_overflows}")
    if run.kernel_problem:
        problems.append(run.kernel_problem)
    if run.mutation_problem:
        problems.append(run.mutation_problem)
    return problems


# ---------------------------------------------------------------------------------------

_CACHE: dict[str, ModelRun | str] = {}
_HARDWARE_CACHE: dict[tuple[str, str], HardwareRun | str] = {}


def _cached_run(data: dict[str, Any]) -> ModelRun | str:
    key = json.dumps(data, sort_keys=True)
    if key not in _CACHE:
        _CACHE[key] = model_run(data)
    return _CACHE[key]


def _cached_hardware(data: dict[str, Any], architecture: str) -> HardwareRun | str:
    """The design in ``architecture`` (its VHDL and Verilog targets share one render)."""
    key = (json.dumps(data, sort_keys=True), architecture)
    if key not in _HARDWARE_CACHE:
        _HARDWARE_CACHE[key] = hardware_run(data, architecture)
    return _HARDWARE_CACHE[key]


@dataclass
class Tally:
    designs: set[str] = field(default_factory=set)
    samples: int = 0
    refusals: dict[str, str] = field(default_factory=dict)  # design key -> reason
    #: designs the C accepts but the target's architecture refuses: design key -> reason
    architecture_refusals: dict[str, str] = field(default_factory=dict)
    latencies: list[tuple[int, int]] = field(default_factory=list)  # (cycles, budget)
    error_ratio: float = 0.0
    range_ratio: float = 0.0  # largest over nodes other than clamped integrator states
    range_node: str = ""
    worst_case_complete: int = 0
    known_issue: set[str] = field(default_factory=set)  # designs skipped: KNOWN_ISSUE
    kernels: int = 0  # designs whose C loop kernels were compared with the Python loops
    mutants: int = 0  # single-LSB mutants the vectors must kill (equivalent ones left out)
    killed: int = 0
    equivalent: int = 0

    def summary(self, target: str) -> str:
        refused = Counter(self.refusals.values())
        text = (
            f"random designs [{target}]: {len(self.designs)} designs, {self.samples} samples "
            f"verified; {sum(refused.values())} refused "
            f"({', '.join(f'{k}: {v}' for k, v in sorted(refused.items())) or 'none'})"
        )
        if target in HDL_TARGETS:
            refused = Counter(self.architecture_refusals.values())
            text += (
                f"; the architecture refused {sum(refused.values())} designs the C accepts "
                f"({', '.join(f'{k}: {v}' for k, v in sorted(refused.items())) or 'none'})"
            )
            if self.latencies:
                cycles = [c for c, _ in self.latencies]
                share = max(c / budget for c, budget in self.latencies)
                text += (
                    f"; latency {min(cycles)}..{max(cycles)} cycles, at most "
                    f"{100 * share:.1f} % of the sample period"
                )
        if self.known_issue:
            text += f"; {len(self.known_issue)} with a {KNOWN_ISSUE}"
        if target == "model":
            text += (
                f"; max error/bound {self.error_ratio:.4f}, max range ratio "
                f"{self.range_ratio:.9f} ({self.range_node}); all worst-case windows in "
                f"{self.worst_case_complete}/{len(self.designs)} streams; C loop kernels "
                f"== Python loops (open loop every node, closed loop {LOOP_SAMPLES} samples) "
                f"on {self.kernels}; single-LSB mutants killed by the vectors: {self.killed} "
                f"of {self.mutants} ({self.equivalent} more proven equivalent)"
            )
        return text


#: Found by this test: a rounded node whose format has more fraction bits than its
#: accumulator (a short coefficient feeding a node that a fine command LSB needs fine) has
#: shift < 0. The model shifts left exactly (fixedpoint.shift_round); the C and VHDL
#: templates dropped the left shift. Fixed (the shift is folded in): such designs are
#: verified like the rest and counted, so a run shows the case is exercised; the
#: regression test below pins one.
KNOWN_ISSUE = "rounded node finer than its accumulator (fixed: the shift is folded in)"
KNOWN_ISSUE_DESIGN: dict[str, Any] = {
    "name": "rand",
    "sample_time_s": 2e-05,
    "plant": {"gain": 0.4838798015447046, "modes": [{"freq_hz": 100.0, "zeta": 0.005}]},
    "damping": {"n": 1.0, "k": 0.6199886811606945},
    "tracking": {"kp": 1.0},
    "fixed_point": {
        "reference": {"signed": True, "word": 19, "integer": 5},
        "measured": {"signed": True, "word": 20, "integer": 5},
        "command": {"signed": True, "word": 31, "integer": 1},
        "coefficients": {"word": 12},
        "rounding": "truncate",
        "error_budget_lsb": 1.5,
    },
}

TARGETS = [
    pytest.param("model", id="model"),
    pytest.param("c", id="c", marks=pytest.mark.gcc),
    *(
        pytest.param(t, id=t, marks=[pytest.mark.ghdl] if t.startswith("vhdl") else [])
        for t in HDL_TARGETS
    ),
]


@pytest.mark.slow
@pytest.mark.parametrize("target", TARGETS)
def test_random_designs(target: str, capsys: pytest.CaptureFixture[str]) -> None:
    """Python model == C == VHDL == Verilog in every architecture, error within the bound,
    nodes within their ranges."""
    if target == "c":
        require_tool("cc")
    if target.startswith("vhdl"):
        require_tool("ghdl")
    if target.startswith("verilog"):
        require_tool("iverilog")
    tally = Tally()

    @SETTINGS
    @given(designs())
    def check(data: dict[str, Any]) -> None:
        key = json.dumps(data, sort_keys=True)
        if key in tally.designs or len(tally.designs) >= DESIGNS:
            return  # verified already, or enough distinct designs
        run = _cached_run(data)
        if isinstance(run, str):
            tally.refusals[key] = run
            assume(False)
            return
        if target == "model":
            problems = model_problems(run)
            assert not problems, f"{problems} for {data}"
            if run.error_ratio > tally.error_ratio:
                tally.error_ratio = run.error_ratio
            free = {k: v for k, v in run.range_ratios.items() if k not in run.clamped}
            node, ratio = max(free.items(), key=lambda kv: kv[1])
            if ratio > tally.range_ratio:
                tally.range_ratio, tally.range_node = ratio, node
            tally.worst_case_complete += run.worst_case_complete
            tally.kernels += native.loop_possible(run.fixed, len(run.reference))
            assert run.mutation is not None
            tally.mutants += run.mutation.total
            tally.killed += run.mutation.killed
            tally.equivalent += len(run.mutation.equivalent)
        elif target == "c":
            if run.finer_nodes:  # the case the regression test below pins: counted
                tally.known_issue.add(key)
            result = run_target(run, target)
            assert result.passed, f"{result.summary()} ({result.detail}) for {data}"
        else:
            hardware = _cached_hardware(data, target.rstrip("]").split("[")[1])
            if isinstance(hardware, str):
                tally.architecture_refusals[key] = hardware
                assume(False)
                return
            if run.finer_nodes:
                tally.known_issue.add(key)
            result = run_target(run, target, hardware)
            assert result.passed, f"{result.summary()} ({result.detail}) for {data}"
            assert result.samples == len(getattr(run, hdl_stream(target))[2])
            tally.latencies.append((hardware.latency_cycles, hardware.cycles_per_sample))
        tally.designs.add(key)
        if target in HDL_TARGETS:
            tally.samples += len(getattr(run, hdl_stream(target))[0])
        else:
            tally.samples += len(run.expected)

    check()
    with capsys.disabled():
        print(f"\n{tally.summary(target)}")
    assert len(tally.designs) == DESIGNS
    if target == "model":  # the few that survive are the hard kinds above, never many
        assert tally.killed >= MIN_KILLED * tally.mutants, tally.summary(target)


@pytest.mark.gcc
def test_rounded_node_finer_than_its_accumulator() -> None:
    """Regression (found by hypothesis): pi = kp e has 25 fraction bits in its accumulator
    but 33 in its format; the model shifts left exactly, so must the generated code."""
    require_tool("cc")
    run = model_run(KNOWN_ISSUE_DESIGN)
    assert isinstance(run, ModelRun)
    assert run.finer_nodes == ("pi",)
    result = run_target(run, "c")
    assert result.passed, result.summary()
