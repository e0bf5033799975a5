"""Conventions of the public surface: documented parameters, unknown keywords rejected.

Walks ``controlarm.__all__`` and the ``__all__`` of ``controlarm.fuzzy`` and
``controlarm.tune``. Every public callable must have a numpydoc docstring
whose Parameters section names each of its parameters (for a class: the
class docstring or its ``__init__`` docstring, when the constructor is
controlarm's own); every factory must reject an unknown keyword argument
with a ``TypeError`` naming it.

A public name that does not meet the convention is not exempted: it is
marked ``xfail(strict=True)`` below with the reason, so the owner of the
docstring fixes it and then removes the mark (a fixed docstring makes the
strict xfail fail).
"""

from __future__ import annotations

import importlib
import inspect
import warnings

import numpy as np
import pytest

import controlarm

try:  # numpydoc is in the ``docs`` extra; without it the docstring checks cannot run
    from numpydoc.docscrape import NumpyDocString
except ImportError:  # pragma: no cover - depends on the environment
    NumpyDocString = None

MODULES = ("controlarm", "controlarm.fuzzy", "controlarm.tune", "controlarm.identify")

# Known docstring problems (name -> what is missing); see the test module docstring.
KNOWN_PROBLEMS: dict[str, str] = {}


def _public_callables() -> list[tuple[str, object]]:
    """(qualified public name, object) for every public callable, each object once."""
    seen: set[int] = set()
    out = []
    for modname in MODULES:
        try:
            mod = importlib.import_module(modname)
        except ImportError:  # an optional subpackage that is not there
            continue
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.ismodule(obj) or not callable(obj) or id(obj) in seen:
                continue
            seen.add(id(obj))
            out.append((f"{modname}.{name}", obj))
    return out


def _constructor_owner(cls: type) -> type:
    """The class in the MRO that defines the constructor actually used."""
    for klass in cls.__mro__:
        if "__init__" in vars(klass) or ("__new__" in vars(klass) and klass is not object):
            return klass
    return object


def _parameters(obj: object) -> list[str]:
    """Names a docstring must document: the callable's own parameters, no ``self``."""
    if inspect.isclass(obj) and not _constructor_owner(obj).__module__.startswith("controlarm"):
        return []  # constructor inherited from outside controlarm: nothing of ours
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    return [p.name for p in sig.parameters.values() if p.name not in ("self", "cls")]


def _parse(doc: str | None) -> tuple[object | None, list[str]]:
    """Parse a numpydoc docstring; the warnings numpydoc raised while parsing."""
    if not doc:
        return None, []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parsed = NumpyDocString(inspect.cleandoc(doc))
    return parsed, [str(w.message) for w in caught]


# Result records: frozen dataclasses that controlarm returns and users read rather than
# construct. numpydoc documents such classes under Attributes, so for them an
# Attributes entry counts as documenting the constructor argument of the same name.
RESULT_RECORDS = {
    "controlarm.identify.IdentificationResult",
    "controlarm.identify.IdentificationData",
    "controlarm.identify.FourierReference",
    "controlarm.AuditResult",
    "controlarm.LimitCycle",
    "controlarm.DescribingFunctionCycle",
    "controlarm.analysis.LimitCycle",
    "controlarm.analysis.DescribingFunctionCycle",
    "controlarm.LimitViolations",
    "controlarm.arm.LimitViolations",
    "controlarm.BatchResponse",
    "controlarm.Comparison",
    "controlarm.LinkMetrics",
    "controlarm.StepMetrics",
    "controlarm.TuningResult",
    "controlarm.tune.MinimumTime",
    "controlarm.tune.RequirementCheck",
    "controlarm.tune.TuningRun",
    "controlarm.tune.ControllerKind",
    "controlarm.tune.CheckData",
    "controlarm.tune.NLPSignals",
    "controlarm.tune.MonteCarloCheck",
    "controlarm.tune.Certificate",
    "controlarm.tune.RobustStory",
    "controlarm.tune.WorstCase",
    "controlarm.Reference",
}


def _documented_names(parsed, sections=("Parameters", "Other Parameters")) -> set[str]:
    names: set[str] = set()
    if parsed is None:
        return names
    for param in [p for sec in sections for p in parsed[sec]]:
        for name in param.name.split(","):
            name = name.strip().lstrip("*")
            if name:
                names.add(name)
    return names


def _case(name: str, obj: object):
    marks = []
    if name in KNOWN_PROBLEMS:
        marks.append(pytest.mark.xfail(strict=True, reason=KNOWN_PROBLEMS[name]))
    return pytest.param(name, obj, id=name, marks=marks)


PUBLIC = _public_callables()


def test_public_surface_is_found():
    names = {name for name, _ in PUBLIC}
    for expected in ("controlarm.planar_arm", "controlarm.simulate", "controlarm.fuzzy.evalfis"):
        assert expected in names


