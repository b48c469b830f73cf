"""Stimulus files (``nrcgen simulate``, ``nrcgen verify --stimulus``, the build's
vectors/stimulus.txt) read in chunks, and the command files ``nrcgen simulate`` writes.

The text grammar, the one every reader follows (the C harness ``c/NAME_main.c`` too):

* a file of bytes; lines end with LF (``\\n``); the last line may lack it;
* ``#`` starts a comment that runs to the end of its line (any bytes);
* after the comment is removed, one final CR (``\\r``) is dropped (CRLF files);
* what is left is blank (spaces and tabs only: skipped) or two codes ``reference measured``
  (a design with coefficient banks: two or three, ``reference measured [bank]``)
  separated, and optionally preceded and followed, by spaces or tabs;
* a code is a plain ASCII decimal integer: an optional ``+`` or ``-``, then digits ``0-9``
  (leading zeros allowed); no ``_``, no other digits, no other separator (no vertical tab,
  form feed, lone CR or NUL), no other byte outside a comment;
* each code lies in its input format's raw range (``raw_min .. raw_max``);
* the third code, the bank index, lies in ``0 .. N-1`` (N = ``fixed.bank_count``; 0 the
  nominal design): that sample and the following ones run with that coefficient bank; a
  line without it keeps the bank the last line gave (the first samples: bank 0), across
  chunks. A design without banks takes two codes a line: a third is refused (the C
  harness of such a design reads two, as it always did).

Lines are numbered from 1 by their LF. A ``.npy`` file (by its suffix) holds an integer
array of shape (N, 2): reference, measured codes per row, or (a design with banks) (N, 3):
the bank index of every row in the third column; errors name the row index.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import numpy as np

from nrcgen._files import open_regular
from nrcgen.errors import NrcgenError
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.sim.engine import _input_limits

#: bytes read at a time: what a chunk of the record holds in memory (about 70,000 samples)
BLOCK_BYTES = 1 << 20
#: a line longer than this is compacted while it is read (blanks, comment, leading zeros)
LONG_LINE = 1 << 16
#: a compacted line longer than this cannot be two codes in range: refused
COMPACT_LINE = 1 << 12
#: the digits a code may have in the vectorized parser (int64 without overflow)
_FAST_DIGITS = 18

_LINE = re.compile(
    rb"[ \t]*(?:([+-]?[0-9]+)[ \t]+([+-]?[0-9]+)(?:[ \t]+([+-]?[0-9]+))?[ \t]*)?\r?(?:#.*)?",
    re.DOTALL,
)
_COMMENT = re.compile(rb"#[^\n]*")
_BLANKS = re.compile(rb"[ \t]+")
_ZEROS = re.compile(rb"(?<![0-9])([+-]?)0{2,}")
_DATA_BYTES = b"0123456789+- \t\n"
_SHOWN = 80

#: The third column's name in :data:`Limits` and in the messages.
BANK = "bank"

#: (column, lowest code, highest code, label) of reference and measured, and of the bank
#: index for a design with coefficient banks (a third entry: a third column is allowed)
Limits = list[tuple[str, int, int, str]]
#: A chunk as the parsers give it: reference and measured codes, and the bank index each
#: line gives (-1: none, the previous one holds) or None when no line of the chunk gives one
Chunk = tuple[np.ndarray, np.ndarray, np.ndarray | None]


def limits_of(fixed: FixedDesign) -> Limits:
    """The columns a stimulus line of ``fixed`` may have: the two inputs' raw ranges, and
    the bank index 0..N-1 where the design has N > 1 coefficient banks."""
    limits = _input_limits(fixed)
    if fixed.bank_count > 1:
        limits.append((BANK, 0, fixed.bank_count - 1, ", ".join(fixed.bank_names)))
    return limits


def iter_stimulus_banks(
    path: Path, fixed: FixedDesign, block_bytes: int = BLOCK_BYTES
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
    """The (reference, measured, bank) of a stimulus file, chunk by chunk (int64 arrays;
    object arrays for codes beyond 64 bits), whatever its length, in memory for one chunk
    of about ``block_bytes``. A text file, or ``.npy`` by its suffix (see the module).
    ``bank``: the coefficient bank of every sample (int64; a line without one has the
    previous line's, across chunks; bank 0 until one is given), None for a design without
    banks. Every code is checked against its format and every bank index against the
    design's banks; the first bad line (or row) of the file raises :class:`NrcgenError`
    naming the file and the line (row index)."""
    limits = limits_of(fixed)
    try:
        handle = open_regular(path)
    except OSError as exc:
        raise NrcgenError(f"{path}: cannot read: {exc.strerror or exc}") from None
    current = 0  # the bank in force: the last one given
    with handle:
        if path.suffix.lower() == ".npy":
            chunks = _npy_chunks(path, handle, limits, block_bytes)
        else:
            chunks = _text_chunks(path, handle, limits, block_bytes)
        for reference, measured, given in chunks:
            if len(limits) == 2:
                yield reference, measured, None
                continue
            banks, current = held_banks(given, current, len(reference))
            yield reference, measured, banks


def held_banks(given: np.ndarray | None, current: int, samples: int) -> tuple[np.ndarray, int]:
    """The bank of every sample of a chunk from the indices its lines give (-1: none, the
    previous sample's holds; None: no line gives one) and the bank in force before it:
    (banks, the bank in force after it)."""
    if given is None:
        return np.full(samples, current, dtype=np.int64), current
    index = np.where(given >= 0, np.arange(samples), -1)
    np.maximum.accumulate(index, out=index)  # the last sample at or before each that gives one
    banks = np.where(index >= 0, given[np.maximum(index, 0)], current).astype(np.int64)
    return banks, int(banks[-1]) if samples else current


def iter_stimulus(
    path: Path, fixed: FixedDesign, block_bytes: int = BLOCK_BYTES
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """The (reference, measured) codes of :func:`iter_stimulus_banks`, without the banks
    (checked all the same): for a design without banks, or a caller that runs bank 0."""
    for reference, measured, _ in iter_stimulus_banks(path, fixed, block_bytes):
        yield reference, measured


def read_stimulus_banks(
    path: Path, fixed: FixedDesign
) -> tuple[list[int], list[int], list[int] | None]:
    """The whole stimulus file as lists: raw codes and the bank of every sample (None for a
    design without banks; :func:`iter_stimulus_banks`)."""
    reference: list[int] = []
    measured: list[int] = []
    banks: list[int] | None = None if fixed.bank_count == 1 else []
    for ref, meas, bank in iter_stimulus_banks(path, fixed):
        reference.extend(ref.tolist())
        measured.extend(meas.tolist())
        if banks is not None and bank is not None:
            banks.extend(bank.tolist())
    return reference, measured, banks


def read_stimulus(path: Path, fixed: FixedDesign) -> tuple[list[int], list[int]]:
    """The whole stimulus file as lists of raw codes (:func:`iter_stimulus`; the banks of a
    design with banks: :func:`read_stimulus_banks`)."""
    reference, measured, _ = read_stimulus_banks(path, fixed)
    return reference, measured


# --- text -------------------------------------------------------------------------------


def _read(path: Path, handle: BinaryIO, size: int) -> bytes:
    try:
        return handle.read(size)
    except OSError as exc:
        raise NrcgenError(f"{path}: cannot read: {exc.strerror or exc}") from None


def _text_chunks(path: Path, handle: BinaryIO, limits: Limits, block_bytes: int) -> Iterator[Chunk]:
    """Blocks of whole lines (the bytes after the last LF wait for the next read)."""
    carry = b""
    line = 1  # the number of carry's first line
    while True:
        data = _read(path, handle, max(block_bytes, 1))
        if not data:
            break
        buffer = carry + data if carry else data
        end = buffer.rfind(b"\n")
        if end < 0:
            carry = _compact(path, buffer, line, limits) if len(buffer) > LONG_LINE else buffer
            continue
        block, carry = buffer[: end + 1], buffer[end + 1 :]
        chunk = parse_block(path, block, line, limits)
        line += block.count(b"\n")
        if len(carry) > LONG_LINE:
            carry = _compact(path, carry, line, limits)
        if chunk[0].size:
            yield chunk
    if carry:
        chunk = parse_block(path, carry + b"\n", line, limits)
        if chunk[0].size:
            yield chunk


def _compact(path: Path, partial: bytes, line: int, limits: Limits) -> bytes:
    """A partial line (no LF yet) made short without changing what it means: the comment's
    text dropped (its ``#`` kept), runs of blanks made one space, leading zeros of a code
    made one. Three codes in range and their blanks need a few dozen bytes: a line still
    longer than :data:`COMPACT_LINE` is refused."""
    comment = partial.find(b"#")
    if comment >= 0:
        partial = partial[: comment + 1]
    partial = _ZEROS.sub(rb"\g<1>0", _BLANKS.sub(b" ", partial))
    if len(partial) > COMPACT_LINE:
        raise NrcgenError(
            f"{path}: line {line}: {_expected(limits)}, "
            f"not {_show(partial)} (a line of over {COMPACT_LINE} bytes without its blanks)"
        )
    return partial


def _expected(limits: Limits) -> str:
    """What a line holds, for a message."""
    if len(limits) == 2:
        return "expected two integer codes 'reference measured'"
    return "expected two or three integer codes 'reference measured [bank]'"


def parse_block(path: Path, block: bytes, first_line: int, limits: Limits) -> Chunk:
    """The codes of ``block`` (whole lines, ending with LF; its first line is number
    ``first_line``): vectorized where it can, else line by line (which names the error)."""
    if not block.endswith(b"\n"):
        block += b"\n"
    fast = _fast_block(block, limits)
    if fast is not None:
        return fast
    return parse_lines(path, block, first_line, limits)


def _fast_block(block: bytes, limits: Limits) -> Chunk | None:
    """The codes of a block of valid lines with codes of at most 18 digits, in numpy; None
    for anything else (an error, or a rare valid form), which :func:`parse_lines` decides.
    It accepts nothing :func:`parse_lines` refuses (tests/test_stimulus.py compares both)."""
    text = block
    if b"#" in text:
        text = _COMMENT.sub(b"", text)
    if b"\r" in text:
        if text.count(b"\r") != text.count(b"\r\n"):
            return None
        text = text.replace(b"\r\n", b"\n")
    if text.translate(None, _DATA_BYTES):
        return None  # a byte that is not a digit, sign, space, tab or LF
    if b"\t" in text:
        text = text.replace(b"\t", b" ")
    a = np.frombuffer(text, dtype=np.uint8)
    token = (a > 32).view(np.int8)  # digits and signs; blanks are 32, LF 10
    edges = np.diff(token, prepend=np.int8(0), append=np.int8(0))
    starts = np.flatnonzero(edges == 1)
    if starts.size == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty.copy(), None
    stops = np.flatnonzero(edges == -1)
    if int((stops - starts).max()) > _FAST_DIGITS:
        return None
    signs = np.flatnonzero((a == 43) | (a == 45))
    if signs.size and (bool((edges[signs] != 1).any()) or bool((a[signs + 1] < 48).any())):
        return None  # a sign inside a code, or not followed by a digit
    per_line = np.diff(np.searchsorted(starts, np.flatnonzero(a == 10)), prepend=0)
    counts = per_line[per_line != 0]  # codes per line that is not blank
    if bool(((counts != 2) & ((counts != 3) | (len(limits) == 2))).any()):
        return None  # a line with one code, or more than it may have (every code is before an LF)
    values = np.fromstring(text, dtype=np.int64, sep=" ")
    if values.size != starts.size:
        return None
    if values.size == 2 * counts.size:
        columns = [values[0::2], values[1::2]]
        given = None
    else:
        first = np.cumsum(counts) - counts  # each line's first code
        three = counts == 3
        columns = [values[first], values[first + 1], values[first[three] + 2]]
        given = np.full(counts.size, -1, dtype=np.int64)
        given[three] = columns[2]
    for (_, low, high, _), column in zip(limits, columns, strict=False):
        if int(column.min()) < low or int(column.max()) > high:
            return None
    return columns[0], columns[1], given


def parse_lines(path: Path, block: bytes, first_line: int, limits: Limits) -> Chunk:
    """The grammar line by line (the definition the vectorized parser follows); the first
    bad line raises :class:`NrcgenError` naming ``path`` and the line."""
    lines = block.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()
    columns: tuple[list[int], list[int], list[int]] = ([], [], [])
    for number, line in enumerate(lines, start=first_line):
        match = _LINE.fullmatch(line)
        if match is None:
            raise NrcgenError(f"{path}: line {number}: {_expected(limits)}, not {_show(line)}")
        if match.group(1) is None:
            continue
        tokens = [token for token in match.groups() if token is not None]
        if len(tokens) > len(limits):
            raise NrcgenError(
                f"{path}: line {number}: {_expected(limits)}, not {_show(line)} (a third "
                "column, the bank index, needs a design with coefficient banks)"
            )
        if len(limits) > 2:
            columns[2].append(-1)  # none given: the previous bank holds
        for (name, low, high, label), token, column in zip(limits, tokens, columns, strict=False):
            code = _code(token)
            if code is None or not low <= code <= high:
                shown = token.decode("ascii") if code is None else str(code)
                if len(shown) > _SHOWN:
                    shown = shown[:_SHOWN] + f"... ({len(shown)} characters)"
                what = "bank index" if name == BANK else f"{name} code"
                raise NrcgenError(
                    f"{path}: line {number}: {what} must be in {low}..{high} ({label}), not {shown}"
                )
            if name == BANK:
                column[-1] = code
            else:
                column.append(code)
    given = None
    if any(bank >= 0 for bank in columns[2]):
        given = np.array(columns[2], dtype=np.int64)
    return _int_array(columns[0]), _int_array(columns[1]), given


def _code(token: bytes) -> int | None:
    """The value of a code ``[+-]?[0-9]+``; None when it has over 30 significant digits
    (beyond every format: words are at most 64 bits)."""
    digits = token.lstrip(b"+-").lstrip(b"0")
    if len(digits) > 30:
        return None
    value = int(digits or b"0")
    return -value if token.startswith(b"-") else value


def _int_array(values: list[int]) -> np.ndarray:
    try:
        return np.array(values, dtype=np.int64)
    except OverflowError:
        return np.array(values, dtype=object)


def _show(line: bytes) -> str:
    """A line for an error message: stripped, decoded, at most 80 characters."""
    text = line.decode("utf-8", "replace").strip()
    if len(text) > _SHOWN:
        return repr(text[:_SHOWN]) + f"... ({len(line)} bytes)"
    return repr(text)


# --- .npy --------------------------------------------------------------------------------


def _npy_chunks(path: Path, handle: BinaryIO, limits: Limits, block_bytes: int) -> Iterator[Chunk]:
    """Rows of an (N, 2) integer array, or (N, 3) with banks, read a block at a time (C or
    Fortran order)."""
    fmt = np.lib.format
    try:
        version = fmt.read_magic(handle)
        if version == (1, 0):
            shape, fortran, dtype = fmt.read_array_header_1_0(handle)
        elif version == (2, 0):
            shape, fortran, dtype = fmt.read_array_header_2_0(handle)
        else:
            raise ValueError(f"version {version[0]}.{version[1]} is not supported (1.0 or 2.0)")
    except (ValueError, EOFError) as exc:
        raise NrcgenError(f"{path}: not a .npy file: {exc}") from None
    except OSError as exc:
        raise NrcgenError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if dtype.kind not in "iu" or dtype.fields is not None or dtype.shape != ():
        raise NrcgenError(f"{path}: the array must hold integer codes, not dtype {dtype}")
    if len(shape) != 2 or shape[1] not in (2, len(limits)):
        wanted = "(N, 2) (reference, measured per row)"
        if len(limits) > 2:
            wanted = "(N, 2) or (N, 3) (reference, measured[, bank] per row)"
        elif len(shape) == 2 and shape[1] == 3:
            wanted = (
                "(N, 2) (reference, measured per row; a third column, the bank index, needs "
                "a design with coefficient banks)"
            )
        raise NrcgenError(f"{path}: the array must have shape {wanted}, not {tuple(shape)}")
    rows, width, item = int(shape[0]), int(shape[1]), dtype.itemsize
    start = handle.tell()
    size = os.fstat(handle.fileno()).st_size
    if size - start < rows * width * item:
        raise NrcgenError(
            f"{path}: the file holds {max(size - start, 0) // (width * item)} of the {rows} "
            "rows its header declares"
        )
    step = max(block_bytes // (width * item), 1)
    for first in range(0, rows, step):
        count = min(step, rows - first)
        if fortran:  # column after column
            columns = []
            for column in range(width):
                handle.seek(start + (column * rows + first) * item)
                columns.append(np.frombuffer(_read(path, handle, count * item), dtype=dtype))
        else:
            handle.seek(start + first * width * item)
            table = np.frombuffer(_read(path, handle, count * width * item), dtype=dtype)
            columns = [table[column::width] for column in range(width)]
        yield _checked_rows(path, first, columns, limits)


def _checked_rows(path: Path, first: int, columns: list[np.ndarray], limits: Limits) -> Chunk:
    """The columns as int64 (object beyond it), the first code out of its format's range
    (or bank index out of the banks) raising an error naming its row index."""
    out = []
    for column in columns:
        wide = column.dtype == np.uint64 and column.size and int(column.max()) > 2**63 - 1
        out.append(column.astype(object) if wide else column.astype(np.int64))
    bad_rows = []
    for (_, low, high, _), column in zip(limits, out, strict=False):
        bad = np.flatnonzero((column < low) | (column > high))
        bad_rows.append(int(bad[0]) if bad.size else None)
    found = [row for row in bad_rows if row is not None]
    if found:
        row = min(found)
        which = bad_rows.index(row)  # reference before measured before the bank in one row
        name, low, high, label = limits[which]
        what = "bank index" if name == BANK else f"{name} code"
        raise NrcgenError(
            f"{path}: row {first + row}: {what} must be in {low}..{high} ({label}), "
            f"not {out[which][row]}"
        )
    return out[0], out[1], (out[2] if len(out) > 2 else None)


# --- command files -----------------------------------------------------------------------


def format_codes(codes: np.ndarray) -> bytes:
    """One decimal integer per line (``f"{code}\n"`` for every code), vectorized: a table of
    fixed-width rows (sign, digits, LF), then only the bytes each code needs."""
    array = np.asarray(codes)
    if array.size == 0:
        return b""
    if array.dtype == object or array.dtype == np.uint64:
        return "".join(f"{int(code)}\n" for code in array.tolist()).encode("ascii")
    x = array.astype(np.int64)
    negative = x < 0
    magnitude = np.abs(x).astype(np.uint64)  # abs(-2^63) wraps to -2^63: 2^63 as uint64
    largest = int(magnitude.max())
    width = len(str(largest))
    kind = np.uint32 if largest < 2**32 else np.uint64  # narrower divisions are faster
    m: np.ndarray = magnitude.astype(kind)
    digits = np.ones(x.size, dtype=np.int8)
    power = 10
    for _ in range(1, width):
        digits += m >= power
        power *= 10
    table = np.empty((x.size, width + 2), dtype=np.uint8)
    table[:, 0] = 45  # '-'
    table[:, width + 1] = 10
    ten = kind(10)
    for column in range(width, 0, -1):
        quotient = m // ten
        table[:, column] = m - quotient * ten + 48
        m = quotient
    keep = np.arange(width + 2, dtype=np.int8) >= (width + 1 - digits)[:, None]
    keep[:, 0] = negative
    return table[keep].tobytes()


def format_values(values: np.ndarray) -> bytes:
    """One float per line, as ``repr`` writes it (shortest round-trip digits)."""
    return "".join(
        f"{value!r}\n" for value in np.asarray(values, dtype=np.float64).tolist()
    ).encode("ascii")


class CommandWriter:
    """Command codes (bit-true) or values (float) written chunk by chunk to an open binary
    file.

    Text (any suffix but ``.npy``): one per line, a code as a decimal integer, a value as
    Python's ``repr``. ``.npy``: a one-dimensional array, ``<i8`` for codes (``<u8`` for an
    unsigned 64-bit command), ``<f8`` for values; its header is written first with room for
    any length and rewritten with the length by :meth:`close`."""

    _HEADER_BYTES = 128

    def __init__(self, stream: BinaryIO, codes: bool, npy_dtype: str | None = None) -> None:
        self._stream = stream
        self._codes = codes
        self._dtype = None if npy_dtype is None else np.dtype(npy_dtype)
        self.count = 0
        if self._dtype is not None:
            stream.write(self._header(0))

    @classmethod
    def for_path(
        cls, path: Path, stream: BinaryIO, fixed: FixedDesign, codes: bool
    ) -> CommandWriter:
        """The writer ``path``'s suffix asks for."""
        if path.suffix.lower() != ".npy":
            return cls(stream, codes)
        if not codes:
            return cls(stream, codes, "<f8")
        wide = fixed.command_format.raw_max > 2**63 - 1
        return cls(stream, codes, "<u8" if wide else "<i8")

    def _header(self, count: int) -> bytes:
        assert self._dtype is not None
        text = f"{{'descr': {self._dtype.str!r}, 'fortran_order': False, 'shape': ({count},), }}"
        room = self._HEADER_BYTES - 10  # magic (6), version (2), header length (2)
        body = text.ljust(room - 1).encode("latin1") + b"\n"
        return b"\x93NUMPY\x01\x00" + room.to_bytes(2, "little") + body

    def write(self, chunk: np.ndarray) -> None:
        """The next chunk of commands."""
        if self._dtype is not None:
            self._stream.write(np.ascontiguousarray(chunk, dtype=self._dtype).tobytes())
        elif self._codes:
            self._stream.write(format_codes(chunk))
        else:
            self._stream.write(format_values(chunk))
        self.count += len(chunk)

    def close(self) -> None:
        """Finish the file (``.npy``: its length in the header)."""
        if self._dtype is not None:
            self._stream.seek(0)
            self._stream.write(self._header(self.count))
