"""The schema's modal plant fitted to a measured frequency response (issue 16, item 2).

G(s) = [sum_m r_m wm^2/(s^2 + 2 zeta_m wm s + wm^2)] wact/(s + wact) e^{-s tau}
(Sec. I-A; :meth:`~nrcgen.design.schema.Plant.modal_response`), r_m = g w_m / sum w.

The fit is a weighted nonlinear least-squares problem on the complex response with the
relative error (G_model - G_data)/|G_data| as residual, so an antiresonance or the small
response above the modes counts as much as a resonance peak. The residues r_m enter
linearly: for given poles, actuator and delay they are the solution of a linear least
squares problem (variable projection, as in vector fitting), so
:func:`scipy.optimize.least_squares` (Levenberg-Marquardt with the analytic
variable-projection Jacobian) only moves the mode frequencies and the actuator corner (log
space: positive), the dampings (a logistic map into (0, ZETA_MAX)) and the delay. The start:

* the modes at the prominent peaks of the log magnitude (:func:`scipy.signal.find_peaks`,
  the peak frequency interpolated on a parabola), zeta from the peak's -3 dB width;
* delay and actuator corner from a grid (delay in steps of an eighth of a period of the
  highest frequency, actuator corners on a log grid), the residues solved at every node:
  the grid point with the smallest relative error (it reads the high-frequency phase
  slope and the rolloff the modes leave, without unwrapping any phase).

The mode count (``modes=None``): the peaks of at least :data:`PEAK_PROMINENCE_DB`, then
one more mode at a time, started where the relative error of the fit is largest, kept
while it lowers the cost below :data:`ADD_MODE_COST_RATIO` times the cost before. A given
count starts from the most prominent peaks and adds modes likewise until it is reached.

The constraints, by refitting without the parameter: a negative delay is none (delay 0),
an actuator corner beyond the data's last frequency is no actuator (the data do not
identify it; it would be a corner the design refuses above Nyquist).

A fit far worse than the data's scatter (:meth:`PlantFit.poor_fit_reason`): the rms
relative error above max(:data:`POOR_FIT_SCATTER_RATIO` x the scatter,
:data:`POOR_FIT_RMS`), the scatter estimated from the data alone (:func:`data_scatter`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.signal
from pydantic import ValidationError

from nrcgen.design.schema import GAIN_MAX, GAIN_MIN, MAX_MODES, Mode, Plant
from nrcgen.errors import DesignError

Array = np.ndarray

#: A measured response needs at least this many points (as the FRF reader asks).
MIN_POINTS = 20
#: The fit uses at most this many points (every k-th, the peaks kept): bounded time.
MAX_FIT_POINTS = 4000
#: A peak of |G| this prominent (dB) is a mode when the count is chosen.
PEAK_PROMINENCE_DB = 3.0
#: Peaks below this prominence (dB) are not starting points at all (noise).
MIN_PROMINENCE_DB = 0.5
#: An extra mode is kept when the cost falls below this fraction of the cost without it.
ADD_MODE_COST_RATIO = 0.5
#: A fit whose rms relative error is below this is exact: no mode is added to it.
EXACT_RMS = 1e-7
#: Function evaluations per fit (each one a linear least-squares solve).
MAX_EVALUATIONS = 3000
#: A mode (of a chosen count) that adds less than this fraction of |G| at every
#: frequency, or whose residue is less than this fraction of the largest, is dropped:
#: a peak beside an antiresonance, not a resonance.
NEGLIGIBLE_MODE = 1e-3
#: Tolerance and evaluations of a trial with one more mode.
TRIAL_CONVERGENCE = (1e-6, 200)
#: Damping ratios the fit may reach.
ZETA_MIN, ZETA_MAX = 1e-4, 0.9
#: The delay grid, in periods of the highest measured frequency.
DELAY_MAX_PERIODS, DELAY_GRID_STEPS = 16.0, 128
#: A fit is poor when its rms relative error exceeds this many times the data's scatter
#: (:func:`data_scatter`) ...
POOR_FIT_SCATTER_RATIO = 10.0
#: ... and this (a fraction): a phase in radians, a wrong mode count.
POOR_FIT_RMS = 0.05


@dataclass(frozen=True)
class FitBand:
    """The fit's error over one frequency band: |G_fit - G|/|G| (rms and max, a
    fraction), and the largest magnitude (dB) and phase (deg) errors."""

    name: str
    low_hz: float
    high_hz: float
    points: int
    rms_relative: float
    max_relative: float
    max_db: float
    max_deg: float


@dataclass(frozen=True)
class PlantFit:
    """A fitted plant (validated schema object) and how well it fits the data."""

    plant: Plant
    bands: tuple[FitBand, ...]
    """Below f_low/2, one band per mode (to the geometric mean with the next), above
    2 f_high, and ``all``; every measured point in exactly one mode band."""
    cost: float
    """0.5 sum |G_fit - G|^2/|G|^2 over the points fitted (least_squares' cost)."""
    iterations: int
    """Jacobian evaluations of the final least-squares run (its iterations)."""
    evaluations: int
    """Residual evaluations over all runs (the count search included)."""
    points_fitted: int
    modes_chosen: int
    mode_count_reason: str
    scatter: float = 0.0
    """The data's scatter: the rms relative error of a perfect fit (:func:`data_scatter`)."""

    @property
    def rms_relative(self) -> float:
        """The fit's rms relative error |G_fit - G|/|G| over all points (a fraction)."""
        return self.bands[-1].rms_relative

    def poor_fit_reason(self) -> str | None:
        """None, or why the fit is far worse than the data's scatter (one line): its rms
        error above max(POOR_FIT_SCATTER_RATIO x the scatter, POOR_FIT_RMS)."""
        limit = max(POOR_FIT_SCATTER_RATIO * self.scatter, POOR_FIT_RMS)
        if self.rms_relative <= limit:
            return None
        return (
            f"the fit misses the data by {100.0 * self.rms_relative:.3g} % rms (the data "
            f"scatter by ~{100.0 * self.scatter:.2g} %): a phase in radians, a wrong --modes, "
            "or data nrcgen's modal form cannot follow?"
        )


@dataclass(frozen=True)
class _Model:
    """The nonlinear parameters: mode frequencies (Hz), dampings, actuator (Hz or None),
    delay (s)."""

    freq_hz: Array
    zeta: Array
    actuator_hz: float | None
    delay_s: float


def _check(freq_hz: Array, response: Array, modes: int | None, gain: float | None) -> None:
    if freq_hz.ndim != 1 or response.shape != freq_hz.shape:
        raise DesignError(
            f"fit: frequencies and response must be 1-D of one length, not {freq_hz.shape} "
            f"and {response.shape}"
        )
    if len(freq_hz) < MIN_POINTS:
        raise DesignError(f"fit: needs at least {MIN_POINTS} points, not {len(freq_hz)}")
    if not (np.all(np.isfinite(freq_hz)) and np.all(np.isfinite(response))):
        raise DesignError("fit: frequencies and response must be finite (no NaN or inf)")
    if not freq_hz[0] > 0 or not np.all(np.diff(freq_hz) > 0):
        raise DesignError("fit: frequencies must be > 0 and strictly increasing")
    if not np.all(np.abs(response) > 0):
        raise DesignError("fit: the response must be nonzero at every frequency")
    if modes is not None and not 1 <= modes <= MAX_MODES:
        raise DesignError(f"fit: modes must be in 1..{MAX_MODES}, not {modes!r}")
    if modes is not None and 2 * len(freq_hz) < 3 * modes + 4:
        raise DesignError(f"fit: {len(freq_hz)} points are too few for {modes} modes")
    if gain is not None and not (math.isfinite(gain) and GAIN_MIN <= gain <= GAIN_MAX):
        raise DesignError(f"fit: gain must be in [{GAIN_MIN:g}, {GAIN_MAX:g}], not {gain!r}")


def _common(model: _Model, s: Array) -> Array:
    """Actuator times delay: the factor every mode shares."""
    common = np.exp(-s * model.delay_s)
    if model.actuator_hz is not None:
        wa = 2.0 * math.pi * model.actuator_hz
        common = common * (wa / (s + wa))
    return common


def _basis(model: _Model, s: Array) -> Array:
    """(points, modes): each mode's response with unit residue, times actuator and delay.
    The same formula as Plant.modal_response (checked by the tests)."""
    wm = 2.0 * math.pi * model.freq_hz
    modes = wm**2 / (s[:, None] ** 2 + 2.0 * model.zeta * wm * s[:, None] + wm**2)
    return modes * _common(model, s)[:, None]


def _residues(model: _Model, s: Array, data: Array, gain: float | None) -> tuple[Array, Array]:
    """The residues minimising the relative error for these poles, and the relative
    error (complex) they leave. With ``gain`` their sum is held at it (G(0) = gain)."""
    scale = 1.0 / np.abs(data)
    basis = _basis(model, s) * scale[:, None]
    target = data * scale
    if gain is not None:
        last = basis[:, -1]
        basis = basis[:, :-1] - last[:, None]
        target = target - gain * last
    if basis.shape[1]:
        stacked = np.vstack([basis.real, basis.imag])
        solved = np.linalg.lstsq(stacked, np.concatenate([target.real, target.imag]), rcond=None)[0]
    else:
        solved = np.zeros(0)
    residues = solved if gain is None else np.append(solved, gain - solved.sum())
    error = basis @ solved - target
    return residues, error


class _Problem:
    """The variable-projection residual over the parameter vector
    [log f_m, log zeta_m, (log f_act), (tau f_max)]."""

    def __init__(
        self, freq_hz: Array, data: Array, gain: float | None, actuator: bool, delay: bool
    ) -> None:
        self.freq_hz, self.data, self.gain = freq_hz, data, gain
        self.s = 2j * math.pi * freq_hz
        self.actuator, self.delay = actuator, delay
        self.f_low, self.f_high = float(freq_hz[0]), float(freq_hz[-1])
        self.evaluations = 0

    def pack(self, model: _Model) -> Array:
        zeta = np.minimum(model.zeta, 0.99 * ZETA_MAX)
        parts = [np.log(model.freq_hz), np.log(zeta / (ZETA_MAX - zeta))]
        if self.actuator:
            parts.append(np.array([math.log(model.actuator_hz or 10.0 * self.f_high)]))
        if self.delay:
            parts.append(np.array([model.delay_s * self.f_high]))
        return np.concatenate(parts)

    def unpack(self, x: Array, count: int) -> _Model:
        """Frequencies in log space (kept within 1e-3 f_low .. 1e3 f_high: a mode or an
        actuator beyond the data is not identified), zeta = ZETA_MAX / (1 + e^-p) (in
        (0, ZETA_MAX), log-like where small), the delay in periods of f_high."""
        at = 2 * count
        low, high = math.log(1e-3 * self.f_low), math.log(1e3 * self.f_high)
        actuator_hz = None
        if self.actuator:
            actuator_hz = float(np.exp(np.clip(x[at], low, high)))
            at += 1
        delay_s = float(x[at]) / self.f_high if self.delay else 0.0
        logit = np.clip(x[count : 2 * count], math.log(ZETA_MIN / ZETA_MAX), 50.0)
        zeta = ZETA_MAX / (1.0 + np.exp(-logit))
        return _Model(np.exp(np.clip(x[:count], low, high)), zeta, actuator_hz, delay_s)

    def error(self, model: _Model) -> Array:
        self.evaluations += 1
        return _residues(model, self.s, self.data, self.gain)[1]

    def residual(self, x: Array, count: int) -> Array:
        error = self.error(self.unpack(x, count))
        return np.concatenate([error.real, error.imag])

    def jacobian(self, x: Array, count: int) -> Array:
        """d(residual)/dx by variable projection (Kaufman's form): the derivative of the
        weighted model for the solved residues r, (dA/dx) r, projected on the complement
        of the basis' span (the residues follow the poles)."""
        model = self.unpack(x, count)
        s, scale = self.s, 1.0 / np.abs(self.data)
        residues, _ = _residues(model, s, self.data, self.gain)
        basis = _basis(model, s) * scale[:, None]
        wm = 2.0 * math.pi * model.freq_hz
        den = s[:, None] ** 2 + 2.0 * model.zeta * wm * s[:, None] + wm**2
        terms = basis * residues
        columns = [terms * (2.0 * s[:, None] * (s[:, None] + model.zeta * wm) / den)]
        logit = 1.0 - model.zeta / ZETA_MAX  # d log zeta / dp
        columns.append(terms * (-2.0 * model.zeta * logit * wm * s[:, None] / den))
        total = terms.sum(axis=1)
        if model.actuator_hz is not None:
            wa = 2.0 * math.pi * model.actuator_hz
            columns.append((total * s / (s + wa))[:, None])
        if self.delay:
            columns.append((total * (-s / self.f_high))[:, None])
        derivative = np.hstack(columns)
        span = basis if self.gain is None else basis[:, :-1] - basis[:, -1:]
        stacked = np.vstack([derivative.real, derivative.imag])
        if span.shape[1]:  # the projection by the (small) normal equations: it is cheap
            a = np.vstack([span.real, span.imag])
            stacked = stacked - a @ np.linalg.lstsq(a.T @ a, a.T @ stacked, rcond=None)[0]
        return stacked


def data_scatter(response: Array) -> float:
    """The data's scatter: the rms relative error e of points G (1 + e_k), e_k independent,
    estimated from the second differences of log G, d_k = log(G_k+1 G_k-1 / G_k^2), which
    cancel a response smooth over three points. E|d|^2 = 6 E|e|^2; for circular Gaussian
    e, |d| is Rayleigh, its median sqrt(6 ln 2) rms(e): the median keeps resonances and a
    coarse grid (large d at a few points) out."""
    g = np.asarray(response, dtype=complex)
    if len(g) < 3:
        return 0.0
    d = np.log(g[2:] * g[:-2] / g[1:-1] ** 2)
    return float(np.median(np.abs(d)) / math.sqrt(6.0 * math.log(2.0)))


def _constrained(problem: _Problem, run: _Run) -> tuple[_Problem, _Run]:
    """The fit refitted without a negative delay (delay 0) or an actuator corner beyond
    the data's last frequency (none), until neither is left."""
    while True:
        model = run.model
        far = problem.actuator and (model.actuator_hz or 0.0) > problem.f_high
        early = problem.delay and model.delay_s < 0.0
        if not (far or early):
            return problem, run
        refit = _Problem(
            problem.freq_hz,
            problem.data,
            problem.gain,
            problem.actuator and not far,
            problem.delay and not early,
        )
        refit.evaluations = problem.evaluations
        start = _Model(
            model.freq_hz,
            model.zeta,
            None if far else model.actuator_hz,
            0.0 if early else model.delay_s,
        )
        problem, run = refit, _solve(refit, start)


def _decimate(freq_hz: Array, keep: Array) -> Array:
    """Indices of at most MAX_FIT_POINTS points: every k-th, and the ``keep`` ones."""
    if len(freq_hz) <= MAX_FIT_POINTS:
        return np.arange(len(freq_hz))
    room = MAX_FIT_POINTS - len(keep)
    picked = np.round(np.linspace(0, len(freq_hz) - 1, max(room, 2))).astype(int)
    return np.unique(np.concatenate([picked, keep]))[:MAX_FIT_POINTS]


def _peaks(freq_hz: Array, response: Array) -> tuple[Array, Array, Array]:
    """Peaks of 20 log10 |G| of at least MIN_PROMINENCE_DB, most prominent first: their
    frequencies (parabola through the three points in log f), prominences (dB) and
    dampings from the -3 dB width (the full prominence's width where it is less)."""
    db = 20.0 * np.log10(np.abs(response))
    found, props = scipy.signal.find_peaks(db, prominence=MIN_PROMINENCE_DB)
    order = np.argsort(-props["prominences"])
    found, prominence = found[order], props["prominences"][order]
    log_f = np.log(freq_hz)
    centres, zetas = [], []
    for index, prom in zip(found, prominence, strict=True):
        centre = log_f[index]
        if 0 < index < len(db) - 1:
            y0, y1, y2 = db[index - 1 : index + 2]
            curvature = y0 - 2.0 * y1 + y2
            if curvature < 0:
                step = 0.5 * (y0 - y2) / curvature
                centre = log_f[index] + step * 0.5 * (log_f[index + 1] - log_f[index - 1])
        rel = min(1.0, 3.0103 / prom)
        _, _, left, right = scipy.signal.peak_widths(db, [index], rel_height=rel)
        span = np.interp([left[0], right[0]], np.arange(len(db)), log_f)
        zeta = 0.5 * float(np.exp(span[1]) - np.exp(span[0])) / float(np.exp(centre))
        centres.append(float(np.exp(centre)))
        zetas.append(min(max(zeta, 2.0 * ZETA_MIN), 0.3))
    return np.array(centres), np.array(prominence, dtype=float), np.array(zetas)


def _start(problem: _Problem, freq_hz: Array, zeta: Array) -> _Model:
    """Actuator and delay for these modes: the best point of a grid (residues solved at
    each), on a subset of the points."""
    sub = _Problem(
        problem.freq_hz[:: max(1, len(problem.freq_hz) // 400)],
        problem.data[:: max(1, len(problem.freq_hz) // 400)],
        problem.gain,
        problem.actuator,
        problem.delay,
    )
    f_high = problem.f_high
    delays = (
        np.arange(DELAY_GRID_STEPS + 1) * (DELAY_MAX_PERIODS / DELAY_GRID_STEPS) / f_high
        if problem.delay
        else np.zeros(1)
    )
    actuators: list[float | None] = (
        [
            float(a)
            for a in np.geomspace(max(problem.f_low, 0.1 * float(freq_hz.min())), 50.0 * f_high, 16)
        ]
        if problem.actuator
        else [None]
    )

    def cost(act: float | None, tau: float) -> float:
        return float(np.sum(np.abs(sub.error(_Model(freq_hz, zeta, act, tau))) ** 2))

    # one parameter at a time: the delay (actuator at its grid's top), the actuator, the
    # delay again (each grid point solves the residues)
    act = actuators[-1]
    tau = float(min(delays, key=lambda d: cost(act, float(d))))
    act = min(actuators, key=lambda a: cost(a, tau))
    tau = float(min(delays, key=lambda d: cost(act, float(d))))
    best = _Model(freq_hz, zeta, act, tau)
    problem.evaluations += sub.evaluations
    return best


@dataclass(frozen=True)
class _Run:
    model: _Model
    cost: float
    iterations: int


def _solve(problem: _Problem, start: _Model, tolerance: float = 1e-13, most: int = 0) -> _Run:
    count = len(start.freq_hz)
    result = scipy.optimize.least_squares(
        problem.residual,
        problem.pack(start),
        jac=problem.jacobian,
        args=(count,),
        method="lm",
        x_scale="jac",
        ftol=tolerance,
        xtol=tolerance,
        gtol=tolerance,
        max_nfev=most or MAX_EVALUATIONS,
    )
    model = problem.unpack(result.x, count)
    return _Run(model, float(result.cost), int(result.njev or 0))


def _with_mode_at_worst(problem: _Problem, run: _Run) -> _Model:
    """The model plus a mode where its relative error (5-point mean) is largest."""
    error = np.abs(problem.error(run.model))
    smooth = np.convolve(error, np.ones(5) / 5.0, mode="same")
    at = float(problem.freq_hz[int(np.argmax(smooth))])
    freq = np.append(run.model.freq_hz, at)
    zeta = np.append(run.model.zeta, 0.02)
    return _Model(freq, zeta, run.model.actuator_hz, run.model.delay_s)


def _prune(problem: _Problem, run: _Run) -> tuple[_Run, str]:
    """Drop negligible modes (:data:`NEGLIGIBLE_MODE`) one at a time, refitting after
    each; the fit and what was dropped (for the mode count's reason)."""
    said = ""
    while len(run.model.freq_hz) > 1:
        weakest, size = _weakest(problem, run.model)
        if size >= NEGLIGIBLE_MODE:
            break
        said += (
            f"; the mode at {run.model.freq_hz[weakest]:.4g} Hz is dropped (its size "
            f"{size:.2g} < {NEGLIGIBLE_MODE:g})"
        )
        keep = np.arange(len(run.model.freq_hz)) != weakest
        model = run.model
        run = _solve(
            problem, _Model(model.freq_hz[keep], model.zeta[keep], model.actuator_hz, model.delay_s)
        )
    return run, said


def _weakest(problem: _Problem, model: _Model) -> tuple[int, float]:
    """The mode that contributes least, and its size: its largest |r_m mode_m|/|G| over
    the data, or its residue relative to the largest, whichever is less."""
    residues, _ = _residues(model, problem.s, problem.data, problem.gain)
    size = np.abs(_basis(model, problem.s) * residues) / np.abs(problem.data)[:, None]
    largest = np.minimum(size.max(axis=0), np.abs(residues) / np.abs(residues).max())
    weakest = int(np.argmin(largest))
    return weakest, float(largest[weakest])


def _plant(problem: _Problem, model: _Model) -> Plant:
    """The schema plant: the dominant mode (largest peak r/(2 zeta) |act|) first, the
    others by frequency; weights relative to the first mode's residue."""
    residues, _ = _residues(model, problem.s, problem.data, problem.gain)
    peak = np.abs(residues) / (2.0 * model.zeta)
    if model.actuator_hz is not None:
        peak = peak / np.hypot(1.0, model.freq_hz / model.actuator_hz)
    first = int(np.argmax(peak))
    order = [first] + [int(i) for i in np.argsort(model.freq_hz) if i != first]
    gain = float(residues.sum())
    if not gain > 0:
        raise DesignError(f"fit: the fitted G(0) = {gain:.6g} is not positive")
    if not GAIN_MIN <= gain <= GAIN_MAX:
        raise DesignError(
            f"fit: the fitted gain {gain:.6g} must be in [{GAIN_MIN:g}, {GAIN_MAX:g}]"
        )
    try:
        return Plant(
            gain=gain,
            modes=tuple(
                Mode(
                    freq_hz=float(model.freq_hz[i]),
                    zeta=float(model.zeta[i]),
                    weight=float(residues[i] / residues[first]),
                )
                for i in order
            ),
            actuator_hz=model.actuator_hz,
            delay_s=model.delay_s,
        )
    except ValidationError as exc:  # a weight or gain out of range: one line
        raise DesignError(_invalid(exc)) from None


def _invalid(exc: ValidationError) -> str:
    """The fitted plant's first validation error as one line: the field, its value and
    the rule (pydantic's ", not <value>" and type noise left out)."""
    error = exc.errors(include_url=False)[0]
    where = ".".join(map(str, error["loc"])) or "plant"
    message = str(error["msg"]).removeprefix("Value error, ")
    value = error.get("input")
    if isinstance(value, float):
        message = message.split(", not ")[0]
        return f"fit: the fitted {where} {value:.6g} {message}"
    return f"fit: the fitted {where} {message}"


def _bands(plant: Plant, freq_hz: Array, data: Array) -> tuple[FitBand, ...]:
    """The error table: below f_low/2, each mode up to the geometric mean with the next
    (the first from f_low/2, the last to 2 f_high), above 2 f_high, and all."""
    fitted = plant.modal_response(2.0 * math.pi * freq_hz) * np.exp(
        -2j * math.pi * freq_hz * plant.delay_s
    )
    ratio = fitted / data
    relative = np.abs(ratio - 1.0)
    db = np.abs(20.0 * np.log10(np.abs(ratio)))
    deg = np.abs(np.degrees(np.angle(ratio)))
    modes = sorted(plant.modes, key=lambda mode: mode.freq_hz)
    centres = [mode.freq_hz for mode in modes]
    edges = [centres[0] / 2.0]
    edges += [math.sqrt(a * b) for a, b in zip(centres, centres[1:], strict=False)]
    edges.append(centres[-1] * 2.0)
    named = [(f"below {edges[0]:.4g} Hz", 0.0, edges[0])]
    named += [
        (f"mode {c:.4g} Hz", lo, hi) for c, lo, hi in zip(centres, edges, edges[1:], strict=False)
    ]
    named += [(f"above {edges[-1]:.4g} Hz", edges[-1], math.inf), ("all", 0.0, math.inf)]
    bands = []
    for name, low, high in named:
        inside = (freq_hz >= low) & (freq_hz < high)
        if not inside.any():
            continue
        bands.append(
            FitBand(
                name=name,
                low_hz=float(freq_hz[inside][0]),
                high_hz=float(freq_hz[inside][-1]),
                points=int(inside.sum()),
                rms_relative=float(np.sqrt(np.mean(relative[inside] ** 2))),
                max_relative=float(relative[inside].max()),
                max_db=float(db[inside].max()),
                max_deg=float(deg[inside].max()),
            )
        )
    return tuple(bands)


def fit_plant(
    freq_hz: Array,
    response: Array,
    *,
    modes: int | None = None,
    delay: bool = True,
    actuator: bool = True,
    gain: float | None = None,
) -> PlantFit:
    """The schema's modal plant fitted to a measured response G(j 2 pi f) (complex).

    ``modes``: the mode count (None: chosen, see the module docstring); ``delay``,
    ``actuator``: fit the delay and the first-order actuator (else none); ``gain``: G(0)
    held at this value (None: fitted). Bad input or a fit that is not a valid plant:
    :class:`DesignError`.
    """
    freq_hz = np.asarray(freq_hz, dtype=float)
    response = np.asarray(response, dtype=complex)
    _check(freq_hz, response, modes, gain)
    centres, prominence, zetas = _peaks(freq_hz, response)
    if modes is None:
        strong = int(np.sum(prominence >= PEAK_PROMINENCE_DB))
        start_count = max(1, min(strong, MAX_MODES))
    else:
        start_count = min(modes, len(centres)) or 1
    if len(centres) == 0:  # no peak at all: one mode started at the top of the data
        centres, zetas = np.array([float(freq_hz[-1]) / 2.0]), np.array([0.1])
    peak_index = np.searchsorted(freq_hz, centres[:start_count])
    keep = np.clip(
        np.concatenate([peak_index - 1, peak_index, peak_index + 1]), 0, len(freq_hz) - 1
    )
    index = _decimate(freq_hz, keep)
    problem = _Problem(freq_hz[index], response[index], gain, actuator, delay)
    run = _solve(problem, _start(problem, centres[:start_count], zetas[:start_count]))
    if modes is None:
        reason = (
            f"{start_count} peak{'s' if start_count != 1 else ''} of |G| with prominence >= "
            f"{PEAK_PROMINENCE_DB:g} dB"
        )
    else:
        reason = f"given ({modes})"
    if modes is None:
        run, pruned = _prune(problem, run)
        reason += pruned
    target = modes if modes is not None else MAX_MODES
    loose = False  # run is a trial, converged loosely
    while len(run.model.freq_hz) < target and 2 * len(index) >= 3 * len(run.model.freq_hz) + 7:
        if modes is None and math.sqrt(2.0 * run.cost / len(index)) < EXACT_RMS:
            reason += f"; the fit is exact (rms error < {EXACT_RMS:g}): no mode added"
            break
        # a trial only needs its cost (to 1e-6): loosely converged, in bounded time
        trial = _solve(problem, _with_mode_at_worst(problem, run), *TRIAL_CONVERGENCE)
        if modes is None and not trial.cost < ADD_MODE_COST_RATIO * run.cost:
            added = float(trial.model.freq_hz[-1])
            reason += (
                f"; one more mode (started at {added:.4g} Hz) lowers the cost by "
                f"{100.0 * (1.0 - trial.cost / run.cost):.3g} % only "
                f"(kept when >= {100.0 * (1.0 - ADD_MODE_COST_RATIO):g} %)"
            )
            break
        if modes is None:
            reason += f"; mode {len(trial.model.freq_hz)} added at the largest error"
        run, loose = trial, True
    if loose:
        run = _solve(problem, run.model)  # the last trial kept, converged fully
        if modes is None:
            run, pruned = _prune(problem, run)
            reason += pruned
    problem, run = _constrained(problem, run)
    plant = _plant(problem, run.model)
    return PlantFit(
        plant=plant,
        bands=_bands(plant, freq_hz, response),
        cost=run.cost,
        iterations=run.iterations,
        evaluations=problem.evaluations,
        points_fitted=len(index),
        modes_chosen=len(plant.modes),
        mode_count_reason=reason,
        scatter=data_scatter(response),
    )
