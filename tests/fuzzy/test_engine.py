"""The fuzzy engine: membership functions, inference, backends, conventions.

Reference values are computed by hand in each test, from MATLAB's formulas,
independently of the engine.
"""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import controlarm.fuzzy as fz
from controlarm.fuzzy import FIS, MembershipFunction, Rule, Variable
from tests.fuzzy.test_strategies import MF_TYPES, PARAMS, systems

MF = MembershipFunction
REF_CSV = Path(__file__).parents[3] / "shared" / "data" / "paper_flc_ref.csv"
PAPER = fz.paper_fis()
PAPER_F = fz.casadi_function(PAPER)
POINT = st.floats(-1e4, 1e4, allow_nan=False)
NEAR = st.floats(-3, 3, allow_nan=False)


def sat(v: float) -> float:
    return min(max(v, -1.0), 1.0)


def tri(x: float, a: float, b: float, c: float) -> float:
    """trimf for a < b < c, by hand."""
    if x <= a or x >= c:
        return 0.0
    return (x - a) / (b - a) if x <= b else (c - x) / (c - b)


# --- membership functions --------------------------------------------------------


@pytest.mark.parametrize(
    ("mf_type", "params", "x", "expected"),
    [
        # trimf, including MATLAB's vertical sides and the spike
        ("trimf", (0, 1, 2), [-1, 0, 0.25, 1, 1.5, 2, 3], [0, 0, 0.25, 1, 0.5, 0, 0]),
        ("trimf", (0, 0, 2), [-1e-9, 0, 0.5, 2], [0, 1, 0.75, 0]),
        ("trimf", (0, 2, 2), [0, 1.5, 2, 2 + 1e-9], [0, 0.75, 1, 0]),
        ("trimf", (1, 1, 1), [0.999, 1, 1.001], [0, 1, 0]),
        # trapmf, with a vertical side and with b > c (peak below 1)
        ("trapmf", (0, 1, 2, 4), [-1, 0.5, 1, 1.7, 3, 4, 5], [0, 0.5, 1, 1, 0.5, 0, 0]),
        ("trapmf", (0, 0, 1, 1), [-0.1, 0, 1, 1.1], [0, 1, 1, 0]),
        ("trapmf", (0, 2, 1, 3), [1.5], [0.75]),
        # gaussmf, gauss2mf (plateau between c1 and c2; peak < 1 when c1 > c2)
        ("gaussmf", (2, 5), [5, 7, 1], [1, math.exp(-0.5), math.exp(-2)]),
        ("gaussmf", (-2, 5), [7], [math.exp(-0.5)]),
        ("gauss2mf", (1, 0, 2, 3), [-1, 0, 1.5, 3, 5], [math.exp(-0.5), 1, 1, 1, math.exp(-0.5)]),
        ("gauss2mf", (1, 2, 1, 0), [1], [math.exp(-0.5) ** 2]),
        # gbellmf, incl. MATLAB's b == 0 (0.5) and b < 0 (0 at the centre)
        ("gbellmf", (2, 4, 6), [6, 8, 4, 10], [1, 0.5, 0.5, 1 / (1 + 2**8)]),
        ("gbellmf", (2, 0, 6), [6, 100], [0.5, 0.5]),
        ("gbellmf", (2, -1, 6), [6, 8], [0, 0.5]),
        # sigmoids
        ("sigmf", (2, 4), [4, 5], [0.5, 1 / (1 + math.exp(-2))]),
        (
            "dsigmf",
            (5, 2, 5, 7),
            [4.5],
            [abs(1 / (1 + math.exp(-12.5)) - 1 / (1 + math.exp(12.5)))],
        ),
        ("psigmf", (2, 3, -5, 8), [3], [0.5 / (1 + math.exp(-25))]),
        # splines; a >= b makes a step at (a + b) / 2, as in MATLAB
        ("smf", (1, 8), [0, 1, 2.75, 4.5, 6.25, 8, 9], [0, 0, 0.125, 0.5, 0.875, 1, 1]),
        ("zmf", (1, 8), [0, 1, 2.75, 4.5, 6.25, 8, 9], [1, 1, 0.875, 0.5, 0.125, 0, 0]),
        ("smf", (6, 4), [4.9, 5, 5.1], [0, 1, 1]),
        ("zmf", (6, 4), [4.9, 5, 5.1], [1, 1, 0]),
        ("pimf", (1, 4, 5, 10), [0, 2.5, 4.5, 7.5, 11], [0, 0.5, 1, 0.5, 0]),
    ],
)
def test_mf_matches_matlab_formula(mf_type, params, x, expected):
    y = fz.evalmf(np.array(x, dtype=float), params, mf_type)
    assert_allclose(y, expected, rtol=0, atol=1e-15)
    public = getattr(fz, mf_type)
    assert_allclose(public(np.array(x, dtype=float), params), expected, rtol=0, atol=1e-15)


