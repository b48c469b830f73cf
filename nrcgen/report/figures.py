"""Plots of a design (SVG text), for the report.

Every plot is a function of the analysis objects
(:class:`~nrcgen.fixed.design_analysis.DesignAnalysis` and plain data from the caller),
drawn with :mod:`nrcgen.report.svgplot` (no matplotlib) and returned as an SVG document:
vector figures, crisp at any zoom, with searchable text, the same bytes on every run (fixed
number formats, no date or software metadata).

:func:`all_plots` makes every plot whose data is there, :func:`plot_caption` says what
each shows; :func:`nrcgen.report.html.render_html` puts them into report.html.
"""

from __future__ import annotations

import cmath
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from nrcgen.analysis.continuous import loop_responses
from nrcgen.analysis.sampled import sampled_loop_responses
from nrcgen.controller.sections import DiscreteController, DiscreteDesign, Part
from nrcgen.design.schema import Design
from nrcgen.fixed.design_analysis import DesignAnalysis
from nrcgen.fixed.gamma import width_sweep
from nrcgen.fixed.quantize import fixed_controller
from nrcgen.lti.plant import plant_response, sampled_plant
from nrcgen.report.svgplot import SVG_NAMESPACE, Box, Figure, Panel, ScaleKind, grid, span

if TYPE_CHECKING:
    from nrcgen.sim.switching import BankSwitch, BankSwitching

Array = np.ndarray

#: The lowest frequency of the loop plots (Hz): low enough to show the slow pole of a
#: gamma ~ 1 inner loop; the section Bode plots start at SECTION_F_MIN_HZ.
LOOP_F_MIN_HZ = 1e-2
SECTION_F_MIN_HZ = 1e-1
POINTS_PER_DECADE = 300
#: Relative deviations below this are drawn at this value (log axes cannot show zero).
DEVIATION_FLOOR = 1e-17
#: dB axes are scaled to the curves below this fraction of Nyquist (see _scale_db).
DB_SCALE_FRACTION = 0.9
#: Stimulus segments shorter than this fraction of the trace get a line but no label.
SEGMENT_LABEL_FRACTION = 0.02
CONTINUOUS = {"color": "black", "dash": "-", "label": "continuous design"}
FLOAT = {"color": "tab:blue", "dash": "--", "label": "sampled, float controller"}
FIXED = {"color": "tab:red", "dash": ":", "label": "sampled, fixed-point controller"}
WHOLE_CONTROLLER: dict[str, Part] = {"C_t": "tracker", "C_d": "damping"}
#: The plant variants' colours (sampled loop, fixed-point controller), in turn.
VARIANT_COLORS = ("tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:olive", "tab:cyan")


def variant_style(index: int, name: str) -> dict[str, Any]:
    """How the ``index``-th plant variant's sampled fixed-point response is drawn."""
    color = VARIANT_COLORS[index % len(VARIANT_COLORS)]
    label = f"plant {name}, fixed"
    return {"color": color, "dash": "-", "width": 0.9, "label": label, "zorder": 1.5}


# ---------------------------------------------------------------------------------------
# Rendering


def _figure(
    ident: str,
    width_in: float,
    height_in: float,
    rows: int = 1,
    cols: int = 1,
    *,
    left: float = 0.85,
    right: float = 0.2,
    top: float = 0.45,
    bottom: float = 0.55,
    hgap: float = 0.15,
    wgap: float = 0.8,
    height_ratios: Sequence[float] | None = None,
    width_ratios: Sequence[float] | None = None,
) -> tuple[Figure, list[list[Box]]]:
    """A figure and the cells of its ``rows`` x ``cols`` grid: margins (inches from the
    figure's edges) and gaps between the cells set by hand, for fixed figure sizes."""
    figure = Figure(width_in, height_in, ident)
    cells = grid(
        width_in,
        height_in,
        rows,
        cols,
        left=left,
        right=right,
        top=top,
        bottom=bottom,
        hgap=hgap,
        wgap=wgap,
        height_ratios=height_ratios,
        width_ratios=width_ratios,
    )
    return figure, cells


def _shared_x(figure: Figure, cells: Sequence[Box], scale: ScaleKind = "log") -> list[Panel]:
    """Panels in ``cells`` sharing one x axis (tick labels on the lowest of a column)."""
    first = figure.panel(cells[0])
    first.set_xscale(scale)
    return [first, *(figure.panel(cell, sharex=first) for cell in cells[1:])]


def svg_size(svg: str) -> tuple[int, int]:
    """(width, height) in pixels from an SVG document's root element."""
    match = _SVG_SIZE.match(svg)
    if match is None:
        raise ValueError("not an SVG document of nrcgen.report.svgplot")
    return int(match.group(1)), int(match.group(2))


_SVG_SIZE = re.compile(rf'^<svg xmlns="{re.escape(SVG_NAMESPACE)}" width="(\d+)" height="(\d+)"')


def frequency_grid_hz(design: Design, f_min_hz: float = LOOP_F_MIN_HZ) -> Array:
    """Log grid from ``f_min_hz`` (at least a measured plant's first point) to just below
    Nyquist, POINTS_PER_DECADE per decade."""
    f_max = design.nyquist_hz * (1.0 - 1e-9)
    if design.plant.frf is not None:
        f_min_hz = max(f_min_hz, design.plant.frf.points.freq_hz[0] * (1.0 + 1e-9))
    decades = math.log10(f_max / f_min_hz)
    count = max(100, int(decades * POINTS_PER_DECADE))
    return np.logspace(math.log10(f_min_hz), math.log10(f_max), count)


def _db(values: Array) -> Array:
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.abs(values))


def _phase_deg(values: Array, near: Array | None = None) -> Array:
    """Unwrapped phase (deg) starting in (-180, 180], or on the 360-branch of ``near``."""
    phase = np.degrees(np.unwrap(np.angle(values)))
    if near is None:
        start = 180.0 - (180.0 - phase[0]) % 360.0
    else:
        start = near[0] + (phase[0] - near[0] + 180.0) % 360.0 - 180.0
    return phase + (start - phase[0])


def _deviation(values: Array, reference: Array) -> Array:
    """|values/reference - 1|, floored at DEVIATION_FLOOR."""
    with np.errstate(divide="ignore", invalid="ignore"):
        dev = np.abs(values / reference - 1.0)
    return np.maximum(np.nan_to_num(dev, nan=DEVIATION_FLOOR), DEVIATION_FLOOR)


