"""Single-LSB mutants of the emitted arithmetic, and the models to run them on.

A certificate ("N samples bit-exact") is only as good as its vectors: vectors that cannot
tell a one-code change of a coefficient from the original would pass a C or VHDL file with
that change. :func:`schedule` reads the arithmetic the templates print
(:func:`nrcgen.codegen.arithmetic`): per node its terms (operand, delay, coefficient
code and the left shift that aligns it, printed as such in both languages), the
anti-windup clamp (code and shift too), the rounding shift and the overflow limits.
:func:`mutants` changes each printed integer by +1 and by -1; the saturation limits and
the wrap width only the C prints (the VHDL derives them from the word, which is also the
signal's width: a changed word there fails to elaborate rather than changing a result).

A mutant is a :class:`Schedule` with one integer changed; it is *killed* by a stream when
its command differs from the original's on at least one sample. Three engines give the
same results: :class:`FastBatch` runs many schedules of one structure over a stream in one
C kernel that takes them as data (``templates/c/mutants.c.j2``: compiled once per
compiler, not once per mutant), :class:`ReferenceBatch` in Python ints (its oracle, and
the engine without a compiler), and :func:`step_candidates` one sample for many candidate
inputs at once in numpy (the search of ``nrcgen.verify.vectors``; numpy so that the vectors do
not depend on whether a compiler exists).

Some mutants no input can kill: :func:`equivalent` proves those it can (an overflow limit
beyond the node's proven range; a one-term node whose value is the same for every operand
code in range), with the reason. The proof holds for inputs within
``fixed_point.input_bounds``, which the vectors respect.

A design with coefficient banks (issue 17) has one schedule per bank (:func:`schedules`:
the same datapath, each bank's codes and clamps) and a mutant is one per bank
(:attr:`Mutant.schedules`): a printed integer every bank shares (an alignment or rounding
shift, a limit, a code or clamp that is the same in every bank and printed once) changes
every bank's schedule; an entry of a per-bank table (a banked code or clamp) changes only
its bank's, and its name says the bank (``n6:nrc_allpass.code[0]+1``).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from nrcgen import __version__, codegen
from nrcgen.controller.program import INPUTS, OUTPUT
from nrcgen.errors import NrcgenError
from nrcgen.fixed.arithmetic import Rounding
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.sim import native
from nrcgen.sim.engine import _rounding_constants
from nrcgen.sim.native import Computed

#: Deepest delay the schedules use (the generated code keeps x[n-1] and x[n-2]).
MAX_DELAY = 2
_KERNEL = "nrcgen_mutants"
_I64 = ctypes.POINTER(ctypes.c_int64)
_I32 = ctypes.POINTER(ctypes.c_int32)
_TEMPLATE = "c/mutants.c.j2"


@dataclass(frozen=True)
class Term:
    """constant * signal[n - delay]: one product of a node's accumulator."""

    signal: int
    delay: int
    constant: int


@dataclass(frozen=True)
class Op:
    """One node as the generated code computes it.

    acc = sum of the terms; clamped to [clamp_low, clamp_high] (anti-windup, if ``clamp``);
    rounded by ``shift`` bits (0: none); then saturated to [low, high], or (``wrap`` not
    None) wrapped to ``wrap`` bits.
    """

    name: str
    terms: tuple[Term, ...]
    clamp: tuple[int, int] | None
    shift: int
    low: int
    high: int
    wrap: int | None


@dataclass(frozen=True)
class Schedule:
    """The generated controller as data: signals (inputs, then one per node) and nodes."""

    signals: tuple[str, ...]
    ops: tuple[Op, ...]
    rounding: Rounding
    input_words: tuple[int, ...]  # the input ports' words: |code| < 2^word

    @property
    def output(self) -> int:
        return self.signals.index(OUTPUT)


