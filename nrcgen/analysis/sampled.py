"""The sampled (discrete-time) NRC dual loop: discrete controllers around a ZOH plant.

The controllers run at T = ``design.sample_time_s``: C_t(z) (PI, notches, low-pass) and
C_d(z) (the NRC, optionally tamed) are cascades of :class:`DiscreteSection`; the plant is
continuous, driven through a zero-order hold and sampled at the same instants, with its
delay as whole samples plus a fractional part (:func:`nrcgen.lti.plant.sampled_plant`). On
that loop this module computes the metrics of the continuous analysis
(:mod:`nrcgen.analysis.continuous`, paper Sec. II-IV) for discrete controllers given as
data, so that the float discretized controller and, later, the quantized one are analysed by
one code path:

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
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import numpy as np

from nrcgen.analysis import continuous as analysis
from nrcgen.analysis.continuous import OuterLoop
from nrcgen.analysis.loops import loop_functions
from nrcgen.analysis.measured import MeasuredStability, beyond_noise_db, measured_stability
from nrcgen.controller.sections import DiscreteController, DiscreteDesign
from nrcgen.design.schema import Design
from nrcgen.lti.discretize import (
    frequency_response_error,
    phase_error_deg,
    warped_corner_rad_s,
)
from nrcgen.lti.plant import sampled_plant, sampled_plant_response
from nrcgen.lti.system import LTI, hz

Array = np.ndarray
Response = Callable[[Array], Array]

#: |z - 1| at or below this is the gamma = 1 integrator pole (a marginal inner loop).
MARGINAL_TOLERANCE = 1e-9
#: Section errors are measured up to this fraction of the sampling frequency.
SECTION_ERROR_FRACTION_FS = 0.45
#: A magnitude error this small (dB) is rounding noise (a Tustin all-pass has |H| = 1
#: exactly): it has no frequency of its own, which the report gives as null.
MAG_ERROR_NOISE_DB = 1e-9


# ---------------------------------------------------------------------------------------
# Results


@dataclass(frozen=True)
class SampledInnerLoop:
    """The sampled inner loop u = d - C_d(z) y (Sec. III): poles as [re, im] in the
    z-plane, the slow pole (nearest z = 1; ``time_constant_s`` None when it does not decay)
    and the resonant pair's damping ratio. ``marginal``: the only pole on or outside the
    unit circle is z = 1 (gamma = 1 with a DC-exact NRC); not stable then."""

    stable: bool
    poles_z: list[list[float]]
    resonant_poles_z: list[list[float]]
    resonant_damping_ratio: float
    slow_pole_z: list[float]
    slow_pole_hz: float
    time_constant_s: float | None
    marginal: bool = False

    def to_dict(self) -> dict[str, object]:
        """report.json's sampled ``inner_loop``: ``marginal`` only when true."""
        out = asdict(self)
        if not self.marginal:
            del out["marginal"]
        return out


@dataclass(frozen=True)
class SampledDualLoop:
    """The sampled dual loop (Sec. II): +-1/+-3 dB bandwidths (None: |T_yr| stays in the
    band below Nyquist), peaks of |T_yr| and |S_yn|, stability and poles (z-plane)."""

    bandwidth_1db_hz: float | None
    bandwidth_3db_hz: float | None
    peak_db: float
    peak_hz: float
    sensitivity_peak_db: float
    stable: bool
    poles_z: list[list[float]]


@dataclass(frozen=True)
class SampledAnalysis:
    """Inner, outer and dual-loop metrics of a sampled loop (:func:`analyze_sampled`)."""

    method: str
    prewarp_hz: float | None
    inner_loop: SampledInnerLoop
    outer_loop: OuterLoop
    dual_loop: SampledDualLoop
    nyquist: MeasuredStability | None = None

    def loops(self) -> dict[str, object]:
        """The three loops as report.json has them (``inner_loop``, ``outer_loop``,
        ``dual_loop``; ``nyquist`` for a measured plant)."""
        out: dict[str, object] = {
            "inner_loop": self.inner_loop.to_dict(),
            "outer_loop": asdict(self.outer_loop),
            "dual_loop": asdict(self.dual_loop),
        }
        if self.nyquist is not None:
            out["nyquist"] = self.nyquist.to_dict()
        return out

    def to_dict(self) -> dict[str, object]:
        return {"method": self.method, "prewarp_hz": self.prewarp_hz, **self.loops()}


