"""The CLI: exit codes, one-line errors without traceback, the JSON contract."""

from __future__ import annotations

import json
import os
import re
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
    discrete = data["discrete"]
    assert discrete["method"] == "tustin" and discrete["prewarp_hz"] is None
    assert len(discrete["inner_loop"]["slow_pole_z"]) == 2
    for key in ("gain_margin_db", "phase_margin_deg", "crossover_hz"):
        assert key in discrete["outer_loop"]
    for key in ("bandwidth_1db_hz", "bandwidth_3db_hz", "stable"):
        assert key in discrete["dual_loop"]
    assert {s["name"] for s in discrete["sections"]} >= {"pi", "nrc"}
    fixed = data["fixed"]
    for key in ("slow_pole_z", "slow_pole_hz", "time_constant_s", "stable"):
        assert key in fixed["inner_loop"]
    assert fixed["outer_loop"]["stable"] and fixed["dual_loop"]["stable"]
    assert fixed["error_bound_command_lsb"] <= 1.0
    assert fixed["error_bound_command"] == pytest.approx(fixed["error_bound_command_lsb"] * 2**-12)
    names = [node["name"] for node in fixed["nodes"]]
    assert names[-1] == "command" and "nrc" in names
    for node in fixed["nodes"]:
        assert set(node["format"]) == {"signed", "word", "integer"}
        assert node["range_bound"] > 0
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


def test_simulate_bittrue_and_float(tmp_path: Path) -> None:
    stimulus = tmp_path / "stim.txt"
    stimulus.write_text("# reference measured\n1000 0\n\n2000 -5  # step\n" + "0 0\n" * 10)
    out = tmp_path / "u.txt"
    result = _run(
        "simulate", "examples/p621_nrc.yaml", "--stimulus", str(stimulus), "--output", str(out)
    )
    assert result.returncode == 0, result.stderr
    assert result.stderr == "12 samples (bittrue); overflow/saturation events: none\n"
    codes = [int(v) for v in out.read_text().split()]
    from nrcgen import load_design
    from nrcgen.controller.sections import discretize
    from nrcgen.fixed.quantize import quantize
    from nrcgen.sim.engine import simulate_bittrue, simulate_float

    fixed = quantize(discretize(load_design(ROOT / "examples" / "p621_nrc.yaml")))
    r = [1000, 2000] + [0] * 10
    y = [0, -5] + [0] * 10
    assert codes == simulate_bittrue(fixed, r, y).command
    result = _run(
        "simulate",
        "examples/p621_nrc.yaml",
        "--stimulus",
        str(stimulus),
        "--output",
        str(out),
        "--engine",
        "float",
    )
    assert result.returncode == 0
    values = [float(v) for v in out.read_text().split()]
    assert values == list(simulate_float(fixed, r, y).command)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("1 x\n", r"line 1: expected two integer codes 'reference measured', not '1 x'"),
        ("1 2 3\n", r"line 1: expected two integer codes"),
        (
            "0 0\n600000 0\n",
            r"line 2: reference code must be in -524288\.\.524287 \(<±20,4>\), "
            r"not 600000",
        ),
    ],
)
def test_simulate_bad_stimulus(tmp_path: Path, content: str, message: str) -> None:
    stimulus = tmp_path / "stim.txt"
    stimulus.write_text(content)
    out = tmp_path / "u.txt"
    result = _run(
        "simulate", "examples/p621_nrc.yaml", "--stimulus", str(stimulus), "--output", str(out)
    )
    assert result.returncode == 2
    import re

    assert re.match(r"nrcgen: error: .*stim\.txt: " + message, result.stderr), result.stderr
    assert not out.exists()


def test_simulate_closed_loop(tmp_path: Path) -> None:
    out = tmp_path / "cl.txt"
    result = _run(
        "simulate",
        "examples/p621_nrc.yaml",
        "--closed-loop",
        "--reference",
        "sine:100:1.0",
        "--duration",
        "0.05",
        "--engine",
        "float",
        "--output",
        str(out),
    )
    assert result.returncode == 0, result.stderr
    assert re.match(
        r"1666 samples closed loop \(float\); max \|y - r\| = [0-9.]+, rms [0-9.]+; "
        r"overflow/saturation events: none\n$",
        result.stderr,
    )
    rows = [line.split() for line in out.read_text().splitlines()[1:]]
    assert len(rows) == 1666 and all(len(row) == 5 for row in rows)
    import numpy as np

    from nrcgen import load_design
    from nrcgen.controller.sections import discretize
    from nrcgen.fixed.quantize import quantize
    from nrcgen.sim.closedloop import reference_signal, simulate_closed_loop

    fixed = quantize(discretize(load_design(ROOT / "examples" / "p621_nrc.yaml")))
    expected = simulate_closed_loop(
        fixed, reference_signal("sine:100:1.0", 0.05, 30e-6), engine="float"
    )
    np.testing.assert_array_equal([float(r[4]) for r in rows], expected.command)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--closed-loop", "--duration", "0.01"], r"needs --reference SPEC and --duration"),
        (
            ["--closed-loop", "--reference", "sine:100", "--duration", "0.01"],
            r"reference 'sine:100': expected sine:FREQ_HZ:AMPLITUDE \(3 fields\), not 2",
        ),
        (["--closed-loop", "--reference", "step:1", "--duration", "0"], r"--duration must be > 0"),
        ([], r"simulate: needs --stimulus FILE and --output FILE \(or --closed-loop\)"),
    ],
)
def test_simulate_closed_loop_errors(args: list[str], message: str) -> None:
    result = _run("simulate", "examples/p621_nrc.yaml", *args)
    assert result.returncode == 2
    assert re.search(message, result.stderr), result.stderr
    assert len(result.stderr.splitlines()) == 1


def test_a_design_error_names_the_file_once_however_it_is_spelled(tmp_path: Path) -> None:
    """Loading names the file as it resolves it; a stage after loading gets the name the
    user typed; neither is doubled ("./bad.yaml: bad.yaml: ...")."""
    (tmp_path / "bad.yaml").write_text("name: x\nbogus: 1\n")
    for command in ("analyze", "build"):
        result = subprocess.run(
            [sys.executable, "-m", "nrcgen", command, "./bad.yaml"],
            cwd=tmp_path,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            capture_output=True,
            text=True,
            check=False,
        )
        assert result.returncode == 2
        assert result.stderr.startswith("nrcgen: error: bad.yaml: bogus: unknown key 'bogus'")
        assert result.stderr.count("bad.yaml") == 1
