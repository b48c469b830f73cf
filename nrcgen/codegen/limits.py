"""What the generated code supports, checked on the FixedDesign without rendering.

Each check yields one-line problems (the messages ``nrcgen build`` prints); :func:`problems`
runs those that guard the given targets and returns every problem or the first. The fast
engine (:func:`nrcgen.sim.native.fast_possible`) asks for the C target, :func:`render
<nrcgen.codegen.render>` for the design's targets.

* the design name is an identifier of every language (the design file was validated; a
  hand-built design may not be);
* the ports are at most 32 bits (the C API is int32_t in, int32_t out; the VHDL testbench
  reads them as integers), an unsigned one at most 31;
* every accumulator fits the generated code's 64 bits (int64_t with the rounding offset);
* the architecture the design file names (``hardware.architecture``) computes the design;
* the HDL schedule fits the sample period at ``hardware.clock_hz`` (or ``vhdl.clock_hz``),
  unless the design file accepts the overrun (``accept.latency_overrun``).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterator

from nrcgen.codegen._arithmetic import accumulator
from nrcgen.codegen._hardware import shared_mac_schedule, timing
from nrcgen.controller.program import INPUTS, OUTPUT
from nrcgen.design.identifiers import identifier_problem
from nrcgen.errors import QuantizationError
from nrcgen.fixed.quantize import FixedDesign

#: Widest port of the generated code (int32_t in, int32_t out).
PORT_MAX_WORD = 32
#: Widest accumulator of the generated code: int64_t, the rounding offset included.
ACCUMULATOR_MAX_BITS = 64


def identifier_problems(fixed: FixedDesign) -> Iterator[str]:
    """The design name, where it is no identifier of C and VHDL."""
    problem = identifier_problem(fixed.design.name)
    if problem is not None:
        yield f"name: {problem}"


def port_problems(fixed: FixedDesign) -> Iterator[str]:
    """Every port (the inputs, then the command) wider than the generated ports."""
    for name in (*INPUTS, OUTPUT):
        fmt = fixed.fmt(name)
        if fmt.word > PORT_MAX_WORD:
            yield (
                f"fixed_point.{name}.word: the generated ports are at most {PORT_MAX_WORD} "
                f"bits, not {fmt.word}"
            )
        elif not fmt.signed and fmt.word == PORT_MAX_WORD:  # int32_t ports hold < 2^31
            yield (
                f"fixed_point.{name}: an unsigned port is at most {PORT_MAX_WORD - 1} bits "
                f"(the generated ports are int32_t), not {fmt.word}"
            )


def accumulator_problems(fixed: FixedDesign) -> Iterator[str]:
    """Every node whose accumulator is wider than the generated code's."""
    for qnode in fixed.nodes:
        _, bits = accumulator(qnode)
        if bits > ACCUMULATOR_MAX_BITS:
            yield (
                f"node {qnode.name!r}: its accumulator needs {bits} bits; the generated "
                f"code supports {ACCUMULATOR_MAX_BITS} (reduce coefficients.word or "
                "signals.max_word)"
            )


def architecture_problems(fixed: FixedDesign) -> Iterator[str]:
    """The architecture the design file names cannot compute the design."""
    if fixed.design.hardware.architecture == "shared-mac":
        try:
            shared_mac_schedule(fixed)
        except QuantizationError as error:
            yield str(error)


def latency_problem(fixed: FixedDesign) -> str | None:
    """Why the HDL schedule does not fit the sample period, or None (whether or not the
    design file accepts the overrun; an architecture that cannot compute the design is
    :func:`architecture_problems`')."""
    try:
        t = timing(fixed)
    except QuantizationError:
        return None
    if t.latency_cycles <= t.cycles_per_sample:
        return None
    field = fixed.design.clock_key
    return (
        f"{field}: the {t.architecture} HDL needs {t.latency_cycles} clock cycles per sample, "
        f"but {t.clock_hz:g} Hz x {fixed.design.sample_time_s:g} s gives only "
        f"{t.cycles_per_sample}"
    )


def _unaccepted_latency(fixed: FixedDesign) -> Iterator[str]:
    problem = latency_problem(fixed)
    if problem is not None and not fixed.design.accept.latency_overrun:
        yield problem


#: Each check and the targets whose files it guards, in the order problems are reported.
CHECKS: tuple[tuple[Callable[[FixedDesign], Iterator[str]], frozenset[str]], ...] = (
    (identifier_problems, frozenset({"c", "vhdl", "verilog"})),
    (port_problems, frozenset({"c", "vhdl", "verilog"})),
    # the HDL prints the C's arithmetic, verified against the same vectors
    (accumulator_problems, frozenset({"c", "vhdl", "verilog"})),
    (architecture_problems, frozenset({"vhdl", "verilog"})),
    (_unaccepted_latency, frozenset({"vhdl", "verilog"})),
)


def problems(
    fixed: FixedDesign, targets: Collection[str] | None = None, *, first: bool = False
) -> list[str]:
    """Every problem of ``fixed`` for ``targets`` (default: the design's), or with
    ``first`` only the first one (the checks stop there); empty when the generated code
    supports the design."""
    wanted = fixed.design.targets if targets is None else targets
    found = []
    for check, guarded in CHECKS:
        if guarded.isdisjoint(wanted):
            continue
        for problem in check(fixed):
            found.append(problem)
            if first:
                return found
    return found


def check(fixed: FixedDesign, targets: Collection[str] | None = None) -> None:
    """Raise :class:`~nrcgen.errors.QuantizationError` with the first problem, if any."""
    found = problems(fixed, targets, first=True)
    if found:
        raise QuantizationError(found[0])
