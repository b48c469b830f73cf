"""The one Jinja2 environment every template renders in, its bytecode cache, and the
header every generated file starts with (design hash, escaped description)."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import re
from importlib import resources
from pathlib import Path
from typing import Any

import jinja2
import jinja2.bccache

from nrcgen import __version__
from nrcgen import _cache as cache
from nrcgen.fixed.quantize import FixedDesign


def design_hash(fixed: FixedDesign) -> str:
    """sha256 of the canonical design (sorted-key JSON): names the exact input of a build."""
    canonical = json.dumps(fixed.design.model_dump(mode="json"), sort_keys=True)
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def comment_text(text: str, max_length: int = 200) -> str:
    """Free text made safe inside a C block comment and a VHDL line comment.

    One line, printable ASCII only, no comment terminators or openers of either language.
    """
    flat = re.sub(r"\s+", " ", text).strip()
    ascii_only = "".join(ch if 32 <= ord(ch) < 127 else "?" for ch in flat)
    safe = ascii_only.replace("*/", "* /").replace("/*", "/ *").replace("--", "- -")
    safe = safe.replace("\\", "/")
    return safe[:max_length]


def header(fixed: FixedDesign) -> dict[str, Any]:
    """What ``templates/c/_header.j2`` prints (every generated file includes it)."""
    return {
        "name": fixed.design.name,
        "version": __version__,
        "design_hash": design_hash(fixed),
        "description": comment_text(fixed.design.description),
    }


class _TemplateCache(jinja2.FileSystemBytecodeCache):
    """Compiled templates kept between runs (jinja2 checks each against its source's
    checksum), in the private cache directory; a cache that cannot be read or written is
    only slower: the template compiles as without one."""

    def load_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
        try:
            super().load_bytecode(bucket)
        except (OSError, ValueError, EOFError):
            bucket.reset()

    def dump_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
        with contextlib.suppress(OSError):
            super().dump_bytecode(bucket)


def _template_cache() -> jinja2.BytecodeCache | None:
    """The bytecode cache of the templates (compiling them took 0.1 s of every build), or
    None where no private cache directory can be made."""
    try:
        directory = cache.private_cache_dir() / f"templates-{__version__}"
        directory.mkdir(exist_ok=True, mode=0o700)
    except OSError:
        return None
    return _TemplateCache(str(directory))


@functools.cache
def environment() -> jinja2.Environment:
    """The template environment (one per process: templates compile once, and with the
    bytecode cache once per machine)."""
    local = Path(__file__).resolve().parents[2] / "templates"
    if local.is_dir():
        loader: jinja2.BaseLoader = jinja2.FileSystemLoader(str(local))
    else:  # installed wheel: templates shipped as nrcgen/templates
        loader = jinja2.FileSystemLoader(str(resources.files("nrcgen") / "templates"))
    return jinja2.Environment(
        loader=loader,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
        bytecode_cache=_template_cache(),
    )
