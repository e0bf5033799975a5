"""Progress of a command-line run: a bar on a terminal, plain lines otherwise, or nothing.

:func:`~controlarm.tune.tune` reports each stage as one line of text; this
turns those lines into a tqdm bar with the stage and the time left (the
steps of a run: building, the global stage, each IPOPT start, each step of
the settling search, and the verified result, per controller), or passes
them through as lines when the output is not a terminal. Problems tuned at
the same time (``--jobs``) each report through their own sink,
:meth:`Progress.of`; the bar then names the stage of each one running.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from typing import IO

from ._problem import TuningProblem

__all__ = ["Progress"]

# the lines that close a step, and what the next step is called
_STEPS = (
    ("  built in", "global stage"),
    ("  global stage:", "IPOPT"),
    ("  start ", "IPOPT"),
    ("  settling bound", "settling search"),
    ("  round ", "robust rounds"),
    ("  certificate:", "certificate"),
)


def _steps(p: TuningProblem) -> int:
    """A problem's steps on the bar: build, global stage, starts, settling search, result;
    with an uncertainty set each round's search, its solve (built, start), the robust
    settling steps and the certificate."""
    steps = 3 + p.solver.search.starts
    if p.uncertainty is None:
        return steps + p.solver.settling.settling_iterations
    r = p.solver.robust_search
    nominal = (
        p.solver.settling.settling_iterations if r.nominal_settling is None else r.nominal_settling
    )
    steps += nominal + r.rounds + 2 * (r.rounds - 1) + r.robust_settling + 1
    return steps


_IPOPT_LINE = re.compile(
    r"iteration (\d+) of at most (\d+).*infeasibility (\S+), .*at most (\d+) s left"
)


def _short(text: str) -> str:
    """A solver line for the bar: ``"IPOPT 37/80, inf 0.0031, <= 22 s"``."""
    m = _IPOPT_LINE.search(text)
    if m is None:
        return "IPOPT"
    it, most, inf, left = m.groups()
    return f"IPOPT {it}/{most}, inf {inf}, <= {left} s"


class Progress:
    """A progress sink for :func:`~controlarm.tune.tune` over several problems.

    Parameters
    ----------
    problems : list of TuningProblem
        The run, in order (for the number of steps).
    mode : {"auto", "bar", "lines", "quiet"}
        ``"auto"``: a bar when ``stream`` is a terminal, else lines.
    stream : file, optional
        Where to write (default ``sys.stderr``).
    """

    def __init__(
        self, problems: list[TuningProblem], mode: str = "auto", stream: IO[str] | None = None
    ):
        self.stream = sys.stderr if stream is None else stream
        if mode == "auto":
            mode = "bar" if getattr(self.stream, "isatty", lambda: False)() else "lines"
        self.mode = mode
        self.per = [_steps(p) for p in problems]
        self.labels = [p.label for p in problems]
        self.k = 0  # the problem being tuned, when they are tuned one after the other
        self.steps = [0] * len(problems)  # steps done, per problem
        self.stages: dict[int, str] = {}  # what each running problem is doing
        self.tagged = False  # lines name their problem (set when problems run at once)
        self.bar = None
        if mode == "bar":
            from tqdm.auto import tqdm

            self.bar = tqdm(
                total=sum(self.per),
                file=self.stream,
                bar_format="{desc:<28}{percentage:3.0f}%|{bar}| {elapsed}<{remaining}",
                dynamic_ncols=True,
            )

    @property
    def done(self) -> int:
        """Steps done over the whole run."""
        return sum(self.steps)

    def _stage(self, k: int, what: str) -> None:
        if k >= len(self.labels):
            return
        self.stages[k] = what
        self._describe()

    def _describe(self) -> None:
        """The bar's description: the stage of each problem running."""
        if self.bar is not None:
            self.bar.set_description_str(
                " | ".join(f"{self.labels[j]}: {s}" for j, s in sorted(self.stages.items()))
            )

    def of(self, k: int) -> Callable[[str], None]:
        """The sink of problem ``k`` (for problems tuned at the same time)."""
        return lambda msg: self.line(msg, k)

    def __call__(self, msg: str) -> None:
        """One line from the tuner of the current problem, or from the command line (never
        tagged with a problem)."""
        self.line(msg, self.k, tag=False)

    def line(self, msg: str, k: int, *, tag: bool = True) -> None:
        """One line from the tuner of problem ``k``."""
        if self.mode == "quiet":
            return
        if tag and self.tagged and k < len(self.labels):
            msg = f"[{self.labels[k]}] {msg.strip()}"
        text = (msg.split("] ", 1)[1] if self.tagged and "] " in msg else msg).strip()
        if self.bar is None:
            print(msg, file=self.stream, flush=True)
            return
        if text.startswith("ipopt:"):  # where a solve is: on the bar, not a line
            self._stage(k, _short(text))
            return
        self.bar.write(msg, file=self.stream)
        if k not in self.stages and text.startswith("building"):
            self._stage(k, "building")
        for prefix, nxt in _STEPS:
            if text.startswith(prefix.strip()):
                self._advance(k, 1)
                self._stage(k, nxt)
                break

    def _advance(self, k: int, n: int) -> None:
        cap = self.per[k] - 1  # the result step closes each problem
        step = max(0, min(n, cap - self.steps[k]))
        self.steps[k] += step
        if self.bar is not None:  # always, from line()
            self.bar.update(step)

    def finished(self, k: int | None = None) -> None:
        """Problem ``k`` (default: the current one) is done: its steps are all counted."""
        k = self.k if k is None else k
        if k < len(self.per):
            if self.bar is not None:
                self.bar.update(self.per[k] - self.steps[k])
            self.steps[k] = self.per[k]
        self.stages.pop(k, None)
        self._describe()
        self.k = k + 1

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
