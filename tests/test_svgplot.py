"""nrcgen.report.svgplot: ticks, scales, point reduction, text metrics and well-formed output."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from nrcgen.report import svgplot
from nrcgen.report.svgplot import Axis, Figure, Text

SVG = "{http://www.w3.org/2000/svg}"


def test_advance_widths_are_dejavu_sans() -> None:
    """The width table against the font file matplotlib ships (the font the SVG names
    first); characters outside the table count as wide as "M"."""
    ft2font = pytest.importorskip("matplotlib.ft2font")
    font_manager = pytest.importorskip("matplotlib.font_manager")
    path = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans"))
    assert path.endswith("DejaVuSans.ttf")
    font = ft2font.FT2Font(path)
    assert font.units_per_EM == svgplot.UNITS_PER_EM
    flags = ft2font.LoadFlags.NO_SCALE
    for char, em in svgplot.ADVANCE_EM.items():
        advance = font.load_char(ord(char), flags=flags).horiAdvance
        assert em == advance / font.units_per_EM, repr(char)
    assert set(" 09AZaz|\u2212\u00d7\u207b\u2079\u00b0\u03b3\u03c9") <= set(svgplot.ADVANCE_EM)
    assert svgplot.text_width("\u2603", 10.0) == svgplot.text_width("M", 10.0)
    # 9 pt "10" is 2 x 1303/2048 em of 12.5 px
    assert svgplot.text_width("10", 9.0) == pytest.approx(2 * 1303 / 2048 * 12.5)


@pytest.mark.parametrize(
    ("lo", "hi", "bins", "ticks"),
    [
        (4.65, 6.65, 9, [4.75, 5.0, 5.25, 5.5, 5.75, 6.0, 6.25, 6.5]),  # step 0.25
        (-1.3, 1.3, 9, [-1.0, -0.5, 0.0, 0.5, 1.0]),  # 2.6 / 9 = 0.29 -> 0.5
        (0.0, 10.0, 5, [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]),
        (-107.0, 5.0, 9, [-100.0, -80.0, -60.0, -40.0, -20.0, 0.0]),  # 12.4 -> 20
        (7.0, 33.0, 9, [10.0, 15.0, 20.0, 25.0, 30.0]),  # 2.9 -> 5
        (0.9979, 1.0016, 9, [0.998, 0.9985, 0.999, 0.9995, 1.0, 1.0005, 1.001, 1.0015]),
        (3.2, 3.3, 2, [3.2, 3.25, 3.3]),
    ],
)
def test_linear_ticks_take_nice_steps(lo: float, hi: float, bins: int, ticks: list[float]) -> None:
    assert svgplot.linear_ticks(lo, hi, bins) == pytest.approx(ticks)


def test_linear_labels_have_the_decimals_of_the_step_and_a_sci_offset() -> None:
    assert svgplot.linear_labels([4.75, 5.0, 5.25], sci=False) == (["4.75", "5.00", "5.25"], 0)
    assert svgplot.linear_labels([-20.0, 0.0, 20.0], sci=False) == (["\u221220", "0", "20"], 0)
    assert svgplot.linear_labels([0.998, 0.9985], sci=False) == (["0.9980", "0.9985"], 0)
    # asked for (the pole zoom) or tiny: a x10^k offset, labels scaled
    assert svgplot.linear_labels([-1.5e-5, 0.0, 1.5e-5], sci=True) == (
        ["\u22121.5", "0.0", "1.5"],
        -5,
    )
    assert svgplot.linear_labels([2e-6, 4e-6], sci=False) == (["2", "4"], -6)
    assert svgplot.linear_labels([1e6, 2e6], sci=False) == (["1", "2"], 6)
    assert svgplot.linear_labels([1e5, 2e5], sci=False) == (["100000", "200000"], 0)
    assert svgplot.power_label(-5) == "10\u207b\u2075"


def test_log_ticks_are_decades_with_minor_ticks() -> None:
    major, minor = svgplot.log_ticks(-1.0, math.log10(16666.0), 9)
    assert major == [-1.0, 0.0, 1.0, 2.0, 3.0, 4.0]
    assert minor[:3] == pytest.approx([math.log10(0.2), math.log10(0.3), math.log10(0.4)])
    assert minor[-1] == pytest.approx(math.log10(9e3))  # 2e4 is beyond the axis
    # 18 decades, 7 labels at most: every third decade labelled, the others minor ticks
    major, minor = svgplot.log_ticks(-17.3, 0.4, 7)
    assert major == [-15.0, -12.0, -9.0, -6.0, -3.0, 0.0]
    assert minor == [e for e in range(-17, 1) if e % 3]
    assert [svgplot.log_label(e) for e in (-15.0, 0.0, 4.0)] == [
        "10\u207b\u00b9\u2075",
        "10\u2070",
        "10\u2074",
    ]
    assert svgplot.log_label(math.log10(5e-2)) == "5\u00d710\u207b\u00b2"


def test_symlog_axis_is_linear_inside_and_logarithmic_outside() -> None:
    axis = Axis(scale="symlog", linthresh=1e-3)
    u = axis.forward(np.array([-1.0, -1e-3, 0.0, 5e-4, 1e-3, 1e-2, 1.0]))
    lin = 1.0 / 0.9  # matplotlib's linscale 1 / (1 - 1/base)
    np.testing.assert_allclose(u, [-lin - 3, -lin, 0.0, lin / 2, lin, lin + 1, lin + 3])
    np.testing.assert_allclose(axis.inverse(u), [-1.0, -1e-3, 0.0, 5e-4, 1e-3, 1e-2, 1.0])
    assert [svgplot.symlog_label(v) for v in (-1e-2, 0.0, 1.0)] == [
        "\u221210\u207b\u00b2",
        "0",
        "10\u2070",
    ]


def test_automatic_limits_add_five_percent_in_scale_space() -> None:
    axis = Axis(data=[np.array([1.0, 3.0]), np.array([2.0])])
    assert axis.view() == pytest.approx((0.9, 3.1))
    log = Axis(scale="log", data=[np.array([1e-3, 0.0, 10.0])])  # zero: no place on a log axis
    assert log.view() == pytest.approx((-3.2, 1.2))
    assert Axis(data=[np.array([2.0])]).view() == (1.0, 3.0)
    assert Axis(limits=(1e-1, 1e4), scale="log").view() == pytest.approx((-1.0, 4.0))


def test_a_linear_axis_keeps_values_below_minus_999() -> None:
    """-1000 stands for a value <= 0 on a log axis only: on a linear one -2000 is data (a
    phase in degrees, a command in LSB), in the limits and drawn."""
    assert Axis(data=[np.array([-2000.0, 0.0])]).view() == pytest.approx((-2100.0, 100.0))
    figure = Figure(4.0, 3.0, "below")
    panel = figure.panel(svgplot.Box(50.0, 20.0, 350.0, 250.0))
    panel.plot([0.0, 1.0, 2.0], [0.0, -2000.0, -1500.0])
    curve = re.search(r'class="curve" d="M([^"]*)"', figure.svg())
    assert curve is not None and len(curve.group(1).split()) == 3  # every point drawn


@pytest.mark.parametrize("seed", range(6))
def test_point_reduction_keeps_every_point_within_the_tolerance(seed: int) -> None:
    """Against the polyline the kept points draw: no dropped point is further than
    REDUCE_TOLERANCE_PX from it (smooth curves, noise, spikes, steps, repeated points)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 5000))
    x = np.sort(rng.uniform(0.0, 700.0, n)) if seed % 2 else np.linspace(0.0, 700.0, n)
    kind = seed % 3
    if kind == 0:
        y = 300.0 + 200.0 * np.sin(x / rng.uniform(5.0, 80.0))
    elif kind == 1:
        y = 300.0 + rng.normal(0.0, 50.0, n) * (rng.uniform(size=n) < 0.1)
    else:
        y = np.round(rng.uniform(0, 5, n)).cumsum() % 400.0
        x[: n // 3] = x[0]  # a vertical run: repeated x
    kept = np.zeros(n, dtype=bool)
    kept[rng.choice(n, size=min(n, 4), replace=False)] = True  # ends of curves reduced together
    keep = svgplot.reduce_polyline(x, y, kept=kept)
    assert keep[0] == 0 and keep[-1] == n - 1 and np.all(np.diff(keep) > 0)
    assert set(np.flatnonzero(kept).tolist()) <= set(keep.tolist())
    # each dropped point against the segment of the kept points around it
    j = np.clip(np.searchsorted(keep, np.arange(n), side="right") - 1, 0, keep.size - 2)
    ax, ay, bx, by = x[keep[j]], y[keep[j]], x[keep[j + 1]], y[keep[j + 1]]
    dx, dy = bx - ax, by - ay
    length2 = np.where(dx * dx + dy * dy > 0, dx * dx + dy * dy, 1.0)
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / length2, 0.0, 1.0)
    distance = np.hypot(x - ax - t * dx, y - ay - t * dy)
    assert float(distance.max()) <= svgplot.REDUCE_TOLERANCE_PX + 1e-9
    if kind == 0 and n > 1000:
        assert keep.size < n / 3  # smooth curves do shrink


