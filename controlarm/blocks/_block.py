"""The symbolic block: one CasADi definition of a block's dynamics and output.

A :class:`SymbolicBlock` holds two CasADi functions of ``(t, x, u, p)``,
``update`` (the state derivative, or with ``dt`` set the next state: python-control's
``updfcn``) and ``out`` (the output), with the names of its
signals and the layout of its parameter vector. Everything else in controlarm
is derived from it: the python-control system (:mod:`._iosys`), the compiled
closed loop (:mod:`._compile`), integrators and the tuning problem.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .._typing import ArrayLike
from .._validation import reject_unknown

__all__ = ["ParamSpec", "SymbolicBlock", "function_name"]


def function_name(name: str, suffix: str) -> str:
    """A valid CasADi function name made from a system name and a suffix."""
    clean = re.sub(r"[^0-9A-Za-z]+", "_", f"{name}_{suffix}").strip("_")
    return clean if clean[:1].isalpha() else f"f_{clean}"


@dataclass(frozen=True)
class ParamSpec:
    """One named, vector-valued parameter of a block.

    Parameters
    ----------
    key : str
        Name of the parameter inside the block, e.g. ``"kp"``.
    default : tuple of float
        Default value; its length is the parameter's size.
    doc : str
        One-line description with units, shown in error messages and docs.
    minimum : float or None
        Lower bound on every entry that overrides are checked against (the
        factory's own check), or None for no bound (gains: a negative gain is
        a legitimate experiment).
    strict : bool
        Whether the bound is strict (``> minimum``) or not (``>= minimum``).
    """

    key: str
    default: tuple[float, ...]
    doc: str = ""
    minimum: float | None = None
    strict: bool = False

    def check(self, label: str, values: np.ndarray) -> None:
        """Raise ``ValueError`` naming ``label`` if an entry is below the bound."""
        if self.minimum is None:
            return
        low = values <= self.minimum if self.strict else values < self.minimum
        if np.any(low):
            i = int(np.argmax(low))
            rel = ">" if self.strict else ">="
            what = (
                "positive"
                if self.strict and self.minimum == 0
                else ("non-negative" if self.minimum == 0 else f"{rel} {self.minimum}")
            )
            desc = f" ({self.doc})" if self.doc else ""
            raise ValueError(
                f"parameter {label!r}{desc} must be {what}, got {values.tolist()} "
                f"(entry {i}: {values[i]})"
            )

    @property
    def size(self) -> int:
        """Number of scalar entries."""
        return len(self.default)


@dataclass(frozen=True, eq=False)
class SymbolicBlock:
    """A block defined once by CasADi functions of ``(t, x, u, p)``.

    Parameters
    ----------
    name : str
        Block name; parameter keys seen by python-control are ``f"{name}.{key}"``
        (or ``f"{key_prefix}.{key}"``; with ``key_prefix=""`` the keys as they are).
    inputs, outputs, states : tuple of str
        Signal labels, e.g. ``("tau[0]", "tau[1]")``.
    params : tuple of ParamSpec
        Layout of the parameter vector ``p`` (concatenated in this order).
    update : casadi.Function
        ``update(t, x, u, p)`` with shapes (1, nx, nu, np) -> nx: the state
        derivative ``xdot`` (``dt`` None), or the next state ``x_{k+1}``.
    out : casadi.Function
        ``out(t, x, u, p) -> y`` with shapes (1, nx, nu, np) -> ny.
    doc : str
        One line saying what the block is.
    key_prefix : str or None
        Prefix of the parameter keys (None: ``name``; ``""``: the keys as they
        are, for a compiled diagram whose keys are already prefixed).
    dt : float or None
        None: a continuous-time block (``update`` is the state derivative);
        a sample time, s: a discrete-time block (``update`` is the next state).
    """

    name: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    states: tuple[str, ...]
    params: tuple[ParamSpec, ...]
    update: ca.Function
    out: ca.Function
    doc: str = field(default="", repr=False)
    key_prefix: str | None = None
    dt: float | None = None

    # -- construction -----------------------------------------------------
    @classmethod
    def from_expressions(
        cls,
        name: str,
        *,
        t: ca.SX,
        x: ca.SX,
        u: ca.SX,
        p: Mapping[str, ca.SX],
        defaults: Mapping[str, ArrayLike],
        xdot: ca.SX,
        y: ca.SX,
        inputs: Sequence[str],
        outputs: Sequence[str],
        states: Sequence[str],
        docs: Mapping[str, str] | None = None,
        bounds: Mapping[str, tuple[float, bool]] | None = None,
        doc: str = "",
    ) -> SymbolicBlock:
        """Build a block from CasADi expressions.

        ``p`` maps each parameter key to its symbol (a column vector); the
        block's parameter vector is their concatenation in mapping order.
        ``bounds`` maps a key to ``(minimum, strict)``: overrides of that
        parameter are checked as the factory checks its default.
        """
        docs = docs or {}
        bounds = bounds or {}
        bounds = {k: b for k, b in bounds.items() if k in p}  # only the parameters present
        specs = []
        for key, sym in p.items():
            default = tuple(float(v) for v in np.ravel(defaults[key]))
            if len(default) != sym.numel():
                raise ValueError(
                    f"default for parameter {key!r} has {len(default)} entries, "
                    f"its symbol {sym.numel()}"
                )
            minimum, strict = bounds.get(key, (None, False))
            spec = ParamSpec(key, default, docs.get(key, ""), minimum, strict)
            spec.check(key, np.asarray(default))
            specs.append(spec)
        pvec = ca.vertcat(*p.values()) if p else ca.SX(0, 1)
        if x.numel() == 0:
            x = ca.SX(0, 1)
            xdot = ca.SX(0, 1)
        if u.numel() == 0:
            u = ca.SX(0, 1)
        args = [t, x, u, pvec]
        names = ["t", "x", "u", "p"]
        update = ca.Function(function_name(name, "rhs"), args, [ca.vec(xdot)], names, ["xdot"])
        out = ca.Function(function_name(name, "out"), args, [ca.vec(y)], names, ["y"])
        block = cls(
            name=name,
            inputs=tuple(inputs),
            outputs=tuple(outputs),
            states=tuple(states),
            params=tuple(specs),
            update=update,
            out=out,
            doc=doc,
        )
        block._check_sizes()
        return block

    def _check_sizes(self) -> None:
        checks = ((self.update, "states", self.nstates), (self.out, "outputs", self.noutputs))
        for fn, label, n in checks:
            if fn.size1_out(0) != n:
                raise ValueError(f"block {self.name!r}: {fn.size1_out(0)} values for {n} {label}")
        if self.update.size1_in(1) != self.nstates or self.update.size1_in(2) != self.ninputs:
            raise ValueError(f"block {self.name!r}: function sizes do not match its labels")
        if self.update.size1_in(3) != self.nparams:
            raise ValueError(f"block {self.name!r}: parameter vector size mismatch")

    # -- sizes -------------------------------------------------------------
    @property
    def nstates(self) -> int:
        return len(self.states)

    @property
    def ninputs(self) -> int:
        return len(self.inputs)

    @property
    def noutputs(self) -> int:
        return len(self.outputs)

    @property
    def nparams(self) -> int:
        return sum(s.size for s in self.params)

    # -- parameters --------------------------------------------------------
    def param_key(self, key: str) -> str:
        """Return the key python-control sees for parameter ``key``.

        ``"<name>.<key>"`` for a block made from expressions; a compiled
        diagram keeps its subsystems' keys unchanged (``key_prefix=""``).
        """
        prefix = self.name if self.key_prefix is None else self.key_prefix
        return f"{prefix}.{key}" if prefix else key

    @property
    def param_keys(self) -> tuple[str, ...]:
        """Keys as python-control sees them, ``"name.key"``."""
        return tuple(self.param_key(s.key) for s in self.params)

    def default_params(self) -> dict[str, np.ndarray]:
        """Default parameter values keyed as python-control sees them."""
        return {self.param_key(s.key): np.array(s.default) for s in self.params}

    def param_slices(self) -> dict[str, slice]:
        """Slices of the parameter vector, by python-control key."""
        out, i = {}, 0
        for s in self.params:
            out[self.param_key(s.key)] = slice(i, i + s.size)
            i += s.size
        return out

    def param_vector(
        self, params: Mapping[str, Any] | None = None, *, strict: bool = True
    ) -> np.ndarray:
        """Parameter vector from defaults overridden by ``params``.

        Parameters
        ----------
        params : dict, optional
            Values keyed ``"name.key"``. Each value is a scalar (broadcast) or
            has the parameter's size.
        strict : bool
            Reject keys that belong to no parameter of this block.

        Raises
        ------
        ValueError
            For an unknown key (with ``strict``), a value of the wrong size,
            NaN or infinity, or one outside the parameter's bound (a negative
            mass, a negative torque limit), naming the key.
        """
        p = (
            np.concatenate([np.asarray(s.default, float) for s in self.params])
            if self.params
            else np.zeros(0)
        )
        if not params:
            return p
        slices = self.param_slices()
        specs = {self.param_key(s.key): s for s in self.params}
        if strict:
            reject_unknown("parameter key", params, slices)
        for key, value in params.items():
            sl = slices.get(key)
            if sl is None:
                continue
            arr = np.asarray(value, dtype=float).ravel()
            size = sl.stop - sl.start
            if arr.size == 1:
                arr = np.full(size, arr[0])
            if arr.size != size:
                raise ValueError(f"parameter {key!r} must have {size} entries, got {arr.size}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"parameter {key!r} must be finite, got {arr.tolist()}")
            specs[key].check(key, arr)
            p[sl] = arr
        return p

    def state_outputs(self) -> dict[int, int]:
        """Outputs that are exactly a state: ``{output index: state index}``."""
        t = ca.SX.sym("t")
        x = ca.SX.sym("x", self.nstates)
        u = ca.SX.sym("u", self.ninputs)
        p = ca.SX.sym("p", self.nparams)
        y = self.out(t, x, u, p)
        found = {}
        for i in range(self.noutputs):
            j = next((j for j in range(self.nstates) if ca.is_equal(y[i], x[j])), None)
            if j is not None:
                found[i] = j
        return found
