"""design.yaml's schema: the typed, immutable design object and its rules.

The schema is ``shared/design-schema.yaml`` (documented in ``docs/design-file.md``).
Pydantic checks shape, types and local ranges (``extra="forbid"``, strict types, finite
numbers, the limits below); :func:`check_design` checks the rules that involve several
fields (Nyquist, k versus gamma, gamma > 1). Reading a file and turning every failure into
one line is :mod:`nrcgen.design._loader`'s.

Hz and seconds at the file's edge; the ``*_rad_s`` properties give rad/s for the code.
"""

from __future__ import annotations

import enum
import math
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import numpy as np
import numpy.typing as npt
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from nrcgen.design.frf import MeasuredResponse, read_frf
from nrcgen.design.identifiers import identifier_problem

Finite = Annotated[float, Field(allow_inf_nan=False)]


def _list_to_tuple(value: Any) -> Any:
    """YAML gives lists; the frozen design keeps tuples (strict mode accepts only tuples)."""
    return tuple(value) if isinstance(value, list) else value


ListOf = BeforeValidator(_list_to_tuple)


class _Mode(str, enum.Enum):
    """A mode named by a string in the design file: a member compares, hashes and formats
    as its value (``f"{Rounding.TRUNCATE}"`` is ``truncate`` on every Python version)."""

    def __str__(self) -> str:
        return str(self.value)

    def __format__(self, spec: str) -> str:
        return format(str(self.value), spec)


class Rounding(_Mode):
    """How a value is brought to a coarser LSB (LabVIEW's rounding modes)."""

    TRUNCATE = "truncate"
    """Floor, toward -inf (drop the low bits of the two's-complement code)."""
    ROUND_HALF_UP = "round-half-up"
    """Nearest, ties toward +inf: ``floor(x + LSB/2)``."""
    ROUND_HALF_EVEN = "round-half-even"
    """Nearest, ties to the even code (convergent rounding)."""


class Overflow(_Mode):
    """What happens to a value outside a format's range (LabVIEW's overflow modes)."""

    SATURATE = "saturate"
    """Clamp to the nearest of ``raw_min`` / ``raw_max``."""
    WRAP = "wrap"
    """Keep the low ``word`` bits: two's complement (signed) or modulo ``2**word`` (unsigned)."""


def _mode_field(kind: type[_Mode]) -> BeforeValidator:
    """The file's string (or a member) as a member of ``kind``; anything else is the error
    a ``Literal`` of the values gives (strict mode takes only members: YAML gives strings)."""
    values = [member.value for member in kind]
    expected = " or ".join([", ".join(map(repr, values[:-1])), repr(values[-1])])

    def member(value: Any) -> Any:
        if isinstance(value, kind):
            return value
        if isinstance(value, str) and value in values:
            return kind(value)
        raise PydanticCustomError(
            "literal_error", "Input should be {expected}", {"expected": expected}
        )

    return BeforeValidator(member)


Method = Literal["tustin", "zoh", "matched"]
Target = Literal["c", "vhdl", "verilog"]
#: The HDL architectures (issue 15): one multiply-accumulate unit, or one clock per node.
Architecture = Literal["shared-mac", "node-per-cycle"]
NrcStructure = Literal["auto", "allpass", "split", "df1"]

#: Word lengths nrcgen accepts for any fixed-point format (accumulators go to 64 bits).
WORD_MIN, WORD_MAX = 2, 64
#: |1 - gamma| below this is gamma = 1 (k given as 1/g in decimal rarely hits 1 exactly).
GAMMA_ONE_TOLERANCE = 1e-12

# Limits that keep every computation finite and bounded (docs/design-file.md, "Limits").
#: sample_time_s, s: 1 us (1 MHz) .. 1 s. The build's closed-loop runs hold seconds of
#: signal (the 1 Hz row of the tracking table: 4 s, 4 million samples at 1 us), and the
#: VHDL needs a clock cycle per node in every sample; above 1 s Nyquist (0.5 Hz) nears the
#: analysis grid's lowest frequency (1 mHz).
SAMPLE_TIME_MIN_S, SAMPLE_TIME_MAX_S = 1e-6, 1.0
#: Every frequency of the design is at least this fraction of Nyquist: a section a million
#: times slower than the sample rate has poles within 3e-6 of z = 1, beyond what a
#: coefficient word resolves.
FREQUENCY_MIN_FRACTION = 1e-6
#: The NRC corner n f_1 is at least this fraction of Nyquist: the gamma table compares the
#: direct form from 8 fraction bits, where a lower corner's pole rounds to z = 1.
NRC_CORNER_MIN_FRACTION = 1e-3
#: plant.gain, tracking.kp and |plant.modes[].weight|.
GAIN_MIN, GAIN_MAX = 1e-6, 1e6
#: The dimensionless ratios damping.n, damping.taming_l and the notches' q_num, q_den.
RATIO_MIN, RATIO_MAX = 1e-3, 1e3
#: gamma = k |G(0)|: at least GAMMA_MIN; above 1 only with accept.unstable_inner_loop, and
#: at most GAMMA_MAX_ACCEPTED then.
GAMMA_MIN, GAMMA_MAX_ACCEPTED = 1e-6, 10.0
#: The mode weights must sum to at least this fraction of their magnitudes (the residues
#: are divided by the sum so that G(0) = gain).
WEIGHT_SUM_MIN_FRACTION = 1e-6
#: States of the sampled plant: two per mode, one for the actuator, one per whole sample of
#: plant.delay_s and one. The analysis computes the sampled loops' poles a few hundred
#: times (O(states^3)): about 15 s at this size; the paper's plant sampled at 1 us has 152.
MAX_PLANT_STATES = 256
#: Modes of the plant, notches of the tracker, loaded-plant cases, plant variants.
MAX_MODES, MAX_NOTCHES, MAX_LOAD_ETA, MAX_VARIANTS = 32, 16, 16, 16
#: Coefficient banks besides the nominal one (``banks:``, issue 17).
MAX_BANKS = 8
#: A plant variant's gain and frequency scales: 0.1 .. 10 (a first mode at 0.1 f_1 is a
#: load of 99 times the moving mass, as LOAD_ETA_MIN).
VARIANT_SCALE_MIN, VARIANT_SCALE_MAX = 0.1, 10.0
#: The nominal plant's name among the variants' (report.json's ``robustness``).
NOMINAL = "nominal"
#: Sections a design can have: pi, the notches, lowpass, nrc, nrc_taming.
MAX_SECTIONS = MAX_NOTCHES + 4
#: Smallest load case eta (the first mode at eta f_1: a load of 1/eta^2 - 1 = 99 times the
#: moving mass).
LOAD_ETA_MIN = 0.1
#: A measured response must start at or below this fraction of the first mode's frequency.
MEASURED_LOW_END_FRACTION = 0.1
#: hardware.clock_hz (and vhdl.clock_hz), Hz.
CLOCK_MIN_HZ, CLOCK_MAX_HZ = 1e3, 1e10
#: noise.seed is below this (numpy's SeedSequence takes any nonnegative int; a file's seed
#: fits a signed 64-bit integer, as every YAML and JSON reader keeps it).
NOISE_SEED_LIMIT = 2**63


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


