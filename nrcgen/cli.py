"""The ``nrcgen`` command: a thin layer over the API that reads files, prints, sets exit codes.

Every :class:`NrcgenError` becomes one line on stderr and exit code 2; a stdout that is
closed or cannot be written (a full disk, a closed pipe) is such an error too; Ctrl-C is
``nrcgen: interrupted`` and exit code 130 (builds and file writes are atomic: nothing is
left half-written). Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from nrcgen import __version__
from nrcgen._files import atomic_output, check_output
from nrcgen._json import to_json
from nrcgen.analysis.continuous import Analysis, OuterLoop
from nrcgen.analysis.sampled import SampledAnalysis, SampledInnerLoop
from nrcgen.analysis.tuning import PAPER_PHASE_MARGIN_DEG
from nrcgen.design import load_design
from nrcgen.design.schema import MAX_MODES, NOMINAL, Design
from nrcgen.errors import DesignError, NrcgenError, QuantizationError
from nrcgen.fixed.gamma import GammaMatching
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.report import numbers
from nrcgen.report.data import (
    analysis_damping_rows,
    loop_state,
    margin_targets,
    measured_plant_tables,
    requirements_table,
    robustness_table,
)
from nrcgen.sim import native
from nrcgen.sim.stimulus import CommandWriter, iter_stimulus_banks


def _state(loop: SampledInnerLoop) -> str:
    return loop_state(loop.stable, loop.marginal)


def _at(where: float | None) -> str:
    return f" at {numbers.hz(where)} Hz" if where else ""


def _margins(outer: OuterLoop) -> tuple[str, str]:
    """'5.65 dB at 744.7 Hz (paper's target >= 6 dB: not met)' and the PM's likewise."""
    gm_target, pm_target = margin_targets(
        outer.gain_margin_db, outer.phase_margin_deg, outer.stable
    )
    return (
        f"{numbers.db(outer.gain_margin_db)} dB{_at(outer.gain_margin_hz)} ({gm_target})",
        f"{numbers.deg(outer.phase_margin_deg)} deg{_at(outer.crossover_hz)} ({pm_target})",
    )


def format_analysis(result: Analysis) -> str:
    """A readable summary of the continuous analysis for a person (figures rounded by
    :mod:`nrcgen.report.numbers`)."""
    inner, outer, dual = result.inner_loop, result.outer_loop, result.dual_loop
    tune = result.tuning
    if inner.marginal:
        inner_state = "marginal (pole at s = 0: gamma = 1)"
    else:
        inner_state = "stable" if inner.stable else "UNSTABLE"
    poles = ", ".join(
        f"{numbers.hz(re)}{'-' if im < 0 else '+'}{numbers.hz(abs(im))}j rad/s"
        for re, im in inner.resonant_poles_rad_s
    )
    rows = [
        ("design", result.design),
        ("sample time", f"{numbers.seconds(result.sample_time_s * 1e6)} us"),
        ("gamma = k |G(0)|", numbers.gamma(result.gamma)),
        ("k", numbers.nrc_gain(result.k, result.gamma)),
        ("", ""),
        ("inner loop G_d = G/(1 + G C_d)", inner_state),
        ("  resonant pair damping ratio", numbers.damping(inner.resonant_damping_ratio)),
        ("  resonant poles", poles),
    ]
    # the paper's rule is the ideal one-mode condition; beside it, what the real loop does
    for case, rule, n, met, zeta, complete, state in analysis_damping_rows(inner, tune.n):
        what = "complete damping" if case == "nominal" else case
        rows.append((f"  {what}, ideal one-mode rule", f"{rule}: {met} (n = {n})"))
        rows.append(
            (
                f"  {what}, this plant",
                ("completely damped" if complete == "yes" else "not completely damped")
                + f" (zeta_d = {zeta}), {state}",
            )
        )
    gain_margin, phase_margin = _margins(outer)
    rows += [
        (
            "  DC gain g/(1 - gamma)",
            numbers.figure(inner.dc_gain) if inner.dc_gain is not None else "infinite (gamma = 1)",
        ),
        (
            "  slow pole",
            f"{numbers.hz(inner.slow_pole_hz)} Hz"
            + (
                f", time constant {numbers.seconds(inner.slow_pole_time_constant_s)} s"
                if inner.slow_pole_time_constant_s
                else ""
            ),
        ),
        (
            "  delay Pade order (poles)",
            f"{inner.delay_pade_order}  (phase error "
            f"{numbers.deg(inner.delay_pade_phase_error_deg)} deg in the loop band)",
        ),
        ("", ""),
        ("outer loop L = C_t G_d", "stable" if outer.stable else "UNSTABLE"),
        ("  gain margin", gain_margin),
        ("  phase margin", phase_margin),
        ("", ""),
        ("dual loop T_yr", "stable" if dual.stable else "UNSTABLE"),
        ("  bandwidth +-1 dB", f"{numbers.hz(dual.bandwidth_1db_hz)} Hz"),
        ("  bandwidth +-3 dB", f"{numbers.hz(dual.bandwidth_3db_hz)} Hz"),
        ("  peak |T_yr|", f"{numbers.db(dual.peak_db)} dB{_at(dual.peak_hz)}"),
        ("  peak |S_yn|", f"{numbers.db(dual.sensitivity_peak_db)} dB"),
    ]
    if tune.ideal_loop is not None:
        n_range = tune.ideal_loop.n_range_pm60
        rows.append(("  nu = f1/f_crossover", numbers.figure(tune.ideal_loop.nu)))
        rows.append(
            (
                f"  ideal-loop n range for PM >= {numbers.figure(PAPER_PHASE_MARGIN_DEG)}",
                f"{numbers.figure(n_range[0])} .. {numbers.figure(n_range[1])}"
                if n_range
                else "none",
            )
        )
    if tune.bandwidth is not None:
        kp = tune.bandwidth
        rows.append(
            (
                f"  kp for {numbers.hz(kp.target_bandwidth_hz)} Hz crossover",
                f"{numbers.figure(kp.kp_loop)} (paper's 1/|G_d|: {numbers.figure(kp.kp_paper)})",
            )
        )
    width = max(len(label) for label, _ in rows)
    return "\n".join(f"{label:<{width}}  {value}".rstrip() for label, value in rows) + "\n"


def format_gamma(gamma: GammaMatching) -> str:
    """The gamma ~ 1 section of the readable output."""
    fmt = gamma.k_format
    sampled = "stable" if gamma.inner_loop.stable else "UNSTABLE"
    unstable_df1 = [row.frac_bits for row in gamma.gamma_table if not row.df1_round_stable]
    lines = [
        "",
        "gamma ~ 1 in fixed point (NRC all-pass, directed rounding)",
        f"  gamma requested / effective      {numbers.gamma(gamma.gamma_requested)} / "
        f"{numbers.gamma(gamma.gamma_effective)}  "
        f"(1 - gamma_eff = {numbers.ratio(gamma.one_minus_gamma_effective)})",
        f"  k -> k_q                         {numbers.coefficient(gamma.k, fmt.frac)} -> "
        f"{numbers.coefficient(gamma.k_quantized, fmt.frac)} "
        f"(code {gamma.k_quantized_raw}, {fmt.label})",
        f"  rounding                         {gamma.directed_rounding}",
        f"  sampled inner loop               {sampled}"
        f", slow pole {numbers.hz(gamma.inner_loop.slow_pole_hz)} Hz",
        f"  plant DC-gain error tolerated    {numbers.ratio(gamma.plant_dc_gain_error_tolerated)}",
        "  DF1 round-to-nearest unstable at "
        + (
            ", ".join(str(b) for b in unstable_df1) + " fraction bits"
            if unstable_df1
            else "no width in 8..32"
        ),
    ]
    return "\n".join(lines) + "\n"


def format_fixed(fixed: FixedDesign) -> str:
    """Node formats, proven ranges and the command error bound, for a person."""
    lines = [
        "",
        f"fixed point ({fixed.rounding.value}, {fixed.overflow.value}; "
        f"NRC {fixed.program.nrc_structure})",
        f"  |u_fixed - u_float| <= {numbers.lsb(fixed.error_bound_command_lsb)} command LSB "
        f"(budget {numbers.lsb(fixed.design.fixed_point.error_budget_lsb)})",
    ]
    width = max(len(n.name) for n in fixed.nodes)
    for node in fixed.nodes:
        kind = "rounded" if node.rounded else "exact"
        lines.append(
            f"  {node.name:<{width}}  {node.fmt.label:<10} |x| <= "
            f"{numbers.figure(node.range_bound):<10} {kind}, "
            f"accumulator {node.accumulator_bits} bits"
        )
    return "\n".join(lines) + "\n"


def format_sampled(title: str, loops: SampledAnalysis) -> str:
    """Sampled-loop margins and bandwidths (float discrete or quantized controller)."""
    inner, outer, dual = loops.inner_loop, loops.outer_loop, loops.dual_loop
    gain_margin, phase_margin = _margins(outer)
    return (
        "\n".join(
            [
                "",
                title,
                f"  inner loop {_state(inner)}, slow pole {numbers.hz(inner.slow_pole_hz)} Hz, "
                f"resonant damping ratio {numbers.damping(inner.resonant_damping_ratio)}",
                f"  outer loop {'stable' if outer.stable else 'UNSTABLE'}",
                f"    GM {gain_margin}",
                f"    PM {phase_margin}",
                f"  dual loop: +-1 dB {numbers.hz(dual.bandwidth_1db_hz)} Hz, +-3 dB "
                f"{numbers.hz(dual.bandwidth_3db_hz)} Hz, peak {numbers.db(dual.peak_db)} dB",
            ]
        )
        + "\n"
    )


#: Exit code of a command stopped by Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130


def _silence_stdout() -> None:
    """Point file descriptor 1 at the null device, so the interpreter's last flush of what
    could not be written does not fail again (with a message of its own) at exit."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
        os.close(null)


