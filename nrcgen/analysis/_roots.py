"""Scalar root and minimum finders for the analysis: Brent's methods, as scipy has them.

:func:`brentq` follows scipy.optimize.brentq (scipy/optimize/Zeros/brentq.c) and
:func:`minimize_bounded` scipy.optimize.minimize_scalar(method="bounded") step for step,
so the analysis gets the very same doubles without importing scipy.optimize: that import
(sparse, spatial, fft, special, linprog) was about 0.14 s of every ``nrcgen`` command, for
three scalar searches. tests/test_roots.py pins both against scipy's, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable

#: scipy.optimize.brentq's defaults: relative tolerance 4 eps, 100 iterations.
BRENTQ_RTOL = 4.0 * 2.220446049250313e-16
BRENTQ_MAXITER = 100


def brentq(
    fn: Callable[[float], float],
    a: float,
    b: float,
    xtol: float = 2e-12,
    rtol: float = BRENTQ_RTOL,
    maxiter: int = BRENTQ_MAXITER,
) -> float:
    """A root of ``fn`` in [a, b] by Brent's method (inverse quadratic interpolation,
    secant and bisection). ValueError if fn(a) and fn(b) have the same sign,
    RuntimeError if it has not converged within ``maxiter`` iterations (as scipy)."""
    x_pre, x_cur = float(a), float(b)
    f_pre, f_cur = float(fn(x_pre)), float(fn(x_cur))
    if f_pre == 0.0:
        return x_pre
    if f_cur == 0.0:
        return x_cur
    if math.copysign(1.0, f_pre) == math.copysign(1.0, f_cur):
        raise ValueError("f(a) and f(b) must have different signs")
    x_blk = f_blk = s_pre = s_cur = 0.0
    for _ in range(maxiter):
        if (
            f_pre != 0.0
            and f_cur != 0.0
            and (math.copysign(1.0, f_pre) != math.copysign(1.0, f_cur))
        ):
            x_blk, f_blk = x_pre, f_pre
            s_pre = s_cur = x_cur - x_pre
        if abs(f_blk) < abs(f_cur):
            x_pre, x_cur, x_blk = x_cur, x_blk, x_cur
            f_pre, f_cur, f_blk = f_cur, f_blk, f_cur
        delta = (xtol + rtol * abs(x_cur)) / 2.0
        s_bis = (x_blk - x_cur) / 2.0
        if f_cur == 0.0 or abs(s_bis) < delta:
            return x_cur
        if abs(s_pre) > delta and abs(f_cur) < abs(f_pre):
            if x_pre == x_blk:  # interpolate (secant)
                s_try = -f_cur * (x_cur - x_pre) / (f_cur - f_pre)
            else:  # extrapolate (inverse quadratic)
                d_pre = (f_pre - f_cur) / (x_pre - x_cur)
                d_blk = (f_blk - f_cur) / (x_blk - x_cur)
                s_try = -f_cur * (f_blk * d_blk - f_pre * d_pre) / (d_blk * d_pre * (f_blk - f_pre))
            if 2.0 * abs(s_try) < min(abs(s_pre), 3.0 * abs(s_bis) - delta):
                s_pre, s_cur = s_cur, s_try  # a good short step
            else:
                s_pre = s_cur = s_bis
        else:
            s_pre = s_cur = s_bis
        x_pre, f_pre = x_cur, f_cur
        if abs(s_cur) > delta:
            x_cur += s_cur
        else:
            x_cur += delta if s_bis > 0 else -delta
        f_cur = float(fn(x_cur))
    raise RuntimeError(f"brentq: no convergence in {maxiter} iterations (last x = {x_cur!r})")


def _sign(x: float) -> float:
    """numpy.sign for a float (0 for 0)."""
    return (x > 0.0) - (x < 0.0)


def minimize_bounded(
    fn: Callable[[float], float], lo: float, hi: float, xatol: float = 1e-5, maxiter: int = 500
) -> tuple[float, float]:
    """(x, fn(x)) at a local minimum of ``fn`` on [lo, hi]: Brent's golden-section search
    with parabolic steps (fminbound), ending when x is known within ``xatol``."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError("bounds must be finite")
    if lo > hi:
        raise ValueError("the lower bound exceeds the upper bound")
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = lo, hi
    fulc = a + golden_mean * (b - a)
    nfc = xf = fulc
    rat = e = 0.0
    fx = float(fn(xf))
    num = 1
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:  # try a parabolic fit
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if abs(p) < abs(0.5 * q * r) and p > q * (a - xf) and p < q * (b - xf):
                rat = (p + 0.0) / q
                x = xf + rat
                if (x - a) < tol2 or (b - x) < tol2:
                    rat = tol1 * (_sign(xm - xf) + ((xm - xf) == 0))
            else:
                golden = True
        if golden:
            e = (a - xf) if xf >= xm else (b - xf)
            rat = golden_mean * e
        x = xf + (_sign(rat) + (rat == 0)) * max(abs(rat), tol1)
        fu = float(fn(x))
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if fu <= fnfc or nfc == xf:
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc == xf or fulc == nfc:
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxiter:
            break
    return xf, fx
