"""The identified arm and its physical parameters (with standard deviations) from a fit.

The planar arm's are the :class:`~controlarm.ArmParams` fields (``masses``,
``inertias``, ``friction`` (viscous ``b``), ``coulomb``, ``static``) plus the
torque ``offset`` per joint, which no arm model has; a chain's are per link
``mass``, ``com`` (3, in the link frame) and ``inertia`` (6: ``ixx, ixy,
ixz, iyy, iyz, izz`` about the centre of mass, as :func:`~controlarm.urdf_arm`
keys them) and the same per-joint friction. Standard deviations are the
linearisation of the map from the fitted coordinates ``x`` at the solution:
``cov_x = (J' H J)^+`` with ``J = d theta / d x`` and ``H`` the information
matrix of the base estimate; a value that moves in a direction the torques do
not determine has the standard deviation ``nan``.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from ..arm import LinkInertia, PlanarArm, RigidArm, UrdfArm, planar_arm
from ..arm._chain import SerialChain
from ..arm._motor import joint_values
from ..arm._urdf_arm import friction_values
from ._consistent import Fit

__all__ = ["chain_values", "identified_arm", "physical"]


def _std(G: np.ndarray, cov_x: np.ndarray, null: np.ndarray) -> np.ndarray:
    """Standard deviations of ``G x``; ``nan`` where a row reaches the null space."""
    var = np.einsum("ij,jk,ik->i", G, cov_x, G)
    out = np.sqrt(np.maximum(var, 0.0))
    if null.size:
        reach = np.linalg.norm(G @ null, axis=1) > 1e-6 * np.maximum(
            np.linalg.norm(G, axis=1), 1e-300
        )
        out[reach] = np.nan
    return out


def _covariance(fit: Fit, information: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``cov_x`` and an orthonormal basis of the directions of ``x`` the data do not fix."""
    F = fit.jacobian.T @ information @ fit.jacobian
    w, V = np.linalg.eigh(0.5 * (F + F.T))
    keep = w > 1e-10 * max(w.max(), 1e-300)
    cov = (V[:, keep] / w[keep]) @ V[:, keep].T
    return cov, V[:, ~keep]


