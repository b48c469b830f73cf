"""The bit-true and float engines: against scipy, against each other within the proven bound."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
import scipy.signal

from nrcgen.controller.program import INPUTS, OUTPUT
from nrcgen.controller.sections import discretize
from nrcgen.fixed.arithmetic import FxFormat, Overflow, Rounding, overflow, shift_round
from nrcgen.fixed.quantize import FixedDesign, quantize
from nrcgen.sim.engine import (
    BitTrueStepper,
    FloatStepper,
    _rounding_constants,
    simulate_bittrue,
    simulate_float,
)
from tests.conftest import design_from, example_dict, example_with

ROUNDINGS = ("truncate", "round-half-up", "round-half-even")
OVERFLOWS = ("saturate", "wrap")
METHODS = ("tustin", "zoh", "matched")
STRUCTURES = ("auto", "split", "df1")


def _design(name: str = "p621_nrc", **fixed_point: object):
    return design_from(example_with(name, **fixed_point))


def _random_codes(fixed: FixedDesign, n: int, seed: int, scale: float = 1.0):
    rng = np.random.default_rng(seed)
    out = []
    for name in ("reference", "measured"):
        fmt = fixed.input_formats[name]
        out.append(
            [
                int(v)
                for v in rng.integers(int(fmt.raw_min * scale), int(fmt.raw_max * scale) + 1, n)
            ]
        )
    return out


def _lfilter_reference(fixed: FixedDesign, r: np.ndarray, y: np.ndarray) -> np.ndarray:
    """u = C_t(r - y) - C_d(y) as a cascade of scipy lfilter sections, same coefficients."""
    q = {c.name: c.quantized for c in fixed.coefficients.values()}
    program = fixed.program
    e = r - y
    names = [n.name for n in program.nodes]
    if "pi_integrator" in names:  # pi = kp e + I, I = I[-1] + ki e[-1]
        x = scipy.signal.lfilter([q["pi_kp"], q["pi_ki"] - q["pi_kp"]], [1.0, -1.0], e)
    else:
        x = q["pi_kp"] * e
    for i in itertools.count():
        if f"notch{i}" not in names:
            break
        b = [q[f"notch{i}_b{j}"] for j in range(3)]
        a = [1.0, q[f"notch{i}_a1"], q[f"notch{i}_a2"]]
        x = scipy.signal.lfilter(b, a, x)

    def lowpass(section: str, signal: np.ndarray) -> np.ndarray:
        if f"{section}_beta" in q:
            beta = q[f"{section}_beta"]
            return scipy.signal.lfilter([beta, beta], [1.0, -(1 - 2 * beta)], signal)
        c = q[f"{section}_c"]
        return scipy.signal.lfilter([0.0, c], [1.0, -(1 - c)], signal)

    if "lowpass" in names:
        x = lowpass("lowpass", x)
    if program.nrc_structure == "allpass":
        alpha = q["nrc_alpha"]
        cd = q["nrc_k"] * scipy.signal.lfilter([alpha, -1.0], [1.0, -alpha], y)
    elif program.nrc_structure == "split":
        cd = q["nrc_k"] * (y - 2 * lowpass("nrc_lowpass", y))
    else:
        cd = scipy.signal.lfilter([q["nrc_b0"], q["nrc_b1"]], [1.0, q["nrc_a1"]], y)
    if "nrc_taming" in names:
        cd = lowpass("nrc_taming", cd)
    return x - cd


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("structure", STRUCTURES)
def test_float_engine_matches_lfilter(method: str, structure: str) -> None:
    data = example_dict()
    data["discretization"] = {"method": method}
    data["fixed_point"]["nrc_structure"] = structure
    data["damping"]["taming_l"] = 4.0
    data["accept"] = {"unstable_inner_loop": True}  # df1 may round gamma_eff above 1
    fixed = quantize(discretize(design_from(data)))
    r_codes, y_codes = _random_codes(fixed, 3000, seed=3, scale=0.01)  # no clamp, no saturation
    result = simulate_float(fixed, r_codes, y_codes)
    r = np.array(r_codes) * float(fixed.input_formats["reference"].lsb)
    y = np.array(y_codes) * float(fixed.input_formats["measured"].lsb)
    expected = _lfilter_reference(fixed, r, y)
    assert not result.overflows
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(result.command, expected, rtol=0, atol=1e-12 * scale)


def _check_bound(fixed: FixedDesign, r_codes: list[int], y_codes: list[int]) -> float:
    bit = simulate_bittrue(fixed, r_codes, y_codes)
    flt = simulate_float(fixed, r_codes, y_codes)
    lsb = float(fixed.command_format.lsb)
    error = np.abs(np.array(bit.command) * lsb - flt.command)
    worst = int(np.argmax(error))
    assert error[worst] <= fixed.error_bound_command, (
        f"sample {worst}: |u_fixed - u_float| = {error[worst] / lsb:.4f} LSB > bound "
        f"{fixed.error_bound_command_lsb:.4f} LSB"
    )
    internal = {k: v for k, v in bit.overflows.items() if k != "command"}
    assert not internal, f"internal overflow: {internal}"
    return float(error[worst] / fixed.error_bound_command)


@pytest.mark.parametrize("rounding", ROUNDINGS)
@pytest.mark.parametrize("overflow", OVERFLOWS)
def test_error_within_bound_random_full_scale(rounding: str, overflow: str) -> None:
    fixed = quantize(discretize(_design(rounding=rounding, overflow=overflow)))
    assert fixed.error_bound_command_lsb <= fixed.design.fixed_point.error_budget_lsb
    ratio = _check_bound(fixed, *_random_codes(fixed, 4000, seed=11))
    print(f"{rounding}/{overflow}: measured/bound = {ratio:.3f}")
    assert ratio > 0.2  # the bound is not absurdly loose


@pytest.mark.parametrize("rounding", ROUNDINGS)
def test_error_within_bound_steps_and_small_signals(rounding: str) -> None:
    fixed = quantize(discretize(_design("textbook_nrc", rounding=rounding)))
    fmt = fixed.input_formats["reference"]
    n = 3000
    r = [fmt.raw_max // 4 if (k // 500) % 2 else -fmt.raw_max // 4 for k in range(n)]
    y = [int(0.9 * v) for v in r]
    ratio = _check_bound(fixed, r, y)
    small = _random_codes(fixed, n, seed=5, scale=1e-3)
    ratio_small = _check_bound(fixed, *small)
    print(f"{rounding}: steps {ratio:.3f}, small signals {ratio_small:.3f}")


def test_error_bound_holds_on_worst_case_error_stimulus() -> None:
    """Drive the inputs with the signs of the reversed impulse response r, y -> command."""
    fixed = quantize(discretize(_design(rounding="truncate")))
    r_codes, y_codes = _worst_case_codes(fixed, "command", length=600, repeats=3)
    _check_bound(fixed, r_codes, y_codes)


def _impulse(fixed: FixedDesign, node: str, source: str, length: int) -> np.ndarray:
    from nrcgen.fixed.quantize import linear_model

    model = linear_model(fixed.program, {c.name: c.quantized for c in fixed.coefficients.values()})
    i = model.nodes.index(node)
    j = model.sources.index(source)
    h = [model.d[i, j]]
    x = model.b[:, j].copy()
    for _ in range(length - 1):
        h.append(model.c[i] @ x)
        x = model.a @ x
    return np.array(h)


def _worst_case_codes(fixed: FixedDesign, node: str, length: int, repeats: int = 1):
    codes = []
    for source in ("reference", "measured"):
        fmt = fixed.input_formats[source]
        h = _impulse(fixed, node, source, length)
        signs = np.sign(h[::-1])
        seq = [int(fmt.raw_max if s > 0 else (fmt.raw_min if s < 0 else 0)) for s in signs]
        codes.append(seq * repeats)
    return codes


@pytest.mark.parametrize("node", ["notch0", "notch1", "lowpass", "nrc_allpass", "nrc", "error"])
def test_range_proof_is_tight_and_holds(node: str) -> None:
    """Without an integrator (no clamp source) the worst-case stimulus reaches the bound."""
    data = example_dict()
    data["tracking"]["wi_hz"] = 0.0
    fixed = quantize(discretize(design_from(data)))
    length = 800
    r_codes, y_codes = _worst_case_codes(fixed, node, length)
    result = simulate_bittrue(fixed, r_codes, y_codes, trace=True)
    assert result.traces is not None
    lsb = float(fixed.node(node).fmt.lsb)
    peak = max(abs(v) for v in result.traces[node]) * lsb
    bound = fixed.node(node).range_bound
    print(f"{node}: peak {peak:.6g} / bound {bound:.6g} = {peak / bound:.4f}")
    assert peak <= bound
    assert peak >= 0.97 * bound


def test_random_stimuli_never_overflow_any_node() -> None:
    for seed, name in [(1, "p621_nrc"), (2, "textbook_nrc")]:
        fixed = quantize(discretize(_design(name)))
        result = simulate_bittrue(fixed, *_random_codes(fixed, 3000, seed=seed), trace=True)
        assert result.traces is not None
        for node in fixed.nodes:
            if node.name == "command":
                continue
            peak = max(abs(v) for v in result.traces[node.name]) * float(node.fmt.lsb)
            assert peak <= node.range_bound, node.name


def test_integrator_is_clamped_and_counts_command_saturation() -> None:
    fixed = quantize(discretize(_design()))
    fmt = fixed.input_formats["reference"]
    n = 4000
    result = simulate_bittrue(fixed, [fmt.raw_max // 2] * n, [0] * n, trace=True)
    assert result.traces is not None
    clamp = fixed.node("pi_integrator").clamp_raw
    assert max(result.traces["pi_integrator"]) == clamp
    assert result.overflows.get("command", 0) > 0
    assert set(result.command[-10:]) == {fixed.command_format.raw_max}


def test_input_codes_outside_their_format_are_refused() -> None:
    fixed = quantize(discretize(_design()))
    with pytest.raises(ValueError, match="reference code 524288 is outside"):
        simulate_bittrue(fixed, [1 << 19], [0])


@pytest.mark.parametrize(
    ("method", "structure"),
    [("tustin", "auto"), ("zoh", "auto"), ("matched", "df1"), ("tustin", "split")],
)
def test_fixed_sections_are_the_transfer_functions_the_float_engine_runs(method, structure):
    from nrcgen.fixed.quantize import fixed_sections

    data = example_dict()
    data["discretization"] = {"method": method}
    data["fixed_point"]["nrc_structure"] = structure
    data["damping"]["taming_l"] = 3.0
    data["accept"] = {"unstable_inner_loop": True}
    fixed = quantize(discretize(design_from(data)))
    tracker, damping = fixed_sections(fixed)
    r_codes, y_codes = _random_codes(fixed, 2000, seed=8, scale=0.01)
    r = np.array(r_codes) * float(fixed.input_formats["reference"].lsb)
    y = np.array(y_codes) * float(fixed.input_formats["measured"].lsb)
    x, cd = r - y, y
    for b, a in tracker:
        x = scipy.signal.lfilter(b, a, x)
    for b, a in damping:
        cd = scipy.signal.lfilter(b, a, cd)
    result = simulate_float(fixed, r_codes, y_codes)
    np.testing.assert_allclose(result.command, x - cd, rtol=0, atol=1e-12 * np.max(np.abs(x - cd)))


# ---------------------------------------------------------------------------------------
# The precompiled steppers against a straightforward per-term interpreter


class _PlainBitTrue:
    """The bit-true schedule read term by term from the program, quantized by
    ``fixedpoint.shift_round`` / ``fixedpoint.overflow`` (no precompiled constants)."""

    def __init__(self, fixed: FixedDesign) -> None:
        self.fixed = fixed
        self.names = [*INPUTS, *(n.name for n in fixed.program.nodes)]
        self.history: list[dict[str, int]] = [dict.fromkeys(self.names, 0)] * 2
        self.events = dict.fromkeys(self.names[2:], 0)
        self.rounded: list[tuple[str, int, int, int]] = []

    def step(self, reference: int, measured: int) -> dict[str, int]:
        fixed = self.fixed
        cur = {"reference": reference, "measured": measured}
        for node, qnode in zip(fixed.program.nodes, fixed.nodes, strict=True):
            acc = 0
            for term in node.terms:
                coef = fixed.coefficients[term.coefficient] if term.coefficient else None
                gain = term.gain * (coef.raw if coef else 1)
                frac = fixed.fmt(term.operand).frac + (coef.fmt.frac if coef else 0)
                value = (
                    cur[term.operand]
                    if term.delay == 0
                    else self.history[term.delay - 1][term.operand]
                )
                acc += (gain * value) << (qnode.accumulator_frac - frac)
            if qnode.clamp_raw is not None:
                acc = min(max(acc, -qnode.clamp_raw), qnode.clamp_raw)
            shift = qnode.accumulator_frac - qnode.fmt.frac
            value = shift_round(acc, shift, fixed.rounding)
            if shift > 0:
                self.rounded.append((node.name, acc, value, shift))
            mode = Overflow.SATURATE if node.name == OUTPUT else Overflow(fixed.overflow)
            value, flagged = overflow(value, qnode.fmt, mode)
            self.events[node.name] += flagged
            cur[node.name] = value
        self.history = [cur, self.history[0]]
        return cur


class _PlainFloat:
    """The float schedule term by term: acc = 0.0, acc += gain * value, clamp, saturate."""

    def __init__(self, fixed: FixedDesign) -> None:
        self.fixed = fixed
        self.names = [*INPUTS, *(n.name for n in fixed.program.nodes)]
        self.history: list[dict[str, float]] = [dict.fromkeys(self.names, 0.0)] * 2
        self.saturations = 0

    def step(self, reference: int, measured: int) -> dict[str, float]:
        fixed = self.fixed
        q = {c.name: c.quantized for c in fixed.coefficients.values()}
        cur = {
            name: code * float(fixed.input_formats[name].lsb)
            for name, code in zip(INPUTS, (reference, measured), strict=True)
        }
        for node, qnode in zip(fixed.program.nodes, fixed.nodes, strict=True):
            acc = 0.0
            for t in node.terms:
                value = cur[t.operand] if t.delay == 0 else self.history[t.delay - 1][t.operand]
                acc += t.gain * (q[t.coefficient] if t.coefficient else 1.0) * value
            if qnode.clamp_raw is not None:
                clamp = qnode.clamp_raw * float(qnode.fmt.lsb)
                acc = min(max(acc, -clamp), clamp)
            cur[node.name] = acc
        low, high = float(fixed.command_format.min_value), float(fixed.command_format.max_value)
        if not low <= cur[OUTPUT] <= high:
            self.saturations += 1
            cur[OUTPUT] = min(max(cur[OUTPUT], low), high)
        self.history = [cur, self.history[0]]
        return cur


def _stressed(fixed: FixedDesign, narrow_bits: int) -> FixedDesign:
    """Every node ``narrow_bits`` integer bits short, so they overflow (the integrator's clamp
    too, so it still clamps); the command with more fraction bits than its accumulator (a
    negative shift: an exact left shift)."""
    nodes = []
    for node in fixed.nodes:
        fmt = node.fmt
        if node.name == OUTPUT:
            extra = node.accumulator_frac - fmt.frac + 2
            fmt = FxFormat(True, fmt.word + extra - narrow_bits, fmt.integer - narrow_bits)
        else:
            fmt = FxFormat(True, fmt.word - narrow_bits, fmt.integer - narrow_bits)
        clamp = None if node.clamp_raw is None else node.clamp_raw >> narrow_bits
        nodes.append(dataclasses.replace(node, fmt=fmt, clamp_raw=clamp))
    return dataclasses.replace(fixed, nodes=tuple(nodes))


def _stress_codes(fixed: FixedDesign, n: int) -> tuple[list[int], list[int]]:
    """Full-scale noise, opposite extremes held (the integrator clamps, the command
    saturates), then small signals (ties of the rounding modes on the short command shift)."""
    rng = np.random.default_rng(17)
    out = []
    for name, sign in zip(INPUTS, (1, -1), strict=True):
        fmt = fixed.input_formats[name]
        noise = rng.integers(fmt.raw_min, fmt.raw_max + 1, n // 2)
        held = np.repeat([sign * fmt.raw_max, -sign * fmt.raw_max], n // 6)
        small = rng.integers(-40, 41, n - noise.size - held.size)
        out.append([int(v) for v in np.concatenate([noise, held, small])])
    return out[0], out[1]


@pytest.mark.parametrize("rounding", ROUNDINGS)
@pytest.mark.parametrize("overflow_mode", OVERFLOWS)
@pytest.mark.parametrize(
    ("name", "narrow"), [("p621_nrc", 0), ("p621_nrc", 3), ("textbook_nrc", 2)]
)
def test_steppers_equal_a_plain_per_term_interpreter(
    rounding: str, overflow_mode: str, name: str, narrow: int
) -> None:
    """Codes, every node's value, events and observed roundings; floats bit for bit."""
    fixed = quantize(discretize(_design(name, rounding=rounding, overflow=overflow_mode)))
    if narrow:
        fixed = _stressed(fixed, narrow)
    reference, measured = _stress_codes(fixed, 1200)
    stepper, plain = BitTrueStepper(fixed), _PlainBitTrue(fixed)
    seen: list[tuple[str, int, int, int]] = []
    stepper.observe_rounding = lambda *args: seen.append(args)
    clamp = fixed.node("pi_integrator").clamp_raw
    clamped = 0
    for k, (r, y) in enumerate(zip(reference, measured, strict=True)):
        code = stepper.step(r, y)
        want = plain.step(r, y)
        assert stepper.values == [want[n] for n in stepper.names], f"sample {k}"
        assert code == want[OUTPUT]
        clamped += abs(want["pi_integrator"]) == clamp
    assert clamped > 0 or (narrow and overflow_mode == "wrap")  # a wrapped error averages out
    assert seen == plain.rounded
    assert stepper.events == plain.events
    assert stepper.events[OUTPUT] > 0
    if narrow:
        assert sum(v for k, v in stepper.events.items() if k != OUTPUT) > 0, "no overflow"
    assert any(shift < 0 for shift in (s.shift for s in stepper._steps)) == bool(narrow)
    batch = simulate_bittrue(fixed, reference, measured, trace=True)
    assert batch.traces is not None
    assert batch.overflows == {k: v for k, v in stepper.events.items() if v}
    stepper.reset()
    assert batch.command == [stepper.step(r, y) for r, y in zip(reference, measured, strict=True)]

    floats, plain_f = FloatStepper(fixed), _PlainFloat(fixed)
    for k, (r, y) in enumerate(zip(reference, measured, strict=True)):
        floats.step(r, y)
        want_f = plain_f.step(r, y)
        got = [v.hex() for v in floats.values]  # bit for bit, signed zeros included
        assert got == [want_f[n].hex() for n in floats.names], f"sample {k}"
    assert floats.events[OUTPUT] == plain_f.saturations > 0


@pytest.mark.parametrize("rounding", list(Rounding))
def test_rounding_constants_are_shift_round(rounding: Rounding) -> None:
    """The stepper's (acc + half + (odd & (acc >> s))) >> s is shift_round, ties included."""
    values = [*range(-600, 601), *(v << 60 for v in range(-9, 10)), (1 << 70) + (1 << 39)]
    for shift in range(1, 9):
        half, odd = _rounding_constants(shift, rounding)
        got = [(v + half + (odd & (v >> shift))) >> shift for v in values]
        assert got == [shift_round(v, shift, rounding) for v in values], shift
    with pytest.raises(ValueError, match="unknown rounding"):
        _rounding_constants(3, "nearest")  # type: ignore[arg-type]
