"""Limit cycles: is the tail of a response a sustained oscillation, and what are its figures?

With dry friction and integral action a loop may have no asymptotically
stable equilibrium: a PID whose joint sticks winds its integrator up until
the joint breaks away, slips past the set point, sticks again and winds back
("hunting"). Its response ends in a periodic orbit, not at rest.
:func:`limit_cycle` reads that from a simulated response;
:func:`describing_function_pid` is the classical describing-function
prediction for a PID on one joint with Coulomb (and Stribeck) friction, to
compare with it.

How the detector decides (per signal, over the response's tail):

1. the amplitude is half the peak-to-peak range; at or below ``atol`` the
   signal is at rest;
2. the period: the tail resampled on a uniform grid and detrended (its mean
   removed), the first peak of its normalised autocorrelation that reaches
   nine tenths of the highest one beyond the first zero crossing gives a
   first estimate ``P0``, refined to a fraction of a sample by minimising the
   mismatch ``mean (x(t + m P) - x(t))^2`` over the largest whole number ``m``
   of periods the tail holds (the error of one period is that of ``m P``
   divided by ``m``); the relative root-mean-square mismatch at the optimum
   is the signal's ``periodicity`` (0 for an exact periodic orbit);
3. sustained, not converging: the amplitude over the tail's last third is at
   least ``decay`` times that over its first third (and growing if the first
   third's is less than ``decay`` times the last's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import minimize_scalar

if TYPE_CHECKING:
    import control as ct

__all__ = ["DescribingFunctionCycle", "LimitCycle", "describing_function_pid", "limit_cycle"]

STATUSES = ("rest", "converging", "oscillating", "growing", "aperiodic")
"""What the tail of one signal does, as :attr:`LimitCycle.status` says."""

_MAX_GRID = 1 << 16


@dataclass(frozen=True)
class LimitCycle:
    """What the tail of a response does, per signal: from :func:`limit_cycle`.

    Attributes
    ----------
    oscillating : bool
        Whether some signal oscillates in a sustained, periodic way (a limit
        cycle rather than convergence to rest).
    period : float
        The period of the orbit, s: that of the oscillating signal with the
        largest amplitude (NaN when none oscillates).
    labels : tuple of str
        The signals analysed (``"q[0]"``, ...).
    amplitude : tuple of float
        Half the peak-to-peak range of each signal over the tail (its units).
    periods : tuple of float
        Each signal's period, s (NaN where it has none).
    centre : tuple of float
        The middle of each signal's range over the tail.
    periodicity : tuple of float
        Each signal's root-mean-square mismatch between the tail and itself
        shifted by whole periods, relative to its amplitude (0: exactly
        periodic; NaN where there is no period).
    decay_ratio : tuple of float
        Amplitude over the tail's last third divided by that over its first.
    residual : tuple of float
        Half the peak-to-peak range of each signal over the tail's last third:
        what is left of a motion that converges.
    status : tuple of str
        Each signal's verdict, one of ``"rest"``, ``"converging"``,
        ``"oscillating"``, ``"growing"``, ``"aperiodic"``.
    tail : tuple of float
        The times analysed, ``(start, end)``, s.
    message : str
        The verdict in words.
    """

    oscillating: bool
    period: float
    labels: tuple[str, ...]
    amplitude: tuple[float, ...]
    periods: tuple[float, ...]
    centre: tuple[float, ...]
    periodicity: tuple[float, ...]
    decay_ratio: tuple[float, ...]
    residual: tuple[float, ...]
    status: tuple[str, ...]
    tail: tuple[float, float]
    message: str

    def __getitem__(self, label: str) -> dict[str, Any]:
        """One signal's figures by label: ``cycle["q[1]"]["amplitude"]``."""
        if label not in self.labels:
            raise KeyError(f"no signal {label!r}; have {list(self.labels)}")
        i = self.labels.index(label)
        return {
            "amplitude": self.amplitude[i],
            "period": self.periods[i],
            "centre": self.centre[i],
            "periodicity": self.periodicity[i],
            "decay_ratio": self.decay_ratio[i],
            "residual": self.residual[i],
            "status": self.status[i],
        }


