"""The controller's sections: defined once, here, and read by every later stage.

:func:`sections` turns a :class:`~nrcgen.design.schema.Design` into the continuous
sections of the dual-loop controller u = C_t (r - y) - C_d y (paper Sec. II):

* C_t = kp (1 + wi/s) prod N_i(s) wlp/(s + wlp) (Eq. PI_Controller, Sec. V-D): the PI,
  the notches, the low-pass;
* C_d = k (s - wa)/(s + wa) [wl/(s + wl)] (Eq. NMPC_n_eq, Eq_TamedNMPRC): the NRC and its
  taming low-pass.

Each section holds its formula three ways that agree by construction: ``num/den`` (the
polynomials that are discretized), ``response`` (exact at s = jw) and ``state_space`` (a
realisation scaled so that every entry is of the order of a frequency in rad/s: accurate
poles). :func:`discretize` maps every section with its method and prewarp
(``discretization``, or the section's override) and returns the :class:`DiscreteDesign`
that the integer program, quantization and the sampled and gamma analyses take.

The NRC is discretized as its unit all-pass (s - wa)/(s + wa) times k: the integer program
keeps k as a coefficient of its own (gamma_eff = |G(0)| k_q, Sec. IV-A-2).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from nrcgen.design.schema import Design
from nrcgen.lti.discretize import DiscreteSection, discretize_section
from nrcgen.lti.system import LTI, cascade

Array = np.ndarray
Part = Literal["tracker", "damping"]


@dataclass(frozen=True)
class Section:
    """One continuous section ``gain * num(s)/den(s)`` of C_t or C_d (rad/s)."""

    name: str
    part: Part

    @property
    def num(self) -> tuple[float, ...]:
        """Numerator of the unit part, descending powers of s."""
        raise NotImplementedError

    @property
    def den(self) -> tuple[float, ...]:
        raise NotImplementedError

    @property
    def gain(self) -> float:
        """A factor kept apart from num/den (the NRC's k); 1 for the other sections."""
        return 1.0

    def response(self, s: Array) -> Array:
        """H(s) at the complex points ``s``."""
        raise NotImplementedError

    def state_space(self) -> LTI:
        raise NotImplementedError


@dataclass(frozen=True)
class PiSection(Section):
    """kp (1 + wi/s) = kp (s + wi)/s (Eq. PI_Controller); wi = 0: the gain kp alone."""

    kp: float
    omega_i_rad_s: float

    @property
    def num(self) -> tuple[float, ...]:
        if self.omega_i_rad_s > 0.0:
            return (self.kp, self.kp * self.omega_i_rad_s)
        return (self.kp,)

    @property
    def den(self) -> tuple[float, ...]:
        return (1.0, 0.0) if self.omega_i_rad_s > 0.0 else (1.0,)

    def response(self, s: Array) -> Array:
        out = self.kp * np.ones(s.shape, dtype=complex)
        if self.omega_i_rad_s > 0.0:
            out = out * (1.0 + self.omega_i_rad_s / s)
        return out

    def state_space(self) -> LTI:
        if self.omega_i_rad_s > 0.0:
            wi, kp = self.omega_i_rad_s, self.kp
            return LTI(np.array([[0.0]]), np.array([[wi]]), np.array([[kp]]), kp)
        return LTI.gain(self.kp)


@dataclass(frozen=True)
class NotchSection(Section):
    """N(s) = ((s/wN)^2 + s/(q_num wN) + 1) / ((s/wN)^2 + s/(q_den wN) + 1) (Sec. V-D)."""

    omega_rad_s: float
    q_num: float
    q_den: float

    @property
    def num(self) -> tuple[float, ...]:
        w = self.omega_rad_s
        return (1 / w**2, 1 / (self.q_num * w), 1.0)

    @property
    def den(self) -> tuple[float, ...]:
        w = self.omega_rad_s
        return (1 / w**2, 1 / (self.q_den * w), 1.0)

    def response(self, s: Array) -> Array:
        x = s / self.omega_rad_s
        return (x**2 + x / self.q_num + 1.0) / (x**2 + x / self.q_den + 1.0)

    def state_space(self) -> LTI:
        """N(s) = 1 + (1/q_num - 1/q_den) (s/wN) / ((s/wN)^2 + s/(q_den wN) + 1)."""
        w = self.omega_rad_s
        return LTI(
            np.array([[0.0, w], [-w, -w / self.q_den]]),
            np.array([[0.0], [w]]),
            np.array([[0.0, 1.0 / self.q_num - 1.0 / self.q_den]]),
            1.0,
        )


@dataclass(frozen=True)
class LowpassSection(Section):
    """w/(s + w): the tracker's low-pass (Sec. V-D) or the NRC's taming (Eq_TamedNMPRC)."""

    omega_rad_s: float

    @property
    def num(self) -> tuple[float, ...]:
        return (self.omega_rad_s,)

    @property
    def den(self) -> tuple[float, ...]:
        return (1.0, self.omega_rad_s)

    def response(self, s: Array) -> Array:
        return self.omega_rad_s / (s + self.omega_rad_s)

    def state_space(self) -> LTI:
        return LTI.first_order_lowpass(self.omega_rad_s)


@dataclass(frozen=True)
class NrcSection(Section):
    """C_d = k (s - wa)/(s + wa), wa = n w1 (Eq. NMPC_n_eq): |C_d| = k, C_d(0) = -k."""

    k: float
    omega_a_rad_s: float

    @property
    def num(self) -> tuple[float, ...]:
        return (1.0, -self.omega_a_rad_s)

    @property
    def den(self) -> tuple[float, ...]:
        return (1.0, self.omega_a_rad_s)

    @property
    def gain(self) -> float:
        return self.k

    def with_gain(self, k: float) -> NrcSection:
        return replace(self, k=k)

    def response(self, s: Array) -> Array:
        wa = self.omega_a_rad_s
        return self.k * (s - wa) / (s + wa)

    def state_space(self) -> LTI:
        """The paper's realisation A = -wa, B = 1, C = -2 wa k, D = k, with B scaled by wa."""
        wa, k = self.omega_a_rad_s, self.k
        return LTI(np.array([[-wa]]), np.array([[wa]]), np.array([[-2.0 * k]]), k)


@dataclass(frozen=True)
class Sections:
    """The controller's continuous sections in cascade order: C_t's, then C_d's."""

    items: tuple[Section, ...]

    def __iter__(self) -> Iterator[Section]:
        return iter(self.items)

    def __len__(self) -> int:
        return len(self.items)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.items)

    def section(self, name: str) -> Section:
        for item in self.items:
            if item.name == name:
                return item
        raise KeyError(name)

    def part(self, part: Part) -> tuple[Section, ...]:
        return tuple(s for s in self.items if s.part == part)

    @property
    def nrc(self) -> NrcSection:
        section = self.section("nrc")
        assert isinstance(section, NrcSection)
        return section

    def _with(self, kp: float | None, k: float | None) -> tuple[Section, ...]:
        out: list[Section] = []
        for item in self.items:
            if kp is not None and isinstance(item, PiSection):
                item = replace(item, kp=kp)
            if k is not None and isinstance(item, NrcSection):
                item = item.with_gain(k)
            out.append(item)
        return tuple(out)

    def response(self, part: Part, omega_rad_s: npt.ArrayLike, gain: float | None = None) -> Array:
        """C_t (``tracker``) or C_d (``damping``) at s = jw; ``gain`` replaces kp or k."""
        s = 1j * np.asarray(omega_rad_s, dtype=float)
        items = self._with(gain, None) if part == "tracker" else self._with(None, gain)
        out = np.ones(s.shape, dtype=complex)
        for item in items:
            if item.part == part:
                out = out * item.response(s)
        return out

    def state_space(self, part: Part, gain: float | None = None) -> LTI:
        """C_t or C_d in state space (the sections in series); ``gain`` replaces kp or k."""
        items = self._with(gain, None) if part == "tracker" else self._with(None, gain)
        return cascade([item.state_space() for item in items if item.part == part])


