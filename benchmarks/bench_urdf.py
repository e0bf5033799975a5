"""Benchmark: URDF arms (6 and 7 joints) against python-control and Pinocchio.

Measured in one run, each against the baseline a user would otherwise reach for:

1. a 2 s step of the 6-joint sample arm under a PID: ``controlarm.simulate``
   (the compiled loop, warm) against ``control.input_output_response`` on
   the same diagram, and the largest difference between the two (target:
   100x faster, within 1e-5 rad);
2. one forward-dynamics evaluation: the compiled CasADi function called
   through controlarm's buffers against Pinocchio's ``aba`` from Python
   (target: within 3x), plus the expression size of the model;
3. the 7-joint sample arm in a PID loop from nothing, in a fresh process
   with an empty code cache: reading the URDF, deriving, compiling and
   simulating 2 s (target: under 60 s).

Run: ``python benchmarks/bench_urdf.py`` (needs the ``urdf`` and ``test``
extras: yourdfpy and pin).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import textwrap
import time

import control as ct
import numpy as np

import controlarm
from controlarm.arm import sample_urdf

try:
    from ._harness import Row, best_time, print_table
except ImportError:  # run as a script
    from _harness import Row, best_time, print_table

STEP = (0.3, -0.4, 0.5, -0.3, 0.4, 0.5)
COLD = textwrap.dedent(
    """
    import time, warnings
    t0 = time.perf_counter()
    import numpy as np
    import controlarm
    from controlarm.blocks import _codegen
    _codegen.CACHE_DIR = __import__("pathlib").Path({cache!r})
    warnings.simplefilter("ignore")
    arm = controlarm.urdf_arm(controlarm.arm.sample_urdf("arm7"), tip_link="hand")
    n = arm.n_links
    pid = controlarm.pid([400.0] * n, [100.0] * n, [40.0] * n, arm=arm)
    loop = controlarm.closed_loop(arm, pid)
    r = controlarm.simulate(loop, np.linspace(0, 2, 2001), 0.3)
    assert np.all(np.isfinite(r.outputs))
    print(time.perf_counter() - t0)
    """
)


def pid_loop(arm: controlarm.UrdfArm) -> ct.InterconnectedSystem:
    n = arm.n_links
    return controlarm.closed_loop(
        arm, controlarm.pid([400.0] * n, [100.0] * n, [40.0] * n, arm=arm)
    )


def run() -> list[Row]:
    rows = []
    # 3. first, so nothing of this process warms the cache it measures
    with tempfile.TemporaryDirectory() as cache:
        out = subprocess.run(
            [sys.executable, "-c", COLD.format(cache=cache)],
            capture_output=True,
            text=True,
            check=True,
        )
    cold = float(out.stdout.strip().splitlines()[-1])
    print(f"7-joint arm + PID from an empty cache: {cold:.1f} s to simulate 2 s (target < 60 s)")

    # 1. simulate against input_output_response
    arm = controlarm.urdf_arm(sample_urdf("arm6"))
    loop = pid_loop(arm)
    timepts = np.linspace(0.0, 2.0, 2001)
    ref = np.array(STEP)
    opts = {"rtol": 1e-8, "atol": 1e-10}
    fast = controlarm.simulate(loop, timepts, ref, **opts)  # compiles once
    t_fast = best_time(lambda: controlarm.simulate(loop, timepts, ref, **opts), repeat=3)
    U = np.tile(ref[:, None], (1, len(timepts)))
    t0 = time.perf_counter()
    slow = ct.input_output_response(loop, timepts, U, solve_ivp_kwargs=opts)
    t_slow = time.perf_counter() - t0
    n = arm.n_links
    diff = float(np.max(np.abs(fast.outputs[:n] - slow.outputs[:n])))
    print(f"6-joint PID step, simulate vs input_output_response: max |dq| = {diff:.2e} rad")
    rows.append(
        Row(
            "6-joint arm + PID, 2 s step",
            t_fast,
            t_slow,
            "input_output_response",
            target=">= 100x",
        )
    )

    # 2. one forward-dynamics evaluation against Pinocchio's aba
    import pinocchio as pin

    from controlarm.blocks._buffer import BufferedFunction
    from controlarm.blocks._codegen import compile_function

    for which, tip in (("arm6", None), ("arm7", "hand")):
        arm = controlarm.urdf_arm(sample_urdf(which), tip_link=tip)
        full = pin.buildModelFromUrdf(str(sample_urdf(which)))
        lock = [full.getJointId(j) for j in list(full.names)[1:] if j not in arm.joint_names]
        model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        data = model.createData()
        fd = BufferedFunction(compile_function(arm.model.forward_dynamics))
        rng = np.random.default_rng(0)
        q, qd, tau = (
            rng.uniform(-1, 1, arm.n_links),
            rng.normal(size=arm.n_links),
            rng.normal(size=arm.n_links),
        )
        qp = np.concatenate(
            [
                [np.cos(a), np.sin(a)] if j.nq == 2 else [a]
                for j, a in zip(list(model.joints)[1:], q, strict=True)
            ]
        )
        theta = arm.theta
        ours = fd.vector(q, qd, tau, theta)
        ref_acc = pin.aba(model, data, qp, qd, tau - arm.damping * qd)
        np.testing.assert_allclose(ours, ref_acc, rtol=1e-9, atol=1e-9)
        t_ours = best_time(
            lambda fd=fd, q=q, qd=qd, tau=tau, th=theta: fd.vector(q, qd, tau, th),
            repeat=5,
            number=5000,
        )
        t_pin = best_time(
            lambda m=model, d=data, qp=qp, qd=qd, tau=tau: pin.aba(m, d, qp, qd, tau),
            repeat=5,
            number=5000,
        )
        print(f"{which}: forward dynamics {arm.model.forward_dynamics.n_nodes()} SX nodes")
        rows.append(
            Row(f"{which}: one forward dynamics", t_ours, t_pin, "pinocchio.aba", target=">= 1/3")
        )
    return rows


def main() -> int:
    rows = run()
    print_table("URDF arms", rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