@st.composite
def mf_case(draw: st.DrawFn) -> tuple[str, tuple[float, ...], list[float]]:
    mf_type = draw(st.sampled_from(MF_TYPES))
    params = draw(PARAMS[mf_type])
    # points anywhere, plus the parameters themselves (the kinks) and neighbours
    special = [p + d for p in params for d in (0.0, -1e-9, 1e-9)]
    xs = draw(st.lists(st.one_of(POINT, st.sampled_from(special)), min_size=1, max_size=8))
    return mf_type, params, xs


@settings(max_examples=250, deadline=None)
@given(case=mf_case())
def test_every_membership_is_in_unit_interval_on_every_backend(case):
    mf_type, params, xs = case
    x = np.array(xs)
    y_np = fz.evalmf(x, params, mf_type)
    assert y_np.shape == x.shape
    assert np.all((y_np >= 0) & (y_np <= 1)), (mf_type, params, xs, y_np)
    y_float = np.array([fz.evalmf(v, params, mf_type) for v in xs])
    assert_allclose(y_float, y_np, rtol=0, atol=1e-12)
    s = ca.SX.sym("x")
    f = ca.Function("mf", [s], [fz.evalmf(s, params, mf_type)])
    y_ca = np.array([float(f(v)) for v in xs])
    assert_allclose(y_ca, y_np, rtol=0, atol=1e-12)


def test_membership_validation_names_what_is_wrong():
    with pytest.raises(ValueError, match="trimf needs 3 parameters, got 2"):
        MF("Z", "trimf", [0, 1])
    with pytest.raises(ValueError, match=r"a <= b <= c, got \[0.0 2.0 1.0\]"):
        MF("Z", "trimf", [0, 2, 1])
    with pytest.raises(ValueError, match=r"trapmf .* a <= b and c <= d"):
        MF("T", "trapmf", [1, 0, 2, 3])
    with pytest.raises(ValueError, match=r"gaussmf sigma .* must be non-zero"):
        MF("G", "gaussmf", [0, 1])
    with pytest.raises(ValueError, match="did you mean 'trimf'"):
        MF("Z", "trimff", [0, 1, 2])
    with pytest.raises(ValueError, match="must be finite, got nan"):
        MF("Z", "trimf", [0, float("nan"), 2])
    with pytest.raises(ValueError, match="must be a real number, got '1'"):
        MF("Z", "trimf", [0, "1", 2])
    mf = MF("Z", "trimf", [np.float64(-1), 0, 1])
    assert mf.params == (-1.0, 0.0, 1.0)
    assert all(type(p) is float for p in mf.params)
    with pytest.raises(ValueError, match="trimf needs 3 parameters, got 2"):
        fz.trimf(0.5, [0, 1])


# --- the paper's FIS ----------------------------------------------------------------


