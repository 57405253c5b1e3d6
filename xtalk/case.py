"""Case files: load, inherit, convert to SI, validate.

A case is a TOML file whose values are inline tables ``{value = ..., unit = "...",
source = "..."}``. ``extends = "basic"`` inherits every value of ``basic.toml`` (looked up in the
same folder) and overrides only what the file states. The schema below is the single list of
what a case may contain; anything else is an error that names the file and the key.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from . import effects as fx
from .errors import InputError

__all__ = [
    "CASES_DIR",
    "SCHEMA",
    "UNITS",
    "Case",
    "Spec",
    "Value",
    "available",
    "load",
    "parse_set",
    "resolve",
    "update_file",
]

#: Folder of the cases shipped with the project.
CASES_DIR = Path(__file__).resolve().parent.parent / "cases"

#: Accepted spellings of each canonical unit and their factor to it.
UNITS: dict[str, dict[str, float]] = {
    "m": {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6},
    "kg": {"kg": 1.0, "g": 1e-3},
    "kg*m^2": {"kg*m^2": 1.0, "kg m^2": 1.0, "kg·m²": 1.0},
    "N/m": {"N/m": 1.0, "N/mm": 1e3, "N/um": 1e6},
    "N*s/m": {"N*s/m": 1.0, "N s/m": 1.0, "N·s/m": 1.0},
    "Pa": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5},
    "H": {"H": 1.0, "mH": 1e-3, "uH": 1e-6},
    "ohm": {"ohm": 1.0, "Ω": 1.0, "mohm": 1e-3},
    "T*m": {"T*m": 1.0, "T m": 1.0, "T·m": 1.0, "N/A": 1.0},
    "V/V": {"V/V": 1.0},
    "A/V": {"A/V": 1.0},
    "V": {"V": 1.0, "mV": 1e-3},
    "Hz": {"Hz": 1.0, "kHz": 1e3},
    "1": {"1": 1.0, "": 1.0},
    "Pa*s": {"Pa*s": 1.0, "mPa*s": 1e-3, "cP": 1e-3},
    "N*m/rad": {"N*m/rad": 1.0, "N m/rad": 1.0},
    "N": {"N": 1.0, "kN": 1e3},
}


@dataclass(frozen=True)
class Spec:
    """What one case key holds: canonical unit, allowed range, meaning."""

    unit: str
    doc: str
    check: str = "positive"  # positive | nonnegative | any | choice | integer
    choices: tuple[str, ...] = ()
    default: float | str | None = None
    limits: tuple[float, float] | None = None  # physically meaningful range, if narrower than the check


#: The schema: every key a case may hold, by dotted name. This doubles as the nomenclature.
SCHEMA: dict[str, Spec] = {
    "table.mass": Spec("kg", "Table mass without the balance weight"),
    "table.balance_mass": Spec("kg", "Balance weight fixed to the table", "nonnegative"),
    "table.inertia": Spec("kg*m^2", "Pitch inertia of table and balance weight about their mass centre"),
    "table.half_length": Spec("m", "Horizontal distance from the mass centre to the edge sensor"),
    "table.top_height": Spec("m", "Height of the top surface (sensors) above the mass centre", "any"),
    "h_armature.mass": Spec("kg", "Moving mass of the horizontal armature with its coil"),
    "h_armature.suspension_stiffness": Spec("N/m", "Stiffness of the horizontal armature's suspension", "nonnegative"),
    "h_armature.suspension_damping": Spec("N*s/m", "Damping of the horizontal armature's suspension", "nonnegative"),
    "v_armature.mass": Spec("kg", "Mass of the vertical armature, its coil and the base-bearing housing"),
    "v_armature.mount_stiffness": Spec("N/m", "Vertical stiffness of the rubber mounts"),
    "v_armature.mount_damping": Spec("N*s/m", "Vertical damping of the rubber mounts", "nonnegative"),
    "bearing.h0": Spec("m", "Initial oil film thickness of every film", limits=(1e-6, 1e-3)),
    "bearing.supply_pressure": Spec("Pa", "Oil supply pressure p_s"),
    "bearing.outer_radius": Spec("m", "Pad outer radius r_o"),
    "bearing.inner_radius": Spec("m", "Pad inner (recess) radius r_i"),
    "bearing.capillary_radius": Spec("m", "Capillary restrictor radius r_c"),
    "bearing.capillary_length": Spec("m", "Capillary restrictor length l"),
    "bearing.damping": Spec("N*s/m", "Viscous damping of one film", "nonnegative"),
    "geometry.force_height": Spec(
        "m", "Height of the horizontal force line (side-bearing centre) above the table's mass centre", "any"
    ),
    "geometry.force_line_shift": Spec(
        "m",
        "Shift of the horizontal force line from its basic position, upward positive (paper's AFL case: +5 mm)",
        "any",
        default=0.0,
    ),
    "geometry.side_pad_half_span": Spec("m", "Half the vertical distance between the two side-pad rows", "nonnegative"),
    "geometry.base_pad_half_span": Spec("m", "Half the horizontal distance between the two base pads"),
    "geometry.base_pad_offset": Spec(
        "m", "Horizontal offset of the base-bearing centre from the table's mass centre", "any"
    ),
    "coil_h.force_factor": Spec("T*m", "Force factor Gamma = B l of the horizontal coil"),
    "coil_h.inductance": Spec("H", "Effective inductance of the horizontal coil"),
    "coil_h.resistance": Spec("ohm", "Effective resistance of the horizontal coil"),
    "coil_v.force_factor": Spec("T*m", "Force factor Gamma = B l of the vertical coil"),
    "coil_v.inductance": Spec("H", "Effective inductance of the vertical coil"),
    "coil_v.resistance": Spec("ohm", "Effective resistance of the vertical coil"),
    "amplifier.mode": Spec(
        "1",
        "Power amplifier type: voltage (u = A_m e) or current (i = G_i e)",
        "choice",
        ("voltage", "current"),
        "voltage",
    ),
    "amplifier.gain": Spec("V/V", "Voltage gain A_m of the power amplifier"),
    "amplifier.transconductance": Spec("A/V", "Transconductance G_i of a current-mode amplifier", default=50.0),
    "amplifier.current_bandwidth": Spec("Hz", "Bandwidth of a current-mode amplifier's current loop", default=5000.0),
    "drive.level": Spec("V", "Drive signal amplitude e_d of the paper's sine tests"),
    "analysis.fmin": Spec("Hz", "Lowest frequency of the analysis band", default=5.0),
    "analysis.fmax": Spec("Hz", "Highest frequency of the analysis band", default=200.0),
    "analysis.points": Spec("1", "Number of frequencies in the analysis band", "integer", default=2000),
    "analysis.crosstalk_limit": Spec(
        "1", "Allowed cross-axis ratio |a_cross|/|a_test| (MIL-STD-810: 0.45)", default=0.45
    ),
}

_TOP_KEYS = {"title", "description", "extends"}
_NUMBER = re.compile(r"^\s*([-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)\s*([^\s\d].*)?$")


@dataclass(frozen=True)
class Value:
    """One case value with its provenance.

    Attributes
    ----------
    si : float or str
        Value in the canonical unit of its key.
    unit : str
        Canonical (SI) unit of the key.
    source : str
        Where the value comes from (paper table, datasheet, calibration command).
    file : str
        Case file (or ``--set``) that set it.
    given : str
        The value and unit as written.

    """

    si: float | str
    unit: str
    source: str
    file: str
    given: str


@dataclass(frozen=True)
class Case:
    """A validated case: every schema value in SI, with provenance.

    Attributes
    ----------
    name : str
        Case name (file stem).
    title : str
        One-line description.
    chain : tuple of str
        Files from the most basic ancestor to this case.
    values : Mapping[str, Value]
        Every schema key, by dotted name.

    """

    name: str
    title: str
    chain: tuple[str, ...]
    values: Mapping[str, Value] = field(repr=False)

    @property
    def effects(self) -> dict[str, dict[str, float]]:
        """Active effects and their parameters in SI (defaults filled in)."""
        return fx.active(self.values)

    def __getitem__(self, key: str) -> float:
        value = self.values[key].si
        return value  # type: ignore[return-value]

    def get(self, key: str) -> float | str:
        """Value of a dotted key in its canonical unit.

        Parameters
        ----------
        key : str
            Dotted key, e.g. ``bearing.h0``.

        """
        return self.values[key].si

    def with_values(self, overrides: Mapping[str, float | str], source: str = "Case.with_values") -> Case:
        """A new case with some values replaced.

        Parameters
        ----------
        overrides : mapping of str to float or str
            Dotted key -> value: a number in the key's SI unit (``5.2e-5``) or a string with one
            of the key's units exactly as in case files (``"52um"``, ``"52 um"``, ``"0.052 mm"``).
        source : str
            Recorded as the values' source and named in error messages.

        Returns
        -------
        Case
            The new case (this one is unchanged).

        Raises
        ------
        InputError
            For an unknown key, a unit the key does not accept, or a value out of range.

        """
        new = dict(self.values)
        for key, raw in overrides.items():
            spec = _spec(key, source)
            value = raw
            if isinstance(raw, str) and spec.check != "choice":
                value = _number(key, spec, raw, f"{source}: {key} = {raw!r}")
            si = _check(key, spec, value, source)
            given = raw if isinstance(raw, str) else f"{raw} {spec.unit}"
            new[key] = Value(si, spec.unit, source, source, given)
        _check_relations(new, source)
        return Case(self.name, self.title, self.chain, MappingProxyType(new))


def _number(key: str, spec: Spec, text: str, where: str) -> float:
    """A number with an optional unit of the key (``60e-6``, ``60um``) in the key's SI unit."""
    factors = UNITS[spec.unit]
    match = _NUMBER.match(text)
    if not match:
        raise InputError(
            f"{where}: {text!r} is not a number; expected a number in [{spec.unit}] or one with a unit "
            f"of {sorted(k for k in factors if k)}, e.g. {key}=1.5."
        )
    number, unit = float(match.group(1)), (match.group(4) or "").strip()
    if unit and unit not in factors:
        raise InputError(f"{where}: unit {unit!r} is not one of {sorted(k for k in factors if k)} for {key}.")
    return number * factors.get(unit, 1.0)


