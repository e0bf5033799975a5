r"""Disturbance rejection: :class:`DisturbanceRejection`, a torque step at the joints while
the loop holds its position (:attr:`Scenario.disturbance
<controlarm.tune.Scenario.disturbance>`).

**The scenario.** The reference is constant at the scenario's ``initial`` angles
``q0``; the loop starts at rest at its equilibrium there (the *held* state: a PD
without gravity compensation sags by its static error, a PID's integrator holds
gravity), found by Newton on the loop's state equation with no disturbance (in the NLP
unrolled on the smoothed loop, in the exact check on the exact one), and from t = 0 a
constant torque ``d`` is added at the joints, through the closed loop's inputs ``d[i]``
(:func:`controlarm.closed_loop` with ``disturbance=True``). A sampled controller's loop
adds them to the torque it holds over each sample (``tau_k + d``: the push acts from the
instant t = 0 on, exactly), in the NLP's sampled shooting and in the exact check alike;
its held state is the fixed point of the per-sample map.

**NLP rows.** With ``e = q - q_held`` on the constraint grid ``t_k``, per joint:
``(e(t_k) / (keep e_peak))^2 - 1 <= 0``, and the same of the loop's equilibrium under
the disturbance, ``q_eq - q_held`` (for all time: a response may creep up to it); with
``recovery``: ``(e(t_k) / (keep band))^2 - 1 <= 0`` for every ``t_k >= recovery``, and
``q_eq - q_held`` within the band, so the bound holds for all time, not only up to the
window's end (``keep = 1 - m``).

**Exact check.** On the verification's run (the exact loop from the held state with the
disturbance, simulated until at rest): the peak is ``max_t |q - q_held|`` over the whole
run, or ``|q_eq - q_held|`` where that is larger (the run ends within the convergence
tolerance of the rest; ``inf`` without a stable rest); the recovery is the time from
which ``|q - q_held| <= band`` holds until the end (the crossing interpolated between
samples; 0 if the response never leaves the band), ``inf`` if the run ends outside the
band or the equilibrium under the disturbance is outside it (a PD's static error
``d / k`` larger than the band never recovers).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from .._closed_loop import closed_loop
from ..controllers import step
from ..metrics import StepMetrics, step_metrics
from ._requirement import (
    CheckData,
    NLPSignals,
    PerJoint,
    Requirement,
    Row,
    joint_values,
    per_joint,
)

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "BAND_FRACTION",
    "DisturbanceRejection",
    "carried_params",
    "disturbance_inputs",
    "disturbance_metrics",
    "held_inputs",
    "held_start",
    "recovery_time",
    "refuse_many_arms",
    "scenario_loop",
]

BAND_FRACTION = 0.1
"""The recovery band without ``band``: this fraction of each joint's peak limit."""
_METRICS_BAND = 0.5  # a disturbance run's settling band in its step metrics, of 1 rad


