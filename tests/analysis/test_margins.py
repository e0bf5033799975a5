"""Loop margins: the margin functions on known loops, the arm's loops against python-control.

Tolerances. On transfer functions with a closed-form answer the margins are
exact to the root finding (Brent's method to ``1e-12`` relative): ``1e-9``.
Against python-control on the same low-order model both compute the same
crossings in different ways (polynomial roots there, the state-space response
and Brent here): ``1e-6``. The arm's loops are compared with loops built
independently by ``control.linearize`` (forward differences, an error of
about ``1e-5`` relative in ``A``): the margins then differ by about ``3e-5``
dB and ``1e-6`` deg, far inside the 0.1 dB and 0.1 deg the issue asks for,
which are the tolerances asserted. Disk margins: python-control evaluates
``1 / |S - 1/2|`` on a grid of 2001 points over seven decades (a relative
spacing of 8e-3: its minimum is within about ``2e-5`` of the true one at a
smooth minimum); ours refines its own grid: the issue's ``1e-3``.
"""

import warnings

import control as ct
import numpy as np
import pytest
from matplotlib.figure import Figure

import controlarm
from controlarm.analysis import (
    classical_margins,
    disk_margin,
    loop_margins,
    margins_table,
    multiloop_disk_margin,
    operating_point,
    plot_margins,
    pose_grid,
)
from controlarm.analysis._frequency import mu_scaled
from controlarm.analysis._linearize import broken_loop

POSE = np.array([0.3, -0.5, 1.0])
PID = controlarm.PAPER_GAINS["pid"]
PD = controlarm.PAPER_GAINS["pd"]


def _db(ratio):
    return 20 * np.log10(ratio)


# -- the margin functions on known loops ---------------------------------------------------


def test_classical_margins_by_hand():
    # 1/(s^3 + 2s^2 + 3s + 4): at w = sqrt(3) the imaginary part 3w - w^3 vanishes and
    # L = 1/(4 - 2w^2) = -1/2: a gain margin of 2 (python-control's margin test)
    m = classical_margins(ct.tf(1, [1, 2, 3, 4]))
    assert m.gain_margin == pytest.approx(_db(2.0), rel=1e-9)
    assert m.phase_crossover == pytest.approx(np.sqrt(3), rel=1e-9)
    assert np.isinf(m.phase_margin)  # |L| < 1 everywhere: no gain crossover
    assert np.isnan(m.gain_crossover)
    # 2/(s(s+1)): |L| = 1 at w^4 + w^2 - 4 = 0; PM = 90 - atan(w); the phase never
    # reaches -180 deg: an infinite gain margin
    m = classical_margins(ct.tf(2, [1, 1, 0]))
    w = np.sqrt((np.sqrt(17) - 1) / 2)
    assert m.gain_crossover == pytest.approx(w, rel=1e-9)
    assert m.phase_margin == pytest.approx(90 - np.degrees(np.arctan(w)), rel=1e-9)
    assert np.isinf(m.gain_margin)
    assert np.isnan(m.phase_crossover)
    # 2/(s - 1): open-loop unstable, stable closed loop; L(0) = -2: halving the gain
    # destabilises it, a gain (decrease) margin of -6 dB at w = 0
    m = classical_margins(ct.tf(2, [1, -1]))
    assert m.gain_margin == pytest.approx(-_db(2.0), rel=1e-9)
    assert m.phase_crossover == 0.0


