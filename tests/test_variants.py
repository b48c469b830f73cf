"""Plant variants (issue 16, item 5): the nominal controller, kept exactly, on other plants;
their figures against the nominal analysis, the load-case analysis and python-control; the
requirements on every variant; the robustness table; one-line validation errors."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import control
import numpy as np
import pytest
import yaml

from nrcgen._json import to_json
from nrcgen.analysis.continuous import complete_damping_n_min
from nrcgen.analysis.systems import sampled_systems
from nrcgen.build import canonical_design
from nrcgen.cli import format_robustness, main
from nrcgen.controller.sections import discretize
from nrcgen.design import parse_design
from nrcgen.errors import DesignError
from nrcgen.fixed.design_analysis import DesignAnalysis, analyze_design
from nrcgen.fixed.quantize import fixed_controller, quantize
from nrcgen.fixed.requirements import check_requirements
from nrcgen.fixed.variants import FIGURES, LOOPS, variant_design, worst_plant
from nrcgen.report.data import WORST_MARK, robustness_table
from tests.conftest import design_from, example_dict, run_nrcgen

VARIANTS = [
    {"name": "same", "gain_scale": 1.0},
    {"name": "load", "first_mode_scale": 0.75},
    {"name": "softer", "gain_scale": 0.8},
    {"name": "other", "plant": {"gain": 0.5, "modes": [{"freq_hz": 700.0, "zeta": 0.02}]}},
]


def _data(variants: list[dict[str, Any]] = VARIANTS, **changes: Any) -> dict[str, Any]:
    data = example_dict()
    data["plant"]["variants"] = variants
    data.update(changes)
    return data


@pytest.fixture(scope="module")
def analysis() -> DesignAnalysis:
    """p621 with the variants, the sampled loops without the HDL's latency (as
    python-control's systems of the design have them)."""
    return analyze_design(design_from(_data(analysis={"load_eta": [0.75]})))


def _variant(analysis: DesignAnalysis, name: str) -> Any:
    return next(v for v in analysis.variants if v.name == name)


def test_an_unchanged_plant_gives_the_nominal_figures(analysis: DesignAnalysis) -> None:
    """gain_scale 1 is the nominal plant: every figure of every loop is the nominal one,
    the continuous poles too."""
    same = _variant(analysis, "same")
    assert same.loops() == analysis.nominal.loops()
    assert same.continuous.dual_loop == analysis.continuous.dual_loop
    assert same.fixed_loops.inner_loop == analysis.fixed_loops.inner_loop


def test_the_controller_is_not_retuned(analysis: DesignAnalysis) -> None:
    """The first mode at 0.75 f_1 moves neither w_a = n w_1 nor k, nor a quantized code:
    the variants leave the nominal controller as it is without them, and the variant's
    design derives the nominal corner (a design with the loaded plant would not)."""
    plain = discretize(design_from(example_dict()))
    assert analysis.fixed.to_dict() == quantize(plain).to_dict()
    assert analysis.discretized.controller == plain.controller
    nominal = analysis.fixed.design
    load = _variant(analysis, "load").design
    assert load.plant.modes[0].freq_hz == 0.75 * nominal.plant.modes[0].freq_hz
    assert load.k == nominal.k
    assert load.omega_a_rad_s == pytest.approx(nominal.omega_a_rad_s, rel=1e-15)
    retuned = nominal.model_copy(update={"plant": load.plant})
    assert retuned.omega_a_rad_s == pytest.approx(0.75 * nominal.omega_a_rad_s, rel=1e-15)
    # gamma given instead of k: the variant keeps k, so its gamma follows its gain
    gamma = _data([{"name": "softer", "gain_scale": 0.8}])
    gamma["damping"] = {"n": 8.0, "gamma": 0.999}
    design = design_from(gamma)
    softer = variant_design(design, design.plant.variants[0].resolve(design.plant))
    assert softer.k == design.k and softer.gamma == pytest.approx(0.8 * 0.999, rel=1e-15)


