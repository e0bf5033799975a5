"""``benchmarks/check_urdf_gains.py``: its Pinocchio arm and hand-written laws are controlarm's.

The script imports nothing of controlarm; here the two meet on seeded random states:
the chain Pinocchio keeps (cut at the tip link, the fingers locked) has controlarm's
joints, its gravity and its forward dynamics with the URDF's damping are the arm's,
and the law of each structure the command line tunes (``pd``, ``pd_gc``, ``pid``,
``pid_quintic``) gives the torque and state derivatives of controlarm's controller,
inside and beyond the torque limit (where the conditional anti-windup holds).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.arm import sample_urdf
from controlarm.tune import KINDS
from tests._benchmarks import load_benchmark

pytest.importorskip("pinocchio", reason="the script's arm is Pinocchio's")
pytest.importorskip("yourdfpy", reason="urdf_arm needs the urdf extra (yourdfpy)")


chk = load_benchmark("check_urdf_gains")

ARMS = {"arm6": None, "arm7": "hand"}  # URDF -> tip link (arm7's fingers hang below it)


@pytest.fixture(scope="module", params=sorted(ARMS))
def arms(request):
    path, tip = sample_urdf(request.param), ARMS[request.param]
    arm = controlarm.urdf_arm(path, tip_link=tip)
    return arm, chk.PinArm(path, arm.tip_link, list(arm.joint_names))


def test_pinocchio_arm_is_controlarm_arm(arms):
    arm, pin_arm = arms
    assert pin_arm.n == arm.n_links
    assert_allclose(pin_arm.b, arm.damping, rtol=0, atol=0)
    assert_allclose(pin_arm.limits["velocity"], arm.velocity_limit, rtol=0, atol=0)
    assert_allclose(pin_arm.limits["lower"], arm.lower, rtol=0, atol=0)
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = rng.uniform(-1.5, 1.5, arm.n_links)
        qd = rng.uniform(-2.0, 2.0, arm.n_links)
        tau = rng.uniform(-20.0, 20.0, arm.n_links)
        g = np.asarray(arm.gravity(q), float).ravel()
        assert_allclose(pin_arm.gravity(q), g, rtol=1e-10, atol=1e-9 * np.abs(g).max())
        qdd = np.asarray(arm.forward_dynamics(q, qd, tau), float).ravel()
        assert_allclose(pin_arm.qdd(q, qd, tau), qdd, rtol=1e-8, atol=1e-8 * np.abs(qdd).max())


def test_wrong_joints_are_refused():
    path = sample_urdf("arm7")
    with pytest.raises(chk.CheckError, match="has the joints"):
        chk.PinArm(path, "link6", [f"joint{i}" for i in range(1, 8)])


STRUCTURES = {  # the command line's names: (kind, record options as gains.toml writes them)
    "pd": ("pd", {}),
    "pd_gc": ("pd", {"gravity_compensation": True}),
    "pid": ("pid", {"anti_windup": "conditional"}),
    "pid_quintic": (
        "pid",
        {"anti_windup": "conditional", "derivative": "error", "reference": "quintic"},
    ),
}


@pytest.mark.parametrize("name", sorted(STRUCTURES))
def test_law_is_controlarm_controller(name):
    path = sample_urdf("arm6")
    arm = controlarm.urdf_arm(path)
    pin_arm = chk.PinArm(path, arm.tip_link, list(arm.joint_names))
    n, rng = arm.n_links, np.random.default_rng(11)
    kind, options = STRUCTURES[name]
    gains = {"kp": rng.uniform(50, 500, n), "kd": rng.uniform(1, 30, n)}
    if kind == "pid":
        gains["ki"] = rng.uniform(10, 300, n)
    tau_max = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
    rec = {
        "kind": kind,
        **{k: v.tolist() for k, v in gains.items()},
        "derivative": options.get("derivative", "measurement"),
        "filter_time": 0.01,
        "gravity_compensation": options.get("gravity_compensation", False),
        "reference": options.get("reference", "step"),
        "reference_time": 1.5,
        "tau_max": tau_max.tolist(),
        **({"anti_windup": options["anti_windup"]} if "anti_windup" in options else {}),
    }
    law = chk.read_law(name, rec)
    build = {k: rec[k] for k in KINDS[kind].options}
    ctrl = KINDS[kind].build(arm, gains, tau_max=tuple(tau_max), **build)
    for scale in (0.01, 0.3, 2.0):  # inside the limit, at it, well beyond (the hold)
        q = rng.uniform(-1, 1, n)
        qd = rng.uniform(-1, 1, n)
        q_ref = q + scale * rng.uniform(-1, 1, n)
        z = scale * rng.uniform(-1, 1, ctrl.nstates)
        g = pin_arm.gravity(q) if law.gravity else 0.0
        tau, u, zdot = chk.command(law, q_ref, q, qd, z, g)
        inputs = np.concatenate([q_ref, q, qd])
        assert ctrl.nstates == law.nz
        assert_allclose(tau, np.ravel(ctrl.output(0.0, z, inputs)), rtol=1e-10, atol=1e-9)
        if law.nz:
            assert_allclose(zdot, np.ravel(ctrl.dynamics(0.0, z, inputs)), rtol=1e-10, atol=1e-9)
        if scale == 2.0:
            assert np.any(np.abs(u) > tau_max)  # the limit is exercised
