"""The gamma ~ 1 gain-matching analysis against closed forms (paper Sec. IV-A-2, ERRATA)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import scipy.signal
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from nrcgen.analysis import sampled
from nrcgen.controller.sections import discretize
from nrcgen.fixed import gamma as gm
from nrcgen.lti.discretize import nrc_allpass_alpha
from nrcgen.lti.plant import plant_ss
from tests.conftest import design_from, example_dict


def _gamma_one_p621():
    data = example_dict()
    del data["damping"]["k"]
    data["damping"]["gamma"] = 1.0
    return design_from(data)


def _df1_closed_form(g: float, k: float, alpha: float, bits: int) -> float:
    """gamma_eff = -g (b0q + b1q)/(1 + a1q), each coefficient round(x 2^f)/2^f (ties even)."""
    scale = 2**bits
    b0 = Fraction(round(k * alpha * scale), scale)
    b1 = Fraction(round(-k * scale), scale)
    a1 = Fraction(round(-alpha * scale), scale)
    return float(-Fraction(g) * (b0 + b1) / (1 + a1))


def test_table_against_closed_forms(p621) -> None:
    result = gm.analyze_gamma(discretize(p621))
    alpha = nrc_allpass_alpha(p621.omega_a_rad_s, p621.sample_time_s)
    assert [row.frac_bits for row in result.gamma_table] == list(range(8, 33))
    for row in result.gamma_table:
        bits = row.frac_bits
        expected = _df1_closed_form(0.5236, 1.9095, alpha, bits)
        assert row.df1_round_gamma_effective == pytest.approx(expected, rel=1e-15)
        # all-pass + directed rounding: gamma_eff = g floor(k 2^f)/2^f exactly
        k_q = Fraction(math.floor(1.9095 * 2**bits), 2**bits)
        assert row.chosen_gamma_effective == float(Fraction(0.5236) * k_q)
        assert row.chosen_gamma_effective <= result.gamma_requested
        assert row.chosen_stable


def test_df1_rounding_sign_is_random_in_the_width() -> None:
    """ERRATA: DF1 round-to-nearest at gamma = 1 is above 1 at 12 bits (unstable), and
    gamma_eff - 1 changes sign over the widths; the all-pass stays below 1 everywhere.

    (ERRATA prints +4.6e-5 at 12 bits; with 12 fraction bits on every coefficient the
    closed form gives +3.85e-5: the convention behind its figure is not stated.)"""
    result = gm.analyze_gamma(discretize(_gamma_one_p621()))
    rows = {row.frac_bits: row for row in result.gamma_table}
    k, alpha = 1 / 0.5236, nrc_allpass_alpha(2 * math.pi * 8 * 739.0, 30e-6)
    assert rows[12].df1_round_gamma_effective == pytest.approx(
        _df1_closed_form(0.5236, k, alpha, 12), rel=1e-15
    )
    assert rows[12].df1_round_gamma_effective > 1
    assert not rows[12].df1_round_stable
    signs = {row.df1_round_gamma_effective > 1 for row in result.gamma_table}
    assert signs == {True, False}
    for row in result.gamma_table:
        assert row.df1_round_stable == (row.df1_round_gamma_effective < 1)
        assert row.chosen_gamma_effective < 1 and row.chosen_stable


def test_gamma_one_requested_stays_strictly_below_one() -> None:
    data = example_dict("textbook_nrc")  # g = 1, k = 1: rounding alone would keep gamma = 1
    result = gm.analyze_gamma(discretize(design_from(data)))
    fmt = result.k_format
    lsb = 2.0 ** -(fmt.word - fmt.integer)
    assert result.gamma_effective == 1 - lsb
    assert result.inner_loop.stable
    assert "one LSB below 1" in result.directed_rounding


def test_slow_pole_and_steady_state_error(p621) -> None:
    """The sampled slow pole matches the continuous -(1 - gamma)/(gamma T_sum) estimate,
    and e_ss = (1 - gamma')/(1 - gamma' + g kp) (ERRATA 9)."""
    result = gm.analyze_gamma(discretize(p621))
    z = complex(*result.inner_loop.slow_pole_z)
    s = np.log(z) / p621.sample_time_s
    g, kp, ge = 0.5236, 1.1257, result.gamma_effective
    assert result.steady_state_error_p_only == pytest.approx((1 - ge) / (1 - ge + g * kp))
    assert result.dc_gain_inner_loop == pytest.approx(g / (1 - ge))
    assert result.plant_dc_gain_error_tolerated == pytest.approx(1 / ge - 1)
    assert result.inner_loop.time_constant_s == pytest.approx(-1 / s.real)
    assert 1.0 < result.inner_loop.time_constant_s < 3.0  # continuous: 1.83 s


def test_sampled_plant_matches_lsim_on_the_sample_instants(p621) -> None:
    """ZOH plant with fractional delay against scipy lsim of the continuous plant."""
    plant = sampled.sampled_plant(p621)
    t_s, steps = p621.sample_time_s, 120
    rng = np.random.default_rng(1)
    u = rng.standard_normal(steps)
    x = np.zeros(plant.phi.shape[0])
    y = []
    for k in range(steps):
        y.append(float(plant.c[0] @ x))
        x = plant.phi @ x + plant.gamma_u[:, 0] * u[k]
    cont = plant_ss(p621.plant.model_copy(update={"delay_s": 0.0}), 0)
    fine = 30  # 1 us steps: the 142 us delay is a whole number of them
    t = np.arange(steps * fine) * t_s / fine
    delay_samples = round(p621.plant.delay_s / (t_s / fine))
    assert delay_samples * t_s / fine == pytest.approx(p621.plant.delay_s, rel=1e-12)
    u_fine = np.concatenate([np.zeros(delay_samples), np.repeat(u, fine)])[: steps * fine]
    _, y_ref, _ = scipy.signal.lsim((cont.a, cont.b, cont.c, [[0.0]]), u_fine, t, interp=False)
    np.testing.assert_allclose(y, y_ref[::fine], rtol=1e-6, atol=1e-9)


@settings(max_examples=60, deadline=None, database=None)
@given(
    gamma=st.floats(0.9, 1.0),
    gain=st.floats(0.05, 20.0),
    n=st.floats(1.0, 10.0),
    ts=st.sampled_from([10e-6, 30e-6, 50e-6]),
    word=st.integers(8, 40),
    give_k=st.booleans(),
)
def test_directed_rounding_never_exceeds_gamma(
    gamma: float, gain: float, n: float, ts: float, word: int, give_k: bool
) -> None:
    data = example_dict("textbook_nrc")
    data["plant"]["gain"] = gain
    data["damping"] = {"n": n, "k": gamma / gain} if give_k else {"n": n, "gamma": gamma}
    data["sample_time_s"] = ts
    data["fixed_point"] = {"coefficients": {"word": word}}
    data["accept"] = {"unstable_inner_loop": True}
    assume(n * 739.0 < 0.5 / ts)  # the NRC corner below Nyquist (else refused at validation)
    design = design_from(data)
    fmt = gm.coefficient_format(design.k, word)
    raw, k_q = gm.directed_gain(design, fmt)
    requested = Fraction(gamma) if not give_k else Fraction(gain) * Fraction(design.k)
    assert Fraction(gain) * k_q <= requested
    if design.gamma_is_one:
        assert Fraction(gain) * k_q < 1
    # and it is the largest such code: one LSB more would break the rule
    assert Fraction(gain) * (raw + 1) * fmt.lsb > requested or design.gamma_is_one
