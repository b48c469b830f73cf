"""Figures for a person (nrcgen.report.numbers): the rule against hand-derived values, and the
texts a person reads (report.md, report.html, `nrcgen analyze`) against it and against
report.json; the paper's margin targets and the complete-damping rule in those texts."""

from __future__ import annotations

import bisect
import html
import json
import math
import re
from collections.abc import Callable, Iterator
from decimal import Decimal
from typing import Any

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from nrcgen._json import round_floats
from nrcgen.build import analyze as build_analysis
from nrcgen.cli import format_analysis, format_fixed, format_gamma, format_sampled
from nrcgen.fixed.design_analysis import DesignAnalysis, analyze_design
from nrcgen.report import html as html_report
from nrcgen.report import numbers
from nrcgen.report.data import render_markdown
from tests.conftest import design_from, example_build, example_dict

EXAMPLE_NAMES = ("p621_nrc", "textbook_nrc")

# ---------------------------------------------------------------------------------------
# The rule itself, against values worked out by hand


@pytest.mark.parametrize(
    ("function", "value", "text"),
    [
        (numbers.db, 5.650645766, "5.65"),
        (numbers.db, 53.43376669, "53.43"),
        (numbers.db, 6.0, "6.00"),
        (numbers.db, -0.0004, "0.00"),  # a rounded zero has no sign
        (numbers.db, -0.0, "0.00"),
        (numbers.db, -0.006, "-0.01"),
        (numbers.deg, 56.44735481, "56.45"),
        (numbers.deg, 57.2114364, "57.21"),
        (numbers.hz, 624.8843302, "624.9"),
        (numbers.hz, 279.9594454, "280"),  # 280.0: trailing zeros dropped
        (numbers.hz, 13440.3, "13440"),
        (numbers.hz, 1234567.0, "1.235e+06"),
        (numbers.hz, 40.0e6, "4e+07"),
        (numbers.hz, 0.0001164800288, "0.0001165"),
        (numbers.hz, 0.0, "0"),
        (numbers.hz, -0.0, "0"),
        (numbers.seconds, 3e-5, "3e-05"),
        (numbers.seconds, 1.90743311, "1.907"),
        (numbers.microseconds, 1.275e-06, "1.275"),  # a latency in s, shown in us
        (numbers.microseconds, 3.25e-07, "0.325"),
        (numbers.microseconds, 3e-05, "30"),
        (numbers.microseconds, 1.234567e-03, "1235"),
        (numbers.mhz, 40.0e6, "40"),  # a clock in Hz, shown in MHz
        (numbers.mhz, 83.61234e6, "83.61"),
        (numbers.mhz, 1.0e3, "0.001"),
        (numbers.percent, 0.0425, "4.25"),  # a share of the sample period, in %
        (numbers.percent, 0.01083333333, "1.08"),
        (numbers.percent, 1.0, "100"),
        (numbers.percent, 0.0001234, "0.0123"),
        (numbers.lsb, 0.8185525832, "0.819"),
        (numbers.lsb, -426.7428, "-427"),
        (numbers.lsb, 5380.367214, "5380"),
        (numbers.ratio, 0.776772521, "0.777"),
        (numbers.ratio, 1.192092896e-07, "1.19e-07"),
        (numbers.damping, 0.2337303339, "0.234"),
        (numbers.damping, 0.0148, "0.0148"),  # 3 significant digits, not 3 decimals
        (numbers.damping, 1.0, "1"),
        (numbers.figure, 16.00000002, "16"),
        (numbers.figure, 2818.083961, "2818"),
        (numbers.count, 16018046, "16018046"),
        (numbers.count, 978.0, "978"),
        (numbers.count, 12044359120, "12044359120"),  # integers exactly, however long
        (numbers.gamma, 0.9999998808, "0.999999881"),  # 1 - gamma = 1.19e-07
        (numbers.gamma, 0.9998141391, "0.999814"),  # 1 - gamma = 0.000186
        (numbers.gamma, 1.001420765, "1.00142"),  # 1 - gamma = -0.00142
        (numbers.gamma, 0.9981125, "0.99811"),  # 1 - gamma = 0.00189
        (numbers.gamma, 0.5, "0.5"),
        (numbers.gamma, 1.0, "1"),
    ],
)
def test_rule_by_quantity(function: Callable[[object], str], value: object, text: str) -> None:
    assert function(value) == text


