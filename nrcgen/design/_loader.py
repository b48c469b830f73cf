"""Reading design.yaml: bounded YAML 1.2 parsing and one-line error messages.

A file is read only if it is a regular file of at most :data:`MAX_FILE_BYTES`; its values
are counted while it is parsed (an alias bomb is measured, not expanded); numbers and
booleans are YAML 1.2's (YAML 1.1's ``020``, ``0x10``, ``1_000``, ``1:20``, ``yes`` are
refused, not guessed). The schema (:mod:`nrcgen.design.schema`) then validates; every
failure becomes one :class:`~nrcgen.errors.DesignError` line of the form
``<file>: <yaml.path>: <what> must be <expected>, not <actual>``.
"""

from __future__ import annotations

import os
import re
import reprlib
import stat
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from nrcgen.design.schema import Design, check_design, key_text
from nrcgen.errors import DesignError

# ---------------------------------------------------------------------------------------
# Loading and error messages

#: Aliases a design file may use; a "billion laughs" file needs many more.
MAX_YAML_ALIASES = 50
#: Values (scalars, lists, mappings) a file may hold, counted while it is parsed, and may
#: expand to through its aliases: a design has about a hundred, while 50 aliases nested
#: two by two would make 2**25.
MAX_YAML_VALUES = 10_000
#: Bytes of a design file, checked before it is parsed (a design is a few kilobytes).
MAX_FILE_BYTES = 1 << 20