def _scale_db(ax: Panel, freq_hz: Array, curves: Sequence[Array], nyquist_hz: float) -> None:
    """y limits of a dB plot from the curves below DB_SCALE_FRACTION of Nyquist: the
    zeros that discretization puts at z = -1 (Nyquist) would squash the rest. Flat curves
    (an all-pass) get +-1 dB around them."""
    band = freq_hz <= DB_SCALE_FRACTION * nyquist_hz
    values = np.concatenate([np.asarray(c)[band] for c in curves])
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    lo, hi = float(values.min()), float(values.max())
    if hi - lo < 1.0:
        middle = 0.5 * (hi + lo)
        lo, hi = middle - 1.0, middle + 1.0
    pad = 0.05 * (hi - lo)
    ax.set_ylim(lo - pad, hi + pad)


def _mark_f1(ax: Panel, design: Design) -> None:
    ax.axvline(design.plant.modes[0].freq_hz, color="0.6", width=0.8, dash="-.")


# ---------------------------------------------------------------------------------------
# 1. Controller sections: continuous vs discrete float vs fixed point


@dataclass(frozen=True)
class BodeData:
    """One section (or a whole controller) at ``freq_hz``: the three responses."""

    name: str
    freq_hz: Array
    continuous: Array
    discrete: Array
    fixed: Array


def section_names(analysis: DesignAnalysis) -> list[str]:
    """The design's sections in cascade order, then the whole controllers C_t and C_d."""
    return [*analysis.fixed.design.section_names, *WHOLE_CONTROLLER]


def bode_data(analysis: DesignAnalysis, name: str, freq_hz: Array | None = None) -> BodeData:
    """Responses of section ``name`` (or ``"C_t"``/``"C_d"``: the product of the tracker /
    damping sections): continuous num/den at jw, the float discrete section
    (:class:`~nrcgen.controller.sections.DiscreteDesign`) and the quantized one
    (:func:`~nrcgen.fixed.quantize.fixed_controller`) at z = e^{jwT}."""
    design = analysis.fixed.design
    f = frequency_grid_hz(design, SECTION_F_MIN_HZ) if freq_hz is None else np.asarray(freq_hz)
    w = 2.0 * math.pi * f
    parts = analysis.discretized.sections
    ideal = analysis.discretized.controller
    quantized = fixed_controller(analysis.fixed)
    if name in WHOLE_CONTROLLER:
        part = WHOLE_CONTROLLER[name]
        index = 0 if part == "tracker" else 1
        cont = parts.response(part, w)
        return BodeData(name, f, cont, ideal.response(w)[index], quantized.response(w)[index])
    if name not in parts.names:
        raise KeyError(f"no section {name!r}; this design has {', '.join(parts.names)}")
    i = parts.names.index(name)
    disc = (*ideal.tracker, *ideal.damping)[i]
    fix = (*quantized.tracker, *quantized.damping)[i]
    cont = parts.items[i].response(1j * w)
    return BodeData(name, f, cont, disc.frequency_response(w), fix.frequency_response(w))


def section_bode_plot(analysis: DesignAnalysis, name: str) -> str:
    """Bode plot (dB, deg vs Hz up to Nyquist) of one section or C_t / C_d: continuous,
    float discrete and fixed point, with their relative deviations."""
    data = bode_data(analysis, name)
    design = analysis.fixed.design
    title = {"C_t": "tracking controller C_t", "C_d": "damping controller C_d (NRC)"}.get(
        name, f"section {name}"
    )
    fig, cells = _figure(f"bode_{name}", 8.0, 7.5, 3, left=0.85, height_ratios=[3, 2, 2])
    mag, phase, dev = _shared_x(fig, [row[0] for row in cells])
    dev.set_yscale("log")
    f = data.freq_hz
    cont_phase = _phase_deg(data.continuous)
    for values, style in (
        (data.continuous, CONTINUOUS),
        (data.discrete, FLOAT),
        (data.fixed, FIXED),
    ):
        mag.plot(f, _db(values), **style)
    _scale_db(
        mag, f, [_db(v) for v in (data.continuous, data.discrete, data.fixed)], design.nyquist_hz
    )
    phase.plot(f, cont_phase, **CONTINUOUS)
    phase.plot(f, _phase_deg(data.discrete, cont_phase), **FLOAT)
    phase.plot(f, _phase_deg(data.fixed, cont_phase), **FIXED)
    dev.plot(
        f,
        _deviation(data.discrete, data.continuous),
        color=FLOAT["color"],
        label="|H_float / H_continuous - 1| (discretization)",
    )
    dev.plot(
        f,
        _deviation(data.fixed, data.discrete),
        color=FIXED["color"],
        label="|H_fixed / H_float - 1| (coefficient quantization)",
    )
    for ax in (mag, phase, dev):
        _mark_f1(ax, design)
    mag.ylabel = "magnitude (dB)"
    phase.ylabel = "phase (deg)"
    dev.ylabel = "relative deviation"
    dev.xlabel = "frequency (Hz); dash-dot: first mode f1; axis ends at Nyquist"
    dev.set_xlim(f[0], design.nyquist_hz)
    mag.legend_loc = "lower left"
    dev.legend_loc = "upper left"
    fig.suptitle = f"{design.name}: {title}, T = {design.sample_time_s:g} s"
    return fig.svg()


# ---------------------------------------------------------------------------------------
# 2. Plant, inner loop and its poles; 3. dual-loop functions


def _sampled(design: Design, controller: DiscreteController, omega: Array) -> dict[str, Array]:
    """The loop functions at z = e^{jwT} (sampled plant), those of analysis.loop_responses;
    a measured plant's are NaN (not drawn) outside its data."""
    frf = design.plant.frf
    if frf is None:
        return sampled_loop_responses(design, controller)(omega)
    inside = (omega >= frf.points.omega_rad_s[0]) & (omega <= frf.points.omega_rad_s[-1])
    found = sampled_loop_responses(design, controller)(omega[inside])
    out = {}
    for key, values in found.items():
        full = np.full(omega.shape, np.nan, dtype=complex)
        full[inside] = values
        out[key] = full
    return out


