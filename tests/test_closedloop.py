"""The closed-loop simulation: the ZOH plant, the per-sample engines, T_yr, Table I metrics."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

import nrcgen
from nrcgen._json import to_json
from nrcgen.controller.program import OUTPUT
from nrcgen.controller.sections import discretize
from nrcgen.errors import NrcgenError
from nrcgen.fixed.design_analysis import analyze_design
from nrcgen.fixed.quantize import FixedDesign, quantize
from nrcgen.lti.plant import plant_ss
from nrcgen.sim import closedloop as cl
from nrcgen.sim.engine import BitTrueStepper, FloatStepper, simulate_bittrue, simulate_float
from tests.conftest import ROOT, design_from, example_dict, example_with
from tests.test_engine import _PlainBitTrue, _PlainFloat

TS = 30e-6


@pytest.fixture(scope="module")
def fixed() -> FixedDesign:
    return quantize(discretize(nrcgen.load_design(ROOT / "examples" / "p621_nrc.yaml")))


def _first_mismatch(got: list, want: list) -> str:
    for i, (a, b) in enumerate(zip(got, want, strict=True)):
        if a != b:
            return f"first mismatch at sample {i}: {a!r} != {b!r}"
    return "equal"


# ---------------------------------------------------------------------------------------
# The plant: exact ZOH discretization with the fractional delay


def _lsim_at_samples(design: nrcgen.Design, u: np.ndarray, fine: int) -> np.ndarray:
    """The continuous plant (no Pade: the delay as a shift of the fine input) by lsim."""
    cont = plant_ss(design.plant.model_copy(update={"delay_s": 0.0}), 0)
    step = design.sample_time_s / fine
    delay = round(design.plant.delay_s / step)
    assert delay * step == pytest.approx(design.plant.delay_s, rel=1e-12, abs=1e-18)
    t = np.arange(u.size * fine) * step
    u_fine = np.concatenate([np.zeros(delay), np.repeat(u, fine)])[: u.size * fine]
    _, y, _ = scipy.signal.lsim((cont.a, cont.b, cont.c, [[0.0]]), u_fine, t, interp=False)
    return y[::fine]


@pytest.mark.parametrize(
    ("delay_s", "what"),
    [
        (142e-6, "4 samples + 0.733 (the example)"),
        (120e-6, "exactly 4 samples, no fraction"),
        (15e-6, "half a sample, no whole part"),
        (0.0, "no delay"),
    ],
)
@pytest.mark.parametrize("signal", ["step", "sine"])
def test_zoh_plant_matches_lsim_on_the_sample_instants(
    delay_s: float, what: str, signal: str
) -> None:
    data = example_dict()
    data["plant"]["delay_s"] = delay_s
    design = design_from(data)
    steps = 500  # 15 ms: the lightly damped modes ring through the whole record
    k = np.arange(steps)
    u = np.ones(steps) if signal == "step" else np.sin(2 * np.pi * 739.0 * k * TS)
    y = cl.simulate_plant(design, u)
    y_ref = _lsim_at_samples(design, u, fine=30)  # 1 us: every delay above is whole steps
    scale = float(np.max(np.abs(y_ref)))
    assert scale > 0.1
    assert np.max(np.abs(y - y_ref)) <= 1e-9 * scale, what


# ---------------------------------------------------------------------------------------
# The per-sample engines equal the batch engines bit for bit


def _variant(name: str) -> FixedDesign:
    overrides: dict[str, dict[str, object]] = {
        "truncate_wrap": {"rounding": "truncate", "overflow": "wrap"},
        "df1": {"nrc_structure": "df1"},
        "round_half_up": {"rounding": "round-half-up"},
    }
    data = example_with(
        "textbook_nrc" if name == "textbook" else "p621_nrc", **overrides.get(name, {})
    )
    if name == "zoh_split":
        data["discretization"] = {"method": "zoh"}
    return quantize(discretize(design_from(data)))


def _open_loop_stimulus(fixed: FixedDesign, n: int = 2400) -> tuple[list[int], list[int]]:
    """Random full-range codes (overflow and saturation events), sines and steps."""
    rng = np.random.default_rng(7)
    out = []
    for name in ("reference", "measured"):
        fmt = fixed.input_formats[name]
        k = np.arange(n // 3)
        sine = np.rint(fmt.raw_max * 0.3 * np.sin(2 * np.pi * k / 37.0))
        steps = np.repeat(rng.integers(fmt.raw_min // 4, fmt.raw_max // 4, n // 30), 10)
        noise = rng.integers(fmt.raw_min, fmt.raw_max + 1, n - sine.size - steps.size)
        out.append([int(v) for v in np.concatenate([sine, steps, noise])])
    return out[0], out[1]


@pytest.mark.parametrize(
    "variant", ["p621", "truncate_wrap", "zoh_split", "df1", "round_half_up", "textbook"]
)
def test_steppers_equal_the_plain_interpreter_on_every_structure(variant: str) -> None:
    """The precompiled steppers (which the batch engines run) against test_engine's plain
    per-term interpreters, on the structures that one does not cover (ZOH split NRC, DF1,
    truncate + wrap, round-half-up): every node's value, the events, floats bit for bit."""
    fixed = _variant(variant)
    reference, measured = _open_loop_stimulus(fixed)
    stepper, plain = BitTrueStepper(fixed), _PlainBitTrue(fixed)
    floats, plain_f = FloatStepper(fixed), _PlainFloat(fixed)
    for k, (r, y) in enumerate(zip(reference, measured, strict=True)):
        stepper.step(r, y)
        now = plain.step(r, y)
        want = [now[name] for name in stepper.names]
        assert stepper.values == want, f"sample {k}: " + _first_mismatch(stepper.values, want)
        floats.step(r, y)
        now_f = plain_f.step(r, y)
        want_f = [now_f[name].hex() for name in floats.names]
        got_f = [v.hex() for v in floats.values]  # signed zeros included
        assert got_f == want_f, f"sample {k}: " + _first_mismatch(got_f, want_f)
    assert stepper.events == plain.events
    assert floats.events[OUTPUT] == plain_f.saturations
    assert sum(stepper.events.values()) > 0  # the full-range noise saturates the command
    batch = simulate_bittrue(fixed, reference, measured)
    assert batch.overflows == {k: v for k, v in stepper.events.items() if v}


