"""The controller as an integer schedule: the structures nrcgen emits (choose structures).

A :class:`Program` is an ordered list of nodes evaluated once per sample. Every node is a
sum of terms ``gain * coefficient * operand[n - delay]`` (a coefficient or an exact small
integer gain), so one description serves the bit-true engine, the float engine, the range
proof (it is linear: a state-space model falls out of it) and, later, the C and VHDL
templates. A node is either *rounded* (quantized to its format: the declared nodes) or
*exact* (its format holds every term without rounding).

Structures (docs/fixed-point.md):

* error e = r - y (exact);
* PI: integrator I[n] = clamp(I[n-1] + c_i e[n-1]) (exact, clamped: anti-windup) and
  pi = b0 e + I, from C(z) = (b0 + b1 z^-1)/(1 - z^-1) = b0 + (b0 + b1) z^-1/(1 - z^-1);
* notches: DF1 biquads; low-passes: a DC-exact first-order form lp += c (x - lp);
* NRC: ``allpass`` ap = alpha (y + ap[-1]) - y[-1] (one multiplier, A(1) = -1 for any
  alpha_q) then cd = k ap; ``split`` cd = k (y - 2 LP(y)) with a DC-exact LP; ``df1``;
* command u = sat(C_t - C_d): the dual loop u = C_t (r - y) - C_d y.
"""

from __future__ import annotations

from dataclasses import dataclass

from nrcgen.controller.sections import (
    DiscreteDesign,
    DiscretizedSection,
    LowpassSection,
    NotchSection,
    NrcSection,
    PiSection,
)
from nrcgen.design.schema import Design
from nrcgen.errors import DesignError
from nrcgen.lti.discretize import DiscreteSection

INPUTS = ("reference", "measured")
OUTPUT = "command"
_SAME = 1e-9


@dataclass(frozen=True)
class Term:
    """gain * coefficient * operand[n - delay]; coefficient None means the exact gain alone."""

    operand: str
    delay: int = 0
    coefficient: str | None = None
    gain: int = 1


@dataclass(frozen=True)
class Node:
    name: str
    section: str
    terms: tuple[Term, ...]
    rounded: bool
    integrator_limit: float | None = None  # clamp of an integrator state (value units)


@dataclass(frozen=True)
class Program:
    nodes: tuple[Node, ...]
    coefficients: tuple[tuple[str, float], ...]
    nrc_structure: str
    tracker_output: str
    damping_output: str

    @property
    def coefficient_values(self) -> dict[str, float]:
        return dict(self.coefficients)

    def node(self, name: str) -> Node:
        for node in self.nodes:
            if node.name == name:
                return node
        raise KeyError(name)

    @property
    def max_delays(self) -> dict[str, int]:
        """The longest delay each signal is read with (how much history it needs)."""
        out: dict[str, int] = {}
        for node in self.nodes:
            for term in node.terms:
                if term.delay:
                    out[term.operand] = max(out.get(term.operand, 0), term.delay)
        return out


class _Builder:
    def __init__(self) -> None:
        self.nodes: list[Node] = []
        self.coefficients: dict[str, float] = {}

    def coeff(self, name: str, value: float) -> str:
        self.coefficients[name] = float(value)
        return name

    def add(
        self,
        name: str,
        section: str,
        terms: list[Term],
        rounded: bool = True,
        integrator_limit: float | None = None,
    ) -> str:
        self.nodes.append(Node(name, section, tuple(terms), rounded, integrator_limit))
        return name

    def lowpass(self, section: str, x: str, b0: float, b1: float, pole: float) -> str:
        """DC-exact first-order low-pass (b0 + b1 z^-1)/(1 - p z^-1), b0 + b1 = 1 - p.

        Tustin form (b0 = b1): lp = lp[-1] + beta (x + x[-1] - 2 lp[-1]), beta = (1 - p)/2;
        delayed form (b0 = 0, ZOH/matched): lp = lp[-1] + c (x[-1] - lp[-1]), c = 1 - p.
        At DC lp = x whatever the quantized beta or c: the DC gain is exactly 1.
        """
        diff = f"{section}_diff"
        if abs(b0) <= _SAME:
            c = self.coeff(f"{section}_c", b0 + b1)
            self.add(diff, section, [Term(x, 1), Term(section, 1, gain=-1)], rounded=False)
            return self.add(section, section, [Term(diff, 0, c), Term(section, 1)])
        if abs(b0 - b1) <= _SAME * max(1.0, abs(b0)):
            beta = self.coeff(f"{section}_beta", b0)
            self.add(diff, section, [Term(x), Term(x, 1), Term(section, 1, gain=-2)], rounded=False)
            return self.add(section, section, [Term(diff, 0, beta), Term(section, 1)])
        raise DesignError(f"{section}: no DC-exact structure for b = ({b0}, {b1})")

    def df1(self, section: str, x: str, disc: DiscreteSection, gain: float = 1.0) -> str:
        """Direct form I: y = sum b_i x[-i] - sum a_i y[-i]."""
        terms = []
        for i, b in enumerate(disc.b):
            terms.append(Term(x, i, self.coeff(f"{section}_b{i}", gain * b)))
        for i, a in enumerate(disc.a[1:], start=1):
            terms.append(Term(section, i, self.coeff(f"{section}_a{i}", a), gain=-1))
        return self.add(section, section, terms)


