"""design.yaml validation: every refusal pinned by its one-line message."""

from __future__ import annotations

import copy
import os
import re
from collections.abc import Callable
from typing import Any

import pytest
import yaml

from nrcgen.design import load_design, parse_design
from nrcgen.errors import DesignError
from tests.conftest import EXAMPLES, example_dict

Mutation = Callable[[dict[str, Any]], None]


def _set(path: str, value: Any) -> Mutation:
    def mutate(data: dict[str, Any]) -> None:
        node: Any = data
        keys = path.split(".")
        for key in keys[:-1]:
            node = node[int(key)] if key.isdigit() else node.setdefault(key, {})
        last = keys[-1]
        if last.isdigit():
            node[int(last)] = value
        else:
            node[last] = value

    return mutate


def _delete(path: str) -> Mutation:
    def mutate(data: dict[str, Any]) -> None:
        node: Any = data
        keys = path.split(".")
        for key in keys[:-1]:
            node = node[int(key)] if key.isdigit() else node[key]
        del node[keys[-1]]

    return mutate


def _both(*mutations: Mutation) -> Mutation:
    def mutate(data: dict[str, Any]) -> None:
        for m in mutations:
            m(data)

    return mutate


CASES: list[tuple[str, Mutation, str]] = [
    (
        "unknown key",
        _set("plant.mdoes", 1),
        r"plant\.mdoes: unknown key 'mdoes'; valid keys: actuator_hz, delay_s, fit, frf, gain, modes",
    ),
    (
        "unknown top key",
        _set("sampletime", 1),
        r"sampletime: unknown key 'sampletime'; valid keys: accept, ",
    ),
    (
        "unknown key in list item",
        _set("plant.modes.1.wieght", 1),
        r"plant\.modes\[1\]\.wieght: unknown key 'wieght'; valid keys: freq_hz, weight, zeta",
    ),
    ("missing", _delete("plant.gain"), r"plant\.gain: missing required key"),
    ("string for number", _set("plant.gain", "0.5"), r"plant\.gain: must be a number, not '0\.5'"),
    ("bool for number", _set("tracking.kp", True), r"tracking\.kp: must be a number, not True"),
    (
        "float for int",
        _set("fixed_point.command.word", 16.0),
        r"fixed_point\.command\.word: must be an integer, not 16\.0",
    ),
    ("nan", _set("tracking.kp", float("nan")), r"tracking\.kp: must be a finite number, not nan"),
    (
        "inf",
        _set("plant.delay_s", float("inf")),
        r"plant\.delay_s: must be a finite number, not inf",
    ),
    (
        "zero frequency",
        _set("plant.modes.0.freq_hz", 0.0),
        r"plant\.modes\[0\]\.freq_hz: must be > 0, not 0\.0",
    ),
    (
        "negative frequency",
        _set("tracking.notches.1.freq_hz", -2600.0),
        r"tracking\.notches\[1\]\.freq_hz: must be > 0, not -2600\.0",
    ),
    ("zero sample time", _set("sample_time_s", 0.0), r"sample_time_s: must be > 0, not 0\.0"),
    (
        "negative sample time",
        _set("sample_time_s", -3e-5),
        r"sample_time_s: must be > 0, not -3e-05",
    ),
    (
        "zeta zero",
        _set("plant.modes.0.zeta", 0.0),
        r"plant\.modes\[0\]\.zeta: must be in \(0, 1\), not 0\.0",
    ),
    (
        "zeta one",
        _set("plant.modes.2.zeta", 1.0),
        r"plant\.modes\[2\]\.zeta: must be in \(0, 1\), not 1\.0",
    ),
    ("negative delay", _set("plant.delay_s", -1e-6), r"plant\.delay_s: must be >= 0, not -1e-06"),
    (
        "mode at nyquist",
        _set("plant.modes.3.freq_hz", 16666.666666666668),
        r"plant\.modes\[3\]\.freq_hz: must be below Nyquist "
        r"\(16666\.7 Hz for sample_time_s 3e-05\), "
        r"not 16666\.7 Hz",
    ),
    (
        "notch above nyquist",
        _set("tracking.notches.0.freq_hz", 20000.0),
        r"tracking\.notches\[0\]\.freq_hz: must be below Nyquist .*not 20000 Hz",
    ),
    (
        "lowpass above nyquist",
        _set("tracking.lowpass_hz", 17000.0),
        r"tracking\.lowpass_hz: must be below Nyquist",
    ),
    (
        "nrc corner above nyquist",
        _set("damping.n", 23.0),
        r"damping\.n: puts a corner at 16997 Hz, which must be below Nyquist",
    ),
    (
        "taming corner above nyquist",
        _set("damping.taming_l", 30.0),
        r"damping\.taming_l: puts a corner at 22170 Hz, which must be below Nyquist",
    ),
    (
        "prewarp above nyquist",
        _set("discretization.prewarp_hz", 16666.67),
        r"discretization\.prewarp_hz: must be below Nyquist",
    ),
    (
        "actuator above nyquist",
        _set("plant.actuator_hz", 40000.0),
        r"plant\.actuator_hz: must be below Nyquist",
    ),
    (
        "k and gamma",
        _set("damping.gamma", 0.999),
        r"damping: give exactly one of k and gamma, not both",
    ),
    (
        "neither k nor gamma",
        _delete("damping.k"),
        r"damping: give exactly one of k and gamma, not neither",
    ),
    (
        "gamma above one",
        _both(_delete("damping.k"), _set("damping.gamma", 1.05)),
        r"damping\.gamma: gamma = k\*\|G\(0\)\| must be <= 1 \(above 1 the inner loop is unstable; "
        r"set accept\.unstable_inner_loop: true to accept it\), not 1\.05",
    ),
    (
        "k above one over g",
        _set("damping.k", 2.0),
        r"damping\.k: gamma = k\*\|G\(0\)\| must be <= 1 .*not 1\.0472",
    ),
    ("negative k", _set("damping.k", -1.9), r"damping\.k: must be > 0, not -1\.9"),
    (
        "bad name",
        _set("name", "P621 nrc"),
        r"name: must match \[a-z\]\[a-z0-9_\]\{0,31\}, not 'P621 nrc'",
    ),
    ("code in name", _set("name", 'x; system("rm")'), r"name: must match .*, not 'x; system"),
    ("comment in name", _set("name", "a*/b"), r"name: must match"),
    ("long name", _set("name", "a" * 33), r"name: must match"),
    ("unicode look-alike", _set("name", "p621_nrс"), r"name: must match"),
    (
        "c keyword",
        _set("name", "volatile"),
        r"name: must not be a C or VHDL reserved word, not 'volatile'",
    ),
    (
        "vhdl keyword",
        _set("name", "signal"),
        r"name: must not be a C or VHDL reserved word, not 'signal'",
    ),
    (
        "vhdl library name",
        _set("name", "numeric_std"),
        r"name: must not be a C or VHDL reserved word",
    ),
    ("double underscore", _set("name", "a__b"), r"name: must not contain '__' or end with '_'"),
    ("trailing underscore", _set("name", "ab_"), r"name: must not contain '__' or end with '_'"),
    ("name not a string", _set("name", 12), r"name: must be a string, not 12"),
    (
        "word 1",
        _set("fixed_point.command.word", 1),
        r"fixed_point\.command\.word: must be in 2\.\.64, not 1",
    ),
    (
        "word 0",
        _set("fixed_point.measured.word", 0),
        r"fixed_point\.measured\.word: must be in 2\.\.64, not 0",
    ),
    (
        "word 65",
        _set("fixed_point.reference.word", 65),
        r"fixed_point\.reference\.word: must be in 2\.\.64, not 65",
    ),
    (
        "word 1000",
        _set("fixed_point.coefficients.word", 1000),
        r"fixed_point\.coefficients\.word: must be in 2\.\.64, not 1000",
    ),
    (
        "max word 65",
        _set("fixed_point.signals.max_word", 65),
        r"fixed_point\.signals\.max_word: must be in 2\.\.64, not 65",
    ),
    (
        "integer above word",
        _set("fixed_point.command", {"signed": True, "word": 16, "integer": 17}),
        r"fixed_point\.command\.integer: must be at most word \(16\), not 17",
    ),
    (
        "bad rounding",
        _set("fixed_point.rounding", "nearest"),
        r"fixed_point\.rounding: must be one of 'truncate', 'round-half-up' or 'round-half-even', "
        r"not 'nearest'",
    ),
    (
        "bad overflow",
        _set("fixed_point.overflow", "clip"),
        r"fixed_point\.overflow: must be one of 'saturate' or 'wrap', not 'clip'",
    ),
    (
        "overflow as bytes (!!binary)",
        _set("fixed_point.overflow", b"wrap"),
        r"fixed_point\.overflow: must be one of 'saturate' or 'wrap', not b'wrap'$",
    ),
    (
        "rounding not a string",
        _set("fixed_point.rounding", 1),
        r"fixed_point\.rounding: must be one of 'truncate', 'round-half-up' or 'round-half-even', "
        r"not 1$",
    ),
    (
        "bad method",
        _set("discretization.method", "euler"),
        r"discretization\.method: must be one of 'tustin', 'zoh' or 'matched', not 'euler'",
    ),
    (
        "prewarp with zoh",
        _both(_set("discretization.method", "zoh"), _set("discretization.prewarp_hz", 1000.0)),
        r"discretization\.prewarp_hz: must be null unless method is 'tustin', "
        r"not 1000\.0 with 'zoh'",
    ),
    (
        "empty targets",
        _set("targets", []),
        r"targets: must name at least one of 'c', 'vhdl', 'verilog', not \[\]",
    ),
    (
        "bad target",
        _set("targets", ["c", "asic"]),
        r"targets\[1\]: must be one of 'c', 'vhdl' or 'verilog', not 'asic'",
    ),
    ("repeated target", _set("targets", ["c", "c"]), r"targets: must not repeat a target"),
    (
        "two clocks",
        _set("hardware.clock_hz", 5.0e7),
        r"hardware\.clock_hz: 5e\+07 differs from vhdl\.clock_hz 4e\+07 \(give the clock once",
    ),
    (
        "bad architecture",
        _set("hardware.architecture", "pipelined"),
        r"hardware\.architecture: must be one of 'shared-mac' or 'node-per-cycle', not 'pipelined'",
    ),
    ("hardware clock tiny", _set("hardware.clock_hz", 10.0), r"hardware\.clock_hz: must be in"),
    ("modes empty", _set("plant.modes", []), r"plant\.modes: "),
    ("modes not a list", _set("plant.modes", {"freq_hz": 739.0}), r"plant\.modes: must be a list"),
    ("plant not a mapping", _set("plant", 3), r"plant: must be a mapping, not 3"),
    (
        "zero weight",
        _set("plant.modes.1.weight", 0.0),
        r"plant\.modes\[1\]\.weight: must be nonzero \(omit the mode instead\), not 0\.0",
    ),
    (
        "weights sum",
        _set("plant.modes.0.weight", -0.2),
        r"plant\.modes: the weights must sum to > 0",
    ),
    (
        "negative wi",
        _set("tracking.wi_hz", -1.0),
        r"tracking\.wi_hz: must be >= 0 \(0: no integrator\)",
    ),
    (
        "budget zero",
        _set("fixed_point.error_budget_lsb", 0.0),
        r"fixed_point\.error_budget_lsb: must be > 0",
    ),
    ("clock zero", _set("vhdl.clock_hz", 0.0), r"vhdl\.clock_hz: must be > 0"),
    (
        "input bound above full scale",
        _set("fixed_point.input_bounds", {"measured": 9.0}),
        r"fixed_point\.input_bounds\.measured: must be at most the measured format's full scale "
        r"\(8\), not 9\.0",
    ),
    (
        "pade order",
        _set("analysis", {"pade_order": 11}),
        r"analysis\.pade_order: must be in 1\.\.10",
    ),
    (
        "load eta",
        _set("analysis", {"load_eta": [0.5, 1.5]}),
        r"analysis\.load_eta: every value must be in \(0, 1\], not 1\.5",
    ),
]


