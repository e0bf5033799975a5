"""Closed loop with the paper's PID gains (Table 3): unit steps, step metrics, a plot
==================================================================================

The 3-link arm (Table 2, the derived model) under the decentralised PID of
eq. 19 with the gains of Table 3, unit steps on all links at t = 0, 5 s. The
step metrics of every link are printed (MATLAB ``stepinfo`` conventions), and
the joint angles are plotted with a requirement envelope (5 % overshoot, 90 %
by 1 s, settled within 2 % by 3 s) drawn over them: Table 3's gains, found by
trial and error on the printed model, do not meet it on the correct one.

Run: ``python examples/pid_step.py [OUT.png]`` (default ``pid_step.png``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import controlarm
from controlarm.metrics import StepEnvelope
from controlarm.plotting import plot_responses
from controlarm.report import to_text

REQUIREMENTS = StepEnvelope(overshoot=5.0, rise_time=1.0, settling_time=3.0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    parser.add_argument("out", nargs="?", default="pid_step.png", help="PNG file to write")
    args = parser.parse_args(argv)
    out = Path(args.out)

    arm = controlarm.planar_arm()
    pid = controlarm.pid(**controlarm.PAPER_GAINS["pid"])
    loop = controlarm.closed_loop(arm, pid)
    timepts = np.linspace(0.0, 5.0, 5001)
    resp = controlarm.simulate(loop, timepts, 1.0)  # q_ref[i] = 1 rad for t >= 0

    metrics = controlarm.step_metrics(resp)
    print("PID with the gains of Table 3, unit steps on all links, 5 s")
    print(to_text(metrics))

    fig = plot_responses({"PID (Table 3)": resp}, envelopes=REQUIREMENTS)
    fig.suptitle("PID, Table 3 gains: unit steps and a requirement envelope")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    # not SystemExit(0): the docs' gallery runs this block in the build's process
    if status := main():
        raise SystemExit(status)
