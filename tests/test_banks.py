"""Coefficient banks (issue 17, items 1-3, analysis only): the design file's banks, each
bank proven on one common datapath, the switch term against a direct computation and a
brute-force simulation of the linear model switching banks, the one-line refusals."""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from nrcgen.cli import main
from nrcgen.controller.program import INPUTS
from nrcgen.controller.sections import discretize
from nrcgen.design import load_design
from nrcgen.fixed.banks import BankSet, analyze_banks, codes_model, shared_nodes, switch_term
from nrcgen.fixed.quantize import LinearModel, quantize
from tests.conftest import design_from, example_dict

N_BANKS = [{"name": f"n{n}", "damping": {"n": float(n)}} for n in (4, 6, 10)]


def _data(banks: list[dict[str, Any]]) -> dict[str, Any]:
    return example_dict() | {"banks": banks}


@pytest.fixture(scope="module")
def n_banks() -> BankSet:
    """p621 (n = 8, the nominal) with banks for n = 4, 6, 10."""
    return analyze_banks(design_from(_data(N_BANKS)))


def test_a_bank_identical_to_the_nominal_has_its_codes_and_bounds() -> None:
    design = design_from(_data([{"name": "same", "damping": {"n": 8.0}}]))
    nominal = quantize(discretize(design.model_copy(update={"banks": ()})))
    banks = analyze_banks(design)
    assert [b.name for b in banks.banks] == ["nominal", "same"]
    for bank in banks.banks:
        fixed = bank.fixed
        assert {c.name: c.raw for c in fixed.coefficients.values()} == {
            c.name: c.raw for c in nominal.coefficients.values()
        }
        assert fixed.error_bound_command == nominal.error_bound_command
        for node in nominal.nodes:
            assert fixed.node(node.name).range_bound == node.range_bound
            assert fixed.node(node.name).fmt.frac == node.fmt.frac
            assert fixed.node(node.name).fmt.integer >= node.fmt.integer
    first, second = banks.banks
    assert first.switch_terms == second.switch_terms


def test_each_n_bank_is_proven_and_stable(n_banks: BankSet) -> None:
    assert [b.name for b in n_banks.banks] == ["nominal", "n4", "n6", "n10"]
    assert [b.design.damping.n for b in n_banks.banks] == [8.0, 4.0, 6.0, 10.0]
    budget = n_banks.banks[0].design.fixed_point.error_budget_lsb
    for bank in n_banks.banks:
        assert bank.fixed.gamma_effective <= bank.design.gamma
        assert bank.own.gamma_effective <= bank.design.gamma
        loops = bank.analysis.fixed_loops
        assert loops.inner_loop.stable and loops.dual_loop.stable
        assert bank.fixed.error_bound_command_lsb <= budget
        assert bank.requirements.passed
    # the banks differ: a different n is a different NRC corner
    alphas = {b.fixed.coefficients["nrc_alpha"].raw for b in n_banks.banks}
    assert len(alphas) == 4


def test_common_formats_cover_every_bank(n_banks: BankSet) -> None:
    for bank in n_banks.banks:
        for node in bank.own.nodes:
            common = n_banks.formats[node.name]
            assert common == bank.fixed.node(node.name).fmt
            assert common.integer >= node.fmt.integer
            assert common.frac >= node.fmt.frac
            assert (
                n_banks.accumulator_bits[node.name] >= bank.fixed.node(node.name).accumulator_bits
            )
            # the proven bound after a switch fits the common format
            assert bank.node_bound(node.name) <= float(common.max_value) or node.name == "command"
        for name, coefficient in bank.own.coefficients.items():
            assert n_banks.coefficient_formats[name].integer >= coefficient.fmt.integer
            assert bank.fixed.coefficients[name].fmt == n_banks.coefficient_formats[name]


def _corners_peak(model: LinearModel, box: np.ndarray, steps: int) -> np.ndarray:
    """max over k < steps and the box's corners of |C A^k x0| (every corner simulated)."""
    peak = np.zeros(model.c.shape[0])
    for signs in itertools.product((-1.0, 1.0), repeat=len(box)):
        x = np.array(signs) * box
        for _ in range(steps):
            peak = np.maximum(peak, np.abs(model.c @ x))
            x = model.a @ x
    return peak


