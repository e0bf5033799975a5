"""What every joint-space controller shares: signals, torque limit, the system class."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._typing import PerLink
from .._validation import as_per_link
from ..arm._params import PARAM_BOUNDS
from ..blocks import CasadiIOSystem, SymbolicBlock
from ..blocks._ops import clip

__all__ = [
    "ControllerIOSystem",
    "ControllerSignals",
    "link_count",
    "make_controller",
]


def link_count(n: int | None, **gains: PerLink | None) -> int:
    """Number of links from per-link gains (or ``n`` when all are scalars)."""
    sizes = {k: np.size(v) for k, v in gains.items() if v is not None and np.ndim(v) > 0}
    distinct = set(sizes.values())
    if len(distinct) > 1:
        detail = ", ".join(f"{k} has {s}" for k, s in sizes.items())
        raise ValueError(f"gains must have one entry per link, the same for all; got {detail}")
    if distinct:
        m = distinct.pop()
        if n is not None and n != m:
            raise ValueError(f"n = {n} but the gains have {m} entries")
        return int(m)
    if n is None:
        raise ValueError("all gains are scalars: give n (the number of links) or per-link gains")
    if not (isinstance(n, int | np.integer) and n >= 1):
        raise ValueError(f"n must be a positive integer, got {n!r}")
    return int(n)


@dataclass(frozen=True)
class ControllerSignals:
    """Symbols of a controller's inputs: time, reference, measured angle and rate.

    Make one with :meth:`create`; write the law of its symbols and hand it to
    :func:`make_controller`, which makes them the block's inputs
    ``q_ref[i]``, then each of ``extra`` (``qd_ref[i]``, ...), then ``q[i]``
    and ``qd[i]``.

    Parameters
    ----------
    n : int
        Number of links.
    t : casadi.SX
        Time, s.
    q_ref, q, qd : casadi.SX
        Reference, measured joint angles and rates, ``(n, 1)`` each.
    extra : dict of casadi.SX
        Further reference inputs by name (``"qd_ref"``, ``"qdd_ref"``), ``(n, 1)``
        each.

    Examples
    --------
    >>> from controlarm import ControllerSignals
    >>> sig = ControllerSignals.create(2, extra=("qd_ref",))
    >>> sig.labels()
    ['q_ref[0]', 'q_ref[1]', 'qd_ref[0]', 'qd_ref[1]', 'q[0]', 'q[1]', 'qd[0]', 'qd[1]']
    """

    n: int
    t: ca.SX
    q_ref: ca.SX
    q: ca.SX
    qd: ca.SX
    extra: Mapping[str, ca.SX]

    @classmethod
    def create(cls, n: int, extra: Sequence[str] = ()) -> ControllerSignals:
        """Fresh symbols for ``n`` links, with reference inputs ``extra`` besides ``q_ref``."""
        return cls(
            n,
            ca.SX.sym("t"),
            ca.SX.sym("q_ref", n),
            ca.SX.sym("q", n),
            ca.SX.sym("qd", n),
            {name: ca.SX.sym(name, n) for name in extra},
        )

    @property
    def u(self) -> ca.SX:
        """Every input in the block's order, stacked."""
        return ca.vertcat(self.q_ref, *self.extra.values(), self.q, self.qd)

    def labels(self) -> list[str]:
        """The input labels in the block's order (``"q_ref[0]"``, ...)."""
        groups = ["q_ref", *self.extra, "q", "qd"]
        return [f"{g}[{i}]" for g in groups for i in range(self.n)]


