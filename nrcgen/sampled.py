"""The sampled (discrete-time) NRC dual loop: discrete controllers around a ZOH plant.

The controllers run at T = ``design.sample_time_s``: C_t(z) (PI, notches, low-pass) and
C_d(z) (the NRC, optionally tamed) are cascades of :class:`DiscreteSection`; the plant is
continuous, driven through a zero-order hold and sampled at the same instants, with its
delay as whole samples plus a fractional part (:func:`sampled_plant`). On that loop this
module computes the metrics of the continuous analysis (:mod:`nrcgen.analysis`, paper
Sec. II-IV) for discrete controllers given as data, so that the float discretized
controller and, later, the quantized one are analysed by one code path:

* inner loop u = d - C_d(z) y (Sec. III): z-plane poles, stability (|z| < 1; gamma = 1
  with an exact NRC gives a marginal pole at z = 1), the slow pole and the damping ratio
  of the resonant pair (mapped back by s = ln(z)/T);
* outer loop L = C_t G_d, G_d = G/(1 + G C_d) (Sec. IV): gain/phase margins on a grid up
  to just below Nyquist, stability from the eigenvalues of the dual closed loop;
* dual loop u = C_t (r - y) - C_d y (Sec. II): +-1/+-3 dB bandwidths and peak of T_yr,
  peak of S_yn.

Frequency responses are exact at z = e^{j w T}; poles are eigenvalues (no Pade needed:
the sampled delay is a shift register).
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg

from nrcgen import analysis, models
from nrcgen.config import Design
from nrcgen.discretization import (
    DiscreteSection,
    discretize_section,
    frequency_response_error,
    phase_error_deg,
    warped_corner_rad_s,
)
from nrcgen.models import StateSpace, hz

Array = np.ndarray
Response = Callable[[Array], Array]

#: |z - 1| at or below this is the gamma = 1 integrator pole (a marginal inner loop).
MARGINAL_TOLERANCE = 1e-9
#: Section errors are measured up to this fraction of the sampling frequency.
SECTION_ERROR_FRACTION_FS = 0.45


# ---------------------------------------------------------------------------------------
# The sampled plant (exact ZOH discretisation, fractional delay)


@dataclass(frozen=True)
class SampledPlant:
    """x[k+1] = phi x[k] + gamma_u u[k], y[k] = c x[k] (past inputs in the state)."""

    phi: np.ndarray
    gamma_u: np.ndarray
    c: np.ndarray


def _zoh_integrals(a: np.ndarray, b: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A t}, int_0^t e^{A s} ds B) from one block matrix exponential."""
    n = a.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n:] = a * t, b * t
    expm = scipy.linalg.expm(block)
    return expm[:n, :n], expm[:n, n:]


def sampled_plant(design: Design) -> SampledPlant:
    """The plant discretized exactly for a ZOH command at T, the delay tau = d T + tau_f.

    x[k+1] = Phi x[k] + Gamma_0 u[k-d] + Gamma_1 u[k-d-1] with
    Gamma_0 = int_0^{T - tau_f} e^{A s} ds B,
    Gamma_1 = e^{A (T - tau_f)} int_0^{tau_f} e^{A s} ds B;
    the d + 1 past inputs are states.
    """
    plant = design.plant.model_copy(update={"delay_s": 0.0})
    cont = models.plant_ss(plant, 0)
    t = design.sample_time_s
    whole = math.floor(design.plant.delay_s / t + 1e-12)
    frac = design.plant.delay_s - whole * t
    phi, _ = _zoh_integrals(cont.a, cont.b, t)
    e_late, gamma0 = _zoh_integrals(cont.a, cont.b, t - frac)
    _, head = _zoh_integrals(cont.a, cont.b, frac)
    gamma1 = e_late @ head
    n = cont.order
    taps = whole + 1  # u[k-1] .. u[k-d-1]
    size = n + taps
    big_phi = np.zeros((size, size))
    big_gamma = np.zeros((size, 1))
    big_phi[:n, :n] = phi
    # input history: states n .. n+taps-1 hold u[k-1] .. u[k-taps]
    if whole == 0:
        big_gamma[:n] = gamma0
        big_phi[:n, n] = gamma1[:, 0]
    else:
        big_phi[:n, n + whole - 1] = gamma0[:, 0]
        big_phi[:n, n + whole] = gamma1[:, 0]
    big_gamma[n, 0] = 1.0
    for i in range(1, taps):
        big_phi[n + i, n + i - 1] = 1.0
    c = np.hstack([cont.c, np.zeros((1, taps))])
    return SampledPlant(big_phi, big_gamma, c)


