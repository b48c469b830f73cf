"""The C99 target's context: what ``templates/c/`` prints (the controller, its header, the
test harness, and the kernels of :mod:`nrcgen.sim.native`).

A term's constant is printed as its code and alignment shift, ``(INT64_C(code) << shift)``:
a positive value shifted, negated after (no shift of a negative value), so the C shows the
coefficient codes of the report and a one-code change of any of them.

Coefficient banks (issue 17): the state holds the bank index (``s->bank``,
0 after ``NAME_init``, set by ``NAME_select``); a term whose code differs between banks
(:attr:`~nrcgen.codegen._arithmetic.Term.banked`) reads its constant from a table of one
entry per bank, each printed as above, and so does a clamp that differs; every other
constant stays a literal. A design without banks prints what it printed before banks.
"""

from __future__ import annotations

from typing import Any

from nrcgen.codegen._arithmetic import arithmetic
from nrcgen.codegen._environment import header
from nrcgen.controller.program import INPUTS
from nrcgen.fixed.quantize import FixedDesign


def int_literal(value: int) -> str:
    """An int64_t literal (a negative one as the negated positive one)."""
    return f"-INT64_C({-value})" if value < 0 else f"INT64_C({value})"


def shifted_literal(code: int, shift: int) -> str:
    """``code * 2^shift`` as C: the code and the shift printed, no shift of a negative value."""
    if shift == 0:
        return int_literal(code)
    body = f"(INT64_C({abs(code)}) << {shift})"
    return f"-{body}" if code < 0 else body


def _operand(name: str, delay: int) -> str:
    return name if delay == 0 else f"s->{name}_z{delay}"


def _table(name: str, what: str, codes: tuple[int, ...], shift: int) -> dict[str, Any]:
    """A per-bank table of constants: its C name, what it holds, one literal per bank."""
    return {"name": name, "what": what, "entries": [shifted_literal(c, shift) for c in codes]}


def context(fixed: FixedDesign) -> dict[str, Any]:
    """Everything the C templates print (no arithmetic in templates)."""
    program = arithmetic(fixed)
    nodes = []
    tables = []
    for index, node in enumerate(program.nodes):
        fmt = node.fmt
        clamp = None
        if node.clamp_code is not None and node.clamp_banked:
            table = f"nrcgen_clamp_{node.name}"
            tables.append(
                _table(table, f"{node.name}: anti-windup clamp", node.clamp_codes, node.clamp_shift)
            )
            clamp = {"low": f"-{table}[s->bank]", "high": f"{table}[s->bank]"}
        elif node.clamp_code is not None:
            clamp = {
                "low": shifted_literal(-node.clamp_code, node.clamp_shift),
                "high": shifted_literal(node.clamp_code, node.clamp_shift),
            }
        terms = []
        for position, t in enumerate(node.terms):
            constant = shifted_literal(t.code, t.align)
            if t.banked:
                table = f"nrcgen_k_{node.name}_{position}"
                what = f"{node.name}: {t.coefficient} x {t.operand}[n-{t.delay}]"
                tables.append(_table(table, what, t.codes, t.align))
                constant = f"{table}[s->bank]"
            terms.append({"constant": constant, "operand": _operand(t.operand, t.delay)})
        nodes.append(
            {
                "name": node.name,
                "index": index,
                "section": node.section,
                "label": fmt.label,
                "word": fmt.word,
                "rounded": node.rounded,
                "range_bound": f"{node.range_bound:.6g}",
                "acc_bits": node.acc_bits,
                "terms": terms,
                "clamp": clamp,
                "shift": node.shift,
                "before_overflow": "rounded" if node.shift > 0 else "acc",
                "overflow": node.overflow,
                "low": int_literal(fmt.raw_min),
                "high": int_literal(fmt.raw_max),
            }
        )
    inputs = []
    for name in INPUTS:
        fmt = fixed.fmt(name)
        inputs.append(
            {
                "name": name,
                "label": fmt.label,
                "raw_min": fmt.raw_min,
                "raw_max": fmt.raw_max,
                "low": int_literal(fmt.raw_min),
                "high": int_literal(fmt.raw_max),
            }
        )
    banks = []
    if program.bank_count > 1:
        name = fixed.design.name
        banks = [
            {"name": bank, "index": i, "macro": f"{name}_BANK_{bank.upper()}"}
            for i, bank in enumerate(program.bank_names)
        ]
    return {
        **header(fixed),
        # coefficient banks (empty without banks: nothing of them is printed)
        "banks": banks,
        "bank_count": program.bank_count,
        "bank_high": program.bank_count - 1,
        "bank_label": ", ".join(program.bank_names),
        "bank_dwell_samples": fixed.bank_dwell_samples,
        "tables": tables,
        "max_codes": 3 if banks else 2,
        "syntax": (
            "expected two or three integer codes 'reference measured [bank]'"
            if banks
            else "expected two integer codes 'reference measured'"
        ),
        "guard": f"{fixed.design.name.upper()}_H",
        "rounding": fixed.rounding.value.replace("-", "_"),
        "rounding_label": fixed.rounding.value,
        "overflow": fixed.overflow.value,
        "error_bound_lsb": f"{fixed.error_bound_command_lsb:.4f}",
        "inputs": inputs,
        "command": {"label": fixed.command_format.label},
        "nodes": nodes,
        "node_count": len(nodes),
        "any_rounded": any(node.shift > 0 for node in program.nodes),
        "history": [
            {
                "name": f"{h.signal}_z{h.delay}",
                "source": _operand(h.signal, h.delay - 1),
                "signal": h.signal,
                "delay": h.delay,
            }
            for h in program.history
        ],
    }
