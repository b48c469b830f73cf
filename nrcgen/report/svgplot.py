"""A small, deterministic SVG plotting library for the report's figures (no matplotlib).

What the figures need and nothing more: panels placed by explicit grids, linear, log and
symlog axes with matplotlib-like ticks and limits, polylines, markers, a filled step
polygon, straight reference lines, text, titles and legends. Lengths are SVG pixels
(PX_PER_IN per inch, as the former PNGs); font sizes, line widths and marker sizes are
given in points (PT px each), as in matplotlib, so the figures keep their look.

Text is laid out from :data:`ADVANCE_EM`, DejaVu Sans's advance widths (the font
matplotlib draws with): legend boxes, label places and the tests' overlap checks use the
same widths the browser renders with that font. The output is the same bytes on every
run: fixed number formats, ids from a per-figure prefix and a counter, no metadata.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Array = np.ndarray

SVG_NAMESPACE = "http://www.w3.org/2000/svg"
PX_PER_IN = 100
#: One point in pixels (matplotlib sizes are points; the figures are 100 px per inch).
PT = PX_PER_IN / 72.0
FONT_FAMILY = "DejaVu Sans, Bitstream Vera Sans, Verdana, Arial, sans-serif"
FONT_PT = 9.0
#: Layout box of one text line, in em: DejaVu Sans's cap/digit height plus a little, and
#: the descent below the baseline; lines of multi-line text are LINE_SPACING em apart.
ASCENT_EM = 0.76
DESCENT_EM = 0.24
LINE_SPACING = 1.2
#: Points closer than this (px) to the reduced polyline are dropped (:func:`reduce_polyline`).
REDUCE_TOLERANCE_PX = 0.1
#: Coordinates are written with this many decimals (0.1 px: rounding moves <= 0.05 px).
DECIMALS = 1

#: matplotlib's named colours the figures use (tab10 and a few basic ones).
COLORS = {
    "tab:blue": "#1f77b4",
    "tab:orange": "#ff7f0e",
    "tab:green": "#2ca02c",
    "tab:red": "#d62728",
    "tab:purple": "#9467bd",
    "tab:brown": "#8c564b",
    "tab:olive": "#bcbd22",
    "tab:cyan": "#17becf",
    "black": "#000000",
    "white": "#ffffff",
    "red": "#ff0000",
}

#: Advance widths of DejaVu Sans (units of 1/2048 em), one per character of _ADVANCE_CHARS;
#: generated once from matplotlib's DejaVuSans.ttf (tests/test_svgplot.py checks them).
_ADVANCE_CHARS = (
    " !\"#$%&'()*+,-./0123456789:;<=>?@ABCDEFGHIJKLMNOPQRSTUVWXYZ[\\]^_`abcdefghijklmnopqrstuvwxyz"
    "{|}~\u2212\u00d7\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079\u207b\u00b0"
    "\u03b3\u03c9\u00b1\u00b5\u03c0\u2013\u2014\u2264\u2265\u00b7\u2026"
)
_ADVANCE_UNITS = (
    651, 821, 942, 1716, 1303, 1946, 1597, 563, 799, 799, 1024, 1716, 651, 739, 651, 690,
    1303, 1303, 1303, 1303, 1303, 1303, 1303, 1303, 1303, 1303, 690, 690, 1716, 1716, 1716, 1087,
    2048, 1401, 1405, 1430, 1577, 1294, 1178, 1587, 1540, 604, 604, 1343, 1141, 1767, 1532, 1612,
    1235, 1612, 1423, 1300, 1251, 1499, 1401, 2025, 1403, 1251, 1403, 799, 690, 799, 1716, 1024,
    1024, 1255, 1300, 1126, 1300, 1260, 721, 1300, 1298, 569, 569, 1186, 569, 1995, 1298, 1253,
    1300, 1300, 842, 1067, 803, 1298, 1212, 1675, 1212, 1212, 1075, 1303, 690, 1303, 1716, 1716,
    1716, 821, 821, 821, 821, 821, 821, 821, 821, 821, 821, 1081, 1024, 1212, 1715, 1716,
    1303, 1233, 1024, 2048, 1716, 1716, 651, 2048,
)  # fmt: skip
UNITS_PER_EM = 2048
ADVANCE_EM = {c: w / UNITS_PER_EM for c, w in zip(_ADVANCE_CHARS, _ADVANCE_UNITS, strict=True)}
#: Characters outside the table count as wide as "M".
UNKNOWN_EM = ADVANCE_EM["M"]

#: Digits and minus as superscripts (power-of-ten tick labels as plain text: 10\u207b\u00b3).
SUPERSCRIPT = str.maketrans(
    "0123456789-", "\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079\u207b"
)
MINUS = "\u2212"

HAlign = Literal["left", "center", "right"]
VAlign = Literal["top", "center", "baseline", "bottom"]
Loc = Literal["upper left", "upper right", "lower left", "lower right"]
ScaleKind = Literal["linear", "log", "symlog"]


def color(name: str) -> str:
    """An SVG colour: a matplotlib name of :data:`COLORS`, a grey level "0.6", or "#rrggbb"."""
    if name.startswith("#"):
        return name
    if name in COLORS:
        return COLORS[name]
    level = round(float(name) * 255)  # a ValueError for anything else
    return f"#{level:02x}{level:02x}{level:02x}"


def text_width(text: str, size_pt: float) -> float:
    """Advance width (px) of one line of ``text`` in DejaVu Sans at ``size_pt``."""
    return sum(ADVANCE_EM.get(c, UNKNOWN_EM) for c in text) * size_pt * PT


def power_label(exponent: int, sign: str = "") -> str:
    """10^exponent as plain text: "10\u207b\u00b3" ("\u221210\u00b3" with sign "-")."""
    return f"{MINUS if sign == '-' else ''}10{str(exponent).translate(SUPERSCRIPT)}"


def _num(value: float) -> str:
    """A coordinate as written: DECIMALS decimals, no "-0"."""
    text = f"{value:.{DECIMALS}f}"
    return "0" if text in ("-0.0", "0.0") else text.removesuffix(".0")


#: One "x,y" pair of a polyline (DECIMALS decimals).
_PAIR = f"{{:.{DECIMALS}f}},{{:.{DECIMALS}f}}"


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


# ---------------------------------------------------------------------------------------
# Geometry


@dataclass(frozen=True)
class Box:
    """A rectangle in figure pixels, y downwards (x0 <= x1, y0 <= y1)."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def height(self) -> float:
        return self.y1 - self.y0

    def overlap_area(self, other: Box) -> float:
        w = min(self.x1, other.x1) - max(self.x0, other.x0)
        h = min(self.y1, other.y1) - max(self.y0, other.y0)
        return w * h if w > 0 and h > 0 else 0.0


