"""Render a FixedDesign into files: C99, synthesizable VHDL, testbench, LabVIEW constants.

``render(fixed, ...)`` returns ``{relative path: text}`` (files as data: only the CLI
writes). Python prepares every integer, shift, width and name; the Jinja2 templates in
``templates/`` (one per output file) loop and print. Per node the context holds:

* per term its code (gain x coefficient code) and the left shift that aligns the product
  (``constant`` = code x 2^shift): the C prints ``(INT64_C(code) << shift)`` (a positive
  value shifted, negated after: no shift of a negative value), the VHDL the code and
  ``shift_left`` of the product, so both print the coefficient codes of the report and a
  one-code change of any shows (:mod:`nrcgen.verify.mutation`); no overflow (the accumulator
  width is proven);
* the anti-windup clamp the same way (code and shift), the right shift to the node's LSB
  and the rounding mode, then the overflow bounds.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import re
from importlib import resources
from pathlib import Path
from typing import Any

import jinja2
import jinja2.bccache

from nrcgen import __version__
from nrcgen import _cache as cache
from nrcgen.controller.program import INPUTS, OUTPUT
from nrcgen.design.identifiers import identifier_problem
from nrcgen.errors import QuantizationError
from nrcgen.fixed.quantize import FixedDesign

#: Words of the C API (int32_t in, int32_t out).
C_PORT_MAX_WORD = 32
C_ACCUMULATOR_MAX_BITS = 63  # int64_t with one bit of headroom for the rounding offset
#: The VHDL schedule: one clock to register the inputs, one per node, one to publish.
VHDL_OVERHEAD_CYCLES = 2


def design_hash(fixed: FixedDesign) -> str:
    """sha256 of the canonical design (sorted-key JSON): names the exact input of a build."""
    canonical = json.dumps(fixed.design.model_dump(mode="json"), sort_keys=True)
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def comment_text(text: str, max_length: int = 200) -> str:
    """Free text made safe inside a C block comment and a VHDL line comment.

    One line, printable ASCII only, no comment terminators or openers of either language.
    """
    flat = re.sub(r"\s+", " ", text).strip()
    ascii_only = "".join(ch if 32 <= ord(ch) < 127 else "?" for ch in flat)
    safe = ascii_only.replace("*/", "* /").replace("/*", "/ *").replace("--", "- -")
    safe = safe.replace("\\", "/")
    return safe[:max_length]


def _c_int(value: int) -> str:
    return f"-INT64_C({-value})" if value < 0 else f"INT64_C({value})"


def _c_shifted(code: int, shift: int) -> str:
    """``code * 2^shift`` as C: the code and the shift printed, no shift of a negative value."""
    if shift == 0:
        return _c_int(code)
    body = f"(INT64_C({abs(code)}) << {shift})"
    return f"-{body}" if code < 0 else body


def _trailing_zeros(value: int) -> int:
    return (value & -value).bit_length() - 1 if value else 0


def _bits(value: int, width: int) -> str:
    """Two's complement bit string of ``value`` in ``width`` bits (VHDL literal body)."""
    if not -(1 << (width - 1)) <= value < (1 << (width - 1)):
        raise ValueError(f"{value} does not fit {width} signed bits")
    return format(value & ((1 << width) - 1), f"0{width}b")


def _history(fixed: FixedDesign) -> list[tuple[str, int]]:
    return [
        (name, d)
        for name, depth in sorted(fixed.program.max_delays.items())
        for d in range(1, depth + 1)
    ]


