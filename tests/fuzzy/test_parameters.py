"""A FIS's numbers as a named vector: names, bounds, rows, ties, symmetry, the inverse,
the CasADi function of the parameters (against evalfis and finite differences) and
the .fis round trip of a modified FIS."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import controlarm.fuzzy as fz
from controlarm.fuzzy import FIS, MembershipFunction, Rule, Variable
from tests.fuzzy.test_strategies import systems

MF = MembershipFunction
PAPER = fz.paper_fis()
RNG_SEED = 20261218


def gauss_fis() -> FIS:
    """Two inputs with three Gaussians each, nine rules with their own constants."""
    cs = [[-0.8, 0.05, 0.75], [-0.7, -0.1, 0.8]]
    ss = [[0.45, 0.35, 0.5], [0.4, 0.5, 0.38]]
    ins = [
        Variable(
            f"x{j + 1}", (-1, 1), [MF(f"m{k}", "gaussmf", [ss[j][k], cs[j][k]]) for k in range(3)]
        )
        for j in range(2)
    ]
    z = [-0.829, -0.526, 0.603, 0.164, -0.812, -0.134, -0.042, -0.681, 0.469]
    out = Variable("y", (-1, 1), [MF(f"z{i}", "constant", [z[i]]) for i in range(9)])
    rules = [Rule([i + 1, j + 1], [3 * i + j + 1]) for i in range(3) for j in range(3)]
    return FIS("gauss", "sugeno", ins, [out], rules)


def shoulder_fis() -> FIS:
    """One input with shoulders (a == b, b == c) and a trapezoid; linear outputs."""
    x = Variable(
        "x",
        (0, 10),
        [
            MF("lo", "trimf", [0, 0, 5]),
            MF("mid", "trapmf", [2, 4, 6, 8]),
            MF("hi", "trimf", [5, 10, 10]),
        ],
    )
    y = Variable("y", (0, 1), [MF(f"o{k}", "linear", [0.01 * k, 0.1 * k]) for k in range(3)])
    return FIS("sh", "sugeno", [x], [y], [Rule([k + 1], [k + 1]) for k in range(3)])


def hexes(fis: FIS) -> list[list[str]]:
    return [[v.hex() for v in mf.params] for var in fis.inputs + fis.outputs for mf in var.mfs]


GRID = np.array([[a, b] for a in np.linspace(-1.2, 1.2, 25) for b in np.linspace(-1.2, 1.2, 25)])


# --- the description -------------------------------------------------------


def test_paper_fis_names_values_bounds_and_rows():
    spec = fz.fis_parameters(PAPER)
    assert len(spec) == 2 * 9 + 5
    assert spec.names[0] == "input1.mf1.params[0]"
    assert spec.names[8] == "input1.mf3.params[2]"
    assert spec.names[-1] == "output1.mf5.params[0]"
    assert spec.values.tolist() == [-2, -1, 0, -1, 0, 1, 0, 1, 2] * 2 + [-1, -0.5, 0, 0.5, 1]
    assert spec.index("input2.mf2.params[1]") == 13
    assert (spec.lower <= spec.values).all()
    assert (spec.values <= spec.upper).all()
    assert spec.violation(spec.values) == 0
    assert spec.A.shape == (len(spec.constraint_names), len(spec))
    # per input: 6 own-order rows, 2 peak rows, 2 ends, 2 overlaps
    assert spec.A.shape[0] == 2 * 12
    assert "input1: mf1 and mf2 overlap" in spec.constraint_names
    assert spec.values.flags.writeable is False


def test_rows_mean_what_their_names_say():
    spec = fz.fis_parameters(PAPER)
    i = spec.names.index
    cases = {
        "input1.mf2.params[0] <= input1.mf2.params[1]": ("input1.mf2.params[0]", 0.5),
        "input1: peak of mf2 <= peak of mf3": ("input1.mf2.params[1]", 1.2),
        "input1: mf1 reaches the range's low end": ("input1.mf1.params[0]", -0.9),
        "input1: mf1 and mf2 overlap": ("input1.mf1.params[2]", -1.0),
    }
    for row_name, (param, value) in cases.items():
        p = spec.values.copy()
        p[i(param)] = value
        violated = spec.A @ p - spec.b > 0
        assert row_name in {n for n, v in zip(spec.constraint_names, violated, strict=True) if v}
        assert spec.violation(p) > 0


def test_feasible_vectors_keep_mfs_ordered_and_the_ranges_covered():
    spec = fz.fis_parameters(PAPER)
    rng = np.random.default_rng(RNG_SEED)
    xs = np.linspace(-1, 1, 2001)
    feasible = 0
    for _ in range(300):
        p = spec.values + rng.normal(0, 0.3, len(spec))
        if spec.violation(p) > 0:
            continue
        feasible += 1
        fis = fz.with_parameters(PAPER, p, spec=spec)
        for var in fis.inputs:
            mus = np.array([fz.evalmf(xs, mf.params, mf.type) for mf in var.mfs])
            assert mus.max(axis=0).min() > 0  # every point of the range is covered
            peaks = [mf.params[1] for mf in var.mfs]
            assert peaks == sorted(peaks)
            for mf in var.mfs:
                a, b, c = mf.params
                assert a < b < c  # strict: the gaps of min_gap
    assert feasible >= 10  # the check above ran on enough vectors


def test_equal_parameters_are_one_entry_and_stay_equal():
    fis = shoulder_fis()
    spec = fz.fis_parameters(fis)
    # lo: a == b tied; hi: b == c tied; mid: four; three linear MFs of two parameters
    assert len(spec) == 2 + 4 + 2 + 6
    assert "input1.mf1.params[1]" not in spec.names
    assert "input1.mf3.params[2]" not in spec.names
    p = spec.values.copy()
    p[spec.index("input1.mf1.params[0]")] = -0.5
    p[spec.index("input1.mf3.params[1]")] = 9.5
    new = fz.with_parameters(fis, p, spec=spec)
    assert new.inputs[0].mfs[0].params == (-0.5, -0.5, 5.0)
    assert new.inputs[0].mfs[2].params == (5.0, 9.5, 9.5)


def test_selection_mf_and_rules():
    assert all(n.startswith("input") for n in fz.fis_parameters(PAPER, rules=False).names)
    assert all(n.startswith("output") for n in fz.fis_parameters(PAPER, mf=False).names)
    empty = fz.fis_parameters(PAPER, mf=False, rules=False)
    assert len(empty) == 0
    assert empty.A.shape == (0, 0)
    assert fz.with_parameters(PAPER, [], spec=empty) == PAPER
    assert empty.violation([]) == 0


ROUND_TRIPS = [
    (make, kwargs)
    for make in (fz.paper_fis, gauss_fis, shoulder_fis)
    for kwargs in ({}, {"mf": False}, {"rules": False}, {"symmetric": True})
    if make is fz.paper_fis or not kwargs.get("symmetric")  # the paper's is the symmetric one
]


@pytest.mark.parametrize(("make", "kwargs"), ROUND_TRIPS)
def test_own_values_give_the_fis_back_bit_for_bit(make, kwargs):
    fis = make()
    spec = fz.fis_parameters(fis, **kwargs)
    back = fz.with_parameters(fis, spec.values, spec=spec)
    assert back == fis
    assert hexes(back) == hexes(fis)


def test_with_parameters_changes_exactly_the_named_number():
    spec = fz.fis_parameters(PAPER)
    p = spec.values.copy()
    p[spec.index("input2.mf3.params[0]")] = 0.1 + 0.2  # not a short decimal
    p[spec.index("output1.mf4.params[0]")] = -0.0
    new = fz.with_parameters(PAPER, p, spec=spec)
    assert new.inputs[1].mfs[2].params[0] == 0.30000000000000004
    assert str(new.outputs[0].mfs[3].params[0]) == "-0.0"
    changed = [(a, b) for a, b in zip(hexes(PAPER), hexes(new), strict=True) if a != b]
    assert len(changed) == 2


# --- symmetry --------------------------------------------------------------


def test_symmetric_paper_fis_reduces_and_stays_antisymmetric():
    spec = fz.fis_parameters(PAPER, symmetric=True)
    assert len(spec) == 10  # per input N's three and Z's a; NB and N
    p = spec.values.copy()
    p[spec.index("input1.mf1.params[1]")] = -0.7
    p[spec.index("input1.mf2.params[0]")] = -0.8
    p[spec.index("input2.mf1.params[2]")] = 0.3
    p[spec.index("output1.mf1.params[0]")] = -1.3
    p[spec.index("output1.mf2.params[0]")] = -0.4
    assert spec.violation(p) == 0
    fis = fz.with_parameters(PAPER, p, spec=spec)
    assert fis.inputs[0].mfs[2].params == (0.0, 0.7, 2.0)  # P mirrors N exactly
    assert fis.inputs[0].mfs[1].params == (-0.8, 0.0, 0.8)  # Z its own mirror
    assert fis.inputs[1].mfs[2].params == (-0.3, 1.0, 2.0)
    assert [mf.params[0] for mf in fis.outputs[0].mfs] == [-1.3, -0.4, 0.0, 0.4, 1.3]
    assert_allclose(fz.evalfis(fis, -GRID), -fz.evalfis(fis, GRID), rtol=0, atol=1e-15)


def test_symmetric_linear_consequents_mirror_about_the_centres():
    x = Variable("x", (0, 2), [MF("lo", "trimf", [-2, 0, 2]), MF("hi", "trimf", [0, 2, 4])])
    y = Variable("y", (-1, 3), [MF("a", "linear", [0.5, -0.2]), MF("b", "linear", [0.5, 1.2])])
    fis = FIS("lin", "sugeno", [x], [y], [Rule([1], [1]), Rule([2], [2])])
    spec = fz.fis_parameters(fis, symmetric=True)
    # b mirrors a: slope kept, constant 2 m_out - c0 - 2 slope m_in = 2 + 0.2 - 1 = 1.2
    assert spec.names == (
        "input1.mf1.params[0]",
        "input1.mf1.params[1]",
        "input1.mf1.params[2]",
        "output1.mf1.params[0]",
        "output1.mf1.params[1]",
    )
    p = spec.values + np.array([0.1, 0.2, -0.1, 0.3, 0.05])
    new = fz.with_parameters(fis, p, spec=spec)
    xs = np.linspace(0, 2, 41)
    assert_allclose(fz.evalfis(new, 2 - xs), 2 - fz.evalfis(new, xs), atol=1e-12)


def test_an_asymmetric_fis_is_refused_with_symmetric_true():
    fis = gauss_fis()
    with pytest.raises(ValueError, match="symmetric=True needs a symmetric FIS: input1"):
        fz.fis_parameters(fis, symmetric=True)
    x = Variable("x", (-1, 1), [MF("n", "zmf", [-1, 0]), MF("p", "sigmf", [5, 0.5])])
    y = Variable("y", (-1, 1), [MF("a", "constant", [-1]), MF("b", "constant", [1])])
    two = FIS("t", "sugeno", [x], [y], [Rule([1], [1]), Rule([2], [2])])
    with pytest.raises(ValueError, match="mirror-image MFs; 'x' pairs 'n' \\(zmf\\)"):
        fz.fis_parameters(two, symmetric=True)


# Per type: a negative MF, its mirror image about 0 (by hand, from the formulas) and,
# where the type has one, a middle MF that is its own mirror image.
MIRRORED = {
    "trimf": ([-2, -1, 0.2], [-0.2, 1, 2], [-0.8, 0, 0.8]),
    "trapmf": ([-3, -2, -1, 0.1], [-0.1, 1, 2, 3], [-0.9, -0.2, 0.2, 0.9]),
    "pimf": ([-3, -2, -1, 0.1], [-0.1, 1, 2, 3], [-0.9, -0.2, 0.2, 0.9]),
    "gaussmf": ([0.4, -0.9], [0.4, 0.9], [0.3, 0]),
    "gauss2mf": ([0.3, -1, 0.5, -0.7], [0.5, 0.7, 0.3, 1], [0.2, -0.1, 0.2, 0.1]),
    "gbellmf": ([0.5, 2, -1], [0.5, 2, 1], [0.4, 3, 0]),
    "dsigmf": ([5, -1.2, 5, -0.4], [5, 0.4, 5, 1.2], [5, -0.3, 5, 0.3]),
    "psigmf": ([5, -1.2, -5, -0.4], [5, 0.4, -5, 1.2], [5, -0.3, -5, 0.3]),
    "sigmf": ([-5, -0.5], [5, 0.5], None),
    "zmf": ([-0.5, 0.3], [-0.3, 0.5], None),  # its mirror image is an smf
}


@pytest.mark.parametrize("centre", [0.0, 2.0])
@pytest.mark.parametrize("mf_type", sorted(MIRRORED))
def test_every_mf_type_mirrors_into_an_antisymmetric_surface(mf_type, centre):
    neg, pos, mid = MIRRORED[mf_type]
    shift = {"gaussmf": (1,), "gauss2mf": (1, 3), "gbellmf": (2,), "sigmf": (1,)}
    shift |= dict.fromkeys(("dsigmf", "psigmf"), (1, 3))
    locations = shift.get(mf_type, range(len(neg)))

    def moved(params: list[float]) -> list[float]:
        return [v + centre if i in locations else v for i, v in enumerate(params)]

    pos_type = "smf" if mf_type == "zmf" else mf_type
    mfs = [MF("N", mf_type, moved(neg))]
    mfs += [MF("Z", mf_type, moved(mid))] if mid else []
    mfs += [MF("P", pos_type, moved(pos))]
    n = len(mfs)
    x = Variable("x", (centre - 1, centre + 1), mfs)
    consts = [-1.0, 0.0, 1.0] if mid else [-1.0, 1.0]
    y = Variable("y", (-1, 3), [MF(f"z{k}", "constant", [1 + c]) for k, c in enumerate(consts)])
    fis = FIS("mirror", "sugeno", [x], [y], [Rule([k + 1], [k + 1]) for k in range(n)])
    spec = fz.fis_parameters(fis, symmetric=True, coverage=False)
    assert len(spec) < len(fz.fis_parameters(fis, coverage=False))
    assert fz.with_parameters(fis, spec.values, spec=spec) == fis
    rng = np.random.default_rng(RNG_SEED)
    xs = centre + rng.uniform(-1.5, 1.5, 200)
    checked = 0
    for _ in range(20):
        p = spec.values + rng.normal(0, 0.05, len(spec))
        if spec.violation(p) > 0:
            continue
        new = fz.with_parameters(fis, p, spec=spec)
        # u(2 m - x) = 2 m_out - u(x), with m_out = 1
        assert_allclose(fz.evalfis(new, 2 * centre - xs), 2 - fz.evalfis(new, xs), atol=1e-12)
        checked += 1
    assert checked >= 5


# --- clear errors ----------------------------------------------------------


def test_errors_name_what_is_wrong():
    spec = fz.fis_parameters(PAPER)
    with pytest.raises(ValueError, match="values must be 23 finite numbers"):
        fz.with_parameters(PAPER, spec.values[:-1], spec=spec)
    with pytest.raises(ValueError, match="values must be 23 finite numbers"):
        fz.with_parameters(PAPER, np.full(23, np.nan), spec=spec)
    with pytest.raises(ValueError, match="built for another FIS"):
        fz.with_parameters(gauss_fis(), spec.values, spec=spec)
    with pytest.raises(ValueError, match=r"did you mean 'input1\.mf2\.params\[1\]'"):
        spec.index("input1.mf2.param[1]")
    p = spec.values.copy()
    p[0] = 5.0
    with pytest.raises(ValueError, match="must satisfy a <= b <= c"):
        fz.with_parameters(PAPER, p, spec=spec)
    with pytest.raises(ValueError, match="mf must be True or False, got 1"):
        fz.fis_parameters(PAPER, mf=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="min_gap must be a number in \\(0, 1\\), got 0"):
        fz.fis_parameters(PAPER, min_gap=0)
    with pytest.raises(TypeError, match=r"fis must be a controlarm\.fuzzy\.FIS, got str"):
        fz.fis_parameters("paper")  # type: ignore[arg-type]


def test_unordered_or_uncovering_fis_is_refused():
    x = Variable("x", (0, 1), [MF("t", "trapmf", [0, 0.6, 0.4, 1])])  # MATLAB allows b > c
    y = Variable("y", (0, 1), [MF("c", "constant", [0.5])])
    with pytest.raises(ValueError, match="'t' of input 'x' is not ordered: trapmf needs params"):
        fz.fis_parameters(FIS("u", "sugeno", [x], [y], [Rule([1], [1])]))
    gap = Variable("x", (0, 1), [MF("a", "trimf", [-1, 0, 0.4]), MF("b", "trimf", [0.5, 1, 2])])
    fis = FIS("g", "sugeno", [gap], [y], [Rule([1], [1]), Rule([2], [1])])
    with pytest.raises(ValueError, match=r"gap between MFs 'a' and 'b'.*coverage=False"):
        fz.fis_parameters(fis)
    spec = fz.fis_parameters(fis, coverage=False)
    assert not any("overlap" in n for n in spec.constraint_names)


# --- the CasADi function of the parameters ---------------------------------


def test_fis_function_is_the_engine_at_any_feasible_vector():
    spec = fz.fis_parameters(PAPER)
    f = fz.fis_function(PAPER, spec=spec).map(len(GRID))
    assert_allclose(np.asarray(f(GRID.T, spec.values)).ravel(), fz.evalfis(PAPER, GRID), atol=0)
    rng = np.random.default_rng(RNG_SEED)
    tried = 0
    while tried < 5:
        p = spec.values + rng.normal(0, 0.2, len(spec))
        if spec.violation(p) > 0:
            continue
        tried += 1
        ref = fz.evalfis(fz.with_parameters(PAPER, p, spec=spec), GRID)
        assert_allclose(np.asarray(f(GRID.T, p)).ravel(), ref, rtol=0, atol=1e-12)


def _fd(fis: FIS, spec, p: np.ndarray, k: int, x: np.ndarray, h: float) -> np.ndarray:
    """Central difference of the numeric engine (evalfis) in entry k."""
    up, down = p.copy(), p.copy()
    up[k] += h
    down[k] -= h
    f_up = fz.evalfis(fz.with_parameters(fis, up, spec=spec), x)
    f_down = fz.evalfis(fz.with_parameters(fis, down, spec=spec), x)
    return (f_up - f_down) / (2 * h)


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (gauss_fis, "input1.mf2.params[0]"),  # a Gaussian's sigma
        (gauss_fis, "input2.mf3.params[1]"),  # a Gaussian's centre
        (fz.paper_fis, "input1.mf2.params[1]"),  # a triangle's peak
        (fz.paper_fis, "output1.mf4.params[0]"),  # a consequent
    ],
)
def test_derivative_in_an_mf_parameter_matches_finite_differences(make, name):
    fis = make()
    spec = fz.fis_parameters(fis)
    k = spec.index(name)
    x = np.array([[0.31, -0.43], [-0.62, 0.17], [0.05, 0.77], [-0.24, -0.58]])
    f = fz.fis_function(fis, spec=spec)
    p = ca.SX.sym("p", len(spec))
    xs = ca.SX.sym("x", 2)
    jac = ca.Function("j", [xs, p], [ca.jacobian(f(xs, p), p)])
    exact = np.array([float(jac(xi, spec.values)[0, k]) for xi in x])
    # h = 1e-6: truncation ~ h^2 f''' (1e-12), rounding ~ eps / h (1e-10); the points
    # sit away from the triangles' kinks, where evalfis is smooth in the parameter
    approx = _fd(fis, spec, spec.values.copy(), k, x, 1e-6)
    assert np.abs(exact).max() > 1e-2  # a derivative that could be wrong
    assert_allclose(exact, approx, rtol=1e-7, atol=1e-9)


def test_mamdani_function_of_its_input_mfs():
    e = Variable("e", (-1, 1), [MF("n", "trimf", [-2, -1, 1]), MF("p", "trimf", [-1, 1, 2])])
    u = Variable("u", (-1, 1), [MF("n", "trimf", [-2, -1, 1]), MF("p", "trimf", [-1, 1, 2])])
    fis = FIS("m", "mamdani", [e], [u], [Rule([1], [1]), Rule([2], [2])])
    spec = fz.fis_parameters(fis, rules=False)
    p = spec.values + np.array([0.1, 0.05, -0.1, 0.1, -0.05, 0.0])
    xs = np.linspace(-1, 1, 21)
    f = fz.fis_function(fis, spec=spec).map(21)
    ref = fz.evalfis(fz.with_parameters(fis, p, spec=spec), xs)
    assert_allclose(np.asarray(f(xs.reshape(1, -1), p)).ravel(), ref, atol=1e-12)
    with pytest.raises(ValueError, match="samples them numerically on the output grid"):
        fz.fis_function(fis, spec=fz.fis_parameters(fis))


# --- the .fis round trip of a modified FIS ---------------------------------


def test_modified_fis_round_trips_through_a_fis_file(tmp_path):
    spec = fz.fis_parameters(gauss_fis())
    rng = np.random.default_rng(RNG_SEED)
    p = spec.values * (1 + 0.01 * rng.standard_normal(len(spec)))  # full-precision floats
    p[spec.index("output1.mf1.params[0]")] = -0.0
    p[spec.index("output1.mf2.params[0]")] = 0.1 + 0.2
    p[spec.index("output1.mf3.params[0]")] = 5e-324  # the smallest subnormal
    assert spec.violation(p) == 0
    fis = fz.with_parameters(gauss_fis(), p, spec=spec)
    back = fz.read_fis(fz.write_fis(fis, tmp_path / "tuned.fis"))
    assert back == fis
    assert hexes(back) == hexes(fis)
    assert fz.fis_parameters(back).values.tobytes() == p.tobytes()  # bit-equal
    assert_allclose(fz.evalfis(back, GRID), fz.evalfis(fis, GRID), rtol=0, atol=1e-12)


def test_bell_exponent_derivative_is_finite_at_the_centre():
    # d(z^2b)/db = z^2b log(z^2) is 0 * -inf at the centre; fis_function gives its limit, 0
    x = Variable(
        "x", (-1, 1), [MF("n", "gbellmf", [0.5, 2, -0.5]), MF("p", "gbellmf", [0.5, 2, 0.5])]
    )
    y = Variable("y", (-1, 1), [MF("a", "constant", [-1]), MF("b", "constant", [1])])
    fis = FIS("bell", "sugeno", [x], [y], [Rule([1], [1]), Rule([2], [2])])
    spec = fz.fis_parameters(fis)
    f = fz.fis_function(fis, spec=spec)
    p, xs = ca.SX.sym("p", len(spec)), ca.SX.sym("x")
    jac = ca.Function("j", [xs, p], [ca.jacobian(f(xs, p), p)])
    k = spec.index("input1.mf1.params[1]")
    at_centre = np.array(jac(-0.5, spec.values)).ravel()
    assert np.isfinite(at_centre).all()
    assert at_centre[k] == 0
    assert float(f(-0.5, spec.values)) == fz.evalfis(fis, -0.5)
    near = _fd(fis, spec, spec.values.copy(), k, np.array([-0.3]), 1e-6)
    assert_allclose(float(jac(-0.3, spec.values)[0, k]), near[0], rtol=1e-7)


def ordered(fis: FIS) -> FIS:
    """``fis`` with each MF's parameters in their natural order (the strategies draw
    MATLAB-valid ones, e.g. a trapmf with b > c, which fis_parameters refuses)."""
    chains = {"trapmf": (0, 1, 2, 3), "pimf": (0, 1, 2, 3), "smf": (0, 1), "zmf": (0, 1)}
    chains |= dict.fromkeys(("gauss2mf", "dsigmf", "psigmf"), (1, 3))

    def fix(mf: MembershipFunction) -> MembershipFunction:
        p = list(mf.params)
        chain = chains.get(mf.type, ())
        for i, v in zip(chain, sorted(p[i] for i in chain), strict=True):
            p[i] = v
        return MembershipFunction(mf.name, mf.type, p)

    def fixed(variables: tuple[Variable, ...]) -> list[Variable]:
        return [Variable(v.name, v.range, [fix(mf) for mf in v.mfs]) for v in variables]

    methods = {m: getattr(fis, m) for m in ("and_method", "or_method", "imp_method")}
    methods |= {m: getattr(fis, m) for m in ("agg_method", "defuzz_method")}
    return FIS(fis.name, fis.type, fixed(fis.inputs), fixed(fis.outputs), fis.rules, **methods)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fis=systems(), data=st.data())
def test_random_systems_round_trip_and_are_their_own_function(fis, data):
    fis = ordered(fis)
    spec = fz.fis_parameters(fis, rules=fis.type == "sugeno", coverage=False)
    back = fz.with_parameters(fis, spec.values, spec=spec)
    assert hexes(back) == hexes(fis)
    assert spec.violation(spec.values) == 0
    assume(fis.rules)
    n = len(fis.inputs)
    pts = np.array(
        data.draw(
            st.lists(
                st.lists(st.floats(-150, 150), min_size=n, max_size=n), min_size=1, max_size=4
            )
        )
    )
    f = fz.fis_function(fis, spec=spec)
    y_ca = np.array([np.asarray(f(p, spec.values)).ravel() for p in pts])
    y_np = fz.evalfis(fis, pts, squeeze=False)
    close = np.abs(y_ca - y_np) <= 1e-9 * (1 + np.abs(y_np))  # as the engine's own backends
    if fis.type == "mamdani" and fis.defuzz_method in ("bisector", "som", "lom", "mom"):
        step = np.array([(v.range[1] - v.range[0]) for v in fis.outputs]) / 100
        close |= np.abs(y_ca - y_np) <= 1.01 * step  # a knife-edge tie of grid samples
    assert close.all(), (y_ca, y_np)
