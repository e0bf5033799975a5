"""Identify-then-tune on the 6-joint URDF arm: a "true" arm, its log, its model, two gain sets.

Issue 26, point 7 (the 6-joint variant of ``docs/identify_to_tune.ipynb``) and its
second done-when item, in one run:

1. **The true arm** (:func:`true_arm_urdf`): ``arm6``'s six moving links with the mass
   and the inertia tensor each scaled by a seeded factor of 10-20 % (up or down), the
   centre of mass moved by up to 5 mm per axis, the viscous friction
   (``<dynamics damping>``) raised to 1.5-2.5 times the file's and Coulomb friction
   written as ``<dynamics friction>`` (:data:`TRUE_COULOMB`). Written as a URDF
   (``true_arm.urdf``), which ``urdf_arm(path, coulomb="urdf")`` and the independent
   checker read.
2. **The log** (:func:`tracking_log`): :func:`controlarm.identify.excitation` on the
   CAD arm (period 10 s, 5 harmonics), the true arm driven along it by a
   computed-torque controller built on the *CAD* model (so it tracks, not exactly), in
   closed loop with :func:`controlarm.simulate` (the smooth Coulomb form
   ``tanh(qd / 0.01)``), 60 s at 1 kHz; the logged ``q`` quantised as a 17-bit encoder,
   the applied torque with Gaussian noise of 1 % of each joint's RMS torque; ``t``,
   ``q[i]``, ``tau[i]`` in the documented CSV format (``log.csv``).
3. **Identification**: ``python -m controlarm.identify log.csv --urdf arm6.urdf --out
   model.toml``, timed.
4. **Tuning**: ``python -m controlarm.tune --urdf arm6.urdf --controller pd_gc
   --uncertainty 0 --monte-carlo 0 --margins 0 --set solver.max_iter=300 --set
   solver.minimize_settling=false`` (:data:`TUNE`) once with ``--model model.toml`` and
   once on the CAD file (or the directories of earlier runs, ``--model-gains`` /
   ``--cad-gains``).
5. **The check**: ``benchmarks/check_urdf_gains.py`` of both gain sets on the true arm
   (``--plant-urdf true_arm.urdf --plant-coulomb urdf``), each with the gravity
   feed-forward of the model it was tuned on (``--feedforward-model model.toml`` for
   the identified one); PASS/FAIL per requirement.
6. **The table**: per link, true / identified / CAD / std of the masses, and the base
   parameters (the identifiable combinations) with their standard deviations.

Run: ``python benchmarks/identify_arm6_to_tune.py --out DIR [--cad-gains DIR]
[--model-gains DIR] [--skip-tune]``. Every file is written atomically into ``DIR``,
which must not exist yet (nothing is overwritten). Exit status 0 when the identified
gains hold on the true arm and the CAD gains do not, 1 otherwise, 2 on bad usage.
Takes 30-60 minutes on the 2-core machine (more under load), most of it the tunings.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

import controlarm
from controlarm.arm import base_parameters, parameter_vector, sample_urdf, urdf_arm
from controlarm.identify import excitation, read_model, write_log
from controlarm.identify._estimate import rigid_part

RATE, DURATION, BITS, NOISE_SHARE, SEED = 1000.0, 60.0, 17, 0.01, 26
VISCOUS_FACTOR = (1.5, 2.5)  # the true b over the file's damping, drawn per joint
TRUE_COULOMB = (2.5, 3.0, 1.5, 0.15, 0.05, 0.008)
"""The true arm's Coulomb friction, N m. The wrists' are small on purpose: the smooth
form ``tanh(qd / 0.01)`` damps a joint at rest like ``c / 0.01`` N m s/rad, and on the
last wrist (8e-4 kg m^2) more than 0.02 N m makes the loop too stiff for the tuner's
RK4 at 1 ms (``c / (0.01 J) dt < 2.8``); these keep it below 1 on every joint."""
COM_SHIFT = 0.005  # m, per axis at most
SCALE = (0.1, 0.2)  # |factor - 1| of each link's mass and inertia tensor
ROOT = Path(__file__).resolve().parent.parent
CHECKER = ROOT / "benchmarks" / "check_urdf_gains.py"
TUNE = ["--controller", "pd_gc", "--uncertainty", "0", "--monte-carlo", "0", "--margins", "0"]
TUNE += ["--set", "solver.max_iter=300", "--set", "solver.minimize_settling=false"]
"""Both tunings alike: 300 IPOPT iterations at most (a URDF arm's default since; the
identified arm's solve, with dry friction, took 133 on 2026-12-18), no settling search
(four more solves, most of an earlier CAD run's 303 iterations)."""


def _f(x: float) -> str:
    return repr(float(x))


def _moved(rng: np.random.Generator) -> float:
    """A factor 1 +- (10..20 %), the sign at random."""
    return float(1.0 + rng.choice((-1.0, 1.0)) * rng.uniform(*SCALE))


def true_arm_urdf(
    source: Path, seed: int = SEED, *, cad: controlarm.RigidArm | None = None
) -> tuple[str, dict[str, Any]]:
    """The true arm's URDF text and what was moved, per link and joint (module step 1).

    Each moving link of the chain (``urdf_arm(source).link_names``) gets its
    ``<mass>`` times one factor, its ``<inertia>`` tensor times another (both 1 +-
    10..20 %, seeded), and its inertial origin moved by up to ``COM_SHIFT`` per axis;
    each moving joint's ``<dynamics>`` gets ``damping`` times ``VISCOUS_FACTOR`` and
    ``friction`` = ``TRUE_COULOMB``. Fixed children (the flange) are left as they are.
    ``cad``: ``urdf_arm(source)`` if already read.
    """
    cad = urdf_arm(source) if cad is None else cad
    rng = np.random.default_rng(seed)
    tree = ET.parse(source)
    links = {el.get("name"): el for el in tree.getroot().iter("link")}
    joints = {el.get("name"): el for el in tree.getroot().iter("joint")}
    moved: dict[str, Any] = {"links": {}, "joints": {}}
    for name in cad.link_names:
        inertial = links[name].find("inertial")
        if inertial is None:
            raise ValueError(f"link {name!r} has no <inertial> to move")
        mass, inertia = inertial.find("mass"), inertial.find("inertia")
        origin = inertial.find("origin")
        if mass is None or inertia is None:
            raise ValueError(f"link {name!r} needs <mass> and <inertia>, got neither or one")
        if origin is None:
            origin = ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
        fm, fi = _moved(rng), _moved(rng)
        shift = rng.uniform(-COM_SHIFT, COM_SHIFT, 3)
        mass.set("value", _f(float(mass.get("value", "0")) * fm))
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            inertia.set(key, _f(float(inertia.get(key, "0")) * fi))
        xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()]) + shift
        origin.set("xyz", " ".join(_f(v) for v in xyz))
        moved["links"][name] = {"mass_factor": fm, "inertia_factor": fi, "com_shift": shift}
    for name, c in zip(cad.joint_names, TRUE_COULOMB, strict=True):
        dyn = joints[name].find("dynamics")
        if dyn is None:
            dyn = ET.SubElement(joints[name], "dynamics")
        b = float(dyn.get("damping", "0")) * rng.uniform(*VISCOUS_FACTOR)
        dyn.set("damping", _f(b))
        dyn.set("friction", _f(c))
        moved["joints"][name] = {"b": b, "coulomb": c}
    text = ET.tostring(tree.getroot(), encoding="unicode")
    head = "<?xml version='1.0'?>\n<!-- arm6 as the 'true' arm of benchmarks/"
    head += f"identify_arm6_to_tune.py (seed {seed}): inertials and friction moved -->\n"
    return head + text + "\n", moved


