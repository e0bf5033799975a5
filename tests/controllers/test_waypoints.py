"""waypoints(): quintic and trapezoidal segments through joint-space waypoints.

The profiles are checked against a numpy twin written here from the textbook
piecewise formulas (an independent reference, not the library's windowed
CasADi form), and against hand-computed durations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.controllers import Reference, waypoints

RNG_SEED = 27
V_MAX = np.array([1.0, 1.5, 2.0])
A_MAX = np.array([2.0, 4.0, 3.0])


def _random_waypoints(k: int = 5, n: int = 3) -> np.ndarray:
    rng = np.random.default_rng(RNG_SEED)
    return rng.uniform(-1.5, 1.5, size=(k, n))


def _vals(ref: Reference) -> dict[str, np.ndarray]:
    return {key: np.array(v) for key, v in ref.values}


def _segments(ref: Reference):
    """(times, waypoints (k, n), durations, displacements, accel_time or None)."""
    v = _vals(ref)
    tk = v["times"]
    q = v["waypoints"].reshape(tk.size, ref.n)
    ta = v["accel_time"].reshape(tk.size - 1, ref.n) if "accel_time" in v else None
    return tk, q, np.diff(tk), np.diff(q, axis=0), ta


def _twin(ref: Reference, t: np.ndarray):
    """Position, velocity, acceleration from the piecewise formulas, numpy only."""
    tk, q, T, d, ta = _segments(ref)
    i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, tk.size - 2)
    u = np.clip(t - tk[i], 0, T[i])[:, None]
    Ti, di = T[i][:, None], d[i]
    if ta is None:
        x = u / Ti
        s = 10 * x**3 - 15 * x**4 + 6 * x**5
        ds = (30 * x**2 - 60 * x**3 + 30 * x**4) / Ti
        dds = (60 * x - 180 * x**2 + 120 * x**3) / Ti**2
        return (q[i] + di * s).T, (di * ds).T, (di * dds).T
    tai = ta[i]
    a = di / (tai * (Ti - tai))
    vc = a * tai
    accel, decel = u < tai, u > Ti - tai
    pos = np.where(
        accel, a * u**2 / 2, np.where(decel, di - a * (Ti - u) ** 2 / 2, vc * (u - tai / 2))
    )
    vel = np.where(accel, a * u, np.where(decel, a * (Ti - u), vc))
    inside = ((t > tk[0]) & (t < tk[-1]))[:, None]
    acc = np.where(accel, a, np.where(decel, -a, 0.0)) * inside
    return (q[i] + pos).T, vel.T, acc.T


def _quintic_min_time(d, v, a):
    return max(15 / 8 * abs(d) / v, math.sqrt(10 / math.sqrt(3) * abs(d) / a))


def _trapezoid_min_time(d, v, a):
    d = abs(d)
    return d / v + v / a if d > v**2 / a else 2 * math.sqrt(d / a)


# -- the hand example: durations, synchronisation and the triangle ---------------------------


def test_trapezoidal_hand_example():
    # segment 0: joint 0 moves 1 rad, reaches v_max = 1 (1 > v^2/a = 0.5): T = 1 + 0.5;
    # joint 1 moves 0.5 rad, a triangle alone in 1 s, synchronised to 1.5 s: still a
    # triangle (t_a = 0.75), peak 0.5 / 0.75 rad/s at 0.5 / 0.75^2 rad/s^2
    ref = waypoints(
        [[0.0, 0.0], [1.0, -0.5], [0.5, 0.5]], v_max=1.0, a_max=2.0, profile="trapezoidal"
    )
    assert ref.kind == "trapezoidal_waypoints"
    assert isinstance(ref, Reference)
    assert type(ref) is Reference
    tk, _, _, _, ta = _segments(ref)
    assert_allclose(tk, [0.0, 1.5, 3.0], rtol=0, atol=1e-15)
    assert_allclose(ta, [[0.5, 0.75], [0.75, 0.5]], rtol=0, atol=1e-15)
    q, qd, qdd = ref.evaluate([0.25, 0.75, 1.2, 1.8, 2.25])
    assert_allclose(qd[:, 1], [1.0, -0.5 / 0.75])  # cruise at v_max; triangle peak
    assert_allclose(qdd[:, 0], [2.0, -0.5 / 0.75**2])  # joint 1 moves down
    assert_allclose(qdd[:, 2], [-2.0, 0.5 / 0.75**2])  # both decelerating
    assert_allclose(qdd[:, 3], [-0.5 / 0.75**2, 2.0])  # segment 1: joint 0 goes back
    assert_allclose(q[:, 4], [0.75, 0.0], atol=1e-15)  # segment 1 at its half


def test_quintic_minimum_time_uses_the_known_peaks():
    q = [[0.0, 0.0], [1.0, 0.1], [1.0, 2.1]]
    ref = waypoints(q, v_max=[1.0, 4.0], a_max=[100.0, 1.0])
    # segment 0: joint 0 velocity bound 15/8 s; segment 1: joint 1 acceleration bound
    assert_allclose(_segments(ref)[2], [15 / 8, math.sqrt(10 / math.sqrt(3) * 2.0)], rtol=1e-15)
    tk = _segments(ref)[0]
    _, qd, qdd = ref.evaluate([tk[0] + 15 / 16, tk[1] + _segments(ref)[2][1] * (0.5 - 3**0.5 / 6)])
    assert_allclose(qd[0, 0], 1.0, rtol=1e-13)  # the peak velocity, at mid-segment
    assert_allclose(qdd[1, 1], 1.0, rtol=1e-13)  # the peak acceleration, at tau = 1/2 - sqrt(3)/6


# -- exact values: through every waypoint, against the numpy twin -----------------------------


@pytest.mark.parametrize("profile", ["quintic", "trapezoidal"])
@pytest.mark.parametrize("timed", [False, True])
def test_passes_through_every_waypoint_at_its_time(profile, timed):
    q = _random_waypoints()
    kwargs = {"times": [0.0, 1.2, 2.0, 3.5, 4.1]} if timed else {"v_max": V_MAX, "a_max": A_MAX}
    ref = waypoints(q, profile=profile, **kwargs)
    tk = _segments(ref)[0]
    pos, vel, acc = ref.evaluate(tk)
    assert np.max(np.abs(pos - q.T)) < 1e-12
    assert np.all(vel == 0)  # at rest at every waypoint, exactly
    if profile == "quintic":
        assert np.all(acc == 0)
    # holds the first waypoint before and the last one after
    before, after = ref([tk[0] - 1.0, tk[0] - 1e-9]), ref([tk[-1] + 1e-9, tk[-1] + 50.0])
    assert_allclose(before, np.tile(q[0][:, None], 2), rtol=0, atol=1e-12)
    assert_allclose(after, np.tile(q[-1][:, None], 2), rtol=0, atol=1e-12)
    assert np.all(ref.evaluate([tk[-1] + 50.0])[1] == 0)


@pytest.mark.parametrize("profile", ["quintic", "trapezoidal"])
def test_casadi_expression_matches_the_numpy_twin(profile):
    q = _random_waypoints()
    ref = waypoints(q, v_max=V_MAX, a_max=A_MAX, profile=profile, start_time=0.3)
    tk = _segments(ref)[0]
    t = np.sort(np.random.default_rng(1).uniform(tk[0] - 0.5, tk[-1] + 0.5, 4000))
    for ours, twin in zip(ref.evaluate(t), _twin(ref, t), strict=True):
        assert_allclose(ours, twin, rtol=0, atol=1e-12)
    # and the derivatives are derivatives (finite differences, independent of both)
    fine = np.linspace(tk[0], tk[-1], 40001)
    pos, vel, acc = ref.evaluate(fine)
    h = fine[1] - fine[0]
    assert np.max(np.abs(np.gradient(pos, fine, axis=1) - vel)) < 5 * h * A_MAX.max()
    if profile == "quintic":
        assert np.max(np.abs(np.gradient(vel, fine, axis=1) - acc)[:, 1:-1]) < 1e-3


def test_a_reference_rebuilt_from_its_values_is_the_same():
    ref = waypoints(_random_waypoints(), v_max=V_MAX, a_max=A_MAX, profile="trapezoidal")
    again = Reference(ref.kind, ref.n, ref.values)
    assert again == ref
    assert hash(again) == hash(ref)
    t = np.linspace(-1, 20, 301)
    assert np.array_equal(again(t), ref(t))


# -- limits: respected everywhere, reached by the slowest joint --------------------------------


@pytest.mark.parametrize("profile", ["quintic", "trapezoidal"])
def test_limits_respected_and_reached_by_the_slowest_joint(profile):
    q = _random_waypoints()
    ref = waypoints(q, v_max=V_MAX, a_max=A_MAX, profile=profile)
    tk, _, T, d, _ = _segments(ref)
    minimum = _quintic_min_time if profile == "quintic" else _trapezoid_min_time
    expected = [max(minimum(d[i, j], V_MAX[j], A_MAX[j]) for j in range(3)) for i in range(4)]
    assert_allclose(T, expected, rtol=1e-14)
    fine = np.linspace(tk[0], tk[-1], 20001)
    _, vel, acc = ref.evaluate(np.concatenate([fine, tk[:-1] + T / 2]))
    assert np.all(np.abs(vel) <= V_MAX[:, None] * (1 + 1e-12))
    assert np.all(np.abs(acc) <= A_MAX[:, None] * (1 + 1e-12))
    # per segment, the slowest joint is at a limit (velocity or acceleration)
    for i in range(4):
        inside = (fine > tk[i]) & (fine < tk[i + 1])
        _, v_i, a_i = ref.evaluate(np.concatenate([fine[inside], [tk[i] + T[i] / 2]]))
        ratio = np.maximum(np.abs(v_i).max(axis=1) / V_MAX, np.abs(a_i).max(axis=1) / A_MAX).max()
        assert ratio == pytest.approx(1.0, abs=2e-3 if profile == "quintic" else 1e-12)


def test_quintic_analytic_peaks_are_the_limits():
    q = _random_waypoints()
    ref = waypoints(q, v_max=V_MAX, a_max=A_MAX)
    tk, _, T, d, _ = _segments(ref)
    peak_v = 15 / 8 * np.abs(d) / T[:, None]
    peak_a = 10 / math.sqrt(3) * np.abs(d) / T[:, None] ** 2
    assert np.all(peak_v <= V_MAX * (1 + 1e-12))
    assert np.all(peak_a <= A_MAX * (1 + 1e-12))
    assert_allclose(np.maximum(peak_v / V_MAX, peak_a / A_MAX).max(axis=1), 1.0, rtol=1e-13)
    # the expression has these peaks where the quintic puts them
    _, vel, acc = ref.evaluate(np.concatenate([tk[:-1] + T / 2, tk[:-1] + T * (0.5 - 3**0.5 / 6)]))
    assert_allclose(np.abs(vel[:, :4]).T, peak_v, rtol=1e-12)
    assert_allclose(np.abs(acc[:, 4:]).T, peak_a, rtol=1e-12)


def test_trapezoid_area_equals_the_displacement():
    ref = waypoints(_random_waypoints(), v_max=V_MAX, a_max=A_MAX, profile="trapezoidal")
    tk, _, T, d, ta = _segments(ref)
    for i in range(4):
        # the velocity is piecewise linear: the trapezoidal rule on a grid holding its corners
        # is exact
        corners = np.concatenate([tk[i] + ta[i], tk[i] + T[i] - ta[i]])
        grid = np.unique(np.concatenate([np.linspace(tk[i], tk[i + 1], 7), corners]))
        vel = ref.evaluate(grid)[1]
        assert_allclose(np.trapezoid(vel, grid, axis=1), d[i], rtol=0, atol=1e-12)
        # and in closed form: cruise velocity times (T - t_a)
        cruise = ref.evaluate([tk[i] + T[i] / 2])[1].ravel()
        assert_allclose(cruise * (T[i] - ta[i]), d[i], rtol=1e-12, atol=1e-15)


def test_triangular_profile_when_v_max_is_out_of_reach():
    # 0.2 rad at a_max = 2: v^2/a = 0.5 > 0.2, so a triangle of 2 sqrt(0.1) s peaking at
    # sqrt(0.2 * 2) = 0.632 < v_max
    ref = waypoints([[0.0], [0.2]], v_max=1.0, a_max=2.0, profile="trapezoidal")
    _, _, T, _, ta = _segments(ref)
    assert_allclose(T, [2 * math.sqrt(0.1)], rtol=1e-15)
    assert_allclose(ta, [[T[0] / 2]], rtol=1e-15)
    t = np.linspace(0, T[0], 2001)
    _, vel, acc = ref.evaluate(t)
    assert vel.max() == pytest.approx(math.sqrt(0.4), rel=1e-12)
    assert np.argmax(vel) == 1000  # the peak is at the middle: no cruise
    assert np.all(acc[0, 1:1000] == 2.0)
    assert np.all(acc[0, 1001:-1] == -2.0)
    # a longer move of the same joint does cruise, at v_max
    long = waypoints([[0.0], [2.0]], v_max=1.0, a_max=2.0, profile="trapezoidal")
    vel = long.evaluate(np.linspace(0.5, 2.0, 50))[1]
    assert_allclose(vel, 1.0, rtol=1e-14)


def test_every_joint_of_a_segment_starts_and_ends_together():
    q = _random_waypoints()
    for profile in ("quintic", "trapezoidal"):
        ref = waypoints(q, v_max=V_MAX, a_max=A_MAX, profile=profile)
        tk = _segments(ref)[0]
        for i in range(4):
            inner = np.linspace(tk[i], tk[i + 1], 101)[1:-1]
            assert np.all(np.abs(ref.evaluate(inner)[1]) > 0)  # every joint moves all along


# -- continuity at segment joints and phase boundaries -----------------------------------------


def _jump(ref: Reference, times: np.ndarray, h: float = 1e-9):
    left, right = ref.evaluate(times - h), ref.evaluate(times + h)
    return [np.max(np.abs(r - le)) for le, r in zip(left, right, strict=True)]


def test_quintic_is_c2_at_the_waypoints():
    ref = waypoints(_random_waypoints(), v_max=V_MAX, a_max=A_MAX)
    tk = _segments(ref)[0]
    jq, jv, ja = _jump(ref, tk)
    assert jq < 1e-8
    assert jv < 1e-8
    assert ja < 1e-6


def test_trapezoidal_is_c1_and_its_acceleration_jumps():
    ref = waypoints(_random_waypoints(), v_max=V_MAX, a_max=A_MAX, profile="trapezoidal")
    tk, _, _, _, ta = _segments(ref)
    corners = np.concatenate([tk, (tk[:-1, None] + ta).ravel(), (tk[1:, None] - ta).ravel()])
    jq, jv, ja = _jump(ref, corners)
    assert jq < 1e-8
    assert jv < 1e-8
    assert ja > 1.0  # the check sees a jump: the acceleration's, as a trapezoid has
    # at each waypoint, the acceleration goes from the previous segment's -acc to this one's
    # +acc, acc = d / (t_a (T - t_a)) per joint
    _, _, T, d, _ = _segments(ref)
    acc = d / (ta * (T[:, None] - ta))
    before, after = ref.evaluate(tk - 1e-9)[2], ref.evaluate(tk + 1e-9)[2]
    assert_allclose(after[:, :4].T, acc, rtol=1e-12)
    assert_allclose(before[:, 1:].T, -acc, rtol=1e-12)
    assert np.all(before[:, 0] == 0)
    assert np.all(after[:, -1] == 0)


# -- given times against the limits -------------------------------------------------------------


def test_given_times_meeting_the_limits_are_accepted_and_kept():
    q = _random_waypoints()
    for profile in ("quintic", "trapezoidal"):
        planned = waypoints(q, v_max=V_MAX, a_max=A_MAX, profile=profile)
        tk = _segments(planned)[0]
        again = waypoints(q, times=tk, v_max=V_MAX, a_max=A_MAX, profile=profile)
        assert again == planned
        with pytest.raises(ValueError, match="needs at least"):  # a millionth too short
            waypoints(q, times=tk * (1 - 1e-6), v_max=V_MAX, a_max=A_MAX, profile=profile)
        slower = waypoints(q, times=2 * tk, v_max=V_MAX, a_max=A_MAX, profile=profile)
        assert_allclose(_segments(slower)[0], 2 * tk)
        _, vel, acc = slower.evaluate(np.linspace(0, 2 * tk[-1], 5001))
        # twice the time: a quintic's peaks scale by 1/2 and 1/4; a trapezoid reshapes to
        # its lowest acceleration, within v_max
        v_scale, a_scale = (2, 4) if profile == "quintic" else (1, 1)
        assert np.all(np.abs(vel) <= V_MAX[:, None] / v_scale * (1 + 1e-12))
        assert np.all(np.abs(acc) <= A_MAX[:, None] / a_scale * (1 + 1e-12))


@pytest.mark.parametrize(
    ("profile", "match"),
    [
        ("quintic", r"segment 1 \(times\[1\] = 1 to times\[2\] = 1\.5\), joint 2 \(link 3\)"),
        ("trapezoidal", r"segment 1 \(times\[1\] = 1 to times\[2\] = 1\.5\), joint 2 \(link 3\)"),
    ],
)
def test_times_too_short_for_the_limits_name_the_segment_and_joint(profile, match):
    q = [[0.0, 0.0, 0.0], [0.1, 0.1, 0.1], [0.2, 0.2, 1.1]]  # joint 2 moves 1 rad in 0.5 s
    with pytest.raises(ValueError, match=match) as err:
        waypoints(q, times=[0.0, 1.0, 1.5], v_max=1.0, a_max=100.0, profile=profile)
    assert "v_max[2] = 1" in str(err.value)
    assert "the times give 0.5 s" in str(err.value)


def test_trapezoidal_times_without_a_max_need_time_beyond_v_max():
    q = [[0.0], [1.0]]
    ref = waypoints(q, times=[0.0, 1.25], v_max=1.0, profile="trapezoidal")
    _, vel, acc = ref.evaluate(np.linspace(0, 1.25, 1001))
    assert vel.max() == pytest.approx(1.0, rel=1e-12)  # lowest acceleration: cruise at v_max
    assert np.abs(acc).max() == pytest.approx(1 / (0.25 * 1.0), rel=1e-12)
    with pytest.raises(ValueError, match=r"infinite acceleration; give a_max, or more than 1 s"):
        waypoints(q, times=[0.0, 1.0], v_max=1.0, profile="trapezoidal")


def test_times_without_limits_give_the_unconstrained_profiles():
    q = [[0.0], [1.0], [3.0]]
    tri = waypoints(q, times=[0.0, 1.0, 2.0], profile="trapezoidal")
    assert_allclose(_segments(tri)[4], [[0.5], [0.5]])  # the gentlest: triangles
    assert_allclose(tri.evaluate([0.5, 1.5])[1], [[2.0, 4.0]])
    quin = waypoints(q, times=[0.0, 1.0, 2.0])
    assert_allclose(quin.evaluate([0.5, 1.5])[1], [[15 / 8, 15 / 4]])


def test_expression_size_is_linear_in_the_number_of_waypoints():
    sizes = {}
    for profile in ("quintic", "trapezoidal"):
        for k in (5, 9, 17):
            q = np.random.default_rng(k).uniform(-1, 1, size=(k, 3))
            ref = waypoints(q, times=np.arange(k, dtype=float), profile=profile)
            sizes[profile, k] = ref.function().n_nodes()
        growth = [sizes[profile, 9] - sizes[profile, 5], sizes[profile, 17] - sizes[profile, 9]]
        assert growth[1] == pytest.approx(2 * growth[0], rel=0.05)  # 4 then 8 more segments


# -- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        (([0.0, 1.0],), {"times": [0, 1]}, r"shape \(k, n\).*got shape \(2,\).*\[\[q0\], \[q1\]"),
        (([[0.0, 1.0]],), {"times": [0]}, r"k >= 2 .* got shape \(1, 2\)"),
        (([[0.0], [float("nan")]],), {"times": [0, 1]}, r"q_list\[1\]\[0\] .* finite, got nan"),
        (("abc",), {"times": [0, 1]}, r"q_list must .* got 'abc'"),
        (([[0.0], [1.0]],), {"times": [0, 1, 2]}, r"times must have shape \(2,\).* \(3,\)"),
        (([[0.0], [1.0], [2.0]],), {"times": [0, 1, 1]}, r"times\[2\] = 1.0 after times\[1\]"),
        (([[0.0], [1.0], [2.0]],), {"times": [0, 2, 1]}, r"increase strictly, got times\[2\]"),
        (([[0.0], [1.0]],), {"times": [0, float("nan")]}, r"times\[1\] must be finite, got nan"),
        (([[0.0], [1.0]],), {"v_max": 0.0, "a_max": 1.0}, r"v_max\[0\] .* positive, got 0.0"),
        (([[0.0], [1.0]],), {"v_max": 1.0, "a_max": -2.0}, r"a_max\[0\] .* positive, got -2.0"),
        (([[0.0], [1.0]],), {"v_max": [1.0, 2.0]}, r"v_max must have 1 entries .* got 2"),
        (([[0.0], [1.0]],), {"v_max": float("nan")}, r"v_max\[0\] .* finite, got nan"),
        (([[0.0], [1.0]],), {"times": [0, 1], "profile": "trapezoid"}, r"'trapezoidal'\?"),
        (([[0.0], [1.0]],), {"times": [0, 1], "profile": ["quintic"]}, r"got \['quintic'\]"),
        (([[0.0], [1.0]],), {}, r"give times, or v_max and/or a_max"),
        (([[0.0], [1.0]],), {"v_max": 1.0, "profile": "trapezoidal"}, r"needs a_max"),
        (([[0.0], [0.0], [1.0]],), {"v_max": 1.0}, r"segment 0: q_list\[0\] and q_list\[1\]"),
        (([[0.0], [1.0]],), {"times": [0, 1], "start_time": 2.0}, r"got start_time = 2.0"),
        (([[0.0], [1.0]],), {"v_max": 1.0, "start_time": math.inf}, r"start_time .* got inf"),
    ],
)
def test_bad_input_names_the_parameter_and_the_value(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        waypoints(*args, **kwargs)


def test_unknown_keyword_is_rejected():
    with pytest.raises(TypeError, match="not_an_option"):
        waypoints([[0.0], [1.0]], times=[0, 1], not_an_option=1)


def test_a_held_segment_is_fine_with_times():
    ref = waypoints([[0.0], [0.0], [1.0]], times=[0, 1, 2], v_max=2.0, profile="trapezoidal")
    assert np.all(ref.evaluate(np.linspace(0, 1, 11))[0] == 0)


# -- what takes a reference takes this one -------------------------------------------------------


def test_a_closed_loop_simulates_it(paper_arm):
    # a pick-and-place: move, dwell, move on, with the limits; computed torque tracks a
    # C2 reference exactly, up to the interpolation of the sampled inputs
    q = [[0.0, 0.0, 0.0], [0.8, -0.4, 0.5], [0.8, -0.4, 0.5], [1.2, 0.3, -0.2]]
    ref = waypoints(q, times=[0.0, 1.0, 1.5, 2.5], v_max=2.0, a_max=8.0)
    loop = controlarm.closed_loop(paper_arm, controlarm.computed_torque(paper_arm, 100, 20))
    T = np.linspace(0, 3, 601)
    resp = controlarm.simulate(
        loop, T, ref.inputs_for(loop, T), rtol=1e-10, atol=1e-12, codegen=False
    )
    assert resp.output_labels[:3] == ["q[0]", "q[1]", "q[2]"]
    err = resp.outputs[:3] - ref(T)
    assert np.max(np.abs(err)) < 1e-4
    assert_allclose(resp.outputs[:3, T >= 2.5], np.tile(np.array(q[-1])[:, None], 101), atol=1e-4)
    # the reference block a Simulink-style diagram would use gives the same signals
    block = ref.system()
    assert block.output_labels[3] == "qd_ref[0]"
    y = np.asarray(block.output(1.2, np.zeros(0), np.zeros(0))).ravel()
    assert_allclose(y, np.concatenate(ref.evaluate([1.2])).ravel(), rtol=0, atol=1e-15)
