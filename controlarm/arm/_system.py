"""The arm as a python-control ``NonlinearIOSystem``."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import casadi as ca
import numpy as np

from .._validation import did_you_mean
from ..blocks import SymbolicBlock
from ._friction import DRY_DOCS, DRY_KEYS
from ._lagrange import lagrange_model, theta_symbols
from ._model import ArmModel
from ._motor import INERTIA_KEYS, LIMIT_KEYS, MOTOR_DOCS, motor_torque
from ._paper import paper_model
from ._params import PARAM_BOUNDS, ArmParams
from ._rigid import RigidArm

__all__ = ["PlanarArm", "arm_labels", "as_arm", "planar_arm"]

_MODELS = ("lagrange", "paper")
MOTOR_KEYS = (*INERTIA_KEYS, *LIMIT_KEYS)
_KEPT_FIELDS = (
    "torque_constant", "q_min", "q_max", "qd_max", "stop_stiffness", "stop_damping",
    "rotor_inertia", "gear_ratio", "motor_max_torque", "motor_max_speed",
)  # fmt: skip
"""ArmParams fields a scaled arm keeps from its original (the block's values override
those of them that are block parameters)."""
_PARAM_DOCS = {
    "m": "point mass at the end of each link, kg",
    "L": "link lengths, m",
    "J": "rotational inertia of each link, kg m^2",
    "b": "viscous joint friction, N m s/rad",
    "payload": "tip payload mass, kg",
    "g": "gravitational acceleration, m/s^2",
    **DRY_DOCS,
    **MOTOR_DOCS,
}


def arm_labels(n: int) -> dict[str, list[str]]:
    """Signal labels of an ``n``-link arm: ``q``, ``qd``, ``tau`` lists."""
    return {
        "q": [f"q[{i}]" for i in range(n)],
        "qd": [f"qd[{i}]" for i in range(n)],
        "tau": [f"tau[{i}]" for i in range(n)],
    }


def arm_block(
    model: ArmModel,
    theta: dict[str, ca.SX],
    defaults: dict[str, np.ndarray],
    *,
    name: str,
    doc: str,
    docs: dict[str, str],
    bounds: dict[str, tuple[float, bool]],
) -> SymbolicBlock:
    """The block of an arm model: states ``q``, ``qd``, inputs ``tau``, outputs the states,
    parameters ``theta`` (the model's physical parameters, keyed as its derivation).

    With a motor limit (``theta`` has ``motor_max_torque``) the commanded ``tau`` reaches
    the joints through the exact torque-speed saturation of :func:`~._motor.motor_torque`;
    without one, as it is."""
    n = model.n
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 2 * n)
    tau = ca.SX.sym("tau", n)
    q, qd = x[:n], x[n:]
    qdd = model.forward_dynamics(q, qd, motor_torque(tau, qd, theta), ca.vertcat(*theta.values()))
    labels = arm_labels(n)
    return SymbolicBlock.from_expressions(
        name,
        t=t,
        x=x,
        u=tau,
        p=theta,
        defaults=defaults,
        xdot=ca.vertcat(qd, qdd),
        y=x,
        inputs=labels["tau"],
        outputs=labels["q"] + labels["qd"],
        states=labels["q"] + labels["qd"],
        docs=docs,
        bounds=bounds,
        doc=doc,
    )


def _arm_block(model: ArmModel, params: ArmParams, name: str) -> SymbolicBlock:
    return arm_block(
        model,
        theta_symbols(model.n, params.has_dry_friction, params.motor_level),
        params.as_vectors(),
        name=name,
        doc=f"{model.n}-link planar arm ({model.kind} model)",
        docs=_PARAM_DOCS,
        bounds=PARAM_BOUNDS,
    )


class PlanarArm(RigidArm):
    """A serial planar arm as a ``control.NonlinearIOSystem``.

    Created by :func:`planar_arm`; see there for the signals. Besides the
    python-control interface it offers the model's terms numerically
    (:class:`RigidArm`'s methods), with the parameters the arm was built
    with (:attr:`arm_params`).

    Parameters
    ----------
    model : ArmModel
        The symbolic model.
    params : ArmParams
        Physical parameters (the defaults of the block's parameters).
    name : str
        System name.

    Attributes
    ----------
    arm_params : ArmParams
        Physical parameters (the defaults of the block's parameters).
    model : ArmModel
        The symbolic model (CasADi functions of ``(..., theta)``).
    n_links : int
    lower, upper : ndarray (n,)
        Joint position limits, rad: ``q_min``, ``q_max`` (``-inf``, ``inf``: none).
    velocity_limit : ndarray (n,)
        ``qd_max``, rad/s (``inf``: none).
    effort_limit : ndarray (n,)
        The torque limit seen at the joint, ``gear_ratio * motor_max_torque``,
        N m (``inf``: none).
    gear_ratio, torque_constant, stop_stiffness, stop_damping : ndarray (n,)
        As :class:`ArmParams` has them (NaN where not given).
    """

    kind = "planar"
    scalable = ("mass", "inertia", "length")
    _kept = ("arm_params", *RigidArm._kept)
    _factor_keys = MappingProxyType({"mass": "m", "inertia": "J", "length": "L", "damping": "b"})

    def __init__(self, model: ArmModel, params: ArmParams, name: str):
        self.arm_params = params
        self._set_limits(params)
        values = params.as_vectors()
        super().__init__(model, values, _arm_block(model, params, name))

    def _set_limits(self, params: ArmParams) -> None:
        n = params.n_links

        def given(value: tuple[float, ...] | None) -> np.ndarray:
            return np.full(n, np.nan) if value is None else np.array(value, dtype=float)

        self.lower, self.upper = np.array(params.q_min), np.array(params.q_max)
        self.velocity_limit = np.array(params.qd_max)
        self.gear_ratio = np.array(params.gear_ratio)
        self.effort_limit = self.gear_ratio * np.array(params.motor_max_torque)
        self.torque_constant = given(params.torque_constant)  # type: ignore[arg-type]
        self.stop_stiffness = given(params.stop_stiffness)  # type: ignore[arg-type]
        self.stop_damping = given(params.stop_damping)  # type: ignore[arg-type]

    def _adopt(self, values: Mapping[str, np.ndarray]) -> None:
        def per_link(key: str) -> tuple[float, ...]:
            return tuple(float(v) for v in values[key])

        old = self.arm_params
        kept = {key: getattr(old, key) for key in _KEPT_FIELDS}  # not block parameters
        kept |= {key: per_link(key) for key in (*DRY_KEYS, *MOTOR_KEYS) if key in values}
        self.arm_params = ArmParams(
            masses=per_link("m"),
            lengths=per_link("L"),
            inertias=per_link("J"),
            friction=per_link("b"),
            payload=float(values["payload"][0]),
            gravity=float(values["g"][0]),
            **kept,
        )
        self._set_limits(self.arm_params)

    def default_step(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """A unit step on every link from 0, rad: the paper's experiment.

        Returns
        -------
        initial, amplitude : tuple of float
        """
        n = self.n_links
        return (0.0,) * n, (1.0,) * n


def planar_arm(
    params: ArmParams | None = None,
    *,
    name: str = "arm",
    model: str = "lagrange",
) -> PlanarArm:
    """Create a serial planar arm as a python-control ``NonlinearIOSystem``.

    The equations of motion ``M(q) qdd + C(q, qd) qd + g(q) + tau_f(qd) = tau``
    are derived from the Lagrangian with CasADi (see :mod:`controlarm.arm`);
    the system's update function evaluates the compiled forward dynamics.
    ``tau_f`` is the joint friction: ``B qd`` (viscous), plus, when
    ``params`` has dry friction (:attr:`ArmParams.has_dry_friction`), the
    smooth Coulomb and Stribeck friction (``tanh(qd / eps)`` for
    ``sign(qd)``); :func:`~controlarm.simulate` simulates such an arm by exact
    stick-slip unless told ``friction="smooth"``.

    Parameters
    ----------
    params : ArmParams, optional
        Physical parameters; default :meth:`ArmParams.paper` (Table 2).
    name : str
        System name; its parameters are keyed ``"<name>.m"``, ``"<name>.L"``,
        ``"<name>.J"``, ``"<name>.b"``, ``"<name>.payload"``, ``"<name>.g"``
        (and, with dry friction, ``"<name>.coulomb"``, ``"<name>.static"``,
        ``"<name>.stribeck_velocity"``, ``"<name>.smoothing_velocity"``)
        and can be changed per simulation.
    model : {"lagrange", "paper"}
        ``"lagrange"`` (default) derives the model. ``"paper"`` gives the
        paper's equations (3)-(17) exactly as printed, a model that is not
        physically valid (its inertia matrix is indefinite at ``q = 0``), kept
        only for audit and comparison; it requires 3 links, no payload and no
        dry friction.

    Returns
    -------
    PlanarArm
        Inputs ``tau[i]`` (N m); outputs ``q[i]`` (rad) then ``qd[i]``
        (rad/s); states ``q[i]`` then ``qd[i]``; ``i`` from 0.

    Examples
    --------
    >>> import controlarm
    >>> arm = controlarm.planar_arm()
    >>> arm.input_labels
    ['tau[0]', 'tau[1]', 'tau[2]']
    >>> arm.output_labels
    ['q[0]', 'q[1]', 'q[2]', 'qd[0]', 'qd[1]', 'qd[2]']
    >>> arm.gravity([0, 0, 0]).round(3)
    array([29.43 , 14.715,  4.905])
    """
    if params is None:
        params = ArmParams.paper()
    if not isinstance(params, ArmParams):
        raise TypeError(f"params must be an ArmParams, got {type(params).__name__}")
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    if model == "lagrange":
        arm_model = lagrange_model(params.n_links, params.has_dry_friction, params.motor_level)
    elif model == "paper":
        if params.n_links != 3:
            raise ValueError(
                f"model='paper' is the printed 3-link model; params has {params.n_links} links"
            )
        if params.payload != 0:
            raise ValueError(f"model='paper' has no payload term; got payload={params.payload}")
        if params.has_dry_friction:
            raise ValueError(
                f"model='paper' has no dry friction term; got coulomb={params.coulomb}, "
                f"static={params.static}"
            )
        if params.motor_level:
            raise ValueError(
                f"model='paper' has no motor terms; got rotor_inertia={params.rotor_inertia}, "
                f"motor_max_torque={params.motor_max_torque}"
            )
        arm_model = paper_model()
    else:
        raise ValueError(
            f"model must be one of {_MODELS}, got {model!r}{did_you_mean(str(model), _MODELS)}"
        )
    return PlanarArm(arm_model, params, name)


def as_arm(arm: RigidArm | ArmParams) -> RigidArm:
    """The arm itself, or the planar arm of an :class:`ArmParams` (named ``"arm"``).

    The one place where parameters become an arm: every function that takes
    an arm or its parameters (:data:`~controlarm._typing.ArmLike`) calls it.

    Parameters
    ----------
    arm : RigidArm or ArmParams
        Any arm (:func:`planar_arm`, :func:`~controlarm.urdf_arm`,
        :func:`~controlarm.mjcf_arm`, :meth:`RigidArm.scaled`), returned as
        it is, or a planar arm's parameters, built with :func:`planar_arm`.

    Returns
    -------
    RigidArm

    Raises
    ------
    TypeError
        For anything else, naming its type.

    Examples
    --------
    >>> from controlarm import ArmParams
    >>> from controlarm.arm import as_arm
    >>> arm = as_arm(ArmParams.paper())
    >>> arm.kind, arm.name, as_arm(arm) is arm
    ('planar', 'arm', True)
    """
    if isinstance(arm, RigidArm):
        return arm
    if isinstance(arm, ArmParams):
        return planar_arm(arm)
    raise TypeError(
        f"arm must be a PlanarArm or ArmParams, got {type(arm).__name__} "
        "(a UrdfArm is accepted too, as is any RigidArm)"
    )
