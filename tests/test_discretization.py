"""Tests of nrcgen.lti.discretize against scipy, python-control and closed forms derived here."""

from __future__ import annotations

import cmath
import math

import control
import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from nrcgen.lti.discretize import (
    DiscreteSection,
    discretize_section,
    frequency_response_error,
    nrc_allpass_alpha,
    phase_error_deg,
    warped_corner_rad_s,
)

T = 30e-6  # the paper's sample time
FS = 1.0 / T
NYQUIST = math.pi / T
TWO_PI = 2.0 * math.pi
K_NRC = 1.9095
OMEGA_A = TWO_PI * 8 * 739.0  # f_a = 5912 Hz
OMEGA_N = TWO_PI * 1478.0
Q_NUM, Q_DEN = 25.0, 0.7
OMEGA_L = TWO_PI * 3000.0
KP, OMEGA_I = 0.5, TWO_PI * 100.0


def nrc() -> tuple[list[float], list[float]]:
    """C_d(s) = k (s - w_a) / (s + w_a)."""
    return [K_NRC, -K_NRC * OMEGA_A], [1.0, OMEGA_A]


def pi_ctrl() -> tuple[list[float], list[float]]:
    """kp (1 + w_i / s) = kp (s + w_i) / s."""
    return [KP, KP * OMEGA_I], [1.0, 0.0]


def notch(wn: float = OMEGA_N, q_num: float = Q_NUM, q_den: float = Q_DEN):
    """((s/wN)^2 + s/(q_num wN) + 1) / ((s/wN)^2 + s/(q_den wN) + 1)."""
    return [1.0 / wn**2, 1.0 / (q_num * wn), 1.0], [1.0 / wn**2, 1.0 / (q_den * wn), 1.0]


def lowpass(wl: float = OMEGA_L) -> tuple[list[float], list[float]]:
    """wl / (s + wl)."""
    return [wl], [1.0, wl]


SECTIONS = {"nrc": nrc(), "pi": pi_ctrl(), "notch": notch(), "lowpass": lowpass()}


def h_cont(num, den, omega):
    s = 1j * np.asarray(omega, dtype=float)
    return np.polyval(num, s) / np.polyval(den, s)


def assert_coeffs(actual, expected, rtol: float = 1e-12) -> None:
    """Vectors agree to rtol relative to the largest expected coefficient."""
    act = np.asarray(actual, dtype=float)
    exp = np.ravel(np.asarray(expected, dtype=float))
    assert act.shape == exp.shape, (act, exp)
    assert np.max(np.abs(act - exp)) <= rtol * np.max(np.abs(exp)), (act, exp)


# ---------------------------------------------------------------- tustin / zoh vs scipy


@pytest.mark.parametrize("name", sorted(SECTIONS))
@pytest.mark.parametrize(("scipy_method", "alpha"), [("bilinear", None), ("gbt", 0.5)])
def test_tustin_matches_scipy(name: str, scipy_method: str, alpha: float | None) -> None:
    num, den = SECTIONS[name]
    d = discretize_section(num, den, T, "tustin")
    bz, az, _ = scipy.signal.cont2discrete((num, den), T, method=scipy_method, alpha=alpha)
    assert d.a[0] == 1.0
    assert_coeffs(d.b, bz)
    assert_coeffs(d.a, az)
    assert d.method == "tustin" and d.prewarp_rad_s is None and d.sample_time_s == T


@pytest.mark.parametrize("name", sorted(SECTIONS))
def test_zoh_matches_scipy(name: str) -> None:
    num, den = SECTIONS[name]
    d = discretize_section(num, den, T, "zoh")
    bz, az, _ = scipy.signal.cont2discrete((num, den), T, method="zoh")
    assert_coeffs(d.b, bz)
    assert_coeffs(d.a, az)


