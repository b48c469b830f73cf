"""Coefficient banks as the user sees them (issue 17): the switching transient against a
hand loop (the bit-true stepper and the ZOH plant, step by step), its figures against
their definitions, the round trips' worst-phase switch instants against single-switch
runs, the report's bank tables against BankSet.to_dict(), the LabVIEW constants against
every bank's codes, the dwell in `nrcgen analyze`."""

from __future__ import annotations

import csv
import html
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from nrcgen._json import round_floats
from nrcgen.build import build_files
from nrcgen.cli import main
from nrcgen.codegen import computation_delay_s, render
from nrcgen.design.schema import Design
from nrcgen.errors import NrcgenError
from nrcgen.fixed.banks import BankSet, analyze_banks, fixed_design, quantize_banks
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.report import numbers
from nrcgen.sim import closedloop
from nrcgen.sim.engine import BitTrueStepper
from nrcgen.sim.plant import ZohPlant, plant_rows
from nrcgen.sim.switching import (
    SwitchingTransient,
    bank_round_trips,
    segment_samples,
    switching_transient,
)
from tests.conftest import design_from, example_dict
from tests.test_numbers import NUMBER, far_from_report

BANKS = [{"name": "soft", "tracking": {"kp": 0.5}}, {"name": "n4", "damping": {"n": 4.0}}]


def _data() -> dict[str, Any]:
    return example_dict("textbook_nrc") | {"name": "textbook_banks", "banks": BANKS}


@pytest.fixture(scope="module")
def design() -> Design:
    """The paper's one-mode case with a softer tracker (kp) and another NRC corner (n)."""
    return design_from(_data())


@pytest.fixture(scope="module")
def fixed(design: Design) -> FixedDesign:
    return quantize_banks(design)


@pytest.fixture(scope="module")
def bank_set(design: Design) -> BankSet:
    return analyze_banks(design, computation_delay_s)


@pytest.fixture(scope="module")
def built(design: Design) -> dict[str, str]:
    return build_files(design)


def _sine(fixed: FixedDesign, samples: int, frequency_hz: float) -> np.ndarray:
    ts = fixed.design.sample_time_s
    amplitude = closedloop.default_amplitude(fixed)
    return amplitude * np.sin(2.0 * math.pi * frequency_hz * np.arange(samples) * ts)


def _hand_loop(
    fixed: FixedDesign, reference: np.ndarray, switches: list[tuple[int, int]]
) -> tuple[np.ndarray, np.ndarray]:
    """(command codes, positions): the stepper and the plant one sample at a time, the ADC
    and the reference coded here (nearest, ties to even, saturated), the DAC word held."""
    stepper = BitTrueStepper(fixed)
    plant = ZohPlant(plant_rows(fixed.design))
    ref_fmt, meas_fmt = fixed.input_formats["reference"], fixed.input_formats["measured"]
    lsb = float(fixed.command_format.lsb)
    at = dict(switches)
    codes, positions = [], []
    for k, value in enumerate(reference):
        if k in at:
            stepper.select(at[k])
        y = plant.position()
        positions.append(y)
        measured = min(max(round(y * 2.0**meas_fmt.frac), meas_fmt.raw_min), meas_fmt.raw_max)
        r = min(max(round(float(value) * 2.0**ref_fmt.frac), ref_fmt.raw_min), ref_fmt.raw_max)
        u = stepper.step(r, measured)
        codes.append(u)
        plant.advance(u * lsb)
    return np.array(codes, dtype=np.int64), np.array(positions)


SWITCHES = [(250, 1), (420, 2), (600, 0)]


@pytest.fixture(scope="module")
def transient(fixed: FixedDesign) -> SwitchingTransient:
    return switching_transient(fixed, _sine(fixed, 700, 150.0), SWITCHES)