def _signals(response: Any, signals: Any) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The time vector, the signals' values (k, N) and their labels."""
    t = np.asarray(getattr(response, "time", None), dtype=float)
    if t.ndim != 1 or t.size < 8 or not np.all(np.diff(t) > 0):
        raise ValueError(
            f"response must have a strictly increasing time vector of at least 8 samples, "
            f"got shape {t.shape}"
        )
    y = np.atleast_2d(np.asarray(response.outputs, dtype=float))
    labels = list(getattr(response, "output_labels", None) or [f"y[{i}]" for i in range(len(y))])
    if signals is None:
        chosen = [lab for lab in labels if lab.startswith("q[")] or labels
    else:
        chosen = [signals] if isinstance(signals, str) else list(signals)
        unknown = [s for s in chosen if s not in labels]
        if unknown or not chosen:
            raise ValueError(
                f"signals must be output labels of the response {labels}, got {signals!r}"
            )
    return t, y[[labels.index(s) for s in chosen]], chosen


def _first_period(x: np.ndarray, dt: float, min_cycles: int) -> float:
    """The first estimate of the period from the autocorrelation (NaN if none)."""
    y = x - x.mean()
    n = y.size
    f = np.fft.rfft(y, 2 * n)
    r = np.fft.irfft(f * np.conj(f))[:n]
    if r[0] <= 0:
        return math.nan
    r = r / (r[0] * (n - np.arange(n)) / n)  # unbiased, 1 at lag 0
    top = n // min_cycles
    below = np.flatnonzero(r[1:top] < 0)
    if below.size == 0:
        return math.nan
    start = below[0] + 1
    seg = r[start:top]
    peaks = np.flatnonzero((seg[1:-1] >= seg[:-2]) & (seg[1:-1] > seg[2:])) + 1
    if peaks.size == 0:
        return math.nan
    best = seg[peaks].max()
    if best < 0.5:
        return math.nan
    k = start + int(peaks[np.argmax(seg[peaks] >= 0.9 * best)])
    a, b, c = r[k - 1], r[k], r[k + 1]
    shift = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c != 0 else 0.0
    return (k + shift) * dt


def _refine(t: np.ndarray, x: np.ndarray, p0: float, dt: float) -> tuple[float, float]:
    """The period refined over one period and then over the most whole periods the tail
    holds, and the relative rms mismatch of the tail with itself shifted by them."""
    m = max(1, int((t[-1] - t[0]) / p0) - 1)
    period, fun = p0, 0.0
    for cycles, width in ((1, 0.05 * p0), (m, max(4 * dt, 0.02 * p0))):
        grid = np.linspace(t[0], t[-1] - cycles * period - width, max(256, min(_MAX_GRID, x.size)))
        base = np.interp(grid, t, x)

        def mismatch(shift: float) -> float:
            return float(np.mean((np.interp(grid + shift, t, x) - base) ** 2))  # noqa: B023

        centre = cycles * period
        best = minimize_scalar(
            mismatch, bounds=(centre - width, centre + width), method="bounded",
            options={"xatol": 1e-12},
        )  # fmt: skip
        period, fun = float(best.x) / cycles, float(best.fun)
    amp = 0.5 * (x.max() - x.min())
    return period, math.sqrt(max(fun, 0.0)) / amp


def _one(t: np.ndarray, x: np.ndarray, atol: float, min_cycles: int, decay: float) -> tuple:
    """(amplitude, period, centre, periodicity, decay ratio, residual, status) of one
    signal."""
    amp, centre = 0.5 * float(x.max() - x.min()), 0.5 * float(x.max() + x.min())
    thirds = np.array_split(x, 3)
    first, last = (0.5 * float(s.max() - s.min()) for s in (thirds[0], thirds[-1]))
    if amp <= atol:
        return amp, math.nan, centre, math.nan, 1.0, last, "rest"
    ratio = last / first if first > 0 else math.inf
    grid = np.linspace(t[0], t[-1], int(min(_MAX_GRID, max(2048, x.size))))
    dt = grid[1] - grid[0]
    p0 = _first_period(np.interp(grid, t, x), dt, min_cycles)
    if math.isnan(p0):
        status = "converging" if ratio < decay else "aperiodic"
        return amp, math.nan, centre, math.nan, ratio, last, status
    period, periodicity = _refine(t, x, p0, dt)
    if ratio < decay:
        status = "converging"
    elif ratio * decay > 1:
        status = "growing"
    else:
        status = "oscillating" if periodicity <= 0.1 else "aperiodic"
    return amp, period, centre, float(periodicity), ratio, last, status