def _out(text: str) -> None:
    """Write ``text`` to stdout now: a closed or unwritable stdout is one NrcgenError line."""
    stream = sys.stdout
    if stream is None:
        raise NrcgenError("stdout: cannot write: it is closed")
    try:
        stream.write(text)
        stream.flush()
    except OSError as exc:
        _silence_stdout()
        raise NrcgenError(f"stdout: cannot write: {exc.strerror or exc}") from None


def format_banks(banks: Any) -> str:
    """The per-bank table of a design with coefficient banks (nothing without banks)."""
    if banks is None:
        return ""
    lines = [
        "",
        f"coefficient banks ({len(banks.banks)}, one datapath: the widest formats; sampled "
        "loop, quantized controller in the common formats)",
        f"  {'bank':<12} {'gamma_eff':>11} {'inner':>8} {'dual':>8} {'GM dB':>7} {'PM deg':>7} "
        f"{'+-3dB Hz':>9} {'err LSB':>8}  worst switch term",
    ]
    for bank in banks.banks:
        row = bank.to_dict()

        def state(stable: bool) -> str:
            return "stable" if stable else "UNSTABLE"

        node, ratio = bank.worst_switch
        lines.append(
            f"  {bank.name:<12} {row['gamma_effective']:>11.9g} "
            f"{state(row['inner_loop_stable']):>8} {state(row['dual_loop_stable']):>8} "
            f"{numbers.figure(row['gain_margin_db']):>7} "
            f"{numbers.figure(row['phase_margin_deg']):>7} "
            f"{numbers.figure(row['bandwidth_3db_hz']):>9} "
            f"{numbers.lsb(row['error_bound_command_lsb']):>8}  {node} x{ratio:.3g} of its range"
        )
    widths = ", ".join(
        f"{name} {fmt.word}/{fmt.integer}"
        + (
            f" (nominal {banks.banks[0].own.node(name).fmt.word})"
            if fmt.word != banks.banks[0].own.node(name).fmt.word
            else ""
        )
        for name, fmt in banks.formats.items()
    )
    lines.append(f"  common node formats (word/integer): {widths}")
    dwell = banks.dwell_samples
    lsb = float(banks.fixed.command_format.lsb)
    lines.append(
        f"  dwell: switches at least {dwell} samples "
        f"({numbers.seconds(dwell * banks.fixed.design.sample_time_s)} s) apart are covered "
        "by the range proof; across them |u_fixed - u_float| <= "
        f"{numbers.lsb(banks.fixed.switching_error_bound_command / lsb)} LSB (each bank's own "
        "bound: the table)"
    )
    return "\n".join(lines) + "\n"


