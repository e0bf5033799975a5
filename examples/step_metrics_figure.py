"""Step metrics drawn on a response: rise, peak and settling marked per link
=========================================================================

The 3-link arm under the paper's PD gains (Table 3) with gravity
compensation (``tau = PD + g(q)``), unit steps at t = 0: a response that
overshoots and then settles, so every mark has something to show. The
metrics follow MATLAB ``stepinfo`` (rise 10-90 %, settling band 2 % of the
step) and are drawn with :func:`controlarm.plotting.plot_step_metrics`.

Run: ``python examples/step_metrics_figure.py [OUT.png]`` (default
``step_metrics_figure.png``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import controlarm
from controlarm.plotting import plot_step_metrics


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    parser.add_argument(
        "out", nargs="?", default="step_metrics_figure.png", help="PNG file to write"
    )
    args = parser.parse_args(argv)
    out = Path(args.out)

    arm = controlarm.planar_arm()
    ctrl = controlarm.gravity_compensation(arm, controlarm.pd(**controlarm.PAPER_GAINS["pd"]))
    loop = controlarm.closed_loop(arm, ctrl)
    resp = controlarm.simulate(loop, np.linspace(0.0, 4.0, 4001), 1.0)
    metrics = controlarm.step_metrics(resp)
    for link in metrics:
        print(
            f"{link.label}: rise {link.rise_time:.3f} s (from {link.rise_start_time:.3f} s), "
            f"peak {link.peak:.3f} rad at {link.peak_time:.3f} s "
            f"(overshoot {link.overshoot:.1f} %), settled at {link.settling_time:.3f} s"
        )

    fig = plot_step_metrics(resp, metrics=metrics)
    fig.suptitle("PD (Table 3) + gravity compensation: step metrics")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    # not SystemExit(0): the docs' gallery runs this block in the build's process
    if status := main():
        raise SystemExit(status)
