"""Reports: deterministic JSON and the Markdown summary of a build (report/ of a build).

Every number in report.md is taken from the same rounded values that report.json holds,
so each is reproducible from the command that made it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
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
    tables = {"limit_cycles": limit_cycle_tables(data.get("limit_cycles"))}
    return env.get_template("report/report.md.j2").render(r=data, tables=tables)


def cell(value: Any) -> str:
    """A table cell: :func:`show`, a mapping as 'key: value, ...' (e.g. event counts)."""
    if isinstance(value, Mapping):
        return ", ".join(f"{k}: {show(v)}" for k, v in value.items()) or "-"
    if isinstance(value, list):
        return ", ".join(show(v) for v in value) or "-"
    return show(value)


def limit_cycle_tables(data: Any) -> dict[str, Any] | None:
    """The limit-cycle runs (alone and in the loop) and the truncation-offset rows as
    table cells, for report.md and report.html alike."""
    if not isinstance(data, Mapping):
        return None
    columns = ("kind", "period", "amplitude_lsb", "command_last", "float_deviation_lsb", "moving")
    runs = [
        ["controller alone", show(case.get("input"))] + [cell(case.get(c)) for c in columns]
        for case in data.get("open_loop", [])
    ] + [
        ["closed loop", f"r = {show(case.get('reference'))}"] + [cell(case.get(c)) for c in columns]
        for case in data.get("closed_loop", [])
    ]
    offset = data.get("truncation_offset")
    rows = []
    if isinstance(offset, Mapping):
        keys = (
            "gamma_effective",
            "amplification",
            "command_bias_lsb",
            "command_dc_asymptote_lsb",
            "measured_mean_lsb",
            "predicted_mean_lsb",
            "predicted_from_measured_bias_lsb",
        )
        for mode in ("truncate", "round-half-even"):
            if isinstance(offset.get(mode), Mapping):
                rows.append([mode] + [show(offset[mode].get(k)) for k in keys])
        rows.append(
            ["truncate - half-even", "", "", "", ""]
            + [
                show(offset.get(k))
                for k in (
                    "measured_difference_lsb",
                    "predicted_difference_lsb",
                    "predicted_from_measured_bias_difference_lsb",
                )
            ]
        )
    return {
        "rounding": show(data.get("rounding")),
        "samples": show(data.get("samples")),
        "window": show(data.get("window")),
        "max_period": show(data.get("max_period")),
        "runs": runs,
        "offset": rows,
        "dither_lsb": show(offset.get("dither_lsb")) if isinstance(offset, Mapping) else "-",
        "offset_window": show(offset.get("window")) if isinstance(offset, Mapping) else "-",
        "offset_samples": show(offset.get("samples")) if isinstance(offset, Mapping) else "-",
    }