def test_switch_term_is_the_peak_over_the_box_corners() -> None:
    rng = np.random.default_rng(17)
    a = rng.normal(size=(4, 4))
    a *= 0.95 / max(abs(np.linalg.eigvals(a)))
    model = LinearModel(
        a, np.zeros((4, 1)), rng.normal(size=(3, 4)), np.zeros((3, 1)), ("s",), ("p", "q", "r")
    )
    box = np.array([1.0, 0.5, 2.0, 0.25])
    direct = _corners_peak(model, box, 2000)
    assert switch_term(model, box) == pytest.approx(direct, rel=1e-8)


def test_switch_term_of_a_bank_against_its_corners(n_banks: BankSet) -> None:
    """A bank's switch term: 0 for a node no switch touches (the tracking chain: the banks
    change n only), else the smaller of the box's free response and the free response of
    the unshared states from box + the bank's own bounds, both by brute force."""
    bank = n_banks.banks[1]
    model = codes_model(bank.fixed)
    box = np.array(list(n_banks.state_box.values()))
    shared = shared_nodes([b.fixed for b in n_banks.banks])
    assert shared == {"error", "pi_integrator", "pi", "notch0", "notch1", "lowpass_diff", "lowpass"}
    keys = list(n_banks.state_box)
    own = np.array(
        [
            bank.fixed.input_bounds[k.split("[")[0]]
            if k.split("[")[0] in INPUTS
            else bank.fixed.node(k.split("[")[0]).range_bound
            for k in keys
        ]
    )
    pinned = np.array([k.split("[")[0] in INPUTS or k.split("[")[0] in shared for k in keys])
    # the corners of the 11 states: 2048 runs of the free response
    whole = _corners_peak(model, box, 400)
    unshared = _corners_peak(model, np.where(pinned, 0.0, box + own), 400)
    direct = np.where([n in shared for n in model.nodes], 0.0, np.minimum(whole, unshared))
    computed = np.array([bank.switch_terms[n] for n in model.nodes])
    assert np.all(computed >= direct)
    assert computed == pytest.approx(direct, rel=1e-6)


def test_switching_banks_stays_within_the_bounds(n_banks: BankSet) -> None:
    """The linear model (every source at its bound, signs random or aligned with a node's
    impulse response) run in one bank, switched to another with the state kept: every
    node within the bank's proven bound after the switch."""
    rng = np.random.default_rng(3)
    banks = n_banks.banks
    models = [codes_model(b.fixed) for b in banks]
    bounds = []
    for bank, model in zip(banks, models, strict=True):
        fixed = bank.fixed
        source = []
        for name in model.sources:
            if name in INPUTS:
                source.append(fixed.input_bounds[name])
            elif name.startswith("eps:"):
                source.append(fixed.node(name[4:]).error_bound)
            else:
                source.append(fixed.node(name[6:]).range_bound)
        bounds.append(np.array(source))
    steps = 600
    for before, after in [(1, 3), (3, 1), (0, 2), (2, 0)]:
        model_a, model_b = models[before], models[after]
        x = np.zeros(model_a.a.shape[0])
        limit_a = np.array([banks[before].fixed.node(n).range_bound for n in model_a.nodes])
        for _ in range(steps):
            s = rng.choice((-1.0, 1.0), size=len(bounds[before])) * bounds[before]
            out = model_a.c @ x + model_a.d @ s
            assert np.all(np.abs(out) <= limit_a)
            x = model_a.a @ x + model_a.b @ s
        limit_b = np.array([banks[after].node_bound(n) for n in model_b.nodes])
        for _ in range(steps):
            s = rng.choice((-1.0, 1.0), size=len(bounds[after])) * bounds[after]
            out = model_b.c @ x + model_b.d @ s
            assert np.all(np.abs(out) <= limit_b)
            x = model_b.a @ x + model_b.b @ s


