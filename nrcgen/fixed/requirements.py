"""The design file's requirements checked on every loop (issue 16, item 4): the
continuous loop (Sec. II-IV), the sampled loop with the float controller and the sampled
loop with the fixed-point controller (the HDL's latency in both when the caller's
analysis has it: :func:`nrcgen.build.analyze`), on the nominal plant and on every plant
variant (the nominal controller on the variant's plant, :mod:`nrcgen.fixed.variants`).

A minimum is met by a value at or above it, a maximum by one at or below it. A margin
without a crossing is infinite (met), a bandwidth that |T_yr| does not leave below the
analysed band's end is above it (met). Every requirement fails on a loop that is not
stable. The proven command error bound is a figure of the fixed-point controller only.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass

from nrcgen.design.schema import NOMINAL
from nrcgen.fixed.design_analysis import DesignAnalysis
from nrcgen.fixed.variants import FIGURES, LOOPS

#: requirement -> "min" or "max": a loop's figures as a worst case ranks them, and the
#: fixed-point controller's proven error bound.
BOUNDS: dict[str, str] = {
    **{figure: sense for figure, sense in FIGURES.items() if sense is not None},
    "error_bound_command_lsb": "max",
}
__all__ = ["BOUNDS", "LOOPS", "Check", "RequirementsResult", "check_requirements"]


@dataclass(frozen=True)
class Check:
    """One requirement on one loop of one plant (the nominal or a variant's name): its
    value (None: no crossing, or beyond the band) and the verdict, with why a value is
    missing or the loop unstable."""

    requirement: str
    bound: str
    limit: float
    loop: str
    value: float | None
    passed: bool
    note: str = ""
    plant: str = NOMINAL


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
        plants = list(dict.fromkeys(c.plant for c in self.failures))
        if plants != [NOMINAL]:
            which = "plants" if len(plants) > 1 else "plant"
            names += f"; on {which} {', '.join(plants)}"
        return f"requirements NOT MET: {len(self.failures)} of {len(self.checks)} checks ({names})"


Values = dict[tuple[str, str], tuple[bool, dict[str, float | None]]]


def _values(analysis: DesignAnalysis) -> Values:
    """Per plant (nominal first) and loop: stable, and each requirement's value (absent:
    not a figure of it; the error bound is the nominal fixed-point controller's)."""
    out: Values = {}
    for plant in analysis.robustness.plants:
        for loop, figures in plant.loops().items():
            values = {key: value for key, value in asdict(figures).items() if key in BOUNDS}
            if plant.name == NOMINAL and loop == "sampled_fixed":
                values["error_bound_command_lsb"] = analysis.fixed.error_bound_command_lsb
            out[plant.name, loop] = (figures.stable, values)
    return out


def check_requirements(analysis: DesignAnalysis) -> RequirementsResult:
    """Every requirement the design file sets, on every loop that has the figure."""
    given = analysis.fixed.design.requirements.given()
    checks = []
    values = _values(analysis)
    for requirement, limit in given.items():
        bound = BOUNDS[requirement]
        for (plant, loop), (stable, figures) in values.items():
            if requirement not in figures:
                continue
            value = figures[requirement]
            check = functools.partial(Check, requirement, bound, limit, loop, plant=plant)
            if not stable:
                checks.append(check(value, False, "unstable"))
                continue
            if value is None:
                note = "no crossing" if "margin" in requirement else "beyond the analysed band"
                checks.append(check(None, True, note))
                continue
            met = bool(value >= limit if bound == "min" else value <= limit)
            checks.append(check(float(value), met))
    return RequirementsResult(tuple(checks))