def sections(design: Design) -> Sections:
    """The design's controller as continuous sections (see the module docstring), named as
    the design file names them (``discretization.sections``: ``design.section_names``)."""
    tracking = design.tracking
    items: list[Section] = [PiSection("pi", "tracker", tracking.kp, tracking.omega_i_rad_s)]
    for index, notch in enumerate(tracking.notches):
        items.append(
            NotchSection(f"notch{index}", "tracker", notch.omega_rad_s, notch.q_num, notch.q_den)
        )
    if tracking.lowpass_rad_s is not None:
        items.append(LowpassSection("lowpass", "tracker", tracking.lowpass_rad_s))
    items.append(NrcSection("nrc", "damping", design.k, design.omega_a_rad_s))
    if design.omega_l_rad_s is not None:
        items.append(LowpassSection("nrc_taming", "damping", design.omega_l_rad_s))
    out = Sections(tuple(items))
    assert out.names == design.section_names, (out.names, design.section_names)
    return out


# ---------------------------------------------------------------------------------------
# The discrete controller


@dataclass(frozen=True)
class DiscreteController:
    """C_t(z) and C_d(z) as cascades of discrete sections (products), at one sample time:
    the float discretized controller, or the quantized one (float coefficients equal to the
    codes: :func:`nrcgen.fixed.quantize.fixed_controller`)."""

    tracker: tuple[DiscreteSection, ...]
    damping: tuple[DiscreteSection, ...]
    sample_time_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "tracker", tuple(self.tracker))
        object.__setattr__(self, "damping", tuple(self.damping))
        for section in (*self.tracker, *self.damping):
            if not math.isclose(section.sample_time_s, self.sample_time_s, rel_tol=1e-12):
                raise ValueError(
                    f"section sample time {section.sample_time_s!r} s differs from the "
                    f"controller's {self.sample_time_s!r} s"
                )

    def response(self, omega_rad_s: npt.ArrayLike) -> tuple[Array, Array]:
        """(C_t, C_d) at z = e^{j w T}."""
        w = np.asarray(omega_rad_s, dtype=float)
        c_t = np.ones(w.shape, dtype=complex)
        c_d = np.ones(w.shape, dtype=complex)
        for section in self.tracker:
            c_t = c_t * section.frequency_response(w)
        for section in self.damping:
            c_d = c_d * section.frequency_response(w)
        return c_t, c_d

    def tracker_ss(self) -> LTI:
        """C_t(z) in state space (the sections in series)."""
        return section_cascade(self.tracker, self.sample_time_s)

    def damping_ss(self) -> LTI:
        """C_d(z) in state space (the sections in series)."""
        return section_cascade(self.damping, self.sample_time_s)


