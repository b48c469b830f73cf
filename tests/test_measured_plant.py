"""A measured plant (issue 16, item 1): the CSV reader's forms and refusals, G(0) from the
data's low-frequency end, the frequency-domain analyses on the measured points against the
model route, the Nyquist count against the model's poles, and a build that carries its
data (verify reloads it)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from nrcgen.analysis import continuous
from nrcgen.analysis.measured import measured_stability
from nrcgen.build import analyze
from nrcgen.codegen import design_hash
from nrcgen.design import load_design, parse_design
from nrcgen.design.frf import MeasuredResponse, low_frequency_gain, parse_frf
from nrcgen.errors import DesignError
from nrcgen.lti.plant import plant_response
from tests.conftest import design_from, example_dict, run_nrcgen


def _points(data: dict[str, Any], n: int = 2000, f_max_hz: float = 20e3) -> MeasuredResponse:
    """The model's exact response on a log grid from 1 Hz: noise-free 'measured' data."""
    plant = design_from(data).plant
    f = np.logspace(0.0, math.log10(f_max_hz), n)
    g = plant_response(plant, 2.0 * math.pi * f)
    return MeasuredResponse(
        tuple(map(float, f)), tuple(map(float, g.real)), tuple(map(float, g.imag))
    )


def _measured_design(tmp_path: Path, name: str = "p621_nrc", **kw: Any) -> tuple[str, Any]:
    """(design text, model design) with plant.frf naming the model's response written as
    tmp_path/measured.csv, the model kept as the time-domain model."""
    data = example_dict(name)
    (tmp_path / "measured.csv").write_text(_points(data, **kw).csv())
    measured = {**data, "plant": {**data["plant"], "frf": "measured.csv"}}
    return yaml.safe_dump(measured, sort_keys=False), design_from(data)


# ---------------------------------------------------------------------------------------
# The reader


def _rows(header: str, rows: list[str]) -> str:
    return "# a comment line\n" + header + "\n" + "\n".join(rows) + "\n"


def test_the_three_column_forms_give_the_same_points() -> None:
    f = [float(x) for x in np.logspace(0, 4, 40)]
    w = np.array(f)
    g = 0.5 * np.exp(-1j * w / 3000.0) / (1 + 1j * w / 300.0)  # phase beyond -180 deg
    mag = [float(x) for x in np.abs(g)]
    phase = [float(x) for x in np.unwrap(np.angle(g))]
    re_im = _rows(
        "freq_hz,re,im",
        [f"{a!r},{float(b.real)!r},{float(b.imag)!r}" for a, b in zip(f, g, strict=True)],
    )
    db = _rows(
        "freq_hz, magnitude_db, phase_deg, coherence",
        [
            f"{a!r},{20 * math.log10(m)!r},{math.degrees(p)!r},0.99"
            for a, m, p in zip(f, mag, phase, strict=True)
        ],
    )
    wrapped = _rows(
        "phase_deg,magnitude,freq_hz",
        [
            f"{math.degrees(math.remainder(p, 2 * math.pi))!r},{m!r},{a!r}  # tail"
            for a, m, p in zip(f, mag, phase, strict=True)
        ],
    )
    first = parse_frf(re_im, "a.csv").response
    for text in (db, wrapped):
        np.testing.assert_allclose(parse_frf(text, "b.csv").response, first, rtol=1e-12)


def _good_rows(count: int = 30) -> list[str]:
    return [f"{10.0 * (i + 1)!r},1.0,{-0.01 * i!r}" for i in range(count)]


