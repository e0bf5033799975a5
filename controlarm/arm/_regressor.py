"""The inverse-dynamics regressor: ``tau = Y(q, qd, qdd) @ pi``, and the base parameters.

Inverse dynamics are linear in the inertial and friction parameters. The
parameter vector ``pi`` (:func:`parameter_vector`, named by
:func:`parameter_names`) stacks, per link ``i = 1..n``, the ten standard
inertial parameters of the body that joint ``i`` moves,

    ``m, mx, my, mz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz``

(``link{i}.m`` ... ``link{i}.Izz``), then the viscous friction of every joint
(``joint{i}.b``), then, for an arm with rotor inertia or when asked
(``rotor_inertia=True``), the rotor inertia ``J_m`` of every joint
(``joint{i}.rotor_inertia``, kg m^2 motor side: the arm's ``rotor_inertia``),
whose column is ``N_i^2 qdd_i`` on joint ``i`` (:mod:`controlarm.arm._motor`:
the reflected inertia ``N^2 J_m`` on the mass matrix's diagonal; the gear
ratio ``N`` is kinematic data, as the lengths).

``(mx, my, mz) = m c`` is the first moment, ``c`` the centre of mass;
``Ixx ... Izz`` are the entries of the inertia tensor about the **origin of the
link frame** (not the centre of mass), ``Io = Ic + m (c'c 1 - c c')``, with
the tensor's own signs (``Ixy = -∫ x y dm``, as URDF and Pinocchio write it).
Everything is in the link frame:

* a chain (:func:`~controlarm.urdf_arm`, :func:`~controlarm.mjcf_arm`): the
  joint frame of joint ``i``, which is the frame of the body it moves (the
  URDF child link, fixed children merged), as Pinocchio's
  ``Inertia.toDynamicParameters`` (whose order is ``Ixx, Ixy, Iyy, Ixz, Iyz,
  Izz``: a permutation of ours);
* the planar arm (:func:`~controlarm.planar_arm`): origin at joint ``i``, ``x``
  along link ``i``, ``z`` normal to the plane. Link ``i`` is a body of mass
  ``m_i``, centre of mass at its end ``(L_i, 0, 0)``, central inertia
  ``diag(J_i / 2, J_i / 2, J_i)`` (``J_i`` about the normal, as a thin lamina
  in the plane: a physically consistent body). Only ``m, mx, my, Izz`` enter
  planar dynamics; the other six columns of ``Y`` are zero.

The tip payload, a point mass fixed to the last link, is added to the last
link's parameters. Gravity (and the planar arm's lengths, the gear ratios)
are kinematic data, not parameters: ``Y`` depends on them. A motor's torque
limit does not enter the inverse dynamics (it saturates the command) and is
ignored here.

``Y`` is the Jacobian in ``pi`` (exact: the dynamics are linear in it) of
the inverse dynamics derived in CasADi with ``pi`` as symbols: a chain's by
Featherstone's recursive Newton-Euler algorithm
(:func:`~controlarm.arm._spatial.rnea`) on spatial inertias written from
``pi``, the planar arm's from the Lagrangian of its bodies. It is built once
per model and runs in CasADi's virtual machine. :func:`base_parameters`
finds the combinations that torques determine (the identifiable ones).
"""

from __future__ import annotations

import functools
import weakref
from collections.abc import Sequence

import casadi as ca
import numpy as np
import scipy.linalg

from .._typing import ArmLike, ArrayLike
from ._base import BaseParameters
from ._compiled import Compiled, evaluate
from ._model import ArmModel
from ._motor import INERTIA_KEYS, LIMIT_KEYS
from ._rigid import RigidArm
from ._spatial import Inertia, rnea
from ._system import PlanarArm, as_arm
from ._urdf_arm import UrdfArm

__all__ = ["BaseParameters", "base_parameters", "parameter_names", "parameter_vector", "regressor"]

LINK_PARAMETERS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")
"""The ten inertial parameters of one link, in the order of ``pi``."""