def loop_data(analysis: DesignAnalysis, freq_hz: Array | None = None) -> dict[str, Any]:
    """``freq_hz`` and the loop functions (G, C_t, C_d, G_d, L, T_yr, S_yn, PS_yd,
    T_xr_prime, S_xn) of the ``continuous`` design (exact delay), the sampled loop with
    the ``float`` discrete controller and with the ``fixed`` (quantized) controller, and
    ``variants``: per plant variant, its sampled loop with the fixed-point controller.
    Default grid: the loop plots' (:func:`frequency_grid_hz`)."""
    design = analysis.fixed.design
    f = np.asarray(frequency_grid_hz(design) if freq_hz is None else freq_hz)
    w = 2.0 * math.pi * f
    quantized = fixed_controller(analysis.fixed)
    return {
        "freq_hz": f,
        "continuous": loop_responses(design, w, parts=analysis.discretized.sections),
        "float": _sampled(design, analysis.discretized.controller, w),
        "fixed": _sampled(design, quantized, w),
        "variants": {
            variant.name: _sampled(variant.design, quantized, w) for variant in analysis.variants
        },
    }


def inner_loop_magnitude_plot(analysis: DesignAnalysis, data: dict[str, Any] | None = None) -> str:
    """|G| and |G_d| (paper Figs. 8/10): continuous exact, sampled float and fixed.
    ``data``: :func:`loop_data` on its default grid when already computed."""
    design = analysis.fixed.design
    data = loop_data(analysis) if data is None else data
    f = data["freq_hz"]
    fig, cells = _figure("inner_loop_magnitude", 8.0, 6.5, 2, top=0.65, height_ratios=[3, 1.4])
    top, bottom = _shared_x(fig, [row[0] for row in cells])
    bottom.set_yscale("log")
    top.plot(f, _db(data["continuous"]["G"]), color="0.55", label="|G| continuous")
    top.plot(f, _db(data["float"]["G"]), color="0.55", dash="--", label="|G| sampled (ZOH)")
    top.plot(f, _db(data["continuous"]["G_d"]), **{**CONTINUOUS, "label": "|G_d| continuous"})
    top.plot(f, _db(data["float"]["G_d"]), **{**FLOAT, "label": "|G_d| sampled, float"})
    top.plot(f, _db(data["fixed"]["G_d"]), **{**FIXED, "label": "|G_d| sampled, fixed"})
    variants = data.get("variants", {})
    for index, (name, loops) in enumerate(variants.items()):
        top.plot(f, _db(loops["G_d"]), **variant_style(index, name))
    _scale_db(
        top,
        f,
        [_db(data[kind][key]) for kind in ("continuous", "float", "fixed") for key in ("G", "G_d")]
        + [_db(loops["G_d"]) for loops in variants.values()],
        design.nyquist_hz,
    )
    bottom.plot(
        f,
        _deviation(data["fixed"]["G_d"], data["float"]["G_d"]),
        color=FIXED["color"],
        label="|G_d,fixed / G_d,float - 1|",
    )
    for ax in (top, bottom):
        _mark_f1(ax, design)
    top.ylabel = "magnitude (dB)"
    bottom.ylabel = "relative deviation"
    bottom.xlabel = "frequency (Hz); dash-dot: first mode f1"
    bottom.set_xlim(f[0], design.nyquist_hz)
    top.legend_loc = "lower left"
    bottom.legend_loc = "upper right"
    gamma = analysis.gamma
    fig.suptitle = (
        f"{design.name}: plant G, inner loop G_d = G/(1 + G C_d)\n"
        f"gamma = {design.gamma:.7g}, gamma_eff (fixed point) = {gamma.gamma_effective:.10g}"
    )
    return fig.svg()


#: A measured response is drawn with at most this many of its points (evenly by index).
MEASURED_PLOT_POINTS = 2500


def measured_plant_plot(analysis: DesignAnalysis) -> str | None:
    """A measured plant (issue 16): |G| and the phase of the data (every point) and of the
    model (given or fitted: the time domain's), and the model's relative error against the
    data; None without data."""
    design = analysis.fixed.design
    frf = design.plant.frf
    if frf is None:
        return None
    points = frf.points
    keep = np.unique(np.linspace(0, len(points.freq_hz) - 1, MEASURED_PLOT_POINTS).astype(int))
    f = np.asarray(points.freq_hz)[keep]
    data = points.response[keep]
    model = plant_response(design.plant.model, 2.0 * math.pi * f)
    fig, cells = _figure("measured_plant", 8.0, 7.5, 3, left=0.85, height_ratios=[3, 2, 2])
    mag, phase, dev = _shared_x(fig, [row[0] for row in cells])
    dev.set_yscale("log")
    data_phase = _phase_deg(data)
    mag.plot(f, _db(data), color="0.35", width=1.6, label="|G| measured (the points)")
    mag.plot(f, _db(model), **{**FIXED, "label": "|G| model (time domain)"})
    phase.plot(f, data_phase, color="0.35", width=1.6, label="measured")
    phase.plot(f, _phase_deg(model, data_phase), **{**FIXED, "label": "model"})
    dev.plot(f, _deviation(model, data), color=FIXED["color"], label="|G_model / G_measured - 1|")
    _scale_db(mag, f, [_db(data), _db(model)], f[-1])
    for ax in (mag, phase, dev):
        _mark_f1(ax, design)
        ax.axvline(design.nyquist_hz, color="0.6", width=0.8, dash="--")
    mag.ylabel = "magnitude (dB)"
    phase.ylabel = "phase (deg)"
    dev.ylabel = "relative error"
    dev.xlabel = "frequency (Hz); dash-dot: first mode f1; dashed: Nyquist"
    dev.set_xlim(f[0], f[-1])
    mag.legend_loc = "lower left"
    dev.legend_loc = "upper left"
    shown = "" if len(f) == len(points.freq_hz) else f", {len(f)} drawn"
    fig.suptitle = f"{design.name}: measured plant ({len(points.freq_hz)} points{shown}), its model"
    return fig.svg()


def _zeros_z(design: Design, controller: DiscreteController) -> Array:
    """Finite z-plane zeros of the sampled inner loop G_d."""
    inner = sampled_plant(design).system().feedback(controller.damping_ss())
    return inner.zeros()


def _as_complex(pairs: Sequence[Sequence[float]]) -> Array:
    """[[re, im], ...] (the report's pole lists) as a complex array."""
    return np.array([complex(x, y) for x, y in pairs], dtype=complex)


