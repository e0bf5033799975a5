"""Symmetric tuning of the fuzzy PD's FIS (``fis_symmetric=True``): every point of the tied
coding's box is an odd FIS (checked with the project's ``evalfis``), ordered, overlapping
and covering; the paper's FIS is its start; an FIS that is not odd about 0 is refused by
name; a small symmetric tuning stays odd and its .fis round-trips."""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.fuzzy import (
    FIS,
    Rule,
    Variable,
    evalfis,
    paper_fis,
    read_fis,
    with_parameters,
    write_fis,
)
from controlarm.fuzzy import MembershipFunction as MF
from controlarm.tune import TuningProblem, tune
from controlarm.tune._cli import _parser, _problems, _settings
from controlarm.tune._fis_coding import FISCoding
from controlarm.tune._fis_report import fis_lines
from controlarm.tune._fis_tuning import tuned_fis

from . import _small
from .test_tune_fis import _box_points  # random points of the coding's box

g = np.linspace(-1.0, 1.0, 21)
GRID = np.array(np.meshgrid(g, g)).reshape(2, -1).T  # includes 0 and the range's ends


def four_three() -> FIS:
    """An odd FIS by hand: 4 MFs on e (no middle one), 3 on de, 12 linear consequents,
    rule (i, j) concluding MF 3 i + j + 1 and its mirror (3 - i, 2 - j) MF 12 - (3 i + j)
    with the same coefficients and the opposite constant."""
    e = Variable(
        "e",
        (-1.0, 1.0),
        [
            MF("NB", "trimf", [-1.8, -1.0, -0.3]),
            MF("NS", "trimf", [-0.9, -0.35, 0.25]),
            MF("PS", "trimf", [-0.25, 0.35, 0.9]),
            MF("PB", "trimf", [0.3, 1.0, 1.8]),
        ],
    )
    de = Variable(
        "de",
        (-1.0, 1.0),
        [
            MF("N", "trimf", [-1.6, -0.8, 0.1]),
            MF("Z", "trimf", [-0.7, 0.0, 0.7]),
            MF("P", "trimf", [-0.1, 0.8, 1.6]),
        ],
    )
    rng = np.random.default_rng(5)
    lower = [[*rng.uniform(0.2, 1.0, 2), rng.uniform(-0.5, 0.5)] for _ in range(6)]
    params = lower + [[p, q, -c] for p, q, c in reversed(lower)]
    u = Variable("u", (-2.0, 2.0), [MF(f"c{k + 1}", "linear", v) for k, v in enumerate(params)])
    rules = tuple(Rule([i + 1, j + 1], [3 * i + j + 1]) for i in range(4) for j in range(3))
    return FIS("four_three", "sugeno", (e, de), (u,), rules)


def _assert_mirrored(fis: FIS) -> None:
    """By peak, MF k [a, b, c] and MF n-1-k [-c, -b, -a], bit for bit; rule (i, j) and its
    mirror rule's consequents: coefficients equal, constants opposite."""
    for var in fis.inputs:
        mfs = sorted(var.mfs, key=lambda mf: mf.params[1])
        for m0, m1 in zip(mfs, reversed(mfs), strict=True):
            assert m1.params == tuple(-v for v in reversed(m0.params))
    sizes = [len(v.mfs) for v in fis.inputs]
    by_ante = {r.antecedent: r.consequent[0] for r in fis.rules}
    out = fis.outputs[0].mfs
    for ante, c in by_ante.items():
        c2 = by_ante[tuple(n + 1 - a for a, n in zip(ante, sizes, strict=True))]
        p, p2 = out[c - 1].params, out[c2 - 1].params
        assert p2[:-1] == p[:-1]
        assert p2[-1] == -p[-1]


