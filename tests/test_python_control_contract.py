"""Contract with python-control's private hooks, which controlarm overrides.

controlarm relies on parts of python-control that are not its public API:

* ``CasadiIOSystem`` (``controlarm/blocks/_iosys.py``) overrides
  ``NonlinearIOSystem._rhs(t, x, u)``, ``_out(t, x, u)`` and
  ``_update_params(params)``, and reads ``_current_params`` after calling the
  base ``_update_params``: the parameter vector is rebuilt once per
  simulation, not once per right-hand-side call;
* ``ClosedLoop`` (``controlarm/_closed_loop.py``) overrides
  ``InterconnectedSystem._update_params`` to reject unknown parameter keys,
  and is built with ``InterconnectedSystem``'s constructor from fully
  qualified signal names;
* ``compile_system`` (``controlarm/blocks/_compile.py``) reads an
  ``InterconnectedSystem``'s ``syslist``, ``connect_map``, ``input_map``,
  ``output_map`` and ``unused_signals()``, and caches per diagram in a
  ``WeakKeyDictionary`` (diagrams must hash by identity).

Each test fails with a message naming the hook. When one fails after a
python-control upgrade, fix controlarm's override before widening the
``control`` pin in ``pyproject.toml``.
"""

from __future__ import annotations

import tomllib
import weakref
from pathlib import Path

import casadi as ca
import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose
from packaging.specifiers import SpecifierSet
from packaging.version import Version

import controlarm
from controlarm.blocks import CasadiIOSystem, SymbolicBlock

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"
TIGHT = {"solve_ivp_kwargs": {"rtol": 1e-10, "atol": 1e-12, "method": "LSODA"}}


def broken(hook: str, what: str) -> str:
    return (
        f"python-control {ct.__version__} broke the contract of {hook}: {what}. "
        "controlarm overrides or reads it (see this module's docstring); fix controlarm "
        "before widening the 'control' pin in pyproject.toml"
    )


# -- blocks that record how python-control calls them ------------------------------------


class Spy(CasadiIOSystem):
    """A CasadiIOSystem that records every call of the hooks it overrides."""

    def __init__(self, block: SymbolicBlock):
        self.calls: list[tuple[str, tuple]] = []
        super().__init__(block)

    def _update_params(self, params):
        self.calls.append(("_update_params", (params,)))
        super()._update_params(params)

    def _rhs(self, *args):
        self.calls.append(("_rhs", args))
        return super()._rhs(*args)

    def _out(self, *args):
        self.calls.append(("_out", args))
        return super()._out(*args)

    def of(self, hook: str) -> list[tuple]:
        return [args for name, args in self.calls if name == hook]


def plant() -> Spy:
    """``x' = -a x + u``, ``y = c x`` (a = 1, c = 3)."""
    t, x, u = ca.SX.sym("t"), ca.SX.sym("x"), ca.SX.sym("u")
    a, c = ca.SX.sym("a"), ca.SX.sym("c")
    block = SymbolicBlock.from_expressions(
        "plant",
        t=t,
        x=x,
        u=u,
        p={"a": a, "c": c},
        defaults={"a": [1.0], "c": [3.0]},
        xdot=-a * x + u,
        y=c * x,
        inputs=["u[0]"],
        outputs=["y[0]"],
        states=["x[0]"],
    )
    return Spy(block)


def gain() -> Spy:
    """Static ``u = k e`` (k = 2): a feedthrough block."""
    t, e, k = ca.SX.sym("t"), ca.SX.sym("e"), ca.SX.sym("k")
    block = SymbolicBlock.from_expressions(
        "gain",
        t=t,
        x=ca.SX(0, 1),
        u=e,
        p={"k": k},
        defaults={"k": [2.0]},
        xdot=ca.SX(0, 1),
        y=k * e,
        inputs=["e[0]"],
        outputs=["u[0]"],
        states=[],
    )
    return Spy(block)


SPECS = {
    "connections": [["plant.u[0]", "gain.u[0]"], ["gain.e[0]", "-plant.y[0]"]],
    "inplist": ["gain.e[0]"],
    "outlist": ["plant.y[0]", "gain.u[0]"],
    "inputs": ["r[0]"],
    "outputs": ["y[0]", "u[0]"],
    "name": "loop",
}


def diagram() -> tuple[ct.InterconnectedSystem, Spy, Spy]:
    p, g = plant(), gain()
    return ct.interconnect([p, g], **SPECS), p, g


def assert_called_with_t_x_u(spy: Spy, hook: str, nx: int, nu: int) -> None:
    calls = spy.of(hook)
    assert calls, broken(hook, f"input_output_response never called {spy.name}.{hook}")
    for args in calls:
        assert len(args) == 3, broken(hook, f"called with {len(args)} arguments, not (t, x, u)")
        t, x, u = args
        assert np.ndim(t) == 0, broken(hook, f"t is not a scalar: {t!r}")
        assert np.shape(x) == (nx,), broken(hook, f"x has shape {np.shape(x)}, not ({nx},)")
        assert np.shape(u) == (nu,), broken(hook, f"u has shape {np.shape(u)}, not ({nu},)")


