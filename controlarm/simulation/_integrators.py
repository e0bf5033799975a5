"""The compiled functions a simulation is made of, one builder each (internal API).

Each builder returns a CasADi function for a :class:`~controlarm.blocks.SymbolicBlock`,
built once per block and settings (``functools.lru_cache``; a block is
hashed by identity, and :func:`~controlarm.blocks.compile_system` returns
the same block for an unchanged diagram) and compiled to C where that is
enabled (:func:`~controlarm.blocks._codegen.compile_function`, cached on
disk by content). The simulator and the tuner's NLP both build on these.

``stack`` > 1 makes one function for that many copies of the system, each
with its own states, inputs and parameters (concatenated): CVODES then
integrates them together as one ODE.

The ``*_lazy`` builders give the same functions as a
:class:`~controlarm.blocks._background.LazyLibrary`: on the virtual machine
while a large library builds in the background (the first simulation of a
long arm), compiled once it is in the cache; :func:`~controlarm.simulate`
uses those. Where nothing is compiled, the right-hand side runs as its
:func:`~controlarm.blocks._background.vm_twin`, whose Jacobian is the one the
library holds: compiled or not, CVODES takes the same steps.
"""

from __future__ import annotations

import functools
import threading
from collections import OrderedDict

import casadi as ca
import numpy as np

from ..blocks import SymbolicBlock
from ..blocks._background import LazyLibrary, compile_lazily, vm_twin
from ..blocks._block import function_name
from ..blocks._codegen import compile_function, compile_functions
from ._methods import CVODES

__all__ = [
    "OUTPUT_CHUNK",
    "chunk_sizes",
    "cvodes_integrator",
    "lazy_maps",
    "ode_function",
    "ode_lazy",
    "output_lazy",
    "output_maps",
    "rk4_interval",
    "rk4_lazy",
    "rk4_step",
]


def _slices(n: int, stack: int) -> list[slice]:
    return [slice(k * n, (k + 1) * n) for k in range(stack)]


@functools.lru_cache(maxsize=64)
def rk4_step(block: SymbolicBlock) -> ca.Function:
    """``rk4_step(x, u0, u1, t, h, p) -> xf``: one RK4 step, inputs linear from u0 to u1."""
    x = ca.SX.sym("x", block.nstates)
    u0 = ca.SX.sym("u0", block.ninputs)
    u1 = ca.SX.sym("u1", block.ninputs)
    t = ca.SX.sym("t")
    h = ca.SX.sym("h")
    p = ca.SX.sym("p", block.nparams)

    def f(tt, xx, uu):
        return block.update(tt, xx, uu, p)

    um = 0.5 * (u0 + u1)
    k1 = f(t, x, u0)
    k2 = f(t + h / 2, x + h / 2 * k1, um)
    k3 = f(t + h / 2, x + h / 2 * k2, um)
    k4 = f(t + h, x + h * k3, u1)
    return ca.Function(
        "rk4_step",
        [x, u0, u1, t, h, p],
        [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)],
        ["x", "u0", "u1", "t", "h", "p"],
        ["xf"],
    )


@functools.lru_cache(maxsize=32)
def _rk4_symbolic(block: SymbolicBlock, substeps: int) -> ca.Function:
    """``substeps`` RK4 steps over one interval, inputs linear: one step, accumulated.

    The step is called ``substeps`` times by a ``mapaccum`` (a loop in C), not
    unrolled: the code is one step's whatever the number (a UR10 PID loop at
    100 substeps was 14.5 MB of C unrolled). The substep's index ``j`` is
    carried along with the state, and each substep's inputs and time are the
    unrolled form's, ``u0 + (j / k) (u1 - u0)`` and ``t + j (h / k)``: the
    same operations, the same values.
    """
    nx, nu, k = block.nstates, block.ninputs, substeps
    names = ["x", "u0", "u1", "t", "h", "p"]
    name = function_name(block.name, f"rk4x{k}")
    step = rk4_step(block)
    xj = ca.SX.sym("xj", nx + 1)  # the state and the substep's index
    u0 = ca.SX.sym("u0", nu)
    u1 = ca.SX.sym("u1", nu)
    t = ca.SX.sym("t")
    hs = ca.SX.sym("hs")
    p = ca.SX.sym("p", block.nparams)
    x, j = xj[:nx], xj[nx]
    du = u1 - u0
    xf = step(x, u0 + (j / k) * du, u0 + ((j + 1) / k) * du, t + j * hs, hs, p)
    sub = ca.Function("substep", [xj, u0, u1, t, hs, p], [ca.vertcat(xf, j + 1)])
    steps = sub.mapaccum("substeps", k, [0], [0])
    args = [ca.MX.sym(a, n) for a, n in zip(names, (nx, nu, nu, 1, 1, block.nparams), strict=True)]
    X, U0, U1, T, H, P = args
    out = steps(ca.vertcat(X, 0), U0, U1, T, H / k, P)
    return ca.Function(name, args, [out[:nx, -1]], names, ["xf"])


