"""A FIS's numbers as box-bounded decision variables, its constraints kept by construction.

The tuner's NLP has box bounds on its decision variables and rows of its requirements;
it has no rows of its own for a FIS. :class:`FISCoding` maps a box to the numbers of
:func:`~controlarm.fuzzy.fis_parameters` so that every point of the box (and every point
near it, where IPOPT relaxes its bounds) gives an ordered, overlapping, covering FIS.

Per input (``trimf`` MFs ``[a_k, b_k, c_k]`` sorted by peak, ``K`` of them):

* **peaks** in a fixed interval ``(P_lo, P_hi)`` as cumulative shares: the ``K + 1``
  gaps ``P_lo -> b_1 -> ... -> b_K -> P_hi`` are ``G_j exp(y_j)`` (``G_j`` the start
  FIS's gaps, the last one's ``y`` fixed at 0), normalised to the interval, so
  ``P_lo < b_1 < ... < b_K < P_hi`` for every ``y``. ``P_lo`` is halfway between the
  first MF's left foot and ``min(b_1, lo)``, ``P_hi`` likewise on the right;
* **outer feet** beyond the interval: ``a_1 = P_lo - E exp(e)``, ``c_K = P_hi + E' exp(e')``,
  so the outermost MFs always reach past the range's ends (coverage) and their own
  order holds;
* **inner feet** as shares of the gap ``D_k = b_{k+1} - b_k`` between neighbouring
  peaks: ``c_k = b_k + D_k rho exp(r)``, ``a_{k+1} = b_{k+1} - D_k lambda exp(l)``
  (``rho``, ``lambda`` the start FIS's), so ``a < b < c`` for every value; the bounds
  on ``r`` and ``l`` keep ``c_k - a_{k+1} = D_k (rho' + lambda' - 1)`` above the
  description's gap (the neighbours overlap) over the whole box, and a foot that
  reaches the neighbouring peak in the start FIS (share ``>= 1``, as the paper's
  Ruspini triangles do) keeps its share: a fixed variable (bounds ``[0, 0]``), so the
  foot moves with the peaks. Reaching the peak, no flat zone opens around it (without
  this, a tuning run opened one around the rate input's zero: the rate gain at rest
  was 0 and the loop oscillated undamped there, an eigenvalue on the imaginary axis);
  not moving past it, no thin zone opens either (within a foot's excess past the
  peak three MFs fire and the surface is twice as steep: at the rest point, the rate
  input's Z peak, IPOPT's first point, the feet pushed 0.4 % inside their bounds,
  doubled the loop's stiffness at rest). A Ruspini start stays a partition.

Sugeno consequents are the decision variables themselves (no natural order), within
the description's bounds. ``radius`` in (0, 1] shrinks every box toward the start FIS
(``y``, ``e``, ``r``, ``l`` within ``radius log 3``, consequents within ``radius`` times
the output range's width): the regularisation toward the start, as a trust region.

``symmetric=True`` (an odd surface, ``u(-x) = -u(x)``: the same response to a step up
and down) codes each input's lower half only, for an FIS whose ranges, MFs and rules
are symmetric about 0: the ``h = K // 2`` lowest peaks are cumulative shares of
``(P_lo, 0)`` (the ``h + 1`` gaps ``P_lo -> b_1 -> ... -> b_h -> 0``), the low end's
outer foot and the inner feet as above; MF ``K+1-k`` is ``[-c_k, -b_k, -a_k]``, the
middle MF of an odd ``K`` is ``[a, 0, -a]`` (its left foot a share of the gap from
``b_h``), and the central pair of an even ``K`` (peaks ``b_h`` and ``-b_h``, gap
``D = -2 b_h``) has one foot share, ``c_h = b_h + D rho exp(r)``, ``a_{h+1} = -c_h``.
The consequents are :func:`~controlarm.fuzzy.fis_parameters`'s free half with
``symmetric=True``: a rule and its mirror rule (every MF ``k`` replaced by ``n+1-k``)
conclude ``c`` and ``-c`` (a ``linear`` one the same coefficients and the opposite
constant; a rule that is its own mirror concludes 0 at 0). Every bound above, on the
half, keeps the whole FIS ordered, overlapping and covering (its rows are mirror
images), with about half the variables (the paper's FIS: 10 instead of 23);
:attr:`FISCoding.spec`, the vector :meth:`FISCoding.values` gives, is still the whole
description.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._typing import ArrayLike, Gains
from ..fuzzy import FIS, FISParameters, fis_parameters
from ._fis_inputs import (
    _check_symmetric,
    _Input,
    _input_plan,
    _mf_values,
    _Mirrored,
    _mirrored_plan,
    _mirrored_values,
    _Plan,
)
from ._gains import GainCoding

__all__ = ["FISCoding", "FISGainCoding"]

Tie = tuple[int, float, tuple[tuple[int, float], ...]]  # spec entry = const + sum coef z[m]


def _consequent_ties(
    fis: FIS, spec: FISParameters, plan: _Plan, radius: float, sym: bool
) -> tuple[Tie, ...]:
    """The Sugeno consequents' variables (bounded within ``radius`` of the output range's
    width) and how each entry of ``spec`` follows from them: itself, or (``sym``) tied
    odd to its mirror rule's (a ``linear`` one's coefficients equal, its constant odd)."""
    own = fis_parameters(fis, mf=False, rules=True, symmetric=True) if sym else spec
    for q, name in enumerate(own.names):
        if name.startswith("output"):
            width = radius * float(np.diff(fis.outputs[int(name[6]) - 1].range)[0])
            v = float(own.values[q])
            lo, hi = max(own.lower[q], v - width), min(own.upper[q], v + width)
            plan.add(f"{name} (consequent)", v, lo, hi)
    outputs = [q for q, name in enumerate(spec.names) if name.startswith("output")]
    if not sym:
        return tuple((q, 0.0, ((m, 1.0),)) for m, q in enumerate(outputs))
    slots = [
        f"{words}{j + 1}.mf{k + 1}.params[{i}]"
        for words, variables in (("input", fis.inputs), ("output", fis.outputs))
        for j, var in enumerate(variables)
        for k, mf in enumerate(var.mfs)
        for i in range(len(mf.params))
    ]
    return tuple((q, *own.expressions[slots.index(spec.names[q])]) for q in outputs)


def _affine(const: float, terms: tuple[tuple[int, float], ...], z: Any, first: int) -> Any:
    """``const + sum(coef * z[first + m])``; a copy (or a negation) bit for bit."""
    if const == 0.0 and len(terms) == 1 and abs(terms[0][1]) == 1.0:
        v = z[first + terms[0][0]]
        return v if terms[0][1] == 1.0 else -v
    acc: Any = const
    for m, coef in terms:
        acc = acc + coef * z[first + m]
    return acc


@dataclass(frozen=True, eq=False)
class FISCoding:
    """Box-bounded decision variables that give a FIS's tunable numbers by construction.

    Built by :meth:`for_fis`; see :mod:`controlarm.tune._fis_coding` for the mapping.

    Attributes
    ----------
    spec : FISParameters
        The description whose vector :meth:`values` gives (``fis_parameters(fis,
        mf=..., rules=...)``).
    names : tuple of str
        One description per decision variable.
    lower, upper, start : numpy.ndarray
        Bounds of the decision variables and the point that gives the start FIS.
    radius : float
        The trust region's size (1: the whole box).
    symmetric : bool
        Whether negative and positive halves are tied (about half the variables).

    Examples
    --------
    >>> from controlarm.fuzzy import paper_fis
    >>> from controlarm.tune._fis_coding import FISCoding
    >>> coding = FISCoding.for_fis(paper_fis())
    >>> coding.size, len(coding.spec)
    (23, 23)
    >>> bool(abs(coding.values(coding.start) - coding.spec.values).max() < 1e-15)
    True
    >>> FISCoding.for_fis(paper_fis(), symmetric=True).size  # the lower halves
    10
    """

    spec: FISParameters
    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    start: np.ndarray
    radius: float
    inputs: tuple[_Input | _Mirrored, ...]
    ties: tuple[Tie, ...]  # the spec's consequents from the variables from ``first`` on
    first: int
    symmetric: bool = False

    @classmethod
    def for_fis(
        cls,
        fis: FIS,
        *,
        mf: bool = True,
        rules: bool = True,
        radius: float = 1.0,
        symmetric: bool = False,
    ) -> FISCoding:
        """The coding of ``fis``'s input MFs (``mf``) and Sugeno consequents (``rules``).

        ``symmetric=True`` ties negative and positive halves (an odd surface): each
        input's MFs by peak, ``k`` and ``n-1-k``, are mirror images about 0 (the middle
        one of an odd count ``[a, 0, -a]``), and a rule's consequent and its mirror
        rule's are odd (``-c``; a ``linear`` one's coefficients equal, its constant
        odd); the vector holds the lower halves only, and :attr:`spec` is still the
        whole description (``fis_parameters(fis, mf=..., rules=...)``). ``fis`` must be
        odd to 1e-9 of a range's width; :attr:`start` decodes to its exact mirror image.

        Raises
        ------
        ValueError
            Neither part chosen, a radius outside (0, 1], input MFs other than
            ``trimf`` (or not ordered, overlapping and covering), consequents of a
            Mamdani FIS, or with ``symmetric=True`` a FIS not odd about 0 (a range
            not centred at 0, MFs or rules not mirrored; the message names it).
        """
        if not (mf or rules):
            raise ValueError("FISCoding needs mf=True or rules=True")
        if isinstance(radius, bool) or not (isinstance(radius, int | float) and 0 < radius <= 1):
            raise ValueError(f"radius must be a number in (0, 1], got {radius!r}")
        if not isinstance(symmetric, bool | np.bool_):
            raise ValueError(f"symmetric must be True or False, got {symmetric!r}")
        if rules and fis.type != "sugeno":
            raise ValueError(f"tuning the rules needs a Sugeno FIS, got a {fis.type} one")
        if symmetric:
            _check_symmetric(fis, mf)
        spec = fis_parameters(fis, mf=mf, rules=rules)
        plan = _Plan()
        coder = _mirrored_plan if symmetric else _input_plan
        inputs = tuple(coder(fis, j, plan, radius, 1e-3) for j in range(len(fis.inputs) * mf))
        first = len(plan.start)
        ties = _consequent_ties(fis, spec, plan, radius, bool(symmetric)) if rules else ()
        return cls(
            spec,
            tuple(plan.names),
            np.array(plan.lower),
            np.array(plan.upper),
            np.array(plan.start),
            float(radius),
            inputs,
            ties,
            first,
            bool(symmetric),
        )

    @property
    def size(self) -> int:
        """Number of decision variables."""
        return len(self.names)

    def _vector(self, z: Any, exp: Callable[[Any], Any]) -> list[Any]:
        spec = self.spec
        out: list[Any] = [float(v) for v in spec.values]
        for inp in self.inputs:
            mfs = (
                _mirrored_values(inp, z, exp)
                if isinstance(inp, _Mirrored)
                else _mf_values(inp, z, exp)
            )
            for k, params in mfs.items():
                for i, v in enumerate(params):
                    out[spec.index(f"input{inp.j + 1}.mf{k + 1}.params[{i}]")] = v
        for q, const, terms in self.ties:
            out[q] = _affine(const, terms, z, self.first)
        return out

    def values(self, z: Any) -> np.ndarray:
        """The description's vector (``spec.names`` order) at the decision variables ``z``."""
        z = np.asarray(z, float)
        if z.shape != (self.size,):
            raise ValueError(f"z must have {self.size} entries, got shape {z.shape}")
        return np.array(self._vector(z, np.exp), float)

    def symbolic(self, z: ca.MX) -> ca.MX:
        """The description's vector as a CasADi expression of ``z``."""
        return ca.vertcat(*self._vector(z, ca.exp))

    def encode(self, values: Any) -> np.ndarray:
        """The decision variables of a description vector: the start for the start FIS;
        any other by least squares from the start (Gauss-Newton), within the box."""
        p = np.asarray(values, float)
        if p.shape != (len(self.spec),):
            raise ValueError(f"values must have {len(self.spec)} entries, got shape {p.shape}")
        z = self.start.copy()
        if np.array_equal(p, self.spec.values):
            return z
        zs = ca.MX.sym("z", self.size)
        r = self.symbolic(zs) - ca.DM(p)
        fun = ca.Function("fis_residual", [zs], [r, ca.jacobian(r, zs)])
        for _ in range(50):
            res, J = (np.array(v) for v in fun(z))
            step = np.linalg.lstsq(J, -res.ravel(), rcond=None)[0]
            z = np.clip(z + step, self.lower, self.upper)
            if np.linalg.norm(step) < 1e-13 * (1 + np.linalg.norm(z)):
                break
        return z


