"""The inverse-dynamics regressor: ``tau = Y(q, qd, qdd) @ pi``, and the base parameters.

Inverse dynamics are linear in the inertial and friction parameters. The
parameter vector ``pi`` (:func:`parameter_vector`, named by
:func:`parameter_names`) stacks, per link ``i = 1..n``, the ten standard
inertial parameters of the body that joint ``i`` moves,

    ``m, mx, my, mz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz``

(``link{i}.m`` ... ``link{i}.Izz``), then the viscous friction of every joint
(``joint{i}.b``). ``(mx, my, mz) = m c`` is the first moment, ``c`` the
centre of mass; ``Ixx ... Izz`` are the entries of the inertia tensor about
the **origin of the link frame** (not the centre of mass), ``Io = Ic + m
(c'c 1 - c c')``, with the tensor's own signs (``Ixy = -∫ x y dm``, as URDF
and Pinocchio write it). Everything is in the link frame:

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
link's parameters. Gravity (and the planar arm's lengths) are kinematic data,
not parameters: ``Y`` depends on them.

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
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg

from .._typing import ArmLike, ArrayLike
from ._model import ArmModel
from ._rigid import RigidArm
from ._spatial import Inertia, rnea
from ._system import PlanarArm, as_arm
from ._urdf_arm import UrdfArm

__all__ = ["BaseParameters", "base_parameters", "parameter_names", "parameter_vector", "regressor"]

LINK_PARAMETERS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")
"""The ten inertial parameters of one link, in the order of ``pi``."""

_TENSOR = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # Ixx Ixy Ixz Iyy Iyz Izz
_MODELLED = {
    "planar": frozenset({"m", "L", "J", "b", "payload", "g"}),
    "chain": frozenset({"m", "c", "I", "b", "payload", "g"}),
}
_CHAIN_FUNCTIONS: weakref.WeakKeyDictionary[ArmModel, _Compiled] = weakref.WeakKeyDictionary()


# -- the symbolic regressors ------------------------------------------------
def _spatial_inertia(p: ca.SX) -> Inertia:
    """``(m, h, Io)`` from one link's ten parameters."""
    rows = ((4, 5, 6), (5, 7, 8), (6, 8, 9))
    return p[0], p[1:4], ca.vertcat(*(ca.horzcat(*(p[k] for k in row)) for row in rows))


def _function(
    q: ca.SX, qd: ca.SX, qdd: ca.SX, pi: ca.SX, geometry: ca.SX, tau: ca.SX
) -> _Compiled:
    """``(q, qd, qdd, geometry) -> Y = d tau / d pi``: exact, ``tau`` is linear in ``pi``."""
    Y = ca.densify(ca.jacobian(tau, pi))
    names = ["q", "qd", "qdd", "geometry"]
    return _Compiled(ca.Function("regressor", [q, qd, qdd, geometry], [Y], names, ["Y"]))


@functools.lru_cache(maxsize=16)
def _planar_function(n: int) -> _Compiled:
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
    return _function(q, qd, qdd, pi, ca.vertcat(L, g), tau)


def _chain_function(arm: UrdfArm) -> _Compiled:
    """A chain's regressor (RNEA on spatial inertias written from ``pi``); ``geometry``
    is the gravity vector. Compiled once per model (arms of one model share it)."""
    cached = _CHAIN_FUNCTIONS.get(arm.model)
    if cached is not None:
        return cached
    n = arm.n_links
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    pi, g = ca.SX.sym("pi", 11 * n), ca.SX.sym("g", 3)
    inertias = [_spatial_inertia(pi[10 * i : 10 * i + 10]) for i in range(n)]
    tau = rnea(arm.chain.joints, inertias, q, qd, qdd, g) + pi[10 * n :] * qd
    fn = _CHAIN_FUNCTIONS[arm.model] = _function(q, qd, qdd, pi, g, tau)
    return fn


def _structure(arm: RigidArm) -> tuple[_Compiled, np.ndarray]:
    """The arm's regressor function and its geometry; the arm's model checked."""
    values = arm.theta_values()
    if isinstance(arm, PlanarArm):
        if arm.model.kind != "lagrange":
            raise ValueError(
                f"the regressor needs a mechanical model; arm {arm.name!r} has model="
                f"{arm.model.kind!r} (the printed equations, no rigid body's): use 'lagrange'"
            )
        fn, geometry = _planar_function(arm.n_links), np.concatenate([values["L"], values["g"]])
    elif isinstance(arm, UrdfArm):
        fn, geometry = _chain_function(arm), values["g"]
    else:
        raise TypeError(f"arm must be a PlanarArm or a UrdfArm, got {type(arm).__name__}")
    extra = sorted(k for k, v in values.items() if k not in _MODELLED[arm.kind] and np.any(v))
    if extra:
        raise NotImplementedError(
            f"the regressor models only {', '.join(sorted(_MODELLED[arm.kind]))} (yet); arm "
            f"{arm.name!r} also has {', '.join(f'{k}={values[k].tolist()}' for k in extra)}"
        )
    return fn, geometry


