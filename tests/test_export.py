"""export_c: the sampled law as C99, compiled by the system compiler and called through
ctypes in closed loop against the simulated arm."""

import ctypes
import shutil
import subprocess
from dataclasses import replace

import numpy as np
import pytest

import controlarm
from controlarm.simulation import RK4
from controlarm.simulation._hybrid import arm_interval

CC = shutil.which("cc") or shutil.which("gcc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")
DT = 0.002


def build(export, tmp_path):
    """Compile the export as a shared library (strict C99, warnings are errors)."""
    lib = tmp_path / f"lib{export.prefix}.so"
    cmd = [CC, "-std=c99", "-pedantic", "-Wall", "-Werror", "-O2", "-ffp-contract=off"]
    proc = subprocess.run(
        [*cmd, "-shared", "-fPIC", str(export.source), "-o", str(lib), "-lm"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return ctypes.CDLL(str(lib))


def c_loop(lib, prefix, arm, q_ref, K, *, reentrant=False):
    """The exported step in closed loop with the arm integrated as simulate integrates it."""
    n = 3
    arr = ctypes.c_double * n
    interval = arm_interval(arm.block, DT, RK4(2), None)
    pa = arm.block.param_vector()
    x = np.zeros(2 * n)
    tau = arr()
    if reentrant:
        state = ctypes.create_string_buffer(8 * 64)
        getattr(lib, f"{prefix}_state_reset")(state)

        def step(*args):
            getattr(lib, f"{prefix}_state_step")(state, *args)
    else:
        getattr(lib, f"{prefix}_reset")()
        step = getattr(lib, f"{prefix}_step")
    qs, taus = [], []
    for _ in range(K + 1):
        step(arr(*q_ref), arr(*x[:n]), arr(*x[n:]), tau)
        qs.append(x[:n].copy())
        taus.append(np.array(tau[:]))
        x = np.asarray(interval(x, np.array(tau[:]), pa)).ravel()
    return np.array(qs).T, np.array(taus).T


CONTROLLERS = {
    "pid-aw": lambda: controlarm.pid(
        [150.0, 120.0, 80.0], [80.0, 60.0, 40.0], [40.0, 15.0, 10.0],
        tau_max=40.0, anti_windup="conditional", dt=DT,
    ),
    "fuzzy_pd": lambda: controlarm.fuzzy_pd(**controlarm.PAPER_GAINS["fuzzy_pd"], dt=DT),
    "pd-delay-quantised": lambda: controlarm.discretize(
        controlarm.pd([90.0, 100.0, 75.0], [30.0, 15.0, 15.0], arm=controlarm.planar_arm()),
        DT, delay=True, quantization=2 * np.pi / 4096,
    ),
}  # fmt: skip


@needs_cc
@pytest.mark.parametrize("kind", list(CONTROLLERS))
def test_exported_code_in_closed_loop_matches_simulate(kind, tmp_path):
    ctrl = CONTROLLERS[kind]()
    out = controlarm.export_c(ctrl, tmp_path, prefix="ctl")
    lib = build(out, tmp_path)
    arm = controlarm.planar_arm()
    K = 200
    q_ref = [0.5, -0.4, 0.3]
    resp = controlarm.simulate(
        controlarm.closed_loop(arm, ctrl), DT * np.arange(K + 1), q_ref, method="rk4", substeps=2
    )
    for reentrant in (False, True):
        q, tau = c_loop(lib, "ctl", arm, q_ref, K, reentrant=reentrant)
        np.testing.assert_allclose(q, resp.outputs[:3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(tau, resp.outputs[6:], rtol=0, atol=1e-12)
    assert np.ptp(resp.outputs[0]) > 0.01  # the arm moved (the paper's FLC slowly)


@needs_cc
def test_reset_restarts_and_states_are_independent(tmp_path):
    out = controlarm.export_c(CONTROLLERS["pid-aw"](), tmp_path, prefix="ctl")
    lib = build(out, tmp_path)
    arm = controlarm.planar_arm()
    a = c_loop(lib, "ctl", arm, [0.3, 0.2, 0.1], 30)
    b = c_loop(lib, "ctl", arm, [0.3, 0.2, 0.1], 30)  # after ctl_reset: the same run
    np.testing.assert_array_equal(a[1], b[1])


def test_two_exports_are_byte_identical(tmp_path):
    for d in ("a", "b"):
        controlarm.export_c(CONTROLLERS["fuzzy_pd"](), tmp_path / d, prefix="flc")
    for f in ("flc.c", "flc.h"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()


def test_header_has_the_interface(tmp_path):
    out = controlarm.export_c(CONTROLLERS["pid-aw"](), tmp_path, prefix="arm_pid")
    h = out.header.read_text()
    assert "void arm_pid_reset(void);" in h
    assert "void arm_pid_step(const double *q_ref, const double *q, const double *qd" in h
    assert "#define ARM_PID_DT 0.002" in h
    assert "malloc" not in out.source.read_text()


def test_existing_export_is_not_overwritten(tmp_path):
    ctrl = CONTROLLERS["pid-aw"]()
    controlarm.export_c(ctrl, tmp_path)
    before = (tmp_path / "controlarm.c").read_bytes()
    with pytest.raises(FileExistsError, match=r"controlarm\.c.*force=True"):
        controlarm.export_c(ctrl.with_options(kp=1.0), tmp_path)
    assert (tmp_path / "controlarm.c").read_bytes() == before
    controlarm.export_c(ctrl.with_options(kp=1.0), tmp_path, force=True)
    assert (tmp_path / "controlarm.c").read_bytes() != before


def test_unwritable_directory_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(OSError, match="export_c cannot create the directory"):
        controlarm.export_c(CONTROLLERS["pid-aw"](), blocker / "out")


def test_bad_arguments_are_named(tmp_path):
    with pytest.raises(TypeError, match="sampled controller"):
        controlarm.export_c(controlarm.pd(1.0, 1.0, n=3), tmp_path)
    with pytest.raises(ValueError, match="C identifier"):
        controlarm.export_c(CONTROLLERS["pid-aw"](), tmp_path, prefix="my-ctl")
    ctc = controlarm.computed_torque(controlarm.planar_arm(), 100.0, 20.0, dt=DT)
    with pytest.raises(ValueError, match="qd_ref"):
        controlarm.export_c(ctc, tmp_path)
    with pytest.raises(ValueError, match=r"pid\.kpp"):
        controlarm.export_c(CONTROLLERS["pid-aw"](), tmp_path, params={"pid.kpp": 1.0})


@needs_cc
def test_a_current_controller_exports_current_in_amperes(tmp_path):
    # current_output(pid(dt=)) exports the current, tau / (N K_t), under its own name
    params = replace(controlarm.ArmParams.paper(), gear_ratio=(50.0, 30.0, 20.0),
                     torque_constant=(0.1, 0.08, 0.05))  # fmt: skip
    arm = controlarm.planar_arm(params)
    torque = CONTROLLERS["pid-aw"]()
    current = controlarm.current_output(torque, arm)
    lib_t = build(controlarm.export_c(torque, tmp_path / "t", prefix="tq"), tmp_path)
    out = controlarm.export_c(current, tmp_path / "c", prefix="cu")
    header = out.header.read_text()
    assert "writes current (3 values, A)" in header
    assert "double *current);" in header
    assert "double *tau" not in header
    lib_c = build(out, tmp_path)
    arr = ctypes.c_double * 3
    lib_t.tq_reset()
    lib_c.cu_reset()
    tau, amps = arr(), arr()
    for k in range(20):  # the same inputs to both: the same law, scaled
        q, qd = arr(0.01 * k, -0.02 * k, 0.0), arr(0.1, 0.0, -0.1)
        lib_t.tq_step(arr(0.5, -0.4, 0.3), q, qd, tau)
        lib_c.cu_step(arr(0.5, -0.4, 0.3), q, qd, amps)
        expected = np.array(tau[:]) / (np.array([50.0, 30.0, 20.0]) * [0.1, 0.08, 0.05])
        np.testing.assert_allclose(amps[:], expected, rtol=1e-14, atol=1e-14)
    assert np.max(np.abs(tau[:])) > 1.0
