"""Continuous models of the plant and the controllers (paper Sec. I-A, III, IV).

Two views of each block:

* exact frequency responses (``*_response``), with the pure delay as e^{-j w tau}: these
  give margins, bandwidths and every Bode plot;
* state-space realisations (``*_ss``), with the delay as a Pade approximation of a stated
  order: these give poles, zeros and closed-loop stability.

Realisations are scaled so that every matrix entry is of the order of a frequency in
rad/s (modes as [[0, w], [-w, -2 zeta w]]), which keeps eigenvalues accurate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from math import factorial

import numpy as np
import scipy.linalg

from nrcgen.config import Design, Plant

Array = np.ndarray


@dataclass(frozen=True)
class StateSpace:
    """A SISO continuous system dx/dt = A x + B u, y = C x + D u (rad/s time base)."""

    a: Array
    b: Array
    c: Array
    d: float

    @staticmethod
    def gain(value: float) -> StateSpace:
        return StateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), float(value))

    @staticmethod
    def first_order_lowpass(omega_rad_s: float) -> StateSpace:
        """w/(s + w)."""
        return StateSpace(
            np.array([[-omega_rad_s]]), np.array([[omega_rad_s]]), np.array([[1.0]]), 0.0
        )

    @property
    def order(self) -> int:
        return self.a.shape[0]

    def response(self, s: Array) -> Array:
        """H(s) at the complex points ``s`` (one linear solve per point)."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        out = np.full(s.shape, self.d, dtype=complex)
        if self.order == 0:
            return out
        eye = np.eye(self.order)
        for index, point in enumerate(s):
            x = np.linalg.solve(point * eye - self.a, self.b[:, 0])
            out[index] += self.c[0] @ x
        return out

    def poles(self) -> Array:
        return scipy.linalg.eigvals(self.a) if self.order else np.zeros(0, dtype=complex)

    def zeros(self) -> Array:
        """Finite transmission zeros: generalised eigenvalues of the Rosenbrock pencil."""
        n = self.order
        if n == 0:
            return np.zeros(0, dtype=complex)
        pencil = np.block([[self.a, self.b], [self.c, np.array([[self.d]])]])
        mass = np.zeros((n + 1, n + 1))
        mass[:n, :n] = np.eye(n)
        values = scipy.linalg.eigvals(pencil, mass)
        finite = values[np.isfinite(values)]
        scale = max(1.0, float(np.max(np.abs(self.a))))
        return finite[np.abs(finite) < 1e8 * scale]

    def then(self, other: StateSpace) -> StateSpace:
        """Series connection: ``other`` after ``self`` (y = other(self(u)))."""
        n1, n2 = self.order, other.order
        a = np.block([[self.a, np.zeros((n1, n2))], [other.b @ self.c, other.a]])
        b = np.vstack([self.b, other.b * self.d])
        c = np.hstack([other.d * self.c, other.c])
        return StateSpace(a, b, c, other.d * self.d)

    def plus(self, other: StateSpace) -> StateSpace:
        """Parallel connection: y = self(u) + other(u)."""
        a = scipy.linalg.block_diag(self.a, other.a)
        b = np.vstack([self.b, other.b])
        c = np.hstack([self.c, other.c])
        return StateSpace(a, b, c, self.d + other.d)

    def scaled(self, factor: float) -> StateSpace:
        return replace(self, c=self.c * factor, d=self.d * factor)

    def feedback(self, other: StateSpace) -> StateSpace:
        """Negative feedback y = self(u - other(y)), i.e. self / (1 + self*other)."""
        e = 1.0 / (1.0 + self.d * other.d)
        a1, b1, c1, d1 = self.a, self.b, self.c, self.d
        a2, b2, c2, d2 = other.a, other.b, other.c, other.d
        a = np.block(
            [
                [a1 - e * d2 * (b1 @ c1), -e * (b1 @ c2)],
                [e * (b2 @ c1), a2 - e * d1 * (b2 @ c2)],
            ]
        )
        b = np.vstack([e * b1, e * d1 * b2])
        c = np.hstack([e * c1, -e * d1 * c2])
        return StateSpace(a, b, c, e * d1)