@pytest.mark.parametrize(
    "function",
    [
        numbers.db,
        numbers.deg,
        numbers.hz,
        numbers.seconds,
        numbers.lsb,
        numbers.gamma,
        numbers.microseconds,
        numbers.mhz,
        numbers.percent,
    ],
)
def test_values_that_are_not_finite_figures(function: Callable[[object], str]) -> None:
    assert function(None) == "-"
    assert function(math.inf) == "inf"
    assert function(-math.inf) == "-inf"
    assert function(math.nan) == "nan"
    assert function(True) == "yes" and function(False) == "no"


def test_k_gets_the_digits_gamma_gets() -> None:
    """k sets gamma = k g: as many significant digits as gamma shows, at least 4."""
    assert numbers.nrc_gain(1.9095, 0.9998142) == "1.9095"  # gamma shows 0.999814: 6 digits
    assert numbers.nrc_gain(0.9999998808, 0.9999998808) == "0.999999881"
    assert numbers.nrc_gain(1.0, 1.0) == "1"
    assert numbers.nrc_gain(2.123456, 0.5) == "2.123"


@given(st.floats(0.5, 1.5))
def test_one_minus_gamma_reads_to_three_significant_digits(value: float) -> None:
    """1 - shown is 1 - value to 3 significant digits (its decimal rounding), for any
    gamma whose distance to 1 report.json's 10 digits resolve."""
    assume(abs(1.0 - value) > 1e-7)
    shown = Decimal(numbers.gamma(value))
    distance = Decimal(1) - shown
    exact = Decimal(1) - Decimal(value)
    unit = Decimal(10) ** (math.floor(math.log10(abs(exact))) - 2)  # its 3rd digit
    assert abs(distance - exact) <= unit / 2
    assert _significant_digits(str(distance.normalize())) <= 3


@pytest.mark.parametrize("fraction_bits", [0, 7, 23, 31, 40])
def test_coefficients_show_a_tenth_of_their_lsb(fraction_bits: int) -> None:
    """Design and quantized values read to 0.1 LSB: adjacent codes print differently and
    a printed value is within 0.05 LSB of the value (up to report.json's 10 digits)."""
    lsb = 2.0**-fraction_bits
    for code in (3, 1000, 12758855, -15073639):
        value = code * lsb
        text = numbers.coefficient(value, fraction_bits)
        assert text != numbers.coefficient((code + 1) * lsb, fraction_bits) or (
            _significant_digits(text) == numbers.JSON_DIGITS
        )
        limit = max(0.05 * lsb, 0.5 * 10.0 ** (math.floor(math.log10(abs(value))) - 9))
        assert abs(float(text) - value) <= limit * (1 + 1e-9)
    # the p621 NRC gain: 23 fraction bits, design 1.9095, code 16018046
    assert numbers.coefficient(1.9095, {"word": 25, "integer": 2}) == "1.90950000"
    assert numbers.coefficient(16018046 * 2.0**-23, 23) == "1.90949988"


def test_by_key_names_the_quantity() -> None:
    assert numbers.for_key("gain_margin_db", 5.650645766) == "5.65"
    assert numbers.for_key("phase_lag_deg_sampled", 21.1372) == "21.14"
    assert numbers.for_key("f_max_hz", 15000.0) == "15000"
    assert numbers.for_key("float_deviation_lsb", 0.3360595703) == "0.336"
    assert numbers.for_key("time_constant_s", 1.90743311) == "1.907"
    assert numbers.for_key("chosen_gamma_effective", 0.9998141391) == "0.999814"
    assert numbers.for_key("one_minus_gamma_effective", 0.00018586092) == "0.000186"
    assert numbers.for_key("moving", {"pi": 8, "pi_integrator": 12044359120}) == (
        "pi: 8, pi_integrator: 12044359120"
    )
    assert numbers.for_key("e_max_float", 0.0002899169922) == "0.0002899"