@dataclass(frozen=True, init=False)
class DisturbanceRejection(Requirement):
    """A torque step at the joints while the loop holds its position: the largest joint
    deviation, and the time by which each joint is back in a band for good.

    Only scenarios with a disturbance (``Scenario(disturbance=...)``) have its rows and
    its check (see :mod:`controlarm.tune._disturbance`); deviations are from the held
    position, the loop's equilibrium before the disturbance.

    Parameters
    ----------
    peak : float or tuple of float
        Largest ``|q - q_held|`` over the whole run, rad, one for every joint or one
        per joint.
    recovery : float, tuple of float or None
        Time after the disturbance (s) from which every joint stays within ``band``
        of the held position, for all time (None: no bound).
    band : float, tuple of float or None
        Half-width of the recovery band, rad (None: ``BAND_FRACTION`` = 10 % of the
        joint's ``peak``). A PD leaves a static error ``d / k`` under a constant
        torque: the band must hold it.

    Examples
    --------
    >>> from controlarm.tune import DisturbanceRejection
    >>> req = DisturbanceRejection(0.05, recovery=(0.5, 0.5, 1.0))
    >>> req.label, req.recovery_label, req.bands(3).round(9).tolist()
    ('disturbance peak (rad)', 'disturbance recovery (s)', [0.005, 0.005, 0.005])
    """

    limit: PerJoint
    recovery: PerJoint | None
    band: PerJoint | None
    name: ClassVar[str] = "disturbance peak"
    unit: ClassVar[str] = "rad"
    positive: ClassVar[bool] = True

    def __init__(
        self, peak: PerJoint, recovery: PerJoint | None = None, band: PerJoint | None = None
    ) -> None:
        object.__setattr__(self, "limit", peak)
        object.__setattr__(
            self, "recovery", per_joint("disturbance_recovery", recovery, positive=True)
        )
        object.__setattr__(self, "band", per_joint("disturbance_band", band, positive=True))
        if self.band is not None and self.recovery is None:
            raise ValueError(
                f"disturbance_band needs disturbance_recovery (the time to be in it), got "
                f"band = {band!r} and recovery = None"
            )
        self.__post_init__()

    @property
    def peak(self) -> PerJoint:
        """The largest deviation allowed, rad."""
        return self.limit

    @property
    def recovery_label(self) -> str:
        """The recovery check's label."""
        return "disturbance recovery (s)"

    def bands(self, n: int) -> np.ndarray:
        """The recovery band of each of ``n`` joints, rad."""
        if self.band is not None:
            return joint_values("disturbance_band", self.band, n)
        return BAND_FRACTION * self.limits(n)

    def recoveries(self, n: int) -> np.ndarray:
        """The recovery time of each of ``n`` joints, s (nan: no bound)."""
        if self.recovery is None:
            return np.full(n, math.nan)
        return joint_values("disturbance_recovery", self.recovery, n)

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        if s.disturbance is None:
            return []
        e = s.deviation[i, :]
        peak = s.keep * limit
        rows = [
            Row(((e / peak) ** 2).T - 1, self.name),
            Row((s.rest_deviation[i] / peak) ** 2 - 1, "disturbance peak at rest"),
        ]
        n = int(s.deviation.shape[0])
        t_rec = float(self.recoveries(n)[i])
        if math.isnan(t_rec):
            return rows
        late = np.flatnonzero(s.grid >= t_rec - 1e-9)
        if late.size == 0:
            raise ValueError(
                f"requirements.disturbance_recovery: the tuning window's constraint grid "
                f"ends at {s.grid[-1]:g} s, before the recovery time {t_rec:g} s; lengthen "
                "solver.duration"
            )
        band = s.keep * float(self.bands(n)[i])
        rows.append(Row(((e[:, late] / band) ** 2).T - 1, "disturbance recovery"))
        rows.append(Row((s.rest_deviation[i] / band) ** 2 - 1, "disturbance rest in band"))
        return rows

    def checks(self, data: CheckData, n: int) -> list[tuple[int, float, float]]:
        return [] if data.disturbance is None else super().checks(data, n)

    def labelled_checks(self, data: CheckData, n: int) -> list[tuple[str, int, float, float]]:
        out = super().labelled_checks(data, n)
        if data.disturbance is None or self.recovery is None:
            return out
        lims, bands = self.recoveries(n), self.bands(n)
        e, t = _deviations(data)
        rest = _rest_deviation(data)
        for i in range(n):
            value = math.inf
            if e is not None and abs(rest[i]) <= bands[i]:
                value = recovery_time(t, e[i], float(bands[i]))
            out.append((self.recovery_label, i + 1, value, float(lims[i])))
        return out

    def value(self, data: CheckData, i: int) -> float:
        e, _ = _deviations(data)
        rest = _rest_deviation(data)
        if e is None or not math.isfinite(rest[i]):
            return math.inf
        # for all time: the run ends within the convergence tolerance of the rest, which a
        # response creeping up to its offset reaches only in the limit
        return max(float(np.max(np.abs(e[i]))), abs(float(rest[i])))


