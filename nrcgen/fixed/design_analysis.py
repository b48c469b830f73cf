"""The analysis stages composed: continuous, sampled (float discrete), fixed (quantized).

``analyze_design`` is what ``nrcgen analyze --json`` prints; each part comes from its own
stage module, this one only puts them together and refuses a quantized controller whose
sampled inner loop is unstable (never emitted silently). :func:`refuse_unstable_dual_loop`
is the build's refusal of a dual loop without a steady state (``analyze`` reports one).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Any

from nrcgen.analysis.continuous import Analysis, analyze
from nrcgen.analysis.measured import measured_plant_summary
from nrcgen.analysis.sampled import SampledAnalysis, SectionError, analyze_sampled, section_errors
from nrcgen.analysis.systems import continuous_systems, sampled_systems
from nrcgen.controller.sections import DiscreteDesign, discretize
from nrcgen.design.schema import NOMINAL, Design
from nrcgen.errors import DesignError, QuantizationError
from nrcgen.fixed.gamma import GammaMatching, analyze_gamma
from nrcgen.fixed.quantize import (
    CoefficientEffects,
    FixedDesign,
    SharedFormats,
    coefficient_effects,
    fixed_controller,
    quantize,
)
from nrcgen.fixed.variants import (
    LoopFigures,
    PlantAnalysis,
    Robustness,
    analyze_variants,
    loop_figures,
    variant_design,
)


@dataclass(frozen=True)
class DesignAnalysis:
    """Every analysis of one design: ``discrete`` and ``fixed_loops`` are the sampled loops
    with the float discretized and with the quantized controller, ``sections`` the float
    sections' discretization errors, ``variants`` the nominal controller's loops on each
    of ``plant.variants`` (:mod:`nrcgen.fixed.variants`)."""

    discretized: DiscreteDesign
    continuous: Analysis
    discrete: SampledAnalysis
    sections: tuple[SectionError, ...]
    gamma: GammaMatching
    fixed: FixedDesign
    fixed_loops: SampledAnalysis
    coefficient_effects: CoefficientEffects
    computation_delay_s: float = 0.0
    variants: tuple[PlantAnalysis, ...] = ()
    #: A measured plant's loops on its model (continuous, sampled fixed-point) beside the
    #: data's: what the time domain's model says of the figures the data gives.
    model_loops: dict[str, LoopFigures] | None = None

    @property
    def nominal(self) -> PlantAnalysis:
        """The nominal plant's loops, as a variant's are given."""
        return PlantAnalysis(
            NOMINAL, self.fixed.design, self.continuous, self.discrete, self.fixed_loops
        )

    @property
    def robustness(self) -> Robustness:
        """The nominal plant and the variants, and the worst case of each figure."""
        return Robustness((self.nominal, *self.variants))

    @property
    def loop_fixed(self) -> FixedDesign:
        """The fixed design whose plant delay includes the computational delay: the loop
        the sampled analyses and the closed-loop simulations close."""
        if self.computation_delay_s == 0.0:
            return self.fixed
        return replace(
            self.fixed, design=with_loop_delay(self.fixed.design, self.computation_delay_s)
        )

    @property
    def time_domain_fixed(self) -> FixedDesign:
        """:attr:`loop_fixed` with the plant's model only: a measured plant's time domain
        (closed loop, Table I, limit cycles) runs on its fitted or given model."""
        fixed = self.loop_fixed
        if fixed.design.plant.frf is None:
            return fixed
        return replace(fixed, design=fixed.design.on_model)

    def discrete_dict(self) -> dict[str, object]:
        """report.json's ``discrete``: the sampled loops with the float controller and the
        sections' discretization errors."""
        return self.discrete.to_dict() | {
            "computation_delay_s": self.computation_delay_s,
            "loop_delay_s": self.fixed.design.plant.delay_s + self.computation_delay_s,
            "sections": [row.to_dict() for row in self.sections],
        }

    def fixed_dict(self) -> dict[str, object]:
        """report.json's ``fixed`` (as far as the analysis goes): gamma matching, formats,
        the sampled loops with the quantized controller, the coefficients' effects."""
        fixed = self.gamma.to_dict() | self.fixed.to_dict() | self.fixed_loops.loops()
        fixed["coefficient_effects"] = self.coefficient_effects.to_dict()
        return fixed

    def to_dict(self) -> dict[str, object]:
        """``nrcgen analyze --json`` (report.json without the build's sections); a
        measured plant's ``measured_plant``; ``robustness`` when the design has plant
        variants."""
        out = self.continuous.to_dict() | {
            "discrete": self.discrete_dict(),
            "fixed": self.fixed_dict(),
        }
        if self.fixed.design.plant.frf is not None:
            summary = measured_plant_summary(self.fixed.design)
            if self.model_loops is not None:
                data = self.nominal.loops()
                summary["data_vs_model"] = {
                    loop: {"data": asdict(data[loop]), "model": asdict(figures)}
                    for loop, figures in self.model_loops.items()
                }
            out["measured_plant"] = summary
        if self.variants:
            out["robustness"] = self.robustness.to_dict()
        return out


