"""Exact LabVIEW-FPGA-style fixed-point (FXP) arithmetic on Python integers.

A fixed-point number is stored as an integer *raw code*; its value is ``raw * 2**-frac``.
Everything here works on unbounded Python ints and :class:`fractions.Fraction`, never on
floats, so the bit-true model of a controller is exact for any word length: the generated C
and VHDL must reproduce these results bit for bit.

Format notation follows LabVIEW: ``<±word,integer>`` (signed) and ``<+word,integer>``
(unsigned), where the integer word length *counts the sign bit* and may be zero, negative
(all bits fractional, with implied leading sign/zero bits) or equal to the word length (no
fraction bits).  Quantization first rounds to the LSB of the target format, then applies the
overflow mode to the target range, as LabVIEW FPGA does.  Modes are :class:`Rounding` /
:class:`Overflow` members (the design file's enums, :mod:`nrcgen.design.schema`); their
string values ("truncate", "wrap", ...) are accepted too.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from fractions import Fraction

from nrcgen.design.schema import Overflow, Rounding

__all__ = [
    "MAX_WORD",
    "FxFormat",
    "Overflow",
    "Rounding",
    "integer_bits_for",
    "overflow",
    "quantize_value",
    "raw_to_float",
    "raw_to_fraction",
    "requantize",
    "shift_round",
]

#: Largest word length (and largest ``|integer|`` for negative integer lengths) FxFormat accepts.
#: The design validator restricts formats much further; this only guards against absurd sizes.
MAX_WORD = 1024


def _is_int(value: object) -> bool:
    """True for a genuine integer (``bool`` excluded, it is a configuration mistake here)."""
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class FxFormat:
    """A fixed-point format ``<±word,integer>`` / ``<+word,integer>`` (LabVIEW notation).

    ``integer`` is the integer word length and counts the sign bit of signed formats, so a
    signed ``<±16,1>`` covers [-1, 1) and an unsigned ``<+16,0>`` covers [0, 1): in general
    [-2**(integer-1), 2**(integer-1)) signed, [0, 2**integer) unsigned.  It must not exceed
    ``word`` (so ``frac >= 0``); it may be zero or negative, in which case ``frac`` exceeds
    ``word`` and the leading bits are implied (e.g. ``<±8,-2>`` covers [-1/8, 1/8)).
    """

    signed: bool
    word: int
    integer: int

    def __post_init__(self) -> None:
        """Reject formats that cannot exist, with a message naming the offending field."""
        if not isinstance(self.signed, bool):
            raise ValueError(f"fixed-point 'signed' must be a bool, got {self.signed!r}")
        if not _is_int(self.word):
            raise ValueError(f"fixed-point word length must be an int, got {self.word!r}")
        if not _is_int(self.integer):
            raise ValueError(
                f"fixed-point integer word length must be an int, got {self.integer!r}"
            )
        if not 1 <= self.word <= MAX_WORD:
            raise ValueError(f"fixed-point word length must be in 1..{MAX_WORD}, got {self.word}")
        if self.integer > self.word:
            raise ValueError(
                f"fixed-point integer word length {self.integer} exceeds the word length "
                f"{self.word}"
            )
        if self.integer < -MAX_WORD:
            raise ValueError(
                f"fixed-point integer word length must be >= {-MAX_WORD}, got {self.integer}"
            )

    @property
    def frac(self) -> int:
        """Number of fraction bits, ``word - integer`` (>= 0, may exceed ``word``)."""
        return self.word - self.integer

    @property
    def raw_min(self) -> int:
        """Smallest raw code: ``-2**(word-1)`` signed, ``0`` unsigned."""
        return -(1 << (self.word - 1)) if self.signed else 0

    @property
    def raw_max(self) -> int:
        """Largest raw code: ``2**(word-1) - 1`` signed, ``2**word - 1`` unsigned."""
        return (1 << (self.word - 1)) - 1 if self.signed else (1 << self.word) - 1

    @property
    def lsb(self) -> Fraction:
        """Value of one raw step, ``2**-frac``."""
        return Fraction(1, 1 << self.frac)

    @property
    def min_value(self) -> Fraction:
        """Smallest representable value (exact)."""
        return self.raw_min * self.lsb

    @property
    def max_value(self) -> Fraction:
        """Largest representable value (exact)."""
        return self.raw_max * self.lsb

    @property
    def label(self) -> str:
        """LabVIEW notation, e.g. ``<±24,3>`` or ``<+16,4>``."""
        return f"<{'±' if self.signed else '+'}{self.word},{self.integer}>"

    def to_dict(self) -> dict[str, bool | int]:
        """Plain-data form for design files and reports."""
        return {"signed": self.signed, "word": self.word, "integer": self.integer}


def _pow2(exponent: int) -> Fraction:
    """Exact ``2**exponent`` for any integer exponent."""
    return Fraction(1 << exponent) if exponent >= 0 else Fraction(1, 1 << -exponent)


def _round_ratio(num: int, den: int, rounding: Rounding) -> int:
    """``num / den`` (``den > 0``) rounded to an integer by ``rounding``, exactly."""
    quotient, remainder = divmod(num, den)  # floor division: 0 <= remainder < den
    if rounding == Rounding.TRUNCATE:
        return quotient
    twice = 2 * remainder
    if rounding == Rounding.ROUND_HALF_UP:
        return quotient + (twice >= den)
    if rounding == Rounding.ROUND_HALF_EVEN:
        return quotient + (twice > den or (twice == den and quotient & 1 == 1))
    raise ValueError(f"unknown rounding mode {rounding!r}")


# str-valued members hash and compare like their values, so "truncate" is found here too.
_ROUNDINGS: frozenset[object] = frozenset(Rounding)


def shift_round(value: int, shift: int, rounding: Rounding) -> int:
    """``value / 2**shift`` rounded to an integer by ``rounding``, exactly.

    This is the one rounding primitive of the bit-true model (an arithmetic right shift with
    a rounding correction).  ``shift == 0`` returns ``value``; a negative ``shift`` is an exact
    left shift (no rounding needed).
    """
    if shift <= 0:
        if rounding not in _ROUNDINGS:
            raise ValueError(f"unknown rounding mode {rounding!r}")
        return value << -shift
    if rounding == Rounding.TRUNCATE:
        return value >> shift  # Python's >> on ints is floor division by 2**shift
    half = 1 << (shift - 1)
    if rounding == Rounding.ROUND_HALF_UP:
        return (value + half) >> shift
    if rounding == Rounding.ROUND_HALF_EVEN:
        quotient = value >> shift
        remainder = value - (quotient << shift)  # 0 <= remainder < 2**shift
        if remainder > half or (remainder == half and quotient & 1 == 1):
            quotient += 1
        return quotient
    raise ValueError(f"unknown rounding mode {rounding!r}")


def overflow(raw: int, fmt: FxFormat, mode: Overflow) -> tuple[int, bool]:
    """Bring an integer into ``fmt``'s raw range by ``mode``.

    Returns ``(result, overflowed)``, ``overflowed`` telling whether ``raw`` was outside
    ``[fmt.raw_min, fmt.raw_max]`` (the LabVIEW "overflow" indicator), whatever the mode.
    """
    low, high = fmt.raw_min, fmt.raw_max
    if mode == Overflow.SATURATE:
        if raw > high:
            return high, True
        if raw < low:
            return low, True
        return raw, False
    if mode == Overflow.WRAP:
        if low <= raw <= high:
            return raw, False
        mask = (1 << fmt.word) - 1
        return ((raw - low) & mask) + low, True
    raise ValueError(f"unknown overflow mode {mode!r}")


def requantize(
    raw: int, from_frac: int, fmt: FxFormat, rounding: Rounding, overflow_mode: Overflow
) -> tuple[int, bool]:
    """Convert the exact value ``raw * 2**-from_frac`` to a raw code of ``fmt``.

    Rounds to ``fmt``'s LSB first (``shift_round`` by ``from_frac - fmt.frac``), then applies
    ``overflow_mode`` to ``fmt``'s range, so a value that rounds up past ``max_value``
    overflows.  Returns ``(raw result, overflowed)``.
    """
    rounded = shift_round(raw, from_frac - fmt.frac, rounding)
    return overflow(rounded, fmt, overflow_mode)


def _exact(value: float | int | Fraction, what: str) -> Fraction:
    """An exact Fraction for an int, Fraction or finite float (floats are taken bit-exactly)."""
    if isinstance(value, bool):
        raise ValueError(f"{what} must be a number, got the bool {value!r}")
    if isinstance(value, numbers.Rational):
        return Fraction(value.numerator, value.denominator)
    if isinstance(value, numbers.Real):
        as_float = float(value)  # exact for float, numpy float16/32/64
        if not math.isfinite(as_float):
            raise ValueError(f"{what} must be finite, got {value!r}")
        return Fraction(as_float)
    raise ValueError(f"{what} must be a real number, got {type(value).__name__} {value!r}")


def quantize_value(
    value: float | int | Fraction, fmt: FxFormat, rounding: Rounding, overflow_mode: Overflow
) -> tuple[int, bool]:
    """Convert an exact real value to a raw code of ``fmt`` (coefficients, set-points).

    Floats are converted exactly (``Fraction(value)``), never through a float multiply, so the
    result does not depend on float rounding; NaN and infinities raise ``ValueError``.  Same
    semantics as :func:`requantize`: round to the LSB, then overflow.  Non-dyadic Fractions
    (e.g. 1/3) are rounded exactly too.  Returns ``(raw code, overflowed)``.
    """
    exact = _exact(value, "value to quantize")
    # fmt.frac >= 0 always (integer <= word), so scaling by 2**frac only touches the numerator.
    rounded = _round_ratio(exact.numerator << fmt.frac, exact.denominator, rounding)
    return overflow(rounded, fmt, overflow_mode)


def raw_to_fraction(raw: int, fmt: FxFormat) -> Fraction:
    """Exact value of a raw code of ``fmt``; ``ValueError`` if the code is out of range."""
    if not fmt.raw_min <= raw <= fmt.raw_max:
        raise ValueError(
            f"raw code {raw} is outside {fmt.label} (range {fmt.raw_min}..{fmt.raw_max})"
        )
    return raw * fmt.lsb


def raw_to_float(raw: int, fmt: FxFormat) -> float:
    """Value of a raw code as the nearest float (correctly rounded, for plots and reports).

    Raises ``OverflowError`` for values beyond the float range (only for absurdly wide formats).
    """
    return float(raw_to_fraction(raw, fmt))


def integer_bits_for(max_abs: float | Fraction, signed: bool = True) -> int:
    """Smallest integer word length whose range holds every value up to ``max_abs``.

    ``max_abs`` is treated as attained: every value in ``[-max_abs, max_abs]`` (signed) or
    ``[0, max_abs]`` (unsigned) must fit without overflow.  The fraction length is not known
    here and the largest code of a format is ``2**(i-1) - LSB`` (signed) or ``2**i - LSB``
    (unsigned), so the positive limit is required *strictly*: ``2**(i-1) > max_abs`` (signed),
    ``2**i > max_abs`` (unsigned).  An exact power of two therefore needs one more bit, e.g.
    ``integer_bits_for(1.0) == 2`` and ``integer_bits_for(0.99) == 1``.  The result may be zero
    or negative for small ``max_abs`` (``integer_bits_for(0.1) == -2``: ``<±w,-2>`` spans
    [-1/8, 1/8)).

    Caveats: a value just below the limit can still round up onto it when quantized to a coarse
    LSB (use saturation or headroom); and ``max_abs == 0`` returns 1 (signed: the sign bit
    alone) or 0 (unsigned), a conventional choice, which is *larger* than the result for tiny
    positive ``max_abs``: the function is not monotonic at 0.
    """
    exact = _exact(max_abs, "max_abs")
    if exact < 0:
        raise ValueError(f"max_abs must be >= 0, got {max_abs!r}")
    if exact == 0:
        return 1 if signed else 0
    num, den = exact.numerator, exact.denominator
    # floor(log2(num/den)), exactly: start from the bit-length difference and correct once.
    floor_log2 = num.bit_length() - den.bit_length()
    if exact < _pow2(floor_log2):
        floor_log2 -= 1
    # 2**floor_log2 <= max_abs < 2**(floor_log2 + 1): the smallest e with 2**e > max_abs
    # is floor_log2 + 1, and e is integer - 1 for signed formats, integer for unsigned.
    return floor_log2 + 2 if signed else floor_log2 + 1