def _pole_zero(
    ax: Panel, poles: dict[str, Array], zeros: dict[str, Array], box: tuple[float, ...]
) -> int:
    """Poles (x) and zeros (o), float and fixed, inside ``box`` = (x0, x1, y0, y1); returns
    how many zeros fall outside it."""
    x0, x1, y0, y1 = box
    outside = 0
    for key, style in (("float", FLOAT), ("fixed", FIXED)):
        size = 44 if key == "float" else 16
        p, z = poles[key], zeros[key]
        ax.scatter(p.real, p.imag, marker="x", color=style["color"], s=size, label=f"poles, {key}")
        inside = (z.real >= x0) & (z.real <= x1) & (z.imag >= y0) & (z.imag <= y1)
        outside = max(outside, int(np.count_nonzero(~inside)))
        ax.scatter(
            z.real[inside],
            z.imag[inside],
            marker="o",
            filled=False,
            color=style["color"],
            s=size,
            label=f"zeros, {key}",
        )
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    return outside


def inner_loop_poles_plot(analysis: DesignAnalysis) -> str:
    """Pole-zero map of the sampled inner loop, float vs fixed: the unit disc, a zoom on
    the resonant pair and one at z = 1 on the slow pole."""
    design = analysis.fixed.design
    t = design.sample_time_s
    float_loop = analysis.discrete.inner_loop
    fixed_loop = analysis.fixed_loops.inner_loop
    poles = {
        "float": _as_complex(float_loop.poles_z),
        "fixed": _as_complex(fixed_loop.poles_z),
    }
    zeros = {
        "float": _zeros_z(design, analysis.discretized.controller),
        "fixed": _zeros_z(design, fixed_controller(analysis.fixed)),
    }
    fig, cells = _figure(
        "inner_loop_poles",
        11.0,
        7.0,
        2,
        2,
        left=0.75,
        top=0.95,
        bottom=0.55,
        hgap=0.8,
        wgap=0.8,
        width_ratios=[1.25, 1],
    )
    full = fig.panel(span(cells[0][0], cells[1][0]))
    theta = np.linspace(0.0, 2.0 * math.pi, 721)
    full.plot(np.cos(theta), np.sin(theta), color="0.4", width=0.8)
    limit = 1.25
    outside = _pole_zero(full, poles, zeros, (-limit, limit, -limit, limit))
    full.equal_aspect = True
    full.xlabel = "Re z"
    full.ylabel = "Im z"
    note = f"\n({outside} zero(s) outside this view)" if outside else ""
    full.title = f"sampled inner loop G_d and the unit circle{note}"
    full.legend_loc = "lower left"

    resonant = fig.panel(cells[0][1])
    pair = _as_complex(fixed_loop.resonant_poles_z)
    upper = pair[int(np.argmax(pair.imag))]
    reach = max(0.12, 1.5 * (1.0 - abs(upper)))
    box = (upper.real - reach, upper.real + reach, upper.imag - reach, upper.imag + reach)
    arc = np.linspace(0.0, math.pi, 4001)
    resonant.plot(np.cos(arc), np.sin(arc), color="0.4", width=0.8)
    _pole_zero(resonant, poles, zeros, box)
    resonant.equal_aspect = True
    resonant.xlabel = "Re z"
    resonant.ylabel = "Im z"
    resonant.title = (
        "zoom on the resonant pair (first mode)\ndamping ratio "
        f"{float_loop.resonant_damping_ratio:.6g} float, "
        f"{fixed_loop.resonant_damping_ratio:.6g} fixed"
    )

    zoom = fig.panel(cells[1][1])
    slow = {
        "float": complex(*float_loop.slow_pole_z),
        "fixed": complex(*fixed_loop.slow_pole_z),
    }
    cont_slow = cmath.exp(complex(*analysis.continuous.inner_loop.slow_pole_rad_s) * t)
    reach = max(max(abs(1.0 - p.real) for p in (*slow.values(), cont_slow)), 1e-12)
    zoom_theta = np.linspace(-1.5 * reach, 1.5 * reach, 201)
    # the unit circle near z = 1: Re z - 1 = -2 sin^2(theta/2) (no cancellation)
    zoom.plot(-2.0 * np.sin(zoom_theta / 2.0) ** 2, np.sin(zoom_theta), color="0.4", width=0.8)
    for key, style in (("float", FLOAT), ("fixed", FIXED)):
        zoom.scatter(
            [slow[key].real - 1.0],
            [slow[key].imag],
            marker="x",
            color=style["color"],
            s=44 if key == "float" else 16,
            label=key,
        )
    zoom.scatter(
        [cont_slow.real - 1.0],
        [cont_slow.imag],
        marker="+",
        color="black",
        s=60,
        label="continuous slow pole, z = e^{sT}",
    )
    zoom.set_xlim(-2.0 * reach, 0.6 * reach)
    zoom.set_ylim(-1.0 * reach, 1.0 * reach)
    zoom.x.sci = zoom.y.sci = True
    zoom.xlabel = "Re z - 1"
    zoom.ylabel = "Im z"
    zoom.title = "zoom at z = 1: the slow (near-integrator) pole"
    lines = []
    for key, loop in (("float", float_loop), ("fixed", fixed_loop)):
        tau = loop.time_constant_s
        tau_text = "-" if tau is None else f"{tau:.6g} s"
        lines.append(
            f"{key}: z = {loop.slow_pole_z[0]:.10g}, "
            f"{loop.slow_pole_hz:.6g} Hz, tau = {tau_text}, stable: "
            f"{'yes' if loop.stable else 'no'}"
        )
    zoom.text(0.02, 0.03, "\n".join(lines), "axes", size_pt=7.0, ha="left", va="bottom", frame=True)
    zoom.legend_loc = "upper left"
    fig.suptitle = f"{design.name}: inner-loop poles (x) and zeros (o) in the z-plane"
    return fig.svg()


DUAL_LOOP_PANELS = (
    ("T_yr", "T_yr = G C_t / (1 + G (C_t + C_d)): reference to output"),
    ("S_yn", "S_yn = 1 / (1 + G (C_t + C_d)): sensitivity"),
    ("PS_yd", "PS_yd = G / (1 + G (C_t + C_d)): disturbance to output"),
    ("T_xr_prime", "T'_xr = (1 + G C_d) / (...): reference to error"),
    ("S_xn", "S_xn = -G (C_t + C_d) / (...): noise to error"),
    ("L", "L = C_t G_d: outer open loop"),
)


