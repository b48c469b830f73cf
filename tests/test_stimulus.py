"""Stimulus files and the streamed ``nrcgen simulate``: one grammar for every reader (the
chunked numpy parser, the line parser that defines it, the emitted C harness), chunks that
give exactly the whole-record run of both engines, ``.npy`` input and output."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nrcgen import cli
from nrcgen.codegen import render
from nrcgen.controller.sections import discretize
from nrcgen.errors import NrcgenError
from nrcgen.fixed.banks import fixed_design
from nrcgen.fixed.quantize import FixedDesign, quantize
from nrcgen.sim import native
from nrcgen.sim.engine import simulate_bittrue, simulate_float
from nrcgen.sim.stimulus import (
    COMPACT_LINE,
    LONG_LINE,
    _fast_block,
    iter_stimulus,
    iter_stimulus_banks,
    parse_lines,
    read_stimulus,
    read_stimulus_banks,
)
from nrcgen.verify import vectors
from tests.conftest import (
    ROOT,
    banked_textbook_dict,
    design_from,
    example_dict,
    first_difference,
    require_tool,
)

EXAMPLE = str(ROOT / "examples" / "p621_nrc.yaml")


@pytest.fixture(scope="module")
def fixed() -> FixedDesign:
    return quantize(discretize(design_from(example_dict())))


def _narrow_wrap() -> FixedDesign:
    """Wrap with a 10-bit command: saturation and wrap events happen on the vectors."""
    data = example_dict()
    data["fixed_point"].update({"overflow": "wrap"})
    data["fixed_point"]["command"] = {"signed": True, "word": 10, "integer": 1}
    return quantize(discretize(design_from(data)))


def _simulate(*args: str) -> tuple[int, str]:
    """``nrcgen simulate`` in this process: (exit code, stderr)."""
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = cli.main(["simulate", EXAMPLE, *args])
    return code, err.getvalue()


# --- the corpus: nrcgen simulate and the C harness read the same ------------------------

BIG = b"99999999999999999999"
CORPUS: dict[str, bytes] = {
    "empty file": b"",
    "comments and blanks only": b"# c\n\n   \n\t\n#\n",
    "plain": b"1 2\n3 4\n",
    "no final newline": b"1 2\n3 4",
    "CRLF": b"1 2\r\n\r\n3 4\r\n",
    "CRLF, no final newline": b"1 2\r\n3 4\r",
    "CRLF with trailing comment": b"1 2 # x\r\n5 6#y\r\n",
    "CR just before a comment": b"1 2\r# x\n",
    "lone CR inside a line": b"1 2\r3 4\n",
    "CR then blank": b"1 2\r \n",
    "two CRs": b"1 2\r\r\n",
    "tabs": b"1\t2\n\t 3 \t 4\t\n",
    "signs": b"+1 -2\n-0 +0\n-524288 524287\n",
    "sign alone": b"+ 1\n",
    "sign at the end": b"1 -\n",
    "double sign": b"--1 2\n",
    "sign inside a code": b"1-2 3\n",
    "plus minus": b"+-1 2\n",
    "leading zeros": b"0001 -0002\n+000 00\n",
    "many leading zeros": b"0" * 300 + b"7 -" + b"0" * 40 + b"1\n",
    "long line of blanks": b" " * 300 + b"1" + b"\t" * 300 + b"2" + b" " * 300 + b"\n5 6\n",
    "long comment": b"1 2 #" + b"x" * 5000 + b"\n3 4\n",
    "line past LONG_LINE (blanks)": b" " * (LONG_LINE + 10) + b"1 2\n3 4\n",
    "line past LONG_LINE (comment)": b"1 2 #" + b"c" * (LONG_LINE * 3) + b"\n3 4\n",
    "line past LONG_LINE (leading zeros)": b"0" * (LONG_LINE + 5) + b"3 4\n",
    "line past LONG_LINE (digits)": b"1 " + b"1" * (LONG_LINE + 5) + b"\n",
    "line past LONG_LINE (codes)": b"1 2 " * (LONG_LINE // 2) + b"\n",
    "trailing comments": b"1 2#c\n3 4 # c # d\n",
    "comment right after a code": b"1 2#\n",
    "comment in the middle": b"1#2 3\n",
    "non-UTF-8 bytes in a comment": b"1 2 # \xff\xfe\x00\n3 4\n",
    "Arabic-Indic digit": "\u0661 2\n".encode(),
    "fullwidth digit": "\uff11 2\n".encode(),
    "underscore": b"1_000 2\n",
    "vertical tab": b"1\x0b2\n",
    "form feed": b"1 2\x0c\n",
    "NUL": b"1 2\x00\n",
    "no-break space": "1\u00a02\n".encode(),
    "NEL": b"1 2\x85\n",
    "overflowing value": BIG + b" 1\n",
    "overflowing negative": b"1 -" + BIG + BIG + b"\n",
    "reference just out of range": b"0 0\n524288 0\n",
    "measured just out of range": b"0 0\n0 -524289\n",
    "three codes": b"1 2 3\n",
    "one code": b"1\n",
    "junk": b"1 x\n",
    "junk after the codes": b"1 2 x\n",
    "a bad line after good ones": b"1 2\n\n# c\n3 4 5\n",
    "decimal point": b"1.0 2\n",
    "exponent": b"1e3 2\n",
    "hex": b"0x10 2\n",
    "comma": b"1,2\n",
}


@pytest.fixture(scope="module")
def harness(tmp_path_factory: pytest.TempPathFactory, fixed: FixedDesign) -> Path:
    """c/p621_nrc.c + c/p621_nrc_main.c compiled as verify compiles them."""
    cc = require_tool("cc")
    work = tmp_path_factory.mktemp("harness")
    for rel, text in render(fixed).items():
        if rel.startswith("c/"):
            (work / Path(rel).name).write_text(text, encoding="utf-8")
    exe = work / "harness"
    flags = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2"]
    subprocess.run(
        [cc, *flags, "-o", str(exe), str(work / "p621_nrc.c"), str(work / "p621_nrc_main.c")],
        check=True,
    )
    return exe


def _refused_line(text: str) -> int:
    match = re.search(r"line (\d+): ", text)
    assert match, text
    return int(match.group(1))


@pytest.mark.gcc
@pytest.mark.parametrize("case", list(CORPUS))
def test_simulate_and_the_c_harness_read_the_same(
    case: str, harness: Path, fixed: FixedDesign, tmp_path: Path
) -> None:
    """Both accept with identical output, or both refuse naming the same line."""
    data = CORPUS[case]
    stimulus = tmp_path / "stimulus.txt"
    stimulus.write_bytes(data)
    out = tmp_path / "out.txt"
    code, stderr = _simulate("--stimulus", str(stimulus), "--output", str(out))
    with stimulus.open("rb") as stdin:
        ran = subprocess.run([str(harness)], stdin=stdin, capture_output=True, check=False)
    c_err = ran.stderr.decode()
    if code == 0:
        assert ran.returncode == 0, f"simulate accepts, the harness refuses: {c_err}"
        assert ran.stdout == out.read_bytes()
    else:
        assert code == 2 and len(stderr.splitlines()) == 1, stderr
        assert stderr.startswith(f"nrcgen: error: {stimulus}: line "), stderr
        assert not out.exists()
        assert ran.returncode == 2, f"simulate refuses ({stderr.strip()}), the harness accepts"
        assert len(c_err.splitlines()) == 1 and c_err.startswith("line "), c_err
        assert _refused_line(c_err) == _refused_line(stderr)


def test_the_corpus_has_both_verdicts(fixed: FixedDesign, tmp_path: Path) -> None:
    """The corpus is not all accepted or all refused, and the expected ones go each way."""
    verdicts = {}
    for case, data in CORPUS.items():
        path = tmp_path / "s.txt"
        path.write_bytes(data)
        try:
            read_stimulus(path, fixed)
            verdicts[case] = True
        except NrcgenError:
            verdicts[case] = False
    accepted = {
        "empty file",
        "plain",
        "no final newline",
        "CRLF",
        "CRLF, no final newline",
        "CRLF with trailing comment",
        "CR just before a comment",
        "tabs",
        "signs",
        "leading zeros",
        "many leading zeros",
        "long line of blanks",
        "long comment",
        "line past LONG_LINE (blanks)",
        "line past LONG_LINE (comment)",
        "line past LONG_LINE (leading zeros)",
        "trailing comments",
        "comment right after a code",
        "non-UTF-8 bytes in a comment",
        "comments and blanks only",
    }
    assert {case for case, ok in verdicts.items() if ok} == accepted


def test_what_the_codes_are(fixed: FixedDesign, tmp_path: Path) -> None:
    """Values read from the tricky forms, against Python's int on the plain digits."""
    path = tmp_path / "s.txt"
    path.write_bytes(
        b"+1 -2\r\n\t0007   -0\n"
        + b"0" * (LONG_LINE + 3)
        + b"12 3 #"
        + b"z" * 10
        + b"\n-524288 524287"
    )
    assert read_stimulus(path, fixed) == ([1, 7, 12, -524288], [-2, 0, 3, 524287])