def test_paper_fis_reproduces_reference_csv():
    if not REF_CSV.exists():
        pytest.skip(f"reference data {REF_CSV} not found (shared/ is not beside the work tree)")
    data = np.loadtxt(REF_CSV, delimiter=",", skiprows=1)
    assert data.shape[1] == 3
    fis = fz.read_fis(Path(fz.__file__).parents[1] / "data" / "paper_flc.fis")
    assert_allclose(fz.evalfis(fis, data[:, :2]), data[:, 2], rtol=0, atol=1e-12)
    scalar = [fz.evalfis_scalar(fis, row) for row in data[:, :2]]
    assert_allclose(scalar, data[:, 2], rtol=0, atol=1e-12)
    sym = np.array(PAPER_F.map(len(data))(data[:, 0], data[:, 1])).ravel()
    assert_allclose(sym, data[:, 2], rtol=0, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(e=st.one_of(NEAR, POINT), de=st.one_of(NEAR, POINT))
def test_paper_fis_is_mean_of_saturated_inputs_where_a_rule_fires(e, de):
    u = fz.evalfis_scalar(PAPER, (e, de))
    if abs(e) < 2 and abs(de) < 2:  # some rule fires
        assert u == pytest.approx((sat(e) + sat(de)) / 2, abs=1e-12)
    else:  # nothing fires: the middle of the output range
        assert u == 0.0
    assert float(fz.evalfis(PAPER, [e, de])) == pytest.approx(u, abs=1e-12)
    assert float(PAPER_F(e, de)) == pytest.approx(u, abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(
    consts=st.lists(st.floats(-10, 10), min_size=9, max_size=9),
    weights=st.lists(st.floats(0, 1), min_size=9, max_size=9),
    e=NEAR,
    de=NEAR,
)
def test_wtaver_lies_within_the_fired_rules_outputs(consts, weights, e, de):
    out = Variable("u", (-10, 10), [MF(f"c{i}", "constant", [c]) for i, c in enumerate(consts)])
    rules = [
        Rule(r.antecedent, (i + 1,), w, 1)
        for i, (r, w) in enumerate(zip(PAPER.rules, weights, strict=True))
    ]
    fis = FIS("w", "sugeno", PAPER.inputs, [out], rules)
    tris = [(-2, -1, 0), (-1, 0, 1), (0, 1, 2)]
    strengths = [
        w * tri(e, *tris[r.antecedent[0] - 1]) * tri(de, *tris[r.antecedent[1] - 1])
        for r, w in zip(rules, weights, strict=True)
    ]
    fired = [c for c, s in zip(consts, strengths, strict=True) if s > 0]
    u = fz.evalfis_scalar(fis, (e, de))
    if fired:
        assert min(fired) - 1e-9 <= u <= max(fired) + 1e-9
        expected = sum(s * c for s, c in zip(strengths, consts, strict=True)) / sum(strengths)
        assert u == pytest.approx(expected, abs=1e-9)
    else:
        assert u == 0.0


# --- a hand-made system with every MF type, OR, NOT, don't care, weights, linear ----


def hand_fis(and_method: str, or_method: str, defuzz: str) -> FIS:
    x1 = Variable(
        "x1",
        (0, 10),
        [
            MF("tri", "trimf", [0, 5, 10]),
            MF("trap", "trapmf", [0, 2, 4, 6]),
            MF("gauss", "gaussmf", [2, 5]),
            MF("gauss2", "gauss2mf", [1, 3, 2, 4]),
        ],
    )
    x2 = Variable(
        "x2",
        (-5, 5),
        [
            MF("bell", "gbellmf", [2, 4, 1]),
            MF("sig", "sigmf", [2, 0]),
            MF("dsig", "dsigmf", [5, -2, 5, 2]),
            MF("psig", "psigmf", [2, -3, -2, 3]),
        ],
    )
    x3 = Variable(
        "x3",
        (0, 1),
        [
            MF("z", "zmf", [0.2, 0.6]),
            MF("s", "smf", [0.3, 0.9]),
            MF("pi", "pimf", [0, 0.5, 0.6, 1]),
        ],
    )
    y = Variable(
        "y",
        (-10, 10),
        [
            MF("two", "constant", [2]),
            MF("lin1", "linear", [1, -0.5, 2, 3]),
            MF("lin2", "linear", [0, 1, 0, -1]),
        ],
    )
    v = Variable("v", (0, 4), [MF("m1", "constant", [-1]), MF("p4", "constant", [4])])
    rules = [
        Rule((1, 1, 1), (1, 1), 1.0, 1),  # tri AND bell AND z
        Rule((2, 2, 0), (2, 0), 0.5, 2),  # trap OR sig (x3 don't care); says nothing on v
        Rule((-3, 0, 2), (3, 2), 0.8, 1),  # NOT gauss AND s
        Rule((4, -3, 3), (1, 0), 1.0, 2),  # gauss2 OR NOT dsig OR pi
        Rule((0, 4, 0), (2, 1), 0.3, 1),  # psig alone
    ]
    return FIS(
        "hand",
        "sugeno",
        [x1, x2, x3],
        [y, v],
        rules,
        and_method=and_method,
        or_method=or_method,
        defuzz_method=defuzz,
    )


def hand_expected(and_method: str, or_method: str, defuzz: str) -> tuple[float, float]:
    """The hand computation at x = (4.6, 0.5, 0.4), from MATLAB's formulas."""
    x1, x2, x3 = 4.6, 0.5, 0.4
    tri_ = x1 / 5  # (x - a)/(b - a)
    trap = (6 - x1) / 2  # on the falling side
    gauss = math.exp(-((x1 - 5) ** 2) / (2 * 2**2))
    gauss2 = math.exp(-((x1 - 4) ** 2) / (2 * 2**2))  # right half only: x1 >= c2, x1 > c1
    bell = 1 / (1 + abs((x2 - 1) / 2) ** 8)
    sig = 1 / (1 + math.exp(-2 * x2))
    dsig = abs(1 / (1 + math.exp(-5 * (x2 + 2))) - 1 / (1 + math.exp(-5 * (x2 - 2))))
    psig = 1 / (1 + math.exp(-2 * (x2 + 3))) * (1 / (1 + math.exp(2 * (x2 - 3))))
    z = 1 - 2 * ((x3 - 0.2) / 0.4) ** 2  # a < x <= (a + b)/2
    s = 2 * ((x3 - 0.3) / 0.6) ** 2
    pi = (1 - 2 * ((0.5 - x3) / 0.5) ** 2) * 1.0  # smf on its upper half, zmf at 1

    def and_(*v):
        return min(v) if and_method == "min" else math.prod(v)

    def or_(*v):
        if or_method == "max":
            return max(v)
        acc = v[0]
        for b in v[1:]:
            acc = acc + b - acc * b
        return acc

    w = [
        and_(tri_, bell, z),
        0.5 * or_(trap, sig),
        0.8 * and_(1 - gauss, s),
        or_(gauss2, 1 - dsig, pi),
        0.3 * psig,
    ]
    lin1 = 1 * x1 - 0.5 * x2 + 2 * x3 + 3
    lin2 = x2 - 1
    zy = [2, lin1, lin2, 2, lin1]
    zv = {0: -1, 2: 4, 4: -1}  # rules 2 and 4 have no consequent for v
    num_y = sum(wi * zi for wi, zi in zip(w, zy, strict=True))
    num_v = sum(w[i] * zv[i] for i in zv)
    if defuzz == "wtaver":
        return num_y / sum(w), num_v / sum(w[i] for i in zv)
    return num_y, num_v


@pytest.mark.parametrize("and_method", ["min", "prod"])
@pytest.mark.parametrize("or_method", ["max", "probor"])
@pytest.mark.parametrize("defuzz", ["wtaver", "wtsum"])
def test_hand_made_sugeno_matches_hand_computation(and_method, or_method, defuzz):
    fis = hand_fis(and_method, or_method, defuzz)
    expected = hand_expected(and_method, or_method, defuzz)
    point = (4.6, 0.5, 0.4)
    assert_allclose(fz.evalfis(fis, point), expected, rtol=1e-13, atol=1e-13)
    assert_allclose(fz.evalfis_scalar(fis, point), expected, rtol=1e-13, atol=1e-13)
    sym = fz.evalfis_casadi(fis, [ca.DM(v) for v in point])
    assert_allclose(np.array(sym).ravel(), expected, rtol=1e-13, atol=1e-13)


def test_sugeno_ignores_imp_and_agg_methods():
    point = np.array([[4.6, 0.5, 0.4], [1.0, -2.0, 0.9]])
    base = hand_fis("prod", "probor", "wtaver")
    other = FIS(
        base.name,
        base.type,
        base.inputs,
        base.outputs,
        base.rules,
        and_method="prod",
        or_method="probor",
        imp_method="min",
        agg_method="max",
    )
    assert_allclose(fz.evalfis(other, point), fz.evalfis(base, point), rtol=0, atol=0)


# --- Mamdani ---------------------------------------------------------------------------


def mamdani_fis(imp: str, agg: str, defuzz: str) -> FIS:
    x = Variable("x", (0, 1), [MF("lo", "trimf", [-1, 0, 1]), MF("hi", "trimf", [0, 1, 2])])
    y = Variable("y", (0, 10), [MF("a", "trimf", [0, 2, 10]), MF("b", "trapmf", [5, 8, 10, 10])])
    rules = [Rule((2,), (1,)), Rule((1,), (2,))]
    return FIS(
        "m", "mamdani", [x], [y], rules, imp_method=imp, agg_method=agg, defuzz_method=defuzz
    )


def mamdani_by_hand(x: float, imp: str, agg: str, defuzz: str) -> float:
    """Discrete MATLAB Mamdani inference on 101 points, written out."""
    w_hi, w_lo = x, 1 - x  # the two triangles on [0, 1]
    ys = [10 * k / 100 for k in range(101)]

    def a(y):
        return y / 2 if y <= 2 else (10 - y) / 8

    def b(y):
        return 0.0 if y <= 5 else min((y - 5) / 3, 1.0)

    def implied(w, mu):
        return min(w, mu) if imp == "min" else w * mu

    agg_set = []
    for y in ys:
        p, q = implied(w_hi, a(y)), implied(w_lo, b(y))
        agg_set.append({"max": max(p, q), "sum": p + q, "probor": p + q - p * q}[agg])
    total = sum(agg_set)
    if defuzz == "centroid":
        return sum(y * m for y, m in zip(ys, agg_set, strict=True)) / total
    if defuzz == "bisector":
        run = 0.0
        for y, m in zip(ys, agg_set, strict=True):
            run += m
            if run >= total / 2:
                return y
    top = max(agg_set)
    maxima = [y for y, m in zip(ys, agg_set, strict=True) if m >= top * (1 - 1e-12)]
    if defuzz == "mom":
        return sum(maxima) / len(maxima)
    if defuzz == "som":
        return min(maxima, key=abs)
    return max(maxima, key=abs)


@pytest.mark.parametrize("imp", ["min", "prod"])
@pytest.mark.parametrize("agg", ["max", "sum", "probor"])
@pytest.mark.parametrize("defuzz", ["centroid", "bisector", "mom", "som", "lom"])
def test_mamdani_matches_hand_computation(imp, agg, defuzz):
    fis = mamdani_fis(imp, agg, defuzz)
    xs = np.array([0.0, 0.15, 0.4, 0.5, 0.85, 1.0])
    expected = [mamdani_by_hand(x, imp, agg, defuzz) for x in xs]
    assert_allclose(fz.evalfis(fis, xs), expected, rtol=0, atol=1e-12)
    assert_allclose([fz.evalfis_scalar(fis, [x]) for x in xs], expected, rtol=0, atol=1e-12)
    f = fz.casadi_function(fis, symbolic="MX")
    assert_allclose(np.array(f.map(len(xs))(xs)).ravel(), expected, rtol=0, atol=1e-12)


def test_mamdani_centroid_of_a_clipped_triangle():
    # Only rule 1 ("x is hi" -> triangle a = [0 2 10]). At x = 0.4 the clipped set is a
    # trapezoid with corners 0, 0.8, 6.8, 10 and height 0.4; its continuous centroid from
    # the pieces (area, centroid):
    fis = mamdani_fis("min", "max", "centroid")
    fis1 = FIS("m", "mamdani", fis.inputs, fis.outputs, fis.rules[:1])
    pieces = [(0.5 * 0.8 * 0.4, 0.8 * 2 / 3), (6.0 * 0.4, 3.8), (0.5 * 3.2 * 0.4, 6.8 + 3.2 / 3)]
    exact = sum(a * c for a, c in pieces) / sum(a for a, _ in pieces)
    assert exact == pytest.approx(4.45)
    # With every kink on the 101-point grid and the set zero at both ends, the sampled
    # centroid is exact: the trapezoid-rule errors of the pieces telescope to 0.
    assert float(fz.evalfis(fis1, 0.4)) == pytest.approx(exact, abs=1e-12)
    assert float(fz.evalfis(fis1, 1.0)) == pytest.approx((0 + 2 + 10) / 3, abs=1e-12)
    # Clipped at 0.37 the kinks (0.74, 7.04) fall between samples: O(h^2) error
    pieces = [
        (0.5 * 0.74 * 0.37, 0.74 * 2 / 3),
        (6.3 * 0.37, 0.74 + 6.3 / 2),
        (0.5 * 2.96 * 0.37, 7.04 + 2.96 / 3),
    ]
    exact = sum(a * c for a, c in pieces) / sum(a for a, _ in pieces)
    coarse = abs(float(fz.evalfis(fis1, 0.37)) - exact)
    fine = abs(float(fz.evalfis(fis1, 0.37, num_points=1001)) - exact)
    assert 0 < coarse < 1e-2
    assert fine < coarse / 50


def test_defuzz_matches_matlab_documentation_examples():
    x = np.linspace(-10, 10, 201)
    assert fz.defuzz(x, fz.trapmf(x, [-10, -8, -4, 7]), "centroid") == pytest.approx(
        -3.2857, abs=1e-4
    )
    mf = np.maximum(
        0.5 * fz.trapmf(x, [-5, -3, 2, 4]),
        np.maximum(0.9 * fz.trapmf(x, [-10, -8, -2, 2]), 0.1 * fz.trapmf(x, [2, 3, 8, 9])),
    )
    assert fz.defuzz(x, mf, "mom") == pytest.approx(-5)
    assert fz.defuzz(x, mf, "som") == pytest.approx(-2)  # smallest |x| of the maxima
    assert fz.defuzz(x, mf, "lom") == pytest.approx(-8)  # largest |x|
    with pytest.raises(ValueError, match="total area is zero"):
        fz.defuzz(x, np.zeros_like(x), "centroid")
    with pytest.raises(ValueError, match="method must be one of"):
        fz.defuzz(x, mf, "wtaver")


# --- MATLAB semantics: no clipping, no rule fired, NOT, don't care ---------------------


def no_rule_fis(fis_type: str, defuzz: str) -> FIS:
    x = Variable("x", (0, 1), [MF("mid", "trimf", [0.25, 0.5, 0.75])])
    if fis_type == "sugeno":
        y = Variable("y", (0, 4), [MF("c", "constant", [3])])
    else:
        y = Variable("y", (0, 4), [MF("c", "trimf", [2, 3, 4])])
    return FIS("n", fis_type, [x], [y], [Rule((1,), (1,))], defuzz_method=defuzz)


@pytest.mark.parametrize(
    ("fis_type", "defuzz"),
    [("sugeno", "wtaver"), ("sugeno", "wtsum"), ("mamdani", "centroid"), ("mamdani", "lom")],
)
def test_no_rule_fired_gives_middle_of_range_and_warns_only_on_request(fis_type, defuzz):
    fis = no_rule_fis(fis_type, defuzz)
    x = np.array([0.0, 0.5, 0.9, 7.0])  # out of the range too: inputs are not clipped
    y = fz.evalfis(fis, x)  # no warning by default (pytest turns warnings into errors)
    assert y[0] == y[2] == y[3] == 2.0
    assert y[1] == pytest.approx(3.0)
    with pytest.warns(fz.NoRuleFiredWarning, match=r"output 'y' at 3 of 4 point\(s\).* 2\.0"):
        fz.evalfis(fis, x, warn_no_rule=True)
    with pytest.warns(fz.NoRuleFiredWarning, match="at 1 of 1 point"):
        assert fz.evalfis_scalar(fis, [0.0], warn_no_rule=True) == 2.0


def test_inputs_are_not_clipped_and_linear_outputs_use_raw_inputs():
    x = Variable("x", (0, 1), [MF("all", "trapmf", [-100, -100, 100, 100])])
    y = Variable("y", (-1, 1), [MF("lin", "linear", [2, 1])])
    fis = FIS("lin", "sugeno", [x], [y], [Rule((1,), (1,))])
    assert_allclose(fz.evalfis(fis, [-3.0, 0.5, 5.0]), [-5.0, 2.0, 11.0])


def test_not_and_dont_care():
    x = Variable("x", (0, 1), [MF("lo", "trimf", [-1, 0, 1]), MF("hi", "trimf", [0, 1, 2])])
    y = Variable("y", (0, 1), [MF("a", "constant", [0]), MF("b", "constant", [1])])
    # NOT lo -> b ; don't care everywhere with AND -> a always fires with weight 0.5
    fis = FIS(
        "nd",
        "sugeno",
        [x, Variable("x2", x.range, x.mfs)],
        [y],
        [Rule((-1, 0), (2,)), Rule((0, 0), (1,), 0.5)],
    )
    for v in (0.0, 0.3, 1.0):
        w_not = 1 - tri(v, -1, 0, 1)
        expected = (w_not * 1 + 0.5 * 0) / (w_not + 0.5)
        assert fz.evalfis_scalar(fis, (v, 123.0)) == pytest.approx(expected, abs=1e-15)
    # all "don't care" with OR never fires
    fis_or = FIS("nd", "sugeno", fis.inputs, [y], [Rule((0, 0), (2,), 1, 2)])
    assert fz.evalfis_scalar(fis_or, (0.5, 0.5)) == 0.5


# --- backends agree on random systems ----------------------------------------------------


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fis=systems(), data=st.data())
def test_numpy_scalar_and_casadi_agree_on_random_systems(fis, data):
    assume(fis.rules)
    n = len(fis.inputs)
    pts = np.array(
        data.draw(
            st.lists(
                st.lists(st.floats(-150, 150), min_size=n, max_size=n), min_size=1, max_size=5
            )
        )
    )
    y_np = fz.evalfis(fis, pts, squeeze=False)
    y_scalar = np.array([np.atleast_1d(fz.evalfis_scalar(fis, p)) for p in pts])
    f = fz.casadi_function(fis)
    y_ca = np.array([[float(v) for v in f.call([float(q) for q in p])] for p in pts])
    scale = 1 + np.abs(y_np)
    tol = 1e-9
    assert np.all(np.abs(y_scalar - y_np) <= tol * scale), (y_scalar, y_np)
    if fis.type == "mamdani" and fis.defuzz_method in ("bisector", "som", "lom", "mom"):
        # these depend on which samples tie; backends may round a knife-edge tie apart
        close = np.abs(y_ca - y_np) <= tol * scale
        step = np.array([(v.range[1] - v.range[0]) for v in fis.outputs]) / 100
        assert np.all(close | (np.abs(y_ca - y_np) <= 1.01 * step)), (y_ca, y_np)
    else:
        assert np.all(np.abs(y_ca - y_np) <= tol * scale), (y_ca, y_np)


# --- shapes, types and argument checks ---------------------------------------------------


def test_evalfis_shapes():
    pts = np.array([[0.5, 0.0], [1.0, 1.0], [3.0, 0.0]])
    assert fz.evalfis(PAPER, pts).shape == (3,)
    assert fz.evalfis(PAPER, pts, squeeze=False).shape == (3, 1)
    one = fz.evalfis(PAPER, [0.5, 0.5])
    assert isinstance(one, np.float64)
    assert one == 0.5
    assert fz.evalfis(PAPER, [0.5, 0.5], squeeze=False).shape == (1, 1)
    two_out = hand_fis("min", "max", "wtaver")
    assert fz.evalfis(two_out, np.zeros((4, 3)) + 0.5).shape == (4, 2)
    assert fz.evalfis(two_out, [4.6, 0.5, 0.4]).shape == (2,)
    assert isinstance(fz.evalfis_scalar(two_out, [4.6, 0.5, 0.4]), tuple)
    assert isinstance(fz.evalfis_scalar(PAPER, [0.1, 0.2]), float)
    single = no_rule_fis("sugeno", "wtaver")
    assert fz.evalfis(single, [0.5, 0.4, 0.0]).shape == (3,)  # 1-D = points for one input
    assert isinstance(fz.evalfis(single, 0.5), np.float64)
    assert fz.evalfis(PAPER, np.empty((0, 2))).shape == (0,)
    expr = fz.evalfis_casadi(two_out, ca.SX.sym("x", 3))
    assert expr.shape == (2, 1)
    assert isinstance(fz.evalfis_casadi(PAPER, [ca.MX.sym("a"), ca.MX.sym("b")]), ca.MX)


def test_evalfis_rejects_bad_arguments():
    with pytest.raises(ValueError, match=r"shape \(N, 2\).*got shape \(3,\)"):
        fz.evalfis(PAPER, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="NaN at point 1, input 0"):
        fz.evalfis(PAPER, [[0, 0], [np.nan, 0]])
    with pytest.raises(ValueError, match="num_points must be an integer >= 2, got 1"):
        fz.evalfis(PAPER, [0, 0], num_points=1)
    with pytest.raises(TypeError, match="unexpected keyword"):
        fz.evalfis(PAPER, [0, 0], n_points=11)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="inputs must have 2 values"):
        fz.evalfis_scalar(PAPER, [0.0])
    with pytest.raises(ValueError, match=r"mix casadi\.SX and casadi\.MX"):
        fz.evalfis_casadi(PAPER, [ca.SX.sym("a"), ca.MX.sym("b")])
    with pytest.raises(ValueError, match="symbolic must be 'SX' or 'MX'"):
        fz.casadi_function(PAPER, symbolic="DM")