_TENSOR = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # Ixx Ixy Ixz Iyy Iyz Izz
_MOTOR = frozenset(INERTIA_KEYS + LIMIT_KEYS)  # limits: not in the inverse dynamics
_MODELLED = {
    "planar": frozenset({"m", "L", "J", "b", "payload", "g"}) | _MOTOR,
    "chain": frozenset({"m", "c", "I", "b", "payload", "g"}) | _MOTOR,
}
_CHAIN_FUNCTIONS: weakref.WeakKeyDictionary[ArmModel, dict[bool, Compiled]] = (
    weakref.WeakKeyDictionary()
)


# -- the symbolic regressors ------------------------------------------------
def _spatial_inertia(p: ca.SX) -> Inertia:
    """``(m, h, Io)`` from one link's ten parameters."""
    rows = ((4, 5, 6), (5, 7, 8), (6, 8, 9))
    return p[0], p[1:4], ca.vertcat(*(ca.horzcat(*(p[k] for k in row)) for row in rows))


def _function(
    q: ca.SX, qd: ca.SX, qdd: ca.SX, pi: ca.SX, geometry: ca.SX, tau: ca.SX, rotor: bool
) -> Compiled:
    """``(q, qd, qdd, geometry) -> Y = d tau / d pi``: exact, ``tau`` is linear in ``pi``.
    With ``rotor``, ``pi`` gains ``J_m`` (n) and ``geometry`` the gear ratios ``N`` (n):
    ``tau += N^2 J_m qdd``."""
    n = q.shape[0]
    if rotor:
        jm, gear = ca.SX.sym("rotor_inertia", n), ca.SX.sym("gear_ratio", n)
        tau, pi, geometry = (
            tau + gear**2 * jm * qdd,
            ca.vertcat(pi, jm),
            ca.vertcat(geometry, gear),
        )
    Y = ca.densify(ca.jacobian(tau, pi))
    names = ["q", "qd", "qdd", "geometry"]
    return Compiled(ca.Function("regressor", [q, qd, qdd, geometry], [Y], names, ["Y"]))


@functools.lru_cache(maxsize=16)
def _planar_function(n: int, rotor: bool) -> Compiled:
    """The planar arm's regressor; ``geometry`` is ``(L_1..L_n, g)``.

    Link ``i``'s body, frame origin ``o`` at joint ``i`` moving with ``v``,
    absolute angle ``phi`` (rotation ``R``) and rate ``w``, ``h = (mx, my)``:
    ``T = 1/2 m v'v + w v . (z x R h) + 1/2 Izz w^2`` and ``V = g (m o_y + (R h)_y)``;
    ``tau = d/dt dT/dqd - dT/dq + dV/dq + b qd``.
    """
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    pi = ca.SX.sym("pi", 11 * n)
    L, g = ca.SX.sym("L", n), ca.SX.sym("g")
    kinetic = potential = phi = omega = ox = oy = ca.SX(0)
    for i in range(n):
        m, hx, hy, izz = (pi[10 * i + k] for k in (0, 1, 2, 9))
        phi, omega = phi + q[i], omega + qd[i]
        c, s = ca.cos(phi), ca.sin(phi)
        wx, wy = c * hx - s * hy, s * hx + c * hy  # R h in the base frame
        vx, vy = ca.jtimes(ox, q, qd), ca.jtimes(oy, q, qd)
        # 1/2 sum dm |v + w z x r|^2, r = R s: the cross term is w v . (z x R h)
        kinetic += 0.5 * m * (vx**2 + vy**2) + omega * (vy * wx - vx * wy) + 0.5 * izz * omega**2
        potential += g * (m * oy + wy)
        ox, oy = ox + L[i] * c, oy + L[i] * s
    p = ca.gradient(kinetic, qd)  # = M qd
    tau = ca.jtimes(p, q, qd) + ca.jtimes(p, qd, qdd) - ca.gradient(kinetic, q)
    tau += ca.gradient(potential, q) + pi[10 * n :] * qd
    return _function(q, qd, qdd, pi, ca.vertcat(L, g), tau, rotor)


