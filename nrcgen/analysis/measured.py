"""Stability of the loops around a measured plant, from the data (issue 16).

The poles of a measured plant's loops are those of its fitted model; the data has a say
too: the Nyquist criterion on 1 + G C_d (the inner loop, Sec. III) and 1 + G (C_t + C_d)
(the dual loop, Sec. II) counts the closed-loop poles outside the stable region, assuming
a stable plant (a piezo stage is) and the controller's own poles stable or integrators
(:func:`nrcgen.lti.measured.nyquist_unstable_poles`). Below the end of the data's
low-frequency band (where G(0) is read) the path is the model's: there 1 + G C_d is about
1 - gamma, far below a measurement's noise when gamma ~ 1, and noise would decide the
winding. From there on it is the data's; a count whose path passes -1 closer than
RESOLVED_NOISE_FACTOR times the data's noise is not resolved (the model's poles decide). A
loop is stable when its model's poles and a resolved count both say so.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from nrcgen.design.schema import Design
from nrcgen.lti.measured import NyquistCount, aliases_covered, nyquist_unstable_poles

Array = np.ndarray
#: The model's part of the Nyquist path: from this fraction of the low-frequency band's end.
MODEL_PATH_DECADES = 6
MODEL_PATH_PER_DECADE = 400
#: |1 + L|/|L| must stay above this many times the data's noise for the count to hold.
RESOLVED_NOISE_FACTOR = 3.0


@dataclass(frozen=True)
class MeasuredStability:
    """Unstable closed-loop poles counted on the data: the inner loop's (None at gamma = 1,
    whose pole at s = 0 or z = 1 the count cannot place) and the dual loop's; the band's
    edge below which the path is the model's."""

    inner: NyquistCount | None
    dual: NyquistCount
    model_below_hz: float

    @property
    def inner_stable(self) -> bool:
        return self.inner is None or not self.inner.resolved or self.inner.unstable_poles == 0

    @property
    def dual_stable(self) -> bool:
        return not self.dual.resolved or self.dual.unstable_poles == 0

    def to_dict(self) -> dict[str, object]:
        return {
            "inner": None if self.inner is None else asdict(self.inner),
            "dual": asdict(self.dual),
            "model_below_hz": self.model_below_hz,
        }


def _count(
    model: Array,
    data: Array,
    model_loop: Array,
    data_loop: Array,
    noise: float,
    data_hz: Array,
    sampled: bool,
    integrators: int,
) -> NyquistCount:
    model_arg = np.unwrap(np.angle(model))
    data_arg = np.unwrap(np.angle(data))
    data_arg += 2.0 * math.pi * round((model_arg[-1] - data_arg[0]) / (2.0 * math.pi))
    path = np.concatenate([model_arg, data_arg])
    poles = nyquist_unstable_poles(
        path, float(model_arg[0]), complex(data[-1]), sampled, integrators
    )
    ratio = np.abs(data) / np.abs(data_loop)
    i = int(np.argmin(ratio))
    end_gain = float(abs(data_loop[-1]))
    return NyquistCount(
        unstable_poles=poles,
        end_gain=end_gain,
        end_below_one=end_gain < 1.0,
        closest_approach=float(ratio[i]),
        closest_approach_hz=float(data_hz[i]),
        resolved=bool(ratio[i] > RESOLVED_NOISE_FACTOR * noise),
    )