def test_casadi_function_is_named_after_the_variables_and_differentiable():
    f = fz.casadi_function(PAPER)
    assert f.name() == "paper_flc"
    assert f.name_in() == ["e", "de"]
    assert f.name_out() == ["u"]
    jac = f.jacobian()
    # du/de = 1/2 inside the square, where u = (e + de) / 2
    assert float(jac(0.3, -0.2, 0)[0]) == pytest.approx(0.5)
    batch = f.map(4)
    assert_allclose(np.array(batch([0.1, 0.2, 0.3, 5], [0.0] * 4)).ravel(), [0.05, 0.1, 0.15, 0])
    assert fz.casadi_function(PAPER, name="flc").name() == "flc"
    names = [("", "fis"), ("null", "fis_null"), ("3 dof", "fis_3_dof"), ("a__b c", "a_b_c")]
    for fis_name, fn_name in names:
        renamed = FIS(fis_name, PAPER.type, PAPER.inputs, PAPER.outputs, PAPER.rules)
        assert fz.casadi_function(renamed).name() == fn_name


def test_fis_validation_names_field_and_value():
    e = PAPER.inputs[0]
    u = PAPER.outputs[0]
    with pytest.raises(ValueError, match="rule 1 refers to MF 5 of input 'e', which has 3"):
        FIS("x", "sugeno", [e], [u], [Rule((5,), (1,))])
    with pytest.raises(ValueError, match="rule 2 has 2 antecedent indices, expected 1"):
        FIS("x", "sugeno", [e], [u], [Rule((1,), (1,)), Rule((1, 1), (1,))])
    with pytest.raises(ValueError, match="Sugeno output MFs cannot be negated"):
        FIS("x", "sugeno", [e], [u], [Rule((1,), (-1,))])
    with pytest.raises(ValueError, match="defuzz_method of a sugeno FIS must be one of"):
        FIS("x", "sugeno", [e], [u], [], defuzz_method="centroid")
    with pytest.raises(ValueError, match="sugeno outputs need one of constant, linear"):
        FIS("x", "sugeno", [e], [Variable("v", (0, 1), e.mfs)], [])
    with pytest.raises(ValueError, match="linear MF 'l' of output 'v' needs 2 parameters"):
        FIS("x", "sugeno", [e], [Variable("v", (0, 1), [MF("l", "linear", [1, 2, 3])])], [])
    with pytest.raises(ValueError, match="'e' appears twice"):
        FIS("x", "mamdani", [e, e], [Variable("y", (0, 1), e.mfs)], [])
    with pytest.raises(ValueError, match="rule weight must be in"):
        Rule((1,), (1,), 1.5)
    with pytest.raises(ValueError, match=r"connection must be 1 \(AND\) or 2 \(OR\), got 3"):
        Rule((1,), (1,), 1, 3)
    with pytest.raises(ValueError, match="hedges are not supported"):
        Rule((1.2,), (1,))
    with pytest.raises(ValueError, match="low < high, got"):
        Variable("v", (1, 1), [])
    rule = Rule([1.0, 2], [3])
    assert rule.antecedent == (1, 2)
    assert isinstance(rule.antecedent, tuple)
    assert all(type(i) is int for i in rule.antecedent)
    assert isinstance(PAPER.inputs, tuple)
    assert isinstance(PAPER.inputs[0].mfs, tuple)
    with pytest.raises(AttributeError):
        PAPER.name = "changed"  # type: ignore[misc]


