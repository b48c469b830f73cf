"""Limit cycles, fixed points and the truncation offset (nrcgen.sim.limitcycles)."""

from __future__ import annotations

import json
import random
from typing import Any

import numpy as np
import pytest

from nrcgen._json import to_json
from nrcgen.controller.sections import discretize
from nrcgen.fixed.quantize import FixedDesign, quantize
from nrcgen.sim.closedloop import simulate_closed_loop
from nrcgen.sim.limitcycles import (
    _with_rounding,
    classify,
    find_period,
    limit_cycles,
    run_closed_loop,
    run_open_loop,
    truncation_offset,
)
from tests.conftest import design_from, example_dict, example_with, require_tool

EXAMPLES = ("p621_nrc", "textbook_nrc")


def _fixed(name: str, rounding: str = "round-half-even") -> FixedDesign:
    return _with_rounding(quantize(discretize(design_from(example_dict(name)))), rounding)


def test_find_period_on_crafted_sequences() -> None:
    rng = random.Random(7)
    transient = [rng.randint(-50, 50) for _ in range(300)]
    cycle = [3, -1, 4, -1, 5, -9, 2]
    assert find_period(transient + cycle * 300, window=700, max_period=50) == 7
    assert find_period(transient + [5] * 1000, window=700, max_period=50) == 1
    # period 6 also repeats with 12: the smallest wins
    assert find_period(transient + [0, 1, 2, 0, 1, 3] * 200, window=600, max_period=50) == 6
    # a period above max_period, an aperiodic record, a record shorter than the window
    assert find_period(transient + list(range(60)) * 30, window=600, max_period=50) is None
    assert find_period([rng.randint(0, 10**6) for _ in range(2000)], 700, 50) is None
    assert find_period([1] * 100, window=700, max_period=50) is None
    # states are whole tuples: one component that does not repeat breaks the period
    states = [(k % 4, 0) for k in range(1000)]
    assert find_period(states, 500, 10) == 4
    assert find_period([(a, k) for k, (a, _) in enumerate(states)], 500, 10) is None
    result = classify([(k % 3,) for k in range(900)], [-2, 3, 0] * 300, 600, 10)
    assert result == {
        "kind": "limit cycle",
        "period": 3,
        "amplitude_lsb": 5,
        "command_last": 0,
        "command_mean_lsb": pytest.approx(1 / 3),
        "moving": {},
    }


def test_engine_fixed_points_with_known_values() -> None:
    """Textbook design alone: zero input stays at the zero state; r = y = c gives zero
    error and the command k_q c; r = 4, y = 0 winds the PI integrator up to its clamp."""
    fixed = _fixed("textbook_nrc")
    n = 4000
    states, command = run_open_loop(fixed, [0] * n, [0] * n)
    assert find_period(states, 1000, 50) == 1 and set(states[-1]) == {0}
    ref, cmd = fixed.input_formats["reference"], fixed.command_format
    code = 8192  # 0.125
    states, command = run_open_loop(fixed, [code] * n, [code] * n)
    k_q = fixed.coefficients["nrc_k"].quantized
    assert find_period(states, 1000, 50) == 1
    assert command[-1] == round(k_q * code * 2.0 ** (cmd.frac - ref.frac)) == 512
    half = ref.raw_max // 2
    states, command = run_open_loop(fixed, [half] * n, [0] * n)
    integrator = [node.name for node in fixed.nodes].index("pi_integrator") + 2
    assert find_period(states, 1000, 50) == 1
    assert states[-1][integrator] == fixed.node("pi_integrator").clamp_raw
    assert command[-1] == cmd.raw_max  # pi = kp e + I far above full scale


def test_closed_loop_runner_matches_simulate_closed_loop() -> None:
    fixed = _fixed("p621_nrc")
    reference = [0.05] * 300 + [0.0] * 300
    codes = [round(r * 2.0 ** fixed.input_formats["reference"].frac) for r in reference]
    ours = run_closed_loop(fixed, codes, implementation="reference")  # the C runs theirs
    theirs = simulate_closed_loop(fixed, np.array(reference))
    assert theirs.command_codes is not None
    assert ours.command == theirs.command_codes.tolist()
    assert [s[1] for s in ours.states] == theirs.measured_codes.tolist()  # type: ignore[union-attr]


