"""The paper's arm behind 100:1 gears: PD gains tuned with and without the rotors' inertia.

Run ``python benchmarks/geared_arm.py [--out DIR] [--reuse] [--horizon 30] [--figure PNG]
[--json FILE] [--arm6]`` (``nice -n 10``: two nominal tunings, a few minutes each on a free core).

Issue 25's done-when: "Gains tuned for a geared arm (rotor inertia 10 times the link's) hold
on an independent simulation that includes the reflected inertia, where gains tuned without
it do not." The arm is Table 2's (links of 1 kg, 0.5 m, ``J_i`` = 0.5 kg m^2) with, at each
joint, a gear of ratio ``N`` = 100 and a rotor of ``J_m`` = 5e-4 kg m^2 on the motor side:
the reflected inertia ``N^2 J_m`` = 5 kg m^2 is 10 times each link's own ``J_i``.

1. *Tune* (controlarm, by its command line): PD with gravity compensation
   (``--controller pd_gc --uncertainty 0 --monte-carlo 0 --margins 0``), once on the geared
   arm (``--set arm.rotor_inertia=[...] --set arm.gear_ratio=[...]``) and once on the arm
   without its motors (the CAD model), each into its own directory under ``--out``.
   Both with ``--no-bound``: the minimum-time bound (reported, not used for the gains)
   fails on an arm with rotor inertia, as ``controlarm/tune/_bound.py`` builds its model
   without the motor terms ("Input 3 (theta) has mismatching shape. Got 20-by-1").
2. *Check* (nothing of controlarm): each ``gains.toml`` is read by
   ``benchmarks/independent_check.py``, whose arm, PD law with gravity feed-forward and
   requirement checks are typed by hand; the plant is the geared arm, its reflected inertia
   added to ``M``'s diagonal by hand there, the loop integrated by ``solve_ivp`` (Radau,
   rtol 1e-8, atol 1e-10, 1 ms output) over ``--horizon`` s. Both gain sets are also run on
   the arm without motors, for comparison. The gravity feed-forward is the file's model
   (the rotors add no gravity).
3. *Report*: per gain set and link, overshoot and undershoot (%, limit 2), the error at the
   end (% of the step, the 2 % band), the speed at the end (rad/s, at rest below 1e-3), the
   2 % settling time, the peak applied torque and the peak commanded torque (N m, limit
   100; the law saturates the command, so the applied torque meets the limit by
   construction) and the checks that fail; with ``--figure`` a PNG of both responses on the
   geared arm. Exit status 0 when the gains tuned with the rotors hold on the geared arm
   and those tuned without them do not (the done-when), 1 otherwise, 2 on bad arguments.

``--arm6``: then the same on the six-joint URDF arm ``controlarm/data/urdf/arm6.urdf``
(pd_gc nominal, some 10 min per tuning), with ``N`` = 100 and ``N^2 J_m`` 10 times each
child link's own inertia about its joint axis at its centre of mass (the analogue of
``J_i``). The command line's ``--set arm.*`` does not apply to a URDF arm, so the geared
arm is given as a model file (the format of ``python -m controlarm.identify``: the URDF's
links and the rotors; ``urdf_arm(path, rotor_inertia=, gear_ratio=)`` is the same arm)
with ``--model FILE --urdf arm6.urdf``. Both are checked by
``benchmarks/check_urdf_gains.py --rotor-inertia ... --gear-ratio ...`` (Pinocchio's CRBA
and nonlinear effects, the rotors added by hand, LSODA over ``--arm6-horizon`` s).
With ``--reuse``, the directories ``arm6_with_rotors`` and ``arm6_without_rotors`` under
``--out`` that hold a ``gains.toml`` are checked as they are.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

GEAR_RATIO = 100.0
LINK_INERTIA = 0.5  # kg m^2, Table 2's J_i of every link
ROTOR_FACTOR = 10.0  # N^2 J_m / J_i
ROTOR_INERTIA = ROTOR_FACTOR * LINK_INERTIA / GEAR_RATIO**2  # 5e-4 kg m^2, motor side
N_LINKS = 3
TUNE_FLAGS = ("--controller", "pd_gc", "--uncertainty", "0", "--monte-carlo", "0", "--no-bound")
CASES = ("with rotors", "without rotors")  # the gain sets: tuned on the geared arm or not
CONTROLLER = "pd_gc"


def _independent_check() -> ModuleType:
    """``benchmarks/independent_check.py`` as a module (it imports nothing of controlarm)."""
    name = "independent_check"
    if name in sys.modules:
        return sys.modules[name]
    path = Path(__file__).resolve().parent / "independent_check.py"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up while being made
    spec.loader.exec_module(module)
    return module


ic = _independent_check()


def motor_settings() -> list[str]:
    """The ``--set`` arguments that put the rotors and gears on the paper's arm."""
    jm = ",".join([f"{ROTOR_INERTIA:g}"] * N_LINKS)
    ratio = ",".join([f"{GEAR_RATIO:g}"] * N_LINKS)
    return ["--set", f"arm.rotor_inertia=[{jm}]", "--set", f"arm.gear_ratio=[{ratio}]"]


