"""A measured frequency response of the plant (the paper's Fig. 2), read from CSV.

The file has a header row naming its columns and ``#`` comments (whole lines or the end of
a line); fields are separated by commas. ``freq_hz`` and one of these pairs are required:
``re,im``; ``magnitude_db,phase_deg``; ``magnitude,phase_deg`` (the phase wrapped or
unwrapped: a complex value does not depend on its branch). Other columns (a coherence, say)
are ignored. Every refusal is one :class:`~nrcgen.errors.DesignError` line naming the file,
the line and the column.

The points are kept as complex values (``re``, ``im``). The analysis interpolates between
them in log-magnitude and unwrapped phase (:mod:`nrcgen.lti.measured`), so adjacent points
may differ by at most :data:`MAX_PHASE_STEP_DEG` in phase: beyond it the unwrap between
them would be a guess.
"""

from __future__ import annotations

import functools
import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nrcgen._files import open_regular
from nrcgen.errors import DesignError, NrcgenError

#: Bytes of a measured-response file (a few thousand points are some hundred kB).
MAX_FRF_BYTES = 16 << 20
#: Points of a measured response: fewer than MIN_FRF_POINTS cannot show a resonance.
MIN_FRF_POINTS, MAX_FRF_POINTS = 20, 100_000
#: Largest phase change between adjacent points (deg) that unwraps without a guess.
MAX_PHASE_STEP_DEG = 120.0
#: The column sets a file may give (besides freq_hz), in the order they are looked for.
FORMS = (("re", "im"), ("magnitude_db", "phase_deg"), ("magnitude", "phase_deg"))


#: Line ends: \r\n, \r, \n only (not the other breaks str.splitlines knows), so that
#: the line numbers in messages are an editor's.
_LINES = re.compile(r"\r\n|\r|\n")
#: A decimal number as a CSV export writes it (no "1_0", no "infinity", ASCII digits).
_NUMBER = re.compile(r"^[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?$", re.ASCII)
_NONFINITE = ("nan", "-nan", "+nan", "inf", "-inf", "+inf")


def _unquote(field: str) -> str:
    """A field as RFC 4180 quotes it ("freq_hz"), without its quotes."""
    if len(field) >= 2 and field[0] == field[-1] == '"':
        return field[1:-1].replace('""', '"').strip()
    return field


@dataclass(frozen=True)
class MeasuredResponse:
    """G(j 2 pi f) at the measured frequencies (Hz, strictly increasing, > 0)."""

    freq_hz: tuple[float, ...]
    re: tuple[float, ...]
    im: tuple[float, ...]

    @functools.cached_property
    def response(self) -> np.ndarray:
        out = np.asarray(self.re) + 1j * np.asarray(self.im)
        out.flags.writeable = False
        return out

    @functools.cached_property
    def omega_rad_s(self) -> np.ndarray:
        out = 2.0 * math.pi * np.asarray(self.freq_hz)
        out.flags.writeable = False
        return out

    @functools.cached_property
    def sha256(self) -> str:
        """sha256 of the points as float64 (frequency, re, im): names the data, not the
        file's spelling of it."""
        data = np.array([self.freq_hz, self.re, self.im], dtype="<f8")
        return hashlib.sha256(data.tobytes()).hexdigest()

    @functools.cached_property
    def low_end(self) -> LowFrequencyGain:
        """G(0) read from the points' low-frequency end (:func:`low_frequency_gain`)."""
        return low_frequency_gain(self)

    def csv(self) -> str:
        """The points as this module reads them, every float exact (repr)."""
        rows = [
            f"{float(f)!r},{float(re)!r},{float(im)!r}"
            for f, re, im in zip(self.freq_hz, self.re, self.im, strict=True)
        ]
        return "# plant frequency response (nrcgen)\nfreq_hz,re,im\n" + "\n".join(rows) + "\n"


