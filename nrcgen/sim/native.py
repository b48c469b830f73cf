"""A fast bit-true engine: the generated C itself, compiled once and called through ctypes.

The kernel is ``c/NAME.c`` / ``c/NAME.h`` exactly as :func:`nrcgen.codegen.render` writes
them (the sources ``nrcgen verify`` proves bit-exact against the reference engine) plus a
batch wrapper rendered from ``templates/c/batch.c.j2``::

    void NAME_run(int64_t n, const int32_t *reference, const int32_t *measured,
                  int32_t *command);

which initialises a state and steps ``n`` samples. It is compiled with
``cc -std=c99 -O2 -shared -fPIC`` (``$CC`` overrides ``cc``) into the cache directory
(:func:`nrcgen._cache.private_cache_dir`: ``$XDG_CACHE_HOME/nrcgen-fast`` if set, else
``<tempdir>/nrcgen-fast-<uid>``, if private to the user), one shared
library per sha256 of (generated sources, compiler, compiler version, flags); a second
call with the same design reuses it, in this process without rendering the sources again
or touching the disk (the loaded kernels are looked up by the C context they print).

The reference engine (:func:`nrcgen.sim.engine.simulate_bittrue`, Python ints) stays the
oracle. The batch kernel computes the command codes only; the loop kernels
(:func:`kernel_bittrue_loop`, :func:`kernel_float_loop`) compile the same C observed at every node
(events, traces, rounding residues) and step the plant, with :mod:`nrcgen.sim.loops` as their
Python reference. :func:`simulate` with ``implementation="auto"`` uses the batch kernel, or the
observed one when traces or events are asked for, where a compiler exists and the design
fits the generated C (:func:`fast_possible`: :func:`nrcgen.codegen.limits.problems` for the
C target); otherwise the reference engine.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np
import numpy.typing as npt

from nrcgen import __version__, codegen
from nrcgen import _cache as cache
from nrcgen.controller.program import INPUTS, OUTPUT
from nrcgen.errors import NrcgenError
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.sim import loops
from nrcgen.sim.engine import (
    BitTrueStepper,
    FloatStepper,
    SimulationResult,
    _run,
    check_banks,
    float_plan,
    rounding_shifts,
    simulate_bittrue,
)
from nrcgen.sim.loops import LoopRun, float_loop_samples
from nrcgen.sim.plant import PlantRows, plant_rows

CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-shared", "-fPIC")
LIBS = ("-lm",)
#: How a caller picks between the C kernels and the Python reference (same results):
#: ``fast`` the C kernels, ``reference`` the Python engines, ``auto`` the kernels where
#: they apply (:func:`use_fast`). Not the controller model: that is the closed loop's engine
#: (:data:`nrcgen.sim.closedloop.Engine`).
Implementation = Literal["auto", "fast", "reference"]
IMPLEMENTATIONS: tuple[Implementation, ...] = get_args(Implementation)
#: What computed a result: the C kernels or the Python reference.
Computed = Literal["fast", "reference"]
_TEMPLATES = {"{name}.h": "c/controller.h.j2", "{name}.c": "c/controller.c.j2"}
_BATCH_TEMPLATE = "c/batch.c.j2"
_LOOP_TEMPLATE = "c/loop.c.j2"
_FLOAT_TEMPLATE = "c/float_loop.c.j2"
_FLOAT_KERNEL = "nrcgen_float_loop"

#: How many shared libraries this process compiled (a cache hit does not count).
compile_count = 0
_loaded: dict[str, ctypes.CDLL] = {}
#: (compiler, a design's C context as JSON) -> the key in _loaded of its kernel: the
#: context and the templates (fixed for a process) determine the sources.
_kernel_keys: dict[tuple[str, str], str] = {}
_compiler_ids: dict[str, str] = {}


@dataclass
class EngineResult(SimulationResult):
    """A :class:`~nrcgen.sim.engine.SimulationResult` that names the implementation that
    computed it.

    ``implementation == "fast"``: ``command`` is a numpy int32 array; ``overflows`` is empty
    unless events were asked for (the plain batch kernel does not count them).
    """

    implementation: Computed = "reference"


def compiler() -> str:
    """The C compiler command: ``$CC`` or ``cc``."""
    return os.environ.get("CC", "cc")


def available() -> bool:
    """Whether a C compiler exists (the fast engine can be built); looked up once per
    compiler command and PATH."""
    return _found(compiler(), os.environ.get("PATH", ""))


@functools.cache
def _found(command: str, path: str) -> bool:
    return shutil.which(command, path=path or None) is not None


def sources(fixed: FixedDesign) -> dict[str, str]:
    """The kernel's sources {file name: text}: the generated C plus the batch wrapper.

    Raises :class:`~nrcgen.errors.QuantizationError` when the design does not fit the
    generated C (ports over 32 bits, accumulators over 64), as ``nrcgen build`` would.
    """
    codegen.limits.check(fixed, ("c",))
    return _sources(codegen.c.context(fixed))


def _sources(context: dict[str, Any]) -> dict[str, str]:
    env = codegen.environment()
    name = context["name"]
    files = {
        path.format(name=name): env.get_template(t).render(context)
        for path, t in _TEMPLATES.items()
    }
    files[f"{name}_batch.c"] = env.get_template(_BATCH_TEMPLATE).render(context)
    files[f"{name}_loop.c"] = env.get_template(_LOOP_TEMPLATE).render(context)
    return files


def _compiler_id(cc: str) -> str:
    if cc not in _compiler_ids:
        try:
            done = subprocess.run([cc, "--version"], capture_output=True, check=False, timeout=60)
            version = done.stdout.decode("utf-8", "replace")
        except (OSError, subprocess.TimeoutExpired):
            version = ""
        _compiler_ids[cc] = f"{shutil.which(cc) or cc}\n{version}"
    return _compiler_ids[cc]


def _cache_key(files: dict[str, str], cc: str) -> str:
    digest = hashlib.sha256()
    for part in (_compiler_id(cc), " ".join(CFLAGS + LIBS), *sorted(files.items())):
        text = part if isinstance(part, str) else f"{part[0]}\0{part[1]}"
        digest.update(text.encode())
        digest.update(b"\0\0")
    return digest.hexdigest()


def _compile(files: dict[str, str], library: Path, cc: str) -> None:
    """Compile ``files`` into ``library`` atomically (a temporary name, then a rename)."""
    global compile_count
    library.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    with tempfile.TemporaryDirectory(prefix="build-", dir=library.parent) as tmp:
        work = Path(tmp)
        for file_name, text in files.items():
            (work / file_name).write_text(text, encoding="utf-8")
        out = work / library.name
        c_files = [str(work / f) for f in files if f.endswith(".c")]
        try:
            done = subprocess.run(
                [cc, *CFLAGS, "-o", str(out), *c_files, *LIBS], capture_output=True, check=False
            )
        except OSError as exc:
            raise NrcgenError(f"{cc}: cannot run: {exc}") from None
        if done.returncode != 0:
            stderr = done.stderr.decode("utf-8", "replace").strip()[:2000]
            raise NrcgenError(f"{cc} failed on the fast kernel: {stderr}")
        out.replace(library)
    compile_count += 1


def _load(
    files: dict[str, str], stem: str, cc: str, configure: Callable[[ctypes.CDLL], None]
) -> ctypes.CDLL:
    """The shared library of ``files`` (compiled into the cache if it is not there yet),
    loaded once per process; ``configure`` sets its functions' types when it loads."""
    key = _cache_key(files, cc)
    if key not in _loaded:
        library = cache.private_cache_dir() / f"{stem}-{key[:24]}.so"
        if not library.is_file():
            _compile(files, library, cc)
        lib = ctypes.CDLL(str(library))
        configure(lib)
        _loaded[key] = lib
    return _loaded[key]


