"""The controller's section list: one definition that every stage reads."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from nrcgen.controller.program import build_program
from nrcgen.controller.sections import (
    LowpassSection,
    NotchSection,
    NrcSection,
    PiSection,
    discretize,
    sections,
)
from nrcgen.fixed.gamma import nrc_discrete
from tests.conftest import EXAMPLES, design_from, example_dict
from tests.strategies import designs

W = 2 * math.pi * np.logspace(-1, 4.1, 80)


def _check_one_definition(design) -> None:
    parts = sections(design)
    assert parts.names == design.section_names
    assert [s.part for s in parts] == ["tracker"] * (len(parts) - len(parts.part("damping"))) + [
        "damping"
    ] * len(parts.part("damping"))
    s = 1j * W
    for section in parts:
        exact = section.response(s)
        # the polynomials that are discretized are the same section
        poly = section.gain * np.polyval(section.num, s) / np.polyval(section.den, s)
        np.testing.assert_allclose(poly, exact, rtol=1e-9)
        # and so is the realisation the pole computations use
        np.testing.assert_allclose(section.state_space().response(W), exact, rtol=1e-9)
    for part in ("tracker", "damping"):
        whole = parts.response(part, W)
        np.testing.assert_allclose(parts.state_space(part).response(W), whole, rtol=1e-9)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_each_section_is_one_formula_three_ways(path) -> None:
    _check_one_definition(design_from(example_dict(path.stem)))


@settings(
    max_examples=25,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=list(HealthCheck),
)
@given(designs())
def test_each_section_is_one_formula_three_ways_on_random_designs(data) -> None:
    _check_one_definition(design_from(data))


def test_the_paper_s_formulas(p621) -> None:
    """C_d = k (s - wa)/(s + wa): |C_d| = k, C_d(0) = -k (ERRATA 9), phase 180 - 2 atan(w/wa)
    (ERRATA 1); the PI kp (1 + wi/s); a notch's depth q_den/q_num at its frequency."""
    parts = sections(p621)
    nrc = parts.nrc
    c_d = nrc.response(1j * W)
    np.testing.assert_allclose(np.abs(c_d), p621.k, rtol=1e-14)
    assert nrc.response(np.array([1e-9j]))[0].real == pytest.approx(-p621.k)
    wa = p621.omega_a_rad_s
    phase = np.degrees(np.angle(nrc.response(1j * np.array([wa, 2 * wa]))))
    np.testing.assert_allclose(phase, [90.0, 180 - 2 * math.degrees(math.atan(2.0))], atol=1e-9)
    pi = parts.section("pi")
    assert isinstance(pi, PiSection)
    wi = p621.tracking.omega_i_rad_s
    assert pi.response(np.array([1j * wi]))[0] == pytest.approx(p621.tracking.kp * (1 - 1j))
    for index, notch in enumerate(p621.tracking.notches):
        section = parts.section(f"notch{index}")
        assert isinstance(section, NotchSection)
        depth = abs(section.response(np.array([1j * notch.omega_rad_s]))[0])
        assert depth == pytest.approx(notch.q_den / notch.q_num, rel=1e-12)
    assert isinstance(parts.section("lowpass"), LowpassSection)
    assert isinstance(nrc, NrcSection) and nrc.gain == p621.k


def test_every_stage_reads_the_same_discrete_sections(p621) -> None:
    """The integer program, the gamma analysis and the sampled controller take the very
    same discretization: a change to a section's formula reaches all of them."""
    discrete = discretize(p621)
    program = dict(build_program(discrete).coefficients)
    for index in range(len(p621.tracking.notches)):
        unit = discrete.section(f"notch{index}").unit
        for i, b in enumerate(unit.b):
            assert program[f"notch{index}_b{i}"] == b
        for i, a in enumerate(unit.a[1:], start=1):
            assert program[f"notch{index}_a{i}"] == a
    nrc = discrete.section("nrc")
    assert program["nrc_alpha"] == -nrc.unit.a[1]
    assert program["nrc_k"] == p621.k
    assert nrc_discrete(discrete) == (nrc.unit.b[0], nrc.unit.b[1], -nrc.unit.a[1])
    controller = discrete.controller
    assert controller.damping[0].b == tuple(p621.k * b for b in nrc.unit.b)
    assert controller.tracker[1] is discrete.section("notch0").unit
    pi = discrete.section("pi").unit
    assert program["pi_kp"] == pi.b[0] and program["pi_ki"] == pi.b[0] + pi.b[1]


def test_the_continuous_reference_is_discretized_from_the_same_list(p621) -> None:
    fine = discretize(p621, p621.sample_time_s / 16)
    assert all(item.unit.method == "tustin" for item in fine.discretized)
    assert fine.controller.sample_time_s == p621.sample_time_s / 16
    assert [item.section for item in fine.discretized] == list(sections(p621))