# ---------------------------------------------------------------------------------------
# The texts a person reads: every figure within its quantity's digits


def _significant_digits(token: str) -> int:
    """Significant digits of a printed number ('280' has 2, '280.0' 4, '0.0001165' 4)."""
    mantissa = token.lstrip("+-").lower().split("e")[0]
    digits = mantissa.replace(".", "").lstrip("0")
    if "." not in mantissa:
        digits = digits.rstrip("0")
    return max(len(digits), 1)


def _decimals(token: str) -> int:
    return max(-Decimal(token).as_tuple().exponent, 0)  # type: ignore[operator]


def at_most(digits: int) -> Callable[[str], bool]:
    return lambda token: _significant_digits(token) <= digits


def two_decimals(token: str) -> bool:
    return _decimals(token) <= 2


def integer(token: str) -> bool:
    return re.fullmatch(r"-?\d+", token) is not None


def gamma_like(token: str) -> bool:
    """1 - gamma, as printed, has at most 3 significant digits."""
    distance = Decimal(1) - Decimal(token)
    return distance == 0 or _significant_digits(str(distance.normalize())) <= 3


def coefficient_of(fraction_bits: int) -> Callable[[str], bool]:
    """Decimals at most one below the leading digit of the LSB, at most 10 digits."""
    places = 1 - math.floor(math.log10(2.0**-fraction_bits))
    return lambda token: _decimals(token) <= places and _significant_digits(token) <= 10


#: A number standing alone (not part of a name like notch0, DF1 or T_yr, nor of a hash).
NUMBER = re.compile(r"(?<![\w.+-])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?(?!\w|\.\d)")

#: Table columns by header: the first pattern that matches decides (default 4 digits).
COLUMNS: list[tuple[str, Callable[[str], bool]]] = [
    (
        r"^(code|k code|fraction bits|word|integer|accumulator bits|period|samples|input|"
        r"command last|moving nodes|latency \(cycles\)|cycles|vector samples|delay_samples|"
        r"samples_|DSP48E1|LUT|FF|CARRY4|BRAM)",
        integer,
    ),
    (r"\(dB\)|_db\b", two_decimals),
    (r"\(deg\)|_deg(_|$)", two_decimals),
    (r"\(Hz\)|_hz\b", at_most(4)),
    (r"\(LSB\)", at_most(3)),
    (r"^1/\(1", at_most(4)),
    (r"^1 - gamma", at_most(3)),
    (r"gamma", gamma_like),
    (r"zeta|damping", at_most(3)),
    (r"measured / bound|relative error", at_most(3)),
]


def _column_rule(header: str) -> Callable[[str], bool]:
    for pattern, rule in COLUMNS:
        if re.search(pattern, header):
            return rule
    return at_most(4)


def _table_violations(
    headers: list[str], rows: list[list[str]], k_fraction_bits: int
) -> Iterator[str]:
    for row in rows:
        cells = dict(zip(headers, row, strict=True))
        for header, text in cells.items():
            if header in ("design value", "quantized"):
                bits = int(cells["word"]) - int(cells["integer"])
                rule = coefficient_of(bits)
            elif header in ("k", "k quantized"):
                rule = coefficient_of(k_fraction_bits)
            elif header.startswith("ideal one-mode rule"):
                rule = at_most(4)
            else:
                rule = _column_rule(header)
            for token in NUMBER.findall(text.replace("sqrt2", "")):
                if not rule(token):
                    yield f"{header!r}: {token} in {text!r}"


#: Free text: a number's quantity from its unit (after it) or its name (before it).
UNITS: list[tuple[str, Callable[[str], bool]]] = [
    (r"^\s*dB", two_decimals),
    (r"^\s*deg", two_decimals),
    (r"^\s*(Hz|j rad/s|[-+]\d)", at_most(4)),
    (r"^\s*(command )?LSB", at_most(3)),
    (r"^\s*(s|us)\b", at_most(4)),
]
NAMES: list[tuple[str, Callable[[str], bool]]] = [
    (r"(gamma = k \|G\(\)\|( =)?|requested / effective|/)\s*$", gamma_like),
    (r"(1 - gamma_eff =|tolerated|measured/bound)\s*$", at_most(3)),
    (r"(zeta_d =|damping ratio)\s*$", at_most(3)),
]


