"""Tuning helpers of the paper (Sec. IV-A-1): kp for an open-loop bandwidth, n for PM.

The ideal loop of the paper (one undamped mode, gamma = 1, no delay, P-only tracker) is
L(s) = kp w^2 (s + wa) / (s (s^2 + wa s + 2 w^2)); with nu = w_n/w_b and n = wa/w_n its
phase margin at w_b obeys tan PM = 2 n nu^3 / (n^2 nu^2 - 2 nu^2 + 1) (ERRATA 7: the
1.75 of the paper stands for tan 60 deg = sqrt 3).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from nrcgen.controller.sections import Sections
from nrcgen.controller.sections import sections as controller_sections
from nrcgen.design.schema import Design
from nrcgen.lti.plant import plant_response

#: The paper's robustness targets for the outer loop L = C_t G_d (Sec. IV-A-1,
#: "Proportional Gain": GM >= 6 dB, PM >= 60 deg). The reports show them beside the margins;
#: nrcgen does not require them.
PAPER_GAIN_MARGIN_DB = 6.0
PAPER_PHASE_MARGIN_DEG = 60.0


def inner_loop_response(
    design: Design, omega_rad_s: float, parts: Sections | None = None
) -> complex:
    """G_d(jw) = G/(1 + G C_d) with the exact delay."""
    parts = parts or controller_sections(design)
    w = np.array([omega_rad_s])
    g = plant_response(design.plant, w)
    return complex((g / (1.0 + g * parts.response("damping", w)))[0])


def kp_for_bandwidth(
    design: Design, bandwidth_rad_s: float, parts: Sections | None = None
) -> dict[str, float]:
    """kp that puts the outer-loop crossover at w_b.

    ``kp_paper`` = 1/|G_d(j w_b)| (the paper's rule, P-only tracker); ``kp_loop`` also
    divides by the rest of the design's tracker (PI, notches, low-pass) at w_b, so that
    |C_t G_d| = 1 there exactly.
    """
    parts = parts or controller_sections(design)
    g_d = abs(inner_loop_response(design, bandwidth_rad_s, parts))
    shape = abs(parts.response("tracker", np.array([bandwidth_rad_s]), 1.0)[0])
    return {"kp_paper": 1.0 / g_d, "kp_loop": 1.0 / (g_d * shape)}


def ideal_phase_margin_deg(n: float, nu: float) -> float:
    """PM of the paper's ideal loop at w_b, exact.

    PM = 90 + atan(w_b/wa) - arg(2 w^2 - w_b^2 + j wa w_b).
    """
    wb = 1.0 / nu  # in units of w_n
    return 90.0 + math.degrees(math.atan2(wb, n)) - math.degrees(math.atan2(n * wb, 2.0 - wb * wb))


def n_range_for_phase_margin(
    nu: float, pm_deg: float = PAPER_PHASE_MARGIN_DEG
) -> tuple[float, float] | None:
    """The interval of n > 0 with PM >= pm_deg on the ideal loop, or None if there is none.

    PM >= pm (0 < pm < 90) <=> t nu^2 n^2 - 2 nu^3 n + t (1 - 2 nu^2) <= 0, t = tan pm
    (when the denominator of tan PM is <= 0, PM >= 90 deg and the quadratic is negative too).
    """
    if not 0.0 < pm_deg < 90.0:
        raise ValueError(f"pm_deg must be in (0, 90), not {pm_deg!r}")
    t = math.tan(math.radians(pm_deg))
    a, b, c = t * nu * nu, -2.0 * nu**3, t * (1.0 - 2.0 * nu * nu)
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return None
    root = math.sqrt(disc)
    lo, hi = (-b - root) / (2.0 * a), (-b + root) / (2.0 * a)
    if hi <= 0.0:
        return None
    return max(lo, 0.0), hi


@dataclass(frozen=True)
class IdealLoop:
    """The paper's ideal loop at the real loop's crossover: nu = f_1/f_crossover, the n
    range for PM >= 60 deg (None: no n gives it) and the ideal loop's PM at this n."""

    nu: float
    n_range_pm60: list[float] | None
    n_in_pm60_range: bool
    ideal_phase_margin_deg: float


@dataclass(frozen=True)
class BandwidthGain:
    """kp for a crossover at the target bandwidth (:func:`kp_for_bandwidth`)."""

    target_bandwidth_hz: float
    kp_paper: float
    kp_loop: float


@dataclass(frozen=True)
class Tuning:
    """Tuning figures for the report: n, the ideal loop (None: the outer loop has no
    crossover) and kp for ``analysis.target_bandwidth_hz`` (None: not given)."""

    n: float
    ideal_loop: IdealLoop | None
    bandwidth: BandwidthGain | None

    def to_dict(self) -> dict[str, object]:
        """One flat mapping: ``n``, then the fields of each part that exists."""
        out: dict[str, object] = {"n": self.n}
        for part in (self.ideal_loop, self.bandwidth):
            if part is not None:
                out.update(asdict(part))
        return out


def summary(design: Design, crossover_hz: float | None, parts: Sections | None = None) -> Tuning:
    """Tuning figures for the report: nu, the PM-60 n-range, kp for the target bandwidth."""
    ideal = None
    if crossover_hz:
        nu = design.plant.modes[0].freq_hz / crossover_hz
        n_range = n_range_for_phase_margin(nu)
        ideal = IdealLoop(
            nu=nu,
            n_range_pm60=list(n_range) if n_range else None,
            n_in_pm60_range=bool(n_range and n_range[0] <= design.damping.n <= n_range[1]),
            ideal_phase_margin_deg=ideal_phase_margin_deg(design.damping.n, nu),
        )
    target = design.analysis.target_bandwidth_hz
    bandwidth = None
    if target is not None:
        kp = kp_for_bandwidth(design, 2.0 * math.pi * target, parts)
        bandwidth = BandwidthGain(target, kp["kp_paper"], kp["kp_loop"])
    return Tuning(n=design.damping.n, ideal_loop=ideal, bandwidth=bandwidth)
