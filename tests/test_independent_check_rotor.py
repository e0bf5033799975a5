"""``benchmarks/independent_check.py`` with reflected rotor inertia: its hand-written arm with
``N^2 J_m`` on the mass matrix's diagonal is controlarm's ``planar_arm`` with
``rotor_inertia`` and ``gear_ratio`` (mass matrix, forward dynamics in both of its forms,
energy), read from the record controlarm writes, and conserves its energy."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

import controlarm
from controlarm.tune._load import arm_record
from tests._benchmarks import load_benchmark

ic = load_benchmark("independent_check")


def _geared_params(rng: np.random.Generator) -> controlarm.ArmParams:
    return controlarm.ArmParams(
        masses=tuple(rng.uniform(0.5, 2.0, 3).tolist()),
        lengths=tuple(rng.uniform(0.3, 0.9, 3).tolist()),
        inertias=tuple(rng.uniform(0.0, 0.8, 3).tolist()),
        friction=rng.uniform(0.0, 0.5, 3).tolist(),
        payload=float(rng.uniform(0.0, 0.5)),
        rotor_inertia=rng.uniform(1e-4, 1e-3, 3).tolist(),
        gear_ratio=rng.uniform(20.0, 150.0, 3).tolist(),
    )


def test_reflected_inertia_is_read_from_the_record():
    p = _geared_params(np.random.default_rng(10))
    mine = ic.Arm.from_record(arm_record(controlarm.planar_arm(p)))
    want = np.array(p.gear_ratio) ** 2 * np.array(p.rotor_inertia)
    assert_allclose(mine.rotor, want, rtol=1e-15)
    # an arm without rotors has none (the paper's arm as published)
    plain = ic.Arm.from_record(arm_record(controlarm.planar_arm(controlarm.ArmParams.paper())))
    assert plain.rotor is None


@pytest.mark.parametrize("seed", [11, 12])
def test_hand_written_geared_dynamics_are_controlarms(seed):
    rng = np.random.default_rng(seed)
    p = _geared_params(rng)
    arm = controlarm.planar_arm(p)
    mine = ic.Arm.from_record(arm_record(arm))
    rigid = ic.replace(mine, rotor=None)
    fd = ic.dynamics_function(mine)
    for _ in range(4):
        q, qd, tau = rng.uniform(-np.pi, np.pi, 3), rng.normal(0, 3, 3), rng.normal(0, 30, 3)
        M = ic.mass_matrix(mine, q)
        assert_allclose(M, arm.mass_matrix(q), rtol=0, atol=1e-10)
        # the rotors are a constant diagonal on top of the rigid arm's M
        assert_allclose(M - ic.mass_matrix(rigid, q), np.diag(mine.rotor), rtol=0, atol=1e-12)
        want = arm.forward_dynamics(q, qd, tau)
        assert_allclose(ic.forward_dynamics(mine, q, qd, tau), want, rtol=1e-12, atol=1e-10)
        assert_allclose(fd(q.tolist(), qd.tolist(), tau.tolist()), want, rtol=1e-12, atol=1e-10)
        assert ic.energy(mine, q, qd) == pytest.approx(float(arm.energy(q, qd)), abs=1e-9)


def test_geared_arm_conserves_energy_without_control_and_friction():
    mine = ic.replace(
        ic.Arm.from_record(
            arm_record(controlarm.planar_arm(_geared_params(np.random.default_rng(13))))
        ),
        b=np.zeros(3),
    )
    fd = ic.dynamics_function(mine)
    zero = [0.0, 0.0, 0.0]

    def f(t, x):
        xs = x.tolist()
        return xs[3:] + fd(xs[:3], xs[3:], zero)

    x0 = np.r_[0.3, -0.8, 1.2, 2.0, -1.5, 3.0]
    sol = solve_ivp(f, (0, 3.0), x0, method="Radau", rtol=ic.RTOL, atol=ic.ATOL, t_eval=[3.0])
    assert sol.success
    e0 = ic.energy(mine, x0[:3], x0[3:])
    e1 = ic.energy(mine, sol.y[:3, -1], sol.y[3:, -1])
    rotor_part = 0.5 * float(np.sum(mine.rotor * x0[3:] ** 2))
    assert rotor_part > 1.0  # the rotors hold a real share of the energy
    assert abs(e1 - e0) / abs(e0) < 1e-6


@pytest.mark.parametrize(
    "change",
    [{"coulomb": (0.5, 0.0, 0.0)}, {"static": (0.0, 0.7, 0.0)}, {"motor_max_torque": (50.0,) * 3}],
)
def test_what_the_hand_written_arm_does_not_model_is_refused(change):
    p = controlarm.ArmParams.paper().replace(**change)
    key = next(iter(change))
    with pytest.raises(ValueError, match=f"arm {key} = .* is not modelled here"):
        ic.Arm.from_record(arm_record(controlarm.planar_arm(p)))