@pytest.mark.parametrize(
    ("text", "words"),
    [
        (_rows("freq_hz,re,im", _good_rows()[:19]), "at least 20 points, not 19"),
        (
            _rows("freq_hz,re,im", [*_good_rows()[:5], "40.0,1,0", *_good_rows()[5:]]),
            "line 8: freq_hz must increase",
        ),
        (
            _rows("freq_hz,re,im", [*_good_rows()[:5], "55.0,nan,0", *_good_rows()[6:]]),
            "line 8: re must be finite",
        ),
        (
            _rows("freq_hz,re,im", [*_good_rows()[:5], "55.0,x,0", *_good_rows()[6:]]),
            "re must be a number",
        ),
        (
            _rows("freq_hz,re,im", [*_good_rows()[:5], "55.0,1", *_good_rows()[6:]]),
            "expected 3 fields",
        ),
        (_rows("freq_hz,re,im", ["0.0,1,0", *_good_rows()]), "freq_hz must be > 0"),
        (_rows("freq_hz,re,im", [*_good_rows()[:5], "55.0,0,0", *_good_rows()[6:]]), "nonzero"),
        (
            _rows(
                "freq_hz,magnitude,phase_deg",
                [f"{i + 1.0},1.0,{(i % 2) * 170.0}" for i in range(30)],
            ),
            "cannot be unwrapped between 1.0 Hz and 2.0 Hz",
        ),
        (
            _rows("freq_hz,magnitude,phase_deg", [f"{i + 1.0},-1.0,0" for i in range(30)]),
            "magnitude must be > 0",
        ),
        (_rows("f,re,im", _good_rows()), "must name a freq_hz column"),
        (_rows("freq_hz,real,imag", _good_rows()), "must name re,im or magnitude_db,phase_deg"),
        (
            _rows("freq_hz,re,im,magnitude,phase_deg", [r + ",1,0" for r in _good_rows()]),
            "both re,im and",
        ),
        ("# only comments\n\n", "no header row"),
    ],
)
def test_a_bad_file_is_one_line_naming_it(text: str, words: str) -> None:
    with pytest.raises(DesignError) as info:
        parse_frf(text, "m.csv")
    message = str(info.value)
    assert message.startswith("m.csv: ") and "\n" not in message
    assert words in message


def test_the_csv_written_reads_back_exactly() -> None:
    points = _points(example_dict(), n=300)
    again = parse_frf(points.csv(), "x.csv")
    assert again == points and again.sha256 == points.sha256


# ---------------------------------------------------------------------------------------
# G(0) from the low-frequency end


def test_g0_of_noise_free_data_is_the_model_gain() -> None:
    data = example_dict()
    low = low_frequency_gain(_points(data))
    gain = data["plant"]["gain"]
    assert (
        abs(low.gain - gain) <= low.uncertainty <= 1e-5 * gain
        and low.f_max_hz <= 0.1 * 739.0 * 1.01
    )


def test_g0_interval_of_noisy_data_covers_the_true_gain() -> None:
    """0.5 % complex noise: the interval g +- uncertainty holds the true G(0) for most seeds
    (a 2-sigma interval plus the truncation term) and is far narrower than the noise."""
    data = example_dict()
    clean = _points(data)
    gain = data["plant"]["gain"]
    covered = 0
    for seed in range(10):
        rng = np.random.default_rng(seed)
        g = clean.response * (
            1 + 0.005 * (rng.standard_normal(2000) + 1j * rng.standard_normal(2000))
        )
        low = low_frequency_gain(MeasuredResponse(clean.freq_hz, tuple(g.real), tuple(g.imag)))
        covered += abs(low.gain - gain) <= low.uncertainty
        assert low.uncertainty < 0.002 * gain
    assert covered >= 8


# ---------------------------------------------------------------------------------------
# The analyses on the measured points


def _figures(analysis: Any) -> dict[str, float]:
    out = {}
    loops = {
        "continuous": analysis.continuous,
        "float": analysis.discrete,
        "fixed": analysis.fixed_loops,
    }
    for name, loop in loops.items():
        out[f"{name} GM"] = loop.outer_loop.gain_margin_db
        out[f"{name} PM"] = loop.outer_loop.phase_margin_deg
        out[f"{name} crossover"] = loop.outer_loop.crossover_hz
        out[f"{name} bw1"] = loop.dual_loop.bandwidth_1db_hz
        out[f"{name} bw3"] = loop.dual_loop.bandwidth_3db_hz
        out[f"{name} peak"] = loop.dual_loop.peak_db
        out[f"{name} syn"] = loop.dual_loop.sensitivity_peak_db
    return out


