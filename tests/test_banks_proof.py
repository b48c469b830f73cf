"""The range proof of back-to-back switches (nrcgen.fixed.banks): the free-response peaks
from a start sample against brute force, the dwell's invariant box against its defining
inequality computed directly, and the bit-true engine switching banks at the dwell on
full-scale inputs: every node within its proven bound, the command error within the
switching error bound."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from nrcgen.fixed import banks as banking
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.sim.engine import simulate_bittrue, simulate_float
from tests.conftest import design_from, example_dict

N_BANKS = [{"name": f"n{n}", "damping": {"n": float(n)}} for n in (4, 10)]


@pytest.fixture(scope="module")
def banked() -> FixedDesign:
    """p621 (n = 8) with banks for n = 4 and 10."""
    return banking.quantize_banks(design_from(example_dict() | {"banks": N_BANKS}))


def _brute_peak(
    a: np.ndarray, c: np.ndarray, box: np.ndarray, start: int, steps: int
) -> np.ndarray:
    peak = np.zeros(c.shape[0])
    power = np.linalg.matrix_power(a, start)
    for _ in range(steps):
        peak = np.maximum(peak, np.abs(c @ power) @ box)
        power = a @ power
    return peak


@pytest.mark.parametrize("start", [0, 1, 7, 300])
def test_free_peaks_from_a_start_sample(start: int) -> None:
    rng = np.random.default_rng(start)
    a = rng.normal(size=(5, 5))
    a *= 0.97 / max(abs(np.linalg.eigvals(a)))
    c = rng.normal(size=(3, 5))
    box = rng.uniform(0.1, 2.0, size=5)
    computed = banking._FreePeaks(a, c, start, box, 1e-10)(box)
    direct = _brute_peak(a, c, box, start, 3000)
    assert np.all(computed >= direct)
    assert computed == pytest.approx(direct, rel=1e-8)
    # the corners of the box reach it (|c A^k x| is largest at a corner)
    corners = np.zeros(3)
    power = np.linalg.matrix_power(a, start)
    for _ in range(400):
        for signs in itertools.product((-1.0, 1.0), repeat=5):
            corners = np.maximum(corners, np.abs(c @ power @ (np.array(signs) * box)))
        power = a @ power
    assert np.all(corners <= computed * (1 + 1e-12))


def test_dwell_box_meets_its_inequality() -> None:
    """The dwell's invariant box X, against its inequality computed directly: for every
    bank B and unshared state, own_B + min(sup_{k>=D} |A^k| X, sup_{k>=D} |A^k| (X + own_B)
    over the unshared states) <= X."""
    design = design_from(example_dict() | {"banks": N_BANKS})
    path = banking._datapath(design)
    banks = [banking.quantize(banking.discretize(d), path.shared) for _, d in path.designs]
    dwell, _, _ = banking.dwell_samples(banks)
    assert dwell == banking.quantize_banks(design).bank_dwell_samples
    models = [banking.codes_model(b) for b in banks]
    forced = [banking._forced(b) for b in banks]
    shared = banking.shared_nodes(banks)
    pinned = banking._pinned(banks[0].program, shared)
    assert pinned.any() and not pinned.all()
    box = banking._invariant_box(models, forced, np.max(forced, axis=0), dwell, pinned)
    assert box is not None
    eye = np.eye(len(box))
    for model, f in zip(models, forced, strict=True):
        whole = _brute_peak(model.a, eye, box, dwell, 4000)
        unshared = _brute_peak(model.a, eye, np.where(pinned, 0.0, box + f), dwell, 4000)
        bound = f + np.minimum(whole, unshared)
        assert np.all((bound <= box) | pinned)
    assert np.all(box[pinned] == np.max(forced, axis=0)[pinned])


def _switching_codes(
    banked: FixedDesign, dwell: int, samples: int, seed: int
) -> tuple[list[int], list[int], list[int]]:
    """Full-scale square waves and random codes, a switch every ``dwell`` samples to a random
    other bank."""
    rng = np.random.default_rng(seed)
    r_fmt, y_fmt = banked.input_formats["reference"], banked.input_formats["measured"]
    reference, measured, banks = [], [], []
    bank = 0
    for n in range(samples):
        if n and n % dwell == 0:
            bank = int(rng.choice([b for b in range(banked.bank_count) if b != bank]))
        if (n // 37) % 3 == 2:
            r = int(rng.integers(r_fmt.raw_min, r_fmt.raw_max + 1))
            y = int(rng.integers(y_fmt.raw_min, y_fmt.raw_max + 1))
        else:
            high = (n // 23) % 2 == 0
            r = r_fmt.raw_max if high else r_fmt.raw_min
            y = y_fmt.raw_min if high else y_fmt.raw_max
        reference.append(r)
        measured.append(y)
        banks.append(bank)
    return reference, measured, banks


def test_switching_at_the_dwell_stays_within_the_proven_ranges(banked: FixedDesign) -> None:
    dwell = banked.bank_dwell_samples
    reference, measured, banks = _switching_codes(banked, dwell, 12 * dwell, 5)
    run = simulate_bittrue(banked, reference, measured, trace=True, banks=banks)
    assert run.overflows == {} or set(run.overflows) == {"command"}
    assert run.traces is not None
    for position, node in enumerate(banked.nodes):
        if node.name == "command":
            continue
        bound = max(banked.bank(b).nodes[position].range_bound for b in range(banked.bank_count))
        peak = max(abs(v) for v in run.traces[node.name]) * float(node.fmt.lsb)
        assert peak <= bound, node.name
    floating = simulate_float(banked, reference, measured, banks=banks).command
    lsb = float(banked.command_format.lsb)
    error = np.abs(np.asarray(run.command, dtype=float) * lsb - np.asarray(floating))
    assert float(error.max()) <= banked.switching_error_bound_command
    # the switching bound is at least every bank's own one
    for b in range(banked.bank_count):
        assert banked.switching_error_bound_command >= banked.bank(b).error_bound_command


def test_one_bank_runs_as_its_own_design(banked: FixedDesign) -> None:
    """Bank b selected throughout is the quantized design of bank b alone (its codes on the
    common datapath), sample for sample."""
    reference, measured, _ = _switching_codes(banked, 50, 600, 9)
    for b in range(banked.bank_count):
        together = simulate_bittrue(banked, reference, measured, banks=[b] * 600).command
        alone = simulate_bittrue(banked.bank(b), reference, measured).command
        assert together == alone
    mixed = simulate_bittrue(banked, reference, measured, banks=[0] * 300 + [1] * 300).command
    first = simulate_bittrue(banked.bank(0), reference, measured).command
    assert mixed[:300] == first[:300]
    assert mixed[300:] != simulate_bittrue(banked.bank(0), reference, measured).command[300:]