@pytest.mark.parametrize("rounding", ["round-half-even", "truncate"])
@pytest.mark.parametrize("name", EXAMPLES)
def test_examples_fixed_points_and_limit_cycles(name: str, rounding: str) -> None:
    """8000 samples per run. Alone, every constant input ends at a fixed point (zero input
    at zero). In closed loop zero reference stays at zero; a released step (800 samples of
    1/8 full scale, then zero) returns the command to 0, and the state to the zero fixed
    point, except p621 with truncation: a zero-input limit cycle of period 12 (notch1 at
    2600 Hz ~ fs/12.8, and the low-pass difference), invisible at the command. A constant
    reference leaves at most 1 LSB of command motion (p621 is still settling: the slow
    near-integrator pole and the PI integrator)."""
    fixed = _fixed(name, rounding)
    result = limit_cycles(fixed, samples=8000, window=1000, max_period=200, offset=False)
    json.dumps(result)  # JSON-friendly
    for case in result["open_loop"]:
        assert case["kind"] == "fixed point" and case["amplitude_lsb"] == 0, case
        # no dead band beyond the proven bound: the float engine ends within it
        assert abs(case["float_deviation_lsb"]) <= fixed.error_bound_command_lsb
    assert result["open_loop"][0]["command_last"] == 0
    zero, constant, released = result["closed_loop"]
    assert zero["kind"] == "fixed point" and zero["command_last"] == 0 and not zero["moving"]
    assert released["command_last"] == 0 and released["amplitude_lsb"] == 0
    if (name, rounding) == ("p621_nrc", "truncate"):
        assert released["kind"] == "limit cycle" and released["period"] == 12
        assert set(released["moving"]) == {"notch1", "lowpass_diff"}
    else:
        assert released["kind"] == "fixed point" and not released["moving"]
    assert constant["amplitude_lsb"] <= 1
    for case in (zero, constant, released):  # the float loop ends within 1 LSB
        assert abs(case["float_deviation_lsb"]) < 1.0, case
    if name == "textbook_nrc":
        assert constant["kind"] == "fixed point"


@pytest.mark.parametrize("name", EXAMPLES)
def test_truncation_offset_against_the_prediction(name: str) -> None:
    """Truncation's -1/2 LSB bias, amplified by the near-integrator inner loop.

    Tolerances: the measured mean (dithered inner loop, last 5000 of 20000 samples) must
    match within 3 % the linear loop driven by the residues' measured means (the loop is
    linear between quantizers; the dither response is common to both modes and averages
    out over 5000 samples), and within 25 % the loop driven by the uniform-residue bias
    -(1 - 2^-s)/2: that assumption fails where a coefficient sits next to a power of two
    (textbook k_q = 1 - 2^-23: the residues of k ap cluster below an integer, and the nrc
    node's mean error is -0.63 LSB instead of -0.5; seen: 8 % p621, 15 % textbook).
    Round-half-even stays within 5 % of the truncation offset (unbiased; seen 2 %).
    """
    result = truncation_offset(_fixed(name))
    trunc, even = result["truncate"], result["round-half-even"]
    print(name, json.dumps(result))
    assert trunc["amplification"] == pytest.approx(1.0 / (1.0 - trunc["gamma_effective"]))
    assert trunc["amplification"] > 1000
    assert trunc["measured_mean_lsb"] < -100  # a fraction of an LSB, amplified 100s of times
    assert trunc["measured_mean_lsb"] == pytest.approx(trunc["predicted_mean_lsb"], rel=0.25)
    assert result["measured_difference_lsb"] == pytest.approx(
        result["predicted_from_measured_bias_difference_lsb"], rel=0.03
    )
    assert abs(even["measured_mean_lsb"]) <= 0.05 * abs(trunc["measured_mean_lsb"])
    for node, bias in trunc["measured_bias_lsb"].items():
        assert -1.0 <= bias <= 0.0, node  # floor: every error in (-1, 0]


@pytest.mark.gcc
@pytest.mark.parametrize(
    "measured",
    [{"signed": True, "word": 16, "integer": 4}, {"signed": True, "word": 24, "integer": 4}],
)
def test_inputs_of_other_formats_mean_the_same_values(measured: dict[str, Any]) -> None:
    """A measured format other than the reference's (finer or coarser LSB): the constant
    inputs and r = y are the same values in both formats, and both implementations agree
    (the C kernel rescales the ADC code as loops.as_reference_code does)."""
    require_tool("cc")
    data = example_dict()
    data["fixed_point"]["measured"] = measured
    fixed = quantize(discretize(design_from(data)))
    ref, meas = fixed.input_formats["reference"], fixed.input_formats["measured"]
    assert ref.frac != meas.frac
    kwargs = {"samples": 3000, "window": 400, "max_period": 50}
    fast = limit_cycles(fixed, **kwargs, implementation="fast")
    assert fast == limit_cycles(fixed, **kwargs, implementation="reference")
    for case in fast["open_loop"][:2]:
        assert case["reference_code"] * ref.lsb == case["measured_code"] * meas.lsb


def test_an_accepted_unstable_inner_loop_has_no_dc_amplification() -> None:
    """gamma_eff > 1 (DF1 with 8 coefficient fraction bits, accepted): the inner loop has
    no DC gain, so amplification and the DC asymptote are null, not inf (which no JSON
    holds), and the report still serializes."""
    data = example_with(nrc_structure="df1")
    data["fixed_point"]["coefficients"] = {"word": 10}
    data["accept"] = {"unstable_inner_loop": True}
    fixed = quantize(discretize(design_from(data)))
    assert fixed.gamma_effective > 1.0
    offset = truncation_offset(fixed, samples=4000, window=500)
    for mode in ("truncate", "round-half-even"):
        assert offset[mode]["gamma_effective"] > 1.0
        assert offset[mode]["amplification"] is None
        assert offset[mode]["command_dc_asymptote_lsb"] is None
    json.loads(to_json(offset))
