"""The shared-mac architecture: the controller as microcode for one multiply-accumulate unit.

One multiplier (:data:`MAC`: a signed 42 x 35 product from a cascade of four DSP48E1, no
fabric adders) and one accumulator compute every product of the program, one per clock,
so the hardware uses the cycles of the sample period, not area. :func:`build_schedule` is
a pure function from a :class:`~nrcgen.quantize.FixedDesign` to a :class:`Schedule`:

* **Register file.** Every signal that a term reads lives in one RAM of 35-bit words at
  address ``{word, slot}``, ``slot = (sample - delay) mod 4``: history needs no copy, and
  a read of ``x[n - d]`` before the ``d``-th sample after reset reads zero. A signal of up
  to 35 bits is one word; a wider one is split into 34-bit unsigned words and a signed top
  word (:func:`operand_word`). The constants 1 and 2^33 (for the clamp) are words too.
* **No shifter.** A term ``code * x << t`` (t: the term's alignment in the node's
  accumulator) becomes one product per word, ``C * x_k`` with the alignment pre-shifted
  into the coefficient word ``C = code << (t + 34 k - o)`` (exact; it fits the 42-bit
  port), added at one of a few fixed offsets ``o`` (:attr:`Schedule.offsets`; the
  examples need only 0): the accumulator adds the product as it is.
* **Fixed output positions.** Every rounded node's coefficients are scaled so that its
  LSB lands on the same accumulator bit (:attr:`Schedule.round_position`, a multiple of
  34); exact nodes keep bit 0. A node's words are then read from two fixed positions.
* **Rounding.** The accumulator starts a rounded node at ``2^(position - 1)`` (half-up),
  so the value is ``acc[.. : position]``; for half-even a tie (``acc[position - 1 : 0]
  == 0``) clears the value's LSB. Truncate starts at zero.
* **Integrator clamp** in the accumulator: with ``high``/``low`` the clamp and the word's
  range intersected, constant products add ``-high``, then a conditional clear gives
  ``min(acc, 0)``; add ``high - low``, clear to ``max(acc, 0)``; add ``low``: the sum is
  ``min(max(sum, low), high)`` (clamped nodes do not round).
* **Saturation / wrap per word** from masks in the microcode: the node overflows iff a
  bit at or above its MSB differs from the sign (one OR per distinct MSB position,
  :attr:`Schedule.thresholds`); a word's bits at or above the MSB take the extension bit
  (the sign, or for a wrap the bit at the MSB), the others the value, or its complement
  if the node overflowed (the word's maximum or minimum).

Timing (edges after the one that takes ``in_valid``): an operation issued at edge t reads
the register file at t, the multiplier registers its operands at t+1 and its four partial
products at t+2, the cascade's sum is registered at t+3 and accumulated at t+4; the node's
last operation captures the sum in the value register at t+4, which writes the node's
words at t+5, t+6, ...; a word written at edge w is read from w+1 on. The inputs are
written at edges 1 (reference) and 2 (measured). The latency (in_valid to out_valid,
counted as the testbenches count it) is the command's output edge + 1.

The microcode (:attr:`Schedule.words`) holds, for each edge, the fields every pipeline
stage uses at that edge; :class:`ScheduleModel` interprets the same words edge by edge as
the HDL does.

**Coefficient banks** (issue 17, docs/hardware.md): one schedule serves every bank. Its
structure (operations, chunks, offsets, clamp constants, edges) is what all banks' codes
need together: a term is left out only if its code is zero in every bank, a wide code is
split at the same shifts in every bank, the offsets serve every bank's products. The
microcode of a banked design then has no coefficient field: a coefficient ROM holds every
bank's coefficient per edge (:attr:`Schedule.coefficients`, address ``{bank, pc}``),
read in the same clock as the microcode word, so the latency is the same as with one
bank. The clamp is products with constant words, so a bank's clamp is in its
coefficients too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from nrcgen.codegen._arithmetic import Node, arithmetic
from nrcgen.controller.program import INPUTS, OUTPUT
from nrcgen.design.schema import Overflow, Rounding
from nrcgen.errors import QuantizationError
from nrcgen.fixed.quantize import FixedDesign


@dataclass(frozen=True)
class Multiplier:
    """The signed ``a_bits`` x ``b_bits`` multiplier of ``dsp`` DSP slices: the coefficient
    on A (``split`` unsigned low bits and a signed high part) and the register-file word on
    B (the same split), summed by the slices' cascade (``P >> 17``)."""

    name: str = "DSP48E1"
    dsp: int = 4
    a_bits: int = 42
    b_bits: int = 35
    split: int = 17

    @property
    def product_bits(self) -> int:
        return self.a_bits + self.b_bits


MAC = Multiplier()
#: Bits of a lower (unsigned) register-file word; the top word of a signal is signed.
WORD_STEP = MAC.b_bits - 1
#: Edges from an operation's issue to: its read, the multiplier's operand registers, its
#: partial products, the cascade's sum, the accumulator (and the value register, for a
#: node's last operation).
PIPELINE = {"read": 0, "operands": 1, "products": 2, "sum": 3, "accumulate": 4}
#: An operation reads a value written at edge w from edge w + 1 on.
READ_AFTER_WRITE = 1
#: Edges at which the inputs are written (both are captured with in_valid).
INPUT_WRITE = {"reference": 1, "measured": 2}
SLOTS = 4  # history slots per signal: delays 0..2 (engine) need 3, 4 keeps it a bit field
MAX_DELAY = 2
#: The list scheduler's rules; the schedule with the shortest latency is kept.
SCHEDULING_RULES = ("bubbles", "priority")
#: Values of the constant words (the clamp adds constants as products with them).
ONE, BIG = 1, 1 << 33


