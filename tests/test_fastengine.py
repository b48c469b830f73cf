"""The fast engine (the generated C through ctypes) against the reference engine, bit for bit."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from nrcgen import fastengine, vectors
from nrcgen.engine import simulate_bittrue
from nrcgen.quantize import FixedDesign, quantize
from tests.conftest import EXAMPLES, design_from, example_dict, require_tool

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
    _assert_same(fastengine.simulate_fast(fixed, reference, measured), want)


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.mark.gcc
@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_examples_bit_identical_on_build_vectors(path: Path) -> None:
    require_tool("cc")
    _check(quantize(design_from(example_dict(path.stem))))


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
    data = example_dict()
    data["fixed_point"].update(
        {
            "rounding": rounding,
            "overflow": overflow,
            "nrc_structure": structure,
            "error_budget_lsb": 2.0 if rounding == "truncate" else 1.0,
        }
    )
    data["accept"] = {"unstable_inner_loop": True}  # df1 may round gamma_eff above 1
    _check(quantize(design_from(data)), GRID_SAMPLES)


@pytest.mark.gcc
def test_wrap_overflow_is_bit_identical() -> None:
    """Narrow nodes under wrap: overflow actually happens and both engines wrap alike."""
    require_tool("cc")
    data = example_dict()
    data["fixed_point"].update({"overflow": "wrap"})
    data["fixed_point"]["command"] = {"signed": True, "word": 10, "integer": 1}
    fixed = quantize(design_from(data))
    reference, measured = vectors.stimulus(fixed, GRID_SAMPLES)
    result = simulate_bittrue(fixed, reference, measured)
    assert result.overflows, "the stimulus should saturate the narrow command"
    _assert_same(fastengine.simulate_fast(fixed, reference, measured), result.command)


@pytest.mark.gcc
def test_auto_equals_reference_and_falls_back_for_events() -> None:
    require_tool("cc")
    fixed = quantize(design_from(example_dict()))
    reference, measured = vectors.stimulus(fixed, GRID_SAMPLES)
    want = simulate_bittrue(fixed, reference, measured)
    auto = fastengine.simulate(fixed, reference, measured)
    assert auto.engine == "fast"
    _assert_same(auto.command, want.command)
    with_events = fastengine.simulate(fixed, reference, measured, events=True)
    assert with_events.engine == "reference"
    assert with_events.overflows == want.overflows
    traced = fastengine.simulate(fixed, np.array(reference), np.array(measured), trace=True)
    assert traced.engine == "reference" and traced.traces is not None
    _assert_same(traced.command, want.command)
    with pytest.raises(ValueError, match="no events"):
        fastengine.simulate(fixed, reference, measured, engine="fast", events=True)


@pytest.mark.gcc
def test_inputs_are_checked_like_the_reference() -> None:
    require_tool("cc")
    fixed = quantize(design_from(example_dict()))
    too_big = fixed.input_formats["reference"].raw_max + 1
    for engine in (simulate_bittrue, fastengine.simulate_fast):
        with pytest.raises(ValueError, match="outside"):
            engine(fixed, [too_big], [0])
        with pytest.raises(ValueError, match="same length"):
            engine(fixed, [0, 0], [0])
    assert fastengine.simulate_fast(fixed, [], []).size == 0


@pytest.mark.gcc
def test_cache_is_reused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    require_tool("cc")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(fastengine, "_loaded", {})
    data = example_dict("textbook_nrc")
    data["name"] = "cache_probe"
    fixed = quantize(design_from(data))
    before = fastengine.compile_count
    fastengine.simulate_fast(fixed, [1, 2], [0, 0])
    assert fastengine.compile_count == before + 1
    (library,) = (tmp_path / "nrcgen-fast").glob("cache_probe-*.so")
    mtime = library.stat().st_mtime_ns
    fastengine.simulate_fast(fixed, [1, 2], [0, 0])  # in-process hit
    fastengine._loaded.clear()
    fastengine.simulate_fast(fixed, [1, 2], [0, 0])  # on-disk hit
    assert fastengine.compile_count == before + 1
    assert library.stat().st_mtime_ns == mtime