@pytest.mark.parametrize("name", ["p621_nrc", "textbook_nrc"])
def test_the_measured_route_gives_the_model_route_figures(tmp_path: Path, name: str) -> None:
    """Issue 16's bar: noise-free data of a modal plant gives the model's margins within
    0.05 dB / 0.05 deg and its bandwidths within 0.5 % (continuous, sampled float and
    fixed controller, the HDL's latency in the sampled loops)."""
    text, model = _measured_design(tmp_path, name)
    measured = parse_design(text, "m.yaml", tmp_path)
    a, b = _figures(analyze(model)), _figures(analyze(measured))
    assert set(a) == set(b)
    for key, value in a.items():
        other = b[key]
        assert (value is None) == (other is None), key
        if value is None:
            continue
        if key.endswith(("GM", "peak", "syn")):
            assert abs(other - value) <= 0.05, key
        elif key.endswith("PM"):
            assert abs(other - value) <= 0.05, key
        else:
            assert abs(other - value) <= 0.005 * value, key
    stable = analyze(measured)
    assert stable.continuous.dual_loop.stable and stable.fixed_loops.dual_loop.stable
    assert stable.continuous.nyquist is not None and stable.continuous.nyquist.dual_stable


@pytest.mark.parametrize(
    ("kp_scale", "gamma"), [(1.0, 0.99), (3.0, 0.99), (8.0, 0.99), (20.0, 0.9), (1.0, 1.05)]
)
def test_the_nyquist_count_on_the_data_is_the_models_unstable_poles(
    tmp_path: Path, kp_scale: float, gamma: float
) -> None:
    """The argument principle on the measured points against the eigenvalues of the
    model's closed loops (continuous: right-half-plane poles), inner and dual."""
    data = example_dict()
    data["tracking"]["kp"] *= kp_scale
    data["damping"] = {"n": data["damping"]["n"], "gamma": gamma}
    data["accept"] = {"unstable_inner_loop": True}
    (tmp_path / "m.csv").write_text(_points(data).csv())
    measured = parse_design(
        yaml.safe_dump({**data, "plant": {**data["plant"], "frf": "m.csv"}}), "m.yaml", tmp_path
    )
    model = design_from(data)
    order = continuous.choose_pade_order(model, continuous.frequency_grid_rad_s(model))[0]
    dual_poles = continuous.dual_loop_poles(model, order)
    inner_poles = continuous.inner_loop_ss(model, order).poles()
    omega = continuous.frequency_grid_rad_s(measured)
    parts = continuous.controller_sections(measured)
    count = measured_stability(
        measured,
        lambda w: continuous.loop_responses(measured, w, parts=parts),
        lambda w: continuous.loop_responses(model, w, parts=parts),
        omega,
        sampled=False,
    )
    assert count.dual.resolved and count.inner is not None and count.inner.resolved
    assert count.dual.unstable_poles == int(np.count_nonzero(dual_poles.real > 0))
    assert count.inner is not None
    assert count.inner.unstable_poles == int(np.count_nonzero(inner_poles.real > 0))
    assert count.dual.end_below_one


def test_the_sweep_reaches_unstable_loops(tmp_path: Path) -> None:
    """The cases above are not all stable: kp x 8 and gamma 1.05 are unstable models."""
    data = example_dict()
    data["tracking"]["kp"] *= 8.0
    model = design_from(data)
    order = continuous.choose_pade_order(model, continuous.frequency_grid_rad_s(model))[0]
    assert np.count_nonzero(continuous.dual_loop_poles(model, order).real > 0) >= 2
    data = example_dict()
    data["damping"] = {"n": 8.0, "gamma": 1.05}
    data["accept"] = {"unstable_inner_loop": True}
    model = design_from(data)
    assert np.count_nonzero(continuous.inner_loop_ss(model, order).poles().real > 0) == 1


# ---------------------------------------------------------------------------------------
# Refusals and a build