def _chain_function(arm: UrdfArm, rotor: bool) -> Compiled:
    """A chain's regressor (RNEA on spatial inertias written from ``pi``); ``geometry``
    is the gravity vector. Compiled once per model (arms of one model share it)."""
    cached = _CHAIN_FUNCTIONS.setdefault(arm.model, {})
    if rotor in cached:
        return cached[rotor]
    n = arm.n_links
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    pi, g = ca.SX.sym("pi", 11 * n), ca.SX.sym("g", 3)
    inertias = [_spatial_inertia(pi[10 * i : 10 * i + 10]) for i in range(n)]
    tau = rnea(arm.chain.joints, inertias, q, qd, qdd, g) + pi[10 * n :] * qd
    fn = cached[rotor] = _function(q, qd, qdd, pi, g, tau, rotor)
    return fn


def has_rotor(arm: RigidArm, rotor_inertia: bool | None) -> bool:
    """Whether ``pi`` has the rotor inertias: ``rotor_inertia``, or (None) whether the arm
    has rotor inertia; ``ValueError`` for False on an arm that has it."""
    jm = arm.theta_values().get("rotor_inertia")
    has = jm is not None and bool(np.any(jm > 0))
    if rotor_inertia is None:
        return has
    if not isinstance(rotor_inertia, bool | np.bool_):
        raise TypeError(f"rotor_inertia must be True, False or None, got {rotor_inertia!r}")
    if jm is not None and has and not rotor_inertia:
        raise ValueError(
            f"rotor_inertia=False, but arm {arm.name!r} has rotor_inertia={jm.tolist()}: its "
            "torques need the rotor inertia columns (rotor_inertia=True or None)"
        )
    return bool(rotor_inertia)


def _structure(arm: RigidArm, rotor_inertia: bool | None = None) -> tuple[Compiled, np.ndarray]:
    """The arm's regressor function and its geometry; the arm's model checked."""
    values = arm.theta_values()
    rotor = has_rotor(arm, rotor_inertia)
    if isinstance(arm, PlanarArm):
        if arm.model.kind != "lagrange":
            raise ValueError(
                f"the regressor needs a mechanical model; arm {arm.name!r} has model="
                f"{arm.model.kind!r} (the printed equations, no rigid body's): use 'lagrange'"
            )
        fn, geometry = (
            _planar_function(arm.n_links, rotor),
            np.concatenate([values["L"], values["g"]]),
        )
    elif isinstance(arm, UrdfArm):
        fn, geometry = _chain_function(arm, rotor), values["g"]
    else:
        raise TypeError(f"arm must be a PlanarArm or a UrdfArm, got {type(arm).__name__}")
    extra = sorted(k for k, v in values.items() if k not in _MODELLED[arm.kind] and np.any(v))
    if extra:
        raise NotImplementedError(
            f"the regressor models only {', '.join(sorted(_MODELLED[arm.kind] - _MOTOR))} and "
            f"the motors (yet); arm {arm.name!r} also has "
            f"{', '.join(f'{k}={values[k].tolist()}' for k in extra)}"
        )
    if rotor:
        gear = values.get("gear_ratio", np.asarray(arm.gear_ratio, float))
        geometry = np.concatenate([geometry, gear])
    return fn, geometry


# -- the parameters -----------------------------------------------------------
def parameter_names(arm: ArmLike, *, rotor_inertia: bool | None = None) -> tuple[str, ...]:
    """Names of the entries of ``pi``, in order.

    Parameters
    ----------
    arm : RigidArm or ArmParams
        A planar arm (or its parameters) or a chain.
    rotor_inertia : bool, optional
        Whether ``pi`` has the rotor inertias ``joint{i}.rotor_inertia``
        (default None: when the arm has rotor inertia; False for an arm that
        has it is a ``ValueError``).

    Returns
    -------
    tuple of str
        ``"link1.m", "link1.mx", ..., "link1.Izz"`` (:data:`LINK_PARAMETERS`),
        ``link2`` ... ``link{n}``, then ``"joint1.b"`` ... ``"joint{n}.b"``:
        ``11 n`` names; then, with rotor inertia, ``"joint1.rotor_inertia"``
        ... (``12 n``). ``link{i}`` is the body joint ``i`` moves (1-based, in
        chain order; a chain's own names are ``arm.link_names``).

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.arm import parameter_names
    >>> names = parameter_names(controlarm.planar_arm())
    >>> len(names), names[:3], names[-1]
    (33, ('link1.m', 'link1.mx', 'link1.my'), 'joint3.b')
    """
    arm = as_arm(arm)
    n = arm.n_links
    links = [f"link{i + 1}.{p}" for i in range(n) for p in LINK_PARAMETERS]
    rotors = (
        [f"joint{i + 1}.rotor_inertia" for i in range(n)] if has_rotor(arm, rotor_inertia) else []
    )
    return (*links, *(f"joint{i + 1}.b" for i in range(n)), *rotors)


