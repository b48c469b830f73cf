"""Coefficient banks: several proven controllers on one datapath (issue 17; docs/banks.md).

Bank 0 is the nominal design (named ``nominal``), ``banks[i]`` is bank i + 1: the nominal
design with that entry's ``damping:`` / ``tracking:`` overrides (:meth:`Bank.resolve`).
Each bank is discretized and quantized as a design of its own first (its own formats,
gamma_eff <= gamma). One datapath then needs one format per coefficient and per node:

* a coefficient's format: the most integer bits any bank's value needs (the word is
  ``fixed_point.coefficients.word``), every bank's code in it;
* a rounded node's fraction bits: the most any bank chose for its error budget (a finer
  LSB only lowers a bank's rounding errors); an exact node's follow from its terms;
* a node's integer bits: the most any bank needs for its proven range *after a switch*.

The proof is redone per bank under those formats with the bank's own codes: its WCPG
bound of every node (inputs, the rounding errors of the common fraction bits, the
clamps), its command error bound, and what a switch adds. A switch keeps the states (a
switch is a new controller started from the current state). A node no switch touches
(:func:`shared_nodes`: its codes, clamp and operands the same in every bank) keeps its
own bound. Any other node n after a switch into bank B from a state in a box X obeys

    |n[k]| <= own_B(n) + min(sup_k |C_B A_B^k| X, sup_k |C_B A_B^k| (X + own_B) unshared)

(:func:`_switched`: the free response from the box plus the response from a zero state;
or the difference from the run that stayed in bank B, in which the shared states are
equal), each with a rigorous tail bound (:class:`_FreePeaks`). Back-to-back switches:
:func:`dwell_samples` finds the fewest samples D between switches for which an
invariant box X exists (:func:`_invariant_box`: every switch at least D after the
previous one starts inside X again) and every bound fits the formats; the banked
FixedDesign's node ranges are those bounds, and :func:`switching_error_bound` applies the
same argument to the difference of the bit-true and the float controller.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from nrcgen.controller.program import INPUTS, OUTPUT, Program
from nrcgen.controller.sections import discretize
from nrcgen.design.schema import NOMINAL, Design
from nrcgen.errors import QuantizationError
from nrcgen.fixed.arithmetic import FxFormat, integer_bits_for
from nrcgen.fixed.design_analysis import DesignAnalysis, analyze_design
from nrcgen.fixed.quantize import (
    BOUND_MARGIN,
    EXACT_MAX_WORD,
    WCPG_MAX_TERMS,
    FixedDesign,
    LinearModel,
    SharedFormats,
    linear_model,
    quantize,
)
from nrcgen.fixed.requirements import RequirementsResult, check_requirements


def bank_designs(design: Design) -> tuple[tuple[str, Design], ...]:
    """(name, design) of every bank: the nominal first, then ``banks[]`` resolved; none of
    them has banks."""
    nominal = design.model_copy(update={"banks": ()})
    return ((NOMINAL, nominal), *((bank.name, bank.resolve(design)) for bank in design.banks))


def _at(index: int, name: str) -> str:
    return "bank 'nominal' (bank 0)" if index == 0 else f"banks[{index - 1}] ({name!r})"


def _signature(program: Program) -> tuple[object, ...]:
    """The datapath of a program: its nodes, their terms and the coefficient names."""
    nodes = tuple(
        (
            n.name,
            n.rounded,
            n.integrator_limit is not None,
            tuple((t.operand, t.coefficient, t.delay, t.gain) for t in n.terms),
        )
        for n in program.nodes
    )
    return (program.nrc_structure, nodes, tuple(name for name, _ in program.coefficients))


#: Powers of A one :class:`_FreePeaks` keeps (beyond them its tail bound takes over).
POWERS_MAX = 4096


class _FreePeaks:
    """sup over k >= ``start`` of |C A^k| x per row of C, for any box x >= 0, rigorously.

    The powers A^k, k = start .. start + L - 1, are kept as |C A^k| (L doubling until
    ||A^L||_F < 1 and the tail is below ``rel_tail`` of the peak of ``probe``, or
    :data:`POWERS_MAX`); with nu the largest ||A^k||_F of those, every later term is at
    most ||c|| ||A^L||_F nu ||x|| (||A^(k+L)|| <= ||A^L|| ||A^k||, and the sup over k >=
    start is then the block's), which bounds the rest. A slower decay than that: the rest
    is bounded by ||c|| sup ||A^k||_F ||x|| over the later k (:func:`_sup_norm`).
    """

    def __init__(
        self, a: np.ndarray, c: np.ndarray, start: int, probe: np.ndarray, rel_tail: float
    ) -> None:
        first = np.linalg.matrix_power(a, start)
        length = 64
        while True:
            powers = np.empty((length, *a.shape))
            power = first
            for k in range(length):
                powers[k] = power
                power = a @ power
            nu = float(np.max(np.sqrt(np.sum(powers**2, axis=(1, 2)))))
            norm_al = float(np.sqrt(np.sum(np.linalg.matrix_power(a, length) ** 2)))
            self._rows = np.abs(np.einsum("ij,kjl->kil", c, powers))
            self._tail = np.linalg.norm(c, axis=1) * norm_al * nu if norm_al < 1 else None
            if self._tail is not None:
                if np.all(self._tail * np.linalg.norm(probe) <= self.peak(probe) * rel_tail):
                    return
            if length >= POWERS_MAX:
                if self._tail is None:
                    self._tail = np.linalg.norm(c, axis=1) * _sup_norm(a, power)
                return
            length *= 2

    def peak(self, box: np.ndarray) -> np.ndarray:
        """The block's peak per row (no tail)."""
        return np.max(self._rows @ box, axis=0)

    def __call__(self, box: np.ndarray) -> np.ndarray:
        assert self._tail is not None
        bound = np.maximum(self.peak(box), self._tail * float(np.linalg.norm(box)))
        return bound * (1.0 + BOUND_MARGIN)


def _sup_norm(a: np.ndarray, first: np.ndarray) -> float:
    """sup over m >= 0 of ||A^m first||_F: the largest of m < M, for the first M with
    ||A^M||_F < 1 (every later one is at most ||A^M|| times an earlier one)."""
    power, shift, nu = first, np.eye(a.shape[0]), 0.0
    for _ in range(WCPG_MAX_TERMS):
        nu = max(nu, float(np.sqrt(np.sum(power**2))))
        power, shift = a @ power, a @ shift
        if float(np.sqrt(np.sum(shift**2))) < 1.0:
            return nu
    raise QuantizationError("the switch term's tail bound did not converge")


def _stable(a: np.ndarray) -> None:
    radius = float(np.max(np.abs(np.linalg.eigvals(a))))
    if radius >= 1.0:
        raise QuantizationError(
            f"the controller has a pole on or outside the unit circle (|z| = {radius:.6g}): "
            "no switch term can be proven"
        )


def switch_term(model: LinearModel, box: np.ndarray, rel_tail: float = 1e-10) -> np.ndarray:
    """sup over k >= 0 of |C A^k| box per node: the peak of a node's free response from
    any state with |x_i| <= box_i (the maximum over the box of |c A^k x| is |c A^k| box),
    with the rigorous tail bound of :class:`_FreePeaks`."""
    a, c = model.a, model.c
    if a.shape[0] == 0:
        return np.zeros(c.shape[0])
    _stable(a)
    return _FreePeaks(a, c, 0, box, rel_tail)(box)


def shared_nodes(banks: list[FixedDesign]) -> frozenset[str]:
    """The nodes no switch can touch: every term's code and the clamp the same in every
    bank, every operand an input or such a node (at any delay). Their values are those of
    a controller that never switches, so their own WCPG bound holds across switches."""
    program = banks[0].program
    same = set()
    for position, node in enumerate(program.nodes):
        codes = {
            tuple(
                (t.gain * b.coefficients[t.coefficient].raw) if t.coefficient else t.gain
                for t in node.terms
            )
            for b in banks
        }
        clamps = {b.nodes[position].clamp_raw for b in banks}
        if len(codes) == 1 and len(clamps) == 1:
            same.add(node.name)
    changed = True
    while changed:
        changed = False
        for node in program.nodes:
            if node.name in same and any(
                t.operand not in INPUTS and t.operand not in same for t in node.terms
            ):
                same.discard(node.name)
                changed = True
    return frozenset(same)


def _pinned(program: Program, shared: frozenset[str]) -> np.ndarray:
    """Per state (:func:`_state_keys`): an input's or a shared node's (its bound holds
    across switches)."""
    return np.array([n in INPUTS or n in shared for n, _ in _state_keys(program)], dtype=bool)


def _switched(
    model: LinearModel,
    box: np.ndarray,
    forced: np.ndarray,
    pinned: np.ndarray,
    shared: frozenset[str],
) -> np.ndarray:
    """Per node, what a switch into this bank (its model, its states' own bounds
    ``forced``) from a state in ``box`` adds to the node's own bound: the smaller of two
    bounds, 0 for a shared node (:func:`shared_nodes`).

    * The state's free response plus the response from a zero state: sup_k |C A^k| box.
    * Against the run that stayed in this bank from the start: the shared states are the
      same in both (no switch touches them), the others differ by at most box + forced at
      the switch; after it the switched run is C A^k times that difference plus this
      bank's response to a source sequence within every source's bound (the stayed run's
      rounding errors and clamps before the switch, its own after: own bound), so
      sup_k |C A^k| (box + forced) over the unshared states only (a shared node does not
      depend on the others).
    """
    whole = switch_term(model, box)
    unshared = switch_term(model, np.where(pinned, 0.0, box + forced))
    return np.where([n in shared for n in model.nodes], 0.0, np.minimum(whole, unshared))


def codes_model(fixed: FixedDesign) -> LinearModel:
    """The linear model of a quantized design with its coefficient codes."""
    return linear_model(fixed.program, {n: c.quantized for n, c in fixed.coefficients.items()})


@dataclass(frozen=True)
class BankAnalysis:
    """One bank: ``own`` quantized as a design of its own, ``analysis`` every analysis
    under the common formats (its ``fixed`` node ranges are the bank's input-driven WCPG
    bounds), ``built`` the bank on the build's datapath (node ranges after a switch)."""

    index: int
    name: str
    design: Design
    own: FixedDesign
    analysis: DesignAnalysis
    built: FixedDesign
    requirements: RequirementsResult

    @property
    def fixed(self) -> FixedDesign:
        return self.analysis.fixed

    @property
    def switch_terms(self) -> dict[str, float]:
        """Per node, what the build's proof adds after a switch (from the dwell's box)."""
        return {
            n.name: max(n.range_bound - own.range_bound, 0.0)
            for n, own in zip(self.built.nodes, self.fixed.nodes, strict=True)
        }

    def node_bound(self, node: str) -> float:
        """The node's proven bound in this bank after a switch: WCPG bound + switch term."""
        return self.fixed.node(node).range_bound + self.switch_terms[node]

    @property
    def worst_switch(self) -> tuple[str, float]:
        """The node whose switch term is largest against its input-driven bound, and that
        ratio (0 without states)."""
        ratios = {
            n.name: self.switch_terms[n.name] / n.range_bound
            for n in self.fixed.nodes
            if n.range_bound > 0 and n.name != OUTPUT
        }
        if not ratios:
            return "", 0.0
        node = max(ratios, key=lambda name: ratios[name])
        return node, ratios[node]

    def to_dict(self) -> dict[str, object]:
        """One bank of ``banks.banks``."""
        fixed, loops = self.fixed, self.analysis.fixed_loops
        outer, dual = loops.outer_loop, loops.dual_loop
        worst_node, worst_ratio = self.worst_switch
        return {
            "index": self.index,
            "name": self.name,
            "damping": self.design.damping.model_dump(mode="json"),
            "tracking": self.design.tracking.model_dump(mode="json"),
            "gamma": self.design.gamma,
            "gamma_effective": fixed.gamma_effective,
            "inner_loop_stable": bool(loops.inner_loop.stable),
            "dual_loop_stable": bool(dual.stable),
            "gain_margin_db": outer.gain_margin_db,
            "phase_margin_deg": outer.phase_margin_deg,
            "bandwidth_3db_hz": dual.bandwidth_3db_hz,
            "error_bound_command_lsb": fixed.error_bound_command_lsb,
            "own_error_bound_command_lsb": self.own.error_bound_command_lsb,
            "worst_switch": {"node": worst_node, "ratio": worst_ratio},
            "coefficients": {c.name: c.raw for c in fixed.coefficients.values()},
            "nodes": [
                {
                    "name": n.name,
                    "range_bound": n.range_bound,
                    "switch_term": self.switch_terms[n.name],
                    "bound_after_switch": self.node_bound(n.name),
                    "own_format": self.own.node(n.name).fmt.to_dict(),
                }
                for n in fixed.nodes
            ],
            "requirements": self.requirements.to_dict(),
        }


@dataclass(frozen=True)
class BankSet:
    """Every bank and the one datapath they share, ``fixed``: the banked FixedDesign the
    build generates (bank 0 carrying the others)."""

    banks: tuple[BankAnalysis, ...]
    fixed: FixedDesign

    @property
    def formats(self) -> dict[str, FxFormat]:
        """Per node, its common format (the command's is the design's)."""
        return {n.name: n.fmt for n in self.fixed.nodes}

    @property
    def coefficient_formats(self) -> dict[str, FxFormat]:
        return {c.name: c.fmt for c in self.fixed.coefficients.values()}

    @property
    def accumulator_bits(self) -> dict[str, int]:
        """Per node, the widest accumulator any bank's codes need."""
        return {n.name: n.accumulator_bits for n in self.fixed.nodes}

    @property
    def state_box(self) -> dict[str, float]:
        """Per (node, delay) state, the dwell's invariant box."""
        return self.fixed.bank_state_box

    @property
    def dwell_samples(self) -> int:
        """The fewest samples between two switches the range proof covers."""
        return self.fixed.bank_dwell_samples

    def to_dict(self) -> dict[str, object]:
        """``nrcgen analyze --json``'s ``banks`` (docs/report.md)."""
        nominal = self.banks[0].own
        return {
            "count": len(self.banks),
            "dwell_samples": self.dwell_samples,
            "dwell_s": self.dwell_samples * self.fixed.design.sample_time_s,
            "shared_nodes": sorted(shared_nodes([b.fixed for b in self.banks])),
            "switching_error_bound_command": self.fixed.switching_error_bound_command,
            "switching_error_bound_command_lsb": self.fixed.switching_error_bound_command
            / float(self.fixed.command_format.lsb),
            "formats": {
                name: fmt.to_dict()
                | {
                    "accumulator_bits": self.accumulator_bits[name],
                    "nominal_word": nominal.node(name).fmt.word,
                    "nominal_integer": nominal.node(name).fmt.integer,
                }
                for name, fmt in self.formats.items()
            },
            "coefficient_formats": {n: f.to_dict() for n, f in self.coefficient_formats.items()},
            "state_box": self.state_box,
            "banks": [bank.to_dict() for bank in self.banks],
        }


def _bound(fixed: FixedDesign, name: str) -> float:
    return fixed.input_bounds[name] if name in INPUTS else fixed.node(name).range_bound


@dataclass(frozen=True)
class _Datapath:
    """The common formats of a bank set and the steady-state box the first pass proves."""

    designs: tuple[tuple[str, Design], ...]
    own: tuple[FixedDesign, ...]
    shared: SharedFormats
    box: np.ndarray
    #: the nodes no switch touches (:func:`shared_nodes`)
    shared_set: frozenset[str]


def _datapath(design: Design) -> _Datapath:
    """Every bank quantized on its own, then the one datapath: coefficient formats, rounded
    nodes' fraction bits and integer bits (after a switch from the steady-state box)."""
    designs = bank_designs(design)
    fp = design.fixed_point

    def each(index: int, shared: SharedFormats | None) -> FixedDesign:
        try:
            return quantize(discretize(designs[index][1]), shared)
        except QuantizationError as exc:
            raise QuantizationError(f"{_at(index, designs[index][0])}: {exc}") from None

    own = [each(i, None) for i in range(len(designs))]
    signature = _signature(own[0].program)
    for index, fixed in enumerate(own[1:], start=1):
        if _signature(fixed.program) != signature:
            raise QuantizationError(
                f"{_at(index, designs[index][0])}: its integer program differs from the "
                f"nominal's (nrc_structure {fixed.program.nrc_structure!r}, the nominal's "
                f"{own[0].program.nrc_structure!r}): every bank shares one datapath; set "
                "fixed_point.nrc_structure"
            )
    program = own[0].program
    word = fp.coefficients.word
    coefficient_formats = {
        name: FxFormat(
            signed=True, word=word, integer=max(f.coefficients[name].fmt.integer for f in own)
        )
        for name, _ in program.coefficients
    }
    fracs = {
        n.name: max(f.node(n.name).fmt.frac for f in own)
        for n in program.nodes
        if n.rounded and n.name != OUTPUT
    }
    first_shared = SharedFormats(coefficient_formats, fracs, {})
    first = [each(i, first_shared) for i in range(len(designs))]
    box = _steady_box(first)
    shared_set = shared_nodes(first)
    pinned = _pinned(program, shared_set)
    terms = [_switched(codes_model(f), box, _forced(f), pinned, shared_set) for f in first]
    integers: dict[str, int] = {}
    for row, node in enumerate(program.nodes):
        if node.name == OUTPUT:
            continue
        frac = first[0].node(node.name).fmt.frac
        need = max(first[0].node(node.name).fmt.integer, 2 - frac)
        for index, (fixed, term) in enumerate(zip(first, terms, strict=True)):
            bound = fixed.node(node.name).range_bound + float(term[row])
            integer = integer_bits_for(bound * (1 + BOUND_MARGIN))
            limit = fp.signals.max_word if node.rounded else EXACT_MAX_WORD
            if integer + frac > limit:
                key = "fixed_point.signals.max_word" if node.rounded else "fixed_point"
                raise QuantizationError(
                    f"{key}: after a switch to {_at(index, designs[index][0])}, node "
                    f"{node.name!r} needs {integer + frac} bits (range "
                    f"{fixed.node(node.name).range_bound:.6g} + switch term {term[row]:.6g}: "
                    f"{integer} integer bits, {frac} fraction bits), more than {limit}: the "
                    "banks cannot share one datapath"
                )
            need = max(need, integer)
        integers[node.name] = need
    shared = SharedFormats(coefficient_formats, fracs, integers)
    return _Datapath(designs, tuple(own), shared, box, shared_set)


def _forced(fixed: FixedDesign) -> np.ndarray:
    """Per state (:func:`_state_keys`), its node's own proven bound in this bank."""
    return np.array([_bound(fixed, name) for name, _ in _state_keys(fixed.program)])


def _steady_box(banks: list[FixedDesign]) -> np.ndarray:
    """Per state (:func:`_state_keys`), the most any bank's range proof gives its node."""
    return np.max([_forced(f) for f in banks], axis=0)


def _checked(index: int, name: str, design: Design, fixed: FixedDesign) -> None:
    """A bank's gamma_eff and error bound in the common formats, or QuantizationError.

    The all-pass and split NRC round k toward zero (:func:`nrcgen.fixed.gamma.directed_gain`,
    exactly): gamma_eff <= gamma holds in any format, up to the float rounding of gamma
    itself; a direct-form NRC rounds its coefficients to nearest, and quantize's rule for
    it applies to each bank as to a design (gamma_eff >= 1 refused unless accepted)."""
    fp = design.fixed_point
    directed = fixed.program.nrc_structure in ("allpass", "split")
    if directed and fixed.gamma_effective > design.gamma * (1 + 1e-12):
        raise QuantizationError(
            f"{_at(index, name)}: gamma_eff = {fixed.gamma_effective:.9g} exceeds gamma "
            f"= {design.gamma:.9g} in the common coefficient formats"
        )
    if fixed.error_bound_command_lsb > fp.error_budget_lsb:
        raise QuantizationError(
            f"fixed_point.error_budget_lsb: {_at(index, name)} has an error bound of "
            f"{fixed.error_bound_command_lsb:.6g} LSB in the common formats, more than "
            f"{fp.error_budget_lsb:g}"
        )


#: The longest dwell :func:`dwell_samples` looks for (samples between two switches).
DWELL_MAX = 1 << 20


def _invariant_box(
    models: list[LinearModel],
    forced: list[np.ndarray],
    start: np.ndarray,
    dwell: int,
    pinned: np.ndarray | None = None,
) -> np.ndarray | None:
    """A state box X with forced_B + sup_{k >= dwell} |A_B^k| X <= X for every bank B, from
    ``start`` up (None: the iteration does not settle). A switch at least ``dwell`` samples
    after the previous one then starts inside X (induction from the zero state). The
    ``pinned`` states keep their ``start`` bound (an input's, a shared node's: it holds at
    every sample) and need no inequality."""
    free = np.ones(len(start), dtype=bool) if pinned is None else ~pinned
    eye = np.eye(len(start))
    peaks = [_FreePeaks(m.a, eye, dwell, start, 1e-6) for m in models]

    def step(x: np.ndarray) -> list[np.ndarray]:  # both bounds of _switched, per bank
        return [
            f + np.minimum(p(x), p(np.where(free, x + f, 0.0)))
            for p, f in zip(peaks, forced, strict=True)
        ]

    box = start.copy()
    for _ in range(1000):
        grown = np.max(step(box), axis=0)
        grown = np.where(free, np.maximum(grown, box), start)
        if not np.all(np.isfinite(grown)) or np.max(grown) > 1e12 * max(np.max(start), 1e-300):
            return None
        if np.all(grown <= box * (1 + 1e-12)):
            candidate = np.where(free, box * (1 + 1e-6) + 1e-9 * float(np.max(box)), start)
            for bound in step(candidate):
                if np.any((bound > candidate) & free):
                    return None
            return candidate
        box = grown
    return None


def dwell_samples(banks: list[FixedDesign]) -> tuple[int, list[np.ndarray], np.ndarray]:
    """The fewest samples D between two switches for which every bank's every node stays
    in its format (the range proof of back-to-back switches), per bank its switch term per
    node from that D's invariant box X (:func:`_invariant_box`), and X: |node| <= own bound
    + switch term inside the node's integer bits in every bank. QuantizationError when no
    D up to :data:`DWELL_MAX` does (the formats leave no room for a second switch).
    """
    models = [codes_model(f) for f in banks]
    for model in models:
        _stable(model.a)
    keys = _state_keys(banks[0].program)
    forced = [_forced(f) for f in banks]
    if not keys:
        return 1, [np.zeros(len(m.nodes)) for m in models], np.zeros(0)
    shared = shared_nodes(banks)
    pinned = _pinned(banks[0].program, shared)
    boxes: dict[int, np.ndarray] = {}

    def terms(dwell: int) -> list[np.ndarray] | None:
        box = _invariant_box(models, forced, _steady_box(banks), dwell, pinned)
        if box is None:
            return None
        boxes[dwell] = box
        out = []
        for fixed, model, own in zip(banks, models, forced, strict=True):
            term = _switched(model, box, own, pinned, shared)
            for row, name in enumerate(model.nodes):
                node = fixed.node(name)
                bound = (node.range_bound + float(term[row])) * (1 + BOUND_MARGIN)
                if name != OUTPUT and integer_bits_for(bound) > node.fmt.integer:
                    return None
            out.append(term)
        return out

    high = 1
    found = terms(high)
    while found is None:
        if high >= DWELL_MAX:
            raise QuantizationError(
                f"banks: no dwell up to {DWELL_MAX} samples between two switches keeps every "
                "node in its format: the banks' formats leave no room for back-to-back switches"
            )
        high *= 2
        found = terms(high)
    low = high // 2
    while high - low > 1:  # terms(low) is None (or low = 0), terms(high) found
        middle = (low + high) // 2
        more = terms(middle)
        if more is not None:
            high, found = middle, more
        else:
            low = middle
    return high, found, boxes[high]


def _banked(design: Design, names: tuple[str, ...], banks: list[FixedDesign]) -> FixedDesign:
    """The banked FixedDesign: bank 0 carrying banks 1.., every bank's node ranges the bound
    after a switch at least the dwell after the previous one (WCPG bound + switch term from
    the invariant box), its accumulators the widest any bank needs."""
    accumulators = {
        n.name: max(b.node(n.name).accumulator_bits for b in banks) for n in banks[0].nodes
    }
    dwell, switch, box = dwell_samples(banks)
    common = []
    for fixed, term in zip(banks, switch, strict=True):
        nodes = tuple(
            replace(
                n,
                range_bound=n.range_bound + float(term[row]),
                accumulator_bits=accumulators[n.name],
            )
            for row, n in enumerate(fixed.nodes)
        )
        common.append(replace(fixed, nodes=nodes))
    return replace(
        common[0],
        design=design,
        banks=tuple(common[1:]),
        bank_names=names,
        bank_dwell_samples=dwell,
        switching_error_bound_command=switching_error_bound(banks, dwell),
        bank_state_box={
            f"{name}[-{d}]": float(value)
            for (name, d), value in zip(_state_keys(banks[0].program), box, strict=True)
        },
    )


def _error_forced(fixed: FixedDesign) -> np.ndarray:
    """Per state, the bound of its node's difference between the bit-true and the float
    controller: the rounding errors' WCPG bounds (the sources of the command error bound)."""
    eps = {f"eps:{n.name}": n.error_bound for n in fixed.nodes if n.rounded}
    return np.array(
        [
            0.0
            if name in INPUTS  # the same inputs in both
            else sum(gain * eps[s] for s, gain in fixed.node(name).wcpg.items() if s in eps)
            for name, _ in _state_keys(fixed.program)
        ]
    )


def switching_error_bound(banks: list[FixedDesign], dwell: int) -> float:
    """|u_fixed - u_float| across switches at least ``dwell`` apart, in command units.

    Both controllers switch on the same samples; their difference e obeys each bank's
    linear model driven by the rounding errors alone, so the dwell's invariant box of the
    error state (:func:`_invariant_box` with the error's forced bounds) bounds e at a
    switch, and after it the command's error is at most the bank's own bound plus the free
    response sup_k |c A^k| box. The largest over the banks."""
    models = [codes_model(f) for f in banks]
    if not _state_keys(banks[0].program):
        return max(f.error_bound_command for f in banks)
    forced = [_error_forced(f) for f in banks]
    shared = shared_nodes(banks)
    pinned = _pinned(banks[0].program, shared)
    box = _invariant_box(models, forced, np.max(forced, axis=0), dwell, pinned)
    if box is None:
        raise QuantizationError(
            f"banks: the error state's invariant box does not settle at the dwell of {dwell} "
            "samples: no command error bound across switches can be proven"
        )
    worst = 0.0
    for fixed, model, own in zip(banks, models, forced, strict=True):
        term = _switched(model, box, own, pinned, shared)[model.nodes.index(OUTPUT)]
        worst = max(worst, (fixed.error_bound_command + float(term)) * (1 + BOUND_MARGIN))
    return worst


def quantize_banks(design: Design) -> FixedDesign:
    """The banked FixedDesign of a design with ``banks:`` (without the loop analyses of
    :func:`analyze_banks`: what ``verify`` and the engines need)."""
    path = _datapath(design)
    banks = []
    for index, (name, bank_design) in enumerate(path.designs):
        try:
            fixed = quantize(discretize(bank_design), path.shared)
        except QuantizationError as exc:
            raise QuantizationError(f"{_at(index, name)}: {exc}") from None
        _checked(index, name, bank_design, fixed)
        banks.append(fixed)
    return _banked(design, tuple(n for n, _ in path.designs), banks)


def fixed_design(design: Design) -> FixedDesign:
    """The quantized design: :func:`quantize` of it, or with banks :func:`quantize_banks`."""
    if design.banks:
        return quantize_banks(design)
    return quantize(discretize(design))


def design_analysis(
    design: Design, computation_delay_s: Callable[[FixedDesign], float] | None = None
) -> tuple[DesignAnalysis, BankSet | None]:
    """Every analysis of a design (:func:`analyze_design`), or with ``banks:`` bank 0's on
    the common datapath with the banked FixedDesign (every bank's codes), and the bank set:
    what ``nrcgen analyze``, ``check`` and ``build`` show and generate."""
    if not design.banks:
        return analyze_design(design, computation_delay_s), None
    banks = analyze_banks(design, computation_delay_s)
    return replace(banks.banks[0].analysis, fixed=banks.fixed), banks


def analyze_banks(
    design: Design, computation_delay_s: Callable[[FixedDesign], float] | None = None
) -> BankSet:
    """Every bank analysed, quantized and proven on the common datapath; QuantizationError
    naming the bank for one that is refused, or for a bank set that needs a node wider than
    fixed_point.signals.max_word after a switch."""
    path = _datapath(design)
    analyses = []
    for index, (name, bank_design) in enumerate(path.designs):
        try:
            analysis = analyze_design(bank_design, computation_delay_s, path.shared)
        except QuantizationError as exc:
            raise QuantizationError(f"{_at(index, name)}: {exc}") from None
        _checked(index, name, bank_design, analysis.fixed)
        analyses.append(analysis)
    names = tuple(name for name, _ in path.designs)
    banked = _banked(design, names, [a.fixed for a in analyses])
    banks = tuple(
        BankAnalysis(
            index=index,
            name=name,
            design=bank_design,
            own=path.own[index],
            analysis=analysis,
            built=banked.bank(index),
            requirements=check_requirements(analysis),
        )
        for index, ((name, bank_design), analysis) in enumerate(
            zip(path.designs, analyses, strict=True)
        )
    )
    for bank in banks[1:]:
        if [n.fmt for n in bank.fixed.nodes] != [n.fmt for n in banks[0].fixed.nodes]:
            raise AssertionError(f"bank {bank.name!r}: node formats differ from the common ones")
    return BankSet(banks, banked)


def _state_keys(program: Program) -> list[tuple[str, int]]:
    """(node, delay) of each state of :func:`linear_model`, in its order."""
    delays = program.max_delays
    return [(name, d) for name, depth in sorted(delays.items()) for d in range(1, depth + 1)]
