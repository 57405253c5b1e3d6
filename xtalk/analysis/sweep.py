"""Parameter studies at scale: batched grid sweeps, tolerance Monte Carlo, variance-based sensitivity.

Every point of a study is one case (``case.with_values``) built with the project's own
``model.assemble`` and ``model.linearize``, so whatever the model holds (and any effect added to
it) is what a sweep evaluates. What is batched is the expensive part: the points of a
micro-batch are stacked into ``(P, n, n)`` arrays, balanced with the state scaling of the
study's case (:func:`study_scale`, as :func:`xtalk.analysis.frequency.frf` balances one model) and
eigen-decomposed in one call; the FRF is a modal sum with one second-order term per conjugate
pole pair; the golden-section peak refinement of :func:`xtalk.analysis.frequency.peaks`, the cross-axis
ratio of :func:`xtalk.analysis.frequency.crosstalk` and the lowest natural frequencies are array
operations over all points at once. No python-control object is built on the hot path. Points
whose balanced eigenvectors are ill-conditioned (``frequency.MODAL_COND_LIMIT``) fall back to the
single-case functions, exactly as ``frequency.frf(method="auto")`` does.

Work is split into chunks of points so memory stays bounded (:func:`chunk_size`); chunks run in
this process or, given a scheduler, on a Dask ``distributed`` cluster (existing engine, not a
home-made pool). Callers get each finished chunk through ``on_chunk`` (the CLI writes it to disk)
and may hand finished chunks back through ``done`` to resume an interrupted study.

Units: study values are in their key's SI unit (see ``xtalk.machine.case.SCHEMA``); the metric table is
the user-facing edge of the analysis, so its frequencies are in Hz (column names carry units).
"""

from __future__ import annotations

import functools
import math
import os
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import InputError
from ..machine import case as case_mod
from ..machine import effects as fx
from ..machine import validate
from ..machine.case import Case
from ..machine.model import Linear, assemble, linearize
from . import budget
from .frequency import MODAL_COND_LIMIT, frf, grid, peaks

__all__ = [
    "CHANNELS",
    "CHUNK_BYTES",
    "CURVES",
    "FRF_BATCH",
    "METRICS",
    "MICRO_BATCH",
    "N_MODES",
    "PAPER_CASES",
    "SENSITIVITY_METRICS",
    "SENSITIVITY_SAMPLES",
    "Axis",
    "Design",
    "Distribution",
    "MonteCarloResult",
    "SweepResult",
    "build",
    "check_scheduler",
    "chunk_size",
    "design",
    "draw",
    "evaluate",
    "frf_batch",
    "frf_study",
    "grid_points",
    "paper_marks",
    "parse_axis",
    "parse_distribution",
    "prepare_sweep",
    "run_montecarlo",
    "run_sweep",
    "sensitivity",
    "spec",
    "study_scale",
]

#: Peak channels as (metric prefix, output, input): the paper's two sensors under each drive.
CHANNELS = (
    ("h", "a_h_center", "e_h"),
    ("v", "a_v_edge", "e_h"),
    ("vd_h", "a_h_center", "e_v"),
    ("vd_v", "a_v_edge", "e_v"),
)
#: Number of lowest natural frequencies reported per point.
N_MODES = 3

#: Every per-point metric: name -> (unit, meaning). The table columns of a sweep and of a Monte Carlo run.
METRICS: dict[str, tuple[str, str]] = {
    "h_peak_hz": ("Hz", "peak frequency of a_h_center under horizontal drive e_h"),
    "h_peak_mps2": ("m/s^2", "peak of a_h_center under e_h at the drive level"),
    "v_peak_hz": ("Hz", "peak frequency of a_v_edge under e_h (the cross-talk peak)"),
    "v_peak_mps2": ("m/s^2", "peak of a_v_edge under e_h at the drive level (the cross-talk peak)"),
    "vd_h_peak_hz": ("Hz", "peak frequency of a_h_center under vertical drive e_v"),
    "vd_h_peak_mps2": ("m/s^2", "peak of a_h_center under e_v at the drive level"),
    "vd_v_peak_hz": ("Hz", "peak frequency of a_v_edge under e_v"),
    "vd_v_peak_mps2": ("m/s^2", "peak of a_v_edge under e_v at the drive level"),
    "ratio_peak": ("1", "worst cross-axis ratio |a_v_edge|/|a_h_center| under e_h on the analysis grid"),
    "ratio_peak_hz": ("Hz", "frequency of the worst cross-axis ratio under e_h"),
    "vd_ratio_peak": ("1", "worst cross-axis ratio |a_h_center|/|a_v_edge| under e_v on the analysis grid"),
    "vd_ratio_peak_hz": ("Hz", "frequency of the worst cross-axis ratio under e_v"),
    **{
        f"mode{k + 1}_hz": ("Hz", f"natural frequency |lambda|/2pi of the {k + 1}. lowest oscillatory mode")
        for k in range(N_MODES)
    },
}

#: Default memory budget of one chunk [bytes].
CHUNK_BYTES = 2**27
#: Points evaluated together inside a chunk: small enough for the (P, n_omega, n_states) complex
#: arrays to stay in cache (measured fastest at 32-64 points with 1000 frequencies) [1].
MICRO_BATCH = 48
#: Points whose (n_omega, n_poles) arrays the modal sum handles at once: smaller than the micro
#: batch so its scratch arrays stay in cache (8-16 measured ~20 % faster than 48) [1].
FRF_BATCH = 12
#: Keys a study may not vary: they set the frequency grid every point shares, or are not numbers.
_FIXED_PREFIX = ("analysis.",)


# --------------------------------------------------------------------------------------------
# input parsing (all checks happen here, before any work starts)


@dataclass(frozen=True)
class Axis:
    """One swept parameter.

    Attributes
    ----------
    name : str
        Dotted case key.
    values : numpy.ndarray
        Values of the key, increasing, in its SI unit (``case.SCHEMA[name].unit``).

    """

    name: str
    values: np.ndarray

    @property
    def unit(self) -> str:
        """SI unit of the swept key."""
        return spec(self.name).unit