def grid(
    width_in: float,
    height_in: float,
    rows: int,
    cols: int,
    *,
    left: float,
    right: float,
    top: float,
    bottom: float,
    hgap: float,
    wgap: float,
    height_ratios: Sequence[float] | None = None,
    width_ratios: Sequence[float] | None = None,
) -> list[list[Box]]:
    """Cells (rows x cols, pixels) of a grid with margins and gaps in inches: what
    matplotlib's subplots_adjust with hspace/wspace makes (ratios share out the space
    left after the gaps)."""
    hr = np.asarray(height_ratios if height_ratios is not None else [1.0] * rows, float)
    wr = np.asarray(width_ratios if width_ratios is not None else [1.0] * cols, float)
    usable_h = height_in - top - bottom - (rows - 1) * hgap
    usable_w = width_in - left - right - (cols - 1) * wgap
    heights = usable_h * hr / hr.sum()
    widths = usable_w * wr / wr.sum()
    ys = top + np.concatenate([[0.0], np.cumsum(heights + hgap)])
    xs = left + np.concatenate([[0.0], np.cumsum(widths + wgap)])
    return [
        [
            Box(
                xs[c] * PX_PER_IN,
                ys[r] * PX_PER_IN,
                (xs[c] + widths[c]) * PX_PER_IN,
                (ys[r] + heights[r]) * PX_PER_IN,
            )
            for c in range(cols)
        ]
        for r in range(rows)
    ]


def span(*cells: Box) -> Box:
    """The box covering ``cells`` (a mosaic entry spanning several grid cells)."""
    return Box(
        min(c.x0 for c in cells),
        min(c.y0 for c in cells),
        max(c.x1 for c in cells),
        max(c.y1 for c in cells),
    )


def _segment_distance(px: Array, py: Array, ax: Array, ay: Array, bx: Array, by: Array) -> Array:
    """Distance of the points p to the segments a-b (element by element)."""
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / np.where(length2 > 0, length2, 1.0), 0, 1)
    return np.hypot(px - ax - t * dx, py - ay - t * dy)


def reduce_polyline(
    x: Array, y: Array, tolerance: float = REDUCE_TOLERANCE_PX, kept: Array | None = None
) -> Array:
    """Indices of the points of the polyline (x, y) (pixels, finite) to keep: every dropped
    point lies within ``tolerance`` of the segment between the kept points around it.
    ``kept``: a mask of points that stay (the ends of polylines reduced together).

    Bottom-up over aligned blocks of 2, 4, 8, ... segments, all blocks of a level in one
    numpy pass (O(n) in all): two neighbouring blocks merge when the error bound of the
    merged chord stays within the tolerance. The bound is the children's plus the distance
    of their common point to the new chord: a point within e of a chord a-m lies within
    e + dist(m, a-b) of the chord a-b (a-m is within dist(m, a-b) of a-b, by convexity)."""
    n = x.size
    if n <= 2:
        return np.arange(n)
    dropped = np.zeros(n, dtype=bool)
    # the blocks of a level, of `size` segments: block j runs from point j * size to
    # min((j + 1) * size, n - 1); per block its error bound and whether it is one chord
    size = 1
    error = np.zeros(n - 1)
    ok = np.ones(n - 1, dtype=bool)
    while error.size > 1 and ok.any():
        pairs = error.size // 2
        i = np.flatnonzero(ok[0 : 2 * pairs : 2] & ok[1 : 2 * pairs : 2])
        if kept is not None:
            i = i[~kept[2 * size * i + size]]
        s = 2 * size * i
        m = s + size
        e = np.minimum(m + size, n - 1)
        bound = np.full(pairs, np.inf)
        bound[i] = np.maximum(error[2 * i], error[2 * i + 1]) + _segment_distance(
            x[m], y[m], x[s], y[s], x[e], y[e]
        )
        merged = bound <= tolerance
        dropped[m[merged[i]]] = True
        if error.size % 2:  # the last block has no partner at this level
            bound, merged = np.append(bound, error[-1]), np.append(merged, ok[-1])
        error, ok = bound, merged
        size *= 2
    return np.flatnonzero(~dropped)


# ---------------------------------------------------------------------------------------
# Scales and ticks


