"""The fast engine (the generated C through ctypes) against the reference engine, bit for bit."""

from __future__ import annotations

import itertools
import re
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import jinja2
import numpy as np
import pytest

from nrcgen import _cache as cache
from nrcgen import codegen
from nrcgen.controller.sections import discretize
from nrcgen.errors import NrcgenError, QuantizationError
from nrcgen.fixed.quantize import FixedDesign, quantize
from nrcgen.sim import closedloop, limitcycles, loops, native
from nrcgen.sim.engine import rounding_shifts, simulate_bittrue, simulate_float
from nrcgen.sim.plant import PlantRows
from nrcgen.verify import vectors
from tests.conftest import (
    EXAMPLES,
    design_from,
    example_dict,
    example_with,
    first_difference,
    require_tool,
)

GRID_SAMPLES = 1500


def _assert_same(got: Sequence[int] | np.ndarray, want: Sequence[int]) -> None:
    """Every sample equal; otherwise fail naming the first differing sample and both values."""
    got_list = [int(v) for v in got]
    assert len(got_list) == len(want), f"{len(got_list)} outputs for {len(want)} samples"
    for index, (g, w) in enumerate(zip(got_list, want, strict=True)):
        if g != w:
            pytest.fail(f"first mismatch at sample {index}: fast {g}, reference {w}")


def _check(fixed: FixedDesign, samples: int | None = None) -> None:
    reference, measured = vectors.stimulus(fixed, samples)
    want = simulate_bittrue(fixed, reference, measured).command
    _assert_same(native.simulate_fast(fixed, reference, measured), want)


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.mark.gcc
@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_examples_bit_identical_on_build_vectors(path: Path) -> None:
    require_tool("cc")
    _check(quantize(discretize(design_from(example_dict(path.stem)))))


GRID = list(
    itertools.product(
        ("truncate", "round-half-up", "round-half-even"),
        ("saturate", "wrap"),
        ("auto", "split", "df1"),
    )
)


@pytest.mark.gcc
@pytest.mark.parametrize(
    ("rounding", "overflow", "structure"), GRID, ids=["-".join(g) for g in GRID]
)
def test_grid_bit_identical(rounding: str, overflow: str, structure: str) -> None:
    require_tool("cc")
    data = example_with(rounding=rounding, overflow=overflow, nrc_structure=structure)
    data["accept"] = {"unstable_inner_loop": True}  # df1 may round gamma_eff above 1
    _check(quantize(discretize(design_from(data))), GRID_SAMPLES)


@pytest.mark.gcc
def test_wrap_overflow_is_bit_identical() -> None:
    """Narrow nodes under wrap: overflow actually happens and both engines wrap alike."""
    require_tool("cc")
    data = example_dict()
    data["fixed_point"].update({"overflow": "wrap"})
    data["fixed_point"]["command"] = {"signed": True, "word": 10, "integer": 1}
    fixed = quantize(discretize(design_from(data)))
    reference, measured = vectors.stimulus(fixed, GRID_SAMPLES)
    result = simulate_bittrue(fixed, reference, measured)
    assert result.overflows, "the stimulus should saturate the narrow command"
    _assert_same(native.simulate_fast(fixed, reference, measured), result.command)


@pytest.mark.gcc
def test_auto_equals_reference_and_falls_back_for_events() -> None:
    require_tool("cc")
    fixed = quantize(discretize(design_from(example_dict())))
    reference, measured = vectors.stimulus(fixed, GRID_SAMPLES)
    want = simulate_bittrue(fixed, reference, measured)
    auto = native.simulate(fixed, reference, measured)
    assert auto.implementation == "fast"
    _assert_same(auto.command, want.command)
    with_events = native.simulate(fixed, reference, measured, events=True)
    assert with_events.implementation == "fast"  # the observed loop kernel counts them
    assert with_events.overflows == want.overflows
    traced = native.simulate(fixed, np.array(reference), np.array(measured), trace=True)
    want_traced = simulate_bittrue(fixed, reference, measured, trace=True)
    assert traced.implementation == "fast" and traced.traces == want_traced.traces
    _assert_same(traced.command, want.command)
    oracle = native.simulate(fixed, reference, measured, implementation="reference", events=True)
    assert oracle.implementation == "reference" and oracle.overflows == want.overflows


