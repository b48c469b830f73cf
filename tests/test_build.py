"""nrcgen build: deterministic, atomic, and generated/ is what build makes of examples/."""

from __future__ import annotations

import copy
import json
import os
import random
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings

from nrcgen.build import MARKER, build_files, closed_loop_section, write_build
from nrcgen.codegen import render
from nrcgen.errors import DesignError, NrcgenError, QuantizationError
from nrcgen.fixed.design_analysis import analyze_design, refuse_unstable_dual_loop
from nrcgen.report import svgplot
from nrcgen.sim import closedloop
from tests.conftest import EXAMPLES, ROOT, design_from, example_build, example_dict
from tests.strategies import designs, random_design
from tests.test_plots import assert_text_layout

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


def _cli_build(design_file: Path, out: Path) -> subprocess.CompletedProcess[str]:
    """``nrcgen build DESIGN -o OUT`` in a new process (exit code, stderr)."""
    return subprocess.run(
        [sys.executable, "-m", "nrcgen", "build", str(design_file), "-o", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )


def test_refused_design_writes_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    data = (ROOT / "examples" / "p621_nrc.yaml").read_text()
    bad.write_text(data.replace("error_budget_lsb: 1.0", "error_budget_lsb: 0.4"))
    out = tmp_path / "out"
    result = _cli_build(bad, out)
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


def test_an_unstable_continuous_dual_loop_is_refused_before_anything_is_written(
    tmp_path: Path,
) -> None:
    """Twice the example's kp: the dual loop has no steady state. The build names the
    file, the field and the growing poles in one line (exit 2) and writes nothing."""
    data = example_dict()
    data["tracking"]["kp"] = 2.0 * data["tracking"]["kp"]
    with pytest.raises(DesignError, match=r"^tracking: the continuous dual loop is unstable"):
        build_files(design_from(data))
    bad = tmp_path / "aggressive.yaml"
    bad.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "out"
    result = _cli_build(bad, out)
    assert result.returncode == 2
    line = f"nrcgen: error: {bad}: tracking: the continuous dual loop is unstable (closed-loop"
    assert result.stderr.startswith(line) and result.stderr.count("\n") == 1
    assert "rad/s" in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()


#: A design (drawn by tests/strategies) whose continuous dual loop is stable, but not the
#: sampled one: ZOH, a lightly damped second mode, a 1.65 kHz low-pass.
SAMPLED_ONLY_UNSTABLE = {
    "name": "r49",
    "sample_time_s": 3e-05,
    "plant": {
        "gain": 1.309966896918216,
        "modes": [
            {"freq_hz": 970.4660604107834, "zeta": 0.00659060973609405},
            {"freq_hz": 3042.5213625756837, "zeta": 0.0057196060219003916, "weight": 0.1006734},
        ],
    },
    "damping": {"n": 5.850970564608654, "gamma": 1.0, "taming_l": 2.4323586074210954},
    "tracking": {
        "kp": 0.7342615677656146,
        "wi_hz": 43.340321248385365,
        "notches": [
            {"freq_hz": 1488.623208855085, "q_num": 1.3230956837361336, "q_den": 1.1786614},
            {"freq_hz": 2715.5426912093953, "q_num": 1.1647719488705548, "q_den": 0.5579899},
        ],
        "lowpass_hz": 1654.3129415740439,
    },
    "discretization": {"method": "zoh"},
}


def test_a_dual_loop_unstable_only_when_sampled_is_refused() -> None:
    design = design_from(SAMPLED_ONLY_UNSTABLE)
    analysis = analyze_design(design)
    assert analysis.continuous.dual_loop.stable
    assert not analysis.discrete.dual_loop.stable
    with pytest.raises(
        DesignError,
        match=r"^sample_time_s: the sampled dual loop with the float controller is unstable "
        r"\(pole at \|z\| = 1\.00",
    ):
        build_files(design)


#: A drawn design (bench/build_scan.py --seed 55, design 5) whose float sampled dual loop
#: is stable but not the one with 12-bit coefficients (the notch at 370 Hz, q 7.4/9.1).
FIXED_ONLY_UNSTABLE = {
    "name": "scan5",
    "sample_time_s": 3e-05,
    "plant": {
        "gain": 1.2129075967759808,
        "modes": [
            {"freq_hz": 384.2572304230774, "zeta": 0.019969656214773434},
            {
                "freq_hz": 5933.4409838074325,
                "zeta": 0.008246805651517902,
                "weight": 0.04217445706235169,
            },
        ],
    },
    "damping": {"n": 5.028070326424736, "gamma": 0.321202534724303, "taming_l": 5.776165520545879},
    "tracking": {
        "kp": 0.3524295802165029,
        "wi_hz": 27.767794511907358,
        "notches": [
            {"freq_hz": 369.6535573611371, "q_num": 7.3901154949217185, "q_den": 9.094910415989876},
            {
                "freq_hz": 3976.4994248691223,
                "q_num": 2.3607589728211265,
                "q_den": 1.2405549410972723,
            },
        ],
    },
    "discretization": {"method": "matched"},
    "fixed_point": {
        "reference": {"signed": True, "word": 31, "integer": 3},
        "measured": {"signed": True, "word": 14, "integer": 5},
        "command": {"signed": True, "word": 20, "integer": 6},
        "coefficients": {"word": 12},
        "signals": {"max_word": 40},
        "rounding": "round-half-up",
        "overflow": "saturate",
        "error_budget_lsb": 1.0,
        "nrc_structure": "split",
    },
}


def test_a_dual_loop_unstable_only_with_the_fixed_point_controller_is_refused() -> None:
    design = design_from(FIXED_ONLY_UNSTABLE)
    analysis = analyze_design(design)
    assert analysis.discrete.dual_loop.stable
    assert not analysis.fixed_loops.dual_loop.stable
    with pytest.raises(
        DesignError,
        match=r"^fixed_point: the sampled dual loop with the fixed-point controller is unstable",
    ):
        build_files(design)
    # with more coefficient bits the same design builds
    wider = copy.deepcopy(FIXED_ONLY_UNSTABLE)
    wider["fixed_point"]["coefficients"] = {"word": 16}  # type: ignore[index]
    assert analyze_design(design_from(wider)).fixed_loops.dual_loop.stable


#: Distinct accepted random designs built completely (analysis, vectors, closed loop,
#: limit cycles, every figure, the reports): about 1.5 s each.
RANDOM_BUILDS = int(os.environ.get("NRCGEN_RANDOM_BUILDS", "8"))


def test_random_designs_build_completely(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every stage of a build on designs nobody tuned by hand: the files the targets ask
    for, a report.json that parses, every figure in report.html, and every figure's text
    inside it and clear of the axes and of each other (tests/test_plots' layout check)."""
    figures: list[svgplot.Figure] = []
    real_svg = svgplot.Figure.svg

    def keep(figure: svgplot.Figure) -> str:
        figures.append(figure)
        return real_svg(figure)

    monkeypatch.setattr(svgplot.Figure, "svg", keep)
    built: set[str] = set()
    refused: list[str] = []

    @settings(
        max_examples=6 * RANDOM_BUILDS,
        database=None,
        deadline=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
    )
    @given(designs())
    def check(data: dict[str, Any]) -> None:
        key = json.dumps(data, sort_keys=True)
        if key in built or len(built) >= RANDOM_BUILDS:
            return
        design = design_from(data)
        figures.clear()
        try:
            files = build_files(design)
        except (DesignError, QuantizationError) as exc:  # refused with its reason: not built
            refused.append(str(exc).split(":")[0])
            return
        built.add(key)
        report = json.loads(files["report/report.json"])
        assert set(files) == {*report["build"]["files"], MARKER}
        assert any(name.startswith("c/") for name in files) == ("c" in design.targets)
        assert any(name.startswith("vhdl/") for name in files) == ("vhdl" in design.targets)
        page = files["report/report.html"]
        sections = len(design.section_names)  # one Bode plot each, two for C_t and C_d
        assert page.count("<svg ") == len(figures) >= sections + 2 + 5
        for figure in figures:
            assert_text_layout(figure)

    check()
    assert len(built) == RANDOM_BUILDS, f"only {len(built)} built; refused: {refused}"


# ---------------------------------------------------------------------------------------
# The measured bandwidths: the FRF grid from the design's analytic loop

#: The build's FRF grid before issue 14: dense around the p621 example's band edges only.
OLD_FRF_GRID_HZ = (50, 100, 200, 300, 400, 500, 600, 650, 700, 750, 780, 800, 810, 820, 830)
OLD_FRF_GRID_HZ += (840, 850, 860, 870, 880, 900, 950, 1000, 1200, 1500, 2000)
#: How close the measured +-1/+-3 dB bandwidths must be to the analytic ones (issue 14).
BANDWIDTH_TOLERANCE = 0.005


def _bandwidth_errors(bandwidths: dict[str, Any]) -> dict[str, float]:
    """measured / analytic - 1 per engine and band, for exits both found."""
    out = {}
    for engine, row in bandwidths.items():
        for band in ("1db", "3db"):
            measured, analytic = row[f"bandwidth_{band}_hz"], row[f"analytic_{band}_hz"]
            assert measured and analytic, f"{engine} {band}: {measured!r} / {analytic!r}"
            out[f"{engine} {band}"] = measured / analytic - 1.0
    return out


@pytest.mark.parametrize("name", [path.stem for path in EXAMPLES])
def test_the_examples_measured_bandwidths_match_the_analytic_ones(name: str) -> None:
    """report.json: both engines, both bands within 0.5 % of the analytic loop's exits,
    which are the sampled analysis of the quantized loop (``fixed.dual_loop``; a measured
    plant's time domain runs on its model: the model's figures)."""
    report = json.loads(example_build(name)["report/report.json"])
    bandwidths = report["closed_loop"]["bandwidths"]
    assert set(bandwidths) == {"float", "bittrue"}
    analytic = report["fixed"]["dual_loop"]
    if "measured_plant" in report:
        analytic = report["measured_plant"]["data_vs_model"]["sampled_fixed"]["model"]
    for row in bandwidths.values():
        assert row["analytic_1db_hz"] == analytic["bandwidth_1db_hz"]
        assert row["analytic_3db_hz"] == analytic["bandwidth_3db_hz"]
    errors = _bandwidth_errors(bandwidths)
    assert max(abs(e) for e in errors.values()) < BANDWIDTH_TOLERANCE, errors


def _edge_179_hz() -> dict[str, Any]:
    """The textbook example with its mode at 500 Hz and wi at 19 Hz: the +-1 dB edge of
    T_yr at 178 Hz, between the old grid's 100 and 200 Hz, on a curve that bends there."""
    data = example_dict("textbook_nrc")
    data["plant"]["modes"][0]["freq_hz"] = 500.0
    data["tracking"]["wi_hz"] = 19.0
    return data


def test_a_fixed_frf_grid_misses_a_band_edge_the_design_derived_one_brackets() -> None:
    """The old fixed grid measures this design's +-1 dB bandwidth over 5 % low (linear
    interpolation in (log f, dB) between 100 and 200 Hz); the build's grid, from the
    analytic loop, within 0.5 % on both engines and bands."""
    fixed = analyze_design(design_from(_edge_179_hz())).fixed
    settle = closedloop.settle_samples(fixed)
    old = closedloop.measured_bandwidths(fixed, ("float",), OLD_FRF_GRID_HZ, skip=settle)
    analytic = old["float"]["analytic_1db_hz"]
    assert 170.0 < analytic < 190.0
    assert old["float"]["bandwidth_1db_hz"] / analytic - 1.0 < -0.05
    section, _ = closed_loop_section(fixed)
    errors = _bandwidth_errors(section["bandwidths"])
    assert max(abs(e) for e in errors.values()) < BANDWIDTH_TOLERANCE, errors


#: Random designs whose bandwidths are checked, and the fixed-point formats they get: wide
#: enough that the loop stays linear at the build's amplitude (a quarter of the reference
#: full scale: 0.5; the ADC and the command far from saturating, rounding noise far below
#: the signal), since a saturating or coarsely quantized loop measures another response.
RANDOM_BANDWIDTH_DESIGNS = 12
RANDOM_BANDWIDTH_SEED = 3
LINEAR_FIXED_POINT = {
    "reference": {"signed": True, "word": 20, "integer": 2},
    "measured": {"signed": True, "word": 20, "integer": 4},
    "command": {"signed": True, "word": 20, "integer": 6},
    "coefficients": {"word": 25},
    "signals": {"max_word": 48},
    "rounding": "round-half-even",
    "overflow": "saturate",
    "error_budget_lsb": 1.0,
}


def test_random_designs_measured_bandwidths_match_the_analytic_ones() -> None:
    """The loops of tests/strategies designs (drawn from a seeded generator, in the linear
    formats above) through the build's closed-loop section: each +-1/+-3 dB exit between
    1 Hz and 0.45 fs is measured within 0.5 % by both engines; an exit the grid does not
    bracket is what closedloop.default_frf_grid says (None above 0.45 fs, 0.0 below 1 Hz
    or at DC)."""
    rng = random.Random(RANDOM_BANDWIDTH_SEED)
    checked = 0
    compared: list[float] = []
    for _ in range(20 * RANDOM_BANDWIDTH_DESIGNS):
        data = random_design(rng)
        data["fixed_point"] = {**copy.deepcopy(LINEAR_FIXED_POINT), "nrc_structure": "auto"}
        data.pop("accept", None)
        try:
            analysis = analyze_design(design_from(data))
            refuse_unstable_dual_loop(analysis)
            render(analysis.fixed)  # a design the build refuses is not measured
        except (DesignError, QuantizationError):
            continue
        fixed = analysis.fixed
        highest = closedloop.MEASURABLE_FRACTION_FS / fixed.design.sample_time_s
        section, _ = closed_loop_section(fixed)
        for engine, row in section["bandwidths"].items():
            for band in ("1db", "3db"):
                measured, analytic = row[f"bandwidth_{band}_hz"], row[f"analytic_{band}_hz"]
                what = f"design {checked}, {engine} {band}: {measured!r} for {analytic!r} Hz"
                if analytic is None or analytic >= highest:
                    assert measured is None, what
                elif analytic < closedloop.FRF_EXIT_LOW_HZ:
                    assert measured == 0.0, what
                elif analytic * (1 + closedloop.FRF_EXIT_BRACKET) < highest:
                    compared.append(measured / analytic - 1.0)
                    assert abs(compared[-1]) < BANDWIDTH_TOLERANCE, what
                else:  # the pair's upper point is past 0.45 fs: no exit, or within the pair
                    assert measured is None or abs(measured / analytic - 1) < 0.005, what
        checked += 1
        if checked == RANDOM_BANDWIDTH_DESIGNS:
            break
    assert checked == RANDOM_BANDWIDTH_DESIGNS
    assert len(compared) >= 2 * RANDOM_BANDWIDTH_DESIGNS, compared