def inner_loop_poles_z(
    plant: SampledPlant, b: tuple[float, ...], a: tuple[float, ...]
) -> np.ndarray:
    """z-plane poles of the sampled inner loop u = d - C_d(z) y, C_d = b/a (first order)."""
    b0, b1 = b
    a1 = a[1]
    # controller: xc[k+1] = -a1 xc + (b1 - a1 b0) y;  v = xc + b0 y;  u = -v
    ac, bc = -a1, b1 - a1 * b0
    n = plant.phi.shape[0]
    closed = np.zeros((n + 1, n + 1))
    closed[:n, :n] = plant.phi - b0 * (plant.gamma_u @ plant.c)
    closed[:n, n] = -plant.gamma_u[:, 0]
    closed[n, :n] = bc * plant.c[0]
    closed[n, n] = ac
    return scipy.linalg.eigvals(closed)


# ---------------------------------------------------------------------------------------
# Discrete state space and frequency responses


class _ZResponse:
    """c (zI - A)^{-1} b + d at z = e^{j w T}, from one complex Schur form A = Q R Q^H.

    Each evaluation is a triangular back-substitution vectorised over the frequencies
    (one BLAS product per state): exact for any A, Jordan blocks included (the delay
    shift register is nilpotent, so A is not diagonalisable).
    """

    def __init__(self, a: Array, b: Array, c: Array, d: float, sample_time_s: float) -> None:
        self.sample_time_s = float(sample_time_s)
        self.d = float(d)
        self.order = a.shape[0]
        if self.order:
            r, q = scipy.linalg.schur(np.asarray(a, dtype=float), output="complex")
            self.r = r
            self.diag = np.diag(r).copy()
            self.b = q.conj().T @ np.asarray(b, dtype=float)[:, 0]
            self.c = np.asarray(c, dtype=float)[0] @ q

    def __call__(self, omega_rad_s: npt.ArrayLike) -> Array:
        w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        out = np.full(w.shape, self.d, dtype=complex)
        if self.order == 0:
            return out
        z = np.exp(1j * w.ravel() * self.sample_time_s)
        n = self.order
        x = np.zeros((n, z.size), dtype=complex)
        # (z - r_ii) x_i - sum_{j > i} r_ij x_j = b_i, from the last row up
        for i in range(n - 1, -1, -1):
            x[i] = (self.b[i] + self.r[i, i + 1 :] @ x[i + 1 :]) / (z - self.diag[i])
        return out + (self.c @ x).reshape(w.shape)


