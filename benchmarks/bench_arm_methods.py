"""Benchmark: an arm's public numeric methods against Pinocchio and against the old path.

For the 6- and 7-joint sample arms (and any URDF given on the command line),
in one run:

1. one call of ``arm.mass_matrix(q)``, ``arm.gravity(q)``,
   ``arm.forward_dynamics(q, qd, tau)`` and ``arm.inverse_dynamics(q, qd, qdd)``,
   compiled (:mod:`controlarm.arm._numeric`, the library built first with
   ``compile_now``), against Pinocchio's ``crba``, ``computeGeneralizedGravity``,
   ``aba`` and ``rnea`` called from Python (target: within 2x), and against the
   path these methods took before (``np.array(fn(q, ..., theta))``, CasADi's
   conversions and its virtual machine);
2. the batched form, 1000 states at once (``arm.forward_dynamics(Q, QD, TAU)``
   with arrays (1000, n)), against 1000 ``aba`` calls and the old
   ``fn.map(1000)`` call.

Every result is checked against Pinocchio's first (1e-9 relative).

Run: ``python benchmarks/bench_arm_methods.py [URDF ...]`` (needs pin).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import controlarm
from controlarm.arm import sample_urdf
from controlarm.arm._numeric import compile_now

try:
    from ._harness import Row, best_time, print_table
except ImportError:  # run as a script
    from _harness import Row, best_time, print_table

N_BATCH = 1000


def _pinocchio(arm: controlarm.UrdfArm, path: Path):
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(path))
    lock = [full.getJointId(j) for j in list(full.names)[1:] if j not in arm.joint_names]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    return pin, model, model.createData()


def _old(fn, theta):
    """The methods' path before: a CasADi call on numpy arrays (DM in, DM out)."""
    return lambda *a: np.array(fn(*a, theta))


def _config(model, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration of joint angles ``q`` (cos, sin for a continuous joint)."""
    return np.concatenate(
        [
            [np.cos(a), np.sin(a)] if j.nq == 2 else [a]
            for j, a in zip(list(model.joints)[1:], q, strict=True)
        ]
    )


def run(paths: list[tuple[str, Path, str | None]]) -> list[Row]:
    rows = []
    for label, path, tip in paths:
        rows += _one_arm(label, path, tip)
    return rows


def _one_arm(label: str, path: Path, tip: str | None) -> list[Row]:
    arm = controlarm.urdf_arm(path, tip_link=tip)
    pin, model, data = _pinocchio(arm, path)
    n, m, th = arm.n_links, arm.model, arm.theta
    for fn in (m.mass_matrix, m.gravity, m.forward_dynamics, m.inverse_dynamics):
        if not compile_now(m, fn):
            print(f"{label}: {fn.name()} not compiled (no compiler?)")
    rng = np.random.default_rng(0)
    q, qd, tau, qdd = rng.uniform(-1, 1, n), *rng.normal(size=(3, n))
    b = arm.theta_values()["b"]
    qp = _config(model, q)
    for _ in range(2):  # the first call and the bound fast path: the same numbers as Pinocchio
        M = pin.crba(model, data, qp)
        np.testing.assert_allclose(
            arm.mass_matrix(q), np.triu(M) + np.triu(M, 1).T, rtol=1e-9, atol=1e-9
        )
        g = pin.computeGeneralizedGravity(model, data, qp)
        np.testing.assert_allclose(arm.gravity(q), g, rtol=1e-9, atol=1e-9)
        acc = pin.aba(model, data, qp, qd, tau - b * qd)
        np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), acc, rtol=1e-9, atol=1e-9)
        tq = pin.rnea(model, data, qp, qd, qdd) + b * qd
        np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), tq, rtol=1e-9, atol=1e-9)
    old_m, old_g = _old(m.mass_matrix, th), _old(m.gravity, th)
    old_fd, old_id = _old(m.forward_dynamics, th), _old(m.inverse_dynamics, th)
    cases = [
        ("mass_matrix", lambda: arm.mass_matrix(q), lambda: pin.crba(model, data, qp),
         "pinocchio.crba", lambda: old_m(q)),
        ("gravity", lambda: arm.gravity(q), lambda: pin.computeGeneralizedGravity(model, data, qp),
         "pinocchio.computeGeneralizedGravity", lambda: old_g(q)),
        ("forward_dynamics", lambda: arm.forward_dynamics(q, qd, tau),
         lambda: pin.aba(model, data, qp, qd, tau), "pinocchio.aba", lambda: old_fd(q, qd, tau)),
        ("inverse_dynamics", lambda: arm.inverse_dynamics(q, qd, qdd),
         lambda: pin.rnea(model, data, qp, qd, qdd), "pinocchio.rnea",
         lambda: old_id(q, qd, qdd)),
    ]  # fmt: skip
    rows = []
    for name, ours, theirs, theirs_name, old in cases:
        t_ours = best_time(ours, repeat=7, number=2000)
        t_pin = best_time(theirs, repeat=7, number=2000)
        t_old = best_time(old, repeat=5, number=200)
        what = f"{label}: {name}, one state"
        rows.append(Row(what, t_ours, t_pin, theirs_name, target=">= 1/2"))
        rows.append(Row(what, t_ours, t_old, "the same method before (CasADi call)"))
    # many states at once
    Q, QD, TAU = rng.uniform(-1, 1, (N_BATCH, n)), *rng.normal(size=(2, N_BATCH, n))
    ours = arm.forward_dynamics(Q, QD, TAU)
    QP = [_config(model, a) for a in Q]
    states = list(zip(QP, QD, TAU, strict=True))
    ref = np.array([pin.aba(model, data, a, v, t - b * v) for a, v, t in states])
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-9)
    fd_map = m.forward_dynamics.map(N_BATCH)
    thetas = np.tile(th[:, None], (1, N_BATCH))
    t_ours = best_time(lambda: arm.forward_dynamics(Q, QD, TAU), repeat=5, number=5)
    t_pin = best_time(lambda: [pin.aba(model, data, a, v, t) for a, v, t in states], repeat=5)
    t_old = best_time(lambda: np.array(fd_map(Q.T, QD.T, TAU.T, thetas)), repeat=3)
    what = f"{label}: forward_dynamics, {N_BATCH} states"
    rows.append(Row(what, t_ours, t_pin, f"{N_BATCH} pinocchio.aba calls"))
    rows.append(Row(what, t_ours, t_old, "the same method before (fn.map)"))
    return rows


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    paths = [("arm6", sample_urdf("arm6"), None), ("arm7", sample_urdf("arm7"), "hand")]
    paths += [(Path(a).stem, Path(a), None) for a in args]
    print_table("An arm's numeric methods", run(paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
