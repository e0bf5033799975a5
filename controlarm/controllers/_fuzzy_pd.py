"""The paper's fuzzy PD controller (section 4), one Sugeno FIS per link."""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._typing import ArmLike, PerLink
from .._validation import as_per_link
from ..arm import ArmParams, UrdfArm, as_arm
from ..blocks._ops import clip_c1
from ..fuzzy import FIS, FISParameters, evalfis_casadi, fis_function, fis_parameters, paper_fis
from ._base import ControllerIOSystem, ControllerSignals, link_count, make_controller
from ._discrete import DiscreteController, discretize

__all__ = ["default_ku", "fuzzy_pd"]


#: Gravity torques of a URDF arm are sampled at this many random poses in its joint range
#: (seeded: the same default on every run), then refined by a bounded local search.
_KU_SAMPLES = 4096
#: The planar default's margin over the largest gravity torque (see :func:`default_ku`).
_KU_MARGIN = 4.0


def _joint_box(arm: UrdfArm) -> tuple[np.ndarray, np.ndarray]:
    """The joint range searched for the worst gravity torque: the URDF's limits.

    A revolute joint without limits (a continuous joint) spans one turn,
    ``[-pi, pi]`` (gravity is periodic in it); a prismatic joint without a
    finite limit is taken at 0 on that side.
    """
    lower, upper = arm.lower.astype(float), arm.upper.astype(float)
    revolute = np.array([j.kind == "revolute" for j in arm.chain.joints])
    open_lo, open_hi = ~np.isfinite(lower), ~np.isfinite(upper)
    lower[open_lo] = np.where(revolute[open_lo], -np.pi, 0.0)
    upper[open_hi] = np.where(revolute[open_hi], np.pi, 0.0)
    return lower, np.maximum(lower, upper)


def _gravity_envelope(arm: UrdfArm, *, samples: int = _KU_SAMPLES, seed: int = 0) -> np.ndarray:
    """The largest gravity torque ``max_q |g_i(q)|`` of each joint over its range, N m.

    ``g(q)`` is the arm's own :meth:`~controlarm.UrdfArm.gravity` (its
    masses, payload and gravity vector as built). It is evaluated at the zero
    pose (clipped into the range), the middle of the range and ``samples``
    seeded uniform random poses in the box of :func:`_joint_box`; from the
    worst sample of each joint a bounded quasi-Newton search (L-BFGS-B, the
    gradient from CasADi) climbs to the local maximum. On the paper's arm
    this finds the stretched pose exactly; on ``arm6`` and ``arm7`` the
    refinement adds under 1 % to the best sample.
    """
    from scipy.optimize import minimize

    n = arm.n_links
    lower, upper = _joint_box(arm)
    rng = np.random.default_rng(seed)
    Q = np.vstack(
        [
            np.clip(np.zeros(n), lower, upper),
            (lower + upper) / 2,
            lower + (upper - lower) * rng.random((samples, n)),
        ]
    )
    G = np.asarray(arm.gravity(Q)).reshape(len(Q), n)
    q = ca.SX.sym("q", n)
    g = arm.model.gravity(q, ca.DM(arm.theta))
    fun = ca.Function("g_and_jacobian", [q], [g, ca.jacobian(g, q)])
    best = np.abs(G).max(axis=0)
    for i in range(n):
        k = int(np.argmax(np.abs(G[:, i])))
        sign = 1.0 if G[k, i] >= 0 else -1.0

        def negative(x: np.ndarray, i: int = i, sign: float = sign) -> tuple[float, np.ndarray]:
            gi, J = fun(x)
            return -sign * float(gi[i]), -sign * np.asarray(J[i, :]).ravel()

        res = minimize(
            negative,
            Q[k],
            jac=True,
            method="L-BFGS-B",
            bounds=list(zip(lower, upper, strict=True)),
        )
        best[i] = max(best[i], abs(float(res.fun)))
    return best


def _urdf_ku(arm: UrdfArm) -> np.ndarray:
    G = _gravity_envelope(arm)
    carried = np.maximum.accumulate(G[::-1])[::-1]  # max over the joint and those beyond it
    ku = np.minimum(_KU_MARGIN * carried, arm.effort_limit)
    unloaded = ~(carried > 1e-9 * max(1.0, float(G.max())))
    for i in np.flatnonzero(unloaded):
        if not np.isfinite(arm.effort_limit[i]):
            raise ValueError(
                f"give ku: gravity never loads joint {arm.joint_names[i]!r} or those beyond it "
                "and the URDF gives it no effort limit, so there is nothing to size its "
                "default output gain from"
            )
        ku[i] = arm.effort_limit[i]
    return ku


