"""Several tuning problems at once, one process each (``python -m controlarm.tune --jobs``).

IPOPT and the compiled NLP run on one core; the default run tunes four
problems, so on a machine with two cores two of them at a time take about
half the time. Each problem runs in a forked process (it inherits the
imported modules and the code cache), reports its progress lines and its
result through a queue, and is otherwise the same call of
:func:`~controlarm.tune.tune` as in one process. A Ctrl-C reaches every
process of the run: each returns its best point so far, marked
interrupted, and problems not yet started are not started.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import pickle
import queue
import traceback
from collections.abc import Callable, Sequence
from typing import Any

from ..simulation._interrupt import forking
from ._problem import TuningProblem
from ._result import TuningResult

__all__ = ["TuningJobError", "run_problems"]


class TuningJobError(RuntimeError):
    """A problem's process failed (an exception, or it died); the message says which."""


def _child(k: int, problem: TuningProblem, out: Any, run: Callable) -> None:
    try:
        res = run(problem, lambda msg: out.put(("say", k, msg)))
        back = _problem_set(res, None)  # the parent has the problem
        pickle.dumps(back)  # a result that cannot travel fails here, with its traceback
        out.put(("done", k, back))
    except KeyboardInterrupt:
        out.put(("interrupted", k, None))
    except BaseException:
        out.put(("error", k, traceback.format_exc()))


def _problem_set(result: Any, problem: TuningProblem | None) -> Any:
    """The result with ``problem`` as its problem: a result travels back without it and
    gets the parent's own there (the same object, not a copy rebuilt from a pickle)."""
    travels = dataclasses.is_dataclass(result) and not isinstance(result, type)
    if travels and any(f.name == "problem" for f in dataclasses.fields(result)):
        return dataclasses.replace(result, problem=problem)
    return result


def run_problems(
    problems: Sequence[TuningProblem],
    run: Callable[[TuningProblem, Callable[[str], None]], TuningResult],
    *,
    jobs: int,
    sink: Callable[[int], Callable[[str], None]],
    finished: Callable[[int], None],
    order: Sequence[int] | None = None,
) -> tuple[list[TuningResult | None], bool]:
    """Run ``run(problem, say)`` for every problem, ``jobs`` at a time.

    Parameters
    ----------
    problems : sequence of TuningProblem
    run : callable
        ``run(problem, say) -> TuningResult``, e.g. :func:`~controlarm.tune.tune`
        with the run's options.
    jobs : int
        Problems at once (1: one after the other in this process).
    sink : callable
        ``sink(k)`` -> the progress callable of problem ``k``.
    finished : callable
        Called with ``k`` when problem ``k`` is done.
    order : sequence of int, optional
        The order in which the problems start when several run at once
        (longest first keeps both cores busy to the end); the results keep
        the problems' order.

    Returns
    -------
    results : list
        One per problem, in order (None where it did not run).
    interrupted : bool
        Whether a Ctrl-C stopped the run.

    Raises
    ------
    TuningJobError
        When a problem's process raised or died; the message names the problem.
    """
    results: list[TuningResult | None] = [None] * len(problems)
    if jobs <= 1 or len(problems) <= 1:
        for k, problem in enumerate(problems):
            try:
                results[k] = result = run(problem, sink(k))
            except KeyboardInterrupt:
                return results, True
            finished(k)
            if result.status == "interrupted":  # Ctrl-C stops the run
                return results, True
        return results, False

    ctx = multiprocessing.get_context("fork")
    out = ctx.Queue()
    waiting = list(range(len(problems)) if order is None else order)
    if sorted(waiting) != list(range(len(problems))):
        raise ValueError(f"order must be a permutation of the problems, got {order!r}")
    running: dict[int, Any] = {}
    interrupted = False
    failure: str | None = None

    def start() -> None:
        nonlocal interrupted
        while waiting and len(running) < jobs and not interrupted and failure is None:
            k = waiting.pop(0)
            proc = ctx.Process(target=_child, args=(k, problems[k], out, run), daemon=False)
            try:
                with forking():
                    proc.start()
                    running[k] = proc
            except KeyboardInterrupt:  # the processes running got it too: collect their points
                interrupted = True

    def settle(kind: str, k: int, value: Any) -> None:
        nonlocal interrupted, failure
        if kind == "say":
            sink(k)(value)
            return
        running.pop(k).join()
        if kind == "done":
            results[k] = value = _problem_set(value, problems[k])
            finished(k)
            if value.status == "interrupted":
                interrupted = True
        elif kind == "interrupted":
            interrupted = True
        else:
            failure = failure or f"tuning {problems[k].label} failed:\n{value}"

    start()
    while running:
        try:
            kind, k, value = out.get(timeout=0.5)
        except queue.Empty:
            for k, proc in list(running.items()):
                if not proc.is_alive() and out.empty():
                    running.pop(k)
                    failure = failure or (
                        f"the process tuning {problems[k].label} died (exit code {proc.exitcode})"
                    )
            start()
            continue
        except KeyboardInterrupt:  # every process of the run got it: collect their points
            interrupted = True
            continue
        settle(kind, k, value)
        start()
    if failure is not None:
        raise TuningJobError(failure)
    return results, interrupted
