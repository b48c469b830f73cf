"""The one LTI type of nrcgen: a SISO state-space system with its sample time.

``LTI(a, b, c, d, dt)``: dx/dt = A x + B u (``dt`` None: continuous, rad/s time base) or
x[k+1] = A x[k] + B u[k] (``dt`` the sample time in s), y = C x + D u. Interconnections use
python-control's names (:meth:`series`, :meth:`parallel`, :meth:`feedback`) and refuse
systems of different sample times, naming both, as python-control does ("incompatible
timebases"). :meth:`to_control` / :meth:`from_control` convert at the API edge.

Our own type, not python-control's: importing python-control costs 1-2 s of every
command, and the exact-delay responses of the analyses (:mod:`nrcgen.lti.plant`) are not
state-space systems. The interconnection formulas are the textbook ones, in an order that
keeps the realisations' scaling (every entry of the order of a frequency in rad/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import scipy.linalg

from nrcgen.errors import NrcgenError

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

Array = np.ndarray


class TimebaseError(NrcgenError, ValueError):
    """Two systems of different sample times were combined."""


def hz(omega_rad_s: float) -> float:
    """rad/s -> Hz."""
    return omega_rad_s / (2.0 * math.pi)


def _timebase(dt: float | None) -> str:
    return "continuous" if dt is None else f"sampled at {dt!r} s"


@dataclass(frozen=True, eq=False)
class LTI:
    """A SISO LTI system in state space; ``dt`` None is continuous, else the sample time."""

    a: Array
    b: Array
    c: Array
    d: float
    dt: float | None = None

    def __post_init__(self) -> None:
        if self.dt is not None and not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be None (continuous) or a sample time > 0, not {self.dt!r}")
        n = self.a.shape[0]
        if self.a.shape != (n, n) or self.b.shape != (n, 1) or self.c.shape != (1, n):
            raise ValueError(
                f"inconsistent shapes: a {self.a.shape}, b {self.b.shape}, c {self.c.shape}"
            )

    # Construction ------------------------------------------------------------------------
    @staticmethod
    def gain(value: float, dt: float | None = None) -> LTI:
        return LTI(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), float(value), dt)

    @staticmethod
    def first_order_lowpass(omega_rad_s: float) -> LTI:
        """w/(s + w), continuous."""
        return LTI(np.array([[-omega_rad_s]]), np.array([[omega_rad_s]]), np.array([[1.0]]), 0.0)

    @staticmethod
    def from_discrete_tf(b: Sequence[float], a: Sequence[float], dt: float) -> LTI:
        """B(z^-1)/A(z^-1) (a[0] = 1) in transposed direct form II (observable canonical):
        x_i[k+1] = -a_{i+1} y[k] + x_{i+1}[k] + b_{i+1} u[k], y = x_1 + b_0 u, so a pole
        at z = 1 (a PI) stays exactly 1."""
        order = max(len(b), len(a)) - 1
        num = np.zeros(order + 1)
        den = np.zeros(order + 1)
        num[: len(b)] = b
        den[: len(a)] = a
        if order == 0:
            return LTI.gain(float(num[0]), dt)
        mat = np.zeros((order, order))
        mat[:, 0] = -den[1:]
        mat[:-1, 1:] = np.eye(order - 1)
        inp = (num[1:] - den[1:] * num[0]).reshape(order, 1)
        out = np.zeros((1, order))
        out[0, 0] = 1.0
        return LTI(mat, inp, out, float(num[0]), dt)

    # Properties --------------------------------------------------------------------------
    @property
    def order(self) -> int:
        return int(self.a.shape[0])

    @property
    def is_discrete(self) -> bool:
        return self.dt is not None

    def _same_timebase(self, other: LTI, what: str) -> None:
        if self.dt != other.dt:
            raise TimebaseError(
                f"{what}: incompatible timebases ({_timebase(self.dt)} and {_timebase(other.dt)})"
            )

    # Interconnections (python-control's names) ------------------------------------------
    def series(self, other: LTI) -> LTI:
        """``other`` after ``self``: y = other(self(u)) (python-control ``series(self, other)``)."""
        self._same_timebase(other, "series")
        n1, n2 = self.order, other.order
        a = np.block([[self.a, np.zeros((n1, n2))], [other.b @ self.c, other.a]])
        b = np.vstack([self.b, other.b * self.d])
        c = np.hstack([other.d * self.c, other.c])
        return LTI(a, b, c, other.d * self.d, self.dt)

    def parallel(self, other: LTI) -> LTI:
        """y = self(u) + other(u)."""
        self._same_timebase(other, "parallel")
        a = scipy.linalg.block_diag(self.a, other.a)
        b = np.vstack([self.b, other.b])
        c = np.hstack([self.c, other.c])
        return LTI(a, b, c, self.d + other.d, self.dt)

    def feedback(self, other: LTI) -> LTI:
        """Negative feedback y = self(u - other(y)), i.e. self / (1 + self other)."""
        self._same_timebase(other, "feedback")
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
        return LTI(a, b, c, e * d1, self.dt)

    def scaled(self, factor: float) -> LTI:
        """factor x self (the output scaled)."""
        return LTI(self.a, self.b, self.c * factor, self.d * factor, self.dt)

    # Poles, zeros, gains -----------------------------------------------------------------
    def poles(self) -> Array:
        """s-plane (continuous) or z-plane (sampled) poles: the eigenvalues of A."""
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

    def dcgain(self) -> float:
        """H(0) (continuous) or H(1) (sampled); inf for a pole there."""
        point = 0.0 if self.dt is None else 1.0
        if self.order == 0:
            return self.d
        matrix = point * np.eye(self.order) - self.a
        try:
            x = np.linalg.solve(matrix, self.b[:, 0])
        except np.linalg.LinAlgError:
            return math.inf
        return float(self.c[0] @ x + self.d)

    # Frequency response ------------------------------------------------------------------
    def response_fn(self) -> Callable[[npt.ArrayLike], Array]:
        """An evaluator of H at s = jw (continuous) or z = e^{jwT} (sampled), w in rad/s."""
        if self.dt is None:
            return self._continuous_response
        return _ZResponse(self.a, self.b, self.c, self.d, self.dt)

    def response(self, omega_rad_s: npt.ArrayLike) -> Array:
        """H at the angular frequencies ``omega_rad_s`` (s = jw, or z = e^{jwT})."""
        return self.response_fn()(omega_rad_s)

    def at(self, points: npt.ArrayLike) -> Array:
        """H at complex points of its own plane (s, or z), one linear solve per point."""
        p = np.atleast_1d(np.asarray(points, dtype=complex))
        out = np.full(p.shape, self.d, dtype=complex)
        if self.order == 0:
            return out
        eye = np.eye(self.order)
        for index, point in enumerate(p):
            x = np.linalg.solve(point * eye - self.a, self.b[:, 0])
            out[index] += self.c[0] @ x
        return out

    def _continuous_response(self, omega_rad_s: npt.ArrayLike) -> Array:
        return self.at(1j * np.asarray(omega_rad_s, dtype=float))

    # python-control ----------------------------------------------------------------------
    def to_control(self) -> Any:
        """This system as a ``control.StateSpace`` (dt 0: continuous), python-control loaded
        here, not at nrcgen's import."""
        import control

        return control.ss(self.a, self.b, self.c, [[self.d]], 0 if self.dt is None else self.dt)

    @staticmethod
    def from_control(system: Any) -> LTI:
        """A SISO ``control.StateSpace`` or ``TransferFunction`` as an LTI (dt 0 or None:
        continuous; ``True``, an unspecified sample time, is refused)."""
        import control

        if not isinstance(system, control.LTI):
            raise TypeError(f"expected a python-control system, not {type(system).__name__}")
        if system.ninputs != 1 or system.noutputs != 1:
            raise ValueError(f"nrcgen's systems are SISO, not {system.noutputs}x{system.ninputs}")
        dt = system.dt
        if dt is True:
            raise ValueError("a discrete system needs its sample time (dt=True is unspecified)")
        ss = control.ss(system)
        return LTI(
            np.asarray(ss.A, dtype=float).reshape(ss.nstates, ss.nstates),
            np.asarray(ss.B, dtype=float).reshape(ss.nstates, 1),
            np.asarray(ss.C, dtype=float).reshape(1, ss.nstates),
            float(np.asarray(ss.D, dtype=float).reshape(())),
            None if not dt else float(dt),
        )