@dataclass
class Axis:
    """One axis (shared by panels with ``sharex``): scale, limits, ticks and the data the
    automatic limits come from."""

    scale: ScaleKind = "linear"
    linthresh: float = 1.0
    limits: tuple[float, float] | None = None
    ticks: list[float] | None = None  # explicit major ticks (no minor ones then)
    sci: bool = False  # always a scientific offset ("x10^k" at the axis end)
    data: list[Array] = field(default_factory=list)
    _view: tuple[tuple[object, ...], tuple[float, float]] | None = None  # view()'s memo

    def forward(self, values: Array) -> Array:
        """Data to the scale's linear space (log10 for log; symlog as matplotlib's)."""
        v = np.asarray(values, dtype=float)
        if self.scale == "log":
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.where(v > 0, np.log10(np.where(v > 0, v, 1.0)), -1000.0)
        if self.scale == "symlog":
            lin = 1.0 / (1.0 - 0.1)  # matplotlib's linscale 1 over (1 - 1/base)
            a = np.abs(v)
            with np.errstate(divide="ignore", invalid="ignore"):
                outer = lin + np.log10(np.maximum(a, self.linthresh) / self.linthresh)
            return np.where(a <= self.linthresh, v / self.linthresh * lin, np.sign(v) * outer)
        return v

    def inverse(self, values: Array) -> Array:
        """The scale's linear space back to data (:meth:`forward` inverted)."""
        u = np.asarray(values, dtype=float)
        if self.scale == "log":
            return 10.0**u
        if self.scale == "symlog":
            lin = 1.0 / (1.0 - 0.1)
            a = np.abs(u)
            return np.where(
                a <= lin, u * self.linthresh / lin, np.sign(u) * self.linthresh * 10.0 ** (a - lin)
            )
        return u

    def view(self) -> tuple[float, float]:
        """The limits in scale space: set ones, or the data range plus 5 % on each side
        (matplotlib's default margins; a single value gets +-1), widened to explicit
        ticks as matplotlib's set_ticks does."""
        key = (self.scale, self.linthresh, self.limits, tuple(self.ticks or ()), len(self.data))
        if self._view is not None and self._view[0] == key:
            return self._view[1]
        if self.limits is not None:
            lo, hi = (float(u) for u in self.forward(np.asarray(self.limits)))
        else:
            # -1000 is forward's stand-in for a value <= 0 on a log axis, not data
            log = self.scale == "log"
            finite = [
                u[np.isfinite(u) & ((u > -999.0) if log else True)]
                for u in map(self.forward, self.data)
            ]
            values = np.concatenate(finite) if finite else np.zeros(0)
            lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, 1.0)
            margin = 0.05 * (hi - lo) if hi > lo else (1.0 if self.scale != "log" else 0.5)
            lo, hi = lo - margin, hi + margin
            if self.ticks:
                ends = self.forward(np.array([min(self.ticks), max(self.ticks)]))
                lo, hi = min(lo, float(ends[0])), max(hi, float(ends[1]))
        self._view = (key, (lo, hi))
        return lo, hi


def nice_step(lo: float, hi: float, bins: int) -> float:
    """matplotlib's MaxNLocator step: the smallest of 1, 2, 2.5, 5 x 10^k that covers
    [lo, hi] with at most ``bins`` intervals and puts at least two ticks inside."""
    raw = (hi - lo) / max(bins, 1)
    scale = 10.0 ** math.floor(math.log10(raw))
    for mantissa in (1.0, 2.0, 2.5, 5.0, 10.0, 20.0, 25.0, 50.0):
        step = mantissa * scale
        if step < raw * (1.0 - 1e-12):
            continue
        inside = math.floor(hi / step + 1e-9) - math.ceil(lo / step - 1e-9) + 1
        if inside >= 2:
            return step
    return 100.0 * scale


def linear_ticks(lo: float, hi: float, bins: int) -> list[float]:
    """Ticks of a linear axis inside [lo, hi]: multiples of :func:`nice_step`."""
    step = nice_step(lo, hi, bins)
    first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    return [k * step for k in range(first, last + 1)]


def _decimals(values: Sequence[float]) -> int:
    """The fewest decimals that write every value exactly (to 1e-9 of the largest)."""
    scale = max((abs(v) for v in values), default=1.0) or 1.0
    for n in range(13):
        if all(abs(round(v, n) - v) <= 1e-9 * scale for v in values):
            return n
    return 12


def linear_labels(ticks: Sequence[float], sci: bool) -> tuple[list[str], int]:
    """Labels of linear ticks and the exponent of the offset (0: none). An offset is
    used when asked (``sci``) or when the ticks are below 1e-4 or from 1e6 up in size."""
    biggest = max((abs(t) for t in ticks), default=0.0)
    exponent = math.floor(math.log10(biggest)) if biggest > 0 else 0
    if not sci and -5 < exponent < 6:
        exponent = 0
    scaled = [t / 10.0**exponent for t in ticks]
    n = _decimals(scaled)
    labels = []
    for v in scaled:
        text = f"{v:.{n}f}"
        if float(text) == 0.0:
            text = text.lstrip("-")
        labels.append(text.replace("-", MINUS))
    return labels, exponent


def log_ticks(lo: float, hi: float, max_labels: int) -> tuple[list[float], list[float]]:
    """(major, minor) ticks of a log axis over [lo, hi] (log10 of the limits): decades,
    every stride-th labelled when there are more than ``max_labels``; minor ticks at
    2..9 x 10^k, or at the unlabelled decades when there are more than ten decades."""
    first, last = math.ceil(lo - 1e-9), math.floor(hi + 1e-9)
    decades = list(range(first, last + 1))
    stride = max(1, math.ceil(len(decades) / max(max_labels, 2)))
    major = [e for e in decades if e % stride == 0]
    if len(decades) > 10 or stride > 1:
        minor = [float(e) for e in decades if e % stride]
    else:
        minor = [
            e + math.log10(m)
            for e in range(first - 1, last + 1)
            for m in range(2, 10)
            if lo - 1e-9 <= e + math.log10(m) <= hi + 1e-9
        ]
    return [float(e) for e in major], minor


def log_label(exponent_value: float) -> str:
    """A tick label of a log axis at 10^exponent_value (a decade, or m x 10^k)."""
    e = math.floor(exponent_value + 1e-9)
    mantissa = 10.0 ** (exponent_value - e)
    if abs(mantissa - 1.0) < 1e-6:
        return power_label(e)
    return f"{round(mantissa):d}\u00d7{power_label(e)}"


def symlog_label(value: float) -> str:
    """A tick label of a symlog axis: "0", or \u00b110^k."""
    if value == 0.0:
        return "0"
    e = round(math.log10(abs(value)))
    return power_label(e, "-" if value < 0 else "")


