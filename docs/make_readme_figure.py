"""The figure at the top of README.md and the docs' index: the paper's PID against a tuned one.

The paper's controller as it ran it (PID with the gains of Table 3, no
torque limit) against the one controlarm's tuner designs from stated
requirements: a PD with gravity feed-forward, tuned for at most 2 %
overshoot and undershoot, settling into the 2 % band by 1.5 s and at most
100 N m per joint. Both run on the correctly derived arm,
unit steps of all three joints from rest at q = 0, simulated exactly; the
three joint angles are plotted side by side.

Run it when the tuner changes, then commit the image::

    python docs/make_readme_figure.py [--out docs/_static/readme/tuned_step.png]

It takes about a minute on 2 cores (the tuning; the compiled NLP is cached
in ``~/.cache/controlarm``). The documentation build only reads the
committed PNG.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "_static" / "readme" / "tuned_step.png"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUT, help=f"PNG to write (default {OUT})")
    args = parser.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib.pyplot as plt

    import controlarm
    from controlarm.tune import Requirements, TuningProblem

    problem = TuningProblem(
        controller="pd",
        gravity_compensation=True,
        requirements=Requirements(overshoot=2.0, undershoot=2.0, settling_time=1.5, tau_max=100.0),
        uncertainty=None,  # the figure's PD is tuned on the model, as its caption says
    )
    result = controlarm.tune(problem, bound=False, progress=lambda line: print(line, flush=True))
    print(result.message)
    if not result.success:
        return 1
    req = problem.requirements
    arm = controlarm.planar_arm()
    timepts = np.linspace(0.0, 5.0, 5001)  # the span of the paper's figures
    controllers = {
        "the paper: PID with the gains of Table 3": (
            controlarm.pid(**controlarm.PAPER_GAINS["pid"]),
            "0.45",
        ),
        "controlarm: PD + g(q), tuned from the requirements": (
            problem.controller_for(result.gains),
            "tab:blue",
        ),
    }
    runs = {label: (None, colour, "-") for label, (_, colour) in controllers.items()}
    responses = {
        label: controlarm.simulate(controlarm.closed_loop(arm, ctrl), timepts, 1.0)
        for label, (ctrl, _) in controllers.items()
    }
    metrics = {label: controlarm.step_metrics(resp) for label, resp in responses.items()}
    print("tuned gains:", {k: [round(v, 2) for v in vals] for k, vals in result.gains.items()})

    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.6), sharey=True, facecolor="white")
    for i, ax in enumerate(axes):
        ax.axhspan(1 - req.settling_band, 1 + req.settling_band, color="tab:green", alpha=0.15)
        ax.axhline(1.0, color="k", lw=0.8, ls=":")
        notes = []
        for label, (_, colour, style) in runs.items():
            ax.plot(
                timepts, responses[label].outputs[i], color=colour, ls=style, lw=1.8, label=label
            )
            link = metrics[label][f"Link {i + 1}"]
            settle = (
                f"settles at {link.settling_time:.2f} s"
                if np.isfinite(link.settling_time)
                else "does not settle"
            )
            notes.append((f"{link.overshoot:.1f} % overshoot, {settle}", colour))
        for k, (text, colour) in enumerate(notes):
            ax.text(0.97, 0.06 + 0.1 * (len(notes) - 1 - k), text, color=colour, fontsize=8.5,
                    ha="right", va="bottom", transform=ax.transAxes)  # fmt: skip
        ax.set_title(f"Link {i + 1}", fontsize=10)
        ax.set_xlabel("time (s)")
        ax.grid(color="0.9")
    axes[0].set_ylabel("joint angle (rad)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=9, frameon=False)
    fig.suptitle(
        "Unit steps on the correctly derived arm: the paper's PID (Table 3 gains) against a PD "
        "with gravity feed-forward\ntuned by controlarm for at most "
        f"{req.overshoot:g} % overshoot and undershoot, settled (2 % band) by "
        f"{req.settling_time:g} s, at most {req.tau_max:g} N m per joint",
        fontsize=9.5,
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp.png")
    fig.savefig(tmp, dpi=110, metadata={"Software": None})
    tmp.replace(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