_FLOAT_TAG = "tag:yaml.org,2002:float"
_INT_TAG = "tag:yaml.org,2002:int"
_BOOL_TAG = "tag:yaml.org,2002:bool"
#: Plain scalars that YAML 1.1 (PyYAML's resolver) reads as numbers or booleans but YAML
#: 1.2 does not, or reads otherwise: refused rather than guessed.
_YAML11_TAG = "tag:nrcgen,2026:yaml11"
_YAML12_FLOAT = re.compile(
    r"""^(?:[-+]?[0-9]+\.[0-9]*(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9]+[eE][-+]?[0-9]+
    |[-+]?\.[0-9]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.VERBOSE,
)
_YAML12_INT = re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$")
_YAML12_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_YAML11_BOOL = re.compile(r"^(?:yes|Yes|YES|no|No|NO|on|On|ON|off|Off|OFF)$")
_YAML11_NUMBER = re.compile(
    r"""^(?=[^0-9]*[0-9])(?:[-+]?0[0-9_]+(?:\.[0-9_]*)?(?:[eE][-+]?[0-9_]+)?
    |[-+]?0[xXoObB][0-9a-fA-F_]*
    |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?
    |[-+]?[0-9_]*_[0-9_]*(?:\.[0-9_]*)?(?:[eE][-+]?[0-9_]+)?
    |[-+]?[0-9]*\.[0-9_]*_[0-9_]*(?:[eE][-+]?[0-9_]+)?
    |[-+]?[0-9.]+[eE][-+]?[0-9]*_[0-9_]*)$""",
    re.VERBOSE,
)


class _AliasLimitError(yaml.YAMLError):
    """Raised by the loader when a file has too many aliases or values."""


def _expansion_problem(root: yaml.Node) -> str | None:
    """Why the node graph is refused: it expands to too many values, or is recursive.

    Counts the values of the document as a tree (an alias counts its whole target each
    time), memoised per node and without recursion, so a bomb is measured, not expanded.
    """
    sizes: dict[int, int] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, finished = stack.pop()
        children: list[yaml.Node] = []
        if isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        elif isinstance(node, yaml.MappingNode):
            children = [item for pair in node.value for item in pair]
        if finished:
            total = 1 + sum(sizes[id(child)] for child in children)
            sizes[id(node)] = min(total, MAX_YAML_VALUES + 1)
            continue
        if id(node) in sizes:
            if sizes[id(node)] < 0:  # still open: node is its own descendant
                mark = node.start_mark
                return f"line {mark.line + 1}: a recursive YAML alias (refused: not a design)"
            continue
        sizes[id(node)] = -1
        stack.append((node, True))
        stack.extend((child, False) for child in children)
    if sizes[id(root)] > MAX_YAML_VALUES:
        return (
            f"the YAML expands to more than {MAX_YAML_VALUES} values through its aliases "
            "(refused: an alias bomb or a file that is not a design)"
        )
    return None


def _yaml11_reading(text: str) -> Any:
    """What PyYAML's YAML 1.1 loader makes of a plain scalar (None if it cannot say)."""
    if len(text) > 40:
        return None
    try:
        return yaml.safe_load(text)
    except (yaml.YAMLError, ValueError):
        return None


def _yaml11_message(text: str) -> str:
    """Why a YAML 1.1 scalar is refused, and how to write it in YAML 1.2."""
    old = _yaml11_reading(text)
    shown = _show.repr(text)
    if _YAML11_BOOL.match(text):
        word = "true" if old else "false"
        return (
            f"{shown} is not a YAML 1.2 boolean (YAML 1.1 reads it as {word}): write "
            f"{word}, or quote it for text"
        )
    bare = text.replace("_", "")
    if isinstance(old, int | float):
        reads = f"YAML 1.1 reads it as {old!r}"
    else:
        reads = "YAML 1.1 reads it as text" if isinstance(old, str) else "ambiguous"
    if "_" in text and (_YAML12_INT.match(bare) or _YAML12_FLOAT.match(bare)):
        how = f"write {bare} (no '_' between digits)"
    elif ":" in text:
        how = f"write {old!r} in decimal" if isinstance(old, int | float) else "write it in decimal"
    elif re.match(r"^[-+]?0[xXoObB]", bare):
        try:
            how = f"write {int(bare, 0)} in decimal"
        except ValueError:
            how = "write it in decimal"
    else:  # a leading zero: octal in YAML 1.1 (020 is 16), decimal in YAML 1.2
        digits = bare.lstrip("+-").lstrip("0") or "0"
        sign = "-" if bare.startswith("-") else ""
        decimal = sign + (digits if not digits.startswith((".", "e", "E")) else "0" + digits)
        how = f"write {decimal} without the leading zero"
        if isinstance(old, int) and str(old) != decimal:
            how += f" (or {old} if octal was meant)"
    return f"{shown} is not a YAML 1.2 number ({reads}): {how}, or quote it for text"


def _yaml11_problem(root: yaml.Node) -> str | None:
    """``yaml.path: why`` for the first plain scalar that YAML 1.1 and 1.2 read apart.

    Visits every node once in document order (an alias's target once), without recursion.
    """
    seen: set[int] = set()
    stack: list[tuple[yaml.Node, tuple[Any, ...]]] = [(root, ())]
    while stack:
        node, loc = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.ScalarNode):
            if node.tag == _YAML11_TAG:
                return f"{_yaml_path(loc)}: {_yaml11_message(node.value)}"
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((child, (*loc, i)) for i, child in reversed(list(enumerate(node.value))))
        elif isinstance(node, yaml.MappingNode):
            for key, value in reversed(node.value):
                name = key.value if isinstance(key, yaml.ScalarNode) else "?"
                stack.append((value, (*loc, name)))
                stack.append((key, (*loc, name)))
    return None