@pytest.mark.parametrize(("name", "obj"), [_case(n, o) for n, o in PUBLIC])
def test_parameters_are_documented(name, obj):
    if NumpyDocString is None:
        pytest.skip("numpydoc is not installed (pip install '.[docs]')")
    doc = inspect.getdoc(obj) if not inspect.isclass(obj) else obj.__doc__
    assert doc, f"{name} has no docstring"
    assert doc.strip(), f"{name} has an empty docstring"
    parsed, problems = _parse(doc)
    assert not problems, f"{name}: numpydoc cannot parse the docstring: {problems}"
    documented = _documented_names(parsed)
    if name in RESULT_RECORDS:
        documented |= _documented_names(parsed, ("Attributes",))
    if inspect.isclass(obj):
        init_doc = vars(_constructor_owner(obj)).get("__init__")
        init_doc = getattr(init_doc, "__doc__", None)
        if init_doc and not init_doc.startswith("Initialize self"):
            init_parsed, init_problems = _parse(init_doc)
            assert not init_problems, f"{name}.__init__: numpydoc: {init_problems}"
            documented |= _documented_names(init_parsed)
    expected = _parameters(obj)
    missing = [p for p in expected if p not in documented]
    where = "class or __init__ docstring" if inspect.isclass(obj) else "docstring"
    assert not missing, (
        f"{name}{'' if inspect.isclass(obj) else '()'}: the Parameters section of its {where} "
        f"does not name {', '.join(missing)} "
        f"(documents: {', '.join(sorted(documented)) or 'none'})"
    )


# -- factories reject unknown keyword arguments ------------------------------------------


def _factory_calls():
    """Each factory with valid arguments; the test adds one unknown keyword."""
    arm = controlarm.planar_arm()
    timepts = np.linspace(0.0, 0.1, 11)
    pd = controlarm.pd(50.0, 10.0, n=3)
    geared = controlarm.planar_arm(controlarm.ArmParams.paper().replace(torque_constant=0.1))
    return {
        "planar_arm": ((), {}),
        "pd": ((50.0, 10.0), {"n": 3}),
        "pid": ((50.0, 1.0, 10.0), {"n": 3}),
        "fuzzy_pd": ((20.0, 10.0), {"n": 3}),
        "computed_torque": ((arm, 100.0, 20.0), {}),
        "gravity_compensation": ((arm,), {}),
        "saturation": ((100.0,), {"n": 3}),
        "closed_loop": ((arm, pd), {}),
        "current_output": ((pd, geared), {}),
        "motor_drive": ((geared,), {}),
        "current_loop": ((geared, pd), {}),
        "step": ((1.0,), {"n": 3}),
        "ramp": ((0.5,), {"n": 3}),
        "quintic": ((0.0, 1.0), {"n": 3}),
        "waypoints": (([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]],), {"times": [0.0, 1.0]}),
        "simulate": ((arm, timepts), {}),
        "simulate_batch": ((arm, timepts), {}),
        "step_metrics": ((1 - np.exp(-10 * timepts), timepts), {"reference": 1.0}),
        "compare": (
            ({"a": controlarm.step_metrics(1 - np.exp(-10 * timepts), timepts, reference=1.0)},),
            {},
        ),
    }


FACTORIES = [
    "planar_arm",
    "pd",
    "pid",
    "fuzzy_pd",
    "computed_torque",
    "gravity_compensation",
    "saturation",
    "closed_loop",
    "current_output",
    "motor_drive",
    "current_loop",
    "step",
    "ramp",
    "quintic",
    "waypoints",
    "simulate",
    "simulate_batch",
    "step_metrics",
    "compare",
]


@pytest.fixture(scope="module")
def factory_calls():
    return _factory_calls()


@pytest.mark.parametrize("name", FACTORIES)
def test_factory_accepts_its_valid_call(name, factory_calls):
    args, kwargs = factory_calls[name]
    getattr(controlarm, name)(*args, **kwargs)  # the call below differs only by the keyword


@pytest.mark.parametrize("name", FACTORIES)
def test_factory_rejects_unknown_keyword(name, factory_calls):
    args, kwargs = factory_calls[name]
    with pytest.raises(TypeError, match="not_an_option"):
        getattr(controlarm, name)(*args, **kwargs, not_an_option=1)


# -- required inputs positional, options keyword-only ------------------------------------

KEYWORD_ONLY_MODULES = (
    "controlarm",
    "controlarm.controllers",
    "controlarm.arm",
    "controlarm.analysis",
    "controlarm.plotting",
    "controlarm.report",
    "controlarm.fuzzy",
    "controlarm.metrics",
    "controlarm.identify",
)

