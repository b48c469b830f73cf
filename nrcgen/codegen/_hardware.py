"""When the HDL computes each node: the architecture of a design, its clocked schedule, its
latency and the cycle budget of one sample (issue 15).

* ``node-per-cycle``: one clock registers the inputs, one clock per node (every product
  of the node in that clock), one clock publishes the command: the shortest latency, one
  multiplier per product;
* ``shared-mac``: one multiply-accumulate unit computes every product, one per clock, from
  microcode (:mod:`~nrcgen.codegen._mac`): the cycles of the sample period, not area.

``hardware.architecture`` in the design file chooses; without it the shared-mac is built
when it supports the design and fits the sample period, else node-per-cycle
(:func:`architecture_choice` says why).

Coefficient banks (issue 17) change neither schedule: node-per-cycle selects a banked
constant by the bank registered with the inputs (a multiplexer in the node's clock), the
shared-mac reads its coefficient ROM in the clock that reads the microcode word. The
latency, and so :func:`computation_delay_s`, is that of the same datapath with one bank.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from nrcgen.codegen import _mac
from nrcgen.codegen._mac import Schedule, build_schedule
from nrcgen.errors import QuantizationError
from nrcgen.fixed.quantize import FixedDesign

#: node-per-cycle: one clock to register the inputs, one to publish.
OVERHEAD_CYCLES = 2
#: The HDL targets (the C has no clocked schedule).
HDL_TARGETS = ("vhdl", "verilog")


@dataclass(frozen=True)
class Timing:
    """The schedule of one sample: node ``i`` is complete in clock ``node_steps[i]``
    after the inputs are registered (step 0), the command is published in
    ``publish_step``; ``latency_cycles`` from in_valid to out_valid, against the
    ``cycles_per_sample`` that ``clock_hz`` gives in one sample period."""

    architecture: str
    clock_hz: float
    cycles_per_sample: int
    latency_cycles: int
    node_steps: tuple[int, ...]
    publish_step: int

    @property
    def latency_s(self) -> float:
        """The computational delay: in_valid to out_valid."""
        return self.latency_cycles / self.clock_hz

    @property
    def fits(self) -> bool:
        return self.latency_cycles <= self.cycles_per_sample


def cycles_per_sample(fixed: FixedDesign) -> int:
    """Whole clock cycles in one sample period (the budget of any architecture)."""
    return _mac.cycles_per_sample(fixed.design.clock_hz, fixed.design.sample_time_s)


_SCHEDULES: dict[int, tuple[FixedDesign, Schedule | QuantizationError]] = {}


def _schedule(fixed: FixedDesign) -> Schedule | QuantizationError:
    """The shared-mac schedule, or why the shared-mac cannot compute the design; built
    once per FixedDesign (the build asks for it from the analysis and from every
    template context)."""
    cached = _SCHEDULES.get(id(fixed))
    if cached is not None and cached[0] is fixed:
        return cached[1]
    result: Schedule | QuantizationError
    try:
        result = build_schedule(fixed, fixed.design.clock_hz)
    except QuantizationError as error:
        result = error
    if len(_SCHEDULES) >= 16:
        _SCHEDULES.clear()
    _SCHEDULES[id(fixed)] = (fixed, result)
    return result


def shared_mac_schedule(fixed: FixedDesign) -> Schedule:
    """The shared-mac schedule; QuantizationError when the architecture cannot compute
    the design."""
    result = _schedule(fixed)
    if isinstance(result, QuantizationError):
        raise QuantizationError(f"hardware.architecture: shared-mac: {result}")
    return result


def _node_per_cycle(fixed: FixedDesign) -> Timing:
    nodes = len(fixed.nodes)
    return Timing(
        architecture="node-per-cycle",
        clock_hz=fixed.design.clock_hz,
        cycles_per_sample=cycles_per_sample(fixed),
        latency_cycles=nodes + OVERHEAD_CYCLES,
        node_steps=tuple(range(1, nodes + 1)),
        publish_step=nodes + 1,
    )


def _shared_mac(fixed: FixedDesign) -> Timing:
    schedule = shared_mac_schedule(fixed)
    return Timing(
        architecture="shared-mac",
        clock_hz=fixed.design.clock_hz,
        cycles_per_sample=cycles_per_sample(fixed),
        latency_cycles=schedule.latency,
        node_steps=tuple(post.capture for post in schedule.posts),
        publish_step=schedule.out_edge,
    )


#: architecture name -> its schedule
ARCHITECTURES: dict[str, Callable[[FixedDesign], Timing]] = {
    "shared-mac": _shared_mac,
    "node-per-cycle": _node_per_cycle,
}


def architecture_choice(fixed: FixedDesign) -> tuple[str, str]:
    """(architecture, why): the design file's choice, else the shared-mac when it computes
    the design within the sample period, else node-per-cycle."""
    chosen = fixed.design.hardware.architecture
    if chosen is not None:
        return chosen, "hardware.architecture"
    result = _schedule(fixed)
    if isinstance(result, QuantizationError):
        return "node-per-cycle", f"default: the shared-mac cannot compute this design ({result})"
    shared = _shared_mac(fixed)
    if not shared.fits:
        return "node-per-cycle", (
            f"default: the shared-mac needs {shared.latency_cycles} cycles of the "
            f"{shared.cycles_per_sample} in a sample period"
        )
    return "shared-mac", "default: the shared-mac fits the sample period"


def architecture(fixed: FixedDesign) -> str:
    """The design's HDL architecture (:func:`architecture_choice`)."""
    return architecture_choice(fixed)[0]


def timing(fixed: FixedDesign, name: str | None = None) -> Timing:
    """The clocked schedule of the design's architecture (or of architecture ``name``)."""
    return ARCHITECTURES[name or architecture(fixed)](fixed)


def computation_delay_s(fixed: FixedDesign) -> float:
    """The delay the emitted hardware adds to the loop: its latency when the design has an
    HDL target, else 0 (the C's execution time is the platform's)."""
    if not any(target in HDL_TARGETS for target in fixed.design.targets):
        return 0.0
    return timing(fixed).latency_s
