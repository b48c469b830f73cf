"""Continuous analysis of the NRC dual loop (paper Sec. II-IV) on the user's plant.

* inner loop G_d = G/(1 + G C_d): poles, zeros, the resonant pair's damping ratio, DC
  gain g/(1 - gamma), stability (Sec. III-A), the complete-damping rule n >= 2(sqrt2 + zeta)
  and the load rule n >= 2 eta (sqrt2 + zeta) (Sec. III-B), checked on the real plant too;
* outer loop L = C_t G_d: gain and phase margins over all crossings (the smallest
  reported, as python-control does), stability from the closed-loop poles;
* dual loop u = C_t (r - y) - C_d y: T_yr, S_yn, PS_yd, T'_xr, S_xn (Sec. II) and the
  +-1 dB / +-3 dB bandwidths (first exit of |T_yr| from the band, refined by brentq).

Frequency responses use the exact delay; poles use a Pade approximation whose order is
chosen (or given) and reported.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import numpy as np

from nrcgen.analysis import _roots as roots
from nrcgen.analysis import tuning
from nrcgen.analysis.loops import loop_functions
from nrcgen.analysis.measured import MeasuredStability, beyond_noise_db, measured_stability
from nrcgen.analysis.tuning import Tuning
from nrcgen.controller.sections import Sections
from nrcgen.controller.sections import sections as controller_sections
from nrcgen.design.schema import Design, Plant
from nrcgen.lti.plant import pade_phase_error_deg, plant_response, plant_ss
from nrcgen.lti.system import LTI, hz

Array = np.ndarray
Response = Callable[[Array], Array]

#: Pade order chosen automatically: the smallest whose phase error stays within this
#: bound over the band where the dual-loop gain |G (C_t + C_d)| is at least LOOP_GAIN_FLOOR.
PADE_PHASE_TOLERANCE_DEG = 1.0
PADE_MAX_ORDER = 10
LOOP_GAIN_FLOOR = 0.05
#: Frequency grid of the analysis: from F_MIN_HZ to Nyquist, GRID_PER_DECADE points/decade.
F_MIN_HZ = 1e-3
GRID_PER_DECADE = 2000
#: A pole this close to s = 0 (relative to w1) is the gamma = 1 integrator.
INTEGRATOR_TOLERANCE = 1e-7


@dataclass(frozen=True)
class LoadCase:
    """The inner loop with the first mode at eta f_1 (a load on the moving mass, Sec. III-B)."""

    eta: float
    rule_n_min: float
    rule_met: bool
    resonant_damping_ratio: float
    resonant_completely_damped: bool
    stable: bool
    marginal: bool


@dataclass(frozen=True)
class InnerLoop:
    poles_rad_s: list[list[float]]
    zeros_rad_s: list[list[float]]
    resonant_poles_rad_s: list[list[float]]
    resonant_damping_ratio: float
    resonant_completely_damped: bool
    dc_gain: float | None
    stable: bool
    marginal: bool
    slow_pole_rad_s: list[float]
    slow_pole_hz: float
    slow_pole_time_constant_s: float | None
    complete_damping_n_min: float
    complete_damping_rule_met: bool
    routh_gamma_range: list[float]
    delay_pade_order: int
    delay_pade_phase_error_deg: float
    load_robustness: tuple[LoadCase, ...]


@dataclass(frozen=True)
class Margins:
    """Gain and phase margins of a loop (:func:`margins`): the smallest of each, None
    without a crossing, and every crossing frequency (Hz)."""

    gain_margin_db: float | None
    gain_margin_hz: float | None
    phase_margin_deg: float | None
    crossover_hz: float | None
    gain_crossings_hz: list[float]
    phase_crossings_hz: list[float]


@dataclass(frozen=True)
class OuterLoop(Margins):
    """The outer loop L = C_t G_d: its margins, and stability from the dual closed loop's
    poles (continuous or sampled)."""

    stable: bool

    @classmethod
    def of(cls, margins: Margins, stable: bool) -> OuterLoop:
        return cls(**asdict(margins), stable=stable)


@dataclass(frozen=True)
class DualLoop:
    bandwidth_1db_hz: float | None
    bandwidth_3db_hz: float | None
    peak_db: float
    peak_hz: float
    sensitivity_peak_db: float
    stable: bool
    poles_rad_s: list[list[float]]


@dataclass(frozen=True)
class Analysis:
    design: str
    sample_time_s: float
    gamma: float
    k: float
    inner_loop: InnerLoop
    outer_loop: OuterLoop
    dual_loop: DualLoop
    tuning: Tuning
    nyquist: MeasuredStability | None = None

    def to_dict(self) -> dict[str, object]:
        """``nrcgen analyze --json``'s continuous part (docs/report.md); ``nyquist`` for a
        measured plant only."""
        out = asdict(self)
        out["tuning"] = self.tuning.to_dict()
        del out["nyquist"]
        if self.nyquist is not None:
            out["nyquist"] = self.nyquist.to_dict()
        return out


# ---------------------------------------------------------------------------------------
# Frequency responses of the loops (exact delay)


def frequency_grid_rad_s(design: Design) -> Array:
    """Log grid from F_MIN_HZ (a measured plant: its first point) to just below Nyquist
    (rad/s)."""
    f_max = design.nyquist_hz * (1.0 - 1e-9)
    f_min = F_MIN_HZ
    if design.plant.frf is not None:
        f_min = design.plant.frf.points.freq_hz[0] * (1.0 + 1e-9)
    decades = math.log10(f_max / f_min)
    count = max(200, int(decades * GRID_PER_DECADE))
    return 2.0 * math.pi * np.logspace(math.log10(f_min), math.log10(f_max), count)


def loop_responses(
    design: Design,
    omega_rad_s: Array,
    pade_order: int | None = None,
    plant: Plant | None = None,
    parts: Sections | None = None,
) -> dict[str, Array]:
    """G, C_t, C_d and the loop functions of Sec. II (:func:`~nrcgen.analysis.loops.
    loop_functions`) at jw, the delay exact unless ``pade_order`` is given. ``parts``: the
    controller's sections (default: the design's)."""
    parts = parts or controller_sections(design)
    g = plant_response(plant or design.plant, omega_rad_s, pade_order)
    c_d = parts.response("damping", omega_rad_s)
    c_t = parts.response("tracker", omega_rad_s)
    return loop_functions(g, c_t, c_d)


def _response_fn(
    design: Design, key: str, parts: Sections, pade_order: int | None = None
) -> Response:
    return lambda w: loop_responses(design, np.atleast_1d(w), pade_order, parts=parts)[key]


# ---------------------------------------------------------------------------------------
# Margins and bandwidths


def margins(response: Response, omega_rad_s: Array) -> Margins:
    """Gain/phase margins of a loop over every crossing on the grid, refined by brentq.

    Like python-control's ``stability_margins``: the gain margin of smallest |dB| and the
    phase margin of smallest |deg| are reported, with all crossing frequencies.
    """
    loop = response(omega_rad_s)
    log_mag = np.log(np.abs(loop))
    phase = np.unwrap(np.angle(loop))
    gain_idx = np.nonzero(np.diff(np.sign(log_mag)) != 0)[0]
    turns = np.floor((phase + math.pi) / (2.0 * math.pi))
    phase_idx = np.nonzero(np.diff(turns) != 0)[0]

    def refine(fn: Callable[[float], float], i: int) -> float:
        lo, hi = math.log(omega_rad_s[i]), math.log(omega_rad_s[i + 1])
        return math.exp(roots.brentq(lambda x: fn(math.exp(x)), lo, hi, xtol=1e-14))

    def log_gain(w: float) -> float:
        return float(np.log(np.abs(response(np.array([w]))[0])))

    def imag_part(w: float) -> float:
        value = response(np.array([w]))[0]
        return float(value.imag / abs(value))

    gain_w = [refine(log_gain, int(i)) for i in gain_idx]
    phase_w = []
    for index in phase_idx:
        # Im L changes sign where the phase passes -180 (mod 360) between the two points.
        try:
            phase_w.append(refine(imag_part, int(index)))
        except ValueError:
            phase_w.append(float(omega_rad_s[index]))
    pms = []
    for w in gain_w:
        angle = math.degrees(np.angle(response(np.array([w]))[0]))
        pms.append((angle + 180.0 + 180.0) % 360.0 - 180.0)
    gms = [-20.0 * math.log10(abs(response(np.array([w]))[0])) for w in phase_w]
    gain_margin_db = gain_margin_hz = phase_margin_deg = crossover_hz = None
    if gms:
        i = int(np.argmin(np.abs(gms)))
        gain_margin_db, gain_margin_hz = gms[i], hz(phase_w[i])
    if pms:
        i = int(np.argmin(np.abs(pms)))
        phase_margin_deg, crossover_hz = pms[i], hz(gain_w[i])
    return Margins(
        gain_margin_db=gain_margin_db,
        gain_margin_hz=gain_margin_hz,
        phase_margin_deg=phase_margin_deg,
        crossover_hz=crossover_hz,
        gain_crossings_hz=[hz(w) for w in gain_w],
        phase_crossings_hz=[hz(w) for w in phase_w],
    )


def band_exit_hz(
    magnitude_db: Callable[[Array], Array], omega_rad_s: Array, band_db: float
) -> float | None:
    """Highest frequency up to which |H| stays within +-band_db (the paper's bandwidth).

    None if |H| never leaves the band below Nyquist; 0.0 if it starts outside it.
    """
    deviation = np.abs(magnitude_db(omega_rad_s)) - band_db
    outside = np.nonzero(deviation > 0.0)[0]
    if outside.size == 0:
        return None
    first = int(outside[0])
    if first == 0:
        return 0.0
    lo, hi = math.log(omega_rad_s[first - 1]), math.log(omega_rad_s[first])
    root = roots.brentq(
        lambda x: float(np.abs(magnitude_db(np.array([math.exp(x)]))[0]) - band_db),
        lo,
        hi,
        xtol=1e-14,
    )
    return hz(math.exp(root))


def peak_db(magnitude_db: Callable[[Array], Array], omega_rad_s: Array) -> tuple[float, float]:
    """Maximum of a magnitude (dB) and its frequency (Hz), refined around the grid peak."""
    values = magnitude_db(omega_rad_s)
    i = int(np.argmax(values))
    lo = math.log(omega_rad_s[max(i - 1, 0)])
    hi = math.log(omega_rad_s[min(i + 1, len(omega_rad_s) - 1)])
    if hi <= lo:
        return float(values[i]), hz(float(omega_rad_s[i]))
    x, value = roots.minimize_bounded(
        lambda x: -float(magnitude_db(np.array([math.exp(x)]))[0]), lo, hi, xatol=1e-12
    )
    if -value >= values[i]:
        return float(-value), hz(math.exp(x))
    return float(values[i]), hz(float(omega_rad_s[i]))


def _db(response: Response) -> Callable[[Array], Array]:
    return lambda w: 20.0 * np.log10(np.abs(response(w)))


# ---------------------------------------------------------------------------------------
# Poles


def choose_pade_order(
    design: Design, omega_rad_s: Array, parts: Sections | None = None
) -> tuple[int, float]:
    """Pade order for the delay (0 without delay) and its phase error (deg) in the band."""
    delay = design.plant.delay_s
    if delay == 0.0:
        return 0, 0.0
    loop_gain = np.abs(loop_responses(design, omega_rad_s, parts=parts)["L_D"])
    relevant = omega_rad_s[loop_gain >= LOOP_GAIN_FLOOR]
    band = omega_rad_s[omega_rad_s <= (relevant[-1] if relevant.size else omega_rad_s[0])]
    fixed = design.analysis.pade_order
    orders = [fixed] if fixed is not None else range(1, PADE_MAX_ORDER + 1)
    error = math.inf
    for order in orders:
        error = float(np.max(np.abs(pade_phase_error_deg(delay, order, band))))
        if error <= PADE_PHASE_TOLERANCE_DEG:
            return order, error
    return order, error


def _pairs(values: Array) -> list[list[float]]:
    ordered = sorted(values, key=lambda p: (round(abs(p), 6), p.imag))
    return [[float(p.real), float(p.imag)] for p in ordered]


def inner_loop_ss(
    design: Design, pade_order: int, plant: Plant | None = None, parts: Sections | None = None
) -> LTI:
    """G_d = G/(1 + G C_d) in state space, the delay as Pade of ``pade_order``."""
    damping = (parts or controller_sections(design)).state_space("damping")
    return plant_ss(plant or design.plant, pade_order).feedback(damping)


def _match_pair(cost: Array) -> list[int]:
    """The columns (two different poles) of the two rows (the pair) that minimize the
    summed cost: the assignment problem for two rows; the first optimum in row-major
    order wins a tie."""
    total = cost[0][:, None] + cost[1][None, :]
    np.fill_diagonal(total, np.inf)  # one pole cannot be both of the pair
    first, second = np.unravel_index(int(np.argmin(total)), total.shape)
    return [int(first), int(second)]


#: The pole-pair continuation's largest gain step: 1/TRACK_STEPS of the way (halved while a
#: match is ambiguous, so a coarse step costs no identity: 200 and 40 gave the same pairs
#: on both examples and 120 random designs).
TRACK_STEPS = 50


def track_pair(
    poles_at: Callable[[float], Array],
    end: float,
    target: complex,
    slow_point: complex,
    steps: int = TRACK_STEPS,
) -> Array:
    """Follow the pole pair that starts at ``target`` (and its conjugate) as kappa goes
    from 0 to ``end``; return the pair at ``end``.

    Both poles are matched step by step (assignment); a step is halved while a match is
    ambiguous (another pole nearly as close), so a pole sweeping past the pair cannot
    steal its identity. Once the pair has split on the real axis one branch can end as
    the slow near-integrator pole (the pole nearest ``slow_point``: s = 0 or z = 1); the
    pair is then the other branch and its partner: its conjugate, or for a real branch the
    pole nearest to it (Eq. ICL Poles: p_1 = 0).
    """
    poles = poles_at(0.0)
    pair = [
        poles[int(np.argmin(np.abs(poles - target)))],
        poles[int(np.argmin(np.abs(poles - target.conjugate())))],
    ]
    kappa, step = 0.0, end / steps
    while kappa < end:
        trial = min(kappa + step, end)
        new = poles_at(trial)
        cost = np.abs(np.array(pair)[:, None] - new[None, :])
        cols = _match_pair(cost)
        picks = [new[c] for c in cols]
        ambiguous = False
        for row, col in enumerate(cols):
            others = np.delete(cost[row], cols)
            # ambiguous: a pole outside the pair is nearly as close as the match
            ambiguous |= bool(others.size and cost[row, col] > 0.3 * others.min())
        if ambiguous and step > end * 1e-9:
            step /= 2.0
            continue
        pair, kappa = picks, trial
        step = min(step * 2.0, end / steps)
    poles = poles_at(end)
    tracked = [int(np.argmin(np.abs(poles - pole))) for pole in pair]
    slow = int(np.argmin(np.abs(poles - slow_point)))
    if slow in tracked or tracked[0] == tracked[1]:
        keep = tracked[1] if tracked[0] == slow else tracked[0]
        candidates = [i for i in range(poles.size) if i not in (slow, keep)]
        # the partner: the conjugate of a complex pole, the nearest other of a real one
        partner = poles[keep].conjugate()
        tracked = [keep, min(candidates, key=lambda i: abs(poles[i] - partner))]
    return poles[tracked]


def resonant_pair(
    design: Design, pade_order: int, plant: Plant | None = None, parts: Sections | None = None
) -> Array:
    """The two inner-loop poles that come from the first plant mode (the paper's p_{2,3}),
    by continuation of the NRC gain from 0 (open loop: the first mode's pair) to k."""
    plant = plant or design.plant
    w1 = plant.modes[0].omega_rad_s
    zeta1 = plant.modes[0].zeta
    target = complex(-zeta1 * w1, w1 * math.sqrt(1.0 - zeta1**2))
    parts = parts or controller_sections(design)
    plant_model = plant_ss(plant, pade_order)  # the same at every kappa: built once
    return track_pair(
        lambda kappa: plant_model.feedback(parts.state_space("damping", kappa)).poles(),
        design.k,
        target,
        0.0,
    )


def _is_real(pole: complex) -> bool:
    return abs(pole.imag) <= 1e-9 * max(abs(pole), 1.0)


def damping_ratio(pole: complex) -> float:
    """zeta = -cos(arg p), arg from the positive real axis (ERRATA 3); 1 for real poles."""
    if _is_real(pole):
        return 1.0 if pole.real < 0 else -1.0
    return float(-pole.real / abs(pole))


def _resonant_summary(pair: Array) -> tuple[float, bool]:
    real = all(_is_real(p) for p in pair)
    if real:
        return (1.0 if all(p.real < 0 for p in pair) else -1.0), True
    return min(damping_ratio(p) for p in pair), False


def complete_damping_n_min(zeta: float, eta: float = 1.0) -> float:
    """n for complete damping at gamma = 1: n >= 2 eta (sqrt2 + zeta) (Eq. Eq_DampingCondition,
    Eq_LoadDampingCondition; exact: the pair's discriminant is (n - 2 zeta eta)^2 - 8 eta^2)."""
    return 2.0 * eta * (math.sqrt(2.0) + zeta)


def routh_gamma_range(n: float, zeta: float) -> tuple[float, float]:
    """Exact gamma range of inner-loop stability for the one-mode plant (ERRATA 2)."""
    return -zeta * (n * n + 2.0 * zeta * n + 1.0) / (n + zeta), 1.0


def _stability(poles: Array, scale: float, integrator_expected: bool) -> tuple[bool, bool, Array]:
    """(stable, marginal, poles without the expected integrator)."""
    rest = poles
    marginal = False
    if integrator_expected and poles.size:
        i = int(np.argmin(np.abs(poles)))
        if abs(poles[i]) <= INTEGRATOR_TOLERANCE * scale:
            rest = np.delete(poles, i)
            marginal = True
    all_left = bool(np.all(rest.real < 0.0))
    return all_left and not marginal, marginal and all_left, rest


def _loaded_plant(plant: Plant, eta: float) -> Plant:
    first = plant.modes[0].model_copy(update={"freq_hz": plant.modes[0].freq_hz * eta})
    return plant.model_copy(update={"modes": (first, *plant.modes[1:])})


def analyze_inner_loop(
    design: Design, omega_rad_s: Array, parts: Sections | None = None
) -> InnerLoop:
    parts = parts or controller_sections(design)
    pade_order, pade_error = choose_pade_order(design, omega_rad_s, parts)
    system = inner_loop_ss(design, pade_order, parts=parts)
    poles = system.poles()
    w1 = design.plant.omega_1_rad_s
    stable, marginal, rest = _stability(poles, w1, design.gamma_is_one)
    slow = poles[int(np.argmin(np.abs(poles)))]
    pair = resonant_pair(design, pade_order, parts=parts)
    zeta_d, completely = _resonant_summary(pair)
    zeta1 = design.plant.modes[0].zeta
    load = []
    for eta in design.analysis.load_eta:
        loaded = _loaded_plant(design.plant, eta)
        loaded_pair = resonant_pair(design, pade_order, loaded, parts)
        loaded_zeta, loaded_complete = _resonant_summary(loaded_pair)
        loaded_poles = inner_loop_ss(design, pade_order, loaded, parts).poles()
        loaded_stable, loaded_marginal, _ = _stability(loaded_poles, w1, design.gamma_is_one)
        n_min = complete_damping_n_min(zeta1, eta)
        load.append(
            LoadCase(
                eta=eta,
                rule_n_min=n_min,
                rule_met=design.damping.n >= n_min,
                resonant_damping_ratio=loaded_zeta,
                resonant_completely_damped=loaded_complete,
                stable=loaded_stable,
                marginal=loaded_marginal,
            )
        )
    n_min = complete_damping_n_min(zeta1)
    slow_is_integrator = marginal and abs(slow) <= INTEGRATOR_TOLERANCE * w1
    return InnerLoop(
        poles_rad_s=_pairs(poles),
        zeros_rad_s=_pairs(system.zeros()),
        resonant_poles_rad_s=_pairs(pair),
        resonant_damping_ratio=zeta_d,
        resonant_completely_damped=completely,
        dc_gain=None if design.gamma_is_one else design.plant.gain / (1.0 - design.gamma),
        stable=stable,
        marginal=marginal,
        slow_pole_rad_s=[0.0, 0.0] if slow_is_integrator else [float(slow.real), float(slow.imag)],
        slow_pole_hz=0.0 if slow_is_integrator else hz(abs(slow)),
        slow_pole_time_constant_s=None
        if slow_is_integrator or slow.real >= 0
        else -1.0 / float(slow.real),
        complete_damping_n_min=n_min,
        complete_damping_rule_met=design.damping.n >= n_min,
        routh_gamma_range=list(routh_gamma_range(design.damping.n, zeta1)),
        delay_pade_order=pade_order,
        delay_pade_phase_error_deg=pade_error,
        load_robustness=tuple(load),
    )


def dual_loop_poles(design: Design, pade_order: int, parts: Sections | None = None) -> Array:
    """Closed-loop poles of u = C_t (r - y) - C_d y around G (all states: internal stability)."""
    parts = parts or controller_sections(design)
    controller = parts.state_space("tracker").parallel(parts.state_space("damping"))
    return plant_ss(design.plant, pade_order).feedback(controller).poles()


def analyze(design: Design, parts: Sections | None = None) -> Analysis:
    """The continuous analysis of a design (Sec. II-IV of the paper); ``parts``: the
    controller's sections (:func:`nrcgen.controller.sections.sections`, the default)."""
    parts = parts or controller_sections(design)
    omega = frequency_grid_rad_s(design)
    inner = analyze_inner_loop(design, omega, parts)
    poles = dual_loop_poles(design, inner.delay_pade_order, parts)
    closed_stable = bool(np.all(poles.real < 0.0))
    nyquist = None
    if design.plant.frf is not None:  # the data's Nyquist count has a say (issue 16)
        model = design.on_model
        nyquist = measured_stability(
            design,
            lambda w: loop_responses(design, w, parts=parts),
            lambda w: loop_responses(model, w, parts=parts),
            omega,
            sampled=False,
        )
        closed_stable = closed_stable and nyquist.dual_stable
        if not nyquist.inner_stable:
            inner = replace(inner, stable=False, marginal=False)
    outer = OuterLoop.of(margins(_response_fn(design, "L", parts), omega), closed_stable)
    t_db = _db(_response_fn(design, "T_yr", parts))
    peak, peak_f = peak_db(t_db, omega)
    s_peak, _ = peak_db(_db(_response_fn(design, "S_yn", parts)), omega)
    band = beyond_noise_db(design, t_db, _response_fn(design, "S_yn", parts))
    dual = DualLoop(
        bandwidth_1db_hz=band_exit_hz(band, omega, 1.0),
        bandwidth_3db_hz=band_exit_hz(band, omega, 3.0),
        peak_db=peak,
        peak_hz=peak_f,
        sensitivity_peak_db=s_peak,
        stable=closed_stable,
        poles_rad_s=_pairs(poles),
    )
    return Analysis(
        design=design.name,
        sample_time_s=design.sample_time_s,
        gamma=design.gamma,
        k=design.k,
        inner_loop=inner,
        outer_loop=outer,
        dual_loop=dual,
        tuning=tuning.summary(design, outer.crossover_hz, parts),
        nyquist=nyquist,
    )