@dataclass(frozen=True)
class Distribution:
    """Manufacturing tolerance of one parameter.

    Attributes
    ----------
    name : str
        Dotted case key.
    kind : str
        ``normal`` (a = mean, b = standard deviation) or ``uniform`` (a = low, b = high).
    a, b : float
        Parameters in the key's SI unit.

    """

    name: str
    kind: str
    a: float
    b: float

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Draw n values [key unit].

        Parameters
        ----------
        rng : numpy.random.Generator
            Random generator.
        n : int
            Number of values.

        """
        if self.kind == "normal":
            return rng.normal(self.a, self.b, n)
        return rng.uniform(self.a, self.b, n)

    @property
    def spread(self) -> float:
        """Standard deviation of the distribution [key unit]."""
        return self.b if self.kind == "normal" else (self.b - self.a) / math.sqrt(12.0)


def spec(key: str) -> case_mod.Spec:
    """Unit and validity rule of a case key: a schema key or an effect parameter ``effects.<id>.<param>``.

    Parameters
    ----------
    key : str
        Dotted key.

    """
    if key in case_mod.SCHEMA:
        return case_mod.SCHEMA[key]
    parts = key.split(".")
    if len(parts) == 3 and parts[0] == "effects" and parts[1] in fx.LIBRARY and parts[2] in fx.LIBRARY[parts[1]].params:
        p = fx.LIBRARY[parts[1]].params[parts[2]]
        return case_mod.Spec(p.unit, p.doc, p.check, default=p.default)
    raise KeyError(key)


def _key(option: str, text: str) -> tuple[str, str]:
    if "=" not in text:
        raise InputError(f"{option} {text!r}: expected dotted.name=SPEC, e.g. {option} bearing.h0=30e-6:90e-6:61.")
    key, _, body = text.partition("=")
    key = key.strip()
    try:
        schema = spec(key)
    except KeyError:
        close = [k for k in case_mod.SCHEMA if k.split(".")[-1] == key.split(".")[-1]]
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise InputError(
            f"{option} {text!r}: unknown key {key!r}; expected a dotted name of the case schema (see `xtalk info --keys`) "
            f"or an effect parameter effects.<id>.<parameter> with <id> one of {sorted(fx.LIBRARY)}.{hint}"
        ) from None
    if schema.check in ("choice", "integer") or key.startswith(_FIXED_PREFIX):
        raise InputError(
            f"{option} {text!r}: {key} cannot be varied in a study; expected a numeric physical key "
            "(analysis.* keys set the frequency grid every point shares; use --set for them)."
        )
    return key, body.strip()


def _number(option: str, text: str, key: str, token: str) -> float:
    try:
        return float(case_mod.parse_set([f"{key}={token.strip()}"])[key])
    except InputError:
        unit = spec(key).unit
        raise InputError(
            f"{option} {text!r}: {token.strip()!r} is not a number; expected a number in [{unit}] "
            f"or with one of the units {sorted(u for u in case_mod.UNITS[unit] if u)}."
        ) from None


def parse_axis(text: str, option: str = "--param", force: bool = False) -> Axis:
    """Parse ``name=start:stop:n`` (n values, both ends included) or ``name=v1,v2,...``.

    Values are in the key's SI unit or carry one of its units (``bearing.h0=30um:90um:61``).
    Empty, reversed or non-numeric ranges, unknown keys and an ``n`` too large to evaluate
    (:func:`xtalk.analysis.budget.check_study`; ``force`` goes ahead) raise :class:`InputError`.

    Parameters
    ----------
    text : str
        The axis, e.g. ``bearing.h0=30um:90um:61``.
    option : str
        Option named in error messages.
    force : bool
        Go ahead with an axis larger than the size check allows (``--force-large``).

    """
    key, body = _key(option, text)
    if not body:
        raise InputError(f"{option} {text!r}: empty range; expected {key}=start:stop:n or {key}=v1,v2,...")
    if ":" in body:
        parts = body.split(":")
        if len(parts) != 3:
            raise InputError(f"{option} {text!r}: expected {key}=start:stop:n (three fields), got {len(parts)}.")
        start, stop = _number(option, text, key, parts[0]), _number(option, text, key, parts[1])
        if not re.fullmatch(r"\s*\d+\s*", parts[2]):
            raise InputError(f"{option} {text!r}: n = {parts[2]!r} is not a whole number; expected n >= 1.")
        n = int(parts[2])
        if n < 1:
            raise InputError(f"{option} {text!r}: empty range (n = {n}); expected n >= 1 values.")
        if stop < start:
            raise InputError(
                f"{option} {text!r}: reversed range (stop {stop:g} < start {start:g}); expected start <= stop."
            )
        if n > 1 and stop == start:
            raise InputError(f"{option} {text!r}: start equals stop with n = {n}; expected start < stop, or n = 1.")
        if n == 1 and stop != start:
            raise InputError(f"{option} {text!r}: n = 1 but start != stop; expected n >= 2 for a range.")
        budget.check_study(f"{option} {text!r}", n, 1, 0, force)  # before np.linspace allocates n values
        values = np.linspace(start, stop, n)
    else:
        tokens = body.split(",")
        if any(not t.strip() for t in tokens):
            raise InputError(f"{option} {text!r}: empty value in the list; expected {key}=v1,v2,...")
        values = np.array([_number(option, text, key, t) for t in tokens])
        if np.any(np.diff(values) <= 0):
            raise InputError(f"{option} {text!r}: list values must be strictly increasing (no repeats, not reversed).")
    return Axis(key, values)


def parse_distribution(text: str, option: str = "--vary") -> Distribution:
    """Parse ``name=normal:mean:std`` or ``name=uniform:low:high`` (SI or with units).

    Parameters
    ----------
    text : str
        The distribution, e.g. ``bearing.h0=normal:45um:3um``.
    option : str
        Option named in error messages.

    """
    key, body = _key(option, text)
    parts = body.split(":")
    if len(parts) != 3 or parts[0].strip() not in ("normal", "uniform"):
        raise InputError(
            f"{option} {text!r}: expected {key}=normal:MEAN:STD or {key}=uniform:LOW:HIGH (values in [{spec(key).unit}])."
        )
    kind = parts[0].strip()
    a, b = _number(option, text, key, parts[1]), _number(option, text, key, parts[2])
    if kind == "normal" and b <= 0:
        raise InputError(
            f"{option} {text!r}: standard deviation {b:g} is not positive; expected normal:MEAN:STD with STD > 0."
        )
    if kind == "uniform" and b <= a:
        raise InputError(
            f"{option} {text!r}: uniform width {b - a:g} is not positive (high <= low); expected uniform:LOW:HIGH with LOW < HIGH."
        )
    return Distribution(key, kind, a, b)


def _unique(option: str, names: Sequence[str]) -> None:
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if list(names).count(n) > 1})
        raise InputError(f"{option}: {dup} given more than once; expected each key once.")


def _check_values(base: Case, names: Sequence[str], values: np.ndarray, what: str) -> None:
    """Validate a study's values before any work: per-key ranges vectorised, relations at the extremes."""
    for j, key in enumerate(names):
        rule = spec(key)
        col = values[:, j]
        bad = ~np.isfinite(col)
        if rule.check == "positive":
            bad |= col <= 0
        elif rule.check == "nonnegative":
            bad |= col < 0
        if bad.any():
            expected = {"positive": "positive", "nonnegative": ">= 0"}.get(rule.check, "finite")
            raise InputError(
                f"{what}: {int(bad.sum())} of {col.size} values of {key} are not allowed "
                f"(e.g. {col[bad][0]:g}); expected {expected} values in [{rule.unit}]."
            )
    rows = {0, values.shape[0] - 1}
    for j in range(values.shape[1]):
        rows |= {int(np.argmin(values[:, j])), int(np.argmax(values[:, j]))}
    for r in sorted(rows):
        point = base.with_values(dict(zip(names, values[r].tolist(), strict=True)), source=what)
        validate.require_finite_model(
            point, where=f"{what} (at {', '.join(f'{n} = {v:g}' for n, v in zip(names, values[r], strict=True))})"
        )


# --------------------------------------------------------------------------------------------
# the batched kernel


def _single_blas_thread():
    """Limit BLAS to one thread (threadpoolctl, the standard switch).

    The stacked 12x12 products lose 50-100x to OpenBLAS threads spinning on a busy 2-core machine
    (measured). The controller, which scans the loaded libraries (about 1.5 ms), is made once.
    """
    return _threadpools().limit(limits=1, user_api="blas")


@functools.cache
def _threadpools():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _balance_scale(a: np.ndarray) -> np.ndarray:
    from scipy.linalg import matrix_balance

    _, (scale, _) = matrix_balance(a, permute=False, separate=True)
    return scale