@dataclass(frozen=True)
class Mutant:
    """One printed integer changed by ``delta``: where it is and the schedule it gives.

    ``kind``: ``code`` (a term's coefficient code, or an exact gain), ``align`` (the left
    shift that aligns a product), ``clamp_low`` / ``clamp_high`` (an anti-windup clamp's
    code) and ``clamp_low_shift`` / ``clamp_high_shift`` (its shift), ``saturation_low``
    / ``saturation_high``, ``wrap`` (the width of the two's complement wrap) or ``shift``
    (the rounding shift). ``term``: the term's index in its node (code, align).
    ``targets``: the emitted languages that print it (``c``, ``vhdl``).

    With coefficient banks: ``schedules``, the mutant's schedule in every bank (bank 0
    first; one entry without banks), and ``bank``, the bank whose table entry it changes
    (None: an integer every bank shares, changed in all); ``schedule`` is the one of the
    bank it changes (bank 0's for a shared integer).
    """

    node: str
    kind: str
    term: int | None
    original: int
    delta: int
    targets: tuple[str, ...]
    what: str
    schedule: Schedule
    schedules: tuple[Schedule, ...] = ()
    bank: int | None = None
    bank_name: str = ""

    @property
    def name(self) -> str:
        """A short unique label, e.g. ``nrc_allpass.code[0]-1``; a bank's table entry
        with the bank's name first, ``n6:nrc_allpass.code[0]-1``."""
        index = "" if self.term is None else f"[{self.term}]"
        bank = "" if self.bank is None else f"{self.bank_name}:"
        return f"{bank}{self.node}.{self.kind}{index}{self.delta:+d}"

    def in_bank(self, bank: int) -> Schedule:
        """The mutant's schedule while coefficient bank ``bank`` runs."""
        return self.schedules[bank] if self.schedules else self.schedule


@dataclass(frozen=True)
class MutationCoverage:
    """Which single-LSB mutants a stream kills (``nrcgen.verify.vectors`` searches for it).

    ``total`` counts the mutants the stream must kill (all but the ``equivalent`` ones, each
    with the reason no input kills it); ``survivors`` names those it does not; ``first``
    gives, per killed mutant, the first sample whose command differs; ``added_samples``:
    the samples the search added; ``implementation``: what ran the mutants, ``fast`` (the C
    kernel) or ``reference``.
    """

    total: int
    killed: int
    survivors: tuple[str, ...]
    equivalent: tuple[tuple[str, str], ...]
    first: dict[str, int]
    added_samples: int
    implementation: Computed

    def to_dict(self) -> dict[str, object]:
        """report.json's ``fixed.mutation_coverage`` (docs/report.md)."""
        return {
            "mutants": self.total + len(self.equivalent),
            "killed": self.killed,
            "total": self.total,
            "survivors": list(self.survivors),
            "equivalent": len(self.equivalent),
            "equivalent_mutants": [
                {"mutant": name, "proof": _proof(name), "reason": why}
                for name, why in self.equivalent
            ],
            "equivalent_by_proof": {
                proof: sum(_proof(name) == proof for name, _ in self.equivalent)
                for proof in ("limit", "every_code")
            },
            "added_samples": self.added_samples,
        }


def _proof(name: str) -> str:
    """How :func:`equivalent` proved a mutant (by its name): ``limit`` or ``every_code``."""
    kind = name.split(".", 1)[1]  # a bank's name (an identifier) holds no dot
    return "limit" if kind.startswith(("saturation", "wrap")) else "every_code"


def schedule(fixed: FixedDesign) -> Schedule:
    """The arithmetic of the emitted C and VHDL, as the templates print it.

    Raises :class:`~nrcgen.errors.QuantizationError` for a design the generated code does not
    support (as :func:`nrcgen.codegen.render` does). A new schedule per call: the mutant
    search asks once and passes it on (:func:`equivalent`'s ``base``).
    """
    return _schedule(_printed(fixed), fixed)


def schedules(fixed: FixedDesign) -> tuple[Schedule, ...]:
    """The schedule of every coefficient bank (bank 0 first: :func:`schedule`; one entry
    for a design without banks): one datapath, each bank's codes and clamps."""
    printed = _printed(fixed)
    return tuple(_schedule(printed, fixed, bank) for bank in range(fixed.bank_count))


def _printed(fixed: FixedDesign) -> codegen.Arithmetic:
    """What the C and VHDL print, for a design they support."""
    codegen.limits.check(fixed, ("c",))
    return codegen.arithmetic(fixed)