def build_context(fixed: FixedDesign) -> dict[str, Any]:
    """Everything the templates print, computed here (no arithmetic in templates)."""
    design = fixed.design
    problem = identifier_problem(design.name)
    if problem is not None:  # the design file was validated; a hand-built design may not be
        raise QuantizationError(f"name: {problem}")
    for name in (*INPUTS, OUTPUT):
        fmt = fixed.fmt(name)
        if fmt.word > C_PORT_MAX_WORD:
            raise QuantizationError(
                f"fixed_point.{name}.word: the generated ports are at most {C_PORT_MAX_WORD} "
                f"bits, not {fmt.word}"
            )
        if not fmt.signed and fmt.word == C_PORT_MAX_WORD:  # int32_t ports hold < 2^31
            raise QuantizationError(
                f"fixed_point.{name}: an unsigned port is at most {C_PORT_MAX_WORD - 1} bits "
                f"(the generated ports are int32_t), not {fmt.word}"
            )
    history = _history(fixed)
    nodes: list[dict[str, Any]] = []
    for node, qnode in zip(fixed.program.nodes, fixed.nodes, strict=True):
        # A node whose LSB is finer than its accumulator's gets an exact left shift in the
        # model: fold it into the constants, so the generated code only ever shifts right.
        acc_frac = max(qnode.accumulator_frac, qnode.fmt.frac)
        widened = acc_frac - qnode.accumulator_frac
        acc_bits = max(qnode.accumulator_bits + widened, qnode.fmt.word) + 1
        if acc_bits > C_ACCUMULATOR_MAX_BITS + 1:
            raise QuantizationError(
                f"node {node.name!r}: its accumulator needs {acc_bits} bits; the generated "
                f"code supports {C_ACCUMULATOR_MAX_BITS + 1} (reduce coefficients.word or "
                "signals.max_word)"
            )
        terms = []
        for term in node.terms:
            coef = fixed.coefficients[term.coefficient] if term.coefficient else None
            frac = fixed.fmt(term.operand).frac + (coef.fmt.frac if coef else 0)
            code = term.gain * (coef.raw if coef else 1)
            align = acc_frac - frac
            constant = code << align
            operand_word = fixed.fmt(term.operand).word
            code_bits = max(abs(code).bit_length() + 1, 2)
            terms.append(
                {
                    "operand": term.operand,
                    "delay": term.delay,
                    "c_operand": term.operand
                    if term.delay == 0
                    else f"s->{term.operand}_z{term.delay}",
                    "vhdl_operand": f"s_{term.operand}"
                    if term.delay == 0
                    else f"s_{term.operand}_z{term.delay}",
                    "c_constant": _c_shifted(code, align),
                    # VHDL keeps the coefficient code and shifts the product left: what
                    # hardware does, and GHDL 2.0 synthesis fails on constants > 32 bits
                    "vhdl_constant": f'"{_bits(code, code_bits)}"',
                    "vhdl_shift": align,
                    "align": align,
                    "code": code,
                    "code_msb": code_bits - 1,
                    "constant": constant,
                    "operand_word": operand_word,
                    "coefficient": term.coefficient or f"exact gain {term.gain}",
                }
            )
        fmt = qnode.fmt
        is_command = node.name == OUTPUT
        clamp_shift = 0 if qnode.clamp_raw is None else _trailing_zeros(qnode.clamp_raw)
        clamp_code = None if qnode.clamp_raw is None else qnode.clamp_raw >> clamp_shift
        clamp_bits = 0 if clamp_code is None else max(clamp_code.bit_length() + 1, 2)
        nodes.append(
            {
                "name": node.name,
                "section": node.section,
                "label": fmt.label,
                "word": fmt.word,
                "msb": fmt.word - 1,
                "integer": fmt.integer,
                "frac": fmt.frac,
                "rounded": node.rounded,
                "shift": acc_frac - fmt.frac,
                "index": len(nodes),
                "c_rounded": "rounded" if acc_frac > fmt.frac else "acc",
                "acc_bits": acc_bits,
                "acc_msb": acc_bits - 1,
                "terms": terms,
                "overflow": "saturate" if is_command else fixed.overflow.value,
                "c_min": _c_int(fmt.raw_min),
                "c_max": _c_int(fmt.raw_max),
                "clamp": qnode.clamp_raw,
                "clamp_code": clamp_code,
                "clamp_shift": clamp_shift,
                "c_clamp": None if clamp_code is None else _c_shifted(clamp_code, clamp_shift),
                "c_neg_clamp": None if clamp_code is None else _c_shifted(-clamp_code, clamp_shift),
                "clamp_value": None
                if qnode.clamp_raw is None
                else repr(float(qnode.clamp_raw * fmt.lsb)),
                # the code and its shift, as for the coefficients (short VHDL literals)
                "vhdl_clamp": None if clamp_code is None else f'"{_bits(clamp_code, clamp_bits)}"',
                "vhdl_neg_clamp": None
                if clamp_code is None
                else f'"{_bits(-clamp_code, clamp_bits)}"',
                "range_bound": f"{qnode.range_bound:.6g}",
                "step": len(nodes) + 1,
                "next_step": len(nodes) + 2,
            }
        )
    command = fixed.command_format
    clock = design.vhdl.clock_hz
    cycles_per_sample = math.floor(clock * design.sample_time_s + 1e-9)
    latency = len(nodes) + VHDL_OVERHEAD_CYCLES
    return {
        "name": design.name,
        "guard": f"{design.name.upper()}_H",
        "version": __version__,
        "design_hash": design_hash(fixed),
        "description": comment_text(design.description),
        "rounding": fixed.rounding.value.replace("-", "_"),
        "rounding_label": fixed.rounding.value,
        "overflow": fixed.overflow.value,
        "inputs": [
            {
                "name": n,
                "label": fixed.fmt(n).label,
                "word": fixed.fmt(n).word,
                "msb": fixed.fmt(n).word - 1,
                "raw_min": fixed.fmt(n).raw_min,
                "raw_max": fixed.fmt(n).raw_max,
                "c_min": _c_int(fixed.fmt(n).raw_min),
                "c_max": _c_int(fixed.fmt(n).raw_max),
            }
            for n in INPUTS
        ],
        "command": {"label": command.label, "word": command.word, "msb": command.word - 1},
        "node_count": len(nodes),
        "any_rounded": any(node["shift"] > 0 for node in nodes),
        "publish_step": len(nodes) + 1,
        "history": [
            {
                "c": f"{name}_z{d}",
                "vhdl": f"s_{name}_z{d}",
                "source_c": name if d == 1 else f"s->{name}_z{d - 1}",
                "source_vhdl": f"s_{name}" if d == 1 else f"s_{name}_z{d - 1}",
                "word": fixed.fmt(name).word,
                "msb": fixed.fmt(name).word - 1,
                "delay": d,
                "signal": name,
            }
            for name, d in sorted(history, key=lambda h: -h[1])
        ],
        "nodes": nodes,
        "sample_time_s": f"{design.sample_time_s:g}",
        "clock_hz": f"{clock:g}",
        "latency_cycles": latency,
        "cycles_per_sample": cycles_per_sample,
        "error_bound_lsb": f"{fixed.error_bound_command_lsb:.4f}",
        "coefficients": [
            {
                "name": c.name,
                "signed": c.fmt.signed,
                "word": c.fmt.word,
                "integer": c.fmt.integer,
                "raw": c.raw,
                "value": repr(c.quantized),
                "design_value": repr(c.value),
            }
            for c in fixed.coefficients.values()
        ],
    }