@pytest.mark.gcc
def test_inputs_are_checked_like_the_reference() -> None:
    require_tool("cc")
    fixed = quantize(discretize(design_from(example_dict())))
    too_big = fixed.input_formats["reference"].raw_max + 1
    for engine in (simulate_bittrue, native.simulate_fast):
        with pytest.raises(ValueError, match="outside"):
            engine(fixed, [too_big], [0])
        with pytest.raises(ValueError, match="same length"):
            engine(fixed, [0, 0], [0])
    assert native.simulate_fast(fixed, [], []).size == 0


@pytest.mark.gcc
def test_cache_is_reused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    require_tool("cc")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(native, "_loaded", {})
    data = example_dict("textbook_nrc")
    data["name"] = "cache_probe"
    fixed = quantize(discretize(design_from(data)))
    before = native.compile_count
    native.simulate_fast(fixed, [1, 2], [0, 0])
    assert native.compile_count == before + 1
    (library,) = (tmp_path / "nrcgen-fast").glob("cache_probe-*.so")
    mtime = library.stat().st_mtime_ns
    native.simulate_fast(fixed, [1, 2], [0, 0])  # in-process hit
    native._loaded.clear()
    native.simulate_fast(fixed, [1, 2], [0, 0])  # on-disk hit
    assert native.compile_count == before + 1
    assert library.stat().st_mtime_ns == mtime


# ---------------------------------------------------------------------------------------
# Loop kernels: the generated controller observed per node, the plant and the float engine


def _narrow_wrap_design() -> FixedDesign:
    """Wrap with a 10-bit command: saturation and wrap events actually happen."""
    data = example_dict()
    data["fixed_point"].update({"overflow": "wrap"})
    data["fixed_point"]["command"] = {"signed": True, "word": 10, "integer": 1}
    return quantize(discretize(design_from(data)))


def _assert_arrays_equal(name: str, got: np.ndarray, want: np.ndarray) -> None:
    problem = first_difference(name, got, want, ("fast", "reference"))
    if problem:
        pytest.fail(problem)


LOOP_REFERENCES = ("sine:800:2", "step:7.9", "chirp:10:1500:6")


@pytest.mark.gcc
@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
@pytest.mark.parametrize("engine", ["bittrue", "float"])
@pytest.mark.parametrize("spec", LOOP_REFERENCES)
def test_closed_loop_kernel_equals_reference(path: Path, engine: str, spec: str) -> None:
    """Every position (the same doubles), ADC code, command and event count, sample by sample."""
    require_tool("cc")
    fixed = quantize(discretize(design_from(example_dict(path.stem))))
    t = fixed.design.sample_time_s
    reference = closedloop.reference_signal(spec, 2500 * t, t)
    fast = closedloop.simulate_closed_loop(fixed, reference, engine, implementation="fast")
    slow = closedloop.simulate_closed_loop(fixed, reference, engine, implementation="reference")
    for name in ("position", "measured", "command", "reference"):
        _assert_arrays_equal(name, getattr(fast, name), getattr(slow, name))
    if engine == "bittrue":
        _assert_arrays_equal("command codes", fast.command_codes, slow.command_codes)
    _assert_arrays_equal("ADC codes", fast.measured_codes, slow.measured_codes)
    assert fast.events == slow.events


@pytest.mark.gcc
def test_closed_loop_kernel_counts_saturations_like_reference() -> None:
    """A reference beyond what the narrow command can follow: command and ADC saturate."""
    require_tool("cc")
    fixed = _narrow_wrap_design()
    t = fixed.design.sample_time_s
    reference = closedloop.reference_signal("sine:300:19", 3000 * t, t)
    for engine in ("bittrue", "float"):
        fast = closedloop.simulate_closed_loop(fixed, reference, engine, implementation="fast")
        slow = closedloop.simulate_closed_loop(fixed, reference, engine, implementation="reference")
        assert slow.events.get("command"), f"{engine}: the command should saturate"
        assert fast.events == slow.events
        _assert_arrays_equal(f"{engine} position", fast.position, slow.position)


