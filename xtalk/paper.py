"""The source paper's published numbers (Tsukui, Shimizu, Hanawa, ACMD 2010, Tables 2-3).

They ship as data in ``cases/measured/tsukui2010_tables.csv`` (long form: one row per table row,
sensor and quantity), read here so tests, calibration and reports use one copy.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from .case import CASES_DIR
from .errors import InputError

#: Published measured data shipped with xtalk (package data beside the cases).
MEASURED_DIR = CASES_DIR / "measured"
TABLES_FILE = MEASURED_DIR / "tsukui2010_tables.csv"
#: Prefix that names a shipped data set instead of a path: ``paper:tsukui2010``.
SHIPPED_PREFIX = "paper:"
_COLUMNS = ("row", "case", "input", "channel", "freq_hz", "accel_mps2", "drive_V")


@dataclass(frozen=True)
class PeakRow:
    """One published peak.

    Attributes
    ----------
    row : str
        Row label of the paper's table ("actual table", "basic model", ...).
    case : str
        xtalk case that models it ("" for the measurement).
    input : str
        Driven input.
    channel : str
        Sensor (output name).
    freq_hz : float
        Peak frequency, Table 2 [Hz].
    accel_mps2 : float
        Peak acceleration, Table 3 [m/s^2].
    drive_v : float
        Drive amplitude e_d [V].

    """

    row: str
    case: str
    input: str
    channel: str
    freq_hz: float
    accel_mps2: float
    drive_v: float


def measured_path(text: str | Path, option: str = "--measured") -> Path:
    """The file a ``--measured`` value names: ``paper:NAME`` is a shipped data set, anything else a path.

    Parameters
    ----------
    text : str or Path
        ``paper:NAME`` (NAME: a file stem in the shipped ``measured/`` folder, ``_tables`` optional,
        e.g. ``paper:tsukui2010``) or a path.
    option : str
        Option name for messages.

    """
    text = str(text)
    if not text.startswith(SHIPPED_PREFIX):
        return Path(text)
    name = text[len(SHIPPED_PREFIX) :]
    shipped = {p.stem: p for p in sorted(MEASURED_DIR.glob("*.*")) if p.suffix.lower() in (".csv", ".uff", ".unv")}
    for stem in (name, f"{name}_tables"):
        if stem in shipped:
            return shipped[stem]
    names = sorted(SHIPPED_PREFIX + s.removesuffix("_tables") for s in shipped)
    raise InputError(f"{option} {text}: no shipped data set {name!r}; expected one of {names} or a file path.")


def peak_table(path: Path = TABLES_FILE) -> list[PeakRow]:
    """Read a peak table (the paper's Tables 2-3 by default).

    Lines starting with ``#`` are comments; the header must be ``row,case,input,channel,freq_hz,
    accel_mps2,drive_V``.
    """
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip() and not ln.startswith("#")]
    except FileNotFoundError:
        raise InputError(f"{path}: peak table not found.") from None
    reader = csv.reader(lines)
    header = tuple(next(reader, ()))
    if header != _COLUMNS:
        raise InputError(f"{path}: header is {','.join(header)!r}; expected {','.join(_COLUMNS)!r}.")
    rows = []
    for k, rec in enumerate(reader, start=2):
        try:
            freq, acc, drive = float(rec[4]), float(rec[5]), float(rec[6])
        except (ValueError, IndexError):
            raise InputError(
                f"{path}: data line {k} ({','.join(rec)!r}) needs 7 fields with numeric freq_hz, accel_mps2, drive_V."
            ) from None
        if min(freq, acc, drive) <= 0:
            raise InputError(f"{path}: data line {k}: freq_hz, accel_mps2 and drive_V must be positive.")
        rows.append(PeakRow(rec[0], rec[1], rec[2], rec[3], freq, acc, drive))
    return rows


def model_rows(path: Path = TABLES_FILE) -> dict[str, dict[str, PeakRow]]:
    """Published model peaks by case name and channel (basic, afl, oft)."""
    out: dict[str, dict[str, PeakRow]] = {}
    for r in peak_table(path):
        if r.case:
            out.setdefault(r.case, {})[r.channel] = r
    return out