def dual_loop_plot(analysis: DesignAnalysis, data: dict[str, Any] | None = None) -> str:
    """|T_yr|, |S_yn|, |PS_yd|, |T'_xr|, |S_xn| (paper Figs. 16-18) and |L|: continuous,
    sampled float and sampled fixed point. ``data``: :func:`loop_data` on its default
    grid when already computed."""
    design = analysis.fixed.design
    data = loop_data(analysis) if data is None else data
    f = data["freq_hz"]
    fig, cells = _figure("dual_loop", 10.0, 10.0, 3, 2, top=0.6, hgap=0.38, wgap=0.8)
    axes = _shared_x(fig, [cell for row in cells for cell in row])
    for ax, (key, title) in zip(axes, DUAL_LOOP_PANELS, strict=True):
        ax.plot(f, _db(data["continuous"][key]), **CONTINUOUS)
        ax.plot(f, _db(data["float"][key]), **FLOAT)
        ax.plot(f, _db(data["fixed"][key]), **FIXED)
        variants = data.get("variants", {})
        for index, (name, loops) in enumerate(variants.items()):
            ax.plot(f, _db(loops[key]), **variant_style(index, name))
        _scale_db(
            ax,
            f,
            [_db(data[kind][key]) for kind in ("continuous", "float", "fixed")]
            + [_db(loops[key]) for loops in variants.values()],
            design.nyquist_hz,
        )
        _mark_f1(ax, design)
        ax.title = title
        ax.ylabel = "magnitude (dB)"
    axes[0].set_xlim(f[0], design.nyquist_hz)
    for level in (-3.0, 3.0):
        axes[0].axhline(level, color="0.6", width=0.7, dash=":")
    axes[-1].axhline(0.0, color="0.6", width=0.7, dash=":")
    for ax in axes[-2:]:
        ax.xlabel = "frequency (Hz)"
    axes[0].legend_loc = "lower left"
    fig.suptitle = (
        f"{design.name}: dual loop u = C_t (r - y) - C_d y "
        "(dash-dot: first mode f1; dotted: +-3 dB, 0 dB)"
    )
    return fig.svg()


# ---------------------------------------------------------------------------------------
# 4. gamma ~ 1: gamma_eff and the slow pole per coefficient width


@dataclass(frozen=True)
class SlowPole:
    """The inner-loop pole nearest z = 1: Re z, sigma = -Re(ln z / T) / 2 pi (Hz; > 0
    decays), and whether every pole of the loop is inside the unit circle."""

    z_real: float
    sigma_hz: float
    stable: bool


def _slow(poles: Array, sample_time_s: float) -> SlowPole:
    slow = complex(poles[int(np.argmin(np.abs(poles - 1.0)))])
    s = cmath.log(slow) / sample_time_s
    return SlowPole(slow.real, -s.real / (2.0 * math.pi), bool(np.all(np.abs(poles) < 1.0)))


@dataclass(frozen=True)
class SweepRow:
    """One width of :func:`gamma_sweep`: gamma_eff and the slow pole of both forms."""

    frac_bits: int
    gamma_effective: dict[str, float]  # "df1_round", "chosen"
    slow_pole: dict[str, SlowPole]


def gamma_sweep(discrete: DiscreteDesign) -> list[SweepRow]:
    """Per coefficient fraction width (the gamma table's 8..32 bits), for DF1 with every
    coefficient rounded to nearest and for the chosen all-pass form with k rounded toward
    zero: gamma_eff and the slow pole of the sampled first-order inner loop (as
    :func:`nrcgen.fixed.gamma.analyze_gamma` builds it: untamed NRC, exact ZOH plant).

    The slow pole is the inner-loop pole nearest z = 1 (:class:`SlowPole`); its sigma is
    positive for a decaying (stable) pole, negative for a growing one.
    """
    t = discrete.sample_time_s
    return [
        SweepRow(
            frac_bits=row.frac_bits,
            gamma_effective={
                "df1_round": row.df1_round_gamma_effective,
                "chosen": row.chosen_gamma_effective,
            },
            slow_pole={
                "df1_round": _slow(row.df1_round_poles_z, t),
                "chosen": _slow(row.chosen_poles_z, t),
            },
        )
        for row in width_sweep(discrete)
    ]


def _symlog(ax: Panel, values: Array, linthresh: float, step: int) -> None:
    """Symmetric log y axis with ticks at 0 and every ``step`` decades above linthresh."""
    ax.set_yscale("symlog", linthresh=linthresh)
    top = max(float(np.max(np.abs(values))) if values.size else 0.0, linthresh)
    first = math.floor(math.log10(linthresh)) + step
    last = math.ceil(math.log10(top))
    decades = [10.0**e for e in range(first, last + 1, step)]
    ax.y.ticks = [*(-d for d in reversed(decades)), 0.0, *decades]