def _cmd_analyze(args: argparse.Namespace) -> int:
    design = _load(args)
    result, banks = _analyze(design)
    report = result.to_dict()
    if args.json:
        out = report
        if banks is not None:
            out["banks"] = banks.to_dict()
        _out(to_json(out))
    else:
        method = design.discretization.method
        _out(
            format_analysis(result.continuous)
            + format_sampled(f"sampled loop ({method}, float controller)", result.discrete)
            + format_gamma(result.gamma)
            + format_fixed(result.fixed)
            + format_sampled("sampled loop (quantized controller)", result.fixed_loops)
            + format_computation_delay(result)
            + format_measured(report)
            + format_requirements(result)
            + format_robustness(result)
            + format_banks(banks)
        )
    note = gamma_range_note(report.get("measured_plant"))
    if note:
        _note(note)
    return 0


def gamma_range_note(measured: Any) -> str:
    """A warning when a measured G(0)'s uncertainty allows gamma = k G(0) above 1 (the
    inner loop unstable on the stage itself): empty otherwise."""
    if not isinstance(measured, dict) or measured["gamma_range"][1] <= 1.0:
        return ""
    low, high = measured["gamma_range"]
    return (
        f"plant.frf: the measured G(0) = {measured['measured_gain']:.6g} +- "
        f"{measured['measured_gain_uncertainty']:.2g} allows gamma = k G(0) up to {high:.6g} "
        "> 1: the inner loop may be unstable on the stage itself; lower damping.gamma "
        f"below {1.0 - (high - measured['gamma']):.6g} (or measure G(0) more precisely)"
    )