ERRORS = {
    "underscore": (
        b"1 2\n1_000 2\n",
        r"line 2: expected two integer codes 'reference measured', not '1_000 2'$",
    ),
    "Arabic-Indic digit": ("3 \u0663\n".encode(), r"line 1: expected two integer codes"),
    "vertical tab": (b"1\x0b2\n", r"line 1: expected two integer codes"),
    "overflow": (
        BIG + b" 1\n",
        r"line 1: reference code must be in -524288\.\.524287 \(<±20,4>\), not 9{20}$",
    ),
    "a long bad line": (
        b"1 2 " * 30000 + b"\n",
        r"line 1: expected two integer codes .*, not '(1 2 ){20}'\.\.\. \(120000 bytes\)$",
    ),
    "a line longer than a block": (
        b"0 0\n" + b"1 2 " * (3 << 18) + b"\n",
        r"line 2: expected two integer codes .* \(a line of over 4096 bytes without its blanks\)$",
    ),
    "a long code": (
        b"0 " + b"7" * 100 + b"\n",
        r"line 1: measured code must be .*, not 7{80}\.\.\. \(100 characters\)$",
    ),
}


@pytest.mark.parametrize("case", list(ERRORS))
def test_one_line_errors(case: str, fixed: FixedDesign, tmp_path: Path) -> None:
    data, message = ERRORS[case]
    path = tmp_path / "s.txt"
    path.write_bytes(data)
    with pytest.raises(NrcgenError) as info:
        read_stimulus(path, fixed)
    text = str(info.value)
    assert "\n" not in text
    assert re.match(re.escape(str(path)) + ": " + message, text), text
    assert COMPACT_LINE == 4096