# -- the pin ---------------------------------------------------------------------------------


def test_installed_version_is_the_one_this_contract_was_written_for():
    deps = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"]["dependencies"]
    (pin,) = [d for d in deps if d.startswith("control")]
    spec = SpecifierSet(pin[len("control") :])
    assert any(s.operator == "<" for s in spec), (
        f"pyproject.toml pins {pin!r} without an upper bound: controlarm overrides private "
        "python-control hooks, so the pin stays below the next minor release"
    )
    assert Version(ct.__version__) in spec, (
        f"python-control {ct.__version__} is outside the pinned {pin!r}"
    )


# -- a single block: _update_params, _rhs, _out -------------------------------------------


def test_input_output_response_calls_the_hooks_with_t_x_u():
    sys = plant()
    T = np.linspace(0, 1, 11)
    ct.input_output_response(sys, T, 0.5, 1.0, **TIGHT)
    assert_called_with_t_x_u(sys, "_rhs", 1, 1)
    assert_called_with_t_x_u(sys, "_out", 1, 1)


def test_update_params_receives_the_params_given_to_input_output_response():
    sys = plant()
    T = np.linspace(0, 1, 11)
    given = {"plant.a": 2.0}
    resp = ct.input_output_response(sys, T, 0.0, 1.0, params=given, **TIGHT)
    calls = sys.of("_update_params")
    assert calls, broken("_update_params", "input_output_response did not call it")
    assert any(args[0] == given for args in calls), broken(
        "_update_params",
        f"never called with the params given to input_output_response ({given}); "
        f"got {[args[0] for args in calls]}",
    )
    # it is called before the integration, not from inside every right-hand side
    first_rhs = next(i for i, (name, _) in enumerate(sys.calls) if name == "_rhs")
    assert sys.calls[0][0] == "_update_params", broken(
        "_update_params", f"not called before the first _rhs (call {first_rhs})"
    )
    assert len(calls) < len(sys.of("_rhs")), broken(
        "_update_params", "called as often as _rhs: controlarm rebuilds its parameter vector there"
    )
    # the base _update_params leaves the merged values in _current_params, which
    # CasadiIOSystem._update_params reads to rebuild its parameter vector
    assert sys._current_params == sys.params | given, broken(
        "NonlinearIOSystem._update_params",
        f"_current_params is {sys._current_params}, expected the defaults updated by {given}",
    )
    # and so the given value is the one the simulation used: y = 3 exp(-2 t)
    assert_allclose(
        resp.outputs, 3 * np.exp(-2 * T), rtol=1e-7, err_msg=broken("_update_params", "unused")
    )


def test_output_and_dynamics_go_through_update_params():
    sys = plant()
    assert_allclose(sys.dynamics(0.0, [1.0], [0.0], params={"plant.a": 4.0}), [-4.0])
    assert_allclose(sys.output(0.0, [1.0], [0.0], params={"plant.c": 5.0}), [5.0])
    assert [name for name, _ in sys.calls] == [
        "_update_params",
        "_rhs",
        "_update_params",
        "_out",
    ], broken("dynamics/output", f"expected _update_params then _rhs/_out, got {sys.calls}")


# -- an interconnection: the hooks of its subsystems -------------------------------------


def test_interconnected_system_forwards_params_and_calls_subsystem_hooks():
    sys, p, g = diagram()
    T = np.linspace(0, 1, 11)
    given = {"gain.k": 4.0}
    resp = ct.input_output_response(sys, T, 1.0, 0.0, params=given, **TIGHT)
    for spy in (p, g):
        calls = spy.of("_update_params")
        assert any(given.items() <= dict(args[0]).items() for args in calls), broken(
            "InterconnectedSystem._update_params",
            f"{spy.name}._update_params never received the given params {given}",
        )
    assert_called_with_t_x_u(p, "_rhs", 1, 1)
    assert_called_with_t_x_u(p, "_out", 1, 1)
    assert_called_with_t_x_u(g, "_out", 0, 1)
    assert not g.of("_rhs"), broken("InterconnectedSystem._rhs", "called _rhs of a static block")
    # x' = -x + 4 (1 - 3 x): x = (4 / 13) (1 - exp(-13 t)), y = 3 x
    assert_allclose(resp.outputs[0], 12 / 13 * (1 - np.exp(-13 * T)), rtol=1e-6, atol=1e-9)


