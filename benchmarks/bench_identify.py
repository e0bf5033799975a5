"""Benchmark: identification of held-out arms (issue 26's done-when), measured in one run.

For the paper's arm and the 6-joint sample URDF arm (``arm6``):

1. **excitation design** (:func:`controlarm.identify.excitation`, period 10 s,
   5 harmonics, the arm's limits): wall time (target <= 120 s) and the
   condition number of the normalised identification regressor, against the
   design's random start (a random series at rest within the same limits)
   and against :func:`~controlarm.identify.fourier_reference`'s default random
   series (what a user would otherwise log);
2. **a held-out arm**: masses and inertias moved 20 % from the file (signs
   alternating, seeded), viscous and Coulomb friction added; its log is the
   excitation for 60 s at 1 kHz, torques from the true arm's inverse dynamics
   with the exact ``sign`` friction (perfect tracking), encoder quantisation
   to 17 bits per turn and torque noise of 1 % of each joint's peak torque;
   ``qd`` and ``qdd`` are not logged (estimated by filtering);
3. **identification** from the CAD prior: wall time (target <= 60 s for the
   6-joint arm), the identified masses (target within 2 %; a chain's link
   masses are not identifiable one by one, their std is ``nan``: the base
   parameters are reported in units of their standard deviation instead),
   friction (target within 5 %), and the torque prediction on an unseen
   trajectory (another random series, 20 s, exact derivatives, fresh noise):
   RMS of measured minus predicted over the injected noise (target <= 1.2).

Run: ``python benchmarks/bench_identify.py [--json FILE]`` (exit 1 when a target
is missed). Needs yourdfpy for the URDF arm.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

import controlarm
from controlarm.arm import base_parameters, parameter_vector, sample_urdf, urdf_arm
from controlarm.identify import excitation, fourier_reference, identify
from controlarm.identify._design import _condition
from controlarm.identify._estimate import columns, rigid_part

RATE, DURATION, BITS, NOISE_SHARE = 1000.0, 60.0, 17, 0.01


def arms() -> dict[str, tuple[controlarm.RigidArm, controlarm.RigidArm]]:
    """``name -> (CAD, true)``: the true arm moved 20 % from the file, friction added."""
    P = controlarm.ArmParams.paper()
    true = P.replace(
        masses=tuple(m * f for m, f in zip(P.masses, (1.2, 0.8, 1.2), strict=True)),
        inertias=tuple(j * f for j, f in zip(P.inertias, (0.8, 1.2, 0.8), strict=True)),
        friction=(0.5, 0.3, 0.2),
        coulomb=(1.0, 0.5, 0.3),
    )
    out = {"paper arm": (controlarm.planar_arm(), controlarm.planar_arm(true))}
    path = sample_urdf("arm6")
    sign = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    rough = urdf_arm(
        path, b=[2.0, 2.0, 1.5, 0.5, 0.5, 0.3], coulomb=[3.0, 3.0, 2.0, 0.8, 0.8, 0.5]
    )
    out["arm6 (URDF)"] = (
        urdf_arm(path),
        rough.scaled(mass=1 + 0.2 * sign, inertia=1 - 0.2 * sign),
    )
    return out


def exact_torques(arm: controlarm.RigidArm, q, qd, qdd) -> np.ndarray:
    """Inverse dynamics with the exact ``sign`` friction (a real arm's sliding friction)."""
    smooth = arm.inverse_dynamics(q, qd, qdd)
    return smooth - arm.friction_torque(qd) + arm.friction_torque(qd, form="exact")


def held_out_log(
    true: controlarm.RigidArm, ref, rng: np.random.Generator, duration: float = DURATION
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The log of ``true`` along the reference ``ref`` (perfect tracking) and the noise.

    ``duration`` seconds at ``RATE``: ``t``, ``q`` quantised to ``BITS`` bits per
    turn and ``tau`` (:func:`exact_torques`) with Gaussian noise of ``NOISE_SHARE``
    of each joint's peak torque; ``qd``/``qdd`` are not logged. Returns the log
    and the noise's standard deviation per joint, N m.
    """
    t = np.arange(0.0, duration, 1.0 / RATE)
    q, qd, qdd = (v.T for v in ref.evaluate(t))
    tau = exact_torques(true, q, qd, qdd)
    sigma = NOISE_SHARE * np.max(np.abs(tau), axis=0)
    step = 2 * np.pi / 2**BITS
    log = {
        "t": t,
        "q": np.round(q / step) * step,
        "tau": tau + sigma * rng.standard_normal(q.shape),
    }
    return log, sigma


def condition(cad: controlarm.RigidArm, ref, period: float) -> float:
    """The normalised identification regressor's condition over one period (500 points)."""
    t = np.arange(500) * period / 500
    q, qd, qdd = (v.T for v in ref.evaluate(t))
    cols = columns(base_parameters(rigid_part(cad)), "exact")
    return _condition(cols.matrix(q, qd, qdd).reshape(q.size, -1))


def held_out(name: str, cad, true, rng: np.random.Generator) -> dict[str, object]:
    """Design, simulate, identify, predict; the figures of one arm."""
    n = cad.n_links
    t0 = time.perf_counter()
    exc = excitation(cad, period=10.0, harmonics=5)
    design_s = time.perf_counter() - t0
    naive = fourier_reference(n, period=10.0, harmonics=5)
    log, sigma = held_out_log(true, exc, rng)
    t = log["t"]
    t0 = time.perf_counter()
    res = identify(cad, log)
    identify_s = time.perf_counter() - t0
    unseen = fourier_reference(n, period=7.0, harmonics=4, amplitude=0.4, seed=11)
    tu = np.arange(0.0, 20.0, 1.0 / RATE)
    qu, qdu, qddu = (v.T for v in unseen.evaluate(tu))
    measured = exact_torques(true, qu, qdu, qddu) + sigma * rng.standard_normal(qu.shape)
    ratio = np.sqrt(np.mean((measured - res.predict(qu, qdu, qddu)) ** 2, axis=0)) / sigma
    return {
        "arm": name,
        "design_s": design_s,
        "design_iterations": exc.iterations,
        "design_success": exc.success,
        "condition": exc.condition,
        "start_condition": exc.start_condition,
        "fourier_reference_condition": condition(cad, naive, 10.0),
        "identify_s": identify_s,
        "identify_success": res.success,
        "samples": int(t.size),
        "sigma": sigma.tolist(),
        "prediction_over_noise": ratio.tolist(),
        "table": table(cad, true, res),
        "base_z": base_z(true, res),
    }


def _values(arm) -> dict[str, np.ndarray]:
    """The reported parameters of an arm: masses (the planar arm's inertias too), friction."""
    v = arm.theta_values()
    n = arm.n_links
    out = {"masses" if hasattr(arm, "arm_params") else "mass": v["m"]}
    if hasattr(arm, "arm_params"):
        out["inertias"] = v["J"]
    return out | {"friction": v["b"], "coulomb": v.get("coulomb", np.zeros(n))}


def table(cad, true, res) -> list[dict[str, object]]:
    """Rows: parameter, true, identified, CAD value, standard deviation, error %."""
    prior = _values(cad)
    rows = []
    for key, values in _values(true).items():
        for i, value in enumerate(values):
            got = float(res.parameters[key][i])
            rows.append(
                {
                    "parameter": f"{key}[{i}]",
                    "true": float(value),
                    "identified": got,
                    "cad": float(prior[key][i]),
                    "std": float(res.std[key][i]),
                    "error_pct": 100 * (got - value) / value,
                }
            )
    return rows


def base_z(true, res) -> dict[str, float]:
    """The base parameters' errors in units of their standard deviation."""
    rigid = rigid_part(true)
    base = res.columns.base
    want = base.base_values(parameter_vector(rigid))
    got, std = res.base_values[: base.rank], res.base_std[: base.rank]
    z = np.abs(got - want) / np.maximum(std, 1e-300)
    return {"count": int(z.size), "within_3_std": int(np.sum(z < 3)), "max_z": float(z.max())}


def report(figures: dict[str, object]) -> list[str]:
    """The printed lines of one arm, and the targets it missed (returned last)."""
    f = figures
    lines = [f"== {f['arm']}"]
    lines.append(
        f"excitation design: {f['design_s']:.1f} s ({f['design_iterations']} iterations, "
        f"success {f['design_success']}); condition {f['condition']:.2f} (its random start "
        f"{f['start_condition']:.1f}, fourier_reference {f['fourier_reference_condition']:.1f})"
    )
    ratio = np.array(f["prediction_over_noise"])
    lines.append(
        f"identification of {f['samples']} samples: {f['identify_s']:.1f} s (success "
        f"{f['identify_success']}); unseen-trajectory RMS / noise per joint "
        + " ".join(f"{r:.3f}" for r in ratio)
    )
    z = f["base_z"]
    lines.append(
        f"base parameters within 3 std of the true: {z['within_3_std']} of {z['count']} "
        f"(max {z['max_z']:.2f} std)"
    )
    lines.append(
        f"{'parameter':<14}{'true':>10}{'identified':>12}{'CAD':>10}{'std':>11}{'err %':>9}"
    )
    for r in f["table"]:
        lines.append(
            f"{r['parameter']:<14}{r['true']:>10.4f}{r['identified']:>12.4f}{r['cad']:>10.4f}"
            f"{r['std']:>11.2e}{r['error_pct']:>9.3f}"
        )
    return lines


def missed(f: dict[str, object]) -> list[str]:
    """The done-when targets this arm misses."""
    out = []
    if f["design_s"] > 120:
        out.append(f"{f['arm']}: design {f['design_s']:.0f} s > 120 s")
    if f["arm"].startswith("arm6") and f["identify_s"] > 60:
        out.append(f"{f['arm']}: identification {f['identify_s']:.0f} s > 60 s")
    if max(f["prediction_over_noise"]) > 1.2:
        out.append(f"{f['arm']}: prediction RMS above 1.2 x the noise")
    for r in f["table"]:
        limit = 2.0 if r["parameter"].startswith("mass") else 5.0
        if r["parameter"].startswith("inertia") or not math.isfinite(r["std"]):
            continue  # no target for inertias; a chain's masses: see the base parameters
        if abs(r["error_pct"]) > limit:
            out.append(f"{f['arm']}: {r['parameter']} off by {r['error_pct']:.2f} %")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the figures to this file")
    parser.add_argument("--only", choices=("paper", "arm6"), help="one arm only")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(26)
    results, misses = [], []
    for name, (cad, true) in arms().items():
        if args.only and not name.startswith(args.only):
            continue
        figures = held_out(name, cad, true, rng)
        print("\n".join(report(figures)), flush=True)
        results.append(figures)
        misses += missed(figures)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)
    print("all targets met" if not misses else "missed: " + "; ".join(misses))
    return 1 if misses else 0


if __name__ == "__main__":
    sys.exit(main())
