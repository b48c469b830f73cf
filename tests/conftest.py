"""Shared fixtures: the shipped examples as YAML dicts and designs built from them."""

from __future__ import annotations

import copy
import functools
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from nrcgen.design import parse_design
from nrcgen.design.schema import Design

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.yaml"))


def example_dict(name: str = "p621_nrc") -> dict[str, Any]:
    return yaml.safe_load((ROOT / "examples" / f"{name}.yaml").read_text())


def example_with(name: str = "p621_nrc", **fixed_point: object) -> dict[str, Any]:
    """An example's data with fixed-point overrides; truncation (error up to 1 LSB at the
    command alone) gets a 2-LSB budget unless one is given, since 1 LSB leaves nothing for
    the internal nodes."""
    data = example_dict(name)
    data.setdefault("fixed_point", {}).update(fixed_point)
    if fixed_point.get("rounding") == "truncate" and "error_budget_lsb" not in fixed_point:
        data["fixed_point"]["error_budget_lsb"] = 2.0
    return data


def design_from(data: dict[str, Any], source: str = "test.yaml") -> Design:
    """The design of ``data``; a measured plant's file is looked for in examples/."""
    return parse_design(yaml.safe_dump(data, sort_keys=False), source, ROOT / "examples")


#: Coefficient banks on the textbook example (quantize_banks takes 0.1 s, p621's 5 s): a
#: tracking bank with its own kp and integrator clamp, a damping bank with its own n.
TEXTBOOK_BANKS = [
    {"name": "soft", "tracking": {"kp": 0.4, "integrator_limit": 0.3}},
    {"name": "stiff", "damping": {"n": 5.0}},
]


def banked_textbook_dict(
    targets: tuple[str, ...] = ("c",), coefficient_word: int | None = None
) -> dict[str, Any]:
    """examples/textbook_nrc.yaml with :data:`TEXTBOOK_BANKS` (3 banks) for ``targets``;
    ``coefficient_word``: a shorter coefficient word (fixed_point.coefficients.word), where
    one code of a coefficient moves its node by more than the node's LSB."""
    data = example_dict("textbook_nrc") | {"banks": TEXTBOOK_BANKS, "targets": list(targets)}
    if coefficient_word is not None:
        data["fixed_point"] = {"coefficients": {"word": coefficient_word}}
    return data


def one_mode_design(
    *,
    freq_hz: float = 739.0,
    zeta: float = 0.01,
    n: float = 3.0,
    gamma: float = 1.0,
    gain: float = 1.0,
    delay_s: float = 0.0,
    **extra: Any,
) -> Design:
    """The paper's analytic case: one mode, no actuator, optional delay, PI tracker."""
    data: dict[str, Any] = {
        "name": "one_mode",
        "sample_time_s": 30e-6,
        "plant": {"gain": gain, "modes": [{"freq_hz": freq_hz, "zeta": zeta}], "delay_s": delay_s},
        "damping": {"n": n, "gamma": gamma},
        "tracking": {"kp": 0.7, "wi_hz": 28.0},
        "accept": {"unstable_inner_loop": True},
    }
    for key, value in extra.items():
        data[key] = value
    return design_from(copy.deepcopy(data))


@functools.cache
def _example_build(name: str) -> tuple[tuple[str, str], ...]:
    from nrcgen.build import build_files

    return tuple(build_files(design_from(example_dict(name))).items())


def example_build(name: str) -> dict[str, str]:
    """``build_files`` of a shipped example, computed once per test session (a build takes
    seconds: closed-loop simulation and plots)."""
    return dict(_example_build(name))


@pytest.fixture
def p621() -> Design:
    return design_from(example_dict())


def run_nrcgen(*args: str, cwd: Path, timeout: float = 600) -> Any:
    """``python -m nrcgen ARGS`` in a process of its own, this checkout on its path: the
    CompletedProcess (text, stdout and stderr captured, no check)."""
    import os
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "nrcgen", *args],
        cwd=cwd,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def require_tool(name: str) -> str:
    """The tool's path; skips without it, except in CI (CI=true), where that is a failure."""
    import os
    import shutil

    path = shutil.which(name)
    if path is None:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{name} is required in CI (.ci/run installs it)")
        pytest.skip(f"{name} not installed")
    return path


def first_difference(
    name: str, got: Any, want: Any, labels: tuple[str, str] = ("got", "want")
) -> str | None:
    """Where two arrays first differ (flat index and both values), or None when equal:
    the message a bit-exactness test fails with."""
    got, want = np.asarray(got), np.asarray(want)
    if got.shape != want.shape:
        return f"{name}: shape {got.shape} != {want.shape}"
    differ = np.flatnonzero(got.ravel() != want.ravel())
    if differ.size:
        i = int(differ[0])
        return (
            f"{name}: first mismatch at {i}: {labels[0]} {got.ravel()[i]!r}, "
            f"{labels[1]} {want.ravel()[i]!r}"
        )
    return None


_SYSTEM_DEVICES = ("/dev/null", "/dev/zero", "/dev/full")


def _device_modes() -> dict[str, tuple[int, int]]:
    import os

    out = {}
    for name in _SYSTEM_DEVICES:
        info = os.lstat(name)
        out[name] = (info.st_mode, info.st_rdev)
    return out


@pytest.fixture(autouse=True)
def _system_devices_untouched() -> Any:
    """Tests feed nrcgen hostile paths (as root in CI): none may replace or chmod a system
    device (/dev/null was once found at 0755, which broke apt for other users)."""
    before = _device_modes()
    yield
    after = _device_modes()
    assert after == before, f"a test changed a system device: {before} -> {after}"