def tune(case: str, out: Path) -> float:
    """Tune the PD with gravity compensation for ``case`` into ``out``; the seconds taken.

    Raises ``RuntimeError`` when the tuner does not exit with status 0.
    """
    argv = [sys.executable, "-m", "controlarm.tune", *TUNE_FLAGS, "--margins", "0"]
    argv += ["--out", str(out), "--force", "--quiet"]
    if case == "with rotors":
        argv += motor_settings()
    start = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(
            f"tuning {case!r} failed with status {done.returncode}: {done.stderr[-2000:]}"
        )
    return time.perf_counter() - start


def geared_plant(arm: Any) -> Any:
    """``arm`` (an ``independent_check.Arm``) with the rotors' ``N^2 J_m`` on every joint."""
    return replace(arm, rotor=np.full(arm.n, GEAR_RATIO**2 * ROTOR_INERTIA))


def read_spec(directory: Path) -> Any:
    """The ``pd_gc`` table of ``directory/gains.toml`` as an ``independent_check.Spec``."""
    specs, skipped = ic.read_specs(directory)
    by_name = {s.name: s for s in specs}
    if CONTROLLER not in by_name:
        raise ValueError(
            f"no {CONTROLLER!r} in {directory}/gains.toml ({skipped or list(by_name)})"
        )
    return by_name[CONTROLLER]


def run_case(spec: Any, plant: Any, horizon: float) -> dict[str, Any]:
    """``spec``'s gains on ``plant``: the per-link metrics, the failed checks and the run."""
    sc = spec.scenarios[0]
    ref = spec.reference_for(sc)
    tr = ic.simulate(spec.law, plant, ref, horizon)
    fails, _, over = ic.check(replace(spec, arm=plant), sc, tr)
    p = (tr.q - sc.initial[:, None]) / sc.amplitude[:, None]
    band = spec.requirements.settling_band
    return {
        "overshoot": (100 * np.maximum(0.0, p.max(axis=1) - 1)).tolist(),
        "undershoot": (100 * np.maximum(0.0, -p.min(axis=1)) + 0.0).tolist(),  # no -0
        "final_error": (100 * np.abs(p[:, -1] - 1)).tolist(),
        "final_speed": np.abs(tr.qd[:, -1]).tolist(),
        "settling_time": [ic._settling_time(tr.t, p[i], band) for i in range(plant.n)],
        "peak_torque": np.abs(tr.tau).max(axis=1).tolist(),
        "peak_command": np.abs(tr.u).max(axis=1).tolist(),
        "failed": [f.detail for f in fails],
        "command_over_limit": over,
        "nfev": tr.nfev,
        "trajectory": tr,
    }


ROWS = (
    ("overshoot", "overshoot (%)", "{:.3f}"),
    ("undershoot", "undershoot (%)", "{:.3f}"),
    ("final_error", "error at the end (%)", "{:.2e}"),
    ("final_speed", "speed at the end (rad/s)", "{:.1e}"),
    ("settling_time", "settling time 2 % (s)", "{:.3f}"),
    ("peak_torque", "peak |tau| applied (N m)", "{:.1f}"),
    ("peak_command", "peak |u| commanded (N m)", "{:.1f}"),
)


