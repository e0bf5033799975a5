"""A finite Fourier series per joint as a reference: an excitation trajectory, not optimised.

Joint ``i`` follows (Swevers et al., 1997)

.. math::

    q_i(t) = q_{0,i} + \\sum_{k=1}^{H} \\frac{a_{ik}}{k \\omega} \\sin(k \\omega t)
             - \\frac{b_{ik}}{k \\omega} \\cos(k \\omega t),
    \\qquad \\omega = 2 \\pi / T,

periodic with period ``T``: a log of whole periods has a spectrum on the
harmonics only (no leakage), and averaging over periods lowers the noise.
:func:`fourier_reference` draws the coefficients at random (seeded) and
scales them so that each joint's position amplitude stays within
``amplitude``; :func:`~controlarm.identify.excitation` optimises them for the
condition number of the identification regressor. Either is a reference
for :func:`~controlarm.simulate` and the controllers, and a table for a
robot (:meth:`FourierReference.table`, :meth:`FourierReference.write_csv`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from .._cli import write_atomic
from .._typing import PerLink
from .._validation import as_per_link, check_finite
from ..controllers import Reference

__all__ = ["FourierReference", "fourier_reference"]


@dataclass(frozen=True)
class FourierReference(Reference):
    """A :class:`~controlarm.controllers.Reference` of a finite Fourier series per joint.

    Made by :func:`fourier_reference`.

    Attributes
    ----------
    kind : str
        ``"fourier"``.
    n : int
        Number of joints.
    values : tuple of (str, tuple of float)
        ``period`` (1), ``q0`` (n), ``a`` and ``b`` (n H, joint-major).
    """

    def expressions(self, t: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``q_ref``, ``qd_ref``, ``qdd_ref`` as CasADi expressions of ``t``."""
        v = {k: np.array(x) for k, x in self.values}
        H = v["a"].size // self.n
        a, b = v["a"].reshape(self.n, H), v["b"].reshape(self.n, H)
        w = 2 * np.pi / float(v["period"][0])
        q: list[ca.SX] = [ca.SX(ca.DM(v["q0"]))]
        qd: list[ca.SX] = []
        qdd: list[ca.SX] = []
        for k in range(1, H + 1):
            s, c = ca.sin(k * w * t), ca.cos(k * w * t)
            ak, bk = ca.DM(a[:, k - 1]), ca.DM(b[:, k - 1])
            q.append((ak * s - bk * c) / (k * w))
            qd.append(ak * c + bk * s)
            qdd.append(k * w * (bk * c - ak * s))
        return ca.sum2(ca.horzcat(*q)), ca.sum2(ca.horzcat(*qd)), ca.sum2(ca.horzcat(*qdd))

    @property
    def period(self) -> float:
        """The period ``T``, s."""
        return float(dict(self.values)["period"][0])

    def table(self, *, rate: float = 1000.0, periods: int = 1) -> dict[str, np.ndarray]:
        """The trajectory sampled for a robot: ``t`` and ``q[i]``, ``qd[i]``, ``qdd[i]``.

        Parameters
        ----------
        rate : float
            Samples per second, Hz (> 0).
        periods : int
            Whole periods to cover (>= 1); the last sample is the end of the
            last period (at rest again for :func:`~controlarm.identify.excitation`'s).

        Returns
        -------
        dict of str to ndarray (N,)
            Columns by name, in the order ``t``, ``q[0]..``, ``qd[0]..``, ``qdd[0]..``.
        """
        fs = check_finite("rate", rate)
        if fs <= 0:
            raise ValueError(f"rate must be positive (Hz), got {rate!r}")
        if isinstance(periods, bool) or not isinstance(periods, int) or periods < 1:
            raise ValueError(f"periods must be a positive integer, got {periods!r}")
        count = round(periods * self.period * fs)
        t = np.arange(count + 1) / fs
        q, qd, qdd = self.evaluate(t)
        out = {"t": t}
        for name, v in (("q", q), ("qd", qd), ("qdd", qdd)):
            out |= {f"{name}[{i}]": v[i] for i in range(self.n)}
        return out

    def write_csv(
        self,
        path: str | os.PathLike[str],
        *,
        rate: float = 1000.0,
        periods: int = 1,
        force: bool = False,
    ) -> Path:
        """Write :meth:`table` as CSV (header ``t,q[0],...,qdd[n-1]``; rad, rad/s, rad/s^2).

        Parameters
        ----------
        path : str or path
            The file; written whole or not at all.
        rate : float
            Samples per second, Hz.
        periods : int
            Whole periods to cover.
        force : bool
            Replace an existing file (default: ``FileExistsError``).

        Returns
        -------
        Path
        """
        columns = self.table(rate=rate, periods=periods)
        data = np.column_stack(list(columns.values()))
        lines = [",".join(columns), *(",".join(repr(float(x)) for x in row) for row in data)]
        p = Path(path)
        write_atomic(p, "\n".join(lines) + "\n", force=force)
        return p


def fourier_reference(
    n: int,
    *,
    period: float = 10.0,
    harmonics: int = 5,
    amplitude: PerLink = 0.5,
    q0: PerLink = 0.0,
    seed: int = 0,
) -> FourierReference:
    """A random finite Fourier series per joint (module docstring), as a reference.

    Parameters
    ----------
    n : int
        Number of joints (>= 1).
    period : float
        Period ``T``, s (> 0); the base frequency is ``1 / T``.
    harmonics : int
        Number of harmonics ``H`` (>= 1): frequencies up to ``H / T``.
    amplitude : float or sequence
        Bound on each joint's excursion from ``q0``, rad (> 0).
    q0 : float or sequence
        The centre of each joint's motion, rad.
    seed : int
        Seed of the coefficients (:func:`numpy.random.default_rng`).

    Returns
    -------
    FourierReference
        Takes ``simulate``'s inputs as the other references do
        (:meth:`~controlarm.controllers.Reference.inputs_for`,
        :meth:`~controlarm.controllers.Reference.system`).

    Examples
    --------
    >>> from controlarm.identify import fourier_reference
    >>> ref = fourier_reference(3, period=10.0, harmonics=5, amplitude=0.5)
    >>> q, qd, qdd = ref.evaluate([0.0, 2.5, 5.0])
    >>> q.shape, bool(abs(q).max() <= 0.5)
    ((3, 3), True)
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be a positive integer (the number of joints), got {n!r}")
    if isinstance(harmonics, bool) or not isinstance(harmonics, int) or harmonics < 1:
        raise ValueError(f"harmonics must be a positive integer, got {harmonics!r}")
    T = check_finite("period", period)
    if T <= 0:
        raise ValueError(f"period must be positive (s), got {period!r}")
    amp = as_per_link("amplitude", amplitude, n, minimum=0.0, strict=True)
    centre = as_per_link("q0", q0, n)
    rng = np.random.default_rng(seed)
    k = np.arange(1, harmonics + 1)
    w = 2 * np.pi / T
    a, b = rng.uniform(-1, 1, (2, n, harmonics)) / k  # falling with the harmonic
    peak = np.sum(np.hypot(a, b) / (k * w), axis=1)  # a bound on |q - q0|
    a, b = a * (amp / peak)[:, None], b * (amp / peak)[:, None]
    values = {"period": (T,), "q0": centre, "a": a.ravel(), "b": b.ravel()}
    items = tuple((key, tuple(float(x) for x in np.ravel(v))) for key, v in values.items())
    return FourierReference("fourier", n, items)
