"""The analysis stages composed: continuous, sampled (float discrete), fixed (quantized).

``analyze_design`` is what ``nrcgen analyze --json`` prints; each part comes from its own
stage module, this one only puts them together and refuses a quantized controller whose
sampled inner loop is unstable (never emitted silently). :func:`refuse_unstable_dual_loop`
is the build's refusal of a dual loop without a steady state (``analyze`` reports one).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from nrcgen.analysis.continuous import Analysis, analyze
from nrcgen.analysis.sampled import analyze_sampled, section_errors
from nrcgen.controller.sections import DiscreteDesign, discretize
from nrcgen.design.schema import Design
from nrcgen.errors import DesignError, QuantizationError
from nrcgen.fixed.gamma import GammaMatching, analyze_gamma
from nrcgen.fixed.quantize import FixedDesign, coefficient_effects, fixed_controller, quantize


@dataclass(frozen=True)
class DesignAnalysis:
    discretized: DiscreteDesign
    continuous: Analysis
    discrete: dict[str, object]
    gamma: GammaMatching
    fixed: FixedDesign
    fixed_loops: dict[str, object]
    coefficient_effects: dict[str, object]

    def to_dict(self) -> dict[str, object]:
        fixed = self.gamma.to_dict() | self.fixed.to_dict()
        for key in ("inner_loop", "outer_loop", "dual_loop"):
            fixed[key] = self.fixed_loops[key]
        fixed["coefficient_effects"] = self.coefficient_effects
        return self.continuous.to_dict() | {"discrete": self.discrete, "fixed": fixed}


def analyze_design(design: Design) -> DesignAnalysis:
    """Every analysis of a design; raises QuantizationError for a refused fixed design."""
    discretized = discretize(design)
    continuous = analyze(design, discretized.sections)
    controller = discretized.controller
    discrete = analyze_sampled(design, controller)
    discrete["sections"] = section_errors(discretized)
    gamma = analyze_gamma(discretized)
    fixed = quantize(discretized)
    loops = analyze_sampled(design, fixed_controller(fixed))
    inner = loops["inner_loop"]
    if not inner["stable"] and not design.accept.unstable_inner_loop:  # type: ignore[index]
        raise QuantizationError(
            "fixed_point: the quantized inner loop is unstable on the sampled plant "
            f"(gamma_eff = {fixed.gamma_effective:.9g}); set accept.unstable_inner_loop: true "
            "to accept it"
        )
    effects = coefficient_effects(fixed, controller)
    return DesignAnalysis(discretized, continuous, discrete, gamma, fixed, loops, effects)


def refuse_unstable_dual_loop(analysis: DesignAnalysis) -> None:
    """A build needs a stable dual loop (continuous, sampled with the float controller and
    with the fixed-point one): an unstable one has no steady state to simulate and would
    not position anything. DesignError naming the first loop that is unstable and its
    worst pole (``nrcgen analyze`` shows all of them)."""
    continuous = analysis.continuous.dual_loop
    if not continuous.stable:
        worst = max((complex(*p) for p in continuous.poles_rad_s), key=lambda p: (p.real, p.imag))
        raise DesignError(
            "tracking: the continuous dual loop is unstable (closed-loop poles at "
            f"s = {worst.real:.6g} ± {abs(worst.imag):.6g}j rad/s): the tracking controller "
            "is too aggressive for this plant and damping (e.g. lower tracking.kp or "
            "tracking.wi_hz); nrcgen analyze shows the loops"
        )
    for loops, what, field in (
        (analysis.discrete, "with the float controller", "sample_time_s"),
        (analysis.fixed_loops, "with the fixed-point controller", "fixed_point"),
    ):
        dual: Any = loops["dual_loop"]
        if not dual["stable"]:
            radius = max(abs(complex(*p)) for p in dual["poles_z"])
            raise DesignError(
                f"{field}: the sampled dual loop {what} is unstable (pole at |z| = "
                f"{radius:.9g}) although the continuous one is stable; nrcgen analyze "
                "shows the loops"
            )
