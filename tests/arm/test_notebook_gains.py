"""The tuned gains the URDF notebook animates hold, checked without controlarm's simulation.

``docs/notebooks/urdf_arm.ipynb`` animates the step of the ``pd_gc`` gains stored beside it
(``arm6_pd_gc.toml``, the tuner's ``gains.toml`` of docs/urdf's measured run). Here
``benchmarks/check_urdf_gains.py`` (Pinocchio's ABA in SciPy's Radau, the law written by
hand) checks that step against the file's own requirements, and controlarm's response as
the notebook runs it (``load_controller(..., arm=)``, which also checks the arm's sha256)
agrees with that independent run on every joint's settling and overshoot. The horizon is
3 s (the slowest joint settles within 0.7 s, its slowest time constant 0.17 s) to keep the
test short.
"""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

import controlarm
from controlarm.arm import sample_urdf
from tests._benchmarks import load_benchmark

pytest.importorskip("pinocchio", reason="the independent arm is Pinocchio's")
pytest.importorskip("yourdfpy", reason="urdf_arm needs the urdf extra (yourdfpy)")

ROOT = Path(__file__).resolve().parents[2]
GAINS = ROOT / "docs" / "notebooks" / "arm6_pd_gc.toml"
HORIZON = 3.0  # s


@pytest.fixture(scope="module")
def independent(tmp_path_factory):
    """The script's command line on the stored file: its exit status and its outcome."""
    if not GAINS.is_file():
        pytest.skip(f"{GAINS} is not in this checkout")
    out = tmp_path_factory.mktemp("notebook_gains")
    shutil.copyfile(GAINS, out / "gains.toml")  # the name the script reads
    argv = [str(out), "--urdf", str(sample_urdf("arm6")), "--horizon", str(HORIZON)]
    status = load_benchmark("check_urdf_gains").main(
        [*argv, "--method", "Radau", "--json", str(out / "check.json")]
    )
    (outcome,) = json.loads((out / "check.json").read_text())
    return tomllib.loads(GAINS.read_text())["pd_gc"], status, outcome


def test_the_stored_gains_meet_their_requirements_independently(independent):
    rec, status, out = independent
    assert status == 0
    assert rec["gravity_compensation"] is True
    assert rec["requirements"]["overshoot"] == 2.0
    (scenario,) = out["scenarios"]
    assert out["holds"], scenario["fails"]
    rows = scenario["rows"]
    assert len(rows) == 6
    tau_max = rec["tau_max"]
    for row in rows:  # a few of the checks spelled out: they are what the notebook shows
        assert row["overshoot"] <= 2.0
        assert row["undershoot"] <= 2.0
        assert row["peak_torque"] <= tau_max[row["joint"]] * (1 + 1e-12)
        assert row["settling_time"] < 1.0


def test_the_notebooks_response_is_the_independent_one(independent):
    _, _, out = independent
    arm = controlarm.urdf_arm(sample_urdf("arm6"))
    tuned = controlarm.load_controller(GAINS, "pd_gc", arm=arm)
    T = np.linspace(0.0, HORIZON, int(HORIZON * 1000) + 1)
    metrics = controlarm.step_metrics(tuned.response(T))
    rows = out["scenarios"][0]["rows"]
    for link, row in zip(metrics.links, rows, strict=True):
        # two integrators at rtol ~1e-8 on the same 1 ms grid, crossings interpolated:
        # the settling times agree far within a grid step, the overshoot to 1e-4 points
        assert abs(link.settling_time - row["settling_time"]) < 1e-4, link.label
        assert abs(link.overshoot - row["overshoot"]) < 1e-4, link.label
        assert abs(link.undershoot - row["undershoot"]) < 1e-4, link.label
