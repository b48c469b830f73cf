"""Bit-exact tests of nrcgen.fixed.arithmetic against independent oracles.

Oracles:
* apytypes (arbitrary-precision two's-complement fixed point, signed only) for every signed
  rounding x overflow combination, at small words and at 32..63 bits;
* a hand-written reference built on Fraction, math.floor and round() (ties to even), checked
  against apytypes on signed formats and then used for unsigned ones;
* fxpmath for small words (<= 24 bits) only; it is float based and unreliable at >= 32 bits.
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import apytypes as apy
import pytest
from fxpmath import Fxp
from hypothesis import given, settings
from hypothesis import strategies as st

from nrcgen.fixed.arithmetic import (
    FxFormat,
    Overflow,
    Rounding,
    integer_bits_for,
    overflow,
    quantize_value,
    raw_to_float,
    raw_to_fraction,
    requantize,
    shift_round,
)

# apytypes mode for each of ours.  TRN is floor (toward -inf), RND is "ties toward +inf"
# (floor(x + 1/2 LSB)), RND_CONV is ties to even: pinned by test_apytypes_mode_semantics.
APY_Q = {
    Rounding.TRUNCATE: apy.QuantizationMode.TRN,
    Rounding.ROUND_HALF_UP: apy.QuantizationMode.RND,
    Rounding.ROUND_HALF_EVEN: apy.QuantizationMode.RND_CONV,
}
APY_O = {Overflow.SATURATE: apy.OverflowMode.SAT, Overflow.WRAP: apy.OverflowMode.WRAP}
# fxpmath: "floor" is toward -inf (its "trunc" is np.trunc, toward zero: not ours),
# "nearest_posinf" is ties toward +inf, "around" is np.around (ties to even).
FXP_Q = {
    Rounding.TRUNCATE: "floor",
    Rounding.ROUND_HALF_UP: "nearest_posinf",
    Rounding.ROUND_HALF_EVEN: "around",
}
FXP_O = {Overflow.SATURATE: "saturate", Overflow.WRAP: "wrap"}

MODES = [(r, o) for r in Rounding for o in Overflow]
# Hypothesis tests use database=None: no example database is written into the tree.


# --------------------------------------------------------------------------------------------
# Oracles
# --------------------------------------------------------------------------------------------


def _to_signed(bits: int, word: int) -> int:
    """Two's-complement bit pattern (as apytypes returns it) to a signed int."""
    return bits - (1 << word) if bits >> (word - 1) else bits


def _apy_exact(raw: int, from_frac: int, to_frac: int) -> apy.APyFixed:
    """An APyFixed holding exactly raw * 2**-from_frac, shaped to dodge two apytypes bugs.

    apytypes 0.5.1 gets two kinds of cast wrong (found by these tests, pinned in
    test_known_apytypes_pitfalls):
    * SAT with a left shift (more target than source fraction bits) whose shifted value no
      longer fits the source's 64-bit limbs: the saturation picks the wrong sign;
    * RND / RND_CONV from a source of exactly 64 or 128 bits when adding 1/2 LSB carries into
      the source's sign bit: the result flips sign though the target is wide enough.
    Giving the source two bits of headroom plus room for the left shift to ``to_frac`` avoids
    both; apytypes still does all the rounding and overflow work (300k random casts agreed).
    """
    bits = raw.bit_length() + 2 + max(to_frac - from_frac, 0)
    value = apy.APyFixed(raw & ((1 << bits) - 1), int_bits=bits - from_frac, frac_bits=from_frac)
    assert value.to_fraction() == Fraction(raw) / Fraction(2) ** from_frac
    return value


def _apy_cast(value: apy.APyFixed, fmt: FxFormat, rounding: Rounding, ovf: Overflow) -> int:
    """apytypes' cast of value to a signed fmt, as a signed raw code."""
    assert fmt.signed
    out = value.cast(
        int_bits=fmt.integer, frac_bits=fmt.frac, quantization=APY_Q[rounding], overflow=APY_O[ovf]
    )
    assert (out.bits, out.int_bits, out.frac_bits) == (fmt.word, fmt.integer, fmt.frac)
    return _to_signed(out.to_bits(), fmt.word)


def _apy_round_only(value: apy.APyFixed, frac: int, rounding: Rounding) -> int:
    """apytypes' rounding of value to 2**-frac into a signed format too wide to overflow."""
    int_bits = max(value.int_bits, 0) + 2
    out = value.cast(
        int_bits=int_bits,
        frac_bits=frac,
        quantization=APY_Q[rounding],
        overflow=apy.OverflowMode.WRAP,
    )
    return _to_signed(out.to_bits(), out.bits)


def _ref_round(x: Fraction, rounding: Rounding) -> int:
    """Reference rounding of an exact rational to an integer."""
    if rounding is Rounding.TRUNCATE:
        return math.floor(x)
    if rounding is Rounding.ROUND_HALF_UP:
        return math.floor(x + Fraction(1, 2))
    return round(x)  # Fraction.__round__ rounds ties to even