def kernel(fixed: FixedDesign) -> tuple[ctypes.CDLL, str]:
    """The loaded shared library of a design and its design name (compiled if needed).

    The C context is built on every call; the C target's limits are checked and the
    sources rendered only when no kernel of that context is loaded in this process.
    Raises :class:`~nrcgen.errors.QuantizationError` for a design the generated C does
    not support.
    """
    cc = compiler()
    name = fixed.design.name
    context = codegen.c.context(fixed)
    key = (cc, json.dumps(context, sort_keys=True))
    loaded = _loaded.get(_kernel_keys.get(key, ""))
    if loaded is not None:
        return loaded, name

    def configure(lib: ctypes.CDLL) -> None:
        run = getattr(lib, f"{name}_run")
        pointer = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")
        run.argtypes = [ctypes.c_int64, pointer, pointer, pointer]
        run.restype = None
        loop = getattr(lib, f"{name}_loop")
        loop.argtypes = _LOOP_ARGTYPES
        loop.restype = ctypes.c_int
        getattr(lib, f"{name}_state_size").restype = ctypes.c_int64
        getattr(lib, f"{name}_state_size").argtypes = []
        getattr(lib, f"{name}_observe_init").argtypes = [ctypes.c_void_p]
        getattr(lib, f"{name}_observe_init").restype = None
        observe = getattr(lib, f"{name}_observe")
        observe.argtypes = [ctypes.c_int64, pointer, pointer, ctypes.c_void_p, pointer, _I64]
        observe.restype = None

    codegen.limits.check(fixed, ("c",))
    files = _sources(context)
    _kernel_keys[key] = _cache_key(files, cc)
    return _load(files, name, cc, configure), name


