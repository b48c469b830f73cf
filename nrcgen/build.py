"""``nrcgen build``: every output file of a design, as data, and the atomic writer.

:func:`build_files` is pure (``{relative path: text}``); :func:`write_build` moves a
complete build into place: it writes into a temporary directory inside the output
directory and renames it over the previous build, so an error or an interruption leaves
the previous output intact and nothing half-written; :func:`write_report` does the same
for OUT/NAME/report only. It replaces OUT/NAME only when its ``.nrcgen-build`` marker
names the design and it holds a build's files only, and removes or restores nothing else
but the temporary directories the journal of :mod:`nrcgen._outdir` proves its own.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import yaml

from nrcgen import __version__, _outdir
from nrcgen._json import to_json
from nrcgen.analysis.sampled import analyze_sampled
from nrcgen.codegen import (
    ARCHITECTURES,
    HDL_TARGETS,
    architecture_choice,
    computation_delay_s,
    design_hash,
    render,
    timing,
)
from nrcgen.design.schema import Design
from nrcgen.errors import DesignError, NrcgenError
from nrcgen.fixed.banks import BankSet, design_analysis
from nrcgen.fixed.design_analysis import DesignAnalysis, analyze_design, refuse_unstable_dual_loop
from nrcgen.fixed.quantize import FixedDesign, fixed_controller
from nrcgen.fixed.requirements import check_requirements
from nrcgen.report import figures as plots
from nrcgen.report import html as html_report
from nrcgen.report.data import render_markdown
from nrcgen.sim import closedloop, limitcycles
from nrcgen.sim.noise import describe as describe_noise
from nrcgen.sim.switching import bank_round_trips
from nrcgen.verify import vectors

MARKER = _outdir.MARKER
REPORT_FILES = ("report/report.json", "report/report.md", "report/report.html")


#: A build's copy of a measured plant response (plant.frf), beside its design.yaml.
FRF_FILE = "plant_frf.csv"


def canonical_design(design: Design) -> str:
    """The validated design as YAML (sorted keys): what verify rebuilds the model from. A
    measured plant's file is the build's copy (:data:`FRF_FILE`), named with its digest."""
    data = design.model_dump(mode="json")
    # a bank gives what it changes: a key it leaves out is the nominal's, a null it gives
    # is a change (the low-pass removed, say)
    data["banks"] = [bank.model_dump(mode="json", exclude_unset=True) for bank in design.banks]
    for path, (keys, _) in measured_files(design).items():
        entry = data
        for key in keys:
            entry = entry[key]
        entry["frf"]["file"] = path
    return yaml.safe_dump(data, sort_keys=True, allow_unicode=False)


def measured_files(design: Design) -> dict[str, tuple[tuple[Any, ...], str]]:
    """A build's copies of the measured responses (the nominal plant's :data:`FRF_FILE`,
    a measured variant's ``plant_frf_NAME.csv``): path -> (where its ``frf`` sits in the
    design's dump, the CSV text)."""
    out: dict[str, tuple[tuple[Any, ...], str]] = {}
    if design.plant.frf is not None:
        out[FRF_FILE] = (("plant",), design.plant.frf.points.csv())
    for index, variant in enumerate(design.plant.variants):
        if variant.plant is not None and variant.plant.frf is not None:
            path = f"plant_frf_{variant.name}.csv"
            out[path] = (("plant", "variants", index, "plant"), variant.plant.frf.points.csv())
    return out


Progress = Callable[[str], None]


def measured_error(trace: dict[str, Any], fixed: FixedDesign) -> dict[str, float]:
    """u_fixed - u_float on the build's vectors: max, RMS (LSB and command units), SQNR, and
    the peak over the trace's bound (with coefficient banks the one across switches)."""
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
        "measured_over_bound": peak / float(trace["bound"]),
        "samples": int(error.size),
    }