def _ref_overflow(n: int, fmt: FxFormat, ovf: Overflow) -> tuple[int, bool]:
    """Reference overflow: clamp, or reduce modulo 2**word into [raw_min, raw_max]."""
    lo = -(2 ** (fmt.word - 1)) if fmt.signed else 0
    hi = lo + 2**fmt.word - 1
    if ovf is Overflow.SATURATE:
        out = min(max(n, lo), hi)
    else:
        out = (n - lo) % 2**fmt.word + lo
    return out, not lo <= n <= hi


def _ref_quantize(
    x: Fraction, fmt: FxFormat, rounding: Rounding, ovf: Overflow
) -> tuple[int, bool]:
    """Reference conversion of an exact value to a raw code of fmt."""
    return _ref_overflow(_ref_round(x * 2**fmt.frac, rounding), fmt, ovf)


def _exact(raw: int, from_frac: int) -> Fraction:
    """The exact value raw * 2**-from_frac."""
    return Fraction(raw) / Fraction(2) ** from_frac


# --------------------------------------------------------------------------------------------
# Strategies
# --------------------------------------------------------------------------------------------

WORDS = st.one_of(st.integers(1, 8), st.integers(9, 31), st.integers(32, 63))


@st.composite
def formats(draw: st.DrawFn, signed: bool, words: st.SearchStrategy[int] = WORDS) -> FxFormat:
    """Formats with any legal integer length, including negative ones and integer == word."""
    word = draw(words)
    integer = draw(st.one_of(st.integers(-8, word), st.sampled_from([word, 0, 1])))
    return FxFormat(signed, word, integer)


@st.composite
def cases(
    draw: st.DrawFn, signed: bool, words: st.SearchStrategy[int] = WORDS
) -> tuple[FxFormat, int, int]:
    """(fmt, raw, from_frac): values near fmt's range and LSB boundaries, plus wild ones."""
    fmt = draw(formats(signed, words))
    if draw(st.integers(0, 4)) == 0:  # unstructured
        return fmt, draw(st.integers(-(2**100), 2**100)), draw(st.integers(-10, 130))
    shift = draw(st.integers(-6, 70))
    lo, hi = fmt.raw_min, fmt.raw_max
    k = draw(
        st.one_of(
            st.integers(lo - 3, lo + 3),
            st.integers(hi - 3, hi + 3),
            st.integers(lo, hi),
            st.integers(-(2 ** (fmt.word + 3)), 2 ** (fmt.word + 3)),
        )
    )
    if shift > 0:
        half = 1 << (shift - 1)
        rem = draw(
            st.one_of(
                st.sampled_from(sorted({0, half, half - 1, half + 1, 2 * half - 1} - {2 * half})),
                st.integers(0, 2 * half - 1),
            )
        )
        raw = (k << shift) + rem
    else:
        raw = k >> -shift
    return fmt, raw, fmt.frac + shift


@st.composite
def tie_cases(draw: st.DrawFn, signed: bool) -> tuple[FxFormat, int, int, int]:
    """(fmt, raw, from_frac, k) with raw * 2**-from_frac == (k + 1/2) * fmt.lsb exactly."""
    fmt = draw(formats(signed))
    shift = draw(st.integers(1, 64))
    k = draw(st.one_of(st.integers(fmt.raw_min - 2, fmt.raw_max + 2), st.sampled_from([-1, 0])))
    raw = (k << shift) + (1 << (shift - 1))
    return fmt, raw, fmt.frac + shift, k


# --------------------------------------------------------------------------------------------
# The oracles themselves
# --------------------------------------------------------------------------------------------


def test_apytypes_int_bits_counts_sign_bit() -> None:
    """apytypes' int_bits counts the sign bit, exactly like LabVIEW's integer word length."""
    # int_bits=1, frac_bits=3 (bits=4) spans [-1, 7/8], as <±4,1> does.
    assert apy.APyFixed(0b1000, int_bits=1, frac_bits=3).to_fraction() == -1
    assert apy.APyFixed(0b0111, int_bits=1, frac_bits=3).to_fraction() == Fraction(7, 8)
    assert FxFormat(True, 4, 1).min_value == -1
    assert FxFormat(True, 4, 1).max_value == Fraction(7, 8)
    # Negative int_bits: int_bits=-2, frac_bits=6 (bits=4) spans [-1/8, 7/64], as <±4,-2>.
    neg = apy.APyFixed(0b1000, int_bits=-2, frac_bits=6)
    assert neg.bits == 4
    assert neg.to_fraction() == Fraction(-1, 8) == FxFormat(True, 4, -2).min_value
    assert apy.APyFixed(0b0111, int_bits=-2, frac_bits=6).to_fraction() == Fraction(7, 64)
    # to_bits() is the raw two's-complement pattern as a non-negative int.
    assert apy.APyFixed.from_float(-5.75, int_bits=4, frac_bits=4).to_bits() == 0xA4


