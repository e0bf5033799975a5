"""Tests of controlarm.metrics: step metrics, envelopes and comparisons."""

from __future__ import annotations

import dataclasses
import doctest
import math

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

import controlarm.metrics as metrics_module
from controlarm.metrics import (
    COMPARE_METRICS,
    METRIC_NAMES,
    Comparison,
    LinkMetrics,
    StepEnvelope,
    StepMetrics,
    compare,
    metric_label,
    metric_unit,
    step_metrics,
)

# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------


def second_order(t, zeta, wn):
    """Analytic unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), 0 < zeta < 1."""
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    return 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)


def pd_loop(kp, kd, inertia=1.0):
    """Closed loop of n decoupled links J q'' = tau, tau = kp (q_ref - q) - kd qd."""
    kp, kd = np.atleast_1d(kp).astype(float), np.atleast_1d(kd).astype(float)
    n = kp.size
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, n))
    C = np.zeros((3 * n, 2 * n))
    D = np.zeros((3 * n, n))
    for i in range(n):
        A[i, n + i] = 1.0
        A[n + i, i] = -kp[i] / inertia
        A[n + i, n + i] = -kd[i] / inertia
        B[n + i, i] = kp[i] / inertia
        C[i, i] = 1.0  # q
        C[n + i, n + i] = 1.0  # qd
        C[2 * n + i, i] = -kp[i]  # tau
        C[2 * n + i, n + i] = -kd[i]
        D[2 * n + i, i] = kp[i]
    return ct.ss(
        A,
        B,
        C,
        D,
        inputs=[f"q_ref[{i}]" for i in range(n)],
        outputs=[f"q[{i}]" for i in range(n)]
        + [f"qd[{i}]" for i in range(n)]
        + [f"tau[{i}]" for i in range(n)],
        states=[f"q[{i}]" for i in range(n)] + [f"qd[{i}]" for i in range(n)],
    )


def labelled(t, q, q_ref, tau=None):
    """A TimeResponseData labelled like controlarm's closed loops."""
    q, q_ref = np.atleast_2d(q), np.atleast_2d(q_ref)
    n = q.shape[0]
    outputs, labels = q, [f"q[{i}]" for i in range(n)]
    if tau is not None:
        outputs = np.vstack([q, np.atleast_2d(tau)])
        labels += [f"tau[{i}]" for i in range(n)]
    return ct.TimeResponseData(
        t,
        outputs,
        states=None,
        inputs=q_ref,
        output_labels=labels,
        input_labels=[f"q_ref[{i}]" for i in range(n)],
    )


# --------------------------------------------------------------------------
# analytic checks
# --------------------------------------------------------------------------


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.7])
def test_second_order_overshoot_and_peak_time(zeta):
    wn, dt = 3.0, 1e-3
    t = np.arange(0.0, 12.0 + dt / 2, dt)
    m = step_metrics(second_order(t, zeta, wn), t, reference=1.0)[0]

    wd = wn * math.sqrt(1 - zeta**2)
    # Sampled maximum: the peak value is off by at most |y''| dt^2 / 2 <= wn^2 dt^2.
    assert m.overshoot == pytest.approx(
        100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), abs=100 * wn**2 * dt**2
    )
    assert m.peak_time == pytest.approx(math.pi / wd, abs=dt)
    assert m.peak == pytest.approx(1 + m.overshoot / 100, abs=1e-12)
    assert m.undershoot == 0.0

    # Interpolated rise time against the exact crossings of the formula.
    def cross(level):
        return brentq(lambda s: second_order(np.array(s), zeta, wn) - level, 1e-9, math.pi / wd)

    exact = cross(0.9) - cross(0.1)
    assert m.rise_time == pytest.approx(exact, abs=10 * wn * dt**2)
    assert m.rise_start_time == pytest.approx(cross(0.1), abs=10 * wn * dt**2)


