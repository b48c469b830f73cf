"""``nrcgen build``: every output file of a design, as data, and the atomic writer.

:func:`build_files` is pure (``{relative path: text}``); :func:`write_build` moves a
complete build into place: it writes into a temporary directory inside the output
directory and renames it over the previous build, so an error or an interruption leaves
the previous output intact and nothing half-written. It only ever replaces a directory
that an earlier nrcgen build made (its ``.nrcgen-build`` marker says so).
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import yaml

from nrcgen import __version__, closedloop, plots, vectors
from nrcgen.codegen import build_context, design_hash, render
from nrcgen.config import Design
from nrcgen.engine import simulate_bittrue, simulate_float
from nrcgen.errors import NrcgenError
from nrcgen.pipeline import analyze_design
from nrcgen.quantize import FixedDesign
from nrcgen.report import render_markdown, to_json

MARKER = ".nrcgen-build"
REPORT_FILES = ("report/report.json", "report/report.md", "report/report.html")


def canonical_design(design: Design) -> str:
    """The validated design as YAML (sorted keys): what verify rebuilds the model from."""
    return yaml.safe_dump(design.model_dump(mode="json"), sort_keys=True, allow_unicode=False)


#: Sine frequencies whose closed-loop traces the report plots (paper Fig. 20 style).
TRACE_FREQUENCIES_HZ = (100.0, 500.0, 800.0)
#: Measured-FRF grid for the closed-loop bandwidths: dense where +-1/+-3 dB exits lie.
FRF_GRID_HZ = (
    50.0,
    100.0,
    200.0,
    300.0,
    400.0,
    500.0,
    600.0,
    650.0,
    700.0,
    750.0,
    780.0,
    800.0,
    810.0,
    820.0,
    830.0,
    840.0,
    850.0,
    860.0,
    870.0,
    880.0,
    900.0,
    950.0,
    1000.0,
    1200.0,
    1500.0,
    2000.0,
)

Progress = Callable[[str], None]


def measured_error(trace: dict[str, Any], fixed: FixedDesign) -> dict[str, float]:
    """u_fixed - u_float on the build's vectors: max, RMS (LSB and command units), SQNR."""
    error = np.asarray(trace["error"], dtype=float)
    reference = np.asarray(trace["float"], dtype=float)
    lsb = float(fixed.command_format.lsb)
    peak = float(np.max(np.abs(error)))
    rms = float(np.sqrt(np.mean(error**2)))
    signal = float(np.mean(reference**2))
    return {
        "max": peak,
        "max_lsb": peak / lsb,
        "rms": rms,
        "rms_lsb": rms / lsb,
        "sqnr_db": 10.0 * math.log10(signal / rms**2) if rms > 0 else math.inf,
        "measured_over_bound": peak / fixed.error_bound_command,
        "samples": int(error.size),
    }


def closed_loop_section(fixed: FixedDesign) -> tuple[dict[str, Any], dict[str, Any]]:
    """Table I, the measured +-1/+-3 dB bandwidths (float vs fixed) and plot traces."""
    table = closedloop.tracking_table(fixed)
    bandwidths = closedloop.measured_bandwidths(fixed, ("float", "bittrue"), np.array(FRF_GRID_HZ))
    t = fixed.design.sample_time_s
    traces = {}
    amplitude = closedloop.default_amplitude(fixed)
    for frequency in TRACE_FREQUENCIES_HZ:
        settle = closedloop.settle_samples(fixed)
        window = max(int(round(3.0 / (frequency * t))), 10)
        spec = f"sine:{frequency:g}:{amplitude!r}"
        reference = closedloop.reference_signal(spec, (settle + window) * t, t)
        result = closedloop.simulate_closed_loop(fixed, reference, engine="bittrue")
        part = slice(len(reference) - window, len(reference))
        traces[frequency] = {
            "time_s": result.time_s[part],
            "reference": result.reference[part],
            "output": result.measured[part],
        }
    section = {"amplitude": amplitude, "tracking_table": table, "bandwidths": bandwidths}
    plot_data = {"frequencies_hz": list(TRACE_FREQUENCIES_HZ), "traces": traces, "table": table}
    return section, plot_data