@pytest.mark.parametrize(
    ("value", "trn", "rnd", "rnd_conv"),
    [
        (2.5, 2, 3, 2),
        (-2.5, -3, -2, -2),
        (1.5, 1, 2, 2),
        (-1.5, -2, -1, -2),
        (0.5, 0, 1, 0),
        (-0.5, -1, 0, 0),
        (1.25, 1, 1, 1),
        (-1.75, -2, -2, -2),
    ],
)
def test_apytypes_mode_semantics(value: float, trn: int, rnd: int, rnd_conv: int) -> None:
    """TRN = floor, RND = ties toward +inf, RND_CONV = ties to even (hand-derived)."""
    x = apy.APyFixed.from_float(value, int_bits=8, frac_bits=4)
    got = [
        float(x.cast(int_bits=8, frac_bits=0, quantization=q))
        for q in (apy.QuantizationMode.TRN, apy.QuantizationMode.RND, apy.QuantizationMode.RND_CONV)
    ]
    assert got == [trn, rnd, rnd_conv]
    assert [_ref_round(Fraction(value), r) for r in Rounding] == [trn, rnd, rnd_conv]


def test_apytypes_from_float_is_not_our_quantizer() -> None:
    """from_float rounds ties away from zero and wraps: not a LabVIEW mode, hence casts."""
    assert float(apy.APyFixed.from_float(-2.5, int_bits=8, frac_bits=0)) == -3.0
    assert quantize_value(-2.5, FxFormat(True, 8, 8), Rounding.ROUND_HALF_UP, Overflow.WRAP) == (
        -2,
        False,
    )
    # A very wide from_float is exact for every finite double, so it can seed a cast.
    for v in (5e-324, -5e-324, 1.7976931348623157e308, -1.7976931348623157e308, 0.1):
        assert apy.APyFixed.from_float(v, int_bits=1100, frac_bits=1100).to_fraction() == v


def test_known_apytypes_pitfalls() -> None:
    """Minimal cases of the apytypes 0.5.1 cast bugs _apy_exact avoids; ours are right."""
    q, o = apy.QuantizationMode, apy.OverflowMode
    # 1 (2 bits, no fraction) saturated into <±64,1>: should be raw_max = 2**63 - 1.
    one = apy.APyFixed(1, int_bits=2, frac_bits=0)
    buggy = one.cast(int_bits=1, frac_bits=63, quantization=q.TRN, overflow=o.SAT)
    assert buggy.to_fraction() in (-1, 1 - Fraction(1, 2**63))  # -1 in 0.5.1
    fmt = FxFormat(True, 64, 1)
    assert requantize(1, 0, fmt, Rounding.TRUNCATE, Overflow.SATURATE) == (2**63 - 1, True)
    assert _apy_cast(_apy_exact(1, 0, 63), fmt, Rounding.TRUNCATE, Overflow.SATURATE) == 2**63 - 1
    # (2**63 - 1) * 2**-63 (64 bits) rounded to an integer in <±3,3>: should be 1.
    near_one = apy.APyFixed(2**63 - 1, int_bits=1, frac_bits=63)
    buggy = near_one.cast(int_bits=3, frac_bits=0, quantization=q.RND, overflow=o.WRAP)
    assert buggy.to_fraction() in (-1, 1)  # -1 in 0.5.1
    fmt = FxFormat(True, 3, 3)
    for rounding in (Rounding.ROUND_HALF_UP, Rounding.ROUND_HALF_EVEN):
        assert requantize(2**63 - 1, 63, fmt, rounding, Overflow.WRAP) == (1, False)
        assert _apy_cast(_apy_exact(2**63 - 1, 63, 0), fmt, rounding, Overflow.WRAP) == 1


# --------------------------------------------------------------------------------------------
# requantize against the oracles
#
# Each Hypothesis example is checked under all six rounding x overflow modes: drawing an example
# costs far more than checking it, so looping is ~6x cheaper than a pytest parametrization for
# the same number of cases per mode.  Assertion messages name the mode.
# --------------------------------------------------------------------------------------------


def _tie_result(k: int, rounding: Rounding) -> int:
    """Hand rule for a tie k + 1/2 before overflow: k, k + 1, or whichever of the two is even."""
    return {
        Rounding.TRUNCATE: k,
        Rounding.ROUND_HALF_UP: k + 1,
        Rounding.ROUND_HALF_EVEN: k + (k & 1),
    }[rounding]


@settings(max_examples=400, deadline=None, database=None)
@given(case=cases(signed=True))
def test_requantize_signed_matches_apytypes(case: tuple[FxFormat, int, int]) -> None:
    fmt, raw, from_frac = case
    source = _apy_exact(raw, from_frac, fmt.frac)
    for rounding, ovf in MODES:
        got = requantize(raw, from_frac, fmt, rounding, ovf)
        mode = (rounding.value, ovf.value)
        assert got[0] == _apy_cast(source, fmt, rounding, ovf), mode
        assert got == _ref_quantize(_exact(raw, from_frac), fmt, rounding, ovf), mode


