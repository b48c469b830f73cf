"""The CLI: exit codes, one-line errors without traceback, the JSON contract."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import EXAMPLES, ROOT


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "nrcgen", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
        check=False,
    )


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_analyze_json_contract(path: Path) -> None:
    result = _run("analyze", str(path), "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["design"] == path.stem
    assert data["sample_time_s"] == 30e-6
    inner = data["inner_loop"]
    for key in (
        "poles_rad_s",
        "zeros_rad_s",
        "resonant_damping_ratio",
        "dc_gain",
        "stable",
        "complete_damping_n_min",
        "delay_pade_order",
    ):
        assert key in inner
    assert all(len(p) == 2 for p in inner["poles_rad_s"])
    for key in ("gain_margin_db", "phase_margin_deg", "crossover_hz", "stable"):
        assert key in data["outer_loop"]
    for key in ("bandwidth_1db_hz", "bandwidth_3db_hz", "peak_db"):
        assert key in data["dual_loop"]
    fixed = data["fixed"]
    assert fixed["gamma_effective"] <= fixed["gamma_requested"]
    assert fixed["nrc_structure"] == "allpass"
    assert fixed["inner_loop"]["stable"] is True
    assert [row["frac_bits"] for row in fixed["gamma_table"]] == list(range(8, 33))
    # deterministic: a second run prints the same bytes
    assert _run("analyze", str(path), "--json").stdout == result.stdout


def test_analyze_table_for_a_person() -> None:
    result = _run("analyze", "examples/textbook_nrc.yaml")
    assert result.returncode == 0
    assert "marginal (pole at s = 0: gamma = 1)" in result.stdout
    assert "bandwidth +-3 dB" in result.stdout


def test_bad_design_is_one_line_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    text = (
        (ROOT / "examples" / "p621_nrc.yaml").read_text().replace("# gamma: 0.999", "gamma: 0.999")
    )
    bad.write_text(text)
    result = _run("analyze", str(bad))
    assert result.returncode == 2
    assert result.stdout == ""
    assert (
        result.stderr
        == f"nrcgen: error: {bad}: damping: give exactly one of k and gamma, not both\n"
    )
    assert "Traceback" not in result.stderr


def test_missing_file_exit_2() -> None:
    result = _run("analyze", "no/such.yaml")
    assert result.returncode == 2
    assert result.stderr.startswith("nrcgen: error: no/such.yaml: cannot read:")
    assert len(result.stderr.splitlines()) == 1