def _cli_error(tmp_path: Path, design_text: str) -> str:
    (tmp_path / "d.yaml").write_text(design_text)
    result = run_nrcgen("analyze", "d.yaml", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    return lines[0]


def test_data_short_of_nyquist_or_starting_too_high_is_refused(tmp_path: Path) -> None:
    data = example_dict()
    (tmp_path / "short.csv").write_text(_points(data, f_max_hz=10e3).csv())
    message = _cli_error(
        tmp_path, yaml.safe_dump({**data, "plant": {**data["plant"], "frf": "short.csv"}})
    )
    assert "plant.frf: the analysis needs the response up to Nyquist (16666.7 Hz" in message
    f = np.logspace(2.0, 4.4, 800)
    g = plant_response(design_from(data).plant, 2 * np.pi * f)
    high = MeasuredResponse(tuple(f), tuple(g.real), tuple(g.imag))
    (tmp_path / "high.csv").write_text(high.csv())
    plant = {**data["plant"], "frf": "high.csv"}
    message = _cli_error(tmp_path, yaml.safe_dump({**data, "plant": plant}))
    assert "plant.frf: the analysis needs the response from 73.9 Hz" in message


def test_a_gain_far_from_the_datas_g0_and_a_missing_file_are_refused(tmp_path: Path) -> None:
    text, _ = _measured_design(tmp_path)
    raw = yaml.safe_load(text)
    raw["plant"]["gain"] = 0.6
    message = _cli_error(tmp_path, yaml.safe_dump(raw))
    assert message.startswith("nrcgen: error: d.yaml: plant: gain 0.6 differs from the measured")
    assert "G(0) = 0.523599 +- 1.2e-06 (the FRF's 869 points up to 73.72 Hz)" in message
    raw["plant"]["frf"] = "absent.csv"
    message = _cli_error(tmp_path, yaml.safe_dump(raw))
    assert "plant: frf: absent.csv: cannot read: No such file or directory" in message


def test_a_build_carries_its_data_and_verify_reloads_it(tmp_path: Path) -> None:
    text, _ = _measured_design(tmp_path, "textbook_nrc", n=1500)
    raw = yaml.safe_load(text)
    raw["targets"] = ["c"]
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(raw))
    result = run_nrcgen("build", "d.yaml", "-o", "out", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    build = tmp_path / "out" / raw["name"]
    copy = build / "plant_frf.csv"
    assert parse_frf(copy.read_text(), "c") == parse_frf(
        (tmp_path / "measured.csv").read_text(), "m"
    )
    report = json.loads((build / "report" / "report.json").read_text())
    assert "plant_frf.csv" in report["build"]["files"]
    assert report["measured_plant"]["points"] == 1500
    from nrcgen.controller.sections import discretize
    from nrcgen.fixed.quantize import quantize

    again = load_design(build / "design.yaml")
    first = load_design(tmp_path / "d.yaml")
    assert design_hash(quantize(discretize(again))) == design_hash(quantize(discretize(first)))
    assert report["build"]["design_hash"] == design_hash(quantize(discretize(first)))
    verified = run_nrcgen("verify", str(build), cwd=tmp_path)
    assert verified.returncode == 0, verified.stderr
    # data changed after the build: its design names the old digest
    lines = copy.read_text().splitlines()
    lines[5] = lines[5][:-1] + ("7" if not lines[5].endswith("7") else "3")
    copy.write_text("\n".join(lines) + "\n")
    changed = run_nrcgen("verify", str(build), cwd=tmp_path)
    assert changed.returncode == 2
    assert "its points have changed since this design named them" in changed.stderr


# ---------------------------------------------------------------------------------------
# The shipped example: the model fitted at load, gamma's range, a measured variant, FRD


def test_the_example_fits_its_model_at_load_and_its_data_gives_g0() -> None:
    """examples/p621_frf.yaml gives no model: the fit of its noisy data recovers the
    p621_nrc plant it was made from (modes within 0.5 % / 15 %), and G(0) is the data's
    low-frequency reading, whose interval holds the true gain."""
    from tests.conftest import ROOT

    measured = load_design(ROOT / "examples" / "p621_frf.yaml").plant
    truth = design_from(example_dict()).plant
    assert measured.frf is not None and len(measured.modes) == len(truth.modes)
    for mode, true in zip(measured.modes, truth.modes, strict=True):
        assert abs(mode.freq_hz / true.freq_hz - 1.0) <= 0.005
        assert abs(mode.zeta / true.zeta - 1.0) <= 0.15
    low = low_frequency_gain(measured.frf.points)
    assert measured.gain == low.gain
    assert abs(low.gain - truth.gain) <= low.uncertainty


def test_a_gamma_the_g0_uncertainty_can_push_above_one_is_warned(tmp_path: Path) -> None:
    from tests.conftest import ROOT

    raw = yaml.safe_load((ROOT / "examples" / "p621_frf.yaml").read_text())
    raw["plant"] = {"frf": str(ROOT / "examples" / "p621_frf.csv")}
    for gamma, warned in ((0.9998, True), (0.999, False)):
        raw["damping"]["gamma"] = gamma
        (tmp_path / "d.yaml").write_text(yaml.safe_dump(raw))
        result = run_nrcgen("analyze", "--json", "d.yaml", cwd=tmp_path)
        assert result.returncode == 0, result.stderr
        low, high = json.loads(result.stdout)["measured_plant"]["gamma_range"]
        assert low < gamma < high and (high > 1.0) == warned
        assert ("allows gamma = k G(0) up to" in result.stderr) == warned


def test_a_frequency_response_from_python_control_is_a_measured_plant() -> None:
    import control

    import nrcgen

    data = example_dict()
    points = _points(data, n=1500)
    frd = control.frd(points.response, points.omega_rad_s)
    plant = nrcgen.plant_from_control(frd, modes=4)
    assert plant.frf is not None
    np.testing.assert_allclose(plant.frf.points.freq_hz, points.freq_hz, rtol=1e-15)
    np.testing.assert_array_equal(plant.frf.points.response, points.response)
    truth = design_from(data).plant
    for mode, true in zip(plant.modes, truth.modes, strict=True):
        assert abs(mode.freq_hz / true.freq_hz - 1.0) <= 1e-6
    design = nrcgen.design_with_plant(design_from(data), plant)
    model = continuous.analyze(design_from(data))
    measured = continuous.analyze(design)
    assert abs(measured.outer_loop.gain_margin_db - model.outer_loop.gain_margin_db) <= 0.05


def test_a_measured_variant_is_analysed_on_its_data_and_carried_by_a_build(tmp_path: Path) -> None:
    """A variant whose plant is the nominal's data (noise-free) has the nominal figures;
    the build writes its copy beside the nominal's."""
    data = example_dict("textbook_nrc")
    (tmp_path / "v.csv").write_text(_points(data).csv())
    plant = dict(data["plant"])
    data["plant"]["variants"] = [{"name": "same", "plant": {**plant, "frf": "v.csv"}}]
    data["targets"] = ["c"]
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(data))
    analysis = analyze(load_design(tmp_path / "d.yaml"))
    (variant,) = analysis.variants
    nominal = analysis.nominal.loops()["sampled_fixed"]
    same = variant.loops()["sampled_fixed"]
    assert variant.design.plant.frf is not None
    assert abs(same.gain_margin_db - nominal.gain_margin_db) <= 0.05
    assert abs(same.bandwidth_3db_hz - nominal.bandwidth_3db_hz) <= 0.005 * nominal.bandwidth_3db_hz
    result = run_nrcgen("build", "d.yaml", "-o", "out", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    build = tmp_path / "out" / data["name"]
    assert (build / "plant_frf_same.csv").read_text() == (tmp_path / "v.csv").read_text() or (
        parse_frf((build / "plant_frf_same.csv").read_text(), "b").sha256
        == parse_frf((tmp_path / "v.csv").read_text(), "v").sha256
    )
    again = load_design(build / "design.yaml")
    assert again.plant.variants[0].plant is not None
    assert again.plant.variants[0].plant.frf is not None


@pytest.mark.parametrize("gamma", [0.05, 0.2, 0.4])
def test_the_damping_read_from_gd_is_the_poles_on_a_one_mode_plant(gamma: float) -> None:
    """The half-power reading of |G_d| against the model's resonant pole pair (the
    textbook example's one mode): within 10 %."""
    from nrcgen.analysis.measured import damping_from_gd

    data = example_dict("textbook_nrc")
    data["damping"] = {"n": data["damping"]["n"], "gamma": gamma}
    design = design_from(data)
    f = np.logspace(0.0, 4.3, 3000)
    gd = np.abs(continuous.loop_responses(design, 2.0 * math.pi * f)["G_d"])
    read = damping_from_gd(f, gd, design.plant.modes[0].freq_hz)
    poles = continuous.analyze(design).inner_loop.resonant_damping_ratio
    assert read["damping_ratio"] is not None
    assert abs(read["damping_ratio"] / poles - 1.0) <= 0.10
    flat = damping_from_gd(f, np.exp(-f / 1e4), design.plant.modes[0].freq_hz)
    assert flat["damping_ratio"] is None  # no peak: nothing read


def test_the_sampled_route_takes_the_datas_aliases_and_the_models_beyond(tmp_path: Path) -> None:
    """Data of plant A to three times the sampling frequency, the design's model a
    different plant B (a second-mode weight changed): the sampled response is A's exact
    ZOH response where A's aliases lie within the data, not B's; with data only to
    Nyquist, B's aliases fill in (the difference to A's exact ZOH: the aliases beyond)."""
    from nrcgen.lti.plant import sampled_plant, sampled_plant_response

    data = example_dict()
    true = design_from(data)
    fs = 1.0 / true.sample_time_s
    for f_max, tight in ((3.0 * fs, True), (0.51 * fs, False)):
        (tmp_path / "a.csv").write_text(_points(data, n=4000, f_max_hz=f_max).csv())
        other = {**data["plant"], "frf": "a.csv"}
        other["modes"] = [dict(m) for m in data["plant"]["modes"]]
        other["modes"][1]["weight"] = 0.2
        measured = parse_design(yaml.safe_dump({**data, "plant": other}), "m.yaml", tmp_path)
        w = 2.0 * math.pi * np.linspace(0.05, 0.499, 300) * fs
        ours = sampled_plant_response(measured)(w)
        exact_a = sampled_plant(true).system().response_fn()(w)
        model_b = measured.model_copy(
            update={"plant": measured.plant.model_copy(update={"frf": None})}
        )
        exact_b = sampled_plant(model_b).system().response_fn()(w)
        error_a = np.max(np.abs(ours / exact_a - 1.0))
        assert np.max(np.abs(exact_b / exact_a - 1.0)) > 0.01  # B is another plant
        if tight:
            assert error_a < 2e-3, error_a
        else:  # k = 0 from the data, every alias from B: still far closer to A than B is
            assert error_a < 0.5 * np.max(np.abs(exact_b / exact_a - 1.0))


def test_a_phase_in_radians_is_refused_at_load(tmp_path: Path) -> None:
    """The fit at load cannot follow data whose phase column is in radians: one line."""
    data = example_dict()
    points = _points(data)
    g = points.response
    rows = [
        f"{f!r},{20 * math.log10(abs(v))!r},{float(np.unwrap(np.angle(g))[i])!r}"
        for i, (f, v) in enumerate(zip(points.freq_hz, g, strict=True))
    ]
    (tmp_path / "rad.csv").write_text("freq_hz,magnitude_db,phase_deg\n" + "\n".join(rows) + "\n")
    raw = {**data, "plant": {"frf": "rad.csv"}}
    message = _cli_error(tmp_path, yaml.safe_dump(raw))
    assert "plant: frf: the fit misses the data by" in message
    assert "a phase in radians" in message
