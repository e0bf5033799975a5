"""Compile a python-control diagram of controlarm blocks into one block.

:func:`compile_system` walks a ``control.InterconnectedSystem`` (its
``syslist``, ``connect_map``, ``input_map`` and ``output_map``), calls each
subsystem's CasADi functions on slices of one set of symbols and returns a
single :class:`SymbolicBlock` for the whole diagram: one function for the
closed-loop right-hand side and one for its outputs. Nested diagrams and
python-control ``StateSpace`` blocks compile too.

The signal equations are those python-control evaluates numerically::

    u_sub = connect_map @ y_sub + input_map @ u
    y     = output_map @ [y_sub; u_sub]

solved here symbolically, once, by passes in subsystem order until no
output depends on an unresolved signal (an algebraic loop is an error).
"""

from __future__ import annotations

import weakref
from typing import Any

import casadi as ca
import control as ct
import numpy as np

from ._block import ParamSpec, SymbolicBlock, function_name
from ._iosys import CasadiIOSystem

__all__ = ["check_connected", "compile_system"]

# The compiled block of each diagram, with the signature it was compiled from
# (rebuilt when the signature changes). Weak keys: a dropped diagram takes its
# entry with it; the entry does not refer back to the diagram. Diagrams hash by
# identity (python-control defines no __eq__ for them; the contract test checks
# it), so a lookup costs no more than the attribute it replaces. Compiling an
# unchanged diagram again returns the very same block, which the simulator's and
# the tuner's lru_caches key on.
_COMPILED: weakref.WeakKeyDictionary[ct.InterconnectedSystem, tuple[tuple, SymbolicBlock]] = (
    weakref.WeakKeyDictionary()
)


def _signature(sys: ct.InterconnectedSystem) -> tuple:
    """What the compiled block depends on, to notice a changed diagram."""
    return (
        tuple(id(s) for s in sys.syslist),
        sys.connect_map.tobytes(),
        sys.input_map.tobytes(),
        sys.output_map.tobytes(),
        tuple(sys.input_labels),
        tuple(sys.output_labels),
        tuple(sys.state_labels),
    )


def check_connected(sys: ct.InterconnectedSystem) -> None:
    """Raise ``ValueError`` if a subsystem input is connected to nothing.

    python-control only warns ("Unused input(s)") and leaves such an input at
    zero; a mistyped signal name then silently opens a loop.
    """
    unused_inputs, _ = sys.unused_signals()
    if unused_inputs:
        names = ", ".join(sorted(unused_inputs.values()))
        raise ValueError(
            f"unconnected input(s) in {sys.name!r}: {names}; every block input must be "
            "wired (check the signal names)"
        )


def compile_system(sys: Any) -> SymbolicBlock:
    """Return one :class:`SymbolicBlock` equivalent to a python-control system.

    Parameters
    ----------
    sys : CasadiIOSystem, control.InterconnectedSystem or control.StateSpace
        A controlarm block, a diagram made of such blocks (and continuous-time
        ``StateSpace`` systems) by ``control.interconnect``, nested freely.

    Returns
    -------
    SymbolicBlock
        With the system's input, output and state labels; its parameters
        are the union of the subsystems' (keys unchanged). The result is
        cached per system (weakly: the cache does not keep a system alive) and
        rebuilt when its connections change; an unchanged system gives the
        same block object every time.

    Raises
    ------
    TypeError
        For a subsystem that has no symbolic definition (a plain
        ``NonlinearIOSystem`` with Python callbacks) or a discrete-time one.
    ValueError
        On an algebraic loop, a subsystem input connected to nothing (a
        mistyped signal name), or two subsystems with the same parameter key.
    """
    if isinstance(sys, CasadiIOSystem):
        return sys.block
    if isinstance(sys, ct.InterconnectedSystem):
        sig = _signature(sys)
        cached = _COMPILED.get(sys)
        if cached is not None and cached[0] == sig:
            return cached[1]
        block = _compile_interconnect(sys)
        _COMPILED[sys] = (sig, block)
        return block
    if isinstance(sys, ct.StateSpace):
        return _statespace_block(sys)
    raise TypeError(
        f"cannot compile system {getattr(sys, 'name', sys)!r} of type {type(sys).__name__}: "
        "only controlarm blocks, continuous-time StateSpace systems and interconnections "
        "of them have a symbolic definition"
    )