def test_reduction_of_a_straight_line_keeps_its_ends() -> None:
    x = np.linspace(0.0, 100.0, 1001)
    assert svgplot.reduce_polyline(x, 2.0 * x).tolist() == [0, 1000]
    assert svgplot.reduce_polyline(x[:2], x[:2]).tolist() == [0, 1]
    # a corner stays
    assert 500 in svgplot.reduce_polyline(x, np.abs(x - 50.0)).tolist()


def test_polylines_reduced_together_keep_their_pieces_apart() -> None:
    """Two curves and a NaN break, reduced in one call: every piece its own subpath with
    both of its ends."""
    x = np.linspace(0.0, 100.0, 201)
    first = (x, 2.0 * x, np.isfinite(x) & (np.arange(201) != 100))
    second = (x, 100.0 - x, np.ones(201, dtype=bool))
    one, two = svgplot.polyline_paths([first, second])
    pieces = [np.array(re.findall(r"([0-9.]+),([0-9.]+)", p), float) for p in one.split("M")[1:]]
    assert [(p[0].tolist(), p[-1].tolist()) for p in pieces] == [
        ([0.0, 0.0], [49.5, 99.0]),
        ([50.5, 101.0], [100.0, 200.0]),
    ]
    for piece in pieces:  # straight: a few points where the blocks meet the ends at most
        assert len(piece) <= 2 * math.log2(201) and np.allclose(piece[:, 1], 2.0 * piece[:, 0])
    assert two.startswith("M0.0,100.0 ") and two.endswith(" 100.0,0.0") and "M" not in two[1:]


