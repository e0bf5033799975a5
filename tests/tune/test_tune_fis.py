"""Tuning the fuzzy PD's FIS with its gains: the coding keeps the FIS ordered, overlapping
and covering (through a solve), the loop is differentiable in an MF parameter, the tuned
FIS written as .fis is the tuned law, and a bad ``tunable`` is refused."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import ArmParams
from controlarm.blocks import compile_system
from controlarm.fuzzy import evalfis, paper_fis, read_fis, with_parameters, write_fis
from controlarm.tune import TuningProblem
from controlarm.tune._cli import main
from controlarm.tune._fis_coding import FISCoding, FISGainCoding
from controlarm.tune._fis_tuning import tuned_fis
from controlarm.tune._load import controller_record, load_controller, toml_table

ONE = ArmParams(masses=(1.0,), lengths=(0.5,), inertias=(0.05,))


def _box_points(coding: FISCoding, k: int, seed: int) -> np.ndarray:
    """Random points of the box, a third of them corners, and points 1e-8 beyond it
    (where IPOPT may evaluate with its relaxed bounds)."""
    rng = np.random.default_rng(seed)
    lo, hi = coding.lower, coding.upper
    Z = lo + (hi - lo) * rng.uniform(size=(k, coding.size))
    Z[::3] = np.where(rng.uniform(size=(len(Z[::3]), coding.size)) < 0.5, lo, hi)
    Z[1::7] = np.where(rng.uniform(size=(len(Z[1::7]), coding.size)) < 0.5, lo - 1e-8, hi + 1e-8)
    return Z


def test_every_point_of_the_box_is_an_ordered_overlapping_covering_fis():
    coding = FISCoding.for_fis(paper_fis())
    spec = coding.spec
    assert coding.size == len(spec) == 23
    assert_allclose(coding.values(coding.start), spec.values, rtol=0, atol=1e-15)
    for m, z in enumerate(_box_points(coding, 300, seed=1)):
        p = coding.values(z)
        # the description's own rows (a < b < c with its gaps, peaks ordered, outermost
        # MFs past the range's ends, neighbours overlapping), also just beyond the box
        assert np.max(spec.A @ p - spec.b) < 0
        if np.all((coding.lower <= z) & (z <= coding.upper)):  # and its bounds, inside
            assert spec.violation(p) == 0.0
        if m % 6:
            continue
        # and by hand, on the FIS itself: every point of [-1, 1] has a membership > 0
        fis = with_parameters(paper_fis(), p, spec=spec)
        for var in fis.inputs:
            x = np.linspace(*var.range, 41)
            mu = np.array([controlarm.fuzzy.evalmf(x, mf.params, mf.type) for mf in var.mfs])
            assert mu.max(axis=0).min() > 0
            peaks = [mf.params[1] for mf in var.mfs]
            assert peaks == sorted(peaks)
            # each foot reaches the neighbouring peak (as the paper's do): no flat zone
            for m0, m1 in zip(var.mfs, var.mfs[1:], strict=False):
                assert m0.params[2] >= m1.params[1] - 1e-7
                assert m1.params[0] <= m0.params[1] + 1e-7


def test_the_ordering_holds_at_every_iterate_of_a_solve():
    # a CI-sized solve: IPOPT fits the coded FIS's surface to a target FIS whose MFs and
    # consequents differ (peaks moved, outputs bent), from the paper's FIS
    start = paper_fis()
    coding = FISCoding.for_fis(start)
    rng = np.random.default_rng(7)
    target_z = coding.lower + (coding.upper - coding.lower) * rng.uniform(size=coding.size)
    target = with_parameters(start, coding.values(target_z), spec=coding.spec)
    g = np.linspace(-1, 1, 9)
    X = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    y = evalfis(target, X)
    law = controlarm.fuzzy.fis_function(start, spec=coding.spec)
    z = ca.MX.sym("z", coding.size)
    p = coding.symbolic(z)
    fit = law.map(len(X))(X.T, ca.repmat(p, 1, len(X)))
    seen: list[np.ndarray] = []

    class Record(ca.Callback):
        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.construct("record", {})

        def get_n_in(self) -> int:
            return ca.nlpsol_n_out()

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return ca.nlpsol_out(i)

        def get_name_out(self, i: int) -> str:
            return "ret"

        def get_sparsity_in(self, i: int) -> ca.Sparsity:
            n = ca.nlpsol_out(i)
            return ca.Sparsity.dense(coding.size) if n in ("x", "lam_x") else ca.Sparsity(0, 0)

        def eval(self, arg):
            seen.append(np.array(arg[0]).ravel())
            return [0]

    rec = Record()
    solver = ca.nlpsol(
        "fit",
        "ipopt",
        {"x": z, "f": ca.sumsqr(fit.T - y)},
        {
            "iteration_callback": rec,
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.max_iter": 40,
        },
    )
    sol = solver(x0=coding.start, lbx=coding.lower, ubx=coding.upper)
    assert len(seen) > 5
    for zk in seen:
        assert coding.spec.violation(coding.values(zk)) == 0.0
    before = np.sum((evalfis(start, X) - y) ** 2)
    assert float(sol["f"]) < 0.05 * before  # the solve did move the FIS


def test_the_loop_is_differentiable_in_an_mf_parameter():
    ctrl = controlarm.fuzzy_pd(4.0, 0.5, ku=20.0, n=1, tau_max=15.0, tunable_fis=True)
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), ctrl)
    blk = compile_system(loop)  # the one CasADi function of the whole diagram
    spec = controlarm.fuzzy.fis_parameters(paper_fis())
    k = spec.index("input1.mf2.params[1]")  # the peak of Z of the error input
    sl = blk.param_slices()["fuzzy_pd.fis"]
    p0 = np.array(blk.param_vector({}), float)
    u = ca.DM([0.3])  # a step of 0.3 rad
    h, steps = 0.005, 100

    def response(theta):  # RK4 of the compiled loop, q at 0.5 s
        p = ca.vertcat(ca.DM(p0[: sl.start + k]), theta, ca.DM(p0[sl.start + k + 1 :]))
        x = ca.DM.zeros(blk.nstates)
        for _ in range(steps):
            f = lambda xx: blk.update(0.0, xx, u, p)  # noqa: E731
            k1 = f(x)
            k2 = f(x + h / 2 * k1)
            k3 = f(x + h / 2 * k2)
            k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x[0]

    th = ca.MX.sym("th")
    q = response(th)
    dq = ca.Function("dq", [th], [q, ca.jacobian(q, th)])
    v0 = p0[sl.start + k]
    ad = float(dq(v0)[1])
    eps = 1e-5
    fd = (float(dq(v0 + eps)[0]) - float(dq(v0 - eps)[0])) / (2 * eps)
    assert abs(ad) > 1e-4  # the peak of Z matters to the response
    assert ad == pytest.approx(fd, rel=1e-6)


def _law_grid(ctrl, params, kp, kd):
    e = np.linspace(-0.4, 0.4, 17)
    qd = np.linspace(-3.0, 3.0, 13)
    pts = [(a, b) for a in e for b in qd]
    n = ctrl.n_links  # every link at the same (e, qd); the last link's torque
    out = [ctrl.output(0, [], [0.0] * n + [-a] * n + [b] * n, params=params)[-1] for a, b in pts]
    x = np.array([(np.clip(kp * a, -1, 1), np.clip(-kd * b, -1, 1)) for a, b in pts])
    return np.array(out), x


def test_the_tuned_fis_written_as_fis_is_the_tuned_law(tmp_path):
    problem = TuningProblem(
        controller="fuzzy_pd", tunable=("kp", "kd", "ku", "mf", "rules"), uncertainty=None
    )
    coding = problem.coding()
    assert isinstance(coding, FISGainCoding)
    z = coding.encode({"kp": (3.0,) * 3, "kd": (0.5,) * 3, "ku": (100.0,) * 3})
    rng = np.random.default_rng(3)
    n = coding.n_gains
    z[n:] = coding.lower[n:] + (coding.upper[n:] - coding.lower[n:]) * rng.uniform(
        size=coding.size - n
    )
    gains = coding.decode(z)
    assert_allclose(coding.encode(gains), z, atol=1e-10)  # encode inverts decode
    # the tuned law: the NLP's controller (the FIS a block parameter) at the gains
    ctrl = problem.controller_for()
    params = {f"{ctrl.name}.{k}": np.asarray(v) for k, v in gains.items()}
    u, x = _law_grid(ctrl, params, 3.0, 0.5)
    path = tmp_path / "fuzzy_pd.fis"
    write_fis(tuned_fis(problem, gains), path)
    back = read_fis(path)
    assert back == tuned_fis(problem, gains)  # bit-equal
    ref = np.clip(100.0 * evalfis(back, x), -100.0, 100.0)
    assert_allclose(u, ref, rtol=0, atol=1e-12 * 100.0)
    assert np.ptp(u) > 1.0
    # the result record (gains.toml) rebuilds the controller with the tuned FIS built in
    from types import SimpleNamespace

    rec = controller_record(SimpleNamespace(problem=problem, gains=gains))
    toml = tmp_path / "gains.toml"
    toml.write_text("\n".join(toml_table("fuzzy_pd", rec)))
    loaded = load_controller(toml, "fuzzy_pd").controller
    u2, _ = _law_grid(loaded, None, 3.0, 0.5)
    assert_allclose(u2, ref, rtol=0, atol=1e-12 * 100.0)


def test_a_bad_tunable_entry_is_refused_by_name():
    with pytest.raises(ValueError, match=r"'mff' is neither"):
        TuningProblem(controller="fuzzy_pd", tunable=("kp", "kd", "ku", "mff"))
    with pytest.raises(ValueError, match=r"tunable must name gains of 'pd'.*'mf' is neither"):
        TuningProblem(controller="pd", tunable=("kp", "kd", "mf"))
    with pytest.raises(ValueError, match="at least one gain"):
        TuningProblem(controller="fuzzy_pd", tunable=("mf", "rules"))
    with pytest.raises(ValueError, match="fis_radius must be a number in"):
        TuningProblem(controller="fuzzy_pd", fis_radius=0.0)
    with pytest.raises(ValueError, match="tunable_fis must be True, False or a FISParameters"):
        controlarm.fuzzy_pd(1.0, 1.0, ku=1.0, n=1, tunable_fis="yes")
    assert main(["--controller", "pd", "--tune-fis", "--quiet"]) == 2


def test_the_sampled_tuned_controller_and_its_c_have_the_tuned_fis(tmp_path):
    problem = TuningProblem(
        controller="fuzzy_pd",
        tunable=("kp", "kd", "ku", "rules"),
        uncertainty=None,
        sample_time=0.002,
    )
    coding = problem.coding()
    z = coding.encode({"kp": (3.0,) * 3, "kd": (0.5,) * 3, "ku": (20.0,) * 3})
    m = coding.n_gains
    z[m:] += 1.0  # every consequent moved by +1 (the rules coded as themselves)
    gains = coding.decode(z)
    ctrl = problem.controller_for(gains)  # what --export-c exports: the tuned FIS built in
    assert "fuzzy_pd.fis" not in ctrl.params
    fis = tuned_fis(problem, gains)
    assert [mf.params[0] for mf in fis.outputs[0].mfs] == [0.0, 0.5, 1.0, 1.5, 2.0]
    blk = ctrl.sampled_block
    e, qd = 0.1, -0.4
    u = [0.0] * 3 + [-e] * 3 + [qd] * 3
    tau = np.array(blk.out(0, ca.DM.zeros(blk.nstates), u, ctrl.param_vector(None))).ravel()
    ref = 20.0 * float(evalfis(fis, [3.0 * e, -0.5 * qd]))  # (0.3 + 0.2) / 2 + 1
    assert ref == pytest.approx(25.0, rel=1e-12)
    assert_allclose(tau, ref, rtol=1e-12)
    out = controlarm.export_c(ctrl, tmp_path, prefix="tuned_flc")
    assert out.source.exists()
    assert out.n_links == 3
