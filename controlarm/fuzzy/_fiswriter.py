"""MATLAB ``.fis`` text files: the exact writer.

Every float is printed with ``repr`` (integers without ``.0``), so that
:func:`~controlarm.fuzzy.read_fis` of what :func:`write_fis` wrote gives back
an equal :class:`FIS`. The file is written atomically. The reader is
:mod:`._fisfile`, which re-exports these functions.
"""

from __future__ import annotations

import math
import os
import stat
import tempfile
from pathlib import Path

from ._model import FIS

__all__ = ["format_fis", "write_fis"]


def _num(value: float) -> str:
    if value == 0:
        return "-0" if math.copysign(1.0, value) < 0 else "0"
    if value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(value)


def format_fis(fis: FIS) -> str:
    """Return the MATLAB ``.fis`` text of a FIS.

    Floats are written with ``repr`` (integers without ``.0``), so parsing
    the text gives back an equal FIS.

    Parameters
    ----------
    fis : FIS

    Returns
    -------
    str

    Examples
    --------
    >>> from controlarm.fuzzy import format_fis, paper_fis
    >>> print(format_fis(paper_fis()).splitlines()[-1])
    1 1, 1 (1) : 1
    """
    if not isinstance(fis, FIS):
        raise TypeError(f"expected a controlarm.fuzzy.FIS, got {type(fis).__name__}")
    out = [
        "[System]",
        f"Name='{fis.name}'",
        f"Type='{fis.type}'",
        "Version=2.0",
        f"NumInputs={len(fis.inputs)}",
        f"NumOutputs={len(fis.outputs)}",
        f"NumRules={len(fis.rules)}",
        f"AndMethod='{fis.and_method}'",
        f"OrMethod='{fis.or_method}'",
        f"ImpMethod='{fis.imp_method}'",
        f"AggMethod='{fis.agg_method}'",
        f"DefuzzMethod='{fis.defuzz_method}'",
        "",
    ]
    for title, variables in (("Input", fis.inputs), ("Output", fis.outputs)):
        for i, var in enumerate(variables, start=1):
            lo, hi = var.range
            out += [
                f"[{title}{i}]",
                f"Name='{var.name}'",
                f"Range=[{_num(lo)} {_num(hi)}]",
                f"NumMFs={len(var.mfs)}",
            ]
            for k, mf in enumerate(var.mfs, start=1):
                params = " ".join(_num(p) for p in mf.params)
                out.append(f"MF{k}='{mf.name}':'{mf.type}',[{params}]")
            out.append("")
    out.append("[Rules]")
    for rule in fis.rules:
        ante = " ".join(str(i) for i in rule.antecedent)
        cons = " ".join(str(i) for i in rule.consequent)
        out.append(f"{ante}, {cons} ({_num(rule.weight)}) : {rule.connection}")
    return "\n".join(out) + "\n"


def write_fis(fis: FIS, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
    """Write a FIS as a MATLAB ``.fis`` file, atomically.

    The text goes to a temporary file in the same directory, which then
    replaces ``path`` in one step, so a reader never sees half a file.

    Parameters
    ----------
    fis : FIS
        The system.
    path : str or path-like
        Destination.
    overwrite : bool, default False
        Replace an existing file. Without it an existing ``path`` raises
        ``FileExistsError`` and is left untouched.

    Returns
    -------
    pathlib.Path
        The path written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from controlarm.fuzzy import paper_fis, read_fis, write_fis
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_fis(paper_fis(), pathlib.Path(d) / "flc.fis")
    ...     read_fis(p) == paper_fis()
    True
    """
    text = format_fis(fis)
    target = Path(path)
    if not overwrite and target.exists():
        raise FileExistsError(f"{target} exists; pass overwrite=True to replace it")
    fd, tmp_name = tempfile.mkstemp(
        dir=target.parent if str(target.parent) else ".", prefix=f".{target.name}.", suffix=".tmp"
    )
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        try:  # a replaced file keeps its permissions; a new one is readable by all
            mode = stat.S_IMODE(target.stat().st_mode)
        except OSError:
            mode = 0o644
        os.chmod(tmp, mode)
        if overwrite:
            os.replace(tmp, target)
        else:
            try:
                os.link(tmp, target)  # fails if target appeared meanwhile: no clobbering
            except FileExistsError:
                raise FileExistsError(
                    f"{target} exists; pass overwrite=True to replace it"
                ) from None
            except OSError:  # no hard links on this file system
                if target.exists():
                    raise FileExistsError(
                        f"{target} exists; pass overwrite=True to replace it"
                    ) from None
                os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()
    return target
