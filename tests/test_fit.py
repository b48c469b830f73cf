"""nrcgen.design.fit and ``nrcgen fit``: the modal plant fitted to a measured response,
checked against the plants the data were made from (plant_response, the schema's
formula), and the shipped example FRF."""

from __future__ import annotations

import hashlib
import math
import runpy
from pathlib import Path

import numpy as np
import pytest
import yaml

from nrcgen.design import load_design, parse_design
from nrcgen.design.fit import data_scatter, fit_plant
from nrcgen.design.frf import read_frf
from nrcgen.design.schema import Mode, Plant
from nrcgen.errors import DesignError
from nrcgen.lti.plant import plant_response
from tests.conftest import ROOT, run_nrcgen

FREQ_HZ = np.geomspace(1.0, 20000.0, 2000)
P621 = load_design(ROOT / "examples" / "p621_nrc.yaml").plant


def _random_plant(rng: np.random.Generator) -> Plant:
    """2-4 modes 300 Hz .. ~10 kHz, at least 30 % apart, zeta 0.005-0.05 (log-uniform),
    weights 0.03-0.3 of either sign; actuator 1-4 f_1; delay 20-200 us."""
    count = int(rng.integers(2, 5))
    freq = [float(rng.uniform(300.0, 1500.0))]
    for _ in range(count - 1):
        freq.append(freq[-1] * float(rng.uniform(1.3, 2.2)))
    zeta = np.exp(rng.uniform(math.log(0.005), math.log(0.05), count))
    weights = [1.0] + [
        float(rng.choice([-1.0, 1.0]) * math.exp(rng.uniform(math.log(0.03), math.log(0.3))))
        for _ in range(count - 1)
    ]
    return Plant(
        gain=float(rng.uniform(0.2, 5.0)),
        modes=tuple(
            Mode(freq_hz=f, zeta=float(z), weight=w)
            for f, z, w in zip(freq, zeta, weights, strict=True)
        ),
        actuator_hz=freq[0] * float(rng.uniform(1.0, 4.0)),
        delay_s=float(rng.uniform(20e-6, 200e-6)),
    )


def _noisy(plant: Plant, rng: np.random.Generator, level: float = 0.005) -> np.ndarray:
    response = plant_response(plant, 2.0 * np.pi * FREQ_HZ)
    noise = (1.0 + level * rng.standard_normal(len(FREQ_HZ))) * np.exp(
        1j * np.radians(0.3) * rng.standard_normal(len(FREQ_HZ))
    )
    return response * noise


def _assert_modes(fitted: Plant, true: Plant, freq_tol: float, zeta_tol: float) -> None:
    assert len(fitted.modes) == len(true.modes), (fitted, true)
    pairs = zip(
        sorted(fitted.modes, key=lambda m: m.freq_hz),
        sorted(true.modes, key=lambda m: m.freq_hz),
        strict=True,
    )
    for got, want in pairs:
        assert got.freq_hz == pytest.approx(want.freq_hz, rel=freq_tol)
        assert got.zeta == pytest.approx(want.zeta, rel=zeta_tol)
    # the dominant (first) mode is the true first mode
    assert fitted.modes[0].freq_hz == pytest.approx(true.modes[0].freq_hz, rel=freq_tol)


# Seeds of the random family above; 2 of the first 60 (33, 50) end in a local minimum (a
# wrong actuator corner), a limitation stated in docs/measured-plant.md.
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 7, 16, 28])
def test_noisy_random_plants_recovered(seed: int) -> None:
    rng = np.random.default_rng(seed)
    true = _random_plant(rng)
    fit = fit_plant(FREQ_HZ, _noisy(true, rng))
    _assert_modes(fit.plant, true, 0.005, 0.15)
    assert fit.modes_chosen == len(true.modes)
    assert fit.plant.gain == pytest.approx(true.gain, rel=2e-3)
    assert fit.plant.delay_s == pytest.approx(true.delay_s, rel=2e-3)
    assert fit.plant.actuator_hz == pytest.approx(true.actuator_hz, rel=1e-2)
    everything = fit.bands[-1]
    assert everything.name == "all" and everything.points == len(FREQ_HZ)
    # the noise is 0.5 % + 0.3 deg rms: the fit's error is at that level, no more
    assert 0.004 < everything.rms_relative < 0.01


