"""The continuous analysis against the paper's closed forms and python-control."""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest

from nrcgen.analysis import continuous as analysis
from nrcgen.analysis.continuous import analyze, inner_loop_ss, resonant_pair
from nrcgen.controller.sections import sections
from nrcgen.lti.plant import plant_ss
from nrcgen.lti.system import LTI
from tests.conftest import design_from, example_dict, one_mode_design

TWO_PI = 2.0 * math.pi


def _to_control(system: LTI) -> control.StateSpace:
    return system.to_control()


@pytest.mark.parametrize(
    ("n", "gamma", "zeta"),
    [(3.0, 1.0, 0.01), (8.0, 0.9998, 0.0148), (2.2, 0.5, 0.05), (5.0, 0.999, 0.001)],
)
def test_inner_loop_characteristic_polynomial(n: float, gamma: float, zeta: float) -> None:
    """Eq. CharEqn: s^3 + (n + 2 zeta) w s^2 + (2 zeta n + 1 + gamma) w^2 s + n (1 - gamma) w^3."""
    design = one_mode_design(n=n, gamma=gamma, zeta=zeta, gain=0.52)
    w = design.plant.omega_1_rad_s
    coeffs = np.real(np.poly(inner_loop_ss(design, 0).poles()))
    expected = [1.0, (n + 2 * zeta) * w, (2 * zeta * n + 1 + gamma) * w**2, n * (1 - gamma) * w**3]
    np.testing.assert_allclose(coeffs[:3], expected[:3], rtol=1e-10)
    assert coeffs[3] == pytest.approx(expected[3], rel=1e-6, abs=1e-9 * w**3)


def test_routh_condition_matches_the_poles() -> None:
    """Stable iff -zeta (n^2 + 2 zeta n + 1)/(n + zeta) < gamma < 1 (ERRATA 2)."""
    n, zeta = 3.0, 0.02
    lo, hi = analysis.routh_gamma_range(n, zeta)
    assert hi == 1.0
    base = one_mode_design(n=n, zeta=zeta, gamma=0.5)
    for gamma in [lo - 0.01, lo + 0.01, 0.0001, 0.5, 0.999, 1.001, 1.5]:
        design = base.model_copy(
            update={"damping": base.damping.model_copy(update={"gamma": gamma})}
        )
        poles = inner_loop_ss(design, 0).poles()
        assert bool(np.all(poles.real < 0)) == (lo < gamma < hi), gamma


def test_dc_gain_is_g_over_one_minus_gamma(p621) -> None:
    """|G_d(0)| = g/(1 - gamma) on the full plant (modes, actuator, delay)."""
    result = analyze(p621)
    system = inner_loop_ss(p621, result.inner_loop.delay_pade_order)
    dc = float(np.real(system.d - system.c @ np.linalg.solve(system.a, system.b))[0, 0])
    assert result.inner_loop.dc_gain == pytest.approx(dc, rel=1e-6)
    assert result.inner_loop.dc_gain == pytest.approx(0.5236 / (1 - 1.9095 * 0.5236), rel=1e-12)


def test_gamma_one_is_marginal_with_pole_at_origin() -> None:
    design = one_mode_design(n=3.0, gamma=1.0)
    inner = analyze(design).inner_loop
    assert inner.marginal and not inner.stable
    assert inner.dc_gain is None
    w, zeta = design.plant.omega_1_rad_s, 0.01
    # Eq. ICL Poles: p_{2,3} = (-b +- sqrt(b^2 - 4 (2 zeta n + 2) w^2))/2, b = (2 zeta + n) w
    b = (2 * zeta + 3.0) * w
    disc = b * b - 4 * (2 * zeta * 3.0 + 2) * w * w
    expected = sorted([(-b + math.sqrt(disc)) / 2, (-b - math.sqrt(disc)) / 2])
    got = sorted(p[0] for p in inner.resonant_poles_rad_s)
    np.testing.assert_allclose(got, expected, rtol=1e-8)
    assert inner.resonant_completely_damped


@pytest.mark.parametrize("zeta", [0.001, 0.01, 0.05])
def test_resonant_pair_coalesces_at_n_min(zeta: float) -> None:
    """Complete damping iff n >= 2(sqrt2 + zeta) (Eq. Eq_DampingCondition, exact)."""
    n_min = analysis.complete_damping_n_min(zeta)
    assert n_min == pytest.approx(2 * (math.sqrt(2) + zeta))
    below = resonant_pair(one_mode_design(n=n_min * (1 - 1e-4), zeta=zeta), 0)
    above = resonant_pair(one_mode_design(n=n_min * (1 + 1e-4), zeta=zeta), 0)
    assert np.all(np.abs(below.imag) > 1e-4 * 4643)
    assert np.all(above.imag == 0)