def format_measured(report: dict[str, Any]) -> str:
    """A measured plant's lines (the report's measured-plant section): the data and G(0),
    the Nyquist counts, the figures on the data against those on the model (``report``:
    the analysis's report.json part)."""
    table = measured_plant_tables(report)
    if table is None:
        return ""
    lines = ["", "measured plant (plant.frf)", "  " + table["summary"]]
    for name, inner, dual in table["nyquist"]:
        lines.append(f"  Nyquist on the data, {name}: inner loop {inner}; dual loop {dual}")
    if table["comparison"]:
        lines.append(
            f"  {'figure':<26}{'cont. data':>12}{'model':>12}{'fixed data':>12}{'model':>12}"
        )
        for first, *cells in table["comparison"]:
            lines.append(f"  {first:<26}" + "".join(f"{cell:>12}" for cell in cells))
    return "\n".join(lines) + "\n"


def format_requirements(result: Any) -> str:
    """The design file's requirements, per loop: value and met / NOT MET, the rows of the
    report's table (nothing when the design file sets none)."""
    from nrcgen.fixed.requirements import LOOPS, check_requirements

    checked = check_requirements(result)
    table = requirements_table({"requirements": checked.to_dict()})
    if table is None or not checked.checks:
        return ""
    lines = ["", "requirements (design file)"]
    width = max(34, *(len(row[0]) for row in table["rows"]))
    lines.append(f"  {'':{width}}" + "".join(f"{loop.replace('_', ' '):>22}" for loop in LOOPS))
    for first, *cells in table["rows"]:
        lines.append(f"  {first:{width}}" + "".join(f"{cell:>22}" for cell in cells))
    lines.append(checked.summary())
    return "\n".join(lines) + "\n"


def format_robustness(result: Any) -> str:
    """The nominal controller on every plant (the report's robustness table; nothing
    without plant variants)."""
    if not result.variants:
        return ""
    table = robustness_table({"robustness": result.robustness.to_dict()})
    assert table is not None
    rows = [table["columns"], *table["rows"]]
    widths = [max(len(str(row[i])) for row in rows) for i in range(len(rows[0]))]
    lines = ["", "robustness (the controller on the plant variants; (worst): the worst case)"]
    for row in rows:
        first, second, *cells = row
        lines.append(
            f"  {first:<{widths[0]}}  {second:<{widths[1]}}"
            + "".join(f"  {cell:>{width}}" for cell, width in zip(cells, widths[2:], strict=True))
        )
    return "\n".join(lines) + "\n"


def _analyze(design: Design) -> tuple[Any, Any]:
    """Every analysis, the sampled loops through the HDL's latency, and the coefficient
    banks (None without): ``nrcgen.build.build_analysis`` without importing the build."""
    from nrcgen.codegen import computation_delay_s
    from nrcgen.fixed.banks import design_analysis

    return design_analysis(design, computation_delay_s)


def _cmd_check(args: argparse.Namespace) -> int:
    from nrcgen.fixed.requirements import check_requirements

    design = _load(args)
    result, banks = _analyze(design)
    checked = check_requirements(result)
    if not checked.checks:
        _out(f"{args.design}: no requirements in the design file (requirements: ...)\n")
        return 0
    _out(format_requirements(result).lstrip("\n"))
    passed = checked.passed
    for bank in () if banks is None else banks.banks:
        _out(f"bank {bank.name}: {bank.requirements.summary()}\n")
        passed = passed and bank.requirements.passed
    return 0 if passed else 1


def format_computation_delay(result: Any) -> str:
    """The HDL's latency the sampled loops include (nothing without an HDL target)."""
    from nrcgen.codegen import timing

    if result.computation_delay_s == 0.0:
        return ""
    clocked = timing(result.fixed)
    return (
        f"computational delay: {clocked.architecture} HDL, {clocked.latency_cycles} of "
        f"{clocked.cycles_per_sample} cycles at {numbers.mhz(clocked.clock_hz)} MHz = "
        f"{numbers.microseconds(result.computation_delay_s)} us, added to the plant delay in both "
        "sampled loops above\n"
    )


def _closed_loop_rows(result: Any, start: int, stop: int) -> bytes:
    """Rows ``start:stop`` of the closed-loop output: time_s reference measured position
    command (physical units, ``repr`` of each double)."""
    columns = [
        np.asarray(column[start:stop], dtype=np.float64).tolist()
        for column in (
            result.time_s,
            result.reference,
            result.measured,
            result.position,
            result.command,
        )
    ]
    rows = "".join(" ".join(map(repr, row)) + "\n" for row in zip(*columns, strict=True))
    return rows.encode("ascii")


_ROWS_PER_WRITE = 65536


def _noise_text(fixed: FixedDesign) -> str:
    """The design's noise in words: each rms per sample and the seed."""
    noise, ts = fixed.design.noise, fixed.design.sample_time_s
    sensor, disturbance = noise.sensor_rms_at(ts), noise.disturbance_rms_at(ts)
    return (
        f"noise: sensor rms {numbers.figure(sensor)}, disturbance rms "
        f"{numbers.figure(disturbance)}, seed {noise.seed}"
    )