@dataclass(frozen=True)
class SectionError:
    """One section's discrete response against the continuous one (:func:`section_errors`):
    the worst relative / magnitude (dB) / phase (deg) errors and their frequencies (Hz;
    ``f_max_mag_error_hz`` None when the magnitude error is rounding noise), the grid, the
    phase error at f_1. For the NRC (``corner_hz`` not None) its corner f_a and where Tustin
    puts it (``warped_corner_hz``; None for other methods)."""

    name: str
    max_rel_error: float
    f_max_rel_error_hz: float
    max_mag_error_db: float
    f_max_mag_error_hz: float | None
    max_phase_error_deg: float
    f_max_phase_error_hz: float
    f_min_hz: float
    f_max_hz: float
    phase_error_at_f1_deg: float
    corner_hz: float | None = None
    warped_corner_hz: float | None = None

    def to_dict(self) -> dict[str, object]:
        """report.json's ``discrete.sections`` row: the corner keys for the NRC only."""
        out = asdict(self)
        if self.corner_hz is None:
            del out["corner_hz"], out["warped_corner_hz"]
        return out


# ---------------------------------------------------------------------------------------
# Analysis


def _db(response: Response) -> Response:
    return lambda w: 20.0 * np.log10(np.abs(response(w)))


def _pairs_z(values: Array) -> list[list[float]]:
    ordered = sorted(values, key=lambda p: (round(abs(p), 9), round(float(np.angle(p)), 9)))
    return [[float(p.real), float(p.imag)] for p in ordered]


def _s_of_z(pole: complex, sample_time_s: float) -> complex:
    """s = ln(z)/T (principal branch); a pole at z = 0 (a pure delay's) is s = -inf: real
    and infinitely fast, damping ratio 1."""
    if pole == 0:
        return complex(-math.inf, 0.0)
    return cmath.log(pole) / sample_time_s


def _check_times(design: Design, controller: DiscreteController) -> None:
    if not math.isclose(controller.sample_time_s, design.sample_time_s, rel_tol=1e-12):
        raise ValueError(
            f"controller sample time {controller.sample_time_s!r} s differs from the design's "
            f"{design.sample_time_s!r} s"
        )


def resonant_pair_z(design: Design, plant: LTI, damping: LTI) -> Array:
    """The two sampled inner-loop poles that come from the first plant mode.

    Continuation as in :func:`nrcgen.analysis.continuous.resonant_pair`: the damping cascade
    is scaled by kappa from 0 (open loop: the pair is e^{p_1 T} and its conjugate) to 1,
    following the pair by assignment and halving the step while a match is ambiguous. If one
    branch ends as the slow pole (nearest z = 1), the pair is the other branch and its
    conjugate.
    """
    mode = design.plant.modes[0]
    w1, zeta1 = mode.omega_rad_s, mode.zeta
    target = cmath.exp(complex(-zeta1 * w1, w1 * math.sqrt(1.0 - zeta1**2)) * design.sample_time_s)
    return analysis.track_pair(
        lambda kappa: plant.feedback(damping.scaled(kappa)).poles(), 1.0, target, 1.0
    )


def _inner_loop(design: Design, plant: LTI, damping: LTI) -> SampledInnerLoop:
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
    if marginal_pole:
        slow_z, slow_hz, tau = [1.0, 0.0], 0.0, None
    else:
        s = _s_of_z(slow, t)
        slow_z, slow_hz = [slow.real, slow.imag], hz(abs(s))
        tau = -1.0 / s.real if s.real < 0.0 else None
    return SampledInnerLoop(
        stable=stable,
        poles_z=_pairs_z(poles),
        resonant_poles_z=_pairs_z(pair),
        resonant_damping_ratio=float(zeta),
        slow_pole_z=slow_z,
        slow_pole_hz=slow_hz,
        time_constant_s=tau,
        marginal=marginal,
    )


def sampled_loop_responses(
    design: Design, controller: DiscreteController
) -> Callable[[Array], dict[str, Array]]:
    """An evaluator of G, C_t, C_d, G_d, L, T_yr, S_yn at z = e^{j w T} (as in
    :func:`nrcgen.analysis.continuous.loop_responses`, with the sampled plant).

    The analyses ask for several responses on the same grid one after the other: the last
    few grids' results are remembered (returned as copies, so callers cannot alter them);
    single-frequency probes are not."""
    plant_fn = sampled_plant_response(design)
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
        c_t, c_d = controller.response(w)
        return loop_functions(plant_fn(w), c_t, c_d)

    return evaluate


