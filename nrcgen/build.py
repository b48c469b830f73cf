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
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import yaml

from nrcgen import __version__, closedloop, html_report, limitcycles, plots, vectors
from nrcgen.codegen import build_context, design_hash, render
from nrcgen.config import Design
from nrcgen.errors import NrcgenError
from nrcgen.files import directory_lock
from nrcgen.pipeline import analyze_design, refuse_unstable_dual_loop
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
    t = fixed.design.sample_time_s
    settle = closedloop.settle_samples(fixed)  # the same transient for every run
    table = closedloop.tracking_table(
        fixed, closedloop.measurable(closedloop.TABLE_FREQUENCIES_HZ, t), skip=settle
    )
    bandwidths = closedloop.measured_bandwidths(
        fixed, ("float", "bittrue"), np.array(closedloop.measurable(FRF_GRID_HZ, t)), skip=settle
    )
    traces = {}
    amplitude = closedloop.default_amplitude(fixed)
    trace_frequencies = closedloop.measurable(TRACE_FREQUENCIES_HZ, t)
    for frequency in trace_frequencies:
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
    plot_data = {"frequencies_hz": trace_frequencies, "traces": traces, "table": table}
    return section, plot_data


def build_files(design: Design, progress: Progress | None = None) -> dict[str, str]:
    """Sources, vectors, expected codes, reports and the canonical design of one build."""
    say = progress or (lambda _message: None)
    say("analysis (continuous, sampled, fixed point)")
    analysis = analyze_design(design)
    refuse_unstable_dual_loop(analysis)  # analyze reports such a loop; a build refuses it
    fixed = analysis.fixed
    say("code generation")
    files = render(fixed)
    built = vectors.build_stimulus(fixed)  # with the segments that kill the mutants
    reference, measured = built.reference, built.measured
    trace = vectors.error_trace(fixed)  # the bit-true and float runs on the vectors
    files["vectors/stimulus.txt"] = vectors.format_vectors(reference, measured)
    files["vectors/expected.txt"] = vectors.format_expected(trace["codes"])
    say("closed-loop simulation (Table I, measured bandwidths)")
    loop_section, tracking = closed_loop_section(fixed)
    say("limit cycles, the truncation offset and the plots")
    cycles = limitcycles.limit_cycles(fixed)
    images = plots.all_plots(analysis, trace, tracking)
    context = build_context(fixed)
    digest = design_hash(fixed)
    report = analysis.to_dict()
    report["fixed"]["measured_error"] = measured_error(trace, fixed)
    if built.mutation is not None:
        report["fixed"]["mutation_coverage"] = built.mutation.to_dict()
    report["closed_loop"] = loop_section
    report["limit_cycles"] = cycles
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
    say("report.html")
    report_data = json.loads(files["report/report.json"])
    files["report/report.html"] = html_report.render_html(report_data, images)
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


#: Leftovers of a build killed where no cleanup runs (SIGKILL), as
#: :func:`write_build` names them: ``.NAME.XXXXXXXX`` (staging) and ``.NAME.old.XXXXXXXX``
#: (the previous build moved aside), XXXXXXXX being :func:`tempfile.mkdtemp`'s letters.
_LEFTOVER = re.compile(r"\.(?P<name>[^./]+)\.(?P<old>old\.)?[a-z0-9_]{8}")
#: What ``.NAME.old.XXXXXXXX/NAME`` is renamed to before its removal: a half-removed
#: previous build is then never mistaken for one that can be put back.
_DISCARDED = ".nrcgen-discarded"


def _is_ours(directory: Path) -> bool:
    """A real directory that is empty or holds the build marker (which :func:`write_build`
    writes first and :func:`_remove_ours` removes last)."""
    if directory.is_symlink() or not directory.is_dir():
        return False
    return _is_build(directory) or not any(directory.iterdir())


def _is_build(directory: Path) -> bool:
    """A real directory holding the build marker (a regular file)."""
    marker = directory / MARKER
    return (
        directory.is_dir()
        and not directory.is_symlink()
        and marker.is_file()
        and not marker.is_symlink()
    )


def _remove_ours(directory: Path) -> None:
    """Remove a directory :func:`write_build` made, its marker last: interrupted, it
    leaves a directory still recognisably ours (empty or marked)."""
    try:
        for entry in directory.iterdir():
            if entry.name == MARKER:
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
        (directory / MARKER).unlink(missing_ok=True)
        directory.rmdir()
    except OSError:
        shutil.rmtree(directory, ignore_errors=True)


def _discard_previous(previous: Path, name: str) -> None:
    """Remove ``previous`` (a ``.NAME.old.XXXXXXXX`` directory and the build in it). The
    build is first renamed to ``.nrcgen-discarded``: interrupted, the removal never leaves
    a half-removed build under its own name."""
    if (previous / name).is_dir():
        (previous / name).rename(previous / _DISCARDED)
    shutil.rmtree(previous / _DISCARDED, ignore_errors=True)
    previous.rmdir()