def _statespace_block(sys: ct.StateSpace) -> SymbolicBlock:
    if not sys.isctime():
        raise TypeError(f"system {sys.name!r} is discrete-time; only continuous time compiles")
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", sys.nstates)
    u = ca.SX.sym("u", sys.ninputs)
    xdot = ca.DM(A) @ x + ca.DM(B) @ u if sys.nstates else ca.SX(0, 1)
    y = (ca.DM(C) @ x if sys.nstates else 0) + ca.DM(D) @ u
    return SymbolicBlock.from_expressions(
        sys.name,
        t=t,
        x=x,
        u=u,
        p={},
        defaults={},
        xdot=xdot,
        y=y,
        inputs=sys.input_labels,
        outputs=sys.output_labels,
        states=sys.state_labels,
        doc=f"linear system {sys.name}",
    )


def _compile_interconnect(sys: ct.InterconnectedSystem) -> SymbolicBlock:
    check_connected(sys)  # python-control only warns and leaves the input at zero
    blocks = [compile_system(s) for s in sys.syslist]
    # parameters: the union, every key owned by exactly one subsystem
    specs: list[ParamSpec] = []
    owner: dict[str, str] = {}
    for sub, blk in zip(sys.syslist, blocks, strict=True):
        for spec in blk.params:
            key = blk.param_key(spec.key)
            if key in owner:
                raise ValueError(
                    f"parameter key {key!r} belongs to both {owner[key]!r} and {sub.name!r}; "
                    "give the blocks different names"
                )
            owner[key] = sub.name
            specs.append(ParamSpec(key, spec.default, spec.doc, spec.minimum, spec.strict))

    t = ca.SX.sym("t")
    x = ca.SX.sym("x", sys.nstates)
    u = ca.SX.sym("u", sys.ninputs)
    p = ca.SX.sym("p", sum(s.size for s in specs))

    xs, ps, nu_sub, ny_sub = [], [], [], []
    ix = ip = 0
    for blk in blocks:
        xs.append(x[ix : ix + blk.nstates])
        ps.append(p[ip : ip + blk.nparams])
        ix += blk.nstates
        ip += blk.nparams
        nu_sub.append(blk.ninputs)
        ny_sub.append(blk.noutputs)
    connect = ca.DM(sys.connect_map)
    input_map = ca.DM(sys.input_map)
    external = input_map @ u if sys.ninputs else ca.SX.zeros(sum(nu_sub))

    unresolved = ca.SX.sym("unresolved", sum(ny_sub))
    ys = [unresolved[sum(ny_sub[:i]) : sum(ny_sub[: i + 1])] for i in range(len(blocks))]
    iu0 = [sum(nu_sub[:i]) for i in range(len(blocks))]

    def sub_inputs(i: int) -> ca.SX:
        rows = slice(iu0[i], iu0[i] + nu_sub[i])
        return connect[rows, :] @ ca.vertcat(*ys) + external[rows]

    for _ in range(len(blocks) + 1):
        for i, blk in enumerate(blocks):
            if blk.noutputs:
                ys[i] = blk.out(t, xs[i], sub_inputs(i), ps[i])
        if not ca.depends_on(ca.vertcat(*ys), unresolved):
            break
    else:
        raise ValueError(f"algebraic loop in system {sys.name!r}: outputs depend on themselves")

    ulist = ca.vertcat(*[sub_inputs(i) for i in range(len(blocks))])
    ylist = ca.vertcat(*ys)
    xdot = (
        ca.vertcat(
            *[
                blk.update(t, xs[i], ulist[iu0[i] : iu0[i] + nu_sub[i]], ps[i])
                for i, blk in enumerate(blocks)
                if blk.nstates
            ]
        )
        if sys.nstates
        else ca.SX(0, 1)
    )
    y = ca.DM(sys.output_map) @ ca.vertcat(ylist, ulist)

    args = [t, x, u, p]
    names = ["t", "x", "u", "p"]
    update = ca.Function(function_name(sys.name, "rhs"), args, [ca.cse(xdot)], names, ["xdot"])
    out = ca.Function(function_name(sys.name, "out"), args, [ca.cse(y)], names, ["y"])
    return SymbolicBlock(
        name=sys.name,
        inputs=tuple(sys.input_labels),
        outputs=tuple(sys.output_labels),
        states=tuple(sys.state_labels),
        params=tuple(specs),
        update=update,
        out=out,
        doc=f"compiled diagram {sys.name}",
        key_prefix="",
    )