def test_a_first_mode_scale_is_the_load_case(analysis: DesignAnalysis) -> None:
    """first_mode_scale eta: the continuous inner loop is the nominal analysis's loaded-
    plant case eta (its own code path); the load rule n >= 2 eta (sqrt2 + zeta) is the
    variant's complete-damping rule with n relative to its first mode, n / eta."""
    case = analysis.continuous.inner_loop.load_robustness[0]
    inner = _variant(analysis, "load").continuous.inner_loop
    assert case.eta == 0.75
    assert inner.delay_pade_order == analysis.continuous.inner_loop.delay_pade_order
    assert inner.resonant_damping_ratio == pytest.approx(case.resonant_damping_ratio, rel=1e-9)
    assert inner.resonant_completely_damped == case.resonant_completely_damped
    assert (inner.stable, inner.marginal) == (case.stable, case.marginal)
    zeta1 = analysis.fixed.design.plant.modes[0].zeta
    assert inner.complete_damping_n_min == complete_damping_n_min(zeta1)
    assert _variant(analysis, "load").continuous.tuning.n == pytest.approx(8.0 / 0.75)
    assert inner.complete_damping_rule_met == case.rule_met


@pytest.mark.parametrize("name", ["softer", "other"])
@pytest.mark.parametrize("quantized", [False, True])
def test_the_variants_margins_are_python_control_s(
    analysis: DesignAnalysis, name: str, quantized: bool
) -> None:
    """The variant's sampled plant closed with the nominal controller by python-control
    (feedback, series, frequency_response): |L| = 1 at the variant's crossover with the
    phase 180 deg + PM, and |L| = 10^(-GM/20) at its phase crossing (python-control's
    ``margin`` is not accurate on these 140-state loops). A smaller gain does not raise GM
    by -20 log10(scale): the NRC's inner loop changes with it (gamma = k g)."""
    variant = _variant(analysis, name)
    nominal = analysis.fixed.design
    plant_design = nominal.model_copy(update={"plant": variant.design.plant})
    discrete = discretize(nominal)
    controller = fixed_controller(quantize(discrete)) if quantized else discrete.controller
    parts = {k: v.to_control() for k, v in sampled_systems(plant_design, controller).items()}
    loop = control.series(control.feedback(parts["G"], parts["C_d"]), parts["C_t"])
    outer = (variant.fixed_loops if quantized else variant.discrete).outer_loop
    assert outer.crossover_hz is not None and outer.gain_margin_hz is not None
    w = 2 * np.pi * np.array([outer.crossover_hz, outer.gain_margin_hz])
    at_crossover, at_phase_crossing = np.asarray(control.frequency_response(loop, w).complex)
    assert abs(at_crossover) == pytest.approx(1.0, abs=1e-8)
    assert math.degrees(np.angle(-at_crossover)) == pytest.approx(outer.phase_margin_deg, abs=1e-6)
    assert -20 * np.log10(abs(at_phase_crossing)) == pytest.approx(outer.gain_margin_db, abs=1e-8)
    assert at_phase_crossing.real < 0 and abs(at_phase_crossing.imag) < 1e-8
    if name == "softer":
        nominal_gm = analysis.fixed_loops.outer_loop.gain_margin_db
        assert outer.gain_margin_db is not None and nominal_gm is not None
        assert abs(outer.gain_margin_db - (nominal_gm - 20 * math.log10(0.8))) > 0.1


def test_the_worst_case_of_each_figure(analysis: DesignAnalysis) -> None:
    """The worst plant of each figure is the one with the smallest minimum (the largest
    maximum) among the stable loops, computed here from report.json's values."""
    robustness = analysis.robustness.to_dict()
    plants = robustness["plants"]
    assert [p["name"] for p in plants] == ["nominal", "same", "load", "softer", "other"]
    for loop in LOOPS:
        for figure, sense in FIGURES.items():
            if sense is None:
                assert figure not in robustness["worst"][loop]
                continue
            stable = [p for p in plants if p[loop]["stable"]]
            assert len(stable) == len(plants)
            values = [math.inf if p[loop][figure] is None else p[loop][figure] for p in stable]
            pick = min(values) if sense == "min" else max(values)
            expected = stable[values.index(pick)]["name"]
            assert robustness["worst"][loop][figure] == expected, (loop, figure)
    # the load case has the smallest GM (issue 16), the invented whole plant the smallest PM
    assert robustness["worst"]["sampled_fixed"]["gain_margin_db"] == "load"
    assert robustness["worst"]["sampled_fixed"]["phase_margin_deg"] == "other"
    table = robustness_table({"robustness": robustness})
    assert table is not None
    assert table["columns"] == ["loop", "figure", "nominal", "same", "load", "softer", "other"]
    gm = next(r for r in table["rows"] if r[:2] == ["sampled, fixed-point controller", "GM (dB)"])
    assert gm[4].endswith(WORST_MARK) and sum(c.endswith(WORST_MARK) for c in gm) == 1
    assert table["rows"][0][2:] == [
        "the design's plant",
        "gain_scale: 1",
        "first_mode_scale: 0.75",
        "gain_scale: 0.8",
        "whole plant",
    ]


