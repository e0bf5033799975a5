"""The open-loop response of the paper's Figure 3, for any arm model."""

from __future__ import annotations

from typing import TYPE_CHECKING

import control as ct
import numpy as np

from .._typing import ArmLike, PerLink
from ..arm import ArmParams, as_arm
from ..simulation import simulate

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["open_loop_response", "plot_open_loop"]


def open_loop_response(
    arm: ArmLike | None = None,
    *,
    duration: float = 5.0,
    dt: float = 0.001,
    initial_angles: PerLink = 0.0,
) -> ct.TimeResponseData:
    """Release the arm at rest with zero torque and let it fall (Figure 3).

    The arm moves under gravity alone, with its own joint damping (none for
    the planar arm unless its :class:`~controlarm.ArmParams` has friction):
    without damping its energy :meth:`~controlarm.UrdfArm.energy` stays
    constant, which is how the tests check it. Joint limits are not
    modelled: a URDF arm falls through them as through no stop.

    Parameters
    ----------
    arm : PlanarArm, UrdfArm or ArmParams, optional
        The arm (a system from :func:`controlarm.planar_arm` or
        :func:`controlarm.urdf_arm`, simulated as it is, with the parameters
        it was built with, or a planar arm's parameters); default Table 2.
    duration : float
        Simulated time, s.
    dt : float
        Output grid spacing, s.
    initial_angles : float or array_like
        Joint positions at release, rad (m for a prismatic joint); default 0:
        the planar arm horizontal, a URDF arm at its zero pose.

    Returns
    -------
    control.TimeResponseData
        From :func:`controlarm.simulate`; outputs ``q[i]`` then ``qd[i]``.

    Examples
    --------
    >>> from controlarm import open_loop_response
    >>> resp = open_loop_response(duration=1.0, dt=0.01)
    >>> resp.outputs.shape
    (6, 101)
    >>> import controlarm
    >>> arm6 = controlarm.urdf_arm(controlarm.arm.sample_urdf("arm6"))
    >>> resp = open_loop_response(arm6, duration=0.5, dt=0.01)
    >>> resp.output_labels[:2], resp.outputs.shape
    (['q[0]', 'q[1]'], (12, 51))
    """
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive, got {duration}")
    if not (np.isfinite(dt) and 0 < dt <= duration):
        raise ValueError(f"dt must be in (0, duration], got {dt}")
    arm = as_arm(ArmParams.paper() if arm is None else arm)
    n = arm.n_links
    try:
        q0 = np.broadcast_to(np.asarray(initial_angles, dtype=float), (n,))
    except ValueError:
        raise ValueError(
            f"initial_angles must be a number or {n} numbers (one per joint), "
            f"got {np.shape(initial_angles)}"
        ) from None
    if not np.all(np.isfinite(q0)):
        raise ValueError(f"initial_angles must be finite, got {q0.tolist()}")
    timepts = np.linspace(0.0, duration, round(duration / dt) + 1)
    return simulate(arm, timepts, 0.0, np.concatenate([q0, np.zeros(n)]))


def plot_open_loop(response: ct.TimeResponseData) -> Figure:
    """Plot the joint angles of an open-loop response, one line per link.

    Parameters
    ----------
    response : control.TimeResponseData
        From :func:`open_loop_response` (outputs ``q[i]`` then ``qd[i]``).

    Returns
    -------
    matplotlib.figure.Figure
        Never shown; save it with ``fig.savefig``.
    """
    # lazy: only plotting needs matplotlib, so controlarm's import does not add it
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    labels = list(response.output_labels)
    for i, label in enumerate(lab for lab in labels if lab.startswith("q[")):
        ax.plot(response.time, response.outputs[labels.index(label)], label=f"Link {i + 1}")
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("Joint angle (rad)")
    ax.set_title("Open-loop response: arm released at rest, zero torque")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig
