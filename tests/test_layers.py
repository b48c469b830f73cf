"""The import-layer contract: the package is laid out as the pipeline, and a stage never
imports a later one (design < lti < controller < analysis < fixed < codegen < sim <
verify < report < build/cli). Every import counts: module level, inside functions and
under TYPE_CHECKING (a type is a dependency too)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.conftest import ROOT

#: Subpackages in pipeline order; a module may import its own layer and lower ones.
LAYERS = (
    "design",
    "lti",
    "controller",
    "analysis",
    "fixed",
    "codegen",
    "sim",
    "verify",
    "report",
)
#: Modules every layer may use: the error hierarchy and the private file utilities.
BASE = {
    "nrcgen.errors",
    "nrcgen._cache",
    "nrcgen._files",
    "nrcgen._outdir",
    "nrcgen._json",
}
#: Orchestration: may import anything, and nothing imports it.
TOP = {"nrcgen", "nrcgen.__main__", "nrcgen.cli", "nrcgen.build"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, module: str) -> list[tuple[int, str]]:
    """(line, imported nrcgen module) of every import in the file."""
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                source = ".".join([*base, node.module] if node.module else base)
            else:
                source = node.module or ""
            # "from nrcgen.x import y" names the module x.y when there is one, else x;
            # the package root's __version__ is not an import of the API
            for alias in node.names:
                dotted = f"{source}.{alias.name}"
                if source == "nrcgen" and alias.name == "__version__":
                    continue
                found.append((node.lineno, dotted if dotted in MODULES else source))
    return [(line, name) for line, name in found if name.split(".")[0] == "nrcgen"]


def _existing(name: str, modules: set[str]) -> str | None:
    """The nrcgen module an imported dotted name refers to (its longest known prefix)."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        candidate = ".".join(parts[:end])
        if candidate in modules:
            return candidate
    return None


def _rank(module: str) -> float:
    if module in BASE:
        return -1
    if module in TOP:
        return len(LAYERS)
    layer = module.split(".")[1]
    return LAYERS.index(layer)


MODULES = {_module_name(p): p for p in sorted((ROOT / "nrcgen").rglob("*.py"))}


def test_every_module_belongs_to_a_layer() -> None:
    loose = [
        name
        for name in MODULES
        if name not in BASE | TOP and (name.count(".") < 1 or name.split(".")[1] not in LAYERS)
    ]
    assert not loose, f"modules outside the layers: {loose}"
    flat = [
        n
        for n in MODULES
        if n.count(".") == 1 and n.split(".")[1] not in LAYERS and n not in BASE | TOP
    ]
    assert not flat, f"modules of the top folder that are not orchestration or base: {flat}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_a_later_stage(module: str) -> None:
    path = MODULES[module]
    known = set(MODULES)
    problems = []
    for line, name in _imports(path, module):
        target = _existing(name, known)
        if target is None or target == module:
            continue
        if target == "nrcgen" and module not in TOP:
            problems.append(f"line {line}: imports the package root (the public API)")
            continue
        if target in TOP and module not in TOP:
            problems.append(f"line {line}: imports {target}, which orchestrates")
        elif _rank(target) > _rank(module):
            problems.append(f"line {line}: imports {target}, a later stage")
    assert not problems, f"{module}: " + "; ".join(problems)


def test_the_contract_sees_a_violation(tmp_path: Path) -> None:
    """The scan is not blind: a lower layer importing a higher one is reported."""
    fake = tmp_path / "nrcgen" / "design" / "bad.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("def f():\n    from nrcgen.report.data import to_json\n")
    imports = _imports(fake, "nrcgen.design.bad")
    target = _existing(imports[0][1], set(MODULES))
    assert target == "nrcgen.report.data"
    assert _rank(target) > _rank("nrcgen.design.bad")


def test_the_public_api_resolves_and_loads_nothing_heavy_until_used() -> None:
    """nrcgen/__init__.py states the API: every name resolves, to the object of the stage
    that owns it, and importing nrcgen alone loads none of numpy, scipy or pydantic."""
    import subprocess
    import sys

    import nrcgen

    for name in nrcgen.__all__:
        value = getattr(nrcgen, name)
        owner = getattr(value, "__module__", None)
        if owner is not None and name != "__version__":
            assert owner.startswith("nrcgen."), (name, owner)
    code = (
        "import sys, nrcgen; heavy = {'numpy', 'scipy', 'pydantic', 'yaml'} & set(sys.modules);"
        "print(sorted(heavy))"
    )
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert loaded.stdout.strip() == "[]", loaded.stdout + loaded.stderr