def limit_cycle(
    response: ct.TimeResponseData,
    *,
    signals: str | list[str] | None = None,
    tail: float = 0.5,
    atol: float = 1e-6,
    min_cycles: int = 3,
    decay: float = 0.9,
) -> LimitCycle:
    """Whether a response ends in a sustained oscillation, with its amplitude and period.

    Parameters
    ----------
    response : control.TimeResponseData
        A simulated response (:func:`~controlarm.simulate`), long enough that
        its tail holds at least ``min_cycles`` periods of the orbit.
    signals : str or list of str, optional
        Output labels to analyse; default every joint position ``q[i]``
        (every output when there is none).
    tail : float
        Fraction of the response's duration, at its end, analysed (0 < tail
        <= 1; default the second half).
    atol : float
        Amplitude (half peak-to-peak, in the signal's units) at or below which
        a signal is at rest (default 1e-6).
    min_cycles : int
        Periods the tail must hold for one to be found (>= 2; default 3).
    decay : float
        Amplitude ratio of the tail's last third to its first below which
        the signal is converging (and above whose inverse it is growing);
        in (0, 1), default 0.9.

    Returns
    -------
    LimitCycle
        ``oscillating``, the orbit's ``period``, and per signal its
        ``amplitude``, ``periods``, ``centre``, ``periodicity``,
        ``decay_ratio``, ``residual`` and ``status``.

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> from controlarm.analysis import limit_cycle
    >>> t = np.linspace(0, 20, 2001)
    >>> y = np.vstack([0.1 * np.sin(2 * np.pi * t / 1.5), np.exp(-2 * t)])
    >>> resp = ct.TimeResponseData(t, y, issiso=False, output_labels=["q[0]", "q[1]"])
    >>> cycle = limit_cycle(resp)
    >>> cycle.oscillating, round(cycle.period, 6), round(cycle.amplitude[0], 4), cycle.status
    (True, 1.5, 0.1, ('oscillating', 'rest'))
    """
    if not (isinstance(tail, int | float) and 0 < tail <= 1):
        raise ValueError(f"tail must be a fraction in (0, 1], got {tail!r}")
    if not (isinstance(atol, int | float) and atol >= 0):
        raise ValueError(f"atol must be a non-negative number, got {atol!r}")
    if not (isinstance(min_cycles, int) and min_cycles >= 2):
        raise ValueError(f"min_cycles must be an integer >= 2, got {min_cycles!r}")
    if not (isinstance(decay, int | float) and 0 < decay < 1):
        raise ValueError(f"decay must be in (0, 1), got {decay!r}")
    t, y, labels = _signals(response, signals)
    keep = t >= t[-1] - tail * (t[-1] - t[0])
    if np.count_nonzero(keep) < 8:
        raise ValueError(f"the tail ({tail!r} of the response) holds fewer than 8 samples")
    tt = t[keep]
    rows = [_one(tt, row[keep], float(atol), min_cycles, float(decay)) for row in y]
    amp, per, cen, perio, ratio, resid, status = (tuple(col) for col in zip(*rows, strict=True))
    osc = [i for i, s in enumerate(status) if s == "oscillating"]
    period = per[max(osc, key=lambda i: amp[i])] if osc else math.nan
    if osc:
        message = f"limit cycle: period {period:.6g} s, " + ", ".join(
            f"{labels[i]} amplitude {amp[i]:.3g}" for i in osc
        )
    else:
        message = "no sustained oscillation: " + ", ".join(
            f"{lab} {s}" for lab, s in zip(labels, status, strict=True)
        )
    return LimitCycle(
        bool(osc), float(period), tuple(labels), amp, per, cen, perio, ratio, resid, status,
        (float(tt[0]), float(tt[-1])), message,
    )  # fmt: skip


