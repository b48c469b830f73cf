"""Plant variants: the nominal controller on other plants (issue 16, item 5).

A variant (``plant.variants[]``: a change to the nominal plant, such as the paper's load
case eta, Sec. III-B, or a whole plant model) is analysed like the nominal plant, with the
nominal controller kept exactly: the same continuous sections, the same discretized
controller and the same quantized coefficients. Only the plant changes, so the design a
variant is analysed on keeps the nominal NRC gain k and corners w_a, w_l
(:func:`variant_design`); nothing is retuned to the variant's first mode or DC gain.

Per plant and loop (continuous, sampled float, sampled fixed point) the figures of
:class:`LoopFigures`; :class:`Robustness` names the worst plant per figure (an unstable
loop is worse than any stable one).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Literal

from nrcgen.analysis.continuous import Analysis, DualLoop, InnerLoop, OuterLoop, analyze
from nrcgen.analysis.sampled import (
    SampledAnalysis,
    SampledDualLoop,
    SampledInnerLoop,
    analyze_sampled,
)
from nrcgen.controller.sections import DiscreteDesign
from nrcgen.design.schema import Design, Plant, PlantVariant
from nrcgen.fixed.quantize import FixedDesign, fixed_controller

#: The loops, as report.json names them.
LOOPS = ("continuous", "sampled_float", "sampled_fixed")

#: Each figure of a loop and which way it gets worse: "min" (a smaller value is worse),
#: "max" (a larger one is), None (no worst case: the crossover frequency).
FIGURES: dict[str, Literal["min", "max"] | None] = {
    "gain_margin_db": "min",
    "phase_margin_deg": "min",
    "crossover_hz": None,
    "bandwidth_1db_hz": "min",
    "bandwidth_3db_hz": "min",
    "peak_tyr_db": "max",
    "peak_syn_db": "max",
    "resonant_damping_ratio": "min",
}


@dataclass(frozen=True)
class LoopFigures:
    """The figures of one loop on one plant: ``stable`` is the dual loop's, ``inner_stable``
    the inner loop's, ``inner_marginal`` its gamma = 1 integrator (the pole at s = 0 or
    z = 1 and every other pole stable: not stable, and not unstable either). A margin is
    None without a crossing, a bandwidth None when |T_yr| stays in the band below the
    analysed band's end."""

    stable: bool
    inner_stable: bool
    inner_marginal: bool
    gain_margin_db: float | None
    phase_margin_deg: float | None
    crossover_hz: float | None
    bandwidth_1db_hz: float | None
    bandwidth_3db_hz: float | None
    peak_tyr_db: float
    peak_syn_db: float
    resonant_damping_ratio: float


def loop_figures(
    inner: InnerLoop | SampledInnerLoop, outer: OuterLoop, dual: DualLoop | SampledDualLoop
) -> LoopFigures:
    """The figures of a loop's analysis (continuous or sampled)."""
    return LoopFigures(
        stable=bool(dual.stable),
        inner_stable=bool(inner.stable),
        inner_marginal=bool(inner.marginal),
        gain_margin_db=outer.gain_margin_db,
        phase_margin_deg=outer.phase_margin_deg,
        crossover_hz=outer.crossover_hz,
        bandwidth_1db_hz=dual.bandwidth_1db_hz,
        bandwidth_3db_hz=dual.bandwidth_3db_hz,
        peak_tyr_db=dual.peak_db,
        peak_syn_db=dual.sensitivity_peak_db,
        resonant_damping_ratio=inner.resonant_damping_ratio,
    )


@dataclass(frozen=True)
class PlantAnalysis:
    """The nominal controller's loops on one plant: ``design`` is the design with this
    plant (the controller's figures the nominal's, without the computational delay),
    ``variant`` the design file's entry (None: the nominal plant)."""

    name: str
    design: Design
    continuous: Analysis
    discrete: SampledAnalysis
    fixed_loops: SampledAnalysis
    variant: PlantVariant | None = None

    def loops(self) -> dict[str, LoopFigures]:
        """The figures per loop (:data:`LOOPS`)."""
        c, d, f = self.continuous, self.discrete, self.fixed_loops
        return {
            "continuous": loop_figures(c.inner_loop, c.outer_loop, c.dual_loop),
            "sampled_float": loop_figures(d.inner_loop, d.outer_loop, d.dual_loop),
            "sampled_fixed": loop_figures(f.inner_loop, f.outer_loop, f.dual_loop),
        }

    def to_dict(self) -> dict[str, object]:
        """One plant of report.json's ``robustness.plants``."""
        plant = self.design.plant.model_dump(mode="json", exclude={"variants"})
        changes = {} if self.variant is None else self.variant.changes()
        loops = {loop: asdict(figures) for loop, figures in self.loops().items()}
        return {"name": self.name, "changes": changes, "plant": plant, **loops}


