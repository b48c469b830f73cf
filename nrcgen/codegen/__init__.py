"""Render a FixedDesign into files: C99, synthesizable VHDL and its testbench, LabVIEW
constants.

``render(fixed)`` returns ``{relative path: text}`` (files as data: only the CLI writes),
after :func:`limits.check <nrcgen.codegen.limits.check>` has found nothing the generated
code does not support. Python prepares every integer, shift, width and name; the Jinja2
templates in ``templates/`` (one per output file) loop and print.

* :mod:`~nrcgen.codegen.limits`: the checks (ports, accumulators, identifiers, latency),
  pure functions of the FixedDesign, asked by the build and the fast engine alike;
* ``_arithmetic``: the integers every target prints (per node its terms as code and
  alignment shift, the clamp, the rounding shift, the accumulator width), computed once;
  :mod:`nrcgen.verify.mutation` derives its mutants from them;
* ``_hardware``: the HDL architectures' clocked schedules and the cycle budget;
* one context builder per language, each building what its templates print:
  :mod:`~nrcgen.codegen.c`, :mod:`~nrcgen.codegen.vhdl`, :mod:`~nrcgen.codegen.labview`;
* ``_environment``: the Jinja2 environment, its bytecode cache, the file header.

Adding a target (Verilog, say): a module ``codegen/verilog.py`` with ``context(fixed)``
built from ``arithmetic(fixed)`` and ``timing(fixed)``, its templates, an
:class:`Output` per file in :data:`OUTPUTS` with ``target="verilog"``, and the target
added to the checks it needs in :data:`limits.CHECKS <nrcgen.codegen.limits.CHECKS>` (and
to the schema's ``Target``). Adding an architecture: its schedule in
``_hardware.ARCHITECTURES``, and the files it prints differently as :class:`Output` rows
with ``architecture=`` set (a row without one serves every architecture).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from nrcgen.codegen import c, hdl, labview, limits, vhdl
from nrcgen.codegen._arithmetic import Arithmetic, arithmetic
from nrcgen.codegen._environment import comment_text, design_hash, environment
from nrcgen.codegen._hardware import (
    ARCHITECTURES,
    HDL_TARGETS,
    Timing,
    architecture,
    architecture_choice,
    computation_delay_s,
    timing,
)
from nrcgen.fixed.quantize import FixedDesign

__all__ = [
    "ARCHITECTURES",
    "HDL_TARGETS",
    "OUTPUTS",
    "Arithmetic",
    "Output",
    "Timing",
    "architecture",
    "architecture_choice",
    "arithmetic",
    "comment_text",
    "computation_delay_s",
    "design_hash",
    "environment",
    "limits",
    "render",
    "timing",
]


@dataclass(frozen=True)
class Output:
    """One generated file: its path (``{name}``: the design name), its template, the
    context builder of its language, the design target that asks for it (None: every
    build; ``"hdl"``: either HDL target) and the architecture it belongs to (None: every
    architecture)."""

    path: str
    template: str
    context: Callable[[FixedDesign], dict[str, Any]]
    target: str | None = None
    architecture: str | None = None


NPC = "node-per-cycle"

#: Every file a build may generate, in this order.
OUTPUTS: tuple[Output, ...] = (
    Output("c/{name}.h", "c/controller.h.j2", c.context, "c"),
    Output("c/{name}.c", "c/controller.c.j2", c.context, "c"),
    Output("c/{name}_main.c", "c/main.c.j2", c.context, "c"),
    Output("vhdl/{name}.vhd", "vhdl/controller.vhd.j2", vhdl.context, "vhdl", "node-per-cycle"),
    Output("vhdl/{name}.vhd", "vhdl/shared_mac.vhd.j2", hdl.context, "vhdl", "shared-mac"),
    Output("vhdl/tb_{name}.vhd", "vhdl/testbench.vhd.j2", vhdl.context, "vhdl"),
    Output("vhdl/{name}_top.vhd", "vhdl/top.vhd.j2", hdl.context, "vhdl"),
    Output("verilog/{name}.v", "verilog/node_per_cycle.v.j2", hdl.context, "verilog", NPC),
    Output("verilog/{name}.v", "verilog/shared_mac.v.j2", hdl.context, "verilog", "shared-mac"),
    Output("verilog/tb_{name}.v", "verilog/testbench.v.j2", hdl.context, "verilog"),
    Output("verilog/{name}_top.v", "verilog/top.v.j2", hdl.context, "verilog"),
    Output("vivado/{name}.xdc", "vivado/clock.xdc.j2", hdl.context, "hdl"),
    Output("vivado/{name}.tcl", "vivado/sources.tcl.j2", hdl.context, "hdl"),
    Output("labview/{name}_constants.csv", "labview/constants.csv.j2", labview.context),
)


def render(fixed: FixedDesign) -> dict[str, str]:
    """Every generated source file of the design's targets, as {relative path: text}.

    Raises :class:`~nrcgen.errors.QuantizationError` with the first of
    :func:`limits.problems <nrcgen.codegen.limits.problems>`.
    """
    limits.check(fixed)
    targets: set[str] = set(fixed.design.targets)
    if not targets.isdisjoint(HDL_TARGETS):
        targets.add("hdl")
    chosen = architecture(fixed)
    env = environment()
    contexts: dict[Callable[[FixedDesign], dict[str, Any]], dict[str, Any]] = {}
    files = {}
    for output in OUTPUTS:
        if output.target is not None and output.target not in targets:
            continue
        if output.architecture not in (None, chosen):
            continue
        if output.context not in contexts:
            contexts[output.context] = output.context(fixed)
        text = env.get_template(output.template).render(contexts[output.context])
        files[output.path.format(name=fixed.design.name)] = text
    return files
