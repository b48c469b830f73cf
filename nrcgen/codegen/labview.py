"""The LabVIEW FPGA constants' context: what ``templates/labview/constants.csv.j2`` prints
(each coefficient, node and anti-windup clamp as an FXP type with its raw code and value)."""

from __future__ import annotations

from typing import Any

from nrcgen.codegen._arithmetic import arithmetic
from nrcgen.codegen._environment import header
from nrcgen.fixed.quantize import FixedDesign


def context(fixed: FixedDesign) -> dict[str, Any]:
    """Everything the LabVIEW constants file prints."""
    nodes = arithmetic(fixed).nodes
    return {
        **header(fixed),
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
        "nodes": [
            {"name": node.name, "word": node.fmt.word, "integer": node.fmt.integer}
            for node in nodes
        ],
        "clamps": [
            {
                "name": node.name,
                "word": node.fmt.word,
                "integer": node.fmt.integer,
                "raw": node.clamp,
                "value": repr(float(node.clamp * node.fmt.lsb)),
            }
            for node in nodes
            if node.clamp is not None
        ],
    }
