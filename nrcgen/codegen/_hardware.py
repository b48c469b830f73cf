"""When the HDL computes each node: the clocked schedule of an architecture, its latency
and the cycle budget of one sample.

One architecture today, ``node-per-cycle``: one clock registers the inputs, one clock per
node (every product of the node in that clock), one clock publishes the command. Another
architecture (issue 15's ``shared-mac``) is one more entry in :data:`ARCHITECTURES`: a
function giving its :class:`Timing` (and what its templates need beyond it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from nrcgen.fixed.quantize import FixedDesign

#: node-per-cycle: one clock to register the inputs, one to publish.
OVERHEAD_CYCLES = 2


@dataclass(frozen=True)
class Timing:
    """The schedule of one sample: node ``i`` is computed in clock ``node_steps[i]``
    after the inputs are registered (step 0), the command is published in
    ``publish_step``; ``latency_cycles`` from in_valid to out_valid, against the
    ``cycles_per_sample`` that ``clock_hz`` gives in one sample period."""

    architecture: str
    clock_hz: float
    cycles_per_sample: int
    latency_cycles: int
    node_steps: tuple[int, ...]
    publish_step: int


def cycles_per_sample(fixed: FixedDesign) -> int:
    """Whole clock cycles in one sample period (the budget of any architecture)."""
    design = fixed.design
    return math.floor(design.vhdl.clock_hz * design.sample_time_s + 1e-9)


def _node_per_cycle(fixed: FixedDesign) -> Timing:
    nodes = len(fixed.nodes)
    return Timing(
        architecture="node-per-cycle",
        clock_hz=fixed.design.vhdl.clock_hz,
        cycles_per_sample=cycles_per_sample(fixed),
        latency_cycles=nodes + OVERHEAD_CYCLES,
        node_steps=tuple(range(1, nodes + 1)),
        publish_step=nodes + 1,
    )


#: architecture name -> its schedule
ARCHITECTURES: dict[str, Callable[[FixedDesign], Timing]] = {
    "node-per-cycle": _node_per_cycle,
}


def architecture(fixed: FixedDesign) -> str:
    """The design's HDL architecture (the design file has no choice yet: node-per-cycle)."""
    return "node-per-cycle"


def timing(fixed: FixedDesign) -> Timing:
    """The clocked schedule of the design's architecture."""
    return ARCHITECTURES[architecture(fixed)](fixed)
