"""The bit-true reference engine (Python ints) and the float engine of the same structure.

Both run the :class:`~nrcgen.program.Program` of a :class:`~nrcgen.quantize.FixedDesign`
sample by sample. The bit-true engine follows docs/fixed-point.md exactly: products of raw
integers are exact, sums are exact, and only declared (rounded) nodes are quantized (the
rounding mode to the node's LSB, then the overflow mode to its MSB); the command always
saturates. The float engine uses the same quantized coefficients, the same clamps and the
same command saturation, and rounds nothing: the difference between the two is what the
error bound of :mod:`nrcgen.quantize` covers. Overflow and saturation events are counted
per node, never silent.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from nrcgen.fixedpoint import Overflow, overflow, shift_round
from nrcgen.program import INPUTS, OUTPUT
from nrcgen.quantize import FixedDesign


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


def _check_inputs(fixed: FixedDesign, reference: Sequence[int], measured: Sequence[int]) -> None:
    if len(reference) != len(measured):
        raise ValueError("reference and measured must have the same length")
    for name, codes in zip(INPUTS, (reference, measured), strict=True):
        fmt = fixed.input_formats[name]
        for code in codes:
            if not fmt.raw_min <= int(code) <= fmt.raw_max:
                raise ValueError(f"{name} code {code} is outside {fmt.label}")


class _InputCheck:
    _limits: list[tuple[int, int]]
    _labels: list[str]

    def _check(self, reference: int, measured: int) -> None:
        for i, code in enumerate((reference, measured)):
            low, high = self._limits[i]
            if not low <= int(code) <= high:
                raise ValueError(f"{INPUTS[i]} code {code} is outside {self._labels[i]}")


class BitTrueStepper(_InputCheck):
    """The bit-true engine one sample at a time (the batch engine and the closed loop use it).

    The compiled schedule (``_compile``), statement by statement: exact products and
    sums, ``shift_round`` to a rounded node's LSB, then its overflow mode (the command
    always saturates). ``events`` counts overflows per node.
    """

    def __init__(self, fixed: FixedDesign) -> None:
        names, steps = _compile(fixed)
        self.names = names
        self._steps = steps
        self._formats = [fixed.fmt(name) for name in names]
        self._rounding = fixed.rounding
        modes = [Overflow(fixed.overflow)] * len(names)
        modes[names.index(OUTPUT)] = Overflow.SATURATE
        self._modes = modes
        self._out_index = names.index(OUTPUT)
        self._limits = [
            (fixed.input_formats[name].raw_min, fixed.input_formats[name].raw_max)
            for name in INPUTS
        ]
        self._labels = [fixed.input_formats[name].label for name in INPUTS]
        #: called as (node, exact accumulator, rounded value, shift) at every rounding, so
        #: an analysis can watch the rounding errors without a second copy of this loop
        self.observe_rounding: Callable[[str, int, int, int], None] | None = None
        self.reset()

    def reset(self) -> None:
        """Zero state (every x[n-1], x[n-2] = 0) and zero event counts."""
        size = len(self.names)
        self._history = [[0] * size, [0] * size]
        self.events = dict.fromkeys(self.names[len(INPUTS) :], 0)
        self.values: list[int] = [0] * size

    def step(self, reference: int, measured: int, check: bool = True) -> int:
        """The raw command code for one sample's raw input codes (``check``: their range)."""
        if check:
            self._check(reference, measured)
        history = self._history
        formats, modes, rounding = self._formats, self._modes, self._rounding
        cur = [0] * len(self.names)
        cur[0], cur[1] = int(reference), int(measured)
        for step in self._steps:
            acc = 0
            for signal, delay, gain, shift in step.terms:
                value = cur[signal] if delay == 0 else history[delay - 1][signal]
                acc += (gain * value) << shift
            if step.clamp is not None:
                acc = min(max(acc, -step.clamp), step.clamp)
            value = shift_round(acc, step.shift, rounding) if step.shift else acc
            if self.observe_rounding is not None and step.shift > 0:
                self.observe_rounding(self.names[step.index], acc, value, step.shift)
            value, flagged = overflow(value, formats[step.index], modes[step.index])
            if flagged:
                self.events[self.names[step.index]] += 1
            cur[step.index] = value
        self._history = [cur, history[0]]
        self.values = cur
        return cur[self._out_index]


FloatPlan = list[tuple[int, tuple[tuple[int, int, float], ...], float | None]]