def _schedule(printed: codegen.Arithmetic, fixed: FixedDesign, bank: int = 0) -> Schedule:
    signals = (*INPUTS, *(node.name for node in printed.nodes))
    index = {name: i for i, name in enumerate(signals)}
    ops = []
    for node in printed.nodes:
        terms = tuple(
            Term(index[t.operand], t.delay, t.constants[bank] if t.codes else t.constant)
            for t in node.terms
        )
        limit = node.clamps[bank] if node.clamps else node.clamp
        clamp = None if limit is None else (-limit, limit)
        word = node.fmt.word
        ops.append(
            Op(
                node.name,
                terms,
                clamp,
                node.shift,
                -(1 << (word - 1)),
                (1 << (word - 1)) - 1,
                word if node.overflow == "wrap" else None,
            )
        )
    words = tuple(fixed.fmt(name).word for name in INPUTS)
    return Schedule(signals, tuple(ops), fixed.rounding, words)


def _with_op(base: Schedule, position: int, op: Op) -> Schedule:
    ops = list(base.ops)
    ops[position] = op
    return replace(base, ops=tuple(ops))


def _with_constant(op: Op, term: int, constant: int) -> Op:
    terms = list(op.terms)
    terms[term] = replace(terms[term], constant=constant)
    return replace(op, terms=tuple(terms))


def _with_clamp(op: Op, sign: int, value: int) -> Op:
    """``op`` with its clamp's low (``sign`` -1) or high side at ``value``."""
    assert op.clamp is not None
    low, high = op.clamp
    return replace(op, clamp=(value, high) if sign < 0 else (low, value))


def mutants(fixed: FixedDesign) -> list[Mutant]:
    """Every single-LSB mutant of the emitted C and VHDL (+1 and -1 of each printed integer).

    Both languages print a term as its coefficient code and the left shift that aligns it
    (``(INT64_C(code) << shift)``; ``shift_left(resize(K * x, w), shift)``), and the clamp
    the same way: one mutant each, in both. The C alone prints the saturation limits and the
    wrap width. Two changes that give the same arithmetic are one mutant. Order: the
    schedule's nodes; per node its terms, then the clamp, limits and shift.

    With coefficient banks, a code or clamp that differs between banks is a per-bank table:
    one mutant per bank and change (banks in order); everything else is printed once and
    changes every bank (:class:`Mutant`).
    """
    printed = _printed(fixed)
    bases = tuple(_schedule(printed, fixed, b) for b in range(fixed.bank_count))
    names = printed.bank_names
    found: dict[tuple[Schedule, ...], Mutant] = {}

    def add(
        position: int,
        kind: str,
        term: int | None,
        original: int,
        delta: int,
        targets: tuple[str, ...],
        what: str,
        ops: Sequence[Op],
        bank: int | None = None,
    ) -> None:
        """``ops``: every bank's changed op (``bank``: only that bank's is changed)."""
        scheds = tuple(
            base if bank is not None and b != bank else _with_op(base, position, ops[b])
            for b, base in enumerate(bases)
        )
        if scheds == bases:
            return
        mutant = Mutant(
            bases[0].ops[position].name,
            kind,
            term,
            original,
            delta,
            targets,
            what,
            scheds[bank or 0],
            scheds,
            bank,
            "" if bank is None else names[bank],
        )
        found.setdefault(scheds, mutant)

    both = ("c", "vhdl")
    for position, node in enumerate(printed.nodes):
        op = bases[0].ops[position]
        each = [base.ops[position] for base in bases]  # the node in every bank
        for j, t in enumerate(node.terms):
            label = f"{t.coefficient} x {t.operand}"
            codes, align = t.codes or (t.code,), t.align
            for bank in range(len(bases)) if t.banked else (None,):
                for delta in (1, -1):
                    add(
                        position,
                        "code",
                        j,
                        codes[bank or 0],
                        delta,
                        both,
                        f"code of {label}",
                        [
                            _with_constant(o, j, (c + delta) << align)
                            for o, c in zip(each, codes, strict=True)
                        ],
                        bank,
                    )
            for delta in (1, -1) if align > 0 else ():
                add(
                    position,
                    "align",
                    j,
                    align,
                    delta,
                    both,
                    f"alignment shift of {label}",
                    [
                        _with_constant(o, j, c << (align + delta))
                        for o, c in zip(each, codes, strict=True)
                    ],
                )
        if op.clamp is not None and node.clamp_code is not None:  # both or neither
            clamp_codes, shift = node.clamp_codes or (node.clamp_code,), node.clamp_shift
            for side, sign in (("clamp_low", -1), ("clamp_high", 1)):
                for bank in range(len(bases)) if node.clamp_banked else (None,):
                    for delta in (1, -1):
                        add(
                            position,
                            side,
                            None,
                            sign * clamp_codes[bank or 0],
                            delta,
                            both,
                            "anti-windup clamp code",
                            [
                                _with_clamp(o, sign, (sign * c + delta) << shift)
                                for o, c in zip(each, clamp_codes, strict=True)
                            ],
                            bank,
                        )
                for delta in (1, -1) if shift > 0 else ():
                    add(
                        position,
                        f"{side}_shift",
                        None,
                        shift,
                        delta,
                        both,
                        "anti-windup clamp shift",
                        [
                            _with_clamp(o, sign, (sign * c) << (shift + delta))
                            for o, c in zip(each, clamp_codes, strict=True)
                        ],
                    )
        for delta in (1, -1):
            if op.wrap is None:
                add(
                    position,
                    "saturation_low",
                    None,
                    op.low,
                    delta,
                    ("c",),
                    "saturation limit",
                    [replace(o, low=o.low + delta) for o in each],
                )
                add(
                    position,
                    "saturation_high",
                    None,
                    op.high,
                    delta,
                    ("c",),
                    "saturation limit",
                    [replace(o, high=o.high + delta) for o in each],
                )
            else:
                word = op.wrap + delta
                low, high = -(1 << (word - 1)), (1 << (word - 1)) - 1
                add(
                    position,
                    "wrap",
                    None,
                    op.wrap,
                    delta,
                    ("c",),
                    "wrap width",
                    [replace(o, wrap=word, low=low, high=high) for o in each],
                )
        for delta in (1, -1) if op.shift > 0 else ():
            add(
                position,
                "shift",
                None,
                op.shift,
                delta,
                both,
                "rounding shift",
                [replace(o, shift=o.shift + delta) for o in each],
            )
    return list(found.values())


