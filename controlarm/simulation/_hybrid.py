"""Sampled-data loops: a continuous arm, a controller updated at sample instants.

python-control cannot simulate such a loop as one system: ``control.interconnect``
of a continuous arm and a discrete controller raises ``ValueError: Systems have
incompatible timebases`` (every subsystem must share one ``dt``), and
``input_output_response`` of a discrete system steps it once per point of
``timepts``, which must be ``dt`` apart ("Time steps `T` must be equal to
sampling time"). Without controlarm the loop is Python: the arm stepped by
``input_output_response`` over each sample with the torque held.
:func:`controlarm.closed_loop` therefore returns a :class:`SampledLoop` for a
:class:`~controlarm.controllers.DiscreteController`, which
:func:`controlarm.simulate` and :func:`controlarm.simulate_batch` run here:

* at each instant ``t_k = t_0 + k dt`` the controller reads ``q(t_k)``,
  ``qd(t_k)`` and the reference ``q_ref(t_k)`` (inputs linearly interpolated
  from the user's grid), gives ``tau_k`` and steps its state;
* the arm is integrated from ``t_k`` to ``t_{k+1}`` with ``tau_k`` held
  (CVODES, Adams with functional iteration, restarted at every instant, or
  ``substeps`` RK4 steps);
* one compiled per-sample step function does both, mapped over all samples
  with CasADi's ``mapaccum``: one call for the whole run.

With ``disturbance=True`` (:func:`controlarm.closed_loop`) the loop has inputs
``d[i]`` after the references: a torque added at the joints to the one held,
``tau_k + d(t_k)`` over each sample (read at the instants like the references).

The outputs ``q[i]``, ``qd[i]``, ``tau[i]`` are returned at the user's
``timepts``, which must be sample instants (``tau`` is the torque held from
that instant on).

A controller that outputs motor current (:func:`~controlarm.current_output`
of a sampled controller) holds ``current[i]`` instead, and the motor drive
sits on the arm's side: the arm behind its drive is integrated between the
instants, the joint torque following the speed through the motor's
torque-speed line (:mod:`controlarm.simulation._driven`). The outputs are then
``q[i]``, ``qd[i]``, ``current[i]`` (held) and ``tau[i]`` (the drive's torque
at the instant).

Measurement noise, sample-time jitter and a computation delay below one sample
(:class:`~controlarm.simulation.Sensors`, :class:`~controlarm.simulation.Timing`)
are attached with :meth:`SampledLoop.with_options`; see
:mod:`controlarm.simulation._sensors` for how they are drawn and simulated.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Callable, Mapping, Sequence
from types import EllipsisType
from typing import Any

import casadi as ca
import control as ct
import numpy as np

from .._validation import reject_unknown
from ..blocks import compile_system
from ..controllers._discrete import DiscreteController
from ._driven import ArmSide, check_shared, with_joint_torque
from ._inputs import SignalShape, as_grid, as_inputs, as_state
from ._methods import CVODES, RK4, Method, method_options
from ._results import ERRORS, BatchResponse, batch_arguments
from ._runner import SimulationError
from ._sample_step import (
    controller_at_instant,
    loop_functions,
    loop_symbols,
    plant_torque,
    sample_instants,
)
from ._sensors import Sensors, Timing, arm_interval, effects_run

__all__ = [
    "SampledLoop",
    "arm_interval",
    "controller_at_instant",
    "loop_symbols",
    "plant_torque",
    "sample_instants",
    "sampled_loop",
    "simulate_sampled",
    "simulate_sampled_batch",
]


class SampledLoop:
    """An arm (continuous) and a :class:`DiscreteController` in closed loop.

    Made by :func:`controlarm.closed_loop`; simulated by
    :func:`controlarm.simulate` and :func:`controlarm.simulate_batch`. Labelled
    as the continuous loop: inputs ``q_ref[i]`` (and ``qd_ref[i]``,
    ``qdd_ref[i]`` for computed torque), outputs ``q[i]``, ``qd[i]``,
    ``tau[i]``, states the arm's then the controller's.

    Parameters
    ----------
    arm : PlanarArm
        The arm, a continuous-time controlarm system with inputs ``tau[i]``.
    controller : DiscreteController
        The sampled controller.
    name : str
        Name of the loop.
    sensors : Sensors, optional
        Measurement noise (default none).
    timing : Timing, optional
        Sample-time jitter and computation delay (default none).
    seed : int, numpy.random.Generator or None
        Seed of the noise and jitter (``numpy.random.default_rng(seed)``): an
        integer gives the same realisation on every simulation, a Generator is
        advanced by each, None draws fresh entropy.
    disturbance : bool
        Add inputs ``d[i]`` after the references: a torque disturbance added at
        the arm's joints to the torque the controller holds, ``tau_k + d(t_k)``
        over each sample (sampled at the instants like the references, so a
        step at an instant is exact). The outputs ``tau[i]`` stay the
        controller's. Not with sensors or timing, nor with a current controller.
    drive : CasadiIOSystem, optional
        For a controller that outputs ``current[i]``
        (:func:`~controlarm.current_output`): the motor drive, by default
        ``motor_drive(arm)``. It sits on the arm's side: the current is held,
        the torque follows the speed between the instants (see
        :mod:`controlarm.simulation._driven`). The loop's outputs are then
        ``q[i]``, ``qd[i]``, ``current[i]`` and ``tau[i]`` (the drive's torque
        at each instant).

    Attributes
    ----------
    dt : float
        The controller's sample time, s.
    sensors, timing, seed
        As given; change them with :meth:`with_options`.
    input_labels, output_labels, state_labels : list of str
    params : dict
        Default parameters of both, keyed as theirs (``"arm.m"``, ``"pid.kp"``...).
    """

    def __init__(
        self,
        arm: ct.InputOutputSystem,
        controller: DiscreteController,
        name: str,
        *,
        sensors: Sensors | None = None,
        timing: Timing | None = None,
        seed: int | np.random.Generator | None = None,
        disturbance: bool = False,
        drive: Any = None,
    ):
        self.arm = arm
        self.controller = controller
        self.name = name
        own = compile_system(arm)
        self.ctrl_block = controller.sampled_block
        self.dt = float(controller.dt)
        cb = self.ctrl_block
        n = sum(1 for s in own.inputs if s.startswith("tau["))
        taus = [f"tau[{i}]" for i in range(n)]
        if n == 0 or list(own.inputs) != taus:
            raise ValueError(
                f"arm {arm.name!r} must have inputs tau[i] only, has {list(own.inputs)}"
            )
        self.arm_side = ArmSide(arm, controller, drive)
        self.drive = self.arm_side.drive
        self.arm_block = ab = self.arm_side.block
        if self.drive is not None and disturbance:
            raise ValueError(
                f"disturbance=True is not available with a current controller "
                f"({controller.name!r} outputs {list(cb.outputs)}): the torque d[i] would "
                "be added to the held current"
            )
        missing = [s for s in ab.inputs if s not in cb.outputs]
        if missing:
            raise ValueError(
                f"controller {controller.name!r} must output {taus}, has {list(cb.outputs)}"
            )
        u = ca.SX.sym("u", ab.ninputs)
        ya = ab.out(ca.SX.sym("t"), ca.SX.sym("x", ab.nstates), u, ca.SX.sym("p", ab.nparams))
        if ca.depends_on(ya, u):
            raise ValueError(
                f"arm {arm.name!r} has outputs that depend on its torque directly: a "
                "sampled controller reads them at the instant the torque changes"
            )
        self.n_links = n
        self.external = [s for s in cb.inputs if s not in ab.outputs]
        unknown = [
            s for s in self.external if s.split("[")[0] not in ("q_ref", "qd_ref", "qdd_ref")
        ]
        if unknown:
            raise ValueError(
                f"controller input(s) {unknown} match no arm output ({list(ab.outputs)}) "
                "and are not references q_ref/qd_ref/qdd_ref"
            )
        self.disturbance = bool(disturbance)
        self.input_labels = list(self.external) + (
            [f"d[{i}]" for i in range(n)] if self.disturbance else []
        )
        self.output_labels = [f"q[{i}]" for i in range(n)] + [f"qd[{i}]" for i in range(n)]
        self.output_labels += list(ab.inputs) + (taus if self.drive is not None else [])
        # as control.interconnect names the states of a diagram: "<system>_<state>"
        self.state_labels = [f"{arm.name}_{s}" for s in own.states] + [
            f"{controller.name}_{s}" for s in cb.states
        ]
        self.ninputs = len(self.input_labels)
        self.noutputs = len(self.output_labels)
        self.nstates = len(self.state_labels)
        dup = set(ab.param_keys) & set(cb.param_keys)
        if dup:
            raise ValueError(f"arm and controller share parameter key(s) {sorted(dup)}")
        self.params = ab.default_params() | cb.default_params()
        self._set_effects(sensors, timing, seed)

    def _set_effects(self, sensors: Any, timing: Any, seed: Any) -> None:
        if sensors is not None and not isinstance(sensors, Sensors):
            raise TypeError(f"sensors must be a Sensors or None, got {type(sensors).__name__}")
        if timing is not None and not isinstance(timing, Timing):
            raise TypeError(f"timing must be a Timing or None, got {type(timing).__name__}")
        generator = seed is None or isinstance(seed, np.random.Generator)
        if not generator and (
            isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0
        ):
            raise ValueError(
                f"seed must be a non-negative integer, a numpy Generator or None, got {seed!r}"
            )
        if sensors is not None:
            sensors.per_joint(self.n_links)  # one entry per joint, or a scalar
        if timing is not None:
            timing.check(self.dt)
        active = (sensors is not None and sensors.active) or (timing is not None and timing.active)
        if active and self.disturbance:
            raise ValueError(
                f"sensors and timing are not available on a loop with disturbance inputs "
                f"({self.name!r}: inputs {self.input_labels}); build it without "
                "disturbance=True"
            )
        self.sensors, self.timing, self.seed = sensors, timing, seed

    def with_options(
        self,
        *,
        sensors: Sensors | EllipsisType | None = ...,
        timing: Timing | EllipsisType | None = ...,
        seed: int | np.random.Generator | EllipsisType | None = ...,
    ) -> SampledLoop:
        """The same loop with measurement noise, timing or seed changed (the others kept).

        Parameters
        ----------
        sensors : Sensors or None
            Measurement noise; None for none.
        timing : Timing or None
            Jitter and computation delay; None for neither.
        seed : int, numpy.random.Generator or None
            Seed of their realisation.

        Returns
        -------
        SampledLoop
            A new loop sharing the compiled blocks of this one.

        Examples
        --------
        >>> import controlarm
        >>> from controlarm.simulation import Sensors, Timing
        >>> loop = controlarm.closed_loop(controlarm.planar_arm(),
        ...                               controlarm.pd(80.0, 10.0, n=3, dt=0.001))
        >>> noisy = loop.with_options(sensors=Sensors(qd_std=0.01),
        ...                           timing=Timing(computation_delay=2e-4), seed=1)
        >>> noisy.timing.computation_delay, loop.sensors
        (0.0002, None)
        """
        out = copy.copy(self)
        out._set_effects(
            self.sensors if sensors is ... else sensors,
            self.timing if timing is ... else timing,
            self.seed if seed is ... else seed,
        )
        return out

    @property
    def effects_active(self) -> bool:
        """Whether noise, jitter or a computation delay is on (else the nominal path runs)."""
        return bool(
            (self.sensors is not None and self.sensors.active)
            or (self.timing is not None and self.timing.active)
        )

    def __repr__(self) -> str:
        drive = "" if self.drive is None else f" behind {self.drive.name}"
        return (
            f"<SampledLoop {self.name}: {self.arm.name}{drive} (continuous) + "
            f"{self.controller.name} (dt = {self.dt} s)>"
        )

    def _shape(self) -> SignalShape:
        """What the input and state checks read (labels and sizes)."""
        return SignalShape(
            inputs=tuple(self.input_labels),
            ninputs=self.ninputs,
            states=tuple(self.state_labels),
            nstates=self.nstates,
        )

    def sample_function(
        self, method: str | CVODES | RK4 = "rk4", *, codegen: bool | None = None
    ) -> ca.Function:
        """One sample of the loop as a CasADi function: ``(x, r, pa, pc) -> (x_next, y)``.

        ``x`` the loop's state at an instant (arm then controller), ``r`` the
        references there, ``pa``, ``pc`` the arm's (with a drive: the arm's
        and the drive's) and the controller's parameter vectors
        (:meth:`param_vectors`); ``y`` the outputs at the instant (``q``,
        ``qd`` and the held torque or current), ``x_next`` the state at the
        next one. Its fixed points are the
        loop's equilibria, and the eigenvalues of ``d x_next / d x`` there say
        whether it is stable at this sample time (inside the unit circle).
        With ``codegen=False`` (and RK4) it is differentiable to any order.

        Parameters
        ----------
        method : {"rk4", "cvodes"} or RK4 or CVODES
            How the arm is integrated over the sample (default one RK4 step).
        codegen : bool, optional
            As for :func:`controlarm.simulate`.
        """
        options = _options(method, None, None, None, None)
        return loop_functions(
            self.arm_block,
            self.ctrl_block,
            tuple(self.external),
            self.dt,
            options,
            codegen,
            self.disturbance,
        )[0]

    def param_vectors(self, params: Mapping[str, Any] | None) -> tuple[np.ndarray, np.ndarray]:
        """The arm's and the controller's parameter vectors; an unknown key is an error."""
        if params:
            reject_unknown("parameter key", params, self.params)
        vectors = (
            self.arm_block.param_vector(params, strict=False),
            self.ctrl_block.param_vector(params, strict=False),
        )
        if params and self.drive is not None:
            check_shared(params, self.params, self.arm.name, self.drive.name)
        return vectors


def sampled_loop(
    arm: ct.InputOutputSystem,
    controller: DiscreteController,
    *,
    name: str = "closed_loop",
    sensors: Sensors | None = None,
    timing: Timing | None = None,
    seed: int | np.random.Generator | None = None,
    disturbance: bool = False,
    drive: Any = None,
) -> SampledLoop:
    """The sampled-data loop of ``arm`` and ``controller`` (see :class:`SampledLoop`)."""
    return SampledLoop(
        arm,
        controller,
        name,
        sensors=sensors,
        timing=timing,
        seed=seed,
        disturbance=disturbance,
        drive=drive,
    )


def _run(loop: SampledLoop, options: Method, codegen: bool | None) -> Callable[..., tuple]:
    sample, outputs = loop_functions(
        loop.arm_block,
        loop.ctrl_block,
        tuple(loop.external),
        loop.dt,
        options,
        codegen,
        loop.disturbance,
    )

    def run(x0: np.ndarray, R: np.ndarray, pa: np.ndarray, pc: np.ndarray):
        K = R.shape[1] - 1
        X = np.empty((x0.size, K + 1))
        Y = np.empty((3 * loop.n_links, K + 1))  # q, qd, held (the drive torque after)
        X[:, 0] = x0
        if K:
            run_all = _mapped(sample, K)
            Xs, Ys = run_all(x0, R[:, :K], pa, pc)
            X[:, 1:] = np.asarray(Xs)
            Y[:, :K] = np.asarray(Ys)
        Y[:, K] = np.asarray(outputs(X[:, K], R[:, K], pa, pc)).ravel()
        return X, Y

    return run


@functools.lru_cache(maxsize=32)
def _mapped(sample: ca.Function, K: int) -> ca.Function:
    return sample.mapaccum("run", K, 1, {})


def _prepare(loop: SampledLoop, timepts: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    T = as_grid(timepts)
    idx = sample_instants(T, loop.dt)
    ts = T[0] + loop.dt * np.arange(idx[-1] + 1)
    return T, idx, ts


def _sampled_inputs(U: np.ndarray, T: np.ndarray, ts: np.ndarray) -> np.ndarray:
    return np.array([np.interp(ts, T, row) for row in U]).reshape(U.shape[0], ts.size)


def _check(X: np.ndarray, loop: SampledLoop, ts: np.ndarray, where: str = "") -> None:
    bad = ~np.isfinite(X) | (np.abs(X) > 1e8)
    if np.any(bad):
        i, k = np.argwhere(bad)[0]
        raise SimulationError(
            f"sampled-data simulation{where} diverged: state {loop.state_labels[i]} is "
            f"{X[i, k]} at t = {ts[k]:.6g} s"
        )


def _options(method: Any, rtol: Any, atol: Any, substeps: Any, max_steps: Any) -> Method:
    return method_options(method, rtol=rtol, atol=atol, max_steps=max_steps, substeps=substeps)


def simulate_sampled(
    loop: SampledLoop,
    timepts: Any,
    inputs: Any = 0,
    initial_state: Any = 0,
    params: Mapping[str, Any] | None = None,
    *,
    method: str | CVODES | RK4 = "cvodes",
    rtol: float | None = None,
    atol: float | None = None,
    substeps: int | None = None,
    max_steps: int | None = None,
    codegen: bool | None = None,
) -> ct.TimeResponseData:
    """:func:`controlarm.simulate` of a :class:`SampledLoop` (same arguments).

    The response has two attributes besides those of ``control.TimeResponseData``:
    ``sample_times`` (shape ``(N,)``), the actual instants at which the samples
    at ``timepts`` were taken (``timepts`` itself without jitter), and
    ``measurements`` (shape ``(2 n, N)``), the ``q[i]`` then ``qd[i]`` the
    controller read there (with the noise, before its quantiser). With jitter
    the outputs are the arm's ``q``, ``qd`` at the actual instants (labelled
    with the nominal ``timepts``); ``tau`` is the torque computed from the
    sample, applied from ``sample_times + computation_delay``.
    """
    options = _options(method, rtol, atol, substeps, max_steps)
    T, idx, ts = _prepare(loop, timepts)
    shape = loop._shape()
    U = as_inputs(inputs, shape, T.size)
    X0 = as_state(initial_state, shape)
    pa, pc = loop.param_vectors(params)
    R = _sampled_inputs(U, T, ts)
    if loop.effects_active:
        rng = np.random.default_rng(loop.seed)
        X, Y, instants, M = effects_run(loop, options, codegen)(X0, R, pa, pc, ts, rng)
    else:
        X, Y = _run(loop, options, codegen)(X0, R, pa, pc)
        instants, M = ts, Y[: 2 * loop.n_links]
    _check(X, loop, instants)
    Y = with_joint_torque(loop.arm_side, X, Y, pa, loop.n_links)
    resp = ct.TimeResponseData(
        T,
        Y[:, idx],
        X[:, idx],
        U,
        params=dict(params or {}),
        output_labels=list(loop.output_labels),
        input_labels=list(loop.input_labels),
        state_labels=list(loop.state_labels),
        sysname=loop.name,
        title=f"Input/output response for {loop.name}",
        issiso=False,
    )
    return _with_samples(resp, instants[idx], M[:, idx])


def _with_samples(
    resp: ct.TimeResponseData, instants: np.ndarray, measured: np.ndarray
) -> ct.TimeResponseData:
    """``resp`` with ``sample_times`` (the actual instants) and ``measurements`` set."""
    resp.sample_times = instants
    resp.measurements = measured
    return resp


def _pick(loop: SampledLoop, options: Method, codegen: bool | None) -> Callable[..., tuple]:
    """The run of ``loop``: with its sensors and timing if they are on, else nominal."""
    return (
        effects_run(loop, options, codegen)
        if loop.effects_active
        else _run(loop, options, codegen)
    )


def _one(loop: SampledLoop, run: Callable[..., tuple], x0, R, vectors, ts, rng) -> tuple:
    """One simulation of a batch: states, outputs, actual instants, measurements."""
    if rng is None:
        X, Y = run(x0, R, *vectors)
        instants, M = ts, Y[: 2 * loop.n_links]
    else:  # simulation b draws the b-th realisation
        X, Y, instants, M = run(x0, R, *vectors, ts, rng)
    return X, with_joint_torque(loop.arm_side, X, Y, vectors[0], loop.n_links), instants, M


def simulate_sampled_batch(
    loop: SampledLoop,
    timepts: Any,
    inputs: Any = 0,
    initial_state: Any = 0,
    params: Sequence[Mapping[str, Any]] | None = None,
    *,
    method: str | CVODES | RK4 = "cvodes",
    rtol: float | None = None,
    atol: float | None = None,
    max_steps: int | None = None,
    errors: str = "raise",
    return_states: bool = False,
    summary: Callable[[ct.TimeResponseData], Any] | None = None,
    codegen: bool | None = None,
) -> Any:
    """:func:`controlarm.simulate_batch` of a :class:`SampledLoop`, in this process.

    Each simulation is one call of the same compiled run (nothing is rebuilt
    between them); the results are those of :func:`simulate_sampled`. With
    sensors or timing on, one generator (``default_rng(loop.seed)``) serves the
    batch in order: simulation 0 is :func:`simulate_sampled` with the same
    integer seed, the others independent realisations (a Monte Carlo).
    """
    if errors not in ERRORS:
        raise ValueError(f"errors must be one of {ERRORS}, got {errors!r}")
    options = _options(method, rtol, atol, None, max_steps)
    T, idx, ts = _prepare(loop, timepts)
    shape = loop._shape()
    N = T.size
    B, params, U, _, X0 = batch_arguments(shape, N, inputs, initial_state, params)
    vectors = [loop.param_vectors(p) for p in params]  # every key checked before the work
    run = _pick(loop, options, codegen)
    keep = summary is None
    Y = np.full((B, loop.noutputs, N), np.nan) if keep else None
    X = np.full((B, loop.nstates, N), np.nan) if keep and return_states else None
    reasons: list[str | None] = [None] * B
    summaries: list[Any] = [None] * B
    rng = np.random.default_rng(loop.seed) if loop.effects_active else None
    for b in range(B):
        R = _sampled_inputs(U[b], T, ts)
        Xb, Yb, instants, Mb = _one(loop, run, X0[b], R, vectors[b], ts, rng)
        try:
            _check(Xb, loop, instants, f" (simulation {b})")
        except SimulationError as exc:
            if errors == "raise":
                raise
            reasons[b] = str(exc)
            continue
        if Y is not None:  # kept, not summarised
            Y[b] = Yb[:, idx]
            if X is not None:
                X[b] = Xb[:, idx]
        elif summary is not None:
            resp = ct.TimeResponseData(
                T,
                Yb[:, idx],
                Xb[:, idx],
                U[b],
                output_labels=list(loop.output_labels),
                input_labels=list(loop.input_labels),
                state_labels=list(loop.state_labels),
                sysname=loop.name,
            )
            summaries[b] = summary(_with_samples(resp, instants[idx], Mb[:, idx]))
    return BatchResponse(
        time=T,
        outputs=Y,
        states=X,
        inputs=U,
        params=params,
        output_labels=tuple(loop.output_labels),
        state_labels=tuple(loop.state_labels),
        input_labels=tuple(loop.input_labels),
        sysname=loop.name,
        errors=tuple(reasons),
        summaries=None if keep else tuple(summaries),
    )
