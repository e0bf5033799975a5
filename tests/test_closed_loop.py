"""Closed loops: wiring by name, labels, parameter isolation, behaviour, errors."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import PAPER_GAINS

T3 = np.linspace(0, 3, 301)


def tight(**extra):
    return {"solve_ivp_kwargs": {"rtol": 1e-9, "atol": 1e-11, "method": "LSODA"}} | extra


def test_labels_of_closed_loop(paper_arm):
    loop = controlarm.closed_loop(paper_arm, controlarm.pid(**PAPER_GAINS["pid"]))
    assert loop.input_labels == ["q_ref[0]", "q_ref[1]", "q_ref[2]"]
    assert loop.output_labels == [f"{s}[{i}]" for s in ("q", "qd", "tau") for i in range(3)]
    assert loop.state_labels[:3] == ["arm_q[0]", "arm_q[1]", "arm_q[2]"]
    assert loop.state_labels[-3:] == ["pid_xi[0]", "pid_xi[1]", "pid_xi[2]"]
    dist = controlarm.closed_loop(paper_arm, controlarm.pd(**PAPER_GAINS["pd"]), disturbance=True)
    assert dist.input_labels[3:] == ["d[0]", "d[1]", "d[2]"]
    ctc = controlarm.closed_loop(paper_arm, controlarm.computed_torque(paper_arm, 100, 20))
    assert ctc.input_labels[3:6] == ["qd_ref[0]", "qd_ref[1]", "qd_ref[2]"]


@pytest.mark.parametrize(
    ("make", "atol"),
    [
        (lambda arm: controlarm.pd(**PAPER_GAINS["pd"]), 2e-5),
        (lambda arm: controlarm.pid(**PAPER_GAINS["pid"]), 2e-5),
        (lambda arm: controlarm.computed_torque(arm, 100.0, 20.0), 2e-5),
        # switching right-hand sides: fixed-step RK4 is first order at each switch
        (
            lambda arm: controlarm.pid(
                **PAPER_GAINS["pid"], tau_max=40.0, anti_windup="conditional"
            ),
            3e-4,
        ),
        (lambda arm: controlarm.pd(**PAPER_GAINS["pd"], tau_max=30.0), 3e-4),
        (lambda arm: controlarm.computed_torque(arm, 100.0, 20.0, tau_max=60.0), 3e-4),
    ],
    ids=["pd", "pid", "computed_torque", "pid-sat-aw", "pd-sat", "computed_torque-sat"],
)
def test_simulate_agrees_with_input_output_response(paper_arm, make, atol):
    loop = controlarm.closed_loop(paper_arm, make(paper_arm))
    U = controlarm.step(1.0, n=3).inputs_for(loop, T3)
    ref = ct.input_output_response(loop, T3, U, 0, **tight())
    for method, kw in (("cvodes", {}), ("rk4", {"substeps": 10})):
        ours = controlarm.simulate(loop, T3, U, 0, method=method, **kw)
        assert ours.output_labels == ref.output_labels
        assert ours.state_labels == ref.state_labels
        # the torque jumps at saturation corners; angles and rates are smooth
        assert_allclose(ours.outputs[:6], ref.outputs[:6], atol=atol)
        assert_allclose(ours.outputs[6:], ref.outputs[6:], atol=2e-2)


def test_pid_removes_gravity_error_where_pd_does_not(paper_arm):
    T = np.linspace(0, 12, 1201)
    pd_loop = controlarm.closed_loop(paper_arm, controlarm.pd([90, 100, 75], [30, 15, 15]))
    pid_loop = controlarm.closed_loop(
        paper_arm, controlarm.pid([90, 100, 75], [100] * 3, [30, 15, 15])
    )
    e_pd = 1.0 - controlarm.simulate(pd_loop, T, 1.0).outputs[:3, -1]
    e_pid = 1.0 - controlarm.simulate(pid_loop, T, 1.0).outputs[:3, -1]
    # a PD holds the arm where kp e = g(q): about g/kp, a few percent of the step
    q_end = 1.0 - e_pd
    assert_allclose(e_pd, paper_arm.gravity(q_end) / [90, 100, 75], rtol=1e-4)
    assert np.all(np.abs(e_pd) > 0.01)
    assert np.all(np.abs(e_pid) < 1e-5)


def test_computed_torque_tracks_quintic_exactly(paper_arm):
    ref = controlarm.quintic([0.0, 0.0, 0.0], [1.0, -0.5, 0.8], t0=0.0, tf=1.5)
    loop = controlarm.closed_loop(paper_arm, controlarm.computed_torque(paper_arm, 100, 20))
    T = np.linspace(0, 2, 2001)
    resp = controlarm.simulate(loop, T, ref.inputs_for(loop, T), rtol=1e-10, atol=1e-12)
    err = ref(T) - resp.outputs[:3]
    assert np.max(np.abs(err)) < 1e-4  # input interpolation between samples is the only error
    # with a 10 % wrong mass model, it no longer tracks exactly
    wrong = controlarm.ArmParams.paper().replace(masses=(1.1, 1.1, 1.1))
    loop2 = controlarm.closed_loop(paper_arm, controlarm.computed_torque(wrong, 100, 20))
    err2 = ref(T) - controlarm.simulate(loop2, T, ref.inputs_for(loop2, T)).outputs[:3]
    assert np.max(np.abs(err2)) > 10 * np.max(np.abs(err))


def test_anti_windup_reduces_overshoot_after_saturation():
    arm1 = controlarm.planar_arm(controlarm.ArmParams([1.0], [0.5], [0.5], gravity=0.0))
    T = np.linspace(0, 6, 1201)
    overshoot = {}
    for mode in ("none", "conditional", "back-calculation"):
        ctrl = controlarm.pid(200.0, 400.0, 30.0, n=1, tau_max=15.0, anti_windup=mode)
        resp = controlarm.simulate(controlarm.closed_loop(arm1, ctrl), T, 1.0)
        assert np.max(np.abs(resp.outputs[2])) <= 15.0 + 1e-9  # the limit holds
        overshoot[mode] = resp.outputs[0].max() - 1.0
    assert overshoot["none"] > 0.2
    assert overshoot["conditional"] < 0.5 * overshoot["none"]
    assert overshoot["back-calculation"] < 0.5 * overshoot["none"]


def test_disturbance_input_adds_torque(paper_arm):
    loop = controlarm.closed_loop(
        paper_arm, controlarm.gravity_compensation(paper_arm), disturbance=True
    )
    # gravity compensated: a constant disturbance d accelerates the arm as M^-1 d
    d = np.array([1.0, 0.0, 0.0])
    U = np.zeros((6, 2))
    U[3:] = d[:, None]
    resp = controlarm.simulate(loop, [0, 1e-3], U)
    qdd = resp.states[3:, 1] / 1e-3
    assert_allclose(qdd, np.linalg.solve(paper_arm.mass_matrix(np.zeros(3)), d), rtol=1e-3)


def test_three_single_link_pids_read_their_own_gains(paper_arm):
    gains = [(50.0, 5.0, 2.0), (120.0, 1.0, 8.0), (300.0, 0.0, 20.0)]
    pids = [controlarm.pid(*g, n=1, name=f"pid{i}") for i, g in enumerate(gains)]
    conns = []
    for i in range(3):
        conns += [
            [f"arm.tau[{i}]", f"pid{i}.tau[0]"],
            [f"pid{i}.q[0]", f"arm.q[{i}]"],
            [f"pid{i}.qd[0]", f"arm.qd[{i}]"],
        ]
    loop = ct.interconnect(
        [paper_arm, *pids],
        connections=conns,
        inplist=[f"pid{i}.q_ref[0]" for i in range(3)],
        inputs=[f"q_ref[{i}]" for i in range(3)],
        outlist=[f"pid{i}.tau[0]" for i in range(3)],
        outputs=[f"tau[{i}]" for i in range(3)],
    )
    # interconnect merged the parameters into one dict: each key exists once
    assert {k for k in loop.params if k.endswith(".kp")} == {"pid0.kp", "pid1.kp", "pid2.kp"}
    x0 = np.r_[0.1, -0.2, 0.3, 0.5, 0.5, 0.5, 0.01, 0.02, 0.03]
    r = np.array([1.0, 1.0, 1.0])
    expected = [
        kp * (r[i] - x0[i]) + ki * x0[6 + i] - kd * x0[3 + i]
        for i, (kp, ki, kd) in enumerate(gains)
    ]
    assert_allclose(loop.output(0, x0, r), expected, rtol=1e-13)
    blk = controlarm.compile_system(loop)
    assert_allclose(np.array(blk.out(0, x0, r, blk.param_vector())).ravel(), expected, rtol=1e-13)
    # and changing one block's gain per simulation leaves the others alone
    override = {"pid1.kp": 10.0}
    expected[1] = 10.0 * (1 - x0[1]) + 1.0 * x0[7] - 8.0 * x0[4]
    assert_allclose(loop.output(0, x0, r, params=override), expected, rtol=1e-13)
    # along a whole simulation, each torque follows its own block's law and gains
    T = np.linspace(0, 1, 101)
    for over in ({}, override):
        resp = controlarm.simulate(loop, T, 1.0, x0, params=over)
        X = resp.states
        for i, (kp, ki, kd) in enumerate(gains):
            kp = over.get(f"pid{i}.kp", kp)
            assert_allclose(
                resp.outputs[i],
                kp * (1 - X[i]) + ki * X[6 + i] - kd * X[3 + i],
                rtol=1e-12,
                atol=1e-12,
            )


def test_gains_change_per_simulation_without_rebuilding(paper_arm):
    loop = controlarm.closed_loop(paper_arm, controlarm.pd(**PAPER_GAINS["pd"]))
    T = np.linspace(0, 2, 201)
    soft = controlarm.simulate(loop, T, 1.0, params={"pd.kp": [20, 20, 20]})
    stiff = controlarm.simulate(loop, T, 1.0, params={"pd.kp": [400, 400, 400]})
    assert np.all(np.abs(1 - stiff.outputs[:3, -1]) < np.abs(1 - soft.outputs[:3, -1]))
    ref = ct.input_output_response(loop, T, 1.0, params={"pd.kp": [400, 400, 400]}, **tight())
    assert_allclose(stiff.outputs[:3], ref.outputs[:3], atol=1e-5)


def test_unknown_parameter_key_is_an_error(paper_arm):
    loop = controlarm.closed_loop(paper_arm, controlarm.pid(**PAPER_GAINS["pid"]))
    with pytest.raises(
        ValueError, match=r"unknown parameter key 'pid.kq' \(did you mean 'pid.kp'"
    ):
        controlarm.simulate(loop, T3, 1.0, params={"pid.kq": 1.0})
    with pytest.raises(ValueError, match=r"known: arm\.J, arm\.L"):
        ct.input_output_response(loop, T3, 1.0, params={"kp": 1.0})
    with pytest.raises(ValueError, match="must have 3 entries, got 2"):
        controlarm.simulate(loop, T3, 1.0, params={"pid.kp": [1.0, 2.0]})


def test_mistyped_signal_is_an_error(paper_arm):
    ctrl = controlarm.pd(**PAPER_GAINS["pd"])
    # wiring by name with a python-control block whose input is misspelled
    bad = ct.ss(
        [],
        [],
        [],
        np.zeros((3, 3)),
        inputs=["qq[0]", "qq[1]", "qq[2]"],
        outputs=[f"tau[{i}]" for i in range(3)],
        name="bad",
    )
    with pytest.warns(UserWarning, match="Unused input"):  # python-control only warns
        loop = ct.interconnect(
            [paper_arm, bad],
            inputs=[],
            outputs=["q[0]"],
            ignore_outputs=["q[1]", "q[2]", "qd[0]", "qd[1]", "qd[2]"],
        )
    with pytest.raises(ValueError, match=r"unconnected input\(s\) in .*bad.qq\[0\]"):
        controlarm.simulate(loop, T3)
    with pytest.raises(ValueError, match="match no arm output"):
        controlarm.closed_loop(paper_arm, bad)
    with pytest.raises(ValueError, match="same name"):
        controlarm.closed_loop(paper_arm, controlarm.pd(1, 1, n=3, name="arm"))
    two = controlarm.planar_arm(controlarm.ArmParams([1, 1], [1, 1], [0, 0]))
    with pytest.raises(ValueError, match=r"must output \['tau\[0\]', 'tau\[1\]'"):
        controlarm.closed_loop(two, controlarm.pd(1, 1, n=1))
    assert ctrl.ninputs == 9


# -- the compile cache ------------------------------------------------------------------


# -- ClosedLoop is constructed, not a class swap ---------------------------------------------


@pytest.mark.parametrize("disturbance", [False, True], ids=["plain", "disturbance"])
def test_closed_loop_is_built_as_what_interconnect_builds(paper_arm, disturbance):
    ctrl = controlarm.pd(**PAPER_GAINS["pd"])
    loop = controlarm.closed_loop(paper_arm, ctrl, disturbance=disturbance, name="cl")
    assert type(loop) is controlarm.ClosedLoop
    # the system control.interconnect builds from the same fully qualified signals
    taus = [f"tau[{i}]" for i in range(3)]
    connections = [[f"arm.{s}", f"pd.{s}"] for s in taus] + [
        [f"pd.{s}[{i}]", f"arm.{s}[{i}]"] for s in ("q", "qd") for i in range(3)
    ]
    inplist = [f"pd.q_ref[{i}]" for i in range(3)]
    inputs = [f"q_ref[{i}]" for i in range(3)]
    if disturbance:
        inplist += [f"arm.{s}" for s in taus]
        inputs += [f"d[{i}]" for i in range(3)]
    ref = ct.interconnect(
        [paper_arm, ctrl],
        connections=connections,
        inplist=inplist,
        outlist=[f"arm.q[{i}]" for i in range(3)]
        + [f"arm.qd[{i}]" for i in range(3)]
        + [f"pd.{s}" for s in taus],
        inputs=inputs,
        outputs=[f"{s}[{i}]" for s in ("q", "qd", "tau") for i in range(3)],
        name="cl",
    )
    assert type(ref) is ct.InterconnectedSystem
    assert set(vars(loop)) == set(vars(ref))
    assert loop.syslist[0] is paper_arm
    assert loop.syslist[1] is ctrl
    for attr in ("name", "input_labels", "output_labels", "state_labels", "dt"):
        assert getattr(loop, attr) == getattr(ref, attr), attr
    assert loop.connection_type == ref.connection_type == "explicit"
    assert loop.params.keys() == ref.params.keys()
    for key, value in ref.params.items():
        assert_allclose(loop.params[key], value, rtol=0)
    for attr in ("connect_map", "input_map", "output_map"):
        assert_allclose(getattr(loop, attr), getattr(ref, attr), rtol=0)
    assert loop.unused_signals() == ref.unused_signals()
    # it compiles, and simulates with python-control like the reference
    assert controlarm.compile_system(loop).outputs == tuple(ref.output_labels)
    T = np.linspace(0, 0.2, 21)
    a = ct.input_output_response(loop, T, 1.0, params={"pd.kp": 50.0}, **tight())
    b = ct.input_output_response(ref, T, 1.0, params={"pd.kp": 50.0}, **tight())
    assert_allclose(a.outputs, b.outputs, rtol=1e-12, atol=1e-12)


def test_closed_loop_keeps_rejecting_unknown_keys(paper_arm):
    loop = controlarm.closed_loop(paper_arm, controlarm.pid(**PAPER_GAINS["pid"]))
    assert type(loop) is controlarm.ClosedLoop
    with pytest.raises(ValueError, match=r"unknown parameter key 'pid\.kq'"):
        ct.input_output_response(loop, T3[:11], 1.0, params={"pid.kq": 1.0})
    with pytest.raises(ValueError, match=r"unknown parameter key 'pid\.kq'"):
        loop.output(0.0, np.zeros(loop.nstates), np.zeros(3), params={"pid.kq": 1.0})
