"""Run every example and write its figure into ``docs/_static/figures/``.

Run this before building the documentation::

    python docs/make_figures.py
    python -m sphinx -W -b html docs docs/_build/html

Each ``examples/NAME.py`` has ``main(argv)`` taking the output path; its
figure becomes ``docs/_static/figures/NAME.png``, which the guide pages show
beside their text; so do the figures that functions here compute
(``OWN_FIGURES``: those of "The arm as it really is"). (The gallery runs
the examples once more during the build, sphinx-gallery's way; these copies
are the ones the guide pages embed.) A figure that was not made is
replaced by a note on its page (see ``docs/conf.py``), so the build passes
either way.

Usage: ``python docs/make_figures.py [--out DIR] [NAME ...]`` (default: every
example).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
FIGURES = ROOT / "docs" / "_static" / "figures"


def examples() -> dict[str, Path]:
    """Example scripts by name (``examples/*.py`` that define ``main``)."""
    return {p.stem: p for p in sorted(EXAMPLES.glob("*.py")) if not p.name.startswith("_")}


def run_example(path: Path, out: Path) -> int:
    """Import ``path`` as a module and call its ``main([out])``."""
    spec = importlib.util.spec_from_file_location(f"_example_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return int(module.main([str(out)]))


# -- "The arm as it really is" (docs/arm_real.rst): figures computed here, a few seconds each


def _paper_arm(**changes):
    """The paper's arm (Table 2) with some fields changed."""
    from dataclasses import replace

    import controlarm

    return controlarm.planar_arm(replace(controlarm.ArmParams.paper(), **changes))


ELBOW_STICTION = {"coulomb": (0.0, 1.0, 0.0), "static": (0.0, 2.0, 0.0), "stribeck_velocity": 0.01}
"""The worked example's friction, the elbow (joint 2) sticking: as in the limit-cycle test."""
HUNTING_PID = {"kp": (90.0, 100.0, 75.0), "ki": (300.0, 600.0, 300.0), "kd": (90.0, 15.0, 15.0)}


def arm_real_friction(out: Path) -> int:
    """The issue's pendulum released level: exact stick-slip against the smooth form."""
    import matplotlib.pyplot as plt
    import numpy as np

    import controlarm

    arm = controlarm.planar_arm(
        controlarm.ArmParams(
            masses=[1], lengths=[0.5], inertias=[0.05], coulomb=[0.8], static=[1.0]
        )
    )
    t = np.linspace(0.0, 6.0, 1201)
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(7.5, 3.2), layout="constrained")
    runs = {}
    for form in ("exact", "smooth"):
        resp = controlarm.simulate(arm, t, 0.0, initial_state=[0.0, 0.0], friction=form)
        runs[form] = resp.outputs[0]
        print(f"   {form}: q(6 s) = {resp.outputs[0, -1]:.5f} rad, qd = {resp.outputs[1, -1]:.2e}")
    rest = runs["exact"][-1]
    late = t >= 3.4
    for (form, q), style in zip(runs.items(), ("-", "--"), strict=True):
        ax.plot(t, q, style, label=f'friction="{form}"')
        zoom.plot(t[late], 1e3 * (q[late] - rest), style)
    ax.set(xlabel="time (s)", ylabel="q (rad)", title="Released level, from rest")
    zoom.set(xlabel="time (s)", ylabel="q - exact rest point (mrad)", title="After 3.4 s")
    ax.legend()
    fig.suptitle("Pendulum with F_c = 0.8 N m, F_s = 1 N m")
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return 0


def arm_real_hunting(out: Path) -> int:
    """The paper's arm with a sticking elbow: the paper's PID, and with integral action."""
    import matplotlib.pyplot as plt
    import numpy as np

    import controlarm

    arm = _paper_arm(**ELBOW_STICTION)
    t = np.linspace(0.0, 30.0, 3001)
    cases = (
        ("Table 3 PID (ki = 1)", dict(controlarm.PAPER_GAINS["pid"])),
        ("ki = (300, 600, 300)", HUNTING_PID),
    )
    fig, ax = plt.subplots(figsize=(7.0, 3.4), layout="constrained")
    for label, gains in cases:
        loop = controlarm.closed_loop(arm, controlarm.pid(**gains))
        resp = controlarm.simulate(loop, t, 1.0)
        cycle = controlarm.analysis.limit_cycle(resp)
        ax.plot(t, 1e3 * (resp.outputs[1] - 1.0), label=label)
        print(f"   {label}: {cycle.message}")
    ax.set(xlabel="time (s)", ylabel="link 2: q - 1 (mrad)", ylim=(-30, 100))
    ax.set_title("Paper arm, elbow F_c = 1, F_s = 2 N m, v_s = 0.01 rad/s: unit steps")
    ax.legend(loc="upper right")
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return 0


def arm_real_stop(out: Path) -> int:
    """A stop at 1.1 rad on the elbow: the PID's step hits it, a quintic move does not."""
    import matplotlib.pyplot as plt
    import numpy as np

    import controlarm

    arm = _paper_arm(q_max=(np.inf, 1.1, np.inf))
    loop = controlarm.closed_loop(arm, controlarm.pid(**controlarm.PAPER_GAINS["pid"]))
    t = np.linspace(0.0, 4.0, 2001)
    move = controlarm.quintic(0.0, 1.0, tf=1.5, n=3)(t)
    fig, ax = plt.subplots(figsize=(7.0, 3.2), layout="constrained")
    for label, ref, limits in (
        ("step, through the stop (ignore)", 1.0, "ignore"),
        ("step, joint_limits='stop'", 1.0, "stop"),
        ("quintic over 1.5 s, 'stop'", move, "stop"),
    ):
        resp = controlarm.simulate(loop, t, ref, joint_limits=limits)
        worst = controlarm.limit_violations(arm, resp).position[1]
        ax.plot(t, resp.outputs[1], label=label)
        print(f"   {label}: peak {resp.outputs[1].max():.4f} rad, beyond the limit {worst:.4f}")
    ax.axhline(1.1, color="k", lw=0.8, ls=":")
    ax.set(xlabel="time (s)", ylabel="q[1] (rad)", title="Elbow limit q_max = 1.1 rad")
    ax.legend(loc="lower right")
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return 0


def arm_real_chatter(out: Path) -> int:
    """Torque chatter of the sampled PID (1 kHz) from a 12-bit encoder's quantised
    positions, the velocity estimated by a filtered difference at 500 Hz and at 50 Hz."""
    import matplotlib.pyplot as plt
    import numpy as np

    import controlarm

    arm = _paper_arm()
    t = np.linspace(0.0, 2.0, 2001)
    fig, ax = plt.subplots(figsize=(7.0, 3.2), layout="constrained")
    for cutoff in (500.0, 50.0):
        law = controlarm.discretize(
            controlarm.pid(**controlarm.PAPER_GAINS["pid"]), 0.001,
            quantization=2 * np.pi / 4096, velocity_cutoff=cutoff,
        )  # fmt: skip
        resp = controlarm.simulate(controlarm.closed_loop(arm, law), t, 1.0)
        tau = resp.outputs[6]
        late = t > 1.0
        ax.plot(t, tau, lw=0.7, label=f"velocity filter {cutoff:g} Hz")
        print(f"   {cutoff:g} Hz: joint 1 torque std from 1 s to 2 s {tau[late].std():.2f} N m")
    ax.set(xlabel="time (s)", ylabel="tau[0] (N m)", xlim=(1.0, 2.0))
    ax.set_title("Paper PID at 1 kHz, 12-bit encoder: joint 1 torque")
    ax.legend(loc="upper right")
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return 0


OWN_FIGURES = {
    "arm_real_chatter": arm_real_chatter,
    "arm_real_friction": arm_real_friction,
    "arm_real_hunting": arm_real_hunting,
    "arm_real_stop": arm_real_stop,
}
"""Figures computed here rather than by an example: name -> function(out) -> exit code."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Write the figures of the examples for the docs.")
    parser.add_argument("names", nargs="*", help="examples to run (default: all)")
    parser.add_argument("--out", type=Path, default=FIGURES, help=f"directory (default {FIGURES})")
    args = parser.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    known: dict = {**examples(), **OWN_FIGURES}
    unknown = [n for n in args.names if n not in known]
    if unknown:
        print(f"unknown example(s) {', '.join(unknown)}; have {', '.join(known)}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    failed = []
    for name in args.names or list(known):
        out = args.out / f"{name}.png"
        t0 = time.perf_counter()
        print(f"== {name} -> {out}", flush=True)
        try:
            job = known[name]
            code = run_example(job, out) if isinstance(job, Path) else job(out)
        except Exception as exc:  # report every example, then fail
            print(f"!! {name} failed: {type(exc).__name__}: {exc}", file=sys.stderr)
            code = 1
        if code != 0 or not out.is_file():
            failed.append(name)
        print(f"   {time.perf_counter() - t0:.1f} s", flush=True)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