@dataclass(frozen=True)
class DiscreteSystem:
    """A SISO discrete system x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k] at T.

    Interconnections are the algebra of :class:`nrcgen.models.StateSpace` (series,
    parallel, negative feedback are the same formulas in discrete time); poles are z-plane.
    """

    a: Array
    b: Array
    c: Array
    d: float
    sample_time_s: float

    @staticmethod
    def from_section(section: DiscreteSection) -> DiscreteSystem:
        """Transposed direct form II of B(z^-1)/A(z^-1) (observable canonical, any order).

        x_i[k+1] = -a_{i+1} y[k] + x_{i+1}[k] + b_{i+1} u[k], y = x_1 + b_0 u, so
        A = [-a_1..-a_n | shift], B = b_i - a_i b_0, C = e_1, D = b_0 (a PI pole at z = 1
        stays exactly 1).
        """
        order = max(len(section.b), len(section.a)) - 1
        b = np.zeros(order + 1)
        a = np.zeros(order + 1)
        b[: len(section.b)] = section.b
        a[: len(section.a)] = section.a
        t = section.sample_time_s
        if order == 0:
            return DiscreteSystem(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), b[0], t)
        mat = np.zeros((order, order))
        mat[:, 0] = -a[1:]
        mat[:-1, 1:] = np.eye(order - 1)
        inp = (b[1:] - a[1:] * b[0]).reshape(order, 1)
        out = np.zeros((1, order))
        out[0, 0] = 1.0
        return DiscreteSystem(mat, inp, out, float(b[0]), t)

    @staticmethod
    def cascade(sections: Sequence[DiscreteSection], sample_time_s: float) -> DiscreteSystem:
        """The product of the sections (unity gain for an empty cascade)."""
        system = DiscreteSystem.gain(1.0, sample_time_s)
        for section in sections:
            system = system.then(DiscreteSystem.from_section(section))
        return system

    @staticmethod
    def gain(value: float, sample_time_s: float) -> DiscreteSystem:
        return DiscreteSystem(
            np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), float(value), sample_time_s
        )

    @staticmethod
    def from_plant(plant: SampledPlant, sample_time_s: float) -> DiscreteSystem:
        return DiscreteSystem(plant.phi, plant.gamma_u, plant.c, 0.0, sample_time_s)

    @property
    def order(self) -> int:
        return self.a.shape[0]

    def _algebra(self) -> StateSpace:
        return StateSpace(self.a, self.b, self.c, self.d)

    def _wrap(self, system: StateSpace) -> DiscreteSystem:
        return DiscreteSystem(system.a, system.b, system.c, system.d, self.sample_time_s)

    def then(self, other: DiscreteSystem) -> DiscreteSystem:
        """Series connection: ``other`` after ``self``."""
        return self._wrap(self._algebra().then(other._algebra()))

    def plus(self, other: DiscreteSystem) -> DiscreteSystem:
        """Parallel connection: y = self(u) + other(u)."""
        return self._wrap(self._algebra().plus(other._algebra()))

    def scaled(self, factor: float) -> DiscreteSystem:
        return self._wrap(self._algebra().scaled(factor))

    def feedback(self, other: DiscreteSystem) -> DiscreteSystem:
        """Negative feedback y = self(u - other(y))."""
        return self._wrap(self._algebra().feedback(other._algebra()))

    def poles(self) -> Array:
        """z-plane poles (eigenvalues of A)."""
        return scipy.linalg.eigvals(self.a) if self.order else np.zeros(0, dtype=complex)

    def response_fn(self) -> Response:
        """A fast evaluator of H(e^{j w T}) (Schur form computed once)."""
        return _ZResponse(self.a, self.b, self.c, self.d, self.sample_time_s)

    def response(self, omega_rad_s: npt.ArrayLike) -> Array:
        """H(e^{j w T}) at the angular frequencies ``omega_rad_s``."""
        return self.response_fn()(omega_rad_s)


def plant_response_z(
    plant: SampledPlant, omega_rad_s: npt.ArrayLike, sample_time_s: float
) -> Array:
    """The sampled plant's c (zI - Phi)^{-1} Gamma at z = e^{j w T} (exact ZOH response).

    It is sum_k G(j w_k) (1 - e^{-j w_k T})/(j w_k T), w_k = w + 2 pi k/T; for w T << 1
    that is G(jw) e^{-j w T/2} sinc(w T/2) plus small aliases (the hold's half-sample lag).
    """
    return DiscreteSystem.from_plant(plant, sample_time_s).response(omega_rad_s)


# ---------------------------------------------------------------------------------------
# The discrete controller


