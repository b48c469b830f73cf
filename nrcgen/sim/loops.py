"""The closed loop one sample at a time in Python: the reference of the C loop kernels.

:func:`reference_bittrue_loop` and :func:`reference_float_loop` take the arguments of the
C kernels :func:`nrcgen.sim.native.kernel_bittrue_loop` /
:func:`nrcgen.sim.native.kernel_float_loop` and return the same :class:`LoopRun`, computed by
the Python engines
(:class:`~nrcgen.sim.engine.BitTrueStepper`, :class:`~nrcgen.sim.engine.FloatStepper`) and
:class:`~nrcgen.sim.plant.ZohPlant` with the operations of the C, in its order:
tests/test_native.py holds the two equal, position for position and code for code.
Where there is no compiler, or a design does not fit the generated C, these are what
:func:`nrcgen.sim.closedloop.simulate_closed_loop` and the limit-cycle analysis run; there is
no other sample loop with the plant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from nrcgen.controller.program import OUTPUT
from nrcgen.errors import NrcgenError
from nrcgen.fixed.arithmetic import FxFormat, Overflow, Rounding, requantize
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.sim.engine import (
    BitTrueStepper,
    FloatStepper,
    bank_switches,
    check_banks,
    rounding_shifts,
)
from nrcgen.sim.plant import PlantRows, ZohPlant, plant_rows

Codes = Sequence[int] | np.ndarray


@dataclass(frozen=True)
class LoopRun:
    """One run of a loop (a C kernel or its Python reference).

    ``position``: y(kT) before the ADC (None for the controller alone); ``measured``: the
    ADC (or given) codes; ``command``: raw command codes (bit-true) or values (float);
    ``events``: overflow/saturation counts per node (bit-true) or ``{"command": n}``
    (float); ``residue_sum``: per rounded node the sum of (rounded * 2^shift - exact), in
    2^-shift of the node's LSB; ``active``: per rounded node, samples with a nonzero
    accumulator; ``trace``: None or (n, 2 + nodes) int64 rows (reference, measured, nodes).
    """

    position: np.ndarray | None
    measured: np.ndarray
    command: np.ndarray
    events: dict[str, int]
    residue_sum: dict[str, int]
    active: dict[str, int]
    adc_saturated: int
    trace: np.ndarray | None = None


def as_reference_code(code: int, measured: FxFormat, reference: FxFormat) -> int:
    """The reference code of a measured code's value (nearest, ties to even, when the
    reference LSB is coarser), saturated to the reference format: r = y in value."""
    return requantize(code, measured.frac, reference, Rounding.ROUND_HALF_EVEN, Overflow.SATURATE)[
        0
    ]


class _Adc:
    """y -> the ADC code nearest y * 2^frac (ties to even), saturated and counted."""

    def __init__(self, fmt: FxFormat) -> None:
        self.scale = 2.0**fmt.frac
        self.low, self.high = fmt.raw_min, fmt.raw_max
        self.saturated = 0

    def code(self, y: float, dither: int = 0) -> int:
        scaled = y * self.scale  # y is finite (_position); its scaling may not be
        if not math.isfinite(scaled):
            raise NrcgenError("closed loop: the plant output is not finite")
        code = round(scaled) + dither
        if code > self.high or code < self.low:
            self.saturated += 1
            code = self.high if code > self.high else self.low
        return code


def _position(plant: ZohPlant) -> float:
    y = plant.position()
    if not math.isfinite(y):
        raise NrcgenError("closed loop: the plant output is not finite")
    return y


def reference_bittrue_loop(
    fixed: FixedDesign,
    reference: Codes,
    measured: Codes | None = None,
    plant: PlantRows | None = None,
    *,
    dither: Codes | None = None,
    sensor: npt.ArrayLike | None = None,
    disturbance: npt.ArrayLike | None = None,
    inner_only: bool = False,
    trace: bool = False,
    trace_last: int | None = None,
    observe: bool = True,
    banks: Sequence[int] | None = None,
) -> LoopRun:
    """The bit-true controller, observed at every node, alone on (reference, measured)
    codes or in the loop with ``plant`` (default: the design's ZOH plant): as
    :func:`nrcgen.sim.native.kernel_bittrue_loop` (same arguments, same result). ``observe``
    False: no rounding residues (``residue_sum``, ``active`` empty), at half the cost.
    ``banks``: the coefficient bank of every sample (None: bank 0; a switch keeps the
    state, :meth:`~nrcgen.sim.engine.BitTrueStepper.select`)."""
    n = len(reference)
    if measured is not None and len(measured) != n:
        raise ValueError("reference and measured must have the same length")
    if dither is not None and len(dither) != n:
        raise ValueError("dither must have one value per sample")
    check_banks(fixed, banks, n)
    switches = dict(bank_switches(banks))
    sensor_list, disturbance_list = _noise_lists(sensor, disturbance, n)
    stepper = BitTrueStepper(fixed)
    shifts = rounding_shifts(fixed) if observe else {}
    residue = dict.fromkeys(shifts, 0)
    active = dict.fromkeys(shifts, 0)

    def record(name: str, acc: int, value: int, shift: int) -> None:
        residue[name] += (value << shift) - acc
        active[name] += acc != 0

    if observe:
        stepper.observe_rounding = record
    meas_fmt, ref_fmt = fixed.input_formats["measured"], fixed.input_formats["reference"]
    zoh = ZohPlant(plant if plant is not None else plant_rows(fixed.design))
    adc = _Adc(meas_fmt)
    lsb_u = float(fixed.command_format.lsb)
    r_list = [int(r) for r in reference]
    y_given = None if measured is None else [int(y) for y in measured]
    noise = None if dither is None or measured is not None else [int(d) for d in dither]
    positions: list[float] = []
    codes: list[int] = []
    commands: list[int] = []
    trace_from = 0 if trace_last is None else max(n - trace_last, 0)
    rows: list[list[int]] = []
    step = stepper.step
    for k in range(n):
        if k in switches:
            stepper.select(switches[k])
        if y_given is not None:
            code = y_given[k]
        else:
            y = _position(zoh)
            positions.append(y)
            seen = y if sensor_list is None else y + sensor_list[k]
            code = adc.code(seen, noise[k] if noise is not None else 0)
        r = as_reference_code(code, meas_fmt, ref_fmt) if inner_only else r_list[k]
        out = step(r, code)
        codes.append(code)
        commands.append(out)
        if trace and k >= trace_from:
            rows.append(stepper.values)
        if y_given is None:
            held = out * lsb_u
            zoh.advance(held if disturbance_list is None else held + disturbance_list[k])
    width = len(stepper.names)
    return LoopRun(
        position=np.array(positions, dtype=float) if measured is None else None,
        measured=np.array(codes, dtype=np.int32),
        command=np.array(commands, dtype=np.int32),
        events=dict(stepper.events),
        residue_sum=residue,
        active=active,
        adc_saturated=adc.saturated,
        trace=np.array(rows, dtype=np.int64).reshape(len(rows), width) if trace else None,
    )


def checked_noise(
    sensor: npt.ArrayLike | None, disturbance: npt.ArrayLike | None, samples: int
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The per-sample sensor noise and disturbance (:mod:`nrcgen.sim.noise`) as contiguous
    float64 arrays (None stays None); ValueError unless each has one finite value per
    sample. Both implementations of the loops check their noise here."""
    out: list[np.ndarray | None] = []
    for name, values in (("sensor", sensor), ("disturbance", disturbance)):
        if values is None:
            out.append(None)
            continue
        array = np.ascontiguousarray(values, dtype=np.float64)
        if array.shape != (samples,):
            raise ValueError(f"{name} must have one value per sample")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} must be finite")
        out.append(array)
    return out[0], out[1]


