"""Figures for a person: one rounding rule per quantity, for the CLI text, report.md and
report.html alike (report.json keeps 10 significant digits: :func:`nrcgen.report.data.to_json`).

The rule, by quantity:

* dB and degrees: to 0.01 (``5.65``); a value that rounds to zero prints ``0.00``, unsigned.
* Hz, rad/s: 4 significant digits (``624.9``, ``13440``, ``1.235e+06``); a clock or an
  Fmax in MHz the same (40e6 Hz -> ``40``).
* times in s, signal values in physical units, gains and other dimensionless design
  figures (n, nu, kp, a DC gain, a range bound): 4 significant digits; a latency in µs
  the same (1.275e-06 s -> ``1.275``).
* LSB amounts (an error bound, a bias, a mean in LSB) and ratios of them (measured/bound),
  relative errors: 3 significant digits; a share (of the sample period) as a percentage
  the same (0.0425 -> ``4.25``).
* damping ratios: 3 significant digits (``0.234``, ``0.0148``: a lightly damped mode keeps
  its digits, where 3 decimals would print 0.015).
* gamma ~ 1: as many decimals as 1 - gamma needs for 3 significant digits
  (0.9999998808 -> ``0.999999881``: 1 - gamma = 1.19e-07); gamma = 1 exactly -> ``1``.
* coefficients: fixed decimals to one digit below the leading digit of the LSB
  2^-fraction bits, the same in the design and the quantized column, so the two differ
  where quantization changed them and the difference reads to 0.1 LSB.
* counts and codes (Python ints) print exactly, whatever the quantity.

Significant-digit figures drop trailing zeros (``280``, not ``280.0``) and switch to
exponent notation below 1e-4 and from 1e6 on (``3e-05``, ``1.235e+06``). None prints
``-`` (a value that does not exist: no crossing, no integrator), booleans ``yes``/``no``,
infinities ``inf``/``-inf``, NaN ``nan``. :data:`FILTERS` are the same functions as Jinja
filters.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from nrcgen._json import JSON_DIGITS


def _number(value: object) -> float | str:
    """A finite float as a float; any other value as its text."""
    if value is None:
        return "-"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, str):
        return value
    if not isinstance(value, float | np.floating):
        raise TypeError(f"a figure must be a number, None or a string, not {value!r}")
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return float(value)


def _special(value: object) -> str | None:
    """The text of a value that is not a finite float, or None for a finite float."""
    number = _number(value)
    return number if isinstance(number, str) else None


def _unsigned_zero(text: str) -> str:
    """'-0.00' -> '0.00': a rounded zero has no sign."""
    if text.startswith("-") and not text.strip("-0.e+"):
        return text[1:]
    return text


def _strip(text: str) -> str:
    """Trailing zeros of a decimal fraction off: '280.0' -> '280', '0.5000' -> '0.5'."""
    return text.rstrip("0").rstrip(".") if "." in text else text


def significant(value: object, digits: int) -> str:
    """``value`` to ``digits`` significant digits (see the module's notation)."""
    x = _number(value)
    if isinstance(x, str):
        return x
    if x == 0.0:
        return "0"
    digits = min(digits, JSON_DIGITS)
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    power = int(exponent)
    if -4 <= power < 6:
        rounded = float(f"{mantissa}e{power}")
        return _strip(f"{rounded:.{max(digits - 1 - power, 0)}f}")
    return f"{_strip(mantissa)}e{power:+03d}"


def decimals(value: object, places: int) -> str:
    """``value`` to ``places`` decimals, trailing zeros kept (columns align)."""
    x = _number(value)
    if isinstance(x, str):
        return x
    return _unsigned_zero(f"{x:.{places}f}")


def db(value: object) -> str:
    """A level or gain in dB, to 0.01 dB."""
    return decimals(value, 2)


def deg(value: object) -> str:
    """An angle in degrees, to 0.01 deg."""
    return decimals(value, 2)


def hz(value: object) -> str:
    """A frequency in Hz (or rad/s), 4 significant digits."""
    return significant(value, 4)


def seconds(value: object) -> str:
    """A time in s, 4 significant digits."""
    return significant(value, 4)


def microseconds(value: object) -> str:
    """A time in s shown in µs (a latency), 4 significant digits like every time."""
    x = _number(value)
    return x if isinstance(x, str) else significant(x * 1e6, 4)


def mhz(value: object) -> str:
    """A frequency in Hz shown in MHz (a clock), 4 significant digits like every frequency."""
    x = _number(value)
    return x if isinstance(x, str) else significant(x / 1e6, 4)


def figure(value: object) -> str:
    """A signal value in physical units, a gain or a dimensionless design figure (n, nu,
    kp, a DC gain, a range bound): 4 significant digits."""
    return significant(value, 4)


def lsb(value: object) -> str:
    """An amount in LSB (error bound, bias, mean), 3 significant digits."""
    return significant(value, 3)


def ratio(value: object) -> str:
    """A ratio of LSB amounts (measured/bound) or a relative error, 3 significant digits."""
    return significant(value, 3)


def percent(value: object) -> str:
    """A share (a fraction: of the sample period) as a percentage, 3 significant digits
    like a ratio."""
    x = _number(value)
    return x if isinstance(x, str) else significant(x * 100.0, 3)


def damping(value: object) -> str:
    """A damping ratio zeta, 3 significant digits."""
    return significant(value, 3)


def count(value: object) -> str:
    """A count or a code: the integer (a float with a fraction keeps 4 significant digits)."""
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        return str(int(value))
    return significant(value, 4)


def _gamma_places(value: float) -> int | None:
    """Decimals that show 1 - value to 3 significant digits (None: value is exactly 1)."""
    distance = abs(1.0 - value)
    if distance == 0.0:
        return None
    places = 2 - math.floor(math.log10(distance))
    # never beyond report.json's digits of the value itself
    return max(min(places, JSON_DIGITS - 1 - math.floor(math.log10(abs(value)))), 0)


def gamma(value: object) -> str:
    """gamma = k |G(0)| (and gamma_eff): decimals enough for 1 - gamma to 3 significant
    digits; exactly 1 prints ``1``."""
    x = _number(value)
    if isinstance(x, str):
        return x
    if x == 0.0:
        return "0"
    places = _gamma_places(x)
    if places is None:
        return "1"
    return _unsigned_zero(_strip(f"{x:.{places}f}"))


def nrc_gain(k: object, gamma_value: object) -> str:
    """The NRC gain k = gamma/g to the relative precision :func:`gamma` gives gamma:
    k sets gamma, so it needs as many significant digits."""
    g = _number(gamma_value)
    if _special(k) is not None or isinstance(g, str) or g == 0.0:
        return figure(k)
    places = _gamma_places(g)
    if places is None:
        return figure(k)
    return significant(k, max(places + 1 + math.floor(math.log10(abs(g))), 4))


def coefficient(value: object, fmt: int | Mapping[str, Any]) -> str:
    """A coefficient in a format with ``fmt`` fraction bits (or a report.json format
    mapping: word - integer): decimals to one digit below the leading digit of its LSB
    2^-fraction bits (0.1 LSB), at most report.json's 10 significant digits of the value."""
    x = _number(value)
    if isinstance(x, str):
        return x
    fraction_bits = fmt if isinstance(fmt, int) else fmt["word"] - fmt["integer"]
    places = 1 - math.floor(math.log10(2.0**-fraction_bits))
    if x != 0.0:
        places = min(places, JSON_DIGITS - 1 - math.floor(math.log10(abs(x))))
    return _unsigned_zero(f"{x:.{max(places, 0)}f}")


def for_key(key: str, value: object) -> str:
    """A report.json value by the unit its key names (docs/report.md): ``_db``, ``_deg``,
    ``_hz`` (``_mhz``), ``_lsb`` (also before a further suffix: ``phase_lag_deg_sampled``), a final
    ``_rad_s`` or ``_s``; gamma, damping ratio and ratio keys (``over_bound``,
    ``over_max``, ``rel_error``, ``one_minus``) by name;
    a mapping as 'key: value, ...', a list as 'a, b'; anything else :func:`figure`."""
    if isinstance(value, Mapping):
        return ", ".join(f"{k}: {for_key(str(k), v)}" for k, v in value.items()) or "-"
    if isinstance(value, list | tuple):
        return ", ".join(for_key(key, v) for v in value) or "-"
    return _by_key(key)(value)


def _by_key(key: str) -> Callable[[object], str]:
    name = key.lower()
    words = name.split("_")[1:]  # a unit follows the name: phase_lag_deg_sampled is in deg
    if "db" in words:
        return db
    if "deg" in words:
        return deg
    if "hz" in words or "mhz" in words or name.endswith("_rad_s"):
        return hz
    if "lsb" in words:
        return lsb
    if name.endswith("_s"):
        return seconds
    if "gamma" in name and "one_minus" not in name:
        return gamma
    if "damping_ratio" in name:
        return damping
    ratios = ("over_bound", "over_max", "rel_error")
    if any(part in name for part in ratios) or name.startswith("one_minus"):
        return ratio
    return figure


def show(value: object) -> str:
    """A value whose quantity is not known: None '-', yes/no, ints exact, else 4 digits."""
    return for_key("", value)


#: The rule as Jinja filters (report.md.j2, report.html.j2): registered once, by
#: :func:`nrcgen.report.data.report_environment`.
FILTERS: dict[str, Callable[..., str]] = {
    "db": db,
    "deg": deg,
    "hz": hz,
    "seconds": seconds,
    "microseconds": microseconds,
    "mhz": mhz,
    "figure": figure,
    "lsb": lsb,
    "ratio": ratio,
    "percent": percent,
    "damping": damping,
    "count": count,
    "gamma": gamma,
    "nrc_gain": nrc_gain,
    "coefficient": coefficient,
    "show": show,
    "for_key": for_key,
}