def chain_values(pi: ca.SX) -> ca.SX:
    """``(m, c, I_c)`` per link (10 each: mass, centre, central inertia's 6) of ``pi``."""
    out = []
    for i in range(pi.shape[0] // 10):
        p = pi[10 * i : 10 * i + 10]
        m, h = p[0], p[1:4]
        c = h / m
        cc = ca.dot(c, c)
        Io = [p[4], p[5], p[6], p[7], p[8], p[9]]
        shift = [
            cc - c[0] ** 2,
            -c[0] * c[1],
            -c[0] * c[2],
            cc - c[1] ** 2,
            -c[1] * c[2],
            cc - c[2] ** 2,
        ]
        out.append(ca.vertcat(m, c, *(Io[k] - m * shift[k] for k in range(6))))
    return ca.vertcat(*out)


def physical(
    arm: RigidArm, fit: Fit, information: np.ndarray, n_dry: int
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The physical parameters by key and their standard deviations (module docstring)."""
    n = arm.n_links
    x_sym = fit.x_sym
    cov, null = _covariance(fit, information)
    r = fit.rotor.size
    k = x_sym.shape[0] - r - (2 + n_dry) * n
    if isinstance(arm, PlanarArm):
        keys = {"masses": slice(0, k, 2), "inertias": slice(1, k, 2)}
        G = np.eye(x_sym.shape[0])
        values = {key: fit.x[s] for key, s in keys.items()}
        stds = {key: _std(G[s], cov, null) for key, s in keys.items()}
    else:
        body = chain_values(fit.body_sym)
        fn = ca.Function("body", [x_sym], [body, ca.jacobian(body, x_sym)])
        v, G = (np.array(a) for a in fn(fit.x))
        v, s = v.ravel().reshape(n, 10), _std(G, cov, null).reshape(n, 10)
        values = {"mass": v[:, 0], "com": v[:, 1:4].ravel(), "inertia": v[:, 4:].ravel()}
        stds = {"mass": s[:, 0], "com": s[:, 1:4].ravel(), "inertia": s[:, 4:].ravel()}
    eye = np.eye(x_sym.shape[0])
    friction = {"friction": slice(k, k + n), "coulomb": slice(k + n + r, k + 2 * n + r)}
    if n_dry == 2:
        friction["static"] = slice(k + 2 * n + r, k + 3 * n + r)
    friction["offset"] = slice(k + (1 + n_dry) * n + r, k + (2 + n_dry) * n + r)
    for key, sl in friction.items():
        values[key] = fit.x[sl]
        stds[key] = _std(eye[sl], cov, null)
    if fit.jm_prior is not None:  # held at the prior where not identifiable: std nan
        values["rotor_inertia"] = fit.jm_prior.copy()
        stds["rotor_inertia"] = np.full(n, np.nan)
        values["rotor_inertia"][fit.rotor] = fit.x[k + n : k + n + r]
        stds["rotor_inertia"][fit.rotor] = _std(eye[k + n : k + n + r], cov, null)
    if n_dry == 1:
        values["static"], stds["static"] = values["coulomb"], stds["coulomb"]
    return values, stds


def identified_arm(
    arm: RigidArm, values: dict[str, np.ndarray], stribeck: np.ndarray | None
) -> RigidArm:
    """The arm with the identified values (the prior's geometry, gravity, payload,
    Stribeck and smoothing velocities where not identified); the offsets are not
    part of any arm model and are left out."""
    fc = np.maximum(values["coulomb"], 0.0)
    fs = np.maximum(values["static"], fc)
    b = np.maximum(values["friction"], 0.0)
    vs = arm.theta_values().get("stribeck_velocity") if stribeck is None else stribeck
    if isinstance(arm, PlanarArm):
        p = arm.arm_params
        params = p.replace(
            masses=tuple(float(m) for m in values["masses"]),
            inertias=tuple(float(max(J, 0.0)) for J in values["inertias"]),
            friction=tuple(b.tolist()),
            coulomb=tuple(fc.tolist()),
            static=tuple(fs.tolist()),
            stribeck_velocity=p.stribeck_velocity if vs is None else tuple(np.ravel(vs).tolist()),
        )
        if "rotor_inertia" in values:
            jm = tuple(float(max(v, 0.0)) for v in values["rotor_inertia"])
            params = params.replace(rotor_inertia=jm)
        return planar_arm(params, name=arm.name)
    if not isinstance(arm, UrdfArm):
        raise TypeError(f"arm must be a PlanarArm or a UrdfArm, got {type(arm).__name__}")
    n = arm.n_links
    bodies = []
    for i in range(n):
        c = values["com"][3 * i : 3 * i + 3]
        v = values["inertia"][6 * i : 6 * i + 6]
        Ic = np.array([[v[0], v[1], v[2]], [v[1], v[3], v[4]], [v[2], v[4], v[5]]])
        bodies.append(LinkInertia(float(values["mass"][i]), np.array(c), Ic))
    chain = dataclasses.replace(arm.chain, bodies=tuple(bodies))
    theta = arm.theta_values()
    eps = theta.get("smoothing_velocity", 0.01)
    friction = friction_values(
        chain,
        b=b,
        coulomb=fc,
        static=fs,
        stribeck_velocity=0.1 if vs is None else vs,
        smoothing_velocity=eps,
    )
    motor, joints = _motor_values(arm, chain, values)
    return UrdfArm(
        chain, theta["g"], arm.payload, arm.name, friction=friction | motor, joints=joints
    )


def _motor_values(
    arm: UrdfArm, chain: SerialChain, values: dict[str, np.ndarray]
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The prior's motors and joint limits with the identified rotor inertias (if any)."""
    theta = arm.theta_values()
    jm = values.get("rotor_inertia", theta.get("rotor_inertia", 0.0))
    kt = None if np.all(np.isnan(arm.torque_constant)) else arm.torque_constant
    return joint_values(
        chain,
        rotor_inertia=np.maximum(jm, 0.0),
        gear_ratio=arm.gear_ratio,
        torque_constant=kt,
        motor_max_torque=theta.get("motor_max_torque", np.inf),
        motor_max_speed=theta.get("motor_max_speed", np.inf),
        q_min=arm.lower,
        q_max=arm.upper,
    )