class _TemplateCache(jinja2.FileSystemBytecodeCache):
    """Compiled templates kept between runs (jinja2 checks each against its source's
    checksum), in the private cache directory; a cache that cannot be read or written is
    only slower: the template compiles as without one."""

    def load_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
        try:
            super().load_bytecode(bucket)
        except (OSError, ValueError, EOFError):
            bucket.reset()

    def dump_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
        with contextlib.suppress(OSError):
            super().dump_bytecode(bucket)


def _template_cache() -> jinja2.BytecodeCache | None:
    """The bytecode cache of the templates (compiling them took 0.1 s of every build), or
    None where no private cache directory can be made."""
    try:
        directory = cache.private_cache_dir() / f"templates-{__version__}"
        directory.mkdir(exist_ok=True, mode=0o700)
    except OSError:
        return None
    return _TemplateCache(str(directory))


@functools.cache
def _environment() -> jinja2.Environment:
    """The template environment (one per process: templates compile once, and with the
    bytecode cache once per machine)."""
    local = Path(__file__).resolve().parents[2] / "templates"
    if local.is_dir():
        loader: jinja2.BaseLoader = jinja2.FileSystemLoader(str(local))
    else:  # installed wheel: templates shipped as nrcgen/templates
        loader = jinja2.FileSystemLoader(str(resources.files("nrcgen") / "templates"))
    return jinja2.Environment(
        loader=loader,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
        bytecode_cache=_template_cache(),
    )


#: output path (with NAME placeholder) -> template
OUTPUTS = {
    "c/{name}.h": "c/controller.h.j2",
    "c/{name}.c": "c/controller.c.j2",
    "c/{name}_main.c": "c/main.c.j2",
    "vhdl/{name}.vhd": "vhdl/controller.vhd.j2",
    "vhdl/tb_{name}.vhd": "vhdl/testbench.vhd.j2",
    "labview/{name}_constants.csv": "labview/constants.csv.j2",
}


def check_latency(context: dict[str, Any]) -> str | None:
    """Why the VHDL schedule does not fit the sample period, or None."""
    if context["latency_cycles"] > context["cycles_per_sample"]:
        return (
            f"vhdl.clock_hz: the VHDL needs {context['latency_cycles']} clock cycles per "
            f"sample, but {context['clock_hz']} Hz x {context['sample_time_s']} s gives only "
            f"{context['cycles_per_sample']}"
        )
    return None


def render(fixed: FixedDesign) -> dict[str, str]:
    """Every generated source file of the design's targets, as {relative path: text}."""
    context = build_context(fixed)
    targets = set(fixed.design.targets)
    problem = check_latency(context) if "vhdl" in targets else None
    if problem is not None and not fixed.design.accept.latency_overrun:
        raise QuantizationError(problem)
    env = _environment()
    files = {}
    for path, template in OUTPUTS.items():
        kind = path.split("/", 1)[0]
        if kind in ("c", "vhdl") and kind not in targets:
            continue
        files[path.format(name=fixed.design.name)] = env.get_template(template).render(context)
    return files
