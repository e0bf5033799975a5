"""IPOPT's iteration callback for the tuner: the last iterate (for an interrupt), a
Ctrl-C that stops the solver cleanly, and a line every few seconds saying where a
running solve is."""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Callable, Iterator

import casadi as ca
import numpy as np

__all__ = ["_Recorder", "_ctrl_c_sets", "_progress_none"]

_SAY_EVERY = 5.0  # s between the lines that say where a running IPOPT solve is


def _progress_none(msg: str) -> None:
    """Default progress sink: say nothing."""


@contextlib.contextmanager
def _ctrl_c_sets(recorder: _Recorder) -> Iterator[None]:
    """While IPOPT runs, a Ctrl-C only sets ``recorder.interrupted``.

    CasADi checks for signals itself while IPOPT evaluates the NLP and turns
    Python's KeyboardInterrupt into a failed solve ("NonIpopt_Exception_Thrown"),
    after which the run would go on as if the bound were infeasible. With this
    handler nothing is raised inside the solver: the iteration callback asks
    IPOPT to stop at its next iteration, and the tuner stops once it returns.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        recorder.interrupted = True

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _Recorder(ca.Callback):
    """IPOPT iteration callback: remembers the last iterate (for an interrupt) and, every
    ``every`` seconds of a solve, says where IPOPT is (a line starting ``"  ipopt:"``:
    the iteration, objective, infeasibility, time per iteration and at most how long the
    solve can still take at that rate)."""

    def __init__(
        self,
        nx: int,
        ng: int,
        *,
        lbg: np.ndarray | None = None,
        say: Callable[[str], None] = _progress_none,
        max_iter: int = 0,
        every: float | None = None,
    ):
        ca.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.lbg = np.zeros(ng) if lbg is None else np.asarray(lbg, dtype=float)
        self.say, self.max_iter = say, max_iter
        self.every = _SAY_EVERY if every is None else every
        self.last_x: np.ndarray | None = None
        self.iterations = 0
        self.interrupted = False
        self.started = self.said = time.perf_counter()
        self.construct("recorder", {})

    def start(self) -> None:
        """A solve begins: its iterations and clock from zero."""
        self.iterations = 0
        self.started = self.said = time.perf_counter()

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name in ("f",):
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        # CasADi turns an exception raised here into a solver failure: a Ctrl-C is
        # remembered instead, IPOPT asked to stop (a non-zero return), and the run
        # interrupted once the solver has returned
        try:
            self.record(arg[0])
            now = time.perf_counter()
            if now - self.said >= self.every:
                self.said = now
                self.say(self.where(float(arg[1]), np.array(arg[2]).ravel(), now))
        except KeyboardInterrupt:
            self.interrupted = True
        return [1 if self.interrupted else 0]

    def record(self, x) -> None:
        """Remember an iterate."""
        self.last_x = np.array(x).ravel()
        self.iterations += 1

    def where(self, f: float, g: np.ndarray, now: float) -> str:
        """The progress line of the current iterate (constraints ``lbg <= g <= 0``)."""
        infeasible = max(float(np.max(np.maximum(g, self.lbg - g), initial=0.0)), 0.0) + 0.0
        done = max(self.iterations - 1, 0)  # IPOPT calls back at its iterate 0 too
        per = (now - self.started) / max(done, 1)
        left = max(self.max_iter - done, 0) * per
        return (
            f"  ipopt: iteration {done} of at most {self.max_iter}, objective "
            f"{f:.4g}, infeasibility {infeasible:.2g}, {per:.2g} s per iteration "
            f"(at most {left:.0f} s left)"
        )