class ControllerIOSystem(CasadiIOSystem):
    """A controller block: inputs ``q_ref[i]`` (and others), ``q[i]``, ``qd[i]``; outputs
    ``tau[i]``.

    Made by the controller factories (:func:`~controlarm.pd`, ...), not by hand.

    Parameters
    ----------
    block : SymbolicBlock
        The controller's symbolic definition.
    n : int
        Number of links.
    options : dict
        The structural options it was built with.
    factory : callable
        Rebuilds the controller with changed factory arguments
        (:meth:`with_options`, :meth:`smoothed`).
    tunable : sequence of str
        Keys (inside the block, e.g. ``"kp"``) of the parameters that are the
        controller's gains; each must be a parameter of ``block``.

    Attributes
    ----------
    n_links : int
    options : dict
        The structural options the controller was built with (derivative
        mode, anti-windup, ``"saturation"``: whether the output is limited
        to ``tau_max``, ...), for reports.

    Examples
    --------
    >>> import controlarm
    >>> ctrl = controlarm.pid(**controlarm.PAPER_GAINS["pid"])
    >>> ctrl.tunable
    ('kp', 'ki', 'kd')
    >>> ctrl.gains["kp"].tolist(), ctrl.block.param_key("kp")
    ([90.0, 100.0, 75.0], 'pid.kp')
    """

    def __init__(
        self,
        block: SymbolicBlock,
        n: int,
        options: Mapping[str, Any],
        factory: Callable[..., ControllerIOSystem],
        *,
        tunable: Sequence[str] = (),
    ):
        known = [s.key for s in block.params]
        unknown = [k for k in tunable if k not in known]
        if unknown:
            raise ValueError(
                f"tunable parameter(s) {unknown} are not parameters of block {block.name!r} "
                f"(it has {known})"
            )
        self.n_links = n
        self.options = dict(options)
        self._factory = factory
        self._tunable = tuple(tunable)
        super().__init__(block)

    @property
    def tunable(self) -> tuple[str, ...]:
        """Keys of the parameters that are gains, in the law's order.

        ``("kp", "kd")`` for :func:`~controlarm.pd` and
        :func:`~controlarm.computed_torque`, ``("kp", "ki", "kd")`` for
        :func:`~controlarm.pid`, ``("kp", "kd", "ku")`` for
        :func:`~controlarm.fuzzy_pd`; a :func:`~controlarm.gravity_compensation`
        wrapper has the gains of the controller it wraps (the feed-forward alone
        has none). Structural and model parameters (``tau_max``,
        ``setpoint_weight``, ``filter_time``, ``kb``, ``model_*``) are not gains.
        python-control's key of each is ``block.param_key(key)``, e.g.
        ``"pd.kp"``.
        """
        return self._tunable

    @property
    def gains(self) -> dict[str, np.ndarray]:
        """Current default value of each gain in :attr:`tunable`, one entry per link.

        A new dict of read-only arrays, keyed as :attr:`tunable` (``"kp"``, not
        ``"pd.kp"``), from the block's parameter defaults: the values a
        simulation uses unless ``params=`` overrides them. Every parameter,
        gains or not, is in ``params`` (keyed ``"<name>.<key>"``).
        """
        defaults = {s.key: s.default for s in self.block.params}
        out = {}
        for key in self._tunable:
            value = np.array(defaults[key], dtype=float)
            value.flags.writeable = False
            out[key] = value
        return out

    def with_options(self, **changes: Any) -> ControllerIOSystem:
        """The same controller rebuilt with some factory arguments changed.

        ``dt=`` (a sample time, s) gives the rebuilt controller sampled, as
        :func:`~controlarm.discretize` does.
        """
        dt = changes.pop("dt", None)
        ctrl = self._factory(**changes)
        if dt is None:
            return ctrl
        from ._discrete import discretize  # the sampled law builds on this module

        return discretize(ctrl, dt)

    def smoothed(self, smooth: float) -> ControllerIOSystem:
        """The same controller with its non-smooth parts smoothed (width ``smooth``).

        Used inside optimisers only; simulate the exact controller to verify.
        """
        return self._factory(smooth=smooth)