# Parameters with a default that keep their place, and why: an optional *input* (the
# arm itself, the controller to wrap, the time axis of sampled data) or a signature
# that python-control or DESIGN.md fixes.
POSITIONAL_WITH_DEFAULT = {
    "planar_arm": {"params"},  # DESIGN: planar_arm(params=None, *, name, model)
    "simulate": {"inputs", "initial_state", "params"},  # input_output_response's order
    "simulate_batch": {"inputs", "initial_state", "params"},
    "default_ku": {"arm"},  # the arm it is computed for (Table 2 by default)
    "open_loop_response": {"arm"},  # the arm that falls (Table 2 by default)
    "gravity_compensation": {"controller"},  # the controller it wraps (none: g(q) alone)
    "step": {"amplitude"},  # the step itself (1 by default)
    "step_metrics": {"timepts"},  # the time axis of array data: stepinfo(y, t)
}


def _public_functions() -> list[tuple[str, object]]:
    seen: set[int] = set()
    out = []
    for modname in KEYWORD_ONLY_MODULES:
        mod = importlib.import_module(modname)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if not inspect.isfunction(obj) or id(obj) in seen:
                continue
            seen.add(id(obj))
            out.append((name, obj))
    return out


PUBLIC_FUNCTIONS = _public_functions()


@pytest.mark.parametrize(("name", "fn"), PUBLIC_FUNCTIONS, ids=[n for n, _ in PUBLIC_FUNCTIONS])
def test_options_are_keyword_only(name, fn):
    sig = inspect.signature(fn)
    positional_options = {
        p.name
        for p in sig.parameters.values()
        if p.kind is p.POSITIONAL_OR_KEYWORD and p.default is not p.empty
    }
    extra = positional_options - POSITIONAL_WITH_DEFAULT.get(name, set())
    assert not extra, f"{name}{sig}: options {sorted(extra)} can be passed by position"


@pytest.mark.parametrize(
    ("cls", "required"),
    [
        (controlarm.ArmParams, ("masses", "lengths", "inertias")),
        (controlarm.StepEnvelope, ()),
    ],
    ids=["ArmParams", "StepEnvelope"],
)
def test_value_classes_take_their_options_by_keyword(cls, required):
    params = inspect.signature(cls).parameters.values()
    assert tuple(p.name for p in params if p.kind is p.POSITIONAL_OR_KEYWORD) == required


# -- signatures say what they expect: controlarm._typing's aliases, not Any ---------------

# Parameters annotated Any because they take anything.
ANY_ALLOWED = {("jsonable", "value")}

# The packages whose signatures use controlarm._typing. Not walked: controlarm.fuzzy,
# whose functions take floats, numpy arrays and CasADi expressions alike (as MATLAB's
# do), and controlarm.simulation and controlarm.blocks, whose own owners type them.
TYPED_PACKAGES = (
    "controlarm.controllers",
    "controlarm.arm",
    "controlarm.analysis",
    "controlarm.plotting",
    "controlarm.report",
    "controlarm.metrics",
    "controlarm.tune",
    "controlarm._closed_loop",
    "controlarm.identify",
)
TYPED_FUNCTIONS = [
    (name, fn)
    for name, fn in [
        *PUBLIC_FUNCTIONS,
        *((n, getattr(controlarm.tune, n)) for n in ("minimum_time", "tune", "verify", "main")),
    ]
    if fn.__module__.startswith(TYPED_PACKAGES)
]


@pytest.mark.parametrize(("name", "fn"), TYPED_FUNCTIONS, ids=[n for n, _ in TYPED_FUNCTIONS])
def test_public_signatures_say_what_they_expect(name, fn):
    params = inspect.signature(fn).parameters.values()
    untyped = [p.name for p in params if p.annotation is p.empty]
    anything = [
        p.name for p in params if p.annotation == "Any" and (name, p.name) not in ANY_ALLOWED
    ]
    assert not untyped, f"{name}: parameters {untyped} have no type hint"
    assert not anything, (
        f"{name}: parameters {anything} are annotated Any (see controlarm._typing)"
    )


def test_aliases_are_documented():
    import controlarm._typing as typing_mod

    assert set(typing_mod.__all__) == {"ArmLike", "ArrayLike", "Gains", "PerLink"}
    assert inspect.signature(controlarm.pd).parameters["kp"].annotation == "PerLink"
    assert inspect.signature(controlarm.pd).parameters["arm"].annotation == "ArmLike | None"
    for alias in ("PerLink", "ArmLike", "Gains"):
        assert f":data:`{alias}`" in typing_mod.__doc__


def test_arm_like_is_a_planar_arm_or_its_params(paper_arm):
    params = paper_arm.arm_params
    np.testing.assert_allclose(
        controlarm.default_ku(paper_arm), controlarm.default_ku(params), rtol=0
    )
    a = controlarm.open_loop_response(paper_arm, duration=0.2, dt=0.01)
    b = controlarm.open_loop_response(arm=params, duration=0.2, dt=0.01)
    np.testing.assert_allclose(a.outputs, b.outputs, rtol=0, atol=0)
    with pytest.raises(TypeError, match="arm must be a PlanarArm or ArmParams, got dict"):
        controlarm.open_loop_response({"m": 1.0})
    with pytest.raises(TypeError, match="arm must be a PlanarArm or ArmParams, got dict"):
        controlarm.default_ku({"m": 1.0})