def fits_signed(value: int, bits: int) -> bool:
    return -(1 << (bits - 1)) <= value < (1 << (bits - 1))


def headroom(code: int, bits: int = MAC.a_bits) -> int:
    """The largest r with ``code << r`` within ``bits`` signed bits (code != 0), or -1."""
    r = bits - 1 - abs(code).bit_length()
    if fits_signed(code << (r + 1), bits):
        return r + 1  # -2^g reaches the most negative value
    return r if r >= 0 and fits_signed(code << r, bits) else -1


def operand_words(bits: int, multiplier: Multiplier = MAC) -> int:
    """Register-file words of a ``bits``-bit signed signal."""
    if bits <= multiplier.b_bits:
        return 1
    return 1 + math.ceil((bits - multiplier.b_bits) / (multiplier.b_bits - 1))


def operand_word(value: int, k: int, words: int, multiplier: Multiplier = MAC) -> int:
    """Word ``k`` of ``words`` of a signed value: 34 unsigned bits, the top word signed;
    ``sum(word_k << (34 k)) == value``."""
    step = multiplier.b_bits - 1
    shifted = value >> (step * k)
    if k < words - 1:
        return shifted & ((1 << step) - 1)
    if not fits_signed(shifted, multiplier.b_bits):
        raise ValueError(f"top word {shifted} does not fit {multiplier.b_bits} signed bits")
    return shifted


def cascade_product(a: int, b: int, multiplier: Multiplier = MAC) -> int:
    """``a * b`` as the four-slice cascade computes it (the HDL's ``s1 .. s4``): each
    slice's ports and its 48-bit sum are checked, so a value the slices cannot hold fails."""
    m = multiplier
    if not fits_signed(a, m.a_bits) or not fits_signed(b, m.b_bits):
        raise ValueError(f"{a} x {b} does not fit the {m.a_bits} x {m.b_bits} multiplier")
    low = (1 << m.split) - 1
    a_lo, a_hi = a & low, a >> m.split
    b_lo, b_hi = b & low, b >> m.split
    assert fits_signed(a_hi, 25) and fits_signed(b_hi, 18), (a, b)
    s1 = a_lo * b_lo
    s2 = a_hi * b_lo + (s1 >> m.split)
    s3 = a_lo * b_hi + s2
    s4 = a_hi * b_hi + (s3 >> m.split)
    for s in (s1, s2, s3, s4):
        assert fits_signed(s, 48), (a, b)
    top = m.product_bits - 2 * m.split
    assert fits_signed(s4, top), (a, b)
    return (s4 << (2 * m.split)) + ((s3 & low) << m.split) + (s1 & low)


def wrap_signed(value: int, bits: int) -> int:
    value &= (1 << bits) - 1
    return value - (1 << bits) if value >> (bits - 1) else value


@dataclass(frozen=True)
class RegWord:
    """One register-file word: word ``k`` of ``signal`` (or a constant)."""

    id: int
    signal: str
    k: int
    words: int
    constant: int | None = None


@dataclass(frozen=True)
class MacOp:
    """One issue slot: the product ``coef * word[n - delay]`` added at ``offsets[offset]``."""

    edge: int  # the edge of its register-file read
    node: int  # index into Schedule.posts
    word: int  # register-file word id
    delay: int  # samples back (0..2)
    coef: int  # the coefficient word (42-bit signed)
    offset: int  # index into Schedule.offsets
    cmin: bool  # after adding: clear if the sum is >= 0 (min(sum, 0))
    cmax: bool  # after adding: clear if the sum is < 0 (max(sum, 0))
    last: bool  # the node's last operation: capture and restart the accumulator
    term: str  # what it computes, for comments
    #: The coefficient word in every coefficient bank (bank 0's is ``coef``).
    coefs: tuple[int, ...] = ()


@dataclass(frozen=True)
class WordWrite:
    """One write of the value register into the register file (or the command output)."""

    edge: int
    name: str  # node or input
    word: int | None  # register-file word id (None: the command output)
    position: int  # index into Schedule.positions: the value bit of the word's bit 0
    mask_from: int  # word bits >= mask_from take the extension bit (35: none)
    lower: bool  # a lower word: bit 34 is 0
    group: int | None  # index into Schedule.thresholds (saturation), None: no overflow
    extension: int  # index into Schedule.extensions: the value bit bits >= mask_from take
    tie: bool  # half-even: a tie clears bit 0
    input: bool  # an input (captured at edge 0 or 1), not a node


@dataclass(frozen=True)
class NodePost:
    """A node's frame and post-processing, and where it goes (the clamp: bank 0's; every
    bank's is in its coefficients, :attr:`MacOp.coefs`)."""

    name: str
    index: int
    word: int
    shift: int  # LSBs the model's rounding drops (s)
    position: int  # accumulator bit of the node's LSB (0 or Schedule.round_position)
    clamp: int | None  # integrator clamp (the model's, in the node's raw units)
    low: int | None  # the clamp of the sum, intersected with the word's range
    high: int | None
    wrap: bool  # the word wraps (else it saturates)
    raw_min: int
    raw_max: int
    words: tuple[int, ...]  # register-file word ids (empty: the command or an unread node)
    last_op: int  # issue edge of its last operation
    capture: int  # edge at which the value register takes its sum
    ops: int