@pytest.mark.parametrize(
    ("mutation", "expected"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_refusal_message(mutation: Mutation, expected: str) -> None:
    data = copy.deepcopy(example_dict())
    mutation(data)
    text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    with pytest.raises(DesignError) as info:
        parse_design(text, "bad.yaml")
    message = str(info.value)
    assert "\n" not in message
    assert re.match(r"bad\.yaml: " + expected, message), message


def test_rounding_and_overflow_are_the_arithmetic_enums() -> None:
    """The file's strings become the members the arithmetic computes with (one enum each,
    in the design and in FixedDesign); a member prints and serializes as its string."""
    from nrcgen.controller.sections import discretize
    from nrcgen.fixed.arithmetic import Overflow, Rounding
    from nrcgen.fixed.quantize import quantize

    data = example_dict("textbook_nrc")
    # truncation takes 1 LSB of the budget at the command: 2 leave the inner nodes theirs
    data.setdefault("fixed_point", {}).update(
        rounding="truncate", overflow="wrap", error_budget_lsb=2.0
    )
    design = parse_design(yaml.safe_dump(data), "modes.yaml")
    fp = design.fixed_point
    assert fp.rounding is Rounding.TRUNCATE and fp.overflow is Overflow.WRAP
    assert (str(fp.rounding), f"{fp.overflow}", f"[{fp.overflow:>6}]") == (
        "truncate",
        "wrap",
        "[  wrap]",
    )
    dumped = design.model_dump(mode="json")["fixed_point"]  # the design hash, design.yaml
    assert (dumped["rounding"], dumped["overflow"]) == ("truncate", "wrap")
    fixed = quantize(discretize(design))
    assert fixed.rounding is Rounding.TRUNCATE and fixed.overflow is Overflow.WRAP
    assert (fixed.to_dict()["rounding"], fixed.to_dict()["overflow"]) == ("truncate", "wrap")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", r"bad\.yaml: the file is empty"),
        ("# only a comment\n", r"bad\.yaml: the file is empty"),
        ("name: [1, 2\n", r"bad\.yaml: line 2, column 1: YAML syntax error: expected ',' or ']'"),
        ("name: a\n  bad: indent\n", r"bad\.yaml: line 2, column 6: YAML syntax error: "),
        (
            "name: a\nname: b\n",
            r"bad\.yaml: line 2, column 1: YAML syntax error: duplicate key 'name'",
        ),
        ("- 1\n- 2\n", r"bad\.yaml: must be a YAML mapping of design keys, not list"),
        ("just text\n", r"bad\.yaml: must be a YAML mapping of design keys, not str"),
        ("1: a\n", r"bad\.yaml: keys must be strings, not 1"),
        (
            "x: !!python/object/apply:os.system ['true']\n",
            r"bad\.yaml: line 1, column 4: YAML syntax error: could not determine a constructor",
        ),
    ],
)
def test_unparsable_text(text: str, expected: str) -> None:
    with pytest.raises(DesignError, match="^" + expected):
        parse_design(text, "bad.yaml")


