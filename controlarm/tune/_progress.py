"""Progress of a command-line run: a bar on a terminal, plain lines otherwise, or nothing.

:func:`~controlarm.tune.tune` reports each stage as one line of text; this
turns those lines into a tqdm bar with the stage and the time left (the
steps of a run: building, the global stage, each IPOPT start, each step of
the settling search, and the verified result, per controller), or passes
them through as lines when the output is not a terminal.
"""

from __future__ import annotations

import sys
from typing import IO

from ._problem import TuningProblem

__all__ = ["Progress"]

# the lines that close a step, and what the next step is called
_STEPS = (
    ("  built in", "global stage"),
    ("  global stage:", "IPOPT"),
    ("  start ", "IPOPT"),
    ("  settling bound", "settling search"),
)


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
        self.per = [3 + p.solver.starts + p.solver.settling_iterations for p in problems]
        self.labels = [p.label for p in problems]
        self.k = 0  # the problem being tuned
        self.done = 0
        self.bar = None
        if mode == "bar":
            from tqdm.auto import tqdm

            self.bar = tqdm(
                total=sum(self.per),
                file=self.stream,
                bar_format="{desc:<28}{percentage:3.0f}%|{bar}| {elapsed}<{remaining}",
                dynamic_ncols=True,
            )
            self._stage("building")

    def _stage(self, what: str) -> None:
        if self.bar is not None and self.k < len(self.labels):
            self.bar.set_description_str(f"{self.labels[self.k]}: {what}")

    def __call__(self, msg: str) -> None:
        """One line from the tuner (or the command line)."""
        if self.mode == "quiet":
            return
        if self.bar is None:
            print(msg, file=self.stream, flush=True)
            return
        self.bar.write(msg, file=self.stream)
        for prefix, nxt in _STEPS:
            if msg.startswith(prefix):
                self._advance(1)
                self._stage(nxt)
                break

    def _advance(self, n: int) -> None:
        cap = sum(self.per[: self.k + 1]) - 1  # the result step closes each problem
        step = max(0, min(n, cap - self.done))
        self.done += step
        self.bar.update(step)

    def finished(self) -> None:
        """One problem is done: the bar moves to its end."""
        if self.bar is not None:
            end = sum(self.per[: self.k + 1])
            self.bar.update(end - self.done)
            self.done = end
        self.k += 1
        self._stage("building")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