def _recover(out_dir: Path) -> None:
    """Clean up after builds into out_dir that were killed: call only with out_dir locked
    (then no live build has a staging or old directory there).

    A previous build stranded in ``.NAME.old.XXXXXXXX/NAME`` (killed between the two
    renames) goes back to out_dir/NAME when that is missing, whichever design is being
    built now; stale staging and old directories are removed. Only directories named as
    write_build names them and holding only what it puts there are touched: a staging
    directory that is empty or holds the marker; an old directory that is empty, holds a
    ``.nrcgen-discarded`` directory, or holds exactly NAME with its marker (then removed
    only once out_dir/NAME is an nrcgen build again). Best effort: on an error the
    directory is left as it is."""
    try:
        leftovers = [
            (match, entry)
            for entry in out_dir.iterdir()
            if (match := _LEFTOVER.fullmatch(entry.name)) is not None
            and entry.is_dir()
            and not entry.is_symlink()
        ]
    except OSError:
        return
    olds = []
    for match, entry in leftovers:
        try:
            if match["old"]:
                olds.append((entry.stat().st_mtime_ns, match["name"], entry))
            elif _is_ours(entry):
                _remove_ours(entry)
        except OSError:
            continue
    for _, name, previous in sorted(olds, reverse=True):  # the newest first
        try:
            contents = [entry.name for entry in previous.iterdir()]
            build, target = previous / name, out_dir / name
            if contents == [name] and _is_build(build):
                if not target.exists() and not target.is_symlink():
                    build.rename(target)
                    previous.rmdir()
                elif _is_build(target):
                    _discard_previous(previous, name)
            elif contents == [] or (
                contents == [_DISCARDED]
                and (previous / _DISCARDED).is_dir()
                and not (previous / _DISCARDED).is_symlink()
            ):
                _discard_previous(previous, name)
        except OSError:
            continue


def write_build(
    files: dict[str, str], out_dir: Path, name: str, waiting: Progress | None = None
) -> Path:
    """Write ``files`` as out_dir/name atomically; returns the build directory.

    The files go into a staging directory ``out_dir/.NAME.XXXXXXXX`` (the marker first);
    the previous build is renamed to ``.NAME.old.XXXXXXXX/NAME``, the staging directory to
    out_dir/NAME, and the previous build is removed. An exception undoes all of that. The
    whole sequence, with the checks before it, runs under an exclusive lock on out_dir
    (:func:`nrcgen.files.directory_lock`): concurrent builds into one directory take turns,
    and under the lock the leftovers of a killed build (SIGKILL) are stale, so :func:`_recover` puts
    a stranded previous build back and removes them first. Without a lock (Windows) there
    is no such recovery. ``waiting``: told when the lock is held by another build."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise NrcgenError(f"{out_dir}: cannot build there: it is a file, not a directory")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise NrcgenError(f"{out_dir}: cannot write: {exc.strerror or exc}") from None
    with directory_lock(out_dir, waiting) as locked:
        if locked:
            _recover(out_dir)
        return _write_locked(files, out_dir, name)


def _write_locked(files: dict[str, str], out_dir: Path, name: str) -> Path:
    """:func:`write_build` once out_dir exists and is locked."""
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
        staging = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=out_dir))
        staging.chmod(0o755)  # mkdtemp makes it private; a build is an ordinary directory
    except OSError as exc:
        raise NrcgenError(f"{out_dir}: cannot write: {exc.strerror or exc}") from None
    previous: Path | None = None
    try:
        # the marker first: a killed build's staging directory is recognisably ours
        for relative in sorted(files, key=lambda relative: relative != MARKER):
            path = staging / relative
            if staging.resolve() not in path.resolve().parents:
                raise NrcgenError(f"{relative}: refusing to write outside {out_dir}")
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(files[relative], encoding="utf-8")
        if target.exists():
            previous = Path(tempfile.mkdtemp(prefix=f".{name}.old.", dir=out_dir))
            target.replace(previous / name)
        staging.replace(target)
        if previous is not None:
            try:
                _discard_previous(previous, name)
            except OSError:
                shutil.rmtree(previous, ignore_errors=True)
    except BaseException as exc:
        _remove_ours(staging)
        if previous is not None:  # stopped between the two renames: put the old one back
            if not target.exists() and (previous / name).exists():
                (previous / name).replace(target)
            shutil.rmtree(previous, ignore_errors=True)
        if isinstance(exc, OSError):
            raise NrcgenError(f"{target}: cannot write: {exc.strerror or exc}") from None
        raise
    return target
