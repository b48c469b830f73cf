"""Continuous controller section -> discrete coefficients (Tustin, ZOH, matched pole-zero).

Pure functions only: one rational section ``H(s) = num_s(s) / den_s(s)`` (coefficients in
descending powers of ``s``, angular frequencies in rad/s, times in s) becomes a
:class:`DiscreteSection` with coefficients in ascending powers of ``z^-1``,
``H(z) = (b[0] + b[1] z^-1 + ...) / (a[0] + a[1] z^-1 + ...)`` and ``a[0] == 1``.
Every method returns ``len(b) == len(a) == deg(den_s) + 1`` so that a section maps onto one
fixed-size difference equation.

Conventions (shared by the rest of nrcgen):

* ``tustin``: ``s = c (1 - z^-1) / (1 + z^-1)`` with ``c = 2/T``, or with a prewarp frequency
  ``w_p``: ``c = w_p / tan(w_p T / 2)`` so that ``H_d(e^{j w_p T}) == H_c(j w_p)`` exactly.
* ``zoh``: step-invariant equivalent ``H_d(z) = (1 - z^-1) Z{H_c(s)/s}``.  Its poles are set to
  ``exp(p T)`` from the continuous poles, so a pole at ``s = 0`` becomes exactly ``z = 1``
  (a PI controller gives ``a == (1.0, -1.0)``); the numerator follows from the Markov
  parameters of the exact state-space discretisation.
* ``matched``: MATLAB ``c2d(..., 'matched')`` convention.  Finite poles and zeros map by
  ``z = exp(s T)`` (a right-half-plane zero ``s = +w_a`` goes to ``z = exp(w_a T) > 1``).  Of
  the ``r = deg den - deg num`` zeros at ``s = inf``, ``r - 1`` go to ``z = -1`` and one stays
  at ``z = inf`` (a one-sample delay), so a strictly proper section stays strictly proper with
  discrete relative degree 1; a biproper section (``r = 0``) gets no extra zeros.  The gain
  is matched at low frequency: with ``q`` = (zeros at ``s = 0``) - (poles at ``s = 0``),
  ``lim_{s->0} s^-q H_c(s) == lim_{z->1} ((z - 1)/T)^-q H_d(z)``, which is the DC gain match
  ``H_d(1) == H_c(0)`` when ``q == 0`` and the match of the integrator (or differentiator)
  asymptote otherwise (e.g. ``c2d(tf(11, [1 1 0]), 0.1, 'matched')`` gives
  ``0.052339 (z + 1) / ((z - 1)(z - 0.9048))`` in MATLAB and here).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
import numpy.typing as npt
import scipy.linalg

from nrcgen.errors import DesignError

Method = Literal["tustin", "zoh", "matched"]

_METHODS: tuple[str, ...] = get_args(Method)

PolyLike = Sequence[float] | npt.NDArray[np.float64]


@dataclass(frozen=True)
class DiscreteSection:
    """One discrete section ``H(z) = B(z^-1) / A(z^-1)``, coefficients in powers of ``z^-1``.

    ``a[0] == 1.0``.  ``method`` and ``prewarp_rad_s`` record how the section was obtained
    (``prewarp_rad_s`` is None unless a prewarped Tustin transform made it).
    """

    b: tuple[float, ...]
    a: tuple[float, ...]
    sample_time_s: float
    method: str
    prewarp_rad_s: float | None = None

    def __post_init__(self) -> None:
        """Store the coefficients as tuples of float and reject malformed sections."""
        b = tuple(float(v) for v in self.b)
        a = tuple(float(v) for v in self.a)
        if not b or not a:
            raise DesignError("a discrete section needs non-empty b and a")
        if not all(math.isfinite(v) for v in (*b, *a)):
            raise DesignError(f"discrete coefficients must be finite, got b={b}, a={a}")
        if a[0] != 1.0:
            raise DesignError(f"discrete section must be normalised to a[0] == 1, got {a[0]!r}")
        if not (math.isfinite(self.sample_time_s) and self.sample_time_s > 0.0):
            raise DesignError(f"sample time must be finite and > 0, got {self.sample_time_s!r}")
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "sample_time_s", float(self.sample_time_s))

    def frequency_response(self, omega_rad_s: npt.ArrayLike) -> npt.NDArray[np.complex128]:
        """Complex response ``H(e^{j w T})`` at the angular frequencies ``omega_rad_s``."""
        w = np.asarray(omega_rad_s, dtype=np.float64)
        zinv = np.exp(-1j * w * self.sample_time_s)
        num = np.polynomial.polynomial.polyval(zinv, np.asarray(self.b))
        den = np.polynomial.polynomial.polyval(zinv, np.asarray(self.a))
        return np.asarray(num / den, dtype=np.complex128)

    def dc_gain(self) -> float:
        """``H(z = 1)``, i.e. ``sum(b) / sum(a)``.

        Common factors ``(1 - z^-1)`` are divided out first while both coefficient sums are
        exactly zero.  A remaining pole at ``z = 1`` (coefficient sum of ``a`` exactly zero,
        as for an integrator) gives ``math.inf`` with the sign of the numerator's sum instead
        of raising.  A pole at ``z = 1`` that is only approximately represented (rounding in a
        higher-order section) gives a large finite value.
        """
        b = np.asarray(self.b, dtype=np.float64)
        a = np.asarray(self.a, dtype=np.float64)
        sb, sa = math.fsum(b), math.fsum(a)
        while sb == 0.0 and sa == 0.0 and b.size > 1 and a.size > 1:
            # B(x) = (1 - x) Q(x)  <=>  Q = cumsum(B) without its last (zero) entry.
            b, a = np.cumsum(b)[:-1], np.cumsum(a)[:-1]
            sb, sa = math.fsum(b), math.fsum(a)
        if sa == 0.0:
            return math.nan if sb == 0.0 else math.copysign(math.inf, sb)
        return sb / sa

    def poles(self) -> npt.NDArray[np.complex128]:
        """z-plane poles (roots of ``A``, after padding ``b`` and ``a`` to one length)."""
        _, a = _padded(self.b, self.a)
        return np.asarray(np.roots(a), dtype=np.complex128)

    def zeros(self) -> npt.NDArray[np.complex128]:
        """z-plane zeros (finite roots of ``B``; zeros at ``z = inf`` are not listed)."""
        b, _ = _padded(self.b, self.a)
        if not np.any(b):
            return np.zeros(0, dtype=np.complex128)
        return np.asarray(np.roots(b), dtype=np.complex128)


def _padded(
    b: Sequence[float], a: Sequence[float]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Pad both z^-1 polynomials with trailing zeros to one length (= polynomials in z)."""
    n = max(len(b), len(a))
    bp = np.zeros(n)
    ap = np.zeros(n)
    bp[: len(b)] = b
    ap[: len(a)] = a
    return bp, ap