@pytest.mark.parametrize("seed", [4, 5])
def test_noise_free_data_recovered_exactly(seed: int) -> None:
    true = _random_plant(np.random.default_rng(seed))
    response = plant_response(true, 2.0 * np.pi * FREQ_HZ)
    fit = fit_plant(FREQ_HZ, response)
    _assert_modes(fit.plant, true, 1e-6, 1e-6)
    assert fit.plant.gain == pytest.approx(true.gain, rel=1e-6)
    assert fit.plant.delay_s == pytest.approx(true.delay_s, rel=1e-6)
    assert fit.plant.actuator_hz == pytest.approx(true.actuator_hz, rel=1e-6)
    got = plant_response(fit.plant, 2.0 * np.pi * FREQ_HZ)
    assert np.max(np.abs(got / response - 1.0)) < 1e-6
    assert fit.bands[-1].max_relative < 1e-6


def test_mode_count_of_a_four_mode_plant() -> None:
    rng = np.random.default_rng(11)
    fit = fit_plant(FREQ_HZ, _noisy(P621, rng))
    assert fit.modes_chosen == 4
    assert "4 peaks" in fit.mode_count_reason
    assert "one more mode" in fit.mode_count_reason  # a fifth was tried and refused
    _assert_modes(fit.plant, P621, 0.005, 0.15)
    # a given count is the count
    three = fit_plant(FREQ_HZ, _noisy(P621, rng), modes=3)
    assert three.modes_chosen == 3 and three.mode_count_reason == "given (3)"
    assert three.cost > fit.cost


def test_gain_held_and_no_delay_no_actuator() -> None:
    plant = Plant(gain=2.0, modes=(Mode(freq_hz=800.0, zeta=0.02),))
    response = plant_response(plant, 2.0 * np.pi * FREQ_HZ)
    fit = fit_plant(FREQ_HZ, response * 1.001, gain=2.0, delay=False, actuator=False)
    assert fit.plant.gain == 2.0 or fit.plant.gain == pytest.approx(2.0, rel=1e-12)
    assert fit.plant.delay_s == 0.0 and fit.plant.actuator_hz is None
    assert fit.plant.modes[0].freq_hz == pytest.approx(800.0, rel=1e-4)


@pytest.mark.parametrize(
    ("freq", "response", "message"),
    [
        (FREQ_HZ[:10], np.ones(10, complex), r"^fit: needs at least 20 points, not 10$"),
        (FREQ_HZ, np.full(2000, np.nan + 0j), r"^fit: .* must be finite"),
        (FREQ_HZ[::-1], np.ones(2000, complex), r"^fit: frequencies must be > 0 and strictly"),
        (FREQ_HZ, np.zeros(2000, complex), r"^fit: the response must be nonzero"),
    ],
)
def test_bad_input_is_one_line(freq: np.ndarray, response: np.ndarray, message: str) -> None:
    with pytest.raises(DesignError, match=message):
        fit_plant(freq, response)


def test_the_shipped_csv_is_what_the_script_makes(tmp_path: Path) -> None:
    script = runpy.run_path(str(ROOT / "examples" / "p621_frf_generate.py"))
    script["main"](["x", str(tmp_path / "p621_frf.csv")])
    assert (tmp_path / "p621_frf.csv").read_bytes() == (
        ROOT / "examples" / "p621_frf.csv"
    ).read_bytes()


def test_fit_of_the_shipped_csv_recovers_p621() -> None:
    points = read_frf(ROOT / "examples" / "p621_frf.csv")
    assert len(points.freq_hz) == 2000
    fit = fit_plant(np.asarray(points.freq_hz), points.response)
    _assert_modes(fit.plant, P621, 0.005, 0.15)
    assert fit.plant.gain == pytest.approx(P621.gain, rel=2e-3)
    assert fit.plant.delay_s == pytest.approx(P621.delay_s, rel=2e-3)


