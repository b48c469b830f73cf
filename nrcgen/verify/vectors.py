"""Test vectors: the stimulus the generated C and VHDL are checked against, bit for bit.

:func:`stimulus` builds one deterministic stream of raw input codes (reference, measured)
that drives every node of the quantized controller: the reset state, steps, a chirp,
full-scale square waves (command saturation, integrator clamps), one worst-case window per
node (its proven range bound), full-range random codes and small codes near zero (rounding
ties, limit cycles). The segments run back to back without resets, as the generated code
runs them. The default stream then ends with the segments a search adds until every
single-LSB mutant of the emitted code (:mod:`nrcgen.verify.mutation`) gives a different command
on some sample (:func:`_kill_mutants`): the vectors tell apart every one-code change of a
coefficient, clamp, limit or shift that any input can show, and the stream records which
ones it does (:class:`~nrcgen.verify.mutation.MutationCoverage`). :func:`coverage` measures how
close each node gets to its proven bound; :func:`format_vectors` / :func:`format_expected`
write ``vectors/stimulus.txt`` and ``vectors/expected.txt`` (the formats ``nrcgen
simulate`` reads and writes).

A design with coefficient banks (issue 17) gets that stream once per bank, each with the
mutant search of every bank's mutants in that bank, then segments that switch banks
(:func:`_banked_stimulus`); :attr:`Stimulus.banks` holds the bank of every sample.

Determinism: the same codes on every run and machine. Random segments use numpy's
``default_rng`` with constant seeds (integer draws only); the chirp's phase is an exact
integer accumulator and its sine a fixed polynomial in Python floats (IEEE operations,
correctly rounded everywhere; no libm, no BLAS); the impulse responses behind the
worst-case windows are computed from the schedule in pure Python in a fixed order; the
mutant search runs the candidates in numpy integers (the same with or without a C
compiler) and decides by integer comparisons; the banks' switching order is a fixed walk
and the rapid switches' amplitude an integer decision of the bit-true engine.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np

from nrcgen.controller.program import INPUTS, OUTPUT
from nrcgen.errors import DesignError, QuantizationError
from nrcgen.fixed.banks import shared_nodes
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.sim.engine import BitTrueStepper, bank_switches, simulate_bittrue, simulate_float
from nrcgen.verify import mutation
from nrcgen.verify.mutation import MutationCoverage

#: Default stream length: segments 1-5 have design-dependent lengths, 6-7 fill the rest.
DEFAULT_SAMPLES = 6000
MIN_FILL = 1024
ZEROS = 16
STEP_HOLD = 96
#: Step levels as fractions of full scale (1 = raw_max, -1 = raw_min), ending at zero.
STEP_LEVELS = (0.125, -0.125, 0.25, -0.25, 0.5, -0.5, 1.0, -1.0, 0.0)
#: The crude plant of the step segment: measured = lag(gain * reference[n - delay]).
STEP_DELAY = 5
STEP_GAIN = (7, 8)  # 7/8
STEP_LAG_SHIFT = 3  # y += (target - y) / 2^3
CHIRP_SAMPLES = 1200
CHIRP_TOP = (9, 20)  # 0.45 fs
CHIRP_AMPLITUDE = 0.5  # of full scale
CHIRP_NOISE = 1.0 / 1024  # measured noise, of full scale
FULL_SCALE_HALF_PERIODS = (16, 4, 1)
FULL_SCALE_BLOCK = 64
WINDOW_DECAY = 1e-6  # worst-case window: the impulse response decays to this of its peak
WINDOW_MIN = 16
WINDOW_MAX = 400
CHARGE_MARGIN = 8
#: Most samples of the full-scale hold that moves an integrator clamp to clamp: the
#: stream's cost grows with it (about 10 s and 250 MB of build at this length).
MAX_CHARGE = 1 << 16
SMALL_CODES = 4  # small random codes in [-4, 4] LSB
QUIET = 64  # zeros at the end: zero-input limit cycles and the state left behind
RANDOM_SHARE = (3, 5)  # of the fill after the structured segments: random, the rest small
SEEDS = {
    "chirp_noise": 20240601,
    "random": 20240602,
    "small": 20240603,
    "steer": 20240604,
    "switch": 20240605,
    "rapid": 20240606,
}
#: The mutation search (:func:`_kill_mutants`): the steered samples one mutant may take in
#: each pass (every survivor is tried briefly first), the steered samples of all mutants
#: (this bounds the search's time), the samples it may add to the stream, and the
#: candidate inputs per steered sample.
STEER_PASSES = (32, 256)
STEER_STEPS = 4096
ADDED_MAX = 4096
RANDOM_CANDIDATES = 96
HOLD_CANDIDATES = 16
DRIVE_LEVELS = 4


class Segment(NamedTuple):
    """One named part of the stream: samples ``start <= n < stop``."""

    name: str
    start: int
    stop: int


@dataclass(frozen=True)
class Stimulus:
    """The stream of raw input codes and its segments (in order, contiguous); for the
    default stream, the single-LSB mutants it kills (:func:`_kill_mutants`; with banks,
    every bank's)."""

    reference: list[int]
    measured: list[int]
    segments: list[Segment]
    mutation: MutationCoverage | None = None
    #: The coefficient bank of every sample (None: a design without banks, bank 0).
    banks: list[int] | None = None


def stimulus(fixed: FixedDesign, samples: int | None = None) -> tuple[list[int], list[int]]:
    """(reference, measured) raw codes of the test stream (see :func:`build_stimulus`)."""
    built = build_stimulus(fixed, samples)
    return built.reference, built.measured


def stimulus_segments(fixed: FixedDesign, samples: int | None = None) -> list[Segment]:
    """The named segments (name, start, stop) of :func:`stimulus` for the same arguments."""
    return build_stimulus(fixed, samples).segments


def build_stimulus(fixed: FixedDesign, samples: int | None = None) -> Stimulus:
    """The test stream: codes within the input formats, the same on every run.

    Segments, in order: ``zeros``, ``steps``, ``chirp``, ``full_scale``, one
    ``worst_case:<node>`` per node (every node but the command and clamped integrators),
    ``random``, ``small``, ``quiet``. Segments up to the worst-case windows have lengths
    fixed by the design; ``random``, ``small`` and ``quiet`` fill the stream up to
    ``samples``. The default is :data:`DEFAULT_SAMPLES`, or more if the structured
    segments leave less than :data:`MIN_FILL` samples to fill (slow integrators, narrow
    ``input_bounds``). A request shorter than the structured segments truncates the stream
    (later segments are cut or dropped).

    The default stream (``samples`` None) then gets one ``mutant:<name>`` segment per
    mutant the stream left alive and the search killed (:func:`_kill_mutants`), and its
    :class:`~nrcgen.verify.mutation.MutationCoverage`; a stream of a requested length has
    neither.

    A build makes the stream once and passes it on (:func:`error_trace`, the report's
    mutation coverage); the worst-case windows and the mutant search share one
    :class:`_WindowModel`. A design with coefficient banks: :func:`_banked_stimulus`.
    """
    if samples is not None and samples < 0:
        raise ValueError(f"samples must be >= 0, not {samples}")
    if fixed.bank_count > 1:
        return _banked_stimulus(fixed, samples)
    model = _window_model(fixed)
    reference: list[int] = []
    measured: list[int] = []
    segments: list[Segment] = []
    for name, r, y in _structured(fixed, model, samples):
        segments.append(Segment(name, len(reference), len(reference) + len(r)))
        reference.extend(r)
        measured.extend(y)
    if samples is not None:
        return Stimulus(reference, measured, segments)
    added, found = _kill_mutants(fixed, reference, measured, model)
    for name, r, y in added:
        segments.append(Segment(name, len(reference), len(reference) + len(r)))
        reference.extend(r)
        measured.extend(y)
    return Stimulus(reference, measured, segments, found)


def _structured(
    fixed: FixedDesign,
    model: _WindowModel,
    samples: int | None,
    shared: frozenset[str] | None = None,
) -> list[tuple[str, list[int], list[int]]]:
    """The segments of :func:`build_stimulus` before the mutant search (``samples`` as
    its), cut to the stream's length: (name, reference, measured) of each that is left.

    ``shared``: a later coefficient bank's part (:func:`_banked_stimulus`), the nodes no
    switch touches (:func:`nrcgen.fixed.banks.shared_nodes`): their worst-case windows
    were run in bank 0 with the same codes and are left out, so is the chirp, and the fill
    is :data:`MIN_FILL` (the mutant search adds what a bank's own mutants still need)."""
    parts: list[tuple[str, list[int], list[int]]] = [("zeros", [0] * ZEROS, [0] * ZEROS)]
    parts.append(("steps", *_steps(fixed)))
    if shared is None:
        parts.append(("chirp", *_chirp(fixed, CHIRP_SAMPLES)))
    parts.append(("full_scale", *_full_scale(fixed, model)))
    parts.extend(
        part
        for part in _worst_case(fixed, model)
        if shared is None or part[0].split(":", 1)[1] not in shared
    )
    structured = sum(len(r) for _, r, _ in parts)
    if samples is None and shared is not None:
        total = structured + MIN_FILL
    elif samples is None:
        total = max(DEFAULT_SAMPLES, structured + MIN_FILL)
    else:
        total = int(samples)
    fill = max(total - structured, 0)
    rest = max(fill - QUIET, 0)
    n_random = rest * RANDOM_SHARE[0] // RANDOM_SHARE[1]
    n_small = rest - n_random
    n_quiet = fill - n_random - n_small
    parts.append(("random", *_uniform(fixed, n_random, None, SEEDS["random"])))
    parts.append(("small", *_uniform(fixed, n_small, SMALL_CODES, SEEDS["small"])))
    parts.append(("quiet", [0] * n_quiet, [0] * n_quiet))
    out = []
    length = 0
    for name, r, y in parts:
        take = min(len(r), total - length)
        if take <= 0:
            continue
        out.append((name, r[:take], y[:take]))
        length += take
    return out


# ---------------------------------------------------------------------------------------
# Coefficient banks


def _bank_designs(fixed: FixedDesign) -> list[FixedDesign]:
    """Every coefficient bank as a design of its own (bank 0 first, none with banks): the
    common formats, the bank's codes, clamps and bounds after a switch."""
    if fixed.bank_count == 1:
        return [fixed]
    return [fixed.alone(), *fixed.banks]


class _Stream:
    """A stream as it is put together: codes, the bank of every sample, the segments."""

    def __init__(self) -> None:
        self.reference: list[int] = []
        self.measured: list[int] = []
        self.banks: list[int] = []
        self.segments: list[Segment] = []

    def add(self, name: str, banks: Sequence[int], r: Sequence[int], y: Sequence[int]) -> None:
        start = len(self.reference)
        self.segments.append(Segment(name, start, start + len(r)))
        self.reference.extend(r)
        self.measured.extend(y)
        self.banks.extend(banks)


def _banked_stimulus(fixed: FixedDesign, samples: int | None = None) -> Stimulus:
    """:func:`build_stimulus` of a design with coefficient banks (issue 17).

    First each bank in turn (bank 0 first) runs the whole stream of a design without banks
    (:func:`_structured`, segments ``<bank>:steps`` ...; ``samples`` is the length of each
    bank's part; without it, banks 1.. run a lean part: no chirp, no worst-case window of a
    node no switch touches, the shortest fill) and the mutant search in that bank
    (segments ``mutant:<name>``), starting
    from the state the stream leaves: every mutant of every bank's coefficients and clamps
    (:func:`nrcgen.verify.mutation.mutants`) runs along. A mutant of one bank's table entry
    is the original until that bank's part starts, so its search there starts from the
    original's state; a shared integer's mutant that survives one bank's search is tried
    again in the next. Then the switches (:func:`_switching`): ``switch:steps`` (each
    ordered pair of banks, switched a few samples into a full-scale step response),
    ``switch:dwell`` (full-range random inputs, each ordered pair, dwells alternating
    between the shortest the range proof covers and a long one), ``switch:rapid`` (every
    ordered pair with 1, 2, 3, 5 samples between switches) and ``switch:quiet``.

    Without banks (one bank) this is :func:`build_stimulus`'s stream: the same codes,
    segments and mutation coverage, no bank indices (``banks`` None); the tests check it.
    """
    designs = _bank_designs(fixed)
    models = [_window_model(design) for design in designs]
    count = len(designs)
    names = fixed.bank_labels
    search = None if samples is not None else _Search.of(fixed, models)
    shared = shared_nodes(list(designs)) if count > 1 and samples is None else None
    stream = _Stream()
    for bank, (design, model) in enumerate(zip(designs, models, strict=True)):
        start = len(stream.reference)
        for name, r, y in _structured(design, model, samples, shared if bank else None):
            stream.add(f"{names[bank]}:{name}" if count > 1 else name, [bank] * len(r), r, y)
        if search is not None:
            search.run(bank, stream.reference[start:], stream.measured[start:])
            for name, r, y in search.steer(bank, design, model):
                stream.add(name, [bank] * len(r), r, y)
    if count > 1:
        for name, banks, r, y in _switching(fixed, stream):
            stream.add(name, banks, r, y)
            if search is not None:
                search.run_banks(banks, r, y)
    return Stimulus(
        stream.reference,
        stream.measured,
        stream.segments,
        None if search is None else search.coverage(),
        stream.banks if count > 1 else None,
    )


#: Samples between a full-scale step and the switch of ``switch:steps`` (cycled).
SWITCH_LAGS = (0, 1, 2, 3, 5, 8, 13, 21)
#: Samples between switches of ``switch:rapid``: one walk through every pair each.
SWITCH_RAPID = (1, 2, 3, 5)
#: ``switch:rapid``'s amplitude is full scale / 2^k for the first k of these that keeps
#: every node within its proven range (the proof covers only switches at least the dwell
#: apart), else the last.
RAPID_LEVELS = 12


def _pair_walk(count: int, start: int = 0) -> list[int]:
    """Banks in an order that switches once between every ordered pair (a, b), a != b,
    from ``start`` back to it (an Euler circuit of the complete directed graph: every bank
    is entered and left count - 1 times); ``[start]`` for one bank. Deterministic."""
    unused = {a: [b for b in range(count) if b != a] for a in range(count)}
    stack, walk = [start], []
    while stack:  # Hierholzer's algorithm
        top = stack[-1]
        if unused[top]:
            stack.append(unused[top].pop(0))
        else:
            walk.append(stack.pop())
    return walk[::-1]


def _switching(
    fixed: FixedDesign, stream: _Stream
) -> list[tuple[str, list[int], list[int], list[int]]]:
    """The switching segments of :func:`_banked_stimulus` after ``stream`` (name, bank of
    every sample, reference, measured).

    ``switch:steps`` and ``switch:dwell`` switch at least :attr:`bank_dwell_samples` apart,
    within the range proof of back-to-back switches; ``switch:rapid`` switches faster, at
    the largest amplitude that keeps every node within its proven range (run on the
    bit-true engine from the state ``stream`` leaves).
    """
    limits = input_limits(fixed)
    dwell = max(fixed.bank_dwell_samples, 1)
    count = fixed.bank_count
    parts = []
    walk = _pair_walk(count, stream.banks[-1] if stream.banks else 0)
    hold = max(STEP_HOLD, dwell + max(SWITCH_LAGS))  # so that switches stay a dwell apart
    reference: list[int] = []
    banks: list[int] = []
    for i, (before, after) in enumerate(zip(walk[:-1], walk[1:], strict=True)):
        lag = SWITCH_LAGS[i % len(SWITCH_LAGS)]
        reference.extend([_code(1 if i % 2 == 0 else -1, limits["reference"])] * hold)
        banks.extend([before] * lag + [after] * (hold - lag))
    parts.append(("switch:steps", banks, reference, _crude_plant(reference, limits["measured"])))

    walk = _pair_walk(count, walk[-1])
    long = 2 * max(dwell, STEP_HOLD)
    banks = [bank for i, bank in enumerate(walk) for _ in range(long if i % 2 else dwell)]
    parts.append(("switch:dwell", banks, *_uniform(fixed, len(banks), None, SEEDS["switch"])))

    walk = _pair_walk(count, walk[-1])
    banks = [bank for every in SWITCH_RAPID for bank in walk[:-1] for _ in range(every)]
    quiet = [walk[-1]] * QUIET
    stepper = _stepper(fixed, stream, parts)
    bounds = mutation.code_bounds(fixed)
    top = max(max(-low, high) for low, high in limits.values())
    for level in range(RAPID_LEVELS):
        r, y = _uniform(fixed, len(banks), max(top >> level, 1), SEEDS["rapid"])
        if _within(copy.deepcopy(stepper), bounds, banks + quiet, r + [0] * QUIET, y + [0] * QUIET):
            break
    parts.append(("switch:rapid", banks, r, y))
    parts.append(("switch:quiet", quiet, [0] * QUIET, [0] * QUIET))
    return parts


def _stepper(
    fixed: FixedDesign,
    stream: _Stream,
    parts: Sequence[tuple[str, list[int], list[int], list[int]]],
) -> BitTrueStepper:
    """The bit-true engine after ``stream`` and then ``parts``."""
    stepper = BitTrueStepper(fixed)
    banks = [*stream.banks, *(b for part in parts for b in part[1])]
    reference = [*stream.reference, *(v for part in parts for v in part[2])]
    measured = [*stream.measured, *(v for part in parts for v in part[3])]
    switches = dict(bank_switches(banks))
    for n, (r, y) in enumerate(zip(reference, measured, strict=True)):
        if n in switches:
            stepper.select(switches[n])
        stepper.step(r, y, False)
    return stepper


def _within(
    stepper: BitTrueStepper,
    bounds: dict[str, tuple[int, int]],
    banks: Sequence[int],
    reference: Sequence[int],
    measured: Sequence[int],
) -> bool:
    """Every node of ``stepper`` stays within ``bounds`` (codes) on these samples."""
    nodes = [(i, bounds[name]) for i, name in enumerate(stepper.names) if name not in INPUTS]
    for bank, r, y in zip(banks, reference, measured, strict=True):
        if bank != stepper.bank:
            stepper.select(bank)
        stepper.step(r, y, False)
        values = stepper.values
        if any(not low <= values[i] <= high for i, (low, high) in nodes):
            return False
    return True


# ---------------------------------------------------------------------------------------
# Segments


def input_limits(fixed: FixedDesign) -> dict[str, tuple[int, int]]:
    """Per input, the (lowest, highest) code the stimulus uses: "full scale" below.

    The format's raw_min / raw_max, narrowed to ``fixed_point.input_bounds`` when given:
    the proven node ranges hold only for inputs within those bounds.
    """
    out = {}
    for name in INPUTS:
        fmt = fixed.input_formats[name]
        top = math.floor(fixed.input_bounds[name] / fmt.lsb)  # exact: the LSB is a power of two
        out[name] = (max(fmt.raw_min, -top), min(fmt.raw_max, top))
    return out


def _level(fraction: float, limits: tuple[int, int]) -> int:
    """A fraction of full scale as a code: 1 is the highest code, -1 the lowest."""
    low, high = limits
    return int(round(fraction * (high if fraction >= 0 else -low)))


def _code(sign: int, limits: tuple[int, int]) -> int:
    """Full scale with a sign: the highest code, the lowest or 0."""
    return limits[1] if sign > 0 else limits[0] if sign < 0 else 0


def _steps(fixed: FixedDesign) -> tuple[list[int], list[int]]:
    """Reference steps; measured a delayed, scaled, first-order-lagged copy (integers).

    The crude plant keeps the error moderate after each transient, as in a closed loop.
    """
    limits = input_limits(fixed)
    reference = [_level(f, limits["reference"]) for f in STEP_LEVELS for _ in range(STEP_HOLD)]
    return reference, _crude_plant(reference, limits["measured"])


def _crude_plant(reference: Sequence[int], limits: tuple[int, int]) -> list[int]:
    """measured = lag(gain * reference[n - delay]) from rest, within the measured limits."""
    y_min, y_max = limits
    measured = []
    y = 0
    for n in range(len(reference)):
        delayed = reference[n - STEP_DELAY] if n >= STEP_DELAY else 0
        target = delayed * STEP_GAIN[0] // STEP_GAIN[1]
        y += (target - y) >> STEP_LAG_SHIFT  # floor: exact and platform-independent
        measured.append(min(max(y, y_min), y_max))
    return measured


#: (-1)^k / (2k + 1)! for k = 8..1: sin x = x (1 + sum_k c_k x^(2k)).
_SIN_TAYLOR = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(8, 0, -1))