ALPHABET = b"0123456789+- \t\r\n#x\x0b\xff"


@settings(max_examples=400, deadline=None)
@given(st.lists(st.sampled_from(list(ALPHABET)), max_size=60).map(bytes))
def test_vectorized_parser_agrees_with_the_line_parser(data: bytes) -> None:
    """On random bytes: where the numpy parser gives codes, the line parser gives the same
    codes; it never accepts what the line parser refuses."""
    limits = [("reference", -(2**19), 2**19 - 1, "<±20,4>")] * 2
    block = data if data.endswith(b"\n") else data + b"\n"
    fast = _fast_block(block, limits)
    try:
        slow = parse_lines(Path("s"), block, 1, limits)
    except NrcgenError:
        assert fast is None, f"the numpy parser accepts {block!r}"
        return
    if fast is not None:
        assert [c.tolist() for c in fast[:2]] == [c.tolist() for c in slow[:2]]
        assert fast[2] is None and slow[2] is None  # no bank column without banks


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(-(2**19), 2**19 - 1),
            st.integers(-(2**19), 2**19 - 1),
            st.sampled_from([" ", "\t", "  ", " \t "]),
            st.sampled_from(["", " # c", "#", "\r", " \r", " #c\r", "\n# only\n", "\n\n"]),
            st.sampled_from(["", "+", "0", "00"]),
        ),
        max_size=40,
    )
)
def test_valid_lines_parse_to_their_codes(rows: list[tuple[int, int, str, str, str]]) -> None:
    """Valid files of random codes (signs, zeros, blanks, comments, CRLF): both parsers give
    the codes written."""
    limits = [("reference", -(2**19), 2**19 - 1, "<±20,4>")] * 2

    def code(value: int, prefix: str) -> str:
        sign = "-" if value < 0 else ("+" if prefix == "+" else "")
        return sign + (prefix if prefix != "+" else "") + str(abs(value))

    text = "".join(f"{code(r, p)}{s}{code(y, p)}{end}\n" for r, y, s, end, p in rows)
    block = text.encode()
    want = [[r for r, *_ in rows], [y for _, y, *_ in rows]]
    slow = parse_lines(Path("s"), block, 1, limits)
    assert [c.tolist() for c in slow[:2]] == want
    fast = _fast_block(block, limits)
    assert fast is not None and [c.tolist() for c in fast[:2]] == want


# --- chunks -----------------------------------------------------------------------------


def _vectors_file(
    fixed: FixedDesign, path: Path, crlf: bool = False
) -> tuple[list[int], list[int]]:
    built = vectors.build_stimulus(fixed)
    text = vectors.format_vectors(built.reference, built.measured, built.segments)
    text = text.replace("\n", "  # t\n", 50)
    if crlf:
        text = text.replace("\n", "\r\n")
    path.write_bytes(text.encode())
    return built.reference, built.measured


@pytest.mark.parametrize("block_bytes", [1, 7, 4096, 1 << 20])
@pytest.mark.parametrize("crlf", [False, True])
def test_chunked_reading_gives_the_whole_file(
    block_bytes: int, crlf: bool, fixed: FixedDesign, tmp_path: Path
) -> None:
    """Blocks of any size (a block boundary inside lines, comments, CRLF) read the codes of
    the whole file, and each chunk is at most what a block holds."""
    path = tmp_path / "s.txt"
    reference, measured = _vectors_file(fixed, path, crlf)
    chunks = list(iter_stimulus(path, fixed, block_bytes))
    assert [c for r, _ in chunks for c in r.tolist()] == reference
    assert [c for _, m in chunks for c in m.tolist()] == measured
    assert max(r.size for r, _ in chunks) <= max(block_bytes, 64) // 2


def test_an_error_names_the_line_whatever_the_block(fixed: FixedDesign, tmp_path: Path) -> None:
    path = tmp_path / "s.txt"
    lines = [f"{k} {-k}\n" for k in range(3000)]
    lines[2345] = "1 2 3\n"
    path.write_text("".join(lines))
    for block in (1, 7, 4096, 1 << 20):
        with pytest.raises(NrcgenError, match=r": line 2346: expected two integer codes"):
            list(iter_stimulus(path, fixed, block))


STREAM_DESIGNS = ["p621", "narrow-wrap"]


def _design(case: str) -> FixedDesign:
    return (
        _narrow_wrap()
        if case == "narrow-wrap"
        else quantize(discretize(design_from(example_dict())))
    )