def cascade(systems: Sequence[LTI], dt: float | None = None) -> LTI:
    """The product of the systems in order (the first acts first); unity for none."""
    total = LTI.gain(1.0, dt)
    for system in systems:
        total = total.series(system)
    return total


class _ZResponse:
    """c (zI - A)^{-1} b + d at z = e^{j w T}, from one complex Schur form A = Q R Q^H.

    Each evaluation is a triangular back-substitution vectorised over the frequencies
    (one BLAS product per state): exact for any A, Jordan blocks included (the delay
    shift register is nilpotent, so A is not diagonalisable).
    """

    def __init__(self, a: Array, b: Array, c: Array, d: float, sample_time_s: float) -> None:
        self.sample_time_s = float(sample_time_s)
        self.d = float(d)
        self.order = a.shape[0]
        if self.order:
            r, q = scipy.linalg.schur(np.asarray(a, dtype=float), output="complex")
            self.r = r
            self.diag = np.diag(r).copy()
            self.b = q.conj().T @ np.asarray(b, dtype=float)[:, 0]
            self.c = np.asarray(c, dtype=float)[0] @ q

    def __call__(self, omega_rad_s: npt.ArrayLike) -> Array:
        w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        out = np.full(w.shape, self.d, dtype=complex)
        if self.order == 0:
            return out
        z = np.exp(1j * w.ravel() * self.sample_time_s)
        n = self.order
        x = np.zeros((n, z.size), dtype=complex)
        # (z - r_ii) x_i - sum_{j > i} r_ij x_j = b_i, from the last row up
        for i in range(n - 1, -1, -1):
            x[i] = (self.b[i] + self.r[i, i + 1 :] @ x[i + 1 :]) / (z - self.diag[i])
        return out + (self.c @ x).reshape(w.shape)