def _text_violations(text: str, gamma_digits: int) -> Iterator[str]:
    """Every number of free text against its quantity; other decimals at most 4 digits
    (integers: counts, codes, bits), k beside gamma with gamma's digits."""
    for line in text.replace("sqrt2", "sqrt").replace("|G(0)|", "|G()|").splitlines():
        k_line = re.search(r"k -> k_q.*<±(\d+),(-?\d+)>", line)
        for match in NUMBER.finditer(line):
            token, before, after = match.group(), line[: match.start()], line[match.end() :]
            rule: Callable[[str], bool] | None = None
            if k_line and "->" in line[match.end() : match.end() + 4] + before[-4:]:
                rule = coefficient_of(int(k_line.group(1)) - int(k_line.group(2)))
            elif re.search(r"(\bk =|^k)\s*$", before):
                rule = at_most(max(gamma_digits, 4))
            for pattern, candidate in UNITS:
                if rule is None and re.search(pattern, after):
                    rule = candidate
            for pattern, candidate in NAMES:
                if rule is None and re.search(pattern, before):
                    rule = candidate
            if rule is None:
                rule = integer if integer(token) else at_most(4)
            if not rule(token):
                yield f"{token} in {line.strip()!r}"


def markdown_violations(text: str, k_fraction_bits: int, gamma_digits: int) -> list[str]:
    lines = text.splitlines()[1:]  # the generated-by comment
    found: list[str] = []
    prose: list[str] = []
    i = 0
    while i < len(lines):
        if i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            headers = [c.strip() for c in lines[i].strip("|").split(" | ")]
            rows = []
            i += 2
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i][2:-2].split(" | ")])
                i += 1
            found.extend(_table_violations(headers, rows, k_fraction_bits))
            continue
        if not lines[i].startswith("#"):
            prose.append(lines[i])
        i += 1
    found.extend(_text_violations("\n".join(prose), gamma_digits))
    return found


def _html_cells(fragment: str, tag: str) -> list[str]:
    return [
        html.unescape(re.sub(r"<[^>]+>", "", c)).strip()
        for c in re.findall(rf"<{tag}>(.*?)</{tag}>", fragment, re.S)
    ]


def html_violations(page: str, k_fraction_bits: int, gamma_digits: int) -> list[str]:
    page = re.sub(r"<figure.*?</figure>|<style>.*?</style>|<!--.*?-->", "", page, flags=re.S)
    found: list[str] = []
    for table in re.findall(r"<table[^>]*>(.*?)</table>", page, re.S):
        headers = _html_cells(table, "th")
        rows = [_html_cells(row, "td") for row in re.findall(r"<tr>(.*?)</tr>", table, re.S)]
        found.extend(_table_violations(headers, [r for r in rows if r], k_fraction_bits))
    prose = "\n".join(_html_cells(page, "p"))
    found.extend(_text_violations(prose, gamma_digits))
    return found


def analyze_text(analysis: DesignAnalysis) -> str:
    """What `nrcgen analyze DESIGN` prints (nrcgen.cli._cmd_analyze)."""
    method = analysis.fixed.design.discretization.method
    return (
        format_analysis(analysis.continuous)
        + format_sampled(f"sampled loop ({method}, float controller)", analysis.discrete)
        + format_gamma(analysis.gamma)
        + format_fixed(analysis.fixed)
        + format_sampled("sampled loop (quantized controller)", analysis.fixed_loops)
    )


@pytest.fixture(scope="module", params=EXAMPLE_NAMES)
def built(request: pytest.FixtureRequest) -> dict[str, Any]:
    files = example_build(request.param)
    report = json.loads(files["report/report.json"])
    fmt = report["fixed"]["k_format"]
    return {
        "md": files["report/report.md"],
        "html": files["report/report.html"],
        "json": report,
        # `nrcgen analyze` closes the sampled loops through the HDL's latency, as the build
        "analysis": build_analysis(design_from(example_dict(request.param))),
        "k_bits": fmt["word"] - fmt["integer"],
        "gamma_digits": _significant_digits(numbers.gamma(report["gamma"])),
    }