def _chunked(stream: object, reference: list[int], measured: list[int], size: int) -> np.ndarray:
    ref, meas = np.array(reference), np.array(measured)
    parts = [
        stream.run(ref[start : start + size], meas[start : start + size])  # type: ignore[attr-defined]
        for start in range(0, len(reference), size)
    ]
    return np.concatenate(parts)


@pytest.mark.gcc
@pytest.mark.parametrize("case", STREAM_DESIGNS)
@pytest.mark.parametrize("implementation", ["fast", "reference"])
@pytest.mark.parametrize("size", [1, 7, 4096])
def test_bittrue_stream_equals_the_whole_record(case: str, implementation: str, size: int) -> None:
    """Chunks of 1, 7 and 4096 samples (boundaries inside every segment of the vectors:
    steps, chirp, full scale, worst-case windows, random, small signal) give the command
    codes and events of the non-chunked run, bit for bit."""
    require_tool("cc")
    fixed = _design(case)
    built = vectors.build_stimulus(fixed)
    reference, measured = built.reference, built.measured
    assert len(built.segments) > 4
    want = native.simulate(fixed, reference, measured, events=True)
    oracle = simulate_bittrue(fixed, reference, measured)
    stream = native.BitTrueStream(fixed, implementation)
    assert stream.fast == (implementation == "fast")
    got = _chunked(stream, reference, measured, size)
    problem = first_difference("command", got, np.asarray(want.command), ("chunked", "whole"))
    assert problem is None, problem
    assert got.tolist() == oracle.command
    assert stream.events == want.overflows == oracle.overflows
    assert stream.samples == len(reference)
    if case == "narrow-wrap":
        assert stream.events, "the vectors should saturate the narrow command"


@pytest.mark.gcc
@pytest.mark.parametrize("case", STREAM_DESIGNS)
@pytest.mark.parametrize("implementation", ["fast", "reference"])
@pytest.mark.parametrize("size", [1, 7, 4096])
def test_float_stream_equals_the_whole_record(case: str, implementation: str, size: int) -> None:
    """The float engine in chunks: the same doubles as simulate_float, the same saturations."""
    require_tool("cc")
    fixed = _design(case)
    reference, measured = vectors.stimulus(fixed)
    want = simulate_float(fixed, reference, measured)
    stream = native.FloatStream(fixed, implementation)
    got = _chunked(stream, reference, measured, size)
    problem = first_difference("command", got, np.asarray(want.command), ("chunked", "whole"))
    assert problem is None, problem
    assert np.array_equal(np.signbit(got), np.signbit(want.command))
    assert stream.events == want.overflows
    if case == "narrow-wrap":
        assert stream.events


@pytest.mark.parametrize("engine", ["bittrue", "float"])
def test_simulate_output_equals_the_engines(
    engine: str, fixed: FixedDesign, tmp_path: Path
) -> None:
    """The streamed command file, text and .npy, against the whole-record engines."""
    path = tmp_path / "s.txt"
    reference, measured = _vectors_file(fixed, path)
    text, npy = tmp_path / "u.txt", tmp_path / "u.npy"
    for out in (text, npy):
        code, stderr = _simulate("--stimulus", str(path), "--output", str(out), "--engine", engine)
        assert code == 0, stderr
    if engine == "bittrue":
        want = simulate_bittrue(fixed, reference, measured)
        assert text.read_text() == "".join(f"{c}\n" for c in want.command)
        loaded = np.load(npy)
        assert loaded.dtype == np.dtype("<i8") and loaded.tolist() == want.command
    else:
        want_f = simulate_float(fixed, reference, measured)
        assert text.read_text() == "".join(f"{v!r}\n" for v in want_f.command.tolist())
        loaded = np.load(npy)
        assert loaded.dtype == np.dtype("<f8")
        assert loaded.tobytes() == want_f.command.astype("<f8").tobytes()
    events = ", ".join(
        f"{k} {v}" for k, v in sorted((want if engine == "bittrue" else want_f).overflows.items())
    )
    assert (
        stderr
        == f"{len(reference)} samples ({engine}); overflow/saturation events: {events or 'none'}\n"
    )


# --- .npy input ----------------------------------------------------------------------------