@pytest.mark.parametrize("eta", [0.75, 0.5])
def test_load_condition(eta: float) -> None:
    """Loaded pair completely damped iff n >= 2 eta (sqrt2 + zeta) (Eq_LoadDampingCondition)."""
    zeta = 0.01
    n_min = analysis.complete_damping_n_min(zeta, eta)
    for n, damped in [(n_min * (1 - 1e-3), False), (n_min * (1 + 1e-3), True)]:
        design = one_mode_design(n=n, zeta=zeta, analysis={"load_eta": [eta]})
        load = analyze(design).inner_loop.load_robustness[0]
        assert load.rule_met == damped
        assert load.resonant_completely_damped == damped


def _two_mode(alpha: float, beta: float, n: float, gamma: float, zeta: float):
    data = {
        "name": "two_mode",
        "sample_time_s": 10e-6,
        "plant": {
            "gain": 1 + beta,
            "modes": [
                {"freq_hz": 739.0, "zeta": zeta},
                {"freq_hz": 739.0 * alpha, "zeta": zeta, "weight": beta},
            ],
        },
        "damping": {"n": n, "gamma": gamma},
        "tracking": {"kp": 0.5},
    }
    return design_from(data)


@pytest.mark.parametrize(
    ("alpha", "beta", "n", "gamma"), [(1.33, 0.132, 3.0, 0.9), (2.0, 0.5, 2.5, 1.0)]
)
def test_two_mode_closed_forms(alpha: float, beta: float, n: float, gamma: float) -> None:
    """G_2d: the c0..c5 of Eq. Eq_ICL_TwoMode and |G_2d(j alpha w_n)| = (1 + beta)/gamma."""
    design = _two_mode(alpha, beta, n, gamma, zeta=1e-9)
    w = design.plant.omega_1_rad_s
    k = gamma / (1 + beta)
    a2 = alpha**2
    expected = [
        1.0,
        n * w,
        ((1 + a2) + k * (1 + a2 * beta)) * w**2,
        ((1 + a2) - k * (1 + a2 * beta)) * n * w**3,
        a2 * w**4 * (1 + k * (1 + beta)),
        a2 * n * w**5 * (1 - k * (1 + beta)),
    ]
    coeffs = np.real(np.poly(inner_loop_ss(design, 0).poles()))
    for i in range(6):
        assert coeffs[i] == pytest.approx(expected[i], rel=1e-6, abs=1e-12 * w**i), i
    g_d = analysis.loop_responses(design, np.array([alpha * w]))["G_d"][0]
    assert abs(g_d) == pytest.approx((1 + beta) / gamma, rel=1e-6)


@pytest.mark.parametrize(
    ("name", "order", "method", "tol_deg", "tol_rel"),
    [
        ("textbook_nrc", 0, "poly", 1e-6, 1e-8),
        ("p621_nrc", 4, "frd", 0.05, 2e-3),
    ],
)
def test_margins_match_python_control(
    name: str, order: int, method: str, tol_deg: float, tol_rel: float
) -> None:
    """Margins of L = C_t G_d against control.stability_margins on the same (Pade) systems.

    python-control's polynomial method overflows on the 4-mode plant with delay: there its
    frequency-data method (its own grid and interpolation) is the independent check.
    """
    design = design_from(example_dict(name))
    g = plant_ss(design.plant, order)
    loop = _to_control(sections(design).state_space("tracker")) * control.feedback(
        _to_control(g), _to_control(sections(design).state_space("damping"))
    )
    with warnings.catch_warnings():  # python-control warns internally on near-singular data
        warnings.simplefilter("ignore", RuntimeWarning)
        omega = analysis.frequency_grid_rad_s(design)
        system = control.frd(loop, omega) if method == "frd" else loop
        gm, pm, _, wpc, wgc, _ = control.stability_margins(system, method=method)
    ours = analysis.margins(lambda w: analysis.loop_responses(design, w, order or None)["L"], omega)
    assert ours.phase_margin_deg == pytest.approx(pm, abs=tol_deg)
    assert ours.crossover_hz == pytest.approx(wgc / TWO_PI, rel=tol_rel)
    assert ours.gain_margin_db == pytest.approx(20 * math.log10(gm), abs=tol_deg)
    assert ours.gain_margin_hz == pytest.approx(wpc / TWO_PI, rel=tol_rel)


def test_exact_delay_margins_close_to_pade() -> None:
    design = design_from(example_dict())
    outer = analyze(design).outer_loop
    omega = analysis.frequency_grid_rad_s(design)
    pade = analysis.margins(lambda w: analysis.loop_responses(design, w, 10)["L"], omega)
    assert outer.phase_margin_deg == pytest.approx(pade.phase_margin_deg, abs=1e-6)
    assert outer.gain_margin_db == pytest.approx(pade.gain_margin_db, abs=1e-6)