@pytest.mark.parametrize(
    "loop",
    [
        # python-control's own margin test loop (tests/margin_test.py, sys4)
        ct.tf([35.0, 3.5, 8.75], [1, 0.22, 1])
        * ct.tf(1, [100, 1])
        * ct.tf(1, [1 / 100, 2 * 0.04 / 10, 1]),
        ct.tf(25, [1, 10, 10, 10]),
        ct.sample_system(ct.tf(50, [1, 10, 0]), 0.05),
        ct.sample_system(ct.tf(50, [1, 10, 0]), 0.01),
    ],
    ids=["sys4", "seiler", "discrete_0.05", "discrete_0.01"],
)
def test_classical_margins_agree_with_stability_margins(loop):
    with warnings.catch_warnings():  # discrete: "Falling back to 'frd' method"
        warnings.simplefilter("ignore", UserWarning)
        gm, pm, _, wpc, wgc, _ = ct.stability_margins(loop)
    m = classical_margins(loop)
    assert m.gain_margin == pytest.approx(_db(gm), rel=1e-6)
    assert m.phase_margin == pytest.approx(pm, rel=1e-6)
    assert m.gain_crossover == pytest.approx(wgc, rel=1e-6)
    assert m.phase_crossover == pytest.approx(wpc, rel=1e-6)


def test_disk_margin_on_known_loops():
    # Seiler, Packard and Gahinet (2020): L = 25/(s^3 + 10 s^2 + 10 s + 10), alpha = 0.46
    L = ct.tf(25, [1, 10, 10, 10])
    alpha = disk_margin(L)
    dm, _, _ = ct.disk_margins(L, np.logspace(-1, 1, 4001))
    assert alpha == pytest.approx(dm, abs=1e-6)
    assert alpha == pytest.approx(0.46, abs=0.01)
    # a disk of size alpha guarantees the gain factor (2 + alpha)/(2 - alpha): at most
    # the classical margin (11.1 dB here)
    assert _db((2 + alpha) / (2 - alpha)) < classical_margins(L).gain_margin
    # k/s: S - 1/2 = (s - k)/(2 (s + k)), of magnitude 1/2 at every frequency: alpha = 2
    assert disk_margin(ct.tf(3, [1, 0])) == pytest.approx(2.0, rel=1e-9)
    # a static gain k: 2 |1 + k| / |1 - k|
    assert disk_margin(ct.ss([], [], [], [[0.5]]), omega=[1.0]) == pytest.approx(6.0)
    Ld = ct.sample_system(ct.tf(50, [1, 10, 0]), 0.05)
    dm, _, _ = ct.disk_margins(Ld, np.linspace(1e-3, np.pi / 0.05, 4001))
    assert disk_margin(Ld) == pytest.approx(dm, abs=1e-5)


def test_multiloop_disk_margin_of_decoupled_loops_is_the_smallest():
    L1, L2 = ct.ss(ct.tf(25, [1, 10, 10, 10])), ct.ss(ct.tf(3, [1, 2, 0]))
    L = ct.append(L1, L2)
    assert multiloop_disk_margin(L) == pytest.approx(
        min(disk_margin(L1), disk_margin(L2)), rel=1e-6
    )


def _satellite():
    # the spinning satellite (python-control's disk margin example, after MathWorks):
    # good margins one loop at a time, poor ones with both channels perturbed at once
    P = ct.ss([[0, 10], [-10, 0]], np.eye(2), [[1, 10], [-10, 1]], np.zeros((2, 2)))
    return ct.ss(P * ct.ss([], [], [], [[1, -2], [0, 1]]))


def test_multiloop_disk_margin_lies_between_its_bounds():
    L = _satellite()
    omega = np.logspace(-1, 3, 2000)  # not on its poles at +-10j
    multi = multiloop_disk_margin(L, omega=omega)
    # an upper bound: each channel perturbed alone (the other loop closed)
    G = (L.A, L.B, -L.C, -L.D)
    alone = [disk_margin(ct.ss(*broken_loop(G, i)), omega=omega) for i in range(2)]
    # a lower bound: one full complex block (sigma_max instead of mu)
    resp = np.moveaxis(L(1j * omega), -1, 0)  # python-control's response, (w, 2, 2)
    S = np.linalg.inv(np.eye(2) + resp) - 0.5 * np.eye(2)
    unstructured = 1 / np.linalg.norm(S, 2, axis=(1, 2)).max()
    assert unstructured <= multi * (1 + 1e-9)
    assert multi < min(alone) / 2  # the coupling matters: a real test of the structure
    assert unstructured > 0.0


