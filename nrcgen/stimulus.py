"""Stimulus files: lines ``reference measured`` of raw input codes (``nrcgen simulate``,
``nrcgen verify --stimulus``, the build's vectors/stimulus.txt)."""

from __future__ import annotations

from pathlib import Path

from nrcgen.errors import NrcgenError
from nrcgen.quantize import FixedDesign


def read_stimulus(path: Path, fixed: FixedDesign) -> tuple[list[int], list[int]]:
    """Lines ``reference measured`` as raw integer codes; blank lines and # comments skipped."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise NrcgenError(f"{path}: cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    reference: list[int] = []
    measured: list[int] = []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split("#", 1)[0].split()
        if not fields:
            continue
        try:
            if len(fields) != 2:
                raise ValueError
            codes = [int(field, 10) for field in fields]
        except ValueError:
            raise NrcgenError(
                f"{path}: line {number}: expected two integer codes 'reference measured', "
                f"not {line.strip()!r}"
            ) from None
        for name, code in zip(("reference", "measured"), codes, strict=True):
            fmt = fixed.input_formats[name]
            if not fmt.raw_min <= code <= fmt.raw_max:
                raise NrcgenError(
                    f"{path}: line {number}: {name} code must be in "
                    f"{fmt.raw_min}..{fmt.raw_max} ({fmt.label}), not {code}"
                )
        reference.append(codes[0])
        measured.append(codes[1])
    return reference, measured