def test_first_order_from_nonzero_initial_value():
    tau, y0, ref, dt = 0.7, 0.5, 2.0, 1e-3
    t = np.arange(0.0, 6.0 + dt / 2, dt)
    y = y0 + (ref - y0) * (1 - np.exp(-t / tau))
    m = step_metrics(y, t, reference=ref)[0]

    # Linear interpolation of an exponential: crossing error <= dt^2 / (8 tau).
    tol = dt**2 / tau
    assert m.yinit == y0
    assert m.rise_time == pytest.approx(tau * math.log(9), abs=tol)
    assert m.rise_start_time == pytest.approx(tau * math.log(10 / 9), abs=tol)
    assert m.settling_time == pytest.approx(tau * math.log(50), abs=tol)
    assert m.overshoot == 0.0
    assert m.undershoot == 0.0
    assert m.steady_state_error == pytest.approx((ref - y0) * math.exp(-6.0 / tau))
    # Integrals of the exponential approach over [0, T]; trapezoid error O(dt^2).
    assert m.iae == pytest.approx((ref - y0) * tau * (1 - math.exp(-6.0 / tau)), rel=1e-5)
    assert m.ise == pytest.approx((ref - y0) ** 2 * tau / 2, rel=1e-5)
    decay = math.exp(-6.0 / tau)
    assert m.itae == pytest.approx((ref - y0) * tau**2 * (1 - decay * (1 + 6.0 / tau)), rel=1e-5)
    assert math.isnan(m.peak_torque)
    assert math.isnan(m.torque_squared_integral)


def test_step_at_positive_time_from_keyword():
    tau, ts, dt = 0.5, 1.25, 1e-3
    t = np.arange(0.0, 5.0 + dt / 2, dt)
    y = np.where(t < ts, 0.2, 0.2 + 0.8 * (1 - np.exp(-(t - ts) / tau)))
    m = step_metrics(y, t, reference=1.0, step_time=ts)[0]
    assert m.step_time == ts
    assert m.yinit == pytest.approx(0.2)
    assert m.rise_time == pytest.approx(tau * math.log(9), abs=dt**2 / tau)
    assert m.settling_time == pytest.approx(tau * math.log(50), abs=dt**2 / tau)
    assert m.peak_time == pytest.approx(t[-1] - ts)
    # The same response without the delay gives the same metrics.
    m0 = step_metrics(0.2 + 0.8 * (1 - np.exp(-t / tau)), t, reference=1.0)[0]
    assert m.settling_time == pytest.approx(m0.settling_time, abs=1e-9)


def test_step_at_positive_time_detected_from_the_reference():
    sys = pd_loop(kp=[16.0, 9.0], kd=[4.0, 6.0])
    t = np.linspace(0.0, 8.0, 4001)
    ref = np.vstack([np.where(t >= 1.0, 0.5, 0.0), np.where(t >= 2.0, -0.3, 0.0)])
    m = step_metrics(ct.forced_response(sys, t, ref))
    assert [lk.step_time for lk in m] == [1.0, 2.0]
    assert [lk.reference for lk in m] == [0.5, -0.3]
    assert [lk.yinit for lk in m] == [0.0, 0.0]

    # Same as the link simulated with the step at zero.
    t0 = np.linspace(0.0, 6.0, 3001)
    m0 = step_metrics(ct.forced_response(sys, t0, np.vstack([0.5 + 0 * t0, -0.3 + 0 * t0])))
    for a, b in zip(m, m0, strict=True):
        for name in ("rise_time", "settling_time", "overshoot", "peak_time"):
            assert getattr(a, name) == pytest.approx(getattr(b, name), abs=1e-3)