def measured_stability(
    design: Design,
    responses: Callable[[Array], dict[str, Array]],
    model_responses: Callable[[Array], dict[str, Array]],
    omega_rad_s: Array,
    sampled: bool,
) -> MeasuredStability:
    """The Nyquist counts of the inner and dual loop: the path is the model's
    (``model_responses``) up to the end of the data's low-frequency band, where 1 + L is
    about 1 - gamma and the data's noise would decide the winding, and the data's
    (``responses``, on the analysis grid) from there on (module docstring)."""
    frf = design.plant.frf
    assert frf is not None
    low = frf.points.low_end
    edge = 2.0 * math.pi * low.f_max_hz
    data_w = omega_rad_s[omega_rad_s >= edge]
    count = MODEL_PATH_DECADES * MODEL_PATH_PER_DECADE
    model_w = edge * np.logspace(-MODEL_PATH_DECADES, 0.0, count, endpoint=False)
    model, data = model_responses(model_w), responses(data_w)
    integrators = 1 if design.tracking.wi_hz > 0 else 0
    data_hz = data_w / (2.0 * math.pi)

    def dual_of(loops: dict[str, Array]) -> tuple[Array, Array]:
        loop = loops["G"] * (loops["C_t"] + loops["C_d"])
        return 1.0 + loop, loop

    def inner_of(loops: dict[str, Array]) -> tuple[Array, Array]:
        loop = loops["G"] * loops["C_d"]
        return 1.0 + loop, loop

    (m, ml), (d, dl) = dual_of(model), dual_of(data)
    dual = _count(m, d, ml, dl, low.noise, data_hz, sampled, integrators)
    inner = None
    if not design.gamma_is_one:
        (m, ml), (d, dl) = inner_of(model), inner_of(data)
        inner = _count(m, d, ml, dl, low.noise, data_hz, sampled, 0)
    return MeasuredStability(inner=inner, dual=dual, model_below_hz=low.f_max_hz)


#: The fit-error bands of :func:`measured_plant_summary`, as fractions of the first and
#: last mode frequencies: below f_1/2, the modes' band f_1/2 .. 2 f_last, above it.
BAND_EDGES = (0.5, 2.0)


def _band_errors(freq_hz: Array, data: Array, model: Array, edges: list[float]) -> list[dict]:
    rows = []
    bounds = [float(freq_hz[0]), *edges, float(freq_hz[-1]) * (1.0 + 1e-12)]
    for low, high in zip(bounds[:-1], bounds[1:], strict=True):
        inside = (freq_hz >= low) & (freq_hz < high)
        if not np.any(inside):
            continue
        ratio = model[inside] / data[inside]
        db = 20.0 * np.log10(np.abs(ratio))
        deg = np.degrees(np.angle(ratio))
        rel = np.abs(ratio - 1.0)
        rows.append(
            {
                "f_min_hz": float(freq_hz[inside][0]),
                "f_max_hz": float(freq_hz[inside][-1]),
                "points": int(np.count_nonzero(inside)),
                "rms_rel_error": float(np.sqrt(np.mean(rel**2))),
                "max_rel_error": float(np.max(rel)),
                "max_mag_error_db": float(np.max(np.abs(db))),
                "max_phase_error_deg": float(np.max(np.abs(deg))),
            }
        )
    return rows


def measured_plant_summary(design: Design) -> dict[str, object]:
    """report.json's ``measured_plant``: the data (points, band, digest), G(0) read from
    its low-frequency end with its uncertainty and the gamma range that follows
    (gamma = k G(0)), and the model (fitted or given) against the data per band."""
    from nrcgen.lti.plant import plant_response

    frf = design.plant.frf
    assert frf is not None
    points = frf.points
    low = points.low_end
    model_plant = design.plant.model
    freq = np.asarray(points.freq_hz)
    model = plant_response(model_plant, points.omega_rad_s)
    modes = [mode.freq_hz for mode in design.plant.modes]
    edges = [BAND_EDGES[0] * modes[0], BAND_EDGES[1] * max(modes)]
    edges = [edge for edge in edges if freq[0] < edge < freq[-1]]
    k = design.k
    from nrcgen.analysis.continuous import loop_responses

    gd = np.abs(loop_responses(design, points.omega_rad_s)["G_d"])
    return {
        "file": frf.file,
        "sha256": frf.sha256,
        "points": len(points.freq_hz),
        "f_min_hz": float(freq[0]),
        "f_max_hz": float(freq[-1]),
        "gain": design.plant.gain,
        "measured_gain": low.gain,
        "measured_gain_uncertainty": low.uncertainty,
        "measured_gain_points": low.points,
        "measured_gain_f_max_hz": low.f_max_hz,
        "gamma": design.gamma,
        "gamma_range": [k * (low.gain - low.uncertainty), k * (low.gain + low.uncertainty)],
        "aliases": aliases_covered(points, design.sample_time_s),
        "model_error": _band_errors(freq, points.response, model, edges),
        "inner_loop_from_gd": damping_from_gd(
            freq, gd, design.plant.modes[0].freq_hz, tuple(modes)
        ),
    }