@pytest.mark.parametrize("dtype", ["<i4", ">i4", "<i2", "<i8", "<u4"])
@pytest.mark.parametrize("order", ["C", "F"])
def test_npy_stimulus_reads_as_the_text(
    dtype: str, order: str, fixed: FixedDesign, tmp_path: Path
) -> None:
    """Any integer dtype and byte order, C or Fortran order, in small blocks: the codes."""
    reference, measured = vectors.stimulus(fixed, 999)
    if dtype.endswith("u4"):
        reference = [min(abs(r), 2**19 - 1) for r in reference]
        measured = [min(abs(m), 2**19 - 1) for m in measured]
    if dtype.endswith("i2"):
        reference, measured = [r // 32 for r in reference], [m // 32 for m in measured]
    array = np.array([reference, measured], dtype=dtype).T  # a Fortran-ordered view
    array = np.asfortranarray(array) if order == "F" else np.ascontiguousarray(array)
    path = tmp_path / "s.npy"
    np.save(path, array)
    for block in (8, 100, 1 << 20):
        chunks = list(iter_stimulus(path, fixed, block))
        assert [c for r, _ in chunks for c in r.tolist()] == reference
        assert [c for _, m in chunks for c in m.tolist()] == measured
    assert read_stimulus(path, fixed) == (reference, measured)


def test_npy_stimulus_through_simulate(fixed: FixedDesign, tmp_path: Path) -> None:
    reference, measured = vectors.stimulus(fixed, 500)
    path, out = tmp_path / "s.npy", tmp_path / "u.npy"
    np.save(path, np.column_stack([reference, measured]).astype(np.int32))
    code, stderr = _simulate("--stimulus", str(path), "--output", str(out))
    assert code == 0, stderr
    assert np.load(out).tolist() == simulate_bittrue(fixed, reference, measured).command
    empty = tmp_path / "e.npy"
    np.save(empty, np.zeros((0, 2), dtype=np.int64))
    assert _simulate("--stimulus", str(empty), "--output", str(out))[0] == 0
    assert np.load(out).shape == (0,)


def _npy_bytes(tmp_path: Path, array: np.ndarray, **kwargs: object) -> Path:
    path = tmp_path / "bad.npy"
    np.save(path, array, **kwargs)  # type: ignore[arg-type]
    return path


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda p: _npy_bytes(p, np.zeros((3, 2))),
            r"the array must hold integer codes, not dtype float64$",
        ),
        (
            lambda p: _npy_bytes(p, np.zeros((3, 2), dtype=bool)),
            r"the array must hold integer codes, not dtype bool$",
        ),
        (
            lambda p: _npy_bytes(p, np.array([[1, 2]], dtype=object), allow_pickle=True),
            r"the array must hold integer codes, not dtype object$",
        ),
        (
            lambda p: _npy_bytes(p, np.zeros(4, dtype=np.int32)),
            r"the array must have shape \(N, 2\) .*, not \(4,\)$",
        ),
        (
            lambda p: _npy_bytes(p, np.zeros((4, 3), dtype=np.int32)),
            r"the array must have shape \(N, 2\) .*, not \(4, 3\)$",
        ),
        (
            lambda p: _npy_bytes(
                p, np.array([[0, 0], [1, 2], [3, 600000], [700000, 0]], dtype=np.int32)
            ),
            r"row 2: measured code must be in -524288\.\.524287 \(<±20,4>\), not 600000$",
        ),
        (
            lambda p: _npy_bytes(p, np.array([[0, 0], [2**40, 2**40]], dtype=np.int64)),
            r"row 1: reference code must be in .*, not 1099511627776$",
        ),
        (
            lambda p: _npy_bytes(p, np.array([[0, 2**64 - 1]], dtype=np.uint64)),
            r"row 0: measured code must be in .*, not 18446744073709551615$",
        ),
    ],
)
def test_npy_errors_are_one_line(
    make: object, message: str, fixed: FixedDesign, tmp_path: Path
) -> None:
    path = make(tmp_path)  # type: ignore[operator]
    with pytest.raises(NrcgenError) as info:
        read_stimulus(path, fixed)
    assert re.match(re.escape(str(path)) + ": " + message, str(info.value)), str(info.value)


def test_npy_truncated_or_not_npy(fixed: FixedDesign, tmp_path: Path) -> None:
    path = tmp_path / "s.npy"
    np.save(path, np.zeros((100, 2), dtype=np.int32))
    path.write_bytes(path.read_bytes()[:-12])
    with pytest.raises(NrcgenError, match=r"s\.npy: the file holds 98 of the 100 rows its header"):
        read_stimulus(path, fixed)
    path.write_bytes(b"1 2\n")
    with pytest.raises(NrcgenError, match=r"s\.npy: not a \.npy file: "):
        read_stimulus(path, fixed)


# --- limits and inputs that are not files ----------------------------------------------------


