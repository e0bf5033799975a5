"""The results of :func:`~controlarm.metrics.step_metrics`, and the names of their metrics."""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, overload

from .._validation import did_you_mean
from ._options import Band


def _nan_key(obj: Any) -> Any:
    """Fields of a frozen dataclass as nested tuples, NaN replaced by None.

    NaN marks "not available", so two results that both lack a value are
    equal (and hash alike), which plain float comparison would deny.
    """
    if isinstance(obj, float):
        return None if math.isnan(obj) else obj
    if isinstance(obj, tuple):
        return tuple(_nan_key(v) for v in obj)
    if hasattr(obj, "__dataclass_fields__"):
        return (type(obj).__name__, *(_nan_key(getattr(obj, f.name)) for f in fields(obj)))
    return obj


def _metric(label: str, unit: str) -> Any:
    return field(metadata={"label": label, "unit": unit, "kind": "metric"})


def _input(label: str, unit: str) -> Any:
    return field(metadata={"label": label, "unit": unit, "kind": "input"})


@dataclass(frozen=True, eq=False)
class LinkMetrics:
    """Step-response metrics of one link (one signal), and how they were measured.

    Equality treats NaN fields (not available) as equal.  Times are in
    seconds and measured from ``step_time``; ``overshoot`` and
    ``undershoot`` are percent of the step ``|target - yinit|``; values are in
    the unit of the signal (rad for joint angles).  See :func:`step_metrics`
    for every definition.

    Attributes
    ----------
    label : str
        ``"Link 1"``, ``"Link 2"``, ... (1-based, as in reports).
    signal : str
        The measured signal, ``"q[0]"`` for a response, ``"y[0]"`` for an array.
    rise_time : float
        Time from the ``rise_limits[0]`` to the ``rise_limits[1]`` crossing;
        ``inf`` if the upper level is never reached.
    settling_time : float
        Time after which the response stays in the settling band; ``inf`` if
        the last sample is outside it.
    overshoot, undershoot : float
        Percent of the step, non-negative.
    peak : float
        Value of the response at its largest excursion from ``yinit`` in the
        direction of the step (signed, in signal units).
    peak_time : float
        Time of ``peak``.
    steady_state_error : float
        ``reference - final_value``; NaN when no reference is known.
    settling_min, settling_max : float
        Minimum and maximum of the response once it has risen (samples at or
        after the upper rise crossing); NaN if it never rises.
    iae, ise, itae : float
        Integrals of ``|e|``, ``e**2`` and ``t |e|`` from the step to the end,
        ``e = reference - y``; NaN when no reference is known.
    peak_torque : float
        ``max |tau|`` over the whole record; NaN when no torque is available.
    torque_squared_integral : float
        Integral of ``tau**2`` over the whole record (N^2 m^2 s); NaN when no
        torque is available.
    reference : float
        Reference (commanded final value); NaN if not known.
    yinit : float
        Initial value the levels are measured from.
    target : float
        Value the levels are measured towards: ``reference`` for
        ``band="reference"``, ``final_value`` for ``band="final"``.
    final_value : float
        Last sample of the response.
    step_time : float
        Time of the step (absolute, in the response's time base).
    rise_start_time : float
        Time (from the step) of the lower rise crossing; ``inf`` if never.
    band : {"reference", "final"}
        Which target was used.
    settling_threshold : float
        Half-width of the settling band, as a fraction of the step.
    rise_limits : tuple of float
        Lower and upper rise levels, as fractions of the step.
    """

    label: str
    signal: str
    rise_time: float = _metric("Rise time", "s")
    settling_time: float = _metric("Settling time", "s")
    overshoot: float = _metric("Overshoot", "%")
    undershoot: float = _metric("Undershoot", "%")
    peak: float = _metric("Peak", "rad")
    peak_time: float = _metric("Peak time", "s")
    steady_state_error: float = _metric("Steady-state error", "rad")
    settling_min: float = _metric("Settling min", "rad")
    settling_max: float = _metric("Settling max", "rad")
    iae: float = _metric("IAE", "rad s")
    ise: float = _metric("ISE", "rad^2 s")
    itae: float = _metric("ITAE", "rad s^2")
    peak_torque: float = _metric("Peak torque", "N m")
    torque_squared_integral: float = _metric("Integral of torque^2", "N^2 m^2 s")
    reference: float = _input("Reference", "rad")
    yinit: float = _input("Initial value", "rad")
    target: float = _input("Target", "rad")
    final_value: float = _input("Final value", "rad")
    step_time: float = _input("Step time", "s")
    rise_start_time: float = _input("Rise start time", "s")
    band: Band = "reference"
    settling_threshold: float = 0.02
    rise_limits: tuple[float, float] = (0.1, 0.9)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LinkMetrics):
            return NotImplemented
        return _nan_key(self) == _nan_key(other)

    def __hash__(self) -> int:
        return hash(_nan_key(self))

    def to_step_info(self) -> dict[str, float]:
        """Return the metrics under python-control's :func:`control.step_info` keys.

        Values keep controlarm's definitions (interpolated crossings, levels
        from ``yinit``, times from ``step_time``); ``Peak`` is ``abs(peak)``
        and ``SteadyStateValue`` is ``final_value``.

        Returns
        -------
        dict
            Keys ``RiseTime``, ``SettlingTime``, ``SettlingMin``,
            ``SettlingMax``, ``Overshoot``, ``Undershoot``, ``Peak``,
            ``PeakTime``, ``SteadyStateValue``.
        """
        return {
            "RiseTime": self.rise_time,
            "SettlingTime": self.settling_time,
            "SettlingMin": self.settling_min,
            "SettlingMax": self.settling_max,
            "Overshoot": self.overshoot,
            "Undershoot": self.undershoot,
            "Peak": abs(self.peak),
            "PeakTime": self.peak_time,
            "SteadyStateValue": self.final_value,
        }

    def as_dict(self) -> dict[str, Any]:
        """Return every field as a plain ``dict`` (``rise_limits`` as a list)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["rise_limits"] = list(self.rise_limits)
        return out


#: Names of the metric fields of :class:`LinkMetrics`, in report order.
METRIC_NAMES: tuple[str, ...] = tuple(
    f.name for f in fields(LinkMetrics) if f.metadata.get("kind") == "metric"
)
_META = {f.name: f.metadata for f in fields(LinkMetrics) if f.metadata}


def metric_label(name: str) -> str:
    """Return the human label of a :class:`LinkMetrics` field, e.g. ``"Rise time"``."""
    return _META[_check_metric_name(name, _META)]["label"]


def metric_unit(name: str) -> str:
    """Return the unit of a :class:`LinkMetrics` field, e.g. ``"s"`` or ``"%"``."""
    return _META[_check_metric_name(name, _META)]["unit"]


def _check_metric_name(name: str, known: Sequence[str] | Mapping[str, Any]) -> str:
    if name not in known:
        raise ValueError(
            f"unknown metric {name!r}{did_you_mean(name, known)}; known: {', '.join(known)}"
        )
    return name


@dataclass(frozen=True)
class StepMetrics(Sequence[LinkMetrics]):
    """Step metrics of every link: a read-only sequence of :class:`LinkMetrics`.

    Index by position (``m[0]`` is link 1), by label (``m["Link 1"]``) or by
    signal (``m["q[0]"]``); iterate; ``len(m)`` is the number of links.

    Attributes
    ----------
    links : tuple of LinkMetrics
    """

    links: tuple[LinkMetrics, ...]

    @overload
    def __getitem__(self, key: int | str) -> LinkMetrics: ...
    @overload
    def __getitem__(self, key: slice) -> StepMetrics: ...
    def __getitem__(self, key: int | str | slice) -> LinkMetrics | StepMetrics:
        if isinstance(key, slice):
            return StepMetrics(self.links[key])
        if isinstance(key, str):
            for link in self.links:
                if key in (link.label, link.signal):
                    return link
            names = [lk.label for lk in self.links] + [lk.signal for lk in self.links]
            raise KeyError(f"no link {key!r}{did_you_mean(key, names)}; have {', '.join(names)}")
        return self.links[key]

    def __len__(self) -> int:
        return len(self.links)

    def __iter__(self) -> Iterator[LinkMetrics]:
        return iter(self.links)

    @property
    def labels(self) -> tuple[str, ...]:
        """Link labels, ``("Link 1", ...)``."""
        return tuple(link.label for link in self.links)

    def to_step_info(self) -> list[dict[str, float]]:
        """Return one :meth:`LinkMetrics.to_step_info` dict per link."""
        return [link.to_step_info() for link in self.links]
