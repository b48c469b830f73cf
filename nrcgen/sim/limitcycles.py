"""Limit cycles, dead bands and the truncation offset of the quantized controller.

Runs of the bit-true controller with constant inputs, alone (:func:`run_open_loop`) and in
the loop with the ZOH plant (:func:`run_closed_loop`, the stepping of
:func:`nrcgen.sim.closedloop.simulate_closed_loop`), and a period detector on the full integer
state (every node value of a sample; with the previous sample's values it is the whole
controller state): after ``samples`` samples, the smallest period p <= ``max_period`` with
which the last ``window`` states repeat. p = 1 is a fixed point, p > 1 a limit cycle;
amplitude is the command's peak-to-peak in LSB, ``float_deviation_lsb`` the last command
minus the float engine's (same inputs; a fixed point away from the float one is a dead
band). In closed loop the plant state is a float: the orbit is that of the integer
controller state and the ADC code.

The truncation offset: floor rounding has a mean error of -1/2 LSB (of each rounded node,
exactly -(1 - 2^-s)/2 for s discarded bits and uniformly spread residues); in the inner
loop u = -C_d(y) + eps, y = G u, the DC gain from the command's rounding to the command is
1/(1 - gamma_eff): the near-integrator amplifies the bias. :func:`truncation_offset` runs
that loop (reference = measured, so the tracker sees zero) with a zero-mean ADC dither
that spreads the residues (from rest with zero input every product is 0 and the controller
stays exactly at the zero state: the bias needs excitation), for truncate and
round-half-even, and compares the mean command with the prediction: the float loop driven
by the mean rounding error of every node.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from nrcgen.controller.program import INPUTS, OUTPUT
from nrcgen.fixed.arithmetic import Overflow, Rounding, requantize
from nrcgen.fixed.quantize import FixedDesign, quantize
from nrcgen.sim import native
from nrcgen.sim.closedloop import simulate_closed_loop
from nrcgen.sim.engine import rounding_shifts
from nrcgen.sim.native import Implementation

SAMPLES = 20000
WINDOW = 1000
MAX_PERIOD = 200
DITHER_LSB = 8  # +- codes of uniform ADC dither for the offset runs
DITHER_SEED = 20240610


#: A record of states: one value (or tuple) per sample, or (samples, components) rows.
States = Sequence[Any] | np.ndarray


def find_period(states: States, window: int = WINDOW, max_period: int = MAX_PERIOD) -> int | None:
    """Smallest p <= max_period with states[t] == states[t - p] over the last ``window``.

    1: a fixed point; None: neither within the record (or the record is too short).
    """
    n = len(states)
    if isinstance(states, np.ndarray):  # rows of integer states: compare whole blocks
        for p in range(1, max_period + 1):
            if n < window + p:
                return None
            if np.array_equal(states[n - window :], states[n - window - p : n - p]):
                return p
        return None
    for p in range(1, max_period + 1):
        if n < window + p:
            return None
        if all(states[t] == states[t - p] for t in range(n - window, n)):
            return p
    return None


def classify(
    states: States,
    command: Sequence[int],
    window: int,
    max_period: int,
    names: Sequence[str] | None = None,
) -> dict[str, Any]:
    """{kind, period, amplitude_lsb (command peak-to-peak), command_last, command_mean_lsb,
    moving (per state component that moves over the window: its peak-to-peak in LSB)}."""
    period = find_period(states, window, max_period)
    tail = [int(c) for c in command[-window:]]
    kind = "none" if period is None else ("fixed point" if period == 1 else "limit cycle")
    moving: dict[str, int] = {}
    if names is not None and len(states):
        tail_states = np.asarray(states[-window:], dtype=np.int64)
        spread = tail_states.max(axis=0) - tail_states.min(axis=0)
        for i, name in enumerate(names):
            if spread[i]:
                moving[name] = int(spread[i])
    return {
        "kind": kind,
        "period": period,
        "amplitude_lsb": max(tail) - min(tail) if tail else 0,
        "command_last": tail[-1] if tail else 0,
        "command_mean_lsb": float(np.mean(tail)) if tail else 0.0,
        "moving": moving,
    }


def run_open_loop(
    fixed: FixedDesign,
    reference: Sequence[int],
    measured: Sequence[int],
    implementation: Implementation = "auto",
) -> tuple[np.ndarray, list[int]]:
    """(state per sample, command codes) of the controller alone."""
    loop = native.choose_bittrue_loop(fixed, len(reference), implementation)
    run = loop(fixed, reference, measured, trace=True)
    assert run.trace is not None
    return run.trace, run.command.tolist()


@dataclass
class CycleRun:
    """A closed-loop run: controller state per sample, command codes, rounding statistics."""

    states: np.ndarray  # (samples, 2 + nodes) int64: reference, measured, node values
    command: list[int]
    mean_residue_lsb: dict[str, float]  # per rounded node: mean (rounded - exact), its LSB
    active: dict[str, int]


def dither_codes(samples: int, dither_lsb: int, seed: int = DITHER_SEED) -> np.ndarray:
    """Uniform integer ADC dither in [-dither_lsb, dither_lsb], one per sample (seeded)."""
    rng = np.random.default_rng(seed)
    return rng.integers(-dither_lsb, dither_lsb, size=samples, endpoint=True).astype(np.int32)


def run_closed_loop(
    fixed: FixedDesign,
    reference: Sequence[int],
    inner_only: bool = False,
    dither_lsb: int = 0,
    seed: int = DITHER_SEED,
    implementation: Implementation = "auto",
) -> CycleRun:
    """The bit-true controller in the loop with the ZOH plant (as simulate_closed_loop).

    ``reference``: raw codes. ``inner_only``: the reference input gets the measured code
    (the tracker sees zero error: the damping loop alone). ``dither_lsb``: uniform integer
    noise in [-d, d] added to the ADC code (a seeded generator, one draw per sample).
    ``implementation``: ``reference`` (Python), ``fast`` (the C loop kernel), ``auto``.
    """
    noise = dither_codes(len(reference), dither_lsb, seed) if dither_lsb else None
    loop = native.choose_bittrue_loop(fixed, len(reference), implementation)
    run = loop(fixed, reference, dither=noise, inner_only=inner_only, trace=True)
    count = max(len(reference), 1)
    shifts = rounding_shifts(fixed)
    observed = len(reference) > 0  # nothing is observed in 0 samples
    means = {k: v / 2.0 ** shifts[k] / count for k, v in run.residue_sum.items() if observed}
    active = {k: v for k, v in run.active.items() if observed}
    assert run.trace is not None
    return CycleRun(run.trace, run.command.tolist(), means, active)


def _with_rounding(fixed: FixedDesign, rounding: Rounding) -> FixedDesign:
    """The design quantized with another rounding mode; truncation gets twice the budget
    (its command rounding takes 1 LSB instead of 1/2: the internal shares stay the same)."""
    design = fixed.design
    fp = design.fixed_point
    # model_copy does not validate: the member itself goes in, never its string
    mode = Rounding(rounding)
    if fp.rounding is mode:
        return fixed
    budget = fp.error_budget_lsb
    truncate = Rounding.TRUNCATE
    if mode is truncate and fp.rounding is not truncate:
        budget *= 2.0
    elif fp.rounding is truncate and mode is not truncate:
        budget /= 2.0
    new_fp = fp.model_copy(update={"rounding": mode, "error_budget_lsb": budget})
    # the sections do not depend on the fixed-point settings: the same discretization
    other = design.model_copy(update={"fixed_point": new_fp})
    return quantize(dataclasses.replace(fixed.discrete, design=other))


def uniform_bias_lsb(fixed: FixedDesign, active: dict[str, int] | None = None) -> dict[str, float]:
    """Mean rounding error (node LSB) of every rounded node if its residues are uniform.

    Truncation -(1 - 2^-s)/2 for s discarded bits, round-half-up +2^-s/2, half-even 0.
    ``active``: nodes never active in a run (always zero) get 0.
    """
    out = {}
    for name, shift in rounding_shifts(fixed).items():
        if active is not None and not active.get(name):
            continue
        if fixed.rounding is Rounding.TRUNCATE:
            out[name] = -0.5 * (1.0 - 2.0**-shift)
        elif fixed.rounding is Rounding.ROUND_HALF_UP:
            out[name] = 0.5 * 2.0**-shift
        else:
            out[name] = 0.0
    return out


def predicted_offset(
    fixed: FixedDesign,
    samples: int,
    bias_lsb: dict[str, float],
    inner_only: bool = True,
    implementation: Implementation = "auto",
) -> np.ndarray:
    """Command (value units) of the float loop driven only by constant rounding errors.

    The same schedule and quantized coefficients as the float engine
    (:func:`nrcgen.sim.engine.float_plan`), the ZOH plant, no ADC quantization, no command
    saturation, zero reference; each rounded node adds ``bias_lsb`` of its LSB.
    """
    bias = {name: b * float(fixed.node(name).fmt.lsb) for name, b in bias_lsb.items()}
    loop = native.choose_float_loop(fixed, implementation)
    run = loop(
        fixed, None, samples=samples, direct=True, inner_only=inner_only, saturate=False, bias=bias
    )
    return run.command


def truncation_offset(
    fixed: FixedDesign,
    samples: int = SAMPLES,
    window: int = WINDOW * 5,
    dither_lsb: int = DITHER_LSB,
    implementation: Implementation = "auto",
) -> dict[str, Any]:
    """Mean command (LSB) over the last ``window`` samples of the dithered inner loop.

    For truncate and round-half-even (the same dither sequence): the measured mean, the
    prediction with uniform residues (:func:`uniform_bias_lsb`) and with the residues'
    measured means (what the linear propagation alone predicts), and the DC asymptote of
    the command's own bias, bias/(1 - gamma_eff).
    """
    lsb = float(fixed.command_format.lsb)
    zeros = [0] * samples
    out: dict[str, Any] = {"samples": samples, "window": window, "dither_lsb": dither_lsb}
    for mode in (Rounding.TRUNCATE, Rounding.ROUND_HALF_EVEN):
        variant = _with_rounding(fixed, mode)
        run = run_closed_loop(
            variant, zeros, inner_only=True, dither_lsb=dither_lsb, implementation=implementation
        )
        uniform = uniform_bias_lsb(variant, run.active)
        gamma = variant.gamma_effective
        # gamma_eff >= 1 (an accepted unstable inner loop): no DC gain, the bias diverges
        amplification = 1.0 / (1.0 - gamma) if gamma < 1.0 else None
        bias_cmd = uniform.get(OUTPUT, 0.0)

        def window_mean(bias: dict[str, float], variant: FixedDesign = variant) -> float:
            offset = predicted_offset(variant, samples, bias, implementation=implementation)
            return float(np.mean(offset[-window:])) / lsb

        out[mode.value] = {
            "gamma_effective": gamma,
            "amplification": amplification,
            "command_bias_lsb": bias_cmd,
            "command_dc_asymptote_lsb": (
                None if amplification is None else bias_cmd * amplification if bias_cmd else 0.0
            ),
            "uniform_bias_lsb": uniform,
            "measured_bias_lsb": run.mean_residue_lsb,
            "measured_mean_lsb": float(np.mean(run.command[-window:])),
            "predicted_mean_lsb": window_mean(uniform),
            "predicted_from_measured_bias_lsb": window_mean(run.mean_residue_lsb),
        }
    t, r = out["truncate"], out["round-half-even"]
    out["measured_difference_lsb"] = t["measured_mean_lsb"] - r["measured_mean_lsb"]
    out["predicted_difference_lsb"] = t["predicted_mean_lsb"] - r["predicted_mean_lsb"]
    out["predicted_from_measured_bias_difference_lsb"] = (
        t["predicted_from_measured_bias_lsb"] - r["predicted_from_measured_bias_lsb"]
    )
    return out


def limit_cycles(
    fixed: FixedDesign,
    samples: int = SAMPLES,
    window: int = WINDOW,
    max_period: int = MAX_PERIOD,
    levels: Sequence[float] = (0.0, 1.0 / 64),
    offset: bool = True,
    implementation: Implementation = "auto",
) -> dict[str, Any]:
    """Fixed points and limit cycles under constant inputs, alone and in the loop (JSON-ready).

    ``levels``: constant inputs as fractions of the reference full scale. Open loop: r = y =
    level (zero error), and a pulse of 1/8 full scale on both inputs then zero (the state
    left behind). Closed loop: constant reference, and a 1/8 full-scale step held then
    released to zero. Each case names its input codes (``reference_code``,
    ``measured_code``, or ``pulse_code`` for ``pulse_samples`` samples).
    ``offset``: add :func:`truncation_offset`.
    """
    ref = fixed.input_formats["reference"]
    names = [*INPUTS, *(n.name for n in fixed.nodes)]
    pulse = [round(ref.raw_max / 8)] * (samples // 10) + [0] * (samples - samples // 10)
    lsb = float(fixed.command_format.lsb)
    cases_open = []

    pulse_codes = {"pulse_code": pulse[0] if pulse else 0, "pulse_samples": samples // 10}

    def open_case(label: str, r: list[int], y: list[int], codes: dict[str, int]) -> dict[str, Any]:
        states, command = run_open_loop(fixed, r, y, implementation)
        floating = (
            float(native.choose_float_loop(fixed, implementation)(fixed, r, y).command[-1]) / lsb
        )
        found = classify(states, command, window, max_period, names)
        deviation = {"float_deviation_lsb": found["command_last"] - floating}
        return {"input": label} | codes | found | deviation

    def closed_case(label: str, r: list[int], codes: dict[str, int]) -> dict[str, Any]:
        loop = run_closed_loop(fixed, r, implementation=implementation)
        values = np.asarray(r, dtype=float) * float(ref.lsb)
        run = simulate_closed_loop(fixed, values, "float", implementation=implementation)
        floating = float(run.command[-1]) / lsb
        found = classify(loop.states, loop.command, window, max_period, names)
        deviation = {"float_deviation_lsb": found["command_last"] - floating}
        return {"reference": label} | codes | found | deviation

    meas = fixed.input_formats["measured"]

    def measured_codes(codes: list[int]) -> list[int]:  # the same values, measured format
        return [
            requantize(c, ref.frac, meas, Rounding.ROUND_HALF_EVEN, Overflow.SATURATE)[0]
            for c in codes
        ]

    for level in levels:
        code = round(level * ref.raw_max)
        (y_code,) = measured_codes([code])
        constant = {"reference_code": code, "measured_code": y_code}
        cases_open.append(
            open_case(f"r = y = {code}", [code] * samples, [y_code] * samples, constant)
        )
    cases_open.append(open_case("pulse then zero", pulse, measured_codes(pulse), pulse_codes))
    cases_closed = []
    for level in levels:
        code = round(level * ref.raw_max)
        cases_closed.append(closed_case(f"{code}", [code] * samples, {"reference_code": code}))
    cases_closed.append(closed_case("step then zero", pulse, pulse_codes))
    out: dict[str, Any] = {
        "rounding": fixed.rounding.value,
        "samples": samples,
        "window": window,
        "max_period": max_period,
        "gamma_effective": fixed.gamma_effective,
        "open_loop": cases_open,
        "closed_loop": cases_closed,
    }
    if offset:
        out["truncation_offset"] = truncation_offset(fixed, implementation=implementation)
    return out
