"""The FIS stage's stiffness rows: their bound against the eigenvalues of the loop
linearised independently (NumPy law on the decoded FIS, the arm's forward dynamics,
central differences), their place in the NLP, and only in a FIS tuning's NLP."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

from controlarm.fuzzy import evalfis
from controlarm.tune import Scenario
from controlarm.tune import _fis_stiffness as stiffness
from controlarm.tune._fis_stiffness import RK4_LIMIT, rest_poses, stiffness_bound
from controlarm.tune._fis_tuning import tuned_fis
from controlarm.tune._nlp import build_nlp
from controlarm.tune._solve import _Tuning

from . import _small

SOLVER = replace(_small.FAST, max_iter=3, samples=4, settling_iterations=0, codegen=False)
PARTS = ("kp", "kd", "ku", "mf", "rules")
GAINS = {"kp": (1.7, 2.3), "kd": (0.31, 0.42), "ku": (60.0, 35.0)}
POSES = np.array([[0.3, -0.4], [1.0, 0.5]])


def _problem(symmetric: bool = False):
    """The two-link arm (its mass matrix coupled) stepping from 0.3, -0.4 to 1, 0.5."""
    base = _small.small("fuzzy_pd", solver=SOLVER)
    step = (Scenario(amplitude=(0.7, 0.9), initial=(0.3, -0.4)),)
    return replace(base, arm=_small.TWO, scenarios=step, tunable=PARTS, fis_symmetric=symmetric)


def _moved_gains(problem, seed: int) -> dict:
    """GAINS with a FIS moved (seeded) within a third of the coding's box."""
    fis = problem.coding().fis
    rng = np.random.default_rng(seed)
    z = fis.start + rng.uniform(-1, 1, fis.size) * (fis.upper - fis.lower) / 6
    return GAINS | {"fis": tuple(fis.values(np.clip(z, fis.lower, fis.upper)))}


def _reference_eigenvalues(problem, gains, q: np.ndarray) -> np.ndarray:
    """Eigenvalues of the loop at rest at ``q``: the law ``ku evalfis(fis, clip(kp e),
    clip(-kd qd))`` in NumPy on the decoded FIS, the reference holding gravity there
    (per joint, a root of the law at zero rate), central differences of the dynamics."""
    arm = problem.arm
    fis = tuned_fis(problem, gains)
    kp, kd, ku = (np.array(gains[k]) for k in ("kp", "kd", "ku"))
    g = np.asarray(arm.gravity(q), float).ravel()

    def law(e, qd):
        x = np.column_stack([np.clip(kp * e, -1, 1), np.clip(-kd * qd, -1, 1)])
        return ku * np.asarray(evalfis(fis, x), float).ravel()

    def held(i):  # u_i(e, 0) = g_i(q): the offset at rest
        def gap(e):
            return law(np.full(2, e), np.zeros(2))[i] - g[i]

        return brentq(gap, -0.999 / kp[i], 0.999 / kp[i], xtol=1e-14)

    ref = q + np.array([held(i) for i in range(2)])

    def f(x):
        qq, qd = x[:2], x[2:]
        tau = law(ref - qq, qd)
        return np.r_[qd, np.asarray(arm.forward_dynamics(qq, qd, tau), float).ravel()]

    x0, h = np.r_[q, 0.0, 0.0], 1e-6
    A = np.column_stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(4)])
    return np.linalg.eigvals(A), A


def _quadratic_gershgorin(A: np.ndarray) -> np.ndarray:
    """Per row of the lower block, a/2 + sqrt(a^2/4 + b) (the module's formula, in NumPy)."""
    a = np.abs(A[2:, 2:]).sum(axis=1)
    b = np.abs(A[2:, :2]).sum(axis=1)
    return a / 2 + np.sqrt(a**2 / 4 + b)


@pytest.mark.parametrize("symmetric", [False, True])
@pytest.mark.parametrize("seed", [1, 2])
def test_the_bound_holds_every_eigenvalue_of_the_independent_linearisation(symmetric, seed):
    problem = _problem(symmetric)
    gains = _moved_gains(problem, seed)
    r = np.array(stiffness_bound(problem, gains, POSES)).ravel()
    for k, q in enumerate(POSES):
        lam, A = _reference_eigenvalues(problem, gains, q)
        own = r[2 * k : 2 * k + 2]
        # the rows' A is the loop's: the same bound from the independent Jacobian, to
        # the central differences' error (and the smoothing of |.| by 1e-6)
        np.testing.assert_allclose(own, _quadratic_gershgorin(A), rtol=1e-5)
        fastest = np.abs(lam).max()
        assert fastest <= own.max() * (1 + 1e-9)  # a bound ...
        assert own.max() <= 1.5 * fastest  # ... and not a loose one on this coupled arm


