"""Ctrl-C during a compiled call stops the simulation with ``KeyboardInterrupt``.

CasADi checks for a pending signal while CVODES runs (in its right-hand-side
callback): Python's SIGINT handler raises ``KeyboardInterrupt`` there, CasADi
swallows it and the integrator fails with ``CV_RHSFUNC_FAIL``, a failure that
would otherwise be located by bisection and reported as a diverging system.
:func:`interruptible` wraps the handler for the length of a call so that the
interrupt is noticed, and raises ``KeyboardInterrupt`` when the call returns,
failed or not. The CVODES check comes within one right-hand-side evaluation,
so a long grid stops within milliseconds. :func:`forking` holds a Ctrl-C
that comes while a worker process is started until the start has returned.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterator
from types import FrameType, TracebackType
from typing import Any, Literal

__all__ = ["Interrupt", "forking", "interruptible"]


class Interrupt:
    """Whether SIGINT arrived during an :func:`interruptible` block."""

    def __init__(self) -> None:
        self.hit = False


class interruptible:  # noqa: N801 (used as a context manager, like contextlib's)
    """Notice SIGINT during the block; raise ``KeyboardInterrupt`` at its end if one came.

    The previous handler still runs (it raises ``KeyboardInterrupt`` by
    default, which CasADi turns into a solver failure). Outside the main
    thread, or when SIGINT is ignored or not handled by Python, nothing is
    wrapped. A ``RuntimeError`` raised by the block after an interrupt
    becomes ``KeyboardInterrupt``.
    """

    __slots__ = ("_previous", "state")

    def __init__(self) -> None:
        self.state = Interrupt()
        self._previous: Callable[[int, FrameType | None], Any] | None = None

    def __enter__(self) -> Interrupt:
        if threading.current_thread() is threading.main_thread():
            previous = signal.getsignal(signal.SIGINT)
            if callable(previous):
                self._previous = previous
                state = self.state

                def handler(signum: int, frame: FrameType | None) -> None:
                    state.hit = True
                    previous(signum, frame)

                signal.signal(signal.SIGINT, handler)
        return self.state

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> Literal[False]:
        if self._previous is None:
            return False
        signal.signal(signal.SIGINT, self._previous)
        if self.state.hit and (kind is None or issubclass(kind, RuntimeError)):
            raise KeyboardInterrupt from None
        return False


@contextlib.contextmanager
def forking() -> Iterator[None]:
    """Hold a Ctrl-C that comes during the block (a ``Process.start``) until it ends,
    then raise it as ``KeyboardInterrupt``.

    Raised inside ``start``, after the fork but before the process object
    knows its child, the interrupt leaves a worker nobody can stop (CI once
    failed on ``join`` of a process 'never started' whose child ran on). The
    child forked in the block answers a Ctrl-C at once, with the previous
    handler: only this process holds it.
    """
    previous = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() or not callable(previous):
        yield  # no KeyboardInterrupt can come here
        return
    held: list[int] = []
    here = os.getpid()

    def handler(signum: int, frame: FrameType | None) -> None:
        if os.getpid() == here:
            held.append(signum)
        else:
            previous(signum, frame)

    signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if held:
        previous(signal.SIGINT, None)  # Python's own handler raises KeyboardInterrupt
