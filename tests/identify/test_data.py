"""Logs in and out, and the messages for bad data."""

import re

import numpy as np
import pytest

from controlarm import ArmParams, planar_arm
from controlarm.identify import as_data, identify, read_log, write_log

from ._logs import log

ARM = planar_arm(ArmParams.paper().replace(friction=0.2, coulomb=0.3))


@pytest.fixture(scope="module")
def data():
    return log(ARM, duration=2.0)


def test_csv_round_trip_is_exact(tmp_path, data):
    path = write_log(tmp_path / "log.csv", data)
    header = path.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "q[0]", "q[1]", "q[2]"]
    assert header[4:7] == ["tau[0]", "tau[1]", "tau[2]"]
    assert header[-1] == "qdd[2]"
    back = as_data(path)
    original = as_data(data)
    for key in ("t", "q", "tau", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(back, key), getattr(original, key))
    assert back.sha256 == original.sha256


def test_csv_columns_in_any_order_with_comments(tmp_path):
    t = np.linspace(0, 1, 30)
    lines = ["# a robot log", "tau[0],t,q[0]"] + [f"{2 * x},{x},{x * x}" for x in t]
    path = tmp_path / "log.csv"
    path.write_text("\n".join(lines))
    raw = read_log(path)
    np.testing.assert_array_equal(raw["t"], t)
    np.testing.assert_array_equal(raw["q"][:, 0], t * t)


def test_npz_and_dataframe_like(tmp_path, data):
    np.savez(tmp_path / "log.npz", **data)
    assert as_data(tmp_path / "log.npz").sha256 == as_data(data).sha256

    class Frame:  # what as_data uses of a pandas DataFrame (pandas is no dependency)
        def __init__(self, columns):
            self._c = columns
            self.columns = list(columns)

        def __getitem__(self, key):
            return type("Column", (), {"to_numpy": lambda _s, v=self._c[key]: v})()

        def to_numpy(self):
            return np.column_stack(list(self._c.values()))

    columns = {"t": data["t"]}
    for kind in ("q", "tau"):
        columns |= {f"{kind}[{i}]": data[kind][:, i] for i in range(3)}
    d = as_data(Frame(columns))
    np.testing.assert_array_equal(d.q, data["q"])
    assert d.qd is None


def test_dataframe_with_pandas_if_installed(data):
    pd = pytest.importorskip("pandas")
    frame = pd.DataFrame({"t": data["t"], **{f"q[{i}]": data["q"][:, i] for i in range(3)}})
    for i in range(3):
        frame[f"tau[{i}]"] = data["tau"][:, i]
    np.testing.assert_array_equal(as_data(frame).tau, data["tau"])


def _with(data, **changes):
    out = {k: np.array(v, copy=True) for k, v in data.items()}
    out.update(changes)
    return out


def _bad_cases(data):
    nan_q = data["q"].copy()
    nan_q[5, 1] = np.nan
    back = data["t"].copy()
    back[7] = back[6]
    still = data["q"].copy()
    still[:, 2] = 0.3
    flat = data["tau"].copy()
    flat[:50, 0] = flat[:, 0].max() + 1.0
    return [
        (
            {"t": data["t"][:10], "q": data["q"][:10], "tau": data["tau"][:10]},
            "at least 20 samples, got 10",
        ),
        (_with(data, q=nan_q), "q must be finite, got nan at sample 5, joint index 1"),
        (_with(data, t=back), re.escape("t must be strictly increasing, got t[6] = ")),
        (_with(data, q=still), re.escape("q[2] never moves")),
        (_with(data, tau=flat), re.escape("tau[0] saturates: 50 of 500 samples at")),
        (
            _with(data, tau=data["tau"][:, :2]),
            re.escape("tau must have shape (N, 3), got (500, 2)"),
        ),
        (_with(data, qd=data["qd"][:-1]), "qd must have 500 samples \\(as t\\), got 499"),
        ({"t": data["t"], "q": data["q"]}, "must have tau \\(or current with torque_constant\\)"),
        (_with(data, velocity=data["qd"]), "unknown data key 'velocity'"),
    ]


def test_bad_data_messages_name_the_field_and_value(data):
    for bad, message in _bad_cases(data):
        with pytest.raises(ValueError, match=message):
            identify(ARM, bad)


def test_bad_csv_messages(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("t,q[0],tau[0],speed\n0,1,2,3\n")
    with pytest.raises(ValueError, match="unknown log column 'speed'"):
        read_log(path)
    path.write_text("t,q[0],tau[0]\n0,1,2\n1,x,2\n")
    with pytest.raises(ValueError, match="line 3: 'x' is not a number"):
        read_log(path)
    path.write_text("t,q[1],tau[0]\n0,1,2\n")
    with pytest.raises(ValueError, match=re.escape("must be q[0] to q[0], got q[1]")):
        read_log(path)
    with pytest.raises(ValueError, match="cannot read the log"):
        read_log(tmp_path / "missing.csv")


def test_option_messages(data):
    with pytest.raises(ValueError, match="friction must be one of"):
        identify(ARM, data, friction="coulomb")
    with pytest.raises(ValueError, match="stribeck_velocity must be None, 'search' or 3 positive"):
        identify(ARM, data, stribeck_velocity=-1.0)
    with pytest.raises(ValueError, match="cutoff applies when qd or qdd are estimated"):
        identify(ARM, data, cutoff=5.0)
    irregular = _with(data, t=data["t"] * (1 + 0.1 * (np.arange(500) % 2) / 500))
    del irregular["qd"], irregular["qdd"]
    with pytest.raises(ValueError, match="t must be uniformly sampled"):
        identify(ARM, irregular)