#: Largest operand range (codes each side) :func:`equivalent` checks value by value.
EXHAUSTIVE_MAX = 1 << 23


def code_bounds(fixed: FixedDesign) -> dict[str, tuple[int, int]]:
    """Per signal, the (lowest, highest) code it can take for inputs within
    ``input_bounds``, from the range proof: |x| <= its range bound (or clamp). With
    coefficient banks, the widest any bank's proof gives (the bound after a switch): an
    operand read after a switch was computed by the bank before it."""
    out = {}
    for name in INPUTS:
        fmt = fixed.input_formats[name]
        top = math.floor(fixed.input_bounds[name] / fmt.lsb)  # exact: a power of two
        out[name] = (max(fmt.raw_min, -top), min(fmt.raw_max, top))
    for index in range(fixed.bank_count):
        for node in fixed.bank(index).nodes:
            bound = math.floor(node.range_bound * 2.0**node.fmt.frac)
            if node.clamp_raw is not None:
                bound = min(bound, node.clamp_raw)
            bound = max(bound, out.get(node.name, (0, 0))[1])
            out[node.name] = (-bound, bound)
    return out


def node_output(op: Op, acc: np.ndarray, rounding: Rounding) -> np.ndarray:
    """A node's value for accumulators ``acc`` (int64 arrays; the caller keeps them and the
    rounding offset within int64)."""
    if op.clamp is not None:
        acc = np.clip(acc, op.clamp[0], op.clamp[1])
    if op.shift > 0:
        half, odd = _rounding_constants(op.shift, rounding)
        acc = (acc + half + (odd & (acc >> op.shift))) >> op.shift
    if op.wrap is not None:
        return ((acc - op.low) & ((1 << op.wrap) - 1)) + op.low
    return np.clip(acc, op.low, op.high)