def _cmd_simulate_closed_loop(args: argparse.Namespace, fixed: FixedDesign) -> int:
    from nrcgen.sim.closedloop import MAX_SAMPLES, reference_signal, simulate_closed_loop

    if args.reference is None or args.duration is None:
        raise NrcgenError("simulate --closed-loop: needs --reference SPEC and --duration SECONDS")
    if not args.duration > 0:  # NaN too
        raise NrcgenError(f"simulate --closed-loop: --duration must be > 0, not {args.duration}")
    ts = fixed.design.sample_time_s
    if not args.duration / ts <= MAX_SAMPLES:
        raise NrcgenError(
            f"simulate --closed-loop: --duration must be at most {MAX_SAMPLES * ts:g} s "
            f"({MAX_SAMPLES:,} samples of {ts:g} s), not {args.duration:g}"
        )
    output = Path(args.output) if args.output else None
    if output is not None:
        check_output(output)
    reference = reference_signal(args.reference, args.duration, ts)
    declared = fixed.design.noise.declared
    noisy = declared and not args.no_noise and args.engine != "continuous"
    noise = fixed.design.noise if noisy else None
    result = simulate_closed_loop(fixed, reference, engine=args.engine, noise=noise)
    if not declared:
        said = ""
    elif noisy:
        said = f"; {_noise_text(fixed)}"
    else:
        why = "--no-noise" if args.no_noise else "the continuous engine has no noise model"
        said = f"; noise-free ({why})"
    if output is not None:
        with atomic_output(output) as stream:
            header = f"# time_s reference measured position command  ({args.engine}{said})\n"
            stream.write(header.encode("ascii"))
            for start in range(0, len(reference), _ROWS_PER_WRITE):
                stream.write(_closed_loop_rows(result, start, start + _ROWS_PER_WRITE))
    error = result.measured - result.reference
    events = ", ".join(f"{name} {count}" for name, count in sorted(result.events.items()) if count)
    print(
        f"{len(reference)} samples closed loop ({args.engine}); max |y - r| = "
        f"{numbers.figure(float(max(abs(error))))}, "
        f"rms {numbers.figure(float((error**2).mean() ** 0.5))}; "
        f"overflow/saturation events: {events or 'none'}{said}",
        file=sys.stderr,
    )
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from nrcgen.fixed.banks import fixed_design

    design = _load(args)
    fixed = fixed_design(design)  # with banks: every bank on the one datapath
    if args.closed_loop:
        return _cmd_simulate_closed_loop(args, fixed)
    if args.stimulus is None or args.output is None:
        raise NrcgenError("simulate: needs --stimulus FILE and --output FILE (or --closed-loop)")
    if args.engine == "continuous":
        raise NrcgenError("simulate: --engine continuous needs --closed-loop")
    output = Path(args.output)
    check_output(output)  # before any work: a device, FIFO, directory or symlink is refused
    codes = args.engine == "bittrue"
    stream = (native.BitTrueStream if codes else native.FloatStream)(fixed)
    with atomic_output(output) as handle:
        writer = CommandWriter.for_path(output, handle, fixed, codes)
        for reference, measured, banks in iter_stimulus_banks(Path(args.stimulus), fixed):
            writer.write(stream.run(reference, measured, banks))
        writer.close()
    events = ", ".join(f"{name} {count}" for name, count in sorted(stream.events.items()))
    print(
        f"{stream.samples} samples ({args.engine}); overflow/saturation events: {events or 'none'}",
        file=sys.stderr,
    )
    return 0


FIT_MARKER = "# written by nrcgen fit"
#: The marker line's digest: the first hex digits of the sha256 of the lines below it.
FIT_DIGEST_HEX = 16
#: ``-o`` reads at most this much of an existing file below its marker (a block nrcgen
#: fit writes is a few kB): a longer file is the user's.
FIT_MAX_BYTES = 65536


def _fit_marker(body: str) -> str:
    """The first line of a block nrcgen fit writes: the marker and the digest of ``body``
    (the lines below it), so that -o replaces only a file still as it wrote it."""
    digest = hashlib.sha256(body.encode("utf-8")).hexdigest()[:FIT_DIGEST_HEX]
    return f"{FIT_MARKER} (sha256 {digest} of the lines below)\n"


def _replaceable(output: Path) -> str | None:
    """Why ``-o`` must not replace the existing ``output`` (None: nrcgen fit wrote it and
    nothing was changed below its marker). Bounded reads."""
    try:
        with output.open("rb") as handle:
            first = handle.readline(256)
            body = handle.read(FIT_MAX_BYTES + 1)
    except OSError as exc:
        return f"{output}: cannot read: {exc.strerror or exc}; not replaced"
    if not first.startswith(FIT_MARKER.encode("ascii")):
        return (
            f"{output}: exists and was not written by nrcgen fit (its first line is not "
            f"'{FIT_MARKER} ...'); not replaced"
        )
    try:
        unchanged = len(body) <= FIT_MAX_BYTES and first.decode("utf-8") == _fit_marker(
            body.decode("utf-8")
        )
    except UnicodeDecodeError:
        unchanged = False
    if not unchanged:
        return (
            f"{output}: was changed since nrcgen fit wrote it (the lines below its first "
            "line no longer have the sha256 it names); not replaced"
        )
    return None


