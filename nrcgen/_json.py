"""Deterministic JSON for machines: what report.json and ``nrcgen analyze --json`` hold.

Floats keep :data:`JSON_DIGITS` significant digits: stable across BLAS builds (eigenvalues
differ in their last bits) while far finer than any engineering use; people read the
figures rounded by :mod:`nrcgen.report.numbers`. Base utility: ``verify`` records its
result in report.json with it, below the report layer.
"""

from __future__ import annotations

import json
import math

#: Significant digits of floats in JSON output.
JSON_DIGITS = 10


def round_floats(value: object, digits: int = JSON_DIGITS) -> object:
    """Round every float in a JSON-like structure to ``digits`` significant digits."""
    if isinstance(value, float):
        if value == 0.0 or not math.isfinite(value):
            return value
        return float(f"{value:.{digits}g}")
    if isinstance(value, dict):
        return {key: round_floats(item, digits) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [round_floats(item, digits) for item in value]
    return value


def to_json(data: object) -> str:
    """Deterministic JSON: sorted keys, rounded floats, no NaN or infinity."""
    return json.dumps(round_floats(data), sort_keys=True, indent=2, allow_nan=False) + "\n"
