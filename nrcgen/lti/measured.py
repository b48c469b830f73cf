"""A measured plant in the analyses: its response between the points, its sampled (ZOH)
response, and the Nyquist count of unstable closed-loop poles on the data (issue 16).

* :func:`measured_response`: G(jw) between the measured points, a cubic spline through
  log|G| and the unwrapped phase against log w (it passes through every point; the
  analysis's crossings and band exits fall between points). Outside the data it is a
  one-line :class:`~nrcgen.errors.DesignError`: the analysis never extrapolates data.
* :func:`sampled_measured_correction`: the ZOH-driven, sampled plant's response at
  z = e^{jwT} is  G(z) = (1 - e^{-jwT}) sum_k G(j w_k) / (j w_k T),  w_k = w + k 2 pi/T.
  The analysis takes the model's (exact: its sampled state space) and adds what the data
  changes in it, (1 - e^{-jwT}) sum_k [G - G_model](j w_k)/(j w_k T), over every alias the
  data covers at that frequency: where the data ends, the aliases are the model's.
* :func:`nyquist_unstable_poles`: closed-loop poles in the right half plane (or outside
  the unit circle) of 1 + L from the winding of 1 + L along the data, for an open loop
  with no unstable poles (a stable plant and controller; integrators of L at s = 0 or
  z = 1 are passed by on the stable side). The winding below the first point is taken
  from L's low-frequency asymptote, above the last point (continuous) from the
  assumption that |L| < 1 there; :func:`nyquist_unstable_poles` says whether the data's
  last point supports it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.interpolate

from nrcgen.design.frf import MeasuredResponse
from nrcgen.errors import DesignError

Array = np.ndarray
#: Relative slack on the data's ends (a root finder's probe at the last point).
EDGE_TOLERANCE = 1e-9

_SPLINES: dict[str, tuple[scipy.interpolate.CubicSpline, scipy.interpolate.CubicSpline]] = {}


def _splines(
    points: MeasuredResponse,
) -> tuple[scipy.interpolate.CubicSpline, scipy.interpolate.CubicSpline]:
    key = points.sha256
    if key not in _SPLINES:
        if len(_SPLINES) > 16:
            _SPLINES.clear()
        x = np.log(points.omega_rad_s)
        g = points.response
        _SPLINES[key] = (
            scipy.interpolate.CubicSpline(x, np.log(np.abs(g))),
            scipy.interpolate.CubicSpline(x, np.unwrap(np.angle(g))),
        )
    return _SPLINES[key]


def covers(points: MeasuredResponse, omega_rad_s: Array) -> bool:
    """Whether every frequency lies within the data (with :data:`EDGE_TOLERANCE`)."""
    w = np.asarray(omega_rad_s, dtype=float)
    low, high = points.omega_rad_s[0], points.omega_rad_s[-1]
    return bool(
        np.all(w >= low * (1.0 - EDGE_TOLERANCE)) and np.all(w <= high * (1.0 + EDGE_TOLERANCE))
    )


def measured_response(
    points: MeasuredResponse, omega_rad_s: Array, added_delay_s: float = 0.0
) -> Array:
    """G(jw) between the measured points (the module docstring), times e^{-jw tau_a} for
    a delay the loop adds; a DesignError beyond them."""
    w = np.asarray(omega_rad_s, dtype=float)
    if not covers(points, w):
        asked = 2.0 * math.pi
        outside = w[(w < points.omega_rad_s[0]) | (w > points.omega_rad_s[-1])]
        raise DesignError(
            f"plant.frf: the analysis needs the response at {float(outside[0]) / asked:.6g} Hz, "
            f"beyond the data ({points.freq_hz[0]:.6g} .. {points.freq_hz[-1]:.6g} Hz)"
        )
    x = np.log(np.clip(w, points.omega_rad_s[0], points.omega_rad_s[-1]))
    log_mag, phase = _splines(points)
    return np.exp(log_mag(x) + 1j * (phase(x) - w * added_delay_s))


def _alias_orders(points: MeasuredResponse, sample_time_s: float) -> int:
    """The highest alias order k whose frequencies k w_s +- w can fall within the data."""
    ws = 2.0 * math.pi / sample_time_s
    return int(math.ceil(points.omega_rad_s[-1] / ws)) + 1


def aliases_covered(points: MeasuredResponse, sample_time_s: float) -> int:
    """How many alias terms (k != 0) the data gives at the Nyquist frequency."""
    ws = 2.0 * math.pi / sample_time_s
    w = np.array([ws / 2.0])
    count = 0
    for k in range(1, _alias_orders(points, sample_time_s) + 1):
        count += int(covers(points, w + k * ws)) + int(covers(points, k * ws - w))
    return count


def sampled_measured_correction(
    points: MeasuredResponse,
    model: Callable[[Array], Array],
    sample_time_s: float,
    omega_rad_s: Array,
    added_delay_s: float = 0.0,
) -> Array:
    """What the data changes in the model's exact ZOH response at z = e^{jwT}:
    (1 - e^{-jwT}) sum_k [G(j w_k) - G_model(j w_k)]/(j w_k T) over every alias w_k the
    data covers at that frequency (k = 0 always: the analysis stays within the data).
    ``model``: G_model(jw) with the same added delay."""
    w = np.asarray(omega_rad_s, dtype=float)
    t = sample_time_s
    ws = 2.0 * math.pi / t
    low, high = points.omega_rad_s[0], points.omega_rad_s[-1]

    def term(x: Array, conjugate: bool) -> Array:
        inside = (x >= low * (1.0 - EDGE_TOLERANCE)) & (x <= high * (1.0 + EDGE_TOLERANCE))
        out = np.zeros(x.shape, dtype=complex)
        if np.any(inside):
            xs = x[inside]
            diff = measured_response(points, xs, added_delay_s) - model(xs)
            out[inside] = (np.conj(diff) / (-1j * xs * t)) if conjugate else diff / (1j * xs * t)
        return out

    total = term(w, False)
    for k in range(1, _alias_orders(points, t) + 1):
        total += term(w + k * ws, False) + term(k * ws - w, True)  # G(-jx) = conj G(jx)
    return (1.0 - np.exp(-1j * w * t)) * total


@dataclass(frozen=True)
class NyquistCount:
    """Unstable closed-loop poles of 1 + L counted on the data; |L| at the last frequency
    and whether it is below 1 (the assumption beyond the data, continuous loops); the
    smallest |1 + L|/|L| on the data and whether it stays above the data's noise
    (``resolved``: a pass of L near -1 within the noise could change the count, which
    then is the model's)."""

    unstable_poles: int
    end_gain: float
    end_below_one: bool
    closest_approach: float
    closest_approach_hz: float
    resolved: bool


def nyquist_unstable_poles(
    path_arg_rad: Array,
    low_frequency_arg_rad: float,
    end_value: complex,
    sampled: bool,
    integrators: int,
) -> int:
    """Closed-loop poles outside the stable region from the unwrapped arg(1 + L) along an
    increasing frequency path starting at w = 0+ (``path_arg_rad[0]`` on the branch of
    ``low_frequency_arg_rad``, L's asymptote there).

    Z = -(2 D - q pi)/(2 pi) with D the change of arg(1 + L) from w = 0+ to the end
    (infinity, or Nyquist when ``sampled``) and q the integrators (each passed on the
    stable side). The end is arg 1 = 0 (continuous: |L| < 1 beyond the data) or the real
    1 + L(-1) (sampled), on the branch nearest the path's last value.
    """
    target = math.pi if sampled and end_value.real < 0 else 0.0
    last = float(path_arg_rad[-1])
    end = target + 2.0 * math.pi * round((last - target) / (2.0 * math.pi))
    change = end - low_frequency_arg_rad
    return int(round(-(2.0 * change - integrators * math.pi) / (2.0 * math.pi)))
