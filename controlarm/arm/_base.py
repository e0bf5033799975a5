"""The base parameters' record: :class:`BaseParameters`, made by
:func:`~controlarm.arm.base_parameters` (:mod:`controlarm.arm._regressor`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._typing import ArrayLike
from ._compiled import Compiled, evaluate

__all__ = ["BaseParameters"]


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """The identifiable (base) parameters of an arm, found by :func:`base_parameters`.

    With ``I`` the independent columns of ``Y``, ``D`` the others and ``Y[:, D] =
    Y[:, I] @ K``: ``tau = Y @ pi = Y[:, I] @ pi_base``, ``pi_base = pi[I] + K @
    pi[D] = mapping @ pi``. Torques determine ``pi_base`` only: every ``pi`` with
    ``mapping @ pi = pi_base`` gives the same torques (:meth:`full_values`: one).

    Attributes
    ----------
    names : tuple of str
        Each base parameter as its grouping, from the numeric coefficients
        (``"link2.mx + 0.5*link3.m"``).
    parameter_names : tuple of str
        The names of ``pi`` (:func:`parameter_names`).
    independent, dependent : ndarray of int
        Indices into ``pi`` of the independent columns (ascending; one per
        base parameter) and of the others (ascending).
    no_effect : ndarray of int
        The parameters whose columns are zero: they move no torque (``link1.m``).
    K : ndarray (rank, p - rank)
        ``Y[:, dependent] = Y[:, independent] @ K``.
    mapping : ndarray (rank, p)
        ``P_b`` with ``pi_base = P_b @ pi``.
    rank : int
        Number of base parameters.
    rtol : float
        The rank tolerance (:func:`base_parameters`).
    diagonal : ndarray (p,)
        ``|R_jj| / |R_00|`` of the pivoted QR, in pivot order: the margin of
        the rank decision is ``diagonal[rank - 1]`` against ``diagonal[rank]``.
    samples, seed : int
        The random states the regressor was stacked at.
    function : casadi.Function
        ``(q, qd, qdd) -> Y_base`` (n x rank), the arm's geometry built in.
    n_links : int
    """

    names: tuple[str, ...]
    parameter_names: tuple[str, ...]
    independent: np.ndarray
    dependent: np.ndarray
    no_effect: np.ndarray
    K: np.ndarray
    mapping: np.ndarray
    rank: int
    rtol: float
    diagonal: np.ndarray
    samples: int
    seed: int
    function: ca.Function
    n_links: int
    _compiled: Compiled = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_compiled", Compiled(self.function))

    def regressor(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *, stacked: bool = False
    ) -> np.ndarray:
        """The base regressor ``Y[:, independent]``: ``tau = Y_base @ pi_base``.

        Parameters
        ----------
        q, qd, qdd : array_like (n,) or (N, n)
        stacked : bool
            As :func:`regressor` takes them.

        Returns
        -------
        ndarray (n, rank), (N, n, rank) or (N n, rank)
        """
        named = [("q", q), ("qd", qd), ("qdd", qdd)]
        return evaluate(self._compiled, self.n_links, named, [], stacked)

    def base_values(self, pi: ArrayLike) -> np.ndarray:
        """``pi_base = mapping @ pi``: the base parameters of full parameters.

        Parameters
        ----------
        pi : array_like (p,)
            Full parameters, e.g. :func:`parameter_vector` of the arm.

        Returns
        -------
        ndarray (rank,)
        """
        v = np.asarray(pi, dtype=float)
        if v.shape != (self.mapping.shape[1],):
            raise ValueError(f"pi must have shape ({self.mapping.shape[1]},), got {v.shape}")
        return self.mapping @ v

    def full_values(self, pi_base: ArrayLike) -> np.ndarray:
        """Full parameters with these base parameters and the same torques as any other:
        ``pi_base`` at the independent entries, zero at the dependent ones.

        Parameters
        ----------
        pi_base : array_like (rank,)

        Returns
        -------
        ndarray (p,)
        """
        v = np.asarray(pi_base, dtype=float)
        if v.shape != (self.rank,):
            raise ValueError(f"pi_base must have shape ({self.rank},), got {v.shape}")
        out = np.zeros(self.mapping.shape[1])
        out[self.independent] = v
        return out