def _yaml_number(value: float) -> str:
    """A float as a YAML 1.2 number (7 significant digits; repr keeps a '.' or 'e')."""
    return repr(float(f"{value:.7g}"))


def format_fit(fit: Any, csv: Path, output: Path | None) -> str:
    """The fitted plant as a design file's ``plant:`` block (frf relative to the output's
    directory), preceded by the fit's residual per band as comments."""
    plant = fit.plant
    base = (output.parent if output is not None else Path.cwd()).resolve()
    frf = Path(os.path.relpath(csv.resolve(), base)).as_posix()
    lines = [
        f"# nrcgen {__version__} from {csv.name}: {fit.modes_chosen} modes "
        f"({fit.mode_count_reason})",
        f"# {fit.points_fitted} points fitted, cost {fit.cost:.4g}, {fit.iterations} iterations",
        "# residual per band: |G_fit - G|/|G| rms and max (%), max |error| in dB and deg",
        f"#   {'band':<22} {'from Hz':>9} {'to Hz':>9} {'points':>6} {'rms %':>7} "
        f"{'max %':>7} {'dB':>6} {'deg':>6}",
    ]
    for band in fit.bands:
        lines.append(
            f"#   {band.name:<22} {band.low_hz:>9.4g} {band.high_hz:>9.4g} {band.points:>6} "
            f"{100 * band.rms_relative:>7.3f} {100 * band.max_relative:>7.3f} "
            f"{band.max_db:>6.3f} {band.max_deg:>6.2f}"
        )
    lines += ["plant:", f"  frf: {json.dumps(frf)}", f"  gain: {_yaml_number(plant.gain)}"]
    lines.append("  modes:")
    for mode in plant.modes:
        lines.append(
            f"    - {{freq_hz: {_yaml_number(mode.freq_hz)}, zeta: {_yaml_number(mode.zeta)}, "
            f"weight: {_yaml_number(mode.weight)}}}"
        )
    if plant.actuator_hz is not None:
        lines.append(f"  actuator_hz: {_yaml_number(plant.actuator_hz)}")
    lines.append(f"  delay_s: {_yaml_number(plant.delay_s)}")
    body = "\n".join(lines) + "\n"
    return _fit_marker(body) + body


def _cmd_fit(args: argparse.Namespace) -> int:
    from nrcgen.design.fit import fit_plant
    from nrcgen.design.frf import read_frf

    csv = Path(args.frf)
    output = Path(args.output) if args.output else None
    if output is not None and check_output(output) is not None:
        refused = _replaceable(output)
        if refused is not None:
            raise NrcgenError(refused)
    if args.modes is not None and not 1 <= args.modes <= MAX_MODES:
        raise NrcgenError(f"fit: --modes must be in 1..{MAX_MODES}, not {args.modes}")
    points = read_frf(csv)
    fit = fit_plant(
        np.asarray(points.freq_hz),
        points.response,
        modes=args.modes,
        delay=not args.no_delay,
        actuator=not args.no_actuator,
    )
    text = format_fit(fit, csv, output)
    poor = fit.poor_fit_reason()
    if poor is not None:
        print(f"nrcgen: warning: fit: {poor}", file=sys.stderr, flush=True)
    if output is not None:
        with atomic_output(output) as stream:
            stream.write(text.encode("utf-8"))
        print(f"{output}: plant block ({fit.modes_chosen} modes)", file=sys.stderr)
    _out(text)
    return 0


def _say(message: str) -> None:
    """One step line on stderr (a wait for another command, or a build step)."""
    print(f"nrcgen: {message} ...", file=sys.stderr, flush=True)


def _progress() -> Any:
    """Step lines for a person at a terminal (steps that take over a second); a wait for
    another build, report or verify on the same directory is said in any case."""
    return _say if sys.stderr.isatty() else None


def _cmd_build(args: argparse.Namespace) -> int:
    from nrcgen.build import build_files, write_build

    design = _load(args)
    synthesis = None
    if args.synth:
        synthesis, problem = _synthesize(design, None, args.no_pnr)
        if problem is not None:
            raise DesignError(problem)  # before anything is written
    files = build_files(design, _progress(), synthesis=synthesis)
    target = write_build(files, Path(args.output), design.name, _say, _note)
    print(f"{target}: {len(files)} files", file=sys.stderr)
    report = json.loads(files["report/report.json"])
    note = gamma_range_note(report.get("measured_plant"))
    if note:
        _note(note)
    requirements = report.get("requirements")
    if requirements is not None and not requirements["passed"]:
        failed = [c for c in requirements["checks"] if not c["passed"]]
        first = failed[0]
        plant = "" if first["plant"] == NOMINAL else f" of plant {first['plant']}"
        _note(
            f"{len(failed)} of {len(requirements['checks'])} requirement checks not met "
            f"(first: {first['requirement']} on {first['loop']}{plant}); nrcgen check "
            f"{args.design} lists them"
        )
    return 0


