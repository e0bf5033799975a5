"""Step-response metrics of every link: levels, crossings, settling, integrals."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_per_link
from ._options import Band, _check_band, _check_rise_limits, _check_threshold
from ._signals import _signals_from
from ._types import LinkMetrics, StepMetrics

if TYPE_CHECKING:
    import control as ct


def step_metrics(
    data: ct.TimeResponseData | ArrayLike,
    timepts: ArrayLike | None = None,
    *,
    reference: ArrayLike | None = None,
    yinit: ArrayLike | None = None,
    step_time: ArrayLike | None = None,
    torques: ArrayLike | None = None,
    settling_threshold: float = 0.02,
    rise_limits: tuple[float, float] = (0.1, 0.9),
    band: Band = "reference",
) -> StepMetrics:
    r"""Step-response metrics of every link, as MATLAB ``stepinfo`` with ``yinit``.

    Parameters
    ----------
    data : control.TimeResponseData or array_like, shape (N,) or (n, N)
        A closed-loop response, or ``n`` sampled signals.  For a response,
        the outputs ``q[i]`` are measured against the inputs ``q_ref[i]``
        (the reference is the final value of ``q_ref[i]``) and torques come
        from the outputs ``tau[i]`` if present.  A single-trace response is
        required.
    timepts : array_like, shape (N,), optional
        Strictly increasing sample times; required for array data, not
        accepted with a response (which carries its own).
    reference : float or array_like, shape (n,), optional
        Reference of each link.  For a response, overrides the final value
        of ``q_ref[i]`` (and is required if ``q_ref[i]`` is absent).  For
        arrays it is required with ``band="reference"``; with
        ``band="final"`` it may be omitted, and then ``reference`` and every
        error-based metric are NaN.
    yinit : float or array_like, shape (n,), optional
        Initial value the levels are measured from.  Default: the value
        before the step, the last sample before ``step_time`` (the first
        sample for a step at the start).
    step_time : float or array_like, shape (n,), optional
        Time of the step.  Default, for a response: the first sample at
        which ``q_ref[i]`` differs from its first value (the start if it
        never changes: a step from the initial condition); for arrays: the
        first sample time.
    torques : array_like, shape like ``data``, optional
        Joint torques for array data (not accepted with a response, which
        supplies ``tau[i]``).
    settling_threshold : float
        Half-width of the settling band as a fraction of ``|step|``, in
        (0, 1).  Default 0.02.
    rise_limits : (float, float)
        Lower and upper rise levels as fractions of the step,
        ``0 <= low < high <= 1``.  Default (0.1, 0.9).
    band : {"reference", "final"}
        The *target* the levels are measured towards: the reference (like
        ``stepinfo(y, t, reference, yinit)``) or the final value of the
        response (like ``stepinfo(y, t, [], yinit)``, MATLAB's default for
        data).  The result records which.

    Returns
    -------
    StepMetrics
        One :class:`LinkMetrics` per link, in link order.

    Raises
    ------
    ValueError
        For a zero step (target equal to ``yinit``), mismatched shapes,
        NaN or infinite samples, a time vector that is not strictly
        increasing, a step time outside the record, or bad options.
    TypeError
        For a response given with ``timepts`` or ``torques``.

    Notes
    -----
    Only the samples from ``step_time`` on are analysed (the response is
    interpolated at ``step_time``), and every time below is measured from
    ``step_time``.  Write :math:`y_0` = ``yinit``, :math:`y_T` = target,
    :math:`s = y_T - y_0` (non-zero) and the progress
    :math:`p(t) = (y(t) - y_0) / s`, which goes from 0 towards 1 whatever the
    sign of the step.  Crossings of a level by :math:`p` are interpolated
    linearly between the two samples around them.

    - ``rise_time`` :math:`= t_{hi} - t_{lo}`, where :math:`t_{hi}` is the
      first time :math:`p` reaches ``rise_limits[1]`` and :math:`t_{lo}`
      (``rise_start_time``) the last upward crossing of ``rise_limits[0]``
      before it (the first crossing, unless the response falls back below
      the lower level before rising).  ``inf`` if :math:`p` never reaches
      the upper level (a time that does not occur within the record).
    - ``settling_time``: the first time after which
      :math:`|p - 1| \le` ``settling_threshold`` holds until the end, i.e.
      the response stays within ``settling_threshold * |s|`` of the
      target; ``inf`` if the last sample is outside the band (never
      settles), 0 if no sample is outside.  With ``band="final"`` the last
      sample is the target, so the response always settles (as in MATLAB).
    - ``overshoot`` :math:`= 100 \max(0, \max_t p - 1)`;
      ``undershoot`` :math:`= 100 \max(0, -\min_t p)`: how far the response
      goes beyond the target, and in the direction opposite to the step
      beyond ``yinit``, in percent of :math:`|s|`.
    - ``peak`` :math:`= y(t_p)`, ``peak_time`` :math:`= t_p`, with
      :math:`t_p` the first sample maximising :math:`p` (not interpolated).
    - ``settling_min``, ``settling_max``: extremes of :math:`y` over the
      samples with :math:`t \ge t_{hi}`; NaN if the upper level is never
      reached.
    - ``steady_state_error`` = reference - ``final_value`` (signed, in the
      unit of :math:`y`; ``final_value`` is the last sample).
    - ``iae`` :math:`= \int |e|\,dt`, ``ise`` :math:`= \int e^2\,dt`,
      ``itae`` :math:`= \int t |e|\,dt` with :math:`e` = reference - y, from
      the step to the end (trapezoidal rule).
    - ``peak_torque`` :math:`= \max |\tau|` and ``torque_squared_integral``
      :math:`= \int \tau^2\,dt` over the whole record (actuator limits
      hold before the step too); NaN when no torque is available.

    Examples
    --------
    A second-order system, :math:`\omega_n = 2`, :math:`\zeta = 0.3`:

    >>> import numpy as np, control as ct
    >>> from controlarm.metrics import step_metrics
    >>> timepts = np.linspace(0, 10, 2001)
    >>> resp = ct.step_response(ct.tf([4], [1, 1.2, 4]), timepts)
    >>> m = step_metrics(resp.outputs, timepts, reference=1.0)
    >>> round(m[0].overshoot, 1)  # 100 exp(-zeta pi / sqrt(1 - zeta^2))
    37.2
    >>> round(m[0].peak_time, 3)  # pi / (wn sqrt(1 - zeta^2))
    1.645

    A closed loop labelled like controlarm's, the reference stepping at 1 s:

    >>> sys = ct.ss(ct.tf([4], [1, 4, 4]), inputs=["q_ref[0]"], outputs=["q[0]"])
    >>> ref = np.where(timepts >= 1.0, 0.5, 0.0)
    >>> m = step_metrics(ct.input_output_response(sys, timepts, ref))
    >>> m[0].label, m[0].step_time, m[0].reference
    ('Link 1', 1.0, 0.5)
    >>> round(m[0].rise_time, 2), m[0].overshoot
    (1.68, 0.0)
    """
    band = _check_band(band)
    settling_threshold = _check_threshold(settling_threshold)
    lo, hi = _check_rise_limits(rise_limits)

    signals = _signals_from(data, timepts, reference, torques, band)
    t = signals.time
    n = len(signals.names)

    refs = signals.reference
    if reference is not None:
        refs = as_per_link("reference", reference, n)
    if refs is None:
        if band == "reference":
            raise ValueError(
                "reference is required for array data with band='reference' "
                "(or use band='final' to measure towards the final value)"
            )
        refs = np.full(n, np.nan)
    steps = signals.step_time
    if step_time is not None:
        steps = as_per_link("step_time", step_time, n)
    for i, ts in enumerate(steps):
        if not t[0] <= ts < t[-1]:
            raise ValueError(
                f"step_time of link {i + 1} must lie in [{t[0]}, {t[-1]}) (the record, "
                f"with samples after the step), got {ts}"
            )
    y0s = None if yinit is None else as_per_link("yinit", yinit, n)

    links = []
    for i, name in enumerate(signals.names):
        y = signals.values[i]
        ts = float(steps[i])
        before = np.flatnonzero(t < ts)
        y0 = float(y[before[-1]] if before.size else y[0]) if y0s is None else float(y0s[i])
        tau = None if signals.torques is None else signals.torques[i]
        links.append(
            _link_metrics(
                t,
                y,
                label=f"Link {i + 1}",
                signal=name,
                reference=float(refs[i]),
                yinit=y0,
                step_time=ts,
                torque=tau,
                band=band,
                threshold=settling_threshold,
                rise_limits=(lo, hi),
            )
        )
    return StepMetrics(tuple(links))


def _crossing(t: np.ndarray, v: np.ndarray, k: int, level: float) -> float:
    """Time where ``v`` crosses ``level`` between samples ``k - 1`` and ``k``."""
    if k == 0 or v[k] == v[k - 1]:
        return float(t[k])
    frac = (level - v[k - 1]) / (v[k] - v[k - 1])
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def _rise(
    tau_w: np.ndarray, p: np.ndarray, y_w: np.ndarray, lo: float, hi: float
) -> tuple[float, float, float, float]:
    """Rise time from the last upward crossing of ``lo`` before the first of ``hi``
    (``inf`` if ``hi`` is never reached), the time of that ``lo`` crossing, and the
    smallest and largest value from the ``hi`` crossing on (NaN if never reached);
    ``p`` is the response as a fraction of the step, ``tau_w`` the time since it."""
    reached = np.flatnonzero(p >= hi)
    if reached.size:
        k = int(reached[0])
        t_hi = _crossing(tau_w, p, k, hi)
        up = np.flatnonzero(p[: k + 1] >= lo)
        up = up[(up == 0) | (p[np.maximum(up - 1, 0)] < lo)]
        j = int(up[-1])
        t_lo = _crossing(tau_w, p, j, lo)
        rise_time = t_hi - t_lo
        settling_min = float(np.min(y_w[k:]))
        settling_max = float(np.max(y_w[k:]))
    else:
        first_lo = np.flatnonzero(p >= lo)
        t_lo = _crossing(tau_w, p, int(first_lo[0]), lo) if first_lo.size else math.inf
        rise_time = math.inf
        settling_min = settling_max = math.nan
    return rise_time, t_lo, settling_min, settling_max


def _settling_time(tau_w: np.ndarray, p: np.ndarray, threshold: float) -> float:
    """When ``p`` enters the band ``1 +- threshold`` for good (0 if never outside it,
    ``inf`` if outside at the end), interpolated at the band's edge."""
    err = p - 1.0
    outside = np.flatnonzero(np.abs(err) > threshold)
    if outside.size == 0:
        return 0.0
    if outside[-1] == err.size - 1:
        return math.inf
    k = int(outside[-1]) + 1
    edge = threshold if err[k - 1] > 0 else -threshold
    return _crossing(tau_w, err, k, edge)


