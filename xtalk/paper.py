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

__all__ = ["TABLES_FILE", "PeakRow", "model_rows", "peak_table"]

TABLES_FILE = CASES_DIR / "measured" / "tsukui2010_tables.csv"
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


def peak_table(path: Path = TABLES_FILE) -> list[PeakRow]:
    """Read a peak table (the paper's Tables 2-3 by default).

    Lines starting with ``#`` are comments; the header must be ``row,case,input,channel,freq_hz,
    accel_mps2,drive_V``.

    Parameters
    ----------
    path : Path
        The peak-table file.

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
    """Published model peaks by case name and channel (basic, afl, oft).

    Parameters
    ----------
    path : Path
        The peak-table file.

    """
    out: dict[str, dict[str, PeakRow]] = {}
    for r in peak_table(path):
        if r.case:
            out.setdefault(r.case, {})[r.channel] = r
    return out