def default_ku(arm: ArmLike | None = None) -> np.ndarray:
    """Default output gain: four times the largest gravity torque of each joint, N m.

    **Planar arm.** The largest ``|g_i(q)|`` is reached with the arm
    stretched horizontally (every link's mass at its farthest), ``g_i = g
    sum_{k >= i} m_k (L_i + ... + L_k)``. With the error input saturated and
    the arm at rest the paper's FIS gives 0.5, so ``ku = 2 max|g_i|`` is the
    smallest gain that holds the arm against gravity in its worst pose, and
    it could not lift it from there. The default is twice that: holding the
    worst pose takes half of the available torque, the other half
    accelerates. For Table 2 this is (117.72, 58.86, 19.62) N m.

    **URDF arm** (:func:`~controlarm.urdf_arm`). The same margin over the
    largest gravity torque ``G_i = max |g_i(q)|`` over the joint's URDF range,
    found numerically from the arm's own ``gravity(q)``: 4096 seeded random
    poses in the joint limits (plus the zero pose), each joint's worst one
    refined by a bounded local search (continuous joints span one turn).
    Then, in this order:

    * a joint moves every joint beyond it, so its gain is at least theirs:
      ``ku_i = 4 max_{k >= i} G_k``. This leaves a chain whose gravity
      torques fall towards the tip (the planar arm) unchanged, and gives a
      base joint about a vertical axis, which gravity never loads, the gain
      of the shoulder it carries;
    * not above the URDF's effort limit: ``ku_i = min(ku_i, effort_i)``
      (where the limit is below ``2 G_i`` the arm cannot be held in its
      worst pose, as the motor cannot);
    * a joint that no gravity torque reaches, at it or beyond it (gravity
      off, or a last joint rolling about a vertical axis), gets its effort
      limit; without one, this raises ``ValueError``: give ``ku``.

    For the ``planar3`` URDF (the paper's arm, effort limits 100 N m) this is
    (100, 58.86, 19.62) N m.

    Parameters
    ----------
    arm : PlanarArm, UrdfArm or ArmParams, optional
        The arm (default Table 2).

    Returns
    -------
    ndarray (n,)
        Output gain per link, N m.

    Raises
    ------
    ValueError
        For a URDF arm with a joint that gravity does not load and that has
        no effort limit.

    Examples
    --------
    >>> import controlarm
    >>> controlarm.default_ku().round(2).tolist()
    [117.72, 58.86, 19.62]
    >>> controlarm.default_ku(controlarm.planar_arm()).round(2).tolist()
    [117.72, 58.86, 19.62]
    >>> urdf = controlarm.urdf_arm(controlarm.arm.sample_urdf("planar3"))
    >>> controlarm.default_ku(urdf).round(2).tolist()
    [100.0, 58.86, 19.62]
    """
    arm = as_arm(ArmParams.paper() if arm is None else arm)
    if arm.kind != "planar":  # no closed form: searched over the joint ranges
        return _urdf_ku(arm)
    th = arm.theta_values()
    m = th["m"]
    m[-1] += th["payload"][0]
    L = th["L"]
    n = len(L)
    reach = np.array([[L[i : k + 1].sum() if k >= i else 0.0 for k in range(n)] for i in range(n)])
    return _KU_MARGIN * abs(float(th["g"][0])) * reach @ m


def _check_fis(fis: FIS | None) -> FIS:
    """The FIS (default the paper's), refusing one without two inputs and one output."""
    fis = paper_fis() if fis is None else fis
    if not isinstance(fis, FIS):
        raise TypeError(f"fis must be a controlarm.fuzzy.FIS, got {type(fis).__name__}")
    if len(fis.inputs) != 2 or len(fis.outputs) != 1:
        raise ValueError(
            f"fis must have two inputs and one output, got {len(fis.inputs)} and "
            f"{len(fis.outputs)}"
        )
    return fis


def _links_and_ku(
    kp: PerLink, kd: PerLink, ku: PerLink | None, n: int | None, arm: ArmLike | None
) -> tuple[int, PerLink]:
    """The number of links (from the gains, ``n`` or the arm) and ``ku`` (default
    :func:`default_ku` of the arm)."""
    if (
        n is None
        and arm is not None
        and all(np.ndim(v) == 0 for v in (kp, kd, ku) if v is not None)
    ):
        n = arm.n_links
    n = link_count(n, kp=kp, kd=kd, ku=ku)
    if ku is None:
        ku_default = default_ku(arm)
        if ku_default.size != n:
            raise ValueError(f"give ku: the default arm has {ku_default.size} links, not {n}")
        ku = ku_default
    return n, ku