@pytest.mark.gcc
@pytest.mark.parametrize("case", ["p621", "narrow-wrap", "truncate-df1"])
def test_open_loop_kernel_observes_every_node_like_reference(case: str) -> None:
    """Node values (traces), overflow events and rounding residues of the observed C equal
    the reference engine's; the float kernel equals simulate_float."""
    require_tool("cc")
    if case == "narrow-wrap":
        fixed = _narrow_wrap_design()
    else:
        data = example_dict()
        if case == "truncate-df1":
            data = example_with(rounding="truncate", nrc_structure="df1")
            data["accept"] = {"unstable_inner_loop": True}
        fixed = quantize(discretize(design_from(data)))
    reference, measured = vectors.stimulus(fixed, GRID_SAMPLES)
    want = simulate_bittrue(fixed, reference, measured, trace=True)
    run = native.kernel_bittrue_loop(fixed, reference, measured, trace=True)
    _assert_arrays_equal("command", run.command, np.array(want.command))
    assert {k: v for k, v in run.events.items() if v} == want.overflows
    if case == "narrow-wrap":
        assert want.overflows, "the stimulus should overflow the narrow command"
    assert want.traces is not None and run.trace is not None
    for column, name in enumerate([*want.traces]):
        _assert_arrays_equal(f"trace {name}", run.trace[:, column], np.array(want.traces[name]))
    python = loops.reference_bittrue_loop(fixed, reference, measured, trace=True)
    assert run.residue_sum == python.residue_sum
    assert run.active == python.active
    assert sum(python.active.values()) > 0
    assert python.trace is not None
    _assert_arrays_equal("Python loop trace", run.trace, python.trace)
    floating = native.kernel_float_loop(fixed, reference, measured)
    want_float = simulate_float(fixed, reference, measured)
    _assert_arrays_equal("float command", floating.command, want_float.command)
    assert floating.events["command"] == want_float.overflows.get("command", 0)


@pytest.mark.gcc
@pytest.mark.parametrize("rounding", ["truncate", "round-half-even"])
def test_dithered_inner_loop_and_offset_prediction_equal_reference(rounding: str) -> None:
    """The limit-cycle analysis' runs: dithered inner loop (states, command, residue means)
    and the bias-driven float loop of the offset prediction, fast against reference."""
    require_tool("cc")
    fixed = limitcycles._with_rounding(quantize(discretize(design_from(example_dict()))), rounding)
    zeros = [0] * 2000
    fast = limitcycles.run_closed_loop(
        fixed, zeros, inner_only=True, dither_lsb=8, implementation="fast"
    )
    slow = limitcycles.run_closed_loop(
        fixed, zeros, inner_only=True, dither_lsb=8, implementation="reference"
    )
    _assert_arrays_equal("states", fast.states, slow.states)
    assert fast.command == slow.command
    assert fast.mean_residue_lsb == slow.mean_residue_lsb and fast.active == slow.active
    bias = limitcycles.uniform_bias_lsb(fixed)
    assert any(bias.values()) or rounding != "truncate"
    for inner_only in (True, False):
        _assert_arrays_equal(
            f"offset (inner_only={inner_only})",
            limitcycles.predicted_offset(fixed, 2000, bias, inner_only, implementation="fast"),
            limitcycles.predicted_offset(fixed, 2000, bias, inner_only, implementation="reference"),
        )


@pytest.mark.gcc
def test_limit_cycle_analysis_is_the_same_on_both_implementations() -> None:
    require_tool("cc")
    fixed = quantize(discretize(design_from(example_dict("textbook_nrc"))))
    kwargs = {"samples": 3000, "window": 400, "max_period": 50}
    fast = limitcycles.limit_cycles(fixed, **kwargs, implementation="fast")
    slow = limitcycles.limit_cycles(fixed, **kwargs, implementation="reference")
    assert fast == slow


@pytest.mark.gcc
def test_loop_kernel_refuses_what_it_cannot_sum_exactly() -> None:
    """Residue sums are exact int64: a record long enough to overflow them is refused."""
    require_tool("cc")
    fixed = quantize(discretize(design_from(example_dict())))
    widest = max(rounding_shifts(fixed).values())
    assert native.loop_possible(fixed, 2 ** (62 - widest) - 1)
    assert not native.loop_possible(fixed, 2 ** (62 - widest))


def _over_limit(limit: str) -> FixedDesign:
    """p621 over one limit of the generated code (or, for ``latency``, of the VHDL only)."""
    data = example_dict()
    if limit == "ports":
        data["fixed_point"]["reference"] = {"signed": True, "word": 40, "integer": 24}
    elif limit == "accumulators":
        data["fixed_point"]["coefficients"]["word"] = 36
    elif limit == "latency":
        data["vhdl"] = {"clock_hz": 300000.0}
    fixed = quantize(discretize(design_from(data)))
    if limit == "identifier":  # the schema refuses the name: a hand-built design
        fixed = replace(fixed, design=fixed.design.model_copy(update={"name": "static"}))
    return fixed


