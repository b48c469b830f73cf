"""report.html (nrcgen.report.html.render_html) in headless Chromium, and the numbers of report.md.

The report itself has no script: the Chromium test injects one into a copy, which writes
every image's naturalWidth and every table's row count into the DOM, then reads the DOM
back with --dump-dom.
"""

from __future__ import annotations

import html
import json
import re
import subprocess
from pathlib import Path
from typing import Any

import pytest

from nrcgen._json import round_floats
from nrcgen.fixed.design_analysis import DesignAnalysis, analyze_design
from nrcgen.report import figures as plots
from nrcgen.report import html as html_report
from nrcgen.report import svgplot
from nrcgen.report.data import render_markdown
from nrcgen.verify import vectors
from tests.conftest import design_from, example_build, example_dict, require_tool
from tests.test_numbers import NUMBER, far_from_report
from tests.test_plots import synthetic_tracking

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--virtual-time-budget=10000",
)
CHROMIUM_TIMEOUT_S = 120
#: Runs at the load event: per inline figure its size, the length Chromium gives every
#: text (getComputedTextLength) and its ink, drawn through an <img> onto a canvas (dark
#: pixels); the results go into the DOM once every figure has been drawn.
CHECK_SCRIPT = """<script>
window.addEventListener("load", function () {
  var figures = Array.prototype.map.call(document.querySelectorAll("figure > svg"), function (svg) {
    var texts = Array.prototype.map.call(svg.querySelectorAll("text"), function (t) {
      return [t.textContent, parseFloat(t.getAttribute("font-size")), t.getComputedTextLength()];
    });
    return {id: svg.id, width: svg.width.baseVal.value, height: svg.height.baseVal.value,
            shown: svg.getBoundingClientRect().width, texts: texts, ink: -1,
            source: new XMLSerializer().serializeToString(svg)};
  });
  var tables = Array.prototype.map.call(document.querySelectorAll("table"), function (t) {
    return {id: t.id, rows: t.rows.length};
  });
  var pending = figures.length;
  function finish() {
    pending -= 1;
    if (pending > 0) { return; }
    figures.forEach(function (f) { delete f.source; });
    var out = document.createElement("pre");
    out.id = "nrcgen-check";
    out.textContent = JSON.stringify({figures: figures, tables: tables});
    document.body.appendChild(out);
  }
  figures.forEach(function (f) {
    var img = new Image();
    img.onload = function () {
      var canvas = document.createElement("canvas");
      canvas.width = f.width;
      canvas.height = f.height;
      var context = canvas.getContext("2d");
      context.drawImage(img, 0, 0);
      var pixels = context.getImageData(0, 0, canvas.width, canvas.height).data;
      var ink = 0;
      for (var i = 0; i < pixels.length; i += 4) {
        if (pixels[i] < 128 && pixels[i + 3] > 0) { ink += 1; }
      }
      f.ink = ink;
      finish();
    };
    img.onerror = function () { f.ink = -2; finish(); };
    img.src = "data:image/svg+xml;charset=utf-8," + encodeURIComponent(f.source);
  });
  pending += 1;
  finish();
});
</script>
"""
TABLES = (
    "table-loops",
    "table-damping",
    "table-gamma",
    "table-gamma-table",
    "table-sections",
    "table-nodes",
    "table-coefficients",
    "table-tracking",
    "table-verification",
    "table-build",
    "table-measured-error",
    "table-bandwidths",
    "table-limit-cycles",
    "table-truncation-offset",
    "table-hardware",
    "table-hardware-margins",
)
VERIFICATION = {
    "passed": False,
    "stimulus": "vectors/stimulus.txt",
    "targets": [
        {
            "target": "vectors",
            "samples": 6000,
            "passed": True,
            "first_mismatch": None,
            "detail": "",
        },
        {"target": "c", "samples": 6000, "passed": True, "first_mismatch": None, "detail": ""},
        {
            "target": "vhdl",
            "samples": 6000,
            "passed": False,
            "first_mismatch": {"sample": 17, "node": "command", "got": -3, "expected": 4},
            "detail": "ghdl <stderr> & more",
        },
    ],
}


@pytest.fixture(scope="module")
def analysis() -> DesignAnalysis:
    return analyze_design(design_from(example_dict()))


@pytest.fixture(scope="module")
def report() -> dict[str, Any]:
    """The build's report.json as build_files makes it, plus verification and tracking."""
    built = json.loads(example_build("p621_nrc")["report/report.json"])
    return built


@pytest.fixture(scope="module")
def full_report(report: dict[str, Any]) -> dict[str, Any]:
    return report | {
        "verification": VERIFICATION,
        "tracking": {
            "table": [
                row | {"events_bittrue": {"command": 2}} for row in synthetic_tracking()["table"]
            ]
        },
    }


@pytest.fixture(scope="module")
def every_plot(analysis: DesignAnalysis) -> dict[str, str]:
    return plots.all_plots(analysis, vectors.error_trace(analysis.fixed), synthetic_tracking())


@pytest.fixture(scope="module")
def page(full_report: dict[str, Any], every_plot: dict[str, str]) -> str:
    return html_report.render_html(full_report, every_plot)


