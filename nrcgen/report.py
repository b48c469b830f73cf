"""Reports: deterministic JSON and the Markdown summary of a build (report/ of a build).

Every number in report.md is taken from the same rounded values that report.json holds,
so each is reproducible from the command that made it.
"""

from __future__ import annotations

import json
import math
from typing import Any

from nrcgen.codegen import _environment

#: Significant digits of floats in JSON output: keeps output stable across BLAS builds
#: (eigenvalues differ in the last bits) while far finer than any engineering use.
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


def show(value: Any) -> str:
    """A report value as text, in report.md and report.html alike: None '-', bools
    yes/no, else str."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return str(value)


def render_markdown(report: dict[str, Any]) -> str:
    """report.md: the tables of report.json for a person (values as report.json has them)."""
    data: Any = round_floats(report)
    env = _environment()
    env.filters["show"] = show
    return env.get_template("report/report.md.j2").render(r=data)
