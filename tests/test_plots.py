"""nrcgen.plots: valid, deterministic PNGs whose data is the analyses' (not a redrawing)."""

from __future__ import annotations

import io
import json
import math
from typing import Any

import matplotlib.image
import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text
from matplotlib.transforms import Bbox

from nrcgen import models, plots, vectors
from nrcgen.pipeline import DesignAnalysis, analyze_design
from nrcgen.quantize import fixed_controller
from nrcgen.sampled import discrete_controller, sampled_loop_responses
from tests.conftest import design_from, example_dict

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def synthetic_tracking() -> dict[str, Any]:
    """Made-up sine-tracking data in the closed-loop module's format."""
    frequencies = [10.0, 100.0, 400.0]
    traces = {}
    table = []
    for i, f in enumerate(frequencies):
        t = np.arange(0.0, 3.0 / f, 30e-6)
        reference = np.sin(2 * math.pi * f * t)
        output = (1.0 - 0.01 * i) * np.sin(2 * math.pi * f * t - 0.05 * (i + 1))
        traces[f] = {"time_s": t, "reference": reference, "output": output}
        error = reference - output
        e_max, e_rms = float(np.max(np.abs(error))), float(np.sqrt(np.mean(error**2)))
        table.append(
            {
                "frequency_hz": f,
                "float_e_max": e_max,
                "float_e_rms": e_rms,
                "fixed_e_max": e_max * 1.001,
                "fixed_e_rms": e_rms * 1.001,
            }
        )
    return {"frequencies_hz": frequencies, "traces": traces, "table": table}


@pytest.fixture(scope="module")
def analysis() -> DesignAnalysis:
    return analyze_design(design_from(example_dict()))


@pytest.fixture(scope="module")
def trace(analysis: DesignAnalysis) -> dict[str, Any]:
    return plots.error_trace(analysis.fixed)


@pytest.fixture(scope="module")
def tracking() -> dict[str, Any]:
    return synthetic_tracking()


@pytest.fixture(scope="module")
def every_plot(
    analysis: DesignAnalysis, trace: dict[str, Any], tracking: dict[str, Any]
) -> dict[str, bytes]:
    return plots.all_plots(analysis, trace, tracking)


def expected_names(analysis: DesignAnalysis) -> list[str]:
    sections = [f"bode_{name}" for name in analysis.fixed.design.section_names]
    return [
        "dual_loop",
        "inner_loop_magnitude",
        "inner_loop_poles",
        "gamma_matching",
        *sections,
        "bode_C_t",
        "bode_C_d",
        "command_error",
        "tracking",
        "tracking_error",
    ]


def test_all_plots_names_in_report_order(
    analysis: DesignAnalysis, every_plot: dict[str, bytes]
) -> None:
    assert list(every_plot) == expected_names(analysis)


def test_every_plot_is_a_readable_png_of_sensible_size(every_plot: dict[str, bytes]) -> None:
    for name, png in every_plot.items():
        assert png[:8] == PNG_MAGIC, name
        image = matplotlib.image.imread(io.BytesIO(png), format="png")
        height, width = image.shape[:2]
        assert (width, height) == plots.png_size(png), name
        assert 500 <= width <= 1600 and 300 <= height <= 1600, (name, width, height)
        assert float(np.std(image[..., :3])) > 0.01, f"{name} is blank"
        assert b"Software" not in png and b"matplotlib" not in png.lower(), name


def test_plots_are_byte_for_byte_deterministic(
    analysis: DesignAnalysis,
    trace: dict[str, Any],
    tracking: dict[str, Any],
    every_plot: dict[str, bytes],
) -> None:
    again = plots.all_plots(analysis, trace, tracking)
    assert list(again) == list(every_plot)
    for name, png in every_plot.items():
        assert again[name] == png, f"{name} differs between two runs"
    # the single-plot functions are what all_plots calls
    assert plots.section_bode_plot(analysis, "nrc") == every_plot["bode_nrc"]


