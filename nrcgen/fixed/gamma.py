"""The gamma ~ 1 gain-matching problem in fixed point (paper Sec. IV-A-2).

With k = gamma/|G(0)| and gamma -> 1 the inner loop gets a pole at s = 0 (z = 1). In
fixed point the loop's DC gain is gamma_eff = -|G(0)| C_dq(z = 1), which depends on the
quantized coefficients: gamma_eff > 1 makes the inner loop unstable.

* DF1 (b0 + b1 z^-1)/(1 + a1 z^-1) with every coefficient rounded to nearest: C_dq(1) =
  (b0q + b1q)/(1 + a1q) moves by the rounding errors divided by (1 - alpha), and the sign
  of gamma_eff - 1 depends on the word length.
* The structural all-pass / split form C_d = k (1 - 2 LP(z)), LP of DC gain exactly 1 for
  any quantized coefficient: C_dq(1) = -k_q exactly, so gamma_eff = |G(0)| k_q, and
  rounding k_q toward zero gives gamma_eff <= gamma requested (strictly < 1 when 1 is
  requested: one LSB lower).

Stability is judged on the sampled loop: the plant discretized exactly for a zero-order
hold (fractional delay included) with the quantized NRC in feedback. The taming low-pass
of a tamed NRC (DC gain 1, so gamma_eff is unchanged) is not yet in that loop.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from fractions import Fraction

import numpy as np

from nrcgen.controller.sections import DiscreteDesign
from nrcgen.design.schema import Design
from nrcgen.fixed.arithmetic import FxFormat, Overflow, Rounding, integer_bits_for, quantize_value
from nrcgen.lti.plant import inner_loop_poles_z, sampled_plant

TABLE_FRAC_BITS = tuple(range(8, 33))


def nrc_discrete(discrete: DiscreteDesign) -> tuple[float, float, float]:
    """(b0/k, b1/k, p) of the discrete NRC k (b0 + b1 z^-1)/(1 - p z^-1) (untamed part):
    the discretized unit section of :func:`nrcgen.controller.sections.discretize`.

    Tustin and matched give the exact all-pass (p - z^-1)/(1 - p z^-1); ZOH gives
    (1 - (2 - p) z^-1)/(1 - p z^-1). All are k (1 - 2 LP(z)) with a DC-exact low-pass.
    """
    section = discrete.section("nrc").unit
    return section.b[0], section.b[1], -section.a[1]


def split_form(b0: float, p_q: float) -> tuple[float, float]:
    """Normalised b0, b1 of 1 - 2 LP(z) for a quantized pole p_q: DC gain exactly -1.

    LP(z) = (1 - p)(w0 + (1 - w0) z^-1)/(1 - p z^-1) with w0 = 1/2 (all-pass) or 0 (ZOH).
    """
    w0 = 0.5 if abs(b0 - 1.0) > 1e-9 else 0.0
    return 1.0 - 2.0 * w0 * (1.0 - p_q), -p_q - 2.0 * (1.0 - w0) * (1.0 - p_q)


def coefficient_format(value: float, word: int) -> FxFormat:
    """The coefficient's format: the fewest integer bits that hold it, the rest fraction."""
    integer = integer_bits_for(abs(value), signed=True)
    return FxFormat(signed=True, word=word, integer=integer)


def _fmt_frac(value: float, frac_bits: int) -> FxFormat:
    """``frac_bits`` fraction bits and the integer bits that hold ``value`` (a value below
    the LSB gets a one-bit word: it rounds to 0 or one LSB)."""
    integer = max(integer_bits_for(abs(value), signed=True), 1 - frac_bits)
    return FxFormat(signed=True, word=integer + frac_bits, integer=integer)


