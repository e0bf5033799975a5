"""``benchmarks/check_urdf_gains.py --rotor-inertia``: its Pinocchio arm with the rotors'
``N^2 J_m`` added by hand to CRBA's mass matrix is controlarm's ``urdf_arm(...,
rotor_inertia=, gear_ratio=)``, and the options are read or refused as documented."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.arm import sample_urdf
from tests._benchmarks import load_benchmark

pytest.importorskip("pinocchio", reason="the script's arm is Pinocchio's")
pytest.importorskip("yourdfpy", reason="urdf_arm needs the urdf extra (yourdfpy)")


chk = load_benchmark("check_urdf_gains")


def _args(rotor: str | None, ratio: str | None) -> argparse.Namespace:
    return argparse.Namespace(rotor_inertia=rotor, gear_ratio=ratio)


def test_geared_pinocchio_arm_is_controlarms_geared_arm():
    path = Path(sample_urdf("arm6"))
    rng = np.random.default_rng(21)
    jm = rng.uniform(1e-6, 3e-4, 6)
    ratio = rng.uniform(30.0, 120.0, 6)
    ours = controlarm.urdf_arm(path, rotor_inertia=jm.tolist(), gear_ratio=ratio.tolist())
    rotor = chk.reflected_inertia(
        _args(",".join(map(repr, jm.tolist())), ",".join(map(repr, ratio.tolist())))
    )
    assert_allclose(rotor, ratio**2 * jm, rtol=1e-15)
    theirs = chk.PinArm(path, ours.tip_link, list(ours.joint_names), rotor)
    rigid = chk.PinArm(path, ours.tip_link, list(ours.joint_names))
    moved = 0.0
    for _ in range(4):
        q, qd, tau = rng.uniform(-2, 2, 6), rng.normal(0, 1, 6), rng.normal(0, 10, 6)
        want = ours.forward_dynamics(q, qd, tau)
        assert_allclose(theirs.qdd(q, qd, tau), want, rtol=1e-10, atol=1e-10)
        moved = max(moved, float(np.abs(rigid.qdd(q, qd, tau) - want).max()))
    assert moved > 1.0  # the rotors change the dynamics: the test can fail


def test_rotor_options_are_read_or_refused():
    assert chk.reflected_inertia(_args(None, None)) is None
    assert_allclose(chk.reflected_inertia(_args("1e-4,2e-4", "100")), [1.0, 2.0])
    with pytest.raises(chk.CheckError, match="--gear-ratio needs --rotor-inertia"):
        chk.reflected_inertia(_args(None, "100"))
    with pytest.raises(chk.CheckError, match="comma-separated numbers, got 'a,b'"):
        chk.reflected_inertia(_args("a,b", None))
    with pytest.raises(chk.CheckError, match="1 or 2 values, got 3"):
        chk.reflected_inertia(_args("1,2", "1,2,3"))
    with pytest.raises(chk.CheckError, match="needs 6 values"):
        chk.PinArm(
            Path(sample_urdf("arm6")),
            "tool0",
            list(controlarm.urdf_arm(sample_urdf("arm6")).joint_names),
            np.ones(2),
        )