def test_an_unstable_loop_is_the_worst_case() -> None:
    rows = [("nominal", True, 5.0), ("a", False, 9.0), ("b", True, 1.0), ("c", True, None)]
    assert worst_plant(rows, "min") == "a"
    assert worst_plant([r for r in rows if r[0] != "a"], "min") == "b"
    assert worst_plant([("n", True, None), ("x", True, 3.0)], "min") == "x"
    assert worst_plant([("n", True, 2.0), ("x", True, 3.0), ("y", True, 3.0)], "max") == "x"


def test_the_canonical_design_reloads_with_its_variants() -> None:
    """verify and synth reload a build's design.yaml: the variants survive it."""
    design = design_from(_data())
    assert parse_design(canonical_design(design), "design.yaml") == design


def test_requirements_fail_on_a_variant(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The nominal plant meets the +-3 dB bandwidth, the loaded one does not: a check per
    variant and loop, ``nrcgen check`` exits 1 naming the variant; ``analyze --json`` has
    the robustness, ``analyze`` prints its table (a line per loop and figure)."""
    data = _data([VARIANTS[1]], requirements={"bandwidth_3db_hz": 800.0})
    analysis = analyze_design(design_from(data))
    result = check_requirements(analysis)
    assert [(c.plant, c.loop) for c in result.checks] == [
        (plant, loop) for plant in ("nominal", "load") for loop in LOOPS
    ]
    assert {c.plant for c in result.failures} == {"load"} and len(result.failures) == 3
    table = format_robustness(analysis).splitlines()
    assert table[1].startswith("robustness (the controller on the plant variants")
    assert table[2].split() == ["loop", "figure", "nominal", "load"]
    assert len(table) == 2 + 1 + 1 + len(LOOPS) * (2 + len(FIGURES))
    path = tmp_path / "design.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["check", str(path)]) == 1
    out = capsys.readouterr().out
    assert "+-3 dB bandwidth >= 800 Hz (plant load)" in out
    assert out.strip().splitlines()[-1] == (
        "requirements NOT MET: 3 of 6 checks (bandwidth_3db_hz; on plant load)"
    )
    report = json.loads(to_json(analysis.to_dict()))  # nrcgen analyze --json
    assert [p["name"] for p in report["robustness"]["plants"]] == ["nominal", "load"]
    assert report["robustness"]["worst"]["continuous"]["bandwidth_3db_hz"] == "load"


@pytest.mark.parametrize(
    ("variants", "message"),
    [
        (
            [{"name": "a", "gain_scale": 1.1}, {"name": "a", "gain_scale": 0.9}],
            r"plant\.variants\[1\]\.name: must be unique among the variants, not 'a' again$",
        ),
        (
            [
                {
                    "name": "a",
                    "gain_scale": 1.1,
                    "plant": {"gain": 1.0, "modes": [{"freq_hz": 700.0, "zeta": 0.02}]},
                }
            ],
            r"plant\.variants\[0\]: give either changes to the nominal plant or a whole plant, "
            r"not both \(plant and gain_scale\)$",
        ),
        ([{"name": "a"}], r"plant\.variants\[0\]: give a change to the nominal plant \("),
        (
            [{"name": "a", "first_mode_scale": 0.05}],
            r"plant\.variants\[0\]\.first_mode_scale: must be in \[0\.1, 10\], not 0\.05$",
        ),
        (
            [{"name": "a", "eta": 0.75}],
            r"plant\.variants\[0\]\.eta: unknown key 'eta'; valid keys: delay_add_s, "
            r"first_mode_scale, gain_scale, mode_freq_scale, name, plant, zeta_scale$",
        ),
        (
            [{"name": "nominal", "gain_scale": 1.1}],
            r"plant\.variants\[0\]\.name: must not be 'nominal'",
        ),
        ([{"name": "Big", "gain_scale": 1.1}], r"plant\.variants\[0\]\.name: must match "),
        (
            [{"name": "a", "zeta_scale": 50.0}],
            r"plant\.variants\[0\]\.zeta_scale: makes plant\.modes\[3\]\.zeta 1, "
            r"which must be in \(0, 1\)$",
        ),
        (
            [{"name": "a", "delay_add_s": -1e-3}],
            r"plant\.variants\[0\]\.delay_add_s: makes plant\.delay_s -0\.000858, which must "
            r"be >= 0$",
        ),
        (
            [{"name": "a", "mode_freq_scale": 8.0}],
            r"plant\.variants\[0\]\.mode_freq_scale: puts plant\.modes\[3\] at 20800 Hz, which "
            r"must be in \[",
        ),
        (
            [{"name": "a", "plant": {"gain": 1.0, "modes": [{"freq_hz": 7e4, "zeta": 0.02}]}}],
            r"plant\.variants\[0\]\.plant\.modes\[0\]\.freq_hz: must be in \[",
        ),
        (
            [
                {
                    "name": "a",
                    "plant": {
                        "gain": 1.0,
                        "modes": [{"freq_hz": 700.0, "zeta": 0.02}],
                        "variants": [],
                    },
                }
            ],
            r"plant\.variants\[0\]\.plant\.variants: unknown key 'variants'; valid keys: "
            r"actuator_hz, delay_s, fit, frf, gain, modes$",
        ),
        (
            [{"name": f"v{i}", "gain_scale": 1.0} for i in range(17)],
            r"plant\.variants: must have at most 16 variants, not 17$",
        ),
    ],
)
def test_bad_variants_are_one_line_errors(variants: list[dict[str, Any]], message: str) -> None:
    with pytest.raises(DesignError, match=r"^test\.yaml: " + message) as error:
        design_from(_data(variants))
    assert "\n" not in str(error.value)


def test_a_bad_variant_exits_2(tmp_path: Path) -> None:
    """``nrcgen check`` in a process of its own: exit 2 and one line, no traceback."""
    path = tmp_path / "design.yaml"
    path.write_text(yaml.safe_dump(_data([{"name": "a", "first_mode_scale": 20.0}])))
    ran = run_nrcgen("check", str(path), cwd=tmp_path)
    assert ran.returncode == 2 and ran.stdout == ""
    assert ran.stderr.strip() == (
        f"nrcgen: error: {path}: plant.variants[0].first_mode_scale: must be in [0.1, 10], not 20.0"
    )


def test_a_gamma_one_variant_is_marginal_not_unstable() -> None:
    """A variant whose G(0) makes gamma = k G(0) exactly 1: its continuous and sampled
    float inner loops have the integrator (a pole at s = 0, z = 1: checked on the poles);
    report.json says inner_marginal, the table "marginal", not "UNSTABLE"."""
    data = example_dict()
    scale = 1.0 / (data["damping"]["k"] * data["plant"]["gain"])
    data["plant"]["variants"] = [{"name": "one", "gain_scale": scale}]
    result = analyze_design(design_from(data))
    one = result.variants[0]
    w1 = one.design.plant.omega_1_rad_s
    poles = np.array([complex(*p) for p in one.continuous.inner_loop.poles_rad_s])
    assert np.min(np.abs(poles)) < 1e-6 * w1
    assert np.all(np.delete(poles, np.argmin(np.abs(poles))).real < 0)
    robustness = result.robustness.to_dict()
    nominal, variant = robustness["plants"]
    for loop in ("continuous", "sampled_float"):
        assert variant[loop]["inner_marginal"] and not variant[loop]["inner_stable"]
        assert nominal[loop]["inner_stable"] and not nominal[loop]["inner_marginal"]
    table = robustness_table({"robustness": robustness})
    assert table is not None
    inner = [row for row in table["rows"] if row[1] == "inner loop"]
    assert [row[3] for row in inner[:2]] == ["marginal", "marginal"]
    assert all(row[2] == "stable" for row in inner)
    assert "UNSTABLE" not in format_robustness(result)