def nrc_structure(design: Design) -> str:
    """The NRC structure: the design's choice, or allpass (tustin, matched) / split (zoh)."""
    chosen = design.fixed_point.nrc_structure
    if chosen != "auto":
        return chosen
    return "split" if design.section_discretization("nrc")[0] == "zoh" else "allpass"


def integrator_limit(design: Design) -> float:
    """Anti-windup clamp of the PI integrator: given, or the command format's full scale."""
    limit = design.tracking.integrator_limit
    return design.fixed_point.command.full_scale if limit is None else limit


def _nrc(b: _Builder, design: Design, item: DiscretizedSection) -> str:
    """The NRC k (b0n + b1n z^-1)/(1 - p z^-1) in the design's structure (the module's)."""
    structure = nrc_structure(design)
    nrc = item.unit  # C_d / k
    b0n, b1n = nrc.b
    pole = -nrc.a[1]
    k = b.coeff("nrc_k", item.section.gain)
    if structure == "allpass":
        if abs(b1n + 1.0) > 1e-9 or abs(b0n - pole) > 1e-9:
            raise DesignError(
                f"fixed_point.nrc_structure: the {nrc.method} NRC is not an all-pass; use "
                "'split' or 'df1'"
            )
        alpha = b.coeff("nrc_alpha", pole)
        b.add("nrc_sum", "nrc", [Term("measured"), Term("nrc_allpass", 1)], rounded=False)
        b.add("nrc_allpass", "nrc", [Term("nrc_sum", 0, alpha), Term("measured", 1, gain=-1)])
        return b.add("nrc", "nrc", [Term("nrc_allpass", 0, k)])
    if structure == "split":
        # C_d/k = 1 - 2 LP(z), LP = ((1 - b0n) + (-p - b1n) z^-1) / (2 (1 - p z^-1))
        lp = b.lowpass("nrc_lowpass", "measured", (1 - b0n) / 2, (-pole - b1n) / 2, pole)
        b.add("nrc_split", "nrc", [Term("measured"), Term(lp, 0, gain=-2)], rounded=False)
        return b.add("nrc", "nrc", [Term("nrc_split", 0, k)])
    del b.coefficients["nrc_k"]
    return b.df1("nrc", "measured", nrc, gain=item.section.gain)


def build_program(discrete: DiscreteDesign) -> Program:
    """The integer schedule of the discretized controller (see the module docstring): each
    section of :func:`nrcgen.controller.sections.discretize` in cascade order."""
    design = discrete.design
    b = _Builder()
    b.add("error", "error", [Term("reference"), Term("measured", gain=-1)], rounded=False)
    signal = {"tracker": "error", "damping": "measured"}
    for item in discrete.discretized:
        section, disc = item.section, item.unit
        x = signal[section.part]
        if isinstance(section, PiSection) and section.omega_i_rad_s > 0:
            b0, b1 = disc.b
            c_i = b.coeff("pi_ki", b0 + b1)
            b.add(
                "pi_integrator",
                "pi",
                [Term("pi_integrator", 1), Term("error", 1, c_i)],
                rounded=False,
                integrator_limit=integrator_limit(design),
            )
            out = b.add("pi", "pi", [Term("error", 0, b.coeff("pi_kp", b0)), Term("pi_integrator")])
        elif isinstance(section, PiSection):
            out = b.add("pi", "pi", [Term("error", 0, b.coeff("pi_kp", section.kp))])
        elif isinstance(section, NotchSection):
            out = b.df1(section.name, x, disc)
        elif isinstance(section, LowpassSection):
            out = b.lowpass(section.name, x, disc.b[0], disc.b[1], -disc.a[1])
        elif isinstance(section, NrcSection):
            out = _nrc(b, design, item)
        else:  # a new section type needs its structure here
            raise TypeError(f"no integer structure for section {section!r}")
        signal[section.part] = out
    tracker_output, cd = signal["tracker"], signal["damping"]
    b.add(OUTPUT, "command", [Term(tracker_output), Term(cd, gain=-1)])
    structure = nrc_structure(design)
    return Program(tuple(b.nodes), tuple(b.coefficients.items()), structure, tracker_output, cd)