def test_all_plots_skips_plots_without_data(
    analysis: DesignAnalysis, monkeypatch: pytest.MonkeyPatch
) -> None:
    for name in (
        "dual_loop_plot",
        "inner_loop_magnitude_plot",
        "inner_loop_poles_plot",
        "gamma_plot",
        "section_bode_plot",
        "command_error_plot",
        "tracking_plot",
        "tracking_error_plot",
    ):
        monkeypatch.setattr(plots, name, lambda *args, _n=name: _n.encode())
    names = list(plots.all_plots(analysis))
    assert names == expected_names(analysis)[:-3]
    table_only = plots.all_plots(analysis, tracking={"table": [{"frequency_hz": 1.0}]})
    assert "tracking_error" not in table_only and "tracking" not in table_only  # no errors
    row = {"frequency_hz": 1.0, "e_max_float": 0.1}
    table_only = plots.all_plots(analysis, tracking={"table": [row]})
    assert "tracking_error" in table_only and "tracking" not in table_only


def test_tracking_plot_accepts_json_keys(tracking: dict[str, Any]) -> None:
    """Traces keyed by frequency strings (as after a JSON round trip) plot the same."""
    as_json = json.loads(
        json.dumps(tracking, default=lambda a: a.tolist() if isinstance(a, np.ndarray) else a)
    )
    assert set(as_json["traces"]) == {"10.0", "100.0", "400.0"}
    png = plots.tracking_plot(as_json)
    assert png[:8] == PNG_MAGIC


def test_tracking_error_plot_reads_the_closed_loop_table_format() -> None:
    """Rows as nrcgen.closedloop.tracking_table makes them (e_max_<engine>, events dicts)."""
    rows = [
        {
            "frequency_hz": f,
            "amplitude": 1.0,
            "e_max_float": 0.01 * f,
            "e_rms_float": 0.007 * f,
            "e_max_bittrue": 0.0101 * f,
            "e_rms_bittrue": 0.0071 * f,
            "e_max_predicted_sampled": 0.0099 * f,
            "events_bittrue": {"command": 0},
            "samples_float": 1000,
        }
        for f in (1.0, 10.0, 100.0)
    ]
    columns = plots.tracking_error_columns(rows)
    assert [(c[1], c[2]) for c in columns] == [
        ("max", "float"),
        ("rms", "float"),
        ("max", "bittrue"),
        ("rms", "bittrue"),
        ("max", "predicted_sampled"),
    ]
    assert plots.tracking_error_columns(synthetic_tracking()["table"])[0] == (
        "float_e_max",
        "max",
        "float",
    )
    assert plots.tracking_error_plot({"table": rows})[:8] == PNG_MAGIC


def test_error_trace_stays_within_the_proven_bound(
    analysis: DesignAnalysis, trace: dict[str, Any]
) -> None:
    fixed = analysis.fixed
    reference, _ = vectors.stimulus(fixed)
    error = np.asarray(trace["error"])
    assert error.size == len(reference)
    assert trace["bound"] == fixed.error_bound_command
    assert trace["lsb"] == float(fixed.command_format.lsb)
    assert np.all(np.abs(error) <= fixed.error_bound_command)
    assert np.max(np.abs(error)) > 0.25 * trace["lsb"]  # rounding does happen
    dt = np.diff(trace["time_s"])
    assert np.allclose(dt, fixed.design.sample_time_s, rtol=1e-12)
    segments = trace["segments"]
    assert segments[0]["start_s"] == 0.0
    assert math.isclose(segments[-1]["stop_s"], error.size * fixed.design.sample_time_s)


