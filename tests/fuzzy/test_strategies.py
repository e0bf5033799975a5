"""Hypothesis strategies shared by the fuzzy tests, and checks of them.

``test_fuzzy_engine`` and ``test_fuzzy_fis`` import the strategies from here
(``tests`` is a package).
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from controlarm.fuzzy import FIS, MembershipFunction, Rule, Variable

COORD = st.floats(-100, 100, allow_nan=False, allow_infinity=False)
WIDTH = st.floats(0.05, 50).flatmap(lambda v: st.sampled_from([v, -v]))
SLOPE = st.floats(-20, 20, allow_nan=False)
EDGE = st.one_of(COORD, st.sampled_from([-1.0, 0.0, 1.0]))  # repeats give degenerate cases


def _sorted(n: int) -> st.SearchStrategy[tuple[float, ...]]:
    return st.lists(EDGE, min_size=n, max_size=n).map(lambda v: tuple(sorted(v)))


def _pairs_sorted() -> st.SearchStrategy[tuple[float, ...]]:
    return st.tuples(_sorted(2), _sorted(2)).map(lambda ab: ab[0] + ab[1])


PARAMS = {
    "trimf": _sorted(3),
    "trapmf": _pairs_sorted(),
    "gaussmf": st.tuples(WIDTH, COORD),
    "gauss2mf": st.tuples(WIDTH, COORD, WIDTH, COORD),
    "gbellmf": st.tuples(WIDTH, st.floats(-5, 5), COORD),
    "sigmf": st.tuples(SLOPE, COORD),
    "dsigmf": st.tuples(SLOPE, COORD, SLOPE, COORD),
    "psigmf": st.tuples(SLOPE, COORD, SLOPE, COORD),
    "zmf": st.tuples(EDGE, EDGE),
    "smf": st.tuples(EDGE, EDGE),
    "pimf": st.tuples(EDGE, EDGE, EDGE, EDGE),
}
MF_TYPES = tuple(PARAMS)

NAME_CHARS = st.characters(
    codec="utf-8", exclude_characters="'\n\r", exclude_categories=("Cs", "Cc")
)
NAMES = st.text(NAME_CHARS, min_size=1, max_size=8).filter(lambda s: s.strip() == s)


@st.composite
def membership_functions(draw: st.DrawFn, types: tuple[str, ...] = MF_TYPES) -> MembershipFunction:
    mf_type = draw(st.sampled_from(types))
    return MembershipFunction(draw(NAMES), mf_type, draw(PARAMS[mf_type]))


@st.composite
def variables(draw: st.DrawFn, name: str, role: str, fis_type: str, n_inputs: int) -> Variable:
    lo = draw(COORD)
    hi = lo + draw(st.floats(0.1, 100))
    n_mfs = draw(st.integers(1, 4))
    if role == "output" and fis_type == "sugeno":
        mfs = []
        for _ in range(n_mfs):
            if draw(st.booleans()):
                mfs.append(MembershipFunction(draw(NAMES), "constant", (draw(COORD),)))
            else:
                coeffs = draw(st.lists(COORD, min_size=n_inputs + 1, max_size=n_inputs + 1))
                mfs.append(MembershipFunction(draw(NAMES), "linear", coeffs))
    else:
        mfs = [draw(membership_functions()) for _ in range(n_mfs)]
    return Variable(name, (lo, hi), mfs)


@st.composite
def systems(draw: st.DrawFn, fis_type: str | None = None) -> FIS:
    """Random, valid FIS of either type (names unique, indices in range)."""
    fis_type = fis_type or draw(st.sampled_from(["sugeno", "mamdani"]))
    n_in = draw(st.integers(1, 3))
    n_out = draw(st.integers(1, 2))
    base = draw(NAMES)
    inputs = [draw(variables(f"{base}in{i}", "input", fis_type, n_in)) for i in range(n_in)]
    outputs = [draw(variables(f"{base}out{i}", "output", fis_type, n_in)) for i in range(n_out)]
    neg_out = fis_type == "mamdani"
    rules = []
    for _ in range(draw(st.integers(0, 6))):
        ante = [draw(st.integers(-len(v.mfs), len(v.mfs))) for v in inputs]
        cons = [draw(st.integers(-len(v.mfs) if neg_out else 0, len(v.mfs))) for v in outputs]
        # no subnormal weights: CasADi folds constants in another order than numpy, which
        # is a rounding difference in normal numbers but loses all digits in subnormal ones
        weight = draw(st.one_of(st.just(0.0), st.floats(1e-6, 1)))
        rules.append(Rule(ante, cons, weight, draw(st.sampled_from([1, 2]))))
    if fis_type == "sugeno":
        methods = {
            "and_method": draw(st.sampled_from(["min", "prod"])),
            "or_method": draw(st.sampled_from(["max", "probor"])),
            "defuzz_method": draw(st.sampled_from(["wtaver", "wtsum"])),
        }
    else:
        methods = {
            "and_method": draw(st.sampled_from(["min", "prod"])),
            "or_method": draw(st.sampled_from(["max", "probor"])),
            "imp_method": draw(st.sampled_from(["min", "prod"])),
            "agg_method": draw(st.sampled_from(["max", "sum", "probor"])),
            "defuzz_method": draw(st.sampled_from(["centroid", "bisector", "mom", "som", "lom"])),
        }
    return FIS(draw(st.text(NAME_CHARS, max_size=10)), fis_type, inputs, outputs, rules, **methods)


# --- checks of the strategies themselves ---------------------------------------


@settings(max_examples=30, deadline=None)
@given(fis=systems())
def test_systems_are_valid_and_named_uniquely(fis: FIS) -> None:
    names = fis.input_names + fis.output_names
    assert len(set(names)) == len(names)
    assert fis.type in ("sugeno", "mamdani")
    for rule in fis.rules:
        assert len(rule.antecedent) == len(fis.inputs)
        assert len(rule.consequent) == len(fis.outputs)


@given(data=st.data())
def test_params_strategies_cover_every_input_mf_type(data: st.DataObject) -> None:
    from controlarm.fuzzy import INPUT_MF_TYPES

    assert set(MF_TYPES) == set(INPUT_MF_TYPES)
    mf = data.draw(membership_functions())
    assert mf.type in INPUT_MF_TYPES
