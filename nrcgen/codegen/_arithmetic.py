"""The integer arithmetic every target prints, computed once per design.

Per node: each term as its code (gain x coefficient code) and the left shift that aligns
the product (``constant`` = code x 2^align), the anti-windup clamp the same way (code and
shift), the right shift to the node's LSB, the accumulator width and the overflow mode.
The language modules (:mod:`~nrcgen.codegen.c`, :mod:`~nrcgen.codegen.vhdl`,
:mod:`~nrcgen.codegen.labview`) print these integers; :mod:`nrcgen.verify.mutation` changes
each by one code. No overflow inside a node: its accumulator width is proven
(:mod:`nrcgen.fixed.quantize`), and :mod:`~nrcgen.codegen.limits` checks it against the
64 bits of the generated C.
"""

from __future__ import annotations

from dataclasses import dataclass

from nrcgen.controller.program import OUTPUT
from nrcgen.fixed.arithmetic import FxFormat
from nrcgen.fixed.quantize import FixedDesign, QNode


@dataclass(frozen=True)
class Term:
    """``code x operand[n - delay]``, shifted left by ``align`` into the accumulator."""

    operand: str
    delay: int
    code: int
    align: int
    coefficient: str  # the coefficient's name, or "exact gain G"

    @property
    def constant(self) -> int:
        """The product's factor in accumulator units: code x 2^align."""
        return self.code << self.align


@dataclass(frozen=True)
class Node:
    """One node as the generated code computes it: the exact sum of its terms, clamped to
    +-``clamp`` (anti-windup; ``clamp_code`` x 2^``clamp_shift``), shifted right by
    ``shift`` with the design's rounding, then saturated or wrapped to ``fmt``."""

    name: str
    section: str
    fmt: FxFormat
    rounded: bool
    range_bound: float
    terms: tuple[Term, ...]
    shift: int
    acc_bits: int
    overflow: str  # "saturate" or "wrap"
    clamp: int | None
    clamp_code: int | None
    clamp_shift: int


@dataclass(frozen=True)
class Delayed:
    """``signal[n - delay]``: one word of the controller's state."""

    signal: str
    delay: int


@dataclass(frozen=True)
class Arithmetic:
    """The nodes in the order they are computed, and the state: every delayed signal,
    deepest first (the order the generated code shifts the history in)."""

    nodes: tuple[Node, ...]
    history: tuple[Delayed, ...]


def accumulator(qnode: QNode) -> tuple[int, int]:
    """(fraction bits, width) of a node's accumulator in the generated code.

    A node whose LSB is finer than its accumulator's gets an exact left shift in the
    model: it is folded into the constants, so the generated code only ever shifts right;
    one more bit holds the rounding offset.
    """
    acc_frac = max(qnode.accumulator_frac, qnode.fmt.frac)
    widened = acc_frac - qnode.accumulator_frac
    return acc_frac, max(qnode.accumulator_bits + widened, qnode.fmt.word) + 1


def _trailing_zeros(value: int) -> int:
    return (value & -value).bit_length() - 1 if value else 0


def arithmetic(fixed: FixedDesign) -> Arithmetic:
    """The arithmetic of ``fixed`` as the generated code performs it (no limits checked:
    :func:`nrcgen.codegen.limits.problems` says whether the generated code supports it)."""
    nodes = []
    for node, qnode in zip(fixed.program.nodes, fixed.nodes, strict=True):
        acc_frac, acc_bits = accumulator(qnode)
        terms = []
        for term in node.terms:
            coef = fixed.coefficients[term.coefficient] if term.coefficient else None
            frac = fixed.fmt(term.operand).frac + (coef.fmt.frac if coef else 0)
            terms.append(
                Term(
                    operand=term.operand,
                    delay=term.delay,
                    code=term.gain * (coef.raw if coef else 1),
                    align=acc_frac - frac,
                    coefficient=term.coefficient or f"exact gain {term.gain}",
                )
            )
        clamp = qnode.clamp_raw
        clamp_shift = 0 if clamp is None else _trailing_zeros(clamp)
        nodes.append(
            Node(
                name=node.name,
                section=node.section,
                fmt=qnode.fmt,
                rounded=node.rounded,
                range_bound=qnode.range_bound,
                terms=tuple(terms),
                shift=acc_frac - qnode.fmt.frac,
                acc_bits=acc_bits,
                overflow="saturate" if node.name == OUTPUT else fixed.overflow.value,
                clamp=clamp,
                clamp_code=None if clamp is None else clamp >> clamp_shift,
                clamp_shift=clamp_shift,
            )
        )
    history = [
        Delayed(name, d)
        for name, depth in sorted(fixed.program.max_delays.items())
        for d in range(1, depth + 1)
    ]
    history.sort(key=lambda h: -h.delay)  # stable: by name within one depth
    return Arithmetic(tuple(nodes), tuple(history))