def closed_loop_section(fixed: FixedDesign) -> tuple[dict[str, Any], dict[str, Any]]:
    """Table I, the measured +-1/+-3 dB bandwidths (float vs fixed) and plot traces.

    The FRF grid and the trace frequencies come from the design's analytic loop, built
    once here: its band edges, crossover and resonances (``closedloop.default_frf_grid``,
    ``closedloop.trace_frequencies``). The design's ``noise:``, when declared, enters
    Table I beside the noise-free figures (``closedloop.tracking_table``; the section's
    ``noise``: its levels); the bandwidths and traces stay noise-free."""
    t = fixed.design.sample_time_s
    noise = fixed.design.noise
    engines: tuple[closedloop.Engine, ...] = ("float", "bittrue")
    settle = closedloop.settle_samples(fixed)  # the same transient for every run
    loops = closedloop.analytic_loops(fixed, engines)  # the analytic T_yr, built once
    table = closedloop.tracking_table(
        fixed,
        closedloop.measurable(closedloop.TABLE_FREQUENCIES_HZ, t),
        engines=engines,
        skip=settle,
        loops=loops,
        noise=noise,
    )
    bandwidths = closedloop.measured_bandwidths(fixed, engines, skip=settle, loops=loops)
    traces = {}
    amplitude = closedloop.default_amplitude(fixed)
    trace_frequencies = closedloop.trace_frequencies(fixed, loops["bittrue"])
    for frequency in trace_frequencies:
        window = max(int(round(closedloop.TRACE_PERIODS / (frequency * t))), 10)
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
    levels = describe_noise(noise, t)
    if levels is not None:
        section["noise"] = levels
    plot_data = {"frequencies_hz": trace_frequencies, "traces": traces, "table": table}
    return section, plot_data


def analyze(design: Design) -> DesignAnalysis:
    """Every analysis of a design, the sampled loops closed through the computational delay
    of the HDL it builds (``nrcgen analyze`` and the build show the same margins)."""
    return analyze_design(design, computation_delay_s)


def hardware_section(
    analysis: DesignAnalysis, synthesis: dict[str, Any] | None = None
) -> dict[str, Any] | None:
    """report.json's ``hardware``: the architecture built and why, its latency against the
    sample period, the other architectures' latencies, and the sampled margins without the
    computational delay beside those with it (None without an HDL target)."""
    fixed = analysis.fixed
    design = fixed.design
    if not any(target in HDL_TARGETS for target in design.targets):
        return None
    chosen, why = architecture_choice(fixed)
    clocked = timing(fixed)
    architectures: dict[str, Any] = {}
    for name in ARCHITECTURES:
        try:
            other = timing(fixed, name)
        except NrcgenError as error:
            architectures[name] = {"supported": False, "reason": str(error)}
            continue
        architectures[name] = {
            "supported": True,
            "latency_cycles": other.latency_cycles,
            "latency_s": other.latency_s,
            "latency_share": other.latency_cycles / other.cycles_per_sample,
            "fits": other.fits,
        }
    plain = analyze_sampled(design, fixed_controller(fixed)).outer_loop
    emitted = analysis.fixed_loops.outer_loop
    return {
        "architecture": chosen,
        "chosen_by": why,
        "clock_hz": clocked.clock_hz,
        "cycles_per_sample": clocked.cycles_per_sample,
        "latency_cycles": clocked.latency_cycles,
        "latency_s": clocked.latency_s,
        "latency_share": clocked.latency_cycles / clocked.cycles_per_sample,
        "computation_delay_s": analysis.computation_delay_s,
        "margins": {
            "without_latency": {
                "gain_margin_db": plain.gain_margin_db,
                "phase_margin_deg": plain.phase_margin_deg,
            },
            "with_latency": {
                "gain_margin_db": emitted.gain_margin_db,
                "phase_margin_deg": emitted.phase_margin_deg,
            },
        },
        "architectures": architectures,
        "synthesis": synthesis,
    }


def build_analysis(design: Design) -> tuple[DesignAnalysis, BankSet | None]:
    """The analysis a build generates from: :func:`analyze`'s, or for a design with
    coefficient banks bank 0's analysis on the common datapath with the banked
    FixedDesign (every bank's codes, :mod:`nrcgen.fixed.banks`) and the bank set."""
    return design_analysis(design, computation_delay_s)