@settings(max_examples=250, deadline=None, database=None)
@given(case=cases(signed=True, words=st.integers(32, 63)))
def test_requantize_signed_wide_words_match_apytypes(case: tuple[FxFormat, int, int]) -> None:
    fmt, raw, from_frac = case
    source = _apy_exact(raw, from_frac, fmt.frac)
    for rounding, ovf in MODES:
        got = requantize(raw, from_frac, fmt, rounding, ovf)
        mode = (rounding.value, ovf.value)
        assert got[0] == _apy_cast(source, fmt, rounding, ovf), mode
        assert got[1] == _ref_quantize(_exact(raw, from_frac), fmt, rounding, ovf)[1], mode


@settings(max_examples=250, deadline=None, database=None)
@given(case=tie_cases(signed=True))
def test_requantize_exact_ties_match_apytypes(case: tuple[FxFormat, int, int, int]) -> None:
    fmt, raw, from_frac, k = case
    source = _apy_exact(raw, from_frac, fmt.frac)
    for rounding, ovf in MODES:
        got = requantize(raw, from_frac, fmt, rounding, ovf)
        mode = (rounding.value, ovf.value)
        assert got[0] == _apy_cast(source, fmt, rounding, ovf), mode
        assert got == _ref_overflow(_tie_result(k, rounding), fmt, ovf), mode


@settings(max_examples=300, deadline=None, database=None)
@given(case=cases(signed=False))
def test_requantize_unsigned_matches_reference(case: tuple[FxFormat, int, int]) -> None:
    fmt, raw, from_frac = case
    source = _apy_exact(raw, from_frac, fmt.frac)
    for rounding, ovf in MODES:
        got = requantize(raw, from_frac, fmt, rounding, ovf)
        mode = (rounding.value, ovf.value)
        assert got == _ref_quantize(_exact(raw, from_frac), fmt, rounding, ovf), mode
        # Rounding cross-checked with apytypes (into a signed format too wide to overflow),
        # unsigned overflow by hand.
        rounded = _apy_round_only(source, fmt.frac, rounding)
        assert got == _ref_overflow(rounded, fmt, ovf), mode


@settings(max_examples=150, deadline=None, database=None)
@given(case=tie_cases(signed=False))
def test_requantize_unsigned_ties(case: tuple[FxFormat, int, int, int]) -> None:
    fmt, raw, from_frac, k = case
    for rounding, ovf in MODES:
        expected = _ref_overflow(_tie_result(k, rounding), fmt, ovf)
        got = requantize(raw, from_frac, fmt, rounding, ovf)
        assert got == expected, (rounding.value, ovf.value)


@st.composite
def small_float_cases(draw: st.DrawFn, signed: bool) -> tuple[FxFormat, int, int]:
    """Small-word cases whose value raw * 2**-from_frac is an exact double."""
    fmt = draw(formats(signed, words=st.integers(1, 24)))
    from_frac = draw(st.integers(-4, fmt.frac + 8))
    lim = 2 ** min(fmt.word + 4 + max(from_frac - fmt.frac, 0), 50)
    raw = draw(st.one_of(st.integers(-lim, lim), st.sampled_from([-1, 0, 1])))
    return fmt, raw, from_frac


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
@settings(max_examples=150, deadline=None, database=None)
@given(data=st.data())
def test_requantize_small_words_match_fxpmath(signed: bool, data: st.DataObject) -> None:
    fmt, raw, from_frac = data.draw(small_float_cases(signed))
    value = math.ldexp(raw, -from_frac)
    assert Fraction(value) == _exact(raw, from_frac)
    for rounding, ovf in MODES:
        ref = Fxp(
            value,
            signed=signed,
            n_word=fmt.word,
            n_frac=fmt.frac,
            rounding=FXP_Q[rounding],
            overflow=FXP_O[ovf],
        )
        got = requantize(raw, from_frac, fmt, rounding, ovf)[0]
        assert got == int(ref.val), (rounding.value, ovf.value)


# --------------------------------------------------------------------------------------------
# quantize_value
# --------------------------------------------------------------------------------------------


@st.composite
def float_cases(draw: st.DrawFn, signed: bool) -> tuple[FxFormat, float]:
    """A format and a float: near its range / on its half-LSB grid (ties), or anything."""
    fmt = draw(formats(signed))
    if draw(st.booleans()):
        value = draw(st.floats(allow_nan=False, allow_infinity=False))
    else:
        n = draw(st.integers(4 * fmt.raw_min - 8, 4 * fmt.raw_max + 8))
        value = math.ldexp(n, -(fmt.frac + draw(st.integers(0, 3))))  # odd n, +1: a tie
    return fmt, value