@dataclass(frozen=True)
class Schedule:
    """The shared-mac program of one design (see the module docstring)."""

    name: str
    multiplier: Multiplier
    regwords: tuple[RegWord, ...]
    ops: tuple[MacOp, ...]  # in issue order, edges strictly increasing
    writes: tuple[WordWrite, ...]  # in edge order
    posts: tuple[NodePost, ...]  # in the order of the program's nodes
    acc_bits: int
    round_position: int  # 0: no node rounds
    half: bool  # rounded nodes start at 2^(round_position - 1) (not truncate)
    half_even: bool
    first_half: bool  # the accumulator's start after reset (the first node rounds)
    offsets: tuple[int, ...]  # product offsets in the accumulator
    stage: WriteStage
    input_bits: int  # the value register's bits that take the inputs
    latency: int  # in_valid to out_valid (clock cycles)
    cycles_per_sample: int
    clock_hz: float
    sample_time_s: float
    rounding: str
    fields: dict[str, tuple[int, int]] = field(default_factory=dict)  # name -> (lsb, width)
    words: tuple[int, ...] = ()  # the microcode, index = edge (0 and the last: zero)
    #: The coefficient banks' names (bank 0 first; one entry without banks).
    bank_names: tuple[str, ...] = ("nominal",)
    #: Banked designs: per bank, the coefficient the multiplier's operand stage takes at
    #: each edge (index = edge, as :attr:`words`); without banks empty (the microcode's
    #: ``coef`` field holds it).
    coefficients: tuple[tuple[int, ...], ...] = ()

    @property
    def bank_count(self) -> int:
        return len(self.bank_names)

    @property
    def positions(self) -> tuple[int, ...]:
        """Value-register bits a written word's bit 0 can come from."""
        return self.stage.positions

    @property
    def thresholds(self) -> tuple[int, ...]:
        """Value-register bits of the saturating nodes' MSBs (ascending)."""
        return self.stage.thresholds

    @property
    def extensions(self) -> tuple[int, ...]:
        """Value-register bits a word's high bits may be extended from."""
        return self.stage.extensions

    @property
    def out_edge(self) -> int:
        """The edge at which the command is output (the last microcode word)."""
        return self.latency - 1

    @property
    def last_issue(self) -> int:
        return self.ops[-1].edge

    @property
    def nops(self) -> int:
        """Idle issue slots between the first and the last operation."""
        return self.last_issue - self.ops[0].edge + 1 - len(self.ops)


def cycles_per_sample(clock_hz: float, sample_time_s: float) -> int:
    """floor(clock_hz * sample_time_s): the clock cycles one sample period holds."""
    return math.floor(clock_hz * sample_time_s + 1e-9)


@dataclass(frozen=True)
class _Part:
    """An operation before timing: ``code << sigma`` times a word (or a constant op), with
    the code of every coefficient bank."""

    word: int
    delay: int
    codes: tuple[int, ...]
    sigma: int  # the product's total left shift in the accumulator
    label: str
    cmin: bool = False
    cmax: bool = False
    fixed_order: bool = False  # a clamp constant: after the products, in order


#: Bits of a wide code's low chunks (a code wider than the coefficient port is split).
CODE_CHUNK = 24


def code_chunks(code: int, bits: int = MAC.a_bits) -> list[tuple[int, int]]:
    """``code`` as (chunk, shift) with ``sum(chunk << shift) == code``: itself if it fits
    ``bits`` signed bits, else 24-bit unsigned chunks and a signed top one (each a product
    with room for 17 bits of alignment)."""
    return [(chunks[0], shift) for chunks, shift in bank_chunks((code,), bits)]


def _chunk_count(code: int) -> int:
    """Chunks of the 24-bit split of ``code`` (the top one a signed 25-bit value)."""
    count = 1
    while not fits_signed(code, CODE_CHUNK + 1):
        code >>= CODE_CHUNK
        count += 1
    return count


def bank_chunks(
    codes: tuple[int, ...], bits: int = MAC.a_bits
) -> list[tuple[tuple[int, ...], int]]:
    """:func:`code_chunks` of every bank's code at common shifts: (the chunk of every bank,
    shift); the split of the widest code, a chunk kept where some bank's is non-zero."""
    if all(fits_signed(code, bits) for code in codes):
        return [(codes, 0)]
    count = max(_chunk_count(code) for code in codes)
    low = (1 << CODE_CHUNK) - 1
    splits = [
        [(code >> (CODE_CHUNK * j)) & low for j in range(count - 1)]
        + [code >> (CODE_CHUNK * (count - 1))]
        for code in codes
    ]
    chunks = [(tuple(split[j] for split in splits), CODE_CHUNK * j) for j in range(count)]
    return [(chunk, shift) for chunk, shift in chunks if any(chunk)]


def product_demand(code: int, sigma: int, bits: int = MAC.a_bits) -> tuple[int, int]:
    """The offsets a product ``code << sigma`` may be added at: ``[low, sigma]``, where
    ``code << (sigma - offset)`` still fits the ``bits``-bit coefficient port."""
    r = headroom(code, bits)
    if r < 0:
        raise ValueError(f"{code} does not fit {bits} signed bits")
    return max(0, sigma - r), sigma


def choose_offsets(demands: list[tuple[int, int]]) -> tuple[int, ...]:
    """The fewest product offsets that serve every demand (greedy by the right end: each
    closed interval holds one of them); (0,) if there is none."""
    points: list[int] = []
    for low, high in sorted(demands, key=lambda i: i[1]):
        if not any(low <= p <= high for p in points):
            points.append(high)
    return tuple(sorted(points)) or (0,)