def _word_length(value: int) -> int:
    if not WORD_MIN <= value <= WORD_MAX:
        raise ValueError(f"must be in {WORD_MIN}..{WORD_MAX}, not {value!r}")
    return value


def _positive(value: float | None) -> float | None:
    if value is not None and not value > 0:
        raise ValueError(f"must be > 0, not {value!r}")
    return value


def _in_range(low: float, high: float) -> Any:
    """A validator: ``value`` (or None) in [low, high]."""

    def check(value: float | None) -> float | None:
        if value is not None and not low <= value <= high:
            raise ValueError(f"must be in [{low:g}, {high:g}], not {value!r}")
        return value

    return check


def _at_most(count: int, what: str) -> BeforeValidator:
    """Refuse a list (or mapping) of more than ``count`` entries before its entries are
    validated."""

    def check(value: Any) -> Any:
        if isinstance(value, list | tuple | dict) and len(value) > count:
            raise ValueError(f"must have at most {count} {what}, not {len(value)}")
        return value

    return BeforeValidator(check)


class Mode(_Section):
    """One second-order mode w * wm^2 / (s^2 + 2 zeta wm s + wm^2)."""

    freq_hz: Finite
    zeta: Finite
    weight: Finite = 1.0

    _freq = field_validator("freq_hz")(_positive)

    @field_validator("zeta")
    @classmethod
    def _zeta(cls, value: float) -> float:
        if not 0.0 < value < 1.0:
            raise ValueError(f"must be in (0, 1), not {value!r}")
        return value

    @field_validator("weight")
    @classmethod
    def _weight(cls, value: float) -> float:
        if value == 0.0:
            raise ValueError(f"must be nonzero (omit the mode instead), not {value!r}")
        if not GAIN_MIN <= abs(value) <= GAIN_MAX:
            raise ValueError(f"must be in [{GAIN_MIN:g}, {GAIN_MAX:g}] in magnitude, not {value!r}")
        return value

    @property
    def omega_rad_s(self) -> float:
        return 2.0 * math.pi * self.freq_hz


