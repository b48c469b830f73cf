"""Quantize the program: coefficient formats, node formats from a proven range, error bound.

The program is linear between its quantizers, so a state-space model falls out of it with
one input per source: the inputs r and y, the rounding error of every rounded node, and
every clamped integrator state (a pole at z = 1 has no finite worst-case gain: the clamp
bounds it, so it enters the rest of the controller as a bounded source). For a node n:

    |n| <= sum_s WCPG(s -> n) * bound_s,   WCPG = sum_k |h[k]| (l1 norm of the impulse response)

with a rigorous tail bound. Rounding errors are bounded by 1/2 LSB (round modes) or 1 LSB
(truncate). Fraction bits are chosen per rounded node so that the errors reaching the
command, plus the command's own rounding, stay within ``error_budget_lsb`` command LSBs;
integer bits come from the range bound. docs/fixed-point.md states the contract.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from fractions import Fraction

import numpy as np

from nrcgen.controller.program import INPUTS, OUTPUT, Node, Program, Term, build_program
from nrcgen.controller.sections import (
    DiscreteController,
    DiscreteDesign,
    section_cascade,
    section_system,
)
from nrcgen.design.schema import NOMINAL, Design, FormatSpec
from nrcgen.errors import QuantizationError
from nrcgen.fixed.arithmetic import FxFormat, Overflow, Rounding, integer_bits_for, quantize_value
from nrcgen.fixed.gamma import directed_gain
from nrcgen.lti.discretize import DiscreteSection
from nrcgen.lti.system import LTI

#: Relative safety margin on every computed bound (float rounding in the WCPG sums).
BOUND_MARGIN = 1e-9
WCPG_MAX_TERMS = 1 << 17
#: Exact nodes (sums without rounding, the PI integrator state) may be wider than
#: signals.max_word: their width is what keeps them exact; they stay within 64 bits.
EXACT_MAX_WORD = 64


@dataclass(frozen=True)
class QCoefficient:
    name: str
    value: float
    raw: int
    fmt: FxFormat

    @property
    def quantized(self) -> float:
        return float(self.raw * self.fmt.lsb)


@dataclass(frozen=True)
class QNode:
    name: str
    section: str
    rounded: bool
    fmt: FxFormat
    range_bound: float
    wcpg: dict[str, float]
    accumulator_frac: int
    accumulator_bits: int
    error_bound: float  # bound of this node's own rounding error (0 for exact nodes)
    clamp_raw: int | None = None


@dataclass(frozen=True)
class FixedDesign:
    design: Design
    discrete: DiscreteDesign
    program: Program
    coefficients: dict[str, QCoefficient]
    nodes: tuple[QNode, ...]
    input_formats: dict[str, FxFormat]
    input_bounds: dict[str, float]
    rounding: Rounding
    overflow: Overflow
    error_bound_command: float
    gamma_effective: float
    #: Coefficient banks (issue 17, :mod:`nrcgen.fixed.banks`): banks 1, 2, ... on this
    #: design's datapath (the same formats, their own codes); bank 0 is this design. Their
    #: names (bank 0's first) and the fewest samples between two switches the range proof
    #: covers.
    banks: tuple[FixedDesign, ...] = ()
    bank_names: tuple[str, ...] = ()
    bank_dwell_samples: int = 0
    #: With banks: the command error bound that holds across switches at least the dwell
    #: apart (the largest bank's own bound plus the free response of the error state).
    switching_error_bound_command: float = 0.0
    #: With banks: the dwell's invariant box, per state ``node[-d]``: every switch at
    #: least the dwell after the previous one starts inside it.
    bank_state_box: dict[str, float] = field(default_factory=dict)

    @property
    def bank_count(self) -> int:
        """The coefficient banks of the datapath (1: a design without banks)."""
        return 1 + len(self.banks)

    def bank(self, index: int) -> FixedDesign:
        """Bank ``index``'s quantized design (0: this one)."""
        return self if index == 0 else self.banks[index - 1]

    @property
    def bank_labels(self) -> tuple[str, ...]:
        """Every bank's name, bank 0's first (``nominal`` alone without banks)."""
        return self.bank_names or (NOMINAL,)

    def alone(self) -> FixedDesign:
        """This datapath with bank 0 alone (the same formats and codes, no other bank)."""
        return replace(
            self,
            banks=(),
            bank_names=(),
            bank_dwell_samples=0,
            switching_error_bound_command=0.0,
            bank_state_box={},
        )

    @property
    def command_format(self) -> FxFormat:
        return self.node(OUTPUT).fmt

    @property
    def error_bound_command_lsb(self) -> float:
        return self.error_bound_command / float(self.command_format.lsb)

    def node(self, name: str) -> QNode:
        for node in self.nodes:
            if node.name == name:
                return node
        raise KeyError(name)

    def fmt(self, name: str) -> FxFormat:
        return self.input_formats[name] if name in self.input_formats else self.node(name).fmt

    def to_dict(self) -> dict[str, object]:
        return {
            "nrc_structure": self.program.nrc_structure,
            "rounding": self.rounding.value,
            "overflow": self.overflow.value,
            "gamma_effective": self.gamma_effective,
            "error_bound_command": self.error_bound_command,
            "error_bound_command_lsb": self.error_bound_command_lsb,
            "coefficients": [
                {
                    "name": c.name,
                    "value": c.value,
                    "quantized": c.quantized,
                    "raw": c.raw,
                    "format": c.fmt.to_dict(),
                }
                for c in self.coefficients.values()
            ],
            "nodes": [
                {
                    "name": n.name,
                    "section": n.section,
                    "rounded": n.rounded,
                    "format": n.fmt.to_dict(),
                    "range_bound": n.range_bound,
                    "wcpg": n.wcpg,
                    "accumulator_bits": n.accumulator_bits,
                    "rounding_error_bound": n.error_bound,
                }
                for n in self.nodes
            ],
        }