@functools.lru_cache(maxsize=32)
def rk4_interval(block: SymbolicBlock, substeps: int, codegen: bool | None) -> ca.Function:
    """One interval of the output grid: ``substeps`` RK4 steps, inputs linear."""
    return compile_function(_rk4_symbolic(block, substeps), enabled=codegen)


@functools.lru_cache(maxsize=32)
def rk4_lazy(block: SymbolicBlock, substeps: int) -> LazyLibrary:
    """:func:`rk4_interval`, compiled in the background when large."""
    return compile_lazily([_rk4_symbolic(block, substeps)], name="")


@functools.lru_cache(maxsize=64)
def ode_function(block: SymbolicBlock, codegen: bool | None, stack: int = 1) -> ca.Function:
    """``ode(x, ab, p, t)``: the right-hand side with inputs ``u = a + b t``; compiled
    with its Jacobian, or where it is not, its :func:`~._background.vm_twin`."""
    fn = _ode_symbolic(block, stack)
    out = compile_function(fn, with_jacobian=True, enabled=codegen)
    return vm_twin(fn) if out is fn else out


@functools.lru_cache(maxsize=64)
def ode_lazy(block: SymbolicBlock, stack: int = 1) -> LazyLibrary:
    """:func:`ode_function`, compiled in the background when large."""
    return compile_lazily([_ode_symbolic(block, stack)], name="", with_jacobian=True)


@functools.lru_cache(maxsize=64)
def _ode_symbolic(block: SymbolicBlock, stack: int) -> ca.Function:
    nx, nu, npar = block.nstates, block.ninputs, block.nparams
    x = ca.SX.sym("x", nx * stack)
    ab = ca.SX.sym("ab", 2 * nu * stack)
    p = ca.SX.sym("p", npar * stack)
    t = ca.SX.sym("t")
    rhs = []
    for xs, abs_, ps in zip(
        _slices(nx, stack), _slices(2 * nu, stack), _slices(npar, stack), strict=True
    ):
        u = ab[abs_][:nu] + ab[abs_][nu:] * t
        rhs.append(block.update(t, x[xs], u, p[ps]))
    return ca.Function(
        function_name(block.name, "ode" if stack == 1 else f"ode{stack}"),
        [x, ab, p, t],
        [ca.vertcat(*rhs)],
        ["x", "ab", "p", "t"],
        ["ode"],
    )


INTEGRATOR_CACHE_BYTES = 64 * 2**20
"""Memory the integrators kept between calls may hold (at most 32 of them).
An integrator keeps buffers of its grid's length: its output times, its key
(the grid's bytes) and work of the states and inputs at every output time, tens
of MB on a grid of a million points; beyond the limit the least recently used
are dropped (a runner that uses one keeps it alive)."""


def _integrator_bytes(key: tuple) -> int:
    """Estimated memory of :func:`cvodes_integrator` for ``key`` (its arguments)."""
    block, grid, *rest = key  # (block, grid, options[, codegen[, constant[, stack]]])
    constant = rest[2] if len(rest) > 2 else False
    stack = rest[3] if len(rest) > 3 else 1
    per_point = 2 + stack * (block.nstates + (0 if constant else 2 * block.ninputs))
    return len(grid) * per_point


def _grid_cache(fn):
    """An lru cache of ``fn(block, grid, ...)`` bounded in memory (and in number, 32)."""
    entries: OrderedDict[tuple, ca.Function] = OrderedDict()
    lock = threading.Lock()

    @functools.wraps(fn)
    def cached(block, grid: bytes, *args):
        key = (block, grid, *args)
        with lock:
            if key in entries:
                entries.move_to_end(key)
                return entries[key]
        value = fn(block, grid, *args)
        with lock:
            entries[key] = value
            total = sum(_integrator_bytes(k) for k in entries)
            while len(entries) > 1 and (total > INTEGRATOR_CACHE_BYTES or len(entries) > 32):
                old, _ = entries.popitem(last=False)
                total -= _integrator_bytes(old)
        return value

    cached.cache_clear = entries.clear
    cached.cache_len = entries.__len__
    return cached