def test_steppers_reset_and_refuse_codes_outside_the_formats(fixed: FixedDesign) -> None:
    stepper = BitTrueStepper(fixed)
    first = [stepper.step(1000, -300) for _ in range(50)]
    stepper.reset()
    assert [stepper.step(1000, -300) for _ in range(50)] == first
    with pytest.raises(ValueError, match=r"^measured code 524288 is outside <±20,4>$"):
        stepper.step(0, 1 << 19)
    with pytest.raises(ValueError, match=r"^reference code -524289 is outside <±20,4>$"):
        FloatStepper(fixed).step(-(1 << 19) - 1, 0)


# ---------------------------------------------------------------------------------------
# The closed loop


def test_closed_loop_replays_through_the_batch_engines_and_the_plant(fixed: FixedDesign) -> None:
    """What the loop fed the controller gives the same commands in the batch engine, the
    commands give the same positions in the open-loop plant, and the ADC codes are the
    positions rounded to the measured LSB."""
    ref = cl.reference_signal("chirp:20:1500:1.5", 0.12, TS)
    for engine, batch in (("bittrue", simulate_bittrue), ("float", simulate_float)):
        res = cl.simulate_closed_loop(fixed, ref, engine)
        replay = batch(fixed, res.reference_codes.tolist(), res.measured_codes.tolist())
        if engine == "bittrue":
            got = res.command_codes.tolist()
            assert got == replay.command, _first_mismatch(got, replay.command)
            np.testing.assert_array_equal(res.command, res.command_codes * 2.0**-12)
        else:
            assert res.command_codes is None
            np.testing.assert_array_equal(res.command, replay.command)
        np.testing.assert_array_equal(cl.simulate_plant(fixed.design, res.command), res.position)
        np.testing.assert_array_equal(res.measured_codes, np.rint(res.position * 2.0**16))
        np.testing.assert_array_equal(res.measured, res.measured_codes * 2.0**-16)
        np.testing.assert_array_equal(res.reference_codes, np.rint(ref * 2.0**16))
        np.testing.assert_array_equal(res.time_s, np.arange(ref.size) * TS)
        assert res.events == {}