def equivalent(
    fixed: FixedDesign,
    mutant: Mutant,
    bounds: dict[str, tuple[int, int]] | None = None,
    base: Schedule | Sequence[Schedule] | None = None,
) -> str | None:
    """Why no input within ``input_bounds`` can kill ``mutant``, or None.

    ``bounds``: per signal, the codes it provably stays within (default
    :func:`code_bounds`; ``nrcgen.verify.vectors`` passes tighter ones). ``base``: the
    original :func:`schedules` (default: read again; without banks also the one
    :func:`schedule`). A mutant of a design with banks is proven when it is in every bank
    whose schedule it changes. Two cases are proven, the rest the vectors must kill:

    * a changed overflow limit matters only where the node reaches it: with limits [L, H]
      and [L', H'], a value v before the overflow mode gives the same result in both
      unless v > min(H, H') or v < max(L, L'); a node proven to stay within [lo, hi]
      never gets there when hi <= min(H, H') and lo >= max(L, L');
    * a node of one term, c x: if c x and c' x give the same node value for every code x
      the operand can take (checked one by one, up to :data:`EXHAUSTIVE_MAX` codes), the
      change cannot show (a gain 2^23 - 1 against 2^23 - 2 followed by a 25-bit rounding
      shift, say).
    """
    bounds = bounds if bounds is not None else code_bounds(fixed)
    position = [op.name for op in mutant.schedule.ops].index(mutant.node)
    mutated = mutant.schedule.ops[position]
    if mutant.kind in ("saturation_low", "saturation_high", "wrap"):
        node = fixed.node(mutant.node)
        lo, hi = bounds[mutant.node]
        if hi > min(node.fmt.raw_max, mutated.high) or lo < max(node.fmt.raw_min, mutated.low):
            return None
        return (
            f"{node.name} stays within [{lo}, {hi}] codes (its proven range): it never "
            "reaches the changed limit"
        )
    if mutant.kind not in ("code", "align") or len(mutated.terms) != 1:
        return None
    if base is None:
        bases = schedules(fixed)
    else:
        bases = (base,) if isinstance(base, Schedule) else tuple(base)
    changed = mutant.schedules or (mutant.schedule,)
    if len(bases) != len(changed):
        raise ValueError(f"{len(bases)} original schedules for a mutant of {len(changed)} banks")
    reasons: list[str] = []
    for original, after in zip(bases, changed, strict=True):
        if original.ops[position] == after.ops[position]:
            continue  # the mutant leaves this bank alone
        signals = original.signals
        reason = _every_code(fixed, original.ops[position], after.ops[position], signals, bounds)
        if reason is None:
            return None
        if reason not in reasons:
            reasons.append(reason)
    return "; ".join(reasons) or None


