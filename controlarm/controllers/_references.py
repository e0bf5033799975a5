"""References: steps, ramps and quintic point-to-point trajectories.

Each reference is a frozen value written once as a CasADi expression of
time; from it come the sampled inputs for :func:`~controlarm.simulate` and a
python-control block with outputs ``q_ref[i]``, ``qd_ref[i]``, ``qdd_ref[i]``
for Simulink-style diagrams.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .._typing import ArrayLike, PerLink
from .._validation import as_per_link, check_finite
from ..blocks import CasadiIOSystem, SymbolicBlock

if TYPE_CHECKING:
    import control as ct

__all__ = ["Reference", "quintic", "ramp", "step"]


@dataclass(frozen=True)
class Reference:
    """A joint-space reference ``q_ref(t)`` with its first two derivatives.

    Build one with :func:`step`, :func:`ramp`, :func:`quintic` or
    :func:`~controlarm.controllers.waypoints`.

    Attributes
    ----------
    kind : str
    n : int
        Number of links.
    values : dict-like of tuples
        The defining numbers (amplitudes, times...).
    """

    kind: str
    n: int
    values: tuple[tuple[str, tuple[float, ...]], ...]

    def expressions(self, t: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``q_ref``, ``qd_ref``, ``qdd_ref`` as CasADi expressions of ``t``."""
        if self.kind.endswith("_waypoints"):  # made by waypoints(), whose module builds them
            from ._waypoints import waypoint_expressions

            return waypoint_expressions(self, t)
        v = {k: ca.DM(np.array(x)) for k, x in self.values}
        if self.kind == "step":
            on = ca.if_else(t >= v["step_time"], 1, 0)
            q = v["initial"] + v["amplitude"] * on
            zero = ca.SX.zeros(self.n)
            return q, zero, zero
        if self.kind == "ramp":
            dt = ca.fmax(t - v["start_time"], 0)
            on = ca.if_else(t >= v["start_time"], 1, 0)
            return v["initial"] + v["slope"] * dt, v["slope"] * on, ca.SX.zeros(self.n)
        # quintic: s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on [t0, tf]
        t0, tf = v["t0"], v["tf"]
        T = tf - t0
        tau = ca.fmin(ca.fmax((t - t0) / T, 0), 1)
        inside = ca.if_else(ca.logic_and(t > t0, t < tf), 1, 0)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T * inside
        dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2 * inside
        dq = v["qf"] - v["q0"]
        return v["q0"] + dq * s, dq * ds, dq * dds

    def function(self) -> ca.Function:
        """``f(t) -> (q_ref, qd_ref, qdd_ref)`` as a CasADi function."""
        t = ca.SX.sym("t")
        return ca.Function(
            f"{self.kind}_ref",
            [t],
            list(self.expressions(t)),
            ["t"],
            ["q_ref", "qd_ref", "qdd_ref"],
        )

    def evaluate(self, timepts: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample the reference: three arrays of shape (n, N)."""
        T = np.asarray(timepts, dtype=float).ravel()
        out = self.function().map(T.size)(T[None, :])
        q, qd, qdd = (np.array(o).reshape(self.n, T.size) for o in out)
        return q, qd, qdd

    def __call__(self, timepts: ArrayLike) -> np.ndarray:
        """``q_ref`` at ``timepts``, shape (n, N)."""
        return self.evaluate(timepts)[0]

    def inputs_for(self, sys: ct.InputOutputSystem, timepts: ArrayLike) -> np.ndarray:
        """The input array of ``sys`` over ``timepts``: references by label, others zero.

        Fills ``q_ref[i]``, ``qd_ref[i]`` and ``qdd_ref[i]``; any other input
        (a disturbance ``d[i]``) is zero.
        """
        q, qd, qdd = self.evaluate(timepts)
        by_name = {"q_ref": q, "qd_ref": qd, "qdd_ref": qdd}
        U = np.zeros((sys.ninputs, q.shape[1]))
        for row, label in enumerate(sys.input_labels):
            base, _, rest = label.partition("[")
            if base in by_name and rest:
                i = int(rest.rstrip("]"))
                if i >= self.n:
                    raise ValueError(f"the reference has {self.n} links; {sys.name} wants {label}")
                U[row] = by_name[base][i]
        return U

    def system(self, *, name: str = "reference") -> CasadiIOSystem:
        """The reference as a python-control block with no inputs.

        Outputs ``q_ref[i]``, ``qd_ref[i]``, ``qdd_ref[i]``.
        """
        t = ca.SX.sym("t")
        q, qd, qdd = self.expressions(t)
        labels = [f"{g}[{i}]" for g in ("q_ref", "qd_ref", "qdd_ref") for i in range(self.n)]
        block = SymbolicBlock.from_expressions(
            name,
            t=t,
            x=ca.SX(0, 1),
            u=ca.SX(0, 1),
            p={},
            defaults={},
            xdot=ca.SX(0, 1),
            y=ca.vertcat(q, qd, qdd),
            inputs=[],
            outputs=labels,
            states=[],
            doc=f"{self.kind} reference",
        )
        return CasadiIOSystem(block)


def _n(n: int | None, *values: PerLink) -> int:
    sizes = {np.size(v) for v in values if np.ndim(v) > 0}
    if len(sizes) > 1:
        raise ValueError(f"per-link values must have the same length, got lengths {sorted(sizes)}")
    if sizes:
        m = sizes.pop()
        if n is not None and n != m:
            raise ValueError(f"n = {n} but the values have {m} entries")
        return m
    return 1 if n is None else int(n)


def _ref(kind: str, n: int, **values: Iterable[float]) -> Reference:
    return Reference(kind, n, tuple((k, tuple(float(x) for x in v)) for k, v in values.items()))


def step(
    amplitude: PerLink = 1.0,
    *,
    step_time: PerLink = 0.0,
    initial: PerLink = 0.0,
    n: int | None = None,
) -> Reference:
    """A step per link: ``initial`` before ``step_time``, ``initial + amplitude`` from it.

    The paper steps at time zero. Scalars are broadcast to ``n`` links.

    Parameters
    ----------
    amplitude : float or sequence
        Step size per link, rad.
    step_time : float or sequence
        Time of the step per link, s (>= 0).
    initial : float or sequence
        Value before the step, rad.
    n : int, optional
        Number of links when every value is a scalar (default 1).

    Returns
    -------
    Reference

    Examples
    --------
    >>> import controlarm
    >>> ref = controlarm.step(1.0, n=3)
    >>> ref([0.0, 1.0]).tolist()
    [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]
    """
    n = _n(n, amplitude, step_time, initial)
    return _ref(
        "step",
        n,
        amplitude=as_per_link("amplitude", amplitude, n),
        step_time=as_per_link("step_time", step_time, n, minimum=0),
        initial=as_per_link("initial", initial, n),
    )


def ramp(
    slope: PerLink, *, start_time: PerLink = 0.0, initial: PerLink = 0.0, n: int | None = None
) -> Reference:
    """A ramp per link: ``initial + slope (t - start_time)`` after ``start_time``.

    Parameters
    ----------
    slope : float or sequence
        Rate per link, rad/s.
    start_time : float or sequence
        When the ramp starts, s (>= 0).
    initial : float or sequence
        Value before the ramp, rad.
    n : int, optional
        Number of links when every value is a scalar (default 1).

    Returns
    -------
    Reference

    Examples
    --------
    >>> import controlarm
    >>> controlarm.ramp(0.5, n=2)([2.0]).ravel().tolist()
    [1.0, 1.0]
    """
    n = _n(n, slope, start_time, initial)
    return _ref(
        "ramp",
        n,
        slope=as_per_link("slope", slope, n),
        start_time=as_per_link("start_time", start_time, n, minimum=0),
        initial=as_per_link("initial", initial, n),
    )


def quintic(
    q0: PerLink, qf: PerLink, *, t0: float = 0.0, tf: float = 1.0, n: int | None = None
) -> Reference:
    """A smooth point-to-point move from ``q0`` to ``qf`` over ``[t0, tf]``.

    ``q(t) = q0 + (qf - q0) s``, ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``,
    ``tau = (t - t0) / (tf - t0)``: zero velocity and acceleration at both
    ends.

    Parameters
    ----------
    q0, qf : float or sequence
        Start and end per link, rad.
    t0, tf : float
        Start and end time of the move, s (``tf > t0``).
    n : int, optional
        Number of links when every value is a scalar (default 1).

    Returns
    -------
    Reference

    Examples
    --------
    >>> import controlarm
    >>> ref = controlarm.quintic(0.0, 1.0, t0=0.0, tf=2.0, n=1)
    >>> ref([0.0, 1.0, 2.0]).ravel().round(3).tolist()
    [0.0, 0.5, 1.0]
    """
    n = _n(n, q0, qf)
    t0 = check_finite("t0", t0)
    tf = check_finite("tf", tf)
    if not tf > t0:
        raise ValueError(f"tf must be later than t0, got t0 = {t0}, tf = {tf}")
    return _ref(
        "quintic", n, q0=as_per_link("q0", q0, n), qf=as_per_link("qf", qf, n), t0=(t0,), tf=(tf,)
    )
