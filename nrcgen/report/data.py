"""Reports: deterministic JSON and the Markdown summary of a build (report/ of a build).

Every number in report.md is report.json's value rounded for a person by the rule of
:mod:`nrcgen.report.numbers`, so each is reproducible from the command that made it. The words
shared by report.md, report.html and ``nrcgen analyze`` (the loops beside the paper's
margin targets, the complete-damping rule beside what the real loop does) are made here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import jinja2

from nrcgen._json import round_floats
from nrcgen.analysis.continuous import InnerLoop
from nrcgen.analysis.tuning import PAPER_GAIN_MARGIN_DB, PAPER_PHASE_MARGIN_DEG
from nrcgen.codegen import environment
from nrcgen.design.schema import NOMINAL
from nrcgen.fixed.requirements import LOOPS
from nrcgen.report import numbers
from nrcgen.report.numbers import for_key, show


def report_environment() -> jinja2.Environment:
    """The template environment with the figure filters of :mod:`nrcgen.report.numbers`: the one
    place they are registered, for report.md and report.html."""
    env = environment()
    env.filters.update(numbers.FILTERS)
    return env


def render_markdown(report: dict[str, Any]) -> str:
    """report.md: the tables of report.json for a person (its values, rounded by
    :mod:`nrcgen.report.numbers`)."""
    data: Any = round_floats(report)
    tables = {
        "loops": loop_rows(data),
        "targets": PAPER_TARGETS,
        "damping": damping_rows(data["inner_loop"], data["tuning"]["n"]),
        "damping_rule": DAMPING_RULE_NOTE,
        "limit_cycles": limit_cycle_tables(data.get("limit_cycles")),
        "hardware": hardware_tables(data),
        "requirements": requirements_table(data),
        "measured_plant": measured_plant_tables(data),
        "robustness": robustness_table(data),
        "banks": banks_tables(data),
    }
    return report_environment().get_template("report/report.md.j2").render(r=data, tables=tables)


def cell(value: Any, key: str = "") -> str:
    """A table cell: the value by its report.json key (:func:`nrcgen.report.numbers.for_key`), a
    mapping as 'key: value, ...' (e.g. event counts)."""
    return for_key(key, value)


#: The paper's margin targets as the reports name them (constants: nrcgen.analysis.tuning).
PAPER_TARGETS = (
    f"paper's targets GM >= {numbers.figure(PAPER_GAIN_MARGIN_DB)} dB, "
    f"PM >= {numbers.figure(PAPER_PHASE_MARGIN_DEG)} deg (Sec. IV-A-1)"
)


def margin_verdict(value: float | None, target: float, stable: bool) -> str:
    """'met' or 'not met' for a margin against a target (an unstable loop meets none; no
    crossing: nothing to compare)."""
    if not stable:
        return "not met (loop unstable)"
    if value is None:
        return "no crossing"
    return "met" if value >= target else "not met"


def margin_verdicts(
    gain_margin_db: float | None, phase_margin_deg: float | None, stable: bool
) -> tuple[str, str]:
    """The verdicts of an outer loop's GM and PM against the paper's targets."""
    return (
        margin_verdict(gain_margin_db, PAPER_GAIN_MARGIN_DB, stable),
        margin_verdict(phase_margin_deg, PAPER_PHASE_MARGIN_DEG, stable),
    )


def margin_targets(
    gain_margin_db: float | None, phase_margin_deg: float | None, stable: bool
) -> tuple[str, str]:
    """(GM, PM) against the paper's targets: "paper's target >= 6 dB: not met"."""
    gm, pm = margin_verdicts(gain_margin_db, phase_margin_deg, stable)
    return (
        f"paper's target >= {numbers.figure(PAPER_GAIN_MARGIN_DB)} dB: {gm}",
        f"paper's target >= {numbers.figure(PAPER_PHASE_MARGIN_DEG)} deg: {pm}",
    )