def test_closed_loop_update_params_sees_the_users_params(paper_arm):
    loop = controlarm.closed_loop(paper_arm, controlarm.pd(50.0, 10.0, n=3))
    T = np.linspace(0, 0.01, 3)
    for call in (
        lambda: ct.input_output_response(loop, T, 0.0, params={"pd.kq": 1.0}),
        lambda: loop.output(0.0, np.zeros(6), np.zeros(3), params={"pd.kq": 1.0}),
        lambda: loop.dynamics(0.0, np.zeros(6), np.zeros(3), params={"pd.kq": 1.0}),
    ):
        with pytest.raises(ValueError, match=r"unknown parameter key 'pd\.kq'"):
            call()


# -- the structure of an interconnection -------------------------------------------------


def test_interconnected_system_exposes_its_structure():
    sys, p, g = diagram()
    for attr in ("syslist", "connect_map", "input_map", "output_map", "unused_signals"):
        assert hasattr(sys, attr), broken(f"InterconnectedSystem.{attr}", "missing")
    assert sys.syslist == [p, g], broken("syslist", "not the list of the given subsystems")
    assert all(a is b for a, b in zip(sys.syslist, [p, g], strict=True)), broken(
        "syslist", "holds copies, not the given subsystems"
    )
    shapes = {
        "connect_map": (2, 2),  # subsystem inputs x subsystem outputs
        "input_map": (2, 1),  # subsystem inputs x system inputs
        "output_map": (2, 4),  # system outputs x (subsystem outputs + subsystem inputs)
    }
    for attr, shape in shapes.items():
        assert np.shape(getattr(sys, attr)) == shape, broken(
            attr, f"shape {np.shape(getattr(sys, attr))}, expected {shape}"
        )
    # the signal equations compile_system solves symbolically:
    #   u_sub = connect_map @ y_sub + input_map @ u,  y = output_map @ [y_sub; u_sub]
    # with states and signals stacked in syslist order
    rng = np.random.default_rng(0)
    for _ in range(5):
        x, u = rng.standard_normal(1), rng.standard_normal(1)
        u_sub = np.zeros(2)
        for _ in range(3):
            y_sub = np.r_[p.output(0.0, x, u_sub[:1]), g.output(0.0, [], u_sub[1:])]
            u_sub = sys.connect_map @ y_sub + sys.input_map @ u
        assert_allclose(
            sys.output(0.0, x, u),
            sys.output_map @ np.r_[y_sub, u_sub],
            rtol=1e-13,
            err_msg=broken("connect_map/input_map/output_map", "signal equations changed"),
        )
        assert_allclose(
            sys.dynamics(0.0, x, u),
            p.dynamics(0.0, x, u_sub[:1]),
            rtol=1e-13,
            err_msg=broken("InterconnectedSystem._rhs", "states not stacked in syslist order"),
        )
    # interconnect merges the subsystems' params into one flat dict (ClosedLoop checks keys
    # against it)
    assert sys.params.keys() == {"plant.a", "plant.c", "gain.k"}, broken(
        "InterconnectedSystem.params", f"not the merged subsystem params: {sys.params}"
    )


def test_unused_signals_names_unconnected_inputs():
    p, g = plant(), gain()
    specs = SPECS | {"connections": [["gain.e[0]", "-plant.y[0]"]]}  # plant.u[0] left open
    with pytest.warns(UserWarning, match="Unused input"):
        sys = ct.interconnect([p, g], **specs)
    unused_inputs, unused_outputs = sys.unused_signals()
    assert unused_inputs == {(0, 0): "plant.u[0]"}, broken(
        "unused_signals", f"returned {unused_inputs!r} for the open input plant.u[0]"
    )
    assert unused_outputs == {}, broken("unused_signals", f"unused outputs {unused_outputs!r}")


def test_constructor_parses_fully_qualified_signals_like_interconnect():
    # closed_loop builds its ClosedLoop with InterconnectedSystem's constructor
    ref, p, g = diagram()
    sys = ct.InterconnectedSystem([p, g], **SPECS, connection_type="explicit")
    for attr in ("connect_map", "input_map", "output_map"):
        assert_allclose(
            getattr(sys, attr),
            getattr(ref, attr),
            rtol=0,
            err_msg=broken("InterconnectedSystem.__init__", f"{attr} differs from interconnect's"),
        )
    for attr in ("name", "input_labels", "output_labels", "state_labels", "params", "dt"):
        assert getattr(sys, attr) == getattr(ref, attr), broken(
            "InterconnectedSystem.__init__", f"{attr} differs from interconnect's"
        )


def test_interconnected_systems_hash_by_identity_and_take_weak_references():
    a, _, _ = diagram()
    b, _, _ = diagram()
    assert a != b, broken("InterconnectedSystem.__eq__", "equal diagrams compare equal")
    assert hash(a) == object.__hash__(a), broken(
        "InterconnectedSystem.__hash__", "not by identity (compile_system's cache keys on it)"
    )
    assert weakref.ref(a)() is a, broken("InterconnectedSystem", "no weak references")