def _about_origin(m: float, c: np.ndarray, Ic: np.ndarray) -> np.ndarray:
    """The ten parameters of a body of mass ``m``, centre ``c``, central inertia ``Ic``."""
    Io = Ic + m * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([m, *(m * c), *(Io[i, j] for i, j in _TENSOR)])


def parameter_vector(arm: ArmLike, *, rotor_inertia: bool | None = None) -> np.ndarray:
    """The arm's own ``pi``: ``regressor(arm, q, qd, qdd) @ pi`` is its inverse dynamics.

    Parameters
    ----------
    arm : RigidArm or ArmParams
        A planar arm (or its parameters) or a chain.
    rotor_inertia : bool, optional
        Whether ``pi`` has the rotor inertias ``joint{i}.rotor_inertia``
        (default None: when the arm has rotor inertia; False for an arm that
        has it is a ``ValueError``).

    Returns
    -------
    ndarray (11 n,) or (12 n,)
        Per link the ten inertial parameters about the link frame's origin
        (see :mod:`controlarm.arm._regressor` for the frames), the payload
        added to the last link's; then the viscous friction ``b`` per joint;
        then, with rotor inertia, ``J_m`` per joint (0 where the arm has none).
        For the planar arm, link ``i`` is ``(m, m L, 0, 0, J/2, 0, 0, J/2 + m
        L^2, 0, J + m L^2)``: mass ``m_i`` at the link end, central inertia
        ``diag(J/2, J/2, J)``.

    Raises
    ------
    ValueError
        For the printed paper model (``model="paper"``): no rigid body's.
    NotImplementedError
        For an arm with other non-zero model terms than masses, inertias,
        centres of mass, lengths, viscous friction, payload, gravity and motors.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.arm import parameter_vector
    >>> parameter_vector(controlarm.planar_arm())[:10]
    array([1.  , 0.5 , 0.  , 0.  , 0.25, 0.  , 0.  , 0.5 , 0.  , 0.75])
    """
    arm = as_arm(arm)
    _structure(arm, rotor_inertia)
    v = arm.theta_values()
    n = arm.n_links
    rotors = [v.get("rotor_inertia", np.zeros(n))] if has_rotor(arm, rotor_inertia) else []
    links = []
    for i in range(n):
        last = i == n - 1
        if isinstance(arm, PlanarArm):
            m = v["m"][i] + (v["payload"][0] if last else 0.0)
            J = v["J"][i]
            c, Ic = np.array([v["L"][i], 0.0, 0.0]), np.diag([J / 2, J / 2, J])
            links.append(_about_origin(m, c, Ic))
            continue
        Ic = np.zeros((3, 3))
        for k, (r, s) in enumerate(_TENSOR):
            Ic[r, s] = Ic[s, r] = v["I"][6 * i + k]
        link = _about_origin(v["m"][i], v["c"][3 * i : 3 * i + 3], Ic)
        if last:  # the payload: a point mass at the tip link's origin
            tip = np.asarray(arm.chain.tip_offset, dtype=float)[:3, 3]
            link = link + _about_origin(v["payload"][0], tip, np.zeros((3, 3)))
        links.append(link)
    return np.concatenate([*links, v["b"], *rotors])


