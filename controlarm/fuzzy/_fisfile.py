"""MATLAB ``.fis`` text files: a strict reader (and the exact writer, re-exported).

The reader accepts what MATLAB's ``writeFIS`` and fuzzylite's exporter write:
``%`` and ``#`` comments (outside quotes), blank lines, ``Version=``, quoted
or bare names, float-valued indices such as ``1.000``, rule lines such as
``3 3, 5 (1) : 1`` or ``1.000 2.000 , 1.000 (1.000) : 1``, and fuzzylite's
``Enabled=1``, ``Default=``, ``Lock=``, ``LockValid=``, ``LockRange=`` and
``LockPrevious=`` keys (which have no MATLAB meaning and are not kept). It
never evaluates anything from a file as code.

Everything else is an error: :class:`FISFormatError` names the line and what
was expected. The writer, :func:`format_fis` and :func:`write_fis`, is in
:mod:`._fiswriter` (re-exported here): it prints every float with ``repr``
(integers without ``.0``), so ``read_fis(write_fis(fis))`` gives back an
equal :class:`FIS`.
"""

from __future__ import annotations

import difflib
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from ._fiswriter import format_fis, write_fis
from ._mf_formulas import INPUT_MF_TYPES, MF_SPECS, SUGENO_MF_TYPES
from ._model import (
    _DEFAULTS,
    AGG_METHODS,
    AND_METHODS,
    DEFUZZ_METHODS,
    FIS,
    FIS_TYPES,
    IMP_METHODS,
    OR_METHODS,
    MembershipFunction,
    Rule,
    Variable,
    _check_rule,
)

__all__ = ["FISFormatError", "format_fis", "parse_fis", "read_fis", "write_fis"]


class FISFormatError(ValueError):
    """A ``.fis`` file is malformed.

    Parameters
    ----------
    reason : str
        What is wrong and what was expected.
    line : int or None
        1-based line number of the problem.
    source : str
        File name, or ``"<string>"``.

    Attributes
    ----------
    reason : str
        What is wrong and what was expected.
    line : int or None
        1-based line number the problem was found at.
    source : str
        File name, or ``"<string>"``.
    """

    def __init__(self, reason: str, *, line: int | None, source: str) -> None:
        self.reason = reason
        self.line = line
        self.source = source
        where = f"{source}, line {line}" if line is not None else source
        super().__init__(f"{where}: {reason}")


# --- lexing ------------------------------------------------------------------

_NUMBER = re.compile(r"[+-]?(?:(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?|inf|nan)", re.I)
_SECTION = re.compile(r"\[\s*(system|input(\d+)|output(\d+)|rules)\s*\]", re.I)
_KEYVAL = re.compile(r"([A-Za-z][A-Za-z0-9_]*)\s*=\s*(.*)")
_MF_KEY = re.compile(r"mf(\d+)", re.I)
_MF_VALUE = re.compile(r"'([^']*)'\s*:\s*'([^']*)'\s*,\s*\[([^\]]*)\]")
_RULE = re.compile(r"([^,]*),([^(]*)\(([^)]*)\)\s*:\s*(\S+)")

_SYSTEM_KEYS = (
    "Name",
    "Type",
    "Version",
    "NumInputs",
    "NumOutputs",
    "NumRules",
    "AndMethod",
    "OrMethod",
    "ImpMethod",
    "AggMethod",
    "DefuzzMethod",
)
_INPUT_KEYS = ("Name", "Range", "NumMFs", "Enabled")
# fuzzylite's output settings; MATLAB has no such keys and evalfis ignores them
_OUTPUT_KEYS = (*_INPUT_KEYS, "Default", "Lock", "LockValid", "LockRange", "LockPrevious")


def _strip_comment(text: str) -> str:
    quoted = False
    for i, ch in enumerate(text):
        if ch == "'":
            quoted = not quoted
        elif ch in "%#" and not quoted:
            return text[:i]
    return text


@dataclass
class _Section:
    kind: str  # "system", "input", "output", "rules"
    index: int  # 1-based for inputs/outputs, else 0
    line: int
    title: str
    keys: dict[str, tuple[str, int]] = field(default_factory=dict)
    mfs: dict[int, tuple[str, int]] = field(default_factory=dict)
    rules: list[tuple[str, int]] = field(default_factory=list)