def test_zoh_third_order_matches_scipy() -> None:
    num = np.polymul(notch()[0], [1.0, 2.0 * OMEGA_L])
    den = np.polymul(notch()[1], [1.0, OMEGA_L])
    d = discretize_section(num, den, T, "zoh")
    bz, az, _ = scipy.signal.cont2discrete((num, den), T, method="zoh")
    assert_coeffs(d.b, bz)
    assert_coeffs(d.a, az)


def test_zoh_first_order_lowpass_closed_form() -> None:
    # ZOH of wl/(s+wl): (1 - e) z^-1 / (1 - e z^-1), e = exp(-wl T).
    e = math.exp(-OMEGA_L * T)
    d = discretize_section(*lowpass(), T, "zoh")
    assert_coeffs(d.b, [0.0, 1.0 - e])
    assert_coeffs(d.a, [1.0, -e])


@pytest.mark.parametrize("name", ["nrc", "notch", "lowpass"])
def test_prewarp_matches_scipy_on_scaled_sample_time(name: str) -> None:
    # Tustin with c = wp / tan(wp T / 2) is plain bilinear with T' = 2 / c.
    num, den = SECTIONS[name]
    for wp in (OMEGA_N, OMEGA_A, 0.4 * NYQUIST):
        d = discretize_section(num, den, T, "tustin", prewarp_rad_s=wp)
        t_eff = 2.0 * math.tan(wp * T / 2.0) / wp
        bz, az, _ = scipy.signal.cont2discrete((num, den), t_eff, method="bilinear")
        assert_coeffs(d.b, bz)
        assert_coeffs(d.a, az)
        assert d.prewarp_rad_s == wp


def test_prewarp_lowpass_closed_form() -> None:
    # wl/(s+wl), s = c(1-x)/(1+x): wl(1+x) / ((c+wl) + (wl-c) x).
    wp = OMEGA_L
    c = wp / math.tan(wp * T / 2.0)
    d = discretize_section(*lowpass(), T, "tustin", prewarp_rad_s=wp)
    g = OMEGA_L / (c + OMEGA_L)
    assert_coeffs(d.b, [g, g])
    assert_coeffs(d.a, [1.0, (OMEGA_L - c) / (c + OMEGA_L)])
    # The prewarped low-pass has its -3 dB point exactly at wl.
    assert abs(d.frequency_response(np.array([wp]))[0]) == pytest.approx(
        1.0 / math.sqrt(2.0), rel=1e-12
    )


@pytest.mark.parametrize("wp", [OMEGA_N, 0.5 * OMEGA_N, 3.0 * OMEGA_N, 0.45 * TWO_PI * FS])
def test_prewarped_notch_exact_at_prewarp_frequency(wp: float) -> None:
    num, den = notch()
    d = discretize_section(num, den, T, "tustin", prewarp_rad_s=wp)
    hd = d.frequency_response(np.array([wp]))[0]
    hc = h_cont(num, den, [wp])[0]
    assert abs(hd - hc) <= 1e-12 * abs(hc)
    assert abs(phase_error_deg(d, num, den, wp)) < 1e-9
    # Without prewarping the notch is off at its own centre frequency.
    plain = discretize_section(num, den, T, "tustin")
    assert abs(plain.frequency_response(np.array([wp]))[0] - hc) > 1e-6 * abs(hc)


# ---------------------------------------------------------------- the NRC all-pass


def test_nrc_tustin_is_allpass_with_alpha() -> None:
    num, den = nrc()
    d = discretize_section(num, den, T, "tustin")
    alpha = nrc_allpass_alpha(OMEGA_A, T)
    # C_d(z) = k (alpha - z^-1) / (1 - alpha z^-1)
    assert_coeffs(d.b, [K_NRC * alpha, -K_NRC])
    assert_coeffs(d.a, [1.0, -alpha])
    c = 2.0 / T
    assert alpha == pytest.approx((c - OMEGA_A) / (c + OMEGA_A), rel=1e-15)
    assert d.poles() == pytest.approx([alpha], rel=1e-12)
    assert d.zeros() == pytest.approx([1.0 / alpha], rel=1e-12)
    w = np.linspace(0.0, NYQUIST, 1001)
    assert np.max(np.abs(np.abs(d.frequency_response(w)) - K_NRC)) <= 1e-12 * K_NRC


def test_nrc_prewarped_alpha() -> None:
    num, den = nrc()
    d = discretize_section(num, den, T, "tustin", prewarp_rad_s=OMEGA_A)
    alpha = nrc_allpass_alpha(OMEGA_A, T, prewarp_rad_s=OMEGA_A)
    assert_coeffs(d.b, [K_NRC * alpha, -K_NRC])
    assert_coeffs(d.a, [1.0, -alpha])
    # Prewarped at w_a the corner stays put: c = w_a / tan(w_a T/2) -> alpha = (c-wa)/(c+wa).
    tn = math.tan(OMEGA_A * T / 2.0)
    assert alpha == pytest.approx((1.0 - tn) / (1.0 + tn), rel=1e-14)
    assert abs(phase_error_deg(d, num, den, OMEGA_A)) < 1e-9


@pytest.mark.parametrize("method", ["tustin", "zoh", "matched"])
def test_nrc_dc_gain_is_minus_k(method: str) -> None:
    d = discretize_section(*nrc(), T, method)
    assert d.dc_gain() == pytest.approx(-K_NRC, rel=1e-14)
    assert d.frequency_response(np.array([0.0]))[0] == pytest.approx(-K_NRC, rel=1e-14)


def test_nrc_zoh_and_matched_closed_forms() -> None:
    e = math.exp(-OMEGA_A * T)
    # ZOH: k (1 - 2 w_a/(s + w_a)) -> k (1 - (2 - e) z^-1) / (1 - e z^-1).
    zoh = discretize_section(*nrc(), T, "zoh")
    assert_coeffs(zoh.b, [K_NRC, -K_NRC * (2.0 - e)])
    assert_coeffs(zoh.a, [1.0, -e])
    # At Nyquist (z = -1): k (3 - e) / (1 + e).
    nyq = abs(zoh.frequency_response(np.array([NYQUIST]))[0])
    assert nyq == pytest.approx(K_NRC * (3.0 - e) / (1.0 + e), rel=1e-12)
    # Matched: zero exp(+w_a T) > 1, pole e, DC gain -k -> k (e - z^-1) / (1 - e z^-1),
    # an exact all-pass too.
    m = discretize_section(*nrc(), T, "matched")
    assert_coeffs(m.b, [K_NRC * e, -K_NRC])
    assert_coeffs(m.a, [1.0, -e])
    assert m.zeros() == pytest.approx([math.exp(OMEGA_A * T)], rel=1e-12)
    assert m.zeros()[0].real > 1.0
    w = np.linspace(0.0, NYQUIST, 257)
    assert np.max(np.abs(np.abs(m.frequency_response(w)) - K_NRC)) <= 1e-12 * K_NRC


# ---------------------------------------------------------------- matched


@pytest.mark.parametrize("name", ["nrc", "notch", "lowpass"])
def test_matched_poles_zeros_and_dc(name: str) -> None:
    num, den = SECTIONS[name]
    d = discretize_section(num, den, T, "matched")
    expected_poles = np.exp(np.roots(den) * T)
    assert np.sort_complex(d.poles()) == pytest.approx(np.sort_complex(expected_poles), rel=1e-12)
    zeros_s = np.roots(num) if len(num) > 1 else np.zeros(0)
    assert np.sort_complex(d.zeros()) == pytest.approx(
        np.sort_complex(np.exp(zeros_s * T)), rel=1e-12
    )
    dc_c = np.polyval(num, 0.0) / np.polyval(den, 0.0)
    assert d.dc_gain() == pytest.approx(dc_c, rel=1e-12)
    assert len(d.b) == len(d.a) == len(den)


@pytest.mark.parametrize("name", ["nrc", "notch", "lowpass"])
def test_matched_agrees_with_python_control(name: str) -> None:
    # python-control adds no zeros at z = -1; for relative degree <= 1 that is MATLAB's
    # convention too.
    num, den = SECTIONS[name]
    d = discretize_section(num, den, T, "matched")
    ref = control.sample_system(control.tf(num, den), T, method="matched")
    w = np.logspace(1, math.log10(0.45 * TWO_PI * FS), 50)
    h_ref = np.array([complex(ref(cmath.exp(1j * wk * T))) for wk in w])
    assert np.max(np.abs(d.frequency_response(w) - h_ref) / np.abs(h_ref)) < 1e-10


def test_matched_matlab_convention_relative_degree_two() -> None:
    # MATLAB: c2d(tf(11, [1 1 0]), 0.1, 'matched') = K (z + 1) / ((z - 1)(z - e^-0.1)).
    # One zero at -1 (r - 1 = 1), one delay; gain from the integrator asymptote
    # 11/s <-> 11 T / (z - 1):  K * 2 / (1 - e) = 11 T  =>  K = 11 T (1 - e) / 2.
    t = 0.1
    e = math.exp(-t)
    d = discretize_section([11.0], [1.0, 1.0, 0.0], t, "matched")
    gain = 11.0 * t * (1.0 - e) / 2.0
    assert d.b[0] == 0.0
    assert_coeffs(d.b, [0.0, gain, gain])
    assert_coeffs(d.a, [1.0, -(1.0 + e), e])
    assert d.zeros() == pytest.approx([-1.0], rel=1e-12)
    assert np.sort(d.poles().real) == pytest.approx([e, 1.0], rel=1e-12)
    # The low-frequency asymptotes agree: H_d(e^{jwT}) * jw -> 11 as w -> 0.
    w = 1e-6
    assert d.frequency_response(np.array([w]))[0] * 1j * w == pytest.approx(11.0, rel=1e-5)


def test_matched_second_order_lowpass_one_zero_at_minus_one() -> None:
    wn, zeta = TWO_PI * 2000.0, 0.5
    num, den = [wn**2], [1.0, 2.0 * zeta * wn, wn**2]
    d = discretize_section(num, den, T, "matched")
    assert d.b[0] == 0.0 and len(d.b) == 3
    assert d.zeros() == pytest.approx([-1.0], rel=1e-12)
    assert d.dc_gain() == pytest.approx(1.0, rel=1e-12)


def test_matched_pi_matches_integrator_asymptote() -> None:
    # kp (s + wi)/s -> K (1 - e z^-1)/(1 - z^-1), e = exp(-wi T);
    # K (1 - e) / (z - 1) = kp wi T / (z - 1)  =>  K = kp wi T / (1 - e).
    e = math.exp(-OMEGA_I * T)
    d = discretize_section(*pi_ctrl(), T, "matched")
    g = KP * OMEGA_I * T / (1.0 - e)
    assert d.a == (1.0, -1.0)
    assert_coeffs(d.b, [g, -g * e])


# ---------------------------------------------------------------- PI and DC gain


@pytest.mark.parametrize("method", ["zoh", "tustin", "matched"])
def test_pi_pole_at_one_is_exact(method: str) -> None:
    d = discretize_section(*pi_ctrl(), T, method)
    assert d.a == (1.0, -1.0)
    assert d.dc_gain() == math.inf
    neg = discretize_section([-KP, -KP * OMEGA_I], [1.0, 0.0], T, method)
    assert neg.a == (1.0, -1.0)
    assert neg.dc_gain() == -math.inf


def test_pi_zoh_and_tustin_closed_forms() -> None:
    # ZOH: kp (1 + wi T z^-1 / (1 - z^-1));  Tustin: kp (1 + wi T/2 (1 + z^-1)/(1 - z^-1)).
    zoh = discretize_section(*pi_ctrl(), T, "zoh")
    assert_coeffs(zoh.b, [KP, KP * (OMEGA_I * T - 1.0)])
    tus = discretize_section(*pi_ctrl(), T, "tustin")
    h = OMEGA_I * T / 2.0
    assert_coeffs(tus.b, [KP * (1.0 + h), KP * (h - 1.0)])