# ---------------------------------------------------------------------------------------
# Artists


@dataclass(frozen=True)
class Text:
    """A text at (x, y) figure pixels: ``ha``/``va`` say which point of its box that is;
    ``rotation`` 90 turns it counter-clockwise (box then taller than wide)."""

    x: float
    y: float
    text: str
    size_pt: float = FONT_PT
    ha: HAlign = "center"
    va: VAlign = "baseline"
    rotation: int = 0
    color: str = "black"
    css: str = "text"
    frame: bool = False  # a white, 85 % opaque box with a grey edge behind it

    def lines(self) -> list[str]:
        return self.text.split("\n")

    def _extent(self) -> tuple[float, float, float]:
        """(width, height, baseline of the first line below the box top) in px."""
        size = self.size_pt * PT
        lines = self.lines()
        width = max(text_width(line, self.size_pt) for line in lines)
        height = (ASCENT_EM + DESCENT_EM + LINE_SPACING * (len(lines) - 1)) * size
        return width, height, ASCENT_EM * size

    def box(self) -> Box:
        """The text's layout box (figure pixels); for a rotated text ``ha``/``va`` align
        the rotated box on the screen, as matplotlib does."""
        width, height, ascent = self._extent()
        if self.rotation == 90:
            x0 = self.x - {"left": 0.0, "center": 0.5, "right": 1.0}[self.ha] * height
            y0 = (
                self.y
                - {"top": 0.0, "center": 0.5, "baseline": 1.0, "bottom": 1.0}[self.va] * width
            )
            return Box(x0, y0, x0 + height, y0 + width)
        along = {"left": 0.0, "center": 0.5, "right": 1.0}[self.ha] * width
        down = {"top": 0.0, "center": 0.5 * height, "baseline": ascent, "bottom": height}[self.va]
        return Box(self.x - along, self.y - down, self.x - along + width, self.y - down + height)

    def svg(self) -> str:
        """The text as SVG (one <text> per line), its frame first."""
        _, _, ascent = self._extent()
        box = self.box()
        size = self.size_pt * PT
        parts = []
        if self.frame:
            pad = 0.3 * size
            parts.append(
                f'<rect x="{_num(box.x0 - pad)}" y="{_num(box.y0 - pad)}" '
                f'width="{_num(box.width + 2 * pad)}" height="{_num(box.height + 2 * pad)}" '
                'fill="#ffffff" fill-opacity="0.85" stroke="#cccccc" stroke-width="1"/>'
            )
        fill = color(self.color)
        style = f'font-size="{_num(size)}"' + ("" if fill == "#000000" else f' fill="{fill}"')
        for i, line in enumerate(self.lines()):
            offset = ascent + i * LINE_SPACING * size
            if self.rotation == 90:  # reads upwards from the box's bottom
                x, y = box.x0 + offset, box.y1
                place = f'x="{_num(x)}" y="{_num(y)}" transform="rotate(-90 {_num(x)} {_num(y)})"'
            else:
                x = {"left": box.x0, "center": 0.5 * (box.x0 + box.x1), "right": box.x1}[self.ha]
                anchor = {"left": "start", "center": "middle", "right": "end"}[self.ha]
                place = f'x="{_num(x)}" y="{_num(box.y0 + offset)}" text-anchor="{anchor}"'
            parts.append(f'<text class="{self.css}" {place} {style}>{_escape(line)}</text>')
        return "".join(parts)


DASHES = {"-": None, "--": (3.7, 1.6), ":": (1.0, 1.65), "-.": (6.4, 1.6, 1.0, 1.6)}
#: Filled markers (outline vertices for a size of 1: matplotlib's marker paths).
_STAR = [
    (
        (0.5 if k % 2 == 0 else 0.5 * 0.381966) * math.sin(math.pi * k / 5),
        -(0.5 if k % 2 == 0 else 0.5 * 0.381966) * math.cos(math.pi * k / 5),
    )
    for k in range(10)
]
_X_FILLED = [
    (x / 6.0 - 0.5, y / 6.0 - 0.5)
    for x, y in (
        (1, 0), (3, 2), (5, 0), (6, 1), (4, 3), (6, 5), (5, 6), (3, 4), (1, 6), (0, 5), (2, 3),
        (0, 1),
    )
]  # fmt: skip
SHAPES: dict[str, list[tuple[float, float]]] = {
    "s": [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)],
    "D": [(0.0, -0.5 * math.sqrt(2)), (0.5 * math.sqrt(2), 0.0), (0.0, 0.5 * math.sqrt(2)),
          (-0.5 * math.sqrt(2), 0.0)],
    "^": [(0.0, -0.5), (0.5, 0.5), (-0.5, 0.5)],
    "v": [(0.0, 0.5), (0.5, -0.5), (-0.5, -0.5)],
    "<": [(-0.5, 0.0), (0.5, -0.5), (0.5, 0.5)],
    ">": [(0.5, 0.0), (-0.5, -0.5), (-0.5, 0.5)],
    "*": _STAR,
    "X": _X_FILLED,
}  # fmt: skip
MARKERS = ("x", "+", "o", *SHAPES)


def marker_path(marker: str, xs: Array, ys: Array, size_px: float) -> str:
    """SVG path data of ``marker`` (one of MARKERS) of ``size_px`` at every (x, y)."""
    r = 0.5 * size_px
    out = []
    for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
        if marker == "x":
            out.append(
                f"M{_num(x - r)},{_num(y - r)}L{_num(x + r)},{_num(y + r)}"
                f"M{_num(x - r)},{_num(y + r)}L{_num(x + r)},{_num(y - r)}"
            )
        elif marker == "+":
            out.append(
                f"M{_num(x - r)},{_num(y)}H{_num(x + r)}M{_num(x)},{_num(y - r)}V{_num(y + r)}"
            )
        elif marker == "o":
            out.append(
                f"M{_num(x - r)},{_num(y)}A{_num(r)},{_num(r)} 0 1 0 {_num(x + r)},{_num(y)}"
                f"A{_num(r)},{_num(r)} 0 1 0 {_num(x - r)},{_num(y)}Z"
            )
        else:
            points = " ".join(
                f"{_num(x + u * size_px)},{_num(y + v * size_px)}" for u, v in SHAPES[marker]
            )
            out.append(f"M{points}Z")
    return "".join(out)