def _sin_cycles(t: float) -> float:
    """sin(2 pi t) by symmetry reduction and a degree-17 Taylor polynomial (error < 1e-13).

    Only IEEE +, -, *: the same result on every platform (libm's sin may differ by an ulp).
    """
    t -= math.floor(t)
    if t >= 0.5:
        t -= 1.0
    if t > 0.25:
        t = 0.5 - t
    elif t < -0.25:
        t = -0.5 - t
    x = 2.0 * math.pi * t
    x2 = x * x
    acc = 0.0
    for coefficient in _SIN_TAYLOR:  # Horner, highest order first
        acc = (acc + coefficient) * x2
    return x * (1.0 + acc)


def chirp_octaves(samples: int, sample_time_s: float) -> int:
    """Octaves of the sweep below 0.45 fs: the lowest still holds about a cycle, >= ~1 Hz.

    An octave of ``samples / m`` samples starting at f_lo = 0.45 fs / 2^m holds
    f_lo * samples / (m fs) cycles: m is the largest with at least one.
    """
    top = CHIRP_TOP[0] / CHIRP_TOP[1]
    fs = 1.0 / sample_time_s
    m = 1
    while (m + 1) * 2 ** (m + 1) <= top * samples and top * fs / 2 ** (m + 1) >= 1.0:
        m += 1
    return m


