"""Command-line interface: parses options, calls the analyses, prints. The only module that prints.

Errors and exit codes
---------------------
- 0: success.
- 2: bad input of any kind — a case file, a measured file, an option, a size or a path. One
  paragraph on stderr, ``xtalk: error: <file, key or option>: <what is wrong>; expected <form>``,
  no traceback. Sizes (``analysis.points``, ``--points``, ``--param`` grids, ``--samples``,
  ``check`` points) are estimated before allocation (:mod:`xtalk.analysis.budget`) and a run estimated to
  need more than half the available memory or more than an hour is refused, with the estimate;
  ``--force-large`` runs it anyway. Output paths (``--out``, ``--csv``, ``--uff``) are checked
  before anything is computed. A ``MemoryError`` that escapes the estimate is reported the same
  way, naming the size options.
- 130: interrupted (Ctrl-C), one line; files are written atomically, so none is left half-written,
  and the finished chunks of a sweep or Monte Carlo are kept for resuming.
- 1: an internal failure on input that passed every check ("please report this"), or a write that
  failed for a reason other than the path (e.g. a full disk).
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import sys
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["build_parser", "main"]

REPORTS = Path("reports")


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad options as one paragraph and exit code 2, like other input errors."""

    def error(self, message: str) -> None:
        raise InputError(f"{self.prog}: {message}. Run `{self.prog} --help` for the expected options.")