def _synthesize(
    design: Design, architectures: list[str] | None, no_pnr: bool
) -> tuple[Any, str | None]:
    """The synthesis figures (one line per architecture on stderr) and why the built core
    is refused: slower than its clock and not accepted (None: it is not)."""
    from nrcgen.fixed.banks import fixed_design
    from nrcgen.verify.synth import fmax_problem, synthesize

    fixed = fixed_design(design)
    synthesis = synthesize(fixed, architectures, not no_pnr, _say)
    for name, figures in synthesis["architectures"].items():
        x, ecp5 = figures["xilinx"], figures["ecp5"]
        line = (
            f"{name}: {x['dsp48e1']} DSP48E1, {x['lut']} LUT, {x['ff']} FF, "
            f"{x['carry4']} CARRY4, {x['bram']} BRAM"
        )
        if ecp5 is not None:
            line += f"; Fmax {ecp5['fmax_mhz']:.1f} MHz on {ecp5['device']}"
        print(line, file=sys.stderr)
    problem = fmax_problem(fixed, synthesis)
    return synthesis, None if design.accept.fmax_shortfall else problem


def _cmd_synth(args: argparse.Namespace) -> int:
    from nrcgen.build import build_files, write_report
    from nrcgen.codegen import HDL_TARGETS

    build = Path(args.build)
    design_file = build / "design.yaml"
    if not design_file.is_file():
        raise NrcgenError(f"{build}: not an nrcgen build (no design.yaml)")
    design = load_design(design_file)
    args.design, args.loaded = str(design_file), True
    if not any(target in HDL_TARGETS for target in design.targets):
        raise DesignError("targets: the build has no HDL target to synthesize")
    synthesis, problem = _synthesize(design, args.architecture, args.no_pnr)
    files = build_files(design, _progress(), synthesis=synthesis)
    target = write_report(files, build.resolve().parent, design.name, _say, _note)
    print(f"{target}: report.json, report.md, report.html with the synthesis", file=sys.stderr)
    if problem is not None:  # the figures are in the report either way
        raise DesignError(problem)
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from nrcgen.build import build_files, write_report

    design = _load(args)
    files = build_files(design, _progress())
    target = write_report(files, Path(args.output), design.name, _say, _note)
    print(f"{target}: report.json, report.md, report.html", file=sys.stderr)
    return 0


def _note(message: str) -> None:
    """What a build or report left alone, kept or put back (one line on stderr)."""
    print(f"nrcgen: note: {message}", file=sys.stderr, flush=True)


def _cmd_verify(args: argparse.Namespace) -> int:
    from nrcgen.verify.tools import run_verification

    stimulus = Path(args.stimulus) if args.stimulus else None
    result = run_verification(Path(args.build), stimulus, _say)
    _out("".join(f"{target.summary()}\n" for target in result.results))
    return 0 if result.passed else 1


class _LostOutput(Exception):
    """--help or --version could not be written (argparse would drop the error)."""


