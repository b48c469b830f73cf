"""nrcgen.report.figures: valid, deterministic SVGs whose curves are the analyses' data."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from fractions import Fraction
from typing import Any

import numpy as np
import pytest

from nrcgen.analysis.sampled import sampled_loop_responses
from nrcgen.controller.sections import discretize, sections
from nrcgen.fixed import gamma as gamma_matching
from nrcgen.fixed.design_analysis import DesignAnalysis, analyze_design
from nrcgen.fixed.quantize import fixed_controller
from nrcgen.report import figures as plots
from nrcgen.report import svgplot
from nrcgen.verify import vectors
from tests.conftest import design_from, example_dict

SVG = "{http://www.w3.org/2000/svg}"


def is_svg(text: str) -> bool:
    """A well-formed SVG document (XML with an <svg> root of the SVG namespace)."""
    return ET.fromstring(text).tag == f"{SVG}svg"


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
    return vectors.error_trace(analysis.fixed)


@pytest.fixture(scope="module")
def tracking() -> dict[str, Any]:
    return synthetic_tracking()


@pytest.fixture(scope="module")
def every_plot(
    analysis: DesignAnalysis, trace: dict[str, Any], tracking: dict[str, Any]
) -> dict[str, str]:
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
    analysis: DesignAnalysis, every_plot: dict[str, str]
) -> None:
    assert list(every_plot) == expected_names(analysis)


def test_every_plot_is_a_well_formed_svg_of_sensible_size(every_plot: dict[str, str]) -> None:
    ids: set[str] = set()
    for name, svg in every_plot.items():
        root = ET.fromstring(svg)
        assert root.tag == f"{SVG}svg", name
        width, height = plots.svg_size(svg)
        assert (root.get("width"), root.get("height")) == (str(width), str(height)), name
        assert root.get("viewBox") == f"0 0 {width} {height}", name
        assert 500 <= width <= 1600 and 300 <= height <= 1600, (name, width, height)
        assert root.get("id") == name  # the id prefix of every element of the figure
        curves = root.findall(f".//{SVG}path[@class='curve']")
        assert curves and all(len(c.get("d", "")) > 20 for c in curves), f"{name} is blank"
        assert root.findall(f".//{SVG}text[@class='ytick']"), name
        for element in root.iter():
            if element.get("id"):
                assert element.get("id").startswith(f"{name}-") or element is root, name
                assert element.get("id") not in ids, "ids are unique in the report"
                ids.add(element.get("id"))
            for value in element.attrib.values():
                if value.startswith("url("):
                    assert re.fullmatch(rf"url\(#{re.escape(name)}-c\d+\)", value), value
        lowered = svg.lower()
        assert "matplotlib" not in lowered and "<metadata" not in lowered, name
        assert not re.search(r"20\d\d-\d\d-\d\d", svg), f"{name} has a date"
        assert len(svg) < 120_000, f"{name}: {len(svg)} characters"


def test_svg_size_rejects_other_data() -> None:
    with pytest.raises(ValueError, match="not an SVG"):
        plots.svg_size('<?xml version="1.0"?><html/>')
    assert plots.svg_size('<svg xmlns="http://www.w3.org/2000/svg" width="12" height="34">') == (
        12,
        34,
    )


def test_plotting_does_not_import_matplotlib() -> None:
    """Importing nrcgen.report.figures (and so nrcgen.build) loads no matplotlib module."""
    code = "import sys, nrcgen.build; print(sorted(m for m in sys.modules if 'matplotlib' in m))"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "[]"


def test_plots_are_byte_for_byte_deterministic(
    analysis: DesignAnalysis,
    trace: dict[str, Any],
    tracking: dict[str, Any],
    every_plot: dict[str, str],
) -> None:
    again = plots.all_plots(analysis, trace, tracking)
    assert list(again) == list(every_plot)
    for name, svg in every_plot.items():
        assert again[name] == svg, f"{name} differs between two runs"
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
        monkeypatch.setattr(plots, name, lambda *args, _n=name: _n)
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
    assert plots.tracking_plot(as_json) == plots.tracking_plot(tracking)


def test_tracking_error_plot_reads_the_closed_loop_table_format() -> None:
    """Rows as nrcgen.sim.closedloop.tracking_table makes them (e_max_<engine>, events dicts)."""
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
    svg = plots.tracking_error_plot({"table": rows})
    assert is_svg(svg)
    legend = [t.text for t in ET.fromstring(svg).iter(f"{SVG}text") if t.get("class") == "legend"]
    assert legend == [
        "float, max |e|",
        "float, rms e",
        "bittrue, max |e|",
        "bittrue, rms e",
        "predicted_sampled, max |e|",
    ]


def test_bode_fixed_curve_is_the_quantized_sections(analysis: DesignAnalysis) -> None:
    design = analysis.fixed.design
    quantized = fixed_controller(analysis.fixed)
    ideal = _discrete_controller(design)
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
    np.testing.assert_allclose(c_t.continuous, sections(design).response("tracker", w), rtol=1e-12)
    np.testing.assert_allclose(c_d.continuous, sections(design).response("damping", w), rtol=1e-12)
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
    rows = plots.gamma_sweep(discretize(design))
    table = analysis.gamma.gamma_table  # the report's table: the same widths
    assert [r.frac_bits for r in rows] == [r.frac_bits for r in table]
    g = Fraction(design.plant.gain)
    requested = Fraction(analysis.gamma.gamma_requested)
    b0, b1, pole = gamma_matching.nrc_discrete(discretize(design))
    for row in rows:
        bits = row.frac_bits
        scale = 2**bits

        def nearest(x: float, scale: int = scale) -> Fraction:
            return Fraction(round(Fraction(x) * scale), scale)  # ties to even

        # DF1, every coefficient to nearest: gamma_eff = -|G(0)| (b0 + b1)/(1 + a1) at z = 1
        dc = (nearest(design.k * b0) + nearest(design.k * b1)) / (1 + nearest(-pole))
        assert row.gamma_effective["df1_round"] == pytest.approx(float(-g * dc), rel=1e-15)
        # chosen: the largest k_q = m / 2^bits with |G(0)| k_q <= gamma (and < 1 for gamma = 1)
        m = math.floor(requested / g * scale)
        if design.gamma_is_one and g * Fraction(m, scale) >= 1:
            m -= 1
        assert row.gamma_effective["chosen"] == pytest.approx(
            float(g * Fraction(m, scale)), rel=1e-15
        )
        # a slow pole that grows (sigma < 0) is an unstable loop
        for kind in ("df1_round", "chosen"):
            if row.slow_pole[kind].sigma_hz < 0:
                assert not row.slow_pole[kind].stable
    frac = analysis.fixed.coefficients["nrc_k"].fmt.frac
    chosen = next(r for r in rows if r.frac_bits == frac)
    assert chosen.gamma_effective["chosen"] == analysis.fixed.gamma_effective
    assert chosen.slow_pole["chosen"].z_real == pytest.approx(
        analysis.gamma.inner_loop.slow_pole_z[0], abs=1e-12
    )


def _figures(
    monkeypatch: pytest.MonkeyPatch, analysis: DesignAnalysis, trace: Any, tracking: Any
) -> list[svgplot.Figure]:
    """Every figure of all_plots, as written."""
    figures = []
    real = svgplot.Figure.svg

    def keep(figure: svgplot.Figure) -> str:
        figures.append(figure)
        return real(figure)

    monkeypatch.setattr(svgplot.Figure, "svg", keep)
    plots.all_plots(analysis, trace, tracking)
    return figures


@pytest.mark.parametrize("example", ["p621_nrc", "textbook_nrc"])
def test_text_outside_the_axes_is_in_the_figure_and_does_not_overlap(
    example: str, tracking: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The layout is set by hand (no layout engine): tick labels, axis labels, offsets and
    titles lie inside the image, outside every axes box and clear of each other (boxes
    from DejaVu Sans's advance widths, what the browser renders with)."""
    analysis = analyze_design(design_from(example_dict(example)))
    trace = vectors.error_trace(analysis.fixed)
    figures = _figures(monkeypatch, analysis, trace, tracking)
    assert len(figures) == len(expected_names(analysis))
    for figure in figures:
        assert_text_layout(figure)