# --------------------------------------------------------------------------
# agreement with control.step_info
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "sys",
    [
        ct.tf([9], [1, 1.8, 9]),  # underdamped
        ct.tf([3], [1, 3]),  # first order
        ct.tf([-1, 2], [1, 3, 2]),  # non-minimum phase: undershoot
        ct.tf([8, 18, 32], [1, 6, 14, 24]),  # MATLAB's stepinfo example
    ],
)
def test_agrees_with_control_step_info(sys):
    t = np.linspace(0.0, 12.0, 1201)
    dt = t[1] - t[0]
    y = ct.step_response(sys, t).outputs
    ours = step_metrics(y, t, band="final")[0].to_step_info()
    theirs = ct.step_info(y, t)
    assert set(ours) == set(theirs)
    # python-control picks the first sample past each crossing; we interpolate.
    for key in ("RiseTime", "SettlingTime"):
        assert abs(ours[key] - theirs[key]) < dt, key
    for key in (
        "Overshoot",
        "Undershoot",
        "Peak",
        "PeakTime",
        "SettlingMin",
        "SettlingMax",
        "SteadyStateValue",
    ):
        assert ours[key] == pytest.approx(theirs[key], rel=1e-12, abs=1e-12), key


# --------------------------------------------------------------------------
# responses, torques, collection behaviour
# --------------------------------------------------------------------------


def test_response_with_torques():
    sys = pd_loop(kp=[25.0, 16.0, 9.0], kd=[6.0, 4.0, 3.0], inertia=0.5)
    t = np.linspace(0.0, 6.0, 3001)
    ref = np.array([[1.0], [-0.5], [0.25]]) * np.ones_like(t)
    resp = ct.forced_response(sys, t, ref)
    m = step_metrics(resp)
    assert len(m) == 3
    assert m.labels == ("Link 1", "Link 2", "Link 3")
    assert [lk.signal for lk in m] == ["q[0]", "q[1]", "q[2]"]
    tau = resp.y[6:9]
    for i, lk in enumerate(m):
        assert lk.peak_torque == pytest.approx(np.max(np.abs(tau[i])))
        assert lk.torque_squared_integral == pytest.approx(np.trapezoid(tau[i] ** 2, t))
        assert lk.reference == ref[i, -1]
        assert lk.band == "reference"
    # The step response of a PD loop starts with tau = kp * step.
    assert m[0].peak_torque == pytest.approx(25.0)


def test_array_torques_and_overrides():
    t = np.linspace(0.0, 3.0, 301)
    y = np.vstack([1 - np.exp(-3 * t), 2 * (1 - np.exp(-2 * t))])
    tau = np.vstack([3 * np.exp(-3 * t), -4 * np.exp(-2 * t)])
    m = step_metrics(y, t, reference=[1.0, 2.0], torques=tau)
    assert [lk.peak_torque for lk in m] == [3.0, 4.0]
    with pytest.raises(ValueError, match=r"torques must have the shape of data \(2, 301\)"):
        step_metrics(y, t, reference=[1.0, 2.0], torques=tau[:1])


def test_reference_keyword_overrides_q_ref():
    sys = pd_loop(kp=4.0, kd=4.0)
    t = np.linspace(0.0, 10.0, 1001)
    resp = ct.forced_response(sys, t, np.ones_like(t))
    m = step_metrics(resp, reference=1.1)[0]
    assert m.reference == 1.1
    assert m.steady_state_error == pytest.approx(0.1, abs=1e-3)


def test_step_metrics_is_a_frozen_sequence():
    t = np.linspace(0.0, 5.0, 501)
    m = step_metrics(np.vstack([1 - np.exp(-t), 1 - np.exp(-2 * t)]), t, reference=[1, 1])
    assert isinstance(m, StepMetrics)
    assert len(m) == 2
    assert m[1] is m.links[1]
    assert m[-1] is m[1]
    assert m["Link 2"] is m[1]
    assert m["y[0]"] is m[0]
    assert list(m) == list(m.links)
    assert isinstance(m[:1], StepMetrics)
    assert len(m[:1]) == 1
    assert m[0] in m
    again = step_metrics(np.vstack([1 - np.exp(-t), 1 - np.exp(-2 * t)]), t, reference=[1, 1])
    assert m == again  # values, and NaN (no torque) fields compare equal
    assert hash(m) == hash(again)
    assert m != step_metrics(np.vstack([1 - np.exp(-t)] * 2), t, reference=[1, 1])
    with pytest.raises(dataclasses.FrozenInstanceError):
        m[0].rise_time = 0.0  # type: ignore[misc]
    with pytest.raises(KeyError, match="did you mean 'Link 2'"):
        m["Link 22"]
    infos = m.to_step_info()
    assert len(infos) == 2
    assert infos[0]["RiseTime"] == m[0].rise_time


