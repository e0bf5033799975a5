"""Gains and the optimiser's vector: log scale, key by key, link by link, written once."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._typing import ArrayLike, Gains

__all__ = ["GainCoding"]


@dataclass(frozen=True, eq=False)
class GainCoding:
    """How per-link gains map to the optimiser's decision variables.

    The vector holds ``log(gain)`` key by key (in ``keys`` order), each key
    one entry per link: ``[log kp_1 .. log kp_n, log kd_1 .. log kd_n]``.
    Logarithms make the search scale-free and keep every gain positive.

    Attributes
    ----------
    keys : tuple of str
    n : int
        Entries per key (links).
    lower, upper : ndarray
        Bounds of the vector (logarithms of the gain bounds).
    """

    keys: tuple[str, ...]
    n: int
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def from_bounds(
        cls, keys: Sequence[str], n: int, bounds: Mapping[str, tuple[float, float]]
    ) -> GainCoding:
        """The coding of ``keys`` with ``n`` links; ``bounds[key]`` is (low, high) > 0."""
        lo = np.concatenate([np.full(n, np.log(bounds[k][0])) for k in keys])
        hi = np.concatenate([np.full(n, np.log(bounds[k][1])) for k in keys])
        return cls(tuple(keys), int(n), lo, hi)

    @property
    def size(self) -> int:
        """Number of decision variables."""
        return len(self.keys) * self.n

    def decode(self, z: ArrayLike) -> dict[str, tuple[float, ...]]:
        """Per-link gains of a vector (its first :attr:`size` entries)."""
        g = np.exp(np.asarray(z, float)[: self.size])
        n = self.n
        return {
            k: tuple(float(v) for v in g[j * n : (j + 1) * n]) for j, k in enumerate(self.keys)
        }

    def encode(self, gains: Gains) -> np.ndarray:
        """The vector of per-link gains (a scalar is used for every link)."""
        return np.log(
            np.concatenate(
                [np.broadcast_to(np.asarray(gains[k], float), (self.n,)) for k in self.keys]
            )
        )

    def middle(self) -> dict[str, tuple[float, ...]]:
        """The geometric middle of the bounds: placeholder gains."""
        return self.decode(0.5 * (self.lower + self.upper))

    def symbolic(self, x: ca.MX) -> dict[str, ca.MX]:
        """The gains as CasADi expressions of the decision vector ``x``."""
        g = ca.exp(x[: self.size])
        n = self.n
        return {k: g[j * n : (j + 1) * n] for j, k in enumerate(self.keys)}