def place_product(
    code: int, sigma: int, offsets: tuple[int, ...], bits: int = MAC.a_bits
) -> tuple[int, int]:
    """(offset index, coefficient word) of ``code << sigma``: the largest offset not above
    sigma, the rest of the shift pre-aligned into the coefficient (exact)."""
    index = max(j for j, o in enumerate(offsets) if o <= sigma)
    coef = code << (sigma - offsets[index])
    if not fits_signed(coef, bits):
        raise ValueError(f"{code} << {sigma} has no offset in {offsets}")
    return index, coef


def _constant_parts(
    values: tuple[int, ...], one: int, big: int, label: str
) -> list[tuple[tuple[int, ...], int]]:
    """Every bank's ``value`` as (coefficients, constant word) products, the same products
    in every bank: C x 1, C x 2^33 or both."""
    if all(fits_signed(value, MAC.a_bits) for value in values):
        return [(values, one)]
    if all(value % BIG == 0 and fits_signed(value // BIG, MAC.a_bits) for value in values):
        return [(tuple(value // BIG for value in values), big)]
    highs = tuple(value >> 33 for value in values)
    for value, high in zip(values, highs, strict=True):
        if not fits_signed(high, MAC.a_bits):
            raise QuantizationError(f"{label}: the clamp constant {value} is too wide")
    lows = tuple(value - (high << 33) for value, high in zip(values, highs, strict=True))
    return [(lows, one), (highs, big)]


def build_schedule(fixed: FixedDesign, clock_hz: float) -> Schedule:
    """The shared-mac schedule of ``fixed`` (from the per-node shifts, accumulator widths,
    alignments and clamps of :func:`~nrcgen.codegen._arithmetic.arithmetic`)."""
    m = MAC
    program = arithmetic(fixed)
    nodes = program.nodes
    banks = program.bank_count
    names = [n.name for n in nodes]
    shifts = [n.shift for n in nodes]
    top_shift = max(shifts, default=0)
    round_position = WORD_STEP * math.ceil(top_shift / WORD_STEP) if top_shift > 0 else 0
    node_position = [round_position if s > 0 else 0 for s in shifts]
    acc_bits = 1 + max(
        p - s + n.acc_bits for p, s, n in zip(node_position, shifts, nodes, strict=True)
    )
    rounding = Rounding(fixed.rounding)
    wrap_mode = Overflow(fixed.overflow) is Overflow.WRAP
    # the register file: every word of every signal a term reads, then the constants
    read = {t.operand for n in nodes for t in n.terms}
    stored = [name for name in (*INPUTS, *names) if name in read]
    regwords: list[RegWord] = []
    word_ids: dict[tuple[str, int], int] = {}
    widths: dict[str, int] = {}
    for name in stored:
        fmt = fixed.fmt(name)
        if not fmt.signed:
            raise QuantizationError(f"fixed_point.{name}: the hardware ports are signed")
        if name in INPUTS and operand_words(fmt.word) > 1:
            raise QuantizationError(
                f"fixed_point.{name}.word: the shared-mac takes inputs of at most "
                f"{MAC.b_bits} bits, not {fmt.word}"
            )
        widths[name] = fmt.word
        count = operand_words(fmt.word)
        for k in range(count):
            word_ids[(name, k)] = len(regwords)
            regwords.append(RegWord(len(regwords), name, k, count))
    any_clamp = any(n.clamp is not None for n in nodes)
    one = big = -1
    if any_clamp:
        one = len(regwords)
        regwords.append(RegWord(one, "one", 0, 1, ONE))
        big = len(regwords)
        regwords.append(RegWord(big, "big", 0, 1, BIG))
    # the operations of every node, before timing
    node_parts: list[list[_Part]] = []
    demands: list[tuple[int, int]] = [(0, 0)] if any_clamp else []
    posts_draft: list[dict[str, object]] = []
    for i, node in enumerate(nodes):
        parts: list[_Part] = []
        frame = node_position[i] - shifts[i]
        for index, t in enumerate(node.terms):
            delay = t.delay
            if delay > MAX_DELAY:
                raise QuantizationError(f"node {node.name!r}: delay {delay} > {MAX_DELAY}")
            codes = t.codes
            if not any(codes):
                continue
            code = f"{t.coefficient} (per bank)" if t.banked else str(t.code)
            label = f"{node.name}.{index}: {code} * {t.operand}[n-{delay}]"
            count = operand_words(widths[t.operand])
            for chunk, chunk_shift in bank_chunks(codes):
                for k in range(count):
                    sigma = t.align + frame + chunk_shift + WORD_STEP * k
                    if sigma >= acc_bits:
                        continue  # a multiple of 2^acc_bits: nothing modulo the accumulator
                    # a zero code fits any offset: only the others ask for one
                    demands.extend(product_demand(c, sigma) for c in chunk if c != 0)
                    word = word_ids[(t.operand, k)]
                    parts.append(_Part(word, delay, chunk, sigma, f"{label} word {k}"))
        clamp = node.clamp
        fmt = fixed.node(node.name).fmt
        wraps = wrap_mode and node.name != OUTPUT
        low: int | None = None
        high: int | None = None
        if clamp is not None:
            if shifts[i] > 0:
                raise QuantizationError(
                    f"node {node.name!r}: a clamped node that also rounds is not supported "
                    "by the shared-mac architecture"
                )
            if wraps:  # clamp, then wrap to the word
                lows = tuple(-c for c in node.clamps)
                highs = node.clamps
            else:  # clamp then saturate: the intersection of the two ranges
                lows = tuple(max(-c, fmt.raw_min) for c in node.clamps)
                highs = tuple(min(c, fmt.raw_max) for c in node.clamps)
            low, high = lows[0], highs[0]
            for values, flag in (
                (tuple(-h for h in highs), "cmin"),
                (tuple(h - lo for h, lo in zip(highs, lows, strict=True)), "cmax"),
                (lows, ""),
            ):
                constants = _constant_parts(values, one, big, f"node {node.name!r}")
                for j, (coefs, word) in enumerate(constants):
                    end = j == len(constants) - 1
                    shown = "(per bank)" if len(set(coefs)) > 1 else coefs[0]
                    parts.append(
                        _Part(
                            word,
                            0,
                            coefs,
                            0,
                            f"{node.name}: clamp constant {shown} x {regwords[word].constant}",
                            cmin=end and flag == "cmin",
                            cmax=end and flag == "cmax",
                            fixed_order=True,
                        )
                    )
        if not parts:  # every term vanishes: a multiply by zero gives the node its clear
            first = node.terms[0]
            word = word_ids[(first.operand, 0)]
            parts = [_Part(word, first.delay, (0,) * banks, 0, f"{node.name}: 0")]
            demands.append((0, 0))
        node_parts.append(parts)
        posts_draft.append(
            {
                "name": node.name,
                "index": i,
                "word": fmt.word,
                "shift": shifts[i],
                "position": node_position[i],
                "clamp": clamp,
                "low": low,
                "high": high,
                "wrap": wraps,
                "raw_min": fmt.raw_min,
                "raw_max": fmt.raw_max,
                "words": tuple(
                    word_ids[(node.name, k)]
                    for k in range(operand_words(fmt.word))
                    if (node.name, k) in word_ids
                ),
            }
        )
    offsets = choose_offsets(demands)
    timed_nodes, latency = min(
        (
            _timing(names, nodes, node_parts, regwords, word_ids, posts_draft, rule)
            for rule in SCHEDULING_RULES
        ),
        key=lambda timed: timed[1],
    )
    ops: list[MacOp] = []
    posts: list[NodePost] = []
    for i, (timed, capture) in enumerate(timed_nodes):
        for position, (edge, part) in enumerate(timed):
            placed = [place_product(code, part.sigma, offsets) for code in part.codes]
            offset = placed[0][0]
            assert all(at == offset for at, _ in placed), part  # the offset: sigma's alone
            coefs = tuple(coef for _, coef in placed)
            ops.append(
                MacOp(
                    edge=edge,
                    node=i,
                    word=part.word,
                    delay=part.delay,
                    coef=coefs[0],
                    offset=offset,
                    cmin=part.cmin,
                    cmax=part.cmax,
                    last=position == len(timed) - 1,
                    term=part.label,
                    coefs=coefs,
                )
            )
        draft = posts_draft[i]
        posts.append(NodePost(**draft, last_op=timed[-1][0], capture=capture, ops=len(timed)))  # type: ignore[arg-type]
    ops.sort(key=lambda op: op.edge)
    node_order = [op.node for op in ops if op.last]
    rounds = [p.shift > 0 for p in posts]
    half = round_position > 0 and rounding is not Rounding.TRUNCATE
    half_even = half and rounding is Rounding.ROUND_HALF_EVEN
    inputs = [
        (name, word_ids[(name, 0)], fixed.fmt(name).word, edge)
        for name, edge in INPUT_WRITE.items()
        if (name, 0) in word_ids
    ]
    writes, stage = plan_writes(posts, inputs, acc_bits, round_position, half_even)
    schedule = Schedule(
        name=fixed.design.name,
        multiplier=m,
        regwords=tuple(regwords),
        ops=tuple(ops),
        writes=tuple(writes),
        posts=tuple(posts),
        acc_bits=acc_bits,
        round_position=round_position,
        half=half,
        half_even=half_even,
        first_half=half and rounds[node_order[0]],
        offsets=offsets,
        stage=stage,
        input_bits=max(fixed.fmt(name).word for name in INPUTS),
        latency=latency,
        cycles_per_sample=cycles_per_sample(clock_hz, fixed.design.sample_time_s),
        clock_hz=clock_hz,
        sample_time_s=fixed.design.sample_time_s,
        rounding=rounding.value,
        bank_names=program.bank_names,
    )
    fields, words, coefficients = _encode(schedule, node_order, rounds)
    return replace(schedule, fields=fields, words=words, coefficients=coefficients)


def _timing(
    names: list[str],
    nodes: tuple[Node, ...],
    node_parts: list[list[_Part]],
    regwords: list[RegWord],
    word_ids: dict[tuple[str, int], int],
    posts_draft: list[dict[str, object]],
    rule: str,
) -> tuple[list[tuple[list[tuple[int, _Part]], int]], int]:
    """Issue edges of every node's operations and its capture edge, and the latency (list
    scheduling: the nodes in an order the delay-0 terms allow, the command last; ``rule``:
    the next node is the one with the fewest idle slots, then the longest path to the end
    ("bubbles"), or the other way round ("priority"))."""
    consumers = {
        name: [
            i
            for i, n in enumerate(nodes)
            if any(t.operand == name and t.delay == 0 for t in n.terms)
        ]
        for name in names
    }
    after_last = PIPELINE["accumulate"] + 1 + READ_AFTER_WRITE  # last op -> consumer's read
    priority = [0] * len(nodes)
    for i in reversed(range(len(nodes))):
        later = [priority[c] for c in consumers[names[i]]]
        priority[i] = len(node_parts[i]) + after_last + max(later, default=0)
    ready: dict[int, int] = {}
    for name, edge in INPUT_WRITE.items():
        if (name, 0) in word_ids:
            ready[word_ids[(name, 0)]] = edge + READ_AFTER_WRITE
    for word in regwords:
        if word.constant is not None:
            ready[word.id] = 1
    remaining = list(range(len(nodes)))
    command = names.index(OUTPUT)
    timed_nodes: dict[int, tuple[list[tuple[int, _Part]], int]] = {}
    edge = 1
    min_capture = 0  # the value register is free for a capture from this edge on
    while remaining:
        best = None
        for i in remaining:
            if i == command and len(remaining) > 1:
                continue  # the command is last: its output ends the sample
            parts = node_parts[i]
            if not all(p.delay > 0 or p.word in ready for p in parts):
                continue
            timed = _place(parts, ready, edge, min_capture - PIPELINE["accumulate"])
            bubbles = timed[-1][0] - edge + 1 - len(timed)
            key = (bubbles, -priority[i], i) if rule == "bubbles" else (-priority[i], bubbles, i)
            if best is None or key < best[0]:
                best = (key, i, timed)
        if best is None:  # an input wider than one word, or delay-0 terms in a cycle
            raise QuantizationError(
                "the shared-mac cannot order the program's nodes (a delay-0 cycle or an "
                "input wider than one register-file word)"
            )
        _, i, timed = best
        remaining.remove(i)
        last = timed[-1][0]
        capture = last + PIPELINE["accumulate"]
        words = posts_draft[i]["words"]
        assert isinstance(words, tuple)
        for k, word in enumerate(words):
            ready[word] = capture + 1 + k + READ_AFTER_WRITE
        min_capture = capture + max(1, len(words))
        timed_nodes[i] = (timed, capture)
        edge = last + 1
    latency = timed_nodes[command][1] + 1 + 1
    return [timed_nodes[i] for i in range(len(nodes))], latency


def _place(
    parts: list[_Part], ready: dict[int, int], start: int, min_last: int
) -> list[tuple[int, _Part]]:
    """Issue edges of a node's operations from ``start``: the products whose operands are
    ready first, then the clamp constants in order; the last one not before ``min_last``
    (the value register must be free when it captures)."""

    def available(part: _Part) -> int:
        return ready[part.word] if part.delay == 0 else 1

    products = sorted(
        (p for p in parts if not p.fixed_order), key=lambda p: max(available(p), start)
    )
    ordered = products + [p for p in parts if p.fixed_order]
    out = []
    t = start
    for index, part in enumerate(ordered):
        t = max(t, available(part))
        if index == len(ordered) - 1:
            t = max(t, min_last)
        out.append((t, part))
        t += 1
    return out


@dataclass(frozen=True)
class WriteStage:
    """The write stage's view of the value register (``acc_bits`` wide): the bits a word can
    start at, the MSB positions overflow is checked at, the bits a word's high bits may
    extend, and the rounding position (ties of half-even)."""

    acc_bits: int
    round_position: int
    positions: tuple[int, ...]
    thresholds: tuple[int, ...]  # ascending, below the sign bit
    extensions: tuple[int, ...]
    word_bits: int = MAC.b_bits

    def fields(self, write: WordWrite) -> dict[str, int]:
        """The microcode fields of ``write`` (those the stage's layout has)."""
        out = {
            "w_en": int(write.word is not None),
            "w_out": int(write.word is None),
            "w_word": 0 if write.word is None else write.word,
            "w_mask": ((1 << self.word_bits) - 1) & ~((1 << write.mask_from) - 1),
            "w_lower": int(write.lower),
            "w_group": len(self.thresholds) if write.group is None else write.group,
            "w_tie": int(write.tie),
        }
        if len(self.positions) > 1:
            out["w_position"] = write.position
        if len(self.extensions) > 1:
            out["w_extension"] = write.extension
        return out

    def word(self, value: int, f: dict[str, int]) -> int:
        """The word the stage with fields ``f`` makes of the value register ``value``, bit
        by bit as the HDL does: the word at the write's position, bit 0 cleared on a
        half-even tie, the mask's bits set to the extension bit, the others complemented if
        the node overflowed, bit 34 of a lower word zero."""
        width = self.acc_bits

        def bit(i: int) -> int:
            return (value >> min(i, width - 1)) & 1

        sign = bit(width - 1)
        group = f["w_group"]
        overflow = 0
        if group < len(self.thresholds):
            overflow = int(any(bit(i) != sign for i in range(self.thresholds[group], width - 1)))
        extension = bit(self.extensions[f.get("w_extension", 0)])
        at = self.positions[f.get("w_position", 0)]
        tie = f.get("w_tie", 0) and not any(bit(i) for i in range(self.round_position))
        word = 0
        for i in range(self.word_bits):
            base = 0 if i == 0 and tie else bit(at + i)
            if (f["w_mask"] >> i) & 1:
                out = extension
            else:
                out = (1 - extension) if overflow else base
            if i == self.word_bits - 1 and f["w_lower"]:
                out = 0
            word |= out << i
        return wrap_signed(word, self.word_bits)


def plan_writes(
    posts: list[NodePost],
    inputs: list[tuple[str, int, int, int]],
    acc_bits: int,
    round_position: int,
    half_even: bool,
) -> tuple[list[WordWrite], WriteStage]:
    """Every write of the value register: the ``inputs`` ((name, word id, bits, edge), held
    at bit 0) and each node's words (the command: the output), and the stage they need."""
    step = WORD_STEP
    sign = acc_bits - 1
    thresholds = sorted(
        {p.position + p.word - 1 for p in posts if not p.wrap and p.position + p.word - 1 < sign}
    )
    extensions: list[int] = [sign]
    positions: list[int] = [0]
    entries: list[tuple[dict[str, object], int, int, int | None]] = []
    for name, input_word, bits, edge in inputs:
        entry = {
            "edge": edge,
            "name": name,
            "word": input_word,
            "mask_from": bits - 1,
            "lower": False,
        }
        entries.append((entry | {"tie": False, "input": True}, 0, bits - 1, None))
    for post in posts:
        targets: list[int | None] = list(post.words) if post.name != OUTPUT else [None]
        msb = post.position + post.word - 1
        count = operand_words(post.word)
        for k, word in enumerate(targets):
            top = k == count - 1 or word is None
            entry = {
                "edge": post.capture + 1 + k,
                "name": post.name,
                "word": word,
                "mask_from": msb - post.position - step * k if top else MAC.b_bits,
                "lower": not top,
                "tie": k == 0 and post.shift > 0 and half_even,
                "input": False,
            }
            threshold = None if post.wrap or msb >= sign else msb
            entries.append((entry, post.position + step * k, msb if post.wrap else sign, threshold))
    writes = []
    for entry, at, extend, threshold in sorted(entries, key=lambda e: e[0]["edge"]):  # type: ignore[arg-type, return-value]
        if at not in positions:
            positions.append(at)
        if extend not in extensions:
            extensions.append(extend)
        writes.append(
            WordWrite(
                **entry,  # type: ignore[arg-type]
                position=positions.index(at),
                group=None if threshold is None else thresholds.index(threshold),
                extension=extensions.index(extend),
            )
        )
    edges = [w.edge for w in writes]
    assert len(edges) == len(set(edges)), "two writes at one edge"
    stage = WriteStage(
        acc_bits, round_position, tuple(positions), tuple(thresholds), tuple(extensions)
    )
    return writes, stage


def accumulate(
    acc: int, addend: int, f: dict[str, int], acc_bits: int, half_bit: int | None
) -> tuple[int, int | None]:
    """One accumulate stage with fields ``f`` (a_valid set): the next accumulator and the
    sum the value register captures (None unless ``a_last``). The sum wraps modulo
    2^acc_bits; a_last, and a_cmin / a_cmax on a sum >= 0 / < 0, clear it; a_last sets
    ``half_bit`` (if any) to a_half, the next node's start."""
    total = wrap_signed(acc + addend, acc_bits)
    negative = total < 0
    clear = (
        f["a_last"] or (f.get("a_cmin", 0) and not negative) or (f.get("a_cmax", 0) and negative)
    )
    acc_next = 0 if clear else total
    if half_bit is not None and f["a_last"] and f.get("a_half", 0):
        acc_next = wrap_signed(1 << half_bit, acc_bits)
    return acc_next, (total if f["a_last"] else None)


def bits_for(count: int) -> int:
    """Bits of an unsigned field holding 0..count-1 (at least 1)."""
    return max(1, (count - 1).bit_length())


def _encode(
    schedule: Schedule, node_order: list[int], rounds: list[bool]
) -> tuple[dict[str, tuple[int, int]], tuple[int, ...], tuple[tuple[int, ...], ...]]:
    """The microcode: per edge, the read of the operation issued at it, the coefficient of
    the one at its operands stage (with banks: in the coefficient table, per bank, instead),
    the accumulator control of the one at its accumulate stage, and the write at it."""
    s = schedule
    m = s.multiplier
    banked = s.bank_count > 1
    any_clamp = any(p.clamp is not None for p in s.posts)
    widths = {"r_word": bits_for(len(s.regwords)), "r_delay": 2}
    if not banked:
        widths["coef"] = m.a_bits
    widths |= {"a_valid": 1, "a_last": 1}
    if s.half:
        widths["a_half"] = 1
    if any_clamp:
        widths |= {"a_cmin": 1, "a_cmax": 1}
    if len(s.offsets) > 1:
        widths["a_offset"] = bits_for(len(s.offsets))
    widths |= {
        "c_meas": 1,
        "w_en": 1,
        "w_out": 1,
        "w_word": bits_for(len(s.regwords)),
        "w_mask": m.b_bits,
        "w_lower": 1,
        "w_group": bits_for(len(s.thresholds) + 1),
    }
    if len(s.positions) > 1:
        widths["w_position"] = bits_for(len(s.positions))
    if len(s.extensions) > 1:
        widths["w_extension"] = bits_for(len(s.extensions))
    if s.half_even:
        widths["w_tie"] = 1
    fields = {}
    lsb = 0
    for name, width in widths.items():
        fields[name] = (lsb, width)
        lsb += width
    length = s.out_edge + 2  # words 0 .. out_edge + 1 (the first and the last are zero)
    values: list[dict[str, int]] = [{} for _ in range(length)]
    coefficients = [[0] * length for _ in range(s.bank_count)] if banked else []
    next_node = {node: node_order[(j + 1) % len(node_order)] for j, node in enumerate(node_order)}
    for op in s.ops:
        values[op.edge] |= {"r_word": op.word, "r_delay": op.delay}
        if banked:
            for bank, coef in enumerate(op.coefs):
                coefficients[bank][op.edge + PIPELINE["operands"]] = coef
        else:
            values[op.edge + PIPELINE["operands"]]["coef"] = op.coef & ((1 << m.a_bits) - 1)
        acc = values[op.edge + PIPELINE["accumulate"]]
        acc |= {"a_valid": 1, "a_last": int(op.last)}
        if s.half and op.last:
            acc["a_half"] = int(rounds[next_node[op.node]])
        if op.cmin:
            acc["a_cmin"] = 1
        if op.cmax:
            acc["a_cmax"] = 1
        if len(s.offsets) > 1:
            acc["a_offset"] = op.offset
    values[INPUT_WRITE["measured"] - 1]["c_meas"] = 1  # measured enters the value register
    for w in s.writes:
        entry = s.stage.fields(w)
        if not s.half_even:
            del entry["w_tie"]
        values[w.edge] |= entry
    words = []
    for edge, entry in enumerate(values):
        if edge == 0 or edge == length - 1:
            assert not any(entry.values()), (edge, entry)
        word = 0
        for name, value in entry.items():
            at, width = fields[name]
            assert 0 <= value < (1 << width), (name, value)
            word |= value << at
        words.append(word)
    # the coefficient ROM is read with the microcode word, from the bank registered with
    # in_valid at edge 0: word 1's coefficient (read at edge 0, with the previous bank) is
    # zero, as every word's without an operation at its operand stage
    assert all(table[0] == table[1] == table[-1] == 0 for table in coefficients)
    return fields, tuple(words), tuple(tuple(table) for table in coefficients)


def instruction_bits(schedule: Schedule) -> int:
    return sum(width for _, width in schedule.fields.values())


def decode(schedule: Schedule, word: int) -> dict[str, int]:
    """The fields of one microcode word."""
    return {
        name: (word >> lsb) & ((1 << width) - 1) for name, (lsb, width) in schedule.fields.items()
    }


class ScheduleModel:
    """The shared-mac core in Python, edge by edge: it interprets the microcode words with
    the HDL's pipeline (register file with zero reads, the cascade's products, accumulator
    modulo 2^acc_bits with its clears, value register, bit-level write stage), so the
    schedule and its encoding are checked against :mod:`nrcgen.engine`. The coefficient
    bank of a sample (banked designs) is given with it, as on the HDL's ``bank`` port: an
    index outside 0..N-1 keeps the previous one; after reset bank 0."""

    def __init__(self, schedule: Schedule) -> None:
        self.s = schedule
        self.f = [decode(schedule, w) for w in schedule.words]
        self.command_bits = next(p.word for p in schedule.posts if p.name == OUTPUT)
        self.reset()

    def reset(self) -> None:
        s = self.s
        self.age = 0
        self.slot = 0
        self.memory: dict[tuple[int, int], int] = {}
        for word in s.regwords:
            if word.constant is not None:
                for slot in range(SLOTS):
                    self.memory[(word.id, slot)] = word.constant
        self.q: int | None = 0
        self.operands: tuple[int, int | None] = (0, 0)
        self.m: tuple[int, int | None] = (0, 0)
        self.p: int | None = 0
        half_bit = s.round_position - 1
        self.acc = (1 << half_bit) if s.first_half else 0
        self.value = 0
        self.bank = 0

    def step(self, reference: int, measured: int, bank: int | None = None) -> int:
        s = self.s
        if bank is not None and 0 <= bank < s.bank_count:
            self.bank = bank
        table = s.coefficients[self.bank] if s.coefficients else None
        w = s.acc_bits
        a_bits = s.multiplier.a_bits
        inputs = s.input_bits
        low_mask = (1 << inputs) - 1
        half_bit = s.round_position - 1 if s.half else None
        # edge 0: in_valid; the value register takes the reference
        self.value = wrap_signed((self.value & ~low_mask) | (reference & low_mask), w)
        in_y = measured
        command = None
        for edge in range(1, s.out_edge + 1):
            f = self.f[edge]
            # register-file read (zero before the d-th sample), products, cascade sum
            delay = f["r_delay"]
            if delay > self.age:
                q_next: int | None = 0
            else:
                q_next = self.memory.get((f["r_word"], (self.slot - delay) % SLOTS))
            coef_word = f["coef"] if table is None else table[edge]
            operands_next = (wrap_signed(coef_word, a_bits), self.q)
            m_next = self.operands
            coef, operand = self.m
            p_next = None if operand is None else wrap_signed(cascade_product(coef, operand), w)
            # accumulator and value register
            acc_next, value_next = self.acc, self.value
            if f["a_valid"]:
                if self.p is None:
                    raise AssertionError(f"edge {edge}: accumulates a read of an unwritten word")
                addend = self.p << s.offsets[f.get("a_offset", 0)]
                acc_next, captured = accumulate(self.acc, addend, f, w, half_bit)
                if captured is not None:
                    value_next = captured
            if f["c_meas"]:
                value_next = wrap_signed((value_next & ~low_mask) | (in_y & low_mask), w)
            # write stage
            if f["w_en"] or f["w_out"]:
                word = s.stage.word(self.value, f)
                if f["w_en"]:
                    self.memory[(f["w_word"], self.slot)] = word
                else:
                    command = wrap_signed(word, self.command_bits)
            self.q, self.operands, self.m, self.p = q_next, operands_next, m_next, p_next
            self.acc, self.value = acc_next, value_next
        self.slot = (self.slot + 1) % SLOTS
        self.age = min(self.age + 1, 3)
        assert command is not None
        return command


def run_schedule(
    schedule: Schedule,
    reference: list[int],
    measured: list[int],
    banks: list[int] | None = None,
) -> list[int]:
    """Command codes of :class:`ScheduleModel` on a stream (from reset); ``banks``: the
    bank given with every sample (None: bank 0)."""
    model = ScheduleModel(schedule)
    given = [None] * len(reference) if banks is None else [int(b) for b in banks]
    return [
        model.step(int(r), int(y), b) for r, y, b in zip(reference, measured, given, strict=True)
    ]
