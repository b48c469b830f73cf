"""``nrcgen.to_control``: the design's loops as python-control systems, against
python-control's own ``margin``, ``feedback`` and ``c2d`` and against nrcgen's frequency-
domain analyses (a different computation: the loop algebra on responses, not closed state
spaces)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import nrcgen
from nrcgen.analysis.continuous import loop_responses
from nrcgen.analysis.sampled import sampled_loop_responses
from nrcgen.analysis.systems import NAMES
from nrcgen.controller.sections import discretize
from nrcgen.fixed.design_analysis import analyze_design
from nrcgen.fixed.quantize import fixed_controller, quantize
from tests.conftest import design_from, example_dict

control = pytest.importorskip("control")  # a declared dependency: present wherever nrcgen is

KINDS = [
    pytest.param({}, id="continuous"),
    pytest.param({"sampled": True}, id="sampled-float"),
    pytest.param({"sampled": True, "quantized": True}, id="sampled-fixed"),
]


def _response(system: object, omega_rad_s: np.ndarray) -> np.ndarray:
    """python-control's own evaluation of a system at s = jw (or z = e^{jwT})."""
    return np.asarray(control.frequency_response(system, omega_rad_s).complex).ravel()


@pytest.mark.parametrize("kind", KINDS)
def test_python_control_margins_are_the_analysis_margins(kind: dict[str, bool]) -> None:
    """The one-mode design: python-control's margin of L = C_t G_d is the analysis's GM,
    PM and their frequencies (continuous, sampled float and sampled fixed-point)."""
    design = design_from(example_dict("textbook_nrc"))
    analysis = analyze_design(design)
    expected = {
        "continuous": analysis.continuous.outer_loop,
        "sampled-float": analysis.discrete.outer_loop,
        "sampled-fixed": analysis.fixed_loops.outer_loop,
    }["continuous" if not kind else "sampled-fixed" if kind.get("quantized") else "sampled-float"]
    systems = nrcgen.to_control(design, **kind)
    assert list(systems) == list(NAMES)
    assert all(isinstance(s, control.StateSpace) for s in systems.values())
    assert all(s.dt == (design.sample_time_s if kind else 0) for s in systems.values())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, w_gm, w_pm = control.margin(systems["L"])
    assert 20 * np.log10(gm) == pytest.approx(expected.gain_margin_db, abs=1e-5)
    assert pm == pytest.approx(expected.phase_margin_deg, abs=1e-5)
    assert w_gm / (2 * np.pi) == pytest.approx(expected.gain_margin_hz, rel=1e-6)
    assert w_pm / (2 * np.pi) == pytest.approx(expected.crossover_hz, rel=1e-6)


def test_p621_continuous_margins() -> None:
    """p621 continuous (the delay as a Pade approximation): python-control's margins are
    the analysis's (which uses the exact delay) within the Pade's phase error."""
    design = design_from(example_dict())
    outer = analyze_design(design).continuous.outer_loop
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, w_gm, w_pm = control.margin(nrcgen.to_control(design)["L"])
    assert 20 * np.log10(gm) == pytest.approx(outer.gain_margin_db, abs=0.01)
    assert pm == pytest.approx(outer.phase_margin_deg, abs=0.05)
    assert w_pm / (2 * np.pi) == pytest.approx(outer.crossover_hz, rel=1e-3)


@pytest.mark.parametrize("example", ["p621_nrc", "textbook_nrc"])
@pytest.mark.parametrize("quantized", [False, True])
def test_sampled_systems_respond_as_the_sampled_analysis(example: str, quantized: bool) -> None:
    """Every sampled system, evaluated by python-control at z = e^{jwT}, is the sampled
    analysis's response of the same loop function (p621: 143 states)."""
    design = design_from(example_dict(example))
    discrete = discretize(design)
    controller = fixed_controller(quantize(discrete)) if quantized else discrete.controller
    systems = nrcgen.to_control(design, sampled=True, quantized=quantized)
    omega = 2 * np.pi * np.geomspace(1.0, 0.95 * design.nyquist_hz, 300)
    expected = sampled_loop_responses(design, controller)(omega)
    for name in NAMES:
        got = _response(systems[name], omega)
        assert np.allclose(got, expected[name], rtol=1e-7, atol=1e-12), name


def test_continuous_systems_respond_as_the_analysis() -> None:
    """The continuous systems at s = jw are the analysis's loop functions with the same
    Pade order."""
    design = design_from(example_dict())
    order = analyze_design(design).continuous.inner_loop.delay_pade_order
    systems = nrcgen.to_control(design)
    omega = 2 * np.pi * np.geomspace(1.0, 2e4, 300)
    expected = loop_responses(design, omega, order)
    for name in NAMES:
        assert np.allclose(_response(systems[name], omega), expected[name], rtol=1e-7), name


def test_the_closed_loops_are_python_controls_feedback() -> None:
    """G_d, L, T_yr and S_yn closed by python-control's feedback from G, C_t and C_d."""
    design = design_from(example_dict())
    s = nrcgen.to_control(design, sampled=True)
    g, c_t, c_d = s["G"], s["C_t"], s["C_d"]
    theirs = {
        "G_d": control.feedback(g, c_d),
        "L": c_t * control.feedback(g, c_d),
        "T_yr": control.feedback(g, c_t + c_d) * c_t,
        "S_yn": control.feedback(control.ss([], [], [], [[1.0]], g.dt), g * (c_t + c_d)),
    }
    omega = 2 * np.pi * np.geomspace(1.0, 0.95 * design.nyquist_hz, 200)
    for name, system in theirs.items():
        assert np.allclose(_response(s[name], omega), _response(system, omega), rtol=1e-7), name


def test_the_sampled_plant_is_python_controls_zoh() -> None:
    """Without delay, nrcgen's exactly sampled plant is python-control's c2d(G, T, 'zoh')."""
    design = design_from(example_dict("textbook_nrc"))
    assert design.plant.delay_s == 0.0
    continuous = nrcgen.to_control(design)["G"]
    sampled = nrcgen.to_control(design, sampled=True)["G"]
    theirs = control.c2d(continuous, design.sample_time_s, "zoh")
    omega = 2 * np.pi * np.geomspace(1.0, 0.95 * design.nyquist_hz, 200)
    assert np.allclose(_response(sampled, omega), _response(theirs, omega), rtol=1e-9)


def test_the_quantized_nrc_gain_is_gamma_eff() -> None:
    """The fixed-point C_d's DC gain is -k_eff: |C_d(1)| g = gamma_eff (Sec. IV-A-2)."""
    design = design_from(example_dict())
    fixed = quantize(discretize(design))
    c_d = nrcgen.to_control(design, sampled=True, quantized=True)["C_d"]
    dc = float(np.real(control.dcgain(c_d)))
    assert dc < 0
    assert abs(dc) * design.plant.gain == pytest.approx(fixed.gamma_effective, rel=1e-12)
    assert fixed.gamma_effective <= design.gamma


def test_quantized_needs_sampled() -> None:
    with pytest.raises(ValueError, match="sampled=True"):
        nrcgen.to_control(design_from(example_dict()), quantized=True)