def _columns(header: list[str], where: str) -> tuple[int, tuple[str, str], tuple[int, int]]:
    names = [name.strip() for name in header]
    duplicate = next((name for name in names if names.count(name) > 1 and name), None)
    if duplicate is not None:
        raise DesignError(f"{where}: the header names column {duplicate!r} twice")
    if "freq_hz" not in names:
        hint = (
            " (fields are separated by commas)" if any(";" in n or "\t" in n for n in names) else ""
        )
        raise DesignError(f"{where}: the header must name a freq_hz column{hint}, not {names!r}")
    found = [form for form in FORMS if all(name in names for name in form)]
    if not found:
        expected = " or ".join(",".join(form) for form in FORMS)
        raise DesignError(
            f"{where}: the header must name {expected} besides freq_hz, not {names!r}"
        )
    if len(found) > 1 and found[0] == FORMS[0]:
        raise DesignError(
            f"{where}: the header names both re,im and a magnitude,phase pair (give one)"
        )
    form = found[0]
    if form == FORMS[1] and "magnitude" in names:
        raise DesignError(f"{where}: the header names both magnitude_db and magnitude (give one)")
    return names.index("freq_hz"), form, (names.index(form[0]), names.index(form[1]))


def parse_frf(text: str, source: str) -> MeasuredResponse:
    """The measured response in ``text`` (CSV as the module docstring says)."""
    header: list[str] | None = None
    freq: list[float] = []
    first: list[float] = []
    second: list[float] = []
    f_col = 0
    form: tuple[str, str] = FORMS[0]
    cols = (0, 0)
    width = 0
    text = text.removeprefix("\ufeff")  # a spreadsheet's UTF-8 byte-order mark
    for number, line in enumerate(_LINES.split(text), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        fields = [_unquote(field.strip()) for field in body.split(",")]
        where = f"{source}: line {number}"
        if header is None:
            header = fields
            width = len(fields)
            f_col, form, cols = _columns(fields, where)
            continue
        if len(fields) != width:
            raise DesignError(f"{where}: expected {width} fields as the header, not {len(fields)}")
        values = []
        for column, name in ((f_col, "freq_hz"), (cols[0], form[0]), (cols[1], form[1])):
            text_value = fields[column]
            if not _NUMBER.match(text_value) and text_value.lower() not in _NONFINITE:
                raise DesignError(f"{where}: {name} must be a number, not {text_value!r}")
            value = float(text_value)
            if not math.isfinite(value):
                raise DesignError(f"{where}: {name} must be finite, not {fields[column]!r}")
            values.append(value)
        f_hz = values[0]
        if not f_hz > 0.0:
            raise DesignError(f"{where}: freq_hz must be > 0, not {fields[f_col]!r}")
        if freq and not f_hz > freq[-1]:
            raise DesignError(f"{where}: freq_hz must increase, not {f_hz!r} after {freq[-1]!r}")
        if form[0] == "magnitude" and not values[1] > 0.0:
            raise DesignError(f"{where}: magnitude must be > 0, not {fields[cols[0]]!r}")
        if form == FORMS[0] and values[1] == 0.0 and values[2] == 0.0:
            raise DesignError(f"{where}: the response must be nonzero (re = im = 0)")
        freq.append(f_hz)
        first.append(values[1])
        second.append(values[2])
        if len(freq) > MAX_FRF_POINTS:
            raise DesignError(f"{source}: must hold at most {MAX_FRF_POINTS:,} points")
    if header is None:
        raise DesignError(f"{source}: holds no header row (freq_hz and the response's columns)")
    if len(freq) < MIN_FRF_POINTS:
        raise DesignError(f"{source}: must hold at least {MIN_FRF_POINTS} points, not {len(freq)}")
    a, b = np.asarray(first), np.asarray(second)
    if form == FORMS[0]:
        response = a + 1j * b
    else:
        magnitude = 10.0 ** (a / 20.0) if form[0] == "magnitude_db" else a
        response = magnitude * np.exp(1j * np.radians(b))
    if not np.all(np.isfinite(response)) or np.any(response == 0):
        raise DesignError(f"{source}: a magnitude is beyond the range of a double")
    step = np.degrees(np.abs(np.angle(response[1:] / response[:-1])))
    jumps = np.nonzero(step > MAX_PHASE_STEP_DEG)[0]
    if jumps.size:
        i = int(jumps[0])
        raise DesignError(
            f"{source}: the phase cannot be unwrapped between {freq[i]!r} Hz and "
            f"{freq[i + 1]!r} Hz: it changes by {step[i]:.1f} deg (at most "
            f"{MAX_PHASE_STEP_DEG:g} deg between adjacent points; measure more densely)"
        )
    return MeasuredResponse(
        tuple(freq),
        tuple(float(x) for x in response.real),
        tuple(float(x) for x in response.imag),
    )


def read_frf(path: Path) -> MeasuredResponse:
    """Read a measured-response CSV file (a regular file of at most MAX_FRF_BYTES)."""
    try:
        with open_regular(path) as handle:
            data = handle.read(MAX_FRF_BYTES + 1)
    except NrcgenError as exc:
        raise DesignError(str(exc)) from None
    except OSError as exc:
        raise DesignError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_FRF_BYTES:
        raise DesignError(f"{path}: must be at most {MAX_FRF_BYTES:,} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DesignError(
            f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})"
        ) from None
    return parse_frf(text, str(path))


