"""Zero-phase filtering and differentiation of a log whose velocities are not measured.

Positions are low-passed by a 4th-order Butterworth filter run forwards and
backwards (:func:`scipy.signal.sosfiltfilt`: zero phase, magnitude
``1 / (1 + (f / f_c)^8)``), then differentiated twice by central
differences (:func:`numpy.gradient`, second order). The cut-off ``f_c`` is
chosen from the data's bandwidth: ``f_c = 5 f_b``, ``f_b`` the frequency
below which 99.5 % of the power of the (linearly detrended) positions lies,
the largest over the joints (a Hann window against the leakage of a
log that is not periodic), kept within ``[2 / T, 0.4 f_s]`` (``T`` the
log's duration, ``f_s`` its sampling rate). At ``f_b`` the filter passes the
signal to ``4e-6``; encoder quantisation and noise above ``f_c`` are removed.

The torques and every column of the regressor are then filtered by the same
filter ("parallel filtering"): a linear filter commutes with ``tau = Y pi``,
so the filtered equation holds exactly, with the noise above ``f_c`` and the
jumps of Coulomb friction smoothed alike on both sides. The first and last
``ceil(3 f_s / f_c)`` samples (the filter's settling) are left out.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

__all__ = ["bandwidth", "correlation_factor", "derivatives", "edge", "lowpass", "sampling_rate"]

ORDER = 4
BAND_SHARE = 0.995
CUTOFF_FACTOR = 5.0


def sampling_rate(t: np.ndarray) -> float:
    """The sampling rate of a uniformly sampled ``t``, Hz; ``ValueError`` if it is not
    uniform to 1 % (filtering needs a uniform rate)."""
    step = np.diff(t)
    dt = float(np.median(step))
    worst = float(np.max(np.abs(step - dt)))
    if worst > 0.01 * dt:
        k = int(np.argmax(np.abs(step - dt)))
        raise ValueError(
            f"t must be uniformly sampled (to 1 %) to estimate qd and qdd by filtering: the "
            f"median step is {dt:g} s, t[{k + 1}] - t[{k}] = {step[k]:g} s; give qd and qdd"
        )
    return 1.0 / dt


def bandwidth(q: np.ndarray, fs: float) -> float:
    """``f_b``: the frequency below which :data:`BAND_SHARE` of the detrended, Hann-windowed
    positions' power lies, the largest over the joints, Hz."""
    x = scipy.signal.detrend(q, axis=0) * scipy.signal.get_window("hann", q.shape[0])[:, None]
    power = np.abs(np.fft.rfft(x, axis=0)) ** 2
    freqs = np.fft.rfftfreq(q.shape[0], 1.0 / fs)
    out = 0.0
    for j in range(q.shape[1]):
        total = power[1:, j].sum()
        if total == 0:
            continue
        share = np.cumsum(power[1:, j]) / total
        out = max(out, float(freqs[1:][np.searchsorted(share, BAND_SHARE)]))
    return out


def lowpass(x: np.ndarray, cutoff: float, fs: float) -> np.ndarray:
    """``x`` (along axis 0) through the zero-phase Butterworth filter."""
    sos = scipy.signal.butter(ORDER, cutoff, fs=fs, output="sos")
    return scipy.signal.sosfiltfilt(sos, x, axis=0)


def correlation_factor(cutoff: float, fs: float) -> float:
    """How much filtering inflates a least-squares variance: ``fs / (2 B)``, ``B`` the
    noise bandwidth of the zero-phase filter (``integral of |H|^4`` over ``[0, fs/2]``).

    White noise through the filter keeps its share ``2 B / fs`` of the variance (which
    the residuals measure) but is correlated over about ``fs / (2 B)`` samples: an
    estimate from ``N`` filtered samples has the variance of one from ``N 2 B / fs``
    independent ones. The covariance of :func:`~controlarm.identify.identify` is
    multiplied by this factor when it filtered.
    """
    sos = scipy.signal.butter(ORDER, cutoff, fs=fs, output="sos")
    f, h = scipy.signal.sosfreqz(sos, worN=8192, fs=fs)
    band = float(np.trapezoid(np.abs(h) ** 4, f))
    return max(1.0, fs / (2.0 * band))


def edge(cutoff: float, fs: float) -> int:
    """Samples left out at each end after filtering."""
    return math.ceil(3.0 * fs / cutoff)


def derivatives(
    t: np.ndarray, q: np.ndarray, cutoff: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """Filtered ``q``, ``qd``, ``qdd``, the cut-off used and the sampling rate.

    Parameters
    ----------
    t : ndarray (N,)
    q : ndarray (N, n)
    cutoff : float or None
        Hz, below the Nyquist frequency; None: from the bandwidth (module docstring).
    """
    fs = sampling_rate(t)
    duration = float(t[-1] - t[0])
    if cutoff is None:
        fc = CUTOFF_FACTOR * bandwidth(q, fs)
        cutoff = min(max(fc, 2.0 / duration), 0.4 * fs)
    elif not (math.isfinite(cutoff) and 0 < cutoff < 0.5 * fs):
        raise ValueError(
            f"cutoff must be in (0, {0.5 * fs:g}) Hz (the Nyquist frequency), got {cutoff!r}"
        )
    qf = lowpass(q, cutoff, fs)
    qd = np.gradient(qf, t, axis=0, edge_order=2)
    qdd = np.gradient(qd, t, axis=0, edge_order=2)
    return qf, qd, qdd, float(cutoff), fs