def test_reader_refuses_nan(tmp_path: Path) -> None:
    rows = "".join(f"{f},1.0,0.0\n" for f in range(1, 30)).replace("5,1.0", "5,nan")
    (tmp_path / "bad.csv").write_text("freq_hz,re,im\n" + rows)
    with pytest.raises(DesignError, match=r"bad\.csv"):
        read_frf(tmp_path / "bad.csv")


def test_cli_writes_a_plant_block_that_loads(tmp_path: Path) -> None:
    out = tmp_path / "plant.yaml"
    result = run_nrcgen(
        "fit", str(ROOT / "examples" / "p621_frf.csv"), "-o", str(out), cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr
    text = out.read_text()
    assert text.startswith("# written by nrcgen fit")
    assert result.stdout == text
    block = yaml.safe_load(text)["plant"]
    assert (tmp_path / block["frf"]).resolve() == (ROOT / "examples" / "p621_frf.csv").resolve()
    model = Plant.model_validate({k: v for k, v in block.items() if k != "frf"}, strict=False)
    _assert_modes(model, P621, 0.005, 0.15)
    # the block in a design file (the example's, plant replaced) loads, frf and all
    design = yaml.safe_load((ROOT / "examples" / "p621_nrc.yaml").read_text())
    design["plant"] = block
    (tmp_path / "design.yaml").write_text(yaml.safe_dump(design))
    loaded = load_design(tmp_path / "design.yaml")
    assert loaded.plant.frf is not None
    assert loaded.plant.modes[0].freq_hz == pytest.approx(739.0, rel=0.005)
    # rewriting its own file is allowed; a file of yours is not replaced
    again = run_nrcgen(
        "fit", str(ROOT / "examples" / "p621_frf.csv"), "--modes", "3", "-o", str(out), cwd=tmp_path
    )
    assert again.returncode == 0, again.stderr
    assert len(yaml.safe_load(out.read_text())["plant"]["modes"]) == 3
    mine = tmp_path / "mine.yaml"
    mine.write_text("plant: {}\n")
    refused = run_nrcgen(
        "fit", str(ROOT / "examples" / "p621_frf.csv"), "-o", str(mine), cwd=tmp_path
    )
    assert refused.returncode == 2 and mine.read_text() == "plant: {}\n"
    assert refused.stderr.count("\n") == 1
    assert "not written by nrcgen fit" in refused.stderr


def test_cli_bad_input_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "short.csv").write_text("freq_hz,re,im\n1,1,0\n2,1,0\n")
    result = run_nrcgen(
        "fit", str(tmp_path / "short.csv"), "-o", str(tmp_path / "o.yaml"), cwd=tmp_path
    )
    assert result.returncode == 2
    assert result.stderr.startswith("nrcgen: error: ") and result.stderr.count("\n") == 1
    assert not (tmp_path / "o.yaml").exists()


def test_parse_design_unaffected() -> None:
    """The fit module is the design layer's: a model-only design still parses alone."""
    text = (ROOT / "examples" / "p621_nrc.yaml").read_text()
    assert parse_design(text).plant.frf is None


def test_a_delay_free_plant_fits_no_delay() -> None:
    """An exact mode without delay or actuator: the delay is held at >= 0 (0 here, not a
    tiny negative one the schema refuses) and no actuator beyond the data is fitted."""
    true = Plant(gain=1.5, modes=(Mode(freq_hz=800.0, zeta=0.02),))
    fit = fit_plant(FREQ_HZ, plant_response(true, 2.0 * np.pi * FREQ_HZ))
    assert fit.plant.delay_s == 0.0 and fit.plant.actuator_hz is None
    _assert_modes(fit.plant, true, 1e-6, 1e-6)


def test_no_actuator_beyond_the_data() -> None:
    """A delayed mode without actuator: the corner the fit would put far beyond the last
    frequency (the design refuses it above Nyquist) is dropped, the delay kept."""
    true = Plant(gain=1.0, modes=(Mode(freq_hz=800.0, zeta=0.02),), delay_s=50e-6)
    response = plant_response(true, 2.0 * np.pi * FREQ_HZ)
    fit = fit_plant(FREQ_HZ, response)
    assert fit.plant.actuator_hz is None
    assert fit.plant.delay_s == pytest.approx(50e-6, rel=1e-6)
    assert fit.rms_relative < 1e-6 and fit.poor_fit_reason() is None