# -- the parameters -----------------------------------------------------------
def parameter_names(arm: ArmLike) -> tuple[str, ...]:
    """Names of the entries of ``pi``, in order.

    Parameters
    ----------
    arm : RigidArm or ArmParams
        A planar arm (or its parameters) or a chain.

    Returns
    -------
    tuple of str
        ``"link1.m", "link1.mx", ..., "link1.Izz"`` (:data:`LINK_PARAMETERS`),
        ``link2`` ... ``link{n}``, then ``"joint1.b"`` ... ``"joint{n}.b"``:
        ``11 n`` names. ``link{i}`` is the body joint ``i`` moves (1-based, in
        chain order; a chain's own names are ``arm.link_names``).

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.arm import parameter_names
    >>> names = parameter_names(controlarm.planar_arm())
    >>> len(names), names[:3], names[-1]
    (33, ('link1.m', 'link1.mx', 'link1.my'), 'joint3.b')
    """
    n = as_arm(arm).n_links
    links = [f"link{i + 1}.{p}" for i in range(n) for p in LINK_PARAMETERS]
    return (*links, *(f"joint{i + 1}.b" for i in range(n)))


def _about_origin(m: float, c: np.ndarray, Ic: np.ndarray) -> np.ndarray:
    """The ten parameters of a body of mass ``m``, centre ``c``, central inertia ``Ic``."""
    Io = Ic + m * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([m, *(m * c), *(Io[i, j] for i, j in _TENSOR)])


def parameter_vector(arm: ArmLike) -> np.ndarray:
    """The arm's own ``pi``: ``regressor(arm, q, qd, qdd) @ pi`` is its inverse dynamics.

    Parameters
    ----------
    arm : RigidArm or ArmParams
        A planar arm (or its parameters) or a chain.

    Returns
    -------
    ndarray (11 n,)
        Per link the ten inertial parameters about the link frame's origin
        (see :mod:`controlarm.arm._regressor` for the frames), the payload
        added to the last link's; then the viscous friction ``b`` per joint.
        For the planar arm, link ``i`` is ``(m, m L, 0, 0, J/2, 0, 0, J/2 + m
        L^2, 0, J + m L^2)``: mass ``m_i`` at the link end, central inertia
        ``diag(J/2, J/2, J)``.

    Raises
    ------
    ValueError
        For the printed paper model (``model="paper"``): no rigid body's.
    NotImplementedError
        For an arm with other non-zero model terms than masses, inertias,
        centres of mass, lengths, viscous friction, payload and gravity.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.arm import parameter_vector
    >>> parameter_vector(controlarm.planar_arm())[:10]
    array([1.  , 0.5 , 0.  , 0.  , 0.25, 0.  , 0.  , 0.5 , 0.  , 0.75])
    """
    arm = as_arm(arm)
    _structure(arm)
    v = arm.theta_values()
    n = arm.n_links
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
    return np.concatenate([*links, v["b"]])


# -- evaluation ----------------------------------------------------------------
_CHUNK = 256  # samples per call of a mapped function: larger maps take long to build