def test_field_metadata():
    assert METRIC_NAMES[:5] == ("rise_time", "settling_time", "overshoot", "undershoot", "peak")
    assert set(COMPARE_METRICS) <= set(METRIC_NAMES)
    assert metric_unit("overshoot") == "%"
    assert metric_label("rise_time") == "Rise time"
    assert metric_unit("step_time") == "s"
    with pytest.raises(ValueError, match="did you mean 'overshoot'"):
        metric_unit("overshot")
    as_dict = step_metrics(np.array([0.0, 0.5, 1.0]), [0, 1, 2], reference=1.0)[0].as_dict()
    assert as_dict["rise_limits"] == [0.1, 0.9]
    assert set(as_dict) == {f.name for f in dataclasses.fields(LinkMetrics)}


# --------------------------------------------------------------------------
# edge cases with a documented answer
# --------------------------------------------------------------------------


def test_never_settles_and_never_rises():
    t = np.linspace(0.0, 5.0, 501)
    y = 0.8 * (1 - np.exp(-3 * t))  # stops at 80 % of the reference
    m = step_metrics(y, t, reference=1.0)[0]
    assert m.settling_time == math.inf
    assert m.rise_time == math.inf
    assert math.isfinite(m.rise_start_time)  # it did pass 10 %
    assert math.isnan(m.settling_min)
    assert math.isnan(m.settling_max)
    assert m.overshoot == 0.0
    assert m.steady_state_error == pytest.approx(0.2, abs=1e-6)
    # Measured against its own final value it rises and settles.
    mf = step_metrics(y, t, reference=1.0, band="final")[0]
    assert math.isfinite(mf.rise_time)
    assert math.isfinite(mf.settling_time)
    assert mf.band == "final"
    assert mf.target == y[-1]
    assert mf.steady_state_error == m.steady_state_error


def test_never_leaves_the_initial_value():
    t = np.linspace(0.0, 1.0, 11)
    m = step_metrics(np.zeros_like(t), t, reference=1.0)[0]
    assert m.rise_time == math.inf
    assert m.rise_start_time == math.inf
    assert m.settling_time == math.inf
    assert m.undershoot == 0.0
    assert m.overshoot == 0.0


def test_sustained_oscillation_never_settles_on_the_reference():
    t = np.linspace(0.0, 10.0, 2001)
    y = 1 - np.cos(3 * t)  # oscillates around the reference forever
    m = step_metrics(y, t, reference=1.0)[0]
    assert m.settling_time == math.inf
    assert m.overshoot == pytest.approx(100.0, abs=1e-3)


def test_already_settled_with_given_initial_value():
    t = np.linspace(0.0, 1.0, 11)
    m = step_metrics(np.ones_like(t), t, reference=1.0, yinit=0.0)[0]
    assert m.settling_time == 0.0
    assert m.rise_time == 0.0


def test_negative_step_is_the_mirror_of_the_positive_one():
    t = np.linspace(0.0, 6.0, 1201)
    y = second_order(t, 0.3, 2.5)
    pos = step_metrics(y, t, reference=1.0)[0]
    neg = step_metrics(-y, t, reference=-1.0)[0]
    for name in (
        "rise_time",
        "settling_time",
        "overshoot",
        "undershoot",
        "peak_time",
        "iae",
        "ise",
        "itae",
        "rise_start_time",
    ):
        assert getattr(neg, name) == pytest.approx(getattr(pos, name), rel=1e-12, abs=1e-12)
    assert neg.overshoot > 30
    assert neg.peak == -pos.peak
    assert neg.steady_state_error == -pos.steady_state_error
    assert neg.settling_min == -pos.settling_max