def _codes(fixed: FixedDesign, name: str, codes: Sequence[int] | np.ndarray) -> np.ndarray:
    array = np.asarray(codes)
    if array.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional")
    if array.size and not np.issubdtype(array.dtype, np.integer):
        raise ValueError(f"{name} must hold integer codes")
    fmt = fixed.input_formats[name]
    if array.size:
        low, high = int(array.min()), int(array.max())
        if low < fmt.raw_min or high > fmt.raw_max:
            bad = low if low < fmt.raw_min else high
            raise ValueError(f"{name} code {bad} is outside {fmt.label}")
    return np.ascontiguousarray(array, dtype=np.int32)


def simulate_fast(
    fixed: FixedDesign,
    reference: Sequence[int] | np.ndarray,
    measured: Sequence[int] | np.ndarray,
) -> np.ndarray:
    """Raw command codes (numpy int32), equal to ``simulate_bittrue(...).command``.

    Inputs are checked against their formats as the reference engine checks them. The
    kernel is looked up by the design's C context (:func:`kernel`).
    """
    if len(reference) != len(measured):
        raise ValueError("reference and measured must have the same length")
    ref, meas = (_codes(fixed, n, c) for n, c in zip(INPUTS, (reference, measured), strict=True))
    lib, name = kernel(fixed)
    command = np.empty(ref.size, dtype=np.int32)
    getattr(lib, f"{name}_run")(ref.size, ref, meas, command)
    return command


def check_implementation(implementation: str) -> None:
    """Refuse a name that is not one of :data:`IMPLEMENTATIONS`."""
    if implementation not in IMPLEMENTATIONS:
        raise NrcgenError(
            f"implementation must be one of {', '.join(IMPLEMENTATIONS)}, not {implementation!r}"
        )


def use_fast(implementation: Implementation, possible: Callable[[], bool], what: str) -> bool:
    """The one choice between the C kernels and the Python reference: ``reference`` never,
    ``auto`` where ``possible()``, ``fast`` always (an error where it is not possible)."""
    check_implementation(implementation)
    if implementation == "reference":
        return False
    if possible():
        return True
    if implementation == "fast":
        raise NrcgenError(f"the fast loop kernel does not apply here ({what})")
    return False


def fast_possible(fixed: FixedDesign) -> bool:
    """A compiler exists and the design fits the generated C (no problem for the C target
    in :func:`nrcgen.codegen.limits.problems`: identifier, ports, accumulators)."""
    return available() and not codegen.limits.problems(fixed, ("c",), first=True)


def stream_fast(fixed: FixedDesign, implementation: Implementation) -> bool:
    """The streams' choice (:func:`use_fast`): a design with coefficient banks runs in the
    reference engine (the C kernels step bank 0 only), ``fast`` refused for it."""
    if fixed.bank_count > 1:
        what = "coefficient banks: the C kernels run bank 0 only, use the reference engine"
        return use_fast(implementation, lambda: False, what)
    return use_fast(implementation, lambda: fast_possible(fixed), "this design")


def simulate(
    fixed: FixedDesign,
    reference: Sequence[int] | np.ndarray,
    measured: Sequence[int] | np.ndarray,
    implementation: Implementation = "auto",
    *,
    trace: bool = False,
    events: bool = False,
) -> EngineResult:
    """Bit-true command codes from the implementation ``implementation`` chooses.

    ``"reference"``: :func:`nrcgen.sim.engine.simulate_bittrue` (the oracle: events per node,
    optional traces). ``"fast"``: :func:`simulate_fast`, or with ``trace`` or ``events``
    the observed kernel :func:`kernel_bittrue_loop` (events per node and traces, as the
    reference). ``"auto"``: fast where it applies (:func:`fast_possible`, and
    :func:`loop_possible` for events or traces), else the reference.
    """
    observed = trace or events
    fast = use_fast(
        implementation,
        lambda: loop_possible(fixed, len(reference)) if observed else fast_possible(fixed),
        "events or traces" if observed else "this design",
    )
    if fast and observed:
        run = kernel_bittrue_loop(fixed, reference, measured, trace=trace)
        overflows = {name: count for name, count in run.events.items() if count}
        traces = None
        if run.trace is not None:
            names = [*INPUTS, *(q.name for q in fixed.nodes)]
            traces = {name: run.trace[:, i].tolist() for i, name in enumerate(names)}
        return EngineResult(run.command, overflows, traces, "fast")
    if fast:
        return EngineResult(simulate_fast(fixed, reference, measured), {}, None, "fast")
    ref = np.asarray(reference).tolist() if isinstance(reference, np.ndarray) else reference
    meas = np.asarray(measured).tolist() if isinstance(measured, np.ndarray) else measured
    result = simulate_bittrue(fixed, ref, meas, trace=trace)
    return EngineResult(result.command, result.overflows, result.traces, "reference")