def _spec(key: str, where: str) -> Spec:
    if key.startswith("effects."):
        parts = key.split(".")
        if len(parts) != 3 or parts[1] not in fx.LIBRARY:
            raise InputError(
                f"{where}: unknown effect key {key!r}; expected effects.<id>.<parameter> with <id> one of "
                f"{sorted(fx.LIBRARY)} (see `xtalk effects`)."
            )
        effect = fx.LIBRARY[parts[1]]
        if parts[2] not in effect.params:
            raise InputError(
                f"{where}: effect {parts[1]!r} has no parameter {parts[2]!r}; expected one of {sorted(effect.params)}."
            )
        p = effect.params[parts[2]]
        return Spec(p.unit, p.doc, p.check, default=p.default)
    if key not in SCHEMA:
        close = [k for k in SCHEMA if k.split(".")[-1] == key.split(".")[-1]]
        hint = f" Did you mean {close[0]!r}?" if close else ""
        listing = "`xtalk info --keys`" if where.startswith("--") else "xtalk.case.SCHEMA"
        raise InputError(
            f"{where}: unknown key {key!r}; expected one of the dotted names of the case schema (see {listing}).{hint}"
        )
    return SCHEMA[key]


def _check(key: str, spec: Spec, value: float | str, where: str) -> float | str:
    if spec.check == "choice":
        if value not in spec.choices:
            raise InputError(f"{where}: {key} = {value!r} is not allowed; expected one of {list(spec.choices)}.")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: {key} = {value!r} is not a number; expected a number in [{spec.unit}].")
    value = float(value)
    bad = (
        not math.isfinite(value)
        or (spec.check == "positive" and value <= 0)
        or (spec.check == "nonnegative" and value < 0)
        or (spec.check == "integer" and (value < 2 or value != int(value)))
    )
    if bad:
        expected = {
            "positive": "a positive number",
            "nonnegative": "a number >= 0",
            "integer": "a whole number >= 2",
            "any": "a finite number",
        }[spec.check]
        raise InputError(f"{where}: {key} = {value!r} is out of range; expected {expected} in [{spec.unit}].")
    if spec.limits is not None and not spec.limits[0] <= value <= spec.limits[1]:
        raise InputError(
            f"{where}: {key} = {value!r} {spec.unit} is outside the range where the model means anything; "
            f"expected {spec.limits[0]:g} to {spec.limits[1]:g} {spec.unit}."
        )
    return value


