r"""Tracking a trajectory: :class:`TrackingError`, the joint error along a scenario's
trajectory (:attr:`Scenario.reference <controlarm.tune.Scenario.reference>`, e.g.
:func:`controlarm.waypoints`).

**NLP rows.** On the constraint grid ``t_k`` of a scenario that follows a trajectory
``q_ref``, per joint: ``((q(t_k) - q_ref(t_k)) / (keep e_max))^2 - 1 <= 0`` (the
squares keep the rows smooth; ``keep = 1 - m`` tightens them by the NLP's margin), and
with ``rms``: ``mean_k (q - q_ref)^2 / (keep e_rms)^2 - 1 <= 0`` over the grid points up
to the trajectory's end (its last waypoint).

**Exact check.** On the verification's response (the exact loop fed the same
trajectory, simulated until at rest): ``max_t |q - q_ref|`` over the whole run and the
RMS of ``q - q_ref`` over the samples up to the trajectory's end. A scenario without a
trajectory (a step) has no rows and no check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from ..controllers import Reference
from ..controllers._waypoints import KINDS as _WAYPOINT_KINDS
from ._requirement import (
    CheckData,
    NLPSignals,
    PerJoint,
    Requirement,
    Row,
    joint_values,
    per_joint,
)

__all__ = ["TrackingError", "reference_span"]


def reference_span(reference: Any) -> tuple[np.ndarray, np.ndarray, float]:
    """``(start, end, t_end)`` of a trajectory: the joint angles where it starts (at
    t = 0) and where it comes to rest, and when it gets there, s.

    Parameters
    ----------
    reference : Reference
        Made by :func:`~controlarm.waypoints`, :func:`~controlarm.quintic` or
        :func:`~controlarm.step` (a ramp has no end), starting at t >= 0.

    Returns
    -------
    start, end : ndarray (n,)
    t_end : float

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.tune._tracking import reference_span
    >>> ref = controlarm.waypoints([[0.0], [1.0], [0.5]], times=[0.0, 1.0, 2.0])
    >>> [v.tolist() if hasattr(v, "tolist") else v for v in reference_span(ref)]
    [[0.0], [0.5], 2.0]
    """
    if not isinstance(reference, Reference):
        raise ValueError(
            "reference must be a controlarm Reference (e.g. controlarm.waypoints(...)), "
            f"got {type(reference).__name__}"
        )
    v = {k: np.array(x, float) for k, x in reference.values}
    n = reference.n
    if reference.kind in _WAYPOINT_KINDS.values():
        q = v["waypoints"].reshape(v["times"].size, n)
        start, end, t0, t_end = q[0], q[-1], float(v["times"][0]), float(v["times"][-1])
    elif reference.kind == "quintic":
        start, end, t0, t_end = v["q0"], v["qf"], float(v["t0"][0]), float(v["tf"][0])
    elif reference.kind == "step":
        start, end = v["initial"], v["initial"] + v["amplitude"]
        t0 = t_end = float(np.max(v["step_time"]))
    else:
        raise ValueError(
            f"reference of kind {reference.kind!r} has no end to come to rest at; give "
            "waypoints, a quintic move or a step"
        )
    if t0 < 0:
        raise ValueError(f"reference must start at t >= 0, got a start at {t0:g} s")
    return start, end, t_end


@dataclass(frozen=True, init=False)
class TrackingError(Requirement):
    """The joint error ``|q - q_ref|`` along a scenario's trajectory, rad.

    Only scenarios that follow a trajectory (``Scenario(reference=...)``) have its rows
    and its check (see :mod:`controlarm.tune._tracking`).

    Parameters
    ----------
    max_error : float or tuple of float
        Largest ``|q - q_ref|`` over the whole run, rad, one for every joint or one
        per joint.
    rms : float, tuple of float or None
        Largest RMS of ``q - q_ref`` from t = 0 to the trajectory's end, rad (None:
        no bound).

    Examples
    --------
    >>> from controlarm.tune import TrackingError
    >>> req = TrackingError(0.002, rms=(0.001, 0.002))
    >>> req.label, req.limit, req.rms
    ('tracking error (rad)', 0.002, (0.001, 0.002))
    """

    limit: PerJoint
    rms: PerJoint | None
    name: ClassVar[str] = "tracking error"
    unit: ClassVar[str] = "rad"
    positive: ClassVar[bool] = True

    def __init__(self, max_error: PerJoint, rms: PerJoint | None = None) -> None:
        object.__setattr__(self, "limit", max_error)
        object.__setattr__(self, "rms", per_joint("tracking_rms", rms, positive=True))
        self.__post_init__()

    @property
    def max_error(self) -> PerJoint:
        """The largest ``|q - q_ref|`` allowed, rad."""
        return self.limit

    @property
    def rms_label(self) -> str:
        """The RMS check's label."""
        return f"RMS {self.label}"

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        if s.trajectory is None:
            return []
        ref, t_end = _on(s.trajectory, s.grid)
        if s.grid[-1] < t_end - 1e-9:
            raise ValueError(
                f"requirements.tracking_error: the tuning window's constraint grid ends at "
                f"{s.grid[-1]:g} s, before the trajectory does ({t_end:g} s); lengthen "
                "solver.duration"
            )
        e = s.angles[i, :] - ref[i : i + 1, :]
        rows = [Row(((e / (s.keep * limit)) ** 2).T - 1, self.name)]
        if self.rms is not None:
            rms = float(joint_values("tracking_rms", self.rms, ref.shape[0])[i])
            moving = np.flatnonzero(s.grid <= t_end + 1e-9)
            mean = ca.sum2(e[:, moving] ** 2) / moving.size
            rows.append(Row(mean / (s.keep * rms) ** 2 - 1, "RMS " + self.name))
        return rows

    def labelled_checks(self, data: CheckData, n: int) -> list[tuple[str, int, float, float]]:
        if data.trajectory is None:
            return []
        out = super().labelled_checks(data, n)
        if self.rms is not None:
            lims = joint_values("tracking_rms", self.rms, n)
            errors, moving = _errors(data)
            for i in range(n):
                value = math.inf if errors is None else _rms(errors[i, moving])
                out.append((self.rms_label, i + 1, value, float(lims[i])))
        return out

    def checks(self, data: CheckData, n: int) -> list[tuple[int, float, float]]:
        return [] if data.trajectory is None else super().checks(data, n)

    def value(self, data: CheckData, i: int) -> float:
        errors, _ = _errors(data)
        return math.inf if errors is None else float(np.max(np.abs(errors[i])))


def _on(trajectory: Reference, t: np.ndarray) -> tuple[np.ndarray, float]:
    """The trajectory's angles at ``t`` (n, len(t)) and its end time."""
    return trajectory(t), reference_span(trajectory)[2]


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e**2))) if e.size else 0.0


def _errors(data: CheckData) -> tuple[np.ndarray | None, np.ndarray]:
    """``q - q_ref`` on the response's times (n, N; None without a response) and the
    samples up to the trajectory's end (memoised in the check's data)."""
    key = "tracking errors"
    if key not in data._memo:
        resp = data.response
        if resp is None or data.trajectory is None:
            data._memo[key] = (None, np.zeros(0, int))
        else:
            t = np.asarray(resp.time, dtype=float)
            ref, t_end = _on(data.trajectory, t)
            labels = list(resp.output_labels)
            rows = [labels.index(f"q[{i}]") for i in range(ref.shape[0])]
            q = np.asarray(resp.outputs)[rows]
            data._memo[key] = (q - ref, np.flatnonzero(t <= t_end + 1e-9))
    return data._memo[key]
