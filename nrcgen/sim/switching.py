"""Coefficient banks in the loop: the transient of a bank switch, bit-true, with the plant.

The closed loop of :mod:`nrcgen.sim.closedloop` (the exact ZOH plant, the ADC, the DAC
word) with the bit-true controller switching coefficient banks at given samples
(:meth:`~nrcgen.sim.engine.BitTrueStepper.select`: the state is kept, the next sample runs
the new bank's coefficients on it; issue 17, docs/banks.md). Each switch is measured
against the run that does not make it: the same run up to the sample before the switch,
then staying in the bank it leaves (:class:`BankSwitch`), so what the figures show is the
switch's own effect, not the reference's or a start-up transient.

:func:`bank_round_trips` is what a build reports (report.json ``banks.switching``): per
bank b >= 1 the round trip nominal -> b -> nominal on a sine reference, each switch once
the loop is near its steady state, and for the bank with the largest jump the same trip
coming back after the dwell (the shortest time between two switches the range proof
covers, :func:`nrcgen.fixed.banks.dwell_samples`: the second switch lands in the first
one's transient).

Why a sine and not a step: after a step the loop's states sit at their DC equilibrium,
which banks that keep the DC gains share (the NRC's all-pass form keeps its DC gain -k,
the integrator holds the command): such a switch is bumpless (p621's n banks: at most
2 LSB, the rounding's own noise). A scan keeps every state moving, and the bank's other
coefficients then act on a state its own loop would not be in: the case a user who
switches while scanning meets. The sine is the report's first tracking trace (1/8 of the
+-3 dB bandwidth, well inside the band) at the default amplitude (a quarter of the
reference full scale). The runs are noise-free: the transient of the switch alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from nrcgen.errors import NrcgenError
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.sim import closedloop, loops
from nrcgen.sim.closedloop import ClosedLoopResult
from nrcgen.sim.engine import BitTrueStepper

Array = np.ndarray

#: A segment of a round trip (before the first switch, between the two, after the second)
#: lasts until the slowest pole of the sampled dual loop of the bank it runs has decayed by
#: this factor, and at least SWITCH_SEGMENT_PERIODS periods of the sine, at most
#: SWITCH_SEGMENT_MAX samples (p621: 1659 samples, 50 ms). Each switch is compared with
#: the run without it, which shares everything before it, so what is left of the start's
#: transient cancels in the figures: the decay only says how near the steady state the
#: switch comes.
SWITCH_SETTLE_DECAY = 1e-2
SWITCH_SEGMENT_PERIODS = 4
SWITCH_SEGMENT_MAX = 4000


@dataclass(frozen=True)
class BankSwitch:
    """One switch of a :class:`SwitchingTransient`, against the run that does not make it.

    ``sample``: the first sample run with ``to_bank`` (t = sample T); the window is
    ``sample`` .. ``end`` - 1 (up to the next switch or the end of the record). With u the
    switched run's command codes and v those of the run that stays in ``from_bank`` from
    ``sample`` on (the same run before it: u[k] = v[k] for k < sample):

    * ``bump_lsb`` = u[sample] - v[sample]: what the new coefficients change in the command
      at the switch's own sample (the same state, the same inputs);
    * ``jump_lsb`` = max over the window of |(u[k] - u[k-1]) - (v[k] - v[k-1])|: the
      largest step of the command beyond the step the loop takes at that sample without
      the switch (at k = sample it is |bump_lsb|, later the transient's own steps);
    * ``slew_lsb``, ``stay_slew_lsb``: max over the window of |u[k] - u[k-1]| and of
      |v[k] - v[k-1]|, the command's largest step with and without the switch.
    """

    sample: int
    end: int
    from_bank: int
    to_bank: int
    bump_lsb: int
    jump_lsb: int
    slew_lsb: int
    stay_slew_lsb: int


@dataclass(frozen=True)
class SwitchingTransient:
    """A closed-loop run switching banks: ``result`` (bit-true, from rest), ``banks`` the
    bank of every sample, ``switches`` (sample order) and per switch ``stay_codes``: the
    command codes of the run without it (v of :class:`BankSwitch`, samples 0 .. end - 1)."""

    result: ClosedLoopResult
    banks: Array
    switches: tuple[BankSwitch, ...]
    stay_codes: tuple[Array, ...]

    @property
    def command_change_lsb(self) -> Array:
        """u - v per sample, v the run without the latest switch: 0 before the first."""
        codes = self.result.command_codes
        assert codes is not None
        out = np.zeros(codes.size, dtype=np.int64)
        for switch, stay in zip(self.switches, self.stay_codes, strict=True):
            part = slice(switch.sample, switch.end)
            out[part] = codes[part] - stay[part]
        return out

    @property
    def worst(self) -> BankSwitch | None:
        """The switch with the largest ``jump_lsb`` (the first on a tie)."""
        return max(self.switches, key=lambda s: s.jump_lsb, default=None)


def _sequence(fixed: FixedDesign, samples: int, switches: Sequence[tuple[int, int]]) -> Array:
    """The bank of every sample: 0 from the start, each (sample, bank) from its sample on."""
    banks = np.zeros(samples, dtype=np.int64)
    previous, current = 0, 0
    for sample, bank in switches:
        if not 0 <= bank < fixed.bank_count:
            raise NrcgenError(
                f"switch at sample {sample}: bank {bank} is not one of the design's "
                f"{fixed.bank_count} banks (0..{fixed.bank_count - 1})"
            )
        if not previous < sample < samples:
            raise NrcgenError(
                f"switch at sample {sample}: switches must come in order, after sample "
                f"{previous} and before the end of the record ({samples} samples)"
            )
        if bank == current:
            raise NrcgenError(f"switch at sample {sample}: the loop already runs bank {bank}")
        banks[sample:] = bank
        previous, current = sample, bank
    return banks


def _max_step(codes: Array, start: int, end: int) -> int:
    """max |c[k] - c[k-1]| over start <= k < end (start >= 1)."""
    return int(np.max(np.abs(np.diff(codes[start - 1 : end]))))


Switches = tuple[tuple[int, int], ...]


class _Runs:
    """Bit-true loop runs on one reference (codes), by their switches, each computed once:
    a run of fewer samples is a longer one's prefix (the loop is causal and starts from
    rest), so a stay run, a probe and a round trip sharing switches share one run."""

    def __init__(self, fixed: FixedDesign, reference: Array) -> None:
        self.fixed = fixed
        fmt = fixed.input_formats["reference"]
        self.reference, _ = closedloop.to_codes(reference, fmt)
        scaled = np.rint(reference * 2.0**fmt.frac)  # as to_codes rounds
        #: the samples whose reference value saturated its format
        self.saturated = (scaled < fmt.raw_min) | (scaled > fmt.raw_max)
        self._runs: dict[Switches, loops.LoopRun] = {}

    def run(self, switches: Switches, samples: int) -> loops.LoopRun:
        """The run with ``switches`` over exactly ``samples`` samples (events: its own)."""
        banks = _sequence(self.fixed, samples, switches)
        run = loops.reference_bittrue_loop(
            self.fixed, self.reference[:samples], observe=False, banks=banks.tolist()
        )
        kept = self._runs.get(switches)
        if kept is None or kept.command.size < samples:
            self._runs[switches] = run
        return run

    def codes(self, switches: Switches, samples: int) -> tuple[Array, Array]:
        """(command, measured) codes of the first ``samples`` samples of that run."""
        kept = self._runs.get(switches)
        if kept is None or kept.command.size < samples:
            kept = self.run(switches, samples)
        return (
            kept.command[:samples].astype(np.int64),
            kept.measured[:samples].astype(np.int64),
        )

    def bumps(self, switches: Switches, bank: int, start: int, stop: int) -> Array:
        """Per sample k, start <= k < stop, of the run with ``switches``: the command the
        controller would give at k switched to ``bank`` at k (the same state and inputs,
        :meth:`~nrcgen.sim.engine.BitTrueStepper.copy`) minus the one it gives."""
        command, measured = self.codes(switches, stop)
        stepper = BitTrueStepper(self.fixed)
        changes = dict(switches)
        out = np.empty(stop - start, dtype=np.int64)
        for k in range(stop):
            if k in changes:
                stepper.select(changes[k])
            r, y = int(self.reference[k]), int(measured[k])
            if k >= start:
                twin = stepper.copy()
                twin.select(bank)
                out[k - start] = twin.step(r, y, False) - command[k]
            stepper.step(r, y, False)
        return out

    def transient(self, switches: Switches, samples: int) -> SwitchingTransient:
        """The :class:`SwitchingTransient` of ``switches`` over ``samples`` samples."""
        fixed = self.fixed
        run = self.run(switches, samples)
        ref_codes = self.reference[:samples]
        codes = run.command.astype(np.int64)
        lsb = float(fixed.command_format.lsb)
        saturated = int(np.count_nonzero(self.saturated[:samples]))
        result = closedloop.loop_result(
            fixed, "bittrue", ref_codes, run, codes * lsb, codes, saturated
        )
        banks = _sequence(fixed, samples, switches)
        out, stays = [], []
        for index, (sample, bank) in enumerate(switches):
            end = switches[index + 1][0] if index + 1 < len(switches) else samples
            stay, _ = self.codes(switches[:index], end)  # stays in the bank it leaves
            change = codes[:end] - stay  # 0 before the switch
            out.append(
                BankSwitch(
                    sample=sample,
                    end=end,
                    from_bank=int(banks[sample - 1]),
                    to_bank=bank,
                    bump_lsb=int(change[sample]),
                    jump_lsb=_max_step(change, sample, end),
                    slew_lsb=_max_step(codes, sample, end),
                    stay_slew_lsb=_max_step(stay, sample, end),
                )
            )
            stays.append(stay)
        return SwitchingTransient(result, banks, tuple(out), tuple(stays))


def switching_transient(
    fixed: FixedDesign, reference: npt.ArrayLike, switches: Sequence[tuple[int, int]]
) -> SwitchingTransient:
    """The bit-true closed loop (:func:`nrcgen.sim.closedloop.simulate_closed_loop`'s: the
    ZOH plant, ADC, DAC, from rest, no noise) on ``reference`` (physical values at t_k =
    k T) starting in bank 0 and switching to ``bank`` at each (``sample``, ``bank``) of
    ``switches`` (in sample order, each to another bank than the one running), and per
    switch the run without it (:class:`BankSwitch`). The Python loop
    (:func:`nrcgen.sim.loops.reference_bittrue_loop`) runs it: the C kernels take no bank
    sequence."""
    values = np.array(reference, dtype=float).ravel()
    if not np.all(np.isfinite(values)):
        raise NrcgenError("reference: every value must be finite")
    plan = tuple((int(sample), int(bank)) for sample, bank in switches)
    _sequence(fixed, values.size, plan)  # refused before anything runs
    return _Runs(fixed, values).transient(plan, values.size)


def bank_loop(fixed: FixedDesign, bank: int) -> FixedDesign:
    """Bank ``bank``'s quantized design closing ``fixed``'s loop (its plant: a
    computational delay, a measured plant's model, as the time domain runs it)."""
    if bank == 0:
        return fixed
    own = fixed.bank(bank)
    return replace(own, design=own.design.model_copy(update={"plant": fixed.design.plant}))


def segment_samples(fixed: FixedDesign, bank: int, frequency_hz: float) -> int:
    """A round trip's segment in ``bank`` (:data:`SWITCH_SETTLE_DECAY`)."""
    ts = fixed.design.sample_time_s
    radius = closedloop.slowest_pole_radius(bank_loop(fixed, bank))
    if radius >= 1.0:  # no steady state to wait for (the analysis reports the loop)
        settle = SWITCH_SEGMENT_MAX
    elif radius == 0.0:
        settle = 1
    else:
        settle = math.ceil(math.log(SWITCH_SETTLE_DECAY) / math.log(radius))
    periods = math.ceil(SWITCH_SEGMENT_PERIODS / (frequency_hz * ts))
    return min(max(settle, periods), SWITCH_SEGMENT_MAX)


@dataclass(frozen=True)
class BankSwitching:
    """The switching transients a build reports (:func:`bank_round_trips`): the sine
    (``frequency_hz``, ``amplitude``), per bank b >= 1 its ``round_trips`` entry (0 -> b
    at steady state, b -> 0 at steady state), and ``dwell_trip``: the round trip of the
    bank with the largest jump coming back ``dwell_samples`` after the first switch."""

    frequency_hz: float
    amplitude: float
    dwell_samples: int
    bank_names: tuple[str, ...]
    command_lsb: float
    sample_time_s: float
    round_trips: tuple[SwitchingTransient, ...]
    dwell_trip: SwitchingTransient

    @property
    def worst(self) -> tuple[SwitchingTransient, BankSwitch]:
        """The trip and switch with the largest ``jump_lsb`` of all (round trips first)."""
        pairs = [
            (trip, switch)
            for trip in (*self.round_trips, self.dwell_trip)
            for switch in trip.switches
        ]
        return max(pairs, key=lambda pair: pair[1].jump_lsb)

    def _switch(self, switch: BankSwitch) -> dict[str, Any]:
        return {
            "sample": switch.sample,
            "time_s": switch.sample * self.sample_time_s,
            "from_bank": switch.from_bank,
            "from_name": self.bank_names[switch.from_bank],
            "to_bank": switch.to_bank,
            "to_name": self.bank_names[switch.to_bank],
            "window_samples": switch.end - switch.sample,
            "bump_lsb": switch.bump_lsb,
            "jump_lsb": switch.jump_lsb,
            "jump": switch.jump_lsb * self.command_lsb,
            "slew_lsb": switch.slew_lsb,
            "stay_slew_lsb": switch.stay_slew_lsb,
        }

    def _trip(self, trip: SwitchingTransient) -> dict[str, Any]:
        bank = trip.switches[0].to_bank
        return {
            "bank": bank,
            "name": self.bank_names[bank],
            "samples": int(trip.banks.size),
            "events": dict(trip.result.events),
            "switches": [self._switch(s) for s in trip.switches],
        }

    def to_dict(self) -> dict[str, Any]:
        """report.json's ``banks.switching`` (docs/report.md)."""
        trip, switch = self.worst
        return {
            "reference": "sine",
            "frequency_hz": self.frequency_hz,
            "amplitude": self.amplitude,
            "dwell_samples": self.dwell_samples,
            "round_trips": [self._trip(t) for t in self.round_trips],
            "dwell_round_trip": self._trip(self.dwell_trip),
            "worst": {
                "trip": "dwell_round_trip" if trip is self.dwell_trip else "round_trips",
                "bank": trip.switches[0].to_bank,
                "name": self.bank_names[trip.switches[0].to_bank],
                **self._switch(switch),
            },
        }


def _worst_instant(bumps: Array) -> int:
    """The offset of the largest |bump| (the first on a tie)."""
    return int(np.argmax(np.abs(bumps)))


def bank_round_trips(fixed: FixedDesign, frequency_hz: float | None = None) -> BankSwitching:
    """Every bank's round trip from the nominal and the worst one's after the dwell, on
    A sin(2 pi f t) (``frequency_hz`` default the first of
    :func:`nrcgen.sim.closedloop.trace_frequencies`, 1/8 of the +-3 dB bandwidth; A
    :func:`nrcgen.sim.closedloop.default_amplitude`).

    Bank b's trip: bank 0 for a segment (:func:`segment_samples`), then of the next P =
    ceil(1/(f T)) samples (one period of the sine) the one where switching to b changes
    the command most (the largest |bump|, each sample tried bit-true on the loop's state:
    :meth:`_Runs.bumps`) is the first switch; bank b for its segment, and of the next P
    samples the one where switching back changes it most is the second (bank b's segment
    at least the dwell: every switch the proof covers); bank 0's segment after it. The
    switch instants are the worst over the sine's phase: the bumps are the largest a
    switch at that amplitude and frequency makes (to the sample). The dwell
    trip: the bank with the largest jump, its first switch at the same sample, back to 0
    ``fixed.bank_dwell_samples`` later (the shortest interval the range proof covers)."""
    if fixed.bank_count < 2:
        raise NrcgenError("the design has no coefficient banks to switch between")
    ts = fixed.design.sample_time_s
    f = closedloop.trace_frequencies(fixed)[0] if frequency_hz is None else float(frequency_hz)
    amplitude = closedloop.default_amplitude(fixed)
    period = math.ceil(1.0 / (f * ts))
    dwell = fixed.bank_dwell_samples
    nominal = segment_samples(fixed, 0, f)
    # at least the dwell in a bank: every switch of a round trip is covered by the proof
    segments = [max(segment_samples(fixed, b, f), dwell) for b in range(1, fixed.bank_count)]
    longest = 2 * nominal + 2 * period + max(max(segments), dwell)
    sine = amplitude * np.sin(2.0 * math.pi * f * np.arange(longest) * ts)
    runs = _Runs(fixed, sine)
    runs.codes((), longest)  # every trip's stay before its first switch, at once
    trips, firsts = [], []
    for bank, segment in enumerate(segments, start=1):
        first = nominal + _worst_instant(runs.bumps((), bank, nominal, nominal + period))
        there = ((first, bank),)
        stay = first + segment
        runs.codes(there, stay + period + nominal)  # the probe's and the stay's run at once
        back = stay + _worst_instant(runs.bumps(there, 0, stay, stay + period))
        trips.append(runs.transient(((first, bank), (back, 0)), back + nominal))
        firsts.append(first)
    worst = max(range(len(trips)), key=lambda i: max(s.jump_lsb for s in trips[i].switches))
    first = firsts[worst]
    dwell_trip = runs.transient(((first, worst + 1), (first + dwell, 0)), first + dwell + nominal)
    return BankSwitching(
        frequency_hz=f,
        amplitude=amplitude,
        dwell_samples=dwell,
        bank_names=fixed.bank_names,
        command_lsb=float(fixed.command_format.lsb),
        sample_time_s=ts,
        round_trips=tuple(trips),
        dwell_trip=dwell_trip,
    )