def test_dc_gain_cancels_common_factor_at_one() -> None:
    # (1 - z^-1)(1 + z^-1) / ((1 - z^-1)(1 - 0.5 z^-1)) -> 2 / 0.5 = 4 at z = 1.
    d = DiscreteSection(b=(1.0, 0.0, -1.0), a=(1.0, -1.5, 0.5), sample_time_s=T, method="x")
    assert d.dc_gain() == pytest.approx(4.0, rel=1e-15)


def test_static_gain_section() -> None:
    for method in ("tustin", "zoh", "matched"):
        d = discretize_section([3.0], [2.0], T, method)
        assert d.b == (1.5,) and d.a == (1.0,)


def test_leading_zeros_and_scaled_denominator() -> None:
    num, den = notch()
    ref = discretize_section(num, den, T, "tustin")
    d = discretize_section([0.0, *(5.0 * np.array(num))], 5.0 * np.array(den), T, "tustin")
    assert_coeffs(d.b, ref.b, rtol=1e-14)
    assert_coeffs(d.a, ref.a, rtol=1e-14)


# ---------------------------------------------------------------- warping


def test_paper_nrc_corner_warp() -> None:
    f_a = 5912.0
    wd = warped_corner_rad_s(TWO_PI * f_a, T)
    assert wd == pytest.approx((2.0 / T) * math.atan(TWO_PI * f_a * T / 2.0), rel=1e-15)
    f_d = wd / TWO_PI
    assert f_d == pytest.approx(5394.0, abs=1.0)
    assert f_d / f_a - 1.0 == pytest.approx(-0.088, abs=0.001)
    restored = warped_corner_rad_s(TWO_PI * f_a, T, prewarp_rad_s=TWO_PI * f_a)
    assert restored == pytest.approx(TWO_PI * f_a, rel=1e-12)


@pytest.mark.parametrize("wp", [None, OMEGA_N, 0.45 * TWO_PI * FS])
def test_warped_corner_is_where_tustin_puts_the_lowpass_corner(wp: float | None) -> None:
    # Tustin maps H_c(j w) to H_d at w_d: the -3 dB point of wl/(s+wl) lands at w_d(wl).
    d = discretize_section(*lowpass(), T, "tustin", prewarp_rad_s=wp)
    wd = warped_corner_rad_s(OMEGA_L, T, prewarp_rad_s=wp)
    hd = d.frequency_response(np.array([wd]))[0]
    assert hd == pytest.approx(h_cont(*lowpass(), [OMEGA_L])[0], rel=1e-12)
    if wp is not None:
        tan_ratio = math.tan(wd * T / 2.0) / math.tan(wp * T / 2.0)
        assert tan_ratio == pytest.approx(OMEGA_L / wp, rel=1e-12)


# ---------------------------------------------------------------- error metrics


def test_frequency_response_error_nrc_tustin_phase_closed_form() -> None:
    # Continuous phase: pi - 2 atan(w / w_a); Tustin's: pi - 2 atan(c tan(w T/2) / w_a).
    num, den = nrc()
    d = discretize_section(num, den, T, "tustin")
    w_max = 0.45 * TWO_PI * FS
    res = frequency_response_error(d, num, den, w_max, points=500)
    c = 2.0 / T
    expected = math.degrees(
        2.0 * math.atan(w_max / OMEGA_A) - 2.0 * math.atan(c * math.tan(w_max * T / 2.0) / OMEGA_A)
    )
    assert res["max_mag_error_db"] < 1e-10
    assert res["max_phase_error_deg"] == pytest.approx(abs(expected), rel=1e-9)
    assert res["omega_max_phase_error_rad_s"] == pytest.approx(w_max, rel=1e-12)
    assert phase_error_deg(d, num, den, w_max) == pytest.approx(expected, rel=1e-9)
    # |H_d - H_c| / |H_c| = |e^{j phi} - 1| = 2 |sin(phi/2)| for an exact-magnitude error.
    phi = math.radians(expected)
    assert res["max_rel_error"] == pytest.approx(2.0 * abs(math.sin(phi / 2.0)), rel=1e-9)
    assert res["omega_max_rad_s"] == w_max