def analyze_sampled(design: Design, controller: DiscreteController) -> SampledAnalysis:
    """Inner, outer and dual-loop metrics of the sampled loop (paper Sec. II-IV).

    Frequencies in Hz, poles as [re, im] in the z-plane. ``inner_loop.marginal`` when the
    only pole on or outside the unit circle is z = 1 (gamma = 1 with a DC-exact NRC).
    """
    _check_times(design, controller)
    plant = sampled_plant(design).system()
    c_t = controller.tracker_ss()
    c_d = controller.damping_ss()
    inner = _inner_loop(design, plant, c_d)

    dual_poles = plant.feedback(c_t.parallel(c_d)).poles()
    closed_stable = bool(np.all(np.abs(dual_poles) < 1.0))
    omega = analysis.frequency_grid_rad_s(design)
    loops = sampled_loop_responses(design, controller)
    nyquist = None
    if design.plant.frf is not None:  # the data's Nyquist count has a say (issue 16)
        model = design.on_model
        nyquist = measured_stability(
            design,
            loops,
            sampled_loop_responses(model, controller),
            np.append(omega, math.pi / design.sample_time_s),
            sampled=True,
        )
        closed_stable = closed_stable and nyquist.dual_stable
        if not nyquist.inner_stable:
            inner = replace(inner, stable=False, marginal=False)

    def pick(key: str) -> Response:
        return lambda w: loops(w)[key]

    outer = OuterLoop.of(analysis.margins(pick("L"), omega), closed_stable)
    t_db = _db(pick("T_yr"))
    peak, peak_f = analysis.peak_db(t_db, omega)
    s_peak, _ = analysis.peak_db(_db(pick("S_yn")), omega)
    band = beyond_noise_db(design, t_db, pick("S_yn"))
    dual = SampledDualLoop(
        bandwidth_1db_hz=analysis.band_exit_hz(band, omega, 1.0),
        bandwidth_3db_hz=analysis.band_exit_hz(band, omega, 3.0),
        peak_db=peak,
        peak_hz=peak_f,
        sensitivity_peak_db=s_peak,
        stable=closed_stable,
        poles_z=_pairs_z(dual_poles),
    )
    return SampledAnalysis(
        method=design.discretization.method,
        prewarp_hz=design.discretization.prewarp_hz,
        inner_loop=inner,
        outer_loop=outer,
        dual_loop=dual,
        nyquist=nyquist,
    )


def section_errors(discrete: DiscreteDesign) -> tuple[SectionError, ...]:
    """Per section, the discrete response against the continuous one up to 0.45 fs
    (:class:`SectionError`): the phase error at f_1 is where the NRC acts (Sec. III). The
    gain kept apart from a section (the NRC's k) changes none of them.
    """
    design = discrete.design
    t = design.sample_time_s
    w_max = 2.0 * math.pi * SECTION_ERROR_FRACTION_FS / t
    w1 = design.plant.omega_1_rad_s
    rows: list[SectionError] = []
    for item in discrete.discretized:
        cont, section = item.section, item.unit
        err = frequency_response_error(section, cont.num, cont.den, w_max)
        corner = warped = None
        if cont.name == "nrc":
            method, prewarp = design.section_discretization("nrc")
            corner = hz(design.omega_a_rad_s)
            if method == "tustin":
                warped = hz(warped_corner_rad_s(design.omega_a_rad_s, t, prewarp))
        rows.append(
            SectionError(
                name=cont.name,
                max_rel_error=err["max_rel_error"],
                f_max_rel_error_hz=hz(err["omega_max_rel_error_rad_s"]),
                max_mag_error_db=err["max_mag_error_db"],
                f_max_mag_error_hz=hz(err["omega_max_mag_error_rad_s"])
                if err["max_mag_error_db"] > MAG_ERROR_NOISE_DB
                else None,
                max_phase_error_deg=err["max_phase_error_deg"],
                f_max_phase_error_hz=hz(err["omega_max_phase_error_rad_s"]),
                f_min_hz=hz(err["omega_min_rad_s"]),
                f_max_hz=hz(err["omega_max_rad_s"]),
                phase_error_at_f1_deg=phase_error_deg(section, cont.num, cont.den, w1),
                corner_hz=corner,
                warped_corner_hz=warped,
            )
        )
    return tuple(rows)