def test_undershoot_is_opposite_to_the_step():
    t = np.linspace(0.0, 12.0, 2401)
    y = ct.step_response(ct.tf([-1, 2], [1, 3, 2]), t).outputs  # dips below zero first
    pos = step_metrics(y, t, reference=1.0)[0]
    neg = step_metrics(3.0 - y, t, reference=2.0, yinit=3.0)[0]  # rises above 3 first
    assert pos.undershoot > 10
    assert neg.undershoot == pytest.approx(pos.undershoot)
    assert neg.overshoot == pytest.approx(pos.overshoot)


# --------------------------------------------------------------------------
# errors say what was received
# --------------------------------------------------------------------------


def test_errors():
    t = np.linspace(0.0, 1.0, 11)
    y = t.copy()
    with pytest.raises(ValueError, match=r"zero step: the reference 0\.0 equals the initial"):
        step_metrics(y, t, reference=0.0)
    with pytest.raises(ValueError, match="zero step: the final value"):
        step_metrics(np.zeros(11), t, band="final")
    with pytest.raises(
        ValueError,
        match=r"has 10 samples per signal \(shape \(1, 10\)\) but "
        r"timepts has 11",
    ):
        step_metrics(y[:10], t, reference=1.0)
    with pytest.raises(ValueError, match=r"data y\[0\] has 1 non-finite sample.*nan at t = 0\.3"):
        step_metrics(np.where(np.isclose(t, 0.3), np.nan, y), t, reference=1.0)
    t_bad = t.copy()
    t_bad[5] = t_bad[4]
    with pytest.raises(
        ValueError,
        match=r"strictly increasing, got timepts\[4\] = 0\.4 followed "
        r"by timepts\[5\] = 0\.4",
    ):
        step_metrics(y, t_bad, reference=1.0)
    with pytest.raises(ValueError, match="reference is required for array data"):
        step_metrics(y, t)
    with pytest.raises(ValueError, match="timepts is required"):
        step_metrics(y)
    with pytest.raises(ValueError, match="did you mean 'final'"):
        step_metrics(y, t, reference=1.0, band="finale")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"settling_threshold must be in \(0, 1\), got 2\.0"):
        step_metrics(y, t, reference=1.0, settling_threshold=2)
    with pytest.raises(ValueError, match=r"rise_limits must satisfy 0 <= low < high <= 1"):
        step_metrics(y, t, reference=1.0, rise_limits=(0.9, 0.1))
    with pytest.raises(ValueError, match=r"step_time of link 1 must lie in \[0\.0, 1\.0\)"):
        step_metrics(y, t, reference=1.0, step_time=1.0)
    with pytest.raises(ValueError, match="reference must have 1 entries"):
        step_metrics(y, t, reference=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"shape \(N,\) or \(n, N\), got shape \(1, 1, 11\)"):
        step_metrics(y[None, None], t, reference=1.0)


def test_response_errors():
    t = np.linspace(0.0, 1.0, 11)
    resp = labelled(t, t, np.ones_like(t))
    with pytest.raises(TypeError, match="timepts is only for array data"):
        step_metrics(resp, t)
    unlabelled = ct.step_response(ct.tf([1], [1, 1]), t)
    with pytest.raises(ValueError, match=r"no outputs 'q\[i\]'; its outputs are y\[0\]"):
        step_metrics(unlabelled)
    no_ref = ct.TimeResponseData(t, t[None], output_labels=["q[0]"], issiso=False)
    with pytest.raises(ValueError, match=r"no reference input\(s\) q_ref\[0\]"):
        step_metrics(no_ref)
    assert step_metrics(no_ref, reference=1.0)[0].reference == 1.0
    bad = labelled(t, np.where(t > 0.5, np.nan, t), np.ones_like(t))
    with pytest.raises(ValueError, match=r"output q\[0\] has 5 non-finite"):
        step_metrics(bad)
    multi = ct.step_response(pd_loop([1.0, 2.0], [1.0, 1.0]), t)
    with pytest.raises(ValueError, match="single-trace response, got 2 traces"):
        step_metrics(multi)