def assert_text_layout(figure: svgplot.Figure) -> None:
    """Tick labels, axis labels, offsets and titles of a figure lie inside it, outside
    every axes box and clear of each other; tick labels at 9 pt."""
    panels, own = figure.layout()
    frames = [panel.frame() for panel in figure.panels]
    texts = [text for _, panel_texts in panels for text in panel_texts] + own
    assert {t.css for t in texts} >= {"xtick", "ytick", "xlabel", "ylabel", "suptitle"}
    boxes: list[tuple[str, svgplot.Box]] = []
    for text in texts:
        box = text.box()
        name = f"{figure.ident}: {text.css} {text.text!r}"
        assert box.x0 >= 0 and box.y0 >= 0, name
        assert box.x1 <= figure.width and box.y1 <= figure.height, name
        for frame in frames:
            assert box.overlap_area(frame) <= 1.0, f"{name} is inside an axes box"
        for other_name, other in boxes:
            assert box.overlap_area(other) <= 1.0, f"{name} overlaps {other_name}"
        boxes.append((name, box))
    # tick labels are readable: 9 pt
    for _, panel_texts in panels:
        ticks = [t for t in panel_texts if t.css in ("xtick", "ytick")]
        assert all(t.size_pt == svgplot.FONT_PT for t in ticks), figure.ident


