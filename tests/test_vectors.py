"""The test-vector stimulus: codes in range, deterministic, every node driven to its bound."""

from __future__ import annotations

import hashlib
import itertools
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import nrcgen
from nrcgen.controller.program import INPUTS
from nrcgen.controller.sections import discretize
from nrcgen.fixed.quantize import FixedDesign, linear_model, quantize
from nrcgen.sim.engine import simulate_bittrue
from nrcgen.sim.stimulus import read_stimulus
from nrcgen.verify import mutation, vectors
from nrcgen.verify.vectors import (
    DEFAULT_SAMPLES,
    SMALL_CODES,
    _impulse_responses,
    build_stimulus,
    coverage,
    error_trace,
    format_expected,
    format_vectors,
    input_limits,
    stimulus,
    stimulus_segments,
    worst_case_nodes,
)
from tests.conftest import ROOT, design_from, example_dict

EXAMPLES = ("p621_nrc", "textbook_nrc")
SEGMENT_ORDER = (
    "zeros",
    "steps",
    "chirp",
    "full_scale",
    "worst_case",
    "random",
    "small",
    "quiet",
    "mutant",
)


@pytest.fixture(scope="module", params=EXAMPLES)
def fixed(request: pytest.FixtureRequest) -> FixedDesign:
    return quantize(discretize(nrcgen.load_design(ROOT / "examples" / f"{request.param}.yaml")))


def _clamp_ceiling(fixed: FixedDesign) -> dict[str, float]:
    """Per node, the fraction of its bound reachable with the integrator held at a clamp.

    The range proof counts a clamped integrator as an independent source bounded by the
    clamp L: WCPG(clamp -> node) * L. The real integrator moves by at most c_i * |e|max
    per sample (0.095 of L = 8 for p621), so over the node's impulse response it is nearly
    constant and contributes about |DC gain(clamp -> node)| * L instead. The fraction
    (bound - (WCPG - |DC|) * L) / bound is then (nearly) what any stimulus can reach: 1 for
    nodes the integrator does not reach; about 0.94-0.97 for the tracker filters behind it
    (their DC gain is 1, their WCPG 1.10-1.23); 0.69 for p621's lowpass_diff, whose DC gain
    from the integrator is 0 (x + x[-1] - 2 lp[-1] of a DC-exact low-pass), so a slowly
    moving integrator adds nothing there.
    """
    q = {c.name: c.quantized for c in fixed.coefficients.values()}
    model = linear_model(fixed.program, q)
    eye = np.eye(model.a.shape[0])
    out = {}
    for i, name in enumerate(model.nodes):
        node = fixed.node(name)
        lost = 0.0
        for j, source in enumerate(model.sources):
            if not source.startswith("clamp:"):
                continue
            dc = model.d[i, j] + model.c[i] @ np.linalg.solve(eye - model.a, model.b[:, j])
            limit = fixed.program.node(source.split(":", 1)[1]).integrator_limit
            lost += (node.wcpg.get(source, 0.0) - abs(dc)) * limit
        out[name] = (node.range_bound - lost) / node.range_bound
    return out


def test_codes_within_formats_deterministic_and_of_the_requested_length(fixed) -> None:
    reference, measured = stimulus(fixed)
    built = build_stimulus(fixed)
    assert built.mutation is not None
    added = built.mutation.added_samples
    assert len(reference) == len(measured) == DEFAULT_SAMPLES + added
    assert stimulus(fixed, DEFAULT_SAMPLES) == (
        reference[:DEFAULT_SAMPLES],
        measured[:DEFAULT_SAMPLES],
    )
    assert build_stimulus(fixed, DEFAULT_SAMPLES).mutation is None
    for name, codes in (("reference", reference), ("measured", measured)):
        fmt = fixed.input_formats[name]
        assert all(isinstance(c, int) for c in codes)
        assert fmt.raw_min == min(codes) and max(codes) == fmt.raw_max  # full scale used
    assert stimulus(fixed) == (reference, measured)
    for samples in (0, 1, 1000, 7000):
        r, y = stimulus(fixed, samples)
        assert len(r) == len(y) == samples
        assert (r, y) == (reference[:samples], measured[:samples]) or samples > DEFAULT_SAMPLES
    with pytest.raises(ValueError, match="samples"):
        stimulus(fixed, -1)