def gamma_plot(analysis: DesignAnalysis) -> str:
    """gamma_eff, gamma_eff - gamma requested and the slow pole vs coefficient fraction
    bits: DF1 round-to-nearest vs the chosen all-pass form with k rounded toward zero."""
    design = analysis.fixed.design
    gamma = analysis.gamma
    rows = gamma_sweep(analysis.discretized)
    bits = np.array([r.frac_bits for r in rows], dtype=float)
    chosen_bits = gamma.k_format.frac
    requested = gamma.gamma_requested
    series = {
        "df1_round": {"color": "tab:orange", "marker": "o", "label": "DF1, round to nearest"},
        "chosen": {
            "color": "tab:blue",
            "marker": "s",
            "label": f"chosen: {gamma.nrc_structure}, k toward zero",
        },
    }
    spread: dict[str, list[float]] = {"middle": [], "bottom": []}
    fig, cells = _figure("gamma_matching", 8.0, 9.0, 3, left=0.95, top=0.6, hgap=0.38)
    top, middle, bottom = _shared_x(fig, [row[0] for row in cells], "linear")
    for key, style in series.items():
        g = np.array([r.gamma_effective[key] for r in rows], dtype=float)
        stable = np.array([r.slow_pole[key].stable for r in rows], dtype=bool)
        sigma = np.array([r.slow_pole[key].sigma_hz for r in rows], dtype=float)
        spread["middle"].extend(g - requested)
        spread["bottom"].extend(sigma)
        for ax, values in ((top, g), (middle, g - requested), (bottom, sigma)):
            ax.plot(bits, values, color=style["color"], width=0.9, label=style["label"])
            ax.scatter(
                bits[stable], values[stable], color=style["color"], marker=style["marker"], s=18
            )
            if np.any(~stable):
                ax.scatter(
                    bits[~stable],
                    values[~stable],
                    color="red",
                    marker="X",
                    s=50,
                    zorder=3.0,
                    label=f"{style['label']}: inner loop unstable",
                )
    top.axhline(1.0, color="black", width=1.0, dash="--", label="gamma = 1")
    top.axhline(requested, color="0.5", width=0.8, dash=":", label="gamma requested")
    middle.axhline(0.0, color="0.5", width=0.8, dash=":")
    middle.axhline(1.0 - requested, color="black", width=1.0, dash="--")
    bottom.axhline(0.0, color="black", width=1.0, dash="--")
    slow_z = complex(*analysis.fixed_loops.inner_loop.slow_pole_z)
    design_sigma = -(cmath.log(slow_z) / design.sample_time_s).real / (2.0 * math.pi)
    marks = (
        (top, gamma.gamma_effective),
        (middle, gamma.gamma_effective - requested),
        (bottom, design_sigma),
    )
    for ax, value in marks:
        ax.axvline(chosen_bits, color="tab:green", width=0.8)
        ax.scatter(
            [chosen_bits],
            [value],
            marker="*",
            s=160,
            color="tab:green",
            zorder=4.0,
            label=f"this design: {chosen_bits} fraction bits",
        )
    _symlog(middle, np.array(spread["middle"]), 1e-12, 3)
    _symlog(bottom, np.array(spread["bottom"]), 1e-3, 1)
    top.ylabel = "gamma_eff"
    middle.ylabel = "gamma_eff - gamma requested"
    bottom.ylabel = "slow pole -Re(s)/2pi (Hz)"
    top.title = "gamma_eff = -|G(0)| C_dq(z = 1); dashed: gamma = 1"
    middle.title = "distance to the requested gamma (dashed: gamma_eff = 1)"
    bottom.title = (
        "slow inner-loop pole (sampled loop; > 0 decays, < 0 grows; star: full fixed controller)"
    )
    bottom.xlabel = "coefficient fraction bits"
    top.legend_loc = "lower right"
    fig.suptitle = f"{design.name}: gamma ~ 1 in fixed point (paper Sec. IV-A-2)"
    return fig.svg()


# ---------------------------------------------------------------------------------------
# 5. u_fixed - u_float on the test vectors


def command_error_plot(analysis: DesignAnalysis, trace: Mapping[str, Any]) -> str:
    """u_fixed - u_float over time, its histogram and amplitude spectrum (command LSB),
    with the proven bound (the trace's: error_bound_command, with coefficient banks the one
    across switches)."""
    fixed = analysis.fixed
    design = fixed.design
    lsb = float(fixed.command_format.lsb)
    bound = float(trace["bound"]) / lsb
    time_s = np.asarray(trace["time_s"], dtype=float)
    error = np.asarray(trace["error"], dtype=float) / lsb
    fig, cells = _figure("command_error", 10.0, 7.5, 2, 2, top=0.6, hgap=0.8, wgap=0.85)
    ax = fig.panel(span(*cells[0]))
    ax.plot(time_s * 1e3, error, color="tab:blue", width=0.5)
    for level in (-bound, bound):
        ax.axhline(level, color="tab:red", dash="--", width=1.0)
    span_ms = (time_s[-1] - time_s[0]) * 1e3 if time_s.size > 1 else 1.0
    for segment in trace.get("segments", []):
        start = segment["start_s"] * 1e3
        ax.axvline(start, color="0.75", width=0.5)
        if (segment["stop_s"] - segment["start_s"]) * 1e3 < SEGMENT_LABEL_FRACTION * span_ms:
            continue
        ax.text(
            start,
            0.98,
            segment["name"].replace("worst_case:", "wc:"),
            "xaxis",
            rotation=90,
            size_pt=6.0,
            color="0.4",
            va="top",
            ha="left",
        )
    ax.set_ylim(-1.3 * bound, 1.3 * bound)
    ax.set_xlim(time_s[0] * 1e3, time_s[0] * 1e3 + span_ms)
    ax.xlabel = "time (ms)"
    ax.ylabel = "u_fixed - u_float (LSB)"
    peak = float(np.max(np.abs(error))) if error.size else 0.0
    ax.title = (
        f"test vectors: max |error| = {peak:.4g} LSB, proven bound {bound:.4g} LSB "
        "(red dashed); grey: stimulus segments"
    )
    hist = fig.panel(cells[1][0])
    hist.set_yscale("log")
    edges = np.linspace(-1.05 * bound, 1.05 * bound, 85)
    counts, _ = np.histogram(error, bins=edges)
    hist.step_fill(edges, counts.astype(float), "tab:blue")
    for level in (-bound, bound):
        hist.axvline(level, color="tab:red", dash="--", width=1.0)
    hist.xlabel = "u_fixed - u_float (LSB)"
    hist.ylabel = "samples"
    hist.title = f"histogram ({error.size} samples)"
    spectrum = fig.panel(cells[1][1])
    spectrum.set_xscale("log")
    spectrum.set_yscale("log")
    if error.size >= 2:
        window = np.hanning(error.size)
        amplitude = 2.0 * np.abs(np.fft.rfft(error * window)) / max(window.sum(), 1e-300)
        freq = np.fft.rfftfreq(error.size, design.sample_time_s)
        spectrum.plot(
            freq[1:], np.maximum(amplitude[1:], DEVIATION_FLOOR), color="tab:blue", width=0.6
        )
        spectrum.set_xlim(freq[1], design.nyquist_hz)
    spectrum.xlabel = "frequency (Hz)"
    spectrum.ylabel = "amplitude (LSB, Hann window)"
    spectrum.title = "spectrum"
    fig.suptitle = (
        f"{design.name}: bit-true minus float command "
        f"(1 LSB = {lsb:g}; {fixed.rounding.value}, {fixed.overflow.value})"
    )
    return fig.svg()


# ---------------------------------------------------------------------------------------
# 6. Sine tracking (data from the closed-loop experiments)


def _trace_for(tracking: Mapping[str, Any], frequency: Any) -> Mapping[str, Any]:
    traces = tracking["traces"]
    for key in (frequency, str(frequency), float(frequency)):
        if key in traces:
            return traces[key]
    raise KeyError(f"no trace for {frequency!r} Hz")