def directed_gain(design: Design, fmt: FxFormat) -> tuple[int, Fraction]:
    """k_q rounded toward zero so that |G(0)| k_q <= gamma requested, and < 1 for gamma = 1."""
    raw, _ = quantize_value(design.k, fmt, Rounding.TRUNCATE, Overflow.SATURATE)
    gain = Fraction(design.plant.gain)
    requested = design.damping.gamma
    limit = Fraction(requested) if requested is not None else gain * Fraction(design.k)
    while raw > 0 and (
        gain * raw * fmt.lsb > limit or (design.gamma_is_one and gain * raw * fmt.lsb >= 1)
    ):
        raw -= 1
    return raw, raw * fmt.lsb


def df1_gamma_effective(
    design: Design, frac_bits: int, b0: float, b1: float, pole: float
) -> tuple[float, tuple[tuple[float, float], tuple[float, float]]]:
    """gamma_eff of the DF1 NRC with every coefficient rounded to nearest (ties to even)."""
    k = design.k
    coeffs = {"b0": k * b0, "b1": k * b1, "a1": -pole}
    q = {}
    for name, value in coeffs.items():
        fmt = _fmt_frac(value, frac_bits)
        raw, _ = quantize_value(value, fmt, Rounding.ROUND_HALF_EVEN, Overflow.SATURATE)
        q[name] = raw * fmt.lsb
    dc = (q["b0"] + q["b1"]) / (1 + q["a1"])
    gamma_eff = float(-Fraction(design.plant.gain) * dc)
    return gamma_eff, ((float(q["b0"]), float(q["b1"])), (1.0, float(q["a1"])))


@dataclass(frozen=True)
class GammaInnerLoop:
    """The sampled first-order inner loop of the quantized NRC (untamed) around the ZOH
    plant: stability and its slow pole (nearest z = 1; ``time_constant_s`` None when it
    does not decay)."""

    stable: bool
    slow_pole_z: list[float]
    slow_pole_hz: float
    time_constant_s: float | None


def _inner_loop(poles: np.ndarray, sample_time_s: float) -> GammaInnerLoop:
    slow = poles[int(np.argmin(np.abs(poles - 1.0)))]
    s = complex(np.log(slow)) / sample_time_s
    return GammaInnerLoop(
        stable=bool(np.all(np.abs(poles) < 1.0)),
        slow_pole_z=[float(slow.real), float(slow.imag)],
        slow_pole_hz=abs(s) / (2 * math.pi),
        time_constant_s=(-1.0 / s.real) if s.real < 0 else None,
    )


@dataclass(frozen=True)
class GammaRow:
    """One coefficient fraction width of the gamma table: gamma_eff and inner-loop stability
    of DF1 with every coefficient rounded to nearest and of the chosen all-pass form."""

    frac_bits: int
    df1_round_gamma_effective: float
    df1_round_stable: bool
    chosen_gamma_effective: float
    chosen_stable: bool


@dataclass(frozen=True)
class WidthRow(GammaRow):
    """A :class:`GammaRow` with the inner-loop poles (z-plane) of both forms."""

    df1_round_poles_z: np.ndarray
    chosen_poles_z: np.ndarray

    def table_row(self) -> GammaRow:
        return GammaRow(
            self.frac_bits,
            self.df1_round_gamma_effective,
            self.df1_round_stable,
            self.chosen_gamma_effective,
            self.chosen_stable,
        )