def test_a_switching_run_is_the_hand_loop(
    fixed: FixedDesign, transient: SwitchingTransient
) -> None:
    reference = _sine(fixed, 700, 150.0)
    codes, positions = _hand_loop(fixed, reference, SWITCHES)
    assert np.array_equal(transient.result.command_codes, codes)
    assert np.array_equal(transient.result.position, positions)
    assert transient.banks.tolist() == [0] * 250 + [1] * 170 + [2] * 180 + [0] * 100
    # before the first switch: the nominal's own run (the closed loop without banks)
    alone = closedloop.simulate_closed_loop(fixed, reference, implementation="reference")
    assert np.array_equal(codes[:250], alone.command_codes[:250])
    assert not np.array_equal(codes[250:420], alone.command_codes[250:420])
    # the state is carried: bank 1 from rest would not give these commands
    fresh, _ = _hand_loop(fixed, reference[:420], [(0, 1)])
    assert not np.array_equal(codes[250:420], fresh[250:420])
    # each switch's run without it: the hand loop with the earlier switches only
    for index, switch in enumerate(transient.switches):
        stay, _ = _hand_loop(fixed, reference[: switch.end], SWITCHES[:index])
        assert np.array_equal(transient.stay_codes[index], stay)
        assert np.array_equal(stay[: switch.sample], codes[: switch.sample])


def test_the_switch_figures_are_their_definitions(
    fixed: FixedDesign, transient: SwitchingTransient
) -> None:
    codes = [int(c) for c in transient.result.command_codes]
    ends = [s for s, _ in SWITCHES[1:]] + [700]
    previous = 0
    for index, switch in enumerate(transient.switches):
        stay = [int(c) for c in transient.stay_codes[index]]
        s, end = SWITCHES[index][0], ends[index]
        assert (switch.sample, switch.end) == (s, end)
        assert (switch.from_bank, switch.to_bank) == (previous, SWITCHES[index][1])
        previous = switch.to_bank
        assert switch.bump_lsb == codes[s] - stay[s]
        extra = [abs((codes[k] - codes[k - 1]) - (stay[k] - stay[k - 1])) for k in range(s, end)]
        assert switch.jump_lsb == max(extra)
        assert switch.jump_lsb >= abs(switch.bump_lsb)
        assert switch.slew_lsb == max(abs(codes[k] - codes[k - 1]) for k in range(s, end))
        assert switch.stay_slew_lsb == max(abs(stay[k] - stay[k - 1]) for k in range(s, end))
    assert transient.worst is max(transient.switches, key=lambda w: w.jump_lsb)
    change = transient.command_change_lsb
    assert not change[:250].any()
    assert change[300] == codes[300] - int(transient.stay_codes[0][300])


@pytest.mark.parametrize(
    ("switches", "message"),
    [
        ([(0, 1)], "switches must come in order"),
        ([(300, 1), (200, 2)], "switches must come in order"),
        ([(100, 3)], "bank 3 is not one of the design's 3 banks (0..2)"),
        ([(100, 1), (200, 1)], "the loop already runs bank 1"),
        ([(100, 0)], "the loop already runs bank 0"),
        ([(700, 1)], "before the end of the record (700 samples)"),
    ],
)
def test_bad_switches_are_refused(
    fixed: FixedDesign, switches: list[tuple[int, int]], message: str
) -> None:
    with pytest.raises(NrcgenError, match=re.escape(message)):
        switching_transient(fixed, np.zeros(700), switches)


