"""``benchmarks/independent_check.py``: its hand-written arm, laws and file reading are
controlarm's, and one of its closed loops is controlarm's trajectory.

The script imports nothing of controlarm; these tests are where the two meet: the
dynamics terms, every control law on random inputs, the reading of ``gains.toml``
(against :func:`controlarm.load_controller`), energy conservation of the hand-written
arm, the fuzzy law against the packaged reference table, one whole trajectory against
:func:`controlarm.simulate` and a short run of the command line.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

import controlarm
from controlarm.fuzzy import evalfis, paper_fis
from controlarm.tune._load import arm_record
from tests._benchmarks import load_benchmark

# MATLAB evalfis of the paper's FIS (columns e, de, u), beside the work tree as in tests/fuzzy
REFERENCE_CSV = Path(__file__).resolve().parents[2] / "shared" / "data" / "paper_flc_ref.csv"


ic = load_benchmark("independent_check")


def _random_params(rng: np.random.Generator, *, payload: bool = True) -> controlarm.ArmParams:
    return controlarm.ArmParams(
        masses=rng.uniform(0.5, 2.0, 3),
        lengths=rng.uniform(0.3, 0.9, 3),
        inertias=rng.uniform(0.0, 0.8, 3),
        friction=rng.uniform(0.0, 0.5, 3).tolist(),
        payload=float(rng.uniform(0.0, 0.5)) if payload else 0.0,
        gravity=float(rng.uniform(9.0, 10.0)),
    )


def _arm(p: controlarm.ArmParams):
    return ic.Arm(
        np.array(p.masses),
        np.array(p.lengths),
        np.array(p.inertias),
        np.array(p.friction),
        p.payload,
        p.gravity,
    )


# --------------------------------------------------------------------------- the arm


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hand_written_dynamics_are_controlarms(seed):
    rng = np.random.default_rng(seed)
    p = _random_params(rng)
    arm, mine = controlarm.planar_arm(p), _arm(p)
    fd = ic.dynamics_function(mine)
    G = ic.gravity_function(mine)
    for _ in range(5):
        q, qd, tau = rng.uniform(-np.pi, np.pi, 3), rng.normal(0, 3, 3), rng.normal(0, 30, 3)
        M = ic.mass_matrix(mine, q)
        assert_allclose(M, arm.mass_matrix(q), rtol=0, atol=1e-10)
        assert_allclose(ic.gravity(mine, q), arm.gravity(q), rtol=0, atol=1e-10)
        assert_allclose(G(q.tolist()), arm.gravity(q), rtol=0, atol=1e-10)
        assert_allclose(ic.coriolis_vector(mine, q, qd), arm.coriolis_vector(q, qd), atol=1e-10)
        # C qd is C(q, qd) @ qd of controlarm's Christoffel matrix too
        assert_allclose(
            ic.coriolis_vector(mine, q, qd), arm.coriolis_matrix(q, qd) @ qd, atol=1e-10
        )
        want = arm.forward_dynamics(q, qd, tau)
        assert_allclose(ic.forward_dynamics(mine, q, qd, tau), want, rtol=1e-12, atol=1e-10)
        assert_allclose(fd(q.tolist(), qd.tolist(), tau.tolist()), want, rtol=1e-12, atol=1e-10)
        assert ic.energy(mine, q, qd) == pytest.approx(float(arm.energy(q, qd)), abs=1e-10)
        # M symmetric positive definite
        assert_allclose(M, M.T, rtol=0, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0


def test_gravity_of_many_samples_is_gravity_of_each():
    rng = np.random.default_rng(3)
    mine = _arm(_random_params(rng))
    Q = rng.uniform(-3, 3, (3, 7))
    many = ic.gravity(mine, Q)
    for k in range(Q.shape[1]):
        assert_allclose(many[:, k], ic.gravity(mine, Q[:, k]), rtol=0, atol=1e-13)


def test_energy_is_conserved_without_control_and_friction():
    rng = np.random.default_rng(4)
    mine = ic.replace(_arm(_random_params(rng)), b=np.zeros(3))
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
    kinetic = e0 - ic.energy(mine, x0[:3], np.zeros(3))
    assert kinetic > 1.0  # a real test: the arm moves
    assert abs(e1 - e0) / abs(e0) < 1e-6


# --------------------------------------------------------------------------- the fuzzy law


def test_hand_written_fis_is_the_paper_reference_table():
    if not REFERENCE_CSV.exists():
        pytest.skip(f"reference data {REFERENCE_CSV} not found (shared/ is not beside the tree)")
    data = np.loadtxt(REFERENCE_CSV, delimiter=",", skiprows=1)
    e, de, u = data.T
    assert np.abs(data[:, :2]).max() > 2  # the table reaches where no rule fires
    scalar = [ic.paper_fis(a, b) for a, b in zip(e, de, strict=True)]
    assert_allclose(scalar, u, rtol=0, atol=1e-12)
    assert_allclose(ic.paper_fis_array(e, de), u, rtol=0, atol=1e-12)


def test_hand_written_fis_is_controlarms_and_linear_inside_the_range():
    rng = np.random.default_rng(5)
    X = rng.uniform(-2.5, 2.5, (400, 2))
    mine = ic.paper_fis_array(X[:, 0], X[:, 1])
    assert_allclose(mine, evalfis(paper_fis(), X), rtol=0, atol=1e-12)
    inside = rng.uniform(-1, 1, (200, 2))
    assert_allclose(ic.paper_fis_array(inside[:, 0], inside[:, 1]), inside.sum(axis=1) / 2)


# --------------------------------------------------------------------------- control laws


def _inputs(rng: np.random.Generator, law, k: int = 40):
    """Random (q_ref, q, qd, z) points, columns, each at its own scale of the error, the
    rate and the states (the filter state about the error): some saturate the law, some
    do not."""
    scale = rng.choice([1e-4, 1e-2, 1.0], (1, k))
    q_ref = rng.uniform(-2, 2, (3, k))
    q = q_ref + rng.normal(0, 1, (3, k)) * scale
    qd = rng.normal(0, 2, (3, k)) * scale
    parts = []
    if law.kind == "pid":
        parts.append(rng.normal(0, 0.3, (3, k)) * scale)  # the integrators
    if law.filtered:
        parts.append(q_ref - q + rng.normal(0, 1, (3, k)) * scale * 1e-2)  # xf follows e
    z = np.concatenate(parts) if parts else np.zeros((0, k))
    return q_ref, q, qd, z


def _laws(rng: np.random.Generator):
    """(label, controlarm controller, hand-written Law) pairs with random gains."""
    kp, kd, ki = rng.uniform(20, 3000, 3), rng.uniform(5, 300, 3), rng.uniform(1, 2000, 3)
    tau_max = rng.uniform(40, 150, 3)
    ft = rng.uniform(0.005, 0.05, 3)
    params = _random_params(rng).replace(masses=(1.0, 0.8, 0.6))  # G within the limits
    nominal = _arm(params)
    out = []
    for derivative in ("measurement", "error"):
        for gc in (False, True):
            ctrl = controlarm.pd(
                kp,
                kd,
                tau_max=tau_max,
                derivative=derivative,
                filter_time=ft,
                arm=params if gc else None,
            )
            law = ic.Law(
                "pd",
                kp,
                kd,
                tau_max,
                derivative=derivative,
                filter_time=ft,
                gravity_model=nominal if gc else None,
            )
            out.append((f"pd {derivative} gc={gc}", ctrl, law))
        for aw in ("conditional", "back-calculation", "none"):
            ctrl = controlarm.pid(
                kp,
                ki,
                kd,
                tau_max=tau_max,
                anti_windup=aw,
                derivative=derivative,
                filter_time=ft,
                arm=params if aw == "conditional" else None,
            )
            law = ic.Law(
                "pid",
                kp,
                kd,
                tau_max,
                ki=ki,
                derivative=derivative,
                filter_time=ft,
                anti_windup=aw,
                gravity_model=nominal if aw == "conditional" else None,
            )
            out.append((f"pid {derivative} {aw}", ctrl, law))
    fkp, fkd, ku = rng.uniform(0.5, 40, 3), rng.uniform(0.1, 5, 3), rng.uniform(20, 500, 3)
    ctrl = controlarm.fuzzy_pd(fkp, fkd, ku=ku, tau_max=tau_max)
    out.append(("fuzzy_pd", ctrl, ic.Law("fuzzy_pd", fkp, fkd, tau_max, ku=ku)))
    return out


@pytest.mark.parametrize("seed", [6, 7])
def test_hand_written_laws_are_controlarms(seed):
    rng = np.random.default_rng(seed)
    for label, ctrl, law in _laws(rng):
        assert ctrl.nstates == law.nstates, label
        q_ref, q, qd, z = _inputs(rng, law)
        fn = law.function()
        tau_many, u_many = law.sampled(q_ref, q, qd, z)
        saturated = 0
        for k in range(q.shape[1]):
            u_in = np.r_[q_ref[:, k], q[:, k], qd[:, k]]
            tau, u, zdot = fn(*(v[:, k].tolist() for v in (q_ref, q, qd, z)))
            want = ctrl.output(0.0, z[:, k], u_in)
            assert_allclose(tau, want, rtol=1e-12, atol=1e-9, err_msg=label)
            assert_allclose(tau_many[:, k], want, rtol=1e-12, atol=1e-9, err_msg=label)
            assert_allclose(u_many[:, k], u, rtol=1e-12, atol=1e-9, err_msg=label)
            if law.nstates:
                assert_allclose(
                    zdot, ctrl.dynamics(0.0, z[:, k], u_in), rtol=1e-12, atol=1e-9, err_msg=label
                )
            saturated += int(np.any(np.abs(u) > law.tau_max))
        assert 0 < saturated < q.shape[1], label  # both sides of the limit were tried


# --------------------------------------------------------------------------- gains.toml


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple | np.ndarray):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v))


def _section(name: str, rec: dict, arm: dict, req: dict, scenarios: list[dict]) -> str:
    lines = [f"[{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in rec.items()]
    lines += ["", f"[{name}.arm]"] + [f"{k} = {_toml_value(v)}" for k, v in arm.items()]
    lines += ["", f"[{name}.requirements]"] + [f"{k} = {_toml_value(v)}" for k, v in req.items()]
    for sc in scenarios:
        lines += ["", f"[[{name}.scenarios]]"] + [f"{k} = {_toml_value(v)}" for k, v in sc.items()]
    return "\n".join(lines) + "\n\n"


REQ = {"overshoot": 2.0, "undershoot": 2.0, "settling_band": 0.02, "tau_max": 100.0}
STEP = [{"name": "step", "amplitude": [1.0, 1.0, 1.0], "initial": [0.0, 0.0, 0.0]}]
COMMON = {"format": 1, "reference": "step", "reference_time": 1.0, "tau_max": [100.0] * 3}
PD = {"derivative": "measurement", "filter_time": 0.01}
# gains from a run of python -m controlarm.tune (rounded), and Table 3's PD
RECORDS = {
    "pd_gc": COMMON
    | PD
    | {
        "kind": "pd",
        "kp": [3000.0, 54.61, 303.8],
        "kd": [184.5, 25.13, 61.91],
        "gravity_compensation": True,
    },
    "pid_quintic": COMMON
    | {
        "kind": "pid",
        "kp": [712.29, 533.14, 263.46],
        "ki": [2297.9, 1538.0, 546.91],
        "kd": [89.293, 44.984, 10.134],
        "reference": "quintic",
        "reference_time": 1.5,
        "derivative": "error",
        "filter_time": 0.01,
        "gravity_compensation": False,
        "anti_windup": "conditional",
    },
    "fuzzy_pd": COMMON
    | {
        "kind": "fuzzy_pd",
        "kp": [1.791, 11.564, 33.573],
        "kd": [0.39445, 1.782, 0.24511],
        "ku": [500.0, 500.0, 178.72],
    },
    "pd_paper": COMMON
    | PD
    | {
        "kind": "pd",
        "kp": [76.599, 205.0, 60.795],
        "kd": [21.999, 13.799, 8.549],
        "gravity_compensation": False,
    },
}
SSE = {"pid_quintic": {"steady_state_error": 0.1}}


@pytest.fixture(scope="module")
def gains_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("tuned") / "gains.toml"
    arm = arm_record(controlarm.ArmParams.paper())  # with the sha256 load_controller checks
    text = "".join(
        _section(name, rec, arm, REQ | SSE.get(name, {}), STEP) for name, rec in RECORDS.items()
    )
    path.write_text(text)
    return path


def test_the_file_is_read_as_controlarm_reads_it(gains_file):
    specs, skipped = ic.read_specs(gains_file.parent)
    assert skipped == []
    assert [s.name for s in specs] == list(RECORDS)
    rng = np.random.default_rng(8)
    T = np.linspace(0, 2.0, 41)
    for spec in specs:
        loaded = controlarm.load_controller(gains_file, spec.name)
        ctrl = loaded.controller
        assert ctrl.nstates == spec.law.nstates, spec.name
        q_ref, q, qd, z = _inputs(rng, spec.law, k=10)
        for k in range(q.shape[1]):
            tau, _, zdot = spec.law.evaluate(q_ref[:, k], q[:, k], qd[:, k], z[:, k])
            u_in = np.r_[q_ref[:, k], q[:, k], qd[:, k]]
            assert_allclose(tau, ctrl.output(0.0, z[:, k], u_in), atol=1e-9, err_msg=spec.name)
            if spec.law.nstates:
                assert_allclose(zdot, ctrl.dynamics(0.0, z[:, k], u_in), atol=1e-9)
        ref = spec.reference_for(spec.scenarios[0])
        assert_allclose(ref.samples(T), loaded.reference(T), rtol=0, atol=1e-12)
        assert spec.requirements.overshoot.tolist() == [2.0] * 3
    pid = specs[1]
    assert pid.law.anti_windup == "conditional"
    assert pid.requirements.steady_state_error.tolist() == [0.1] * 3
    assert specs[0].law.gravity_model is specs[0].arm


def test_arms_are_drawn_by_hand_and_reproducibly():
    f = ic.draw_factors(50, 3, 0.1, 12345)
    assert f.shape == (50, 3, 3)
    assert f.min() >= 0.9
    assert f.max() <= 1.1
    assert_allclose(f, ic.draw_factors(50, 3, 0.1, 12345))
    base = ic.Arm(np.ones(3), np.full(3, 0.5), np.full(3, 0.5), np.zeros(3), 0.3, 9.81)
    arm = base.scaled(f[0])
    assert_allclose(arm.m, f[0, 0])
    assert_allclose(arm.L, 0.5 * f[0, 1])
    assert_allclose(arm.J, 0.5 * f[0, 2])
    assert arm.payload == 0.0


# --------------------------------------------------------------------------- whole runs


@pytest.mark.parametrize("name", ["pid_quintic", "fuzzy_pd", "pd_gc"])
def test_a_trajectory_is_controlarms(gains_file, name):
    specs, _ = ic.read_specs(gains_file)
    spec = next(s for s in specs if s.name == name)
    factors = ic.draw_factors(1, 3, 0.1, 99)[0]
    plant = spec.arm.scaled(factors)
    sc = spec.scenarios[0]
    horizon = 2.0
    tr = ic.simulate(spec.law, plant, spec.reference_for(sc), horizon)

    loaded = controlarm.load_controller(gains_file, name)
    p = controlarm.ArmParams.paper()
    perturbed = controlarm.ArmParams(
        masses=np.array(p.masses) * factors[0],
        lengths=np.array(p.lengths) * factors[1],
        inertias=np.array(p.inertias) * factors[2],
    )
    loop = controlarm.closed_loop(controlarm.planar_arm(perturbed), loaded.controller)
    # simulate interpolates its inputs linearly between samples: the quintic reference at
    # 1 ms would be off by up to 3e-7 rad between them, at 0.1 ms by 1e-9
    fine = np.linspace(0.0, horizon, 10 * (tr.t.size - 1) + 1)
    resp = controlarm.simulate(
        loop, fine, loaded.reference.inputs_for(loop, fine), loaded.initial_state(), codegen=False
    )
    Y = np.asarray(resp.outputs)[:, ::10]
    labels = list(resp.output_labels)
    q = Y[[labels.index(f"q[{i}]") for i in range(3)]]
    tau = Y[[labels.index(f"tau[{i}]") for i in range(3)]]
    assert np.abs(q - tr.q).max() < 1e-6
    assert np.abs(q[:, -1] - 1).max() < 0.05  # it moved to the step
    # the torque is a stiff function of the state (kd / filter_time ~ 9000 N m/rad)
    assert np.abs(tau - tr.tau).max() < 1e-3


def test_the_command_line_reports_every_controller(gains_file, tmp_path, capsys):
    out = tmp_path / "check.json"
    argv = [str(gains_file.parent), "--arms", "2", "--horizon", "2", "--workers", "1"]
    status = ic.main([*argv, "--json", str(out), "--controllers", "pd_paper,pid_quintic"])
    printed = capsys.readouterr().out
    assert status == 1  # Table 3's PD fails on the step
    doc = json.loads(out.read_text())
    assert list(doc) == ["pd_paper", "pid_quintic"]
    for r in doc.values():
        assert r["arms"] == 2
        assert r["held"] + len(r["failures"]) == 2
        for failure in r["failures"]:
            assert len(failure["factors"]) == 9
            assert all(" link " in what for what in failure["failed"])
    paper = doc["pd_paper"]
    assert paper["held"] == 0
    assert "overshoot link 1" in paper["failures"][0]["failed"]
    assert any(d.startswith("overshoot link 1") for d in paper["nominal_failed"])
    assert "pd_paper" in printed
    assert "elapsed" in printed
    assert ic.main([str(tmp_path / "missing")]) == 2