def worst_plant(values: list[tuple[str, bool, float | None]], sense: Literal["min", "max"]) -> str:
    """The worst of (plant, stable, value): an unstable loop first, then the smallest
    ("min") or largest ("max") value; None (no crossing, beyond the band) is the best.
    The first plant wins a tie. ``stable`` is the dual loop's (a marginal inner loop,
    gamma = 1, is not an unstable one)."""

    def badness(item: tuple[str, bool, float | None]) -> tuple[bool, float]:
        _, stable, value = item
        if value is None:
            return (not stable, -math.inf)
        return (not stable, -value if sense == "min" else value)

    return max(values, key=badness)[0]  # max keeps the first of equal keys


@dataclass(frozen=True)
class Robustness:
    """The nominal plant and its variants (nominal first), and the worst case per loop
    and figure."""

    plants: tuple[PlantAnalysis, ...]

    def worst(self) -> dict[str, dict[str, str]]:
        """loop -> figure -> the name of the worst plant (the figures that have a worst)."""
        figures = {plant.name: plant.loops() for plant in self.plants}
        out: dict[str, dict[str, str]] = {}
        for loop in LOOPS:
            out[loop] = {}
            for figure, sense in FIGURES.items():
                if sense is None:
                    continue
                values = [
                    (name, loops[loop].stable, getattr(loops[loop], figure))
                    for name, loops in figures.items()
                ]
                out[loop][figure] = worst_plant(values, sense)
        return out

    def to_dict(self) -> dict[str, object]:
        """report.json's ``robustness`` (docs/report.md)."""
        return {
            "plants": [plant.to_dict() for plant in self.plants],
            "worst": self.worst(),
        }


def variant_design(design: Design, plant: Plant) -> Design:
    """``design`` with ``plant``, its controller unchanged: k is the nominal k (not
    gamma / the variant's G(0)) and n, l are scaled so that w_a = n w_1 and w_l = l w_1
    on the variant's first mode are the nominal corners. So the variant's n is the one the
    complete-damping rule needs on its plant (the load rule n >= 2 eta (sqrt2 + zeta) of
    Sec. III-B for a first mode at eta f_1). No loaded-plant cases of its own."""
    ratio = design.plant.omega_1_rad_s / plant.omega_1_rad_s
    taming = design.damping.taming_l
    damping = design.damping.model_copy(
        update={
            "n": design.damping.n * ratio,
            "k": design.k,
            "gamma": None,
            "taming_l": None if taming is None else taming * ratio,
        }
    )
    analysis = design.analysis.model_copy(update={"load_eta": ()})
    return design.model_copy(update={"plant": plant, "damping": damping, "analysis": analysis})


def analyze_plant(
    name: str,
    design: Design,
    discretized: DiscreteDesign,
    fixed: FixedDesign,
    loop_delay: Callable[[Design], Design],
    variant: PlantVariant | None = None,
) -> PlantAnalysis:
    """The nominal controller (``discretized``'s sections and discrete controller,
    ``fixed``'s codes) on ``design``'s plant; the sampled loops through ``loop_delay``
    (the design with the computational delay)."""
    continuous = analyze(design, discretized.sections)
    loop_design = loop_delay(design)
    discrete = analyze_sampled(loop_design, discretized.controller)
    loops = analyze_sampled(loop_design, fixed_controller(fixed))
    return PlantAnalysis(name, design, continuous, discrete, loops, variant)


def analyze_variants(
    discretized: DiscreteDesign, fixed: FixedDesign, loop_delay: Callable[[Design], Design]
) -> tuple[PlantAnalysis, ...]:
    """Every ``plant.variants`` entry analysed with the nominal controller, in file order."""
    design = discretized.design
    return tuple(
        analyze_plant(
            variant.name,
            variant_design(design, variant.resolve(design.plant)),
            discretized,
            fixed,
            loop_delay,
            variant,
        )
        for variant in design.plant.variants
    )