def _as_poly(coefficients: PolyLike, name: str) -> npt.NDArray[np.float64]:
    """Validate one s-polynomial (descending powers) and strip its leading zeros."""
    raw = np.asarray(coefficients)
    if np.iscomplexobj(raw):
        raise DesignError(f"{name} must have real coefficients")
    try:
        poly = np.atleast_1d(raw.astype(np.float64))
    except (TypeError, ValueError) as exc:
        raise DesignError(f"{name} must be a sequence of real numbers") from exc
    if poly.ndim != 1 or poly.size == 0:
        raise DesignError(f"{name} must be a non-empty 1-D coefficient sequence")
    if not np.all(np.isfinite(poly)):
        raise DesignError(f"{name} has non-finite coefficients: {poly.tolist()}")
    nonzero = np.flatnonzero(poly)
    if nonzero.size == 0:
        raise DesignError(f"{name} is identically zero")
    return np.asarray(poly[nonzero[0] :], dtype=np.float64)


def _section_polys(
    num_s: PolyLike, den_s: PolyLike
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Validated, leading-zero-stripped numerator and denominator of a proper section."""
    num = _as_poly(num_s, "num_s")
    den = _as_poly(den_s, "den_s")
    if num.size > den.size:
        raise DesignError(
            f"improper section: numerator degree {num.size - 1} > denominator degree {den.size - 1}"
        )
    return num, den


def _check_sample_time(sample_time_s: float) -> float:
    """Reject a sample time that is not finite and positive."""
    t = float(sample_time_s)
    if not (math.isfinite(t) and t > 0.0):
        raise DesignError(f"sample time must be finite and > 0, got {sample_time_s!r}")
    return t


def _tustin_constant(sample_time_s: float, prewarp_rad_s: float | None) -> float:
    """``c`` of ``s = c (z - 1)/(z + 1)``: ``2/T``, or ``w_p / tan(w_p T/2)`` when prewarped."""
    t = _check_sample_time(sample_time_s)
    if prewarp_rad_s is None:
        return 2.0 / t
    wp = float(prewarp_rad_s)
    if not math.isfinite(wp) or wp <= 0.0:
        raise DesignError(f"prewarp frequency must be finite and > 0 rad/s, got {prewarp_rad_s!r}")
    half = wp * t / 2.0
    if half >= math.pi / 2.0:
        raise DesignError(
            f"prewarp frequency {wp!r} rad/s is at or above the Nyquist frequency "
            f"{math.pi / t!r} rad/s"
        )
    return wp / math.tan(half)


def _tustin(
    num: npt.NDArray[np.float64], den: npt.NDArray[np.float64], c: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Substitute ``s = c (1 - x)/(1 + x)``, ``x = z^-1``, and clear ``(1 + x)^m``.

    ``sum_k p_k s^k`` becomes ``sum_k p_k c^(k-m) (1 - x)^k (1 + x)^(m-k)`` (common factor
    ``c^m`` dropped), ascending in ``x``.
    """
    m = den.size - 1
    P = np.polynomial.polynomial

    def substitute(desc: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        out = np.zeros(m + 1)
        deg = desc.size - 1
        for i, coeff in enumerate(desc):
            k = deg - i
            if coeff == 0.0:
                continue
            term = P.polymul(P.polypow([1.0, -1.0], k), P.polypow([1.0, 1.0], m - k))
            out[: term.size] += coeff * c ** (k - m) * term
        return out

    return substitute(num), substitute(den)


def _zoh(
    num: npt.NDArray[np.float64], den: npt.NDArray[np.float64], t: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Step-invariant equivalent; poles ``exp(p T)`` exactly, numerator from Markov parameters.

    With ``A(x) = prod(1 - exp(p_i T) x)`` (the characteristic polynomial of ``Ad``) and the
    Markov parameters ``h_0 = D``, ``h_k = C Ad^(k-1) Bd``, the numerator is the first
    ``n + 1`` coefficients of ``A(x) h(x)`` (Cayley-Hamilton makes the rest vanish).
    """
    n = den.size - 1
    if n == 0:
        return np.array([num[0] / den[0]]), np.array([1.0])
    a = _real_poly_from_roots(np.exp(np.roots(den) * t))
    # Controllable canonical realisation (scipy's tf2ss form, built here so that a tiny
    # leading numerator coefficient does not trip scipy's BadCoefficients warning).
    d = den / den[0]
    nb = np.zeros(n + 1)
    nb[n + 1 - num.size :] = num / den[0]
    A = np.zeros((n, n))
    A[0, :] = -d[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = (nb[1:] - nb[0] * d[1:]).reshape(1, n)
    D = nb[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n] = A * t
    block[:n, n:] = B * t
    phi = scipy.linalg.expm(block)
    ad, bd = phi[:n, :n], phi[:n, n:]
    h = np.empty(n + 1)
    h[0] = float(D)
    x = bd
    for k in range(1, n + 1):
        h[k] = float((C @ x)[0, 0])
        x = ad @ x
    b = np.array([np.dot(a[: j + 1], h[j::-1]) for j in range(n + 1)])
    return b, a


def _real_poly_from_roots(roots: npt.NDArray[np.complex128]) -> npt.NDArray[np.float64]:
    """``prod(1 - r x)`` ascending in ``x`` (= ``np.poly(roots)``) for conjugate-closed roots."""
    coeffs = np.atleast_1d(np.poly(roots))
    if np.iscomplexobj(coeffs):
        scale = max(1.0, float(np.max(np.abs(coeffs))))
        if np.max(np.abs(coeffs.imag)) > 1e-9 * scale:
            raise DesignError("pole/zero set is not closed under complex conjugation")
        coeffs = coeffs.real
    return np.asarray(coeffs, dtype=np.float64)


def _trailing_zeros(desc: npt.NDArray[np.float64]) -> int:
    """Number of exact roots at ``s = 0`` (trailing zero coefficients)."""
    return int(desc.size - 1 - np.flatnonzero(desc)[-1])


def _matched(
    num: npt.NDArray[np.float64], den: npt.NDArray[np.float64], t: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Matched pole-zero mapping with MATLAB's zeros-at-infinity and gain conventions."""
    qn, qd = _trailing_zeros(num), _trailing_zeros(den)
    num_r = num[: num.size - qn]
    den_r = den[: den.size - qd]
    zeros_s = np.roots(num_r) if num_r.size > 1 else np.zeros(0)
    poles_s = np.roots(den_r) if den_r.size > 1 else np.zeros(0)
    for kind, roots in (("zero", zeros_s), ("pole", poles_s)):
        aliased = np.abs(np.imag(roots)) * t >= math.pi
        if np.any(aliased):
            raise DesignError(
                f"matched mapping is ambiguous: a {kind} at {roots[aliased][0]!r} lies at or "
                f"beyond the Nyquist frequency {math.pi / t!r} rad/s"
            )
    zeros_z = np.exp(zeros_s * t)
    poles_z = np.exp(poles_s * t)
    r = (den.size - 1) - (num.size - 1)
    at_minus_one = max(r - 1, 0)
    delay = min(r, 1)

    # Values at z = 1 of the factors that are neither (1 - z^-1) nor the delay.
    p1 = complex(np.prod(1.0 - zeros_z)) * 2.0**at_minus_one
    q1 = complex(np.prod(1.0 - poles_z))
    if p1 == 0.0 or q1 == 0.0:
        raise DesignError("matched mapping puts a non-zero pole or zero onto z = 1")
    g0 = num_r[-1] / den_r[-1]
    q = qn - qd
    gain = g0 * t ** (-q) * (q1 / p1).real

    b = _real_poly_from_roots(np.concatenate([zeros_z, np.ones(qn), -np.ones(at_minus_one)]))
    b = np.concatenate([np.zeros(delay), gain * b])
    a = _real_poly_from_roots(np.concatenate([poles_z, np.ones(qd)]))
    return b, a


def discretize_section(
    num_s: PolyLike,
    den_s: PolyLike,
    sample_time_s: float,
    method: Method,
    prewarp_rad_s: float | None = None,
) -> DiscreteSection:
    """Discretise the proper section ``num_s(s)/den_s(s)`` (descending powers of ``s``).

    Any order is accepted (``deg num <= deg den``).  ``prewarp_rad_s`` is only valid with
    ``method="tustin"`` and must lie in ``(0, pi/T)``.  Raises :class:`DesignError` (a
    ``ValueError``) on bad arguments.
    """
    if method not in _METHODS:
        raise DesignError(f"unknown discretisation method {method!r}; use one of {_METHODS}")
    if prewarp_rad_s is not None and method != "tustin":
        raise DesignError(f"prewarping only applies to tustin, not to {method!r}")
    num, den = _section_polys(num_s, den_s)
    t = _check_sample_time(sample_time_s)
    if method == "tustin":
        b, a = _tustin(num, den, _tustin_constant(t, prewarp_rad_s))
    elif method == "zoh":
        b, a = _zoh(num, den, t)
    else:
        b, a = _matched(num, den, t)
    a0 = a[0]
    if a0 == 0.0 or not math.isfinite(a0):
        raise DesignError(
            f"{method} places a pole at z = infinity (continuous pole at s = 2/T or similar)"
        )
    pw = None if prewarp_rad_s is None else float(prewarp_rad_s)
    return DiscreteSection(
        b=tuple((b / a0).tolist()),
        a=(1.0, *(a[1:] / a0).tolist()),
        sample_time_s=t,
        method=method,
        prewarp_rad_s=pw,
    )


def nrc_allpass_alpha(
    omega_a_rad_s: float, sample_time_s: float, prewarp_rad_s: float | None = None
) -> float:
    """``alpha`` of Tustin's image of the NRC all-pass ``k (s - w_a)/(s + w_a)``.

    Substituting ``s = c (1 - z^-1)/(1 + z^-1)`` and dividing by ``c + w_a`` gives
    ``C_d(z) = k (alpha - z^-1)/(1 - alpha z^-1)`` with ``alpha = (c - w_a)/(c + w_a)``,
    ``c = 2/T`` (or ``w_p / tan(w_p T/2)`` when prewarped); the pole is at ``z = alpha``.
    """
    wa = float(omega_a_rad_s)
    if not math.isfinite(wa) or wa <= 0.0:
        raise DesignError(f"omega_a must be finite and > 0 rad/s, got {omega_a_rad_s!r}")
    c = _tustin_constant(sample_time_s, prewarp_rad_s)
    return (c - wa) / (c + wa)


def warped_corner_rad_s(
    omega_rad_s: float, sample_time_s: float, prewarp_rad_s: float | None = None
) -> float:
    """Discrete frequency at which Tustin places a continuous corner ``omega_rad_s``.

    ``s = j w`` maps to ``z = e^{j w_d T}`` with ``w = c tan(w_d T/2)``, so
    ``w_d = (2/T) atan(w / c)``: ``(2/T) atan(w T/2)`` plain, and
    ``tan(w_d T/2) = w tan(w_p T/2)/w_p`` when prewarped at ``w_p`` (``w_d(w_p) == w_p``).
    """
    w = float(omega_rad_s)
    if not math.isfinite(w):
        raise DesignError(f"corner frequency must be finite, got {omega_rad_s!r}")
    t = _check_sample_time(sample_time_s)
    c = _tustin_constant(t, prewarp_rad_s)
    return (2.0 / t) * math.atan(w / c)


def _continuous_response(
    num: npt.NDArray[np.float64], den: npt.NDArray[np.float64], omega: npt.NDArray[np.float64]
) -> npt.NDArray[np.complex128]:
    """``H_c(j w)`` of descending-power coefficient arrays."""
    s = 1j * omega
    return np.asarray(np.polyval(num, s) / np.polyval(den, s), dtype=np.complex128)


def _wrap_deg(phase_deg: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Wrap degrees into ``(-180, 180]``."""
    return np.asarray(180.0 - np.mod(180.0 - phase_deg, 360.0), dtype=np.float64)


def phase_error_deg(
    section: DiscreteSection, num_s: PolyLike, den_s: PolyLike, omega_rad_s: float
) -> float:
    """Phase of ``H_d / H_c`` at one frequency, degrees wrapped to ``(-180, 180]``."""
    num, den = _section_polys(num_s, den_s)
    w = np.array([float(omega_rad_s)])
    ratio = section.frequency_response(w) / _continuous_response(num, den, w)
    return float(_wrap_deg(np.degrees(np.angle(ratio)))[0])


def frequency_response_error(
    section: DiscreteSection,
    num_s: PolyLike,
    den_s: PolyLike,
    omega_max_rad_s: float,
    points: int = 2000,
    omega_min_rad_s: float | None = None,
) -> dict[str, float]:
    """Worst deviation of ``section`` from ``num_s/den_s`` on a log grid up to ``omega_max``.

    The grid has ``points`` log-spaced frequencies from ``omega_min_rad_s`` (default
    ``omega_max * 1e-4``) to ``omega_max_rad_s`` (at most ``pi/T``: beyond Nyquist the
    discrete response only repeats).  Frequencies where ``H_c`` is exactly zero or not finite
    are skipped.  Returned keys (errors are absolute values, frequencies in rad/s):
    ``max_rel_error`` (``|H_d - H_c| / |H_c|``) and ``omega_max_rel_error_rad_s``,
    ``max_mag_error_db`` (``|20 log10 |H_d/H_c||``) and ``omega_max_mag_error_rad_s``,
    ``max_phase_error_deg`` (``|angle(H_d/H_c)|`` wrapped to (-180, 180]) and
    ``omega_max_phase_error_rad_s``, plus the grid bounds ``omega_min_rad_s`` and
    ``omega_max_rad_s``.
    """
    num, den = _section_polys(num_s, den_s)
    w_max = float(omega_max_rad_s)
    nyquist = math.pi / section.sample_time_s
    if not math.isfinite(w_max) or w_max <= 0.0 or w_max > nyquist:
        raise DesignError(
            f"omega_max must lie in (0, pi/T = {nyquist!r}] rad/s, got {omega_max_rad_s!r}"
        )
    w_min = w_max * 1e-4 if omega_min_rad_s is None else float(omega_min_rad_s)
    if not math.isfinite(w_min) or not 0.0 < w_min < w_max:
        raise DesignError(f"omega_min must lie in (0, omega_max), got {omega_min_rad_s!r}")
    if int(points) < 2:
        raise DesignError(f"points must be >= 2, got {points!r}")
    w = np.logspace(math.log10(w_min), math.log10(w_max), int(points))
    with np.errstate(divide="ignore", invalid="ignore"):
        hc = _continuous_response(num, den, w)
        hd = section.frequency_response(w)
        ok = np.isfinite(hc) & (hc != 0) & np.isfinite(hd) & (hd != 0)
    if not np.any(ok):
        raise DesignError("no grid frequency where both responses are finite and non-zero")
    w, hc, hd = w[ok], hc[ok], hd[ok]
    ratio = hd / hc
    rel = np.abs(hd - hc) / np.abs(hc)
    mag_db = np.abs(20.0 * np.log10(np.abs(ratio)))
    phase = np.abs(_wrap_deg(np.degrees(np.angle(ratio))))
    i_rel, i_mag, i_ph = int(np.argmax(rel)), int(np.argmax(mag_db)), int(np.argmax(phase))
    return {
        "max_rel_error": float(rel[i_rel]),
        "omega_max_rel_error_rad_s": float(w[i_rel]),
        "max_mag_error_db": float(mag_db[i_mag]),
        "omega_max_mag_error_rad_s": float(w[i_mag]),
        "max_phase_error_deg": float(phase[i_ph]),
        "omega_max_phase_error_rad_s": float(w[i_ph]),
        "omega_min_rad_s": float(w_min),
        "omega_max_rad_s": float(w_max),
    }