def _check_relations(values: Mapping[str, Value], where: str) -> None:
    ri, ro = values["bearing.inner_radius"].si, values["bearing.outer_radius"].si
    if ri >= ro:  # type: ignore[operator]
        raise InputError(
            f"{where}: bearing.inner_radius ({ri} m) must be smaller than bearing.outer_radius "
            f"({ro} m); expected r_i < r_o."
        )
    fmin, fmax = values["analysis.fmin"].si, values["analysis.fmax"].si
    if fmin >= fmax:  # type: ignore[operator]
        raise InputError(f"{where}: analysis.fmin ({fmin} Hz) must be below analysis.fmax ({fmax} Hz).")


def _read_toml(path: Path) -> dict:
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputError(f"{path}: case file not found.") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(
            f'{path}: not valid TOML ({exc}); expected key = {{value = ..., unit = "...", source = "..."}} lines.'
        ) from None


def _entries(path: Path, doc: dict) -> dict[str, Value]:
    out: dict[str, Value] = {}
    flat: list[tuple[str, object]] = []
    for section, body in doc.items():
        if section == "effects" and isinstance(body, dict):
            for eid, params in body.items():
                if eid not in fx.LIBRARY:
                    raise InputError(f"{path}: unknown effect [effects.{eid}]; expected one of {sorted(fx.LIBRARY)}.")
                if not isinstance(params, dict):
                    raise InputError(f"{path}: effects.{eid} must be a table [effects.{eid}].")
                # the marker switches the effect on; parameters not given anywhere in the chain
                # take their defaults when the case is used (effects.active), so a child never
                # resets what a parent set
                out[f"effects.{eid}"] = Value("on", "", "switched on", str(path), "on")
                flat.append((f"effects.{eid}", {f"effects.{eid}.{k}": v for k, v in params.items()}))
        else:
            flat.append((section, body))
    for section, body in flat:
        if section in _TOP_KEYS:
            continue
        if not isinstance(body, dict):
            raise InputError(
                f"{path}: unknown top-level key {section!r}; expected one of {sorted(_TOP_KEYS)} or a [section] table."
            )
        for name, entry in body.items():
            key = name if name.startswith("effects.") else f"{section}.{name}"
            spec = _spec(key, str(path))
            if not isinstance(entry, dict) or "value" not in entry:
                raise InputError(
                    f'{path}: {key} must be written as {{value = ..., unit = "{spec.unit}", source = "..."}}.'
                )
            extra = set(entry) - {"value", "unit", "source"}
            if extra:
                raise InputError(
                    f"{path}: {key} has unknown field(s) {sorted(extra)}; expected only value, unit, source."
                )
            if not str(entry.get("source", "")).strip():
                raise InputError(
                    f'{path}: {key} has no source; expected {{value = ..., unit = "{spec.unit}", source = "where it comes from"}}.'
                )
            raw = entry["value"]
            if spec.check == "choice":
                si = _check(key, spec, raw, str(path))
                given = str(raw)
            else:
                unit = entry.get("unit")
                if unit is None:
                    raise InputError(
                        f'{path}: {key} has no unit; expected unit = "{spec.unit}" (or one of {sorted(UNITS[spec.unit])}).'
                    )
                factors = UNITS[spec.unit]
                if unit not in factors:
                    raise InputError(
                        f"{path}: {key} has unit {unit!r}; expected {spec.unit!r} or one of {sorted(k for k in factors if k)}."
                    )
                if isinstance(raw, bool) or not isinstance(raw, (int, float)):
                    raise InputError(f"{path}: {key} value {raw!r} is not a number; expected a number in [{unit}].")
                si = _check(key, spec, float(raw) * factors[unit], str(path))
                given = f"{raw} {unit}"
            out[key] = Value(si, spec.unit, str(entry["source"]), str(path), given)
    return out