def test_a_fifo_stimulus_is_refused_not_a_hang(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "nrcgen",
            "simulate",
            EXAMPLE,
            "--stimulus",
            str(fifo),
            "--output",
            str(tmp_path / "u.txt"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        check=False,
    )
    assert result.returncode == 2
    assert (
        result.stderr
        == f"nrcgen: error: {fifo}: cannot read: it is a FIFO (nrcgen reads regular files only)\n"
    )
    assert not (tmp_path / "u.txt").exists()


def test_a_device_stimulus_is_refused(tmp_path: Path) -> None:
    """/dev/zero opened for reading only (never written): refused before a byte is read."""
    zero = Path("/dev/zero")
    if not zero.is_char_device():
        pytest.skip("no /dev/zero character device here")
    code, stderr = _simulate("--stimulus", str(zero), "--output", str(tmp_path / "u.txt"))
    assert code == 2
    assert (
        stderr == "nrcgen: error: /dev/zero: cannot read: it is a character device "
        "(nrcgen reads regular files only)\n"
    )


@pytest.mark.parametrize("duration", ["1e9", "300.1", "inf", "nan"])
def test_closed_loop_duration_has_a_maximum(duration: str, tmp_path: Path) -> None:
    """10^7 samples at most (300 s at 30 us): refused in one line naming --duration, at once."""
    out = tmp_path / "cl.txt"
    code, stderr = _simulate(
        "--closed-loop", "--reference", "step:1", "--duration", duration, "--output", str(out)
    )
    assert code == 2 and len(stderr.splitlines()) == 1, stderr
    if duration == "nan":
        assert stderr == "nrcgen: error: simulate --closed-loop: --duration must be > 0, not nan\n"
    else:
        assert re.match(
            r"nrcgen: error: simulate --closed-loop: --duration must be at most 300 s "
            r"\(10,000,000 samples of 3e-05 s\), not ",
            stderr,
        ), stderr
    assert not out.exists()


def test_reference_file_fifo_is_refused(tmp_path: Path) -> None:
    fifo = tmp_path / "r.fifo"
    os.mkfifo(fifo)
    code, stderr = _simulate("--closed-loop", "--reference", f"file:{fifo}", "--duration", "0.01")
    assert code == 2
    assert "it is a FIFO (nrcgen reads regular files only)" in stderr, stderr


# --- coefficient banks: the third column ------------------------------------------------


@pytest.fixture(scope="module")
def banked() -> FixedDesign:
    """textbook_nrc with 3 coefficient banks (nominal, soft, stiff)."""
    return fixed_design(design_from(banked_textbook_dict()))


def _held(lines: list[tuple[int, int, int | None]]) -> list[int]:
    """The bank of every sample by the rule, sample by sample: a line's own bank, else the
    last one given, 0 at first."""
    out, bank = [], 0
    for *_, on_line in lines:
        bank = bank if on_line is None else on_line
        out.append(bank)
    return out


def test_third_column_gives_the_bank_from_that_sample_on(
    banked: FixedDesign, tmp_path: Path
) -> None:
    """Banks given on some lines only, with comments, CRLF, tabs, signs and leading zeros:
    each sample runs the bank its line gives, else the last one given (0 before any)."""
    assert banked.bank_count == 3
    path = tmp_path / "s.txt"
    path.write_bytes(
        b"# header\n1 2\n3 4 2\r\n5\t6\t+01 # to soft\n\n7 8 # c 0\n9 10 -0\r\n11 12\n13 14 0002"
    )
    reference, measured, banks = read_stimulus_banks(path, banked)
    assert reference == [1, 3, 5, 7, 9, 11, 13]
    assert measured == [2, 4, 6, 8, 10, 12, 14]
    assert banks == [0, 2, 1, 1, 0, 0, 2]
    assert read_stimulus(path, banked) == (reference, measured)
    # a design without banks: no banks at all
    plain = tmp_path / "p.txt"
    plain.write_bytes(b"1 2\n3 4\n")
    assert read_stimulus_banks(plain, banked) == ([1, 3], [2, 4], [0, 0])


def _banked_lines(seed: int, count: int) -> list[tuple[int, int, int | None]]:
    rng = np.random.default_rng(seed)
    return [
        (
            int(rng.integers(-(2**19), 2**19)),
            int(rng.integers(-(2**19), 2**19)),
            int(rng.integers(3)) if rng.random() < 0.05 else None,
        )
        for _ in range(count)
    ]


def _banked_text(lines: list[tuple[int, int, int | None]]) -> bytes:
    return "".join(
        f"{r} {y}" + ("" if b is None else f" {b}") + (" # c\n" if k % 7 == 0 else "\r\n")
        for k, (r, y, b) in enumerate(lines)
    ).encode()


@pytest.mark.parametrize("block_bytes", [1, 7, 64, 4096, 1 << 20])
def test_banks_carry_across_chunks(block_bytes: int, banked: FixedDesign, tmp_path: Path) -> None:
    """A bank given on one line holds over the following chunks (blocks of any size, their
    boundaries inside lines); each chunk stays within what a block holds."""
    lines = _banked_lines(5, 1500)
    path = tmp_path / "s.txt"
    path.write_bytes(_banked_text(lines))
    chunks = list(iter_stimulus_banks(path, banked, block_bytes))
    assert [c for r, _, _ in chunks for c in r.tolist()] == [r for r, _, _ in lines]
    assert [c for _, y, _ in chunks for c in y.tolist()] == [y for _, y, _ in lines]
    got = [b for *_, banks in chunks for b in banks.tolist()]  # type: ignore[union-attr]
    assert got == _held(lines)
    assert len(set(got)) == 3 and len(chunks) > (1 if block_bytes < 1 << 20 else 0)
    assert max(r.size for r, _, _ in chunks) <= max(block_bytes, 64) // 2
    # the reader without banks: the same codes
    assert [c for r, _ in iter_stimulus(path, banked, block_bytes) for c in r.tolist()] == [
        r for r, _, _ in lines
    ]


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(list(ALPHABET)), max_size=60).map(bytes))
def test_vectorized_parser_agrees_with_the_line_parser_with_banks(data: bytes) -> None:
    """As without banks, with a third column allowed (banks 0..2)."""
    limits = [("reference", -(2**19), 2**19 - 1, "<±20,4>")] * 2 + [("bank", 0, 2, "a, b, c")]
    block = data if data.endswith(b"\n") else data + b"\n"
    fast = _fast_block(block, limits)
    try:
        slow = parse_lines(Path("s"), block, 1, limits)
    except NrcgenError:
        assert fast is None, f"the numpy parser accepts {block!r}"
        return
    if fast is not None:
        assert [c.tolist() for c in fast[:2]] == [c.tolist() for c in slow[:2]]
        assert (fast[2] is None) == (slow[2] is None)
        if fast[2] is not None and slow[2] is not None:
            assert fast[2].tolist() == slow[2].tolist()


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(-(2**19), 2**19 - 1),
            st.integers(-(2**19), 2**19 - 1),
            st.one_of(st.none(), st.integers(0, 2)),
            st.sampled_from([" ", "\t", "  "]),
            st.sampled_from(["", " # c", "\r", " #c\r", "\n\n"]),
        ),
        max_size=40,
    )
)
def test_valid_banked_lines_parse_to_their_codes(
    rows: list[tuple[int, int, int | None, str, str]],
) -> None:
    """Random valid lines with and without a bank: both parsers give the codes and the bank
    each line gives (-1 where it gives none)."""
    limits = [("reference", -(2**19), 2**19 - 1, "<±20,4>")] * 2 + [("bank", 0, 2, "a, b, c")]
    text = "".join(
        f"{r}{s}{y}" + ("" if b is None else f"{s}{b}") + f"{end}\n" for r, y, b, s, end in rows
    )
    block = text.encode()
    want = [[r for r, *_ in rows], [y for _, y, *_ in rows]]
    given_banks = [-1 if b is None else b for _, _, b, *_ in rows]
    for parsed in (parse_lines(Path("s"), block, 1, limits), _fast_block(block, limits)):
        assert parsed is not None
        assert [c.tolist() for c in parsed[:2]] == want
        if any(b >= 0 for b in given_banks):
            assert parsed[2] is not None and parsed[2].tolist() == given_banks
        else:
            assert parsed[2] is None