@dataclass(frozen=True)
class _Modal:
    """Batched modal data of P models: poles, residues of selected channels, feed-through."""

    lam: np.ndarray  # (P, n) poles [rad/s]
    res: np.ndarray  # (P, n, m) residues of the m channels
    d: np.ndarray  # (P, m)
    ok: np.ndarray  # (P,) modal form well-conditioned


def _modal(lins: Sequence[Linear], channels: Sequence[tuple[str, str]], scale: np.ndarray | None = None) -> _Modal:
    shapes = {lin.A.shape for lin in lins}
    if len(shapes) != 1:
        raise ValueError(
            f"sweep: the points' models differ in size {sorted(shapes)}; sweep one model structure at a time"
        )
    a = np.stack([lin.A for lin in lins])
    lin0 = lins[0]
    outs = [lin0.output(o) for o, _ in channels]
    ins = [lin0.input(i) for _, i in channels]
    b = np.stack([lin.B for lin in lins])[:, :, ins]  # (P, n, m): the input of each channel
    c = np.stack([lin.C for lin in lins])[:, outs, :]  # (P, m, n): the output of each channel
    d = np.stack([lin.D for lin in lins])[:, outs, ins]  # (P, m)
    if scale is None:
        scale = _balance_scale(lin0.A)
    a_bal = a / scale[None, :, None] * scale[None, None, :]
    lam, v = np.linalg.eig(a_bal)
    vinv = np.linalg.inv(v)
    cond = np.linalg.norm(v, 1, axis=(1, 2)) * np.linalg.norm(vinv, 1, axis=(1, 2))
    cv = (c * scale[None, None, :]) @ v  # (P, m, n)
    wb = vinv @ (b / scale[None, :, None])  # (P, n, m)
    res = np.swapaxes(cv, 1, 2) * wb  # (P, n, m): residue of mode k in channel j
    return _Modal(lam, res, d, np.isfinite(cond) & (cond <= MODAL_COND_LIMIT))


class _Work:
    """Scratch arrays reused from one micro-batch to the next (per call, never shared).

    Fresh multi-megabyte arrays are mmap-ed and page-faulted in on every batch; on this VM that
    cost 3-4x the arithmetic (measured ~5400 faults per 48-point batch), so the hot path writes
    into buffers that live for a whole chunk.
    """

    def __init__(self) -> None:
        self.buffers: dict[str, np.ndarray] = {}

    def __call__(self, name: str, shape: tuple[int, ...], dtype: type = float) -> np.ndarray:
        arr = self.buffers.get(name)
        if arr is None or arr.shape != shape or arr.dtype != dtype:
            arr = self.buffers[name] = np.empty(shape, dtype)
        return arr


def _modal_frf(m: _Modal, omega: np.ndarray, ws: _Work | None = None) -> np.ndarray:
    """H[p, k, channel] at angular frequencies omega [rad/s] from the modal data.

    A real model's complex poles come in conjugate pairs with conjugate residues, so a pair is
    summed as one second-order term ``(a + j omega b) / (|lambda|^2 - omega^2 - 2 j omega Re lambda)``
    with ``a = -2 Re(r conj(lambda))``, ``b = 2 Re(r)``; a real pole as ``(a + j omega b) /
    (lambda^2 + omega^2)`` with ``a = -lambda r``, ``b = -r``. That is one reciprocal per pair, in
    real arithmetic, and one product for all channels (``[a | b]`` stacked). A batch whose points
    differ in their number of real poles uses the plain modal sum. With a workspace ``ws`` the
    result lives in its buffer (valid until the workspace's next use).
    """
    lam, res = m.lam, m.res
    up, real = lam.imag > 0, lam.imag == 0
    n_up, n_re = up.sum(axis=1), real.sum(axis=1)
    if lam.shape[0] == 0 or np.any(n_up != n_up[0]) or np.any(n_re != n_re[0]) or 2 * n_up[0] + n_re[0] != lam.shape[1]:
        return (1.0 / (1j * omega[None, :, None] - lam[:, None, :])) @ res + m.d[:, None, :]
    ws = ws or _Work()
    order = np.argsort(np.where(up, 0, np.where(real, 1, 2)), axis=1, kind="stable")
    nu, nt = int(n_up[0]), int(n_up[0] + n_re[0])  # the upper-half poles, then the real ones
    lam = np.take_along_axis(lam, order, axis=1)[:, :nt]
    res = np.take_along_axis(res, order[:, :, None], axis=1)[:, :nt]
    lu, ru, lr, rr = lam[:, :nu], res[:, :nu], lam[:, nu:].real, res[:, nu:].real
    (n_pts, nm), n_w = res.shape[::2], omega.size
    coef = np.empty((n_pts, nt, 2 * nm), complex)  # small: (P, nt, 2m)
    coef[:, :nu, :nm] = -2 * (ru * np.conj(lu)[:, :, None]).real
    coef[:, :nu, nm:] = 2 * ru.real
    coef[:, nu:, :nm] = -lr[:, :, None] * rr
    coef[:, nu:, nm:] = -rr
    w2 = (omega * omega)[None, :, None]
    h = ws("h", (n_pts, n_w, nm), complex)
    step = min(n_pts, FRF_BATCH)
    den = ws("den", (step, n_w, nt))  # real part of the denominator
    nim = ws("nim", (step, n_w, nt))  # minus its imaginary part (zero for real poles)
    inv = ws("inv", (step, n_w, nt))
    tmp = ws("tmp", (step, n_w, nt))
    g = ws("g", (step, n_w, nt), complex)
    x = ws("x", (step, n_w, 2 * nm), complex)
    for s in _chunks(n_pts, step):
        q = s.stop - s.start  # the last sub-batch may be shorter: views of the buffers
        d_, n_, i_, t_, g_, x_ = den[:q], nim[:q], inv[:q], tmp[:q], g[:q], x[:q]
        np.subtract((np.abs(lu[s]) ** 2)[:, None, :], w2, out=d_[:, :, :nu])
        np.add((lr[s] * lr[s])[:, None, :], w2, out=d_[:, :, nu:])
        np.multiply((2 * omega)[None, :, None], lu[s].real[:, None, :], out=n_[:, :, :nu])
        n_[:, :, nu:] = 0.0
        np.multiply(d_, d_, out=i_)
        np.multiply(n_, n_, out=t_)
        i_ += t_
        np.reciprocal(i_, out=i_)
        np.multiply(d_, i_, out=g_.real)
        np.multiply(n_, i_, out=g_.imag)
        np.matmul(g_, coef[s], out=x_)
        np.multiply(x_[:, :, nm:], (1j * omega)[None, :, None], out=h[s])
        h[s] += x_[:, :, :nm]
    h += m.d[:, None, :]
    return h


def frf_batch(
    lins: Sequence[Linear], omega: np.ndarray, channels: Sequence[tuple[str, str]], scale: np.ndarray | None = None
) -> np.ndarray:
    """FRF of many linear models on one grid, batched: H[point, k, channel].

    The models are processed in micro-batches of :data:`MICRO_BATCH`. Every model is balanced
    with one diagonal state scaling (``scale``; default that of the first model,
    ``scipy.linalg.matrix_balance``), so a point's result does not depend on which other points
    share its batch; a point whose scaled eigenvectors are still ill-conditioned falls back to
    the exact solve.

    Parameters
    ----------
    lins : sequence of Linear
        Models of the same structure (same states, inputs, outputs).
    omega : numpy.ndarray
        Angular frequencies [rad/s].
    channels : sequence of (output, input)
        Channels to evaluate, e.g. ``[("a_h_center", "e_h"), ("a_v_edge", "e_h")]``.
    scale : numpy.ndarray, optional
        Diagonal state scaling of the balancing [state units]; default from the first model.

    Returns
    -------
    numpy.ndarray
        Complex, shape (n_points, n_omega, n_channels) [output unit / input unit].

    """
    omega = np.asarray(omega, dtype=float)
    scale = _balance_scale(lins[0].A) if scale is None else scale
    h = np.empty((len(lins), omega.size, len(channels)), complex)
    ws = _Work()
    with _single_blas_thread():
        for s in _chunks(len(lins), MICRO_BATCH):
            m = _modal(lins[s], channels, scale)
            h[s] = _modal_frf(m, omega, ws)
            for p in np.flatnonzero(~m.ok) + s.start:  # near-defective: the exact solve, as frequency.frf does
                full = frf(lins[p], omega, method="solve")
                h[p] = np.stack([full[:, lins[p].output(o), lins[p].input(i)] for o, i in channels], axis=-1)
    return h


