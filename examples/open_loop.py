"""Open-loop response of the paper's arm (its Figure 3)
====================================================

The arm is released at rest from q = 0 (all links horizontal) with zero joint
torque and falls under gravity as a frictionless pendulum chain. Writes
``open_loop.png`` (or the path given as the first argument) and prints the
final angles.

Run: ``python examples/open_loop.py [OUT.png]``
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import controlarm


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0] if argv else "open_loop.png")
    resp = controlarm.open_loop_response(duration=5.0)
    arm = controlarm.planar_arm()
    n = arm.n_links
    X = resp.states
    E = arm.energy(X[:n].T, X[n:].T)
    print("Open-loop response of the 3-link arm (Table 2), released at rest from q = 0")
    for i in range(n):
        q = resp.outputs[i]
        print(
            f"  Link {i + 1}: q(5 s) = {q[-1]:+8.3f} rad, range [{q.min():+.3f}, {q.max():+.3f}]"
        )
    drift = np.max(np.abs(E - E[0]))
    print(f"  energy drift over 5 s: {drift:.2e} J (frictionless: should be ~0)")
    fig = controlarm.plot_open_loop(resp)
    tmp = out.with_name(out.name + ".tmp.png")
    fig.savefig(tmp, dpi=120)
    tmp.replace(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    # not SystemExit(0): the docs' gallery runs this block in the build's process
    if status := main():
        raise SystemExit(status)