def _cli(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: Any, *args: str
) -> tuple[int, str]:
    path = tmp_path / "design.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    code = main(
        [*args, str(path)]
        if args[0] != "build"
        else [*args, str(path), "-o", str(tmp_path / "out")]
    )
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("banks", "message"),
    [
        (
            [{"name": "x", "tracking": {"notches": []}}],
            "banks[0].tracking.notches: bank 'x' changes the number of notches (0, the nominal's",
        ),
        (
            [{"name": "x", "tracking": {"lowpass_hz": None}}],
            "banks[0].tracking.lowpass_hz: bank 'x' changes the low-pass",
        ),
        (
            [{"name": "x", "damping": {"taming_l": 3.0}}],
            "banks[0].damping.taming_l: bank 'x' changes the taming low-pass",
        ),
        (
            [{"name": "x", "tracking": {"wi_hz": 0.0}}],
            "banks[0].tracking.wi_hz: bank 'x' changes the integrator",
        ),
        (
            [{"name": "a", "damping": {"n": 6.0}}, {"name": "a", "damping": {"n": 4.0}}],
            "banks[1].name: must be unique among the banks, not 'a' again",
        ),
        ([{"name": "a", "damping": {"nn": 6.0}}], "banks[0].damping.nn: unknown key 'nn'"),
        ([{"name": "nominal", "damping": {"n": 6.0}}], "banks[0].name: must not be 'nominal'"),
        ([{"name": "a", "damping": {"n": 0.01}}], "banks[0].damping.n: puts the NRC corner at"),
        (
            [{"name": f"b{i}", "damping": {"n": 6.0}} for i in range(9)],
            "banks: must have at most 8 banks",
        ),
    ],
)
def test_bad_banks_are_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], banks: Any, message: str
) -> None:
    code, err = _cli(tmp_path, capsys, _data(banks), "analyze")
    assert code == 2
    assert err.count("\n") == 1 and message in err, err


def test_a_bank_gain_replaces_the_other_form() -> None:
    design = design_from(_data([{"name": "g", "damping": {"gamma": 0.9}}]))
    resolved = design.banks[0].resolve(design)
    assert resolved.damping.k is None and resolved.gamma == 0.9
    assert resolved.tracking == design.tracking and resolved.banks == ()


def test_a_design_with_banks_builds(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = _data(N_BANKS[:1]) | {"targets": ["c"]}  # the HDL: tests/test_verify.py
    code, _ = _cli(tmp_path, capsys, data, "build")
    assert code == 0
    report = json.loads((tmp_path / "out" / "p621_nrc" / "report" / "report.json").read_text())
    assert report["banks"]["count"] == 2
    assert [b["name"] for b in report["banks"]["banks"]] == ["nominal", "n4"]
    assert report["banks"]["dwell_samples"] >= 1
    # the build's design.yaml is the design (verify rebuilds the banks from it) and every
    # target of the build is bit-exact on its vectors
    build = tmp_path / "out" / "p621_nrc"
    assert load_design(build / "design.yaml") == design_from(data)
    assert main(["verify", str(build)]) == 0


def test_a_bank_with_an_unstable_dual_loop_is_not_built(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _data([{"name": "hot", "tracking": {"kp": 3.0}}]) | {"targets": ["c"]}
    code, err = _cli(tmp_path, capsys, data, "build")
    assert code == 2 and err.count("\n") == 1, err
    assert "banks[0] ('hot'): " in err and "dual loop" in err and "unstable" in err
    assert not (tmp_path / "out").exists()
    # analyze reports it (the bank's row), without refusing
    code, err = _cli(tmp_path, capsys, data, "analyze")
    assert code == 0


def test_the_reported_bounds_are_the_built_ones(n_banks: BankSet) -> None:
    """report.json's per-bank bound after a switch and state box are what the build's
    datapath holds (the dwell's invariant box, not the single switch's)."""
    assert n_banks.state_box == n_banks.fixed.bank_state_box
    for bank in n_banks.banks:
        built = n_banks.fixed.bank(bank.index)
        for node in built.nodes:
            assert bank.node_bound(node.name) == pytest.approx(node.range_bound, rel=1e-12)
            assert node.range_bound <= float(node.fmt.max_value) or node.name == "command"
