"""Single-LSB mutants as edits of the emitted C and VHDL text (tests and bench/soak.py).

:func:`edit` changes, in the text of ``c/NAME.c`` or ``vhdl/NAME.vhd``, the one literal a
model mutant (:class:`nrcgen.verify.mutation.Mutant`) stands for: found by a pattern on the text
(the node's statements, the VHDL constant of a term), not by rendering the templates, so
it is an edit as a person would make it. The gcc and GHDL tests then check that the
build's vectors catch the edited file, as the model says they do.
"""

from __future__ import annotations

import re

from nrcgen import codegen
from nrcgen.codegen.c import shifted_literal
from nrcgen.codegen.vhdl import bit_string
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.verify.mutation import Mutant

#: A printed C integer: -?INT64_C(n) or -?(INT64_C(n) << k)
C_LITERAL = re.compile(r"(-?)(?:\(INT64_C\((\d+)\) << (\d+)\)|INT64_C\((\d+)\))")
VHDL_CODE = re.compile(r'signed\((\d+) downto 0\) := "([01]+)"')


def _c_value(match: re.Match[str]) -> tuple[int, int]:
    """(code, shift) of a printed C literal."""
    sign = -1 if match.group(1) else 1
    if match.group(2) is not None:
        return sign * int(match.group(2)), int(match.group(3))
    return sign * int(match.group(4)), 0


def _replace(text: str, start: int, stop: int, new: str) -> tuple[str, int]:
    """``text`` with [start, stop) replaced, and the 1-based line of the edit."""
    return text[:start] + new + text[stop:], text.count("\n", 0, start) + 1


def _signed_bits(code: int, width: int) -> tuple[str, int]:
    """The code as a VHDL bit string of at least ``width`` bits (wider if it needs it)."""
    width = max(width, code.bit_length() + 1, 2)
    return bit_string(code, width), width


def c_edit(text: str, printed: codegen.Arithmetic, mutant: Mutant) -> tuple[str, int]:
    """The C source with ``mutant``'s literal changed, and the line it is on."""
    index = next(i for i, n in enumerate(printed.nodes) if n.name == mutant.node)
    start = text.index(f"    /* {mutant.node} (")
    stop = text.index(f"NRCGEN_OBSERVE({index},", start)
    block = text[start:stop]
    if mutant.kind in ("code", "align"):
        acc = block.index("acc = ")
        terms = list(C_LITERAL.finditer(block, acc, block.index(";", acc)))
        match = terms[mutant.term or 0]
        code, shift = _c_value(match)
        if mutant.kind == "code":
            new = shifted_literal(code + mutant.delta, shift)
        else:
            new = shifted_literal(code, shift + mutant.delta)
        return _replace(text, start + match.start(), start + match.end(), new)
    if mutant.kind.startswith("clamp"):
        line = block.index("/* anti-windup clamp */")
        clamp = block.rindex("nrcgen_saturate(acc, ", 0, line)
        low, high = list(C_LITERAL.finditer(block, clamp, line))[:2]
        match = low if mutant.kind.startswith("clamp_low") else high
        code, shift = _c_value(match)
        if mutant.kind.endswith("_shift"):
            new = shifted_literal(code, shift + mutant.delta)
        else:
            new = shifted_literal(code + mutant.delta, shift)
        return _replace(text, start + match.start(), start + match.end(), new)
    if mutant.kind == "shift":
        match = re.search(r"nrcgen_round\(acc, (\d+)\)", block)
        assert match is not None
        new = f"nrcgen_round(acc, {int(match.group(1)) + mutant.delta})"
        return _replace(text, start + match.start(), start + match.end(), new)
    if mutant.kind.startswith("saturation"):
        last = block.rindex(f"{mutant.node} = nrcgen_saturate(")
        low, high = list(C_LITERAL.finditer(block, last))[:2]
        match = low if mutant.kind == "saturation_low" else high
        code, shift = _c_value(match)
        new = shifted_literal(code + mutant.delta, shift)
        return _replace(text, start + match.start(), start + match.end(), new)
    if mutant.kind == "wrap":
        match = re.search(rf"{mutant.node} = nrcgen_wrap\((\w+), (\d+)\)", block)
        assert match is not None
        new = f"{mutant.node} = nrcgen_wrap({match.group(1)}, {int(match.group(2)) + mutant.delta})"
        return _replace(text, start + match.start(), start + match.end(), new)
    raise ValueError(f"no C edit for {mutant.name}")


def vhdl_edit(text: str, printed: codegen.Arithmetic, mutant: Mutant) -> tuple[str, int]:
    """The VHDL source with ``mutant``'s literal changed, and the line it is on."""
    node = next(n for n in printed.nodes if n.name == mutant.node)
    if mutant.kind == "code":
        line = re.compile(rf"  constant K_{mutant.node}_{mutant.term} : [^\n]*")
        found = line.search(text)
        assert found is not None
        match = VHDL_CODE.search(found.group(0))
        assert match is not None
        code = node.terms[mutant.term or 0].code
        bits, width = _signed_bits(code + mutant.delta, int(match.group(1)) + 1)
        new = found.group(0).replace(match.group(0), f'signed({width - 1} downto 0) := "{bits}"')
        return _replace(text, found.start(), found.end(), new)
    if mutant.kind == "align":
        pattern = rf"(shift_left\(resize\(K_{mutant.node}_{mutant.term} \* \w+, \d+\), )(\d+)\)"
        match = re.search(pattern, text)
        assert match is not None
        new = f"{match.group(1)}{int(match.group(2)) + mutant.delta})"
        return _replace(text, match.start(), match.end(), new)
    if mutant.kind.startswith("clamp"):
        name = "NEG_CLAMP" if mutant.kind.startswith("clamp_low") else "CLAMP"
        pattern = (
            rf"(  constant {name}_{mutant.node} : signed\(\d+ downto 0\) := "
            r"shift_left\(resize\(signed'\(\")([01]+)(\"\), \d+\), )(\d+)\)"
        )
        match = re.search(pattern, text)
        assert match is not None
        assert node.clamp_code is not None
        code, shift = node.clamp_code, node.clamp_shift
        code = -code if name == "NEG_CLAMP" else code
        if mutant.kind.endswith("_shift"):
            bits, shift = match.group(2), shift + mutant.delta
        else:
            bits, _ = _signed_bits(code + mutant.delta, len(match.group(2)))
        new = f"{match.group(1)}{bits}{match.group(3)}{shift})"
        return _replace(text, match.start(), match.end(), new)
    if mutant.kind == "shift":
        pattern = rf"acc_{mutant.node} := nrcgen_round\(acc_{mutant.node}, (\d+)\)"
        match = re.search(pattern, text)
        assert match is not None
        shift = int(match.group(1)) + mutant.delta
        new = f"acc_{mutant.node} := nrcgen_round(acc_{mutant.node}, {shift})"
        return _replace(text, match.start(), match.end(), new)
    raise ValueError(f"no VHDL edit for {mutant.name}")


def edit(
    files: dict[str, str], fixed: FixedDesign, mutant: Mutant, target: str
) -> tuple[str, str, int]:
    """(relative path, edited text, line) of ``mutant`` in ``target`` (``c`` or ``vhdl``)
    of ``fixed``'s rendered ``files``."""
    name = fixed.design.name
    path = f"c/{name}.c" if target == "c" else f"vhdl/{name}.vhd"
    change = c_edit if target == "c" else vhdl_edit
    text, line = change(files[path], codegen.arithmetic(fixed), mutant)
    return path, text, line