def test_multiloop_disk_margin_agrees_with_slycot_when_installed():
    pytest.importorskip("slycot")  # control.disk_margins needs it for a MIMO loop
    omega = np.logspace(-1, 3, 2001)
    dm, _, _ = ct.disk_margins(_satellite(), omega)
    assert multiloop_disk_margin(_satellite(), omega=omega) == pytest.approx(dm, rel=1e-3)


def test_scaled_mu_bound_is_exact_on_rank_one_matrices():
    # mu of a b^H over diagonal complex perturbations is sum |a_i| |b_i|; the scaled
    # bound attains it (a known case where mu is known in closed form)
    rng = np.random.default_rng(1)
    for n in (2, 3):
        a = rng.normal(size=n) + 1j * rng.normal(size=n)
        b = rng.normal(size=n) + 1j * rng.normal(size=n)
        M = np.outer(a, b.conj())
        exact = float(np.sum(np.abs(a) * np.abs(b)))
        assert mu_scaled(M) == pytest.approx(exact, rel=1e-6)
        assert mu_scaled(M) <= np.linalg.norm(M, 2) * (1 + 1e-12)  # mu <= sigma_max


def _rounding_stiffness_loop(e1, e2):
    # a PD on the planar arm hanging at (pi, -pi/3, pi/3): gravity's stiffness is of rank
    # one (columns 1 and 2 equal, column 3 zero), so two of the loop's open-loop poles are
    # at 0 to rounding; e1, e2: that rounding (1e-16), which leaves the loop as it is
    Kp, Kd = np.diag([76.599, 205.0, 60.795]), np.diag([21.999, 13.799, 8.549])
    Mi = np.array(
        [[0.891, -1.0806, -0.0758], [-1.0806, 2.3318, -1.0995], [-0.0758, -1.0995, 2.73]]
    )
    g = np.array([-1.6106, 10.630, -9.9855])
    K = np.outer(g, [1.0, 1.0, 0.0])
    K[:, 1] += e1 * g
    K[:, 2] += e2 * np.array([1.0, -1.0, 8.0])
    Z = np.zeros((3, 3))
    return ct.ss(np.block([[Z, np.eye(3)], [K, Z]]), np.vstack([Z, Mi]), np.hstack([Kp, Kd]), Z)


def test_multiloop_disk_margin_with_open_loop_poles_at_zero_to_rounding():
    # L(0) is then 1e16 of rounding noise, and so was (I + L(0))^-1: the margin came
    # out as 3.4e-5 for e = (-2e-16, 1e-15) where it is 0.7325 (S from the closed loop)
    exact = multiloop_disk_margin(_rounding_stiffness_loop(0.0, 0.0))
    assert 0.7 < exact < 0.75
    for e in [(1e-15, 0.0), (-2e-16, 1e-15), (7e-16, -3e-16)]:
        assert multiloop_disk_margin(_rounding_stiffness_loop(*e)) == pytest.approx(
            exact, rel=1e-9
        )


# -- the arm's loops against independent linearisations ----------------------------------------


def _independent_loop(arm, ctrl, q, joint, x_ctrl, reference):
    """``L_i`` from python-control alone: ``control.linearize`` of the arm and the
    controller (forward differences), ``control.sample_system`` for a sampled one,
    wired with ``control.interconnect`` with joint ``i``'s torque cut."""
    n = q.size
    op = operating_point(arm, q)
    P = ct.linearize(arm, op.x, op.tau)
    P = ct.ss(P, inputs=arm.input_labels, outputs=arm.output_labels, name="P")
    K = ct.linearize(ctrl, x_ctrl, np.concatenate([reference, q, np.zeros(n)]))
    K = ct.ss(K, inputs=ctrl.input_labels, outputs=ctrl.output_labels, name="K")
    if ctrl.isdtime(strict=True):
        P = ct.sample_system(P, ctrl.dt, method="zoh", name="P")
    conns = [[f"P.tau[{j}]", f"K.tau[{j}]"] for j in range(n) if j != joint]
    conns += [[f"K.{s}[{j}]", f"P.{s}[{j}]"] for s in ("q", "qd") for j in range(n)]
    inputs = [f"P.tau[{joint}]"] + [f"K.q_ref[{j}]" for j in range(n)]
    T = ct.interconnect([P, K], connections=conns, inplist=inputs, outlist=[f"K.tau[{joint}]"])
    return -ct.ss(T)[0, 0]