def test_step_response_settles_and_saturation_is_counted(fixed: FixedDesign) -> None:
    ref = cl.reference_signal("step:1", 0.3, TS)
    finals = {}
    for engine in cl.ENGINES:
        res = cl.simulate_closed_loop(fixed, ref, engine)
        finals[engine] = res.position[-1]
        assert res.events == {}
    # the integrator removes the steady-state error (fixed point: to a fraction of an LSB)
    assert finals["continuous"] == pytest.approx(1.0, abs=1e-9)
    assert finals["float"] == pytest.approx(1.0, abs=1e-6)
    assert finals["bittrue"] == pytest.approx(1.0, abs=2.0**-16)
    # |r| = 7.9 needs u = r/g = 15 > 8: the DAC saturates, the position stops at 8 g
    big = cl.simulate_closed_loop(fixed, np.full(4000, 7.9), "bittrue")
    assert big.events.get("command", 0) > 3000
    assert big.command.max() == pytest.approx(8 - 2.0**-12)
    assert big.position[-1] == pytest.approx(8 * 0.5236, rel=1e-3)
    ideal = cl.simulate_closed_loop(fixed, np.full(100, 7.9), "continuous")
    assert ideal.events["command_out_of_range"] > 0
    over = cl.simulate_closed_loop(fixed, np.full(10, 100.0), "float")
    assert over.events["reference"] == 10
    assert np.all(over.reference == 8 - 2.0**-16)
    with pytest.raises(NrcgenError, match=r"^engine must be one of bittrue, float, continuous"):
        cl.simulate_closed_loop(fixed, ref, "analog")


# ---------------------------------------------------------------------------------------
# The frequency response measured in closed loop against the analytic sampled T_yr


FRF_POINTS_HZ = (50.0, 200.0, 500.0, 800.0)


@pytest.mark.parametrize(
    ("engine", "output", "gain_db", "phase_deg"),
    [
        # float: the only quantization is of the inputs (LSB 1.5e-5 on an amplitude of 1)
        ("float", "position", 1e-3, 1e-2),
        ("bittrue", "measured", 0.05, 0.5),
        # the analog loop against the continuous T_yr with the exact delay
        ("continuous", "position", 2e-3, 2e-2),
    ],
)
def test_measured_frf_matches_the_analytic_loop(
    fixed: FixedDesign, engine: str, output: str, gain_db: float, phase_deg: float
) -> None:
    measured = cl.measured_frf(fixed, engine, FRF_POINTS_HZ, amplitude=1.0, output=output)
    analytic = cl.analytic_t_yr(fixed, FRF_POINTS_HZ, engine)
    # an independent analytic value: C_t G / (1 + G (C_t + C_d)) from the parts
    if engine != "continuous":
        from nrcgen.fixed.quantize import fixed_controller
        from nrcgen.lti.plant import sampled_plant

        w = 2 * np.pi * np.array(FRF_POINTS_HZ)
        g = sampled_plant(fixed.design).system().response(w)
        c_t, c_d = fixed_controller(fixed).response(w)
        np.testing.assert_allclose(analytic, c_t * g / (1 + g * (c_t + c_d)), rtol=1e-12)
    ratio = measured / analytic
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) <= gain_db
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) <= phase_deg


def test_sine_phasor_is_exact_on_a_non_integer_number_of_periods() -> None:
    k = np.arange(1234)
    phasor = 0.7 * np.exp(-1j * 1.1)
    x = np.real(phasor * np.exp(2j * np.pi * 123.4 * k * TS)) + 0.05
    assert cl.sine_phasor(x, TS, 123.4, skip=100) == pytest.approx(phasor, abs=1e-12)


def test_band_exit_interpolates_to_the_edge_it_leaves_through() -> None:
    f = [10.0, 100.0, 1000.0]
    # leaves through -1 dB: 0.5 -> -2 dB, 60 % of the way in log f
    assert cl.band_exit_from_points(f, [0.0, 0.5, -2.0], 1.0) == pytest.approx(100 * 10**0.6)
    # leaves through +1 dB: 0.5 -> 3 dB, 20 % of the way
    assert cl.band_exit_from_points(f, [0.0, 0.5, 3.0], 1.0) == pytest.approx(100 * 10**0.2)
    assert cl.band_exit_from_points(f[::-1], [3.0, 0.5, 0.0], 1.0) == pytest.approx(100 * 10**0.2)
    assert cl.band_exit_from_points(f, [0.0, 0.5, 0.9], 1.0) is None
    assert cl.band_exit_from_points(f, [1.5, 0.5, 0.9], 1.0) == 0.0