def resolve(name_or_path: str | Path, cases_dir: Path | None = None) -> Path:
    """Find a case file from a name (``afl``) or a path.

    Parameters
    ----------
    name_or_path : str or Path
        Case name in the cases folder, or path to a ``.toml`` file.
    cases_dir : Path, optional
        Folder searched for names; default the project's ``cases/``.

    """
    text = str(name_or_path)
    path = Path(text)
    if path.suffix == ".toml" or path.exists() or "/" in text:
        if not path.is_file():
            raise InputError(f"--case {text}: no such case file; expected a case name or a path to a .toml file.")
        return path
    folder = cases_dir or CASES_DIR
    candidate = folder / f"{text}.toml"
    if not candidate.is_file():
        known = sorted(p.stem for p in folder.glob("*.toml"))
        raise InputError(f"--case {text}: unknown case; expected one of {known} or a path to a .toml file.")
    return candidate


def load(name_or_path: str | Path, cases_dir: Path | None = None) -> Case:
    """Load a case by name or path, resolving ``extends`` and validating every value.

    Parameters
    ----------
    name_or_path : str or Path
        Case name in the cases folder, or path to a case file.
    cases_dir : Path, optional
        Folder searched for case names; default is the project's ``cases/``.

    """
    path = resolve(name_or_path, cases_dir)
    chain: list[Path] = []
    docs: list[dict] = []
    current: Path | None = path
    while current is not None:
        if current.resolve() in [p.resolve() for p in chain]:
            raise InputError(f"{current}: `extends` forms a cycle ({' -> '.join(map(str, chain))}).")
        chain.append(current)
        doc = _read_toml(current)
        docs.append(doc)
        parent = doc.get("extends")
        if parent is None:
            current = None
        elif not isinstance(parent, str):
            raise InputError(f'{current}: extends = {parent!r}; expected a case name such as "basic".')
        else:
            candidate = current.parent / (parent if parent.endswith(".toml") else f"{parent}.toml")
            if not candidate.is_file() and "/" not in parent and not parent.endswith(".toml"):
                candidate = (cases_dir or CASES_DIR) / f"{parent}.toml"  # a shipped case by name
            if not candidate.is_file():
                raise InputError(f"{current}: extends = {parent!r}, but {candidate} does not exist.")
            current = candidate
    values: dict[str, Value] = {}
    for p, doc in zip(reversed(chain), reversed(docs), strict=True):
        values.update(_entries(p, doc))
    for key, spec in SCHEMA.items():
        if key not in values:
            if spec.default is None:
                raise InputError(
                    f'{path}: missing key {key} ({spec.doc}); expected {{value = ..., unit = "{spec.unit}", source = "..."}} '
                    f"in [{key.split('.')[0]}] of this file or of a case it extends."
                )
            values[key] = Value(spec.default, spec.unit, "xtalk default", "xtalk", f"{spec.default} {spec.unit}")
    _check_relations(values, str(path))
    title = str(docs[0].get("title", path.stem))
    return Case(path.stem, title, tuple(str(p) for p in reversed(chain)), MappingProxyType(values))


