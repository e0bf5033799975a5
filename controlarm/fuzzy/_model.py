"""The fuzzy inference system as frozen, validated values.

A :class:`FIS` holds input and output :class:`Variable` s, each with its
:class:`MembershipFunction` s, and a tuple of :class:`Rule` s, in MATLAB's
numbering conventions (MF indices are 1-based in rules; 0 is "don't care",
a negative index is NOT). Every constructor validates its arguments and
raises ``ValueError`` naming the field and the value it received.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from ._mf_formulas import INPUT_MF_TYPES, MF_SPECS, SUGENO_MF_TYPES

__all__ = [
    "AGG_METHODS",
    "AND_METHODS",
    "DEFUZZ_METHODS",
    "FIS",
    "FIS_TYPES",
    "IMP_METHODS",
    "OR_METHODS",
    "MembershipFunction",
    "Rule",
    "Variable",
]

FIS_TYPES = ("mamdani", "sugeno")
AND_METHODS = ("min", "prod")
OR_METHODS = ("max", "probor")
IMP_METHODS = ("min", "prod")
AGG_METHODS = ("max", "sum", "probor")
DEFUZZ_METHODS = {
    "mamdani": ("centroid", "bisector", "mom", "som", "lom"),
    "sugeno": ("wtaver", "wtsum"),
}
_DEFAULTS = {
    # MATLAB's mamfis / sugfis defaults
    "mamdani": {
        "and_method": "min",
        "or_method": "max",
        "imp_method": "min",
        "agg_method": "max",
        "defuzz_method": "centroid",
    },
    "sugeno": {
        "and_method": "prod",
        "or_method": "probor",
        "imp_method": "prod",
        "agg_method": "sum",
        "defuzz_method": "wtaver",
    },
}


def _choice(what: str, value: Any, allowed: Iterable[str]) -> str:
    allowed = tuple(allowed)
    if not isinstance(value, str) or value not in allowed:
        close = difflib.get_close_matches(str(value), allowed, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"{what} must be one of {', '.join(allowed)}; got {value!r}{hint}")
    return value


def _name(what: str, value: Any, *, allow_empty: bool = False) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{what} must be a string, got {value!r}")
    if not allow_empty and not value:
        raise ValueError(f"{what} must not be empty")
    if "'" in value or "\n" in value or "\r" in value:
        raise ValueError(f"{what} must not contain quotes or line breaks, got {value!r}")
    return value


def _real(what: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{what} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{what} must be finite, got {v!r}")
    return v


def _index(what: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{what} must be an integer, got {value!r}")
    if isinstance(value, numbers.Integral):
        return int(value)
    v = float(value)
    if not v.is_integer():
        raise ValueError(f"{what} must be an integer, got {value!r} (hedges are not supported)")
    return int(v)


def _tuple(what: str, value: Any) -> tuple[Any, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ValueError(f"{what} must be a sequence, got {value!r}")
    return tuple(value)


@dataclass(frozen=True)
class MembershipFunction:
    """One membership function (a "term") of a variable.

    Parameters
    ----------
    name : str
        Term name, e.g. ``"N"``.
    type : str
        MATLAB's type name: ``trimf, trapmf, gaussmf, gauss2mf, gbellmf,
        sigmf, dsigmf, psigmf, zmf, smf, pimf`` for inputs and Mamdani
        outputs; ``constant`` or ``linear`` for Sugeno outputs.
    params : sequence of float
        Parameters in MATLAB's order, stored as a tuple of floats. ``linear``
        takes one coefficient per input (applied to the raw, unclipped
        inputs) and then the constant term.

    Examples
    --------
    >>> from controlarm.fuzzy import MembershipFunction
    >>> MembershipFunction("Z", "trimf", [-1, 0, 1]).params
    (-1.0, 0.0, 1.0)
    >>> MembershipFunction("Z", "trimf", [-1, 0])
    Traceback (most recent call last):
    ...
    ValueError: trimf needs 3 parameters, got 2
    """

    name: str
    type: str
    params: tuple[float, ...]

    def __post_init__(self) -> None:
        _name("membership function name", self.name)
        mf_type = _choice(f"type of membership function {self.name!r}", self.type, MF_SPECS)
        params = _tuple(f"params of membership function {self.name!r}", self.params)
        params = tuple(
            _real(f"parameter {i + 1} of membership function {self.name!r}", v)
            for i, v in enumerate(params)
        )
        spec = MF_SPECS[mf_type]
        if spec.n_params is not None and len(params) != spec.n_params:
            raise ValueError(f"{mf_type} needs {spec.n_params} parameters, got {len(params)}")
        if spec.n_params is None and len(params) < 1:
            raise ValueError(f"{mf_type} needs at least 1 parameter, got 0")
        if spec.check is not None and (msg := spec.check(params)) is not None:
            raise ValueError(f"membership function {self.name!r}: {msg}")
        object.__setattr__(self, "params", params)


@dataclass(frozen=True)
class Variable:
    """An input or output variable: a name, a range and its terms.

    Parameters
    ----------
    name : str
        Variable name (unique within a FIS).
    range : (float, float)
        ``(low, high)`` with ``low < high``. Inputs are *not* clipped to it
        (MATLAB semantics); for outputs it sets the Mamdani sampling grid and
        the value returned when no rule fires (its middle).
    mfs : sequence of MembershipFunction
        The terms, numbered from 1 in rules.

    Examples
    --------
    >>> from controlarm.fuzzy import MembershipFunction, Variable
    >>> v = Variable("e", (-1, 1), [MembershipFunction("Z", "trimf", [-1, 0, 1])])
    >>> v.range, len(v.mfs)
    ((-1.0, 1.0), 1)
    """

    name: str
    range: tuple[float, float]
    mfs: tuple[MembershipFunction, ...]

    def __post_init__(self) -> None:
        _name("variable name", self.name)
        rng = _tuple(f"range of variable {self.name!r}", self.range)
        if len(rng) != 2:
            raise ValueError(
                f"range of variable {self.name!r} needs 2 numbers [low high], got {len(rng)}"
            )
        lo = _real(f"range low of variable {self.name!r}", rng[0])
        hi = _real(f"range high of variable {self.name!r}", rng[1])
        if not lo < hi:
            raise ValueError(
                f"range of variable {self.name!r} must satisfy low < high, got [{lo!r} {hi!r}]"
            )
        mfs = _tuple(f"mfs of variable {self.name!r}", self.mfs)
        for i, mf in enumerate(mfs):
            if not isinstance(mf, MembershipFunction):
                raise ValueError(
                    f"mfs[{i}] of variable {self.name!r} must be a MembershipFunction, got {mf!r}"
                )
        object.__setattr__(self, "range", (lo, hi))
        object.__setattr__(self, "mfs", mfs)


@dataclass(frozen=True)
class Rule:
    """One rule in MATLAB's numeric form.

    Parameters
    ----------
    antecedent : sequence of int
        One MF index per input: ``k > 0`` is "input is MF k", ``-k`` is
        "input is NOT MF k" (``1 - mu``), ``0`` is "don't care".
    consequent : sequence of int
        One MF index per output; ``0`` means the rule says nothing about that
        output; ``-k`` (Mamdani only) uses ``1 - mu`` of output MF k.
    weight : float, default 1.0
        In [0, 1]; multiplies the firing strength.
    connection : int, default 1
        1 joins the antecedents with AND, 2 with OR.

    Integral floats (``1.0``) are accepted as indices and stored as ints.

    Examples
    --------
    >>> from controlarm.fuzzy import Rule
    >>> Rule((3, 3), (5,))
    Rule(antecedent=(3, 3), consequent=(5,), weight=1.0, connection=1)
    """

    antecedent: tuple[int, ...]
    consequent: tuple[int, ...]
    weight: float = 1.0
    connection: int = 1

    def __post_init__(self) -> None:
        ante = tuple(
            _index(f"antecedent[{i}]", v)
            for i, v in enumerate(_tuple("antecedent", self.antecedent))
        )
        cons = tuple(
            _index(f"consequent[{i}]", v)
            for i, v in enumerate(_tuple("consequent", self.consequent))
        )
        weight = _real("rule weight", self.weight)
        if not 0.0 <= weight <= 1.0:
            raise ValueError(f"rule weight must be in [0, 1], got {weight!r}")
        conn = _index("rule connection", self.connection)
        if conn not in (1, 2):
            raise ValueError(f"rule connection must be 1 (AND) or 2 (OR), got {self.connection!r}")
        object.__setattr__(self, "antecedent", ante)
        object.__setattr__(self, "consequent", cons)
        object.__setattr__(self, "weight", weight)
        object.__setattr__(self, "connection", conn)


@dataclass(frozen=True)
class FIS:
    """A fuzzy inference system with MATLAB ``evalfis`` semantics.

    Parameters
    ----------
    name : str
        System name (may be empty).
    type : {"sugeno", "mamdani"}
        Inference type.
    inputs, outputs : sequence of Variable
        Input and output variables; names must be unique across both.
    rules : sequence of Rule
        Rules; each must have one antecedent index per input and one
        consequent index per output, within the variables' MF counts.
    and_method : {"min", "prod"}, optional
    or_method : {"max", "probor"}, optional
    imp_method : {"min", "prod"}, optional
        Mamdani implication. Ignored for Sugeno systems, as in MATLAB.
    agg_method : {"max", "sum", "probor"}, optional
        Mamdani aggregation. Ignored for Sugeno systems, as in MATLAB.
    defuzz_method : str, optional
        Mamdani: ``centroid, bisector, mom, som, lom``; Sugeno: ``wtaver``
        (divide by the sum of firing strengths) or ``wtsum`` (do not).

    Methods left as ``None`` get MATLAB's defaults for the type (``mamfis``:
    min, max, min, max, centroid; ``sugfis``: prod, probor, prod, sum, wtaver).

    Inputs and Mamdani outputs use the input MF types; Sugeno outputs use
    ``constant`` or ``linear`` (``linear`` needs ``len(inputs) + 1``
    parameters).

    Examples
    --------
    >>> from controlarm.fuzzy import FIS, MembershipFunction as MF, Rule, Variable
    >>> x = Variable("x", (0, 1), [MF("lo", "zmf", [0, 1]), MF("hi", "smf", [0, 1])])
    >>> y = Variable("y", (0, 10), [MF("a", "constant", [0]), MF("b", "constant", [10])])
    >>> fis = FIS("demo", "sugeno", [x], [y], [Rule([1], [1]), Rule([2], [2])])
    >>> fis.and_method, fis.defuzz_method
    ('prod', 'wtaver')
    """

    name: str
    type: str
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    rules: tuple[Rule, ...]
    and_method: str | None = field(default=None, kw_only=True)
    or_method: str | None = field(default=None, kw_only=True)
    imp_method: str | None = field(default=None, kw_only=True)
    agg_method: str | None = field(default=None, kw_only=True)
    defuzz_method: str | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        _name("FIS name", self.name, allow_empty=True)
        fis_type = _choice("FIS type", self.type, FIS_TYPES)
        inputs = self._variables("inputs")
        outputs = self._variables("outputs")
        rules = _tuple("rules", self.rules)
        for i, r in enumerate(rules):
            if not isinstance(r, Rule):
                raise ValueError(f"rules[{i}] must be a Rule, got {r!r}")
        if not inputs:
            raise ValueError("a FIS needs at least one input, got 0")
        if not outputs:
            raise ValueError("a FIS needs at least one output, got 0")
        seen: set[str] = set()
        for v in inputs + outputs:
            if v.name in seen:
                raise ValueError(f"variable names must be unique; {v.name!r} appears twice")
            seen.add(v.name)

        defaults = _DEFAULTS[fis_type]
        methods = {
            "and_method": AND_METHODS,
            "or_method": OR_METHODS,
            "imp_method": IMP_METHODS,
            "agg_method": AGG_METHODS,
            "defuzz_method": DEFUZZ_METHODS[fis_type],
        }
        for attr, allowed in methods.items():
            value = getattr(self, attr)
            value = defaults[attr] if value is None else value
            what = f"{attr} of a {fis_type} FIS" if attr == "defuzz_method" else attr
            object.__setattr__(self, attr, _choice(what, value, allowed))

        for v in inputs:
            for mf in v.mfs:
                if mf.type not in INPUT_MF_TYPES:
                    raise ValueError(
                        f"MF {mf.name!r} of input {v.name!r} has type {mf.type!r}; "
                        f"inputs need one of {', '.join(INPUT_MF_TYPES)}"
                    )
        allowed_out = SUGENO_MF_TYPES if fis_type == "sugeno" else INPUT_MF_TYPES
        for v in outputs:
            for mf in v.mfs:
                if mf.type not in allowed_out:
                    raise ValueError(
                        f"MF {mf.name!r} of output {v.name!r} has type {mf.type!r}; "
                        f"{fis_type} outputs need one of {', '.join(allowed_out)}"
                    )
                if mf.type == "linear" and len(mf.params) != len(inputs) + 1:
                    raise ValueError(
                        f"linear MF {mf.name!r} of output {v.name!r} needs "
                        f"{len(inputs) + 1} parameters (one per input, then the constant), "
                        f"got {len(mf.params)}"
                    )
        for k, r in enumerate(rules, start=1):
            _check_rule(k, r, inputs, outputs, fis_type)

        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "outputs", outputs)
        object.__setattr__(self, "rules", rules)

    def _variables(self, attr: str) -> tuple[Variable, ...]:
        values = _tuple(attr, getattr(self, attr))
        for i, v in enumerate(values):
            if not isinstance(v, Variable):
                raise ValueError(f"{attr}[{i}] must be a Variable, got {v!r}")
        return values

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs, in order."""
        return tuple(v.name for v in self.inputs)

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the outputs, in order."""
        return tuple(v.name for v in self.outputs)


def _check_rule(
    k: int,
    rule: Rule,
    inputs: tuple[Variable, ...],
    outputs: tuple[Variable, ...],
    fis_type: str,
) -> None:
    """Check rule number ``k`` (1-based) against the variables."""
    if len(rule.antecedent) != len(inputs):
        raise ValueError(
            f"rule {k} has {len(rule.antecedent)} antecedent indices, "
            f"expected {len(inputs)} (one per input)"
        )
    if len(rule.consequent) != len(outputs):
        raise ValueError(
            f"rule {k} has {len(rule.consequent)} consequent indices, "
            f"expected {len(outputs)} (one per output)"
        )
    for idx, var in zip(rule.antecedent, inputs, strict=True):
        if abs(idx) > len(var.mfs):
            raise ValueError(
                f"rule {k} refers to MF {idx} of input {var.name!r}, which has {len(var.mfs)}"
            )
    for idx, var in zip(rule.consequent, outputs, strict=True):
        if abs(idx) > len(var.mfs):
            raise ValueError(
                f"rule {k} refers to MF {idx} of output {var.name!r}, which has {len(var.mfs)}"
            )
        if idx < 0 and fis_type == "sugeno":
            raise ValueError(
                f"rule {k} negates MF {-idx} of output {var.name!r}; "
                "Sugeno output MFs cannot be negated"
            )