def test_measured_bandwidths_match_the_analytic_ones(fixed: FixedDesign) -> None:
    analytic_1 = cl.analytic_bandwidth_hz(fixed, 1.0)
    analytic_3 = cl.analytic_bandwidth_hz(fixed, 3.0)
    # the same numbers as the sampled analysis of the quantized loop (nrcgen analyze)
    assert analytic_1 == pytest.approx(821.126, abs=0.01)
    assert analytic_3 == pytest.approx(856.987, abs=0.01)
    grid = [
        100.0,
        400.0,
        700.0,
        *(e * (1 + d) for e in (analytic_1, analytic_3) for d in (-0.004, 0.004)),
    ]
    result = cl.measured_bandwidths(fixed, ("bittrue",), grid, skip=4000)["bittrue"]
    assert result["bandwidth_1db_hz"] == pytest.approx(analytic_1, abs=0.2)
    assert result["bandwidth_3db_hz"] == pytest.approx(analytic_3, abs=0.2)
    assert result["analytic_1db_hz"] == analytic_1


def test_the_frf_grid_brackets_each_analytic_band_exit(fixed: FixedDesign) -> None:
    """Around each +-1/+-3 dB exit of the analytic loop (those of ``nrcgen analyze``) the
    nearest grid points lie within 0.2 %, inside the band below and outside above; the
    T_yr peak and the crossover of L are measured; every point lies in [1 Hz, 0.45 fs)."""
    analysis = analyze_design(fixed.design)
    dual = analysis.fixed_loops.dual_loop
    loop = cl.analytic_loop(fixed)
    grid = cl.default_frf_grid(fixed, ("float", "bittrue"))
    assert grid[0] >= cl.FRF_EXIT_LOW_HZ and grid[-1] < 0.45 / fixed.design.sample_time_s
    assert np.all(np.diff(grid) > 0)
    for band in (1.0, 3.0):
        edge = getattr(dual, f"bandwidth_{band:g}db_hz")
        assert loop.bandwidths_hz[band] == edge
        below, above = grid[grid < edge][-1], grid[grid > edge][0]
        assert 1 - cl.FRF_EXIT_BRACKET <= below / edge and above / edge <= 1 + cl.FRF_EXIT_BRACKET
        gain = 20 * np.log10(np.abs(cl.analytic_t_yr(fixed, [below, above])))
        assert abs(gain[0]) < band < abs(gain[1])
    crossover = analysis.fixed_loops.outer_loop.crossover_hz
    for wanted in (dual.peak_hz, crossover):
        assert np.min(np.abs(grid - wanted)) < 1e-6


def test_trace_frequencies_are_the_loops_low_band_crossover_and_edge(fixed: FixedDesign) -> None:
    """Paper Fig. 20 style: 1/8 of the +-3 dB bandwidth, the crossover of L and the +-3 dB
    edge of the analytic loop, three significant digits (p621: 107, 280, 857 Hz, the
    paper's 100, 500, 800 Hz for about 850 Hz)."""
    analysis = analyze_design(fixed.design)
    edge = analysis.fixed_loops.dual_loop.bandwidth_3db_hz
    crossover = analysis.fixed_loops.outer_loop.crossover_hz
    assert edge is not None and crossover is not None
    expected = sorted(float(f"{f:.3g}") for f in (edge / 8, crossover, edge))
    assert cl.trace_frequencies(fixed) == expected == [107.0, 280.0, 857.0]