def test_frequency_response_error_zoh_lowpass_magnitude() -> None:
    num, den = lowpass()
    d = discretize_section(num, den, T, "zoh")
    w_max = 0.45 * TWO_PI * FS
    res = frequency_response_error(d, num, den, w_max, points=300)
    w = np.logspace(math.log10(w_max * 1e-4), math.log10(w_max), 300)
    ratio = d.frequency_response(w) / h_cont(num, den, w)
    assert res["max_mag_error_db"] == pytest.approx(
        np.max(np.abs(20.0 * np.log10(np.abs(ratio)))), rel=1e-12
    )
    assert res["max_phase_error_deg"] > 0.0


def test_phase_error_wrapped_to_plus_180() -> None:
    num, den = lowpass()
    d = discretize_section(num, den, T, "tustin")
    flipped = DiscreteSection(b=tuple(-v for v in d.b), a=d.a, sample_time_s=T, method="tustin")
    assert phase_error_deg(flipped, num, den, 0.0) == 180.0


# ---------------------------------------------------------------- bad arguments


@pytest.mark.parametrize("method", ["zoh", "matched"])
def test_prewarp_rejected_for_non_tustin(method: str) -> None:
    with pytest.raises(ValueError, match="prewarp"):
        discretize_section(*notch(), T, method, prewarp_rad_s=OMEGA_N)


@pytest.mark.parametrize("wp", [NYQUIST, 1.5 * NYQUIST, 0.0, -OMEGA_N, math.inf, math.nan])
def test_prewarp_out_of_range(wp: float) -> None:
    with pytest.raises(ValueError):
        discretize_section(*notch(), T, "tustin", prewarp_rad_s=wp)
    with pytest.raises(ValueError):
        warped_corner_rad_s(OMEGA_N, T, prewarp_rad_s=wp)
    with pytest.raises(ValueError):
        nrc_allpass_alpha(OMEGA_A, T, prewarp_rad_s=wp)


@pytest.mark.parametrize(
    ("num", "den"),
    [
        ([1.0, 0.0, 0.0], [1.0, 1.0]),  # improper
        ([1.0], [0.0, 0.0]),  # zero denominator
        ([0.0], [1.0, 1.0]),  # zero numerator
        ([1.0, math.nan], [1.0, 1.0]),
        ([], [1.0, 1.0]),
        ([1.0j], [1.0, 1.0]),
    ],
)
@pytest.mark.parametrize("method", ["tustin", "zoh", "matched"])
def test_bad_sections(num, den, method: str) -> None:
    with pytest.raises(ValueError):
        discretize_section(num, den, T, method)


def test_other_bad_arguments() -> None:
    with pytest.raises(ValueError, match="unknown"):
        discretize_section(*notch(), T, "euler")  # type: ignore[arg-type]
    for t in (0.0, -T, math.inf):
        with pytest.raises(ValueError):
            discretize_section(*notch(), t, "tustin")
    with pytest.raises(ValueError):
        DiscreteSection(b=(1.0,), a=(2.0, 1.0), sample_time_s=T, method="tustin")
    with pytest.raises(ValueError):
        nrc_allpass_alpha(0.0, T)
    d = discretize_section(*lowpass(), T, "tustin")
    with pytest.raises(ValueError):
        frequency_response_error(d, *lowpass(), 1.01 * NYQUIST)
    with pytest.raises(ValueError):
        frequency_response_error(d, *lowpass(), NYQUIST / 2.0, points=1)
    # A continuous pole at s = 2/T lands at z = infinity under Tustin.
    with pytest.raises(ValueError, match="infinity"):
        discretize_section([1.0], [1.0, -2.0 / T], T, "tustin")
    # Matched: a pole beyond Nyquist aliases.
    w = 1.2 * NYQUIST
    with pytest.raises(ValueError, match="Nyquist"):
        discretize_section([w**2], [1.0, 0.1 * w, w**2], T, "matched")