@pytest.mark.parametrize("make", [paper_fis, four_three])
def test_the_decoded_fis_of_any_point_is_odd_ordered_and_covering(make):
    fis = make()
    coding = FISCoding.for_fis(fis, symmetric=True)
    spec = coding.spec  # the whole description: 23 and 57 numbers
    # by hand: per input, h = n // 2 peak shares, 1 outer foot, 2 feet per pair of the
    # lower half up to the middle MF (odd n) or 1 foot for the central pair (even n); the
    # consequents of the lower half (the paper's Z at 0 is its own mirror, fixed)
    assert (coding.size, len(spec)) == ((4 + 4 + 2, 23) if make is paper_fis else (6 + 4 + 18, 57))
    for m, z in enumerate(_box_points(coding, 60, seed=2)):
        p = coding.values(z)
        assert np.max(spec.A @ p - spec.b) < 0  # a < b < c with gaps, peaks ordered, ...
        if np.all((coding.lower <= z) & (z <= coding.upper)):
            assert spec.violation(p) == 0.0  # ... and the bounds, inside the box
        new = with_parameters(fis, p, spec=spec)
        _assert_mirrored(new)
        assert_allclose(evalfis(new, -GRID), -evalfis(new, GRID), rtol=0, atol=1e-12)
        if m % 5:
            continue
        for var in new.inputs:  # by hand: covered, peaks sorted, neighbours overlap
            x = np.linspace(*var.range, 41)
            mu = np.array([controlarm.fuzzy.evalmf(x, mf.params, mf.type) for mf in var.mfs])
            assert mu.max(axis=0).min() > 0
            abc = np.array(sorted((mf.params for mf in var.mfs), key=lambda v: v[1]))
            assert np.all(np.diff(abc[:, 1]) > 0)
            assert np.all(abc[:-1, 2] > abc[1:, 0])


def test_the_start_is_the_fis_itself_and_encode_inverts_values():
    fis = paper_fis()
    coding = FISCoding.for_fis(fis, symmetric=True)
    assert np.array_equal(coding.encode(coding.spec.values), coding.start)
    assert np.array_equal(coding.values(coding.start), coding.spec.values)
    assert with_parameters(fis, coding.values(coding.start), spec=coding.spec) == fis
    other = FISCoding.for_fis(four_three(), symmetric=True)
    assert_allclose(other.values(other.start), other.spec.values, rtol=0, atol=1e-15)
    rng = np.random.default_rng(4)
    for c in (coding, other):  # interior points: the map z -> FIS is one to one
        for _ in range(3):
            z = c.lower + (c.upper - c.lower) * rng.uniform(0.1, 0.9, c.size)
            assert_allclose(c.encode(c.values(z)), z, rtol=0, atol=1e-9)


@pytest.mark.parametrize(("mf", "rules", "size"), [(True, False, 8), (False, True, 2)])
def test_either_part_alone_is_tied_too(mf, rules, size):
    fis = paper_fis()
    coding = FISCoding.for_fis(fis, mf=mf, rules=rules, symmetric=True)
    assert coding.size == size  # by hand: 4 per input; NB and N (P, PB their mirrors)
    z = coding.lower + (coding.upper - coding.lower) * np.random.default_rng(1).uniform(size=size)
    new = with_parameters(fis, coding.values(z), spec=coding.spec)
    assert new != fis
    _assert_mirrored(new)
    assert_allclose(evalfis(new, -GRID), -evalfis(new, GRID), rtol=0, atol=1e-12)


def _input(fis: FIS, j: int, **changes) -> FIS:
    ins = list(fis.inputs)
    ins[j] = dataclasses.replace(ins[j], **changes)
    return dataclasses.replace(fis, inputs=tuple(ins))


