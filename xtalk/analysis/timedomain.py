"""Nonlinear check: whether the linearisation about h0 holds at the drive level a user plans to run.

The nonlinear model is :func:`xtalk.machine.model.rhs` (every film with its full Eq. (2) load, both coil
circuits, the same bodies and damping) — the same code the linear model is derived from. Under a
sine drive ``e = level * e_d * sin(omega t)`` on one input, this module computes the periodic
steady state, its amplitude and phase at the drive frequency and its 2nd and 3rd harmonics per
output channel, and compares them with the linear prediction ``H(j omega) * level * e_d``.
States are deviations from the plant's equilibrium :attr:`xtalk.machine.model.Plant.x0` (equal gaps h0,
or the unequal gaps of a preload effect), about which the linear model is taken.

Method, and why
---------------
The periodic steady state is computed **directly** by Fourier collocation (harmonic balance with
all ``M/2 - 1`` harmonics that ``M`` samples per period carry, the Nyquist term dropped): the
unknowns are the states at ``M`` equally spaced instants of one period, the time derivative is
taken spectrally, and :func:`xtalk.machine.model.rhs` is evaluated at the samples. Why not integrate from
rest: the slowest pole of the paper cases decays with a time constant of about 0.5 s (the
armature suspension and the rubber mounts), so reaching a 1e-6 steady state from rest takes
280-460 drive periods, 5-10 s per point with a plain ``solve_ivp`` (measured by
``tests/benchmarks/bench_timedomain.py``); a periodic solve does not wait for those transients.
The oil films are not numerically stiff here (fastest pole ~420 Hz, and the closing film's
stiffness -dW/dh *falls* towards contact as the capillary takes over the pressure drop), so the
collocation needs no special integrator, and spectral accuracy makes a linear system exact.

The collocation equations ``D x - f(x, e) = 0`` are solved first by the fixed-point iteration
preconditioned with the linear model, ``X_n <- (j n omega I - A)^-1 FFT[f(x, e) - A x]_n`` per
harmonic ``n`` (one step solves a linear plant exactly; the contraction rate is the film
nonlinearity times the resonant gain), and, when that contracts too slowly, by Newton-Krylov
(``scipy.optimize.newton_krylov``) on the same preconditioned residual. Drive levels are
followed by continuation from the lowest; a level that does not converge is approached in
halved steps, and if that fails (a fold of the hardening resonance: the response jumps), the
steady state is sought in the time domain — explicit DOP853 from the last periodic state, the
drive raised linearly over ``RAMP_PERIODS`` periods as an operator would, with a contact event —
and polished by the collocation.

**Steady-state criterion.** A periodic solution is accepted when the preconditioned residual
(the next fixed-point update) is below ``TOL`` = 1e-9 of each state's amplitude in the max-norm
(amplitudes floored at ``SCALE_FLOOR`` = 1e-3 of the largest of their kind), the harmonics
above ``M/4`` carry less than ``TAIL_TOL`` = 1e-8 of each acceleration channel's energy (else
``M`` is doubled, up to 512), and it is **stable**: every Floquet multiplier (:func:`floquet`,
the monodromy matrix from the Jacobian of the right-hand side along the orbit) lies inside the
unit circle. An unstable orbit (the middle branch of a folded resonance) is left in the time
domain for the attractor the table would settle on. A time-domain spot check
(:func:`spot_check`, DOP853 from the periodic state over whole periods) confirms one chosen
point per run.

**Extraction.** Amplitude and phase at the drive frequency, and the 2nd and 3rd harmonics, are
projections of each output onto ``exp(-j n omega t)`` over one whole period (the discrete
Fourier coefficient, exact for band-limited signals).

**Contact.** A film whose gap falls below ``CONTACT_FRACTION`` = 10 % of h0 at any instant of
the steady state is metal contact: the point is reported as contact (level and frequency),
with no error numbers, and higher levels at that frequency are not solved (more drive closes
the gap further).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import NoConvergence, newton_krylov

from ..errors import InputError
from ..machine.case import Case
from ..machine.convert import as_plant
from ..machine.model import Linear, Plant, linearize, rhs, rhs_many
from .frequency import frf

__all__ = [
    "CONTACT_FRACTION",
    "DRIVES",
    "DRIVE_BOTH",
    "ERROR_FLOOR",
    "FALLBACK_PERIODS",
    "FALLBACK_ROUNDS",
    "FALLBACK_SECONDS",
    "FLOQUET_MARGIN",
    "FLOQUET_STEPS",
    "LEVELS",
    "MAX_SAMPLES",
    "RAMP_PERIODS",
    "SAMPLES",
    "SCALE_FLOOR",
    "TAIL_TOL",
    "TOL",
    "Check",
    "NoSteadyState",
    "Periodic",
    "Point",
    "SpotCheck",
    "TimeHistory",
    "check",
    "floquet",
    "harmonics",
    "integrate",
    "linear_periodic",
    "periodic",
    "spot_check",
    "time_history",
]

#: Film gap below which a film counts as metal contact, as a fraction of h0 [1].
CONTACT_FRACTION = 0.1
#: Samples per drive period of the collocation (doubled while the spectrum's tail is too large) [1].
SAMPLES = 64
MAX_SAMPLES = 512
#: Steady-state tolerance: preconditioned residual relative to each state's amplitude [1].
TOL = 1e-9
#: States are converged relative to their amplitude, but at least this fraction of the largest
#: amplitude of their kind (positions, velocities, currents); states zero by symmetry need it [1].
SCALE_FLOOR = 1e-3
#: A channel's error is relative to its linear amplitude, but at least this fraction of the
#: largest channel's (a channel that is zero by symmetry has no relative error of its own) [1].
ERROR_FLOOR = 1e-3
#: Largest energy share of the harmonics above M/4 in an acceleration channel [1].
TAIL_TOL = 1e-8
#: Periods integrated in the time domain when the continuation in level fails [1].
FALLBACK_PERIODS = 40
#: ... but no more than needed to cover this time (two time constants of the slowest pole) [s].
FALLBACK_SECONDS = 1.0
#: Rounds of FALLBACK_PERIODS before a point is reported as not converged [1].
FALLBACK_ROUNDS = 3
#: Periods over which that time-domain run raises the drive from the last converged level [1].
RAMP_PERIODS = 10
#: Sub-intervals per period of the monodromy matrix (Floquet stability of each steady state) [1].
FLOQUET_STEPS = 256
#: A steady state with a Floquet multiplier beyond 1 + this is unstable: the table leaves it [1].
FLOQUET_MARGIN = 1e-6
#: Drive choices: one input, or both inputs in phase with the same amplitude.
DRIVE_BOTH = "both"
DRIVES = ("e_h", "e_v", DRIVE_BOTH)
#: Default drive levels, multiples of the case's drive.level e_d [1].
LEVELS = (1.0, 5.0, 10.0, 20.0)

Fun = Callable[[np.ndarray, np.ndarray], np.ndarray]


class NoSteadyState(RuntimeError):
    """The collocation did not converge to ``TOL`` (:func:`check` turns this into a result)."""


class _Unstable(Exception):
    """The collocation converged to an unstable periodic orbit (internal)."""

    def __init__(self, sol: Periodic) -> None:
        super().__init__("unstable periodic orbit")
        self.sol = sol


@dataclass(frozen=True)
class Periodic:
    """A periodic steady state sampled over one drive period.

    Attributes
    ----------
    omega : float
        Drive angular frequency [rad/s].
    t : numpy.ndarray
        Sample instants over one period, ``t_k = k T / M`` [s].
    x : numpy.ndarray
        States at the samples, shape (M, n_states) [state units].
    xdot : numpy.ndarray
        State derivatives ``f(x, e)`` at the samples, shape (M, n_states) [state units / s].
    e : numpy.ndarray
        Drive at the samples, shape (M, n_inputs) [V].
    method : str
        ``fixed-point``, ``newton-krylov`` or ``time-domain+fixed-point`` etc.
    iterations : int
        Fixed-point iterations plus Newton-Krylov residual evaluations [1].
    residual : float
        Final preconditioned residual relative to the state amplitudes (max-norm) [1].

    """

    omega: float
    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    e: np.ndarray
    method: str
    iterations: int
    residual: float

    @property
    def samples(self) -> int:
        """Samples per period M [1]."""
        return self.t.size


def _fixed_point_map(fun: Fun, a: np.ndarray, omega: float, e: np.ndarray, guard: Callable | None):
    """The map ``x -> irfft((j n omega I - A)^-1 rfft(f(x, e) - A x))`` on one period's samples."""
    m, nx = e.shape[0], a.shape[0]
    n = np.arange(m // 2 + 1)
    inv = np.linalg.inv(1j * omega * n[:, None, None] * np.eye(nx) - a)
    inv[-1] = 0.0  # no Nyquist term: its derivative is not representable on the grid

    def evaluate(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if guard is not None and guard(x):
            raise NoSteadyState("iterate left the model's domain (film gap far below zero)")
        f = fun(x.T, e.T).T
        spec = np.fft.rfft(f - x @ a.T, axis=0)
        return np.fft.irfft(np.einsum("nij,nj->ni", inv, spec), n=m, axis=0), f

    return evaluate


def periodic(
    fun: Fun,
    a: np.ndarray,
    omega: float,
    e_amp: np.ndarray,
    scale: np.ndarray,
    x0: np.ndarray | None = None,
    samples: int = SAMPLES,
    guard: Callable[[np.ndarray], bool] | None = None,
    max_fixed_point: int = 60,
) -> Periodic:
    """Periodic steady state of ``x' = fun(x, e)`` under ``e = e_amp sin(omega t)`` by collocation.

    Parameters
    ----------
    fun : callable
        Right-hand side for many states at once, ``fun(x, e) -> x'`` with x of shape
        (n_states, m) and e of shape (n_inputs, m) (e.g. :func:`xtalk.machine.model.rhs_many` bound to
        a plant, or ``A x + B e`` for the linear model).
    a : numpy.ndarray
        Linear state matrix used as preconditioner (the tangent of ``fun`` at rest).
    omega : float
        Drive angular frequency [rad/s].
    e_amp : numpy.ndarray
        Drive amplitude of each input [V].
    scale : numpy.ndarray
        Positive amplitude scale of each state for the convergence test [state units].
    x0 : numpy.ndarray, optional
        Initial guess, shape (M, n_states); default the linear solution (one fixed-point step from rest).
    samples : int
        Samples per period M (even) [1].
    guard : callable, optional
        ``guard(x) -> True`` aborts the iteration (the iterate left the model's domain).
    max_fixed_point : int
        Fixed-point iterations before switching to Newton-Krylov [1].

    Returns
    -------
    Periodic
        The converged steady state.

    Raises
    ------
    NoSteadyState
        If neither iteration converges to ``TOL``.

    """
    m = samples
    t = np.arange(m) * (2 * np.pi / omega) / m
    e = np.outer(np.sin(omega * t), e_amp)
    step = _fixed_point_map(fun, a, omega, e, guard)
    x = step(np.zeros((m, a.shape[0])))[0] if x0 is None else x0
    history: list[float] = []
    best, best_r = x, float("inf")  # Newton-Krylov starts from the best fixed-point iterate
    for it in range(1, max_fixed_point + 1):
        try:
            x_new, f = step(x)
        except NoSteadyState:  # the iteration overshoots out of the model's domain
            break
        r = float(np.max(np.abs(x_new - x) / scale))
        history.append(r)
        if not np.isfinite(r):
            break
        if r < best_r:
            best, best_r = x, r
        x = x_new
        if r < TOL:
            return Periodic(omega, t, x, step(x)[1], e, "fixed-point", it, r)
        if it >= 4 and r > 0.6 * history[-2]:  # contracting too slowly: Newton-Krylov from here
            break
    x = best

    def residual(z: np.ndarray) -> np.ndarray:
        xs = z.reshape(x.shape) * scale
        return ((xs - step(xs)[0]) / scale).ravel()

    calls = [0]

    def counted(z: np.ndarray) -> np.ndarray:
        calls[0] += 1
        return residual(z)

    try:
        with np.errstate(over="raise", invalid="raise", divide="raise"):
            z = newton_krylov(counted, (x / scale).ravel(), f_tol=TOL, maxiter=40, method="lgmres")
    except (NoConvergence, FloatingPointError, ValueError, np.linalg.LinAlgError) as exc:
        raise NoSteadyState(f"Newton-Krylov did not converge: {type(exc).__name__}") from None
    x = z.reshape(x.shape) * scale
    x_new, f = step(x)
    r = float(np.max(np.abs(x_new - x) / scale))
    if not r < 10 * TOL:  # newton_krylov stopped at f_tol = TOL on this very quantity; 10x: rounding slack
        raise NoSteadyState(f"Newton-Krylov stopped at residual {r:.2e}")
    return Periodic(omega, t, x, f, e, "newton-krylov", len(history) + calls[0], r)


def floquet(fun: Fun, sol: Periodic, scale: np.ndarray, sub: int = FLOQUET_STEPS) -> np.ndarray:
    """Floquet multipliers of a periodic steady state: eigenvalues of its monodromy matrix [1].

    The orbit is stable when every multiplier lies inside the unit circle. The monodromy is the
    product of ``expm(J(t_k + dt/2) dt)`` over ``sub`` sub-intervals (exponential midpoint rule),
    with ``J`` the Jacobian of ``fun`` by central differences at the Fourier-interpolated orbit;
    for a linear ``fun`` this is exactly ``expm(A T)``.

    Parameters
    ----------
    fun : callable
        Right-hand side for many states at once, as for :func:`periodic`.
    sol : Periodic
        The periodic steady state.
    scale : numpy.ndarray
        State amplitude scale; the difference step is 1e-6 of it [state units].
    sub : int
        Sub-intervals per period (at least the samples of ``sol``) [1].

    """
    m = max(sub, sol.samples)
    period = 2 * np.pi / sol.omega
    dt = period / m
    x_mid = _resample(sol.x, 2 * m)[1::2]  # orbit at the sub-interval midpoints
    e_amp = sol.e[sol.samples // 4]  # sin(omega t) = 1 a quarter period in
    e_mid = np.outer(np.sin(sol.omega * (np.arange(m) + 0.5) * dt), e_amp)
    nx = sol.x.shape[1]
    jac = _jacobians(fun, x_mid, e_mid, scale)
    jac *= scale[None, None, :] / scale[None, :, None]  # similarity to amplitude units: well scaled
    steps = _expm_many(jac * dt)
    mono = np.eye(nx)
    for k in range(m):
        mono = steps[k] @ mono
    return np.linalg.eigvals(mono)


def _jacobians(fun: Fun, x: np.ndarray, e: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Jacobians of ``fun`` at the samples x (m, nx) by central differences (step 1e-6 of ``scale``)."""
    m, nx = x.shape
    jac = np.empty((m, nx, nx))
    for j in range(nx):
        h = 1e-6 * scale[j]
        dx = np.zeros(nx)
        dx[j] = h
        jac[:, :, j] = (fun((x + dx).T, e.T) - fun((x - dx).T, e.T)).T / (2 * h)
    return jac


def _expm_many(a: np.ndarray) -> np.ndarray:
    """Matrix exponentials of a stack of matrices: Taylor series of order 12 with scaling and squaring."""
    norm = float(np.abs(a).sum(axis=-2).max())
    squarings = max(0, int(np.ceil(np.log2(norm / 0.25)))) if norm > 0.25 else 0
    a = a / 2.0**squarings
    eye = np.eye(a.shape[-1])
    result = eye + a / 12.0
    for k in range(11, 0, -1):  # Horner: I + a (I + a/2 (I + a/3 (...)))
        result = eye + (a @ result) / k
    for _ in range(squarings):
        result = result @ result
    return result


def harmonics(y: np.ndarray, orders: Sequence[int] = (1, 2, 3)) -> np.ndarray:
    """Complex amplitudes of a periodic signal at multiples of the drive frequency.

    Projection over one whole period sampled at M instants: ``Y_n = (2/M) sum_k y_k
    exp(-j n omega t_k)``, so that ``y(t) = Re(Y_1 exp(j omega t)) + ...``. For the drive
    ``sin(omega t)`` itself, ``Y_1 = -j`` [signal unit].

    Parameters
    ----------
    y : numpy.ndarray
        Samples over one period along axis 0 [signal unit].
    orders : sequence of int
        Harmonic orders n >= 1.

    """
    spec = np.fft.fft(y, axis=0) * (2.0 / y.shape[0])
    return spec[list(orders)]


@dataclass(frozen=True)
class Point:
    """The nonlinear check at one (frequency, level).

    Attributes
    ----------
    freq_hz : float
        Drive frequency [Hz].
    level : float
        Drive level as a multiple of the case's e_d [1].
    drive_V : float
        Drive amplitude level * e_d on the driven input [V].
    solved : bool
        False for levels above a contact level at this frequency (not solved, reported as contact).
    converged : bool
        True if a periodic steady state was found (or contact was reached on the way to it).
    contact : bool
        True if a film gap fell below the contact threshold.
    min_gap_m : float
        Smallest film gap over the steady-state period (at contact: the threshold or below) [m].
    min_gap_film : str
        Film pair where the smallest gap occurs.
    linear : dict
        Channel -> complex amplitude of the linear prediction at the drive frequency [m/s^2].
    nonlinear : dict
        Channel -> complex amplitude of the nonlinear steady state at the drive frequency [m/s^2].
    error : dict
        Channel -> linearisation error of the amplitude at the drive frequency,
        ``| |Y_nl| - |Y_lin| | / |Y_lin|``; the denominator is at least ``ERROR_FLOOR`` times the
        largest channel's linear amplitude [1].
    phase_deg : dict
        Channel -> phase of the nonlinear fundamental relative to the linear one [deg].
    harmonic_ratio : dict
        Channel -> (2nd, 3rd) harmonic amplitude relative to the fundamental (at least
        ``ERROR_FLOOR`` times the largest channel's fundamental) [1].
    method : str
        How the steady state was obtained (``fixed-point``, ``newton-krylov``, ``time-domain``...).
    steady : Periodic or None
        The periodic steady state (None at contact reached in the time domain or not solved).
    floquet_max : float
        Largest Floquet multiplier modulus of the steady state, below 1 for a stable one (NaN
        without a steady state) [1].

    """

    freq_hz: float
    level: float
    drive_V: float
    solved: bool
    converged: bool
    contact: bool
    min_gap_m: float
    min_gap_film: str
    linear: dict[str, complex]
    nonlinear: dict[str, complex]
    error: dict[str, float]
    phase_deg: dict[str, float]
    harmonic_ratio: dict[str, tuple[float, float]]
    method: str
    steady: Periodic | None
    floquet_max: float = float("nan")

    @property
    def max_error(self) -> float:
        """Largest linearisation error over the channels; inf at contact or no steady state [1]."""
        if self.contact or not self.converged:
            return float("inf")
        return max(self.error.values())


@dataclass(frozen=True)
class SpotCheck:
    """Time-domain confirmation of one periodic steady state.

    Attributes
    ----------
    freq_hz, level : float
        The point checked [Hz], [1].
    periods : int
        Drive periods integrated from the periodic state [1].
    deviation : float
        Largest state deviation over the last period relative to each state's amplitude [1].
    fundamental_pct : dict
        Channel -> difference of the drive-frequency amplitude, time domain vs collocation,
        relative to the channel's amplitude but at least ``ERROR_FLOOR`` times the largest
        channel's (a channel that is zero by symmetry holds rounding noise only) [%].
    t : numpy.ndarray
        Time of the integrated history [s].
    outputs : dict
        Channel -> integrated output history [m/s^2].

    """

    freq_hz: float
    level: float
    periods: int
    deviation: float
    fundamental_pct: dict[str, float]
    t: np.ndarray
    outputs: dict[str, np.ndarray]


@dataclass(frozen=True)
class Check:
    """Nonlinear check of one case over frequencies and drive levels.

    Attributes
    ----------
    case_name : str
        Name of the case.
    title : str
        Title of the case.
    drive_input : str
        Driven input: ``e_h``, ``e_v`` or ``both`` (in phase, same amplitude).
    e_d : float
        Drive level of the case, the unit of ``levels`` [V].
    h0 : float
        Initial film thickness [m].
    contact_fraction : float
        Contact threshold as a fraction of h0 [1].
    freqs_hz : tuple of float
        Drive frequencies [Hz].
    levels : tuple of float
        Drive levels (multiples of e_d), ascending [1].
    channels : tuple of str
        Output channels compared.
    points : tuple of Point
        One per (frequency, level), frequency-major.
    spot : SpotCheck or None
        Time-domain confirmation at the chosen point.

    """

    case_name: str
    title: str
    drive_input: str
    e_d: float
    h0: float
    contact_fraction: float
    freqs_hz: tuple[float, ...]
    levels: tuple[float, ...]
    channels: tuple[str, ...]
    points: tuple[Point, ...]
    spot: SpotCheck | None

    def at(self, freq_hz: float, level: float) -> Point:
        """The point at a frequency [Hz] and level [1] of the grid.

        Parameters
        ----------
        freq_hz : float
            Drive frequency [Hz].
        level : float
            Drive level [1].

        """
        for p in self.points:
            if np.isclose(p.freq_hz, freq_hz) and np.isclose(p.level, level):
                return p
        raise KeyError(f"no point at {freq_hz} Hz, level {level}")

    def by_frequency(self, freq_hz: float) -> list[Point]:
        """The points of one frequency in ascending level.

        Parameters
        ----------
        freq_hz : float
            Drive frequency [Hz].

        """
        return [p for p in self.points if np.isclose(p.freq_hz, freq_hz)]

    @property
    def contacts(self) -> list[tuple[float, float]]:
        """(frequency [Hz], first contact level [1]) for every frequency that reaches contact."""
        out = []
        for f in self.freqs_hz:
            hit = [p.level for p in self.by_frequency(f) if p.contact and p.solved]
            if hit:
                out.append((f, hit[0]))
        return out

    def valid_up_to(self, threshold: float) -> dict[float, float | None]:
        """Drive level where the linearisation error first passes ``threshold``, per frequency.

        Interpolated between the two bracketing levels in log-log coordinates; below the first
        level, extrapolated with the error proportional to level^2 (the cubic term of the
        opposed-film force dominates at small amplitude). A level with film contact (or with no
        steady state) is never reported as valid: the linearisation then holds up to the last
        level checked below it without contact (the error between the two is not known, so this
        is a lower bound), or to level 0.0 when contact occurs already at the lowest level
        checked. None: the error stays below the threshold at every level checked.

        Parameters
        ----------
        threshold : float
            Relative error, e.g. 0.01 for 1 % [1].

        """
        result: dict[float, float | None] = {}
        for f in self.freqs_hz:
            pts = self.by_frequency(f)
            result[f] = None
            prev = None
            for p in pts:
                err = p.max_error
                if err > threshold:
                    if p.contact or not p.converged:
                        result[f] = 0.0 if prev is None else prev.level
                    elif prev is None:
                        result[f] = p.level * np.sqrt(threshold / err)
                    else:
                        lo_l, lo_e = prev.level, max(prev.max_error, 1e-300)
                        s = np.log(threshold / lo_e) / np.log(err / lo_e)
                        result[f] = float(np.exp(np.log(lo_l) + s * np.log(p.level / lo_l)))
                    break
                prev = p
        return result

    def to_dict(self) -> dict:
        """The ``xtalk check --json`` contract (JSON-ready)."""

        def num(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        points = []
        for p in self.points:
            ok = p.converged and not p.contact
            points.append(
                {
                    "freq_hz": p.freq_hz,
                    "level": p.level,
                    "drive_V": p.drive_V,
                    "error_pct": {c: (100 * p.error[c] if ok else None) for c in self.channels},
                    "phase_deg": {c: (p.phase_deg[c] if ok else None) for c in self.channels},
                    "min_gap_m": num(p.min_gap_m),
                    "min_gap_film": p.min_gap_film,
                    "harmonics_pct": {
                        c: ({"h2": 100 * p.harmonic_ratio[c][0], "h3": 100 * p.harmonic_ratio[c][1]} if ok else None)
                        for c in self.channels
                    },
                    "linear_mps2": {c: num(abs(p.linear[c])) for c in self.channels},
                    "nonlinear_mps2": {c: (abs(p.nonlinear[c]) if ok else None) for c in self.channels},
                    "contact": p.contact,
                    "converged": p.converged,
                    "solved": p.solved,
                    "method": p.method,
                    "floquet_max": num(p.floquet_max),
                }
            )
        key = {f: f"{f:g}" for f in self.freqs_hz}
        spot = None
        if self.spot is not None:
            s = self.spot
            spot = {
                "freq_hz": s.freq_hz,
                "level": s.level,
                "periods": s.periods,
                "deviation": s.deviation,
                "fundamental_pct": s.fundamental_pct,
            }
        return {
            "case": self.case_name,
            "drive_input": self.drive_input,
            "e_d_V": self.e_d,
            "h0_m": self.h0,
            "contact_threshold_m": self.contact_fraction * self.h0,
            "points": points,
            "valid_up_to": {
                name: {key[f]: v for f, v in self.valid_up_to(thr).items()}
                for name, thr in (("1pct", 0.01), ("5pct", 0.05))
            },
            "contacts": [{"freq_hz": f, "level": lev} for f, lev in self.contacts],
            "spot_check": spot,
        }

    def table(self):  # -> pandas.DataFrame (pandas is imported only here)
        """The points as a pandas DataFrame, one row per (frequency, level).

        Returns
        -------
        pandas.DataFrame
            The per-point fields of :meth:`to_dict`, nested ones flattened with the channel last
            (``error_pct_a_v_edge``, ``h3_pct_a_h_center``); units are in the column names
            (``_hz``, ``_pct``, ``_deg``, ``_m``, ``_mps2``, ``_V``) and in ``df.attrs["units"]``.
            Missing values (contact, not solved) are NaN.

        """
        import pandas as pd

        rows = []
        for p in self.to_dict()["points"]:
            row = {}
            for k, v in p.items():
                if k == "harmonics_pct":
                    for c, h in v.items():
                        row[f"h2_pct_{c}"] = None if h is None else h["h2"]
                        row[f"h3_pct_{c}"] = None if h is None else h["h3"]
                elif isinstance(v, dict):
                    row.update({f"{k}_{c}": x for c, x in v.items()})
                else:
                    row[k] = v
            rows.append(row)
        frame = pd.DataFrame(rows)
        suffix = {"_hz": "Hz", "_pct": "%", "_deg": "deg", "_m": "m", "_mps2": "m/s^2", "_V": "V"}
        frame.attrs["units"] = {c: u for c in frame.columns for s, u in suffix.items() if c.endswith(s) or f"{s}_" in c}
        frame.attrs["units"].update({"level": "1", "floquet_max": "1"})
        return frame


def _positive(name: str, values: float | Sequence[float]) -> tuple[float, ...]:
    if isinstance(values, (int, float, np.number)):  # one point: a scalar where a list is expected
        values = [values]
    out = []
    for v in values:
        try:
            x = float(v)
        except (TypeError, ValueError):
            x = float("nan")
        if not np.isfinite(x) or x <= 0:
            raise InputError(f"{name}: every value must be a positive number, got {v!r}; expected e.g. {name}=1,5,10.")
        out.append(x)
    if not out:
        raise InputError(f"{name}: give at least one positive number.")
    return tuple(out)


class _Model:
    """The functions and scales of one plant that the point solver needs (internal)."""

    def __init__(self, plant: Plant, lin: Linear, drive_input: str, contact_fraction: float) -> None:
        self.plant, self.lin = plant, lin
        self.n = plant.n_dof
        # drive direction over the inputs: one axis, or both in phase with the same amplitude
        self.direction = np.zeros(len(lin.inputs))
        for name in lin.inputs if drive_input == DRIVE_BOTH else (drive_input,):
            self.direction[lin.input(name)] = 1.0
        self.film_rows = plant.film_rows
        self.film_names = tuple(c.name for c in plant.films)
        self.threshold = contact_fraction * plant.h0
        self.sensor_rows = {name: row for name, row in plant.sensors.items()}
        # states are deviations from the equilibrium x0 (zero unless a preload effect shifts it)
        self.x0 = np.asarray(plant.x0, dtype=float)
        self.q0 = self.x0[: self.n]

        # rhs is the single source of truth; its batched twin is used only where it agrees
        rng = np.random.default_rng(0)
        nx = lin.A.shape[0]
        xs = (
            rng.standard_normal((nx, 4)) * np.r_[np.full(2 * self.n, 0.2 * plant.h0), np.ones(nx - 2 * self.n)][:, None]
        )
        es = rng.standard_normal((len(lin.inputs), 4))
        xs = xs + self.x0[:, None]
        ref = np.array([rhs(plant, xs[:, k], es[:, k]) for k in range(4)]).T
        diff = np.abs(rhs_many(plant, xs, es) - ref).max(axis=1)
        self.batched = bool(np.all(diff <= 1e-12 * np.abs(ref).max(axis=1) + 1e-300))

    def fun(self, x: np.ndarray, e: np.ndarray) -> np.ndarray:
        """The nonlinear right-hand side :func:`xtalk.machine.model.rhs` at one state deviation x."""
        return rhs(self.plant, self.x0 + x, e)

    def fun_many(self, x: np.ndarray, e: np.ndarray) -> np.ndarray:
        """:func:`xtalk.machine.model.rhs` at many state deviations (columns)."""
        xa = x + self.x0[:, None]
        if self.batched:
            return rhs_many(self.plant, xa, e)
        return np.array([rhs(self.plant, xa[:, k], e[:, k]) for k in range(x.shape[1])]).T

    def closing(self, q: np.ndarray) -> np.ndarray:
        """Closing displacement of every film pair at coordinate deviations q (rows of samples) [m]."""
        return (np.atleast_2d(q)[:, : self.n] + self.q0) @ self.film_rows.T

    def guard(self, x: np.ndarray) -> bool:
        return bool(np.max(np.abs(self.closing(x))) > 1.5 * self.plant.h0)

    def touch(self, x: np.ndarray) -> float:
        """Smallest film gap minus the contact threshold at one state [m]."""
        return self.plant.h0 - float(np.max(np.abs(self.closing(x)))) - self.threshold

    def e_amp(self, drive_V: float) -> np.ndarray:
        return drive_V * self.direction

    def linear_state(self, omega: float, drive_V: float) -> np.ndarray:
        """Complex state amplitude of the linear model (``x = Re(X exp(j omega t))``)."""
        nx = self.lin.A.shape[0]
        b = self.lin.B @ self.e_amp(drive_V) * -1j  # sin(omega t) = Re(-j exp(j omega t))
        return np.linalg.solve(1j * omega * np.eye(nx) - self.lin.A, b)

    def scale(self, omega: float, drive_V: float) -> np.ndarray:
        amp = np.abs(self.linear_state(omega, drive_V))
        n = self.n
        floor = np.empty_like(amp)
        for part in (slice(0, n), slice(n, 2 * n), slice(2 * n, None)):  # positions, velocities, currents
            floor[part] = SCALE_FLOOR * amp[part].max()
        return np.maximum(amp, floor) + 1e-300

    def gap(self, x: np.ndarray) -> tuple[float, str]:
        d = np.abs(self.closing(x))
        k = int(np.argmax(d.max(axis=0)))
        return float(self.plant.h0 - d[:, k].max()), self.film_names[k]

    def outputs(self, xdot: np.ndarray) -> dict[str, np.ndarray]:
        n = self.n
        return {name: xdot[:, n : 2 * n] @ row for name, row in self.sensor_rows.items()}


def _steady(model: _Model, omega: float, drive_V: float, x0: np.ndarray | None) -> Periodic:
    """Collocation with adaptive samples per period until the spectral tail is negligible."""
    m = SAMPLES if x0 is None else x0.shape[0]
    scale = model.scale(omega, drive_V)
    while True:
        sol = periodic(model.fun_many, model.lin.A, omega, model.e_amp(drive_V), scale, x0, m, model.guard)
        tail = 0.0
        for y in model.outputs(sol.xdot).values():
            spec = np.abs(np.fft.rfft(y)) ** 2
            tail = max(tail, spec[m // 4 :].sum() / max(spec.sum(), 1e-300))
        if tail < TAIL_TOL or m >= MAX_SAMPLES:
            return sol
        x0 = _resample(sol.x, 2 * m)
        m *= 2


def _resample(x: np.ndarray, m: int) -> np.ndarray:
    """Fourier interpolation of one period's samples to ``m`` samples."""
    return np.fft.irfft(np.fft.rfft(x, axis=0), n=m, axis=0) * (m / x.shape[0])


def integrate(
    fun: Fun,
    x0: np.ndarray,
    omega: float,
    e_amp: np.ndarray,
    periods: int,
    scale: np.ndarray,
    event: Callable[[np.ndarray], float] | None = None,
    rtol: float = 1e-10,
    ramp: tuple[float, int] | None = None,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Explicit time integration (DOP853) of ``x' = fun(x, e_amp sin(omega t))`` from t = 0.

    Parameters
    ----------
    fun : callable
        Right-hand side ``fun(x, e) -> x'`` for one state vector.
    x0 : numpy.ndarray
        State at t = 0 [state units].
    omega : float
        Drive angular frequency [rad/s].
    e_amp : numpy.ndarray
        Drive amplitude of each input [V].
    periods : int
        Whole drive periods to integrate [1].
    scale : numpy.ndarray
        State amplitude scale; the absolute tolerance is 1e-10 of it [state units].
    event : callable, optional
        ``event(x)``; the integration stops where it crosses zero (e.g. a film gap reaching the
        contact threshold).
    rtol : float
        Relative tolerance; the absolute one is ``rtol`` times ``scale`` [1].
    ramp : (float, int), optional
        ``(start, periods)``: the drive amplitude rises linearly from ``start * e_amp`` to
        ``e_amp`` over the first ``periods`` periods, as an operator raises the level.

    Returns
    -------
    t : numpy.ndarray
        ``SAMPLES`` instants per period [s] (up to the event, if one stopped the run; the event
        instant is then the last).
    x : numpy.ndarray
        States at ``t``, shape (len(t), n_states) [state units].
    stopped : bool
        True if the event stopped the integration.

    """
    period = 2 * np.pi / omega
    t_eval = np.arange(periods * SAMPLES + 1) * period / SAMPLES

    def f(t: float, x: np.ndarray) -> np.ndarray:
        if ramp is None:
            return fun(x, e_amp * np.sin(omega * t))
        gain = ramp[0] + (1.0 - ramp[0]) * min(t / (ramp[1] * period), 1.0)
        return fun(x, gain * e_amp * np.sin(omega * t))

    events = None
    if event is not None:

        def stop(t: float, x: np.ndarray) -> float:
            return event(x)

        stop.terminal = True  # type: ignore[attr-defined]
        events = [stop]
    sol = solve_ivp(
        f, (0.0, t_eval[-1]), x0, method="DOP853", t_eval=t_eval, rtol=rtol, atol=rtol * scale, events=events
    )
    stopped = bool(events is not None and sol.t_events[0].size > 0)
    if stopped:  # end the record with the state at the event
        return np.append(sol.t, sol.t_events[0][0]), np.vstack([sol.y.T, sol.y_events[0][0]]), True
    return sol.t, sol.y.T, False


def _point(
    model: _Model,
    e_d: float,
    freq_hz: float,
    level: float,
    steady: Periodic | None,
    method: str,
    floquet_max: float = float("nan"),
    film: str = "",
) -> Point:
    omega = 2 * np.pi * freq_hz
    drive_V = level * e_d
    lin_y = {
        c: complex(frf(model.lin, np.array([omega]))[0, model.lin.output(c)] @ model.e_amp(drive_V) * -1j)
        for c in model.sensor_rows
    }
    if steady is None:  # contact reached in the time domain
        return Point(
            freq_hz, level, drive_V, True, True, True, model.threshold, film, lin_y, {}, {}, {}, {}, method, None
        )
    gap, film = model.gap(steady.x)
    ys = model.outputs(steady.xdot)
    nl, err, phase, harm = {}, {}, {}, {}
    ref = max(abs(v) for v in lin_y.values())
    spectra = {c: harmonics(y) for c, y in ys.items()}
    ref_nl = max(abs(h[0]) for h in spectra.values())
    for c, (y1, y2, y3) in spectra.items():
        nl[c] = complex(y1)
        err[c] = float(abs(abs(y1) - abs(lin_y[c])) / max(abs(lin_y[c]), ERROR_FLOOR * ref))
        phase[c] = float(np.degrees(np.angle(y1 / lin_y[c]))) if abs(lin_y[c]) > 0 else 0.0
        den = max(abs(y1), ERROR_FLOOR * ref_nl, 1e-300)
        harm[c] = (float(abs(y2) / den), float(abs(y3) / den))
    contact = gap < model.threshold
    return Point(
        freq_hz,
        level,
        drive_V,
        True,
        True,
        contact,
        gap,
        film,
        lin_y,
        nl,
        err,
        phase,
        harm,
        steady.method,
        steady,
        floquet_max,
    )


def _not_solved(model: _Model, e_d: float, freq_hz: float, level: float, contact: bool, method: str) -> Point:
    p = _point(model, e_d, freq_hz, level, None, method)
    return Point(
        freq_hz, level, p.drive_V, False, False, contact, float("nan"), "", p.linear, {}, {}, {}, {}, method, None
    )


def _branch(model: _Model, e_d: float, freq_hz: float, levels: Sequence[float]) -> list[Point]:
    """Continuation over ascending levels at one frequency."""
    omega = 2 * np.pi * freq_hz
    points: list[Point] = []
    last: Periodic | None = None
    last_level = 0.0
    contact = False
    for level in levels:
        if contact:
            points.append(_not_solved(model, e_d, freq_hz, level, True, "above contact level"))
            continue
        sol, mu, how = _continue(model, e_d, omega, last, last_level, level)
        if sol is None and how.startswith("contact"):
            points.append(_point(model, e_d, freq_hz, level, None, "time-domain", film=how.split(":")[1]))
            contact = True
            continue
        if sol is None:
            points.append(_not_solved(model, e_d, freq_hz, level, False, how))
            continue
        p = _point(model, e_d, freq_hz, level, sol, sol.method, mu)
        points.append(p)
        contact = p.contact
        last, last_level = sol, level
    return points


def _steady_stable(model: _Model, omega: float, drive_V: float, x0: np.ndarray | None) -> tuple[Periodic, float]:
    """A periodic steady state and its largest Floquet multiplier; raises _Unstable if it exceeds 1."""
    sol = _steady(model, omega, drive_V, x0)
    mu = float(np.abs(floquet(model.fun_many, sol, model.scale(omega, drive_V))).max())
    if mu > 1.0 + FLOQUET_MARGIN:
        raise _Unstable(sol)
    return sol, mu


def _continue(
    model: _Model, e_d: float, omega: float, last: Periodic | None, last_level: float, level: float, depth: int = 0
) -> tuple[Periodic | None, float, str]:
    """Solve at ``level`` from the solution at ``last_level``; halve the step, then try the time domain.

    Returns the steady state (or None), its largest Floquet multiplier, and why it is None.
    """
    x0 = None if last is None else last.x * (level / last_level)
    unstable: Periodic | None = None
    try:
        return (*_steady_stable(model, omega, level * e_d, x0), "")
    except _Unstable as exc:
        unstable = exc.sol
    except NoSteadyState:
        pass
    if unstable is None and depth < 4:
        mid = last_level + 0.5 * (level - last_level)
        sol, _, _ = _continue(model, e_d, omega, last, last_level, mid, depth + 1)
        if sol is not None:
            sol2, mu, how = _continue(model, e_d, omega, sol, mid, level, depth + 1)
            if sol2 is not None or how.startswith("contact"):
                return sol2, mu, how
    if depth > 0:
        return None, float("nan"), "no convergence"
    # time domain: find the attractor (or contact) — from the last periodic state with the drive
    # ramped up, or just off an unstable orbit — then polish it by the collocation
    if unstable is not None:
        x_start, ramp = unstable.x[0] * (1 + 1e-3), None
    else:
        x_start = np.zeros(model.lin.A.shape[0]) if last is None else last.x[0]
        ramp = (last_level / level, RAMP_PERIODS)
    periods = int(np.clip(np.ceil(FALLBACK_SECONDS * omega / (2 * np.pi)), RAMP_PERIODS, FALLBACK_PERIODS))
    for _ in range(FALLBACK_ROUNDS):
        _, xs, hit = integrate(
            model.fun,
            x_start,
            omega,
            model.e_amp(level * e_d),
            periods,
            model.scale(omega, level * e_d),
            model.touch,
            rtol=1e-7,
            ramp=ramp,
        )
        if hit:
            return None, float("nan"), "contact:" + model.gap(xs[-1:])[1]
        x_start, ramp = xs[-1], None
        try:
            sol, mu = _steady_stable(model, omega, level * e_d, xs[-SAMPLES - 1 : -1])
        except (NoSteadyState, _Unstable):
            continue  # transients not yet decayed: integrate on
        method = f"time-domain+{sol.method}"
        return Periodic(sol.omega, sol.t, sol.x, sol.xdot, sol.e, method, sol.iterations, sol.residual), mu, ""
    return None, float("nan"), f"no stable steady state after {FALLBACK_ROUNDS * periods} periods"


def spot_check(plant: Plant, point: Point, drive_input: str = "e_h", periods: int = 3) -> SpotCheck:
    """Confirm a periodic steady state by explicit time integration of :func:`xtalk.machine.model.rhs`.

    Integrates ``periods`` whole periods (DOP853, rtol 1e-10) from the collocation state at
    t = 0 and compares the last period with the collocation samples.

    Parameters
    ----------
    plant : Plant
        The plant the point was computed for.
    point : Point
        A converged point (with its ``steady`` state).
    drive_input : str
        Driven input: ``e_h``, ``e_v`` or ``both``.
    periods : int
        Whole periods to integrate [1].

    """
    if point.steady is None:
        raise ValueError("spot_check: the point has no periodic steady state (contact or not solved)")
    model = _Model(plant, linearize(plant), drive_input, CONTACT_FRACTION)
    return _spot(model, point, periods)


def _spot(model: _Model, point: Point, periods: int) -> SpotCheck:
    st = point.steady
    if st is None:
        raise ValueError("spot_check: the point has no periodic steady state (contact or not solved)")
    omega = st.omega
    x_hb = _resample(st.x, SAMPLES)
    t, xs, _ = integrate(
        model.fun, st.x[0], omega, model.e_amp(point.drive_V), periods, model.scale(omega, point.drive_V)
    )
    last = xs[-SAMPLES - 1 : -1]
    scale = np.abs(x_hb).max(axis=0) + 1e-300
    scale = np.maximum(scale, 1e-6 * scale.max())
    deviation = float(np.max(np.abs(last - x_hb) / scale))
    e_amp = model.e_amp(point.drive_V)
    xdot = model.fun_many(xs.T, np.outer(e_amp, np.sin(omega * t))).T
    ys = model.outputs(xdot)
    fund = {}
    ref = max(abs(v) for v in point.nonlinear.values())
    for c, y in ys.items():
        y_td = harmonics(y[-SAMPLES - 1 : -1])[0]
        den = max(abs(point.nonlinear[c]), ERROR_FLOOR * ref, 1e-300)
        fund[c] = float(100 * abs(y_td - point.nonlinear[c]) / den)
    return SpotCheck(point.freq_hz, point.level, periods, deviation, fund, t, ys)


def check(
    model: Case | Plant,
    freqs_hz: float | Sequence[float],
    levels: float | Sequence[float] = LEVELS,
    drive_input: str = "e_h",
    contact_fraction: float = CONTACT_FRACTION,
    spot: bool = True,
    spot_at: tuple[float, float] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Check:
    """Nonlinear check of a case over drive frequencies and levels.

    Parameters
    ----------
    model : Case or Plant
        The case, or its assembled plant. A ``control.StateSpace`` is refused: it is linear and
        has no Eq. (2) film law to check against.
    freqs_hz : float or sequence of float
        Drive frequencies, positive [Hz].
    levels : float or sequence of float
        Drive levels as multiples of the case's ``drive.level`` e_d, positive [1].
    drive_input : str
        Driven input: ``e_h``, ``e_v`` or ``both`` (in phase, same amplitude).
    contact_fraction : float
        Film gap below which a film counts as contact, as a fraction of h0 (0 < value < 1) [1].
    spot : bool
        Confirm one point in the time domain: ``spot_at`` if given, else the point with the
        largest error without contact.
    spot_at : (float, float), optional
        (frequency [Hz], level [1]) of the spot check; must be on the grid.
    progress : callable, optional
        Called as ``progress(done, total)`` after each frequency's points.

    Returns
    -------
    Check
        Every point, the validity envelope (:meth:`Check.valid_up_to`) and the spot check.

    """
    freqs = _positive("freqs", freqs_hz)
    levs = tuple(sorted(set(_positive("levels", levels))))
    if drive_input not in DRIVES:
        raise InputError(f"drive: expected one of {', '.join(DRIVES)}, got {drive_input!r}.")
    if not 0 < contact_fraction < 1:
        raise InputError(f"contact fraction: expected a number between 0 and 1, got {contact_fraction!r}.")
    if spot_at is not None and not (np.isclose(freqs, spot_at[0]).any() and np.isclose(levs, spot_at[1]).any()):
        raise InputError(
            f"spot point (--at) {spot_at[0]:g} Hz, level {spot_at[1]:g} is not on the grid; expected one of the "
            "given frequencies and levels."
        )
    plant = as_plant(model, "check")
    case = plant.case
    lin = linearize(plant)
    model = _Model(plant, lin, drive_input, contact_fraction)
    e_d = case["drive.level"]
    points: list[Point] = []
    total = len(freqs) * len(levs)
    for f in freqs:
        points += _branch(model, e_d, f, levs)
        if progress is not None:
            progress(len(points), total)
    sc = None
    candidates = [p for p in points if p.steady is not None and not p.contact]
    if spot_at is not None:
        chosen = [p for p in points if np.isclose(p.freq_hz, spot_at[0]) and np.isclose(p.level, spot_at[1])]
        candidates = [p for p in chosen if p.steady is not None and not p.contact]
    if spot and candidates:
        sc = _spot(model, max(candidates, key=lambda p: p.max_error), periods=3)
    return Check(
        case.name,
        case.heading,
        drive_input,
        e_d,
        plant.h0,
        contact_fraction,
        freqs,
        levs,
        tuple(model.sensor_rows),
        tuple(points),
        sc,
    )


@dataclass(frozen=True)
class TimeHistory:
    """Linear and nonlinear steady-state histories at one point, for plotting.

    Attributes
    ----------
    freq_hz, level : float
        The point [Hz], [1].
    t : numpy.ndarray
        Time over the shown periods [s].
    linear, nonlinear : dict
        Channel -> acceleration history [m/s^2].
    gap : numpy.ndarray
        Smallest film gap over all films at each instant (nonlinear) [m].
    h0 : float
        Initial film thickness [m].
    spot_t : numpy.ndarray or None
        Time of the time-domain spot check, if it was at this point [s].
    spot : dict or None
        Channel -> time-domain spot-check history [m/s^2].

    """

    freq_hz: float
    level: float
    t: np.ndarray
    linear: dict[str, np.ndarray]
    nonlinear: dict[str, np.ndarray]
    gap: np.ndarray
    h0: float
    spot_t: np.ndarray | None
    spot: dict[str, np.ndarray] | None


def time_history(result: Check, plant: Plant, point: Point, periods: int = 2, samples: int = 256) -> TimeHistory:
    """Linear vs nonlinear output histories over ``periods`` periods at a solved point.

    The nonlinear history is the Fourier interpolation of the periodic steady state; the linear
    one is ``Re(Y exp(j omega t))`` of the linear prediction (same phase reference, t = 0 at a
    rising zero of the drive).

    Parameters
    ----------
    result : Check
        The check the point belongs to.
    plant : Plant
        The plant checked.
    point : Point
        A solved point of ``result``.
    periods : int
        Periods to show.
    samples : int
        Samples per period.

    """
    if point.steady is None:
        raise ValueError("time_history: the point has no periodic steady state (contact or not solved)")
    model = _Model(plant, linearize(plant), result.drive_input, result.contact_fraction)
    omega = 2 * np.pi * point.freq_hz
    xdot = _resample(point.steady.xdot, samples)
    x = _resample(point.steady.x, samples)
    t1 = np.arange(samples) * (2 * np.pi / omega) / samples
    t = np.concatenate([t1 + k * 2 * np.pi / omega for k in range(periods)])
    ys = {c: np.tile(y, periods) for c, y in model.outputs(xdot).items()}
    lin = {c: (point.linear[c] * np.exp(1j * omega * t)).real for c in ys}
    gap = np.tile(plant.h0 - np.max(np.abs(model.closing(x)), axis=1), periods)
    spot_t = spot = None
    s = result.spot
    if s is not None and np.isclose(s.freq_hz, point.freq_hz) and np.isclose(s.level, point.level):
        spot_t, spot = s.t, s.outputs
    return TimeHistory(point.freq_hz, point.level, t, lin, ys, gap, plant.h0, spot_t, spot)


def linear_periodic(lin: Linear, omega: float, e_amp: np.ndarray, samples: int = SAMPLES) -> Periodic:
    """The linear model ``A x + B e`` through the same collocation (a self-check of the machinery).

    Parameters
    ----------
    lin : Linear
        Linear model.
    omega : float
        Drive angular frequency [rad/s].
    e_amp : numpy.ndarray
        Drive amplitude of each input [V].
    samples : int
        Samples per period [1].

    """
    nx = lin.A.shape[0]
    x1 = np.linalg.solve(1j * omega * np.eye(nx) - lin.A, lin.B @ e_amp * -1j)
    scale = np.maximum(np.abs(x1), 1e-9 * np.abs(x1).max())

    def fun(x: np.ndarray, e: np.ndarray) -> np.ndarray:
        return lin.A @ x + lin.B @ e

    return periodic(fun, lin.A, omega, e_amp, scale, x0=np.zeros((samples, nx)), samples=samples)