def _every_code(
    fixed: FixedDesign,
    original: Op,
    mutated: Op,
    signals: tuple[str, ...],
    bounds: dict[str, tuple[int, int]],
) -> str | None:
    """:func:`equivalent`'s second case for one bank: the one-term node ``original`` and its
    change ``mutated`` give the same value for every operand code in range (the reason),
    or None."""
    term = mutated.terms[0]
    name = signals[term.signal]
    lo, hi = bounds[name]
    largest = max(abs(term.constant), abs(original.terms[0].constant)) * max(-lo, hi)
    if hi - lo > 2 * EXHAUSTIVE_MAX or largest + (1 << original.shift) >= 1 << 62:
        return None
    # a strided sample first: most changes show at once, and then the full check is spared
    for stride in (max((hi - lo) // 4096, 1), 1):
        x = np.arange(lo, hi + 1, stride, dtype=np.int64)
        before = node_output(original, original.terms[0].constant * x, fixed.rounding)
        after = node_output(mutated, term.constant * x, fixed.rounding)
        if not np.array_equal(before, after):
            return None
    return (
        f"{term.constant} x {name} and {original.terms[0].constant} x {name} give the same "
        f"{original.name} for every {name} in [{lo}, {hi}] codes (its proven range; checked "
        "one by one)"
    )


# ---------------------------------------------------------------------------------------
# Running schedules


def _state_size(sched: Schedule) -> int:
    return (MAX_DELAY + 1) * len(sched.signals)


class ReferenceBatch:
    """Schedules stepped in Python ints: the oracle of :class:`FastBatch` (the same methods
    and results), and the engine where no C compiler exists or a schedule does not fit it.
    """

    def __init__(self, schedules: Sequence[Schedule]) -> None:
        if not schedules:
            raise ValueError("a batch needs at least one schedule")
        self.variants = len(schedules)
        self.state_size = _state_size(schedules[0])
        self.nodes = len(schedules[0].ops)
        self._size = len(schedules[0].signals)
        self._out = schedules[0].output
        self._plans = []
        for sched in schedules:
            plan = []
            for op in sched.ops:
                half, odd = _rounding_constants(op.shift, sched.rounding)
                terms = tuple((t.delay * self._size + t.signal, t.constant) for t in op.terms)
                mask = 0 if op.wrap is None else (1 << op.wrap) - 1
                plan.append((terms, op, half, odd, mask))
            self._plans.append(plan)

    def zero_states(self) -> np.ndarray:
        """Zero states (Python ints: a mutant's node may be wider than int64_t)."""
        return np.zeros((self.variants, self.state_size), dtype=object)

    def _step(self, plan: list[Any], x: list[int], r: int, y: int) -> None:
        size = self._size
        x[0], x[1] = r, y
        for i, (terms, op, half, odd, mask) in enumerate(plan):
            acc = 0
            for j, gain in terms:
                acc += gain * x[j]
            if op.clamp is not None:
                acc = min(max(acc, op.clamp[0]), op.clamp[1])
            if op.shift > 0:
                acc = (acc + half + (odd & (acc >> op.shift))) >> op.shift
            if op.wrap is not None:
                acc = ((acc - op.low) & mask) + op.low
            else:
                acc = min(max(acc, op.low), op.high)
            x[len(INPUTS) + i] = acc
        x[2 * size : 3 * size] = x[size : 2 * size]
        x[size : 2 * size] = x[:size]

    def run(
        self,
        reference: Sequence[int] | np.ndarray,
        measured: Sequence[int] | np.ndarray,
        states: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`FastBatch.run`."""
        ref = [int(v) for v in reference]
        meas = [int(v) for v in measured]
        if len(ref) != len(meas):
            raise ValueError("reference and measured must have the same length")
        start = self.zero_states() if states is None else np.asarray(states)
        command = np.empty((self.variants, len(ref)), dtype=np.int64)
        after = np.empty(start.shape, dtype=object)
        slot = self._size + self._out
        for v, plan in enumerate(self._plans):
            x = [int(value) for value in start[v]]
            row = command[v]
            for k, (r, y) in enumerate(zip(ref, meas, strict=True)):
                self._step(plan, x, r, y)
                row[k] = x[slot]
            after[v] = x
        return command, after


def run_reference(sched: Schedule, reference: Sequence[int], measured: Sequence[int]) -> list[int]:
    """Command codes of one schedule from the zero state (Python ints)."""
    command, _ = ReferenceBatch([sched]).run(reference, measured)
    return [int(v) for v in command[0]]


def _accumulator_bound(sched: Schedule) -> int:
    """The largest |accumulator| (plus rounding offset) any node of ``sched`` can reach."""
    limits = [0] * len(sched.signals)
    limits[: len(INPUTS)] = [1 << word for word in sched.input_words]  # codes within the ports
    worst = 0
    for i, op in enumerate(sched.ops):
        acc = sum(abs(t.constant) * limits[t.signal] for t in op.terms)
        if op.clamp is not None:
            acc = min(acc, max(abs(op.clamp[0]), abs(op.clamp[1])))
        worst = max(worst, acc + (1 << op.shift))
        limits[len(INPUTS) + i] = max(-op.low, op.high)
    return worst


def fits_kernel(sched: Schedule) -> bool:
    """The C kernel computes ``sched`` exactly: every accumulator fits int64_t."""
    return _accumulator_bound(sched) < (1 << 63) and all(
        op.shift < 63 and (op.wrap is None or 1 <= op.wrap <= 63) for op in sched.ops
    )


class _Batch(ctypes.Structure):
    _fields_ = [
        ("variants", ctypes.c_int64),
        ("signals", ctypes.c_int64),
        ("nodes", ctypes.c_int64),
        ("terms", ctypes.c_int64),
        ("out_signal", ctypes.c_int64),
        ("rounding", ctypes.c_int32),
        ("term_start", ctypes.POINTER(ctypes.c_int64)),
        ("term_slot", ctypes.POINTER(ctypes.c_int64)),
        ("gain", ctypes.POINTER(ctypes.c_int64)),
        ("has_clamp", ctypes.POINTER(ctypes.c_int32)),
        ("clamp_low", ctypes.POINTER(ctypes.c_int64)),
        ("clamp_high", ctypes.POINTER(ctypes.c_int64)),
        ("shift", ctypes.POINTER(ctypes.c_int64)),
        ("wrap", ctypes.POINTER(ctypes.c_int64)),
        ("low", ctypes.POINTER(ctypes.c_int64)),
        ("high", ctypes.POINTER(ctypes.c_int64)),
    ]


_ROUNDING_CODE = {Rounding.TRUNCATE: 0, Rounding.ROUND_HALF_UP: 1, Rounding.ROUND_HALF_EVEN: 2}


def kernel() -> ctypes.CDLL:
    """The design-independent mutant kernel (compiled once per compiler)."""

    def configure(lib: ctypes.CDLL) -> None:
        run = getattr(lib, _KERNEL)
        run.argtypes = [ctypes.POINTER(_Batch), ctypes.c_int64, _I32, _I32, _I64, _I64]
        run.restype = None

    text = codegen.environment().get_template(_TEMPLATE).render(version=__version__)
    return native._load({f"{_KERNEL}.c": text}, _KERNEL, native.compiler(), configure)


def batch(schedules: Sequence[Schedule]) -> FastBatch | ReferenceBatch:
    """The C kernel where a compiler exists and every schedule fits it, else Python (the
    same results: only the time differs)."""
    if native.available() and all(fits_kernel(s) for s in schedules):
        return FastBatch(schedules)
    return ReferenceBatch(schedules)


def batches(groups: Sequence[Sequence[Schedule]]) -> list[FastBatch | ReferenceBatch]:
    """:func:`batch` of each group (one per coefficient bank: the same variants with that
    bank's schedules), all in one engine, so that the states one leaves the next takes."""
    fast = native.available() and all(fits_kernel(s) for group in groups for s in group)
    return [FastBatch(group) if fast else ReferenceBatch(group) for group in groups]


def _same_structure(schedules: Sequence[Schedule]) -> bool:
    first = schedules[0]
    shape = [(tuple((t.signal, t.delay) for t in op.terms)) for op in first.ops]
    return all(
        s.signals == first.signals
        and s.rounding == first.rounding
        and s.input_words == first.input_words
        and [(tuple((t.signal, t.delay) for t in op.terms)) for op in s.ops] == shape
        for s in schedules
    )


class FastBatch:
    """Schedules of one structure (the same terms, different integers) in the C kernel.

    Each must :func:`fit <fits_kernel>` it. States are arrays (variants x state, int64:
    x[n], x[n-1], x[n-2] of every signal).
    """

    def __init__(self, schedules: Sequence[Schedule]) -> None:
        if not schedules:
            raise ValueError("a batch needs at least one schedule")
        if not _same_structure(schedules) or not all(fits_kernel(s) for s in schedules):
            raise NrcgenError("the schedules differ in structure or do not fit int64_t")
        first = schedules[0]
        self.variants = len(schedules)
        self.state_size = _state_size(first)
        self.nodes = len(first.ops)
        size = len(first.signals)
        starts = [0]
        slots: list[int] = []
        for op in first.ops:
            slots.extend(t.delay * size + t.signal for t in op.terms)
            starts.append(len(slots))

        def per_node(get: Any, dtype: Any = np.int64) -> np.ndarray:
            return np.ascontiguousarray([[get(op) for op in s.ops] for s in schedules], dtype)

        gains = [[t.constant for op in s.ops for t in op.terms] for s in schedules]
        self._arrays = [
            np.ascontiguousarray(starts, np.int64),
            np.ascontiguousarray(slots or [0], np.int64),
            np.ascontiguousarray(gains if slots else [[0]] * len(schedules), np.int64),
            per_node(lambda op: op.clamp is not None, np.int32),
            per_node(lambda op: 0 if op.clamp is None else op.clamp[0]),
            per_node(lambda op: 0 if op.clamp is None else op.clamp[1]),
            per_node(lambda op: op.shift),
            per_node(lambda op: 0 if op.wrap is None else op.wrap),
            per_node(lambda op: op.low),
            per_node(lambda op: op.high),
        ]
        pointers = [a.ctypes.data_as(_I32 if a.dtype == np.int32 else _I64) for a in self._arrays]
        self._batch = _Batch(
            self.variants,
            size,
            self.nodes,
            len(slots),
            first.output,
            _ROUNDING_CODE[first.rounding],
            *pointers,
        )
        self._lib = kernel()

    def zero_states(self) -> np.ndarray:
        return np.zeros((self.variants, self.state_size), dtype=np.int64)

    def run(
        self,
        reference: Sequence[int] | np.ndarray,
        measured: Sequence[int] | np.ndarray,
        states: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Command codes (variants x samples) on the same codes from ``states`` (None:
        zero), and the states after the last sample."""
        ref = np.ascontiguousarray(reference, dtype=np.int32)
        meas = np.ascontiguousarray(measured, dtype=np.int32)
        if ref.shape != meas.shape or ref.ndim != 1:
            raise ValueError("reference and measured must be one-dimensional, of one length")
        state = self.zero_states() if states is None else np.array(states, np.int64, order="C")
        command = np.empty((self.variants, ref.size), dtype=np.int64)
        getattr(self._lib, _KERNEL)(
            ctypes.byref(self._batch),
            ref.size,
            ref.ctypes.data_as(_I32),
            meas.ctypes.data_as(_I32),
            state.ctypes.data_as(_I64),
            command.ctypes.data_as(_I64),
        )
        return command, state


def step_candidates(
    schedules: Sequence[Schedule],
    states: np.ndarray,
    reference: np.ndarray,
    measured: np.ndarray,
    accumulators: bool = False,
) -> Any:
    """One sample of each schedule for every candidate input pair: the signal values
    (candidates x schedules x signals) and, with ``accumulators``, each node's accumulator
    after the clamp (candidates x schedules x nodes). ``states``: one per schedule
    (schedules x state), or one per candidate and schedule (candidates x schedules x
    state). Numpy, the same on every machine (the search that uses it does not depend on a
    C compiler); int64 where every schedule :func:`fits <fits_kernel>` the C kernel, else
    Python ints."""
    dtype: Any = np.int64 if all(fits_kernel(s) for s in schedules) else object
    k = len(reference)
    size = len(schedules[0].signals)
    out = np.empty((k, len(schedules), size), dtype=dtype)
    accs = np.empty((k, len(schedules), size - len(INPUTS)), dtype=dtype)
    for v, sched in enumerate(schedules):
        state = np.asarray(states[:, v] if states.ndim == 3 else states[v], dtype=dtype)
        current: list[Any] = [
            np.asarray(reference, dtype=dtype),
            np.asarray(measured, dtype=dtype),
        ]
        for i, op in enumerate(sched.ops):
            acc: Any = np.zeros((), dtype=dtype)
            for term in op.terms:
                if term.delay == 0:
                    value = current[term.signal]
                else:
                    value = state[..., term.delay * size + term.signal]
                acc = acc + np.asarray(term.constant, dtype=dtype) * value
            if op.clamp is not None:
                acc = np.clip(acc, op.clamp[0], op.clamp[1])
            accs[:, v, i] = acc
            current.append(node_output(op, acc, sched.rounding))
        for j, signal in enumerate(current):
            out[:, v, j] = signal
    return (out, accs) if accumulators else out


def advance(states: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The states after a sample whose signal values are ``values`` (... x schedules x
    signals; ``states`` the same shape with the state last, or one state per schedule):
    x[n-2] <- x[n-1], x[n-1] <- the values (the current slot holds them too)."""
    size = values.shape[-1]
    previous = np.broadcast_to(states[..., size : 2 * size], values.shape)
    return np.concatenate([values, values, previous], axis=-1)
