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
    #: The code in every coefficient bank (bank 0's is ``code``; one entry without banks).
    codes: tuple[int, ...] = ()

    @property
    def constant(self) -> int:
        """The product's factor in accumulator units: code x 2^align."""
        return self.code << self.align

    @property
    def banked(self) -> bool:
        """The code differs between banks (the generated code selects it at run time;
        a code every bank shares is printed once, as without banks)."""
        return len(set(self.codes)) > 1

    @property
    def constants(self) -> tuple[int, ...]:
        """The product's factor in every bank."""
        return tuple(code << self.align for code in self.codes)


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
    #: The clamp (raw, and its code at ``clamp_shift``) in every bank (bank 0's first;
    #: empty without a clamp).
    clamps: tuple[int, ...] = ()
    clamp_codes: tuple[int, ...] = ()

    @property
    def clamp_banked(self) -> bool:
        """The clamp differs between banks."""
        return len(set(self.clamps)) > 1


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
    #: The coefficient banks' names (bank 0 first; one entry without banks).
    bank_names: tuple[str, ...] = ("nominal",)

    @property
    def bank_count(self) -> int:
        return len(self.bank_names)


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
    banks = [fixed.bank(i) for i in range(fixed.bank_count)]
    nodes = []
    for position, (node, qnode) in enumerate(zip(fixed.program.nodes, fixed.nodes, strict=True)):
        acc_frac, acc_bits = accumulator(qnode)
        terms = []
        for term in node.terms:
            coef = fixed.coefficients[term.coefficient] if term.coefficient else None
            frac = fixed.fmt(term.operand).frac + (coef.fmt.frac if coef else 0)
            name = term.coefficient
            codes = tuple(
                term.gain * (bank.coefficients[name].raw if name else 1) for bank in banks
            )
            terms.append(
                Term(
                    operand=term.operand,
                    delay=term.delay,
                    code=codes[0],
                    align=acc_frac - frac,
                    coefficient=term.coefficient or f"exact gain {term.gain}",
                    codes=codes,
                )
            )
        clamp = qnode.clamp_raw
        clamps: tuple[int, ...] = ()
        clamp_shift = 0
        if clamp is not None:
            clamps = tuple(bank.nodes[position].clamp_raw or 0 for bank in banks)
            clamp_shift = min(_trailing_zeros(c) for c in clamps)
        nodes.append(
            Node(
                name=node.name,
                section=node.section,
                fmt=qnode.fmt,
                rounded=node.rounded,
                range_bound=max(bank.nodes[position].range_bound for bank in banks),
                terms=tuple(terms),
                shift=acc_frac - qnode.fmt.frac,
                acc_bits=acc_bits,
                overflow="saturate" if node.name == OUTPUT else fixed.overflow.value,
                clamp=clamp,
                clamp_code=None if clamp is None else clamp >> clamp_shift,
                clamp_shift=clamp_shift,
                clamps=clamps,
                clamp_codes=tuple(c >> clamp_shift for c in clamps),
            )
        )
    history = [
        Delayed(name, d)
        for name, depth in sorted(fixed.program.max_delays.items())
        for d in range(1, depth + 1)
    ]
    history.sort(key=lambda h: -h.delay)  # stable: by name within one depth
    return Arithmetic(tuple(nodes), tuple(history), fixed.bank_labels)
