"""The LabVIEW FPGA constants' context: what ``templates/labview/constants.csv.j2`` prints
(each coefficient, node and anti-windup clamp as an FXP type with its raw code and value).

With coefficient banks (docs/banks.md) the coefficients and the clamps come in one block
of rows per bank, bank 0 (the nominal) first, each row naming its bank in two more
columns; the FXP types are the same in every bank (one datapath). A design without banks
prints what it always printed."""

from __future__ import annotations

from typing import Any

from nrcgen.codegen._arithmetic import arithmetic
from nrcgen.codegen._environment import header
from nrcgen.fixed.quantize import FixedDesign


def _coefficients(bank: FixedDesign) -> list[dict[str, Any]]:
    return [
        {
            "name": c.name,
            "signed": c.fmt.signed,
            "word": c.fmt.word,
            "integer": c.fmt.integer,
            "raw": c.raw,
            "value": repr(c.quantized),
            "design_value": repr(c.value),
        }
        for c in bank.coefficients.values()
    ]


def context(fixed: FixedDesign) -> dict[str, Any]:
    """Everything the LabVIEW constants file prints (``banks``: per bank its index, name,
    coefficients and clamps; one entry without banks)."""
    computed = arithmetic(fixed)
    nodes = computed.nodes
    banks = [
        {
            "index": index,
            "name": name,
            "coefficients": _coefficients(fixed.bank(index)),
            "clamps": [
                {
                    "name": node.name,
                    "word": node.fmt.word,
                    "integer": node.fmt.integer,
                    "raw": node.clamps[index],
                    "value": repr(float(node.clamps[index] * node.fmt.lsb)),
                }
                for node in nodes
                if node.clamp is not None
            ],
        }
        for index, name in enumerate(computed.bank_names)
    ]
    every = range(fixed.bank_count)
    banked = [
        name
        for name in fixed.coefficients
        if len({fixed.bank(b).coefficients[name].raw for b in every}) > 1
    ]
    banked += [f"the {n.name} clamp" for n in nodes if n.clamp_banked]
    return {
        **header(fixed),
        "banked": fixed.bank_count > 1,
        "banks": banks,
        "banked_names": banked,
        "dwell_samples": fixed.bank_dwell_samples,
        "coefficients": banks[0]["coefficients"],
        "nodes": [
            {"name": node.name, "word": node.fmt.word, "integer": node.fmt.integer}
            for node in nodes
        ],
        "clamps": banks[0]["clamps"],
    }
