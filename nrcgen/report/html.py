"""report.html: the tables of report.md and the figures in one self-contained page.

No script and no external resource (it reads offline); the figures are the inline SVG of
:mod:`nrcgen.report.figures`; every number is a value of report.json
(:func:`nrcgen._json.round_floats`) rounded for reading by
:mod:`nrcgen.report.numbers`, so each is reproducible from the command that made it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from markupsafe import Markup

from nrcgen.report import numbers
from nrcgen.report.data import (
    DAMPING_RULE_NOTE,
    PAPER_TARGETS,
    banks_tables,
    cell,
    damping_rows,
    hardware_tables,
    limit_cycle_tables,
    loop_rows,
    measured_plant_tables,
    report_environment,
    requirements_table,
    robustness_table,
    round_floats,
    show,
)
from nrcgen.report.figures import TRACKING_COLUMNS, plot_caption
from nrcgen.report.svgplot import SVG_NAMESPACE


def _rows(items: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> list[list[str]]:
    """Cells by each column's report.json key (its last dotted part names the quantity)."""
    return [
        [cell(_get(item, column), column.rsplit(".", 1)[-1]) for column in columns]
        for item in items
    ]


def _get(item: Mapping[str, Any], dotted: str) -> Any:
    value: Any = item
    for part in dotted.split("."):
        value = value.get(part) if isinstance(value, Mapping) else None
    return value


def _verification(data: Any) -> dict[str, Any] | None:
    if not isinstance(data, Mapping):
        return None
    rows = []
    for target in data.get("targets", []):
        mismatch = target.get("first_mismatch")
        text = "-"
        if mismatch and "file" in mismatch:  # the sources against the design's
            text = f"{show(mismatch.get('file'))}: line {show(mismatch.get('line'))}"
        elif mismatch:
            text = (
                f"sample {show(mismatch.get('sample'))} ({show(mismatch.get('node'))}): "
                f"got {show(mismatch.get('got'))}, model {show(mismatch.get('expected'))}"
            )
        rows.append(
            [
                show(target.get("target")),
                show(target.get("samples")),
                show(target.get("passed")),
                text,
                show(target.get("detail") or None),
            ]
        )
    return {
        "passed": show(data.get("passed")),
        "status_class": "pass" if data.get("passed") is True else "fail",
        "stimulus": show(data.get("stimulus")),
        "rows": rows,
    }


def _measured_error(data: Any) -> list[str] | None:
    """One row: max and RMS of u_fixed - u_float (LSB, units), SQNR, measured/bound."""
    if not isinstance(data, Mapping):
        return None
    keys = ("max_lsb", "max", "rms_lsb", "rms", "sqnr_db", "measured_over_bound", "samples")
    return [cell(data.get(key), key) for key in keys]


def _mutation(data: Any) -> dict[str, Any] | None:
    """The mutation coverage of the vectors: counts, the equivalent ones by proof, the
    survivors."""
    if not isinstance(data, Mapping):
        return None
    equivalent = [e for e in data.get("equivalent_mutants", []) if isinstance(e, Mapping)]
    return {
        "killed": show(data.get("killed")),
        "total": show(data.get("total")),
        "added_samples": show(data.get("added_samples")),
        "equivalent": show(data.get("equivalent")),
        "limits": show((data.get("equivalent_by_proof") or {}).get("limit")),
        "every_code": [show(e.get("mutant")) for e in equivalent if e.get("proof") != "limit"],
        "survivors": [show(s) for s in data.get("survivors", [])],
    }


def _bandwidths(data: Any) -> list[list[str]] | None:
    """Rows per engine: measured and analytic +-1/+-3 dB bandwidths of the closed loop."""
    if not isinstance(data, Mapping):
        return None
    keys = ("bandwidth_1db_hz", "bandwidth_3db_hz", "analytic_1db_hz", "analytic_3db_hz", "peak_db")
    return [
        [str(engine)] + [cell(values.get(key), key) for key in keys]
        for engine, values in data.items()
        if isinstance(values, Mapping)
    ]


def _tracking(data: Any) -> dict[str, Any] | None:
    """The tracking table of report["tracking"] (a dict with "table", or the rows)."""
    table = data.get("table") if isinstance(data, Mapping) else data
    if not isinstance(table, list) or not table:
        return None
    keys = [k for k in TRACKING_COLUMNS if any(k in row for row in table)]
    keys += sorted({k for row in table for k in row} - set(keys))
    return {"columns": keys, "rows": _rows(table, keys)}


def _noise(closed_loop: Any) -> str | None:
    """The sentence over the tracking table when the design declares noise (its columns
    ``*_noise``), or None."""
    noise = (closed_loop or {}).get("noise")
    if not isinstance(noise, Mapping):
        return None
    return (
        "The *_noise columns are the runs with the design file's noise: sensor rms "
        f"{numbers.figure(noise.get('sensor_rms'))} (measured units, before the ADC), "
        f"disturbance rms {numbers.figure(noise.get('disturbance_rms'))} (command units, "
        f"at the plant input), seed {show(noise.get('seed'))}; the others are noise-free. "
        "rms_over_max = e_rms/e_max (1/sqrt 2 = 0.707 for a sinusoidal error)."
    )