def test_trace_frequencies_of_a_slow_loop_stay_short() -> None:
    """A loop with a +-3 dB bandwidth of 22 Hz: no trace longer than TRACE_PERIODS periods in
    TRACE_MAX_SAMPLES samples (the plot draws every sample); and a loop whose T_yr starts
    outside +-3 dB (no integrator, a low kp) gets 0.4 fs as its edge, below 0.45 fs."""
    data = example_dict("textbook_nrc")
    data["tracking"] = {"kp": 0.02, "wi_hz": 2.0}
    slow = quantize(discretize(design_from(data)))
    ts = slow.design.sample_time_s
    loop = cl.analytic_loop(slow)
    lowest = cl.TRACE_PERIODS / (cl.TRACE_MAX_SAMPLES * ts)
    assert loop.bandwidths_hz[3.0] * cl.TRACE_LOW_FRACTION < lowest / 5  # 22 Hz / 8, 25 Hz
    frequencies = cl.trace_frequencies(slow, loop)
    assert frequencies[0] == pytest.approx(lowest, rel=5e-3)
    assert all(
        round(cl.TRACE_PERIODS / (f * ts)) <= 1.005 * cl.TRACE_MAX_SAMPLES for f in frequencies
    )
    data["tracking"] = {"kp": 0.05}
    data["damping"]["gamma"] = 0.5  # T_yr(0) = kp G_d(0) / (1 + kp G_d(0)), G_d(0) = 2: -21 dB
    flat = quantize(discretize(design_from(data)))
    assert cl.analytic_loop(flat).bandwidths_hz[3.0] == 0.0
    frequencies = cl.trace_frequencies(flat)
    assert frequencies[-1] == float(f"{0.4 / ts:.3g}") and max(frequencies) < 0.45 / ts


# ---------------------------------------------------------------------------------------
# Table I: tracking errors after removing the phase lag (Sec. V-E)


PERIOD = 40  # samples: f = 1/(40 T) = 833.3 Hz, and sin(2 pi i/40) hits its peak at i = 10


@pytest.mark.parametrize("lag_samples", [7.0, 7.3, 6.6])
def test_tracking_errors_of_a_delayed_attenuated_sine(lag_samples: float) -> None:
    """r = A sin(w t_i), y = 0.9 A sin(w (t_i - 7 T)). A lag phi = 360 f (7 +- 0.4) T gives
    t_d = (7 +- 0.4) T, N_d = 7, y*(t_i) = 0.9 A sin(w t_i): e = -0.1 A sin(w t_i), so
    e_max = 0.1 A (at i = 10 mod 40) and, over whole periods, e_rms = 0.1 A/sqrt 2."""
    amplitude, skip, periods = 2.0, 20, 5
    freq = 1.0 / (PERIOD * TS)
    n = skip + PERIOD * periods + 7
    i = np.arange(n)
    r = amplitude * np.sin(2 * np.pi * i / PERIOD)
    y = 0.9 * amplitude * np.sin(2 * np.pi * (i - 7) / PERIOD)
    phase = 360.0 * freq * lag_samples * TS
    out = cl.tracking_errors(r, y, TS, freq, phase, skip)
    assert out["delay_samples"] == 7
    assert out["delay_s"] == pytest.approx(lag_samples * TS)
    assert out["samples"] == PERIOD * periods
    assert out["e_max"] == pytest.approx(0.1 * amplitude, rel=1e-12)
    assert out["e_rms"] == pytest.approx(0.1 * amplitude / math.sqrt(2), rel=1e-12)


def test_tracking_errors_with_a_wrong_shift_and_with_a_lead() -> None:
    amplitude, freq = 1.0, 1.0 / (PERIOD * TS)
    i = np.arange(20 + 4 * PERIOD + 8)
    r = amplitude * np.sin(2 * np.pi * i / PERIOD)
    y = 0.9 * amplitude * np.sin(2 * np.pi * (i - 7) / PERIOD)
    # 7.6 samples of lag round to 8: e_i = 0.9 A sin(2 pi (i + 1)/40) - A sin(2 pi i/40)
    out = cl.tracking_errors(r, y, TS, freq, 360.0 * freq * 7.6 * TS, skip=20)
    expected = amplitude * abs(0.9 * np.exp(2j * np.pi / PERIOD) - 1.0)
    assert out["delay_samples"] == 8
    assert out["e_rms"] == pytest.approx(expected / math.sqrt(2), rel=1e-12)
    assert out["e_max"] <= expected
    # a lead (phi < 0) shifts the other way
    ahead = 0.9 * amplitude * np.sin(2 * np.pi * (i + 3) / PERIOD)
    out = cl.tracking_errors(r, ahead, TS, freq, -360.0 * freq * 3 * TS, skip=0)
    assert out["delay_samples"] == -3
    assert out["samples"] == i.size - 3
    assert out["e_rms"] == pytest.approx(0.1 * amplitude / math.sqrt(2), rel=1e-9)


