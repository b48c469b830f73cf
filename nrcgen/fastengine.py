"""A fast bit-true engine: the generated C itself, compiled once and called through ctypes.

The kernel is ``c/NAME.c`` / ``c/NAME.h`` exactly as :func:`nrcgen.codegen.render` writes
them (the sources ``nrcgen verify`` proves bit-exact against the reference engine) plus a
batch wrapper rendered from ``templates/c/batch.c.j2``::

    void NAME_run(int64_t n, const int32_t *reference, const int32_t *measured,
                  int32_t *command);

which initialises a state and steps ``n`` samples. It is compiled with
``cc -std=c99 -O2 -shared -fPIC`` (``$CC`` overrides ``cc``) into a cache directory
(``$XDG_CACHE_HOME/nrcgen-fast`` if set, else ``<tempdir>/nrcgen-fast-<uid>``), one shared
library per sha256 of (generated sources, compiler, compiler version, flags); a second
call with the same design reuses it, in this process without even touching the disk.

The reference engine (:func:`nrcgen.engine.simulate_bittrue`, Python ints) stays the
oracle: the fast engine computes the same command codes but counts no overflow or
saturation events and records no traces. :func:`simulate` with ``engine="auto"`` uses the
fast engine only when a compiler exists, the design fits the generated C, and neither
traces nor events are asked for; otherwise it runs the reference engine.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nrcgen.codegen import _environment, build_context
from nrcgen.engine import SimulationResult, simulate_bittrue
from nrcgen.errors import NrcgenError
from nrcgen.program import INPUTS
from nrcgen.quantize import FixedDesign

CFLAGS = ("-std=c99", "-O2", "-shared", "-fPIC")
ENGINES = ("auto", "fast", "reference")
_TEMPLATES = {"{name}.h": "c/controller.h.j2", "{name}.c": "c/controller.c.j2"}
_BATCH_TEMPLATE = "c/batch.c.j2"

#: How many shared libraries this process compiled (a cache hit does not count).
compile_count = 0
_loaded: dict[str, ctypes.CDLL] = {}
_compiler_ids: dict[str, str] = {}
_by_object: dict[int, tuple[weakref.ref[FixedDesign], str, str]] = {}


@dataclass
class EngineResult(SimulationResult):
    """A :class:`~nrcgen.engine.SimulationResult` that names the engine that computed it.

    ``engine == "fast"``: ``command`` is a numpy int32 array and ``overflows`` is empty
    because the fast kernel does not count events (not because there were none).
    """

    engine: str = "reference"


def compiler() -> str:
    """The C compiler command: ``$CC`` or ``cc``."""
    return os.environ.get("CC", "cc")


def available() -> bool:
    """Whether a C compiler exists (the fast engine can be built)."""
    return shutil.which(compiler()) is not None


def cache_dir() -> Path:
    """Where the compiled kernels live (created on demand, private to the user)."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "nrcgen-fast"
    uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
    return Path(tempfile.gettempdir()) / f"nrcgen-fast-{uid}"


def sources(fixed: FixedDesign) -> dict[str, str]:
    """The kernel's sources {file name: text}: the generated C plus the batch wrapper.

    Raises :class:`~nrcgen.errors.QuantizationError` when the design does not fit the
    generated C (ports over 32 bits, accumulators over 64), as ``nrcgen build`` would.
    """
    context = build_context(fixed)
    env = _environment()
    name = context["name"]
    files = {
        path.format(name=name): env.get_template(t).render(context)
        for path, t in _TEMPLATES.items()
    }
    files[f"{name}_batch.c"] = env.get_template(_BATCH_TEMPLATE).render(context)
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
    for part in (_compiler_id(cc), " ".join(CFLAGS), *sorted(files.items())):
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
                [cc, *CFLAGS, "-o", str(out), *c_files], capture_output=True, check=False
            )
        except OSError as exc:
            raise NrcgenError(f"{cc}: cannot run: {exc}") from None
        if done.returncode != 0:
            stderr = done.stderr.decode("utf-8", "replace").strip()[:2000]
            raise NrcgenError(f"{cc} failed on the fast kernel: {stderr}")
        out.replace(library)
    compile_count += 1


def _key(fixed: FixedDesign, cc: str) -> tuple[str, dict[str, str] | None]:
    """The cache key of a design; rendering is skipped for a design object seen before."""
    seen = _by_object.get(id(fixed))
    if seen is not None and seen[0]() is fixed and seen[1] == cc:
        return seen[2], None
    files = sources(fixed)
    key = _cache_key(files, cc)
    _by_object[id(fixed)] = (weakref.ref(fixed), cc, key)
    weakref.finalize(fixed, _by_object.pop, id(fixed), None)
    return key, files


def kernel(fixed: FixedDesign) -> tuple[ctypes.CDLL, str]:
    """The loaded shared library of a design and its design name (compiled if needed)."""
    cc = compiler()
    key, files = _key(fixed, cc)
    name = fixed.design.name
    if key not in _loaded:
        files = files if files is not None else sources(fixed)
        library = cache_dir() / f"{name}-{key[:24]}.so"
        if not library.is_file():
            _compile(files, library, cc)
        lib = ctypes.CDLL(str(library))
        run = getattr(lib, f"{name}_run")
        pointer = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")
        run.argtypes = [ctypes.c_int64, pointer, pointer, pointer]
        run.restype = None
        _loaded[key] = lib
    return _loaded[key], name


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
    kernel of a design object is looked up once (its sources rendered and hashed) and then
    remembered for that object: do not mutate a FixedDesign between calls.
    """
    if len(reference) != len(measured):
        raise ValueError("reference and measured must have the same length")
    ref, meas = (_codes(fixed, n, c) for n, c in zip(INPUTS, (reference, measured), strict=True))
    lib, name = kernel(fixed)
    command = np.empty(ref.size, dtype=np.int32)
    getattr(lib, f"{name}_run")(ref.size, ref, meas, command)
    return command


def fast_possible(fixed: FixedDesign) -> bool:
    """A compiler exists and the design fits the generated C."""
    if not available():
        return False
    try:
        build_context(fixed)
    except NrcgenError:
        return False
    return True


def simulate(
    fixed: FixedDesign,
    reference: Sequence[int] | np.ndarray,
    measured: Sequence[int] | np.ndarray,
    engine: str = "auto",
    *,
    trace: bool = False,
    events: bool = False,
) -> EngineResult:
    """Bit-true command codes from the engine ``engine`` chooses.

    ``"reference"``: :func:`nrcgen.engine.simulate_bittrue` (the oracle: events per node,
    optional traces). ``"fast"``: :func:`simulate_fast` (no events, no traces; asking for
    them is an error). ``"auto"``: fast when :func:`fast_possible` and neither ``trace``
    nor ``events`` is requested, else the reference.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, not {engine!r}")
    if engine == "fast" and (trace or events):
        raise ValueError("the fast engine counts no events and records no traces")
    use_fast = engine == "fast" or (
        engine == "auto" and not trace and not events and fast_possible(fixed)
    )
    if use_fast:
        return EngineResult(simulate_fast(fixed, reference, measured), {}, None, "fast")
    ref = np.asarray(reference).tolist() if isinstance(reference, np.ndarray) else reference
    meas = np.asarray(measured).tolist() if isinstance(measured, np.ndarray) else measured
    result = simulate_bittrue(fixed, ref, meas, trace=trace)
    return EngineResult(result.command, result.overflows, result.traces, "reference")
