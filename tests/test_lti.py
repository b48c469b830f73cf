"""The LTI type and the plant: realisations against exact responses and python-control."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from nrcgen.controller.sections import discretize, sections
from nrcgen.lti.plant import (
    pade_phase_error_deg,
    pade_ss,
    plant_response,
    plant_ss,
    sampled_plant,
)
from nrcgen.lti.system import LTI, TimebaseError, cascade
from tests.conftest import EXAMPLES, design_from, example_dict

W = 2 * math.pi * np.logspace(0, 4.2, 60)


def test_plant_state_space_matches_the_modal_formula(p621) -> None:
    exact = plant_response(p621.plant, W, pade_order=8)
    realised = plant_ss(p621.plant, 8).response(W)
    np.testing.assert_allclose(realised, exact, rtol=1e-10)
    assert plant_response(p621.plant, np.array([1e-6]))[0] == pytest.approx(0.5236, rel=1e-9)


@pytest.mark.parametrize("order", [1, 3, 6, 10])
def test_pade_matches_python_control(order: int) -> None:
    tau = 142e-6
    num, den = control.pade(tau, order)
    expected = np.polyval(num, 1j * W) / np.polyval(den, 1j * W)
    np.testing.assert_allclose(pade_ss(tau, order).response(W), expected, rtol=1e-9)
    assert np.all(np.abs(np.abs(expected) - 1) < 1e-9)


def test_pade_phase_error_shrinks_with_order() -> None:
    tau, w = 142e-6, np.array([2 * math.pi * 3000.0])
    errors = [abs(pade_phase_error_deg(tau, n, w)[0]) for n in (1, 2, 4, 8)]
    assert errors == sorted(errors, reverse=True)
    assert errors[-1] < 1e-6


def test_feedback_and_series_match_python_control(p621) -> None:
    g = plant_ss(p621.plant, 3)
    c = sections(p621).state_space("damping")
    ours = g.feedback(c).response(W)
    ctrl = control.feedback(g.to_control(), c.to_control())
    np.testing.assert_allclose(ours, control.frequency_response(ctrl, W).complex, rtol=1e-9)
    np.testing.assert_allclose(
        np.sort_complex(g.feedback(c).poles()), np.sort_complex(control.poles(ctrl)), rtol=1e-9
    )
    series = control.series(g.to_control(), c.to_control())  # g first, then c
    np.testing.assert_allclose(
        g.series(c).response(W), control.frequency_response(series, W).complex, rtol=1e-9
    )
    parallel = control.parallel(g.to_control(), c.to_control())
    np.testing.assert_allclose(
        g.parallel(c).response(W), control.frequency_response(parallel, W).complex, rtol=1e-9
    )


def test_zeros_of_the_inner_loop(p621) -> None:
    """G_d = G/(1 + G C_d) has the zeros of G and the pole of C_d (-wa) as zeros."""
    g = plant_ss(p621.plant, 0 if p621.plant.delay_s == 0 else 2)
    zeros = g.feedback(sections(p621).state_space("damping")).zeros()
    assert np.min(np.abs(zeros + p621.omega_a_rad_s)) < 1e-6 * p621.omega_a_rad_s
    for z in g.zeros():
        assert np.min(np.abs(zeros - z)) < 1e-6 * abs(z)


def test_dcgain_of_continuous_and_sampled_systems_is_python_control_s(p621) -> None:
    g = plant_ss(p621.plant, 2)
    assert g.dcgain() == pytest.approx(float(control.dcgain(g.to_control())), rel=1e-12)
    assert g.dcgain() == pytest.approx(p621.plant.gain, rel=1e-12)
    sampled = sampled_plant(p621).system()
    assert sampled.dt == p621.sample_time_s
    assert sampled.dcgain() == pytest.approx(float(control.dcgain(sampled.to_control())), rel=1e-9)
    assert sampled.dcgain() == pytest.approx(p621.plant.gain, rel=1e-9)  # a ZOH keeps DC
    pi = discretize(p621).controller.tracker_ss()
    assert math.isinf(pi.dcgain())  # the PI integrator: a pole at z = 1


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_round_trip_through_python_control_on_the_examples(path) -> None:
    """to_control / from_control keep every matrix and the sample time; the responses and
    poles of the examples' loops agree with python-control's own."""
    design = design_from(example_dict(path.stem))
    parts = sections(design)
    controller = discretize(design).controller
    systems = [
        plant_ss(design.plant, 3),
        parts.state_space("tracker"),
        parts.state_space("damping"),
        sampled_plant(design).system(),
        controller.tracker_ss(),
        controller.damping_ss(),
    ]
    for system in systems:
        theirs = system.to_control()
        assert (theirs.dt == 0) == (system.dt is None)
        back = LTI.from_control(theirs)
        assert back.dt == system.dt
        for ours, again in ((system.a, back.a), (system.b, back.b), (system.c, back.c)):
            np.testing.assert_array_equal(ours, again)
        assert back.d == system.d
        w = W[W < math.pi / design.sample_time_s]
        expected = control.frequency_response(theirs, w).complex
        np.testing.assert_allclose(system.response(w), expected, rtol=1e-8, atol=1e-12)
    inner = sampled_plant(design).system().feedback(controller.damping_ss())
    theirs = control.feedback(
        sampled_plant(design).system().to_control(), controller.damping_ss().to_control()
    )
    np.testing.assert_allclose(
        np.sort_complex(inner.poles()), np.sort_complex(control.poles(theirs)), atol=1e-9
    )


def test_from_control_takes_a_transfer_function_and_refuses_what_it_cannot_hold() -> None:
    tf = control.tf([2.0, 3.0], [1.0, 4.0, 5.0])
    system = LTI.from_control(tf)
    assert system.dt is None and system.order == 2
    np.testing.assert_allclose(
        system.response(W), control.frequency_response(tf, W).complex, rtol=1e-10
    )
    assert LTI.from_control(control.tf([1.0], [1.0, -0.5], 1e-3)).dt == 1e-3
    with pytest.raises(ValueError, match="sample time"):
        LTI.from_control(control.tf([1.0], [1.0, -0.5], True))
    with pytest.raises(ValueError, match="SISO"):
        LTI.from_control(control.ss(np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))))
    with pytest.raises(TypeError, match="python-control"):
        LTI.from_control("not a system")


@pytest.mark.parametrize("method", ["series", "parallel", "feedback"])
def test_systems_of_different_timebases_are_not_combined(method: str) -> None:
    """python-control raises "incompatible timebases"; so do we, naming both."""
    fast, slow, analog = LTI.gain(2.0, 1e-3), LTI.gain(3.0, 5e-5), LTI.gain(4.0)
    with pytest.raises(TimebaseError, match=r"sampled at 0\.001 s and sampled at 5e-05 s"):
        getattr(fast, method)(slow)
    with pytest.raises(TimebaseError, match=r"continuous and sampled at 0\.001 s"):
        getattr(analog, method)(fast)
    with pytest.raises(ValueError, match="incompatible timebases"):
        getattr(control, method)(
            control.ss([], [], [], 2.0, 1e-3), control.ss([], [], [], 3.0, 5e-5)
        )
    assert getattr(fast, method)(LTI.gain(5.0, 1e-3)).dt == 1e-3


def test_cascade_of_nothing_is_unity_and_keeps_the_timebase() -> None:
    unity = cascade([], 1e-3)
    assert unity.d == 1.0 and unity.order == 0 and unity.dt == 1e-3
    with pytest.raises(ValueError, match="sample time"):
        LTI.gain(1.0, -1.0)