@dataclass(frozen=True)
class DescribingFunctionCycle:
    """The describing-function prediction of :func:`describing_function_pid`.

    Attributes
    ----------
    exists : bool
        Whether the harmonic balance ``1 + N(A, w) G(jw) = 0`` has a solution.
    amplitude : float
        The predicted position amplitude ``A``, rad (NaN without a solution).
    frequency : float
        The balance's frequency ``w = sqrt(k / J)``, rad/s (the only one at
        which ``G(jw)`` is real).
    period : float
        ``2 pi / w``, s.
    velocity_amplitude : float
        ``A w``, rad/s.
    gain : float
        The friction's describing function needed for the balance,
        ``N* = J ki / k - kd - b``, N m s/rad (a solution needs ``N* > 0``).
    stable : bool
        Whether the predicted cycle attracts nearby amplitudes (Loeb's
        criterion); never, for this model (see :func:`describing_function_pid`).
    linear_stable : bool
        Whether the loop without dry friction is stable, ``(kd + b) k > J ki``.
    model : str
        The model and the balance in words.
    message : str
        The verdict in words.
    """

    exists: bool
    amplitude: float
    frequency: float
    period: float
    velocity_amplitude: float
    gain: float
    stable: bool
    linear_stable: bool
    model: str
    message: str


def _df_friction(v: float, coulomb: float, static: float, vs: float) -> float:
    """The describing function of ``(F_c + (F_s - F_c) exp(-(v/v_s)^2)) sign(v)`` at the
    velocity amplitude ``v``: ``4 / (pi v)`` times the dry level averaged over a
    half-period with weight ``sin``."""
    theta = np.linspace(0.0, 0.5 * np.pi, 2049)
    stribeck = np.exp(-((v * np.sin(theta) / vs) ** 2)) * np.sin(theta)
    avg = float(np.sum((stribeck[1:] + stribeck[:-1]) * np.diff(theta)) / 2)
    return 4.0 / (np.pi * v) * (coulomb + (static - coulomb) * avg)