class MeasuredFrf(_Section):
    """plant.frf: a measured frequency response (issue 16; :mod:`nrcgen.design.frf`), the
    file's path relative to the design file. The design keeps the points (``points``) and
    their digest; its dump names the digest only (a build writes its own copy of the
    points and names that file)."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, strict=True, arbitrary_types_allowed=True
    )

    file: str = Field(default="", exclude=True)
    sha256: str
    points: MeasuredResponse = Field(exclude=True)
    #: A delay the loop adds to the measured one (the HDL's computation, issue 15).
    added_delay_s: Finite = Field(default=0.0, ge=0.0)

    @model_validator(mode="before")
    @classmethod
    def _read(cls, data: Any, info: ValidationInfo) -> Any:
        """The file read (relative to the context's ``base_dir``) into ``points``; a
        given ``sha256`` must be the points' (a build's design names its copy's)."""
        if isinstance(data, str):
            data = {"file": data}
        if not isinstance(data, dict):
            return data
        if isinstance(data.get("points"), MeasuredResponse):  # given in memory (the API)
            return {"sha256": data["points"].sha256, **data}
        name = data.get("file")
        if not isinstance(name, str) or not name:
            return data  # the field's own error names what is wrong
        base = Path((info.context or {}).get("base_dir", "."))
        points = read_frf(base / name)
        digest = data.get("sha256", points.sha256)
        if digest != points.sha256:
            raise ValueError(
                f"{name}: its points have changed since this design named them "
                f"(sha256 {points.sha256[:16]}..., not {str(digest)[:16]}...)"
            )
        return {**data, "sha256": points.sha256, "points": points}

    @model_validator(mode="after")
    def _digest(self) -> MeasuredFrf:
        if self.sha256 != self.points.sha256:
            raise ValueError(
                f"sha256 must be the points' ({self.points.sha256}), not {self.sha256!r}"
            )
        return self


class FitOptions(_Section):
    """plant.fit: how a measured plant without a model gets one (:mod:`nrcgen.design.fit`):
    the number of modes (None: chosen from the data), a fitted delay and actuator."""

    modes: Annotated[int, Field(ge=1, le=MAX_MODES)] | None = None
    delay: bool = True
    actuator: bool = True


#: The phase of a measured plant's low-frequency end must be within this of 0 (deg).
LOW_END_PHASE_MAX_DEG = 45.0
#: A measured plant's given gain may differ from the data's G(0) by this many times the
#: reading's uncertainty, or by this fraction of it, whichever is larger.
GAIN_AGREEMENT_SIGMAS, GAIN_AGREEMENT_FRACTION = 3.0, 1e-3


_PlantT = TypeVar("_PlantT", bound="PlantModel")


class PlantModel(_Section):
    """G(s) = g [sum w_m modes] / sum w_m * wact/(s + wact) * exp(-s tau): a plant's model,
    the nominal one's or a plant variant's (``plant.variants[].plant``); or a measured
    response (``frf``) with such a model fitted to it (or given) for the time domain."""

    gain: Finite
    modes: Annotated[tuple[Mode, ...], ListOf, _at_most(MAX_MODES, "modes"), Field(min_length=1)]
    actuator_hz: Finite | None = None
    delay_s: Finite = 0.0
    frf: MeasuredFrf | None = None
    fit: FitOptions = Field(default_factory=FitOptions)

    _gain = field_validator("gain")(_positive)
    _gain_range = field_validator("gain")(_in_range(GAIN_MIN, GAIN_MAX))
    _actuator = field_validator("actuator_hz")(_positive)

    @model_validator(mode="before")
    @classmethod
    def _measured(cls, data: Any, info: ValidationInfo) -> Any:
        """A measured plant: G(0) from the data's low-frequency end unless given, and the
        model fitted to the points unless ``modes`` are given (Sec. V-B's identified
        model)."""
        if not isinstance(data, dict) or data.get("frf") is None:
            return data
        try:
            frf = MeasuredFrf.model_validate(data["frf"], context=info.context)
        except ValidationError as exc:  # the file's one line, named as the key it came from
            error = exc.errors(include_url=False)[0]
            where = ".".join(["frf", *map(str, error["loc"])])
            raise ValueError(f"{where}: {error['msg'].removeprefix('Value error, ')}") from None
        data = {**data, "frf": frf}
        low = frf.points.low_end
        if abs(low.phase_deg) > LOW_END_PHASE_MAX_DEG:
            raise ValueError(
                f"frf: the phase at the data's low-frequency end is {low.phase_deg:.1f} deg "
                f"(up to {low.f_max_hz:.4g} Hz), not about 0: G(0) < 0 (inverted polarity?) "
                "or a phase in other units; nrcgen's plant has G(0) > 0"
            )
        if "gain" not in data:
            data["gain"] = low.gain
        if "modes" not in data:
            from nrcgen.design.fit import fit_plant  # the fit builds a Plant: imported late

            options = FitOptions.model_validate(data.get("fit", {}))
            result = fit_plant(
                np.asarray(frf.points.freq_hz),
                frf.points.response,
                modes=options.modes,
                delay=options.delay,
                actuator=options.actuator,
                gain=data["gain"],
            )
            poor = result.poor_fit_reason()
            if poor is not None:  # a model the time domain cannot trust: refused
                raise ValueError(
                    f"frf: {poor.replace('--modes', 'plant.fit.modes')} (give plant.modes, "
                    "or check the data)"
                )
            fitted = result.plant
            data = {
                **data,
                "modes": fitted.modes,
                "actuator_hz": fitted.actuator_hz,
                "delay_s": fitted.delay_s,
            }
        return data

    @model_validator(mode="after")
    def _gain_agrees(self) -> PlantModel:
        if self.frf is None:
            return self
        low = self.frf.points.low_end
        allowed = max(GAIN_AGREEMENT_SIGMAS * low.uncertainty, GAIN_AGREEMENT_FRACTION * low.gain)
        if abs(self.gain - low.gain) > allowed:
            raise ValueError(
                f"gain {self.gain:.6g} differs from the measured G(0) = {low.gain:.6g} +- "
                f"{low.uncertainty:.2g} (the FRF's {low.points} points up to "
                f"{low.f_max_hz:.4g} Hz) by more than {allowed:.2g}; omit gain to use the data's"
            )
        return self

    @field_validator("delay_s")
    @classmethod
    def _delay(cls, value: float) -> float:
        if value < 0.0:
            raise ValueError(f"must be >= 0, not {value!r}")
        return value

    @property
    def omega_1_rad_s(self) -> float:
        """The dominant resonance the NRC is tuned to (the first mode)."""
        return self.modes[0].omega_rad_s

    @property
    def actuator_rad_s(self) -> float | None:
        return None if self.actuator_hz is None else 2.0 * math.pi * self.actuator_hz

    @property
    def model(self: _PlantT) -> _PlantT:
        """This plant without its measured data: the modal model the time domain runs on
        (a model plant is its own)."""
        return self if self.frf is None else self.model_copy(update={"frf": None})

    def residues(self) -> list[float]:
        """The modes' residues g w_m / sum w (so that G(0) = gain)."""
        total = sum(mode.weight for mode in self.modes)
        return [self.gain * mode.weight / total for mode in self.modes]

    def modal_response(self, omega_rad_s: npt.ArrayLike) -> np.ndarray:
        """G(jw) without the delay: the modes times the actuator (Sec. I-A); the delay's
        factor is :func:`nrcgen.lti.plant.plant_response`'s (exact or Pade)."""
        w = np.asarray(omega_rad_s, dtype=float)
        s = 1j * w
        total = np.zeros(w.shape, dtype=complex)
        for mode, residue in zip(self.modes, self.residues(), strict=True):
            wm = mode.omega_rad_s
            total += residue * wm**2 / (s**2 + 2.0 * mode.zeta * wm * s + wm**2)
        if self.actuator_rad_s is not None:
            total *= self.actuator_rad_s / (s + self.actuator_rad_s)
        return total


def _entry_name(nominal_is: str) -> Any:
    """A validator: a plant variant's or bank's name, an identifier other than
    :data:`NOMINAL` (which is ``nominal_is``)."""

    def check(value: str) -> str:
        problem = identifier_problem(value)
        if problem is not None:
            raise ValueError(problem)
        if value == NOMINAL:
            raise ValueError(f"must not be {NOMINAL!r} ({nominal_is})")
        return value

    return check


#: The changes a plant variant can make to the nominal plant (``plant.variants[]``).
VARIANT_CHANGES = ("gain_scale", "first_mode_scale", "mode_freq_scale", "zeta_scale", "delay_add_s")


class PlantVariant(_Section):
    """A named plant analysed with the nominal controller (extension, issue 16): a change
    to the nominal plant (its gain, the first mode's frequency times eta: the paper's load
    case, Sec. III-B; every mode's frequency or damping ratio; more delay), or a whole
    ``plant`` model. :meth:`resolve` makes it a :class:`Plant`."""

    name: str
    gain_scale: Finite | None = None
    first_mode_scale: Finite | None = None
    mode_freq_scale: Finite | None = None
    zeta_scale: Finite | None = None
    delay_add_s: Finite | None = None
    plant: PlantModel | None = None

    _scales = field_validator("gain_scale", "first_mode_scale", "mode_freq_scale")(
        _in_range(VARIANT_SCALE_MIN, VARIANT_SCALE_MAX)
    )
    _zeta = field_validator("zeta_scale")(_in_range(RATIO_MIN, RATIO_MAX))

    _name = field_validator("name")(_entry_name("the nominal plant's name"))

    @model_validator(mode="after")
    def _one_form(self) -> PlantVariant:
        changes = self.changes()
        if self.plant is not None and changes:
            raise ValueError(
                "give either changes to the nominal plant or a whole plant, not both "
                f"(plant and {', '.join(changes)})"
            )
        if self.plant is None and not changes:
            raise ValueError(
                f"give a change to the nominal plant ({', '.join(VARIANT_CHANGES)}) or a "
                "whole plant (plant: {gain, modes, ...})"
            )
        return self

    def changes(self) -> dict[str, float]:
        """The changes given, in the schema's order."""
        return {key: value for key in VARIANT_CHANGES if (value := getattr(self, key)) is not None}

    def resolve(self, nominal: Plant) -> Plant:
        """The variant's plant, without variants: its own model, or the nominal one with
        the changes made (frequencies and damping ratios scaled, the gain scaled, the delay
        added). The ranges of the result are :func:`check_design`'s."""
        if self.plant is not None:
            fields = {key: getattr(self.plant, key) for key in PlantModel.model_fields}
            return Plant(**fields)
        every = 1.0 if self.mode_freq_scale is None else self.mode_freq_scale
        first = 1.0 if self.first_mode_scale is None else self.first_mode_scale
        zeta = 1.0 if self.zeta_scale is None else self.zeta_scale
        modes = tuple(
            mode.model_copy(
                update={
                    "freq_hz": mode.freq_hz * every * (first if index == 0 else 1.0),
                    "zeta": mode.zeta * zeta,
                }
            )
            for index, mode in enumerate(nominal.modes)
        )
        update = {
            "gain": nominal.gain * (1.0 if self.gain_scale is None else self.gain_scale),
            "modes": modes,
            "delay_s": nominal.delay_s + (0.0 if self.delay_add_s is None else self.delay_add_s),
            "variants": (),
            "frf": None,  # a change to a measured plant is a change to its model
        }
        return nominal.model_copy(update=update)


class Plant(PlantModel):
    """The nominal plant, the one the controller is designed on, and its variants."""

    variants: Annotated[tuple[PlantVariant, ...], ListOf, _at_most(MAX_VARIANTS, "variants")] = ()


class Damping(_Section):
    """NRC C_d(s) = k (s - wa)/(s + wa) [wl/(s + wl)], wa = n w1, wl = l w1 (Sec. III)."""

    n: Finite
    k: Finite | None = None
    gamma: Finite | None = None
    taming_l: Finite | None = None

    _n = field_validator("n")(_positive)
    _k = field_validator("k")(_positive)
    _gamma = field_validator("gamma")(_positive)
    _taming = field_validator("taming_l")(_positive)
    _ratios = field_validator("n", "taming_l")(_in_range(RATIO_MIN, RATIO_MAX))


class Notch(_Section):
    """N(s) = ((s/wN)^2 + s/(q_num wN) + 1) / ((s/wN)^2 + s/(q_den wN) + 1)."""

    freq_hz: Finite
    q_num: Finite
    q_den: Finite

    _checks = field_validator("freq_hz", "q_num", "q_den")(_positive)
    _q = field_validator("q_num", "q_den")(_in_range(RATIO_MIN, RATIO_MAX))

    @property
    def omega_rad_s(self) -> float:
        return 2.0 * math.pi * self.freq_hz


class Tracking(_Section):
    """C_t(s) = kp (1 + wi/s) prod N_i(s) wlp/(s + wlp) (Sec. IV-A, V-D)."""

    kp: Finite
    wi_hz: Finite = 0.0
    notches: Annotated[tuple[Notch, ...], ListOf, _at_most(MAX_NOTCHES, "notches")] = ()
    lowpass_hz: Finite | None = None
    integrator_limit: Finite | None = None

    _kp = field_validator("kp")(_positive)
    _kp_range = field_validator("kp")(_in_range(GAIN_MIN, GAIN_MAX))
    _lowpass = field_validator("lowpass_hz")(_positive)
    _limit = field_validator("integrator_limit")(_positive)

    @field_validator("wi_hz")
    @classmethod
    def _wi(cls, value: float) -> float:
        if value < 0.0:
            raise ValueError(f"must be >= 0 (0: no integrator), not {value!r}")
        return value

    @property
    def omega_i_rad_s(self) -> float:
        return 2.0 * math.pi * self.wi_hz

    @property
    def lowpass_rad_s(self) -> float | None:
        return None if self.lowpass_hz is None else 2.0 * math.pi * self.lowpass_hz


def _given(section: BaseModel, required: tuple[str, ...]) -> dict[str, Any]:
    """The keys a bank's override gives (its set fields); ``required`` must not be null."""
    given = {key: getattr(section, key) for key in section.model_fields_set}
    for key in required:
        if key in given and given[key] is None:
            raise ValueError(f"{key}: must be given a value, not null")
    return given


class BankDamping(_Section):
    """A bank's partial ``damping:``: the keys given replace the nominal's (k replaces
    gamma and gamma k: a bank gives its gain either way)."""

    n: Finite | None = None
    k: Finite | None = None
    gamma: Finite | None = None
    taming_l: Finite | None = None

    _positive = field_validator("n", "k", "gamma", "taming_l")(_positive)
    _ratios = field_validator("n", "taming_l")(_in_range(RATIO_MIN, RATIO_MAX))

    @model_validator(mode="after")
    def _values(self) -> BankDamping:
        _given(self, ("n",))
        return self


class BankTracking(_Section):
    """A bank's partial ``tracking:``: the keys given replace the nominal's (``notches``
    as a whole list)."""

    kp: Finite | None = None
    wi_hz: Finite | None = None
    notches: Annotated[tuple[Notch, ...], ListOf, _at_most(MAX_NOTCHES, "notches")] | None = None
    lowpass_hz: Finite | None = None
    integrator_limit: Finite | None = None

    _kp = field_validator("kp")(_positive)
    _kp_range = field_validator("kp")(_in_range(GAIN_MIN, GAIN_MAX))
    _lowpass = field_validator("lowpass_hz")(_positive)
    _limit = field_validator("integrator_limit")(_positive)

    @field_validator("wi_hz")
    @classmethod
    def _wi(cls, value: float | None) -> float | None:
        if value is not None and value < 0.0:
            raise ValueError(f"must be >= 0 (0: no integrator), not {value!r}")
        return value

    @model_validator(mode="after")
    def _values(self) -> BankTracking:
        _given(self, ("kp", "wi_hz", "notches"))
        return self


class Bank(_Section):
    """A run-time coefficient bank (extension, issue 17): a named partial ``damping:``
    and/or ``tracking:`` over the nominal design's. :meth:`resolve` makes it a design."""

    name: str
    damping: BankDamping = Field(default_factory=BankDamping)
    tracking: BankTracking = Field(default_factory=BankTracking)

    _name = field_validator("name")(_entry_name("bank 0, the nominal design's name"))

    @model_validator(mode="after")
    def _overrides(self) -> Bank:
        if not self.damping.model_fields_set and not self.tracking.model_fields_set:
            raise ValueError("give a damping: or tracking: override (e.g. damping: {n: 6.0})")
        return self

    def resolve(self, design: Design) -> Design:
        """The nominal design with this bank's overrides, without banks. The ranges of the
        result are :func:`check_design`'s."""
        damping = _given(self.damping, ())
        if "k" in damping and "gamma" not in damping:
            damping["gamma"] = None
        if "gamma" in damping and "k" not in damping:
            damping["k"] = None
        tracking = _given(self.tracking, ())
        update = {
            "damping": design.damping.model_copy(update=damping),
            "tracking": design.tracking.model_copy(update=tracking),
            "banks": (),
        }
        return design.model_copy(update=update)


class SectionDiscretization(_Section):
    """A per-section override of the discretization (extension)."""

    method: Method = "tustin"
    prewarp_hz: Finite | None = None

    _prewarp = field_validator("prewarp_hz")(_positive)


class Discretization(_Section):
    method: Method = "tustin"
    prewarp_hz: Finite | None = None
    sections: Annotated[dict[str, SectionDiscretization], _at_most(MAX_SECTIONS, "sections")] = (
        Field(default_factory=dict)
    )

    _prewarp = field_validator("prewarp_hz")(_positive)


class FormatSpec(_Section):
    """A LabVIEW FXP type <signed, word length, integer word length (incl. sign bit)>."""

    signed: bool = True
    word: int
    integer: int

    _word = field_validator("word")(_word_length)

    @field_validator("signed")
    @classmethod
    def _signed(cls, value: bool) -> bool:
        if value is not True:
            raise ValueError(
                "must be true (the generated ports and arithmetic are two's complement; "
                "for an offset-binary ADC or DAC, convert outside the controller core by "
                f"inverting the MSB), not {value!r}"
            )
        return value

    @field_validator("integer")
    @classmethod
    def _integer(cls, value: int, info: Any) -> int:
        word = info.data.get("word")
        if word is not None and value > word:
            raise ValueError(f"must be at most word ({word}), not {value!r}")
        if word is not None and value < -WORD_MAX:
            raise ValueError(f"must be at least {-WORD_MAX}, not {value!r}")
        return value

    @property
    def full_scale(self) -> float:
        """Largest magnitude of the format, 2^(integer - 1) for signed (value units)."""
        return 2.0 ** (self.integer - 1) if self.signed else 2.0**self.integer


class CoefficientSpec(_Section):
    word: int = 25

    _word = field_validator("word")(_word_length)


class SignalSpec(_Section):
    max_word: int = 48

    _word = field_validator("max_word")(_word_length)


class InputBounds(_Section):
    reference: Finite | None = None
    measured: Finite | None = None

    _bounds = field_validator("reference", "measured")(_positive)


def _default_format(word: int) -> FormatSpec:
    return FormatSpec(signed=True, word=word, integer=4)


class FixedPoint(_Section):
    reference: FormatSpec = Field(default_factory=lambda: _default_format(20))
    measured: FormatSpec = Field(default_factory=lambda: _default_format(20))
    command: FormatSpec = Field(default_factory=lambda: _default_format(16))
    coefficients: CoefficientSpec = Field(default_factory=CoefficientSpec)
    signals: SignalSpec = Field(default_factory=SignalSpec)
    input_bounds: InputBounds | None = None
    rounding: Annotated[Rounding, _mode_field(Rounding)] = Rounding.ROUND_HALF_EVEN
    overflow: Annotated[Overflow, _mode_field(Overflow)] = Overflow.SATURATE
    error_budget_lsb: Finite = 1.0
    nrc_structure: NrcStructure = "auto"

    _budget = field_validator("error_budget_lsb")(_positive)


class Vhdl(_Section):
    clock_hz: Finite = 40.0e6

    _clock = field_validator("clock_hz")(_positive)
    _clock_range = field_validator("clock_hz")(_in_range(CLOCK_MIN_HZ, CLOCK_MAX_HZ))


class Hardware(_Section):
    """The HDL's architecture and clock (extension, issue 15). ``architecture`` null: the
    shared-mac when it can be built and fits the sample period, else node-per-cycle;
    ``clock_hz`` null: ``vhdl.clock_hz`` (a different value in both is an error)."""

    architecture: Architecture | None = None
    clock_hz: Finite | None = None

    _clock = field_validator("clock_hz")(_positive)
    _clock_range = field_validator("clock_hz")(_in_range(CLOCK_MIN_HZ, CLOCK_MAX_HZ))


class Requirements(_Section):
    """What the design must achieve (extension, issue 16): minimums of the margins, the
    +-1/+-3 dB bandwidths of T_yr and the resonant damping ratio of the inner loop;
    maximums of the peaks of |T_yr| and |S_yn| and of the proven command error bound.
    Checked on the continuous, sampled-float and sampled-fixed loops (``nrcgen check``)."""

    gain_margin_db: Finite | None = None
    phase_margin_deg: Finite | None = None
    bandwidth_1db_hz: Finite | None = None
    bandwidth_3db_hz: Finite | None = None
    resonant_damping_ratio: Finite | None = None
    peak_tyr_db: Finite | None = None
    peak_syn_db: Finite | None = None
    error_bound_command_lsb: Finite | None = None

    _bandwidths = field_validator("bandwidth_1db_hz", "bandwidth_3db_hz")(_positive)
    _bound = field_validator("error_bound_command_lsb")(_positive)
    _phase = field_validator("phase_margin_deg")(_in_range(0.0, 180.0))
    _damping = field_validator("resonant_damping_ratio")(_in_range(0.0, 1.0))

    def given(self) -> dict[str, float]:
        """The requirements the design file sets, in the schema's order."""
        return {k: v for k, v in self.model_dump().items() if v is not None}


def _non_negative(value: float | None) -> float | None:
    if value is not None and not value >= 0:
        raise ValueError(f"must be >= 0, not {value!r}")
    return value


class Noise(_Section):
    """Sensor noise and a process disturbance in the closed-loop simulation (extension,
    issue 16): white and Gaussian, one value per sample, each level an rms or a one-sided
    density (rms = density sqrt(fs/2), fs = 1/T). The sensor noise (measured units) is
    added to the position before the ADC quantizes it (the controller sees it); the
    disturbance (command units) is added to the command at the plant input and held with it
    over the period. ``seed``: the generators (:func:`nrcgen.sim.noise.noise_samples`).
    Nothing given: no noise (``nrcgen simulate --closed-loop`` and Table I as without the
    section)."""

    sensor_rms: Finite | None = None
    sensor_density_per_sqrt_hz: Finite | None = None
    disturbance_rms: Finite | None = None
    disturbance_density_per_sqrt_hz: Finite | None = None
    seed: int = 0

    _levels = field_validator(
        "sensor_rms",
        "sensor_density_per_sqrt_hz",
        "disturbance_rms",
        "disturbance_density_per_sqrt_hz",
    )(_non_negative)

    @field_validator("seed")
    @classmethod
    def _seed(cls, value: int) -> int:
        if not 0 <= value < NOISE_SEED_LIMIT:
            raise ValueError(f"must be in [0, 2**63), not {value!r}")
        return value

    @property
    def declared(self) -> bool:
        """A level is given (zero included): the simulations show the figures with noise."""
        return any(
            value is not None
            for value in (
                self.sensor_rms,
                self.sensor_density_per_sqrt_hz,
                self.disturbance_rms,
                self.disturbance_density_per_sqrt_hz,
            )
        )

    def sensor_rms_at(self, sample_time_s: float) -> float:
        """The sensor noise's rms per sample (measured units; 0.0 when not given)."""
        return _rms(self.sensor_rms, self.sensor_density_per_sqrt_hz, sample_time_s)

    def disturbance_rms_at(self, sample_time_s: float) -> float:
        """The disturbance's rms per sample (command units; 0.0 when not given)."""
        return _rms(self.disturbance_rms, self.disturbance_density_per_sqrt_hz, sample_time_s)


def _rms(rms: float | None, density: float | None, sample_time_s: float) -> float:
    """White noise sampled at fs = 1/T: a one-sided density D over [0, fs/2] has the
    variance D^2 fs/2."""
    if rms is not None:
        return rms
    if density is not None:
        return density * math.sqrt(0.5 / sample_time_s)
    return 0.0


class Accept(_Section):
    """Explicit acceptance of designs nrcgen otherwise refuses (extension)."""

    unstable_inner_loop: bool = False
    latency_overrun: bool = False
    #: synthesis (``nrcgen synth``, ``build --synth``) found an Fmax below hardware.clock_hz
    fmax_shortfall: bool = False


class AnalysisOptions(_Section):
    """Options of the continuous analysis (extension)."""

    pade_order: int | None = None
    load_eta: Annotated[tuple[Finite, ...], ListOf, _at_most(MAX_LOAD_ETA, "values")] = (0.75, 0.5)
    target_bandwidth_hz: Finite | None = None

    _target = field_validator("target_bandwidth_hz")(_positive)

    @field_validator("pade_order")
    @classmethod
    def _pade(cls, value: int | None) -> int | None:
        if value is not None and not 1 <= value <= 10:
            raise ValueError(f"must be in 1..10 or null (automatic), not {value!r}")
        return value

    @field_validator("load_eta")
    @classmethod
    def _eta(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        for eta in value:
            if not 0.0 < eta <= 1.0:
                raise ValueError(f"every value must be in (0, 1], not {eta!r}")
            if eta < LOAD_ETA_MIN:
                raise ValueError(f"every value must be in [{LOAD_ETA_MIN:g}, 1], not {eta!r}")
        return value


class Design(_Section):
    """The whole design file; the one immutable object that flows through every stage."""

    name: str
    description: str = ""
    sample_time_s: Finite
    plant: Plant
    damping: Damping
    tracking: Tracking
    discretization: Discretization = Field(default_factory=Discretization)
    fixed_point: FixedPoint = Field(default_factory=FixedPoint)
    targets: Annotated[tuple[Target, ...], ListOf] = ("c", "vhdl")
    vhdl: Vhdl = Field(default_factory=Vhdl)
    hardware: Hardware = Field(default_factory=Hardware)
    requirements: Requirements = Field(default_factory=Requirements)
    noise: Noise = Field(default_factory=Noise)
    accept: Accept = Field(default_factory=Accept)
    analysis: AnalysisOptions = Field(default_factory=AnalysisOptions)
    banks: Annotated[tuple[Bank, ...], ListOf, _at_most(MAX_BANKS, "banks")] = ()

    @model_validator(mode="before")
    @classmethod
    def _one_clock(cls, data: Any) -> Any:
        """A clock given in hardware.clock_hz only is vhdl.clock_hz too: the design (and
        its canonical dump, which a build's verify and synth reload) holds one clock."""
        if not isinstance(data, dict):
            return data
        hardware, vhdl = data.get("hardware"), data.get("vhdl")
        if not isinstance(hardware, dict) or not isinstance(vhdl, dict | None):
            return data
        clock = hardware.get("clock_hz")
        if isinstance(clock, int | float) and not isinstance(clock, bool):
            if vhdl is None or "clock_hz" not in vhdl:
                return {**data, "vhdl": {**(vhdl or {}), "clock_hz": clock}}
        return data

    _ts = field_validator("sample_time_s")(_positive)
    _ts_range = field_validator("sample_time_s")(_in_range(SAMPLE_TIME_MIN_S, SAMPLE_TIME_MAX_S))

    @field_validator("name")
    @classmethod
    def _name(cls, value: str) -> str:
        problem = identifier_problem(value)
        if problem is not None:
            raise ValueError(problem)
        return value

    @field_validator("targets")
    @classmethod
    def _targets(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if not value:
            raise ValueError("must name at least one of 'c', 'vhdl', 'verilog', not []")
        if len(set(value)) != len(value):
            raise ValueError(f"must not repeat a target, not {list(value)!r}")
        return value

    # Derived quantities (rad/s inside) -------------------------------------------------
    @property
    def clock_hz(self) -> float:
        """The FPGA clock: hardware.clock_hz, else vhdl.clock_hz (40 MHz by default)."""
        if self.hardware.clock_hz is not None:
            return self.hardware.clock_hz
        return self.vhdl.clock_hz

    @property
    def clock_key(self) -> str:
        """Where the design file gives the clock (the field a clock error names)."""
        return "vhdl.clock_hz" if self.hardware.clock_hz is None else "hardware.clock_hz"

    @property
    def nyquist_hz(self) -> float:
        return 0.5 / self.sample_time_s

    @property
    def on_model(self) -> Design:
        """The design with its plant's model only (:attr:`PlantModel.model`)."""
        if self.plant.frf is None:
            return self
        return self.model_copy(update={"plant": self.plant.model})

    @property
    def omega_a_rad_s(self) -> float:
        """NRC corner wa = n w1 (Eq. NMPC_n_eq)."""
        return self.damping.n * self.plant.omega_1_rad_s

    @property
    def omega_l_rad_s(self) -> float | None:
        """Tamed-NRC low-pass corner wl = l w1, or None (untamed)."""
        l_factor = self.damping.taming_l
        return None if l_factor is None else l_factor * self.plant.omega_1_rad_s

    @property
    def gamma(self) -> float:
        """gamma = k |G(0)| (Eq. NMPC_Gain_Eq); |G(0)| = plant.gain by construction."""
        if self.damping.gamma is not None:
            return self.damping.gamma
        assert self.damping.k is not None
        return self.damping.k * self.plant.gain

    @property
    def k(self) -> float:
        """NRC gain k = gamma / |G(0)|."""
        if self.damping.k is not None:
            return self.damping.k
        assert self.damping.gamma is not None
        return self.damping.gamma / self.plant.gain

    @property
    def section_names(self) -> tuple[str, ...]:
        """Names of the controller sections, in cascade order (tracker, then damping)."""
        names = ["pi", *(f"notch{i}" for i in range(len(self.tracking.notches)))]
        if self.tracking.lowpass_hz is not None:
            names.append("lowpass")
        names.append("nrc")
        if self.damping.taming_l is not None:
            names.append("nrc_taming")
        return tuple(names)

    def section_discretization(self, section: str) -> tuple[Method, float | None]:
        """(method, prewarp in rad/s or None) of one section: its override or the default."""
        spec: SectionDiscretization | Discretization = self.discretization.sections.get(
            section, self.discretization
        )
        prewarp = spec.prewarp_hz
        return spec.method, None if prewarp is None else 2.0 * math.pi * prewarp

    @property
    def gamma_is_one(self) -> bool:
        """The paper's tuning gamma = 1: the inner loop has a pole at s = 0."""
        return abs(self.gamma - 1.0) <= GAMMA_ONE_TOLERANCE


def key_text(key: Any) -> str:
    """A key of the file as it goes into a message: quoted and escaped unless plain ASCII
    (a key may hold a line break, a terminal escape or a look-alike letter)."""
    text = str(key)
    return text if text.isascii() and text.isprintable() else ascii(text)


def _design_frequencies(design: Design) -> list[tuple[str, float]]:
    """Every frequency (Hz) of the design with its YAML path, for the Nyquist check."""
    freqs: list[tuple[str, float]] = []
    for index, mode in enumerate(design.plant.modes):
        freqs.append((f"plant.modes[{index}].freq_hz", mode.freq_hz))
    if design.plant.actuator_hz is not None:
        freqs.append(("plant.actuator_hz", design.plant.actuator_hz))
    f1 = design.plant.modes[0].freq_hz
    freqs.append(("damping.n", design.damping.n * f1))
    if design.damping.taming_l is not None:
        freqs.append(("damping.taming_l", design.damping.taming_l * f1))
    if design.tracking.wi_hz > 0:
        freqs.append(("tracking.wi_hz", design.tracking.wi_hz))
    for index, notch in enumerate(design.tracking.notches):
        freqs.append((f"tracking.notches[{index}].freq_hz", notch.freq_hz))
    if design.tracking.lowpass_hz is not None:
        freqs.append(("tracking.lowpass_hz", design.tracking.lowpass_hz))
    if design.discretization.prewarp_hz is not None:
        freqs.append(("discretization.prewarp_hz", design.discretization.prewarp_hz))
    for name, spec in design.discretization.sections.items():
        if spec.prewarp_hz is not None:
            freqs.append((f"discretization.sections.{name}.prewarp_hz", spec.prewarp_hz))
    if design.analysis.target_bandwidth_hz is not None:
        freqs.append(("analysis.target_bandwidth_hz", design.analysis.target_bandwidth_hz))
    return freqs


def _states_problem(design: Design, plant: Plant, path: str) -> str | None:
    """The sampled plant's state count within MAX_PLANT_STATES (``path``: the delay's)."""
    delay_samples = plant.delay_s / design.sample_time_s
    others = 2 * len(plant.modes) + (plant.actuator_hz is not None) + 1
    if others + delay_samples > MAX_PLANT_STATES:  # compared as a float: no int(1e300)
        most = (MAX_PLANT_STATES - others) * design.sample_time_s
        return (
            f"{path}: must be at most {most:g} s ({MAX_PLANT_STATES - others} samples "
            f"of sample_time_s {design.sample_time_s:g}: the sampled plant has a state per "
            f"sample, at most {MAX_PLANT_STATES} states), not {plant.delay_s:g} s "
            f"({delay_samples:.4g} samples)"
        )
    return None


def _weights_problem(plant: Plant, path: str) -> str | None:
    weights = sum(mode.weight for mode in plant.modes)
    if not weights > 0:
        return f"{path}: the weights must sum to > 0 (G(0) = gain), not {weights!r}"
    magnitude = sum(abs(mode.weight) for mode in plant.modes)
    if weights < WEIGHT_SUM_MIN_FRACTION * magnitude:
        return (
            f"{path}: the weights must sum to at least {WEIGHT_SUM_MIN_FRACTION:g} of "
            f"the sum of their magnitudes ({magnitude:g}; the residues are divided by the "
            f"sum), not {weights!r}"
        )
    return None


def _measured_problem(design: Design, plant: PlantModel, at: str) -> str | None:
    """A measured plant's data covers the analysed band: up to Nyquist, and from a tenth
    of its first mode (None: no data, or it does)."""
    frf = plant.frf
    if frf is None:
        return None
    nyquist = design.nyquist_hz
    first, last = frf.points.freq_hz[0], frf.points.freq_hz[-1]
    lowest_needed = MEASURED_LOW_END_FRACTION * plant.modes[0].freq_hz
    if last < nyquist:
        return (
            f"{at}: the analysis needs the response up to Nyquist ({nyquist:g} Hz "
            f"for sample_time_s {design.sample_time_s:g}); the data ends at {last:g} Hz"
        )
    if first > lowest_needed:
        return (
            f"{at}: the analysis needs the response from {lowest_needed:g} Hz "
            f"({MEASURED_LOW_END_FRACTION:g} x the first mode, for G(0) and the loops "
            f"below crossover); the data starts at {first:g} Hz"
        )
    return None


def _variant_problem(design: Design, index: int, variant: PlantVariant) -> str | None:
    """A variant's plant within the nominal plant's limits: frequencies in the analysed
    band, damping ratios in (0, 1), the gain's range, a delay >= 0, the state count."""
    at = f"plant.variants[{index}]"
    plant = variant.resolve(design.plant)
    nyquist, lowest = design.nyquist_hz, FREQUENCY_MIN_FRACTION * design.nyquist_hz
    band = (
        f"[{lowest:g}, {nyquist:g}) Hz (below Nyquist for sample_time_s {design.sample_time_s:g})"
    )
    if variant.plant is not None:
        freqs = [(f"modes[{i}].freq_hz", mode.freq_hz) for i, mode in enumerate(plant.modes)]
        if plant.actuator_hz is not None:
            freqs.append(("actuator_hz", plant.actuator_hz))
        for key, freq in freqs:
            if not lowest <= freq < nyquist:
                return f"{at}.plant.{key}: must be in {band}, not {freq:g} Hz"
        return (
            _states_problem(design, plant, f"{at}.plant.delay_s")
            or _weights_problem(plant, f"{at}.plant.modes")
            or _measured_problem(design, plant, f"{at}.plant.frf")
        )
    changes = variant.changes()
    frequency_key = next(
        (key for key in ("first_mode_scale", "mode_freq_scale") if key in changes), None
    )
    for mode_index, mode in enumerate(plant.modes):
        if frequency_key is not None and not lowest <= mode.freq_hz < nyquist:
            return (
                f"{at}.{frequency_key}: puts plant.modes[{mode_index}] at {mode.freq_hz:g} Hz, "
                f"which must be in {band}"
            )
        if "zeta_scale" in changes and not 0.0 < mode.zeta < 1.0:
            return (
                f"{at}.zeta_scale: makes plant.modes[{mode_index}].zeta {mode.zeta:g}, "
                f"which must be in (0, 1)"
            )
    if "gain_scale" in changes and not GAIN_MIN <= plant.gain <= GAIN_MAX:
        return (
            f"{at}.gain_scale: makes plant.gain {plant.gain:g}, which must be in "
            f"[{GAIN_MIN:g}, {GAIN_MAX:g}]"
        )
    if "delay_add_s" in changes:
        if plant.delay_s < 0.0:
            return f"{at}.delay_add_s: makes plant.delay_s {plant.delay_s:g}, which must be >= 0"
        return _states_problem(design, plant, f"{at}.delay_add_s")
    return None


def _variants_problem(design: Design) -> str | None:
    """Unique names, and each variant's plant within the limits (:func:`_variant_problem`)."""
    seen: set[str] = set()
    for index, variant in enumerate(design.plant.variants):
        if variant.name in seen:
            return (
                f"plant.variants[{index}].name: must be unique among the variants, not "
                f"{variant.name!r} again"
            )
        seen.add(variant.name)
        problem = _variant_problem(design, index, variant)
        if problem is not None:
            return problem
    return None


def _structure(design: Design) -> dict[str, object]:
    """What a bank must keep: the sections of the one datapath every bank shares."""
    return {
        "tracking.notches": len(design.tracking.notches),
        "tracking.lowpass_hz": design.tracking.lowpass_hz is not None,
        "tracking.wi_hz": design.tracking.wi_hz > 0,
        "damping.taming_l": design.damping.taming_l is not None,
    }


def _banks_problem(design: Design) -> str | None:
    """Unique bank names; each bank keeps the nominal's sections (one datapath) and its
    resolved design passes :func:`check_design`."""
    seen: set[str] = set()
    nominal = _structure(design)
    what = {
        "tracking.notches": "the number of notches",
        "tracking.lowpass_hz": "the low-pass",
        "tracking.wi_hz": "the integrator (wi_hz > 0)",
        "damping.taming_l": "the taming low-pass",
    }

    def shown(value: object) -> str:
        return str(value) if not isinstance(value, bool) else ("present" if value else "absent")

    for index, bank in enumerate(design.banks):
        at = f"banks[{index}]"
        if bank.name in seen:
            return f"{at}.name: must be unique among the banks, not {bank.name!r} again"
        seen.add(bank.name)
        resolved = bank.resolve(design)
        for key, value in _structure(resolved).items():
            if value != nominal[key]:
                return (
                    f"{at}.{key}: bank {bank.name!r} changes {what[key]} ({shown(value)}, "
                    f"the nominal's {shown(nominal[key])}): every bank shares the nominal's "
                    "sections (one datapath)"
                )
        problem = check_design(resolved)
        if problem is not None:
            if problem.startswith(("damping", "tracking")):
                return f"{at}.{problem} (bank {bank.name!r})"
            return f"{at} ({bank.name!r}): {problem}"
    return None


def check_design(design: Design) -> str | None:
    """Cross-field rules; returns ``yaml.path: reason`` for the first one broken."""
    clock = design.hardware.clock_hz
    if clock is not None and "clock_hz" in design.vhdl.model_fields_set:
        if clock != design.vhdl.clock_hz:
            return (
                f"hardware.clock_hz: {clock:g} differs from vhdl.clock_hz "
                f"{design.vhdl.clock_hz:g} (give the clock once, in hardware.clock_hz)"
            )
    nyquist = design.nyquist_hz
    lowest = FREQUENCY_MIN_FRACTION * nyquist
    for path, freq in _design_frequencies(design):
        derived = path in ("damping.n", "damping.taming_l")
        what = f"puts a corner at {freq:g} Hz, which" if derived else "must be"
        verb = " must be" if derived else ""
        if freq >= nyquist:
            return (
                f"{path}: {what}{verb} below Nyquist ({nyquist:g} Hz for sample_time_s "
                f"{design.sample_time_s:g}), not {freq:g} Hz"
            )
        if freq < lowest:
            return (
                f"{path}: {what}{verb} at least {FREQUENCY_MIN_FRACTION:g} x Nyquist "
                f"({lowest:g} Hz for sample_time_s {design.sample_time_s:g}), not {freq:g} Hz"
            )
    problem = _measured_problem(design, design.plant, "plant.frf")
    if problem is not None:
        return problem
    corner = design.damping.n * design.plant.modes[0].freq_hz
    if corner < NRC_CORNER_MIN_FRACTION * nyquist:
        return (
            f"damping.n: puts the NRC corner at {corner:g} Hz, which must be at least "
            f"{NRC_CORNER_MIN_FRACTION:g} x Nyquist ({NRC_CORNER_MIN_FRACTION * nyquist:g} Hz "
            f"for sample_time_s {design.sample_time_s:g}), not {corner:g} Hz"
        )
    problem = _states_problem(design, design.plant, "plant.delay_s")
    if problem is not None:
        return problem
    damping = design.damping
    if (damping.k is None) == (damping.gamma is None):
        which = "both" if damping.k is not None else "neither"
        return f"damping: give exactly one of k and gamma, not {which}"
    problem = _weights_problem(design.plant, "plant.modes")
    if problem is not None:
        return problem
    problem = _variants_problem(design)
    if problem is not None:
        return problem
    which = "gamma" if damping.gamma is not None else "k"
    if design.gamma < GAMMA_MIN:
        return (
            f"damping.{which}: gamma = k*|G(0)| must be at least {GAMMA_MIN:g} (below, "
            f"the NRC does not damp), not {design.gamma:.6g}"
        )
    if design.gamma > 1.0 + GAMMA_ONE_TOLERANCE and not design.accept.unstable_inner_loop:
        return (
            f"damping.{which}: gamma = k*|G(0)| must be <= 1 (above 1 the inner loop is "
            f"unstable; set accept.unstable_inner_loop: true to accept it), "
            f"not {design.gamma:.6g}"
        )
    if design.gamma > GAMMA_MAX_ACCEPTED:
        return (
            f"damping.{which}: gamma = k*|G(0)| must be at most {GAMMA_MAX_ACCEPTED:g} "
            f"(even with accept.unstable_inner_loop), not {design.gamma:.6g}"
        )
    if design.discretization.prewarp_hz is not None and design.discretization.method != "tustin":
        return (
            "discretization.prewarp_hz: must be null unless method is 'tustin', "
            f"not {design.discretization.prewarp_hz!r} with {design.discretization.method!r}"
        )
    known = design.section_names
    for name, spec in design.discretization.sections.items():
        if name not in known:
            return (
                f"discretization.sections.{key_text(name)}: unknown section {name!r}; "
                f"this design's sections: {', '.join(known)}"
            )
        if spec.prewarp_hz is not None and spec.method != "tustin":
            return (
                f"discretization.sections.{name}.prewarp_hz: must be null unless method is "
                f"'tustin', not {spec.prewarp_hz!r} with {spec.method!r}"
            )
    structure = design.fixed_point.nrc_structure
    if structure == "allpass" and design.section_discretization("nrc")[0] == "zoh":
        return (
            "fixed_point.nrc_structure: must be 'auto', 'split' or 'df1' with method 'zoh' "
            "(the ZOH NRC is not an all-pass), not 'allpass'"
        )
    noise = design.noise
    for signal in ("sensor", "disturbance"):
        if getattr(noise, f"{signal}_rms") is not None and (
            getattr(noise, f"{signal}_density_per_sqrt_hz") is not None
        ):
            return (
                f"noise.{signal}_density_per_sqrt_hz: give at most one of "
                f"noise.{signal}_rms and noise.{signal}_density_per_sqrt_hz, not both"
            )
    limit = design.tracking.integrator_limit
    if limit is not None and design.tracking.wi_hz == 0:
        return f"tracking.integrator_limit: must be null without an integrator, not {limit!r}"
    bounds = design.fixed_point.input_bounds
    if bounds is not None:
        for key in ("reference", "measured"):
            bound = getattr(bounds, key)
            full = getattr(design.fixed_point, key).full_scale
            if bound is not None and bound > full:
                return (
                    f"fixed_point.input_bounds.{key}: must be at most the {key} format's "
                    f"full scale ({full:g}), not {bound!r}"
                )
            fmt = getattr(design.fixed_point, key)
            lsb = 2.0 ** (fmt.integer - fmt.word)
            if bound is not None and bound < lsb:
                return (
                    f"fixed_point.input_bounds.{key}: must be at least one LSB of the {key} "
                    f"format ({lsb:g}), not {bound!r}"
                )
    return _banks_problem(design)