def parse_set(items: list[str] | None) -> dict[str, float | str]:
    """Parse ``--set dotted.name=value`` options.

    The value is in the key's SI unit or carries one of its accepted units
    (``bearing.h0=60e-6`` or ``bearing.h0=60um``).

    Parameters
    ----------
    items : list of str or None
        The option values, ``dotted.name=value`` each.

    """
    out: dict[str, float | str] = {}
    for item in items or []:
        if "=" not in item:
            raise InputError(f"--set {item!r}: expected dotted.name=value, e.g. --set bearing.h0=60e-6.")
        key, _, text = item.partition("=")
        key = key.strip()
        spec = _spec(key, f"--set {item!r}")
        if spec.check == "choice":
            out[key] = text.strip()
            continue
        out[key] = _number(key, spec, text, f"--set {item!r}")
    return out


def available(cases_dir: Path | None = None) -> list[tuple[str, str, str]]:
    """List (name, title, extends) of the case files in a folder.

    Parameters
    ----------
    cases_dir : Path, optional
        Folder searched; default the project's ``cases/``.

    """
    folder = cases_dir or CASES_DIR
    rows = []
    for path in sorted(folder.glob("*.toml")):
        doc = _read_toml(path)
        rows.append((path.stem, str(doc.get("title", "")), str(doc.get("extends", ""))))
    return rows


def update_file(path: Path, values: Mapping[str, float], source: str) -> None:
    """Rewrite the given keys of a case file in place, keeping each key's stated unit.

    Only ``key = { value = ..., unit = "...", source = "..." }`` lines are touched; the file is
    written to a temporary file and renamed, so a failure leaves the old file intact.

    Parameters
    ----------
    path : Path
        The case file.
    values : mapping of str to float
        Dotted key -> new value in the key's SI unit.
    source : str
        Written as the new values' source.

    """
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    section = ""
    pending = dict(values)
    line_re = re.compile(
        r'^(\s*)(\w+)(\s*=\s*)\{\s*value\s*=\s*[^,]+,\s*unit\s*=\s*"([^"]*)"\s*,\s*source\s*=\s*"[^"]*"\s*\}(.*)$'
    )
    for k, line in enumerate(lines):
        head = re.match(r"^\s*\[([^\]]+)\]", line)
        if head:
            section = head.group(1).strip()
            continue
        m = line_re.match(line)
        if not m:
            continue
        key = f"{section}.{m.group(2)}"
        if key in pending:
            unit = m.group(4)
            number = pending.pop(key) / UNITS[_spec(key, str(path)).unit][unit]
            lines[k] = (
                f'{m.group(1)}{m.group(2)}{m.group(3)}{{ value = {number:.6g}, unit = "{unit}", source = "{source}" }}{m.group(5)}\n'
            )
    if pending:
        raise InputError(
            f'{path}: no one-line entry for {sorted(pending)}; expected key = {{ value = ..., unit = "...", source = "..." }}.'
        )
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text("".join(lines), encoding="utf-8")
    tmp.replace(path)