def test_a_fis_that_is_not_odd_about_zero_is_refused_by_name():
    fis = paper_fis()
    with pytest.raises(ValueError, match=r"range symmetric about 0.*input 'de' has range"):
        FISCoding.for_fis(_input(fis, 1, range=(-1.0, 2.0)), symmetric=True)
    u = dataclasses.replace(fis.outputs[0], range=(-1.0, 3.0))
    with pytest.raises(ValueError, match="output 'u' has range"):
        FISCoding.for_fis(dataclasses.replace(fis, outputs=(u,)), symmetric=True)
    mfs = (fis.inputs[0].mfs[0], MF("Z", "trimf", [-1.0, 0.1, 1.0]), fis.inputs[0].mfs[2])
    with pytest.raises(ValueError, match=r"needs input 'e''s MFs mirrored about 0.*'Z'"):
        FISCoding.for_fis(_input(fis, 0, mfs=mfs), symmetric=True)
    outs = list(fis.outputs[0].mfs)
    outs[3] = MF("P", "constant", [0.4])  # N is -0.5: not odd
    u = dataclasses.replace(fis.outputs[0], mfs=tuple(outs))
    with pytest.raises(ValueError, match="not odd about 0"):
        FISCoding.for_fis(dataclasses.replace(fis, outputs=(u,)), symmetric=True)
    with pytest.raises(ValueError, match="symmetric must be True or False, got 'yes'"):
        FISCoding.for_fis(fis, symmetric="yes")
    with pytest.raises(ValueError, match="fis_symmetric must be True or False, True only"):
        TuningProblem(controller="fuzzy_pd", fis_symmetric=True)  # no 'mf'/'rules' tuned
    with pytest.raises(ValueError, match="fis_symmetric must be True or False"):
        TuningProblem(controller="fuzzy_pd", tunable=("kp", "mf"), fis_symmetric=1)


def test_toml_and_the_command_line_ask_for_it(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('controller = "fuzzy_pd"\ntunable = ["kp", "kd", "ku", "mf"]\n')
    assert not TuningProblem.from_toml(path).fis_symmetric
    path.write_text(path.read_text() + "fis_symmetric = true\n")
    problem = TuningProblem.from_toml(path)
    assert problem.fis_symmetric
    assert problem.coding().size == 3 * 3 + 8
    argv = ["--controller", "fuzzy_pd", "--tune-fis", "--set", "fis_symmetric=true"]
    args = _parser().parse_args(argv)
    (cli,) = _problems(args, _settings(args))
    assert cli.fis_symmetric
    assert cli.fis_parts == ("mf", "rules")
    assert cli.coding().size == 3 * 3 + 10


def test_a_small_symmetric_tuning_stays_odd_and_its_fis_round_trips(tmp_path):
    # in CasADi's virtual machine: three iterations per stage (the scaling gains, then the
    # FIS) of a one-link loop, where compiling its NLP from an empty code cache took 23 s
    solver = replace(_small.FAST, max_iter=3, samples=4, settling_iterations=0, codegen=False)
    problem = replace(
        _small.small("fuzzy_pd", solver=solver),
        tunable=("kp", "kd", "ku", "mf", "rules"),
        fis_symmetric=True,
    )
    res = tune(problem, bound=False)
    fis = tuned_fis(problem, res.gains)
    assert fis != paper_fis()  # the solve moved the FIS ...
    _assert_mirrored(fis)  # ... and kept it mirrored
    u = evalfis(fis, GRID)
    assert_allclose(evalfis(fis, -GRID), -u, rtol=0, atol=1e-12)
    assert np.ptp(u - evalfis(paper_fis(), GRID)) > 1e-3
    path = write_fis(fis, tmp_path / "fuzzy_pd.fis")
    back = read_fis(path)
    assert back == fis  # bit-equal
    assert_allclose(evalfis(back, GRID), u, rtol=0, atol=1e-12)
    # the tuned controller's torque is odd in (q_ref, q, qd): a step down is the step
    # up mirrored (no gravity compensation in the law)
    ctrl = problem.controller_for(res.gains)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.uniform(-0.5, 0.5, 3)
        tau = ctrl.output(0, [], x)[0]
        assert ctrl.output(0, [], -x)[0] == pytest.approx(-tau, abs=1e-12 * (1 + abs(tau)))
    assert "symmetric: an odd surface" in "\n".join(fis_lines(res, md=False))
