"""The plant: its exact frequency response, its state space, and its exact ZOH sampling.

* :func:`plant_response`: G(jw) = g [sum w_m modes] wact/(s + wact) e^{-s tau} (Sec. I-A),
  the delay exact (or a Pade approximation of a stated order);
* :func:`plant_ss`: the same as a continuous :class:`~nrcgen.lti.system.LTI`, the delay
  as an [N/N] Pade approximation (poles, zeros, closed-loop stability);
* :func:`sampled_plant`: the plant discretized exactly for a zero-order-hold command at
  T, the delay as whole samples plus a fraction (the sampled analyses, the closed loop).

Realisations are scaled so that every matrix entry is of the order of a frequency in
rad/s (modes as [[0, w], [-w, -2 zeta w]]), which keeps eigenvalues accurate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from math import factorial

import numpy as np
import scipy.linalg

from nrcgen.design.schema import Design, Plant
from nrcgen.lti.measured import measured_response, sampled_measured_correction
from nrcgen.lti.system import LTI

Array = np.ndarray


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


def pade_ss(delay_s: float, order: int) -> LTI:
    """State space of the [N/N] Pade approximation of e^{-s tau}.

    Controllable canonical form in the normalised variable x = s tau, then rescaled.
    """
    if delay_s == 0.0 or order == 0:
        return LTI.gain(1.0)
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
    return LTI(a / delay_s, b / delay_s, c, float(d))


def pade_phase_error_deg(delay_s: float, order: int, omega_rad_s: Array) -> Array:
    """Phase of the Pade approximation minus the exact -w tau (degrees)."""
    x = np.asarray(omega_rad_s) * delay_s
    poly = np.polynomial.polynomial.polyval(1j * x, pade_coefficients(order))
    approx = np.unwrap(-2.0 * np.angle(poly))
    return np.degrees(approx + x)


def plant_response(plant: Plant, omega_rad_s: Array, pade_order: int | None = None) -> Array:
    """G(jw): modes x actuator (:meth:`Plant.modal_response`) x delay; exact delay unless
    ``pade_order`` is given. A measured plant's is its data's
    (:func:`nrcgen.lti.measured.measured_response`, the delay measured)."""
    w = np.asarray(omega_rad_s, dtype=float)
    if plant.frf is not None:
        return measured_response(plant.frf.points, w, plant.frf.added_delay_s)
    total = plant.modal_response(w)
    if plant.delay_s > 0.0:
        s = 1j * w
        if pade_order is None:
            total *= np.exp(-s * plant.delay_s)
        else:
            total *= pade_ss(plant.delay_s, pade_order).at(s)
    return total


def mode_ss(omega_rad_s: float, zeta: float, residue: float) -> LTI:
    """residue * w^2/(s^2 + 2 zeta w s + w^2) with states (x, dx/dt / w)."""
    w = omega_rad_s
    return LTI(
        np.array([[0.0, w], [-w, -2.0 * zeta * w]]),
        np.array([[0.0], [w * residue]]),
        np.array([[1.0, 0.0]]),
        0.0,
    )


def plant_ss(plant: Plant, pade_order: int) -> LTI:
    """State space of G(s): actuator, then the parallel modes, then the Pade delay."""
    modes: LTI | None = None
    for mode, residue in zip(plant.modes, plant.residues(), strict=True):
        block = mode_ss(mode.omega_rad_s, mode.zeta, residue)
        modes = block if modes is None else modes.parallel(block)
    assert modes is not None
    system = modes
    if plant.actuator_rad_s is not None:
        system = LTI.first_order_lowpass(plant.actuator_rad_s).series(system)
    if plant.delay_s > 0.0:
        system = system.series(pade_ss(plant.delay_s, pade_order))
    return system


@dataclass(frozen=True)
class SampledPlant:
    """x[k+1] = phi x[k] + gamma_u u[k], y[k] = c x[k] (past inputs in the state)."""

    phi: np.ndarray
    gamma_u: np.ndarray
    c: np.ndarray
    sample_time_s: float

    def system(self) -> LTI:
        """The sampled plant as an LTI at its sample time."""
        return LTI(self.phi, self.gamma_u, self.c, 0.0, self.sample_time_s)


def sampled_plant_response(design: Design) -> Callable[[Array], Array]:
    """The ZOH plant's response at z = e^{jwT}: the sampled model's, and for a measured
    plant the model's with the data's correction on every alias the data covers
    (:func:`nrcgen.lti.measured.sampled_measured_correction`)."""
    frf = design.plant.frf
    if frf is None:
        return sampled_plant(design).system().response_fn()
    model = design.plant.model  # its delay: with the added one
    exact = sampled_plant(design.on_model).system().response_fn()
    t = design.sample_time_s

    def response(w: Array) -> Array:
        correction = sampled_measured_correction(
            frf.points, lambda x: plant_response(model, x), t, w, frf.added_delay_s
        )
        return exact(w) + correction

    return response


def _zoh_integrals(a: np.ndarray, b: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A t}, int_0^t e^{A s} ds B) from one block matrix exponential."""
    n = a.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n:] = a * t, b * t
    expm = scipy.linalg.expm(block)
    return expm[:n, :n], expm[:n, n:]


