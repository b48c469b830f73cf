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

from nrcgen.config import Design
from nrcgen.discretization import DiscreteSection, discretize_section
from nrcgen.errors import DesignError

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


def _discretize(
    design: Design, section: str, num: list[float], den: list[float]
) -> DiscreteSection:
    """One section with its method and prewarp (the default or its override)."""
    method, prewarp = design.section_discretization(section)
    return discretize_section(num, den, design.sample_time_s, method, prewarp)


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


def build_program(design: Design) -> Program:
    """The integer schedule of the design's dual-loop controller (see module docstring)."""
    b = _Builder()
    tracking = design.tracking
    b.add("error", "error", [Term("reference"), Term("measured", gain=-1)], rounded=False)
    if tracking.wi_hz > 0:
        pi = _discretize(
            design, "pi", [tracking.kp, tracking.kp * tracking.omega_i_rad_s], [1.0, 0.0]
        )
        b0, b1 = pi.b
        c_i = b.coeff("pi_ki", b0 + b1)
        b.add(
            "pi_integrator",
            "pi",
            [Term("pi_integrator", 1), Term("error", 1, c_i)],
            rounded=False,
            integrator_limit=integrator_limit(design),
        )
        x = b.add("pi", "pi", [Term("error", 0, b.coeff("pi_kp", b0)), Term("pi_integrator")])
    else:
        x = b.add("pi", "pi", [Term("error", 0, b.coeff("pi_kp", tracking.kp))])
    for index, notch in enumerate(tracking.notches):
        w = notch.omega_rad_s
        disc = _discretize(
            design,
            f"notch{index}",
            [1 / w**2, 1 / (notch.q_num * w), 1.0],
            [1 / w**2, 1 / (notch.q_den * w), 1.0],
        )
        x = b.df1(f"notch{index}", x, disc)
    if tracking.lowpass_rad_s is not None:
        wl = tracking.lowpass_rad_s
        disc = _discretize(design, "lowpass", [wl], [1.0, wl])
        x = b.lowpass("lowpass", x, disc.b[0], disc.b[1], -disc.a[1])
    tracker_output = x

    structure = nrc_structure(design)
    wa = design.omega_a_rad_s
    nrc = _discretize(design, "nrc", [1.0, -wa], [1.0, wa])  # C_d / k
    b0n, b1n = nrc.b
    pole = -nrc.a[1]
    k = b.coeff("nrc_k", design.k)
    if structure == "allpass":
        if abs(b1n + 1.0) > 1e-9 or abs(b0n - pole) > 1e-9:
            raise DesignError(
                f"fixed_point.nrc_structure: the {design.section_discretization('nrc')[0]} NRC "
                "is not "
                "an all-pass; use 'split' or 'df1'"
            )
        alpha = b.coeff("nrc_alpha", pole)
        b.add("nrc_sum", "nrc", [Term("measured"), Term("nrc_allpass", 1)], rounded=False)
        b.add("nrc_allpass", "nrc", [Term("nrc_sum", 0, alpha), Term("measured", 1, gain=-1)])
        cd = b.add("nrc", "nrc", [Term("nrc_allpass", 0, k)])
    elif structure == "split":
        # C_d/k = 1 - 2 LP(z), LP = ((1 - b0n) + (-p - b1n) z^-1) / (2 (1 - p z^-1))
        lp = b.lowpass("nrc_lowpass", "measured", (1 - b0n) / 2, (-pole - b1n) / 2, pole)
        b.add("nrc_split", "nrc", [Term("measured"), Term(lp, 0, gain=-2)], rounded=False)
        cd = b.add("nrc", "nrc", [Term("nrc_split", 0, k)])
    else:
        del b.coefficients["nrc_k"]
        cd = b.df1("nrc", "measured", nrc, gain=design.k)
    if design.omega_l_rad_s is not None:
        wl = design.omega_l_rad_s
        disc = _discretize(design, "nrc_taming", [wl], [1.0, wl])
        cd = b.lowpass("nrc_taming", cd, disc.b[0], disc.b[1], -disc.a[1])
    b.add(OUTPUT, "command", [Term(tracker_output), Term(cd, gain=-1)])
    return Program(tuple(b.nodes), tuple(b.coefficients.items()), structure, tracker_output, cd)