def recovery_time(t: np.ndarray, e: np.ndarray, band: float) -> float:
    """The time from which ``|e| <= band`` holds until the end of the record: the last
    crossing of the band, interpolated between samples (``t[0]`` if never outside, inf if
    the last sample is outside).

    Examples
    --------
    >>> import numpy as np
    >>> from controlarm.tune._disturbance import recovery_time
    >>> recovery_time(np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 0.3, 0.1, 0.0]), 0.2)
    1.5
    """
    outside = np.flatnonzero(~(np.abs(e) <= band))
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1])
    if k == t.size - 1:
        return math.inf
    a, b = abs(float(e[k])), abs(float(e[k + 1]))
    frac = (a - band) / (a - b) if a != b else 1.0
    return float(t[k] + frac * (t[k + 1] - t[k]))


def _deviations(data: CheckData) -> tuple[np.ndarray | None, np.ndarray]:
    """``q - q_held`` on the response's times (n, N; None without a response or a held
    position) and the times (memoised in the check's data)."""
    key = "disturbance deviations"
    if key not in data._memo:
        resp = data.response
        if resp is None or data.held is None:
            data._memo[key] = (None, np.zeros(0))
        else:
            held = np.asarray(data.held, float)
            labels = list(resp.output_labels)
            rows = [labels.index(f"q[{i}]") for i in range(held.size)]
            q = np.asarray(resp.outputs)[rows]
            data._memo[key] = (q - held[:, None], np.asarray(resp.time, float))
    return data._memo[key]


def _rest_deviation(data: CheckData) -> np.ndarray:
    """The equilibrium under the disturbance minus the held angles (inf where unknown)."""
    eq, held = data.equilibrium, data.held
    if held is None:
        return np.full(0, math.inf)
    n = np.asarray(held).size
    if eq is None or not (eq.found and eq.stable):
        return np.full(n, math.inf)
    return np.asarray(eq.state[:n], float) - np.asarray(held, float)


def scenario_loop(arm: Any, controller: Any, scenarios: Any) -> Any:
    """The closed loop of ``arm`` and ``controller`` for ``scenarios``: with the
    disturbance inputs ``d[i]`` when one of them has a disturbance (a sampled
    controller's loop adds them to the torque it holds over each sample). For one
    scenario with a payload, the loop that scenario runs: ``arm`` carrying it
    (:meth:`~controlarm.tune.Scenario.carrying`; the NLP's loop for several scenarios
    takes each one's arm as its parameters, :func:`carried_params`)."""
    scenarios = tuple(scenarios)
    pushed = [sc.name for sc in scenarios if sc.disturbance is not None]
    if len(scenarios) == 1:
        arm = scenarios[0].carrying(arm)
    return closed_loop(arm, controller, disturbance=bool(pushed))


def carried_params(slices: Mapping[str, slice], scenario: Any, P: Any) -> Any:
    """The NLP loop's parameter vector ``P`` (CasADi) of a scenario's arm, with its
    ``payload`` added at the tip for the run from t = 0 (``P`` itself without one; the
    held start is found on ``P``, without it). ``slices``: the loop's parameter layout,
    the arm's keyed ``arm.<key>``."""
    if scenario.payload is None:
        return P
    sl = slices["arm.payload"]
    shift = np.zeros(int(P.numel()))
    shift[sl.start] = scenario.payload
    return P + shift