def test_tracking_table_matches_the_analytic_prediction(fixed: FixedDesign) -> None:
    rows = cl.tracking_table(fixed, frequencies_hz=(20.0, 200.0), min_window_s=0.05)
    for row in rows:
        freq = row["frequency_hz"]
        lag = row["phase_lag_deg_sampled"]
        assert row["delay_samples_sampled"] == round(lag / (360 * freq) / TS)
        predicted = row["e_rms_predicted_sampled"]
        assert row["e_rms_float"] == pytest.approx(predicted, rel=1e-3)
        assert row["e_rms_bittrue"] == pytest.approx(row["e_rms_float"], abs=1e-4)
        for engine in ("float", "bittrue"):
            assert row[f"e_rms_{engine}"] <= row[f"e_max_{engine}"]
            assert row[f"e_max_{engine}"] <= row["e_max_predicted_sampled"] * 1.001 + 1e-4
            assert row[f"events_{engine}"] == {}
    assert rows[1]["phase_lag_deg_sampled"] == pytest.approx(44.19, abs=0.01)


def test_settle_samples_is_the_decay_of_the_slowest_pole(fixed: FixedDesign) -> None:
    k = cl.settle_samples(fixed)
    assert 6000 < k < 7000  # the 10.8 ms mode near 2055 Hz
    radius = math.exp(math.log(cl.SETTLE_DECAY) / k)  # |z| implied by k
    assert radius ** (k - 1) > cl.SETTLE_DECAY * 0.99


# ---------------------------------------------------------------------------------------
# References


def test_reference_kinds() -> None:
    t = np.arange(33333) * TS
    np.testing.assert_array_equal(
        cl.reference_signal("sine:200:1.5", 1.0, TS), 1.5 * np.sin(2 * np.pi * 200 * t)
    )
    np.testing.assert_array_equal(cl.reference_signal("step:-0.5", 0.001, TS), np.full(33, -0.5))
    for method, scipy_method in (("linear", "linear"), ("log", "logarithmic")):
        got = cl.reference_signal(f"chirp:10:1000:2:{method}", 0.5, TS)
        t = np.arange(got.size) * TS
        want = 2 * scipy.signal.chirp(t, 10, 0.5, 1000, method=scipy_method, phi=-90)
        np.testing.assert_allclose(got, want, atol=1e-9)
    assert np.array_equal(
        cl.reference_signal("chirp:0:100:1", 0.1, TS),
        cl.reference_signal("chirp:0:100:1:linear", 0.1, TS),
    )


def test_reference_file(tmp_path: Path) -> None:
    path = tmp_path / "ref.txt"
    path.write_text("# a scan\n0.5\n\n1.25  # peak\n-3e-1\n")
    np.testing.assert_array_equal(cl.reference_signal(f"file:{path}", None, TS), [0.5, 1.25, -0.3])
    np.testing.assert_array_equal(cl.reference_signal(f"file:{path}", 2 * TS, TS), [0.5, 1.25])
    with pytest.raises(NrcgenError, match=r"holds 3 values, 4 needed for duration_s 0\.00012"):
        cl.reference_signal(f"file:{path}", 4 * TS, TS)
    path.write_text("0.5\n1 2\n")
    with pytest.raises(NrcgenError, match=r": line 2: expected one number, not '1 2'$"):
        cl.reference_signal(f"file:{path}", None, TS)
    path.write_text("0.5\nnan\n")
    with pytest.raises(NrcgenError, match=r": line 2: values must be finite, not 'nan'$"):
        cl.reference_signal(f"file:{path}", None, TS)
    with pytest.raises(NrcgenError, match=r"^reference 'file:.*missing\.txt': cannot read "):
        cl.reference_signal(f"file:{tmp_path / 'missing.txt'}", None, TS)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("square:1", r"unknown kind 'square'; valid kinds: chirp, file, sine, step"),
        ("", r"unknown kind ''; valid kinds: chirp, file, sine, step"),
        ("sine:10", r"expected sine:FREQ_HZ:AMPLITUDE \(3 fields\), not 2"),
        ("step:1:2", r"expected step:AMPLITUDE \(2 fields\), not 3"),
        (
            "chirp:1:2",
            r"expected chirp:F0_HZ:F1_HZ:AMPLITUDE\[:linear\|log\] \(4 or 5 fields\), not 3",
        ),
        ("sine:abc:1", r"FREQ_HZ must be a number, not 'abc'"),
        ("sine:10:inf", r"AMPLITUDE must be finite, not 'inf'"),
        ("step:", r"AMPLITUDE must be a number, not ''"),
        ("sine:0:1", r"FREQ_HZ must be in \(0, 16666\.7\) Hz \(below Nyquist\), not 0"),
        ("sine:20000:1", r"FREQ_HZ must be in \(0, 16666\.7\) Hz \(below Nyquist\), not 20000"),
        ("chirp:10:17000:1", r"F1_HZ must be in \[0, 16666\.7\) Hz \(below Nyquist\), not 17000"),
        ("chirp:0:100:1:log", r"F0_HZ must be in \(0, 16666\.7\) Hz \(below Nyquist\), not 0"),
        ("chirp:1:100:1:cubic", r"the chirp method must be 'linear' or 'log', not 'cubic'"),
        ("file:", r"expected file:PATH, not an empty path"),
    ],
)
def test_bad_reference_specs(spec: str, message: str) -> None:
    with pytest.raises(NrcgenError) as info:
        cl.reference_signal(spec, 0.1, TS)
    text = str(info.value)
    assert "\n" not in text
    assert re.fullmatch(re.escape(f"reference {spec!r}: ") + message, text), text