def test_every_number_of_report_md_is_report_jsons_rounded(report: dict[str, Any]) -> None:
    """Every number of the text (not only the tables) within half a unit of its last digit
    of a report.json number. Exceptions, not values: the generated-by comment (version,
    hash), headings ("gamma ~ 1"), table header rows ("+-1 dB", the paper's targets), the
    notation |G(0)| and the rule n >= 2(sqrt2 + zeta) in the prose."""
    lines = render_markdown(report).splitlines()
    assert lines[0].startswith("<!-- Generated by nrcgen")
    texts = []
    for i, line in enumerate(lines[1:], start=1):
        is_header = i + 1 < len(lines) and lines[i + 1].startswith("|---")
        if line.startswith("#") or is_header or "n >= 2(sqrt2 + zeta) (paper" in line:
            continue
        texts.append(line.replace("|G(0)|", ""))
    assert sum(len(NUMBER.findall(t)) for t in texts) > 200  # the tables are there
    far = far_from_report(texts, report)
    assert not far, f"numbers in report.md that are not report.json's, rounded: {far}"


def test_every_number_in_the_html_tables_is_report_jsons_rounded(
    full_report: dict[str, Any], page: str
) -> None:
    """Against the report as report.json stores it (rounded: the synthetic rows are not)."""
    cells = [html.unescape(c) for c in re.findall(r"<td>(.*?)</td>", page)]
    assert sum(len(NUMBER.findall(c)) for c in cells) > 200
    far = far_from_report(cells, round_floats(full_report))
    assert not far, f"numbers in report.html tables not the report's, rounded: {far}"


def test_html_is_self_contained_and_script_free(page: str, every_plot: dict[str, str]) -> None:
    assert page.startswith("<!DOCTYPE html>")
    lowered = page.lower()
    for forbidden in ("<script", "<link", "http://", "https://", "@import", "<iframe", "src="):
        assert forbidden not in lowered, forbidden
    # the only url() references are the figures' own clip paths
    assert set(re.findall(r"url\((.)", page)) == {"#"}
    assert lowered.count("<svg ") == len(every_plot)
    for name, svg in every_plot.items():
        assert f'id="fig-{name}"' in page
        # inline, as written apart from the namespace (implied in HTML)
        assert svg.replace(' xmlns="http://www.w3.org/2000/svg"', "").rstrip() in page
    for table in TABLES:
        assert f'id="{table}"' in page
    # escaped, not interpreted
    assert "ghdl &lt;stderr&gt; &amp; more" in page
    assert "sample 17 (command): got -3, model 4" in page
    assert "<td>command: 2</td>" in page  # a mapping cell (event counts)


def test_html_is_deterministic(
    full_report: dict[str, Any], every_plot: dict[str, str], page: str
) -> None:
    assert html_report.render_html(full_report, every_plot) == page


def test_html_without_build_verification_tracking_or_plots(analysis: DesignAnalysis) -> None:
    """What `nrcgen analyze` has: no build, no verification, no tracking, no plots."""
    report = json.loads(json.dumps(round_floats(analysis.to_dict())))
    page = html_report.render_html(report, {})
    for present in ("table-loops", "table-gamma-table", "table-nodes", "table-coefficients"):
        assert f'id="{present}"' in page
    absent_ids = ("table-build", "table-verification", "table-tracking", "table-hardware")
    for absent in (*absent_ids, "<svg", "<img"):
        assert absent not in page


def test_chromium_draws_every_figure_and_table(
    tmp_path: Path, page: str, full_report: dict[str, Any], every_plot: dict[str, str]
) -> None:
    chromium = require_tool("chromium")
    checked = tmp_path / "report-check.html"
    assert page.count("</body>") == 1
    checked.write_text(page.replace("</body>", CHECK_SCRIPT + "</body>"), encoding="utf-8")
    profile = tmp_path / "profile"
    run = subprocess.run(
        [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--dump-dom", checked.as_uri()],
        capture_output=True,
        text=True,
        timeout=CHROMIUM_TIMEOUT_S,
        check=False,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    match = re.search(r'<pre id="nrcgen-check">(.*?)</pre>', run.stdout, re.DOTALL)
    assert match, f"the check script did not run; stderr: {run.stderr[-2000:]}"
    result = json.loads(html.unescape(match.group(1)))

    figures = {figure["id"]: figure for figure in result["figures"]}
    assert set(figures) == set(every_plot)
    for name, svg in every_plot.items():
        figure = figures[name]
        width, height = plots.svg_size(svg)
        assert (figure["width"], figure["height"]) == (width, height), name
        assert 0 < figure["shown"] <= width, name
        # drawn, not blank: dark pixels (curves, text, frames) on a white page
        assert 0.005 < figure["ink"] / (width * height) < 0.3, (name, figure["ink"])
        # the text is as wide as the layout took it (DejaVu Sans's advance widths)
        assert len(figure["texts"]) > 5, name
        for text, size_px, length in figure["texts"]:
            expected = svgplot.text_width(text, size_px / svgplot.PT)
            assert length == pytest.approx(expected, rel=0.03, abs=0.5), (name, text)

    tables = {table["id"]: table["rows"] for table in result["tables"]}
    assert set(tables) == set(TABLES)
    fixed = full_report["fixed"]
    assert tables["table-loops"] == 1 + 3
    assert tables["table-damping"] == 2 + len(full_report["inner_loop"]["load_robustness"])
    assert tables["table-gamma-table"] == 1 + len(fixed["gamma_table"])
    assert tables["table-nodes"] == 1 + len(fixed["nodes"])
    assert tables["table-coefficients"] == 1 + len(fixed["coefficients"])
    assert tables["table-sections"] == 1 + len(full_report["discrete"]["sections"])
    assert tables["table-verification"] == 1 + len(VERIFICATION["targets"])
    assert tables["table-tracking"] == 1 + len(full_report["tracking"]["table"])
    assert tables["table-measured-error"] == 2
    assert tables["table-bandwidths"] == 1 + len(full_report["closed_loop"]["bandwidths"])
    assert tables["table-hardware"] == 1 + len(full_report["hardware"]["architectures"])
    assert tables["table-hardware-margins"] == 1 + 2
