"""Audit of an arm model: is it a valid mechanical system?

Three checks that any rigid-body model passes and that the paper's printed
equations fail:

1. ``M(q)`` symmetric positive definite at seeded random poses (the smallest
   eigenvalue found is reported);
2. ``qd' (dM/dt - 2C) qd = 0`` (the skew-symmetry property, evaluated on the
   product ``C qd`` so that it works for models that only define that);
3. energy conservation: the energy drift of an unforced, frictionless
   simulation with gravity.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..arm import PlanarArm, UrdfArm
from ..simulation import SimulationError, simulate

__all__ = ["AuditResult", "audit_model"]


@dataclass(frozen=True)
class AuditResult:
    """Verdict and figures of :func:`audit_model`.

    Attributes
    ----------
    ok : bool
        True when every check passed.
    model : str
        The model audited (``"lagrange"``, ``"paper"`` or ``"urdf"``).
    n_samples : int
        Number of random poses sampled.
    symmetry_error : float
        Largest ``|M - M'|`` entry over the poses.
    min_eigenvalue : float
        Smallest eigenvalue of ``M`` found (at ``q = 0`` and the sampled poses).
    min_eigenvalue_at_zero : float
        Smallest eigenvalue of ``M(0)``.
    indefinite_fraction : float
        Fraction of sampled poses where ``M`` is not positive definite.
    skew_residual : float
        Largest ``|qd' (dM/dt - 2C) qd|`` relative to ``qd' M qd`` scale.
    energy_drift : float
        Largest change of the total energy during the unforced, frictionless
        run from rest at ``q = 0``, relative to the largest change of the
        potential energy (the energy exchanged); ``inf`` if the run failed.
    simulated_time : float
        Time the unforced run reached, s.
    simulation_error : str
        Why the run stopped early, or ``""``.
    reasons : tuple of str
        One sentence per failed check.
    """

    ok: bool
    model: str
    n_samples: int
    symmetry_error: float
    min_eigenvalue: float
    min_eigenvalue_at_zero: float
    indefinite_fraction: float
    skew_residual: float
    energy_drift: float
    simulated_time: float
    simulation_error: str
    reasons: tuple[str, ...]

    def summary(self) -> str:
        """A few lines for people: the verdict, then the figures."""
        verdict = "PASS" if self.ok else "FAIL"
        lines = [
            f"{self.model} model: {verdict}",
            f"  M symmetric: max |M - M'| = {self.symmetry_error:.2e}",
            f"  M positive definite: smallest eigenvalue {self.min_eigenvalue:.4g} "
            f"(at q = 0: {self.min_eigenvalue_at_zero:.4g}); indefinite in "
            f"{100 * self.indefinite_fraction:.1f} % of {self.n_samples} random poses",
            f"  skew symmetry: max |qd'(dM/dt - 2C)qd| / |qd' M qd| = {self.skew_residual:.2e}",
            f"  energy drift (unforced, frictionless): {self.energy_drift:.2e} over "
            f"{self.simulated_time:.3g} s"
            + (f" ({self.simulation_error})" if self.simulation_error else ""),
        ]
        lines += [f"  - {r}" for r in self.reasons]
        return "\n".join(lines)


def _mass_checks(arm: PlanarArm | UrdfArm, Q: np.ndarray) -> tuple[float, float, float, float]:
    """``M`` at ``q = 0`` and the poses ``Q``: symmetry error, smallest eigenvalue at 0
    and overall, and the fraction of poses where it is not positive definite."""
    Ms = arm.mass_matrix(Q)
    sym_err = float(np.max(np.abs(Ms - Ms.transpose(0, 2, 1))))
    eig = np.linalg.eigvalsh(0.5 * (Ms + Ms.transpose(0, 2, 1)))[:, 0]
    eig0 = float(np.linalg.eigvalsh(arm.mass_matrix(np.zeros(arm.n_links)))[0])
    min_eig = float(min(eig.min(), eig0))
    indefinite = float(np.mean(eig <= 0))
    return sym_err, eig0, min_eig, indefinite


def _skew_residual(arm: PlanarArm | UrdfArm, Q: np.ndarray, Qd: np.ndarray) -> float:
    """Largest ``|qd' dM/dt qd - 2 qd' (C qd)|`` relative to ``|qd' M qd| + 1`` over
    the poses, ``dM/dt = sum_i dM/dq_i qd_i`` by AD."""
    n, n_samples = arm.n_links, Q.shape[0]
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    th = ca.SX.sym("theta", arm.model.mass_matrix.size1_in(1))
    M = arm.model.mass_matrix(q, th)
    Mdot = ca.reshape(ca.jtimes(ca.vec(M), q, qd), n, n)
    resid = ca.dot(qd, Mdot @ qd) - 2 * ca.dot(qd, arm.model.coriolis_vector(q, qd, th))
    scale = ca.fabs(ca.dot(qd, M @ qd)) + 1
    f = ca.Function("skew", [q, qd, th], [resid / scale]).map(n_samples)
    return float(
        np.max(np.abs(np.array(f(Q.T, Qd.T, np.repeat(arm.theta[:, None], n_samples, axis=1)))))
    )


def _energy_drift(
    arm: PlanarArm | UrdfArm, duration: float, rtol: float, atol: float
) -> tuple[float, float, str]:
    """The unforced, frictionless run from rest at ``q = 0``: the energy drift relative
    to the energy exchanged, the time reached and why the run stopped early (or ``""``)."""
    n = arm.n_links
    timepts = np.linspace(0.0, duration, round(200 * duration) + 1)
    params = {f"{arm.name}.b": np.zeros(n)}
    sim_error = ""
    try:
        resp = simulate(arm, timepts, 0.0, 0.0, params, rtol=rtol, atol=atol)
        X = resp.states
        E = arm.energy(X[:n].T, X[n:].T)
        # relative to the energy exchanged: the largest potential-energy change
        V = arm.energy(X[:n].T, np.zeros_like(X[n:].T))
        exchanged = float(np.max(np.abs(V - V[0])))
        drift = float(np.max(np.abs(E - E[0]))) / (exchanged or 1.0)
        reached = float(duration)
    except SimulationError as exc:
        drift = float("inf")
        sim_error = str(exc)
        m = re.search(r"between t = ([0-9.eE+-]+) s", sim_error)
        reached = float(m.group(1)) if m else 0.0
        sim_error = "simulation failed at t = " + (f"{reached:.3g} s" if m else "?")
    return drift, reached, sim_error


def audit_model(
    arm: PlanarArm | UrdfArm,
    *,
    n_samples: int = 500,
    seed: int = 0,
    duration: float = 3.0,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    tol: float = 1e-8,
) -> AuditResult:
    """Check that an arm model is a valid mechanical system.

    Parameters
    ----------
    arm : PlanarArm or UrdfArm
        From :func:`controlarm.planar_arm` (either model) or
        :func:`controlarm.urdf_arm`.
    n_samples : int
        Random poses (``q`` uniform in [-pi, pi], ``qd`` standard normal).
    seed : int
        Seed of the random poses.
    duration : float
        Length of the unforced, frictionless simulation, s.
    rtol, atol : float
        CVODES tolerances of that simulation.
    tol : float
        Threshold of the skew-symmetry residual, and of the energy drift
        relative to ``1000 * rtol``.

    Returns
    -------
    AuditResult
        ``ok`` and the figures; ``reasons`` says why a check failed.

    Examples
    --------
    >>> import controlarm
    >>> controlarm.audit_model(controlarm.planar_arm(), n_samples=50, duration=1.0).ok
    True
    >>> bad = controlarm.audit_model(controlarm.planar_arm(model="paper"), n_samples=50)
    >>> bad.ok, bad.min_eigenvalue_at_zero < 0
    (False, True)
    """
    n = arm.n_links
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, size=(n_samples, n))
    Qd = rng.standard_normal(size=(n_samples, n))
    sym_err, eig0, min_eig, indefinite = _mass_checks(arm, Q)
    skew = _skew_residual(arm, Q, Qd)
    drift, reached, sim_error = _energy_drift(arm, duration, rtol, atol)

    reasons = []
    if sym_err > tol:
        reasons.append(f"M is not symmetric (max |M - M'| = {sym_err:.3g})")
    if eig0 <= 0:
        reasons.append(f"M is indefinite at q = 0 (smallest eigenvalue {eig0:.4g})")
    if indefinite > 0:
        reasons.append(
            f"M is not positive definite in {100 * indefinite:.1f} % of sampled poses "
            f"(smallest eigenvalue {min_eig:.4g})"
        )
    if skew > tol:
        reasons.append(
            f"the Coriolis terms are inconsistent with M: qd'(dM/dt - 2C)qd is not zero "
            f"(relative residual up to {skew:.3g})"
        )
    if not drift <= 1000 * rtol:
        reasons.append(
            "energy is not conserved without input and friction "
            + (f"({sim_error})" if sim_error else f"(relative drift {drift:.3g})")
        )
    return AuditResult(
        ok=not reasons,
        model=arm.model.kind,
        n_samples=n_samples,
        symmetry_error=sym_err,
        min_eigenvalue=min_eig,
        min_eigenvalue_at_zero=eig0,
        indefinite_fraction=indefinite,
        skew_residual=skew,
        energy_drift=drift,
        simulated_time=reached,
        simulation_error=sim_error,
        reasons=tuple(reasons),
    )