@pytest.fixture(scope="module")
def arm():
    return controlarm.planar_arm()


@pytest.mark.parametrize("kind", ["pd", "pid"])
def test_margins_agree_with_python_control_on_an_independent_linearisation(arm, kind):
    ctrl = controlarm.pd(**PD) if kind == "pd" else controlarm.pid(**PID)
    records = loop_margins(arm, ctrl, [POSE])
    assert [r.joint for r in records] == [0, 1, 2]
    x_ctrl = operating_point(arm, POSE).tau / np.array(PID["ki"]) if kind == "pid" else []
    for r in records:
        assert r.held
        assert r.stable
        L = _independent_loop(arm, ctrl, POSE, r.joint, x_ctrl, r.reference)
        gm, pm, _, wpc, wgc, _ = ct.stability_margins(L)
        assert r.gain_margin == pytest.approx(_db(gm), abs=0.1)
        assert r.phase_margin == pytest.approx(pm, abs=0.1)
        assert r.gain_crossover == pytest.approx(wgc, rel=1e-3)
        assert r.phase_crossover == pytest.approx(wpc, rel=1e-3, abs=1e-9)
        dm, _, _ = ct.disk_margins(L, np.logspace(-3, 4, 2001))
        assert r.disk_margin == pytest.approx(dm, abs=1e-3)
        assert r.input_disk_margin <= r.disk_margin  # all joints at once: no more margin
    assert len({r.input_disk_margin for r in records}) == 1  # one per pose
    assert ct.ss(records[0].loop).nstates == 6 + ctrl.nstates


def test_margins_from_the_simulated_closed_loop(arm):
    # the closed loop of the real diagram (closed_loop with torque disturbances d[i]),
    # linearised by python-control's finite differences of its simulated right-hand side:
    # with h = d_i -> tau_i (all loops closed), h = -L_i / (1 + L_i), so L_i = -h / (1 + h)
    ctrl = controlarm.pid(**PID)
    loop = controlarm.closed_loop(arm, ctrl, disturbance=True)
    op = operating_point(arm, POSE)
    x0 = np.concatenate([op.x, op.tau / np.array(PID["ki"])])
    u0 = np.concatenate([POSE, np.zeros(3)])
    assert np.abs(loop.dynamics(0.0, x0, u0)).max() < 1e-9
    lin = ct.linearize(loop, x0, u0)
    records = loop_margins(arm, ctrl, [POSE])
    for r in records:
        i = r.joint
        h = ct.ss(lin.A, lin.B[:, [3 + i]], lin.C[[6 + i]], lin.D[[6 + i]][:, [3 + i]])
        L = ct.feedback(-h, 1, sign=1)
        gm, pm, _, _, _, _ = ct.stability_margins(L)
        assert r.gain_margin == pytest.approx(_db(gm), abs=0.1)
        assert r.phase_margin == pytest.approx(pm, abs=0.1)