#: The resonant peak of |G_d| is looked for within this factor of the first mode.
PEAK_SEARCH_FACTOR = 2.0


#: A |G_d| peak is read only when no other mode of the model lies within this factor.
ISOLATION_FACTOR = 1.5


def damping_from_gd(
    freq_hz: Array, gd_magnitude: Array, f1_hz: float, modes_hz: tuple[float, ...] = ()
) -> dict[str, object]:
    """The inner loop's resonant damping read from |G_d| on the data (Sec. III): the
    largest local peak within a factor PEAK_SEARCH_FACTOR of f_1 and its half-power width,
    zeta ~ (f_hi - f_lo) / (2 f_peak) (exact as zeta -> 0, within a few % below 0.3). None
    when |G_d| has no such peak, or it does not fall to 1/sqrt2 of it on both sides within
    the window (the resonance is damped beyond what |G_d| resolves), or another of the
    model's modes (``modes_hz`` besides the first) lies within ISOLATION_FACTOR of the peak:
    a neighbouring mode's peak or dip would be read instead."""
    window = (freq_hz >= f1_hz / PEAK_SEARCH_FACTOR) & (freq_hz <= f1_hz * PEAK_SEARCH_FACTOR)
    f, m = freq_hz[window], gd_magnitude[window]
    out: dict[str, object] = {"damping_ratio": None, "peak_hz": None, "half_power_hz": None}
    if f.size < 3:
        return out
    interior = np.nonzero((m[1:-1] > m[:-2]) & (m[1:-1] >= m[2:]))[0] + 1
    if interior.size == 0:
        return out
    i = int(interior[np.argmax(m[interior])])
    neighbours = [
        f_m for f_m in modes_hz[1:] if abs(math.log(f_m / float(f[i]))) < math.log(ISOLATION_FACTOR)
    ]
    if neighbours:
        return out
    level = m[i] / math.sqrt(2.0)
    below = np.nonzero(m[:i] < level)[0]
    above = np.nonzero(m[i:] < level)[0]
    if below.size == 0 or above.size == 0:
        return out
    lo, hi = int(below[-1]), i + int(above[0])

    def cross(a: int, b: int) -> float:  # log-frequency interpolation of the crossing
        x = np.log([f[a], f[b]])
        y = [m[a] - level, m[b] - level]
        return float(np.exp(x[0] - y[0] * (x[1] - x[0]) / (y[1] - y[0])))

    f_lo, f_hi = cross(lo, lo + 1), cross(hi - 1, hi)
    out.update(
        damping_ratio=(f_hi - f_lo) / (2.0 * float(f[i])),
        peak_hz=float(f[i]),
        half_power_hz=[f_lo, f_hi],
    )
    return out


#: A band exit on measured data counts where |T_yr| leaves the band by more than this many
#: times the data's noise as it appears in T_yr.
BAND_NOISE_FACTOR = 3.0
_DB_PER_NEPER = 20.0 / math.log(10.0)


def beyond_noise_db(
    design: Design, t_db: Callable[[Array], Array], s_yn: Callable[[Array], Array]
) -> Callable[[Array], Array]:
    """|T_yr| in dB, moved toward 0 dB by BAND_NOISE_FACTOR times the data's noise in it
    (dT/T = S_yn dG/G: 8.69 |S_yn| sigma dB, sigma the data's relative scatter): the band
    exits of a measured plant are where |T_yr| leaves the band beyond its noise, not where
    one noisy point touches it. A model plant's is ``t_db`` itself."""
    frf = design.plant.frf
    if frf is None:
        return t_db
    sigma = frf.points.low_end.noise

    def robust(w: Array) -> Array:
        value = t_db(w)
        noise = BAND_NOISE_FACTOR * _DB_PER_NEPER * np.abs(s_yn(w)) * sigma
        return np.sign(value) * np.maximum(np.abs(value) - noise, 0.0)

    return robust