def test_text_boxes_follow_the_alignment() -> None:
    size = 9.0 * svgplot.PT
    width = svgplot.text_width("abc", 9.0)
    box = Text(100.0, 50.0, "abc", ha="right", va="top").box()
    assert (box.x0, box.x1, box.y0) == pytest.approx((100.0 - width, 100.0, 50.0))
    assert box.height == pytest.approx((svgplot.ASCENT_EM + svgplot.DESCENT_EM) * size)
    two = Text(0.0, 0.0, "a\nbcd", va="bottom").box()
    assert two.height == pytest.approx(box.height + svgplot.LINE_SPACING * size)
    assert two.width == pytest.approx(svgplot.text_width("bcd", 9.0))
    # rotated: as tall as the text is wide, aligned on the screen
    turned = Text(100.0, 50.0, "abc", rotation=90, ha="left", va="top").box()
    assert (turned.x0, turned.y0) == pytest.approx((100.0, 50.0))
    assert (turned.width, turned.height) == pytest.approx((box.height, width))


def test_figure_is_escaped_well_formed_and_clipped() -> None:
    figure = Figure(4.0, 3.0, "demo")
    cell = svgplot.grid(4.0, 3.0, 1, 1, left=0.8, right=0.2, top=0.4, bottom=0.5, hgap=0, wgap=0)
    panel = figure.panel(cell[0][0])
    panel.plot([0.0, 1.0, np.nan, 2.0, 3.0], [0.0, 1.0, 5.0, 1.0, 0.0], label="a < b & c")
    panel.scatter([1.0], [1.0], marker="*", s=100)
    for marker in svgplot.MARKERS:
        assert svgplot.marker_path(marker, np.array([1.0]), np.array([2.0]), 6.0)
    panel.legend_loc = "upper right"
    panel.title = 'title "quoted"'
    figure.suptitle = "two\nlines"
    svg = figure.svg()
    root = ET.fromstring(svg)
    assert (root.get("width"), root.get("height")) == ("400", "300")
    texts = [t.text for t in root.iter(f"{SVG}text")]
    assert "a < b & c" in texts and 'title "quoted"' in texts and "two" in texts
    curve = next(p for p in root.iter(f"{SVG}path") if p.get("class") == "curve")
    assert curve.get("d", "").count("M") == 2  # broken at the NaN
    clip = root.find(f".//{SVG}clipPath")
    assert clip is not None and clip.get("id") == "demo-c1"
    assert figure.svg() == svg


def test_colors() -> None:
    assert svgplot.color("tab:blue") == "#1f77b4"
    assert svgplot.color("0.6") == "#999999"
    assert svgplot.color("#123456") == "#123456"
    with pytest.raises(ValueError):
        svgplot.color("tab:pink")
