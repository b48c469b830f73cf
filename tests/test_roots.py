"""nrcgen.analysis._roots: the same doubles as scipy.optimize's brentq and bounded
minimize_scalar."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize

from nrcgen.analysis import _roots as roots


def _functions() -> list[tuple[str, object, float, float]]:
    """Roots of smooth, steep, flat and piecewise functions (the analysis searches log
    magnitudes and phases of loop responses between two grid points)."""
    rng = np.random.default_rng(7)
    cases: list[tuple[str, object, float, float]] = [
        ("cubic", lambda x: x**3 - 2.0 * x - 5.0, 2.0, 3.0),
        ("cos - x", lambda x: math.cos(x) - x, 0.0, 1.0),
        ("steep", lambda x: math.tanh(50.0 * (x - 0.3)), -1.0, 2.0),
        ("flat", lambda x: (x - 1.0) ** 5, 0.0, 3.0),
        ("kink", lambda x: abs(x) - 0.25, 0.0, 2.0),
        ("root at a", lambda x: x, 0.0, 1.0),
        ("log exp", lambda x: math.log(1e-3 + math.exp(x)) - 0.5, -5.0, 5.0),
    ]
    for i in range(60):
        c = rng.normal(size=4)
        lo, hi = -3.0, 3.0

        def poly(x: float, c: np.ndarray = c) -> float:
            return float(np.polyval(c, x))

        if math.copysign(1.0, poly(lo)) != math.copysign(1.0, poly(hi)):
            cases.append((f"random cubic {i}", poly, lo, hi))
    return cases


@pytest.mark.parametrize("xtol", [2e-12, 1e-14, 1e-6])
def test_brentq_is_scipys_bit_for_bit(xtol: float) -> None:
    cases = _functions()
    assert len(cases) > 30
    for name, fn, lo, hi in cases:
        try:
            expected: object = scipy.optimize.brentq(fn, lo, hi, xtol=xtol)
        except RuntimeError:  # scipy gives up after 100 iterations: so must we
            expected = RuntimeError
        try:
            got: object = roots.brentq(fn, lo, hi, xtol=xtol)  # type: ignore[arg-type]
        except RuntimeError:
            got = RuntimeError
        assert got == expected, name


def test_brentq_refuses_a_bracket_without_a_sign_change_and_reports_no_convergence() -> None:
    with pytest.raises(ValueError, match="different signs"):
        roots.brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(RuntimeError, match="no convergence"):
        roots.brentq(lambda x: (x - 0.3) ** 5, 0.0, 1.0, maxiter=3)


def test_minimize_bounded_is_scipys_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    cases = [
        (lambda x: (x - 0.3) ** 2, -1.0, 2.0),
        (lambda x: -math.exp(-((x - 1.7) ** 2) * 40.0), 1.0, 3.0),
        (lambda x: math.cos(3.0 * x), 0.0, 2.0),
        (lambda x: x, 0.0, 1.0),  # the minimum on the bound
        (lambda x: abs(x - 0.5), 0.0, 1.0),
    ]
    for _ in range(40):
        centre, width = rng.uniform(-2, 2), rng.uniform(0.01, 2.0)
        cases.append(
            (
                lambda x, c=centre, w=width: -1.0 / (1.0 + ((x - c) / w) ** 2),
                centre - 1,
                centre + 1.5,
            )
        )
    for xatol in (1e-12, 1e-5):
        for fn, lo, hi in cases:
            best = scipy.optimize.minimize_scalar(
                fn, bounds=(lo, hi), method="bounded", options={"xatol": xatol}
            )
            assert roots.minimize_bounded(fn, lo, hi, xatol=xatol) == (best.x, best.fun)


def test_minimize_bounded_refuses_bad_bounds() -> None:
    with pytest.raises(ValueError, match="finite"):
        roots.minimize_bounded(lambda x: x, 0.0, math.inf)
    with pytest.raises(ValueError, match="exceeds"):
        roots.minimize_bounded(lambda x: x, 1.0, 0.0)