@settings(max_examples=300, deadline=None, database=None)
@given(case=float_cases(signed=True))
def test_quantize_float_signed_matches_apytypes(case: tuple[FxFormat, float]) -> None:
    fmt, value = case
    # from_float itself rounds ties away from zero and wraps, so it only builds an exact wide
    # source (1100 + 1100 bits hold every finite double); the cast does the quantization.
    wide = apy.APyFixed.from_float(value, int_bits=1100, frac_bits=1100)
    assert wide.to_fraction() == Fraction(value)
    for rounding, ovf in MODES:
        got = quantize_value(value, fmt, rounding, ovf)
        mode = (rounding.value, ovf.value)
        assert got[0] == _apy_cast(wide, fmt, rounding, ovf), mode
        assert got == _ref_quantize(Fraction(value), fmt, rounding, ovf), mode


@settings(max_examples=200, deadline=None, database=None)
@given(case=float_cases(signed=False))
def test_quantize_float_unsigned_matches_reference(case: tuple[FxFormat, float]) -> None:
    fmt, value = case
    for rounding, ovf in MODES:
        expected = _ref_quantize(Fraction(value), fmt, rounding, ovf)
        assert quantize_value(value, fmt, rounding, ovf) == expected, (rounding.value, ovf.value)


@settings(max_examples=200, deadline=None, database=None)
@given(
    fmt=st.one_of(formats(signed=True), formats(signed=False)),
    num=st.integers(-(2**80), 2**80),
    den=st.integers(1, 2**40),
)
def test_quantize_fraction_and_int_match_reference(fmt: FxFormat, num: int, den: int) -> None:
    """Non-dyadic rationals (1/3, ...) are rounded exactly, and ints are accepted."""
    x = Fraction(num, den)
    for rounding, ovf in MODES:
        mode = (rounding.value, ovf.value)
        assert quantize_value(x, fmt, rounding, ovf) == _ref_quantize(x, fmt, rounding, ovf), mode
        expected = _ref_quantize(Fraction(num), fmt, rounding, ovf)
        assert quantize_value(num, fmt, rounding, ovf) == expected, mode


def test_quantize_value_is_exact_not_float() -> None:
    # The double 0.1 is 3602879701896397 / 2**55, slightly above 1/10: with 60 fraction bits
    # its code (exactly 3602879701896397 * 32) differs from the code of 1/10.
    fmt = FxFormat(True, 63, 3)
    assert quantize_value(0.1, fmt, Rounding.TRUNCATE, Overflow.SATURATE) == (
        3602879701896397 * 32,
        False,
    )
    assert quantize_value(Fraction(1, 10), fmt, Rounding.TRUNCATE, Overflow.SATURATE) == (
        115292150460684697,  # floor(2**60 / 10) = floor(...697.6)
        False,
    )
    assert quantize_value(Fraction(1, 10), fmt, Rounding.ROUND_HALF_UP, Overflow.SATURATE) == (
        115292150460684698,
        False,
    )
    assert quantize_value(
        Fraction(1, 3), FxFormat(True, 8, 1), Rounding.ROUND_HALF_EVEN, Overflow.SATURATE
    ) == (43, False)  # 128/3 = 42.67
    assert quantize_value(
        Fraction(-1, 3), FxFormat(True, 8, 1), Rounding.TRUNCATE, Overflow.SATURATE
    ) == (-43, False)  # floor(-42.67)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_quantize_value_rejects_non_finite(bad: float) -> None:
    with pytest.raises(ValueError, match="finite"):
        quantize_value(bad, FxFormat(True, 16, 2), Rounding.TRUNCATE, Overflow.SATURATE)


@pytest.mark.parametrize("bad", [True, "1.0", None, 1j])
def test_quantize_value_rejects_non_numbers(bad: object) -> None:
    with pytest.raises(ValueError):
        quantize_value(bad, FxFormat(True, 16, 2), Rounding.TRUNCATE, Overflow.SATURATE)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# shift_round and overflow, hand-derived
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "shift", "trn", "half_up", "half_even"),
    [
        (5, 1, 2, 3, 2),  # 2.5
        (-5, 1, -3, -2, -2),  # -2.5
        (7, 1, 3, 4, 4),  # 3.5
        (-7, 1, -4, -3, -4),  # -3.5
        (1, 1, 0, 1, 0),  # 0.5
        (-1, 1, -1, 0, 0),  # -0.5
        (6, 2, 1, 2, 2),  # 1.5
        (-6, 2, -2, -1, -2),  # -1.5
        (5, 2, 1, 1, 1),  # 1.25
        (-5, 2, -2, -1, -1),  # -1.25
        (-7, 2, -2, -2, -2),  # -1.75
        (0, 40, 0, 0, 0),
        (-1, 64, -1, 0, 0),  # -2**-64
        (2**100 + 2**99, 100, 1, 2, 2),  # 1.5 with a huge shift
        (-(2**100) - 2**99, 100, -2, -1, -2),  # -1.5
        (3 * 2**199, 200, 1, 2, 2),  # 1.5
        (9, 0, 9, 9, 9),  # shift 0 is the identity
        (-9, -3, -72, -72, -72),  # negative shift: exact left shift
    ],
)
def test_shift_round_table(value: int, shift: int, trn: int, half_up: int, half_even: int) -> None:
    assert shift_round(value, shift, Rounding.TRUNCATE) == trn
    assert shift_round(value, shift, Rounding.ROUND_HALF_UP) == half_up
    assert shift_round(value, shift, Rounding.ROUND_HALF_EVEN) == half_even