def test_segments_are_contiguous_and_in_order(fixed) -> None:
    segments = stimulus_segments(fixed)
    assert segments[0].start == 0 and segments[-1].stop == len(stimulus(fixed)[0])
    for before, after in zip(segments, segments[1:], strict=False):
        assert before.stop == after.start
    assert all(s.stop > s.start for s in segments)
    kinds = [s.name.split(":")[0] for s in segments]
    assert [k for i, k in enumerate(kinds) if k not in kinds[:i]] == list(SEGMENT_ORDER)
    # the search's segments come last, one per mutant it killed, each named after it
    searched = [s.name.split(":", 1)[1] for s in segments if s.name.startswith("mutant:")]
    names = {m.name for m in mutation.mutants(fixed)}
    assert kinds[len(kinds) - len(searched) :] == ["mutant"] * len(searched)
    assert set(searched) <= names and len(set(searched)) == len(searched)
    windows = [s.name.split(":", 1)[1] for s in segments if s.name.startswith("worst_case:")]
    assert windows == worst_case_nodes(fixed)
    rounded = {n.name for n in fixed.program.nodes if n.rounded} - {"command"}
    assert rounded <= set(windows)
    lengths = {s.name: s.stop - s.start for s in segments}
    assert 8 <= lengths["zeros"] and lengths["random"] >= 500 and lengths["small"] >= 300
    built = build_stimulus(fixed)
    small = built.segments[[s.name for s in built.segments].index("small")]
    for codes in (built.reference, built.measured):
        assert max(abs(c) for c in codes[small.start : small.stop]) <= SMALL_CODES


def test_every_node_reaches_its_bound(fixed) -> None:
    """Coverage: peak |node| / proven range bound over the whole stream.

    Nodes the clamped integrator does not reach hit their bound (>= 0.99: the worst-case
    windows are the range proof's extremal inputs). Nodes behind it cannot reach it (see
    _clamp_ceiling): they reach >= 0.97 of that ceiling, >= 0.9 of the bound for every
    rounded node. The command saturates (its linear bound is ~5x full scale): it is checked
    for saturation at both ends instead, and the integrator for both clamps.
    """
    reference, measured = stimulus(fixed)
    cov = coverage(fixed, reference, measured)
    ceiling = _clamp_ceiling(fixed)
    print({name: round(value, 4) for name, value in cov.items()})
    assert set(cov) == {n.name for n in fixed.nodes}
    for node in fixed.nodes:
        name = node.name
        assert cov[name] <= 1.0, name  # the range proof holds
        if name == "command":
            continue
        if ceiling[name] > 1 - 1e-9:
            assert cov[name] >= 0.99, name
        else:
            assert cov[name] >= 0.97 * ceiling[name], (name, cov[name], ceiling[name])
        if node.rounded:
            assert cov[name] >= 0.9, name
    result = simulate_bittrue(fixed, reference, measured, trace=True)
    assert set(result.overflows) <= {"command"}
    fmt = fixed.command_format
    assert min(result.command) == fmt.raw_min and max(result.command) == fmt.raw_max
    assert result.traces is not None
    clamp = fixed.node("pi_integrator").clamp_raw
    assert max(result.traces["pi_integrator"]) == clamp
    assert min(result.traces["pi_integrator"]) == -clamp


def test_each_worst_case_window_drives_its_node(fixed) -> None:
    """Each window alone (from the state the stream leaves) reaches its node's bound."""
    built = build_stimulus(fixed)
    result = simulate_bittrue(fixed, built.reference, built.measured, trace=True)
    assert result.traces is not None
    ceiling = _clamp_ceiling(fixed)
    windows = [s for s in built.segments if s.name.startswith("worst_case:")]
    assert [s.name.split(":", 1)[1] for s in windows] == worst_case_nodes(fixed)
    assert windows, "no worst-case window"
    for segment in windows:
        name = segment.name.split(":", 1)[1]
        node = fixed.node(name)
        peak = abs(result.traces[name][segment.stop - 1]) * float(node.fmt.lsb)
        assert peak >= 0.97 * min(ceiling[name], 1.0) * node.range_bound, name


def test_narrow_input_bounds_and_no_integrator() -> None:
    data = example_dict()
    data["fixed_point"]["input_bounds"] = {"reference": 2.0, "measured": 4.0}
    bounded = quantize(discretize(design_from(data)))
    limits = input_limits(bounded)
    assert limits["reference"] == (-(1 << 17), 1 << 17)  # 2.0 with 16 fraction bits
    reference, measured = stimulus(bounded)
    assert len(reference) >= DEFAULT_SAMPLES  # slower charge: the default grows
    assert max(map(abs, reference)) <= 1 << 17 and max(map(abs, measured)) <= 1 << 18
    assert set(simulate_bittrue(bounded, reference, measured).overflows) <= {"command"}

    data = example_dict()
    data["tracking"]["wi_hz"] = 0.0
    plain = quantize(discretize(design_from(data)))
    cov = coverage(plain, *stimulus(plain))
    assert all(value >= 0.99 for name, value in cov.items() if name != "command"), cov


def test_impulse_responses_are_the_linear_models(fixed) -> None:
    """The pure-Python responses behind the windows equal linear_model's (cut integrators)."""
    q = {c.name: c.quantized for c in fixed.coefficients.values()}
    model = linear_model(fixed.program, q)
    length = 64
    for source in ("reference", "measured", "clamp:pi_integrator"):
        j = model.sources.index(source)
        ours = _impulse_responses(fixed, source.removeprefix("clamp:"), length, cut=True)
        x = model.b[:, j].copy()
        expected = [model.d[:, j]]
        for _ in range(length - 1):
            expected.append(model.c @ x)
            x = model.a @ x
        table = np.array(expected)
        for i, name in enumerate(model.nodes):
            np.testing.assert_allclose(ours[name], table[:, i], rtol=0, atol=1e-12)