def test_a_fitted_plant_out_of_range_is_one_line() -> None:
    """+400 dB data: the fitted gain is refused in one line (no pydantic noise), through
    fit_plant and through the Python API (plant_from_control of an FRD)."""
    import control

    import nrcgen

    true = Plant(gain=1.0, modes=(Mode(freq_hz=800.0, zeta=0.02),), delay_s=50e-6)
    response = plant_response(true, 2.0 * np.pi * FREQ_HZ) * 1e20
    with pytest.raises(DesignError, match=r"^fit: the fitted gain 1e\+20 must be in \[1e-06, "):
        fit_plant(FREQ_HZ, response)
    with pytest.raises(DesignError) as caught:
        nrcgen.plant_from_control(control.frd(response, 2.0 * np.pi * FREQ_HZ))
    text = str(caught.value)
    assert "\n" not in text and "type=" not in text and "gain must be in" in text


def _radians(plant: Plant) -> np.ndarray:
    """The plant's response with its phase in radians read as degrees (a CSV mistake)."""
    response = plant_response(plant, 2.0 * np.pi * FREQ_HZ)
    return np.abs(response) * np.exp(1j * np.radians(np.unwrap(np.angle(response))))


def test_a_poor_fit_is_flagged() -> None:
    """The data's scatter is the noise put in (0.5 % and 0.3 deg rms: |e| rms
    sqrt(0.005^2 + 0.3 deg^2)); a good fit is not flagged, the fit of a phase in
    radians (its error computed here from the fitted plant) is."""
    rng = np.random.default_rng(0)
    true = _random_plant(rng)
    noisy = _noisy(true, rng)
    good = fit_plant(FREQ_HZ, noisy)
    assert data_scatter(noisy) == pytest.approx(math.hypot(0.005, math.radians(0.3)), rel=0.1)
    assert good.scatter == data_scatter(noisy) and good.poor_fit_reason() is None
    wrong = _radians(P621)
    poor = fit_plant(FREQ_HZ, wrong)
    rms = float(
        np.sqrt(np.mean(np.abs(plant_response(poor.plant, 2.0 * np.pi * FREQ_HZ) / wrong - 1) ** 2))
    )
    assert poor.rms_relative == pytest.approx(rms, rel=1e-6) and rms > 0.05
    reason = poor.poor_fit_reason()
    assert reason is not None and f"misses the data by {100 * rms:.3g} % rms" in reason


def test_cli_warns_of_a_poor_fit_and_keeps_an_extended_file(tmp_path: Path) -> None:
    """A phase in radians: a warning, exit 0, the block written. -o replaces its own
    unchanged file only: a design appended to it, or a line edited, is refused."""
    wrong = _radians(P621)
    rows = "".join(
        f"{float(f)!r},{20 * math.log10(abs(g))!r},{math.degrees(float(np.angle(g)))!r}\n"
        for f, g in zip(FREQ_HZ, wrong, strict=True)
    )
    (tmp_path / "rad.csv").write_text("freq_hz,magnitude_db,phase_deg\n" + rows)
    out = tmp_path / "plant.yaml"
    result = run_nrcgen("fit", "rad.csv", "-o", str(out), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    warnings = [line for line in result.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "misses the data by" in warnings[0]
    text = out.read_text()
    first, body = text.split("\n", 1)
    digest = hashlib.sha256(body.encode()).hexdigest()[:16]
    assert first == f"# written by nrcgen fit (sha256 {digest} of the lines below)"
    again = run_nrcgen("fit", "rad.csv", "--modes", "1", "-o", str(out), cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert len(yaml.safe_load(out.read_text())["plant"]["modes"]) == 1
    for changed in (out.read_text() + "tracking: {}\n", out.read_text().replace("gain", "gain ")):
        out.write_text(changed)
        refused = run_nrcgen("fit", "rad.csv", "-o", str(out), cwd=tmp_path)
        assert refused.returncode == 2 and out.read_text() == changed
        assert refused.stderr.count("\n") == 1 and "was changed since" in refused.stderr