def test_round_trips_switch_at_the_worst_phase(fixed: FixedDesign) -> None:
    trips = bank_round_trips(fixed)
    ts = fixed.design.sample_time_s
    f = closedloop.trace_frequencies(fixed)[0]
    assert trips.frequency_hz == f and trips.amplitude == closedloop.default_amplitude(fixed)
    period = math.ceil(1.0 / (f * ts))
    nominal = segment_samples(fixed, 0, f)
    assert [t.switches[0].to_bank for t in trips.round_trips] == [1, 2]
    for trip in trips.round_trips:
        first, back = trip.switches
        bank = first.to_bank
        assert nominal <= first.sample < nominal + period
        stay = first.sample + max(segment_samples(fixed, bank, f), fixed.bank_dwell_samples)
        assert stay <= back.sample < stay + period and back.to_bank == 0
        assert trip.banks.size == back.sample + nominal
        assert not trip.result.events  # no overflow, no saturation in any run
        # the chosen instant against a switch at other samples of the same period, each a
        # run of its own ending at the switch's sample
        for k in {nominal, nominal + period // 3, nominal + (2 * period) // 3, first.sample}:
            once = switching_transient(fixed, _sine(fixed, k + 1, f), [(k, bank)])
            bump = once.switches[0].bump_lsb
            assert abs(bump) <= abs(first.bump_lsb)
            if k == first.sample:
                assert bump == first.bump_lsb
    jumps = {t.switches[0].to_bank: max(s.jump_lsb for s in t.switches) for t in trips.round_trips}
    worst_bank = max(jumps, key=lambda b: jumps[b])
    dwell = trips.dwell_trip
    assert dwell.switches[0].to_bank == worst_bank
    assert dwell.switches[0].sample == trips.round_trips[worst_bank - 1].switches[0].sample
    assert dwell.switches[1].sample - dwell.switches[0].sample == fixed.bank_dwell_samples
    everything = [s for t in (*trips.round_trips, dwell) for s in t.switches]
    assert trips.worst[1].jump_lsb == max(s.jump_lsb for s in everything)


def _md_row(md: str, first: str) -> list[str]:
    rows = [line for line in md.splitlines() if line.startswith(f"| {first} |")]
    assert len(rows) == 1, (first, rows)
    return [cell.strip() for cell in rows[0].strip("|").split("|")]


def _html_row(page: str, table: str, first: str) -> list[str]:
    body = page.split(f'<table id="{table}">', 1)[1].split("</table>", 1)[0]
    for row in re.findall(r"<tr>(.*?)</tr>", body):
        cells = [html.unescape(c) for c in re.findall(r"<td>(.*?)</td>", row)]
        if cells and cells[0] == first:
            return cells
    raise AssertionError(f"{table}: no row {first!r}")


def test_the_report_shows_every_bank(bank_set: BankSet, built: dict[str, str]) -> None:
    expected: Any = round_floats(bank_set.to_dict())
    report = json.loads(built["report/report.json"])
    for key in ("count", "dwell_samples", "dwell_s", "formats", "coefficient_formats"):
        assert report["banks"][key] == expected[key]
    md, page = built["report/report.md"], built["report/report.html"]
    section = md.split("## Coefficient banks", 1)[1].split("\n## ", 1)[0]
    for bank in expected["banks"]:
        first = f"{bank['index']} {bank['name']}"
        figures = [
            numbers.gamma(bank["gamma_effective"]),
            "stable" if bank["inner_loop_stable"] else "UNSTABLE",
            "stable" if bank["dual_loop_stable"] else "UNSTABLE",
            numbers.db(bank["gain_margin_db"]),
            numbers.deg(bank["phase_margin_deg"]),
            numbers.hz(bank["bandwidth_3db_hz"]),
            numbers.lsb(bank["error_bound_command_lsb"]),
            numbers.lsb(bank["own_error_bound_command_lsb"]),
            f"{bank['worst_switch']['node']} {numbers.ratio(bank['worst_switch']['ratio'])}",
            "none declared" if not bank["requirements"]["checks"] else "all",
        ]
        for row in (_md_row(section, first), _html_row(page, "table-banks", first)):
            assert row[2:] == figures[:-1] + [row[-1]] and row[-1].startswith(figures[-1])
            changes = {
                f"{section}.{key}"
                for section in ("damping", "tracking")
                for key, value in bank[section].items()
                if value != expected["banks"][0][section][key]
            }
            assert set(re.findall(r"(?:damping|tracking)\.\w+", row[1])) == changes
    nominal = bank_set.banks[0].own
    for name, fmt in bank_set.formats.items():
        own = nominal.node(name).fmt
        cells = [str(fmt.word), str(fmt.integer), str(bank_set.accumulator_bits[name])]
        cells += [str(own.word), str(own.integer)]
        assert _md_row(section, name)[1:] == cells
        assert _html_row(page, "table-bank-formats", name)[1:] == cells
    schedule = [n.name for n in nominal.nodes]  # one order in both texts
    table = page.split('<table id="table-bank-formats">', 1)[1].split("</table>", 1)[0]
    assert re.findall(r"<tr><td>(\w+)</td>", table) == schedule
    lines = [line for line in section.splitlines() if line.startswith("| ")]
    assert [x.split(" | ")[0][2:] for x in lines if x.split(" | ")[0][2:] in schedule] == schedule
    dwell = f"{expected['dwell_samples']} samples ({numbers.seconds(expected['dwell_s'])} s)"
    assert dwell in md and dwell in page
    worst = report["banks"]["switching"]["worst"]
    jump = f"{worst['jump_lsb']} LSB ({numbers.figure(worst['jump'])} command units)"
    assert f"Worst command jump: {jump}" in md
    assert f"Worst command jump: <b>{jump}" in page
    assert 'id="fig-bank_switching"' in page and "worst command jump" in page
    texts = [line for line in section.splitlines()[1:] if not line.startswith("| bank |")]
    headers = [i for i, line in enumerate(texts) if line.startswith("|---")]
    texts = [line for i, line in enumerate(texts) if i + 1 not in headers]
    assert sum(len(NUMBER.findall(t)) for t in texts) > 60
    assert not far_from_report(texts, report)


def _constants(text: str) -> list[dict[str, str]]:
    lines = [line for line in text.splitlines() if not line.startswith("#")]
    return list(csv.DictReader(lines))


def test_labview_constants_list_every_banks_codes(
    fixed: FixedDesign, built: dict[str, str], design: Design
) -> None:
    text = built["labview/textbook_banks_constants.csv"]
    rows = _constants(text)
    names = fixed.bank_names
    assert names == ("nominal", "soft", "n4")
    for index, name in enumerate(names):
        bank = fixed.bank(index)
        mine = [r for r in rows if r["bank"] == str(index)]
        assert {r["bank_name"] for r in mine} == {name}
        coefficients = {r["name"]: r for r in mine if r["kind"] == "coefficient"}
        assert {n: int(r["raw"]) for n, r in coefficients.items()} == {
            c.name: c.raw for c in bank.coefficients.values()
        }
        for c in bank.coefficients.values():
            row = coefficients[c.name]
            assert (int(row["word_length"]), int(row["integer_word_length"])) == (
                c.fmt.word,
                c.fmt.integer,
            )
            assert float(row["value"]) == c.quantized
        clamps = {r["name"]: int(r["raw"]) for r in mine if r["kind"] == "clamp"}
        assert clamps == {n.name: n.clamp_raw for n in bank.nodes if n.clamp_raw is not None}
    nodes = [r for r in rows if r["kind"] == "node"]
    assert [r["name"] for r in nodes] == [n.name for n in fixed.nodes]
    assert all(r["bank"] == "" for r in nodes)
    differ = sorted(
        c
        for c in fixed.coefficients
        if len({fixed.bank(b).coefficients[c].raw for b in range(3)}) > 1
    )
    line = next(x for x in text.splitlines() if x.startswith("# Differ between banks:"))
    assert sorted(line.removeprefix("# Differ between banks: ").rstrip(".").split(", ")) == differ
    assert f"at least {fixed.bank_dwell_samples} samples apart" in text
    # without banks: the columns of old, no bank in them (generated/ holds the bytes:
    # tests/test_build.py)
    plain = render(fixed_design(design.model_copy(update={"banks": ()})))
    lines = plain["labview/textbook_banks_constants.csv"].splitlines()
    header = [x for x in lines if not x.startswith("#")]
    assert header[0] == "kind,name,signed,word_length,integer_word_length,raw,value,design_value"
    assert all(len(x.split(",")) == 8 for x in header)
    assert not any("Coefficient banks" in x for x in lines)


def test_analyze_prints_the_dwell(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], fixed: FixedDesign
) -> None:
    path = tmp_path / "design.yaml"
    path.write_text(yaml.safe_dump(_data(), sort_keys=False))
    assert main(["analyze", str(path)]) == 0
    out = capsys.readouterr().out
    seconds = numbers.seconds(fixed.bank_dwell_samples * fixed.design.sample_time_s)
    assert (
        f"dwell: switches at least {fixed.bank_dwell_samples} samples ({seconds} s) apart "
        "are covered by the range proof" in out
    )