def frf_study(
    base: Case,
    names: Sequence[str],
    values: np.ndarray,
    channels: Sequence[tuple[str, str]],
    omega: np.ndarray | None = None,
) -> np.ndarray:
    """FRF of every point of a study: each built by ``with_values`` + ``assemble`` + ``linearize``.

    Points are built and evaluated micro-batch by micro-batch (:data:`MICRO_BATCH`) into one
    output array, balanced with :func:`study_scale`; memory beyond the output is one micro-batch.

    Parameters
    ----------
    base : Case
        Case every point starts from.
    names : sequence of str
        Dotted keys varied.
    values : numpy.ndarray
        Shape (n_points, len(names)) [SI].
    channels : sequence of (output, input)
        Channels to evaluate.
    omega : numpy.ndarray, optional
        Angular frequencies [rad/s]; default the case's analysis grid.

    Returns
    -------
    numpy.ndarray
        Complex, shape (n_points, n_omega, n_channels) [output unit / input unit].

    """
    omega = grid(base) if omega is None else np.asarray(omega, dtype=float)
    values = np.atleast_2d(np.asarray(values, dtype=float))
    scale = study_scale(base)
    h = np.empty((values.shape[0], omega.size, len(channels)), complex)
    ws = _Work()
    for s in _chunks(values.shape[0], MICRO_BATCH):
        lins, _ = build(base, names, values[s])
        with _single_blas_thread():
            m = _modal(lins, channels, scale)
            h[s] = _modal_frf(m, omega, ws)
        for p in np.flatnonzero(~m.ok):  # near-defective: the exact solve, as frequency.frf does
            full = frf(lins[p], omega, method="solve")
            h[s.start + p] = np.stack([full[:, lins[p].output(o), lins[p].input(i)] for o, i in channels], axis=-1)
    return h


