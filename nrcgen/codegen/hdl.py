"""The contexts of the HDL files of the design's architecture (issue 15): the controller
in Verilog-2005 (both architectures) and in VHDL (shared-mac; node-per-cycle VHDL is
:mod:`~nrcgen.codegen.vhdl`'s), the self-checking Verilog testbench, the drop-in top
levels (``std_logic_vector`` ports, valid/ready handshake: LabVIEW FPGA, Vivado), the
clock constraint and the Vivado Tcl script.

Python prepares every literal, width and bit position; the templates loop and print:

* ``node-per-cycle``: :func:`nrcgen.codegen.vhdl.context` with the Verilog literals of
  the same constants;
* ``shared-mac``: the :class:`~nrcgen.codegen._mac.Schedule` (microcode, register-file
  constants, output positions) in both languages.

With coefficient banks (issue 17) every file gets the ``bank`` port (the core's, the top
levels', the testbenches' third column): :func:`nrcgen.codegen.vhdl.bank_context`; the
node-per-cycle constants that differ between banks as per-bank tables, the shared-mac's
coefficients per bank in a ROM addressed ``{bank, pc}``.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from nrcgen.codegen import vhdl
from nrcgen.codegen._arithmetic import arithmetic
from nrcgen.codegen._hardware import architecture, shared_mac_schedule, timing
from nrcgen.codegen._mac import PIPELINE, SLOTS, Schedule, instruction_bits
from nrcgen.controller.program import OUTPUT
from nrcgen.fixed.quantize import FixedDesign


def v_signed(value: int, width: int) -> str:
    """A sized signed Verilog literal (two's complement hex)."""
    if not -(1 << (width - 1)) <= value < (1 << (width - 1)):
        raise ValueError(f"{value} does not fit {width} signed bits")
    return f"{width}'sh{value & ((1 << width) - 1):x}"


def v_unsigned(value: int, width: int) -> str:
    if not 0 <= value < (1 << width):
        raise ValueError(f"{value} does not fit {width} unsigned bits")
    return f"{width}'h{value:x}"


def vhdl_bits(value: int, width: int) -> str:
    """A VHDL bit-string literal of ``value`` in ``width`` bits (two's complement)."""
    if not -(1 << (width - 1)) <= value < (1 << width):
        raise ValueError(f"{value} does not fit {width} bits")
    return '"' + format(value & ((1 << width) - 1), f"0{width}b") + '"'


def _round_parts(node: dict[str, Any], rounding: str) -> dict[str, Any]:
    """The rounding of a node-per-cycle accumulator as constants (the engine's half/odd)."""
    shift = int(node["shift"])
    bits = int(node["acc_bits"])
    if shift == 0 or rounding == "truncate":
        half, odd = 0, False
    elif rounding == "round_half_up":
        half, odd = 1 << (shift - 1), False
    else:
        half, odd = (1 << (shift - 1)) - 1, True
    return {"v_half": v_signed(half, bits), "odd": odd, "half": half}


def _v_table(
    table: list[dict[str, Any]] | None, values: list[int] | None, width: int, bank_bits: int
) -> list[dict[str, Any]] | None:
    """A banked constant's per-bank entries with the Verilog literal of each bank's value
    (``width`` bits) and its case label (None: not banked)."""
    if table is None or values is None:
        return None
    return [
        entry | {"literal": v_signed(value, width), "label": v_unsigned(entry["index"], bank_bits)}
        for entry, value in zip(table, values, strict=True)
    ]


def node_per_cycle_context(fixed: FixedDesign) -> dict[str, Any]:
    """:func:`nrcgen.codegen.vhdl.context` with the Verilog literals of the same constants."""
    context = vhdl.context(fixed)
    banks = context["bank_bits"]
    nodes = []
    for node, program in zip(context["nodes"], arithmetic(fixed).nodes, strict=True):
        bits = node["acc_bits"]
        terms = [
            t
            | {
                "v_constant": v_signed(t["code"], t["code_msb"] + 1),
                "v_table": _v_table(t["table"], list(term.codes), t["code_msb"] + 1, banks),
            }
            for t, term in zip(node["terms"], program.terms, strict=True)
        ]
        fmt = program.fmt
        clamp = program.clamp
        clamp_table = None if node["clamp"] is None else node["clamp"]["table"]
        clamps = list(program.clamps)
        nodes.append(
            node
            | _round_parts(node, context["rounding"])
            | {
                "terms": terms,
                "v_clamps": _v_table(clamp_table, clamps, bits, banks),
                "v_neg_clamps": _v_table(clamp_table, [-c for c in clamps], bits, banks),
                "v_high": v_signed(fmt.raw_max, bits),
                "v_high_word": v_signed(fmt.raw_max, fmt.word),
                "v_low_word": v_signed(fmt.raw_min, fmt.word),
                "v_low": v_signed(fmt.raw_min, bits),
                "v_clamp": None if clamp is None else v_signed(clamp, bits),
                "v_neg_clamp": None if clamp is None else v_signed(-clamp, bits),
            }
        )
    return context | {"nodes": nodes} | _clock(fixed)


def _clock(fixed: FixedDesign) -> dict[str, Any]:
    """The clock figures the wrappers' comments and the constraint print beyond
    :func:`nrcgen.codegen.vhdl.context`'s (clock, latency, budget, architecture)."""
    clocked = timing(fixed)
    clock_hz = clocked.clock_hz
    latency = clocked.latency_cycles
    budget = clocked.cycles_per_sample
    targets = fixed.design.targets
    return {
        "clock_period_ns": f"{1e9 / clock_hz:.3f}",
        "latency_us": f"{latency / clock_hz * 1e6:.3f}",
        "latency_share": f"{100.0 * latency / budget:.2f}" if budget else "inf",
        "languages": [lang for lang in ("verilog", "vhdl") if lang in targets],
    }


def _field(fields: dict[str, tuple[int, int]], name: str) -> dict[str, int] | None:
    if name not in fields:
        return None
    lsb, width = fields[name]
    return {"lsb": lsb, "msb_at": lsb + width - 1, "msb": width - 1, "width": width}


def _word_comment(schedule: Schedule, edge: int) -> str:
    """What a microcode word does, for the ROM's comments."""
    parts = []
    for op in schedule.ops:
        if op.edge == edge:
            parts.append(f"read {op.term}")
        if op.edge + PIPELINE["accumulate"] == edge:
            parts.append(f"acc {schedule.posts[op.node].name}" + (" (last)" if op.last else ""))
    for w in schedule.writes:
        if w.edge == edge:
            parts.append("output command" if w.word is None else f"write {w.name}")
    return "; ".join(parts) or "idle"


def shared_mac_context(fixed: FixedDesign) -> dict[str, Any]:
    """The shared-mac templates' context (the schedule they print in both languages)."""
    base = vhdl.context(fixed)
    schedule = shared_mac_schedule(fixed)
    w = schedule.acc_bits
    m = schedule.multiplier
    xw = m.b_bits
    ins_bits = instruction_bits(schedule)
    word_bits = schedule.fields["r_word"][1]
    addr_bits = word_bits + 2
    pc_bits = max(len(schedule.words) - 1, 2).bit_length()
    rom = [
        {
            "address": edge,
            "literal": v_unsigned(word, ins_bits),
            "vhdl": vhdl_bits(word, ins_bits),
            "comment": _word_comment(schedule, edge),
        }
        for edge, word in enumerate(schedule.words)
    ]
    operand_edge = {op.edge + PIPELINE["operands"]: op for op in schedule.ops}
    coefficients = [
        {
            "address": (bank << pc_bits) | edge,
            "literal": v_signed(coef, m.a_bits),
            "vhdl": vhdl_bits(coef, m.a_bits),
            "comment": f"bank {bank} {schedule.bank_names[bank]}: edge {edge}, "
            f"{operand_edge[edge].term}",
        }
        for bank, table in enumerate(schedule.coefficients)  # empty without banks
        for edge, coef in enumerate(table)
        if coef != 0
    ]
    constants = [
        {
            "address": (word.id << 2) | slot,
            "literal": v_signed(word.constant, xw),
            "vhdl": vhdl_bits(word.constant, xw),
            "value": word.constant,
        }
        for word in schedule.regwords
        if word.constant is not None
        for slot in range(SLOTS)
    ]
    sign = w - 1
    bounds = [*schedule.thresholds, sign]
    groups = [
        {
            "index": j,
            "next": j + 1,
            "lsb": lo,
            "msb": hi - 1,
            "width": hi - lo,
            "last": j == len(bounds) - 2,
        }
        for j, (lo, hi) in enumerate(zip(bounds, bounds[1:], strict=False))
    ]
    positions = []
    for index, at in enumerate(schedule.positions):
        bits = [min(at + i, sign) for i in range(xw)]
        positions.append(
            {
                "index": index,
                "at": at,
                # the word's bits from the value register (MSB first), the sign past its top
                "verilog": "{" + ", ".join(f"v[{b}]" for b in reversed(bits)) + "}",
                "vhdl": " & ".join(f"v({b})" for b in reversed(bits)),
            }
        )
    half_bit = schedule.round_position - 1
    command_post = [p for p in schedule.posts if p.name == OUTPUT][0]

    def extended(signal: str, width: int) -> tuple[str, str]:
        """(Verilog, VHDL) of ``signal`` sign-extended to the value register's input bits."""
        pad = schedule.input_bits - width
        if pad == 0:
            return signal, signal
        return (
            f"{{{{{pad}{{{signal}[{width - 1}]}}}}, {signal}}}",
            f"resize({signal}, {schedule.input_bits})",
        )

    reference_ext = extended("reference", fixed.fmt("reference").word)
    in_y_ext = extended("in_y", fixed.fmt("measured").word)
    context = base | {
        "mult": {
            "name": m.name,
            "dsp": m.dsp,
            "a_bits": m.a_bits,
            "b_bits": m.b_bits,
            "split": m.split,
        },
        "op_count": len(schedule.ops),
        "last_issue": schedule.last_issue,
        "acc_bits": w,
        "acc_msb": w - 1,
        "acc_zero": v_signed(0, w),
        "word_bits": xw,
        "word_msb": xw - 1,
        "word_low_msb": xw - 2,
        "word_zero": v_signed(0, xw),
        "coef_msb": m.a_bits - 1,
        "ins_bits": ins_bits,
        "ins_msb": ins_bits - 1,
        "ins_zero": v_unsigned(0, ins_bits),
        "f": SimpleNamespace(**{n: _field(schedule.fields, n) for n in _FIELDS}),
        "rom": rom,
        "rom_last": len(schedule.words) - 1,
        "coefficients": coefficients,
        "coefficients_last": (schedule.bank_count << pc_bits) - 1,
        "constants_init": constants,
        "addr_msb": addr_bits - 1,
        "mem_last": (1 << addr_bits) - 1,
        "pc_msb": pc_bits - 1,
        "pc_bits": pc_bits,
        "pc_one": v_unsigned(1, pc_bits),
        "pc_max": (1 << pc_bits) - 1,
        "half": schedule.half,
        "half_bit": half_bit,
        "below_half_msb": half_bit - 1,
        "first_half": int(schedule.first_half),
        "round_position": schedule.round_position,
        "above_round_bits": w - schedule.round_position,
        "half_even": schedule.half_even,
        "any_clamp": any(p.clamp is not None for p in schedule.posts),
        "offsets": list(schedule.offsets),
        "groups": groups,
        "group_none": len(schedule.thresholds),
        "extensions": [{"index": i, "bit": b} for i, b in enumerate(schedule.extensions)],
        "positions": positions,
        "input_bits": schedule.input_bits,
        "input_msb": schedule.input_bits - 1,
        "reference_ext": reference_ext[0],
        "in_y_ext": in_y_ext[0],
        "vhdl_reference_ext": reference_ext[1],
        "vhdl_in_y_ext": in_y_ext[1],
        "command_word": command_post.word,
        "command_msb": command_post.word - 1,
        "schedule_latency": schedule.latency,
        "product_bits": m.product_bits,
        "product_msb": m.product_bits - 1,
        "product_top": m.product_bits - 2 * m.split - 1,
        "split_msb": m.split - 1,
        "a_hi_msb": m.a_bits - m.split - 1,
        "b_hi_msb": m.b_bits - m.split - 1,
        "p_slice": f"{w - 1}:0" if w <= m.product_bits else None,
    }
    return context | _clock(fixed)


_FIELDS = (
    "r_word",
    "r_delay",
    "coef",
    "a_valid",
    "a_last",
    "a_half",
    "a_cmin",
    "a_cmax",
    "a_offset",
    "c_meas",
    "w_en",
    "w_out",
    "w_word",
    "w_mask",
    "w_lower",
    "w_group",
    "w_position",
    "w_extension",
    "w_tie",
)


def context(fixed: FixedDesign) -> dict[str, Any]:
    """The context of every HDL file of the design's architecture (except the node-per-cycle
    VHDL and the VHDL testbench: :func:`nrcgen.codegen.vhdl.context`)."""
    if architecture(fixed) == "shared-mac":
        return shared_mac_context(fixed)
    return node_per_cycle_context(fixed)