def _noise_lists(
    sensor: npt.ArrayLike | None, disturbance: npt.ArrayLike | None, samples: int
) -> tuple[list[float] | None, list[float] | None]:
    """:func:`checked_noise` as lists of Python floats (the same doubles)."""
    arrays = checked_noise(sensor, disturbance, samples)
    lists = [None if array is None else array.tolist() for array in arrays]
    return lists[0], lists[1]


def float_loop_samples(
    reference: Codes | None,
    measured: Codes | None,
    samples: int | None,
    *,
    direct: bool,
    inner_only: bool,
) -> int:
    """How many samples a float loop runs (both implementations check their arguments
    here): ValueError where they do not make a run."""
    n = samples if reference is None else len(reference)
    if n is None:
        raise ValueError("give reference or samples")
    if measured is not None and (reference is None or len(measured) != n):
        raise ValueError("reference and measured must have the same length")
    if measured is None and reference is None and not inner_only and not direct:
        raise ValueError("a closed loop needs a reference")
    return n


def reference_float_loop(
    fixed: FixedDesign,
    reference: Codes | None,
    measured: Codes | None = None,
    plant: PlantRows | None = None,
    *,
    samples: int | None = None,
    direct: bool = False,
    inner_only: bool = False,
    saturate: bool = True,
    bias: dict[str, float] | None = None,
    sensor: npt.ArrayLike | None = None,
    disturbance: npt.ArrayLike | None = None,
) -> LoopRun:
    """The float engine alone on codes, or in the loop with the plant: as
    :func:`nrcgen.sim.native.kernel_float_loop` (``direct``: the controller reads y itself, no
    ADC; ``inner_only``: the reference input is the measured one; ``saturate``: the
    command saturates; ``bias``: a constant added to a node's accumulator, value units;
    ``sensor``, ``disturbance``: per-sample noise added to y before the ADC and to the
    plant input, :mod:`nrcgen.sim.noise`)."""
    n = float_loop_samples(reference, measured, samples, direct=direct, inner_only=inner_only)
    sensor_list, disturbance_list = _noise_lists(sensor, disturbance, n)
    stepper = FloatStepper(fixed, bias=bias, saturate=saturate)
    meas_fmt, ref_fmt = fixed.input_formats["measured"], fixed.input_formats["reference"]
    zoh = ZohPlant(plant if plant is not None else plant_rows(fixed.design))
    adc = _Adc(meas_fmt)
    r_scale, y_scale = float(ref_fmt.lsb), float(meas_fmt.lsb)
    r_list = None if reference is None else [int(r) for r in reference]
    position = np.zeros(n)  # the plant's output (a loop with the plant only)
    measured_out = np.zeros(n, dtype=np.int32)
    command = np.empty(n)
    if measured is not None:
        assert r_list is not None
        for k, y_code in enumerate(measured):
            command[k] = stepper.step(r_list[k], int(y_code))
    else:
        for k in range(n):
            y = _position(zoh)
            position[k] = y
            seen = y if sensor_list is None else y + sensor_list[k]
            if direct:
                y_value = seen
            else:
                code = adc.code(seen)
                measured_out[k] = code
                y_value = code * y_scale
            if inner_only:
                r_value = y_value
            else:
                r_value = 0.0 if r_list is None else r_list[k] * r_scale
            out = stepper.step_values(r_value, y_value)
            command[k] = out
            zoh.advance(out if disturbance_list is None else out + disturbance_list[k])
    return LoopRun(
        position=position if measured is None else None,
        measured=np.asarray(measured, dtype=np.int32) if measured is not None else measured_out,
        command=command,
        events={OUTPUT: stepper.events[OUTPUT]},
        residue_sum={},
        active={},
        adc_saturated=adc.saturated,
    )