@dataclass(frozen=True)
class Style:
    """How a series is drawn: line (None: no line) and marker, sizes in points."""

    color: str = "tab:blue"
    width: float = 1.3
    dash: str | None = "-"
    marker: str | None = None
    size: float = 6.0  # marker size (pt)
    filled: bool = True
    label: str | None = None
    zorder: float = 2.0

    def stroke(self) -> str:
        """The stroke attributes of the line (dash lengths scale with the width)."""
        w = self.width * PT
        out = f'stroke="{color(self.color)}" stroke-width="{_num2(w)}"'
        pattern = DASHES[self.dash or "-"]
        if pattern:
            out += f' stroke-dasharray="{",".join(_num2(p * w) for p in pattern)}"'
        return out

    def marker_attrs(self) -> str:
        """Fill and edge of the markers: open ones (x, +, filled=False) are edges only."""
        c = color(self.color)
        if self.marker in ("x", "+") or not self.filled:
            return f'fill="none" stroke="{c}" stroke-width="{_num2(1.0 * PT)}"'
        return f'fill="{c}" stroke="{c}" stroke-width="{_num2(1.0 * PT)}"'


def _num2(value: float) -> str:
    """A width or dash length: two decimals at most."""
    return f"{value:.2f}".rstrip("0").rstrip(".")


@dataclass
class _Series:
    x: Array
    y: Array
    style: Style

    @property
    def zorder(self) -> float:
        return self.style.zorder


@dataclass
class _RefLine:
    """axhline / axvline: at ``value`` across the whole panel."""

    horizontal: bool
    value: float
    style: Style

    @property
    def zorder(self) -> float:
        return self.style.zorder


@dataclass
class _Fill:
    x: Array
    y: Array
    color: str
    zorder: float = 1.0


# ---------------------------------------------------------------------------------------
# Panels and the figure

TICK_PT = 3.5
MINOR_TICK_PT = 2.0
TICK_PAD_PT = 3.5
LABEL_PAD_PT = 4.0
TITLE_PAD_PT = 6.0
LEGEND_PT = 8.0
GRID = 'stroke="#b0b0b0" stroke-opacity="0.25" stroke-width="0.83"'


