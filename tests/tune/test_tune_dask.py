"""The tuner's certificate on a Dask cluster: the same arms and verdicts as locally."""

from __future__ import annotations

import json

import pytest

from controlarm.tune import main

distributed = pytest.importorskip("distributed")

CONFIG = (
    'controller = "pd"\nuncertainty = 0\n'
    "[arm]\nmasses = [1.0]\nlengths = [0.5]\ninertias = [0.05]\n"
    "[requirements]\ntau_max = 20.0\novershoot = 2.0\n"
    "[bounds]\nkp = [1.0, 500.0]\nkd = [0.1, 50.0]\n"
    "[solver]\nduration = 2.0\ndt = 0.002\nconstraint_dt = 0.02\nsamples = 12\n"
    "starts = 1\nmax_iter = 60\nsettling_iterations = 0\n"
    "[[scenarios]]\namplitude = [1.0]\ninitial = [0.0]\n"
)


def test_the_certificate_on_a_scheduler_is_the_local_one(tmp_path, capsys):
    cfg = tmp_path / "small.toml"
    cfg.write_text(CONFIG)
    args = ["--config", str(cfg), "--monte-carlo", "16", "--no-bound", "--quiet"]
    assert main([*args, "--format", "json"]) in (0, 1)
    local = json.loads(capsys.readouterr().out)["pd"]["certificate"]
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
    ) as cluster:
        assert main([*args, "--format", "json", "--dask", cluster.scheduler_address]) in (0, 1)
    remote = json.loads(capsys.readouterr().out)["pd"]["certificate"]
    assert remote == local
    assert local["samples"] == 16
    assert 0 <= local["failures"] < 16


def test_an_unreachable_scheduler_is_one_line_and_exit_2(capsys, monkeypatch):
    from controlarm.tune import _cli

    monkeypatch.setattr(_cli, "DASK_TIMEOUT", "1s")  # the same failure, sooner than 10 s
    assert main(["--dask", "tcp://127.0.0.1:9", "--controller", "pd"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in err[0]