def test_bad_reference_durations() -> None:
    with pytest.raises(NrcgenError, match=r"^reference 'step:1': duration_s must be > 0, not -1$"):
        cl.reference_signal("step:1", -1, TS)
    with pytest.raises(NrcgenError, match=r"^reference 'step:1': a step reference needs a dur"):
        cl.reference_signal("step:1", None, TS)
    with pytest.raises(NrcgenError, match=r"shorter than one sample"):
        cl.reference_signal("step:1", 1e-6, TS)


def test_cubic_convolution_is_exact_for_quadratics_and_loses_fourth_order_gain() -> None:
    """catmull_rom_weights: the docstring's claims, computed."""
    taps = np.arange(-1, 3)
    for t in (0.0, 0.25, 0.37, 0.5, 0.99):
        weights = np.array(cl.catmull_rom_weights(t))
        for degree in range(3):
            assert float(weights @ taps.astype(float) ** degree) == pytest.approx(
                t**degree, abs=1e-15
            )
    cubic = np.array(cl.catmull_rom_weights(0.37)) @ taps.astype(float) ** 3
    assert abs(cubic - 0.37**3) > 1e-3  # not exact for cubics

    def worst_gain_db(frequency_hz: float, sample_time_s: float = 30e-6) -> float:
        w_t = 2.0 * math.pi * frequency_hz * sample_time_s
        gains = [
            abs(np.array(cl.catmull_rom_weights(t)) @ np.exp(1j * w_t * (taps - t)))
            for t in np.linspace(0.0, 1.0, 201)[:-1]
        ]
        return max(abs(20.0 * math.log10(g)) for g in gains)

    assert worst_gain_db(800.0) < 1.1e-4
    assert worst_gain_db(800.0) / worst_gain_db(400.0) == pytest.approx(16.0, rel=0.05)


def test_a_sine_below_one_adc_code_measures_no_gain_and_still_reports() -> None:
    """A reference far below the measured LSB (1/16 here): the ADC code never moves, the
    measured gain is exactly 0 (-inf dB). It counts as outside every band and is null in
    the report (no warning, and the JSON holds it), never inf."""
    data = example_dict()
    data["fixed_point"]["measured"] = {"signed": True, "word": 9, "integer": 5}
    fixed = quantize(discretize(design_from(data)))
    assert float(fixed.input_formats["measured"].lsb) == 1 / 16
    grid = [20.0, 100.0, 400.0]
    result = cl.measured_bandwidths(fixed, ("bittrue",), grid, amplitude=0.005, skip=200)
    row = result["bittrue"]
    assert row["gain_db"] == [None, None, None] and row["phase_deg"] == [None, None, None]
    assert row["peak_db"] is None
    assert row["bandwidth_1db_hz"] == 0.0 and row["bandwidth_3db_hz"] == 0.0
    json.loads(to_json(result))
    # a sine that moves the code measures a finite gain at every point
    moving = cl.measured_bandwidths(fixed, ("bittrue",), grid, amplitude=2.0, skip=200)
    assert all(v is not None for v in moving["bittrue"]["gain_db"])
