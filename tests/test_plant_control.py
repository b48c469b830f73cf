"""A plant from python-control (issue 16, item 3): StateSpace / TransferFunction in the
modal form both ways exact to 1e-9, systems outside the form refused in one line, and a
design with such a plant analysed as the design file's."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

import nrcgen
from nrcgen.analysis.continuous import analyze
from nrcgen.design.schema import Mode, Plant
from nrcgen.errors import DesignError
from nrcgen.lti.plant import plant_response
from nrcgen.lti.system import LTI
from tests.conftest import design_from, example_dict


def _random_plant(seed: int) -> Plant:
    rng = np.random.default_rng(seed)
    count = int(rng.integers(1, 5))
    freqs = np.sort(rng.uniform(200.0, 5000.0, count))
    modes = [
        {
            "freq_hz": float(f),
            "zeta": float(rng.uniform(0.005, 0.08)),
            "weight": 1.0 if i == 0 else float(rng.uniform(-0.3, 0.5)),
        }
        for i, f in enumerate(freqs)
    ]
    data = {"gain": float(rng.uniform(0.1, 5.0)), "modes": modes, "delay_s": 1e-4}
    if rng.random() < 0.7:
        data["actuator_hz"] = float(rng.uniform(500.0, 8000.0))
    return Plant.model_validate({**data, "modes": tuple(Mode.model_validate(m) for m in modes)})


def _close(a: float, b: float, rel: float = 1e-9) -> bool:
    return abs(a - b) <= rel * abs(b)


@pytest.mark.parametrize("seed", range(8))
def test_a_modal_plant_round_trips_through_python_control(seed: int) -> None:
    plant = _random_plant(seed)
    system, delay = nrcgen.plant_to_control(plant)
    assert isinstance(system, control.StateSpace) and delay == plant.delay_s
    # a state space exactly; a transfer function's polynomials cost digits (python-control's)
    for given, rel in ((system, 1e-9), (control.tf(system), 1e-5)):
        back = nrcgen.plant_from_control(given, delay)
        assert _close(back.gain, plant.gain, rel) and back.delay_s == plant.delay_s
        assert (back.actuator_hz is None) == (plant.actuator_hz is None)
        if plant.actuator_hz is not None:
            assert back.actuator_hz is not None
            assert _close(back.actuator_hz, plant.actuator_hz, rel)
        assert len(back.modes) == len(plant.modes)
        for mode, original in zip(back.modes, plant.modes, strict=True):
            assert _close(mode.freq_hz, original.freq_hz, rel)
            assert _close(mode.zeta, original.zeta, rel)
            assert abs(mode.weight - original.weight) <= rel * max(1.0, abs(original.weight))


def test_a_system_in_the_modal_form_comes_back_with_its_response() -> None:
    """A python-control system built by hand (not by nrcgen): two modes and a lag as a
    transfer function; the plant's response equals python-control's to 1e-9."""
    w1, w2, wa = 2 * math.pi * 700.0, 2 * math.pi * 1900.0, 2 * math.pi * 1200.0
    m1 = control.tf([0.4 * w1**2], [1, 2 * 0.02 * w1, w1**2])
    m2 = control.tf([0.1 * w2**2], [1, 2 * 0.01 * w2, w2**2])
    system = (m1 + m2) * control.tf([wa], [1, wa])
    plant = nrcgen.plant_from_control(system, 5e-5)
    w = 2 * math.pi * np.logspace(0, 4.3, 400)
    theirs = np.asarray(system(1j * w)).reshape(-1) * np.exp(-1j * w * 5e-5)
    ours = plant_response(plant, w)
    assert np.max(np.abs(ours / theirs - 1.0)) <= 1e-9
    assert _close(plant.gain, 0.5) and _close(plant.modes[1].weight, 0.25)


@pytest.mark.parametrize(
    ("system", "words"),
    [
        (control.tf([1, 2], [1, 0.1, 100]), "zeros the form cannot place"),
        (control.tf([1], [1, 3, 2]), "2 real poles"),
        (control.tf([1], [1, 0, 100]), "unstable or undamped"),
        (control.tf([1, 0, 100], [1, 0.1, 100]), "feedthrough"),
        (control.tf([1], [1, 0.1, 100], 1e-4), "discrete"),
        (control.tf([1], [1, 5]), "no resonance"),
    ],
)
def test_a_system_outside_the_form_is_refused_in_one_line(system: object, words: str) -> None:
    with pytest.raises(DesignError) as info:
        nrcgen.plant_from_control(system)
    message = str(info.value)
    assert "\n" not in message and message.startswith("plant: not the modal form")
    assert words in message


def test_a_design_with_a_python_control_plant_is_the_design_files() -> None:
    design = design_from(example_dict())
    system, delay = nrcgen.plant_to_control(design.plant)
    again = nrcgen.design_with_plant(design, system, delay)
    a, b = analyze(design), analyze(again)
    assert math.isclose(a.outer_loop.gain_margin_db, b.outer_loop.gain_margin_db, rel_tol=1e-8)
    assert math.isclose(a.outer_loop.phase_margin_deg, b.outer_loop.phase_margin_deg, rel_tol=1e-8)
    lti = LTI.from_control(system)
    assert lti.order == 2 * len(design.plant.modes) + 1
    fast = control.tf([1.0], [1.0, 2 * 0.01 * 2e5, 4e10])  # a mode above Nyquist
    with pytest.raises(DesignError, match=r"^plant: plant\.modes\[0\]\.freq_hz: must be below"):
        nrcgen.design_with_plant(design, fast * 4e10)
