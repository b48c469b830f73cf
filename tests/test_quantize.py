"""Quantization: coefficient formats, gamma_eff per structure, refusals, the WCPG itself."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import scipy.signal

from nrcgen.controller.program import build_program
from nrcgen.controller.sections import discretize
from nrcgen.errors import QuantizationError
from nrcgen.fixed.quantize import linear_model, quantize, wcpg
from tests.conftest import design_from, example_dict


def _fixed(**overrides: object):
    data = example_dict()
    for path, value in overrides.items():
        section, key = path.split("__")
        data.setdefault(section, {})[key] = value
    return quantize(discretize(design_from(data)))


def test_coefficients_use_the_word_with_fewest_integer_bits() -> None:
    fixed = _fixed()
    for coef in fixed.coefficients.values():
        assert coef.fmt.word == 25
        assert abs(coef.value) < 2.0 ** (coef.fmt.integer - 1)
        assert abs(coef.value) >= 2.0 ** (coef.fmt.integer - 2)  # one integer bit fewer fails
        if coef.name != "nrc_k":
            assert abs(coef.quantized - coef.value) <= float(coef.fmt.lsb) / 2
    k = fixed.coefficients["nrc_k"]
    assert k.quantized <= k.value and k.value - k.quantized < float(k.fmt.lsb)


def test_gamma_effective_is_structural_for_allpass_and_split() -> None:
    for method, structure in [("tustin", "allpass"), ("zoh", "split"), ("tustin", "split")]:
        fixed = _fixed(discretization__method=method, fixed_point__nrc_structure=structure)
        k = fixed.coefficients["nrc_k"]
        assert fixed.gamma_effective == float(Fraction(0.5236) * k.raw * k.fmt.lsb)
        assert fixed.gamma_effective <= fixed.design.gamma


def test_df1_gamma_is_its_quantized_dc_gain_and_above_one_is_refused() -> None:
    data = example_dict()
    del data["damping"]["k"]
    data["damping"]["gamma"] = 1.0
    data["fixed_point"]["nrc_structure"] = "df1"
    data["fixed_point"]["coefficients"] = {"word": 14}  # 12 fraction bits for b0, a1
    with pytest.raises(
        QuantizationError,
        match=r"^fixed_point\.nrc_structure: the quantized "
        r"NRC \(df1\) has gamma_eff = 1\.0000\d+ >= 1",
    ):
        quantize(discretize(design_from(data)))
    data["accept"] = {"unstable_inner_loop": True}
    fixed = quantize(discretize(design_from(data)))
    q = {c.name: c.raw * c.fmt.lsb for c in fixed.coefficients.values()}
    expected = -Fraction(0.5236) * (q["nrc_b0"] + q["nrc_b1"]) / (1 + q["nrc_a1"])
    assert fixed.gamma_effective == float(expected) > 1


def test_budget_refusals_name_the_node_or_the_budget() -> None:
    with pytest.raises(
        QuantizationError,
        match=r"^fixed_point\.error_budget_lsb: 0\.5 LSB is "
        r"used up by the command's own rounding",
    ):
        _fixed(fixed_point__error_budget_lsb=0.5)
    with pytest.raises(
        QuantizationError,
        match=r"^fixed_point\.signals\.max_word: node 'pi' "
        r"needs \d+ bits .* more than 16",
    ):
        _fixed(fixed_point__signals={"max_word": 16})


def test_error_bound_within_budget_and_shrinks_with_the_budget() -> None:
    loose = _fixed(fixed_point__error_budget_lsb=4.0)
    tight = _fixed(fixed_point__error_budget_lsb=0.6)
    assert loose.error_bound_command_lsb <= 4.0
    assert tight.error_bound_command_lsb <= 0.6
    assert sum(n.fmt.frac for n in tight.nodes) > sum(n.fmt.frac for n in loose.nodes)


def test_wcpg_against_a_long_impulse_response() -> None:
    """WCPG of a notch biquad: the tail-bounded sum against 200000 terms from scipy."""
    fixed = _fixed()
    q = {c.name: c.quantized for c in fixed.coefficients.values()}
    b = [q["notch0_b0"], q["notch0_b1"], q["notch0_b2"]]
    a = [1.0, q["notch0_a1"], q["notch0_a2"]]
    impulse = np.zeros(200000)
    impulse[0] = 1.0
    h = scipy.signal.lfilter(b, a, impulse)
    model = linear_model(fixed.program, q)
    gains = wcpg(model)
    # notch0's input is pi, whose error source eps:pi passes through notch0 unchanged
    got = gains[model.nodes.index("notch0"), model.sources.index("eps:pi")]
    assert got == pytest.approx(float(np.sum(np.abs(h))), rel=1e-8)
    assert got >= float(np.sum(np.abs(h)))


def test_wcpg_refuses_an_unbounded_pole() -> None:
    fixed = _fixed()
    q = {c.name: c.quantized for c in fixed.coefficients.values()}
    q["notch0_a2"] = 1.0001  # poles outside the unit circle
    with pytest.raises(QuantizationError, match="pole on or outside the unit circle"):
        wcpg(linear_model(fixed.program, q))


def test_integrator_limit_defaults_to_command_full_scale_and_can_be_set() -> None:
    fixed = _fixed()
    node = fixed.node("pi_integrator")
    assert node.range_bound == 8.0
    assert node.clamp_raw == math.floor(8.0 * 2**node.fmt.frac)
    limited = _fixed(tracking__integrator_limit=2.0)
    assert limited.node("pi_integrator").range_bound == 2.0
    assert limited.node("pi").range_bound < fixed.node("pi").range_bound


def test_program_structures_per_method() -> None:
    for method, expected in [("tustin", "allpass"), ("matched", "allpass"), ("zoh", "split")]:
        data = example_dict()
        data["discretization"] = {"method": method}
        program = build_program(discretize(design_from(data)))
        assert program.nrc_structure == expected
        assert program.damping_output == "nrc"


def test_coefficient_effects_against_long_impulse_responses() -> None:
    """Difference filters H_q - H: l1 norms against 100000-term lfilter impulse responses."""
    from nrcgen.fixed.quantize import coefficient_effects, fixed_controller

    fixed = _fixed()
    ideal = _discrete_controller(fixed.design)
    effects = coefficient_effects(fixed, ideal)
    quantized = fixed_controller(fixed)
    impulse = np.zeros(100000)
    impulse[0] = 1.0
    rows = {row.name: row for row in effects.sections}
    names = ["pi", "notch0", "notch1", "lowpass"]
    for name, q_sec, i_sec in zip(names, quantized.tracker, ideal.tracker, strict=True):
        if name == "pi":
            assert rows[name].difference_wcpg is None  # integrator: no finite bound
            continue
        diff = scipy.signal.lfilter(q_sec.b, q_sec.a, impulse) - scipy.signal.lfilter(
            i_sec.b, i_sec.a, impulse
        )
        assert rows[name].difference_wcpg == pytest.approx(np.sum(np.abs(diff)), rel=1e-6)
    q_nrc, i_nrc = quantized.damping[0], ideal.damping[0]
    diff = scipy.signal.lfilter(q_nrc.b, q_nrc.a, impulse) - scipy.signal.lfilter(
        i_nrc.b, i_nrc.a, impulse
    )
    expected = np.sum(np.abs(diff)) * fixed.input_bounds["measured"]
    assert effects.damping_path_bound == pytest.approx(expected, rel=1e-6)
    assert effects.tracker_path_bound is None
    ki = fixed.coefficients["pi_ki"]
    assert effects.integrator_gain_relative_error == (ki.quantized - ki.value) / ki.value
    assert rows["nrc"].dc_gain_quantized == -fixed.coefficients["nrc_k"].quantized


def _discrete_controller(design):
    return discretize(design).controller