def html_context(report: Mapping[str, Any], plots: Mapping[str, str]) -> dict[str, Any]:
    """Everything report.html.j2 prints, as strings (numbers: report.json's values rounded
    by :mod:`nrcgen.report.numbers`)."""
    r: Any = round_floats(dict(report))
    fixed, discrete = r["fixed"], r["discrete"]
    build = r.get("build")
    figures: dict[str, list[dict[str, Any]]] = {
        g: [] for g in ("loops", "gamma", "sections", "error", "banks", "tracking", "other")
    }
    for name, svg in plots.items():
        group, caption = plot_caption(name)
        figures[group].append(
            {
                "name": name,
                "caption": caption,
                # in HTML the <svg> element is in the SVG namespace without xmlns
                "svg": Markup(svg.replace(f' xmlns="{SVG_NAMESPACE}"', "", 1).rstrip("\n")),
            }
        )
    inner_c, inner_d, inner_f = r["inner_loop"], discrete["inner_loop"], fixed["inner_loop"]
    return {
        "design": r["design"],
        "version": show(_get(r, "build.version")),
        "design_hash": show(_get(r, "build.design_hash")),
        "sample_time_s": numbers.seconds(r["sample_time_s"]),
        "gamma": numbers.gamma(r["gamma"]),
        "k": numbers.nrc_gain(r["k"], r["gamma"]),
        "loops": loop_rows(r),
        "targets": PAPER_TARGETS,
        "damping": damping_rows(inner_c, r["tuning"]["n"]),
        "damping_rule": DAMPING_RULE_NOTE,
        "inner": {
            "damping_continuous": numbers.damping(inner_c.get("resonant_damping_ratio")),
            "damping_sampled": numbers.damping(inner_d.get("resonant_damping_ratio")),
            "slow_pole_hz": numbers.hz(inner_f.get("slow_pole_hz")),
            "time_constant_s": numbers.seconds(inner_f.get("time_constant_s")),
        },
        "gamma_summary": [
            numbers.gamma(fixed.get("gamma_requested")),
            numbers.gamma(fixed.get("gamma_effective")),
            numbers.ratio(fixed.get("one_minus_gamma_effective")),
            numbers.coefficient(fixed.get("k"), fixed["k_format"]),
            numbers.coefficient(fixed.get("k_quantized"), fixed["k_format"]),
            numbers.count(fixed.get("k_quantized_raw")),
            show(fixed.get("nrc_structure")),
        ],
        "gamma_table": _rows(
            fixed["gamma_table"],
            (
                "frac_bits",
                "df1_round_gamma_effective",
                "df1_round_stable",
                "chosen_gamma_effective",
                "chosen_stable",
            ),
        ),
        "rounding": show(fixed["rounding"]),
        "overflow": show(fixed["overflow"]),
        "error_bound_lsb": numbers.lsb(fixed["error_bound_command_lsb"]),
        "nodes": _rows(
            fixed["nodes"],
            (
                "name",
                "format.signed",
                "format.word",
                "format.integer",
                "range_bound",
                "rounded",
                "accumulator_bits",
            ),
        ),
        "coefficients": [
            [
                show(c["name"]),
                numbers.coefficient(c["value"], c["format"]),
                numbers.coefficient(c["quantized"], c["format"]),
                numbers.count(c["raw"]),
                numbers.count(c["format"]["word"]),
                numbers.count(c["format"]["integer"]),
            ]
            for c in fixed["coefficients"]
        ],
        "sections": _rows(
            discrete.get("sections", []),
            (
                "name",
                "max_mag_error_db",
                "max_phase_error_deg",
                "phase_error_at_f1_deg",
                "max_rel_error",
                "f_max_hz",
            ),
        ),
        "build": None
        if build is None
        else {
            "latency_cycles": show(build.get("latency_cycles")),
            "cycles_per_sample": show(build.get("cycles_per_sample")),
            "clock_hz": numbers.hz(build.get("clock_hz")),
            "vector_samples": show(build.get("vector_samples")),
            "targets": ", ".join(show(t) for t in build.get("targets", [])),
            "files": [show(f) for f in build.get("files", [])],
        },
        "verification": _verification(r.get("verification")),
        "tracking": _tracking(
            r.get("tracking") or (r.get("closed_loop") or {}).get("tracking_table")
        ),
        "noise": _noise(r.get("closed_loop")),
        "measured_error": _measured_error(r.get("fixed", {}).get("measured_error")),
        "mutation": _mutation(r.get("fixed", {}).get("mutation_coverage")),
        "bandwidths": _bandwidths((r.get("closed_loop") or {}).get("bandwidths")),
        "limit_cycles": limit_cycle_tables(r.get("limit_cycles")),
        "hardware": hardware_tables(r),
        "requirements": requirements_table(r),
        "measured_plant": measured_plant_tables(r),
        "robustness": robustness_table(r),
        "banks": banks_tables(r),
        "figures": figures,
    }


def render_html(report: dict[str, Any], plots: dict[str, str]) -> str:
    """report.html: one self-contained page (inline CSS, no script), the plots inline.

    Inline ``<svg>`` rather than ``<img>`` data URIs: a third smaller (no base64), and the
    figures' text is the page's, found by the browser's search and copied as text. The
    figures' ids carry their plot name (:class:`~nrcgen.report.svgplot.Figure`), so they stay
    unique in the page."""
    template = report_environment().get_template("report/report.html.j2")
    return template.render(r=html_context(report, plots))