# --------------------------------------------------------------------------
# properties
# --------------------------------------------------------------------------

_T = np.linspace(0.0, 8.0, 801)


@settings(max_examples=40, deadline=None)
@given(
    zeta=st.floats(0.15, 0.95),
    wn=st.floats(1.5, 6.0),
    scale=st.floats(0.1, 10.0) | st.floats(-10.0, -0.1),
    offset=st.floats(-5.0, 5.0),
)
def test_invariant_under_affine_rescaling(zeta, wn, scale, offset):
    y = second_order(_T, zeta, wn)
    base = step_metrics(y, _T, reference=1.0)[0]
    m = step_metrics(scale * y + offset, _T, reference=scale + offset)[0]
    for name in (
        "rise_time",
        "settling_time",
        "overshoot",
        "undershoot",
        "peak_time",
        "rise_start_time",
    ):
        assert getattr(m, name) == pytest.approx(getattr(base, name), rel=1e-9, abs=1e-9), name
    assert m.peak == pytest.approx(scale * base.peak + offset, rel=1e-9, abs=1e-9)
    assert m.steady_state_error == pytest.approx(scale * base.steady_state_error, abs=1e-9)
    assert m.iae == pytest.approx(abs(scale) * base.iae, rel=1e-9)
    assert m.ise == pytest.approx(scale**2 * base.ise, rel=1e-9)
    assert m.overshoot >= 0
    assert m.undershoot >= 0


@settings(max_examples=30, deadline=None)
@given(zeta=st.floats(0.15, 1.5), wn=st.floats(2.0, 6.0), threshold=st.floats(0.005, 0.2))
def test_ordering_properties(zeta, wn, threshold):
    sys = ct.tf([wn**2], [1, 2 * zeta * wn, wn**2])
    y = ct.step_response(sys, _T).outputs
    m = step_metrics(y, _T, reference=1.0, settling_threshold=threshold)[0]
    assert math.isfinite(m.rise_time)
    assert m.settling_min <= m.settling_max
    if threshold < 0.1:  # the band lies above the 90 % level: the response rises first
        assert m.rise_start_time + m.rise_time <= m.settling_time
    looser = step_metrics(y, _T, reference=1.0, settling_threshold=min(2 * threshold, 0.5))[0]
    assert looser.settling_time <= m.settling_time


# --------------------------------------------------------------------------
# envelopes
# --------------------------------------------------------------------------


def test_step_envelope_segments():
    env = StepEnvelope(overshoot=10.0, undershoot=5.0, rise_time=0.5, settling_time=2.0)
    segs = env.segments(1.0, 3.0, 0.5, 6.0)  # step from 1 to 3 at t = 0.5
    by = {(s.kind, s.side): s for s in segs}
    assert by["overshoot", "upper"].value == pytest.approx(3.2)
    assert (by["overshoot", "upper"].start, by["overshoot", "upper"].end) == (0.5, 2.5)
    assert by["undershoot", "lower"].value == pytest.approx(0.9)
    assert by["undershoot", "lower"].end == 1.0
    assert by["rise", "lower"].value == pytest.approx(2.8)
    assert (by["rise", "lower"].start, by["rise", "lower"].end) == (1.0, 2.5)
    assert by["settling", "upper"].value == pytest.approx(3.04)
    assert by["settling", "lower"].value == pytest.approx(2.96)
    assert by["settling", "lower"].end == 6.0
    # Negative step: mirrored.
    neg = {(s.kind, s.side): s.value for s in env.segments(-1.0, -3.0, 0.5, 6.0)}
    assert neg["overshoot", "upper"] == pytest.approx(-3.2)
    assert StepEnvelope().segments(0.0, 1.0, 0.0, 1.0) == ()
    with pytest.raises(ValueError, match="overshoot must be a non-negative number"):
        StepEnvelope(overshoot=-1.0)
    with pytest.raises(ValueError, match="must not exceed settling_time"):
        StepEnvelope(rise_time=3.0, settling_time=2.0)