def test_sampled_controller_margins_in_discrete_time(arm):
    dt = 0.002
    ctrl = controlarm.pid(**PID, dt=dt)
    records = loop_margins(arm, ctrl, [POSE])
    continuous = loop_margins(arm, controlarm.pid(**PID), [POSE])
    x_ctrl = operating_point(arm, POSE).tau / np.array(PID["ki"])
    omega = np.geomspace(1e-3, np.pi / dt, 2001)
    for r, c in zip(records, continuous, strict=True):
        assert r.loop.dt == dt
        L = _independent_loop(arm, ctrl, POSE, r.joint, x_ctrl, r.reference)
        # python-control's polynomial method loses this loop's crossings (its z-domain
        # polynomials have roots clustered at z = 1); its frd method on the exact response
        # finds them, all but the one at the Nyquist frequency, the end of the range,
        # which its definition includes (L(-1) is real): added by hand
        frd = ct.frd(L, omega, smooth=True)
        gms, pms, *_ = ct.stability_margins(frd, returnall=True)
        gms = np.append(gms, 1 / abs(L(-1.0))) if L(-1.0).real < 0 else gms
        gm = gms[np.argmin(np.abs(np.log(gms)))]
        assert r.gain_margin == pytest.approx(_db(gm), abs=0.1)
        assert r.phase_margin == pytest.approx(pms[np.argmin(np.abs(pms))], abs=0.1)
        dm, _, _ = ct.disk_margins(L, omega)
        assert r.disk_margin == pytest.approx(dm, abs=1e-3)
        # the hold delays by dt/2 about: the phase margin is smaller by w_c dt / 2
        lag = np.degrees(c.gain_crossover * dt / 2)
        assert r.phase_margin == pytest.approx(c.phase_margin - lag, abs=0.5)


# -- operating points, poses, reports ---------------------------------------------------------


def test_operating_point_of_pd_is_its_steady_offset_and_of_pid_the_pose(arm):
    g = arm.gravity(POSE)
    pd_rec = loop_margins(arm, controlarm.pd(**PD), [POSE])
    np.testing.assert_allclose(pd_rec[0].reference, POSE + g / np.array(PD["kp"]), rtol=1e-9)
    pid_rec = loop_margins(arm, controlarm.pid(**PID), [POSE])
    np.testing.assert_allclose(pid_rec[0].reference, POSE, atol=1e-12)
    # a gravity feed-forward holds the arm with no offset, and its dg/dq cancels the
    # arm's gravity stiffness in the closed loop: the poles of a PD on an arm without
    # gravity (each broken loop differs, the compensation being in the controller's path)
    comp = loop_margins(arm, controlarm.gravity_compensation(arm, controlarm.pd(**PD)), [POSE])
    np.testing.assert_allclose(comp[0].reference, POSE, atol=1e-12)
    weightless = loop_margins(arm, controlarm.pd(**PD), [POSE], params={"arm.g": 0.0})
    np.testing.assert_allclose(weightless[0].reference, POSE, atol=1e-12)
    for a, b in zip(comp, weightless, strict=True):
        pa, pb = (np.sort_complex(ct.poles(ct.feedback(r.loop, 1))) for r in (a, b))
        np.testing.assert_allclose(pa, pb, rtol=1e-8)


def test_input_disk_margin_does_not_depend_on_the_last_bits_of_the_pose(arm):
    # (pi, -pi/3, pi/3) from pose_grid(arm, 4) differs from np.pi, -np.pi / 3 in the last
    # bit; its multi-loop margin was 5.3e-15 (rounding noise in I + L(0)), 0.732 at np.pi.
    # 0.7324375650: mu's upper bound and its lower bound (max over diagonal unitary U of
    # rho(U M)) on a dense grid of 3000 frequencies, S from control.feedback, agree to 1e-12
    q = np.array([np.pi, -np.pi / 3, np.pi / 3])
    grid = pose_grid(arm, 4)
    from_grid = grid[np.argmin(np.abs(grid - q).sum(axis=1))]
    assert not np.array_equal(from_grid, q)
    bits = np.array([[0, 0, 0], [-2, -2, -4]]) * np.spacing(q)
    rec = loop_margins(arm, controlarm.pd(**PD), np.vstack([from_grid, q + bits]))
    multi = [r.input_disk_margin for r in rec[::3]]
    np.testing.assert_allclose(multi, 0.7324375650, rtol=1e-8)
    assert max(multi) <= min(r.disk_margin for r in rec)  # at most each loop's alone
    assert all(r.stable for r in rec)