# ---------------------------------------------------------------------------------------
# Loop kernels: the controller alone with per-node observation, or in the loop with the plant

_I64 = ctypes.POINTER(ctypes.c_int64)
_F64 = ctypes.POINTER(ctypes.c_double)
_I32 = ctypes.POINTER(ctypes.c_int32)


class _Plant(ctypes.Structure):
    _fields_ = [
        ("states", ctypes.c_int64),
        ("row_start", _I64),
        ("column", _I64),
        ("phi", _F64),
        ("gamma", _F64),
        ("c_terms", ctypes.c_int64),
        ("c_column", _I64),
        ("c", _F64),
        ("x", _F64),
        ("x_next", _F64),
    ]


class _Schedule(ctypes.Structure):
    _fields_ = [
        ("signals", ctypes.c_int64),
        ("nodes", ctypes.c_int64),
        ("node_signal", _I64),
        ("term_start", _I64),
        ("term_signal", _I64),
        ("term_delay", _I64),
        ("term_gain", _F64),
        ("bias", _F64),
        ("has_clamp", _I32),
        ("clamp", _F64),
        ("out_signal", ctypes.c_int64),
        ("cur", _F64),
        ("prev1", _F64),
        ("prev2", _F64),
    ]


_LOOP_ARGTYPES = [
    ctypes.c_int64,  # n
    _I32,  # reference
    _I32,  # measured_in
    _I32,  # dither
    _F64,  # sensor
    _F64,  # disturbance
    ctypes.c_int32,  # inner_only
    ctypes.c_int32,  # r_shift
    ctypes.POINTER(_Plant),
    ctypes.c_double,  # y_scale
    ctypes.c_int64,  # y_low
    ctypes.c_int64,  # y_high
    ctypes.c_int64,  # r_low
    ctypes.c_int64,  # r_high
    ctypes.c_double,  # u_lsb
    _F64,  # position
    _I32,  # measured_out
    _I32,  # command_out
    _I64,  # events
    _I64,  # residue
    _I64,  # active
    _I64,  # trace
    ctypes.c_int64,  # trace_from
    _I64,  # adc_saturated
]

_FLOAT_ARGTYPES = [
    ctypes.c_int64,  # n
    ctypes.c_int32,  # flags
    _I32,  # reference
    _I32,  # measured_in
    ctypes.POINTER(_Schedule),
    ctypes.c_double,  # in_scale0
    ctypes.c_double,  # in_scale1
    ctypes.c_double,  # cmd_low
    ctypes.c_double,  # cmd_high
    ctypes.POINTER(_Plant),
    ctypes.c_double,  # y_scale
    ctypes.c_int64,  # y_low
    ctypes.c_int64,  # y_high
    _F64,  # sensor
    _F64,  # disturbance
    _F64,  # position
    _I32,  # measured_out
    _F64,  # command_out
    _I64,  # saturations
    _I64,  # adc_saturated
]

_PLANT = 1
_DIRECT = 2
_INNER_ONLY = 4
_SATURATE = 8


def _pointer(array: np.ndarray | None, kind: Any) -> Any:
    return None if array is None else array.ctypes.data_as(kind)


class _Arrays:
    """Keeps the numpy arrays a ctypes structure points into alive while it is used."""

    def __init__(self) -> None:
        self.kept: list[np.ndarray] = []

    def i64(self, values: Sequence[int] | np.ndarray) -> Any:
        array = np.ascontiguousarray(values, dtype=np.int64)
        self.kept.append(array)
        return _pointer(array, _I64)

    def f64(self, values: Sequence[float] | np.ndarray) -> Any:
        array = np.ascontiguousarray(values, dtype=np.float64)
        self.kept.append(array)
        return _pointer(array, _F64)

    def i32(self, values: Sequence[int] | np.ndarray) -> Any:
        array = np.ascontiguousarray(values, dtype=np.int32)
        self.kept.append(array)
        return _pointer(array, _I32)


