"""The VHDL target's context: what ``templates/vhdl/`` prints (the controller of the
design's architecture and its self-checking testbench).

The VHDL keeps each coefficient code as a short signed constant and shifts the product
left by the term's alignment (what hardware does; GHDL 2.0 synthesis also fails on
constants over 32 bits); the anti-windup clamp is a code and a shift too. The schedule
(which clock computes which node) is the architecture's (:mod:`~nrcgen.codegen._hardware`).

Coefficient banks (issue 17, docs/hardware.md): a ``bank`` port registered with the
inputs; a term or clamp whose code differs between banks becomes a constant array indexed
by the registered bank (one constant per bank, at the widest bank's width); a code every
bank shares stays one constant, as without banks.
"""

from __future__ import annotations

from typing import Any

from nrcgen.codegen._arithmetic import arithmetic
from nrcgen.codegen._environment import header
from nrcgen.codegen._hardware import timing
from nrcgen.codegen._mac import bits_for
from nrcgen.controller.program import INPUTS
from nrcgen.fixed.quantize import FixedDesign


def bit_string(value: int, width: int) -> str:
    """Two's complement bit string of ``value`` in ``width`` bits (VHDL literal body)."""
    if not -(1 << (width - 1)) <= value < (1 << (width - 1)):
        raise ValueError(f"{value} does not fit {width} signed bits")
    return format(value & ((1 << width) - 1), f"0{width}b")


def _code_bits(code: int) -> int:
    """The width of a code's signed constant: its bits and a sign bit, at least 2."""
    return max(abs(code).bit_length() + 1, 2)


def _signal(name: str, delay: int) -> str:
    return f"s_{name}" if delay == 0 else f"s_{name}_z{delay}"


def bank_bits(count: int) -> int:
    """The ``bank`` port's width for ``count`` banks: max(1, ceil(log2 count))."""
    return bits_for(count)


def bank_context(names: tuple[str, ...]) -> dict[str, Any]:
    """The ``bank`` port and the banks, for every HDL template (``banked`` false: a design
    without banks, whose files print none of it)."""
    count = len(names)
    bits = bank_bits(count)
    return {
        "banked": count > 1,
        "bank_count": count,
        "bank_last": count - 1,
        "bank_bits": bits,
        "bank_msb": bits - 1,
        # the port holds indices >= N (N not a power of two): they keep the previous bank
        "bank_check": 1 < count < (1 << bits),
        "bank_list": ", ".join(f"{index} {name}" for index, name in enumerate(names)),
    }


def _table(codes: tuple[int, ...], names: tuple[str, ...]) -> tuple[int, list[dict[str, Any]]]:
    """(width, per-bank entries) of a banked constant: every bank's code at one width."""
    bits = max(_code_bits(code) for code in codes)
    return bits, [
        {
            "index": index,
            "name": name,
            "code": code,
            "bits": bits,
            "constant": f'"{bit_string(code, bits)}"',
            "low": f'"{bit_string(-code, bits)}"',
            "last": index == len(codes) - 1,
        }
        for index, (code, name) in enumerate(zip(codes, names, strict=True))
    ]


def context(fixed: FixedDesign) -> dict[str, Any]:
    """Everything the VHDL templates print (no arithmetic in templates)."""
    program = arithmetic(fixed)
    schedule = timing(fixed)
    nodes = []
    for node, step in zip(program.nodes, schedule.node_steps, strict=True):
        fmt = node.fmt
        terms = []
        for index, t in enumerate(node.terms):
            bits = _code_bits(t.code)
            table = None
            if t.banked:
                bits, table = _table(t.codes, program.bank_names)
            terms.append(
                {
                    "name": f"K_{node.name}_{index}",
                    "constant": f'"{bit_string(t.code, bits)}"',
                    "code": t.code,
                    "code_msb": bits - 1,
                    "shift": t.align,
                    "operand": _signal(t.operand, t.delay),
                    "coefficient": t.coefficient,
                    "table": table,
                }
            )
        clamp = None
        if node.clamp_code is not None:
            bits = _code_bits(node.clamp_code)
            table = None
            if node.clamp_banked:
                bits, table = _table(node.clamp_codes, program.bank_names)
                for entry, raw in zip(table, node.clamps, strict=True):
                    entry["raw"] = raw
            clamp = {
                "raw": node.clamp,
                "high": f'"{bit_string(node.clamp_code, bits)}"',
                "low": f'"{bit_string(-node.clamp_code, bits)}"',
                "shift": node.clamp_shift,
                "table": table,
            }
        nodes.append(
            {
                "name": node.name,
                "section": node.section,
                "label": fmt.label,
                "word": fmt.word,
                "msb": fmt.word - 1,
                "rounded": node.rounded,
                "range_bound": f"{node.range_bound:.6g}",
                "acc_bits": node.acc_bits,
                "acc_msb": node.acc_bits - 1,
                "terms": terms,
                "clamp": clamp,
                "shift": node.shift,
                "overflow": node.overflow,
                "step": step,
                "next_step": step + 1,
            }
        )
    return {
        **header(fixed),
        **bank_context(program.bank_names),
        "rounding": fixed.rounding.value.replace("-", "_"),
        "rounding_label": fixed.rounding.value,
        "overflow": fixed.overflow.value,
        "error_bound_lsb": f"{fixed.error_bound_command_lsb:.4f}",
        "inputs": [
            {"label": fixed.fmt(name).label, "msb": fixed.fmt(name).word - 1} for name in INPUTS
        ],
        "command": {
            "label": fixed.command_format.label,
            "msb": fixed.command_format.word - 1,
            "word": fixed.command_format.word,
        },
        "architecture": schedule.architecture,
        "nodes": nodes,
        "node_count": len(nodes),
        "publish_step": schedule.publish_step,
        "latency_cycles": schedule.latency_cycles,
        "cycles_per_sample": schedule.cycles_per_sample,
        "clock_hz": f"{schedule.clock_hz:g}",
        "sample_time_s": f"{fixed.design.sample_time_s:g}",
        "history": [
            {
                "name": _signal(h.signal, h.delay),
                "source": _signal(h.signal, h.delay - 1),
                "msb": fixed.fmt(h.signal).word - 1,
                "signal": h.signal,
                "delay": h.delay,
            }
            for h in program.history
        ],
    }