def build_files(design: Design, progress: Progress | None = None) -> dict[str, str]:
    """Sources, vectors, expected codes, reports and the canonical design of one build."""
    say = progress or (lambda _message: None)
    say("analysis (continuous, sampled, fixed point)")
    analysis = analyze_design(design)
    fixed = analysis.fixed
    say("code generation")
    files = render(fixed)
    reference, measured = vectors.stimulus(fixed)
    expected = simulate_bittrue(fixed, reference, measured).command
    files["vectors/stimulus.txt"] = vectors.format_vectors(reference, measured)
    files["vectors/expected.txt"] = vectors.format_expected(expected)
    say("closed-loop simulation (Table I, measured bandwidths)")
    loop_section, tracking = closed_loop_section(fixed)
    trace = plots.error_trace(fixed)
    trace["float"] = simulate_float(fixed, reference, measured).command
    context = build_context(fixed)
    digest = design_hash(fixed)
    report = analysis.to_dict()
    report["fixed"]["measured_error"] = measured_error(trace, fixed)
    report["closed_loop"] = loop_section
    report["build"] = {
        "version": __version__,
        "design_hash": digest,
        "files": sorted([*files, *REPORT_FILES, "design.yaml"]),
        "latency_cycles": context["latency_cycles"],
        "cycles_per_sample": context["cycles_per_sample"],
        "clock_hz": design.vhdl.clock_hz,
        "vector_samples": len(reference),
        "targets": list(design.targets),
    }
    files["report/report.json"] = to_json(report)
    files["report/report.md"] = render_markdown(report)
    say("plots and report.html")
    images = plots.all_plots(analysis, trace, tracking)
    files["report/report.html"] = plots.render_html(json.loads(files["report/report.json"]), images)
    files["design.yaml"] = canonical_design(design)
    files[MARKER] = f"nrcgen {__version__} build of {design.name} ({digest})\n"
    return files


def _foreign_paths(target: Path, files: dict[str, str]) -> list[str]:
    """Paths inside an earlier build that no build made (a user's files): replacing the
    directory would lose them. A build's files are the new ones and those the earlier
    build's report.json lists (the design's targets may have changed since)."""
    known = {*files, MARKER}
    try:
        report = json.loads((target / REPORT_FILES[0]).read_text(encoding="utf-8"))
        known.update(str(item) for item in report["build"]["files"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    folders = {str(parent) for item in known for parent in PurePosixPath(item).parents}
    foreign = []
    for path in sorted(target.rglob("*")):
        relative = path.relative_to(target).as_posix()
        is_folder = path.is_dir() and not path.is_symlink()
        if relative not in (folders if is_folder else known):
            foreign.append(relative)
    return foreign


def write_build(files: dict[str, str], out_dir: Path, name: str) -> Path:
    """Write ``files`` as out_dir/name atomically; returns the build directory."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise NrcgenError(f"{out_dir}: cannot build there: it is a file, not a directory")
    target = out_dir / name
    if target.exists() and not (target / MARKER).is_file():
        raise NrcgenError(
            f"{target}: exists and was not made by nrcgen build; refusing to replace it"
        )
    foreign = _foreign_paths(target, files) if target.is_dir() else []
    if foreign:
        more = f" (and {len(foreign) - 1} more)" if len(foreign) > 1 else ""
        raise NrcgenError(
            f"{target}: holds {foreign[0]!r}{more}, which nrcgen build did not make; "
            "refusing to replace it (move it out of the build directory)"
        )
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=out_dir))
        staging.chmod(0o755)  # mkdtemp makes it private; a build is an ordinary directory
    except OSError as exc:
        raise NrcgenError(f"{out_dir}: cannot write: {exc.strerror or exc}") from None
    previous: Path | None = None
    try:
        for relative, text in files.items():
            path = staging / relative
            if staging.resolve() not in path.resolve().parents:
                raise NrcgenError(f"{relative}: refusing to write outside {out_dir}")
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
        if target.exists():
            previous = Path(tempfile.mkdtemp(prefix=f".{name}.old.", dir=out_dir))
            target.replace(previous / name)
        staging.replace(target)
        if previous is not None:
            shutil.rmtree(previous, ignore_errors=True)
    except BaseException as exc:
        shutil.rmtree(staging, ignore_errors=True)
        if previous is not None:  # stopped between the two renames: put the old one back
            if not target.exists() and (previous / name).exists():
                (previous / name).replace(target)
            shutil.rmtree(previous, ignore_errors=True)
        if isinstance(exc, OSError):
            raise NrcgenError(f"{target}: cannot write: {exc.strerror or exc}") from None
        raise
    return target
