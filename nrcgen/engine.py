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

from collections.abc import Sequence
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


def simulate_bittrue(
    fixed: FixedDesign, reference: Sequence[int], measured: Sequence[int], trace: bool = False
) -> SimulationResult:
    """Raw command codes for raw input codes, exactly as the generated code computes them."""
    _check_inputs(fixed, reference, measured)
    names, steps = _compile(fixed)
    formats = [fixed.fmt(name) for name in names]
    rounding = fixed.rounding
    modes = [Overflow(fixed.overflow)] * len(names)
    modes[names.index(OUTPUT)] = Overflow.SATURATE
    size = len(names)
    history = [[0] * size, [0] * size]  # values at n-1 and n-2
    events = dict.fromkeys(names[len(INPUTS) :], 0)
    traces: dict[str, list[int]] | None = {n: [] for n in names} if trace else None
    out: list[int] = []
    out_index = names.index(OUTPUT)
    for r_code, y_code in zip(reference, measured, strict=True):
        cur = [0] * size
        cur[0], cur[1] = int(r_code), int(y_code)
        for step in steps:
            acc = 0
            for signal, delay, gain, shift in step.terms:
                value = cur[signal] if delay == 0 else history[delay - 1][signal]
                acc += (gain * value) << shift
            if step.clamp is not None:
                acc = min(max(acc, -step.clamp), step.clamp)
            value = shift_round(acc, step.shift, rounding) if step.shift else acc
            value, flagged = overflow(value, formats[step.index], modes[step.index])
            if flagged:
                events[names[step.index]] += 1
            cur[step.index] = value
        history = [cur, history[0]]
        out.append(cur[out_index])
        if traces is not None:
            for i, name in enumerate(names):
                traces[name].append(cur[i])
    return SimulationResult(out, {k: v for k, v in events.items() if v}, traces)


def simulate_float(
    fixed: FixedDesign, reference: Sequence[int], measured: Sequence[int], trace: bool = False
) -> SimulationResult:
    """Command values (float64) of the same structure and coefficients, without rounding."""
    _check_inputs(fixed, reference, measured)
    names, steps = _compile(fixed)
    formats = [fixed.fmt(name) for name in names]
    coeff_value = {c.name: c.quantized for c in fixed.coefficients.values()}
    index = {name: i for i, name in enumerate(names)}
    program = fixed.program
    plan = []
    for node, step in zip(program.nodes, steps, strict=True):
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
    cmd = formats[index[OUTPUT]]
    low, high = float(cmd.min_value), float(cmd.max_value)
    scale = [float(formats[0].lsb), float(formats[1].lsb)]
    size = len(names)
    history = [[0.0] * size, [0.0] * size]
    traces: dict[str, list[float]] | None = {n: [] for n in names} if trace else None
    out = np.empty(len(reference))
    out_index = index[OUTPUT]
    saturations = 0
    for n, (r_code, y_code) in enumerate(zip(reference, measured, strict=True)):
        cur = [0.0] * size
        cur[0], cur[1] = int(r_code) * scale[0], int(y_code) * scale[1]
        for node_index, terms, clamp in plan:
            acc = 0.0
            for signal, delay, gain in terms:
                acc += gain * (cur[signal] if delay == 0 else history[delay - 1][signal])
            if clamp is not None:
                acc = min(max(acc, -clamp), clamp)
            cur[node_index] = acc
        if not low <= cur[out_index] <= high:
            saturations += 1
            cur[out_index] = min(max(cur[out_index], low), high)
        history = [cur, history[0]]
        out[n] = cur[out_index]
        if traces is not None:
            for i, name in enumerate(names):
                traces[name].append(cur[i])
    return SimulationResult(out, {OUTPUT: saturations} if saturations else {}, traces)