def _labels(axes: ET.Element, css: str) -> list[tuple[str, float, float]]:
    return [
        (t.text or "", float(t.get("x", "nan")), float(t.get("y", "nan")))
        for t in axes.iter(f"{SVG}text")
        if t.get("class") == css
    ]


def _power(label: str) -> float:
    """The exponent of a power-of-ten tick label ("10\u207b\u00b9" -> -1)."""
    digits = str.maketrans(
        "\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079\u207b", "0123456789-"
    )
    assert label.startswith("10"), label
    return float(label[2:].translate(digits))


def _points(path: str) -> tuple[np.ndarray, np.ndarray]:
    """The vertices of an "M x,y x,y ... Mx,y ..." path (pieces joined, in order)."""
    pairs = re.findall(r"(-?[0-9.]+),(-?[0-9.]+)", path)
    xy = np.array(pairs, dtype=float)
    return xy[:, 0], xy[:, 1]


def test_bode_magnitude_curve_is_the_fixed_point_response(analysis: DesignAnalysis) -> None:
    """Read back from the SVG alone: the axis transforms from the tick labels' places,
    then the fixed-point magnitude curve's vertices are points of 20 log10 |H_fixed| of
    bode_data, and every point of the data lies within the stated tolerance of the drawn
    polyline (the point reduction drops only what cannot be seen)."""
    root = ET.fromstring(plots.section_bode_plot(analysis, "notch0"))
    mag, _, dev = root.findall(f"{SVG}g[@class='axes']")
    # x: log axis, labels centred on their ticks (bottom panel; the axis is shared)
    xs = _labels(dev, "xtick")
    assert len(xs) >= 4
    x_slope, x_offset = np.polyfit([_power(t) for t, _, _ in xs], [x for _, x, _ in xs], 1)
    # y: linear dB, labels' baselines (ASCENT - (ASCENT + DESCENT) / 2) em below the ticks
    ys = _labels(mag, "ytick")
    shift = (svgplot.ASCENT_EM - 0.5 * (svgplot.ASCENT_EM + svgplot.DESCENT_EM)) * (
        svgplot.FONT_PT * svgplot.PT
    )
    values = [float(t.replace("\u2212", "-")) for t, _, _ in ys]
    steps = np.diff(values)
    assert np.allclose(steps, steps[0]) and steps[0] > 0  # evenly spaced, bottom up
    assert steps[0] * 10 ** -math.floor(math.log10(steps[0])) in (1.0, 2.0, 2.5, 5.0)
    y_slope, y_offset = np.polyfit(values, [y - shift for _, _, y in ys], 1)
    assert x_slope > 0 and y_slope < 0
    curves = mag.findall(f".//{SVG}path[@class='curve']")
    assert len(curves) == 3  # continuous, float, fixed (in that order)
    px, py = _points(curves[2].get("d", ""))
    freq = svgplot.Axis(scale="log").inverse((px - x_offset) / x_slope)
    db = (py - y_offset) / y_slope
    data = plots.bode_data(analysis, "notch0")
    truth = plots._db(data.fixed)
    # written to 0.1 px, ticks to 0.1 px: half a pixel of slack at the curve's slope
    tolerance_px = 0.5
    expected = np.interp(np.log10(freq), np.log10(data.freq_hz), truth)
    np.testing.assert_allclose(db, expected, atol=tolerance_px / -y_slope + 1e-9)
    assert freq[0] == pytest.approx(data.freq_hz[0], rel=1e-3)
    assert freq[-1] == pytest.approx(data.freq_hz[-1], rel=1e-3)
    assert 20 < px.size < data.freq_hz.size / 4  # reduced, but a curve
    # every data point is near the drawn polyline (in pixels)
    qx = x_slope * np.log10(data.freq_hz) + x_offset
    qy = y_slope * truth + y_offset
    distance = _distance_to_polyline(qx, qy, px, py)
    assert float(distance.max()) <= svgplot.REDUCE_TOLERANCE_PX + 0.2


