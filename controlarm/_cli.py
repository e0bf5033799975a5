"""What the three commands share: one style of usage errors, exit codes and output files.

``python -m controlarm.tune``, ``python -m controlarm.paper`` and ``python -m
controlarm.audit`` each have ``main(argv=None) -> int`` built on these:

* :class:`Parser`: argparse whose errors are one line (``<prog>: error:
  <message>`` on stderr, exit code 2), no usage block, no traceback;
* :class:`UsageError` for a bad flag, setting or file found after parsing,
  reported the same way by :func:`usage_error`;
* :func:`write_atomic`: an output file appears whole or not at all, and an
  existing one is kept unless the user passed ``--force``;
* :func:`one_line_warnings`: controlarm's own warnings and notices ("compiling
  the tuning NLP ...") printed as the one line they are, without the file and
  source line of the call that ``warnings`` adds.

Exit codes: 0 the job met its goal, 1 it ran but did not (a requirement
failed, a solver failed, a model failed its audit), 2 bad usage or input.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import uuid
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NoReturn, TextIO

__all__ = ["Parser", "UsageError", "one_line_warnings", "usage_error", "write_atomic"]


class UsageError(Exception):
    """A bad flag, setting or input file: the command exits with code 2."""


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors raise :class:`UsageError` (one line, no usage)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def usage_error(prog: str, exc: BaseException) -> int:
    """Print ``<prog>: error: <first line of exc>`` on stderr; return exit code 2."""
    text = str(exc).strip().splitlines()
    print(f"{prog}: error: {text[0] if text else type(exc).__name__}", file=sys.stderr)
    return 2


@contextlib.contextmanager
def one_line_warnings() -> Iterator[None]:
    """Within the block, a warning of controlarm's (its category defined in the package,
    or its message starting ``controlarm``) prints as its message alone on stderr; any
    other warning as ``warnings`` prints it."""
    previous = warnings.showwarning

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        text = str(message)
        if category.__module__.startswith("controlarm") or text.startswith("controlarm"):
            print(text if text.startswith("controlarm") else f"controlarm: {text}",
                  file=sys.stderr if file is None else file)  # fmt: skip
        else:
            previous(message, category, filename, lineno, file, line)

    shown: Any = show
    warnings.showwarning = shown
    try:
        yield
    finally:
        warnings.showwarning = previous


def write_atomic(path: Path, data: bytes | str, *, force: bool = True) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same directory.

    The file appears whole or not at all. Without ``force`` an existing file
    is not replaced (``FileExistsError``, the temporary file removed).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "xb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
            fh.flush()
            os.fsync(fh.fileno())
        if not force and path.exists():
            raise FileExistsError(f"{path} exists; pass --force to overwrite it")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