def write_new(path: Path, write: Any) -> Path:
    """``write(tmp)`` into a temporary file beside ``path``, then linked as ``path``
    (atomic, and ``FileExistsError`` rather than overwriting)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp's 0600 otherwise
        os.link(tmp, path)  # fails if path exists
    finally:
        os.unlink(tmp)
    return path


def write_text(path: Path, text: str) -> Path:
    """``text`` as ``path``, atomically, never overwriting."""
    return write_new(path, lambda p: p.write_text(text))


def tracking_gains(cad: controlarm.RigidArm) -> tuple[float, float]:
    """The computed-torque loop's outer gains, 1/s^2 and 1/s: critically damped at 30 rad/s."""
    w = 30.0
    return w**2, 2.0 * w


def tracking_log(
    true: controlarm.RigidArm, cad: controlarm.RigidArm, exc: Any, rng: np.random.Generator
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The log of ``true`` tracking the excitation ``exc`` in closed loop (module step 2).

    Returns the log (``t``, ``q`` quantised, ``tau`` noisy) and its facts (noise per
    joint, tracking error, peak torque, the simulation's wall time).
    """
    kp, kd = tracking_gains(cad)
    effort = np.asarray(cad.effort_limit, float)
    ctrl = controlarm.computed_torque(cad, kp, kd, tau_max=effort)
    loop = controlarm.closed_loop(true, ctrl)
    t = np.arange(round(DURATION * RATE)) / RATE
    q0 = exc.evaluate([0.0])[0][:, 0]
    x0 = np.concatenate([q0, np.zeros(true.n_links)])
    start = time.perf_counter()
    resp = controlarm.simulate(loop, t, exc.inputs_for(loop, t), x0, friction="smooth")
    seconds = time.perf_counter() - start
    n = true.n_links
    q, tau = resp.outputs[:n].T, resp.outputs[2 * n : 3 * n].T
    log, sigma = sensed(t, q, tau, rng)
    facts = {
        "simulate_s": seconds,
        "noise_sigma": sigma.tolist(),
        "tracking_rms": np.sqrt(np.mean((q - exc.evaluate(t)[0].T) ** 2, axis=0)).tolist(),
        "peak_torque": np.abs(tau).max(axis=0).tolist(),
        "effort_limit": effort.tolist(),
        "encoder_step": 2 * np.pi / 2**BITS,
    }
    return log, facts


def sensed(
    t: np.ndarray, q: np.ndarray, tau: np.ndarray, rng: np.random.Generator
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """What the robot logs of ``q`` and ``tau`` (N, n): ``q`` rounded to a ``BITS``-bit
    encoder (``2 pi / 2**BITS`` rad per count), ``tau`` plus Gaussian noise of
    ``NOISE_SHARE`` of each joint's RMS torque; the log and that noise's sigma, N m."""
    sigma = NOISE_SHARE * np.sqrt(np.mean(tau**2, axis=0))
    step = 2 * np.pi / 2**BITS
    log = {"t": t, "q": np.round(q / step) * step}
    log["tau"] = tau + sigma * rng.standard_normal(tau.shape)
    return log, sigma


def write_log_new(path: Path, log: dict[str, np.ndarray]) -> Path:
    """The log as the documented CSV (``t, q[i]..., tau[i]...``), atomically, never over."""
    return write_new(path, lambda p: write_log(p, log))


def run(cmd: list[str], out: Path, name: str) -> tuple[int, float]:
    """Run ``cmd`` with stdout and stderr into ``out/name.log`` (atomically, new); the exit
    status and the wall time."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    start = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False, cwd=ROOT)
    seconds = time.perf_counter() - start
    text = f"$ {' '.join(cmd)}\n# exit {done.returncode}, {seconds:.1f} s\n"
    write_text(out / f"{name}.log", text + done.stdout + "\n--- stderr\n" + done.stderr)
    return done.returncode, seconds


def tune_command(cad_path: Path, out_dir: Path, model: Path | None) -> list[str]:
    """``python -m controlarm.tune --urdf CAD --controller pd_gc --uncertainty 0 ...``."""
    cmd = [sys.executable, "-m", "controlarm.tune", "--urdf", str(cad_path), *TUNE]
    if model is not None:
        cmd += ["--model", str(model)]
    return [*cmd, "--out", str(out_dir)]


def check_command(gains: Path, true_path: Path, model: Path | None, out: Path) -> list[str]:
    """The independent check of ``gains`` on the true arm, the feed-forward of the model
    tuned on (``model``; None: the record's URDF, the CAD values)."""
    cmd = [sys.executable, str(CHECKER), str(gains), "--plant-urdf", str(true_path)]
    cmd += ["--plant-coulomb", "urdf", "--method", "Radau", "--json", str(out)]
    return cmd + ([] if model is None else ["--feedforward-model", str(model)])


def link_rows(cad, true, model: dict[str, Any]) -> list[dict[str, Any]]:
    """Per link: mass true / identified / CAD / std; per joint: viscous and Coulomb."""
    tv, cv = true.theta_values(), cad.theta_values()
    arm, std = model["arm"], model["std"]
    rows = []
    for i, link in enumerate(cad.link_names):
        got, sd = arm["links"][link]["mass"], std["links"][link]["mass"]
        rows.append(_row(f"mass {link}", tv["m"][i], got, cv["m"][i], sd))
    for key, theta, name in (("friction", "b", "viscous"), ("coulomb", "coulomb", "Coulomb")):
        for i, joint in enumerate(cad.joint_names):
            cad_value = cv.get(theta, np.zeros(cad.n_links))[i]
            rows.append(_row(f"{name} {joint}", tv[theta][i], arm[key][i], cad_value, std[key][i]))
    return rows


def _row(name: str, true: float, got: float, cad: float, std: float) -> dict[str, Any]:
    true, got = float(true), float(got)
    return {
        "parameter": name,
        "true": true,
        "identified": got,
        "cad": float(cad),
        "std": float(std),
        "error_pct": 100 * (got - true) / true if true else float("nan"),
    }


def base_rows(cad, true, model: dict[str, Any]) -> list[dict[str, Any]]:
    """The rigid base parameters: true / identified / CAD / std, and the error in std."""
    base = base_parameters(rigid_part(cad))
    ident = model["identification"]
    names = list(ident["base_names"])[: base.rank]
    if names != list(base.names):
        raise RuntimeError(f"the model's base parameters {names} are not {list(base.names)}")
    want = base.base_values(parameter_vector(rigid_part(true)))
    cad_v = base.base_values(parameter_vector(rigid_part(cad)))
    got = np.asarray(ident["base_values"][: base.rank], float)
    std = np.asarray(ident["base_std"][: base.rank], float)
    rows = []
    for k, name in enumerate(names):
        row = _row(name, want[k], got[k], cad_v[k], std[k])
        row["z"] = float((got[k] - want[k]) / std[k]) if std[k] > 0 else float("nan")
        rows.append(row)
    return rows


def make_truth_and_log(out: Path, cad_path: Path) -> dict[str, Any]:
    """Steps 1 and 2: ``true_arm.urdf``, ``excitation.csv``, ``log.csv`` (each made only
    when absent); their facts."""
    facts: dict[str, Any] = {}
    true_path = out / "true_arm.urdf"
    if not true_path.exists():
        text, moved = true_arm_urdf(cad_path)
        write_text(true_path, text)
        facts["moved"] = moved
    log_path = out / "log.csv"
    if not log_path.exists():
        cad, true = urdf_arm(cad_path), urdf_arm(true_path, coulomb="urdf")
        start = time.perf_counter()
        exc = excitation(cad, period=10.0, harmonics=5)
        facts["excitation"] = {
            "seconds": time.perf_counter() - start,
            "condition": exc.condition,
            "start_condition": exc.start_condition,
            "iterations": exc.iterations,
            "success": exc.success,
        }
        exc.write_csv(out / "excitation.csv", rate=RATE)  # atomic, never over
        log, facts["log"] = tracking_log(true, cad, exc, np.random.default_rng(SEED))
        write_log_new(log_path, log)
    return facts


def identify_step(out: Path, cad_path: Path) -> dict[str, Any]:
    """Step 3: ``python -m controlarm.identify log.csv --urdf CAD --out model.toml``."""
    model = out / "model.toml"
    if model.exists():  # an earlier run's: its time from its log's second line
        lines = (out / "identify.log").read_text().splitlines()
        return {"identify_s": float(lines[1].split(",")[1].split()[0])}
    cmd = [sys.executable, "-m", "controlarm.identify", str(out / "log.csv")]
    cmd += ["--urdf", str(cad_path), "--out", str(model), "--format", "json"]
    status, seconds = run(cmd, out, "identify")
    if status not in (0, 1) or not model.exists():
        raise RuntimeError(f"identification failed (exit {status}): see {out / 'identify.log'}")
    return {"identify_s": seconds, "identify_exit": status, "command": " ".join(cmd)}


def tune_step(out: Path, cad_path: Path, given: dict[str, Path | None]) -> dict[str, Path]:
    """Step 4: the two tunings (``given``: earlier runs' directories to use instead)."""
    dirs = {}
    for key, model in (("identified", out / "model.toml"), ("cad", None)):
        target = given.get(key) or out / f"tune_{key}"
        if not (target / "gains.toml").exists():
            if target.exists():
                raise RuntimeError(f"{target} exists without gains.toml: remove it or wait")
            status, _ = run(tune_command(cad_path, target, model), out, f"tune_{key}")
            if not (target / "gains.toml").exists():
                raise RuntimeError(f"tuning {key} wrote no gains (exit {status})")
        dirs[key] = target
    return dirs


def check_step(out: Path, dirs: dict[str, Path]) -> dict[str, Any]:
    """Step 5: each gain set on the true arm, by the independent checker."""
    outcome = {}
    for key, gains in dirs.items():
        result = out / f"check_{key}_{gains.name}.json"  # per gain directory
        if not result.exists():
            model = out / "model.toml" if key == "identified" else None
            with tempfile.TemporaryDirectory() as tmp:  # the checker writes; we link it
                status, _ = run(
                    check_command(gains, out / "true_arm.urdf", model, Path(tmp) / "c.json"),
                    out,
                    f"check_{key}_{gains.name}",
                )
                if status == 2:
                    raise RuntimeError(f"the check of {key} could not run: see check_{key}.log")
                write_text(result, (Path(tmp) / "c.json").read_text())
        outcome[key] = json.loads(result.read_text())
    return outcome


def verdict_lines(outcome: dict[str, Any]) -> list[str]:
    """PASS/FAIL per gain set and the failed requirements, per joint."""
    lines = []
    for key, results in outcome.items():
        for res in results:
            for sc in res["scenarios"]:
                verdict = "PASS" if sc["holds"] else "FAIL"
                lines.append(f"{key} gains [{res['controller']}] on the true arm: {verdict}")
                for joint, fails in sc["fails"].items():
                    lines += [f"  {joint}: {why}" for why in fails]
    return lines


def table_lines(rows: list[dict[str, Any]], title: str) -> list[str]:
    """A plain-text table of ``rows`` (parameter, true, identified, CAD, std, error)."""
    width = max(len(r["parameter"]) for r in rows)
    head = f"{'parameter':<{width}}{'true':>11}{'identified':>12}{'CAD':>11}{'std':>10}"
    lines = [f"== {title}", head + f"{'err %':>9}" + ("  z" if "z" in rows[0] else "")]
    for r in rows:
        line = (
            f"{r['parameter']:<{width}}{r['true']:>11.5g}{r['identified']:>12.5g}"
            f"{r['cad']:>11.5g}{r['std']:>10.2e}{r['error_pct']:>9.2f}"
        )
        lines.append(line + (f"  {r['z']:+.2f}" if "z" in r else ""))
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="the directory to write (files kept)")
    parser.add_argument("--cad-gains", type=Path, help="an earlier CAD tuning's --out")
    parser.add_argument("--model-gains", type=Path, help="an earlier --model tuning's --out")
    parser.add_argument("--skip-tune", action="store_true", help="stop after identifying")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)  # a file present is kept and read, never rewritten
    cad_path = Path(sample_urdf("arm6"))
    facts: dict[str, Any] = {"urdf": str(cad_path)}
    facts |= make_truth_and_log(out, cad_path)
    facts |= identify_step(out, cad_path)
    model = read_model(out / "model.toml")
    ident = model["identification"]
    print(f"identification: {facts['identify_s']:.1f} s wall (the command line, imports included)")
    print("torque residual RMS / noise level per joint: " + " ".join(
        f"{r / s:.3f}" for r, s in zip(ident["rms"], ident["noise"], strict=True)))  # fmt: skip
    cad, true = urdf_arm(cad_path), urdf_arm(out / "true_arm.urdf", coulomb="urdf")
    links, bases = link_rows(cad, true, model), base_rows(cad, true, model)
    print("\n".join(table_lines(links, "masses and friction") + table_lines(bases, "base")))
    facts |= {"links": links, "base": bases, "identification": model["identification"]}
    status = 0
    if not args.skip_tune:
        given = {"identified": args.model_gains, "cad": args.cad_gains}
        dirs = tune_step(out, cad_path, given)
        outcome = check_step(out, dirs)
        print("\n".join(verdict_lines(outcome)))
        holds = {k: all(r["holds"] for r in v) for k, v in outcome.items()}
        facts |= {"gains": {k: str(v) for k, v in dirs.items()}, "holds": holds}
        status = 0 if holds["identified"] and not holds["cad"] else 1
    facts["load_average"] = os.getloadavg()
    name = "figures.json"
    if (out / name).exists():  # an earlier run's: kept
        name = f"figures_{time.time():.0f}.json"
    write_text(out / name, json.dumps(facts, indent=1, default=_plain))
    return status


def _plain(value: Any) -> Any:
    """JSON for numpy values."""
    return value.tolist() if isinstance(value, np.ndarray | np.generic) else str(value)


if __name__ == "__main__":
    sys.exit(main())
