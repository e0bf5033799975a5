"""What every arm is: a :class:`RigidArm`, one symbolic model and its parameter values.

A planar arm (:func:`~controlarm.planar_arm`) and an arm read from a robot
description (:func:`~controlarm.urdf_arm`, :func:`~controlarm.mjcf_arm`) are
both a python-control system whose block evaluates an :class:`ArmModel` with
the arm's physical parameters as block parameters. Everything that only
needs the model and the values is written here once: the numeric model
terms, the values by key, and the arms that differ from this one only in
their values (:meth:`RigidArm.scaled`, :meth:`RigidArm.perturbed`), which
share its model and its block's functions.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from .._typing import ArrayLike, PerLink
from ..blocks import CasadiIOSystem, SymbolicBlock
from ._friction import friction_function, has_dry
from ._model import ArmModel
from ._motor import motor_function, motor_level
from ._numeric import NumericCalls

__all__ = ["RigidArm"]


class RigidArm(CasadiIOSystem):
    """A rigid serial arm as a ``control.NonlinearIOSystem``: one model, one set of values.

    The base of :class:`~controlarm.PlanarArm` and :class:`~controlarm.UrdfArm`;
    made by :func:`~controlarm.planar_arm`, :func:`~controlarm.urdf_arm` or
    :func:`~controlarm.mjcf_arm`. Inputs ``tau[i]``, outputs ``q[i]`` then
    ``qd[i]``, states ``q[i]`` then ``qd[i]``. The numeric methods accept
    arrays of shape (n,), or (N, n) for N points at once (a leading batch
    axis; an (n,) argument is shared by all N), return numpy arrays and use
    the values the arm was built with (:meth:`theta_values`). They evaluate
    the model's functions on numpy memory bound to them, and compiled once a
    function has been used a few hundred times (its library built in the
    background): a few microseconds per call (:mod:`controlarm.arm._numeric`).

    Two arms are equal when they are of the same kind, have the same name,
    share one model (and chain) and have equal values; a scaled arm equal to
    its original hashes as it does.

    Parameters
    ----------
    model : ArmModel
        The symbolic model (CasADi functions of ``(..., theta)``).
    values : dict of str to array_like
        The physical parameters by key, in the order of ``model``'s ``theta``.
    block : SymbolicBlock
        The arm's block: states ``q``, ``qd``, inputs ``tau``, parameters
        ``values`` (their defaults).

    Attributes
    ----------
    model : ArmModel
        The symbolic model.
    n_links : int
        Number of links (moving joints).
    kind : str
        ``"planar"`` (the paper's point-mass model, :func:`~controlarm.planar_arm`)
        or ``"chain"`` (rigid bodies along a serial chain read from a robot
        description).
    scalable : tuple of str
        The factors :meth:`perturbed` draws for this kind (``"mass"``,
        ``"inertia"``, and ``"length"`` for the planar arm); :meth:`scaled`
        takes these and ``"damping"``, and a chain's ``"com"``.
    lower, upper : ndarray (n,)
        Joint position limits, rad or m (``-inf``/``inf`` where there are none):
        hard stops in ``simulate(..., joint_limits="stop")``.
    velocity_limit : ndarray (n,)
        Joint velocity limits, rad/s (``inf`` where none), checked by
        :func:`~controlarm.arm._limits.limit_violations`.
    effort_limit : ndarray (n,)
        Torque (or force) limit of each joint, N m (``inf`` where none is known).
    gear_ratio, torque_constant : ndarray (n,)
        Each joint's gear ratio ``N`` and motor torque constant ``K_t``, N m/A
        (NaN: unknown), for :meth:`motor_current`.
    stop_stiffness, stop_damping : ndarray (n,)
        The stops' stiffness and damping where stated (NaN: the defaults of
        :func:`~controlarm.arm._limits.stop_parameters`).
    """

    kind: ClassVar[str] = ""
    scalable: ClassVar[tuple[str, ...]] = ()
    _factor_keys: ClassVar[Mapping[str, str]] = {}
    """Each factor of :meth:`scaled` and the parameter key it multiplies."""

    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    effort_limit: np.ndarray
    gear_ratio: np.ndarray
    torque_constant: np.ndarray
    stop_stiffness: np.ndarray
    stop_damping: np.ndarray

    def __init__(self, model: ArmModel, values: Mapping[str, ArrayLike], block: SymbolicBlock):
        self.model = model
        self.n_links = model.n
        self._values = {k: np.array(v, dtype=float).ravel() for k, v in values.items()}
        self._theta = np.concatenate(list(self._values.values()))
        self._numeric = NumericCalls(self._theta, model.n, model.numeric)
        super().__init__(block)

    # -- values ------------------------------------------------------------
    @property
    def theta(self) -> np.ndarray:
        """The physical parameter vector the numeric methods pass to the model."""
        return self._theta.copy()

    @property
    def factors(self) -> tuple[str, ...]:
        """The factors :meth:`scaled` takes for this arm (``"mass"``, ``"inertia"``,
        ``"damping"``; ``"length"`` for the planar arm, ``"com"`` for a chain)."""
        return tuple(self._factor_keys)

    def theta_values(self) -> dict[str, np.ndarray]:
        """The physical parameters by key, without the block name.

        Returns
        -------
        dict of str to ndarray
            The planar arm's ``m``, ``L``, ``J``, ``b``, ``payload``, ``g``; a
            chain's ``m``, ``c``, ``I``, ``b``, ``payload``, ``g`` (see
            :func:`~controlarm.urdf_arm`). Prefixed with the arm's name
            (``"arm.m"``) they are the block's parameters: passed as
            ``params`` to a loop built on another arm of the same model, they
            make it this arm's loop.

        Examples
        --------
        >>> import controlarm
        >>> controlarm.planar_arm().theta_values()["m"]
        array([1., 1., 1.])
        """
        return {k: v.copy() for k, v in self._values.items()}

    @property
    def payload(self) -> float:
        """Point mass at the tip, kg."""
        return float(self._values["payload"][0])

    @property
    def has_dry_friction(self) -> bool:
        """Whether some joint has dry friction: the model has the parameters ``coulomb``,
        ``static``, ``stribeck_velocity``, ``smoothing_velocity`` and one of the first
        two is above zero (:func:`~controlarm.simulate` then simulates stick-slip)."""
        return has_dry(self._values)

    def shares_model(self, other: RigidArm) -> bool:
        """Whether ``other``'s values can be passed to a loop built on this arm: the same
        kind and the same model (and chain), whatever the values and the names.

        Parameters
        ----------
        other : RigidArm

        Returns
        -------
        bool
        """
        return (
            isinstance(other, RigidArm)
            and type(other) is type(self)
            and len(self._structure()) == len(other._structure())
            and all(a is b for a, b in zip(self._structure(), other._structure(), strict=True))
        )

    def _structure(self) -> tuple[Any, ...]:
        """What besides the values makes the arm: compared by identity."""
        return (self.model,)

    _kept: ClassVar[tuple[str, ...]] = (
        "lower",
        "upper",
        "velocity_limit",
        "effort_limit",
        "gear_ratio",
        "torque_constant",
        "stop_stiffness",
        "stop_damping",
    )
    """The kind's own attributes (limits, the chain, ...), set before the base's."""

    def __reduce__(self) -> tuple[Any, ...]:
        # the python-control system holds buffers that do not pickle: the arm travels
        # as its model, block and values (pickled once for arms that share them, so
        # arms of one model still share it) and is rebuilt from them, not re-derived
        state = {k: getattr(self, k) for k in self._kept}
        return (_restore, (type(self), self.model, self._values, self.block, state))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, RigidArm):
            return NotImplemented
        return (
            self.shares_model(other)
            and self.name == other.name
            and np.array_equal(self._theta, other._theta)
        )

    def __hash__(self) -> int:
        return hash((type(self), self.name, *map(id, self._structure()), *self._theta.tolist()))

    # -- arms with other values -------------------------------------------
    def scaled(
        self,
        *,
        mass: PerLink = 1.0,
        inertia: PerLink = 1.0,
        length: PerLink = 1.0,
        payload: float = 0.0,
        name: str | None = None,
        com: PerLink = 1.0,
        damping: PerLink = 1.0,
    ) -> RigidArm:
        """This arm with its masses, inertias (and lengths) scaled and a payload added.

        The result is of the same kind and shares this arm's model and its
        block's functions: only the values differ (nothing is derived or
        compiled again), so it can stand in a loop built on this arm as its
        values (:meth:`theta_values`).

        Parameters
        ----------
        mass : float or array_like
            Factor on each link's mass (``m``), > 0: one for every link or one
            per link.
        inertia : float or array_like
            Factor on each link's inertia (the planar arm's ``J``, a body's
            whole inertia tensor ``I`` about its centre of mass), > 0.
        length : float or array_like
            Factor on each link's length (``L``), > 0; the planar arm only: a
            chain's geometry is in its joints, which are not parameters of its
            block (any other value than 1 raises ``ValueError``).
        payload : float
            Mass added to the payload at the tip, kg (the result must stay >= 0).
        name : str, optional
            The system's name (default this arm's).
        com : float or array_like
            Factor on each body's centre of mass (its position in the body's
            frame, ``c``), > 0; a chain only (the planar arm's centres of
            mass are its link ends: scale ``length``).
        damping : float or array_like
            Factor on each joint's viscous friction (``b``), > 0.

        Returns
        -------
        RigidArm
            Of the same class as this arm; everything else (friction, centres
            of mass, gravity, joint limits) as this arm's.

        Raises
        ------
        ValueError
            For a factor that is not positive and finite or has the wrong
            number of entries, ``length`` on a chain or ``com`` on the planar
            arm, or a payload that
            would be negative; the message names the argument.

        Examples
        --------
        >>> import controlarm
        >>> heavy = controlarm.planar_arm().scaled(mass=1.1, payload=0.5)
        >>> heavy.arm_params.masses, heavy.payload
        ((1.1, 1.1, 1.1), 0.5)
        """
        values = self.theta_values()
        n = self.n_links
        factors = (
            ("mass", mass),
            ("inertia", inertia),
            ("length", length),
            ("com", com),
            ("damping", damping),
        )
        for label, factor in factors:
            f = _factor(label, factor, n)
            key = self._factor_keys.get(label)
            if key is None:
                if np.any(f != 1.0):
                    raise ValueError(
                        f"{label}: a {self.kind} arm's {label}s are not parameters of its "
                        f"block (its geometry is in its joints); scaled() takes "
                        f"{', '.join(self._factor_keys)} for it, got {label}={factor!r}"
                    )
                continue
            v = values[key]
            values[key] = v * np.repeat(f, v.size // n)
        try:
            added = float(payload)
        except (TypeError, ValueError):
            raise ValueError(f"payload must be a number (kg), got {payload!r}") from None
        total = self.payload + added
        if not (math.isfinite(added) and total >= 0):
            raise ValueError(
                f"payload must be finite and leave the tip's payload ({self.payload:g} kg) "
                f"non-negative, got {payload!r}"
            )
        values["payload"] = np.array([total])
        if name is not None and (not isinstance(name, str) or not name):
            raise ValueError(f"name must be a non-empty string, got {name!r}")
        return self._with_values(values, self.name if name is None else name)

    def perturbed(
        self, rng: np.random.Generator, variation: float, *, name: str | None = None
    ) -> RigidArm:
        """A random arm within ``+-variation`` of this one (a Monte Carlo draw).

        Each factor of :attr:`scalable` (masses, inertias, and lengths for the
        planar arm), each link by its own, uniform in ``[1 - variation, 1 +
        variation]``, drawn in that order; then a payload uniform in ``[0,
        variation * m_last]`` added at the tip (``m_last`` the last link's mass).

        Parameters
        ----------
        rng : numpy.random.Generator
            The source of the draws.
        variation : float
            Relative half-width of the ranges, in [0, 1).
        name : str, optional
            The system's name (default this arm's).

        Returns
        -------
        RigidArm
            As :meth:`scaled` returns.

        Examples
        --------
        >>> import numpy as np, controlarm
        >>> arm = controlarm.planar_arm().perturbed(np.random.default_rng(0), 0.1)
        >>> bool(np.all(np.abs(np.array(arm.arm_params.masses) - 1) <= 0.1))
        True
        """
        v = float(variation)
        if not (math.isfinite(v) and 0 <= v < 1):
            raise ValueError(f"variation must be in [0, 1), got {variation!r}")
        n = self.n_links
        factors = {label: rng.uniform(1 - v, 1 + v, n) for label in self.scalable}
        added = float(rng.uniform(0, v * self._values["m"][-1]))
        return self.scaled(**factors, payload=added, name=name)

    def _with_values(self, values: Mapping[str, np.ndarray], name: str) -> RigidArm:
        """This arm with other values: its block's functions, other defaults."""
        specs = []
        for spec in self.block.params:
            v = np.asarray(values[spec.key], dtype=float).ravel()
            spec.check(spec.key, v)
            specs.append(dataclasses.replace(spec, default=tuple(float(x) for x in v)))
        block = dataclasses.replace(self.block, name=name, params=tuple(specs))
        arm = copy.copy(self)  # the kind's own attributes (chain, limits) shared
        arm._adopt(values)
        RigidArm.__init__(arm, self.model, values, block)
        return arm

    def _adopt(self, values: Mapping[str, np.ndarray]) -> None:
        """Update what a kind keeps besides the values (the planar arm's ArmParams)."""

    def default_step(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The step a tuning problem on this arm takes unless told otherwise.

        From 0 (or the middle of a joint's range where 0 is outside it) by
        ``min(0.5, range / 4)`` per joint, upwards unless that leaves the
        range (continuous joints: 0.5); the planar arm: a unit step on every
        link from 0.

        Returns
        -------
        initial, amplitude : tuple of float
            The start pose and the step of each joint, rad (m for a prismatic joint).
        """
        lo, hi = np.asarray(self.lower, float), np.asarray(self.upper, float)
        finite = np.isfinite(lo) & np.isfinite(hi)  # continuous joints have no range
        mid = np.where(finite, 0.5 * (np.where(finite, lo, 0) + np.where(finite, hi, 0)), 0.0)
        q0 = np.where((lo <= 0) & (hi >= 0), 0.0, mid)
        span = np.where(finite, 0.25 * np.where(finite, hi - lo, 0.0), 0.5)
        amp = np.minimum(0.5, span)
        amp = np.where(q0 + amp <= hi, amp, -amp)
        return tuple(float(x) for x in q0), tuple(float(a) for a in amp)

    # -- numeric model terms ---------------------------------------------
    def _eval(self, fn: ca.Function, *args: ArrayLike, matrix: bool = False) -> np.ndarray:
        """Evaluate ``fn(*args, theta)``; one point (n,) or N points (N, n), at
        compiled speed once the function is hot (:mod:`~controlarm.arm._numeric`)."""
        return self._numeric(fn, args, matrix)

    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """Inertia matrix ``M(q)``, shape (n, n) (or (N, n, n))."""
        return self._numeric(self.model.mass_matrix, (q,), True)

    def coriolis_matrix(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Coriolis and centrifugal matrix ``C(q, qd)`` (Christoffel form), (n, n)."""
        if self.model.coriolis_matrix is None:
            raise NotImplementedError(
                "the printed model defines only the vector C(q, qd) qd; use coriolis_vector"
            )
        return self._numeric(self.model.coriolis_matrix, (q, qd), True)

    def coriolis_vector(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Coriolis and centrifugal torques ``C(q, qd) qd``, shape (n,)."""
        return self._numeric(self.model.coriolis_vector, (q, qd), False)

    def gravity(self, q: ArrayLike) -> np.ndarray:
        """Gravity torques ``g(q)``, N m, shape (n,)."""
        return self._numeric(self.model.gravity, (q,), False)

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> np.ndarray:
        """Joint accelerations ``M^-1 (tau - C qd - g - tau_f)`` (a linear solve), (n,),
        or (N, n) for arguments of shape (N, n); ``tau_f`` the smooth friction torque
        (:meth:`friction_torque`).

        Examples
        --------
        >>> import numpy as np, controlarm
        >>> arm = controlarm.planar_arm()
        >>> Q = np.zeros((1000, 3))  # 1000 states at rest, one call
        >>> qdd = arm.forward_dynamics(Q, Q, arm.gravity(np.zeros(3)))
        >>> qdd.shape, float(np.abs(qdd).max())
        ((1000, 3), 0.0)
        """
        return self._numeric(self.model.forward_dynamics, (q, qd, tau), False)

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
        """Joint torques ``M qdd + C qd + g + tau_f``, N m, shape (n,); ``tau_f`` the
        smooth friction torque (:meth:`friction_torque`)."""
        return self._numeric(self.model.inverse_dynamics, (q, qd, qdd), False)

    def friction_torque(self, qd: ArrayLike, *, form: str = "smooth") -> np.ndarray:
        """Joint friction torque ``tau_f(qd)``, N m, shape (n,) (or (N, n)).

        ``b qd`` plus, with dry friction, ``(F_c + (F_s - F_c) exp(-(qd/v_s)^2))``
        times ``tanh(qd / eps)`` (``form="smooth"``, the model's) or ``sign(qd)``
        (``form="exact"``: the sliding friction; at rest the exact friction is the
        torque that holds the joint, which only a simulation knows).

        Examples
        --------
        >>> import controlarm
        >>> p = controlarm.ArmParams(masses=[1], lengths=[0.5], inertias=[0.05], coulomb=0.8)
        >>> controlarm.planar_arm(p).friction_torque([-1.0], form="exact")
        array([-0.8])
        """
        sizes = tuple((k, v.size) for k, v in self._values.items())
        return self._eval(friction_function(sizes, self.n_links, form), qd)

    @property
    def motor_level(self) -> int:
        """What the motors add: 0 nothing, 1 the rotors' reflected inertia ``N^2 J_m``,
        2 that and the torque-speed limit (:mod:`controlarm.arm._motor`)."""
        return motor_level(self._values)

    def applied_torque(self, qd: ArrayLike, tau: ArrayLike, *, smooth: float = 0.0) -> np.ndarray:
        """The joint torque the motors give for the command ``tau`` at the speeds ``qd``, N m.

        ``clip(tau, N lo(N qd), N hi(N qd))`` with the motor's torque-speed
        line (:mod:`controlarm.arm._motor`); ``tau`` itself without a motor
        limit. ``smooth > 0``: the smooth form, for optimisers.

        Examples
        --------
        >>> import controlarm
        >>> p = controlarm.ArmParams(masses=[1], lengths=[0.5], inertias=[0.05], gear_ratio=10,
        ...                          motor_max_torque=0.5, motor_max_speed=100.0)
        >>> controlarm.planar_arm(p).applied_torque([5.0], [20.0])  # half the no-load speed
        array([2.5])
        """
        sizes = tuple((k, v.size) for k, v in self._values.items())
        return self._eval(motor_function(sizes, self.n_links, float(smooth)), qd, tau)

    def motor_current(self, tau: ArrayLike) -> np.ndarray:
        """The motor currents ``tau / (N K_t)`` that give the joint torques ``tau``, A.

        Raises
        ------
        ValueError
            When a joint's ``torque_constant`` is not known.
        """
        kt = np.asarray(self.torque_constant, float)
        if np.any(np.isnan(kt)):
            i = int(np.argmax(np.isnan(kt)))
            raise ValueError(
                f"the torque_constant of joint {i + 1} is not known; give torque_constant= "
                "(N m/A) to the arm"
            )
        gear = self._values.get("gear_ratio", np.asarray(self.gear_ratio, float))
        return np.asarray(tau, float) / (gear * kt)

    def regressor(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *, stacked: bool = False
    ) -> np.ndarray:
        """The inverse-dynamics regressor ``Y`` with ``tau = Y @ pi``.

        ``pi`` is :func:`~controlarm.arm.parameter_vector` of this arm: per link the
        ten inertial parameters about the link frame's origin, then the viscous
        friction per joint; see :func:`controlarm.arm.regressor`.

        Parameters
        ----------
        q, qd, qdd : array_like (n,) or (N, n)
            Joint positions, velocities and accelerations.
        stacked : bool
            For N points, rows stacked sample-major, ``(N n, 11 n)``.

        Returns
        -------
        ndarray (n, 11 n), (N, n, 11 n) or (N n, 11 n)
        """
        from ._regressor import regressor  # _regressor imports the arm classes

        return regressor(self, q, qd, qdd, stacked=stacked)

    def energy(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Total mechanical energy (kinetic plus potential), J; a scalar array."""
        out = self._eval(self.model.energy, q, qd)
        return out.reshape(()) if np.ndim(q) == 1 and np.ndim(qd) == 1 else out.ravel()

    def joint_positions(self, q: ArrayLike) -> np.ndarray:
        """Positions of the links, m: the planar arm's (x, y) of the end of each link,
        (2, n); a chain's origins of the moving joints, then the tip, in the base
        frame, (3, n + 1)."""
        return self._eval(self.model.joint_positions, q, matrix=True)

    def tip_jacobian(self, q: ArrayLike) -> np.ndarray:
        """Jacobian of the tip: the planar arm's of its position (x, y), (2, n); a
        chain's geometric Jacobian in the base frame, linear rows first, (6, n)."""
        return self._eval(self.model.tip_jacobian, q, matrix=True)


def _restore(
    cls: type[RigidArm],
    model: ArmModel,
    values: Mapping[str, np.ndarray],
    block: SymbolicBlock,
    state: Mapping[str, Any],
) -> RigidArm:
    """An arm from what :meth:`RigidArm.__reduce__` pickled."""
    arm = cls.__new__(cls)
    for key, value in state.items():
        setattr(arm, key, value)
    RigidArm.__init__(arm, model, values, block)
    return arm


def _factor(label: str, value: PerLink, n: int) -> np.ndarray:
    """A scale factor for every link or one per link, positive and finite."""
    try:
        f = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{label} must be a number or {n} numbers, got {value!r}") from None
    if f.ndim == 0:
        f = np.full(n, float(f))
    if f.shape != (n,):
        raise ValueError(
            f"{label} must be a number or {n} numbers (one per link), got shape {f.shape}"
        )
    if not np.all(np.isfinite(f) & (f > 0)):
        raise ValueError(f"{label} must be positive and finite, got {f.tolist()}")
    return f