def loop_rows(data: Mapping[str, Any]) -> list[list[str]]:
    """The loops table of report.md and report.html: per loop (continuous, sampled with the
    float and with the fixed-point controller) stability, margins, bandwidths, the peak of
    |T_yr| and the margins against the paper's targets."""
    rows = []
    for label, loops in (
        ("continuous", data),
        ("sampled, float controller", data["discrete"]),
        ("sampled, fixed-point controller", data["fixed"]),
    ):
        outer, dual = loops["outer_loop"], loops["dual_loop"]
        gm, pm = margin_verdicts(
            outer.get("gain_margin_db"), outer.get("phase_margin_deg"), bool(outer["stable"])
        )
        rows.append(
            [
                label,
                show(outer["stable"]),
                numbers.db(outer.get("gain_margin_db")),
                numbers.deg(outer.get("phase_margin_deg")),
                numbers.hz(outer.get("crossover_hz")),
                numbers.hz(dual.get("bandwidth_1db_hz")),
                numbers.hz(dual.get("bandwidth_3db_hz")),
                numbers.db(dual.get("peak_db")),
                f"GM {gm}, PM {pm}",
            ]
        )
    return rows


#: What the complete-damping rows mean, for the reports.
DAMPING_RULE_NOTE = (
    "The rule n >= 2(sqrt2 + zeta) (paper Sec. III-A-3; with a load factor eta on the first "
    "mode, n >= 2 eta (sqrt2 + zeta), Sec. III-B) is the condition for the ideal one-mode "
    "plant (no delay, gamma = 1); zeta_d is what the real loop does: the damping ratio of "
    "the resonant pair of G_d on this plant (continuous, delay as Pade)."
)


def loop_state(stable: object, marginal: object) -> str:
    """'marginal', 'stable' or 'UNSTABLE'."""
    if marginal:
        return "marginal"
    return "stable" if stable else "UNSTABLE"


#: The complete-damping rules (Sec. III-A-3, Sec. III-B) as the damping rows name them.
NOMINAL_RULE = "n >= 2(sqrt2 + zeta)"
LOAD_RULE = "n >= 2 eta (sqrt2 + zeta)"


def load_case(eta: object) -> str:
    return f"load eta = {numbers.figure(eta)}"


def damping_row(
    case: str,
    rule: str,
    n_min: object,
    n: object,
    met: object,
    zeta: object,
    completely_damped: object,
    state: str,
) -> list[str]:
    """One row of :func:`damping_rows`: [case, ideal one-mode rule, n, rule met, zeta_d on
    this plant, completely damped there, inner-loop state]."""
    return [
        case,
        f"{rule} = {numbers.figure(n_min)}",
        numbers.figure(n),
        "met" if met else "not met",
        numbers.damping(zeta),
        show(bool(completely_damped)),
        state,
    ]


def damping_rows(inner: Mapping[str, Any], n: object) -> list[list[str]]:
    """The complete-damping rule beside the real loop, nominal and per load factor eta, from
    report.json's ``inner_loop`` (:func:`damping_row`). The rule can be met while the real
    pair is not completely damped."""

    def row(case: str, rule: str, n_min: Any, met: Any, loop: Mapping[str, Any]) -> list[str]:
        zeta, complete = loop.get("resonant_damping_ratio"), loop.get("resonant_completely_damped")
        state = loop_state(loop.get("stable"), loop.get("marginal"))
        return damping_row(case, rule, n_min, n, met, zeta, complete, state)

    rows = [
        row(
            "nominal",
            NOMINAL_RULE,
            inner["complete_damping_n_min"],
            inner["complete_damping_rule_met"],
            inner,
        )
    ]
    for load in inner.get("load_robustness", []):
        rows.append(
            row(load_case(load["eta"]), LOAD_RULE, load["rule_n_min"], load["rule_met"], load)
        )
    return rows


def analysis_damping_rows(inner: InnerLoop, n: float) -> list[list[str]]:
    """:func:`damping_rows` of the continuous analysis itself (``nrcgen analyze``)."""
    rows = [
        damping_row(
            "nominal",
            NOMINAL_RULE,
            inner.complete_damping_n_min,
            n,
            inner.complete_damping_rule_met,
            inner.resonant_damping_ratio,
            inner.resonant_completely_damped,
            loop_state(inner.stable, inner.marginal),
        )
    ]
    for load in inner.load_robustness:
        rows.append(
            damping_row(
                load_case(load.eta),
                LOAD_RULE,
                load.rule_n_min,
                n,
                load.rule_met,
                load.resonant_damping_ratio,
                load.resonant_completely_damped,
                loop_state(load.stable, load.marginal),
            )
        )
    return rows


