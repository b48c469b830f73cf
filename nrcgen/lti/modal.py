"""A plant from python-control (issue 16, item 3): a ``StateSpace`` or ``TransferFunction``
in the schema's modal form, a ``FrequencyResponseData`` as a measured plant, and back.

The modal form (Sec. I-A) is G(s) = [sum_m r_m wm^2/(s^2 + 2 zeta_m wm s + wm^2)]
x wact/(s + wact) x e^{-s tau}. A system is taken when it is exactly that: its poles are
complex pairs (the modes, ordered by frequency: the first is the one the NRC is tuned to)
and at most one real pole (the actuator), it is strictly proper, and the residues r_m
(a linear least-squares solve given the poles) reproduce its response to
:data:`EXACT_TOLERANCE` on a grid around every pole. Anything else (zeros the form cannot
place, real poles besides the actuator, a feedthrough) is refused in one line: such a plant
goes in as its frequency response (a ``FrequencyResponseData``), and the modal model is then
fitted to it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import ValidationError

from nrcgen.design.frf import MeasuredResponse
from nrcgen.design.schema import Design, Plant, check_design
from nrcgen.errors import DesignError
from nrcgen.lti.plant import plant_ss
from nrcgen.lti.system import LTI

#: Largest relative difference of the modal form's response from the system's (a transfer
#: function's polynomial coefficients place a 9th-order plant's poles to about 1e-9).
EXACT_TOLERANCE = 1e-6
#: Grid of the exactness check: this many points per pole, over 1e-3 .. 1e3 x its frequency.
POINTS_PER_POLE = 200


def _refuse(reason: str) -> DesignError:
    return DesignError(
        f"plant: not the modal form of the design file: {reason}; pass its frequency "
        "response (a control.FrequencyResponseData) to fit the modal model to it"
    )


def modal_plant(system: LTI, delay_s: float = 0.0) -> Plant:
    """The schema's :class:`Plant` that is ``system`` times e^{-s tau} (the module
    docstring); a DesignError when the system is not of that form."""
    if system.dt is not None:
        raise _refuse("a discrete system (the plant is continuous)")
    if system.d != 0.0:
        raise _refuse(f"a feedthrough d = {system.d!r} (the form is strictly proper)")
    poles = np.linalg.eigvals(system.a)
    scale = float(np.max(np.abs(poles))) if poles.size else 1.0
    real = [complex(p) for p in poles if abs(p.imag) <= 1e-9 * scale]
    pairs = [complex(p) for p in poles if p.imag > 1e-9 * scale]
    if len(real) > 1:
        raise _refuse(f"{len(real)} real poles (the actuator is one)")
    if not pairs:
        raise _refuse("no resonance (no complex pole pair)")
    if any(p.real >= 0 for p in [*real, *pairs]):
        raise _refuse("an unstable or undamped pole (a piezo stage is stable)")
    pairs.sort(key=abs)
    freqs_rad_s = [abs(p) for p in pairs]
    zetas = [-p.real / abs(p) for p in pairs]
    actuator_rad_s = -real[0].real if real else None

    w = np.concatenate(
        [np.logspace(math.log10(f) - 3, math.log10(f) + 3, POINTS_PER_POLE) for f in freqs_rad_s]
    )
    s = 1j * w
    lag = 1.0 if actuator_rad_s is None else actuator_rad_s / (s + actuator_rad_s)
    basis = np.column_stack(
        [
            lag * wm**2 / (s**2 + 2.0 * z * wm * s + wm**2)
            for wm, z in zip(freqs_rad_s, zetas, strict=True)
        ]
    )
    target = system.at(s)
    weight = 1.0 / np.abs(target)
    stacked = np.vstack([(basis * weight[:, None]).real, (basis * weight[:, None]).imag])
    rhs = np.concatenate([(target * weight).real, (target * weight).imag])
    residues, *_ = np.linalg.lstsq(stacked, rhs, rcond=None)
    error = float(np.max(np.abs(basis @ residues - target) / np.abs(target)))
    if not error <= EXACT_TOLERANCE:
        raise _refuse(
            f"its response differs from the closest modal form by {error:.3g} (relative; "
            f"at most {EXACT_TOLERANCE:g}): it has zeros the form cannot place"
        )
    gain = float(np.sum(residues))
    if not gain > 0 or residues[0] == 0:
        raise _refuse(f"G(0) = {gain!r}, first residue {residues[0]!r} (the form needs both > 0)")
    mode_data = [  # weights relative to the first mode's residue, as the examples give them
        {"freq_hz": wm / (2.0 * math.pi), "zeta": z, "weight": float(r / residues[0])}
        for wm, z, r in zip(freqs_rad_s, zetas, residues, strict=True)
    ]
    data: dict[str, Any] = {"gain": gain, "modes": mode_data, "delay_s": float(delay_s)}
    if actuator_rad_s is not None:
        data["actuator_hz"] = actuator_rad_s / (2.0 * math.pi)
    return Plant.model_validate(_floats(data))


def _floats(data: Any) -> Any:
    """Tuples for lists and plain floats (the strict schema's input)."""
    if isinstance(data, dict):
        return {key: _floats(value) for key, value in data.items()}
    if isinstance(data, list | tuple):
        return tuple(_floats(value) for value in data)
    return float(data) if isinstance(data, float | np.floating) else data


def plant_from_control(system: Any, delay_s: float = 0.0, **fit: Any) -> Plant:
    """A :class:`Plant` from a python-control system (imported here): a ``StateSpace`` or
    ``TransferFunction`` in the modal form (:func:`modal_plant`; ``delay_s`` its delay),
    or a ``FrequencyResponseData``: a measured plant (``plant.frf``, its delay in the data),
    its model fitted as the design file's ``plant.fit`` says (``fit``: its keys). Data or
    a fit the schema refuses: one-line :class:`DesignError`."""
    import control

    if isinstance(system, control.FrequencyResponseData):
        if system.ninputs != 1 or system.noutputs != 1:
            raise DesignError(f"plant: a SISO response, not {system.noutputs}x{system.ninputs}")
        if delay_s:
            raise DesignError("plant: a measured response's delay is in its data (delay_s 0)")
        response = np.asarray(system.frdata if hasattr(system, "frdata") else system.fresp)
        response = response.reshape(-1)
        freq_hz = np.asarray(system.omega, dtype=float) / (2.0 * math.pi)
        points = MeasuredResponse(
            tuple(map(float, freq_hz)),
            tuple(map(float, response.real)),
            tuple(map(float, response.imag)),
        )
        try:
            return Plant.model_validate({"frf": {"points": points}, "fit": fit})
        except ValidationError as exc:  # the data or their fit refused: one line
            error = exc.errors(include_url=False)[0]
            where = ".".join(["plant", *map(str, error["loc"])])
            message = str(error["msg"]).removeprefix("Value error, ")
            raise DesignError(f"{where}: {message}") from None
    return modal_plant(LTI.from_control(system), delay_s)


def plant_to_control(plant: Plant) -> tuple[Any, float]:
    """The plant's model as a ``control.StateSpace`` (python-control imported here) without
    its delay, and the delay (s): python-control has no pure delay in a state space."""
    model = plant.model_copy(update={"delay_s": 0.0, "frf": None})
    return plant_ss(model, 0).to_control(), plant.delay_s


def design_with_plant(design: Design, plant: Any, delay_s: float = 0.0, **fit: Any) -> Design:
    """``design`` with another plant: a :class:`Plant`, or a python-control system
    (:func:`plant_from_control`); the design's rules are checked again (one-line
    DesignError), and a gamma given in the design keeps gamma (k = gamma / G(0))."""
    if not isinstance(plant, Plant):
        plant = plant_from_control(plant, delay_s, **fit)
    changed = design.model_copy(update={"plant": plant})
    problem = check_design(changed)
    if problem is not None:
        raise DesignError(f"plant: {problem}")
    return changed
