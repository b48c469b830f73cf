"""The bit-true reference engine (Python ints) and the float engine of the same structure.

Both run the :class:`~nrcgen.controller.program.Program` of a
:class:`~nrcgen.fixed.quantize.FixedDesign` sample by sample. The bit-true engine follows
docs/fixed-point.md exactly: products of raw integers are exact, sums are exact, and only
declared (rounded) nodes are quantized (the rounding mode to the node's LSB, then the
overflow mode to its MSB); the command always saturates. The float engine uses the same
quantized coefficients, the same clamps and the same command saturation, and rounds nothing:
the difference between the two is what the error bound of :mod:`nrcgen.fixed.quantize`
covers. Overflow and saturation events are counted per node, never silent.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from nrcgen.controller.program import INPUTS, OUTPUT
from nrcgen.fixed.arithmetic import Overflow, Rounding
from nrcgen.fixed.quantize import FixedDesign

T = TypeVar("T")


@dataclass(frozen=True)
class _Step:
    index: int
    terms: tuple[tuple[int, int, int, int], ...]  # (signal, delay, raw gain, left shift)
    shift: int  # accumulator frac - node frac (>= 0: rounding)
    clamp: int | None
    fmt_index: int


@dataclass
class SimulationResult:
    """Raw command codes (bit-true) or command values (float), events and optional traces."""

    command: list[int] | np.ndarray
    overflows: dict[str, int] = field(default_factory=dict)
    traces: dict[str, list[int] | list[float]] | None = None


def _compile(fixed: FixedDesign) -> tuple[list[str], list[_Step]]:
    names = [*INPUTS, *(n.name for n in fixed.program.nodes)]
    index = {name: i for i, name in enumerate(names)}
    steps = []
    for node, qnode in zip(fixed.program.nodes, fixed.nodes, strict=True):
        terms = []
        for term in node.terms:
            coef = fixed.coefficients[term.coefficient] if term.coefficient else None
            raw = term.gain * (coef.raw if coef else 1)
            frac = fixed.fmt(term.operand).frac + (coef.fmt.frac if coef else 0)
            terms.append((index[term.operand], term.delay, raw, qnode.accumulator_frac - frac))
        steps.append(
            _Step(
                index[node.name],
                tuple(terms),
                qnode.accumulator_frac - qnode.fmt.frac,
                qnode.clamp_raw,
                index[node.name],
            )
        )
    return names, steps


def rounding_shifts(fixed: FixedDesign) -> dict[str, int]:
    """Bits each rounded node discards (its accumulator fraction minus its own), for the
    nodes that round (shift > 0), in schedule order: where the rounding errors arise.

    Read from the quantized nodes directly (the ``shift`` of :func:`_compile`'s steps):
    cheap enough for the closed loop's kernels to ask it on every run."""
    shifts = {q.name: q.accumulator_frac - q.fmt.frac for q in fixed.nodes}
    return {name: shift for name, shift in shifts.items() if shift > 0}


def _input_limits(fixed: FixedDesign) -> list[tuple[str, int, int, str]]:
    """(input, lowest code, highest code, format label) of the two inputs."""
    return [
        (name, fmt.raw_min, fmt.raw_max, fmt.label)
        for name, fmt in ((n, fixed.input_formats[n]) for n in INPUTS)
    ]


def _check_codes(limits: list[tuple[str, int, int, str]], codes: Sequence[Sequence[int]]) -> None:
    for (name, low, high, label), values in zip(limits, codes, strict=True):
        for code in values:
            if not low <= int(code) <= high:
                raise ValueError(f"{name} code {code} is outside {label}")


def _check_inputs(fixed: FixedDesign, reference: Sequence[int], measured: Sequence[int]) -> None:
    if len(reference) != len(measured):
        raise ValueError("reference and measured must have the same length")
    _check_codes(_input_limits(fixed), (reference, measured))


class _InputCheck:
    _limits: list[tuple[str, int, int, str]]

    def _check(self, reference: int, measured: int) -> None:
        _check_codes(self._limits, ((reference,), (measured,)))


class _BankedStepper(_InputCheck):
    """A stepper with one compiled plan per coefficient bank: :meth:`select` picks the one
    the next samples run (the state is kept: a switch is a new controller started from
    the current state, docs/banks.md)."""

    _plans: list[Any]
    _plan: Any
    _bank: int

    @property
    def bank(self) -> int:
        """The coefficient bank the next sample runs with."""
        return self._bank

    def select(self, bank: int) -> None:
        """Run the next samples with coefficient bank ``bank``."""
        if not 0 <= bank < len(self._plans):
            raise ValueError(f"bank {bank} is not one of the {len(self._plans)} banks")
        self._bank = bank
        self._plan = self._plans[bank]


#: a BitTrueStepper node: (index, name, terms as (state slot, pre-shifted gain), clamped,
#: clamp high, clamp low, shift, half, odd, raw_min, raw_max, wraps, word mask)
_BitTrueNode = tuple[
    int, str, tuple[tuple[int, int], ...], bool, int, int, int, int, int, int, int, bool, int
]


def _rounding_constants(shift: int, rounding: Rounding) -> tuple[int, int]:
    """``(half, odd)`` with ``shift_round(acc, shift, rounding) == (acc + half + (odd & (acc >>
    shift))) >> shift`` for every int ``acc`` (``shift > 0``; ``>>`` is floor division).

    Truncate: (0, 0). Half-up: (2^(s-1), 0). Half-even: (2^(s-1) - 1, 1): with ``acc = q 2^s +
    r``, adding ``2^(s-1) - 1 + (q & 1)`` carries into ``q`` iff ``r > 2^(s-1)``, or ``r ==
    2^(s-1)`` and ``q`` is odd.
    """
    if shift <= 0 or rounding == Rounding.TRUNCATE:
        return 0, 0
    if rounding == Rounding.ROUND_HALF_UP:
        return 1 << (shift - 1), 0
    if rounding == Rounding.ROUND_HALF_EVEN:
        return (1 << (shift - 1)) - 1, 1
    raise ValueError(f"unknown rounding mode {rounding!r}")


def _flat_index(signal: int, delay: int, size: int) -> int:
    """Where ``signal`` delayed by ``delay`` samples lives in a stepper's state vector."""
    if not 0 <= delay <= 2:
        raise ValueError(f"delay {delay} is not supported (0, 1 or 2 samples)")
    return delay * size + signal


class BitTrueStepper(_BankedStepper):
    """The bit-true engine one sample at a time (the batch engine and the closed loop use it).

    The compiled schedule (``_compile``), statement by statement: exact products and
    sums, ``shift_round`` to a rounded node's LSB, then its overflow mode (the command
    always saturates). ``events`` counts overflows per node.

    For speed the schedule is precompiled once into per-node tuples: every term's gain is
    pre-shifted (``(g * v) << s == (g << s) * v`` exactly on ints) and indexes one flat state
    vector ``[x[n], x[n-1], x[n-2]]``; the design's rounding mode becomes a constant pair
    ``(half, odd)`` of ``(acc + half + (odd & (acc >> s))) >> s`` (see ``_rounding_constants``)
    and the overflow mode compares with the format's precomputed limits.
    ``tests/test_engine.py`` pins this against a per-term interpreter on ``shift_round`` and
    ``overflow``.
    """

    def __init__(self, fixed: FixedDesign) -> None:
        names, steps = _compile(fixed)
        self.names = names
        self._steps = steps
        self._size = len(names)
        #: one plan per coefficient bank (:meth:`select`); bank 0's runs after a reset
        self._plans = [self._planned(fixed, fixed.bank(b)) for b in range(fixed.bank_count)]
        self._out_index = names.index(OUTPUT)
        self._limits = _input_limits(fixed)
        #: called as (node, exact accumulator, rounded value, shift) at every rounding, so
        #: an analysis can watch the rounding errors without a second copy of this loop
        self.observe_rounding: Callable[[str, int, int, int], None] | None = None
        self.reset()

    def _planned(self, fixed: FixedDesign, bank: FixedDesign) -> list[_BitTrueNode]:
        """The precompiled schedule of one bank's codes (the datapath is ``fixed``'s)."""
        names, size = self.names, self._size
        _, steps = _compile(bank)
        rounding = fixed.rounding
        wrap = fixed.overflow is Overflow.WRAP
        plan: list[_BitTrueNode] = []
        for step in steps:
            fmt = fixed.fmt(names[step.index])
            half, odd = _rounding_constants(step.shift, rounding)
            terms = tuple(
                (_flat_index(signal, delay, size), gain << shift)
                for signal, delay, gain, shift in step.terms
            )
            clamp = step.clamp
            plan.append(
                (
                    step.index,
                    names[step.index],
                    terms,
                    clamp is not None,
                    0 if clamp is None else clamp,
                    0 if clamp is None else -clamp,
                    step.shift,
                    half,
                    odd,
                    fmt.raw_min,
                    fmt.raw_max,
                    wrap and names[step.index] != OUTPUT,  # the command always saturates
                    (1 << fmt.word) - 1,
                )
            )
        return plan

    def copy(self) -> BitTrueStepper:
        """A stepper in this one's state (state words, bank, event counts) that steps on by
        itself: what the next sample would give in another bank, tried without switching
        (:mod:`nrcgen.sim.switching`). It shares the compiled plans, not the state."""
        twin = copy.copy(self)
        twin._state = list(self._state)
        twin.events = dict(self.events)
        twin.values = list(self.values)
        twin.observe_rounding = None
        return twin

    def reset(self) -> None:
        """Zero state (every x[n-1], x[n-2] = 0), bank 0 and zero event counts."""
        size = len(self.names)
        self._state = [0] * (3 * size)  # [x[n] | x[n-1] | x[n-2]], one slot per signal
        self.events = dict.fromkeys(self.names[len(INPUTS) :], 0)
        self.values: list[int] = [0] * size
        self.select(0)

    def step(self, reference: int, measured: int, check: bool = True) -> int:
        """The raw command code for one sample's raw input codes (``check``: their range)."""
        if check:
            self._check(reference, measured)
        x = self._state
        x[0], x[1] = int(reference), int(measured)
        observe = self.observe_rounding
        for (
            index,
            name,
            terms,
            clamped,
            clamp_high,
            clamp_low,
            shift,
            half,
            odd,
            low,
            high,
            wrap,
            mask,
        ) in self._plan:
            acc = 0
            for j, gain in terms:
                acc += gain * x[j]
            if clamped:
                if acc > clamp_high:
                    acc = clamp_high
                elif acc < clamp_low:
                    acc = clamp_low
            if shift > 0:
                if odd:
                    value = (acc + half + ((acc >> shift) & 1)) >> shift
                else:
                    value = (acc + half) >> shift
                if observe is not None:
                    observe(name, acc, value, shift)
            elif shift:
                value = acc << -shift
            else:
                value = acc
            if value > high or value < low:
                self.events[name] += 1
                if wrap:
                    value = ((value - low) & mask) + low
                else:
                    value = high if value > high else low
            x[index] = value
        size = self._size
        cur = x[:size]
        x[2 * size :] = x[size : 2 * size]
        x[size : 2 * size] = cur
        self.values = cur
        return cur[self._out_index]


FloatPlan = list[tuple[int, tuple[tuple[int, int, float], ...], float | None]]


def float_plan(fixed: FixedDesign) -> FloatPlan:
    """The float engine's schedule: per node (signal index, terms (signal index, delay,
    gain x quantized coefficient), anti-windup clamp in value units or None); signal
    indices as ``_compile`` numbers them (the inputs first). A new plan on every call (a
    stepper builds it once, for its run)."""
    names = [*INPUTS, *(n.name for n in fixed.program.nodes)]
    coeff_value = {c.name: c.quantized for c in fixed.coefficients.values()}
    index = {name: i for i, name in enumerate(names)}
    plan = []
    for node, qnode in zip(fixed.program.nodes, fixed.nodes, strict=True):
        terms = tuple(
            (
                index[t.operand],
                t.delay,
                t.gain * (coeff_value[t.coefficient] if t.coefficient else 1.0),
            )
            for t in node.terms
        )
        clamp = None if qnode.clamp_raw is None else qnode.clamp_raw * float(qnode.fmt.lsb)
        plan.append((index[node.name], terms, clamp))
    return plan


class FloatStepper(_BankedStepper):
    """The float engine one sample at a time (the batch engine and the closed loop use it).

    Same flat state vector as :class:`BitTrueStepper`; the float operations are those of the
    schedule in term order (``acc = 0.0``, ``acc += gain * value``, clamp), nothing reordered.
    """

    def __init__(
        self, fixed: FixedDesign, bias: dict[str, float] | None = None, saturate: bool = True
    ) -> None:
        """``bias``: a constant (value units) each named node's accumulator starts from
        instead of 0.0 (the truncation-offset prediction); ``saturate``: the command
        saturates to its format (the float engine) or not."""
        names = [*INPUTS, *(n.name for n in fixed.program.nodes)]  # as _compile numbers them
        self.names = names
        size = len(names)
        self._size = size
        start = bias or {}
        self._plans = []
        for b in range(fixed.bank_count):
            plan: list[tuple[int, tuple[tuple[int, float], ...], float, bool, float, float]] = []
            for signal, terms, clamp_value in float_plan(fixed.bank(b)):
                flat = tuple((_flat_index(s, delay, size), gain) for s, delay, gain in terms)
                clamp = 0.0 if clamp_value is None else clamp_value
                acc_start = float(start.get(names[signal], 0.0))
                plan.append((signal, flat, acc_start, clamp_value is not None, clamp, -clamp))
            self._plans.append(plan)
        self._saturate = saturate
        cmd = fixed.command_format
        self._low, self._high = float(cmd.min_value), float(cmd.max_value)
        self._scale = [float(fixed.input_formats[name].lsb) for name in INPUTS]
        self._limits = _input_limits(fixed)
        self._out_index = names.index(OUTPUT)
        self.reset()

    def reset(self) -> None:
        """Zero state, bank 0 and zero saturation count."""
        size = len(self.names)
        self._state = [0.0] * (3 * size)  # [x[n] | x[n-1] | x[n-2]], one slot per signal
        self.events: dict[str, int] = {OUTPUT: 0}
        self.values: list[float] = [0.0] * size
        self.select(0)

    def step(self, reference: int, measured: int, check: bool = True) -> float:
        """The command value (saturated to the command format) for one sample's raw codes."""
        if check:
            self._check(reference, measured)
        return self.step_values(int(reference) * self._scale[0], int(measured) * self._scale[1])

    def step_values(self, reference: float, measured: float) -> float:
        """The command for one sample's input values (not codes: no ADC, no range check)."""
        x = self._state
        x[0], x[1] = reference, measured
        for node_index, terms, acc_start, clamped, clamp_high, clamp_low in self._plan:
            acc = acc_start
            for j, gain in terms:
                acc += gain * x[j]
            if clamped:  # min(max(acc, -clamp), clamp), NaN and signed zeros included
                if acc > clamp_high:
                    acc = clamp_high
                elif acc < clamp_low:
                    acc = clamp_low
            x[node_index] = acc
        out = self._out_index
        if self._saturate and not self._low <= x[out] <= self._high:
            self.events[OUTPUT] += 1
            x[out] = min(max(x[out], self._low), self._high)
        size = self._size
        cur = x[:size]
        x[2 * size :] = x[size : 2 * size]
        x[size : 2 * size] = cur
        self.values = cur
        return cur[out]


def _columns(names: list[str], rows: list[list[T]]) -> dict[str, list[T]]:
    """Per-sample value rows (``stepper.values``) as one trace per signal."""
    if not rows:
        return {name: [] for name in names}
    return {name: list(column) for name, column in zip(names, zip(*rows, strict=True), strict=True)}


def bank_switches(banks: Sequence[int] | None) -> list[tuple[int, int]]:
    """(sample, bank) where a per-sample bank sequence changes (and its first sample)."""
    if banks is None or len(banks) == 0:
        return []
    values = np.asarray(banks, dtype=np.int64)
    at = np.flatnonzero(np.diff(values)) + 1
    return [(0, int(values[0]))] + [(int(n), int(values[n])) for n in at]


def check_banks(fixed: FixedDesign, banks: Sequence[int] | None, samples: int) -> None:
    """A per-sample bank sequence: one index per sample, each one of the design's banks."""
    if banks is None:
        return
    if len(banks) != samples:
        raise ValueError("the bank indices must have one entry per sample")
    for sample, bank in bank_switches(banks):
        if not 0 <= bank < fixed.bank_count:
            raise ValueError(
                f"sample {sample}: bank {bank} is not one of the design's "
                f"{fixed.bank_count} banks (0..{fixed.bank_count - 1})"
            )


def _run(
    stepper: BitTrueStepper | FloatStepper,
    reference: Sequence[int],
    measured: Sequence[int],
    trace: bool,
    banks: Sequence[int] | None = None,
) -> tuple[list[Any], dict[str, list[Any]] | None]:
    """Every sample through ``stepper`` (inputs already checked): outputs and traces;
    ``banks``: the coefficient bank of every sample (None: bank 0)."""
    step = stepper.step
    out: list[Any] = []
    rows: list[list[Any]] = []
    switches = dict(bank_switches(banks))
    for n, (r_code, y_code) in enumerate(zip(reference, measured, strict=True)):
        if n in switches:
            stepper.select(switches[n])
        out.append(step(r_code, y_code, False))
        if trace:
            rows.append(stepper.values)  # a new list every sample
    return out, (_columns(stepper.names, rows) if trace else None)


def simulate_bittrue(
    fixed: FixedDesign,
    reference: Sequence[int],
    measured: Sequence[int],
    trace: bool = False,
    banks: Sequence[int] | None = None,
) -> SimulationResult:
    """Raw command codes for raw input codes, exactly as the generated code computes them;
    ``banks``: the coefficient bank of every sample (None: bank 0 throughout)."""
    _check_inputs(fixed, reference, measured)
    check_banks(fixed, banks, len(reference))
    stepper = BitTrueStepper(fixed)
    out, traces = _run(stepper, reference, measured, trace, banks)
    return SimulationResult(out, {k: v for k, v in stepper.events.items() if v}, traces)


def simulate_float(
    fixed: FixedDesign,
    reference: Sequence[int],
    measured: Sequence[int],
    trace: bool = False,
    banks: Sequence[int] | None = None,
) -> SimulationResult:
    """Command values (float64) of the same structure and coefficients, without rounding;
    ``banks`` as :func:`simulate_bittrue`'s."""
    _check_inputs(fixed, reference, measured)
    check_banks(fixed, banks, len(reference))
    stepper = FloatStepper(fixed)
    out, traces = _run(stepper, reference, measured, trace, banks)
    saturations = stepper.events[OUTPUT]
    return SimulationResult(
        np.array(out, dtype=np.float64), {OUTPUT: saturations} if saturations else {}, traces
    )