@_grid_cache
def cvodes_integrator(
    block: SymbolicBlock,
    grid: bytes,
    options: CVODES,
    codegen: bool | None = None,
    constant_input: bool = False,
    stack: int = 1,
    ode: ca.Function | None = None,
) -> ca.Function:
    """CVODES over the grid (``grid`` the bytes of a float array, hashable).

    Inputs ``u = a + b t`` change per interval (integrator input ``u``) or,
    with ``constant_input``, are fixed over the whole grid (part of ``p``),
    which spares the solver a restart at every output time.

    With ``stack`` > 1 the integrator carries that many copies of the system.
    CVODES measures the error in the root mean square over all states, so
    each copy's error can be up to ``sqrt(stack)`` times the mean; the
    tolerances are divided by that factor.

    ``ode``: the right-hand side to integrate (default :func:`ode_function`'s),
    e.g. a :func:`ode_lazy` function not yet compiled.
    """
    T = np.frombuffer(grid)
    if ode is None:
        ode = ode_function(block, codegen, stack)
    x = ca.MX.sym("x", block.nstates * stack)
    ab = ca.MX.sym("ab", 2 * block.ninputs * stack)  # u(t) = a + b t on each interval
    p = ca.MX.sym("p", block.nparams * stack)
    t = ca.MX.sym("t")
    if constant_input:
        dae = {"x": x, "p": ca.vertcat(ab, p), "t": t, "ode": ode(x, ab, p, t)}
    else:
        dae = {"x": x, "u": ab, "p": p, "t": t, "ode": ode(x, ab, p, t)}
    scale = float(np.sqrt(stack))
    opts = {
        "reltol": options.rtol / scale,
        "abstol": options.atol / scale,
        "max_num_steps": options.max_steps,
        "disable_internal_warnings": True,
        "regularity_check": False,  # non-finite values are caught after the run
        "show_eval_warnings": False,
    }
    return ca.integrator("cvodes", "cvodes", dae, float(T[0]), T[1:], opts)


OUTPUT_CHUNK = 4096
"""Points per call of the output function: a long grid is evaluated in chunks of
this many points (and a shorter tail padded to a power of two, at least
:data:`_SMALLEST_CHUNK`), so the compiled output functions do not depend on the
grid's length: one small library per system, whatever grids it runs on."""

_SMALLEST_CHUNK = 64


def chunk_sizes() -> tuple[int, ...]:
    """The sizes of the compiled output maps: powers of two up to :data:`OUTPUT_CHUNK`."""
    sizes, n = [], _SMALLEST_CHUNK
    while n < OUTPUT_CHUNK:
        sizes.append(n)
        n *= 2
    return (*sizes, OUTPUT_CHUNK)


@functools.lru_cache(maxsize=64)
def output_maps(
    block: SymbolicBlock, codegen: bool | None, stack: int = 1
) -> dict[int, ca.Function]:
    """The outputs at ``size`` points in one compiled call, for each size of :func:`chunk_sizes`
    (see :func:`_output_symbolic`); all sizes in one library."""
    maps = _output_symbolic(block, stack)
    base = function_name(block.name, "outputs" + ("" if stack == 1 else f"x{stack}"))
    compiled = compile_functions(maps, name=base, enabled=codegen)
    return {m.size2_out(0): f for m, f in zip(maps, compiled, strict=True)}


@functools.lru_cache(maxsize=64)
def output_lazy(block: SymbolicBlock, stack: int = 1) -> LazyLibrary:
    """:func:`output_maps` in the background when large; :func:`lazy_maps` reads it."""
    base = function_name(block.name, "outputs" + ("" if stack == 1 else f"x{stack}"))
    return compile_lazily(_output_symbolic(block, stack), name=base)


def lazy_maps(block: SymbolicBlock, stack: int = 1) -> dict[int, ca.Function]:
    """The output maps of :func:`output_lazy` as they are now, by size as :func:`output_maps`."""
    fns = output_lazy(block, stack).functions()
    maps = _output_symbolic(block, stack)
    return {m.size2_out(0): f for m, f in zip(maps, fns, strict=True)}


@functools.lru_cache(maxsize=64)
def _output_symbolic(block: SymbolicBlock, stack: int) -> list[ca.Function]:
    """The output maps, one for each size of :func:`chunk_sizes`, not compiled.

    ``y(t, x, u, p)`` mapped over the points with ``p`` shared by all: takes
    ``t`` (1, size), the states (nstates, size) and the inputs (ninputs,
    size), returns (noutputs, size); with ``stack`` copies of the system,
    their states, inputs, parameters and outputs are concatenated per point.
    """
    nx, nu, npar = block.nstates, block.ninputs, block.nparams
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", nx * stack)
    u = ca.SX.sym("u", nu * stack)
    p = ca.SX.sym("p", npar * stack)
    ys = [
        block.out(t, x[xs], u[us], p[ps])
        for xs, us, ps in zip(
            _slices(nx, stack), _slices(nu, stack), _slices(npar, stack), strict=True
        )
    ]
    y = ca.Function("y", [t, x, u, p], [ca.vertcat(*ys)], ["t", "x", "u", "p"], ["y"])
    base = function_name(block.name, "outputs" + ("" if stack == 1 else f"x{stack}"))
    return [y.map(f"{base}_{n}", "serial", n, [3], [], {}) for n in chunk_sizes()]