class _Compiled:
    """A regressor with a dense output, evaluated in numpy memory (``Function.buffer``:
    CasADi's conversions from and to numpy cost more than the evaluation), batches by
    ``fn.map(size)``, ``size`` a power of two up to :data:`_CHUNK`, each built once."""

    def __init__(self, fn: ca.Function):
        self.fn = fn  # its output dense
        self._maps: dict[int, ca.Function] = {}

    def __call__(self, args: Sequence[np.ndarray]) -> np.ndarray:
        """``Y`` at ``N`` samples, ``(N, n, p)``, from arguments of shape ``(N, k_i)``."""
        N = args[0].shape[0]
        n, p = self.fn.size1_out(0), self.fn.size2_out(0)
        size = min(_CHUNK, 1 << max(N - 1, 0).bit_length())
        fn = self._maps.get(size)
        if fn is None:
            fn = self._maps[size] = self.fn if size == 1 else self.fn.map(size)
        total = -(-N // size) * size  # the last chunk filled up with the last sample
        rows = [np.concatenate([a, np.repeat(a[-1:], total - N, 0)]) for a in args]
        out = np.empty((total, p, n))  # column-major n x p per sample
        buffer, evaluate = fn.buffer()
        for start in range(0, total, size):
            chunk = [np.ascontiguousarray(a[start : start + size], float) for a in rows]
            res = out[start : start + size]
            # chunk and res live until evaluate() returns; CasADi's wrapper gives the size
            for i, a in enumerate(chunk):
                buffer.set_arg(i, a.reshape(-1).data)  # type: ignore[call-arg]
            buffer.set_res(0, res.reshape(-1).data)  # type: ignore[call-arg]
            evaluate()
        return out[:N].transpose(0, 2, 1)


def _evaluate(
    fn: _Compiled,
    n: int,
    args: Sequence[tuple[str, ArrayLike]],
    constants: Sequence[np.ndarray],
    stacked: bool,
) -> np.ndarray:
    """``fn(*args, *constants)`` at one point (n,) or N points (N, n), as
    :func:`regressor` returns it; ``constants`` are the same at every point."""
    arrays = []
    for name, a in args:
        arr = np.asarray(a, dtype=float)
        if arr.shape[-1:] != (n,) or arr.ndim > 2:
            raise ValueError(f"{name} must have shape ({n},) or (N, {n}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite, got {arr.tolist()!r:.200}")
        arrays.append(arr)
    batch = {a.shape[0] for a in arrays if a.ndim == 2}
    if len(batch) > 1:
        raise ValueError(f"q, qd and qdd must have the same length N, got {sorted(batch)}")
    if not batch:
        return fn([a[None, :] for a in arrays] + [np.ravel(c)[None, :] for c in constants])[0]
    N = batch.pop()
    rows = [np.broadcast_to(a, (N, n)) for a in arrays]
    rows += [np.broadcast_to(np.ravel(c), (N, np.size(c))) for c in constants]
    out = fn(rows)
    return out.reshape(N * n, -1) if stacked else out


def regressor(
    arm: ArmLike, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *, stacked: bool = False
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
        For N points, return the rows stacked, ``(N n, 11 n)``, sample-major
        (row ``k n + i`` is joint ``i`` at sample ``k``, matching
        ``tau.reshape(-1)`` of torques ``tau`` (N, n)), as identification
        stacks them. Default: ``(N, n, 11 n)``.

    Returns
    -------
    ndarray (n, 11 n), (N, n, 11 n) or (N n, 11 n)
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
    fn, geometry = _structure(arm)
    named = [("q", q), ("qd", qd), ("qdd", qdd)]
    return _evaluate(fn, arm.n_links, named, [geometry], stacked)


# -- base parameters -------------------------------------------------------------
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
    _compiled: _Compiled = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_compiled", _Compiled(self.function))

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
        return _evaluate(self._compiled, self.n_links, named, [], stacked)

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
    W: np.ndarray, rtol: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Independent and dependent columns of ``W`` (ascending), ``K`` with
    ``W[:, dep] = W[:, indep] @ K``, and the pivoted QR's relative diagonal."""
    _, R, perm = scipy.linalg.qr(W, mode="economic", pivoting=True)
    diagonal = np.abs(np.diag(R)) / abs(R[0, 0])
    rank = int(np.sum(diagonal > rtol))
    # which column of a dependent group stands for it: the first in a fixed order (links
    # from the base; inertia, first moment, then the mass, which regroups into the links
    # before), by an unpivoted QR, not the draw's largest; the pivoted choice if it differs
    n, own = W.shape[1] // 11, np.array([4, 5, 6, 7, 8, 9, 1, 2, 3, 0])
    order = np.concatenate([*(10 * i + own for i in range(n)), 10 * n + np.arange(n)])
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
    arm: ArmLike, *, samples: int = 100, seed: int = 0, rtol: float = 1e-8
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
    count differs from the rank, the pivoted columns). ``K`` solves ``W[:, D]
    = W[:, I] K`` (terms under ``1e-9`` of their column set to zero).

    Parameters
    ----------
    arm : RigidArm or ArmParams
        A planar arm (or its parameters) or a chain. The grouping depends on
        its geometry (lengths, joint axes and offsets) and gravity.
    samples : int
        Number of random states; ``samples * n`` must be at least ``11 n``.
    seed : int
        Seed of :func:`numpy.random.default_rng` for the states.
    rtol : float
        Relative rank tolerance, in (0, 1).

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
    fn, geometry = _structure(arm)
    names = parameter_names(arm)
    p, n = len(names), arm.n_links
    _check_options(samples, seed, rtol, p, n)
    W = regressor(arm, *_random_states(arm, samples, np.random.default_rng(seed)), stacked=True)
    indep, dep, K, diagonal = _dependencies(W, rtol)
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