def test_report_md_figures_have_their_quantitys_digits(built: dict[str, Any]) -> None:
    assert not markdown_violations(built["md"], built["k_bits"], built["gamma_digits"])


def test_report_html_figures_have_their_quantitys_digits(built: dict[str, Any]) -> None:
    assert not html_violations(built["html"], built["k_bits"], built["gamma_digits"])


def test_analyze_text_figures_have_their_quantitys_digits(built: dict[str, Any]) -> None:
    assert not list(_text_violations(analyze_text(built["analysis"]), built["gamma_digits"]))


def test_the_checks_refuse_ten_digit_figures(built: dict[str, Any]) -> None:
    """The checks above would fail on report.json's 10 digits (as report.md had them)."""
    report = built["json"]
    gm = report["outer_loop"]["gain_margin_db"]
    bandwidth = report["dual_loop"]["bandwidth_1db_hz"]
    md = built["md"].replace(numbers.db(gm), str(gm), 1)
    assert markdown_violations(md, built["k_bits"], built["gamma_digits"])
    bandwidth_text = f"+-1 dB {numbers.hz(report['discrete']['dual_loop']['bandwidth_1db_hz'])} Hz"
    text = analyze_text(built["analysis"]).replace(bandwidth_text, f"+-1 dB {bandwidth!r} Hz")
    assert list(_text_violations(text, built["gamma_digits"]))
    page = built["html"].replace(
        f"<td>{numbers.gamma(report['fixed']['gamma_effective'])}</td>",
        f"<td>{report['fixed']['gamma_effective']!r}</td>",
        1,
    )
    assert html_violations(page, built["k_bits"], built["gamma_digits"])


# ---------------------------------------------------------------------------------------
# The figures are report.json's, rounded


#: Keys whose values the reports show in another unit: by the key's end, the factor
#: (a latency in s shown in us, a share of the sample period in %, a clock in Hz in MHz).
SHOWN_SCALED = (("_s", 1e6), ("_share", 100.0), ("clock_hz", 1e-6))


