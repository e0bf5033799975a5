"""The cheap parts of ``benchmarks/identify_arm6_to_tune.py`` (the 20-minute run is not here).

The true-arm writer is checked through two readers that are not it: controlarm's
``urdf_arm`` and Pinocchio read the written file, and their masses, centres of mass,
friction and gravity are compared with the CAD file's moved by the documented ranges
(not with the writer's own factors alone). The log's sensors (17-bit encoder, 1 % RMS
torque noise) and the CSV's columns are checked against the documented log format;
the checker's ``--feedforward-model`` and ``--plant-urdf`` against Pinocchio's own
reading of the true arm's URDF.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controlarm.arm import sample_urdf, urdf_arm
from controlarm.identify import read_log
from tests._benchmarks import load_benchmark

pytest.importorskip("yourdfpy", reason="urdf_arm needs the urdf extra (yourdfpy)")


@pytest.fixture(scope="module")
def example():
    return load_benchmark("identify_arm6_to_tune")


@pytest.fixture(scope="module")
def cad():
    return urdf_arm(sample_urdf("arm6"))


@pytest.fixture(scope="module")
def written(example, cad, tmp_path_factory):
    """The true arm's URDF written once: (path, what was moved, its urdf_arm)."""
    text, moved = example.true_arm_urdf(Path(sample_urdf("arm6")), seed=3, cad=cad)
    path = tmp_path_factory.mktemp("true") / "true_arm.urdf"
    example.write_text(path, text)
    return path, moved, urdf_arm(path, coulomb="urdf")


def _config(q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration of arm6's angles (its last joint is continuous)."""
    return np.r_[q[:5], np.cos(q[5]), np.sin(q[5])]


def test_true_arm_has_the_moved_masses_and_friction(example, cad, written):
    _, moved, true = written
    assert true.joint_names == cad.joint_names
    assert_allclose(true.effort_limit, cad.effort_limit)  # the geometry and limits stay
    mt, mc = true.theta_values()["m"], cad.theta_values()["m"]
    flange = 0.35  # the fixed flange merged into the last link is not moved
    own = (mc - np.r_[0, 0, 0, 0, 0, flange], mt - np.r_[0, 0, 0, 0, 0, flange])
    ratio = own[1] / own[0]
    assert np.all((np.abs(ratio - 1) >= 0.1 - 1e-12) & (np.abs(ratio - 1) <= 0.2 + 1e-12))
    factors = [moved["links"][k]["mass_factor"] for k in cad.link_names]
    assert_allclose(ratio, factors, rtol=1e-12)
    assert_allclose(true.theta_values()["coulomb"], example.TRUE_COULOMB, rtol=0, atol=0)
    b_ratio = true.theta_values()["b"] / cad.theta_values()["b"]
    assert np.all((b_ratio >= 1.5) & (b_ratio <= 2.5))
    # the centre of mass of each link (flange merged: its own com; the last one's moves less)
    shift = (true.theta_values()["c"] - cad.theta_values()["c"]).reshape(6, 3)
    assert np.all(np.abs(shift[:5]) <= example.COM_SHIFT + 1e-12)
    assert np.abs(shift).max() > 1e-4  # moved at all


def test_true_arm_gravity_by_pinocchio(written):
    """Pinocchio's reading of the written file has controlarm's gravity (another parser)."""
    pin = pytest.importorskip("pinocchio")
    path, _, true = written
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-2, 2, 6)
        g = pin.computeGeneralizedGravity(model, data, _config(q))
        assert_allclose(g, true.gravity(q), atol=1e-10)


def test_write_new_never_overwrites(example, tmp_path):
    p = tmp_path / "a.txt"
    example.write_text(p, "first")
    with pytest.raises(FileExistsError):
        example.write_text(p, "second")
    assert p.read_text() == "first"
    assert [f.name for f in tmp_path.iterdir()] == ["a.txt"]  # no temporary left


def test_sensed_log_and_its_columns(example, tmp_path):
    """Encoder counts of 2 pi / 2^17, noise 1 % of the RMS, CSV header t, q[i], tau[i]."""
    rng = np.random.default_rng(1)
    t = np.arange(4000) / 1000.0
    q = np.sin(np.outer(t, np.arange(1, 7)))
    tau = 10 * np.cos(np.outer(t, np.arange(1, 7)))
    log, sigma = example.sensed(t, q, tau, rng)
    step = 2 * np.pi / 2**17
    assert_allclose(log["q"] / step, np.round(log["q"] / step), atol=1e-6)
    assert np.abs(log["q"] - q).max() <= step / 2 + 1e-15
    assert_allclose(sigma, 0.01 * np.sqrt(np.mean(tau**2, axis=0)))
    noise = (log["tau"] - tau).std(axis=0)
    assert_allclose(noise, sigma, rtol=0.1)  # 4000 samples: within 10 %
    path = example.write_log_new(tmp_path / "log.csv", log)
    header = path.read_text().splitlines()[0].split(",")
    assert header == ["t", *(f"q[{i}]" for i in range(6)), *(f"tau[{i}]" for i in range(6))]
    back = read_log(path)
    assert_allclose(back["q"], log["q"], rtol=0, atol=0)
    assert_allclose(back["tau"], log["tau"], rtol=0, atol=0)
    with pytest.raises(FileExistsError):
        example.write_log_new(path, log)


def _model_text(arm) -> str:
    """A model file's ``[arm.links.*]`` tables of ``arm``'s values, written here."""
    v = arm.theta_values()
    lines = ['format = "controlarm-model"', "[arm]", 'kind = "urdf"']
    for i, link in enumerate(arm.link_names):
        lines += [f"[arm.links.{link}]", f"mass = {float(v['m'][i])!r}"]
        lines += [f"com = {v['c'][3 * i : 3 * i + 3].tolist()}"]
        lines += [f"inertia = {v['I'][6 * i : 6 * i + 6].tolist()}"]
    return "\n".join(lines) + "\n"


def test_checker_feedforward_and_plant(example, cad, written, tmp_path):
    """``--feedforward-model`` of the true arm's values gives Pinocchio's gravity of the
    true URDF; ``--plant-urdf`` simulates that file with its URDF Coulomb friction."""
    pin = pytest.importorskip("pinocchio")
    checker = load_benchmark("check_urdf_gains")
    path, _, true = written
    cad_path = Path(sample_urdf("arm6"))
    joints = list(cad.joint_names)
    arm = checker.PinArm(cad_path, cad.tip_link, joints)
    model_file = tmp_path / "model.toml"
    model_file.write_text(_model_text(true))
    checker.feedforward_model(arm, str(model_file), cad_path)
    ref = pin.buildModelFromUrdf(str(path))
    data = ref.createData()
    q = np.random.default_rng(2).uniform(-2, 2, 6)
    want = pin.computeGeneralizedGravity(ref, data, _config(q))
    assert_allclose(arm.gravity(q), want, atol=1e-10)
    plant = checker.with_plant(arm, str(path), "urdf", 1e-4, cad.tip_link, joints)
    assert_allclose(plant.coulomb, example.TRUE_COULOMB)
    assert_allclose(plant.gravity(q), want, atol=1e-10)  # the law's feed-forward kept
    qd, tau = np.full(6, 0.5), np.zeros(6)
    b = true.theta_values()["b"]
    dry = plant.coulomb * np.tanh(qd / 1e-4)
    want_qdd = pin.aba(ref, data, _config(q), qd, tau - b * qd - dry)
    assert_allclose(plant.qdd(q, qd, tau), want_qdd, atol=1e-9)