def test_fis_is_hashable_and_pickles_without_its_cache():
    import pickle

    fz.evalfis_scalar(PAPER, (0.1, 0.1))  # builds and memoises the plan
    clone = pickle.loads(pickle.dumps(PAPER))
    assert clone == PAPER
    assert hash(clone) == hash(fz.paper_fis())
    assert fz.evalfis_scalar(clone, (0.5, -0.25)) == 0.125


def test_plan_cache_leaves_the_fis_untouched_and_dies_with_it():
    import gc
    import weakref
    from dataclasses import fields

    from controlarm.fuzzy import _engine

    fis = fz.paper_fis()
    assert fis is not PAPER
    assert fis == PAPER
    fz.evalfis_scalar(fis, (0.1, 0.1))
    plan = _engine._plan_of(fis)
    # the plan is cached (the same object on every call), not rebuilt
    assert _engine._plan_of(fis) is plan
    fz.evalfis(fis, [0.2, 0.3])
    fz.evalfis_casadi(fis, [0.2, 0.3])
    assert _engine._plan_of(fis) is plan
    # nothing was written onto the frozen FIS
    assert set(vars(fis)) == {f.name for f in fields(FIS)}
    # an equal FIS built separately has its own, equal plan
    assert _engine._plan_of(PAPER) is not plan
    assert _engine._plan_of(PAPER) == plan
    # the cache does not keep a dropped FIS (or its entry) alive
    ref = weakref.ref(fis)
    key = id(fis)
    assert key in _engine._PLANS
    del fis, plan
    gc.collect()
    assert ref() is None
    assert key not in _engine._PLANS
    with pytest.raises(TypeError, match=r"expected a controlarm\.fuzzy\.FIS, got dict"):
        fz.evalfis({}, [0.0, 0.0])


