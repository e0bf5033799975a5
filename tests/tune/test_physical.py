"""Gains with physical meaning: the damping-ratio coding, the inertia envelope, the
bandwidth bounds against RK4's own amplification factor, the critically damped start."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import signal

import controlarm
from controlarm.arm import sample_urdf
from controlarm.tune import Bounds, Scenario, TuningProblem, joint_inertia
from controlarm.tune._gains import GainCoding
from controlarm.tune._physical import bandwidth_limit, physical_start

from ._small import TWO

J = (2.0, 0.5, 0.01)


def _coding():
    bounds = {"kp": ((1.0, 1.0, 0.1), (1e4, 1e3, 10.0)), "kd": (0.4, 2.5)}
    return GainCoding.from_bounds(("kp", "kd"), 3, bounds, damping={"kd": ("kp", J)})


def test_the_damping_coding_is_a_damping_ratio():
    coding = _coding()
    gains = {"kp": (400.0, 50.0, 2.0), "kd": (30.0, 4.0, 0.1)}
    z = coding.encode(gains)
    zeta = np.array(gains["kd"]) / (2 * np.sqrt(np.array(J) * gains["kp"]))
    assert_allclose(z[3:], np.log(zeta), rtol=1e-14)
    assert_allclose(z[:3], np.log(gains["kp"]), rtol=1e-14)
    back = coding.decode(z)
    for k, v in gains.items():
        assert_allclose(back[k], v, rtol=1e-13)
    x = ca.MX.sym("x", 6)
    symbolic = ca.Function("g", [x], [coding.symbolic(x)["kd"]])
    assert_allclose(np.array(symbolic(z)).ravel(), gains["kd"], rtol=1e-13)
    # per-link bounds of kp, the damping ratio's the same on every link
    assert_allclose(np.exp(coding.lower), [1.0, 1.0, 0.1, 0.4, 0.4, 0.4])
    assert coding.variable_names()[3] == "damping ratio (kd) Link 1"


def test_bad_damping_and_per_link_bounds_are_refused():
    with pytest.raises(ValueError, match="inertias must be positive"):
        GainCoding.from_bounds(
            ("kp", "kd"), 2, {"kp": (1, 2), "kd": (1, 2)}, damping={"kd": ("kp", (1.0, 0.0))}
        )
    with pytest.raises(ValueError, match=r"bounds.kp must be \(low, high\)"):
        Bounds(kp=((1.0, 5.0), (2.0, 4.0)))  # the second link's low above its high
    with pytest.raises(ValueError, match="3 entries per side for 2 links"):
        GainCoding.from_bounds(("kp",), 2, {"kp": ((1, 1, 1), (2, 2, 2))})


def test_the_envelope_is_the_largest_inertia_over_the_ranges():
    arm = controlarm.planar_arm(TWO)
    env = joint_inertia(arm).largest
    # M_11 depends on q_2 alone, M_22 is constant: a fine grid of q_2 by hand
    q2 = np.linspace(-np.pi, np.pi, 2001)
    m11 = [arm.mass_matrix([0.0, v])[0, 0] for v in q2]
    assert_allclose(env[0], max(m11), rtol=1e-3)
    assert_allclose(env[1], arm.mass_matrix([0.3, 1.1])[1, 1], rtol=1e-12)
    # the smallest on a step's poses: within the box the step spans
    sc = Scenario(amplitude=(0.5, 0.5), initial=(0.0, 0.0))
    near = joint_inertia(arm, (sc,)).smallest[0]
    box = np.linspace(-0.1, 0.6, 701)
    assert min(arm.mass_matrix([0.0, v])[0, 0] for v in box) <= near * (1 + 1e-9)
    assert near <= env[0]


@pytest.mark.parametrize("ratio", [1.0, 4.0])
def test_the_bandwidth_bound_is_within_rk4s_accuracy(ratio):
    """The fastest joint loop the bounds allow (kp at its bound, the largest damping ratio,
    at the lightest pose) keeps RK4's amplification within 1e-2 of the exact exp(lambda dt)
    on every mode, checked by RK4's stability polynomial, not by the formula."""
    dt, zeta = 1e-3, 4.0
    inertia = controlarm.tune.JointInertia(np.array([1.0]), np.array([1.0 / ratio]))
    w = bandwidth_limit(inertia, dt, None, zeta)[0]
    kp, kd = 1.0 * w**2, 2 * zeta * 1.0 * w
    for m in (1.0, 1.0 / ratio):  # the heaviest and the lightest pose
        lam = np.roots([m, kd, kp]) * dt
        rk4 = 1 + lam + lam**2 / 2 + lam**3 / 6 + lam**4 / 24
        assert np.all(np.abs(rk4) < 1)
        assert np.all(np.abs(rk4 - np.exp(lam)) < 1e-2)
    # and a sampled controller's bandwidth below 0.3 / T_s
    assert bandwidth_limit(inertia, dt, 0.01, zeta)[0] <= 0.3 / 0.01


