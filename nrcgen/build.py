"""``nrcgen build``: every output file of a design, as data, and the atomic writer.

:func:`build_files` is pure (``{relative path: text}``); :func:`write_build` moves a
complete build into place: it writes into a temporary directory inside the output
directory and renames it over the previous build, so an error or an interruption leaves
the previous output intact and nothing half-written. It only ever replaces a directory
that an earlier nrcgen build made (its ``.nrcgen-build`` marker says so).
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import yaml

from nrcgen import __version__, vectors
from nrcgen.codegen import build_context, design_hash, render
from nrcgen.config import Design
from nrcgen.engine import simulate_bittrue
from nrcgen.errors import NrcgenError
from nrcgen.pipeline import analyze_design
from nrcgen.report import render_markdown, to_json

MARKER = ".nrcgen-build"


def canonical_design(design: Design) -> str:
    """The validated design as YAML (sorted keys): what verify rebuilds the model from."""
    return yaml.safe_dump(design.model_dump(mode="json"), sort_keys=True, allow_unicode=False)


def build_files(design: Design) -> dict[str, str]:
    """Sources, vectors, expected codes, reports and the canonical design of one build."""
    analysis = analyze_design(design)
    fixed = analysis.fixed
    files = render(fixed)
    reference, measured = vectors.stimulus(fixed)
    expected = simulate_bittrue(fixed, reference, measured).command
    files["vectors/stimulus.txt"] = vectors.format_vectors(reference, measured)
    files["vectors/expected.txt"] = vectors.format_expected(expected)
    context = build_context(fixed)
    digest = design_hash(fixed)
    report = analysis.to_dict() | {
        "build": {
            "version": __version__,
            "design_hash": digest,
            "files": sorted([*files, "report/report.json", "report/report.md", "design.yaml"]),
            "latency_cycles": context["latency_cycles"],
            "cycles_per_sample": context["cycles_per_sample"],
            "clock_hz": design.vhdl.clock_hz,
            "vector_samples": len(reference),
            "targets": list(design.targets),
        }
    }
    files["report/report.json"] = to_json(report)
    files["report/report.md"] = render_markdown(report)
    files["design.yaml"] = canonical_design(design)
    files[MARKER] = f"nrcgen {__version__} build of {design.name} ({digest})\n"
    return files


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
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=out_dir))
        staging.chmod(0o755)  # mkdtemp makes it private; a build is an ordinary directory
    except OSError as exc:
        raise NrcgenError(f"{out_dir}: cannot write: {exc.strerror or exc}") from None
    try:
        for relative, text in files.items():
            path = staging / relative
            if staging.resolve() not in path.resolve().parents:
                raise NrcgenError(f"{relative}: refusing to write outside {out_dir}")
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
        previous = None
        if target.exists():
            previous = Path(tempfile.mkdtemp(prefix=f".{name}.old.", dir=out_dir))
            target.replace(previous / name)
        staging.replace(target)
        if previous is not None:
            shutil.rmtree(previous, ignore_errors=True)
    except OSError as exc:
        shutil.rmtree(staging, ignore_errors=True)
        raise NrcgenError(f"{target}: cannot write: {exc.strerror or exc}") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return target