BANK_ERRORS = {
    "bank past the last": (
        b"0 0\n1 2 1\n3 4 3\n",
        r"line 3: bank index must be in 0\.\.2 "
        r"\(nominal, soft, stiff\), not 3$",
    ),
    "negative bank": (b"1 2 -1\n", r"line 1: bank index must be in 0\.\.2 .*, not -1$"),
    "huge bank": (b"1 2 0\n\n1 2 " + BIG + b"\n", r"line 3: bank index must be .*, not 9{20}$"),
    "four codes": (
        b"1 2 0\n1 2 0 1\n",
        r"line 2: expected two or three integer codes 'reference measured \[bank\]', "
        r"not '1 2 0 1'$",
    ),
    "reference out of range before the bank": (
        b"524288 0 7\n",
        r"line 1: reference code must be in -524288\.\.524287 \(<±20,4>\), not 524288$",
    ),
}


@pytest.mark.parametrize("case", list(BANK_ERRORS))
def test_bank_errors_are_one_line(case: str, banked: FixedDesign, tmp_path: Path) -> None:
    data, message = BANK_ERRORS[case]
    path = tmp_path / "s.txt"
    path.write_bytes(data)
    for block in (3, 1 << 20):
        with pytest.raises(NrcgenError) as info:
            list(iter_stimulus_banks(path, banked, block))
        text = str(info.value)
        assert "\n" not in text
        assert re.match(re.escape(str(path)) + ": " + message, text), text


def test_a_third_column_without_banks_is_refused(fixed: FixedDesign, tmp_path: Path) -> None:
    """A design without banks reads two codes a line, as its C harness does: a third is
    refused in one line naming it (text and .npy)."""
    assert fixed.bank_count == 1
    path = tmp_path / "s.txt"
    path.write_bytes(b"1 2\n3 4 0\n")
    with pytest.raises(NrcgenError) as info:
        read_stimulus_banks(path, fixed)
    assert str(info.value) == (
        f"{path}: line 2: expected two integer codes 'reference measured', not '3 4 0' "
        "(a third column, the bank index, needs a design with coefficient banks)"
    )
    npy = tmp_path / "s.npy"
    np.save(npy, np.zeros((4, 3), dtype=np.int32))
    with pytest.raises(NrcgenError) as info:
        read_stimulus_banks(npy, fixed)
    assert str(info.value) == (
        f"{npy}: the array must have shape (N, 2) (reference, measured per row; a third "
        "column, the bank index, needs a design with coefficient banks), not (4, 3)"
    )
    plain = tmp_path / "p.txt"
    plain.write_bytes(b"1 2\n")
    assert read_stimulus_banks(plain, fixed) == ([1], [2], None)