def tracking_plot(tracking: Mapping[str, Any]) -> str:
    """Reference and output vs time, one panel per frequency (paper Fig. 20 style)."""
    frequencies = list(tracking["frequencies_hz"])
    rows = max(len(frequencies), 1)
    # right: room for half a time label like "1980.50" at the axis end (a short window late
    # in a long run needs two decimals on four digits)
    fig, cells = _figure(
        "tracking", 9.0, 1.0 + 2.2 * rows, rows, left=0.75, right=0.45, top=0.6, hgap=0.55
    )
    axes = [fig.panel(row[0]) for row in cells]
    for ax, frequency in zip(axes, frequencies, strict=False):
        trace = _trace_for(tracking, frequency)
        t_ms = np.asarray(trace["time_s"], dtype=float) * 1e3
        ax.plot(t_ms, trace["reference"], color="black", dash="--", label="reference")
        others = [k for k in trace if k not in ("time_s", "reference")]
        for key, color in zip(
            others, ("tab:blue", "tab:red", "tab:green", "tab:purple"), strict=False
        ):
            ax.plot(t_ms, trace[key], color=color, width=1.0, label=key)
        ax.title = f"{float(frequency):g} Hz"
        ax.ylabel = "position"
        ax.legend_loc = "upper right"
    axes[-1].xlabel = "time (ms)"
    fig.suptitle = "sine tracking: reference and output"
    return fig.svg()


TRACKING_COLUMNS = ("frequency_hz", "float_e_max", "float_e_rms", "fixed_e_max", "fixed_e_rms")
_ERROR_COLUMN = re.compile(r"^(?:(?P<a>.+)_e_(?P<sa>max|rms)|e_(?P<sb>max|rms)_(?P<b>.+))$")
_ENGINE_COLORS = {
    "float": "tab:blue",
    "fixed": "tab:red",
    "bittrue": "tab:red",
    "continuous": "black",
}


def tracking_error_columns(table: Sequence[Mapping[str, Any]]) -> list[tuple[str, str, str]]:
    """(column, statistic max|rms, engine) of every tracking-error column of the rows:
    ``<engine>_e_max`` / ``<engine>_e_rms`` or ``e_max_<engine>`` / ``e_rms_<engine>``."""
    keys: list[str] = []
    for row in table:
        keys.extend(k for k in row if k not in keys)
    out = []
    for key in keys:
        match = _ERROR_COLUMN.match(key)
        if match:
            stat = match.group("sa") or match.group("sb")
            engine = match.group("a") or match.group("b")
            out.append((key, stat, engine))
    return out


def tracking_error_plot(tracking: Mapping[str, Any]) -> str:
    """Tracking error (max and rms) vs frequency for every engine the table has (float,
    fixed point / bit-true, and predictions when given)."""
    table = list(tracking["table"])
    f = np.array([row["frequency_hz"] for row in table], dtype=float)
    columns = tracking_error_columns(table)
    others = iter(("tab:green", "tab:purple", "tab:brown", "tab:olive", "tab:cyan", "0.5"))
    colors: dict[str, str] = {}
    fig, cells = _figure("tracking_error", 8.0, 4.5, top=0.45)
    ax = fig.panel(cells[0][0])
    values_all = []
    for index, (key, stat, engine) in enumerate(columns):
        if engine not in colors:
            colors[engine] = _ENGINE_COLORS.get(engine) or next(others, "0.3")
        values = np.array(
            [math.nan if row.get(key) is None else row[key] for row in table], dtype=float
        )
        values_all.append(values[np.isfinite(values)])
        ax.plot(
            f,
            values,
            color=colors[engine],
            dash="-" if stat == "max" else "--",
            marker="os^vD<>"[index % 7],
            size=max(8 - index, 3),
            label=f"{engine}, {'max |e|' if stat == 'max' else 'rms e'}",
        )
    if f.size and np.all(f > 0):
        ax.set_xscale("log")
    finite = np.concatenate(values_all) if values_all else np.zeros(0)
    if finite.size and np.all(finite > 0):
        ax.set_yscale("log")
    ax.xlabel = "frequency (Hz)"
    ax.ylabel = "tracking error"
    if columns:
        ax.legend_loc = "upper left"
    fig.suptitle = "sine tracking error per engine"
    return fig.svg()


# ---------------------------------------------------------------------------------------
# 7. Coefficient banks: the switching transient (data from nrcgen.sim.switching)


def _switch_arrow(switching: BankSwitching, switch: BankSwitch) -> str:
    names = switching.bank_names
    return f"{names[switch.from_bank]} -> {names[switch.to_bank]}"


def _held(samples: Array, values: Array) -> tuple[Array, Array]:
    """A sampled signal held until the next sample (the DAC's staircase)."""
    x = np.repeat(np.asarray(samples, dtype=float), 2)[1:]
    y = np.repeat(np.asarray(values, dtype=float), 2)[:-1]
    return x, y


def bank_switching_plot(switching: BankSwitching, design_name: str) -> str:
    """The round trip with the largest command jump (left) and the same bank's trip back
    after the dwell (right): reference and position, the command minus the command of the
    run without the latest switch (command LSB), and at each switch the command minus the
    command of the run without that switch, held as the DAC holds it, from a few samples
    before it."""
    fig, cells = _figure(
        "bank_switching",
        11.0,
        8.0,
        3,
        4,
        top=0.75,
        hgap=0.6,
        wgap=0.7,
        left=0.8,
        bottom=0.55,
        height_ratios=(1.0, 1.0, 1.1),
    )
    trip = max(switching.round_trips, key=lambda t: max(s.jump_lsb for s in t.switches))
    _, worst = switching.worst
    lsb, ts = switching.command_lsb, switching.sample_time_s
    period = 1.0 / (switching.frequency_hz * ts)
    before, after = max(4, round(period / 16)), max(16, round(period / 4))
    columns = (
        (trip, "and back, each once the loop is near its steady state"),
        (switching.dwell_trip, f"and back after the dwell ({switching.dwell_samples} samples)"),
    )
    for column, (shown, how) in enumerate(columns):
        result = shown.result
        t_ms = result.time_s * 1e3
        change = shown.command_change_lsb
        pair = 2 * column
        top, middle = _shared_x(
            fig, [span(*cells[row][pair : pair + 2]) for row in (0, 1)], "linear"
        )
        top.plot(t_ms, result.reference, color="black", dash="--", width=0.8, label="reference")
        top.plot(t_ms, result.position, color="tab:blue", width=0.8, label="position")
        top.legend_loc = "upper right"
        middle.plot(t_ms, change, color="tab:red", width=0.7)
        for panel in (top, middle):
            for switch in shown.switches:
                panel.axvline(switch.sample * ts * 1e3, color="0.5", dash="--", width=0.8)
        bank = switching.bank_names[shown.switches[0].to_bank]
        top.title = f"nominal -> {bank} {how}"
        middle.xlabel = "time (ms)"
        if column == 0:
            top.ylabel = "position"
            middle.ylabel = "command - without (LSB)"
        codes = result.command_codes
        assert codes is not None
        for offset, (switch, stay) in enumerate(zip(shown.switches, shown.stay_codes, strict=True)):
            zoom = fig.panel(cells[2][pair + offset])
            first = max(switch.sample - before, 0)
            last = min(switch.sample + after, switch.end)
            k = np.arange(first, last)
            own = codes[first:last] - stay[first:last]  # 0 before the switch
            zoom.plot(*_held(k - switch.sample, own), color="tab:red", width=0.9)
            zoom.axvline(0.0, color="0.5", dash="--", width=0.8)
            zoom.axhline(0.0, color="0.6", width=0.6)
            zoom.title = f"{_switch_arrow(switching, switch)}: jump {switch.jump_lsb} LSB"
            zoom.xlabel = "samples after the switch"
            if column == 0 and offset == 0:
                zoom.ylabel = "command - without (LSB)"
    fig.suptitle = (
        f"{design_name}: bank switches on a {switching.frequency_hz:.4g} Hz sine of amplitude "
        f"{switching.amplitude:.4g}; worst command jump {worst.jump_lsb} LSB "
        f"({worst.jump_lsb * lsb:.4g}) at {_switch_arrow(switching, worst)}"
    )
    return fig.svg()