class _DesignLoader(yaml.SafeLoader):
    """SafeLoader (no object construction) with YAML 1.2 numbers and booleans, and limits.

    PyYAML's YAML 1.1 resolver reads ``40.0e6`` or ``1e-5`` as strings, ``020`` as 16,
    ``0x10``, ``1_000``, ``1:20`` (base 60) as numbers and ``yes``/``on`` as true; here
    numbers are YAML 1.2 decimals (``40.0e6``, ``1e-5``, ``20``), booleans ``true`` and
    ``false``, and the YAML 1.1-only forms are refused (:func:`_yaml11_message`). Values
    are counted while the file is composed and aliases are counted, so that a large file
    or an alias bomb fails fast.
    """

    yaml_implicit_resolvers = {
        first: [
            (tag, regexp)
            for tag, regexp in resolvers
            if tag not in (_FLOAT_TAG, _INT_TAG, _BOOL_TAG)
        ]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._value_count = getattr(self, "_value_count", 0) + 1
        if self._value_count > MAX_YAML_VALUES:
            mark = self.peek_event().start_mark
            raise _AliasLimitError(
                f"line {mark.line + 1}: more than {MAX_YAML_VALUES} YAML values "
                "(refused: not a design)"
            )
        if self.check_event(yaml.AliasEvent):
            self._alias_count = getattr(self, "_alias_count", 0) + 1
            if self._alias_count > MAX_YAML_ALIASES:
                mark = self.peek_event().start_mark
                raise _AliasLimitError(
                    f"line {mark.line + 1}: more than {MAX_YAML_ALIASES} YAML aliases "
                    "(refused: an alias bomb or a file that is not a design)"
                )
        return super().compose_node(parent, index)

    def construct_document(self, node: Any) -> Any:
        problem = _expansion_problem(node) or _yaml11_problem(node)
        if problem is not None:
            raise _AliasLimitError(problem)
        return super().construct_document(node)

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        """Refuse duplicate keys: PyYAML would silently keep the last one."""
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:
                duplicate = False
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
        return super().construct_mapping(node, deep=deep)


_DesignLoader.add_implicit_resolver(_BOOL_TAG, _YAML12_BOOL, list("tTfF"))
_DesignLoader.add_implicit_resolver(_INT_TAG, _YAML12_INT, list("-+0123456789"))
_DesignLoader.add_implicit_resolver(_FLOAT_TAG, _YAML12_FLOAT, list("-+0123456789."))
_DesignLoader.add_implicit_resolver(_YAML11_TAG, _YAML11_BOOL, list("yYnNoO"))
_DesignLoader.add_implicit_resolver(_YAML11_TAG, _YAML11_NUMBER, list("-+0123456789._"))


_TYPE_WORDS = {
    "float_type": "must be a number",
    "int_type": "must be an integer",
    "int_from_float": "must be an integer",
    "bool_type": "must be true or false",
    "string_type": "must be a string",
    "finite_number": "must be a finite number",
    "model_type": "must be a mapping",
    "model_attributes_type": "must be a mapping",
    "dict_type": "must be a mapping",
    "tuple_type": "must be a list",
    "list_type": "must be a list",
}


#: Values quoted in messages are shortened: a message stays one readable line.
_show = reprlib.Repr()
_show.maxstring = _show.maxother = _show.maxlong = 80
_show.maxlevel = 3


def _yaml_path(loc: tuple[Any, ...]) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        else:
            parts.append(("." if parts else "") + key_text(item))
    return "".join(parts) or "(top level)"


def _model_at(loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The pydantic model that owns the last key of ``loc`` (for listing valid keys)."""
    model: Any = Design
    for item in loc[:-1]:
        if isinstance(item, int):
            continue
        field = model.model_fields.get(item)
        if field is None:
            return None
        annotation = field.annotation
        model = _inner_model(annotation)
        if model is None:
            return None
    return model if isinstance(model, type) and issubclass(model, BaseModel) else None


def _inner_model(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        found = _inner_model(arg)
        if found is not None:
            return found
    metadata_origin = getattr(annotation, "__origin__", None)
    if metadata_origin is not None and metadata_origin is not annotation:
        return _inner_model(metadata_origin)
    return None


def _first_error_message(error: ValidationError) -> str:
    """One line for the first pydantic error: ``yaml.path: what must be, not actual``."""
    errors = error.errors(include_url=False)
    # An unknown key usually explains a "missing" one (a typo): report it first.
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    loc = tuple(err["loc"])
    kind = err["type"]
    value = err.get("input")
    path = _yaml_path(loc)
    if kind == "extra_forbidden":
        owner = _model_at(loc)
        valid = ", ".join(sorted(owner.model_fields)) if owner is not None else "?"
        return f"{path}: unknown key {loc[-1]!r}; valid keys: {valid}"
    if kind == "missing":
        return f"{path}: missing required key"
    if kind == "value_error":
        message = str(err["msg"]).removeprefix("Value error, ")
        return f"{path}: {message}"
    if kind == "literal_error":
        expected = err.get("ctx", {}).get("expected", "")
        return f"{path}: must be one of {expected}, not {_show.repr(value)}"
    if kind in ("too_short", "too_long"):
        return f"{path}: {err['msg'].lower()}, not {_show.repr(value)}"
    words = _TYPE_WORDS.get(kind, err["msg"].lower())
    return f"{path}: {words}, not {_show.repr(value)}"


_FILE_KINDS = (
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _not_regular(mode: int) -> str | None:
    """Why a file of this mode is not read (None: a regular file)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "cannot read: is a directory"
    kind = next((name for test, name in _FILE_KINDS if test(mode)), "not a regular file")
    return f"cannot read: must be a regular file, not {kind}"


def _read_text(path: Path) -> str:
    """The file's text, read in bounded time and memory: only a regular file (a FIFO or a
    device would block or never end; it is not even opened), at most MAX_FILE_BYTES."""
    try:
        problem = _not_regular(path.stat().st_mode)
        if problem is not None:
            raise DesignError(f"{path}: {problem}")
        # non-blocking: a FIFO swapped in after the check does not hang the open
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
        with os.fdopen(fd, "rb") as stream:
            info = os.fstat(stream.fileno())
            problem = _not_regular(info.st_mode)
            if problem is not None:
                raise DesignError(f"{path}: {problem}")
            size = info.st_size
            data = b"" if size > MAX_FILE_BYTES else stream.read(MAX_FILE_BYTES + 1)
    except IsADirectoryError:
        raise DesignError(f"{path}: cannot read: is a directory") from None
    except OSError as exc:
        raise DesignError(f"{path}: cannot read: {exc.strerror or exc}") from None
    size = max(size, len(data))
    if size > MAX_FILE_BYTES:
        raise DesignError(
            f"{path}: the file must be at most {MAX_FILE_BYTES} bytes (a design is a few "
            f"kilobytes), not {size} bytes"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DesignError(
            f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})"
        ) from None


def parse_design(text: str, source: str = "<design>", base_dir: str | Path | None = None) -> Design:
    """Parse and validate design YAML text; ``source`` names it in error messages, and
    ``base_dir`` is where a measured response's file (``plant.frf``) is looked for (the
    current directory when None)."""
    if len(text) > MAX_FILE_BYTES:
        raise DesignError(
            f"{source}: the text must be at most {MAX_FILE_BYTES} characters (a design is "
            f"a few kilobytes), not {len(text)}"
        )
    try:
        raw = yaml.load(text, Loader=_DesignLoader)  # noqa: S506 (a SafeLoader)
    except _AliasLimitError as exc:
        raise DesignError(f"{source}: {exc}") from None
    except RecursionError:
        raise DesignError(f"{source}: YAML nested too deeply (refused: not a design)") from None
    except ValueError as exc:  # an integer of more than 4300 digits
        reason = str(exc).split(";")[0]
        raise DesignError(f"{source}: YAML value cannot be read: {reason}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise DesignError(f"{source}: {where}YAML syntax error: {problem}") from None
    if raw is None:
        raise DesignError(f"{source}: the file is empty (expected a design mapping)")
    if not isinstance(raw, dict):
        raise DesignError(
            f"{source}: must be a YAML mapping of design keys, not {type(raw).__name__}"
        )
    bad_key = next((key for key in raw if not isinstance(key, str)), None)
    if bad_key is not None:
        raise DesignError(f"{source}: keys must be strings, not {bad_key!r}")
    try:
        design = Design.model_validate(raw, context={"base_dir": base_dir or "."})
    except ValidationError as exc:
        raise DesignError(f"{source}: {_first_error_message(exc)}") from None
    problem = check_design(design)
    if problem is not None:
        raise DesignError(f"{source}: {problem}")
    return design


def load_design(path: str | Path) -> Design:
    """Read and validate a design file; raises :class:`DesignError` with one clear line."""
    path = Path(path)
    return parse_design(_read_text(path), str(path), path.parent)