def test_alias_bomb_is_refused_fast() -> None:
    """The classic billion laughs: 9 levels of 10 aliases under a key the schema knows."""
    lines = ["name: lol", "x: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for prev, cur in zip("abcdefgh", "bcdefghi", strict=True):
        lines.append(f"{cur}: &{cur} [" + ", ".join([f"*{prev}"] * 10) + "]")
    lines.append("plant: {modes: *i}")
    with pytest.raises(DesignError, match=r"^bad\.yaml: line \d+: .*more than 50 YAML aliases"):
        parse_design("\n".join(lines) + "\n", "bad.yaml")


def test_files_that_cannot_be_read(tmp_path: Any) -> None:
    with pytest.raises(
        DesignError, match=r"missing\.yaml: cannot read: No such file or directory$"
    ):
        load_design(tmp_path / "missing.yaml")
    with pytest.raises(DesignError, match=r": cannot read: is a directory$"):
        load_design(tmp_path)
    junk = tmp_path / "junk.yaml"
    junk.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(DesignError, match=r"junk\.yaml: not UTF-8 text \(byte 0x89 at offset 0\)$"):
        load_design(junk)


def test_yaml12_floats_and_the_schema_values() -> None:
    design = parse_design((EXAMPLES[0].parent / "p621_nrc.yaml").read_text(), "p621_nrc.yaml")
    assert design.vhdl.clock_hz == 40.0e6
    assert design.sample_time_s == 30.0e-6
    assert design.gamma == pytest.approx(1.9095 * 0.5236, rel=1e-15)
    assert design.k == 1.9095
    assert design.omega_a_rad_s == pytest.approx(8 * 2 * 3.141592653589793 * 739.0)
    assert design.plant.modes[0].weight == 1.0  # the default


def test_gamma_one_is_accepted_and_k_derived() -> None:
    data = example_dict()
    del data["damping"]["k"]
    data["damping"]["gamma"] = 1.0
    design = parse_design(yaml.safe_dump(data), "g1.yaml")
    assert design.gamma_is_one
    assert design.k == pytest.approx(1.0 / 0.5236, rel=1e-15)


def test_gamma_above_one_accepted_explicitly() -> None:
    data = example_dict()
    data["damping"]["k"] = 2.0
    data["accept"] = {"unstable_inner_loop": True}
    design = parse_design(yaml.safe_dump(data), "g.yaml")
    assert design.gamma == pytest.approx(1.0472)


def test_design_is_immutable(p621: Any) -> None:
    with pytest.raises(Exception, match="frozen"):
        p621.plant.gain = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_examples_validate(path: Any) -> None:
    design = load_design(path)
    assert design.name == path.stem


# ---------------------------------------------------------------------------------------
# Limits (docs/design-file.md, "Limits"): beyond each, one line naming the field; at each,
# the design is accepted.

_MODES = [{"freq_hz": 739.0 * 1.05**i, "zeta": 0.01, "weight": 0.01} for i in range(33)]
_NOTCHES = [{"freq_hz": 1000.0 + 100.0 * i, "q_num": 1.1, "q_den": 1.0} for i in range(17)]

LIMIT_CASES: list[tuple[str, Mutation, str]] = [
    *(
        (
            f"unsigned {key}",
            _set(f"fixed_point.{key}", {"signed": False, "word": 16, "integer": 4}),
            rf"fixed_point\.{key}\.signed: must be true \(the generated ports and arithmetic "
            r"are two's complement; for an offset-binary ADC or DAC, convert outside the "
            r"controller core by inverting the MSB\), not False$",
        )
        for key in ("reference", "measured", "command")
    ),
    (
        "sample time too short",
        _set("sample_time_s", 1e-8),
        r"sample_time_s: must be in \[1e-06, 1\], not 1e-08$",
    ),
    (
        "sample time subnormal",
        _set("sample_time_s", 5e-324),
        r"sample_time_s: must be in \[1e-06, 1\], not 5e-324$",
    ),
    ("sample time too long", _set("sample_time_s", 2.0), r"sample_time_s: must be in \[1e-06, 1\]"),
    (
        "delay of a second",
        _set("plant.delay_s", 1.0),
        r"plant\.delay_s: must be at most 0\.00738 s \(246 samples of sample_time_s 3e-05: the "
        r"sampled plant has a state per sample, at most 256 states\), not 1 s \(3\.333e\+04 "
        r"samples\)$",
    ),
    (
        "mode frequency tiny",
        _set("plant.modes.1.freq_hz", 1e-300),
        r"plant\.modes\[1\]\.freq_hz: must be at least 1e-06 x Nyquist \(0\.0166667 Hz for "
        r"sample_time_s 3e-05\), not 1e-300 Hz$",
    ),
    (
        "first mode tiny",
        _set("plant.modes.0.freq_hz", 1e-300),
        r"plant\.modes\[0\]\.freq_hz: must be at least 1e-06 x Nyquist",
    ),
    (
        "NRC corner low",
        _set("damping.n", 1e-3),
        r"damping\.n: puts the NRC corner at 0\.739 Hz, which must be at least 0\.001 x "
        r"Nyquist \(16\.6667 Hz for sample_time_s 3e-05\), not 0\.739 Hz$",
    ),
    ("n tiny", _set("damping.n", 1e-300), r"damping\.n: must be in \[0\.001, 1000\], not 1e-300$"),
    (
        "k tiny",
        _set("damping.k", 1e-300),
        r"damping\.k: gamma = k\*\|G\(0\)\| must be at least 1e-06",
    ),
    (
        "gamma huge, accepted unstable",
        _both(
            _delete("damping.k"),
            _set("damping.gamma", 1e300),
            _set("accept", {"unstable_inner_loop": True}),
        ),
        r"damping\.gamma: gamma = k\*\|G\(0\)\| must be at most 10 \(even with "
        r"accept\.unstable_inner_loop\), not 1e\+300$",
    ),
    (
        "kp huge",
        _set("tracking.kp", 1e300),
        r"tracking\.kp: must be in \[1e-06, 1e\+06\], not 1e\+300$",
    ),
    (
        "gain huge",
        _set("plant.gain", 1e7),
        r"plant\.gain: must be in \[1e-06, 1e\+06\], not 10000000\.0$",
    ),
    (
        "weight huge",
        _set("plant.modes.1.weight", -1e300),
        r"plant\.modes\[1\]\.weight: must be in \[1e-06, 1e\+06\] in magnitude, not -1e\+300$",
    ),
    (
        "weights cancel",
        _both(_set("plant.modes.0.weight", 0.1), _set("plant.modes.1.weight", -0.15199999)),
        r"plant\.modes: the weights must sum to at least 1e-06 of the sum of their magnitudes",
    ),
    (
        "notch q tiny",
        _set("tracking.notches.0.q_num", 1e-9),
        r"tracking\.notches\[0\]\.q_num: must be in \[0\.001, 1000\], not 1e-09$",
    ),
    (
        "notch q huge",
        _set("tracking.notches.1.q_den", 1e9),
        r"tracking\.notches\[1\]\.q_den: must be in \[0\.001, 1000\], not 1000000000\.0$",
    ),
    (
        "taming tiny",
        _set("damping.taming_l", 1e-9),
        r"damping\.taming_l: must be in \[0\.001, 1000\]",
    ),
    (
        "wi tiny",
        _set("tracking.wi_hz", 1e-300),
        r"tracking\.wi_hz: must be at least 1e-06 x Nyquist",
    ),
    (
        "lowpass tiny",
        _set("tracking.lowpass_hz", 1e-9),
        r"tracking\.lowpass_hz: must be at least 1e-06 x Nyquist",
    ),
    (
        "prewarp tiny",
        _set("discretization.prewarp_hz", 1e-9),
        r"discretization\.prewarp_hz: must be at least 1e-06 x Nyquist",
    ),
    (
        "300 modes",
        _set("plant.modes", [dict(m) for m in _MODES * 9]),
        r"plant\.modes: must have at most 32 modes, not 297$",
    ),
    ("33 modes", _set("plant.modes", _MODES), r"plant\.modes: must have at most 32 modes, not 33$"),
    (
        "600 notches",
        _set("tracking.notches", [dict(m) for m in _NOTCHES * 36]),
        r"tracking\.notches: must have at most 16 notches, not 612$",
    ),
    (
        "17 load cases",
        _set("analysis", {"load_eta": [0.5] * 17}),
        r"analysis\.load_eta: must have at most 16 values, not 17$",
    ),
    (
        "load eta tiny",
        _set("analysis", {"load_eta": [1e-300]}),
        r"analysis\.load_eta: every value must be in \[0\.1, 1\], not 1e-300$",
    ),
    (
        "21 sections",
        _set("discretization.sections", {f"s{i}": {"method": "zoh"} for i in range(21)}),
        r"discretization\.sections: must have at most 20 sections, not 21$",
    ),
    ("clock tiny", _set("vhdl.clock_hz", 1e-300), r"vhdl\.clock_hz: must be in \[1000, 1e\+10\]"),
    (
        "input bound below an LSB",
        _set("fixed_point.input_bounds", {"reference": 1e-300}),
        r"fixed_point\.input_bounds\.reference: must be at least one LSB of the reference "
        r"format \(1\.52588e-05\), not 1e-300$",
    ),
]


@pytest.mark.parametrize(
    ("mutation", "expected"), [c[1:] for c in LIMIT_CASES], ids=[c[0] for c in LIMIT_CASES]
)
def test_limit_refusal(mutation: Mutation, expected: str) -> None:
    test_refusal_message(mutation, expected)


AT_THE_LIMIT: list[tuple[str, Mutation]] = [
    ("32 modes", _set("plant.modes", [{"freq_hz": 739.0, "zeta": 0.01}, *_MODES[:31]])),
    ("16 notches", _set("tracking.notches", _NOTCHES[:16])),
    ("16 load cases", _set("analysis", {"load_eta": [0.1, *[1.0] * 15]})),
    ("246 samples of delay (256 states)", _set("plant.delay_s", 246 * 30e-6)),
    ("the paper's plant at 1 us (152 states)", _set("sample_time_s", 1e-6)),
    ("shortest sample time", _both(_set("sample_time_s", 1e-6), _set("plant.delay_s", 0.0))),
    (
        "longest sample time",
        _both(
            _set("sample_time_s", 1.0),
            _set("plant", {"gain": 0.5, "modes": [{"freq_hz": 0.05, "zeta": 0.01}]}),
            _set("damping.n", 3.0),
            _set("tracking", {"kp": 1.0, "wi_hz": 5e-7}),
        ),
    ),
    ("NRC corner at 1e-3 x Nyquist", _set("damping.n", 16.6666667 / 739.0 * 1.0000001)),
    (
        "ratios",
        _both(_set("tracking.notches.0.q_num", 1e-3), _set("tracking.notches.1.q_den", 1e3)),
    ),
    ("gains", _both(_set("tracking.kp", 1e6), _set("plant.modes.1.weight", 1e-6))),
    ("zeta 1e-300 (no floor: nothing overflows)", _set("plant.modes.0.zeta", 1e-300)),
    ("gamma", _both(_delete("damping.k"), _set("damping.gamma", 1e-6))),
    ("clock", _set("vhdl.clock_hz", 1e10)),
    ("input bound of an LSB", _set("fixed_point.input_bounds", {"measured": 2.0**-16})),
]


@pytest.mark.parametrize("mutation", [c[1] for c in AT_THE_LIMIT], ids=[c[0] for c in AT_THE_LIMIT])
def test_values_at_the_limits_are_accepted(mutation: Mutation) -> None:
    data = copy.deepcopy(example_dict())
    mutation(data)
    parse_design(yaml.safe_dump(data, sort_keys=False), "limit.yaml")


# ---------------------------------------------------------------------------------------
# YAML 1.2 scalars


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (
            "020",
            r"'020' is not a YAML 1\.2 number \(YAML 1\.1 reads it as 16\): write 20 without "
            r"the leading zero \(or 16 if octal was meant\), or quote it for text",
        ),
        (
            "0x10",
            r"'0x10' is not a YAML 1\.2 number \(YAML 1\.1 reads it as 16\): write 16 in decimal",
        ),
        (
            "0o20",
            r"'0o20' is not a YAML 1\.2 number \(YAML 1\.1 reads it as text\): write 16 in decimal",
        ),
        ("0b10000", r"'0b10000' is not a YAML 1\.2 number \(YAML 1\.1 reads it as 16\): write 16"),
        ("1_6", r"'1_6' is not a YAML 1\.2 number \(YAML 1\.1 reads it as 16\): write 16 \(no '_'"),
        (
            "1:20",
            r"'1:20' is not a YAML 1\.2 number \(YAML 1\.1 reads it as 80\): write 80 in decimal",
        ),
        ("016.0", None),  # a float: YAML 1.1 and 1.2 agree (16.0), refused as a float word
        ("+16", None),
    ],
)
def test_yaml11_integers_are_refused_with_how_to_write_them(
    value: str, expected: str | None
) -> None:
    text = (EXAMPLES[0].parent / "p621_nrc.yaml").read_text()
    text = text.replace(
        "command:   {signed: true, word: 16,", f"command:   {{signed: true, word: {value},"
    )
    assert f"word: {value}," in text
    if expected is None:
        try:
            design = parse_design(text, "bad.yaml")
        except DesignError as exc:
            assert str(exc) == "bad.yaml: fixed_point.command.word: must be an integer, not 16.0"
        else:
            assert design.fixed_point.command.word == 16
        return
    with pytest.raises(DesignError) as info:
        parse_design(text, "bad.yaml")
    assert re.fullmatch(
        r"bad\.yaml: fixed_point\.command\.word: " + expected + ".*", str(info.value)
    )


