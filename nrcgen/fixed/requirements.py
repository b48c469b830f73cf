"""The design file's requirements checked on every loop (issue 16, item 4): the
continuous loop (Sec. II-IV), the sampled loop with the float controller and the sampled
loop with the fixed-point controller (the HDL's latency in both when the caller's
analysis has it: :func:`nrcgen.build.analyze`).

A minimum is met by a value at or above it, a maximum by one at or below it. A margin
without a crossing is infinite (met), a bandwidth that |T_yr| does not leave below the
analysed band's end is above it (met). Every requirement fails on a loop that is not
stable. The proven command error bound is a figure of the fixed-point controller only.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from nrcgen.analysis.continuous import DualLoop, InnerLoop, OuterLoop
from nrcgen.analysis.sampled import SampledDualLoop, SampledInnerLoop
from nrcgen.fixed.design_analysis import DesignAnalysis

#: requirement -> "min" or "max"
BOUNDS = {
    "gain_margin_db": "min",
    "phase_margin_deg": "min",
    "bandwidth_1db_hz": "min",
    "bandwidth_3db_hz": "min",
    "resonant_damping_ratio": "min",
    "peak_tyr_db": "max",
    "peak_syn_db": "max",
    "error_bound_command_lsb": "max",
}
#: The loops, as report.json names them.
LOOPS = ("continuous", "sampled_float", "sampled_fixed")


@dataclass(frozen=True)
class Check:
    """One requirement on one loop: its value (None: no crossing, or beyond the band) and
    the verdict, with why a value is missing or the loop unstable."""

    requirement: str
    bound: str
    limit: float
    loop: str
    value: float | None
    passed: bool
    note: str = ""


@dataclass(frozen=True)
class RequirementsResult:
    checks: tuple[Check, ...]

    @property
    def passed(self) -> bool:
        return all(check.passed for check in self.checks)

    @property
    def failures(self) -> tuple[Check, ...]:
        return tuple(check for check in self.checks if not check.passed)

    def to_dict(self) -> dict[str, object]:
        """report.json's ``requirements``."""
        return {"passed": self.passed, "checks": [asdict(check) for check in self.checks]}

    def summary(self) -> str:
        """One line: every check met, or how many are not and which requirements."""
        if self.passed:
            return f"requirements: all {len(self.checks)} checks met"
        names = ", ".join(dict.fromkeys(c.requirement for c in self.failures))
        return f"requirements NOT MET: {len(self.failures)} of {len(self.checks)} checks ({names})"


def _figures(
    inner: InnerLoop | SampledInnerLoop, outer: OuterLoop, dual: DualLoop | SampledDualLoop
) -> dict[str, float | None]:
    return {
        "gain_margin_db": outer.gain_margin_db,
        "phase_margin_deg": outer.phase_margin_deg,
        "bandwidth_1db_hz": dual.bandwidth_1db_hz,
        "bandwidth_3db_hz": dual.bandwidth_3db_hz,
        "resonant_damping_ratio": inner.resonant_damping_ratio,
        "peak_tyr_db": dual.peak_db,
        "peak_syn_db": dual.sensitivity_peak_db,
    }


def _values(analysis: DesignAnalysis) -> dict[str, tuple[bool, dict[str, float | None]]]:
    """Per loop: stable, and each requirement's value (absent: not a figure of it)."""
    c, d, f = analysis.continuous, analysis.discrete, analysis.fixed_loops
    fixed = _figures(f.inner_loop, f.outer_loop, f.dual_loop)
    fixed["error_bound_command_lsb"] = analysis.fixed.error_bound_command_lsb
    return {
        "continuous": (bool(c.dual_loop.stable), _figures(c.inner_loop, c.outer_loop, c.dual_loop)),
        "sampled_float": (
            bool(d.dual_loop.stable),
            _figures(d.inner_loop, d.outer_loop, d.dual_loop),
        ),
        "sampled_fixed": (bool(f.dual_loop.stable), fixed),
    }


def check_requirements(analysis: DesignAnalysis) -> RequirementsResult:
    """Every requirement the design file sets, on every loop that has the figure."""
    given = analysis.fixed.design.requirements.given()
    checks = []
    values = _values(analysis)
    for requirement, limit in given.items():
        bound = BOUNDS[requirement]
        for loop in LOOPS:
            stable, figures = values[loop]
            if requirement not in figures:
                continue
            value = figures[requirement]
            if not stable:
                checks.append(Check(requirement, bound, limit, loop, value, False, "unstable"))
                continue
            if value is None:
                note = "no crossing" if "margin" in requirement else "beyond the analysed band"
                checks.append(Check(requirement, bound, limit, loop, None, True, note))
                continue
            met = bool(value >= limit if bound == "min" else value <= limit)
            checks.append(Check(requirement, bound, limit, loop, float(value), met))
    return RequirementsResult(tuple(checks))