@dataclass(frozen=True, eq=False)
class FISGainCoding(GainCoding):
    """A :class:`~controlarm.tune.GainCoding` of the gains followed by a FIS's numbers.

    The vector is the gains' (log scale, key by key, link by link) and then the
    :class:`FISCoding`'s variables; the gains dict of :meth:`decode` has the key
    ``"fis"`` too, the description's vector (``fis.spec.names`` order), which reaches
    the fuzzy PD's block parameter ``"<name>.fis"`` in the NLP and the verification.
    """

    fis: FISCoding | None = None

    @classmethod
    def joined(cls, gains: GainCoding, fis: FISCoding) -> FISGainCoding:
        """The gains' coding ``gains`` followed by ``fis``."""
        return cls(
            gains.keys,
            gains.n,
            np.r_[gains.lower, fis.lower],
            np.r_[gains.upper, fis.upper],
            gains.ratios,
            gains.scales,
            gains.damping,
            fis=fis,
        )

    def _fis(self) -> FISCoding:
        if self.fis is None:  # pragma: no cover - joined() always gives one
            raise TypeError("FISGainCoding without a FISCoding")
        return self.fis

    @property
    def n_gains(self) -> int:
        """Number of gain variables (before the FIS's)."""
        return len(self.keys) * self.n

    @property
    def size(self) -> int:
        """Number of decision variables: the gains' and the FIS's."""
        return self.n_gains + self._fis().size

    def decode(self, z: ArrayLike) -> dict[str, tuple[float, ...]]:
        """Per-link gains and ``"fis"``, the FIS's numbers, of a vector."""
        z = np.asarray(z, float)
        out = super().decode(z[: self.n_gains])
        fis = self._fis().values(z[self.n_gains : self.size])
        return out | {"fis": tuple(float(v) for v in fis)}

    def encode(self, gains: Gains) -> np.ndarray:
        """The vector of per-link gains and (``gains["fis"]``, else the start FIS) FIS."""
        head = super().encode({k: gains[k] for k in self.keys})
        fis = self._fis()
        own = gains.get("fis") if isinstance(gains, dict) else None
        return np.r_[head, fis.start if own is None else fis.encode(own)]

    def middle(self) -> dict[str, tuple[float, ...]]:
        """The gains' geometric middle, the start FIS."""
        mid = super().decode(0.5 * (self.lower + self.upper)[: self.n_gains])
        return mid | {"fis": tuple(float(v) for v in self._fis().spec.values)}

    def symbolic(self, x: ca.MX) -> dict[str, ca.MX]:
        """The gains and ``"fis"`` as CasADi expressions of ``x``."""
        out = super().symbolic(x)
        return out | {"fis": self._fis().symbolic(x[self.n_gains : self.size])}

    def variable_names(self) -> list[str]:
        """One name per decision variable: the gains' (``"ku*kp Link 1"``), the FIS's."""
        return [*super().variable_names(), *self._fis().names]