# ---------------------------------------------------------------------------------------
# All plots


def all_plots(
    analysis: DesignAnalysis,
    error_trace: dict[str, Any] | None = None,
    tracking: dict[str, Any] | None = None,
) -> dict[str, str]:
    """Every plot (name -> SVG) in report order; those whose data is None are skipped.
    The loop functions both loop plots draw are computed once."""
    loops = loop_data(analysis)
    plots = {
        "dual_loop": dual_loop_plot(analysis, loops),
        "inner_loop_magnitude": inner_loop_magnitude_plot(analysis, loops),
        "inner_loop_poles": inner_loop_poles_plot(analysis),
        "gamma_matching": gamma_plot(analysis),
    }
    measured = measured_plant_plot(analysis)
    if measured is not None:
        plots["measured_plant"] = measured
    for name in section_names(analysis):
        plots[f"bode_{name}"] = section_bode_plot(analysis, name)
    if error_trace is not None:
        plots["command_error"] = command_error_plot(analysis, error_trace)
    if tracking is not None:
        if tracking.get("traces") and tracking.get("frequencies_hz"):
            plots["tracking"] = tracking_plot(tracking)
        if tracking.get("table") and tracking_error_columns(tracking["table"]):
            plots["tracking_error"] = tracking_error_plot(tracking)
    return plots


CAPTIONS = {
    "dual_loop": (
        "loops",
        "Dual loop (paper Figs. 16-18): |T_yr|, |S_yn|, |PS_yd|, |T'_xr|, |S_xn| and the outer "
        "open loop |L| of the continuous design (exact delay) and of the sampled loop "
        "(z = e^{jwT}, exact ZOH plant) with the float and with the fixed-point controller; "
        "thin solid lines: the fixed-point controller on each plant variant.",
    ),
    "inner_loop_magnitude": (
        "loops",
        "Plant |G| and inner loop |G_d| (paper Figs. 8/10): continuous and sampled, float and "
        "fixed-point NRC (thin solid lines: |G_d| of each plant variant, sampled, fixed "
        "point); below, the relative deviation fixed vs float (largest at DC, where "
        "gamma_eff sets the gain g/(1 - gamma_eff)).",
    ),
    "measured_plant": (
        "loops",
        "Measured plant (plant.frf): |G| and phase of the data (grey, every point: the "
        "frequency-domain analyses run on them) and of the model the time domain runs on "
        "(given or fitted), and the model's relative error against the data.",
    ),
    "inner_loop_poles": (
        "loops",
        "Inner-loop pole-zero map in the z-plane, float (large) and fixed point (small), with "
        "the unit circle; right: zoom at z = 1 on the slow near-integrator pole.",
    ),
    "gamma_matching": (
        "gamma",
        "gamma ~ 1 (paper Sec. IV-A-2): gamma_eff, its distance to the requested gamma and the "
        "slow inner-loop pole versus coefficient fraction bits, for DF1 with round-to-nearest "
        "coefficients and for the chosen all-pass form with k rounded toward zero; the star "
        "marks this design's coefficient word, red crosses an unstable inner loop.",
    ),
    "command_error": (
        "error",
        "u_fixed - u_float on the build's test vectors (bit-true engine minus float engine, "
        "same structure and coefficients), its histogram and spectrum, with the proven "
        "bound (red dashed).",
    ),
    "tracking": (
        "tracking",
        "Sine tracking: reference and output over time (paper Fig. 20), at 1/8 of the "
        "+-3 dB bandwidth, the crossover of the outer loop and the +-3 dB band edge.",
    ),
    "bank_switching": (
        "banks",
        "Coefficient banks: the bit-true closed loop on the sine switching from the nominal "
        "to the bank whose round trip makes the largest command jump and back, each switch "
        "at the sample of one sine period where it changes the command most (left: each "
        "once the loop is near its steady state; right: back after the dwell, the shortest "
        "interval the range proof covers). Top: reference and position; middle: the command "
        "minus the command of the run without the latest switch, in command LSB (after the "
        "switch mostly the bank's own response to the sine; the jump is its largest "
        "sample-to-sample step); bottom: at each switch the command minus the command of the "
        "run without that switch, held as the DAC holds it.",
    ),
    "tracking_error": (
        "tracking",
        "Sine tracking error (max and rms) versus frequency for each engine of the table "
        "(float and fixed-point controller, predictions when given).",
    ),
}


def plot_caption(name: str) -> tuple[str, str]:
    """(report section, caption) of a plot name from :func:`all_plots`."""
    if name in CAPTIONS:
        return CAPTIONS[name]
    if name.startswith("bode_"):
        section = name.removeprefix("bode_")
        what = {
            "C_t": "the whole tracking controller C_t",
            "C_d": "the whole damping controller C_d",
        }.get(section, f"section {section}")
        return (
            "sections",
            f"Bode plot of {what}: continuous design, discrete float and fixed point "
            "(quantized coefficients); below, the relative deviations discretization and "
            "quantization cause.",
        )
    return ("other", name)
