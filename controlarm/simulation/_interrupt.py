"""Ctrl-C during a compiled call stops the simulation with ``KeyboardInterrupt``.

CasADi checks for a pending signal while CVODES runs (in its right-hand-side
callback): Python's SIGINT handler raises ``KeyboardInterrupt`` there, CasADi
swallows it and the integrator fails with ``CV_RHSFUNC_FAIL``, a failure that
would otherwise be located by bisection and reported as a diverging system.
:func:`interruptible` wraps the handler for the length of a call so that the
interrupt is noticed, and raises ``KeyboardInterrupt`` when the call returns,
failed or not. The CVODES check comes within one right-hand-side evaluation,
so a long grid stops within milliseconds.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["Interrupt", "interruptible"]


class Interrupt:
    """Whether SIGINT arrived during an :func:`interruptible` block."""

    def __init__(self) -> None:
        self.hit = False


@contextlib.contextmanager
def interruptible() -> Iterator[Interrupt]:
    """Notice SIGINT during the block; raise ``KeyboardInterrupt`` at its end if one came.

    The previous handler still runs (it raises ``KeyboardInterrupt`` by
    default, which CasADi turns into a solver failure). Outside the main
    thread, or when SIGINT is ignored or not handled by Python, nothing is
    wrapped. A ``RuntimeError`` raised by the block after an interrupt
    becomes ``KeyboardInterrupt``.
    """
    state = Interrupt()
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.getsignal(signal.SIGINT)
    if not callable(previous):
        yield state
        return

    def handler(signum, frame):
        state.hit = True
        previous(signum, frame)

    signal.signal(signal.SIGINT, handler)
    try:
        yield state
    except RuntimeError:
        if state.hit:
            raise KeyboardInterrupt from None
        raise
    finally:
        signal.signal(signal.SIGINT, previous)
    if state.hit:
        raise KeyboardInterrupt