@pytest.mark.parametrize("word", ["yes", "No", "on", "OFF"])
def test_yaml11_booleans_are_refused(word: str) -> None:
    text = (
        EXAMPLES[0].parent / "p621_nrc.yaml"
    ).read_text() + f"accept: {{latency_overrun: {word}}}\n"
    value = "true" if word.lower() in ("yes", "on") else "false"
    with pytest.raises(DesignError) as info:
        parse_design(text, "bad.yaml")
    assert str(info.value) == (
        f"bad.yaml: accept.latency_overrun: '{word}' is not a YAML 1.2 boolean (YAML 1.1 reads "
        f"it as {value}): write {value}, or quote it for text"
    )
    quoted = text.replace(f"latency_overrun: {word}", f"latency_overrun: '{word}'")
    with pytest.raises(DesignError, match=r"must be true or false, not '"):
        parse_design(quoted, "bad.yaml")


def test_yaml12_numbers_and_booleans_are_read() -> None:
    text = (EXAMPLES[0].parent / "p621_nrc.yaml").read_text()
    text += "accept: {latency_overrun: True, unstable_inner_loop: false}\n"
    text = text.replace("error_budget_lsb: 1.0", "error_budget_lsb: +1.")
    design = parse_design(text, "ok.yaml")
    assert design.accept.latency_overrun is True
    assert design.accept.unstable_inner_loop is False
    assert design.fixed_point.error_budget_lsb == 1.0
    assert design.fixed_point.command.word == 16