class Panel:
    """One set of axes: a box in the figure, an x and a y :class:`Axis`, artists."""

    def __init__(self, figure: Figure, box: Box, sharex: Panel | None = None) -> None:
        self.figure = figure
        self.box = box
        self.x: Axis = sharex.x if sharex is not None else Axis()
        self.y: Axis = Axis()
        self.equal_aspect = False
        self.artists: list[_Series | _RefLine | _Fill] = []
        self.texts: list[tuple[float, float, str, str, dict[str, object]]] = []
        self.title: str | None = None
        self.title_pt = 9.0
        self.xlabel: str | None = None
        self.ylabel: str | None = None
        self.legend_loc: Loc | None = None
        figure.panels.append(self)

    @property
    def x_ticklabels(self) -> bool:
        """Whether the x tick labels show: not if a panel sharing the axis is below."""
        return not any(
            p.x is self.x
            and p.box.y0 > self.box.y0
            and p.box.x0 < self.box.x1
            and p.box.x1 > self.box.x0
            for p in self.figure.panels
        )

    # --- content ---------------------------------------------------------------------

    def plot(self, x: Sequence[float] | Array, y: Sequence[float] | Array, **style: object) -> None:
        """A polyline (and markers) through (x, y); NaN or inf break it."""
        xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        # **style: matplotlib's keywords for Style's fields (a wrong key is a TypeError)
        self.artists.append(_Series(xs, ys, Style(**style)))  # type: ignore[arg-type]
        self.x.data.append(xs)
        self.y.data.append(ys)

    def scatter(
        self,
        x: Sequence[float] | Array,
        y: Sequence[float] | Array,
        *,
        s: float = 36.0,
        **style: object,
    ) -> None:
        """Markers only; ``s`` is the marker area in pt^2 (matplotlib's scatter)."""
        self.plot(x, y, dash=None, size=math.sqrt(s), **{"zorder": 1.0, **style})

    def axhline(self, y: float, **style: object) -> None:
        """A horizontal line across the panel at ``y`` (counts for the y limits)."""
        line_style = Style(**style)  # type: ignore[arg-type]  # as in plot: Style's keywords
        self.artists.append(_RefLine(True, float(y), line_style))
        self.y.data.append(np.array([float(y)]))

    def axvline(self, x: float, **style: object) -> None:
        """A vertical line across the panel at ``x`` (counts for the x limits)."""
        line_style = Style(**style)  # type: ignore[arg-type]  # as in plot: Style's keywords
        self.artists.append(_RefLine(False, float(x), line_style))
        self.x.data.append(np.array([float(x)]))

    def step_fill(self, edges: Array, counts: Array, color_name: str) -> None:
        """A histogram as one filled step polygon from zero (matplotlib's stepfilled)."""
        xs = np.repeat(edges, 2)
        ys = np.concatenate([[0.0], np.repeat(counts, 2), [0.0]]).astype(float)
        self.artists.append(_Fill(xs, ys, color_name))
        self.x.data.append(edges)
        self.y.data.append(ys)  # the zeros have no place on a log axis: view() skips them

    def text(
        self,
        x: float,
        y: float,
        text: str,
        coords: Literal["data", "axes", "xaxis"] = "data",
        **options: object,
    ) -> None:
        """A text at (x, y) in data coordinates, axes fractions (0..1, y up), or x data and
        y axes fraction ("xaxis"); options: those of :class:`Text`."""
        self.texts.append((x, y, text, coords, options))

    def set_xscale(self, kind: ScaleKind) -> None:
        self.x.scale = kind

    def set_yscale(self, kind: ScaleKind, linthresh: float = 1.0) -> None:
        self.y.scale = kind
        self.y.linthresh = linthresh

    def set_xlim(self, lo: float, hi: float) -> None:
        self.x.limits = (float(lo), float(hi))

    def set_ylim(self, lo: float, hi: float) -> None:
        self.y.limits = (float(lo), float(hi))

    # --- layout ----------------------------------------------------------------------

    def frame(self) -> Box:
        """The axes box as drawn: the cell, shrunk and centred for an equal aspect."""
        box = self.box
        if not self.equal_aspect:
            return box
        (x0, x1), (y0, y1) = self.x.view(), self.y.view()
        ratio = abs(y1 - y0) / abs(x1 - x0)
        if box.height / box.width > ratio:
            h = box.width * ratio
            top = box.y0 + 0.5 * (box.height - h)
            return Box(box.x0, top, box.x1, top + h)
        w = box.height / ratio
        left = box.x0 + 0.5 * (box.width - w)
        return Box(left, box.y0, left + w, box.y1)

    def transforms(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(scale, offset) of x and of y: pixel = scale * forward(value) + offset."""
        frame = self.frame()
        (x0, x1), (y0, y1) = self.x.view(), self.y.view()
        sx = frame.width / (x1 - x0)
        sy = -frame.height / (y1 - y0)
        return (sx, frame.x0 - sx * x0), (sy, frame.y1 - sy * y0)

    def to_pixels(self, x: Array, y: Array) -> tuple[Array, Array]:
        """Data to figure pixels (far-away points pinned 10^5 px out, as SVG needs)."""
        (sx, ox), (sy, oy) = self.transforms()
        px = np.clip(sx * self.x.forward(x) + ox, -1e5, 1e5)
        py = np.clip(sy * self.y.forward(y) + oy, -1e5, 1e5)
        return px, py

    def _ticks(
        self, axis: Axis, horizontal: bool
    ) -> tuple[list[float], list[float], list[str], int]:
        """(major, minor) tick positions in scale space, major labels, offset exponent."""
        lo, hi = sorted(axis.view())
        frame = self.frame()
        length_pt = (frame.width if horizontal else frame.height) / PT
        space = int(length_pt // (FONT_PT * (3.0 if horizontal else 2.0)))
        bins = min(max(space, 1), 9)
        if axis.ticks is not None:
            major = [float(u) for u in axis.forward(np.asarray(axis.ticks))]
            inside = [
                (u, t)
                for u, t in zip(major, axis.ticks, strict=True)
                if lo - 1e-9 <= u <= hi + 1e-9
            ]
            if axis.scale == "linear":
                labels, exponent = linear_labels([t for _, t in inside], axis.sci)
                return [u for u, _ in inside], [], labels, exponent
            label = symlog_label if axis.scale == "symlog" else lambda t: log_label(math.log10(t))
            return [u for u, _ in inside], [], [label(t) for _, t in inside], 0
        if axis.scale == "log":
            major, minor = log_ticks(lo, hi, min(max(space, 2), 9))
            labels = [log_label(u) for u in major]
            if len(major) < 2:  # a short axis: label the minor ticks at 2 and 5 as well
                extra = [u for u in minor if round(10 ** (u - math.floor(u + 1e-9))) in (2, 5)]
                minor = [u for u in minor if u not in extra]
                pairs = sorted(
                    [*zip(major, labels, strict=True), *((u, log_label(u)) for u in extra)]
                )
                major, labels = [u for u, _ in pairs], [t for _, t in pairs]
            return major, minor, labels, 0
        major = linear_ticks(lo, hi, bins)
        labels, exponent = linear_labels(major, axis.sci)
        return major, [], labels, exponent

    def _render(self, ids: Ids, out: list[str], texts: list[Text]) -> None:
        """Append the panel's SVG elements to ``out`` (grid, artists clipped to the frame,
        spines, ticks, annotations, legend) and its texts outside the frame to ``texts``."""
        frame = self.frame()
        clip = ids.next("c")
        out.append(
            f'<clipPath id="{clip}"><rect x="{_num(frame.x0)}" y="{_num(frame.y0)}" '
            f'width="{_num(frame.width)}" height="{_num(frame.height)}"/></clipPath>'
        )
        (sx, ox), (sy, oy) = self.transforms()
        xmaj, xmin, xlabels, xexp = self._ticks(self.x, True)
        ymaj, ymin, ylabels, yexp = self._ticks(self.y, False)
        # grid lines (major and minor), under everything
        grid = []
        for u in [*xmaj, *xmin]:
            grid.append(f"M{_num(sx * u + ox)},{_num(frame.y0)}V{_num(frame.y1)}")
        for u in [*ymaj, *ymin]:
            grid.append(f"M{_num(frame.x0)},{_num(sy * u + oy)}H{_num(frame.x1)}")
        out.append(f'<g class="panel" clip-path="url(#{clip})">')
        if grid:
            out.append(f'<path class="grid" d="{"".join(grid)}" fill="none" {GRID}/>')
        order = sorted(range(len(self.artists)), key=lambda i: (self.artists[i].zorder, i))
        series = {i: a for i, a in enumerate(self.artists) if isinstance(a, _Series)}
        pixels = {i: self._pixels(a) for i, a in series.items()}
        lines = [i for i in order if i in series and series[i].style.dash]
        paths = dict(zip(lines, polyline_paths([pixels[i] for i in lines]), strict=True))
        for i in order:
            self._draw(self.artists[i], frame, out, pixels.get(i), paths.get(i, ""))
        out.append("</g>")
        # spines and tick marks
        out.append(
            f'<rect class="spines" x="{_num(frame.x0)}" y="{_num(frame.y0)}" '
            f'width="{_num(frame.width)}" height="{_num(frame.height)}" fill="none" '
            f'stroke="#000000" stroke-width="{_num2(0.8 * PT)}"/>'
        )
        marks = []
        for ticks, size in ((xmaj, TICK_PT), (xmin, MINOR_TICK_PT)):
            for u in ticks:
                marks.append(f"M{_num(sx * u + ox)},{_num(frame.y1)}v{_num(size * PT)}")
        for ticks, size in ((ymaj, TICK_PT), (ymin, MINOR_TICK_PT)):
            for u in ticks:
                marks.append(f"M{_num(frame.x0)},{_num(sy * u + oy)}h{_num(-size * PT)}")
        if marks:
            out.append(
                f'<path class="ticks" d="{"".join(marks)}" stroke="#000000" '
                f'stroke-width="{_num2(0.8 * PT)}"/>'
            )
        # tick labels, axis labels, title
        pad = (TICK_PT + TICK_PAD_PT) * PT
        below = frame.y1 + pad
        if self.x_ticklabels:
            for u, label in zip(xmaj, xlabels, strict=True):
                texts.append(Text(sx * u + ox, below, label, va="top", css="xtick"))
        left_edge = frame.x0 - pad
        for u, label in zip(ymaj, ylabels, strict=True):
            text = Text(frame.x0 - pad, sy * u + oy, label, ha="right", va="center", css="ytick")
            texts.append(text)
            left_edge = min(left_edge, text.box().x0)
        lowest = frame.y1 + TICK_PT * PT
        if self.x_ticklabels and xlabels:
            lowest = max(t.box().y1 for t in texts if t.css == "xtick" and t.y == below)
        if xexp and self.x_ticklabels:
            offset = Text(
                frame.x1,
                lowest + 2.0,
                "\u00d7" + power_label(xexp),
                ha="right",
                va="top",
                css="offset",
            )
            texts.append(offset)
        if yexp:
            texts.append(
                Text(
                    frame.x0,
                    frame.y0 - 3.0,
                    "\u00d7" + power_label(yexp),
                    ha="left",
                    va="bottom",
                    css="offset",
                )
            )
        if self.xlabel:
            y = lowest + LABEL_PAD_PT * PT
            texts.append(Text(0.5 * (frame.x0 + frame.x1), y, self.xlabel, va="top", css="xlabel"))
        if self.ylabel:
            x = left_edge - LABEL_PAD_PT * PT
            texts.append(
                Text(
                    x,
                    0.5 * (frame.y0 + frame.y1),
                    self.ylabel,
                    ha="right",
                    va="center",
                    rotation=90,
                    css="ylabel",
                )
            )
        if self.title:
            texts.append(
                Text(
                    0.5 * (frame.x0 + frame.x1),
                    frame.y0 - TITLE_PAD_PT * PT,
                    self.title,
                    size_pt=self.title_pt,
                    va="bottom",
                    css="title",
                )
            )
        for x, y, content, coords, options in self.texts:
            if coords == "axes":
                px, py = frame.x0 + x * frame.width, frame.y1 - y * frame.height
            elif coords == "xaxis":
                px = float(self.to_pixels(np.array([x]), np.array([1.0]))[0][0])
                py = frame.y1 - y * frame.height
            else:
                pxa, pya = self.to_pixels(np.array([x]), np.array([y]))
                px, py = float(pxa[0]), float(pya[0])
            # options: Text's keywords as text() took them (a wrong key is a TypeError)
            text = Text(px, py, content, css="annotation", **options)  # type: ignore[arg-type]
            out.append(text.svg())
        if self.legend_loc:
            out.append(self._legend(frame))

    def _pixels(self, series: _Series) -> tuple[Array, Array, Array]:
        """A series in figure pixels, and where it is finite (NaN, inf, <= 0 on log axes)."""
        px, py = self.to_pixels(series.x, series.y)
        x, y = self.x.forward(series.x), self.y.forward(series.y)
        seen = np.isfinite(x) & np.isfinite(y)
        for axis, values in ((self.x, x), (self.y, y)):
            if axis.scale == "log":  # -1000: forward's stand-in for a value <= 0
                seen &= values > -999.0
        return px, py, seen

    def _draw(
        self,
        artist: _Series | _RefLine | _Fill,
        frame: Box,
        out: list[str],
        pixels: tuple[Array, Array, Array] | None,
        path: str,
    ) -> None:
        """One artist's SVG; a series comes with its pixels and its reduced path."""
        if isinstance(artist, _Fill):
            px, py = self.to_pixels(artist.x, artist.y)
            points = " ".join(
                f"{_num(a)},{_num(b)}" for a, b in zip(px.tolist(), py.tolist(), strict=True)
            )
            out.append(
                f'<path class="fill" d="M{points}Z" fill="{color(artist.color)}" stroke="none"/>'
            )
            return
        style = artist.style
        if isinstance(artist, _RefLine):
            if artist.horizontal:
                p = float(self.to_pixels(np.array([1.0]), np.array([artist.value]))[1][0])
                d = f"M{_num(frame.x0)},{_num(p)}H{_num(frame.x1)}"
            else:
                p = float(self.to_pixels(np.array([artist.value]), np.array([1.0]))[0][0])
                d = f"M{_num(p)},{_num(frame.y0)}V{_num(frame.y1)}"
            out.append(f'<path class="refline" d="{d}" fill="none" {style.stroke()}/>')
            return
        assert pixels is not None
        px, py, finite = pixels
        if style.dash is not None:
            out.append(
                f'<path class="curve" d="{path}" fill="none" '
                f'stroke-linejoin="round" {style.stroke()}/>'
            )
        if style.marker is not None:
            d = marker_path(style.marker, px[finite], py[finite], style.size * PT)
            out.append(f'<path class="markers" d="{d}" {style.marker_attrs()}/>')

    def _legend(self, frame: Box) -> str:
        """The legend of the labelled series and lines, in the order they were added."""
        entries = [a.style for a in self.artists if not isinstance(a, _Fill) and a.style.label]
        if not entries:
            return ""
        em = LEGEND_PT * PT
        text_w = max(text_width(s.label or "", LEGEND_PT) for s in entries)
        width = (0.4 + 2.0 + 0.8 + 0.4) * em + text_w
        height = (2 * 0.4 + len(entries) + 0.5 * (len(entries) - 1)) * em
        gap = 0.5 * em
        vertical, horizontal = (self.legend_loc or "upper left").split()
        x0 = frame.x0 + gap if horizontal == "left" else frame.x1 - gap - width
        y0 = frame.y0 + gap if vertical == "upper" else frame.y1 - gap - height
        out = [
            f'<g class="legend"><rect x="{_num(x0)}" y="{_num(y0)}" width="{_num(width)}" '
            f'height="{_num(height)}" rx="{_num(0.2 * em)}" fill="#ffffff" fill-opacity="0.85" '
            'stroke="#cccccc" stroke-width="1"/>'
        ]
        for i, style in enumerate(entries):
            middle = y0 + (0.4 + 0.5 + 1.5 * i) * em
            hx0, hx1 = x0 + 0.4 * em, x0 + 2.4 * em
            if style.dash is not None:
                out.append(
                    f'<path d="M{_num(hx0)},{_num(middle)}H{_num(hx1)}" fill="none" '
                    f"{style.stroke()}/>"
                )
            if style.marker is not None:
                d = marker_path(
                    style.marker, np.array([0.5 * (hx0 + hx1)]), np.array([middle]), style.size * PT
                )
                out.append(f'<path d="{d}" {style.marker_attrs()}/>')
            out.append(
                Text(
                    hx1 + 0.8 * em,
                    middle,
                    style.label or "",
                    size_pt=LEGEND_PT,
                    ha="left",
                    va="center",
                    css="legend",
                ).svg()
            )
        out.append("</g>")
        return "".join(out)