def regressor(
    arm: ArmLike,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    *,
    stacked: bool = False,
    rotor_inertia: bool | None = None,
) -> np.ndarray:
    """The regressor ``Y`` with ``tau = Y @ pi`` (``pi`` as :func:`parameter_vector`).

    Parameters
    ----------
    arm : RigidArm or ArmParams
        A planar arm (or its parameters) or a chain; ``Y`` depends on its
        geometry and gravity, not on its inertial parameters.
    q, qd, qdd : array_like (n,) or (N, n)
        Joint positions (rad, or m for a prismatic joint), velocities and
        accelerations; one point, or N points (a (n,) argument is repeated).
    stacked : bool
        For N points, return the rows stacked, ``(N n, p)``, sample-major
        (row ``k n + i`` is joint ``i`` at sample ``k``, matching
        ``tau.reshape(-1)`` of torques ``tau`` (N, n)), as identification
        stacks them. Default: ``(N, n, p)``; ``p`` is ``11 n`` (``12 n`` with
        rotor inertia).
    rotor_inertia : bool, optional
        Whether ``pi`` has the rotor inertias ``joint{i}.rotor_inertia``
        (default None: when the arm has rotor inertia; False for an arm that
        has it is a ``ValueError``).

    Returns
    -------
    ndarray (n, p), (N, n, p) or (N n, p)
        Column ``j`` is the torque per unit ``pi[j]`` (:func:`parameter_names`).

    Raises
    ------
    ValueError
        For an argument of the wrong shape or not finite, naming it.

    Examples
    --------
    >>> import numpy as np, controlarm
    >>> from controlarm.arm import parameter_vector, regressor
    >>> arm = controlarm.planar_arm()
    >>> q, qd, qdd = [0.1, 0.2, 0.3], [1.0, -1.0, 0.5], [0.0, 2.0, 1.0]
    >>> tau = regressor(arm, q, qd, qdd) @ parameter_vector(arm)
    >>> bool(np.allclose(tau, arm.inverse_dynamics(q, qd, qdd)))
    True
    """
    arm = as_arm(arm)
    fn, geometry = _structure(arm, rotor_inertia)
    named = [("q", q), ("qd", qd), ("qdd", qdd)]
    return evaluate(fn, arm.n_links, named, [geometry], stacked)


