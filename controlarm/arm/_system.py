"""The arm as a python-control ``NonlinearIOSystem``."""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._typing import ArrayLike
from .._validation import did_you_mean
from ..blocks import CasadiIOSystem, SymbolicBlock
from ._lagrange import ArmModel, lagrange_model, theta_symbols
from ._paper import paper_model
from ._params import PARAM_BOUNDS, ArmParams

__all__ = ["PlanarArm", "arm_labels", "planar_arm"]

_MODELS = ("lagrange", "paper")
_PARAM_DOCS = {
    "m": "point mass at the end of each link, kg",
    "L": "link lengths, m",
    "J": "rotational inertia of each link, kg m^2",
    "b": "viscous joint friction, N m s/rad",
    "payload": "tip payload mass, kg",
    "g": "gravitational acceleration, m/s^2",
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
    parameters ``theta`` (the model's physical parameters, keyed as its derivation)."""
    n = model.n
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 2 * n)
    tau = ca.SX.sym("tau", n)
    q, qd = x[:n], x[n:]
    qdd = model.forward_dynamics(q, qd, tau, ca.vertcat(*theta.values()))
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
        theta_symbols(model.n),
        params.as_vectors(),
        name=name,
        doc=f"{model.n}-link planar arm ({model.kind} model)",
        docs=_PARAM_DOCS,
        bounds=PARAM_BOUNDS,
    )


class PlanarArm(CasadiIOSystem):
    """A serial planar arm as a ``control.NonlinearIOSystem``.

    Created by :func:`planar_arm`; see there for the signals. Besides the
    python-control interface it offers the model's terms numerically. Each
    method accepts lists or arrays of shape (n,), or (N, n) for N points at
    once, and returns numpy arrays; they use the parameters the arm was
    built with (:attr:`arm_params`).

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
    """

    def __init__(self, model: ArmModel, params: ArmParams, name: str):
        self.model = model
        self.arm_params = params
        self.n_links = model.n
        self._theta = np.concatenate(list(params.as_vectors().values()))
        super().__init__(_arm_block(model, params, name))

    @property
    def theta(self) -> np.ndarray:
        """The physical parameter vector the numeric methods pass to the model."""
        return self._theta.copy()

    # -- numeric model terms ---------------------------------------------
    def _eval(self, fn: ca.Function, *args: ArrayLike, matrix: bool = False) -> np.ndarray:
        """Evaluate ``fn(*args, theta)``; one point (n,) or N points (N, n)."""
        arrays = []
        for name, a in zip(fn.name_in()[:-1], args, strict=True):
            arr = np.asarray(a, dtype=float)
            if arr.shape[-1:] != (self.n_links,) or arr.ndim > 2:
                raise ValueError(
                    f"{name} must have shape ({self.n_links},) or (N, {self.n_links}), "
                    f"got {arr.shape}"
                )
            arrays.append(arr)
        batch = {a.shape[0] for a in arrays if a.ndim == 2}
        if len(batch) > 1:
            raise ValueError(f"batched arguments must have the same length, got {sorted(batch)}")
        nrow, ncol = fn.size1_out(0), fn.size2_out(0)
        if not batch:
            out = np.array(fn(*arrays, self._theta))
            return out if matrix else out.reshape(nrow * ncol)
        N = batch.pop()
        cols = [np.broadcast_to(a, (N, self.n_links)).T for a in arrays]
        out = np.array(fn.map(N)(*cols, np.tile(self._theta[:, None], (1, N))))
        # map concatenates the N results horizontally: (nrow, N * ncol)
        out = out.reshape(nrow, N, ncol).transpose(1, 0, 2)
        return out if matrix else out.reshape(N, nrow * ncol)

    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """Inertia matrix ``M(q)``, shape (n, n) (or (N, n, n))."""
        return self._eval(self.model.mass_matrix, q, matrix=True)

    def coriolis_matrix(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Coriolis and centrifugal matrix ``C(q, qd)`` (Christoffel form), (n, n)."""
        if self.model.coriolis_matrix is None:
            raise NotImplementedError(
                "the printed model defines only the vector C(q, qd) qd; use coriolis_vector"
            )
        return self._eval(self.model.coriolis_matrix, q, qd, matrix=True)

    def coriolis_vector(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Coriolis and centrifugal torques ``C(q, qd) qd``, shape (n,)."""
        return self._eval(self.model.coriolis_vector, q, qd)

    def gravity(self, q: ArrayLike) -> np.ndarray:
        """Gravity torques ``g(q)``, N m, shape (n,)."""
        return self._eval(self.model.gravity, q)

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> np.ndarray:
        """Joint accelerations ``M^-1 (tau - C qd - g - B qd)`` (a linear solve), (n,)."""
        return self._eval(self.model.forward_dynamics, q, qd, tau)

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
        """Joint torques ``M qdd + C qd + g + B qd``, N m, shape (n,)."""
        return self._eval(self.model.inverse_dynamics, q, qd, qdd)

    def energy(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Total mechanical energy (kinetic plus potential), J; a scalar array."""
        out = self._eval(self.model.energy, q, qd)
        return out.reshape(()) if np.ndim(q) == 1 and np.ndim(qd) == 1 else out.ravel()

    def joint_positions(self, q: ArrayLike) -> np.ndarray:
        """Positions (x, y) of the end of each link, m, shape (2, n)."""
        return self._eval(self.model.joint_positions, q, matrix=True)

    def tip_jacobian(self, q: ArrayLike) -> np.ndarray:
        """Jacobian of the tip position with respect to ``q``, shape (2, n)."""
        return self._eval(self.model.tip_jacobian, q, matrix=True)


def planar_arm(
    params: ArmParams | None = None,
    *,
    name: str = "arm",
    model: str = "lagrange",
) -> PlanarArm:
    """Create a serial planar arm as a python-control ``NonlinearIOSystem``.

    The equations of motion ``M(q) qdd + C(q, qd) qd + g(q) + B qd = tau`` are
    derived from the Lagrangian with CasADi (see :mod:`controlarm.arm`); the
    system's update function evaluates the compiled forward dynamics.

    Parameters
    ----------
    params : ArmParams, optional
        Physical parameters; default :meth:`ArmParams.paper` (Table 2).
    name : str
        System name; its parameters are keyed ``"<name>.m"``, ``"<name>.L"``,
        ``"<name>.J"``, ``"<name>.b"``, ``"<name>.payload"``, ``"<name>.g"``
        and can be changed per simulation.
    model : {"lagrange", "paper"}
        ``"lagrange"`` (default) derives the model. ``"paper"`` gives the
        paper's equations (3)-(17) exactly as printed, a model that is not
        physically valid (its inertia matrix is indefinite at ``q = 0``), kept
        only for audit and comparison; it requires 3 links and no payload.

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
        arm_model = lagrange_model(params.n_links)
    elif model == "paper":
        if params.n_links != 3:
            raise ValueError(
                f"model='paper' is the printed 3-link model; params has {params.n_links} links"
            )
        if params.payload != 0:
            raise ValueError(f"model='paper' has no payload term; got payload={params.payload}")
        arm_model = paper_model()
    else:
        raise ValueError(
            f"model must be one of {_MODELS}, got {model!r}{did_you_mean(str(model), _MODELS)}"
        )
    return PlanarArm(arm_model, params, name)