def test_the_rows_are_the_bound_times_the_step_and_the_barrier_cuts_beyond():
    problem = _problem()
    gains = _moved_gains(problem, 3)
    nlp = stiffness.with_stiffness_rows(build_nlp(problem), problem)
    x = np.r_[nlp.coding.encode(gains), np.zeros(nlp.nlp["x"].numel() - nlp.n_gain)]
    p = nlp.parameter(None, 1, 0.0)
    f, g = (np.array(v).ravel() for v in nlp.evaluate(x, p))
    names = [k for k, n in enumerate(nlp.constraint_names) if n.startswith("stiffness")]
    r = np.array(stiffness_bound(problem, gains)).ravel()
    assert len(names) == r.size == 2 * len(rest_poses(problem))
    np.testing.assert_allclose(g[names], r * nlp.step - RK4_LIMIT, rtol=1e-12)
    assert nlp.lbg[names].tolist() == [-np.inf] * r.size
    assert np.isfinite(f).all()
    # the same point beyond a barrier set just below its own |lambda| dt: NaN objective
    mp = pytest.MonkeyPatch()
    mp.setattr(stiffness, "RK4_BARRIER", 0.99 * r.max() * nlp.step)
    try:
        cut = stiffness.with_stiffness_rows(build_nlp(problem), problem)
    finally:
        mp.undo()
    assert np.isnan(np.array(cut.evaluate(x, p)[0])).all()


def test_only_a_fis_tunings_nlp_gets_the_rows():
    fis = _problem()
    scaling = replace(fis, tunable=("kp", "kd", "ku"))
    built = {}
    for name, problem in (("fis", fis), ("scaling", scaling)):
        tuning = _Tuning(problem, lambda s: None)
        tuning.build(global_stage=False)
        built[name] = tuning.nlp.constraint_names
    assert sum(n.startswith("stiffness") for n in built["fis"]) == 2  # per joint, at the end
    assert not any(n.startswith("stiffness") for n in built["scaling"])
    assert built["fis"][: len(built["scaling"])] == built["scaling"]


def test_feet_at_the_neighbouring_peak_stay_there_and_the_stiffness_is_continuous():
    # the paper's Ruspini feet: every point of the box keeps each inner foot exactly at
    # the neighbouring peak (a foot moved past it opens a zone, as wide as the move,
    # where three MFs fire and the surface is twice as steep: at the rest point x2 = 0,
    # the rate input's Z peak, the loop's stiffness jumped by 2x for feet moved 0.4 %)
    problem = _problem()
    fis = problem.coding().fis
    rng = np.random.default_rng(5)
    for z in fis.lower + (fis.upper - fis.lower) * rng.uniform(size=(20, fis.size)):
        decoded = tuned_fis(problem, GAINS | {"fis": tuple(fis.values(z))})
        for var in decoded.inputs:
            mfs = sorted(var.mfs, key=lambda mf: mf.params[1])
            for m0, m1 in itertools.pairwise(mfs):
                assert abs(m0.params[2] - m1.params[1]) <= 1e-12
                assert abs(m1.params[0] - m0.params[1]) <= 1e-12
    # IPOPT's first point: every variable pushed 1 % of its box inside its bounds
    x0 = problem.coding().encode(GAINS)
    lo, hi = problem.coding().lower, problem.coding().upper
    pushed = np.clip(x0, lo + 0.01 * (hi - lo), hi - 0.01 * (hi - lo))
    r0, r1 = (
        np.array(stiffness_bound(problem, problem.coding().decode(x), POSES)).ravel()
        for x in (x0, pushed)
    )
    np.testing.assert_allclose(r1, r0, rtol=0.05)


def test_a_sampled_fis_tunings_nlp_has_its_own_stability_rows_not_these():
    # the controller's output held over the sample time: no RK4 of the controller's law
    sampled = replace(_problem(), sample_time=0.004)
    tuning = _Tuning(sampled, lambda s: None)
    tuning.build(global_stage=False)
    assert not any(n.startswith("stiffness") for n in tuning.nlp.constraint_names)
    assert tuning.nlp.coding.fis is not None  # a FIS tuning all the same
