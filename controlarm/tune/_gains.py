"""Gains and the optimiser's vector: log scale, key by key, link by link, written once."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import casadi as ca
import numpy as np

from .._typing import ArrayLike, Gains
from .._validation import did_you_mean

__all__ = ["DEFAULT_BOUNDS", "Bounds", "GainCoding"]


@dataclass(frozen=True, eq=False)
class GainCoding:
    """How per-link gains map to the optimiser's decision variables.

    The vector holds ``log(gain)`` key by key (in ``keys`` order), each key
    one entry per link: ``[log kp_1 .. log kp_n, log kd_1 .. log kd_n]``.
    Logarithms make the search scale-free and keep every gain positive.

    A key may instead be coded as a ratio: with ``ratios = {"ki": "kp"}`` the
    entries of ``ki`` are ``log(kp / ki)``, the logarithm of the integral
    time ``T_i`` of the PID's standard form, so that bounds on ``T_i`` (an
    integral that acts within a stated time) are bounds of the vector. The
    ratio's key must come before the coded key in ``keys``.

    A key may be coded as a damping ratio: with ``damping = {"kd": ("kp", J)}`` the
    entries of ``kd`` are ``log(kd / (2 sqrt(J kp)))``, the logarithm of the damping
    ratio ``zeta`` of joint ``i``'s loop on the inertia ``J_i``, so that ``kd`` follows
    ``kp`` (``kd = 2 zeta sqrt(J kp)``) and bounds on ``zeta`` are bounds of the
    vector; with ``kp`` coded alone, ``log kp`` within ``log (J w^2)`` bounds is a
    bandwidth ``w`` (:func:`~controlarm.tune.physical_bounds`).

    A key may also be coded as a product: with ``scales = {"kp": ("ku", s)}``
    the entries of ``kp`` are ``log(s * ku * kp)``. The fuzzy PD's ``ku * kp *
    s``, with ``s`` the slope of its FIS at the origin, is the proportional
    gain of its linear region, and bounds on it are bounds on the loop's
    stiffness, whatever the split between input and output scaling.

    Attributes
    ----------
    keys : tuple of str
    n : int
        Entries per key (links).
    lower, upper : ndarray
        Bounds of the vector (logarithms of the gain, or ratio, bounds).
    ratios : dict
        ``{key: over}``: ``key`` is coded as ``log(over / key)``.
    scales : dict
        ``{key: (by, s)}``: ``key`` is coded as ``log(s * by * key)``.
    damping : dict
        ``{key: (over, J)}``: ``key`` is coded as ``log(key / (2 sqrt(J over)))``,
        ``J`` one inertia per link.
    """

    keys: tuple[str, ...]
    n: int
    lower: np.ndarray
    upper: np.ndarray
    ratios: Mapping[str, str] = field(default_factory=dict)
    scales: Mapping[str, tuple[str, float]] = field(default_factory=dict)
    damping: Mapping[str, tuple[str, tuple[float, ...]]] = field(default_factory=dict)

    @classmethod
    def from_bounds(
        cls,
        keys: Sequence[str],
        n: int,
        bounds: Mapping[str, tuple[float, float]],
        ratios: Mapping[str, str] | None = None,
        scales: Mapping[str, tuple[str, float]] | None = None,
        damping: Mapping[str, tuple[str, Sequence[float]]] | None = None,
    ) -> GainCoding:
        """The coding of ``keys`` with ``n`` links; ``bounds[key]`` is (low, high) > 0,
        each a number or one per link (of ``over / key`` for a key in ``ratios``, of
        ``s * by * key`` for one in ``scales``, of the damping ratio for one in
        ``damping``)."""
        ratios = dict(ratios or {})
        scales = {k: (by, float(f)) for k, (by, f) in (scales or {}).items()}
        on: dict[str, tuple[str, tuple[float, ...]]] = {
            k: (over, tuple(float(v) for v in np.broadcast_to(np.asarray(J, float), (n,))))
            for k, (over, J) in (damping or {}).items()
        }
        coded = {*ratios, *scales}
        for key, (over, inertia) in on.items():
            if key not in keys or over not in keys or key in coded or over in {*coded, *on}:
                raise ValueError(f"damping {key}/{over}: both must be keys, coded alone")
            if not all(math.isfinite(v) and v > 0 for v in inertia):
                raise ValueError(f"damping {key}/{over}: inertias must be positive, got {inertia}")
        for key, over in ratios.items():
            if key not in keys or over not in keys or keys.index(over) > keys.index(key):
                raise ValueError(f"ratio {over}/{key}: both must be keys, {over!r} first")
        for key, (by, factor) in scales.items():
            if key not in keys or by not in keys or by in ratios or by in scales:
                raise ValueError(f"product {by}*{key}: both must be keys, {by!r} coded alone")
            if not factor > 0:
                raise ValueError(f"product {by}*{key}: the factor must be positive, got {factor}")
        lo = np.concatenate([_per_link(bounds[k][0], n, k) for k in keys])
        hi = np.concatenate([_per_link(bounds[k][1], n, k) for k in keys])
        return cls(tuple(keys), int(n), np.log(lo), np.log(hi), ratios, scales, on)

    def _gains(self, logs: dict, exp: Callable) -> dict:
        """Gains from the vector's per-key logarithms (the keys coded alone first, then
        ratios in key order and products)."""
        coded = {*self.ratios, *self.scales, *self.damping}
        out = {k: exp(logs[k]) for k in self.keys if k not in coded}
        for k in self.keys:
            if k in self.ratios:
                out[k] = out[self.ratios[k]] / exp(logs[k])
            elif k in self.scales:
                by, factor = self.scales[k]
                out[k] = exp(logs[k]) / (factor * out[by])
            elif k in self.damping:
                over, J = self.damping[k]
                numeric = exp is np.exp
                inertia = np.asarray(J) if numeric else ca.DM(J)
                root = (np.sqrt if numeric else ca.sqrt)(inertia * out[over])
                out[k] = 2 * root * exp(logs[k])
        return {k: out[k] for k in self.keys}

    @property
    def size(self) -> int:
        """Number of decision variables."""
        return len(self.keys) * self.n

    def decode(self, z: ArrayLike) -> dict[str, tuple[float, ...]]:
        """Per-link gains of a vector (its first :attr:`size` entries)."""
        z = np.asarray(z, float)[: self.size]
        n = self.n
        logs = {k: z[j * n : (j + 1) * n] for j, k in enumerate(self.keys)}
        return {k: tuple(float(v) for v in g) for k, g in self._gains(logs, np.exp).items()}

    def encode(self, gains: Gains) -> np.ndarray:
        """The vector of per-link gains (a scalar is used for every link)."""
        g = {k: np.broadcast_to(np.asarray(gains[k], float), (self.n,)) for k in self.keys}

        def coded(k: str) -> np.ndarray:
            if k in self.ratios:
                return np.log(g[self.ratios[k]] / g[k])
            if k in self.scales:
                by, factor = self.scales[k]
                return np.log(factor * g[by] * g[k])
            if k in self.damping:
                over, J = self.damping[k]
                return np.log(g[k] / (2 * np.sqrt(np.asarray(J) * g[over])))
            return np.log(g[k])

        return np.concatenate([coded(k) for k in self.keys])

    def middle(self) -> dict[str, tuple[float, ...]]:
        """The geometric middle of the bounds: placeholder gains."""
        return self.decode(0.5 * (self.lower + self.upper))

    def symbolic(self, x: ca.MX) -> dict[str, ca.MX]:
        """The gains as CasADi expressions of the decision vector ``x``."""
        n = self.n
        return self._gains({k: x[j * n : (j + 1) * n] for j, k in enumerate(self.keys)}, ca.exp)

    def variable_names(self) -> list[str]:
        """One name per decision variable, as coded: ``"kp Link 1"``, ``"kp/ki Link 1"``
        (a ratio), ``"ku*kp Link 1"`` (a product), ``"damping ratio (kd) Link 1"``."""
        names = []
        for k in self.keys:
            coded = k
            if k in self.ratios:
                coded = f"{self.ratios[k]}/{k}"
            elif k in self.scales:
                coded = f"{self.scales[k][0]}*{k}"
            elif k in self.damping:
                coded = f"damping ratio ({k})"
            names += [f"{coded} Link {i + 1}" for i in range(self.n)]
        return names


_Span = tuple[Any, Any]  # (low, high), each a float or a tuple of floats (one per link)

DEFAULT_BOUNDS: Mapping[str, _Span | None] = MappingProxyType(
    {
        "kp": (1.0, 3000.0),
        "ki": (0.1, 3000.0),
        "kd": (0.1, 500.0),
        "ku": (1.0, 500.0),
        "integral_time": (0.01, 2.0),
        "damping": None,
    }
)
"""Bounds of the gains the kinds share by name, where neither the problem nor a kind
says otherwise (a kind declares its own, :attr:`ControllerKind.bounds`)."""


def _span(key: str, value: Any) -> _Span | None:
    """``value`` as ``(low, high)`` with ``0 < low < high``, each a number or one per link
    (None kept: a coding switched off)."""
    if value is None:
        return None
    try:
        lo, hi = value  # anything: what is not two numbers (or two rows) is reported
        a, b = np.broadcast_arrays(np.asarray(lo, float), np.asarray(hi, float))
        ok = a.ndim <= 1 and a.size > 0 and bool(np.all(np.isfinite(a) & np.isfinite(b)))
        ok = ok and bool(np.all((a > 0) & (a < b)))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(
            f"bounds.{key} must be (low, high) with 0 < low < high (each a number or one per "
            f"link), got {value!r}"
        )
    if a.ndim == 0:
        return (float(a), float(b))
    return (tuple(float(v) for v in a), tuple(float(v) for v in b))


def _per_link(value: Any, n: int, key: str) -> np.ndarray:
    """A bound's side, one entry per link (a number is every link's)."""
    arr = np.asarray(value, float)
    if arr.ndim == 1 and arr.size != n:
        raise ValueError(f"bounds.{key} has {arr.size} entries per side for {n} links")
    return np.broadcast_to(arr, (n,)).astype(float)


@dataclass(frozen=True, init=False)
class Bounds(Mapping[str, "_Span | None"]):
    """Lower and upper bounds of gains by name, each a number (every link's) or one
    per link.

    A mapping ``{gain: (low, high)}`` of the bounds given; a gain left out
    gets its controller kind's default (:attr:`ControllerKind.bounds
    <controlarm.tune.ControllerKind.bounds>`; for a controller system, the
    shared defaults of :data:`DEFAULT_BOUNDS`). The optimiser works on the
    logarithm of the gains, so bounds are positive. Attribute access reads
    a bound as the problem would without a kind of its own: ``Bounds().kp``
    is ``(1.0, 3000.0)``.

    Parameters
    ----------
    table : mapping, optional
        ``{gain: (low, high)}``; the keywords are added to it.
    **gains : (float, float) or None
        Bounds by gain name, e.g. ``kp=(1, 3000)``. The kinds' gains:
        ``kp``, proportional gain, N m/rad (for the fuzzy PD, the
        proportional gain of its linear region ``ku kp s1``, ``s1`` the FIS's
        slope at the origin, 1/2 for the paper's; its ``kp``, 1/rad, follows
        from ``ku``); ``ki``, integral gain, N m/(rad s); ``kd``, derivative
        gain, N m s/rad (for the fuzzy PD ``ku kd s2`` likewise); ``ku``, the
        fuzzy controller's output gain, N m; ``integral_time``, the PID
        kind's ``T_i = kp / ki``, s (default 0.01 to 2): the tuner searches
        ``kp`` and ``T_i`` (the PID's standard form) and ``ki = kp / T_i``, so
        that the integral acts within about the settling time; with it the
        ``ki`` bounds are not used, and None searches ``ki`` within ``ki``
        instead. ``damping``, the PD and PID kinds' damping ratio
        ``zeta = kd / (2 sqrt(J kp))`` on each joint's inertia envelope ``J``
        (:func:`~controlarm.tune.joint_inertia`; default None: ``kd`` within
        its own bounds): the tuner then searches ``kp`` and ``zeta``, and the
        ``kd`` bounds are not used (a URDF problem's default,
        :func:`~controlarm.tune.physical_bounds`). A side may be one value per
        link, e.g. ``kp=((10, 10, 1), (5000, 5000, 50))``. A controller system's
        tunable parameters take bounds under their own names.

    Examples
    --------
    >>> from controlarm.tune import Bounds
    >>> b = Bounds(kp=(1, 10))
    >>> b.kp, b["kp"], b.kd, dict(b)
    ((1.0, 10.0), (1.0, 10.0), (0.1, 500.0), {'kp': (1.0, 10.0)})
    """

    table: tuple[tuple[str, _Span | None], ...]

    def __init__(
        self, table: Mapping[str, _Span | None] | None = None, **gains: _Span | None
    ) -> None:
        given = {**(dict(table) if table is not None else {}), **gains}
        for key in given:
            if not isinstance(key, str) or not key.isidentifier():
                raise ValueError(f"bounds keys are gain names, got {key!r}")
        items = tuple(sorted((k, _span(k, v)) for k, v in given.items()))
        object.__setattr__(self, "table", items)

    def __getitem__(self, key: str) -> _Span | None:
        for k, v in self.table:
            if k == key:
                return v
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return (k for k, _ in self.table)

    def __len__(self) -> int:
        return len(self.table)

    def __getattr__(self, name: str) -> _Span | None:
        # only for names not found the normal way: a gain's bound, given or shared default
        if name.startswith("_"):
            raise AttributeError(name)
        own = dict(self.__dict__.get("table", ()))
        if name in own:
            return own[name]
        if name in DEFAULT_BOUNDS:
            return DEFAULT_BOUNDS[name]
        known = sorted({*own, *DEFAULT_BOUNDS})
        raise AttributeError(
            f"Bounds has no bounds for {name!r} (it has {known}){did_you_mean(name, known)}"
        )

    def __repr__(self) -> str:
        return f"Bounds({', '.join(f'{k}={v!r}' for k, v in self.table)})"

    def replace(self, **changes: _Span | None) -> Bounds:
        """These bounds with some changed or added."""
        return Bounds(self, **changes)

    def of(self, key: str, defaults: Mapping[str, _Span | None] = DEFAULT_BOUNDS) -> _Span | None:
        """The (low, high) bounds of gain ``key``: given, else ``defaults[key]``.

        None where the bounds or the defaults say None (a coding switched off).

        Raises
        ------
        ValueError
            When neither has bounds for ``key``; the message names it.
        """
        if key in self:
            return self[key]
        if key in defaults:
            return _span(key, defaults[key])
        known = sorted({*self, *defaults})
        raise ValueError(
            f"no bounds for gain {key!r}: give Bounds({key}=(low, high)) "
            f"(bounds known: {known}){did_you_mean(key, known)}"
        )