def section_system(section: DiscreteSection) -> LTI:
    """One discrete section as an LTI at its sample time."""
    return LTI.from_discrete_tf(section.b, section.a, section.sample_time_s)


def section_cascade(items: Sequence[DiscreteSection], sample_time_s: float) -> LTI:
    """The product of discrete sections (unity for none)."""
    return cascade([section_system(s) for s in items], sample_time_s)


@dataclass(frozen=True)
class DiscretizedSection:
    """A continuous section and its discrete unit part (num/den mapped; the gain apart)."""

    section: Section
    unit: DiscreteSection

    @property
    def name(self) -> str:
        return self.section.name

    @property
    def discrete(self) -> DiscreteSection:
        """gain x unit: the section's whole discrete transfer function."""
        gain = self.section.gain
        if gain == 1.0:
            return self.unit
        return replace(self.unit, b=tuple(gain * v for v in self.unit.b))


@dataclass(frozen=True)
class DiscreteDesign:
    """The design with every controller section discretized (the stage after validation)."""

    design: Design
    sections: Sections
    discretized: tuple[DiscretizedSection, ...]
    sample_time_s: float

    def section(self, name: str) -> DiscretizedSection:
        for item in self.discretized:
            if item.name == name:
                return item
        raise KeyError(name)

    @property
    def controller(self) -> DiscreteController:
        """C_t(z), C_d(z) with float coefficients: what the sampled analysis judges."""
        parts: dict[Part, list[DiscreteSection]] = {"tracker": [], "damping": []}
        for item in self.discretized:
            parts[item.section.part].append(item.discrete)
        return DiscreteController(
            tuple(parts["tracker"]), tuple(parts["damping"]), self.sample_time_s
        )


def discretize(design: Design, sample_time_s: float | None = None) -> DiscreteDesign:
    """Every section with its method and prewarp (``design.discretization``, or the
    section's override in ``discretization.sections``), at the design's sample time or at
    ``sample_time_s`` (the closed loop's finely sampled continuous reference)."""
    t = design.sample_time_s if sample_time_s is None else sample_time_s
    items = sections(design)
    discretized = []
    for section in items:
        method, prewarp = design.section_discretization(section.name)
        if sample_time_s is not None:
            method, prewarp = "tustin", None
        unit = discretize_section(section.num, section.den, t, method, prewarp)
        discretized.append(DiscretizedSection(section, unit))
    return DiscreteDesign(design, items, tuple(discretized), t)