def _distance_to_polyline(
    qx: np.ndarray, qy: np.ndarray, px: np.ndarray, py: np.ndarray
) -> np.ndarray:
    """Distance of every point q to the nearest segment of the polyline p."""
    ax, ay, bx, by = px[:-1], py[:-1], px[1:], py[1:]
    dx, dy = bx - ax, by - ay
    length2 = np.where(dx * dx + dy * dy > 0, dx * dx + dy * dy, 1.0)
    t = np.clip(((qx[:, None] - ax) * dx + (qy[:, None] - ay) * dy) / length2, 0.0, 1.0)
    return np.min(np.hypot(qx[:, None] - ax - t * dx, qy[:, None] - ay - t * dy), axis=1)


def test_gamma_plot_symlog_ticks_are_the_explicit_decades(analysis: DesignAnalysis) -> None:
    root = ET.fromstring(plots.gamma_plot(analysis))
    _, middle, bottom = root.findall(f"{SVG}g[@class='axes']")
    labels = [t for t, _, _ in _labels(middle, "ytick")]
    assert "0" in labels and all(t == "0" or "10" in t for t in labels)
    zero = labels.index("0")
    # bottom up: ..., -1e-6, -1e-9, 0, 1e-9, 1e-6, ... (every third decade above 1e-12)
    assert labels[zero - 2 : zero + 3] == [
        "\u221210\u207b\u2076",
        "\u221210\u207b\u2079",
        "0",
        "10\u207b\u2079",
        "10\u207b\u2076",
    ]
    assert [t for t, _, _ in _labels(bottom, "ytick")][-3:] == [
        "10\u207b\u00b2",
        "10\u207b\u00b9",
        "10\u2070",
    ]
    # symmetric: the place of +10^k and -10^k mirror around the place of 0
    places = {t: y for t, _, y in _labels(middle, "ytick")}
    for label, y in places.items():
        if label.startswith("10"):
            mirrored = places["\u2212" + label] - places["0"]
            assert mirrored == pytest.approx(places["0"] - y, abs=0.11)


def _discrete_controller(design):
    return discretize(design).controller
