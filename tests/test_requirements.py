"""The design file's requirements (issue 16, item 4): checked on the continuous, sampled-
float and sampled-fixed loops against the analyses' own figures, ``nrcgen check``'s exit
code, the build's note and the report's table."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from nrcgen.build import analyze
from nrcgen.errors import DesignError
from nrcgen.fixed.design_analysis import analyze_design
from nrcgen.fixed.requirements import BOUNDS, LOOPS, check_requirements
from tests.conftest import ROOT, design_from, example_dict, run_nrcgen

ALL = {
    "gain_margin_db": 6.0,
    "phase_margin_deg": 60.0,
    "bandwidth_1db_hz": 500.0,
    "bandwidth_3db_hz": 800.0,
    "resonant_damping_ratio": 0.1,
    "peak_tyr_db": 3.0,
    "peak_syn_db": 10.0,
    "error_bound_command_lsb": 1.0,
}


def _with(requirements: dict[str, float], **changes: Any) -> dict[str, Any]:
    data = example_dict()
    data["requirements"] = requirements
    data.update(changes)
    return data


def _figure(analysis: Any, loop: str, requirement: str) -> float | None:
    """The figure straight from the analysis objects (what the check must have read)."""
    loops = {
        "continuous": analysis.continuous,
        "sampled_float": analysis.discrete,
        "sampled_fixed": analysis.fixed_loops,
    }[loop]
    return {
        "gain_margin_db": loops.outer_loop.gain_margin_db,
        "phase_margin_deg": loops.outer_loop.phase_margin_deg,
        "bandwidth_1db_hz": loops.dual_loop.bandwidth_1db_hz,
        "bandwidth_3db_hz": loops.dual_loop.bandwidth_3db_hz,
        "resonant_damping_ratio": loops.inner_loop.resonant_damping_ratio,
        "peak_tyr_db": loops.dual_loop.peak_db,
        "peak_syn_db": loops.dual_loop.sensitivity_peak_db,
        "error_bound_command_lsb": analysis.fixed.error_bound_command_lsb,
    }[requirement]


def test_every_requirement_on_every_loop() -> None:
    """p621 with the HDL latency in the sampled loops: each check's value is the analysis's
    figure, met exactly when it is on the right side of the limit; the error bound is the
    fixed-point loop's only."""
    analysis = analyze(design_from(_with(ALL)))
    result = check_requirements(analysis)
    assert len(result.checks) == 7 * len(LOOPS) + 1
    for check in result.checks:
        value = _figure(analysis, check.loop, check.requirement)
        assert check.value == value and check.limit == ALL[check.requirement]
        assert check.bound == BOUNDS[check.requirement]
        met = value >= check.limit if check.bound == "min" else value <= check.limit
        assert check.passed == met, check
    assert [c.loop for c in result.checks if c.requirement == "error_bound_command_lsb"] == [
        "sampled_fixed"
    ]
    failed = {(c.requirement, c.loop) for c in result.failures}
    # the example meets neither of the paper's margin targets, on any loop (README)
    assert {r for r, _ in failed} == {"gain_margin_db", "phase_margin_deg"}
    assert not result.passed
    assert result.to_dict()["passed"] is False


def test_a_limit_at_the_value_is_met() -> None:
    plain = analyze_design(design_from(example_dict()))
    gm = plain.fixed_loops.outer_loop.gain_margin_db
    peak = plain.fixed_loops.dual_loop.peak_db
    limits = {"gain_margin_db": gm, "peak_tyr_db": peak}
    result = check_requirements(analyze_design(design_from(_with(limits))))
    at = [c for c in result.checks if c.loop == "sampled_fixed"]
    assert len(at) == 2 and all(c.passed for c in at)


def test_an_unstable_loop_fails_every_requirement() -> None:
    """A tracker too fast for the plant: the dual loops are unstable (analyze reports it,
    a build refuses it); every requirement fails there, with the reason."""
    data = _with({"gain_margin_db": 0.1, "peak_syn_db": 100.0})
    data["tracking"]["kp"] = 30.0
    analysis = analyze_design(design_from(data))
    assert not analysis.continuous.dual_loop.stable
    result = check_requirements(analysis)
    for check in result.checks:
        if check.loop == "continuous":
            assert not check.passed and check.note == "unstable"


def test_check_exit_codes_and_the_build_note(tmp_path: Path) -> None:
    """``nrcgen check``: exit 1 and a table naming what is not met; exit 0 when all are;
    a build still builds, says so in one line, and its report holds the table."""
    failing = tmp_path / "failing.yaml"
    failing.write_text(yaml.safe_dump(_with({"gain_margin_db": 6.0, "bandwidth_3db_hz": 800.0})))
    ran = run_nrcgen("check", str(failing), cwd=tmp_path)
    assert ran.returncode == 1, ran.stderr
    assert "GM >= 6.00 dB" in ran.stdout and "NOT MET" in ran.stdout
    assert ran.stdout.strip().splitlines()[-1] == (
        "requirements NOT MET: 3 of 6 checks (gain_margin_db)"
    )
    passing = tmp_path / "passing.yaml"
    passing.write_text(yaml.safe_dump(_with({"gain_margin_db": 5.0, "phase_margin_deg": 50.0})))
    ok = run_nrcgen("check", str(passing), cwd=tmp_path)
    assert ok.returncode == 0 and ok.stdout.strip().endswith("requirements: all 6 checks met")
    none = run_nrcgen("check", str(ROOT / "examples" / "p621_nrc.yaml"), cwd=tmp_path)
    assert none.returncode == 0 and "no requirements in the design file" in none.stdout

    built = run_nrcgen("build", str(failing), "-o", "out", cwd=tmp_path)
    assert built.returncode == 0, built.stderr
    notes = [line for line in built.stderr.splitlines() if "requirement" in line]
    assert notes == [
        "nrcgen: note: 3 of 6 requirement checks not met (first: gain_margin_db on "
        f"continuous); nrcgen check {failing} lists them"
    ]
    report = tmp_path / "out" / "p621_nrc" / "report"
    data = json.loads((report / "report.json").read_text())
    assert data["requirements"]["passed"] is False and len(data["requirements"]["checks"]) == 6
    md = (report / "report.md").read_text()
    assert "### Requirements (design file): NOT MET: 3 of 6 checks" in md
    assert "| +-3 dB bandwidth >= 800 Hz | 851.8 met | 857.4 met | 857.4 met |" in md
    html = (report / "report.html").read_text()
    assert 'id="table-requirements"' in html


@pytest.mark.parametrize(
    ("requirements", "message"),
    [
        ({"phase_margin_deg": 200.0}, r"requirements\.phase_margin_deg: must be in \[0, 180\]"),
        ({"bandwidth_3db_hz": -1.0}, r"requirements\.bandwidth_3db_hz: must be > 0"),
        ({"resonant_damping_ratio": 2.0}, r"requirements\.resonant_damping_ratio: must be in"),
        ({"rise_time_s": 1e-3}, r"requirements\.rise_time_s: "),
    ],
)
def test_bad_requirements_are_refused(requirements: dict[str, float], message: str) -> None:
    with pytest.raises(DesignError, match=message):
        design_from(_with(requirements))
