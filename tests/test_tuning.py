"""Tuning helpers against the paper's closed forms (Sec. IV-A-1, ERRATA 7 and 10)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nrcgen.analysis import continuous as analysis
from nrcgen.analysis import tuning
from tests.conftest import one_mode_design


@pytest.mark.parametrize("nu", [0.7, 0.9, 1.33, 2.0, 3.0])
def test_n_range_edges_have_exactly_60_degrees(nu: float) -> None:
    n_range = tuning.n_range_for_phase_margin(nu, 60.0)
    assert n_range is not None
    lo, hi = n_range
    assert tuning.ideal_phase_margin_deg(hi, nu) == pytest.approx(60.0, abs=1e-9)
    if nu * nu < 0.5:  # 1 - 2 nu^2 > 0: a lower edge above n = 0 (nu = 0.7: n = 0.054)
        assert lo > 0
        assert tuning.ideal_phase_margin_deg(lo, nu) == pytest.approx(60.0, abs=1e-9)
        assert tuning.ideal_phase_margin_deg(lo * 0.99, nu) < 60.0
    else:  # the denominator of tan PM is negative near n = 0: PM > 90 deg there
        assert lo == 0.0
        assert tuning.ideal_phase_margin_deg(1e-6, nu) > 90.0
    for n in np.linspace(max(lo, 1e-3) * 1.001, hi * 0.999, 7):
        assert tuning.ideal_phase_margin_deg(n, nu) >= 60.0
    assert tuning.ideal_phase_margin_deg(hi * 1.01, nu) < 60.0


def test_tan_pm_closed_form() -> None:
    """tan PM = 2 n nu^3 / (n^2 nu^2 - 2 nu^2 + 1) where the denominator is positive."""
    for n, nu in [(2.2, 1.33), (3.0, 2.0), (8.0, 2.5)]:
        expected = math.degrees(math.atan(2 * n * nu**3 / (n * n * nu * nu - 2 * nu * nu + 1)))
        assert tuning.ideal_phase_margin_deg(n, nu) == pytest.approx(expected, abs=1e-9)


def test_paper_tuning_point_is_at_60_degrees() -> None:
    """The paper's nu ~ 1.33 with n = 2.2 sits on the PM = 60 deg edge (1.75 ~ sqrt 3)."""
    assert tuning.ideal_phase_margin_deg(2.2, 1.33) == pytest.approx(60.0, abs=0.5)


def test_ideal_pm_matches_the_loop_frequency_response() -> None:
    """The closed form against the numerical L of an (almost) undamped one-mode design."""
    n, nu = 2.2, 1.33
    design = one_mode_design(n=n, zeta=1e-9, gamma=1.0, tracking={"kp": 1.0})
    wb = design.plant.omega_1_rad_s / nu
    kp = tuning.kp_for_bandwidth(design, wb)["kp_paper"]
    design = one_mode_design(n=n, zeta=1e-9, gamma=1.0, tracking={"kp": kp})
    loop = analysis.loop_responses(design, np.array([wb]))["L"][0]
    assert abs(loop) == pytest.approx(1.0, rel=1e-12)
    pm = 180.0 + math.degrees(np.angle(loop))
    assert pm == pytest.approx(tuning.ideal_phase_margin_deg(n, nu), abs=1e-6)


def test_kp_paper_closed_form_errata_10() -> None:
    """zeta = 0, gamma = 1 (ERRATA 10).

    kp = w_b sqrt((2w^2 - w_b^2)^2 + wa^2 w_b^2) / (w^2 sqrt(wa^2 + w_b^2)).
    """
    n, nu = 2.2, 1.33
    design = one_mode_design(n=n, zeta=1e-9, gamma=1.0)
    w = design.plant.omega_1_rad_s
    wb, wa = w / nu, n * w
    expected = (
        wb
        * math.sqrt((2 * w * w - wb * wb) ** 2 + wa * wa * wb * wb)
        / (w * w * math.sqrt(wa * wa + wb * wb))
    )
    assert tuning.kp_for_bandwidth(design, wb)["kp_paper"] == pytest.approx(expected, rel=1e-7)
    assert expected == pytest.approx(0.708, abs=1e-3)  # ERRATA 10's figure, not 0.435


def test_kp_loop_puts_the_crossover_at_the_target(p621) -> None:
    target_hz = 280.0
    kp = tuning.kp_for_bandwidth(p621, 2 * math.pi * target_hz)["kp_loop"]
    tuned = p621.model_copy(update={"tracking": p621.tracking.model_copy(update={"kp": kp})})
    loop = analysis.loop_responses(tuned, np.array([2 * math.pi * target_hz]))["L"][0]
    assert abs(loop) == pytest.approx(1.0, rel=1e-12)


def test_no_range_for_small_nu() -> None:
    assert tuning.n_range_for_phase_margin(0.5, 60.0) is None
    with pytest.raises(ValueError, match="pm_deg"):
        tuning.n_range_for_phase_margin(1.0, 95.0)
