"""Plant and controller models: state-space realisations against the exact responses."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from nrcgen import models

W = 2 * math.pi * np.logspace(0, 4.2, 60)


def test_plant_state_space_matches_the_modal_formula(p621) -> None:
    exact = models.plant_response(p621.plant, W, pade_order=8)
    realised = models.plant_ss(p621.plant, 8).response(1j * W)
    np.testing.assert_allclose(realised, exact, rtol=1e-10)
    assert models.plant_response(p621.plant, np.array([1e-6]))[0] == pytest.approx(0.5236, rel=1e-9)


def test_controllers_state_space_match_their_responses(p621) -> None:
    np.testing.assert_allclose(
        models.tracker_ss(p621).response(1j * W), models.tracker_response(p621, W), rtol=1e-10
    )
    np.testing.assert_allclose(
        models.nrc_ss(p621).response(1j * W), models.nrc_response(p621, W), rtol=1e-12
    )


def test_nrc_is_an_allpass_with_negative_dc_gain(p621) -> None:
    """|C_d| = k at every frequency; C_d(0) = -k (ERRATA 9); phase 180 - 2 atan(w/wa) (ERRATA 1)."""
    c_d = models.nrc_response(p621, W)
    np.testing.assert_allclose(np.abs(c_d), p621.k, rtol=1e-14)
    assert models.nrc_response(p621, np.array([1e-9]))[0].real == pytest.approx(-p621.k)
    wa = p621.omega_a_rad_s
    phase = np.degrees(np.angle(models.nrc_response(p621, np.array([wa, 2 * wa]))))
    np.testing.assert_allclose(phase, [90.0, 180 - 2 * math.degrees(math.atan(2.0))], atol=1e-9)


@pytest.mark.parametrize("order", [1, 3, 6, 10])
def test_pade_matches_python_control(order: int) -> None:
    tau = 142e-6
    num, den = control.pade(tau, order)
    expected = np.polyval(num, 1j * W) / np.polyval(den, 1j * W)
    np.testing.assert_allclose(models.pade_ss(tau, order).response(1j * W), expected, rtol=1e-9)
    assert np.all(np.abs(np.abs(expected) - 1) < 1e-9)


def test_pade_phase_error_shrinks_with_order() -> None:
    tau, w = 142e-6, np.array([2 * math.pi * 3000.0])
    errors = [abs(models.pade_phase_error_deg(tau, n, w)[0]) for n in (1, 2, 4, 8)]
    assert errors == sorted(errors, reverse=True)
    assert errors[-1] < 1e-6


def test_feedback_and_series_match_python_control(p621) -> None:
    g = models.plant_ss(p621.plant, 3)
    c = models.nrc_ss(p621)
    ours = g.feedback(c).response(1j * W)
    ctrl = control.feedback(control.ss(g.a, g.b, g.c, g.d), control.ss(c.a, c.b, c.c, c.d))
    np.testing.assert_allclose(ours, control.frequency_response(ctrl, W).complex, rtol=1e-9)
    np.testing.assert_allclose(
        np.sort_complex(g.feedback(c).poles()), np.sort_complex(control.poles(ctrl)), rtol=1e-9
    )


def test_zeros_of_the_inner_loop(p621) -> None:
    """G_d = G/(1 + G C_d) has the zeros of G and the pole of C_d (-wa) as zeros."""
    g = models.plant_ss(p621.plant, 0 if p621.plant.delay_s == 0 else 2)
    zeros = g.feedback(models.nrc_ss(p621)).zeros()
    assert np.min(np.abs(zeros + p621.omega_a_rad_s)) < 1e-6 * p621.omega_a_rad_s
    for z in g.zeros():
        assert np.min(np.abs(zeros - z)) < 1e-6 * abs(z)
