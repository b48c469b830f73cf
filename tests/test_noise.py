"""Sensor noise and a process disturbance in the closed loop (issue 16, item 6): the
statistics of the simulated loop against the sampled loop's transfer functions, seeded
reproducibility, the C kernels equal to their Python reference with noise, designs without
``noise:`` unchanged, and one-line refusals of bad values."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from nrcgen.analysis.systems import sampled_systems
from nrcgen.build import analyze
from nrcgen.cli import main
from nrcgen.controller.sections import discretize
from nrcgen.design.schema import Design, Noise
from nrcgen.errors import DesignError, NrcgenError
from nrcgen.fixed.quantize import FixedDesign, fixed_controller, quantize
from nrcgen.lti.system import LTI
from nrcgen.sim import loops, native
from nrcgen.sim.closedloop import Engine, simulate_closed_loop, tracking_table
from nrcgen.sim.noise import noise_samples
from tests.conftest import ROOT, design_from, example_dict, first_difference, run_nrcgen

#: Samples of the statistical runs after the transient (SKIP samples: the slowest pole of
#: p621's sampled loop, |z| = 0.99723, decays by e^-55 over them).
N = 200_000
SKIP = 20_000
#: Impulse response length: the slowest pole is at 1e-24 of its start by then.
IMPULSE = 20_000
#: Sensor noise rms (measured units) and disturbance rms (command units) of the statistical
#: runs: the ADC LSB 2^-16 is 1/65 of the sensor rms, so its rounding (variance LSB^2/12,
#: entering where the sensor noise does) adds 2e-5 relative to the sensor noise's variance
#: and far less to the disturbance's response: both well inside the tolerances below.
SENSOR_RMS = 1e-3
DISTURBANCE_RMS = 1e-2


def _noisy(noise: dict[str, Any], name: str = "p621_nrc") -> Design:
    data = example_dict(name)
    data["noise"] = noise
    return design_from(data)


def _fixed(design: Design) -> FixedDesign:
    return quantize(discretize(design))


def _impulse(system: LTI, samples: int) -> np.ndarray:
    """h[0] = D, h[k] = C A^(k-1) B: the impulse response of a SISO sampled system."""
    a = np.asarray(system.a, dtype=float)
    b = np.asarray(system.b, dtype=float).reshape(-1)
    c = np.asarray(system.c, dtype=float).reshape(-1)
    h = np.empty(samples)
    h[0] = float(system.d)
    x = b
    for k in range(1, samples):
        h[k] = c @ x
        x = a @ x
    return h


def _check_white_input_response(
    noise_in: np.ndarray, output: np.ndarray, h: np.ndarray, rms: float, what: str
) -> None:
    """``output`` = h * ``noise_in`` (white, variance rms^2) in steady state, on N samples:

    * the variance: E[y^2] = rms^2 sum h^2 (the H2 norm squared). The estimate's relative
      standard deviation for a Gaussian process is sqrt(2/N sum_k rho(k)^2) (rho: the
      autocorrelation of y, sum over all lags, from h); tolerance 5 of them;
    * the cross-correlation E[y_k n_(k-j)] = rms^2 h[j] at lags 0..59 (this catches a
      sample's shift of where the noise enters, which the variance does not see): the
      estimate's standard deviation is at most sqrt(2/N) rms sigma_y (Isserlis' theorem);
      tolerance 5 of them.
    """
    y = output[SKIP:]
    n_samples = y.size
    predicted = rms**2 * float(np.sum(h * h))
    spectrum = np.fft.rfft(h, 2 * h.size)
    r = np.fft.irfft(spectrum * np.conj(spectrum))[: h.size]  # sum_i h[i] h[i + k]
    rho = r / r[0]
    relative_std = math.sqrt(2.0 / n_samples * (2.0 * np.sum(rho * rho) - 1.0))
    measured = float(np.mean(y * y))
    assert abs(measured / predicted - 1.0) < 5.0 * relative_std, (
        f"{what}: variance {measured:.6g}, H2 prediction {predicted:.6g} "
        f"(tolerance {5.0 * relative_std:.3%})"
    )
    lags = 60
    cross = np.array([np.mean(y * noise_in[SKIP - j : SKIP - j + n_samples]) for j in range(lags)])
    std = math.sqrt(2.0 / n_samples) * rms * math.sqrt(measured)
    worst = int(np.argmax(np.abs(cross - rms**2 * h[:lags])))
    assert abs(cross[worst] - rms**2 * h[worst]) < 5.0 * std, (
        f"{what}: cross-correlation at lag {worst}: {cross[worst]:.6g}, "
        f"rms^2 h = {rms**2 * h[worst]:.6g} (tolerance {5.0 * std:.3g})"
    )
    assert np.max(np.abs(rms**2 * h[:lags])) > 50.0 * std  # the test resolves h


def test_sensor_noise_against_the_sampled_loop() -> None:
    """r = 0, sensor noise only, the float engine (the quantized coefficients, no node
    rounding): the position is (S_yn - 1) n and the measured signal (the tracking error
    the table reads) S_yn n, with S_yn = 1/(1 + G (C_t + C_d)) of the sampled loop
    (nrcgen.analysis.systems: the state-space loop algebra, not the simulation's code)."""
    design = _noisy({"sensor_rms": SENSOR_RMS, "seed": 11})
    fixed = _fixed(design)
    result = simulate_closed_loop(fixed, np.zeros(N + SKIP), "float", noise=design.noise)
    assert result.events == {}  # linear: nothing saturated
    assert result.noise.disturbance is None and result.noise.sensor is not None
    sensor = result.noise.sensor
    s_yn = sampled_systems(fixed.design, fixed_controller(fixed))["S_yn"]
    to_position = s_yn.parallel(LTI.gain(-1.0, s_yn.dt))
    _check_white_input_response(
        sensor, result.position, _impulse(to_position, IMPULSE), SENSOR_RMS, "position"
    )
    _check_white_input_response(
        sensor, result.measured, _impulse(s_yn, IMPULSE), SENSOR_RMS, "measured"
    )


def test_disturbance_against_the_sampled_loop() -> None:
    """r = 0, a disturbance at the plant input only: the position is G/(1 + G (C_t + C_d)) d
    (python-control's feedback of the loop systems converted by LTI.to_control)."""
    control = pytest.importorskip("control")
    design = _noisy({"disturbance_rms": DISTURBANCE_RMS, "seed": 12})
    fixed = _fixed(design)
    result = simulate_closed_loop(fixed, np.zeros(N + SKIP), "float", noise=design.noise)
    assert result.events == {}
    assert result.noise.sensor is None and result.noise.disturbance is not None
    controller = fixed_controller(fixed)
    systems = sampled_systems(fixed.design, controller)
    c_total = systems["C_t"].to_control() + systems["C_d"].to_control()
    ps = control.feedback(systems["G"].to_control(), c_total)
    _check_white_input_response(
        result.noise.disturbance,
        result.position,
        _impulse(LTI.from_control(ps), IMPULSE),
        DISTURBANCE_RMS,
        "position",
    )


def test_a_density_is_an_rms_over_half_the_sample_rate() -> None:
    t = 30e-6
    noise = Noise(sensor_density_per_sqrt_hz=2e-5, disturbance_density_per_sqrt_hz=3e-4)
    assert noise.sensor_rms_at(t) == pytest.approx(2e-5 * math.sqrt(1.0 / (2.0 * t)), rel=1e-15)
    assert noise.disturbance_rms_at(t) == pytest.approx(3e-4 * math.sqrt(0.5 / t), rel=1e-15)
    drawn = noise_samples(noise, 50_000, t)
    assert drawn.sensor is not None and drawn.disturbance is not None
    assert np.std(drawn.sensor) == pytest.approx(noise.sensor_rms_at(t), rel=0.02)
    # the generators are documented: default_rng([seed, 0]) and default_rng([seed, 1])
    expected = noise.disturbance_rms_at(t) * np.random.default_rng([0, 1]).standard_normal(50_000)
    assert np.array_equal(drawn.disturbance, expected)


def test_seeded_runs_are_bit_identical_and_seeds_differ() -> None:
    reference = 0.5 * np.sin(2.0 * np.pi * 200.0 * np.arange(3000) * 30e-6)
    runs = {}
    for seed in (3, 3, 4):
        design = _noisy({"sensor_rms": 2e-3, "disturbance_rms": 1e-3, "seed": seed})
        result = simulate_closed_loop(_fixed(design), reference, "bittrue", noise=design.noise)
        runs.setdefault(seed, []).append(result)
    first, again = runs[3]
    for name in ("position", "measured", "command"):
        assert np.array_equal(getattr(first, name), getattr(again, name)), name
    other = runs[4][0]
    assert not np.array_equal(first.measured, other.measured)
    assert not np.array_equal(first.position, other.position)
    # the sensor noise of a seed does not depend on whether a disturbance is declared
    alone = noise_samples(Noise(sensor_rms=2e-3, seed=3), 3000, 30e-6)
    assert alone.sensor is not None and np.array_equal(alone.sensor, first.noise.sensor)


@pytest.mark.parametrize("engine", ["bittrue", "float"])
@pytest.mark.parametrize(
    "levels",
    [
        {"sensor_rms": 3e-3},
        {"disturbance_rms": 5e-3},
        {"sensor_rms": 3e-3, "disturbance_rms": 5e-3},
        {"sensor_rms": 5.0},  # saturates the ADC (<+-20,4>: +-8) now and then
    ],
)
def test_fast_loops_equal_the_reference_with_noise(
    engine: Engine, levels: dict[str, float]
) -> None:
    """The C loop kernels add the same doubles as the Python loops: every position, code and
    command equal, and the ADC saturations counted alike."""
    if not native.fast_possible(_fixed(_noisy({}))):
        pytest.skip("no C compiler: only the reference loop runs")
    design = _noisy({**levels, "seed": 7})
    fixed = _fixed(design)
    reference = 0.4 * np.sin(2.0 * np.pi * 300.0 * np.arange(2500) * 30e-6)
    fast = simulate_closed_loop(fixed, reference, engine, implementation="fast", noise=design.noise)
    slow = simulate_closed_loop(
        fixed,
        reference,
        engine,
        implementation="reference",
        noise=design.noise,
    )
    for name in ("position", "measured", "command"):
        problem = first_difference(name, getattr(fast, name), getattr(slow, name), ("fast", "ref"))
        assert problem is None, problem
    assert fast.events == slow.events
    if levels.get("sensor_rms") == 5.0:
        assert fast.events.get("adc", 0) > 0


def test_direct_float_kernel_with_noise_equals_its_reference() -> None:
    """The float loop without ADC (the controller reads y + n itself) in C and Python."""
    fixed = _fixed(_noisy({}))
    if not native.fast_possible(fixed):
        pytest.skip("no C compiler: only the reference loop runs")
    drawn = noise_samples(Noise(sensor_rms=1e-3, disturbance_rms=1e-3, seed=2), 2000, 30e-6)
    codes = np.zeros(2000, dtype=np.int64)
    args: dict[str, Any] = {
        "direct": True,
        "sensor": drawn.sensor,
        "disturbance": drawn.disturbance,
    }
    fast = native.kernel_float_loop(fixed, codes, **args)
    slow = loops.reference_float_loop(fixed, codes, **args)
    assert np.array_equal(fast.position, slow.position)
    assert np.array_equal(fast.command, slow.command)


def test_zero_noise_is_no_noise() -> None:
    """A zero array changes no double (y + 0.0 == y), and declared zero levels draw none."""
    fixed = _fixed(_noisy({}))
    codes = np.zeros(1500, dtype=np.int64)
    codes[100:] = 4096
    plain = loops.reference_bittrue_loop(fixed, codes, observe=False)
    zeros = loops.reference_bittrue_loop(
        fixed, codes, observe=False, sensor=np.zeros(1500), disturbance=np.zeros(1500)
    )
    assert np.array_equal(plain.position, zeros.position)
    assert np.array_equal(plain.command, zeros.command)
    assert not noise_samples(Noise(sensor_rms=0.0, disturbance_rms=0.0), 10, 30e-6).any


def test_noise_arrays_are_checked() -> None:
    fixed = _fixed(_noisy({}))
    codes = np.zeros(10, dtype=np.int64)
    with pytest.raises(ValueError, match="^sensor must have one value per sample$"):
        loops.reference_float_loop(fixed, codes, sensor=np.zeros(9))
    with pytest.raises(ValueError, match="^disturbance must be finite$"):
        loops.reference_bittrue_loop(fixed, codes, disturbance=np.full(10, np.nan))
    with pytest.raises(NrcgenError, match="^noise: the continuous engine has no noise model"):
        design = _noisy({"sensor_rms": 1e-3})
        simulate_closed_loop(_fixed(design), np.zeros(10), "continuous", noise=design.noise)


def test_designs_without_noise_are_unchanged() -> None:
    """p621 without ``noise:``: Table I's rows are the committed build's (generated/,
    report.json's closed_loop.tracking_table) key for key and value for value, and a
    design with the section but no level gives the same runs bit for bit."""
    design = design_from(example_dict())
    assert not design.noise.declared
    fixed = analyze(design).loop_fixed
    frequencies = [100.0, 500.0]
    rows = tracking_table(fixed, frequencies, noise=design.noise)
    report = json.loads((ROOT / "generated" / "p621_nrc" / "report" / "report.json").read_text())
    committed = [
        r for r in report["closed_loop"]["tracking_table"] if r["frequency_hz"] in frequencies
    ]
    assert len(committed) == len(rows)
    for row, old in zip(rows, committed, strict=True):
        assert sorted(row) == sorted(old)
        for key, value in row.items():
            if isinstance(value, float):
                assert value == pytest.approx(old[key], rel=1e-9, abs=1e-300), key
            else:
                assert value == old[key], key
    quiet = _noisy({"seed": 99})
    assert not quiet.noise.declared
    reference = 0.3 * np.sin(2.0 * np.pi * 100.0 * np.arange(2000) * 30e-6)
    engines: tuple[Engine, ...] = ("bittrue", "float")
    for engine in engines:
        base = simulate_closed_loop(_fixed(design), reference, engine)
        same = simulate_closed_loop(_fixed(quiet), reference, engine, noise=quiet.noise)
        assert np.array_equal(base.command, same.command)
        assert np.array_equal(base.position, same.position)


def test_table_one_with_noise_has_both() -> None:
    """With noise: the noise-free figures stay as without it, the *_noise figures sit on a
    floor (at 10 Hz the error is mostly noise: e_rms/e_max falls well below 1/sqrt 2)."""
    design = _noisy({"sensor_rms": 2e-3, "seed": 1})
    fixed = _fixed(design)
    with_noise = tracking_table(fixed, [10.0], noise=design.noise)[0]
    without = tracking_table(fixed, [10.0])[0]
    for engine in ("float", "bittrue"):
        assert with_noise[f"e_max_{engine}"] == without[f"e_max_{engine}"]
        assert with_noise[f"e_rms_{engine}"] == without[f"e_rms_{engine}"]
        ratio = with_noise[f"rms_over_max_{engine}"]
        assert ratio == with_noise[f"e_rms_{engine}"] / with_noise[f"e_max_{engine}"]
        noisy = with_noise[f"rms_over_max_{engine}_noise"]
        assert isinstance(noisy, float) and noisy < 0.6
        assert with_noise[f"e_rms_{engine}_noise"] > with_noise[f"e_rms_{engine}"]
    assert not any(key.endswith("_noise") or "over_max" in key for key in without)


@pytest.mark.parametrize(
    ("noise", "message"),
    [
        ({"sensor_rms": -1.0}, r"noise\.sensor_rms: must be >= 0, not -1\.0"),
        (
            {"disturbance_density_per_sqrt_hz": ".inf"},
            r"noise\.disturbance_density_per_sqrt_hz: must be a finite number",
        ),
        (
            {"sensor_rms": 1e-3, "sensor_density_per_sqrt_hz": 1e-6},
            r"noise\.sensor_density_per_sqrt_hz: give at most one of noise\.sensor_rms and",
        ),
        (
            {"disturbance_rms": 1e-3, "disturbance_density_per_sqrt_hz": 1e-6},
            r"noise\.disturbance_density_per_sqrt_hz: give at most one of",
        ),
        ({"seed": -1}, r"noise\.seed: must be in \[0, 2\*\*63\), not -1"),
        ({"seed": 2**63}, r"noise\.seed: must be in \[0, 2\*\*63\)"),
        ({"seed": 1.5}, r"noise\.seed: must be an integer, not 1\.5"),
        ({"sensor": 1e-3}, r"noise\.sensor: unknown key 'sensor'; valid keys: "),
    ],
)
def test_bad_noise_is_refused_in_one_line(
    noise: dict[str, Any], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = example_dict()
    data["noise"] = {k: (float("inf") if v == ".inf" else v) for k, v in noise.items()}
    with pytest.raises(DesignError, match=f"^test.yaml: {message}"):
        design_from(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out.txt"
    argv = ["simulate", str(path), "--closed-loop", "--reference", "step:0.1"]
    assert main([*argv, "--duration", "0.001", "--output", str(out)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and captured.out == ""
    assert lines[0].startswith(f"nrcgen: error: {path}: noise.")
    assert not out.exists()


def test_simulate_applies_the_noise_and_no_noise_leaves_it_out(tmp_path: Path) -> None:
    """``nrcgen simulate --closed-loop``: the output file is the API's run with the design's
    noise; ``--no-noise`` gives the noise-free run; the summary says which."""
    data = example_dict()
    data["noise"] = {"sensor_rms": 1e-3, "disturbance_rms": 2e-3, "seed": 5}
    path = tmp_path / "noisy.yaml"
    path.write_text(yaml.safe_dump(data))
    design = design_from(data)
    fixed = _fixed(design)
    reference = np.full(400, 0.25)
    expected = {
        "noise": simulate_closed_loop(fixed, reference, "float", noise=design.noise),
        "plain": simulate_closed_loop(fixed, reference, "float"),
    }
    args = ["simulate", str(path), "--closed-loop", "--engine", "float"]
    args += ["--reference", "step:0.25", "--duration", f"{400 * 30e-6!r}"]
    for kind, extra in (("noise", []), ("plain", ["--no-noise"])):
        out = tmp_path / f"{kind}.txt"
        ran = run_nrcgen(*args, *extra, "--output", str(out), cwd=tmp_path)
        assert ran.returncode == 0, ran.stderr
        columns = np.loadtxt(out)
        assert columns.shape == (400, 5)
        result = expected[kind]
        for index, name in enumerate(("time_s", "reference", "measured", "position", "command")):
            assert np.array_equal(columns[:, index], getattr(result, name)), (kind, name)
        summary = ran.stderr.strip().splitlines()[-1]
        if kind == "noise":
            assert summary.endswith("noise: sensor rms 0.001, disturbance rms 0.002, seed 5")
        else:
            assert summary.endswith("noise-free (--no-noise)")


def test_a_build_reports_both_tables(tmp_path: Path) -> None:
    """The report of a design with noise: report.json's closed_loop.noise and the *_noise
    columns, report.md's wider table, report.html's note; the figures are the table's."""
    data = example_dict("textbook_nrc")
    data["noise"] = {"sensor_density_per_sqrt_hz": 1e-5, "seed": 8}
    design = design_from(data)
    from nrcgen.build import build_files

    files = build_files(design)
    report = json.loads(files["report/report.json"])
    section = report["closed_loop"]
    ts = design.sample_time_s
    assert section["noise"] == {
        "sensor_rms": pytest.approx(1e-5 * math.sqrt(0.5 / ts), rel=1e-9),
        "disturbance_rms": 0.0,
        "seed": 8,
    }
    fixed = analyze(design).loop_fixed
    row = section["tracking_table"][0]
    again = tracking_table(fixed, [row["frequency_hz"]], noise=design.noise)[0]
    for key in ("e_max_bittrue_noise", "e_rms_float_noise", "rms_over_max_bittrue_noise"):
        assert row[key] == pytest.approx(again[key], rel=1e-9), key
    md = files["report/report.md"]
    assert "| e_max fixed, noise | e_rms fixed, noise | e_rms/e_max fixed, noise |" in md
    assert "seed 8)" in md
    html = files["report/report.html"]
    assert 'id="tracking-noise"' in html and "<th>e_max_bittrue_noise</th>" in html