@settings(max_examples=300, deadline=None, database=None)
@given(value=st.integers(-(2**300), 2**300), shift=st.integers(-20, 320))
def test_shift_round_matches_reference(value: int, shift: int) -> None:
    for rounding in Rounding:
        expected = _ref_round(_exact(value, shift), rounding)
        assert shift_round(value, shift, rounding) == expected, rounding.value


def test_modes_accept_their_string_values() -> None:
    assert Rounding("round-half-even") is Rounding.ROUND_HALF_EVEN
    assert Overflow("wrap") is Overflow.WRAP
    assert [m.value for m in Rounding] == ["truncate", "round-half-up", "round-half-even"]
    assert [m.value for m in Overflow] == ["saturate", "wrap"]
    fmt = FxFormat(True, 8, 8)
    assert shift_round(5, 1, "round-half-up") == 3  # type: ignore[arg-type]
    assert shift_round(5, 0, "truncate") == 5  # type: ignore[arg-type]
    assert requantize(5, 1, fmt, "round-half-even", "wrap") == (2, False)  # type: ignore[arg-type]


def test_unknown_modes_are_rejected() -> None:
    fmt = FxFormat(True, 8, 8)
    with pytest.raises(ValueError, match="rounding"):
        shift_round(5, 1, "nearest")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="rounding"):
        shift_round(5, 0, "nearest")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="rounding"):
        quantize_value(0.5, fmt, "nearest", Overflow.WRAP)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="overflow"):
        overflow(5, fmt, "clip")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="overflow"):
        overflow(500, fmt, "clip")  # type: ignore[arg-type]


S8 = FxFormat(True, 8, 8)
U8 = FxFormat(False, 8, 8)


@pytest.mark.parametrize(
    ("fmt", "raw", "saturated", "wrapped", "overflowed"),
    [
        (S8, 0, 0, 0, False),
        (S8, 127, 127, 127, False),
        (S8, -128, -128, -128, False),
        (S8, 128, 127, -128, True),
        (S8, 255, 127, -1, True),
        (S8, 256, 127, 0, True),
        (S8, -129, -128, 127, True),
        (S8, -256, -128, 0, True),
        (S8, 7 * 256 + 5, 127, 5, True),
        (S8, -(2**70) - 3, -128, -3, True),
        (U8, 0, 0, 0, False),
        (U8, 255, 255, 255, False),
        (U8, 256, 255, 0, True),
        (U8, 300, 255, 44, True),
        (U8, -1, 0, 255, True),
        (U8, -256, 0, 0, True),
        (FxFormat(True, 1, 1), 1, 0, -1, True),
        (FxFormat(True, 1, 1), -2, -1, 0, True),
        (FxFormat(False, 1, 1), 2, 1, 0, True),
        (FxFormat(False, 1, 1), -1, 0, 1, True),
        (FxFormat(True, 64, 64), 2**63, 2**63 - 1, -(2**63), True),
        (FxFormat(False, 64, 64), 2**64 + 1, 2**64 - 1, 1, True),
    ],
)
def test_overflow_table(
    fmt: FxFormat, raw: int, saturated: int, wrapped: int, overflowed: bool
) -> None:
    assert overflow(raw, fmt, Overflow.SATURATE) == (saturated, overflowed)
    assert overflow(raw, fmt, Overflow.WRAP) == (wrapped, overflowed)


def test_requantize_rounding_then_overflow() -> None:
    # 127.5 in <±8,8>: half-up rounds to 128, which then overflows.
    assert requantize(255, 1, S8, Rounding.ROUND_HALF_UP, Overflow.SATURATE) == (127, True)
    assert requantize(255, 1, S8, Rounding.ROUND_HALF_UP, Overflow.WRAP) == (-128, True)
    assert requantize(255, 1, S8, Rounding.ROUND_HALF_EVEN, Overflow.SATURATE) == (127, True)
    assert requantize(255, 1, S8, Rounding.TRUNCATE, Overflow.WRAP) == (127, False)
    # -128.5: truncation goes to -129 and overflows, rounding goes to -128 and does not.
    assert requantize(-257, 1, S8, Rounding.TRUNCATE, Overflow.SATURATE) == (-128, True)
    assert requantize(-257, 1, S8, Rounding.TRUNCATE, Overflow.WRAP) == (127, True)
    assert requantize(-257, 1, S8, Rounding.ROUND_HALF_UP, Overflow.WRAP) == (-128, False)
    # -0.5 LSB to unsigned: truncation gives -1, an overflow; half-up gives 0.
    assert requantize(-1, 1, U8, Rounding.TRUNCATE, Overflow.SATURATE) == (0, True)
    assert requantize(-1, 1, U8, Rounding.TRUNCATE, Overflow.WRAP) == (255, True)
    assert requantize(-1, 1, U8, Rounding.ROUND_HALF_UP, Overflow.WRAP) == (0, False)
    # from_frac below fmt.frac: exact left shift.  3 * 2**-2 into <±16,4> (12 frac bits).
    assert requantize(3, 2, FxFormat(True, 16, 4), Rounding.TRUNCATE, Overflow.WRAP) == (
        3 << 10,
        False,
    )


