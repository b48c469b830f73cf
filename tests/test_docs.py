"""Meta-tests: every design-file key is documented; the README's commands exist."""

from __future__ import annotations

import re
from typing import Any

from pydantic import BaseModel

from nrcgen.config import Design, FormatSpec, _inner_model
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
    documented = set(re.findall(r"`([a-z_.*\[\]]+)`", doc))
    missing = [path for path in _paths(Design) if path not in documented]
    assert not missing, f"undocumented design keys: {missing}"


def test_every_key_of_the_shared_schema_is_accepted() -> None:
    """The shipped p621 example is the schema file's content: it must validate unchanged."""
    from nrcgen.config import load_design

    schema = ROOT.parent / "shared" / "design-schema.yaml"
    example = ROOT / "examples" / "p621_nrc.yaml"
    if schema.exists():
        assert load_design(schema) == load_design(example)


def test_readme_starts_with_install_and_test_commands() -> None:
    head = (ROOT / "README.md").read_text().splitlines()[:6]
    text = "\n".join(head)
    assert "pip install -e . && nrcgen build examples/p621_nrc.yaml" in text
    assert "bash .ci/run" in text
    ci = (ROOT / ".ci" / "run").read_text()
    assert "python3 -m pytest" in ci
