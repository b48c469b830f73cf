"""Coefficient banks in the C target (issue 17, docs/banks.md): the generated controller and
its harness against the bit-true engine on a stimulus that switches banks (held for
hundreds of samples, mid-transient, every one to three samples), ``NAME_select`` refusing
an index outside the banks, the harness's third column read as ``nrcgen simulate`` reads
it, every one-code change of a per-bank table entry caught by that stimulus, and
``nrcgen verify`` of a banked build."""

from __future__ import annotations

import contextlib
import io
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from nrcgen import cli
from nrcgen.codegen import render
from nrcgen.codegen._arithmetic import arithmetic
from nrcgen.fixed.banks import fixed_design
from nrcgen.fixed.quantize import FixedDesign
from nrcgen.sim import native
from nrcgen.sim.engine import bank_switches, simulate_bittrue
from nrcgen.verify import tools
from nrcgen.verify.vectors import format_vectors
from tests.conftest import banked_textbook_dict, design_from, require_tool

pytestmark = pytest.mark.gcc

NAME = "textbook_nrc"
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]


#: The design's data: textbook_nrc with banks soft (kp, integrator clamp) and stiff (n), and
#: 12-bit coefficients: one code of any of them shows at the command on the switching
#: stimulus below (with 25-bit ones, a code of the integrator gain moves the integrator by
#: 6e-8 of its value, which random inputs rarely show; the build's search is for that).
DATA = banked_textbook_dict(coefficient_word=12)


@pytest.fixture(scope="module")
def banked() -> FixedDesign:
    """The 3 banks of :data:`DATA` on one datapath."""
    fixed = fixed_design(design_from(DATA))
    assert fixed.bank_names == ("nominal", "soft", "stiff")
    return fixed