class _Parser:
    def __init__(self, text: str, source: str) -> None:
        self.text = text
        self.source = source

    def error(self, reason: str, line: int | None) -> FISFormatError:
        return FISFormatError(reason, line=line, source=self.source)

    # -- values --

    def number(self, token: str, line: int, what: str) -> float:
        token = token.strip()
        if not _NUMBER.fullmatch(token):
            raise self.error(f"bad number {token!r} in {what}", line)
        return float(token)

    def integer(self, token: str, line: int, what: str) -> int:
        value = self.number(token, line, what)
        if not math.isfinite(value) or not value.is_integer():
            raise self.error(f"{what} must be an integer, got {token.strip()!r}", line)
        return int(value)

    def vector(self, text: str, line: int, what: str) -> tuple[float, ...]:
        text = text.strip()
        if not (text.startswith("[") and text.endswith("]")):
            raise self.error(
                f"expected {what} as [numbers separated by spaces], got {text!r}", line
            )
        tokens = [t for t in re.split(r"[\s,]+", text[1:-1].strip()) if t]
        return tuple(self.number(t, line, what) for t in tokens)

    @staticmethod
    def string(text: str) -> str:
        text = text.strip()
        if len(text) >= 2 and text[0] == text[-1] == "'":
            return text[1:-1]
        return text

    # -- structure --

    def sections(self) -> list[_Section]:
        sections: list[_Section] = []
        seen: dict[tuple[str, int], int] = {}
        current: _Section | None = None
        # only CR/LF end lines (str.splitlines would also split names at \u2028, \x0b ...)
        for lineno, raw in enumerate(re.split(r"\r\n|\r|\n", self.text), start=1):
            line = _strip_comment(raw).strip()
            if not line:
                continue
            m = _SECTION.fullmatch(line)
            if m:
                word = m.group(1).lower()
                if word.startswith("input"):
                    kind, index = "input", int(m.group(2))
                elif word.startswith("output"):
                    kind, index = "output", int(m.group(3))
                else:
                    kind, index = word, 0
                indexed = kind in ("input", "output")
                title = f"[{kind.capitalize()}{index if indexed else ''}]"
                if (kind, index) in seen:
                    raise self.error(
                        f"duplicate section {title} (first at line {seen[(kind, index)]})", lineno
                    )
                seen[(kind, index)] = lineno
                current = _Section(kind, index, lineno, title)
                sections.append(current)
                continue
            if line.startswith("["):
                raise self.error(
                    f"unknown section {line!r}; expected [System], [InputN], [OutputN] or [Rules]",
                    lineno,
                )
            if current is None:
                raise self.error(
                    f"expected a section header such as [System], got {line!r}", lineno
                )
            if current.kind == "rules":
                current.rules.append((line, lineno))
                continue
            kv = _KEYVAL.fullmatch(line)
            if not kv:
                raise self.error(
                    f"expected Key=value in section {current.title}, got {line!r}", lineno
                )
            self.add_key(current, kv.group(1), kv.group(2), lineno)
        return sections

    def add_key(self, sec: _Section, key: str, value: str, lineno: int) -> None:
        mf = _MF_KEY.fullmatch(key)
        if mf and sec.kind in ("input", "output"):
            k = int(mf.group(1))
            if k in sec.mfs:
                raise self.error(f"MF{k} defined twice (first at line {sec.mfs[k][1]})", lineno)
            sec.mfs[k] = (value, lineno)
            return
        known = (
            _SYSTEM_KEYS
            if sec.kind == "system"
            else (_INPUT_KEYS if sec.kind == "input" else _OUTPUT_KEYS)
        )
        canonical = {k.lower(): k for k in known}.get(key.lower())
        if canonical is None:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise self.error(
                f"unknown key {key!r} in section {sec.title} (expected one of "
                f"{', '.join(known)}{', MF1, MF2, ...' if sec.kind != 'system' else ''}){hint}",
                lineno,
            )
        if canonical in sec.keys:
            raise self.error(
                f"duplicate key {canonical} in section {sec.title} "
                f"(first at line {sec.keys[canonical][1]})",
                lineno,
            )
        sec.keys[canonical] = (value, lineno)

    def required(self, sec: _Section, key: str) -> tuple[str, int]:
        if key not in sec.keys:
            raise self.error(f"section {sec.title} has no {key}=", sec.line)
        return sec.keys[key]

    def choice(self, sec: _Section, key: str, allowed: tuple[str, ...], default: str) -> str:
        if key not in sec.keys:
            return default
        raw, line = sec.keys[key]
        value = self.string(raw)
        if value not in allowed:
            close = difflib.get_close_matches(value, allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise self.error(
                f"{key} must be one of {', '.join(allowed)}; got {value!r}{hint}", line
            )
        return value

    # -- the system --

    def parse(self) -> FIS:
        sections = self.sections()
        if not sections:
            raise self.error("empty file: expected a [System] section", 1)
        by_key = {(s.kind, s.index): s for s in sections}
        system = by_key.get(("system", 0))
        if system is None:
            raise self.error("missing section [System]", sections[0].line)

        fis_type = self.choice(system, "Type", FIS_TYPES, "")
        if not fis_type:
            raise self.error("section [System] has no Type=", system.line)
        counts = {}
        for key in ("NumInputs", "NumOutputs", "NumRules"):
            raw, line = self.required(system, key)
            counts[key] = (self.integer(raw, line, key), line)
            if counts[key][0] < 0:
                raise self.error(f"{key} must be >= 0, got {raw.strip()!r}", line)

        n_in, n_in_line = counts["NumInputs"]
        n_out, n_out_line = counts["NumOutputs"]
        for s in sections:
            limit = {"input": (n_in, n_in_line), "output": (n_out, n_out_line)}.get(s.kind)
            if limit is not None and not 1 <= s.index <= limit[0]:
                key = "NumInputs" if s.kind == "input" else "NumOutputs"
                raise self.error(
                    f"section {s.title} but {key}={limit[0]} (line {limit[1]})", s.line
                )
        inputs = []
        for i in range(1, n_in + 1):
            sec = by_key.get(("input", i))
            if sec is None:
                raise self.error(f"NumInputs={n_in} but section [Input{i}] is missing", n_in_line)
            inputs.append(self.variable(sec, "input", INPUT_MF_TYPES, n_in))
        outputs = []
        out_types = SUGENO_MF_TYPES if fis_type == "sugeno" else INPUT_MF_TYPES
        for i in range(1, n_out + 1):
            sec = by_key.get(("output", i))
            if sec is None:
                raise self.error(
                    f"NumOutputs={n_out} but section [Output{i}] is missing", n_out_line
                )
            outputs.append(self.variable(sec, "output", out_types, n_in))

        rules = self.rules(by_key.get(("rules", 0)), counts["NumRules"], inputs, outputs, fis_type)

        methods = {}
        for key, attr, allowed in (
            ("AndMethod", "and_method", AND_METHODS),
            ("OrMethod", "or_method", OR_METHODS),
            ("ImpMethod", "imp_method", IMP_METHODS),
            ("AggMethod", "agg_method", AGG_METHODS),
            ("DefuzzMethod", "defuzz_method", DEFUZZ_METHODS[fis_type]),
        ):
            methods[attr] = self.choice(system, key, allowed, _DEFAULTS[fis_type][attr])
        name = self.string(system.keys["Name"][0]) if "Name" in system.keys else ""
        try:
            return FIS(name, fis_type, tuple(inputs), tuple(outputs), tuple(rules), **methods)
        except ValueError as exc:
            raise self.error(str(exc), system.line) from None

    def variable(
        self, sec: _Section, role: str, mf_types: tuple[str, ...], n_inputs: int
    ) -> Variable:
        raw, _ = self.required(sec, "Name")
        name = self.string(raw)
        if "Enabled" in sec.keys:
            raw_en, line_en = sec.keys["Enabled"]
            if self.string(raw_en).lower() not in ("1", "1.0", "true"):
                raise self.error(
                    f"{role} {name!r} is disabled (Enabled={raw_en.strip()}); "
                    "disabled variables are not supported",
                    line_en,
                )
        raw_range, range_line = self.required(sec, "Range")
        rng = self.vector(raw_range, range_line, f"Range of {role} {name!r}")
        if len(rng) != 2:
            raise self.error(
                f"Range of {role} {name!r} needs 2 numbers [low high], got {len(rng)}", range_line
            )
        raw_n, n_line = self.required(sec, "NumMFs")
        n_mfs = self.integer(raw_n, n_line, "NumMFs")
        for k, (_, line) in sorted(sec.mfs.items()):
            if not 1 <= k <= n_mfs:
                raise self.error(f"MF{k} but NumMFs={n_mfs} (line {n_line})", line)
        mfs = []
        for k in range(1, n_mfs + 1):
            if k not in sec.mfs:
                raise self.error(
                    f"NumMFs={n_mfs} but MF{k} of {role} {name!r} is missing "
                    f"(found {len(sec.mfs)} MF line(s))",
                    n_line,
                )
            mfs.append(self.mf(*sec.mfs[k], k, role, name, mf_types, n_inputs))
        try:
            return Variable(name, rng, tuple(mfs))
        except ValueError as exc:
            raise self.error(str(exc), range_line) from None

    def mf(
        self,
        raw: str,
        line: int,
        k: int,
        role: str,
        var: str,
        mf_types: tuple[str, ...],
        n_inputs: int,
    ) -> MembershipFunction:
        m = _MF_VALUE.fullmatch(raw.strip())
        if not m:
            raise self.error(
                f"expected MF{k}='name':'type',[p1 p2 ...], got {raw.strip()!r}", line
            )
        name, mf_type, params_text = m.groups()
        if mf_type not in MF_SPECS:
            close = difflib.get_close_matches(mf_type, MF_SPECS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise self.error(
                f"unknown membership function type {mf_type!r} (known: "
                f"{', '.join(MF_SPECS)}){hint}",
                line,
            )
        if mf_type not in mf_types:
            raise self.error(
                f"MF{k} {name!r} of {role} {var!r} has type {mf_type!r}; "
                f"this {role} needs one of {', '.join(mf_types)}",
                line,
            )
        params = self.vector(f"[{params_text}]", line, f"parameters of MF{k} {name!r}")
        spec = MF_SPECS[mf_type]
        expected = n_inputs + 1 if spec.n_params is None else spec.n_params
        if len(params) != expected:
            extra = " (one per input, then the constant)" if spec.n_params is None else ""
            raise self.error(
                f"{mf_type} needs {expected} parameters{extra}, got {len(params)}", line
            )
        try:
            return MembershipFunction(name, mf_type, params)
        except ValueError as exc:
            raise self.error(str(exc), line) from None

    def rules(
        self,
        sec: _Section | None,
        count: tuple[int, int],
        inputs: list[Variable],
        outputs: list[Variable],
        fis_type: str,
    ) -> list[Rule]:
        n_rules, n_line = count
        lines = sec.rules if sec is not None else []
        if sec is None and n_rules > 0:
            raise self.error(f"NumRules={n_rules} but section [Rules] is missing", n_line)
        rules = []
        for k, (text, line) in enumerate(lines, start=1):
            m = _RULE.fullmatch(text)
            if not m:
                raise self.error(
                    f"expected a rule like '1 2, 3 (1) : 1' "
                    f"(input MFs, output MFs (weight) : connection), got {text!r}",
                    line,
                )
            ante_text, cons_text, weight_text, conn_text = m.groups()
            ante = [self.rule_index(t, line, k) for t in ante_text.split()]
            cons = [self.rule_index(t, line, k) for t in cons_text.split()]
            weight = self.number(weight_text, line, f"the weight of rule {k}")
            conn = self.integer(conn_text, line, f"the connection of rule {k}")
            try:
                rule = Rule(tuple(ante), tuple(cons), weight, conn)
                _check_rule(k, rule, tuple(inputs), tuple(outputs), fis_type)
            except ValueError as exc:
                raise self.error(str(exc), line) from None
            rules.append(rule)
        if len(rules) != n_rules:
            raise self.error(
                f"NumRules={n_rules} but section [Rules] has {len(rules)} rule line(s)", n_line
            )
        return rules

    def rule_index(self, token: str, line: int, k: int) -> int:
        value = self.number(token, line, f"rule {k}")
        if not math.isfinite(value) or not value.is_integer():
            raise self.error(
                f"rule {k}: MF index {token!r} is not an integer (hedges are not supported)", line
            )
        return int(value)


# --- public API ----------------------------------------------------------------


def parse_fis(text: str, *, source: str = "<string>") -> FIS:
    """Parse the text of a MATLAB ``.fis`` file.

    Parameters
    ----------
    text : str
        File contents.
    source : str, default "<string>"
        Name used in error messages.

    Returns
    -------
    FIS

    Raises
    ------
    FISFormatError
        With the line number and what was expected.

    Examples
    --------
    >>> from controlarm.fuzzy import format_fis, paper_fis, parse_fis
    >>> parse_fis(format_fis(paper_fis())) == paper_fis()
    True
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    return _Parser(text, source).parse()


MAX_FIS_BYTES = 16 * 2**20
"""Largest ``.fis`` file :func:`read_fis` reads (bytes); a larger one is refused
before it is read, instead of parsing for minutes into gigabytes."""


def read_fis(path: str | os.PathLike[str]) -> FIS:
    """Read a MATLAB ``.fis`` file (as written by MATLAB or fuzzylite).

    Parameters
    ----------
    path : str or path-like
        File to read (UTF-8, an optional BOM is skipped).

    Returns
    -------
    FIS

    Raises
    ------
    FISFormatError
        If the file is malformed; the message names the line and what was
        expected. Also for a file larger than :data:`MAX_FIS_BYTES`.
    FileNotFoundError
        If there is no such file.

    Examples
    --------
    >>> from importlib.resources import files
    >>> from controlarm.fuzzy import paper_fis, read_fis
    >>> read_fis(files("controlarm") / "data" / "paper_flc.fis") == paper_fis()
    True
    """
    p = Path(path)
    size = p.stat().st_size
    if size > MAX_FIS_BYTES:
        raise FISFormatError(
            f"file is {size / 2**20:.1f} MB, larger than a FIS file can sensibly be "
            f"(the limit is {MAX_FIS_BYTES / 2**20:.0f} MB; a FIS of 5 inputs with 7 sets "
            "each and every rule is under 1 MB); not read",
            line=None,
            source=str(p),
        )
    data = p.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise FISFormatError(
            f"not UTF-8 text (byte {exc.start}: {exc.reason})", line=line, source=str(p)
        ) from None
    return _Parser(text, str(p)).parse()