def polyline_paths(curves: Sequence[tuple[Array, Array, Array]]) -> list[str]:
    """Path data of polylines (px, py, finite mask), each broken where it is not finite,
    reduced (:func:`reduce_polyline`, all pieces of all curves in one call, their ends
    kept) and written with DECIMALS decimals."""
    pieces: list[tuple[int, Array, Array]] = []
    for k, (px, py, finite) in enumerate(curves):
        index = np.flatnonzero(finite)
        for piece in np.split(index, np.flatnonzero(np.diff(index) > 1) + 1):
            if piece.size:
                pieces.append((k, px[piece], py[piece]))
    out = [""] * len(curves)
    if not pieces:
        return out
    x = np.concatenate([p[1] for p in pieces])
    y = np.concatenate([p[2] for p in pieces])
    ends = np.cumsum([p[1].size for p in pieces])
    kept = np.zeros(x.size, dtype=bool)
    kept[ends - 1] = True
    kept[ends[:-1]] = True
    keep = reduce_polyline(x, y, kept=kept)
    bounds = np.searchsorted(keep, np.concatenate([[0], ends]))
    for (k, _, _), lo, hi in zip(pieces, bounds[:-1], bounds[1:], strict=True):
        chosen = keep[lo:hi]
        out[k] += "M" + " ".join(map(_PAIR.format, x[chosen].tolist(), y[chosen].tolist()))
    return out