def limit_cycle_tables(data: Any) -> dict[str, Any] | None:
    """The limit-cycle runs (alone and in the loop) and the truncation-offset rows as
    table cells, for report.md and report.html alike."""
    if not isinstance(data, Mapping):
        return None
    columns = ("kind", "period", "amplitude_lsb", "command_last", "float_deviation_lsb", "moving")
    runs = [
        ["controller alone", show(case.get("input"))] + [cell(case.get(c), c) for c in columns]
        for case in data.get("open_loop", [])
    ] + [
        ["closed loop", f"r = {show(case.get('reference'))}"]
        + [cell(case.get(c), c) for c in columns]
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
                rows.append([mode] + [cell(offset[mode].get(k), k) for k in keys])
        rows.append(
            ["truncate - half-even", "", "", "", ""]
            + [
                cell(offset.get(k), k)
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
        "dither_lsb": cell(offset.get("dither_lsb"), "dither_lsb")
        if isinstance(offset, Mapping)
        else "-",
        "offset_window": show(offset.get("window")) if isinstance(offset, Mapping) else "-",
        "offset_samples": show(offset.get("samples")) if isinstance(offset, Mapping) else "-",
    }


#: The synthesized counts of report.json's ``hardware.synthesis.architectures.*.xilinx``
#: (yosys ``synth_xilinx -family xc7``), as the hardware table's columns name them.
XILINX_COUNTS = (
    ("dsp48e1", "DSP48E1"),
    ("lut", "LUT"),
    ("ff", "FF"),
    ("carry4", "CARRY4"),
    ("bram", "BRAM"),
    ("lutram", "LUT RAM"),
)


def chosen_by_text(why: object) -> str:
    """Why the build has its architecture, from ``hardware.chosen_by``: the design file's
    key, or the default's reason."""
    text = show(why)
    if text == "hardware.architecture":
        return "set by hardware.architecture in the design file"
    return text.replace("default: ", "the default: ", 1) if text.startswith("default: ") else text


def _mapping(value: Any) -> Mapping[str, Any]:
    return value if isinstance(value, Mapping) else {}


#: The hardware table's columns: always, and those of the synthesized figures.
HARDWARE_COLUMNS = (
    "architecture",
    "latency (cycles)",
    "latency (µs)",
    "% of sample period",
    "fits the sample period",
)
SYNTHESIS_COLUMNS = (
    *(label for _key, label in XILINX_COUNTS),
    "Fmax (MHz, ECP5 after place-and-route)",
    "synthesis xc7 (s)",
    "ECP5 (s)",
)


def _latency_cells(entry: Mapping[str, Any]) -> list[str]:
    """An architecture's latency (cycles, µs, % of the sample period) and whether it fits;
    '-' and 'not supported' for one that cannot compute the design."""
    if not entry.get("supported"):
        return ["-", "-", "-", "not supported"]
    return [
        numbers.count(entry.get("latency_cycles")),
        numbers.microseconds(entry.get("latency_s")),
        numbers.percent(entry.get("latency_share")),
        show(entry.get("fits")),
    ]


def _synthesis_cells(figures: Mapping[str, Any]) -> list[str]:
    """An architecture's synthesized counts (xc7), its ECP5 Fmax (✓ at or above the clock,
    ✗ below) and both tools' times; '-' for what was not synthesized."""
    xilinx, ecp5 = _mapping(figures.get("xilinx")), _mapping(figures.get("ecp5"))
    ok = figures.get("fmax_ok")
    mark = " ✓" if ok is True else " ✗" if ok is False else ""
    fmax = numbers.hz(ecp5["fmax_mhz"]) + mark if ecp5.get("fmax_mhz") is not None else "-"
    return [
        *(numbers.count(xilinx.get(key)) for key, _label in XILINX_COUNTS),
        fmax,
        numbers.seconds(xilinx.get("seconds")),
        numbers.seconds(ecp5.get("seconds")),
    ]


def _synthesis_note(synthesis: Mapping[str, Any]) -> dict[str, Any]:
    """The tools, the ECP5 devices and the critical path per architecture."""
    ecp5 = {
        str(name): _mapping(figures.get("ecp5"))
        for name, figures in _mapping(synthesis.get("architectures")).items()
        if isinstance(figures, Mapping) and figures.get("ecp5")
    }
    nextpnr = synthesis.get("nextpnr")
    return {
        "clock_mhz": numbers.mhz(synthesis.get("clock_hz")),
        "yosys": show(synthesis.get("yosys")),
        "nextpnr": show(nextpnr) if nextpnr else None,
        "devices": ", ".join(sorted({show(e.get("device")) for e in ecp5.values()})) or "-",
        "critical": [
            f"{name}: from {show(e.get('critical_from'))} to {show(e.get('critical_to'))}"
            for name, e in ecp5.items()
            if e.get("critical_from") or e.get("critical_to")
        ],
    }


def hardware_tables(data: Mapping[str, Any]) -> dict[str, Any] | None:
    """report.json's ``hardware`` as report.md and report.html print it (None without it):
    the architecture built and why, clock and latency, the sampled margins without and
    with the computational delay, and per architecture its latency, whether it fits and,
    when the report has them, the synthesized figures (a design with coefficient banks:
    a second row per architecture with bank 0 alone, what the banks cost)."""
    hardware = data.get("hardware")
    if not isinstance(hardware, Mapping):
        return None
    built = hardware.get("architecture")
    synthesis = hardware.get("synthesis")
    synthesized = (
        _mapping(synthesis.get("architectures")) if isinstance(synthesis, Mapping) else None
    )
    rows, unsupported = [], []
    architectures = _mapping(hardware.get("architectures"))
    # the built one first, the others by name (report.json's order: the same in both texts)
    for name, entry in sorted(architectures.items(), key=lambda item: (item[0] != built, item[0])):
        row = [f"{name} (built)" if name == built else str(name), *_latency_cells(entry)]
        if not entry.get("supported"):
            unsupported.append(f"{name}: {show(entry.get('reason'))}")
        figures = _mapping(synthesized.get(name)) if synthesized is not None else {}
        if synthesized is not None:
            row += _synthesis_cells(figures)
        one_bank = _mapping(figures.get("one_bank"))
        if one_bank:  # a design with coefficient banks: their cost beside bank 0 alone
            row[0] += f", {numbers.count(figures.get('banks'))} banks"
        rows.append(row)
        if one_bank:
            rows.append([f"{name}, bank 0 alone", *_latency_cells(entry)])
            rows[-1] += _synthesis_cells(one_bank)
    margins = _mapping(hardware.get("margins"))
    delay_us = numbers.microseconds(hardware.get("computation_delay_s"))
    margin_rows = [
        [label, numbers.db(m.get("gain_margin_db")), numbers.deg(m.get("phase_margin_deg"))]
        for label, m in (
            ("without the computational delay", _mapping(margins.get("without_latency"))),
            (
                f"with the computational delay ({delay_us} µs)",
                _mapping(margins.get("with_latency")),
            ),
        )
    ]
    return {
        "architecture": show(built),
        "chosen_by": chosen_by_text(hardware.get("chosen_by")),
        "clock_mhz": numbers.mhz(hardware.get("clock_hz")),
        "cycles_per_sample": numbers.count(hardware.get("cycles_per_sample")),
        "latency_cycles": numbers.count(hardware.get("latency_cycles")),
        "latency_us": numbers.microseconds(hardware.get("latency_s")),
        "latency_percent": numbers.percent(hardware.get("latency_share")),
        "sample_time_us": numbers.microseconds(data.get("sample_time_s")),
        "margins": margin_rows,
        "columns": [*HARDWARE_COLUMNS, *(SYNTHESIS_COLUMNS if synthesized is not None else ())],
        "rows": rows,
        "unsupported": unsupported,
        "synthesis": _synthesis_note(synthesis) if isinstance(synthesis, Mapping) else None,
    }


#: How the requirements table names each requirement (name, unit).
REQUIREMENT_LABELS = {
    "gain_margin_db": ("GM", "dB"),
    "phase_margin_deg": ("PM", "deg"),
    "bandwidth_1db_hz": ("+-1 dB bandwidth", "Hz"),
    "bandwidth_3db_hz": ("+-3 dB bandwidth", "Hz"),
    "resonant_damping_ratio": ("resonant damping ratio", ""),
    "peak_tyr_db": ("peak T_yr", "dB"),
    "peak_syn_db": ("peak S_yn", "dB"),
    "error_bound_command_lsb": ("command error bound", "LSB"),
}
#: The requirements table's column title of each loop (:data:`nrcgen.fixed.requirements.LOOPS`).
REQUIREMENT_LOOP_TITLES = {
    "continuous": "continuous",
    "sampled_float": "sampled, float controller",
    "sampled_fixed": "sampled, fixed-point controller",
}


def requirements_table(data: Mapping[str, Any]) -> dict[str, Any] | None:
    """report.json's ``requirements`` as a table (None without): a row per requirement
    and plant ("GM >= 6.00 dB", a variant's rows named "(plant NAME)"), a column per loop
    with the value and met / NOT MET ("-": not a figure of that loop), and the verdict."""
    requirements = data.get("requirements")
    if not isinstance(requirements, Mapping):
        return None
    checks = list(requirements.get("checks") or [])
    rows = []
    keys = dict.fromkeys((str(c["requirement"]), str(c.get("plant", NOMINAL))) for c in checks)
    for name, plant in keys:
        mine = {
            c["loop"]: c
            for c in checks
            if c["requirement"] == name and c.get("plant", NOMINAL) == plant
        }
        first = next(iter(mine.values()))
        label, unit = REQUIREMENT_LABELS.get(name, (name, ""))
        sign = ">=" if first["bound"] == "min" else "<="
        where = "" if plant == NOMINAL else f" (plant {plant})"
        row = [f"{label} {sign} {numbers.for_key(name, first['limit'])} {unit}".rstrip() + where]
        for loop in LOOPS:
            check = mine.get(loop)
            if check is None:
                row.append("-")
                continue
            value = (
                check["note"]
                if check["value"] is None or check["note"]
                else (numbers.for_key(name, check["value"]))
            )
            row.append(f"{value} {'met' if check['passed'] else 'NOT MET'}")
        rows.append(row)
    failed = sum(1 for c in checks if not c["passed"])
    verdict = (
        f"all {len(checks)} checks met"
        if failed == 0
        else f"NOT MET: {failed} of {len(checks)} checks"
    )
    return {
        "columns": ["requirement", *(REQUIREMENT_LOOP_TITLES[loop] for loop in LOOPS)],
        "rows": rows,
        "verdict": verdict,
    }


def _nyquist_cell(count: object) -> str:
    if not isinstance(count, Mapping):
        return "-"
    poles = count.get("unstable_poles")
    text = "stable" if poles == 0 else f"UNSTABLE ({poles} poles)"
    if not count.get("resolved", True):
        text = (
            f"not resolved (|1 + L|/|L| = {numbers.significant(count.get('closest_approach'), 2)}"
            f" at {numbers.hz(count.get('closest_approach_hz'))} Hz, within the data's noise;"
            " the model's poles decide)"
        )
    if not count.get("end_below_one", True):
        text += f", |L| = {numbers.figure(count.get('end_gain'))} at the data's end"
    return text


def measured_plant_tables(data: Mapping[str, Any]) -> dict[str, Any] | None:
    """report.json's ``measured_plant`` (None without): a line on the data and G(0), the
    Nyquist counts per loop, and the model's error against the data per band."""
    plant = data.get("measured_plant")
    if not isinstance(plant, Mapping):
        return None
    low, high = plant["gamma_range"]
    summary = (
        f"{plant['file'] or 'in memory'}: {plant['points']} points, "
        f"{numbers.hz(plant['f_min_hz'])} .. {numbers.hz(plant['f_max_hz'])} Hz "
        f"(sha256 {str(plant['sha256'])[:16]}); G(0) from its {plant['measured_gain_points']} "
        f"points up to {numbers.hz(plant['measured_gain_f_max_hz'])} Hz: "
        f"{numbers.significant(plant['measured_gain'], 6)} +- "
        f"{numbers.significant(plant['measured_gain_uncertainty'], 2)} (the design's g "
        f"{numbers.significant(plant['gain'], 6)}), so gamma = k G(0) lies in "
        f"{numbers.gamma(low)} .. {numbers.gamma(high)} (design: {numbers.gamma(plant['gamma'])})"
    )
    read = _mapping(plant.get("inner_loop_from_gd"))
    if read.get("damping_ratio") is None:
        summary += (
            "; |G_d| on the data shows no isolated resonant peak near f_1 (damped beyond "
            "what its magnitude shows, or beside another mode; zeta_d is the model's poles')"
        )
    else:
        low_hz, high_hz = read["half_power_hz"]
        summary += (
            f"; |G_d| on the data peaks at {numbers.hz(read['peak_hz'])} Hz, half-power "
            f"{numbers.hz(low_hz)} .. {numbers.hz(high_hz)} Hz: zeta_d ~ "
            f"{numbers.damping(read['damping_ratio'])} (an isolated mode's reading)"
        )
    loops = (
        ("continuous", data.get("nyquist")),
        ("sampled, float controller", _mapping(data.get("discrete")).get("nyquist")),
        ("sampled, fixed point", _mapping(data.get("fixed")).get("nyquist")),
    )
    nyquist = [
        [
            name,
            _nyquist_cell(_mapping(counts).get("inner")),
            _nyquist_cell(_mapping(counts).get("dual")),
        ]
        for name, counts in loops
    ]
    errors = [
        [
            f"{numbers.hz(row['f_min_hz'])} .. {numbers.hz(row['f_max_hz'])}",
            numbers.count(row["points"]),
            numbers.ratio(row["rms_rel_error"]),
            numbers.ratio(row["max_rel_error"]),
            numbers.significant(row["max_mag_error_db"], 3),
            numbers.significant(row["max_phase_error_deg"], 3),
        ]
        for row in plant.get("model_error") or []
    ]
    comparison = []
    versus = plant.get("data_vs_model") or {}
    for figure, (label, unit) in ROBUSTNESS_LABELS.items():
        if figure == "resonant_damping_ratio":
            label = f"{label} (the model's poles)"
        row = [f"{label} ({unit})" if unit else label]
        for loop in ("continuous", "sampled_fixed"):
            pair = _mapping(versus.get(loop))
            for side in ("data", "model"):
                value = _mapping(pair.get(side)).get(figure)
                row.append(numbers.for_key(figure, value) if value is not None else "-")
        comparison.append(row)
    return {
        "summary": summary,
        "nyquist": nyquist,
        "errors": errors,
        "comparison": comparison if versus else [],
    }


#: How the robustness table names each figure of a loop (name, unit), in its row order.
ROBUSTNESS_LABELS = {
    "gain_margin_db": ("GM", "dB"),
    "phase_margin_deg": ("PM", "deg"),
    "crossover_hz": ("crossover", "Hz"),
    "bandwidth_1db_hz": ("+-1 dB bandwidth", "Hz"),
    "bandwidth_3db_hz": ("+-3 dB bandwidth", "Hz"),
    "peak_tyr_db": ("peak T_yr", "dB"),
    "peak_syn_db": ("peak S_yn", "dB"),
    "resonant_damping_ratio": ("resonant damping ratio", ""),
}
#: The mark of the worst plant's value in the robustness table.
WORST_MARK = " (worst)"


def _plant_change(plant: Mapping[str, Any]) -> str:
    """What a plant of the robustness table is: the nominal, its changes, or a whole plant."""
    if plant["name"] == NOMINAL:
        return "the design's plant"
    changes = plant.get("changes") or {}
    return numbers.for_key("", dict(changes)) if changes else "whole plant"


def robustness_table(data: Mapping[str, Any]) -> dict[str, Any] | None:
    """report.json's ``robustness`` as a table (None without): a column per plant (the
    nominal first), a row per loop and figure; the worst plant's value of each figure
    marked (:data:`WORST_MARK`), an unstable loop "UNSTABLE", a marginal inner loop (gamma =
    1) "marginal"; "-": no crossing (a margin)
    or beyond the analysed band (a bandwidth)."""
    robustness = data.get("robustness")
    if not isinstance(robustness, Mapping):
        return None
    plants = list(robustness.get("plants") or [])
    worst = robustness.get("worst") or {}
    rows = [["", "plant", *(_plant_change(plant) for plant in plants)]]
    for loop in LOOPS:
        title = REQUIREMENT_LOOP_TITLES[loop]
        for key, what in (("stable", "dual loop"), ("inner_stable", "inner loop")):
            states = (
                loop_state(
                    plant[loop][key], key == "inner_stable" and plant[loop].get("inner_marginal")
                )
                for plant in plants
            )
            rows.append([title, what, *states])
        for figure, (label, unit) in ROBUSTNESS_LABELS.items():
            cells = []
            for plant in plants:
                text = numbers.for_key(figure, plant[loop][figure])
                if worst.get(loop, {}).get(figure) == plant["name"]:
                    text += WORST_MARK
                cells.append(text)
            rows.append([title, f"{label} ({unit})" if unit else label, *cells])
    return {"columns": ["loop", "figure", *(plant["name"] for plant in plants)], "rows": rows}


def _bank_changes(bank: Mapping[str, Any], nominal: Mapping[str, Any]) -> str:
    """What a bank changes of the nominal's resolved sections ("damping.n 4"), or "the
    design's" for the nominal itself."""
    if bank is nominal:
        return "the design's"
    changes = [
        f"{section}.{key} {for_key(key, value)}"
        for section in ("damping", "tracking")
        for key, value in _mapping(bank.get(section)).items()
        if _mapping(nominal.get(section)).get(key) != value
    ]
    return ", ".join(changes) or "none"


def _requirements_cell(requirements: Any) -> str:
    checks = list(_mapping(requirements).get("checks") or [])
    if not checks:
        return "none declared"
    failed = sum(1 for c in checks if not c.get("passed"))
    return f"all {len(checks)} met" if failed == 0 else f"NOT MET: {failed} of {len(checks)}"


def _ordered(formats: Mapping[str, Any], nominal: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """The formats in the schedule's order (the nominal's ``nodes``; report.json sorts its
    keys): the same order in report.md and report.html."""
    order = [str(n.get("name")) for n in nominal.get("nodes") or [] if isinstance(n, Mapping)]
    rank = {name: i for i, name in enumerate(order)}
    return sorted(formats.items(), key=lambda item: (rank.get(item[0], len(rank)), item[0]))


def _switch_row(trip: str, switch: Mapping[str, Any]) -> list[str]:
    return [
        trip,
        f"{show(switch.get('from_name'))} -> {show(switch.get('to_name'))}",
        numbers.count(switch.get("sample")),
        numbers.seconds(switch.get("time_s")),
        numbers.count(switch.get("bump_lsb")),
        numbers.count(switch.get("jump_lsb")),
        numbers.figure(switch.get("jump")),
        numbers.count(switch.get("slew_lsb")),
        numbers.count(switch.get("stay_slew_lsb")),
    ]


#: The columns of :func:`banks_tables`' tables.
BANK_COLUMNS = (
    "bank",
    "changes",
    "gamma_eff",
    "inner loop",
    "dual loop",
    "GM (dB)",
    "PM (deg)",
    "+-3 dB (Hz)",
    "error bound (LSB)",
    "own formats (LSB)",
    "worst switch term (x range)",
    "requirements",
)
BANK_FORMAT_COLUMNS = (
    "node",
    "word",
    "integer",
    "accumulator bits",
    "nominal's own word",
    "nominal's own integer",
)
SWITCH_COLUMNS = (
    "trip",
    "switch",
    "sample",
    "time (s)",
    "bump (LSB)",
    "jump (LSB)",
    "jump (command units)",
    "largest step (LSB)",
    "without the switch (LSB)",
)


def banks_tables(data: Mapping[str, Any]) -> dict[str, Any] | None:
    """report.json's ``banks`` as report.md and report.html print it (None without): a
    row per bank (what it changes, gamma_eff, its loops, margins, bandwidth, error bounds,
    its worst switch term, its requirements), the common node formats against the
    nominal's own, the coefficient codes that differ between banks, the dwell and the
    switching transients (``banks.switching``) with the worst command jump."""
    banks = data.get("banks")
    if not isinstance(banks, Mapping):
        return None
    entries = [b for b in banks.get("banks") or [] if isinstance(b, Mapping)]
    nominal = entries[0] if entries else {}
    rows = []
    for bank in entries:
        worst = _mapping(bank.get("worst_switch"))
        rows.append(
            [
                f"{show(bank.get('index'))} {show(bank.get('name'))}",
                _bank_changes(bank, nominal),
                numbers.gamma(bank.get("gamma_effective")),
                loop_state(bank.get("inner_loop_stable"), False),
                loop_state(bank.get("dual_loop_stable"), False),
                numbers.db(bank.get("gain_margin_db")),
                numbers.deg(bank.get("phase_margin_deg")),
                numbers.hz(bank.get("bandwidth_3db_hz")),
                numbers.lsb(bank.get("error_bound_command_lsb")),
                numbers.lsb(bank.get("own_error_bound_command_lsb")),
                f"{show(worst.get('node') or '-')} {numbers.ratio(worst.get('ratio'))}",
                _requirements_cell(bank.get("requirements")),
            ]
        )
    formats = [
        [
            str(name),
            numbers.count(fmt.get("word")),
            numbers.count(fmt.get("integer")),
            numbers.count(fmt.get("accumulator_bits")),
            numbers.count(fmt.get("nominal_word")),
            numbers.count(fmt.get("nominal_integer")),
        ]
        for name, fmt in _ordered(_mapping(banks.get("formats")), nominal)
    ]
    codes = [_mapping(b.get("coefficients")) for b in entries]
    banked = [
        [str(name), *(numbers.count(c.get(name)) for c in codes)]
        for name in (codes[0] if codes else {})
        if len({c.get(name) for c in codes}) > 1
    ]
    switching = banks.get("switching")
    transients = None
    if isinstance(switching, Mapping):
        switch_rows = [
            _switch_row("round trip", switch)
            for trip in switching.get("round_trips") or []
            for switch in trip.get("switches") or []
        ] + [
            _switch_row("back after the dwell", switch)
            for switch in _mapping(switching.get("dwell_round_trip")).get("switches") or []
        ]
        worst = _mapping(switching.get("worst"))
        trips = [_mapping(t) for t in switching.get("round_trips") or []]
        trips.append(_mapping(switching.get("dwell_round_trip")))
        events = [
            f"{show(trip.get('name'))} ({for_key('', dict(_mapping(trip.get('events'))))})"
            for trip in trips
            if trip.get("events")
        ]
        transients = {
            "frequency_hz": numbers.hz(switching.get("frequency_hz")),
            "amplitude": numbers.figure(switching.get("amplitude")),
            "rows": switch_rows,
            "worst": (
                f"{numbers.count(worst.get('jump_lsb'))} LSB "
                f"({numbers.figure(worst.get('jump'))} command units) at "
                f"{show(worst.get('from_name'))} -> {show(worst.get('to_name'))}"
                f"{' (back after the dwell)' if worst.get('trip') == 'dwell_round_trip' else ''}"
            ),
            "events": ", ".join(events) if events else "none",
        }
    return {
        "count": numbers.count(banks.get("count")),
        "dwell_samples": numbers.count(banks.get("dwell_samples")),
        "dwell_s": numbers.seconds(banks.get("dwell_s")),
        "switching_error_lsb": numbers.lsb(banks.get("switching_error_bound_command_lsb")),
        "shared_nodes": ", ".join(show(n) for n in banks.get("shared_nodes") or []) or "none",
        "columns": BANK_COLUMNS,
        "rows": rows,
        "format_columns": BANK_FORMAT_COLUMNS,
        "formats": formats,
        "code_columns": ["coefficient", *(show(b.get("name")) for b in entries)],
        "codes": banked,
        "switch_columns": SWITCH_COLUMNS,
        "switching": transients,
    }