def test_bandwidths_against_independent_interpolation(p621) -> None:
    """+-1/+-3 dB bandwidths: |T_yr| from python-control's frequency_response on a fine grid."""
    result = analyze(p621)
    order = 10
    g = _to_control(plant_ss(p621.plant, order))
    controller = _to_control(sections(p621).state_space("tracker"))
    nrc = _to_control(sections(p621).state_space("damping"))
    t_yr = control.feedback(control.feedback(g, nrc) * controller, 1)
    f = np.linspace(400.0, 1000.0, 30001)
    mag_db = 20 * np.log10(np.abs(control.frequency_response(t_yr, TWO_PI * f).complex))
    for band, ours in [
        (1.0, result.dual_loop.bandwidth_1db_hz),
        (3.0, result.dual_loop.bandwidth_3db_hz),
    ]:
        i = int(np.nonzero(np.abs(mag_db) > band)[0][0])
        lo_v, hi_v = abs(mag_db[i - 1]) - band, abs(mag_db[i]) - band
        expected = f[i - 1] + (f[i] - f[i - 1]) * (-lo_v) / (hi_v - lo_v)
        assert ours == pytest.approx(expected, rel=2e-5)
    assert result.dual_loop.peak_db == pytest.approx(float(np.max(mag_db)), abs=1e-4)


def test_dual_loop_identities(p621) -> None:
    """T'_xr = 1 - T_yr (complementary) and S_yn - S_xn = 1 (ERRATA 12)."""
    w = TWO_PI * np.logspace(0, 4, 50)
    r = analysis.loop_responses(p621, w)
    np.testing.assert_allclose(r["T_xr_prime"], 1 - r["T_yr"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r["S_yn"] - r["S_xn"], 1.0, rtol=1e-12)
    np.testing.assert_allclose(r["T_yr"], r["L"] / (1 + r["L"]), rtol=1e-10)


def test_dual_loop_poles_are_internal_stability(p621) -> None:
    result = analyze(p621)
    pade = result.inner_loop.delay_pade_order
    controller = _to_control(sections(p621).state_space("tracker")) + _to_control(
        sections(p621).state_space("damping")
    )
    cl = control.feedback(_to_control(plant_ss(p621.plant, pade)), controller)
    expected = np.sort_complex(control.poles(cl))
    got = np.sort_complex(np.array([complex(*p) for p in result.dual_loop.poles_rad_s]))
    np.testing.assert_allclose(got, expected, rtol=1e-7)
    assert result.dual_loop.stable == bool(np.all(expected.real < 0))


def test_destabilising_kp_is_reported_unstable() -> None:
    data = example_dict()
    data["tracking"]["kp"] = 3.0
    result = analyze(design_from(data))
    assert not result.outer_loop.stable and not result.dual_loop.stable
    assert result.outer_loop.gain_margin_db < 0


def test_pade_order_is_chosen_for_the_loop_band(p621) -> None:
    result = analyze(p621)
    order = result.inner_loop.delay_pade_order
    assert 1 <= order <= analysis.PADE_MAX_ORDER
    assert result.inner_loop.delay_pade_phase_error_deg <= analysis.PADE_PHASE_TOLERANCE_DEG
    forced = analyze(
        p621.model_copy(update={"analysis": p621.analysis.model_copy(update={"pade_order": 6})})
    )
    assert forced.inner_loop.delay_pade_order == 6


def test_paper_delay_case_is_not_completely_damped(p621) -> None:
    """With delay, n = 8 leaves the first-mode pair underdamped (about 1047 Hz, zeta ~ 0.23)."""
    inner = analyze(p621).inner_loop
    pole = complex(*inner.resonant_poles_rad_s[0])
    assert not inner.resonant_completely_damped
    assert abs(pole) / TWO_PI == pytest.approx(1047, rel=0.01)
    assert inner.resonant_damping_ratio == pytest.approx(0.23, abs=0.01)
    assert inner.resonant_damping_ratio == pytest.approx(-pole.real / abs(pole))


@pytest.mark.parametrize("steps", [3, 50, 200])
def test_track_pair_keeps_the_pair_when_another_pole_sweeps_past(steps: int) -> None:
    """A second pair sweeps past the tracked pair (0.05 away at its closest) while a slow
    pole leaves s = 0: the continuation ends on the tracked pair, for a largest step of
    1/3, 1/50 (the default) and 1/200 of the way."""
    from nrcgen.analysis.continuous import track_pair

    def poles_at(kappa: float) -> np.ndarray:
        pair = complex(-1.0 + 0.1 * kappa, 1.0)
        intruder = complex(-3.0 + 4.0 * kappa, 1.05)
        slow = complex(-1e-3 * kappa, 0.0)  # the near-integrator pole (nearest s = 0)
        return np.array([pair, pair.conjugate(), intruder, intruder.conjugate(), slow])

    got = track_pair(poles_at, 1.0, complex(-1.0, 1.0), 0.0, steps)
    assert sorted(got, key=lambda p: p.imag) == [complex(-0.9, -1.0), complex(-0.9, 1.0)]