def float_plan(fixed: FixedDesign) -> FloatPlan:
    """The float engine's schedule: per node (signal index, terms (signal index, delay,
    gain x quantized coefficient), anti-windup clamp in value units or None); signal
    indices as ``_compile`` numbers them (the inputs first)."""
    names, steps = _compile(fixed)
    formats = [fixed.fmt(name) for name in names]
    coeff_value = {c.name: c.quantized for c in fixed.coefficients.values()}
    index = {name: i for i, name in enumerate(names)}
    plan = []
    for node, step in zip(fixed.program.nodes, steps, strict=True):
        terms = tuple(
            (
                index[t.operand],
                t.delay,
                t.gain * (coeff_value[t.coefficient] if t.coefficient else 1.0),
            )
            for t in node.terms
        )
        clamp = None if step.clamp is None else step.clamp * float(formats[step.index].lsb)
        plan.append((step.index, terms, clamp))
    return plan


class FloatStepper(_InputCheck):
    """The float engine one sample at a time (the batch engine and the closed loop use it)."""

    def __init__(self, fixed: FixedDesign) -> None:
        names, _steps = _compile(fixed)
        self.names = names
        formats = [fixed.fmt(name) for name in names]
        index = {name: i for i, name in enumerate(names)}
        self._plan = float_plan(fixed)
        cmd = formats[index[OUTPUT]]
        self._low, self._high = float(cmd.min_value), float(cmd.max_value)
        self._scale = [float(formats[0].lsb), float(formats[1].lsb)]
        self._limits = [
            (fixed.input_formats[name].raw_min, fixed.input_formats[name].raw_max)
            for name in INPUTS
        ]
        self._labels = [fixed.input_formats[name].label for name in INPUTS]
        self._out_index = index[OUTPUT]
        self.reset()

    def reset(self) -> None:
        """Zero state and zero saturation count."""
        size = len(self.names)
        self._history = [[0.0] * size, [0.0] * size]
        self.events: dict[str, int] = {OUTPUT: 0}
        self.values: list[float] = [0.0] * size

    def step(self, reference: int, measured: int, check: bool = True) -> float:
        """The command value (saturated to the command format) for one sample's raw codes."""
        if check:
            self._check(reference, measured)
        history = self._history
        cur = [0.0] * len(self.names)
        cur[0], cur[1] = int(reference) * self._scale[0], int(measured) * self._scale[1]
        for node_index, terms, clamp in self._plan:
            acc = 0.0
            for signal, delay, gain in terms:
                acc += gain * (cur[signal] if delay == 0 else history[delay - 1][signal])
            if clamp is not None:
                acc = min(max(acc, -clamp), clamp)
            cur[node_index] = acc
        out = self._out_index
        if not self._low <= cur[out] <= self._high:
            self.events[OUTPUT] += 1
            cur[out] = min(max(cur[out], self._low), self._high)
        self._history = [cur, history[0]]
        self.values = cur
        return cur[out]


def simulate_bittrue(
    fixed: FixedDesign, reference: Sequence[int], measured: Sequence[int], trace: bool = False
) -> SimulationResult:
    """Raw command codes for raw input codes, exactly as the generated code computes them."""
    _check_inputs(fixed, reference, measured)
    stepper = BitTrueStepper(fixed)
    traces: dict[str, list[int]] | None = {n: [] for n in stepper.names} if trace else None
    out: list[int] = []
    for r_code, y_code in zip(reference, measured, strict=True):
        out.append(stepper.step(r_code, y_code, check=False))  # checked above
        if traces is not None:
            for name, value in zip(stepper.names, stepper.values, strict=True):
                traces[name].append(value)
    return SimulationResult(out, {k: v for k, v in stepper.events.items() if v}, traces)


def simulate_float(
    fixed: FixedDesign, reference: Sequence[int], measured: Sequence[int], trace: bool = False
) -> SimulationResult:
    """Command values (float64) of the same structure and coefficients, without rounding."""
    _check_inputs(fixed, reference, measured)
    stepper = FloatStepper(fixed)
    traces: dict[str, list[float]] | None = {n: [] for n in stepper.names} if trace else None
    out = np.empty(len(reference))
    for n, (r_code, y_code) in enumerate(zip(reference, measured, strict=True)):
        out[n] = stepper.step(r_code, y_code, check=False)  # checked above
        if traces is not None:
            for name, value in zip(stepper.names, stepper.values, strict=True):
                traces[name].append(value)
    saturations = stepper.events[OUTPUT]
    return SimulationResult(out, {OUTPUT: saturations} if saturations else {}, traces)
