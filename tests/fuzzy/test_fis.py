"""MATLAB .fis files: reading, writing, round trips and clear errors."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

import controlarm.fuzzy as fz
from controlarm.fuzzy import FISFormatError
from tests.fuzzy.test_strategies import systems

PAPER_FILE = Path(fz.__file__).parents[1] / "data" / "paper_flc.fis"
SHARED_FILE = Path(__file__).parents[3] / "shared" / "data" / "paper_flc.fis"
PAPER_TEXT = PAPER_FILE.read_text(encoding="utf-8")


def line_of(text: str, fragment: str) -> int:
    """1-based number of the first line containing ``fragment``."""
    for n, line in enumerate(text.splitlines(), start=1):
        if fragment in line:
            return n
    raise AssertionError(f"{fragment!r} not in text")


def test_packaged_file_equals_paper_fis_built_in_code():
    assert fz.read_fis(PAPER_FILE) == fz.paper_fis()
    if SHARED_FILE.exists():
        assert SHARED_FILE.read_text(encoding="utf-8") == PAPER_TEXT


def test_write_then_read_paper_fis(tmp_path):
    path = fz.write_fis(fz.paper_fis(), tmp_path / "flc.fis")
    assert path == tmp_path / "flc.fis"
    assert fz.read_fis(path) == fz.paper_fis()
    # MATLAB's layout: the written file reads back like the original one
    assert fz.read_fis(path) == fz.read_fis(PAPER_FILE)
    assert "3 3, 5 (1) : 1" in path.read_text(encoding="utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flc.fis"]  # no temp file left


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(fis=systems())
def test_write_then_read_gives_the_same_system(tmp_path, fis):
    path = fz.write_fis(fis, tmp_path / "random.fis", overwrite=True)
    back = fz.read_fis(path)
    assert back == fis
    # exact: every float survives bit for bit
    for v_in, v_out in zip(fis.inputs + fis.outputs, back.inputs + back.outputs, strict=True):
        for a, b in zip(v_in.mfs, v_out.mfs, strict=True):
            assert [x.hex() for x in a.params] == [x.hex() for x in b.params]
    assert fz.parse_fis(fz.format_fis(fis)) == fis


def test_write_refuses_to_overwrite_unless_asked(tmp_path):
    path = tmp_path / "flc.fis"
    path.write_text("keep me", encoding="utf-8")
    with pytest.raises(FileExistsError, match="overwrite=True"):
        fz.write_fis(fz.paper_fis(), path)
    assert path.read_text(encoding="utf-8") == "keep me"
    fz.write_fis(fz.paper_fis(), path, overwrite=True)
    assert fz.read_fis(path) == fz.paper_fis()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flc.fis"]
    assert (os.stat(path).st_mode & 0o777) == 0o644


def test_reads_what_fuzzylite_and_matlab_variants_write():
    text = """\
% written by hand in the style of fuzzylite's FisExporter
[System]
Name='paper_flc'
Type='sugeno'
Version=6.0
NumInputs=2
NumOutputs=1
NumRules=9
AndMethod='prod'
OrMethod='probor'
ImpMethod='prod'
AggMethod='sum'
DefuzzMethod='wtaver'

# inputs
[Input1]
Enabled=1
Name='e'
Range=[-1.000 1.000]
NumMFs=3
MF1='N':'trimf',[-2.000 -1.000 0.000]
MF2='Z':'trimf',[-1.000 0.000 1.000]   % comment after a value
MF3='P':'trimf',[0.000 1.000 2.000]

[Input2]
Enabled=1
Name='de'
Range=[-1.000 1.000]
NumMFs=3
MF3='P':'trimf',[0.000,1.000,2.000]
MF1='N':'trimf',[-2.000 -1.000 0.000]
MF2='Z':'trimf',[-1.000 0.000 1.000]

[Output1]
Enabled=1
Name='u'
Range=[-1.000 1.000]
Default=nan
LockValid=0
LockRange=0
NumMFs=5
MF1='NB':'constant',[-1.000]
MF2='N':'constant',[-0.500]
MF3='Z':'constant',[0.000]
MF4='P':'constant',[0.500]
MF5='PB':'constant',[1.000]