def _chirp(fixed: FixedDesign, samples: int) -> tuple[list[int], list[int]]:
    """Log-like sweep up to 0.45 fs on the reference; small noise on measured.

    Each octave is a linear sweep f_lo 2^i -> f_lo 2^(i+1) over the same number of samples,
    so the sweep is logarithmic overall and its phase is an exact integer accumulator
    (frequencies are rational in fs): no drift, no platform dependence.
    """
    limits = input_limits(fixed)
    octaves = chirp_octaves(samples, fixed.design.sample_time_s)
    per = max(samples // octaves, 1)
    # f/fs = (9/20) 2^(i - m) (1 + j/per): phase in units of 1/(20 2^m per) cycles.
    den = CHIRP_TOP[1] * 2**octaves * per
    amplitude = _level(CHIRP_AMPLITUDE, limits["reference"])
    reference = []
    phase = 0
    for n in range(samples):
        i = min(n // per, octaves - 1)
        j = min(n - i * per, per)  # a remainder of samples % octaves holds the top frequency
        reference.append(int(round(amplitude * _sin_cycles(phase / den))))
        phase = (phase + CHIRP_TOP[0] * 2**i * (per + j)) % den
    noise = max(_level(CHIRP_NOISE, limits["measured"]), 1)
    rng = np.random.default_rng(SEEDS["chirp_noise"])
    measured = [int(v) for v in rng.integers(-noise, noise + 1, samples, dtype=np.int64)]
    return reference, measured


@dataclass(frozen=True)
class _Integrator:
    """A clamped integrator as the worst-case windows see it (value units)."""

    name: str
    limit: float
    rates: tuple[float, ...]  # increment per sample per unit of each input (INPUTS order)
    step: float  # the increment under full-scale inputs that add: sum |rate| * bound

    @property
    def charge(self) -> int:
        """Samples of that full-scale increment that move the state clamp to clamp."""
        return math.ceil(2 * self.limit / self.step) + CHARGE_MARGIN if self.step > 0 else 0


def _integrators(fixed: FixedDesign) -> list[_Integrator]:
    """The clamped integrators, with their rates from the uncut impulse responses."""
    program = fixed.program
    names = [n.name for n in program.nodes if n.integrator_limit is not None]
    if not names:
        return []
    # an integrator's impulse response is constant after its delay: that is its rate
    responses = {s: _impulse_responses(fixed, s, 4, cut=False) for s in INPUTS}
    out = []
    for name in names:
        rates = tuple(responses[s][name][-1] for s in INPUTS)
        step = sum(abs(rate) * fixed.input_bounds[s] for rate, s in zip(rates, INPUTS, strict=True))
        out.append(
            _Integrator(name, float(program.node(name).integrator_limit or 0.0), rates, step)
        )
    return out


def _integrator_charge(integrators: Sequence[_Integrator]) -> int:
    """Samples of full-scale error that move every clamped integrator clamp to clamp."""
    return max((i.charge for i in integrators), default=0)


@dataclass(frozen=True)
class _WindowModel:
    """What the worst-case windows are made of, computed once per stream: the clamped
    integrators, the stimulus limits (:func:`input_limits`) and the cut impulse responses
    (:func:`_impulse_responses`, WINDOW_MAX samples) from each input and each clamped
    integrator, per node."""

    integrators: list[_Integrator]
    limits: dict[str, tuple[int, int]]
    cut: dict[str, dict[str, list[float]]]


def _window_model(fixed: FixedDesign) -> _WindowModel:
    integrators = _integrators(fixed)
    sources = [*INPUTS, *(i.name for i in integrators)]
    cut = {s: _impulse_responses(fixed, s, WINDOW_MAX, cut=True) for s in sources}
    return _WindowModel(integrators, input_limits(fixed), cut)


def _full_scale(fixed: FixedDesign, model: _WindowModel) -> tuple[list[int], list[int]]:
    """raw_max / raw_min square waves: the command saturates, the integrators clamp.

    First a long antiphase hold each way (error at full scale for long enough to move the
    integrator from one clamp to the other), then antiphase and in-phase (error ~ 0, the
    NRC alone) square waves of several half-periods.
    """
    (r_min, r_max), (y_min, y_max) = (model.limits[name] for name in INPUTS)
    hold = max(_integrator_charge(model.integrators), FULL_SCALE_BLOCK)
    if hold > MAX_CHARGE:
        raise DesignError(
            f"tracking.integrator_limit: the PI integrator must go from clamp to clamp within "
            f"{MAX_CHARGE} samples of full-scale error (the test vectors drive it there), "
            f"not {hold}: a lower limit, a higher tracking.wi_hz or wider "
            "fixed_point.input_bounds shorten it"
        )
    reference = [r_max] * hold + [r_min] * hold
    measured = [y_min] * hold + [y_max] * hold
    for in_phase in (False, True):
        for half in FULL_SCALE_HALF_PERIODS:
            for n in range(FULL_SCALE_BLOCK):
                high = (n // half) % 2 == 0
                reference.append(r_max if high else r_min)
                measured.append(y_max if high == in_phase else y_min)
    return reference, measured


def _uniform(
    fixed: FixedDesign, samples: int, span: int | None, seed: int
) -> tuple[list[int], list[int]]:
    """Uniform random codes: the full input range (span None) or [-span, span].

    One generator per input, so each stream's first samples do not depend on ``samples``.
    """
    out = []
    for index, name in enumerate(INPUTS):
        rng = np.random.default_rng((seed, index))
        low, high = input_limits(fixed)[name]
        if span is not None:
            low, high = max(low, -span), min(high, span)
        out.append([int(v) for v in rng.integers(low, high + 1, samples, dtype=np.int64)])
    return out[0], out[1]


# ---------------------------------------------------------------------------------------
# Worst-case windows


def _impulse_responses(
    fixed: FixedDesign, source: str, length: int, cut: bool
) -> dict[str, list[float]]:
    """Impulse responses of every node from an input or (cut) an integrator as a source.

    The linear model of :func:`nrcgen.fixed.quantize.linear_model`, evaluated in pure Python
    along the schedule: the quantized coefficients, no rounding, no saturation. ``cut``
    replaces every clamped integrator by an independent source (the range proof's view:
    its impulse is ``source`` = the integrator's name); otherwise integrators accumulate.
    """
    program = fixed.program
    coeffs = {c.name: c.quantized for c in fixed.coefficients.values()}
    plan = []
    for node in program.nodes:
        terms = tuple(
            (t.operand, t.delay, t.gain * (coeffs[t.coefficient] if t.coefficient else 1.0))
            for t in node.terms
        )
        plan.append((node.name, terms, cut and node.integrator_limit is not None))
    depth = max([*program.max_delays.values(), 1])
    history: list[dict[str, float]] = [{} for _ in range(depth)]
    out: dict[str, list[float]] = {name: [] for name, _, _ in plan}
    for k in range(length):
        impulse = 1.0 if k == 0 else 0.0
        cur = {name: (impulse if name == source else 0.0) for name in INPUTS}
        for name, terms, is_source in plan:
            if is_source:
                cur[name] = impulse if name == source else 0.0
                continue
            acc = 0.0
            for operand, delay, gain in terms:
                acc += gain * (cur[operand] if delay == 0 else history[delay - 1].get(operand, 0.0))
            cur[name] = acc
            out[name].append(acc)
        history = [cur, *history[:-1]]
    for name, _, is_source in plan:
        if is_source:
            out[name] = [1.0 if k == 0 and name == source else 0.0 for k in range(length)]
    return out


def _decay_length(responses: Sequence[Sequence[float]]) -> int:
    """Samples until every response stays below WINDOW_DECAY of the largest peak."""
    peak = max((abs(v) for h in responses for v in h), default=0.0)
    last = 0
    for h in responses:
        for k, v in enumerate(h):
            if abs(v) > WINDOW_DECAY * peak:
                last = max(last, k)
    return min(max(last + 1, WINDOW_MIN), WINDOW_MAX)


def worst_case_nodes(fixed: FixedDesign) -> list[str]:
    """The nodes with a worst-case window: all but the command and clamped integrators.

    The command saturates far below its linear bound; a clamped integrator's bound is its
    clamp, reached by the full-scale segment.
    """
    return [n.name for n in fixed.program.nodes if n.name != OUTPUT and n.integrator_limit is None]


#: Per-sample input choices of the integrator-aware windows, as signs (reference,
#: measured): the two antiphase pairs move the integrator, the two in-phase pairs do not.
_CHOICES = ((1, -1), (-1, 1), (1, 1), (-1, -1))


def _clamped_window(
    fixed: FixedDesign,
    responses: dict[str, list[float]],
    clamp: list[float],
    integrator: _Integrator,
) -> list[tuple[int, int]]:
    """Input signs that maximize a node whose inputs also reach it through a clamped integrator.

    The integrator starts at its upper clamp (charged before the window) and stays below it:
    a sample whose direct response is negative can lower it, and the loss lasts until later
    samples recharge it. The plain sign pattern ignores this (the range proof treats the
    clamp as an independent source), so the window is optimized exactly for this model by
    dynamic programming over the integrator's deficit below the clamp, counted in full-scale
    increments (a choice's move is rounded to whole increments):
    node = sum_s a_s[k] s[N-k] + sum c[k] I[N-k], I[n] = min(I[n-1] + rate . s[n-1], clamp),
    with a_s the node's responses to the inputs and c its response to the integrator.
    """
    length = len(clamp)
    bounds = [fixed.input_bounds[s] for s in INPUTS]
    step = integrator.step
    deficit_max = max(int(2 * integrator.limit / step), 0)
    states = deficit_max + 1
    depth = np.arange(states, dtype=np.float64) * step  # the integrator below its clamp
    rewards = []
    moves = []
    for choice in _CHOICES:
        moves.append(
            round(
                sum(r * b * c for r, b, c in zip(integrator.rates, bounds, choice, strict=True))
                / step
            )
        )
        rewards.append(
            [
                sum(responses[s][k] * b * c for s, b, c in zip(INPUTS, bounds, choice, strict=True))
                for k in range(length)
            ]
        )
    value = np.full(states, -np.inf)
    value[0] = 0.0
    back = np.zeros((length, states), dtype=np.int64)  # choice index * states + previous state
    # Per choice, the states a move takes every state to: monotone in the state, so the
    # states landing on one target (several only at the clamped ends) are contiguous runs.
    landings = []
    for move in moves:
        target = np.clip(np.arange(states) - move, 0, deficit_max)
        starts = np.flatnonzero(np.r_[True, target[1:] != target[:-1]])
        landings.append((target[starts], starts, np.diff(np.r_[starts, states])))
    position = np.arange(states)
    for n in range(length - 1):
        lag_next = length - 2 - n
        best = np.full(states, -np.inf)
        arg = np.zeros(states, dtype=np.int64)
        for index, ((targets, starts, runs), reward) in enumerate(
            zip(landings, rewards, strict=True)
        ):
            candidate = value + reward[length - 1 - n]
            run_best = np.maximum.reduceat(candidate, starts)
            # the first state of a run at its best (as a scan with a strict > keeps it)
            at_best = np.where(candidate == np.repeat(run_best, runs), position, states)
            first = np.minimum.reduceat(at_best, starts)
            better = run_best > best[targets]  # strict: an earlier choice keeps a tie
            best[targets[better]] = run_best[better]
            arg[targets[better]] = index * states + first[better]
        value = best - clamp[lag_next] * depth
        back[n + 1] = arg
    last = max(range(len(_CHOICES)), key=lambda i: rewards[i][0])
    state = int(np.argmax(value))
    signs = [_CHOICES[last]]
    for n in range(length - 1, 0, -1):
        code = int(back[n, state])
        signs.append(_CHOICES[code // states])
        state = code % states
    return signs[::-1]


def _worst_case(fixed: FixedDesign, model: _WindowModel) -> list[tuple[str, list[int], list[int]]]:
    """Per node, the inputs that drive it to its proven range bound (alternating polarity):
    :func:`_window` of every node of :func:`worst_case_nodes`."""
    parts = []
    for index, name in enumerate(worst_case_nodes(fixed)):
        polarity = 1 if index % 2 == 0 else -1
        parts.append((f"worst_case:{name}", *_window(fixed, model, name, polarity)))
    return parts


def _window(
    fixed: FixedDesign, model: _WindowModel, name: str, polarity: int
) -> tuple[list[int], list[int]]:
    """The inputs that drive node ``name`` to its proven range bound with ``polarity``.

    The classic worst case: inputs at the signs of the node's reversed impulse responses
    (the range proof's model, clamped integrators cut into independent sources). Window
    length: those responses, and the ones from the clamp sources, decay to WINDOW_DECAY of
    their peak (WINDOW_MIN..WINDOW_MAX samples). A node that a clamped integrator reaches
    with a nonzero DC gain gets the integrator charge in front (full-scale error until the
    integrator sits at the clamp that adds) and an integrator-aware window
    (:func:`_clamped_window`): the integrator is not an independent source, it moves at
    most one full-scale increment per sample.
    """
    integrators, limits, cut = model.integrators, model.limits, model.cut
    sources = [*INPUTS, *(i.name for i in integrators)]
    length = _decay_length([cut[s][name] for s in sources])
    responses = {s: cut[s][name][:length] for s in sources}
    scale = max(abs(v) for h in responses.values() for v in h)
    charged = [i for i in integrators if abs(sum(responses[i.name])) > 1e-6 * scale]
    if len(charged) == 1:
        integrator = charged[0]
        signs = [(1, -1)] * integrator.charge + _clamped_window(
            fixed, responses, responses[integrator.name], integrator
        )
    else:  # no integrator, or (not built by nrcgen today) several: the plain pattern
        tolerance = {s: _rounding_level(responses[s]) for s in INPUTS}
        ref, meas = INPUTS
        signs = [
            (_sign(responses[ref][k], tolerance[ref]), _sign(responses[meas][k], tolerance[meas]))
            for k in range(length - 1, -1, -1)
        ]
    codes = [
        [_code(polarity * pair[position], limits[s]) for pair in signs]
        for position, s in enumerate(INPUTS)
    ]
    return codes[0], codes[1]


def _rounding_level(response: Sequence[float]) -> float:
    """Impulse-response samples this small (relative to its peak) are rounding noise."""
    return 1e-12 * max(abs(v) for v in response)


def _sign(value: float, tolerance: float) -> int:
    """The sign of one impulse-response sample; values within ``tolerance`` count as zero."""
    return (value > tolerance) - (value < -tolerance)


# ---------------------------------------------------------------------------------------
# Mutation search


def _kill_mutants(
    fixed: FixedDesign, reference: list[int], measured: list[int], model: _WindowModel
) -> tuple[list[tuple[str, list[int], list[int]]], MutationCoverage | None]:
    """Segments that kill the single-LSB mutants the stream leaves alive, and the count.

    Every mutant of :func:`nrcgen.verify.mutation.mutants` runs on the stream; the provably
    equivalent ones (:func:`nrcgen.verify.mutation.equivalent`, with :func:`code_bounds`) are set
    aside with their reason. Each survivor in turn is then *steered* from the state the
    stream leaves it in (:func:`_steer`): after a prefix that takes a changed limit's node
    there (:func:`_prefix`), sample by sample the candidate input that carries the
    difference between it and the original deepest toward the command, until the commands
    differ. A steering that kills becomes a segment ``mutant:<name>`` (all mutants run on
    it: it may kill others); one that does not is dropped. Every survivor gets
    the first of :data:`STEER_PASSES` steered samples, then those still alive the
    second; all steering together at most :data:`STEER_STEPS` samples
    (this bounds the time: a few ms each), and the search adds at most
    :data:`ADDED_MAX` samples to the stream. What is left is recorded as surviving. None
    for a design the generated code does not support.
    """
    search = _Search.of(fixed, [model])
    if search is None:
        return [], None
    search.run(0, reference, measured)
    added = search.steer(0, fixed, model)
    return added, search.coverage()


class _Search:
    """The single-LSB mutants of a design, every bank's, along its stream as it grows
    (:func:`_kill_mutants`, :func:`_banked_stimulus`).

    Row 0 of every batch is the original, row i + 1 mutant ``live[i]``; one batch per
    coefficient bank (each row that bank's schedule), and the states one run leaves the
    next one takes, whatever its bank: a stream switching banks is run as consecutive runs
    of one bank each. A mutant of one bank's table entry equals the original in the other
    banks, so its row stays the original's until its bank's part of the stream.
    """

    def __init__(self, fixed: FixedDesign, models: Sequence[_WindowModel]) -> None:
        self.bases = mutation.schedules(fixed)
        found = mutation.mutants(fixed)
        bounds = _union_bounds(
            [code_bounds(d, m.cut) for d, m in zip(_bank_designs(fixed), models, strict=True)]
        )
        self.equivalent: dict[str, str] = {}
        for m in found:
            reason = mutation.equivalent(fixed, m, bounds, self.bases)
            if reason is not None:
                self.equivalent[m.name] = reason
        self.live = [m for m in found if m.name not in self.equivalent]
        self.runners = mutation.batches(
            [[base, *(m.in_bank(b) for m in self.live)] for b, base in enumerate(self.bases)]
        )
        self.states = self.runners[0].zero_states()
        self.first: list[int | None] = [None] * len(self.live)
        self.alive = list(range(len(self.live)))
        self.length = 0  # samples run
        self.added = 0  # of them, the steered ones

    @classmethod
    def of(cls, fixed: FixedDesign, models: Sequence[_WindowModel]) -> _Search | None:
        """The search, or None for a design the generated code does not support."""
        try:
            return cls(fixed, models)
        except QuantizationError:
            return None

    def run(self, bank: int, reference: Sequence[int], measured: Sequence[int]) -> None:
        """Every row one more stretch of the stream with coefficient bank ``bank``; a
        mutant whose command differs there is killed (its first such sample recorded)."""
        if not reference:
            return
        command, self.states = self.runners[bank].run(reference, measured, self.states)
        more = _first_differences(command)
        for i in list(self.alive):
            later = more[i]
            if later is not None:
                self.first[i] = self.length + later
                self.alive.remove(i)
        self.length += len(reference)

    def run_banks(
        self, banks: Sequence[int], reference: Sequence[int], measured: Sequence[int]
    ) -> None:
        """:meth:`run` of a stretch whose bank changes (``banks``: one per sample)."""
        switches = bank_switches(banks)
        for (start, bank), (stop, _) in zip(
            switches, [*switches[1:], (len(banks), 0)], strict=True
        ):
            self.run(bank, reference[start:stop], measured[start:stop])

    def steer(
        self, bank: int, fixed: FixedDesign, model: _WindowModel
    ) -> list[tuple[str, list[int], list[int]]]:
        """The segments that kill what is alive and differs in coefficient bank ``bank``
        (``fixed``, ``model``: that bank's design and windows), steered from the current
        states and run (:func:`_kill_mutants`: its passes and budgets)."""
        added: list[tuple[str, list[int], list[int]]] = []
        base = self.bases[bank]
        budget = ADDED_MAX
        steps = STEER_STEPS
        for steer_max in STEER_PASSES:
            for index in list(self.alive):
                if index not in self.alive or budget <= 0 or steps <= 0:
                    continue
                mutant = self.live[index]
                if mutant.in_bank(bank) == base:
                    continue  # another bank's table entry: nothing to show in this bank
                mutant = replace(mutant, schedule=mutant.in_bank(bank))
                r_prefix, y_prefix = _prefix(fixed, model, mutant)
                prefix = (r_prefix[:budget], y_prefix[:budget])
                seed = (SEEDS["steer"], index, steer_max, *((bank,) if bank else ()))
                steered, used = _steer(
                    (base, mutant.schedule),
                    mutant,
                    self.states[[0, index + 1]],
                    model.limits,
                    np.random.default_rng(seed),
                    max(min(steer_max, budget - len(prefix[0]), steps), 0),
                    prefix,
                )
                steps -= used
                if steered is None:
                    continue
                r, y = steered
                self.run(bank, r, y)
                if index in self.alive:  # the same arithmetic in both engines: it must be killed
                    raise AssertionError(f"steering did not kill {mutant.name}")
                added.append((f"mutant:{mutant.name}", r, y))
                budget -= len(r)
                self.added += len(r)
        return added

    def coverage(self) -> MutationCoverage:
        """What the stream run so far kills."""
        live = self.live
        return MutationCoverage(
            total=len(live),
            killed=len(live) - len(self.alive),
            survivors=tuple(live[i].name for i in self.alive),
            equivalent=tuple(self.equivalent.items()),
            first={live[i].name: int(at) for i, at in enumerate(self.first) if at is not None},
            added_samples=self.added,
            implementation="fast"
            if isinstance(self.runners[0], mutation.FastBatch)
            else "reference",
        )


def code_bounds(
    fixed: FixedDesign, cut: dict[str, dict[str, list[float]]] | None = None
) -> dict[str, tuple[int, int]]:
    """Per signal, the codes it provably stays within for inputs within the stimulus
    limits (:func:`input_limits`): :func:`nrcgen.verify.mutation.code_bounds`, one-sided tighter.

    The range proof bounds |x| by sum_s WCPG(s -> x) S_s with symmetric sources |s| <= S_s;
    an input's codes reach -S but only S - 1 LSB at the top. With P_s and N_s the sums of
    the positive and negative samples of x's response to s, x <= bound - sum_s (P_s (S_s -
    hi_s) + N_s (S_s + lo_s)) and -x <= bound - sum_s (P_s (S_s + lo_s) + N_s (S_s - hi_s)).
    P_s, N_s here come from the first WINDOW_MAX samples (the range proof's cut view,
    :func:`_impulse_responses`): smaller than the whole sums, so the bounds stay sound.
    A node whose bound is a power of two (a DC-exact low-pass of a full-scale input) then
    provably stays below it. ``cut``: those responses per input when already computed (the
    stream's :class:`_WindowModel`).

    With coefficient banks: per bank (its bound after a switch, its responses; ``cut``
    unused), the widest of them (a switch keeps the state the bank before computed).
    """
    if fixed.bank_count > 1:
        return _union_bounds([code_bounds(bank) for bank in _bank_designs(fixed)])
    out = dict(mutation.code_bounds(fixed))
    limits = input_limits(fixed)
    if cut is None:
        cut = {s: _impulse_responses(fixed, s, WINDOW_MAX, cut=True) for s in INPUTS}
    responses = {s: cut[s] for s in INPUTS}
    for node in fixed.nodes:
        if node.clamp_raw is not None:
            continue
        top = bottom = 0.0
        for s in INPUTS:
            fmt = fixed.input_formats[s]
            bound = fixed.input_bounds[s]
            lo, hi = (code * float(fmt.lsb) for code in limits[s])
            h = responses[s][node.name]
            positive = sum(v for v in h if v > 0)
            negative = -sum(v for v in h if v < 0)
            top += positive * (bound - hi) + negative * (bound + lo)
            bottom += positive * (bound + lo) + negative * (bound - hi)
        scale = 2.0**node.fmt.frac
        high = math.floor((node.range_bound - top * (1 - 1e-9)) * scale)
        low = -math.floor((node.range_bound - bottom * (1 - 1e-9)) * scale)
        old_lo, old_hi = out[node.name]
        out[node.name] = (max(low, old_lo), min(high, old_hi))
    return out


def _union_bounds(bounds: Sequence[dict[str, tuple[int, int]]]) -> dict[str, tuple[int, int]]:
    """Per signal, the codes of every bank's bounds together (the lowest low, highest high)."""
    return {
        name: (min(b[name][0] for b in bounds), max(b[name][1] for b in bounds))
        for name in bounds[0]
    }


def _first_differences(command: np.ndarray) -> list[int | None]:
    """Per mutant (rows 1..), the first sample whose command differs from row 0's."""
    differs = command[1:] != command[0]
    hit = differs.any(axis=1)
    index = differs.argmax(axis=1)
    return [int(i) if h else None for h, i in zip(hit, index, strict=True)]


def _candidates(
    rng: np.random.Generator, limits: dict[str, tuple[int, int]], previous: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Candidate input pairs for one steered sample, in a random order (ties go to the
    first): the previous pair held, the corners, uniform random pairs, error codes
    +-2^k (a rounding tie often needs an exact power of two), and pairs that hold the
    previous reference, measured or error code while the other input moves."""
    (r_lo, r_hi), (y_lo, y_hi) = limits["reference"], limits["measured"]
    r_prev, y_prev = previous
    refs = [r_prev, r_lo, r_lo, r_hi, r_hi, 0]
    meas = [y_prev, y_lo, y_hi, y_lo, y_hi, 0]
    refs.extend(int(v) for v in rng.integers(r_lo, r_hi + 1, RANDOM_CANDIDATES))
    meas.extend(int(v) for v in rng.integers(y_lo, y_hi + 1, RANDOM_CANDIDATES))
    r0 = int(rng.integers(r_lo, r_hi + 1))
    y0 = int(rng.integers(y_lo, y_hi + 1))
    bits = max(r_hi - r_lo, y_hi - y_lo).bit_length()
    for k in range(bits):
        for sign in (1, -1):
            refs.append(min(max(y0 + sign * (1 << k), r_lo), r_hi))
            meas.append(y0)
            refs.append(r0)
            meas.append(min(max(r0 - sign * (1 << k), y_lo), y_hi))
    free_r = rng.integers(r_lo, r_hi + 1, HOLD_CANDIDATES)
    free_y = rng.integers(y_lo, y_hi + 1, HOLD_CANDIDATES)
    for r, y in zip(free_r, free_y, strict=True):
        refs.extend((r_prev, int(r), min(max(int(y) + r_prev - y_prev, r_lo), r_hi)))
        meas.extend((int(y), y_prev, int(y)))
    order = rng.permutation(len(refs))
    return np.asarray(refs, dtype=np.int64)[order], np.asarray(meas, dtype=np.int64)[order]


def _line_candidates(
    schedules: tuple[mutation.Schedule, mutation.Schedule],
    states: np.ndarray,
    base: tuple[int, int],
    limits: dict[str, tuple[int, int]],
) -> tuple[np.ndarray, np.ndarray]:
    """Inputs that make one node's value differ between the original and the mutant where
    random inputs almost never do (a one-code change behind a 40-bit rounding shift).

    Along a line of inputs through ``base`` (:data:`_LINES`), a node whose accumulator is
    affine in the line's parameter t in both (the error, a PI, the first product of a
    filter: three points tell) has acc0 = A0 + a0 t and acc1 = A1 + a1 t: its two values
    are computed for every t of the line (or :data:`LINE_POINTS` of them, evenly spaced)
    without running the model, and the first and last input where they differ are
    returned (the caller runs them: a node that only looked affine costs a candidate).
    """
    (r_lo, r_hi), (y_lo, y_hi) = limits["reference"], limits["measured"]
    r0, y0 = base
    found_r: list[int] = []
    found_y: list[int] = []
    rounding = schedules[0].rounding
    for dr, dy in _LINES:
        lows = [lo - at for d, lo, at in ((dr, r_lo, r0), (dy, y_lo, y0)) if d]
        highs = [hi - at for d, hi, at in ((dr, r_hi, r0), (dy, y_hi, y0)) if d]
        t_lo, t_hi = max(lows), min(highs)
        if t_hi - t_lo < 2:
            continue
        step = 1 if t_hi >= 1 else -1
        far = t_hi if t_hi >= -t_lo else t_lo
        probe = np.array([0, step, far], dtype=np.int64)
        _, acc = mutation.step_candidates(
            schedules, states, r0 + dr * probe, y0 + dy * probe, accumulators=True
        )
        count = t_hi - t_lo + 1
        stride = max(count // LINE_POINTS, 1)
        ts = t_lo + stride * np.arange(min(count, LINE_POINTS), dtype=np.int64)
        for i in range(acc.shape[2]):
            lines = []
            for v in range(2):
                a0, a1, a2 = (int(acc[k, v, i]) for k in range(3))
                slope = (a1 - a0) * step
                if a2 != a0 + slope * far or max(abs(a0), abs(a2)) >= 1 << 61:
                    break
                lines.append((a0, slope))
            if len(lines) < 2 or lines[0] == lines[1]:
                continue
            values = [
                mutation.node_output(s.ops[i], a0 + slope * ts, rounding)
                for s, (a0, slope) in zip(schedules, lines, strict=True)
            ]
            hits = ts[values[0] != values[1]]
            for t in sorted({int(hits[0]), int(hits[-1])}) if hits.size else ():
                found_r.append(r0 + dr * t)
                found_y.append(y0 + dy * t)
    return np.asarray(found_r, dtype=np.int64), np.asarray(found_y, dtype=np.int64)


def _drive(mutant: mutation.Mutant, values: np.ndarray, state: np.ndarray) -> np.ndarray:
    """Per candidate, how hard it pushes toward where the mutant differs (higher: more).

    A changed term constant differs by (change x operand): the operand's magnitude as the
    next sample reads it. A changed clamp, limit, wrap or shift acts on the node's
    accumulator: the accumulator the next sample would have with the inputs held (signed
    toward the changed limit). ``values``: the mutant's signals after each candidate;
    ``state``: its state before them.
    """
    sched = mutant.schedule
    size = len(sched.signals)
    op = next(op for op in sched.ops if op.name == mutant.node)

    def read(term: mutation.Term) -> np.ndarray:
        if term.delay <= 1:  # x[n] as the next sample's x[n-1] (delay 0: the inputs held)
            return values[:, term.signal].astype(np.float64)
        slot = np.asarray(state[..., size + term.signal], dtype=np.float64)
        return np.broadcast_to(slot, (len(values),))

    if mutant.term is not None:
        return np.abs(read(op.terms[mutant.term]))
    acc = np.zeros(len(values))
    for term in op.terms:
        acc += float(term.constant) * read(term)
    if mutant.kind.startswith(("clamp_high", "saturation_high")):
        return acc
    if mutant.kind.startswith(("clamp_low", "saturation_low")):
        return -acc
    return np.abs(acc)


def _prefix(
    fixed: FixedDesign, model: _WindowModel, mutant: mutation.Mutant
) -> tuple[list[int], list[int]]:
    """Where the steering of ``mutant`` starts: for a changed limit, the inputs that take
    its node there (a changed clamp: the full-scale error that charges the integrator to
    that clamp; a saturation limit or wrap width: the node's worst-case window with that
    polarity, :func:`_window`, both for a wrap); nothing for the others."""
    node = fixed.program.node(mutant.node)
    (r_lo, r_hi), (y_lo, y_hi) = model.limits["reference"], model.limits["measured"]
    if mutant.kind.startswith("clamp"):
        charge = max(_integrator_charge(model.integrators), 1)
        if mutant.kind.startswith("clamp_high"):
            return [r_hi] * charge, [y_lo] * charge
        return [r_lo] * charge, [y_hi] * charge
    if node.integrator_limit is not None or not mutant.kind.startswith(("saturation", "wrap")):
        return [], []
    if mutant.kind == "saturation_high":
        return _window(fixed, model, mutant.node, 1)
    if mutant.kind == "saturation_low":
        return _window(fixed, model, mutant.node, -1)
    up, down = _window(fixed, model, mutant.node, 1), _window(fixed, model, mutant.node, -1)
    return up[0] + down[0], up[1] + down[1]


def _steer(
    schedules: tuple[mutation.Schedule, mutation.Schedule],
    mutant: mutation.Mutant,
    states: np.ndarray,
    limits: dict[str, tuple[int, int]],
    rng: np.random.Generator,
    max_steps: int,
    prefix: tuple[list[int], list[int]],
) -> tuple[tuple[list[int], list[int]] | None, int]:
    """Inputs that make ``mutant``'s command differ from the original's (``schedules``:
    the two; ``states``: theirs), or None; and the steered samples it took.

    First the ``prefix`` (cut where it kills), then one sample at a time, at most
    ``max_steps`` samples: every candidate (:func:`_candidates`, and :func:`_line_candidates`
    through the best of them) runs one step on both
    (:func:`nrcgen.verify.mutation.step_candidates`); the one chosen has the highest
    :func:`_scores`: the command differing; else the deepest node differing (schedule
    order: the command last); the most nodes differing; the strongest drive.
    """
    chosen_r, chosen_y = list(prefix[0]), list(prefix[1])
    if chosen_r:
        command, states = mutation.batch(schedules).run(chosen_r, chosen_y, states)
        differs = np.flatnonzero(command[0] != command[1])
        if differs.size:
            stop = int(differs[0]) + 1
            return (chosen_r[:stop], chosen_y[:stop]), 0
    previous = (chosen_r[-1], chosen_y[-1]) if chosen_r else (0, 0)
    stop = len(chosen_r) + max_steps
    while len(chosen_r) < stop:
        refs, meas = _candidates(rng, limits, previous)
        values = mutation.step_candidates(schedules, states, refs, meas)
        score = _scores(mutant, values, states)
        if score.max() < _KILL:
            base = int(np.argmax(score))
            more_r, more_y = _line_candidates(
                schedules, states, (int(refs[base]), int(meas[base])), limits
            )
            if more_r.size:
                refs = np.concatenate([refs, more_r])
                meas = np.concatenate([meas, more_y])
                more = mutation.step_candidates(schedules, states, more_r, more_y)
                values = np.concatenate([values, more])
                score = _scores(mutant, values, states)
        held = 1
        if score.max() < _KILL and len(chosen_r) + 2 <= stop:
            # one more sample with the inputs held: a delayed operand shows only then
            after = mutation.advance(states, values)
            again = mutation.step_candidates(schedules, after, refs, meas)
            ahead = _scores(mutant, again, after)
            if ahead.max() >= _KILL:
                held, score = 2, ahead
            else:
                score = np.maximum(score, ahead)
        best = int(np.argmax(score))
        previous = (int(refs[best]), int(meas[best]))
        states = mutation.advance(states, values[best])
        chosen_r.append(previous[0])
        chosen_y.append(previous[1])
        if held == 2:
            states = mutation.advance(states, again[best])
            chosen_r.append(previous[0])
            chosen_y.append(previous[1])
        if score[best] >= _KILL:
            return (chosen_r, chosen_y), len(chosen_r) - len(prefix[0])
    return None, max_steps


#: A score at least this: the candidate kills (see :func:`_scores`).
_KILL = float(2**40)


def _scores(mutant: mutation.Mutant, values: np.ndarray, states: np.ndarray) -> np.ndarray:
    """Per candidate (``values``: its signals, original and mutant), the steering score:
    :data:`_KILL` and more when the commands differ; else by the deepest differing node,
    then the number of differing nodes, then the drive level."""
    nodes = values.shape[2] - len(INPUTS)
    out = mutant.schedule.output
    differs = values[:, 0, len(INPUTS) :] != values[:, 1, len(INPUTS) :]
    any_node = differs.any(axis=1)
    depth = np.where(any_node, nodes - np.argmax(differs[:, ::-1], axis=1), 0)
    count = differs.sum(axis=1)
    drive = _drive(mutant, values[:, 1], states[:, 1] if states.ndim == 3 else states[1])
    span = float(drive.max() - drive.min())
    if span > 0:
        level = np.minimum(
            (DRIVE_LEVELS * (drive - drive.min()) / span).astype(np.int64), DRIVE_LEVELS - 1
        )
    else:
        level = np.zeros(len(drive), dtype=np.int64)
    score = ((depth * (nodes + 1) + count) * DRIVE_LEVELS + level).astype(np.float64)
    return np.where(values[:, 0, out] != values[:, 1, out], _KILL + score, score)


#: Points of one line of :func:`_line_candidates` (all its codes, or this many).
LINE_POINTS = 1 << 14
#: The lines through a point: the reference moves, the measured, or both (the error held).
_LINES = ((1, 0), (0, 1), (1, 1))


# ---------------------------------------------------------------------------------------
# Coverage and the vector files


def error_trace(
    fixed: FixedDesign, samples: int | None = None, built: Stimulus | None = None
) -> dict[str, Any]:
    """The stream's two runs and u_fixed - u_float (command units) on :func:`stimulus`.

    ``built``: the stream when already built (the build's :func:`build_stimulus`), else
    it is built for ``samples`` (not both).

    Keys: ``codes`` (bit-true command codes: what ``vectors/expected.txt`` holds) and
    ``float`` (float-engine command values), ``time_s`` and ``error`` (arrays), ``bound``
    (the proven bound, command units; with coefficient banks the one across switches at
    least the dwell apart, ``switching_error_bound_command``: ``switch:rapid`` switches
    faster, its error is measured, not covered), ``lsb``
    (one command LSB), ``segments`` (name, start_s, stop_s of the stimulus parts). Both
    runs switch banks as the stream's ``banks`` say.
    """
    if built is None:
        built = build_stimulus(fixed, samples)
    elif samples is not None:
        raise ValueError("give the stream or its length, not both")
    runs = (built.reference, built.measured)
    bittrue = simulate_bittrue(fixed, *runs, banks=built.banks).command
    floating = simulate_float(fixed, *runs, banks=built.banks).command
    lsb = float(fixed.command_format.lsb)
    error = np.asarray(bittrue, dtype=float) * lsb - np.asarray(floating, dtype=float)
    t = fixed.design.sample_time_s
    return {
        "time_s": np.arange(error.size) * t,
        "error": error,
        "bound": (
            fixed.switching_error_bound_command
            if fixed.bank_count > 1
            else fixed.error_bound_command
        ),
        "lsb": lsb,
        "segments": [
            {"name": s.name, "start_s": s.start * t, "stop_s": s.stop * t} for s in built.segments
        ],
        "codes": bittrue,
        "float": floating,
    }


def coverage(
    fixed: FixedDesign,
    reference: Sequence[int],
    measured: Sequence[int],
    banks: Sequence[int] | None = None,
) -> dict[str, float]:
    """Per node, peak |value| over the stream / its proven range bound (bit-true engine;
    ``banks``: the coefficient bank of every sample, and the bound the largest bank's)."""
    result = simulate_bittrue(fixed, reference, measured, trace=True, banks=banks)
    assert result.traces is not None
    out = {}
    designs = _bank_designs(fixed)
    for node in fixed.nodes:
        trace = result.traces[node.name]
        peak = max((abs(int(v)) for v in trace), default=0) * float(node.fmt.lsb)
        bound = max(d.node(node.name).range_bound for d in designs)
        out[node.name] = peak / bound if bound > 0 else (0.0 if peak == 0 else math.inf)
    return out


def format_vectors(
    reference: Sequence[int],
    measured: Sequence[int],
    segments: Sequence[tuple[str, int, int]] | None = None,
    banks: Sequence[int] | None = None,
) -> str:
    """``vectors/stimulus.txt``: "reference measured" per sample, one line each; with
    ``banks`` (a design with coefficient banks) "reference measured bank" on every line.

    With ``segments``, a ``# name`` comment line precedes each segment's first sample
    (``nrcgen simulate`` skips comments; plain is the default for simple readers).
    """
    if len(reference) != len(measured) or (banks is not None and len(banks) != len(reference)):
        raise ValueError("reference, measured (and banks) must have the same length")
    starts = {start: name for name, start, _ in segments or ()}
    lines = []
    for n, (r, y) in enumerate(zip(reference, measured, strict=True)):
        if n in starts:
            lines.append(f"# {starts[n]}\n")
        if banks is None:
            lines.append(f"{int(r)} {int(y)}\n")
        else:
            lines.append(f"{int(r)} {int(y)} {int(banks[n])}\n")
    return "".join(lines)


def format_expected(codes: Sequence[int]) -> str:
    """``vectors/expected.txt``: one raw command code per line (as ``nrcgen simulate``)."""
    return "".join(f"{int(code)}\n" for code in codes)
