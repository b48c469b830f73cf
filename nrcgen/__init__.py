"""nrcgen: bit-true fixed-point C and VHDL from an NRC active-damping + tracking design."""

from __future__ import annotations

from nrcgen.analysis import Analysis, analyze
from nrcgen.config import Design, load_design, parse_design
from nrcgen.errors import DesignError, NrcgenError, QuantizationError, VerificationError

__version__ = "0.1.0"

__all__ = [
    "Analysis",
    "Design",
    "DesignError",
    "NrcgenError",
    "QuantizationError",
    "VerificationError",
    "__version__",
    "analyze",
    "load_design",
    "parse_design",
]