def test_a_pose_the_controller_cannot_hold(arm):
    weak = controlarm.pd(**PD, tau_max=10.0)  # g(q) at joint 1 is 27 N m here
    rec = loop_margins(arm, weak, [POSE, [np.pi / 2, 0.0, 0.0]])
    assert not rec[0].held
    assert np.isnan(rec[0].phase_margin)
    assert rec[3].held  # straight up: no gravity torque
    table = margins_table(rec)
    assert "Poses not held by the controller: 1" in table


def test_pose_grid_and_poses(arm):
    grid = pose_grid(arm, 3)
    assert grid.shape == (27, 3)
    np.testing.assert_allclose(grid[0], [-np.pi] * 3)
    np.testing.assert_allclose(grid[-1], [np.pi] * 3)
    np.testing.assert_allclose(grid[1], [-np.pi, -np.pi, 0.0])  # last joint fastest
    assert pose_grid(arm, [1, 2, 1], lower=0.0, upper=1.0).tolist() == [
        [0.5, 0.0, 0.5],
        [0.5, 1.0, 0.5],
    ]
    assert len(loop_margins(arm, controlarm.pd(**PD), [1, 1, 2])) == 2 * 3
    with pytest.raises(ValueError, match="n_per_joint must be a positive integer"):
        pose_grid(arm, 0)
    with pytest.raises(ValueError, match=r"poses must be an \(m, 3\) array"):
        loop_margins(arm, controlarm.pd(**PD), np.zeros((2, 2)))


def test_errors_name_what_is_wrong(arm):
    with pytest.raises(ValueError, match=r"unknown parameter key 'pd\.kq'"):
        loop_margins(arm, controlarm.pd(**PD), [POSE], params={"pd.kq": 1.0})
    with pytest.raises(ValueError, match="must output"):
        loop_margins(arm, controlarm.pd(50.0, 10.0, n=2), [POSE])
    with pytest.raises(ValueError, match="non-empty sequence of LoopMargins"):
        margins_table([])


def test_params_reach_the_arm_and_the_controller(arm):
    base = loop_margins(arm, controlarm.pd(**PD), [POSE])
    stiffer = loop_margins(arm, controlarm.pd(**PD), [POSE], params={"pd.kp": 400.0})
    heavier = loop_margins(arm, controlarm.pd(**PD), [POSE], params={"arm.m": 20.0})
    assert stiffer[0].gain_crossover > base[0].gain_crossover
    assert heavier[0].gain_crossover < base[0].gain_crossover


def test_table_reports_the_worst_pose_per_joint(arm):
    poses = [[0.0, 0.0, 0.0], POSE]
    rec = loop_margins(arm, controlarm.pd(**PD), poses)
    table = margins_table(rec)
    lines = table.splitlines()
    assert lines[0].startswith("Loop margins over 2 poses")
    for j in range(3):
        row = next(line for line in lines if line.startswith(f"Link {j + 1}"))
        worst_pm = min(r.phase_margin for r in rec if r.joint == j)
        assert f"{worst_pm:.2f}" in row
        assert "(0.30, -0.50, 1.00)" in row  # the bent pose is the worst for every joint
    assert "Multi-loop disk margin at the plant input" in lines[-1]
    assert np.isinf(rec[0].gain_margin)  # horizontal: the phase never crosses -180 deg
    only_flat = margins_table(rec[:3])
    assert "inf  (0.00, 0.00, 0.00)" in only_flat


def test_plot_returns_a_figure(arm):
    rec = loop_margins(arm, controlarm.pid(**PID), [[0.0, 0.0, 0.0], POSE])
    fig = plot_margins(rec)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 6
    assert fig.axes[0].get_title().startswith("Worst loop: link")