# ---------------------------------------------------------------- properties

# Corners from 100 Hz up: far slower sections (w T << 1) crowd their poles at z = 1, where the
# direct-form coefficients (ours and scipy's alike) lose about log10(1/(w T)^n) digits.
_freq = st.floats(min_value=TWO_PI * 100.0, max_value=0.4 * NYQUIST)
_damp = st.floats(min_value=0.05, max_value=3.0)
# Zero or of order one: tiny non-zero leading coefficients make scipy's reference warn.
_coef = st.one_of(
    st.just(0.0),
    st.floats(min_value=0.05, max_value=2.0),
    st.floats(min_value=-2.0, max_value=-0.05),
)


def _second_order(wn: float, zeta: float, c2: float, c1: float, c0: float):
    num = [c2, c1 * wn, c0 * wn**2]
    if not any(num):
        num = [1.0, 0.0, 0.0]
    # Leading zeros stripped: scipy's normalize warns about them.
    return list(np.trim_zeros(num, "f")), [1.0, 2.0 * zeta * wn, wn**2]


@settings(max_examples=60, deadline=None, database=None)
@given(_freq, _damp, _coef, _coef, _coef)
def test_property_second_order_vs_scipy(wn, zeta, c2, c1, c0) -> None:
    num, den = _second_order(wn, zeta, c2, c1, c0)
    for ours, theirs in (("tustin", "bilinear"), ("zoh", "zoh")):
        d = discretize_section(num, den, T, ours)
        bz, az, _ = scipy.signal.cont2discrete((num, den), T, method=theirs)
        assert_coeffs(d.a, az, rtol=1e-11)
        assert_coeffs(d.b, bz, rtol=1e-10)


@settings(max_examples=60, deadline=None, database=None)
@given(_freq, _damp, _coef, _coef, st.floats(min_value=0.1, max_value=2.0))
def test_property_dc_gain_preserved(wn, zeta, c2, c1, c0) -> None:
    num, den = _second_order(wn, zeta, c2, c1, c0)
    dc_c = num[-1] / den[-1]
    for method in ("tustin", "zoh"):
        d = discretize_section(num, den, T, method)
        assert d.dc_gain() == pytest.approx(dc_c, rel=1e-9)
    if len(num) > 1 and np.max(np.abs(np.roots(num).imag)) * T >= math.pi:
        # A zero at or beyond Nyquist has no unique matched image.
        with pytest.raises(ValueError, match="Nyquist"):
            discretize_section(num, den, T, "matched")
        return
    assert discretize_section(num, den, T, "matched").dc_gain() == pytest.approx(dc_c, rel=1e-9)
    # Matched poles exp(p T), compared as coefficients (roots of a double pole are
    # ill-conditioned, the polynomial is not).
    m = discretize_section(num, den, T, "matched")
    assert_coeffs(m.a, np.real(np.poly(np.exp(np.roots(den) * T))), rtol=1e-12)


@settings(max_examples=100, deadline=None, database=None)
@given(st.floats(min_value=1.0, max_value=0.49 * TWO_PI * FS), _freq)
def test_property_prewarp_fixes_its_frequency(wp, w) -> None:
    assert warped_corner_rad_s(wp, T, prewarp_rad_s=wp) == pytest.approx(wp, rel=1e-12)
    # Monotone and below Nyquist.
    assert 0.0 < warped_corner_rad_s(w, T, prewarp_rad_s=wp) < NYQUIST