@dataclass(frozen=True)
class DiscreteController:
    """C_t(z) and C_d(z) as cascades of sections (products), at one sample time.

    ``tracker``: PI, notches, low-pass (Eq. PI_Controller, Sec. V-D); ``damping``: the NRC
    k (s - wa)/(s + wa) and optionally the taming low-pass (Eq. Eq_TamedNMPRC).
    """

    tracker: tuple[DiscreteSection, ...]
    damping: tuple[DiscreteSection, ...]
    sample_time_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "tracker", tuple(self.tracker))
        object.__setattr__(self, "damping", tuple(self.damping))
        for section in (*self.tracker, *self.damping):
            if not math.isclose(section.sample_time_s, self.sample_time_s, rel_tol=1e-12):
                raise ValueError(
                    f"section sample time {section.sample_time_s!r} s differs from the "
                    f"controller's {self.sample_time_s!r} s"
                )

    def response(self, omega_rad_s: npt.ArrayLike) -> tuple[Array, Array]:
        """(C_t, C_d) at z = e^{j w T}."""
        w = np.asarray(omega_rad_s, dtype=float)
        c_t = np.ones(w.shape, dtype=complex)
        c_d = np.ones(w.shape, dtype=complex)
        for section in self.tracker:
            c_t = c_t * section.frequency_response(w)
        for section in self.damping:
            c_d = c_d * section.frequency_response(w)
        return c_t, c_d

    def tracker_ss(self) -> DiscreteSystem:
        """State space of C_t(z) (the sections in series)."""
        return DiscreteSystem.cascade(self.tracker, self.sample_time_s)

    def damping_ss(self) -> DiscreteSystem:
        """State space of C_d(z) (the sections in series)."""
        return DiscreteSystem.cascade(self.damping, self.sample_time_s)


@dataclass(frozen=True)
class ContinuousSection:
    """One continuous section num(s)/den(s) (descending powers, rad/s) of C_t or C_d."""

    name: str
    part: str  # "tracker" or "damping"
    num: tuple[float, ...]
    den: tuple[float, ...]


def continuous_sections(design: Design) -> list[ContinuousSection]:
    """The design's sections as s-polynomials (descending powers, rad/s), in cascade order."""
    tracking = design.tracking
    kp = tracking.kp
    sections: list[ContinuousSection] = []
    if tracking.wi_hz > 0.0:
        # kp (1 + wi/s) = kp (s + wi)/s
        sections.append(
            ContinuousSection("pi", "tracker", (kp, kp * tracking.omega_i_rad_s), (1.0, 0.0))
        )
    else:
        sections.append(ContinuousSection("pi", "tracker", (kp,), (1.0,)))
    for index, notch in enumerate(tracking.notches):
        w = notch.omega_rad_s
        # ((s/w)^2 + s/(q_num w) + 1) / ((s/w)^2 + s/(q_den w) + 1), times w^2 / w^2
        sections.append(
            ContinuousSection(
                f"notch{index}",
                "tracker",
                (1.0, w / notch.q_num, w * w),
                (1.0, w / notch.q_den, w * w),
            )
        )
    if tracking.lowpass_rad_s is not None:
        wlp = tracking.lowpass_rad_s
        sections.append(ContinuousSection("lowpass", "tracker", (wlp,), (1.0, wlp)))
    wa = design.omega_a_rad_s
    sections.append(ContinuousSection("nrc", "damping", (design.k, -design.k * wa), (1.0, wa)))
    if design.omega_l_rad_s is not None:
        wl = design.omega_l_rad_s
        sections.append(ContinuousSection("nrc_taming", "damping", (wl,), (1.0, wl)))
    return sections


def discrete_controller(design: Design) -> DiscreteController:
    """Every section discretized with its method and prewarp (``design.discretization``,
    or the section's override in ``discretization.sections``)."""
    t = design.sample_time_s
    tracker: list[DiscreteSection] = []
    damping: list[DiscreteSection] = []
    for section in continuous_sections(design):
        method, prewarp = design.section_discretization(section.name)
        discrete = discretize_section(section.num, section.den, t, method, prewarp)
        (tracker if section.part == "tracker" else damping).append(discrete)
    return DiscreteController(tuple(tracker), tuple(damping), t)


# ---------------------------------------------------------------------------------------
# Analysis


def _db(response: Response) -> Response:
    return lambda w: 20.0 * np.log10(np.abs(response(w)))


def _pairs_z(values: Array) -> list[list[float]]:
    ordered = sorted(values, key=lambda p: (round(abs(p), 9), round(float(np.angle(p)), 9)))
    return [[float(p.real), float(p.imag)] for p in ordered]


def _s_of_z(pole: complex, sample_time_s: float) -> complex:
    """s = ln(z)/T (principal branch)."""
    return cmath.log(pole) / sample_time_s


def _check_times(design: Design, controller: DiscreteController) -> None:
    if not math.isclose(controller.sample_time_s, design.sample_time_s, rel_tol=1e-12):
        raise ValueError(
            f"controller sample time {controller.sample_time_s!r} s differs from the design's "
            f"{design.sample_time_s!r} s"
        )


