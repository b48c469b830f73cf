"""Stability of the loops around a measured plant, from the data (issue 16).

The poles of a measured plant's loops are those of its fitted model; the data has a say
too: the Nyquist criterion on 1 + G C_d (the inner loop, Sec. III) and 1 + G (C_t + C_d)
(the dual loop, Sec. II) counts the closed-loop poles outside the stable region, assuming
a stable plant (a piezo stage is) and the controller's own poles stable or integrators
(:func:`nrcgen.lti.measured.nyquist_unstable_poles`). A loop is stable when its model's
poles and the data's count both say so.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from nrcgen.design.schema import Design
from nrcgen.lti.measured import NyquistCount, aliases_covered, nyquist_unstable_poles

Array = np.ndarray
#: The low-frequency asymptote of 1 + L is read this far below the data's first point.
ASYMPTOTE_FRACTION = 1e-6


@dataclass(frozen=True)
class MeasuredStability:
    """Unstable closed-loop poles counted on the data: the inner loop's (None at gamma = 1,
    whose pole at s = 0 or z = 1 the count cannot place) and the dual loop's."""

    inner: NyquistCount | None
    dual: NyquistCount

    @property
    def inner_stable(self) -> bool:
        return self.inner is None or self.inner.unstable_poles == 0

    @property
    def dual_stable(self) -> bool:
        return self.dual.unstable_poles == 0

    def to_dict(self) -> dict[str, object]:
        return {
            "inner": None if self.inner is None else asdict(self.inner),
            "dual": asdict(self.dual),
        }


def measured_stability(
    design: Design,
    responses: Callable[[Array], dict[str, Array]],
    controller: Callable[[Array], tuple[Array, Array]],
    omega_rad_s: Array,
    sampled: bool,
) -> MeasuredStability:
    """The Nyquist counts of the inner and dual loop on the grid (``responses``: the loop
    functions, ``controller``: (C_t, C_d) at any frequency, for the asymptote below the
    data)."""
    loops = responses(omega_rad_s)
    g, c_t, c_d = loops["G"], loops["C_t"], loops["C_d"]
    tiny = np.array([omega_rad_s[0] * ASYMPTOTE_FRACTION])
    t_low, d_low = controller(tiny)
    gain = design.plant.gain
    integrators = 1 if design.tracking.wi_hz > 0 else 0
    dual = nyquist_unstable_poles(
        1.0 + g * (c_t + c_d),
        float(np.angle(1.0 + gain * (t_low[0] + d_low[0]))),
        sampled,
        integrators,
    )
    inner = None
    if not design.gamma_is_one:
        inner = nyquist_unstable_poles(
            1.0 + g * c_d, float(np.angle(1.0 + gain * d_low[0])), sampled, 0
        )
    return MeasuredStability(inner=inner, dual=dual)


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
    from nrcgen.design.frf import low_frequency_gain
    from nrcgen.lti.plant import plant_response

    frf = design.plant.frf
    assert frf is not None
    points = frf.points
    low = low_frequency_gain(points)
    model_plant = design.plant.model_copy(update={"frf": None})
    freq = np.asarray(points.freq_hz)
    model = plant_response(model_plant, points.omega_rad_s)
    modes = [mode.freq_hz for mode in design.plant.modes]
    edges = [BAND_EDGES[0] * modes[0], BAND_EDGES[1] * max(modes)]
    edges = [edge for edge in edges if freq[0] < edge < freq[-1]]
    k = design.k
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
    }