def test_urdf_problems_code_bandwidth_and_damping_the_paper_keeps_its_gains():
    arm = controlarm.urdf_arm(sample_urdf("arm6"))
    p = TuningProblem.for_urdf(arm, controller="pd", uncertainty=None)
    coding = p.coding()
    assert "kd" in coding.damping
    kp_hi = np.exp(coding.upper[:6])
    assert kp_hi[5] < kp_hi[0]  # a wrist of 1e-3 kg m^2 is not the base
    start = physical_start(p)
    sc = p.scenarios[0]
    end = np.add(sc.initial, sc.amplitude)
    sag = np.abs(arm.gravity(end)) / np.array(start["kp"])
    J = np.array(coding.damping["kd"][1])
    zeta = np.array(start["kd"]) / (2 * np.sqrt(J * start["kp"]))
    assert np.all(zeta >= 1 - 1e-12)  # critically damped, or more where the speed binds
    # the gravity sag within the band, unless the velocity limit needs more damping than
    # the bounds allow (the wrists of arm6: 3.2 rad/s on a 0.5 rad step)
    z_hi = np.exp(coding.upper[-1])
    held = sag <= p.requirements.settling_band * np.abs(sc.amplitude)
    assert np.all(held | (zeta >= z_hi * (1 - 1e-9)))
    assert held[:3].all()
    # each joint's linear loop J qdd = -kp (q - step) - kd qd: its peak speed, from the
    # impulse response of kp / (J s^2 + kd s + kp), within the URDF's velocity limit
    limit = np.asarray(arm.velocity_limit, float)
    for i in range(6):
        sys = signal.lti([start["kp"][i]], [J[i], start["kd"][i], start["kp"][i]])
        t = np.linspace(0, 20 / np.sqrt(start["kp"][i] / J[i]), 4000)
        _, v = signal.impulse(sys, T=t)
        assert np.max(np.abs(v)) * abs(sc.amplitude[i]) <= limit[i]
    # bounds given are used; kd bounds given without damping search kd itself
    own = TuningProblem.for_urdf(arm, controller="pd", bounds=Bounds(kd=(1.0, 50.0)))
    assert own.coding().damping == {}
    paper = TuningProblem(controller="pd")
    assert paper.coding().damping == {}
    assert physical_start(paper) is None


def test_settings_rebuild_a_urdf_problems_bounds_at_their_own_step():
    """--set solver.dt=0.002 halves the bandwidths RK4 follows: kp's upper bounds / 4."""
    urdf = str(sample_urdf("arm6"))
    at_1ms = TuningProblem.from_settings({"urdf": urdf}, controller="pd")
    at_2ms = TuningProblem.from_settings({"urdf": urdf, "solver.dt": 0.002}, controller="pd")
    assert_allclose(np.array(at_2ms.bounds.kp[1]), np.array(at_1ms.bounds.kp[1]) / 4, rtol=1e-12)
    own = TuningProblem.from_settings({"urdf": urdf, "bounds.kd": [1.0, 50.0]}, controller="pd")
    assert own.bounds.kd == (1.0, 50.0)
    assert own.coding().damping == {}


def test_urdf_oddities_get_bounds_not_errors():
    """A URDF's velocity="0" (unspecified) is no limit; a joint that moves no mass (its
    last link without an <inertial>) still gets positive bounds."""
    import re

    src = Path(sample_urdf("arm6")).read_text()
    p = TuningProblem.for_urdf(
        re.sub(r'velocity="[0-9.]+"', 'velocity="0"', src, count=1).encode()
    )
    assert p.requirements.joint_velocity_limit[0] == np.inf
    i = src.rfind("<inertial>")
    bare = src[:i] + src[src.find("</inertial>", i) + len("</inertial>") :]
    # the last link bare: the wrist's envelope is what the links beyond give, or the floor
    kp = TuningProblem.for_urdf(bare.encode(), controller="pd").bounds.kp
    assert all(0 < lo < hi for lo, hi in zip(kp[0], kp[1], strict=True))