def _fis_spec(fis: FIS, tunable_fis: bool | FISParameters) -> FISParameters | None:
    """The description of the FIS's tunable numbers (None: the FIS is fixed)."""
    if isinstance(tunable_fis, FISParameters):
        if tunable_fis.fis is not fis and tunable_fis.fis != fis:
            raise ValueError(
                f"tunable_fis was built for another FIS ({tunable_fis.fis.name!r}); build it "
                "with fis_parameters(fis) for this controller's fis"
            )
        return tunable_fis
    if not isinstance(tunable_fis, (bool, np.bool_)):
        raise ValueError(
            f"tunable_fis must be True, False or a FISParameters, got {tunable_fis!r}"
        )
    return fis_parameters(fis) if tunable_fis else None


def _fuzzy_law(
    fis: FIS,
    sig: ControllerSignals,
    params: dict[str, ca.SX],
    *,
    n: int,
    clip_inputs: bool,
    smooth: float,
    spec: FISParameters | None = None,
) -> ca.SX:
    """``ku * FIS(kp e, kd de)`` per link, the inputs clipped to the FIS's ranges; with
    ``spec``, the FIS a function of the block parameter ``params["fis"]``."""
    x1 = params["kp"] * (sig.q_ref - sig.q)
    x2 = params["kd"] * (-sig.qd)
    if clip_inputs:
        (a1, b1), (a2, b2) = fis.inputs[0].range, fis.inputs[1].range
        # smoothed (optimisers) only near the range's ends: the same rest point
        x1 = clip_c1(x1, a1, b1, min(smooth, (b1 - a1) / 4))
        x2 = clip_c1(x2, a2, b2, min(smooth, (b2 - a2) / 4))
    if spec is None:
        out = ca.vertcat(*[evalfis_casadi(fis, [x1[i], x2[i]])[0] for i in range(n)])
    else:
        law = fis_function(fis, spec=spec)
        out = ca.vertcat(*[law(ca.vertcat(x1[i], x2[i]), params["fis"])[0] for i in range(n)])
    return params["ku"] * out