def _plant_struct(rows: PlantRows, keep: _Arrays) -> _Plant:
    return _Plant(
        rows.states,
        keep.i64(rows.row_start),
        keep.i64(rows.column or (0,)),
        keep.f64(rows.phi or (0.0,)),
        keep.f64(rows.gamma),
        len(rows.c),
        keep.i64(rows.c_column or (0,)),
        keep.f64(rows.c or (0.0,)),
        keep.f64(np.zeros(rows.states)),
        keep.f64(np.zeros(rows.states)),
    )


def loop_possible(fixed: FixedDesign, samples: int) -> bool:
    """The bit-true loop kernel applies: :func:`fast_possible`, and the residue sums of
    ``samples`` samples fit 63 bits (each residue is below 2^shift)."""
    widest = max(rounding_shifts(fixed).values(), default=0)
    return fast_possible(fixed) and widest + max(samples, 1).bit_length() <= 62


def kernel_bittrue_loop(
    fixed: FixedDesign,
    reference: Sequence[int] | np.ndarray,
    measured: Sequence[int] | np.ndarray | None = None,
    plant: PlantRows | None = None,
    *,
    dither: Sequence[int] | np.ndarray | None = None,
    sensor: npt.ArrayLike | None = None,
    disturbance: npt.ArrayLike | None = None,
    inner_only: bool = False,
    trace: bool = False,
    trace_last: int | None = None,
) -> LoopRun:
    """The generated controller in C, observed at every node; alone or with the plant.

    ``measured`` given: the controller alone on (reference, measured) codes. Else the loop
    with ``plant`` (default: the design's ZOH plant) exactly as
    :func:`nrcgen.sim.closedloop.simulate_closed_loop` steps it: the ADC code nearest
    (y + ``sensor[k]``) * 2^frac (ties to even) plus ``dither[k]``, saturated (counted); the
    reference code ``reference[k]``, or with ``inner_only`` the ADC code as a reference code
    of the same value (:func:`nrcgen.sim.loops.as_reference_code`), saturated; the plant
    driven by the command plus ``disturbance[k]`` (``sensor``, ``disturbance``: per-sample
    values, :mod:`nrcgen.sim.noise`; None: none).
    ``trace``: record every node of every sample, or with ``trace_last`` of the last
    ``trace_last`` samples only (memory for what is kept, not for the run).
    """
    n = len(reference)
    if not loop_possible(fixed, n):
        raise NrcgenError("the bit-true loop kernel does not apply to this design or length")
    ref = _codes(fixed, "reference", reference)
    meas = None if measured is None else _codes(fixed, "measured", measured)
    if meas is not None and meas.size != n:
        raise ValueError("reference and measured must have the same length")
    lib, name = kernel(fixed)
    keep = _Arrays()
    rows = plant if plant is not None else plant_rows(fixed.design)
    plant_struct = _plant_struct(rows, keep)
    meas_fmt, ref_fmt = fixed.input_formats["measured"], fixed.input_formats["reference"]
    noise = None
    if dither is not None and meas is None:
        noise = np.ascontiguousarray(dither, dtype=np.int32)
        if noise.size != n:
            raise ValueError("dither must have one value per sample")
    sensor_in, disturbance_in = loops.checked_noise(sensor, disturbance, n)
    nodes = len(fixed.nodes)
    position = np.zeros(n) if meas is None else None
    measured_out = np.empty(n, dtype=np.int32)
    command = np.empty(n, dtype=np.int32)
    events = np.zeros(nodes, dtype=np.int64)
    residue = np.zeros(nodes, dtype=np.int64)
    active = np.zeros(nodes, dtype=np.int64)
    trace_from = 0 if trace_last is None else max(n - trace_last, 0)
    rows_out = np.empty((n - trace_from, nodes + 2), dtype=np.int64) if trace else None
    adc = np.zeros(1, dtype=np.int64)
    failed = getattr(lib, f"{name}_loop")(
        n,
        _pointer(ref, _I32),
        _pointer(meas, _I32),
        _pointer(noise, _I32),
        _pointer(sensor_in, _F64),
        _pointer(disturbance_in, _F64),
        int(inner_only),
        meas_fmt.frac - ref_fmt.frac,
        ctypes.byref(plant_struct),
        float(2.0**meas_fmt.frac),
        meas_fmt.raw_min,
        meas_fmt.raw_max,
        ref_fmt.raw_min,
        ref_fmt.raw_max,
        float(fixed.command_format.lsb),
        _pointer(position, _F64),
        _pointer(measured_out, _I32),
        _pointer(command, _I32),
        _pointer(events, _I64),
        _pointer(residue, _I64),
        _pointer(active, _I64),
        _pointer(rows_out, _I64),
        trace_from,
        _pointer(adc, _I64),
    )
    if failed:
        raise NrcgenError("closed loop: the plant output is not finite")
    names = [q.name for q in fixed.nodes]
    rounded = [names.index(name) for name in rounding_shifts(fixed)]
    return LoopRun(
        position=position,
        measured=measured_out,
        command=command,
        events={names[i]: int(events[i]) for i in range(nodes)},
        residue_sum={names[i]: int(residue[i]) for i in rounded},
        active={names[i]: int(active[i]) for i in rounded},
        adc_saturated=int(adc[0]),
        trace=rows_out,
    )