# ---------------------------------------------------------------------------------------
# Delay


def pade_coefficients(order: int) -> Array:
    """Coefficients c_k (ascending powers of x) of the [N/N] Pade denominator of e^{-x}.

    e^{-x} ~ P(-x)/P(x), P(x) = sum_k (2N-k)! N! / ((2N)! k! (N-k)!) x^k.
    """
    n = order
    return np.array(
        [
            factorial(2 * n - k)
            * factorial(n)
            / (factorial(2 * n) * factorial(k) * factorial(n - k))
            for k in range(n + 1)
        ]
    )


def pade_ss(delay_s: float, order: int) -> StateSpace:
    """State space of the [N/N] Pade approximation of e^{-s tau}.

    Controllable canonical form in the normalised variable x = s tau, then rescaled.
    """
    if delay_s == 0.0 or order == 0:
        return StateSpace.gain(1.0)
    coeffs = pade_coefficients(order)
    den = coeffs / coeffs[-1]  # monic in x
    num = coeffs * (-1.0) ** np.arange(order + 1) / coeffs[-1]  # P(-x), same leading scale
    d = num[-1]  # = (-1)^N
    rem = num[:-1] - d * den[:-1]  # strictly proper part numerator, ascending
    a = np.zeros((order, order))
    a[:-1, 1:] = np.eye(order - 1)
    a[-1, :] = -den[:-1]
    b = np.zeros((order, 1))
    b[-1, 0] = 1.0
    c = rem.reshape(1, order)
    return StateSpace(a / delay_s, b / delay_s, c, float(d))


def pade_phase_error_deg(delay_s: float, order: int, omega_rad_s: Array) -> Array:
    """Phase of the Pade approximation minus the exact -w tau (degrees)."""
    x = np.asarray(omega_rad_s) * delay_s
    poly = np.polynomial.polynomial.polyval(1j * x, pade_coefficients(order))
    approx = np.unwrap(-2.0 * np.angle(poly))
    return np.degrees(approx + x)


# ---------------------------------------------------------------------------------------
# Plant


def _mode_residues(plant: Plant) -> list[float]:
    total = sum(mode.weight for mode in plant.modes)
    return [plant.gain * mode.weight / total for mode in plant.modes]


def plant_response(plant: Plant, omega_rad_s: Array, pade_order: int | None = None) -> Array:
    """G(jw): modes x actuator x delay; exact delay unless ``pade_order`` is given."""
    w = np.asarray(omega_rad_s, dtype=float)
    s = 1j * w
    total = np.zeros(w.shape, dtype=complex)
    for mode, residue in zip(plant.modes, _mode_residues(plant), strict=True):
        wm = mode.omega_rad_s
        total += residue * wm**2 / (s**2 + 2.0 * mode.zeta * wm * s + wm**2)
    if plant.actuator_rad_s is not None:
        total *= plant.actuator_rad_s / (s + plant.actuator_rad_s)
    if plant.delay_s > 0.0:
        if pade_order is None:
            total *= np.exp(-s * plant.delay_s)
        else:
            total *= pade_ss(plant.delay_s, pade_order).response(s)
    return total


def mode_ss(omega_rad_s: float, zeta: float, residue: float) -> StateSpace:
    """residue * w^2/(s^2 + 2 zeta w s + w^2) with states (x, dx/dt / w)."""
    w = omega_rad_s
    return StateSpace(
        np.array([[0.0, w], [-w, -2.0 * zeta * w]]),
        np.array([[0.0], [w * residue]]),
        np.array([[1.0, 0.0]]),
        0.0,
    )