def _common(p: argparse.ArgumentParser, out: bool = True) -> None:
    p.add_argument("--case", default="basic", help="case name in cases/ or path to a .toml file (default: basic)")
    p.add_argument(
        "--set",
        action="append",
        metavar="DOTTED.NAME=VALUE",
        dest="overrides",
        help="override a case value for this run, in SI or with a unit (repeatable), e.g. bearing.h0=60e-6",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout instead of tables")
    p.add_argument(
        "--cases-dir", type=Path, default=None, help="folder searched for case names (default: the project's cases/)"
    )
    if out:
        p.add_argument("--out", type=Path, default=None, help="output folder (default: reports/<case>/)")
    p.add_argument(
        "--force-large",
        action="store_true",
        help="run even if the size estimate (memory, time) exceeds half the available memory or an hour",
    )


def _load(args: argparse.Namespace):
    from ..analysis import budget
    from ..machine import case, validate

    c = case.load(args.case, args.cases_dir)
    overrides = case.parse_set(args.overrides, c)
    c = c.with_values(overrides, source="--set") if overrides else c
    validate.require_finite_model(c)
    budget.check_grid(c, force=getattr(args, "force_large", False))
    args.loaded_case = c  # what _emit and _outdir describe: the case as computed, overrides included
    return c


def _seed(seed: int) -> None:
    if seed < 0:
        raise InputError(f"--seed {seed}: expected a non-negative integer (numpy's default_rng seed), e.g. --seed 0.")


def _path_error(option: str, path: Path, exc: OSError) -> InputError:
    return InputError(f"{option} {path}: {exc.strerror or exc}; expected a usable path (each name under 255 bytes).")


def _existing_ancestor(option: str, path: Path) -> Path:
    """The nearest folder above ``path`` (or ``path`` itself) that exists, checked to be writable."""
    probe = path
    while True:
        try:
            if probe.exists():
                break
        except OSError as exc:  # ENAMETOOLONG and the like
            raise _path_error(option, path, exc) from None
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe != path and not probe.is_dir():
        raise InputError(f"{option} {path}: {probe} is a file, not a folder; expected a path under a folder.")
    folder = probe if probe.is_dir() else probe.parent
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(
            f"{option} {path}: cannot write into {folder} (permission denied); expected a writable folder."
        )
    return probe


def _file_name(text: str) -> Path:
    """An output file option: a path that names a file (``Path`` would drop a trailing ``/``)."""
    if text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(
            f"{text!r} ends with a path separator; expected a file name such as reports/m.csv"
        )
    return Path(text)


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse an output path that cannot be written before anything is computed (nothing is lost)."""
    files = [(f"--{o}", getattr(args, o)) for o in ("csv", "uff") if getattr(args, o, None) is not None]
    out = getattr(args, "out", None)
    if out is not None and args.command == "export":
        files.append(("--out", out))
    elif out is not None:
        if _existing_ancestor("--out", out) == out and not out.is_dir():
            raise InputError(f"--out {out}: is an existing file; expected a folder (created if missing).")
    for option, path in files:
        if _existing_ancestor(option, path) == path and path.is_dir():
            raise InputError(f"{option} {path}: is a folder; expected a file name.")


def _outdir(args: argparse.Namespace, label: str) -> Path:
    """The output folder: ``--out``, else ``reports/<label>/`` (the case name plus its overrides)."""
    out = args.out if args.out is not None else REPORTS / label
    args.run_dir = out  # where _emit records the case as computed, if the command wrote files there
    return out


def _write_run_case(c, out: Path) -> Path:
    """Write ``<out>/<label>.toml``: the case as computed, so ``--case`` on that file repeats the run exactly."""
    from ..machine import case as case_mod

    path = out / f"{c.label}.toml"
    origin = Path(c.chain[-1])
    extends = (
        origin.stem if case_mod.is_shipped(origin) or origin.parent.resolve() == case_mod.CASES_DIR.resolve() else None
    )
    if extends is None:
        extends = os.path.relpath(origin.resolve(), out.resolve())
    lines = [
        f"title = {json.dumps(c.heading, ensure_ascii=False)}",
        f"extends = {json.dumps(extends)}",
        "",
    ]
    sections: dict[str, list[str]] = {}
    for key, shown in c.overrides:
        head, _, name = key.rpartition(".")
        v = c.values[key]
        number, _, unit = shown.partition(" ")
        if not isinstance(v.si, str) and float(number) * case_mod.UNITS[v.unit].get(unit, 1.0) != v.si:
            number, unit = repr(v.si), v.unit  # the rounded display would not repeat the run exactly
        if isinstance(v.si, str):
            entry = f'{{ value = {json.dumps(v.si)}, source = "--set on the command line" }}'
        else:
            entry = f'{{ value = {number}, unit = {json.dumps(unit or v.unit)}, source = "--set on the command line" }}'
        sections.setdefault(head, []).append(f"{name} = {entry}")
    for head, entries in sections.items():
        lines += [f"[{head}]", *entries, ""]
    out.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text("\n".join(lines), encoding="utf-8")
    tmp.replace(path)
    return path


def _run_info(args: argparse.Namespace) -> dict | None:
    """What a JSON output was computed with: xtalk version, case, overrides, effective values [SI]."""
    from .. import __version__

    c = getattr(args, "loaded_case", None)
    if c is None:
        return None
    return {
        "xtalk_version": __version__,
        "case": c.name,
        "case_file": Path(c.chain[-1]).name,
        "overrides": {key: shown for key, shown in c.overrides},
        "parameters": {key: v.si for key, v in c.values.items()},
    }


def _emit(args: argparse.Namespace, data: dict, text: str) -> None:
    c, out = getattr(args, "loaded_case", None), getattr(args, "run_dir", None)
    if c is not None and c.overrides and out is not None and data.get("files"):
        written = str(_write_run_case(c, out))
        data["files"] = [*data["files"], written]
        text += f"\nwrote {written} (the case as computed: --case {written} repeats this run)"
    if args.json:
        run = data.get("run") or _run_info(args)
        print(json.dumps({**data, "run": run} if run else data, indent=2, default=float))
    else:
        print(text)


def cmd_cases(args: argparse.Namespace) -> int:
    """List the case files."""
    from ..machine import case

    rows = case.available(args.cases_dir)
    if args.json:
        listing = [
            {
                "name": n,
                "title": t,
                "extends": e,
                "file": str(p),
                "shipped": p.parent.resolve() == case.CASES_DIR.resolve(),
            }
            for n, t, e, p in rows
        ]
        print(
            json.dumps({"cases": listing, "search_path": [str(f) for f in case.search_path(args.cases_dir)]}, indent=2)
        )
    else:
        for n, t, e, p in rows:
            where = "" if p.parent.resolve() == case.CASES_DIR.resolve() else f"  [{p}]"
            print(f"{n:<12} {('extends ' + e) if e else '':<16} {t}{where}")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    """Print parameters, sources and derived quantities."""
    from ..machine import case
    from ..output import summary

    if args.keys:
        for key, spec in case.SCHEMA.items():
            print(f"{key:<34} [{spec.unit}] {spec.doc}")
        return 0
    c = _load(args)
    data = summary.info(c)
    f = data["film"]
    lines = [
        f"case {c.name}: {c.heading}",
        f"inherits: {' -> '.join(c.chain)}",
        f"film: h0 = {f['h0_m'] * 1e6:.1f} um, k = -dW/dh = {f['stiffness_N_per_m']:.4g} N/m per film, "
        f"p_r/p_s = {f['pressure_ratio']:.3f}, W(h0) = {f['load_N']:.4g} N, beta = {f['beta']:.3f}",
        f"pitch stiffness about the mass centre = {data['pitch_stiffness_N_m_per_rad']:.4g} N m/rad",
        f"nominal force (blocked coil, Gamma A_m e_d / R) = {data['nominal_force_N']:.4g} N "
        f"(the paper quotes {data['paper_force_N']:.0f} N)",
        "",
        f"{'key':<34} {'value':>14} {'unit':<8} source",
    ]
    for key, p in data["parameters"].items():
        value = p["value"] if isinstance(p["value"], str) else f"{p['value']:.6g}"
        lines.append(f"{key:<34} {value:>14} {p['unit']:<8} {p['source']}")
    _emit(args, data, "\n".join(lines))
    return 0


def _peak_lines(data: dict) -> list[str]:
    lines = [f"{'channel':<12} {'drive':<5} {'peak [Hz]':>10} {'peak [m/s^2]':>13}"]
    for key, inp in (("peaks", "e_h"), ("peaks_vertical_drive", "e_v")):
        for name, p in data[key].items():
            if p.get("zero_by_symmetry"):
                lines.append(f"{name:<12} {inp:<5} {'—':>10} {'—':>13}  {p['reason']}")
            else:
                lines.append(f"{name:<12} {inp:<5} {p['freq_hz']:>10.2f} {p['accel_mps2']:>13.4f}")
    return lines


def cmd_bode(args: argparse.Namespace) -> int:
    """Bode plots, paper-style plot and peak table."""
    from ..output import summary

    c = _load(args)
    data, arrays = summary.bode(c)
    out = _outdir(args, c.label)
    files = []
    if not args.no_plots:
        import numpy as np

        from ..output import plots

        lin, omega, h = arrays["lin"], arrays["omega"], arrays["response"]
        files.append(plots.save(plots.bode_figure(lin, omega, h, c.heading), out / "bode.png"))
        amps = {n: np.abs(h[:, lin.output(n), lin.input("e_h")]) * data["drive_V"] for n in data["peaks"]}
        files.append(
            plots.save(
                plots.paper_figure(omega, amps, arrays["peaks"], c.heading, data["drive_V"]), out / "acceleration.png"
            )
        )
    data["files"] = [str(f) for f in files]
    text = [
        f"case {c.name}: {c.heading}",
        f"drive e_d = {data['drive_V']:g} V (sine), band {data['band_hz'][0]:g}-{data['band_hz'][1]:g} Hz",
        *_peak_lines(data),
    ]
    text += [f"wrote {f}" for f in files]
    _emit(args, data, "\n".join(text))
    return 0


def cmd_crosstalk(args: argparse.Namespace) -> int:
    """Cross-talk transfer function and cross-axis ratio."""
    from ..output import summary

    c = _load(args)
    data, arrays = summary.crosstalk_summary(c)
    out = _outdir(args, c.label)
    files = []
    if not args.no_plots:
        from ..output import plots

        files.append(plots.save(plots.crosstalk_figure(arrays["results"], c.heading), out / "crosstalk.png"))
    data["files"] = [str(f) for f in files]

    def worst(part: dict, ratio: str) -> str:
        if part["zero_by_symmetry"]:
            return f"{ratio}: {part['reason']}"
        return (
            f"worst {ratio} = {part['peak_ratio']:.4g} at {part['peak_ratio_freq_hz']:.2f} Hz; "
            f"above the limit in {_bands(part['exceeds_limit_hz'])}"
        )

    text = [
        f"case {c.name}: cross-axis ratio limit {data['limit']:g}",
        f"horizontal drive: {worst(data, '|a_v_edge|/|a_h_center|')}",
        f"vertical drive:   {worst(data['vertical_drive'], '|a_h_center|/|a_v_edge|')}",
        *[f"wrote {f}" for f in files],
    ]
    _emit(args, data, "\n".join(text))
    return 0


def _bands(bands: list) -> str:
    return ", ".join(f"{a:.1f}-{b:.1f} Hz" for a, b in bands) if bands else "no band"


def cmd_modes(args: argparse.Namespace) -> int:
    """Mode table and mode-shape drawings."""
    from ..output import summary

    c = _load(args)
    data, arrays = summary.modes_summary(c)
    out = _outdir(args, c.label)
    files = []
    if not args.no_plots:
        from ..analysis import frequency
        from ..output import plots

        plant, ms = arrays["plant"], arrays["modes"]
        lin = frequency.linearize(plant)
        band = [m for m in ms if m.oscillatory and m.freq_hz <= c["analysis.fmax"]]
        pk = frequency.case_peaks(c)
        defl = {
            f"forced, e_h at {p.freq_hz:.1f} Hz\n({name} peak)": frequency.deflection(lin, p.omega)[: plant.n_dof]
            for name, p in pk.items()
            if not p.zero_by_symmetry
        }
        files.append(plots.save(plots.modes_figure(plant, band, defl, c.heading), out / "modes.png"))
    data["files"] = [str(f) for f in files]
    lines = [f"case {c.name}: {c.heading}", f"{'f [Hz]':>9} {'zeta':>8}  {'dominant':<11} energy shares"]
    for m in data["modes"]:
        shares = ", ".join(f"{k} {v:.2f}" for k, v in sorted(m["energy"].items(), key=lambda kv: -kv[1]) if v > 0.02)
        lines.append(f"{m['freq_hz']:>9.2f} {m['damping_ratio']:>8.4f}  {m['dominant']:<11} {shares}")
    for m in data["overdamped"]:
        lines.append(f"{'real pole':>9} {m['freq_hz']:>8.2f}  {m['dominant']:<11} (overdamped, |lambda|/2pi in Hz)")
    lines += [f"wrote {f}" for f in files]
    _emit(args, data, "\n".join(lines))
    return 0


#: Options of ``xtalk frf`` that only the virtual random test (``--estimate h1``) takes.
_H1_OPTIONS = ("averages", "level", "resolution", "duration", "sensor_noise")


def cmd_frf(args: argparse.Namespace) -> int:
    """Write the model's FRF, or a virtual random test's H1, as a measurement (CSV or UFF 58)."""
    import numpy as np

    from ..analysis import budget, synthetic
    from ..io import measurement
    from ..machine import model

    if args.estimate == "h1":
        return _frf_h1(args)
    given = [o for o in _H1_OPTIONS if getattr(args, o) is not None]
    if given:
        raise InputError(
            f"--{', --'.join(o.replace('_', '-') for o in given)}: only with --estimate h1 (the virtual random test); "
            "expected --estimate h1, or no such option for the model's FRF."
        )
    if args.magphase and args.csv is None:
        raise InputError("--magphase applies to --csv only; UFF 58 stores complex data.")
    if args.binary and args.uff is None:
        raise InputError("--binary applies to --uff only (binary UFF 58b).")
    _seed(args.seed)
    c = _load(args)
    if not (np.isfinite(args.noise) and args.noise >= 0):
        raise InputError(f"--noise {args.noise:g}: expected a non-negative relative noise level, e.g. 0.01 for 1 %.")
    if args.like is not None:
        given = [o for o in ("fmin", "fmax", "points", "channels") if getattr(args, o) is not None]
        if given:
            raise InputError(f"--like takes the grid and channels from {args.like}; drop --{', --'.join(given)}.")
        like = measurement.load(args.like)
        omega, channels = like.omega, like.channels
        fmin, fmax, points = float(like.freq_hz[0]), float(like.freq_hz[-1]), like.omega.size
    else:
        fmin = c["analysis.fmin"] if args.fmin is None else args.fmin
        fmax = c["analysis.fmax"] if args.fmax is None else args.fmax
        points = int(c["analysis.points"]) if args.points is None else args.points
        if not (np.isfinite(fmin) and fmin > 0):
            raise InputError(f"--fmin {fmin:g}: expected a positive frequency in Hz.")
        if not (np.isfinite(fmax) and fmax > fmin):
            raise InputError(f"--fmax {fmax:g}: expected a frequency in Hz above --fmin ({fmin:g} Hz).")
        if points < 2:
            raise InputError(f"--points {points}: expected an integer of at least 2.")
        if args.points is not None:
            budget.check_frequencies("--points", points, args.force_large)
        channels = measurement.parse_channels(args.channels or measurement.DEFAULT_CHANNELS, where="--channels")
        omega = 2 * np.pi * np.linspace(fmin, fmax, points)
    name = c.name + (f" (--set {' '.join(args.overrides)})" if args.overrides else "")
    m = synthetic.synthesize(model.linearize(model.assemble(c)), omega, channels, args.noise, args.seed, case_name=name)
    path, fmt = _write_measurement(args, m)
    data = {
        "case": c.name,
        "file": str(path),
        "format": fmt,
        "channels": list(m.names),
        "units": list(m.units),
        "band_hz": [fmin, fmax],
        "points": points,
        "noise": args.noise,
        "seed": args.seed,
        "source": m.source,
    }
    _emit(args, data, f"wrote {path}: {', '.join(m.names)}, {points} points {fmin:g}-{fmax:g} Hz, {m.source}")
    return 0


def _write_measurement(args: argparse.Namespace, m) -> tuple[Path, str]:
    from ..io import measurement

    target = args.csv if args.csv is not None else args.uff
    Path(target).parent.mkdir(parents=True, exist_ok=True)  # like --out: the folder is created if missing
    if args.csv is not None:
        return measurement.write_csv(m, args.csv, form="magphase" if args.magphase else "reim"), "csv"
    try:
        return measurement.write_uff(m, args.uff, binary=args.binary), "uff"
    except ValueError:
        raise InputError(
            f"--uff {args.uff}: neighbouring frequencies differ in less than ASCII UFF's 6 significant digits; "
            "expected a coarser grid (--points or --resolution) or --binary (UFF 58b, full precision)."
        ) from None


def _frf_h1(args: argparse.Namespace) -> int:
    """``xtalk frf --estimate h1``: H1 and coherence of a virtual random test on the nonlinear model."""
    from ..analysis import virtualtest
    from ..io import measurement

    for opt, why in (
        ("noise", "use --sensor-noise for the virtual test's sensor noise"),
        ("points", "the lines follow from --resolution"),
        ("like", "the lines follow from --resolution and --fmin/--fmax"),
    ):
        if getattr(args, opt) not in (None, 0.0):
            raise InputError(
                f"--{opt} applies to --estimate model only ({why}); expected it dropped with --estimate h1."
            )
    if args.magphase and args.csv is None:
        raise InputError("--magphase applies to --csv only; UFF 58 stores complex data.")
    if args.binary and args.uff is None:
        raise InputError("--binary applies to --uff only (binary UFF 58b).")
    c = _load(args)
    channels = measurement.parse_channels(args.channels or measurement.DEFAULT_CHANNELS, where="--channels")
    r = virtualtest.random_test(
        c,
        channels,
        level=1.0 if args.level is None else args.level,
        averages=virtualtest.AVERAGES if args.averages is None else args.averages,
        resolution=args.resolution,
        duration=args.duration,
        fmin=args.fmin,
        fmax=args.fmax,
        sensor_noise=0.0 if args.sensor_noise is None else args.sensor_noise,
        seed=args.seed,
        force=args.force_large,
    )
    m = r.measurement
    path, fmt = _write_measurement(args, m)
    data = {
        "case": c.name,
        "file": str(path),
        "format": fmt,
        "estimate": "h1",
        "channels": list(m.names),
        "units": list(m.units),
        "source": m.source,
        "virtual_test": r.to_dict(),
    }
    d = r.to_dict()
    text = [
        f"wrote {path}: {', '.join(m.names)}, {d['points']} lines {m.freq_hz[0]:g}-{m.freq_hz[-1]:g} Hz",
        f"virtual random test on the nonlinear model: drive {r.drive_rms:.4g} V RMS (level {r.level:g} x drive.level) "
        f"over {r.band_hz[0]:g}-{r.band_hz[1]:g} Hz on {', '.join(dict.fromkeys(i for _, i in m.channels))} in turn",
        f"H1 and coherence: {r.averages} averages, Hann, 50 % overlap, resolution {r.resolution:g} Hz, "
        f"sample rate {r.sample_rate:g} Hz (a DAQ records {r.duration:.4g} s per input)",
        f"sensor noise {r.sensor_noise:g} of the signal RMS, seed {r.seed}; lowest coherence {d['min_coherence']:.4f}; "
        f"smallest film gap {r.min_gap * 1e6:.3g} um ({d['min_gap_over_h0']:.0%} of h0, film {r.min_gap_film})",
    ]
    _emit(args, data, "\n".join(text))
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Fit the free parameters to the paper and optionally store them."""
    from ..analysis import calibrate
    from ..machine import case

    path = case.resolve("basic", args.cases_dir) if args.write else None
    if path is not None and case.is_shipped(path):  # checked before the fit, which takes seconds
        raise InputError(
            f"xtalk calibrate --write: {path} is the basic case of the installed package, not a file of yours; "
            "copy it into a folder of your own and pass that folder with --cases-dir (or run from a source "
            "checkout, whose cases/ is the project's)."
        )
    result = calibrate.calibrate(args.cases_dir)
    data = {"values": result.values, "rows": result.rows, "cost": result.cost, "nfev": result.nfev, "written": None}
    if path is not None:
        case.update_file(path, result.values, calibrate.SOURCE)
        data["written"] = str(path)
    lines = ["fitted values (SI):"] + [f"  {k:<34} {v:.6g}" for k, v in result.values.items()]
    lines += [
        "",
        f"{'case':<6} {'channel':<11} {'paper Hz':>9} {'xtalk Hz':>9} {'paper m/s2':>11} {'xtalk m/s2':>11} {'dev %':>7}",
    ]
    for r in result.rows:
        dev = 100 * (r["model_accel_mps2"] / r["paper_accel_mps2"] - 1)
        lines.append(
            f"{r['case']:<6} {r['channel']:<11} {r['paper_freq_hz']:>9.1f} {r['model_freq_hz']:>9.2f} "
            f"{r['paper_accel_mps2']:>11.2f} {r['model_accel_mps2']:>11.3f} {dev:>7.2f}"
        )
    lines.append(f"cost {result.cost:.4g} after {result.nfev} evaluations")
    lines.append(
        f"wrote {data['written']}"
        if data["written"]
        else "not written (use --write to store the values in cases/basic.toml)"
    )
    _emit(args, data, "\n".join(lines))
    return 0


def cmd_effects(args: argparse.Namespace) -> int:
    """List the effect library."""
    from ..machine import effects as fx

    data = {
        "effects": [
            {
                "id": e.id,
                "kind": e.kind,
                "title": e.title,
                "physics": e.physics,
                "parameters": {
                    n: {"unit": p.unit, "default": p.default, "bounds": list(p.bounds), "fitted": p.fit, "doc": p.doc}
                    for n, p in e.params.items()
                },
                "ties": sorted(e.ties),
            }
            for e in fx.LIBRARY.values()
        ]
    }
    lines = []
    for e in fx.LIBRARY.values():
        lines.append(f"{e.id} ({e.kind}): {e.title}")
        lines.append(f"    {e.physics}")
        for n, p in e.params.items():
            lines.append(
                f"    effects.{e.id}.{n} [{p.unit}] default {p.default:g}, bounds {p.bounds[0]:g}..{p.bounds[1]:g}"
                f"{'' if p.fit else ' (not fitted)'}: {p.doc}"
            )
        for other, note in e.ties.items():
            lines.append(f"    may tie with {other}: {note}")
    _emit(args, data, "\n".join(lines))
    return 0


def cmd_diagnose(args: argparse.Namespace) -> int:
    """Compare with a measurement, name and validate what explains it, write the updated case."""
    from ..analysis import budget, diagnose
    from ..io.paper import measured_path
    from ..output import plots

    c = _load(args)
    args.measured = measured_path(args.measured)
    target = diagnose.load_target(args.measured, args.row, args.noise, args.averages)
    if target.kind == "peaks":  # every model evaluation searches the peaks on the case's grid
        budget.check_grid(c, args.force_large, evaluations=budget.DIAGNOSIS_EVALUATIONS)
    else:  # every model evaluation is an FRF on the measured frequencies
        budget.check_frequencies(
            f"--measured {args.measured}: its", target.omega.size, args.force_large, budget.DIAGNOSIS_EVALUATIONS
        )
    if args.effects and args.candidates is not None:
        raise InputError(
            f"--effects {args.effects} and --candidates {args.candidates} both choose the candidates; expected one."
        )
    if args.effects:
        chosen: str | list[str] = [e.strip() for e in args.effects.split(",") if e.strip()]
    else:
        chosen = args.candidates or "all"
    progress = None if args.json else (lambda text: print(f"  {text}", file=sys.stderr, flush=True))
    result = diagnose.diagnose(c, target, chosen, progress=progress)
    out = args.out if args.out is not None else _outdir(args, c.label) / "diagnosis"
    out.mkdir(parents=True, exist_ok=True)
    case_path = result.save(out / f"{c.name}_diagnosed.toml")
    fig = plots.save(
        plots.diagnosis_figure(diagnose.overlay(result), f"{c.heading}: diagnosis against {target.source}"),
        out / "diagnosis_overlay.png",
    )
    data = diagnose.summary(result, str(case_path))
    data["run"] = _run_info(args)
    data["files"] = [str(case_path), str(fig)]
    summary_path = out / "diagnosis.json"
    tmp = summary_path.with_name(f".{summary_path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=float), encoding="utf-8")
    tmp.replace(summary_path)
    data["files"].append(str(summary_path))
    noise = f"{100 * target.noise:.2f} % per point (log-magnitude s.d.), {target.noise_source}"
    lines = [
        f"case {c.name} against {target.source}",
        f"noise {'(an assumption) ' if target.noise_assumed else ''}{noise}",
        f"{len(result.candidate_ids)} candidates; hold-out: {result.holdout_why}",
        "",
        "comparison:",
    ]
    for g in result.initial:
        where = "" if g.kind == "none" else f" in {diagnose.format_band(g.band_hz)}"
        lines.append(f"  {g.channel:<16} gap {g.gap_db:6.2f} dB, {g.kind}{where}")
    lines.append("")
    for k, s in enumerate(result.steps, 1):
        hold = "" if s.stand_in is None else f", held-out {s.holdout_gap_before_db:.2f} -> {s.holdout_gap_db:.2f} dB"
        flags = [f for f, on in (("STAND-IN", s.stand_in), ("AT BOUND", bool(s.at_bound))) if on]
        lines.append(
            f"step {k}: {s.effect} ({s.kind}; gap {s.gap_before_db:.2f} -> {s.gap_after_db:.2f} dB{hold}, "
            f"BIC -{s.delta_bic:.1f}){'  ' + ', '.join(flags) if flags else ''}"
        )
        for key, v in s.parameters.items():
            at = s.values_at_step[key]
            lines.append(f"         {key} = {v:.4g} {diagnose.unit_of(key)} (final joint fit; {at:.4g} at this step)")
    for a in result.ambiguous:
        lines.append(f"ambiguous: {a['note']}")
    lines += ["", f"verdict: {result.verdict}. {result.verdict_text}"]
    lines += [f"  remains: {r}" for r in result.remaining]
    lines += [f"wrote {f}" for f in data["files"]]
    _emit(args, data, "\n".join(lines))
    return 0


def _progress(message: str) -> None:
    print(f"xtalk report: {message}", file=sys.stderr, flush=True)


def cmd_report(args: argparse.Namespace) -> int:
    """HTML and PDF report of a case, or the reproduction of the paper."""
    from ..io.paper import measured_path
    from ..output import report

    if args.measured is not None:
        args.measured = measured_path(args.measured)
    if args.paper:
        if args.overrides or args.case != "basic":
            raise InputError(
                "--case and --set apply to case reports; --paper reports the basic, afl and oft cases as shipped."
            )
        rep = report.paper_report(args.cases_dir, args.measured, _progress)
    else:
        rep = report.case_report(_load(args), args.measured, _progress)
    html, pdf = report.write(rep, _outdir(args, rep.name), _progress)
    data = {
        "report": rep.name,
        "html": str(html),
        "pdf": str(pdf),
        "sections": [{"title": s.title, "available": s.available, "needs": s.needs} for s in rep.sections],
        **rep.data,
    }
    text = [f"wrote {html}", f"wrote {pdf}"]
    text += [f"section {s.title!r} is empty: run with {s.needs}" for s in rep.sections if not s.available]
    _emit(args, data, "\n".join(text))
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Export the linear model (.mat, Rattlesnake .npz) or its FRF (.csv)."""
    from ..output import export

    fmt = args.format
    if fmt is None:
        suffix = args.out.suffix.lstrip(".").lower() if args.out is not None else ""
        if suffix not in export.FORMATS:
            raise InputError(
                f"xtalk export: give --format {'|'.join(export.FORMATS)} (or an --out FILE ending in one of them)."
            )
        fmt = suffix
    elif args.out is not None and args.out.suffix.lstrip(".").lower() in export.FORMATS:
        if args.out.suffix.lstrip(".").lower() != fmt:
            raise InputError(
                f"xtalk export: --out {args.out} ends in {args.out.suffix}, but --format is {fmt}; expected an --out "
                f"ending in .{fmt} (or drop --format: the suffix chooses it)."
            )
    c = _load(args)
    out = args.out if args.out is not None else _outdir(args, c.label) / f"{c.label}.{fmt}"
    path = export.export(c, fmt, out)
    _emit(args, {"case": c.name, "format": fmt, "file": str(path)}, f"wrote {path}")
    return 0


def _numbers(option: str, text: str) -> list[float]:
    values = []
    for part in text.split(","):
        try:
            v = float(part)
        except ValueError:
            v = float("nan")
        if not (v > 0 and v < float("inf")):
            raise InputError(
                f"{option}: {part.strip()!r} is not a positive number; expected comma-separated positive numbers, "
                f"e.g. {option} 1,5,10."
            )
        values.append(v)
    return values


def cmd_check(args: argparse.Namespace) -> int:
    """Nonlinear check: steady-state sine response of the full Eq. (2) films against the linear model."""
    import numpy as np

    from ..analysis import budget, timedomain

    c = _load(args)
    band = (c["analysis.fmin"], c["analysis.fmax"])
    if args.freqs is not None:
        if args.fmin is not None or args.fmax is not None or args.points is not None:
            raise InputError("check: give either --freqs or --fmin/--fmax/--points, not both.")
        freqs = _numbers("--freqs", args.freqs)
        outside = [f for f in freqs if not band[0] <= f <= band[1]]
        if outside:
            raise InputError(
                f"--freqs: {', '.join(f'{f:g}' for f in outside)} Hz outside the analysis band {band[0]:g}-{band[1]:g} Hz; "
                "expected frequencies in the band (widen it with --set analysis.fmin=... / analysis.fmax=...)."
            )
    else:
        fmin = c["analysis.fmin"] if args.fmin is None else args.fmin
        fmax = c["analysis.fmax"] if args.fmax is None else args.fmax
        points = 30 if args.points is None else args.points
        if not (0 < fmin < fmax < float("inf")) or points < 1:
            raise InputError(
                f"check: expected 0 < --fmin < --fmax and --points >= 1, got fmin={fmin:g} Hz, fmax={fmax:g} Hz, "
                f"points={points}."
            )
        if not (band[0] <= fmin and fmax <= band[1]):
            raise InputError(
                f"check: --fmin/--fmax {fmin:g}-{fmax:g} Hz reach outside the analysis band {band[0]:g}-{band[1]:g} Hz; "
                "expected a range in the band (widen it with --set analysis.fmin=... / analysis.fmax=...)."
            )
        budget.check_points(
            f"check --points {points}", points * len(_numbers("--levels", args.levels)), args.force_large
        )
        freqs = list(np.linspace(fmin, fmax, points)) if points > 1 else [fmin]
    levels = _numbers("--levels", args.levels)
    budget.check_points(
        f"check: {len(freqs)} frequencies x {len(set(levels))} levels", len(freqs) * len(set(levels)), args.force_large
    )
    spot_at = None
    if args.at is not None:
        at = _numbers("--at", args.at)
        if len(at) != 2:
            raise InputError(f"--at: expected FREQ_HZ,LEVEL (two positive numbers), got {args.at!r}.")
        spot_at = (at[0], at[1])
    total = len(freqs) * len(set(levels))
    bar = _Progress("check", "points", False if args.no_progress or total <= 1 else None)
    try:
        result = timedomain.check(c, freqs, levels, drive_input=args.drive, spot_at=spot_at, progress=bar)
    finally:
        bar.close()
    data = result.to_dict()
    out = _outdir(args, c.label)
    files = []
    if not args.no_plots:
        from ..machine import model
        from ..output import plots

        files.append(plots.save(plots.check_error_figure(result), out / "check_error.png"))
        files.append(plots.save(plots.check_envelope_figure(result), out / "check_envelope.png"))
        if result.spot is not None:
            plant = model.assemble(c)
            point = result.at(result.spot.freq_hz, result.spot.level)
            history = timedomain.time_history(result, plant, point)
            files.append(plots.save(plots.check_time_figure(history, c.heading), out / "check_time.png"))
    data["files"] = [str(f) for f in files]
    h0 = result.h0
    lines = [
        f"case {c.name}: nonlinear check, sine drive "
        f"{'e_h and e_v (in phase)' if result.drive_input == 'both' else result.drive_input} = level x {result.e_d:g} V, "
        f"contact threshold {result.contact_fraction * h0 * 1e6:.2g} um ({100 * result.contact_fraction:g} % of "
        f"h0 = {h0 * 1e6:.3g} um)",
        "error: | |nonlinear| - |linear| | / |linear| of the amplitude at the drive frequency; "
        "h3: 3rd harmonic / fundamental",
        f"{'f [Hz]':>8} {'level':>6} {'err a_h [%]':>11} {'err a_v [%]':>11} {'h3 a_h [%]':>10} {'h3 a_v [%]':>10} "
        f"{'min gap [um]':>12}  note",
    ]
    for p in result.points:
        if p.converged and not p.contact:
            e, hr = p.error, p.harmonic_ratio
            lines.append(
                f"{p.freq_hz:>8.2f} {p.level:>6g} {100 * e['a_h_center']:>11.3f} {100 * e['a_v_edge']:>11.3f} "
                f"{100 * hr['a_h_center'][1]:>10.3f} {100 * hr['a_v_edge'][1]:>10.3f} {p.min_gap_m * 1e6:>12.2f}"
            )
        else:
            note = "film contact" if p.contact else f"no steady state ({p.method})"
            if not p.solved and p.contact:
                note = "film contact (above the contact level)"
            gap = f"{p.min_gap_m * 1e6:>12.2f}" if np.isfinite(p.min_gap_m) else f"{'-':>12}"
            lines.append(f"{p.freq_hz:>8.2f} {p.level:>6g} {'-':>11} {'-':>11} {'-':>10} {'-':>10} {gap}  {note}")
    for f, level in result.contacts:
        pts = result.by_frequency(f)
        hit = next(p for p in pts if p.contact and p.solved)
        below = [p.level for p in pts if p.converged and not p.contact]
        detail = f"film {hit.min_gap_film}" if hit.min_gap_film else "a film"
        detail += f" gap below {result.contact_fraction * h0 * 1e6:.2g} um"
        if below:
            detail += f"; no contact at level {max(below):g}"
        lines.append(f"film contact at level {level:g}, frequency {f:g} Hz ({detail})")
    v1, v5 = result.valid_up_to(0.01), result.valid_up_to(0.05)
    top = f"> {max(result.levels):g}"
    lines += [
        "validity envelope: drive level where the amplitude error first passes 1 % and 5 % "
        f"('{top}': not within the levels checked)",
        f"{'f [Hz]':>8} {'1 %':>8} {'5 %':>8} {'min gap [um]':>12}",
    ]
    for f in result.freqs_hz:
        gaps = [p.min_gap_m for p in result.by_frequency(f) if np.isfinite(p.min_gap_m)]
        low = f"< {min(result.levels):g}"  # 0.0: contact (or no steady state) already at the lowest level
        cells = [f"{top:>8}" if v is None else f"{low:>8}" if v == 0 else f"{v:>8.3g}" for v in (v1[f], v5[f])]
        lines.append(f"{f:>8.2f} {cells[0]} {cells[1]} {min(gaps) * 1e6:>12.2f}")
    if result.spot is not None:
        s = result.spot
        lines.append(
            f"spot check at {s.freq_hz:g} Hz, level {s.level:g}: DOP853 over {s.periods} periods stays within "
            f"{s.deviation:.1e} of the periodic state (fundamental differs by "
            f"{max(s.fundamental_pct.values()):.1e} %)"
        )
    elif spot_at is not None:
        lines.append(f"no time history at {spot_at[0]:g} Hz, level {spot_at[1]:g}: that point has no steady state")
    lines += [f"wrote {f}" for f in files]
    _emit(args, data, "\n".join(lines))
    return 0


class _Progress:
    """A one-line progress bar on stderr (CLI only); silent when disabled.

    ``enabled=None``: only when stderr is a terminal (a bar in a log file or a pipe is noise).
    The remaining time is shown once a first step has finished in this run (before that there is
    no rate to extrapolate).
    """

    def __init__(self, label: str, unit: str, enabled: bool | None = None) -> None:
        import time

        self.label, self.unit = label, unit
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.start = time.perf_counter()
        self.first: int | None = None
        self.shown = False
        self.width = 0

    def __call__(self, done: int, total: int) -> None:
        import time

        if not self.enabled:
            return
        if self.first is None:
            self.first = done  # resumed chunks do not count towards the rate
        elapsed = time.perf_counter() - self.start
        fresh = done - self.first
        eta = f", ETA {(total - done) * elapsed / fresh:.1f} s" if fresh > 0 else ""
        width = 30
        filled = int(width * done / max(total, 1))
        bar = "#" * filled + "-" * (width - filled)
        line = (
            f"{self.label} [{bar}] {100 * done / max(total, 1):5.1f}% {done}/{total} {self.unit}, {elapsed:.1f} s{eta}"
        )
        self.width = max(self.width, len(line))
        sys.stderr.write("\r" + line.ljust(self.width))  # spaces cover the rest of a longer previous line
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _interrupted(bar: _Progress, store: _ChunkStore) -> int:
    """Ctrl-C during a study: say what is kept and how to resume; exit code 130."""
    bar.close()
    kept = len(list(store.folder.glob("chunk_*.npz")))
    print(
        f"xtalk: interrupted; {kept} finished chunks are kept in {store.folder}; run the same command again to resume.",
        file=sys.stderr,
    )
    return 130


class _ChunkStore:
    """Finished chunks of a study on disk, one file per chunk, written atomically.

    Each chunk is a ``chunk_NNNNNN.npz`` (exact binary metrics; a Monte Carlo chunk also holds its
    envelope histogram). ``manifest.json`` holds a fingerprint of the study (case values, axes or
    distributions, chunk size); chunks in a folder with the same fingerprint are reused, so an interrupted run
    resumes where it stopped. A different study in the same folder starts afresh.
    """

    def __init__(self, folder: Path, spec: dict) -> None:
        import hashlib

        self.folder = folder
        self.key = hashlib.sha256(json.dumps(spec, sort_keys=True, default=float).encode()).hexdigest()
        self.done: dict[int, dict] = {}
        manifest = folder / "manifest.json"
        if manifest.is_file() and json.loads(manifest.read_text()).get("fingerprint") == self.key:
            self._load()
        else:
            folder.mkdir(parents=True, exist_ok=True)
            for old in folder.glob("chunk_*"):
                old.unlink()
            self._write(manifest, json.dumps({"fingerprint": self.key, "spec": spec}, indent=1, default=float))

    @staticmethod
    def _write(path: Path, text: str | None = None, writer=None) -> None:
        import os

        tmp = path.with_name(f".{path.name}.tmp")
        if writer is None:
            tmp.write_text(text or "", encoding="utf-8")
        else:
            writer(tmp)
        os.replace(tmp, path)

    def _load(self) -> None:
        import numpy as np

        for path in sorted(self.folder.glob("chunk_*.npz")):
            with np.load(path) as data:
                out: dict = {"metrics": {k[2:]: data[k] for k in data.files if k.startswith("m:")}}
                if "counts" in data.files:
                    out["counts"], out["clipped"] = data["counts"], int(data["clipped"])
            self.done[int(path.stem.split("_")[1])] = out

    def save(self, index: int, out: dict) -> None:
        import numpy as np

        arrays = {f"m:{k}": v for k, v in out["metrics"].items()}
        if "counts" in out:
            arrays.update(counts=out["counts"], clipped=np.array(out["clipped"]))

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)

        self._write(self.folder / f"chunk_{index:06d}.npz", writer=write)

    def discard(self) -> None:
        """Remove the folder once the study's outputs are written (chunks are kept only for resuming)."""
        for path in self.folder.glob("*"):
            if path.name == "manifest.json" or path.name.startswith(("chunk_", ".chunk_")):
                path.unlink()
        if not any(self.folder.iterdir()):
            self.folder.rmdir()


def _write_csv(frame, path: Path) -> Path:
    import os

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    frame.to_csv(tmp, index=False)
    os.replace(tmp, path)
    return path


def _si(value: float, unit: str) -> str:
    return f"{value:.4g} {unit}"


def _progress_enabled(args: argparse.Namespace) -> bool | None:
    return args.progress  # None: when stderr is a terminal


def cmd_sweep(args: argparse.Namespace) -> int:
    """Batched parameter map: peaks, cross-axis ratio and natural frequencies on a 1-3 axis grid."""
    import math

    from ..analysis import budget, sweep
    from ..machine import case

    c = _load(args)
    if not args.param:
        raise InputError("xtalk sweep: no --param given; expected one to three --param dotted.name=start:stop:n.")
    axes = [sweep.parse_axis(t, force=args.force_large) for t in args.param]
    n = math.prod(a.values.size for a in axes)
    budget.check_study(
        f"--param {' '.join(args.param)} ({n:g} points)",
        n,
        len(sweep.METRICS) + len(axes),
        c["analysis.points"],
        args.force_large,
    )
    sweep.prepare_sweep(c, axes)  # every check before any work
    names = [a.name for a in axes]
    along = args.design or ("geometry.force_height" if "geometry.force_height" in names else names[0])
    if along not in names:
        raise InputError(f"--design {along!r}: not a swept key; expected one of {names}.")
    sweep.check_scheduler(args.scheduler)
    if args.objective not in sweep.METRICS:
        raise InputError(f"--objective {args.objective!r}: unknown metric; expected one of {list(sweep.METRICS)}.")
    if args.chunk is not None and args.chunk < 1:
        raise InputError(f"--chunk {args.chunk}: expected a positive number of points per chunk.")
    out = _outdir(args, c.label)
    chunk = args.chunk or sweep.chunk_size(c)
    from .. import __version__

    spec = {
        "xtalk": __version__,
        "study": "sweep",
        "case": {k: v.si for k, v in c.values.items()},
        "axes": {a.name: a.values.tolist() for a in axes},
        "chunk": chunk,
    }
    store = _ChunkStore(out / "sweep_chunks", spec)
    bar = _Progress("sweep", "points", _progress_enabled(args))
    try:
        result = sweep.run_sweep(
            c, axes, chunk=chunk, scheduler=args.scheduler, progress=bar, on_chunk=store.save, done=store.done
        )
    except KeyboardInterrupt:
        return _interrupted(bar, store)
    bar.close()
    files = [_write_csv(result.table(), out / "sweep.csv")]
    best = sweep.design(c, result, along, args.objective)
    marks = sweep.paper_marks(c, result.names, args.cases_dir)
    at_marks = sweep.evaluate(c, result.names, list(marks.values())) if marks else {}
    if not args.no_plots:
        from ..output import plots

        files.append(plots.save(plots.sweep_figure(result, best, marks, c.heading), out / "sweep_maps.png"))
        files.append(plots.save(plots.design_figure(result, best, marks, c.heading), out / "sweep_design.png"))
    unit = case.SCHEMA[along].unit
    nom = best.nominal
    data = {
        "case": c.name,
        "axes": [{"name": a.name, "unit": a.unit, "values": a.values.tolist()} for a in axes],
        "n_points": int(result.points.shape[0]),
        "chunk": chunk,
        "metric_units": {k: u for k, (u, _) in sweep.METRICS.items()},
        "design": {
            "along": along,
            "unit": unit,
            "objective": best.objective,
            "objective_unit": sweep.METRICS[best.objective][0],
            "at": nom["at"],
            "optimum": nom["value"],
            "objective_at_optimum": nom["objective"],
            "case_value": nom["case_value"],
            "objective_at_case_value": nom["case_objective"],
            "grid_optimum_per_row": {
                "others": list(best.others),
                "other_values": best.other_points.tolist(),
                "best": best.best.tolist(),
                "objective": best.best_objective.tolist(),
            },
        },
        "paper_cases": {
            name: {
                "coordinates": dict(zip(result.names, xy, strict=True)),
                **{k: float(v[i]) for k, v in at_marks.items()},
            }
            for i, (name, xy) in enumerate(marks.items())
        },
        "points": result.table().to_dict(orient="records"),
        "files": [str(f) for f in files],
    }
    m = result.metrics
    at = ", ".join(f"{k} = {v:.4g}" for k, v in nom["at"].items())
    ou = sweep.METRICS[best.objective][0]
    text = [
        f"case {c.name}: sweep of {' x '.join(f'{a.name} ({a.values.size})' for a in axes)} = {data['n_points']} points",
        f"v_peak (cross-talk peak, a_v_edge under e_h): {m['v_peak_mps2'].min():.4g} to {m['v_peak_mps2'].max():.4g} m/s^2; "
        f"its frequency {m['v_peak_hz'].min():.2f} to {m['v_peak_hz'].max():.2f} Hz",
        f"h_peak: {m['h_peak_hz'].min():.2f} to {m['h_peak_hz'].max():.2f} Hz; worst cross-axis ratio up to {m['ratio_peak'].max():.4g}",
        f"design: {along} minimising {best.objective}{' at ' + at if at else ''}: {_si(nom['value'], unit)} "
        f"gives {nom['objective']:.4g} {ou} (case value {_si(nom['case_value'], unit)} gives {nom['case_objective']:.4g} {ou})",
    ]
    for name, row in data["paper_cases"].items():
        text.append(
            f"paper case {name:<5} on the map: v_peak {row['v_peak_mps2']:.4g} m/s^2 at {row['v_peak_hz']:.2f} Hz, "
            f"h_peak {row['h_peak_mps2']:.4g} m/s^2 at {row['h_peak_hz']:.2f} Hz"
        )
    text += [f"wrote {f}" for f in files]
    store.discard()  # the outputs above are complete: nothing to resume
    _emit(args, data, "\n".join(text))
    return 0


def cmd_montecarlo(args: argparse.Namespace) -> int:
    """Tolerance Monte Carlo: distributions, percentile bands and variance-based sensitivity."""
    import numpy as np

    from ..analysis import budget, sweep

    _seed(args.seed)
    c = _load(args)
    if not args.vary:
        raise InputError("xtalk montecarlo: no --vary given; expected --vary dotted.name=normal:MEAN:STD (repeatable).")
    dists = [sweep.parse_distribution(t) for t in args.vary]
    if args.samples < 1:
        raise InputError(f"--samples {args.samples}: expected a positive number of samples.")
    if args.chunk is not None and args.chunk < 1:
        raise InputError(f"--chunk {args.chunk}: expected a positive number of samples per chunk.")
    budget.check_study(
        f"--samples {args.samples}",
        args.samples,
        len(sweep.METRICS) + len(dists),
        c["analysis.points"],
        args.force_large,
    )
    sweep.draw(c, dists, args.samples, args.seed)  # every check before any work
    sweep.check_scheduler(args.scheduler)
    out = _outdir(args, c.label)
    chunk = args.chunk or sweep.chunk_size(c)
    from .. import __version__

    spec = {
        "xtalk": __version__,
        "study": "montecarlo",
        "case": {k: v.si for k, v in c.values.items()},
        "vary": [[d.name, d.kind, d.a, d.b] for d in dists],
        "samples": args.samples,
        "seed": args.seed,
        "chunk": chunk,
    }
    store = _ChunkStore(out / "montecarlo_chunks", spec)
    bar = _Progress("montecarlo", "samples", _progress_enabled(args))
    try:
        result = sweep.run_montecarlo(
            c,
            dists,
            args.samples,
            args.seed,
            chunk=chunk,
            scheduler=args.scheduler,
            progress=bar,
            on_chunk=store.save,
            done=store.done,
        )
    except KeyboardInterrupt:
        return _interrupted(bar, store)
    bar.close()
    files = [_write_csv(result.table(), out / "montecarlo.csv")]
    if not args.no_plots:
        from ..output import plots

        files.append(
            plots.save(
                plots.montecarlo_figure(result, c.heading, c["analysis.crosstalk_limit"]), out / "montecarlo.png"
            )
        )
    stats = {}
    for name, values in result.metrics.items():
        v = values[np.isfinite(values)]
        p5, p50, p95 = np.percentile(v, [5, 50, 95]) if v.size else (np.nan,) * 3
        stats[name] = {
            "unit": sweep.METRICS[name][0],
            "nominal": result.nominal[name],
            "mean": float(v.mean()) if v.size else float("nan"),
            "std": float(v.std()) if v.size else float("nan"),
            "p5": float(p5),
            "p50": float(p50),
            "p95": float(p95),
        }
    data = {
        "case": c.name,
        "samples": args.samples,
        "seed": args.seed,
        "vary": [{"name": d.name, "kind": d.kind, "a": d.a, "b": d.b} for d in dists],
        "metrics": stats,
        "sensitivity_S1": {
            m: {k: {"S1": s, "conf95": e} for k, (s, e) in v.items()} for m, v in result.sensitivity.items()
        },
        "envelope_bin_decades": result.bin_decades,
        "envelope_clipped_share": result.clipped,
        "files": [str(f) for f in files],
    }
    text = [f"case {c.name}: Monte Carlo, {args.samples} samples (seed {args.seed}) of " + ", ".join(args.vary)]
    text.append(f"{'metric':<18} {'unit':<6} {'nominal':>10} {'p5':>10} {'p50':>10} {'p95':>10}")
    for name in (
        "h_peak_hz",
        "h_peak_mps2",
        "v_peak_hz",
        "v_peak_mps2",
        "ratio_peak",
        "mode1_hz",
        "mode2_hz",
        "mode3_hz",
    ):
        s = stats[name]
        text.append(
            f"{name:<18} {s['unit']:<6} {s['nominal']:>10.4g} {s['p5']:>10.4g} {s['p50']:>10.4g} {s['p95']:>10.4g}"
        )
    for metric, by_key in result.sensitivity.items():
        ranked = sorted(by_key.items(), key=lambda kv: -kv[1][0])
        text.append(f"spread of {metric} driven by: " + ", ".join(f"{k} S1={s:.2f}±{e:.2f}" for k, (s, e) in ranked))
    text += [f"wrote {f}" for f in files]
    store.discard()  # the outputs above are complete: nothing to resume
    _emit(args, data, "\n".join(text))
    return 0


def _study_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address (tcp://host:port) to run the chunks on, or 'local' for a LocalCluster; default: this process",
    )
    p.add_argument("--chunk", type=int, default=None, help="points per chunk (default: from a 128 MiB budget)")
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar on stderr (default: when stderr is a terminal)",
    )
    p.add_argument("--no-plots", action="store_true", help="compute and write the table only")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``xtalk`` command."""
    parser = _Parser(
        prog="xtalk",
        description="Cross-talk analysis of two-axis electro-dynamic shake tables on hydrostatic oil bearings.",
    )
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"xtalk {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("cases", help="list the case files")
    p.add_argument("--json", action="store_true")
    p.add_argument("--cases-dir", type=Path, default=None)
    p.set_defaults(func=cmd_cases)
    p = sub.add_parser("info", help="parameters with units and sources, film stiffness, derived quantities")
    _common(p, out=False)
    p.add_argument("--keys", action="store_true", help="list every case key with its unit (the nomenclature)")
    p.set_defaults(func=cmd_info)
    for name, func, text in (
        ("bode", cmd_bode, "Bode plots, paper-style acceleration plot and peak table"),
        ("crosstalk", cmd_crosstalk, "cross-talk transfer function and cross-axis ratio"),
        ("modes", cmd_modes, "eigenmodes, damping, dominant motion and mode-shape drawings"),
    ):
        p = sub.add_parser(name, help=text)
        _common(p)
        p.add_argument("--no-plots", action="store_true", help="compute and print only")
        p.set_defaults(func=func)
    p = sub.add_parser("effects", help="list the library of candidate effects the diagnosis can name")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_effects)
    p = sub.add_parser("diagnose", help="find where model and measurement disagree, name the missing effect, fit it")
    _common(p)
    p.add_argument(
        "--measured",
        required=True,
        help="measured FRF (.csv, .uff/.unv) or peak table (.csv), or a shipped data set: paper:tsukui2010",
    )
    p.add_argument(
        "--candidates",
        choices=("effects", "parameters", "all"),
        default=None,
        help="what may explain the gap: library effects, deviations of the case's assumed or calibrated values, "
        "or both (default all)",
    )
    p.add_argument(
        "--effects",
        default=None,
        help="comma-separated candidate ids instead (effect ids or dotted keys such as table.mass)",
    )
    p.add_argument("--row", default=None, help="row of a peak table to use (default: its only measurement row)")
    p.add_argument(
        "--noise",
        type=float,
        default=None,
        help="relative RMS noise of the measured FRF, e.g. 0.01 (default: from coherence or from the data)",
    )
    p.add_argument(
        "--averages",
        type=int,
        default=None,
        help="number of averages of an H1 estimate with coherence (default: the file's 'averages', if any)",
    )
    p.set_defaults(func=cmd_diagnose)
    p = sub.add_parser("sweep", help="batched parameter map (1-3 axes): peaks, cross-axis ratio, natural frequencies")
    _common(p)
    p.add_argument(
        "--param",
        action="append",
        metavar="DOTTED.NAME=START:STOP:N",
        help="swept key, N values from START to STOP (or =v1,v2,...), SI or with a unit; repeat for 2-3 axes",
    )
    p.add_argument("--design", default=None, help="swept key to optimise (default: geometry.force_height if swept)")
    p.add_argument(
        "--objective", default="v_peak_mps2", help="metric to minimise (default: v_peak_mps2, the cross-talk peak)"
    )
    _study_options(p)
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("montecarlo", help="tolerance Monte Carlo: distributions, percentile bands, sensitivity")
    _common(p)
    p.add_argument(
        "--vary",
        action="append",
        metavar="DOTTED.NAME=normal:MEAN:STD|uniform:LOW:HIGH",
        help="toleranced key and its distribution, SI or with a unit (repeatable)",
    )
    p.add_argument("--samples", type=int, default=1000, help="number of samples (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed of numpy's default_rng (default 0)")
    _study_options(p)
    p.set_defaults(func=cmd_montecarlo)
    p = sub.add_parser("calibrate", help="fit the free parameters to the model rows of the paper's Tables 2-3")
    p.add_argument("--write", action="store_true", help="store the fitted values in cases/basic.toml")
    p.add_argument("--json", action="store_true")
    p.add_argument("--cases-dir", type=Path, default=None)
    p.set_defaults(func=cmd_calibrate)
    p = sub.add_parser(
        "frf",
        help="write the model's FRF (or, --estimate h1, a virtual random test's H1 and coherence) as a measurement",
    )
    _common(p, out=False)
    dest = p.add_mutually_exclusive_group(required=True)
    dest.add_argument("--csv", type=_file_name, help="write CSV (layout in docs/measurements.md, 'CSV layout')")
    dest.add_argument("--uff", type=_file_name, help="write UFF data-sets 58 (.uff or .unv)")
    p.add_argument("--noise", type=float, default=0.0, help="relative RMS of multiplicative complex noise (default 0)")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the noise generator (h1: of the drive and sensor noise) (default 0)",
    )
    p.add_argument("--fmin", type=float, default=None, help="lowest frequency [Hz] (default: the case's analysis.fmin)")
    p.add_argument(
        "--fmax", type=float, default=None, help="highest frequency [Hz] (default: the case's analysis.fmax)"
    )
    p.add_argument(
        "--points", type=int, default=None, help="number of frequencies (default: the case's analysis.points)"
    )
    p.add_argument(
        "--channels",
        default=None,
        help="comma-separated <output>/<input> channels (default: a_h_center/e_h,a_v_edge/e_h)",
    )
    p.add_argument(
        "--like",
        type=Path,
        default=None,
        metavar="MEASURED",
        help="take frequencies and channels from a measurement file (.csv/.uff/.unv), validated on reading",
    )
    p.add_argument("--magphase", action="store_true", help="CSV with :mag and :phase_deg columns instead of :re/:im")
    p.add_argument("--binary", action="store_true", help="UFF 58b binary (full precision) instead of ASCII")
    p.add_argument(
        "--estimate",
        choices=("model", "h1"),
        default="model",
        help="model: the linear model's FRF (default); h1: H1 and coherence of a virtual random test on the "
        "nonlinear model (Welch, Hann, 50 %% overlap)",
    )
    p.add_argument("--averages", type=int, default=None, help="h1: number of Welch averages per input (default 60)")
    p.add_argument(
        "--level",
        type=float,
        default=None,
        help="h1: RMS of the random drive as a multiple of the case's drive.level (default 1)",
    )
    res = p.add_mutually_exclusive_group()
    res.add_argument("--resolution", type=float, default=None, help="h1: frequency resolution [Hz] (default 0.25)")
    res.add_argument(
        "--duration",
        type=float,
        default=None,
        help="h1: acquisition time per input [s] of one record with 50 %% overlap; sets the resolution",
    )
    p.add_argument(
        "--sensor-noise",
        type=float,
        default=None,
        help="h1: white sensor noise, in-band RMS relative to each channel's signal RMS (default 0)",
    )
    p.set_defaults(func=cmd_frf)
    p = sub.add_parser("report", help="HTML and PDF report of a case (or --paper: the reproduction of Tables 2-3)")
    _common(p)
    p.add_argument("--paper", action="store_true", help="report the basic, AFL and OFT cases against Tables 2-3")
    p.add_argument(
        "--measured",
        default=None,
        metavar="FILE",
        help="measurement to diagnose: a file or a shipped data set (paper:tsukui2010)",
    )
    p.set_defaults(func=cmd_report)
    p = sub.add_parser("export", help="linear model as .mat (MATLAB) or .npz (Rattlesnake), or its FRF as .csv")
    _common(p, out=False)
    p.add_argument("--format", choices=("mat", "npz", "csv"), default=None, help="file format (default: from --out)")
    p.add_argument(
        "--out", type=Path, default=None, metavar="FILE", help="output file (default: reports/<case>/<case>.FORMAT)"
    )
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("check", help="nonlinear check: is the linearisation about h0 valid at the planned drive level?")
    _common(p)
    p.add_argument("--freqs", default=None, metavar="F1,F2,...", help="drive frequencies [Hz], comma-separated")
    p.add_argument("--fmin", type=float, default=None, help="lowest frequency [Hz] (default: the case's analysis.fmin)")
    p.add_argument(
        "--fmax", type=float, default=None, help="highest frequency [Hz] (default: the case's analysis.fmax)"
    )
    p.add_argument("--points", type=int, default=None, help="number of frequencies from --fmin to --fmax (default 30)")
    p.add_argument("--levels", default="1,5,10,20", metavar="L1,L2,...", help="drive levels, multiples of drive.level")
    p.add_argument(
        "--drive",
        choices=("e_h", "e_v", "both"),
        default="e_h",
        help="driven input (default e_h); both: e_h and e_v in phase, each level x drive.level",
    )
    p.add_argument("--at", default=None, metavar="FREQ,LEVEL", help="point of the time-history figure and spot check")
    p.add_argument("--no-plots", action="store_true", help="compute and print only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_check)
    return parser


#: OSError numbers that mean the user's path cannot be used (bad input, exit 2), not a failure of ours.
_PATH_ERRNOS = frozenset(
    {errno.ENAMETOOLONG, errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOTDIR, errno.EISDIR, errno.ENOENT, errno.ELOOP}
)


def _use_agg() -> None:
    """Draw into files with the non-interactive Agg backend, whatever the user's default.

    The library never touches the backend (a notebook's inline plots must keep working); the
    command selects it. Before matplotlib is imported the environment variable is enough (and
    costs nothing for commands that draw nothing); after, ``matplotlib.use`` switches.
    """
    import os

    if "matplotlib" in sys.modules:
        sys.modules["matplotlib"].use("Agg")
    else:
        os.environ["MPLBACKEND"] = "Agg"


def main(argv: list[str] | None = None) -> int:
    """Run the CLI and return its exit code.

    Exit codes: 0 success; 2 bad input (a case file, measurement, option, size or path; one paragraph
    on stderr naming it and the expected form); 130 interrupted (Ctrl-C; finished chunks of a sweep or
    Monte Carlo are kept for resuming, files are written atomically so none is left half-written);
    1 an internal failure on valid input (please report it) or a failed write (disk full).

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code.

    """
    _use_agg()
    try:
        args = build_parser().parse_args(argv)
        _check_outputs(args)
        return args.func(args)
    except InputError as exc:
        print(f"xtalk: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            "xtalk: interrupted; files already written are complete (atomic writes), finished chunks of a sweep or "
            "Monte Carlo are kept; run the same command again to resume.",
            file=sys.stderr,
        )
        return 130
    except MemoryError:
        print(
            "xtalk: error: out of memory; expected a smaller size: --points, analysis.points (--set analysis.points=N), "
            "--param ...:N, --samples, check --points/--freqs/--levels, or frf --estimate h1 --resolution/--duration/"
            "--averages.",
            file=sys.stderr,
        )
        return 2
    except BrokenPipeError:  # output piped into `head` and the like: not an error of ours
        return 0
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        # a computation that failed on input that passed every check: an internal failure
        print(
            f"xtalk: error: the computation failed ({type(exc).__name__}: {exc}). The inputs passed validation; "
            "please report this with the command line and case file.",
            file=sys.stderr,
        )
        return 1
    except OSError as exc:
        if exc.errno in _PATH_ERRNOS:
            print(
                f"xtalk: error: cannot use the path {exc.filename or ''}: {exc.strerror or exc}; expected an existing, "
                "readable input or a writable output path (each name under 255 bytes), given with --case, "
                "--measured or --out.",
                file=sys.stderr,
            )
            return 2
        print(
            f"xtalk: error: could not read or write {exc.filename or ''}: {exc.strerror or exc}. "
            "Check the free space and the path given with --out or --case.",
            file=sys.stderr,
        )
        return 1
    except Exception as exc:  # anything else is ours: one paragraph, not a traceback
        print(
            f"xtalk: error: internal failure ({type(exc).__name__}: {exc}). Please report this with the command line "
            "and case file.",
            file=sys.stderr,
        )
        return 1
