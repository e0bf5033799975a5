"""The PID loop wired by hand with ``control.interconnect``, as a Simulink diagram
===============================================================================

Two python-control blocks, the arm and the PID, joined twice: once with
explicit named connections (every wire written out, as in a Simulink
diagram) and once by signal name (python-control connects equal names). Both
are checked equal to :func:`controlarm.closed_loop`, simulated with
:func:`controlarm.simulate` (one compiled CasADi call) and, for the explicit
diagram, with python-control's own ``control.input_output_response``::

                  +-------+  tau[i]  +-------+
    q_ref[i] ---->|  pid  |--------->|  arm  |----+----> q[i], qd[i]
                  +-------+          +-------+    |
                      ^          q[i], qd[i]      |
                      +---------------------------+

Run: ``python examples/compose_by_hand.py [OUT.png]`` (default
``compose_by_hand.png``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import control as ct
import numpy as np

import controlarm
from controlarm.plotting import plot_responses

N = 3  # links


def explicit_diagram(
    arm: ct.InputOutputSystem, pid: ct.InputOutputSystem
) -> ct.InterconnectedSystem:
    """Every wire written out: ``[destination, source]`` pairs, as python-control wants."""
    connections = (
        [[f"arm.tau[{i}]", f"pid.tau[{i}]"] for i in range(N)]  # controller drives the arm
        + [[f"pid.q[{i}]", f"arm.q[{i}]"] for i in range(N)]  # angle fed back
        + [[f"pid.qd[{i}]", f"arm.qd[{i}]"] for i in range(N)]  # rate fed back
    )
    return ct.interconnect(
        [arm, pid],
        connections=connections,
        inplist=[f"pid.q_ref[{i}]" for i in range(N)],
        inputs=[f"q_ref[{i}]" for i in range(N)],
        outlist=[f"arm.q[{i}]" for i in range(N)]
        + [f"arm.qd[{i}]" for i in range(N)]
        + [f"pid.tau[{i}]" for i in range(N)],
        outputs=[f"q[{i}]" for i in range(N)]
        + [f"qd[{i}]" for i in range(N)]
        + [f"tau[{i}]" for i in range(N)],
        name="by_hand",
    )


def by_name_diagram(
    arm: ct.InputOutputSystem, pid: ct.InputOutputSystem
) -> ct.InterconnectedSystem:
    """No connection list: python-control wires every input to the output of the same name."""
    return ct.interconnect(
        [arm, pid],
        inputs=[f"q_ref[{i}]" for i in range(N)],
        outputs=list(arm.output_labels) + list(pid.output_labels),
        name="by_name",
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    parser.add_argument("out", nargs="?", default="compose_by_hand.png", help="PNG file to write")
    args = parser.parse_args(argv)
    out = Path(args.out)

    arm = controlarm.planar_arm()  # name "arm"
    pid = controlarm.pid(**controlarm.PAPER_GAINS["pid"])  # name "pid"
    reference = controlarm.closed_loop(arm, pid)
    diagrams = {"explicit": explicit_diagram(arm, pid), "by name": by_name_diagram(arm, pid)}

    timepts = np.linspace(0.0, 5.0, 5001)
    expected = controlarm.simulate(reference, timepts, 1.0)
    for label, sys in diagrams.items():
        if list(sys.input_labels) != list(reference.input_labels) or list(
            sys.output_labels
        ) != list(reference.output_labels):
            raise AssertionError(f"{label}: signals differ from closed_loop")
        got = controlarm.simulate(sys, timepts, 1.0)
        np.testing.assert_allclose(got.outputs, expected.outputs, rtol=0, atol=1e-12)
        print(f"{label:>8} diagram: same signals and same response as controlarm.closed_loop")

    # the same diagram through python-control's own simulator (Python callbacks, RK45)
    by_ct = ct.input_output_response(
        diagrams["explicit"], timepts, 1.0, solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-10}
    )
    err = float(np.max(np.abs(by_ct.outputs[: 2 * N] - expected.outputs[: 2 * N])))
    if err > 1e-4:
        raise AssertionError(f"input_output_response differs from simulate by {err:.3g}")
    print(f"input_output_response of the explicit diagram: max |q, qd difference| = {err:.1e}")

    fig = plot_responses(
        {
            "closed_loop + simulate": expected,
            "by hand + simulate": controlarm.simulate(diagrams["explicit"], timepts, 1.0),
            "by hand + input_output_response": by_ct,
        }
    )
    for ax in fig.axes:
        for line, style in zip(ax.get_lines()[:3], ("-", "--", ":"), strict=True):
            line.set_linestyle(style)
        ax.legend(loc="lower right", fontsize="small")
    fig.suptitle("One PID loop: closed_loop, wired by hand, python-control's simulator")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    # not SystemExit(0): the docs' gallery runs this block in the build's process
    if status := main():
        raise SystemExit(status)