@pytest.mark.parametrize("dtype", ["<i4", ">i2", "<u2", "<i8"])
@pytest.mark.parametrize("order", ["C", "F"])
def test_npy_bank_column(dtype: str, order: str, banked: FixedDesign, tmp_path: Path) -> None:
    """(N, 3): the third column is the bank of every row, in any dtype, order and block."""
    rng = np.random.default_rng(3)
    rows = 777
    reference = rng.integers(0, 2**15, rows)
    measured = rng.integers(0, 2**15, rows)
    banks = np.repeat(rng.integers(0, 3, rows // 7 + 1), 7)[:rows]
    array = np.column_stack([reference, measured, banks]).astype(dtype)
    array = np.asfortranarray(array) if order == "F" else np.ascontiguousarray(array)
    path = tmp_path / "s.npy"
    np.save(path, array)
    for block in (6, 100, 1 << 20):
        chunks = list(iter_stimulus_banks(path, banked, block))
        assert [c for r, _, _ in chunks for c in r.tolist()] == reference.tolist()
        assert [c for _, y, _ in chunks for c in y.tolist()] == measured.tolist()
        got = [b for *_, bank in chunks for b in bank.tolist()]  # type: ignore[union-attr]
        assert got == banks.tolist()
    # (N, 2) in a banked design: bank 0 throughout
    np.save(path, array[:, :2].copy())
    assert read_stimulus_banks(path, banked)[2] == [0] * rows


def test_npy_bank_errors(banked: FixedDesign, tmp_path: Path) -> None:
    path = tmp_path / "s.npy"
    np.save(path, np.array([[0, 0, 0], [1, 1, 2], [2, 2, 3]], dtype=np.int32))
    with pytest.raises(NrcgenError) as info:
        read_stimulus_banks(path, banked)
    assert str(info.value) == (
        f"{path}: row 2: bank index must be in 0..2 (nominal, soft, stiff), not 3"
    )
    np.save(path, np.zeros((2, 4), dtype=np.int32))
    with pytest.raises(NrcgenError) as info:
        read_stimulus_banks(path, banked)
    assert str(info.value) == (
        f"{path}: the array must have shape (N, 2) or (N, 3) "
        "(reference, measured[, bank] per row), not (2, 4)"
    )


def test_simulate_applies_the_banks(banked: FixedDesign, tmp_path: Path) -> None:
    """``nrcgen simulate`` of a banked design: the bit-true and float engines with the
    stimulus's banks (the C kernels step bank 0 only: the reference engine runs it)."""
    import contextlib
    import io

    import yaml

    design = tmp_path / "banked.yaml"
    design.write_text(yaml.safe_dump(banked_textbook_dict(), sort_keys=False))
    lines = [(r // 64, y // 64, b) for r, y, b in _banked_lines(9, 600)]
    path = tmp_path / "s.txt"
    path.write_bytes(_banked_text(lines))
    reference, measured, banks = [r for r, *_ in lines], [y for _, y, _ in lines], _held(lines)
    for engine in ("bittrue", "float"):
        out = tmp_path / f"u_{engine}.txt"
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            code = cli.main(
                [
                    "simulate",
                    str(design),
                    "--stimulus",
                    str(path),
                    "--output",
                    str(out),
                    "--engine",
                    engine,
                ]
            )
        assert code == 0, err.getvalue()
        run = simulate_bittrue if engine == "bittrue" else simulate_float
        want = run(banked, reference, measured, banks=banks).command
        nominal = run(banked, reference, measured).command
        text = out.read_text()
        assert text == "".join(f"{c!r}\n" for c in np.asarray(want).tolist())
        assert text != "".join(f"{c!r}\n" for c in np.asarray(nominal).tolist())
    bad = tmp_path / "bad.txt"
    bad.write_bytes(b"0 0\n0 0 5\n")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = cli.main(
            ["simulate", str(design), "--stimulus", str(bad), "--output", str(tmp_path / "x.txt")]
        )
    assert code == 2
    assert err.getvalue() == (
        f"nrcgen: error: {bad}: line 2: bank index must be in 0..2 (nominal, soft, stiff), not 5\n"
    )
    assert not (tmp_path / "x.txt").exists()


def test_streams_of_a_banked_design(banked: FixedDesign) -> None:
    """The streams run a banked design in the reference engine, chunk by chunk with the
    bank held over chunks; ``fast`` is refused in one line."""
    for stream_type in (native.BitTrueStream, native.FloatStream):
        with pytest.raises(NrcgenError) as info:
            stream_type(banked, "fast")
        assert str(info.value) == (
            "the fast loop kernel does not apply here (coefficient banks: the C kernels run "
            "bank 0 only, use the reference engine)"
        )
        assert not stream_type(banked, "auto").fast
    lines = [(r // 64, y // 64, b) for r, y, b in _banked_lines(11, 300)]
    reference, measured = [r for r, *_ in lines], [y for _, y, _ in lines]
    banks = _held(lines)
    want = simulate_bittrue(banked, reference, measured, banks=banks).command
    stream = native.BitTrueStream(banked)
    got = [
        c
        for k in range(0, 300, 7)
        for c in stream.run(reference[k : k + 7], measured[k : k + 7], banks[k : k + 7]).tolist()
    ]
    assert got == want
    with pytest.raises(ValueError, match=r"sample 0: bank 3 is not one of the design's 3 banks"):
        stream.run([0], [0], [3])
