"""What is too large is said up front; a replaced file keeps its permissions."""

from __future__ import annotations

import os
import stat
import sys

import numpy as np
import pytest

import controlarm.fuzzy as fz
from controlarm.fuzzy import _fisfile, _inference
from tests.fuzzy.test_engine import mamdani_fis


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX permissions")
@pytest.mark.parametrize("mode", [0o600, 0o640, 0o755])
def test_overwrite_keeps_the_mode_of_the_file(tmp_path, mode):
    path = tmp_path / "ctrl.fis"
    fz.write_fis(fz.paper_fis(), path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644  # a new file: readable by all
    os.chmod(path, mode)
    fz.write_fis(fz.paper_fis(), path, overwrite=True)
    assert stat.S_IMODE(path.stat().st_mode) == mode
    assert fz.read_fis(path) == fz.paper_fis()


def test_a_huge_fis_file_is_refused_before_it_is_read(tmp_path, monkeypatch):
    path = tmp_path / "huge.fis"
    fz.write_fis(fz.paper_fis(), path)
    size = path.stat().st_size
    monkeypatch.setattr(_fisfile, "MAX_FIS_BYTES", size - 1)
    read = []
    monkeypatch.setattr(type(path), "read_bytes", lambda self: read.append(self) or b"")
    with pytest.raises(fz.FISFormatError, match=r"huge.fis: file is .* MB, larger than"):
        fz.read_fis(path)
    assert read == []  # refused from its size alone


def test_mamdani_sizes_beyond_reason_are_refused_up_front():
    fis = mamdani_fis("min", "max", "centroid")
    with pytest.raises(ValueError, match=r"num_points must be at most 1,000,000.*1,000,000,000"):
        fz.evalfis(fis, [0.3], num_points=10**9)
    with pytest.raises(ValueError, match=r"num_points must be at most 1,000,000"):
        fz.evalfis_scalar(fis, [0.3], num_points=10**9)
    with pytest.raises(ValueError, match=r"num_points must be at most 10,000"):
        fz.evalfis_casadi(fis, [0.3], num_points=10**6)
    # within the limit per output, but not for this many points at once
    xs = np.zeros((10**5, 1))
    with pytest.raises(ValueError, match=r"100,000 points .* needs about \d+\.\d GB"):
        fz.evalfis(fis, xs, num_points=10**6)
    assert _inference.MAX_NUM_POINTS == 1_000_000
    assert np.isfinite(fz.evalfis(fis, [0.3], num_points=10_001))