@pytest.fixture(scope="module")
def sources(banked: FixedDesign, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The rendered c/ files of the banked design in a directory."""
    work = tmp_path_factory.mktemp("banked_c")
    for rel, text in render(banked).items():
        if rel.startswith("c/"):
            (work / Path(rel).name).write_text(text, encoding="utf-8")
    return work


@pytest.fixture(scope="module")
def harness(sources: Path) -> Path:
    """controller + harness under the strict flags verify uses, and the sanitizers."""
    cc = require_tool("cc")
    exe = sources / "harness"
    subprocess.run(
        [
            cc,
            *FLAGS,
            "-O1",
            "-fsanitize=undefined,address",
            "-fno-sanitize-recover=all",
            "-o",
            str(exe),
            str(sources / f"{NAME}.c"),
            str(sources / f"{NAME}_main.c"),
        ],
        check=True,
    )
    return exe


def switching_stimulus(
    fixed: FixedDesign, seed: int = 2024
) -> tuple[list[int], list[int], list[int]]:
    """(reference, measured, bank per sample): per pair of banks a wind-up held in the first
    (the integrator into its clamp), the step reversed and the bank switched 9 samples into
    that transient, full-scale and small random inputs, then 30 bursts switching every one
    to three samples among all banks."""
    rng = np.random.default_rng(seed)
    high = fixed.input_formats["reference"].raw_max
    reference: list[int] = []
    measured: list[int] = []
    banks: list[int] = []

    def add(r: list[int], y: list[int], bank: int) -> None:
        reference.extend(r)
        measured.extend(y)
        banks.extend([bank] * len(r))

    def noise(count: int, scale: int) -> list[int]:
        return [int(v) for v in rng.integers(-scale, scale + 1, count)]

    pairs = [(0, 1), (1, 2), (2, 0), (0, 2), (2, 1), (1, 0)]
    for k, (first, second) in enumerate(pairs):
        amp = int(rng.integers(high // 4, high)) * (1 if k % 2 == 0 else -1)
        add([amp] * 400, [-amp // 2] * 400, first)
        add([-amp] * 9, [amp // 2] * 9, first)
        add([-amp] * 300, [amp // 2] * 300, second)
        add(noise(150, high), noise(150, high), second)
        add(noise(100, high // 16), noise(100, high // 16), second)
        for _ in range(30):
            count = int(rng.integers(1, 4))
            add(noise(count, high // 4), noise(count, high // 4), int(rng.integers(3)))
    return reference, measured, banks


def _sparse_text(reference: list[int], measured: list[int], banks: list[int]) -> str:
    """The stimulus as a user may write it: the bank only where it changes (and on every
    50th line again), comments, CRLF on some lines."""
    lines = []
    previous = 0
    for n, (r, y, b) in enumerate(zip(reference, measured, banks, strict=True)):
        line = f"{r} {y}" + (f" {b}" if b != previous or n % 50 == 0 else "")
        previous = b
        lines.append(line + (" # c\r\n" if n % 13 == 0 else "\n"))
    return "# reference measured [bank]\n" + "".join(lines)


def _run(exe: Path, stimulus: Path) -> subprocess.CompletedProcess[bytes]:
    with stimulus.open("rb") as stdin:
        return subprocess.run([str(exe)], stdin=stdin, capture_output=True, check=False)


@pytest.fixture(scope="module")
def stimulus(banked: FixedDesign, sources: Path) -> tuple[Path, list[int], list[int], list[int]]:
    reference, measured, banks = switching_stimulus(banked)
    path = sources / "stimulus.txt"
    path.write_text(_sparse_text(reference, measured, banks), encoding="utf-8")
    return path, reference, measured, banks


def test_the_stimulus_switches_as_described(
    banked: FixedDesign, stimulus: tuple[Path, list[int], list[int], list[int]]
) -> None:
    """Switches: many, some one sample apart, some 9 samples after a step; the banks matter
    (the command differs from bank 0 throughout and from each bank alone)."""
    _, reference, measured, banks = stimulus
    switches = bank_switches(banks)
    gaps = np.diff([n for n, _ in switches])
    assert len(switches) > 100 and gaps.min() == 1 and (gaps <= 3).sum() > 60
    assert {b for _, b in switches} == {0, 1, 2}
    want = simulate_bittrue(banked, reference, measured, banks=banks).command
    for alone in range(3):
        assert want != simulate_bittrue(banked, reference, measured, banks=[alone] * len(banks))


def test_the_harness_equals_the_engine_with_banks(
    banked: FixedDesign,
    harness: Path,
    stimulus: tuple[Path, list[int], list[int], list[int]],
    tmp_path: Path,
) -> None:
    """The bank on some lines only (held), or on every line (the normalized form): the
    harness prints the engine's command codes, sample for sample."""
    path, reference, measured, banks = stimulus
    want = simulate_bittrue(banked, reference, measured, banks=banks).command
    every = tmp_path / "every.txt"
    every.write_text(format_vectors(reference, measured, banks=banks), encoding="utf-8")
    assert len(every.read_text().splitlines()[0].split()) == 3
    for file in (path, every):
        ran = _run(harness, file)
        assert ran.returncode == 0, ran.stderr.decode()
        got = [int(v) for v in ran.stdout.split()]
        first = next((n for n, (a, b) in enumerate(zip(got, want, strict=True)) if a != b), None)
        assert first is None, f"sample {first}: C {got[first]}, engine {want[first]}"
        assert len(got) == len(want)


def test_the_header_names_the_banks(sources: Path, banked: FixedDesign) -> None:
    header = (sources / f"{NAME}.h").read_text()
    for index, bank in enumerate(banked.bank_names):
        assert f"#define {NAME}_BANK_{bank.upper()} {index}  /* {bank} */\n" in header
    assert f"#define {NAME}_BANKS 3\n" in header
    assert f"int {NAME}_select({NAME}_state_t *s, int bank);" in header


def test_only_banked_constants_read_a_table(sources: Path, banked: FixedDesign) -> None:
    """One table per term (and clamp) whose code differs between banks, its entries the
    banks' codes; a term every bank shares stays a literal in the step."""
    text = (sources / f"{NAME}.c").read_text()
    tables = dict(
        re.findall(
            r"static const int64_t (nrcgen_\w+)\[" + NAME + r"_BANKS\] = \{[^\n]*\n(.*?)\};",
            text,
            re.DOTALL,
        )
    )
    program = arithmetic(banked)
    want = {}
    for node in program.nodes:
        for i, term in enumerate(node.terms):
            if term.banked:
                want[f"nrcgen_k_{node.name}_{i}"] = [c << term.align for c in term.codes]
        if node.clamp_banked:
            want[f"nrcgen_clamp_{node.name}"] = list(node.clamps)
    assert set(tables) == set(want) and len(want) >= 3

    def value(entry: str) -> int:
        match = re.fullmatch(r"(-?)\(?INT64_C\((\d+)\)(?: << (\d+))?\)?", entry)
        assert match, entry
        sign, code, shift = match.groups()
        return (-1 if sign else 1) * (int(code) << int(shift or 0))

    for table, body in tables.items():
        entries = re.findall(r"^    (.*),  /\* (\w+) \*/$", body, re.MULTILINE)
        assert [bank for _, bank in entries] == list(banked.bank_names)
        assert [value(e) for e, _ in entries] == want[table], table
    step = text[text.index(f"int32_t {NAME}_step") :]
    assert step.count("[s->bank]") == sum(
        1 + t.startswith("nrcgen_clamp") for t in want
    )  # a clamp reads its table twice (low, high)


def test_select_refuses_an_out_of_range_bank(sources: Path, banked: FixedDesign) -> None:
    """NAME_select: 0 and the bank for 0..N-1; -1 and nothing changed otherwise (the next
    steps run the bank selected before)."""
    cc = require_tool("cc")
    driver = sources / "driver.c"
    driver.write_text(
        f"""#include <limits.h>
#include <stdio.h>
#include "{NAME}.h"

int main(void)
{{
    static const int bad[] = {{-1, {NAME}_BANKS, {NAME}_BANKS + 1, 1000, INT_MIN, INT_MAX}};
    {NAME}_state_t s;
    unsigned i;
    int k;
    {NAME}_init(&s);
    if (s.bank != 0) {{
        return 10;
    }}
    if ({NAME}_select(&s, {NAME}_BANK_SOFT) != 0 || s.bank != 1) {{
        return 11;
    }}
    for (i = 0; i < sizeof bad / sizeof bad[0]; i++) {{
        if ({NAME}_select(&s, bad[i]) != -1 || s.bank != {NAME}_BANK_SOFT) {{
            return 12;
        }}
    }}
    for (k = 0; k < 200; k++) {{
        if (k == 120 && {NAME}_select(&s, {NAME}_BANK_STIFF) != 0) {{
            return 13;
        }}
        if (k == 160 && {NAME}_select(&s, -1) != -1) {{
            return 14;
        }}
        printf("%ld\\n", (long){NAME}_step(&s, (int32_t)(k * 2000), (int32_t)(-k * 900)));
    }}
    {NAME}_init(&s);
    printf("%d\\n", s.bank);
    return 0;
}}
""",
        encoding="utf-8",
    )
    exe = sources / "driver"
    subprocess.run(
        [cc, *FLAGS, "-o", str(exe), str(driver), str(sources / f"{NAME}.c")], check=True
    )
    ran = subprocess.run([str(exe)], capture_output=True, text=True, check=False)
    assert ran.returncode == 0, f"driver exit {ran.returncode}"
    *codes, after_init = [int(v) for v in ran.stdout.split()]
    reference = [k * 2000 for k in range(200)]
    measured = [-k * 900 for k in range(200)]
    banks = [1] * 120 + [2] * 80
    assert codes == simulate_bittrue(banked, reference, measured, banks=banks).command
    assert after_init == 0


HARNESS_CORPUS: dict[str, bytes] = {
    "bank on every line": b"1000 2 0\n3 -4000 1\n5 6 2\n",
    "bank held": b"1000 2 2\n3 -4000\n\n# c\n5 6 1\r\n7 8\n",
    "CRLF and comments": b"1 2 1\r\n3 4 2 # x\r\n5 6#y\r\n7 8 0#\n",
    "signs and zeros": b"9000 -9000 +01\n9000 -9000 -0\n9000 -9000 0002\n",
    "no final newline": b"1 2 1\n3 4 2",
    "tabs": b"1\t2\t1\n\t3 \t4\t2\t\n",
    "bank past the last": b"1 2 1\n3 4 3\n",
    "negative bank": b"1 2 -1\n",
    "huge bank": b"1 2 99999999999999999999\n",
    "four codes": b"1 2 0 1\n",
    "sign alone": b"1 2 -\n",
    "reference out of range": b"1 2 1\n524288 0 1\n",
    "junk after the bank": b"1 2 1x\n",
}


def _refused_line(text: str) -> int:
    match = re.search(r"line (\d+): ", text)
    assert match, text
    return int(match.group(1))


@pytest.mark.parametrize("case", list(HARNESS_CORPUS))
def test_simulate_and_the_harness_read_the_same_third_column(
    case: str, harness: Path, tmp_path: Path
) -> None:
    """Both accept with identical output (the banks applied), or both refuse naming the
    same line (the harness after the codes of the lines before it)."""
    design = tmp_path / "banked.yaml"
    design.write_text(yaml.safe_dump(DATA, sort_keys=False))
    stimulus = tmp_path / "s.txt"
    stimulus.write_bytes(HARNESS_CORPUS[case])
    out = tmp_path / "u.txt"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = cli.main(
            ["simulate", str(design), "--stimulus", str(stimulus), "--output", str(out)]
        )
    ran = _run(harness, stimulus)
    c_err = ran.stderr.decode()
    if code == 0:
        assert ran.returncode == 0, f"simulate accepts, the harness refuses: {c_err}"
        assert ran.stdout == out.read_bytes()
    else:
        stderr = err.getvalue()
        assert code == 2 and stderr.startswith(f"nrcgen: error: {stimulus}: line "), stderr
        assert ran.returncode == 2, f"simulate refuses ({stderr.strip()}), the harness accepts"
        assert len(c_err.splitlines()) == 1 and c_err.startswith("line "), c_err
        assert _refused_line(c_err) == _refused_line(stderr)
        if "bank index" in stderr:
            assert c_err.endswith("bank index must be in 0..2 (nominal, soft, stiff)\n"), c_err


def test_the_corpus_has_both_verdicts_and_the_banks_matter(
    banked: FixedDesign, harness: Path, tmp_path: Path
) -> None:
    refused = {
        "bank past the last",
        "negative bank",
        "huge bank",
        "four codes",
        "sign alone",
        "reference out of range",
        "junk after the bank",
    }
    for case, data in HARNESS_CORPUS.items():
        stimulus = tmp_path / "s.txt"
        stimulus.write_bytes(data)
        assert (_run(harness, stimulus).returncode == 2) == (case in refused), case
    stimulus.write_bytes(b"1000 2 2\n3 -4000\n5 6 1\n7 8\n")
    got = [int(v) for v in _run(harness, stimulus).stdout.split()]
    reference, measured = [1000, 3, 5, 7], [2, -4000, 6, 8]
    assert got == simulate_bittrue(banked, reference, measured, banks=[2, 2, 1, 1]).command
    assert got != simulate_bittrue(banked, reference, measured).command


def _table_entries(text: str) -> list[tuple[str, str, int, int]]:
    """(table, bank, start, end) of every entry's code digits in the C text."""
    found = []
    for table in re.finditer(
        r"static const int64_t (nrcgen_\w+)\[\w+\] = \{[^\n]*\n(.*?)\};", text, re.DOTALL
    ):
        for entry in re.finditer(
            r"^    -?\(?INT64_C\((\d+)\).*/\* (\w+) \*/$", table.group(2), re.MULTILINE
        ):
            start = table.start(2) + entry.start(1)
            found.append((table.group(1), entry.group(2), start, table.start(2) + entry.end(1)))
    return found


def test_a_one_code_change_of_any_banked_entry_is_caught(
    banked: FixedDesign,
    sources: Path,
    stimulus: tuple[Path, list[int], list[int], list[int]],
    tmp_path: Path,
) -> None:
    """Every entry of every per-bank table changed by +1 and by -1 code (the C text edited,
    recompiled): the switching stimulus changes the command, first on or after the first
    sample that bank runs (an entry is read only in its bank)."""
    cc = require_tool("cc")
    path, reference, measured, banks = stimulus
    want = simulate_bittrue(banked, reference, measured, banks=banks).command
    first_run = {b: banks.index(b) for b in range(3)}
    main_o = tmp_path / "main.o"
    subprocess.run(
        [cc, *FLAGS, "-c", "-o", str(main_o), str(sources / f"{NAME}_main.c")],
        check=True,
        cwd=sources,
    )
    text = (sources / f"{NAME}.c").read_text()
    entries = _table_entries(text)
    program = arithmetic(banked)
    tables = sum(t.banked for n in program.nodes for t in n.terms) + sum(
        n.clamp_banked for n in program.nodes
    )
    assert len(entries) == 3 * tables and tables >= 3
    assert {bank for _, bank, _, _ in entries} == set(banked.bank_names)
    survivors = []
    for table, bank, start, end in entries:
        for delta in (1, -1):
            code = int(text[start:end]) + delta
            mutant = tmp_path / f"{NAME}.c"
            mutant.write_text(text[:start] + str(code) + text[end:], encoding="utf-8")
            exe = tmp_path / "mutant"
            subprocess.run(
                [cc, *FLAGS, "-I", str(sources), "-o", str(exe), str(mutant), str(main_o)],
                check=True,
            )
            ran = _run(exe, path)
            got = [int(v) for v in ran.stdout.split()]
            assert ran.returncode == 0 and len(got) == len(want)
            differ = [n for n, (a, b) in enumerate(zip(got, want, strict=True)) if a != b]
            if not differ:
                survivors.append(f"{table}[{bank}] {delta:+d}")
                continue
            assert differ[0] >= first_run[banked.bank_names.index(bank)], (table, bank)
    assert not survivors, f"not caught: {survivors}"


def test_verify_a_banked_build(
    banked: FixedDesign,
    stimulus: tuple[Path, list[int], list[int], list[int]],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """nrcgen verify of a build of the banked design (design.yaml and the sources render
    gives) on the sparse switching stimulus: the normalized vectors carry the bank on every
    line, the C is bit-exact; a one-code change of a table entry fails both checks."""
    require_tool("cc")
    build = tmp_path / NAME
    build.mkdir()
    (build / "design.yaml").write_text(yaml.safe_dump(DATA, sort_keys=False))
    files = render(banked)
    for rel, content in files.items():
        (build / rel).parent.mkdir(parents=True, exist_ok=True)
        (build / rel).write_text(content, encoding="utf-8")
    path, reference, _, _ = stimulus
    seen: list[list[str]] = []
    verify_c = tools.verify_c

    def spy(build_dir: Path, name: str, vectors: Path, expected: list[int]) -> tools.TargetResult:
        seen.append(vectors.read_text().splitlines())
        return verify_c(build_dir, name, vectors, expected)

    monkeypatch.setattr(tools, "verify_c", spy)
    result = tools.run_verification(build, path)
    assert [r.summary() for r in result.results] == [
        f"sources: {len(files)} files as design.yaml gives them",
        f"c: {len(reference)} samples bit-exact",
    ]
    assert all(len(line.split()) == 3 for line in seen[0]) and len(seen[0]) == len(reference)
    c_file = build / "c" / f"{NAME}.c"
    text = c_file.read_text()
    _, _, start, end = _table_entries(text)[-1]
    c_file.write_text(text[:start] + str(int(text[start:end]) + 1) + text[end:])
    result = tools.run_verification(build, path)
    assert not result.passed
    sources_result, c_result = result.results
    assert not sources_result.passed and f"c/{NAME}.c: line " in sources_result.detail
    assert not c_result.passed and c_result.first_mismatch is not None


def test_the_fast_kernels_of_a_banked_design_run_bank_0(
    banked: FixedDesign, stimulus: tuple[Path, list[int], list[int], list[int]]
) -> None:
    """The kernels of nrcgen.sim.native compile the banked C (its NAME_select renamed in the
    observed copy) and, from NAME_init, run bank 0 as the engine does without banks."""
    require_tool("cc")
    _, reference, measured, _ = stimulus
    oracle = simulate_bittrue(banked, reference, measured)
    batch = native.simulate(banked, reference, measured, "fast")
    observed = native.simulate(banked, reference, measured, "fast", events=True)
    assert batch.implementation == observed.implementation == "fast"
    assert np.asarray(batch.command).tolist() == oracle.command
    assert np.asarray(observed.command).tolist() == oracle.command
    assert observed.overflows == oracle.overflows