def width_sweep(discrete: DiscreteDesign) -> list[WidthRow]:
    """Per coefficient fraction width (8..32): DF1 with every coefficient rounded to nearest
    versus the all-pass/split form with k toward zero: gamma_eff, the sampled first-order
    inner loop's poles (z-plane) and stability. The gamma table and its plot both use it."""
    design = discrete.design
    b0, b1, alpha = nrc_discrete(discrete)
    plant = sampled_plant(design)
    gain = Fraction(design.plant.gain)
    rows: list[WidthRow] = []
    for bits in TABLE_FRAC_BITS:
        df1_gamma, (b, a) = df1_gamma_effective(design, bits, b0, b1, alpha)
        df1_poles = inner_loop_poles_z(plant, b, a)
        _, tk = directed_gain(design, _fmt_frac(design.k, bits))
        ta_fmt = _fmt_frac(alpha, bits)
        ta_raw, _ = quantize_value(alpha, ta_fmt, Rounding.ROUND_HALF_EVEN, Overflow.SATURATE)
        ta = float(ta_raw * ta_fmt.lsb)
        t0, t1 = split_form(b0, ta)
        chosen_poles = inner_loop_poles_z(plant, (float(tk) * t0, float(tk) * t1), (1.0, -ta))
        rows.append(
            WidthRow(
                frac_bits=bits,
                df1_round_gamma_effective=df1_gamma,
                df1_round_stable=bool(np.all(np.abs(df1_poles) < 1.0)),
                chosen_gamma_effective=float(gain * tk),
                chosen_stable=bool(np.all(np.abs(chosen_poles) < 1.0)),
                df1_round_poles_z=df1_poles,
                chosen_poles_z=chosen_poles,
            )
        )
    return rows


@dataclass(frozen=True)
class GammaMatching:
    gamma_requested: float
    gamma_effective: float
    one_minus_gamma_effective: float
    k: float
    k_quantized: float
    k_quantized_raw: int
    k_format: FxFormat
    nrc_structure: str
    directed_rounding: str
    inner_loop: GammaInnerLoop
    dc_gain_inner_loop: float | None
    steady_state_error_p_only: float
    plant_dc_gain_error_tolerated: float
    gamma_table: tuple[GammaRow, ...]

    def to_dict(self) -> dict[str, object]:
        """report.json's gamma fields of ``fixed`` (``k_format`` with its label)."""
        out = asdict(self)
        out["k_format"] = self.k_format.to_dict() | {"label": self.k_format.label}
        return out


def analyze_gamma(discrete: DiscreteDesign) -> GammaMatching:
    """gamma_eff, directed rounding of k and the DF1-versus-all-pass table (Sec. IV-A-2)."""
    design = discrete.design
    b0, b1, alpha = nrc_discrete(discrete)
    k = design.k
    word = design.fixed_point.coefficients.word
    fmt = coefficient_format(k, word)
    raw, k_q = directed_gain(design, fmt)
    gain = Fraction(design.plant.gain)
    gamma_eff = float(gain * k_q)
    plant = sampled_plant(design)
    alpha_q_fmt = coefficient_format(alpha, word)
    alpha_raw, _ = quantize_value(alpha, alpha_q_fmt, Rounding.ROUND_HALF_EVEN, Overflow.SATURATE)
    alpha_q = float(alpha_raw * alpha_q_fmt.lsb)
    kq = float(k_q)
    n0, n1 = split_form(b0, alpha_q)
    poles = inner_loop_poles_z(plant, (kq * n0, kq * n1), (1.0, -alpha_q))
    table = tuple(row.table_row() for row in width_sweep(discrete))
    g = design.plant.gain
    kp = design.tracking.kp
    return GammaMatching(
        gamma_requested=design.gamma,
        gamma_effective=gamma_eff,
        one_minus_gamma_effective=float(1 - gain * k_q),
        k=k,
        k_quantized=kq,
        k_quantized_raw=raw,
        k_format=fmt,
        nrc_structure="allpass",
        directed_rounding=(
            "k rounded toward zero; gamma = 1 requested: one LSB below 1"
            if design.gamma_is_one
            else "k rounded toward zero"
        ),
        inner_loop=_inner_loop(poles, design.sample_time_s),
        dc_gain_inner_loop=g / (1 - gamma_eff) if gamma_eff < 1 else None,
        steady_state_error_p_only=(1 - gamma_eff) / (1 - gamma_eff + g * kp),
        plant_dc_gain_error_tolerated=1 / gamma_eff - 1,
        gamma_table=table,
    )