class _Parser(argparse.ArgumentParser):
    """argparse, except that a help or version text that cannot be written is an error
    (argparse ignores OSError there: ``nrcgen --help > /dev/full`` exited 0)."""

    def _print_message(self, message: str, file: Any = None) -> None:
        if not message:
            return
        stream = file or sys.stderr
        try:
            stream.write(message)
            stream.flush()
        except ValueError:
            raise _LostOutput("it is closed") from None
        except OSError as exc:
            raise _LostOutput(exc.strerror or str(exc)) from None
        except AttributeError:  # no stream at all (pythonw)
            pass


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="nrcgen",
        description="Bit-true fixed-point C and VHDL from an NRC + tracking controller design.",
    )
    parser.add_argument("--version", action="version", version=f"nrcgen {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    analyze_cmd = commands.add_parser("analyze", help="continuous dual-loop analysis")
    analyze_cmd.add_argument("design", help="design.yaml")
    analyze_cmd.add_argument("--json", action="store_true", help="one JSON object on stdout")
    analyze_cmd.set_defaults(run=_cmd_analyze)
    simulate_cmd = commands.add_parser("simulate", help="run the fixed-point controller")
    simulate_cmd.add_argument("design", help="design.yaml")
    simulate_cmd.add_argument(
        "--stimulus",
        help="lines 'reference measured' of raw input codes (a design with banks: "
        "'reference measured [bank]'), or an (N, 2) (or (N, 3)) .npy",
    )
    simulate_cmd.add_argument(
        "--output",
        help="raw command codes (bittrue) or command values (float), text or .npy; "
        "with --closed-loop: time, reference, measured, position, command",
    )
    simulate_cmd.add_argument(
        "--engine", choices=("bittrue", "float", "continuous"), default="bittrue"
    )
    simulate_cmd.add_argument(
        "--closed-loop",
        action="store_true",
        help="the controller in the loop with the sampled plant",
    )
    simulate_cmd.add_argument("--reference", help="sine:F:A | step:A | chirp:F0:F1:A | file:PATH")
    simulate_cmd.add_argument("--duration", type=float, help="closed-loop duration in seconds")
    simulate_cmd.add_argument(
        "--no-noise",
        action="store_true",
        help="with --closed-loop: leave out the design file's noise (sensor, disturbance)",
    )
    simulate_cmd.set_defaults(run=_cmd_simulate)
    build_cmd = commands.add_parser("build", help="generate C, VHDL, vectors and reports")
    build_cmd.add_argument("design", help="design.yaml")
    build_cmd.add_argument(
        "-o",
        "--output",
        default="generated",
        help="output directory; the build goes to OUTPUT/NAME (default: generated)",
    )
    build_cmd.add_argument(
        "--synth",
        action="store_true",
        help="also synthesize every architecture (yosys, nextpnr-ecp5) into the report",
    )
    build_cmd.add_argument(
        "--no-pnr", action="store_true", help="with --synth: yosys only, no place and route"
    )
    build_cmd.set_defaults(run=_cmd_build)
    report_cmd = commands.add_parser("report", help="report.json, report.md, report.html only")
    report_cmd.add_argument("design", help="design.yaml")
    report_cmd.add_argument(
        "-o",
        "--output",
        default="reports",
        help="output directory; the report goes to OUTPUT/NAME/report (default: reports)",
    )
    report_cmd.set_defaults(run=_cmd_report)
    verify_cmd = commands.add_parser("verify", help="check the generated C and VHDL bit-exactly")
    verify_cmd.add_argument("build", help="a build directory DIR/NAME")
    verify_cmd.add_argument("--stimulus", help="other vectors ('reference measured' lines)")
    verify_cmd.set_defaults(run=_cmd_verify)
    check_cmd = commands.add_parser(
        "check", help="check the design file's requirements on every loop (exit 1: not met)"
    )
    check_cmd.add_argument("design", help="design.yaml")
    check_cmd.set_defaults(run=_cmd_check)
    fit_cmd = commands.add_parser(
        "fit", help="fit the modal plant to a measured frequency response (CSV)"
    )
    fit_cmd.add_argument("frf", help="measured.csv: freq_hz and re,im or magnitude and phase")
    fit_cmd.add_argument("--modes", type=int, help="number of modes (default: chosen)")
    fit_cmd.add_argument("--no-delay", action="store_true", help="fit no delay")
    fit_cmd.add_argument("--no-actuator", action="store_true", help="fit no actuator pole")
    fit_cmd.add_argument(
        "-o", "--output", help="write the plant: block here (only over a file nrcgen fit wrote)"
    )
    fit_cmd.set_defaults(run=_cmd_fit)
    synth_cmd = commands.add_parser(
        "synth", help="synthesize a build's HDL (yosys; nextpnr-ecp5 for Fmax) into its report"
    )
    synth_cmd.add_argument("build", help="a build directory DIR/NAME")
    synth_cmd.add_argument(
        "--architecture",
        choices=["shared-mac", "node-per-cycle"],
        action="append",
        help="only this architecture (repeatable; default: every one that computes the design)",
    )
    synth_cmd.add_argument("--no-pnr", action="store_true", help="yosys only, no place and route")
    synth_cmd.set_defaults(run=_cmd_synth)
    return parser


def _load(args: argparse.Namespace) -> Design:
    """The command's design; errors after this name its file (see :func:`main`)."""
    design = load_design(args.design)
    args.loaded = True
    return design


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except KeyboardInterrupt:
        print("nrcgen: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except _LostOutput as exc:  # --help or --version to a full or closed stdout
        _silence_stdout()
        print(f"nrcgen: error: stdout: cannot write: {exc}", file=sys.stderr)
        return 2
    except SystemExit:  # --help, --version, a usage error: flushed here, not at exit
        with contextlib.suppress(OSError, ValueError, AttributeError):
            sys.stdout.flush()
        _silence_stdout()
        raise
    try:
        return int(args.run(args))
    except NrcgenError as exc:
        message = str(exc)
        later = getattr(args, "loaded", False)  # loading names the file itself
        if later and isinstance(exc, QuantizationError | DesignError):
            message = f"{args.design}: {message}"  # a later stage: name the design file too
        print(f"nrcgen: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("nrcgen: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    raise SystemExit(main())