def build_files(
    design: Design, progress: Progress | None = None, synthesis: dict[str, Any] | None = None
) -> dict[str, str]:
    """Sources, vectors, expected codes, reports and the canonical design of one build
    (``synthesis``: :func:`nrcgen.verify.synth.synthesize`'s figures, for the report)."""
    say = progress or (lambda _message: None)
    say("analysis (continuous, sampled, fixed point)")
    analysis, banks = build_analysis(design)
    refuse_unstable_dual_loop(analysis)  # analyze reports such a loop; a build refuses it
    for bank in () if banks is None else banks.banks[1:]:
        try:
            refuse_unstable_dual_loop(bank.analysis)
        except DesignError as exc:
            raise DesignError(f"banks[{bank.index - 1}] ({bank.name!r}): {exc}") from None
    fixed = analysis.fixed
    say("code generation")
    files = render(fixed)
    built = vectors.build_stimulus(fixed)  # with the segments that kill the mutants
    reference, measured = built.reference, built.measured
    trace = vectors.error_trace(fixed, built=built)  # the bit-true and float runs on them
    files["vectors/stimulus.txt"] = vectors.format_vectors(reference, measured, banks=built.banks)
    files["vectors/expected.txt"] = vectors.format_expected(trace["codes"])
    say("closed-loop simulation (Table I, measured bandwidths)")
    loop_section, tracking = closed_loop_section(analysis.time_domain_fixed)
    say("limit cycles, the truncation offset and the plots")
    cycles = limitcycles.limit_cycles(analysis.time_domain_fixed)
    images = plots.all_plots(analysis, trace, tracking)
    clocked = timing(fixed)
    digest = design_hash(fixed)
    report = analysis.to_dict()
    fixed_part = analysis.fixed_dict()
    fixed_part["measured_error"] = measured_error(trace, fixed)
    if built.mutation is not None:
        fixed_part["mutation_coverage"] = built.mutation.to_dict()
    report["fixed"] = fixed_part
    report["closed_loop"] = loop_section
    report["limit_cycles"] = cycles
    if banks is not None:
        say("coefficient banks: the switching transients")
        switching = bank_round_trips(analysis.time_domain_fixed)
        report["banks"] = banks.to_dict() | {"switching": switching.to_dict()}
        images["bank_switching"] = plots.bank_switching_plot(switching, design.name)
    checked = check_requirements(analysis)
    if checked.checks:
        report["requirements"] = checked.to_dict()
    hardware = hardware_section(analysis, synthesis)
    if hardware is not None:
        report["hardware"] = hardware
    report["build"] = {
        "version": __version__,
        "design_hash": digest,
        "files": sorted([*files, *REPORT_FILES, "design.yaml", *measured_files(design)]),
        "latency_cycles": clocked.latency_cycles,
        "cycles_per_sample": clocked.cycles_per_sample,
        "clock_hz": design.clock_hz,
        "vector_samples": len(reference),
        "targets": list(design.targets),
    }
    files["report/report.json"] = to_json(report)
    files["report/report.md"] = render_markdown(report)
    say("report.html")
    report_data = json.loads(files["report/report.json"])
    files["report/report.html"] = html_report.render_html(report_data, images)
    files["design.yaml"] = canonical_design(design)
    for path, (_, text) in measured_files(design).items():
        files[path] = text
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


def _check_replaceable(target: Path, name: str, files: dict[str, str]) -> None:
    """out_dir/NAME may be replaced: missing, or a real directory whose marker names the
    design and that holds only a build's files."""
    if not (target.is_symlink() or target.exists()):
        return
    if not _outdir.is_real_dir(target) or not _outdir.marker_names(
        _outdir.read_marker(target), name
    ):
        raise NrcgenError(
            f"{target}: exists and was not made by nrcgen build; refusing to replace it"
        )
    foreign = _foreign_paths(target, files)
    if foreign:
        more = f" (and {len(foreign) - 1} more)" if len(foreign) > 1 else ""
        raise NrcgenError(
            f"{target}: holds {foreign[0]!r}{more}, which nrcgen build did not make; "
            "refusing to replace it (move it out of the build directory)"
        )