def with_loop_delay(design: Design, delay_s: float) -> Design:
    """The design with ``delay_s`` more plant delay (the hardware's computational delay,
    which the paper's measured plant delay includes, Sec. V)."""
    if delay_s == 0.0:
        return design
    update: dict[str, object] = {"delay_s": design.plant.delay_s + delay_s}
    frf = design.plant.frf
    if frf is not None:  # the data's delay is measured: the added one multiplies it
        update["frf"] = frf.model_copy(update={"added_delay_s": frf.added_delay_s + delay_s})
    return design.model_copy(update={"plant": design.plant.model_copy(update=update)})


def analyze_design(
    design: Design,
    computation_delay_s: Callable[[FixedDesign], float] | None = None,
    shared: SharedFormats | None = None,
) -> DesignAnalysis:
    """Every analysis of a design; raises QuantizationError for a refused fixed design.
    ``shared``: the formats of a datapath the design shares (a coefficient bank's,
    :mod:`nrcgen.fixed.banks`).

    ``computation_delay_s(fixed)``: the delay the emitted code adds to the loop (the HDL's
    latency, :func:`nrcgen.codegen.computation_delay_s`); the sampled analyses, with the
    float and with the quantized controller, close the loop through it.
    """
    discretized = discretize(design)
    continuous = analyze(design, discretized.sections)
    controller = discretized.controller
    sections = section_errors(discretized)
    gamma = analyze_gamma(discretized)
    fixed = quantize(discretized, shared)
    delay_s = 0.0 if computation_delay_s is None else computation_delay_s(fixed)
    loop_design = with_loop_delay(design, delay_s)
    discrete = analyze_sampled(loop_design, controller)
    loops = analyze_sampled(loop_design, fixed_controller(fixed))
    if not loops.inner_loop.stable and not design.accept.unstable_inner_loop:
        raise QuantizationError(
            "fixed_point: the quantized inner loop is unstable on the sampled plant "
            f"(gamma_eff = {fixed.gamma_effective:.9g}); set accept.unstable_inner_loop: true "
            "to accept it"
        )
    effects = coefficient_effects(fixed, controller)
    variants = analyze_variants(discretized, fixed, lambda loop: with_loop_delay(loop, delay_s))
    model_loops = None
    if design.plant.frf is not None:
        model = variant_design(design, design.plant.model)
        on_model = analyze(model, discretized.sections)
        sampled = analyze_sampled(with_loop_delay(model, delay_s), fixed_controller(fixed))
        model_loops = {
            "continuous": loop_figures(
                on_model.inner_loop, on_model.outer_loop, on_model.dual_loop
            ),
            "sampled_fixed": loop_figures(
                sampled.inner_loop, sampled.outer_loop, sampled.dual_loop
            ),
        }
    return DesignAnalysis(
        discretized,
        continuous,
        discrete,
        sections,
        gamma,
        fixed,
        loops,
        effects,
        delay_s,
        variants,
        model_loops,
    )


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
        dual = loops.dual_loop
        if not dual.stable:
            radius = max(abs(complex(*p)) for p in dual.poles_z)
            raise DesignError(
                f"{field}: the sampled dual loop {what} is unstable (pole at |z| = "
                f"{radius:.9g}) although the continuous one is stable; nrcgen analyze "
                "shows the loops"
            )


def to_control(design: Design, *, sampled: bool = False, quantized: bool = False) -> dict[str, Any]:
    """C_d, C_t, G, G_d, L, T_yr and S_yn of ``design`` as python-control ``StateSpace``
    objects (python-control imported here): continuous (the delay as the continuous
    analysis's Pade approximation), or ``sampled`` at the sample time (dt = T) with the
    float discretized controller or, ``quantized``, the fixed-point coefficients
    (:mod:`nrcgen.analysis.systems`)."""
    if quantized and not sampled:
        raise ValueError("quantized coefficients are a sampled controller: pass sampled=True")
    if not sampled:
        systems = continuous_systems(design)
    else:
        discrete = discretize(design)
        controller = fixed_controller(quantize(discrete)) if quantized else discrete.controller
        systems = sampled_systems(design, controller)
    return {name: system.to_control() for name, system in systems.items()}