def sampled_plant(design: Design) -> SampledPlant:
    """The plant discretized exactly for a ZOH command at T, the delay tau = d T + tau_f.

    x[k+1] = Phi x[k] + Gamma_0 u[k-d] + Gamma_1 u[k-d-1] with
    Gamma_0 = int_0^{T - tau_f} e^{A s} ds B,
    Gamma_1 = e^{A (T - tau_f)} int_0^{tau_f} e^{A s} ds B;
    the d + 1 past inputs are states.
    """
    plant = design.plant.model_copy(update={"delay_s": 0.0})
    cont = plant_ss(plant, 0)
    t = design.sample_time_s
    whole = math.floor(design.plant.delay_s / t + 1e-12)
    frac = design.plant.delay_s - whole * t
    phi, _ = _zoh_integrals(cont.a, cont.b, t)
    e_late, gamma0 = _zoh_integrals(cont.a, cont.b, t - frac)
    _, head = _zoh_integrals(cont.a, cont.b, frac)
    gamma1 = e_late @ head
    n = cont.order
    taps = whole + 1  # u[k-1] .. u[k-d-1]
    size = n + taps
    big_phi = np.zeros((size, size))
    big_gamma = np.zeros((size, 1))
    big_phi[:n, :n] = phi
    # input history: states n .. n+taps-1 hold u[k-1] .. u[k-taps]
    if whole == 0:
        big_gamma[:n] = gamma0
        big_phi[:n, n] = gamma1[:, 0]
    else:
        big_phi[:n, n + whole - 1] = gamma0[:, 0]
        big_phi[:n, n + whole] = gamma1[:, 0]
    big_gamma[n, 0] = 1.0
    for i in range(1, taps):
        big_phi[n + i, n + i - 1] = 1.0
    c = np.hstack([cont.c, np.zeros((1, taps))])
    return SampledPlant(big_phi, big_gamma, c, t)


def inner_loop_poles_z(
    plant: SampledPlant, b: tuple[float, ...], a: tuple[float, ...]
) -> np.ndarray:
    """z-plane poles of the sampled inner loop u = d - C_d(z) y, C_d = b/a (first order)."""
    b0, b1 = b
    a1 = a[1]
    # controller: xc[k+1] = -a1 xc + (b1 - a1 b0) y;  v = xc + b0 y;  u = -v
    ac, bc = -a1, b1 - a1 * b0
    n = plant.phi.shape[0]
    closed = np.zeros((n + 1, n + 1))
    closed[:n, :n] = plant.phi - b0 * (plant.gamma_u @ plant.c)
    closed[:n, n] = -plant.gamma_u[:, 0]
    closed[n, :n] = bc * plant.c[0]
    closed[n, n] = ac
    return scipy.linalg.eigvals(closed)