def describing_function_pid(
    inertia: float,
    kp: float,
    ki: float,
    kd: float,
    coulomb: float,
    *,
    static: float | None = None,
    stribeck_velocity: float = 0.1,
    stiffness: float = 0.0,
    viscous: float = 0.0,
) -> DescribingFunctionCycle:
    """The describing-function prediction of a PID's limit cycle on a joint with dry friction.

    Model: one joint of inertia ``J``, linearised about its set point (the
    gravity torque's slope ``stiffness`` added to ``kp``: ``k = kp + k_g``),
    under the PID with derivative on the measurement and viscous friction
    ``b``; ``q`` the deviation from the set point::

        J q'' + (kd + b) q' + k q + ki int q = -f(q'),
        f(v) = (F_c + (F_s - F_c) exp(-(v / v_s)^2)) sign(v).

    The friction acts on the velocity through ``G(s) = s^2 / (J s^3 + (kd +
    b) s^2 + k s + ki)``; its describing function at the velocity amplitude
    ``V = A w`` is ``N = 4 F_c / (pi A w)`` for Coulomb friction (``F_s =
    F_c``), with the Stribeck term averaged over the cycle in general. The
    balance ``1 + N G(jw) = 0`` needs ``G(jw)`` real: ``w = sqrt(k / J)``,
    and then ``N = J ki / k - kd - b``. A solution exists only where that is
    positive, i.e. where the loop without dry friction is unstable
    (``(kd + b) k < J ki``), and it is never stable: a larger amplitude
    lowers ``N``, and with it the damping that keeps the loop stable.

    A describing function of friction as a function of velocity alone is
    real, so it predicts no hunting of a PID whose frictionless loop is
    stable: that hunting is stick-slip (the joint held at rest while the
    integrator winds up), a memory the single-valued velocity law does not
    have. :func:`limit_cycle` measures it from the exact simulation.

    Parameters
    ----------
    inertia : float
        The joint's inertia ``J``, kg m^2 (> 0; the mass matrix's diagonal
        entry at the set point for an arm).
    kp, ki, kd : float
        The PID's gains on this joint (>= 0).
    coulomb : float
        Coulomb friction ``F_c``, N m (> 0).
    static : float, optional
        Static friction ``F_s >= F_c``, N m; default ``coulomb``.
    stribeck_velocity : float
        ``v_s``, rad/s (> 0; default 0.1).
    stiffness : float
        Slope of the gravity torque at the set point, ``dg/dq``, N m/rad
        (default 0).
    viscous : float
        Viscous friction ``b``, N m s/rad (>= 0; default 0).

    Returns
    -------
    DescribingFunctionCycle

    Examples
    --------
    >>> from controlarm.analysis import describing_function_pid
    >>> describing_function_pid(1.0, kp=100.0, ki=1.0, kd=20.0, coulomb=2.0).exists
    False
    >>> df = describing_function_pid(1.0, kp=100.0, ki=3000.0, kd=20.0, coulomb=2.0)
    >>> df.exists, round(df.period, 4), round(df.amplitude, 5), df.stable
    (True, 0.6283, 0.02546, False)
    """
    fs = coulomb if static is None else static
    named = {"inertia": inertia, "coulomb": coulomb, "stribeck_velocity": stribeck_velocity}
    for name, value in named.items():
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number, got {value!r}")
    for name, value in {"kp": kp, "ki": ki, "kd": kd, "viscous": viscous}.items():
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a non-negative number, got {value!r}")
    if not (isinstance(fs, int | float) and math.isfinite(fs) and fs >= coulomb):
        raise ValueError(f"static must be a number >= coulomb = {coulomb!r}, got {static!r}")
    k = kp + float(stiffness)
    model = (
        f"J q'' + (kd + b) q' + k q + ki int q = -f(q'), J = {inertia:g}, kd + b = "
        f"{kd + viscous:g}, k = kp + dg/dq = {k:g}, ki = {ki:g}; f: F_c = {coulomb:g}, "
        f"F_s = {fs:g}, v_s = {stribeck_velocity:g}; N(A, w) = 4 F_c / (pi A w) "
        "(Stribeck part averaged); balance 1 + N G(jw) = 0, G(s) = s^2 / (J s^3 + "
        "(kd + b) s^2 + k s + ki)"
    )
    nan = math.nan
    if k <= 0:
        return DescribingFunctionCycle(
            False, nan, nan, nan, nan, nan, False, False, model,
            f"no balance: the loop's stiffness k = kp + dg/dq = {k:g} is not positive",
        )  # fmt: skip
    w = math.sqrt(k / inertia)
    gain = inertia * ki / k - kd - viscous
    linear_stable = gain < 0
    if gain <= 0:
        return DescribingFunctionCycle(
            False, nan, w, 2 * math.pi / w, nan, gain, False, linear_stable, model,
            f"no limit cycle predicted: the balance needs N = J ki / k - kd - b = {gain:.4g} "
            "> 0 (the loop without dry friction is stable, and the friction only adds "
            "damping in the describing-function sense)",
        )  # fmt: skip
    from scipy.optimize import brentq

    def residual(logv: float) -> float:
        return _df_friction(math.exp(logv), coulomb, fs, stribeck_velocity) - gain

    lo, hi = math.log(1e-12), math.log(1e12)
    v = math.exp(brentq(residual, lo, hi, xtol=1e-14, rtol=1e-14))
    return DescribingFunctionCycle(
        True, v / w, w, 2 * math.pi / w, v, gain, False, linear_stable, model,
        f"unstable limit cycle predicted: amplitude {v / w:.4g} rad, period "
        f"{2 * math.pi / w:.4g} s (smaller oscillations decay, larger ones grow)",
    )  # fmt: skip