# --------------------------------------------------------------------------------------------
# FxFormat
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("fmt", "label", "frac", "raw_min", "raw_max", "lsb", "min_value", "max_value"),
    [
        (
            FxFormat(True, 24, 3),
            "<±24,3>",
            21,
            -(2**23),
            2**23 - 1,
            Fraction(1, 2**21),
            -4,
            4 - Fraction(1, 2**21),
        ),
        (
            FxFormat(False, 16, 4),
            "<+16,4>",
            12,
            0,
            2**16 - 1,
            Fraction(1, 2**12),
            0,
            16 - Fraction(1, 2**12),
        ),
        (
            FxFormat(True, 16, 1),
            "<±16,1>",
            15,
            -(2**15),
            2**15 - 1,
            Fraction(1, 2**15),
            -1,
            1 - Fraction(1, 2**15),
        ),
        (
            FxFormat(False, 16, 0),
            "<+16,0>",
            16,
            0,
            2**16 - 1,
            Fraction(1, 2**16),
            0,
            1 - Fraction(1, 2**16),
        ),
        (
            FxFormat(True, 8, -2),
            "<±8,-2>",
            10,
            -128,
            127,
            Fraction(1, 1024),
            Fraction(-1, 8),
            Fraction(127, 1024),
        ),
        (FxFormat(False, 8, -2), "<+8,-2>", 10, 0, 255, Fraction(1, 1024), 0, Fraction(255, 1024)),
        (FxFormat(True, 8, 8), "<±8,8>", 0, -128, 127, 1, -128, 127),
        (FxFormat(True, 1, 1), "<±1,1>", 0, -1, 0, 1, -1, 0),
        (FxFormat(False, 1, 1), "<+1,1>", 0, 0, 1, 1, 0, 1),
        (FxFormat(True, 1, -5), "<±1,-5>", 6, -1, 0, Fraction(1, 64), Fraction(-1, 64), 0),
        (FxFormat(True, 64, 64), "<±64,64>", 0, -(2**63), 2**63 - 1, 1, -(2**63), 2**63 - 1),
        (
            FxFormat(False, 64, 32),
            "<+64,32>",
            32,
            0,
            2**64 - 1,
            Fraction(1, 2**32),
            0,
            2**32 - Fraction(1, 2**32),
        ),
    ],
)
def test_format_properties(
    fmt: FxFormat,
    label: str,
    frac: int,
    raw_min: int,
    raw_max: int,
    lsb: Fraction,
    min_value: Fraction,
    max_value: Fraction,
) -> None:
    assert fmt.label == label
    assert fmt.frac == frac
    assert (fmt.raw_min, fmt.raw_max) == (raw_min, raw_max)
    assert isinstance(fmt.lsb, Fraction)
    assert isinstance(fmt.min_value, Fraction)
    assert isinstance(fmt.max_value, Fraction)
    assert (fmt.lsb, fmt.min_value, fmt.max_value) == (lsb, min_value, max_value)
    assert fmt.to_dict() == {"signed": fmt.signed, "word": fmt.word, "integer": fmt.integer}
    assert FxFormat(**fmt.to_dict()) == fmt


