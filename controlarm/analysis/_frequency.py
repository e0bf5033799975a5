r"""The structured singular value bound of the multi-loop disk margin.

:func:`sensitivity`: the realisation of ``S = (I + L)^{-1}`` through the
closed loop's poles; :func:`mu_scaled` and :func:`worst_mu`: the scaled
upper bound ``min_D sigma_max(D M D^{-1})`` on ``mu`` over diagonal complex
perturbations, of one matrix and the worst of a stack.
"""

from __future__ import annotations

import control as ct
import numpy as np
from scipy.optimize import minimize

__all__ = ["mu_scaled", "perron_log_scaling", "sensitivity", "worst_mu"]


def mu_scaled(M: np.ndarray) -> float:
    """``min_D sigma_max(D M D^-1)`` over positive diagonal ``D`` (convex in ``log D``)."""
    n = M.shape[0]
    if n == 1:
        return float(abs(M[0, 0]))

    def value(logd: np.ndarray) -> float:
        d = np.exp(np.append(logd, 0.0))
        return float(np.linalg.svd(d[:, None] * M / d[None, :], compute_uv=False)[0])

    start = perron_log_scaling(np.abs(M)[None])[0][:-1]
    res = minimize(value, start, method="Nelder-Mead", options={"xatol": 1e-8, "fatol": 1e-12})
    return min(float(res.fun), value(start))


def worst_mu(M: np.ndarray) -> tuple[float, int]:
    """The largest scaled bound over a stack of matrices and its index.

    Visits them from the largest Perron-scaled bound down (each an upper
    bound on the optimum) until none left can exceed the worst found.
    """
    d = np.exp(perron_log_scaling(np.abs(M)))
    cheap = np.linalg.svd(d[:, :, None] * M / d[:, None, :], compute_uv=False)[:, 0]
    worst, at = 0.0, 0
    for k in np.argsort(cheap)[::-1]:
        if cheap[k] <= worst:
            break
        value = mu_scaled(M[k])
        if value > worst:
            worst, at = value, int(k)
    return worst, at


def perron_log_scaling(absM: np.ndarray) -> np.ndarray:
    """``log d`` from the Perron vectors of ``|M|`` (a good start, an upper bound itself)."""
    eps = 1e-12 * (1 + absM.max(axis=(1, 2), keepdims=True))
    B = absM + eps  # positive: unique Perron vectors
    rows = np.arange(B.shape[0])
    w_r, v_r = np.linalg.eig(B)
    w_l, v_l = np.linalg.eig(np.swapaxes(B, 1, 2))
    x = np.abs(v_r[rows, :, np.argmax(np.abs(w_r), axis=1)])
    y = np.abs(v_l[rows, :, np.argmax(np.abs(w_l), axis=1)])
    logd = 0.5 * (np.log(y + 1e-300) - np.log(x + 1e-300))
    return logd - logd[:, -1:]


def sensitivity(sys: ct.StateSpace) -> tuple[np.ndarray, ...]:
    """``(A, B, C, D)`` of ``S = (I + L)^{-1}``, from the closed loop's realisation.

    ``S(jw)`` is evaluated through the closed loop's poles, never by inverting
    ``I + L(jw)``: where ``L`` has a pole at or near ``w = 0`` (an integrator,
    or a stiffness of rounding size such as gravity's at ``q = pi``) ``L(0)``
    is infinite or rounding noise of size ``1e16``, and so would ``S(0)`` be,
    while the closed loop is well conditioned at every frequency when stable.
    """
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    E = np.linalg.inv(np.eye(D.shape[0]) + D)
    return A - B @ E @ C, B @ E, -E @ C, E