def write_build(
    files: dict[str, str],
    out_dir: Path,
    name: str,
    waiting: Progress | None = None,
    notes: Progress | None = None,
) -> Path:
    """Write ``files`` as out_dir/name atomically; returns the build directory.

    out_dir/NAME is replaced only when its marker names the design and it holds nothing a
    build did not make; the files go into a staging directory beside it, which is renamed
    into place (:func:`nrcgen._outdir.replace`: journaled, so that a killed build's
    directories are told from a user's by proof, not by name). The whole sequence runs
    under an exclusive lock on out_dir (:func:`nrcgen._files.directory_lock`): concurrent
    builds take turns, and a killed build's leftovers are dealt with first. ``waiting``:
    told when the lock is held by another command; ``notes``: told what was left alone or
    put back after a killed build."""
    out_dir = Path(out_dir)
    with _outdir.locked(out_dir, waiting, notes) as journal:
        if not _outdir.marker_names(files.get(MARKER), name):
            raise ValueError(f"files must hold a {MARKER} marker naming {name!r}")
        target = out_dir / name
        _check_replaceable(target, name, files)
        return _outdir.replace(out_dir, journal, "", name, files, files[MARKER])


def write_report(
    files: dict[str, str],
    out_dir: Path,
    name: str,
    waiting: Progress | None = None,
    notes: Progress | None = None,
) -> Path:
    """Write the report files of a build (``files``: :func:`build_files`) as
    out_dir/name/report, atomically, touching nothing else of out_dir/name; returns the
    report directory.

    Without out_dir/name the report comes with its design.yaml and marker (a build
    without sources, which a build replaces). Else out_dir/name must be an nrcgen build of
    the design, and a present report/ may hold only report files. A ``verification``
    recorded in the old report.json is kept when the build's marker is this one (same
    nrcgen, same design: the sources it checked are this report's); otherwise it is
    dropped, and ``notes`` is told."""
    out_dir = Path(out_dir)
    with _outdir.locked(out_dir, waiting, notes) as journal:
        build = out_dir / name
        if not (build.is_symlink() or build.exists()):
            kept = (*REPORT_FILES, "design.yaml", MARKER)
            keep = {
                path: text
                for path, text in files.items()
                if path in kept or (path.startswith("plant_frf") and path.endswith(".csv"))
            }
            _outdir.replace(out_dir, journal, "", name, keep, files[MARKER])
            return build / "report"
        if not _outdir.is_real_dir(build) or not _outdir.marker_names(
            _outdir.read_marker(build), name
        ):
            raise NrcgenError(
                f"{build}: exists and was not made by nrcgen; refusing to write its report there"
            )
        target = build / "report"
        names = [PurePosixPath(path).name for path in REPORT_FILES]
        report = {PurePosixPath(path).name: files[path] for path in REPORT_FILES}
        if target.is_symlink() or target.exists():
            if not _outdir.is_real_dir(target):
                raise NrcgenError(
                    f"{target}: exists and was not made by nrcgen; refusing to replace it"
                )
            present, folders = _outdir.listing(target)
            foreign = [p for p in present if p not in names] + folders
            if foreign:
                raise NrcgenError(
                    f"{target}: holds {foreign[0]!r}, which nrcgen did not make; "
                    "refusing to replace it (move it out of the report directory)"
                )
            report["report.json"] = _kept_verification(
                build, target, report["report.json"], files[MARKER], notes
            )
        return _outdir.replace(out_dir, journal, name, "report", report, None)


def _kept_verification(
    build: Path, report_dir: Path, new_json: str, marker: str, notes: Progress | None
) -> str:
    """The new report.json, with the old one's recorded verification when it still holds."""
    try:
        old = json.loads((report_dir / "report.json").read_text(encoding="utf-8"))
        recorded = old["verification"]
    except (OSError, ValueError, KeyError, TypeError):
        return new_json
    if _outdir.read_marker(build) != marker:
        if notes is not None:
            notes(
                f"{report_dir}/report.json: the recorded verification is dropped: it "
                f"checked the sources of another build than this report's (see {MARKER})"
            )
        return new_json
    data = json.loads(new_json)
    data["verification"] = recorded
    return to_json(data)
