"""Fuzzing the readers: random bytes and mutated valid files give a valid result or InputError, nothing else.

Derandomized (a fixed seed from each test's source), so CI sees the same examples every run.
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from xtalk.errors import InputError
from xtalk.io import measurement, paper, uff
from xtalk.machine import case, validate

BASIC = (case.CASES_DIR / "basic.toml").read_bytes()
PEAKS = paper.TABLES_FILE.read_bytes()
FUZZ = settings(
    max_examples=120, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow], database=None
)

#: Replacements that probe number parsing: non-finite, overflowing, empty, signed zero, hex, a huge integer.
NASTY = [
    b"nan",
    b"inf",
    b"-inf",
    b"1e400",
    b"-1e400",
    b"",
    b"-0",
    b"0",
    b"0x10",
    b"1" + b"0" * 400,
    b"1e-320",
    b'"x"',
    b"[1]",
]


def _frf_csv() -> bytes:
    f = np.linspace(5.0, 200.0, 12)
    h = np.column_stack([1 + 1j * f / 50, 0.1 + 0.01j * f])
    m = measurement.Measurement(
        2 * np.pi * f, measurement.DEFAULT_CHANNELS, h, True, None, "fuzz", ("(m/s^2)/V", "(m/s^2)/V")
    )
    with tempfile.TemporaryDirectory() as tmp:
        return measurement.write_csv(m, Path(tmp) / "m.csv", form="magphase").read_bytes()


def _uff(binary: bool) -> bytes:
    f = np.linspace(5.0, 200.0, 8)
    h = np.column_stack([1 + 1j * f / 50, 0.1 + 0.01j * f])
    m = measurement.Measurement(
        2 * np.pi * f, measurement.DEFAULT_CHANNELS, h, True, None, "fuzz", ("(m/s^2)/V", "(m/s^2)/V")
    )
    with tempfile.TemporaryDirectory() as tmp:
        return uff.write_uff(m, Path(tmp) / "m.uff", binary=binary).read_bytes()


CSV = _frf_csv()
UFF_ASCII, UFF_BINARY = _uff(False), _uff(True)


@st.composite
def mutated(draw: st.DrawFn, base: bytes) -> bytes:
    """A valid file with a few byte edits, number replacements, line drops/duplicates or a cut."""
    data = bytearray(base)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["number", "number", "byte", "insert", "drop_line", "dup_line", "cut"]))
        if op == "number":
            spans = [m.span() for m in re.finditer(rb"-?\d+(\.\d*)?([eE][-+]?\d+)?", bytes(data))]
            if spans:
                a, b = draw(st.sampled_from(spans))
                data[a:b] = draw(st.sampled_from(NASTY))
        elif op in ("byte", "insert") and data:
            pos = draw(st.integers(0, len(data) - 1))
            value = draw(st.integers(0, 255))
            if op == "byte":
                data[pos] = value
            else:
                data.insert(pos, value)
        elif op in ("drop_line", "dup_line"):
            lines = bytes(data).split(b"\n")
            k = draw(st.integers(0, len(lines) - 1))
            lines[k:k] = [lines[k]] if op == "dup_line" else []
            if op == "drop_line":
                del lines[k]
            data = bytearray(b"\n".join(lines))
        elif op == "cut" and data:
            data = data[: draw(st.integers(0, len(data) - 1))]
    return bytes(data)


def _only_input_errors(reader: Callable[[Path], object], data: bytes, suffix: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"fuzz{suffix}"
        path.write_bytes(data)
        try:
            reader(path)
        except InputError:
            pass  # the documented refusal; anything else propagates and fails the test


def _case_and_model(path: Path) -> None:
    validate.require_finite_model(case.load(path))


@FUZZ
@given(st.one_of(mutated(BASIC), st.binary(max_size=300)))
def test_case_loader(data):
    _only_input_errors(_case_and_model, data, ".toml")


@FUZZ
@given(st.one_of(mutated(PEAKS), st.binary(max_size=300)))
def test_peak_table_reader(data):
    _only_input_errors(paper.peak_table, data, ".csv")


@FUZZ
@given(st.one_of(mutated(CSV), st.binary(max_size=300)))
def test_csv_frf_reader(data):
    _only_input_errors(measurement.load_any, data, ".csv")


@settings(FUZZ, max_examples=60)
@given(st.one_of(mutated(UFF_ASCII), mutated(UFF_BINARY), st.binary(max_size=300)))
def test_uff_reader(data):
    _only_input_errors(uff.read_uff, data, ".uff")