def _without_payload(rest: Any, scenario: Any, p: np.ndarray) -> np.ndarray:
    """The exact loop's parameter vector ``p`` (its arm carrying the scenario's payload:
    :func:`scenario_loop`) with the payload taken off: the arm before the pick-up."""
    if scenario.payload is None:
        return p
    if rest.sample_time is None:
        slices = rest.block.param_slices()
    else:  # the arm's parameters first
        slices = rest.loop.arm_block.param_slices()
    keys = [k for k in slices if k.endswith(".payload")]
    if len(keys) != 1:
        raise ValueError(
            f"scenario {scenario.name!r}: a payload scenario needs an arm with one tip payload "
            f"parameter, the loop has {keys}"
        )
    out = np.array(p, float)
    out[slices[keys[0]].start] -= scenario.payload
    return out


def refuse_many_arms(scenario: Any) -> None:
    """Raise unless ``scenario``, the first, is one the check on many arms
    (:func:`~controlarm.tune._verify.check_arms`) simulates: a step or a trajectory."""
    if scenario.disturbance is not None:
        what = "a payload picked up" if scenario.payload is not None else "a disturbance"
        raise ValueError(
            f"the check on many arms runs the problem's first scenario, here "
            f"{scenario.name!r} with {what}, which it does not simulate: put a step "
            "or a trajectory first"
        )


def disturbance_inputs(scenario: Any, timepts: np.ndarray, loop: Any = None) -> np.ndarray:
    """A disturbance scenario's inputs: the constant reference at its ``initial`` angles
    (``q_ref``, shape (n, N), without ``loop``) or the loop's whole input array by label,
    the disturbance ``d[i]`` constant from t = 0."""
    n = len(scenario.initial)
    ref = step((0.0,) * n, initial=scenario.initial)
    if loop is None:
        return ref.evaluate(timepts)[0]
    U = ref.inputs_for(loop, timepts)
    for i, d in enumerate(scenario.disturbance):
        U[_d_row(loop.input_labels, i)] = d
    return U


def held_inputs(U: np.ndarray, labels: Any) -> np.ndarray:
    """The loop's inputs at rest before the disturbance: the first column of ``U`` with
    every ``d[i]`` zero."""
    u = np.array(U[:, 0], float)
    u[[k for k, s in enumerate(labels) if s.startswith("d[")]] = 0.0
    return u


def _d_row(labels: Any, i: int) -> int:
    labels = list(labels)
    if f"d[{i}]" not in labels:
        raise ValueError(
            f"a disturbance scenario needs a loop with disturbance inputs d[i], got inputs "
            f"{labels}"
        )
    return labels.index(f"d[{i}]")


def held_start(rest: Any, scenario: Any, u_hold: np.ndarray, p: np.ndarray) -> np.ndarray | None:
    """The exact loop's held state: its equilibrium under the constant reference with no
    disturbance, found from rest at the scenario's ``initial`` angles (``rest``: the
    loop's :class:`~controlarm.tune._equilibrium.LoopRest`; a payload scenario's on its
    arm without the payload, ``p`` being the loop's, with it); None where it has no
    stable one (the gains then fail the disturbance's requirements: nothing holds)."""
    guess = np.zeros(rest.nstates)
    guess[: len(scenario.initial)] = scenario.initial
    x, eig = rest.find(u_hold, _without_payload(rest, scenario, p), [guess])
    if x is None or not rest.stability(eig)[0]:
        return None
    return x


def disturbance_metrics(
    scenario: Any, resp: ct.TimeResponseData, held: np.ndarray | None
) -> StepMetrics:
    """Step metrics of a disturbance scenario's run, for the report and the torque limit:
    measured as if the loop had stepped onto its held angles from one ``amplitude`` (1 rad)
    away, with a settling band of half that (``_METRICS_BAND``). The peak torque is the
    run's; the settling time is 0 unless the push carries a joint 0.5 rad from its hold, so
    it never holds back the worst settling time the settling search tightens (its rows are
    the steps'); the step's shape is not checked there."""
    amp = np.array(scenario.amplitude)
    held = np.array(scenario.initial) if held is None else held
    return step_metrics(
        resp,
        reference=held,
        yinit=held - amp,
        step_time=0.0,
        settling_threshold=_METRICS_BAND,
    )