def _torque_metrics(t: np.ndarray, torque: np.ndarray | None) -> tuple[float, float]:
    """Peak ``|tau|`` and the integral of ``tau^2`` over the whole record (NaN without one)."""
    if torque is None:
        return math.nan, math.nan
    return float(np.max(np.abs(torque))), float(np.trapezoid(torque**2, t))


def _link_metrics(
    t: np.ndarray,
    y: np.ndarray,
    *,
    label: str,
    signal: str,
    reference: float,
    yinit: float,
    step_time: float,
    torque: np.ndarray | None,
    band: Band,
    threshold: float,
    rise_limits: tuple[float, float],
) -> LinkMetrics:
    final = float(y[-1])
    target = reference if band == "reference" else final
    step = target - yinit
    if abs(step) <= 1e-12 * max(1.0, abs(target), abs(yinit)):
        what = "reference" if band == "reference" else "final value"
        raise ValueError(
            f"{label} ({signal}): zero step: the {what} {target} equals the initial value "
            f"{yinit}; step metrics need a non-zero step"
        )

    # Window from the step on, starting with the response interpolated at the step.
    after = t > step_time
    tau_w = np.concatenate(([0.0], t[after] - step_time))
    y_w = np.concatenate(([np.interp(step_time, t, y)], y[after]))
    p = (y_w - yinit) / step
    lo, hi = rise_limits

    rise_time, t_lo, settling_min, settling_max = _rise(tau_w, p, y_w, lo, hi)
    settling_time = _settling_time(tau_w, p, threshold)
    ipk = int(np.argmax(p))
    e = reference - y_w
    peak_torque, torque_sq = _torque_metrics(t, torque)

    return LinkMetrics(
        label=label,
        signal=signal,
        rise_time=float(rise_time),
        settling_time=float(settling_time),
        overshoot=float(100.0 * max(0.0, float(np.max(p)) - 1.0)),
        undershoot=float(100.0 * max(0.0, -float(np.min(p)))),
        peak=float(y_w[ipk]),
        peak_time=float(tau_w[ipk]),
        steady_state_error=float(reference - final),
        settling_min=settling_min,
        settling_max=settling_max,
        iae=float(np.trapezoid(np.abs(e), tau_w)),
        ise=float(np.trapezoid(e**2, tau_w)),
        itae=float(np.trapezoid(tau_w * np.abs(e), tau_w)),
        peak_torque=peak_torque,
        torque_squared_integral=torque_sq,
        reference=float(reference),
        yinit=float(yinit),
        target=float(target),
        final_value=final,
        step_time=float(step_time),
        rise_start_time=float(t_lo),
        band=band,
        settling_threshold=threshold,
        rise_limits=rise_limits,
    )