def make_controller(
    name: str,
    sig: ControllerSignals,
    *,
    params: Mapping[str, ca.SX],
    defaults: Mapping[str, PerLink],
    docs: Mapping[str, str],
    u: ca.SX,
    states: Sequence[str] = (),
    x: ca.SX | None = None,
    xdot: Callable[[ca.SX, ca.SX, Mapping[str, ca.SX]], ca.SX] | None = None,
    tau_max: PerLink | None = None,
    smooth: float = 0.0,
    bounds: Mapping[str, tuple[float, bool]] | None = None,
    doc: str = "",
) -> tuple[SymbolicBlock, ca.SX]:
    r"""Assemble a controller block from its unsaturated law ``u``.

    With ``tau_max`` the output is ``clip(u, -tau_max, tau_max)`` and
    ``tau_max`` becomes a parameter; ``xdot(u, tau, params)`` gives the state
    derivatives from the unsaturated and the applied torque (anti-windup) and
    all parameter symbols (``tau_max`` included). ``bounds`` maps parameter
    keys to ``(minimum, strict)``, the checks the factory applied to their
    defaults, so that overrides get them too; ``tau_max`` (positive) and the
    ``model_*`` parameters (as the arm's) are bounded here.

    To write your own controller (the factories :func:`~controlarm.pd`,
    :func:`~controlarm.pid` and :func:`~controlarm.fuzzy_pd` are written so):

    1. Write a factory ``my_law(kp, kd, *, n=None, name="my_law",
       tau_max=None, smooth=0.0)`` that returns the system: lowercase, the
       gains first, options keyword-only, as python-control's factories.
    2. Make the input symbols, ``sig = ControllerSignals.create(n)``
       (``extra=("qd_ref", "qdd_ref")`` for a law that reads the reference's
       rate and acceleration): ``sig.t``, ``sig.q_ref``, ``sig.q``, ``sig.qd``.
    3. Make one symbol per parameter, ``ca.SX.sym("kp", n)``, with its default
       values (one per link) and a line of documentation each.
    4. Write the law ``u`` as a CasADi expression of those symbols, without
       the torque limit; with states, give their symbols ``x``, labels
       ``states`` and ``xdot``.
    5. Call ``block, tau = make_controller(name, sig, params=..., defaults=...,
       docs=..., u=u, tau_max=tau_max, smooth=smooth)``: the limit, the
       signal names and the parameter keys (``"<name>.kp"``) are added here.
    6. Return ``ControllerIOSystem(block, n, options, factory,
       tunable=("kp", "kd"))``: ``options`` the structural choices, for
       reports; ``factory(**changes)`` rebuilds it with some arguments changed
       (``lambda **c: my_law(**({"kp": kp, ...} | c))``: it gives
       :meth:`~ControllerIOSystem.smoothed` and ``with_options``); ``tunable``
       the gains.

    The result composes with :func:`~controlarm.closed_loop`, simulates with
    :func:`~controlarm.simulate`, samples with :func:`~controlarm.discretize`,
    exports with :func:`~controlarm.export_c` and tunes with
    ``TuningProblem(controller=my_law(...), tunable=("kp", "kd"))``; see
    :doc:`/own_controller`.

    Parameters
    ----------
    name : str
        Block name: the prefix of its parameter keys.
    sig : ControllerSignals
        The input symbols the law is written in.
    params : dict of casadi.SX
        Parameter symbols by key (``"kp"``), ``(n, 1)`` each.
    defaults : dict
        Default value of each parameter, one per link.
    docs : dict of str
        One line of documentation per parameter.
    u : casadi.SX
        The law before the torque limit, ``(n, 1)``.
    states : sequence of str
        State labels (``"xi[0]"``, ...), as many as ``x`` has entries.
    x : casadi.SX, optional
        State symbols (none by default).
    xdot : callable, optional
        ``xdot(u, tau, params) -> casadi.SX``: the state derivatives.
    tau_max : float or sequence, optional
        Torque limit per joint, N m (none: the output is ``u``).
    smooth : float
        Width of the smoothed limit, for optimisers (0: exact).
    bounds : dict, optional
        ``{key: (minimum, strict)}``: the checks that overrides of a
        parameter must pass.
    doc : str
        One line describing the block.

    Returns
    -------
    block : SymbolicBlock
        The controller's symbolic definition: inputs ``sig.labels()``,
        outputs ``tau[i]``.
    tau : casadi.SX
        The output expression (``u`` limited to ``tau_max``).

    Examples
    --------
    A PD whose proportional term acts on the error's cube root, tuned by
    name (steps 1 to 6 above):

    >>> import casadi as ca
    >>> import numpy as np
    >>> from controlarm import ControllerIOSystem, ControllerSignals, make_controller
    >>> def soft_pd(kp, kd, *, n=1, name="soft_pd", tau_max=None, smooth=0.0):
    ...     sig = ControllerSignals.create(n)
    ...     p = {"kp": ca.SX.sym("kp", n), "kd": ca.SX.sym("kd", n)}
    ...     e = sig.q_ref - sig.q
    ...     u = p["kp"] * ca.sign(e) * ca.fabs(e) ** (1 / 3) - p["kd"] * sig.qd
    ...     block, _ = make_controller(
    ...         name, sig, params=p,
    ...         defaults={"kp": np.full(n, float(kp)), "kd": np.full(n, float(kd))},
    ...         docs={"kp": "gain, N m/rad^(1/3)", "kd": "damping, N m s/rad"},
    ...         u=u, tau_max=tau_max, smooth=smooth)
    ...     args = {"kp": kp, "kd": kd, "n": n, "name": name, "tau_max": tau_max}
    ...     return ControllerIOSystem(block, n, {"saturation": tau_max is not None},
    ...                               lambda **c: soft_pd(**(args | c)),
    ...                               tunable=("kp", "kd"))
    >>> ctrl = soft_pd(20.0, 5.0, tau_max=50.0)
    >>> ctrl.input_labels, ctrl.output_labels, sorted(ctrl.params)
    (['q_ref[0]', 'q[0]', 'qd[0]'], ['tau[0]'], ['soft_pd.kd', 'soft_pd.kp', 'soft_pd.tau_max'])
    """
    params = dict(params)
    bounds = dict(bounds or {})
    bounds |= {f"model_{k}": b for k, b in PARAM_BOUNDS.items() if f"model_{k}" in params}
    defaults = dict(defaults)
    docs = dict(docs)
    if tau_max is not None:
        lim = ca.SX.sym("tau_max", sig.n)
        params["tau_max"] = lim
        defaults["tau_max"] = as_per_link("tau_max", tau_max, sig.n, minimum=0, strict=True)
        docs["tau_max"] = "torque limit per joint, N m"
        bounds["tau_max"] = (0.0, True)
        tau = clip(u, -lim, lim, smooth)
    else:
        tau = u
    if x is None:
        x = ca.SX(0, 1)
    xd = xdot(u, tau, params) if xdot is not None else ca.SX(0, 1)
    block = SymbolicBlock.from_expressions(
        name,
        t=sig.t,
        x=x,
        u=sig.u,
        p=params,
        defaults=defaults,
        xdot=xd,
        y=tau,
        inputs=sig.labels(),
        outputs=[f"tau[{i}]" for i in range(sig.n)],
        states=states,
        docs=docs,
        bounds=bounds,
        doc=doc,
    )
    return block, tau
