"""Identifier rules: names from a design file land in C and VHDL, so they are checked here.

A name must match ``[a-z][a-z0-9_]{0,31}``, must not be a C or VHDL reserved word or a
name the generated code already uses from its libraries, and must be a legal VHDL basic
identifier (no ``__``, no trailing ``_``: VHDL forbids both, C would accept them).
"""

from __future__ import annotations

import re

NAME_PATTERN = r"[a-z][a-z0-9_]{0,31}"
_NAME_RE = re.compile(NAME_PATTERN)

#: C99/C11/C23 keywords (lower-case ones: a design name is lower-case) and the names the
#: generated C uses from <stdint.h> or as entry points.
C_RESERVED = frozenset(
    """auto break case char const continue default do double else enum extern float for goto
    if inline int long register restrict return short signed sizeof static struct switch
    typedef union unsigned void volatile while alignas alignof bool false true nullptr
    static_assert thread_local typeof typeof_unqual constexpr main
    int8_t int16_t int32_t int64_t uint8_t uint16_t uint32_t uint64_t intmax_t uintmax_t
    intptr_t uintptr_t size_t ptrdiff_t""".split()
)

#: VHDL-2008 reserved words, and the library, package, type and function names the
#: generated VHDL uses (an entity of that name would hide or clash with them).
VHDL_RESERVED = frozenset(
    """abs access after alias all and architecture array assert assume assume_guarantee
    attribute begin block body buffer bus case component configuration constant context
    cover default disconnect downto else elsif end entity exit fairness file for force
    function generate generic group guarded if impure in inertial inout is label library
    linkage literal loop map mod nand new next nor not null of on open or others out package
    parameter port postponed procedure process property protected pure range record register
    reject release rem report restrict restrict_guarantee return rol ror select sequence
    severity shared signal sla sll sra srl strong subtype then to transport type unaffected
    units until use variable vmode vprop vunit wait when while with xnor xor
    std ieee work standard textio numeric_std std_logic_1164 std_logic std_ulogic
    std_logic_vector signed unsigned integer natural positive boolean bit bit_vector real
    time string character line text resize shift_left shift_right rising_edge to_signed
    to_unsigned to_integer clk rst""".split()
)

RESERVED = C_RESERVED | VHDL_RESERVED


def identifier_problem(name: object) -> str | None:
    """Why ``name`` cannot be used as a generated identifier, or None when it can."""
    if not isinstance(name, str):
        return f"must be a string matching {NAME_PATTERN}, not {name!r}"
    if _NAME_RE.fullmatch(name) is None:
        # ascii(): a look-alike letter (Cyrillic 'с' for 'c') shows as \u0441
        return f"must match {NAME_PATTERN}, not {ascii(name)}"
    if "__" in name or name.endswith("_"):
        return f"must not contain '__' or end with '_' (illegal in VHDL), not {name!r}"
    if name in RESERVED:
        return f"must not be a C or VHDL reserved word, not {name!r}"
    return None


def is_identifier(name: object) -> bool:
    """True when ``name`` is safe to use in generated C and VHDL."""
    return identifier_problem(name) is None