def resonant_pair_z(design: Design, plant: DiscreteSystem, damping: DiscreteSystem) -> Array:
    """The two sampled inner-loop poles that come from the first plant mode.

    Continuation as in :func:`nrcgen.analysis.resonant_pair`: the damping cascade is scaled
    by kappa from 0 (open loop: the pair is e^{p_1 T} and its conjugate) to 1, following the
    pair by assignment and halving the step while a match is ambiguous. If one branch ends
    as the slow pole (nearest z = 1), the pair is the other branch and its conjugate.
    """
    mode = design.plant.modes[0]
    w1, zeta1 = mode.omega_rad_s, mode.zeta
    target = cmath.exp(complex(-zeta1 * w1, w1 * math.sqrt(1.0 - zeta1**2)) * design.sample_time_s)
    return analysis.track_pair(
        lambda kappa: plant.feedback(damping.scaled(kappa)).poles(), 1.0, target, 1.0
    )


def _inner_loop(
    design: Design, plant: DiscreteSystem, damping: DiscreteSystem
) -> dict[str, object]:
    t = design.sample_time_s
    poles = plant.feedback(damping).poles()
    distance = np.abs(poles - 1.0)
    i_slow = int(np.argmin(distance))
    slow = complex(poles[i_slow])
    marginal_pole = bool(distance[i_slow] <= MARGINAL_TOLERANCE)
    rest = np.delete(poles, i_slow) if marginal_pole else poles
    inside = bool(np.all(np.abs(rest) < 1.0))
    marginal = marginal_pole and inside
    stable = inside and not marginal_pole
    pair = resonant_pair_z(design, plant, damping)
    zeta = min(analysis.damping_ratio(_s_of_z(complex(p), t)) for p in pair)
    result: dict[str, object] = {
        "stable": stable,
        "poles_z": _pairs_z(poles),
        "resonant_poles_z": _pairs_z(pair),
        "resonant_damping_ratio": float(zeta),
    }
    if marginal_pole:
        result |= {"slow_pole_z": [1.0, 0.0], "slow_pole_hz": 0.0, "time_constant_s": None}
    else:
        s = _s_of_z(slow, t)
        result |= {
            "slow_pole_z": [slow.real, slow.imag],
            "slow_pole_hz": hz(abs(s)),
            "time_constant_s": -1.0 / s.real if s.real < 0.0 else None,
        }
    if marginal:
        result["marginal"] = True
    return result


def sampled_loop_responses(
    design: Design, controller: DiscreteController
) -> Callable[[Array], dict[str, Array]]:
    """An evaluator of G, C_t, C_d, G_d, L, T_yr, S_yn at z = e^{j w T} (as in
    :func:`nrcgen.analysis.loop_responses`, with the sampled plant).

    The analyses ask for several responses on the same grid one after the other: the last
    few grids' results are remembered (returned as copies, so callers cannot alter them);
    single-frequency probes are not."""
    t = design.sample_time_s
    plant_fn = DiscreteSystem.from_plant(sampled_plant(design), t).response_fn()
    memo: dict[bytes, dict[str, Array]] = {}

    def evaluate(omega_rad_s: Array) -> dict[str, Array]:
        w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        if w.size == 1:  # a root finder's probe: cheap, and it would push the grids out
            return _responses(w)
        key = repr(w.shape).encode() + w.tobytes()
        if key not in memo:
            if len(memo) >= 8:
                memo.pop(next(iter(memo)))
            memo[key] = _responses(w)
        return {name: value.copy() for name, value in memo[key].items()}

    def _responses(w: Array) -> dict[str, Array]:
        g = plant_fn(w)
        c_t, c_d = controller.response(w)
        inner = 1.0 + g * c_d
        dual = inner + g * c_t
        return {
            "G": g,
            "C_t": c_t,
            "C_d": c_d,
            "G_d": g / inner,
            "L": c_t * g / inner,
            "T_yr": g * c_t / dual,
            "S_yn": 1.0 / dual,
        }

    return evaluate