def fuzzy_pd(
    kp: PerLink,
    kd: PerLink,
    *,
    ku: PerLink | None = None,
    fis: FIS | None = None,
    n: int | None = None,
    name: str = "fuzzy_pd",
    clip_inputs: bool = True,
    tau_max: PerLink | None = None,
    arm: ArmLike | None = None,
    smooth: float = 0.0,
    dt: float | None = None,
    tunable_fis: bool | FISParameters = False,
) -> ControllerIOSystem | DiscreteController:
    r"""Fuzzy PD controller per link: a two-input Sugeno FIS between gains.

    ::

        x1_i  = clip(kp_i e_i, r1),       e_i  = q_ref_i - q_i
        x2_i  = clip(kd_i de_i, r2),      de_i = -qd_i  (derivative on the measurement)
        tau_i = ku_i * FIS(x1_i, x2_i)    (then clip(., -tau_max, tau_max))

    ``r1``, ``r2`` are the FIS input ranges. The default FIS is the paper's
    (:func:`controlarm.fuzzy.paper_fis`: Ruspini triangles N, Z, P on
    [-1, 1], the nine rules of Table 1, constants -1, -0.5, 0, 0.5, 1,
    product AND, weighted average), for which ``FIS(x1, x2) = (x1 + x2) / 2``
    inside the range: a PD with saturating terms. Note what clipping implies:
    while the error input is saturated, the rate input balances it, so the
    joint moves at about ``(1 - 2 g_i(q) / ku_i) / kd_i`` rad/s, at most
    ``1 / kd_i`` (0.04-0.05 rad/s at q = 0 with Table 3's ``kd`` and the default
    ``ku``); the paper's FLC gains give a slow, rate-limited response on this
    model.

    Two things the paper leaves out are parameters here:

    * ``ku``, the output gain: the FIS gives at most 1 N m, which cannot hold
      the 29 N m of gravity at link 1. The default is :func:`default_ku`,
      four times the largest gravity torque of each joint (twice the
      smallest gain that holds the arm in its worst pose); for a URDF arm
      over its joint range, and not above its effort limits.
    * ``clip_inputs`` (on by default): MATLAB's ``evalfis`` does not clip
      inputs, and outside [-2, 2] the paper's triangles fire no rule, so with
      ``kp = 20`` an error above 0.1 rad would give the mid-range output 0.

    Parameters
    ----------
    kp, kd : float or sequence
        Input scaling gains per link, 1/rad and s/rad.
    ku : float or sequence, optional
        Output gain per link, N m (default :func:`default_ku` of ``arm``).
    fis : FIS, optional
        Any FIS with two inputs and one output (default the paper's).
    n : int, optional
        Number of links when the gains are scalars (default the number of
        joints of ``arm`` when it is given).
    name : str
        Block name; parameters ``"<name>.kp"``, ``"<name>.kd"``, ``"<name>.ku"``
        (and ``"<name>.tau_max"``).
    clip_inputs : bool
    tau_max : float or sequence, optional
        Torque limit per joint, N m.
    arm : PlanarArm, UrdfArm or ArmParams, optional
        The arm whose gravity (and, for a URDF arm, effort limits) sets the
        default ``ku`` (default Table 2); it is not a feed-forward
        (:func:`~controlarm.gravity_compensation` takes pd and pid only).
    smooth : float
        Smoothing width of the clipping (optimisers only): the input clipping
        is exact except within ``smooth`` (at most a quarter of the range) of
        the range's ends, the torque limit's as in :func:`pd`.
    dt : float, optional
        Sample time, s: the law evaluated every ``dt``, the torque held; a
        :class:`~controlarm.DiscreteController` (see :func:`~controlarm.discretize`).
    tunable_fis : bool or FISParameters, default False
        Make the FIS's numbers a block parameter ``"<name>.fis"``: the flat
        vector of :func:`~controlarm.fuzzy.fis_parameters` (``True``: of
        ``fis_parameters(fis)``, every input MF parameter and Sugeno
        consequent; or the given description, built for ``fis``), one FIS
        shared by every link, evaluated symbolically through
        :func:`~controlarm.fuzzy.fis_function`. The same compiled loop then
        takes other MF and rule values (``params={"fuzzy_pd.fis": p}``)
        without being rebuilt; they must satisfy the description's rows
        (ordered, overlapping MFs), where the law is ``evalfis`` of
        ``with_parameters(fis, p)``. Off, the FIS is built in as constants.

    Returns
    -------
    ControllerIOSystem
        Inputs ``q_ref[i]``, ``q[i]``, ``qd[i]``; outputs ``tau[i]``; gains
        (:attr:`~ControllerIOSystem.tunable`) ``kp``, ``kd``, ``ku``, whose
        values are in :attr:`~ControllerIOSystem.gains` (the output gain is
        ``ctrl.gains["ku"]``).

    Examples
    --------
    >>> import controlarm
    >>> ctrl = controlarm.fuzzy_pd(**controlarm.PAPER_GAINS["fuzzy_pd"])
    >>> ctrl.tunable, sorted(ctrl.params)
    (('kp', 'kd', 'ku'), ['fuzzy_pd.kd', 'fuzzy_pd.kp', 'fuzzy_pd.ku'])
    >>> ctrl.gains["ku"].round(2).tolist()
    [117.72, 58.86, 19.62]
    """
    fis = _check_fis(fis)
    spec = _fis_spec(fis, tunable_fis)
    n, ku = _links_and_ku(kp, kd, ku, n, arm)
    sig = ControllerSignals.create(n)
    params = {k: ca.SX.sym(k, n) for k in ("kp", "kd", "ku")}
    defaults = {
        "kp": as_per_link("kp", kp, n, minimum=0),
        "kd": as_per_link("kd", kd, n, minimum=0),
        "ku": as_per_link("ku", ku, n, minimum=0),
    }
    docs = {
        "kp": "error scaling into the FIS, 1/rad",
        "kd": "rate scaling into the FIS, s/rad",
        "ku": "FIS output scaling, N m",
    }
    if spec is not None:
        params["fis"] = ca.SX.sym("fis", len(spec))
        defaults["fis"] = np.array(spec.values, float)
        docs["fis"] = f"the FIS's {len(spec)} numbers of fis_parameters ({fis.name})"
    u = _fuzzy_law(fis, sig, params, n=n, clip_inputs=clip_inputs, smooth=smooth, spec=spec)
    block, _ = make_controller(
        name,
        sig,
        params=params,
        defaults=defaults,
        docs=docs,
        u=u,
        tau_max=tau_max,
        smooth=smooth,
        doc=f"fuzzy PD controller ({fis.name}), {n} links",
    )
    args = {
        "kp": kp,
        "kd": kd,
        "ku": ku,
        "fis": fis,
        "n": n,
        "name": name,
        "clip_inputs": clip_inputs,
        "tau_max": tau_max,
        "arm": arm,
        "smooth": smooth,
        "tunable_fis": tunable_fis,
    }
    ctrl = ControllerIOSystem(
        block,
        n,
        {
            "fuzzy": fis.name,
            "clip_inputs": clip_inputs,
            "saturation": tau_max is not None,
            "gravity_compensation": False,
        },
        lambda **ch: fuzzy_pd(**(args | ch)),
        tunable=("kp", "kd", "ku"),
    )
    return ctrl if dt is None else discretize(ctrl, dt)