def test_values_are_counted_while_parsing() -> None:
    """20,000 values after the design: refused at the 10,001st, not after composing all."""
    text = (EXAMPLES[0].parent / "p621_nrc.yaml").read_text()
    text += "x: [" + ", ".join(["0"] * 20_000) + "]\n"
    with pytest.raises(DesignError, match=r"^bad\.yaml: line \d+: more than 10000 YAML values"):
        parse_design(text, "bad.yaml")


def test_files_that_are_not_regular_or_too_large(tmp_path: Any) -> None:
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # nobody writes to it: reading would block forever
    with pytest.raises(
        DesignError, match=r"fifo\.yaml: cannot read: must be a regular file, not a FIFO$"
    ):
        load_design(fifo)
    with pytest.raises(
        DesignError,
        match=r"^/dev/zero: cannot read: must be a regular file, not a character device$",
    ):
        load_design("/dev/zero")
    big = tmp_path / "big.yaml"
    with big.open("wb") as stream:
        stream.truncate(70 << 20)  # sparse: 70 MiB of NUL bytes
    with pytest.raises(
        DesignError,
        match=r"big\.yaml: the file must be at most 1048576 bytes \(a design is a few "
        r"kilobytes\), not 73400320 bytes$",
    ):
        load_design(big)
    limit = tmp_path / "limit.yaml"
    text = (EXAMPLES[0].parent / "p621_nrc.yaml").read_text()
    limit.write_text(text + "#" * (1048576 - len(text.encode()) - 1) + "\n")
    assert load_design(limit).name == "p621_nrc"  # exactly at the limit: read
