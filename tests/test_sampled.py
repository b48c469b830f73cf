"""The sampled loop (nrcgen.analysis.sampled) against independent computations.

Independent references: the Poisson (aliasing) sum of the continuous plant for the ZOH
response, scipy's cont2discrete for a whole-sample delay, closed forms of the Tustin
sections, a difference-equation simulation of the dual loop, and the continuous analysis
in the limit T -> 0.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

import nrcgen
from nrcgen.analysis import sampled as sp
from nrcgen.controller.sections import DiscreteController, discretize
from nrcgen.lti.discretize import DiscreteSection, discretize_section, nrc_allpass_alpha
from nrcgen.lti.plant import plant_response, plant_ss, sampled_plant
from tests.conftest import design_from, example_dict

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "p621_nrc.yaml"


@pytest.fixture(scope="module")
def shipped():
    return nrcgen.load_design(EXAMPLE)


@pytest.fixture(scope="module")
def shipped_result(shipped):
    return sp.analyze_sampled(shipped, _discrete_controller(shipped))


def _modified(**changes) -> nrcgen.Design:
    data = example_dict()
    for path, value in changes.items():
        node = data
        *head, last = path.split("__")
        for key in head:
            node = node[key]
        node[last] = value
    return design_from(data)


# ---------------------------------------------------------------------------------------
# Plant response


def test_plant_response_low_frequency_is_the_hold_half_sample_lag(shipped) -> None:
    """G_zoh(e^{jwT}) = sum_k G(j w_k) e^{-j w_k T/2} sin(w_k T/2)/(w_k T/2), w_k = w + k ws.

    The k = 0 term is G(jw) e^{-jx} sinc(x), x = wT/2, and |sin(w_k T/2)| = |sin x|, so
    |G_zoh / (G e^{-jx}) - 1| <= (1 - sinc x) + sum_{k != 0} |G(j w_k)| |sin x|
    / (|w_k| T/2) / |G(jw)|, with 1 - sinc x <= x^2/6. Without the half-sample lag the
    error would be ~x (1e3 times the bound)."""
    t = shipped.sample_time_s
    w = 2 * math.pi * np.logspace(-1, math.log10(50.0), 30)
    x = w * t / 2
    g = plant_response(shipped.plant, w)
    gz = sampled_plant(shipped).system().response(w)
    error = np.abs(gz / (g * np.exp(-1j * x)) - 1.0)
    ks = np.concatenate([np.arange(-200, 0), np.arange(1, 201)])
    wk = w[:, None] + 2 * math.pi * ks[None, :] / t
    alias = np.sum(
        np.abs(plant_response(shipped.plant, wk))
        * np.abs(np.sin(x))[:, None]
        / (np.abs(wk) * t / 2),
        axis=1,
    ) / np.abs(g)
    bound = x**2 / 6 + 1.01 * alias + 1e-12
    assert np.all(error <= bound)
    assert error[-1] >= 0.5 * x[-1] ** 2 / 6  # the sinc droop is really there


def test_plant_response_is_the_aliasing_sum_with_fractional_delay(shipped) -> None:
    """Poisson sum of the pulse response (continuous: relative degree 3, terms ~ k^-4):
    over the whole band, with the 142 us = 4 T + 22 us delay of the shipped plant."""
    t = shipped.sample_time_s
    w = 2 * math.pi * np.logspace(0, math.log10(0.49 / t), 40)
    ks = np.arange(-2000, 2001)
    wk = w[:, None] + 2 * math.pi * ks[None, :] / t
    hold = (1 - np.exp(-1j * wk * t)) / (1j * wk * t)
    expected = np.sum(plant_response(shipped.plant, wk) * hold, axis=1)
    got = sampled_plant(shipped).system().response(w)
    np.testing.assert_allclose(got, expected, rtol=1e-8, atol=0.0)


@pytest.mark.parametrize("whole", [0, 4])
def test_plant_response_against_cont2discrete_whole_sample_delay(whole: int) -> None:
    t = 30e-6
    design = _modified(plant__delay_s=whole * t)
    cont = plant_ss(design.plant.model_copy(update={"delay_s": 0.0}), 0)
    ad, bd, cd, _, _ = scipy.signal.cont2discrete((cont.a, cont.b, cont.c, [[0.0]]), t, "zoh")
    w = 2 * math.pi * np.logspace(-2, math.log10(0.499 / t), 300)
    expected = []
    for omega in w:
        z = np.exp(1j * omega * t)
        value = (cd @ np.linalg.solve(z * np.eye(ad.shape[0]) - ad, bd))[0, 0]
        expected.append(value * z**-whole)
    got = sampled_plant(design).system().response(w)
    np.testing.assert_allclose(got, np.array(expected), rtol=1e-9, atol=0.0)


# ---------------------------------------------------------------------------------------
# Controller sections


def test_discrete_controller_tustin_closed_forms(shipped) -> None:
    ctrl = _discrete_controller(shipped)
    t = shipped.sample_time_s
    c = 2.0 / t
    assert len(ctrl.tracker) == 4 and len(ctrl.damping) == 1
    pi, notch0, notch1, lowpass = ctrl.tracker
    kp, wi = 1.1257, 2 * math.pi * 28.0
    assert pi.a == (1.0, -1.0)
    np.testing.assert_allclose(pi.b, [kp * (1 + wi / c), -kp * (1 - wi / c)], rtol=1e-14)
    # notch: against discretize_section of the design-file form ((s/wN)^2 + s/(q wN) + 1)
    for section, notch in zip((notch0, notch1), shipped.tracking.notches, strict=True):
        wn = notch.omega_rad_s
        ref = discretize_section(
            [1 / wn**2, 1 / (notch.q_num * wn), 1.0],
            [1 / wn**2, 1 / (notch.q_den * wn), 1.0],
            t,
            "tustin",
        )
        np.testing.assert_allclose(section.b, ref.b, rtol=1e-12)
        np.testing.assert_allclose(section.a, ref.a, rtol=1e-12)
    wlp = 2 * math.pi * 5000.0
    np.testing.assert_allclose(lowpass.b, [wlp / (c + wlp)] * 2, rtol=1e-14)
    np.testing.assert_allclose(lowpass.a, [1.0, (wlp - c) / (c + wlp)], rtol=1e-14)
    # NRC: k (alpha - z^-1)/(1 - alpha z^-1), an all-pass of gain k, C_d(1) = -k
    (nrc,) = ctrl.damping
    k, alpha = 1.9095, nrc_allpass_alpha(shipped.omega_a_rad_s, t)
    np.testing.assert_allclose(nrc.b, [k * alpha, -k], rtol=1e-14)
    np.testing.assert_allclose(nrc.a, [1.0, -alpha], rtol=1e-14)
    w = 2 * math.pi * np.linspace(1.0, 0.5 / t, 500)
    _, c_d = ctrl.response(w)
    np.testing.assert_allclose(np.abs(c_d), k, rtol=1e-12)
    assert sum(nrc.b) / sum(nrc.a) == pytest.approx(-k, rel=1e-13)


def test_discrete_controller_other_methods_and_taming() -> None:
    design = _modified(discretization__method="zoh", damping__taming_l=3.0, tracking__notches=[])
    ctrl = _discrete_controller(design)
    t = design.sample_time_s
    kp, wi = 1.1257, 2 * math.pi * 28.0
    pi, lowpass = ctrl.tracker
    assert pi.a == (1.0, -1.0)  # the integrator is exactly z = 1
    np.testing.assert_allclose(pi.b, [kp, kp * (wi * t - 1)], rtol=1e-12)  # kp + kp wi T/(z-1)
    nrc, taming = ctrl.damping
    wa, wl = design.omega_a_rad_s, 3.0 * 2 * math.pi * 739.0
    p = math.exp(-wa * t)
    # ZOH of k (1 - 2 wa/(s + wa)) = k (1 - 2 (1 - p) z^-1 / (1 - p z^-1))
    np.testing.assert_allclose(nrc.b, [1.9095, -1.9095 * (2 - p)], rtol=1e-12)
    np.testing.assert_allclose(nrc.a, [1.0, -p], rtol=1e-14)
    q = math.exp(-wl * t)
    np.testing.assert_allclose(taming.b, [0.0, 1 - q], atol=1e-14)
    np.testing.assert_allclose(taming.a, [1.0, -q], rtol=1e-14)
    np.testing.assert_allclose(lowpass.a[1], -math.exp(-2 * math.pi * 5000.0 * t), rtol=1e-14)
    # no integrator: the PI is the constant kp
    flat = _discrete_controller(_modified(tracking__wi_hz=0.0))
    assert flat.tracker[0].b == (kp,) and flat.tracker[0].a == (1.0,)


def test_state_space_realisation_matches_the_section_product(shipped) -> None:
    """The cascade realisation (poles of the closed loops) has the sections' response and
    poles; mixed orders, an FIR-like section and the PI pole at z = 1 included."""
    ctrl = _discrete_controller(_modified(damping__taming_l=4.0))
    t = ctrl.sample_time_s
    extra = DiscreteSection(b=(0.1, 0.2, 0.3, 0.4), a=(1.0, -0.5), sample_time_s=t, method="x")
    ctrl = DiscreteController(ctrl.tracker + (extra,), ctrl.damping, t)
    w = 2 * math.pi * np.logspace(-1, math.log10(0.499 / t), 400)
    c_t, c_d = ctrl.response(w)
    np.testing.assert_allclose(ctrl.tracker_ss().response(w), c_t, rtol=1e-10)
    np.testing.assert_allclose(ctrl.damping_ss().response(w), c_d, rtol=1e-10)
    poles = ctrl.tracker_ss().poles()
    assert np.min(np.abs(poles - 1.0)) < 1e-12
    expected = np.concatenate([np.roots(s.a) for s in ctrl.tracker if len(s.a) > 1])
    # (the FIR-like section's double pole at z = 0 is left out: eigenvalues of a Jordan
    # block are only accurate to sqrt(eps))
    np.testing.assert_allclose(
        np.sort_complex(poles[np.abs(poles) > 1e-6]),
        np.sort_complex(expected[np.abs(expected) > 1e-6]),
        rtol=1e-9,
    )


# ---------------------------------------------------------------------------------------
# Closed-loop stability against a simulation


def _simulate_step(design: nrcgen.Design, steps: int) -> np.ndarray:
    """r = 1 step, u = C_t (r - y) - C_d y, each section a direct-form-I difference equation."""
    ctrl = _discrete_controller(design)
    plant = sampled_plant(design)

    def section_state(section: DiscreteSection) -> dict:
        return {
            "b": section.b,
            "a": section.a,
            "u": [0.0] * len(section.b),
            "y": [0.0] * (len(section.a) - 1),
        }

    def step(state: dict, value: float) -> float:
        state["u"] = [value, *state["u"][:-1]]
        out = sum(b * u for b, u in zip(state["b"], state["u"], strict=True))
        out -= sum(a * y for a, y in zip(state["a"][1:], state["y"], strict=True))
        if state["y"]:
            state["y"] = [out, *state["y"][:-1]]
        return out

    tracker = [section_state(s) for s in ctrl.tracker]
    damping = [section_state(s) for s in ctrl.damping]
    x = np.zeros(plant.phi.shape[0])
    ys = np.empty(steps)
    for k in range(steps):
        y = float(plant.c[0] @ x)
        ys[k] = y
        v = 1.0 - y
        for state in tracker:
            v = step(state, v)
        d = y
        for state in damping:
            d = step(state, d)
        x = plant.phi @ x + plant.gamma_u[:, 0] * (v - d)
    return ys


def test_dual_loop_stability_agrees_with_simulation(shipped, shipped_result) -> None:
    dual = shipped_result.dual_loop
    radius = max(math.hypot(*p) for p in dual.poles_z)
    assert dual.stable and shipped_result.outer_loop.stable and radius < 1
    y = _simulate_step(shipped, 6000)
    assert np.max(np.abs(y)) < 2.0
    # slowest dual-loop pole |z| = radius: after 5000 samples the error is below radius^5000
    assert np.max(np.abs(y[-1000:] - 1.0)) < 1e-3

    unstable = _modified(tracking__kp=3 * 1.1257)
    result = sp.analyze_sampled(unstable, _discrete_controller(unstable))
    assert not result.dual_loop.stable and not result.outer_loop.stable
    radius = max(math.hypot(*p) for p in result.dual_loop.poles_z)
    assert radius > 1.0
    window, steps = 400, 2400
    y = _simulate_step(unstable, steps)
    late = np.max(np.abs(y[-window:]))
    early = np.max(np.abs(y[-2 * window : -window]))
    assert late > 1e6
    # the envelope grows by the largest eigenvalue's modulus per sample
    assert (late / early) ** (1 / window) == pytest.approx(radius, abs=2e-3)


# ---------------------------------------------------------------------------------------
# The shipped example's sampled loop


def test_shipped_sampled_loop_crosses_over_near_280_hz(shipped, shipped_result) -> None:
    """design file: "the sampled dual loop crosses over near 280 Hz". "Near 280" is read
    as 280 to its two significant figures (+-5 Hz); the continuous loop crosses at 293 Hz,
    outside that band, so the sampling (hold lag, Tustin) must really be in the loop."""
    outer = shipped_result.outer_loop
    print("sampled outer loop:", outer)
    print("sampled dual loop:", replace(shipped_result.dual_loop, poles_z=[]))
    assert abs(outer.crossover_hz - 280.0) < 5.0
    continuous = nrcgen.analyze(shipped).outer_loop.crossover_hz
    assert continuous - outer.crossover_hz > 5.0
    assert outer.stable and outer.phase_margin_deg > 45 and outer.gain_margin_db > 3
    inner = shipped_result.inner_loop
    assert inner.stable and "marginal" not in inner.to_dict()
    s = np.log(complex(*inner.slow_pole_z)) / shipped.sample_time_s
    assert inner.time_constant_s == pytest.approx(-1 / s.real)
    assert inner.slow_pole_hz == pytest.approx(abs(s) / (2 * math.pi))
    # the continuous estimate of the slow pole: -(1 - gamma)/(gamma T_sum), same order
    assert 1.0 < inner.time_constant_s < 3.0


def test_gamma_one_is_marginal_and_one_lsb_below_is_stable() -> None:
    data = example_dict()
    del data["damping"]["k"]
    data["damping"]["gamma"] = 1.0
    design = design_from(data)
    ctrl = _discrete_controller(design)
    inner = sp.analyze_sampled(design, ctrl).inner_loop
    assert inner.stable is False and inner.marginal is True
    assert inner.slow_pole_hz == 0.0 and inner.time_constant_s is None
    # a "quantized" NRC: gain one 2^-20 step below -> gamma_eff < 1, the pole moves inside
    (nrc,) = ctrl.damping
    scale = (design.k - 2.0**-20) / design.k
    lower = DiscreteSection(tuple(b * scale for b in nrc.b), nrc.a, nrc.sample_time_s, "x")
    inner = sp.analyze_sampled(design, DiscreteController(ctrl.tracker, (lower,), 30e-6)).inner_loop
    assert inner.stable is True and not inner.marginal
    # slow pole ~ -(1 - gamma_eff)/(gamma T_sum): 1 - gamma_eff = g 2^-20 = 5.0e-7 and
    # T_sum = 1.9 s * (1 - 0.99981) = 3.6e-4 s (the shipped design's slow pole) -> ~730 s
    assert 300 < inner.time_constant_s < 3000


def test_small_sample_time_approaches_the_continuous_analysis() -> None:
    """At T = 1 us the hold adds 0.5 us of lag (0.05 deg at 300 Hz) and Tustin warping is
    (wT)^2/12 ~ 1e-5: the sampled metrics must agree with the continuous ones to ~1 %."""
    design = _modified(sample_time_s=1e-6)
    result = sp.analyze_sampled(design, _discrete_controller(design))
    cont = nrcgen.analyze(design)
    outer, dual, inner = result.outer_loop, result.dual_loop, result.inner_loop
    pairs = [
        (outer.crossover_hz, cont.outer_loop.crossover_hz, 0.01),
        (outer.phase_margin_deg, cont.outer_loop.phase_margin_deg, 0.01),
        (outer.gain_margin_db, cont.outer_loop.gain_margin_db, 0.01),
        (outer.gain_margin_hz, cont.outer_loop.gain_margin_hz, 0.01),
        (dual.bandwidth_1db_hz, cont.dual_loop.bandwidth_1db_hz, 0.01),
        (dual.bandwidth_3db_hz, cont.dual_loop.bandwidth_3db_hz, 0.01),
        (dual.peak_db, cont.dual_loop.peak_db, 0.02),
        (dual.sensitivity_peak_db, cont.dual_loop.sensitivity_peak_db, 0.01),
        (inner.slow_pole_hz, cont.inner_loop.slow_pole_hz, 0.01),
        (inner.resonant_damping_ratio, cont.inner_loop.resonant_damping_ratio, 0.02),
    ]
    for got, expected, rel in pairs:
        assert got == pytest.approx(expected, rel=rel)
    assert outer.stable == cont.outer_loop.stable and inner.stable


# ---------------------------------------------------------------------------------------
# Section errors


def test_section_errors_names_and_closed_forms(shipped) -> None:
    design = _modified(damping__taming_l=4.0)
    rows = sp.section_errors(discretize(design))
    assert [r.name for r in rows] == ["pi", "notch0", "notch1", "lowpass", "nrc", "nrc_taming"]
    t = design.sample_time_s
    nrc = next(r for r in rows if r.name == "nrc")
    wa, w1 = design.omega_a_rad_s, design.plant.omega_1_rad_s
    assert nrc.warped_corner_hz == pytest.approx(
        (2 / t) * math.atan(wa * t / 2) / (2 * math.pi), rel=1e-12
    )
    assert nrc.max_mag_error_db < 1e-9  # Tustin keeps the all-pass magnitude
    # Tustin: H_d(e^{jwT}) = H_c(j (2/T) tan(wT/2)); the all-pass phase is -2 atan(w/wa)
    warped = (2 / t) * math.tan(w1 * t / 2)
    expected = math.degrees(-2 * math.atan(warped / wa) + 2 * math.atan(w1 / wa))
    assert nrc.phase_error_at_f1_deg == pytest.approx(expected, rel=1e-9)
    for row in rows:
        assert row.f_max_hz == pytest.approx(0.45 / t)
        assert row.max_rel_error >= 0 and row.max_phase_error_deg >= 0
    assert rows[0].corner_hz is None and "warped_corner_hz" not in rows[0].to_dict()


def test_per_section_override_prewarps_a_notch_at_its_centre() -> None:
    """discretization.sections: notch1 prewarped at 2600 Hz keeps its exact depth there."""
    from nrcgen.controller.program import build_program

    data = example_dict()
    data["discretization"]["sections"] = {"notch1": {"method": "tustin", "prewarp_hz": 2600.0}}
    design = design_from(data)
    w = np.array([2 * math.pi * 2600.0])
    plain = _discrete_controller(design_from(example_dict()))
    warped = _discrete_controller(design)
    depth = 10.0 / 12.0  # q_den / q_num at the centre
    assert abs(warped.tracker[2].frequency_response(w)[0]) == pytest.approx(depth, rel=1e-12)
    assert abs(abs(plain.tracker[2].frequency_response(w)[0]) - depth) > 1e-3
    # the other sections are untouched, and the integer schedule uses the override too
    assert warped.tracker[1].b == plain.tracker[1].b
    program = dict(build_program(discretize(design)).coefficients)
    assert program["notch1_b0"] == warped.tracker[2].b[0]


#: A drawn design (tests/strategies) whose sampled inner loop has a pole at z = 0 nearer
#: to its resonant pole than that pole's conjugate (T = 100 us, three modes).
POLE_AT_ZERO_NEARBY = {
    "name": "r92",
    "sample_time_s": 0.0001,
    "plant": {
        "gain": 0.9420034000595843,
        "modes": [
            {"freq_hz": 866.8653952790681, "zeta": 0.02667016333398337},
            {"freq_hz": 2785.251190795905, "zeta": 0.01663918644936642, "weight": 0.2330833},
            {"freq_hz": 1093.6808266342553, "zeta": 0.01792574809753656, "weight": 0.0723203},
        ],
    },
    "damping": {"n": 4.927421544465519, "k": 1.0615672936390115},
    "tracking": {"kp": 0.2261229614539118},
    "discretization": {"method": "tustin"},
}


def test_the_resonant_pair_is_a_conjugate_pair_when_a_real_pole_is_nearer() -> None:
    """The continuation ends on the slow pole here; the pair is then the other branch and
    its conjugate, not the nearest other pole (z = 0, whose ln z has no value)."""
    design = design_from(POLE_AT_ZERO_NEARBY)
    inner = sp.analyze_sampled(design, _discrete_controller(design)).inner_loop
    upper, lower = (complex(*p) for p in inner.resonant_poles_z)
    assert abs(upper.imag) > 0.1
    assert lower == upper.conjugate()
    assert 0.0 < inner.resonant_damping_ratio < 1.0


def _discrete_controller(design):
    return discretize(design).controller


def test_a_pole_at_z_zero_is_real_and_fast() -> None:
    """A pure delay's pole sits at z = 0: ln z is -inf there, not a math domain error."""
    s = sp._s_of_z(0j, 30e-6)
    assert s.real == -math.inf and s.imag == 0.0
    from nrcgen.analysis.continuous import damping_ratio

    assert damping_ratio(s) == 1.0