# --------------------------------------------------------------------------
# compare
# --------------------------------------------------------------------------

PAPER_LINK1 = {
    "rise_time": 0.3149,
    "settling_time": 0.6361,
    "overshoot": 0.1395,
    "undershoot": 1.3941,
    "steady_state_error": -0.002,
}


def test_compare_responses_and_metrics_with_published():
    t = np.linspace(0.0, 6.0, 1201)
    ref = np.array([[1.0], [0.5], [-0.5]]) * np.ones_like(t)
    pd = ct.forced_response(pd_loop([25.0, 36.0, 16.0], [4.0, 6.0, 2.0]), t, ref)
    slow = ct.forced_response(pd_loop([9.0, 9.0, 9.0], [6.0, 6.0, 6.0]), t, ref)
    slow_metrics = step_metrics(slow)
    c = compare(
        {"PD": pd, "Slow": slow_metrics},
        published={"PD": [PAPER_LINK1, {}, {"overshoot": None}], "FLC": [{}, {}, {}]},
    )
    assert isinstance(c, Comparison)
    assert c.links == ("Link 1", "Link 2", "Link 3")
    assert c.metrics == COMPARE_METRICS
    assert c.columns == ("PD", "PD (published)", "Slow", "FLC (published)")
    assert c.controllers == ("PD", "PD", "Slow", "FLC")
    assert c.sources == ("computed", "published", "computed", "published")
    assert c.value(0, "rise_time", "PD (published)") == 0.3149
    assert c.value("Link 1", "rise_time", "PD") == step_metrics(pd)[0].rise_time
    assert c.value(2, "overshoot", "Slow") == slow_metrics[2].overshoot
    assert math.isnan(c.value(2, "overshoot", "PD (published)"))
    assert math.isnan(c.value(1, "rise_time", "FLC (published)"))
    assert c.to_array().shape == (3, 5, 4)
    assert c.table(0)["undershoot"]["PD (published)"] == 1.3941
    assert dict(c.results)["Slow"] is slow_metrics
    again = compare(
        {"PD": pd, "Slow": slow_metrics},
        published={"PD": [PAPER_LINK1, {}, {"overshoot": None}], "FLC": [{}, {}, {}]},
    )
    assert again == c  # NaN (unpublished) cells compare equal
    assert hash(again) == hash(c)
    with pytest.raises(KeyError, match="did you mean 'PD'"):
        c.value(0, "rise_time", "PDD")


def test_compare_options_and_errors():
    t = np.linspace(0.0, 5.0, 501)
    one = step_metrics(1 - np.exp(-2 * t), t, reference=1.0)
    two = step_metrics(np.vstack([1 - np.exp(-2 * t)] * 2), t, reference=[1.0, 1.0])
    c = compare({"a": one}, metrics=["peak", "iae"])
    assert c.metrics == ("peak", "iae")
    assert compare({"a": one[0]}).links == ("Link 1",)
    assert compare({}, published={"paper": [PAPER_LINK1]}).columns == ("paper (published)",)
    with pytest.raises(ValueError, match="same number of links, got a: 1, b: 2"):
        compare({"a": one, "b": two})
    with pytest.raises(ValueError, match="did you mean 'overshoot'"):
        compare({"a": one}, metrics=["overshot"])
    with pytest.raises(
        ValueError,
        match=r"published\['a'\]\[0\] \(link 1\): unknown metric "
        r"'rise'",
    ):
        compare({"a": one}, published={"a": [{"rise": 1.0}]})
    with pytest.raises(ValueError, match="one mapping per link, got a mapping"):
        compare({"a": one}, published={"a": PAPER_LINK1})  # type: ignore[dict-item]
    with pytest.raises(ValueError, match="at least one result"):
        compare({})


def test_docstring_examples():
    result = doctest.testmod(metrics_module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0
    assert result.failed == 0