def test_format_is_frozen_and_hashable() -> None:
    fmt = FxFormat(True, 16, 2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fmt.word = 17  # type: ignore[misc]
    assert {fmt, FxFormat(True, 16, 2)} == {fmt}
    assert FxFormat(True, 16, 2) != FxFormat(False, 16, 2)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"signed": True, "word": 0, "integer": 0}, "word length must be in 1..1024"),
        ({"signed": True, "word": -3, "integer": -4}, "word length must be in 1..1024"),
        ({"signed": True, "word": 1025, "integer": 1}, "word length must be in 1..1024"),
        ({"signed": True, "word": 16, "integer": 17}, "exceeds the word length"),
        ({"signed": False, "word": 1, "integer": 2}, "exceeds the word length"),
        ({"signed": True, "word": 16, "integer": -1025}, "must be >= -1024"),
        ({"signed": True, "word": 16.0, "integer": 2}, "word length must be an int"),
        ({"signed": True, "word": True, "integer": 1}, "word length must be an int"),
        ({"signed": True, "word": 16, "integer": 2.0}, "integer word length must be an int"),
        ({"signed": 1, "word": 16, "integer": 2}, "'signed' must be a bool"),
        ({"signed": "yes", "word": 16, "integer": 2}, "'signed' must be a bool"),
    ],
)
def test_format_validation(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        FxFormat(**kwargs)  # type: ignore[arg-type]


def test_format_extremes_are_accepted() -> None:
    assert FxFormat(True, 1024, 1024).raw_max == 2**1023 - 1
    assert FxFormat(True, 16, -1024).frac == 1040
    assert FxFormat(False, 16, 16).frac == 0


# --------------------------------------------------------------------------------------------
# raw_to_fraction / raw_to_float
# --------------------------------------------------------------------------------------------


def test_raw_to_value() -> None:
    fmt = FxFormat(True, 16, 4)
    assert raw_to_fraction(-(2**15), fmt) == -8
    assert raw_to_fraction(3, fmt) == Fraction(3, 4096)
    assert raw_to_float(2**15 - 1, fmt) == 8 - 2**-12
    assert raw_to_float(-1, FxFormat(True, 8, -2)) == -(2**-10)
    # 63-bit codes: the float is the correctly rounded value, not the truncated one.
    wide = FxFormat(True, 63, 1)
    assert raw_to_float(2**62 - 1, wide) == 1.0
    assert raw_to_fraction(2**62 - 1, wide) == 1 - Fraction(1, 2**62)
    for bad in (2**15, -(2**15) - 1):
        with pytest.raises(ValueError, match="outside <±16,4>"):
            raw_to_fraction(bad, fmt)
    with pytest.raises(ValueError, match="outside"):
        raw_to_float(-1, FxFormat(False, 8, 0))


@settings(max_examples=150, deadline=None, database=None)
@given(data=st.data())
def test_raw_round_trips(data: st.DataObject) -> None:
    fmt = data.draw(st.one_of(formats(signed=True), formats(signed=False)))
    raw = data.draw(st.integers(fmt.raw_min, fmt.raw_max))
    value = raw_to_fraction(raw, fmt)
    assert raw_to_float(raw, fmt) == float(value)
    for rounding, ovf in MODES:
        assert quantize_value(value, fmt, rounding, ovf) == (raw, False)
        assert requantize(raw, fmt.frac, fmt, rounding, ovf) == (raw, False)


# --------------------------------------------------------------------------------------------
# integer_bits_for
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("max_abs", "signed", "expected"),
    [
        (0, True, 1),
        (0.0, True, 1),
        (0, False, 0),
        (1.0, True, 2),  # +1.0 is not representable with one integer bit
        (0.99, True, 1),
        (0.5, True, 1),
        (0.49, True, 0),
        (0.25, True, 0),
        (0.1, True, -2),  # <±w,-2> spans [-1/8, 1/8)
        (Fraction(1, 3), True, 0),
        (2**-10, True, -8),
        (1.5, True, 2),
        (2.0, True, 3),
        (3.999, True, 3),
        (4, True, 4),
        (2.0**62, True, 64),
        (2.0**62 - 1024, True, 63),
        (1.0, False, 1),
        (0.99, False, 0),
        (0.5, False, 0),
        (0.1, False, -3),
        (255, False, 8),
        (255.9, False, 8),
        (256, False, 9),
        (5e-324, True, -1072),
    ],
)
def test_integer_bits_for_table(max_abs: float | Fraction, signed: bool, expected: int) -> None:
    assert integer_bits_for(max_abs, signed) == expected


@pytest.mark.parametrize("signed", [True, False])
@settings(max_examples=150, deadline=None, database=None)
@given(
    max_abs=st.one_of(
        st.floats(min_value=2**-60, max_value=2**60),
        st.integers(1, 2**70).map(lambda n: Fraction(n, 2**20)),
        st.builds(Fraction, st.integers(1, 10**9), st.integers(1, 10**9)),
    )
)
def test_integer_bits_for_is_tight(signed: bool, max_abs: float | Fraction) -> None:
    """max_abs (and -max_abs) fit with enough fraction bits; one integer bit fewer does not."""
    i = integer_bits_for(max_abs, signed)
    x = Fraction(max_abs)
    sign_bit = 1 if signed else 0
    assert Fraction(2) ** (i - sign_bit) > x >= Fraction(2) ** (i - sign_bit - 1)
    # With a fine LSB (exact for dyadic values) both ends fit, and fail with one bit fewer.
    word = max(i, 0) + 130
    for integer, fits in ((i, True), (i - 1, False)):
        fmt = FxFormat(signed, word, integer)
        for v in (x, -x) if signed else (x,):
            _, overflowed = quantize_value(v, fmt, Rounding.TRUNCATE, Overflow.SATURATE)
            if fits:
                assert not overflowed
        if not fits:
            assert quantize_value(x, fmt, Rounding.TRUNCATE, Overflow.SATURATE)[1]


@pytest.mark.parametrize("bad", [-1, -0.5, math.nan, math.inf, -math.inf])
def test_integer_bits_for_rejects(bad: float) -> None:
    with pytest.raises(ValueError):
        integer_bits_for(bad)