def table(results: dict[str, dict[str, Any]], gains: dict[str, dict[str, list[float]]]) -> str:
    """The gains, then one block per plant: a row per metric, a column per gain set and link."""
    lines = ["gains (kp | kd), link 1..3:"]
    for case in CASES:
        kp = ", ".join(f"{v:.2f}" for v in gains[case]["kp"])
        kd = ", ".join(f"{v:.2f}" for v in gains[case]["kd"])
        lines.append(f"  tuned {case:<15} kp {kp} | kd {kd}")
    for plant in ("geared arm", "arm without motors"):
        head = f"{'on the ' + plant:<28}" + "".join(
            f"{f'{case} L{i + 1}':>18}" for case in CASES for i in range(N_LINKS)
        )
        lines += ["", head, "-" * len(head)]
        for key, label, fmt in ROWS:
            cells = [fmt.format(v) for case in CASES for v in results[f"{case} | {plant}"][key]]
            lines.append(f"{label:<28}" + "".join(f"{c:>18}" for c in cells))
        for case in CASES:
            r = results[f"{case} | {plant}"]
            verdict = "; ".join(r["failed"]) if r["failed"] else "every requirement holds"
            lines.append(f"  tuned {case}: {verdict}")
    return "\n".join(lines)


def figure(results: dict[str, dict[str, Any]], path: Path, window: float = 3.0) -> None:
    """Both gain sets' angles and torques on the geared arm over the first ``window`` s."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, N_LINKS, figsize=(11, 5.5), sharex=True)
    styles = {"with rotors": ("C0", "-"), "without rotors": ("C3", "--")}
    for case in CASES:
        tr = results[f"{case} | geared arm"]["trajectory"]
        keep = tr.t <= window
        color, ls = styles[case]
        for i in range(N_LINKS):
            label = f"tuned {case}"
            axes[0, i].plot(tr.t[keep], tr.q[i, keep], color=color, ls=ls, label=label)
            axes[1, i].plot(tr.t[keep], tr.tau[i, keep], color=color, ls=ls, label=label)
    for i in range(N_LINKS):
        ax = axes[0, i]
        for level, dash in ((1.02, ":"), (0.98, ":")):
            ax.axhline(level, color="0.5", ls=dash, lw=0.8)
        ax.set_title(f"link {i + 1}")
        ax.set_ylabel("q (rad)" if i == 0 else "")
        axes[1, i].axhline(100.0, color="0.5", ls=":", lw=0.8)
        axes[1, i].axhline(-100.0, color="0.5", ls=":", lw=0.8)
        axes[1, i].set_xlabel("t (s)")
        axes[1, i].set_ylabel("tau (N m)" if i == 0 else "")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    fig.suptitle(
        f"PD + gravity compensation on the paper's arm with N = {GEAR_RATIO:g}, "
        f"J_m = {ROTOR_INERTIA:g} kg m² (N² J_m = 10 J_i); dotted: the 2 % band, ±100 N m",
        fontsize=9,
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def measure(out: Path, reuse: bool, horizon: float) -> tuple[dict[str, Any], dict[str, Any]]:
    """Tune (unless ``reuse``) and check both gain sets on both plants."""
    specs, gains, seconds = {}, {}, {}
    for case in CASES:
        directory = out / case.replace(" ", "_")
        if not (reuse and (directory / "gains.toml").exists()):
            print(f"tuning {case} into {directory} ...", file=sys.stderr, flush=True)
            seconds[case] = tune(case, directory)
            print(f"  {seconds[case]:.0f} s", file=sys.stderr, flush=True)
        specs[case] = read_spec(directory)
        gains[case] = {"kp": specs[case].law.kp.tolist(), "kd": specs[case].law.kd.tolist()}
    geared_file = specs["with rotors"].arm
    if geared_file.rotor is None or not np.allclose(
        geared_file.rotor, ROTOR_FACTOR * LINK_INERTIA
    ):
        raise ValueError(f"the geared file's reflected inertia is {geared_file.rotor}, not 5")
    if specs["without rotors"].arm.rotor is not None:
        raise ValueError("the arm without motors has rotor inertia in its file")
    plants = {
        "geared arm": geared_plant(specs["without rotors"].arm),
        "arm without motors": specs["without rotors"].arm,
    }
    results = {}
    for case in CASES:
        for name, plant in plants.items():
            results[f"{case} | {name}"] = run_case(specs[case], plant, horizon)
    return results, {"gains": gains, "tuning_seconds": seconds}


# ---------------------------------------------------------------------------
# The six-joint URDF arm (--arm6)
# ---------------------------------------------------------------------------

ARM6 = Path(__file__).resolve().parents[1] / "controlarm" / "data" / "urdf" / "arm6.urdf"


def arm6_rotors() -> tuple[np.ndarray, np.ndarray]:
    """``J_m`` and ``N`` per joint of arm6: ``N^2 J_m`` 10 times the child link's own
    inertia about the joint axis at its centre of mass (the analogue of Table 2's ``J_i``)."""
    from controlarm import urdf_arm

    chain = urdf_arm(ARM6).chain
    own = np.array(
        [
            float(j.axis @ b.inertia @ j.axis)
            for j, b in zip(chain.joints, chain.bodies, strict=True)
        ]
    )
    return ROTOR_FACTOR * own / GEAR_RATIO**2, np.full(own.size, GEAR_RATIO)


def arm6_model_file(path: Path) -> Path:
    """A model file (``python -m controlarm.identify``'s format) of arm6 as its URDF says,
    plus the rotors: how the command line tunes a URDF arm with ``rotor_inertia`` (its
    ``--set arm.*`` does not apply to a URDF arm)."""
    from controlarm import urdf_arm

    chain = urdf_arm(ARM6).chain
    jm, ratio = arm6_rotors()
    lines = [
        'format = "controlarm-model"',
        "version = 1",
        "",
        "[arm]",
        'kind = "urdf"',
        f"urdf = {json.dumps(str(ARM6))}",
        "gravity = [0.0, 0.0, -9.81]",
        "payload = 0.0",
        f"friction = {np.asarray(chain.damping, float).tolist()}",
        f"rotor_inertia = {jm.tolist()}",
        f"gear_ratio = {ratio.tolist()}",
    ]
    for name, body in zip(chain.link_names, chain.bodies, strict=True):
        i = np.asarray(body.inertia, float)
        six = [float(i[a, b]) for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]
        lines += ["", f"[arm.links.{name}]", f"mass = {float(body.mass)!r}"]
        lines += [f"com = {np.asarray(body.com, float).tolist()}", f"inertia = {six}"]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def tune_arm6(case: str, out: Path) -> float:
    """Tune arm6's PD with gravity compensation for ``case`` into ``out``; the seconds."""
    argv = [sys.executable, "-m", "controlarm.tune", *TUNE_FLAGS, "--margins", "0"]
    argv += ["--urdf", str(ARM6), "--jobs", "1", "--out", str(out), "--force", "--quiet"]
    if case == "with rotors":
        argv += ["--model", str(arm6_model_file(out.parent / "arm6_geared_model.toml"))]
    start = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(
            f"tuning arm6 {case!r} failed ({done.returncode}): {done.stderr[-2000:]}"
        )
    return time.perf_counter() - start


def check_arm6(directory: Path, horizon: float) -> dict[str, Any]:
    """``benchmarks/check_urdf_gains.py`` (Pinocchio, the law by hand) of the gains in
    ``directory`` on geared arm6 (``--rotor-inertia``, ``--gear-ratio``): its JSON outcome."""
    jm, ratio = arm6_rotors()
    script = Path(__file__).resolve().parent / "check_urdf_gains.py"
    target = directory / "check_geared.json"
    argv = [sys.executable, str(script), str(directory), "--horizon", f"{horizon:g}"]
    argv += ["--rotor-inertia", ",".join(map(repr, jm.tolist()))]
    argv += ["--gear-ratio", ",".join(map(repr, ratio.tolist())), "--json", str(target)]
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    if done.returncode not in (0, 1):
        raise RuntimeError(f"check_urdf_gains failed ({done.returncode}): {done.stderr[-2000:]}")
    return json.loads(target.read_text())[0]


def arm6_table(out: Path, reuse: bool, horizon: float) -> tuple[str, bool]:
    """Tune arm6 with and without its rotors (unless ``reuse``), check both on geared arm6:
    the table, and whether the first set holds and the second does not."""
    jm, _ = arm6_rotors()
    lines = [f"arm6: N = {GEAR_RATIO:g}, J_m = " + ", ".join(f"{v:.3g}" for v in jm) + " kg m^2"]
    holds = {}
    for case in CASES:
        directory = out / f"arm6_{case.replace(' ', '_')}"
        if not (reuse and (directory / "gains.toml").exists()):
            print(f"tuning arm6 {case} into {directory} ...", file=sys.stderr, flush=True)
            print(f"  {tune_arm6(case, directory):.0f} s", file=sys.stderr, flush=True)
        res = check_arm6(directory, horizon)
        rows = res["scenarios"][0]["rows"]
        holds[case] = bool(res["holds"])
        lines.append(f"tuned {case}, on geared arm6: {'holds' if res['holds'] else 'FAILS'}")
        for key in ("overshoot", "undershoot", "end_error", "settling_time", "peak_torque"):
            lines.append(f"  {key:<14}" + "".join(f"{r[key]:>10.3g}" for r in rows))
        for joint, why in res["scenarios"][0]["fails"].items():
            lines += [f"  FAIL {joint}: {w}" for w in why]
    return "\n".join(lines), holds["with rotors"] and not holds["without rotors"]


def main(argv: list[str] | None = None) -> int:
    """The command line; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="/tmp/geared_arm", help="tuning results (/tmp/geared_arm)")
    ap.add_argument("--reuse", action="store_true", help="check the gains already in --out")
    ap.add_argument("--horizon", type=float, default=30.0, help="run length, s (default 30)")
    ap.add_argument("--figure", help="write the responses on the geared arm as this PNG")
    ap.add_argument("--json", help="write the metrics and gains as JSON")
    ap.add_argument(
        "--arm6", action="store_true", help="then the same on the URDF arm arm6 (~10 min each)"
    )
    ap.add_argument("--arm6-horizon", type=float, default=20.0, help="arm6's run, s (20)")
    args = ap.parse_args(argv)
    if not args.horizon > 0 or not args.arm6_horizon > 0:
        ap.error(
            f"--horizon and --arm6-horizon must be > 0, got {args.horizon!r}, "
            f"{args.arm6_horizon!r}"
        )
    print(
        f"rotors: N = {GEAR_RATIO:g}, J_m = {ROTOR_INERTIA:g} kg m^2, N^2 J_m = "
        f"{GEAR_RATIO**2 * ROTOR_INERTIA:g} kg m^2 = {ROTOR_FACTOR:g} x J_i per joint"
    )
    try:
        results, info = measure(Path(args.out), args.reuse, args.horizon)
    except (RuntimeError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(table(results, info["gains"]))
    if args.figure:
        figure(results, Path(args.figure))
    if args.json:
        doc = {k: {m: v for m, v in r.items() if m != "trajectory"} for k, r in results.items()}
        Path(args.json).write_text(json.dumps(doc | info, indent=2) + "\n")
    arm6_ok = True
    if args.arm6:
        try:
            text, arm6_ok = arm6_table(Path(args.out), args.reuse, args.arm6_horizon)
        except (RuntimeError, ValueError, OSError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print("\n" + text)
    holds = not results["with rotors | geared arm"]["failed"]
    breaks = bool(results["without rotors | geared arm"]["failed"])
    return 0 if holds and breaks and arm6_ok else 1


if __name__ == "__main__":
    sys.exit(main())
