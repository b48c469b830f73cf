"""The paper's experiments in simulation: the controller in closed loop with the plant.

The loop of Sec. II, u = C_t (r - y) - C_d y, closed around the real plant model:

* the plant (all modes, the actuator, the delay) discretized exactly for a zero-order-hold
  command at T (:func:`nrcgen.lti.plant.sampled_plant`: the delay as whole samples plus an
  exact fractional part), so the simulated position equals the continuous plant's at every
  sample instant;
* the measurement goes through the ADC (the ``measured`` format: round to nearest, ties to
  even, saturate), the reference is coded the same way in the ``reference`` format, and the
  command is the DAC word (the ``command`` format saturates in the controller);
* the controller is one of three engines: ``bittrue`` (the integer schedule exactly as the
  generated C and VHDL compute it), ``float`` (the same structure and quantized
  coefficients without rounding: :func:`nrcgen.sim.engine.simulate_float`), or ``continuous``
  (the ideal analog loop, see :func:`simulate_closed_loop`);
* optionally the design file's ``noise:`` (:mod:`nrcgen.sim.noise`): white sensor noise
  before the ADC and a process disturbance at the plant input (``bittrue`` and ``float``).

On that loop: the tracking errors of Sec. V-E (Table I: e_max and e_rms after removing the
phase lag, t_d = phi_l/(360 f), N_d = round(|t_d|/t_s)), the frequency response T_yr
measured from steady-state sine responses and its +-1/+-3 dB bandwidths (Sec. V-D).
Physical units (the formats' value units) at the edges; raw codes only inside and in the
``*_codes`` fields of :class:`ClosedLoopResult`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

import numpy as np
import numpy.typing as npt

from nrcgen._files import open_regular
from nrcgen.analysis import continuous as analysis
from nrcgen.analysis.sampled import sampled_loop_responses
from nrcgen.controller.sections import discretize
from nrcgen.design.schema import Design, Noise
from nrcgen.errors import DesignError, NrcgenError
from nrcgen.fixed.arithmetic import FxFormat
from nrcgen.fixed.quantize import FixedDesign, fixed_controller
from nrcgen.lti.plant import sampled_plant
from nrcgen.sim import loops, native
from nrcgen.sim.native import Implementation
from nrcgen.sim.noise import NoiseSamples, noise_samples
from nrcgen.sim.plant import ZohPlant, plant_rows

Array = np.ndarray

#: The controller in the loop: ``bittrue`` (the integer schedule), ``float`` (the same
#: structure and coefficients without rounding), ``continuous`` (the ideal analog loop).
#: Not how it is computed: that is the ``implementation``
#: (:data:`nrcgen.sim.native.Implementation`).
Engine = Literal["bittrue", "float", "continuous"]
ENGINES: tuple[Engine, ...] = get_args(Engine)
#: Fine steps per sample of the ``continuous`` engine (Tustin sections and plant at T/16).
OVERSAMPLE = 16
#: The transient is skipped until the slowest closed-loop pole has decayed by this factor.
SETTLE_DECAY = 1e-8
#: Most samples the build waits for the dual loop to settle before each measurement (the
#: slowest random design of tests/strategies.py takes 250,000): bounds the build's runs.
MAX_SETTLE_SAMPLES = 1 << 20
#: Table I of the paper (Sec. V-E), Hz.
TABLE_FREQUENCIES_HZ = (1.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 700.0, 800.0, 900.0)
#: Least measurement window after the transient (tracking table, FRF), seconds.
TABLE_MIN_WINDOW_S = 0.1
FRF_MIN_WINDOW_S = 0.02
REFERENCE_KINDS = ("chirp", "file", "sine", "step")
#: The longest closed-loop record in samples (300 s at 30 us): the loop keeps every
#: sample's reference, position, codes and command (about 80 bytes per sample with
#: ``nrcgen simulate``'s output, under 1 GB and a minute here at this length), so a longer
#: duration or reference file is refused, not left to run out of memory.
MAX_SAMPLES = 10_000_000
#: A reference file's size limit: MAX_SAMPLES values of up to 24 characters and a newline.
_MAX_REFERENCE_BYTES = 25 * MAX_SAMPLES


# ---------------------------------------------------------------------------------------
# The plant


def simulate_plant(design: Design, command: npt.ArrayLike) -> Array:
    """The position y(kT) for a piecewise-constant command u[k] (open loop, zero state).

    The same stepping as the closed loop: the exact ZOH discretization with the fractional
    delay (:func:`nrcgen.lti.plant.sampled_plant`).
    """
    plant = ZohPlant(plant_rows(design))
    values = np.asarray(command, dtype=float)
    out = np.empty(values.size)
    for k, u in enumerate(values):
        out[k] = plant.position()
        plant.advance(float(u))
    return out


# ---------------------------------------------------------------------------------------
# Codes at the edges


def to_codes(values: npt.ArrayLike, fmt: FxFormat) -> tuple[Array, int]:
    """Raw codes of ``fmt`` for physical values: round to nearest (ties to even), saturate.

    Returns (int64 codes, number of saturated samples). Scaling by 2^frac is exact in
    float64, so the rounding is that of the exact value.
    """
    scaled = np.rint(np.asarray(values, dtype=float) * 2.0**fmt.frac)
    saturated = int(np.count_nonzero((scaled < fmt.raw_min) | (scaled > fmt.raw_max)))
    return np.clip(scaled, fmt.raw_min, fmt.raw_max).astype(np.int64), saturated


@dataclass(frozen=True)
class ClosedLoopResult:
    """One closed-loop run, sampled at the controller instants t_k = k T.

    ``reference``: the reference the controller received (its format's value for the integer
    engines: the requested value rounded to the reference LSB); ``measured``: the ADC value
    (the ``continuous`` engine has no ADC: the position); ``position``: the plant output
    before the ADC (the real position x); ``command``: the DAC value held over [t_k, t_k+1).
    ``*_codes``: the raw codes (None for ``continuous``). ``events``: overflow/saturation
    counts per node, ``adc`` and ``reference`` for saturated input codes, and for
    ``continuous`` ``command_out_of_range`` (samples where the ideal command leaves the
    command format's range; it is not clamped). ``noise``: the sensor noise (added to
    ``position`` before the ADC) and the disturbance (added to ``command`` at the plant
    input) of the run, :class:`~nrcgen.sim.noise.NoiseSamples` (both None without noise).
    """

    engine: Engine
    sample_time_s: float
    time_s: Array
    reference: Array
    measured: Array
    position: Array
    command: Array
    reference_codes: Array | None = None
    measured_codes: Array | None = None
    command_codes: Array | None = None
    events: dict[str, int] = field(default_factory=dict)
    noise: NoiseSamples = field(default_factory=NoiseSamples)


def _check_engine(engine: str) -> None:
    if engine not in ENGINES:
        raise NrcgenError(f"engine must be one of {', '.join(ENGINES)}, not {engine!r}")


def _use_fast(
    fixed: FixedDesign, engine: Engine, samples: int, implementation: Implementation
) -> bool:
    """Whether the C loop kernel runs this (:func:`nrcgen.sim.native.use_fast`)."""
    if engine == "continuous":  # no kernel: the lifted analog loop is numpy already
        native.check_implementation(implementation)
        return False
    return native.use_fast(
        implementation,
        lambda: (
            native.loop_possible(fixed, samples)
            if engine == "bittrue"
            else native.fast_possible(fixed)
        ),
        f"{engine}, {samples} samples",
    )


def simulate_closed_loop(
    fixed: FixedDesign,
    reference: npt.ArrayLike,
    engine: Engine = "bittrue",
    oversample: int = OVERSAMPLE,
    implementation: Implementation = "auto",
    noise: Noise | None = None,
) -> ClosedLoopResult:
    """The dual loop u = C_t (r - y) - C_d y (Sec. II) on the ZOH plant, from zero state.

    ``reference``: physical values at t_k = k T (T = ``design.sample_time_s``).

    ``bittrue`` / ``float``: per sample, y(t_k) from the plant, its ADC code, the command
    from the engine (raw codes in), the DAC value held until t_k+1. ``noise`` (the design
    file's ``noise:``, ``fixed.design.noise``; None: none): white sensor noise added to
    y(t_k) before the ADC, a disturbance added to the held command at the plant input,
    drawn before the run (:func:`nrcgen.sim.noise.noise_samples`: seeded, the same for
    both implementations).

    ``continuous``: the ideal analog loop, linear (no ADC, no DAC saturation, no integrator
    clamp). Each continuous section (:func:`nrcgen.controller.sections.sections`: the
    design's coefficients, not the quantized ones) is discretized with Tustin at
    T/``oversample``, the plant exactly for a hold of T/``oversample`` with its delay
    shortened by half a fine step (which cancels the hold's mean lag, so the loop matches
    the analog one to O((w T/oversample)^2); a plant with less delay than that keeps the
    lag), and the reference is interpolated between the
    samples by cubic convolution (:func:`catmull_rom_weights`; it looks two samples ahead,
    and holds the first and last values beyond the record). The fine-rate loop is lifted
    exactly to one step per T (:func:`continuous_loop`).

    ``implementation`` (``bittrue`` and ``float``): ``reference`` steps the Python engines
    (:class:`~nrcgen.sim.engine.BitTrueStepper`, :class:`~nrcgen.sim.engine.FloatStepper`) and
    :class:`~nrcgen.sim.plant.ZohPlant`; ``fast`` runs the same loop in the C kernels of
    :mod:`nrcgen.sim.native` (the generated controller; the same doubles for the plant and
    the float engine: the results are identical); ``auto`` is ``fast`` where a compiler
    exists and the design fits the generated C.
    """
    _check_engine(engine)
    values = np.array(reference, dtype=float).ravel()  # a copy: the result owns it
    if not np.all(np.isfinite(values)):
        raise NrcgenError("reference: every value must be finite")
    design = fixed.design
    ts = design.sample_time_s
    drawn = noise_samples(noise, values.size, ts)
    if engine == "continuous":
        if drawn.any:
            raise NrcgenError(
                "noise: the continuous engine has no noise model (the bittrue and float "
                "engines apply it)"
            )
        position, command = _simulate_continuous(design, values, oversample)
        cmd_fmt = fixed.command_format
        out_of_range = int(
            np.count_nonzero(
                (command < float(cmd_fmt.min_value)) | (command > float(cmd_fmt.max_value))
            )
        )
        events = {"command_out_of_range": out_of_range} if out_of_range else {}
        time_s = np.arange(values.size) * ts
        return ClosedLoopResult(
            engine, ts, time_s, values, position.copy(), position, command, events=events
        )

    cmd_fmt = fixed.command_format
    ref_codes, ref_saturated = to_codes(values, fixed.input_formats["reference"])
    fast = _use_fast(fixed, engine, values.size, implementation)
    codes: Array | None = None
    sensor, disturbance = drawn.sensor, drawn.disturbance
    if engine == "bittrue":
        if fast:
            run = native.kernel_bittrue_loop(
                fixed, ref_codes, sensor=sensor, disturbance=disturbance
            )
        else:  # the rounding residues are not used here
            run = loops.reference_bittrue_loop(
                fixed, ref_codes, observe=False, sensor=sensor, disturbance=disturbance
            )
        command_codes = run.command.astype(np.int64)
        command = command_codes * float(cmd_fmt.lsb)
        codes = command_codes
    else:
        loop = native.kernel_float_loop if fast else loops.reference_float_loop
        run = loop(fixed, ref_codes, sensor=sensor, disturbance=disturbance)
        command = run.command
    return loop_result(fixed, engine, ref_codes, run, command, codes, ref_saturated, drawn)


def loop_result(
    fixed: FixedDesign,
    engine: Engine,
    reference_codes: Array,
    run: loops.LoopRun,
    command: Array,
    command_codes: Array | None,
    reference_saturated: int = 0,
    noise: NoiseSamples | None = None,
) -> ClosedLoopResult:
    """The :class:`ClosedLoopResult` of a loop run with the plant (``bittrue``, ``float``):
    values from the codes, the events that occurred (``adc``, ``reference``: saturated
    input codes)."""
    events = {name: count for name, count in run.events.items() if count}
    if run.adc_saturated:
        events["adc"] = run.adc_saturated
    if reference_saturated:
        events["reference"] = reference_saturated
    measured_codes = run.measured.astype(np.int64)
    assert run.position is not None
    ts = fixed.design.sample_time_s
    return ClosedLoopResult(
        engine=engine,
        sample_time_s=ts,
        time_s=np.arange(reference_codes.size) * ts,
        reference=reference_codes * float(fixed.input_formats["reference"].lsb),
        measured=measured_codes * float(fixed.input_formats["measured"].lsb),
        position=run.position,
        command=command,
        reference_codes=reference_codes,
        measured_codes=measured_codes,
        command_codes=command_codes,
        events=events,
        noise=NoiseSamples() if noise is None else noise,
    )


def catmull_rom_weights(t: float) -> tuple[float, float, float, float]:
    """Weights of r[k-1], r[k], r[k+1], r[k+2] at t_k + t T, 0 <= t < 1 (Keys, a = -1/2).

    Cubic convolution interpolation: exact for quadratics (not for cubics), its gain on a
    sampled sine is 1 - O((w T)^4): at 800 Hz for T = 30 us at most 1.1e-4 dB over the
    interpolation phase t, where linear interpolation loses up to 0.025 dB.
    """
    t2, t3 = t * t, t * t * t
    return (
        0.5 * (-t + 2.0 * t2 - t3),
        0.5 * (2.0 - 5.0 * t2 + 3.0 * t3),
        0.5 * (t + 4.0 * t2 - 3.0 * t3),
        0.5 * (-t2 + t3),
    )


@dataclass(frozen=True)
class LiftedLoop:
    """X[k+1] = A X[k] + B [r[k-1], r[k], r[k+1], r[k+2]]; y = Cy X, u = Cu X + Du r[k].

    The fine-rate analog loop over one T (``oversample`` fine steps), exactly.
    """

    a: Array
    b: Array  # (states, 4)
    cy: Array
    cu: Array
    du: float
    oversample: int


def _fine_design(design: Design, oversample: int) -> Design:
    fine_t = design.sample_time_s / oversample
    delay = design.plant.delay_s
    # The hold of a fine step lags by fine_t/2 on average: take it out of the pure delay.
    plant = design.plant.model_copy(update={"delay_s": max(delay - fine_t / 2.0, 0.0)})
    return design.model_copy(update={"sample_time_s": fine_t, "plant": plant})


def continuous_loop(design: Design, oversample: int = OVERSAMPLE) -> LiftedLoop:
    """The fine-rate analog loop (see :func:`simulate_closed_loop`) lifted to the rate T.

    Fine rate T_f = T/M: plant (Phi, Gamma, c), tracker (A_t, B_t, C_t, D_t) fed with
    e = r - y, damping (A_d, B_d, C_d, D_d) fed with y; u = C_t x_t + D_t e - C_d x_d - D_d y.
    Over one T the fine reference is r_f[m] = sum_j w_j(m/M) r[k+j] (:func:`catmull_rom_weights`),
    so X[k+1] = A^M X[k] + sum_m A^(M-1-m) B_r r_f[m].
    """
    if isinstance(oversample, bool) or not isinstance(oversample, int) or oversample < 1:
        raise NrcgenError(f"oversample must be a positive integer, not {oversample!r}")
    fine = _fine_design(design, oversample)
    fine_t = fine.sample_time_s
    plant = sampled_plant(fine)
    controller = discretize(design, fine_t).controller  # every section by Tustin at T_f
    tracker = controller.tracker_ss()
    damping = controller.damping_ss()
    n_p, n_t, n_d = plant.phi.shape[0], tracker.order, damping.order
    c = plant.c  # (1, n_p)
    gam = plant.gamma_u  # (n_p, 1)
    cu = np.hstack([-(tracker.d + damping.d) * c, tracker.c, -damping.c])
    du = tracker.d
    size = n_p + n_t + n_d
    a = np.zeros((size, size))
    a[:n_p, :] = gam @ cu
    a[:n_p, :n_p] += plant.phi
    a[n_p : n_p + n_t, :n_p] = -tracker.b @ c
    a[n_p : n_p + n_t, n_p : n_p + n_t] = tracker.a
    a[n_p + n_t :, :n_p] = damping.b @ c
    a[n_p + n_t :, n_p + n_t :] = damping.a
    b_r = np.vstack([gam * du, tracker.b, np.zeros((n_d, 1))])[:, 0]
    cy = np.hstack([c[0], np.zeros(n_t + n_d)])
    b = np.zeros((size, 4))
    power = np.eye(size)  # A^(M-1-m), m from M-1 down to 0
    for m in range(oversample - 1, -1, -1):
        column = power @ b_r
        b += np.outer(column, catmull_rom_weights(m / oversample))
        power = a @ power
    return LiftedLoop(power, b, cy, cu[0], float(du), oversample)


def _simulate_continuous(design: Design, values: Array, oversample: int) -> tuple[Array, Array]:
    loop = continuous_loop(design, oversample)
    n = values.size
    x = np.zeros(loop.a.shape[0])
    position = np.empty(n)
    command = np.empty(n)
    if n == 0:
        return position, command
    # the reference is held at its first and last values beyond the record
    padded = np.concatenate([values[:1], values, values[-1:], values[-1:]])
    a, b, cy, cu, du = loop.a, loop.b, loop.cy, loop.cu, loop.du
    for k in range(n):
        position[k] = cy @ x
        command[k] = cu @ x + du * values[k]
        x = a @ x + b @ padded[k : k + 4]
    return position, command


# ---------------------------------------------------------------------------------------
# References


def _number(spec: str, name: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise NrcgenError(f"reference {spec!r}: {name} must be a number, not {text!r}") from None
    if not math.isfinite(value):
        raise NrcgenError(f"reference {spec!r}: {name} must be finite, not {text!r}")
    return value


def _frequency(spec: str, name: str, text: str, nyquist: float, zero_ok: bool) -> float:
    value = _number(spec, name, text)
    low = "[0" if zero_ok else "(0"
    if not (value >= 0.0 if zero_ok else value > 0.0) or value >= nyquist:
        raise NrcgenError(
            f"reference {spec!r}: {name} must be in {low}, {nyquist:g}) Hz (below Nyquist), "
            f"not {value:g}"
        )
    return value


def _read_reference_file(spec: str, path_text: str) -> Array:
    path = Path(path_text)
    try:
        with open_regular(path) as handle:
            data = handle.read(_MAX_REFERENCE_BYTES + 1)
        if len(data) > _MAX_REFERENCE_BYTES:
            raise NrcgenError(
                f"reference {spec!r}: {path_text} is over {_MAX_REFERENCE_BYTES:,} bytes "
                f"(at most {MAX_SAMPLES:,} values are used)"
            )
        text = data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise NrcgenError(f"reference {spec!r}: cannot read {path_text}: {reason}") from None
    values: list[float] = []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split("#", 1)[0].split()
        if not fields:
            continue
        try:
            if len(fields) != 1:
                raise ValueError
            value = float(fields[0])
        except ValueError:
            raise NrcgenError(
                f"reference {spec!r}: line {number}: expected one number, not {line.strip()!r}"
            ) from None
        if not math.isfinite(value):
            raise NrcgenError(
                f"reference {spec!r}: line {number}: values must be finite, not {fields[0]!r}"
            )
        values.append(value)
        if len(values) > MAX_SAMPLES:
            raise NrcgenError(
                f"reference {spec!r}: {path_text} holds more than {MAX_SAMPLES:,} values "
                "(the longest closed-loop record)"
            )
    if not values:
        raise NrcgenError(f"reference {spec!r}: {path_text} holds no values")
    return np.array(values)


_USAGE = {
    "sine": "sine:FREQ_HZ:AMPLITUDE",
    "step": "step:AMPLITUDE",
    "chirp": "chirp:F0_HZ:F1_HZ:AMPLITUDE[:linear|log]",
    "file": "file:PATH",
}


def reference_signal(spec: str, duration_s: float | None, sample_time_s: float) -> Array:
    """A reference in physical units at t_k = k T, k = 0 .. floor(duration/T) - 1.

    Kinds (fields separated by ``:``):

    * ``sine:FREQ_HZ:AMPLITUDE``: A sin(2 pi f t), 0 < f < Nyquist;
    * ``step:AMPLITUDE``: A from t = 0 (the loop starts at rest: the step response);
    * ``chirp:F0_HZ:F1_HZ:AMPLITUDE[:linear|log]``: A sin(phi(t)) with the instantaneous
      frequency going from f0 at t = 0 to f1 at t = duration, linearly (the default) or
      geometrically (``log``, f0 and f1 > 0); both below Nyquist;
    * ``file:PATH``: one value per line (blank lines and ``#`` comments skipped), one per
      sample; cut to the duration, refused if shorter; ``duration_s`` None: the whole file.

    A bad spec raises :class:`NrcgenError` with one line naming the spec and the problem.
    """
    kind, colon, rest = spec.partition(":")
    kind = kind.strip()
    if kind not in _USAGE:
        raise NrcgenError(
            f"reference {spec!r}: unknown kind {kind!r}; valid kinds: {', '.join(REFERENCE_KINDS)}"
        )
    if not (math.isfinite(sample_time_s) and sample_time_s > 0.0):
        raise NrcgenError(f"reference {spec!r}: sample_time_s must be > 0, not {sample_time_s!r}")
    count: int | None = None
    span = 0.0
    if duration_s is not None:
        span = float(duration_s)
        if not (math.isfinite(duration_s) and duration_s > 0.0):
            raise NrcgenError(f"reference {spec!r}: duration_s must be > 0, not {duration_s!r}")
        if duration_s / sample_time_s > MAX_SAMPLES:
            raise NrcgenError(
                f"reference {spec!r}: duration_s must be at most {MAX_SAMPLES * sample_time_s:g}"
                f" ({MAX_SAMPLES:,} samples of {sample_time_s:g} s), not {duration_s:g}"
            )
        count = math.floor(duration_s / sample_time_s + 1e-9)
        if count < 1:
            raise NrcgenError(
                f"reference {spec!r}: duration_s {duration_s:g} is shorter than one sample "
                f"({sample_time_s:g} s)"
            )
    if kind == "file":
        if not rest:
            raise NrcgenError(f"reference {spec!r}: expected {_USAGE['file']}, not an empty path")
        values = _read_reference_file(spec, rest)
        if count is None:
            return values
        if values.size < count:
            raise NrcgenError(
                f"reference {spec!r}: {rest} holds {values.size} values, {count} needed for "
                f"duration_s {duration_s:g} at sample_time_s {sample_time_s:g}"
            )
        return values[:count]
    if count is None:
        raise NrcgenError(f"reference {spec!r}: a {kind} reference needs a duration")
    fields = rest.split(":") if colon else []
    expected = {"sine": (2,), "step": (1,), "chirp": (3, 4)}[kind]
    if len(fields) not in expected:
        raise NrcgenError(
            f"reference {spec!r}: expected {_USAGE[kind]} "
            f"({' or '.join(str(e + 1) for e in expected)} fields), not {len(fields) + 1}"
        )
    nyquist = 0.5 / sample_time_s
    t = np.arange(count) * sample_time_s
    if kind == "step":
        return np.full(count, _number(spec, "AMPLITUDE", fields[0]))
    if kind == "sine":
        freq = _frequency(spec, "FREQ_HZ", fields[0], nyquist, zero_ok=False)
        amplitude = _number(spec, "AMPLITUDE", fields[1])
        return amplitude * np.sin(2.0 * math.pi * freq * t)
    method = fields[3].strip() if len(fields) == 4 else "linear"
    if method not in ("linear", "log"):
        raise NrcgenError(
            f"reference {spec!r}: the chirp method must be 'linear' or 'log', not {method!r}"
        )
    log = method == "log"
    f0 = _frequency(spec, "F0_HZ", fields[0], nyquist, zero_ok=not log)
    f1 = _frequency(spec, "F1_HZ", fields[1], nyquist, zero_ok=not log)
    amplitude = _number(spec, "AMPLITUDE", fields[2])
    if log and f0 != f1:
        # f(t) = f0 (f1/f0)^(t/T): phase = 2 pi f0 T (q^(t/T) - 1)/ln q
        ratio = math.log(f1 / f0)
        phase = 2.0 * math.pi * f0 * span * np.expm1(ratio * t / span) / ratio
    else:
        phase = 2.0 * math.pi * (f0 * t + 0.5 * (f1 - f0) * t * t / span)
    return amplitude * np.sin(phase)


# ---------------------------------------------------------------------------------------
# Analytic loop, transient


#: The bands (dB) of the closed loop's bandwidths (Sec. V-D).
BANDS_DB = (1.0, 3.0)


def _loop_kind(engine: str) -> str:
    """``continuous`` for the analog engine, ``sampled`` for ``float`` and ``bittrue``."""
    _check_engine(engine)
    return "continuous" if engine == "continuous" else "sampled"


@dataclass(frozen=True)
class AnalyticLoop:
    """The analytic loop of an engine (Sec. II), built once and passed to what probes it.

    ``kind``: ``sampled`` (the ``float`` and ``bittrue`` engines: z = e^{j w T}, the quantized
    coefficients of :func:`nrcgen.fixed.quantize.fixed_controller`, the exact ZOH plant) or
    ``continuous`` (the exact delay, :func:`analysis.loop_responses`). ``responses``: an
    evaluator of G, C_t, C_d, G_d, L, T_yr, S_yn at angular frequencies.

    The figures the build places its measurements by are those of ``nrcgen analyze`` (for
    ``sampled``: report.json's ``fixed.dual_loop`` and ``fixed.outer_loop``), on the
    analysis grid (:func:`analysis.frequency_grid_rad_s`): ``bandwidths_hz``, per band of
    :data:`BANDS_DB`, the +-band dB bandwidth of T_yr (:func:`analysis.band_exit_hz`: None
    if T_yr never leaves the band below Nyquist, 0.0 if it starts outside); ``peak_db``,
    ``peak_hz``: the largest |T_yr| (:func:`analysis.peak_db`); ``crossover_hz``: the gain
    crossover of the outer loop L (:func:`analysis.margins`; None without one).
    """

    kind: str
    responses: Callable[[Array], dict[str, Array]]
    bandwidths_hz: dict[float, float | None]
    peak_db: float
    peak_hz: float
    crossover_hz: float | None

    def t_yr(self, omega_rad_s: Array) -> Array:
        """T_yr = G C_t / (1 + G (C_t + C_d)) at angular frequencies."""
        return self.responses(np.atleast_1d(omega_rad_s))["T_yr"]


def _responses(fixed: FixedDesign, kind: str) -> Callable[[Array], dict[str, Array]]:
    if kind == "continuous":
        design = fixed.design
        return lambda w: analysis.loop_responses(design, np.atleast_1d(w))
    return sampled_loop_responses(fixed.design, fixed_controller(fixed))


def _gain_db(t_yr: Callable[[Array], Array]) -> Callable[[Array], Array]:
    return lambda w: 20.0 * np.log10(np.abs(t_yr(w)))


def _band_exit_hz(
    t_yr: Callable[[Array], Array], fixed: FixedDesign, band_db: float
) -> float | None:
    omega = analysis.frequency_grid_rad_s(fixed.design)
    return analysis.band_exit_hz(_gain_db(t_yr), omega, band_db)


def analytic_loop(fixed: FixedDesign, engine: Engine = "bittrue") -> AnalyticLoop:
    """The :class:`AnalyticLoop` of an engine (``float`` and ``bittrue`` have the same)."""
    kind = _loop_kind(engine)
    responses = _responses(fixed, kind)
    t_db = _gain_db(lambda w: responses(np.atleast_1d(w))["T_yr"])
    omega = analysis.frequency_grid_rad_s(fixed.design)
    bandwidths = {band: analysis.band_exit_hz(t_db, omega, band) for band in BANDS_DB}
    peak, peak_hz = analysis.peak_db(t_db, omega)
    outer = analysis.margins(lambda w: responses(np.atleast_1d(w))["L"], omega)
    return AnalyticLoop(kind, responses, bandwidths, peak, peak_hz, outer.crossover_hz)


def analytic_loops(fixed: FixedDesign, engines: Sequence[Engine]) -> dict[str, AnalyticLoop]:
    """Per engine its :class:`AnalyticLoop`, each loop built once (``float`` and ``bittrue``
    share the sampled one)."""
    by_kind: dict[str, AnalyticLoop] = {}
    out: dict[str, AnalyticLoop] = {}
    for engine in engines:
        kind = _loop_kind(engine)
        if kind not in by_kind:
            by_kind[kind] = analytic_loop(fixed, engine)
        out[engine] = by_kind[kind]
    return out


def t_yr_response(fixed: FixedDesign, engine: Engine = "bittrue") -> Callable[[Array], Array]:
    """An evaluator of T_yr = G C_t / (1 + G (C_t + C_d)) at angular frequencies (Sec. II).

    ``bittrue`` / ``float``: the sampled loop at z = e^{j w T} with the quantized
    coefficients (:func:`nrcgen.fixed.quantize.fixed_controller`, the exact ZOH plant);
    ``continuous``: the continuous loop with the exact delay (:func:`analysis.loop_responses`).
    A new evaluator per call: who probes one loop often builds it once
    (:func:`analytic_loop`) and passes it on.
    """
    responses = _responses(fixed, _loop_kind(engine))
    return lambda w: responses(np.atleast_1d(w))["T_yr"]


def analytic_t_yr(
    fixed: FixedDesign,
    frequencies_hz: npt.ArrayLike,
    engine: Engine = "bittrue",
    loop: AnalyticLoop | None = None,
) -> Array:
    """T_yr of the engine's analytic loop (``loop``, default :func:`t_yr_response`) at
    frequencies in Hz."""
    w = 2.0 * math.pi * np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    return (loop.t_yr if loop is not None else t_yr_response(fixed, engine))(w)


#: Points of the grid on which the phase of T_yr is unwrapped from DC.
PHASE_GRID_POINTS = 4096


def _phase_lags(t_yr: Callable[[Array], Array], frequencies_hz: Sequence[float]) -> list[float]:
    """-arg T_yr(f) in degrees for each f, unwrapped from DC, from one evaluation of T_yr.

    The phase is unwrapped on a uniform grid of PHASE_GRID_POINTS points from ~0 to the
    highest f; arg T_yr(f) itself is computed at f and takes the 2 pi branch nearest to
    the unwrapped phase at the grid point just below f."""
    freqs = np.asarray(frequencies_hz, dtype=float)
    top = float(np.max(freqs))
    grid = np.linspace(top / PHASE_GRID_POINTS, top, PHASE_GRID_POINTS)
    values = t_yr(2.0 * math.pi * np.concatenate([grid, freqs]))
    unwrapped = np.unwrap(np.angle(values[:PHASE_GRID_POINTS]))
    lags = []
    for f, value in zip(freqs, values[PHASE_GRID_POINTS:], strict=True):
        below = unwrapped[max(int(np.searchsorted(grid, f, side="right")) - 1, 0)]
        angle = float(np.angle(value))
        angle += 2.0 * math.pi * round((below - angle) / (2.0 * math.pi))
        lags.append(-math.degrees(angle))
    return lags


def phase_lag_deg(
    fixed: FixedDesign,
    frequency_hz: float,
    engine: Engine = "bittrue",
    loop: AnalyticLoop | None = None,
) -> float:
    """phi_l = -arg T_yr(f) in degrees, unwrapped from DC (T_yr(0) = 1 with the integrator);
    ``loop``: the engine's analytic loop when already built."""
    t_yr = loop.t_yr if loop is not None else t_yr_response(fixed, engine)
    return _phase_lags(t_yr, [frequency_hz])[0]


def slowest_pole_radius(fixed: FixedDesign) -> float:
    """|z| of the slowest pole of the sampled dual loop with the quantized controller."""
    controller = fixed_controller(fixed)
    plant = sampled_plant(fixed.design).system()
    poles = plant.feedback(controller.tracker_ss().parallel(controller.damping_ss())).poles()
    return float(np.max(np.abs(poles)))


def settle_samples(fixed: FixedDesign) -> int:
    """Samples until the slowest pole of the sampled dual loop decays by SETTLE_DECAY.

    |z_max|^k <= SETTLE_DECAY: k = ln(SETTLE_DECAY)/ln|z_max| (p621: |z| = 0.99723, a
    10.8 ms mode, k = 6640 samples, 0.2 s). The continuous loop's poles are close to these.
    """
    radius = slowest_pole_radius(fixed)
    if radius >= 1.0:
        raise NrcgenError(
            f"the sampled dual loop is unstable (pole at |z| = {radius:.9g}): no steady state"
        )
    if radius == 0.0:
        return 1
    samples = max(1, math.ceil(math.log(SETTLE_DECAY) / math.log(radius)))
    if samples > MAX_SETTLE_SAMPLES:
        raise DesignError(
            f"tracking: the sampled dual loop must settle within {MAX_SETTLE_SAMPLES} samples "
            f"(the build measures its steady state), not {samples} (slowest pole at "
            f"|z| = {radius:.9g}): a faster tracker (tracking.kp, tracking.wi_hz) settles sooner"
        )
    return samples


# ---------------------------------------------------------------------------------------
# Table I (Sec. V-E)


def _round_half_away(value: float) -> int:
    return int(math.copysign(math.floor(abs(value) + 0.5), value))


def tracking_errors(
    reference: npt.ArrayLike,
    output: npt.ArrayLike,
    sample_time_s: float,
    frequency_hz: float,
    phase_lag_deg: float,
    skip: int = 0,
) -> dict[str, float | int]:
    """e_max and e_rms of Sec. V-E after removing the known phase lag.

    t_d = phi_l/(360 f); N_d = round(|t_d|/t_s) (half away from zero), taken in the
    direction of the lag (a lead, phi_l < 0, shifts the other way); y*(t_i) = y(t_{i+N_d})
    is compared with r(t_i) for every i >= ``skip`` (the transient) that has a shifted
    sample: e_max = max |y* - r|, e_rms = sqrt(mean (y* - r)^2).
    """
    r = np.asarray(reference, dtype=float).ravel()
    y = np.asarray(output, dtype=float).ravel()
    if r.size != y.size:
        raise ValueError(f"reference ({r.size}) and output ({y.size}) differ in length")
    if not frequency_hz > 0.0:
        raise ValueError(f"frequency_hz must be > 0, not {frequency_hz!r}")
    delay_s = phase_lag_deg / (360.0 * frequency_hz)
    shift = _round_half_away(delay_s / sample_time_s)
    first = max(skip, -shift)
    last = min(r.size, r.size - shift)
    if last - first < 1:
        raise ValueError(
            f"no samples left to compare: {r.size} samples, skip {skip}, shift {shift}"
        )
    error = y[first + shift : last + shift] - r[first:last]
    return {
        "e_max": float(np.max(np.abs(error))),
        "e_rms": float(math.sqrt(np.mean(error * error))),
        "delay_s": delay_s,
        "delay_samples": shift,
        "samples": int(last - first),
    }


def default_amplitude(fixed: FixedDesign) -> float:
    """A quarter of the reference format's full scale (2.0 for <±20,4>: the paper's 2 um
    if the measured unit is 1 um), far from saturating anything on the shipped example."""
    return fixed.design.fixed_point.reference.full_scale / 4.0


def _window(frequency_hz: float, sample_time_s: float, periods: int, min_window_s: float) -> int:
    """Samples of a window of whole periods, at least ``periods`` and ``min_window_s``."""
    period = 1.0 / frequency_hz
    whole = max(periods, math.ceil(min_window_s / period - 1e-9))
    return max(1, round(whole * period / sample_time_s))


def tracking_table(
    fixed: FixedDesign,
    frequencies_hz: Sequence[float] = TABLE_FREQUENCIES_HZ,
    amplitude: float | None = None,
    periods: int = 1,
    min_window_s: float = TABLE_MIN_WINDOW_S,
    engines: Sequence[Engine] = ("float", "bittrue"),
    output: str = "measured",
    skip: int | None = None,
    loops: Mapping[str, AnalyticLoop] | None = None,
    noise: Noise | None = None,
) -> list[dict[str, object]]:
    """Table I of the paper in simulation: e_max, e_rms per frequency and engine.

    Each frequency is its own run from rest: r = A sin(2 pi f t) for ``skip`` samples (the
    transient, default :func:`settle_samples`), a window of whole periods (at least
    ``periods`` and ``min_window_s``), and N_d more samples for the shift. phi_l is the lag
    of the analytic T_yr (:func:`phase_lag_deg`: the sampled loop for ``float`` and
    ``bittrue``, the continuous loop for ``continuous``; ``loops``: per engine, when already
    built, default :func:`analytic_loops`). ``output``: ``measured`` (the ADC
    value, what the paper measured) or ``position``. Each row also has the errors the
    analytic T_yr predicts for a perfect sinusoid, A |1 - T_yr e^{j w N_d T}| (peak) and
    that / sqrt 2 (rms), and the overflow/saturation events of each run.

    Row keys: ``frequency_hz``, ``amplitude``; per loop kind K (``sampled`` for float and
    bittrue, ``continuous``): ``phase_lag_deg_K``, ``delay_samples_K`` (N_d),
    ``e_max_predicted_K``, ``e_rms_predicted_K``; per engine E: ``e_max_E``, ``e_rms_E``,
    ``samples_E`` (compared samples), ``events_E``.

    ``noise`` (the design file's ``noise:``), when it declares a level
    (:attr:`~nrcgen.design.schema.Noise.declared`): every ``bittrue`` and ``float`` run is
    made twice, noise-free and with the noise (the same reference, transient and window;
    each run draws its noise from the seed afresh, :func:`nrcgen.sim.noise.noise_samples`),
    the second's figures under E = ``<engine>_noise``; and per engine both runs get
    ``rms_over_max_E`` = e_rms / e_max (1/sqrt 2 for a clean sinusoidal error; None when
    e_max is 0). The ``continuous`` engine has no noise model: it runs noise-free only.
    """
    if output not in ("measured", "position"):
        raise NrcgenError(f"output must be 'measured' or 'position', not {output!r}")
    noisy = noise is not None and noise.declared
    for engine in engines:
        _check_engine(engine)
    ts = fixed.design.sample_time_s
    amp = default_amplitude(fixed) if amplitude is None else float(amplitude)
    settle = settle_samples(fixed) if skip is None else skip
    loops = analytic_loops(fixed, engines) if loops is None else loops
    responses = {engine: loops[engine].t_yr for engine in engines}
    freqs = [float(f) for f in frequencies_hz]
    lags = (
        {
            engine: dict(zip(freqs, _phase_lags(responses[engine], freqs), strict=True))
            for engine in engines
        }
        if freqs
        else {}
    )
    rows: list[dict[str, object]] = []
    for freq in frequencies_hz:
        freq = float(freq)
        row: dict[str, object] = {"frequency_hz": freq, "amplitude": amp}
        window = _window(freq, ts, periods, min_window_s)
        w = 2.0 * math.pi * freq
        for engine in engines:
            kind = "continuous" if engine == "continuous" else "sampled"
            lag = lags[engine][freq]
            shift = _round_half_away(lag / (360.0 * freq) / ts)
            n = settle + window + max(shift, 0)
            t = np.arange(n) * ts
            t_yr = complex(responses[engine](np.array([w]))[0])
            predicted = amp * abs(1.0 - t_yr * np.exp(1j * w * shift * ts))
            row[f"phase_lag_deg_{kind}"] = lag
            row[f"delay_samples_{kind}"] = shift
            row[f"e_max_predicted_{kind}"] = float(predicted)
            row[f"e_rms_predicted_{kind}"] = float(predicted / math.sqrt(2.0))
            runs: list[tuple[str, Noise | None]] = [(engine, None)]
            if noisy and engine != "continuous":
                runs.append((f"{engine}_noise", noise))
            for name, added in runs:
                result = simulate_closed_loop(fixed, amp * np.sin(w * t), engine, noise=added)
                errors = tracking_errors(
                    result.reference, getattr(result, output), ts, freq, lag, settle
                )
                row[f"e_max_{name}"] = errors["e_max"]
                row[f"e_rms_{name}"] = errors["e_rms"]
                if noisy:
                    row[f"rms_over_max_{name}"] = (
                        errors["e_rms"] / errors["e_max"] if errors["e_max"] > 0 else None
                    )
                row[f"samples_{name}"] = errors["samples"]
                row[f"events_{name}"] = dict(result.events)
        rows.append(row)
    return rows


# ---------------------------------------------------------------------------------------
# Frequency response from the closed-loop simulation


def sine_phasor(
    signal: npt.ArrayLike, sample_time_s: float, frequency_hz: float, skip: int = 0
) -> complex:
    """The complex amplitude P of the component Re(P e^{j w t}) of ``signal[skip:]``.

    Least squares on [cos w t, sin w t, 1] (t = k T): the correlation with cos and sin,
    solved jointly, so a window that is not a whole number of periods does not bias it.
    """
    x = np.asarray(signal, dtype=float).ravel()[skip:]
    t = (np.arange(x.size) + skip) * sample_time_s
    w = 2.0 * math.pi * frequency_hz
    basis = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones(x.size)])
    (a, b, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return complex(a, -b)


def measured_frf(
    fixed: FixedDesign,
    engine: Engine,
    frequencies_hz: npt.ArrayLike,
    amplitude: float | None = None,
    output: str = "measured",
    skip: int | None = None,
    periods: int = 4,
    min_window_s: float = FRF_MIN_WINDOW_S,
) -> Array:
    """T_yr measured as the paper measures it: steady-state sine responses, Y/R per frequency.

    One run from rest per frequency: ``skip`` samples of transient (default
    :func:`settle_samples`), then a window of whole periods (at least ``periods`` and
    ``min_window_s``) on which the phasors of the output and of the reference the
    controller received are fitted (:func:`sine_phasor`).
    """
    _check_engine(engine)
    if output not in ("measured", "position"):
        raise NrcgenError(f"output must be 'measured' or 'position', not {output!r}")
    ts = fixed.design.sample_time_s
    amp = default_amplitude(fixed) if amplitude is None else float(amplitude)
    settle = settle_samples(fixed) if skip is None else skip
    freqs = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    out = np.empty(freqs.size, dtype=complex)
    for i, freq in enumerate(freqs):
        n = settle + _window(freq, ts, periods, min_window_s)
        t = np.arange(n) * ts
        result = simulate_closed_loop(fixed, amp * np.sin(2.0 * math.pi * freq * t), engine)
        y = sine_phasor(getattr(result, output), ts, freq, settle)
        r = sine_phasor(result.reference, ts, freq, settle)
        out[i] = y / r
    return out


def band_exit_from_points(
    frequencies_hz: npt.ArrayLike, magnitude_db: npt.ArrayLike, band_db: float
) -> float | None:
    """The highest frequency up to which |H| stays within +-band_db, from measured points.

    The first point outside the band and the one before it are interpolated linearly in
    (log f, dB) to where the magnitude crosses the edge it leaves through (+band or
    -band). None: never leaves; 0.0: the first point is outside.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    db = np.asarray(magnitude_db, dtype=float)
    order = np.argsort(f)
    f, db = f[order], db[order]
    outside = np.nonzero(np.abs(db) > band_db)[0]
    if outside.size == 0:
        return None
    i = int(outside[0])
    if i == 0:
        return 0.0
    edge = math.copysign(band_db, db[i])
    x0, x1 = math.log(f[i - 1]), math.log(f[i])
    frac = (edge - db[i - 1]) / (db[i] - db[i - 1])
    return math.exp(x0 + frac * (x1 - x0))


#: Sines a sampled loop can measure lie below this fraction of the sample rate: at Nyquist
#: the reference phasor vanishes, above it the sine aliases (the analyses' grids stop there).
MEASURABLE_FRACTION_FS = 0.45


def measurable(frequencies_hz: Sequence[float], sample_time_s: float) -> list[float]:
    """The frequencies a sampled sine can measure: below MEASURABLE_FRACTION_FS of fs."""
    return [f for f in frequencies_hz if f < MEASURABLE_FRACTION_FS / sample_time_s]


#: The measured FRF's coarse log grid: points per decade from FRF_LOW_HZ up to
#: FRF_TOP_FACTOR x the highest analytic band exit (or 0.45 fs): the shape of T_yr.
FRF_POINTS_PER_DECADE = 10
FRF_LOW_HZ = 10.0
FRF_TOP_FACTOR = 1.3
#: Relative half-width of the pair of points around each analytic band exit; the pair's
#: outer point moves in by halves (at most FRF_EXIT_HALVINGS) until it lies on its side of
#: the edge (a narrow excursion of T_yr past the edge).
FRF_EXIT_BRACKET = 2e-3
FRF_EXIT_HALVINGS = 8
#: Exits below this are not bracketed (a sine of 1 Hz takes 4 s to measure).
FRF_EXIT_LOW_HZ = 1.0


def _exit_pair(loop: AnalyticLoop, exit_hz: float, band_db: float) -> list[float]:
    """f_e (1 - b_lo) and f_e (1 + b_hi) around the analytic exit f_e of ``band_db``: b the
    largest of FRF_EXIT_BRACKET / 2^k (k <= FRF_EXIT_HALVINGS) with |T_yr| inside the band
    below f_e and outside it above (FRF_EXIT_BRACKET if none is)."""
    steps = FRF_EXIT_BRACKET / 2.0 ** np.arange(FRF_EXIT_HALVINGS + 1)
    pair = []
    for sign in (-1.0, 1.0):
        f = exit_hz * (1.0 + sign * steps)
        outside = np.abs(_gain_db(loop.t_yr)(2.0 * math.pi * f)) > band_db
        right = np.nonzero(outside if sign > 0 else ~outside)[0]
        pair.append(float(f[right[0]] if right.size else f[0]))
    return pair


def default_frf_grid(
    fixed: FixedDesign,
    engines: Sequence[Engine],
    loops: Mapping[str, AnalyticLoop] | None = None,
) -> Array:
    """The frequencies (Hz) to measure T_yr at, from each engine's analytic loop (``loops``,
    default :func:`analytic_loops`), from FRF_EXIT_LOW_HZ to below 0.45 fs (:func:`measurable`):

    * a log grid, FRF_POINTS_PER_DECADE per decade from FRF_LOW_HZ to FRF_TOP_FACTOR x the
      highest analytic +-1/+-3 dB exit (0.45 fs without one): the shape of T_yr;
    * where the curve turns: the peak of |T_yr|, the plant's modes, the crossover of L;
    * around each analytic exit f_e (each band of :data:`BANDS_DB`, each loop) the pair
      f_e (1 - b), f_e (1 + b), b = FRF_EXIT_BRACKET = 0.2 % (each moved in, see
      :func:`_exit_pair`, until the lower point is inside the band and the upper outside).

    Why the measured bandwidth then matches the analytic one within 0.5 % on any design
    (its exits between FRF_EXIT_LOW_HZ and 0.45 fs):
    :func:`band_exit_from_points` interpolates between the first measured point outside the
    band and the one before it. Every point below f_e is inside the band (f_e is the first
    exit) and f_e (1 + b) is outside, so as long as the measurement puts each point on the
    side of the edge the analytic T_yr puts it on, the first point outside and the one
    before lie in [f_e (1 - b), f_e (1 + b)], and so does the measured exit: within 0.2 %
    of f_e, whatever the curvature of T_yr (the interpolation's own error inside the pair,
    about b^2 |g''| / (2 |g'|) in ln f for the gain g(ln f) in dB, is far smaller). The
    points of a pair lie about |g'| b from the edge (at the examples' edges 0.0025 to
    0.12 dB); the measured gain of a loop that stays linear (no saturation, rounding noise
    far below the amplitude) errs by 1e-7 to 1e-4 dB (a steady-state sine fit over whole
    periods). A fixed grid bounds the error only by its spacing: 100 and 200 Hz around a
    +-1 dB exit at 178 Hz measured it 6 % low. An exit below FRF_EXIT_LOW_HZ is not
    measured (its pair would take seconds of simulated time per point): the measured
    bandwidth is then 0.0 or a later exit.
    """
    loops = analytic_loops(fixed, engines) if loops is None else loops
    highest = MEASURABLE_FRACTION_FS / fixed.design.sample_time_s
    kinds = {loops[engine].kind: loops[engine] for engine in engines}
    exits = [
        (loop, band, edge)
        for loop in kinds.values()
        for band, edge in loop.bandwidths_hz.items()
        if edge  # None: never leaves the band; 0.0: starts outside (the first point tells)
    ]
    top = min(FRF_TOP_FACTOR * max(e for _, _, e in exits) if exits else highest, highest)
    top = min(max(top, 2.0 * FRF_LOW_HZ), highest)
    count = max(2, round(FRF_POINTS_PER_DECADE * math.log10(top / FRF_LOW_HZ)) + 1)
    points = list(np.geomspace(FRF_LOW_HZ, top, count))
    for loop in kinds.values():
        points.append(loop.peak_hz)
        if loop.crossover_hz is not None:
            points.append(loop.crossover_hz)
    points.extend(mode.freq_hz for mode in fixed.design.plant.modes if mode.freq_hz < top)
    points = [f for f in points if f >= FRF_LOW_HZ]  # a peak at DC is no point to measure
    for loop, band, edge in exits:
        points.extend(_exit_pair(loop, edge, band))
    grid = np.unique(np.round(np.asarray(points, dtype=float), 6))
    return grid[(grid >= FRF_EXIT_LOW_HZ) & (grid < highest)]


#: The lowest trace frequency as a fraction of the +-3 dB bandwidth (paper Fig. 20: 100 Hz
#: for about 850 Hz).
TRACE_LOW_FRACTION = 0.125
#: The band edge of the traces when T_yr has no +-3 dB edge below 0.45 fs: this of fs.
TRACE_EDGE_FALLBACK_FS = 0.4
#: Periods of a trace (after the transient), and the most samples they may take: a trace
#: frequency is at least TRACE_PERIODS / (TRACE_MAX_SAMPLES T) (the plot draws every sample).
TRACE_PERIODS = 3
TRACE_MAX_SAMPLES = 4000


def trace_frequencies(fixed: FixedDesign, loop: AnalyticLoop | None = None) -> list[float]:
    """Sine frequencies (Hz) whose closed-loop traces the report plots, from the analytic
    loop (``loop``, default the bit-true engine's).

    Paper Fig. 20 shows 100, 500 and 800 Hz for a +-3 dB bandwidth of about 850 Hz: here
    TRACE_LOW_FRACTION of the +-3 dB bandwidth (well inside the band), the gain crossover
    of L (where the tracking error grows) and the +-3 dB edge itself (3 dB off), rounded to
    three significant digits (the plots' titles), ascending, each once, below 0.45 fs
    (:func:`measurable`) and at least TRACE_PERIODS / (TRACE_MAX_SAMPLES T) (a slow loop's
    traces stay short). Without a +-3 dB edge below 0.45 fs (T_yr stays in the band, or
    starts outside it) TRACE_EDGE_FALLBACK_FS x fs stands for the edge.
    """
    loop = analytic_loop(fixed) if loop is None else loop
    ts = fixed.design.sample_time_s
    edge = loop.bandwidths_hz[3.0]
    if not edge or edge >= MEASURABLE_FRACTION_FS / ts:
        edge = TRACE_EDGE_FALLBACK_FS / ts
    wanted = [TRACE_LOW_FRACTION * edge, edge]
    if loop.crossover_hz is not None:
        wanted.append(loop.crossover_hz)
    lowest = TRACE_PERIODS / (TRACE_MAX_SAMPLES * ts)
    rounded = sorted({float(f"{max(f, lowest):.3g}") for f in wanted})
    return measurable(rounded, ts)


def analytic_bandwidth_hz(
    fixed: FixedDesign,
    band_db: float,
    engine: Engine = "bittrue",
    loop: AnalyticLoop | None = None,
) -> float | None:
    """The +-band_db bandwidth of the analytic T_yr (``analysis.band_exit_hz``); ``loop``:
    the engine's analytic loop when already built."""
    if loop is not None and band_db in loop.bandwidths_hz:
        return loop.bandwidths_hz[band_db]
    t_yr = loop.t_yr if loop is not None else t_yr_response(fixed, engine)
    return _band_exit_hz(t_yr, fixed, band_db)


def measured_bandwidths(
    fixed: FixedDesign,
    engines: Sequence[Engine] = ("float", "bittrue"),
    frequencies_hz: npt.ArrayLike | None = None,
    amplitude: float | None = None,
    skip: int | None = None,
    loops: Mapping[str, AnalyticLoop] | None = None,
) -> dict[str, dict[str, object]]:
    """+-1 dB and +-3 dB bandwidths of the measured T_yr per engine, beside the analytic ones.

    Per engine: ``bandwidth_1db_hz``, ``bandwidth_3db_hz`` (:func:`band_exit_from_points`
    on :func:`measured_frf` over ``frequencies_hz``, default :func:`default_frf_grid`:
    within 0.5 % of the analytic ones, see there),
    ``peak_db`` (largest measured |T_yr|), ``analytic_1db_hz``, ``analytic_3db_hz`` (the
    engine's analytic loop; ``loops``: per engine, when already built, default
    :func:`analytic_loops`), and the grid with the measured gains (dB) and phases (deg).
    """
    for engine in engines:
        _check_engine(engine)
    loops = analytic_loops(fixed, engines) if loops is None else loops
    grid = (
        default_frf_grid(fixed, engines, loops)
        if frequencies_hz is None
        else np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    )
    settle = settle_samples(fixed) if skip is None else skip
    out: dict[str, dict[str, object]] = {}
    for engine in engines:
        frf = measured_frf(fixed, engine, grid, amplitude, skip=settle)
        # an output that never moved by one ADC code measures a gain of exactly 0: -inf dB,
        # outside every band (the band then ends at the point before); null in the report
        with np.errstate(divide="ignore"):
            db = 20.0 * np.log10(np.abs(frf))
        seen = np.isfinite(db)
        phase = np.full(grid.size, np.nan)
        phase[seen] = np.degrees(np.unwrap(np.angle(frf[seen])))
        out[engine] = {
            "bandwidth_1db_hz": band_exit_from_points(grid, db, 1.0),
            "bandwidth_3db_hz": band_exit_from_points(grid, db, 3.0),
            "peak_db": float(np.max(db[seen])) if seen.any() else None,
            "analytic_1db_hz": loops[engine].bandwidths_hz[1.0],
            "analytic_3db_hz": loops[engine].bandwidths_hz[3.0],
            "frequencies_hz": grid.tolist(),
            "gain_db": [float(v) if ok else None for v, ok in zip(db, seen, strict=True)],
            "phase_deg": [float(v) if ok else None for v, ok in zip(phase, seen, strict=True)],
        }
    return out