def float_kernel() -> ctypes.CDLL:
    """The design-independent float loop kernel (compiled once per compiler)."""

    def configure(lib: ctypes.CDLL) -> None:
        function = getattr(lib, _FLOAT_KERNEL)
        function.argtypes = _FLOAT_ARGTYPES
        function.restype = ctypes.c_int

    text = codegen.environment().get_template(_FLOAT_TEMPLATE).render(version=__version__)
    return _load({f"{_FLOAT_KERNEL}.c": text}, _FLOAT_KERNEL, compiler(), configure)


def kernel_float_loop(
    fixed: FixedDesign,
    reference: Sequence[int] | np.ndarray | None,
    measured: Sequence[int] | np.ndarray | None = None,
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
    """The float engine in C: alone on codes, or in the loop with the plant.

    ``measured`` given: :func:`nrcgen.sim.engine.simulate_float` on the codes. Else the loop
    as :func:`nrcgen.sim.closedloop.simulate_closed_loop` (``float``) runs it; ``direct``: the
    controller reads y itself (no ADC); ``inner_only``: the reference input is the measured
    one (then ``reference`` may be None, with ``samples``); ``saturate``: the command
    saturates (the float engine) or not; ``bias``: a constant added to a node's
    accumulator before its terms (value units; :func:`nrcgen.sim.limitcycles.predicted_offset`);
    ``sensor``, ``disturbance``: per-sample noise added to y before the ADC and to the plant
    input (:mod:`nrcgen.sim.noise`; the loop with the plant only).
    """
    if not fast_possible(fixed):  # a compiler, and ports that fit the int32 arrays
        raise NrcgenError("the float loop kernel does not apply to this design")
    n = float_loop_samples(reference, measured, samples, direct=direct, inner_only=inner_only)
    ref = None if reference is None else _codes(fixed, "reference", reference)
    meas = None if measured is None else _codes(fixed, "measured", measured)
    sensor_in, disturbance_in = loops.checked_noise(sensor, disturbance, n)
    keep = _Arrays()
    schedule = _float_schedule(fixed, bias, keep)
    rows = plant if plant is not None else plant_rows(fixed.design)
    plant_struct = _plant_struct(rows, keep)
    flags = (_SATURATE if saturate else 0) | (0 if meas is not None else _PLANT)
    flags |= (_DIRECT if direct else 0) | (_INNER_ONLY if inner_only else 0)
    meas_fmt, ref_fmt = fixed.input_formats["measured"], fixed.input_formats["reference"]
    cmd = fixed.command_format
    position = np.zeros(n) if meas is None else None
    measured_out = np.zeros(n, dtype=np.int32)
    command = np.empty(n)
    saturations = np.zeros(1, dtype=np.int64)
    adc = np.zeros(1, dtype=np.int64)
    failed = getattr(float_kernel(), _FLOAT_KERNEL)(
        n,
        flags,
        _pointer(ref, _I32),
        _pointer(meas, _I32),
        ctypes.byref(schedule),
        float(ref_fmt.lsb),
        float(meas_fmt.lsb),
        float(cmd.min_value),
        float(cmd.max_value),
        ctypes.byref(plant_struct),
        float(2.0**meas_fmt.frac),
        meas_fmt.raw_min,
        meas_fmt.raw_max,
        _pointer(sensor_in, _F64),
        _pointer(disturbance_in, _F64),
        _pointer(position, _F64),
        _pointer(measured_out, _I32),
        _pointer(command, _F64),
        _pointer(saturations, _I64),
        _pointer(adc, _I64),
    )
    if failed:
        raise NrcgenError("closed loop: the plant output is not finite")
    return LoopRun(
        position=position,
        measured=meas if meas is not None else measured_out,
        command=command,
        events={OUTPUT: int(saturations[0])},
        residue_sum={},
        active={},
        adc_saturated=int(adc[0]),
    )


def _float_schedule(fixed: FixedDesign, bias: dict[str, float] | None, keep: _Arrays) -> _Schedule:
    """The float kernel's schedule of ``fixed`` (its state zero), arrays kept in ``keep``.
    The kernel advances the state in place: a second call continues the first."""
    plan = float_plan(fixed)
    names = [*INPUTS, *(q.name for q in fixed.nodes)]
    starts = [0]
    term_signal, term_delay, term_gain = [], [], []
    for _signal, terms, _clamp in plan:
        for signal, delay, gain in terms:
            term_signal.append(signal)
            term_delay.append(delay)
            term_gain.append(gain)
        starts.append(len(term_signal))
    node_bias = [0.0] * len(plan)
    for i, (signal, _terms, _clamp) in enumerate(plan):
        node_bias[i] = float((bias or {}).get(names[signal], 0.0))
    schedule = _Schedule(
        len(names),
        len(plan),
        keep.i64([signal for signal, _, _ in plan]),
        keep.i64(starts),
        keep.i64(term_signal or [0]),
        keep.i64(term_delay or [0]),
        keep.f64(term_gain or [0.0]),
        keep.f64(node_bias),
        keep.i32([clamp is not None for _, _, clamp in plan]),
        keep.f64([0.0 if clamp is None else clamp for _, _, clamp in plan]),
        names.index(OUTPUT),
        keep.f64(np.zeros(len(names))),
        keep.f64(np.zeros(len(names))),
        keep.f64(np.zeros(len(names))),
    )
    return schedule


def _checked_codes(fixed: FixedDesign, name: str, codes: Sequence[int] | np.ndarray) -> list[int]:
    """Codes as Python ints, each in its input format (as the reference engine checks)."""
    array = np.asarray(codes)
    if array.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional")
    values = array.tolist()
    fmt = fixed.input_formats[name]
    if values:
        low, high = min(values), max(values)
        if low < fmt.raw_min or high > fmt.raw_max:
            bad = low if low < fmt.raw_min else high
            raise ValueError(f"{name} code {bad} is outside {fmt.label}")
    return [int(v) for v in values]


class BitTrueStream:
    """The bit-true engine over the consecutive chunks of one record: each :meth:`run`
    continues from the state the previous one left, and :attr:`events` counts the overflow
    and saturation events of the whole record per node. The chunks of a record give
    exactly ``simulate(fixed, record, events=True)`` (command codes and events), in memory
    for one chunk.

    ``implementation``: the observed C kernel (``{name}_observe``, its state in a buffer
    this object owns) where :func:`fast_possible`, or the reference engine's
    :class:`~nrcgen.sim.engine.BitTrueStepper` (see :func:`use_fast`; a design with
    coefficient banks: the reference engine, :func:`stream_fast`)."""

    def __init__(self, fixed: FixedDesign, implementation: Implementation = "auto") -> None:
        self._fixed = fixed
        self.fast = stream_fast(fixed, implementation)
        self.samples = 0
        self._names = [q.name for q in fixed.nodes]
        if self.fast:
            lib, name = kernel(fixed)
            self._observe = getattr(lib, f"{name}_observe")
            size = int(getattr(lib, f"{name}_state_size")())
            self._state = np.zeros(size // 8 + 1, dtype=np.int64)  # 8-byte aligned
            getattr(lib, f"{name}_observe_init")(self._state.ctypes.data)
            self._events = np.zeros(len(self._names), dtype=np.int64)
        else:
            self._stepper = BitTrueStepper(fixed)

    def run(
        self,
        reference: Sequence[int] | np.ndarray,
        measured: Sequence[int] | np.ndarray,
        banks: Sequence[int] | np.ndarray | None = None,
    ) -> np.ndarray:
        """The command codes of the next chunk: int32 (C kernel) or int64, or object for
        codes beyond 64 bits (reference engine). ``banks``: the coefficient bank of every
        sample of the chunk (None: the bank the previous chunk left, bank 0 at first)."""
        if len(reference) != len(measured):
            raise ValueError("reference and measured must have the same length")
        banks = _checked_banks(self._fixed, banks, len(reference))
        if self.fast:
            ref, meas = (
                _codes(self._fixed, n, c)
                for n, c in zip(INPUTS, (reference, measured), strict=True)
            )
            command = np.empty(ref.size, dtype=np.int32)
            self._observe(
                ref.size, ref, meas, self._state.ctypes.data, command, _pointer(self._events, _I64)
            )
        else:
            ref_list, meas_list = (
                _checked_codes(self._fixed, n, c)
                for n, c in zip(INPUTS, (reference, measured), strict=True)
            )
            out, _ = _run(self._stepper, ref_list, meas_list, False, banks)
            command = _int_array(out)
        self.samples += len(command)
        return command

    @property
    def events(self) -> dict[str, int]:
        """Overflow and saturation events so far, per node (nodes with none left out)."""
        if self.fast:
            counts = dict(zip(self._names, (int(v) for v in self._events), strict=True))
        else:
            counts = self._stepper.events
        return {name: count for name, count in counts.items() if count}


def _checked_banks(
    fixed: FixedDesign, banks: Sequence[int] | np.ndarray | None, samples: int
) -> list[int] | None:
    """A chunk's bank indices as a list, each one of the design's banks (ValueError)."""
    if banks is None:
        return None
    values = np.asarray(banks).tolist()
    check_banks(fixed, values, samples)
    return values


def _int_array(values: list[int]) -> np.ndarray:
    """int64, or object where a value does not fit 64 bits."""
    try:
        return np.array(values, dtype=np.int64)
    except OverflowError:
        return np.array(values, dtype=object)


class FloatStream:
    """The float engine over the consecutive chunks of one record (as :class:`BitTrueStream`):
    the chunks give exactly ``simulate_float(fixed, record)`` (command values and the
    command's saturation count). The C float kernel where :func:`fast_possible` (its
    schedule's state kept in this object), else :class:`~nrcgen.sim.engine.FloatStepper`
    (a design with coefficient banks: always, :func:`stream_fast`)."""

    def __init__(self, fixed: FixedDesign, implementation: Implementation = "auto") -> None:
        self._fixed = fixed
        self.fast = stream_fast(fixed, implementation)
        self.samples = 0
        if self.fast:
            self._kernel = getattr(float_kernel(), _FLOAT_KERNEL)
            self._keep = _Arrays()
            self._schedule = _float_schedule(fixed, None, self._keep)
            self._saturations = np.zeros(1, dtype=np.int64)
            self._adc = np.zeros(1, dtype=np.int64)
        else:
            self._stepper = FloatStepper(fixed)

    def run(
        self,
        reference: Sequence[int] | np.ndarray,
        measured: Sequence[int] | np.ndarray,
        banks: Sequence[int] | np.ndarray | None = None,
    ) -> np.ndarray:
        """The command values (float64) of the next chunk; ``banks`` as
        :meth:`BitTrueStream.run`'s."""
        if len(reference) != len(measured):
            raise ValueError("reference and measured must have the same length")
        fixed = self._fixed
        banks = _checked_banks(fixed, banks, len(reference))
        if self.fast:
            ref, meas = (
                _codes(fixed, n, c) for n, c in zip(INPUTS, (reference, measured), strict=True)
            )
            meas_fmt, ref_fmt = fixed.input_formats["measured"], fixed.input_formats["reference"]
            cmd = fixed.command_format
            command = np.empty(ref.size)
            self._kernel(
                ref.size,
                _SATURATE,
                _pointer(ref, _I32),
                _pointer(meas, _I32),
                ctypes.byref(self._schedule),
                float(ref_fmt.lsb),
                float(meas_fmt.lsb),
                float(cmd.min_value),
                float(cmd.max_value),
                None,
                1.0,
                meas_fmt.raw_min,
                meas_fmt.raw_max,
                None,
                None,
                None,
                None,
                _pointer(command, _F64),
                _pointer(self._saturations, _I64),
                _pointer(self._adc, _I64),
            )
        else:
            ref_list, meas_list = (
                _checked_codes(fixed, n, c)
                for n, c in zip(INPUTS, (reference, measured), strict=True)
            )
            out, _ = _run(self._stepper, ref_list, meas_list, False, banks)
            command = np.array(out, dtype=np.float64)
        self.samples += command.size
        return command

    @property
    def events(self) -> dict[str, int]:
        """The command's saturations so far (``{"command": n}``, empty when none)."""
        count = int(self._saturations[0]) if self.fast else self._stepper.events[OUTPUT]
        return {OUTPUT: count} if count else {}


def choose_bittrue_loop(
    fixed: FixedDesign, samples: int, implementation: Implementation, what: str = "this design"
) -> Callable[..., LoopRun]:
    """The bit-true loop to run: the C kernel :func:`kernel_bittrue_loop` or its Python
    reference :func:`nrcgen.sim.loops.reference_bittrue_loop` (the same arguments and
    results), as :func:`use_fast` chooses for ``samples`` samples."""
    fast = use_fast(implementation, lambda: loop_possible(fixed, samples), what)
    return kernel_bittrue_loop if fast else loops.reference_bittrue_loop


def choose_float_loop(
    fixed: FixedDesign, implementation: Implementation, what: str = "this design"
) -> Callable[..., LoopRun]:
    """The float loop to run: the C kernel :func:`kernel_float_loop` or its Python reference
    :func:`nrcgen.sim.loops.reference_float_loop`."""
    fast = use_fast(implementation, lambda: fast_possible(fixed), what)
    return kernel_float_loop if fast else loops.reference_float_loop
