"""The format-neutral serial chain that every arm reader (URDF, MJCF) produces."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._spatial import Joint

__all__ = ["LinkInertia", "SerialChain"]


@dataclass(frozen=True)
class LinkInertia:
    """Mass, centre of mass and inertia about it, in some body frame."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    @staticmethod
    def zero() -> LinkInertia:
        return LinkInertia(0.0, np.zeros(3), np.zeros((3, 3)))

    def moved(self, T: np.ndarray) -> LinkInertia:
        """The same body seen from a frame in which its frame has pose ``T``."""
        R, p = T[:3, :3], T[:3, 3]
        return LinkInertia(self.mass, R @ self.com + p, R @ self.inertia @ R.T)

    def __add__(self, other: LinkInertia) -> LinkInertia:
        m = self.mass + other.mass
        if m == 0:
            return LinkInertia.zero()
        c = (self.mass * self.com + other.mass * other.com) / m
        out = np.zeros((3, 3))
        for part in (self, other):
            d = part.com - c
            out += part.inertia + part.mass * (d @ d * np.eye(3) - np.outer(d, d))
        return LinkInertia(m, c, out)


@dataclass(frozen=True)
class SerialChain:
    """A fixed-base serial chain, in chain order from the base: what every reader produces.

    Format-neutral: :func:`~controlarm.urdf_arm` reads one from URDF, and any
    other reader (MJCF) produces the same; :class:`~controlarm.UrdfArm` models it.

    Attributes
    ----------
    name : str
        The robot's name.
    base_link, tip_link : str
    joint_names, link_names : tuple of str
        The moving joints and the link each one moves (the body it carries).
    joints : tuple of Joint
        Their kinematics.
    bodies : tuple of LinkInertia
        Merged inertia of each moving body, in its frame.
    tip_offset : ndarray (4, 4)
        Pose of the tip link in the last moving body's frame.
    lower, upper, velocity, effort, damping, friction : ndarray (n,)
        Joint limits (``-inf``/``inf`` where absent, continuous joints
        unbounded), viscous damping and Coulomb friction from ``<dynamics>``.
    types : tuple of str
        The URDF joint types (``revolute``, ``continuous``, ``prismatic``).
    """

    name: str
    base_link: str
    tip_link: str
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    types: tuple[str, ...]
    joints: tuple[Joint, ...]
    bodies: tuple[LinkInertia, ...]
    tip_offset: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    damping: np.ndarray
    friction: np.ndarray

    @property
    def n(self) -> int:
        return len(self.joints)