def test_stream_is_pinned() -> None:
    """The committed vectors must not change silently (numpy stream, sine, platform).

    The chirp and the first samples of the random segments of p621 depend on the formats
    and the sample time only: they are pinned by a hash. If this fails after an intended
    change, regenerate vectors/ and update the hash.
    """
    fixed = quantize(discretize(nrcgen.load_design(ROOT / "examples" / "p621_nrc.yaml")))
    built = build_stimulus(fixed)
    digest = hashlib.sha256()
    for segment in built.segments:
        if segment.name in ("chirp", "random", "small"):
            stop = segment.stop if segment.name == "chirp" else segment.start + 256
            text = format_vectors(
                built.reference[segment.start : stop], built.measured[segment.start : stop]
            )
            digest.update(f"{segment.name}\n{text}".encode())
    assert digest.hexdigest()[:16] == PINNED


PINNED = "04af85a570aaef57"


def test_formats_round_trip_through_read_stimulus(fixed, tmp_path: Path) -> None:
    built = build_stimulus(fixed, 700)
    text = format_vectors(built.reference, built.measured)
    assert text.endswith("\n") and text.count("\n") == 700
    assert text.splitlines()[0] == f"{built.reference[0]} {built.measured[0]}"
    path = tmp_path / "stimulus.txt"
    path.write_text(text, encoding="utf-8")
    assert read_stimulus(path, fixed) == (built.reference, built.measured)
    commented = format_vectors(built.reference, built.measured, built.segments)
    assert commented.count("\n# ") + commented.startswith("# ") == len(built.segments)
    path.write_text(commented, encoding="utf-8")
    assert read_stimulus(path, fixed) == (built.reference, built.measured)

    codes = simulate_bittrue(fixed, built.reference, built.measured).command
    expected = format_expected(codes)
    assert expected.endswith("\n") and [int(line) for line in expected.splitlines()] == codes
    assert format_vectors([], []) == "" and format_expected([]) == ""
    with pytest.raises(ValueError, match="same length"):
        format_vectors([0], [])


@pytest.mark.parametrize("seed", range(6))
def test_clamped_window_is_the_best_sign_sequence(seed: int) -> None:
    """The integrator-aware window (dynamic programming over the integrator's deficit below
    its clamp) against all 4^6 sign sequences of the same model: direct responses plus the
    clamp response times the deficit, which a move of whole increments changes."""
    rng = np.random.default_rng(seed)
    length = 6
    bounds = {"reference": 1.0 + rng.uniform(), "measured": 1.0 + rng.uniform()}
    responses = {s: list(rng.normal(size=length)) for s in INPUTS}
    clamp = list(rng.normal(size=length))
    # rates such that every choice moves the integrator by whole full-scale increments
    rates = (1.0 / bounds["reference"], 2.0 / bounds["measured"])
    step = sum(abs(r) * bounds[s] for r, s in zip(rates, INPUTS, strict=True))
    integrator = vectors._Integrator("pi_integrator", limit=1.5 * step, rates=rates, step=step)
    fixed = SimpleNamespace(input_bounds=bounds)
    choices = vectors._CHOICES
    deficit_max = int(2 * integrator.limit / step)

    def objective(sequence: list[int] | tuple[int, ...]) -> float:
        direct = sum(
            responses[s][length - 1 - n] * bounds[s] * choices[i][p]
            for n, i in enumerate(sequence)
            for p, s in enumerate(INPUTS)
        )
        deficit, lost = 0, 0.0
        for n, i in enumerate(sequence[:-1]):
            move = round(
                sum(r * bounds[s] * c for r, s, c in zip(rates, INPUTS, choices[i], strict=True))
                / step
            )
            deficit = min(max(deficit - move, 0), deficit_max)
            lost += clamp[length - 2 - n] * deficit * step
        return direct - lost

    best = max(objective(seq) for seq in itertools.product(range(4), repeat=length))
    window = vectors._clamped_window(fixed, responses, clamp, integrator)  # type: ignore[arg-type]
    assert len(window) == length
    assert objective([choices.index(signs) for signs in window]) == pytest.approx(best, abs=1e-12)


def test_error_trace_stays_within_the_proven_bound(fixed: FixedDesign) -> None:
    trace = error_trace(fixed)
    reference, _ = stimulus(fixed)
    error = np.asarray(trace["error"])
    assert error.size == len(reference)
    assert trace["bound"] == fixed.error_bound_command
    assert trace["lsb"] == float(fixed.command_format.lsb)
    assert np.all(np.abs(error) <= fixed.error_bound_command)
    assert np.max(np.abs(error)) > 0.25 * trace["lsb"]  # rounding does happen
    dt = np.diff(trace["time_s"])
    assert np.allclose(dt, fixed.design.sample_time_s, rtol=1e-12)
    segments = trace["segments"]
    assert segments[0]["start_s"] == 0.0
    assert math.isclose(segments[-1]["stop_s"], error.size * fixed.design.sample_time_s)
