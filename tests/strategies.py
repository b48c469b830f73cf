"""Random valid designs (as YAML dicts for :func:`tests.conftest.design_from`).

One generator, two drivers: :func:`designs` is the hypothesis strategy (CI: shrinking,
derandomized runs), :func:`random_design` draws the same distribution from a plain
:class:`random.Random` (``bench/soak.py``). The generator only asks a :class:`Draw` for
numbers, so both see exactly the same design logic.

Every design passes the validator: all frequencies lie below 0.9 x Nyquist, gamma <= 1,
``df1`` comes with ``accept.unstable_inner_loop`` (round-to-nearest DF1 coefficients may
give gamma_eff >= 1), ZOH never gets ``allpass``. Some designs are still refused by
:func:`nrcgen.fixed.quantize.quantize` or :func:`nrcgen.codegen.render` (error
budget, node or accumulator too wide): :func:`classify_refusal` names the reason for the counts.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from typing import Any, Protocol, TypeVar

from hypothesis import strategies as st

T = TypeVar("T")

SAMPLE_TIMES_S = (20e-6, 30e-6, 50e-6, 100e-6)
METHODS = ("tustin", "zoh", "matched")
STRUCTURES = ("auto", "split", "df1")
ROUNDINGS = ("truncate", "round-half-up", "round-half-even")
OVERFLOWS = ("saturate", "wrap")
#: Highest frequency of the design as a fraction of Nyquist (the validator wants < 1).
NYQUIST_FRACTION = 0.9


class Draw(Protocol):
    """The numbers the design generator needs."""

    def real(self, low: float, high: float) -> float: ...

    def integer(self, low: int, high: int) -> int: ...

    def choice(self, options: Sequence[T]) -> T: ...

    def boolean(self, p_true: float = 0.5) -> bool: ...


class HypothesisDraw:
    """:class:`Draw` on a hypothesis ``draw`` (inside :func:`hypothesis.strategies.composite`)."""

    def __init__(self, draw: Callable[[st.SearchStrategy[Any]], Any]) -> None:
        self._draw = draw

    def real(self, low: float, high: float) -> float:
        return float(self._draw(st.floats(low, high, allow_nan=False, allow_infinity=False)))

    def integer(self, low: int, high: int) -> int:
        return int(self._draw(st.integers(low, high)))

    def choice(self, options: Sequence[T]) -> T:
        return self._draw(st.sampled_from(options))

    def boolean(self, p_true: float = 0.5) -> bool:
        # hypothesis has no weighted booleans: an integer draw gives the weight (and shrinks
        # toward False, the simpler design)
        return self._draw(st.integers(0, 999)) >= round(1000 * (1.0 - p_true))


class RandomDraw:
    """:class:`Draw` on :class:`random.Random` (reproducible from its seed)."""

    def __init__(self, rng: random.Random) -> None:
        self._rng = rng

    def real(self, low: float, high: float) -> float:
        return self._rng.uniform(low, high)

    def integer(self, low: int, high: int) -> int:
        return self._rng.randint(low, high)

    def choice(self, options: Sequence[T]) -> T:
        return self._rng.choice(list(options))

    def boolean(self, p_true: float = 0.5) -> bool:
        return self._rng.random() < p_true


def _log_uniform(draw: Draw, low: float, high: float) -> float:
    return math.exp(draw.real(math.log(low), math.log(high)))


def _format(draw: Draw, low_word: int, high_word: int) -> dict[str, Any]:
    word = draw.integer(low_word, high_word)
    return {"signed": True, "word": word, "integer": draw.integer(1, min(6, word))}


def _plant(draw: Draw, ts: float, top_hz: float, f1: float) -> dict[str, Any]:
    modes = [{"freq_hz": f1, "zeta": draw.real(0.005, 0.05)}]
    for _ in range(draw.integer(0, 2)):
        modes.append(
            {
                "freq_hz": _log_uniform(draw, 1.05 * f1, top_hz),
                "zeta": draw.real(0.005, 0.05),
                "weight": draw.real(0.01, 0.5),
            }
        )
    plant: dict[str, Any] = {"gain": _log_uniform(draw, 0.3, 3.0), "modes": modes}
    if draw.boolean(0.5):
        plant["actuator_hz"] = _log_uniform(draw, 0.8 * f1, top_hz)
    if draw.boolean(0.5):  # whole samples or a fractional delay, 0..5 samples
        samples = draw.integer(0, 5) if draw.boolean(0.5) else draw.real(0.0, 5.0)
        plant["delay_s"] = samples * ts
    return plant


def _damping(draw: Draw, gain: float, f1: float, top_hz: float, n: float) -> dict[str, Any]:
    gamma = 1.0 if draw.boolean(0.3) else draw.real(0.3, 1.0)
    damping: dict[str, Any] = {"n": n}
    if draw.boolean(0.5):
        damping["gamma"] = gamma
    else:
        damping["k"] = gamma / gain  # k * gain may round 1 ulp above 1: within tolerance
    if draw.boolean(0.3):
        damping["taming_l"] = draw.real(2.0, max(2.0, min(10.0, top_hz / f1)))
        if damping["taming_l"] * f1 >= top_hz:
            del damping["taming_l"]
    return damping


def _tracking(draw: Draw, f1: float, top_hz: float) -> dict[str, Any]:
    tracking: dict[str, Any] = {"kp": _log_uniform(draw, 0.05, 2.0)}
    if draw.boolean(0.7):
        tracking["wi_hz"] = _log_uniform(draw, 2.0, min(100.0, top_hz))
    notches = []
    for _ in range(draw.integer(0, 2)):
        notches.append(
            {
                "freq_hz": _log_uniform(draw, 0.8 * f1, top_hz),
                "q_num": _log_uniform(draw, 0.5, 15.0),
                "q_den": _log_uniform(draw, 0.5, 15.0),
            }
        )
    if notches:
        tracking["notches"] = notches
    if draw.boolean(0.5):
        tracking["lowpass_hz"] = _log_uniform(draw, min(f1, top_hz), top_hz)
    return tracking


def _fixed_point(draw: Draw) -> tuple[dict[str, Any], str]:
    rounding = draw.choice(ROUNDINGS)
    structure = draw.choice(STRUCTURES)
    fixed: dict[str, Any] = {
        "reference": _format(draw, 8, 32),
        "measured": _format(draw, 8, 32),
        "command": _format(draw, 8, 32),
        "coefficients": {"word": draw.integer(12, 40)},
        "signals": {"max_word": draw.choice((40, 48, 56))},
        "rounding": rounding,
        "overflow": draw.choice(OVERFLOWS),
        # truncation's command rounding alone takes 1 LSB: its budget must exceed that
        "error_budget_lsb": draw.choice(
            (1.5, 2.0, 4.0) if rounding == "truncate" else (0.75, 1.0, 2.0)
        ),
        "nrc_structure": structure,
    }
    if draw.boolean(0.2):
        ref_full = 2.0 ** (fixed["reference"]["integer"] - 1)
        meas_full = 2.0 ** (fixed["measured"]["integer"] - 1)
        fixed["input_bounds"] = {
            "reference": draw.real(0.1, 1.0) * ref_full,
            "measured": draw.real(0.1, 1.0) * meas_full,
        }
    return fixed, structure


def build_design(draw: Draw, name: str = "rand") -> dict[str, Any]:
    """One valid design dict (every frequency below 0.9 x Nyquist, gamma <= 1)."""
    ts = draw.choice(SAMPLE_TIMES_S)
    top_hz = NYQUIST_FRACTION * 0.5 / ts
    n = draw.real(1.0, 6.0)
    f1 = _log_uniform(draw, min(100.0, top_hz / n / 2), min(3000.0, top_hz / n))
    plant = _plant(draw, ts, top_hz, f1)
    fixed_point, structure = _fixed_point(draw)
    data: dict[str, Any] = {
        "name": name,
        "sample_time_s": ts,
        "plant": plant,
        "damping": _damping(draw, plant["gain"], f1, top_hz, n),
        "tracking": _tracking(draw, f1, top_hz),
        "discretization": {"method": draw.choice(METHODS)},
        "fixed_point": fixed_point,
    }
    if structure == "df1":
        data["accept"] = {"unstable_inner_loop": True}
    return data


@st.composite
def designs(draw: Callable[[st.SearchStrategy[Any]], Any]) -> dict[str, Any]:
    """Hypothesis strategy of valid design dicts."""
    return build_design(HypothesisDraw(draw))


def random_design(rng: random.Random, name: str = "rand") -> dict[str, Any]:
    """The same distribution from a plain random generator (soak runs)."""
    return build_design(RandomDraw(rng), name)


def classify_refusal(message: str) -> str:
    """A short key for a QuantizationError message (refusal counts)."""
    if message.startswith("fixed_point.signals.max_word"):
        return "rounded node too wide"
    if message.startswith("fixed_point.error_budget_lsb"):
        return "budget infeasible"
    if "to stay exact" in message:
        return "exact node too wide"
    if "accumulator" in message:
        return "C accumulator too wide"
    if "gamma_eff" in message or "unit circle" in message:
        return "unstable quantized loop"
    if message.startswith("hardware.architecture: shared-mac:"):
        return "shared-mac cannot compute it"
    if "clock" in message:
        return "HDL latency over the cycle budget"
    return "other: " + message[:60]


def bank_entries(draw: Draw, data: dict[str, Any]) -> list[dict[str, Any]]:
    """1 to 3 coefficient banks (2 to 4 banks with the nominal) for a design dict: each a
    partial damping (n scaled, gamma or k scaled down) and/or tracking (kp, wi_hz,
    lowpass_hz scaled) override within the validator's ranges (a change that puts a corner
    beyond 0.9 x Nyquist is dropped)."""
    top_hz = NYQUIST_FRACTION * 0.5 / data["sample_time_s"]
    f1 = data["plant"]["modes"][0]["freq_hz"]
    nominal_d, nominal_t = data["damping"], data["tracking"]
    entries = []
    for index in range(draw.integer(1, 3)):
        damping: dict[str, Any] = {}
        tracking: dict[str, Any] = {}
        if draw.boolean(0.7):
            n = nominal_d["n"] * draw.real(0.6, 1.6)
            if 1.0 <= n and n * f1 < top_hz and ("taming_l" not in nominal_d or n < 50):
                damping["n"] = n
        if draw.boolean(0.3):
            key = "gamma" if "gamma" in nominal_d else "k"
            damping[key] = nominal_d[key] * draw.real(0.8, 1.0)
        if draw.boolean(0.6):
            tracking["kp"] = min(max(nominal_t["kp"] * draw.real(0.6, 1.5), 0.05), 2.0)
        if "wi_hz" in nominal_t and draw.boolean(0.3):
            tracking["wi_hz"] = min(nominal_t["wi_hz"] * draw.real(0.5, 2.0), top_hz)
        if "lowpass_hz" in nominal_t and draw.boolean(0.3):
            tracking["lowpass_hz"] = min(nominal_t["lowpass_hz"] * draw.real(0.7, 1.4), top_hz)
        entry: dict[str, Any] = {"name": f"b{index + 1}"}
        if damping:
            entry["damping"] = damping
        if tracking:
            entry["tracking"] = tracking
        if len(entry) == 1:  # no change drawn: a different kp at least
            entry["tracking"] = {"kp": min(max(nominal_t["kp"] * 0.8, 0.05), 2.0)}
        entries.append(entry)
    return entries


@st.composite
def banked_designs(draw: Callable[[st.SearchStrategy[Any]], Any]) -> dict[str, Any]:
    """Hypothesis strategy of valid design dicts with 2 to 4 coefficient banks."""
    source = HypothesisDraw(draw)
    data = build_design(source)
    data["banks"] = bank_entries(source, data)
    return data