@pytest.mark.gcc
@pytest.mark.parametrize("limit", ["identifier", "ports", "accumulators", "latency"])
def test_the_fast_engine_asks_the_limit_check(limit: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """fast_possible is the C target's limit check (no template rendered to find out): off
    for a design over the name, port or accumulator limits, on for a VHDL latency overrun
    (the C has no clock), and ``fast`` is refused exactly where it is off."""
    require_tool("cc")
    fixed = _over_limit(limit)
    problems = codegen.limits.problems(fixed, ("c",))
    assert (problems == []) == (limit == "latency"), problems
    assert codegen.limits.problems(fixed) != []  # every design here fails its build

    def no_rendering(*args: object, **kwargs: object) -> None:
        raise AssertionError("a template was rendered")

    with monkeypatch.context() as patch:
        patch.setattr(jinja2.Environment, "get_template", no_rendering)
        assert native.fast_possible(fixed) == (limit == "latency")
    reference, measured = vectors.stimulus(_over_limit("none"), 200)
    if limit == "latency":
        run = native.simulate(fixed, reference, measured, "fast")
        _assert_same(run.command, simulate_bittrue(fixed, reference, measured).command)
        return
    with pytest.raises(NrcgenError, match=r"^the fast loop kernel does not apply here"):
        native.simulate(fixed, reference, measured, "fast")
    with pytest.raises(QuantizationError, match=re.escape(problems[0])):
        native.kernel(fixed)
    if limit != "identifier":  # the reference engine runs any design the model holds
        assert native.simulate(fixed, reference, measured).implementation == "reference"


def test_a_design_beyond_the_generated_c_falls_back_to_the_python_loop() -> None:
    """Accumulators over 64 bits (36-bit coefficients on p621): no kernel applies; ``auto``
    runs the Python loops, ``fast`` is refused with a clear error."""
    data = example_dict()
    data["fixed_point"]["coefficients"]["word"] = 36
    fixed = quantize(discretize(design_from(data)))
    assert not native.fast_possible(fixed)
    assert not native.loop_possible(fixed, 100)
    t = fixed.design.sample_time_s
    reference = closedloop.reference_signal("sine:200:2", 300 * t, t)
    for engine in ("bittrue", "float"):
        auto = closedloop.simulate_closed_loop(fixed, reference, engine)
        slow = closedloop.simulate_closed_loop(fixed, reference, engine, implementation="reference")
        _assert_arrays_equal(f"{engine} command", auto.command, slow.command)
        with pytest.raises(NrcgenError, match="does not apply"):
            closedloop.simulate_closed_loop(fixed, reference, engine, implementation="fast")
    with pytest.raises(NrcgenError, match="does not apply"):
        native.kernel_float_loop(fixed, [0] * 10)


@pytest.mark.gcc
def test_a_cache_others_may_write_is_not_used(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A shared library in the cache is loaded and run, so a cache directory that others
    may write (or another user owns) is passed over for a private one of this process."""
    require_tool("cc")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(native, "_loaded", {})
    monkeypatch.setattr(cache, "_private_fallback", None)
    shared = tmp_path / "nrcgen-fast"
    shared.mkdir()
    shared.chmod(0o777)
    data = example_dict("textbook_nrc")
    data["name"] = "shared_probe"
    fixed = quantize(discretize(design_from(data)))
    want = simulate_bittrue(fixed, [1, 2, 3], [0, 0, 0]).command
    _assert_same(native.simulate_fast(fixed, [1, 2, 3], [0, 0, 0]), want)
    assert not list(shared.glob("*.so"))  # nothing compiled into, or loaded from, there
    private = cache._private_fallback
    assert private is not None and list(private.glob("shared_probe-*.so"))
    assert private.stat().st_mode & 0o077 == 0


@pytest.mark.gcc
def test_a_diverging_plant_is_the_same_error_in_both_implementations() -> None:
    """A plant whose output overflows to inf: the C kernels and their Python reference
    both stop with the same NrcgenError (not an OverflowError from round(inf))."""
    require_tool("cc")
    fixed = quantize(discretize(design_from(example_dict())))
    exploding = PlantRows(
        states=1, row_start=(0, 1), column=(0,), phi=(1e200,), gamma=(1.0,), c_column=(0,), c=(1.0,)
    )
    reference = [1000] * 20
    for loop in (native.kernel_bittrue_loop, loops.reference_bittrue_loop):
        with pytest.raises(NrcgenError, match="^closed loop: the plant output is not finite$"):
            loop(fixed, reference, plant=exploding)
    for loop in (native.kernel_float_loop, loops.reference_float_loop):
        with pytest.raises(NrcgenError, match="^closed loop: the plant output is not finite$"):
            loop(fixed, reference, plant=exploding)
