"""Figures drawn from computed results. Nothing here computes physics; it only draws.

Every figure function takes an optional ``ax`` (one ``Axes``, or an array of them for a figure
of several panels, in the shape the function documents) and returns the figure it drew on.
Importing this module does not touch the matplotlib backend: in Jupyter the figures show inline;
the ``xtalk`` command selects the non-interactive Agg backend itself (:func:`xtalk.cli.main`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..analysis.checkresult import Check, TimeHistory
from ..analysis.frequency import ZERO_REASON, CrossTalk, Peak, structural_zeros
from ..analysis.modes import Mode
from ..machine.model import Linear, Plant

__all__ = [
    "LABELS",
    "bode_figure",
    "check_envelope_figure",
    "check_error_figure",
    "check_time_figure",
    "crosstalk_figure",
    "design_figure",
    "diagnosis_figure",
    "mode_shape_figure",
    "modes_figure",
    "montecarlo_figure",
    "paper_figure",
    "save",
    "shape_axes",
    "sweep_figure",
]

LABELS = {"a_h_center": "horizontal, table centre", "a_v_edge": "vertical, table edge"}


def _panels(ax: Any, rows: int, cols: int, **subplots: Any) -> tuple[Figure, np.ndarray, bool]:
    """A new figure of rows x cols axes, or the caller's axes checked for that count.

    Returns the figure, the axes as a (rows, cols) array, and whether the figure is new (only a
    new figure gets a suptitle and a tight layout: a caller's figure is theirs to arrange).
    """
    if ax is None:
        fig, axes = plt.subplots(rows, cols, squeeze=False, **subplots)
        return fig, axes, True
    axes = np.empty(1, dtype=object)
    axes[0] = ax
    if not hasattr(ax, "plot"):
        axes = np.array(list(np.ravel(np.asarray(ax, dtype=object))), dtype=object)
    if axes.size != rows * cols:
        raise ValueError(f"ax: expected {rows * cols} matplotlib Axes ({rows} x {cols}), got {axes.size}.")
    return axes[0].figure, axes.reshape(rows, cols), False


def _finish(fig: Figure, new: bool, title: str | None = None, **suptitle: Any) -> Figure:
    if new:
        if title is not None:
            fig.suptitle(title, **suptitle)
        fig.tight_layout()
    return fig


def save(fig: Figure, path: Path) -> Path:
    """Save a figure atomically (temporary file, then rename) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : Path
        Target file; its folder is created.

    Returns
    -------
    Path
        ``path``.

    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path


def bode_figure(
    lin: Linear,
    omega: np.ndarray,
    response: np.ndarray,
    title: str,
    outputs: tuple[str, ...] = ("a_h_center", "a_v_edge"),
    ax: Any = None,
) -> Figure:
    """Bode magnitude and phase of each acceleration output for both drive inputs.

    Parameters
    ----------
    lin : Linear
        The linear model (signal names).
    omega : numpy.ndarray
        Angular frequencies [rad/s].
    response : numpy.ndarray
        FRF on ``omega``, shape (n_omega, n_outputs, n_inputs) (:func:`xtalk.analysis.frequency.frf`).
    title : str
        Figure title.
    outputs : tuple of str
        Outputs to draw.
    ax : array of matplotlib Axes, optional
        2 * len(outputs) x n_inputs axes (magnitude and phase rows per output); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    Notes
    -----
    A structurally zero channel (:func:`xtalk.analysis.frequency.structural_zeros`) is not drawn (its
    "curve" would be rounding noise near -250 dB); its panels say so instead.

    """
    f = omega / (2 * np.pi)
    zero = structural_zeros(lin, response)
    fig, axes, new = _panels(
        ax, 2 * len(outputs), len(lin.inputs), sharex=True, figsize=(10, 2.6 * len(outputs) * 2 / 1.5)
    )
    for j, inp in enumerate(lin.inputs):
        for i, out in enumerate(outputs):
            h = response[:, lin.output(out), lin.input(inp)]
            mag, ph = axes[2 * i, j], axes[2 * i + 1, j]
            if zero[lin.output(out), lin.input(inp)]:
                for ax in (mag, ph):
                    _zero_note(ax)
            else:
                mag.semilogx(f, 20 * np.log10(np.maximum(np.abs(h), 1e-300)))
                ph.semilogx(f, np.degrees(np.unwrap(np.angle(h))))
            mag.set_xscale("log")
            mag.set_ylabel("|G| [dB re (m/s²)/V]")
            ph.set_ylabel("phase [deg]")
            mag.set_title(f"G['{out}', '{inp}']", fontsize=9)
            for ax in (mag, ph):
                ax.grid(True, which="both", alpha=0.3)
        axes[-1, j].set_xlabel("frequency [Hz]")
    return _finish(fig, new, f"Bode plot — {title}")


def _zero_note(ax) -> None:
    """Mark an axis whose channel is structurally zero: a note instead of a curve of rounding noise."""
    ax.text(0.5, 0.5, ZERO_REASON, transform=ax.transAxes, ha="center", va="center", fontsize=9, color="0.35")
    ax.set_yticks([])


def paper_figure(
    omega: np.ndarray,
    amplitudes: dict[str, np.ndarray],
    peaks: dict[str, Peak],
    title: str,
    drive: float,
    measured: dict[str, tuple[float, float]] | None = None,
    ax: Any = None,
) -> Figure:
    """Acceleration amplitude at the drive level vs frequency, like the paper's Fig. 10/12/14.

    Parameters
    ----------
    omega : numpy.ndarray
        Angular frequencies [rad/s].
    amplitudes : dict
        Output name -> acceleration amplitude at the drive level on ``omega`` [m/s^2].
    peaks : dict
        Output name -> :class:`xtalk.analysis.frequency.Peak`.
    title : str
        Figure title.
    drive : float
        Drive amplitude e_d [V].
    measured : dict, optional
        Output name -> measured (peak frequency [Hz], peak amplitude [m/s^2]).
    ax : matplotlib Axes, optional
        Axes to draw on; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    f = omega / (2 * np.pi)
    fig, axes, new = _panels(ax, 1, 1, figsize=(8, 4.5))
    ax = axes[0, 0]
    zero = [name for name in amplitudes if peaks[name].zero_by_symmetry]
    for name, amp in amplitudes.items():
        if name in zero:
            continue
        (line,) = ax.plot(f, amp, label=f"{LABELS.get(name, name)} (xtalk)")
        p = peaks[name]
        ax.plot(p.freq_hz, p.amplitude, "o", color=line.get_color())
        ax.annotate(
            f"{p.freq_hz:.1f} Hz, {p.amplitude:.2f} m/s²",
            (p.freq_hz, p.amplitude),
            textcoords="offset points",
            xytext=(6, 6),
            fontsize=8,
        )
        if measured and name in measured:
            fm, am = measured[name]
            ax.plot(fm, am, "^", color=line.get_color(), mfc="none", ms=9, label=f"{LABELS.get(name, name)} (paper)")
    for k, name in enumerate(zero):
        ax.text(
            0.02,
            0.95 - 0.07 * k,
            f"{LABELS.get(name, name)}: {ZERO_REASON}",
            transform=ax.transAxes,
            va="top",
            fontsize=8,
        )
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("acceleration amplitude [m/s²]")
    ax.set_title(f"{title}\nhorizontal sine drive e_d = {drive:g} V", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, new)


def crosstalk_figure(results: list[CrossTalk], title: str, ax: Any = None) -> Figure:
    """Cross-talk transfer function magnitude and cross-axis ratio vs frequency, with the limit.

    Parameters
    ----------
    results : list of CrossTalk
        One per drive axis (:func:`xtalk.analysis.frequency.crosstalk`).
    title : str
        Figure title.
    ax : array of matplotlib Axes, optional
        2 x len(results) axes; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    fig, axes, new = _panels(ax, 2, len(results), sharex=True, figsize=(4.5 * len(results), 6))
    for j, ct in enumerate(results):
        f = ct.omega / (2 * np.pi)
        axes[0, j].set_ylabel(f"|{ct.cross_output} / {ct.input}| [(m/s²)/V]")
        axes[0, j].set_title(f"cross-talk of drive {ct.input}", fontsize=10)
        axes[1, j].set_ylabel("cross-axis ratio [1]")
        axes[1, j].set_xlabel("frequency [Hz]")
        if ct.zero_by_symmetry:  # no curve of rounding noise, no "worst ratio 3e-12"
            for ax in axes[:, j]:
                _zero_note(ax)
                ax.set_xlim(f[0], f[-1])
            continue
        axes[0, j].semilogy(f, np.abs(ct.transfer))
        axes[1, j].semilogy(f, ct.ratio, label=f"|{ct.cross_output}| / |{ct.test_output}|")
        axes[1, j].axhline(ct.limit, color="r", ls="--", label=f"limit {ct.limit:g}")
        k = ct.peak_index
        axes[1, j].plot(f[k], ct.ratio[k], "ko")
        axes[1, j].annotate(
            f"{ct.ratio[k]:.3g} at {f[k]:.1f} Hz",
            (f[k], ct.ratio[k]),
            textcoords="offset points",
            xytext=(6, -12),
            fontsize=8,
        )
        axes[1, j].legend(fontsize=8)
        for a in axes[:, j]:
            a.grid(True, which="both", alpha=0.3)
    return _finish(fig, new, f"Cross-talk — {title}")


def _outline(ax, plant: Plant, q: np.ndarray, scale: float, style: dict) -> None:
    c = plant.case
    length, top = c["table.half_length"], c["table.top_height"]
    x_t, z_t, th, x_h, z_v = (q[plant.dof(d)] * scale for d in ("x_t", "z_t", "theta_t", "x_h", "z_v"))
    corners = np.array([[-length, -top], [length, -top], [length, top], [-length, top], [-length, -top]])
    xs = corners[:, 0] + x_t - corners[:, 1] * th
    zs = corners[:, 1] + z_t + corners[:, 0] * th
    ax.plot(xs, zs, **style)
    # armatures as blocks beside (horizontal) and below (vertical) the table
    w = 0.25 * top
    ax.add_patch(plt.Rectangle((-length - 3 * w + x_h, -w), 2 * w, 2 * w, fill=False, **style))
    ax.add_patch(plt.Rectangle((-w * 2, -top - 3 * w + z_v), 4 * w, 2 * w, fill=False, **style))


def shape_axes(ax, plant: Plant, q: np.ndarray, label: str) -> None:
    """Draw one deflection shape (complex coordinates) on the table outline.

    Parameters
    ----------
    ax : matplotlib Axes
        Axes to draw on.
    plant : Plant
        The plant (table outline, force line).
    q : numpy.ndarray
        Complex amplitude of each mechanical coordinate [m or rad].
    label : str
        Panel title.

    """
    c = plant.case
    q = np.asarray(q)
    # rotate the complex shape so its largest motion is real, then draw the real part
    k = int(np.argmax(np.abs(q[:3] * np.array([1, 1, c["table.half_length"]]))))
    q = (q * np.exp(-1j * np.angle(q[k]))).real
    motion = max(np.max(np.abs(q[[0, 1, 3, 4]])), abs(q[2]) * c["table.half_length"], 1e-30)
    scale = 0.15 * c["table.half_length"] / motion
    _outline(ax, plant, np.zeros_like(q), 0.0, {"color": "0.6", "ls": "--", "lw": 1})
    _outline(ax, plant, q, scale, {"color": "C0", "lw": 2})
    z_f = c["geometry.force_height"] + c["geometry.force_line_shift"]
    ax.annotate(
        "",
        xy=(-c["table.half_length"], z_f),
        xytext=(-1.35 * c["table.half_length"], z_f),
        arrowprops={"arrowstyle": "->", "color": "r"},
    )
    ax.plot(0, 0, "k+")
    ax.set_aspect("equal")
    ax.set_title(label, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


def mode_shape_figure(plant: Plant, mode: Mode, ax: Any = None) -> Figure:
    """One mode shape on the table outline (dashed: at rest; red arrow: the horizontal force line).

    Parameters
    ----------
    plant : Plant
        The plant the mode belongs to (:func:`xtalk.machine.model.assemble`).
    mode : Mode
        The mode (:func:`xtalk.analysis.modes.modes`).
    ax : matplotlib Axes, optional
        Axes to draw on; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    fig, axes, new = _panels(ax, 1, 1, figsize=(4.5, 3.6))
    q = np.array([mode.shape[d] for d in plant.dofs])
    shape_axes(axes[0, 0], plant, q, f"{mode.freq_hz:.1f} Hz, ζ={mode.damping_ratio:.3f}, {mode.dominant}")
    return _finish(fig, new)


def modes_figure(
    plant: Plant, modes: list[Mode], deflections: dict[str, np.ndarray], title: str, ax: Any = None
) -> Figure:
    """Mode shapes on the table outline, plus the forced deflection at the peaks (Fig. 11/13/15).

    Parameters
    ----------
    plant : Plant
        The plant (table outline, force line).
    modes : list of Mode
        Modes to draw, one panel each.
    deflections : dict
        Panel label -> complex amplitudes of the mechanical coordinates (forced deflections).
    title : str
        Figure title.
    ax : array of matplotlib Axes, optional
        rows x cols axes with cols = min(4, panels), rows = ceil(panels / cols); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    panels = [
        (f"{m.freq_hz:.1f} Hz, ζ={m.damping_ratio:.3f}\n{m.dominant}", np.array([m.shape[d] for d in plant.dofs]))
        for m in modes
    ]
    panels += [(label, q) for label, q in deflections.items()]
    n = len(panels)
    cols = min(3, n)  # 3 across: printed at a page's width, the 9 pt labels stay above 6 pt
    rows = int(np.ceil(n / cols))
    fig, axes, new = _panels(ax, rows, cols, figsize=(3.2 * cols, 2.6 * rows))
    for a, (label, q) in zip(axes.flat, panels, strict=False):
        shape_axes(a, plant, q, label)
    for a in list(axes.flat)[n:]:
        a.axis("off")
    return _finish(
        fig,
        new,
        f"Mode shapes and peak deflections — {title}\n(dashed: at rest; red arrow: horizontal force line; +: mass centre)",
        fontsize=10,
    )


def diagnosis_figure(data, title: str, ax: Any = None) -> Figure:
    """Measured, original and updated model per channel, magnitude and phase (``xtalk.analysis.diagnose.Overlay``).

    The measurement is drawn last (on top) as markers; where the diagnosis held data out, the
    held-out prediction (each point from the fit that did not see it) is drawn dotted.

    Parameters
    ----------
    data : xtalk.analysis.diagnose.Overlay
        The curves (:func:`xtalk.analysis.diagnose.overlay`).
    title : str
        Figure title.
    ax : array of matplotlib Axes, optional
        2 x n_channels axes (magnitude and phase rows) for a measured FRF, 1 x n_channels for a peak
        table; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    n = len(data.channels)
    phase = data.measured is not None
    fig, axes, new = _panels(ax, 2 if phase else 1, n, figsize=(4.8 * n, 6.4 if phase else 4.2), sharex="col")
    f = data.omega / (2 * np.pi)
    every = max(1, f.size // 120)  # markers thin enough to see the curves beneath
    for k, (o, i) in enumerate(data.channels):
        ax = axes[0, k]
        scale = data.drive
        ax.semilogy(f, np.abs(data.original[:, k]) * scale, "C0--", lw=1.2, label="original model", zorder=2)
        ax.semilogy(f, np.abs(data.updated[:, k]) * scale, "C3", lw=1.4, label="updated model", zorder=3)
        if data.predicted is not None:
            ax.semilogy(
                f,
                np.abs(data.predicted[:, k]),
                "C2:",
                lw=1.6,
                label=f"held-out prediction ({data.holdout_scheme})",
                zorder=4,
            )
        if data.measured is not None:
            ax.semilogy(
                f[::every],
                np.abs(data.measured[::every, k]),
                "o",
                color="k",
                ms=2.5,
                mfc="none",
                mew=0.7,
                label="measured",
                zorder=5,
            )
        else:
            ax.plot(data.peak_freq_hz[k], data.peak_accel[k], "k^", ms=10, mfc="none", label="measured peak", zorder=5)
        per_volt = {"a": "(m/s²)/V", "i": "A/V", "f": "N/V", "d": "m/V"}.get(o[0], "1/V")
        unit = "m/s²" if data.measured is None else per_volt
        ax.set_ylabel(f"|{o}| [{unit}]")
        ax.set_title(f"{o} / {i}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        if phase:
            axp = axes[1, k]
            for h, style, label, z in (
                (data.original[:, k], "C0--", "original", 2),
                (data.updated[:, k], "C3", "updated", 3),
            ):
                axp.plot(f, np.degrees(np.angle(h)), style, lw=1.2, label=label, zorder=z)
            if data.predicted is not None:
                axp.plot(f, np.degrees(np.angle(data.predicted[:, k])), "C2:", lw=1.6, zorder=4)
            if data.has_phase:
                axp.plot(
                    f[::every],
                    np.degrees(np.angle(data.measured[::every, k])),
                    "o",
                    color="k",
                    ms=2.5,
                    mfc="none",
                    mew=0.7,
                    zorder=5,
                )
            else:
                axp.text(0.5, 0.5, "phase not measured", transform=axp.transAxes, ha="center", fontsize=8)
            axp.set_ylabel("phase [deg]")
            axp.set_ylim(-185, 185)
            axp.set_yticks([-180, -90, 0, 90, 180])
            axp.grid(True, alpha=0.3)
        axes[-1, k].set_xlabel("frequency [Hz]")
    return _finish(fig, new, title, fontsize=10)


def check_time_figure(history: TimeHistory, title: str, ax: Any = None) -> Figure:
    """Linear vs nonlinear steady-state accelerations and the smallest film gap at one point.

    Parameters
    ----------
    history : TimeHistory
        The time histories (:func:`xtalk.analysis.timedomain.time_history`).
    title : str
        Figure title.
    ax : array of matplotlib Axes, optional
        3 axes (two accelerations, the gap); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    fig, axes, new = _panels(ax, 3, 1, sharex=True, figsize=(8, 7))
    axes = axes[:, 0]
    t_ms = history.t * 1e3
    for ax, name in zip(axes[:2], ("a_h_center", "a_v_edge"), strict=True):
        ax.plot(t_ms, history.linear[name], "--", color="0.4", label="linear model")
        ax.plot(t_ms, history.nonlinear[name], color="C0", label="nonlinear, periodic steady state")
        if history.spot is not None and history.spot_t is not None:
            keep = history.spot_t <= history.t[-1]
            ax.plot(
                history.spot_t[keep] * 1e3, history.spot[name][keep], ".", color="C1", ms=3, label="time-domain check"
            )
        ax.set_ylabel(f"{LABELS.get(name, name)}\n[m/s²]", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[2].plot(t_ms, history.gap * 1e6, color="C2")
    axes[2].axhline(history.h0 * 1e6, color="0.5", ls=":", label="h0")
    axes[2].set_ylabel("smallest film gap [µm]", fontsize=9)
    axes[2].set_xlabel("time [ms]")
    axes[2].grid(True, alpha=0.3)
    axes[2].legend(fontsize=8)
    return _finish(
        fig, new, f"Linear vs nonlinear at {history.freq_hz:.4g} Hz, level {history.level:g}\n{title}", fontsize=9
    )


def check_error_figure(result: Check, ax: Any = None) -> Figure:
    """Linearisation error of the drive-frequency amplitude vs drive level, one line per frequency.

    Parameters
    ----------
    result : Check
        The nonlinear check (:func:`xtalk.analysis.timedomain.check`).
    ax : array of matplotlib Axes, optional
        One axes per channel; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    fig, axes, new = _panels(ax, 1, len(result.channels), figsize=(5.5 * len(result.channels), 4.5))
    cmap = plt.get_cmap("viridis")
    fmin, fmax = min(result.freqs_hz), max(result.freqs_hz)
    for ax, name in zip(axes[0], result.channels, strict=True):
        for f in result.freqs_hz:
            pts = [p for p in result.by_frequency(f) if p.converged and not p.contact]
            color = cmap(0.0 if fmax == fmin else (f - fmin) / (fmax - fmin))
            if pts:
                ax.loglog(
                    [p.level for p in pts], [max(100 * p.error[name], 1e-6) for p in pts], "o-", color=color, ms=3
                )
            for p in result.by_frequency(f):
                if p.contact and p.solved:
                    ax.plot(p.level, 100.0, "x", color="r", ms=8)
        ax.axhline(1.0, color="k", ls="--", lw=0.8)
        ax.axhline(5.0, color="k", ls=":", lw=0.8)
        ax.set_xlabel("drive level [× e_d]")
        ax.set_ylabel(f"amplitude error, {LABELS.get(name, name)} [%]")
        ax.grid(True, which="both", alpha=0.3)
    if new:
        fig.subplots_adjust(wspace=0.35, top=0.86)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(fmin, fmax))
    fig.colorbar(sm, ax=axes[0].tolist(), label="frequency [Hz]")
    if new:
        fig.suptitle(
            f"Nonlinear vs linear — {result.title}\n(dashed 1 %, dotted 5 %, red x: film contact)", fontsize=10
        )
    return fig


def check_envelope_figure(result: Check, ax: Any = None) -> Figure:
    """Validity envelope: error over (frequency, level), the 1 % and 5 % levels, film contact.

    Parameters
    ----------
    result : Check
        The nonlinear check (:func:`xtalk.analysis.timedomain.check`).
    ax : matplotlib Axes, optional
        Axes to draw on; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    fig, axes, new = _panels(ax, 1, 1, figsize=(8, 4.8))
    ax = axes[0, 0]
    ok = [p for p in result.points if p.converged and not p.contact]
    if ok:
        err = np.array([max(100 * p.max_error, 1e-6) for p in ok])
        sc = ax.scatter(
            [p.freq_hz for p in ok],
            [p.level for p in ok],
            c=np.log10(err),
            cmap="magma_r",
            vmin=-3,
            vmax=2,
            s=30,
        )
        fig.colorbar(sc, ax=ax, label="log10 of the largest amplitude error [%]")
    hit = [p for p in result.points if p.contact]
    if hit:
        ax.plot([p.freq_hz for p in hit], [p.level for p in hit], "x", color="r", ms=8, label="film contact")
    for thr, style in ((0.01, "--"), (0.05, ":")):
        valid = result.valid_up_to(thr)
        fs = [f for f, v in valid.items() if v]  # None: valid at every level; 0.0: at none (log axis)
        if fs:
            ax.plot(fs, [valid[f] for f in fs], style, color="k", label=f"error passes {100 * thr:g} %")
    ax.set_yscale("log")
    ax.set_xlabel("drive frequency [Hz]")
    ax.set_ylabel(f"drive level [× e_d = {result.e_d:g} V]")
    ax.set_title(f"Validity envelope of the linear model\n{result.title}", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, new)


# --- parameter studies (xtalk.analysis.sweep) ----------------------------------------------------------


def _units(name: str, values: np.ndarray) -> tuple[float, str]:
    """Scale factor and unit to show a swept key's SI values readably (lengths in µm or mm)."""
    from ..analysis.sweep import spec

    unit = spec(name).unit
    if unit == "m":
        big = float(np.max(np.abs(values))) if np.size(values) else 1.0
        return (1e6, "µm") if big < 1e-3 else (1e3, "mm")
    return 1.0, unit


def _display(name: str, values: np.ndarray) -> tuple[float, str]:
    """Scale factor and axis label of a swept key."""
    scale, unit = _units(name, values)
    return scale, f"{name} [{unit}]"


def _mark_lines(ax, marks: dict, j: int, scale: float) -> None:
    """Dotted vertical lines at the paper cases' positions along axis j, one label per position."""
    at: dict[float, list[str]] = {}
    for name, xy in marks.items():
        at.setdefault(round(xy[j] * scale, 9), []).append(name)
    for x, names in at.items():
        ax.axvline(x, color="0.6", ls=":")
        ax.annotate(", ".join(names), (x, 1.0), xycoords=("data", "axes fraction"), fontsize=8, va="top", rotation=90)


_SWEEP_PANELS = (
    ("v_peak_mps2", "cross-talk peak |a_v_edge| under e_h [m/s²]", True),
    ("v_peak_hz", "frequency of the cross-talk peak [Hz]", False),
    ("ratio_peak", "worst cross-axis ratio |a_v|/|a_h| [1]", True),
    ("h_peak_hz", "horizontal peak frequency [Hz]", False),
)


def sweep_figure(result, design=None, marks: dict | None = None, title: str = "", ax: Any = None) -> Figure:
    """Maps of the cross-talk peak, its frequency, the cross-axis ratio and the horizontal peak.

    Two or three axes: heat maps over the first two (a third axis is shown at its middle value),
    with the grid optimum of ``design.along`` per row (white line) and the paper's cases marked.
    One axis: the metrics as curves.

    Parameters
    ----------
    result : xtalk.analysis.sweep.SweepResult
        The sweep (:func:`xtalk.analysis.sweep.run_sweep`).
    design : xtalk.analysis.sweep.Design, optional
        Its optimum (:func:`xtalk.analysis.sweep.design`), drawn if given.
    marks : dict, optional
        Label -> point (one SI value per swept key) to mark, e.g. :func:`xtalk.analysis.sweep.paper_marks`.
    title : str
        Figure title.
    ax : array of matplotlib Axes, optional
        2 x 2 axes; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    from matplotlib.colors import LogNorm

    marks = marks or {}
    fig, axes, new = _panels(ax, 2, 2, figsize=(11, 8))
    names = result.names
    if len(names) == 1:
        sx, lx = _display(names[0], result.axes[0].values)
        x = result.axes[0].values * sx
        for ax, (metric, label, log) in zip(axes.flat, _SWEEP_PANELS, strict=True):
            y = result.map(metric)
            (ax.semilogy if log else ax.plot)(x, np.maximum(y, 1e-12) if log else y)
            _mark_lines(ax, marks, 0, sx)
            if design is not None:
                ax.axvline(design.nominal["value"] * sx, color="r", ls="--", lw=1)
            ax.set_xlabel(lx)
            ax.set_title(label, fontsize=9)
            ax.grid(True, alpha=0.3)
    else:
        ix, iy = 0, 1
        sx, lx = _display(names[ix], result.axes[ix].values)
        sy, ly = _display(names[iy], result.axes[iy].values)
        x, y = result.axes[ix].values * sx, result.axes[iy].values * sy
        middle = result.axes[2].values.size // 2 if len(names) == 3 else None
        for ax, (metric, label, log) in zip(axes.flat, _SWEEP_PANELS, strict=True):
            z = result.map(metric)
            if middle is not None:
                z = z[:, :, middle]
            z = z.T  # rows: second axis
            if log:
                top = float(np.nanmax(z))
                norm = LogNorm(vmin=max(float(np.nanmin(z)), top * 1e-3, 1e-300), vmax=top)
                mesh = ax.pcolormesh(x, y, np.maximum(z, norm.vmin), shading="auto", norm=norm, cmap="viridis")
            else:
                mesh = ax.pcolormesh(x, y, z, shading="auto", cmap="viridis")
            fig.colorbar(mesh, ax=ax)
            if design is not None and design.others and len(design.others) == 1 and design.along in names[:2]:
                other = design.other_points[:, 0]
                if design.along == names[iy]:
                    ax.plot(other * sx, design.best * sy, "w--", lw=1.2, label=f"min over {design.along}")
                else:
                    ax.plot(design.best * sx, other * sy, "w--", lw=1.2, label=f"min over {design.along}")
            for name, xy in marks.items():
                ax.plot(xy[ix] * sx, xy[iy] * sy, "o", mfc="none", mec="r", ms=8)
                ax.annotate(
                    name, (xy[ix] * sx, xy[iy] * sy), textcoords="offset points", xytext=(5, 5), color="r", fontsize=8
                )
            ax.set_xlabel(lx)
            ax.set_ylabel(ly)
            ax.set_title(label, fontsize=9)
        if middle is not None:
            s3, l3 = _display(names[2], result.axes[2].values)
            title = f"{title}\n(at {l3} = {result.axes[2].values[middle] * s3:.4g})"
    return _finish(fig, new, f"Parameter map — {title}", fontsize=10)


def design_figure(result, design, marks: dict, title: str, ax: Any = None) -> Figure:
    """The design answer: the objective along the optimised key for a few values of the other axis.

    Left: the objective (log scale) with the refined optimum at the case's values; right: the
    cross-talk peak's frequency, which shows whether the key moves the peak or only its size.

    Parameters
    ----------
    result : xtalk.analysis.sweep.SweepResult
        The sweep.
    design : xtalk.analysis.sweep.Design
        Its optimum (:func:`xtalk.analysis.sweep.design`).
    marks : dict
        Label -> point (one SI value per swept key) to mark.
    title : str
        Figure title.
    ax : array of matplotlib Axes, optional
        1 x 2 axes; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    names = result.names
    j = names.index(design.along)
    sa, la = _display(design.along, result.axes[j].values)
    x = result.axes[j].values * sa
    cube = np.moveaxis(result.map(design.objective), j, -1).reshape(-1, x.size)
    freq = np.moveaxis(result.map("v_peak_hz"), j, -1).reshape(-1, x.size)
    fig, axes, new = _panels(ax, 1, 2, figsize=(11, 4.5))
    ax, bx = axes[0]
    rows = np.unique(np.linspace(0, cube.shape[0] - 1, min(5, cube.shape[0])).astype(int))
    for r in rows:
        parts = []
        for i, (n, v) in enumerate(zip(design.others, design.other_points[r], strict=True)):
            scale, unit = _units(n, design.other_points[:, i])
            parts.append(f"{n} = {v * scale:.3g} {unit}")
        label = ", ".join(parts)
        ax.semilogy(x, np.maximum(cube[r], 1e-15), label=label or design.objective)
        bx.plot(x, freq[r], label=label or "v_peak_hz")
    nom = design.nominal
    ax.plot(nom["value"] * sa, max(nom["objective"], 1e-15), "r*", ms=12, label=f"optimum {nom['value'] * sa:.3g}")
    ax.plot(
        nom["case_value"] * sa,
        nom["case_objective"],
        "ks",
        mfc="none",
        label=f"case value {nom['case_value'] * sa:.3g}",
    )
    _mark_lines(ax, marks, j, sa)
    _mark_lines(bx, marks, j, sa)
    ax.set_xlabel(la)
    ax.set_ylabel(f"{design.objective} (floored at 1e-15)")
    ax.set_title(f"minimising {design.objective} over {design.along}", fontsize=9)
    bx.set_xlabel(la)
    bx.set_ylabel("frequency of the cross-talk peak [Hz]")
    bx.set_title("does the key move the peak, or only its size?", fontsize=9)
    for a in (ax, bx):
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7)
    return _finish(fig, new, f"Design question — {title}", fontsize=10)


def montecarlo_figure(result, title: str, limit: float | None = None, ax: Any = None) -> Figure:
    """Percentile bands of the Bode magnitudes and the cross-axis ratio, metric histograms, sensitivity.

    Parameters
    ----------
    result : xtalk.analysis.montecarlo.MonteCarloResult
        The Monte Carlo study (:func:`xtalk.analysis.montecarlo.run_montecarlo`).
    title : str
        Figure title.
    limit : float, optional
        Allowed cross-axis ratio, drawn on the ratio panel [1].
    ax : array of matplotlib Axes, optional
        2 x 3 axes; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    f = result.omega / (2 * np.pi)
    fig, axes, new = _panels(ax, 2, 3, figsize=(15, 8))
    lo, hi = min(result.percentiles), max(result.percentiles)
    mid = int(np.argsort(result.percentiles)[len(result.percentiles) // 2])
    for ax, (curve, label) in zip(
        axes[0],
        (
            ("a_h_center/e_h", "|a_h_center / e_h| [(m/s²)/V]"),
            ("a_v_edge/e_h", "|a_v_edge / e_h| [(m/s²)/V]"),
            ("ratio", "cross-axis ratio |a_v|/|a_h| under e_h [1]"),
        ),
        strict=True,
    ):
        band = result.envelope[curve]
        i_lo, i_hi = result.percentiles.index(lo), result.percentiles.index(hi)
        ax.fill_between(f, band[i_lo], band[i_hi], alpha=0.3, label=f"{lo:g}-{hi:g} %")
        ax.semilogy(f, band[mid], label=f"{result.percentiles[mid]:g} %")
        ax.semilogy(f, result.nominal_curves[curve], "k--", lw=1, label="nominal")
        if curve == "ratio" and limit is not None:
            ax.axhline(limit, color="r", ls=":", label=f"limit {limit:g}")
        ax.set_xlabel("frequency [Hz]")
        ax.set_title(label, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    for ax, metric in zip(axes[1, :2], ("v_peak_mps2", "v_peak_hz"), strict=True):
        v = result.metrics[metric]
        ax.hist(v[np.isfinite(v)], bins=50, color="C0", alpha=0.8)
        ax.axvline(result.nominal[metric], color="k", ls="--", label="nominal")
        ax.set_xlabel(metric)
        ax.set_ylabel("samples")
        ax.legend(fontsize=7)
    ax = axes[1, 2]
    metrics = list(result.sensitivity)
    keys = list(result.names)
    width = 0.8 / max(len(keys), 1)
    for k, key in enumerate(keys):
        s1 = [result.sensitivity[m][key][0] for m in metrics]
        err = [result.sensitivity[m][key][1] for m in metrics]
        ax.bar(np.arange(len(metrics)) + k * width, s1, width, yerr=err, label=key)
    ax.set_xticks(np.arange(len(metrics)) + width * (len(keys) - 1) / 2)
    ax.set_xticklabels(metrics, rotation=20, fontsize=7)
    ax.set_ylabel("first-order Sobol index S1 [1]")
    ax.set_title("which tolerance drives the spread (RBD-FAST)", fontsize=9)
    ax.legend(fontsize=7)
    return _finish(
        fig, new, f"Monte Carlo, {result.samples.shape[0]} samples (seed {result.seed}) — {title}", fontsize=10
    )
