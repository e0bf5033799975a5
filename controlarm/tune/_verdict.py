"""One scenario's :class:`Equilibrium` from what the exact check's run
found: its rest point, stability, convergence, and the message when one fails (split out
of :mod:`._verify`, unchanged)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._equilibrium import Equilibrium, LoopRest, cycle_words, distance, state_scale

__all__ = ["Verdict"]


@dataclass(frozen=True)
class Verdict:
    """One scenario's :class:`Equilibrium` from what :func:`_run_to_rest` found."""

    scenario: str
    rest: LoopRest
    ref: np.ndarray
    amp: np.ndarray
    cap: float
    tol: float
    dry: bool

    def __call__(self, resp, horizon, x_eq, eig, stable, tc, t_conv) -> Equilibrium:
        name, cap = self.scenario, self.cap
        if x_eq is None:
            msg = (
                f"no equilibrium of the closed loop found ({name}): its state equation "
                "has no root near where the simulation ends"
            )
            if self.dry:
                msg = (
                    f"the closed loop ({name}) with dry friction does not come to rest: "
                    "the mode its exact simulation ends in has no rest point that "
                    "static friction holds"
                    + ("" if resp is not None else " (the simulation failed)")
                ) + cycle_words(resp, self.amp)
            return self._equilibrium(False, False, math.inf, math.inf, horizon, msg, eig)
        if not stable:
            msg = self.rest.unstable_message(name, eig)
            return self._equilibrium(True, False, math.inf, math.inf, horizon, msg, eig, x_eq)
        if resp is None:
            msg = f"the simulation of the closed loop ({name}) failed before {horizon:g} s"
            return self._equilibrium(True, True, tc, math.inf, horizon, msg, eig, x_eq)
        if not math.isfinite(t_conv):
            d = distance(np.asarray(resp.states)[:, -1], x_eq, state_scale(x_eq, self.amp))
            msg = (
                f"the closed loop ({name}) has not converged to its equilibrium by the "
                f"{cap:g} s cap: its state is still {d:.3g} (relative) away, tolerance "
                f"{self.tol:g}; slowest time constant {tc:.4g} s"
            ) + (cycle_words(resp, self.amp) if self.dry else "")
            return self._equilibrium(True, True, tc, math.inf, horizon, msg, eig, x_eq)
        return self._equilibrium(True, True, tc, t_conv, horizon, "", eig, x_eq)

    def _equilibrium(self, found, stable, tc, conv, horizon, message, eig, x=None):
        n = self.ref.size
        x = np.full(self.rest.nstates, math.nan) if x is None else x
        err = self.ref - x[:n]
        return Equilibrium(
            scenario=self.scenario,
            found=found,
            state=tuple(float(v) for v in x),
            error=tuple(float(v) for v in err),
            error_percent=tuple(float(v) for v in 100 * np.abs(err) / np.abs(self.amp)),
            eigenvalues=tuple(complex(z) for z in eig),
            stable=stable,
            time_constant=tc,
            converged_at=conv,
            horizon=horizon,
            cap=self.cap,
            tolerance=self.tol,
            message=message,
            sample_time=self.rest.sample_time,
        )