def analyze_sampled(design: Design, controller: DiscreteController) -> dict[str, object]:
    """Inner, outer and dual-loop metrics of the sampled loop (paper Sec. II-IV).

    Frequencies in Hz, poles as [re, im] in the z-plane. ``inner_loop`` gets
    ``"marginal": True`` when the only pole on or outside the unit circle is z = 1
    (gamma = 1 with a DC-exact NRC).
    """
    _check_times(design, controller)
    t = design.sample_time_s
    plant = DiscreteSystem.from_plant(sampled_plant(design), t)
    c_t = controller.tracker_ss()
    c_d = controller.damping_ss()
    inner = _inner_loop(design, plant, c_d)

    dual_poles = plant.feedback(c_t.plus(c_d)).poles()
    closed_stable = bool(np.all(np.abs(dual_poles) < 1.0))
    omega = analysis.frequency_grid_rad_s(design)
    loops = sampled_loop_responses(design, controller)

    def pick(key: str) -> Response:
        return lambda w: loops(w)[key]

    outer = analysis.margins(pick("L"), omega) | {"stable": closed_stable}
    t_db = _db(pick("T_yr"))
    peak, peak_f = analysis.peak_db(t_db, omega)
    s_peak, _ = analysis.peak_db(_db(pick("S_yn")), omega)
    dual = {
        "bandwidth_1db_hz": analysis.band_exit_hz(t_db, omega, 1.0),
        "bandwidth_3db_hz": analysis.band_exit_hz(t_db, omega, 3.0),
        "peak_db": peak,
        "peak_hz": peak_f,
        "sensitivity_peak_db": s_peak,
        "stable": closed_stable,
        "poles_z": _pairs_z(dual_poles),
    }
    return {
        "method": design.discretization.method,
        "prewarp_hz": design.discretization.prewarp_hz,
        "inner_loop": inner,
        "outer_loop": outer,
        "dual_loop": dual,
    }


def section_errors(design: Design, controller: DiscreteController) -> list[dict[str, object]]:
    """Per section, the discrete response against the continuous one up to 0.45 fs.

    Keys: ``name``, the worst relative / magnitude (dB) / phase (deg) errors and their
    frequencies (Hz), the phase error at f_1 (the first mode, where the NRC acts, Sec. III),
    and for the NRC its corner f_a and where Tustin puts it (``warped_corner_hz``; None for
    other methods).
    """
    _check_times(design, controller)
    continuous = continuous_sections(design)
    discrete = (*controller.tracker, *controller.damping)
    parts = ["tracker"] * len(controller.tracker) + ["damping"] * len(controller.damping)
    if [c.part for c in continuous] != parts:
        raise ValueError(
            f"the controller has {len(controller.tracker)} tracker and "
            f"{len(controller.damping)} damping sections; the design has "
            f"{[c.name for c in continuous]}"
        )
    t = design.sample_time_s
    w_max = 2.0 * math.pi * SECTION_ERROR_FRACTION_FS / t
    w1 = design.plant.omega_1_rad_s
    rows: list[dict[str, object]] = []
    for cont, section in zip(continuous, discrete, strict=True):
        err = frequency_response_error(section, cont.num, cont.den, w_max)
        row: dict[str, object] = {
            "name": cont.name,
            "max_rel_error": err["max_rel_error"],
            "f_max_rel_error_hz": hz(err["omega_max_rel_error_rad_s"]),
            "max_mag_error_db": err["max_mag_error_db"],
            "f_max_mag_error_hz": hz(err["omega_max_mag_error_rad_s"]),
            "max_phase_error_deg": err["max_phase_error_deg"],
            "f_max_phase_error_hz": hz(err["omega_max_phase_error_rad_s"]),
            "f_min_hz": hz(err["omega_min_rad_s"]),
            "f_max_hz": hz(err["omega_max_rad_s"]),
            "phase_error_at_f1_deg": phase_error_deg(section, cont.num, cont.den, w1),
        }
        if cont.name == "nrc":
            method, prewarp = design.section_discretization("nrc")
            tustin = method == "tustin"
            row["corner_hz"] = hz(design.omega_a_rad_s)
            row["warped_corner_hz"] = (
                hz(warped_corner_rad_s(design.omega_a_rad_s, t, prewarp)) if tustin else None
            )
        rows.append(row)
    return rows