def test_bode_fixed_curve_is_the_quantized_sections(analysis: DesignAnalysis) -> None:
    design = analysis.fixed.design
    quantized = fixed_controller(analysis.fixed)
    ideal = discrete_controller(design)
    names = list(design.section_names)
    for name in ("pi", "nrc"):
        data = plots.bode_data(analysis, name)
        i = names.index(name)
        q_section = (*quantized.tracker, *quantized.damping)[i]
        f_section = (*ideal.tracker, *ideal.damping)[i]
        w = 2 * math.pi * data.freq_hz
        for j in (0, len(w) // 3, len(w) - 1):
            assert data.fixed[j] == q_section.frequency_response(np.array([w[j]]))[0]
            assert data.discrete[j] == f_section.frequency_response(np.array([w[j]]))[0]
    # the NRC's coefficient codes: k_q alpha_q and -k_q, so C_dq(1) = -k_q exactly
    nrc = (*quantized.tracker, *quantized.damping)[names.index("nrc")]
    k_q = analysis.fixed.coefficients["nrc_k"].quantized
    assert nrc.b[1] == -k_q
    # the whole controllers: products of the sections; continuous = the design's models
    w = 2 * math.pi * np.array([3.0, 300.0, 3000.0])
    c_t = plots.bode_data(analysis, "C_t", w / (2 * math.pi))
    c_d = plots.bode_data(analysis, "C_d", w / (2 * math.pi))
    np.testing.assert_allclose(c_t.continuous, models.tracker_response(design, w), rtol=1e-12)
    np.testing.assert_allclose(c_d.continuous, models.nrc_response(design, w), rtol=1e-12)
    np.testing.assert_array_equal(c_t.fixed, quantized.response(w)[0])
    np.testing.assert_array_equal(c_d.fixed, quantized.response(w)[1])
    with pytest.raises(KeyError, match="no section"):
        plots.bode_data(analysis, "notch9")


def test_loop_data_is_the_sampled_analysis(analysis: DesignAnalysis) -> None:
    design = analysis.fixed.design
    f = np.array([0.05, 50.0, 739.0, 5000.0])
    data = plots.loop_data(analysis, f)
    sampled = sampled_loop_responses(design, fixed_controller(analysis.fixed))(2 * math.pi * f)
    for key in ("G", "G_d", "L", "T_yr", "S_yn"):
        np.testing.assert_array_equal(data["fixed"][key], sampled[key])
    for kind in ("continuous", "float", "fixed"):
        loops = data[kind]
        np.testing.assert_allclose(loops["T_xr_prime"], 1.0 - loops["T_yr"], rtol=1e-9)
        np.testing.assert_allclose(loops["S_xn"], loops["S_yn"] - 1.0, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(loops["PS_yd"], loops["G"] * loops["S_yn"], rtol=1e-12)


def test_gamma_sweep_is_the_gamma_table(analysis: DesignAnalysis) -> None:
    design = analysis.fixed.design
    rows = plots.gamma_sweep(design)
    table = analysis.gamma.gamma_table
    assert [r["frac_bits"] for r in rows] == [r["frac_bits"] for r in table]
    for row, ref in zip(rows, table, strict=True):
        for key in (
            "df1_round_gamma_effective",
            "df1_round_stable",
            "chosen_gamma_effective",
            "chosen_stable",
        ):
            assert row[key] == ref[key], (row["frac_bits"], key)
        # a slow pole that grows (sigma < 0) is an unstable loop
        for kind in ("df1_round", "chosen"):
            if row[f"{kind}_slow_pole_sigma_hz"] < 0:  # type: ignore[operator]
                assert not row[f"{kind}_stable"]
    frac = analysis.fixed.coefficients["nrc_k"].fmt.frac
    chosen = next(r for r in rows if r["frac_bits"] == frac)
    assert chosen["chosen_gamma_effective"] == analysis.fixed.gamma_effective
    assert chosen["chosen_slow_pole_z"] == pytest.approx(
        analysis.gamma.inner_loop["slow_pole_z"][0],  # type: ignore[index]
        abs=1e-12,
    )


def test_png_size_rejects_other_data() -> None:
    with pytest.raises(ValueError, match="not a PNG"):
        plots.png_size(b"GIF89a" + bytes(30))


def _drawn_figures(
    monkeypatch: pytest.MonkeyPatch, analysis: DesignAnalysis, trace: Any, tracking: Any
) -> list[Figure]:
    """Every figure of all_plots, as drawn."""
    figures = []
    real = plots._png

    def keep(figure: Figure) -> bytes:
        figures.append(figure)
        return real(figure)

    monkeypatch.setattr(plots, "_png", keep)
    plots.all_plots(analysis, trace, tracking)
    return figures


def _drawn_texts(figure: Figure) -> list[Text]:
    """The texts a drawn figure shows (not those of matplotlib's ticks outside the view)."""
    texts: list[Text] = [*figure.texts]  # the suptitle
    for ax in figure.axes:
        texts += [ax.title, ax._left_title, ax._right_title, *ax.texts]
        for axis in (ax.xaxis, ax.yaxis):
            texts += [axis.label, axis.offsetText]
            low, high = sorted(axis.get_view_interval())
            margin = 1e-9 * (high - low)
            for locs, ticks in (
                (axis.get_majorticklocs(), axis.get_major_ticks),
                (axis.get_minorticklocs(), axis.get_minor_ticks),
            ):
                for loc, tick in zip(locs, ticks(len(locs)), strict=True):
                    if low - margin <= loc <= high + margin:
                        texts += [tick.label1, tick.label2]
    return [t for t in texts if t.get_visible() and t.get_text()]


@pytest.mark.parametrize("example", ["p621_nrc", "textbook_nrc"])
def test_text_outside_the_axes_is_in_the_figure_and_does_not_overlap(
    example: str, tracking: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The layout is set by hand (no layout engine): tick labels, axis labels, titles and
    offset texts lie inside the image and clear of each other."""
    analysis = analyze_design(design_from(example_dict(example)))
    trace = plots.error_trace(analysis.fixed)
    for figure in _drawn_figures(monkeypatch, analysis, trace, tracking):
        renderer = figure.canvas.get_renderer()
        title = figure.get_suptitle()
        axes_boxes = [ax.get_window_extent(renderer) for ax in figure.axes]
        boxes = []
        for text in _drawn_texts(figure):
            box = text.get_window_extent(renderer)
            if any(box.overlaps(inner.padded(-1.0)) for inner in axes_boxes):
                continue  # legends and annotations: inside an axes
            name = f"{title}: {text.get_text()!r}"
            assert box.x0 >= -0.5 and box.y0 >= -0.5, name
            assert box.x1 <= figure.bbox.x1 + 0.5 and box.y1 <= figure.bbox.y1 + 0.5, name
            for other_name, other in boxes:
                overlap = Bbox.intersection(box, other)
                area = 0.0 if overlap is None else overlap.width * overlap.height
                assert area <= 1.0, f"{name} overlaps {other_name}"
            boxes.append((name, box))


def test_log_tick_labels_are_plain_text() -> None:
    assert plots._plain_power(r"$\mathdefault{10^{-3}}$") == "10\u207b\u00b3"
    assert plots._plain_power(r"$\mathdefault{-10^{12}}$") == "\u221210\u00b9\u00b2"
    assert plots._plain_power(r"$\mathdefault{2\times10^{1}}$") == "2\u00d710\u00b9"
    assert plots._plain_power(r"$\mathdefault{0}$") == "0"
    assert plots._plain_power("") == ""
    assert plots._plain_power(r"$\alpha$") == r"$\alpha$"  # anything else: as it is


def test_png_encoder_round_trips_the_pixels() -> None:
    rgb = np.random.default_rng(1).integers(0, 256, size=(37, 53, 3), dtype=np.uint8)
    png = plots._encode_png(rgb)
    assert plots.png_size(png) == (53, 37)
    decoded = np.round(matplotlib.image.imread(io.BytesIO(png), format="png") * 255.0)
    np.testing.assert_array_equal(decoded, rgb)