[Rules]
3.000 3.000 , 5.000 (1.000) : 1
3.000 2.000 , 4.000 (1.000) : 1
3 1, 3 (1) : 1
2 3, 4 (1) : 1
2 2, 3 (1) : 1
2 1, 2 (1) : 1
1 3, 3 (1) : 1
1 2, 2 (1) : 1
1 1, 1 (1) : 1
"""
    assert fz.parse_fis(text) == fz.paper_fis()
    # CRLF line endings, a BOM and quoted names with comment characters
    odd = fz.format_fis(fz.paper_fis()).replace("Name='e'", "Name='e % #1'")
    fis = fz.parse_fis(odd.replace("\n", "\r\n"))
    assert fis.input_names == ("e % #1", "de")
    # only CR and LF end lines: other separators stay inside names
    odd = fz.format_fis(fz.paper_fis()).replace("Name='e'", "Name='a\u2028b\x0bc'")
    assert fz.parse_fis(odd).input_names == ("a\u2028b\x0bc", "de")


def test_read_file_with_bom(tmp_path):
    path = tmp_path / "bom.fis"
    path.write_bytes(b"\xef\xbb\xbf" + PAPER_TEXT.encode("utf-8"))
    assert fz.read_fis(path) == fz.paper_fis()
    bad = tmp_path / "latin.fis"
    bad.write_bytes(PAPER_TEXT.replace("Name='e'", "Name='\xe9'").encode("latin-1"))
    with pytest.raises(FISFormatError, match=r"line 15: not UTF-8"):
        fz.read_fis(bad)


def _replace(old: str, new: str, text: str = PAPER_TEXT) -> str:
    assert old in text
    return text.replace(old, new, 1)


def _without_section(title: str, text: str = PAPER_TEXT) -> str:
    blocks = text.split("\n\n")
    return "\n\n".join(b for b in blocks if not b.startswith(title))


MALFORMED = [
    # (id, text, line fragment the error must point at, message fragment)
    ("missing input section", _without_section("[Input2]"), "NumInputs=2",
     "[Input2] is missing"),
    ("missing system section", _without_section("[System]"), "[Input1]",
     "missing section [System]"),
    ("missing rules section", _without_section("[Rules]"), "NumRules=9",
     "[Rules] is missing"),
    ("extra input section", _replace("NumInputs=2", "NumInputs=1"), "[Input2]",
     "section [Input2] but NumInputs=1"),
    ("NumMFs too large", _replace("NumMFs=3", "NumMFs=4"), "NumMFs=4",
     "NumMFs=4 but MF4 of input 'e' is missing"),
    ("NumMFs too small", _replace("NumMFs=5", "NumMFs=4"), "MF5='PB'",
     "MF5 but NumMFs=4"),
    ("NumRules too large", _replace("NumRules=9", "NumRules=10"), "NumRules=10",
     "NumRules=10 but section [Rules] has 9 rule line(s)"),
    ("bad number in params", _replace("[-2 -1 0]", "[-2 -1 O]"), "[-2 -1 O]",
     "bad number 'O' in parameters of MF1 'N'"),
    ("bad number in range", _replace("Range=[-1 1]", "Range=[-1 1..]"), "Range=[-1 1..]",
     "bad number '1..' in Range of input 'e'"),
    ("bad integer", _replace("NumInputs=2", "NumInputs=two"), "NumInputs=two",
     "bad number 'two' in NumInputs"),
    ("unknown MF type", _replace("'trimf',[-1 0 1]", "'trimff',[-1 0 1]"), "trimff",
     "unknown membership function type 'trimff'"),
    ("rule index out of range", _replace("3 2, 4 (1) : 1", "3 4, 4 (1) : 1"), "3 4, 4",
     "rule 2 refers to MF 4 of input 'de', which has 3"),
    ("rule output out of range", _replace("3 2, 4 (1) : 1", "3 2, 6 (1) : 1"), "3 2, 6",
     "rule 2 refers to MF 6 of output 'u', which has 5"),
    ("too few MF params", _replace("[0 1 2]", "[0 1]"), "[0 1]",
     "trimf needs 3 parameters, got 2"),
    ("constant with two params", _replace("'constant',[0.5]", "'constant',[0.5 1]"),
     "[0.5 1]", "constant needs 1 parameters, got 2"),
    ("illegal trimf", _replace("[0 1 2]", "[1 0 2]"), "[1 0 2]", "a <= b <= c"),
    ("wrong antecedent count", _replace("2 2, 3 (1) : 1", "2 2 2, 3 (1) : 1"), "2 2 2,",
     "rule 5 has 3 antecedent indices, expected 2"),
    ("rule syntax", _replace("2 2, 3 (1) : 1", "2 2 3 (1) : 1"), "2 2 3 (1)",
     "expected a rule like"),
    ("hedge", _replace("2 2, 3 (1) : 1", "2.2 2, 3 (1) : 1"), "2.2 2,",
     "hedges are not supported"),
    ("bad weight", _replace("2 2, 3 (1) : 1", "2 2, 3 (1.5) : 1"), "(1.5)",
     "rule weight must be in [0, 1]"),
    ("bad connection", _replace("2 2, 3 (1) : 1", "2 2, 3 (1) : 3"), "2 2, 3 (1) : 3",
     "connection must be 1 (AND) or 2 (OR)"),
    ("unknown key", _replace("NumMFs=3", "NumMF=3"), "NumMF=3",
     "unknown key 'NumMF' in section [Input1]"),
    ("duplicate key", _replace("Name='e'", "Name='e'\nName='f'"), "Name='f'",
     "duplicate key Name in section [Input1]"),
    ("unknown method", _replace("AndMethod='prod'", "AndMethod='product'"), "AndMethod",
     "AndMethod must be one of min, prod; got 'product'; did you mean 'prod'?"),
    ("sugeno output of mamdani type", _replace("'constant',[0]", "'trimf',[-1 0 1]"),
     "MF3='Z':'trimf'", "this output needs one of constant, linear"),
    ("text before [System]", "junk\n" + PAPER_TEXT, "junk", "expected a section header"),
    ("unknown section", _replace("[Rules]", "[Rulez]"), "[Rulez]", "unknown section"),
    ("disabled variable", _replace("Name='e'", "Name='e'\nEnabled=0"), "Enabled=0",
     "disabled variables are not supported"),
    ("malformed MF", _replace("MF1='N':'trimf',[-2 -1 0]", "MF1='N' trimf [-2 -1 0]"),
     "MF1='N' trimf", "expected MF1='name':'type',[p1 p2 ...]"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("text", "where", "message"), [m[1:] for m in MALFORMED], ids=[m[0] for m in MALFORMED]
)
def test_malformed_files_name_the_line_and_the_expectation(tmp_path, text, where, message):
    line = line_of(text, where)
    path = tmp_path / "bad.fis"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(FISFormatError) as info:
        fz.read_fis(path)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.line == line, str(err)
    assert f"line {line}:" in str(err)
    assert str(path) in str(err)
    assert message in str(err)


def test_empty_file_and_no_eval(tmp_path):
    with pytest.raises(FISFormatError, match="line 1: empty file"):
        fz.parse_fis("% nothing here\n")
    # a Python expression where a number belongs is a bad number, never evaluated
    text = _replace("[-2 -1 0]", "[__import__('os').getcwd() -1 0]")
    with pytest.raises(FISFormatError, match=r"bad number|expected MF1"):
        fz.parse_fis(text)
    with pytest.raises(FISFormatError, match="bad number '1_0'"):
        fz.parse_fis(_replace("[-2 -1 0]", "[-2 -1 1_0]"))


def test_error_message_format():
    err = FISFormatError("something wrong", line=7, source="x.fis")
    assert str(err) == "x.fis, line 7: something wrong"
    assert (err.line, err.source, err.reason) == (7, "x.fis", "something wrong")


def test_format_uses_matlab_layout_and_repr_floats():
    x = fz.Variable("x", (0, 0.1), [fz.MembershipFunction("a", "gaussmf", [1 / 3, -0.0])])
    y = fz.Variable("y", (-1e-300, 1e300), [fz.MembershipFunction("c", "constant", [2.5])])
    fis = fz.FIS("f", "sugeno", [x], [y], [fz.Rule((-1,), (1,), 0.25, 2)])
    text = fz.format_fis(fis)
    assert "Range=[0 0.1]" in text
    assert "MF1='a':'gaussmf',[0.3333333333333333 -0]" in text
    assert "Range=[-1e-300 1e+300]" in text
    assert text.splitlines()[-1] == "-1, 1 (0.25) : 2"
    assert fz.parse_fis(text) == fis
