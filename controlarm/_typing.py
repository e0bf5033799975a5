"""Type aliases of controlarm's public signatures: what a parameter expects, in one word.

Every module uses ``from __future__ import annotations``, so these aliases are
read by type checkers and readers only and cost nothing at run time. A
signature says ``kp: PerLink`` where it once said ``kp: Any``; ``Any`` is
left where a parameter really takes anything (a ``**changes`` forwarded to a
factory, a value made JSON-ready).

* :data:`PerLink`: a per-link value, a scalar for every link or one entry
  per link (gains, limits, step amplitudes), in the unit the parameter says;
* :data:`ArmLike`: an arm, any :class:`~controlarm.RigidArm` (from
  :func:`~controlarm.planar_arm`, :func:`~controlarm.urdf_arm`,
  :func:`~controlarm.mjcf_arm`) or a planar arm's
  :class:`~controlarm.ArmParams`;
* :data:`Gains`: gains by key (``"kp"``, ``"ki"``, ``"kd"``, ``"ku"``), each
  a :data:`PerLink`;
* :data:`ArrayLike`: numpy's, anything :func:`numpy.asarray` converts (joint
  angles, time vectors, sampled signals).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:  # the arm package's modules import this one: names for annotations only
    from .arm import ArmParams, RigidArm

__all__ = ["ArmLike", "ArrayLike", "Gains", "PerLink"]

PerLink: TypeAlias = float | Sequence[float] | np.ndarray
"""A per-link value: a scalar for all links, or a sequence with one entry per link."""

ArmLike: TypeAlias = "RigidArm | ArmParams"
"""An arm: any :class:`~controlarm.RigidArm` (planar or a chain) or the
:class:`~controlarm.ArmParams` of a planar one (:func:`~controlarm.arm.as_arm`)."""

Gains: TypeAlias = Mapping[str, PerLink]
"""Gains by key without the block name (``{"kp": ..., "kd": ...}``), each per link."""
