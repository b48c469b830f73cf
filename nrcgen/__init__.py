"""nrcgen: bit-true fixed-point C and VHDL from an NRC active-damping + tracking design.

The API below loads its modules (numpy, scipy, pydantic) on first use (PEP 562), so that
``nrcgen`` and ``python -m nrcgen`` start with nothing but the error classes loaded and
handle Ctrl-C from the first moment (:mod:`nrcgen.__main__`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from nrcgen.errors import DesignError, NrcgenError, QuantizationError, VerificationError

if TYPE_CHECKING:
    from nrcgen.analysis.continuous import Analysis, analyze
    from nrcgen.design.schema import Design, load_design, parse_design

__version__ = "0.1.0"

_LAZY = {
    "Analysis": "nrcgen.analysis.continuous",
    "analyze": "nrcgen.analysis.continuous",
    "Design": "nrcgen.design.schema",
    "load_design": "nrcgen.design.schema",
    "parse_design": "nrcgen.design.schema",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'nrcgen' has no attribute {name!r}")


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