@dataclass(frozen=True)
class SharedFormats:
    """Formats one datapath imposes on a design (coefficient banks, issue 17): every
    coefficient's format, every rounded node's fraction bits and at least ``integers``
    integer bits per node (:mod:`nrcgen.fixed.banks`)."""

    coefficients: dict[str, FxFormat]
    fracs: dict[str, int]
    integers: dict[str, int]


def _fx(spec: FormatSpec) -> FxFormat:
    return FxFormat(signed=spec.signed, word=spec.word, integer=spec.integer)


# ---------------------------------------------------------------------------------------
# The linear model of a program


@dataclass(frozen=True)
class LinearModel:
    """x[k+1] = A x + B s, node = C x + D s over the sources s (names in ``sources``)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    sources: tuple[str, ...]
    nodes: tuple[str, ...]


def linear_model(program: Program, coefficients: dict[str, float]) -> LinearModel:
    """Forward substitution of the schedule; integrators are cut into bounded sources."""
    rounded = [n.name for n in program.nodes if n.rounded]
    integrators = [n.name for n in program.nodes if n.integrator_limit is not None]
    sources = (*INPUTS, *(f"eps:{n}" for n in rounded), *(f"clamp:{n}" for n in integrators))
    delays = program.max_delays
    states = [(name, d) for name, depth in sorted(delays.items()) for d in range(1, depth + 1)]
    state_index = {key: i for i, key in enumerate(states)}
    ns, nsrc = len(states), len(sources)
    src_index = {name: ns + i for i, name in enumerate(sources)}
    width = ns + nsrc
    values: dict[str, np.ndarray] = {}
    for name in INPUTS:
        values[name] = np.zeros(width)
        values[name][src_index[name]] = 1.0
    for node in program.nodes:
        vec = np.zeros(width)
        if node.integrator_limit is not None:
            vec[src_index[f"clamp:{node.name}"]] = 1.0
        else:
            for term in node.terms:
                factor = term.gain * (coefficients[term.coefficient] if term.coefficient else 1.0)
                if term.delay == 0:
                    vec = vec + factor * values[term.operand]
                else:
                    vec[state_index[(term.operand, term.delay)]] += factor
            if node.rounded:
                vec[src_index[f"eps:{node.name}"]] += 1.0
        values[node.name] = vec
    nxt = np.zeros((ns, width))
    for (name, d), i in state_index.items():
        if d == 1:
            nxt[i] = values[name]
        else:
            nxt[i, state_index[(name, d - 1)]] = 1.0
    names = tuple(n.name for n in program.nodes)
    out = np.array([values[n] for n in names])
    return LinearModel(nxt[:, :ns], nxt[:, ns:], out[:, :ns], out[:, ns:], sources, names)


def wcpg(model: LinearModel, rel_tail: float = 1e-10) -> np.ndarray:
    """l1 norms sum_k |h[k]| (nodes x sources), with a rigorous tail bound.

    h[0] = D, h[k] = C A^(k-1) B. After m exact terms and L more (summed exactly too), with
    ||A^L||_2 < 1, |C A^(m+L+jL+i) B| <= ||C|| ||A^L||^(j+1) ||A^(m+i) B|| bounds the rest:
    tail <= ||C|| ||A^L|| / (1 - ||A^L||) * sum_{i<L} ||A^(m+i) B||. Blocks double until the
    tail is below ``rel_tail`` of the node's largest gain; the tail is added to the result.
    """
    a, b, c, d = model.a, model.b, model.c, model.d
    total = np.abs(d).copy()
    if a.shape[0] == 0:
        return total
    radius = float(np.max(np.abs(np.linalg.eigvals(a))))
    if radius >= 1.0:
        raise QuantizationError(
            f"the controller has a pole on or outside the unit circle (|z| = {radius:.6g}) "
            "that no clamp bounds: no finite range can be proven"
        )
    c_norm = np.linalg.norm(c, axis=1)[:, None]
    power = b.copy()  # A^(k-1) B
    block = 64
    terms = 0
    while True:
        col_norms = np.zeros(b.shape[1])
        for _ in range(block):
            total += np.abs(c @ power)
            col_norms += np.linalg.norm(power, axis=0)
            power = a @ power
        terms += block
        norm_al = float(np.linalg.norm(np.linalg.matrix_power(a, block), 2))
        if norm_al < 1.0:
            tail = c_norm * (norm_al / (1.0 - norm_al)) * col_norms[None, :]
            scale = np.max(total, axis=1, keepdims=True)  # the node's largest gain
            if np.all(tail <= rel_tail * scale) or terms > WCPG_MAX_TERMS:
                return (total + tail) * (1.0 + BOUND_MARGIN)
        elif terms > WCPG_MAX_TERMS:
            raise QuantizationError("WCPG tail bound did not converge")
        block *= 2


# ---------------------------------------------------------------------------------------
# Quantization


def _rho(rounding: Rounding) -> float:
    """Rounding error bound in LSBs: 1/2 for the round modes, 1 for truncate (floor)."""
    return 1.0 if rounding is Rounding.TRUNCATE else 0.5


def quantize_coefficients(
    design: Design, program: Program, formats: dict[str, FxFormat] | None = None
) -> dict[str, QCoefficient]:
    """Each coefficient in a `coefficients.word`-bit format with the fewest integer bits
    (or in ``formats``, a shared datapath's, when given).

    Round-to-nearest (ties to even), except the NRC gain k: rounded toward zero so that
    gamma_eff = |G(0)| k_q <= gamma requested (< 1 when 1 is requested).
    """
    word = design.fixed_point.coefficients.word
    out = {}
    for name, value in program.coefficients:
        integer = integer_bits_for(abs(value), signed=True)
        if integer > word:
            raise QuantizationError(
                f"fixed_point.coefficients.word: coefficient {name!r} ({value:.6g}) needs "
                f"{integer} integer bits, more than the {word}-bit word"
            )
        fmt = FxFormat(signed=True, word=word, integer=integer)
        if formats is not None:
            if formats[name].integer < integer:
                raise ValueError(f"coefficient {name!r} needs {integer} integer bits")
            fmt = formats[name]
        if name == "nrc_k":
            raw, _ = directed_gain(design, fmt)
        else:
            raw, _ = quantize_value(value, fmt, Rounding.ROUND_HALF_EVEN, Overflow.SATURATE)
        out[name] = QCoefficient(name, value, raw, fmt)
    return out


def gamma_effective(design: Design, program: Program, coeffs: dict[str, QCoefficient]) -> float:
    """gamma_eff = -|G(0)| C_dq(z = 1) of the quantized NRC structure (Sec. IV-A-2)."""
    g = Fraction(design.plant.gain)
    q = {name: c.raw * c.fmt.lsb for name, c in coeffs.items()}
    if program.nrc_structure in ("allpass", "split"):
        return float(g * q["nrc_k"])  # structural: C_dq(1) = -k_q exactly
    dc = (q["nrc_b0"] + q["nrc_b1"]) / (1 + q["nrc_a1"])
    return float(-g * dc)


def _max_abs(fmt: FxFormat) -> float:
    return float(max(abs(fmt.min_value), abs(fmt.max_value)))


def quantize(discrete: DiscreteDesign, shared: SharedFormats | None = None) -> FixedDesign:
    """Formats for every coefficient and node, proven ranges and the command error bound,
    for the integer program of the discretized controller; ``shared``: the formats of a
    datapath the design shares with others (coefficient banks): those coefficient formats
    and rounded nodes' fraction bits, at least those integer bits."""
    design = discrete.design
    program = build_program(discrete)
    fp = design.fixed_point
    rounding = fp.rounding
    rho = _rho(rounding)
    coeffs = quantize_coefficients(design, program, None if shared is None else shared.coefficients)
    gamma_eff = gamma_effective(design, program, coeffs)
    if gamma_eff >= 1.0 and not design.accept.unstable_inner_loop:
        raise QuantizationError(
            f"fixed_point.nrc_structure: the quantized NRC ({program.nrc_structure}) has "
            f"gamma_eff = {gamma_eff:.9g} >= 1: the inner loop would be unstable; use "
            "'allpass' or 'split', or set accept.unstable_inner_loop: true"
        )
    model = linear_model(program, {n: c.quantized for n, c in coeffs.items()})
    gains = wcpg(model)
    row = {name: i for i, name in enumerate(model.nodes)}
    col = {name: i for i, name in enumerate(model.sources)}

    inputs = {"reference": _fx(fp.reference), "measured": _fx(fp.measured)}
    bounds = {name: _max_abs(fmt) for name, fmt in inputs.items()}
    if fp.input_bounds is not None:
        for name in INPUTS:
            given = getattr(fp.input_bounds, name)
            if given is not None:
                bounds[name] = given

    command = _fx(fp.command)
    lsb_u = float(command.lsb)
    budget = fp.error_budget_lsb * lsb_u
    internal = [n for n in program.nodes if n.rounded and n.name != OUTPUT]
    available = budget - rho * lsb_u
    to_command = {n.name: gains[row[OUTPUT], col[f"eps:{n.name}"]] for n in internal}
    active = [n for n in internal if to_command[n.name] > 0]
    if active and available <= 0:
        raise QuantizationError(
            f"fixed_point.error_budget_lsb: {fp.error_budget_lsb:g} LSB is used up by the "
            f"command's own rounding ({rho:g} LSB): no budget is left for the "
            f"{len(active)} internal rounded nodes"
        )
    fracs: dict[str, int] = {name: fmt.frac for name, fmt in inputs.items()}
    share = available / max(len(active), 1)
    for node in internal:
        gain_u = to_command[node.name]
        if shared is not None:
            fracs[node.name] = shared.fracs[node.name]
        elif gain_u > 0:
            # a budget of many LSBs would allow an LSB above 1: the formats have none
            fracs[node.name] = max(math.ceil(math.log2(rho * gain_u / share)), 0)
        else:
            fracs[node.name] = max(f for f in fracs.values())
    fracs[OUTPUT] = command.frac
    for node in program.nodes:  # exact nodes hold every term's LSB
        if node.rounded:
            continue
        if node.integrator_limit is not None:
            other = [t for t in node.terms if t.operand != node.name]
            fracs[node.name] = max(
                fracs[t.operand] + coeffs[t.coefficient].fmt.frac
                if t.coefficient
                else fracs[t.operand]
                for t in other
            )
            continue
        fracs[node.name] = max(
            fracs[t.operand] + (coeffs[t.coefficient].fmt.frac if t.coefficient else 0)
            for t in node.terms
        )

    eps = {f"eps:{n.name}": rho * 2.0 ** -fracs[n.name] for n in program.nodes if n.rounded}
    clamps = {
        f"clamp:{n.name}": n.integrator_limit
        for n in program.nodes
        if n.integrator_limit is not None
    }
    source_bounds = {**bounds, **eps, **clamps}
    bound_vec = np.array([source_bounds[s] for s in model.sources])
    max_word = fp.signals.max_word
    formats: dict[str, FxFormat] = dict(inputs)
    ranges: dict[str, float] = {}
    for node in program.nodes:
        i = row[node.name]
        if node.integrator_limit is not None:
            ranges[node.name] = node.integrator_limit
        else:
            ranges[node.name] = float(gains[i] @ bound_vec)
        if node.name == OUTPUT:
            formats[node.name] = command
            continue
        frac = fracs[node.name]
        integer = max(integer_bits_for(ranges[node.name] * (1 + BOUND_MARGIN)), 2 - frac)
        if shared is not None:
            integer = max(integer, shared.integers.get(node.name, integer))
        if node.rounded and integer + frac > max_word:
            raise QuantizationError(
                f"fixed_point.signals.max_word: node {node.name!r} needs {integer + frac} bits "
                f"(range {ranges[node.name]:.6g}: {integer} integer bits; {frac} fraction "
                f"bits for error_budget_lsb {fp.error_budget_lsb:g}), more than {max_word}"
            )
        if not node.rounded and integer + frac > EXACT_MAX_WORD:
            raise QuantizationError(
                f"fixed_point: node {node.name!r} needs {integer + frac} bits to stay exact "
                f"({integer} integer bits for range {ranges[node.name]:.6g}, {frac} fraction "
                f"bits from its terms), more than {EXACT_MAX_WORD}: use fewer fraction bits "
                "in the inputs or coefficients.word"
            )
        formats[node.name] = FxFormat(signed=True, word=integer + frac, integer=integer)
    qnodes = []
    for node in program.nodes:
        i = row[node.name]
        fmt = formats[node.name]
        acc_frac, acc_bits = accumulator(node, formats, coeffs)
        clamp_raw = None
        if node.integrator_limit is not None:
            clamp_raw = clamp_code(node.integrator_limit, fmt.frac, command.frac)
        qnodes.append(
            QNode(
                name=node.name,
                section=node.section,
                rounded=node.rounded,
                fmt=fmt,
                range_bound=ranges[node.name],
                wcpg={s: float(gains[i, col[s]]) for s in model.sources if gains[i, col[s]] > 0},
                accumulator_frac=acc_frac,
                accumulator_bits=acc_bits,
                error_bound=eps.get(f"eps:{node.name}", 0.0),
                clamp_raw=clamp_raw,
            )
        )
    error_bound = sum(to_command[n.name] * eps[f"eps:{n.name}"] for n in internal)
    error_bound = (error_bound + eps[f"eps:{OUTPUT}"]) * (1 + BOUND_MARGIN)
    return FixedDesign(
        design=design,
        discrete=discrete,
        program=program,
        coefficients=coeffs,
        nodes=tuple(qnodes),
        input_formats=inputs,
        input_bounds=bounds,
        rounding=rounding,
        overflow=fp.overflow,
        error_bound_command=error_bound,
        gamma_effective=gamma_eff,
    )


def clamp_code(limit: float, frac: int, grid_frac: int) -> int:
    """The anti-windup clamp as a raw code of a ``frac``-bit state: ``limit`` rounded toward
    zero to a whole number of command LSBs (``grid_frac`` fraction bits; the state's LSB if
    that is coarser).

    The state's own LSB is far finer (coefficient x error): digits below the command LSB
    would carry nothing the command can show, and a one-code change of them no test could
    see. On this grid the generated code prints the clamp as code << shift, and a change of
    either is visible at the command.
    """
    grid = min(frac, grid_frac)
    return math.floor(limit * 2.0**grid) << (frac - grid)


def accumulator(
    node: Node, formats: dict[str, FxFormat], coeffs: dict[str, QCoefficient]
) -> tuple[int, int]:
    """(fraction bits, signed width) of the exact sum of a node's products.

    Every product is exact (raw operand x raw coefficient); they are aligned to the
    finest LSB among them and summed; the width bounds that sum for any operand values.
    """

    def term_frac(term: Term) -> int:
        coef = coeffs[term.coefficient].fmt.frac if term.coefficient else 0
        return formats[term.operand].frac + coef

    acc_frac = max(term_frac(t) for t in node.terms)
    total = 0
    for term in node.terms:
        fmt = formats[term.operand]
        operand_max = max(-fmt.raw_min, fmt.raw_max)
        coef = abs(coeffs[term.coefficient].raw) if term.coefficient else 1
        total += (abs(term.gain) * coef * operand_max) << (acc_frac - term_frac(term))
    return acc_frac, total.bit_length() + 1


Coefficients = tuple[tuple[float, ...], tuple[float, ...]]


def fixed_sections(fixed: FixedDesign) -> tuple[list[Coefficients], list[Coefficients]]:
    """(b, a) in z^-1 of every section as the quantized structure computes it (float).

    Tracker cascade (PI, notches, low-pass) and damping cascade (NRC, taming): the transfer
    functions the sampled-loop analysis needs to judge the quantized controller.
    """
    q = {c.name: c.quantized for c in fixed.coefficients.values()}
    names = {n.name for n in fixed.program.nodes}

    def lowpass(section: str) -> Coefficients:
        if f"{section}_beta" in q:
            beta = q[f"{section}_beta"]
            return (beta, beta), (1.0, -(1.0 - 2.0 * beta))
        c = q[f"{section}_c"]
        return (0.0, c), (1.0, -(1.0 - c))

    tracker: list[Coefficients] = []
    if "pi_integrator" in names:
        tracker.append(((q["pi_kp"], q["pi_ki"] - q["pi_kp"]), (1.0, -1.0)))
    else:
        tracker.append(((q["pi_kp"],), (1.0,)))
    index = 0
    while f"notch{index}" in names:
        s = f"notch{index}"
        tracker.append(
            ((q[f"{s}_b0"], q[f"{s}_b1"], q[f"{s}_b2"]), (1.0, q[f"{s}_a1"], q[f"{s}_a2"]))
        )
        index += 1
    if "lowpass" in names:
        tracker.append(lowpass("lowpass"))
    damping: list[Coefficients] = []
    structure = fixed.program.nrc_structure
    if structure == "allpass":
        k, alpha = q["nrc_k"], q["nrc_alpha"]
        damping.append(((k * alpha, -k), (1.0, -alpha)))
    elif structure == "split":
        (lb0, lb1), (_, a1) = lowpass("nrc_lowpass")
        k, pole = q["nrc_k"], -a1
        damping.append(((k * (1 - 2 * lb0), k * (-pole - 2 * lb1)), (1.0, -pole)))
    else:
        damping.append(((q["nrc_b0"], q["nrc_b1"]), (1.0, q["nrc_a1"])))
    if "nrc_taming" in names:
        damping.append(lowpass("nrc_taming"))
    return tracker, damping


def fixed_controller(fixed: FixedDesign) -> DiscreteController:
    """The quantized structures as discrete sections (float coefficients = the codes), in
    the cascade order of the discretized controller they were built from."""
    tracker, damping = fixed_sections(fixed)
    items = fixed.discrete.discretized
    if len(items) != len(tracker) + len(damping):
        raise ValueError(f"{len(items)} sections, {len(tracker) + len(damping)} quantized")
    quantized = []
    for item, (b, a) in zip(items, (*tracker, *damping), strict=True):
        quantized.append(
            DiscreteSection(
                b, a, item.unit.sample_time_s, item.unit.method, item.unit.prewarp_rad_s
            )
        )
    return DiscreteController(
        tracker=tuple(quantized[: len(tracker)]),
        damping=tuple(quantized[len(tracker) :]),
        sample_time_s=fixed.discrete.sample_time_s,
    )


def _finite_or_none(value: float) -> float | None:
    """DC gains of integrators are infinite: null in JSON."""
    return value if math.isfinite(value) else None


def _difference_wcpg(quantized: LTI, ideal: LTI) -> float | None:
    """l1 norm of the difference filter H_q - H (None: a pole on the unit circle)."""
    diff = quantized.parallel(ideal.scaled(-1.0))
    model = LinearModel(diff.a, diff.b, diff.c, np.array([[diff.d]]), ("in",), ("out",))
    try:
        return float(wcpg(model)[0, 0])
    except QuantizationError:
        return None


@dataclass(frozen=True)
class SectionEffect:
    """One section's coefficient quantization: the l1 norm of H_q - H (None: a pole on the
    unit circle, no finite bound) and the DC gains (None: infinite, an integrator)."""

    name: str
    difference_wcpg: float | None
    dc_gain_quantized: float | None
    dc_gain_ideal: float | None


@dataclass(frozen=True)
class CoefficientEffects:
    """The exact effect of coefficient quantization (:func:`coefficient_effects`): per
    section, and the bound it gives at the command per path (None: no finite bound);
    ``integrator_gain_relative_error`` for a design with a PI integrator (else None)."""

    sections: tuple[SectionEffect, ...]
    damping_path_bound: float | None
    tracker_path_bound: float | None
    integrator_gain_relative_error: float | None = None

    def to_dict(self) -> dict[str, object]:
        """report.json's ``fixed.coefficient_effects``: the integrator's error only with one."""
        out = asdict(self)
        if self.integrator_gain_relative_error is None:
            del out["integrator_gain_relative_error"]
        return out


def coefficient_effects(fixed: FixedDesign, ideal: DiscreteController) -> CoefficientEffects:
    """The exact effect of coefficient quantization: the difference filters H_q - H.

    Per section, the l1 norm of H_q - H (the worst-case output difference per unit input
    peak) and the DC gain of each; per path, the bound on |u(quantized coefficients) -
    u(ideal discrete coefficients)| it gives at the command. A PI integrator whose gain
    code differs from the ideal has no finite bound (the difference keeps its pole at
    z = 1): its relative gain error is reported instead.
    """
    quantized = fixed_controller(fixed)
    t = fixed.design.sample_time_s
    sections = []
    pairs = zip(
        fixed.discrete.sections.names,
        (*quantized.tracker, *quantized.damping),
        (*ideal.tracker, *ideal.damping),
        strict=True,
    )
    for name, q_section, i_section in pairs:
        sections.append(
            SectionEffect(
                name=name,
                difference_wcpg=_difference_wcpg(
                    section_system(q_section), section_system(i_section)
                ),
                dc_gain_quantized=_finite_or_none(q_section.dc_gain()),
                dc_gain_ideal=_finite_or_none(i_section.dc_gain()),
            )
        )
    bounds = fixed.input_bounds
    damping = _difference_wcpg(
        section_cascade(quantized.damping, t), section_cascade(ideal.damping, t)
    )
    tracker = _difference_wcpg(
        section_cascade(quantized.tracker, t), section_cascade(ideal.tracker, t)
    )
    integrator = None
    if "pi_ki" in fixed.coefficients:
        ki = fixed.coefficients["pi_ki"]
        integrator = (ki.quantized - ki.value) / ki.value
    return CoefficientEffects(
        sections=tuple(sections),
        damping_path_bound=None if damping is None else damping * bounds["measured"],
        tracker_path_bound=None
        if tracker is None
        else tracker * (bounds["reference"] + bounds["measured"]),
        integrator_gain_relative_error=integrator,
    )
