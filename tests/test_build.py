"""nrcgen build: deterministic, atomic, and generated/ is what build makes of examples/."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from nrcgen.build import MARKER, build_files, write_build
from nrcgen.errors import NrcgenError
from tests.conftest import EXAMPLES, ROOT, design_from, example_build, example_dict

REBUILD = 'for f in examples/*.yaml; do nrcgen build "$f"; done'


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_generated_is_up_to_date(path: Path) -> None:
    """generated/NAME is byte for byte a fresh build (regenerate: see REBUILD)."""
    files = example_build(path.stem)
    committed = ROOT / "generated" / path.stem
    on_disk = {str(p.relative_to(committed)) for p in committed.rglob("*") if p.is_file()}
    assert on_disk == set(files), f"generated/{path.stem} is stale: run `{REBUILD}`"
    for relative, text in files.items():
        on_file = (committed / relative).read_text()
        assert on_file == text, f"generated/{path.stem}/{relative} is stale: run `{REBUILD}`"


def test_build_is_deterministic() -> None:
    """Twice the same bytes, also from a design object of its own (nothing remembered per
    object is reused); other processes: test_output_safety's concurrent real builds."""
    first = build_files(design_from(example_dict("textbook_nrc")))
    assert first == build_files(design_from(example_dict("textbook_nrc")))


def test_build_replaces_its_own_output_atomically(tmp_path: Path) -> None:
    design = design_from(example_dict("textbook_nrc"))
    files = example_build("textbook_nrc")
    target = write_build(files, tmp_path, design.name)
    assert (target / MARKER).is_file()
    (target / "c" / "textbook_nrc.c").write_text("stale")
    write_build(files, tmp_path, design.name)
    assert (target / "c" / "textbook_nrc.c").read_text() == files["c/textbook_nrc.c"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["textbook_nrc"]  # no leftovers


def test_build_refuses_a_directory_it_did_not_make(tmp_path: Path) -> None:
    (tmp_path / "textbook_nrc").mkdir()
    (tmp_path / "textbook_nrc" / "mine.txt").write_text("keep")
    design = design_from(example_dict("textbook_nrc"))
    with pytest.raises(NrcgenError, match="exists and was not made by nrcgen build"):
        write_build(example_build("textbook_nrc"), tmp_path, design.name)
    assert (tmp_path / "textbook_nrc" / "mine.txt").read_text() == "keep"


def test_build_into_a_file_is_refused(tmp_path: Path) -> None:
    blocker = tmp_path / "out"
    blocker.write_text("x")
    with pytest.raises(NrcgenError, match="it is a file, not a directory"):
        write_build({"a.txt": "1"}, blocker, "d")


def test_refused_design_writes_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    data = (ROOT / "examples" / "p621_nrc.yaml").read_text()
    bad.write_text(data.replace("error_budget_lsb: 1.0", "error_budget_lsb: 0.4"))
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, "-m", "nrcgen", "build", str(bad), "-o", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2
    assert result.stderr.startswith(f"nrcgen: error: {bad}: fixed_point.error_budget_lsb: 0.4 LSB")
    assert not out.exists()


def test_a_slowly_sampled_design_builds() -> None:
    """T = 1 ms (Nyquist 500 Hz): the fixed Table I, FRF and trace frequencies above the
    design's band are left out instead of crashing (500 Hz is the Nyquist frequency)."""
    data = example_dict("textbook_nrc")
    data["sample_time_s"] = 1e-3
    data["plant"]["modes"] = [{"freq_hz": 40.0, "zeta": 0.01}]
    data["tracking"] = {"kp": 0.7, "wi_hz": 2.0}
    files = build_files(design_from(data))
    report = json.loads(files["report/report.json"])
    measured = [row["frequency_hz"] for row in report["closed_loop"]["tracking_table"]]
    grid = report["closed_loop"]["bandwidths"]["bittrue"]["frequencies_hz"]
    assert max(measured) < 450.0 and max(grid) < 450.0
    assert report["closed_loop"]["bandwidths"]["bittrue"]["bandwidth_3db_hz"] is not None
