"""The TOML model file: written atomically, never over a file without force, read back."""

import tomllib

import numpy as np
import pytest

from controlarm import ArmParams, planar_arm
from controlarm.arm import sample_urdf, urdf_arm
from controlarm.identify import identify, load_model, read_model, write_model

from ._logs import log

TRUE = ArmParams.paper().replace(masses=(1.2, 0.8, 1.1), friction=0.2, coulomb=0.3)


@pytest.fixture(scope="module")
def result():
    return identify(planar_arm(), log(planar_arm(TRUE), duration=3.0))


def test_planar_model_round_trip(tmp_path, result):
    path = write_model(tmp_path / "model.toml", result)
    doc = tomllib.loads(path.read_text())
    assert doc["arm"]["kind"] == "planar"
    assert set(doc["std"]) >= {"masses", "inertias", "friction", "coulomb", "static"}
    assert doc["identification"]["sha256"] == result.sha256
    arm = load_model(path)
    assert arm.arm_params == result.arm.arm_params
    np.testing.assert_allclose(arm.arm_params.masses, TRUE.masses, atol=1e-8)


def test_never_overwrites_without_force(tmp_path, result):
    path = tmp_path / "model.toml"
    path.write_text("keep me")
    with pytest.raises(FileExistsError, match="exists"):
        write_model(path, result)
    assert path.read_text() == "keep me"
    write_model(path, result, force=True)
    assert read_model(path)["format"] == "controlarm-model"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_chain_model_round_trip(tmp_path):
    path = sample_urdf("planar3")
    true = urdf_arm(path, b=0.1, coulomb=0.2).scaled(mass=1.1)
    result = identify(urdf_arm(path), log(true, duration=3.0))
    out = write_model(tmp_path / "chain.toml", result, urdf=path)
    doc = read_model(out)
    assert set(doc["arm"]["links"]) == set(true.link_names)
    arm = load_model(out)
    for key in ("m", "c", "I", "b", "coulomb"):
        np.testing.assert_allclose(arm.theta_values()[key], result.arm.theta_values()[key])


def test_bad_model_files(tmp_path):
    path = tmp_path / "x.toml"
    path.write_text("[arm]\nkind = 'planar'\n")
    with pytest.raises(ValueError, match="not a controlarm model"):
        load_model(path)
    path.write_text("not = toml = at all")
    with pytest.raises(ValueError, match="not TOML"):
        load_model(path)