# -- base parameters -------------------------------------------------------------
def _random_states(
    arm: RigidArm, samples: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions uniform within the joint limits (or ``[-pi, pi]``); rates N(0, 1)."""
    shape = (samples, arm.n_links)
    lo = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    hi = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    return rng.uniform(lo, hi, shape), rng.standard_normal(shape), rng.standard_normal(shape)


def _grouping(names: Sequence[str], j: int, coefficients: np.ndarray, dep: np.ndarray) -> str:
    """``"link2.mx + 0.5*link3.m"``: base parameter ``names[j]`` and its dependent terms."""
    out = names[j]
    for c, k in zip(coefficients, dep, strict=True):
        if c != 0:
            sign, size = "-" if c < 0 else "+", f"{abs(c):.6g}"
            out += f" {sign} {names[k]}" if size == "1" else f" {sign} {size}*{names[k]}"
    return out


def _check_options(samples: int, seed: int, rtol: float, p: int, n: int) -> None:
    for name, value in (("samples", samples), ("seed", seed)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise TypeError(f"{name} must be an integer, got {value!r}")
    if samples * n < p:
        raise ValueError(f"samples must be at least {-(-p // n)} ({p} parameters), got {samples}")
    if not (isinstance(rtol, float | int) and 0 < rtol < 1):
        raise ValueError(f"rtol must be a number in (0, 1), got {rtol!r}")


def _dependencies(
    W: np.ndarray, rtol: float, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Independent and dependent columns of ``W`` (ascending), ``K`` with
    ``W[:, dep] = W[:, indep] @ K``, and the pivoted QR's relative diagonal."""
    _, R, perm = scipy.linalg.qr(W, mode="economic", pivoting=True)
    diagonal = np.abs(np.diag(R)) / abs(R[0, 0])
    rank = int(np.sum(diagonal > rtol))
    # which column of a dependent group stands for it: the first in a fixed order (links
    # from the base; inertia, first moment, then the mass, which regroups into the links
    # before), by an unpivoted QR, not the draw's largest; the pivoted choice if it differs
    own = np.array([4, 5, 6, 7, 8, 9, 1, 2, 3, 0])  # then b, rotor inertia
    order = np.concatenate([*(10 * i + own for i in range(n)), np.arange(10 * n, W.shape[1])])
    kept = order[np.abs(np.diag(scipy.linalg.qr(W[:, order], mode="r")[0])) > rtol * abs(R[0, 0])]
    indep = np.sort(kept if kept.size == rank else perm[:rank])
    dep = np.setdiff1d(np.arange(W.shape[1]), indep)
    K = scipy.linalg.lstsq(W[:, indep], W[:, dep])[0]
    norms = np.linalg.norm(W, axis=0)
    # a term that builds less than 1e-9 of its dependent column is round-off
    share = np.abs(K) * norms[indep][:, None] / np.maximum(norms[dep], 1e-300)[None, :]
    K = np.where((share < 1e-9) | (norms[dep] <= rtol * norms.max())[None, :], 0.0, K)
    return indep, dep, K, diagonal


def base_parameters(
    arm: ArmLike,
    *,
    samples: int = 100,
    seed: int = 0,
    rtol: float = 1e-8,
    rotor_inertia: bool | None = None,
) -> BaseParameters:
    """The identifiable (base) parameters of an arm, by QR with column pivoting.

    The regressor ``W`` is stacked at ``samples`` random states (positions
    uniform within the joint limits, or ``[-pi, pi]``; rates standard
    normal) and factorised ``W P = Q R`` with column pivoting
    (:func:`scipy.linalg.qr`): the rank counts ``|R_jj| > rtol |R_00|``; the
    gap, typically ``1e-16`` against ``1e-2`` (:attr:`~BaseParameters.diagonal`),
    is its margin. Which column of a dependent group stands for it is fixed,
    not the draw's largest: the first, links from the base and in each its
    inertia, first moment, then mass, that an unpivoted QR in that order
    finds independent with the same threshold (Gautier's choice; if that
    count differs from the rank, the pivoted columns), then the viscous
    friction and the rotor inertias (a rotor whose column a link's inertia
    already gives, typically the first joint's, groups with that link:
    ``link1.Izz + joint1.rotor_inertia``). ``K`` solves ``W[:, D]
    = W[:, I] K`` (terms under ``1e-9`` of their column set to zero).

    Parameters
    ----------
    arm : RigidArm or ArmParams
        A planar arm (or its parameters) or a chain. The grouping depends on
        its geometry (lengths, joint axes and offsets) and gravity.
    samples : int
        Number of random states; ``samples * n`` must be at least ``11 n``
        (``12 n``).
    seed : int
        Seed of :func:`numpy.random.default_rng` for the states.
    rtol : float
        Relative rank tolerance, in (0, 1).
    rotor_inertia : bool, optional
        Whether ``pi`` has the rotor inertias (:func:`parameter_names`).

    Returns
    -------
    BaseParameters
        Frozen: indices, ``K``, ``pi_base = mapping @ pi``, names, the base regressor.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.arm import base_parameters
    >>> base = base_parameters(controlarm.planar_arm())
    >>> base.rank  # (mx, my, Izz) per link, grouped with the masses beyond; 3 frictions
    12
    """
    arm = as_arm(arm)
    fn, geometry = _structure(arm, rotor_inertia)
    names = parameter_names(arm, rotor_inertia=rotor_inertia)
    p, n = len(names), arm.n_links
    _check_options(samples, seed, rtol, p, n)
    states = _random_states(arm, samples, np.random.default_rng(seed))
    W = regressor(arm, *states, stacked=True, rotor_inertia=rotor_inertia)
    indep, dep, K, diagonal = _dependencies(W, rtol, n)
    mapping = np.eye(p)[indep]
    mapping[:, dep] = K
    no_effect = dep[~np.any(K != 0, axis=0)]
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    Yb = ca.densify(fn.fn(q, qd, qdd, ca.DM(geometry))[:, indep.tolist()])
    base_fn = ca.Function("base_regressor", [q, qd, qdd], [Yb], ["q", "qd", "qdd"], ["Y"])
    for a in (indep, dep, no_effect, K, mapping, diagonal):  # frozen values
        a.setflags(write=False)
    return BaseParameters(
        names=tuple(_grouping(names, j, K[r], dep) for r, j in enumerate(indep)),
        parameter_names=names,
        independent=indep,
        dependent=dep,
        no_effect=no_effect,
        K=K,
        mapping=mapping,
        rank=int(indep.size),
        rtol=float(rtol),
        diagonal=diagonal,
        samples=int(samples),
        seed=int(seed),
        function=base_fn,
        n_links=n,
    )
