"""nrcgen: bit-true fixed-point C and VHDL from an NRC active-damping + tracking design.

The public API, one name per stage of the pipeline (docs/architecture.md)::

    design = load_design("design.yaml")          # Design (validated, frozen)
    analysis = analyze(design)                   # Analysis: continuous loops (Sec. II-IV)
    discrete = discretize(design)                # DiscreteDesign: every section mapped
    fixed = quantize(discrete)                   # FixedDesign: formats, ranges, error bound
    everything = analyze_design(design)          # DesignAnalysis: continuous, sampled, fixed
    files = render(fixed)                        # {path: text}: C, VHDL, LabVIEW constants
    codes = simulate_bittrue(fixed, r, y).command  # the bit-true model
    files = build_files(design)                  # every file of `nrcgen build`, as data
    systems = to_control(design, sampled=True)   # {"C_d": control.StateSpace, ..., "S_yn": ...}
    design = design_with_plant(design, sys)      # a control.StateSpace/TF/FRD as the plant

``LTI`` is nrcgen's state-space type (``to_control()`` / ``LTI.from_control()`` convert to
and from python-control). The names load their modules (numpy, scipy, pydantic) on first
use (PEP 562), so that ``nrcgen`` and ``python -m nrcgen`` start with nothing but the error
classes loaded and handle Ctrl-C from the first moment (:mod:`nrcgen.__main__`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from nrcgen.errors import DesignError, NrcgenError, QuantizationError, VerificationError

if TYPE_CHECKING:
    from nrcgen.analysis.continuous import Analysis, analyze
    from nrcgen.analysis.sampled import SampledAnalysis, analyze_sampled
    from nrcgen.build import build_files, write_build
    from nrcgen.codegen import render
    from nrcgen.controller.sections import DiscreteDesign, Sections, discretize, sections
    from nrcgen.design import Design, load_design, parse_design
    from nrcgen.fixed.design_analysis import DesignAnalysis, analyze_design, to_control
    from nrcgen.fixed.quantize import FixedDesign, quantize
    from nrcgen.lti.modal import design_with_plant, plant_from_control, plant_to_control
    from nrcgen.lti.system import LTI
    from nrcgen.sim.closedloop import simulate_closed_loop
    from nrcgen.sim.engine import simulate_bittrue, simulate_float
    from nrcgen.verify.tools import run_verification

__version__ = "0.1.0"

_LAZY = {
    "Analysis": "nrcgen.analysis.continuous",
    "analyze": "nrcgen.analysis.continuous",
    "SampledAnalysis": "nrcgen.analysis.sampled",
    "analyze_sampled": "nrcgen.analysis.sampled",
    "build_files": "nrcgen.build",
    "write_build": "nrcgen.build",
    "render": "nrcgen.codegen",
    "DiscreteDesign": "nrcgen.controller.sections",
    "Sections": "nrcgen.controller.sections",
    "discretize": "nrcgen.controller.sections",
    "sections": "nrcgen.controller.sections",
    "Design": "nrcgen.design",
    "load_design": "nrcgen.design",
    "parse_design": "nrcgen.design",
    "DesignAnalysis": "nrcgen.fixed.design_analysis",
    "analyze_design": "nrcgen.fixed.design_analysis",
    "to_control": "nrcgen.fixed.design_analysis",
    "FixedDesign": "nrcgen.fixed.quantize",
    "quantize": "nrcgen.fixed.quantize",
    "LTI": "nrcgen.lti.system",
    "design_with_plant": "nrcgen.lti.modal",
    "plant_from_control": "nrcgen.lti.modal",
    "plant_to_control": "nrcgen.lti.modal",
    "simulate_closed_loop": "nrcgen.sim.closedloop",
    "simulate_bittrue": "nrcgen.sim.engine",
    "simulate_float": "nrcgen.sim.engine",
    "run_verification": "nrcgen.verify.tools",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'nrcgen' has no attribute {name!r}")


__all__ = [
    "LTI",
    "Analysis",
    "Design",
    "DesignAnalysis",
    "DesignError",
    "DiscreteDesign",
    "FixedDesign",
    "NrcgenError",
    "QuantizationError",
    "SampledAnalysis",
    "Sections",
    "VerificationError",
    "__version__",
    "analyze",
    "analyze_design",
    "analyze_sampled",
    "build_files",
    "design_with_plant",
    "discretize",
    "load_design",
    "parse_design",
    "plant_from_control",
    "plant_to_control",
    "quantize",
    "render",
    "run_verification",
    "sections",
    "simulate_bittrue",
    "simulate_closed_loop",
    "simulate_float",
    "to_control",
    "write_build",
]