def _json_numbers(value: object, key: str = "") -> list[float]:
    """Every number of a report.json value, and those of keys the reports show in another
    unit also in that unit (:data:`SHOWN_SCALED`)."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return []
    if isinstance(value, int | float):
        scaled = [float(value) * factor for end, factor in SHOWN_SCALED if key.endswith(end)]
        return [float(value), *scaled]
    if isinstance(value, dict):
        return [x for k, v in value.items() for x in _json_numbers(v, str(k))]
    if isinstance(value, list):
        return [x for v in value for x in _json_numbers(v, key)]
    raise TypeError(type(value))


def _half_unit(token: str) -> float:
    """Half a unit in the last printed digit (280 -> 5, 624.9 -> 0.05, 1.2e-05 -> 5e-08)."""
    mantissa, _, exponent = token.lower().partition("e")
    if "." in mantissa:
        last = -len(mantissa.split(".")[1])
    else:
        last = len(mantissa) - len(mantissa.rstrip("0")) if mantissa.strip("-0") else 0
    return 0.5 * 10.0 ** (last + int(exponent or 0))


def _loops_row(md: str, label: str) -> list[str]:
    line = next(line for line in md.splitlines() if line.startswith(f"| {label} |"))
    return [c.strip() for c in line[2:-2].split(" | ")]


def test_figures_are_report_jsons_rounded(built: dict[str, Any]) -> None:
    """A few keys by their place in each text, and every number of the Markdown tables
    near a report.json number (within half a unit of its last digit)."""
    report, md, page = built["json"], built["md"], built["html"]
    fixed = report["fixed"]
    for label, loops in (
        ("continuous", report),
        ("sampled, float controller", report["discrete"]),
        ("sampled, fixed-point controller", fixed),
    ):
        row = _loops_row(md, label)
        outer, dual = loops["outer_loop"], loops["dual_loop"]
        for cell, value in zip(
            row[2:7],
            (
                outer["gain_margin_db"],
                outer["phase_margin_deg"],
                outer["crossover_hz"],
                dual["bandwidth_1db_hz"],
                dual["bandwidth_3db_hz"],
            ),
            strict=True,
        ):
            assert abs(float(cell) - value) <= _half_unit(cell), (label, cell, value)
        assert "<td>" + "</td><td>".join(row) + "</td>" in html.unescape(page)
    assert f"<= {numbers.lsb(fixed['error_bound_command_lsb'])} command LSB" in md
    gamma_row = f"| {numbers.gamma(fixed['gamma_requested'])} | "
    assert gamma_row + f"{numbers.gamma(fixed['gamma_effective'])} |" in md
    nrc_k = next(c for c in fixed["coefficients"] if c["name"] == "nrc_k")
    cells = f"| {numbers.coefficient(nrc_k['value'], nrc_k['format'])} | "
    assert cells + f"{numbers.coefficient(nrc_k['quantized'], nrc_k['format'])} |" in md
    text = analyze_text(built["analysis"])
    gm = re.search(r"gain margin\s+(\S+) dB", text)
    assert gm and abs(float(gm.group(1)) - report["outer_loop"]["gain_margin_db"]) <= 0.005

    lines = md.splitlines()
    cells = [
        cell
        for i, line in enumerate(lines)
        if line.startswith("| ") and not (i + 1 < len(lines) and lines[i + 1].startswith("|---"))
        for cell in line[2:-2].split(" | ")
    ]
    assert len(cells) > 200
    far = far_from_report(cells, report)
    assert not far, f"table figures of report.md far from every report.json number: {far}"


def far_from_report(cells: list[str], report: object) -> list[str]:
    """The numbers in the cells farther than half a unit of their last digit from every
    number of the report (the figures a person reads are its values, rounded)."""
    known = sorted(_json_numbers(report))
    far = []
    for text in cells:
        for token in NUMBER.findall(text.replace("sqrt2", "")):
            x, tolerance = float(token), _half_unit(token) * (1 + 1e-9)
            i = bisect.bisect_left(known, x - tolerance)
            if not (i < len(known) and known[i] <= x + tolerance):
                far.append(token)
    return far


# ---------------------------------------------------------------------------------------
# The paper's margin targets and the complete-damping rule, where a person reads them


def _report_of(analysis: DesignAnalysis, example: str) -> dict[str, Any]:
    """The example build's report.json with the analysis of a variant in place of its own
    (its build, closed-loop and limit-cycle parts stay the example's)."""
    built = json.loads(example_build(example)["report/report.json"])
    variant = json.loads(json.dumps(round_floats(analysis.to_dict())))
    return built | variant | {"fixed": built["fixed"] | variant["fixed"]}


def _variant(kp: float | None = None, **damping: float) -> DesignAnalysis:
    data = example_dict()
    if kp is not None:
        data["tracking"]["kp"] = kp
    data["damping"].update(damping)
    return analyze_design(design_from(data))


@pytest.fixture(scope="module")
def tame() -> DesignAnalysis:
    """p621 with kp = 0.8: GM about 8.6 dB, PM about 63 deg, continuous and sampled."""
    return _variant(kp=0.8)


def _expected_verdict(value: float, target: float) -> str:
    return "met" if value >= target else "not met"


@pytest.mark.parametrize("which", ["example", "kp 0.8"])
def test_analyze_shows_the_paper_targets_beside_the_margins(
    which: str, tame: DesignAnalysis
) -> None:
    analysis = tame if which == "kp 0.8" else analyze_design(design_from(example_dict()))
    text = analyze_text(analysis)
    found = re.findall(
        r"(?:gain margin|GM)\s+(\S+) dB.*\(paper's target >= 6 dB: (met|not met)\)", text
    )
    found += re.findall(
        r"(?:phase margin|PM)\s+(\S+) deg.*\(paper's target >= 60 deg: (met|not met)\)", text
    )
    assert len(found) == 6  # continuous, sampled float and fixed point: GM and PM
    loops = [
        analysis.continuous.outer_loop.gain_margin_db,
        analysis.discrete.outer_loop.gain_margin_db,
        analysis.fixed_loops.outer_loop.gain_margin_db,
        analysis.continuous.outer_loop.phase_margin_deg,
        analysis.discrete.outer_loop.phase_margin_deg,
        analysis.fixed_loops.outer_loop.phase_margin_deg,
    ]
    for (shown, verdict), value, target in zip(found, loops, [6.0] * 3 + [60.0] * 3, strict=True):
        assert shown == numbers.decimals(value, 2)
        assert verdict == _expected_verdict(value, target)
    verdicts = {v for _, v in found}
    assert verdicts == ({"met"} if which == "kp 0.8" else {"not met"})


@pytest.mark.parametrize("which", ["example", "kp 0.8"])
def test_reports_show_the_paper_targets(which: str, tame: DesignAnalysis) -> None:
    if which == "kp 0.8":
        report = _report_of(tame, "p621_nrc")
        md, page = render_markdown(report), html_report.render_html(report, {})
    else:
        files = example_build("p621_nrc")
        report = json.loads(files["report/report.json"])
        md, page = files["report/report.md"], files["report/report.html"]
    header = "paper's targets GM >= 6 dB, PM >= 60 deg (Sec. IV-A-1)"
    assert f"| {header} |" in md and f"<th>{header}</th>" in html.unescape(page)
    for label, loops in (
        ("continuous", report),
        ("sampled, float controller", report["discrete"]),
        ("sampled, fixed-point controller", report["fixed"]),
    ):
        outer = loops["outer_loop"]
        gm = _expected_verdict(outer["gain_margin_db"], 6.0)
        pm = _expected_verdict(outer["phase_margin_deg"], 60.0)
        row = _loops_row(md, label)
        assert row[-1] == f"GM {gm}, PM {pm}"
        assert f"<td>{label}</td>" in page and f"<td>GM {gm}, PM {pm}</td>" in page
        assert (gm, pm) == (("met", "met") if which == "kp 0.8" else ("not met", "not met"))


def _damping_expectations(analysis: DesignAnalysis, design_data: dict[str, Any]) -> list[Any]:
    """(rule n_min, met, zeta_d, completely damped) nominal and per load, with the rule
    computed here: n >= 2 eta (sqrt2 + zeta_1)."""
    zeta1 = design_data["plant"]["modes"][0]["zeta"]
    n = design_data["damping"]["n"]
    inner = analysis.continuous.inner_loop
    cases = [(1.0, inner.resonant_damping_ratio, inner.resonant_completely_damped)]
    cases += [
        (load.eta, load.resonant_damping_ratio, load.resonant_completely_damped)
        for load in inner.load_robustness
    ]
    out = []
    for eta, zeta_d, complete in cases:
        n_min = 2.0 * eta * (math.sqrt(2.0) + zeta1)
        out.append((eta, n_min, n >= n_min, zeta_d, complete))
    return out


@pytest.mark.parametrize(
    ("name", "damping"),
    [
        ("p621_nrc", {}),  # rule met, pair not completely damped (delay, more modes)
        ("textbook_nrc", {}),  # rule met, pair completely damped (the ideal plant)
        ("textbook_nrc", {"n": 2.0}),  # rule not met
    ],
)
def test_the_rule_and_the_real_loop_are_both_said(name: str, damping: dict[str, float]) -> None:
    data = example_dict(name)
    data["damping"].update(damping)
    data.setdefault("accept", {})["unstable_inner_loop"] = True
    analysis = analyze_design(design_from(data))
    text = format_analysis(analysis.continuous)
    report = _report_of(analysis, name)
    md = render_markdown(report)
    page = html_report.render_html(report, {})
    for eta, n_min, met, zeta_d, complete in _damping_expectations(analysis, data):
        rule = "n >= 2(sqrt2 + zeta)" if eta == 1.0 else "n >= 2 eta (sqrt2 + zeta)"
        verdict = "met" if met else "not met"
        n = numbers.figure(data["damping"]["n"])
        where = "complete damping" if eta == 1.0 else f"load eta = {numbers.figure(eta)}"
        real = "completely damped" if complete else "not completely damped"
        assert re.search(
            rf"{re.escape(where)}, ideal one-mode rule\s+{re.escape(rule)} = "
            rf"{re.escape(numbers.figure(n_min))}: {verdict} \(n = {n}\)\n",
            text,
        ), (where, text)
        zeta_text = re.escape(numbers.damping(zeta_d))
        assert re.search(
            rf"{re.escape(where)}, this plant\s+{real} \(zeta_d = {zeta_text}\)", text
        ), (where, text)
        case = "nominal" if eta == 1.0 else where
        cells = [case, f"{rule} = {numbers.figure(n_min)}", n, verdict, numbers.damping(zeta_d)]
        cells.append("yes" if complete else "no")
        assert "| " + " | ".join(cells) + " | " in md
        assert "<td>" + "</td><td>".join(cells) + "</td>" in html.unescape(page)
    assert "ideal one-mode plant" in md and "ideal one-mode plant" in page


def test_the_example_says_the_figures_its_plant_gives() -> None:
    """examples/p621_nrc.yaml and the README quote the example's margins and bandwidths
    beside the paper's: they are those of `nrcgen analyze` (sampled loop and continuous)."""
    from nrcgen.build import analyze
    from tests.conftest import ROOT

    analysis = analyze(design_from(example_dict()))  # the HDL's latency in the loop
    plain = analyze_design(design_from(example_dict())).fixed_loops  # without it
    assert analysis.computation_delay_s > 0.0
    sampled = analysis.fixed_loops
    discrete = analysis.discrete
    assert numbers.db(sampled.outer_loop.gain_margin_db) == numbers.db(
        discrete.outer_loop.gain_margin_db
    )
    gm, pm = sampled.outer_loop.gain_margin_db, sampled.outer_loop.phase_margin_deg
    bw1, bw3 = sampled.dual_loop.bandwidth_1db_hz, sampled.dual_loop.bandwidth_3db_hz
    c_outer, c_dual = analysis.continuous.outer_loop, analysis.continuous.dual_loop
    yaml_text = re.sub(r"\n\s*#\s*", " ", (ROOT / "examples" / "p621_nrc.yaml").read_text())
    assert (
        f"GM {numbers.db(gm)} dB (paper 6 dB), PM {numbers.deg(pm)} deg (paper 59 deg), "
        f"+-1 dB {numbers.hz(bw1)} Hz (paper 845 Hz), +-3 dB {numbers.hz(bw3)} Hz "
        f"(paper 895 Hz), with the shared-mac HDL's "
        f"{numbers.significant(analysis.computation_delay_s * 1e6, 3)} us latency in the loop "
        f"(without it: PM {numbers.deg(plain.outer_loop.phase_margin_deg)} deg, +-1 dB "
        f"{numbers.hz(plain.dual_loop.bandwidth_1db_hz)} Hz, +-3 dB "
        f"{numbers.hz(plain.dual_loop.bandwidth_3db_hz)} Hz)"
    ) in yaml_text
    assert numbers.db(plain.outer_loop.gain_margin_db) == numbers.db(gm)  # 5.64 either way
    assert (
        f"the continuous loop: GM {numbers.db(c_outer.gain_margin_db)} dB, PM "
        f"{numbers.deg(c_outer.phase_margin_deg)} deg at {numbers.hz(c_outer.crossover_hz)} Hz, "
        f"+-1 dB {numbers.hz(c_dual.bandwidth_1db_hz)} Hz, +-3 dB "
        f"{numbers.hz(c_dual.bandwidth_3db_hz)} Hz"
    ) in yaml_text
    # kp was tuned without the latency (the crossover moves by 0.4 % with it)
    assert f"crosses over at {numbers.hz(plain.outer_loop.crossover_hz)} Hz" in yaml_text
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert (
        f"with the shared-mac HDL's latency in it, gives GM {numbers.db(gm)} dB, PM "
        f"{numbers.deg(pm)}°, ±1/±3 dB bandwidths {numbers.hz(bw1)}/{numbers.hz(bw3)} Hz "
        "against the paper's 6 dB, 59°, 845/895 Hz"
    ) in readme
    zeta_d = numbers.damping(analysis.continuous.inner_loop.resonant_damping_ratio)
    assert f"zeta_d = {zeta_d})" in yaml_text and f"ζ_d = {zeta_d})" in readme