class Ids:
    """Element ids of one figure: its prefix and a counter (unique in a page of figures)."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.count = 0

    def next(self, kind: str) -> str:
        self.count += 1
        return f"{self.prefix}-{kind}{self.count}"


class Figure:
    """A figure of ``width_in`` x ``height_in`` inches: panels, a title, free texts.

    ``ident`` prefixes the ids of the SVG's elements, so that figures put inline in one
    page do not share ids (clip paths are referenced by id)."""

    def __init__(self, width_in: float, height_in: float, ident: str) -> None:
        self.width = round(width_in * PX_PER_IN)
        self.height = round(height_in * PX_PER_IN)
        self.ident = ident
        self.panels: list[Panel] = []
        self.suptitle: str | None = None

    def panel(self, box: Box, sharex: Panel | None = None) -> Panel:
        return Panel(self, box, sharex)

    def layout(self) -> tuple[list[tuple[list[str], list[Text]]], list[Text]]:
        """Per panel (its SVG elements, its texts outside the axes: tick and axis labels,
        title), and the figure's own texts (the title), every place computed: what
        :meth:`svg` writes and what the tests measure."""
        ids = Ids(self.ident)
        panels = []
        for panel in self.panels:
            body: list[str] = []
            texts: list[Text] = []
            panel._render(ids, body, texts)
            panels.append((body, texts))
        own = []
        if self.suptitle:
            own.append(
                Text(
                    0.5 * self.width,
                    0.02 * self.height,
                    self.suptitle,
                    size_pt=10.8,
                    va="top",
                    css="suptitle",
                )
            )
        return panels, own

    def svg(self) -> str:
        """The figure as an SVG document (a string, the same on every run): one group
        per panel, then the figure's title."""
        panels, own = self.layout()
        out = [
            f'<svg xmlns="{SVG_NAMESPACE}" width="{self.width}" '
            f'height="{self.height}" viewBox="0 0 {self.width} {self.height}" '
            f'font-family="{FONT_FAMILY}" id="{self.ident}">',
            f'<rect width="{self.width}" height="{self.height}" fill="#ffffff"/>',
        ]
        for body, texts in panels:
            out += ['<g class="axes">', *body, *(t.svg() for t in texts), "</g>"]
        out += [*(t.svg() for t in own), "</svg>\n"]
        return "".join(out)