#: The low-frequency end read for G(0): the points up to this fraction of the frequency of
#: the response's largest magnitude (the first resonance), at least LOW_END_MIN_POINTS.
LOW_END_FRACTION = 0.1
LOW_END_MIN_POINTS = 5


@dataclass(frozen=True)
class LowFrequencyGain:
    """g = G(0) read from the data's low-frequency end: |G| fitted by g + c w^2 (the even
    expansion of a stable plant's |G| about w = 0) over ``points`` points up to
    ``f_max_hz``; ``uncertainty`` is twice the intercept's standard error plus the change
    when the fit uses only the lower half of those points (the expansion's truncation)."""

    gain: float
    uncertainty: float
    points: int
    f_min_hz: float
    f_max_hz: float
    #: rms of the points' relative scatter about the fit: the data's noise level.
    noise: float = 0.0
    #: The phase of the band's mean response (deg): about 0 for a plant with G(0) > 0.
    phase_deg: float = 0.0


def _intercept(w2: np.ndarray, magnitude: np.ndarray) -> tuple[float, float, float]:
    """(intercept, its standard error, the residuals' rms) of magnitude ~ a + b w2."""
    design = np.column_stack([np.ones_like(w2), w2])
    coef, *_ = np.linalg.lstsq(design, magnitude, rcond=None)
    residual = magnitude - design @ coef
    dof = max(len(magnitude) - 2, 1)
    sigma2 = float(residual @ residual) / dof
    cov = sigma2 * np.linalg.inv(design.T @ design)
    return float(coef[0]), math.sqrt(max(float(cov[0, 0]), 0.0)), math.sqrt(sigma2)


def low_frequency_gain(points: MeasuredResponse) -> LowFrequencyGain:
    """G(0) from the low-frequency end of a measured response (:class:`LowFrequencyGain`)."""
    freq = np.asarray(points.freq_hz)
    magnitude = np.abs(points.response)
    f_peak = float(freq[int(np.argmax(magnitude))])
    count = max(int(np.searchsorted(freq, LOW_END_FRACTION * f_peak, side="right")), 0)
    count = min(max(count, LOW_END_MIN_POINTS), len(freq))
    w2 = (2.0 * math.pi * freq[:count]) ** 2 / (2.0 * math.pi * freq[count - 1]) ** 2
    gain, error, scatter = _intercept(w2, magnitude[:count])
    half = max(count // 2, 3)
    lower, _, _ = _intercept(w2[:half], magnitude[:half])
    return LowFrequencyGain(
        gain=gain,
        uncertainty=2.0 * error + abs(gain - lower),
        points=count,
        f_min_hz=float(freq[0]),
        f_max_hz=float(freq[count - 1]),
        noise=scatter / gain,
        phase_deg=math.degrees(float(np.angle(np.mean(points.response[:count])))),
    )
