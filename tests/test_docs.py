"""Meta-tests: every design-file key is documented; the README's commands exist."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from pydantic import BaseModel

from nrcgen.design._loader import _inner_model
from nrcgen.design.schema import Design, FormatSpec
from tests.conftest import ROOT


def _paths(model: type[BaseModel], prefix: str = "") -> list[str]:
    out = []
    for name, field in model.model_fields.items():
        path = f"{prefix}{name}"
        out.append(path)
        inner: Any = _inner_model(field.annotation)
        if inner is FormatSpec:
            out.extend(f"fixed_point.*.{key}" for key in FormatSpec.model_fields)
        elif inner is not None:
            kind = str(field.annotation)
            suffix = "[]." if "tuple" in kind else (".*." if "dict" in kind else ".")
            out.extend(_paths(inner, f"{path}{suffix}"))
    return out


def test_every_schema_key_is_documented() -> None:
    doc = (ROOT / "docs" / "design-file.md").read_text()
    documented = set(re.findall(r"`([a-z0-9_.*\[\]]+)`", doc))
    missing = [path for path in _paths(Design) if path not in documented]
    assert not missing, f"undocumented design keys: {missing}"


def _shared_schema() -> Path | None:
    """``shared/design-schema.yaml`` beside this checkout, or beside the repository it was
    cloned from (a CI clone lives elsewhere; its origin is the project's checkout)."""
    places = [ROOT.parent]
    try:
        origin = subprocess.run(
            ["git", "-C", str(ROOT), "config", "--get", "remote.origin.url"],
            capture_output=True,
            text=True,
            check=False,
            timeout=30,
        ).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        origin = ""
    if origin and "://" not in origin and Path(origin).is_dir():
        places.append(Path(origin).resolve().parent)
    for place in places:
        schema = place / "shared" / "design-schema.yaml"
        if schema.is_file():
            return schema
    return None


def test_every_key_of_the_shared_schema_is_accepted() -> None:
    """The shipped p621 example is the schema file's content: it must validate unchanged.
    Without the shared schema this is a skip, with its reason; in CI it is a failure."""
    from nrcgen.design import load_design

    schema = _shared_schema()
    if schema is None:
        reason = f"shared/design-schema.yaml not found beside {ROOT} or its git origin"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{reason} (required in CI)")
        pytest.skip(reason)
    example = load_design(ROOT / "examples" / "p621_nrc.yaml")
    contract = load_design(schema)
    # the example adds the extensions it shows (issue 15): the Verilog target, the
    # architecture; everything else is the schema's
    assert example.targets == (*contract.targets, "verilog")
    assert example.hardware.architecture == "shared-mac"
    shown = {"targets": contract.targets, "hardware": contract.hardware}
    assert example.model_copy(update=shown) == contract


def _ci_tools(table_name: str = "TOOLS") -> dict[str, str]:
    """A tool table of .ci/run (TOOLS: apt-get, PIP_TOOLS: pip): {tool: package}."""
    text = (ROOT / ".ci" / "run").read_text()
    table = re.search(rf"^{table_name}=\(\n(?P<rows>.*?)^\)", text, re.MULTILINE | re.DOTALL)
    assert table, f".ci/run has no {table_name}=( ... ) table"
    rows = re.findall(r'^\s*"(\S+) (\S+)"\s*$', table["rows"], re.MULTILINE)
    return dict(rows)


def test_ci_installs_every_tool_a_test_requires() -> None:
    """Every tool a test in tests/ asks for with require_tool is in .ci/run's TOOLS table,
    which installs the missing ones with apt-get (66 tests failed on a new machine when it
    did not)."""
    required = set()
    for path in sorted((ROOT / "tests").glob("*.py")):
        required.update(re.findall(r"require_tool\(\s*[\"']([^\"']+)[\"']", path.read_text()))
    assert {"cc", "ghdl", "chromium"} <= required  # the scan finds what is there
    tools = _ci_tools() | _ci_tools("PIP_TOOLS")
    missing = sorted(required - set(tools))
    assert not missing, f"tests require {missing}, which .ci/run does not install"
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'apt-get install -y -qq --no-install-recommends "${missing[@]}"' in ci
    assert ci.index("apt-get install") < ci.index("python3 -m pytest")
    assert '"$package"' in ci[ci.index("PIP_TOOLS[@]") : ci.index("python3 -m pytest")]


def test_readme_starts_with_install_and_test_commands() -> None:
    head = (ROOT / "README.md").read_text().splitlines()[:6]
    text = "\n".join(head)
    assert "pip install -e . && nrcgen build examples/p621_nrc.yaml" in text
    assert "bash .ci/run" in text
    ci = (ROOT / ".ci" / "run").read_text()
    assert "python3 -m pytest" in ci
    for check in ("python3 -m ruff check .", "python3 -m ruff format --check .", "python3 -m mypy"):
        assert check in ci, f".ci/run does not run {check!r}"


@pytest.mark.parametrize("ci", ["true", ""])
def test_a_missing_shared_schema_is_a_skip_locally_and_a_failure_in_ci(
    ci: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sys.modules[__name__], "_shared_schema", lambda: None)
    monkeypatch.setenv("CI", ci)
    outcome = pytest.fail.Exception if ci else pytest.skip.Exception
    with pytest.raises(outcome, match="shared/design-schema.yaml not found"):
        test_every_key_of_the_shared_schema_is_accepted()


def test_the_readme_s_python_examples_run(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every python code block of the README runs as printed (from the checkout's root)."""
    fence = "`" * 3
    pattern = fence + r"python\n(.*?)" + fence
    blocks = re.findall(pattern, (ROOT / "README.md").read_text(), re.DOTALL)
    assert blocks
    monkeypatch.chdir(ROOT)
    namespace: dict[str, Any] = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    assert "c/p621_nrc.c" in namespace["files"]


@pytest.mark.parametrize("script", sorted((ROOT / "bench").glob("*.py")), ids=lambda p: p.name)
def test_every_bench_script_starts(script: Path) -> None:
    """bench/ is not run by the tests, but each script must at least import and parse its
    arguments (the layout change once broke two of them silently)."""
    done = subprocess.run(
        [sys.executable, str(script), "--help"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "usage:" in done.stdout