def _golden(m: _Modal, omega: np.ndarray, mag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised copy of ``frequency._refine`` for every point and channel: (omega_peak, |H|_peak)."""

    def f(w: np.ndarray) -> np.ndarray:  # w (P, m) -> |H| (P, m), modal sum at one frequency per channel
        g = 1.0 / (1j * w[:, None, :] - m.lam[:, :, None])  # (P, n, m)
        return np.abs(np.sum(g * m.res, axis=1) + m.d)

    k = np.argmax(mag, axis=1)  # (P, m)
    kmax = omega.size - 1
    a, b = omega[np.maximum(k - 1, 0)], omega[np.minimum(k + 1, kmax)]
    gr = (np.sqrt(5) - 1) / 2
    c, d = b - gr * (b - a), a + gr * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(40):
        left = fc > fd
        # left: b, d, fd = d, c, fc ; c = b - g (b - a)   else: a, c, fc = c, d, fd ; d = a + g (b - a)
        a_new = np.where(left, a, c)
        b_new = np.where(left, d, b)
        c_new = np.where(left, b_new - gr * (b_new - a_new), d)
        d_new = np.where(left, c, a_new + gr * (b_new - a_new))
        fc_old, fd_old = fc, fd
        a, b, c, d = a_new, b_new, c_new, d_new
        probe = f(np.where(left, c, d))
        fc = np.where(left, probe, fd_old)
        fd = np.where(left, fc_old, probe)
    w = (a + b) / 2
    fw = f(w)
    grid_mag = np.take_along_axis(mag, k[:, None, :], axis=1)[:, 0, :]
    grid_w = omega[k]
    refined = (fw > grid_mag) | ((fw == grid_mag) & (w > grid_w))
    return np.where(refined, w, grid_w), np.where(refined, fw, grid_mag)


def _metrics(
    lins: Sequence[Linear], drives: np.ndarray, omega: np.ndarray, scale: np.ndarray, ws: _Work | None = None
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Every metric of :data:`METRICS` for a batch of models, plus |H| of the channels (P, K, 4).

    With a workspace ``ws`` the returned |H| lives in its buffer (valid until its next use).
    """
    ws = ws or _Work()
    chans = [(o, i) for _, o, i in CHANNELS]
    m = _modal(lins, chans, scale)
    h = _modal_frf(m, omega, ws)
    mag = np.abs(h, out=ws("mag", h.shape))
    w_pk, a_pk = _golden(m, omega, mag)
    out: dict[str, np.ndarray] = {}
    for j, (prefix, _, _) in enumerate(CHANNELS):
        out[f"{prefix}_peak_hz"] = w_pk[:, j] / (2 * np.pi)
        out[f"{prefix}_peak_mps2"] = a_pk[:, j] * drives
    f = omega / (2 * np.pi)
    tiny = np.finfo(float).tiny
    ratio = ws("ratio", mag.shape[:2])
    for name, cross, test in (("ratio_peak", 1, 0), ("vd_ratio_peak", 2, 3)):
        np.maximum(mag[:, :, test], tiny, out=ratio)
        np.divide(mag[:, :, cross], ratio, out=ratio)
        k = np.argmax(ratio, axis=1)
        out[name] = ratio[np.arange(ratio.shape[0]), k]
        out[f"{name}_hz"] = f[k]
    wn = np.where(m.lam.imag > 0, np.abs(m.lam), np.inf)
    wn = np.sort(wn, axis=1)[:, :N_MODES]
    wn = np.pad(wn, ((0, 0), (0, max(0, N_MODES - wn.shape[1]))), constant_values=np.inf)
    for k in range(N_MODES):
        out[f"mode{k + 1}_hz"] = np.where(np.isfinite(wn[:, k]), wn[:, k] / (2 * np.pi), np.nan)
    for p in np.flatnonzero(~m.ok):  # the single-case analysis for near-defective points
        _single_point(lins[p], float(drives[p]), omega, out, mag, p)
    return out, mag


def _single_point(lin: Linear, drive: float, omega: np.ndarray, out: dict, mag: np.ndarray, p: int) -> None:
    full = frf(lin, omega, method="solve")
    for j, (prefix, o, i) in enumerate(CHANNELS):
        mag[p, :, j] = np.abs(full[:, lin.output(o), lin.input(i)])
        pk = peaks(lin, omega, drive, i, (o,), response=full)[o]
        out[f"{prefix}_peak_hz"][p] = pk.freq_hz
        out[f"{prefix}_peak_mps2"][p] = pk.amplitude
    f = omega / (2 * np.pi)
    for name, cross, test in (("ratio_peak", 1, 0), ("vd_ratio_peak", 2, 3)):
        ratio = mag[p, :, cross] / np.maximum(mag[p, :, test], np.finfo(float).tiny)
        k = int(np.argmax(ratio))
        out[name][p], out[f"{name}_hz"][p] = ratio[k], f[k]


def study_scale(base: Case) -> np.ndarray:
    """The diagonal state scaling every point of a study is balanced with: that of its case [state units].

    Parameters
    ----------
    base : Case
        The case.

    """
    return _balance_scale(linearize(assemble(base)).A)


def build(base: Case, names: Sequence[str], values: np.ndarray) -> tuple[list[Linear], np.ndarray]:
    """Linear models and drive levels [V] of the points ``values`` (P x len(names), SI).

    Parameters
    ----------
    base : Case
        Case every point starts from.
    names : sequence of str
        Keys set per point.
    values : numpy.ndarray
        Shape (P, len(names)): the SI value of each key per point.

    """
    lins, drives = [], np.empty(values.shape[0])
    for p, row in enumerate(values.tolist()):
        c = base.with_values(dict(zip(names, row, strict=True)), source="sweep")
        lins.append(linearize(assemble(c)))
        drives[p] = c["drive.level"]
    return lins, drives


def evaluate(base: Case, names: Sequence[str], values: np.ndarray) -> dict[str, np.ndarray]:
    """Metrics of :data:`METRICS` at each point, in one batch (no chunking) [units of METRICS].

    Parameters
    ----------
    base : Case
        Case every point starts from.
    names : sequence of str
        Dotted keys varied.
    values : numpy.ndarray
        Shape (n_points, len(names)), SI values of the keys.

    """
    values = np.atleast_2d(np.asarray(values, dtype=float))
    lins, drives = build(base, names, values)
    with _single_blas_thread():
        return _metrics(lins, drives, grid(base), study_scale(base))[0]


# --------------------------------------------------------------------------------------------
# chunking and scheduling


def chunk_size(base: Case, budget: int = CHUNK_BYTES) -> int:
    """Points per chunk (the unit scheduled, saved and resumed) for a memory budget [1].

    A chunk is evaluated in micro-batches of :data:`MICRO_BATCH` points (cache-sized complex
    arrays); what a chunk holds is its metric table and, in a Monte Carlo run, its envelope
    histogram (3 curves x n_omega x 1000 bins of int32), so the budget sets the count.

    Parameters
    ----------
    base : Case
        The case (its analysis grid size).
    budget : int
        Memory budget of one chunk [bytes].

    """
    per_point = 8 * len(METRICS) + 8 * int(base["analysis.points"]) * 3 * len(CHANNELS)
    return int(min(4096, max(MICRO_BATCH, budget // per_point)))


def _state(base: Case) -> tuple:  # Case holds a MappingProxyType, which does not pickle
    return (base.name, base.title, base.chain, dict(base.values), base.overrides)


def _case(state: tuple) -> Case:
    name, title, chain, values, overrides = state
    return Case(name, title, chain, MappingProxyType(values), overrides)


@dataclass(frozen=True)
class _Histogram:
    """Fixed log10 bins around a nominal curve, per frequency (for streaming percentiles)."""

    center: np.ndarray  # (C, K) log10 of the nominal curves
    half_width: float = 2.0  # decades either side
    bins: int = 1000

    def index(self, curves: np.ndarray) -> tuple[np.ndarray, int]:
        """Flat bin index of every value of curves (P, C, K), and how many fell outside the range."""
        x = np.log10(np.maximum(curves, 1e-300)) - (self.center[None] - self.half_width)
        idx = np.floor(x / (2 * self.half_width) * self.bins).astype(np.int64)
        clipped = int(np.count_nonzero((idx < 0) | (idx >= self.bins)))
        idx = np.clip(idx, 0, self.bins - 1)
        ck = np.arange(self.center.size).reshape(self.center.shape)
        return (ck[None] * self.bins + idx).ravel(), clipped

    def counts(self, index: np.ndarray) -> np.ndarray:
        """Bin counts (C, K, bins) of flat bin indices."""
        return np.bincount(index, minlength=self.center.size * self.bins).reshape(*self.center.shape, self.bins)

    def percentiles(self, counts: np.ndarray, q: Sequence[float]) -> np.ndarray:
        """Percentiles q [%] per curve and frequency from bin counts, linear within a bin: (len(q), C, K)."""
        cum = np.cumsum(counts, axis=-1)
        total = cum[..., -1:]
        width = 2 * self.half_width / self.bins
        out = []
        for qq in q:
            target = qq / 100 * total
            k = np.argmax(cum >= target, axis=-1)[..., None]
            below = np.where(k > 0, np.take_along_axis(cum, np.maximum(k - 1, 0), axis=-1), 0)
            inbin = np.take_along_axis(counts, k, axis=-1)
            frac = np.where(inbin > 0, (target - below) / np.maximum(inbin, 1), 0.5)
            log = self.center - self.half_width + (k[..., 0] + frac[..., 0]) * width
            out.append(10.0**log)
        return np.array(out)


def _curves(mag: np.ndarray) -> np.ndarray:
    """Envelope curves per point: |a_h_center/e_h|, |a_v_edge/e_h|, cross-axis ratio under e_h: (P, 3, K)."""
    ratio = mag[:, :, 1] / np.maximum(mag[:, :, 0], np.finfo(float).tiny)
    return np.stack([mag[:, :, 0], mag[:, :, 1], ratio], axis=1)


def _task(payload: tuple) -> dict[str, Any]:
    """Evaluate one chunk (module-level so Dask workers can unpickle it)."""
    state, names, values, hist, scale = payload
    base = _case(state)
    omega = grid(base)
    parts, index = [], []
    clipped = 0
    ws = _Work()
    for s in _chunks(values.shape[0], MICRO_BATCH):
        lins, drives = build(base, names, values[s])
        with _single_blas_thread():
            metrics, mag = _metrics(lins, drives, omega, scale, ws)
        parts.append(metrics)
        if hist is not None:
            i, k = hist.index(_curves(mag))
            index.append(i)
            clipped += k
    out: dict[str, Any] = {"metrics": {k: np.concatenate([p[k] for p in parts]) for k in METRICS}}
    if hist is not None:
        out["counts"], out["clipped"] = hist.counts(np.concatenate(index)).astype(np.int32), clipped
    return out


def check_scheduler(scheduler: Any) -> None:
    """Raise InputError unless ``scheduler`` is None, ``"local"``, a Dask address or a ``distributed.Client``.

    Also when Dask itself is missing: it is the optional dependency ``xtalk[cluster]``.

    Parameters
    ----------
    scheduler : None, str or distributed.Client
        The scheduler, as for :func:`run_sweep`.

    """
    if scheduler is None:
        return
    try:
        import distributed  # noqa: F401  (only to see that the optional dependency is there)
    except ImportError:
        raise InputError(
            f"--scheduler {scheduler}: running on a Dask cluster needs the optional dependency Dask "
            "(`pip install 'xtalk[cluster]'`); without --scheduler the study runs in this process."
        ) from None
    if scheduler == "local" or not isinstance(scheduler, str):
        return
    if not re.match(r"^(tcp|tls|inproc|ucx)://\S+$", scheduler):
        raise InputError(
            f"--scheduler {scheduler!r}: expected the address of a Dask scheduler, e.g. tcp://host:8786, or 'local'."
        )


def _client(scheduler: Any) -> tuple[Any, Callable[[], None]]:
    """A distributed.Client for ``scheduler`` and a function that releases what was started here."""
    import distributed

    if isinstance(scheduler, distributed.Client):
        return scheduler, lambda: None
    text = str(scheduler)
    if text == "local":
        cluster = distributed.LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1, dashboard_address=None)
        client = distributed.Client(cluster)

        def close() -> None:
            client.close()
            cluster.close()

        return client, close
    if not re.match(r"^(tcp|tls|inproc|ucx)://\S+$", text):
        raise InputError(
            f"--scheduler {text!r}: expected the address of a Dask scheduler, e.g. tcp://host:8786, or 'local'."
        )
    try:
        client = distributed.Client(text, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise InputError(
            f"--scheduler {text}: could not connect to a Dask scheduler ({exc}); expected a running scheduler."
        ) from None
    return client, client.close


def _run(
    payloads: list[tuple],
    sizes: list[int],
    scheduler: Any,
    progress: Callable[[int, int], None] | None,
    take: Callable[[int, dict], None],
    skip: Iterable[int] = (),
) -> None:
    """Evaluate every chunk not in ``skip`` (in this process or on Dask) and hand each to ``take``."""
    skip = set(skip)
    total = sum(sizes)
    finished = sum(sizes[i] for i in skip)
    if progress:
        progress(finished, total)
    todo = [i for i in range(len(payloads)) if i not in skip]

    def record(i: int, out: dict) -> None:
        nonlocal finished
        take(i, out)
        finished += sizes[i]
        if progress:
            progress(finished, total)

    if scheduler is None:
        for i in todo:
            record(i, _task(payloads[i]))
    elif todo:
        import distributed

        client, close = _client(scheduler)
        futures: list = []
        try:
            futures = client.map(_task, [payloads[i] for i in todo], pure=False)
            index = {f.key: i for f, i in zip(futures, todo, strict=True)}
            for fut, out in distributed.as_completed(futures, with_results=True):
                record(index[fut.key], out)
        finally:  # on an interruption, stop what is still queued on the cluster
            for fut in futures:
                fut.cancel()
            close()


def _chunks(n: int, size: int) -> list[slice]:
    return [slice(s, min(s + size, n)) for s in range(0, n, size)]


# --------------------------------------------------------------------------------------------
# grid sweeps


@dataclass(frozen=True)
class SweepResult:
    """A parameter map: every metric at every grid point.

    Attributes
    ----------
    case : str
        Name of the case swept.
    axes : tuple of Axis
        Swept keys and their values, SI (first axis varies slowest).
    points : numpy.ndarray
        Shape (n_points, n_axes): the SI values of each point, in C order of the grid.
    metrics : Mapping[str, numpy.ndarray]
        Metric name (see :data:`METRICS`, which gives each unit) -> values, shape (n_points,).
    omega : numpy.ndarray
        Analysis grid every point was evaluated on [rad/s].

    """

    case: str
    axes: tuple[Axis, ...]
    points: np.ndarray
    metrics: Mapping[str, np.ndarray] = field(repr=False)
    omega: np.ndarray = field(repr=False)

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape, one entry per axis."""
        return tuple(a.values.size for a in self.axes)

    @property
    def names(self) -> tuple[str, ...]:
        """Swept keys."""
        return tuple(a.name for a in self.axes)

    def map(self, metric: str) -> np.ndarray:
        """A metric on the grid, shape :attr:`shape` [unit of METRICS[metric]].

        Parameters
        ----------
        metric : str
            Metric name (a key of :data:`METRICS`).

        """
        return np.asarray(self.metrics[metric]).reshape(self.shape)

    def table(self):  # -> pandas.DataFrame
        """The table: one row per point, key columns (SI) then metric columns.

        Metric columns carry their unit in the name (``v_peak_mps2``, ``h_peak_hz``,
        ``ratio_peak`` is dimensionless); key columns are the dotted keys in their SI unit.
        ``df.attrs["units"]`` gives the unit of every column.
        """
        import pandas as pd

        frame = pd.DataFrame(self.points, columns=list(self.names))
        for name, values in self.metrics.items():
            frame[name] = values
        frame.attrs["units"] = {**{n: spec(n).unit for n in self.names}, **{m: METRICS[m][0] for m in self.metrics}}
        return frame


def _many(items: Any, kind: type) -> Sequence:
    """One item (an ``Axis``, a ``Distribution`` or its text) where a sequence is expected."""
    return [items] if isinstance(items, (kind, str)) else items


def grid_points(axes: Sequence[Axis]) -> np.ndarray:
    """Cartesian product of the axes' values, first axis slowest: (n_points, n_axes) [SI].

    Parameters
    ----------
    axes : sequence of Axis
        The axes.

    """
    mesh = np.meshgrid(*[a.values for a in axes], indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def prepare_sweep(base: Case, axes: Sequence[Axis]) -> np.ndarray:
    """Check a sweep's axes against the case and return its points; raises InputError before any work.

    Parameters
    ----------
    base : Case
        The case.
    axes : sequence of Axis
        Swept keys.

    """
    if not 1 <= len(axes) <= 3:
        raise InputError(f"--param: {len(axes)} axes given; expected one to three --param options.")
    _unique("--param", [a.name for a in axes])
    points = grid_points(axes)
    _check_values(base, [a.name for a in axes], points, "--param")
    return points


def run_sweep(
    base: Case,
    axes: Sequence[Axis],
    *,
    chunk: int | None = None,
    scheduler: Any = None,
    progress: Callable[[int, int], None] | None = None,
    on_chunk: Callable[[int, dict], None] | None = None,
    done: Mapping[int, dict] | None = None,
) -> SweepResult:
    """Evaluate a one- to three-axis grid of variants of a case, chunk by chunk.

    Parameters
    ----------
    base : Case
        Case every point starts from.
    axes : Axis, str or sequence of them
        Swept keys (:func:`parse_axis`, or its text such as ``"bearing.h0=30um:90um:31"``).
    chunk : int, optional
        Points per chunk; default :func:`chunk_size`.
    scheduler : None, str or distributed.Client
        None: in this process. ``"local"``: a Dask LocalCluster on this machine. ``tcp://host:port``
        or a ``distributed.Client``: that Dask cluster.
    progress : callable(done_points, total_points), optional
        Called after each finished chunk.
    on_chunk : callable(index, chunk_result), optional
        Called with each newly computed chunk (``{"metrics": {name: array}}``; Monte Carlo chunks
        also hold ``counts``, their envelope histogram, and ``clipped``), e.g. to save it.
    done : mapping index -> chunk_result, optional
        Chunks already computed (with the same chunk size), reused instead of recomputed.

    """
    axes = tuple(parse_axis(a, "axes") if isinstance(a, str) else a for a in _many(axes, Axis))
    points = prepare_sweep(base, axes)
    names = tuple(a.name for a in axes)
    size = chunk or chunk_size(base)
    slices = _chunks(points.shape[0], size)
    state = _state(base)
    scale = study_scale(base)
    payloads = [(state, names, points[s], None, scale) for s in slices]
    metrics = {k: np.empty(points.shape[0]) for k in METRICS}

    def keep(i: int, out: dict) -> None:  # into the result's arrays; the chunk itself is dropped
        for k in METRICS:
            metrics[k][slices[i]] = out["metrics"][k]

    def fresh(i: int, out: dict) -> None:
        if on_chunk:
            on_chunk(i, out)
        keep(i, out)

    for i, out in (done or {}).items():
        keep(i, out)
    _run(payloads, [s.stop - s.start for s in slices], scheduler, progress, fresh, skip=done or {})
    return SweepResult(base.name, axes, points, MappingProxyType(metrics), grid(base))


@dataclass(frozen=True)
class Design:
    """The value of one swept key that minimises an objective, per setting of the other axes.

    Attributes
    ----------
    along : str
        Key optimised.
    objective : str
        Metric minimised (see :data:`METRICS`).
    others : tuple of str
        The other swept keys.
    other_points : numpy.ndarray
        Shape (n_rows, len(others)): their values [SI].
    best : numpy.ndarray
        Grid value of ``along`` minimising the objective for each row [unit of ``along``].
    best_objective : numpy.ndarray
        The objective there [unit of the metric].
    nominal : dict
        At the case's own values of the other keys: the refined optimum ``value`` [unit of
        ``along``], the ``objective`` there, the case's own value ``case_value`` and
        ``case_objective``, and the ``reduction`` factor case_objective / objective [1].

    """

    along: str
    objective: str
    others: tuple[str, ...]
    other_points: np.ndarray
    best: np.ndarray
    best_objective: np.ndarray
    nominal: dict


def design(base: Case, result: SweepResult, along: str, objective: str = "v_peak_mps2") -> Design:
    """Answer the design question: which value of ``along`` minimises ``objective``, and by how much.

    The grid minimum of each row is taken from the map; at the case's own values of the other
    keys the optimum is refined by a bounded scalar minimisation between the grid neighbours of
    the row's minimum (scipy's ``minimize_scalar``, each step one batched evaluation).

    Parameters
    ----------
    base : Case
        The case swept.
    result : SweepResult
        The sweep.
    along : str
        Swept key to optimise.
    objective : str
        Metric to minimise (a key of :data:`METRICS`).

    """
    from scipy.optimize import minimize_scalar

    if along not in result.names:
        raise InputError(f"--design {along!r}: not a swept key; expected one of {list(result.names)}.")
    if objective not in METRICS:
        raise InputError(f"--objective {objective!r}: unknown metric; expected one of {list(METRICS)}.")
    j = result.names.index(along)
    values = result.axes[j].values
    cube = np.moveaxis(result.map(objective), j, -1)
    others = tuple(n for n in result.names if n != along)
    other_axes = [a for a in result.axes if a.name != along]
    rows = cube.reshape(-1, values.size)
    k = np.nanargmin(rows, axis=1)
    best, best_obj = values[k], rows[np.arange(rows.shape[0]), k]
    other_points = grid_points(other_axes) if other_axes else np.zeros((1, 0))
    fixed = {n: base[n] for n in others}

    def objective_at(x: float) -> float:
        point = np.array([[x if n == along else fixed[n] for n in result.names]])
        return float(evaluate(base, result.names, point)[objective][0])

    line = np.linspace(values[0], values[-1], 4 * values.size - 3) if values.size > 1 else values
    pts = np.array([[fixed[n] if n != along else x for n in result.names] for x in line])
    line_obj = evaluate(base, result.names, pts)[objective]
    i = int(np.nanargmin(line_obj))
    value, obj = float(line[i]), float(line_obj[i])
    if line.size > 2:
        lo, hi = line[max(i - 1, 0)], line[min(i + 1, line.size - 1)]
        span = max(abs(hi - lo), 1e-30)
        fit = minimize_scalar(objective_at, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6 * span})
        if fit.fun < obj:
            value, obj = float(fit.x), float(fit.fun)
    case_obj = objective_at(base[along])
    nominal = {
        "value": value,
        "objective": obj,
        "case_value": float(base[along]),
        "case_objective": case_obj,
        "reduction": case_obj / obj if obj > 0 else math.inf,
        "at": dict(fixed),
    }
    return Design(along, objective, others, other_points, best, best_obj, nominal)


#: The paper's three cases (Table 1).
PAPER_CASES = ("basic", "afl", "oft")


def paper_marks(base: Case, names: Sequence[str], cases_dir=None) -> dict[str, tuple[float, ...]]:
    """Where the paper's cases sit on a map of ``names``, when they differ from ``base`` only along it.

    ``geometry.force_line_shift`` is folded into ``geometry.force_height`` when that key is swept
    (the side bearing sits at their sum), so AFL is the basic case 5 mm higher on that axis.
    Returns case name -> coordinates [SI].

    Parameters
    ----------
    base : Case
        The case swept.
    names : sequence of str
        Swept keys.
    cases_dir : Path, optional
        Folder of the case files; default the project's ``cases/``.

    """
    marks = {}
    for name in PAPER_CASES:
        try:
            other = case_mod.load(name, cases_dir)
        except InputError:
            continue
        coords = {n: other[n] for n in names}
        fold = "geometry.force_height" in names
        if fold:
            coords["geometry.force_height"] += other["geometry.force_line_shift"] - base["geometry.force_line_shift"]
        differs = [
            k
            for k in set(other.values) | set(base.values)
            if (other.values[k].si if k in other.values else None) != (base.values[k].si if k in base.values else None)
            and k not in names
            and not k.startswith(_FIXED_PREFIX)  # the analysis band does not move a case on the map
            and not (fold and k == "geometry.force_line_shift")
        ]
        if not differs:
            marks[name] = tuple(coords[n] for n in names)
    return marks


# --------------------------------------------------------------------------------------------
# Monte Carlo


#: Envelope curves of a Monte Carlo run: name -> unit.
CURVES = {"a_h_center/e_h": "(m/s^2)/V", "a_v_edge/e_h": "(m/s^2)/V", "ratio": "1"}
#: Metrics whose sensitivity indices are computed.
SENSITIVITY_METRICS = ("v_peak_mps2", "v_peak_hz", "ratio_peak", "h_peak_mps2")
#: At most this many samples (the first ones) enter the sensitivity estimate [1].
SENSITIVITY_SAMPLES = 200_000


@dataclass(frozen=True)
class MonteCarloResult:
    """Spread of the metrics under parameter tolerances, with variance-based sensitivity.

    Attributes
    ----------
    case : str
        Name of the case.
    distributions : tuple of Distribution
        The varied keys and their tolerances.
    seed : int
        Seed of ``numpy.random.default_rng`` that drew the samples.
    samples : numpy.ndarray
        Shape (n_samples, n_keys): the drawn values [SI].
    metrics : Mapping[str, numpy.ndarray]
        Metric (see :data:`METRICS` for units) -> value per sample.
    nominal : Mapping[str, float]
        Metrics of the case itself.
    omega : numpy.ndarray
        Analysis grid [rad/s].
    percentiles : tuple of float
        Percentile levels of the envelope [%].
    envelope : Mapping[str, numpy.ndarray]
        Curve (see :data:`CURVES` for units) -> shape (len(percentiles), n_omega), from
        per-frequency log-spaced histograms (bin width :attr:`bin_decades`, so each percentile is
        within one bin width of the exact sample percentile).
    nominal_curves : Mapping[str, numpy.ndarray]
        The same curves of the case itself.
    bin_decades : float
        Width of one envelope histogram bin [decades of magnitude].
    clipped : float
        Share of curve values outside the histogram range (nominal ± 2 decades), counted in the
        edge bins [1].
    sensitivity : Mapping[str, Mapping[str, tuple[float, float]]]
        Metric -> key -> (first-order Sobol index S1, its 95 % half-width) by RBD-FAST/EASI on
        the Monte Carlo sample (SALib ``rbd_fast``) [1].

    """

    case: str
    distributions: tuple[Distribution, ...]
    seed: int
    samples: np.ndarray = field(repr=False)
    metrics: Mapping[str, np.ndarray] = field(repr=False)
    nominal: Mapping[str, float]
    omega: np.ndarray = field(repr=False)
    percentiles: tuple[float, ...]
    envelope: Mapping[str, np.ndarray] = field(repr=False)
    nominal_curves: Mapping[str, np.ndarray] = field(repr=False)
    bin_decades: float
    clipped: float
    sensitivity: Mapping[str, Mapping[str, tuple[float, float]]]

    @property
    def names(self) -> tuple[str, ...]:
        """Varied keys."""
        return tuple(d.name for d in self.distributions)

    def table(self):  # -> pandas.DataFrame
        """One row per sample: varied keys (SI) then metrics.

        Metric columns carry their unit in the name (``v_peak_mps2``, ``h_peak_hz``,
        ``ratio_peak`` is dimensionless); key columns are the dotted keys in their SI unit.
        ``df.attrs["units"]`` gives the unit of every column.
        """
        import pandas as pd

        frame = pd.DataFrame(self.samples, columns=list(self.names))
        for name, values in self.metrics.items():
            frame[name] = values
        frame.attrs["units"] = {**{n: spec(n).unit for n in self.names}, **{m: METRICS[m][0] for m in self.metrics}}
        return frame


def draw(base: Case, dists: Sequence[Distribution], n: int, seed: int) -> np.ndarray:
    """The Monte Carlo sample (n, n_keys) [SI], checked against the schema before any work.

    Parameters
    ----------
    base : Case
        The case.
    dists : sequence of Distribution
        Toleranced keys.
    n : int
        Number of samples.
    seed : int
        Seed of ``numpy.random.default_rng``.

    """
    if not dists:
        raise InputError("--vary: no distribution given; expected at least one --vary dotted.name=normal:MEAN:STD.")
    _unique("--vary", [d.name for d in dists])
    if n < 1:
        raise InputError(f"--samples {n}: expected a positive number of samples.")
    rng = np.random.default_rng(seed)
    x = np.stack([d.sample(rng, n) for d in dists], axis=1)
    _check_values(base, [d.name for d in dists], x, f"--vary (seed {seed})")
    return x


def sensitivity(
    dists: Sequence[Distribution], x: np.ndarray, metrics: Mapping[str, np.ndarray], seed: int
) -> dict[str, dict[str, tuple[float, float]]]:
    """First-order variance-based indices of each metric from a given sample (SALib RBD-FAST / EASI).

    RBD-FAST works on any random sample (SALib: "compatible with all samplers"), so the Monte
    Carlo draw itself is used, capped at :data:`SENSITIVITY_SAMPLES` samples. Fewer than 50
    samples (too few for M = 10 harmonics) or a constant metric give no index.

    Parameters
    ----------
    dists : sequence of Distribution
        Toleranced keys.
    x : numpy.ndarray
        The sample, shape (n, n_keys) [SI].
    metrics : mapping of str to numpy.ndarray
        Metric name -> values per sample.
    seed : int
        Seed of the index estimator.

    """
    from SALib.analyze import rbd_fast

    n = min(x.shape[0], SENSITIVITY_SAMPLES)
    problem = {
        "num_vars": len(dists),
        "names": [d.name for d in dists],
        "bounds": [[d.a, d.b] for d in dists],
    }
    out: dict[str, dict[str, tuple[float, float]]] = {}
    if n < 50:  # too few samples for a spectrum with M = 10 harmonics
        return out
    for metric in SENSITIVITY_METRICS:
        y = np.asarray(metrics[metric][:n], dtype=float)
        if not np.all(np.isfinite(y)) or np.std(y) == 0:
            continue
        si = rbd_fast.analyze(problem, x[:n], y, M=10, num_resamples=30, seed=seed)
        out[metric] = {
            name: (float(s), float(c)) for name, s, c in zip(problem["names"], si["S1"], si["S1_conf"], strict=True)
        }
    return out


def run_montecarlo(
    base: Case,
    dists: Sequence[Distribution],
    samples: int,
    seed: int = 0,
    *,
    percentiles: Sequence[float] = (5.0, 50.0, 95.0),
    chunk: int | None = None,
    scheduler: Any = None,
    progress: Callable[[int, int], None] | None = None,
    on_chunk: Callable[[int, dict], None] | None = None,
    done: Mapping[int, dict] | None = None,
) -> MonteCarloResult:
    """Monte Carlo of a case under tolerances: metric distributions, percentile bands, sensitivity.

    Memory stays bounded by the chunk (FRFs of one chunk at a time; envelopes as fixed-size
    histograms) plus 8 bytes per sample and per metric or key for the per-sample table.
    Parameters as in :func:`run_sweep`; ``samples`` draws from ``numpy.random.default_rng(seed)``.

    Parameters
    ----------
    base : Case
        Case every sample starts from.
    dists : Distribution, str or sequence of them
        Toleranced keys (:func:`parse_distribution`, or its text such as
        ``"bearing.h0=normal:45um:3um"``).
    samples : int
        Number of samples.
    seed : int
        Seed of ``numpy.random.default_rng``.
    percentiles : sequence of float
        Percentiles of the envelope bands [%].
    chunk, scheduler, progress, on_chunk, done : optional
        As in :func:`run_sweep`.

    """
    dists = tuple(parse_distribution(d, "dists") if isinstance(d, str) else d for d in _many(dists, Distribution))
    x = draw(base, dists, samples, seed)
    names = tuple(d.name for d in dists)
    omega = grid(base)
    lins, drives = build(base, (), np.zeros((1, 0)))
    scale = _balance_scale(lins[0].A)
    with _single_blas_thread():
        nominal, mag0 = _metrics(lins, drives, omega, scale)
    curves0 = _curves(mag0)[0]
    hist = _Histogram(np.log10(np.maximum(curves0, 1e-300)))
    size = chunk or chunk_size(base)
    slices = _chunks(samples, size)
    state = _state(base)
    payloads = [(state, names, x[s], hist, scale) for s in slices]
    counts = np.zeros((*hist.center.shape, hist.bins), dtype=np.int64)
    clipped = 0

    metrics = {k: np.empty(samples) for k in METRICS}

    # fold each chunk in as it arrives (histogram summed, metrics into the result's arrays), so
    # only one chunk is held at a time
    def fold(i: int, out: dict) -> None:
        nonlocal counts, clipped
        if "counts" not in out:
            raise ValueError(f"run_montecarlo: chunk {i} lacks its histogram counts")
        counts += out["counts"]
        clipped += out["clipped"]
        for k in METRICS:
            metrics[k][slices[i]] = out["metrics"][k]

    def fresh(i: int, out: dict) -> None:
        if on_chunk:
            on_chunk(i, out)
        fold(i, out)

    for i, out in (done or {}).items():
        fold(i, out)
    _run(payloads, [s.stop - s.start for s in slices], scheduler, progress, fresh, skip=done or {})
    pct = tuple(float(q) for q in percentiles)
    bands = hist.percentiles(counts, pct)
    return MonteCarloResult(
        case=base.name,
        distributions=dists,
        seed=seed,
        samples=x,
        metrics=MappingProxyType(metrics),
        nominal=MappingProxyType({k: float(v[0]) for k, v in nominal.items()}),
        omega=omega,
        percentiles=pct,
        envelope=MappingProxyType({name: bands[:, c] for c, name in enumerate(CURVES)}),
        nominal_curves=MappingProxyType({name: curves0[c] for c, name in enumerate(CURVES)}),
        bin_decades=2 * hist.half_width / hist.bins,
        clipped=clipped / max(1, counts.sum()),
        sensitivity=MappingProxyType(sensitivity(dists, x, metrics, seed)),
    )