def test_scalar_path_is_fast():
    import timeit

    point = (0.3, -0.2)
    fz.evalfis_scalar(PAPER, point)
    per_call = min(timeit.repeat(lambda: fz.evalfis_scalar(PAPER, point), number=500, repeat=5))
    per_call /= 500
    # the target is 20 us; allow slow CI machines a factor of 5
    assert per_call < 100e-6, f"evalfis_scalar took {per_call * 1e6:.1f} us per call"


def test_plot_surface_returns_a_figure_without_showing():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = fz.plot_surface(PAPER, grid_points=9)
    try:
        ax = fig.axes[0]
        assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("e", "de", "u")
    finally:
        plt.close(fig)
    fig = fz.plot_surface(no_rule_fis("sugeno", "wtaver"), grid_points=5)
    plt.close(fig)
    fig = fz.plot_surface(
        hand_fis("min", "max", "wtaver"),
        inputs=("x3", "x1"),
        output="v",
        fixed={"x2": 0.5},
        grid_points=5,
    )
    plt.close(fig)
    with pytest.raises(ValueError, match="unknown input 'q'"):
        fz.plot_surface(PAPER, inputs=("e", "q"))


def test_casadi_function_takes_input_names_that_look_like_shapes():
    """CasADi parses a symbol name starting with "[r c]" as a shape (found by hypothesis)."""
    x = Variable("[0 0]e", (-1.0, 1.0), [MembershipFunction("z", "trimf", (-1.0, 0.0, 1.0))])
    y = Variable("u", (-1.0, 1.0), [MembershipFunction("c", "constant", (0.5,))])
    fis = FIS("shape", "sugeno", [x], [y], [Rule((0,), (0,), 1.0, 1)])
    f = fz.casadi_function(fis)
    assert f.name_in() == ["[0 0]e"]
    assert float(f(0.2)) == pytest.approx(fz.evalfis_scalar(fis, (0.2,)))