def plant_ss(plant: Plant, pade_order: int) -> StateSpace:
    """State space of G(s): actuator, then the parallel modes, then the Pade delay."""
    modes: StateSpace | None = None
    for mode, residue in zip(plant.modes, _mode_residues(plant), strict=True):
        block = mode_ss(mode.omega_rad_s, mode.zeta, residue)
        modes = block if modes is None else modes.plus(block)
    assert modes is not None
    system = modes
    if plant.actuator_rad_s is not None:
        system = StateSpace.first_order_lowpass(plant.actuator_rad_s).then(system)
    if plant.delay_s > 0.0:
        system = system.then(pade_ss(plant.delay_s, pade_order))
    return system


# ---------------------------------------------------------------------------------------
# Controllers


def nrc_response(design: Design, omega_rad_s: Array, k: float | None = None) -> Array:
    """C_d(jw) = k (jw - wa)/(jw + wa) [wl/(jw + wl)] (Sec. III, Eq. Eq_TamedNMPRC)."""
    s = 1j * np.asarray(omega_rad_s, dtype=float)
    gain = design.k if k is None else k
    wa = design.omega_a_rad_s
    out = gain * (s - wa) / (s + wa)
    if design.omega_l_rad_s is not None:
        out = out * design.omega_l_rad_s / (s + design.omega_l_rad_s)
    return out


def nrc_ss(design: Design, k: float | None = None) -> StateSpace:
    """The paper's realisation (A = -wa, B = 1, C = -2 wa k, D = k), with B scaled by wa."""
    gain = design.k if k is None else k
    wa = design.omega_a_rad_s
    nrc = StateSpace(np.array([[-wa]]), np.array([[wa]]), np.array([[-2.0 * gain]]), gain)
    if design.omega_l_rad_s is not None:
        nrc = nrc.then(StateSpace.first_order_lowpass(design.omega_l_rad_s))
    return nrc


def notch_response(omega_n_rad_s: float, q_num: float, q_den: float, s: Array) -> Array:
    x = s / omega_n_rad_s
    return (x**2 + x / q_num + 1.0) / (x**2 + x / q_den + 1.0)


def notch_ss(omega_n_rad_s: float, q_num: float, q_den: float) -> StateSpace:
    """N(s) = 1 + (1/q_num - 1/q_den) (s/wN) / ((s/wN)^2 + s/(q_den wN) + 1)."""
    w = omega_n_rad_s
    return StateSpace(
        np.array([[0.0, w], [-w, -w / q_den]]),
        np.array([[0.0], [w]]),
        np.array([[0.0, 1.0 / q_num - 1.0 / q_den]]),
        1.0,
    )


def tracker_response(design: Design, omega_rad_s: Array, kp: float | None = None) -> Array:
    """C_t(jw) = kp (1 + wi/jw) prod N_i(jw) wlp/(jw + wlp) (Eq. PI_Controller, Sec. V-D)."""
    tracking = design.tracking
    s = 1j * np.asarray(omega_rad_s, dtype=float)
    gain = tracking.kp if kp is None else kp
    out = gain * np.ones(s.shape, dtype=complex)
    if tracking.wi_hz > 0.0:
        out = out * (1.0 + tracking.omega_i_rad_s / s)
    for notch in tracking.notches:
        out = out * notch_response(notch.omega_rad_s, notch.q_num, notch.q_den, s)
    if tracking.lowpass_rad_s is not None:
        out = out * tracking.lowpass_rad_s / (s + tracking.lowpass_rad_s)
    return out


def tracker_ss(design: Design, kp: float | None = None) -> StateSpace:
    tracking = design.tracking
    gain = tracking.kp if kp is None else kp
    if tracking.wi_hz > 0.0:
        wi = tracking.omega_i_rad_s
        system = StateSpace(np.array([[0.0]]), np.array([[wi]]), np.array([[gain]]), gain)
    else:
        system = StateSpace.gain(gain)
    for notch in tracking.notches:
        system = system.then(notch_ss(notch.omega_rad_s, notch.q_num, notch.q_den))
    if tracking.lowpass_rad_s is not None:
        system = system.then(StateSpace.first_order_lowpass(tracking.lowpass_rad_s))
    return system


def hz(omega_rad_s: float) -> float:
    return omega_rad_s / (2.0 * math.pi)
